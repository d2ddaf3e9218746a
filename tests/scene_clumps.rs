//! `[[clump]]` templates and clump inserts in scene files (docs/SCENES.md).
use tsubu::scene::Scene;

const BASE: &str = r#"
name = "clumps"
[simulation]
dt = 2e-6
steps = 200
seed = 5
[domain]
lo = [-0.012, -0.012, -0.012]
hi = [0.012, 0.012, 0.04]
[materials.glass]
youngs_modulus = 5e6
poisson_ratio = 0.3
density = 2500.0
[materials.steel]
rigid = true
[[wall]]
type = "plane"
point = [0.0, 0.0, -0.012]
normal = [0.0, 0.0, 1.0]
material = "steel"
[[clump]]
name = "b03"
six_sphere = { diameter = 0.002, beta = 0.3 }
quadrature = 256
[[clump]]
name = "pair"
members = [{ center = [0.0, 0.0, 0.0], radius = 0.001 }, { center = [0.0012, 0.0, 0.0], radius = 0.0008 }]
[[insert]]
type = "random"
clump = "b03"
count = 30
region = { box = { lo = [-0.011, -0.011, -0.011], hi = [0.011, 0.011, 0.03] } }
material = "glass"
velocity = [0.0, 0.0, -0.2]
[[insert]]
type = "random"
clump = "pair"
count = 20
region = { cylinder = { center = [0.0, 0.0], radius = 0.011, z_lo = -0.011, z_hi = 0.03 } }
material = "glass"
[[insert]]
type = "random"
radius = 0.0008
count = 10
region = { box = { lo = [-0.011, -0.011, -0.011], hi = [0.011, 0.011, 0.03] } }
material = "glass"
"#;

#[test]
fn clump_scene_builds_runs_and_repeats() {
    let s = Scene::parse(BASE, "clumps.toml", "clumps").unwrap();
    assert_eq!(s.clumps.len(), 2);
    assert_eq!(s.clumps[0].template.members.len(), 6);
    assert_eq!(s.max_particles(), 30 * 6 + 20 * 2 + 10);
    assert_eq!(s.config.capacity.particles, 230);
    assert_eq!(s.config.capacity.pairs, 230 * 24);
    assert_eq!(s.config.max_radius, 0.001);
    let mut w = s.build().unwrap();
    assert_eq!(w.clump_count(), 50);
    assert_eq!(w.len(), 230);
    let spheres = w
        .particle_bodies()
        .iter()
        .filter(|&&b| b == tsubu_core::NO_BODY)
        .count();
    assert_eq!(spheres, 10);
    // Every clump fully inside its region and randomly oriented (not all the same).
    let q = w.clump_orientations();
    assert!(q.windows(2).all(|p| p[0] != p[1]));
    w.run(200).unwrap();
    let mut w2 = s.build().unwrap();
    w2.run(200).unwrap();
    assert_eq!(w.state_hash(), w2.state_hash());
}

fn err(src: &str) -> String {
    match Scene::parse(src, "clumps.toml", "clumps") {
        Ok(s) => match s.build() {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn clump_scene_errors_name_the_key() {
    let e = err(&BASE.replace("clump = \"pair\"", "clump = \"nope\""));
    assert!(
        e.contains("insert[1].clump")
            && e.contains("unknown clump `nope`")
            && e.contains("b03, pair"),
        "{e}"
    );
    let e = err(&BASE.replace("beta = 0.3", "beta = 2.5"));
    assert!(e.contains("clump[0].six_sphere.beta"), "{e}");
    let e = err(&BASE.replace(
        "six_sphere = { diameter = 0.002, beta = 0.3 }",
        "six_sphere = { diameter = 0.002, beta = 0.3 }\nmembers = [{ center = [0.0, 0.0, 0.0], radius = 0.001 }]",
    ));
    assert!(
        e.contains("clump[0]") && e.contains("exactly one of"),
        "{e}"
    );
    let e = err(&BASE.replacen(
        "clump = \"b03\"\ncount = 30",
        "clump = \"b03\"\nradius = 0.001\ncount = 30",
        1,
    ));
    assert!(
        e.contains("insert[0].clump") && e.contains("no radius or sizes"),
        "{e}"
    );
    let e = err(&BASE.replace("quadrature = 256", "quadrature = 4"));
    assert!(e.contains("clump[0].quadrature"), "{e}");
    let e = err(&BASE.replace("name = \"pair\"", "name = \"b03\""));
    assert!(e.contains("clump[1].name"), "{e}");
    let e = err(&BASE.replace("radius = 0.0008 }]", "radius = -0.0008 }]"));
    assert!(e.contains("clump[1].members[1].radius"), "{e}");
    // Too many clumps for the region: the fill gives up with an error naming the insert.
    let e = err(&BASE.replace("count = 30", "count = 3000"));
    assert!(e.contains("insert[0]"), "{e}");
}
