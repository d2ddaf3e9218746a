//! Multisphere clumps inside a [`World`]: rigid bodies made of member spheres.
//!
//! * **Members are particles.** Each member sphere of a clump is an ordinary particle of the
//!   world's arrays (radius, material, position, velocity, spin), so every contact law, wall,
//!   mesh wall, the neighbour list with its history and the parallel gather apply to it
//!   unchanged. A member's `mass` is the **body's** mass (the contact law's `m*` and rolling
//!   inertia then see the body, as for a sphere of that mass); members of a clump have
//!   consecutive ids.
//! * **No contacts inside a clump.** The list build skips pairs of members of the same body.
//! * **Reduction.** After the force gather, per body in body order and per member in template
//!   order: `F = m g + Σ_k (f_k − m g)` (`f_k` the member's gathered force, which carries its
//!   own `m g`) and `τ = Σ_k (x_k − x_b) × (f_k − m g) + t_k` (`t_k` the member's gathered
//!   torque about its centre, contact and rolling torques).
//! * **Integration** (`crate::rigid`): translation velocity Verlet; rotation with the world
//!   angular momentum `L` (half kicks `L += τ h/2`) and the implicit-midpoint free rotation
//!   [`crate::rigid::rotate_free`]. After each update the members are set from the body:
//!   `x_k = x_b + R c_k`, `v_k = v_b + ω × (x_k − x_b)`, `ω_k = ω = R I⁻¹ Rᵀ L`.
//! * **Cost.** A world without clumps has empty arrays here; its step runs the plain sphere
//!   path (one loop-invariant test per stage) and its state hash is unchanged.
//!
//! Superquadrics (core/src/world_sq.rs) are one-member bodies of this path: their template is
//! one sphere of the bounding radius with the superquadric's mass properties, their contacts
//! have their own list; the rigid-body state and the integration here do not depend on the
//! shape.

use alloc::vec::Vec;

use crate::error::{CapacityKind, Error, Result};
use crate::hash::Fnv1a;
use crate::rigid::{self, Quat, RotParams};
use crate::shape::clump::ClumpTemplate;
use crate::vec3::V3;
use crate::world::{ParticleSpec, World};

/// Body index of a particle that is not a clump member.
pub const NO_BODY: u32 = u32::MAX;

/// A new clump.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClumpSpec {
    /// Index of the template (order of [`World::enable_clumps`]).
    pub template: u32,
    /// Centre of mass (world).
    pub position: V3,
    /// Orientation body (principal frame of the template) → world; renormalised.
    pub orientation: Quat,
    pub velocity: V3,
    /// World angular velocity.
    pub omega: V3,
    pub material: u32,
}

impl ClumpSpec {
    /// A clump at rest.
    pub fn at(template: u32, position: V3, orientation: Quat, material: u32) -> ClumpSpec {
        ClumpSpec {
            template,
            position,
            orientation,
            velocity: V3::ZERO,
            omega: V3::ZERO,
            material,
        }
    }
}

/// Clump templates, the per-particle body tag and the body state (structure of arrays, body
/// order = insertion order; never reordered).
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct Clumps {
    pub(crate) templates: Vec<ClumpTemplate>,
    /// Largest number of bodies.
    pub(crate) capacity: u32,
    pub(crate) rot: RotParams,
    /// Per particle (storage order): its body or [`NO_BODY`]. Empty when clumps are off.
    pub(crate) body: Vec<u32>,
    // Per body.
    pub(crate) template: Vec<u32>,
    pub(crate) material: Vec<u32>,
    /// Id of member 0 (members have consecutive ids).
    pub(crate) first_id: Vec<u32>,
    /// Rows into `member_idx`, len bodies + 1.
    pub(crate) member_start: Vec<u32>,
    pub(crate) mass: Vec<f64>,
    pub(crate) inv_mass: Vec<f64>,
    /// `1/I1, 1/I2, 1/I3` (principal frame).
    pub(crate) inv_inertia: Vec<V3>,
    pub(crate) pos: Vec<V3>,
    pub(crate) vel: Vec<V3>,
    pub(crate) q: Vec<Quat>,
    /// Angular momentum (world frame).
    pub(crate) l: Vec<V3>,
    /// Force and torque (about the centre of mass) at the last evaluation.
    pub(crate) force: Vec<V3>,
    pub(crate) torque: Vec<V3>,
    /// Rotation steps whose Newton solve hit the iteration cap.
    pub(crate) not_converged: u64,
    /// Storage index of each member (rows `member_start`); rebuilt from `body` and the ids.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub(crate) member_idx: Vec<u32>,
}

