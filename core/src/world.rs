//! The world: particles (structure of arrays), walls, materials, Verlet lists with contact
//! history, and the step. See `docs/ARCHITECTURE.md` for the stage order.

use crate::contact::{contact_force, Cohesion, ContactModel, Geom, Rolling};
use crate::error::{positive, CapacityKind, Error, Result};
use crate::hist::Cursor;
use crate::material::{Material, MaterialTable, PairProps};
use crate::math;
use crate::par;
use crate::timestep;
use crate::vec3::V3;
use crate::wall::Wall;
use alloc::vec::Vec;

/// Fixed capacities, chosen at creation. Exceeding one is an [`Error::Capacity`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Capacity {
    pub particles: u32,
    /// Particle-particle entries of the Verlet list (pairs within cutoff + skin), at most
    /// 2^31 − 2.
    pub pairs: u32,
    /// Particle-wall entries of the Verlet list.
    pub wall_contacts: u32,
    pub walls: u32,
    pub materials: u32,
    /// Cells of the neighbour grid (the domain divided by 2·max_radius + skin).
    pub cells: u32,
    /// Removed particles remembered individually (the count is always exact).
    pub removal_log: u32,
}

impl Capacity {
    /// Capacities sized from a particle count: 8 pairs (at most 2^31 − 2) and 2 wall contacts
    /// per particle.
    pub fn for_particles(n: u32) -> Capacity {
        Capacity {
            particles: n,
            pairs: n.saturating_mul(8).clamp(64, (1 << 31) - 2),
            wall_contacts: n.saturating_mul(2).max(64),
            walls: 32,
            materials: 8,
            cells: 1 << 24,
            removal_log: 1024,
        }
    }
}

/// What happens to a particle whose centre leaves the domain box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ExitPolicy {
    /// The step fails with [`Error::OutOfDomain`] naming the particle (default).
    Error,
    /// The particle is removed (an outlet); removals are counted and logged.
    Remove,
}

/// Time-step safety check (see [`crate::timestep`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TimestepCheck {
    /// Largest allowed dt as a fraction of the Rayleigh step (default 0.25).
    pub rayleigh_fraction: f64,
    /// Largest allowed dt as a fraction of the collision time at the characteristic velocity
    /// (default 0.05: at least 20 steps per collision).
    pub collision_fraction: f64,
    /// Impact velocity used for the collision time (m/s, default 1).
    pub characteristic_velocity: f64,
    /// Skip the check on purpose.
    pub allow_unstable: bool,
    /// Largest overlap allowed in any contact, as a fraction of the smaller radius (default
    /// 0.5). A step that ends with a larger overlap fails with [`Error::ExcessiveOverlap`]
    /// naming the particles: beyond it the contact law is meaningless and spheres can tunnel
    /// through each other or through thin walls (soft spheres at high impact speed).
    pub max_overlap_fraction: f64,
}

impl Default for TimestepCheck {
    fn default() -> Self {
        TimestepCheck {
            rayleigh_fraction: 0.25,
            collision_fraction: 0.05,
            characteristic_velocity: 1.0,
            allow_unstable: false,
            max_overlap_fraction: 0.5,
        }
    }
}

/// Everything fixed when a world is created.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WorldConfig {
    /// Time step (s).
    pub dt: f64,
    pub gravity: V3,
    /// Domain box: particle centres must stay inside.
    pub domain_lo: V3,
    pub domain_hi: V3,
    pub on_exit: ExitPolicy,
    /// Verlet skin (m): lists hold pairs closer than r_i + r_j + skin; rebuilt when a particle
    /// (or wall) has moved more than skin/2 since the last build.
    pub skin: f64,
    /// Largest particle radius the world will hold (sets the grid cell size).
    pub max_radius: f64,
    pub capacity: Capacity,
    pub contact: ContactModel,
    /// Pair properties for material pairs that are not set explicitly.
    pub default_pair: PairProps,
    pub timestep: TimestepCheck,
}

impl WorldConfig {
    /// A configuration with default models and capacities for `n` particles.
    pub fn new(dt: f64, domain_lo: V3, domain_hi: V3, max_radius: f64, n: u32) -> WorldConfig {
        WorldConfig {
            dt,
            gravity: V3::new(0.0, 0.0, -9.81),
            domain_lo,
            domain_hi,
            on_exit: ExitPolicy::Error,
            skin: 0.5 * max_radius,
            max_radius,
            capacity: Capacity::for_particles(n),
            contact: ContactModel::default(),
            default_pair: PairProps::default(),
            timestep: TimestepCheck::default(),
        }
    }
}

/// A new particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleSpec {
    pub position: V3,
    pub velocity: V3,
    pub omega: V3,
    pub radius: f64,
    pub material: u32,
}

impl ParticleSpec {
    pub fn at(position: V3, radius: f64, material: u32) -> ParticleSpec {
        ParticleSpec {
            position,
            velocity: V3::ZERO,
            omega: V3::ZERO,
            radius,
            material,
        }
    }
}

/// A particle removed at an outlet.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Removed {
    pub id: u32,
    pub step: u64,
    pub position: V3,
    pub velocity: V3,
}

/// Energies of the system (J).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    /// −Σ m g·x (zero reference at the origin).
    pub potential_gravity: f64,
    /// Elastic energy stored in contact springs (normal, tangential, rolling).
    pub elastic: f64,
}

impl Energy {
    pub fn kinetic(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
    pub fn total(&self) -> f64 {
        self.kinetic() + self.potential_gravity + self.elastic
    }
}

/// Counters of the last steps, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Stats {
    pub list_builds: u64,
}

/// A pair contact's contribution to a partner outside the owner's particle block (the force
/// on the owner, `f`, the partner takes `-f`; the torque on the partner, `t`), written by the
/// owner's block and added by the partner's in the gather pass.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Spill {
    pub(crate) f: V3,
    pub(crate) t: V3,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct Grid {
    pub(crate) lo: V3,
    pub(crate) inv_cell: f64,
    pub(crate) nx: u32,
    pub(crate) ny: u32,
    pub(crate) nz: u32,
}

impl Grid {
    #[inline(always)]
    pub(crate) fn coords(&self, x: V3) -> (u32, u32, u32) {
        let c = |v: f64, lo: f64, n: u32| -> u32 {
            let f = math::floor((v - lo) * self.inv_cell);
            if f <= 0.0 {
                0
            } else if f >= (n - 1) as f64 {
                n - 1
            } else {
                f as u32
            }
        };
        (
            c(x.x, self.lo.x, self.nx),
            c(x.y, self.lo.y, self.ny),
            c(x.z, self.lo.z, self.nz),
        )
    }
    #[inline(always)]
    pub(crate) fn index(&self, c: (u32, u32, u32)) -> u32 {
        c.0 + self.nx * (c.1 + self.ny * c.2)
    }

    /// The rank of every cell (by [`Grid::index`]) in the Morton order of its coordinates (bits
    /// of x, y, z interleaved, x lowest): neighbouring cells get nearby ranks, and a run of
    /// consecutive ranks covers a compact region. A depth-first walk of the octree over the
    /// grid, children in Morton order, skipping boxes outside the grid: O(cells), no sort, no
    /// memory beside the result. Computed at creation (it allocates).
    pub(crate) fn morton_ranks(&self) -> Vec<u32> {
        fn walk(g: &Grid, o: (u32, u32, u32), size: u64, rank: &mut [u32], next: &mut u32) {
            if u64::from(o.0) >= u64::from(g.nx)
                || u64::from(o.1) >= u64::from(g.ny)
                || u64::from(o.2) >= u64::from(g.nz)
            {
                return;
            }
            if size == 1 {
                rank[g.index(o) as usize] = *next;
                *next += 1;
                return;
            }
            let h = size / 2;
            for c in 0..8u64 {
                let at = |bit: u64, v: u32| (u64::from(v) + ((c >> bit) & 1) * h) as u32;
                let child = (at(0, o.0), at(1, o.1), at(2, o.2));
                // A child past u32 range lies outside the grid anyway.
                if (c & 1) * h + u64::from(o.0) > u64::from(u32::MAX)
                    || ((c >> 1) & 1) * h + u64::from(o.1) > u64::from(u32::MAX)
                    || ((c >> 2) & 1) * h + u64::from(o.2) > u64::from(u32::MAX)
                {
                    continue;
                }
                walk(g, child, h, rank, next);
            }
        }
        let n = (self.nx * self.ny * self.nz) as usize;
        let mut rank = alloc::vec![0u32; n];
        let size = u64::from(self.nx.max(self.ny).max(self.nz)).next_power_of_two();
        let mut next = 0u32;
        walk(self, (0, 0, 0), size, &mut rank, &mut next);
        rank
    }
}

/// Verlet-list storage (compressed rows by owner particle). A rebuild builds the new indices in
/// a second one (which holds no pair history) while reading the old, then carries the pair
/// history in place ([`carry_in_place`]) and swaps the indices.
///
/// Pair history is kept only for the pairs that have a slot (core/src/hist.rs): one bit per
/// pair (`touch`), and per particle block ([`par::PARTICLE_CHUNK`]) a region of `pair_hist`
/// whose first `blk_used` slots hold the block's slotted pairs in pair order. A pair without a
/// slot has zero history. Checkpoints hold the expanded form (`stride` values for every pair).
#[derive(Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(from = "crate::hist::ListsRepr")
)]
pub(crate) struct Lists {
    /// Row starts of owner particles, len n + 1.
    pub(crate) pair_start: Vec<u32>,
    /// Partner of each pair (its owner is the row: [`Lists::owner`]).
    pub(crate) pair_j: Vec<u32>,
    /// `stride` values per slot, the blocks' regions one after the other.
    pub(crate) pair_hist: Vec<f64>,
    /// One bit per pair: it has a history slot. Each block's bits start a new word.
    pub(crate) touch: Vec<u64>,
    /// First slot of each block's region (blocks + 1 entries).
    pub(crate) blk_hist: Vec<u32>,
    /// Slots in use at the front of each block's region (blocks entries).
    pub(crate) blk_used: Vec<u32>,
    /// First word of each block's bits in `touch` (blocks + 1 entries).
    pub(crate) blk_word: Vec<u32>,
    /// History values per slot (the world's stride; 0 in the back buffer).
    pub(crate) stride: u32,
    /// First wall entry of each particle block (blocks + 1 entries). The entries are in
    /// particle order (`wall_p` does not decrease), so a particle's row is found in its block.
    pub(crate) wall_blk: Vec<u32>,
    pub(crate) wall_p: Vec<u32>,
    pub(crate) wall_w: Vec<u32>,
    pub(crate) wall_hist: Vec<f64>,
}

impl Lists {
    /// Lists reserved to capacity; `pair_hist` only with `pair_history` (the back buffer holds
    /// no pair history: the main list's is permuted in place at a rebuild).
    fn with_capacity(c: &Capacity, stride: usize, pair_history: bool) -> Lists {
        let n = c.particles as usize + 1;
        let nb = crate::hist::block_capacity(c);
        Lists {
            pair_start: Vec::with_capacity(n),
            pair_j: Vec::with_capacity(c.pairs as usize),
            pair_hist: Vec::with_capacity(if pair_history {
                c.pairs as usize * stride
            } else {
                0
            }),
            touch: Vec::with_capacity(crate::hist::word_capacity(c)),
            blk_hist: Vec::with_capacity(nb + 1),
            blk_used: Vec::with_capacity(nb),
            blk_word: Vec::with_capacity(nb + 1),
            stride: stride as u32,
            wall_blk: Vec::with_capacity(nb + 1),
            wall_p: Vec::with_capacity(c.wall_contacts as usize),
            wall_w: Vec::with_capacity(c.wall_contacts as usize),
            wall_hist: Vec::with_capacity(c.wall_contacts as usize * stride),
        }
    }
    /// The owner particle of pair entry `k` (`k < pair_j.len()`): the row holding it.
    pub(crate) fn owner(&self, k: usize) -> usize {
        self.pair_start.partition_point(|&s| s as usize <= k) - 1
    }

    /// The wall entries of particle `i` (`i < n`): `start..end` in `wall_p`.
    pub(crate) fn wall_row(&self, i: usize) -> (usize, usize) {
        let b = i / par::PARTICLE_CHUNK;
        let (lo, hi) = (self.wall_blk[b] as usize, self.wall_blk[b + 1] as usize);
        let seg = &self.wall_p[lo..hi];
        (
            lo + seg.partition_point(|&p| (p as usize) < i),
            lo + seg.partition_point(|&p| (p as usize) <= i),
        )
    }

    /// `wall_blk` made from `wall_p` for the `pair_start.len() - 1` particles of the list
    /// (where `wall_p` is in particle order, as [`Lists::walls_ok`] checks). For restores.
    #[cfg(feature = "serde")]
    pub(crate) fn wall_blocks_from_entries(&mut self) {
        let n = self.pair_start.len().saturating_sub(1);
        self.wall_blk.clear();
        for b in 0..n.div_ceil(par::PARTICLE_CHUNK) {
            let first = (b * par::PARTICLE_CHUNK) as u32;
            self.wall_blk
                .push(self.wall_p.partition_point(|&p| p < first) as u32);
        }
        self.wall_blk.push(self.wall_p.len() as u32);
    }

    /// Whether the wall entries are in particle order, each particle index below `n`, and
    /// `wall_blk` their blocks' starts.
    pub(crate) fn walls_ok(&self, n: usize) -> bool {
        let nb = n.div_ceil(par::PARTICLE_CHUNK);
        self.wall_p.windows(2).all(|w| w[0] <= w[1])
            && self.wall_p.last().is_none_or(|&p| (p as usize) < n)
            && self.wall_blk.len() == nb + 1
            && (0..nb).all(|b| {
                let first = (b * par::PARTICLE_CHUNK) as u32;
                self.wall_blk[b] as usize == self.wall_p.partition_point(|&p| p < first)
            })
            && self.wall_blk[nb] as usize == self.wall_p.len()
    }

