//! Superquadric particles inside a [`World`] (see `docs/ARCHITECTURE.md`, "Superquadric
//! particles in the World").
//!
//! * **A superquadric is a one-member rigid body.** Its particle row in the world's arrays has
//!   the shape's **bounding radius** as radius (so the neighbour grid and the Verlet skin test
//!   work on bounding spheres unchanged) and is the single member, at the centre of mass, of a
//!   body of [`crate::world_clump`]: orientation, world angular momentum, the closed-form
//!   principal inertia of [`Superquadric::inertia_per_density`], the integration with
//!   [`crate::rigid`], energy, hash and checkpoint of the body state are the clump code path.
//! * **Own contact list.** Every list pair in which either side is a superquadric goes into
//!   the list kept here (rows by owner, the owner always a superquadric; superquadric pairs once,
//!   owner the lower new storage index), never into the sphere list, so the sphere pair kernel
//!   and the sphere gather are untouched. Each entry keeps `(a, b)` with `id(a) < id(b)`: `a` is
//!   body A of [`sq_pair`], so the warm start (A's body frame) and the tangential spring keep
//!   their orientation across rebuilds (copied, never negated).
//! * **History per entry** (`hstride = stride + 5` values, `+ 15` with contact reuse on): the
//!   contact law's history (`stride` values, tangential spring and EPSD rolling), then the warm
//!   start `x0_a.x, x0_a.y, x0_a.z, λ` and a flag (1 = valid), then the reuse record
//!   ([`REUSE_LEN`]).
//! * **Forces.** After the sphere gather, the narrow phase and the foundation's contact law
//!   (`R*` from the curvature radii) run per entry over fixed chunks (pairs, then walls; in
//!   parallel with rayon), then one sequential pass in list order adds each force at the
//!   contact point to both particles (torque `(p − x) × F` about each centre, plus rolling), then the second half kick runs as a separate pass (as with mesh
//!   walls); the body reduction of the clumps follows.
//! * **Walls.** Plane, disk (its face) and cylinder (its side) through [`sq_plane`] /
//!   [`sq_cylinder`]; the disk's rim and the cylinder's end circles through [`sq_circle`]
//!   where the face or side does not apply (see `sq_wall_solve`); rect and mesh
//!   walls are refused at creation ([`Error::Unsupported`]).
//! * `SqStatus::NotConverged` (pairs) and cylinder solves whose fallback search failed are counted
//!   ([`World::sq_not_converged`]); such a pair contributes no force that step and keeps its
//!   tangential spring (a cylinder solve whose fixed point cycles falls back to a 1-D search,
//!   see [`sq_cylinder`]).

use alloc::vec::Vec;

use crate::contact::{contact_force, Cohesion, Geom, Rolling};
use crate::error::{CapacityKind, Error, Result};
use crate::hash::Fnv1a;
use crate::math;
use crate::par;
use crate::rigid::Quat;
use crate::shape::clump::{ClumpTemplate, MassMethod, Sphere};
use crate::shape::superquadric::{
    sq_circle, sq_cylinder, sq_pair, sq_plane, CurvatureRadius, CylinderSide, Pose, SqContact,
    SqOutcome, SqParams, SqReuse, SqStatus, SqWallContact, Superquadric, Warm, SQ_REUSE_LEN,
};
use crate::vec3::V3;
use crate::wall::WallShape;
use crate::world::World;
use crate::world_clump::ClumpSpec;

/// Shape index of a particle that is not a superquadric.
pub const NO_SHAPE: u32 = u32::MAX;

/// Extra history values per superquadric entry: warm start (4) and its flag.
pub(crate) const WARM_LEN: usize = 5;

/// Values of the contact-reuse record, after the warm start, in every entry's history when
/// [`SqParams::reuse`] is on (wall entries carry it unused): flag (1 = valid), overlap, `R*`,
/// A's surface point (A's frame, from A's centre), B's surface point (B's frame), the normal
/// in A's frame and in B's frame.
pub(crate) const REUSE_LEN: usize = 1 + SQ_REUSE_LEN;

/// A new superquadric particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqSpec {
    /// Index of the shape (order of [`World::enable_superquadrics`]).
    pub shape: u32,
    pub position: V3,
    /// Orientation body → world (renormalised).
    pub orientation: Quat,
    pub velocity: V3,
    /// World angular velocity.
    pub omega: V3,
    pub material: u32,
}

impl SqSpec {
    /// A superquadric at rest.
    pub fn at(shape: u32, position: V3, orientation: Quat, material: u32) -> SqSpec {
        SqSpec {
            shape,
            position,
            orientation,
            velocity: V3::ZERO,
            omega: V3::ZERO,
            material,
        }
    }
}

/// The superquadric contact list (rows by owner in storage order).
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct SqLists {
    pub(crate) start: Vec<u32>,
    /// Body A (lower id) and B of each pair, storage indices.
    pub(crate) a: Vec<u32>,
    pub(crate) b: Vec<u32>,
    pub(crate) hist: Vec<f64>,
    pub(crate) wall_start: Vec<u32>,
    pub(crate) wall_p: Vec<u32>,
    pub(crate) wall_w: Vec<u32>,
    pub(crate) wall_hist: Vec<f64>,
}

impl SqLists {
    fn reserve(&mut self, n: usize, pairs: usize, walls: usize, hs: usize) {
        fn res<T>(v: &mut Vec<T>, cap: usize) {
            if v.capacity() < cap {
                v.reserve_exact(cap - v.len());
            }
        }
        res(&mut self.start, n + 1);
        res(&mut self.a, pairs);
        res(&mut self.b, pairs);
        res(&mut self.hist, pairs * hs);
        res(&mut self.wall_start, n + 1);
        res(&mut self.wall_p, walls);
        res(&mut self.wall_w, walls);
        res(&mut self.wall_hist, walls * hs);
    }
    fn clear(&mut self) {
        self.start.clear();
        self.a.clear();
        self.b.clear();
        self.hist.clear();
        self.wall_start.clear();
        self.wall_p.clear();
        self.wall_w.clear();
        self.wall_hist.clear();
    }
}

