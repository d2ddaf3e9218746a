//! Scene files: every shipped scene parses and builds; errors name the key, the line and (for
//! model names) the allowed values.

use std::path::{Path, PathBuf};
use tsubu::scene::{Scene, SceneError};

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn small_box() -> String {
    std::fs::read_to_string(scenes_dir().join("small_box.toml")).unwrap()
}

fn parse(src: &str) -> Result<Scene, SceneError> {
    Scene::parse(src, "test.toml", "test")
}

/// The 1-based line of the first line of `src` that starts with `prefix`.
fn line_of(src: &str, prefix: &str) -> u32 {
    src.lines()
        .position(|l| l.trim_start().starts_with(prefix))
        .unwrap_or_else(|| panic!("no line starts with {prefix:?}")) as u32
        + 1
}

fn err_of(src: &str) -> (SceneError, String) {
    match parse(src) {
        Ok(_) => panic!("expected an error"),
        Err(e) => {
            let s = e.to_string();
            (e, s)
        }
    }
}

#[test]
fn every_scene_parses_and_builds() {
    let mut n = 0;
    for entry in std::fs::read_dir(scenes_dir()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let scene = Scene::load(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(scene.steps > 0, "{}: no steps", p.display());
        let world = scene.build().unwrap_or_else(|e| panic!("{e}"));
        assert!(!world.is_empty(), "{}: no particles", p.display());
        assert!(
            world.len() as u64 <= scene.max_particles(),
            "{}: more particles than the capacity estimate",
            p.display()
        );
        assert_eq!(world.walls().len(), scene.walls.len());
        // The shipped scenes pass the time-step check.
        let (ray, col) = world.critical_steps();
        let t = scene.config.timestep;
        assert!(
            scene.config.dt <= t.rayleigh_fraction * ray
                && scene.config.dt <= t.collision_fraction * col,
            "{}: dt {} too large (Rayleigh {ray}, collision {col})",
            p.display(),
            scene.config.dt
        );
        assert!(
            scene.warnings.is_empty(),
            "{}: {:?}",
            p.display(),
            scene.warnings
        );
        n += 1;
    }
    assert!(
        n >= 3,
        "expected at least default, small_box and a bed scene"
    );
}

#[test]
fn default_scene_is_a_pour() {
    let s = Scene::load(scenes_dir().join("default.toml")).unwrap();
    assert_eq!(s.name, "default");
    let w = s.build().unwrap();
    assert!((1500..=2500).contains(&w.len()), "{} particles", w.len());
    let rmax = w.radii().iter().cloned().fold(0.0, f64::max);
    let rmin = w.radii().iter().cloned().fold(1.0, f64::min);
    assert!(rmin >= 0.001 - 1e-12 && rmax <= 0.0015 + 1e-12);
    assert_eq!(s.config.max_radius, rmax);
}

#[test]
fn building_twice_gives_the_same_world() {
    let s = parse(&small_box()).unwrap();
    let a = s.build().unwrap();
    let b = s.build().unwrap();
    assert_eq!(a.state_hash(), b.state_hash());
    assert_eq!(a.len(), 216);
}

#[test]
fn unknown_key_names_the_key_and_line() {
    let src = small_box().replace(
        "poisson_ratio = 0.3\n",
        "poisson_ratio = 0.3\nyoungs_modulu = 3.0\n",
    );
    let (e, s) = err_of(&src);
    assert!(s.contains("youngs_modulu"), "{s}");
    assert_eq!(e.line, Some(line_of(&src, "youngs_modulu =")), "{s}");
    assert!(
        s.contains(&format!("line {}", line_of(&src, "youngs_modulu ="))),
        "{s}"
    );
    assert!(s.contains("materials.glass"), "names the table: {s}");
    // The valid keys are listed.
    assert!(s.contains("youngs_modulus"), "{s}");
}

#[test]
fn unknown_top_level_section_is_an_error() {
    let src = format!("{}\n[outptu]\nevery = 3\n", small_box());
    let (e, s) = err_of(&src);
    assert!(s.contains("outptu"), "{s}");
    assert_eq!(e.line, Some(line_of(&src, "[outptu]")), "{s}");
}

#[test]
fn unknown_key_in_an_inline_table() {
    let src = small_box().replace(
        "region = { box = { lo =",
        "region = { box = { low = [0.0, 0.0, 0.0], lo =",
    );
    let (e, s) = err_of(&src);
    assert!(s.contains("low"), "{s}");
    assert_eq!(e.line, Some(line_of(&src, "region =")), "{s}");
}

#[test]
fn wrong_type_reports_the_line() {
    let src = small_box().replace("steps = 400", "steps = \"many\"");
    let (e, s) = err_of(&src);
    assert_eq!(e.line, Some(line_of(&src, "steps =")), "{s}");
    assert!(s.contains("invalid type"), "{s}");
    assert!(s.contains("steps = \"many\""), "shows the line: {s}");

    let src = small_box().replace("density = 2500.0", "density = [2500.0]");
    let (e, s) = err_of(&src);
    assert_eq!(e.line, Some(line_of(&src, "density =")), "{s}");

    let src = small_box().replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]");
    let (e, s) = err_of(&src);
    assert_eq!(e.line, Some(line_of(&src, "gravity =")), "{s}");
    assert!(s.contains("length"), "{s}");
}

