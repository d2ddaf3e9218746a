//! Error of the coupled fluid vs coupling interval and vs grid resolution (issue 6, "Speed /
//! accuracy"; benches/RESULTS.md, "Coupled fluid: error vs coupling interval and grid").
//!
//! ```text
//! cargo bench --bench fluid_accuracy          # tables on stdout
//! ```
//!
//! 1. Two-way settling of a 1 mm glass sphere in water (tests/common/settling.rs: periodic box
//!    24 × 24 × 240 mm, Navier–Stokes fluid feeling the drag; VALIDATION.md §3 one-way
//!    terminal velocity 0.14607 m/s): settling speed relative to the mean fluid velocity and
//!    the total-momentum error vs the coupling interval (DEM steps per fluid step; DEM
//!    dt = 1e-4 s) at 8 mm cells, and vs the cell size at interval 10.
//! 2. Packed bed (CFDEM Ergun tutorial properties, reduced: 500 spheres of 1 mm, ρ_p 2000,
//!    gas 10 kg/m³, 1.5e-3 Pa s, 6 × 6 mm periodic column, as tests/fluid_coupled.rs) held at
//!    U = 0.5 U_mf: the pressure drop of the Navier–Stokes column at steady state (Gidaspow
//!    drag, i.e. Ergun below ε = 0.8) vs Ergun at the measured ε — over the whole bed (bed-mean
//!    ε) and over the interior cells (≥ 1.5 d from floor and top, their mean ε; the quantity
//!    tests/fluid_coupled.rs checks to 5 %) — for 5 to 40 cells along the column and 1 to 3
//!    across.
//!
//! Deterministic results; only the wall times vary.

#[path = "../tests/common/settling.rs"]
mod settling;

use std::time::Instant;
use tsubu_core::fluid::couple::{Coupler, CouplingConfig, NavierStokes};
use tsubu_core::fluid::drag::{ergun_dpdl, DragLaw};
use tsubu_core::fluid::exchange::{FluidProps, ForceModels, PressureRef};
use tsubu_core::fluid::interp::InterpMode;
use tsubu_core::fluid::voidfrac::{ClampPolicy, VoidConfig, VoidMethod};
use tsubu_core::fluid::{Bc, Boundaries, FluidConfig, FluidSolver, Grid};
use tsubu_core::rng::Rng;
use tsubu_core::*;

fn settling_tables() {
    let fp = tsubu_core::fluid::drag::terminal_velocity_sn(
        settling::D,
        settling::RHO_P,
        settling::RHO_F,
        settling::MU,
        settling::G,
        1e-14,
    )
    .unwrap();
    println!("\nTwo-way settling, 8 mm cells (3 × 3 × 30), 1.0 s; one-way terminal velocity {fp:.6} m/s\n");
    println!("| DEM steps per fluid step | fluid dt (s) | v_rel (m/s) | error vs one-way | momentum error, max after 0.1 s | at 1 s | fluid steps | wall (s) |");
    println!("|---|---|---|---|---|---|---|---|");
    for ci in [1u32, 2, 5, 10, 20, 50] {
        let r = settling::settle([3, 3, 30], [0.024, 0.024, 0.24], ci, 1.0);
        println!(
            "| {ci} | {:.0e} | {:.6} | {:+.3} % | {:.2e} | {:.2e} | {} | {:.2} |",
            ci as f64 * settling::DT,
            r.vt,
            100.0 * (r.vt / fp - 1.0),
            r.momentum_error,
            r.momentum_error_end,
            r.fluid_steps,
            r.wall_s
        );
    }
    println!(
        "\nTwo-way settling vs cell size, 24 × 24 × 240 mm box, coupling interval 10, 1.0 s\n"
    );
    println!("| cells | cell (mm) | cell / d | v_rel (m/s) | error vs one-way | momentum error | wall (s) |");
    println!("|---|---|---|---|---|---|---|");
    for (n, h) in [(12u32, 2.0), (6, 4.0), (4, 6.0), (3, 8.0), (2, 12.0)] {
        let cells = [n, n, 10 * n];
        let r = settling::settle(cells, [0.024, 0.024, 0.24], 10, 1.0);
        println!(
            "| {}×{}×{} | {h} | {:.0} | {:.6} | {:+.3} % | {:.2e} | {:.2} |",
            cells[0],
            cells[1],
            cells[2],
            h / 1.0,
            r.vt,
            100.0 * (r.vt / fp - 1.0),
            r.momentum_error,
            r.wall_s
        );
    }
}

// --- Packed bed ---------------------------------------------------------------------------

