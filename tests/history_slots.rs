//! Pair history only for the pairs that have a slot (core/src/hist.rs): the bits are those of
//! the engine that kept history for every listed pair, also where blocks outgrow their history
//! regions and resume, for any thread count; a checkpoint taken mid-run (which holds every
//! pair's history) resumes with the same bits; `after_restore` on a live world changes
//! nothing; writing a checkpoint does not copy the reserved buffers.
mod common;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use tsubu::checkpoint;
use tsubu_core::*;

/// The system allocator, recording the largest single request while `WATCH` is set.
struct Largest;
static WATCH: AtomicBool = AtomicBool::new(false);
static LARGEST: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if WATCH.load(Ordering::Relaxed) {
            LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if WATCH.load(Ordering::Relaxed) {
            LARGEST.fetch_max(new, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, new) }
    }
}
#[global_allocator]
static ALLOC: Largest = Largest;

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

/// A live world is already laid out: `after_restore` (public) validates it and changes nothing.
#[test]
fn after_restore_on_a_live_world_changes_nothing() {
    let mut w = common::falling_box(Rolling::ElasticPlastic, 3000, 3000);
    w.run(400).unwrap();
    assert!(w.history_repacks() > 0 || w.contact_count() > 100);
    let mut twin = w.clone();
    let (h, e) = (w.state_hash(), w.energy().elastic);
    w.after_restore().unwrap();
    assert_eq!(w.state_hash(), h);
    assert_eq!(w.energy().elastic, e);
    w.after_restore().unwrap();
    w.run(50).unwrap();
    twin.run(50).unwrap();
    assert_eq!(w.state_hash(), twin.state_hash());
}

/// The checkpoint text is written from the lists as they are: no copy of their buffers, which
/// are reserved for the capacity (here 4 million pairs, 192 MB of history).
#[test]
fn writing_a_checkpoint_copies_no_reserved_buffer() {
    let mut w = common::falling_box(Rolling::ElasticPlastic, 2000, 500_000);
    w.run(100).unwrap();
    assert!(w.memory_bytes().0 > 500_000_000);
    WATCH.store(true, Ordering::SeqCst);
    let text = checkpoint::to_string(&w).unwrap();
    WATCH.store(false, Ordering::SeqCst);
    let largest = LARGEST.load(Ordering::SeqCst);
    assert!(
        largest < 16 * text.len().max(1 << 20),
        "largest allocation {largest} B for a checkpoint of {} B",
        text.len()
    );
    let mut back = checkpoint::from_str(&text).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
    back.run(10).unwrap();
    w.run(10).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
}

/// A restored world gives a slot to every pair in contact, as a pass leaves them: without
/// tangential history (all histories zero) its first step finds no contact new and repacks
/// nothing.
#[test]
fn a_restored_world_without_history_does_not_repack() {
    let model = ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    let mut w = common::falling_box_with(model, 3000, 3000);
    w.run(300).unwrap();
    assert!(w.contact_count() > 100, "{} contacts", w.contact_count());
    let mut back = checkpoint::from_str(&checkpoint::to_string(&w).unwrap()).unwrap();
    back.run(1).unwrap();
    w.run(1).unwrap();
    assert_eq!(back.history_repacks(), 0);
    assert_eq!(back.state_hash(), w.state_hash());
}
