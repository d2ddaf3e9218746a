//! Pair history only where a pair has a slot (the layout of [`Lists`]'s history).
//!
//! A Verlet list holds every pair within the cutoff plus the skin; in a dense bed about half of
//! them touch. Only a touching pair has non-zero history, so only the pairs with a slot store
//! it: one bit per pair (`touch`) and, per particle block, a region of `pair_hist` whose first
//! `blk_used` slots hold the block's slotted pairs in pair order. The rest of a region is slack
//! for contacts that form before the next rebuild.
//!
//! The pair pass ([`crate::contact::pairs::pair_block`]) reads the old slots and writes the new
//! ones front to front in the same region; when a new contact would overwrite a slot not yet
//! read, the unread slots move to the end of the region first. A block whose region is too
//! small stops before that contact; after the parallel pass the regions are laid out again
//! ([`repack`]), the stopped block getting one slot per listed pair, and it resumes where it
//! stopped. Forces, history and their order are those of one uninterrupted pass, so the bits do
//! not depend on where a block stopped, nor on the thread count.
//!
//! A rebuild sizes each region for the contacts it carries plus [`slack`], at most one slot per
//! listed pair. So the slots never outnumber the list's pairs.

use crate::par::PARTICLE_CHUNK;
use crate::world::{Capacity, Lists};
use alloc::vec::Vec;

/// Spare slots a block's region gets beyond the `used` it is built with.
pub(crate) fn slack(used: u32) -> u32 {
    used / 8 + 16
}

/// Region size of a block with `pairs` listed pairs and `used` slotted ones.
pub(crate) fn region_size(pairs: u32, used: u32) -> u32 {
    pairs.min(used + slack(used))
}

/// Particle blocks a world of capacity `c` can have.
pub(crate) fn block_capacity(c: &Capacity) -> usize {
    (c.particles as usize).div_ceil(PARTICLE_CHUNK) + 1
}

/// Words of touch bits a world of capacity `c` can need (each block starts a word).
pub(crate) fn word_capacity(c: &Capacity) -> usize {
    (c.pairs as usize).div_ceil(64) + block_capacity(c) + 1
}

/// Whether bit `rel` of `words` is set.
#[inline(always)]
pub(crate) fn bit(words: &[u64], rel: usize) -> bool {
    words
        .get(rel / 64)
        .is_some_and(|w| w >> (rel % 64) & 1 == 1)
}

/// Where a block that stopped in the pair pass resumes (all block-relative, in slots): the next
/// pair and row, the next write and read slots, the end of the unread slots, the next spill
/// slot (one per listed pair with its partner outside the block) and the spill entries written
/// (one per such pair in contact), the lowest pair with an excessive overlap so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Cursor {
    pub(crate) k: u32,
    pub(crate) row: u32,
    pub(crate) w: u32,
    pub(crate) r: u32,
    pub(crate) e: u32,
    pub(crate) slot: u32,
    pub(crate) ws: u32,
    pub(crate) bad: u32,
    /// The block stopped before pair `k` (its history region or its spill region was full).
    pub(crate) stopped: bool,
    /// Not started yet: the kernel clears the block's spill bits first.
    pub(crate) fresh: bool,
    /// It stopped because its spill region was full (else its history region was).
    pub(crate) spill_full: bool,
}

impl Cursor {
    /// A started block's cursor: `[k, row, w, r, e, slot, ws]`, `bad`, `stopped`.
    pub(crate) fn at(v: [usize; 7], bad: u32, stopped: bool) -> Cursor {
        let [k, row, w, r, e, slot, ws] = v.map(|x| x as u32);
        Cursor {
            k,
            row,
            w,
            r,
            e,
            slot,
            ws,
            bad,
            stopped,
            fresh: false,
            spill_full: false,
        }
    }

    /// A block's pass from its first pair, with `used` slots of old history.
    pub(crate) fn start(k0: usize, used: u32) -> Cursor {
        Cursor {
            k: k0 as u32,
            row: 0,
            w: 0,
            r: 0,
            e: used,
            slot: 0,
            ws: 0,
            bad: u32::MAX,
            stopped: false,
            fresh: true,
            spill_full: false,
        }
    }
}

