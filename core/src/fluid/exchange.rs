//! Fluid forces on the particles and the momentum source they put back into the cells.
//!
//! Per particle `p` (volume `V_p`, diameter `d`, velocity `v_p`, spin `ω_p`), with the fluid
//! velocity `u_f`, void fraction `ε`, pressure gradient `∇p`, vorticity `ω_f = ∇×u_f` and
//! `μ∇²u_f` evaluated at the particle ([`InterpMode`]) and `U_r = u_f − v_p`:
//!
//! | force | formula | reaction on the fluid |
//! |---|---|---|
//! | drag ([`DragLaw`]) | `β_p U_r` | implicit `−K_sl u_f + K_sl ū_p` |
//! | pressure gradient | `−V_p ∇p` | none: in the `−ε∇p` of the fluid (seed eq. 2) |
//! | buoyancy | `−ρ_f V_p g` (only with [`PressureRef::Modified`]) | none (as above) |
//! | viscous stress | `V_p ∇·τ = V_p μ∇²u_f` | none (in the `∇·(ε τ)` of the fluid) |
//! | virtual mass | `C_vm ρ_f V_p (Δu_f − Δv_p)/Δt` | explicit `−F/V_cell` |
//! | Saffman lift | `1.615 d² √(ρ_f μ/|ω_f|) (U_r × ω_f)` | explicit `−F/V_cell` |
//! | Magnus lift | `π/8 d³ ρ_f (U_r × (ω_p − ½ω_f))` | explicit `−F/V_cell` |
//!
//! The pressure reference ([`PressureRef`]) says whether `p` holds the hydrostatic part
//! `ρ_f g·x`. With `Total` the pressure-gradient force already contains buoyancy, and turning
//! buoyancy on as well is an error (counted twice); with `Modified` (`p' = p − ρ_f g·x`)
//! buoyancy is the separate `−ρ_f V_p g`.
//!
//! Virtual mass uses the changes of `u_f` at the particle and of `v_p` since the previous call
//! (lagged one call, explicit; `Δt` the time between calls); history is kept per particle id
//! (ids below `max_ids`, fixed at creation), zero on the first call of a particle. In the
//! coupler the fluid velocity changes once per fluid step, so the fluid-acceleration part acts
//! as one impulse `C_vm ρ_f V_p Δu_f` in the DEM step after it (its time integral is right);
//! the evaluation for the cell sources passes `Δt = 0` and carries no virtual mass.
//!
//! Exchange (seed eq. 3, implicit/explicit split): with the particle's void-fraction weights
//! `w_pc` ([`VoidFraction::weights`]),
//! `K_sl,c = Σ_p w_pc β_p / V_cell`, `f_exp,c = Σ_p w_pc (β_p v_p − R_p) / V_cell` with `R_p`
//! the lift and virtual-mass force of `p`. The fluid gets `−K_sl u_f + f_exp` per unit volume.
//! With [`InterpMode::Weights`] (`u_f(p) = Σ_c w_pc u_c`) the sum of the particle drag and
//! lift forces equals `−Σ_c (f_exp,c − K_sl,c u_c) V_cell` to round-off for any field; with the
//! other modes it does for a uniform field. Particles are visited in storage order, entries in
//! their fixed order: the sums are deterministic. No allocation after [`Exchange::new`].

use super::drag::{DragInput, DragLaw};
use super::grid::Grid;
use super::interp::{self, check_len, InterpMode};
use super::voidfrac::VoidFraction;
use crate::error::{CapacityKind, Error, Result};
use crate::math;
use crate::vec3::V3;
use crate::World;
use alloc::vec;
use alloc::vec::Vec;

/// Fluid material properties.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FluidProps {
    /// Density (kg/m³).
    pub rho: f64,
    /// Dynamic viscosity (Pa s).
    pub mu: f64,
}

/// What the fluid's pressure field holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum PressureRef {
    /// `p` includes the hydrostatic `ρ_f g·x`: `−V_p∇p` contains buoyancy.
    Total,
    /// `p' = p − ρ_f g·x`: buoyancy `−ρ_f V_p g` is a separate force.
    Modified,
}