/// Superquadric shapes, the per-particle shape tag and the contact list.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct Sqs {
    pub(crate) shapes: Vec<Superquadric>,
    pub(crate) params: SqParams,
    /// Clump template index of shape 0: the shapes' templates follow the multisphere
    /// templates registered before ([`World::enable_clumps`]); 0 in a world of superquadrics
    /// only.
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) template0: u32,
    /// Per particle (storage order): its shape or [`NO_SHAPE`]. Empty when off.
    pub(crate) shape_of: Vec<u32>,
    pub(crate) lists: SqLists,
    /// Pair solves that did not converge (counted, no force that step).
    pub(crate) not_converged: u64,
    /// Cylinder-wall solves that did not converge.
    pub(crate) wall_not_converged: u64,
    /// Pair contacts moved from their reuse record instead of solved ([`SqParams::reuse`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) reused: u64,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) back: SqLists,
    /// Per pair / wall entry: the result of the parallel narrow phase and contact law, applied
    /// to the particles in list order afterwards (scratch, capacity fixed at creation).
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) pair_out: Vec<SqOut>,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) wall_out: Vec<SqOut>,
}

/// What one superquadric list entry contributes this step (see [`World::sq_forces`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SqOut {
    /// A force to apply (contact found).
    pub(crate) hit: bool,
    /// The contact was moved from the reuse record (no solve).
    pub(crate) reused: bool,
    /// The overlap exceeded the allowed fraction of the (smaller) bounding radius.
    pub(crate) over: bool,
    pub(crate) delta: f64,
    /// Force on A (pairs) or on the particle (walls).
    pub(crate) force: V3,
    /// Torque on A (or the particle), and on B (pairs).
    pub(crate) ta: V3,
    pub(crate) tb: V3,
}

impl Sqs {
    #[inline(always)]
    pub(crate) fn on(&self) -> bool {
        !self.shapes.is_empty()
    }

    /// History values per entry: the contact law's `stride`, the warm start, and the reuse
    /// record when reuse is on.
    #[inline(always)]
    pub(crate) fn hstride(&self, stride: usize) -> usize {
        stride
            + WARM_LEN
            + if self.params.reuse > 0.0 {
                REUSE_LEN
            } else {
                0
            }
    }

    pub(crate) fn reserve(&mut self, n: usize, pairs: usize, walls: usize, stride: usize) {
        let hs = self.hstride(stride);
        self.shape_of
            .reserve_exact(n.saturating_sub(self.shape_of.len()));
        self.lists.reserve(n, pairs, walls, hs);
        self.back.reserve(n, pairs, walls, hs);
        self.pair_out
            .reserve_exact(pairs.saturating_sub(self.pair_out.len()));
        self.wall_out
            .reserve_exact(walls.saturating_sub(self.wall_out.len()));
        if self.lists.start.is_empty() {
            self.lists.start.push(0);
            self.lists.wall_start.push(0);
        }
    }

    pub(crate) fn hash_into(&self, h: &mut Fnv1a) {
        if !self.on() {
            return;
        }
        h.u64(self.shapes.len() as u64);
        for s in &self.shapes {
            h.v3(s.half_axes());
            let (n1, n2) = s.exponents();
            h.f64(n1);
            h.f64(n2);
        }
        if self.template0 > 0 {
            h.u32(self.template0);
        }
        h.f64(self.params.tol);
        h.u32(self.params.max_iter);
        h.f64(self.params.radius_cap);
        if self.params.reuse > 0.0 {
            h.f64(self.params.reuse);
        }
        for &s in &self.shape_of {
            h.u32(s);
        }
        let l = &self.lists;
        h.u64(l.a.len() as u64);
        for k in 0..l.a.len() {
            h.u32(l.a[k]);
            h.u32(l.b[k]);
        }
        for &x in &l.hist {
            h.f64(x);
        }
        h.u64(l.wall_p.len() as u64);
        for k in 0..l.wall_p.len() {
            h.u32(l.wall_p[k]);
            h.u32(l.wall_w[k]);
        }
        for &x in &l.wall_hist {
            h.f64(x);
        }
        h.u64(self.not_converged);
        h.u64(self.wall_not_converged);
        if self.params.reuse > 0.0 {
            h.u64(self.reused);
        }
    }

    /// Check a deserialised state against `n` particles and `walls` walls.
    pub(crate) fn validate(
        &self,
        n: usize,
        walls: usize,
        stride: usize,
        templates: usize,
    ) -> core::result::Result<(), &'static str> {
        if !self.on() {
            return if self.shape_of.is_empty() && self.lists.a.is_empty() {
                Ok(())
            } else {
                Err("checkpoint superquadrics (state without shapes)")
            };
        }
        let l = &self.lists;
        let hs = self.hstride(stride);
        let ns = self.shapes.len() as u32;
        // The solver parameters and the shapes as their checked constructors make them (the
        // derived fields of a shape — reciprocal axes, bounding radius, integer exponents —
        // included).
        let p = self.params;
        if SqParams::new(p.tol, p.max_iter, p.curvature, p.radius_cap)
            .and_then(|q| q.with_reuse(p.reuse))
            .ok()
            != Some(p)
        {
            return Err("checkpoint superquadric solver parameters");
        }
        for s in &self.shapes {
            let h = s.half_axes();
            let (n1, n2) = s.exponents();
            if Superquadric::new(h.x, h.y, h.z, n1, n2).ok() != Some(*s) {
                return Err("checkpoint superquadric shape");
            }
        }
        if self.template0 as usize + self.shapes.len() != templates {
            return Err("checkpoint superquadrics (shape templates)");
        }
        if self.shape_of.len() != n
            || self.shape_of.iter().any(|&s| s != NO_SHAPE && s >= ns)
            || l.start.len() != n + 1
            || l.wall_start.len() != n + 1
            || l.a.len() != l.b.len()
            || l.hist.len() != l.a.len() * hs
            || l.wall_p.len() != l.wall_w.len()
            || l.wall_hist.len() != l.wall_p.len() * hs
            || l.a.iter().chain(l.b.iter()).any(|&i| i as usize >= n)
            || l.wall_p.iter().any(|&i| i as usize >= n)
            || l.wall_w.iter().any(|&w| w as usize >= walls)
            || l.start.windows(2).any(|w| w[0] > w[1])
            || l.wall_start.windows(2).any(|w| w[0] > w[1])
            || l.start[n] as usize != l.a.len()
            || l.wall_start[n] as usize != l.wall_p.len()
            || l.hist
                .iter()
                .chain(l.wall_hist.iter())
                .any(|x| !x.is_finite())
        {
            return Err("checkpoint superquadric list");
        }
        Ok(())
    }
}

