//! The superquadric pair solver as it was before the speed work of issue #5 (commit d67a3d6,
//! `core/src/shape/superquadric.rs`, `sq_pair` and its helpers), kept verbatim as a reference
//! and rewritten only to use the public API (`gauge_eval`, `gauge_grad`, `curvature_radius`,
//! `obb_separated`; `f64` methods for `math::`). Its warm start is the world-frame midway point
//! (`OldWarm`). Used by `tests/superquadric.rs` to check that the fast solver agrees with it.

#![allow(dead_code, clippy::needless_range_loop)]

use tsubu_core::rigid::Mat3;
use tsubu_core::shape::superquadric::{
    obb_separated, Pose, SqContact, SqParams, SqStatus, Superquadric,
};
use tsubu_core::V3;

/// Warm start of the old solver: the midway point in the world frame and the multiplier.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Warm {
    pub x0: V3,
    pub lambda: f64,
}

/// Result of [`old_sq_pair`] (the old `SqOutcome`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SqOutcome {
    pub status: SqStatus,
    pub contact: Option<SqContact>,
    pub iterations: u32,
    pub restarted: bool,
    pub warm: Warm,
    pub level: f64,
}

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
        None => x.powf(e),
    }
}

struct Body<'a> {
    sq: &'a Superquadric,
    c: V3,
    r: Mat3,
}

impl Body<'_> {
    #[inline]
    fn eval(&self, x: V3) -> (f64, V3, Mat3) {
        let e = self.sq.gauge_eval(self.r.tmul_vec(x - self.c));
        let g = self.r.mul_vec(e.grad);
        let h = self.r.matmul(&e.hess).matmul(&self.r.transpose());
        (e.phi, g, h)
    }
    #[inline]
    fn eval_g(&self, x: V3) -> (f64, V3) {
        let (phi, g) = self.sq.gauge_grad(self.r.tmul_vec(x - self.c));
        (phi, self.r.mul_vec(g))
    }
}

