//! Locally volume-averaged incompressible Navier–Stokes on a staggered (MAC) uniform grid.
//!
//! # Equations (seed eqs. 1–3, "model A" / set II: the pressure gradient is shared, `−ε∇p`)
//!
//! ```text
//! ∂ε/∂t + ∇·(ε u) = 0
//! ∂(ε ρ u)/∂t + ∇·(ε ρ u u) = −ε ∇p + ∇·(ε μ ∇u) + ε ρ g + R,     R = −K_sl u + f_exp
//! ```
//!
//! `ε` is the void fraction (fluid volume fraction) per cell, `u` the interstitial velocity,
//! `p` the **full** pressure (its hydrostatic part `ρ g·x` included, since gravity is a body force
//! here), `K_sl ≥ 0` (kg m⁻³ s⁻¹) the implicit momentum-exchange coefficient per cell and
//! `f_exp` (N m⁻³) the explicit rest of the force of the particles on the fluid per unit cell
//! volume. In the seed's notation `R = −R_pf` (eq. 3 is the force on the particles). Because `p`
//! is the full pressure, a particle force `−V_p ∇p` already is the buoyancy in a fluid at rest.
//! The viscous term is the seed's `∇·(ε μ ∇u)` (no transpose part).
//!
//! # Discretisation
//!
//! Finite volume, staggered: `p`, `ε`, `K_sl`, `f_exp` at cell centres, velocity component `a` at
//! the faces normal to axis `a`. A face value of `ε` or `f_exp` is the mean of its two cells
//! (the adjacent cell on a boundary face); `K_f = ε_f²·½(K_L/ε_L² + K_R/ε_R²)`, so that a face
//! at a bed edge carries the pressure drop of its two half cells. Advection is first-order upwind ([`Advection::Upwind`],
//! the default) or central ([`Advection::Central`]) on the conservative flux `ε u u`; diffusion is
//! the 7-point central form. Time: first-order projection (Chorin, non-incremental) with
//!
//! 1. predictor `(ρ ε_f^{n+1}/Δt + K_f) u* = ρ ε_f^n u^n/Δt − ρ∇·(ε u u)^n + ∇·(ε μ ∇u)^n
//!    + ε_f^{n+1} ρ g + f_exp,f` (advection and diffusion explicit, `K_sl` implicit);
//! 2. pressure `∇·(ε_f² a_f ∇p) = ∇·(ε_f u*) + (ε^{n+1} − ε^n)/Δt` with
//!    `a_f = 1/(ρ ε_f/Δt + K_f)`, solved by preconditioned CG (MIC(0) or Jacobi, [`super::linear`]);
//! 3. correction `u = u* − a_f ε_f ∇p`, so that `(ε^{n+1} − ε^n)/Δt + ∇·(ε_f u) = r/V` per cell
//!    with `r` the CG residual (below the stated tolerance).
//!
//! The implicit `K_sl` in both the predictor and `a_f` keeps dense beds stable at any `K_sl Δt/ρ`.
//! A steady state of the scheme satisfies the discrete steady equations exactly (the pressure is
//! solved whole every step), which is what the Ergun and Poiseuille tests check.
//!
//! # Stability limits (checked before every step, [`Error::FluidUnstable`])
//!
//! * advective CFL `Δt Σ_a |u_a|/h_a` per cell (largest face value per axis) `≤ cfl_max`;
//! * viscous number `Δt D_f/(ρ ε_f^n)` per face, `D_f` the diagonal of the explicit diffusion
//!   operator (wall ghosts count twice) `≤ viscous_max` — the explicit update stays positive
//!   while `cfl + viscous ≤ 1`, which the defaults (0.5 + 0.5) keep;
//! * with central advection, `Δt |u|²/(2ν) ≤ 1` per cell (forward-Euler central advection).
//!
//! # Use from the coupling
//!
//! Per fluid step: compute `ε^{n+1}`, `K_sl` and `f_exp` per cell from the particles, call
//! [`FluidSolver::step`], then read [`FluidSolver::u_cell`], [`FluidSolver::grad_p_cell`]
//! (full pressure: `−V_p ∇p` includes buoyancy) and [`FluidSolver::eps`] for the particle
//! forces. Solid cells still need a valid `ε` entry (it is not used).
//!
//! ```
//! use tsubu_core::fluid::{Bc, Boundaries, FluidConfig, FluidInput, FluidSolver, Grid};
//! use tsubu_core::V3;
//!
//! let grid = Grid::new(V3::ZERO, V3::new(0.01, 0.01, 0.04), [2, 2, 8])?;
//! let bc = Boundaries {
//!     lo: [Bc::Periodic, Bc::Periodic, Bc::Inlet { superficial: 0.01 }],
//!     hi: [Bc::Periodic, Bc::Periodic, Bc::Outlet { pressure: 0.0 }],
//! };
//! let mut cfg = FluidConfig::new(grid, bc, 1.2, 1.8e-5);
//! cfg.gravity = V3::new(0.0, 0.0, -9.81);
//! let mut fluid = FluidSolver::new(&cfg)?;
//! let n = grid.cells();
//! let (eps, ksl, f_exp) = (vec![0.5; n], vec![100.0; n], vec![V3::ZERO; n]);
//! fluid.set_eps(&eps)?;
//! let input = FluidInput { eps: &eps, ksl: &ksl, f_exp: &f_exp };
//! let mut stats = fluid.step(1e-3, &input)?; // from rest: continuity gives u = U/ε at once
//! assert!((fluid.u_cell()[0].z - 0.02).abs() < 1e-9);
//! stats = fluid.step(1e-3, &input)?; // now steady: ∇p = −K U/ε² + ρ g in a uniform bed
//! assert!((fluid.grad_p_cell()[9].z - (-100.0 * 0.01 / 0.25 - 1.2 * 9.81)).abs() < 1e-6);
//! assert!(stats.pressure_residual <= stats.pressure_tolerance);
//! # Ok::<(), tsubu_core::Error>(())
//! ```
//!
//! # Determinism
//!
//! Sequential, every loop in flat index order (x fastest), every sum in that order; no
//! allocation inside [`FluidSolver::step`]. The results do not depend on the `rayon` feature.

use alloc::vec;
use alloc::vec::Vec;

use super::bc::{Bc, Boundaries};
use super::grid::Grid;
use super::linear::{face_dims, Operator, Pcg, Preconditioner, Stop};
use crate::error::{positive, Error, Result};
use crate::vec3::V3;

/// Discretisation of the advective term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Advection {
    /// First-order upwind (robust; the default for fluidised beds).
    #[default]
    Upwind,
    /// Second-order central (low cell Reynolds numbers only; adds the `Δt|u|²/(2ν) ≤ 1` check).
    Central,
}

/// Tolerance and iteration cap of the pressure solve.
///
/// The solve stops when `max_c |r_c|/V ≤ max(abs_tol, rel_tol · S)`, where `r_c` is the
/// residual of cell `c`'s continuity equation in m³/s (so `r_c/V` is the divergence error in
/// 1/s) and `S = max_c (Σ_faces |ε_f u*_f| A_f + |Δε| V/Δt)/V` the flux scale of the step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PressureSolver {
    /// Relative tolerance (default 1e-10).
    pub rel_tol: f64,
    /// Absolute tolerance in 1/s (default 0).
    pub abs_tol: f64,
    /// Iteration cap (default 5000). Reaching it is [`Error::NotConverged`].
    pub max_iter: u32,
    /// Preconditioner (default MIC(0)).
    pub preconditioner: Preconditioner,
}

