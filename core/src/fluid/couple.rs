//! The coupler: owns a fluid and drives a [`World`] (unresolved CFD-DEM, seed eqs. 1–3).
//!
//! Every DEM step the particle forces are evaluated from the current fluid fields and the
//! particles' current positions and velocities ([`Exchange::particle_forces`]) and set as the
//! particles' external force ([`World::set_external`], which acts from the next half kick);
//! the drag therefore follows the particle velocity every DEM step. Every `coupling_interval`
//! DEM steps, before the forces, the void fraction, `K_sl` and `f_exp` are computed from the
//! particles and the fluid is advanced one fluid step with them.
//!
//! With [`InterpMode::Weights`] the per-particle weights follow the world's storage order,
//! which changes when the world rebuilds its neighbour lists: the coupler recomputes the
//! weights whenever `World::stats().list_builds` has moved since they were computed.
//!
//! The fluid is anything implementing [`CoupledFluid`]: the Navier–Stokes [`FluidSolver`]
//! wrapped in [`NavierStokes`] (fluid step `coupling_interval × DEM dt`; its pressure holds the hydrostatic part when it
//! has gravity, so the forces then use [`PressureRef::Total`], the pressure gradient and no
//! separate buoyancy — the coupler checks this). [`PlugFlow`] is a steady one-dimensional reference fluid for
//! laterally uniform beds (packed and fluidised beds with a uniform inflow).

use super::exchange::{
    Exchange, ExchangeState, FluidFields, FluidProps, ForceModels, Particles, PressureRef,
};
use super::grid::Grid;
use super::interp::{check_len, InterpMode};
use super::solver::{FluidInput, FluidSolver, SolverState, StepStats};
use super::voidfrac::{VoidConfig, VoidFraction, VoidReport, VoidState};
use crate::error::{Error, Result};
use crate::vec3::V3;
use crate::World;
use alloc::vec;
use alloc::vec::Vec;

/// The fluid side of the coupling: cell-centred fields on a [`Grid`], advanced with the
/// particle sources (flat index order of [`Grid`]). Implemented by the Navier–Stokes
/// solver ([`NavierStokes`]) and by the steady reference [`PlugFlow`].
pub trait CoupledFluid {
    fn grid(&self) -> &Grid;
    /// What the pressure field holds: the coupler refuses force settings that disagree.
    fn pressure_ref(&self) -> PressureRef;
    /// The gravity the fluid's pressure carries (with [`PressureRef::Total`]; it must be the
    /// world's).
    fn gravity(&self) -> V3;
    /// Density and viscosity, where the fluid has them (they must be the coupling's).
    fn props(&self) -> Option<FluidProps>;
    /// Set the void fraction of the present state (before the first step).
    fn set_eps(&mut self, eps: &[f64]) -> Result<()>;
    /// Advance by `dt` with void fraction `eps` (at the end of the step), implicit coefficient
    /// `ksl` (the fluid gets `−K_sl u_f` per unit volume) and explicit source `f_exp` (N m⁻³).
    fn advance(
        &mut self,
        dt: f64,
        eps: &[f64],
        ksl: &[f64],
        f_exp: &[V3],
    ) -> Result<Option<StepStats>>;
    fn u_cell(&self) -> &[V3];
    fn p(&self) -> &[f64];
    fn grad_p_cell(&self) -> &[V3];
}

/// The Navier–Stokes [`FluidSolver`] as the coupled fluid.
///
/// The particles see, per axis, the cell velocity `u_c = ½(q_lo ε_lo + q_hi ε_hi)/ε_c²` with
/// `q` the superficial velocities (flux / area) of the cell's two faces, `ε_lo`, `ε_hi` their
/// void fractions (the mean of the two cells, as the solver takes them) and `ε_c` the cell's —
/// not the solver's `u_cell` (the plain mean of the face velocities). Reason: the solver's face
/// exchange `K_f u_f` with `K_f = ε_f²·½(K_L/ε_L² + K_R/ε_R²)` and `u_f = q_f/ε_f` gives cell
/// `c` the share `½ K_c q_f ε_f/ε_c²` of each of its faces, i.e. the fluid drags on the cell's
/// particles as if the fluid there moved at `u_c` above. With `u_c` the particle drag and the
/// fluid's exchange are the same sum, also across void-fraction steps (a bed's floor and top,
/// a slugging column), where the face mean differs by the ε contrast (2–8 % of the bed weight
/// in `tests/fluid_coupled.rs`). For uniform `ε` it is `q/ε`, the face mean.
///
/// The pressure gradient is the solver's cell value (mean of the two face gradients): handing
/// each face control volume's pressure force `φ_f g_f V` to its solid evenly per volume gives
/// exactly that mean, so the particles take what the `−ε∇p` of the fluid leaves.
#[derive(Clone, Debug)]
pub struct NavierStokes {
    solver: FluidSolver,
    u: Vec<V3>,
}

