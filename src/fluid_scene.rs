//! The `[fluid]` table of a scene: an unresolved CFD-DEM gas (the core's
//! [`NavierStokes`] fluid driven by a [`Coupler`]), its validation, the coupled run step, the
//! fluid output (`fluid_*.vtk`, `bed.csv`) and the bed analysis (layer-wise mass fraction of the
//! small particles, Lacey mixing index, bed height).
//!
//! The column is upright along `+z`: the inlet (a uniform superficial velocity through a
//! distributor plate) is the `z = lo` face of the fluid box and the pressure outlet the `z = hi`
//! face; the four side faces are walls or periodic pairs (`x_faces`, `y_faces`). Reference:
//! docs/SCENES.md, *`[fluid]`*.

use crate::scene::SceneError;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write as _;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;
use tsubu_core::fluid::couple::{
    CoupledFluid, Coupler, CouplerState, CouplingConfig, NavierStokes,
};
use tsubu_core::fluid::drag::DragLaw;
use tsubu_core::fluid::exchange::{FluidProps, ForceModels, PressureRef};
use tsubu_core::fluid::interp::InterpMode;
use tsubu_core::fluid::voidfrac::{ClampPolicy, VoidConfig, VoidMethod};
use tsubu_core::fluid::{Bc, Boundaries, FluidConfig, FluidSolver, Grid, PressureSolver};
use tsubu_core::{World, V3};

type S<T> = Spanned<T>;

// ------------------------------------------------------------------------------------------------
// File format
// ------------------------------------------------------------------------------------------------

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum FaceName {
    Wall,
    Periodic,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum DragName {
    SchillerNaumann,
    DiFelice,
    Gidaspow,
    KochHill,
    Beetstra,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum VoidName {
    Centre,
    Divided,
    Kernel,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum ClampName {
    Warn,
    Error,
}

/// `[fluid]` as written (every key spanned for the error messages).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidDef {
    cells: S<[u32; 3]>,
    lo: Option<S<[f64; 3]>>,
    hi: Option<S<[f64; 3]>>,
    density: S<f64>,
    viscosity: S<f64>,
    inlet_velocity: S<f64>,
    outlet_pressure: Option<S<f64>>,
    x_faces: Option<S<FaceName>>,
    y_faces: Option<S<FaceName>>,
    drag: Option<S<DragName>>,
    void_method: Option<S<VoidName>>,
    kernel_bandwidth: Option<S<f64>>,
    eps_min: Option<S<f64>>,
    below_min: Option<S<ClampName>>,
    coupling_interval: S<u32>,
    pressure_tolerance: Option<S<f64>>,
    pressure_max_iterations: Option<S<u32>>,
    layers: Option<S<u32>>,
}

/// A validated `[fluid]`.
#[derive(Clone, Debug, PartialEq)]
pub struct FluidSpec {
    pub grid: Grid,
    pub density: f64,
    pub viscosity: f64,
    /// Superficial inflow velocity through the `z = lo` face, m/s.
    pub inlet_velocity: f64,
    pub outlet_pressure: f64,
    /// Side faces periodic (x, y); walls otherwise.
    pub periodic: [bool; 2],
    pub drag: DragLaw,
    pub void: VoidConfig,
    pub coupling_interval: u32,
    pub pressure_tolerance: f64,
    pub pressure_max_iterations: u32,
    /// Layers of the bed analysis (between the floor and the bed height).
    pub layers: u32,
    /// Line of the `[fluid]` table.
    pub line: Option<u32>,
}

// ------------------------------------------------------------------------------------------------
// Validation
// ------------------------------------------------------------------------------------------------

struct Cx<'a> {
    file: &'a str,
    src: &'a str,
}

fn line_of(src: &str, offset: usize) -> (u32, u32, String) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = src[start..offset].chars().count() + 1;
    let end = src[start..]
        .find('\n')
        .map(|i| start + i)
        .unwrap_or(src.len());
    (
        u32::try_from(line).unwrap_or(u32::MAX),
        u32::try_from(col).unwrap_or(u32::MAX),
        src[start..end].trim_end().to_string(),
    )
}

