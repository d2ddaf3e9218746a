//! Impacts up to 100 m/s.
//!
//! The core has no overlap guard: a step is never refused because an overlap is large. What
//! protects a fast impact is the time-step check (core/src/timestep.rs): with the impact speed as
//! `characteristic_velocity`, a dt giving fewer than 1/collision_fraction = 20 steps per Hertz
//! collision is refused with `Error::UnstableTimestep`. At an accepted dt the peak overlap is
//! the undamped Hertz value `δ_max = [15 m* v²/(16 E* √R*)]^{2/5}`, which these tests check
//! (within 2 %), and with it the documented fraction of the radius:
//!
//! * steel (E = 2.1e11, ν = 0.3, ρ = 7800), R = 1 mm, on a rigid plane at 100 m/s: Hertz
//!   δ_max/R = 7.07 % (measured 7.07 %, 40 steps, dt = 1.04e-7 s), bound asserted 8 %; at 10 m/s
//!   1.12 % (bound 2 %); two such spheres head-on at 100 m/s relative (R* = R/2, m* = m/2):
//!   δ_max/R = 8.12 % of one radius (measured 8.10 %), bound asserted 9 %.
//! * glass-like (E = 6.3e10, ρ = 2500) on the plane at 100 m/s: δ_max/R = 7.26 % (measured
//!   7.26 %), bound asserted 8 %.
//!
//! Not covered, because it does not hold: soft materials at 100 m/s. The Hertz overlap then
//! exceeds the radius (E = 1e7, ρ = 2500: the centre reaches z = −1.4 R below a plane) and the
//! step is not refused; the core has no overlap guard (see the report of the extremes suite).
//!
//! Criteria: the default check (characteristic speed 1 m/s) accepts a dt that the check with
//! 100 m/s refuses, naming both critical steps; at the accepted dt nothing becomes non-finite,
//! the sphere never crosses the plane, the peak overlap matches Hertz, the rebound speed with
//! e = 1 equals the impact speed to 1e-3 and Σ m v of the head-on pair is conserved exactly.
use tsubu_core::timestep::hertz_max_overlap;
use tsubu_core::*;

const R: f64 = 1e-3;
const NU: f64 = 0.3;

fn config(dt: f64, v_char: f64, e: f64) -> WorldConfig {
    let h = 0.02;
    let mut cfg = WorldConfig::new(dt, V3::new(-h, -h, -h), V3::new(h, h, h), R, 4);
    cfg.gravity = V3::ZERO;
    cfg.contact = ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: e,
        friction: 0.0,
        ..PairProps::default()
    };
    cfg.timestep.characteristic_velocity = v_char;
    cfg
}