/// Which fluid forces act on the particles (each a scene choice). [`ForceModels::dry`] is none.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ForceModels {
    pub drag: DragLaw,
    pub pressure_gradient: bool,
    pub buoyancy: bool,
    pub viscous: bool,
    /// Virtual-mass coefficient `C_vm` (0.5 for a sphere); 0 is off.
    pub virtual_mass: f64,
    pub saffman: bool,
    pub magnus: bool,
    pub pressure: PressureRef,
    pub interp: InterpMode,
}

impl ForceModels {
    /// No fluid force at all (a dry scene).
    pub fn dry() -> ForceModels {
        ForceModels {
            drag: DragLaw::None,
            pressure_gradient: false,
            buoyancy: false,
            viscous: false,
            virtual_mass: 0.0,
            saffman: false,
            magnus: false,
            pressure: PressureRef::Total,
            interp: InterpMode::Trilinear,
        }
    }

    /// True when no force is on.
    pub fn is_dry(&self) -> bool {
        self.drag == DragLaw::None
            && !self.pressure_gradient
            && !self.buoyancy
            && !self.viscous
            && self.virtual_mass == 0.0
            && !self.saffman
            && !self.magnus
    }

    /// Errors: buoyancy together with the pressure gradient of a `Total` pressure (counted
    /// twice), a negative or non-finite `C_vm`.
    pub fn validate(&self) -> Result<()> {
        if self.buoyancy && self.pressure_gradient && self.pressure == PressureRef::Total {
            return Err(Error::Unsupported {
                what: "buoyancy together with the pressure-gradient force of a pressure that \
                       includes the hydrostatic part (PressureRef::Total) counts buoyancy \
                       twice; use PressureRef::Modified or turn buoyancy off",
            });
        }
        if !(self.virtual_mass.is_finite() && self.virtual_mass >= 0.0) {
            return Err(Error::InvalidParameter {
                what: "virtual-mass coefficient C_vm",
                value: self.virtual_mass,
                valid: ">= 0 and finite (0.5 for a sphere, 0 = off)",
            });
        }
        Ok(())
    }
}

/// Cell fields of the fluid that the particle forces read (flat index order of [`Grid`]).
#[derive(Clone, Copy, Debug)]
pub struct FluidFields<'a> {
    pub u: &'a [V3],
    pub eps: &'a [f64],
    pub grad_p: &'a [V3],
}

/// The particle arrays the forces read (storage order of the world).
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a> {
    pub pos: &'a [V3],
    pub vel: &'a [V3],
    pub omega: &'a [V3],
    pub radius: &'a [f64],
    pub ids: &'a [u32],
}

impl<'a> Particles<'a> {
    /// The particles of a world.
    pub fn of(w: &'a World) -> Particles<'a> {
        Particles {
            pos: w.positions(),
            vel: w.velocities(),
            omega: w.omegas(),
            radius: w.radii(),
            ids: w.ids(),
        }
    }
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// The history an [`Exchange`] carries from one call to the next (for checkpoints): the
/// virtual-mass lagged fluid and particle velocities per particle id (empty without virtual
/// mass). Everything else is recomputed by every call before it is read.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ExchangeState {
    pub vm_u: Vec<V3>,
    pub vm_v: Vec<V3>,
    pub vm_set: Vec<bool>,
}

/// Particle fluid forces and cell momentum sources, fixed capacity.
#[derive(Clone, Debug)]
pub struct Exchange {
    grid: Grid,
    models: ForceModels,
    props: FluidProps,
    gravity: V3,
    cap: usize,
    n: usize,
    beta: Vec<f64>,
    beta_v: Vec<V3>,
    drag: Vec<V3>,
    reaction: Vec<V3>,
    total: Vec<V3>,
    curl: Vec<V3>,
    divtau: Vec<V3>,
    vm_u: Vec<V3>,
    vm_v: Vec<V3>,
    vm_set: Vec<bool>,
    ksl: Vec<f64>,
    f_exp: Vec<V3>,
}

/// What the per-particle force evaluation reads (shared by the sequential and parallel loops).
struct ForceCx<'a> {
    g: Grid,
    m: ForceModels,
    rho: f64,
    mu: f64,
    gravity: V3,
    fluid: &'a FluidFields<'a>,
    parts: &'a Particles<'a>,
    weights: Option<&'a VoidFraction>,
    curl: &'a [V3],
    divtau: &'a [V3],
}

