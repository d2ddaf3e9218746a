//! Superquadric particles (seed eq. 9):
//!
//! ```text
//! F(x) = (|x/a|^n2 + |y/b|^n2)^(n1/n2) + |z/c|^n1 = 1,    n1, n2 ≥ 2 (convex)
//! ```
//!
//! * volume and principal inertia from the beta-function closed forms (Jaklič, Leonardis &
//!   Solina 2000), with `ε1 = 2/n1`, `ε2 = 2/n2`:
//!   `V = 2abc ε1ε2 B(ε1/2, ε1+1) B(ε2/2, ε2/2+1)`, second moments
//!   `∫x² = ½ a³bc ε1ε2 B(3ε2/2, ε2/2) B(ε1/2, 2ε1+1)` (y likewise with b) and
//!   `∫z² = 2 abc³ ε1ε2 B(ε2/2, ε2/2+1) B(3ε1/2, ε1+1)`; the gamma function is a Lanczos
//!   approximation (g = 7, 9 terms, relative error ~1e-15) evaluated through [`crate::math`];
//! * inside-outside function, its gradient (normal) and Hessian, the surface point along a ray,
//!   the support point (farthest point in a direction, closed form), a rigorous bounding sphere
//!   and the oriented bounding box (half extents a, b, c);
//! * pair contact detection after Podlozhnyuk, Pirker & Kloss (2017, Comp. Part. Mech. 4:101),
//!   and contact with a plane and a cylinder wall.
//!
//! # Shape function used by the solver
//!
//! All solves use the **gauge** `Φ(x) = F(x)^(1/n1)` instead of `F`: Φ is positively homogeneous
//! of degree 1 (`Φ(s x) = s Φ(x)`), convex, and `Φ = 1` on the surface, so its gradient is
//! bounded (`|∇Φ| ~ 1/size` everywhere) and its values behave like scaled distances whatever
//! the exponents — where `F` varies like `|x|^n1` (1e8 for n = 8 at twice the size), Φ
//! varies linearly. Evaluations are done at the scaled point `x/u`, `u = max(|x|/a, |y|/b,
//! |z|/c)`, using `Φ(x) = u Φ(x/u)`, `∇Φ(x) = ∇Φ(x/u)`, `H(x) = H(x/u)/u`, so no power overflows
//! or underflows harmfully (every power is of a number in `[0, 1]`, and `Q = s^k + z^n1 ∈
//! [1, 2^k + 1]`). Each coordinate needs one power `v^(n−2)` (`v^(n−1)`, `v^n` follow by
//! multiplication), the xy-section one `s^(k−1)` and the sum one root `Q^(1/n1)`: integer
//! exponents up to 64 by (unrolled) multiplication, other exponents as `exp(e ln v)` through
//! [`crate::math`] (one `ln` per base); the root by nested square roots for n1 = 2, 4, …, 64,
//! a cube root and square roots for n1 = 3·2^m, else `exp(ln Q / n1)`. One evaluation gives
//! Φ, ∇Φ and the Hessian in factored form `H = α D + β ∇Φ∇Φᵀ` (`D` block diagonal, from the
//! same powers); the 3×3 Hessian is assembled only where a Newton step needs it.
//!
//! # Pair contact ("midway point")
//!
//! The contact point of Podlozhnyuk et al. is the point X₀ where the two shape functions are
//! equal and their gradients opposite. With the gauge this is the minimiser of
//! `max(Φ_A, Φ_B)`: the point where the two bodies, scaled about their own centres by the same
//! factor `s = Φ_A(X₀) = Φ_B(X₀)`, just touch. It solves
//!
//! ```text
//! ∇Φ_A(X) + λ ∇Φ_B(X) = 0,   Φ_A(X) − Φ_B(X) = 0,   λ > 0          (4 unknowns)
//! ```
//!
//! by Newton's method (analytic Hessians, 4×4 elimination with partial pivoting) with a
//! backtracking line search on the residual, λ kept positive and the step limited to the bodies'
//! size (safeguards). Everything is solved in **A's body frame**: A sits at the origin with
//! identity axes, B at `R_Aᵀ(c_B − c_A)` with axes `R_Aᵀ R_B` (the product the box pre-check
//! needs anyway), so A's evaluations need no transform and B's one point and one gradient
//! rotation; results are rotated back to the world at the end. Trial points of the line
//! search are evaluated with the factored Hessian, so the converged point costs no Hessian
//! assembly. Starts, in order: the previous step's `(X₀, λ)` (warm, kept as
//! [`Warm::x0_a`], relative to A's centre in A's body frame, so a common motion of the pair
//! does not spoil it) — first tested for a separating plane: for a gauge, `∇Φ(x)·y ≤ Φ(y)`
//! for all `y`, so the body lies in the half-space `∇Φ(x)·y ≤ 1` for *any* x; the two
//! gradient planes at the warm point, cut by the bounding balls, have closed-form extents
//! along either normal, and if those do not meet the pair is apart
//! ([`SqStatus::SeparatedWarm`], no solve; most separated pairs of a packing end here) —
//! then the point on the
//! centre line where both gauges are equal (cold, exact for spheres); if that fails, a globally
//! convergent pre-solve — Newton with Armijo line search on the convex `Φ_A⁸ + Φ_B⁸`, whose
//! minimiser already has opposite gradients — followed by the midway Newton; last, the midpoint
//! of the two support points along the centre line with 3× the iteration cap. Bodies are in
//! contact iff `s < 1`. The contact normal is `n = (ĝ_A − ĝ_B)/|ĝ_A − ĝ_B|` (unit gradients at
//! X₀; symmetric in A and B by construction); the surface points are found along the line
//! `X₀ + t n` by a bracketed Newton/bisection solve of `Φ_A = 1` (t > 0) and `Φ_B = 1` (t < 0),
//! each in its own body frame, started at the root of the quadratic model of Φ at X₀ (value,
//! gradient and Hessian known there; usually one Newton step and one check); the overlap is
//! the distance between them and the contact point their midpoint. For two spheres this
//! reproduces `δ = R1 + R2 − d` and the centre-line normal exactly. Results agree with the
//! solver before these speed-ups (kept in `tests/common/sq_reference.rs`) to 1e-12 of the size
//! (`tests/superquadric.rs`).
//!
//! Measured robustness (`tests/superquadric.rs::robustness_scan`, ignored by default: 20 000
//! random pairs of equal bodies, random orientations, centre distance 0.9–1.0 of the
//! projection-touching distance, default parameters): no failure for n = 4, 8, (n1, n2) =
//! (2, 7.5), (2, 50) and a 5:1:1 ellipsoid; 1 for n = 16, 2 for n = 50 and 4 for (50, 2)
//! (the solver before the speed-ups: 0, 1 and 8 — different pairs: these go through the
//! fallbacks, whose path depends on the last bits); restarts needed in 0 … 11 % of the
//! pairs, most for the blockiest shapes. Without the pre-solve the midway Newton alone stalled
//! in up to 2 % of the pairs (its least-squares merit has spurious minima at λ → 0 for thin or
//! blocky bodies crossing deeply).
//!
//! Cost (`benches/RESULTS.md`, "Shapes"): a warm pair in contact is ≈ 11 body evaluations
//! (≈ 2.4 Newton iterations, two per surface point) and ≈ 2.4 Hessian assemblies and 4×4
//! solves.
//!
//! Non-convergence (iteration cap, singular system, failed line search, failed 1-D solve) is
//! returned as [`SqStatus::NotConverged`] with no contact, never as a silently wrong contact:
//! the caller counts it. Tolerance and iteration cap are [`SqParams`].
//!
//! # Equivalent radius for Hertz
//!
//! At each surface point the Gaussian curvature `K = gᵀ adj(H) g / |g|⁴` (Goldman 2005, for an
//! implicit surface with gradient g and Hessian H) gives `R = 1/√K` (or the mean curvature, as
//! chosen in [`CurvatureRadius`]), capped at `SqParams::radius_cap` (default 10) bounding
//! radii where the surface is flat (`K → 0` at the face centre of a box-like body);
//! `R* = R_A R_B/(R_A + R_B)` (`R* = R_A` against a wall), as in Podlozhnyuk et al. Both
//! curvatures depend only on the block-diagonal part `D` of the factored Hessian (adding
//! `t g gᵀ` to H changes neither `gᵀ adj(H) g` nor `gᵀHg − |g|² tr H`), so they are closed
//! forms of the last evaluation of the 1-D surface solve — no extra evaluation.
//! [`CurvatureRadius::Skip`] (a contact law without a radius, Hooke) returns NaN radii and
//! lets each 1-D solve accept a Newton step whose second-order remainder `½ Φ'' δ²` is below
//! `tol/10` without evaluating its end point.

#![allow(clippy::needless_range_loop)] // small fixed-size matrix loops

use crate::error::{in_range, positive, Error, Result};
use crate::math;
use crate::rigid::{Mat3, Quat};
use crate::V3;

// ---------------------------------------------------------------------------------------------
// Special functions

/// `ln Γ(x)` for `x > 0`: Lanczos (g = 7, 9 coefficients) for x ≥ 0.5, shifted up by the
/// recurrence below.
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let mut shift = 0.0;
    let mut x = x;
    while x < 0.5 {
        shift -= math::ln(x);
        x += 1.0;
    }
    let z = x - 1.0;
    let mut s = C[0];
    for (i, &c) in C.iter().enumerate().skip(1) {
        s += c / (z + i as f64);
    }
    let t = z + G + 0.5;
    0.5 * math::ln(2.0 * math::PI) + (z + 0.5) * math::ln(t) - t + math::ln(s) + shift
}

/// The beta function `B(x, y) = Γ(x)Γ(y)/Γ(x+y)`.
pub fn beta_fn(x: f64, y: f64) -> f64 {
    math::exp(ln_gamma(x) + ln_gamma(y) - ln_gamma(x + y))
}

/// `x^e` for `x ≥ 0`: repeated multiplication for integer `e` in 0..=64, else `math::pow`.
#[inline]
fn powr(x: f64, e: f64, int_e: Option<u32>) -> f64 {
    match int_e {
        Some(k) => {
            let mut r = 1.0;
            let mut b = x;
            let mut k = k;
            while k > 0 {
                if k & 1 == 1 {
                    r *= b;
                }
                b *= b;
                k >>= 1;
            }
            r
        }
        None => math::pow(x, e),
    }
}