impl Clumps {
    #[inline(always)]
    pub(crate) fn on(&self) -> bool {
        !self.templates.is_empty()
    }

    pub(crate) fn len(&self) -> usize {
        self.template.len()
    }

    /// Reserve every buffer: `particles` rows of the tag, `bodies` bodies.
    pub(crate) fn reserve(&mut self, particles: usize, bodies: usize) {
        fn res<T>(v: &mut Vec<T>, cap: usize) {
            if v.capacity() < cap {
                v.reserve_exact(cap - v.len());
            }
        }
        res(&mut self.body, particles);
        res(&mut self.member_idx, particles);
        res(&mut self.template, bodies);
        res(&mut self.material, bodies);
        res(&mut self.first_id, bodies);
        res(&mut self.member_start, bodies + 1);
        res(&mut self.mass, bodies);
        res(&mut self.inv_mass, bodies);
        res(&mut self.inv_inertia, bodies);
        res(&mut self.pos, bodies);
        res(&mut self.vel, bodies);
        res(&mut self.q, bodies);
        res(&mut self.l, bodies);
        res(&mut self.force, bodies);
        res(&mut self.torque, bodies);
        if self.member_start.is_empty() {
            self.member_start.push(0);
        }
    }

    /// After an outlet removal (whole bodies, see `World::queue_removal`): drop the bodies that
    /// have no member left, keeping the order of the others, renumber the members' tags and
    /// the member rows. `tmp` (capacity ≥ the bodies) holds the old → new body map.
    pub(crate) fn drop_bodies_without_members(&mut self, tmp: &mut Vec<u32>) {
        let nb = self.template.len();
        tmp.clear();
        tmp.resize(nb, NO_BODY);
        for &b in &self.body {
            if b != NO_BODY {
                tmp[b as usize] = 0;
            }
        }
        let mut next = 0u32;
        for m in tmp.iter_mut() {
            if *m == 0 {
                *m = next;
                next += 1;
            }
        }
        if next as usize == nb {
            return;
        }
        fn keep<T: Copy>(v: &mut Vec<T>, map: &[u32]) {
            let mut w = 0;
            for r in 0..v.len() {
                if map[r] != NO_BODY {
                    v[w] = v[r];
                    w += 1;
                }
            }
            v.truncate(w);
        }
        keep(&mut self.template, tmp);
        keep(&mut self.material, tmp);
        keep(&mut self.first_id, tmp);
        keep(&mut self.mass, tmp);
        keep(&mut self.inv_mass, tmp);
        keep(&mut self.inv_inertia, tmp);
        keep(&mut self.pos, tmp);
        keep(&mut self.vel, tmp);
        keep(&mut self.q, tmp);
        keep(&mut self.l, tmp);
        keep(&mut self.force, tmp);
        keep(&mut self.torque, tmp);
        for b in self.body.iter_mut() {
            if *b != NO_BODY {
                *b = tmp[*b as usize];
            }
        }
        self.member_start.truncate(1);
        let mut acc = 0u32;
        for &t in &self.template {
            acc += self.templates[t as usize].members.len() as u32;
            self.member_start.push(acc);
        }
    }

    /// Rebuild `member_idx` from the per-particle tags and ids (storage order changed).
    pub(crate) fn reindex(&mut self, id: &[u32]) {
        let total = *self.member_start.last().unwrap_or(&0) as usize;
        self.member_idx.clear();
        self.member_idx.resize(total, u32::MAX);
        for (p, &b) in self.body.iter().enumerate() {
            if b != NO_BODY {
                let b = b as usize;
                let k = (id[p] - self.first_id[b]) as usize;
                self.member_idx[self.member_start[b] as usize + k] = p as u32;
            }
        }
    }

