//! Sliding and rolling of a sphere on a plane (shared/VALIDATION.md §2): incline roll/slide threshold, constant-torque and elastic-plastic rolling resistance, tolerances from §2.
mod common;
use common::*;
use tsubu_core::*;

const G: f64 = 9.81;
/// Sphere: soft-ish material so the time step is large (about 4e-5 s).
const R: f64 = 5e-3;
fn sphere_material() -> Material {
    Material::new(1e7, 0.3, 2500.0)
}

struct Scene {
    w: World,
    id: u32,
}

/// One sphere resting on the rigid plane z = 0 (normal +z), gravity `g`, pair `p`, rolling model
/// `rolling`; initial velocity `v0` and spin `w0`. The sphere starts at the static Hertz overlap
/// under the normal component of gravity so that it does not bounce. `dt` is `fraction` of the
/// largest step the world accepts.
fn scene(g: V3, p: PairProps, rolling: Rolling, v0: V3, w0: V3, x_hi: f64, fraction: f64) -> Scene {
    let build = |dt: f64| -> Scene {
        let mut cfg = WorldConfig::new(
            dt,
            V3::new(-0.05, -0.02, -0.02),
            V3::new(x_hi, 0.02, 0.03),
            R,
            1,
        );
        cfg.gravity = g;
        cfg.contact = ContactModel {
            rolling,
            ..ContactModel::default()
        };
        cfg.default_pair = p;
        let mut w = World::new(cfg).unwrap();
        let m = w.add_material(sphere_material()).unwrap();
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
        // Static overlap: (4/3) E* √R δ^{3/2} = m |g_z|.
        let mat = sphere_material();
        let e_star = mat.youngs_modulus / (1.0 - mat.poisson_ratio * mat.poisson_ratio);
        let mass = mat.density * 4.0 / 3.0 * core::f64::consts::PI * R * R * R;
        let delta = (mass * (-g.z) / (4.0 / 3.0 * e_star * R.sqrt())).powf(2.0 / 3.0);
        let id = w
            .add_particle(ParticleSpec {
                velocity: v0,
                omega: w0,
                ..ParticleSpec::at(V3::new(0.0, 0.0, R - delta), R, m)
            })
            .unwrap();
        Scene { w, id }
    };
    let probe = build(1.0);
    let (ray, col) = probe.w.critical_steps();
    let dt = fraction * (0.25 * ray).min(0.05 * col);
    build(dt)
}

fn state(s: &Scene) -> (V3, V3, V3) {
    let i = s.w.index_of(s.id).unwrap();
    (s.w.positions()[i], s.w.velocities()[i], s.w.omegas()[i])
}

/// Least-squares slope of y(t).
fn slope(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let ym = y.iter().sum::<f64>() / n;
    let mut num = 0.0;
    let mut den = 0.0;
    for (a, b) in t.iter().zip(y) {
        num += (a - tm) * (b - ym);
        den += (a - tm) * (a - tm);
    }
    num / den
}

struct Incline {
    /// Acceleration of the centre along the slope (m/s²).
    a: f64,
    /// Rate of change of ω·R (m/s²).
    a_spin: f64,
    v_end: f64,
    spin_end: f64,
    /// Largest |slip| = |v − ωR| over the measuring window (m/s).
    max_slip: f64,
}

/// Sphere released from rest on an incline of `deg` degrees (gravity rotated, the plane stays
/// z = 0), μ = `mu`, e = 0.3. Settles 0.05 s, then fits v(t) and ωR(t) over 0.2 s.
fn incline(deg: f64, mu: f64) -> Incline {
    let th = deg.to_radians();
    let g = V3::new(G * th.sin(), 0.0, -G * th.cos());
    let mut s = scene(
        g,
        pair(0.3, mu),
        Rolling::None,
        V3::ZERO,
        V3::ZERO,
        0.6,
        1.0,
    );
    let dt = s.w.dt();
    let settle = (0.05 / dt).round() as u64;
    let measure = (0.2 / dt).round() as u64;
    s.w.run(settle).unwrap();
    let (mut t, mut v, mut spin) = (vec![], vec![], vec![]);
    let mut max_slip = 0.0f64;
    for _ in 0..measure {
        s.w.step().unwrap();
        let (x, vel, om) = state(&s);
        assert!(
            x.z > 0.0 && x.z < R,
            "sphere must stay on the plane: z = {}",
            x.z
        );
        t.push(s.w.time());
        v.push(vel.x);
        // Rolling down +x on a plane with normal +z: no slip means v_x = ω_y R.
        spin.push(om.y * R);
        max_slip = max_slip.max((vel.x - om.y * R).abs());
    }
    Incline {
        a: slope(&t, &v),
        a_spin: slope(&t, &spin),
        v_end: *v.last().unwrap(),
        spin_end: *spin.last().unwrap(),
        max_slip,
    }
}