fn int_exp(e: f64) -> Option<u32> {
    if (0.0..=64.0).contains(&e) && math::floor(e) == e {
        Some(e as u32)
    } else {
        None
    }
}

// ---------------------------------------------------------------------------------------------
// Shape

/// Smallest and largest exponent accepted.
pub const MIN_EXPONENT: f64 = 2.0;
pub const MAX_EXPONENT: f64 = 200.0;

/// A superquadric in its body frame (centre at the origin, axes along x, y, z).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Superquadric {
    a: f64,
    b: f64,
    c: f64,
    n1: f64,
    n2: f64,
    // derived
    inv: V3,
    k: f64,
    bound: f64,
    ie: IntExps,
}

/// Fast paths of the exponents used per evaluation (precomputed).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct IntExps {
    /// n1, n2 and k = n1/n2 when integer (≤ 64).
    n1: Option<u32>,
    n2: Option<u32>,
    k: Option<u32>,
    /// n1 − 2, n2 − 2, k − 2 when integer (≥ 0).
    n1m2: Option<u32>,
    n2m2: Option<u32>,
    km2: Option<u32>,
    /// k = 1 (n1 = n2).
    k_one: bool,
    /// `Q^(1/n1)` as (cube root first?, number of square roots); `u8::MAX`: `exp(ln Q/n1)`.
    root: (bool, u8),
}

impl IntExps {
    /// `IntExps::new(2.0, 2.0)`, as a constant.
    const SPHERE: IntExps = IntExps {
        n1: Some(2),
        n2: Some(2),
        k: Some(1),
        n1m2: Some(0),
        n2m2: Some(0),
        km2: None,
        k_one: true,
        root: (false, 1),
    };

    fn new(n1: f64, n2: f64) -> IntExps {
        let k = n1 / n2;
        let ik = int_exp(k);
        let root = match int_exp(n1) {
            Some(m) if m.is_power_of_two() => (false, m.trailing_zeros() as u8),
            Some(m) if m % 3 == 0 && (m / 3).is_power_of_two() => {
                (true, (m / 3).trailing_zeros() as u8)
            }
            _ => (false, u8::MAX),
        };
        IntExps {
            n1: int_exp(n1),
            n2: int_exp(n2),
            k: ik,
            n1m2: int_exp(n1 - 2.0),
            n2m2: int_exp(n2 - 2.0),
            km2: if k >= 2.0 { int_exp(k - 2.0) } else { None },
            k_one: k == 1.0,
            root,
        }
    }
}

/// `x^k` by multiplication (small `k` unrolled).
#[inline(always)]
fn ipow(x: f64, k: u32) -> f64 {
    match k {
        0 => 1.0,
        1 => x,
        2 => x * x,
        3 => x * x * x,
        4 => {
            let y = x * x;
            y * y
        }
        5 => {
            let y = x * x;
            y * y * x
        }
        6 => {
            let y = x * x * x;
            y * y
        }
        _ => powr(x, k as f64, Some(k)),
    }
}

/// `v^e` for `v ∈ [0, ∞)`, `e ≥ 2`: by multiplication for an integer `e`, else `exp(e ln v)`.
#[inline(always)]
fn pow_full(v: f64, e: f64, int_e: Option<u32>) -> f64 {
    match int_e {
        Some(m) => ipow(v, m),
        None if v > 0.0 => math::exp(e * math::ln(v)),
        None => 0.0,
    }
}

/// `v^(n−2)` for `v ∈ [0, 1]`, `n ≥ 2` (`im2` = n − 2 when integer): `0^0 = 1`.
#[inline(always)]
fn pow_m2(v: f64, n: f64, im2: Option<u32>) -> f64 {
    match im2 {
        Some(m) => ipow(v, m),
        None if v > 0.0 => math::exp((n - 2.0) * math::ln(v)),
        None => 0.0,
    }
}

/// A symmetric 3×3 matrix `[xx, yy, zz, xy, xz, yz]`.
#[derive(Clone, Copy, Debug)]
struct Sym3([f64; 6]);

impl Sym3 {
    fn to_mat3(self) -> Mat3 {
        let [xx, yy, zz, xy, xz, yz] = self.0;
        Mat3 {
            m: [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]],
        }
    }
    /// `self + l · o`
    #[inline]
    fn add_scaled(self, l: f64, o: Sym3) -> Sym3 {
        let mut r = self.0;
        for i in 0..6 {
            r[i] += l * o.0[i];
        }
        Sym3(r)
    }
}

/// One gauge evaluation at a body-frame point: Φ, ∇Φ and the Hessian in factored form
/// `H = α·D + β·∇Φ ∇Φᵀ`, `D` block diagonal (`hxx, hxy; hxy, hyy` and `hzz`: the Hessian of
/// `Q/n1` in the scaled coordinates), `α = Q^(1/n1)/(Q u)`, `β = (1 − n1)/Φ`. The rank-one
/// part drops out of both curvatures of the level surface (`gᵀ adj(H) g` and
/// `gᵀHg − |g|² tr H` do not change when `t g gᵀ` is added to `H`), so they need only `D`.
#[derive(Clone, Copy, Debug)]
struct Ev {
    phi: f64,
    grad: V3,
    alpha: f64,
    hxx: f64,
    hyy: f64,
    hxy: f64,
    hzz: f64,
    beta: f64,
}

impl Ev {
    fn degenerate(phi: f64) -> Ev {
        Ev {
            phi,
            grad: V3::ZERO,
            alpha: 0.0,
            hxx: 0.0,
            hyy: 0.0,
            hxy: 0.0,
            hzz: 0.0,
            beta: 0.0,
        }
    }

    /// The Hessian in the body frame.
    #[inline]
    fn hess_body(&self) -> Sym3 {
        let g = self.grad;
        let (a, b) = (self.alpha, self.beta);
        Sym3([
            a * self.hxx + b * g.x * g.x,
            a * self.hyy + b * g.y * g.y,
            a * self.hzz + b * g.z * g.z,
            a * self.hxy + b * g.x * g.y,
            b * g.x * g.z,
            b * g.y * g.z,
        ])
    }

    /// The Hessian in a frame where the body axes are the columns of `r`; `g = r ∇Φ`.
    #[inline]
    fn hess_rot(&self, r: &Mat3, g: V3) -> Sym3 {
        let m = &r.m;
        // rows of r·D (its third column is hzz·r_i2)
        let w = [
            self.hxx * m[0][0] + self.hxy * m[0][1],
            self.hxx * m[1][0] + self.hxy * m[1][1],
            self.hxx * m[2][0] + self.hxy * m[2][1],
        ];
        let z = [
            self.hxy * m[0][0] + self.hyy * m[0][1],
            self.hxy * m[1][0] + self.hyy * m[1][1],
            self.hxy * m[2][0] + self.hyy * m[2][1],
        ];
        let v = [self.hzz * m[0][2], self.hzz * m[1][2], self.hzz * m[2][2]];
        let e = |i: usize, j: usize| w[i] * m[j][0] + z[i] * m[j][1] + v[i] * m[j][2];
        let (a, b) = (self.alpha, self.beta);
        Sym3([
            a * e(0, 0) + b * g.x * g.x,
            a * e(1, 1) + b * g.y * g.y,
            a * e(2, 2) + b * g.z * g.z,
            a * e(0, 1) + b * g.x * g.y,
            a * e(0, 2) + b * g.x * g.z,
            a * e(1, 2) + b * g.y * g.z,
        ])
    }

    /// `dᵀ H d` for a body-frame `d`.
    #[inline]
    fn quad_body(&self, d: V3) -> f64 {
        let gd = self.grad.dot(d);
        self.alpha
            * (self.hxx * d.x * d.x
                + self.hyy * d.y * d.y
                + self.hzz * d.z * d.z
                + 2.0 * self.hxy * d.x * d.y)
            + self.beta * gd * gd
    }

    /// Radius of curvature from this evaluation (at a surface point), capped at `cap`.
    fn curvature_radius(&self, kind: CurvatureRadius, cap: f64) -> f64 {
        if kind == CurvatureRadius::Skip {
            return f64::NAN;
        }
        let g = self.grad;
        let g2 = g.norm2();
        if g2.is_nan() || g2 <= 0.0 {
            return cap;
        }
        let (hxx, hyy, hxy, hzz) = (self.hxx, self.hyy, self.hxy, self.hzz);
        let r = match kind {
            CurvatureRadius::Gaussian => {
                // gᵀ adj(αD) g / |g|⁴
                let gag = hzz * (hyy * g.x * g.x - 2.0 * hxy * g.x * g.y + hxx * g.y * g.y)
                    + (hxx * hyy - hxy * hxy) * g.z * g.z;
                let kk = self.alpha * self.alpha * gag / (g2 * g2);
                if kk > 0.0 {
                    1.0 / math::sqrt(kk)
                } else {
                    f64::INFINITY
                }
            }
            CurvatureRadius::Mean => {
                let gdg =
                    hxx * g.x * g.x + hyy * g.y * g.y + hzz * g.z * g.z + 2.0 * hxy * g.x * g.y;
                let tr = hxx + hyy + hzz;
                let gn = math::sqrt(g2);
                let hm = self.alpha * (gdg - g2 * tr) / (2.0 * g2 * gn);
                if hm != 0.0 {
                    1.0 / hm.abs()
                } else {
                    f64::INFINITY
                }
            }
            CurvatureRadius::Skip => f64::NAN,
        };
        if r.is_finite() {
            math::min(r, cap)
        } else {
            cap
        }
    }
}

/// Value, gradient and Hessian of the gauge Φ at a body-frame point.
#[derive(Clone, Copy, Debug)]
pub struct GaugeEval {
    pub phi: f64,
    pub grad: V3,
    pub hess: Mat3,
}

