//! Superquadrics (`tsubu_core::shape::superquadric`): volume and inertia (VALIDATION §5),
//! gauge derivatives, support and bounding sphere, pair contact (spheres exactly, symmetry,
//! warm start, random orientations against brute-force surface sampling, non-convergence
//! reported), plane and cylinder walls, edge circles (disk rims, cylinder ends).
use tsubu_core::rigid::Quat;
use tsubu_core::rng::Rng;
use tsubu_core::shape::superquadric::{
    beta_fn, ln_gamma, sq_circle, sq_cylinder, sq_pair, sq_plane, CurvatureRadius, CylinderSide,
    Pose, SqParams, SqReuse, SqStatus, Superquadric, Warm,
};
use tsubu_core::V3;

fn sgnpow(v: f64, e: f64) -> f64 {
    v.signum() * v.abs().powf(e)
}

/// Parametric surface samples (body frame), independent of the implicit function:
/// x = a C(η)^ε1 C(ω)^ε2, y = b C(η)^ε1 S(ω)^ε2, z = c S(η)^ε1 (ε1 = 2/n1, ε2 = 2/n2).
fn surface_samples(s: &Superquadric, m: usize) -> Vec<V3> {
    let h = s.half_axes();
    let (n1, n2) = s.exponents();
    let (e1, e2) = (2.0 / n1, 2.0 / n2);
    let pi = std::f64::consts::PI;
    let mut out = Vec::with_capacity(m * 2 * m);
    for i in 0..=m {
        let eta = -0.5 * pi + pi * i as f64 / m as f64;
        for j in 0..2 * m {
            let om = -pi + pi * j as f64 / m as f64;
            let ce = sgnpow(eta.cos().max(0.0), e1);
            out.push(V3::new(
                h.x * ce * sgnpow(om.cos(), e2),
                h.y * ce * sgnpow(om.sin(), e2),
                h.z * sgnpow(eta.sin(), e1),
            ));
        }
    }
    out
}

fn random_quat(rng: &mut Rng) -> Quat {
    loop {
        let q = Quat::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if q.norm2() > 0.05 && q.norm2() <= 1.0 {
            return q.normalized().unwrap();
        }
    }
}

#[test]
fn volumes_match_validation_table() {
    assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
    assert!((ln_gamma(0.01) - 4.599_479_878_042_022).abs() < 1e-12);
    assert!((beta_fn(0.5, 0.5) - std::f64::consts::PI).abs() < 1e-13);
    // VALIDATION §5, a = b = c = 1.
    for (n1, n2, v) in [
        (2.0, 2.0, 4.18879),
        (4.0, 4.0, 6.48199),
        (8.0, 8.0, 7.51670),
        (50.0, 2.0, 6.27527),
    ] {
        let s = Superquadric::new(1.0, 1.0, 1.0, n1, n2).unwrap();
        println!("n1 = {n1}, n2 = {n2}: V = {:.7}", s.volume());
        assert!(
            (s.volume() - v).abs() < 1e-5,
            "V({n1},{n2}) = {}",
            s.volume()
        );
    }
    let s = Superquadric::new(1.0, 2.0, 3.0, 2.0, 2.0).unwrap();
    assert!((s.volume() - 8.0 * std::f64::consts::PI).abs() < 1e-13);
}

/// Independent quadrature: midpoint grid over (x, y) with the exact z extent
/// z_max = c (1 − S^(n1/n2))^(1/n1), S = |x/a|^n2 + |y/b|^n2.
fn numeric_moments(s: &Superquadric, n: usize) -> (f64, V3) {
    let h = s.half_axes();
    let (n1, n2) = s.exponents();
    let (dx, dy) = (2.0 * h.x / n as f64, 2.0 * h.y / n as f64);
    let (mut v, mut jx, mut jy, mut jz) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let x = -h.x + (i as f64 + 0.5) * dx;
        for j in 0..n {
            let y = -h.y + (j as f64 + 0.5) * dy;
            let sx = (x / h.x).abs().powf(n2) + (y / h.y).abs().powf(n2);
            if sx >= 1.0 {
                continue;
            }
            let zm = h.z * (1.0 - sx.powf(n1 / n2)).powf(1.0 / n1);
            let l = 2.0 * zm;
            v += l;
            jx += x * x * l;
            jy += y * y * l;
            jz += 2.0 * zm * zm * zm / 3.0;
        }
    }
    let da = dx * dy;
    (v * da, V3::new(jx * da, jy * da, jz * da))
}

#[test]
fn inertia_closed_form_against_ellipsoid_and_quadrature() {
    // Ellipsoid: I = V (b² + c²)/5 etc.
    let e = Superquadric::new(1.0, 2.0, 3.0, 2.0, 2.0).unwrap();
    let v = e.volume();
    let i = e.inertia_per_density();
    for (got, want) in [
        (i.x, v * (4.0 + 9.0) / 5.0),
        (i.y, v * (1.0 + 9.0) / 5.0),
        (i.z, v * (1.0 + 4.0) / 5.0),
    ] {
        assert!(((got - want) / want).abs() < 1e-13, "{got} vs {want}");
    }
    for (a, b, c, n1, n2) in [
        (1.0, 1.0, 1.0, 8.0, 8.0),
        (1.0, 1.0, 1.0, 50.0, 2.0),
        (0.7, 1.3, 1.0, 3.0, 6.0),
        (1.2, 0.8, 0.5, 2.0, 10.0),
    ] {
        let s = Superquadric::new(a, b, c, n1, n2).unwrap();
        let (vn, jn) = numeric_moments(&s, 1500);
        let j = s.second_moments();
        let ev = ((vn - s.volume()) / s.volume()).abs();
        let ej = ((jn.x - j.x) / j.x)
            .abs()
            .max(((jn.y - j.y) / j.y).abs())
            .max(((jn.z - j.z) / j.z).abs());
        println!("({a},{b},{c},{n1},{n2}): |ΔV|/V = {ev:.2e}, max |ΔJ|/J = {ej:.2e}");
        assert!(
            ev < 2e-4 && ej < 2e-4,
            "quadrature disagrees: {ev:e} {ej:e}"
        );
    }
}

#[test]
fn gauge_gradient_hessian_support_and_bounds() {
    let mut rng = Rng::new(7);
    for (a, b, c, n1, n2) in [
        (1.0, 1.0, 1.0, 2.0, 2.0),
        (1.0, 0.6, 0.4, 4.0, 3.0),
        (0.5, 1.0, 1.5, 8.0, 8.0),
        (1.0, 1.0, 0.7, 2.5, 7.5),
    ] {
        let s = Superquadric::new(a, b, c, n1, n2).unwrap();
        // Finite differences of Φ and ∇Φ at random points.
        for _ in 0..50 {
            let p = V3::new(
                rng.range(-1.5, 1.5),
                rng.range(-1.5, 1.5),
                rng.range(-1.5, 1.5),
            );
            let e = s.gauge_eval(p);
            let hstep = 1e-6;
            for k in 0..3 {
                let mut dp = [0.0; 3];
                dp[k] = hstep;
                let d = V3::from_array(dp);
                let fd = (s.gauge(p + d) - s.gauge(p - d)) / (2.0 * hstep);
                assert!(
                    (fd - e.grad.to_array()[k]).abs() < 1e-6,
                    "grad {k}: {fd} vs {:?}",
                    e.grad
                );
                let gp = s.gauge_eval(p + d).grad.to_array();
                let gm = s.gauge_eval(p - d).grad.to_array();
                for l in 0..3 {
                    let fh = (gp[l] - gm[l]) / (2.0 * hstep);
                    let scale = 1.0 + e.hess.m[l][k].abs();
                    assert!(
                        (fh - e.hess.m[l][k]).abs() < 2e-4 * scale,
                        "hess {l}{k}: {fh} vs {}",
                        e.hess.m[l][k]
                    );
                }
            }
            assert!((s.gauge(p) - e.phi).abs() < 1e-15 * e.phi.max(1.0));
            // F and Φ agree on inside/outside.
            assert_eq!(s.inside_outside(p) < 0.0, e.phi < 1.0);
        }
        // Surface points have Φ = 1; the support point maximises p·d over the samples.
        let samples = surface_samples(&s, 200);
        let rmax = samples.iter().map(|p| p.norm()).fold(0.0, f64::max);
        assert!(
            s.bounding_radius() >= rmax * (1.0 - 1e-12),
            "bound {} < {rmax}",
            s.bounding_radius()
        );
        if n1 == 2.0 && n2 == 2.0 {
            assert!((s.bounding_radius() - a.max(b).max(c)).abs() < 1e-14);
        }
        for p in samples.iter().step_by(997) {
            assert!(
                (s.gauge(*p) - 1.0).abs() < 1e-12,
                "sample off the surface: {}",
                s.gauge(*p)
            );
        }
        for _ in 0..30 {
            let d = V3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            let sp = s.support(d);
            assert!((s.gauge(sp) - 1.0).abs() < 1e-12, "support off the surface");
            let best = samples.iter().map(|p| p.dot(d)).fold(f64::MIN, f64::max);
            assert!(
                sp.dot(d) >= best - 1e-12,
                "support {} below a sample {best}",
                sp.dot(d)
            );
            assert!(
                sp.dot(d) <= best + 2e-3 * d.norm(),
                "support too far: {} vs {best}",
                sp.dot(d)
            );
            let r = s.surface_point(d).unwrap();
            assert!((s.gauge(r) - 1.0).abs() < 1e-14);
        }
    }
}