impl Default for PressureSolver {
    fn default() -> Self {
        PressureSolver {
            rel_tol: 1e-10,
            abs_tol: 0.0,
            max_iter: 5000,
            preconditioner: Preconditioner::Mic,
        }
    }
}

/// Everything the fluid solver is created from.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FluidConfig {
    /// The grid.
    pub grid: Grid,
    /// Boundary conditions of the six box faces.
    pub bc: Boundaries,
    /// Fluid density ρ_f, kg/m³.
    pub density: f64,
    /// Dynamic viscosity μ, Pa s.
    pub viscosity: f64,
    /// Gravity, m/s² (a body force `ε ρ g`; `p` then carries the hydrostatic part).
    pub gravity: V3,
    /// Advection scheme.
    pub advection: Advection,
    /// Largest allowed advective CFL number (default 0.5).
    pub cfl_max: f64,
    /// Largest allowed viscous number (default 0.5; 1 is the positivity bound).
    pub viscous_max: f64,
    /// Pressure solve settings.
    pub pressure: PressureSolver,
}

impl FluidConfig {
    /// A configuration with no gravity, upwind advection and the default limits.
    pub fn new(grid: Grid, bc: Boundaries, density: f64, viscosity: f64) -> FluidConfig {
        FluidConfig {
            grid,
            bc,
            density,
            viscosity,
            gravity: V3::ZERO,
            advection: Advection::Upwind,
            cfl_max: 0.5,
            viscous_max: 0.5,
            pressure: PressureSolver::default(),
        }
    }
}

/// The per-cell fields the coupling hands to a step (all of length `grid.cells()`, flat index
/// order of [`Grid::index`]).
///
/// For a drag per unit cell volume `β (v̄_p − u)` on the fluid (β ≥ 0 summed over the cell's
/// particles), pass `ksl = β` and put `β v̄_p` (the β-weighted particle velocity) in `f_exp`,
/// together with any other explicit force on the fluid (lift, virtual mass). Model A: the
/// reactions of the particles' pressure-gradient force `−V_p∇p` and viscous-stress force are
/// **not** part of `R`; the fluid already carries them through `−ε∇p` and `∇·(εμ∇u)`.
#[derive(Clone, Copy, Debug)]
pub struct FluidInput<'a> {
    /// Void fraction at the end of the step, `ε^{n+1}`, in `(0, 1]`.
    pub eps: &'a [f64],
    /// Implicit exchange coefficient `K_sl ≥ 0`, kg m⁻³ s⁻¹ (the force on the fluid is
    /// `−K_sl u` per unit cell volume).
    pub ksl: &'a [f64],
    /// Explicit force on the fluid per unit cell volume, N/m³.
    pub f_exp: &'a [V3],
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepStats {
    /// CG iterations of the pressure solve.
    pub pressure_iterations: u32,
    /// Final pressure residual `max_c |r_c|/V`, 1/s (the continuity error per cell).
    pub pressure_residual: f64,
    /// The tolerance it was solved to, 1/s.
    pub pressure_tolerance: f64,
    /// Largest advective CFL number at the start of the step.
    pub cfl: f64,
    /// Largest viscous number of the step.
    pub viscous: f64,
    /// Volume flux into the box through its non-periodic faces, m³/s (≥ 0).
    pub inflow: f64,
    /// Volume flux out of the box through its non-periodic faces, m³/s (≥ 0).
    pub outflow: f64,
    /// Without an outlet: the net volume source `Σ_c (ε^n − ε^{n+1}) V/Δt + net inflow` (m³/s)
    /// that an incompressible fluid in a closed box cannot take; it is removed (spread evenly
    /// over the cells) before the pressure solve. 0 with an outlet.
    pub closed_defect: f64,
}

/// The persistent state of a [`FluidSolver`] (what a checkpoint must hold for a resumed run to
/// continue bit for bit): face velocities and fluxes, the void fraction `ε^n`, the pressure (the
/// warm start of the next solve), the cell outputs, the solid mask, time and step count. The
/// scratch buffers are not part of it (every step overwrites them before reading).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverState {
    pub u: [Vec<f64>; 3],
    pub flux: [Vec<f64>; 3],
    pub eps: Vec<f64>,
    pub p: Vec<f64>,
    pub u_cell: Vec<V3>,
    pub grad_p: Vec<V3>,
    pub solid: Vec<bool>,
    pub time: f64,
    pub steps: u64,
}

/// The fluid solver: state (face velocities, pressure, previous void fraction) and all scratch,
/// allocated at creation.
#[derive(Clone, Debug)]
pub struct FluidSolver {
    cfg: FluidConfig,
    /// Face velocities per axis (face layout of [`FluidSolver::face_index`]).
    u: [Vec<f64>; 3],
    /// Predictor / next velocities (scratch).
    us: [Vec<f64>; 3],
    /// Explicit advection+diffusion term per face (scratch), then `a_f ε_f` per face.
    ex: [Vec<f64>; 3],
    /// Face void fraction at the old and the new time (scratch).
    ef_old: [Vec<f64>; 3],
    ef_new: [Vec<f64>; 3],
    /// Face volume fluxes `ε_f u_f A` after the last step, m³/s.
    flux: [Vec<f64>; 3],
    /// Solid cells adjacent to each face (0, 1 or 2).
    face_solid: [Vec<u8>; 3],
    solid: Vec<bool>,
    eps_old: Vec<f64>,
    p: Vec<f64>,
    p_work: Vec<f64>,
    rhs: Vec<f64>,
    op: Operator,
    pcg: Pcg,
    u_cell: Vec<V3>,
    grad_p: Vec<V3>,
    time: f64,
    steps: u64,
}

#[inline]
fn comp(v: V3, a: usize) -> f64 {
    match a {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

/// Flat index of face `q` of axis `a`.
#[inline]
fn fidx(n: [u32; 3], a: usize, q: [usize; 3]) -> usize {
    let m = face_dims(n, a);
    q[0] + m[0] * (q[1] + m[1] * q[2])
}

#[inline]
fn cidx(n: [u32; 3], q: [usize; 3]) -> usize {
    q[0] + n[0] as usize * (q[1] + n[1] as usize * q[2])
}

/// Read-only view used by the momentum predictor.
struct View<'a> {
    n: [u32; 3],
    bc: &'a Boundaries,
    u: &'a [Vec<f64>; 3],
    face_solid: &'a [Vec<u8>; 3],
}

impl View<'_> {
    /// Value of component `a` at face coordinates `q` (`q[a]` a face index, the others cell
    /// indices), any one coordinate possibly one step out of range; `from` is the value of the
    /// face the step started from (for reflecting ghosts). Returns `(value, factor)` where
    /// `factor` is the weight of `from` in the difference `value − from` (2 for a no-slip
    /// ghost, 0 for a zero-gradient ghost, 1 otherwise).
    #[inline]
    fn nb(&self, a: usize, q: [i64; 3], from: f64) -> (f64, f64) {
        let mut r = [0usize; 3];
        for b in 0..3 {
            let nb = self.n[b] as i64;
            let lim = if b == a { nb + 1 } else { nb };
            let v = q[b];
            if v < 0 || v >= lim {
                if b == a {
                    // Only periodic axes step past the end along a (face -1 is face n-1).
                    let w = if v < 0 { v + nb } else { v - nb };
                    r[b] = w as usize;
                    continue;
                }
                let side = if v < 0 { 0 } else { 1 };
                match self.bc.get(b, side) {
                    Bc::Periodic => {
                        r[b] = if v < 0 { (nb - 1) as usize } else { 0 };
                    }
                    Bc::Wall { velocity } => {
                        return (2.0 * comp(velocity, a) - from, 2.0);
                    }
                    Bc::Inlet { .. } => return (-from, 2.0),
                    Bc::Outlet { .. } => return (from, 0.0),
                }
            } else {
                r[b] = v as usize;
            }
        }
        let f = fidx(self.n, a, r);
        if self.face_solid[a][f] == 2 {
            return (-from, 2.0);
        }
        (self.u[a][f], 1.0)
    }
}