impl Cx<'_> {
    fn err(&self, key: &str, span: Option<Range<usize>>, msg: impl Into<String>) -> SceneError {
        let (line, column, source_line) = match span {
            Some(s) if !self.src.is_empty() => {
                let (l, c, t) = line_of(self.src, s.start);
                (Some(l), Some(c), Some(t))
            }
            _ => (None, None, None),
        };
        SceneError {
            file: self.file.to_string(),
            key: Some(format!("fluid.{key}")),
            line,
            column,
            message: msg.into(),
            source_line,
        }
    }
    fn num(
        &self,
        key: &str,
        v: &S<f64>,
        ok: impl Fn(f64) -> bool,
        valid: &str,
    ) -> Result<f64, SceneError> {
        let x = *v.get_ref();
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.err(key, Some(v.span()), format!("must be {valid} (got {x})")))
        }
    }
}

/// What the rest of the scene says that `[fluid]` is checked against.
pub struct SceneContext {
    pub domain_lo: V3,
    pub domain_hi: V3,
    pub gravity: V3,
    pub dt: f64,
    /// Largest particle radius of the inserts.
    pub max_radius: f64,
}

/// Validate `[fluid]` (`def`, spanned in `src`) against the rest of the scene.
pub fn validate(
    file: &str,
    src: &str,
    def: &S<FluidDef>,
    ctx: &SceneContext,
) -> Result<FluidSpec, SceneError> {
    let cx = Cx { file, src };
    let table = def.span();
    let line = if src.is_empty() {
        None
    } else {
        Some(line_of(src, table.start).0)
    };
    let f = def.get_ref();
    let pos = |k: &str, v: &S<f64>| cx.num(k, v, |x| x > 0.0, "> 0 and finite");
    let cells = *f.cells.get_ref();
    if cells.contains(&0) {
        return Err(cx.err(
            "cells",
            Some(f.cells.span()),
            format!("must be three cell counts >= 1 (got {cells:?})"),
        ));
    }
    let lo = match &f.lo {
        Some(v) => V3::from_array(*v.get_ref()),
        None => ctx.domain_lo,
    };
    let hi = match &f.hi {
        Some(v) => V3::from_array(*v.get_ref()),
        None => ctx.domain_hi,
    };
    let ext_span = f.hi.as_ref().or(f.lo.as_ref()).map(|s| s.span());
    if !(lo.to_array().iter().chain(hi.to_array().iter())).all(|x| x.is_finite())
        || (0..3).any(|a| hi.to_array()[a] <= lo.to_array()[a])
    {
        return Err(cx.err(
            "hi",
            ext_span,
            format!(
                "the fluid box must be finite with hi > lo on every axis (lo = {:?}, hi = {:?})",
                lo.to_array(),
                hi.to_array()
            ),
        ));
    }
    let grid = Grid::new(lo, hi, cells)
        .map_err(|e| cx.err("cells", Some(f.cells.span()), format!("bad grid: {e}")))?;
    // Unresolved method: a cell holds whole particles.
    let d = 2.0 * ctx.max_radius;
    let hmin = grid.h.x.min(grid.h.y).min(grid.h.z);
    if hmin < d {
        return Err(cx.err(
            "cells",
            Some(f.cells.span()),
            format!(
                "cells of {:.4e} × {:.4e} × {:.4e} m are smaller than the largest particle \
                 (diameter {d:.4e} m); the unresolved method needs cells of at least one particle \
                 diameter (fewer cells: at most {:?})",
                grid.h.x,
                grid.h.y,
                grid.h.z,
                [
                    ((hi.x - lo.x) / d).floor().max(1.0) as u32,
                    ((hi.y - lo.y) / d).floor().max(1.0) as u32,
                    ((hi.z - lo.z) / d).floor().max(1.0) as u32
                ]
            ),
        ));
    }
    let density = pos("density", &f.density)?;
    let viscosity = pos("viscosity", &f.viscosity)?;
    let inlet_velocity = cx.num(
        "inlet_velocity",
        &f.inlet_velocity,
        |x| x >= 0.0,
        ">= 0 and finite (m/s, superficial, upwards)",
    )?;
    let outlet_pressure = match &f.outlet_pressure {
        Some(v) => cx.num("outlet_pressure", v, |_| true, "finite")?,
        None => 0.0,
    };
    let face =
        |v: &Option<S<FaceName>>| v.as_ref().map(|s| *s.get_ref()) == Some(FaceName::Periodic);
    let periodic = [face(&f.x_faces), face(&f.y_faces)];
    let drag = match f.drag.as_ref().map(|s| *s.get_ref()) {
        None | Some(DragName::Gidaspow) => DragLaw::Gidaspow,
        Some(DragName::SchillerNaumann) => DragLaw::SchillerNaumann,
        Some(DragName::DiFelice) => DragLaw::DiFelice,
        Some(DragName::KochHill) => DragLaw::KochHill,
        Some(DragName::Beetstra) => DragLaw::Beetstra,
    };
    let vname = f.void_method.as_ref().map(|s| *s.get_ref());
    let method = match vname {
        None | Some(VoidName::Divided) => VoidMethod::Divided,
        Some(VoidName::Centre) => VoidMethod::Centre,
        Some(VoidName::Kernel) => {
            let b = f.kernel_bandwidth.as_ref().ok_or_else(|| {
                cx.err(
                    "kernel_bandwidth",
                    f.void_method.as_ref().map(|s| s.span()),
                    "is required with void_method = \"kernel\" (support radius in m, > 0)",
                )
            })?;
            VoidMethod::Kernel {
                bandwidth: pos("kernel_bandwidth", b)?,
            }
        }
    };
    if vname != Some(VoidName::Kernel) {
        if let Some(b) = &f.kernel_bandwidth {
            return Err(cx.err(
                "kernel_bandwidth",
                Some(b.span()),
                "is only valid with void_method = \"kernel\"",
            ));
        }
    }
    let eps_min = match &f.eps_min {
        Some(v) => cx.num("eps_min", v, |x| x > 0.0 && x < 1.0, "in (0, 1)")?,
        None => 0.3,
    };
    let below_min = match f.below_min.as_ref().map(|s| *s.get_ref()) {
        None | Some(ClampName::Warn) => ClampPolicy::Warn,
        Some(ClampName::Error) => ClampPolicy::Error,
    };
    let ci = *f.coupling_interval.get_ref();
    if ci == 0 {
        return Err(cx.err(
            "coupling_interval",
            Some(f.coupling_interval.span()),
            "must be >= 1 (DEM steps per fluid step; got 0)",
        ));
    }
    let pressure_tolerance = match &f.pressure_tolerance {
        Some(v) => cx.num("pressure_tolerance", v, |x| x > 0.0 && x < 1.0, "in (0, 1)")?,
        None => 1e-8,
    };
    let pressure_max_iterations = match &f.pressure_max_iterations {
        Some(v) if *v.get_ref() == 0 => {
            return Err(cx.err(
                "pressure_max_iterations",
                Some(v.span()),
                "must be >= 1 (got 0)",
            ))
        }
        Some(v) => *v.get_ref(),
        None => 5000,
    };
    let layers = match &f.layers {
        Some(v) if *v.get_ref() < 2 => {
            return Err(cx.err(
                "layers",
                Some(v.span()),
                format!("must be >= 2 (got {})", v.get_ref()),
            ))
        }
        Some(v) => *v.get_ref(),
        None => 10,
    };
    // Stability of the fluid step (checked again by the solver every step with the actual
    // velocities): the viscous number at ε = 1 and the advective CFL number of the inlet's
    // interstitial velocity in the densest allowed cell, u_in / eps_min, both ≤ 0.5.
    let dt_f = ci as f64 * ctx.dt;
    let nu = viscosity / density;
    let inv_h2 =
        1.0 / (grid.h.x * grid.h.x) + 1.0 / (grid.h.y * grid.h.y) + 1.0 / (grid.h.z * grid.h.z);
    let dt_visc = 0.5 / (2.0 * nu * inv_h2);
    let u_max = inlet_velocity / eps_min;
    let dt_adv = if u_max > 0.0 {
        0.5 * grid.h.z / u_max
    } else {
        f64::INFINITY
    };
    let lim = dt_visc.min(dt_adv);
    if dt_f > lim {
        let max_ci = (lim / ctx.dt).floor();
        return Err(cx.err(
            "coupling_interval",
            Some(f.coupling_interval.span()),
            format!(
                "the fluid step coupling_interval × simulation.dt = {ci} × {:e} = {dt_f:.4e} s \
                 exceeds its stability limit {lim:.4e} s (viscous number 0.5: {dt_visc:.4e} s; \
                 advective CFL 0.5 at u = inlet_velocity/eps_min = {u_max:.4} m/s: {dt_adv:.4e} \
                 s); valid: coupling_interval <= {max_ci} (or a smaller dt, or larger cells)",
                ctx.dt
            ),
        ));
    }
    Ok(FluidSpec {
        grid,
        density,
        viscosity,
        inlet_velocity,
        outlet_pressure,
        periodic,
        drag,
        void: VoidConfig {
            method,
            eps_min,
            below_min,
        },
        coupling_interval: ci,
        pressure_tolerance,
        pressure_max_iterations,
        layers,
        line,
    })
}

