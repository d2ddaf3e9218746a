//! The scene-level fluid (`[fluid]`, src/fluid_scene.rs) and the reduced binary fluidised bed
//! (scenes/fluidized_bed_small.toml; seed §3.1, Feng & Yu 2004, VALIDATION.md §3).
use std::path::{Path, PathBuf};
use tsubu::fluid_scene::{analyse, FluidRun};
use tsubu::run::{run_scene, RunOptions};
use tsubu::scene::Scene;

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn small_src() -> String {
    std::fs::read_to_string(scenes_dir().join("fluidized_bed_small.toml")).unwrap()
}

/// The reduced scene with its inflow velocity replaced.
fn small_at(u: f64) -> Scene {
    let src = small_src();
    let old = "inlet_velocity = 0.8 ";
    assert!(src.contains(old));
    let src = src.replace(old, &format!("inlet_velocity = {u:?} "));
    Scene::parse(&src, "fluidized_bed_small.toml", "x").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn reduced_scene_parses_builds_runs_and_conserves_fluid_mass() {
    let scene = Scene::load(scenes_dir().join("fluidized_bed_small.toml")).unwrap();
    let spec = scene
        .fluid
        .clone()
        .expect("the reduced scene has a [fluid]");
    assert_eq!(spec.grid.n, [4, 1, 16]);
    assert_eq!(spec.coupling_interval, 10);
    let mut world = scene.build().unwrap();
    assert_eq!(world.len(), 720);
    let mut f = FluidRun::new(&spec, &world).unwrap();
    let v_box = 0.02 * 0.004 * 0.08;
    let mut inflow = 0.0;
    for _ in 0..2000 {
        f.step(&mut world).unwrap();
        if let Some(st) = f.coupler.last_fluid_stats() {
            assert!(st.pressure_residual <= st.pressure_tolerance);
            inflow = st.inflow;
        }
    }
    assert_eq!(f.coupler.fluid_steps(), 200);
    // Inflow through the distributor: 0.8 m/s × 20 × 4 mm.
    assert!((inflow - 0.8 * 0.02 * 0.004).abs() < 1e-12 * inflow.max(1.0));
    // Fluid volume (mass / ρ): the change equals the net inflow, to round-off of the total
    // throughput (200 steps × 1e-4 s × 6.4e-5 m³/s = 1.28e-6 m³).
    let through = 200.0 * 1e-4 * inflow;
    let dv = f.fluid_volume() - f.volume0;
    assert!(
        (dv - f.net_inflow).abs() < 1e-9 * through,
        "volume change {dv:e} vs net inflow {:e}",
        f.net_inflow
    );
    // Total solid volume stays in the box: fluid volume = box − solids.
    let vs: f64 = world
        .radii()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum();
    assert!(((v_box - vs) - f.fluid_volume()).abs() < 1e-9 * v_box);
    // No NaN anywhere.
    let fl = f.coupler.fluid();
    assert!(fl.solver().p().iter().all(|p| p.is_finite()));
    assert!(fl.solver().u_cell().iter().all(|u| u.is_finite()));
    assert!(world.positions().iter().all(|x| x.is_finite()));
    assert!(world.velocities().iter().all(|v| v.is_finite()));
}

#[test]
fn run_driver_writes_fluid_vtk_and_bed_csv() {
    let scene = Scene::load(scenes_dir().join("fluidized_bed_small.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("tsubu_fluid_bed_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = RunOptions {
        out_dir: dir.clone(),
        steps: Some(1000),
        progress: false,
        write_files: true,
        checkpoint: None,
    };
    run_scene(&scene, &opts).unwrap();
    let vtk = std::fs::read_to_string(dir.join("fluid_00000000.vtk")).unwrap();
    assert!(vtk.contains("DATASET STRUCTURED_POINTS"));
    assert!(vtk.contains("DIMENSIONS 4 1 16"));
    assert!(vtk.contains("SCALARS eps") && vtk.contains("SCALARS p") && vtk.contains("VECTORS u"));
    assert!(dir.join("fluid_00001000.vtk").exists());
    let csv = std::fs::read_to_string(dir.join("bed.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("step,time,inlet_velocity,bed_height,lacey"));
    // Rows at 0, 500, 1000.
    assert_eq!(lines.len(), 4, "{csv}");
    assert!(lines[0].ends_with("small_frac_layer3"));
    let last: Vec<f64> = lines[3].split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!(last[0], 1000.0);
    assert!(last.iter().all(|x| x.is_finite()), "{}", lines[3]);
    // 50/50 by mass.
    assert!((last[5] - 0.5).abs() < 1e-9, "{}", last[5]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lacey_index_of_known_beds() {
    // Hand-made beds: 4 groups of 100 particles 10 mm apart in height; small in the top two
    // groups and large in the bottom two (segregated: σ² ≈ σ0², M ≈ 0), or small and large
    // alternating in every group (mixed: σ² ≈ 0, M ≈ 1).
    use tsubu::tsubu_core::{Material, ParticleSpec, World, WorldConfig, V3};
    let make = |segregated: bool| -> World {
        let cfg = WorldConfig::new(1e-6, V3::ZERO, V3::new(0.1, 0.1, 0.1), 0.001, 400);
        let mut w = World::new(cfg).unwrap();
        w.add_material(Material::new(1e6, 0.3, 2500.0)).unwrap();
        let mut ps = Vec::new();
        for k in 0..4 {
            for i in 0..100 {
                let small = if segregated { k >= 2 } else { i % 2 == 0 };
                let r = if small { 0.0005 } else { 0.001 };
                // Heights 0.0..0.04 → layer k (bed height: the 99 % point).
                let z = 0.01 * k as f64 + 0.002 + 0.00006 * i as f64;
                ps.push(ParticleSpec::at(
                    V3::new(
                        0.004 * (i % 20) as f64 + 0.01,
                        0.004 * (i / 20) as f64 + 0.01,
                        z,
                    ),
                    r,
                    0,
                ));
            }
        }
        w.add_particles(&ps).unwrap();
        w
    };
    let seg = analyse(&make(true), 0.0, 4);
    let mix = analyse(&make(false), 0.0, 4);
    // Mass fraction of small: 200 × 1 / (200 × 1 + 200 × 8) = 1/9.
    let p = 1.0 / 9.0;
    assert!((seg.small_fraction - p).abs() < 1e-12);
    eprintln!("segregated {seg:?}\nmixed {mix:?}");
    // The Lacey formula from the reported layers (all non-empty here).
    assert!(
        seg.layer_count.iter().all(|&c| c > 0),
        "{:?}",
        seg.layer_count
    );
    let s0 = p * (1.0 - p);
    // Mass per layer from the counts: small 1, large 8 (units of the small sphere's mass).
    let m: Vec<f64> = (0..4)
        .map(|l| {
            let c = seg.layer_count[l] as f64;
            let x = seg.layer_small_fraction[l];
            // x = ns/(ns + 8 nl), c = ns + nl → ns = 8 x c/(1 + 7 x).
            let ns = 8.0 * x * c / (1.0 + 7.0 * x);
            ns + 8.0 * (c - ns)
        })
        .collect();
    let mt: f64 = m.iter().sum();
    let s2: f64 = (0..4)
        .map(|l| m[l] / mt * (seg.layer_small_fraction[l] - p).powi(2))
        .sum();
    let nbar = seg.layer_count.iter().sum::<u32>() as f64 / 4.0;
    let want = (s0 - s2) / (s0 - s0 / nbar);
    assert!((seg.lacey - want).abs() < 1e-12, "{} vs {want}", seg.lacey);
    // Segregated: near 0; mixed in every layer: near 1 (σ² ≈ 0 → M = 1/(1 − 1/n̄) ≈ 1.01).
    assert!(seg.lacey.abs() < 1e-9, "{}", seg.lacey);
    assert!(mix.lacey > 0.99 && mix.lacey < 1.02, "{}", mix.lacey);
}

/// Time-averaged bed state of the reduced scene at inflow `u`: the means over the samples
/// every 1000 steps (0.01 s) with `t >= t0` of a run of `steps` DEM steps.
struct BedMeans {
    lacey: f64,
    top: f64,
    bottom: f64,
    bed_height: f64,
    dp: f64,
    weight: f64,
    samples: u32,
}

fn bed_means(u: f64, steps: u64, t0: f64) -> BedMeans {
    let scene = small_at(u);
    let spec = scene.fluid.clone().unwrap();
    let mut world = scene.build().unwrap();
    let mut f = FluidRun::new(&spec, &world).unwrap();
    let nl = spec.layers as usize;
    let mut m = BedMeans {
        lacey: 0.0,
        top: 0.0,
        bottom: 0.0,
        bed_height: 0.0,
        dp: 0.0,
        weight: 0.0,
        samples: 0,
    };
    for k in 1..=steps {
        f.step(&mut world).unwrap();
        if k % 1000 == 0 && world.time() >= t0 - 1e-9 {
            let a = analyse(&world, 0.0, spec.layers);
            assert!(a.lacey.is_finite(), "{a:?}");
            m.lacey += a.lacey;
            m.top += a.layer_small_fraction[nl - 1];
            m.bottom += a.layer_small_fraction[0];
            m.bed_height += a.bed_height;
            m.dp += f.pressure_drop();
            m.samples += 1;
        }
    }
    let n = m.samples as f64;
    m.lacey /= n;
    m.top /= n;
    m.bottom /= n;
    m.bed_height /= n;
    m.dp /= n;
    // Buoyant bed weight per distributor area (20 × 4 mm), Pa.
    let vs: f64 = world
        .radii()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum();
    m.weight = vs * (2500.0 - 1.205) * 9.81 / (0.02 * 0.004);
    m
}

/// The segregation/mixing trend of the binary bed (seed §3.1, Feng & Yu 2004; issue 6) on the
/// reduced scene (720 spheres, 1 mm + 2 mm at 50/50 by mass, 20 × 4 mm column, 4 × 1 × 16
/// cells), 1 s from a loose mixed cloud, averaged over t ∈ [0.4, 1.0] s (61 samples; the
/// first 0.4 s are the pour into the gas flow and the start-up: the low-velocity bed is still
/// settling into its segregated state, M falls from 1.0 to ≈ 0.8 over that time).
///
/// Velocities, by the fluidisation state (the reduced column's walls carry part of the bed, so
/// the absolute velocities of the full bed do not carry over): at 0.8 and 1.0 m/s this bed
/// stays packed (pressure drop below the weight); 1.3 m/s (2.4 U_mf of the 1 mm, 1.2 U_mf of
/// the 2 mm spheres, Wen–Yu) fluidises the small spheres and leaves the large ones barely
/// moving (Feng & Yu's 1.4 m/s state: small rich at the top, large at the bottom); 2.0 m/s
/// fluidises both (pressure drop near the bed weight, bed doubled in height: Feng & Yu's
/// 1.6 m/s state). Measured (scene seed 11 / 12 / 13): at 1.3 m/s top-layer small fraction
/// 0.962 / 0.940 / 0.947, bottom 0.212 / 0.198 / 0.227; M_avg(1.3) = 0.661 / 0.702 / 0.693,
/// M_avg(2.0) = 0.952 / 0.970 / 0.856. A random mixture has M ≈ 1 and equal layers, so it
/// fails every check below.
#[test]
fn reduced_bed_segregates_low_and_mixes_high() {
    let (t0, steps) = (0.4, 100_000);
    let (lo, hi) = std::thread::scope(|s| {
        let a = s.spawn(|| bed_means(1.3, steps, t0));
        let b = s.spawn(|| bed_means(2.0, steps, t0));
        (a.join().unwrap(), b.join().unwrap())
    });
    eprintln!(
        "1.3 m/s: M {:.3}, top {:.3}, bottom {:.3}, bed {:.1} mm, dp {:.0} Pa (weight {:.0}); \
         2.0 m/s: M {:.3}, top {:.3}, bottom {:.3}, bed {:.1} mm, dp {:.0} Pa ({} samples)",
        lo.lacey,
        lo.top,
        lo.bottom,
        1e3 * lo.bed_height,
        lo.dp,
        lo.weight,
        hi.lacey,
        hi.top,
        hi.bottom,
        1e3 * hi.bed_height,
        hi.dp,
        hi.samples
    );
    assert_eq!(lo.samples, 61);
    // Lower velocity: small spheres rich at the top, large at the bottom.
    assert!(
        lo.top - lo.bottom > 0.5,
        "top {} bottom {}",
        lo.top,
        lo.bottom
    );
    assert!(lo.lacey < 0.8, "M(1.3) = {}", lo.lacey);
    // Higher velocity: better mixed.
    assert!(
        hi.lacey > lo.lacey + 0.1,
        "M(2.0) = {} vs M(1.3) = {}",
        hi.lacey,
        lo.lacey
    );
    // ... because the whole bed is fluidised: it expands and carries (nearly) its weight
    // (the pressure drop between the bottom and top cell rows misses the lower half of the
    // first row, ≈ 10 % of the bed).
    assert!(
        hi.bed_height > 1.5 * lo.bed_height,
        "{} vs {}",
        hi.bed_height,
        lo.bed_height
    );
    assert!(
        hi.dp > 0.8 * hi.weight,
        "dp {} vs weight {}",
        hi.dp,
        hi.weight
    );
}

fn err_of(src: &str) -> tsubu::scene::SceneError {
    match Scene::parse(src, "bad.toml", "bad") {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    }
}

fn line_of(src: &str, needle: &str) -> u32 {
    src.lines().position(|l| l.starts_with(needle)).unwrap() as u32 + 1
}

#[test]
fn bad_fluid_input_names_the_key_and_line() {
    let src = small_src();
    // Cells smaller than the 2 mm particles.
    let s = src.replace("cells = [4, 1, 16] ", "cells = [4, 1, 50] ");
    let e = err_of(&s);
    assert_eq!(e.key.as_deref(), Some("fluid.cells"));
    assert_eq!(e.line, Some(line_of(&s, "cells = ")));
    assert!(
        e.message.contains("smaller than the largest particle"),
        "{e}"
    );
    // A missing required key (TOML error: the message names it).
    let s = src.replace("density = 1.205 ", "# density = 1.205 ");
    let e = err_of(&s);
    assert!(e.message.contains("density"), "{e}");
    assert!(e.line.is_some());
    // An unknown key.
    let s = src.replace("layers = 4", "layers = 4\nlayer_count = 3");
    let e = err_of(&s);
    assert!(e.message.contains("layer_count"), "{e}");
    assert_eq!(e.line, Some(line_of(&s, "layer_count")));
    // An unstable fluid step: 1000 DEM steps per fluid step at 0.8 m/s / 0.3 in 5 mm cells.
    let s = src.replace("coupling_interval = 10 ", "coupling_interval = 1000 ");
    let e = err_of(&s);
    assert_eq!(e.key.as_deref(), Some("fluid.coupling_interval"));
    assert_eq!(e.line, Some(line_of(&s, "coupling_interval")));
    // Limit 0.5 × 5 mm / (0.8/0.3 m/s) = 9.375e-4 s → at most 93 steps.
    assert!(e.message.contains("coupling_interval <= 93"), "{e}");
    // Out-of-range values.
    for (from, to, key) in [
        ("eps_min = 0.3", "eps_min = 1.5", "fluid.eps_min"),
        (
            "viscosity = 1.8e-5 ",
            "viscosity = -1.0 ",
            "fluid.viscosity",
        ),
        (
            "coupling_interval = 10 ",
            "coupling_interval = 0 ",
            "fluid.coupling_interval",
        ),
        ("layers = 4", "layers = 1", "fluid.layers"),
    ] {
        let s = src.replace(from, to);
        let e = err_of(&s);
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
        assert!(e.line.is_some(), "{e}");
        assert!(e.message.contains("must be"), "{e}");
    }
    // A kernel without its bandwidth.
    let s = src.replace("void_method = \"divided\"", "void_method = \"kernel\"");
    let e = err_of(&s);
    assert_eq!(e.key.as_deref(), Some("fluid.kernel_bandwidth"), "{e}");
    // A bad enum value (TOML error naming the variants).
    let s = src.replace("drag = \"gidaspow\"", "drag = \"stokes\"");
    let e = err_of(&s);
    assert!(e.message.contains("gidaspow"), "{e}");
}

/// Cost split of the coupled step on the full 25 000-sphere bed (a bench, not a check: run with
/// `cargo test --release --test fluid_bed cost_split -- --ignored --nocapture`).
#[test]
#[ignore]
fn cost_split_full_bed() {
    use std::time::{Duration, Instant};
    let scene = Scene::load(scenes_dir().join("fluidized_bed_binary.toml")).unwrap();
    let spec = scene.fluid.clone().unwrap();
    let mut world = scene.build().unwrap();
    let mut f = FluidRun::new(&spec, &world).unwrap();
    let (mut t_fluid, mut t_forces, mut t_dem) = (Duration::ZERO, Duration::ZERO, Duration::ZERO);
    let n = 300;
    for k in 0..n {
        let t0 = Instant::now();
        if k % spec.coupling_interval == 0 {
            f.coupler.update_fluid(&world).unwrap();
        }
        let t1 = Instant::now();
        f.coupler.apply_forces(&mut world).unwrap();
        let t2 = Instant::now();
        world.step().unwrap();
        let t3 = Instant::now();
        t_fluid += t1 - t0;
        t_forces += t2 - t1;
        t_dem += t3 - t2;
    }
    let ms = |d: Duration| 1e3 * d.as_secs_f64() / n as f64;
    eprintln!(
        "per DEM step over {n} steps: void fraction + sources + fluid solve (every {}) {:.2} ms, \
         particle forces {:.2} ms, DEM {:.2} ms",
        spec.coupling_interval,
        ms(t_fluid),
        ms(t_forces),
        ms(t_dem)
    );
}

#[test]
fn coupled_scene_run_is_deterministic() {
    let run = || {
        let scene = small_at(1.6);
        let spec = scene.fluid.clone().unwrap();
        let mut world = scene.build().unwrap();
        let mut f = FluidRun::new(&spec, &world).unwrap();
        for _ in 0..1000 {
            f.step(&mut world).unwrap();
        }
        let p: Vec<u64> = f
            .coupler
            .fluid()
            .solver()
            .p()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        (world.state_hash(), p)
    };
    assert_eq!(run(), run());
}

/// The coupled step gives the same bits on one and on two threads (the particle-force pass runs
/// in fixed chunks of particles in parallel, as the DEM passes do).
#[test]
fn coupled_run_is_the_same_on_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let scene = small_at(1.6);
            let spec = scene.fluid.clone().unwrap();
            let mut world = scene.build().unwrap();
            let mut f = FluidRun::new(&spec, &world).unwrap();
            for _ in 0..600 {
                f.step(&mut world).unwrap();
            }
            let forces: Vec<[u64; 3]> = f
                .coupler
                .exchange()
                .forces()
                .iter()
                .map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                .collect();
            assert_eq!(forces.len(), 720);
            (world.state_hash(), forces)
        })
    };
    assert_eq!(run(1), run(2));
}