impl Sqs {
    /// Check the shapes against the bodies of a deserialised state: a superquadric particle is
    /// the one member of a body of its shape's template, and a sphere (`NO_SHAPE`) belongs to
    /// no body or to a multisphere clump (a template below `template0`).
    pub(crate) fn validate_bodies(
        &self,
        body: &[u32],
        template: &[u32],
        radius: &[f64],
    ) -> core::result::Result<(), &'static str> {
        if !self.on() {
            return Ok(());
        }
        if body.len() != self.shape_of.len() || radius.len() != self.shape_of.len() {
            return Err("checkpoint superquadric shapes (no body per particle)");
        }
        // A superquadric's particle row has its shape's bounding radius.
        for (&s, &r) in self.shape_of.iter().zip(radius) {
            if s != NO_SHAPE && self.shapes.get(s as usize).map(|x| x.bounding_radius()) != Some(r)
            {
                return Err(
                    "checkpoint superquadric shapes (particle radius is not the bounding radius)",
                );
            }
        }
        for (&s, &b) in self.shape_of.iter().zip(body) {
            let t = if b == crate::world_clump::NO_BODY {
                None
            } else {
                match template.get(b as usize) {
                    Some(&t) => Some(t),
                    None => return Err("checkpoint superquadric shapes (body index)"),
                }
            };
            let ok = match (s, t) {
                (NO_SHAPE, None) => true,
                (NO_SHAPE, Some(t)) => t < self.template0,
                (s, Some(t)) => t == self.template0.saturating_add(s),
                (_, None) => false,
            };
            if !ok {
                return Err("checkpoint superquadric shapes (shape and body template differ)");
            }
        }
        Ok(())
    }
}

/// Refuse wall kinds the superquadric narrow phase does not handle.
pub(crate) fn check_wall_shape(shape: &WallShape) -> Result<()> {
    match shape {
        WallShape::Plane { .. } | WallShape::Cylinder { .. } | WallShape::Disk { .. } => Ok(()),
        WallShape::Rect { .. } => Err(Error::Unsupported {
            what: "a rect wall in a world with superquadric particles (superquadrics collide \
                   with plane, disk and cylinder walls only)",
        }),
    }
}

/// A pair's geometry this step: moved from the reuse record, or solved.
enum PairGeo {
    Reused(Hit),
    Solved(SqOutcome),
}

/// Result of one superquadric contact for the force pass.
#[derive(Clone, Copy)]
struct Hit {
    point: V3,
    normal: V3,
    delta: f64,
    r_star: f64,
}

impl Hit {
    fn of(c: &SqContact) -> Hit {
        Hit {
            point: c.point,
            normal: c.normal,
            delta: c.overlap,
            r_star: c.radius_eff,
        }
    }
}

impl World {
    /// Switch superquadric particles on: register the shapes and reserve room for `max_bodies`
    /// of them; `params` is the narrow-phase speed/accuracy knob. Once per world, before any
    /// superquadric is added. With multisphere clumps in the same world, call
    /// [`World::enable_clumps`] first: the shapes' templates are appended to the clump
    /// templates, `max_bodies` to the body capacity, and the two kinds of body share the body
    /// arrays (a superquadric body is a one-member body) and collide with each other (a clump
    /// member meets a superquadric as a sphere does). Refused: no shape, a bounding radius
    /// above `max_radius`, superquadrics already on, `max_bodies` 0 or above the particle
    /// capacity,
    /// mesh walls, rect walls (also added later), Hertz with [`CurvatureRadius::Skip`].
    pub fn enable_superquadrics(
        &mut self,
        shapes: &[Superquadric],
        max_bodies: u32,
        params: SqParams,
    ) -> Result<()> {
        if self.sqs.on() {
            return Err(Error::Unsupported {
                what: "enable_superquadrics twice (shapes are registered once per world)",
            });
        }
        if shapes.is_empty() {
            return Err(Error::InvalidParameter {
                what: "number of superquadric shapes",
                value: 0.0,
                valid: ">= 1",
            });
        }
        let params = SqParams::new(
            params.tol,
            params.max_iter,
            params.curvature,
            params.radius_cap,
        )?
        .with_reuse(params.reuse)?;
        if params.curvature == CurvatureRadius::Skip
            && self.cfg.contact.normal == crate::contact::NormalModel::Hertz
        {
            return Err(Error::Unsupported {
                what: "Hertz contacts with superquadric curvature = skip (Hertz needs the \
                       curvature radius: use gaussian or mean, or a Hooke normal law)",
            });
        }
        if !self.meshes.walls.is_empty() {
            return Err(Error::Unsupported {
                what: "mesh walls with superquadric particles",
            });
        }
        for w in &self.walls {
            check_wall_shape(&w.shape)?;
        }
        let mut templates = Vec::with_capacity(shapes.len());
        for s in shapes {
            let br = s.bounding_radius();
            templates.push(ClumpTemplate {
                members: alloc::vec![Sphere {
                    centre: V3::ZERO,
                    radius: br,
                }],
                volume: s.volume(),
                inertia_per_density: s.inertia_per_density(),
                com_input: V3::ZERO,
                to_input: Quat::IDENTITY,
                bounding_radius: br,
                method: MassMethod::Exact,
            });
        }
        let template0 = if self.clumps.on() {
            // After multisphere clumps: append the shapes' templates and the body capacity.
            // Each kind up to the particle capacity (a body has at least one particle, so
            // the particle capacity bounds what is used; the sum only sizes the reservation).
            let cap = self.clumps.capacity as u64 + max_bodies as u64;
            if max_bodies == 0 || max_bodies > self.cfg.capacity.particles {
                return Err(Error::InvalidParameter {
                    what: "superquadric capacity (max_bodies)",
                    value: max_bodies as f64,
                    valid: "1 ..= the particle capacity",
                });
            }
            for t in &templates {
                if t.bounding_radius > self.cfg.max_radius {
                    return Err(Error::InvalidParameter {
                        what: "superquadric bounding radius (must be <= the world's max_radius)",
                        value: t.bounding_radius,
                        valid: "<= max_radius set at creation",
                    });
                }
            }
            let t0 = self.clumps.templates.len() as u32;
            self.clumps.templates.extend(templates);
            self.clumps.capacity = cap as u32;
            let np = self.cfg.capacity.particles as usize;
            self.clumps.reserve(np, cap as usize);
            t0
        } else {
            self.enable_clumps(&templates, max_bodies)?;
            0
        };
        let c = self.cfg.capacity;
        let mut s = Sqs {
            shapes: shapes.to_vec(),
            params,
            template0,
            ..Default::default()
        };
        s.reserve(
            c.particles as usize,
            c.pairs as usize,
            c.wall_contacts as usize,
            self.stride as usize,
        );
        s.shape_of.resize(self.len(), NO_SHAPE);
        s.lists.start.resize(self.len() + 1, 0);
        s.lists.wall_start.resize(self.len() + 1, 0);
        self.sqs = s;
        self.lists_valid = false;
        self.forces_valid = false;
        Ok(())
    }