fn pose(x: V3, q: Quat) -> Pose {
    Pose::new(x, q)
}

#[test]
fn spheres_reproduce_sphere_sphere_overlap_normal_and_radius() {
    let p = SqParams::default();
    let mut rng = Rng::new(11);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let r1 = rng.range(0.5e-3, 2e-3);
        let r2 = rng.range(0.5e-3, 2e-3);
        let a = Superquadric::sphere(r1).unwrap();
        let b = Superquadric::sphere(r2).unwrap();
        let u = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalized()
        .unwrap();
        let delta = rng.range(1e-9, 0.2) * (r1 + r2) * 0.5;
        let d = r1 + r2 - delta;
        let xa = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let xb = xa + u * d;
        let o = sq_pair(
            &a,
            &pose(xa, random_quat(&mut rng)),
            &b,
            &pose(xb, random_quat(&mut rng)),
            None,
            &p,
        );
        assert_eq!(o.status, SqStatus::Contact, "{o:?}");
        let c = o.contact.unwrap();
        let dexact = r1 + r2 - (xb - xa).norm();
        let rs = r1 * r2 / (r1 + r2);
        let e_ov = (c.overlap - dexact).abs() / (r1 + r2);
        let e_n = (c.normal - (xb - xa) * (1.0 / (xb - xa).norm())).norm();
        let e_r = ((c.radius_eff - rs) / rs).abs();
        let e_pt = (c.point - (xa + c.normal * (r1 - 0.5 * dexact))).norm() / (r1 + r2);
        worst = worst.max(e_ov).max(e_n).max(e_r).max(e_pt);
        assert!(
            e_ov < 1e-9 && e_n < 1e-9 && e_r < 1e-9 && e_pt < 1e-9,
            "{e_ov:e} {e_n:e} {e_r:e} {e_pt:e}"
        );
        // Mean-curvature radius is the same for a sphere.
        let pm = SqParams {
            curvature: CurvatureRadius::Mean,
            ..p
        };
        let om = sq_pair(
            &a,
            &pose(xa, Quat::IDENTITY),
            &b,
            &pose(xb, Quat::IDENTITY),
            None,
            &pm,
        );
        assert!(((om.contact.unwrap().radius_eff - rs) / rs).abs() < 1e-9);
        // Apart: no contact.
        let far = xa + u * (r1 + r2) * 1.01;
        let of = sq_pair(
            &a,
            &pose(xa, Quat::IDENTITY),
            &b,
            &pose(far, Quat::IDENTITY),
            None,
            &p,
        );
        assert!(of.contact.is_none());
    }
    println!("sphere pairs: worst relative error (overlap, normal, R*, point) {worst:.2e}");
}

#[test]
fn ellipsoid_and_cube_like_body_on_a_plane() {
    let kind = &SqParams::default();
    let (a, b, c) = (2e-3, 1.5e-3, 1e-3);
    let e = Superquadric::new(a, b, c, 2.0, 2.0).unwrap();
    // Resting on its flat side (c-axis vertical) at height h above z = 0.
    for h in [0.99e-3, 0.999e-3, 0.9e-3] {
        let ps = pose(V3::new(0.3, -0.2, h), Quat::IDENTITY);
        let w = sq_plane(&e, &ps, V3::ZERO, V3::Z, kind).unwrap();
        assert!(
            (w.overlap - (c - h)).abs() < 1e-15,
            "{} vs {}",
            w.overlap,
            c - h
        );
        assert!((w.normal - (-V3::Z)).norm() < 1e-15);
        assert!((w.point - V3::new(0.3, -0.2, -0.5 * (c - h))).norm() < 1e-15);
        // Principal radii a²/c, b²/c at the pole: Gaussian R = ab/c.
        assert!(
            (w.radius - a * b / c).abs() < 1e-12 * a,
            "{} vs {}",
            w.radius,
            a * b / c
        );
    }
    assert!(sq_plane(
        &e,
        &pose(V3::new(0.0, 0.0, 1.001e-3), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        kind
    )
    .is_none());
    // Tilted: overlap = sqrt(a² n_x² + b² n_y² + c² n_z²) − h (n the plane normal in the body).
    let mut rng = Rng::new(3);
    for _ in 0..100 {
        let q = random_quat(&mut rng);
        let nb = q.rotate_inv(V3::Z);
        let hs = (a * a * nb.x * nb.x + b * b * nb.y * nb.y + c * c * nb.z * nb.z).sqrt();
        let h = hs - 1e-5;
        let w = sq_plane(&e, &pose(V3::new(0.0, 0.0, h), q), V3::ZERO, V3::Z, kind).unwrap();
        assert!(
            (w.overlap - 1e-5).abs() < 1e-13 * a,
            "tilted overlap {} vs 1e-5",
            w.overlap
        );
    }
    // Cube-like (n = 8) resting on a face: overlap = c − h; the face is flat there, so the
    // radius is the cap (10 bounding radii).
    let cube = Superquadric::new(1e-3, 1e-3, 1e-3, 8.0, 8.0).unwrap();
    let h = 0.999e-3;
    let w = sq_plane(
        &cube,
        &pose(V3::new(0.0, 0.0, h), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        kind,
    )
    .unwrap();
    assert!((w.overlap - (1e-3 - h)).abs() < 1e-15);
    assert!((w.point_particle - V3::new(0.0, 0.0, -1e-3 + h)).norm() < 1e-15);
    assert_eq!(w.radius, 10.0 * cube.bounding_radius());
    // Rotated by 90° about x it still rests on a face at the same height.
    let q = Quat::from_axis_angle(V3::X, 0.5 * std::f64::consts::PI);
    let w2 = sq_plane(&cube, &pose(V3::new(0.0, 0.0, h), q), V3::ZERO, V3::Z, kind).unwrap();
    assert!((w2.overlap - (1e-3 - h)).abs() < 1e-14);
    // Tilted 45° about x it stands on an edge: deeper support (edge of the rounded cube).
    let q = Quat::from_axis_angle(V3::X, 0.25 * std::f64::consts::PI);
    let w3 = sq_plane(&cube, &pose(V3::new(0.0, 0.0, h), q), V3::ZERO, V3::Z, kind).unwrap();
    let samples = surface_samples(&cube, 300);
    let lowest = samples
        .iter()
        .map(|p| q.rotate(*p).z)
        .fold(f64::MAX, f64::min);
    assert!(
        (w3.overlap - (-(h + lowest))).abs() < 1e-8,
        "{} vs {}",
        w3.overlap,
        -(h + lowest)
    );
    assert!(w3.overlap > 0.25e-3);
}

#[test]
fn pair_contact_is_symmetric_and_warm_start_agrees() {
    let p = SqParams::default();
    let mut rng = Rng::new(5);
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 4.0, 4.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.2, 2.0, 8.0).unwrap(),
        Superquadric::new(0.8, 0.8, 0.8, 8.0, 8.0).unwrap(),
        Superquadric::new(0.9, 0.5, 0.7, 3.0, 5.0).unwrap(),
    ];
    let (mut contacts, mut warm_it, mut cold_it) = (0, 0u64, 0u64);
    for k in 0..200 {
        let a = &shapes[k % shapes.len()];
        let b = &shapes[(k / shapes.len()) % shapes.len()];
        let pa = pose(V3::ZERO, random_quat(&mut rng));
        let u = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalized()
        .unwrap();
        let d = rng.range(0.5, 1.0) * (a.bounding_radius() + b.bounding_radius());
        let pb = pose(u * d, random_quat(&mut rng));
        let ab = sq_pair(a, &pa, b, &pb, None, &p);
        let ba = sq_pair(b, &pb, a, &pa, None, &p);
        assert_ne!(ab.status, SqStatus::NotConverged, "pair {k}: {ab:?}");
        assert_eq!(ab.status, ba.status, "pair {k}");
        if let (Some(x), Some(y)) = (ab.contact, ba.contact) {
            contacts += 1;
            let l = a.bounding_radius();
            assert!(
                (x.overlap - y.overlap).abs() < 1e-10 * l,
                "overlap {} vs {}",
                x.overlap,
                y.overlap
            );
            assert!(
                (x.normal + y.normal).norm() < 1e-9,
                "normal {:?} vs {:?}",
                x.normal,
                y.normal
            );
            assert!((x.point - y.point).norm() < 1e-10 * l);
            assert!((x.radius_eff - y.radius_eff).abs() < 1e-8 * x.radius_eff);
            // Warm start from the solution after a small motion reproduces the cold result.
            let pb2 = pose(
                pb.position + V3::new(1e-4, -2e-4, 1e-4),
                pb.orientation * Quat::from_axis_angle(V3::Z, 1e-3),
            );
            let cold = sq_pair(a, &pa, b, &pb2, None, &p);
            let warm = sq_pair(a, &pa, b, &pb2, Some(ab.warm), &p);
            assert_eq!(cold.status, warm.status);
            if let (Some(c), Some(w)) = (cold.contact, warm.contact) {
                assert!((c.overlap - w.overlap).abs() < 1e-10 * l);
                assert!((c.normal - w.normal).norm() < 1e-9);
                warm_it += warm.iterations as u64;
                cold_it += cold.iterations as u64;
            }
        }
    }
    println!("{contacts} contacts; iterations warm {warm_it}, cold {cold_it}");
    assert!(contacts > 50, "too few contacts to test: {contacts}");
    assert!(
        warm_it < cold_it,
        "warm start not cheaper: {warm_it} vs {cold_it}"
    );
}