impl FluidSolver {
    /// A fluid at rest with `ε = 1` everywhere, no solid cells, `p = 0`.
    ///
    /// Errors: non-positive or non-finite density, negative or non-finite viscosity, non-finite
    /// gravity, limits `≤ 0`, a tolerance `< 0` (or both 0), an iteration cap of 0, and the
    /// boundary errors of [`Boundaries::validate`].
    pub fn new(cfg: &FluidConfig) -> Result<FluidSolver> {
        positive("fluid density", cfg.density)?;
        if !cfg.viscosity.is_finite() || cfg.viscosity < 0.0 {
            return Err(Error::InvalidParameter {
                what: "fluid viscosity",
                value: cfg.viscosity,
                valid: ">= 0 and finite",
            });
        }
        if !cfg.gravity.is_finite() {
            return Err(Error::NonFinite {
                field: "fluid gravity",
                id: None,
            });
        }
        positive("fluid cfl_max", cfg.cfl_max)?;
        positive("fluid viscous_max", cfg.viscous_max)?;
        let ps = cfg.pressure;
        for (w, v) in [
            ("fluid pressure rel_tol", ps.rel_tol),
            ("fluid pressure abs_tol", ps.abs_tol),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::InvalidParameter {
                    what: w,
                    value: v,
                    valid: ">= 0 and finite",
                });
            }
        }
        if ps.rel_tol == 0.0 && ps.abs_tol == 0.0 {
            return Err(Error::InvalidParameter {
                what: "fluid pressure tolerance (rel_tol and abs_tol both 0)",
                value: 0.0,
                valid: "rel_tol > 0 or abs_tol > 0",
            });
        }
        if ps.max_iter == 0 {
            return Err(Error::InvalidParameter {
                what: "fluid pressure max_iter",
                value: 0.0,
                valid: ">= 1",
            });
        }
        let g = cfg.grid;
        let h = g.h.to_array();
        cfg.bc.validate([
            h[1] * h[2] * g.n[1] as f64 * g.n[2] as f64,
            h[0] * h[2] * g.n[0] as f64 * g.n[2] as f64,
            h[0] * h[1] * g.n[0] as f64 * g.n[1] as f64,
        ])?;
        let cells = g.cells();
        let nf = |a: usize| {
            let m = face_dims(g.n, a);
            m[0] * m[1] * m[2]
        };
        let f3 = || [vec![0.0; nf(0)], vec![0.0; nf(1)], vec![0.0; nf(2)]];
        let periodic = [cfg.bc.periodic(0), cfg.bc.periodic(1), cfg.bc.periodic(2)];
        let mut s = FluidSolver {
            cfg: *cfg,
            u: f3(),
            us: f3(),
            ex: f3(),
            ef_old: f3(),
            ef_new: f3(),
            flux: f3(),
            face_solid: [vec![0; nf(0)], vec![0; nf(1)], vec![0; nf(2)]],
            solid: vec![false; cells],
            eps_old: vec![1.0; cells],
            p: vec![0.0; cells],
            p_work: vec![0.0; cells],
            rhs: vec![0.0; cells],
            op: Operator::new(g.n, periodic),
            pcg: Pcg::new(cells),
            u_cell: vec![V3::ZERO; cells],
            grad_p: vec![V3::ZERO; cells],
            time: 0.0,
            steps: 0,
        };
        s.apply_fixed_faces();
        s.refresh_outputs();
        Ok(s)
    }

    /// The configuration.
    pub fn config(&self) -> &FluidConfig {
        &self.cfg
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.cfg.grid
    }

    /// Time advanced so far, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// A copy of the persistent state (see [`SolverState`]).
    pub fn save_state(&self) -> SolverState {
        SolverState {
            u: self.u.clone(),
            flux: self.flux.clone(),
            eps: self.eps_old.clone(),
            p: self.p.clone(),
            u_cell: self.u_cell.clone(),
            grad_p: self.grad_p.clone(),
            solid: self.solid.clone(),
            time: self.time,
            steps: self.steps,
        }
    }

    /// Restore a state saved by [`FluidSolver::save_state`] of a solver with the same
    /// configuration. Checked: every field's length (`FieldLength`), finite numbers
    /// (`NonFinite`), `ε` in `(0, 1]` (`InvalidParameter`); on error the solver is unchanged.
    pub fn restore_state(&mut self, s: &SolverState) -> Result<()> {
        let cells = self.cfg.grid.cells();
        let len = |field: &'static str, len: usize, expected: usize| -> Result<()> {
            if len == expected {
                Ok(())
            } else {
                Err(Error::FieldLength {
                    field,
                    len: len as u64,
                    expected: expected as u64,
                })
            }
        };
        for a in 0..3 {
            len(
                "fluid state: face velocities",
                s.u[a].len(),
                self.u[a].len(),
            )?;
            len(
                "fluid state: face fluxes",
                s.flux[a].len(),
                self.flux[a].len(),
            )?;
        }
        len("fluid state: pressure", s.p.len(), cells)?;
        len("fluid state: cell velocities", s.u_cell.len(), cells)?;
        len("fluid state: pressure gradient", s.grad_p.len(), cells)?;
        len("fluid state: solid mask", s.solid.len(), cells)?;
        check_eps(&s.eps, cells)?;
        let finite =
            s.u.iter()
                .chain(s.flux.iter())
                .all(|v| v.iter().all(|x| x.is_finite()))
                && s.p.iter().all(|x| x.is_finite())
                && s.u_cell
                    .iter()
                    .chain(s.grad_p.iter())
                    .all(|v| v.is_finite())
                && s.time.is_finite();
        if !finite {
            return Err(Error::NonFinite {
                field: "fluid state (velocity, flux, pressure or time)",
                id: None,
            });
        }
        if s.solid != self.solid {
            self.set_solid(&s.solid)?;
        }
        for a in 0..3 {
            self.u[a].copy_from_slice(&s.u[a]);
            self.flux[a].copy_from_slice(&s.flux[a]);
        }
        self.eps_old.copy_from_slice(&s.eps);
        self.p.copy_from_slice(&s.p);
        self.u_cell.copy_from_slice(&s.u_cell);
        self.grad_p.copy_from_slice(&s.grad_p);
        self.time = s.time;
        self.steps = s.steps;
        Ok(())
    }

    /// Number of faces normal to axis `a` (`(n_a + 1)·n_b·n_c`).
    pub fn face_count(&self, a: usize) -> usize {
        let m = face_dims(self.cfg.grid.n, a);
        m[0] * m[1] * m[2]
    }

    /// Flat index of face `(i, j, k)` normal to axis `a`: the lower face (along `a`) of cell
    /// `(i, j, k)`, `i + mx·(j + my·k)` with `m = n + e_a` (so `i` runs to `nx` for `a = 0`).
    /// On a periodic axis face `n_a` is the same face as face 0 (it holds the same values).
    pub fn face_index(&self, a: usize, i: u32, j: u32, k: u32) -> usize {
        fidx(self.cfg.grid.n, a, [i as usize, j as usize, k as usize])
    }

    /// Centre of face `(i, j, k)` normal to axis `a`.
    pub fn face_centre(&self, a: usize, i: u32, j: u32, k: u32) -> V3 {
        let g = &self.cfg.grid;
        let c = g.centre(i.min(g.n[0] - 1), j.min(g.n[1] - 1), k.min(g.n[2] - 1));
        let mut x = c.to_array();
        let q = [i, j, k];
        let lo = g.lo.to_array();
        let h = g.h.to_array();
        x[a] = lo[a] + q[a] as f64 * h[a];
        V3::from_array(x)
    }

    /// Interstitial face velocities normal to axis `a`, m/s (face layout of
    /// [`FluidSolver::face_index`]).
    pub fn u_face(&self, a: usize) -> &[f64] {
        &self.u[a]
    }

    /// Volume fluxes `ε_f u_f A` through the faces normal to axis `a` after the last step, m³/s,
    /// positive along `+a` (face layout of [`FluidSolver::face_index`]).
    pub fn flux(&self, a: usize) -> &[f64] {
        &self.flux[a]
    }

    /// Cell-centred interstitial velocity (mean of the two faces per axis), flat cell order.
    pub fn u_cell(&self) -> &[V3] {
        &self.u_cell
    }

    /// Cell-centred full pressure (hydrostatic part included), Pa, flat cell order. Outlets fix
    /// its level; without an outlet it has zero mean over the fluid cells.
    pub fn p(&self) -> &[f64] {
        &self.p
    }

    /// Cell-centred gradient of the full pressure, Pa/m, flat cell order: per axis the mean of
    /// the two face gradients `(p_R − p_L)/h`; a wall, inlet or solid face has none, so the cell
    /// takes the other face's (0 if neither has one); an outlet face uses `p_out` at distance
    /// `h/2`. In a fluid at rest it is `ρ_f g`, so `−V_p ∇p` is the buoyancy.
    pub fn grad_p_cell(&self) -> &[V3] {
        &self.grad_p
    }

    /// Void fraction of the last step (`ε^n` for the next one), flat cell order.
    pub fn eps(&self) -> &[f64] {
        &self.eps_old
    }

    /// Solid mask, flat cell order.
    pub fn solid(&self) -> &[bool] {
        &self.solid
    }

    /// Set the void fraction of the current state (`ε^n` of the next step) without a step, e.g.
    /// the initial bed. Values must be finite and in `(0, 1]`.
    pub fn set_eps(&mut self, eps: &[f64]) -> Result<()> {
        check_eps(eps, self.cfg.grid.cells())?;
        self.eps_old.copy_from_slice(eps);
        self.apply_fixed_faces();
        self.refresh_outputs();
        Ok(())
    }

    /// Mark solid cells (`true` = solid) inside the box. Every face of a solid cell is a no-slip
    /// wall at rest; its velocity and pressure are 0 and it takes no part in the pressure
    /// equation. A face between a solid and a fluid cell has zero normal velocity; a tangential
    /// velocity next to a solid cell sees a no-slip ghost (`−u`) when both cells of the
    /// neighbouring face are solid, so a layer of solid cells is the same as a wall at its
    /// surface. Can be called between steps.
    #[allow(clippy::needless_range_loop)]
    pub fn set_solid(&mut self, mask: &[bool]) -> Result<()> {
        let cells = self.cfg.grid.cells();
        if mask.len() != cells {
            return Err(Error::FieldLength {
                field: "fluid solid mask",
                len: mask.len() as u64,
                expected: cells as u64,
            });
        }
        self.solid.copy_from_slice(mask);
        let n = self.cfg.grid.n;
        let periodic = [
            self.cfg.bc.periodic(0),
            self.cfg.bc.periodic(1),
            self.cfg.bc.periodic(2),
        ];
        for a in 0..3 {
            let m = face_dims(n, a);
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let f = fidx(n, a, q);
                        let (l, r) = face_cells(n, periodic, a, q);
                        let mut cnt = 0u8;
                        if let Some(l) = l {
                            cnt += mask[l] as u8;
                        }
                        if let Some(r) = r {
                            cnt += mask[r] as u8;
                        }
                        self.face_solid[a][f] = cnt;
                        if cnt > 0 {
                            self.u[a][f] = 0.0;
                        }
                    }
                }
            }
        }
        for c in 0..cells {
            if mask[c] {
                self.p[c] = 0.0;
            }
        }
        self.apply_fixed_faces();
        self.refresh_outputs();
        Ok(())
    }

    /// Set the velocity from a function of position, sampled at the face centres (component `a`
    /// on the faces normal to `a`). Faces fixed by a boundary or a solid cell keep their values.
    /// Errors on a non-finite value.
    pub fn set_velocity<F: FnMut(V3) -> V3>(&mut self, mut f: F) -> Result<()> {
        let n = self.cfg.grid.n;
        for a in 0..3 {
            let m = face_dims(n, a);
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let fi = fidx(n, a, q);
                        if self.face_solid[a][fi] > 0 {
                            continue;
                        }
                        let x = self.face_centre(a, i as u32, j as u32, k as u32);
                        let v = comp(f(x), a);
                        if !v.is_finite() {
                            return Err(Error::NonFinite {
                                field: "fluid initial velocity",
                                id: None,
                            });
                        }
                        self.u[a][fi] = v;
                    }
                }
            }
        }
        self.apply_fixed_faces();
        self.refresh_outputs();
        Ok(())
    }

    /// Boundary faces fixed by walls and inlets (using `eps_old`), solid faces, periodic copies.
    fn apply_fixed_faces(&mut self) {
        let n = self.cfg.grid.n;
        let bc = self.cfg.bc;
        for a in 0..3 {
            let m = face_dims(n, a);
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let f = fidx(n, a, q);
                        if self.face_solid[a][f] > 0 {
                            self.u[a][f] = 0.0;
                            continue;
                        }
                        if bc.periodic(a) {
                            if q[a] == n[a] as usize {
                                let mut q0 = q;
                                q0[a] = 0;
                                self.u[a][f] = self.u[a][fidx(n, a, q0)];
                            }
                            continue;
                        }
                        let side = if q[a] == 0 {
                            0
                        } else if q[a] == n[a] as usize {
                            1
                        } else {
                            continue;
                        };
                        let mut qc = q;
                        if side == 1 {
                            qc[a] -= 1;
                        }
                        let e = self.eps_old[cidx(n, qc)];
                        match bc.get(a, side) {
                            Bc::Wall { .. } => self.u[a][f] = 0.0,
                            Bc::Inlet { superficial } => {
                                let s = if side == 0 { 1.0 } else { -1.0 };
                                self.u[a][f] = s * superficial / e;
                            }
                            _ => {}
                        }
                    }
                }
            }
        }
        self.compute_flux_from(true);
    }

    /// `flux = ε_f u A` from `u` and the face void fraction of `eps_old`.
    fn compute_flux_from(&mut self, fill_ef: bool) {
        let g = self.cfg.grid;
        let n = g.n;
        let h = g.h.to_array();
        let periodic = [
            self.cfg.bc.periodic(0),
            self.cfg.bc.periodic(1),
            self.cfg.bc.periodic(2),
        ];
        if fill_ef {
            face_eps(n, periodic, &self.eps_old, &mut self.ef_old);
        }
        for a in 0..3 {
            let area = h[(a + 1) % 3] * h[(a + 2) % 3];
            for f in 0..self.u[a].len() {
                self.flux[a][f] = self.ef_old[a][f] * self.u[a][f] * area;
            }
        }
    }

    /// Cell velocity and pressure gradient from `u` and `p`.
    fn refresh_outputs(&mut self) {
        let g = self.cfg.grid;
        let n = g.n;
        let h = g.h.to_array();
        let bc = self.cfg.bc;
        for k in 0..n[2] as usize {
            for j in 0..n[1] as usize {
                for i in 0..n[0] as usize {
                    let q = [i, j, k];
                    let c = cidx(n, q);
                    if self.solid[c] {
                        self.u_cell[c] = V3::ZERO;
                        self.grad_p[c] = V3::ZERO;
                        continue;
                    }
                    let mut uc = [0.0; 3];
                    let mut gp = [0.0; 3];
                    for a in 0..3 {
                        let fl = fidx(n, a, q);
                        let mut qh = q;
                        qh[a] += 1;
                        let fh = fidx(n, a, qh);
                        uc[a] = 0.5 * (self.u[a][fl] + self.u[a][fh]);
                        // Face gradients where the face has one.
                        let mut sum = 0.0;
                        let mut cnt = 0u32;
                        for side in 0..2 {
                            let f = if side == 0 { fl } else { fh };
                            if self.face_solid[a][f] > 0 {
                                continue;
                            }
                            let at_end = if side == 0 {
                                q[a] == 0
                            } else {
                                q[a] + 1 == n[a] as usize
                            };
                            if at_end {
                                match bc.get(a, side) {
                                    Bc::Periodic => {
                                        if n[a] == 1 {
                                            continue;
                                        }
                                    }
                                    Bc::Outlet { pressure } => {
                                        let d = (self.p[c] - pressure) / (0.5 * h[a]);
                                        sum += if side == 0 { d } else { -d };
                                        cnt += 1;
                                        continue;
                                    }
                                    _ => continue,
                                }
                            }
                            let mut qn = q;
                            let na = n[a] as usize;
                            qn[a] = if side == 0 {
                                (q[a] + na - 1) % na
                            } else {
                                (q[a] + 1) % na
                            };
                            let pn = self.p[cidx(n, qn)];
                            sum += if side == 0 {
                                (self.p[c] - pn) / h[a]
                            } else {
                                (pn - self.p[c]) / h[a]
                            };
                            cnt += 1;
                        }
                        gp[a] = if cnt == 2 {
                            0.5 * sum
                        } else if cnt == 1 {
                            sum
                        } else {
                            0.0
                        };
                    }
                    self.u_cell[c] = V3::from_array(uc);
                    self.grad_p[c] = V3::from_array(gp);
                }
            }
        }
    }

    /// Cell-centred divergence of the viscous stress, `μ∇²u` (N/m³, incompressible form, no `ε`),
    /// into `out` (flat cell order), for the particle viscous-stress force `−V_p ∇·τ` of model A.
    /// Per component the mean of the 7-point Laplacian at the cell's two faces normal to it,
    /// with the solver's ghost rules (a face fixed by a wall, inlet or solid cell has none, and
    /// the other face's value is used; 0 if neither). Solid cells get 0.
    /// Errors: `out` of the wrong length.
    pub fn div_tau_cell(&self, out: &mut [V3]) -> Result<()> {
        let g = self.cfg.grid;
        let cells = g.cells();
        if out.len() != cells {
            return Err(Error::FieldLength {
                field: "fluid div_tau_cell output",
                len: out.len() as u64,
                expected: cells as u64,
            });
        }
        let n = g.n;
        let h = g.h.to_array();
        let mu = self.cfg.viscosity;
        let periodic = [
            self.cfg.bc.periodic(0),
            self.cfg.bc.periodic(1),
            self.cfg.bc.periodic(2),
        ];
        let view = View {
            n,
            bc: &self.cfg.bc,
            u: &self.u,
            face_solid: &self.face_solid,
        };
        let lap = |a: usize, q: [usize; 3]| -> Option<f64> {
            let f = fidx(n, a, q);
            let na = n[a] as usize;
            let solved = self.face_solid[a][f] == 0
                && if periodic[a] {
                    true
                } else {
                    q[a] > 0 && q[a] < na
                };
            if !solved {
                return None;
            }
            let u0 = self.u[a][f];
            let qi = [q[0] as i64, q[1] as i64, q[2] as i64];
            let mut s = 0.0;
            for b in 0..3 {
                let (mut qp, mut qm) = (qi, qi);
                qp[b] += 1;
                qm[b] -= 1;
                if b == a && periodic[a] && q[a] == na {
                    // The periodic copy of face 0: its upper neighbour is face 1.
                    qp[b] = 1;
                }
                let (up, _) = view.nb(a, qp, u0);
                let (um, _) = view.nb(a, qm, u0);
                s += (up - u0 - (u0 - um)) / (h[b] * h[b]);
            }
            Some(mu * s)
        };
        for k in 0..n[2] as usize {
            for j in 0..n[1] as usize {
                for i in 0..n[0] as usize {
                    let q = [i, j, k];
                    let c = cidx(n, q);
                    if self.solid[c] {
                        out[c] = V3::ZERO;
                        continue;
                    }
                    let mut d = [0.0; 3];
                    for (a, da) in d.iter_mut().enumerate() {
                        let mut qh = q;
                        qh[a] += 1;
                        *da = match (lap(a, q), lap(a, qh)) {
                            (Some(x), Some(y)) => 0.5 * (x + y),
                            (Some(x), None) | (None, Some(x)) => x,
                            (None, None) => 0.0,
                        };
                    }
                    out[c] = V3::from_array(d);
                }
            }
        }
        Ok(())
    }

    /// The largest `dt` the stability checks of the next [`FluidSolver::step`] accept for the
    /// current state: the minimum of `cfl_max / max_c Σ_a |u_a|/h_a`, `viscous_max · ρ ε_f /
    /// max_f (μ D_f/μ)` (the viscous number, computed with the current void fraction, i.e. as
    /// if `ε` did not change) and, with central advection, `2ν / max_c |u|²`.
    /// `f64::INFINITY` when nothing limits (fluid at rest with `μ = 0`).
    pub fn stable_dt(&self) -> f64 {
        let g = self.cfg.grid;
        let n = g.n;
        let h = g.h.to_array();
        let rho = self.cfg.density;
        let mu = self.cfg.viscosity;
        let mut dt = f64::INFINITY;
        let mut u2max = 0.0f64;
        for k in 0..n[2] as usize {
            for j in 0..n[1] as usize {
                for i in 0..n[0] as usize {
                    let q = [i, j, k];
                    let (mut c, mut u2) = (0.0, 0.0);
                    for a in 0..3 {
                        let mut qh = q;
                        qh[a] += 1;
                        let v = self.u[a][fidx(n, a, q)]
                            .abs()
                            .max(self.u[a][fidx(n, a, qh)].abs());
                        c += v / h[a];
                        u2 += v * v;
                    }
                    if c > 0.0 {
                        dt = dt.min(self.cfg.cfl_max / c);
                    }
                    u2max = u2max.max(u2);
                }
            }
        }
        if self.cfg.advection == Advection::Central && u2max > 0.0 {
            dt = dt.min(2.0 * mu / rho / u2max);
        }
        if mu > 0.0 {
            let periodic = [
                self.cfg.bc.periodic(0),
                self.cfg.bc.periodic(1),
                self.cfg.bc.periodic(2),
            ];
            let view = View {
                n,
                bc: &self.cfg.bc,
                u: &self.u,
                face_solid: &self.face_solid,
            };
            for a in 0..3 {
                let m = face_dims(n, a);
                let na = n[a] as usize;
                for k in 0..m[2] {
                    for j in 0..m[1] {
                        for i in 0..m[0] {
                            let q = [i, j, k];
                            let f = fidx(n, a, q);
                            let solved = self.face_solid[a][f] == 0
                                && if periodic[a] {
                                    q[a] < na
                                } else {
                                    q[a] > 0 && q[a] < na
                                };
                            if !solved {
                                continue;
                            }
                            let mut ql = q;
                            ql[a] = if q[a] == 0 { na - 1 } else { q[a] - 1 };
                            let qi = [q[0] as i64, q[1] as i64, q[2] as i64];
                            let mut diag = 0.0;
                            for b in 0..3 {
                                let (mut qp, mut qm) = (qi, qi);
                                qp[b] += 1;
                                qm[b] -= 1;
                                let (_, fp) = view.nb(a, qp, 0.0);
                                let (_, fm) = view.nb(a, qm, 0.0);
                                let (ep, em) = if b == a {
                                    (self.eps_old[cidx(n, q)], self.eps_old[cidx(n, ql)])
                                } else {
                                    let mut lq = ql;
                                    let mut rq = q;
                                    let lo = 0.5
                                        * (self.ef_old[b][fidx(n, b, lq)]
                                            + self.ef_old[b][fidx(n, b, rq)]);
                                    lq[b] += 1;
                                    rq[b] += 1;
                                    let hi = 0.5
                                        * (self.ef_old[b][fidx(n, b, lq)]
                                            + self.ef_old[b][fidx(n, b, rq)]);
                                    (hi, lo)
                                };
                                diag += (ep * fp + em * fm) / (h[b] * h[b]);
                            }
                            if diag > 0.0 {
                                let lim =
                                    self.cfg.viscous_max * rho * self.ef_old[a][f] / (mu * diag);
                                dt = dt.min(lim);
                            }
                        }
                    }
                }
            }
        }
        dt
    }

    /// Advance the fluid by `dt` with the coupling fields `input` (`ε^{n+1}`, `K_sl`, `f_exp`).
    ///
    /// Errors (the state is then unchanged): a non-positive or non-finite `dt`; a field of the
    /// wrong length ([`Error::FieldLength`]); a non-finite entry ([`Error::NonFinite`]); `ε`
    /// outside `(0, 1]` or `K_sl < 0` ([`Error::InvalidParameter`]); a stability limit exceeded
    /// ([`Error::FluidUnstable`], with the number, the limit and the cell); the pressure solve
    /// not converging within its cap ([`Error::NotConverged`]).
    pub fn step(&mut self, dt: f64, input: &FluidInput<'_>) -> Result<StepStats> {
        positive("fluid time step", dt)?;
        let g = self.cfg.grid;
        let n = g.n;
        let cells = g.cells();
        check_eps(input.eps, cells)?;
        if input.ksl.len() != cells {
            return Err(Error::FieldLength {
                field: "fluid ksl",
                len: input.ksl.len() as u64,
                expected: cells as u64,
            });
        }
        if input.f_exp.len() != cells {
            return Err(Error::FieldLength {
                field: "fluid f_exp",
                len: input.f_exp.len() as u64,
                expected: cells as u64,
            });
        }
        for &k in input.ksl {
            if !k.is_finite() {
                return Err(Error::NonFinite {
                    field: "fluid ksl",
                    id: None,
                });
            }
            if k < 0.0 {
                return Err(Error::InvalidParameter {
                    what: "fluid ksl (implicit exchange coefficient)",
                    value: k,
                    valid: ">= 0 and finite",
                });
            }
        }
        for f in input.f_exp {
            if !f.is_finite() {
                return Err(Error::NonFinite {
                    field: "fluid f_exp",
                    id: None,
                });
            }
        }
        let mut stats = StepStats::default();
        let rho = self.cfg.density;
        let mu = self.cfg.viscosity;
        let h = g.h.to_array();
        let vol = g.cell_volume();
        let bc = self.cfg.bc;
        let periodic = [bc.periodic(0), bc.periodic(1), bc.periodic(2)];
        let grav = self.cfg.gravity.to_array();

        // 1. Stability: advective CFL (and the central-advection number) per cell.
        let nu = mu / rho;
        let mut cfl_max = (0.0f64, [0u32; 3]);
        let mut cen_max = (0.0f64, [0u32; 3]);
        for k in 0..n[2] as usize {
            for j in 0..n[1] as usize {
                for i in 0..n[0] as usize {
                    let q = [i, j, k];
                    let mut c = 0.0;
                    let mut u2 = 0.0;
                    for a in 0..3 {
                        let mut qh = q;
                        qh[a] += 1;
                        let v = self.u[a][fidx(n, a, q)]
                            .abs()
                            .max(self.u[a][fidx(n, a, qh)].abs());
                        c += v * dt / h[a];
                        u2 += v * v;
                    }
                    let ijk = [i as u32, j as u32, k as u32];
                    if c > cfl_max.0 || c.is_nan() {
                        cfl_max = (c, ijk);
                    }
                    let cn = if u2 > 0.0 { u2 * dt / (2.0 * nu) } else { 0.0 };
                    if cn > cen_max.0 || cn.is_nan() {
                        cen_max = (cn, ijk);
                    }
                }
            }
        }
        stats.cfl = cfl_max.0;
        if cfl_max.0.is_nan() || cfl_max.0 > self.cfg.cfl_max {
            return Err(Error::FluidUnstable {
                what: "advective CFL number dt·Σ|u_a|/h_a",
                value: cfl_max.0,
                limit: self.cfg.cfl_max,
                dt,
                cell: cfl_max.1,
            });
        }
        if self.cfg.advection == Advection::Central && (cen_max.0.is_nan() || cen_max.0 > 1.0) {
            return Err(Error::FluidUnstable {
                what: "central-advection number dt·|u|²/(2ν)",
                value: cen_max.0,
                limit: 1.0,
                dt,
                cell: cen_max.1,
            });
        }

        // 2. Face void fractions.
        face_eps(n, periodic, &self.eps_old, &mut self.ef_old);
        face_eps(n, periodic, input.eps, &mut self.ef_new);

        // 3. Predictor.
        let central = self.cfg.advection == Advection::Central;
        let mut visc_max = (0.0f64, [0u32; 3]);
        {
            let view = View {
                n,
                bc: &bc,
                u: &self.u,
                face_solid: &self.face_solid,
            };
            for a in 0..3 {
                let m = face_dims(n, a);
                let na = n[a] as usize;
                for k in 0..m[2] {
                    for j in 0..m[1] {
                        for i in 0..m[0] {
                            let q = [i, j, k];
                            let f = fidx(n, a, q);
                            self.ex[a][f] = 0.0;
                            if self.face_solid[a][f] > 0 {
                                self.us[a][f] = 0.0;
                                continue;
                            }
                            let boundary = !periodic[a] && (q[a] == 0 || q[a] == na);
                            if boundary || (periodic[a] && q[a] == na) {
                                // Boundary faces and the periodic copy: later.
                                continue;
                            }
                            // Interior (or periodic) face: cells L and R along a.
                            let mut ql = q;
                            ql[a] = if q[a] == 0 { na - 1 } else { q[a] - 1 };
                            let cl = cidx(n, ql);
                            let cr = cidx(n, q);
                            let u0 = self.u[a][f];
                            let qi = [q[0] as i64, q[1] as i64, q[2] as i64];
                            let mut adv = 0.0;
                            let mut dif = 0.0;
                            let mut diag = 0.0;
                            for b in 0..3 {
                                let (mut qp, mut qm) = (qi, qi);
                                qp[b] += 1;
                                qm[b] -= 1;
                                let (up, fp) = view.nb(a, qp, u0);
                                let (um, fm) = view.nb(a, qm, u0);
                                // Mass fluxes (superficial) and eps on the CV faces.
                                let (mp, mm, ep, em);
                                if b == a {
                                    ep = self.eps_old[cr];
                                    em = self.eps_old[cl];
                                    mp = ep * 0.5 * (u0 + up);
                                    mm = em * 0.5 * (um + u0);
                                } else {
                                    // Faces of axis b of cells L and R: lower (q[b]) and
                                    // upper (q[b]+1).
                                    let mut lq = ql;
                                    let mut rq = q;
                                    let fl_lo = fidx(n, b, lq);
                                    let fr_lo = fidx(n, b, rq);
                                    lq[b] += 1;
                                    rq[b] += 1;
                                    let fl_hi = fidx(n, b, lq);
                                    let fr_hi = fidx(n, b, rq);
                                    let e_b = &self.ef_old[b];
                                    let u_b = &self.u[b];
                                    ep = 0.5 * (e_b[fl_hi] + e_b[fr_hi]);
                                    em = 0.5 * (e_b[fl_lo] + e_b[fr_lo]);
                                    mp = 0.5 * (e_b[fl_hi] * u_b[fl_hi] + e_b[fr_hi] * u_b[fr_hi]);
                                    mm = 0.5 * (e_b[fl_lo] * u_b[fl_lo] + e_b[fr_lo] * u_b[fr_lo]);
                                }
                                let (php, phm) = if central {
                                    (0.5 * (u0 + up), 0.5 * (um + u0))
                                } else {
                                    (
                                        if mp >= 0.0 { u0 } else { up },
                                        if mm >= 0.0 { um } else { u0 },
                                    )
                                };
                                adv += (mp * php - mm * phm) / h[b];
                                let ih2 = 1.0 / (h[b] * h[b]);
                                dif += (ep * (up - u0) - em * (u0 - um)) * ih2;
                                diag += (ep * fp + em * fm) * ih2;
                            }
                            let e_old = self.ef_old[a][f];
                            let e_new = self.ef_new[a][f];
                            let vn = dt * mu * diag / (rho * e_old);
                            if vn > visc_max.0 || vn.is_nan() {
                                visc_max = (vn, [q[0] as u32, q[1] as u32, q[2] as u32]);
                            }
                            let exp = -rho * adv + mu * dif;
                            self.ex[a][f] = exp;
                            let kf = face_k(input.ksl, input.eps, e_new, cl, cr);
                            let ff = 0.5 * (comp(input.f_exp[cl], a) + comp(input.f_exp[cr], a));
                            let num = rho * e_old * u0 / dt + exp + e_new * rho * grav[a] + ff;
                            self.us[a][f] = num / (rho * e_new / dt + kf);
                        }
                    }
                }
            }
        }
        stats.viscous = visc_max.0;
        if visc_max.0.is_nan() || visc_max.0 > self.cfg.viscous_max {
            return Err(Error::FluidUnstable {
                what: "viscous number dt·D/(ρ ε) (face; D the explicit diffusion diagonal)",
                value: visc_max.0,
                limit: self.cfg.viscous_max,
                dt,
                cell: visc_max.1,
            });
        }
        // Boundary faces (walls, inlets, outlets) and periodic copies.
        for a in 0..3 {
            let m = face_dims(n, a);
            let na = n[a] as usize;
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let f = fidx(n, a, q);
                        if self.face_solid[a][f] > 0 {
                            continue;
                        }
                        if periodic[a] {
                            if q[a] == na {
                                let mut q0 = q;
                                q0[a] = 0;
                                self.us[a][f] = self.us[a][fidx(n, a, q0)];
                                self.ex[a][f] = self.ex[a][fidx(n, a, q0)];
                            }
                            continue;
                        }
                        let side = if q[a] == 0 {
                            0
                        } else if q[a] == na {
                            1
                        } else {
                            continue;
                        };
                        let mut qc = q;
                        let mut qin = q;
                        if side == 1 {
                            qc[a] -= 1;
                            qin[a] = na.saturating_sub(1);
                        } else {
                            qin[a] = 1;
                        }
                        let c = cidx(n, qc);
                        let e_new = input.eps[c];
                        match bc.get(a, side) {
                            Bc::Wall { .. } => self.us[a][f] = 0.0,
                            Bc::Inlet { superficial } => {
                                let s = if side == 0 { 1.0 } else { -1.0 };
                                self.us[a][f] = s * superficial / e_new;
                            }
                            Bc::Outlet { .. } => {
                                // Zero-gradient: the explicit term of the adjacent interior face.
                                let fin = fidx(n, a, qin);
                                let exp = if na >= 2 && self.face_solid[a][fin] == 0 {
                                    self.ex[a][fin]
                                } else {
                                    0.0
                                };
                                let e_old = self.eps_old[c];
                                let num = rho * e_old * self.u[a][f] / dt
                                    + exp
                                    + e_new * rho * grav[a]
                                    + comp(input.f_exp[c], a);
                                self.us[a][f] = num / (rho * e_new / dt + input.ksl[c]);
                            }
                            Bc::Periodic => {}
                        }
                    }
                }
            }
        }

        // 4. Pressure equation: coefficients, right-hand side.
        for c in 0..cells {
            self.op.diag[c] = 0.0;
            self.op.active[c] = !self.solid[c];
            self.rhs[c] = if self.solid[c] {
                0.0
            } else {
                -(input.eps[c] - self.eps_old[c]) * vol / dt
            };
        }
        // Per-cell flux scale (for the relative tolerance), accumulated in p_work first.
        for c in 0..cells {
            self.p_work[c] = if self.solid[c] {
                0.0
            } else {
                ((input.eps[c] - self.eps_old[c]) * vol / dt).abs()
            };
        }
        let mut dirichlet = false;
        for a in 0..3 {
            let m = face_dims(n, a);
            let na = n[a] as usize;
            let area = h[(a + 1) % 3] * h[(a + 2) % 3];
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let f = fidx(n, a, q);
                        self.op.c[a][f] = 0.0;
                        let (l, r) = face_cells(n, periodic, a, q);
                        let skip_copy = periodic[a] && q[a] == na;
                        // Face void fraction at the new time and a_f ε_f.
                        let e_new = self.ef_new[a][f];
                        let mut af_e = 0.0;
                        if self.face_solid[a][f] == 0 {
                            let kf = match (l, r) {
                                (Some(l), Some(r)) => face_k(input.ksl, input.eps, e_new, l, r),
                                (Some(c), None) | (None, Some(c)) => input.ksl[c],
                                (None, None) => 0.0,
                            };
                            af_e = e_new / (rho * e_new / dt + kf);
                        }
                        self.ex[a][f] = af_e;
                        if skip_copy {
                            continue;
                        }
                        let fl = e_new * self.us[a][f] * area;
                        if let Some(l) = l {
                            self.rhs[l] -= fl;
                            self.p_work[l] += fl.abs();
                        }
                        if let Some(r) = r {
                            self.rhs[r] += fl;
                            self.p_work[r] += fl.abs();
                        }
                        if self.face_solid[a][f] > 0 {
                            continue;
                        }
                        match (l, r) {
                            (Some(l), Some(r)) => {
                                if l != r {
                                    let cf = e_new * af_e * area / h[a];
                                    self.op.c[a][f] = cf;
                                    self.op.diag[l] += cf;
                                    self.op.diag[r] += cf;
                                }
                            }
                            (Some(c), None) | (None, Some(c)) => {
                                let side = if r.is_none() { 1 } else { 0 };
                                if let Bc::Outlet { pressure } = bc.get(a, side) {
                                    let cf = e_new * af_e * area / (0.5 * h[a]);
                                    self.op.diag[c] += cf;
                                    self.rhs[c] += cf * pressure;
                                    dirichlet = true;
                                }
                            }
                            (None, None) => {}
                        }
                    }
                }
            }
            if periodic[a] {
                for f in 0..self.op.c[a].len() {
                    let q = unflat(face_dims(n, a), f);
                    if q[a] == na {
                        let mut q0 = q;
                        q0[a] = 0;
                        self.op.c[a][f] = self.op.c[a][fidx(n, a, q0)];
                    }
                }
            }
        }
        let mut scale = 0.0f64;
        for c in 0..cells {
            let s = self.p_work[c] / vol;
            if s > scale {
                scale = s;
            }
        }
        // Closed box: remove the net source.
        if !dirichlet {
            let (mut s, mut cnt) = (0.0, 0u64);
            for c in 0..cells {
                if !self.solid[c] {
                    s += self.rhs[c];
                    cnt += 1;
                }
            }
            stats.closed_defect = s;
            if cnt > 0 {
                let mean = s / cnt as f64;
                for c in 0..cells {
                    if !self.solid[c] {
                        self.rhs[c] -= mean;
                    }
                }
            }
        }
        let ps = self.cfg.pressure;
        let tol = ps.abs_tol.max(ps.rel_tol * scale);
        self.p_work.copy_from_slice(&self.p);
        let sol = self.pcg.solve(
            &self.op,
            &self.rhs,
            &mut self.p_work,
            &Stop {
                tol,
                max_iter: ps.max_iter,
                scale: 1.0 / vol,
                singular: !dirichlet,
                preconditioner: ps.preconditioner,
            },
        )?;
        stats.pressure_iterations = sol.iterations;
        stats.pressure_residual = sol.residual;
        stats.pressure_tolerance = tol;

        // 5. Correction.
        for a in 0..3 {
            let m = face_dims(n, a);
            let na = n[a] as usize;
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let f = fidx(n, a, q);
                        if self.face_solid[a][f] > 0 || (periodic[a] && q[a] == na) {
                            continue;
                        }
                        let (l, r) = face_cells(n, periodic, a, q);
                        let grad = match (l, r) {
                            (Some(l), Some(r)) => {
                                if l == r {
                                    0.0
                                } else {
                                    (self.p_work[r] - self.p_work[l]) / h[a]
                                }
                            }
                            (Some(c), None) => match bc.get(a, 1) {
                                Bc::Outlet { pressure } => {
                                    (pressure - self.p_work[c]) / (0.5 * h[a])
                                }
                                _ => 0.0,
                            },
                            (None, Some(c)) => match bc.get(a, 0) {
                                Bc::Outlet { pressure } => {
                                    (self.p_work[c] - pressure) / (0.5 * h[a])
                                }
                                _ => 0.0,
                            },
                            (None, None) => 0.0,
                        };
                        self.us[a][f] -= self.ex[a][f] * grad;
                        if !self.us[a][f].is_finite() {
                            return Err(Error::NonFinite {
                                field: "fluid velocity after the pressure correction",
                                id: None,
                            });
                        }
                    }
                }
            }
            if periodic[a] {
                for f in 0..self.us[a].len() {
                    let q = unflat(m, f);
                    if q[a] == na {
                        let mut q0 = q;
                        q0[a] = 0;
                        self.us[a][f] = self.us[a][fidx(n, a, q0)];
                    }
                }
            }
        }

        // 6. Commit.
        for a in 0..3 {
            core::mem::swap(&mut self.u[a], &mut self.us[a]);
            core::mem::swap(&mut self.ef_old[a], &mut self.ef_new[a]);
        }
        core::mem::swap(&mut self.p, &mut self.p_work);
        self.eps_old.copy_from_slice(input.eps);
        self.compute_flux_from(false);
        // In/outflow through the non-periodic faces.
        for a in 0..3 {
            if periodic[a] {
                continue;
            }
            let m = face_dims(n, a);
            let na = n[a] as usize;
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let q = [i, j, k];
                        let into = if q[a] == 0 {
                            self.flux[a][fidx(n, a, q)]
                        } else if q[a] == na {
                            -self.flux[a][fidx(n, a, q)]
                        } else {
                            continue;
                        };
                        if into >= 0.0 {
                            stats.inflow += into;
                        } else {
                            stats.outflow -= into;
                        }
                    }
                }
            }
        }
        self.refresh_outputs();
        self.time += dt;
        self.steps += 1;
        Ok(stats)
    }
}