    /// The pair entries with their owners, in list order: `(owner, entry)`.
    pub(crate) fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pair_start
            .windows(2)
            .enumerate()
            .flat_map(|(i, w)| (w[0] as usize..w[1] as usize).map(move |k| (i, k)))
    }

    fn clear(&mut self) {
        self.pair_start.clear();
        self.pair_j.clear();
        self.pair_hist.clear();
        self.touch.clear();
        self.blk_hist.clear();
        self.blk_used.clear();
        self.blk_word.clear();
        self.wall_blk.clear();
        self.wall_p.clear();
        self.wall_w.clear();
        self.wall_hist.clear();
    }
}

/// Buffers that hold no state between steps (rebuilt, never serialised).
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    /// The list being built at a rebuild (its pair history stays empty: see `srev_slot`).
    pub(crate) back: Lists,
    /// Two bits per list position for the in-place history permutation (referenced, filled).
    pub(crate) carry_bits: Vec<u64>,
    /// Spill of the pair pass. A spill slot is a list pair whose partner is in another
    /// particle block ([`par::PARTICLE_CHUNK`]); slots are grouped by the owner's block, in
    /// pair order. Only the slots in contact get an entry: `spill_bits` has one bit per slot
    /// (each block's bits start a new word, at `spill_word`), set for a contact, and `spill`
    /// the entries of the set bits, in slot order, in one region per block (`spill_reg`,
    /// sized before every pass for the block's contacts of the pass before plus slack).
    /// `spill_wpos` is the entry of each word's first set bit.
    pub(crate) spill: Vec<Spill>,
    /// First spill slot of each particle block (blocks + 1 entries).
    pub(crate) spill_start: Vec<u32>,
    pub(crate) spill_bits: Vec<u64>,
    /// First word of each block's spill bits (blocks + 1 entries).
    pub(crate) spill_word: Vec<u32>,
    pub(crate) spill_wpos: Vec<u32>,
    /// First entry of each block's spill region (blocks + 1 entries).
    pub(crate) spill_reg: Vec<u32>,
    /// Spill entries each block wrote in the last pass (sizes the next pass's regions).
    pub(crate) spill_used: Vec<u32>,
    /// Each block's history cursor in the pair pass (core/src/hist.rs).
    pub(crate) blk_cur: Vec<Cursor>,
    /// Pair passes in which a block's history region was too small (then laid out again).
    pub(crate) hist_repacks: u64,
    /// Of those, the passes in which a block's spill region was full.
    pub(crate) spill_overflows: u64,
    /// Each wall contact's force on its particle (the walls' reactions are summed from them).
    pub(crate) wall_out: Vec<V3>,
    /// Per particle, the spill slots where it is the partner (`srev_start`, n + 1 entries;
    /// `srev_slot`, in increasing slot order, each as its bit's index in `spill_bits`). During
    /// a rebuild (which makes them again at its end) they are its scratch: see
    /// `World::rebuild_lists`.
    pub(crate) srev_start: Vec<u32>,
    pub(crate) srev_slot: Vec<u32>,
    /// Storage rank of each grid cell (by linear cell index): cells are stored in Morton
    /// (Z-curve) order of their coordinates, so a particle block is a compact region.
    pub(crate) cell_rank: Vec<u32>,
    /// Start of each cell's particles, by cell rank (cells + 1 entries).
    pub(crate) cell_start: Vec<u32>,
    pub(crate) perm: Vec<u32>,
    /// Scratch of the clump and superquadric parts of a rebuild (spheres leave it empty).
    pub(crate) tmp_u32: Vec<u32>,
    pub(crate) pending_removal: Vec<u32>,
    pub(crate) wall_force: Vec<V3>,
    pub(crate) wall_offset: Vec<V3>,
    pub(crate) wall_velocity: Vec<V3>,
    /// Stage timing switched on ([`World::set_stage_timing`]).
    pub(crate) timing: bool,
    /// The highest instruction set the pair kernel may use ([`World::set_isa_limit`]; `None`:
    /// the best the processor has).
    pub(crate) isa_limit: Option<crate::simd::Isa>,
    /// Accumulated seconds per stage (see [`STAGES`]).
    pub(crate) stage_s: [f64; 4],
    /// Stage 1 of the next step, done by a fused gather pass inside [`World::run`] (taken by
    /// that next step; never set between calls).
    pub(crate) stage1: Option<Stage1>,
}

impl Scratch {
    /// Size each block's spill region for the pair pass ahead: the entries it wrote in the pass
    /// before plus a thirty-second + 8, at most one per spill slot. (The regions are sized
    /// again before every pass, so the slack covers the contacts of one step; the 10 000 pour
    /// overflowed in none of its 10 000 steps.)
    pub(crate) fn layout_spill(&mut self, nblocks: usize) {
        self.spill_reg.clear();
        self.spill_reg.push(0);
        let mut at = 0u32;
        for b in 0..nblocks {
            let slots = self.spill_start[b + 1] - self.spill_start[b];
            let used = self.spill_used[b];
            at += slots.min(used + used / 32 + 8);
            self.spill_reg.push(at);
        }
        self.spill.resize(at as usize, Spill::default());
    }

    /// Lay the spill regions out again after a pair pass in which blocks stopped (`cur`): a
    /// stopped block's region gets an entry per spill slot, so that it cannot stop again, the
    /// others as many as they wrote; the entries written move along, in place.
    pub(crate) fn relayout_spill(&mut self, spill: &mut Vec<Spill>, cur: &[Cursor]) {
        let nb = cur.len();
        if cur.iter().any(|c| c.spill_full) {
            self.spill_overflows += 1;
        }
        let starts = &self.spill_start;
        let size = |b: usize| -> usize {
            if cur[b].stopped {
                (starts[b + 1] - starts[b]) as usize
            } else {
                cur[b].ws as usize
            }
        };
        let total: usize = (0..nb).map(size).sum();
        if total > spill.len() {
            spill.resize(total, Spill::default());
        }
        let reg = &self.spill_reg;
        crate::hist::move_regions(spill, 1, nb, size, |b, new0, _| {
            [(reg[b] as usize, cur[b].ws as usize, new0)]
        });
        let mut at = 0usize;
        for b in 0..nb {
            at += size(b);
            self.spill_reg[b + 1] = at as u32;
        }
        spill.truncate(total);
    }

    /// After the pair pass: the entry of each spill word's first set bit.
    pub(crate) fn index_spill(&mut self) {
        let nb = self.spill_reg.len().saturating_sub(1);
        for b in 0..nb {
            let mut at = self.spill_reg[b];
            for w in self.spill_word[b] as usize..self.spill_word[b + 1] as usize {
                self.spill_wpos[w] = at;
                at += self.spill_bits[w].count_ones();
            }
        }
    }

    /// The spill entry of the slot whose bit is `bit` (zero for a slot not in contact).
    #[inline(always)]
    pub(crate) fn spill_entry(&self, bit: u32) -> Spill {
        let (w, k) = ((bit / 64) as usize, bit % 64);
        let word = self.spill_bits[w];
        if word >> k & 1 == 0 {
            return Spill::default();
        }
        let below = (word & ((1u64 << k) - 1)).count_ones();
        self.spill[(self.spill_wpos[w] + below) as usize]
    }
}

/// Names of the stages timed by [`World::stage_times`], in order.
/// Inside [`World::run`] on a scene of spheres and walls, the first stage of every step but the
/// first is part of the last stage of the step before (fused), so "integrate" then counts the
/// first step only.
pub(crate) const STAGES: [&str; 4] = ["integrate", "neighbour", "pairs+walls", "gather+kick"];

/// A point in time for stage timing (`std` only; without `std` timing records nothing).
#[derive(Clone, Copy)]
pub(crate) struct Tic(#[cfg(feature = "std")] Option<std::time::Instant>);

/// A DEM world of spheres.
#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct World {
    pub(crate) cfg: WorldConfig,
    pub(crate) materials: MaterialTable,
    pub(crate) walls: Vec<Wall>,
    pub(crate) grid: Grid,
    pub(crate) step: u64,
    pub(crate) next_id: u32,
    pub(crate) stride: u32,
    // Per particle (structure of arrays), in storage order (sorted by cell at each rebuild).
    pub(crate) id: Vec<u32>,
    pub(crate) material: Vec<u32>,
    pub(crate) radius: Vec<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) pos: Vec<V3>,
    pub(crate) vel: Vec<V3>,
    pub(crate) omega: Vec<V3>,
    pub(crate) force: Vec<V3>,
    pub(crate) torque: Vec<V3>,
    /// External loads ([`World::set_external`]): empty until the first call (a scene without
    /// them — every dry scene — neither stores nor reads them), then one entry per particle.
    pub(crate) ext_force: Vec<V3>,
    pub(crate) ext_torque: Vec<V3>,
    /// Positions at the last list build.
    pub(crate) pos0: Vec<V3>,
    /// Wall offsets at the last list build.
    pub(crate) wall_off0: Vec<V3>,
    pub(crate) lists: Lists,
    /// Triangle-mesh walls and their list (core/src/world_mesh.rs).
    pub(crate) meshes: crate::world_mesh::Meshes,
    /// Multisphere clumps (core/src/world_clump.rs); empty when the scene has none.
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) clumps: crate::world_clump::Clumps,
    /// Superquadric particles (core/src/world_sq.rs); empty when the scene has none.
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) sqs: crate::world_sq::Sqs,
    pub(crate) lists_valid: bool,
    pub(crate) forces_valid: bool,
    pub(crate) dt_checked: bool,
    pub(crate) poisoned: bool,
    pub(crate) removed_total: u64,
    pub(crate) removed_log: Vec<Removed>,
    pub(crate) removed_log_overflow: u64,
    pub(crate) stats: Stats,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) scratch: Scratch,
}

/// A copy of `v` with `v`'s capacity (a derived clone would keep only its length, and the
/// copy would then allocate when it grows inside a step).
fn cap_clone<T: Clone>(v: &Vec<T>) -> Vec<T> {
    let mut c = Vec::with_capacity(v.capacity());
    c.extend_from_slice(v);
    c
}

impl Clone for Lists {
    fn clone(&self) -> Lists {
        Lists {
            pair_start: cap_clone(&self.pair_start),
            pair_j: cap_clone(&self.pair_j),
            pair_hist: cap_clone(&self.pair_hist),
            touch: cap_clone(&self.touch),
            blk_hist: cap_clone(&self.blk_hist),
            blk_used: cap_clone(&self.blk_used),
            blk_word: cap_clone(&self.blk_word),
            stride: self.stride,
            wall_blk: cap_clone(&self.wall_blk),
            wall_p: cap_clone(&self.wall_p),
            wall_w: cap_clone(&self.wall_w),
            wall_hist: cap_clone(&self.wall_hist),
        }
    }
}

impl Clone for Scratch {
    fn clone(&self) -> Scratch {
        Scratch {
            back: self.back.clone(),
            carry_bits: cap_clone(&self.carry_bits),
            spill: cap_clone(&self.spill),
            spill_start: cap_clone(&self.spill_start),
            spill_bits: cap_clone(&self.spill_bits),
            spill_word: cap_clone(&self.spill_word),
            spill_wpos: cap_clone(&self.spill_wpos),
            spill_reg: cap_clone(&self.spill_reg),
            spill_used: cap_clone(&self.spill_used),
            blk_cur: cap_clone(&self.blk_cur),
            hist_repacks: self.hist_repacks,
            spill_overflows: self.spill_overflows,
            wall_out: cap_clone(&self.wall_out),
            srev_start: cap_clone(&self.srev_start),
            srev_slot: cap_clone(&self.srev_slot),
            cell_rank: cap_clone(&self.cell_rank),
            cell_start: cap_clone(&self.cell_start),
            perm: cap_clone(&self.perm),
            tmp_u32: cap_clone(&self.tmp_u32),
            pending_removal: cap_clone(&self.pending_removal),
            wall_force: cap_clone(&self.wall_force),
            wall_offset: cap_clone(&self.wall_offset),
            wall_velocity: cap_clone(&self.wall_velocity),
            timing: self.timing,
            isa_limit: self.isa_limit,
            stage_s: self.stage_s,
            stage1: self.stage1,
        }
    }
}

/// A copy that reserves what the original reserved, so that it steps without allocating too.
impl Clone for World {
    fn clone(&self) -> World {
        let mut w = World {
            cfg: self.cfg,
            materials: self.materials.clone(),
            walls: cap_clone(&self.walls),
            grid: self.grid,
            step: self.step,
            next_id: self.next_id,
            stride: self.stride,
            id: cap_clone(&self.id),
            material: cap_clone(&self.material),
            radius: cap_clone(&self.radius),
            mass: cap_clone(&self.mass),
            pos: cap_clone(&self.pos),
            vel: cap_clone(&self.vel),
            omega: cap_clone(&self.omega),
            force: cap_clone(&self.force),
            torque: cap_clone(&self.torque),
            ext_force: cap_clone(&self.ext_force),
            ext_torque: cap_clone(&self.ext_torque),
            pos0: cap_clone(&self.pos0),
            wall_off0: cap_clone(&self.wall_off0),
            lists: self.lists.clone(),
            meshes: self.meshes.clone(),
            clumps: self.clumps.clone(),
            sqs: self.sqs.clone(),
            lists_valid: self.lists_valid,
            forces_valid: self.forces_valid,
            dt_checked: self.dt_checked,
            poisoned: self.poisoned,
            removed_total: self.removed_total,
            removed_log: cap_clone(&self.removed_log),
            removed_log_overflow: self.removed_log_overflow,
            stats: self.stats,
            scratch: self.scratch.clone(),
        };
        // Meshes, clumps and superquadrics reserve as a restored checkpoint does.
        w.reserve_parts();
        w
    }
}

impl World {
    /// Reserve the capacities of the mesh walls, clumps and superquadrics the world has (their
    /// contents kept): for a restored checkpoint and a clone.
    pub(crate) fn reserve_parts(&mut self) {
        let cap = self.cfg.capacity;
        let (np, stride) = (cap.particles as usize, self.stride as usize);
        if !self.meshes.walls.is_empty() {
            self.meshes
                .reserve(np, cap.wall_contacts as usize, stride, cap.walls as usize);
        }
        if self.clumps.on() {
            let nb = self.clumps.capacity as usize;
            self.clumps.reserve(np, nb);
        }
        if self.sqs.on() {
            self.sqs
                .reserve(np, cap.pairs as usize, cap.wall_contacts as usize, stride);
        }
    }
}