#[test]
fn random_orientations_against_brute_force_sampling() {
    let p = SqParams::default();
    let mut rng = Rng::new(2017);
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(0.8, 0.8, 0.8, 4.0, 4.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 6.0).unwrap(),
        Superquadric::new(0.7, 0.7, 0.7, 8.0, 8.0).unwrap(),
    ];
    let samples: Vec<Vec<V3>> = shapes.iter().map(|s| surface_samples(s, 150)).collect();
    let (mut checked_contact, mut checked_apart) = (0, 0);
    for k in 0..120 {
        let ia = k % shapes.len();
        let ib = (k / 4) % shapes.len();
        let (a, b) = (&shapes[ia], &shapes[ib]);
        let qa = random_quat(&mut rng);
        let qb = random_quat(&mut rng);
        let u = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalized()
        .unwrap();
        // Distance just below the touching distance along u of the projections.
        let ha = a.support(qa.rotate_inv(u)).dot(qa.rotate_inv(u));
        let hb = b.support(qb.rotate_inv(-u)).dot(qb.rotate_inv(-u));
        let d = (ha + hb) * rng.range(0.9, 1.02);
        let pa = pose(V3::ZERO, qa);
        let pb = pose(u * d, qb);
        let o = sq_pair(a, &pa, b, &pb, None, &p);
        assert_ne!(o.status, SqStatus::NotConverged, "pair {k}");
        // Brute force: deepest sample of A inside B, by B's gauge.
        let wa: Vec<V3> = samples[ia].iter().map(|s| qa.rotate(*s)).collect();
        let wb: Vec<V3> = samples[ib]
            .iter()
            .map(|s| pb.position + qb.rotate(*s))
            .collect();
        let min_phi = wa
            .iter()
            .map(|x| b.gauge(qb.rotate_inv(*x - pb.position)))
            .fold(f64::MAX, f64::min);
        match o.contact {
            Some(c) => {
                // Projection overlap along the computed normal, from the samples: an upper bound
                // of the overlap (δ = (p_A − p_B)·n with p_A ∈ ∂A, p_B ∈ ∂B).
                let top_a = wa.iter().map(|x| x.dot(c.normal)).fold(f64::MIN, f64::max);
                let bot_b = wb.iter().map(|x| x.dot(c.normal)).fold(f64::MAX, f64::min);
                let proj = top_a - bot_b;
                let res = 2e-3; // sampling resolution of the support (relative to size 1)
                assert!(
                    c.overlap <= proj + res * 0.1 + 1e-12,
                    "pair {k}: overlap {} above projection {proj}",
                    c.overlap
                );
                assert!(
                    c.overlap >= 0.9 * proj - res,
                    "pair {k}: overlap {} far below projection {proj}",
                    c.overlap
                );
                // The surface points lie on the surfaces and inside the other body.
                assert!((a.gauge(qa.rotate_inv(c.point_a)) - 1.0).abs() < 1e-11);
                assert!((b.gauge(qb.rotate_inv(c.point_b - pb.position)) - 1.0).abs() < 1e-11);
                assert!(b.gauge(qb.rotate_inv(c.point_a - pb.position)) <= 1.0 + 1e-11);
                if proj > 5e-3 {
                    assert!(
                        min_phi < 1.0,
                        "pair {k}: brute force finds no sample of A inside B"
                    );
                }
                checked_contact += 1;
            }
            None => {
                // Apart: no sample of A inside B.
                assert!(
                    min_phi >= 1.0 - 1e-12,
                    "pair {k}: missed contact, sample at Φ_B = {min_phi}"
                );
                checked_apart += 1;
            }
        }
    }
    println!("brute force: {checked_contact} contacts, {checked_apart} apart");
    assert!(checked_contact > 40 && checked_apart > 5);
}

#[test]
fn non_convergence_is_reported_not_hidden() {
    let a = Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap();
    let b = Superquadric::new(1.0, 0.5, 0.5, 6.0, 3.0).unwrap();
    let q = Quat::from_axis_angle(V3::new(1.0, 2.0, 3.0), 0.9);
    let pa = pose(V3::ZERO, Quat::IDENTITY);
    let pb = pose(V3::new(1.5, 0.4, 0.2), q);
    let tight = SqParams {
        max_iter: 1,
        ..SqParams::default()
    };
    let o = sq_pair(&a, &pa, &b, &pb, None, &tight);
    assert_eq!(o.status, SqStatus::NotConverged);
    assert!(o.contact.is_none());
    let ok = sq_pair(&a, &pa, &b, &pb, None, &SqParams::default());
    assert_eq!(ok.status, SqStatus::Contact);
    // Bad parameters are errors.
    assert!(SqParams::new(0.0, 10, CurvatureRadius::Gaussian, 10.0).is_err());
    assert!(SqParams::new(1e-8, 0, CurvatureRadius::Gaussian, 10.0).is_err());
    assert!(SqParams::new(f64::NAN, 10, CurvatureRadius::Gaussian, 10.0).is_err());
    assert!(SqParams::new(1e-8, 10, CurvatureRadius::Gaussian, 10.0).is_ok());
    assert!(SqParams::new(1e-8, 10, CurvatureRadius::Gaussian, 0.5).is_err());
    assert!(Superquadric::new(1.0, 1.0, 1.0, 1.5, 2.0).is_err());
    assert!(Superquadric::new(1.0, 0.0, 1.0, 2.0, 2.0).is_err());
    assert!(Superquadric::new(1.0, 1.0, f64::NAN, 2.0, 2.0).is_err());
    assert!(Superquadric::new(1.0, 1.0, 1.0, 2.0, 500.0).is_err());
}