    /// Add a superquadric particle; returns its id. Its body index is
    /// [`World::clump_count`]` − 1` afterwards (the clump accessors give its state).
    pub fn add_superquadric(&mut self, s: SqSpec) -> Result<u32> {
        if !self.sqs.on() {
            return Err(Error::Unsupported {
                what: "add_superquadric before enable_superquadrics (register the shapes first)",
            });
        }
        if s.shape as usize >= self.sqs.shapes.len() {
            return Err(Error::InvalidParameter {
                what: "superquadric shape index",
                value: s.shape as f64,
                valid: "< number of shapes given to enable_superquadrics",
            });
        }
        let id = self.next_id;
        self.add_clump(ClumpSpec {
            template: s.shape + self.sqs.template0,
            position: s.position,
            orientation: s.orientation,
            velocity: s.velocity,
            omega: s.omega,
            material: s.material,
        })?;
        Ok(id)
    }

    /// Superquadric pair solves that did not converge (no force that step), and cylinder-wall
    /// solves whose fixed point and fallback search both failed (no force that step).
    pub fn sq_not_converged(&self) -> (u64, u64) {
        (self.sqs.not_converged, self.sqs.wall_not_converged)
    }

    /// Superquadric pair contacts that were moved from their last solve instead of solved
    /// again ([`SqParams::reuse`]; 0 when reuse is off).
    pub fn sq_reused(&self) -> u64 {
        self.sqs.reused
    }

    /// Shape of each particle (storage order; [`NO_SHAPE`] for a sphere). Empty when off.
    pub fn particle_shapes(&self) -> &[u32] {
        &self.sqs.shape_of
    }

    /// The registered superquadric shapes.
    pub fn sq_shapes(&self) -> &[Superquadric] {
        &self.sqs.shapes
    }

    /// Orientation of particle `i` (storage index): its body's for a superquadric, identity
    /// for a sphere.
    #[inline]
    fn sq_orientation(&self, i: usize) -> Quat {
        let b = self.clumps.body[i];
        if b == crate::world_clump::NO_BODY {
            Quat::IDENTITY
        } else {
            self.clumps.q[b as usize]
        }
    }

    /// Centre and orientation of particle `i` (a pose of the narrow phase).
    fn sq_pose(&self, i: usize) -> Pose {
        Pose::new(self.pos[i], self.sq_orientation(i))
    }

