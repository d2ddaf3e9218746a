//! Extremes of the material and pair parameters, in SI without rescaling: Young's modulus from
//! 1e5 to 2.1e11 Pa, restitution 0.01 and 1, friction 0 and 1.5, rolling friction up to 0.5
//! (both rolling models), radii from 10 µm to 1 m and densities from 10 to 20 000 kg/m³.
//!
//! Each case runs at the largest step the time-step check accepts (the documented fractions:
//! 0.25 of the Rayleigh step, 0.05 of the Hertz collision time at the impact speed, which is
//! set as the characteristic velocity; 1.01 × that step is checked to be refused). Scenes, both
//! with gravity off and fixed walls, so no external work: a pair (two spheres, oblique impact
//! with impact parameter 0.3, with spin, no walls) and a sphere hitting a rigid plane at 45°
//! with spin. The impact speed is the smaller of 1 m/s and the speed whose undamped Hertz peak
//! overlap `δ_max = [15 m* v²/(16 E* √R*)]^{2/5}` is 2 % of the radius, so that soft materials
//! are tested in the regime the Hertz law is meant for.
//!
//! Criteria (E_m = kinetic + Hertz normal elastic energy `(8/15)E*√R* δ^{5/2}`):
//!
//! * every position, velocity, angular velocity, force and torque stays finite;
//! * pair scene: Σ m v conserved to 1e-12 of m v (measured: exactly, 0.0);
//! * e = 1, μ = 0, μ_r = 0: `|E_m(t) − E_m(0)| < 1e-2 E_m(0)` during contact (measured at most
//!   2.2e-3: the step is the largest accepted, ~20 steps per collision) and `< 1e-3` after
//!   separation (measured at most 3.9e-4, a single collision at the largest step);
//! * μ = 0 otherwise: `E_m(t) ≤ E_m(0)(1 + 1e-3)` at every step (measured: never above E_m(0));
//! * μ > 0: the kinetic energy alone `KE(t) ≤ E_m(0)(1 + 1e-3)` at every step (measured at most
//!   1.6e-4 above, with e = 1 at E = 2.1e11), because part of the energy sits in the tangential
//!   spring during contact (see below);
//! * out of contact at the end: `KE ≤ E_m(0)(1 + 1e-3)`;
//! * μ = 0: normal rebound ratio within 0.01 of e = 0.01 (measured 0.0053 to 0.0081) and within
//!   1e-3 of e = 1 for the plane (for the oblique pair the normal turns during contact);
//!   μ > 0: the rebound ratio is positive and at most 1.05 e;
//! * the plane: the sphere's centre never crosses it.
//!
//! Found, and not asserted: `World::energy().elastic` counts `½k_tξ²` for the tangential
//! spring, and this exceeds the work put into it. In the plane scene with e = 0.01, μ = 1.5 and
//! spin, `World::energy().total()` rises to 3.4 × its initial value during the contact (2.4 above;
//! with e = 1, μ = 1.5: 8 %; E = 2.1e11, R = 10 µm, e = 0.5, μ = 0.5: 0.6 %) while the kinetic
//! energy only falls. Two causes in core/src/contact.rs: while sliding, the spring is rescaled
//! to carry the whole capped force (`ξ = F_t/k_t`, including the damping part), and with Hertz
//! `k_t = 8G*√(R*δ)` grows with δ at fixed ξ; near the first touch k_t → 0, so `½|F_t|²/k_t`
//! is large. The motion itself never gains energy.
use tsubu_core::timestep::hertz_max_overlap;
use tsubu_core::*;

#[derive(Clone, Copy, Debug)]
struct Case {
    e_mod: f64,
    density: f64,
    radius: f64,
    restitution: f64,
    friction: f64,
    rolling_friction: f64,
    rolling: Rolling,
}

const NU: f64 = 0.3;

fn model(c: &Case) -> ContactModel {
    ContactModel {
        tangential: Tangential::History,
        rolling: c.rolling,
        ..ContactModel::default()
    }
}

fn props(c: &Case) -> PairProps {
    PairProps {
        restitution: c.restitution,
        friction: c.friction,
        rolling_friction: c.rolling_friction,
        ..PairProps::default()
    }
}

/// Effective modulus of two spheres of the same material, and of a sphere on a rigid wall.
fn e_star_pair(c: &Case) -> f64 {
    c.e_mod / (2.0 * (1.0 - NU * NU))
}

fn mass(c: &Case) -> f64 {
    c.density * 4.0 / 3.0 * std::f64::consts::PI * c.radius.powi(3)
}