#[test]
fn cylinder_wall_inside_and_outside() {
    let p = SqParams::default();
    let rc = 0.05;
    // Sphere inside: overlap = ρ + r − R.
    let s = Superquadric::sphere(2e-3).unwrap();
    let o = sq_cylinder(
        &s,
        &pose(V3::new(0.0485, 0.0, 0.3), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        rc,
        CylinderSide::Inside,
        &p,
    );
    let c = o.contact.unwrap();
    assert!((c.overlap - 0.5e-3).abs() < 1e-14);
    assert!((c.normal - V3::X).norm() < 1e-14);
    // Ellipsoid with its long axis radial: overlap = ρ + a − R.
    let e = Superquadric::new(3e-3, 1e-3, 2e-3, 2.0, 2.0).unwrap();
    let ang: f64 = 0.7;
    let er = V3::new(ang.cos(), ang.sin(), 0.0);
    let q = Quat::from_axis_angle(V3::Z, ang);
    let o = sq_cylinder(
        &e,
        &pose(er * 0.0475, q),
        V3::ZERO,
        V3::Z,
        rc,
        CylinderSide::Inside,
        &p,
    );
    let c = o.contact.unwrap();
    assert!((c.overlap - 0.5e-3).abs() < 1e-12, "{}", c.overlap);
    assert!((c.normal - er).norm() < 1e-10);
    // Outside a pillar of radius R: overlap = R − (ρ − a).
    let o = sq_cylinder(
        &e,
        &pose(er * 0.0525, q),
        V3::ZERO,
        V3::Z,
        rc,
        CylinderSide::Outside,
        &p,
    );
    let c = o.contact.unwrap();
    assert!((c.overlap - 0.5e-3).abs() < 1e-12, "{}", c.overlap);
    assert!((c.normal + er).norm() < 1e-10);
    // Random orientations against the farthest / nearest sample from the axis.
    let mut rng = Rng::new(99);
    let cube = Superquadric::new(2e-3, 1.5e-3, 1e-3, 6.0, 4.0).unwrap();
    let samples = surface_samples(&cube, 200);
    for _ in 0..40 {
        let q = random_quat(&mut rng);
        let th = rng.range(0.0, std::f64::consts::TAU);
        let dir = V3::new(th.cos(), th.sin(), 0.0);
        for side in [CylinderSide::Inside, CylinderSide::Outside] {
            let rho = match side {
                CylinderSide::Inside => rc - 1e-3,
                CylinderSide::Outside => rc + 1e-3,
            };
            let ps = pose(dir * rho + V3::new(0.0, 0.0, 0.01), q);
            let o = sq_cylinder(&cube, &ps, V3::ZERO, V3::Z, rc, side, &p);
            assert!(o.converged, "{o:?}");
            let radial = |x: V3| (x.x * x.x + x.y * x.y).sqrt();
            let ext = match side {
                CylinderSide::Inside => {
                    samples
                        .iter()
                        .map(|s| radial(ps.position + q.rotate(*s)))
                        .fold(f64::MIN, f64::max)
                        - rc
                }
                CylinderSide::Outside => {
                    rc - samples
                        .iter()
                        .map(|s| radial(ps.position + q.rotate(*s)))
                        .fold(f64::MAX, f64::min)
                }
            };
            match o.contact {
                Some(c) => {
                    assert!(
                        c.overlap >= ext - 1e-12,
                        "{side:?}: {} below sampled {ext}",
                        c.overlap
                    );
                    assert!(
                        c.overlap <= ext + 2e-6,
                        "{side:?}: {} above sampled {ext}",
                        c.overlap
                    );
                }
                None => assert!(ext <= 1e-12, "{side:?}: missed, sampled overlap {ext}"),
            }
        }
    }
    let _ = Warm {
        x0_a: V3::ZERO,
        lambda: 1.0,
    };
}

#[test]
fn thin_and_blocky_pairs_converge() {
    // Seeded random deep crossings of bodies that defeat a plain Newton on the midway system:
    // every pair must converge (the fallbacks are counted through `restarted`).
    let p = SqParams::default();
    let mut rng = Rng::new(4242);
    for s in [
        Superquadric::new(1.0, 0.2, 0.2, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 16.0, 16.0).unwrap(),
        Superquadric::new(0.5, 0.5, 1.0, 2.0, 50.0).unwrap(),
    ] {
        let (mut bad, mut restarted, mut contacts) = (0, 0, 0);
        for _ in 0..2000 {
            let qa = random_quat(&mut rng);
            let qb = random_quat(&mut rng);
            let u = V3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            )
            .normalized()
            .unwrap();
            let ha = s.support(qa.rotate_inv(u)).dot(qa.rotate_inv(u));
            let hb = s.support(qb.rotate_inv(-u)).dot(qb.rotate_inv(-u));
            let pb = pose(u * ((ha + hb) * rng.range(0.9, 1.0)), qb);
            let o = sq_pair(&s, &pose(V3::ZERO, qa), &s, &pb, None, &p);
            bad += (o.status == SqStatus::NotConverged) as u32;
            restarted += o.restarted as u32;
            contacts += o.contact.is_some() as u32;
        }
        println!(
            "{:?} {:?}: {contacts} contacts, {restarted} restarts, {bad} failures",
            s.half_axes(),
            s.exponents()
        );
        assert_eq!(
            bad,
            0,
            "{:?}: {bad} of 2000 did not converge",
            s.exponents()
        );
        assert!(contacts > 100);
    }
}

#[test]
fn non_finite_poses_give_no_contact_and_no_panic() {
    let p = SqParams::default();
    let s = Superquadric::new(1.0, 0.8, 0.6, 4.0, 3.0).unwrap();
    let ok = pose(V3::ZERO, Quat::IDENTITY);
    let nan_pos = pose(V3::new(f64::NAN, 0.0, 0.0), Quat::IDENTITY);
    let nan_q = pose(V3::new(1.0, 0.0, 0.0), Quat::new(f64::NAN, 0.0, 0.0, 0.0));
    for bad in [nan_pos, nan_q] {
        let o = sq_pair(&s, &ok, &s, &bad, None, &p);
        assert_eq!(o.status, SqStatus::NotConverged, "{o:?}");
        assert!(o.contact.is_none());
        assert!(sq_plane(&s, &bad, V3::ZERO, V3::Z, &p).is_none());
        let c = sq_cylinder(&s, &bad, V3::ZERO, V3::Z, 5.0, CylinderSide::Inside, &p);
        assert!(c.contact.is_none());
    }
    // Coincident centres: undefined midway point, reported.
    let o = sq_pair(&s, &ok, &s, &ok, None, &p);
    assert_eq!(o.status, SqStatus::NotConverged);
}

#[path = "common/sq_reference.rs"]
mod sq_reference;

/// Random pair `k` of `(a, b)`: random orientations, B along a random direction at 0.8–1.0 of
/// the distance where the projections on it touch (about two thirds in contact).
fn random_pair(a: &Superquadric, b: &Superquadric, rng: &mut Rng) -> (Pose, Pose) {
    let qa = random_quat(rng);
    let qb = random_quat(rng);
    let u = V3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
    )
    .normalized()
    .unwrap();
    let ha = a.support(qa.rotate_inv(u)).dot(qa.rotate_inv(u));
    let hb = b.support(qb.rotate_inv(-u)).dot(qb.rotate_inv(-u));
    let xa = V3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
    );
    (
        pose(xa, qa),
        pose(xa + u * ((ha + hb) * rng.range(0.8, 1.0)), qb),
    )
}

