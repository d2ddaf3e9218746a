//! Superquadric particles in the World (core/src/world_sq.rs): the sphere limit against the
//! sphere path (Chung & Ooi 1–3), an ellipsoid and a cube-like body at rest on a plane, a
//! tilted ellipsoid falling onto its flat side, pair symmetry, momentum conservation,
//! determinism and the refusals.
mod common;
use common::*;
use tsubu_core::rigid::Quat;
use tsubu_core::shape::superquadric::{sq_circle, sq_plane, Pose, SqParams, Superquadric};
use tsubu_core::*;

/// The set-up of tests/chung_ooi.rs (two spheres head-on at ±v, or one onto a rigid plane at
/// x = 0), with the spheres either plain particles or superquadrics n1 = n2 = 2, a = b = c = r.
fn impact(m: Material, r: f64, v: f64, e: f64, damping: Damping, wall: bool, sq: bool) -> Impact {
    let model = ContactModel {
        damping,
        ..hertz_elastic()
    };
    let mstar =
        if wall { 1.0 } else { 0.5 } * m.density * 4.0 / 3.0 * core::f64::consts::PI * r * r * r;
    let cfg_e = m.youngs_modulus
        / (if wall { 1.0 } else { 2.0 } * (1.0 - m.poisson_ratio * m.poisson_ratio));
    let rstar = if wall { r } else { 0.5 * r };
    let tc = 2.9432752 * timestep::hertz_max_overlap(cfg_e, rstar, mstar, v) / v;
    let dt = tc / 4000.0;
    let mut w = world(dt, r, 20.0 * r, 2, model, pair(e, 0.0), m);
    if sq {
        w.enable_superquadrics(&[Superquadric::sphere(r).unwrap()], 2, SqParams::default())
            .unwrap();
    }
    let gap = 1e-3 * r;
    let mut ids = vec![];
    let mut add = |w: &mut World, x: V3, vx: f64| {
        if sq {
            ids.push(
                w.add_superquadric(SqSpec {
                    velocity: V3::new(vx, 0.0, 0.0),
                    ..SqSpec::at(0, x, Quat::IDENTITY, 0)
                })
                .unwrap(),
            );
        } else {
            ids.push(
                w.add_particle(ParticleSpec {
                    velocity: V3::new(vx, 0.0, 0.0),
                    ..ParticleSpec::at(x, r, 0)
                })
                .unwrap(),
            );
        }
    };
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
        add(&mut w, V3::new(r + gap, 0.0, 0.0), -v);
    } else {
        for s in [-1.0, 1.0] {
            add(&mut w, V3::new(s * (r + 0.5 * gap), 0.0, 0.0), -s * v);
        }
    }
    let im = measure_impact(&mut w, r, v, wall, ids[0]);
    if sq {
        assert_eq!(w.sq_not_converged(), (0, 0));
    }
    im
}

/// Compare the superquadric sphere with the sphere path (0.5 %) and with the paper's numbers
/// (1 %, as tests/chung_ooi.rs).
fn check(sp: &Impact, sq: &Impact, table: Option<(f64, f64, f64)>) {
    for (name, a, b) in [
        ("delta_max", sq.delta_max, sp.delta_max),
        ("F_max", sq.force_max, sp.force_max),
        ("t_c", sq.duration, sp.duration),
        ("rebound", sq.rebound, sp.rebound),
    ] {
        println!(
            "{name}: superquadric {a:.6e}, sphere {b:.6e}, rel {:.2e}",
            rel(a, b)
        );
        assert!(rel(a, b) < 0.005, "{name}: superquadric {a} vs sphere {b}");
    }
    if let Some((d, f, t)) = table {
        assert!(
            rel(sq.delta_max, d) < 0.01,
            "delta_max {} vs {d}",
            sq.delta_max
        );
        assert!(rel(sq.force_max, f) < 0.01, "F_max {} vs {f}", sq.force_max);
        assert!(rel(sq.duration, t) < 0.01, "t_c {} vs {t}", sq.duration);
    }
}

#[test]
fn sphere_limit_chung_ooi_test1_two_spheres_head_on() {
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
        let sp = impact(m, 0.01, 10.0, 1.0, Damping::Unclipped, false, false);
        let sq = impact(m, 0.01, 10.0, 1.0, Damping::Unclipped, false, true);
        check(&sp, &sq, Some((d, f, t)));
        assert!((sq.rebound - 1.0).abs() < 1e-4, "rebound {}", sq.rebound);
    }
}

#[test]
fn sphere_limit_chung_ooi_test2_sphere_on_rigid_wall() {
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
        let sp = impact(m, 0.1, 0.2, 1.0, Damping::Unclipped, true, false);
        let sq = impact(m, 0.1, 0.2, 1.0, Damping::Unclipped, true, true);
        check(&sp, &sq, Some((d, f, t)));
    }
}

