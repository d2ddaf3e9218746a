//! A small 3-vector of `f64` with explicit, FMA-free arithmetic.

use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A 3-vector of `f64`. Plain field arithmetic: no SIMD intrinsics, no fused multiply-add, so the
/// result of every operation is fixed by IEEE-754 and the order written here.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl V3 {
    pub const ZERO: V3 = V3 {
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };
    pub const X: V3 = V3 {
        x: 1.0,
        y: 0.0,
        z: 0.0,
    };
    pub const Y: V3 = V3 {
        x: 0.0,
        y: 1.0,
        z: 0.0,
    };
    pub const Z: V3 = V3 {
        x: 0.0,
        y: 0.0,
        z: 1.0,
    };

    #[inline(always)]
    pub const fn new(x: f64, y: f64, z: f64) -> V3 {
        V3 { x, y, z }
    }
    #[inline(always)]
    pub fn from_array(a: [f64; 3]) -> V3 {
        V3::new(a[0], a[1], a[2])
    }
    #[inline(always)]
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    #[inline(always)]
    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn cross(self, o: V3) -> V3 {
        V3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    #[inline(always)]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(self) -> f64 {
        crate::math::sqrt(self.norm2())
    }
    /// Unit vector, or `None` for a zero (or non-finite) vector.
    #[inline]
    pub fn normalized(self) -> Option<V3> {
        let n = self.norm();
        if n > 0.0 && n.is_finite() {
            Some(self * (1.0 / n))
        } else {
            None
        }
    }
    #[inline(always)]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Component-wise minimum.
    #[inline(always)]
    pub fn min(self, o: V3) -> V3 {
        V3::new(
            crate::math::min(self.x, o.x),
            crate::math::min(self.y, o.y),
            crate::math::min(self.z, o.z),
        )
    }
    /// Component-wise maximum.
    #[inline(always)]
    pub fn max(self, o: V3) -> V3 {
        V3::new(
            crate::math::max(self.x, o.x),
            crate::math::max(self.y, o.y),
            crate::math::max(self.z, o.z),
        )
    }
    /// A unit vector perpendicular to `self` (which must be a unit vector).
    pub fn any_perpendicular(self) -> V3 {
        let a = if self.x.abs() < 0.9 { V3::X } else { V3::Y };
        // a is never parallel to self here, so the cross product is non-zero.
        let c = self.cross(a);
        c * (1.0 / c.norm())
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for V3 {
    type Output = V3;
    #[inline(always)]
    fn mul(self, s: f64) -> V3 {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl Div<f64> for V3 {
    type Output = V3;
    #[inline(always)]
    fn div(self, s: f64) -> V3 {
        V3::new(self.x / s, self.y / s, self.z / s)
    }
}
impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3::new(-self.x, -self.y, -self.z)
    }
}
impl AddAssign for V3 {
    #[inline(always)]
    fn add_assign(&mut self, o: V3) {
        *self = *self + o;
    }
}
impl SubAssign for V3 {
    #[inline(always)]
    fn sub_assign(&mut self, o: V3) {
        *self = *self - o;
    }
}
impl MulAssign<f64> for V3 {
    #[inline(always)]
    fn mul_assign(&mut self, s: f64) {
        *self = *self * s;
    }
}
