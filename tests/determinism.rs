//! Determinism: the same scene gives the same bits run to run and for 1, 2 and 4 rayon threads;
//! golden state hashes of small scenes (the regression goldens).
//!
//! When may a golden be re-minted? Only in a commit that changes the engine's arithmetic on
//! purpose (a model fix, a different summation order, a new state field in the hash), with the
//! reason in the commit message. A golden that moves without such a reason is a bug.
mod common;
use tsubu_core::insert::{fill_random, FractionBasis, InitialVelocity, Region, SizeDistribution};
use tsubu_core::*;

/// A box with six walls, 2 sizes by mass, friction, EPSD rolling, a moving lid.
fn scene(rolling: Rolling, n: u32) -> World {
    let half = 0.02;
    let mut cfg = WorldConfig::new(
        1e-5,
        V3::new(-half, -half, -half),
        V3::new(half, half, 3.0 * half),
        1.5e-3,
        n,
    );
    cfg.contact = ContactModel {
        rolling,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: 0.6,
        friction: 0.5,
        rolling_friction: 0.1,
        rolling_damping: 0.3,
        cohesion: 0.0,
    };
    cfg.skin = 0.4e-3;
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let steel = w.add_material(Material::new(2e8, 0.3, 7800.0)).unwrap();
    w.set_pair(
        m,
        steel,
        PairProps {
            restitution: 0.5,
            friction: 0.3,
            ..cfg.default_pair
        },
    )
    .unwrap();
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
    w.add_wall(Wall {
        // A tube above the fill region, lowered into the falling particles.
        shape: WallShape::Cylinder {
            base: V3::new(0.0, 0.0, 2.55 * half),
            axis: V3::Z,
            radius: 0.9 * half,
            length: 0.4 * half,
        },
        material: steel,
        motion: WallMotion {
            velocity: V3::new(0.0, 0.0, -0.05),
            start: 0.0,
            end: 1.0,
        },
    })
    .unwrap();
    let dist = SizeDistribution {
        sizes: vec![(1.5e-3, 0.5), (1.0e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, 2.5 * half),
        },
        n,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::new(0.0, 0.0, -0.5),
            jitter: V3::new(0.2, 0.2, 0.2),
        },
        42,
        1000,
    )
    .unwrap();
    w
}

fn run(rolling: Rolling, n: u32, steps: u64) -> u64 {
    let mut w = scene(rolling, n);
    w.run(steps).unwrap();
    w.state_hash()
}

#[test]
fn same_bits_twice() {
    let a = run(Rolling::ElasticPlastic, 400, 400);
    let b = run(Rolling::ElasticPlastic, 400, 400);
    assert_eq!(a, b);
}

#[test]
fn state_hash_changes_with_the_state() {
    let mut w = scene(Rolling::None, 100);
    let h0 = w.state_hash();
    w.step().unwrap();
    assert_ne!(h0, w.state_hash());
}

/// `World::run` fuses each step's last pass with the next step's first (for spheres and walls):
/// the same bits as single steps, through list rebuilds, wall contacts and a moving wall.
#[test]
fn run_gives_the_bits_of_single_steps() {
    let mut a = scene(Rolling::ElasticPlastic, 3000);
    let mut b = a.clone();
    a.run(400).unwrap();
    for _ in 0..400 {
        b.step().unwrap();
    }
    assert!(a.stats().list_builds > 1, "no rebuild inside the run");
    assert!(a.wall_contact_count() > 0, "no wall contact");
    assert_eq!(a.state_hash(), b.state_hash());
    assert_eq!(a.positions(), b.positions());
}

/// A burst: a ball of spheres flying apart, out of a small open domain (no walls).
fn burst(on_exit: ExitPolicy) -> World {
    let half = 0.01;
    let mut cfg = WorldConfig::new(
        5e-6,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        1.0e-3,
        1500,
    );
    cfg.gravity = V3::ZERO;
    cfg.on_exit = on_exit;
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let dist = SizeDistribution {
        sizes: vec![(1.0e-3, 0.5), (0.7e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-0.8 * half, -0.8 * half, -0.8 * half),
            hi: V3::new(0.8 * half, 0.8 * half, 0.8 * half),
        },
        300,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(0.5, 0.5, 0.5),
        },
        3,
        1000,
    )
    .unwrap();
    for i in 0..w.len() {
        let x = w.positions()[i];
        w.set_velocity(i, w.velocities()[i] + x * 150.0, V3::ZERO)
            .unwrap();
    }
    w
}

/// The fused `run` removes at outlets exactly as single steps do, and fails on a particle
/// leaving the domain at the same step, with the same error and the same state.
#[test]
fn run_gives_the_removals_and_errors_of_single_steps() {
    let mut a = burst(ExitPolicy::Remove);
    let mut b = a.clone();
    a.run(600).unwrap();
    for _ in 0..600 {
        b.step().unwrap();
    }
    assert!(a.removed_total() > 30, "removed {}", a.removed_total());
    assert_eq!(a.removed_total(), b.removed_total());
    assert_eq!(a.removed_log(), b.removed_log());
    assert_eq!(a.state_hash(), b.state_hash());

    let mut a = burst(ExitPolicy::Error);
    let mut b = a.clone();
    let ea = a.run(600).unwrap_err();
    let eb = loop {
        if let Err(e) = b.step() {
            break e;
        }
    };
    assert!(matches!(ea, Error::OutOfDomain { .. }), "{ea:?}");
    assert_eq!(ea, eb);
    assert_eq!(a.step_count(), b.step_count());
    assert!(a.step_count() > 10 && a.step_count() < 600);
    assert_eq!(a.state_hash(), b.state_hash());
}

#[cfg(feature = "rayon")]
#[test]
fn same_bits_for_1_2_4_threads() {
    // Enough particles for several parallel blocks (`par::PARTICLE_CHUNK` = 1024 particles).
    let n = 3000;
    let mut hashes = vec![];
    for t in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap();
        hashes.push(pool.install(|| run(Rolling::ElasticPlastic, n, 300)));
    }
    assert_eq!(hashes[0], hashes[1], "1 vs 2 threads");
    assert_eq!(hashes[0], hashes[2], "1 vs 4 threads");
}

/// Golden hashes (see the module docs for when a re-mint is allowed).
#[test]
fn golden_hashes() {
    let cases = [
        (
            "no rolling, 200 spheres, 500 steps",
            run(Rolling::None, 200, 500),
            GOLDEN_NONE,
        ),
        (
            "constant torque, 200 spheres, 500 steps",
            run(Rolling::ConstantTorque, 200, 500),
            GOLDEN_CDT,
        ),
        (
            "elastic-plastic, 200 spheres, 500 steps",
            run(Rolling::ElasticPlastic, 200, 500),
            GOLDEN_EPSD,
        ),
    ];
    let mut bad = vec![];
    for (name, got, want) in cases {
        if got != want {
            bad.push(format!("{name}: got {got:#018x}, golden {want:#018x}"));
        }
    }
    assert!(bad.is_empty(), "golden hashes moved:\n{}", bad.join("\n"));
}

const GOLDEN_NONE: u64 = 0x69e634f1d22b3c27;
const GOLDEN_CDT: u64 = 0x553e37b86682674c;
const GOLDEN_EPSD: u64 = 0xad5e7cf1ae3e084a;