    /// Build the superquadric list into the back buffer (called by the rebuild after the sphere
    /// list; `perm` new → old index, `cell_start` the new grid by cell rank, `cell_rank`
    /// the rank of each cell). No state changes;
    /// a capacity error leaves everything as it was.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn sq_rebuild(
        &mut self,
        perm: &[u32],
        cell_start: &[u32],
        cell_rank: &[u32],
        wall_offset: &[V3],
    ) -> Result<()> {
        let stride = self.stride as usize;
        let hs = self.sqs.hstride(stride);
        let skin = self.cfg.skin;
        let grid = self.grid;
        let cap_pairs = self.cfg.capacity.pairs as usize;
        let cap_walls = self.cfg.capacity.wall_contacts as usize;
        let n_new = perm.len();
        let mut back = core::mem::take(&mut self.sqs.back);
        back.clear();
        let old = &self.sqs.lists;
        let shape = &self.sqs.shape_of;
        let mut needed_pairs = 0usize;
        let mut needed_walls = 0usize;
        let mut r = Ok(());
        for p in 0..n_new {
            let io = perm[p] as usize;
            back.start.push(back.a.len() as u32);
            back.wall_start.push(back.wall_p.len() as u32);
            if shape[io] == NO_SHAPE {
                continue;
            }
            let xi = self.pos[io];
            let ri = self.radius[io];
            let cc = grid.coords(xi);
            // All 27 cells: the owner is the superquadric (for sq–sq pairs, the lower new index).
            for dz in -1i32..=1 {
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (x, y, z) = (cc.0 as i32 + dx, cc.1 as i32 + dy, cc.2 as i32 + dz);
                        if x < 0
                            || y < 0
                            || z < 0
                            || x >= grid.nx as i32
                            || y >= grid.ny as i32
                            || z >= grid.nz as i32
                        {
                            continue;
                        }
                        let cn =
                            cell_rank[grid.index((x as u32, y as u32, z as u32)) as usize] as usize;
                        for q in cell_start[cn] as usize..cell_start[cn + 1] as usize {
                            if q == p {
                                continue;
                            }
                            let jo = perm[q] as usize;
                            if shape[jo] != NO_SHAPE && q < p {
                                continue;
                            }
                            let d = self.pos[jo] - xi;
                            let cut = ri + self.radius[jo] + skin;
                            if d.norm2() >= cut * cut {
                                continue;
                            }
                            needed_pairs += 1;
                            if back.a.len() >= cap_pairs {
                                continue;
                            }
                            let (a, b) = if self.id[io] < self.id[jo] {
                                (p, q)
                            } else {
                                (q, p)
                            };
                            back.a.push(a as u32);
                            back.b.push(b as u32);
                            // Carry history: the old entry sits in io's or jo's old row.
                            let mut found = false;
                            for row in [io, jo] {
                                let other = if row == io { jo } else { io };
                                let (k0, k1) =
                                    (old.start[row] as usize, old.start[row + 1] as usize);
                                for k in k0..k1 {
                                    let (oa, ob) = (old.a[k] as usize, old.b[k] as usize);
                                    if (oa == row && ob == other) || (ob == row && oa == other) {
                                        back.hist
                                            .extend_from_slice(&old.hist[k * hs..(k + 1) * hs]);
                                        found = true;
                                        break;
                                    }
                                }
                                if found {
                                    break;
                                }
                            }
                            if !found {
                                back.hist.extend(core::iter::repeat_n(0.0, hs));
                            }
                        }
                    }
                }
            }
            needed_walls += crate::world::list_walls_of(
                &self.walls,
                wall_offset,
                xi,
                ri + skin,
                p as u32,
                (old.wall_start[io] as usize, old.wall_start[io + 1] as usize),
                (&old.wall_w, &old.wall_hist),
                hs,
                cap_walls,
                (&mut back.wall_p, &mut back.wall_w, &mut back.wall_hist),
            );
        }
        back.start.push(back.a.len() as u32);
        back.wall_start.push(back.wall_p.len() as u32);
        if needed_pairs > cap_pairs {
            r = Err(Error::Capacity {
                kind: CapacityKind::Pairs,
                capacity: cap_pairs as u64,
                needed: needed_pairs as u64,
            });
        } else if needed_walls > cap_walls {
            r = Err(Error::Capacity {
                kind: CapacityKind::WallContacts,
                capacity: cap_walls as u64,
                needed: needed_walls as u64,
            });
        }
        self.sqs.back = back;
        r
    }
}

impl Sqs {
    /// After a successful rebuild: permute the tags, swap in the new list.
    pub(crate) fn commit(&mut self, perm: &[u32], tmp: &mut Vec<u32>) {
        let s = self;
        tmp.clear();
        for &p in perm {
            tmp.push(s.shape_of[p as usize]);
        }
        core::mem::swap(&mut s.shape_of, tmp);
        core::mem::swap(&mut s.lists, &mut s.back);
    }
}

impl World {
    /// The narrow-phase shape of particle `i` (a sphere partner is the superquadric
    /// n1 = n2 = 2, a = b = c = r).
    fn sq_shape_of(&self, i: usize) -> Superquadric {
        let s = self.sqs.shape_of[i];
        if s == NO_SHAPE {
            Superquadric::sphere(self.radius[i]).unwrap_or(self.sqs.shapes[0])
        } else {
            self.sqs.shapes[s as usize]
        }
    }

    /// Narrow phase of the superquadric list entry `(a, b)` with the warm start kept in its
    /// history `h` (read only).
    fn sq_pair_solve(&self, a: usize, b: usize, h: &[f64], params: &SqParams) -> SqOutcome {
        let stride = self.stride as usize;
        let pa = self.sq_pose(a);
        let pb = self.sq_pose(b);
        let warm = if h[stride + 4] == 1.0 {
            Some(Warm {
                x0_a: V3::new(h[stride], h[stride + 1], h[stride + 2]),
                lambda: h[stride + 3],
            })
        } else {
            None
        };
        sq_pair(
            &self.sq_shape_of(a),
            &pa,
            &self.sq_shape_of(b),
            &pb,
            warm,
            params,
        )
    }

    /// The contact law's geometry of a superquadric pair in contact.
    fn sq_pair_geom(&self, a: usize, b: usize, c: &Hit) -> Geom {
        let model = &self.cfg.contact;
        let (ra, rb) = (self.radius[a], self.radius[b]);
        let (ma, mb) = (self.mass[a], self.mass[b]);
        let r_star = if c.r_star.is_finite() && c.r_star > 0.0 {
            c.r_star
        } else {
            ra * rb / (ra + rb)
        };
        let i_roll = if model.rolling == Rolling::ElasticPlastic {
            let x = 1.4 * ma * ra * ra;
            let y = 1.4 * mb * rb * rb;
            x * y / (x + y)
        } else {
            0.0
        };
        let area = if model.cohesion == Cohesion::Sjkr {
            2.0 * math::PI * r_star * c.delta
        } else {
            0.0
        };
        Geom {
            n: c.normal,
            delta: c.delta,
            r_star,
            m_star: ma * mb / (ma + mb),
            i_roll,
            area,
        }
    }