// ------------------------------------------------------------------------------------------------
// The coupled run
// ------------------------------------------------------------------------------------------------

impl FluidSpec {
    /// The solver configuration (gravity is the world's).
    pub fn fluid_config(&self, gravity: V3) -> FluidConfig {
        let side = |p: bool| if p { Bc::Periodic } else { Bc::WALL };
        let bc = Boundaries {
            lo: [
                side(self.periodic[0]),
                side(self.periodic[1]),
                Bc::Inlet {
                    superficial: self.inlet_velocity,
                },
            ],
            hi: [
                side(self.periodic[0]),
                side(self.periodic[1]),
                Bc::Outlet {
                    pressure: self.outlet_pressure,
                },
            ],
        };
        let mut cfg = FluidConfig::new(self.grid, bc, self.density, self.viscosity);
        cfg.gravity = gravity;
        cfg.pressure = PressureSolver {
            rel_tol: self.pressure_tolerance,
            max_iter: self.pressure_max_iterations,
            ..PressureSolver::default()
        };
        cfg
    }

    /// The coupling settings: the chosen drag, pressure gradient of the full pressure (the
    /// fluid carries gravity, so no separate buoyancy), void-fraction-weight interpolation.
    pub fn coupling(&self, gravity: V3) -> CouplingConfig {
        let total = gravity != V3::ZERO;
        CouplingConfig {
            void: self.void,
            models: ForceModels {
                drag: self.drag,
                pressure_gradient: true,
                buoyancy: !total,
                pressure: if total {
                    PressureRef::Total
                } else {
                    PressureRef::Modified
                },
                interp: InterpMode::Weights,
                ..ForceModels::dry()
            },
            props: FluidProps {
                rho: self.density,
                mu: self.viscosity,
            },
            coupling_interval: self.coupling_interval,
        }
    }
}

