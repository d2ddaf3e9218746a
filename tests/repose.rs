//! The reduced angle-of-repose test (src/repose.rs; seed §4.2): 300 particles in a cylinder of
//! radius 5 D on a disk of the same radius, lifted at 0.2 √(gD). Over an ensemble of fills, the
//! angle of repose and the heap height must grow with the protruding coefficient β; spheres
//! without rolling friction (equal volume to the β = 0.5 clump) flow off the disk, clumps stay.
//!
//! A single fill of 300 particles is too small to rank β = 0.2 against β = 0.5: the heap is
//! two or three particles high, and a change of the summation order of the forces (bits only)
//! moved one fill's β = 0.5 angle from 7.3° to 1.5° and its β = 0.2 height from 1.22 D to
//! 0.57 D. The test therefore compares the means over four fill seeds (2026, 1, 2, 3).
//! Measured at commit time (release CLI, `tsubu repose --n 300 --radius 5 --betas 0.2,0.5
//! --seed S`, the same cases): spheres 0.0°, height 0.69 D (= their radius: 2–5 left, all
//! touching the disk); β = 0.2: angles 1.6 / 5.4 / 0.0 / −0.1° (mean 1.7°), heights
//! 1.24 / 1.48 / 0.57 / 0.57 D (mean 0.97 D), 28–35 on the disk; β = 0.5: 1.5 / 14.5 / 14.1 /
//! 8.7° (mean 9.7°), 1.57 / 1.95 / 1.79 / 1.85 D (mean 1.79 D), 33–38 on the disk. The margins
//! below are about half the measured differences of the means; a shape-blind result fails
//! them. The angles are low because these clumps are round: one β = 0.5 clump on a plane
//! already tips at 9° (see tests/clump_world.rs). The full-size ensemble is in
//! benches/repose_ensemble/.
use tsubu::repose::{run, Outcome, Params, Shape, SqKind};

fn case(shape: Shape) -> Outcome {
    case_n(shape, 300)
}

fn case_n(shape: Shape, n: u32) -> Outcome {
    case_params(&Params::reduced(shape, n))
}

/// Run one case and print its outcome.
fn case_params(p: &Params) -> Outcome {
    let o = run(p).unwrap();
    println!(
        "{} seed {}: on disk {}, heap height {:.2} D, angle {:.1} deg ({} points, rms {:.2} D), {} steps, {:.1} s",
        o.label,
        p.seed,
        o.on_disk,
        o.heap_height / 0.01,
        o.angle_deg,
        o.fit_points,
        o.fit_rms / 0.01,
        o.steps,
        o.wall_s
    );
    println!("  not converged (pair, wall): {:?}", o.not_converged);
    o
}

/// The angle, with "no heap" (fewer than 3 surface points) as 0°.
fn angle(o: &Outcome) -> f64 {
    if o.angle_deg.is_nan() {
        0.0
    } else {
        o.angle_deg
    }
}

/// The case for each fill seed, two at a time (each on a one-thread pool).
fn ensemble(shape: Shape, seeds: &[u64]) -> Vec<Outcome> {
    let one = |seed: u64| {
        let mut p = Params::reduced(shape, 300);
        p.seed = seed;
        #[cfg(feature = "rayon")]
        let o = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| case_params(&p));
        #[cfg(not(feature = "rayon"))]
        let o = case_params(&p);
        o
    };
    let mut out = Vec::new();
    for pair in seeds.chunks(2) {
        std::thread::scope(|sc| {
            let hs: Vec<_> = pair.iter().map(|&s| sc.spawn(move || one(s))).collect();
            for h in hs {
                out.push(h.join().unwrap());
            }
        });
    }
    out
}

fn mean(v: &[Outcome], f: impl Fn(&Outcome) -> f64) -> f64 {
    v.iter().map(f).sum::<f64>() / v.len() as f64
}