#[test]
fn sphere_limit_chung_ooi_test3_restitution() {
    let m = Material::new(3.8e11, 0.23, 4000.0);
    for e in [0.2, 0.6, 1.0] {
        let sp = impact(m, 2.5e-3, 3.9, e, Damping::Unclipped, true, false);
        let sq = impact(m, 2.5e-3, 3.9, e, Damping::Unclipped, true, true);
        check(&sp, &sq, None);
        assert!(
            (sq.rebound - e).abs() < 0.005,
            "e {e}: rebound {}",
            sq.rebound
        );
    }
    for (e, expect) in [(0.2, 0.3249), (0.8, 0.8081)] {
        let sp = impact(m, 2.5e-3, 3.9, e, Damping::Clipped, true, false);
        let sq = impact(m, 2.5e-3, 3.9, e, Damping::Clipped, true, true);
        check(&sp, &sq, None);
        assert!(
            (sq.rebound - expect).abs() < 0.005,
            "e {e}: clipped rebound {} vs {expect}",
            sq.rebound
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Rest on a plane

const E: f64 = 1e8;
const NU: f64 = 0.3;
const RHO: f64 = 2500.0;

/// A world with gravity, a rigid floor at z = 0 and one superquadric of `shape`; with
/// `mu_r > 0` elastic-plastic rolling resistance (Ai et al. model C), which takes the energy
/// out of the rocking of a body that rolls without slipping on its single contact point.
fn on_floor(shape: Superquadric, z: f64, q: Quat, dt: f64, mu_r: f64) -> World {
    let floor = WallShape::Plane {
        point: V3::ZERO,
        normal: V3::Z,
    };
    on_wall(shape, z, q, dt, mu_r, floor)
}

/// [`on_floor`] with another floor shape.
fn on_wall(shape: Superquadric, z: f64, q: Quat, dt: f64, mu_r: f64, floor: WallShape) -> World {
    let rb = shape.bounding_radius();
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-10.0 * rb, -10.0 * rb, -rb),
        V3::new(10.0 * rb, 10.0 * rb, 10.0 * rb),
        rb,
        4,
    );
    cfg.skin = 0.2 * rb;
    if mu_r > 0.0 {
        cfg.contact.rolling = Rolling::ElasticPlastic;
    }
    cfg.default_pair = PairProps {
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: mu_r,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(E, NU, RHO)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    w.add_wall(Wall {
        shape: floor,
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    w.enable_superquadrics(&[shape], 4, SqParams::default())
        .unwrap();
    w.add_superquadric(SqSpec::at(0, V3::new(0.0, 0.0, z), q, 0))
        .unwrap();
    w
}

/// Static Hertz overlap of weight `mg` on a rigid plane with curvature radius `r`.
fn hertz_static(mg: f64, r: f64) -> f64 {
    let es = E / (1.0 - NU * NU);
    (3.0 * mg / (4.0 * es * r.sqrt())).powf(2.0 / 3.0)
}

/// Angle between the body axis `axis` and the world vertical (degrees, 0 … 90).
fn tilt_deg(q: Quat, axis: V3) -> f64 {
    q.rotate(axis).z.abs().min(1.0).acos().to_degrees()
}

#[test]
fn ellipsoid_rests_on_its_flat_side_at_height_c() {
    let (a, b, c) = (2e-3, 1.5e-3, 1e-3);
    let s = Superquadric::new(a, b, c, 2.0, 2.0).unwrap();
    let mut w = on_floor(s, c + 2e-5, Quat::IDENTITY, 2e-6, 0.0);
    w.run(40_000).unwrap();
    let m = w.clump_masses()[0];
    let delta = hertz_static(m * 9.81, a * b / c);
    let z = w.clump_positions()[0].z;
    let err = (z - (c - delta)).abs();
    println!("ellipsoid rest: z = {z:.12e}, c - delta = {:.12e}, delta = {delta:.3e}, err/delta = {:.2e}", c - delta, err / delta);
    assert!(err < 0.01 * delta, "z {z} vs {} (delta {delta})", c - delta);
    assert!(w.clump_velocities()[0].norm() < 1e-5);
    assert!(tilt_deg(w.clump_orientations()[0], V3::Z) < 1e-3);
    assert_eq!(w.sq_not_converged(), (0, 0));
}

/// A disk wall is the plane's face where the body's centre projects inside it, and its rim
/// (an edge circle) beyond: an ellipsoid on a disk follows the same bits as on a plane; one
/// placed with its centre past the rim meets the edge, is pushed off and falls past the
/// disk; one under the disk bounces off its lower face.
#[test]
fn disk_wall_supports_a_superquadric_over_its_face_only() {
    let (a, b, c) = (2e-3, 1.5e-3, 1e-3);
    let s = Superquadric::new(a, b, c, 2.0, 2.0).unwrap();
    let disk = |cx: f64, radius: f64| WallShape::Disk {
        center: V3::new(cx, 0.0, 0.0),
        normal: V3::Z,
        radius,
    };
    let mut on_plane = on_floor(s, c + 2e-5, Quat::IDENTITY, 2e-6, 0.0);
    let mut on_disk = on_wall(s, c + 2e-5, Quat::IDENTITY, 2e-6, 0.0, disk(0.0, 5e-3));
    on_plane.run(20_000).unwrap();
    on_disk.run(20_000).unwrap();
    assert_eq!(on_plane.state_hash(), on_disk.state_hash());
    let z_rest = on_disk.clump_positions()[0].z;
    assert!((z_rest - c).abs() < 0.01 * c, "rests at {z_rest}");
    // Centre 3 mm from the centre of a 2 mm disk (the body reaches 1 mm over it): the face
    // does not hold it; it drops 0.13 mm onto the rim (at x = −1 mm its lower surface is
    // 0.87 c below the centre), the edge pushes it away (+x) and it falls past the disk.
    let mut past = on_wall(s, c + 2e-5, Quat::IDENTITY, 2e-6, 0.0, disk(-3e-3, 2e-3));
    let mut touched = 0;
    for _ in 0..20_000 {
        past.step().unwrap();
        touched += past.wall_contact_count();
        if past.clump_positions()[0].z < -c {
            break; // below the disk's plane (the domain ends at −rb)
        }
    }
    let (x, v) = (past.clump_positions()[0], past.clump_velocities()[0]);
    println!("past the rim: centre {x:?}, velocity {v:?}, steps on the edge {touched}");
    assert!(touched > 10, "never met the rim");
    assert!(x.z < -c, "centre past the rim held at {}", x.z);
    assert!(
        x.x > 0.0 && v.x > 0.0,
        "not pushed off the edge: {x:?} {v:?}"
    );
    // Under the disk, moving up at 0.1 m/s with 0.1 mm to go (free flight would rise 0.5 mm):
    // the lower face turns it back.
    let mut under = on_wall(s, c + 2e-5, Quat::IDENTITY, 2e-6, 0.0, disk(0.0, 5e-3));
    let id = under
        .add_superquadric(SqSpec {
            velocity: V3::new(0.0, 0.0, 0.1),
            ..SqSpec::at(0, V3::new(0.0, 0.0, -c - 1e-4), Quat::IDENTITY, 0)
        })
        .unwrap();
    assert_eq!(id, 1);
    let mut z_top = f64::MIN;
    for _ in 0..1500 {
        under.step().unwrap();
        z_top = z_top.max(under.clump_positions()[1].z);
    }
    let vz = under.clump_velocities()[1].z;
    println!("under the disk: highest centre {z_top:.4e}, v_z {vz:.3e}");
    assert!(z_top < -c + 1e-5, "went through the lower face: {z_top}");
    assert!(z_top > -c - 1e-4, "never reached the face: {z_top}");
    assert!(vz < 0.0);
    assert_eq!(under.sq_not_converged(), (0, 0));
}

#[test]
fn tilted_ellipsoid_falls_onto_its_flat_side() {
    let (a, b, c) = (2e-3, 1.5e-3, 1e-3);
    let s = Superquadric::new(a, b, c, 2.0, 2.0).unwrap();
    // Shortest axis tilted 35° about the longest axis: it rocks over the b-c profile; the
    // rolling resistance takes the energy out (without it a body rolling without slipping on
    // one contact point rocks on; with a skew tilt it also spins about the vertical, which no
    // slot of the contact law resists).
    let ang = 35f64.to_radians();
    let q = Quat {
        w: (0.5 * ang).cos(),
        x: (0.5 * ang).sin(),
        y: 0.0,
        z: 0.0,
    };
    let mut w = on_floor(s, 1.8e-3, q, 2e-6, 0.01);
    let t0 = tilt_deg(w.clump_orientations()[0], V3::Z);
    w.run(300_000).unwrap();
    let t1 = tilt_deg(w.clump_orientations()[0], V3::Z);
    let z = w.clump_positions()[0].z;
    println!("tilted ellipsoid: tilt {t0:.2} deg -> {t1:.4} deg, z = {z:.9e}");
    assert!(t1 < 2.0, "final tilt of the shortest axis {t1} deg");
    assert!((z - c).abs() < 1e-3 * c, "centre height {z}");
    assert!(w.clump_velocities()[0].norm() < 1e-6);
}

#[test]
fn cube_like_body_rests_on_a_face() {
    let h = 1e-3;
    let s = Superquadric::new(h, h, h, 8.0, 8.0).unwrap();
    let ang = 10f64.to_radians();
    let q = Quat {
        w: (0.5 * ang).cos(),
        x: (0.5 * ang).sin(),
        y: 0.0,
        z: 0.0,
    };
    let mut w = on_floor(s, 1.4e-3, q, 2e-6, 0.02);
    w.run(60_000).unwrap();
    let m = w.clump_masses()[0];
    let rcap = SqParams::default().radius_cap * s.bounding_radius();
    let delta = hertz_static(m * 9.81, rcap);
    let z = w.clump_positions()[0].z;
    let qf = w.clump_orientations()[0];
    let tilt = tilt_deg(qf, V3::Z)
        .min(tilt_deg(qf, V3::X))
        .min(tilt_deg(qf, V3::Y));
    let wall = sq_plane(
        &s,
        &Pose::new(w.clump_positions()[0], qf),
        V3::ZERO,
        V3::Z,
        &SqParams::default(),
    )
    .expect("in contact");
    println!(
        "cube-like rest: z = {z:.12e}, h - delta = {:.12e}, delta = {delta:.4e}, contact overlap {:.4e}, tilt {tilt:.4} deg",
        h - delta,
        wall.overlap
    );
    assert!(tilt < 0.5, "face tilt {tilt} deg");
    // The contact carries the weight with the Hertz overlap of the capped radius.
    assert!(
        rel(wall.overlap, delta) < 0.01,
        "overlap {} vs {delta}",
        wall.overlap
    );
    // The centre: h − δ, up to the rest tilt of the n = 8 face (its deepest point sits off
    // the face centre, where the face is not quite flat): within 0.25 δ ≈ 1e-8 m.
    assert!(
        (z - (h - delta)).abs() < 0.25 * delta,
        "z {z} vs {}",
        h - delta
    );
    assert!(w.clump_velocities()[0].norm() < 1e-5);
}

// ---------------------------------------------------------------------------------------------
// Pairs: symmetry, conservation, determinism

/// Two ellipsoids, gravity off, colliding off-centre with spin; `swap` adds them in the other
/// order (so A and B of the narrow phase are exchanged).
fn two_body(swap: bool) -> (World, [u32; 2]) {
    let s = Superquadric::new(2e-3, 1.2e-3, 1e-3, 2.0, 3.0).unwrap();
    let rb = s.bounding_radius();
    let mut cfg = WorldConfig::new(
        1e-6,
        V3::new(-0.05, -0.05, -0.05),
        V3::new(0.05, 0.05, 0.05),
        rb,
        4,
    );
    cfg.gravity = V3::ZERO;
    cfg.skin = 0.2 * rb;
    cfg.default_pair = PairProps {
        restitution: 0.5,
        friction: 0.4,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(E, NU, RHO)).unwrap();
    w.enable_superquadrics(&[s], 4, SqParams::default())
        .unwrap();
    let qa = Quat {
        w: 0.9,
        x: 0.1,
        y: 0.3,
        z: -0.2,
    };
    let qb = Quat {
        w: 0.7,
        x: -0.4,
        y: 0.1,
        z: 0.5,
    };
    let specs = [
        SqSpec {
            velocity: V3::new(0.3, 0.02, 0.0),
            omega: V3::new(0.0, 20.0, 5.0),
            ..SqSpec::at(0, V3::new(-2.2e-3, 0.3e-3, 0.1e-3), qa, 0)
        },
        SqSpec {
            velocity: V3::new(-0.2, 0.0, 0.01),
            omega: V3::new(-10.0, 0.0, 3.0),
            ..SqSpec::at(0, V3::new(2.2e-3, -0.2e-3, 0.0), qb, 0)
        },
    ];
    let mut ids = [0u32; 2];
    let order: [usize; 2] = if swap { [1, 0] } else { [0, 1] };
    for k in order {
        ids[k] = w.add_superquadric(specs[k]).unwrap();
    }
    (w, ids)
}

/// Body index of spec k (bodies are numbered in insertion order).
fn body(swap: bool, k: usize) -> usize {
    if swap {
        1 - k
    } else {
        k
    }
}

/// Linear and angular momentum kept: to 1e-12 of `pscale`, 1e-10 of `lscale`.
fn momenta_kept(before: (V3, V3), after: (V3, V3), pscale: f64, lscale: f64) {
    let ((p0, l0), (p1, l1)) = (before, after);
    assert!(
        (p1 - p0).norm() < 1e-12 * pscale,
        "momentum {p0:?} -> {p1:?}"
    );
    assert!(
        (l1 - l0).norm() < 1e-10 * lscale,
        "angular momentum {l0:?} -> {l1:?}"
    );
}

fn momenta(w: &World) -> (V3, V3) {
    let mut p = V3::ZERO;
    let mut l = V3::ZERO;
    for b in 0..w.clump_count() {
        let m = w.clump_masses()[b];
        let x = w.clump_positions()[b];
        let v = w.clump_velocities()[b];
        p += v * m;
        l += x.cross(v * m) + w.clump_angular_momenta()[b];
    }
    (p, l)
}

#[test]
fn pair_forces_are_equal_and_opposite_and_momentum_is_conserved() {
    let (mut w, _) = two_body(false);
    let (p0, l0) = momenta(&w);
    let mut touched = 0;
    let mut max_f: f64 = 0.0;
    let mut max_asym: f64 = 0.0;
    for _ in 0..6000 {
        w.step().unwrap();
        let (f, _) = w.clump_forces();
        let fm = f[0].norm();
        if fm > 0.0 {
            touched += 1;
        }
        max_f = max_f.max(fm);
        max_asym = max_asym.max((f[0] + f[1]).norm());
    }
    let (p1, l1) = momenta(&w);
    let pscale = 0.3 * w.clump_masses()[0];
    let lscale = pscale * 2.2e-3;
    println!(
        "two-body: {touched} contact steps, max |F| {max_f:.3e}, max |F_a + F_b| {max_asym:.3e}, dp/p {:.2e}, dL/L {:.2e}",
        (p1 - p0).norm() / pscale,
        (l1 - l0).norm() / lscale
    );
    assert!(touched > 20, "the bodies must collide ({touched} steps)");
    assert!(
        max_asym <= 1e-12 * max_f,
        "F_a + F_b = {max_asym} (|F| {max_f})"
    );
    momenta_kept((p0, l0), (p1, l1), pscale, lscale);
    // They separated again.
    let v = w.clump_velocities();
    assert!(v[0].x < v[1].x, "rebound {v:?}");
}

#[test]
fn pair_is_symmetric_under_exchange_of_a_and_b() {
    let (mut w1, _) = two_body(false);
    let (mut w2, _) = two_body(true);
    let mut worst: f64 = 0.0;
    let mut fmax: f64 = 0.0;
    for _ in 0..6000 {
        w1.step().unwrap();
        w2.step().unwrap();
        for k in 0..2 {
            let f1 = w1.clump_forces().0[body(false, k)];
            let f2 = w2.clump_forces().0[body(true, k)];
            fmax = fmax.max(f1.norm());
            worst = worst.max((f1 - f2).norm());
        }
    }
    let x1 = w1.clump_positions()[body(false, 0)];
    let x2 = w2.clump_positions()[body(true, 0)];
    println!(
        "A/B exchange: max force difference {worst:.3e} of {fmax:.3e}, position difference {:.3e}",
        (x1 - x2).norm()
    );
    assert!(fmax > 0.0);
    assert!(worst < 1e-6 * fmax, "force differs by {worst} (|F| {fmax})");
    assert!((x1 - x2).norm() < 1e-9 * 2e-3, "positions {x1:?} vs {x2:?}");
}

/// A small heap: superquadrics and spheres in a box, settling under gravity.
fn heap(n: u32) -> World {
    heap_with(n, SqParams::default())
}

/// [`heap`] with other solver parameters.
fn heap_with(n: u32, params: SqParams) -> World {
    let s1 = Superquadric::new(1e-3, 0.7e-3, 0.5e-3, 2.0, 2.0).unwrap();
    let s2 = Superquadric::new(0.6e-3, 0.6e-3, 0.6e-3, 8.0, 8.0).unwrap();
    let rb = s1.bounding_radius().max(s2.bounding_radius());
    let half = 5e-3;
    let mut cfg = WorldConfig::new(
        2e-6,
        V3::new(-half, -half, -half),
        V3::new(half, half, 4.0 * half),
        rb,
        n + 8,
    );
    cfg.skin = 0.2 * rb;
    cfg.capacity.pairs = 64 * (n + 8);
    cfg.contact.rolling = Rolling::ElasticPlastic;
    cfg.default_pair = PairProps {
        restitution: 0.4,
        friction: 0.5,
        rolling_friction: 0.02,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(E, NU, RHO)).unwrap();
    add_box_walls(&mut w, half, 0, false);
    w.enable_superquadrics(&[s1, s2], n, params).unwrap();
    let mut k = 0u32;
    let step = 2.2 * rb;
    'outer: for iz in 0..20 {
        for iy in 0..3 {
            for ix in 0..3 {
                if k >= n {
                    break 'outer;
                }
                let x = V3::new(
                    (ix as f64 - 1.0) * step,
                    (iy as f64 - 1.0) * step,
                    -half + rb + iz as f64 * step,
                );
                let a = 0.37 * k as f64;
                let q = Quat {
                    w: a.cos(),
                    x: 0.3,
                    y: a.sin(),
                    z: 0.1,
                };
                if k % 5 == 4 {
                    w.add_particle(ParticleSpec::at(x, 0.5e-3, 0)).unwrap();
                } else {
                    w.add_superquadric(SqSpec::at(k % 2, x, q, 0)).unwrap();
                }
                k += 1;
            }
        }
    }
    w
}

#[test]
fn superquadric_heap_gives_the_same_bits_twice_and_for_1_and_2_threads() {
    let run = || {
        let mut w = heap(30);
        w.run(3000).unwrap();
        assert_eq!(w.sq_not_converged(), (0, 0));
        w.state_hash()
    };
    same_for_any_thread_count(run);
}

#[test]
fn superquadric_heap_settles() {
    // 24 superquadrics (ellipsoids, cubes) and 6 spheres dropped into a box: the kinetic energy
    // falls, the bodies come to rest (a residual spin about a contact normal is not resisted
    // by any slot of the contact law: it stays), nothing sinks into the floor.
    let mut w = heap(30);
    let e0 = w.energy().total();
    let mut e_prev = e0;
    for _ in 0..6 {
        w.run(20_000).unwrap();
        let e = w.energy().total();
        assert!(
            e <= e_prev + 1e-3 * e0.abs(),
            "energy rose: {e_prev} -> {e}"
        );
        e_prev = e;
    }
    let vmax = w
        .clump_velocities()
        .iter()
        .chain(w.velocities().iter())
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    let zmin = w.positions().iter().map(|x| x.z).fold(f64::MAX, f64::min);
    println!(
        "heap: max speed {vmax:.3e} m/s, lowest centre {:.4e} m above the floor, E {e0:.4e} -> {:.4e}, kinetic {:.3e} J, not converged {:?}",
        zmin + 5e-3,
        w.energy().total(),
        w.energy().kinetic(),
        w.sq_not_converged()
    );
    assert!(vmax < 1e-3, "still moving: {vmax}");
    assert!(zmin + 5e-3 > 0.45e-3, "a centre sank to {zmin}");
    assert!(w.energy().total() < e0);
    assert_eq!(w.sq_not_converged(), (0, 0));
}

#[test]
fn unsupported_walls_and_combinations_are_refused() {
    let s = Superquadric::new(1e-3, 1e-3, 1e-3, 2.0, 4.0).unwrap();
    let mut w = on_floor(s, 2e-3, Quat::IDENTITY, 1e-6, 0.0);
    let e = w
        .add_wall(Wall {
            shape: WallShape::Rect {
                center: V3::ZERO,
                normal: V3::Z,
                u: V3::X,
                half_u: 1e-3,
                half_v: 1e-3,
            },
            material: 1,
            motion: WallMotion::default(),
        })
        .unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("rect wall"), "{e}");
    let e = w
        .enable_superquadrics(&[s], 2, SqParams::default())
        .unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }), "{e}");
    let mut w = world(
        1e-6,
        1e-3,
        1e-2,
        4,
        hertz_elastic(),
        pair(0.5, 0.0),
        Material::new(E, NU, RHO),
    );
    let e = w
        .add_superquadric(SqSpec::at(0, V3::ZERO, Quat::IDENTITY, 0))
        .unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }), "{e}");
    let p = SqParams {
        curvature: tsubu_core::shape::superquadric::CurvatureRadius::Skip,
        ..SqParams::default()
    };
    let e = w.enable_superquadrics(&[s], 2, p).unwrap_err();
    assert!(e.to_string().contains("Hertz"), "{e}");
    // Bounding radius above max_radius.
    let big = Superquadric::new(2e-3, 1e-3, 1e-3, 2.0, 2.0).unwrap();
    assert!(w
        .enable_superquadrics(&[big], 2, SqParams::default())
        .is_err());
}