/// The checkpoint form of [`Lists`]: the history expanded to `stride` values for every pair
/// (zeros for a pair without a slot), and the wall rows' starts per particle, as checkpoints
/// of format 1 hold them. (The engine keeps only the blocks' starts, made from `wall_p`; a
/// `wall_start` that disagrees with `wall_p` makes the restore fail.)
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
pub(crate) struct ListsRepr {
    pair_start: Vec<u32>,
    pair_j: Vec<u32>,
    pair_hist: Vec<f64>,
    wall_start: Vec<u32>,
    wall_p: Vec<u32>,
    wall_w: Vec<u32>,
    wall_hist: Vec<f64>,
}

/// For each particle `0..=n`, the first wall entry (in `wall_p`, in particle order) whose
/// particle is not below it: the per-particle row starts of format 1.
#[cfg(feature = "serde")]
fn wall_rows(p: &[u32], n: usize) -> impl Iterator<Item = usize> + '_ {
    let mut k = 0usize;
    (0..=n).map(move |i| {
        while k < p.len() && (p[k] as usize) < i {
            k += 1;
        }
        k
    })
}

/// Checkpoints are written from borrowed lists, the history expanded as it is streamed (no copy
/// of the lists, whose buffers are reserved to capacity).
#[cfg(feature = "serde")]
impl serde::Serialize for Lists {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        struct Expanded<'a>(&'a Lists);
        impl serde::Serialize for Expanded<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                use serde::ser::SerializeSeq;
                let l = self.0;
                let mut seq = s.serialize_seq(Some(l.pair_j.len() * l.stride as usize))?;
                l.try_for_each_hist(|_, h| h.iter().try_for_each(|x| seq.serialize_element(x)))?;
                seq.end()
            }
        }
        /// Per particle, its first wall entry (and the end), from the entries' particles.
        struct WallRows<'a>(&'a Lists);
        impl serde::Serialize for WallRows<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                let n = self.0.pair_start.len().saturating_sub(1);
                s.collect_seq(wall_rows(&self.0.wall_p, n).map(|k| k as u32))
            }
        }
        let mut st = s.serialize_struct("Lists", 7)?;
        st.serialize_field("pair_start", &self.pair_start)?;
        st.serialize_field("pair_j", &self.pair_j)?;
        st.serialize_field("pair_hist", &Expanded(self))?;
        st.serialize_field("wall_start", &WallRows(self))?;
        st.serialize_field("wall_p", &self.wall_p)?;
        st.serialize_field("wall_w", &self.wall_w)?;
        st.serialize_field("wall_hist", &self.wall_hist)?;
        st.end()
    }
}

/// Deserialised lists hold the expanded history and no layout: [`Lists::compact_expanded`]
/// (called when the world is restored) lays it out.
#[cfg(feature = "serde")]
impl From<ListsRepr> for Lists {
    fn from(r: ListsRepr) -> Lists {
        let mut l = Lists {
            pair_start: r.pair_start,
            pair_j: r.pair_j,
            pair_hist: r.pair_hist,
            wall_p: r.wall_p,
            wall_w: r.wall_w,
            wall_hist: r.wall_hist,
            ..Lists::default()
        };
        // The per-particle starts must be those of `wall_p` (in particle order); otherwise the
        // blocks' starts stay empty, which the restore's check refuses.
        let n = l.pair_start.len().saturating_sub(1);
        let rows_agree = r.wall_start.len() == n + 1
            && r.wall_start[n] as usize == l.wall_p.len()
            && wall_rows(&l.wall_p, n)
                .zip(&r.wall_start)
                .all(|(k, &s)| s as usize == k);
        if rows_agree {
            l.wall_blocks_from_entries();
        }
        l
    }
}

impl Lists {
    /// Particles the rows are for.
    fn rows(&self) -> usize {
        self.pair_start.len().saturating_sub(1)
    }