/// The forces on particle `p` before virtual mass.
struct ForceOne {
    beta: f64,
    vp: f64,
    uf: V3,
    fd: V3,
    other: V3,
    react: V3,
}

fn force_one(cx: &ForceCx, p: usize) -> Result<ForceOne> {
    let (g, m, rho, mu) = (cx.g, cx.m, cx.rho, cx.mu);
    let (fluid, parts, weights) = (cx.fluid, cx.parts, cx.weights);
    let x = parts.pos[p];
    let v = parts.vel[p];
    let id = parts.ids[p];
    let r = parts.radius[p];
    if !(x.is_finite() && v.is_finite()) {
        return Err(Error::NonFinite {
            field: "fluid forces: particle position or velocity",
            id: Some(id),
        });
    }
    let d = 2.0 * r;
    let vp = math::PI * d * d * d / 6.0;
    let vec_at = |f: &[V3]| -> V3 {
        match weights {
            Some(vf) => {
                let (cs, ws) = vf.weights(p);
                let mut s = V3::ZERO;
                for (c, w) in cs.iter().zip(ws) {
                    s += f[*c as usize] * *w;
                }
                s
            }
            None => interp::vector_at(&g, f, x, m.interp),
        }
    };
    // With the weights, the velocity, void fraction and (when used) pressure gradient
    // are gathered in one pass over the particle's entries; each sum runs over the
    // entries in the same order as a separate pass would (the same bits).
    let mut gp_w = None;
    let (uf, eps) = match weights {
        Some(vf) => {
            let (cs, ws) = vf.weights(p);
            let (mut su, mut se, mut sg) = (V3::ZERO, 0.0, V3::ZERO);
            if m.pressure_gradient {
                for (c, w) in cs.iter().zip(ws) {
                    let c = *c as usize;
                    su += fluid.u[c] * *w;
                    se += fluid.eps[c] * *w;
                    sg += fluid.grad_p[c] * *w;
                }
                gp_w = Some(sg);
            } else {
                for (c, w) in cs.iter().zip(ws) {
                    let c = *c as usize;
                    su += fluid.u[c] * *w;
                    se += fluid.eps[c] * *w;
                }
            }
            (su, se)
        }
        None => (
            vec_at(fluid.u),
            interp::scalar_at(&g, fluid.eps, x, m.interp),
        ),
    };
    let ur = uf - v;
    let beta = m.drag.beta(&DragInput {
        d,
        eps: math::min(eps, 1.0),
        ur: ur.norm(),
        rho,
        mu,
    })?;
    let fd = ur * beta;
    let mut other = V3::ZERO;
    if m.pressure_gradient {
        let gp = match gp_w {
            Some(g) => g,
            None => vec_at(fluid.grad_p),
        };
        other -= gp * vp;
    }
    if m.buoyancy {
        other -= cx.gravity * (rho * vp);
    }
    if m.viscous {
        other += vec_at(cx.divtau) * vp;
    }
    let mut react = V3::ZERO;
    if m.saffman || m.magnus {
        let wf = vec_at(cx.curl);
        if m.saffman {
            let wn = wf.norm();
            if wn > 0.0 {
                react += ur.cross(wf) * (1.615 * d * d * math::sqrt(rho * mu / wn));
            }
        }
        if m.magnus {
            let om = parts.omega[p] - wf * 0.5;
            react += ur.cross(om) * (math::PI / 8.0 * d * d * d * rho);
        }
    }
    Ok(ForceOne {
        beta,
        vp,
        uf,
        fd,
        other,
        react,
    })
}