    pub(crate) fn hash_into(&self, h: &mut Fnv1a) {
        if !self.on() {
            return;
        }
        h.u64(self.templates.len() as u64);
        for t in &self.templates {
            h.u64(t.members.len() as u64);
            for m in &t.members {
                h.v3(m.centre);
                h.f64(m.radius);
            }
            h.f64(t.volume);
            h.v3(t.inertia_per_density);
        }
        for &b in &self.body {
            h.u32(b);
        }
        h.u64(self.len() as u64);
        for b in 0..self.len() {
            h.u32(self.template[b]);
            h.u32(self.material[b]);
            h.u32(self.first_id[b]);
            h.f64(self.mass[b]);
            h.v3(self.inv_inertia[b]);
            h.v3(self.pos[b]);
            h.v3(self.vel[b]);
            let q = self.q[b];
            h.v3(V3::new(q.w, q.x, q.y));
            h.f64(q.z);
            h.v3(self.l[b]);
            h.v3(self.force[b]);
            h.v3(self.torque[b]);
        }
        h.u64(self.not_converged);
    }

    /// Check a deserialised clump state against `n` particles with ids `id` (storage order),
    /// `materials` materials and the particle capacity.
    pub(crate) fn validate(
        &self,
        id: &[u32],
        materials: u32,
        particles: usize,
        max_radius: f64,
    ) -> core::result::Result<(), &'static str> {
        if !self.on() {
            return if self.body.is_empty() && self.len() == 0 {
                Ok(())
            } else {
                Err("checkpoint clumps (state without templates)")
            };
        }
        let nb = self.len();
        if self.body.len() != id.len() {
            return Err("checkpoint clump tags (length differs from the particles)");
        }
        // The body capacity: up to the particle capacity per kind (clumps, superquadrics).
        if nb > self.capacity as usize
            || particles < id.len()
            || self.capacity as usize > 2 * particles
        {
            return Err("checkpoint clumps (over capacity)");
        }
        let lens = [
            self.material.len(),
            self.first_id.len(),
            self.mass.len(),
            self.inv_mass.len(),
            self.inv_inertia.len(),
            self.pos.len(),
            self.vel.len(),
            self.q.len(),
            self.l.len(),
            self.force.len(),
            self.torque.len(),
        ];
        if lens.iter().any(|&x| x != nb) || self.member_start.len() != nb + 1 {
            return Err("checkpoint clump arrays (lengths differ)");
        }
        if !(self.rot.tol > 0.0 && self.rot.tol.is_finite() && self.rot.max_iter > 0) {
            return Err("checkpoint clump rotation parameters");
        }
        for t in &self.templates {
            if t.members.is_empty()
                || !(t.volume > 0.0 && t.volume.is_finite())
                || t.members
                    .iter()
                    .any(|m| !(m.radius > 0.0 && m.radius <= max_radius && m.centre.is_finite()))
                || !(t.inertia_per_density.is_finite()
                    && t.inertia_per_density.x > 0.0
                    && t.inertia_per_density.y > 0.0
                    && t.inertia_per_density.z > 0.0)
            {
                return Err("checkpoint clump template");
            }
        }
        if self.member_start[0] != 0 {
            return Err("checkpoint clump member rows");
        }
        for b in 0..nb {
            let t = self.template[b] as usize;
            if t >= self.templates.len() || self.material[b] >= materials {
                return Err("checkpoint clump template or material index");
            }
            let nm = self.templates[t].members.len() as u32;
            if self.member_start[b + 1] != self.member_start[b].saturating_add(nm) {
                return Err("checkpoint clump member rows");
            }
            let ok = self.mass[b] > 0.0
                && self.mass[b].is_finite()
                && self.inv_mass[b] > 0.0
                && self.inv_mass[b].is_finite()
                && self.inv_inertia[b].is_finite()
                && self.pos[b].is_finite()
                && self.vel[b].is_finite()
                && self.q[b].is_finite()
                && (self.q[b].norm2() - 1.0).abs() < 1e-9
                && self.l[b].is_finite()
                && self.force[b].is_finite()
                && self.torque[b].is_finite();
            if !ok {
                return Err("checkpoint clump body state");
            }
        }
        // Every member present exactly once: count tags per body and check the id range.
        let mut count = alloc::vec![0u32; nb];
        for (p, &b) in self.body.iter().enumerate() {
            if b == NO_BODY {
                continue;
            }
            let b = b as usize;
            if b >= nb {
                return Err("checkpoint clump tag (body index)");
            }
            let nm = self.member_start[b + 1] - self.member_start[b];
            if id[p] < self.first_id[b] || id[p] - self.first_id[b] >= nm {
                return Err("checkpoint clump tag (member id)");
            }
            count[b] += 1;
        }
        for (b, &c) in count.iter().enumerate() {
            if c != self.member_start[b + 1] - self.member_start[b] {
                return Err("checkpoint clump members (missing or duplicated)");
            }
        }
        Ok(())
    }
}