/// What a checkpoint holds of a [`FluidRun`] (src/checkpoint.rs): the coupler's state and the
/// running totals of the output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidRunState {
    pub coupler: CouplerState,
    pub net_inflow: f64,
    pub volume0: f64,
    pub last_fluid_steps: u64,
}

/// A world's fluid while it runs: the coupler, the output state and the running totals.
pub struct FluidRun {
    pub coupler: Coupler<NavierStokes>,
    pub spec: FluidSpec,
    /// Σ (inflow − outflow) Δt_f over the fluid steps taken, m³.
    pub net_inflow: f64,
    /// Fluid volume Σ ε V at the start, m³.
    pub volume0: f64,
    bed: Option<std::io::BufWriter<std::fs::File>>,
    last_fluid_steps: u64,
}

impl FluidRun {
    /// Create the fluid for `world` (its gravity and dt).
    pub fn new(spec: &FluidSpec, world: &World) -> Result<FluidRun, tsubu_core::Error> {
        let g = world.config().gravity;
        let solver = FluidSolver::new(&spec.fluid_config(g))?;
        let coupler = Coupler::new(NavierStokes::new(solver), spec.coupling(g), world)?;
        let mut r = FluidRun {
            coupler,
            spec: spec.clone(),
            net_inflow: 0.0,
            volume0: 0.0,
            bed: None,
            last_fluid_steps: 0,
        };
        r.volume0 = r.fluid_volume();
        Ok(r)
    }

