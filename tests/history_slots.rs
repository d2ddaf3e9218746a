//! Pair history only for the pairs that have a slot (core/src/hist.rs): the bits are those of
//! the engine that kept history for every listed pair, also where blocks outgrow their history
//! regions and resume, for any thread count; a checkpoint taken mid-run (which holds every
//! pair's history) resumes with the same bits.
mod common;
use tsubu::checkpoint;
use tsubu_core::*;

/// The falling box of `tests/common` (3000 spheres, 400 steps) and the burst through an
/// outlet: state hashes minted with commit `cb5cec3`, the last engine that kept history for
/// every listed pair.
const GOLDEN: [(Rolling, u64); 3] = [
    (Rolling::None, 0x523f7c207d4a2245),
    (Rolling::ElasticPlastic, 0xc4074c9f342df73b),
    (Rolling::ConstantTorque, 0x54f772caaf2acbd6),
];
const GOLDEN_BURST: u64 = 0xd6d15270055c6d22;

#[test]
fn bits_of_full_history_through_repacks_for_1_2_4_threads() {
    let mut repacks = 0;
    for (rolling, golden) in GOLDEN {
        let (hash, rp) = common::same_for_any_thread_count(|| {
            let mut w = common::falling_box(rolling, 3000, 3000);
            w.run(400).unwrap();
            (w.state_hash(), w.history_repacks())
        });
        assert_eq!(hash, golden, "{rolling:?}: got {hash:#018x}");
        repacks += rp;
    }
    // The regions were outgrown (contacts forming between rebuilds), so the stop-and-resume
    // path is what the goldens check.
    assert!(repacks > 0, "no block outgrew its history region");

    let hash = common::same_for_any_thread_count(|| {
        let mut w = common::burst(ExitPolicy::Remove, 1500);
        w.run(600).unwrap();
        assert!(w.removed_total() > 30);
        w.state_hash()
    });
    assert_eq!(hash, GOLDEN_BURST, "burst: got {hash:#018x}");
}

/// A checkpoint holds the expanded history; the restored world lays it out anew (a slot for each
/// non-zero history, fresh slack), and continues with the bits of the world that never stopped.
#[test]
fn checkpoint_mid_run_continues_bit_for_bit() {
    let mut straight = common::falling_box(Rolling::ElasticPlastic, 3000, 3000);
    straight.run(400).unwrap();

    let mut mid = common::falling_box(Rolling::ElasticPlastic, 3000, 3000);
    mid.run(170).unwrap();
    assert!(
        mid.contact_count() > 100,
        "{} contacts",
        mid.contact_count()
    );
    let text = checkpoint::to_string(&mid).unwrap();
    let mut restored = checkpoint::from_str(&text).unwrap();
    assert_eq!(restored.state_hash(), mid.state_hash());
    assert_eq!(restored.energy().elastic, mid.energy().elastic);
    restored.run(230).unwrap();
    assert_eq!(restored.state_hash(), straight.state_hash());
    assert_eq!(restored.state_hash(), GOLDEN[1].1);
}
