//! Fixed capacity: stepping never allocates. A counting global allocator watches the steps of
//! worlds that rebuild their lists many times (particles falling into a box with a moving
//! wall, 1 and 2 threads; a burst through an open outlet, which removes particles), and of a
//! clone (which must keep the capacities of its original).
mod common;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use tsubu_core::*;

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; only a counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on as it is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made while `f` runs, by any thread (this file holds one test, so nothing else
/// of the test process allocates meanwhile).
fn allocations_in<T>(f: impl FnOnce() -> T) -> (u64, T) {
    let a0 = ALLOCS.load(Ordering::SeqCst);
    let r = f();
    (ALLOCS.load(Ordering::SeqCst) - a0, r)
}

/// The falling box of `tests/common` (a tube lowered into the spheres); with `full`, the
/// particle capacity is the number placed (the buffers at their limits).
fn falling(n: u32, full: bool) -> World {
    let w = common::falling_box(Rolling::ElasticPlastic, n, n);
    if full {
        common::falling_box(Rolling::ElasticPlastic, n, w.len() as u32)
    } else {
        w
    }
}

/// The burst of `tests/common` through an outlet, with the particle capacity the number placed.
fn burst() -> World {
    let w = common::burst(ExitPolicy::Remove, 1500);
    common::burst(ExitPolicy::Remove, w.len() as u32)
}

/// Thread pools made, and warmed, before anything is counted: a rayon worker allocates when it
/// starts and when it exits, on its own thread and at its own time, so the pools of the test
/// live until the last count is taken.
struct Pools {
    #[cfg(feature = "rayon")]
    pools: Vec<rayon::ThreadPool>,
}

impl Pools {
    fn new() -> Pools {
        #[cfg(feature = "rayon")]
        {
            let pools: Vec<rayon::ThreadPool> = [1, 2]
                .iter()
                .map(|&t| {
                    let p = rayon::ThreadPoolBuilder::new()
                        .num_threads(t)
                        .build()
                        .unwrap();
                    // Every worker started; their deques and epochs used once.
                    p.broadcast(|_| ());
                    p.install(|| {
                        let mut w = falling(300, false);
                        w.run(50).unwrap();
                    });
                    p
                })
                .collect();
            Pools { pools }
        }
        #[cfg(not(feature = "rayon"))]
        Pools {}
    }

    /// `f` on the pool of `threads` threads (1 or 2; without rayon: on this thread).
    fn with<T: Send>(&self, threads: usize, f: impl FnOnce() -> T + Send) -> T {
        #[cfg(feature = "rayon")]
        {
            self.pools[threads - 1].install(f)
        }
        #[cfg(not(feature = "rayon"))]
        {
            let _ = threads;
            f()
        }
    }
}

/// Step `w` from its first step on (which builds the lists) with `threads` threads, in a `run`
/// call and single steps; returns the allocations and the rebuilds. The world's reserved
/// memory must not change either.
fn step_counting(pools: &Pools, w: &mut World, threads: usize, steps: u64) -> (u64, u64) {
    let reserved = w.memory_bytes().0;
    let b0 = w.stats().list_builds;
    let (allocs, ()) = pools.with(threads, || {
        allocations_in(|| {
            w.run(steps).unwrap();
            for _ in 0..20 {
                w.step().unwrap();
            }
        })
    });
    assert_eq!(w.memory_bytes().0, reserved, "reserved memory changed");
    (allocs, w.stats().list_builds - b0)
}

// The cases share the global counter, so they run in one test, one after the other.
#[test]
fn stepping_never_allocates() {
    let pools = Pools::new();
    for threads in [1, 2] {
        let mut w = falling(2000, true);
        let (allocs, builds) = step_counting(&pools, &mut w, threads, 600);
        assert!(builds >= 10, "only {builds} rebuilds");
        assert!(w.wall_contact_count() > 0);
        assert_eq!(
            allocs, 0,
            "{threads} threads: {allocs} allocations in 620 steps"
        );
    }

    let mut w = burst();
    let n0 = w.len();
    let (allocs, builds) = step_counting(&pools, &mut w, 1, 500);
    assert!(w.removed_total() > 30, "removed {}", w.removed_total());
    assert!(w.len() < n0 && builds >= 5);
    assert_eq!(allocs, 0, "burst: {allocs} allocations in 520 steps");

    // A clone reserves what its original reserved.
    let original = falling(2000, true);
    let mut c = original.clone();
    assert_eq!(c.memory_bytes(), original.memory_bytes());
    let (allocs, builds) = step_counting(&pools, &mut c, 1, 600);
    assert!(builds >= 10);
    assert_eq!(allocs, 0, "clone: {allocs} allocations in 620 steps");
    drop(pools);
}
