//! Triangle-mesh walls inside a [`World`]: their Verlet list (particle × triangle entries with
//! contact history), the force kernel, energy, hash and checkpoint checks.
//!
//! * **List.** At every list build each particle gets one entry per triangle of each mesh whose
//!   closest point is within `r + skin` (rows by particle in storage order; inside a row by
//!   mesh, then triangle index). History is carried over by (mesh, triangle). Entries count
//!   against [`Capacity::wall_contacts`](crate::Capacity), separately from the other walls.
//! * **Forces.** After the pair and wall kernels and the gather, one sequential pass over the
//!   particles (storage order) evaluates, per particle and mesh, the closest point of every
//!   listed triangle, keeps the contacts [`TriMesh::keep`] keeps (a face always; an edge or
//!   vertex only if no neighbour across it is nearer), and applies the foundation's contact law
//!   to each with `R* = r`, `m* = m` exactly as for the other walls. Dropped and separated
//!   entries have their history reset. A scene without meshes skips the pass (one length test).
//! * **History across edges.** A contact that moves from one triangle to its neighbour is a new
//!   entry; it takes over the tangential history of the neighbouring entry that just lost its
//!   contact, so sliding across triangle edges is seamless.
//! * **Limits.** Meshes translate (`WallMotion`), they do not rotate.

use alloc::vec::Vec;

use crate::contact::{contact_force, elastic_energy, Cohesion, Geom};
use crate::error::{CapacityKind, Error, Result};
use crate::hash::Fnv1a;
use crate::math;
use crate::mesh::{Feature, TriMesh};
use crate::vec3::V3;
use crate::wall::WallMotion;
use crate::world::World;

/// Most triangles of one mesh in contact with one particle (before de-duplication).
pub const MESH_CANDIDATES: usize = 256;
/// Most kept mesh contacts of one particle (all meshes together).
pub const MESH_KEPT: usize = 32;

/// A triangle-mesh wall: geometry, material, prescribed translation.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MeshWall {
    pub mesh: TriMesh,
    pub material: u32,
    pub motion: WallMotion,
}

/// Mesh walls of a world and their Verlet list.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct Meshes {
    pub(crate) walls: Vec<MeshWall>,
    /// Offsets at the last list build.
    pub(crate) off0: Vec<V3>,
    pub(crate) start: Vec<u32>,
    pub(crate) mesh: Vec<u32>,
    pub(crate) tri: Vec<u32>,
    pub(crate) hist: Vec<f64>,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) back: Back,
    /// Reaction on each mesh at the last force evaluation.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) force: Vec<V3>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Back {
    start: Vec<u32>,
    mesh: Vec<u32>,
    tri: Vec<u32>,
    hist: Vec<f64>,
}

impl Meshes {
    /// Reserve the list buffers (both generations) for `particles` rows and `entries` entries.
    pub(crate) fn reserve(
        &mut self,
        particles: usize,
        entries: usize,
        stride: usize,
        walls: usize,
    ) {
        fn res<T>(v: &mut Vec<T>, cap: usize) {
            if v.capacity() < cap {
                v.reserve_exact(cap - v.len());
            }
        }
        res(&mut self.start, particles + 1);
        res(&mut self.back.start, particles + 1);
        res(&mut self.mesh, entries);
        res(&mut self.back.mesh, entries);
        res(&mut self.tri, entries);
        res(&mut self.back.tri, entries);
        res(&mut self.hist, entries * stride);
        res(&mut self.back.hist, entries * stride);
        res(&mut self.walls, walls);
        res(&mut self.off0, walls);
        res(&mut self.force, walls);
        if self.start.is_empty() {
            self.start.push(0);
        }
    }

    /// Whether a mesh has moved more than `half_skin` since the last build.
    pub(crate) fn moved(&self, t: f64, half_skin: f64) -> bool {
        self.walls
            .iter()
            .zip(&self.off0)
            .any(|(w, o)| (w.motion.offset(t) - *o).norm2() > half_skin * half_skin)
    }