#[test]
fn superquadric_checkpoint_restores_and_continues_bit_for_bit() {
    use tsubu::checkpoint;
    let mut w = heap(30);
    w.run(3000).unwrap();
    let text = checkpoint::to_string(&w).unwrap();
    let mut r = checkpoint::from_str(&text).unwrap();
    assert_eq!(r.state_hash(), w.state_hash());
    assert_eq!(r.sq_shapes().len(), 2);
    w.run(3000).unwrap();
    r.run(3000).unwrap();
    assert_eq!(
        r.state_hash(),
        w.state_hash(),
        "restored superquadric world continues bit for bit"
    );
    // A corrupt superquadric list is refused.
    let bad = text.replacen("\"shape_of\":[", "\"shape_of\":[7,", 1);
    assert_ne!(bad, text);
    assert!(checkpoint::from_str(&bad).is_err());
}

/// A cylinder-like superquadric inside a vertical cylinder wall, thrown sideways: it stays
/// inside, touches the wall, and the wall force balances the change of its momentum.
#[test]
fn superquadric_in_a_cylinder_container_bounces_off_the_wall() {
    let s = Superquadric::new(1e-3, 1e-3, 1.5e-3, 8.0, 2.0).unwrap();
    let cyl_r = 4e-3;
    let cyl = WallShape::Cylinder {
        base: V3::new(0.0, 0.0, -5e-3),
        axis: V3::Z,
        radius: cyl_r,
        length: 1e-2,
    };
    let mut w = free_world_with_wall(s, cyl, 1e-6, 0.01);
    let q = Quat {
        w: 0.95,
        x: 0.2,
        y: 0.1,
        z: 0.0,
    };
    w.add_superquadric(SqSpec {
        velocity: V3::new(0.2, 0.05, 0.0),
        ..SqSpec::at(0, V3::ZERO, q, 0)
    })
    .unwrap();
    let m = w.clump_masses()[0];
    let mut p = w.clump_velocities()[0] * m;
    let mut impulse = V3::ZERO;
    let mut touched = 0;
    let mut rho_max: f64 = 0.0;
    let dt = w.dt();
    // Wall force of the previous evaluation acts over the next step (velocity Verlet: the
    // average of two consecutive evaluations).
    let mut f_prev = w.wall_forces()[0];
    for _ in 0..40_000 {
        w.step().unwrap();
        let f = w.wall_forces()[0];
        impulse -= (f + f_prev) * (0.5 * dt);
        f_prev = f;
        if f.norm() > 0.0 {
            touched += 1;
        }
        let x = w.clump_positions()[0];
        rho_max = rho_max.max((x.x * x.x + x.y * x.y).sqrt());
    }
    let p1 = w.clump_velocities()[0] * m;
    let dp = p1 - p;
    p = p1;
    println!(
        "cylinder: {touched} contact steps, max centre radius {rho_max:.4e}, impulse {impulse:?}, dp {dp:?}, not converged {:?}",
        w.sq_not_converged()
    );
    assert!(touched > 10, "must touch the wall");
    assert!(rho_max < cyl_r, "stays inside");
    assert!(
        (impulse - dp).norm() < 1e-9 * p.norm().max(dp.norm()),
        "impulse {impulse:?} vs dp {dp:?}"
    );
    assert_eq!(w.sq_not_converged(), (0, 0));
}