#[test]
fn fast_solver_agrees_with_the_old_solver_on_random_pairs() {
    // The solver before the speed work (world frame, full Hessians at every trial point, 1-D
    // solves from t = 0, `pow` for non-integer exponents; tests/common/sq_reference.rs) and the
    // present one converge to the same contact: same status, and overlap, contact point,
    // normal and curvature radii to the solver tolerance's scale; warm starts (body-frame
    // point) agree with cold ones.
    let p = SqParams::default();
    let shapes = [
        Superquadric::sphere(1.0).unwrap(),
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 0.8, 0.8, 4.0, 4.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
        Superquadric::new(0.9, 0.5, 0.7, 3.0, 5.0).unwrap(),
        Superquadric::new(0.8, 0.6, 0.9, 2.5, 3.7).unwrap(),
        Superquadric::new(1.0, 0.9, 0.8, 6.0, 3.0).unwrap(),
    ];
    let mut rng = Rng::new(2017);
    let (mut contacts, mut compared) = (0u32, 0u32);
    let (mut e_ov, mut e_pt, mut e_n, mut e_r): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    let (mut it_new, mut it_old, mut it_warm) = (0u64, 0u64, 0u64);
    for (ia, a) in shapes.iter().enumerate() {
        for b in &shapes[ia..] {
            for _ in 0..60 {
                let (pa, pb) = random_pair(a, b, &mut rng);
                let new = sq_pair(a, &pa, b, &pb, None, &p);
                let old = sq_reference::old_sq_pair(a, &pa, b, &pb, None, &p);
                assert_ne!(new.status, SqStatus::NotConverged, "{new:?}");
                assert_ne!(old.status, SqStatus::NotConverged, "{old:?}");
                compared += 1;
                if (new.level - 1.0).abs() < 1e-9 {
                    continue; // touching to the last digits: either answer is right
                }
                assert_eq!(new.status, old.status, "{new:?} vs {old:?}");
                assert!(
                    new.level == old.level || (new.level - old.level).abs() <= 1e-11 * old.level,
                    "level {} vs {}",
                    new.level,
                    old.level
                );
                let (Some(x), Some(y)) = (new.contact, old.contact) else {
                    continue;
                };
                contacts += 1;
                it_new += new.iterations as u64;
                it_old += old.iterations as u64;
                let l = a.bounding_radius().max(b.bounding_radius());
                e_ov = e_ov.max((x.overlap - y.overlap).abs() / l);
                e_pt = e_pt.max((x.point - y.point).norm() / l);
                e_pt = e_pt.max((x.point_a - y.point_a).norm() / l);
                e_pt = e_pt.max((x.point_b - y.point_b).norm() / l);
                e_n = e_n.max((x.normal - y.normal).norm());
                e_r = e_r
                    .max((x.radius_a - y.radius_a).abs() / y.radius_a)
                    .max((x.radius_b - y.radius_b).abs() / y.radius_b)
                    .max((x.radius_eff - y.radius_eff).abs() / y.radius_eff);
                // Warm start from the previous step (B moved by 1e-3 of the size, turned by
                // 1 mrad) reproduces the cold solution.
                let prev = pose(
                    pb.position - V3::new(1e-3, -0.6e-3, 0.4e-3),
                    pb.orientation * Quat::from_axis_angle(V3::new(0.2, -1.0, 0.5), -1e-3),
                );
                let w = sq_pair(a, &pa, b, &prev, None, &p);
                if w.status == SqStatus::Contact {
                    let warm = sq_pair(a, &pa, b, &pb, Some(w.warm), &p);
                    let z = warm.contact.expect("warm start lost the contact");
                    e_ov = e_ov.max((z.overlap - x.overlap).abs() / l);
                    e_pt = e_pt.max((z.point - x.point).norm() / l);
                    e_n = e_n.max((z.normal - x.normal).norm());
                    it_warm += warm.iterations as u64;
                }
            }
        }
    }
    println!(
        "{compared} pairs, {contacts} contacts; worst difference overlap {e_ov:.1e}, points \
         {e_pt:.1e} (of the size), normal {e_n:.1e}, radii {e_r:.1e} (relative); iterations \
         new {it_new}, old {it_old}, warm {it_warm}"
    );
    assert!(contacts > 600, "too few contacts to compare: {contacts}");
    assert!(e_ov < 1e-10 && e_pt < 1e-10, "{e_ov:e} {e_pt:e}");
    assert!(e_n < 1e-9, "{e_n:e}");
    assert!(e_r < 1e-8, "{e_r:e}");
}

#[test]
fn pair_order_does_not_matter_for_the_fast_solver() {
    // i–j equals j–i (contact point, overlap, radii; normal reversed) on random pairs of all
    // exponent kinds, cold and warm.
    let p = SqParams::default();
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
        Superquadric::new(0.8, 0.6, 0.9, 2.5, 3.7).unwrap(),
    ];
    let mut rng = Rng::new(99);
    let mut n = 0;
    for a in &shapes {
        for b in &shapes {
            for _ in 0..50 {
                let (pa, pb) = random_pair(a, b, &mut rng);
                let ab = sq_pair(a, &pa, b, &pb, None, &p);
                let ba = sq_pair(b, &pb, a, &pa, None, &p);
                if (ab.level - 1.0).abs() < 1e-9 {
                    continue;
                }
                assert_eq!(ab.status, ba.status);
                let (Some(x), Some(y)) = (ab.contact, ba.contact) else {
                    continue;
                };
                n += 1;
                let l = a.bounding_radius().max(b.bounding_radius());
                assert!((x.overlap - y.overlap).abs() < 1e-10 * l);
                assert!((x.point - y.point).norm() < 1e-10 * l);
                assert!((x.point_a - y.point_b).norm() < 1e-10 * l);
                assert!((x.normal + y.normal).norm() < 1e-9);
                assert!((x.radius_eff - y.radius_eff).abs() < 1e-8 * x.radius_eff);
                let wab = sq_pair(a, &pa, b, &pb, Some(ab.warm), &p);
                let wba = sq_pair(b, &pb, a, &pa, Some(ba.warm), &p);
                let (x, y) = (wab.contact.unwrap(), wba.contact.unwrap());
                assert!((x.overlap - y.overlap).abs() < 1e-10 * l);
                // At its own solution the warm start needs no Newton iteration.
                assert!(wab.iterations < ab.iterations, "{wab:?} {ab:?}");
            }
        }
    }
    assert!(n > 300, "{n}");
}

#[test]
fn skipping_the_curvature_radius_changes_nothing_else() {
    // `CurvatureRadius::Skip` (Hooke): NaN radii, the same overlap, points and normal to the
    // solver tolerance's scale, and never more iterations (the 1-D solves may stop one
    // evaluation earlier).
    let p = SqParams::default();
    let ps = SqParams {
        curvature: CurvatureRadius::Skip,
        ..p
    };
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
    ];
    let mut rng = Rng::new(7);
    let (mut n, mut it_full, mut it_skip) = (0, 0u64, 0u64);
    for a in &shapes {
        for _ in 0..100 {
            let (pa, pb) = random_pair(a, a, &mut rng);
            let full = sq_pair(a, &pa, a, &pb, None, &p);
            let skip = sq_pair(a, &pa, a, &pb, None, &ps);
            assert_eq!(full.status, skip.status);
            let (Some(x), Some(y)) = (full.contact, skip.contact) else {
                continue;
            };
            n += 1;
            let l = a.bounding_radius();
            assert!((x.overlap - y.overlap).abs() < 1e-10 * l);
            assert!((x.point - y.point).norm() < 1e-10 * l);
            assert!((x.normal - y.normal).norm() < 1e-9);
            assert!(y.radius_a.is_nan() && y.radius_b.is_nan() && y.radius_eff.is_nan());
            assert!(skip.iterations <= full.iterations);
            it_full += full.iterations as u64;
            it_skip += skip.iterations as u64;
        }
    }
    println!("{n} contacts: iterations {it_full} with radii, {it_skip} without");
    assert!(n > 100 && it_skip < it_full);
    let s = &shapes[0];
    let c = sq_plane(
        s,
        &pose(V3::new(0.0, 0.0, 0.4), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        &ps,
    );
    assert!(c.unwrap().radius.is_nan());
}