fn wall_world(dt: f64, v_char: f64, e: f64, e_mod: f64, rho: f64, v: f64) -> World {
    let mut w = World::new(config(dt, v_char, e)).unwrap();
    let m = w.add_material(Material::new(e_mod, NU, rho)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    w.add_particle(ParticleSpec {
        position: V3::new(0.0, 0.0, 1.2 * R),
        velocity: V3::new(0.0, 0.0, -v),
        omega: V3::ZERO,
        radius: R,
        material: m,
    })
    .unwrap();
    w
}

fn pair_world(dt: f64, v_char: f64, e: f64, e_mod: f64, rho: f64, v: f64) -> World {
    let mut w = World::new(config(dt, v_char, e)).unwrap();
    let m = w.add_material(Material::new(e_mod, NU, rho)).unwrap();
    for s in [-1.0, 1.0] {
        w.add_particle(ParticleSpec {
            position: V3::new(s * 1.2 * R, 0.0, 0.0),
            velocity: V3::new(-s * 0.5 * v, 0.0, 0.0),
            omega: V3::ZERO,
            radius: R,
            material: m,
        })
        .unwrap();
    }
    w
}

fn largest_accepted(probe: &World) -> f64 {
    let (ray, col) = probe.critical_steps();
    let t = probe.config().timestep;
    (t.rayleigh_fraction * ray).min(t.collision_fraction * col)
}

fn finite(w: &World) -> bool {
    (0..w.len()).all(|i| {
        w.positions()[i].is_finite() && w.velocities()[i].is_finite() && w.omegas()[i].is_finite()
    })
}

/// Runs the wall impact; returns (peak overlap, rebound speed, lowest centre height, steps).
fn run_wall(w: &mut World) -> (f64, f64, f64, u64) {
    let mut peak = 0.0f64;
    let mut zmin = f64::INFINITY;
    let mut touched = false;
    let mut steps = 0;
    loop {
        w.step().unwrap();
        steps += 1;
        assert!(finite(w), "non-finite state at step {steps}");
        let z = w.positions()[0].z;
        zmin = zmin.min(z);
        peak = peak.max(R - z);
        if z < R {
            touched = true;
        } else if touched {
            break;
        }
        assert!(steps < 100_000, "no rebound");
    }
    (peak, w.velocities()[0].z, zmin, steps)
}

#[test]
fn time_step_check_at_100_m_s_refuses_too_few_steps_per_collision() {
    let (e_mod, rho, v) = (2.1e11, 7800.0, 100.0);
    let dt1 = largest_accepted(&wall_world(1.0, 1.0, 1.0, e_mod, rho, v));
    let dt100 = largest_accepted(&wall_world(1.0, 100.0, 1.0, e_mod, rho, v));
    println!("steel, R = 1 mm: dt_max(v_char = 1) = {dt1:.3e}, dt_max(v_char = 100) = {dt100:.3e}");
    assert!(dt100 < 0.5 * dt1, "{dt100} vs {dt1}");
    // The step accepted for 1 m/s is refused for 100 m/s, before anything moves.
    let mut w = wall_world(dt1, 100.0, 1.0, e_mod, rho, v);
    let e = w.step();
    match e {
        Err(Error::UnstableTimestep {
            dt,
            rayleigh,
            collision,
            collision_fraction,
            ..
        }) => {
            assert_eq!(dt, dt1);
            assert!(dt > collision_fraction * collision);
            assert!(rayleigh > 0.0 && rayleigh.is_finite());
            let msg = e.unwrap_err().to_string();
            assert!(msg.contains("too large"), "{msg}");
        }
        other => panic!("expected UnstableTimestep, got {other:?}"),
    }
    assert!(!w.is_poisoned());
    assert_eq!(w.step_count(), 0);
    assert_eq!(w.positions()[0], V3::new(0.0, 0.0, 1.2 * R));
    // The collision-time limit is the one that binds: ≥ 20 steps per collision at 100 m/s.
    let mut ok = wall_world(dt100, 100.0, 1.0, e_mod, rho, v);
    ok.step().unwrap();
}

fn wall_case(e_mod: f64, rho: f64, v: f64, bound: f64) {
    let dt = largest_accepted(&wall_world(1.0, v, 1.0, e_mod, rho, v));
    let mut w = wall_world(dt, v, 1.0, e_mod, rho, v);
    let m = w.masses()[0];
    let e_star = e_mod / (1.0 - NU * NU);
    let hertz = hertz_max_overlap(e_star, R, m, v);
    let (peak, v_out, zmin, steps) = run_wall(&mut w);
    println!(
        "wall E {e_mod:.1e} rho {rho} v {v}: dt {dt:.3e}, {steps} steps, peak overlap/R {:.4} \
         (Hertz {:.4}), rebound/v {:.6}, min z/R {:.4}",
        peak / R,
        hertz / R,
        v_out / v,
        zmin / R
    );
    assert!(
        (peak - hertz).abs() <= 0.02 * hertz,
        "peak {peak} vs Hertz {hertz}"
    );
    assert!(peak < bound * R, "peak overlap {} R", peak / R);
    assert!(zmin > 0.0, "centre crossed the wall");
    assert!((v_out / v - 1.0).abs() < 1e-3, "rebound {}", v_out / v);
}

#[test]
fn steel_sphere_on_a_rigid_plane_at_100_m_s() {
    wall_case(2.1e11, 7800.0, 100.0, 0.08);
    wall_case(2.1e11, 7800.0, 10.0, 0.02);
}

#[test]
fn glass_sphere_on_a_rigid_plane_at_100_m_s() {
    wall_case(6.3e10, 2500.0, 100.0, 0.08);
}

#[test]
fn head_on_steel_pair_at_100_m_s_conserves_momentum() {
    let (e_mod, rho, v) = (2.1e11, 7800.0, 100.0);
    for e in [1.0, 0.01] {
        let dt = largest_accepted(&pair_world(1.0, v, e, e_mod, rho, v));
        let mut w = pair_world(dt, v, e, e_mod, rho, v);
        let m = w.masses()[0];
        let p0 = w.velocities()[0] * m + w.velocities()[1] * m;
        let e_star = e_mod / (2.0 * (1.0 - NU * NU));
        let hertz = hertz_max_overlap(e_star, 0.5 * R, 0.5 * m, v);
        let mut peak = 0.0f64;
        let mut touched = false;
        let mut steps = 0u64;
        loop {
            w.step().unwrap();
            steps += 1;
            assert!(finite(&w));
            let d = (w.positions()[1] - w.positions()[0]).norm();
            peak = peak.max(2.0 * R - d);
            if d < 2.0 * R {
                touched = true;
            } else if touched {
                break;
            }
            assert!(steps < 100_000);
        }
        let p1 = w.velocities()[0] * m + w.velocities()[1] * m;
        let dp = (p1 - p0).norm() / (m * v);
        let vrel = (w.velocities()[1] - w.velocities()[0]).x;
        println!(
            "pair e {e}: dt {dt:.3e}, {steps} steps, peak overlap/R {:.4} (Hertz {:.4}), \
             rebound/v {:.5}, |dP|/(m v) {dp:.1e}",
            peak / R,
            hertz / R,
            vrel / v
        );
        assert!(dp <= 1e-14, "momentum changed by {dp}");
        assert!(peak < 0.09 * R, "peak overlap {} R", peak / R);
        if e == 1.0 {
            assert!((peak - hertz).abs() <= 0.02 * hertz, "{peak} vs {hertz}");
            assert!((vrel / v - 1.0).abs() < 1e-3);
        } else {
            assert!(peak < hertz);
            assert!(vrel / v > 0.0 && vrel / v < 0.02, "rebound {}", vrel / v);
        }
    }
}