/// A sphere and a superquadric (through the superquadric solver with the sphere as
/// n1 = n2 = 2): the sphere bounces off, momentum conserved to round-off.
#[test]
fn sphere_against_superquadric_conserves_momentum() {
    let s = Superquadric::new(1.5e-3, 1e-3, 0.8e-3, 4.0, 3.0).unwrap();
    let rb = s.bounding_radius();
    let mut cfg = WorldConfig::new(
        1e-6,
        V3::new(-0.01, -0.01, -0.01),
        V3::new(0.01, 0.01, 0.01),
        rb,
        4,
    );
    cfg.gravity = V3::ZERO;
    cfg.skin = 0.2 * rb;
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(E, NU, RHO)).unwrap();
    w.enable_superquadrics(&[s], 2, SqParams::default())
        .unwrap();
    let sid = w
        .add_particle(ParticleSpec {
            velocity: V3::new(0.3, 0.0, 0.0),
            ..ParticleSpec::at(V3::new(-2.6e-3, 0.2e-3, 0.3e-3), 0.8e-3, 0)
        })
        .unwrap();
    w.add_superquadric(SqSpec::at(0, V3::ZERO, Quat::IDENTITY, 0))
        .unwrap();
    let i = w.index_of(sid).unwrap();
    let ms = w.masses()[i];
    let mb = w.clump_masses()[0];
    let p0 = w.velocities()[i] * ms + w.clump_velocities()[0] * mb;
    let mut touched = 0;
    for _ in 0..20_000 {
        w.step().unwrap();
        let i = w.index_of(sid).unwrap();
        if w.forces()[i].norm() > 0.0 {
            touched += 1;
        }
    }
    let i = w.index_of(sid).unwrap();
    let p1 = w.velocities()[i] * ms + w.clump_velocities()[0] * mb;
    println!(
        "sphere-superquadric: {touched} contact steps, sphere v {:?}, body v {:?}, dp/p {:.2e}",
        w.velocities()[i],
        w.clump_velocities()[0],
        (p1 - p0).norm() / p0.norm()
    );
    assert!(touched > 10);
    assert!(w.velocities()[i].x < 0.1, "sphere slowed or rebounded");
    assert!((p1 - p0).norm() < 1e-12 * p0.norm());
    assert!(
        w.clump_omega(0).norm() > 0.0,
        "off-centre hit spins the body"
    );
    assert_eq!(w.sq_not_converged(), (0, 0));
}

