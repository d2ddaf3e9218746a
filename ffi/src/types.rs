//! Plain C structs and enums of the ABI, and their conversion to and from the core's types.
//!
//! Enum-valued *input* fields are `uint32_t` (an out-of-range value from C is an
//! `TSUBU_RESULT_INVALID_ARGUMENT`, never undefined behaviour); the enums give the values.
//! Boolean input fields are `uint32_t` holding 0 or 1 (anything else is invalid).
#![allow(non_camel_case_types)]

use crate::util::{fin, fin3, invalid, Fail, R};
use tsubu_core::{
    Capacity, Cohesion, ContactModel, Damping, Energy, ExitPolicy, HookeStiffness, Material,
    NormalModel, PairProps, ParticleSpec, Rolling, Tangential, TimestepCheck, Wall, WallMotion,
    WallShape, WorldConfig, V3,
};

/// A 3-vector of doubles. Same layout as three consecutive doubles, so an array of `n`
/// `tsubu_vec3` is an array of `3 n` doubles `x0, y0, z0, x1, ...`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct tsubu_vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<V3> for tsubu_vec3 {
    fn from(v: V3) -> Self {
        tsubu_vec3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<tsubu_vec3> for V3 {
    fn from(v: tsubu_vec3) -> Self {
        V3::new(v.x, v.y, v.z)
    }
}

// The views hand out the core's `V3` storage as `tsubu_vec3`: the layouts must agree.
const _: () = assert!(core::mem::size_of::<tsubu_vec3>() == core::mem::size_of::<V3>());
const _: () = assert!(core::mem::align_of::<tsubu_vec3>() == core::mem::align_of::<V3>());
const _: () = assert!(core::mem::size_of::<V3>() == 3 * core::mem::size_of::<f64>());

/// What happens to a particle whose centre leaves the domain box (`tsubu_world_config.on_exit`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_exit_policy {
    /// The step fails with `TSUBU_RESULT_OUT_OF_DOMAIN` naming the particle (default).
    Error = 0,
    /// The particle is removed (an outlet); its id becomes stale (`TSUBU_RESULT_BAD_ID`).
    Remove = 1,
}

/// Normal elastic law (`tsubu_contact_model.normal`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_normal_model {
    /// Hertz: `F = (4/3) E* sqrt(R*) delta^(3/2)` (default).
    Hertz = 0,
    /// Linear spring `F = k_n delta`, `k_n` set by `hooke_stiffness` and `hooke_value`.
    Hooke = 1,
}

/// How the Hooke stiffness is set (`tsubu_contact_model.hooke_stiffness`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_hooke_stiffness {
    /// `hooke_value` is k_n in N/m, the same for every pair.
    Given = 0,
    /// `hooke_value` is a characteristic impact velocity V in m/s; k_n per pair gives the
    /// same peak overlap as Hertz at V (default, V = 1 m/s).
    FromVelocity = 1,
}

/// Normal damping from the restitution coefficient (`tsubu_contact_model.damping`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_damping {
    /// The normal force may become tensile at the end of a contact; rebound = e (default).
    Unclipped = 0,
    /// No tension: `F_n = max(F_n, 0)`.
    Clipped = 1,
}

/// Tangential law (`tsubu_contact_model.tangential`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_tangential {
    /// Frictionless.
    None = 0,
    /// Spring on the accumulated shear displacement with a Coulomb cap (default).
    History = 1,
}

/// Rolling resistance (`tsubu_contact_model.rolling`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_rolling {
    /// No rolling resistance (default).
    None = 0,
    /// Constant directional torque `-mu_r R* F_n w_rel/|w_rel|`.
    ConstantTorque = 1,
    /// Elastic-plastic spring-dashpot (Ai et al. 2011, model C); needs tangential history.
    ElasticPlastic = 2,
}

/// Cohesion (`tsubu_contact_model.cohesion`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_cohesion {
    /// No cohesion (default).
    None = 0,
    /// Simplified JKR: attractive `k_c A`, A the overlap-circle area.
    Sjkr = 1,
}