#[inline]
fn unflat(m: [usize; 3], f: usize) -> [usize; 3] {
    let i = f % m[0];
    let r = f / m[0];
    [i, r % m[1], r / m[1]]
}

/// The cells on the low and high side of face `q` of axis `a` (`None` outside a non-periodic
/// box). On a periodic axis face 0 and face `n` both join cells `n−1` and `0`.
#[inline]
fn face_cells(
    n: [u32; 3],
    periodic: [bool; 3],
    a: usize,
    q: [usize; 3],
) -> (Option<usize>, Option<usize>) {
    let na = n[a] as usize;
    let mut ql = q;
    let mut qr = q;
    if periodic[a] {
        ql[a] = (q[a] + na - 1) % na;
        qr[a] = q[a] % na;
        return (Some(cidx(n, ql)), Some(cidx(n, qr)));
    }
    let l = if q[a] > 0 {
        ql[a] = q[a] - 1;
        Some(cidx(n, ql))
    } else {
        None
    };
    let r = if q[a] < na { Some(cidx(n, qr)) } else { None };
    (l, r)
}

/// Face exchange coefficient `K_f = ε_f² · ½(K_L/ε_L² + K_R/ε_R²)` (`ε_f` the face void
/// fraction): in a plug flow `∇p = K u/ε = K U/ε²`, so this choice gives a face between a bed
/// cell and a free cell the pressure drop of its two half cells, and the drop over a bed of `N`
/// cells is exactly `N h` times the bed value. For uniform `ε` it is the mean of the two `K`.
#[inline]
fn face_k(ksl: &[f64], eps: &[f64], e_face: f64, l: usize, r: usize) -> f64 {
    let m = 0.5 * (ksl[l] / (eps[l] * eps[l]) + ksl[r] / (eps[r] * eps[r]));
    e_face * e_face * m
}