impl Superquadric {
    /// Half axes `a, b, c` (> 0, finite) and exponents `n1` (z-profile, seed eq. 9) and `n2`
    /// (xy-section), each in `2 ..= 200`.
    pub fn new(a: f64, b: f64, c: f64, n1: f64, n2: f64) -> Result<Superquadric> {
        positive("superquadric half axis a", a)?;
        positive("superquadric half axis b", b)?;
        positive("superquadric half axis c", c)?;
        in_range(
            "superquadric exponent n1",
            n1,
            MIN_EXPONENT,
            MAX_EXPONENT,
            "2 ..= 200",
        )?;
        in_range(
            "superquadric exponent n2",
            n2,
            MIN_EXPONENT,
            MAX_EXPONENT,
            "2 ..= 200",
        )?;
        let mut s = Superquadric {
            a,
            b,
            c,
            n1,
            n2,
            inv: V3::new(1.0 / a, 1.0 / b, 1.0 / c),
            k: n1 / n2,
            bound: 0.0,
            ie: IntExps::new(n1, n2),
        };
        s.bound = s.compute_bounding_radius();
        Ok(s)
    }

    /// Whether this is a sphere (n1 = n2 = 2 and a = b = c).
    pub fn is_sphere(&self) -> bool {
        self.n1 == 2.0 && self.n2 == 2.0 && self.a == self.b && self.b == self.c
    }

    /// A sphere of radius `r` (n1 = n2 = 2).
    ///
    /// Built directly (no bounding-radius computation: a sphere partner's shape is made for
    /// every superquadric solve against it); the same value as `new(r, r, r, 2, 2)` wherever
    /// `r·r` is a normal number (about 1e-154 < r < 1e154: then `sqrt(r·r) = r` exactly).
    pub fn sphere(r: f64) -> Result<Superquadric> {
        positive("superquadric half axis a", r)?;
        let inv = 1.0 / r;
        Ok(Superquadric {
            a: r,
            b: r,
            c: r,
            n1: 2.0,
            n2: 2.0,
            inv: V3::new(inv, inv, inv),
            k: 1.0,
            bound: r,
            ie: IntExps::SPHERE,
        })
    }

    pub fn half_axes(&self) -> V3 {
        V3::new(self.a, self.b, self.c)
    }
    pub fn exponents(&self) -> (f64, f64) {
        (self.n1, self.n2)
    }

    /// Volume (closed form).
    pub fn volume(&self) -> f64 {
        let e1 = 2.0 / self.n1;
        let e2 = 2.0 / self.n2;
        2.0 * self.a
            * self.b
            * self.c
            * e1
            * e2
            * beta_fn(0.5 * e1, e1 + 1.0)
            * beta_fn(0.5 * e2, 0.5 * e2 + 1.0)
    }

    /// Second moments `(∫x², ∫y², ∫z²) dV` (closed form).
    pub fn second_moments(&self) -> V3 {
        let e1 = 2.0 / self.n1;
        let e2 = 2.0 / self.n2;
        let abc = self.a * self.b * self.c * e1 * e2;
        let bxy = beta_fn(1.5 * e2, 0.5 * e2) * beta_fn(0.5 * e1, 2.0 * e1 + 1.0);
        let bz = beta_fn(0.5 * e2, 0.5 * e2 + 1.0) * beta_fn(1.5 * e1, e1 + 1.0);
        V3::new(
            0.5 * abc * self.a * self.a * bxy,
            0.5 * abc * self.b * self.b * bxy,
            2.0 * abc * self.c * self.c * bz,
        )
    }

    /// Principal moments of inertia per unit density `(Jy+Jz, Jx+Jz, Jx+Jy)`.
    pub fn inertia_per_density(&self) -> V3 {
        let j = self.second_moments();
        V3::new(j.y + j.z, j.x + j.z, j.x + j.y)
    }

    /// The inside-outside function of seed eq. 9 minus one: `< 0` inside, `0` on the surface.
    pub fn inside_outside(&self, p: V3) -> f64 {
        let phi = self.gauge(p);
        // F = Φ^n1
        powr(phi, self.n1, self.ie.n1) - 1.0
    }

    /// The gauge Φ = F^(1/n1) (degree-1 homogeneous; 1 on the surface).
    pub fn gauge(&self, p: V3) -> f64 {
        let xi = p.x.abs() * self.inv.x;
        let eta = p.y.abs() * self.inv.y;
        let zeta = p.z.abs() * self.inv.z;
        let u = math::max(xi, math::max(eta, zeta));
        if u <= 0.0 || !u.is_finite() {
            return if u == 0.0 { 0.0 } else { f64::NAN };
        }
        let iu = 1.0 / u;
        let (xs, ys, zs) = (xi * iu, eta * iu, zeta * iu);
        let s = pow_full(xs, self.n2, self.ie.n2) + pow_full(ys, self.n2, self.ie.n2);
        let sk = if self.ie.k_one {
            s
        } else {
            pow_full(s, self.k, self.ie.k)
        };
        u * self.root_n1(sk + pow_full(zs, self.n1, self.ie.n1))
    }

    /// `q^(1/n1)` for `q ≥ 1`: nested square roots for n1 = 2, 4, 8, …, 64, a cube root and
    /// square roots for n1 = 3·2^m, else `exp(ln q / n1)`.
    #[inline]
    fn root_n1(&self, q: f64) -> f64 {
        let (cube, mut sq) = self.ie.root;
        let mut r = if cube { math::cbrt(q) } else { q };
        if sq == u8::MAX {
            return math::exp(math::ln(q) / self.n1);
        }
        while sq > 0 {
            r = math::sqrt(r);
            sq -= 1;
        }
        r
    }

    /// Φ, ∇Φ and the Hessian of Φ at a body-frame point (zeros at the centre).
    pub fn gauge_eval(&self, p: V3) -> GaugeEval {
        let e = self.ev(p);
        GaugeEval {
            phi: e.phi,
            grad: e.grad,
            hess: e.hess_body().to_mat3(),
        }
    }

    /// Φ and ∇Φ only.
    pub fn gauge_grad(&self, p: V3) -> (f64, V3) {
        let e = self.ev(p);
        (e.phi, e.grad)
    }

    /// One evaluation: Φ, ∇Φ and the Hessian in factored form (see [`Ev`]). With
    /// `x_s = |x|/(a u)` etc. (`u` the largest of the three, so every power is of a number in
    /// `[0, 1]`), `s = x_s^n2 + y_s^n2`, `Q = s^k + z_s^n1` (`k = n1/n2`, `Q ∈ [1, 2^k + 1]`),
    /// `Φ = u Q^(1/n1)`; each coordinate needs one power `v^(n−2)` (then `v^(n−1)`, `v^n` by
    /// multiplication), `s` one (`s^(k−1)`), `Q` one root — integer exponents by
    /// multiplication, others as `exp(e ln v)` with one `ln` per base.
    #[inline(always)]
    fn ev(&self, p: V3) -> Ev {
        let xi = p.x.abs() * self.inv.x;
        let eta = p.y.abs() * self.inv.y;
        let zeta = p.z.abs() * self.inv.z;
        let u = math::max(xi, math::max(eta, zeta));
        if u.is_nan() || u <= 0.0 || !u.is_finite() {
            return Ev::degenerate(if u == 0.0 { 0.0 } else { f64::NAN });
        }
        let (n1, n2, k) = (self.n1, self.n2, self.k);
        let iu = 1.0 / u;
        let (xs, ys, zs) = (xi * iu, eta * iu, zeta * iu);
        // v^(n−2) (the n = 2 case is 1, also at v = 0), v^(n−1), v^n
        let x2 = pow_m2(xs, n2, self.ie.n2m2);
        let y2 = pow_m2(ys, n2, self.ie.n2m2);
        let z2 = pow_m2(zs, n1, self.ie.n1m2);
        let (x1, y1, z1) = (x2 * xs, y2 * ys, z2 * zs);
        let s = x1 * xs + y1 * ys;
        // s^(k−1) and s^(k−2)
        let (sk1, sk2) = if self.ie.k_one {
            (1.0, 0.0)
        } else if s > 0.0 {
            match self.ie.km2 {
                Some(m) => {
                    let t = ipow(s, m);
                    (t * s, t)
                }
                None => {
                    let t = math::exp((k - 1.0) * math::ln(s));
                    (t, t / s)
                }
            }
        } else {
            (0.0, 0.0)
        };
        let q = sk1 * s + z1 * zs;
        let phis = self.root_n1(q);
        let c = phis / q;
        let sx = if p.x < 0.0 { -1.0 } else { 1.0 };
        let sy = if p.y < 0.0 { -1.0 } else { 1.0 };
        let sz = if p.z < 0.0 { -1.0 } else { 1.0 };
        let (ia, ib, ic) = (self.inv.x, self.inv.y, self.inv.z);
        let grad = V3::new(
            sx * (c * sk1 * x1 * ia),
            sy * (c * sk1 * y1 * ib),
            sz * (c * z1 * ic),
        );
        let phi = u * phis;
        // Hessian of Q/n1 in the scaled coordinates, times the inverse half axes.
        let cross = (k - 1.0) * n2 * sk2;
        Ev {
            phi,
            grad,
            alpha: c * iu,
            hxx: (cross * x1 * x1 + sk1 * (n2 - 1.0) * x2) * (ia * ia),
            hyy: (cross * y1 * y1 + sk1 * (n2 - 1.0) * y2) * (ib * ib),
            hxy: sx * sy * (cross * x1 * y1) * (ia * ib),
            hzz: (n1 - 1.0) * z2 * (ic * ic),
            beta: (1.0 - n1) / phi,
        }
    }

    /// Unit outward normal at (or near) a body-frame point: `∇F/|∇F|`.
    pub fn normal(&self, p: V3) -> Option<V3> {
        self.gauge_eval(p).grad.normalized()
    }

    /// The surface point on the ray from the centre along `dir` (body frame; `None` for a zero
    /// direction).
    pub fn surface_point(&self, dir: V3) -> Option<V3> {
        let g = self.gauge(dir);
        if g > 0.0 && g.is_finite() {
            Some(dir * (1.0 / g))
        } else {
            None
        }
    }