/// Shape of a wall (`tsubu_wall.shape`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum tsubu_wall_shape {
    /// Infinite plane through `point`; particles live on the side `normal` points to.
    Plane = 0,
    /// Two-sided rectangle: centre `point`, `normal`, in-plane axis `u`, half lengths `half_u`
    /// along u and `half_v` along normal x u.
    Rect = 1,
    /// Two-sided disk: centre `point`, `normal`, `radius`.
    Disk = 2,
    /// Finite open cylinder (two-sided shell, no caps): base centre `point`, axis `normal`,
    /// `radius`, `length`.
    Cylinder = 3,
}

/// Fixed capacities, chosen at creation; exceeding one is `TSUBU_RESULT_CAPACITY`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_capacity {
    /// Particles held at once (1 ..= 2^31 - 1).
    pub particles: u32,
    /// Particle-particle entries of the Verlet list (pairs within r_i + r_j + skin; at most
    /// 2^31 - 2).
    pub pairs: u32,
    /// Particle-wall entries of the Verlet list.
    pub wall_contacts: u32,
    pub walls: u32,
    /// Materials (1 ..= 256).
    pub materials: u32,
    /// Cells of the neighbour grid (the domain divided by 2 max_radius + skin).
    pub cells: u32,
    /// Removed particles remembered individually (the removal count is always exact).
    pub removal_log: u32,
}

/// The contact law of a world (one per world).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_contact_model {
    /// One of `tsubu_normal_model`.
    pub normal: u32,
    /// One of `tsubu_hooke_stiffness` (used when `normal` is Hooke).
    pub hooke_stiffness: u32,
    /// k_n (N/m) or V (m/s), see `hooke_stiffness`; must be finite even when unused.
    pub hooke_value: f64,
    /// One of `tsubu_damping`.
    pub damping: u32,
    /// One of `tsubu_tangential`.
    pub tangential: u32,
    /// One of `tsubu_rolling`.
    pub rolling: u32,
    /// One of `tsubu_cohesion`.
    pub cohesion: u32,
}

/// Properties of a pair of materials (never mixed from per-material values).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_pair_props {
    /// Coefficient of restitution e in [0, 1].
    pub restitution: f64,
    /// Sliding friction mu >= 0.
    pub friction: f64,
    /// Rolling friction mu_r >= 0.
    pub rolling_friction: f64,
    /// Rolling damping ratio eta_r in [0, 1] (elastic-plastic rolling only).
    pub rolling_damping: f64,
    /// Cohesion energy density k_c >= 0 in J/m^3 (simplified JKR).
    pub cohesion: f64,
}

/// The time-step guard.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_timestep_check {
    /// Largest allowed dt as a fraction of the Rayleigh step (default 0.25).
    pub rayleigh_fraction: f64,
    /// Largest allowed dt as a fraction of the collision time (default 0.05).
    pub collision_fraction: f64,
    /// Impact velocity of the collision time, m/s (default 1).
    pub characteristic_velocity: f64,
    /// 1 skips the check on purpose, 0 keeps it (default 0).
    pub allow_unstable: u32,
    /// Largest overlap allowed in any contact as a fraction of the smaller radius (default
    /// 0.5); a step ending with a larger one fails with `TSUBU_RESULT_EXCESSIVE_OVERLAP`.
    pub max_overlap_fraction: f64,
}

/// Everything fixed when a world is created. Fill it with `tsubu_world_config_init`, then
/// change what differs.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_world_config {
    /// Time step, s (> 0).
    pub dt: f64,
    /// Gravity, m/s^2 (default (0, 0, -9.81)).
    pub gravity: tsubu_vec3,
    /// Domain box: particle centres must stay inside (lo < hi on every axis).
    pub domain_lo: tsubu_vec3,
    pub domain_hi: tsubu_vec3,
    /// One of `tsubu_exit_policy` (default error).
    pub on_exit: u32,
    /// Verlet skin, m (> 0; default max_radius / 2).
    pub skin: f64,
    /// Largest particle radius the world will hold, m (> 0).
    pub max_radius: f64,
    pub capacity: tsubu_capacity,
    pub contact: tsubu_contact_model,
    /// Pair properties of material pairs not set with `tsubu_world_set_pair`.
    pub default_pair: tsubu_pair_props,
    pub timestep: tsubu_timestep_check,
}