/// Impact speed: min(1 m/s, speed giving δ_max = 2 % of R) for the sphere-sphere impact.
fn impact_speed(c: &Case) -> f64 {
    let d1 = hertz_max_overlap(e_star_pair(c), 0.5 * c.radius, 0.5 * mass(c), 1.0);
    let target = 0.02 * c.radius;
    if d1 <= target {
        1.0
    } else {
        // δ_max ∝ v^{4/5}
        (target / d1).powf(1.25)
    }
}

fn config(c: &Case, dt: f64, v: f64, half: f64) -> WorldConfig {
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        c.radius,
        4,
    );
    cfg.gravity = V3::ZERO;
    cfg.contact = model(c);
    cfg.default_pair = props(c);
    cfg.timestep.characteristic_velocity = v;
    cfg
}

/// The largest dt the check accepts for this world, found from its critical steps, and checked:
/// that dt is accepted, 1 % more is refused.
fn dt_max(build: &dyn Fn(f64) -> World) -> f64 {
    let probe = build(1.0);
    let (ray, col) = probe.critical_steps();
    let t = probe.config().timestep;
    let dt = (t.rayleigh_fraction * ray).min(t.collision_fraction * col);
    let mut over = build(dt * 1.01);
    assert!(
        matches!(over.step(), Err(Error::UnstableTimestep { .. })),
        "dt 1.01 × the limit was accepted"
    );
    dt
}

fn assert_finite(w: &World, what: &str) {
    for i in 0..w.len() {
        assert!(
            w.positions()[i].is_finite()
                && w.velocities()[i].is_finite()
                && w.omegas()[i].is_finite()
                && w.forces()[i].is_finite()
                && w.torques()[i].is_finite(),
            "{what}: non-finite state of particle id {}",
            w.ids()[i]
        );
    }
}

/// Hertz normal elastic energy `(8/15) E* √R* δ^{5/2}` (0 out of contact).
fn hertz_energy(e_star: f64, r_star: f64, delta: f64) -> f64 {
    if delta <= 0.0 {
        0.0
    } else {
        8.0 / 15.0 * e_star * r_star.sqrt() * delta.powf(2.5)
    }
}

fn momentum(w: &World) -> V3 {
    let mut p = V3::ZERO;
    for i in 0..w.len() {
        p += w.velocities()[i] * w.masses()[i];
    }
    p
}

struct Outcome {
    /// Largest (E_m(t) − E_m(0))/E_m(0), E_m = kinetic + Hertz normal elastic energy.
    max_gain: f64,
    /// Largest (E(t) − E(0))/E(0) of `World::energy().total()` (includes ½k_tξ²).
    max_gain_world: f64,
    /// Largest (KE(t) − E_m(0))/E_m(0).
    max_gain_kinetic: f64,
    /// |E_m(end) − E_m(0)|/E_m(0), out of contact.
    final_dev: f64,
    /// Largest |E_m(t) − E_m(0)|/E_m(0).
    max_dev: f64,
    /// Final kinetic energy / initial.
    loss: f64,
    /// |ΔP| / (m v), pair scene only.
    dp: f64,
    /// Normal rebound speed / impact speed.
    e_meas: f64,
    steps: u64,
}