impl NavierStokes {
    pub fn new(solver: FluidSolver) -> NavierStokes {
        let n = solver.grid().cells();
        let mut s = NavierStokes {
            solver,
            u: vec![V3::ZERO; n],
        };
        s.refresh();
        s
    }
    pub fn solver(&self) -> &FluidSolver {
        &self.solver
    }
    /// The solver (changes of its state are seen by the particles after the next step).
    pub fn solver_mut(&mut self) -> &mut FluidSolver {
        &mut self.solver
    }
    fn refresh(&mut self) {
        let g = *self.solver.grid();
        let eps = self.solver.eps();
        let bc = self.solver.config().bc;
        let area = [g.h.y * g.h.z, g.h.x * g.h.z, g.h.x * g.h.y];
        for (c, u) in self.u.iter_mut().enumerate() {
            let (i, j, k) = g.ijk(c as u32);
            let ijk = [i, j, k];
            let e = eps[c];
            let mut v = [0.0; 3];
            for (a, va) in v.iter_mut().enumerate() {
                let n = g.n[a];
                // Void fraction of the lower and upper face: the mean of the two cells, the
                // adjacent cell's on a non-periodic boundary face.
                let nb = |up: bool| -> f64 {
                    let mut q = ijk;
                    let at_edge = if up { q[a] + 1 == n } else { q[a] == 0 };
                    if at_edge {
                        if !bc.periodic(a) {
                            return e;
                        }
                        q[a] = if up { 0 } else { n - 1 };
                    } else if up {
                        q[a] += 1;
                    } else {
                        q[a] -= 1;
                    }
                    0.5 * (e + eps[g.index(q[0], q[1], q[2]) as usize])
                };
                let (e_lo, e_hi) = (nb(false), nb(true));
                let mut up = ijk;
                up[a] += 1;
                let f = self.solver.flux(a);
                let q_lo = f[self.solver.face_index(a, i, j, k)] / area[a];
                let q_hi = f[self.solver.face_index(a, up[0], up[1], up[2])] / area[a];
                *va = if e > 0.0 {
                    0.5 * (q_lo * e_lo + q_hi * e_hi) / (e * e)
                } else {
                    0.0
                };
            }
            *u = V3::from_array(v);
        }
    }
}

impl CoupledFluid for NavierStokes {
    fn grid(&self) -> &Grid {
        self.solver.grid()
    }
    /// With gravity in the fluid, `p` holds the hydrostatic part (the solver's body force
    /// `ε ρ g`); without, there is none in `p` and buoyancy must be explicit.
    fn pressure_ref(&self) -> PressureRef {
        if self.solver.config().gravity == V3::ZERO {
            PressureRef::Modified
        } else {
            PressureRef::Total
        }
    }
    fn gravity(&self) -> V3 {
        self.solver.config().gravity
    }
    fn props(&self) -> Option<FluidProps> {
        Some(FluidProps {
            rho: self.solver.config().density,
            mu: self.solver.config().viscosity,
        })
    }
    fn set_eps(&mut self, eps: &[f64]) -> Result<()> {
        self.solver.set_eps(eps)?;
        self.refresh();
        Ok(())
    }
    fn advance(
        &mut self,
        dt: f64,
        eps: &[f64],
        ksl: &[f64],
        f_exp: &[V3],
    ) -> Result<Option<StepStats>> {
        let st = self.solver.step(dt, &FluidInput { eps, ksl, f_exp })?;
        self.refresh();
        Ok(Some(st))
    }
    fn u_cell(&self) -> &[V3] {
        &self.u
    }
    fn p(&self) -> &[f64] {
        self.solver.p()
    }
    fn grad_p_cell(&self) -> &[V3] {
        self.solver.grad_p_cell()
    }
}

/// Everything a [`Coupler<NavierStokes>`] carries from one DEM step to the next (for
/// checkpoints: a coupler created anew for the restored world and given this state continues
/// bit for bit as the original): the solver state, the void-fraction weights of the last
/// computation (the forces between fluid steps use them), the exchange's virtual-mass history,
/// the step counters, the list-build count the weights belong to and the last fluid step's
/// statistics.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CouplerState {
    pub solver: SolverState,
    pub void: VoidState,
    pub exchange: ExchangeState,
    pub steps: u64,
    pub fluid_steps: u64,
    pub weights_builds: u64,
    pub weights_len: u64,
    pub last_stats: Option<StepStats>,
}