/// An elastic material.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_material {
    /// Young's modulus E, Pa (> 0; ignored when rigid, but must be finite).
    pub youngs_modulus: f64,
    /// Poisson ratio, -1 < nu < 0.5.
    pub poisson_ratio: f64,
    /// Density, kg/m^3 (> 0; ignored when rigid, but must be finite).
    pub density: f64,
    /// 1: a rigid wall material (zero compliance; particles cannot be of it). 0: elastic.
    pub rigid: u32,
}

/// A wall. Fill it with `tsubu_wall_plane`, `tsubu_wall_rect`, `tsubu_wall_disk` or
/// `tsubu_wall_cylinder`, then set a motion if the wall moves.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_wall {
    /// One of `tsubu_wall_shape`.
    pub shape: u32,
    /// Material index (usually a rigid material).
    pub material: u32,
    /// Plane: a point on it. Rectangle, disk: the centre. Cylinder: the centre of the base.
    pub point: tsubu_vec3,
    /// Plane, rectangle, disk: the normal. Cylinder: the axis. Need not be unit length.
    pub normal: tsubu_vec3,
    /// Rectangle: the in-plane axis of `half_u` (made perpendicular to the normal).
    pub u: tsubu_vec3,
    /// Rectangle: half lengths along u and along normal x u (> 0).
    pub half_u: f64,
    pub half_v: f64,
    /// Disk, cylinder: radius (> 0).
    pub radius: f64,
    /// Cylinder: length along the axis (> 0).
    pub length: f64,
    /// Prescribed translation: constant velocity (m/s) from `motion_start` to `motion_end`
    /// (s; `motion_end` may be +INFINITY, the default).
    pub velocity: tsubu_vec3,
    pub motion_start: f64,
    pub motion_end: f64,
}

/// A new particle.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct tsubu_particle {
    /// Centre, m (inside the domain).
    pub position: tsubu_vec3,
    /// Velocity, m/s.
    pub velocity: tsubu_vec3,
    /// Angular velocity, rad/s.
    pub omega: tsubu_vec3,
    /// Radius, m (0 < radius <= max_radius).
    pub radius: f64,
    /// Material index (an elastic material).
    pub material: u32,
}

/// The state of one particle, copied out.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct tsubu_particle_state {
    /// Stable id.
    pub id: u32,
    /// Material index.
    pub material: u32,
    /// Storage index at the time of the call (changes at neighbour-list rebuilds).
    pub index: u64,
    pub radius: f64,
    pub mass: f64,
    pub position: tsubu_vec3,
    pub velocity: tsubu_vec3,
    pub omega: tsubu_vec3,
    /// Total force at the last evaluation (contacts + gravity + external), N.
    pub force: tsubu_vec3,
    /// Total torque at the last evaluation, N m.
    pub torque: tsubu_vec3,
}

/// Energies of the system, J.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct tsubu_energy {
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    /// -sum m g.x (zero reference at the origin).
    pub potential_gravity: f64,
    /// Elastic energy stored in contact springs.
    pub elastic: f64,
}

impl From<Energy> for tsubu_energy {
    fn from(e: Energy) -> Self {
        tsubu_energy {
            kinetic_translational: e.kinetic_translational,
            kinetic_rotational: e.kinetic_rotational,
            potential_gravity: e.potential_gravity,
            elastic: e.elastic,
        }
    }
}