    /// Narrow phase of superquadric `p` against wall `w` displaced by `off`: (converged,
    /// contact). A cylinder solve whose fixed point cycles gives the fallback search's contact.
    /// Finite walls: a disk's face acts where the particle's deepest point projects inside
    /// the disk, its rim otherwise; a cylinder's side acts where the contact point is within
    /// its length (for a centre beyond an end: only if the edge circle of the nearer end does
    /// not touch and the body reaches the shell through the shell), else that edge circle
    /// ([`sq_circle`]; one end only, so a cylinder shorter than a body is not modelled).
    fn sq_wall_solve(
        &self,
        p: usize,
        w: usize,
        off: V3,
        params: &SqParams,
    ) -> (bool, Option<SqWallContact>) {
        let sh = self.sq_shape_of(p);
        let pose = self.sq_pose(p);
        match self.walls[w].shape {
            WallShape::Plane { point, normal } => {
                (true, sq_plane(&sh, &pose, point + off, normal, params))
            }
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let base = base + off;
                let d = self.pos[p] - base;
                let h = d.dot(axis);
                let rc = d - axis * h;
                let side = if rc.norm() < radius {
                    CylinderSide::Inside
                } else {
                    CylinderSide::Outside
                };
                let in_length = |c: &SqWallContact| {
                    let s = (c.point - base).dot(axis);
                    (0.0..=length).contains(&s)
                };
                let end = if h < 0.5 * length {
                    base
                } else {
                    base + axis * length
                };
                if (0.0..=length).contains(&h) {
                    // The side, where the contact point is within the length; else the edge
                    // circle of the nearer end (a body straddling the rim — e.g. flowing out
                    // under a lifted cylinder — is pushed off the edge, as a sphere is).
                    let o = sq_cylinder(&sh, &pose, base, axis, radius, side, params);
                    if let Some(c) = o.contact.filter(in_length) {
                        return (o.converged, Some(c));
                    }
                    return (
                        o.converged,
                        sq_circle(&sh, &pose, end, axis, radius, params),
                    );
                }
                // Centre beyond an end: the edge first; else the side, but only where the body
                // reaches the shell through the shell — the segment from the centre to the
                // deepest point crosses the radius within the length. A body that reaches
                // into the shell's height range through the open end crosses the radius
                // beyond the end and meets no shell (the side solve would see it on the wrong
                // side, with a deep overlap).
                if let Some(c) = sq_circle(&sh, &pose, end, axis, radius, params) {
                    return (true, Some(c));
                }
                let o = sq_cylinder(&sh, &pose, base, axis, radius, side, params);
                let through_shell = |c: &SqWallContact| {
                    let ds = c.point_particle - base;
                    let hs = ds.dot(axis);
                    let dr = (ds - axis * hs) - rc;
                    // |rc + t dr| = radius, t in [0, 1] (the ends are on opposite sides).
                    let (qa, qb, qc) = (dr.norm2(), 2.0 * rc.dot(dr), rc.norm2() - radius * radius);
                    let disc = qb * qb - 4.0 * qa * qc;
                    if qa <= 0.0 || disc.is_nan() || disc < 0.0 {
                        return false;
                    }
                    let sq = math::sqrt(disc);
                    let (t1, t2) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
                    let t = if (0.0..=1.0).contains(&t1) { t1 } else { t2 };
                    (0.0..=1.0).contains(&t) && (0.0..=length).contains(&(h + t * (hs - h)))
                };
                match o.contact.filter(|c| in_length(c) && through_shell(c)) {
                    Some(c) => (o.converged, Some(c)),
                    None => (o.converged, None),
                }
            }
            // The disk's face, on the side of the particle's centre, where the particle's
            // deepest point projects inside the disk; otherwise its rim (an edge circle).
            WallShape::Disk {
                center,
                normal,
                radius,
            } => {
                let c0 = center + off;
                let s = (self.pos[p] - c0).dot(normal);
                let face = if s >= 0.0 { normal } else { -normal };
                let on_face = |c: &SqWallContact| {
                    let q = c.point_particle - c0;
                    (q - normal * q.dot(normal)).norm2() <= radius * radius
                };
                let c = match sq_plane(&sh, &pose, c0, face, params) {
                    Some(c) if on_face(&c) => Some(c),
                    _ => sq_circle(&sh, &pose, c0, normal, radius, params),
                };
                (true, c)
            }
            // Refused at creation (check_wall_shape).
            WallShape::Rect { .. } => (true, None),
        }
    }

    /// The contact law's geometry of a superquadric wall contact.
    fn sq_wall_geom(&self, p: usize, c: &SqWallContact) -> Geom {
        let model = &self.cfg.contact;
        let r = self.radius[p];
        let m = self.mass[p];
        let r_star = if c.radius.is_finite() && c.radius > 0.0 {
            c.radius
        } else {
            r
        };
        let area = if model.cohesion == Cohesion::Sjkr {
            2.0 * math::PI * r_star * c.overlap
        } else {
            0.0
        };
        Geom {
            n: c.normal,
            delta: c.overlap,
            r_star,
            m_star: m,
            i_roll: 1.4 * m * r * r,
            area,
        }
    }

    /// The superquadric list's contacts in the current state, read only (the warm starts as
    /// stored, walls at their offset at the current time): `f(geometry, contact-law history,
    /// material of each side)` per contact, pairs then walls. Returns (pair contacts, wall
    /// contacts).
    fn sq_for_each_contact(&self, mut f: impl FnMut(&Geom, &[f64], u32, u32)) -> (u64, u64) {
        if !self.sqs.on() {
            return (0, 0);
        }
        let stride = self.stride as usize;
        let hs = self.sqs.hstride(stride);
        let hl = self.cfg.contact.history_len();
        let params = self.sqs.params;
        let l = &self.sqs.lists;
        let (mut np, mut nw) = (0u64, 0u64);
        for k in 0..l.a.len() {
            let (a, b) = (l.a[k] as usize, l.b[k] as usize);
            let h = &l.hist[k * hs..(k + 1) * hs];
            let hit = match self.sq_pair_geo(a, b, h, &params) {
                PairGeo::Reused(hit) => Some(hit),
                PairGeo::Solved(o) if o.status == SqStatus::Contact => {
                    o.contact.map(|c| Hit::of(&c))
                }
                PairGeo::Solved(_) => None,
            };
            if let Some(hit) = hit {
                np += 1;
                f(
                    &self.sq_pair_geom(a, b, &hit),
                    &h[..hl],
                    self.material[a],
                    self.material[b],
                );
            }
        }
        for k in 0..l.wall_p.len() {
            let (p, w) = (l.wall_p[k] as usize, l.wall_w[k] as usize);
            let h = &l.wall_hist[k * hs..(k + 1) * hs];
            let off = self.walls[w].motion.offset(self.time());
            if let (_, Some(c)) = self.sq_wall_solve(p, w, off, &params) {
                nw += 1;
                f(
                    &self.sq_wall_geom(p, &c),
                    &h[..hl],
                    self.material[p],
                    self.walls[w].material,
                );
            }
        }
        (np, nw)
    }

    /// Elastic energy stored in the superquadric contacts (pairs and walls), and their counts.
    pub(crate) fn sq_contacts(&self) -> (f64, u64, u64) {
        let model = self.cfg.contact;
        let mut sum = 0.0;
        let (np, nw) = self.sq_for_each_contact(|g, h, ma, mb| {
            let c = self.materials.coeffs(ma, mb);
            sum += crate::contact::elastic_energy(&model, c, g, h);
        });
        (sum, np, nw)
    }

    /// One pair entry: narrow phase with the warm start in `h`, warm start and contact-law
    /// history updated in `h`, the force and torques returned (applied later in list order).
    /// Returns (output, not converged).
    fn sq_pair_entry(&self, a: usize, b: usize, h: &mut [f64], dt_hist: f64) -> (SqOut, bool) {
        let stride = self.stride as usize;
        let params = self.sqs.params;
        let reuse = params.reuse > 0.0;
        let r0 = stride + WARM_LEN;
        let o = match self.sq_pair_geo(a, b, h, &params) {
            PairGeo::Reused(hit) => {
                let mut out = self.sq_pair_force(a, b, &hit, h, dt_hist);
                out.reused = true;
                return (out, false);
            }
            PairGeo::Solved(o) => o,
        };
        if reuse {
            h[r0] = 0.0;
        }
        let hit = match o.status {
            SqStatus::NotConverged => {
                h[stride + 4] = 0.0;
                return (SqOut::default(), true);
            }
            SqStatus::SeparatedPrecheck => {
                h[stride + 4] = 0.0;
                None
            }
            SqStatus::Separated | SqStatus::SeparatedWarm => {
                set_warm(h, stride, o.warm);
                None
            }
            SqStatus::Contact => {
                set_warm(h, stride, o.warm);
                o.contact.map(|c| {
                    if reuse {
                        self.set_reuse(a, b, &c, &mut h[r0..r0 + REUSE_LEN]);
                    }
                    Hit::of(&c)
                })
            }
        };
        let Some(c) = hit else {
            for x in h[..stride].iter_mut() {
                *x = 0.0;
            }
            return (SqOut::default(), false);
        };
        (self.sq_pair_force(a, b, &c, h, dt_hist), false)
    }

    /// The pair's geometry this step: from the reuse record when it is valid and the bodies
    /// have moved less than the reuse threshold since it was solved, else the narrow phase.
    fn sq_pair_geo(&self, a: usize, b: usize, h: &[f64], params: &SqParams) -> PairGeo {
        if params.reuse > 0.0 {
            let r0 = self.stride as usize + WARM_LEN;
            if h[r0] == 1.0 {
                if let Some(hit) = self.sq_moved(a, b, &h[r0..r0 + REUSE_LEN], params.reuse) {
                    return PairGeo::Reused(hit);
                }
            }
        }
        PairGeo::Solved(self.sq_pair_solve(a, b, h, params))
    }

    /// Write the reuse record `r` (flag, then [`SqReuse`]) of a contact solved now.
    fn set_reuse(&self, a: usize, b: usize, c: &SqContact, r: &mut [f64]) {
        let pa = self.sq_pose(a);
        let pb = self.sq_pose(b);
        r[0] = 1.0;
        SqReuse::new(c, &pa, &pb).to_slice(&mut r[1..]);
    }

    /// The contact of the reuse record `r` moved to the bodies' poses now
    /// ([`SqReuse::moved`], thresholds `eps` × the smaller bounding radius and `eps` rad).
    fn sq_moved(&self, a: usize, b: usize, r: &[f64], eps: f64) -> Option<Hit> {
        let pa = self.sq_pose(a);
        let pb = self.sq_pose(b);
        let len = eps * math::min(self.radius[a], self.radius[b]);
        SqReuse::from_slice(&r[1..])
            .moved(&pa, &pb, len, eps)
            .map(|c| Hit::of(&c))
    }

    /// The contact law of a pair contact `c` (history `h` updated), as an output to apply.
    fn sq_pair_force(&self, a: usize, b: usize, c: &Hit, h: &mut [f64], dt_hist: f64) -> SqOut {
        let hl = self.cfg.contact.history_len();
        let lim = self.cfg.timestep.max_overlap_fraction;
        let (ra, rb) = (self.radius[a], self.radius[b]);
        let g = self.sq_pair_geom(a, b, c);
        let (da, db) = (c.point - self.pos[a], c.point - self.pos[b]);
        let va = self.vel[a] + self.omega[a].cross(da);
        let vb = self.vel[b] + self.omega[b].cross(db);
        let co = self.materials.coeffs(self.material[a], self.material[b]);
        let out = contact_force(
            &self.cfg.contact,
            co,
            &g,
            vb - va,
            self.omega[a] - self.omega[b],
            &mut h[..hl],
            dt_hist,
        );
        SqOut {
            hit: true,
            reused: false,
            over: c.delta > lim * math::min(ra, rb),
            delta: c.delta,
            force: out.force,
            ta: da.cross(out.force) + out.roll,
            tb: db.cross(-out.force) - out.roll,
        }
    }

    /// One wall entry, as [`World::sq_pair_entry`]. Returns (output, not converged).
    fn sq_wall_entry(&self, p: usize, w: usize, h: &mut [f64], dt_hist: f64) -> (SqOut, bool) {
        let stride = self.stride as usize;
        let hl = self.cfg.contact.history_len();
        let params = self.sqs.params;
        // Not converged (cylinders: the fallback search found no finite value): counted.
        let off = self.scratch.wall_offset[w];
        let (converged, wc) = self.sq_wall_solve(p, w, off, &params);
        let Some(c) = wc else {
            for x in h[..stride].iter_mut() {
                *x = 0.0;
            }
            return (SqOut::default(), !converged);
        };
        let lim = self.cfg.timestep.max_overlap_fraction;
        let g = self.sq_wall_geom(p, &c);
        let dp = c.point - self.pos[p];
        let vp = self.vel[p] + self.omega[p].cross(dp);
        let vw = self.scratch.wall_velocity[w];
        let co = self
            .materials
            .coeffs(self.material[p], self.walls[w].material);
        let out = contact_force(
            &self.cfg.contact,
            co,
            &g,
            vw - vp,
            self.omega[p],
            &mut h[..hl],
            dt_hist,
        );
        (
            SqOut {
                hit: true,
                reused: false,
                over: c.overlap > lim * self.radius[p],
                delta: c.overlap,
                force: out.force,
                ta: dp.cross(out.force) + out.roll,
                tb: V3::ZERO,
            },
            !converged,
        )
    }

    /// The force pass of the superquadric list: the narrow phase and the contact law of every
    /// entry (pairs, then walls) run over fixed chunks of [`par::SQ_CHUNK`] entries —
    /// in parallel with `rayon`; each entry writes only its own history and output — then the
    /// forces and torques are added to the particles sequentially in list order, so the sums
    /// do not depend on the thread count. `dt_hist` as in the sphere pass. Returns an
    /// excessive-overlap error naming the first offending contact in list order.
    pub(crate) fn sq_forces(&mut self, dt_hist: f64) -> Result<()> {
        let hs = self.sqs.hstride(self.stride as usize);
        let mut lists = core::mem::take(&mut self.sqs.lists);
        let mut pair_out = core::mem::take(&mut self.sqs.pair_out);
        let mut wall_out = core::mem::take(&mut self.sqs.wall_out);
        pair_out.clear();
        pair_out.resize(lists.a.len(), SqOut::default());
        wall_out.clear();
        wall_out.resize(lists.wall_p.len(), SqOut::default());
        let this = &*self;
        let nc = solve_entries(
            &mut lists.hist,
            hs,
            &mut pair_out,
            &lists.a,
            &lists.b,
            &|a, b, h| this.sq_pair_entry(a, b, h, dt_hist),
        );
        let wnc = solve_entries(
            &mut lists.wall_hist,
            hs,
            &mut wall_out,
            &lists.wall_p,
            &lists.wall_w,
            &|p, w, h| this.sq_wall_entry(p, w, h, dt_hist),
        );
        // Apply in list order.
        let lim = self.cfg.timestep.max_overlap_fraction;
        let mut bad: Option<Error> = None;
        let mut reused = 0u64;
        for (k, o) in pair_out.iter().enumerate() {
            if !o.hit {
                continue;
            }
            reused += o.reused as u64;
            let (a, b) = (lists.a[k] as usize, lists.b[k] as usize);
            if o.over && bad.is_none() {
                bad = Some(Error::ExcessiveOverlap {
                    id: self.id[a],
                    other: Some(self.id[b]),
                    wall: None,
                    overlap: o.delta,
                    radius: math::min(self.radius[a], self.radius[b]),
                    limit: lim,
                });
            }
            self.force[a] += o.force;
            self.torque[a] += o.ta;
            self.force[b] -= o.force;
            self.torque[b] += o.tb;
        }
        let mut wall_force = core::mem::take(&mut self.scratch.wall_force);
        for (k, o) in wall_out.iter().enumerate() {
            if !o.hit {
                continue;
            }
            let (p, w) = (lists.wall_p[k] as usize, lists.wall_w[k] as usize);
            if o.over && bad.is_none() {
                bad = Some(Error::ExcessiveOverlap {
                    id: self.id[p],
                    other: None,
                    wall: Some(w as u32),
                    overlap: o.delta,
                    radius: self.radius[p],
                    limit: lim,
                });
            }
            self.force[p] += o.force;
            self.torque[p] += o.ta;
            wall_force[w] -= o.force;
        }
        self.scratch.wall_force = wall_force;
        self.sqs.lists = lists;
        self.sqs.pair_out = pair_out;
        self.sqs.wall_out = wall_out;
        self.sqs.not_converged += nc;
        self.sqs.wall_not_converged += wnc;
        self.sqs.reused += reused;
        match bad {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// Run `entry(i, j, history)` for every list entry `(ia[k], ib[k])` (history rows of `hs`
/// values) over fixed chunks of [`par::SQ_CHUNK`] entries, in parallel with `rayon`, storing
/// each output in `out[k]`; returns how many did not converge (an integer sum: independent of
/// the thread count).
fn solve_entries<F>(
    hist: &mut [f64],
    hs: usize,
    out: &mut [SqOut],
    ia: &[u32],
    ib: &[u32],
    entry: &F,
) -> u64
where
    F: Fn(usize, usize, &mut [f64]) -> (SqOut, bool) + Sync,
{
    let chunk = par::SQ_CHUNK;
    par::chunks2_reduce(
        hist,
        chunk * hs,
        out,
        chunk,
        0u64,
        |c, h, out| {
            let mut n = 0u64;
            for (j, o) in out.iter_mut().enumerate() {
                let k = c * chunk + j;
                let (r, failed) =
                    entry(ia[k] as usize, ib[k] as usize, &mut h[j * hs..(j + 1) * hs]);
                *o = r;
                n += failed as u64;
            }
            n
        },
        |x, y| x + y,
    )
}

fn set_warm(h: &mut [f64], stride: usize, w: Warm) {
    h[stride] = w.x0_a.x;
    h[stride + 1] = w.x0_a.y;
    h[stride + 2] = w.x0_a.z;
    h[stride + 3] = w.lambda;
    h[stride + 4] = 1.0;
}
