//! Chung & Ooi (2011) impact benchmarks 1, 2, 3 and 7 (shared/VALIDATION.md §1, contact
//! relations §0), with the tolerances given there.
mod common;
use common::*;
use tsubu_core::*;

/// Two identical spheres head-on at ±v (or, with `wall`, one sphere onto a rigid plane at x=0).
fn impact(m: Material, r: f64, v: f64, e: f64, damping: Damping, wall: bool) -> Impact {
    let model = ContactModel {
        damping,
        ..hertz_elastic()
    };
    // dt: a few thousand steps per collision.
    let mstar =
        if wall { 1.0 } else { 0.5 } * m.density * 4.0 / 3.0 * core::f64::consts::PI * r * r * r;
    let cfg_e = m.youngs_modulus
        / (if wall { 1.0 } else { 2.0 } * (1.0 - m.poisson_ratio * m.poisson_ratio));
    let rstar = if wall { r } else { 0.5 * r };
    let tc = 2.9432752 * timestep::hertz_max_overlap(cfg_e, rstar, mstar, v) / v;
    let dt = tc / 4000.0;
    let mut w = world(dt, r, 20.0 * r, 2, model, pair(e, 0.0), m);
    let gap = 1e-3 * r;
    let mut ids = vec![];
    if wall {
        let rigid = w.add_material(Material::rigid()).unwrap();
        w.add_wall(Wall {
            shape: WallShape::Plane {
                point: V3::ZERO,
                normal: V3::X,
            },
            material: rigid,
            motion: WallMotion::default(),
        })
        .unwrap();
        ids.push(
            w.add_particle(ParticleSpec {
                velocity: V3::new(-v, 0.0, 0.0),
                ..ParticleSpec::at(V3::new(r + gap, 0.0, 0.0), r, 0)
            })
            .unwrap(),
        );
    } else {
        for s in [-1.0, 1.0] {
            ids.push(
                w.add_particle(ParticleSpec {
                    velocity: V3::new(-s * v, 0.0, 0.0),
                    ..ParticleSpec::at(V3::new(s * (r + 0.5 * gap), 0.0, 0.0), r, 0)
                })
                .unwrap(),
            );
        }
    }
    measure_impact(&mut w, r, v, wall, ids[0])
}

#[test]
fn test1_two_spheres_head_on_glass_and_limestone() {
    for (m, d, f, t) in [
        (
            Material::new(4.8e10, 0.20, 2800.0),
            274.11e-6,
            10.697e3,
            40.34e-6,
        ),
        (
            Material::new(2.0e10, 0.25, 2500.0),
            368.30e-6,
            7.108e3,
            54.20e-6,
        ),
    ] {
        let r = impact(m, 0.01, 10.0, 1.0, Damping::Unclipped, false);
        assert!(
            rel(r.delta_max, d) < 0.01,
            "delta_max {} vs {}",
            r.delta_max,
            d
        );
        assert!(rel(r.force_max, f) < 0.01, "F_max {} vs {}", r.force_max, f);
        assert!(rel(r.duration, t) < 0.01, "t_c {} vs {}", r.duration, t);
        assert!((r.rebound - 1.0).abs() < 1e-4, "rebound {}", r.rebound);
    }
}

#[test]
fn test2_sphere_on_rigid_wall_al_and_mg() {
    for (m, d, f, t) in [
        (
            Material::new(7.0e10, 0.30, 2699.0),
            49.72e-6,
            11.370e3,
            731.7e-6,
        ),
        (
            Material::new(4.0e10, 0.35, 1800.0),
            52.12e-6,
            7.233e3,
            767.1e-6,
        ),
    ] {
        let r = impact(m, 0.1, 0.2, 1.0, Damping::Unclipped, true);
        assert!(
            rel(r.delta_max, d) < 0.01,
            "delta_max {} vs {}",
            r.delta_max,
            d
        );
        assert!(rel(r.force_max, f) < 0.01, "F_max {} vs {}", r.force_max, f);
        assert!(rel(r.duration, t) < 0.01, "t_c {} vs {}", r.duration, t);
    }
}

#[test]
fn test3_restitution_unclipped_returns_e() {
    for m in [
        Material::new(3.8e11, 0.23, 4000.0),
        Material::new(1.0e11, 0.25, 7000.0),
    ] {
        for e in [0.2, 0.4, 0.6, 0.8, 1.0] {
            let r = impact(m, 2.5e-3, 3.9, e, Damping::Unclipped, true);
            assert!(
                (r.rebound - e).abs() < 0.005,
                "e {e}: rebound {}",
                r.rebound
            );
        }
    }
}

#[test]
fn test3_restitution_clipped_matches_table() {
    let m = Material::new(3.8e11, 0.23, 4000.0);
    for (e, expect) in [
        (0.1, 0.2527),
        (0.2, 0.3249),
        (0.4, 0.4720),
        (0.6, 0.6323),
        (0.8, 0.8081),
        (0.9, 0.9020),
    ] {
        let r = impact(m, 2.5e-3, 3.9, e, Damping::Clipped, true);
        assert!(
            (r.rebound - expect).abs() < 0.005,
            "e {e}: clipped rebound {} vs {expect}",
            r.rebound
        );
    }
}

#[test]
fn test7_opposite_spins_no_slip() {
    let m = Material::new(7.0e10, 0.33, 2700.0);
    let r = 0.1;
    let v = 0.2;
    let w0 = 5.0;
    let model = ContactModel::default();
    let mut w = world(2e-7, r, 2.0, 2, model, pair(0.5, 0.4), m);
    let a = w
        .add_particle(ParticleSpec {
            velocity: V3::new(v, 0.0, 0.0),
            omega: V3::new(0.0, 0.0, w0),
            ..ParticleSpec::at(V3::new(-r - 1e-5, 0.0, 0.0), r, 0)
        })
        .unwrap();
    let b = w
        .add_particle(ParticleSpec {
            velocity: V3::new(-v, 0.0, 0.0),
            omega: V3::new(0.0, 0.0, -w0),
            ..ParticleSpec::at(V3::new(r + 1e-5, 0.0, 0.0), r, 0)
        })
        .unwrap();
    let mut touched = false;
    for _ in 0..20_000 {
        w.step().unwrap();
        let p = w.positions();
        let d = (p[1] - p[0]).norm();
        if d < 2.0 * r {
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched);
    for (id, s) in [(a, 1.0), (b, -1.0)] {
        let i = w.index_of(id).unwrap();
        let om = w.omegas()[i];
        assert!(rel(om.z, s * w0) < 1e-6, "spin {om:?}");
        let vel = w.velocities()[i];
        assert!(
            vel.y.abs() < 1e-6 * v && vel.z.abs() < 1e-6 * v,
            "tangential COM speed {vel:?}"
        );
        assert!(vel.x * s < 0.0, "must have rebounded");
    }
}
