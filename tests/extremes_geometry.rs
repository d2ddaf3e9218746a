//! Geometric extremes: a 1:20 size ratio in one bed (contacts found = brute-force all pairs),
//! coincident centres, exactly touching spheres, a centre exactly on a wall, 0 and 1 particles,
//! particles exactly on the domain boundary.
//!
//! Criteria: no NaN or infinity in the state; the contact counts of the core equal an
//! all-pairs check of the positions and radii it reports; Σ m v of an isolated scene is
//! conserved (to round-off, here exactly); the kinetic energy of a damped, frictional gas with
//! fixed walls never exceeds its initial value.
mod common;
use common::add_box_walls;
use tsubu_core::insert::{fill_random, InitialVelocity, Region, SizeDistribution};
use tsubu_core::*;

const NU: f64 = 0.3;

fn material() -> Material {
    Material::new(1e7, NU, 2500.0)
}

fn cfg(dt: f64, rmax: f64, half: f64, n: u32) -> WorldConfig {
    let mut c = WorldConfig::new(
        dt,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        rmax,
        n,
    );
    c.gravity = V3::ZERO;
    c.default_pair = PairProps {
        restitution: 0.9,
        friction: 0.3,
        ..PairProps::default()
    };
    // These scenes overlap by a whole radius on purpose (coincident centres, a centre on a
    // wall) to check the state stays finite: the overlap guard is switched off here
    // and tested at its default in `the_overlap_guard_refuses_degenerate_overlaps`.
    c.timestep.max_overlap_fraction = 1e3;
    c
}

fn largest_accepted(w: &World) -> f64 {
    let (ray, col) = w.critical_steps();
    let t = w.config().timestep;
    (t.rayleigh_fraction * ray).min(t.collision_fraction * col)
}

fn assert_finite(w: &World) {
    for i in 0..w.len() {
        assert!(
            w.positions()[i].is_finite()
                && w.velocities()[i].is_finite()
                && w.omegas()[i].is_finite()
                && w.forces()[i].is_finite()
                && w.torques()[i].is_finite(),
            "non-finite state of particle id {} at step {}",
            w.ids()[i],
            w.step_count()
        );
    }
}

fn momentum(w: &World) -> V3 {
    let mut p = V3::ZERO;
    for i in 0..w.len() {
        p += w.velocities()[i] * w.masses()[i];
    }
    p
}

/// Overlapping pairs by brute force over all pairs: (all, big-big, big-small, small-small).
fn brute_pairs(w: &World, r_big: f64) -> (u64, u64, u64, u64) {
    let (x, r) = (w.positions(), w.radii());
    let (mut all, mut bb, mut bs, mut ss) = (0, 0, 0, 0);
    for i in 0..w.len() {
        for j in i + 1..w.len() {
            let s = r[i] + r[j];
            if (x[j] - x[i]).norm2() < s * s {
                all += 1;
                match (r[i] == r_big, r[j] == r_big) {
                    (true, true) => bb += 1,
                    (false, false) => ss += 1,
                    _ => bs += 1,
                }
            }
        }
    }
    (all, bb, bs, ss)
}

/// Particle-plane contacts by brute force (the six walls of the box are planes).
fn brute_walls(w: &World) -> u64 {
    let mut n = 0;
    for i in 0..w.len() {
        for wall in w.walls() {
            if let WallShape::Plane { point, normal } = wall.shape {
                if (w.positions()[i] - point).dot(normal) < w.radii()[i] {
                    n += 1;
                }
            }
        }
    }
    n
}

fn add_box(w: &mut World, h: f64) {
    let rigid = w.add_material(Material::rigid()).unwrap();
    add_box_walls(w, h, rigid, true);
}