    /// The support point: the surface point farthest along `d` (body frame, any length; the
    /// centre for `d = 0`). Closed form by Hölder's inequality, applied to the xy-section
    /// (exponent n2) and then to the (section, z) pair (exponent n1).
    pub fn support(&self, d: V3) -> V3 {
        let (d1, d2, d3) = (self.a * d.x, self.b * d.y, self.c * d.z);
        let m = math::max(d1.abs(), math::max(d2.abs(), d3.abs()));
        if m.is_nan() || m <= 0.0 {
            return V3::ZERO;
        }
        let (d1, d2, d3) = (d1 / m, d2 / m, d3 / m);
        let q2 = self.n2 / (self.n2 - 1.0);
        let q1 = self.n1 / (self.n1 - 1.0);
        let e2 = 1.0 / (self.n2 - 1.0); // q2 − 1
        let e1 = 1.0 / (self.n1 - 1.0);
        let (a1, a2) = (d1.abs(), d2.abs());
        let dn = if a1 > 0.0 || a2 > 0.0 {
            let mm = math::max(a1, a2);
            mm * math::pow(math::pow(a1 / mm, q2) + math::pow(a2 / mm, q2), 1.0 / q2)
        } else {
            0.0
        };
        let a3 = d3.abs();
        let mm = math::max(dn, a3);
        let nn = mm * math::pow(math::pow(dn / mm, q1) + math::pow(a3 / mm, q1), 1.0 / q1);
        let rho = math::pow(dn / nn, e1);
        let z = math::pow(a3 / nn, e1);
        let (x, y) = if dn > 0.0 {
            (rho * math::pow(a1 / dn, e2), rho * math::pow(a2 / dn, e2))
        } else {
            (0.0, 0.0)
        };
        let sg = |v: f64| if v < 0.0 { -1.0 } else { 1.0 };
        V3::new(
            sg(d1) * x * self.a,
            sg(d2) * y * self.b,
            sg(d3) * z * self.c,
        )
    }

    /// Radius of a sphere about the centre containing the body. Rigorous: by Hölder,
    /// `ξ² + η² ≤ 2^(1−2/n2) ρ²` on the xy-section (ρ its n2-norm), and
    /// `max(A ρ² + C ζ²)` over `ρ^n1 + ζ^n1 = 1` is the `n1/(n1−2)`-norm of `(A, C)`, with
    /// `A = max(a, b)² 2^(1−2/n2)`, `C = c²`. Exact for ellipsoids (max(a, b, c)).
    pub fn bounding_radius(&self) -> f64 {
        self.bound
    }

    fn compute_bounding_radius(&self) -> f64 {
        let ab = math::max(self.a, self.b);
        // 2^(1 − 2/n2) is exactly 1 for n2 = 2 (spheres, ellipsoids): no `pow` (a sphere
        // partner's shape is built for every superquadric solve against it).
        let aa = if self.n2 == 2.0 {
            ab * ab
        } else {
            ab * ab * math::pow(2.0, 1.0 - 2.0 / self.n2)
        };
        let cc = self.c * self.c;
        let r2 = if self.n1 == 2.0 {
            math::max(aa, cc)
        } else {
            let q = self.n1 / (self.n1 - 2.0);
            let m = math::max(aa, cc);
            m * math::pow(math::pow(aa / m, q) + math::pow(cc / m, q), 1.0 / q)
        };
        // Never above the box corner.
        math::min(
            math::sqrt(r2),
            math::sqrt(self.a * self.a + self.b * self.b + cc),
        )
    }

    /// Half extents of the oriented bounding box (body axes): `(a, b, c)`.
    pub fn obb_half_extents(&self) -> V3 {
        V3::new(self.a, self.b, self.c)
    }

    /// Radius of curvature at a body-frame surface point, per [`CurvatureRadius`], capped at
    /// `cap` bounding radii.
    pub fn curvature_radius(&self, p: V3, kind: CurvatureRadius, cap: f64) -> f64 {
        self.ev(p).curvature_radius(kind, cap * self.bound)
    }
}

/// Which curvature gives the Hertz radius at a surface point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum CurvatureRadius {
    /// `R = 1/√K`, K the Gaussian curvature (default).
    Gaussian,
    /// `R = 1/|H|`, H the mean curvature.
    Mean,
    /// Not computed: every radius is NaN. For contact laws that use no curvature radius
    /// (Hooke); it also lets the 1-D surface solves stop one evaluation earlier (see
    /// [`sq_pair`]).
    Skip,
}

// ---------------------------------------------------------------------------------------------
// Poses and pre-checks

/// Position and orientation (body → world) of a particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: V3,
    pub orientation: Quat,
}

impl Pose {
    pub fn new(position: V3, orientation: Quat) -> Pose {
        Pose {
            position,
            orientation,
        }
    }
}

/// Separating-axis test of two oriented boxes (half extents `ea`, `eb`, rotation matrices
/// `ra`, `rb` whose columns are the box axes, centre offset `t = c_b − c_a`). `true` when a
/// separating axis exists (the boxes, hence the bodies, are apart).
pub fn obb_separated(ea: V3, ra: &Mat3, eb: V3, rb: &Mat3, t: V3) -> bool {
    // R = raᵀ rb, T in a's frame.
    let mut r = Mat3::ZERO;
    for i in 0..3 {
        for j in 0..3 {
            r.m[i][j] = ra.col(i).dot(rb.col(j));
        }
    }
    obb_separated_rel(ea, eb, &r, ra.tmul_vec(t))
}

/// [`obb_separated`] with `r = raᵀ rb` (B's axes in A's frame) and `t` in A's frame.
fn obb_separated_rel(ea: V3, eb: V3, rm: &Mat3, t: V3) -> bool {
    let ea = ea.to_array();
    let eb = eb.to_array();
    let r = &rm.m;
    let mut ar = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            ar[i][j] = r[i][j].abs() + 1e-12;
        }
    }
    let tt = t.to_array();
    for i in 0..3 {
        let rb_ = eb[0] * ar[i][0] + eb[1] * ar[i][1] + eb[2] * ar[i][2];
        if tt[i].abs() > ea[i] + rb_ {
            return true;
        }
    }
    for j in 0..3 {
        let ra_ = ea[0] * ar[0][j] + ea[1] * ar[1][j] + ea[2] * ar[2][j];
        let tj = tt[0] * r[0][j] + tt[1] * r[1][j] + tt[2] * r[2][j];
        if tj.abs() > ra_ + eb[j] {
            return true;
        }
    }
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let ra_ = ea[i1] * ar[i2][j] + ea[i2] * ar[i1][j];
            let rb_ = eb[j1] * ar[i][j2] + eb[j2] * ar[i][j1];
            let tl = (tt[i2] * r[i1][j] - tt[i1] * r[i2][j]).abs();
            if tl > ra_ + rb_ {
                return true;
            }
        }
    }
    false
}

// ---------------------------------------------------------------------------------------------
// Pair contact

/// Solver tolerance and iteration cap (a scene parameter: the speed/accuracy knob).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SqParams {
    /// Convergence when the scaled residual `L|∇Φ_A + λ∇Φ_B| + |Φ_A − Φ_B|` is below `tol`
    /// (L = mean bounding radius); also the tolerance of the 1-D surface solves in Φ.
    /// Default 1e-12.
    pub tol: f64,
    /// Newton iterations at most per attempt (warm, then cold). Default 40.
    pub max_iter: u32,
    /// Which curvature gives the Hertz radius.
    pub curvature: CurvatureRadius,
    /// Cap of a curvature radius, as a multiple of the body's bounding radius (where the
    /// surface is flat the radius is infinite). Default 10.
    pub radius_cap: f64,
    /// Contact reuse in the World (a speed/accuracy knob; 0 = off, the default): a pair in
    /// contact keeps its last solved geometry — the two surface points and the normal, in
    /// the bodies' frames — and later steps move it with the bodies instead of solving again,
    /// until the relative displacement of the surface points or the turn between the two
    /// bodies' copies of the normal exceeds `reuse` (a fraction of the smaller bounding
    /// radius, resp. radians). The overlap error is then about `reuse × overlap + reuse² ×`
    /// the bounding radius (measured: `tests/superquadric.rs`, contact reuse); see
    /// [`SqReuse`]. Not used by [`sq_pair`] itself.
    #[cfg_attr(feature = "serde", serde(default))]
    pub reuse: f64,
}

impl Default for SqParams {
    fn default() -> Self {
        SqParams {
            tol: 1e-12,
            max_iter: 40,
            curvature: CurvatureRadius::Gaussian,
            radius_cap: 10.0,
            reuse: 0.0,
        }
    }
}

impl SqParams {
    /// Checked parameters: `tol` in (0, 1e-2], `max_iter` in 1 ..= 1000, `radius_cap` in
    /// 1 ..= 1e6 (multiples of the bounding radius).
    pub fn new(
        tol: f64,
        max_iter: u32,
        curvature: CurvatureRadius,
        radius_cap: f64,
    ) -> Result<SqParams> {
        in_range(
            "superquadric curvature radius cap",
            radius_cap,
            1.0,
            1e6,
            "1 ..= 1e6 bounding radii",
        )?;
        in_range("superquadric solver tolerance", tol, 0.0, 1e-2, "(0, 1e-2]")?;
        if tol <= 0.0 {
            return Err(Error::InvalidParameter {
                what: "superquadric solver tolerance",
                value: tol,
                valid: "(0, 1e-2]",
            });
        }
        if max_iter == 0 || max_iter > 1000 {
            return Err(Error::InvalidParameter {
                what: "superquadric solver iteration cap",
                value: max_iter as f64,
                valid: "1 ..= 1000",
            });
        }
        Ok(SqParams {
            tol,
            max_iter,
            curvature,
            radius_cap,
            reuse: 0.0,
        })
    }

    /// The same parameters with contact reuse `reuse` in `0 ..= 0.01` (0: off; see
    /// [`SqParams::reuse`]).
    pub fn with_reuse(self, reuse: f64) -> Result<SqParams> {
        in_range("superquadric contact reuse", reuse, 0.0, 0.01, "0 ..= 0.01")?;
        Ok(SqParams { reuse, ..self })
    }
}

/// Warm start: the previous step's midway point and multiplier. The point is kept relative to
/// A's centre in **A's body frame** (A is the first body of [`sq_pair`]), so a common
/// translation or rotation of the pair between steps does not move it; the caller keeps the
/// pair's order fixed from step to step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Warm {
    /// Midway point `R_Aᵀ (X₀ − c_A)`.
    pub x0_a: V3,
    /// Multiplier λ (`∇Φ_A = −λ ∇Φ_B` at X₀).
    pub lambda: f64,
}

