//! Multisphere clumps in the World (core/src/world_clump.rs): rest on a plane, free flight,
//! no self-contacts, a symmetric collision, determinism and a settling bed.
mod common;
use common::same_for_any_thread_count;
use tsubu_core::insert::{fill_random_clumps, InitialVelocity, Region};
use tsubu_core::rigid::Quat;
use tsubu_core::shape::clump::{ClumpTemplate, Sphere};
use tsubu_core::*;

const D: f64 = 2e-3;

fn cfg(dt: f64, half: f64, n: u32, gravity: V3) -> WorldConfig {
    let mut c = WorldConfig::new(
        dt,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        0.5 * D,
        n,
    );
    c.gravity = gravity;
    c.skin = 0.2 * D;
    c.default_pair = PairProps {
        restitution: 0.5,
        friction: 0.5,
        rolling_friction: 0.0,
        rolling_damping: 0.3,
        cohesion: 0.0,
    };
    c
}

fn floor(w: &mut World, z: f64, mat: u32) {
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::new(0.0, 0.0, z),
            normal: V3::Z,
        },
        material: mat,
        motion: WallMotion::default(),
    })
    .unwrap();
}

/// Orientation that maps the template's input-frame diagonal (1,1,1)/√3 onto +z (so the
/// members at −s e_x, −s e_y, −s e_z are the three lowest), then tilts by `tilt` about x.
fn face_down(t: &ClumpTemplate, tilt: f64) -> Quat {
    let u = V3::new(1.0, 1.0, 1.0) * (1.0 / 3f64.sqrt());
    let axis = u.cross(V3::Z);
    let ra = Quat::from_axis_angle(axis, u.dot(V3::Z).acos());
    Quat::from_axis_angle(V3::X, tilt)
        .compose(ra)
        .compose(t.to_input)
}

