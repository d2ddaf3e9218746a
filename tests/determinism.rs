//! Determinism: the same scene gives the same bits run to run and for 1, 2 and 4 rayon threads;
//! golden state hashes of small scenes (the regression goldens).
//!
//! When may a golden be re-minted? Only in a commit that changes the engine's arithmetic on
//! purpose (a model fix, a different summation order, a new state field in the hash), with the
//! reason in the commit message. A golden that moves without such a reason is a bug.
mod common;
use tsubu_core::*;

/// The box of `tests/common` (`common::falling_box`), its capacity the particles asked for.
fn scene(rolling: Rolling, n: u32) -> World {
    common::falling_box(rolling, n, n)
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

/// The fused `run` removes at outlets exactly as single steps do, and fails on a particle
/// leaving the domain at the same step, with the same error and the same state.
#[test]
fn run_gives_the_removals_and_errors_of_single_steps() {
    let mut a = common::burst(ExitPolicy::Remove, 1500);
    let mut b = a.clone();
    a.run(600).unwrap();
    for _ in 0..600 {
        b.step().unwrap();
    }
    assert!(a.removed_total() > 30, "removed {}", a.removed_total());
    assert_eq!(a.removed_total(), b.removed_total());
    assert_eq!(a.removed_log(), b.removed_log());
    assert_eq!(a.state_hash(), b.state_hash());

    let mut a = common::burst(ExitPolicy::Error, 1500);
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
