//! The one place that chooses the math backend.
//!
//! Every transcendental function used by the engine goes through this module so that results are
//! bit-identical on every platform: with the `libm` feature (the default, and what the `tsubu`
//! crate enables) they come from the pure-Rust `libm` crate, never from the platform's C library.
//! `sqrt` is IEEE-754 correctly rounded on every backend. No function here uses fused
//! multiply-add.

#[cfg(not(any(feature = "libm", feature = "std")))]
compile_error!("tsubu-core needs a math backend: enable the `libm` feature (no_std) or `std`");

#[cfg(feature = "libm")]
mod backend {
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        libm::sqrt(x)
    }
    #[inline(always)]
    pub fn pow(x: f64, y: f64) -> f64 {
        libm::pow(x, y)
    }
    #[inline(always)]
    pub fn ln(x: f64) -> f64 {
        libm::log(x)
    }
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        libm::exp(x)
    }
    #[inline(always)]
    pub fn sin(x: f64) -> f64 {
        libm::sin(x)
    }
    #[inline(always)]
    pub fn cos(x: f64) -> f64 {
        libm::cos(x)
    }
    #[inline(always)]
    pub fn atan2(y: f64, x: f64) -> f64 {
        libm::atan2(y, x)
    }
    #[inline(always)]
    pub fn cbrt(x: f64) -> f64 {
        libm::cbrt(x)
    }
    #[inline(always)]
    pub fn floor(x: f64) -> f64 {
        libm::floor(x)
    }
    #[inline(always)]
    pub fn ceil(x: f64) -> f64 {
        libm::ceil(x)
    }
}

#[cfg(all(not(feature = "libm"), feature = "std"))]
mod backend {
    extern crate std;
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    #[inline(always)]
    pub fn pow(x: f64, y: f64) -> f64 {
        x.powf(y)
    }
    #[inline(always)]
    pub fn ln(x: f64) -> f64 {
        x.ln()
    }
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        x.exp()
    }
    #[inline(always)]
    pub fn sin(x: f64) -> f64 {
        x.sin()
    }
    #[inline(always)]
    pub fn cos(x: f64) -> f64 {
        x.cos()
    }
    #[inline(always)]
    pub fn atan2(y: f64, x: f64) -> f64 {
        y.atan2(x)
    }
    #[inline(always)]
    pub fn cbrt(x: f64) -> f64 {
        x.cbrt()
    }
    #[inline(always)]
    pub fn floor(x: f64) -> f64 {
        x.floor()
    }
    #[inline(always)]
    pub fn ceil(x: f64) -> f64 {
        x.ceil()
    }
}

pub use backend::*;

/// π to f64 precision.
pub const PI: f64 = core::f64::consts::PI;

/// `x^{3/2}` for `x >= 0`, as `x * sqrt(x)` (exact same bits on every backend).
#[inline(always)]
pub fn pow3_2(x: f64) -> f64 {
    x * sqrt(x)
}

/// Minimum of two floats that is deterministic for NaN-free input.
#[inline(always)]
pub fn min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// Maximum of two floats that is deterministic for NaN-free input.
#[inline(always)]
pub fn max(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// Clamp `x` into `[lo, hi]`.
#[inline(always)]
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    max(lo, min(x, hi))
}