impl Exchange {
    /// An exchange for `grid` and up to `max_particles` particles; `max_ids` bounds the particle
    /// ids (only used by virtual mass; 0 is fine without it). `gravity` is the world's (for
    /// buoyancy).
    pub fn new(
        grid: Grid,
        models: ForceModels,
        props: FluidProps,
        gravity: V3,
        max_particles: u32,
        max_ids: u32,
    ) -> Result<Exchange> {
        models.validate()?;
        crate::error::positive("fluid density", props.rho)?;
        crate::error::positive("fluid viscosity", props.mu)?;
        if !gravity.is_finite() {
            return Err(Error::NonFinite {
                field: "exchange gravity",
                id: None,
            });
        }
        let cap = max_particles as usize;
        let cells = grid.cells();
        let derived = models.saffman || models.magnus;
        let nid = if models.virtual_mass > 0.0 {
            max_ids as usize
        } else {
            0
        };
        Ok(Exchange {
            grid,
            models,
            props,
            gravity,
            cap,
            n: 0,
            beta: vec![0.0; cap],
            beta_v: vec![V3::ZERO; cap],
            drag: vec![V3::ZERO; cap],
            reaction: vec![V3::ZERO; cap],
            total: vec![V3::ZERO; cap],
            curl: vec![V3::ZERO; if derived { cells } else { 0 }],
            divtau: vec![V3::ZERO; if models.viscous { cells } else { 0 }],
            vm_u: vec![V3::ZERO; nid],
            vm_v: vec![V3::ZERO; nid],
            vm_set: vec![false; nid],
            ksl: vec![0.0; cells],
            f_exp: vec![V3::ZERO; cells],
        })
    }

    /// A copy of the carried history (see [`ExchangeState`]).
    pub fn save_state(&self) -> ExchangeState {
        ExchangeState {
            vm_u: self.vm_u.clone(),
            vm_v: self.vm_v.clone(),
            vm_set: self.vm_set.clone(),
        }
    }