#[test]
fn repose_angle_grows_with_beta_and_spheres_flow_out() {
    let d = 0.01;
    let seeds = [2026, 1, 2, 3];
    let sphere = case(Shape::Sphere { beta_volume: 0.5 });
    let b02 = ensemble(Shape::Clump { beta: 0.2 }, &seeds);
    let b05 = ensemble(Shape::Clump { beta: 0.5 }, &seeds);
    let (a02, a05) = (mean(&b02, angle), mean(&b05, angle));
    let (h02, h05) = (mean(&b02, |o| o.heap_height), mean(&b05, |o| o.heap_height));
    assert!(
        a05 > a02 + 4.0,
        "mean angle grows with beta: {a05:.1} (0.5) vs {a02:.1} (0.2)"
    );
    assert!(
        a05 > angle(&sphere) + 4.0,
        "beta = 0.5 clumps pile steeper than rolling spheres: {a05:.1} vs {:.1}",
        angle(&sphere)
    );
    assert!(
        h05 > h02 + 0.4 * d,
        "mean heap height grows with beta: {:.2} D vs {:.2} D",
        h05 / d,
        h02 / d
    );
    assert!(
        h05 > sphere.heap_height + 0.5 * d,
        "beta = 0.5 clumps pile higher than spheres: {:.2} D vs {:.2} D",
        h05 / d,
        sphere.heap_height / d
    );
    // Spheres roll off; clumps of either beta stay, in every fill.
    for o in b02.iter().chain(&b05) {
        assert!(
            o.on_disk > 3 * sphere.on_disk.max(1),
            "{}: {} on the disk vs {} spheres",
            o.label,
            o.on_disk,
            sphere.on_disk
        );
    }
    // Heaps at rest (kinetic energy per particle on the disk below 1e-4 m g D).
    for o in b02.iter().chain(&b05).chain([&sphere]) {
        assert!(
            o.final_ke < 1e-4,
            "{}: still moving ({:.1e} m g D)",
            o.label,
            o.final_ke
        );
    }
}

/// The superquadric shape sweep (seed §4.4, Fig. 13), reduced: 150 particles of the volume of a
/// sphere of diameter D on the 5 D disk. Measured at commit time (loaded machine, 66–117 s for
/// the three): superquadric spheres flow out (15 left, height 0.50 D, 0°), cylinders (n1 = 8,
/// n2 = 2) 121 left, 1.96 D, 15.2°; cubes (n = 8) 130 left, 2.06 D, 4.0° (the cube's fitted
/// angle moved from 8.4° with a change of the cylinder-rim rule: not asserted). The margins
/// are about half the measured differences.
#[test]
fn repose_heap_depends_on_the_superquadric_shape() {
    let d = 0.01;
    let sphere = case_n(Shape::Superquadric(SqKind::Sphere), 150);
    let cyl = case_n(Shape::Superquadric(SqKind::Cylinder), 150);
    let cube = case_n(Shape::Superquadric(SqKind::Cube), 150);
    for o in [&cyl, &cube] {
        assert!(
            o.heap_height > sphere.heap_height + 0.7 * d,
            "{}: heap height {:.2} D vs spheres {:.2} D",
            o.label,
            o.heap_height / d,
            sphere.heap_height / d
        );
        assert!(
            o.on_disk > 4 * sphere.on_disk.max(1),
            "{}: {} on the disk vs {} spheres",
            o.label,
            o.on_disk,
            sphere.on_disk
        );
    }
    assert!(
        angle(&cyl) > angle(&sphere) + 8.0,
        "cylinders pile steeper than spheres: {:.1} vs {:.1}",
        angle(&cyl),
        angle(&sphere)
    );
    assert_eq!(sphere.not_converged, (0, 0));
    // Rolling spheres (no rolling friction) need not come to rest; the heaps must.
    for o in [&cyl, &cube] {
        assert_eq!(o.not_converged.0, 0, "{}: pair solves failed", o.label);
        assert!(
            o.final_ke < 1e-4,
            "{}: still moving ({:.1e} m g D)",
            o.label,
            o.final_ke
        );
    }
}

/// The sweep's superquadric shapes have the volume of a sphere of diameter D (closed-form
/// volume) and the stated proportions and exponents.
#[test]
fn superquadric_shapes_have_the_sphere_volume_and_their_proportions() {
    let d = 0.01;
    let v = std::f64::consts::PI * d * d * d / 6.0;
    for k in SqKind::ALL {
        let s = k.shape(d).unwrap();
        let h = s.half_axes();
        assert!(
            ((s.volume() - v) / v).abs() < 1e-12,
            "{}: {} vs {v}",
            k.name(),
            s.volume()
        );
        let (ratio, n) = match k {
            SqKind::Sphere => (1.0, (2.0, 2.0)),
            SqKind::Ellipsoid => (2.0, (2.0, 2.0)),
            SqKind::Cylinder => (1.0, (8.0, 2.0)),
            SqKind::Cube => (1.0, (8.0, 8.0)),
            SqKind::Box => (2.0, (8.0, 8.0)),
        };
        assert_eq!(h.x, h.y, "{}", k.name());
        assert!((h.z / h.x - ratio).abs() < 1e-12, "{}", k.name());
        assert_eq!(s.exponents(), n, "{}", k.name());
        assert_eq!(SqKind::from_name(k.name()), Some(k));
    }
    // The superquadric sphere is the sphere of diameter D.
    let s = SqKind::Sphere.shape(d).unwrap();
    assert!((s.half_axes().x - 0.5 * d).abs() < 1e-15);
}