    /// Build the new list into the back buffers (rows in new storage order: `perm[p]` is the
    /// old index of new particle `p`), carrying history from the current list; on success swap
    /// it in. Nothing changes on a capacity error.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn rebuild(
        &mut self,
        perm: &[u32],
        pos: &[V3],
        radius: &[f64],
        skin: f64,
        stride: usize,
        t: f64,
        cap: usize,
    ) -> Result<()> {
        let b = &mut self.back;
        b.start.clear();
        b.mesh.clear();
        b.tri.clear();
        b.hist.clear();
        if self.walls.is_empty() {
            // No meshes: no list and no memory (a model a scene does not use costs nothing).
            return Ok(());
        }
        let mut needed = 0usize;
        let old_n = self.start.len().saturating_sub(1);
        for &io in perm {
            let io = io as usize;
            b.start.push(b.mesh.len() as u32);
            let (x, r) = (pos[io], radius[io]);
            for (m, w) in self.walls.iter().enumerate() {
                let off = w.motion.offset(t);
                let row0 = b.tri.len();
                w.mesh.near(x - off, r + skin, |tri, _, _, _| {
                    // A triangle listed in several bins is found once per bin: keep one.
                    if b.tri[row0..].contains(&tri) {
                        return;
                    }
                    needed += 1;
                    if b.tri.len() < cap {
                        b.tri.push(tri);
                        b.mesh.push(m as u32);
                    }
                });
                b.tri[row0..].sort_unstable();

                // History by (mesh, triangle) from the particle's old row.
                for k in row0..b.tri.len() {
                    let mut found = false;
                    if io < old_n {
                        let (a, e) = (self.start[io] as usize, self.start[io + 1] as usize);
                        for o in a..e {
                            if self.mesh[o] as usize == m && self.tri[o] == b.tri[k] {
                                b.hist
                                    .extend_from_slice(&self.hist[o * stride..(o + 1) * stride]);
                                found = true;
                                break;
                            }
                        }
                    }
                    if !found {
                        b.hist.extend(core::iter::repeat_n(0.0, stride));
                    }
                }
            }
        }
        if needed > cap {
            return Err(Error::Capacity {
                kind: CapacityKind::WallContacts,
                capacity: cap as u64,
                needed: needed as u64,
            });
        }
        b.start.push(b.mesh.len() as u32);
        core::mem::swap(&mut self.start, &mut b.start);
        core::mem::swap(&mut self.mesh, &mut b.mesh);
        core::mem::swap(&mut self.tri, &mut b.tri);
        core::mem::swap(&mut self.hist, &mut b.hist);
        self.off0.clear();
        for w in &self.walls {
            self.off0.push(w.motion.offset(t));
        }
        Ok(())
    }

    /// Hash the mesh state (nothing at all when there are no meshes, so that the state hash of
    /// a world without meshes is what it was before meshes existed).
    pub(crate) fn hash_into(&self, h: &mut Fnv1a) {
        if self.walls.is_empty() {
            return;
        }
        h.u64(self.walls.len() as u64);
        for w in &self.walls {
            h.u64(w.mesh.vertices().len() as u64);
            for v in w.mesh.vertices() {
                h.v3(*v);
            }
            for t in w.mesh.triangles() {
                for &k in t {
                    h.u32(k);
                }
            }
            h.u32(w.material);
        }
        for &s in &self.start {
            h.u32(s);
        }
        for k in 0..self.mesh.len() {
            h.u32(self.mesh[k]);
            h.u32(self.tri[k]);
        }
        for &x in &self.hist {
            h.f64(x);
        }
    }

    /// Check a deserialised list against `n` particles and `materials` materials.
    pub(crate) fn validate(
        &self,
        n: usize,
        stride: usize,
        cap: usize,
        walls_cap: usize,
        materials: u32,
    ) -> core::result::Result<(), &'static str> {
        if self.walls.len() > walls_cap || self.off0.len() != self.walls.len() {
            return Err("checkpoint mesh walls");
        }
        for w in &self.walls {
            if w.material >= materials {
                return Err("checkpoint mesh wall material");
            }
            // Rebuilding the mesh checks vertices, triangles and bins.
            let v = w.mesh.vertices();
            // (at most as many bins as the checkpoint itself holds; the bin entries are capped
            // by TriMesh::new at 4 × bins + 64 × triangles)
            let max_bins = w.mesh.bin_count();
            if TriMesh::new(v, w.mesh.triangles(), w.mesh.bin_size(), max_bins).as_ref()
                != Ok(&w.mesh)
            {
                return Err("checkpoint mesh geometry");
            }
        }
        if self.walls.is_empty() {
            return if self.start.len() <= 1 && self.mesh.is_empty() && self.hist.is_empty() {
                Ok(())
            } else {
                Err("checkpoint mesh list (without meshes)")
            };
        }
        let rows_ok = self.start.len() == n + 1
            && self.start[0] == 0
            && self.start.windows(2).all(|w| w[0] <= w[1])
            && self.start[n] as usize == self.mesh.len();
        if !rows_ok
            || self.tri.len() != self.mesh.len()
            || self.hist.len() != self.mesh.len() * stride
            || self.mesh.len() > cap
        {
            return Err("checkpoint mesh list");
        }
        for k in 0..self.mesh.len() {
            let m = self.mesh[k] as usize;
            if m >= self.walls.len() || self.tri[k] as usize >= self.walls[m].mesh.triangles().len()
            {
                return Err("checkpoint mesh list indices");
            }
        }
        if self.hist.iter().any(|x| !x.is_finite()) {
            return Err("checkpoint mesh contact history");
        }
        Ok(())
    }
}