    /// Restore a history saved by [`Exchange::save_state`] of an exchange with the same
    /// settings and id bound. Errors: lengths (`FieldLength`), non-finite velocities
    /// (`NonFinite`); on error nothing changes.
    pub fn restore_state(&mut self, s: &ExchangeState) -> Result<()> {
        let nid = self.vm_set.len();
        for (field, len) in [
            (
                "exchange state: virtual-mass fluid velocities",
                s.vm_u.len(),
            ),
            (
                "exchange state: virtual-mass particle velocities",
                s.vm_v.len(),
            ),
            ("exchange state: virtual-mass flags", s.vm_set.len()),
        ] {
            if len != nid {
                return Err(Error::FieldLength {
                    field,
                    len: len as u64,
                    expected: nid as u64,
                });
            }
        }
        if !s.vm_u.iter().chain(&s.vm_v).all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                field: "exchange state: virtual-mass history",
                id: None,
            });
        }
        self.vm_u.copy_from_slice(&s.vm_u);
        self.vm_v.copy_from_slice(&s.vm_v);
        self.vm_set.copy_from_slice(&s.vm_set);
        Ok(())
    }

    pub fn models(&self) -> &ForceModels {
        &self.models
    }
    pub fn props(&self) -> &FluidProps {
        &self.props
    }
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// Drag coefficient `β_p` (kg/s) of each particle at the last [`Exchange::particle_forces`].
    pub fn betas(&self) -> &[f64] {
        &self.beta[..self.n]
    }
    /// Drag force of each particle.
    pub fn drag_forces(&self) -> &[V3] {
        &self.drag[..self.n]
    }
    /// Lift and virtual-mass force of each particle (reacted explicitly on the fluid).
    pub fn reaction_forces(&self) -> &[V3] {
        &self.reaction[..self.n]
    }
    /// Total fluid force of each particle.
    pub fn forces(&self) -> &[V3] {
        &self.total[..self.n]
    }
    /// Implicit coefficient per cell (kg m⁻³ s⁻¹) of the last [`Exchange::cell_sources`].
    pub fn ksl(&self) -> &[f64] {
        &self.ksl
    }
    /// Explicit source per cell (N m⁻³).
    pub fn f_exp(&self) -> &[V3] {
        &self.f_exp
    }

    /// Forces on every particle from the fluid fields. `vf` is needed (and its particle order
    /// must be that of `parts`) with [`InterpMode::Weights`]; `dt` is the time since the previous
    /// call (virtual mass only; `dt = 0` evaluates no virtual mass and leaves its history, for an
    /// extra evaluation at the same instant).
    pub fn particle_forces(
        &mut self,
        fluid: &FluidFields,
        parts: &Particles,
        vf: Option<&VoidFraction>,
        dt: f64,
    ) -> Result<()> {
        let n = parts.len();
        if n > self.cap {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: self.cap as u64,
                needed: n as u64,
            });
        }
        if parts.vel.len() != n
            || parts.omega.len() != n
            || parts.radius.len() != n
            || parts.ids.len() != n
        {
            return Err(Error::InvalidParameter {
                what: "fluid forces: particle array lengths differ",
                value: n as f64,
                valid: "positions, velocities, spins, radii and ids of equal length",
            });
        }
        let g = self.grid;
        check_len(&g, fluid.u.len(), "fluid forces: velocity field length")?;
        check_len(
            &g,
            fluid.eps.len(),
            "fluid forces: void fraction field length",
        )?;
        check_len(
            &g,
            fluid.grad_p.len(),
            "fluid forces: pressure gradient length",
        )?;
        let m = self.models;
        let weights = if m.interp == InterpMode::Weights {
            match vf {
                Some(v) if v.len() == n && *v.grid() == self.grid => Some(v),
                Some(v) if v.len() == n => {
                    return Err(Error::InvalidParameter {
                        what: "fluid forces with InterpMode::Weights: the void fraction's grid \
                               (value: its cell count)",
                        value: v.grid().cells() as f64,
                        valid: "the exchange's grid",
                    })
                }
                _ => {
                    return Err(Error::InvalidParameter {
                        what: "fluid forces with InterpMode::Weights: particles in the void \
                               fraction (computed for the same particles first)",
                        value: vf.map(|v| v.len()).unwrap_or(0) as f64,
                        valid: "== number of particles",
                    })
                }
            }
        } else {
            None
        };
        if m.virtual_mass > 0.0 && !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidParameter {
                what: "fluid forces: time since the previous call (virtual mass)",
                value: dt,
                valid: ">= 0 and finite (0: no virtual mass this call, history kept)",
            });
        }
        if m.saffman || m.magnus {
            interp::curl(&g, fluid.u, &mut self.curl)?;
        }
        if m.viscous {
            interp::viscous_divergence(&g, self.props.mu, fluid.u, &mut self.divtau)?;
        }
        let cx = ForceCx {
            g,
            m,
            rho: self.props.rho,
            mu: self.props.mu,
            gravity: self.gravity,
            fluid,
            parts,
            weights,
            curl: &self.curl,
            divtau: &self.divtau,
        };
        let with_vm = m.virtual_mass > 0.0 && dt > 0.0;
        #[cfg(feature = "rayon")]
        if !with_vm && !crate::par::sequential() {
            // Every particle is independent without virtual mass: fixed chunks in parallel
            // (the same per-particle operations, so the same bits for any thread count); the
            // error of the lowest chunk index is returned, which is the sequential loop's
            // (its first failing particle).
            use rayon::prelude::*;
            let c = crate::par::PARTICLE_CHUNK;
            let first = self.beta[..n]
                .par_chunks_mut(c)
                .zip(self.beta_v[..n].par_chunks_mut(c))
                .zip(self.drag[..n].par_chunks_mut(c))
                .zip(self.reaction[..n].par_chunks_mut(c))
                .zip(self.total[..n].par_chunks_mut(c))
                .enumerate()
                .map(|(k, ((((be, bv), dr), re), to))| {
                    for q in 0..be.len() {
                        let p = k * c + q;
                        let o = match force_one(&cx, p) {
                            Ok(o) => o,
                            Err(e) => return Some((k, e)),
                        };
                        let tot = o.fd + o.other + o.react;
                        if !tot.is_finite() {
                            return Some((
                                k,
                                Error::NonFinite {
                                    field: "fluid force on particle",
                                    id: Some(parts.ids[p]),
                                },
                            ));
                        }
                        be[q] = o.beta;
                        bv[q] = parts.vel[p] * o.beta;
                        dr[q] = o.fd;
                        re[q] = o.react;
                        to[q] = tot;
                    }
                    None
                })
                .reduce(
                    || None,
                    |a, b| match (a, b) {
                        (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
                        (x, None) => x,
                        (None, y) => y,
                    },
                );
            if let Some((_, e)) = first {
                return Err(e);
            }
            self.n = n;
            return Ok(());
        }
        for p in 0..n {
            let o = force_one(&cx, p)?;
            let (beta, uf, fd, other, mut react) = (o.beta, o.uf, o.fd, o.other, o.react);
            let v = parts.vel[p];
            let id = parts.ids[p];
            let vp = o.vp;
            let rho = cx.rho;
            if with_vm {
                let k = id as usize;
                if k >= self.vm_set.len() {
                    return Err(Error::Capacity {
                        kind: CapacityKind::Particles,
                        capacity: self.vm_set.len() as u64,
                        needed: k as u64 + 1,
                    });
                }
                if self.vm_set[k] {
                    let du = uf - self.vm_u[k];
                    let dv = v - self.vm_v[k];
                    react += (du - dv) * (m.virtual_mass * rho * vp / dt);
                }
                self.vm_u[k] = uf;
                self.vm_v[k] = v;
                self.vm_set[k] = true;
            }
            let tot = fd + other + react;
            if !tot.is_finite() {
                return Err(Error::NonFinite {
                    field: "fluid force on particle",
                    id: Some(id),
                });
            }
            self.beta[p] = beta;
            self.beta_v[p] = v * beta;
            self.drag[p] = fd;
            self.reaction[p] = react;
            self.total[p] = tot;
        }
        self.n = n;
        Ok(())
    }

    /// Cell sources `K_sl` and `f_exp` from the last [`Exchange::particle_forces`], distributed
    /// with the weights of `vf` (computed for the same particles, same order).
    pub fn cell_sources(&mut self, vf: &VoidFraction) -> Result<()> {
        if vf.len() != self.n {
            return Err(Error::InvalidParameter {
                what: "cell sources: particles in the void fraction",
                value: vf.len() as f64,
                valid: "== particles of the last particle_forces call",
            });
        }
        if *vf.grid() != self.grid {
            return Err(Error::Unsupported {
                what: "cell sources: the void fraction was built on another grid",
            });
        }
        for k in self.ksl.iter_mut() {
            *k = 0.0;
        }
        for f in self.f_exp.iter_mut() {
            *f = V3::ZERO;
        }
        let inv_v = 1.0 / self.grid.cell_volume();
        for p in 0..self.n {
            let (cs, ws) = vf.weights(p);
            let b = self.beta[p] * inv_v;
            let e = (self.beta_v[p] - self.reaction[p]) * inv_v;
            for (c, w) in cs.iter().zip(ws) {
                let c = *c as usize;
                self.ksl[c] += b * *w;
                self.f_exp[c] += e * *w;
            }
        }
        Ok(())
    }

    /// Set the fluid force of the last [`Exchange::particle_forces`] as each particle's external
    /// force (torque zero) in `world` (same particles, same order). This replaces any other
    /// external force.
    pub fn apply(&self, world: &mut World) -> Result<()> {
        if world.len() != self.n {
            return Err(Error::InvalidParameter {
                what: "apply fluid forces: particles in the world",
                value: world.len() as f64,
                valid: "== particles of the last particle_forces call",
            });
        }
        for p in 0..self.n {
            world.set_external(p, self.total[p], V3::ZERO)?;
        }
        Ok(())
    }
}