impl World {
    /// Switch multisphere clumps on: register the templates (in their principal frames, as
    /// [`ClumpTemplate::new`] makes them) and reserve room for `max_bodies` clumps. Once per
    /// world, before any clump is added (spheres may be added before or after). Errors: no
    /// template, a member radius above the world's `max_radius`, `max_bodies` 0 or above the
    /// particle capacity, or clumps already on. With [`crate::ExitPolicy::Remove`] a body
    /// leaves whole when any member leaves the domain (each member is logged as a removed
    /// particle).
    pub fn enable_clumps(&mut self, templates: &[ClumpTemplate], max_bodies: u32) -> Result<()> {
        if self.clumps.on() {
            return Err(Error::Unsupported {
                what: "enabling clumps twice, or after enable_superquadrics (register the \
                       clump templates once, before the superquadric shapes)",
            });
        }
        if templates.is_empty() {
            return Err(Error::InvalidParameter {
                what: "number of clump templates",
                value: 0.0,
                valid: ">= 1",
            });
        }
        if max_bodies == 0 || max_bodies > self.cfg.capacity.particles {
            return Err(Error::InvalidParameter {
                what: "clump capacity (max_bodies)",
                value: max_bodies as f64,
                valid: "1 ..= the particle capacity",
            });
        }
        for t in templates {
            for m in &t.members {
                if !(m.radius > 0.0 && m.radius <= self.cfg.max_radius) {
                    return Err(Error::InvalidParameter {
                        what: "clump member radius (must be > 0 and <= the world's max_radius)",
                        value: m.radius,
                        valid: "0 < r <= max_radius set at creation",
                    });
                }
                if !m.centre.is_finite() {
                    return Err(Error::NonFinite {
                        field: "clump member centre",
                        id: None,
                    });
                }
            }
            if t.members.is_empty() || !(t.volume > 0.0 && t.volume.is_finite()) {
                return Err(Error::InvalidParameter {
                    what: "clump template volume",
                    value: t.volume,
                    valid: "> 0 (a template from ClumpTemplate::new)",
                });
            }
        }
        let mut c = Clumps {
            templates: templates.to_vec(),
            capacity: max_bodies,
            rot: RotParams::default(),
            ..Default::default()
        };
        c.reserve(self.cfg.capacity.particles as usize, max_bodies as usize);
        c.body.resize(self.len(), NO_BODY);
        self.clumps = c;
        Ok(())
    }