/// Solve the 4×4 system `a x = b` by Gaussian elimination with partial pivoting.
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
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
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..4 {
            let f = a[r][col] / a[col][col];
            for c in col..4 {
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
        x[r] = s / a[r][r];
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Newton on the midway-point system from `(x, lam)`; returns the solution and iterations, or
/// `None` with the iterations spent.
fn midway_newton(
    a: &Body,
    b: &Body,
    mut x: V3,
    mut lam: f64,
    len: f64,
    p: &SqParams,
) -> (Option<Midway>, u32) {
    let merit = |pa: f64, ga: V3, pb: f64, gb: V3, lam: f64| -> f64 {
        let r1 = (ga + gb * lam).norm() * len;
        let r2 = pa - pb;
        r1 * r1 + r2 * r2
    };
    let (mut pa, mut ga, mut ha) = a.eval(x);
    let (mut pb, mut gb, mut hb) = b.eval(x);
    let mut m = merit(pa, ga, pb, gb, lam);
    let tol2 = p.tol * p.tol;
    let mut it = 0u32;
    while it < p.max_iter {
        if m <= tol2 {
            return (
                Some(Midway {
                    x,
                    lam,
                    pa,
                    ga,
                    pb,
                    gb,
                }),
                it,
            );
        }
        it += 1;
        let mut jm = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                jm[i][j] = ha.m[i][j] + lam * hb.m[i][j];
            }
        }
        let gbv = gb.to_array();
        let dg = (ga - gb).to_array();
        for i in 0..3 {
            jm[i][3] = gbv[i];
            jm[3][i] = dg[i];
        }
        let r1 = ga + gb * lam;
        let rhs = [-r1.x, -r1.y, -r1.z, -(pa - pb)];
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
                let (pa1, ga1, ha1) = a.eval(xn);
                let (pb1, gb1, hb1) = b.eval(xn);
                let m1 = merit(pa1, ga1, pb1, gb1, ln);
                if m1 < m || m1 <= tol2 {
                    x = xn;
                    lam = ln;
                    pa = pa1;
                    ga = ga1;
                    ha = ha1;
                    pb = pb1;
                    gb = gb1;
                    hb = hb1;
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
        (
            Some(Midway {
                x,
                lam,
                pa,
                ga,
                pb,
                gb,
            }),
            it,
        )
    } else {
        (None, it)
    }
}

/// A converged midway point with the gauges and gradients there.
struct Midway {
    x: V3,
    lam: f64,
    pa: f64,
    ga: V3,
    pb: f64,
    gb: V3,
}

/// Exponent of the smooth-max pre-solve.
const SMOOTH_P: f64 = 8.0;

/// Globally convergent pre-solve for the fallback: minimise the convex `Ψ = Φ_A^P + Φ_B^P`
/// (P = 8) by Newton with a regularised Hessian, steepest descent when that is no descent
/// direction, and an Armijo line search on Ψ. Its minimiser has opposite gradients (the normal
/// condition of the midway point) with `λ = (Φ_B/Φ_A)^(P−1)` and `Φ_A ≈ Φ_B`; the midway-point
/// Newton then converges from there. Returns the point and `λ`, and the iterations.
fn smooth_max_presolve(
    a: &Body,
    b: &Body,
    mut x: V3,
    len: f64,
    cap: u32,
) -> (Option<(V3, f64)>, u32) {
    let pp = SMOOTH_P;
    let ip = Some(SMOOTH_P as u32);
    let im1 = Some(SMOOTH_P as u32 - 1);
    let im2 = Some(SMOOTH_P as u32 - 2);
    let psi_at = |x: V3| -> f64 {
        let (pa, _) = a.eval_g(x);
        let (pb, _) = b.eval_g(x);
        powr(pa, pp, ip) + powr(pb, pp, ip)
    };
    let mut it = 0u32;
    while it < cap {
        it += 1;
        let (pa, ga, ha) = a.eval(x);
        let (pb, gb, hb) = b.eval(x);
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
            _ => -grad * (len * len / f64::max(psi, 1e-300)),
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

/// Solve `Φ(x0 + t dir) = 1` for `t ∈ (0, t_hi]` (Φ(x0) < 1, Φ(x0 + t_hi dir) ≥ 1) by Newton
/// with bisection safeguard. Returns `t` and iterations.
fn surface_along(body: &Body, x0: V3, dir: V3, t_hi: f64, p: &SqParams) -> (Option<f64>, u32) {
    let (mut lo, mut hi) = (0.0, t_hi);
    let mut t = 0.0;
    let cap = p.max_iter.saturating_mul(3).max(60);
    let mut it = 0;
    while it < cap {
        it += 1;
        let (phi, g) = body.eval_g(x0 + dir * t);
        let h = phi - 1.0;
        if h.abs() <= p.tol {
            return (Some(t), it);
        }
        if h < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let dh = g.dot(dir);
        let tn = if dh > 0.0 { t - h / dh } else { f64::NAN };
        t = if tn > lo && tn < hi {
            tn
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1e-15 * t_hi {
            return (Some(t), it);
        }
    }
    (None, it)
}

/// Contact detection between superquadric `a` at `pa` and `b` at `pb` (see the module docs).
/// `warm`: the previous step's midway point and multiplier, if any.
pub fn old_sq_pair(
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
        x0: pa.position,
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
    if obb_separated(a.obb_half_extents(), &ma, b.obb_half_extents(), &mb, t) {
        return none(SqStatus::SeparatedPrecheck, 0, zero_warm, f64::INFINITY);
    }
    let ba = Body {
        sq: a,
        c: pa.position,
        r: ma,
    };
    let bb = Body {
        sq: b,
        c: pb.position,
        r: mb,
    };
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
        if w.x0.is_finite() && w.lambda > 0.0 && w.lambda.is_finite() {
            let (s, it) = midway_newton(&ba, &bb, w.x0, w.lambda, len, p);
            iters += it;
            sol = s;
            restarted = sol.is_none();
        }
    }
    if sol.is_none() {
        // Cold start: the point on the centre line where both gauges are equal.
        let u = t * (1.0 / d);
        let la = 1.0 / a.gauge(pa.orientation.rotate_inv(u));
        let lb = 1.0 / b.gauge(pb.orientation.rotate_inv(-u));
        let x = pa.position + u * (d * la / (la + lb));
        let (_, ga) = ba.eval_g(x);
        let (_, gb) = bb.eval_g(x);
        let lam = ga.norm() / gb.norm();
        let (s, it) = midway_newton(&ba, &bb, x, lam, len, p);
        iters += it;
        sol = s;
    }
    if sol.is_none() {
        // Fallback 1: the smooth-max pre-solve from the cold point, then the midway Newton.
        let u = t * (1.0 / d);
        let la = 1.0 / a.gauge(pa.orientation.rotate_inv(u));
        let lb = 1.0 / b.gauge(pb.orientation.rotate_inv(-u));
        let x = pa.position + u * (d * la / (la + lb));
        let (pre, it) = smooth_max_presolve(&ba, &bb, x, len, p.max_iter.saturating_mul(3));
        iters += it;
        if let Some((x, lam)) = pre {
            if lam > 0.0 && lam.is_finite() {
                let (s, it) = midway_newton(&ba, &bb, x, lam, len, p);
                iters += it;
                sol = s;
            }
        }
        restarted = true;
    }
    if sol.is_none() {
        // Fallback 2: start between the support points of A and B along the centre line, with
        // three times the iteration cap.
        let u = t * (1.0 / d);
        let sa = pa.position
            + pa.orientation
                .rotate(a.support(pa.orientation.rotate_inv(u)));
        let sb = pb.position
            + pb.orientation
                .rotate(b.support(pb.orientation.rotate_inv(-u)));
        let x = (sa + sb) * 0.5;
        let (_, ga) = ba.eval_g(x);
        let (_, gb) = bb.eval_g(x);
        let lam = ga.norm() / gb.norm();
        let p3 = SqParams {
            max_iter: p.max_iter.saturating_mul(3),
            ..*p
        };
        if lam > 0.0 && lam.is_finite() {
            let (s, it) = midway_newton(&ba, &bb, x, lam, len, &p3);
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
    let (x0, lam, phia, ga, phib, gb) = (mw.x, mw.lam, mw.pa, mw.ga, mw.pb, mw.gb);
    let w = Warm { x0, lambda: lam };
    let level = 0.5 * (phia + phib);
    if level >= 1.0 {
        let mut o = none(SqStatus::Separated, iters, w, level);
        o.restarted = restarted;
        return o;
    }
    let (Some(na), Some(nb)) = (ga.normalized(), gb.normalized()) else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    let Some(n) = (na - nb).normalized() else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    let (ta, ia) = surface_along(&ba, x0, n, (x0 - pa.position).norm() + ra, p);
    let (tb, ib) = surface_along(&bb, x0, -n, (x0 - pb.position).norm() + rb, p);
    iters += ia + ib;
    let (Some(ta), Some(tb)) = (ta, tb) else {
        return none(SqStatus::NotConverged, iters, zero_warm, level);
    };
    let point_a = x0 + n * ta;
    let point_b = x0 - n * tb;
    let radius_a = a.curvature_radius(
        pa.orientation.rotate_inv(point_a - pa.position),
        p.curvature,
        p.radius_cap,
    );
    let radius_b = b.curvature_radius(
        pb.orientation.rotate_inv(point_b - pb.position),
        p.curvature,
        p.radius_cap,
    );
    SqOutcome {
        status: SqStatus::Contact,
        contact: Some(SqContact {
            overlap: ta + tb,
            normal: n,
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
