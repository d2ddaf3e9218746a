//! Whole-state queries (energy, contact count, state hash) and checkpoint restore validation.

use crate::contact::elastic_energy;
use crate::error::{Error, Result};
use crate::hash::Fnv1a;
use crate::wall::WallShape;
use crate::world::{Energy, World};
use crate::V3;

fn corrupt(what: &'static str) -> Error {
    Error::InvalidParameter {
        what,
        value: f64::NAN,
        valid: "a consistent checkpoint written by this version of tsubu",
    }
}

/// A corrupt checkpoint record at storage index `index` (reported as the value).
fn corrupt_at(what: &'static str, index: usize) -> Error {
    Error::InvalidParameter {
        what,
        value: index as f64,
        valid: "a consistent checkpoint written by this version of tsubu",
    }
}

/// Whether a restored wall shape is normalised: `renormalised` (what
/// [`WallShape::normalized`] makes of it) equals it up to rounding. Exact equality is too
/// strict: normalising an already normalised vector can move its last bits (a wall built from
/// the normal (-1, 0, 20) is stored with a unit normal whose renormalisation differs by an ulp),
/// and such a world must restore. Positions and lengths are not changed by normalising.
fn normalised_up_to_rounding(stored: &WallShape, renormalised: &WallShape) -> bool {
    let unit_eq = |a: V3, b: V3| (a - b).norm() <= 1e-12;
    match (*stored, *renormalised) {
        (
            WallShape::Plane { point, normal },
            WallShape::Plane {
                point: p2,
                normal: n2,
            },
        ) => point == p2 && unit_eq(normal, n2),
        (
            WallShape::Rect {
                center,
                normal,
                u,
                half_u,
                half_v,
            },
            WallShape::Rect {
                center: c2,
                normal: n2,
                u: u2,
                half_u: hu2,
                half_v: hv2,
            },
        ) => {
            center == c2 && unit_eq(normal, n2) && unit_eq(u, u2) && half_u == hu2 && half_v == hv2
        }
        (
            WallShape::Disk {
                center,
                normal,
                radius,
            },
            WallShape::Disk {
                center: c2,
                normal: n2,
                radius: r2,
            },
        ) => center == c2 && unit_eq(normal, n2) && radius == r2,
        (
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            },
            WallShape::Cylinder {
                base: b2,
                axis: a2,
                radius: r2,
                length: l2,
            },
        ) => base == b2 && unit_eq(axis, a2) && radius == r2 && length == l2,
        _ => false,
    }
}

impl World {
    /// Kinetic, gravitational and elastic energy of the current state.
    pub fn energy(&self) -> Energy {
        let mut e = Energy::default();
        let g = self.cfg.gravity;
        let member = &self.clumps.body;
        for i in 0..self.len() {
            if !member.is_empty() && member[i] != crate::world_clump::NO_BODY {
                continue; // counted with its body below
            }
            let m = self.mass[i];
            e.kinetic_translational += 0.5 * m * self.vel[i].norm2();
            e.kinetic_rotational += 0.5 * self.omega[i].norm2()
                / crate::world::inv_inertia(self.mass[i], self.radius[i]);
            e.potential_gravity -= m * g.dot(self.pos[i]);
        }
        if self.clumps.on() {
            let (kt, kr, pg) = self.clump_energy();
            e.kinetic_translational += kt;
            e.kinetic_rotational += kr;
            e.potential_gravity += pg;
        }
        e.elastic = self.elastic_energy() + self.mesh_elastic_energy() + self.sq_contacts().0;
        e
    }