/// Coupling settings (scene choices).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CouplingConfig {
    pub void: VoidConfig,
    pub models: ForceModels,
    pub props: FluidProps,
    /// DEM steps per fluid step (>= 1).
    pub coupling_interval: u32,
}

/// A fluid coupled to a world.
#[derive(Clone, Debug)]
pub struct Coupler<F: CoupledFluid> {
    fluid: F,
    cfg: CouplingConfig,
    vf: VoidFraction,
    ex: Exchange,
    steps: u64,
    fluid_steps: u64,
    /// `list_builds` of the world when the weights were computed (`u64::MAX`: never).
    weights_builds: u64,
    weights_len: usize,
    last_stats: Option<StepStats>,
}

impl<F: CoupledFluid> Coupler<F> {
    /// A coupler for `world` (its particle capacity, ids and gravity size the buffers). The
    /// fluid step is `coupling_interval × world.dt()`; the fluid checks its own stability
    /// limits. The void fraction of the present particles becomes the fluid's initial one.
    ///
    /// Errors: a coupling interval of 0; a pressure reference of the force settings that is
    /// not the fluid's; a `Total` pressure whose gravity is not the world's; fluid density or
    /// viscosity not the coupling's; bad void-fraction or force settings; the void-fraction
    /// errors of the present particles.
    pub fn new(fluid: F, cfg: CouplingConfig, world: &World) -> Result<Coupler<F>> {
        if cfg.coupling_interval == 0 {
            return Err(Error::InvalidParameter {
                what: "coupling interval (DEM steps per fluid step)",
                value: 0.0,
                valid: ">= 1",
            });
        }
        let needs_p = cfg.models.pressure_gradient || cfg.models.buoyancy;
        if needs_p && cfg.models.pressure != fluid.pressure_ref() {
            return Err(Error::Unsupported {
                what: "coupling: the force settings' pressure reference (ForceModels::pressure) \
                       is not the fluid's (a fluid with gravity holds the full pressure: \
                       PressureRef::Total, pressure gradient on, buoyancy off; without gravity \
                       PressureRef::Modified with explicit buoyancy)",
            });
        }
        if fluid.pressure_ref() == PressureRef::Total && fluid.gravity() != world.config().gravity {
            return Err(Error::Unsupported {
                what: "coupling: the fluid's gravity differs from the world's",
            });
        }
        if let Some(p) = fluid.props() {
            if p != cfg.props {
                return Err(Error::InvalidParameter {
                    what: "coupling: fluid density differs from the coupling's FluidProps (or \
                           the viscosity does)",
                    value: p.rho,
                    valid: "the same density and viscosity in the fluid and the coupling",
                });
            }
        }
        let grid = *fluid.grid();
        let cap = world.config().capacity.particles;
        // Ids are handed out from 0 upwards; room for the capacity plus what was already used.
        let max_ids = cap.saturating_add(world.next_id());
        let vf = VoidFraction::new(grid, cfg.void, cap)?;
        let ex = Exchange::new(
            grid,
            cfg.models,
            cfg.props,
            world.config().gravity,
            cap,
            max_ids,
        )?;
        let mut c = Coupler {
            fluid,
            cfg,
            vf,
            ex,
            steps: 0,
            fluid_steps: 0,
            weights_builds: u64::MAX,
            weights_len: usize::MAX,
            last_stats: None,
        };
        c.compute_void(world)?;
        c.fluid.set_eps(c.vf.eps())?;
        Ok(c)
    }

    /// What the last fluid step reported (Navier–Stokes solver only).
    pub fn last_fluid_stats(&self) -> Option<StepStats> {
        self.last_stats
    }
    /// The fluid time step: `coupling_interval × DEM dt`.
    pub fn fluid_dt(&self, world: &World) -> f64 {
        self.cfg.coupling_interval as f64 * world.dt()
    }

    pub fn fluid(&self) -> &F {
        &self.fluid
    }
    pub fn fluid_mut(&mut self) -> &mut F {
        &mut self.fluid
    }
    pub fn void_fraction(&self) -> &VoidFraction {
        &self.vf
    }
    pub fn exchange(&self) -> &Exchange {
        &self.ex
    }
    pub fn config(&self) -> &CouplingConfig {
        &self.cfg
    }
    /// DEM steps taken through the coupler.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Fluid steps taken.
    pub fn fluid_steps(&self) -> u64 {
        self.fluid_steps
    }