/// `World::energy`, `contact_count` and `wall_contact_count` include superquadric contacts: two
/// ellipsoids meet head-on along their long axes (elastic Hertz, no damping, R* constant on the
/// axis): during the contact the kinetic energy goes into the contacts' elastic energy and
/// back, the total staying constant; one ellipsoid pressed on a plane is one wall contact.
#[test]
fn energy_and_contact_counts_include_superquadric_contacts() {
    let m = Material::new(7.0e10, 0.3, 2700.0);
    let (a, b, c) = (0.01, 0.008, 0.006);
    let v = 0.5;
    let s = Superquadric::new(a, b, c, 2.0, 2.0).unwrap();
    let mut w = world(2e-8, a, 0.2, 3, hertz_elastic(), pair(1.0, 0.0), m);
    w.enable_superquadrics(&[s], 3, SqParams::default())
        .unwrap();
    for sx in [-1.0, 1.0] {
        w.add_superquadric(SqSpec {
            velocity: V3::new(-sx * v, 0.0, 0.0),
            ..SqSpec::at(0, V3::new(sx * (a + 2e-6), 0.0, 0.0), Quat::IDENTITY, 0)
        })
        .unwrap();
    }
    let e0 = w.energy().total();
    assert_eq!(w.energy().elastic, 0.0);
    assert_eq!(w.contact_count(), 0);
    let (mut el_max, mut drift, mut touched) = (0.0f64, 0.0f64, false);
    for _ in 0..20_000 {
        w.step().unwrap();
        let e = w.energy();
        drift = drift.max((e.total() - e0).abs() / e0);
        el_max = el_max.max(e.elastic);
        if w.contact_count() == 1 {
            touched = true;
        } else if touched {
            break;
        }
    }
    println!(
        "elastic max {:.4e} of {e0:.4e} J, total drift {drift:.2e}",
        el_max
    );
    assert!(touched, "no contact");
    assert_eq!(w.contact_count(), 0, "still in contact");
    assert!(
        el_max > 0.95 * e0,
        "elastic energy at most {el_max} of {e0}"
    );
    assert!(drift < 1e-3, "total energy drift {drift}");
    assert_eq!(w.wall_contact_count(), 0);
    // On a plane under gravity: one wall contact with elastic energy.
    let mut w = on_floor(s, c - 1e-6, Quat::IDENTITY, 1e-6, 0.0);
    w.step().unwrap();
    assert_eq!((w.contact_count(), w.wall_contact_count()), (0, 1));
    assert!(w.energy().elastic > 0.0);
}