/// Candidate contacts of one particle with one mesh: entry index in the list and the
/// (triangle, feature, point, distance) tuple [`TriMesh::keep`] works on.
struct Cands {
    k: [u32; MESH_CANDIDATES],
    c: [(u32, Feature, V3, f64); MESH_CANDIDATES],
    n: usize,
}

impl World {
    /// Add a triangle-mesh wall; returns its index among the mesh walls.
    ///
    /// Errors: unknown material, non-finite motion, more meshes than
    /// [`Capacity::walls`](crate::Capacity).
    pub fn add_mesh(&mut self, mesh: TriMesh, material: u32, motion: WallMotion) -> Result<u32> {
        self.materials.get(material)?;
        if self.sqs.on() {
            return Err(Error::Unsupported {
                what: "mesh walls with superquadric particles",
            });
        }
        if !(motion.velocity.is_finite() && motion.start.is_finite() && motion.end.is_finite())
            || motion.end < motion.start
        {
            return Err(Error::InvalidParameter {
                what: "mesh wall motion (velocity, start, end)",
                value: motion.end - motion.start,
                valid: "finite, with end >= start",
            });
        }
        let cap = self.cfg.capacity.walls as usize;
        if self.meshes.walls.len() >= cap {
            return Err(Error::Capacity {
                kind: CapacityKind::Walls,
                capacity: cap as u64,
                needed: self.meshes.walls.len() as u64 + 1,
            });
        }
        let c = self.cfg.capacity;
        self.meshes.reserve(
            c.particles as usize,
            c.wall_contacts as usize,
            self.stride as usize,
            cap,
        );
        self.meshes.walls.push(MeshWall {
            mesh,
            material,
            motion,
        });
        self.meshes.off0.push(V3::ZERO);
        self.meshes.force.push(V3::ZERO);
        // A row (empty until the next build) for every particle already there, as
        // `add_particle` adds one for each later particle: the list stays restorable.
        let last = *self.meshes.start.last().unwrap_or(&0);
        self.meshes.start.resize(self.len() + 1, last);
        self.lists_valid = false;
        Ok(self.meshes.walls.len() as u32 - 1)
    }

    /// The mesh walls.
    pub fn meshes(&self) -> &[MeshWall] {
        &self.meshes.walls
    }

    /// Force on each mesh wall at the last evaluation (the reaction of the particles on it).
    pub fn mesh_forces(&self) -> &[V3] {
        &self.meshes.force
    }

    /// Number of particle-mesh contacts in the current state (after de-duplication).
    pub fn mesh_contact_count(&self) -> u64 {
        let mut n = 0u64;
        let _ = self.for_each_mesh_contact(|_, _, _, _| n += 1);
        n
    }