/// Outcome kind of a pair or wall detection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SqStatus {
    /// Apart: rejected by the bounding-sphere or box pre-check (no solve).
    SeparatedPrecheck,
    /// Apart: the solve converged with common level `s ≥ 1`.
    Separated,
    /// Apart, proven without a solve by a separating plane from the gradients at the warm-start
    /// point (see [`sq_pair`]); the warm data is passed on unchanged and `level` is a lower
    /// bound (> 1) of the common level.
    SeparatedWarm,
    /// In contact (converged).
    Contact,
    /// The solver did not converge within the cap (or hit a singular system, or the centres
    /// coincide): no contact is reported; the caller must count this.
    NotConverged,
}

/// A detected contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqContact {
    /// Overlap `|p_A − p_B|` (> 0).
    pub overlap: f64,
    /// Unit normal from A towards B (world).
    pub normal: V3,
    /// Contact point: midway between the surface points.
    pub point: V3,
    /// Surface point of A (inside B) and of B (inside A).
    pub point_a: V3,
    pub point_b: V3,
    /// Curvature radii at the surface points and `R* = R_A R_B/(R_A + R_B)`.
    pub radius_a: f64,
    pub radius_b: f64,
    pub radius_eff: f64,
}

/// A solved contact kept for reuse (see [`SqParams::reuse`]): the two surface points as
/// material points of their bodies, the normal as seen by each body, the overlap and `R*` of
/// the solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqReuse {
    pub overlap: f64,
    /// `R*` of the solve (0 when it computed none).
    pub radius_eff: f64,
    /// A's surface point, from A's centre, in A's frame; B's in B's frame.
    pub point_a: V3,
    pub point_b: V3,
    /// The normal (A towards B) in A's frame and in B's frame.
    pub normal_a: V3,
    pub normal_b: V3,
}

/// Values of [`SqReuse::to_slice`].
pub const SQ_REUSE_LEN: usize = 14;

impl SqReuse {
    /// Keep the contact `c` solved at the poses `a`, `b`.
    pub fn new(c: &SqContact, a: &Pose, b: &Pose) -> SqReuse {
        let (qa, qb) = (a.orientation, b.orientation);
        SqReuse {
            overlap: c.overlap,
            radius_eff: if c.radius_eff.is_finite() {
                c.radius_eff
            } else {
                0.0
            },
            point_a: qa.rotate_inv(c.point_a - a.position),
            point_b: qb.rotate_inv(c.point_b - b.position),
            normal_a: qa.rotate_inv(c.normal),
            normal_b: qb.rotate_inv(c.normal),
        }
    }

    /// The kept contact moved to the poses `a`, `b`: the surface points moved with their
    /// bodies, the normal the mean of the bodies' copies, the overlap the points' separation
    /// along it, the contact point midway. `None` (solve again) when the points' separation,
    /// seen from A, has moved by more than `len` since the solve, the two copies of the normal
    /// differ by more than `turn`, or the moved overlap is not positive. The surface points are
    /// where the two surfaces are nearly parallel, so moving them with the bodies follows the
    /// overlap's change to first order up to a part proportional to the overlap itself: after
    /// a relative motion `h` (shift `h L`, turn `h`) the moved overlap is within about
    /// `h δ + h² L` of a fresh solve (measured over random pairs of four shapes, constant
    /// ≤ 1.3), the normal within about `5 h`; `radius_a`, `radius_b` are NaN (not recomputed)
    /// and `radius_eff` the solve's (0 if it computed none).
    pub fn moved(&self, a: &Pose, b: &Pose, len: f64, turn: f64) -> Option<SqContact> {
        let (qa, qb) = (a.orientation, b.orientation);
        let xa = a.position + qa.rotate(self.point_a);
        let xb = b.position + qb.rotate(self.point_b);
        let na = qa.rotate(self.normal_a);
        let nb = qb.rotate(self.normal_b);
        let drift = qa.rotate_inv(xa - xb) - self.normal_a * self.overlap;
        if !(drift.norm2() <= len * len && (na - nb).norm2() <= turn * turn) {
            return None;
        }
        let s = na + nb;
        let n = s * (1.0 / s.norm());
        let overlap = (xa - xb).dot(n);
        if overlap.is_nan() || overlap <= 0.0 {
            return None;
        }
        Some(SqContact {
            overlap,
            normal: n,
            point: (xa + xb) * 0.5,
            point_a: xa,
            point_b: xb,
            radius_a: f64::NAN,
            radius_b: f64::NAN,
            radius_eff: self.radius_eff,
        })
    }

    /// The record as [`SQ_REUSE_LEN`] values.
    pub fn to_slice(&self, r: &mut [f64]) {
        r[0] = self.overlap;
        r[1] = self.radius_eff;
        for (k, v) in [self.point_a, self.point_b, self.normal_a, self.normal_b]
            .into_iter()
            .enumerate()
        {
            r[2 + 3 * k] = v.x;
            r[3 + 3 * k] = v.y;
            r[4 + 3 * k] = v.z;
        }
    }

    /// The record from [`SQ_REUSE_LEN`] values.
    pub fn from_slice(r: &[f64]) -> SqReuse {
        let v = |k: usize| V3::new(r[2 + 3 * k], r[3 + 3 * k], r[4 + 3 * k]);
        SqReuse {
            overlap: r[0],
            radius_eff: r[1],
            point_a: v(0),
            point_b: v(1),
            normal_a: v(2),
            normal_b: v(3),
        }
    }
}

/// Result of [`sq_pair`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqOutcome {
    pub status: SqStatus,
    pub contact: Option<SqContact>,
    /// Newton iterations (all attempts) plus 1-D solve iterations.
    pub iterations: u32,
    /// Whether a restart was needed: the warm start failed (then the cold start ran), or the
    /// cold start failed (then the support-point start ran, with 3× the iteration cap).
    pub restarted: bool,
    /// Warm-start data for the next step (valid unless `SeparatedPrecheck`/`NotConverged`;
    /// for `SeparatedWarm` the warm start that was passed in).
    pub warm: Warm,
    /// Common gauge level `s` at the midway point (< 1 in contact).
    pub level: f64,
}

/// The pair in A's body frame: A at the origin with identity axes, B at `c` with axes the
/// columns of `r` (`r = R_Aᵀ R_B`). Every evaluation of B transforms the point into B's frame
/// (`rᵀ(x − c)`) and the gradient back (`r g`); A needs no transform.
struct Pair<'a> {
    a: &'a Superquadric,
    b: &'a Superquadric,
    r: Mat3,
    c: V3,
}

/// An evaluation of one body at a point of A's frame: the body-frame evaluation and the
/// gradient in A's frame.
#[derive(Clone, Copy)]
struct Side {
    e: Ev,
    g: V3,
}

impl Pair<'_> {
    #[inline(always)]
    fn ev_a(&self, x: V3) -> Side {
        let e = self.a.ev(x);
        Side { e, g: e.grad }
    }
    #[inline(always)]
    fn ev_b(&self, x: V3) -> Side {
        let e = self.b.ev(self.r.tmul_vec(x - self.c));
        Side {
            e,
            g: self.r.mul_vec(e.grad),
        }
    }
    #[inline]
    fn hess_a(&self, s: &Side) -> Sym3 {
        s.e.hess_body()
    }
    #[inline]
    fn hess_b(&self, s: &Side) -> Sym3 {
        s.e.hess_rot(&self.r, s.g)
    }
}