    /// The state to checkpoint (see [`FluidRunState`]).
    pub fn save_state(&self) -> FluidRunState {
        FluidRunState {
            coupler: self.coupler.save_state(),
            net_inflow: self.net_inflow,
            volume0: self.volume0,
            last_fluid_steps: self.last_fluid_steps,
        }
    }

    /// Continue from a checkpointed state: `self` must be the `FluidRun` created for the world
    /// restored from the same checkpoint ([`FluidRun::new`] with the same scene). Errors: the
    /// coupler's (`Coupler::restore_state`), a coupler step count other than the world's, or
    /// non-finite totals; on error nothing changes.
    pub fn restore_state(
        &mut self,
        s: &FluidRunState,
        world: &World,
    ) -> Result<(), tsubu_core::Error> {
        if !(s.net_inflow.is_finite() && s.volume0.is_finite()) {
            return Err(tsubu_core::Error::NonFinite {
                field: "checkpointed fluid totals (net_inflow, volume0)",
                id: None,
            });
        }
        if s.coupler.steps != world.step_count() {
            return Err(tsubu_core::Error::InvalidParameter {
                what: "checkpointed fluid: coupler steps (DEM steps taken through the \
                       coupler; must be the world's step count)",
                value: s.coupler.steps as f64,
                valid: "the world's step count",
            });
        }
        self.coupler.restore_state(&s.coupler)?;
        self.net_inflow = s.net_inflow;
        self.volume0 = s.volume0;
        self.last_fluid_steps = s.last_fluid_steps;
        Ok(())
    }

    /// The fluid volume Σ ε V in the box, m³ (ε of the solver's present state).
    pub fn fluid_volume(&self) -> f64 {
        let v = self.spec.grid.cell_volume();
        self.coupler.fluid().solver().eps().iter().sum::<f64>() * v
    }

    /// One coupled DEM step.
    pub fn step(&mut self, world: &mut World) -> Result<(), tsubu_core::Error> {
        self.coupler.step(world)?;
        if self.coupler.fluid_steps() != self.last_fluid_steps {
            self.last_fluid_steps = self.coupler.fluid_steps();
            if let Some(st) = self.coupler.last_fluid_stats() {
                self.net_inflow += (st.inflow - st.outflow) * self.coupler.fluid_dt(world);
            }
        }
        Ok(())
    }