    /// Geometry of the kept contacts of particle `p` with its listed triangles: calls
    /// `f(entry, mesh, geom, lever arm)` for each kept contact, in increasing entry order.
    fn mesh_row(
        &self,
        p: usize,
        t: f64,
        cands: &mut Cands,
        mut f: impl FnMut(usize, usize, &Geom, f64),
    ) -> Result<()> {
        let ms = &self.meshes;
        let (a, e) = (ms.start[p] as usize, ms.start[p + 1] as usize);
        let r = self.radius[p];
        let m_p = self.mass[p];
        let cohesion = self.cfg.contact.cohesion == Cohesion::Sjkr;
        let mut k = a;
        while k < e {
            let m = ms.mesh[k] as usize;
            let w = &ms.walls[m];
            let off = w.motion.offset(t);
            let x = self.pos[p] - off;
            cands.n = 0;
            let g0 = k;
            while k < e && ms.mesh[k] as usize == m {
                let tri = ms.tri[k];
                let (ta, tb, tc) = w.mesh.corners(tri as usize);
                let (q, feat) = crate::mesh::closest_point_triangle(x, ta, tb, tc);
                let d = (q - x).norm();
                if d < r {
                    if cands.n >= MESH_CANDIDATES {
                        return Err(Error::Capacity {
                            kind: CapacityKind::WallContacts,
                            capacity: MESH_CANDIDATES as u64,
                            needed: (e - g0) as u64,
                        });
                    }
                    cands.k[cands.n] = k as u32;
                    cands.c[cands.n] = (tri, feat, q, d);
                    cands.n += 1;
                }
                k += 1;
            }
            let c = &cands.c[..cands.n];
            for ci in 0..cands.n {
                if !w.mesh.keep(c, ci) {
                    continue;
                }
                let (tri, _, q, d) = c[ci];
                let n = if d > 0.0 {
                    (q - x) * (1.0 / d)
                } else {
                    -w.mesh.normal(tri as usize)
                };
                let delta = r - d;
                let area = if cohesion {
                    let s = r - math::min(delta, r);
                    math::PI * (r * r - s * s)
                } else {
                    0.0
                };
                let g = Geom {
                    n,
                    delta,
                    r_star: r,
                    m_star: m_p,
                    i_roll: 1.4 * m_p * r * r,
                    area,
                };
                f(cands.k[ci] as usize, m, &g, r - 0.5 * delta);
            }
        }
        Ok(())
    }

    fn for_each_mesh_contact(&self, mut f: impl FnMut(usize, usize, usize, &Geom)) -> Result<()> {
        if self.meshes.walls.is_empty() || self.meshes.start.len() != self.len() + 1 {
            return Ok(());
        }
        let t = self.time();
        let mut cands = Cands {
            k: [0; MESH_CANDIDATES],
            c: [(0, Feature::Face, V3::ZERO, 0.0); MESH_CANDIDATES],
            n: 0,
        };
        for p in 0..self.len() {
            self.mesh_row(p, t, &mut cands, |k, m, g, _| f(p, k, m, g))?;
        }
        Ok(())
    }

    /// Elastic energy stored in mesh contacts.
    pub(crate) fn mesh_elastic_energy(&self) -> f64 {
        let model = &self.cfg.contact;
        let stride = self.stride as usize;
        let hl = model.history_len();
        let mut sum = 0.0;
        let _ = self.for_each_mesh_contact(|p, k, m, g| {
            let c = self
                .materials
                .coeffs(self.material[p], self.meshes.walls[m].material);
            sum += elastic_energy(model, c, g, &self.meshes.hist[k * stride..k * stride + hl]);
        });
        sum
    }

