//! Chunked loops that run in parallel with the `rayon` feature and sequentially without it.
//!
//! Work is always split into chunks of a size fixed by the caller (never by the thread count),
//! every chunk writes only its own slice, and reductions use exact, order-independent operations
//! (max / min). The result is therefore bit-identical for any number of threads, and identical to
//! the sequential build.
//!
//! With `rayon`, call [`crate::World::step`] from inside the pool (`pool.install(|| ...)` around
//! the whole stepping loop): from a thread outside the pool every parallel stage pays a hand-off
//! to the pool and a wait.

/// Particles per chunk in per-particle passes, and per block of the sphere pair pass (whose
/// pairs with partners in other blocks go through spill slots). 1024 since session 8: against
/// 512, a quarter instead of 43 % of the list pairs spill in the 10 000 bed, and still ten
/// blocks to share between threads there.
pub const PARTICLE_CHUNK: usize = 1024;
/// Superquadric list entries per chunk (a narrow-phase solve costs about as much as a few
/// hundred sphere pairs, so smaller chunks already amortise the fork-join).
pub const SQ_CHUNK: usize = 64;

/// Whether the current context has a single worker (or no `rayon`): the chunked loops then run
/// as plain loops over the same chunks, without the fork-join machinery. The result is the same
/// either way (chunks and reductions do not depend on the thread count).
#[inline]
pub fn sequential() -> bool {
    #[cfg(feature = "rayon")]
    {
        rayon::current_num_threads() <= 1
    }
    #[cfg(not(feature = "rayon"))]
    {
        true
    }
}

/// Run `f(chunk, part)` over the chunks `0..n_chunks` of a state `s` that `split(part, mid)`
/// cuts at a chunk boundary (`mid` is an absolute chunk index inside the part), and reduce the
/// results with `op` (exactly associative and commutative). With several workers the chunk range
/// is halved recursively with `rayon::join`, so the left half of every split stays on the
/// calling worker; chunk boundaries are the caller's and never depend on the thread count.
/// Unlike the `chunksN` helpers the parts may have different sizes (e.g. the contact rows of a
/// fixed range of particles).
pub fn split_reduce<S, R, Sp, F, O>(
    n_chunks: usize,
    s: S,
    identity: R,
    split: &Sp,
    f: &F,
    op: &O,
) -> R
where
    S: Send,
    R: Send + Copy,
    Sp: Fn(S, usize) -> (S, S) + Sync,
    F: Fn(usize, S) -> R + Sync,
    O: Fn(R, R) -> R + Sync,
{
    if n_chunks == 0 {
        return identity;
    }
    if sequential() {
        let mut acc = identity;
        let mut rest = s;
        for c in 0..n_chunks - 1 {
            let (a, b) = split(rest, c + 1);
            acc = op(acc, f(c, a));
            rest = b;
        }
        return op(acc, f(n_chunks - 1, rest));
    }
    split_rec(0, n_chunks, s, split, f, op)
}

fn split_rec<S, R, Sp, F, O>(c0: usize, c1: usize, s: S, split: &Sp, f: &F, op: &O) -> R
where
    S: Send,
    R: Send + Copy,
    Sp: Fn(S, usize) -> (S, S) + Sync,
    F: Fn(usize, S) -> R + Sync,
    O: Fn(R, R) -> R + Sync,
{
    if c1 - c0 == 1 {
        return f(c0, s);
    }
    let mid = c0 + (c1 - c0) / 2;
    let (a, b) = split(s, mid);
    #[cfg(feature = "rayon")]
    let (ra, rb) = rayon::join(
        || split_rec(c0, mid, a, split, f, op),
        || split_rec(mid, c1, b, split, f, op),
    );
    #[cfg(not(feature = "rayon"))]
    let (ra, rb) = (
        split_rec(c0, mid, a, split, f, op),
        split_rec(mid, c1, b, split, f, op),
    );
    op(ra, rb)
}

/// Run `f(chunk_index, a_chunk, b_chunk)` over chunks of `a` (size `ca`) and `b` (size `cb`).
/// `a` and `b` must have the same number of chunks.
pub fn chunks2<A, B, F>(a: &mut [A], ca: usize, b: &mut [B], cb: usize, f: F)
where
    A: Send,
    B: Send,
    F: Fn(usize, &mut [A], &mut [B]) + Sync + Send,
{
    #[cfg(feature = "rayon")]
    if !sequential() {
        use rayon::prelude::*;
        a.par_chunks_mut(ca)
            .zip(b.par_chunks_mut(cb))
            .enumerate()
            .for_each(|(i, (x, y))| f(i, x, y));
        return;
    }
    {
        for (i, (x, y)) in a.chunks_mut(ca).zip(b.chunks_mut(cb)).enumerate() {
            f(i, x, y);
        }
    }
}