    fn compute_void(&mut self, world: &World) -> Result<VoidReport> {
        let r = self
            .vf
            .compute(world.positions(), world.radii(), world.ids())?;
        self.weights_builds = world.stats().list_builds;
        self.weights_len = world.len();
        Ok(r)
    }

    /// The coupling step without moving particles: void fraction, particle forces from the
    /// present fluid, cell sources, one fluid step. Returns the void-fraction report.
    pub fn update_fluid(&mut self, world: &World) -> Result<VoidReport> {
        let rep = self.compute_void(world)?;
        let fl = &self.fluid;
        let fields = FluidFields {
            u: fl.u_cell(),
            eps: self.vf.eps(),
            grad_p: fl.grad_p_cell(),
        };
        // Δt = 0: no virtual-mass step here (apply_forces takes it at this same instant).
        self.ex
            .particle_forces(&fields, &Particles::of(world), Some(&self.vf), 0.0)?;
        self.ex.cell_sources(&self.vf)?;
        let dt = self.fluid_dt(world);
        self.last_stats = self
            .fluid
            .advance(dt, self.vf.eps(), self.ex.ksl(), self.ex.f_exp())?;
        self.fluid_steps += 1;
        Ok(rep)
    }

    /// Particle forces from the present fluid fields, set as the particles' external forces.
    pub fn apply_forces(&mut self, world: &mut World) -> Result<()> {
        if self.cfg.models.interp == InterpMode::Weights
            && (world.stats().list_builds != self.weights_builds || world.len() != self.weights_len)
        {
            self.compute_void(world)?;
        }
        let fl = &self.fluid;
        let fields = FluidFields {
            u: fl.u_cell(),
            eps: self.vf.eps(),
            grad_p: fl.grad_p_cell(),
        };
        self.ex
            .particle_forces(&fields, &Particles::of(world), Some(&self.vf), world.dt())?;
        self.ex.apply(world)
    }

    /// One DEM step of `world`, with a fluid step first every `coupling_interval` steps.
    pub fn step(&mut self, world: &mut World) -> Result<()> {
        if self.steps % self.cfg.coupling_interval as u64 == 0 {
            self.update_fluid(world)?;
        }
        self.apply_forces(world)?;
        world.step()?;
        self.steps += 1;
        Ok(())
    }

    /// `n` coupled DEM steps.
    pub fn run(&mut self, world: &mut World, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step(world)?;
        }
        Ok(())
    }
}

impl Coupler<NavierStokes> {
    /// A copy of the state (see [`CouplerState`]).
    pub fn save_state(&self) -> CouplerState {
        CouplerState {
            solver: self.fluid.solver.save_state(),
            void: self.vf.save_state(),
            exchange: self.ex.save_state(),
            steps: self.steps,
            fluid_steps: self.fluid_steps,
            weights_builds: self.weights_builds,
            weights_len: self.weights_len as u64,
            last_stats: self.last_stats,
        }
    }

    /// Restore a state saved by [`Coupler::save_state`] into a coupler created with the same
    /// fluid and coupling settings (for the world restored from the same checkpoint). The
    /// solver, void-fraction and exchange states are checked as their `restore_state` say; on
    /// error the coupler is unchanged.
    pub fn restore_state(&mut self, s: &CouplerState) -> Result<()> {
        let mut solver = self.fluid.solver.clone();
        solver.restore_state(&s.solver)?;
        let mut vf = self.vf.clone();
        vf.restore_state(&s.void)?;
        let mut ex = self.ex.clone();
        ex.restore_state(&s.exchange)?;
        self.fluid.solver = solver;
        self.fluid.refresh();
        self.vf = vf;
        self.ex = ex;
        self.steps = s.steps;
        self.fluid_steps = s.fluid_steps;
        self.weights_builds = s.weights_builds;
        self.weights_len = usize::try_from(s.weights_len).unwrap_or(usize::MAX);
        self.last_stats = s.last_stats;
        Ok(())
    }
}