#[test]
fn unknown_model_name_lists_the_allowed_ones() {
    let cases = [
        (
            "normal = \"hertz\"",
            "normal = \"herz\"",
            &["hertz", "hooke"][..],
        ),
        (
            "damping = \"unclipped\"",
            "damping = \"soft\"",
            &["unclipped", "clipped"][..],
        ),
        (
            "tangential = \"history\"",
            "tangential = \"mindlin\"",
            &["none", "history"][..],
        ),
        (
            "rolling = \"none\"",
            "rolling = \"cdt\"",
            &["none", "constant_torque", "elastic_plastic"][..],
        ),
        (
            "cohesion = \"none\"",
            "cohesion = \"jkr\"",
            &["none", "sjkr"][..],
        ),
        (
            "on_exit = \"error\"",
            "on_exit = \"wrap\"",
            &["error", "remove"][..],
        ),
        (
            "vtk_format = \"binary\"",
            "vtk_format = \"xml\"",
            &["binary", "ascii"][..],
        ),
        (
            "type = \"lattice\"",
            "type = \"hex\"",
            &["lattice", "random"][..],
        ),
        (
            "type = \"rect\"",
            "type = \"sphere\"",
            &["plane", "rect", "disk", "cylinder"][..],
        ),
    ];
    for (from, to, allowed) in cases {
        let src = small_box().replacen(from, to, 1);
        assert_ne!(src, small_box(), "{from} not in small_box.toml");
        let (e, s) = err_of(&src);
        let bad = to.split('"').nth(1).unwrap();
        assert!(s.contains(bad), "{s}");
        for a in allowed {
            assert!(
                s.contains(&format!("`{a}`")),
                "{to}: `{a}` not listed in: {s}"
            );
        }
        assert_eq!(e.line, Some(line_of(&src, to)), "{s}");
    }
    let src = small_box().replace("region = { box =", "region = { sphere =");
    let (_, s) = err_of(&src);
    assert!(s.contains("`box`") && s.contains("`cylinder`"), "{s}");
}

#[test]
fn range_errors_name_the_key_path_and_line() {
    let cases = [
        (
            "youngs_modulus = 5e6",
            "youngs_modulus = -5e6",
            "materials.glass.youngs_modulus",
        ),
        (
            "poisson_ratio = 0.3",
            "poisson_ratio = 0.7",
            "materials.glass.poisson_ratio",
        ),
        (
            "density = 2500.0",
            "density = 0.0",
            "materials.glass.density",
        ),
        ("dt = 1e-5", "dt = 0.0", "simulation.dt"),
        ("skin = 0.0005", "skin = -1.0", "neighbor.skin"),
        (
            "restitution = 0.9",
            "restitution = 1.5",
            "pair_default.restitution",
        ),
        (
            "restitution = 0.8",
            "restitution = -0.1",
            "pair[0].restitution",
        ),
        ("friction = 0.3", "friction = -1.0", "pair[0].friction"),
        ("half_u = 0.008", "half_u = 0.0", "wall[5].half_u"),
        (
            "normal = [0.0, 0.0, 1.0]",
            "normal = [0.0, 0.0, 0.0]",
            "wall[0].normal",
        ),
        ("spacing = 0.0021", "spacing = 0.001", "insert[0].spacing"),
        ("radius = 0.001 ", "radius = -0.001 ", "insert[0].radius"),
        ("jitter = 0.00003", "jitter = -0.1", "insert[0].jitter"),
        (
            "velocity_jitter = [0.2, 0.2, 0.2]",
            "velocity_jitter = [0.2, -0.2, 0.2]",
            "insert[0].velocity_jitter",
        ),
    ];
    for (from, to, key) in cases {
        let src = small_box().replacen(from, to, 1);
        assert_ne!(src, small_box(), "{from} not in small_box.toml");
        let (e, s) = err_of(&src);
        assert_eq!(e.key.as_deref(), Some(key), "{s}");
        assert!(s.contains(key), "{s}");
        assert_eq!(e.line, Some(line_of(&src, to.trim())), "{key}: {s}");
    }
    let src = small_box().replace("hi = [0.017, 0.017, 0.025]", "hi = [0.017, -0.017, 0.025]");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("domain.hi"), "{s}");
}