/// The robustness scan quoted in the module docs ("Measured robustness"): 20 000 random pairs
/// of equal bodies per shape, centre distance 0.9–1.0 of the projection-touching distance,
/// default parameters; prints failures and restarts for the new and the old solver. Run with
/// `cargo test --release --test superquadric -- --ignored robustness_scan --nocapture`.
#[test]
#[ignore]
fn robustness_scan() {
    let p = SqParams::default();
    let shapes = [
        ("n = 4", Superquadric::new(1.0, 1.0, 1.0, 4.0, 4.0).unwrap()),
        ("n = 8", Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap()),
        (
            "n = 16",
            Superquadric::new(1.0, 1.0, 1.0, 16.0, 16.0).unwrap(),
        ),
        (
            "n = 50",
            Superquadric::new(1.0, 1.0, 1.0, 50.0, 50.0).unwrap(),
        ),
        (
            "(2, 7.5)",
            Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
        ),
        (
            "(2, 50)",
            Superquadric::new(0.5, 0.5, 1.0, 2.0, 50.0).unwrap(),
        ),
        (
            "(50, 2)",
            Superquadric::new(1.0, 1.0, 0.5, 50.0, 2.0).unwrap(),
        ),
        ("5:1:1", Superquadric::new(1.0, 0.2, 0.2, 2.0, 2.0).unwrap()),
    ];
    let mut rng = Rng::new(31337);
    for (name, s) in &shapes {
        let (mut bad, mut bad_old, mut rst, mut rst_old) = (0, 0, 0, 0);
        for _ in 0..20_000 {
            let qa = random_quat(&mut rng);
            let qb = random_quat(&mut rng);
            let u = V3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            )
            .normalized()
            .unwrap();
            let ha = s.support(qa.rotate_inv(u)).dot(qa.rotate_inv(u));
            let hb = s.support(qb.rotate_inv(-u)).dot(qb.rotate_inv(-u));
            let pa = pose(V3::ZERO, qa);
            let pb = pose(u * ((ha + hb) * rng.range(0.9, 1.0)), qb);
            let o = sq_pair(s, &pa, s, &pb, None, &p);
            let q = sq_reference::old_sq_pair(s, &pa, s, &pb, None, &p);
            bad += (o.status == SqStatus::NotConverged) as u32;
            bad_old += (q.status == SqStatus::NotConverged) as u32;
            rst += o.restarted as u32;
            rst_old += q.restarted as u32;
        }
        println!(
            "{name}: failures {bad} (old solver {bad_old}), restarts {rst} (old {rst_old}) of 20000"
        );
    }
}

#[test]
fn warm_plane_separation_is_never_wrong() {
    // `SqStatus::SeparatedWarm` (a separating plane from the gradients at the warm point, no
    // solve) is returned only for pairs that the old solver finds apart, with a level bound
    // between 1 and the true level; and it does trigger for pairs a little apart.
    let p = SqParams::default();
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(1.0, 0.8, 0.8, 4.0, 4.0).unwrap(),
        Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
    ];
    let mut rng = Rng::new(424_242);
    let (mut plane, mut apart) = (0, 0);
    for a in &shapes {
        for b in &shapes {
            for _ in 0..200 {
                let (pa, pb) = random_pair(a, b, &mut rng);
                // B moved away or towards A by up to 2 % of the size, turned by 10 mrad.
                let u = (pb.position - pa.position).normalized().unwrap();
                let now = pose(
                    pb.position + u * rng.range(-0.02, 0.02),
                    pb.orientation * Quat::from_axis_angle(V3::new(0.3, -0.4, 1.0), 1e-2),
                );
                let prev = sq_pair(a, &pa, b, &pb, None, &p);
                let w = match prev.status {
                    SqStatus::Contact | SqStatus::Separated => prev.warm,
                    _ => continue,
                };
                let o = sq_pair(a, &pa, b, &now, Some(w), &p);
                let old = sq_reference::old_sq_pair(a, &pa, b, &now, None, &p);
                assert_ne!(old.status, SqStatus::NotConverged);
                apart += (old.status != SqStatus::Contact) as u32;
                if o.status == SqStatus::SeparatedWarm {
                    plane += 1;
                    assert!(old.contact.is_none(), "{o:?} vs {old:?}");
                    assert!(o.level > 1.0 && o.level <= old.level * (1.0 + 1e-12));
                    assert_eq!(o.warm, w);
                } else {
                    assert_eq!(o.contact.is_some(), old.contact.is_some(), "{o:?} {old:?}");
                }
            }
        }
    }
    println!("{plane} of {apart} separated pairs decided by the warm plane");
    assert!(plane > apart / 5, "{plane} of {apart}");
}

/// Cylinder walls where the radial fixed point does not settle (a cube-like body, n = 8, with
/// a face nearly against the wall; and any solve stopped after 3 iterations): the 1-D search
/// over the radial direction finds the deepest point — never shallower than the deepest of
/// 80 000 surface samples, and the full solve's contact where that is the deepest. A fixed
/// point that converges may be a local maximum (another corner slightly deeper): bounded.
#[test]
fn cylinder_wall_fallback_finds_the_deepest_point() {
    let cube = Superquadric::new(4e-3, 4e-3, 4e-3, 8.0, 8.0).unwrap();
    let rc = 0.05;
    let mut rng = Rng::new(7);
    let capped = SqParams {
        max_iter: 3,
        ..SqParams::default()
    };
    let samples = surface_samples(&cube, 200);
    let (mut searched, mut fixed_failed, mut worst_vs_full, mut worst_vs_samples) =
        (0, 0, 0.0f64, 0.0f64);
    let mut local_shortfall = 0.0f64;
    let n = 600;
    for k in 0..n {
        let th = rng.range(0.0, std::f64::consts::TAU);
        let dir = V3::new(th.cos(), th.sin(), 0.0);
        // Half the poses with a face nearly against the wall, as a settled cube lies.
        let q = if k % 2 == 0 {
            random_quat(&mut rng)
        } else {
            let tilt = Quat::from_axis_angle(
                V3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ),
                rng.range(0.0, 0.3),
            );
            tilt * Quat::from_axis_angle(V3::Z, th)
        };
        let ps = pose(dir * (rc - rng.range(3.0e-3, 4.5e-3)), q);
        let solve =
            |p: &SqParams| sq_cylinder(&cube, &ps, V3::ZERO, V3::Z, rc, CylinderSide::Inside, p);
        let full = solve(&SqParams::default());
        let o = solve(&capped);
        assert!(full.converged && o.converged, "{k}");
        if full.iterations > SqParams::default().max_iter {
            fixed_failed += 1;
        }
        if o.iterations > 3 {
            searched += 1;
        }
        // The deepest sampled point.
        let deepest = samples
            .iter()
            .map(|&x| {
                let w = ps.position + q.rotate(x);
                (w.x * w.x + w.y * w.y).sqrt() - rc
            })
            .fold(f64::MIN, f64::max);
        for (c, searched_here) in [
            (full.contact, full.iterations > SqParams::default().max_iter),
            (o.contact, o.iterations > 3),
        ] {
            let ov = c.map_or(0.0, |c| c.overlap);
            if searched_here {
                // The search: never shallower than a sample (to rounding).
                assert!(
                    ov >= deepest - 1e-12,
                    "{k}: searched {ov} below the sampled {deepest}"
                );
            } else {
                // A converged fixed point may be a local maximum (another corner deeper).
                local_shortfall = local_shortfall.max(deepest - ov);
            }
            worst_vs_samples = worst_vs_samples.max(ov - deepest.max(0.0));
        }
        let (a, b) = (
            full.contact.map_or(0.0, |c| c.overlap),
            o.contact.map_or(0.0, |c| c.overlap),
        );
        // Where both are global (the full solve searched too, or its fixed point is as deep).
        if b <= a + 1e-12 {
            worst_vs_full = worst_vs_full.max(a - b);
            if let (Some(x), Some(y)) = (full.contact, o.contact) {
                assert!(
                    (x.normal - y.normal).norm() < 1e-4,
                    "{k}: normals {:?} {:?}",
                    x.normal,
                    y.normal
                );
            }
        }
    }
    println!(
        "{searched} of {n} capped solves searched, {fixed_failed} full solves needed the search; \
         overlap: capped vs full within {worst_vs_full:.2e} m, above the deepest sample by at \
         most {worst_vs_samples:.2e} m; a converged fixed point short of the deepest sample by \
         at most {local_shortfall:.2e} m"
    );
    // The fixed point's local maxima (another corner deeper; these poses reach 0.3–1.3 mm,
    // 8–30 % of the half size, into the wall): measured 8.0e-5 m, 2 % of the half size. A
    // known limit of the fixed point (docs/ARCHITECTURE.md), bounded here.
    assert!(local_shortfall < 1e-4, "{local_shortfall}");
    assert!(
        searched > n / 10,
        "the cap should stop many solves: {searched}"
    );
    // Capped and full agree to well below the size (4e-3 m): 1e-9 m.
    assert!(worst_vs_full < 1e-9, "{worst_vs_full}");
    // Sampling is 200 × 400 over the surface: the samples fall short of the true deepest
    // point by at most about (size × π/200)²/size.
    assert!(worst_vs_samples < 2e-6, "{worst_vs_samples}");
}