    /// Add the mesh contact forces to `force`/`torque` (after the gather), advance their
    /// history by `dt_hist`, and record the reaction per mesh. Sequential, storage order.
    pub(crate) fn add_mesh_forces(&mut self, dt_hist: f64) -> Result<()> {
        if self.meshes.walls.is_empty() {
            return Ok(());
        }
        let stride = self.stride as usize;
        let model = self.cfg.contact;
        let hl = model.history_len();
        let lim = self.cfg.timestep.max_overlap_fraction;
        let t = self.time();
        for f in self.meshes.force.iter_mut() {
            *f = V3::ZERO;
        }
        let mut hist = core::mem::take(&mut self.meshes.hist);
        let mut reaction = core::mem::take(&mut self.meshes.force);
        let mut cands = Cands {
            k: [0; MESH_CANDIDATES],
            c: [(0, Feature::Face, V3::ZERO, 0.0); MESH_CANDIDATES],
            n: 0,
        };
        let mut kept: [(u32, u32, Geom, f64); MESH_KEPT] = [(
            0,
            0,
            Geom {
                n: V3::ZERO,
                delta: 0.0,
                r_star: 0.0,
                m_star: 0.0,
                i_roll: 0.0,
                area: 0.0,
            },
            0.0,
        ); MESH_KEPT];
        let mut result = Ok(());
        for p in 0..self.len() {
            let (a, e) = (
                self.meshes.start[p] as usize,
                self.meshes.start[p + 1] as usize,
            );
            if a == e {
                continue;
            }
            // 1. The kept contacts of this particle (increasing entry order).
            let mut nk = 0usize;
            let mut over = 0usize;
            let r = self.mesh_row(p, t, &mut cands, |k, m, g, arm| {
                if nk < MESH_KEPT {
                    kept[nk] = (k as u32, m as u32, *g, arm);
                    nk += 1;
                } else {
                    over += 1;
                }
            });
            if let Err(err) = r {
                result = Err(err);
                break;
            }
            if over > 0 {
                result = Err(Error::Capacity {
                    kind: CapacityKind::WallContacts,
                    capacity: MESH_KEPT as u64,
                    needed: (MESH_KEPT + over) as u64,
                });
                break;
            }
            // 2. A new contact (zero history) on a triangle next to one that just lost its
            //    contact takes over that history: a sphere rolling or sliding across an edge
            //    keeps its tangential spring.
            let is_kept = |k: usize| kept[..nk].iter().any(|c| c.0 as usize == k);
            for &(k, m, _, _) in &kept[..nk] {
                let k = k as usize;
                if hist[k * stride..k * stride + hl].iter().any(|x| *x != 0.0) {
                    continue;
                }
                let mesh = &self.meshes.walls[m as usize].mesh;
                let tk = mesh.triangles()[self.meshes.tri[k] as usize];
                let donor = (a..e).find(|&o| {
                    o != k
                        && self.meshes.mesh[o] == m
                        && !is_kept(o)
                        && hist[o * stride..o * stride + hl].iter().any(|x| *x != 0.0)
                        && mesh.triangles()[self.meshes.tri[o] as usize]
                            .iter()
                            .any(|v| tk.contains(v))
                });
                if let Some(o) = donor {
                    for l in 0..stride {
                        hist[k * stride + l] = hist[o * stride + l];
                        hist[o * stride + l] = 0.0;
                    }
                }
            }
            // 3. Entries without a kept contact lose their history.
            for k in a..e {
                if !is_kept(k) {
                    for x in &mut hist[k * stride..(k + 1) * stride] {
                        *x = 0.0;
                    }
                }
            }
            // 4. Forces.
            let mut fsum = V3::ZERO;
            let mut tsum = V3::ZERO;
            let mut bad = None;
            let mut bad_mesh = 0usize;
            for &(k, m, ref g, arm) in &kept[..nk] {
                let k = k as usize;
                if g.delta > lim * self.radius[p] && bad.is_none() {
                    bad = Some(g.delta);
                    bad_mesh = m as usize;
                }
                let w = &self.meshes.walls[m as usize];
                let n = g.n;
                let vp = self.vel[p] + self.omega[p].cross(n * arm);
                let vw = w.motion.velocity_at(t);
                let c = self.materials.coeffs(self.material[p], w.material);
                let o = contact_force(
                    &model,
                    c,
                    g,
                    vw - vp,
                    self.omega[p],
                    &mut hist[k * stride..k * stride + hl],
                    dt_hist,
                );
                fsum += o.force;
                tsum += n.cross(o.force) * arm + o.roll;
                reaction[m as usize] -= o.force;
            }
            self.force[p] += fsum;
            self.torque[p] += tsum;
            if let Some(delta) = bad {
                result = Err(Error::ExcessiveOverlap {
                    id: self.id[p],
                    other: None,
                    wall: Some((self.walls.len() + bad_mesh) as u32),
                    overlap: delta,
                    radius: self.radius[p],
                    limit: lim,
                });
                break;
            }
        }
        self.meshes.hist = hist;
        self.meshes.force = reaction;
        result
    }
}