/// A finite cylinder: its side acts while the body's centre is within its length; beyond an
/// end, the end's edge circle does (`sq_circle`). A long ellipsoid standing below the lower end,
/// its flank reaching over the rim — bodies flowing out under the lifted cylinder of the
/// repose test do this — gets one contact from the edge, which pushes it inwards and down,
/// with the small overlap of the edge in its flank. Before the edge existed, such a body got
/// no force at all and could move round the edge into the shell (the full repose sweep's box
/// case failed that way with an overlap of 0.57 bounding radii); before the side was cut at
/// the ends, it met the side with an overlap of half its length.
#[test]
fn cylinder_end_edge_pushes_a_straddling_body_off_the_rim() {
    let m = Material::new(1e7, 0.3, 2500.0);
    let (a, c) = (2e-3, 4e-3);
    let s = Superquadric::new(a, a, c, 2.0, 2.0).unwrap();
    let r = 0.02;
    let cyl = |w: &mut World| {
        let rigid = w.add_material(Material::rigid()).unwrap();
        w.add_wall(Wall {
            shape: WallShape::Cylinder {
                base: V3::ZERO,
                axis: V3::Z,
                radius: r,
                length: 0.03,
            },
            material: rigid,
            motion: WallMotion::default(),
        })
        .unwrap();
        w.enable_superquadrics(&[s], 2, SqParams::default())
            .unwrap();
    };
    let mut w = world(1e-6, c, 0.05, 2, hertz_elastic(), pair(0.5, 0.5), m);
    cyl(&mut w);
    // Centre 1 mm below the lower end, its outer side 0.2 mm beyond the shell's radius; at the
    // rim's height (1 mm above the centre) the body reaches ρ = r + 0.136 mm.
    let x0 = V3::new(r - a + 2e-4, 0.0, -1e-3);
    w.add_superquadric(SqSpec::at(0, x0, Quat::IDENTITY, 0))
        .unwrap();
    w.step().unwrap();
    assert_eq!(w.wall_contact_count(), 1);
    let f = w.forces()[0];
    println!("straddling the rim: force {f:?}");
    assert!(f.x < 0.0 && f.z < 0.0 && f.x.abs() > f.z.abs(), "{f:?}");
    // The edge's overlap, from the gap of the body's xz-section (an ellipse, semi-axes a and
    // c) at the edge point (r, 0, 0): the shortest distance from (dx, dz) = (1.8, 1) mm to the
    // ellipse, by dense sampling of the ellipse.
    let (dx, dz) = (r - x0.x, -x0.z);
    let dist = (0..200_000)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 200_000.0;
            ((a * t.cos() - dx).powi(2) + (c * t.sin() - dz).powi(2)).sqrt()
        })
        .fold(f64::MAX, f64::min);
    let edge = sq_circle(
        &s,
        &Pose::new(x0, Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        r,
        &SqParams::default(),
    )
    .unwrap();
    println!(
        "edge overlap {:.6e}, distance to the section's boundary {dist:.6e}",
        edge.overlap
    );
    assert!(
        (edge.overlap - dist).abs() < 1e-6 * dist,
        "{} vs {dist}",
        edge.overlap
    );
    // The world's force (after one step's drift) is along the edge contact's normal, towards
    // the body.
    assert!(
        (f.normalized().unwrap() + edge.normal).norm() < 1e-4,
        "{f:?} {:?}",
        edge.normal
    );
    // Released, it leaves the edge without an error.
    for _ in 0..4000 {
        w.step().unwrap();
    }
    assert_eq!(w.wall_contact_count(), 0);
    assert!(w.clump_positions()[0].x < x0.x);
    // The same body with its centre above the lower end, inside the shell and touching it:
    // an ordinary side contact.
    let mut w2 = world(1e-6, c, 0.05, 2, hertz_elastic(), pair(0.5, 0.5), m);
    cyl(&mut w2);
    w2.add_superquadric(SqSpec::at(
        0,
        V3::new(r - a + 1e-5, 0.0, 0.01),
        Quat::IDENTITY,
        0,
    ))
    .unwrap();
    w2.step().unwrap();
    assert_eq!(w2.wall_contact_count(), 1);
    assert!(w2.forces()[0].x < 0.0);
}