#[test]
fn size_ratio_1_to_20_contacts_equal_brute_force() {
    const RB: f64 = 1e-3;
    const RS: f64 = 5e-5;
    const H: f64 = 2.5e-3;
    let (n_big, n_small) = (3u32, 6000u32);
    let n = n_big + n_small;
    let build = |dt: f64| {
        let mut c = cfg(dt, RB, H + RB, n);
        c.skin = RS;
        c.capacity.pairs = 64 * n;
        c.capacity.wall_contacts = 4 * n;
        let mut w = World::new(c).unwrap();
        let m = w.add_material(material()).unwrap();
        add_box(&mut w, H);
        let region = Region::Box {
            lo: V3::new(-H, -H, -H),
            hi: V3::new(H, H, H),
        };
        let jitter = InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(1.0, 1.0, 1.0),
        };
        fill_random(
            &mut w,
            region,
            n_big,
            &SizeDistribution::mono(RB),
            m,
            jitter,
            7,
            100_000,
        )
        .unwrap();
        fill_random(
            &mut w,
            region,
            n_small,
            &SizeDistribution::mono(RS),
            m,
            jitter,
            8,
            100_000,
        )
        .unwrap();
        w
    };
    let dt = largest_accepted(&build(1.0));
    let mut w = build(dt);
    let k0 = w.energy().kinetic();
    let start = std::time::Instant::now();
    let (mut checks, mut max_all, mut seen_bb, mut seen_bs, mut seen_ss) = (0, 0, 0, 0, 0);
    let mut wall_seen = 0;
    for step in 1..=400u64 {
        w.step().unwrap();
        let k = w.energy().kinetic();
        assert!(k <= k0 * (1.0 + 1e-9), "kinetic energy grew: {k} > {k0}");
        if step % 20 == 0 {
            assert_finite(&w);
            let (all, bb, bs, ss) = brute_pairs(&w, RB);
            assert_eq!(
                w.contact_count(),
                all,
                "step {step}: the core finds {} contacts, all pairs {all}",
                w.contact_count()
            );
            let bw = brute_walls(&w);
            assert_eq!(w.wall_contact_count(), bw, "step {step}: wall contacts");
            checks += 1;
            max_all = max_all.max(all);
            seen_bb += bb;
            seen_bs += bs;
            seen_ss += ss;
            wall_seen += bw;
        }
    }
    println!(
        "1:20 bed: {n} particles, dt {dt:.3e}, {checks} checks, up to {max_all} contacts; summed \
         big-big {seen_bb}, big-small {seen_bs}, small-small {seen_ss}, wall {wall_seen}; \
         {} list builds, KE/KE0 {:.3}, {:?}",
        w.stats().list_builds,
        w.energy().kinetic() / k0,
        start.elapsed()
    );
    // The check must exercise the mixed pairs (and the lists must have been rebuilt).
    assert!(seen_bs > 0 && seen_ss > 0, "no mixed contacts to check");
    assert!(wall_seen > 0);
    assert!(w.stats().list_builds > 3);
}

fn two(dt: f64, a: ParticleSpec, b: ParticleSpec, half: f64) -> World {
    let mut c = cfg(dt, a.radius.max(b.radius), half, 4);
    c.contact = ContactModel::default();
    let mut w = World::new(c).unwrap();
    w.add_material(material()).unwrap();
    w.add_particle(a).unwrap();
    w.add_particle(b).unwrap();
    w
}

#[test]
fn coincident_centres_separate_along_z_finite_and_with_momentum() {
    const R: f64 = 1e-3;
    for (ra, rb) in [(R, R), (R, 0.05 * R)] {
        let a = ParticleSpec::at(V3::new(0.0, 0.0, 0.0), ra, 0);
        let b = ParticleSpec::at(V3::new(0.0, 0.0, 0.0), rb, 0);
        let dt = largest_accepted(&two(1.0, a, b, 0.1));
        let mut w = two(dt, a, b, 0.1);
        assert_eq!(w.contact_count(), 0, "before the first step no list exists");
        w.step().unwrap();
        assert_finite(&w);
        assert_eq!(w.contact_count(), 1);
        let p0 = momentum(&w);
        // The core takes n = +z for zero distance: both move along z only, in opposite senses.
        for i in 0..2 {
            let v = w.velocities()[i];
            assert!(v.x == 0.0 && v.y == 0.0 && v.z != 0.0, "velocity {v:?}");
        }
        assert!(w.velocities()[0].z * w.velocities()[1].z < 0.0);
        let mut steps = 1;
        while w.contact_count() > 0 {
            w.step().unwrap();
            assert_finite(&w);
            steps += 1;
            assert!(steps < 100_000);
        }
        let p1 = momentum(&w);
        let scale = w.masses()[0] * w.velocities()[0].norm();
        println!(
            "coincident R {ra:e}/{rb:e}: separated after {steps} steps, speeds {:.3e} {:.3e} m/s, \
             |P| {:.1e} of m|v|",
            w.velocities()[0].norm(),
            w.velocities()[1].norm(),
            (p1 - p0).norm() / scale
        );
        assert!(
            (p1 - p0).norm() <= 1e-14 * scale,
            "momentum {p0:?} -> {p1:?}"
        );
        assert_eq!(p1.x, 0.0);
        assert_eq!(p1.y, 0.0);
    }
}