    /// Write `fluid_<step>.vtk`: STRUCTURED_POINTS at the cell centres with ε, p (Pa) and
    /// u (the velocity the particles see, m/s) per cell.
    pub fn write_vtk(&self, path: &Path, title: &str) -> std::io::Result<()> {
        let g = self.spec.grid;
        let fl = self.coupler.fluid();
        let eps = fl.solver().eps();
        let mut s = String::new();
        let o = g.lo + g.h * 0.5;
        let _ = writeln!(
            s,
            "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET STRUCTURED_POINTS"
        );
        let _ = writeln!(s, "DIMENSIONS {} {} {}", g.n[0], g.n[1], g.n[2]);
        let _ = writeln!(s, "ORIGIN {:e} {:e} {:e}", o.x, o.y, o.z);
        let _ = writeln!(s, "SPACING {:e} {:e} {:e}", g.h.x, g.h.y, g.h.z);
        let _ = writeln!(s, "POINT_DATA {}", g.cells());
        let _ = writeln!(s, "SCALARS eps double 1\nLOOKUP_TABLE default");
        for e in eps {
            let _ = writeln!(s, "{e:e}");
        }
        let _ = writeln!(s, "SCALARS p double 1\nLOOKUP_TABLE default");
        for p in fl.p() {
            let _ = writeln!(s, "{p:e}");
        }
        let _ = writeln!(s, "VECTORS u double");
        for u in fl.u_cell() {
            let _ = writeln!(s, "{:e} {:e} {:e}", u.x, u.y, u.z);
        }
        std::fs::write(path, s)
    }

    /// Start `bed.csv` at `path` (header).
    pub fn start_bed_csv(&mut self, path: &Path) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        let mut h = String::from(
            "step,time,inlet_velocity,bed_height,lacey,small_mass_fraction,pressure_drop,\
             fluid_volume_change,net_inflow_volume,pressure_iterations",
        );
        for l in 0..self.spec.layers {
            let _ = write!(h, ",small_frac_layer{l}");
        }
        writeln!(w, "{h}")?;
        self.bed = Some(w);
        Ok(())
    }

    /// One row of `bed.csv` (no-op before [`FluidRun::start_bed_csv`]).
    pub fn bed_row(&mut self, world: &World) -> std::io::Result<()> {
        let a = analyse(world, self.spec.grid.lo.z, self.spec.layers);
        let dp = self.pressure_drop();
        let dv = self.fluid_volume() - self.volume0;
        let it = self
            .coupler
            .last_fluid_stats()
            .map(|s| s.pressure_iterations)
            .unwrap_or(0);
        let (step, time, u) = (world.step_count(), world.time(), self.spec.inlet_velocity);
        let net = self.net_inflow;
        if let Some(w) = &mut self.bed {
            let mut r = format!(
                "{step},{time:e},{u:e},{:e},{:e},{:e},{dp:e},{dv:e},{net:e},{it}",
                a.bed_height, a.lacey, a.small_fraction
            );
            for x in &a.layer_small_fraction {
                let _ = write!(r, ",{x:e}");
            }
            writeln!(w, "{r}")?;
        }
        Ok(())
    }

    /// Finish `bed.csv`.
    pub fn finish(&mut self) -> std::io::Result<()> {
        if let Some(mut w) = self.bed.take() {
            w.flush()?;
        }
        Ok(())
    }

    /// Mean pressure of the bottom cell row minus that of the top row, Pa (hydrostatic gas
    /// part included).
    pub fn pressure_drop(&self) -> f64 {
        let g = self.spec.grid;
        let p = self.coupler.fluid().p();
        let row = |k: u32| {
            let mut s = 0.0;
            for j in 0..g.n[1] {
                for i in 0..g.n[0] {
                    s += p[g.index(i, j, k) as usize];
                }
            }
            s / (g.n[0] * g.n[1]) as f64
        };
        row(0) - row(g.n[2] - 1)
    }
}

// ------------------------------------------------------------------------------------------------
// Bed analysis
// ------------------------------------------------------------------------------------------------

