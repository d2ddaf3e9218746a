//! Neighbour search: the Verlet lists find every contact (checked against brute force on a
//! polydisperse bed) and contact history survives list rebuilds.
mod common;
use common::*;
use tsubu_core::insert::{fill_random, FractionBasis, InitialVelocity, Region, SizeDistribution};
use tsubu_core::*;

fn brute_force_contacts(w: &World) -> u64 {
    let p = w.positions();
    let r = w.radii();
    let mut c = 0;
    for i in 0..w.len() {
        for j in i + 1..w.len() {
            let s = r[i] + r[j];
            if (p[j] - p[i]).norm2() < s * s {
                c += 1;
            }
        }
    }
    c
}

#[test]
fn lists_find_every_contact_in_a_polydisperse_pour() {
    let half = 0.006;
    let rmax = 2.5e-3;
    let mut cfg = WorldConfig::new(
        5e-6,
        V3::new(-half, -half, -half),
        V3::new(half, half, 8.0 * half),
        rmax,
        2000,
    );
    cfg.skin = 0.2e-3;
    cfg.default_pair = pair(0.5, 0.5);
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
    add_box_walls(&mut w, half, m, false);
    // Size ratio 1:5, equal mass fractions.
    let dist = SizeDistribution {
        sizes: vec![(rmax, 0.5), (0.5e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, 7.0 * half),
        },
        1000,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::new(0.0, 0.0, -0.3),
            jitter: V3::new(0.3, 0.3, 0.3),
        },
        7,
        10_000,
    )
    .unwrap();
    let mut checked = 0;
    let mut max_contacts = 0;
    for _ in 0..6 {
        w.run(6_000).unwrap();
        let a = w.contact_count();
        assert_eq!(a, brute_force_contacts(&w), "at step {}", w.step_count());
        max_contacts = max_contacts.max(a);
        checked += 1;
    }
    assert_eq!(checked, 6);
    assert!(
        max_contacts > 500,
        "the bed must be dense enough to test: {max_contacts} contacts"
    );
    assert!(w.stats().list_builds > 20);
}

/// A sphere held on a 10° slope by static friction and elastic-plastic rolling resistance. A
/// second particle oscillating far away forces a list rebuild every few steps: if history were
/// lost at a rebuild the springs would restart from zero and the held sphere would creep.
#[test]
fn history_survives_rebuilds() {
    let run = |oscillate: bool| -> (V3, u64) {
        let th = 10f64.to_radians();
        let r = 2e-3;
        let mut cfg = WorldConfig::new(
            2e-6,
            V3::new(-0.05, -0.05, -0.05),
            V3::new(0.05, 0.05, 0.05),
            r,
            4,
        );
        cfg.gravity = V3::new(9.81 * th.sin(), 0.0, -9.81 * th.cos());
        cfg.contact = ContactModel {
            rolling: Rolling::ElasticPlastic,
            ..ContactModel::default()
        };
        cfg.default_pair = PairProps {
            restitution: 0.3,
            friction: 1.0,
            rolling_friction: 0.3,
            rolling_damping: 0.3,
            cohesion: 0.0,
        };
        cfg.skin = 0.1e-3;
        let mut w = World::new(cfg).unwrap();
        let m = w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
        w.add_wall(Wall {
            shape: WallShape::Plane {
                point: V3::ZERO,
                normal: V3::Z,
            },
            material: m,
            motion: WallMotion::default(),
        })
        .unwrap();
        let held = w
            .add_particle(ParticleSpec::at(V3::new(0.0, 0.0, r - 1e-6), r, m))
            .unwrap();
        let osc = w
            .add_particle(ParticleSpec::at(V3::new(0.0, 0.03, 0.03), r, m))
            .unwrap();
        w.run(50_000).unwrap(); // settle
        let x0 = w.positions()[w.index_of(held).unwrap()];
        let builds0 = w.stats().list_builds;
        for s in 0..100_000u64 {
            let i = w.index_of(osc).unwrap();
            let mass = w.masses()[i];
            let g = w.config().gravity;
            w.set_external(i, g * (-mass), V3::ZERO).unwrap();
            let v = if oscillate {
                0.2 * (s as f64 * 2e-6 * 200.0).cos()
            } else {
                0.0
            };
            w.set_velocity(i, V3::new(v, 0.0, 0.0), V3::ZERO).unwrap();
            w.step().unwrap();
        }
        let x1 = w.positions()[w.index_of(held).unwrap()];
        (x1 - x0, w.stats().list_builds - builds0)
    };
    let (d_quiet, b_quiet) = run(false);
    let (d_busy, b_busy) = run(true);
    assert!(b_quiet <= 1, "quiet run rebuilt {b_quiet} times");
    assert!(b_busy > 300, "busy run rebuilt only {b_busy} times");
    assert!(
        d_quiet.norm() < 1e-8,
        "held sphere moved {d_quiet:?} without rebuilds"
    );
    assert!(
        (d_busy - d_quiet).norm() < 1e-9,
        "rebuilds changed the held sphere: {d_busy:?} vs {d_quiet:?}"
    );
}