#[test]
fn exactly_touching_spheres_exert_no_force() {
    const R: f64 = 1e-3;
    // Distances exactly representable: centres at ±R along each axis in turn.
    for axis in [V3::X, V3::Y, V3::Z] {
        let a = ParticleSpec::at(axis * (-R), R, 0);
        let b = ParticleSpec::at(axis * R, R, 0);
        let dt = largest_accepted(&two(1.0, a, b, 0.01));
        let mut w = two(dt, a, b, 0.01);
        w.run(100).unwrap();
        assert_eq!(w.contact_count(), 0);
        assert_eq!(w.positions()[0], axis * (-R));
        assert_eq!(w.positions()[1], axis * R);
        assert_eq!(w.velocities()[0], V3::ZERO);
        assert_eq!(w.forces()[0], V3::ZERO);
        // The slightest approach makes them interact, symmetrically.
        let v = 1e-3;
        let mut w = two(
            dt,
            ParticleSpec {
                velocity: axis * v,
                ..a
            },
            ParticleSpec {
                velocity: axis * (-v),
                ..b
            },
            0.01,
        );
        w.step().unwrap();
        assert_eq!(w.contact_count(), 1);
        assert_eq!(w.forces()[0], -w.forces()[1]);
        assert!(w.forces()[0].dot(axis) < 0.0);
        assert_finite(&w);
    }
}

#[test]
fn centre_exactly_on_a_wall_is_pushed_out_along_the_normal() {
    const R: f64 = 1e-3;
    let shapes = [
        WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
        WallShape::Rect {
            center: V3::ZERO,
            normal: V3::Z,
            u: V3::X,
            half_u: 0.01,
            half_v: 0.01,
        },
        WallShape::Disk {
            center: V3::ZERO,
            normal: V3::Z,
            radius: 0.01,
        },
    ];
    for shape in shapes {
        let build = |dt: f64, z: f64| {
            let mut c = cfg(dt, R, 0.05, 4);
            c.contact = ContactModel::default();
            let mut w = World::new(c).unwrap();
            w.add_material(material()).unwrap();
            let rigid = w.add_material(Material::rigid()).unwrap();
            w.add_wall(Wall {
                shape,
                material: rigid,
                motion: WallMotion::default(),
            })
            .unwrap();
            w.add_particle(ParticleSpec::at(V3::new(0.0, 0.0, z), R, 0))
                .unwrap();
            w
        };
        let dt = largest_accepted(&build(1.0, 0.0));
        // Exactly touching: no force, nothing moves.
        let mut w = build(dt, R);
        w.run(50).unwrap();
        assert_eq!(w.wall_contact_count(), 0);
        assert_eq!(w.positions()[0], V3::new(0.0, 0.0, R));
        // Centre on the surface: overlap R, pushed along +z (the side the fallback normal
        // points to), nothing sideways, finite.
        let mut w = build(dt, 0.0);
        w.step().unwrap();
        assert_finite(&w);
        assert_eq!(w.wall_contact_count(), 1);
        let v = w.velocities()[0];
        assert!(v.z > 0.0 && v.x == 0.0 && v.y == 0.0, "{shape:?}: {v:?}");
        let mut steps = 1;
        while w.wall_contact_count() > 0 {
            w.step().unwrap();
            assert_finite(&w);
            steps += 1;
            assert!(steps < 100_000);
        }
        assert!(w.positions()[0].z >= R);
        println!(
            "centre on {:?}: left the wall after {steps} steps at {:.3e} m/s",
            shape,
            w.velocities()[0].z
        );
    }
}

#[test]
fn zero_and_one_particle() {
    // No particles: steps, energy and counts are all zero, nothing fails.
    let mut c = cfg(1e-5, 1e-3, 0.1, 1);
    c.gravity = V3::new(0.0, 0.0, -9.81);
    let mut w = World::new(c).unwrap();
    w.add_material(material()).unwrap();
    w.run(1000).unwrap();
    assert_eq!(w.step_count(), 1000);
    assert_eq!(w.energy().total(), 0.0);
    assert_eq!(w.contact_count(), 0);
    assert_eq!(w.wall_contact_count(), 0);
    // One particle in free fall: velocity Verlet is exact for a constant force.
    let x0 = V3::new(0.01, -0.02, 0.05);
    let v0 = V3::new(0.3, 0.1, 1.0);
    w.add_particle(ParticleSpec {
        velocity: v0,
        ..ParticleSpec::at(x0, 1e-3, 0)
    })
    .unwrap();
    let e0 = w.energy().total();
    let t0 = w.time();
    let n = 5000;
    w.run(n).unwrap();
    let t = w.time() - t0;
    let g = V3::new(0.0, 0.0, -9.81);
    let x = x0 + v0 * t + g * (0.5 * t * t);
    let v = v0 + g * t;
    assert!(
        (w.positions()[0] - x).norm() < 1e-14,
        "{:?} vs {x:?}",
        w.positions()[0]
    );
    assert!(
        (w.velocities()[0] - v).norm() < 1e-13,
        "{:?} vs {v:?}",
        w.velocities()[0]
    );
    let e1 = w.energy().total();
    assert!(((e1 - e0) / e0).abs() < 1e-12, "energy {e0} -> {e1}");
    assert_eq!(w.contact_count(), 0);
}