/// As [`chunks2`], reducing the per-chunk results with `op` (exactly associative and
/// commutative, as in [`chunks3_reduce`]).
#[allow(clippy::too_many_arguments)]
pub fn chunks2_reduce<A, B, R, F, O>(
    a: &mut [A],
    ca: usize,
    b: &mut [B],
    cb: usize,
    identity: R,
    f: F,
    op: O,
) -> R
where
    A: Send,
    B: Send,
    R: Send + Sync + Copy,
    F: Fn(usize, &mut [A], &mut [B]) -> R + Sync + Send,
    O: Fn(R, R) -> R + Sync + Send,
{
    #[cfg(feature = "rayon")]
    if !sequential() {
        use rayon::prelude::*;
        return a
            .par_chunks_mut(ca)
            .zip(b.par_chunks_mut(cb))
            .enumerate()
            .map(|(i, (x, y))| f(i, x, y))
            .reduce(|| identity, &op);
    }
    {
        let mut acc = identity;
        for (i, (x, y)) in a.chunks_mut(ca).zip(b.chunks_mut(cb)).enumerate() {
            acc = op(acc, f(i, x, y));
        }
        acc
    }
}

/// Run `f(chunk_index, a, b, c)` over equal chunks of three arrays and reduce the per-chunk
/// results with `op`, which must be exactly associative and commutative (max, min, integer
/// addition) so the result does not depend on scheduling.
pub fn chunks3_reduce<A, B, C, R, F, O>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    chunk: usize,
    identity: R,
    f: F,
    op: O,
) -> R
where
    A: Send,
    B: Send,
    C: Send,
    R: Send + Sync + Copy,
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) -> R + Sync + Send,
    O: Fn(R, R) -> R + Sync + Send,
{
    #[cfg(feature = "rayon")]
    if !sequential() {
        use rayon::prelude::*;
        return a
            .par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .enumerate()
            .map(|(i, ((x, y), z))| f(i, x, y, z))
            .reduce(|| identity, &op);
    }
    {
        let mut acc = identity;
        for (i, ((x, y), z)) in a
            .chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .zip(c.chunks_mut(chunk))
            .enumerate()
        {
            acc = op(acc, f(i, x, y, z));
        }
        acc
    }
}

/// Run `f` (a stepping loop) with the pool's other workers kept busy looking for work until it
/// returns, so that they do not go to sleep between the parallel stages of consecutive steps.
///
/// A rayon worker that finds no work for a few microseconds parks its thread; on a virtual
/// machine waking it again costs 100–200 µs (benches/RESULTS.md, session 10), which is as long
/// as a whole parallel stage of a 10 000-particle step. Here each other worker runs one
/// spinning job for the duration of `f`: it executes (steals) whatever work appears and yields
/// its core to the OS scheduler between polls, so it stays runnable but gives way to any other
/// thread that wants the core. Scheduling only: chunks, and so the results, are unchanged.
///
/// Outside a pool with more than one worker (or without `rayon`) this is just `f()`.
pub fn with_workers_awake<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "rayon")]
    {
        let n = rayon::current_num_threads();
        if let (Some(me), true) = (rayon::current_thread_index(), n > 1) {
            let sync = Spin {
                done: AtomicBool::new(false),
                taken: AtomicUsize::new(0),
                total: n - 1,
                caller: me,
            };
            return nest(n - 1, f, &sync);
        }
    }
    f()
}

#[cfg(feature = "rayon")]
use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// What the spinning jobs of one [`with_workers_awake`] share.
#[cfg(feature = "rayon")]
struct Spin {
    /// The loop has returned.
    done: AtomicBool,
    /// Spinning jobs taken off a deque so far (those that spin and those that return at once).
    taken: AtomicUsize,
    total: usize,
    /// The worker running the loop.
    caller: usize,
}