/// The per-particle state one chunk of the gather/kick pass writes: particles from `p0`.
struct Part<'a> {
    p0: usize,
    force: &'a mut [V3],
    torque: &'a mut [V3],
    vel: &'a mut [V3],
    omega: &'a mut [V3],
    pos: &'a mut [V3],
}

/// Cut a [`Part`] before particle `at_p` (absolute index). `pos` is written only when the pass
/// is fused with the next step's stage 1.
fn part_split<'a>(p: Part<'a>, at_p: usize) -> (Part<'a>, Part<'a>) {
    let at = at_p - p.p0;
    let (f0, f1) = p.force.split_at_mut(at);
    let (t0, t1) = p.torque.split_at_mut(at);
    let (v0, v1) = p.vel.split_at_mut(at);
    let (o0, o1) = p.omega.split_at_mut(at);
    let (x0, x1) = p.pos.split_at_mut(at.min(p.pos.len()));
    (
        Part {
            p0: p.p0,
            force: f0,
            torque: t0,
            vel: v0,
            omega: o0,
            pos: x0,
        },
        Part {
            p0: at_p,
            force: f1,
            torque: t1,
            vel: v1,
            omega: o1,
            pos: x1,
        },
    )
}

/// The reduction of stage 1 (half kick + drift): the largest squared displacement since the
/// last build, the first non-finite particle (`u32::MAX`: none), how many are outside the
/// domain.
pub(crate) type Stage1 = (f64, u32, u32);
const STAGE1_NONE: Stage1 = (0.0, u32::MAX, 0);

/// Stage 1's checks of particle `i` after its drift (shared by stage 1 and the fused gather).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn stage1_check(r: Stage1, i: usize, xi: V3, vi: V3, wi: V3, x0: V3, lo: V3, hi: V3) -> Stage1 {
    let (mut md, mut bad, mut out) = r;
    if !(xi.is_finite() && vi.is_finite() && wi.is_finite()) {
        if bad == u32::MAX {
            bad = i as u32;
        }
        return (md, bad, out);
    }
    if xi.x < lo.x || xi.x > hi.x || xi.y < lo.y || xi.y > hi.y || xi.z < lo.z || xi.z > hi.z {
        out += 1;
    }
    md = math::max(md, (xi - x0).norm2());
    (md, bad, out)
}

/// Join two stage-1 reductions (exact: max, min, integer sum).
fn stage1_join(a: Stage1, b: Stage1) -> Stage1 {
    (math::max(a.0, b.0), a.1.min(b.1), a.2 + b.2)
}

/// What one block of the pair pass writes: particles from `p0` (forces, torques), their pair
/// rows' history region and touch bits, their spill slots and their blocks' cursors.
struct PairPart<'a> {
    p0: usize,
    /// First block.
    b0: usize,
    /// First spill entry and first word of spill bits (absolute).
    s0: usize,
    sw0: usize,
    /// First wall entry (absolute).
    w0: usize,
    force: &'a mut [V3],
    torque: &'a mut [V3],
    hist: &'a mut [f64],
    bits: &'a mut [u64],
    cur: &'a mut [Cursor],
    spill: &'a mut [Spill],
    sbits: &'a mut [u64],
    whist: &'a mut [f64],
    wout: &'a mut [V3],
}

/// Cut a [`PairPart`] before block `at_b`, whose spill region starts at entry `at_slot`
/// (absolute) and whose spill bits at word `at_word`.
fn pp_split<'a>(
    p: PairPart<'a>,
    at_b: usize,
    lists: &Lists,
    (at_slot, at_word): (usize, usize),
    stride: usize,
) -> (PairPart<'a>, PairPart<'a>) {
    let at_p = at_b * par::PARTICLE_CHUNK;
    let at = at_p - p.p0;
    let h_at = (lists.blk_hist[at_b] - lists.blk_hist[p.b0]) as usize;
    let b_at = (lists.blk_word[at_b] - lists.blk_word[p.b0]) as usize;
    let s_at = at_slot - p.s0;
    let sw_at = at_word - p.sw0;
    let w_at = lists.wall_blk[at_b] as usize - p.w0;
    let (f0, f1) = p.force.split_at_mut(at);
    let (t0, t1) = p.torque.split_at_mut(at);
    let (h0, h1) = p.hist.split_at_mut(h_at * stride);
    let (bi0, bi1) = p.bits.split_at_mut(b_at);
    let (c0, c1) = p.cur.split_at_mut(at_b - p.b0);
    let (s0, s1) = p.spill.split_at_mut(s_at);
    let (sb0, sb1) = p.sbits.split_at_mut(sw_at);
    let (wh0, wh1) = p.whist.split_at_mut(w_at * stride);
    let (wo0, wo1) = p.wout.split_at_mut(w_at);
    (
        PairPart {
            p0: p.p0,
            b0: p.b0,
            s0: p.s0,
            sw0: p.sw0,
            w0: p.w0,
            force: f0,
            torque: t0,
            hist: h0,
            bits: bi0,
            cur: c0,
            spill: s0,
            sbits: sb0,
            whist: wh0,
            wout: wo0,
        },
        PairPart {
            p0: at_p,
            b0: at_b,
            s0: at_slot,
            sw0: at_word,
            w0: p.w0 + w_at,
            force: f1,
            torque: t1,
            hist: h1,
            bits: bi1,
            cur: c1,
            spill: s1,
            sbits: sb1,
            whist: wh1,
            wout: wo1,
        },
    )
}

/// Bit 31 of a history source (in [`Scratch::srev_slot`] during a rebuild): the old entry had
/// the other orientation (history negated).
const CARRY_NEG: u32 = 1 << 31;

/// The most history values a sphere contact keeps (tangential 3 + rolling 3).
pub(crate) const MAX_STRIDE: usize = 6;

/// Permute pair history in place: afterwards entry `k` (of `src.len()` entries, `stride` values
/// each) holds the old entry `(src[k] & !CARRY_NEG) - 1` (negated with [`CARRY_NEG`]), or zeros
/// where `src[k] == 0`. Every old entry is the source of at most one new entry (a pair of
/// particles is listed once), so the moves form chains and cycles: the chains are started at
/// positions whose old values nobody needs and followed back to their sources, then every
/// cycle is turned with one entry held aside. `bits` (two per position: referenced, filled) is
/// scratch within its reserved capacity.
fn carry_in_place(hist: &mut Vec<f64>, src: &[u32], bits: &mut Vec<u64>, stride: usize) {
    let old_len = hist.len() / stride;
    let new_len = src.len();
    let len = old_len.max(new_len);
    hist.resize(len * stride, 0.0);
    bits.clear();
    bits.resize(len.div_ceil(32), 0);
    let get = |b: &[u64], x: usize, f: usize| b[x / 32] >> ((x % 32) * 2 + f) & 1 == 1;
    let set = |b: &mut [u64], x: usize, f: usize| b[x / 32] |= 1 << ((x % 32) * 2 + f);
    const REF: usize = 0;
    const DONE: usize = 1;
    let from = |k: usize| -> Option<(usize, bool)> {
        let v = src[k];
        if v == 0 {
            None
        } else {
            Some((((v & !CARRY_NEG) - 1) as usize, v & CARRY_NEG != 0))
        }
    };
    for k in 0..new_len {
        if let Some((o, _)) = from(k) {
            set(bits, o, REF);
        }
    }
    let mv = |hist: &mut [f64], to: usize, o: usize, neg: bool| {
        for v in 0..stride {
            let x = hist[o * stride + v];
            hist[to * stride + v] = if neg { -x } else { x };
        }
    };
    // Chains: start where the old value is not needed.
    for x in 0..len {
        if get(bits, x, REF) {
            continue;
        }
        let mut cur = x;
        while cur < new_len && !get(bits, cur, DONE) {
            set(bits, cur, DONE);
            match from(cur) {
                None => {
                    for v in &mut hist[cur * stride..(cur + 1) * stride] {
                        *v = 0.0;
                    }
                    break;
                }
                Some((o, neg)) => {
                    mv(hist, cur, o, neg);
                    cur = o;
                }
            }
        }
    }
    // Cycles: what is left has a source and is referenced.
    let mut held = [0.0f64; MAX_STRIDE];
    for x in 0..new_len {
        if get(bits, x, DONE) {
            continue;
        }
        held[..stride].copy_from_slice(&hist[x * stride..(x + 1) * stride]);
        let mut cur = x;
        loop {
            set(bits, cur, DONE);
            let Some((o, neg)) = from(cur) else {
                break;
            };
            if o != x && (o >= new_len || get(bits, o, DONE)) {
                // Not a cycle (cannot happen: every old entry has at most one new one).
                mv(hist, cur, o, neg);
                break;
            }
            if o == x {
                for v in 0..stride {
                    hist[cur * stride + v] = if neg { -held[v] } else { held[v] };
                }
                break;
            }
            mv(hist, cur, o, neg);
            cur = o;
        }
    }
    hist.truncate(new_len * stride);
}

const FORWARD: [(i32, i32, i32); 13] = [
    (1, 0, 0),
    (-1, 1, 0),
    (0, 1, 0),
    (1, 1, 0),
    (-1, -1, 1),
    (0, -1, 1),
    (1, -1, 1),
    (-1, 0, 1),
    (0, 0, 1),
    (1, 0, 1),
    (-1, 1, 1),
    (0, 1, 1),
    (1, 1, 1),
];

fn check_v3(field: &'static str, v: V3, id: Option<u32>) -> Result<V3> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::NonFinite { field, id })
    }
}

/// 1 / m of a particle of mass `m` (not stored: one division, the bits a stored value had).
#[inline(always)]
pub(crate) fn inv_mass(m: f64) -> f64 {
    1.0 / m
}

/// 1 / I of a sphere (or clump member) of mass `m` and radius `r`, I = 0.4 m r² (not stored).
#[inline(always)]
pub(crate) fn inv_inertia(m: f64, r: f64) -> f64 {
    1.0 / (0.4 * m * r * r)
}

/// Bit 31 of a [`Scratch::perm`] entry while [`permute_in_place`] runs: that destination is done.
const PERM_DONE: u32 = 1 << 31;

/// What [`permute_in_place`] asks its mover to do.
#[derive(Clone, Copy)]
enum Move {
    /// Copy element `from` to `to`.
    Copy { to: usize, from: usize },
    /// Hold element `from` aside (the start of a cycle).
    Hold(usize),
    /// Write the held element to `to` (the end of a cycle).
    Put(usize),
}

/// Apply a gather permutation in place, without a copy of the arrays: afterwards element `p`
/// (for `p < perm.len()`) holds what element `perm[p]` held before (of `n` elements; `perm`
/// is injective, values `< n`; elements no destination reads, the removed particles, are
/// overwritten or left beyond `perm.len()` for the caller to truncate). `mv` applies each
/// move to every particle array. The moves form chains (starting at a destination whose old
/// value nobody reads, marked 0 in `referenced`, n entries of scratch) and cycles (turned
/// with one element held aside). `perm` is restored on return (bit 31 marks the done
/// destinations meanwhile; the particle capacity is below 2^31).
fn permute_in_place(
    perm: &mut [u32],
    n: usize,
    referenced: &mut Vec<u32>,
    mut mv: impl FnMut(Move),
) {
    let m = perm.len();
    referenced.clear();
    referenced.resize(n, 0);
    for &o in perm.iter() {
        referenced[o as usize] = 1;
    }
    // Chains: from a destination whose old value is not needed, back along its sources until
    // a source that is not a destination (beyond `m`).
    for (x, &r) in referenced[..m].iter().enumerate() {
        if r != 0 {
            continue;
        }
        let mut cur = x;
        loop {
            let from = perm[cur] as usize;
            mv(Move::Copy { to: cur, from });
            perm[cur] |= PERM_DONE;
            if from >= m {
                break;
            }
            cur = from;
        }
    }
    // Cycles: every destination left reads from another destination left. A fixed point (most
    // of them in a bed already sorted) needs no move.
    for x in 0..m {
        if perm[x] & PERM_DONE != 0 {
            continue;
        }
        if perm[x] as usize == x {
            perm[x] |= PERM_DONE;
            continue;
        }
        mv(Move::Hold(x));
        let mut cur = x;
        loop {
            let from = perm[cur] as usize;
            perm[cur] |= PERM_DONE;
            if from == x {
                mv(Move::Put(cur));
                break;
            }
            mv(Move::Copy { to: cur, from });
            cur = from;
        }
    }
    for p in perm.iter_mut() {
        *p &= !PERM_DONE;
    }
}

/// One particle's values in every array [`World::rebuild`] permutes (the element held aside by
/// [`permute_in_place`]).
#[derive(Clone, Copy, Default)]
struct Held {
    id: u32,
    material: u32,
    body: u32,
    radius: f64,
    mass: f64,
    v3: [V3; 7],
}

/// The particle arrays [`World::rebuild`] permutes: position, velocity, spin, force, torque,
/// external force and torque (`v3`, the last two only with `ext`), and the clump body of each
/// particle (only with `clumps`).
struct ParticleArrays<'a> {
    ext: bool,
    clumps: bool,
    id: &'a mut Vec<u32>,
    material: &'a mut Vec<u32>,
    radius: &'a mut Vec<f64>,
    mass: &'a mut Vec<f64>,
    v3: [&'a mut Vec<V3>; 7],
    body: &'a mut Vec<u32>,
}

impl ParticleArrays<'_> {
    /// The number of `v3` arrays in use.
    fn nv3(&self) -> usize {
        if self.ext {
            7
        } else {
            5
        }
    }

    fn get(&self, i: usize) -> Held {
        let mut h = Held {
            id: self.id[i],
            material: self.material[i],
            body: if self.clumps { self.body[i] } else { 0 },
            radius: self.radius[i],
            mass: self.mass[i],
            v3: [V3::ZERO; 7],
        };
        for (k, a) in self.v3[..self.nv3()].iter().enumerate() {
            h.v3[k] = a[i];
        }
        h
    }

    fn set(&mut self, i: usize, h: &Held) {
        self.id[i] = h.id;
        self.material[i] = h.material;
        self.radius[i] = h.radius;
        self.mass[i] = h.mass;
        let nv3 = self.nv3();
        for (k, a) in self.v3[..nv3].iter_mut().enumerate() {
            a[i] = h.v3[k];
        }
        if self.clumps {
            self.body[i] = h.body;
        }
    }

    fn truncate(&mut self, m: usize) {
        self.id.truncate(m);
        self.material.truncate(m);
        self.radius.truncate(m);
        self.mass.truncate(m);
        let nv3 = self.nv3();
        for a in self.v3[..nv3].iter_mut() {
            a.truncate(m);
        }
        if self.clumps {
            self.body.truncate(m);
        }
    }
}

