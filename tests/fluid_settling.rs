//! Terminal settling of a 1 mm glass sphere in quiescent water (VALIDATION.md §3: 0.14607 m/s,
//! 2 %), Schiller–Naumann drag + buoyancy recomputed every DEM step through the World API.
use tsubu_core::fluid::drag::{terminal_velocity_sn, DragLaw};
use tsubu_core::fluid::exchange::{
    Exchange, FluidFields, FluidProps, ForceModels, Particles, PressureRef,
};
use tsubu_core::fluid::interp::InterpMode;
use tsubu_core::fluid::Grid;
use tsubu_core::*;

const G: f64 = 9.81;
const RHO_P: f64 = 2500.0;
const RHO_F: f64 = 998.2;
const MU: f64 = 1.002e-3;
const D: f64 = 1e-3;

#[test]
fn fixed_point_terminal_velocity() {
    let u = terminal_velocity_sn(D, RHO_P, RHO_F, MU, G, 1e-14).unwrap();
    // VALIDATION gives 5 digits; an independent Python fixed point gives 0.14607111285171.
    assert!((u - 0.14607).abs() <= 5e-6, "{u}");
    assert!((u - 0.14607111285171073).abs() / u < 1e-9, "{u}");
    // Force balance at the fixed point.
    let beta = DragLaw::SchillerNaumann
        .beta(&tsubu_core::fluid::drag::DragInput {
            d: D,
            eps: 1.0,
            ur: u,
            rho: RHO_F,
            mu: MU,
        })
        .unwrap();
    let w = (RHO_P - RHO_F) * std::f64::consts::PI * D.powi(3) / 6.0 * G;
    assert!((beta * u - w).abs() / w < 1e-12);
}

#[test]
fn dem_stepped_sphere_reaches_the_terminal_velocity() {
    let dt = 1e-4;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-0.01, -0.01, -0.5),
        V3::new(0.01, 0.01, 0.5),
        0.5 * D,
        1,
    );
    cfg.gravity = V3::new(0.0, 0.0, -G);
    // A single sphere with no contacts: the contact time-step limit does not apply.
    cfg.timestep.allow_unstable = true;
    let mut world = World::new(cfg).unwrap();
    world
        .add_material(Material::new(6.3e10, 0.24, RHO_P))
        .unwrap();
    world
        .add_particle(ParticleSpec::at(V3::new(0.0, 0.0, 0.45), 0.5 * D, 0))
        .unwrap();
    // Quiescent water on a coarse grid over the domain: u = 0, ε = 1, modified pressure
    // (hydrostatic removed) so ∇p' = 0 and buoyancy is the explicit −ρ_f V_p g.
    let grid = Grid::new(
        V3::new(-0.01, -0.01, -0.5),
        V3::new(0.01, 0.01, 0.5),
        [1, 1, 10],
    )
    .unwrap();
    let u = vec![V3::ZERO; grid.cells()];
    let eps = vec![1.0; grid.cells()];
    let gp = vec![V3::ZERO; grid.cells()];
    let models = ForceModels {
        drag: DragLaw::SchillerNaumann,
        buoyancy: true,
        pressure: PressureRef::Modified,
        interp: InterpMode::Trilinear,
        ..ForceModels::dry()
    };
    let props = FluidProps { rho: RHO_F, mu: MU };
    let mut ex = Exchange::new(grid, models, props, world.config().gravity, 1, 1).unwrap();
    let fluid = FluidFields {
        u: &u,
        eps: &eps,
        grad_p: &gp,
    };
    let mut v_at = Vec::new();
    let steps = 8000; // 0.8 s, about 30 relaxation times m/β
    for s in 0..steps {
        ex.particle_forces(&fluid, &Particles::of(&world), None, dt)
            .unwrap();
        ex.apply(&mut world).unwrap();
        world.step().unwrap();
        if s % 1000 == 999 {
            v_at.push(-world.velocities()[0].z);
        }
    }
    let vt = -world.velocities()[0].z;
    let fp = terminal_velocity_sn(D, RHO_P, RHO_F, MU, G, 1e-14).unwrap();
    eprintln!("settling speed every 0.1 s: {v_at:?}; final {vt}, fixed point {fp}");
    assert!((vt - 0.14607).abs() / 0.14607 < 0.02, "{vt}");
    // At steady state the drag recomputed from the current velocity balances weight −
    // buoyancy exactly: the stepped value is the fixed point.
    assert!((vt - fp).abs() / fp < 1e-6, "{vt} vs {fp}");
    // Monotone approach from rest (no overshoot with explicit drag at dt ≪ m/β).
    for w in v_at.windows(2) {
        assert!(w[1] >= w[0] - 1e-12, "{v_at:?}");
    }
    // 95 % of the terminal speed within 0.1 s: m/β at the terminal Re is ~0.025 s.
    assert!(v_at[0] > 0.95 * fp, "{v_at:?}");
}