    fn elastic_energy(&self) -> f64 {
        let model = &self.cfg.contact;
        let stride = self.stride as usize;
        let hl = model.history_len();
        let mut sum = 0.0;
        let mut owners = self.lists.pairs();
        self.lists.for_each_hist(|k, h| {
            let i = match owners.next() {
                Some((i, kk)) if kk == k => i,
                _ => return,
            };
            let j = self.lists.pair_j[k] as usize;
            if let Some((g, _, _)) = self.pair_geom(i, j) {
                let c = self.materials.coeffs(self.material[i], self.material[j]);
                sum += elastic_energy(model, c, &g, &h[..hl]);
            }
        });
        let t = self.time();
        for k in 0..self.lists.wall_p.len() {
            let p = self.lists.wall_p[k] as usize;
            let w = self.lists.wall_w[k] as usize;
            let off = self.walls[w].motion.offset(t);
            if let Some((g, _)) = self.wall_geom(p, w, off) {
                let c = self
                    .materials
                    .coeffs(self.material[p], self.walls[w].material);
                sum += elastic_energy(
                    model,
                    c,
                    &g,
                    &self.lists.wall_hist[k * stride..k * stride + hl],
                );
            }
        }
        sum
    }

    /// Heap memory of the world in bytes: `(reserved, in_use)`. `reserved` counts the capacity
    /// of every buffer (fixed at creation; pages never written are not resident), `in_use` the
    /// part holding data now (particles, the Verlet lists with their history, the index
    /// buffer of the next rebuild, the spill entries of the pair pass and their index, the history
    /// carry of the last rebuild, the cell grid and the other scratch). Peak resident memory of a
    /// stepping world is close to `in_use` plus whatever capacity a rebuild has touched before.
    pub fn memory_bytes(&self) -> (u64, u64) {
        struct Acc(u64, u64);
        impl Acc {
            fn v<T>(&mut self, v: &alloc::vec::Vec<T>) {
                let sz = core::mem::size_of::<T>() as u64;
                self.0 += v.capacity() as u64 * sz;
                self.1 += v.len() as u64 * sz;
            }
            fn lists(&mut self, l: &crate::world::Lists) {
                self.v(&l.pair_start);
                self.v(&l.pair_j);
                self.v(&l.pair_hist);
                self.v(&l.touch);
                self.v(&l.blk_hist);
                self.v(&l.blk_used);
                self.v(&l.blk_word);
                self.v(&l.wall_blk);
                self.v(&l.wall_p);
                self.v(&l.wall_w);
                self.v(&l.wall_hist);
            }
        }
        let mut a = Acc(0, 0);
        a.v(&self.id);
        a.v(&self.material);
        a.v(&self.radius);
        a.v(&self.mass);
        for v in [
            &self.pos,
            &self.vel,
            &self.omega,
            &self.force,
            &self.torque,
            &self.ext_force,
            &self.ext_torque,
            &self.pos0,
        ] {
            a.v(v);
        }
        a.lists(&self.lists);
        let s = &self.scratch;
        a.lists(&s.back);
        a.v(&s.carry_bits);
        a.v(&s.spill);
        a.v(&s.spill_start);
        a.v(&s.spill_bits);
        a.v(&s.spill_word);
        a.v(&s.spill_wpos);
        a.v(&s.spill_reg);
        a.v(&s.spill_used);
        a.v(&s.blk_cur);
        a.v(&s.wall_out);
        a.v(&s.srev_start);
        a.v(&s.srev_slot);
        a.v(&s.cell_rank);
        a.v(&s.cell_start);
        a.v(&s.perm);
        a.v(&s.tmp_u32);
        a.v(&s.pending_removal);
        a.v(&self.removed_log);
        (a.0, a.1)
    }

    /// Entries of the particle-particle and particle-wall Verlet lists (pairs within the cutoff
    /// plus skin, whether in contact or not).
    pub fn list_lengths(&self) -> (u64, u64) {
        (
            self.lists.pair_j.len() as u64,
            self.lists.wall_p.len() as u64,
        )
    }

    /// Number of particle-particle contacts (overlapping pairs) in the current state, sphere
    /// pairs and superquadric pairs (a superquadric pair counts when its solve finds contact).
    pub fn contact_count(&self) -> u64 {
        self.lists
            .pairs()
            .filter(|&(i, k)| self.pair_geom(i, self.lists.pair_j[k] as usize).is_some())
            .count() as u64
            + self.sq_contacts().1
    }