impl World {
    /// Create an empty world. All memory is reserved here; stepping never allocates.
    pub fn new(cfg: WorldConfig) -> Result<World> {
        positive("time step dt", cfg.dt)?;
        positive("skin", cfg.skin)?;
        positive("max_radius", cfg.max_radius)?;
        check_v3("gravity", cfg.gravity, None)?;
        check_v3("domain lower corner", cfg.domain_lo, None)?;
        check_v3("domain upper corner", cfg.domain_hi, None)?;
        let ext = cfg.domain_hi - cfg.domain_lo;
        for e in [ext.x, ext.y, ext.z] {
            positive("domain extent (hi - lo)", e)?;
        }
        positive("timestep rayleigh_fraction", cfg.timestep.rayleigh_fraction)?;
        positive(
            "timestep collision_fraction",
            cfg.timestep.collision_fraction,
        )?;
        positive(
            "characteristic velocity",
            cfg.timestep.characteristic_velocity,
        )?;
        positive("max_overlap_fraction", cfg.timestep.max_overlap_fraction)?;
        cfg.contact.validate()?;
        cfg.default_pair.validate()?;
        if cfg.capacity.particles == 0 || cfg.capacity.particles > (u32::MAX - 1) / 2 {
            return Err(Error::InvalidParameter {
                what: "particle capacity",
                value: cfg.capacity.particles as f64,
                valid: "1 ..= 2^31 - 1",
            });
        }
        if cfg.capacity.pairs > (1 << 31) - 2 {
            return Err(Error::InvalidParameter {
                what: "pair capacity",
                value: cfg.capacity.pairs as f64,
                valid: "0 ..= 2^31 - 2",
            });
        }
        let cell = 2.0 * cfg.max_radius + cfg.skin;
        let dims = |e: f64| -> f64 { math::max(1.0, math::ceil(e / cell)) };
        let (nx, ny, nz) = (dims(ext.x), dims(ext.y), dims(ext.z));
        let ncells = nx * ny * nz;
        if ncells > cfg.capacity.cells as f64 {
            return Err(Error::Capacity {
                kind: CapacityKind::Cells,
                capacity: cfg.capacity.cells as u64,
                needed: if ncells < 1.8e19 {
                    ncells as u64
                } else {
                    u64::MAX
                },
            });
        }
        let grid = Grid {
            lo: cfg.domain_lo,
            inv_cell: 1.0 / cell,
            nx: nx as u32,
            ny: ny as u32,
            nz: nz as u32,
        };
        let materials = MaterialTable::new(cfg.capacity.materials, cfg.default_pair)?;
        let stride = cfg.contact.history_len().max(1) as u32;
        let n = cfg.capacity.particles as usize;
        let mut w = World {
            cfg,
            materials,
            walls: Vec::with_capacity(cfg.capacity.walls as usize),
            grid,
            step: 0,
            next_id: 0,
            stride,
            id: Vec::with_capacity(n),
            material: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            force: Vec::with_capacity(n),
            torque: Vec::with_capacity(n),
            ext_force: Vec::new(),
            ext_torque: Vec::new(),
            pos0: Vec::with_capacity(n),
            wall_off0: Vec::with_capacity(cfg.capacity.walls as usize),
            lists: Lists::with_capacity(&cfg.capacity, stride as usize, true),
            meshes: Default::default(),
            clumps: Default::default(),
            sqs: Default::default(),
            lists_valid: false,
            forces_valid: false,
            dt_checked: false,
            poisoned: false,
            removed_total: 0,
            removed_log: Vec::with_capacity(cfg.capacity.removal_log as usize),
            removed_log_overflow: 0,
            stats: Stats::default(),
            scratch: Scratch::default(),
        };
        w.lists.pair_start.push(0);
        w.lists.blk_hist.push(0);
        w.lists.blk_word.push(0);
        w.lists.wall_blk.push(0);
        w.alloc_scratch();
        Ok(w)
    }

    pub(crate) fn alloc_scratch(&mut self) {
        let c = self.cfg.capacity;
        let n = c.particles as usize;
        let ncells = (self.grid.nx * self.grid.ny * self.grid.nz) as usize;
        let s = &mut self.scratch;
        s.back = Lists::with_capacity(&c, self.stride as usize, false);
        s.carry_bits = Vec::with_capacity(
            ((c.pairs as usize).div_ceil(32) + 1).max(crate::hist::word_capacity(&c)),
        );
        s.spill = Vec::with_capacity(c.pairs as usize);
        s.spill_start = Vec::with_capacity(n.div_ceil(par::PARTICLE_CHUNK) + 2);
        s.spill_bits = Vec::with_capacity(crate::hist::word_capacity(&c));
        s.spill_word = Vec::with_capacity(crate::hist::block_capacity(&c) + 1);
        s.spill_wpos = Vec::with_capacity(crate::hist::word_capacity(&c));
        s.spill_reg = Vec::with_capacity(crate::hist::block_capacity(&c) + 1);
        s.spill_used = Vec::with_capacity(crate::hist::block_capacity(&c));
        s.blk_cur = Vec::with_capacity(crate::hist::block_capacity(&c));
        s.wall_out = Vec::with_capacity(c.wall_contacts as usize);
        s.srev_start = Vec::with_capacity(n + 2);
        s.srev_slot = Vec::with_capacity(c.pairs as usize);
        s.cell_rank = self.grid.morton_ranks();
        s.cell_start = Vec::with_capacity(ncells + 2);
        s.perm = Vec::with_capacity(n);
        // Scratch of the clump and superquadric rebuilds only (never touched by spheres).
        s.tmp_u32 = Vec::with_capacity(n);
        s.pending_removal = Vec::with_capacity(n);
        s.wall_force = Vec::with_capacity(c.walls as usize);
        s.wall_offset = Vec::with_capacity(c.walls as usize);
        s.wall_velocity = Vec::with_capacity(c.walls as usize);
    }

    // ----------------------------------------------------------------------------------------
    // Building the scene
    // ----------------------------------------------------------------------------------------

    /// Add a material; returns its index.
    pub fn add_material(&mut self, m: Material) -> Result<u32> {
        let model = self.cfg.contact;
        let i = self.materials.add(m, &model)?;
        self.dt_checked = false;
        Ok(i)
    }

    /// Set the pair properties of materials `a` and `b` (symmetric).
    pub fn set_pair(&mut self, a: u32, b: u32, p: PairProps) -> Result<()> {
        let model = self.cfg.contact;
        self.materials.set_pair(a, b, p, &model)
    }

