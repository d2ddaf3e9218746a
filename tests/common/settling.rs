//! Two-way coupled settling of one sphere (shared by tests/fluid_settling.rs and
//! benches/fluid_accuracy.rs): a 1 mm glass sphere (2500 kg/m³) settling from rest in water
//! (998.2 kg/m³, 1.002e-3 Pa s; VALIDATION.md §3, one-way terminal velocity 0.14607 m/s) in a
//! box of fluid periodic on all six faces, solved by the Navier–Stokes solver and coupled both
//! ways through `Coupler` (Schiller–Naumann drag, pressure gradient, explicit buoyancy; divided
//! void fraction, weight interpolation).
//!
//! The fluid has no gravity and its pressure is the modified one (hydrostatic part removed;
//! `PressureRef::Modified`), so the only external force on particle + fluid is the sphere's
//! buoyant weight `(m − ρ_f V_p) g`: periodic faces carry no net pressure or viscous force, and
//! the total momentum `m v_p + ρ Σ_faces ε_f u_f V` must grow at exactly that rate, up to the
//! lag between the particle's drag (every DEM step) and the fluid's (frozen over a fluid step).
//! The particle never reaches the periodic faces (it falls 0.15 m in 1 s).
#![allow(dead_code)]

use std::time::Instant;
use tsubu_core::fluid::couple::{Coupler, CouplingConfig, NavierStokes};
use tsubu_core::fluid::drag::DragLaw;
use tsubu_core::fluid::exchange::{FluidProps, ForceModels, PressureRef};
use tsubu_core::fluid::interp::InterpMode;
use tsubu_core::fluid::voidfrac::{ClampPolicy, VoidConfig, VoidMethod};
use tsubu_core::fluid::{Bc, Boundaries, FluidConfig, FluidSolver, Grid};
use tsubu_core::*;

pub const G: f64 = 9.81;
pub const RHO_P: f64 = 2500.0;
pub const RHO_F: f64 = 998.2;
pub const MU: f64 = 1.002e-3;
pub const D: f64 = 1e-3;
/// DEM step (one sphere, no contacts).
pub const DT: f64 = 1e-4;

pub struct Settling {
    /// Mean settling speed relative to the box's mean fluid velocity over the last 0.2 s, m/s.
    pub vt: f64,
    /// Mean settling speed of the sphere itself over the last 0.2 s, m/s.
    pub vp: f64,
    /// Mean fluid velocity (z, volume average of ε u) at the end, m/s (negative: downwards).
    pub uf_mean: f64,
    /// Largest |P(t) − W t| / (W t) over the samples after 0.1 s (P total z momentum, W the
    /// buoyant weight), at the ends of fluid steps.
    pub momentum_error: f64,
    /// The same at the end of the run.
    pub momentum_error_end: f64,
    pub fluid_steps: u64,
    /// Wall time of the coupled steps, s.
    pub wall_s: f64,
}

/// Settle for `t_end` seconds in a box `[0, hx] × [0, hy] × [0, hz]` with `cells`, one fluid
/// step every `interval` DEM steps. The sphere starts at rest at the box centre in x, y and
/// 30 mm below the top.
pub fn settle(cells: [u32; 3], hi: [f64; 3], interval: u32, t_end: f64) -> Settling {
    let hi = V3::from_array(hi);
    let mut cfg = WorldConfig::new(DT, V3::ZERO, hi, 0.5 * D, 1);
    cfg.gravity = V3::new(0.0, 0.0, -G);
    cfg.timestep.allow_unstable = true;
    let mut world = World::new(cfg).unwrap();
    world
        .add_material(Material::new(6.3e10, 0.24, RHO_P))
        .unwrap();
    world
        .add_particle(ParticleSpec::at(
            V3::new(0.5 * hi.x, 0.5 * hi.y, hi.z - 0.03),
            0.5 * D,
            0,
        ))
        .unwrap();
    let grid = Grid::new(V3::ZERO, hi, cells).unwrap();
    let bc = Boundaries {
        lo: [Bc::Periodic; 3],
        hi: [Bc::Periodic; 3],
    };
    let fc = FluidConfig::new(grid, bc, RHO_F, MU);
    let fluid = NavierStokes::new(FluidSolver::new(&fc).unwrap());
    let cc = CouplingConfig {
        void: VoidConfig {
            method: VoidMethod::Divided,
            eps_min: 0.3,
            below_min: ClampPolicy::Error,
        },
        models: ForceModels {
            drag: DragLaw::SchillerNaumann,
            pressure_gradient: true,
            buoyancy: true,
            pressure: PressureRef::Modified,
            interp: InterpMode::Weights,
            ..ForceModels::dry()
        },
        props: FluidProps { rho: RHO_F, mu: MU },
        coupling_interval: interval,
    };
    let mut c = Coupler::new(fluid, cc, &world).unwrap();
    let m = world.masses()[0];
    let vp_vol = std::f64::consts::PI * D * D * D / 6.0;
    let w = (m - RHO_F * vp_vol) * G; // buoyant weight, N (acts along −z)
    let h = grid.h;
    let fluid_pz = |c: &Coupler<NavierStokes>| -> f64 {
        let s = c.fluid().solver();
        let f = s.flux(2);
        let mut p = 0.0;
        for k in 0..grid.n[2] {
            for j in 0..grid.n[1] {
                for i in 0..grid.n[0] {
                    p += f[s.face_index(2, i, j, k)];
                }
            }
        }
        // flux = ε_f u_f A; × h_z = ε_f u_f V per face.
        RHO_F * p * h.z
    };
    let steps = (t_end / DT).round() as u64;
    let avg_from = steps - (0.2 / DT).round() as u64;
    let (mut sum_vt, mut sum_vp, mut n) = (0.0, 0.0, 0u64);
    let mut err_max: f64 = 0.0;
    let mut err_end = 0.0;
    let v_box = hi.x * hi.y * hi.z;
    let mut wall = 0.0;
    for s in 1..=steps {
        let t0 = Instant::now();
        c.step(&mut world).unwrap();
        wall += t0.elapsed().as_secs_f64();
        let t = s as f64 * DT;
        if s % interval as u64 == 0 {
            // Ends of fluid steps: the fluid has advanced exactly to t.
            let pz = m * world.velocities()[0].z + fluid_pz(&c);
            let e = (pz + w * t).abs() / (w * t);
            if t >= 0.1 {
                err_max = err_max.max(e);
            }
            err_end = e;
        }
        if s > avg_from {
            let uf = fluid_pz(&c) / (RHO_F * v_box);
            let vz = world.velocities()[0].z;
            sum_vt += -(vz - uf);
            sum_vp += -vz;
            n += 1;
        }
    }
    Settling {
        vt: sum_vt / n as f64,
        vp: sum_vp / n as f64,
        uf_mean: fluid_pz(&c) / (RHO_F * v_box),
        momentum_error: err_max,
        momentum_error_end: err_end,
        fluid_steps: c.fluid_steps(),
        wall_s: wall,
    }
}