/// A read-only view of per-particle (or per-wall) vectors owned by the world: `len` vectors
/// at `ptr` (3 len doubles), in storage order. `ptr` is NULL when `len` is 0. Valid until the
/// next mutating call on the world (any call taking a non-const `tsubu_world *`, even one that
/// fails) or `tsubu_world_free`; never write through it.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct tsubu_vec3_view {
    pub ptr: *const tsubu_vec3,
    pub len: usize,
}

/// A read-only view of per-particle doubles (same lifetime rules as `tsubu_vec3_view`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct tsubu_f64_view {
    pub ptr: *const f64,
    pub len: usize,
}

/// A read-only view of per-particle `uint32_t` values (same lifetime rules as
/// `tsubu_vec3_view`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct tsubu_u32_view {
    pub ptr: *const u32,
    pub len: usize,
}

// ---------------------------------------------------------------------------------------------
// Conversions (C -> core validate every enum value and every double)
// ---------------------------------------------------------------------------------------------

fn flag(what: &str, v: u32) -> R<bool> {
    match v {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(invalid(format!("{what} = {v} (valid: 0 or 1)"))),
    }
}

fn enum_value(what: &str, v: u32, names: &[&str]) -> R<u32> {
    if (v as usize) < names.len() {
        Ok(v)
    } else {
        Err(invalid(format!(
            "{what} = {v} (valid: {})",
            names
                .iter()
                .enumerate()
                .map(|(i, n)| format!("{i} = {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        )))
    }
}

impl tsubu_capacity {
    pub(crate) fn from_core(c: Capacity) -> Self {
        tsubu_capacity {
            particles: c.particles,
            pairs: c.pairs,
            wall_contacts: c.wall_contacts,
            walls: c.walls,
            materials: c.materials,
            cells: c.cells,
            removal_log: c.removal_log,
        }
    }
    pub(crate) fn to_core(self) -> Capacity {
        Capacity {
            particles: self.particles,
            pairs: self.pairs,
            wall_contacts: self.wall_contacts,
            walls: self.walls,
            materials: self.materials,
            cells: self.cells,
            removal_log: self.removal_log,
        }
    }
}

impl tsubu_contact_model {
    pub(crate) fn from_core(m: ContactModel) -> Self {
        let (normal, hooke_stiffness, hooke_value) = match m.normal {
            NormalModel::Hertz => (
                tsubu_normal_model::Hertz,
                tsubu_hooke_stiffness::FromVelocity,
                1.0,
            ),
            NormalModel::Hooke {
                stiffness: HookeStiffness::Given(k),
            } => (tsubu_normal_model::Hooke, tsubu_hooke_stiffness::Given, k),
            NormalModel::Hooke {
                stiffness: HookeStiffness::FromVelocity(v),
            } => (
                tsubu_normal_model::Hooke,
                tsubu_hooke_stiffness::FromVelocity,
                v,
            ),
        };
        tsubu_contact_model {
            normal: normal as u32,
            hooke_stiffness: hooke_stiffness as u32,
            hooke_value,
            damping: match m.damping {
                Damping::Unclipped => tsubu_damping::Unclipped,
                Damping::Clipped => tsubu_damping::Clipped,
            } as u32,
            tangential: match m.tangential {
                Tangential::None => tsubu_tangential::None,
                Tangential::History => tsubu_tangential::History,
            } as u32,
            rolling: match m.rolling {
                Rolling::None => tsubu_rolling::None,
                Rolling::ConstantTorque => tsubu_rolling::ConstantTorque,
                Rolling::ElasticPlastic => tsubu_rolling::ElasticPlastic,
            } as u32,
            cohesion: match m.cohesion {
                Cohesion::None => tsubu_cohesion::None,
                Cohesion::Sjkr => tsubu_cohesion::Sjkr,
            } as u32,
        }
    }

    pub(crate) fn to_core(self) -> R<ContactModel> {
        let hv = fin("config.contact.hooke_value", self.hooke_value)?;
        // Checked even when the normal law is Hertz, so a garbage value is never silently kept.
        let stiffness = match enum_value(
            "config.contact.hooke_stiffness",
            self.hooke_stiffness,
            &["given", "from_velocity"],
        )? {
            0 => HookeStiffness::Given(hv),
            _ => HookeStiffness::FromVelocity(hv),
        };
        let normal = match enum_value("config.contact.normal", self.normal, &["hertz", "hooke"])? {
            0 => NormalModel::Hertz,
            _ => NormalModel::Hooke { stiffness },
        };
        let damping = match enum_value(
            "config.contact.damping",
            self.damping,
            &["unclipped", "clipped"],
        )? {
            0 => Damping::Unclipped,
            _ => Damping::Clipped,
        };
        let tangential = match enum_value(
            "config.contact.tangential",
            self.tangential,
            &["none", "history"],
        )? {
            0 => Tangential::None,
            _ => Tangential::History,
        };
        let rolling = match enum_value(
            "config.contact.rolling",
            self.rolling,
            &["none", "constant_torque", "elastic_plastic"],
        )? {
            0 => Rolling::None,
            1 => Rolling::ConstantTorque,
            _ => Rolling::ElasticPlastic,
        };
        let cohesion =
            match enum_value("config.contact.cohesion", self.cohesion, &["none", "sjkr"])? {
                0 => Cohesion::None,
                _ => Cohesion::Sjkr,
            };
        Ok(ContactModel {
            normal,
            damping,
            tangential,
            rolling,
            cohesion,
        })
    }
}

impl tsubu_pair_props {
    pub(crate) fn from_core(p: PairProps) -> Self {
        tsubu_pair_props {
            restitution: p.restitution,
            friction: p.friction,
            rolling_friction: p.rolling_friction,
            rolling_damping: p.rolling_damping,
            cohesion: p.cohesion,
        }
    }
    pub(crate) fn to_core(self, what: &str) -> R<PairProps> {
        Ok(PairProps {
            restitution: fin(&format!("{what}.restitution"), self.restitution)?,
            friction: fin(&format!("{what}.friction"), self.friction)?,
            rolling_friction: fin(&format!("{what}.rolling_friction"), self.rolling_friction)?,
            rolling_damping: fin(&format!("{what}.rolling_damping"), self.rolling_damping)?,
            cohesion: fin(&format!("{what}.cohesion"), self.cohesion)?,
        })
    }
}

impl tsubu_world_config {
    pub(crate) fn from_core(c: &WorldConfig) -> Self {
        tsubu_world_config {
            dt: c.dt,
            gravity: c.gravity.into(),
            domain_lo: c.domain_lo.into(),
            domain_hi: c.domain_hi.into(),
            on_exit: match c.on_exit {
                ExitPolicy::Error => tsubu_exit_policy::Error,
                ExitPolicy::Remove => tsubu_exit_policy::Remove,
            } as u32,
            skin: c.skin,
            max_radius: c.max_radius,
            capacity: tsubu_capacity::from_core(c.capacity),
            contact: tsubu_contact_model::from_core(c.contact),
            default_pair: tsubu_pair_props::from_core(c.default_pair),
            timestep: tsubu_timestep_check {
                rayleigh_fraction: c.timestep.rayleigh_fraction,
                collision_fraction: c.timestep.collision_fraction,
                characteristic_velocity: c.timestep.characteristic_velocity,
                allow_unstable: c.timestep.allow_unstable as u32,
                max_overlap_fraction: c.timestep.max_overlap_fraction,
            },
        }
    }

    /// Validate enum values and finiteness; the core validates ranges in `World::new`.
    pub(crate) fn to_core(self) -> R<WorldConfig> {
        let on_exit = match enum_value("config.on_exit", self.on_exit, &["error", "remove"])? {
            0 => ExitPolicy::Error,
            _ => ExitPolicy::Remove,
        };
        let t = &self.timestep;
        Ok(WorldConfig {
            dt: fin("config.dt", self.dt)?,
            gravity: fin3("config.gravity", self.gravity)?,
            domain_lo: fin3("config.domain_lo", self.domain_lo)?,
            domain_hi: fin3("config.domain_hi", self.domain_hi)?,
            on_exit,
            skin: fin("config.skin", self.skin)?,
            max_radius: fin("config.max_radius", self.max_radius)?,
            capacity: self.capacity.to_core(),
            contact: self.contact.to_core()?,
            default_pair: self.default_pair.to_core("config.default_pair")?,
            timestep: TimestepCheck {
                rayleigh_fraction: fin("config.timestep.rayleigh_fraction", t.rayleigh_fraction)?,
                collision_fraction: fin(
                    "config.timestep.collision_fraction",
                    t.collision_fraction,
                )?,
                characteristic_velocity: fin(
                    "config.timestep.characteristic_velocity",
                    t.characteristic_velocity,
                )?,
                allow_unstable: flag("config.timestep.allow_unstable", t.allow_unstable)?,
                max_overlap_fraction: fin(
                    "config.timestep.max_overlap_fraction",
                    t.max_overlap_fraction,
                )?,
            },
        })
    }
}

impl tsubu_material {
    pub(crate) fn to_core(self) -> R<Material> {
        let e = fin("material.youngs_modulus", self.youngs_modulus)?;
        let nu = fin("material.poisson_ratio", self.poisson_ratio)?;
        let rho = fin("material.density", self.density)?;
        Ok(if flag("material.rigid", self.rigid)? {
            Material {
                poisson_ratio: nu,
                ..Material::rigid()
            }
        } else {
            Material::new(e, nu, rho)
        })
    }
}

impl tsubu_wall {
    /// A wall of the given shape with every other field zero and the default motion.
    pub(crate) fn blank(shape: tsubu_wall_shape, material: u32) -> Self {
        let m = WallMotion::default();
        tsubu_wall {
            shape: shape as u32,
            material,
            point: tsubu_vec3::default(),
            normal: tsubu_vec3::default(),
            u: tsubu_vec3::default(),
            half_u: 0.0,
            half_v: 0.0,
            radius: 0.0,
            length: 0.0,
            velocity: m.velocity.into(),
            motion_start: m.start,
            motion_end: m.end,
        }
    }

    pub(crate) fn to_core(self) -> R<Wall> {
        let point = fin3("wall.point", self.point)?;
        let normal = fin3("wall.normal", self.normal)?;
        let u = fin3("wall.u", self.u)?;
        let half_u = fin("wall.half_u", self.half_u)?;
        let half_v = fin("wall.half_v", self.half_v)?;
        let radius = fin("wall.radius", self.radius)?;
        let length = fin("wall.length", self.length)?;
        let velocity = fin3("wall.velocity", self.velocity)?;
        let start = fin("wall.motion_start", self.motion_start)?;
        if self.motion_end.is_nan() || self.motion_end == f64::NEG_INFINITY {
            return Err(Fail::non_finite(format!(
                "non-finite wall.motion_end: {} (valid: finite or +INFINITY)",
                self.motion_end
            )));
        }
        let shape = match enum_value(
            "wall.shape",
            self.shape,
            &["plane", "rect", "disk", "cylinder"],
        )? {
            0 => WallShape::Plane { point, normal },
            1 => WallShape::Rect {
                center: point,
                normal,
                u,
                half_u,
                half_v,
            },
            2 => WallShape::Disk {
                center: point,
                normal,
                radius,
            },
            _ => WallShape::Cylinder {
                base: point,
                axis: normal,
                radius,
                length,
            },
        };
        Ok(Wall {
            shape,
            material: self.material,
            motion: WallMotion {
                velocity,
                start,
                end: self.motion_end,
            },
        })
    }
}

impl tsubu_particle {
    pub(crate) fn to_core(self) -> ParticleSpec {
        ParticleSpec {
            position: self.position.into(),
            velocity: self.velocity.into(),
            omega: self.omega.into(),
            radius: self.radius,
            material: self.material,
        }
    }
}