/// Multisphere clumps and superquadrics in one world (clumps enabled first): a six-sphere
/// clump (β = 0.4) thrown with spin at a spinning ellipsoid, gravity off. They collide
/// through the superquadric list (a clump member meets the ellipsoid as a sphere does);
/// linear and angular momentum are conserved to rounding; the run repeats bit for bit, for 1
/// and 2 threads and through a checkpoint; the other order of enabling and a shape index
/// beyond the registered shapes are refused.
#[test]
fn clumps_and_superquadrics_share_a_world() {
    use tsubu_core::shape::clump::{ClumpTemplate, DEFAULT_QUADRATURE_N};
    let d = 2e-3;
    let t = ClumpTemplate::six_sphere(d, 0.4, DEFAULT_QUADRATURE_N).unwrap();
    let s = Superquadric::new(2e-3, 1.2e-3, 1e-3, 2.0, 3.0).unwrap();
    let build = || {
        let rb = s.bounding_radius();
        let mut cfg = WorldConfig::new(
            1e-6,
            V3::new(-0.05, -0.05, -0.05),
            V3::new(0.05, 0.05, 0.05),
            rb,
            16,
        );
        cfg.gravity = V3::ZERO;
        cfg.skin = 0.2 * rb;
        cfg.default_pair = PairProps {
            restitution: 0.5,
            friction: 0.4,
            ..PairProps::default()
        };
        let mut w = World::new(cfg).unwrap();
        w.add_material(Material::new(E, NU, RHO)).unwrap();
        w.enable_clumps(std::slice::from_ref(&t), 2).unwrap();
        w.enable_superquadrics(&[s], 2, SqParams::default())
            .unwrap();
        let c = w
            .add_clump(ClumpSpec {
                velocity: V3::new(0.3, 0.01, 0.0),
                omega: V3::new(0.0, 8.0, -3.0),
                ..ClumpSpec::at(0, V3::new(-3.6e-3, 0.3e-3, 0.1e-3), Quat::IDENTITY, 0)
            })
            .unwrap();
        let q = Quat {
            w: 0.7,
            x: -0.4,
            y: 0.1,
            z: 0.5,
        };
        w.add_superquadric(SqSpec {
            velocity: V3::new(-0.1, 0.0, 0.01),
            omega: V3::new(-10.0, 0.0, 3.0),
            ..SqSpec::at(0, V3::new(1.6e-3, 0.0, 0.0), q, 0)
        })
        .unwrap();
        assert_eq!((c, w.clump_count(), w.len()), (0, 2, 7));
        w
    };
    let mut w = build();
    let shapes = w.particle_shapes();
    assert_eq!(shapes.iter().filter(|&&k| k == NO_SHAPE).count(), 6);
    assert_eq!(shapes.iter().filter(|&&k| k == 0).count(), 1);
    let (p0, l0) = momenta(&w);
    let mut touched = 0;
    let mut mid = None;
    for k in 0..12_000 {
        w.step().unwrap();
        if w.contact_count() > 0 {
            touched += 1;
            if mid.is_none() && touched == 50 {
                mid = Some((k, tsubu::checkpoint::to_string(&w).unwrap()));
            }
        }
    }
    let (p1, l1) = momenta(&w);
    let pscale = 0.3 * w.clump_masses()[0];
    let lscale = pscale * 3.6e-3;
    println!(
        "clump + ellipsoid: {touched} contact steps, dp/p {:.2e}, dL/L {:.2e}, velocities {:?}",
        (p1 - p0).norm() / pscale,
        (l1 - l0).norm() / lscale,
        w.clump_velocities()
    );
    assert!(touched > 20, "the bodies must collide ({touched} steps)");
    assert_eq!(w.contact_count(), 0, "they separate again");
    momenta_kept((p0, l0), (p1, l1), pscale, lscale);
    let v = w.clump_velocities();
    assert!(v[0].x < v[1].x, "rebound {v:?}");
    assert_eq!(w.sq_not_converged(), (0, 0));
    // Bits: run to run, 1 and 2 threads, through a checkpoint taken during the contact.
    let golden = w.state_hash();
    let run = || {
        let mut w = build();
        w.run(12_000).unwrap();
        w.state_hash()
    };
    assert_eq!(run(), golden);
    #[cfg(feature = "rayon")]
    for nt in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nt)
            .build()
            .unwrap();
        assert_eq!(pool.install(run), golden, "{nt} threads");
    }
    let (k, text) = mid.unwrap();
    let mut r = tsubu::checkpoint::from_str(&text).unwrap();
    r.run(12_000 - 1 - k as u64).unwrap();
    assert_eq!(r.state_hash(), golden, "restored mid-contact");
    // Refused: a shape index beyond the shapes (the template index would be valid: the clump
    // template comes first, so shape 0 is template 1 and "shape 1" would name nothing).
    let mut w = build();
    let e = w
        .add_superquadric(SqSpec::at(1, V3::new(0.0, 0.01, 0.0), Quat::IDENTITY, 0))
        .unwrap_err();
    assert!(e.to_string().contains("superquadric shape index"), "{e}");
    // Shape 0 is the ellipsoid (template 1), not the clump template.
    let id = w
        .add_superquadric(SqSpec::at(0, V3::new(0.0, 0.01, 0.0), Quat::IDENTITY, 0))
        .unwrap();
    let i = w.index_of(id).unwrap();
    assert_eq!(w.particle_shapes()[i], 0);
    assert_eq!(*w.clump_template_of().last().unwrap(), 1);
    // Refused: clumps after superquadrics.
    let mut solo = World::new(WorldConfig::new(
        1e-6,
        V3::new(-0.05, -0.05, -0.05),
        V3::new(0.05, 0.05, 0.05),
        s.bounding_radius(),
        16,
    ))
    .unwrap();
    solo.add_material(Material::new(E, NU, RHO)).unwrap();
    solo.enable_superquadrics(&[s], 2, SqParams::default())
        .unwrap();
    let e = solo.enable_clumps(std::slice::from_ref(&t), 1).unwrap_err();
    assert!(e.to_string().contains("before the superquadric"), "{e}");
}