/// Edge circles (a disk's rim, a cylinder's end; `sq_circle`): a sphere's contact is exact
/// (overlap r − distance to the circle, normal towards the nearest circle point); an ellipsoid
/// crossed by a nearly straight arc at x = x0 has the depth a − x0 along its long axis;
/// random orientations of a box-like body: the edge point found lies on the circle and is no
/// shallower (in the gauge Φ) than the deepest of 20 001 samples of the arc, there is a
/// contact exactly when the sampled arc enters the body, and the overlap is the smallest
/// support gap over 20 000 sampled directions normal to the edge (no local minimum taken).
#[test]
fn circle_edge_contacts() {
    let p = SqParams::default();
    let tau = std::f64::consts::TAU;
    let mut rng = Rng::new(5);
    // Sphere against the circle of radius rc in the plane z = 0.
    let r = 2e-3;
    let rc = 0.05;
    let s = Superquadric::sphere(r).unwrap();
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..200 {
        let th = rng.range(0.0, tau);
        let er = V3::new(th.cos(), th.sin(), 0.0);
        let (dr, dz) = (rng.range(-2.5e-3, 2.5e-3), rng.range(-2.5e-3, 2.5e-3));
        let x = er * (rc + dr) + V3::Z * dz;
        let dist = (dr * dr + dz * dz).sqrt();
        let c = sq_circle(&s, &pose(x, random_quat(&mut rng)), V3::ZERO, V3::Z, rc, &p);
        if dist < r - 1e-9 {
            let c = c.unwrap();
            hits += 1;
            assert!(
                (c.overlap - (r - dist)).abs() < 1e-14,
                "{} vs {}",
                c.overlap,
                r - dist
            );
            let to_edge = (er * rc - x) * (1.0 / dist);
            // The direction is found to √tol = 1e-6 rad (the overlap, at a minimum, to tol).
            assert!(
                (c.normal - to_edge).norm() < 2e-6,
                "{:?} vs {to_edge:?}",
                c.normal
            );
            let edge = c.point - c.normal * (0.5 * c.overlap);
            assert!((edge - er * rc).norm() < 1e-8, "{edge:?}");
            assert!((c.radius - r).abs() < 1e-12 * r);
        } else if dist > r + 1e-9 {
            assert!(c.is_none(), "{dist} {c:?}");
            misses += 1;
        }
    }
    assert!(hits > 50 && misses > 50, "{hits} {misses}");
    // Ellipsoid (a, b, c) = (3, 1, 2) mm at the origin; a circle of radius 1 m through
    // (x0, 0, 0), tangent to y there: the deepest edge point is (x0, 0, 0), the surface point
    // on its ray (a, 0, 0), normal +x, overlap a − x0.
    let e = Superquadric::new(3e-3, 1e-3, 2e-3, 2.0, 2.0).unwrap();
    let x0 = 2.5e-3;
    let c = sq_circle(
        &e,
        &pose(V3::ZERO, Quat::IDENTITY),
        V3::new(x0 + 1.0, 0.0, 0.0),
        V3::Z,
        1.0,
        &p,
    )
    .unwrap();
    assert!((c.overlap - 0.5e-3).abs() < 1e-14, "{}", c.overlap);
    assert!((c.normal - V3::X).norm() < 2e-6, "{:?}", c.normal);
    // Box-like body, random orientations and positions near the edge.
    let bx = Superquadric::new(2e-3, 2e-3, 4e-3, 8.0, 8.0).unwrap();
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..60 {
        let q = random_quat(&mut rng);
        let th = rng.range(0.0, tau);
        let er = V3::new(th.cos(), th.sin(), 0.0);
        let et = V3::new(-th.sin(), th.cos(), 0.0);
        let x = er * (rc + rng.range(-4e-3, 4e-3)) + V3::Z * rng.range(-4e-3, 4e-3);
        let ps = pose(x, q);
        let gauge_at = |t: f64| {
            let y = er * (rc * t.cos()) + et * (rc * t.sin());
            bx.gauge(q.rotate_inv(y - x))
        };
        // The arc within the bounding sphere lies within |t| < 2 rb / rc.
        let span = 2.0 * bx.bounding_radius() / rc;
        let m = 20_000;
        let sampled = (0..=m)
            .map(|k| gauge_at(-span + 2.0 * span * k as f64 / m as f64))
            .fold(f64::MAX, f64::min);
        match sq_circle(&bx, &ps, V3::ZERO, V3::Z, rc, &p) {
            Some(c) => {
                hits += 1;
                let edge = c.point - c.normal * (0.5 * c.overlap);
                let rho = (edge.x * edge.x + edge.y * edge.y).sqrt();
                assert!((rho - rc).abs() < 1e-12 && edge.z.abs() < 1e-15, "{edge:?}");
                let found = bx.gauge(q.rotate_inv(edge - x));
                assert!(found <= sampled + 1e-10, "{found} above sampled {sampled}");
                assert!(found < 1.0 && c.overlap > 0.0);
                // The gap h(n) − (q − x)·n over directions n normal to the edge's tangent.
                let u = V3::new(edge.x, edge.y, 0.0) * (1.0 / rho);
                let gap = (0..20_000)
                    .map(|k| {
                        let a = tau * k as f64 / 20_000.0;
                        let n = u * a.cos() + V3::Z * a.sin();
                        q.rotate(bx.support(q.rotate_inv(n))).dot(n) - (edge - x).dot(n)
                    })
                    .fold(f64::MAX, f64::min);
                assert!(
                    c.overlap <= gap * (1.0 + 1e-9) + 1e-15,
                    "overlap {} above the sampled minimum gap {gap}",
                    c.overlap
                );
                assert!(c.overlap > gap * (1.0 - 1e-3), "{} vs {gap}", c.overlap);
                assert!(
                    (c.normal.norm() - 1.0).abs() < 1e-14
                        && c.normal.dot(V3::Z.cross(u)).abs() < 1e-12
                );
            }
            None => {
                misses += 1;
                assert!(sampled >= 1.0 - 1e-9, "missed an edge at gauge {sampled}");
            }
        }
    }
    assert!(hits > 10 && misses > 10, "{hits} {misses}");
    // Apart and non-finite input: no contact.
    assert!(sq_circle(
        &bx,
        &pose(V3::new(1.0, 0.0, 0.0), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        rc,
        &p
    )
    .is_none());
    assert!(sq_circle(
        &bx,
        &pose(V3::new(f64::NAN, 0.0, 0.0), Quat::IDENTITY),
        V3::ZERO,
        V3::Z,
        rc,
        &p
    )
    .is_none());
}

/// The directly built sphere is the same value as the general constructor's, for radii over
/// many decades (its bounding radius `sqrt(r·r)` is `r` exactly); bad radii are errors.
#[test]
fn sphere_constructor_matches_the_general_one() {
    let mut r = 1e-7;
    while r < 1e3 {
        for f in [1.0, 1.000_000_1, 1.234_567, 3.0_f64.sqrt(), 7.77] {
            let x = r * f;
            assert_eq!(
                Superquadric::sphere(x).unwrap(),
                Superquadric::new(x, x, x, 2.0, 2.0).unwrap(),
                "r = {x:e}"
            );
        }
        r *= 1.7;
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(Superquadric::sphere(bad).is_err());
    }
}

/// Contact reuse (`SqReuse`, the World's `[superquadric_solver] reuse`): after a relative
/// motion h (shift h L, turn h) the kept contact moved with the bodies agrees with a fresh
/// solve within about `h δ + h² L` in the overlap and `h` in the normal; a common rigid motion
/// of the pair changes nothing; a relative motion beyond the thresholds is refused.
#[test]
fn contact_reuse_is_second_order_and_refuses_large_motions() {
    let shapes = [
        Superquadric::new(1.0, 0.7, 0.5, 2.0, 2.0).unwrap(),
        Superquadric::new(0.8, 0.8, 0.8, 4.0, 4.0).unwrap(),
        Superquadric::new(0.7, 0.7, 0.7, 8.0, 8.0).unwrap(),
        Superquadric::new(0.6, 0.6, 1.0, 2.0, 7.5).unwrap(),
    ];
    let p = SqParams::default();
    let mut rng = Rng::new(41);
    let hs = [1e-3, 1e-2];
    let mut worst = [0.0f64; 2]; // max |Δδ| / (h² L) per h
    let mut worst_n = [0.0f64; 2]; // max |Δn| / h per h
    let mut cases = 0;
    let mut growth = Vec::new(); // error at h = 1e-2 over the error at h = 1e-3, per contact
    for a in &shapes {
        for b in &shapes {
            let len = 0.5 * (a.bounding_radius() + b.bounding_radius());
            let mut k = 0;
            while k < 40 {
                let (pa, pb) = random_pair(a, b, &mut rng);
                let o = sq_pair(a, &pa, b, &pb, None, &p);
                let Some(c) = o.contact.filter(|_| o.status == SqStatus::Contact) else {
                    continue;
                };
                // Overlaps of 0.2–5 % of the size (a shift of 0.1 % never separates them).
                if c.overlap > 0.05 * len || c.overlap < 0.002 * len {
                    continue;
                }
                k += 1;
                cases += 1;
                let r = SqReuse::new(&c, &pa, &pb);
                // Unmoved: the solve itself (sign and frames right).
                let m = r
                    .moved(&pa, &pb, 1e-12, 1e-12)
                    .expect("unmoved contact kept");
                assert!((m.overlap - c.overlap).abs() <= 1e-12 * len, "{m:?} {c:?}");
                assert!((m.normal - c.normal).norm() <= 1e-12);
                assert!((m.point - c.point).norm() <= 1e-12 * len);
                // A common rigid motion (turn about a random point, then shift) changes nothing.
                let q = Quat::from_axis_angle(
                    V3::new(rng.range(-1.0, 1.0), 0.3, rng.range(-1.0, 1.0)),
                    rng.range(-3.0, 3.0),
                );
                let z = V3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), 0.5);
                let shift = V3::new(0.3, -1.1, 2.0);
                let common = |x: &Pose| {
                    pose(
                        z + q.rotate(x.position - z) + shift,
                        (q * x.orientation).normalized().unwrap(),
                    )
                };
                let m = r
                    .moved(&common(&pa), &common(&pb), 1e-9 * len, 1e-9)
                    .expect("a common rigid motion keeps the contact");
                assert!((m.overlap - c.overlap).abs() <= 1e-11 * len);
                assert!((m.normal - q.rotate(c.normal)).norm() <= 1e-11);
                // A pure relative shift of B by t is refused below |t| and kept above.
                let t = V3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                )
                .normalized()
                .unwrap()
                    * (1e-3 * len);
                let pbt = pose(pb.position + t, pb.orientation);
                assert!(r.moved(&pa, &pbt, 0.99e-3 * len, 1.0).is_none());
                assert!(r.moved(&pa, &pbt, 1.01e-3 * len, 1.0).is_some());
                // A relative turn of B by `th` about an axis across the normal is refused
                // below the turn threshold.
                let th = 1e-3;
                let across = c
                    .normal
                    .cross(V3::new(0.2, 1.0, -0.4))
                    .normalized()
                    .unwrap();
                let qt = Quat::from_axis_angle(across, th);
                let pbr = pose(pb.position, (qt * pb.orientation).normalized().unwrap());
                assert!(r.moved(&pa, &pbr, 1.0, 0.99 * th).is_none());
                // A small relative motion of size h (shift h L, turn h, the same direction and
                // axis for each h): against a fresh solve.
                let dir = V3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                )
                .normalized()
                .unwrap();
                let ax = V3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                );
                let mut err = [f64::NAN; 2];
                for (j, &h) in hs.iter().enumerate() {
                    let qm = Quat::from_axis_angle(ax, h);
                    let pbm = pose(
                        pb.position + dir * (h * len),
                        (qm * pb.orientation).normalized().unwrap(),
                    );
                    let e = sq_pair(a, &pa, b, &pbm, None, &p);
                    let Some(ce) = e.contact.filter(|_| e.status == SqStatus::Contact) else {
                        continue;
                    };
                    // (None: moved apart, for the shallowest contacts at h = 1e-2.)
                    let Some(m) = r.moved(&pa, &pbm, len, 1.0) else {
                        continue;
                    };
                    err[j] = (m.overlap - ce.overlap).abs() / len;
                    // Bound: first order with the overlap as coefficient, plus second order.
                    worst[j] = worst[j].max(err[j] / (h * c.overlap / len + h * h));
                    worst_n[j] = worst_n[j].max((m.normal - ce.normal).norm() / h);
                }
                if err[0] > 1e-13 && err[1].is_finite() {
                    growth.push(err[1] / err[0]);
                }
            }
        }
    }
    growth.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let q = |f: f64| growth[((growth.len() - 1) as f64 * f) as usize];
    eprintln!(
        "{cases} contacts; max overlap error / (h δ + h² L): {worst:?}; max normal error / h: \
         {worst_n:?}; error growth for a tenfold motion: 10 % {:.1}, median {:.1}, 90 % {:.1}",
        q(0.1),
        q(0.5),
        q(0.9)
    );
    // |Δδ| ≤ C (h δ + h² L) with C of order one, on every contact: the midway-point overlap
    // is not exactly the penetration depth, so its change has a first-order part with the
    // overlap itself as coefficient (a tenfold motion: median growth ≈ 14, not 100), and the
    // rest is second order. An error of first order in h L (a wrong frame, a stale point)
    // would give C ≈ L/δ ≥ 20.
    assert!(worst[0] < 3.0 && worst[1] < 3.0, "{worst:?}");
    assert!(cases >= 600, "{cases}");
    // The normal is first order (measured ≤ 4.9 h).
    assert!(worst_n[0] < 10.0 && worst_n[1] < 10.0, "{worst_n:?}");
}

/// A cylinder solve that meets no finite value (a non-finite pose) reports no contact and
/// `converged == false` (the World counts it), for either side of the wall.
#[test]
fn cylinder_solve_without_a_finite_value_is_not_converged() {
    let cube = Superquadric::new(1.0, 1.0, 1.0, 8.0, 8.0).unwrap();
    let bad = Pose::new(
        V3::new(9.5, 0.0, 0.0),
        Quat {
            w: f64::NAN,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
    );
    for side in [CylinderSide::Inside, CylinderSide::Outside] {
        let r = if side == CylinderSide::Inside {
            10.0
        } else {
            9.0
        };
        let o = sq_cylinder(&cube, &bad, V3::ZERO, V3::Z, r, side, &SqParams::default());
        assert!(o.contact.is_none() && !o.converged, "{side:?}: {o:?}");
    }
}
