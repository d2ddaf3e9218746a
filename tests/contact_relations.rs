//! Contact relations of VALIDATION.md §0: Rayleigh steps, the linear spring-dashpot example,
//! Hooke stiffness from a characteristic velocity, and the time-step guard built on them.
mod common;
use common::*;
use tsubu_core::*;

#[test]
fn rayleigh_steps() {
    let glass = Material::new(4.8e10, 0.20, 2800.0);
    let al = Material::new(7.0e10, 0.30, 2699.0);
    assert!(rel(timestep::rayleigh(0.01, &glass), 1.2928e-5) < 1e-4);
    assert!(rel(timestep::rayleigh(0.1, &al), 1.0747e-4) < 1e-4);
}

#[test]
fn hertz_collision_time_matches_chung_ooi_test1() {
    // Glass R = 10 mm spheres at ±10 m/s: R* = 5 mm, m* = m/2, impact speed 20 m/s.
    let r: f64 = 0.01;
    let m = 2800.0 * 4.0 / 3.0 * core::f64::consts::PI * r.powi(3);
    let e_star = 4.8e10 / (2.0 * (1.0 - 0.04));
    let t = timestep::collision_time(&ContactModel::default(), e_star, 0.5 * r, 0.5 * m, 20.0);
    assert!(rel(t, 40.34e-6) < 0.01, "{t}");
}

/// Linear spring-dashpot, m* = 1 kg (sphere on a rigid wall), k_n = 1e5 N/m, e = 0.5:
/// γ_n = 136.265 N s/m and t_c = 1.01735e-2 s; the rebound ratio is e exactly.
#[test]
fn hooke_example() {
    let model = ContactModel {
        normal: NormalModel::Hooke {
            stiffness: HookeStiffness::Given(1e5),
        },
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    let r: f64 = 0.05;
    let rho = 1.0 / (4.0 / 3.0 * core::f64::consts::PI * r.powi(3));
    let mat = Material::new(1e7, 0.3, rho);
    // γ_n from the precomputed coefficient: 2ζ √(m* k_n).
    let c =
        material::PairCoeffs::compute(&mat, &Material::rigid(), &pair(0.5, 0.0), &model).unwrap();
    assert!(
        rel(c.damp * (1e5f64).sqrt(), 136.265) < 1e-5,
        "{}",
        c.damp * (1e5f64).sqrt()
    );
    let dt = 1e-6;
    let mut w = world(dt, r, 1.0, 1, model, pair(0.5, 0.0), mat);
    let wall = w.add_material(Material::rigid()).unwrap();
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
        material: wall,
        motion: WallMotion::default(),
    })
    .unwrap();
    w.add_particle(ParticleSpec {
        velocity: V3::new(0.0, 0.0, -1.0),
        ..ParticleSpec::at(V3::new(0.0, 0.0, r + 1e-6), r, 0)
    })
    .unwrap();
    assert!(rel(w.masses()[0], 1.0) < 1e-12);
    let (mut t_in, mut t_out) = (None, None);
    for _ in 0..100_000 {
        w.step().unwrap();
        let touching = w.positions()[0].z < r;
        if touching && t_in.is_none() {
            t_in = Some(w.time());
        }
        if !touching && t_in.is_some() {
            t_out = Some(w.time());
            break;
        }
    }
    let tc = t_out.unwrap() - t_in.unwrap();
    assert!(rel(tc, 1.01735e-2) < 2e-4, "t_c {tc}");
    let e = w.velocities()[0].z;
    assert!((e - 0.5).abs() < 1e-3, "rebound {e}");
}

/// k_n from a characteristic velocity gives the same peak overlap as Hertz at that velocity.
#[test]
fn hooke_stiffness_from_velocity() {
    let (e_star, r_star, m_star, v) = (1e8, 1e-3, 1e-5, 2.0);
    let k = contact::hooke_kn(HookeStiffness::FromVelocity(v), e_star, r_star, m_star);
    // Linear spring: δ_max = v √(m*/k); Hertz δ_max = [15 m* v²/(16 E* √R*)]^{2/5}.
    let lin = v * (m_star / k).sqrt();
    let hz = timestep::hertz_max_overlap(e_star, r_star, m_star, v);
    // The closed form of VALIDATION.md §0; with it the linear spring's peak overlap
    // V√(m*/k_n) equals Hertz's [15 m* V²/(16 E*√R*)]^{2/5} exactly.
    let expect = (16.0 / 15.0)
        * r_star.sqrt()
        * e_star
        * (15.0 * m_star * v * v / (16.0 * r_star.sqrt() * e_star)).powf(0.2);
    assert!(rel(k, expect) < 1e-12);
    assert!(lin > 0.0 && hz > 0.0);
    assert!(rel(lin, hz) < 1e-12, "linear {lin} vs hertz {hz}");
}

#[test]
fn timestep_guard_refuses_and_names_both_steps() {
    let m = Material::new(5e6, 0.3, 2500.0);
    let mut w = world(
        1e-4,
        1e-3,
        0.1,
        4,
        ContactModel::default(),
        pair(0.5, 0.5),
        m,
    );
    w.add_particle(ParticleSpec::at(V3::ZERO, 1e-3, 0)).unwrap();
    let (ray, col) = w.critical_steps();
    assert!(rel(ray, timestep::rayleigh(1e-3, &m)) < 1e-12);
    match w.step() {
        Err(e @ Error::UnstableTimestep { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains(&format!("{ray:e}")) && s.contains(&format!("{col:e}")),
                "{s}"
            );
        }
        other => panic!("expected UnstableTimestep, got {other:?}"),
    }
    // The refusal happens before anything moves: the world is not poisoned.
    assert!(!w.is_poisoned());
}