/// Solve the 4×4 system `a x = b` by Gaussian elimination with partial pivoting (one
/// reciprocal per pivot, used for the elimination and the back substitution).
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    let mut inv = [0.0; 4];
    for col in 0..4 {
        let mut piv = col;
        let mut best = a[col][col].abs();
        for r in col + 1..4 {
            if a[r][col].abs() > best {
                best = a[r][col].abs();
                piv = r;
            }
        }
        if best.is_nan() || best <= 1e-300 {
            return None;
        }
        if piv != col {
            a.swap(col, piv);
            b.swap(col, piv);
        }
        inv[col] = 1.0 / a[col][col];
        for r in col + 1..4 {
            let f = a[r][col] * inv[col];
            for c in col + 1..4 {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 4];
    for r in (0..4).rev() {
        let mut s = b[r];
        for c in r + 1..4 {
            s -= a[r][c] * x[c];
        }
        x[r] = s * inv[r];
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Newton on the midway-point system from `(x, lam)` with the evaluations `(ea, eb)` there
/// (A's frame); returns the solution and iterations, or `None` with the iterations spent.
/// Trial points are evaluated with the Hessian in factored form ([`Ev`]); it is assembled
/// only for the next Jacobian, so the converged point costs no Hessian.
#[allow(clippy::too_many_arguments)]
fn midway_newton(
    pr: &Pair,
    mut x: V3,
    mut lam: f64,
    mut ea: Side,
    mut eb: Side,
    len: f64,
    p: &SqParams,
    cap: u32,
) -> (Option<Midway>, u32) {
    let merit = |ea: &Side, eb: &Side, lam: f64| -> f64 {
        let r1 = (ea.g + eb.g * lam).norm() * len;
        let r2 = ea.e.phi - eb.e.phi;
        r1 * r1 + r2 * r2
    };
    let mut m = merit(&ea, &eb, lam);
    let tol2 = p.tol * p.tol;
    let mut it = 0u32;
    while it < cap {
        if m <= tol2 {
            return (Some(Midway { x, lam, ea, eb }), it);
        }
        it += 1;
        let h = pr.hess_a(&ea).add_scaled(lam, pr.hess_b(&eb)).0;
        let (ga, gb) = (ea.g, eb.g);
        let dg = ga - gb;
        let jm = [
            [h[0], h[3], h[4], gb.x],
            [h[3], h[1], h[5], gb.y],
            [h[4], h[5], h[2], gb.z],
            [dg.x, dg.y, dg.z, 0.0],
        ];
        let r1 = ga + gb * lam;
        let rhs = [-r1.x, -r1.y, -r1.z, -(ea.e.phi - eb.e.phi)];
        let Some(d) = solve4(jm, rhs) else {
            return (None, it);
        };
        let mut dx = V3::new(d[0], d[1], d[2]);
        let mut dl = d[3];
        // Safeguard: step at most one body size.
        let dn = dx.norm();
        if dn > len {
            let s = len / dn;
            dx *= s;
            dl *= s;
        }
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let ln = lam + alpha * dl;
            if ln > 0.0 {
                let xn = x + dx * alpha;
                let ea1 = pr.ev_a(xn);
                let eb1 = pr.ev_b(xn);
                let m1 = merit(&ea1, &eb1, ln);
                if m1 < m || m1 <= tol2 {
                    x = xn;
                    lam = ln;
                    ea = ea1;
                    eb = eb1;
                    m = m1;
                    accepted = true;
                    break;
                }
            }
            alpha *= 0.5;
        }
        if !accepted {
            return (None, it);
        }
    }
    if m <= tol2 {
        (Some(Midway { x, lam, ea, eb }), it)
    } else {
        (None, it)
    }
}

/// A converged midway point (A's frame) with the evaluations there.
struct Midway {
    x: V3,
    lam: f64,
    ea: Side,
    eb: Side,
}

/// Exponent of the smooth-max pre-solve.
const SMOOTH_P: f64 = 8.0;

/// Globally convergent pre-solve for the fallback: minimise the convex `Ψ = Φ_A^P + Φ_B^P`
/// (P = 8) by Newton with a regularised Hessian, steepest descent when that is no descent
/// direction, and an Armijo line search on Ψ. Its minimiser has opposite gradients (the normal
/// condition of the midway point) with `λ = (Φ_B/Φ_A)^(P−1)` and `Φ_A ≈ Φ_B`; the midway-point
/// Newton then converges from there. Returns the point and `λ`, and the iterations.
fn smooth_max_presolve(pr: &Pair, mut x: V3, len: f64, cap: u32) -> (Option<(V3, f64)>, u32) {
    let pp = SMOOTH_P;
    let ip = Some(SMOOTH_P as u32);
    let im1 = Some(SMOOTH_P as u32 - 1);
    let im2 = Some(SMOOTH_P as u32 - 2);
    let psi_at = |x: V3| -> f64 {
        let pa = pr.ev_a(x).e.phi;
        let pb = pr.ev_b(x).e.phi;
        powr(pa, pp, ip) + powr(pb, pp, ip)
    };
    let mut it = 0u32;
    while it < cap {
        it += 1;
        let sa = pr.ev_a(x);
        let sb = pr.ev_b(x);
        let (pa, ga, ha) = (sa.e.phi, sa.g, pr.hess_a(&sa).to_mat3());
        let (pb, gb, hb) = (sb.e.phi, sb.g, pr.hess_b(&sb).to_mat3());
        let psi = powr(pa, pp, ip) + powr(pb, pp, ip);
        let wa = pp * powr(pa, pp - 1.0, im1);
        let wb = pp * powr(pb, pp - 1.0, im1);
        let va = pp * (pp - 1.0) * powr(pa, pp - 2.0, im2);
        let vb = pp * (pp - 1.0) * powr(pb, pp - 2.0, im2);
        let grad = ga * wa + gb * wb;
        let gv = [ga.x, ga.y, ga.z];
        let hv = [gb.x, gb.y, gb.z];
        let mut h = Mat3::ZERO;
        for i in 0..3 {
            for j in 0..3 {
                h.m[i][j] =
                    wa * ha.m[i][j] + va * gv[i] * gv[j] + wb * hb.m[i][j] + vb * hv[i] * hv[j];
            }
        }
        let tr = h.m[0][0] + h.m[1][1] + h.m[2][2];
        for i in 0..3 {
            h.m[i][i] += 1e-9 * tr + 1e-300;
        }
        let mut d = match h.solve(-grad) {
            Some(d) if d.dot(grad) < 0.0 => d,
            _ => -grad * (len * len / math::max(psi, 1e-300)),
        };
        let dn = d.norm();
        if dn > len {
            d *= len / dn;
        }
        let slope = d.dot(grad);
        if d.norm() <= 1e-9 * len {
            return (Some((x, powr(pb / pa, pp - 1.0, im1))), it);
        }
        let mut alpha = 1.0;
        let mut moved = false;
        for _ in 0..40 {
            let xn = x + d * alpha;
            if psi_at(xn) <= psi + 1e-4 * alpha * slope {
                x = xn;
                moved = true;
                break;
            }
            alpha *= 0.5;
        }
        if !moved {
            // No further decrease possible at this precision: take the point as it is.
            return (Some((x, powr(pb / pa, pp - 1.0, im1))), it);
        }
    }
    (None, it)
}

/// Solve `Φ(x0 + t dir) = 1` (body frame of `body`) for `t ∈ (0, t_hi]` (Φ(x0) < 1,
/// Φ(x0 + t_hi dir) ≥ 1) by Newton with bisection safeguard, from `t0` (a guess; outside the
/// bracket the midpoint is used). Returns `t`, the evaluation at `x0 + t dir` (for the
/// curvature) and the iterations. With `predicted`, a Newton step whose second-order
/// remainder `½ Φ'' δ²` (Φ'' from the evaluation before the step) is below `tol/10` is
/// accepted without evaluating its end point (the returned evaluation is then the one before
/// the step, off the surface by δ: not for the curvature).
fn surface_along(
    body: &Superquadric,
    x0: V3,
    dir: V3,
    t_hi: f64,
    t0: f64,
    p: &SqParams,
    predicted: bool,
) -> (Option<(f64, Ev)>, u32) {
    let (mut lo, mut hi) = (0.0, t_hi);
    let mut t = if t0 > 0.0 && t0 < t_hi {
        t0
    } else {
        0.5 * t_hi
    };
    let cap = p.max_iter.saturating_mul(3).max(60);
    let mut it = 0;
    while it < cap {
        it += 1;
        let e = body.ev(x0 + dir * t);
        let h = e.phi - 1.0;
        if h.abs() <= p.tol {
            return (Some((t, e)), it);
        }
        if h < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let dh = e.grad.dot(dir);
        let tn = if dh > 0.0 { t - h / dh } else { f64::NAN };
        if tn > lo && tn < hi {
            if predicted {
                let dt = tn - t;
                if 0.5 * e.quad_body(dir).abs() * dt * dt <= 0.1 * p.tol {
                    return (Some((tn, e)), it);
                }
            }
            t = tn;
        } else {
            t = 0.5 * (lo + hi);
        }
        if hi - lo <= 1e-15 * t_hi {
            return (Some((t, body.ev(x0 + dir * t))), it);
        }
    }
    (None, it)
}

/// First guess of the surface crossing along `dir` from a point with gauge `phi < 1`, slope
/// `gd = ∇Φ·dir > 0` and curvature `hd = dirᵀ H dir ≥ 0`: the root of the quadratic model
/// `phi + gd t + ½ hd t² = 1` (in the cancellation-free form).
#[inline]
fn quadratic_guess(phi: f64, gd: f64, hd: f64) -> f64 {
    let r = 1.0 - phi;
    let hd = math::max(hd, 0.0);
    2.0 * r / (gd + math::sqrt(gd * gd + 2.0 * hd * r))
}

/// Largest `v·y` over the ball `|y| ≤ rr` cut by the half-space `e·y ≤ h` (`v`, `e` unit,
/// `h > 0`): the ball's support `rr` if that point is in the half-space, else the maximum on
/// the cutting disc, `h cos θ + sin θ √(rr² − h²)`.
#[inline]
fn ball_cut_support(v: V3, e: V3, h: f64, rr: f64) -> f64 {
    let ct = v.dot(e);
    if rr * ct <= h {
        rr
    } else {
        let st = math::sqrt(math::max(1.0 - ct * ct, 0.0));
        h * ct + st * math::sqrt(math::max(rr * rr - h * h, 0.0))
    }
}

/// Separation test at the warm-start point (A's frame, A at the origin, B at `c`). For a gauge
/// Φ with unit body K, `∇Φ(x)·y ≤ Φ(y)` for every `y` (convexity and `∇Φ(x)·x = Φ(x)`), so
/// K lies in the half-space `∇Φ(x)·y ≤ 1` for **any** x: A ⊂ {g_A·y ≤ 1} ∩ ball(0, r_A),
/// B ⊂ {g_B·(y − c) ≤ 1} ∩ ball(c, r_B). Along the unit normal of either plane (`ĝ_A`, `−ĝ_B`)
/// the extents of these two sets are closed forms ([`ball_cut_support`]); if they do not meet,
/// the bodies are apart, and since both sets scale about their centres, so are the bodies
/// scaled by any `s < d·c/(extents)`: returns that lower bound of the common level. Costs
/// nothing extra when it fails: the two evaluations are the warm Newton's first ones.
fn warm_plane_separation(ea: &Side, eb: &Side, c: V3, ra: f64, rb: f64) -> Option<f64> {
    let (na, nb) = (ea.g.norm(), eb.g.norm());
    if !(na > 0.0 && nb > 0.0 && na.is_finite() && nb.is_finite()) {
        return None;
    }
    let (ua, ub) = (ea.g * (1.0 / na), eb.g * (1.0 / nb));
    let (ha, hb) = (1.0 / na, 1.0 / nb);
    let mut best = 0.0;
    for d in [ua, -ub] {
        let gap = d.dot(c);
        // A's extent along d, B's along −d (about their centres).
        let ext = ball_cut_support(d, ua, ha, ra) + ball_cut_support(-d, ub, hb, rb);
        if ext > 0.0 && gap > ext * (1.0 + 1e-12) {
            best = math::max(best, gap / ext);
        }
    }
    if best > 1.0 {
        Some(best)
    } else {
        None
    }
}

/// Contact detection between superquadric `a` at `pa` and `b` at `pb` (see the module docs).
/// `warm`: the previous step's midway point and multiplier, if any. With a warm start, the
/// pair is first tested for a separating plane built from the gradients at the warm point
/// (`SqStatus::SeparatedWarm`, no solve); otherwise the warm Newton starts from the same two
/// evaluations.
pub fn sq_pair(
    a: &Superquadric,
    pa: &Pose,
    b: &Superquadric,
    pb: &Pose,
    warm: Option<Warm>,
    p: &SqParams,
) -> SqOutcome {
    let none = |status, it, warm, level| SqOutcome {
        status,
        contact: None,
        iterations: it,
        restarted: false,
        warm,
        level,
    };
    let t = pb.position - pa.position;
    let d = t.norm();
    let (ra, rb) = (a.bounding_radius(), b.bounding_radius());
    let zero_warm = Warm {
        x0_a: V3::ZERO,
        lambda: 1.0,
    };
    if d.is_nan() || d <= 0.0 {
        // Coincident (or non-finite) centres: the midway point is undefined; counted.
        return none(SqStatus::NotConverged, 0, zero_warm, f64::NAN);
    }
    if d >= ra + rb {
        return none(SqStatus::SeparatedPrecheck, 0, zero_warm, f64::INFINITY);
    }
    let ma = pa.orientation.to_matrix();
    let mb = pb.orientation.to_matrix();
    // B in A's frame.
    let mut r = Mat3::ZERO;
    for i in 0..3 {
        for j in 0..3 {
            r.m[i][j] = ma.col(i).dot(mb.col(j));
        }
    }
    let c = ma.tmul_vec(t);
    if obb_separated_rel(a.obb_half_extents(), b.obb_half_extents(), &r, c) {
        return none(SqStatus::SeparatedPrecheck, 0, zero_warm, f64::INFINITY);
    }
    let pr = Pair { a, b, r, c };
    let len = 0.5 * (ra + rb);
    let mut iters = 0u32;
    let mut restarted = false;
    let mut sol = None;
    // Two spheres: the cold start is exact, a warm start can only cost iterations.
    let warm = if a.is_sphere() && b.is_sphere() {
        None
    } else {
        warm
    };
    if let Some(w) = warm {
        if w.x0_a.is_finite() && w.lambda > 0.0 && w.lambda.is_finite() {
            let x = w.x0_a;
            let (ea, eb) = (pr.ev_a(x), pr.ev_b(x));
            if let Some(lb) = warm_plane_separation(&ea, &eb, c, ra, rb) {
                return none(SqStatus::SeparatedWarm, 0, w, lb);
            }
            let (s, it) = midway_newton(&pr, x, w.lambda, ea, eb, len, p, p.max_iter);
            iters += it;
            sol = s;
            restarted = sol.is_none();
        }
    }
    // The cold point: on the centre line where both gauges are equal.
    let cold_point = || {
        let u = c * (1.0 / d);
        let la = 1.0 / a.gauge(u);
        let lb = 1.0 / b.gauge(r.tmul_vec(-u));
        u * (d * la / (la + lb))
    };
    if sol.is_none() {
        let x = cold_point();
        let (ea, eb) = (pr.ev_a(x), pr.ev_b(x));
        let lam = ea.e.grad.norm() / eb.e.grad.norm();
        let (s, it) = midway_newton(&pr, x, lam, ea, eb, len, p, p.max_iter);
        iters += it;
        sol = s;
    }
    if sol.is_none() {
        // Fallback 1: the smooth-max pre-solve from the cold point, then the midway Newton.
        let (pre, it) = smooth_max_presolve(&pr, cold_point(), len, p.max_iter.saturating_mul(3));
        iters += it;
        if let Some((x, lam)) = pre {
            if lam > 0.0 && lam.is_finite() {
                let (s, it) =
                    midway_newton(&pr, x, lam, pr.ev_a(x), pr.ev_b(x), len, p, p.max_iter);
                iters += it;
                sol = s;
            }
        }
        restarted = true;
    }
    if sol.is_none() {
        // Fallback 2: start between the support points of A and B along the centre line, with
        // three times the iteration cap.
        let u = c * (1.0 / d);
        let sa = a.support(u);
        let sb = c + r.mul_vec(b.support(r.tmul_vec(-u)));
        let x = (sa + sb) * 0.5;
        let (ea, eb) = (pr.ev_a(x), pr.ev_b(x));
        let lam = ea.e.grad.norm() / eb.e.grad.norm();
        if lam > 0.0 && lam.is_finite() {
            let (s, it) = midway_newton(&pr, x, lam, ea, eb, len, p, p.max_iter.saturating_mul(3));
            iters += it;
            sol = s;
        }
        restarted = true;
    }
    let Some(mw) = sol else {
        return SqOutcome {
            status: SqStatus::NotConverged,
            contact: None,
            iterations: iters,
            restarted,
            warm: zero_warm,
            level: f64::NAN,
        };
    };
    let (x0, ea, eb) = (mw.x, mw.ea, mw.eb);
    let w = Warm {
        x0_a: x0,
        lambda: mw.lam,
    };
    let level = 0.5 * (ea.e.phi + eb.e.phi);
    if level >= 1.0 {
        let mut o = none(SqStatus::Separated, iters, w, level);
        o.restarted = restarted;
        return o;
    }
    let (Some(na), Some(nb)) = (ea.g.normalized(), eb.g.normalized()) else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    let Some(n) = (na - nb).normalized() else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    // Surface points along x0 ± t n, each solved in its own body frame from the quadratic
    // model of Φ at x0 (gradient and Hessian known there).
    let ta0 = quadratic_guess(ea.e.phi, ea.g.dot(n), ea.e.quad_body(n));
    let skip = p.curvature == CurvatureRadius::Skip;
    let (sa, ia) = surface_along(a, x0, n, x0.norm() + ra, ta0, p, skip);
    let xb0 = r.tmul_vec(x0 - c);
    let nb_body = r.tmul_vec(-n);
    let tb0 = quadratic_guess(eb.e.phi, eb.e.grad.dot(nb_body), eb.e.quad_body(nb_body));
    let (sb, ib) = surface_along(b, xb0, nb_body, xb0.norm() + rb, tb0, p, skip);
    iters += ia + ib;
    let (Some((ta, sfa)), Some((tb, sfb))) = (sa, sb) else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    let radius_a = sfa.curvature_radius(p.curvature, p.radius_cap * ra);
    let radius_b = sfb.curvature_radius(p.curvature, p.radius_cap * rb);
    // Back to the world frame.
    let point_a = pa.position + ma.mul_vec(x0 + n * ta);
    let point_b = pa.position + ma.mul_vec(x0 - n * tb);
    SqOutcome {
        status: SqStatus::Contact,
        contact: Some(SqContact {
            overlap: ta + tb,
            normal: ma.mul_vec(n),
            point: (point_a + point_b) * 0.5,
            point_a,
            point_b,
            radius_a,
            radius_b,
            radius_eff: radius_a * radius_b / (radius_a + radius_b),
        }),
        iterations: iters,
        restarted,
        warm: w,
        level,
    }
}

// ---------------------------------------------------------------------------------------------
// Walls

/// A superquadric–wall contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqWallContact {
    /// Overlap (> 0).
    pub overlap: f64,
    /// Unit normal from the particle towards the wall.
    pub normal: V3,
    /// Contact point: midway between the deepest particle point and the wall surface.
    pub point: V3,
    /// Deepest point of the particle.
    pub point_particle: V3,
    /// Curvature radius of the particle there (the Hertz radius against a flat wall).
    pub radius: f64,
}

/// Superquadric against the plane through `p0` with unit normal `n` pointing to the side where
/// the particle is. Closed form: the deepest point is the support point along `−n`. Returns
/// `None` when apart.
pub fn sq_plane(
    sq: &Superquadric,
    pose: &Pose,
    p0: V3,
    n: V3,
    p: &SqParams,
) -> Option<SqWallContact> {
    let h = (pose.position - p0).dot(n);
    if h >= sq.bounding_radius() {
        return None;
    }
    let dbody = pose.orientation.rotate_inv(-n);
    let sb = sq.support(dbody);
    let s = pose.position + pose.orientation.rotate(sb);
    let dist = (s - p0).dot(n);
    // Apart, or non-finite input (NaN compares false): no contact.
    if dist.is_nan() || dist >= 0.0 {
        return None;
    }
    let ov = -dist;
    Some(SqWallContact {
        overlap: ov,
        normal: -n,
        point: s + n * (0.5 * ov),
        point_particle: s,
        radius: sq.curvature_radius(sb, p.curvature, p.radius_cap),
    })
}

/// Which side of a cylinder wall the particle is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CylinderSide {
    /// Particle inside the cylinder (a container).
    Inside,
    /// Particle outside (a pillar).
    Outside,
}