#[test]
fn critical_angle_for_mu_0_2() {
    // Rolls iff tan θ ≤ 3.5 μ.
    let crit = (3.5f64 * 0.2).atan().to_degrees();
    assert!((crit - 34.992).abs() < 5e-4, "critical angle {crit}");
}

#[test]
fn incline_rolls_below_critical_angle() {
    let mu = 0.2;
    for deg in [30.0, 34.0] {
        let r = incline(deg, mu);
        let th = f64::to_radians(deg);
        let expect = 5.0 / 7.0 * G * th.sin();
        println!(
            "{deg}°: a = {:.6} (rolling {:.6}, rel {:.2e}); ωR rate {:.6}; v {:.5} ωR {:.5}; max slip {:.2e}",
            r.a,
            expect,
            rel(r.a, expect),
            r.a_spin,
            r.v_end,
            r.spin_end,
            r.max_slip
        );
        assert!(
            rel(r.a, expect) < 0.005,
            "{deg}°: a = {} vs (5/7) g sin θ = {expect}",
            r.a
        );
        assert!(
            rel(r.a_spin, expect) < 0.005,
            "{deg}°: d(ωR)/dt = {} vs {expect}",
            r.a_spin
        );
        // No slip: ωR = v (the lever arm is R − δ/2, so allow 0.5 %).
        assert!(
            rel(r.spin_end, r.v_end) < 0.005,
            "{deg}°: ωR = {} vs v = {}",
            r.spin_end,
            r.v_end
        );
    }
}

#[test]
fn incline_slides_above_critical_angle() {
    let mu = 0.2;
    for deg in [36.0, 40.0] {
        let r = incline(deg, mu);
        let th = f64::to_radians(deg);
        let expect = G * (th.sin() - mu * th.cos());
        // While sliding, friction μ m g cos θ at lever R spins the sphere up:
        // d(ωR)/dt = (5/2) μ g cos θ.
        let expect_spin = 2.5 * mu * G * th.cos();
        println!(
            "{deg}°: a = {:.6} (sliding {:.6}, rel {:.2e}); ωR rate {:.6} (expect {:.6}); v {:.5} ωR {:.5}",
            r.a,
            expect,
            rel(r.a, expect),
            r.a_spin,
            expect_spin,
            r.v_end,
            r.spin_end
        );
        assert!(
            rel(r.a, expect) < 0.005,
            "{deg}°: a = {} vs g(sin θ − μ cos θ) = {expect}",
            r.a
        );
        assert!(
            rel(r.a_spin, expect_spin) < 0.005,
            "{deg}°: d(ωR)/dt = {} vs (5/2) μ g cos θ = {expect_spin}",
            r.a_spin
        );
        assert!(
            r.spin_end < r.v_end * 0.99,
            "{deg}°: must slide: ωR = {} vs v = {}",
            r.spin_end,
            r.v_end
        );
    }
}

