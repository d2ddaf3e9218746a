//! The tangential spring's stiffness, from its oscillation (VALIDATION.md §0, Hertz-Mindlin
//! k_t = 8G*√(R*δ)): a sphere resting on a rigid floor at its static Hertz overlap, nudged
//! sideways, rocks with the contact point sticking, at ω² = k_t(1/m + a²/I) (a = r − δ/2 the
//! lever arm, I = 0.4 m r²). A history advanced by half a step, or a factor 2 in k_t, moves the
//! period by √2.
mod common;
use common::*;
use tsubu_core::*;

#[test]
fn stick_oscillation_period_matches_mindlin_stiffness() {
    let mat = Material::new(1e7, 0.3, 2500.0);
    let r = 5e-3;
    let g = 9.81;
    let mut cfg = WorldConfig::new(
        2e-7,
        V3::new(-0.05, -0.05, -0.05),
        V3::new(0.05, 0.05, 0.05),
        r,
        2,
    );
    cfg.gravity = V3::new(0.0, 0.0, -g);
    cfg.default_pair = pair(1.0, 0.5); // no damping: a clean oscillation
    let mut w = World::new(cfg).unwrap();
    w.add_material(mat).unwrap();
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
    let m = mat.density * 4.0 / 3.0 * core::f64::consts::PI * r * r * r;
    let e_star = mat.youngs_modulus / (1.0 - mat.poisson_ratio * mat.poisson_ratio);
    let g_star = mat.youngs_modulus / (2.0 * (2.0 - mat.poisson_ratio) * (1.0 + mat.poisson_ratio));
    let delta = (m * g / ((4.0 / 3.0) * e_star * r.sqrt())).powf(2.0 / 3.0);
    let v0 = 1e-4;
    w.add_particle(ParticleSpec {
        velocity: V3::new(v0, 0.0, 0.0),
        ..ParticleSpec::at(V3::new(0.0, 0.0, r - delta), r, 0)
    })
    .unwrap();
    let kt = 8.0 * g_star * (r * delta).sqrt();
    let a = r - 0.5 * delta;
    let omega = (kt * (1.0 / m + a * a / (0.4 * m * r * r))).sqrt();
    let period = 2.0 * core::f64::consts::PI / omega;
    // The contact point's velocity u = v_x − ω_y a oscillates as v0 cos(ω t): time its sign
    // changes over several periods.
    let mut crossings = vec![];
    let mut last = v0;
    let steps = (6.0 * period / w.dt()) as u64;
    for _ in 0..steps {
        w.step().unwrap();
        let u = w.velocities()[0].x - w.omegas()[0].y * a;
        if (u > 0.0) != (last > 0.0) {
            crossings.push(w.time());
        }
        last = u;
    }
    assert!(crossings.len() >= 10, "{} sign changes", crossings.len());
    let measured =
        2.0 * (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        rel(measured, period) < 0.01,
        "period {measured} vs Mindlin {period}"
    );
    // It sticks: the tangential force stays below the Coulomb cap (no sliding).
    assert!(
        kt * v0 / omega < 0.5 * m * g,
        "the test must stay in the sticking regime"
    );
}