#[test]
fn six_sphere_clump_rests_on_three_members_at_the_hertz_height() {
    let beta = 0.4;
    let t = ClumpTemplate::six_sphere(D, beta, 1024).unwrap();
    let mut w = World::new(cfg(2e-6, 0.01, 16, V3::new(0.0, 0.0, -9.81))).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let wall = w.add_material(Material::rigid()).unwrap();
    floor(&mut w, -0.005, wall);
    w.enable_clumps(core::slice::from_ref(&t), 4).unwrap();
    let b = w
        .add_clump(ClumpSpec::at(
            0,
            // Tilted by 0.2 rad from the face-down rest, the lowest member 0.1 mm up.
            V3::new(0.0, 0.0, -0.005 + 0.5 * D + 0.5 * beta * D + 0.1e-3),
            face_down(&t, 0.2),
            m,
        ))
        .unwrap() as usize;
    assert_eq!(w.len(), 6);
    let mass = w.clump_masses()[b];
    // Without rolling resistance the clump rocks on one member for a while: 0.7 s, the
    // energy never rising.
    let mut prev = w.energy().total();
    for _ in 0..70 {
        w.run(5000).unwrap();
        let e = w.energy().total();
        assert!(
            e <= prev + 1e-6 * mass * 9.81 * D,
            "energy rose: {prev:.9e} -> {e:.9e}"
        );
        prev = e;
    }
    let r = 0.5 * D;
    let s = 0.5 * beta * D;
    // Hertz overlap of each of the three contacts carrying m g / 3 on a rigid plane.
    let e_star = 5e6 / (1.0 - 0.3 * 0.3);
    let f = mass * 9.81 / 3.0;
    let delta = (3.0 * f / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    let h = w.clump_positions()[b].z + 0.005;
    let want = r + s / 3f64.sqrt() - delta;
    assert!(
        (h - want).abs() < 0.02 * delta,
        "centre height {h:.9e}, want {want:.9e} (delta {delta:.3e})"
    );
    // Orientation family: three members on the plane, the other three 2s/√3 higher.
    let mut z: Vec<f64> = w.positions().iter().map(|p| p.z + 0.005).collect();
    z.sort_by(|a, b| a.partial_cmp(b).unwrap());
    for k in 0..3 {
        assert!(
            (z[k] - (r - delta)).abs() < 0.02 * delta,
            "low member {k}: {}",
            z[k]
        );
        let up = r - delta + 2.0 * s / 3f64.sqrt();
        assert!(
            (z[k + 3] - up).abs() < 0.02 * delta,
            "high member {k}: {}",
            z[k + 3]
        );
    }
    assert_eq!(w.wall_contact_count(), 3);
    let e = w.energy();
    assert!(e.kinetic() < 1e-8 * mass * 9.81 * D, "still moving: {e:?}");
    assert_eq!(w.contact_count(), 0);
}

fn asymmetric() -> ClumpTemplate {
    ClumpTemplate::new(
        &[
            Sphere::new(V3::new(0.0, 0.0, 0.0), 1.0e-3),
            Sphere::new(V3::new(1.2e-3, 0.0, 0.0), 0.8e-3),
            Sphere::new(V3::new(0.3e-3, 1.0e-3, 0.2e-3), 0.6e-3),
        ],
        1024,
    )
    .unwrap()
}

#[test]
fn torque_free_clump_conserves_angular_momentum_and_energy() {
    let t = asymmetric();
    let i = t.inertia_per_density;
    assert!(
        i.x < i.y && i.y < i.z && (i.y - i.x) > 0.1 * i.x,
        "asymmetric: {i:?}"
    );
    let mut w = World::new(cfg(1e-5, 0.01, 8, V3::ZERO)).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    w.enable_clumps(core::slice::from_ref(&t), 1).unwrap();
    w.add_clump(ClumpSpec {
        template: 0,
        position: V3::ZERO,
        orientation: Quat::from_axis_angle(V3::new(0.3, -1.0, 0.5), 0.7),
        velocity: V3::ZERO,
        omega: V3::new(30.0, 200.0, -50.0),
        material: m,
    })
    .unwrap();
    let l0 = w.clump_angular_momenta()[0];
    let e0 = w.energy().kinetic();
    let dist = |w: &World, a: usize, b: usize| (w.positions()[a] - w.positions()[b]).norm();
    let idx = |w: &World, id: u32| w.index_of(id).unwrap();
    let d01 = (t.members[0].centre - t.members[1].centre).norm();
    let d02 = (t.members[0].centre - t.members[2].centre).norm();
    let mut max_de: f64 = 0.0;
    for _ in 0..100 {
        w.run(1000).unwrap();
        max_de = max_de.max((w.energy().kinetic() - e0).abs() / e0);
        assert_eq!(
            w.clump_angular_momenta()[0],
            l0,
            "L is changed only by torques"
        );
        let (a, b, c) = (idx(&w, 0), idx(&w, 1), idx(&w, 2));
        assert!((dist(&w, a, b) - d01).abs() < 1e-15, "members stay rigid");
        assert!((dist(&w, a, c) - d02).abs() < 1e-15);
        let om = w.clump_omega(0);
        assert_eq!(w.omegas()[a], om, "member spin = body spin");
    }
    assert!(
        max_de < 1e-12,
        "relative energy drift {max_de:.3e} over 1e5 steps"
    );
    assert_eq!(w.clump_rotation_not_converged(), 0);
    // The orientation really moved (the body tumbles): L_body changed.
    let q = w.clump_orientations()[0];
    assert!(
        (q.rotate_inv(l0) - Quat::from_axis_angle(V3::new(0.3, -1.0, 0.5), 0.7).rotate_inv(l0))
            .norm()
            > 0.1 * l0.norm()
    );
}

#[test]
fn members_of_one_clump_never_touch() {
    // β = 0.3: the six members overlap heavily.
    let t = ClumpTemplate::six_sphere(D, 0.3, 1024).unwrap();
    let mut w = World::new(cfg(2e-6, 0.01, 16, V3::ZERO)).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    w.enable_clumps(&[t], 2).unwrap();
    w.add_clump(ClumpSpec::at(0, V3::ZERO, Quat::IDENTITY, m))
        .unwrap();
    // A sphere next to it (touching nothing yet) so the list is not empty by accident.
    w.add_particle(ParticleSpec::at(V3::new(1.3 * D, 0.0, 0.0), 0.5 * D, m))
        .unwrap();
    let x0: Vec<V3> = w.positions().to_vec();
    w.run(1000).unwrap();
    let (pairs, _) = w.list_lengths();
    assert_eq!(
        pairs, 1,
        "only the member-sphere pair within reach is listed"
    );
    assert_eq!(w.contact_count(), 0);
    assert_eq!(w.positions(), &x0[..], "nothing pushes the members apart");
    assert_eq!(w.clump_velocities()[0], V3::ZERO);
}

/// Two clumps mirrored by a half turn about z, moving towards each other.
fn collision_world() -> World {
    let t = ClumpTemplate::six_sphere(D, 0.45, 1024).unwrap();
    let mut w = World::new(cfg(2e-6, 0.01, 16, V3::ZERO)).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    w.enable_clumps(&[t], 2).unwrap();
    let qa = Quat::from_axis_angle(V3::new(0.2, 1.0, -0.4), 0.9);
    let rz = Quat::new(0.0, 0.0, 0.0, 1.0); // an exact half turn about z
    let xa = V3::new(-1.6 * D, -0.3 * D, 0.1 * D);
    let va = V3::new(0.5, 0.05, 0.0);
    let wa = V3::new(0.0, 0.0, 40.0);
    let mirror = |v: V3| V3::new(-v.x, -v.y, v.z);
    w.add_clump(ClumpSpec {
        template: 0,
        position: xa,
        orientation: qa,
        velocity: va,
        omega: wa,
        material: m,
    })
    .unwrap();
    w.add_clump(ClumpSpec {
        template: 0,
        position: mirror(xa),
        orientation: rz.compose(qa),
        velocity: mirror(va),
        omega: mirror(wa),
        material: m,
    })
    .unwrap();
    w
}

#[test]
fn two_clumps_collide_symmetrically_and_conserve_momentum() {
    let mut w = collision_world();
    let ms = w.clump_masses()[0];
    let p0 = (w.clump_velocities()[0] + w.clump_velocities()[1]) * ms;
    let e0 = w.energy().kinetic();
    let mut touched = false;
    for _ in 0..400 {
        w.run(10).unwrap();
        touched |= w.contact_count() > 0;
        let p = (w.clump_velocities()[0] + w.clump_velocities()[1]) * ms;
        assert!(
            (p - p0).norm() < 1e-13 * ms * 0.5,
            "momentum changed by {:.3e}",
            (p - p0).norm()
        );
        let (xa, xb) = (w.clump_positions()[0], w.clump_positions()[1]);
        assert!(
            (xb - V3::new(-xa.x, -xa.y, xa.z)).norm() < 1e-12 * D,
            "mirror symmetry broken: {xa:?} {xb:?}"
        );
        let (la, lb) = (w.clump_angular_momenta()[0], w.clump_angular_momenta()[1]);
        assert!((lb - V3::new(-la.x, -la.y, la.z)).norm() <= 1e-9 * la.norm().max(1e-30));
    }
    assert!(touched, "the clumps met");
    let v = w.clump_velocities()[0];
    assert!(v.x < 0.3, "the collision slowed clump A: {v:?}");
    let e = w.energy().kinetic();
    assert!(e < e0, "dissipative collision: {e} vs {e0}");
}

fn bed(n_clumps: u32, seed: u64) -> World {
    let half = 0.012;
    let mut c = cfg(2e-6, half, 8 * n_clumps + 64, V3::new(0.0, 0.0, -9.81));
    c.domain_hi.z = 4.0 * half;
    let mut w = World::new(c).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let steel = w.add_material(Material::rigid()).unwrap();
    for (p, nrm) in [
        (V3::new(-half, 0.0, 0.0), V3::X),
        (V3::new(half, 0.0, 0.0), -V3::X),
        (V3::new(0.0, -half, 0.0), V3::Y),
        (V3::new(0.0, half, 0.0), -V3::Y),
        (V3::new(0.0, 0.0, -half), V3::Z),
    ] {
        w.add_wall(Wall {
            shape: WallShape::Plane {
                point: p,
                normal: nrm,
            },
            material: steel,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
    let templates = [
        ClumpTemplate::six_sphere(D, 0.3, 256).unwrap(),
        ClumpTemplate::six_sphere(D, 0.5, 256).unwrap(),
    ];
    w.enable_clumps(&templates, n_clumps).unwrap();
    fill_random_clumps(
        &mut w,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, 3.8 * half),
        },
        &[(0, n_clumps / 2), (1, n_clumps - n_clumps / 2)],
        m,
        InitialVelocity {
            velocity: V3::new(0.0, 0.0, -0.3),
            jitter: V3::new(0.1, 0.1, 0.1),
        },
        seed,
        2000,
    )
    .unwrap();
    w
}

#[test]
fn clump_bed_settles_without_energy_gain() {
    let mut w = bed(120, 7);
    assert_eq!(w.clump_count(), 120);
    let e0 = w.energy().total();
    let mut prev = e0;
    let mut worst: f64 = 0.0;
    let scale = w.clump_masses()[0] * 9.81 * D * 120.0;
    for _ in 0..150 {
        w.run(500).unwrap();
        let e = w.energy().total();
        worst = worst.max(e - prev);
        prev = e;
    }
    // 0.15 s: the bed has landed and nearly stopped.
    let e = w.energy();
    assert!(
        worst < 1e-4 * scale,
        "energy rose by {worst:.3e} J in 1 ms (scale {scale:.3e})"
    );
    assert!(
        e.total() < e0 - 5.0 * scale,
        "energy was dissipated: {} -> {}",
        e0,
        e.total()
    );
    println!("bed: E0 {e0:.4e} J, final {:.4e} J, largest 1-ms rise {worst:.3e} J, scale {scale:.3e} J, kinetic {:.3e} J, contacts {}", e.total(), e.kinetic(), w.contact_count());
    assert!(
        e.kinetic() < 1e-2 * (e0 - e.total()),
        "bed nearly at rest: {e:?}"
    );
    assert!(
        w.contact_count() > 60,
        "a packed bed: {} contacts",
        w.contact_count()
    );
}

#[test]
fn clump_world_gives_the_same_bits_twice_and_for_1_and_2_threads() {
    let run = || {
        let mut w = bed(100, 3);
        w.run(2000).unwrap();
        w.state_hash()
    };
    same_for_any_thread_count(run);
}

#[test]
fn clump_checkpoint_restores_and_continues_bit_for_bit() {
    use tsubu::checkpoint;
    let mut w = bed(40, 11);
    w.run(3000).unwrap();
    let text = checkpoint::to_string(&w).unwrap();
    let mut r = checkpoint::from_str(&text).unwrap();
    assert_eq!(r.state_hash(), w.state_hash());
    assert_eq!(r.clump_count(), 40);
    w.run(2000).unwrap();
    r.run(2000).unwrap();
    assert_eq!(
        r.state_hash(),
        w.state_hash(),
        "restored clump world continues bit for bit"
    );
    // The hash covers the body state: a changed body velocity changes it.
    let h = r.state_hash();
    r.set_clump_velocity(0, V3::new(0.0, 0.0, 0.1), V3::ZERO)
        .unwrap();
    assert_ne!(r.state_hash(), h);
    // A corrupt body record is refused.
    let bad = text.replacen("\"first_id\":[0,", "\"first_id\":[5,", 1);
    assert_ne!(bad, text);
    assert!(checkpoint::from_str(&bad).is_err());
}

#[test]
fn bad_clump_input_is_an_error() {
    let t = ClumpTemplate::six_sphere(D, 0.3, 256).unwrap();
    let mut w = World::new(cfg(2e-6, 0.01, 8, V3::ZERO)).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let at = |x: V3| ClumpSpec::at(0, x, Quat::IDENTITY, m);
    assert!(matches!(
        w.add_clump(at(V3::ZERO)),
        Err(Error::Unsupported { .. })
    ));
    assert!(w.enable_clumps(&[], 1).is_err());
    assert!(w.enable_clumps(core::slice::from_ref(&t), 0).is_err());
    let big = ClumpTemplate::six_sphere(2.0 * D, 0.3, 256).unwrap();
    assert!(
        w.enable_clumps(&[big], 1).is_err(),
        "member radius over max_radius"
    );
    w.enable_clumps(core::slice::from_ref(&t), 1).unwrap();
    assert!(
        w.enable_clumps(core::slice::from_ref(&t), 1).is_err(),
        "twice"
    );
    let mut s = at(V3::ZERO);
    s.template = 3;
    assert!(w.add_clump(s).is_err());
    let mut s = at(V3::ZERO);
    s.orientation = Quat::new(0.0, 0.0, 0.0, 0.0);
    assert!(w.add_clump(s).is_err());
    assert!(w.add_clump(at(V3::new(f64::NAN, 0.0, 0.0))).is_err());
    // Partly outside the domain: nothing is added.
    assert!(w.add_clump(at(V3::new(0.0099, 0.0, 0.0))).is_err());
    assert_eq!(w.len(), 0);
    // Particle capacity 8 < 2 × 6 members; body capacity 1.
    w.add_clump(at(V3::ZERO)).unwrap();
    assert!(matches!(
        w.add_clump(at(V3::new(0.005, 0.0, 0.0))),
        Err(Error::Capacity { .. })
    ));
    assert_eq!(w.len(), 6);
    let i = w.index_of(0).unwrap();
    assert!(
        w.set_velocity(i, V3::X, V3::ZERO).is_err(),
        "set the body, not a member"
    );
}

/// A clump resting on three members on a slope stays while the plumb line through its centre
/// falls inside the contact triangle: tipping starts at `atan((s/√6)/(r + s/√3))` (towards an
/// edge, 9.0° at β = 0.5) and at `atan((2s/√6)/(r + s/√3))` (towards a vertex, 17.6°) at the
/// latest; below both it stays (μ = 0.5 holds it against sliding up to 26.6°).
#[test]
fn clump_on_a_slope_stays_below_the_tipping_angle_and_rolls_above() {
    let beta = 0.5;
    let t = ClumpTemplate::six_sphere(D, beta, 256).unwrap();
    let r = 0.5 * D;
    let s = 0.5 * beta * D;
    let h = r + s / 3f64.sqrt();
    let edge = ((s / 6f64.sqrt()) / h).atan().to_degrees();
    let vertex = ((2.0 * s / 6f64.sqrt()) / h).atan().to_degrees();
    assert!(
        (edge - 9.0).abs() < 0.1 && (vertex - 17.6).abs() < 0.1,
        "{edge} {vertex}"
    );
    let run = |slope_deg: f64| -> f64 {
        let a = slope_deg.to_radians();
        let g = V3::new(9.81 * a.sin(), 0.0, -9.81 * a.cos());
        let mut w = World::new(cfg(2e-6, 0.02, 8, g)).unwrap();
        let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
        let wall = w.add_material(Material::rigid()).unwrap();
        floor(&mut w, -0.01, wall);
        w.enable_clumps(core::slice::from_ref(&t), 1).unwrap();
        let x0 = V3::new(0.0, 0.0, -0.01 + h + 1e-6);
        w.add_clump(ClumpSpec::at(0, x0, face_down(&t, 0.0), m))
            .unwrap();
        for _ in 0..100 {
            w.run(1000).unwrap(); // up to 0.2 s
            if (w.clump_positions()[0] - x0).norm() > 2.0 * D {
                break;
            }
        }
        let moved = (w.clump_positions()[0] - x0).norm();
        println!("slope {slope_deg:.2} deg: moved {moved:.3e} m");
        moved
    };
    let still = run(0.8 * edge);
    assert!(
        still < 1e-2 * D,
        "at 0.8 x the edge angle it stays: moved {still:.3e} m"
    );
    let rolled = run(1.2 * vertex);
    assert!(
        rolled > 1.0 * D,
        "at 1.2 x the vertex angle it rolls: moved {rolled:.3e} m"
    );
}

/// Cost of the step with clumps against spheres of the member size (ignored: a timing, run with
/// `cargo test --release --test clump_world step_cost -- --ignored --nocapture --test-threads 1`;
/// figures in benches/RESULTS.md).
#[test]
#[ignore]
fn step_cost_of_clumps_and_spheres() {
    use std::time::Instant;
    let time = |w: &mut World, label: &str| {
        w.run(150_000).unwrap(); // settle 0.3 s
        let n = 4000u64;
        let t = Instant::now();
        w.run(n).unwrap();
        let s = t.elapsed().as_secs_f64();
        let (pairs, walls) = w.list_lengths();
        println!(
            "{label}: {} particles, {} bodies, {pairs} listed pairs, {} contacts, {walls} wall entries: {:.1} ns per particle-step, {:.2} ns per listed pair-step, {:.2} us per step",
            w.len(),
            w.clump_count(),
            w.contact_count(),
            s * 1e9 / (n as f64 * w.len() as f64),
            s * 1e9 / (n as f64 * pairs.max(1) as f64),
            s * 1e6 / n as f64
        );
    };
    let mut w = bed(150, 5);
    time(&mut w, "clumps (150 x 6, beta 0.3/0.5)");
    // Spheres of the member radius, as many as the members, in the same box.
    let half = 0.012;
    let mut c = cfg(2e-6, half, 1000, V3::new(0.0, 0.0, -9.81));
    c.domain_hi.z = 4.0 * half;
    let mut s = World::new(c).unwrap();
    let m = s.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let steel = s.add_material(Material::rigid()).unwrap();
    for (p, nrm) in [
        (V3::new(-half, 0.0, 0.0), V3::X),
        (V3::new(half, 0.0, 0.0), -V3::X),
        (V3::new(0.0, -half, 0.0), V3::Y),
        (V3::new(0.0, half, 0.0), -V3::Y),
        (V3::new(0.0, 0.0, -half), V3::Z),
    ] {
        s.add_wall(Wall {
            shape: WallShape::Plane {
                point: p,
                normal: nrm,
            },
            material: steel,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
    tsubu_core::insert::fill_random(
        &mut s,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, 3.8 * half),
        },
        900,
        &tsubu_core::insert::SizeDistribution::mono(0.5 * D),
        m,
        InitialVelocity {
            velocity: V3::new(0.0, 0.0, -0.3),
            jitter: V3::new(0.1, 0.1, 0.1),
        },
        5,
        2000,
    )
    .unwrap();
    time(&mut s, "spheres (900, r = D/2)");
}

/// With `on_exit = Remove` a clump whose member leaves the domain leaves whole: all six
/// members are removed and logged, the body is dropped, the other body (resting on a disk)
/// carries on as if alone; a free sphere leaving is removed as before. The same for a
/// superquadric. Same bits for 1 and 2 threads.
#[test]
fn bodies_leave_the_domain_whole_with_on_exit_remove() {
    let t = ClumpTemplate::six_sphere(D, 0.3, 256).unwrap();
    let build = |with_leavers: bool| {
        let mut c = cfg(2e-6, 0.01, 20, V3::new(0.0, 0.0, -9.81));
        c.on_exit = ExitPolicy::Remove;
        let mut w = World::new(c).unwrap();
        let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
        let steel = w.add_material(Material::rigid()).unwrap();
        w.add_wall(Wall {
            shape: WallShape::Disk {
                center: V3::new(-0.005, 0.0, -0.005),
                normal: V3::Z,
                radius: 3e-3,
            },
            material: steel,
            motion: WallMotion::default(),
        })
        .unwrap();
        w.enable_clumps(core::slice::from_ref(&t), 3).unwrap();
        w.add_clump(ClumpSpec::at(
            0,
            V3::new(-0.005, 0.0, -0.003),
            Quat::IDENTITY,
            m,
        ))
        .unwrap();
        if with_leavers {
            w.add_clump(ClumpSpec::at(
                0,
                V3::new(0.005, 0.0, 0.0),
                Quat::IDENTITY,
                m,
            ))
            .unwrap();
            w.add_particle(ParticleSpec::at(V3::new(0.005, 0.005, 0.0), 0.5 * D, m))
                .unwrap();
        }
        w
    };
    let run = || {
        let mut w = build(true);
        w.run(30_000).unwrap();
        w
    };
    let w = run();
    assert_eq!(w.removed_total(), 7);
    assert_eq!((w.len(), w.clump_count()), (6, 1));
    let mut ids: Vec<u32> = w.removed_log().iter().map(|r| r.id).collect();
    ids.sort();
    assert_eq!(
        ids,
        vec![6, 7, 8, 9, 10, 11, 12],
        "members 6..=11 and the sphere 12"
    );
    assert!(w.particle_bodies().iter().all(|&b| b == 0));
    let mut alone = build(false);
    alone.run(30_000).unwrap();
    let (xa, xb) = (w.clump_positions()[0], alone.clump_positions()[0]);
    println!("resting body: {xa:?} vs alone {xb:?}");
    assert!((xa - xb).norm() < 1e-12, "{xa:?} vs {xb:?}");
    assert!(xa.z > -0.005 && xa.z < -0.003, "on the disk: {}", xa.z);
    // The compacted body state is a valid checkpoint that continues bit for bit.
    let mut r = tsubu::checkpoint::from_str(&tsubu::checkpoint::to_string(&w).unwrap()).unwrap();
    let mut w2 = run();
    r.run(500).unwrap();
    w2.run(500).unwrap();
    assert_eq!(r.state_hash(), w2.state_hash());
    #[cfg(feature = "rayon")]
    for n in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        assert_eq!(
            pool.install(run).state_hash(),
            w.state_hash(),
            "{n} threads"
        );
    }
    // A superquadric leaves the same way.
    let mut c = cfg(2e-6, 0.01, 4, V3::new(0.0, 0.0, -9.81));
    c.on_exit = ExitPolicy::Remove;
    c.max_radius = 1.1e-3;
    let mut w = World::new(c).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let s = shape::superquadric::Superquadric::new(1e-3, 0.8e-3, 0.6e-3, 4.0, 2.0).unwrap();
    w.enable_superquadrics(&[s], 2, shape::superquadric::SqParams::default())
        .unwrap();
    for x in [-0.005, 0.005] {
        w.add_superquadric(SqSpec::at(0, V3::new(x, 0.0, 0.0), Quat::IDENTITY, m))
            .unwrap();
    }
    w.run(30_000).unwrap();
    assert_eq!((w.removed_total(), w.len(), w.clump_count()), (2, 0, 0));
}