#[test]
fn constant_torque_rolling_resistance_stops_sphere() {
    let mu_r = 0.1;
    let v0 = 1.0;
    let p = PairProps {
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: mu_r,
        ..PairProps::default()
    };
    let mut s = scene(
        V3::new(0.0, 0.0, -G),
        p,
        Rolling::ConstantTorque,
        V3::new(v0, 0.0, 0.0),
        V3::new(0.0, v0 / R, 0.0),
        1.0,
        1.0,
    );
    let x0 = state(&s).0.x;
    let decel = 5.0 / 7.0 * mu_r * G;
    let (mut t, mut v) = (vec![], vec![]);
    // The stop: the first step at which the velocity along the motion (+x) is ≤ 0.
    let mut stop = None;
    for _ in 0..((2.0 / s.w.dt()) as u64) {
        s.w.step().unwrap();
        let (x, vel, _) = state(&s);
        if s.w.time() > 0.2 && s.w.time() < 1.2 {
            t.push(s.w.time());
            v.push(vel.x);
        }
        if vel.x <= 0.0 {
            stop = Some((s.w.time(), x.x - x0));
            break;
        }
    }
    let (t_stop, d_stop) = stop.expect("sphere must stop within 2 s");
    let a = -slope(&t, &v);
    println!(
        "constant torque: decel {a:.6} (expect {decel:.6}), stop after {t_stop:.5} s (1.42712) at {d_stop:.5} m (0.71356)"
    );
    assert!(
        rel(a, decel) < 0.02,
        "deceleration {a} vs (5/7) μ_r g = {decel}"
    );
    assert!(
        rel(t_stop, 1.42712) < 0.02,
        "stop time {t_stop} vs 1.42712 s"
    );
    assert!(
        rel(d_stop, 0.71356) < 0.02,
        "stop distance {d_stop} vs 0.71356 m"
    );
}

/// Sphere released from rest on a 10° slope (tan θ = 0.176 < μ_r = 0.3, μ = 1 so it cannot
/// slide). Returns the displacement along the slope between t = 0.2 s and t = 0.7 s, and the
/// speed at the end.
fn slope_hold(rolling: Rolling) -> (f64, f64) {
    let th = 10f64.to_radians();
    let g = V3::new(G * th.sin(), 0.0, -G * th.cos());
    let p = PairProps {
        restitution: 0.3,
        friction: 1.0,
        rolling_friction: 0.3,
        rolling_damping: 0.3,
        ..PairProps::default()
    };
    let mut s = scene(g, p, rolling, V3::ZERO, V3::ZERO, 0.6, 1.0);
    let dt = s.w.dt();
    s.w.run((0.2 / dt).round() as u64).unwrap();
    let x1 = state(&s).0.x;
    s.w.run((0.5 / dt).round() as u64).unwrap();
    let (x, v, _) = state(&s);
    (x.x - x1, v.x)
}

#[test]
fn elastic_plastic_rolling_holds_sphere_on_slope() {
    let (dx, v) = slope_hold(Rolling::ElasticPlastic);
    println!("elastic-plastic: displacement over 0.5 s {dx:.3e} m, v {v:.3e} m/s");
    // The whole elastic deflection of the rolling spring is about R·M/k_r ≈ 5 µm (M = m g sin θ R,
    // k_r = 2.25 k_n μ_r² R²); once settled the sphere must not creep by more than 1 % of it.
    assert!(
        dx.abs() < 5e-8,
        "elastic-plastic rolling crept {dx} m in 0.5 s"
    );
    assert!(v.abs() < 1e-6, "elastic-plastic rolling: speed {v} m/s");
}

#[test]
fn constant_torque_rolling_does_not_hold_sphere_on_slope() {
    let (dx, v) = slope_hold(Rolling::ConstantTorque);
    println!("constant torque: displacement over 0.5 s {dx:.3e} m, v {v:.3e} m/s");
    // At rest ω = 0 and the directional torque vanishes, so nothing resists the start of rolling;
    // once ω ≠ 0 the full torque reverses it within a step. The sphere never comes to rest: it
    // chatters downhill at a steady creep speed (measured ≈ 1.7e-4 m/s at the largest allowed dt,
    // halving with dt). Demand a creep of more than twice the whole elastic deflection scale of
    // the elastic-plastic spring (≈ 5 µm) and 200 times the bound that model has to meet.
    assert!(
        dx > 1e-5,
        "constant-torque rolling held the sphere: moved only {dx} m in 0.5 s"
    );
    assert!(
        v > 0.0,
        "constant-torque: still creeping downhill at the end, v = {v}"
    );
}