    /// The pairs of block `b`: `(first, end)`.
    pub(crate) fn block_pairs(&self, b: usize) -> (usize, usize) {
        let n = self.rows();
        let at = |i: usize| self.pair_start.get(i.min(n)).map_or(0, |&s| s as usize);
        (at(b * PARTICLE_CHUNK), at((b + 1) * PARTICLE_CHUNK))
    }

    /// Calls `f(k, history)` for every pair `k` in list order with its `stride` history values
    /// (zeros where it has no slot). The lists are laid out: their blocks cover every pair.
    pub(crate) fn for_each_hist(&self, mut f: impl FnMut(usize, &[f64])) {
        let r: Result<(), ()> = self.try_for_each_hist(|k, h| {
            f(k, h);
            Ok(())
        });
        debug_assert!(r.is_ok());
    }

    /// [`Lists::for_each_hist`], stopping at the first error.
    pub(crate) fn try_for_each_hist<E>(
        &self,
        mut f: impl FnMut(usize, &[f64]) -> Result<(), E>,
    ) -> Result<(), E> {
        let stride = self.stride as usize;
        let zeros = [0.0f64; crate::world::MAX_STRIDE];
        for b in 0..self.blk_used.len() {
            let (k0, k1) = self.block_pairs(b);
            let words = &self.touch[self.blk_word[b] as usize..self.blk_word[b + 1] as usize];
            let mut at = self.blk_hist[b] as usize;
            for k in k0..k1 {
                if bit(words, k - k0) {
                    f(k, &self.pair_hist[at * stride..(at + 1) * stride])?;
                    at += 1;
                } else {
                    f(k, &zeros[..stride])?;
                }
            }
        }
        Ok(())
    }

    /// Whether the lists are laid out (a live world's), not the expanded form of a checkpoint
    /// just deserialised.
    pub(crate) fn laid_out(&self) -> bool {
        !self.blk_hist.is_empty()
    }

    /// Whether the layout is consistent with the rows: a region per block of at most one slot
    /// per pair holding `blk_used` slots, as many touch bits set, and the history's length.
    pub(crate) fn layout_ok(&self, stride: usize) -> bool {
        let nb = self.rows().div_ceil(PARTICLE_CHUNK);
        if self.stride as usize != stride
            || self.blk_used.len() != nb
            || self.blk_hist.len() != nb + 1
            || self.blk_word.len() != nb + 1
            || self.blk_hist[0] != 0
            || self.blk_word[0] != 0
            || self.touch.len() != self.blk_word[nb] as usize
            || self.pair_hist.len() != self.blk_hist[nb] as usize * stride
        {
            return false;
        }
        (0..nb).all(|b| {
            let (k0, k1) = self.block_pairs(b);
            let (h0, h1) = (self.blk_hist[b], self.blk_hist[b + 1]);
            let (w0, w1) = (self.blk_word[b] as usize, self.blk_word[b + 1] as usize);
            h0 <= h1
                && (h1 - h0) as usize <= k1 - k0
                && self.blk_used[b] <= h1 - h0
                && w0 <= w1
                && w1 - w0 == (k1 - k0).div_ceil(64)
                && self.touch[w0..w1]
                    .iter()
                    .map(|w| w.count_ones())
                    .sum::<u32>()
                    == self.blk_used[b]
        })
    }

    /// Lay out lists whose `pair_hist` holds `stride` values for every pair (a restored
    /// checkpoint), in place: a slot for every pair with a non-zero value or for which
    /// `touching(k)` (as the pair pass leaves them: so a scene without history does not find
    /// every contact new).
    pub(crate) fn compact_expanded(&mut self, stride: usize, touching: impl Fn(usize) -> bool) {
        self.stride = stride as u32;
        let mut hist = core::mem::take(&mut self.pair_hist);
        let total = self.lay_out(|k, at| match k {
            Some(k) => {
                let h = k * stride..(k + 1) * stride;
                let keep = touching(k) || hist[h.clone()].iter().any(|&x| x != 0.0);
                if keep {
                    hist.copy_within(h, at * stride);
                }
                keep
            }
            // The slack is never read before it is written; kept clean anyway.
            None => {
                hist[at * stride..(at + 1) * stride].fill(0.0);
                false
            }
        });
        hist.truncate(total * stride);
        self.pair_hist = hist;
    }

