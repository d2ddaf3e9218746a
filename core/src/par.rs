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

/// Particles per chunk in per-particle passes.
pub const PARTICLE_CHUNK: usize = 512;
/// Contacts per chunk in per-contact passes.
pub const CONTACT_CHUNK: usize = 1024;

/// Run `f(chunk_index, a_chunk, b_chunk)` over chunks of `a` (size `ca`) and `b` (size `cb`).
/// `a` and `b` must have the same number of chunks.
pub fn chunks2<A, B, F>(a: &mut [A], ca: usize, b: &mut [B], cb: usize, f: F)
where
    A: Send,
    B: Send,
    F: Fn(usize, &mut [A], &mut [B]) + Sync + Send,
{
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        a.par_chunks_mut(ca)
            .zip(b.par_chunks_mut(cb))
            .enumerate()
            .for_each(|(i, (x, y))| f(i, x, y));
    }
    #[cfg(not(feature = "rayon"))]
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
    {
        use rayon::prelude::*;
        a.par_chunks_mut(ca)
            .zip(b.par_chunks_mut(cb))
            .enumerate()
            .map(|(i, (x, y))| f(i, x, y))
            .reduce(|| identity, &op)
    }
    #[cfg(not(feature = "rayon"))]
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
    {
        use rayon::prelude::*;
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .enumerate()
            .map(|(i, ((x, y), z))| f(i, x, y, z))
            .reduce(|| identity, &op)
    }
    #[cfg(not(feature = "rayon"))]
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