    /// Add a wall; returns its index.
    pub fn add_wall(&mut self, wall: Wall) -> Result<u32> {
        let shape = wall.shape.normalized()?;
        if self.sqs.on() {
            crate::world_sq::check_wall_shape(&shape)?;
        }
        let mat = self.materials.get(wall.material)?;
        let _ = mat;
        let mo = wall.motion;
        check_v3("wall velocity", mo.velocity, None)?;
        if mo.start.is_nan() || mo.end.is_nan() || mo.end < mo.start {
            return Err(Error::InvalidParameter {
                what: "wall motion window",
                value: mo.end - mo.start,
                valid: "start <= end, not NaN",
            });
        }
        if self.walls.len() >= self.cfg.capacity.walls as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Walls,
                capacity: self.cfg.capacity.walls as u64,
                needed: self.walls.len() as u64 + 1,
            });
        }
        self.walls.push(Wall { shape, ..wall });
        self.wall_off0.push(V3::ZERO);
        self.scratch.wall_force.push(V3::ZERO);
        self.lists_valid = false;
        self.forces_valid = false;
        self.dt_checked = false;
        Ok(self.walls.len() as u32 - 1)
    }

    /// Check a particle as [`World::add_particle`] would, without adding it. `id` is the id it
    /// would get (used in error values).
    pub fn check_particle(&self, p: &ParticleSpec, id: u32) -> Result<()> {
        check_v3("position", p.position, Some(id))?;
        check_v3("velocity", p.velocity, Some(id))?;
        check_v3("angular velocity", p.omega, Some(id))?;
        if p.radius.is_nan() || p.radius.is_infinite() {
            return Err(Error::NonFinite {
                field: "radius",
                id: Some(id),
            });
        }
        if p.radius <= 0.0 {
            return Err(Error::InvalidParticle {
                id,
                what: "particle radius",
                value: p.radius,
                valid: "> 0",
            });
        }
        if p.radius > self.cfg.max_radius {
            return Err(Error::InvalidParticle {
                id,
                what: "particle radius (larger than the world's max_radius)",
                value: p.radius,
                valid: "<= max_radius set at creation",
            });
        }
        let m = self.materials.get(p.material)?;
        if m.rigid {
            return Err(Error::Unsupported {
                what: "a particle of a rigid material",
            });
        }
        if !self.inside(p.position) {
            return Err(self.out_of_domain(id, p.position));
        }
        Ok(())
    }

    /// Add particles all or none: every spec is checked (and the capacity) before any is added.
    /// Returns the id of the first; the others follow consecutively.
    pub fn add_particles(&mut self, ps: &[ParticleSpec]) -> Result<u32> {
        let first = self.next_id;
        if self.len() + ps.len() > self.cfg.capacity.particles as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: self.cfg.capacity.particles as u64,
                needed: (self.len() + ps.len()) as u64,
            });
        }
        if (first as u64) + ps.len() as u64 >= u32::MAX as u64 {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: u32::MAX as u64,
                needed: first as u64 + ps.len() as u64,
            });
        }
        for (k, p) in ps.iter().enumerate() {
            self.check_particle(p, first + k as u32)?;
        }
        for p in ps {
            self.add_particle(*p)?;
        }
        Ok(first)
    }

    /// The id the next added particle gets.
    pub fn next_id(&self) -> u32 {
        self.next_id
    }

    /// Add a particle; returns its id (ids are stable and never reused).
    pub fn add_particle(&mut self, p: ParticleSpec) -> Result<u32> {
        let id = self.next_id;
        self.check_particle(&p, id)?;
        let m = *self.materials.get(p.material)?;
        if self.len() >= self.cfg.capacity.particles as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: self.cfg.capacity.particles as u64,
                needed: self.len() as u64 + 1,
            });
        }
        if self.next_id == u32::MAX {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: u32::MAX as u64,
                needed: u32::MAX as u64 + 1,
            });
        }
        let r = p.radius;
        let mass = m.density * (4.0 / 3.0) * math::PI * r * r * r;
        self.id.push(id);
        self.material.push(p.material);
        self.radius.push(r);
        self.mass.push(mass);
        self.pos.push(p.position);
        self.vel.push(p.velocity);
        self.omega.push(p.omega);
        self.force.push(self.cfg.gravity * mass);
        self.torque.push(V3::ZERO);
        if self.ext_on() {
            self.ext_force.push(V3::ZERO);
            self.ext_torque.push(V3::ZERO);
        }
        self.pos0.push(p.position);
        if self.clumps.on() {
            self.clumps.body.push(crate::world_clump::NO_BODY);
        }
        if self.sqs.on() {
            let l = &mut self.sqs.lists;
            l.start.push(*l.start.last().unwrap_or(&0));
            l.wall_start.push(*l.wall_start.last().unwrap_or(&0));
            self.sqs.shape_of.push(crate::world_sq::NO_SHAPE);
        }
        let lp = *self.lists.pair_start.last().unwrap_or(&0);
        self.lists.pair_start.push(lp);
        if !self.meshes.walls.is_empty() {
            let lm = *self.meshes.start.last().unwrap_or(&0);
            self.meshes.start.push(lm);
        }
        if self.len() % par::PARTICLE_CHUNK == 1 {
            // The new particle starts a block (without wall entries).
            let lw = *self.lists.wall_blk.last().unwrap_or(&0);
            self.lists.wall_blk.push(lw);
        }
        self.next_id += 1;
        self.lists_valid = false;
        self.forces_valid = false;
        self.dt_checked = false;
        Ok(id)
    }

    fn inside(&self, x: V3) -> bool {
        let lo = self.cfg.domain_lo;
        let hi = self.cfg.domain_hi;
        x.x >= lo.x && x.x <= hi.x && x.y >= lo.y && x.y <= hi.y && x.z >= lo.z && x.z <= hi.z
    }

    fn out_of_domain(&self, id: u32, x: V3) -> Error {
        Error::OutOfDomain {
            id,
            position: x.to_array(),
            lo: self.cfg.domain_lo.to_array(),
            hi: self.cfg.domain_hi.to_array(),
        }
    }

    // ----------------------------------------------------------------------------------------
    // Access
    // ----------------------------------------------------------------------------------------

    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }
    pub fn materials(&self) -> &MaterialTable {
        &self.materials
    }
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    pub fn step_count(&self) -> u64 {
        self.step
    }
    pub fn time(&self) -> f64 {
        self.step as f64 * self.cfg.dt
    }
    pub fn dt(&self) -> f64 {
        self.cfg.dt
    }
    pub fn ids(&self) -> &[u32] {
        &self.id
    }
    pub fn particle_materials(&self) -> &[u32] {
        &self.material
    }
    pub fn radii(&self) -> &[f64] {
        &self.radius
    }
    pub fn masses(&self) -> &[f64] {
        &self.mass
    }
    pub fn positions(&self) -> &[V3] {
        &self.pos
    }
    pub fn velocities(&self) -> &[V3] {
        &self.vel
    }
    pub fn omegas(&self) -> &[V3] {
        &self.omega
    }
    /// Total force on each particle at the last evaluation (contacts + gravity + external).
    pub fn forces(&self) -> &[V3] {
        &self.force
    }
    pub fn torques(&self) -> &[V3] {
        &self.torque
    }
    /// External forces per particle (as set by [`World::set_external`]); **empty** until
    /// the first `set_external` call (all zero then), one entry per particle after it.
    pub fn external_forces(&self) -> &[V3] {
        &self.ext_force
    }
    /// External torques per particle (empty until the first `set_external`, as
    /// [`World::external_forces`]).
    pub fn external_torques(&self) -> &[V3] {
        &self.ext_torque
    }
    /// Whether external loads are stored (after the first [`World::set_external`]).
    pub(crate) fn ext_on(&self) -> bool {
        !self.ext_force.is_empty()
    }
    pub fn stats(&self) -> Stats {
        self.stats
    }
    /// Pair passes in which a particle block had more new contacts than its history region
    /// or its spill region had room for, so that the regions were laid out again
    /// (core/src/hist.rs). Neither the bits nor the forces depend on it; it is a measure of
    /// the regions' slack.
    pub fn history_repacks(&self) -> u64 {
        self.scratch.hist_repacks
    }
    /// Of [`World::history_repacks`], the passes in which a block's spill region (its
    /// contacts with particles of other blocks) was full.
    pub fn spill_overflows(&self) -> u64 {
        self.scratch.spill_overflows
    }
    /// Particles removed at outlets so far (exact count).
    pub fn removed_total(&self) -> u64 {
        self.removed_total
    }
    /// The first removals, individually (up to `capacity.removal_log`).
    pub fn removed_log(&self) -> &[Removed] {
        &self.removed_log
    }
    /// Removals that were counted but did not fit the log.
    pub fn removed_log_overflow(&self) -> u64 {
        self.removed_log_overflow
    }
    pub fn is_poisoned(&self) -> bool {
        self.poisoned
    }

    /// Storage index of particle `id` (storage order changes at list rebuilds).
    pub fn index_of(&self, id: u32) -> Result<usize> {
        self.id
            .iter()
            .position(|&x| x == id)
            .ok_or(Error::BadId { id })
    }

    /// Set the external force and torque on the particle at storage index `i` (kept until
    /// changed; it acts from the next half kick on). The fluid coupling uses this.
    pub fn set_external(&mut self, i: usize, force: V3, torque: V3) -> Result<()> {
        if i >= self.len() {
            return Err(Error::InvalidParameter {
                what: "particle index",
                value: i as f64,
                valid: "< number of particles",
            });
        }
        let id = self.id[i];
        check_v3("external force", force, Some(id))?;
        check_v3("external torque", torque, Some(id))?;
        if !self.ext_on() {
            // First use: the arrays are created here, at the world's particle capacity, all
            // zero (between steps; stepping itself still allocates nothing).
            let cap = self.cfg.capacity.particles as usize;
            let n = self.len();
            for v in [&mut self.ext_force, &mut self.ext_torque] {
                v.reserve_exact(cap.max(n));
                v.resize(n, V3::ZERO);
            }
        }
        // Applied at once: the stored total force (used by the next half kick) is corrected by
        // the change, so no extra force evaluation is needed.
        if self.clumps.on() && self.clumps.body[i] != crate::world_clump::NO_BODY {
            let c = &mut self.clumps;
            let b = c.body[i] as usize;
            let df = force - self.ext_force[i];
            c.force[b] += df;
            c.torque[b] += (self.pos[i] - c.pos[b]).cross(df) + (torque - self.ext_torque[i]);
        }
        self.force[i] = self.force[i] - self.ext_force[i] + force;
        self.torque[i] = self.torque[i] - self.ext_torque[i] + torque;
        self.ext_force[i] = force;
        self.ext_torque[i] = torque;
        Ok(())
    }

    /// Set velocity and angular velocity of the particle at storage index `i` (contact forces
    /// already evaluated are not recomputed: the new velocity enters at the next evaluation).
    pub fn set_velocity(&mut self, i: usize, v: V3, w: V3) -> Result<()> {
        if i >= self.len() {
            return Err(Error::InvalidParameter {
                what: "particle index",
                value: i as f64,
                valid: "< number of particles",
            });
        }
        let id = self.id[i];
        if self.clumps.on() && self.clumps.body[i] != crate::world_clump::NO_BODY {
            return Err(Error::Unsupported {
                what: "set_velocity on a clump member (use set_clump_velocity on its body)",
            });
        }
        check_v3("velocity", v, Some(id))?;
        check_v3("angular velocity", w, Some(id))?;
        self.vel[i] = v;
        self.omega[i] = w;
        Ok(())
    }

    /// Force on each wall at the last evaluation (the reaction of the particles on it).
    pub fn wall_forces(&self) -> &[V3] {
        &self.scratch.wall_force
    }

    /// Offset of wall `w` at the current time.
    pub fn wall_offset(&self, w: usize) -> V3 {
        self.walls[w].motion.offset(self.time())
    }

    /// The critical steps of the present particles: (Rayleigh, collision time at the
    /// characteristic velocity), minima over particles (and particle-wall pairs).
    pub fn critical_steps(&self) -> (f64, f64) {
        let v = self.cfg.timestep.characteristic_velocity;
        let mut ray = f64::INFINITY;
        let mut col = f64::INFINITY;
        let mut last: Option<(u64, u32)> = None;
        for i in 0..self.len() {
            let key = (self.radius[i].to_bits(), self.material[i]);
            if last == Some(key) {
                continue;
            }
            last = Some(key);
            let m = self.materials.materials()[self.material[i] as usize];
            ray = math::min(ray, timestep::rayleigh(self.radius[i], &m));
            let r = self.radius[i];
            let mass = self.mass[i];
            let c = self.materials.coeffs(self.material[i], self.material[i]);
            col = math::min(
                col,
                timestep::collision_time(&self.cfg.contact, c.e_star, 0.5 * r, 0.5 * mass, v),
            );
            for w in &self.walls {
                if let Ok(c) = self.materials.checked_coeffs(self.material[i], w.material) {
                    col = math::min(
                        col,
                        timestep::collision_time(&self.cfg.contact, c.e_star, r, mass, v),
                    );
                }
            }
        }
        (ray, col)
    }

    fn check_dt(&mut self) -> Result<()> {
        if self.dt_checked {
            return Ok(());
        }
        let t = self.cfg.timestep;
        if !t.allow_unstable && !self.is_empty() {
            let (ray, col) = self.critical_steps();
            let dt = self.cfg.dt;
            if dt > t.rayleigh_fraction * ray || dt > t.collision_fraction * col {
                return Err(Error::UnstableTimestep {
                    dt,
                    rayleigh: ray,
                    collision: col,
                    rayleigh_fraction: t.rayleigh_fraction,
                    collision_fraction: t.collision_fraction,
                });
            }
        }
        self.dt_checked = true;
        Ok(())
    }

    // ----------------------------------------------------------------------------------------
    // Stage timing
    // ----------------------------------------------------------------------------------------

    /// Switch the per-stage wall-clock timing on or off (off by default; with `std` only —
    /// without it the times stay zero). Switching it on resets the accumulated times.
    pub fn set_stage_timing(&mut self, on: bool) {
        self.scratch.timing = on;
        self.scratch.stage_s = [0.0; 4];
    }

    /// Cap the instruction set of the pair kernel (`None`, the default: the best the processor
    /// supports; see [`crate::simd`]). The results are the same bits on every level; this is for
    /// comparisons and tests.
    pub fn set_isa_limit(&mut self, limit: Option<crate::simd::Isa>) {
        self.scratch.isa_limit = limit;
    }

    /// The instruction set the pair kernel runs on.
    pub fn isa(&self) -> crate::simd::Isa {
        self.scratch
            .isa_limit
            .unwrap_or(crate::simd::Isa::Avx512)
            .supported()
    }

    /// Seconds spent per stage since timing was switched on: stage 1 (half kick, drift and
    /// checks), neighbour-list rebuilds, the pair pass (pairs and walls), and the gather pass
    /// that adds the spill slots and applies the second half kick (plus the wall reactions, and
    /// inside [`World::run`] the next step's fused stage 1); each entry carries its name
    /// (`integrate`, `neighbour`, `pairs+walls`, `gather+kick`).
    pub fn stage_times(&self) -> [(&'static str, f64); 4] {
        let t = self.scratch.stage_s;
        [
            (STAGES[0], t[0]),
            (STAGES[1], t[1]),
            (STAGES[2], t[2]),
            (STAGES[3], t[3]),
        ]
    }

    #[inline(always)]
    pub(crate) fn tic(&self) -> Tic {
        #[cfg(feature = "std")]
        {
            Tic(if self.scratch.timing {
                Some(std::time::Instant::now())
            } else {
                None
            })
        }
        #[cfg(not(feature = "std"))]
        {
            Tic()
        }
    }

    /// Add the time since `t` to `stage`; returns the new start.
    #[inline(always)]
    pub(crate) fn toc(&mut self, t: Tic, stage: usize) -> Tic {
        #[cfg(feature = "std")]
        {
            if let Some(t0) = t.0 {
                let now = std::time::Instant::now();
                self.scratch.stage_s[stage] += (now - t0).as_secs_f64();
                return Tic(Some(now));
            }
            t
        }
        #[cfg(not(feature = "std"))]
        {
            let _ = stage;
            t
        }
    }

    // ----------------------------------------------------------------------------------------
    // Stepping
    // ----------------------------------------------------------------------------------------

    /// Advance `n` steps.
    ///
    /// Within the run, the last pass of each step but the last also performs the first stage
    /// of the next step (half kick, drift, checks) for scenes of spheres and walls: one pass over
    /// the particles and one parallel region fewer per step, with the arithmetic — and the bits —
    /// of separate steps.
    pub fn run(&mut self, n: u64) -> Result<()> {
        if n < 2 {
            return (0..n).try_for_each(|_| self.step_fused(false));
        }
        par::with_workers_awake(|| (0..n).try_for_each(|k| self.step_fused(k + 1 < n)))
    }

    /// Advance one step (velocity Verlet). On error the world is left as it was at the point of
    /// failure and refuses further steps ([`Error::Poisoned`]); the time-step check is the
    /// exception: it fails before anything moved and leaves the world usable.
    pub fn step(&mut self) -> Result<()> {
        self.step_fused(false)
    }

    /// [`World::step`]; with `fuse`, the step's gather pass may also run the next step's
    /// stage 1 ([`World::run`]), whose result the next step then takes instead of its own pass.
    fn step_fused(&mut self, fuse: bool) -> Result<()> {
        if self.poisoned {
            return Err(Error::Poisoned);
        }
        // With a fused stage 1 pending (inside `run`) the check passed in the step before and
        // nothing changed since.
        if self.scratch.stage1.is_none() {
            self.check_dt()?;
        }
        let r = self.step_inner(fuse);
        if r.is_err() {
            self.poisoned = true;
            self.scratch.stage1 = None;
        }
        r
    }

    /// Queue particle `i` for removal at the next rebuild; a body member queues its whole body
    /// (each particle once).
    fn queue_removal(&mut self, i: usize) {
        let pending = &mut self.scratch.pending_removal;
        let body = self
            .clumps
            .body
            .get(i)
            .copied()
            .unwrap_or(crate::world_clump::NO_BODY);
        if body == crate::world_clump::NO_BODY {
            pending.push(i as u32);
            return;
        }
        let c = &self.clumps;
        let b = body as usize;
        let members = &c.member_idx[c.member_start[b] as usize..c.member_start[b + 1] as usize];
        if pending.contains(&members[0]) {
            return;
        }
        pending.extend_from_slice(members);
    }

    fn update_wall_kinematics(&mut self, t: f64) {
        let s = &mut self.scratch;
        s.wall_offset.clear();
        s.wall_velocity.clear();
        for w in &self.walls {
            s.wall_offset.push(w.motion.offset(t));
            s.wall_velocity.push(w.motion.velocity_at(t));
        }
    }

    fn step_inner(&mut self, fuse: bool) -> Result<()> {
        if !self.lists_valid || !self.forces_valid {
            self.update_wall_kinematics(self.time());
            if !self.lists_valid {
                self.rebuild()?;
            }
            let (bad, _) = self.compute_forces(0.0, None, false);
            self.check_overlap(bad)?;
            self.add_mesh_forces(0.0)?;
            if self.sqs.on() {
                self.sq_forces(0.0)?;
            }
            if self.clumps.on() {
                self.clump_gather(None);
            }
            self.forces_valid = true;
        }
        let dt = self.cfg.dt;
        let h = 0.5 * dt;
        let t0 = self.tic();
        // Stage 1 already done by the last step's fused gather pass (`World::run`)?
        let fused = self.scratch.stage1.take();
        // Stage 1 of the clumps first (core/src/world_clump.rs): the bodies move and set their
        // members, which the particle pass below then only checks.
        if self.clumps.on() && fused.is_none() {
            self.clump_drift(h, dt);
        }
        // Stage 1: half kick + drift (+ largest displacement since the last build, checks).
        let (max_d2, first_bad, n_out) = match fused {
            Some(r) => r,
            None => {
                let member = &self.clumps.body;
                let force = &self.force;
                let torque = &self.torque;
                let (mass, radius) = (&self.mass, &self.radius);
                let pos0 = &self.pos0;
                let lo = self.cfg.domain_lo;
                let hi = self.cfg.domain_hi;
                par::chunks3_reduce(
                    &mut self.pos,
                    &mut self.vel,
                    &mut self.omega,
                    par::PARTICLE_CHUNK,
                    STAGE1_NONE,
                    |ci, x, v, w| {
                        let base = ci * par::PARTICLE_CHUNK;
                        let mut r = STAGE1_NONE;
                        for l in 0..x.len() {
                            let i = base + l;
                            let (xi, vi, wi) =
                                if !member.is_empty() && member[i] != crate::world_clump::NO_BODY {
                                    // A clump member: already moved with its body.
                                    (x[l], v[l], w[l])
                                } else {
                                    let (m, r) = (mass[i], radius[i]);
                                    let vi = v[l] + force[i] * (h * inv_mass(m));
                                    let wi = w[l] + torque[i] * (h * inv_inertia(m, r));
                                    let xi = x[l] + vi * dt;
                                    v[l] = vi;
                                    w[l] = wi;
                                    x[l] = xi;
                                    (xi, vi, wi)
                                };
                            r = stage1_check(r, i, xi, vi, wi, pos0[i], lo, hi);
                        }
                        r
                    },
                    stage1_join,
                )
            }
        };
        if first_bad != u32::MAX {
            let i = first_bad as usize;
            let field = if !self.pos[i].is_finite() {
                "position"
            } else if !self.vel[i].is_finite() {
                "velocity"
            } else {
                "angular velocity"
            };
            return Err(Error::NonFinite {
                field,
                id: Some(self.id[i]),
            });
        }
        if n_out > 0 {
            // Sequential pass (rare): report the first in storage order, or queue removals
            // (a rigid body leaves whole: all its members, once).
            for i in 0..self.len() {
                let x = self.pos[i];
                if !self.inside(x) {
                    match self.cfg.on_exit {
                        ExitPolicy::Error => return Err(self.out_of_domain(self.id[i], x)),
                        ExitPolicy::Remove => self.queue_removal(i),
                    }
                }
            }
        }
        self.step += 1;
        let t = self.time();
        self.update_wall_kinematics(t);
        let half_skin = 0.5 * self.cfg.skin;
        let mut rebuild = max_d2 > half_skin * half_skin
            || !self.scratch.pending_removal.is_empty()
            || self.meshes.moved(t, half_skin);
        for (w, off) in self.scratch.wall_offset.iter().enumerate() {
            if (*off - self.wall_off0[w]).norm2() > half_skin * half_skin {
                rebuild = true;
            }
        }
        let t0 = self.toc(t0, 0);
        if rebuild {
            self.rebuild()?;
        }
        self.toc(t0, 1);
        // Stage 3: forces at the new positions (half-step velocities), history advanced by dt.
        // Stage 4 (the second half kick) runs inside the gather pass — unless the scene has
        // mesh walls, whose forces (a sequential pass, core/src/world_mesh.rs) must be added
        // first; then the kick is a separate pass (same arithmetic).
        let has_meshes = !self.meshes.walls.is_empty();
        let sq_on = self.sqs.on();
        let sep_kick = has_meshes || sq_on;
        // Fused with the next step's stage 1 (see `World::run`) only where nothing follows the
        // gather pass: no mesh walls, superquadrics or clumps.
        let fuse = fuse && !sep_kick && !self.clumps.on();
        let (bad, next) = self.compute_forces(dt, if sep_kick { None } else { Some(h) }, fuse);
        self.check_overlap(bad)?;
        self.scratch.stage1 = next;
        if has_meshes {
            self.add_mesh_forces(dt)?;
        }
        if sq_on {
            self.sq_forces(dt)?;
        }
        if sep_kick {
            let force = &self.force;
            let torque = &self.torque;
            let (mass, radius) = (&self.mass, &self.radius);
            par::chunks2(
                &mut self.vel,
                par::PARTICLE_CHUNK,
                &mut self.omega,
                par::PARTICLE_CHUNK,
                |ci, v, w| {
                    let base = ci * par::PARTICLE_CHUNK;
                    for l in 0..v.len() {
                        let i = base + l;
                        let (m, r) = (mass[i], radius[i]);
                        v[l] += force[i] * (h * inv_mass(m));
                        w[l] += torque[i] * (h * inv_inertia(m, r));
                    }
                },
            );
        }
        if self.clumps.on() {
            self.clump_gather(Some(h));
        }
        Ok(())
    }

    // ----------------------------------------------------------------------------------------
    // Neighbour lists
    // ----------------------------------------------------------------------------------------

    /// Rebuild the Verlet lists: sort particles by cell (counting sort, stable), find pairs within
    /// r_i + r_j + skin in the same and 13 forward cells, carry contact history over from the old
    /// list, build wall lists, then apply the new order to all particle arrays. On a capacity
    /// error nothing has been changed.
    fn rebuild(&mut self) -> Result<()> {
        let r = self.rebuild_lists();
        if r.is_err() {
            // The spill index was the rebuild's scratch: make it again for the old lists.
            self.build_reverse();
        }
        r
    }

    /// [`World::rebuild`]. The spill index of the pair pass (`srev_start`, `srev_slot`) is
    /// rebuilt from the new lists at the end and holds no state meanwhile, so its buffers are
    /// the scratch: `srev_start` the cell of each particle, then the marks of the in-place
    /// permutation; `srev_slot` where each new pair's history comes from in the old list
    /// (`1 + old entry`, [`CARRY_NEG`] set when the old entry had the other orientation; 0:
    /// none).
    fn rebuild_lists(&mut self) -> Result<()> {
        let n = self.len();
        let grid = self.grid;
        let ncells = (grid.nx * grid.ny * grid.nz) as usize;
        let skin = self.cfg.skin;
        let stride = self.stride as usize;
        let t_now = self.time();
        let s = &mut self.scratch;
        // Cell of each particle; removed ones get u32::MAX.
        s.srev_start.clear();
        for i in 0..n {
            s.srev_start
                .push(s.cell_rank[grid.index(grid.coords(self.pos[i])) as usize]);
        }
        for &i in &s.pending_removal {
            s.srev_start[i as usize] = u32::MAX;
        }
        // Counting sort (stable), without a cursor array: cell c's count goes to entry c + 2,
        // so after the prefix sum entry c + 1 is c's start, used as its cursor, and ends as
        // c's end, the start of c + 1.
        s.cell_start.clear();
        s.cell_start.resize(ncells + 2, 0);
        for &c in &s.srev_start {
            if c != u32::MAX {
                s.cell_start[c as usize + 2] += 1;
            }
        }
        for c in 1..ncells + 1 {
            s.cell_start[c + 1] += s.cell_start[c];
        }
        let n_new = s.cell_start[ncells + 1] as usize;
        s.perm.clear();
        s.perm.resize(n_new, 0);
        for (i, &c) in s.srev_start.iter().enumerate() {
            if c != u32::MAX {
                let slot = &mut s.cell_start[c as usize + 1];
                s.perm[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        s.cell_start.truncate(ncells + 1);
        // Build new lists into the back buffers, in new index space.
        let old = &self.lists;
        // The old slots' ranks (for `Lists::slot_of`), in the history carry's scratch.
        old.rank_prefix(&mut s.carry_bits);
        let prefix = &s.carry_bits;
        let back = &mut s.back;
        back.clear();
        let carry = &mut s.srev_slot;
        carry.clear();
        let cap_pairs = self.cfg.capacity.pairs as usize;
        let cap_walls = self.cfg.capacity.wall_contacts as usize;
        let mut needed_pairs = 0usize;
        let mut needed_walls = 0usize;
        let body = &self.clumps.body;
        let shape = &self.sqs.shape_of;
        for p in 0..n_new {
            let io = s.perm[p] as usize;
            let xi = self.pos[io];
            let ri = self.radius[io];
            back.pair_start.push(back.pair_j.len() as u32);
            if p % par::PARTICLE_CHUNK == 0 {
                back.wall_blk.push(back.wall_p.len() as u32);
            }
            let c = s.srev_start[io];
            let cc = grid.coords(xi);
            // Same cell, later particles; then the 13 forward cells.
            let bi = if body.is_empty() {
                crate::world_clump::NO_BODY
            } else {
                body[io]
            };
            // Superquadric pairs and walls go into their own list (core/src/world_sq.rs).
            let sq_on = !shape.is_empty();
            let sq_i = sq_on && shape[io] != crate::world_sq::NO_SHAPE;
            let mut visit = |q0: usize, q1: usize, back: &mut Lists, carry: &mut Vec<u32>| {
                for q in q0..q1 {
                    let jo = s.perm[q] as usize;
                    if bi != crate::world_clump::NO_BODY && body[jo] == bi {
                        // Members of one clump never touch each other.
                        continue;
                    }
                    if sq_on && (sq_i || shape[jo] != crate::world_sq::NO_SHAPE) {
                        continue;
                    }
                    let d = self.pos[jo] - xi;
                    let cut = ri + self.radius[jo] + skin;
                    if d.norm2() < cut * cut {
                        needed_pairs += 1;
                        if back.pair_j.len() >= cap_pairs {
                            continue;
                        }
                        back.pair_j.push(q as u32);
                        // Where the history comes from: the slot of the same orientation in
                        // io's old row, or of the reversed one in jo's (0: none; copied in
                        // place after the build succeeds).
                        let mut src = 0u32;
                        let mut found = false;
                        let (a, b) = (old.pair_start[io] as usize, old.pair_start[io + 1] as usize);
                        for k in a..b {
                            if old.pair_j[k] as usize == jo {
                                src = old.slot_of(k, io, prefix).map_or(0, |x| x + 1);
                                found = true;
                                break;
                            }
                        }
                        if !found {
                            let (a, b) =
                                (old.pair_start[jo] as usize, old.pair_start[jo + 1] as usize);
                            for k in a..b {
                                if old.pair_j[k] as usize == io {
                                    src = old
                                        .slot_of(k, jo, prefix)
                                        .map_or(0, |x| (x + 1) | CARRY_NEG);
                                    break;
                                }
                            }
                        }
                        carry.push(src);
                    }
                }
            };
            let cend = s.cell_start[c as usize + 1] as usize;
            visit(p + 1, cend, back, carry);
            for &(dx, dy, dz) in FORWARD.iter() {
                let x = cc.0 as i32 + dx;
                let y = cc.1 as i32 + dy;
                let z = cc.2 as i32 + dz;
                if x < 0
                    || y < 0
                    || z < 0
                    || x >= grid.nx as i32
                    || y >= grid.ny as i32
                    || z >= grid.nz as i32
                {
                    continue;
                }
                let cn = s.cell_rank[grid.index((x as u32, y as u32, z as u32)) as usize] as usize;
                visit(
                    s.cell_start[cn] as usize,
                    s.cell_start[cn + 1] as usize,
                    back,
                    carry,
                );
            }
            // Walls.
            if sq_i {
                continue;
            }
            needed_walls += list_walls_of(
                &self.walls,
                &s.wall_offset,
                xi,
                ri + skin,
                p as u32,
                old.wall_row(io),
                (&old.wall_w, &old.wall_hist),
                stride,
                cap_walls,
                (&mut back.wall_p, &mut back.wall_w, &mut back.wall_hist),
            );
        }
        if needed_pairs > cap_pairs {
            return Err(Error::Capacity {
                kind: CapacityKind::Pairs,
                capacity: cap_pairs as u64,
                needed: needed_pairs as u64,
            });
        }
        if needed_walls > cap_walls {
            return Err(Error::Capacity {
                kind: CapacityKind::WallContacts,
                capacity: cap_walls as u64,
                needed: needed_walls as u64,
            });
        }
        back.pair_start.push(back.pair_j.len() as u32);
        back.wall_blk.push(back.wall_p.len() as u32);
        if self.sqs.on() {
            let perm = core::mem::take(&mut s.perm);
            let cs = core::mem::take(&mut s.cell_start);
            let wo = core::mem::take(&mut s.wall_offset);
            let rank = core::mem::take(&mut s.cell_rank);
            let r = self.sq_rebuild(&perm, &cs, &rank, &wo);
            self.scratch.cell_rank = rank;
            let s = &mut self.scratch;
            s.perm = perm;
            s.cell_start = cs;
            s.wall_offset = wo;
            r?;
        }
        let s = &mut self.scratch;
        // Mesh walls (core/src/world_mesh.rs): the last step that can fail.
        self.meshes.rebuild(
            &s.perm,
            &self.pos,
            &self.radius,
            skin,
            stride,
            t_now,
            cap_walls,
        )?;
        // Success: log removals, apply the permutation, swap lists.
        let removed_any = !s.pending_removal.is_empty();
        for &i in &s.pending_removal {
            let i = i as usize;
            self.removed_total += 1;
            let r = Removed {
                id: self.id[i],
                step: self.step,
                position: self.pos[i],
                velocity: self.vel[i],
            };
            if self.removed_log.len() < self.cfg.capacity.removal_log as usize {
                self.removed_log.push(r);
            } else {
                self.removed_log_overflow += 1;
            }
        }
        s.pending_removal.clear();
        // The particle arrays, permuted in place (no copy of them: `srev_start` is the scratch).
        {
            let mut p = ParticleArrays {
                ext: !self.ext_force.is_empty(),
                clumps: self.clumps.on(),
                id: &mut self.id,
                material: &mut self.material,
                radius: &mut self.radius,
                mass: &mut self.mass,
                v3: [
                    &mut self.pos,
                    &mut self.vel,
                    &mut self.omega,
                    &mut self.force,
                    &mut self.torque,
                    &mut self.ext_force,
                    &mut self.ext_torque,
                ],
                body: &mut self.clumps.body,
            };
            let mut held = Held::default();
            permute_in_place(&mut s.perm, n, &mut s.srev_start, |m| match m {
                Move::Copy { to, from } => {
                    let h = p.get(from);
                    p.set(to, &h);
                }
                Move::Hold(from) => held = p.get(from),
                Move::Put(to) => p.set(to, &held),
            });
            p.truncate(s.perm.len());
        }
        let perm = &s.perm;
        if self.clumps.on() {
            if removed_any {
                self.clumps.drop_bodies_without_members(&mut s.tmp_u32);
            }
            self.clumps.reindex(&self.id);
        }
        if self.sqs.on() {
            self.sqs.commit(perm, &mut s.tmp_u32);
        }
        self.pos0.clear();
        self.pos0.extend_from_slice(&self.pos);
        self.wall_off0.clear();
        self.wall_off0.extend_from_slice(&s.wall_offset);
        // Pair history: the new regions (core/src/hist.rs), each sized for the slots it
        // carries plus slack; then the slots moved in place from the old ones.
        {
            let back = &mut s.back;
            let carry = &mut s.srev_slot;
            // Sources per new slot, written over the sources per new pair (front to back, see
            // `Lists::lay_out`); the slack has none.
            let total = back.lay_out(|k, at| match k {
                Some(k) => {
                    let src = carry[k];
                    if src != 0 {
                        carry[at] = src;
                    }
                    src != 0
                }
                None => {
                    carry[at] = 0;
                    false
                }
            });
            carry.truncate(total);
            carry_in_place(&mut self.lists.pair_hist, carry, &mut s.carry_bits, stride);
            let l = &mut self.lists;
            core::mem::swap(&mut l.touch, &mut back.touch);
            core::mem::swap(&mut l.blk_hist, &mut back.blk_hist);
            core::mem::swap(&mut l.blk_used, &mut back.blk_used);
            core::mem::swap(&mut l.blk_word, &mut back.blk_word);
        }
        core::mem::swap(&mut self.lists.pair_start, &mut s.back.pair_start);
        core::mem::swap(&mut self.lists.pair_j, &mut s.back.pair_j);
        core::mem::swap(&mut self.lists.wall_blk, &mut s.back.wall_blk);
        core::mem::swap(&mut self.lists.wall_p, &mut s.back.wall_p);
        core::mem::swap(&mut self.lists.wall_w, &mut s.back.wall_w);
        core::mem::swap(&mut self.lists.wall_hist, &mut s.back.wall_hist);
        s.back.clear();
        self.build_reverse();
        self.lists_valid = true;
        self.stats.list_builds += 1;
        Ok(())
    }

    /// The spill index of the pair list (see [`Scratch::spill`]): the slots of each particle
    /// block and their bits' words, for each particle the slots where it is the partner, in
    /// slot order, and each block's spill region size for the first pass (the slots whose
    /// pair touches now).
    pub(crate) fn build_reverse(&mut self) {
        let n = self.len();
        let pc = par::PARTICLE_CHUNK;
        let nblocks = n.div_ceil(pc);
        let l = &self.lists;
        let pos = &self.pos;
        let radius = &self.radius;
        let s = &mut self.scratch;
        s.spill_start.clear();
        s.spill_word.clear();
        s.spill_used.clear();
        s.srev_start.clear();
        // Counts at j + 2, so that entry j + 1 is j's cursor (see the counting sort of
        // `rebuild`); truncated to n + 1 at the end.
        s.srev_start.resize(n + 2, 0);
        // The partners outside their owner's block, in pair order, block by block (`None`
        // starts a block), with the owner.
        let each_spilled = |f: &mut dyn FnMut(Option<(usize, usize)>)| {
            for blk in 0..nblocks {
                f(None);
                let (lo, hi) = (blk * pc, ((blk + 1) * pc).min(n));
                for i in lo..hi {
                    let (a, b) = (l.pair_start[i] as usize, l.pair_start[i + 1] as usize);
                    for &j in &l.pair_j[a..b] {
                        let j = j as usize;
                        if j < lo || j >= hi {
                            f(Some((i, j)));
                        }
                    }
                }
            }
        };
        let (mut slots, mut words, mut touching) = (0u32, 0u32, 0u32);
        let close_block = |s: &mut Scratch, slots: u32, words: &mut u32, touching: &mut u32| {
            if let Some(&first) = s.spill_start.last() {
                *words += (slots - first).div_ceil(64);
                s.spill_used.push(*touching);
                *touching = 0;
            }
        };
        each_spilled(&mut |p| match p {
            None => {
                close_block(s, slots, &mut words, &mut touching);
                s.spill_start.push(slots);
                s.spill_word.push(words);
            }
            Some((i, j)) => {
                slots += 1;
                s.srev_start[j + 2] += 1;
                let sum = radius[i] + radius[j];
                touching += ((pos[j] - pos[i]).norm2() < sum * sum) as u32;
            }
        });
        close_block(s, slots, &mut words, &mut touching);
        s.spill_start.push(slots);
        s.spill_word.push(words);
        for i in 1..n + 1 {
            s.srev_start[i + 1] += s.srev_start[i];
        }
        s.srev_slot.clear();
        s.srev_slot.resize(slots as usize, 0);
        // Each slot as the index of its bit: block `b`'s slots from bit 64 spill_word[b] on.
        let (mut blk, mut bit) = (0usize, 0u32);
        each_spilled(&mut |p| match p {
            None => {
                bit = 64 * s.spill_word[blk];
                blk += 1;
            }
            Some((_, j)) => {
                let at = &mut s.srev_start[j + 1];
                s.srev_slot[*at as usize] = bit;
                *at += 1;
                bit += 1;
            }
        });
        s.srev_start.truncate(n + 1);
        s.spill_bits.clear();
        s.spill_bits.resize(words as usize, 0);
        s.spill_wpos.clear();
        s.spill_wpos.resize(words as usize, 0);
        s.spill.clear();
        s.wall_out.clear();
        s.wall_out.resize(self.lists.wall_p.len(), V3::ZERO);
    }

    // ----------------------------------------------------------------------------------------
    // Forces
    // ----------------------------------------------------------------------------------------

    #[inline(always)]
    pub(crate) fn pair_geom(&self, i: usize, j: usize) -> Option<(Geom, f64, f64)> {
        let d = self.pos[j] - self.pos[i];
        let ri = self.radius[i];
        let rj = self.radius[j];
        let sum = ri + rj;
        let d2 = d.norm2();
        if d2 >= sum * sum {
            return None;
        }
        let dist = math::sqrt(d2);
        let n = if dist > 0.0 { d * (1.0 / dist) } else { V3::Z };
        let delta = sum - dist;
        let mi = self.mass[i];
        let mj = self.mass[j];
        let model = &self.cfg.contact;
        let i_roll = if model.rolling == Rolling::ElasticPlastic {
            let a = 1.4 * mi * ri * ri;
            let b = 1.4 * mj * rj * rj;
            a * b / (a + b)
        } else {
            0.0
        };
        let area = if model.cohesion == Cohesion::Sjkr && dist > 0.0 {
            let x = (d2 + ri * ri - rj * rj) / (2.0 * dist);
            math::PI * math::max(0.0, ri * ri - x * x)
        } else {
            0.0
        };
        Some((
            Geom {
                n,
                delta,
                r_star: ri * rj / sum,
                m_star: mi * mj / (mi + mj),
                i_roll,
                area,
            },
            ri - 0.5 * delta,
            rj - 0.5 * delta,
        ))
    }

    #[inline(always)]
    pub(crate) fn wall_geom(&self, p: usize, w: usize, off: V3) -> Option<(Geom, f64)> {
        let r = self.radius[p];
        let (n, sd) = self.walls[w].shape.closest(self.pos[p], off);
        if sd >= r {
            return None;
        }
        let delta = r - sd;
        let m = self.mass[p];
        let model = &self.cfg.contact;
        let area = if model.cohesion == Cohesion::Sjkr {
            let x = r - math::min(delta, r);
            math::PI * (r * r - x * x)
        } else {
            0.0
        };
        Some((
            Geom {
                n,
                delta,
                r_star: r,
                m_star: m,
                i_roll: 1.4 * m * r * r,
                area,
            },
            r - 0.5 * delta,
        ))
    }

    /// Evaluate all contact forces and sum them per particle in a fixed order: base loads
    /// (gravity·m + external), the particle block's pairs in pair order, the particle's walls in
    /// list order (these three in the pair pass), then the spill slots of pairs owned by other
    /// blocks in slot order (in the gather pass).
    /// With `kick = Some(h)` the second half kick `v += F h/m`, `ω += T h/I` of each particle
    /// follows its gather in the same pass (the arithmetic of a separate pass, one pass fewer);
    /// with `fuse` as well (only without clumps, superquadrics and mesh walls, whose forces and
    /// kicks come later), the gather pass goes on with stage 1 of the next step for the particle
    /// (first half kick, drift, checks) and returns its reduction — unless an overlap was
    /// excessive (then nothing is fused, so a failing step leaves the state it documents).
    /// Returns the first pair entry and the first wall entry (lowest index, `u32::MAX` for
    /// none) whose overlap exceeds `max_overlap_fraction` of the smaller radius.
    /// What the pair kernel reads.
    fn pair_inputs(&self) -> crate::contact::pairs::PairInputs<'_> {
        crate::contact::pairs::PairInputs {
            pair_start: &self.lists.pair_start,
            pair_j: &self.lists.pair_j,
            pos: &self.pos,
            vel: &self.vel,
            omega: &self.omega,
            radius: &self.radius,
            mass: &self.mass,
            material: &self.material,
            materials: &self.materials,
        }
    }

    /// The wall contacts of the particles `p0..p0 + nb` (one block), in list order: their
    /// forces and torques added to `force`/`torque` (the block's), history advanced in `whist`
    /// and each contact's output in `wout` (the block's wall entries, the first being `w0`).
    /// Returns the first wall entry whose overlap exceeds the limit (`u32::MAX`: none).
    fn block_walls(
        &self,
        p0: usize,
        nb: usize,
        (force, torque): (&mut [V3], &mut [V3]),
        (whist, wout, w0): (&mut [f64], &mut [V3], usize),
        dt_hist: f64,
    ) -> u32 {
        let model = &self.cfg.contact;
        let lim = self.cfg.timestep.max_overlap_fraction;
        let stride = self.stride as usize;
        let hl = model.history_len();
        let (lists, s) = (&self.lists, &self.scratch);
        let mut bad_wall = u32::MAX;
        // The block's entries are its particles' rows, one after the other.
        for k in w0..w0 + wout.len() {
            debug_assert!((p0..p0 + nb).contains(&(lists.wall_p[k] as usize)));
            let i = (lists.wall_p[k] as usize).clamp(p0, p0 + nb - 1);
            let l = i - p0;
            let lk = k - w0;
            let w = lists.wall_w[k] as usize;
            let h = &mut whist[lk * stride..lk * stride + hl];
            let off = s.wall_offset[w];
            let (f, t) = match self.wall_geom(i, w, off) {
                None => {
                    for x in h.iter_mut() {
                        *x = 0.0;
                    }
                    (V3::ZERO, V3::ZERO)
                }
                Some((gm, a)) => {
                    if gm.delta > lim * self.radius[i] && bad_wall == u32::MAX {
                        bad_wall = k as u32;
                    }
                    let nn = gm.n;
                    let (vi, wi) = (self.vel[i], self.omega[i]);
                    let vp = vi + wi.cross(nn * a);
                    let vw = s.wall_velocity[w];
                    let c = self
                        .materials
                        .coeffs(self.material[i], self.walls[w].material);
                    let o = contact_force(model, c, &gm, vw - vp, wi, h, dt_hist);
                    (o.force, nn.cross(o.force) * a + o.roll)
                }
            };
            force[l] += f;
            torque[l] += t;
            wout[lk] = f;
        }
        bad_wall
    }

    fn compute_forces(
        &mut self,
        dt_hist: f64,
        kick: Option<f64>,
        fuse: bool,
    ) -> ((u32, u32), Option<Stage1>) {
        use crate::contact::pairs;
        let t0 = self.tic();
        let stride = self.stride as usize;
        let model = self.cfg.contact;
        let lim = self.cfg.timestep.max_overlap_fraction;
        let n = self.len();
        let pc = par::PARTICLE_CHUNK;
        let g = self.cfg.gravity;
        let ext = self.ext_on();
        let isa = self.isa();
        // Pair pass, over particle blocks: each block sets its particles' base loads, then
        // evaluates its rows (one owner, one contact at a time) and adds every contact to the
        // block's particles in pair order, or to the block's next spill entry where the
        // partner is in another block;
        // then its particles' wall contacts, in list order.
        let nblocks = n.div_ceil(pc);
        self.scratch.layout_spill(nblocks);
        let mut force = core::mem::take(&mut self.force);
        let mut torque = core::mem::take(&mut self.torque);
        let mut hist = core::mem::take(&mut self.lists.pair_hist);
        let mut bits = core::mem::take(&mut self.lists.touch);
        let mut cur = core::mem::take(&mut self.scratch.blk_cur);
        let mut spill = core::mem::take(&mut self.scratch.spill);
        let mut sbits = core::mem::take(&mut self.scratch.spill_bits);
        let mut wall_out = core::mem::take(&mut self.scratch.wall_out);
        let mut whist = core::mem::take(&mut self.lists.wall_hist);
        cur.clear();
        cur.resize(nblocks, Cursor::default());
        let mut bad_wall = {
            let this = &*self;
            let lists = &this.lists;
            let s = &this.scratch;
            let inp = this.pair_inputs();
            let inp = &inp;
            let model = &model;
            let part = PairPart {
                p0: 0,
                b0: 0,
                s0: 0,
                sw0: 0,
                w0: 0,
                force: &mut force,
                torque: &mut torque,
                hist: &mut hist,
                bits: &mut bits,
                cur: &mut cur,
                spill: &mut spill,
                sbits: &mut sbits,
                whist: &mut whist,
                wout: &mut wall_out,
            };
            let split = |p, mid: usize| {
                let at = (s.spill_reg[mid] as usize, s.spill_word[mid] as usize);
                pp_split(p, mid, lists, at, stride)
            };
            let body = |c: usize, p: PairPart| -> u32 {
                let p0 = p.p0;
                let nb = p.force.len();
                for l in 0..nb {
                    let i = p0 + l;
                    // Without external loads: `+ 0`, the same bits as adding a stored zero.
                    let (f, t) = if ext {
                        (g * this.mass[i] + this.ext_force[i], this.ext_torque[i])
                    } else {
                        (g * this.mass[i] + V3::ZERO, V3::ZERO)
                    };
                    p.force[l] = f;
                    p.torque[l] = t;
                }
                let (k0, k1) = (
                    lists.pair_start[p0] as usize,
                    lists.pair_start[p0 + nb] as usize,
                );
                let cap = (lists.blk_hist[c + 1] - lists.blk_hist[c]) as usize;
                let cur = &mut p.cur[0];
                *cur = Cursor::start(k0, lists.blk_used[c]);
                pairs::pair_block(
                    isa,
                    model,
                    inp,
                    k0,
                    k1,
                    pairs::BlockOut {
                        p0,
                        force: p.force,
                        torque: p.torque,
                        spill: p.spill,
                        sbits: p.sbits,
                    },
                    (p.hist, p.bits, cap),
                    cur,
                    stride,
                    dt_hist,
                    lim,
                );
                if cur.stopped {
                    // Resumed after the pass (below), walls and all.
                    return u32::MAX;
                }
                this.block_walls(
                    p0,
                    nb,
                    (p.force, p.torque),
                    (p.whist, p.wout, p.w0),
                    dt_hist,
                )
            };
            par::split_reduce(nblocks, part, u32::MAX, &split, &body, &|a: u32, b: u32| {
                a.min(b)
            })
        };
        if cur.iter().any(|c| c.stopped) {
            // Regions too small for the contacts that formed: lay them out again and resume the
            // stopped blocks where they stopped, in block order (core/src/hist.rs).
            crate::hist::repack(&mut self.lists, &mut hist, &mut cur);
            self.scratch.relayout_spill(&mut spill, &cur);
            self.scratch.hist_repacks += 1;
            let this = &*self;
            let lists = &this.lists;
            let s = &this.scratch;
            let inp = this.pair_inputs();
            for (b, cb) in cur.iter_mut().enumerate() {
                if !cb.stopped {
                    continue;
                }
                let p0 = b * pc;
                let nb = pc.min(n - p0);
                let (k0, k1) = (
                    lists.pair_start[p0] as usize,
                    lists.pair_start[p0 + nb] as usize,
                );
                let (h0, h1) = (lists.blk_hist[b] as usize, lists.blk_hist[b + 1] as usize);
                let (u0, u1) = (lists.blk_word[b] as usize, lists.blk_word[b + 1] as usize);
                let (s0, s1) = (s.spill_reg[b] as usize, s.spill_reg[b + 1] as usize);
                let (v0, v1) = (s.spill_word[b] as usize, s.spill_word[b + 1] as usize);
                pairs::pair_block(
                    isa,
                    &model,
                    &inp,
                    k0,
                    k1,
                    pairs::BlockOut {
                        p0,
                        force: &mut force[p0..p0 + nb],
                        torque: &mut torque[p0..p0 + nb],
                        spill: &mut spill[s0..s1],
                        sbits: &mut sbits[v0..v1],
                    },
                    (
                        &mut hist[h0 * stride..h1 * stride],
                        &mut bits[u0..u1],
                        h1 - h0,
                    ),
                    cb,
                    stride,
                    dt_hist,
                    lim,
                );
                debug_assert!(!cb.stopped, "a block with a slot per pair stopped");
                let (w0, w1) = (lists.wall_blk[b] as usize, lists.wall_blk[b + 1] as usize);
                let bw = this.block_walls(
                    p0,
                    nb,
                    (&mut force[p0..p0 + nb], &mut torque[p0..p0 + nb]),
                    (
                        &mut whist[w0 * stride..w1 * stride],
                        &mut wall_out[w0..w1],
                        w0,
                    ),
                    dt_hist,
                );
                bad_wall = bad_wall.min(bw);
            }
        }
        let mut bad_pair = u32::MAX;
        for (b, c) in cur.iter().enumerate() {
            bad_pair = bad_pair.min(c.bad);
            self.lists.blk_used[b] = c.w;
            self.scratch.spill_used[b] = c.ws;
        }
        let bad = (bad_pair, bad_wall);
        self.lists.pair_hist = hist;
        self.lists.touch = bits;
        self.scratch.blk_cur = cur;
        self.scratch.spill = spill;
        self.scratch.spill_bits = sbits;
        self.scratch.index_spill();
        self.lists.wall_hist = whist;
        self.scratch.wall_out = wall_out;
        let t0 = self.toc(t0, 2);
        // Gather: the spill slots of other blocks, then the second half kick and, fused, the
        // next step's stage 1 — one pass over the same particle blocks.
        let fuse = fuse && kick.is_some() && bad == (u32::MAX, u32::MAX);
        let mut vel = core::mem::take(&mut self.vel);
        let mut omega = core::mem::take(&mut self.omega);
        let mut pos = core::mem::take(&mut self.pos);
        let stage1 = {
            let this = &*self;
            let s = &this.scratch;
            let (dt, lo, hi) = (this.cfg.dt, this.cfg.domain_lo, this.cfg.domain_hi);
            let part = Part {
                p0: 0,
                force: &mut force,
                torque: &mut torque,
                vel: &mut vel,
                omega: &mut omega,
                pos: &mut pos,
            };
            let body = |_c: usize, p: Part| -> Stage1 {
                let mut r = STAGE1_NONE;
                for l in 0..p.force.len() {
                    let i = p.p0 + l;
                    let (mut f, mut t) = (p.force[l], p.torque[l]);
                    for q in s.srev_start[i]..s.srev_start[i + 1] {
                        // A slot not in contact adds the zero it would have held.
                        let o = s.spill_entry(s.srev_slot[q as usize]);
                        f -= o.f;
                        t += o.t;
                    }
                    p.force[l] = f;
                    p.torque[l] = t;
                    if let Some(h) = kick {
                        let (mi, ri) = (this.mass[i], this.radius[i]);
                        let (hm, hj) = (h * inv_mass(mi), h * inv_inertia(mi, ri));
                        p.vel[l] += f * hm;
                        p.omega[l] += t * hj;
                        if fuse {
                            // Stage 1 of the next step (the arithmetic of its own pass).
                            let vi = p.vel[l] + f * hm;
                            let wi = p.omega[l] + t * hj;
                            let xi = p.pos[l] + vi * dt;
                            p.vel[l] = vi;
                            p.omega[l] = wi;
                            p.pos[l] = xi;
                            r = stage1_check(r, i, xi, vi, wi, this.pos0[i], lo, hi);
                        }
                    }
                }
                r
            };
            par::split_reduce(
                n.div_ceil(pc),
                part,
                STAGE1_NONE,
                &|p, mid: usize| part_split(p, mid * pc),
                &body,
                &stage1_join,
            )
        };
        self.force = force;
        self.torque = torque;
        self.vel = vel;
        self.omega = omega;
        self.pos = pos;
        // Wall reactions (sequential, list order).
        let s = &mut self.scratch;
        for f in s.wall_force.iter_mut() {
            *f = V3::ZERO;
        }
        for (k, o) in s.wall_out.iter().enumerate() {
            let w = self.lists.wall_w[k] as usize;
            s.wall_force[w] -= *o;
        }
        self.toc(t0, 3);
        (bad, if fuse { Some(stage1) } else { None })
    }

    /// Turn the first excessive overlap found by [`World::compute_forces`] into an error naming
    /// the particle(s) (pairs are reported before walls).
    fn check_overlap(&self, bad: (u32, u32)) -> Result<()> {
        let limit = self.cfg.timestep.max_overlap_fraction;
        if bad.0 != u32::MAX {
            let k = bad.0 as usize;
            let i = self.lists.owner(k);
            let j = self.lists.pair_j[k] as usize;
            let d = self.radius[i] + self.radius[j] - (self.pos[j] - self.pos[i]).norm();
            return Err(Error::ExcessiveOverlap {
                id: self.id[i],
                other: Some(self.id[j]),
                wall: None,
                overlap: d,
                radius: math::min(self.radius[i], self.radius[j]),
                limit,
            });
        }
        if bad.1 != u32::MAX {
            let k = bad.1 as usize;
            let p = self.lists.wall_p[k] as usize;
            let w = self.lists.wall_w[k] as usize;
            let (_, sd) = self.walls[w]
                .shape
                .closest(self.pos[p], self.scratch.wall_offset[w]);
            return Err(Error::ExcessiveOverlap {
                id: self.id[p],
                other: None,
                wall: Some(w as u32),
                overlap: self.radius[p] - sd,
                radius: self.radius[p],
                limit,
            });
        }
        Ok(())
    }
}

/// The wall entries of particle `p` at a list rebuild (sphere and superquadric lists): every
/// wall whose surface is within `reach` of `x` is counted and, while fewer than `cap` entries
/// are listed, appended to `out` (particle, wall, `hs` history values) with the history of the
/// same wall in the particle's old row `old_row` of `old` (walls, histories), or zeros.
/// Returns how many walls were within reach (to report a capacity shortfall).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn list_walls_of(
    walls: &[Wall],
    offsets: &[V3],
    x: V3,
    reach: f64,
    p: u32,
    old_row: (usize, usize),
    old: (&[u32], &[f64]),
    hs: usize,
    cap: usize,
    out: (&mut Vec<u32>, &mut Vec<u32>, &mut Vec<f64>),
) -> usize {
    let (out_p, out_w, out_hist) = out;
    let mut needed = 0;
    for (w, wall) in walls.iter().enumerate() {
        let (_, sd) = wall.shape.closest(x, offsets[w]);
        if sd < reach {
            needed += 1;
            if out_p.len() >= cap {
                continue;
            }
            out_p.push(p);
            out_w.push(w as u32);
            match (old_row.0..old_row.1).find(|&k| old.0[k] as usize == w) {
                Some(k) => out_hist.extend_from_slice(&old.1[k * hs..(k + 1) * hs]),
                None => out_hist.extend(core::iter::repeat_n(0.0, hs)),
            }
        }
    }
    needed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A compressed lattice of 3072 spheres (three particle blocks) with scattered velocities:
    /// most lattice neighbours touch, contacts form and part. Returns the state hash after
    /// `steps` single steps and the passes whose spill region overflowed. The spill regions of
    /// the blocks in `starve` are cut to the bare slack before each step, so that they stop
    /// and resume (`Scratch::relayout_spill`) in almost every pass.
    fn lattice_run(steps: u32, starve: &[usize]) -> (u64, u64) {
        let r = 1e-3;
        let mut cfg = WorldConfig::new(
            2e-6,
            V3::new(-0.02, -0.02, -0.02),
            V3::new(0.02, 0.02, 0.02),
            r,
            4000,
        );
        cfg.gravity = V3::ZERO;
        cfg.skin = 0.3e-3;
        let mut w = World::new(cfg).unwrap();
        let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
        let mut k = 0u64;
        for x in 0..16 {
            for y in 0..16 {
                for z in 0..12 {
                    k += 1;
                    let jit = |s: u64| ((k.wrapping_mul(s) >> 5) % 1000) as f64 * 1e-3 - 0.5;
                    let at = V3::new(x as f64, y as f64, z as f64) * (1.95 * r);
                    w.add_particle(ParticleSpec {
                        position: at - V3::new(0.015, 0.015, 0.011),
                        velocity: V3::new(jit(2654435761), jit(40503), jit(97)) * 0.05,
                        omega: V3::ZERO,
                        radius: r * (0.985 + 0.03 * jit(7)),
                        material: m,
                    })
                    .unwrap();
                }
            }
        }
        for _ in 0..steps {
            for &b in starve {
                if let Some(u) = w.scratch.spill_used.get_mut(b) {
                    *u = 0;
                }
            }
            w.step().unwrap();
        }
        (w.state_hash(), w.spill_overflows())
    }

    /// A block whose spill region is full stops before the contact and resumes once the
    /// regions are laid out again, with the bits of a pass that had room: the two blocks with
    /// spill slots starved (the entries move back), the second (its entries move forward),
    /// the first (the second block's entries move back); also with two threads, where the
    /// other blocks finish in parallel.
    #[test]
    fn blocks_out_of_spill_entries_resume_with_the_same_bits() {
        let (h, none) = lattice_run(120, &[]);
        assert_eq!(none, 0);
        for starve in [&[0usize, 1][..], &[1], &[0]] {
            let (hs, overflows) = lattice_run(120, starve);
            assert!(
                overflows >= 100,
                "{starve:?}: {overflows} passes overflowed"
            );
            assert_eq!(hs, h, "{starve:?}");
        }
        #[cfg(feature = "rayon")]
        {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            assert_eq!(pool.install(|| lattice_run(120, &[0, 1])).0, h);
            assert_eq!(pool.install(|| lattice_run(120, &[1])).0, h);
        }
    }

    /// The octree walk gives the order of sorting by interleaved bits (x lowest), for cubes and
    /// for grids that are not powers of two or are long in one direction.
    #[test]
    fn morton_ranks_are_the_sorted_interleaved_codes() {
        fn code(x: u32, y: u32, z: u32) -> u64 {
            let mut m = 0u64;
            for b in 0..21 {
                m |= u64::from((x >> b) & 1) << (3 * b);
                m |= u64::from((y >> b) & 1) << (3 * b + 1);
                m |= u64::from((z >> b) & 1) << (3 * b + 2);
            }
            m
        }
        for (nx, ny, nz) in [
            (1, 1, 1),
            (5, 3, 2),
            (7, 1, 9),
            (16, 16, 16),
            (33, 2, 5),
            (1000, 1, 1),
        ] {
            let g = Grid {
                lo: V3::ZERO,
                inv_cell: 1.0,
                nx,
                ny,
                nz,
            };
            let rank = g.morton_ranks();
            let mut cells: Vec<(u64, u32)> = Vec::new();
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        cells.push((code(x, y, z), g.index((x, y, z))));
                    }
                }
            }
            cells.sort_unstable();
            for (r, &(_, c)) in cells.iter().enumerate() {
                assert_eq!(rank[c as usize], r as u32, "grid {nx}x{ny}x{nz}, cell {c}");
            }
        }
    }

    /// The in-place permutation gives what a gather gives, for permutations (cycles of every
    /// length, fixed points) and for injections that drop elements (chains: removed particles
    /// at the front, the back and between), and leaves `perm` as it was.
    #[test]
    fn permute_in_place_is_a_gather() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = |k: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % k as u64) as usize
        };
        let mut referenced = Vec::new();
        for case in 0..400 {
            let n = 1 + case % 37;
            let mut order: Vec<u32> = (0..n as u32).collect();
            for k in (1..n).rev() {
                order.swap(k, rnd(k + 1));
            }
            // Keep a random subset (all of them in a quarter of the cases).
            let perm: Vec<u32> = if case % 4 == 0 {
                order
            } else {
                let drop = rnd(n);
                order.into_iter().filter(|_| rnd(n) >= drop).collect()
            };
            let old: Vec<u64> = (0..n as u64).map(|x| 1000 + x).collect();
            let want: Vec<u64> = perm.iter().map(|&o| old[o as usize]).collect();
            let mut v = old.clone();
            let mut held = 0u64;
            let mut p = perm.clone();
            permute_in_place(&mut p, n, &mut referenced, |m| match m {
                Move::Copy { to, from } => v[to] = v[from],
                Move::Hold(from) => held = v[from],
                Move::Put(to) => v[to] = held,
            });
            v.truncate(perm.len());
            assert_eq!(v, want, "case {case}: perm {perm:?}");
            assert_eq!(p, perm, "case {case}");
        }
    }
}