/// Result of [`sq_cylinder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqCylinderOutcome {
    pub contact: Option<SqWallContact>,
    /// Fixed-point iterations used, plus the 1-D search's support evaluations if it ran.
    pub iterations: u32,
    /// Whether the deepest radial point was found: by the fixed point within the cap, or by
    /// the 1-D search after it (false only when that search met no finite value; then
    /// `contact` is `None`).
    pub converged: bool,
}

/// Superquadric against the infinite cylinder through `base` with unit `axis` and `radius`
/// (the caller handles the finite length through the contact point's axial coordinate).
/// The extreme radial point is found by the fixed-point iteration `e ← radial direction of
/// support(±e)`, started from the centre's radial direction: at its fixed point the support
/// direction equals the radial direction of the point, the optimality condition of the
/// farthest (inside) or nearest (outside) point to the axis. It converges when the particle
/// is small against the cylinder radius and its surface is curved; where it does not (the
/// flat faces of box-like bodies) a 1-D search over the radial direction — the maximum of
/// the body's radial extent, a continuous function of the direction's angle — finds the
/// point instead. `converged` is false only if that search gives no finite value.
#[allow(clippy::too_many_arguments)]
pub fn sq_cylinder(
    sq: &Superquadric,
    pose: &Pose,
    base: V3,
    axis: V3,
    radius: f64,
    side: CylinderSide,
    p: &SqParams,
) -> SqCylinderOutcome {
    let radial = |x: V3| -> V3 {
        let d = x - base;
        d - axis * d.dot(axis)
    };
    let rc = radial(pose.position);
    let rho_c = rc.norm();
    let rb = sq.bounding_radius();
    let out = |c, it, conv| SqCylinderOutcome {
        contact: c,
        iterations: it,
        converged: conv,
    };
    match side {
        CylinderSide::Inside if rho_c + rb <= radius => return out(None, 0, true),
        CylinderSide::Outside if rho_c - rb >= radius => return out(None, 0, true),
        _ => {}
    }
    let mut e = match rc.normalized() {
        Some(e) => e,
        None => axis.any_perpendicular(),
    };
    let sign = match side {
        CylinderSide::Inside => 1.0,
        CylinderSide::Outside => -1.0,
    };
    // Fixed point e ← radial direction of the support point in direction e. Its rate is
    // about (the body's local radius of curvature) / (cylinder radius), so it can fail on the
    // near-flat faces of box-like bodies; then the 1-D search below decides.
    let mut it = 0u32;
    let mut s = pose.position;
    let mut sb = V3::ZERO;
    let mut converged = false;
    while it < p.max_iter {
        it += 1;
        sb = sq.support(pose.orientation.rotate_inv(e * sign));
        s = pose.position + pose.orientation.rotate(sb);
        let Some(en) = radial(s).normalized() else {
            break;
        };
        let de = (en - e).norm();
        e = en;
        if de <= p.tol {
            converged = true;
            break;
        }
    }
    if !converged {
        // Fallback: for a unit u normal to the axis, g(u) = (support point along ±u − base)·u
        // is the largest (inside) or smallest (outside, by duality) radial extent of the body
        // along u, and the deepest radial point is the support point of the u maximising g.
        // g is continuous in the angle of u (the support function is), so samples and golden
        // section (to √tol, as `sq_circle`) find it where the fixed point cycles between the
        // corners of a flat face.
        let e1 = rc.normalized().unwrap_or_else(|| axis.any_perpendicular());
        let e2 = axis.cross(e1);
        let at = |t: f64| {
            let u = e1 * math::cos(t) + e2 * math::sin(t);
            let sb = sq.support(pose.orientation.rotate_inv(u * sign));
            (u, sb, pose.position + pose.orientation.rotate(sb))
        };
        let evals = core::cell::Cell::new(0u32);
        let neg_g = |t: f64| {
            evals.set(evals.get() + 1);
            let (u, _, x) = at(t);
            -(x - base).dot(u)
        };
        // The deepest point's radial direction lies within the body's angular extent seen
        // from the axis (±asin(rb/ρ_c)); the whole circle if the body reaches over the axis.
        // RIM_SAMPLES samples of it, then golden section about each of the two best local
        // maxima among them (the corners of a flat face give nearly equal ones).
        const M: u32 = RIM_SAMPLES;
        let (lo, step, periodic) = if rho_c > rb {
            let half_angle = math::atan2(rb, math::sqrt(rho_c * rho_c - rb * rb));
            let w = math::min(1.2 * half_angle, 0.5 * math::PI);
            (-w, 2.0 * w / (M - 1) as f64, false)
        } else {
            (-math::PI, 2.0 * math::PI / M as f64, true)
        };
        let (t, v) = min_1d_two_best(neg_g, lo, step, periodic, math::sqrt(p.tol));
        it += evals.get();
        if !v.is_finite() {
            return out(None, it, false);
        }
        let (u, b, x) = at(t);
        e = u;
        sb = b;
        s = x;
        converged = true;
    }
    let rho = radial(s).norm();
    let ov = match side {
        CylinderSide::Inside => rho - radius,
        CylinderSide::Outside => radius - rho,
    };
    if ov <= 0.0 {
        return out(None, it, converged);
    }
    let normal = e * sign;
    out(
        Some(SqWallContact {
            overlap: ov,
            normal,
            point: s + normal * (-0.5 * ov),
            point_particle: s,
            radius: sq.curvature_radius(sb, p.curvature, p.radius_cap),
        }),
        it,
        converged,
    )
}