/// A world for one superquadric shape (room for 2 bodies), gravity off, with one rigid wall
/// (material 1; the particles' material is 0).
fn free_world_with_wall(shape: Superquadric, wall: WallShape, dt: f64, half: f64) -> World {
    let rb = shape.bounding_radius();
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        rb,
        4,
    );
    cfg.gravity = V3::ZERO;
    cfg.skin = 0.2 * rb;
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(E, NU, RHO)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    w.add_wall(Wall {
        shape: wall,
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    w.enable_superquadrics(&[shape], 2, SqParams::default())
        .unwrap();
    w
}

/// A single body against one rigid wall, gravity off: (wall contacts, force) after one step.
fn one_step_against(shape: Superquadric, wall: WallShape, x: V3, q: Quat) -> (u64, V3) {
    let mut w = free_world_with_wall(shape, wall, 1e-7, 0.05);
    w.add_superquadric(SqSpec::at(0, x, q, 0)).unwrap();
    w.step().unwrap();
    (w.wall_contact_count(), w.forces()[0])
}

/// Finite walls decide by where the body meets them, not by where its centre is (review of
/// the edge contacts): a needle leaning on a disk with its centre past the rim is held by the
/// face (its deepest point is over the disk); a rod whose centre is below a cylinder's end and
/// which leans on the shell from outside is pushed out by the side; a rod that reaches into
/// the shell's height range through the open end (it crosses the radius below the end)
/// touches nothing.
#[test]
fn finite_walls_act_where_the_body_meets_them() {
    let tilt = |deg: f64| Quat::from_axis_angle(V3::Y, -deg.to_radians());
    // Needle, half axes 0.3 × 0.3 × 3 mm, long axis (−0.866, 0, −0.5): its lower tip dips
    // 0.7 mm below the face of a 2 mm disk, 0.03 mm from the disk's axis.
    let needle = Superquadric::new(0.3e-3, 0.3e-3, 3e-3, 2.0, 2.0).unwrap();
    let disk = WallShape::Disk {
        center: V3::ZERO,
        normal: V3::Z,
        radius: 2e-3,
    };
    let q = Quat::from_axis_angle(V3::Y, -(180.0f64 - 60.0).to_radians());
    let tip = V3::new(2.5e-3, 0.0, 0.8e-3) + q.rotate(V3::new(0.0, 0.0, 3e-3));
    assert!(tip.z < 0.0 && tip.x.abs() < 0.2e-3, "tip {tip:?}");
    let (n, f) = one_step_against(needle, disk, V3::new(2.5e-3, 0.0, 0.8e-3), q);
    assert_eq!(n, 1, "the face holds the needle");
    assert!(f.z > 0.0 && f.z > 10.0 * f.x.abs(), "{f:?}");
    // Cylinder wall, radius 20 mm, length 30 mm; rod 0.3 × 0.3 × 4 mm.
    let r = 0.02;
    let cyl = WallShape::Cylinder {
        base: V3::ZERO,
        axis: V3::Z,
        radius: r,
        length: 0.03,
    };
    let rod = Superquadric::new(0.3e-3, 0.3e-3, 4e-3, 2.0, 2.0).unwrap();
    // Centre 1 mm outside and 1 mm below the end, axis 30° from z towards −x: the upper half
    // crosses the radius 0.7 mm above the end (through the shell); the rim is 0.37 mm from the
    // axis, beyond the half-width.
    let (n, f) = one_step_against(rod, cyl, V3::new(r + 1e-3, 0.0, -1e-3), tilt(30.0));
    assert_eq!(n, 1, "the side pushes the rod out");
    assert!(f.x > 0.0, "{f:?}");
    // Centre 0.5 mm outside and 2 mm below the end, axis (−0.6, 0, 0.8): it crosses the
    // radius 1.3 mm below the end and passes 1 mm inside the rim — in through the open end.
    let q = tilt(36.869_897_645_844_02);
    assert!((q.rotate(V3::Z) - V3::new(-0.6, 0.0, 0.8)).norm() < 1e-12);
    let (n, f) = one_step_against(rod, cyl, V3::new(r + 0.5e-3, 0.0, -2e-3), q);
    assert_eq!((n, f), (0, V3::ZERO), "nothing to touch in the open end");
}

/// Contact reuse (`SqParams::reuse`) in the World: the same bits run to run, for 1 and 2
/// threads and through a checkpoint; most pair contacts of a settling heap are moved instead
/// of solved; the heap settles (more slowly) to the heap of the solver every step.
#[test]
fn contact_reuse_keeps_the_bits_and_settles_the_heap() {
    let reuse = SqParams::default().with_reuse(1e-3).unwrap();
    // 60 bodies, 15 000 steps: the lower layers have landed, contacts are being moved, and the
    // list holds more pair entries than one parallel chunk (`SQ_CHUNK` = 64).
    let run = || {
        let mut w = heap_with(60, reuse);
        w.run(15_000).unwrap();
        assert!(w.sq_reused() > 0, "no contact moved yet");
        (w.state_hash(), w.sq_reused())
    };
    same_for_any_thread_count(run);
    // A checkpoint (the reuse records are history) continues bit for bit.
    let mut w = heap_with(30, reuse);
    w.run(12_000).unwrap();
    assert!(w.sq_reused() > 0, "no contact moved yet");
    let mut r = tsubu::checkpoint::from_str(&tsubu::checkpoint::to_string(&w).unwrap()).unwrap();
    w.run(3000).unwrap();
    r.run(3000).unwrap();
    assert_eq!(r.state_hash(), w.state_hash());
    assert_eq!(r.sq_reused(), w.sq_reused());
    // Reuse changes the bits (the knob acts) but not the outcome.
    let mut exact = heap(30);
    exact.run(15_000).unwrap();
    assert_ne!(exact.state_hash(), w.state_hash());
    assert_eq!(exact.sq_reused(), 0);
    // Settling: the total energy never rises (beyond 1e-3 of its start).
    let e0 = w.energy().total();
    let mut e_prev = e0;
    for _ in 0..8 {
        w.run(20_000).unwrap();
        exact.run(20_000).unwrap();
        let e = w.energy().total();
        assert!(
            e <= e_prev + 1e-3 * e0.abs(),
            "energy rose: {e_prev} -> {e}"
        );
        e_prev = e;
    }
    let vmax = |w: &World| {
        w.clump_velocities()
            .iter()
            .chain(w.velocities().iter())
            .map(|v| v.norm())
            .fold(0.0, f64::max)
    };
    let zmin = w.positions().iter().map(|x| x.z).fold(f64::MAX, f64::min);
    let (pe, pe0) = (
        w.energy().potential_gravity,
        exact.energy().potential_gravity,
    );
    println!(
        "reuse 1e-3: {} pair contacts moved; max speed {:.2e} (exact {:.2e}); potential energy {pe:.5e} (exact {pe0:.5e}); not converged {:?}",
        w.sq_reused(),
        vmax(&w),
        vmax(&exact),
        w.sq_not_converged()
    );
    assert!(w.sq_reused() > 1_000_000, "{}", w.sq_reused());
    // It settles more slowly than the exact heap (which is at 6e-5 m/s by now): the moved
    // geometry jumps by up to `reuse × overlap` at each new solve (2e-4 m/s at this point).
    assert!(vmax(&w) < 5e-4, "still moving");
    // The same heap in the mean: potential energies within 2 %.
    assert!((pe - pe0).abs() < 0.02 * pe0.abs(), "{pe} vs {pe0}");
    assert!(zmin + 5e-3 > 0.45e-3, "a centre sank to {zmin}");
    assert_eq!(w.sq_not_converged(), (0, 0));
}