    /// Number of particle-wall contacts in the current state.
    pub fn wall_contact_count(&self) -> u64 {
        let t = self.time();
        (0..self.lists.wall_p.len())
            .filter(|&k| {
                let w = self.lists.wall_w[k] as usize;
                self.wall_geom(
                    self.lists.wall_p[k] as usize,
                    w,
                    self.walls[w].motion.offset(t),
                )
                .is_some()
            })
            .count() as u64
            + self.sq_contacts().2
    }

    /// FNV-1a 64 over the canonical little-endian bytes of the whole dynamic state: step, ids,
    /// materials, radii, positions, velocities, angular velocities, forces, torques, external
    /// loads, list-build positions, Verlet lists with their contact history, wall offsets and the
    /// removal count. Same input ⇒ same hash, for any thread count.
    pub fn state_hash(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.u64(self.step);
        h.u32(self.next_id);
        h.u64(self.len() as u64);
        for i in 0..self.len() {
            h.u32(self.id[i]);
            h.u32(self.material[i]);
            h.f64(self.radius[i]);
            h.v3(self.pos[i]);
            h.v3(self.vel[i]);
            h.v3(self.omega[i]);
            h.v3(self.force[i]);
            h.v3(self.torque[i]);
            // Absent external loads hash as the zeros they stand for.
            let ext = self.ext_on();
            h.v3(if ext { self.ext_force[i] } else { V3::ZERO });
            h.v3(if ext { self.ext_torque[i] } else { V3::ZERO });
            h.v3(self.pos0[i]);
        }
        let l = &self.lists;
        h.u64(l.pair_j.len() as u64);
        for (i, k) in l.pairs() {
            h.u32(i as u32);
            h.u32(l.pair_j[k]);
        }
        // Every pair's history, zeros where it has no slot (the expanded form).
        l.for_each_hist(|_, hist| {
            for &x in hist {
                h.f64(x);
            }
        });
        h.u64(l.wall_p.len() as u64);
        for k in 0..l.wall_p.len() {
            h.u32(l.wall_p[k]);
            h.u32(l.wall_w[k]);
        }
        for &x in &l.wall_hist {
            h.f64(x);
        }
        h.u64(self.walls.len() as u64);
        for o in &self.wall_off0 {
            h.v3(*o);
        }
        h.u64(self.removed_total);
        self.meshes.hash_into(&mut h);
        self.clumps.hash_into(&mut h);
        self.sqs.hash_into(&mut h);
        h.finish()
    }