/// Face void fractions: mean of the two cells, the adjacent cell on a boundary face.
fn face_eps(n: [u32; 3], periodic: [bool; 3], eps: &[f64], out: &mut [Vec<f64>; 3]) {
    for (a, o) in out.iter_mut().enumerate() {
        let m = face_dims(n, a);
        for k in 0..m[2] {
            for j in 0..m[1] {
                for i in 0..m[0] {
                    let q = [i, j, k];
                    let f = fidx(n, a, q);
                    o[f] = match face_cells(n, periodic, a, q) {
                        (Some(l), Some(r)) => 0.5 * (eps[l] + eps[r]),
                        (Some(c), None) | (None, Some(c)) => eps[c],
                        (None, None) => 1.0,
                    };
                }
            }
        }
    }
}

fn check_eps(eps: &[f64], cells: usize) -> Result<()> {
    if eps.len() != cells {
        return Err(Error::FieldLength {
            field: "fluid eps",
            len: eps.len() as u64,
            expected: cells as u64,
        });
    }
    for &e in eps {
        if !e.is_finite() {
            return Err(Error::NonFinite {
                field: "fluid eps (void fraction)",
                id: None,
            });
        }
        if !(e > 0.0 && e <= 1.0) {
            return Err(Error::InvalidParameter {
                what: "fluid eps (void fraction)",
                value: e,
                valid: "in (0, 1]",
            });
        }
    }
    Ok(())
}