    /// Lay out the regions for the rows (the touch bits and the block arrays), block by block in
    /// pair order: `place(Some(k), slot)` says whether pair `k` takes the block's next slot (and
    /// moves its data there), `place(None, slot)` is told each slot of a block's slack. A slot
    /// never lies after its pair (a region holds at most one slot per pair), so data moved front
    /// to back in the same buffer is read before it is overwritten. Returns the slots in all.
    pub(crate) fn lay_out(&mut self, mut place: impl FnMut(Option<usize>, usize) -> bool) -> usize {
        self.touch.clear();
        self.blk_hist.clear();
        self.blk_used.clear();
        self.blk_word.clear();
        let mut at = 0usize;
        for b in 0..self.rows().div_ceil(PARTICLE_CHUNK) {
            let (k0, k1) = self.block_pairs(b);
            self.blk_hist.push(at as u32);
            self.blk_word.push(self.touch.len() as u32);
            let w0 = self.touch.len();
            self.touch.resize(w0 + (k1 - k0).div_ceil(64), 0);
            let first = at;
            for k in k0..k1 {
                if place(Some(k), at) {
                    self.touch[w0 + (k - k0) / 64] |= 1 << ((k - k0) % 64);
                    at += 1;
                }
            }
            let used = (at - first) as u32;
            self.blk_used.push(used);
            let end = first + region_size((k1 - k0) as u32, used) as usize;
            for slot in at..end {
                place(None, slot);
            }
            at = end;
        }
        self.blk_hist.push(at as u32);
        self.blk_word.push(self.touch.len() as u32);
        at
    }

    /// Per word of `touch`, the set bits of its block's words before it (for [`Lists::slot_of`]).
    pub(crate) fn rank_prefix(&self, out: &mut Vec<u64>) {
        out.clear();
        for b in 0..self.blk_used.len() {
            let mut c = 0u64;
            for &w in &self.touch[self.blk_word[b] as usize..self.blk_word[b + 1] as usize] {
                out.push(c);
                c += u64::from(w.count_ones());
            }
        }
    }

    /// The slot of pair `k` owned by particle `owner`, if it has one (`prefix` from
    /// [`Lists::rank_prefix`]).
    pub(crate) fn slot_of(&self, k: usize, owner: usize, prefix: &[u64]) -> Option<u32> {
        let b = owner / PARTICLE_CHUNK;
        if b >= self.blk_used.len() {
            return None;
        }
        let (k0, _) = self.block_pairs(b);
        let rel = k - k0;
        let wi = self.blk_word[b] as usize + rel / 64;
        let w = self.touch[wi];
        if w >> (rel % 64) & 1 == 0 {
            return None;
        }
        let below = (w & ((1u64 << (rel % 64)) - 1)).count_ones();
        Some(self.blk_hist[b] + prefix[wi] as u32 + below)
    }
}

/// Move the blocks' pieces to their new regions in `buf` (`stride` values per slot), in place:
/// the regions of blocks `0..nb` follow one another, block `b`'s new one of `size(b)` slots;
/// `pieces(b, new0, size)` gives its pieces, in slot order, as (old start, len, new start) when
/// its new region starts at `new0`. Every piece must lie in its block's old region and land in
/// its new one. Pieces that move towards the front go first, in block order, then those that
/// move back, in reverse: a piece only ever overwrites slots whose pieces have moved already.
pub(crate) fn move_regions<T: Copy, const P: usize>(
    buf: &mut [T],
    stride: usize,
    nb: usize,
    size: impl Fn(usize) -> usize,
    pieces: impl Fn(usize, usize, usize) -> [(usize, usize, usize); P],
) {
    let mut new0 = 0usize;
    for b in 0..nb {
        for (o, len, n) in pieces(b, new0, size(b)) {
            if n <= o && len > 0 {
                buf.copy_within(o * stride..(o + len) * stride, n * stride);
            }
        }
        new0 += size(b);
    }
    for b in (0..nb).rev() {
        new0 -= size(b);
        for (o, len, n) in pieces(b, new0, size(b)).into_iter().rev() {
            if n > o && len > 0 {
                buf.copy_within(o * stride..(o + len) * stride, n * stride);
            }
        }
    }
}