#[test]
fn particles_on_the_domain_boundary() {
    const R: f64 = 1e-3;
    const H: f64 = 0.01;
    let build = |policy: ExitPolicy| {
        let mut c = cfg(1e-7, R, H, 16);
        c.on_exit = policy;
        c.contact = ContactModel::default();
        let mut w = World::new(c).unwrap();
        w.add_material(material()).unwrap();
        w
    };
    let mut w = build(ExitPolicy::Error);
    // Centres exactly on faces, edges and corners are inside (the box is closed). Pairs lie on a
    // face or along an edge, overlapping, so that they push each other along the boundary:
    // their positions normal to it stay exactly on it. The grid clamps the boundary cells.
    let specs = [
        V3::new(H, 0.0, 0.0),
        V3::new(H, 1.5 * R, 0.0),
        V3::new(-H, -H, 0.0),
        V3::new(-H, -H, 1.5 * R),
        V3::new(H, H, H),
        V3::new(-H, 0.0, -H),
    ];
    for x in specs {
        w.add_particle(ParticleSpec::at(x, R, 0)).unwrap();
    }
    // Just outside is refused, naming the particle.
    let out = V3::new(H * (1.0 + 1e-15), 0.0, 0.0);
    let e = w.add_particle(ParticleSpec::at(out, R, 0));
    assert!(matches!(e, Err(Error::OutOfDomain { id: 6, .. })), "{e:?}");
    w.step().unwrap();
    assert_eq!(w.contact_count(), 2, "the two boundary pairs");
    for _ in 0..2000 {
        w.step().unwrap();
        assert_finite(&w);
        assert_eq!(w.contact_count(), brute_pairs(&w, R).0);
    }
    let mut n_on = 0;
    for i in 0..w.len() {
        let x = w.positions()[i];
        let k = x.to_array().iter().filter(|c| c.abs() == H).count();
        assert!(k >= 1, "id {} left the boundary: {x:?}", w.ids()[i]);
        n_on += k;
    }
    assert_eq!(n_on, 1 + 1 + 2 + 2 + 3 + 2);
    // The two pairs have been pushed apart along the boundary.
    assert!(w.velocities().iter().filter(|v| v.norm() > 0.0).count() == 4);
    // A particle on the boundary moving outwards leaves at the next step: named, world poisoned.
    let mut w = build(ExitPolicy::Error);
    w.add_particle(ParticleSpec::at(V3::ZERO, R, 0)).unwrap();
    let id = w
        .add_particle(ParticleSpec {
            velocity: V3::new(0.0, 0.0, -1e-3),
            ..ParticleSpec::at(V3::new(0.0, H, -H), R, 0)
        })
        .unwrap();
    match w.step() {
        Err(Error::OutOfDomain {
            id: bad, position, ..
        }) => {
            assert_eq!(bad, id);
            assert!(position[2] < -H, "{position:?}");
        }
        other => panic!("expected OutOfDomain, got {other:?}"),
    }
    assert!(w.is_poisoned());
    // With an outlet, leaving particles are removed and counted, the rest carry on.
    let mut w = build(ExitPolicy::Remove);
    w.add_particle(ParticleSpec {
        velocity: V3::new(1.0, 0.0, 0.0),
        ..ParticleSpec::at(V3::new(H, 0.0, 0.0), R, 0)
    })
    .unwrap();
    w.add_particle(ParticleSpec::at(V3::new(-H, 0.0, 0.0), R, 0))
        .unwrap();
    w.run(10).unwrap();
    assert_eq!(w.removed_total(), 1);
    assert_eq!(w.removed_log()[0].id, 0);
    assert_eq!(w.len(), 1);
    assert_eq!(w.positions()[0], V3::new(-H, 0.0, 0.0));
}

#[test]
fn the_overlap_guard_refuses_degenerate_overlaps() {
    const R: f64 = 1e-3;
    let mut c = cfg(1e-7, R, 0.1, 2);
    c.timestep.max_overlap_fraction = TimestepCheck::default().max_overlap_fraction;
    let mut w = World::new(c).unwrap();
    w.add_material(material()).unwrap();
    let a = w.add_particle(ParticleSpec::at(V3::ZERO, R, 0)).unwrap();
    let b = w.add_particle(ParticleSpec::at(V3::ZERO, R, 0)).unwrap();
    match w.step() {
        Err(e @ Error::ExcessiveOverlap { .. }) => {
            let Error::ExcessiveOverlap {
                id, other, overlap, ..
            } = e.clone()
            else {
                unreachable!()
            };
            assert_eq!((id.min(other.unwrap()), id.max(other.unwrap())), (a, b));
            assert!((overlap - 2.0 * R).abs() < 1e-15);
            let s = e.to_string();
            assert!(
                s.contains(&format!("id {a}")) && s.contains(&format!("id {b}")),
                "{s}"
            );
        }
        other => panic!("expected ExcessiveOverlap, got {other:?}"),
    }
}