const D: f64 = 1e-3;
const RHO_P: f64 = 2000.0;
const RHO_F: f64 = 10.0;
const MU: f64 = 1.5e-3;
const G: f64 = 9.81;
const W: f64 = 6e-3;
const H: f64 = 40e-3;
const DT: f64 = 1e-5;

/// 500 spheres poured from a loose lattice and settled (as tests/fluid_coupled.rs).
fn settled_bed() -> World {
    let mut cfg = WorldConfig::new(DT, V3::ZERO, V3::new(W, W, H), 0.5 * D, 500);
    cfg.gravity = V3::new(0.0, 0.0, -G);
    cfg.timestep.characteristic_velocity = 0.3;
    cfg.default_pair = PairProps {
        restitution: 0.3,
        friction: 0.3,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(1e6, 0.3, RHO_P)).unwrap();
    let wall = w.add_material(Material::rigid()).unwrap();
    for (point, normal) in [
        (V3::ZERO, V3::X),
        (V3::new(W, 0.0, 0.0), -V3::X),
        (V3::ZERO, V3::Y),
        (V3::new(0.0, W, 0.0), -V3::Y),
        (V3::ZERO, V3::Z),
        (V3::new(0.0, 0.0, H), -V3::Z),
    ] {
        w.add_wall(Wall {
            shape: WallShape::Plane { point, normal },
            material: wall,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
    let mut rng = Rng::new(42);
    let mut ps = Vec::new();
    for k in 0..20 {
        for j in 0..5 {
            for i in 0..5 {
                let jit = |r: &mut Rng| r.range(-5e-5, 5e-5);
                ps.push(ParticleSpec::at(
                    V3::new(
                        0.8e-3 + 1.1e-3 * i as f64 + jit(&mut rng),
                        0.8e-3 + 1.1e-3 * j as f64 + jit(&mut rng),
                        0.6e-3 + 1.1e-3 * k as f64 + jit(&mut rng),
                    ),
                    0.5 * D,
                    0,
                ));
            }
        }
    }
    w.add_particles(&ps).unwrap();
    w.run(15000).unwrap();
    w
}

/// Bed height (top of the highest sphere) and mean void fraction below it.
fn bed_height_and_eps(w: &World) -> (f64, f64) {
    let top = w
        .positions()
        .iter()
        .zip(w.radii())
        .map(|(x, r)| x.z + r)
        .fold(0.0, f64::max);
    let vs: f64 = w
        .radii()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    (top, 1.0 - vs / (W * W * top))
}

fn ergun_table() {
    let bed = settled_bed();
    let vs: f64 = bed
        .radii()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let weight = vs * (RHO_P - RHO_F) * G / (W * W);
    let (l, eps) = bed_height_and_eps(&bed);
    // Ergun's U_mf at the measured ε (bisection), as tests/fluid_coupled.rs.
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if ergun_dpdl(eps, D, RHO_F, MU, m) * l < weight {
            a = m
        } else {
            b = m
        }
    }
    let u = 0.5 * a;
    let ergun_bed = ergun_dpdl(eps, D, RHO_F, MU, u) * l;
    println!(
        "\nHeld packed bed, 500 spheres, L = {:.3} mm, measured ε = {eps:.4}, U = 0.5 U_mf = \
         {u:.5} m/s: Ergun over the bed at the measured ε {ergun_bed:.3} Pa\n",
        l * 1e3
    );
    println!("| cells | cell height (mm) | whole-bed Δp (Pa) | vs Ergun at the bed-mean ε | interior cells | interior Δp vs Ergun at the interior ε | fluid steps to steady | ms per coupled update |");
    println!("|---|---|---|---|---|---|---|---|");
    for cells in [
        [1u32, 1, 5],
        [1, 1, 8],
        [1, 1, 10],
        [1, 1, 20],
        [1, 1, 40],
        [2, 2, 20],
        [3, 3, 20],
        [3, 3, 40],
    ] {
        let grid = Grid::new(V3::ZERO, V3::new(W, W, H), cells).unwrap();
        let bc = Boundaries {
            lo: [Bc::Periodic, Bc::Periodic, Bc::Inlet { superficial: u }],
            hi: [Bc::Periodic, Bc::Periodic, Bc::Outlet { pressure: 0.0 }],
        };
        let mut fc = FluidConfig::new(grid, bc, RHO_F, MU);
        fc.gravity = V3::new(0.0, 0.0, -G);
        let fluid = NavierStokes::new(FluidSolver::new(&fc).unwrap());
        // Fluid step within the viscous limit of the finest cells (1 mm: ≈ 5.6e-5 s).
        let hmin = grid.h.x.min(grid.h.y).min(grid.h.z);
        let nu = MU / RHO_F;
        let lim = 0.45
            / (2.0
                * nu
                * (1.0 / (grid.h.x * grid.h.x)
                    + 1.0 / (grid.h.y * grid.h.y)
                    + 1.0 / (grid.h.z * grid.h.z)));
        let ci = ((lim / DT).floor() as u32).clamp(1, 50);
        let _ = hmin;
        let cc = CouplingConfig {
            void: VoidConfig {
                method: VoidMethod::Divided,
                eps_min: 0.2,
                below_min: ClampPolicy::Error,
            },
            models: ForceModels {
                drag: DragLaw::Gidaspow,
                pressure_gradient: true,
                pressure: PressureRef::Total,
                interp: InterpMode::Weights,
                ..ForceModels::dry()
            },
            props: FluidProps { rho: RHO_F, mu: MU },
            coupling_interval: ci,
        };
        let mut c = Coupler::new(fluid, cc, &bed).unwrap();
        // Δp of the column without the hydrostatic part: inlet-face pressure (cell-0 centre
        // plus its lower half cell's steady balance) minus the outlet (0), minus ρ g H.
        let dp = |c: &Coupler<NavierStokes>| -> f64 {
            let s = c.fluid().solver();
            let nxy = (cells[0] * cells[1]) as usize;
            let mut sum = 0.0;
            for col in 0..nxy {
                let (k0, f0, e0) = (
                    c.exchange().ksl()[col],
                    c.exchange().f_exp()[col].z,
                    c.void_fraction().eps()[col],
                );
                let q_in = s.flux(2)[col] / (grid.h.x * grid.h.y);
                let p0 = s.p()[col] + RHO_F * G * 0.5 * grid.h.z;
                sum += p0 + 0.5 * grid.h.z * (k0 * q_in / e0 - f0) / e0 - RHO_F * G * H;
            }
            sum / nxy as f64
        };
        let mut last = f64::NAN;
        let mut iters = 0;
        let t0 = Instant::now();
        loop {
            c.update_fluid(&bed).unwrap();
            iters += 1;
            let p = dp(&c);
            if (p - last).abs() <= 1e-11 * p.abs() || iters >= 20000 {
                break;
            }
            last = p;
        }
        let per = t0.elapsed().as_secs_f64() / iters as f64;
        let p = dp(&c);
        // Interior (as tests/fluid_coupled.rs): cells at least 1.5 d from the floor and the
        // bed top; Δp between the first and last interior cell centres (modified pressure,
        // column mean) vs Ergun at their trapezoid-mean ε.
        let h = grid.h.z;
        let ks: Vec<u32> = (0..cells[2])
            .filter(|&k| k as f64 * h >= 1.5 * D && (k + 1) as f64 * h <= l - 1.5 * D)
            .collect();
        let interior = if ks.len() >= 2 {
            let (k0, k1) = (ks[0], *ks.last().unwrap());
            let e = c.void_fraction().eps();
            let p = c.fluid().solver().p();
            let layer = |f: &dyn Fn(usize) -> f64, k: u32| -> f64 {
                let mut s = 0.0;
                for j in 0..cells[1] {
                    for i in 0..cells[0] {
                        s += f(grid.index(i, j, k) as usize);
                    }
                }
                s / (cells[0] * cells[1]) as f64
            };
            let pm = |k: u32| layer(&|c| p[c], k) + RHO_F * G * grid.centre(0, 0, k).z;
            let em = |k: u32| layer(&|c| e[c], k);
            let mut esum = 0.5 * em(k0) + 0.5 * em(k1);
            for k in k0 + 1..k1 {
                esum += em(k);
            }
            let e_in = esum / (k1 - k0) as f64;
            let want = ergun_dpdl(e_in, D, RHO_F, MU, u) * h * (k1 - k0) as f64;
            format!(
                "{} | {:+.2} % (ε {e_in:.4})",
                k1 - k0 + 1,
                100.0 * ((pm(k0) - pm(k1)) / want - 1.0)
            )
        } else {
            format!("{} | – (fewer than 2)", ks.len())
        };
        println!(
            "| {}×{}×{} | {:.1} | {p:.3} | {:+.2} % | {interior} | {iters}{} | {:.3} |",
            cells[0],
            cells[1],
            cells[2],
            grid.h.z * 1e3,
            100.0 * (p / ergun_bed - 1.0),
            if iters >= 20000 { " (cap)" } else { "" },
            per * 1e3
        );
    }
}

fn main() {
    println!(
        "tsubu {} fluid_accuracy bench (threads: {})",
        tsubu_core::VERSION,
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    ergun_table();
    settling_tables();
}