/// Two spheres approach head-on-ish (impact parameter 0.3 of the contact distance) with spin.
fn pair_scene(c: &Case) -> Outcome {
    let r = c.radius;
    let v = impact_speed(c);
    let half = 10.0 * r;
    let build = |dt: f64| {
        let mut w = World::new(config(c, dt, v, half)).unwrap();
        let m = w
            .add_material(Material::new(c.e_mod, NU, c.density))
            .unwrap();
        // Gap of 5 % of R along x, lateral offset 0.3·2R along y.
        let b = 0.6 * r;
        let dx = ((2.0 * r) * (2.0 * r) - b * b).sqrt() + 0.05 * r;
        let w0 = v / r;
        w.add_particle(ParticleSpec {
            position: V3::new(-0.5 * dx, -0.5 * b, 0.0),
            velocity: V3::new(0.5 * v, 0.0, 0.0),
            omega: V3::new(0.0, 0.3 * w0, 0.5 * w0),
            radius: r,
            material: m,
        })
        .unwrap();
        w.add_particle(ParticleSpec {
            position: V3::new(0.5 * dx, 0.5 * b, 0.0),
            velocity: V3::new(-0.5 * v, 0.0, 0.0),
            omega: V3::new(0.2 * w0, 0.0, -0.4 * w0),
            radius: r,
            material: m,
        })
        .unwrap();
        w
    };
    let dt = dt_max(&build);
    let mut w = build(dt);
    let es = e_star_pair(c);
    let mech = |w: &World| {
        let d = (w.positions()[1] - w.positions()[0]).norm();
        w.energy().kinetic() + hertz_energy(es, 0.5 * r, 2.0 * r - d)
    };
    let e0 = mech(&w);
    let ew0 = w.energy().total();
    let mut max_gain_world = 0.0f64;
    let mut max_gain_kinetic = 0.0f64;
    let p0 = momentum(&w);
    let m = w.masses()[0];
    // Normal at first contact (from the initial offset; the spheres barely deflect before).
    let n0 = {
        let d = w.positions()[1] - w.positions()[0];
        d * (1.0 / d.norm())
    };
    let vn0 = (w.velocities()[1] - w.velocities()[0]).dot(n0);
    let (mut max_gain, mut max_dev) = (0.0f64, 0.0f64);
    let mut touched = false;
    let mut n_at_sep = n0;
    let mut steps = 0u64;
    let limit = 200_000u64;
    loop {
        w.step().unwrap();
        steps += 1;
        let e = mech(&w);
        max_gain = max_gain.max((e - e0) / e0);
        max_dev = max_dev.max(((e - e0) / e0).abs());
        max_gain_kinetic = max_gain_kinetic.max((w.energy().kinetic() - e0) / e0);
        max_gain_world = max_gain_world.max((w.energy().total() - ew0) / ew0);
        let d = w.positions()[1] - w.positions()[0];
        let dist = d.norm();
        if dist < 2.0 * r {
            touched = true;
            n_at_sep = d * (1.0 / dist);
        } else if touched {
            break;
        }
        assert!(steps < limit, "{c:?}: no separation after {limit} steps");
    }
    // A few more steps in free flight.
    for _ in 0..10 {
        w.step().unwrap();
        steps += 1;
    }
    assert_finite(&w, &format!("{c:?}"));
    let dp = (momentum(&w) - p0).norm() / (m * v);
    let vn1 = (w.velocities()[1] - w.velocities()[0]).dot(n_at_sep);
    let e1 = w.energy();
    Outcome {
        max_gain,
        max_gain_world,
        max_gain_kinetic,
        final_dev: ((mech(&w) - e0) / e0).abs(),
        max_dev,
        loss: e1.kinetic() / e0,
        dp,
        e_meas: vn1 / -vn0,
        steps,
    }
}

/// A sphere hits a rigid plane at 45° with spin.
fn wall_scene(c: &Case) -> Outcome {
    let r = c.radius;
    let v = impact_speed(c);
    let half = 10.0 * r;
    let build = |dt: f64| {
        let mut w = World::new(config(c, dt, v, half)).unwrap();
        let m = w
            .add_material(Material::new(c.e_mod, NU, c.density))
            .unwrap();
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
        let s = std::f64::consts::FRAC_1_SQRT_2;
        w.add_particle(ParticleSpec {
            position: V3::new(0.0, 0.0, 1.05 * r),
            velocity: V3::new(v * s, 0.0, -v * s),
            omega: V3::new(0.5 * v / r, -0.5 * v / r, 0.3 * v / r),
            radius: r,
            material: m,
        })
        .unwrap();
        w
    };
    let dt = dt_max(&build);
    let mut w = build(dt);
    let es = c.e_mod / (1.0 - NU * NU);
    let mech = |w: &World| w.energy().kinetic() + hertz_energy(es, r, r - w.positions()[0].z);
    let e0 = mech(&w);
    let ew0 = w.energy().total();
    let mut max_gain_world = 0.0f64;
    let mut max_gain_kinetic = 0.0f64;
    let vn0 = w.velocities()[0].z;
    let (mut max_gain, mut max_dev) = (0.0f64, 0.0f64);
    let mut touched = false;
    let mut steps = 0u64;
    let mut zmin = f64::INFINITY;
    loop {
        w.step().unwrap();
        steps += 1;
        let e = mech(&w);
        max_gain = max_gain.max((e - e0) / e0);
        max_dev = max_dev.max(((e - e0) / e0).abs());
        max_gain_kinetic = max_gain_kinetic.max((w.energy().kinetic() - e0) / e0);
        max_gain_world = max_gain_world.max((w.energy().total() - ew0) / ew0);
        let z = w.positions()[0].z;
        zmin = zmin.min(z);
        if z < r {
            touched = true;
        } else if touched {
            break;
        }
        assert!(steps < 200_000, "{c:?}: no rebound");
    }
    assert_finite(&w, &format!("{c:?} wall"));
    assert!(
        zmin > 0.0,
        "{c:?}: the centre crossed the wall (z = {zmin})"
    );
    for _ in 0..10 {
        w.step().unwrap();
        steps += 1;
    }
    Outcome {
        max_gain,
        max_gain_world,
        max_gain_kinetic,
        final_dev: ((mech(&w) - e0) / e0).abs(),
        max_dev,
        loss: w.energy().kinetic() / e0,
        dp: 0.0,
        e_meas: w.velocities()[0].z / -vn0,
        steps,
    }
}