/// Start from rest with and without virtual mass (C_vm = 0.5): the initial acceleration is
/// (ρ_p − ρ_f) g / (ρ_p + C_vm ρ_f) (drag is still < 1 % of the weight after 1 ms); the terminal
/// velocity does not change.
#[test]
fn virtual_mass_slows_the_start_not_the_terminal_velocity() {
    let dt = 1e-4;
    for cvm in [0.0, 0.5] {
        let mut cfg = WorldConfig::new(
            dt,
            V3::new(-0.01, -0.01, -0.5),
            V3::new(0.01, 0.01, 0.5),
            0.5 * D,
            1,
        );
        cfg.gravity = V3::new(0.0, 0.0, -G);
        cfg.timestep.allow_unstable = true;
        let mut world = World::new(cfg).unwrap();
        world
            .add_material(Material::new(6.3e10, 0.24, RHO_P))
            .unwrap();
        world
            .add_particle(ParticleSpec::at(V3::new(0.0, 0.0, 0.45), 0.5 * D, 0))
            .unwrap();
        let grid = Grid::new(
            V3::new(-0.01, -0.01, -0.5),
            V3::new(0.01, 0.01, 0.5),
            [1, 1, 10],
        )
        .unwrap();
        let u = vec![V3::ZERO; grid.cells()];
        let eps = vec![1.0; grid.cells()];
        let gp = vec![V3::ZERO; grid.cells()];
        let models = ForceModels {
            drag: DragLaw::SchillerNaumann,
            buoyancy: true,
            virtual_mass: cvm,
            pressure: PressureRef::Modified,
            interp: InterpMode::Trilinear,
            ..ForceModels::dry()
        };
        let props = FluidProps { rho: RHO_F, mu: MU };
        let mut ex = Exchange::new(grid, models, props, world.config().gravity, 1, 1).unwrap();
        let fluid = FluidFields {
            u: &u,
            eps: &eps,
            grad_p: &gp,
        };
        let mut v1ms = 0.0;
        for s in 0..8000 {
            ex.particle_forces(&fluid, &Particles::of(&world), None, dt)
                .unwrap();
            ex.apply(&mut world).unwrap();
            world.step().unwrap();
            if s == 9 {
                v1ms = -world.velocities()[0].z;
            }
        }
        let a0 = (RHO_P - RHO_F) * G / (RHO_P + cvm * RHO_F);
        let want = a0 * 1e-3;
        eprintln!("C_vm {cvm}: v(1 ms) = {v1ms:.6e}, a0·t = {want:.6e}");
        assert!(
            (v1ms - want).abs() / want < 0.02,
            "C_vm {cvm}: {v1ms} vs {want}"
        );
        let fp = terminal_velocity_sn(D, RHO_P, RHO_F, MU, G, 1e-14).unwrap();
        let vt = -world.velocities()[0].z;
        assert!((vt - fp).abs() / fp < 1e-6, "C_vm {cvm}: {vt} vs {fp}");
    }
}

#[path = "common/settling.rs"]
mod settling;

/// Two-way coupling (VALIDATION.md §3 terminal velocity; issue 6): the sphere settles in a
/// 24 × 24 × 240 mm periodic box of water, 3 × 3 × 30 cells of 8 mm (ε ≈ 0.999 in the
/// sphere's cell), the fluid feeling the drag. Checks: (1) the settling speed relative to the
/// box's mean fluid velocity is within 2 % of the one-way fixed point 0.14607 m/s (the
/// sphere's own disturbance of its cell's velocity is the difference: measured +0.23 %, so
/// also within 1 %); (2) total momentum (sphere + fluid) = buoyant weight × t to 1e-5 relative
/// at every fluid step after 0.1 s (measured 1.8e-6; no walls, so nothing else acts on the
/// system; the remainder is the pressure-solve tolerance and the lag of the fluid's drag
/// coefficient, frozen over a fluid step); (3) the fluid moves down on the whole (it took the
/// sphere's momentum). Coupling interval 1 (benches/fluid_accuracy.rs runs 1 to 50).
#[test]
fn two_way_settling_in_a_periodic_box() {
    let r = settling::settle([3, 3, 30], [0.024, 0.024, 0.24], 1, 1.0);
    let fp = terminal_velocity_sn(D, RHO_P, RHO_F, MU, G, 1e-14).unwrap();
    eprintln!(
        "two-way: v_rel {:.6} (sphere {:.6}, fluid mean {:.3e}) vs one-way {fp:.6} ({:+.3} %); \
         momentum error max {:.3e}, end {:.3e}; {} fluid steps, {:.2} s",
        r.vt,
        r.vp,
        r.uf_mean,
        100.0 * (r.vt / fp - 1.0),
        r.momentum_error,
        r.momentum_error_end,
        r.fluid_steps,
        r.wall_s
    );
    assert!((r.vt - fp).abs() / fp < 0.02, "{} vs {fp}", r.vt);
    assert!((r.vt - fp).abs() / fp < 0.01, "{} vs {fp}", r.vt);
    assert!(r.momentum_error < 1e-5, "{}", r.momentum_error);
    assert!(r.momentum_error_end < 1e-5, "{}", r.momentum_error_end);
    assert!(r.uf_mean < 0.0, "{}", r.uf_mean);
}