    /// Finish a world that was deserialised from a checkpoint: check that every array is
    /// consistent (lengths, indices, finite values, capacities) and reserve the scratch
    /// buffers. Any inconsistency is an error, never a panic.
    pub fn after_restore(&mut self) -> Result<()> {
        let cfg = self.cfg;
        let mut fresh = World::new(cfg)?;
        if fresh.grid != self.grid {
            return Err(corrupt(
                "checkpoint grid (does not match its configuration)",
            ));
        }
        if self.stride != fresh.stride {
            return Err(corrupt("checkpoint history stride"));
        }
        let n = self.id.len();
        let cap = cfg.capacity;
        if n > cap.particles as usize {
            return Err(corrupt("checkpoint particle count (over capacity)"));
        }
        let lens = [
            self.material.len(),
            self.radius.len(),
            self.mass.len(),
            self.pos.len(),
            self.vel.len(),
            self.omega.len(),
            self.force.len(),
            self.torque.len(),
            self.pos0.len(),
        ];
        // External loads: absent (empty) or one per particle.
        let ext = self.ext_force.len();
        if lens.iter().any(|&x| x != n) || !(ext == 0 || ext == n) || self.ext_torque.len() != ext {
            return Err(corrupt("checkpoint particle arrays (lengths differ)"));
        }
        if self.walls.len() > cap.walls as usize || self.wall_off0.len() != self.walls.len() {
            return Err(corrupt("checkpoint walls"));
        }
        if self.materials.is_empty() && n > 0 {
            return Err(corrupt("checkpoint materials"));
        }
        // Materials: re-add through the checked path so coefficients are recomputed.
        for m in self.materials.materials() {
            fresh.add_material(*m)?;
        }
        let nm = self.materials.len();
        for a in 0..nm {
            for b in 0..nm {
                let p = self.materials.pair(a, b);
                fresh.set_pair(a, b, p)?;
            }
        }
        for w in &self.walls {
            if w.material >= nm {
                return Err(corrupt("checkpoint wall material"));
            }
            let shape = w.shape.normalized()?;
            if !normalised_up_to_rounding(&w.shape, &shape) {
                return Err(corrupt("checkpoint wall shape (not normalised)"));
            }
        }
        for i in 0..n {
            let ok = self.material[i] < nm
                && self.radius[i] > 0.0
                && self.radius[i] <= cfg.max_radius
                && self.mass[i] > 0.0
                && self.mass[i].is_finite()
                && crate::world::inv_mass(self.mass[i]).is_finite()
                && crate::world::inv_inertia(self.mass[i], self.radius[i]) > 0.0
                && crate::world::inv_inertia(self.mass[i], self.radius[i]).is_finite();
            if !ok {
                return Err(corrupt_at(
                    "checkpoint particle properties (value: the storage index of the first bad particle)",
                    i,
                ));
            }
            let (ef, et) = if ext == 0 {
                (V3::ZERO, V3::ZERO)
            } else {
                (self.ext_force[i], self.ext_torque[i])
            };
            for v in [
                self.pos[i],
                self.vel[i],
                self.omega[i],
                self.force[i],
                self.torque[i],
                ef,
                et,
                self.pos0[i],
            ] {
                if !v.is_finite() {
                    return Err(Error::NonFinite {
                        field: "checkpoint particle state",
                        id: Some(self.id[i]),
                    });
                }
            }
            if self.id[i] >= self.next_id {
                return Err(corrupt_at(
                    "checkpoint particle ids (beyond next id; value: the storage index)",
                    i,
                ));
            }
        }
        let mut ids = self.id.clone();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err(corrupt("checkpoint particle ids (duplicate)"));
        }
        let stride = self.stride as usize;
        let l = &self.lists;
        let rows_ok = |start: &[u32], len: usize| -> bool {
            start.len() == n + 1
                && start[0] == 0
                && start.windows(2).all(|w| w[0] <= w[1])
                && start[n] as usize == len
        };
        // A checkpoint holds every pair's history (expanded); a live world (`after_restore`
        // called again) its layout.
        let hist_ok = if l.laid_out() {
            l.layout_ok(stride)
        } else {
            l.pair_hist.len() == l.pair_j.len() * stride
        };
        if !rows_ok(&l.pair_start, l.pair_j.len())
            || !hist_ok
            || l.pair_j.len() > cap.pairs as usize
        {
            return Err(corrupt("checkpoint pair list"));
        }
        for i in 0..n {
            for k in l.pair_start[i]..l.pair_start[i + 1] {
                let k = k as usize;
                if l.pair_j[k] as usize >= n {
                    return Err(corrupt_at(
                        "checkpoint pair list indices (value: the pair entry)",
                        k,
                    ));
                }
            }
        }
        let out_of_order = (0..l.wall_p.len())
            .find(|&k| l.wall_p[k] as usize >= n || (k > 0 && l.wall_p[k] < l.wall_p[k - 1]));
        if let Some(k) = out_of_order {
            return Err(corrupt_at(
                "checkpoint wall list indices (value: the wall entry)",
                k,
            ));
        }
        if !l.walls_ok(n)
            || l.wall_w.len() != l.wall_p.len()
            || l.wall_hist.len() != l.wall_p.len() * stride
            || l.wall_p.len() > cap.wall_contacts as usize
        {
            return Err(corrupt("checkpoint wall list"));
        }
        for (k, &w) in l.wall_w.iter().enumerate() {
            if w as usize >= self.walls.len() {
                return Err(corrupt_at(
                    "checkpoint wall list indices (value: the wall entry)",
                    k,
                ));
            }
        }
        if l.pair_hist
            .iter()
            .chain(l.wall_hist.iter())
            .any(|x| !x.is_finite())
        {
            return Err(Error::NonFinite {
                field: "checkpoint contact history",
                id: None,
            });
        }
        self.meshes
            .validate(
                n,
                stride,
                cap.wall_contacts as usize,
                cap.walls as usize,
                nm,
            )
            .map_err(corrupt)?;
        if self.removed_log.len() > cap.removal_log as usize {
            return Err(corrupt("checkpoint removal log"));
        }
        self.clumps
            .validate(&self.id, nm, cap.particles as usize, cfg.max_radius)
            .map_err(corrupt)?;
        self.sqs
            .validate(n, self.walls.len(), stride, self.clumps.templates.len())
            .map_err(corrupt)?;
        self.sqs
            .validate_bodies(&self.clumps.body, &self.clumps.template, &self.radius)
            .map_err(corrupt)?;
        // Consistent: take the recomputed material table, reserve capacities, rebuild scratch.
        self.materials = fresh.materials;
        fn reserve<T>(v: &mut alloc::vec::Vec<T>, cap: usize) {
            if v.capacity() < cap {
                v.reserve_exact(cap - v.len());
            }
        }
        let np = cap.particles as usize;
        reserve(&mut self.id, np);
        reserve(&mut self.material, np);
        reserve(&mut self.radius, np);
        reserve(&mut self.mass, np);
        for v in [
            &mut self.pos,
            &mut self.vel,
            &mut self.omega,
            &mut self.force,
            &mut self.torque,
            &mut self.pos0,
        ] {
            reserve(v, np);
        }
        // External loads that are all zero (e.g. a checkpoint of a dry world written before
        // they were created on first use) are dropped: the same state, and the same bits.
        let all_zero = |v: &[V3]| v.iter().all(|x| *x == V3::ZERO);
        if ext > 0 && all_zero(&self.ext_force) && all_zero(&self.ext_torque) {
            self.ext_force = alloc::vec::Vec::new();
            self.ext_torque = alloc::vec::Vec::new();
        } else if ext > 0 {
            reserve(&mut self.ext_force, np);
            reserve(&mut self.ext_torque, np);
        }
        reserve(&mut self.walls, cap.walls as usize);
        reserve(&mut self.wall_off0, cap.walls as usize);
        reserve(&mut self.removed_log, cap.removal_log as usize);
        let l = &mut self.lists;
        reserve(&mut l.pair_start, np + 1);
        reserve(&mut l.wall_blk, np.div_ceil(crate::par::PARTICLE_CHUNK) + 2);
        reserve(&mut l.pair_j, cap.pairs as usize);
        reserve(&mut l.pair_hist, cap.pairs as usize * stride);
        if !l.laid_out() {
            // The checkpoint holds every pair's history: a slot for each non-zero one and each
            // touching pair.
            let touching: alloc::vec::Vec<bool> = l
                .pairs()
                .map(|(i, k)| {
                    let j = l.pair_j[k] as usize;
                    let sum = self.radius[i] + self.radius[j];
                    (self.pos[j] - self.pos[i]).norm2() < sum * sum
                })
                .collect();
            l.compact_expanded(stride, |k| touching[k]);
        }
        let nb = crate::hist::block_capacity(&cap);
        reserve(&mut l.touch, crate::hist::word_capacity(&cap));
        reserve(&mut l.blk_hist, nb + 1);
        reserve(&mut l.blk_used, nb);
        reserve(&mut l.blk_word, nb + 1);
        reserve(&mut l.wall_p, cap.wall_contacts as usize);
        reserve(&mut l.wall_w, cap.wall_contacts as usize);
        reserve(&mut l.wall_hist, cap.wall_contacts as usize * stride);
        self.alloc_scratch();
        self.reserve_parts();
        if !self.meshes.walls.is_empty() {
            self.meshes.force.clear();
            self.meshes.force.resize(self.meshes.walls.len(), V3::ZERO);
        }
        for _ in 0..self.walls.len() {
            self.scratch.wall_force.push(V3::ZERO);
        }
        if self.clumps.on() {
            self.clumps.reindex(&self.id);
        }
        self.build_reverse();
        self.dt_checked = false;
        Ok(())
    }
}