/// Lay the regions out again after a pair pass in which some blocks stopped (`cur[b].stopped`):
/// a stopped block's region gets one slot per listed pair, its written slots at the front and
/// its unread ones at the end (its cursor is updated); the others keep their size. Regions move
/// in place (order kept), `hist` grows or shrinks within its capacity.
pub(crate) fn repack(l: &mut Lists, hist: &mut Vec<f64>, cur: &mut [Cursor]) {
    let stride = l.stride as usize;
    let nb = l.blk_used.len();
    // Old and new region starts; the pieces to move, by block: (old start, len, new start).
    let piece = |l: &Lists, cur: &[Cursor], b: usize, new0: usize, size: usize| {
        let old0 = l.blk_hist[b] as usize;
        let c = &cur[b];
        if c.stopped {
            let unread = (c.e - c.r) as usize;
            [
                (old0, c.w as usize, new0),
                (old0 + c.r as usize, unread, new0 + size - unread),
            ]
        } else {
            [(old0, cur[b].w as usize, new0), (0, 0, new0)]
        }
    };
    let size_of = |l: &Lists, cur: &[Cursor], b: usize| -> usize {
        if cur[b].stopped {
            let (k0, k1) = l.block_pairs(b);
            k1 - k0
        } else {
            (l.blk_hist[b + 1] - l.blk_hist[b]) as usize
        }
    };
    let total: usize = (0..nb).map(|b| size_of(l, cur, b)).sum();
    if total * stride > hist.len() {
        hist.resize(total * stride, 0.0);
    }
    move_regions(
        hist,
        stride,
        nb,
        |b| size_of(l, cur, b),
        |b, new0, size| piece(l, cur, b, new0, size),
    );
    // New starts and cursors.
    let mut at = 0u32;
    for b in 0..nb {
        let size = size_of(l, cur, b) as u32;
        if cur[b].stopped {
            let unread = cur[b].e - cur[b].r;
            cur[b].e = size;
            cur[b].r = size - unread;
        }
        l.blk_hist[b] = at;
        at += size;
    }
    l.blk_hist[nb] = at;
    hist.truncate(at as usize * stride);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lists of `n` particles, particle `i` owning `rows(i)` pairs (partners arbitrary), with
    /// expanded history: `stride` values per pair, non-zero where `hit(k)`.
    fn expanded(n: usize, rows: impl Fn(usize) -> usize, hit: impl Fn(usize) -> bool) -> Lists {
        let stride = 3;
        let mut l = Lists::default();
        l.pair_start.push(0);
        for i in 0..n {
            for _ in 0..rows(i) {
                l.pair_j.push(((i + 1) % n) as u32);
            }
            l.pair_start.push(l.pair_j.len() as u32);
        }
        for k in 0..l.pair_j.len() {
            for v in 0..stride {
                let x = if hit(k) {
                    (k * stride + v) as f64 + 0.5
                } else {
                    0.0
                };
                l.pair_hist.push(x);
            }
        }
        l
    }

    fn collect(l: &Lists) -> Vec<f64> {
        let mut out = Vec::new();
        l.for_each_hist(|_, h| out.extend_from_slice(h));
        out
    }

    fn scene() -> Lists {
        // Three blocks (the last one short), rows of 0..=6 pairs, about half with history.
        expanded(2 * PARTICLE_CHUNK + 300, |i| i % 7, |k| (k * 7919) % 11 < 6)
    }

    #[test]
    fn compacting_keeps_every_pair_history() {
        let l0 = scene();
        let mut l = scene();
        l.compact_expanded(3, |_| false);
        assert_eq!(collect(&l), l0.pair_hist);
        assert_eq!(l.blk_used.len(), 3);
        for b in 0..3 {
            let (k0, k1) = l.block_pairs(b);
            let used = (k0..k1).filter(|&k| l0.pair_hist[3 * k] != 0.0).count() as u32;
            assert_eq!(l.blk_used[b], used);
            let size = l.blk_hist[b + 1] - l.blk_hist[b];
            assert_eq!(size, region_size((k1 - k0) as u32, used));
            assert!(size < (k1 - k0) as u32, "block {b}: no slot saved");
        }
        assert_eq!(l.pair_hist.len(), 3 * *l.blk_hist.last().unwrap() as usize);
    }

    #[test]
    fn slot_of_finds_the_slot_of_every_pair() {
        let l0 = scene();
        let mut l = scene();
        l.compact_expanded(3, |_| false);
        let mut prefix = Vec::new();
        l.rank_prefix(&mut prefix);
        for (i, k) in l0.pairs() {
            match l.slot_of(k, i, &prefix) {
                Some(s) => {
                    let s = s as usize;
                    assert_eq!(
                        l.pair_hist[3 * s..3 * s + 3],
                        l0.pair_hist[3 * k..3 * k + 3]
                    );
                }
                None => assert_eq!(l0.pair_hist[3 * k], 0.0, "pair {k} lost its slot"),
            }
        }
    }

    #[test]
    fn repack_gives_a_stopped_block_a_slot_per_pair_and_keeps_its_pieces() {
        let mut l = scene();
        l.compact_expanded(3, |_| false);
        let before: Vec<(u32, u32)> = (0..3).map(|b| (l.blk_hist[b], l.blk_used[b])).collect();
        let slot = |l: &Lists, b: usize, s: u32| {
            let at = (l.blk_hist[b] + s) as usize * 3;
            l.pair_hist[at]
        };
        // Block 1 stopped: 5 slots written, its unread ones at 9..used (as after a pass that
        // dropped 4 and has not read the rest).
        let (_, used1) = before[1];
        let mut cur = [Cursor::default(); 3];
        cur[0].w = before[0].1;
        cur[2].w = before[2].1;
        cur[1] = Cursor {
            w: 5,
            r: 9,
            e: used1,
            stopped: true,
            ..Cursor::default()
        };
        let written: Vec<f64> = (0..5).map(|s| slot(&l, 1, s)).collect();
        let unread: Vec<f64> = (9..used1).map(|s| slot(&l, 1, s)).collect();
        let keep0: Vec<f64> = (0..before[0].1).map(|s| slot(&l, 0, s)).collect();
        let keep2: Vec<f64> = (0..before[2].1).map(|s| slot(&l, 2, s)).collect();
        let size0 = l.blk_hist[1] - l.blk_hist[0];
        let size2 = l.blk_hist[3] - l.blk_hist[2];
        let mut hist = core::mem::take(&mut l.pair_hist);
        repack(&mut l, &mut hist, &mut cur);
        l.pair_hist = hist;
        let (k0, k1) = l.block_pairs(1);
        assert_eq!(l.blk_hist[2] - l.blk_hist[1], (k1 - k0) as u32);
        assert_eq!(l.blk_hist[1] - l.blk_hist[0], size0);
        assert_eq!(l.blk_hist[3] - l.blk_hist[2], size2);
        assert_eq!(
            (cur[1].e, cur[1].r),
            ((k1 - k0) as u32, (k1 - k0) as u32 - (used1 - 9))
        );
        let got_written: Vec<f64> = (0..5).map(|s| slot(&l, 1, s)).collect();
        let got_unread: Vec<f64> = (cur[1].r..cur[1].e).map(|s| slot(&l, 1, s)).collect();
        assert_eq!(got_written, written);
        assert_eq!(got_unread, unread);
        assert_eq!(
            (0..before[0].1).map(|s| slot(&l, 0, s)).collect::<Vec<_>>(),
            keep0
        );
        assert_eq!(
            (0..before[2].1).map(|s| slot(&l, 2, s)).collect::<Vec<_>>(),
            keep2
        );
        assert_eq!(l.pair_hist.len(), 3 * l.blk_hist[3] as usize);
    }
}