/// Samples of each bracketing pass of [`sq_circle`].
const RIM_SAMPLES: u32 = 24;
/// Golden-section steps of [`sq_circle`] at most per search (the bracket shrinks by 0.618
/// per step).
const RIM_MAX_STEPS: u32 = 100;

/// Minimum of `f` over `[lo, hi]`: `n` samples, then golden-section refinement between the
/// neighbours of the best sample until the bracket is shorter than `tol`. `periodic`: the
/// interval is one period (the neighbours of an end sample wrap round). Returns the argument
/// and the value (the best sample if nothing better is found).
fn min_1d(
    f: impl Fn(f64) -> f64,
    lo: f64,
    hi: f64,
    n: u32,
    periodic: bool,
    tol: f64,
) -> (f64, f64) {
    let m = if periodic { n } else { n - 1 };
    let step = (hi - lo) / m as f64;
    let at = |k: u32| lo + step * k as f64;
    let mut best = (0u32, f64::INFINITY);
    for k in 0..n {
        let v = f(at(k));
        if v < best.1 {
            best = (k, v);
        }
    }
    if !best.1.is_finite() {
        return (at(best.0), best.1);
    }
    let (mut a, mut b) = if periodic {
        (at(best.0) - step, at(best.0) + step)
    } else {
        (at(best.0.saturating_sub(1)), at((best.0 + 1).min(n - 1)))
    };
    let g = 0.5 * (math::sqrt(5.0) - 1.0);
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    let mut steps = 0;
    while b - a > tol && steps < RIM_MAX_STEPS {
        steps += 1;
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
    let (x, v) = if f1 <= f2 { (x1, f1) } else { (x2, f2) };
    if best.1 < v {
        (at(best.0), best.1)
    } else {
        (x, v)
    }
}

/// Minimum of `f` from `RIM_SAMPLES` samples `lo + k step` (`periodic`: the samples span one
/// period and the neighbours of an end sample wrap round), then golden section (`min_1d` on
/// the two neighbouring intervals) about each of the two lowest local minima among the
/// samples — for functions with nearly equal minima a few samples apart. Returns the argument
/// and the value (`+∞` when no sample is finite).
fn min_1d_two_best(
    f: impl Fn(f64) -> f64,
    lo: f64,
    step: f64,
    periodic: bool,
    tol: f64,
) -> (f64, f64) {
    const M: usize = RIM_SAMPLES as usize;
    let ang = |k: usize| lo + step * k as f64;
    let mut vals = [0.0f64; M];
    for (k, v) in vals.iter_mut().enumerate() {
        *v = f(ang(k));
    }
    let prev = |k: usize| if k == 0 { M - 1 } else { k - 1 };
    let next = |k: usize| if k == M - 1 { 0 } else { k + 1 };
    let mut peaks = [usize::MAX; 2];
    for k in 0..M {
        let lo_ok = (k == 0 && !periodic) || vals[k] <= vals[prev(k)];
        let hi_ok = (k == M - 1 && !periodic) || vals[k] <= vals[next(k)];
        if !(lo_ok && hi_ok && vals[k].is_finite()) {
            continue;
        }
        // Keep the two lowest, in order.
        let mut c = k;
        for slot in peaks.iter_mut() {
            if *slot == usize::MAX || vals[c] < vals[*slot] {
                core::mem::swap(slot, &mut c);
                if c == usize::MAX {
                    break;
                }
            }
        }
    }
    let (mut t, mut v) = (0.0, f64::INFINITY);
    for &k in peaks.iter().filter(|&&k| k != usize::MAX) {
        // The bracket between the neighbouring samples (across the seam when periodic).
        let (a, b) = if periodic {
            (ang(k) - step, ang(k) + step)
        } else {
            (ang(k.saturating_sub(1)), ang((k + 1).min(M - 1)))
        };
        let (tk, vk) = min_1d(&f, a, b, 3, false, tol);
        if vk < v {
            (t, v) = (tk, vk);
        }
    }
    (t, v)
}

/// Superquadric against a circle edge — the rim of a disk or an end of a finite cylinder:
/// centre `cc`, unit `axis` normal to the circle's plane, `radius`. Two 1-D searches
/// (`RIM_SAMPLES` = 24 samples, then golden section to `√tol` relative, enough for values
/// accurate to `tol` at a minimum):
/// 1. the edge point `q` deepest inside the body (smallest gauge Φ) on the arc inside the
///    bounding sphere; `None` if Φ(q) ≥ 1 (the edge misses the body);
/// 2. the direction `n` perpendicular to the edge's tangent at `q` that minimises the gap
///    `h(n) − (q − x)·n` (`h` the body's support function): the shortest translation, normal
///    to the edge, that frees the body from the edge taken as straight — exact for a straight
///    edge, and for a sphere against the circle.
///
/// The contact: overlap = that gap, normal `n` (particle → edge), contact point `q + n ov/2`,
/// the particle's deepest point = its support point in `n`, Hertz radius = the particle's
/// curvature radius there.
pub fn sq_circle(
    sq: &Superquadric,
    pose: &Pose,
    cc: V3,
    axis: V3,
    radius: f64,
    p: &SqParams,
) -> Option<SqWallContact> {
    let rb = sq.bounding_radius();
    let d = pose.position - cc;
    let s = d.dot(axis);
    let rv = d - axis * s;
    let rho = rv.norm();
    let dr = rho - radius;
    // Distance from the centre to the circle at least rb (or NaN): apart.
    let near = dr * dr + s * s < rb * rb;
    if !near || radius.is_nan() || radius <= 0.0 {
        return None;
    }
    let e1 = if rho > 0.0 {
        rv * (1.0 / rho)
    } else {
        axis.any_perpendicular()
    };
    let e2 = axis.cross(e1);
    // Half-angle of the arc inside the bounding sphere: |c(θ) − x|² < rb² ⇔ cos θ > k.
    let half = if rho > 0.0 {
        let k = (rho * rho + radius * radius + s * s - rb * rb) / (2.0 * rho * radius);
        if k <= -1.0 {
            math::PI
        } else {
            let k = math::min(k, 1.0);
            math::atan2(math::sqrt(1.0 - k * k), k)
        }
    } else {
        math::PI
    };
    let rt = math::sqrt(p.tol);
    let radial = |t: f64| e1 * math::cos(t) + e2 * math::sin(t);
    let rot = pose.orientation;
    let phi = |t: f64| sq.gauge(rot.rotate_inv(cc + radial(t) * radius - pose.position));
    let (t, f) = min_1d(phi, -half, half, RIM_SAMPLES, false, rt * rb / radius);
    if f.is_nan() || f >= 1.0 {
        return None;
    }
    let u = radial(t);
    let q = cc + u * radius;
    let qx = q - pose.position;
    // Directions normal to the edge's tangent (axis × u): n(ψ) = u cos ψ + axis sin ψ.
    let dir = |a: f64| u * math::cos(a) + axis * math::sin(a);
    let gap = |a: f64| {
        let n = dir(a);
        rot.rotate(sq.support(rot.rotate_inv(n))).dot(n) - qx.dot(n)
    };
    let (a, ov) = min_1d(gap, 0.0, 2.0 * math::PI, RIM_SAMPLES, true, rt);
    if ov.is_nan() || ov <= 0.0 {
        return None;
    }
    let normal = dir(a);
    let sb = sq.support(rot.rotate_inv(normal));
    Some(SqWallContact {
        overlap: ov,
        normal,
        point: q + normal * (0.5 * ov),
        point_particle: pose.position + rot.rotate(sb),
        radius: sq.curvature_radius(sb, p.curvature, p.radius_cap),
    })
}
