//! `[[superquadric]]` shapes, `[superquadric_solver]` and superquadric inserts in scene files
//! (docs/SCENES.md).
use tsubu::scene::Scene;

const BASE: &str = include_str!("../scenes/superquadric_pour.toml");

#[test]
fn superquadric_scene_builds_runs_and_repeats() {
    let s = Scene::parse(BASE, "sq.toml", "sq").unwrap();
    assert_eq!(s.superquadrics.len(), 2);
    assert_eq!(s.sq_params.tol, 1e-10);
    assert_eq!(s.sq_params.max_iter, 30);
    assert_eq!(s.max_particles(), 50);
    let rb = s.superquadrics[1].shape.bounding_radius();
    assert_eq!(s.config.max_radius, rb.max(0.0012));
    let mut w = s.build().unwrap();
    assert_eq!(w.clump_count(), 40);
    assert_eq!(w.len(), 50);
    let shapes = w.particle_shapes();
    let count = |k: u32| shapes.iter().filter(|&&x| x == k).count();
    assert_eq!(count(0), 25);
    assert_eq!(count(1), 15);
    assert_eq!(count(tsubu_core::NO_SHAPE), 10);
    let q = w.clump_orientations();
    assert!(q.windows(2).all(|p| p[0] != p[1]));
    w.run(2000).unwrap();
    let mut w2 = s.build().unwrap();
    w2.run(2000).unwrap();
    assert_eq!(w.state_hash(), w2.state_hash());
    assert_eq!(w.sq_not_converged(), (0, 0));
}

/// `[superquadric_solver] reuse` reaches the world (contacts are moved, the bits differ from
/// the scene without it).
#[test]
fn contact_reuse_is_a_scene_parameter() {
    let src = BASE.replace(
        "curvature = \"gaussian\"",
        "curvature = \"gaussian\"\nreuse = 1e-3",
    );
    assert_ne!(src, BASE);
    let s = Scene::parse(&src, "sq.toml", "sq").unwrap();
    assert_eq!(s.sq_params.reuse, 1e-3);
    assert_eq!(
        Scene::parse(BASE, "sq.toml", "sq").unwrap().sq_params.reuse,
        0.0
    );
    let run = |s: &Scene| {
        let mut w = s.build().unwrap();
        w.run(40_000).unwrap();
        (w.state_hash(), w.sq_reused())
    };
    let (h, n) = run(&s);
    assert!(n > 0, "no contact moved");
    let (h0, n0) = run(&Scene::parse(BASE, "sq.toml", "sq").unwrap());
    assert_eq!(n0, 0);
    assert_ne!(h, h0);
}

fn err(src: &str) -> String {
    match Scene::parse(src, "sq.toml", "sq") {
        Ok(s) => match s.build() {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_superquadric_scenes_are_refused_with_the_key() {
    let e = err(&BASE.replace("superquadric = \"box\"", "superquadric = \"cube\""));
    assert!(e.contains("unknown superquadric `cube`"), "{e}");
    let e = err(&BASE.replace("n1 = 8.0", "n1 = 1.5"));
    assert!(e.contains("superquadric[1].n1"), "{e}");
    let e = err(&BASE.replace("curvature = \"gaussian\"", "curvature = \"flat\""));
    assert!(e.contains("superquadric_solver.curvature"), "{e}");
    let e = err(&BASE.replace(
        "curvature = \"gaussian\"",
        "curvature = \"gaussian\"\nreuse = 0.5",
    ));
    assert!(
        e.contains("superquadric_solver.reuse") && e.contains("0 ..= 0.01"),
        "{e}"
    );
    let e = err(&BASE.replace(
        "superquadric = \"box\"\ncount = 15",
        "superquadric = \"box\"\nradius = 0.001\ncount = 15",
    ));
    assert!(e.contains("no radius"), "{e}");
    let e = err(&BASE.replace(
        "[[superquadric]]\nname = \"ellipsoid\"",
        "[[wall]]\ntype = \"rect\"\ncenter = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\
         u = [1.0, 0.0, 0.0]\nhalf_u = 0.001\nhalf_v = 0.001\nmaterial = \"steel\"\n\
         [[superquadric]]\nname = \"ellipsoid\"",
    ));
    assert!(e.contains("rect wall"), "{e}");
    // A clump may not take a superquadric's name.
    let e = err(&format!(
        "{BASE}\n[[clump]]\nname = \"box\"\nsix_sphere = {{ diameter = 0.001, beta = 0.3 }}\n"
    ));
    assert!(e.contains("unique"), "{e}");
}

const MIXED: &str = include_str!("../scenes/mixed_pour.toml");

/// Clumps and superquadrics in one scene: the clump templates come first, the shapes after
/// them; each insert places its own kind; the run repeats bit for bit and the bodies settle
/// in contact with each other.
#[test]
fn mixed_clump_and_superquadric_scene_builds_runs_and_repeats() {
    let s = Scene::parse(MIXED, "mixed.toml", "mixed").unwrap();
    assert_eq!((s.clumps.len(), s.superquadrics.len()), (1, 1));
    let mut w = s.build().unwrap();
    assert_eq!(w.clump_count(), 60);
    assert_eq!(w.len(), 30 * 6 + 30);
    let shapes = w.particle_shapes();
    assert_eq!(shapes.iter().filter(|&&x| x == 0).count(), 30);
    let tmpl = w.clump_template_of();
    assert_eq!(tmpl.iter().filter(|&&t| t == 0).count(), 30);
    assert_eq!(tmpl.iter().filter(|&&t| t == 1).count(), 30);
    w.run(60_000).unwrap();
    let mut w2 = s.build().unwrap();
    w2.run(60_000).unwrap();
    assert_eq!(w.state_hash(), w2.state_hash());
    assert!(
        w.contact_count() > 30,
        "a heap: {} contacts",
        w.contact_count()
    );
    assert_eq!(w.sq_not_converged(), (0, 0));
}