/// A steady one-dimensional plug flow along +z with superficial velocity `u_sup` (m/s): in
/// every column the interstitial velocity is `u_sup/ε_c` (continuity with a uniform inflow) and
/// the modified pressure (hydrostatic part removed) follows the steady momentum balance without
/// inertia or viscous terms, `ε ∂p/∂z = S_z` with `S = −K_sl u + f_exp` the particle source
/// (seed eq. 2 at steady state for a laterally uniform bed). The outlet face (top) is at
/// `p = 0`; the pressure is integrated face by face, cell centres get the mean of their faces,
/// and `∇p = (0, 0, S_z/ε)` per cell.
///
/// Valid for uniform-inflow beds whose void fraction varies only with height (packed beds,
/// homogeneous fluidisation); it is the analytic reference of the coupling (the Ergun pressure
/// drop follows from it exactly for the Ergun drag), not a substitute for the Navier–Stokes
/// solver in bubbling or three-dimensional flows.
#[derive(Clone, Debug)]
pub struct PlugFlow {
    grid: Grid,
    u_sup: f64,
    u: Vec<V3>,
    p: Vec<f64>,
    gp: Vec<V3>,
    /// Pressure at the inlet face per column (i + nx j).
    p_in: Vec<f64>,
}

impl PlugFlow {
    /// Errors: a non-finite `u_sup`.
    pub fn new(grid: Grid, u_sup: f64) -> Result<PlugFlow> {
        if !u_sup.is_finite() {
            return Err(Error::NonFinite {
                field: "plug flow superficial velocity",
                id: None,
            });
        }
        let n = grid.cells();
        Ok(PlugFlow {
            grid,
            u_sup,
            u: vec![V3::new(0.0, 0.0, u_sup); n],
            p: vec![0.0; n],
            gp: vec![V3::ZERO; n],
            p_in: vec![0.0; grid.n[0] as usize * grid.n[1] as usize],
        })
    }
    /// Superficial velocity.
    pub fn u_sup(&self) -> f64 {
        self.u_sup
    }
    /// Change the inflow (takes effect at the next [`CoupledFluid::advance`]).
    pub fn set_u_sup(&mut self, u: f64) -> Result<()> {
        if !u.is_finite() {
            return Err(Error::NonFinite {
                field: "plug flow superficial velocity",
                id: None,
            });
        }
        self.u_sup = u;
        Ok(())
    }
    /// Inlet-face pressure per column (index `i + nx·j`); the outlet is at 0.
    pub fn inlet_pressure(&self) -> &[f64] {
        &self.p_in
    }
}

impl CoupledFluid for PlugFlow {
    fn grid(&self) -> &Grid {
        &self.grid
    }
    /// The plug flow's pressure has no hydrostatic part.
    fn pressure_ref(&self) -> PressureRef {
        PressureRef::Modified
    }
    fn gravity(&self) -> V3 {
        V3::ZERO
    }
    fn props(&self) -> Option<FluidProps> {
        None
    }
    fn set_eps(&mut self, _eps: &[f64]) -> Result<()> {
        Ok(())
    }
    /// Steady: `dt` is not used.
    fn advance(
        &mut self,
        _dt: f64,
        eps: &[f64],
        ksl: &[f64],
        f_exp: &[V3],
    ) -> Result<Option<StepStats>> {
        let g = self.grid;
        check_len(&g, eps.len(), "plug flow: void fraction length")?;
        check_len(&g, ksl.len(), "plug flow: K_sl length")?;
        check_len(&g, f_exp.len(), "plug flow: f_exp length")?;
        let [nx, ny, nz] = g.n;
        let hz = g.h.z;
        for j in 0..ny {
            for i in 0..nx {
                let mut p_top = 0.0;
                for k in (0..nz).rev() {
                    let c = g.index(i, j, k) as usize;
                    let e = eps[c];
                    if !(e > 0.0 && e <= 1.0) {
                        return Err(Error::InvalidParameter {
                            what: "plug flow: void fraction of a cell",
                            value: e,
                            valid: "in (0, 1]",
                        });
                    }
                    let u = V3::new(0.0, 0.0, self.u_sup / e);
                    let s = f_exp[c].z - ksl[c] * u.z;
                    let dpdz = s / e;
                    let p_bot = p_top - dpdz * hz;
                    self.u[c] = u;
                    self.gp[c] = V3::new(0.0, 0.0, dpdz);
                    self.p[c] = 0.5 * (p_top + p_bot);
                    p_top = p_bot;
                }
                self.p_in[(i + nx * j) as usize] = p_top;
            }
        }
        Ok(None)
    }
    fn u_cell(&self) -> &[V3] {
        &self.u
    }
    fn p(&self) -> &[f64] {
        &self.p
    }
    fn grad_p_cell(&self) -> &[V3] {
        &self.gp
    }
}
