//! Walls: infinite planes (half-spaces), bounded planes (rectangles, disks) and finite
//! cylinders (inside or outside), each with a prescribed translation.
//!
//! Every wall answers one geometric question: the closest point of its surface to a particle
//! centre, as a unit normal `n` (from the centre towards the wall) and a signed distance `s`
//! (negative when the centre has crossed the one-sided infinite plane). The overlap is
//! `δ = r − s`. Rectangles, disks and cylinders are two-sided thin shells: a centre that
//! tunnels through one (possible only with an unstable step) carries on on the other side.
//! Walls use the same contact law as particle pairs, with `R* = r` and `m* = m`.

use crate::error::{positive, Error, Result};
use crate::math;
use crate::vec3::V3;

/// The shape of a wall, in its reference position (offset 0).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WallShape {
    /// Infinite plane through `point`; particles live on the side `normal` points to.
    Plane { point: V3, normal: V3 },
    /// Rectangle (two-sided): centre, unit normal, unit in-plane axis `u` (⊥ normal), half
    /// lengths along `u` and along `v = normal × u`.
    Rect {
        center: V3,
        normal: V3,
        u: V3,
        half_u: f64,
        half_v: f64,
    },
    /// Disk (two-sided): centre, unit normal, radius.
    Disk { center: V3, normal: V3, radius: f64 },
    /// Finite open cylinder (no caps), a thin two-sided shell: axis from `base` along unit
    /// `axis` for `length`, radius `radius`. Particles inside the tube and outside it both
    /// collide with it (e.g. the outside of a lifted cylinder touching the heap it leaves).
    Cylinder {
        base: V3,
        axis: V3,
        radius: f64,
        length: f64,
    },
}

/// Prescribed motion: constant translation velocity between `start` and `end` (s). "Forever" is
/// `end = f64::MAX` (finite, so that checkpoints can store it).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WallMotion {
    pub velocity: V3,
    pub start: f64,
    pub end: f64,
}

impl Default for WallMotion {
    fn default() -> Self {
        WallMotion {
            velocity: V3::ZERO,
            start: 0.0,
            end: f64::MAX,
        }
    }
}

impl WallMotion {
    /// Displacement at time `t`.
    #[inline]
    pub fn offset(&self, t: f64) -> V3 {
        if t <= self.start {
            return V3::ZERO;
        }
        let te = math::min(t, self.end);
        self.velocity * (te - self.start)
    }
    /// Velocity at time `t` (for the contact's relative velocity).
    #[inline]
    pub fn velocity_at(&self, t: f64) -> V3 {
        if t >= self.start && t < self.end {
            self.velocity
        } else {
            V3::ZERO
        }
    }
}

/// A wall: shape, material index, motion.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Wall {
    pub shape: WallShape,
    pub material: u32,
    pub motion: WallMotion,
}

fn unit(what: &'static str, v: V3) -> Result<V3> {
    if !v.is_finite() {
        return Err(Error::NonFinite {
            field: what,
            id: None,
        });
    }
    v.normalized().ok_or(Error::InvalidParameter {
        what,
        value: 0.0,
        valid: "a non-zero vector",
    })
}

fn finite(what: &'static str, v: V3) -> Result<V3> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::NonFinite {
            field: what,
            id: None,
        })
    }
}

impl WallShape {
    /// Validate and normalise (unit vectors, `u` made exactly ⊥ normal).
    pub fn normalized(self) -> Result<WallShape> {
        Ok(match self {
            WallShape::Plane { point, normal } => WallShape::Plane {
                point: finite("wall point", point)?,
                normal: unit("wall normal", normal)?,
            },
            WallShape::Rect {
                center,
                normal,
                u,
                half_u,
                half_v,
            } => {
                let n = unit("wall normal", normal)?;
                let u = unit("rectangle axis u", u - n * u.dot(n))?;
                WallShape::Rect {
                    center: finite("wall centre", center)?,
                    normal: n,
                    u,
                    half_u: positive("rectangle half length", half_u)?,
                    half_v: positive("rectangle half length", half_v)?,
                }
            }
            WallShape::Disk {
                center,
                normal,
                radius,
            } => WallShape::Disk {
                center: finite("wall centre", center)?,
                normal: unit("wall normal", normal)?,
                radius: positive("disk radius", radius)?,
            },
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => WallShape::Cylinder {
                base: finite("cylinder base", base)?,
                axis: unit("cylinder axis", axis)?,
                radius: positive("cylinder radius", radius)?,
                length: positive("cylinder length", length)?,
            },
        })
    }

    /// Closest surface point to centre `x` (with the wall displaced by `off`): returns the unit
    /// normal from `x` towards the wall and the signed distance.
    #[inline]
    pub fn closest(&self, x: V3, off: V3) -> (V3, f64) {
        match *self {
            WallShape::Plane { point, normal } => {
                let s = (x - point - off).dot(normal);
                (-normal, s)
            }
            WallShape::Rect {
                center,
                normal,
                u,
                half_u,
                half_v,
            } => {
                let d = x - center - off;
                let v = normal.cross(u);
                let a = math::clamp(d.dot(u), -half_u, half_u);
                let b = math::clamp(d.dot(v), -half_v, half_v);
                let s = d.dot(normal);
                let q = u * a + v * b; // relative to centre
                two_sided(q - d, if s >= 0.0 { -normal } else { normal })
            }
            WallShape::Disk {
                center,
                normal,
                radius,
            } => {
                let d = x - center - off;
                let s = d.dot(normal);
                let mut p = d - normal * s;
                let p2 = p.norm2();
                if p2 > radius * radius {
                    p *= radius / math::sqrt(p2);
                }
                two_sided(p - d, if s >= 0.0 { -normal } else { normal })
            }
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let d = x - base - off;
                let h = d.dot(axis);
                let radial = d - axis * h;
                let rho = radial.norm();
                let er = if rho > 0.0 {
                    radial * (1.0 / rho)
                } else {
                    axis.any_perpendicular()
                };
                if (0.0..=length).contains(&h) {
                    if rho <= radius {
                        (er, radius - rho)
                    } else {
                        (-er, rho - radius)
                    }
                } else {
                    // Beyond the ends: nearest point of the rim circle.
                    let hc = math::clamp(h, 0.0, length);
                    let q = axis * hc + er * radius;
                    two_sided(q - d, er)
                }
            }
        }
    }
}

#[inline(always)]
fn two_sided(to_wall: V3, fallback: V3) -> (V3, f64) {
    let dist = to_wall.norm();
    if dist > 0.0 {
        (to_wall * (1.0 / dist), dist)
    } else {
        (fallback, 0.0)
    }
}