/// `f` on this worker after `k` spinning jobs were pushed onto its deque (nested `join`s: the
/// jobs live on the stack, nothing is allocated), where the idle workers steal them.
#[cfg(feature = "rayon")]
fn nest<R: Send>(k: usize, f: impl FnOnce() -> R + Send, sync: &Spin) -> R {
    if k == 0 {
        /// Sets `done` when dropped: also when `f` panics, so that the spinners stop and the
        /// `join`s above pass the panic on instead of waiting for them forever.
        struct Done<'a>(&'a AtomicBool);
        impl Drop for Done<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let _done = Done(&sync.done);
        return f();
    }
    rayon::join(|| nest(k - 1, f, sync), || spin_until(sync)).0
}

#[cfg(feature = "rayon")]
std::thread_local! {
    /// This worker is running a [`spin_until`] job (a second one it steals returns at once).
    static SPINNING: core::cell::Cell<bool> = const { core::cell::Cell::new(false) };
}

/// The spinning job of [`with_workers_awake`]: poll for work until the loop is done. Never
/// runs on the caller's worker (that one would spin inside its own loop), nor twice on one
/// worker. Until every spinning job has been taken (or for at most a millisecond) it only
/// yields the core and takes no work, so that it does not take a second spinning job from the
/// deque before another idle worker could. (A worker that takes longer than that to wake may
/// find its job taken and returned by a spinning one: with three or more threads, "one spinner
/// per other worker" is the usual case, not a guarantee.)
///
/// Like any rayon thread waiting for work, a spinner may execute a job that is not the loop's
/// (when the pool is shared with other work), and `World::run` returns only after it.
#[cfg(feature = "rayon")]
fn spin_until(sync: &Spin) {
    sync.taken.fetch_add(1, Ordering::AcqRel);
    if rayon::current_thread_index() == Some(sync.caller) || SPINNING.with(|s| s.replace(true)) {
        return;
    }
    #[cfg(test)]
    tests::SPINNERS.fetch_add(1, Ordering::SeqCst);
    let t = std::time::Instant::now();
    while sync.taken.load(Ordering::Acquire) < sync.total
        && !sync.done.load(Ordering::Acquire)
        && t.elapsed().as_micros() < 1000
    {
        std::thread::yield_now();
    }
    while !sync.done.load(Ordering::Acquire) {
        if rayon::yield_now() != Some(rayon::Yield::Executed) {
            std::thread::yield_now();
        }
    }
    SPINNING.with(|s| s.set(false));
}

#[cfg(all(test, feature = "rayon"))]
mod tests {
    use core::sync::atomic::{AtomicU32, Ordering};
    use rayon::prelude::*;

    /// Spinning jobs that started to spin (not those that returned at once).
    pub(super) static SPINNERS: AtomicU32 = AtomicU32::new(0);

    #[test]
    fn workers_spin_while_the_loop_runs_and_stop_after_it() {
        for threads in [1usize, 2, 3, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let s0 = SPINNERS.load(Ordering::SeqCst);
            let (sum, seen) = pool.install(|| {
                super::with_workers_awake(|| {
                    // Wait (bounded) for a worker to take a spinning job (with two threads the
                    // one job can only go to the other worker; with more, a late worker's job
                    // may be returned by a spinning one, see `spin_until`).
                    let t = std::time::Instant::now();
                    while SPINNERS.load(Ordering::SeqCst) - s0 < (threads > 1) as u32
                        && t.elapsed().as_secs() < 10
                    {
                        std::thread::yield_now();
                    }
                    let seen = SPINNERS.load(Ordering::SeqCst) - s0;
                    // Parallel work inside is still shared out (the spinners steal it).
                    let sum: u64 = (0..100_000u64).into_par_iter().map(|x| x * x).sum();
                    (sum, seen)
                })
            });
            assert_eq!(sum, (0..100_000u64).map(|x| x * x).sum::<u64>());
            assert!(
                seen >= (threads > 1) as u32,
                "{threads} threads: {seen} spinning workers"
            );
            // Every worker is free again: a job on each of them completes.
            assert_eq!(pool.broadcast(|c| c.index()).len(), threads);
        }
        // Outside any pool: just the call.
        assert_eq!(super::with_workers_awake(|| 7), 7);
    }

    /// A panic in the loop reaches the caller (the spinners stop) instead of hanging the pool.
    #[test]
    fn a_panic_in_the_loop_is_passed_on() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| {
                    super::with_workers_awake(|| {
                        std::thread::sleep(std::time::Duration::from_millis(20));
                        panic!("in the loop");
                    })
                })
            }));
            let _ = tx.send(r.is_err());
        });
        let got = rx.recv_timeout(std::time::Duration::from_secs(20));
        assert_eq!(got, Ok(true), "the panic did not come back within 20 s");
    }
}
