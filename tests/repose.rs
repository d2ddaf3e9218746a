//! The reduced angle-of-repose test (src/repose.rs; seed §4.2): 300 particles in a cylinder of
//! radius 5 D on a disk of the same radius, lifted at 0.2 √(gD). The angle of repose and the
//! heap height must grow with the protruding coefficient β, and spheres without rolling
//! friction (equal volume to the β = 0.5 clump) must give a lower heap than β = 0.5 clumps.
//!
//! Measured at commit time (loaded 2-core machine, 57 s for the three cases): spheres 0.0° (6
//! left on the disk, all touching it: height 0.69 D = their radius), β = 0.2: 2.4°, height
//! 1.22 D, 32 on the disk; β = 0.5: 7.3°, height 1.78 D, 35 on the disk (with a faster lift,
//! 0.5 √(gD): 3.3° and 9.5°). The margins below are about half the measured differences; a
//! shape-blind result (all cases equal within noise) fails them. The angles are low because
//! these clumps are round: one β = 0.5 clump on a plane already tips at 9° (see
//! tests/clump_world.rs), and the heap is two to three particles high on a 5 D disk.
use tsubu::repose::{run, Outcome, Params, Shape, SqKind};

fn case(shape: Shape) -> Outcome {
    case_n(shape, 300)
}

fn case_n(shape: Shape, n: u32) -> Outcome {
    let o = run(&Params::reduced(shape, n)).unwrap();
    println!(
        "{}: on disk {}, heap height {:.2} D, angle {:.1} deg ({} points, rms {:.2} D), {} steps, {:.1} s",
        o.label,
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

#[test]
fn repose_angle_grows_with_beta_and_spheres_flow_out() {
    let d = 0.01;
    let sphere = case(Shape::Sphere { beta_volume: 0.5 });
    let b02 = case(Shape::Clump { beta: 0.2 });
    let b05 = case(Shape::Clump { beta: 0.5 });
    assert!(
        angle(&b05) > angle(&b02) + 2.0,
        "angle grows with beta: {:.1} (0.5) vs {:.1} (0.2)",
        angle(&b05),
        angle(&b02)
    );
    assert!(
        angle(&b05) > angle(&sphere) + 4.0,
        "beta = 0.5 clumps pile steeper than rolling spheres: {:.1} vs {:.1}",
        angle(&b05),
        angle(&sphere)
    );
    assert!(
        b05.heap_height > b02.heap_height + 0.2 * d,
        "heap height grows with beta: {:.2} D vs {:.2} D",
        b05.heap_height / d,
        b02.heap_height / d
    );
    assert!(b02.heap_height > sphere.heap_height + 0.2 * d);
    assert!(
        b05.on_disk > 3 * sphere.on_disk.max(1),
        "clumps stay on the disk"
    );
    // A heap at rest (kinetic energy per particle on the disk below 1e-4 m g D).
    for o in [&sphere, &b02, &b05] {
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