    /// Add a clump: its members become particles with consecutive ids. Returns the body index
    /// (bodies are numbered in insertion order and never reordered). All or nothing: every
    /// member is checked (domain, radius, material, capacity) before anything is added.
    pub fn add_clump(&mut self, s: ClumpSpec) -> Result<u32> {
        if !self.clumps.on() {
            return Err(Error::Unsupported {
                what: "add_clump before enable_clumps (register the templates first)",
            });
        }
        let nb = self.clumps.len();
        if nb >= self.clumps.capacity as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Bodies,
                capacity: self.clumps.capacity as u64,
                needed: nb as u64 + 1,
            });
        }
        let ti = s.template as usize;
        if ti >= self.clumps.templates.len() {
            return Err(Error::InvalidParameter {
                what: "clump template index",
                value: s.template as f64,
                valid: "< number of templates given to enable_clumps",
            });
        }
        let id0 = self.next_id;
        for (field, v) in [
            ("clump position", s.position),
            ("clump velocity", s.velocity),
            ("clump angular velocity", s.omega),
        ] {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    field,
                    id: Some(id0),
                });
            }
        }
        let q = s.orientation.normalized().ok_or(Error::NonFinite {
            field: "clump orientation (zero or non-finite quaternion)",
            id: Some(id0),
        })?;
        let dens = self.materials.get(s.material)?.density;
        let (members, nm) = {
            let t = &self.clumps.templates[ti];
            (t.members.len(), t.members.len() as u64)
        };
        if self.len() + members > self.cfg.capacity.particles as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: self.cfg.capacity.particles as u64,
                needed: (self.len() + members) as u64,
            });
        }
        if id0 as u64 + nm >= u32::MAX as u64 {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: u32::MAX as u64,
                needed: id0 as u64 + nm,
            });
        }
        let t = &self.clumps.templates[ti];
        let mass = t.mass(dens);
        let inertia = t.principal_inertia(dens);
        let inv_i = V3::new(1.0 / inertia.x, 1.0 / inertia.y, 1.0 / inertia.z);
        let l = rigid::angular_momentum(q, s.omega, inertia);
        let om = rigid::angular_velocity(q, l, inv_i);
        let spec = |k: usize| -> ParticleSpec {
            let m = &t.members[k];
            let r = q.rotate(m.centre);
            ParticleSpec {
                position: s.position + r,
                velocity: s.velocity + om.cross(r),
                omega: om,
                radius: m.radius,
                material: s.material,
            }
        };
        for k in 0..members {
            self.check_particle(&spec(k), id0 + k as u32)?;
        }
        let specs: Vec<ParticleSpec> = (0..members).map(spec).collect();
        let b = nb as u32;
        let g = self.cfg.gravity;
        for p in specs {
            self.add_particle(p)?;
            let i = self.len() - 1;
            self.clumps.body[i] = b;
            self.mass[i] = mass;
            self.force[i] = g * mass;
        }
        let c = &mut self.clumps;
        c.template.push(s.template);
        c.material.push(s.material);
        c.first_id.push(id0);
        let last = *c.member_start.last().unwrap_or(&0);
        c.member_start.push(last + members as u32);
        c.mass.push(mass);
        c.inv_mass.push(1.0 / mass);
        c.inv_inertia.push(inv_i);
        c.pos.push(s.position);
        c.vel.push(s.velocity);
        c.q.push(q);
        c.l.push(l);
        c.force.push(g * mass);
        c.torque.push(V3::ZERO);
        let id = &self.id;
        self.clumps.reindex(id);
        if self.sqs.on() && s.template >= self.sqs.template0 {
            // A superquadric body (core/src/world_sq.rs): the templates from `template0` on
            // are the shapes, each with one member.
            let i = self.len() - 1;
            self.sqs.shape_of[i] = s.template - self.sqs.template0;
        }
        Ok(b)
    }

    /// Number of clumps.
    pub fn clump_count(&self) -> usize {
        self.clumps.len()
    }
    /// The registered templates (empty when clumps are off).
    pub fn clump_templates(&self) -> &[ClumpTemplate] {
        &self.clumps.templates
    }
    /// Template index of each clump.
    pub fn clump_template_of(&self) -> &[u32] {
        &self.clumps.template
    }
    /// Centre of mass of each clump.
    pub fn clump_positions(&self) -> &[V3] {
        &self.clumps.pos
    }
    pub fn clump_velocities(&self) -> &[V3] {
        &self.clumps.vel
    }
    /// Orientation (body → world) of each clump.
    pub fn clump_orientations(&self) -> &[Quat] {
        &self.clumps.q
    }
    /// World angular momentum of each clump.
    pub fn clump_angular_momenta(&self) -> &[V3] {
        &self.clumps.l
    }
    pub fn clump_masses(&self) -> &[f64] {
        &self.clumps.mass
    }
    /// Force and torque (about the centre of mass) on each clump at the last evaluation.
    pub fn clump_forces(&self) -> (&[V3], &[V3]) {
        (&self.clumps.force, &self.clumps.torque)
    }
    /// World angular velocity of clump `b`.
    pub fn clump_omega(&self, b: usize) -> V3 {
        let c = &self.clumps;
        rigid::angular_velocity(c.q[b], c.l[b], c.inv_inertia[b])
    }
    /// Body of each particle (storage order; [`NO_BODY`] for a plain sphere). Empty when
    /// clumps are off.
    pub fn particle_bodies(&self) -> &[u32] {
        &self.clumps.body
    }
    /// Rotation steps whose Newton solve reached the iteration cap (the step still used the
    /// last iterate, a unit quaternion).
    pub fn clump_rotation_not_converged(&self) -> u64 {
        self.clumps.not_converged
    }
    /// Set the Newton tolerance and iteration cap of the rotation step.
    pub fn set_clump_rotation_params(&mut self, p: RotParams) -> Result<()> {
        crate::error::positive("rotation tolerance", p.tol)?;
        if p.max_iter == 0 {
            return Err(Error::InvalidParameter {
                what: "rotation iteration cap",
                value: 0.0,
                valid: ">= 1",
            });
        }
        self.clumps.rot = p;
        Ok(())
    }

    /// Set the velocity and world angular velocity of clump `b` (members follow at once).
    pub fn set_clump_velocity(&mut self, b: usize, v: V3, w: V3) -> Result<()> {
        if b >= self.clumps.len() {
            return Err(Error::InvalidParameter {
                what: "clump index",
                value: b as f64,
                valid: "< number of clumps",
            });
        }
        if !v.is_finite() || !w.is_finite() {
            return Err(Error::NonFinite {
                field: "clump velocity",
                id: Some(self.clumps.first_id[b]),
            });
        }
        let c = &mut self.clumps;
        let inertia = V3::new(
            1.0 / c.inv_inertia[b].x,
            1.0 / c.inv_inertia[b].y,
            1.0 / c.inv_inertia[b].z,
        );
        c.vel[b] = v;
        c.l[b] = rigid::angular_momentum(c.q[b], w, inertia);
        self.clump_set_members(b);
        Ok(())
    }

    /// Kinetic energy of the clumps (translation, rotation) and their gravitational energy.
    pub(crate) fn clump_energy(&self) -> (f64, f64, f64) {
        let c = &self.clumps;
        let g = self.cfg.gravity;
        let (mut kt, mut kr, mut pg) = (0.0, 0.0, 0.0);
        for b in 0..c.len() {
            kt += 0.5 * c.mass[b] * c.vel[b].norm2();
            kr += rigid::rotational_energy(c.q[b], c.l[b], c.inv_inertia[b]);
            pg -= c.mass[b] * g.dot(c.pos[b]);
        }
        (kt, kr, pg)
    }

    /// Set the members of body `b` from its state: positions, velocities, spins.
    fn clump_set_members(&mut self, b: usize) {
        let c = &self.clumps;
        let t = &c.templates[c.template[b] as usize];
        let (xb, vb, q) = (c.pos[b], c.vel[b], c.q[b]);
        let om = rigid::angular_velocity(q, c.l[b], c.inv_inertia[b]);
        let m0 = c.member_start[b] as usize;
        for (k, m) in t.members.iter().enumerate() {
            let i = c.member_idx[m0 + k] as usize;
            let r = q.rotate(m.centre);
            self.pos[i] = xb + r;
            self.vel[i] = vb + om.cross(r);
            self.omega[i] = om;
        }
    }

    /// Stage 1 for the bodies: half kick (`v += F h/m`, `L += τ h`), drift (`x += v dt`, free
    /// rotation for dt), then the members from the body. Body order; sequential.
    pub(crate) fn clump_drift(&mut self, h: f64, dt: f64) {
        let c = &mut self.clumps;
        for b in 0..c.len() {
            let v = c.vel[b] + c.force[b] * (h * c.inv_mass[b]);
            let l = c.l[b] + c.torque[b] * h;
            let x = c.pos[b] + v * dt;
            let (q, st) = rigid::rotate_free(c.q[b], l, c.inv_inertia[b], dt, &c.rot);
            if !st.converged {
                c.not_converged += 1;
            }
            c.vel[b] = v;
            c.l[b] = l;
            c.pos[b] = x;
            c.q[b] = q;
        }
        for b in 0..self.clumps.len() {
            self.clump_set_members(b);
        }
    }

    /// After the force gather: reduce the member forces onto each body (body order, members in
    /// template order) and, with `kick = Some(h)`, apply the second half kick; then set the
    /// members' velocities and spins from the body (overwriting the sphere kick the gather gave
    /// them).
    pub(crate) fn clump_gather(&mut self, kick: Option<f64>) {
        let g = self.cfg.gravity;
        let c = &mut self.clumps;
        for b in 0..c.len() {
            let m = c.mass[b];
            let gm = g * m;
            let xb = c.pos[b];
            let mut f = gm;
            let mut t = V3::ZERO;
            let m0 = c.member_start[b] as usize;
            let m1 = c.member_start[b + 1] as usize;
            for &i in &c.member_idx[m0..m1] {
                let i = i as usize;
                let fk = self.force[i] - g * self.mass[i];
                f += fk;
                t += (self.pos[i] - xb).cross(fk) + self.torque[i];
            }
            c.force[b] = f;
            c.torque[b] = t;
            if let Some(h) = kick {
                c.vel[b] += f * (h * c.inv_mass[b]);
                c.l[b] += t * h;
            }
        }
        for b in 0..self.clumps.len() {
            self.clump_set_members(b);
        }
    }
}
