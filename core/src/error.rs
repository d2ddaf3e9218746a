//! Error values of the engine. Every fallible call returns [`Result`]; nothing in the core panics
//! on bad input. Each variant says what was wrong, where, and what would be valid.

use core::fmt;

/// Which kind of fixed capacity was exceeded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum CapacityKind {
    Particles,
    /// Neighbour pairs (particle-particle entries of the Verlet list, within cutoff + skin).
    Pairs,
    /// Particle-wall entries of the Verlet list.
    WallContacts,
    Walls,
    Materials,
    /// Cells of the neighbour-search grid.
    Cells,
    /// Rigid bodies (clumps).
    Bodies,
}

impl CapacityKind {
    pub fn name(self) -> &'static str {
        match self {
            CapacityKind::Particles => "particles",
            CapacityKind::Pairs => "neighbour pairs",
            CapacityKind::WallContacts => "particle-wall contacts",
            CapacityKind::Walls => "walls",
            CapacityKind::Materials => "materials",
            CapacityKind::Cells => "grid cells",
            CapacityKind::Bodies => "rigid bodies (clumps)",
        }
    }
}

/// Everything that can go wrong in the core.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// A parameter is outside its valid range (e.g. negative radius, zero density).
    InvalidParameter {
        /// Which parameter, e.g. `"particle radius"`.
        what: &'static str,
        /// The offending value.
        value: f64,
        /// What would be valid, e.g. `"> 0"`.
        valid: &'static str,
    },
    /// A particle property is outside its valid range (e.g. a negative radius).
    InvalidParticle {
        /// The particle's id (the id it would get when it is being added).
        id: u32,
        /// Which property, e.g. `"radius"`.
        what: &'static str,
        value: f64,
        valid: &'static str,
    },
    /// A non-finite number (NaN or infinity) in input or in the state.
    NonFinite {
        /// Which field, e.g. `"position"`.
        field: &'static str,
        /// The particle id, when a particle is concerned.
        id: Option<u32>,
    },
    /// A fixed capacity chosen at creation would be exceeded.
    Capacity {
        kind: CapacityKind,
        capacity: u64,
        /// How many were needed (when known).
        needed: u64,
    },
    /// The time step exceeds the allowed fraction of the critical steps.
    UnstableTimestep {
        dt: f64,
        /// Rayleigh critical step of the smallest/softest particle.
        rayleigh: f64,
        /// Collision-time based critical step (Hertz or Hooke) at the characteristic velocity.
        collision: f64,
        /// Allowed fraction of `rayleigh`.
        rayleigh_fraction: f64,
        /// Allowed fraction of `collision`.
        collision_fraction: f64,
    },
    /// A particle left the simulation domain (and the domain's exit policy is `Error`).
    OutOfDomain {
        id: u32,
        position: [f64; 3],
        lo: [f64; 3],
        hi: [f64; 3],
    },
    /// A contact overlaps by more than the allowed fraction of the smaller radius
    /// (`TimestepCheck::max_overlap_fraction`): the impact is too fast for the stiffness, or
    /// the particles were placed overlapping.
    ExcessiveOverlap {
        id: u32,
        /// The other particle, or `None` for a wall.
        other: Option<u32>,
        /// The wall's index for a wall contact (mesh walls are numbered after the other walls:
        /// `walls().len() + mesh index`), `None` for a particle pair.
        wall: Option<u32>,
        overlap: f64,
        radius: f64,
        limit: f64,
    },
    /// A material index that does not exist.
    UnknownMaterial { index: u32, count: u32 },
    /// A particle id that does not exist (never existed, or was removed).
    BadId { id: u32 },
    /// The combination of models is not supported.
    Unsupported { what: &'static str },
    /// The world failed in an earlier step; its state is the one at the failure and must not be
    /// stepped further.
    Poisoned,
    /// A field passed in has the wrong number of entries.
    FieldLength {
        /// Which field, e.g. `"fluid eps"`.
        field: &'static str,
        /// Its length.
        len: u64,
        /// The length it must have (e.g. the number of fluid cells).
        expected: u64,
    },
    /// A fluid step would violate a stability limit of the explicit terms.
    FluidUnstable {
        /// Which limit, e.g. `"advective CFL number"`.
        what: &'static str,
        /// The largest value over the cells.
        value: f64,
        /// The allowed value (a scene parameter).
        limit: f64,
        /// The fluid time step.
        dt: f64,
        /// `(i, j, k)` of the cell (or face) where the value is largest.
        cell: [u32; 3],
    },
    /// An iterative solver did not reach its tolerance within its iteration cap.
    NotConverged {
        /// Which solver, e.g. `"fluid pressure equation (PCG)"`.
        what: &'static str,
        /// Iterations done (= the cap).
        iterations: u32,
        /// The residual reached, in the units of `tolerance`.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
}

pub type Result<T> = core::result::Result<T, Error>;

fn fmt3(f: &mut fmt::Formatter<'_>, v: &[f64; 3]) -> fmt::Result {
    write!(f, "({:e}, {:e}, {:e})", v[0], v[1], v[2])
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // A NaN value marks a record that is inconsistent as a whole (a damaged checkpoint):
            // there is no single offending number to show.
            Error::InvalidParameter { what, value, valid } if value.is_nan() => {
                write!(f, "invalid {what} (valid: {valid})")
            }
            Error::InvalidParameter { what, value, valid } => {
                write!(f, "invalid {what}: {value:e} (valid: {valid})")
            }
            Error::InvalidParticle {
                id,
                what,
                value,
                valid,
            } => write!(
                f,
                "particle id {id}: invalid {what}: {value:e} (valid: {valid})"
            ),
            Error::NonFinite { field, id } => {
                match id {
                    Some(id) => write!(f, "non-finite {field} of particle id {id}")?,
                    None => write!(f, "non-finite {field}")?,
                }
                write!(f, " (NaN or infinity; valid: finite numbers)")
            }
            Error::Capacity {
                kind,
                capacity,
                needed,
            } => write!(
                f,
                "capacity of {} exceeded: {needed} needed, capacity {capacity} (raise it when creating the world)",
                kind.name()
            ),
            Error::UnstableTimestep {
                dt,
                rayleigh,
                collision,
                rayleigh_fraction,
                collision_fraction,
            } => write!(
                f,
                "time step {dt:e} s too large: Rayleigh step {rayleigh:e} s (allowed {rayleigh_fraction} of it = {:e} s), \
                 collision-time step {collision:e} s (allowed {collision_fraction} of it = {:e} s); \
                 lower dt, or set timestep_check.allow_unstable (TimestepCheck::allow_unstable) to override on purpose",
                rayleigh * rayleigh_fraction,
                collision * collision_fraction
            ),
            Error::OutOfDomain { id, position, lo, hi } => {
                write!(f, "particle id {id} left the domain at ")?;
                fmt3(f, position)?;
                write!(f, "; domain is ")?;
                fmt3(f, lo)?;
                write!(f, " to ")?;
                fmt3(f, hi)
            }
            Error::ExcessiveOverlap {
                id,
                other,
                wall,
                overlap,
                radius,
                limit,
            } => {
                match (other, wall) {
                    (Some(o), _) => write!(f, "particles id {id} and id {o} overlap")?,
                    (None, Some(w)) => write!(f, "particle id {id} overlaps wall {w}")?,
                    (None, None) => write!(f, "particle id {id} overlaps a wall")?,
                }
                write!(
                    f,
                    " by {overlap:e} m = {:.3} of the radius {radius:e} m (allowed {limit}): \
                     the impact is too fast for the stiffness (stiffer material, lower impact \
                     speed) or the particles were placed overlapping; raise \
                     timestep_check.max_overlap_fraction only on purpose",
                    overlap / radius
                )
            }
            Error::UnknownMaterial { index, count } => write!(
                f,
                "unknown material index {index} (there are {count} materials: valid 0..{count})"
            ),
            Error::BadId { id } => write!(
                f,
                "no particle with id {id} (valid: an id returned when a particle was added, \
                 while the particle is in the world: not yet removed at an outlet)"
            ),
            Error::Unsupported { what } => {
                write!(f, "unsupported: {what}")?;
                // What would be valid instead, for the cases whose text does not say it.
                let valid = match *what {
                    "a particle of a rigid material" => {
                        " (valid: particles of an elastic material; rigid materials are for walls)"
                    }
                    "contact between two rigid materials" => {
                        " (valid: at least one side of every contact of an elastic material)"
                    }
                    _ => "",
                };
                write!(f, "{valid}")
            }
            Error::Poisoned => write!(
                f,
                "the world failed in an earlier step and cannot be stepped further (its state \
                 is the one at the failure: read it, then build a new world or restore a \
                 checkpoint)"
            ),
            Error::FieldLength {
                field,
                len,
                expected,
            } => write!(
                f,
                "{field} has {len} entries, expected {expected} (one per fluid cell, flat index i + nx·(j + ny·k))"
            ),
            Error::FluidUnstable {
                what,
                value,
                limit,
                dt,
                cell,
            } => write!(
                f,
                "fluid time step {dt:e} s too large: {what} {value:e} at cell ({}, {}, {}) exceeds the limit {limit}; \
                 lower the fluid dt (the number scales with dt) or raise the limit on purpose",
                cell[0], cell[1], cell[2]
            ),
            Error::NotConverged {
                what,
                iterations,
                residual,
                tolerance,
            } => write!(
                f,
                "{what} did not converge in {iterations} iterations: residual {residual:e} above the tolerance {tolerance:e}; \
                 raise the iteration cap or the tolerance, or check the boundary conditions and the input fields"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// Check that `v > 0` and finite.
pub(crate) fn positive(what: &'static str, v: f64) -> Result<f64> {
    if v.is_nan() || v.is_infinite() {
        return Err(Error::NonFinite {
            field: what,
            id: None,
        });
    }
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::InvalidParameter {
            what,
            value: v,
            valid: "> 0 and finite",
        })
    }
}

/// Check that `lo <= v <= hi`.
pub(crate) fn in_range(
    what: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    valid: &'static str,
) -> Result<f64> {
    if v.is_nan() {
        return Err(Error::NonFinite {
            field: what,
            id: None,
        });
    }
    if v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(Error::InvalidParameter {
            what,
            value: v,
            valid,
        })
    }
}