fn check(c: &Case, o: &Outcome, wall: bool) {
    let tag = if wall { "wall" } else { "pair" };
    println!(
        "{tag} E {:.1e} rho {:.0e} R {:.0e} e {} mu {} mur {} {:?}: steps {}, max gain {:.2e} (world {:.2e}, kinetic {:.2e}), \
         max |dE| {:.2e}, final |dE| {:.2e}, KE1/E0 {:.4}, |dP|/mv {:.1e}, e_meas {:.4}",
        c.e_mod,
        c.density,
        c.radius,
        c.restitution,
        c.friction,
        c.rolling_friction,
        c.rolling,
        o.steps,
        o.max_gain,
        o.max_gain_world,
        o.max_gain_kinetic,
        o.max_dev,
        o.final_dev,
        o.loss,
        o.dp,
        o.e_meas
    );
    let conservative = c.restitution == 1.0 && c.friction == 0.0 && c.rolling_friction == 0.0;
    if conservative {
        assert!(
            o.max_dev < 1e-2,
            "{tag} {c:?}: energy error in contact {:e}",
            o.max_dev
        );
        assert!(
            o.final_dev < 1e-3,
            "{tag} {c:?}: energy drift {:e}",
            o.final_dev
        );
    } else if c.friction == 0.0 {
        assert!(
            o.max_gain < 1e-3,
            "{tag} {c:?}: energy grew by {:e} of E(0) without work",
            o.max_gain
        );
    } else {
        // With friction, part of the energy sits in the tangential spring during contact, whose
        // true content the reported ½k_tξ² does not give (see the file comment): the kinetic
        // energy alone must stay below E(0) at every step.
        assert!(
            o.max_gain_kinetic < 1e-3,
            "{tag} {c:?}: kinetic energy grew by {:e} of E(0) without work",
            o.max_gain_kinetic
        );
    }
    // Out of contact at the end: all energy is kinetic and must not exceed E(0).
    assert!(
        o.loss < 1.0 + 1e-3,
        "{tag} {c:?}: final kinetic energy {} of E(0)",
        o.loss
    );
    if !wall {
        assert!(o.dp < 1e-12, "{tag} {c:?}: momentum changed by {:e}", o.dp);
    }
    // Normal restitution (friction and spin couple little into the normal direction).
    if c.friction == 0.0 && (wall || c.restitution < 1.0) {
        let tol = if c.restitution == 1.0 { 1e-3 } else { 0.01 };
        assert!(
            (o.e_meas - c.restitution).abs() <= tol,
            "{tag} {c:?}: rebound ratio {} for e = {}",
            o.e_meas,
            c.restitution
        );
    } else {
        assert!(
            o.e_meas > 0.0 && o.e_meas <= c.restitution * 1.05 + 1e-3,
            "{tag} {c:?}: rebound ratio {} for e = {}",
            o.e_meas,
            c.restitution
        );
    }
}

fn run(c: Case) {
    let o = pair_scene(&c);
    check(&c, &o, false);
    let o = wall_scene(&c);
    check(&c, &o, true);
}

fn base() -> Case {
    Case {
        e_mod: 1e7,
        density: 2500.0,
        radius: 1e-3,
        restitution: 0.5,
        friction: 0.5,
        rolling_friction: 0.0,
        rolling: Rolling::None,
    }
}

#[test]
fn stiffness_from_1e5_to_2_1e11_with_extreme_pair_properties() {
    for e_mod in [1e5, 1e7, 1e9, 2.1e11] {
        for (restitution, friction) in [(0.01, 0.0), (1.0, 0.0), (0.01, 1.5), (1.0, 1.5)] {
            run(Case {
                e_mod,
                restitution,
                friction,
                ..base()
            });
        }
    }
}

#[test]
fn rolling_friction_up_to_0_5_both_models() {
    for e_mod in [1e5, 2.1e11] {
        for rolling in [Rolling::ConstantTorque, Rolling::ElasticPlastic] {
            for mur in [0.1, 0.5] {
                for restitution in [0.01, 1.0] {
                    run(Case {
                        e_mod,
                        restitution,
                        friction: 1.5,
                        rolling_friction: mur,
                        rolling,
                        ..base()
                    });
                }
            }
        }
    }
}

#[test]
fn sizes_from_10_um_to_1_m_and_densities_from_10_to_20000_in_si() {
    for radius in [1e-5, 1e-3, 1.0] {
        for density in [10.0, 20_000.0] {
            for e_mod in [1e5, 2.1e11] {
                run(Case {
                    e_mod,
                    density,
                    radius,
                    restitution: 0.5,
                    friction: 0.5,
                    rolling_friction: 0.2,
                    rolling: Rolling::ElasticPlastic,
                });
            }
        }
    }
}