#[test]
fn references_and_combinations_are_checked() {
    // Unknown material.
    let src = small_box().replacen("material = \"glass\"", "material = \"glas\"", 1);
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("insert[0].material"), "{s}");
    assert!(
        s.contains("glass") && s.contains("steel"),
        "lists the defined ones: {s}"
    );
    // Particles of a rigid material.
    let src = small_box().replacen("material = \"glass\"", "material = \"steel\"", 1);
    let (_, s) = err_of(&src);
    assert!(s.contains("rigid"), "{s}");
    // Geometry keys of another wall type.
    let src = small_box().replace("half_v = 0.008", "half_v = 0.008\nradius = 0.01");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("wall[5].radius"), "{s}");
    // Missing required geometry.
    let src = small_box().replace("half_v = 0.008\n", "");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("wall[5].half_v"), "{s}");
    // Steps and duration together.
    let src = small_box().replace("steps = 400", "steps = 400\nduration = 0.1");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("simulation.duration"), "{s}");
    // Neither.
    let src = small_box().replace("steps = 400\n", "");
    let (_, s) = err_of(&src);
    assert!(s.contains("steps") && s.contains("duration"), "{s}");
    // Hooke without a stiffness.
    let src = small_box().replace("normal = \"hertz\"", "normal = \"hooke\"");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("contact.normal"), "{s}");
    // Hooke with one is fine, and duration works.
    let src = small_box()
        .replace(
            "normal = \"hertz\"",
            "normal = \"hooke\"\nhooke_velocity = 1.0",
        )
        .replace("steps = 400", "duration = 0.002");
    let s = parse(&src).unwrap();
    assert_eq!(s.steps, 200);
    // Region outside the domain.
    let src = small_box().replace(
        "hi = [0.0143, 0.0143, 0.0131]",
        "hi = [0.0143, 0.0143, 0.0531]",
    );
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("insert[0].region"), "{s}");
    // Missing section.
    let src = small_box().replace("[domain]", "[domainx]");
    let (_, s) = err_of(&src);
    assert!(s.contains("domainx"), "{s}");
    // Duplicate wall names.
    let src = small_box().replace("name = \"x_hi\"", "name = \"x_lo\"");
    let (e, s) = err_of(&src);
    assert_eq!(e.key.as_deref(), Some("wall[2].name"), "{s}");
}

#[test]
fn unused_model_parameters_warn() {
    let src = small_box().replace(
        "friction = 0.5\n",
        "friction = 0.5\nrolling_friction = 0.1\n",
    );
    let s = parse(&src).unwrap();
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings); // pair_default, and pair[0] inherits it
    assert!(s.warnings[0].contains("rolling_friction"));
}

#[test]
fn defaults_are_as_documented() {
    let src = r#"
[simulation]
dt = 1e-5
steps = 10
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.01, 0.01, 0.01]
[materials.m]
youngs_modulus = 1e7
poisson_ratio = 0.25
density = 1000.0
[[insert]]
type = "random"
region = { box = { lo = [0.0, 0.0, 0.0], hi = [0.01, 0.01, 0.01] } }
count = 10
radius = 0.0005
material = "m"
"#;
    let s = Scene::parse(src, "x.toml", "x").unwrap();
    assert_eq!(s.name, "x");
    let c = s.config;
    assert_eq!(c.gravity.z, -9.81);
    assert_eq!(c.on_exit, tsubu_core::ExitPolicy::Error);
    assert_eq!(c.max_radius, 0.0005);
    assert_eq!(c.skin, 0.00025);
    assert_eq!(c.contact, tsubu_core::ContactModel::default());
    assert_eq!(c.default_pair, tsubu_core::PairProps::default());
    assert_eq!(c.timestep, tsubu_core::TimestepCheck::default());
    assert_eq!(c.capacity.particles, 10);
    assert_eq!(s.output, tsubu::output::OutputSettings::default());
    assert_eq!(s.output.snapshot_every(10), 1);
    assert_eq!(s.output.snapshot_every(1000), 20);
    assert_eq!(s.build().unwrap().len(), 10);
}