/// What [`analyse`] measures.
#[derive(Clone, Debug, PartialEq)]
pub struct BedAnalysis {
    /// Height above the floor below which 99 % of the solid volume lies (particle centres), m.
    pub bed_height: f64,
    /// Mass fraction of small particles in each of the layers between the floor and the bed
    /// height (bottom first; the top layer also holds the particles above the bed height; NaN
    /// for an empty layer).
    pub layer_small_fraction: Vec<f64>,
    /// Particles per layer.
    pub layer_count: Vec<u32>,
    /// Small-particle mass fraction of the whole bed, P.
    pub small_fraction: f64,
    /// Lacey index `M = (σ0² − σ²)/(σ0² − σr²)`: `σ²` the mass-weighted variance of the layer
    /// fractions about P, `Σ_l (m_l/m)(x_l − P)²` over the non-empty layers (weighted, so that
    /// pure layers give exactly `σ0²` however the mass is spread over the layers: M = 0),
    /// `σ0² = P(1 − P)` (fully segregated),
    /// `σr² = P(1 − P)/n̄` (random mixture; `n̄` the mean particle count of a non-empty layer).
    pub lacey: f64,
}

/// Layer-wise small-particle mass fraction, Lacey index and bed height of the particles of
/// `world`, the floor at height `floor`. "Small" is a radius below the geometric mean of the
/// smallest and largest radius; masses are ∝ r³ (one material density).
pub fn analyse(world: &World, floor: f64, layers: u32) -> BedAnalysis {
    let pos = world.positions();
    let rad = world.radii();
    let n = pos.len();
    let nl = layers.max(1) as usize;
    let empty = BedAnalysis {
        bed_height: 0.0,
        layer_small_fraction: vec![f64::NAN; nl],
        layer_count: vec![0; nl],
        small_fraction: f64::NAN,
        lacey: f64::NAN,
    };
    if n == 0 {
        return empty;
    }
    let rmin = rad.iter().cloned().fold(f64::INFINITY, f64::min);
    let rmax = rad.iter().cloned().fold(0.0, f64::max);
    let cut = (rmin * rmax).sqrt();
    // Bed height: 99 % of the solid volume below (sort by height; ties by index: deterministic).
    let mut order: Vec<(f64, usize)> = pos.iter().enumerate().map(|(i, x)| (x.z, i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let vol: f64 = rad.iter().map(|r| r * r * r).sum();
    let mut acc = 0.0;
    let mut top = order[n - 1].0;
    for &(z, i) in &order {
        acc += rad[i] * rad[i] * rad[i];
        if acc >= 0.99 * vol {
            top = z;
            break;
        }
    }
    let bed_height = (top - floor).max(0.0);
    let h = if bed_height > 0.0 {
        bed_height / nl as f64
    } else {
        f64::INFINITY
    };
    let mut small = vec![0.0; nl];
    let mut all = vec![0.0; nl];
    let mut count = vec![0u32; nl];
    let (mut small_t, mut all_t) = (0.0, 0.0);
    for (x, &r) in pos.iter().zip(rad) {
        let m = r * r * r;
        let is_small = r < cut;
        all_t += m;
        if is_small {
            small_t += m;
        }
        // Above the bed height (the top 1 %): counted in the top layer.
        let z = x.z - floor;
        let l = ((z / h).floor().max(0.0) as usize).min(nl - 1);
        all[l] += m;
        count[l] += 1;
        if is_small {
            small[l] += m;
        }
    }
    let p = small_t / all_t;
    let frac: Vec<f64> = (0..nl)
        .map(|l| {
            if count[l] > 0 {
                small[l] / all[l]
            } else {
                f64::NAN
            }
        })
        .collect();
    let used: Vec<usize> = (0..nl).filter(|&l| count[l] > 0).collect();
    let s0 = p * (1.0 - p);
    let lacey = if used.is_empty() || s0 <= 0.0 {
        f64::NAN
    } else {
        let nbar = used.iter().map(|&l| count[l] as f64).sum::<f64>() / used.len() as f64;
        let m_in: f64 = used.iter().map(|&l| all[l]).sum();
        let s2 = used
            .iter()
            .map(|&l| all[l] / m_in * (frac[l] - p) * (frac[l] - p))
            .sum::<f64>();
        let sr = s0 / nbar;
        (s0 - s2) / (s0 - sr)
    };
    BedAnalysis {
        bed_height,
        layer_small_fraction: frac,
        layer_count: count,
        small_fraction: p,
        lacey,
    }
}
