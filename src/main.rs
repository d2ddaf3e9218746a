//! `tsubu`: run, check and hash DEM scenes. `tsubu help` prints the usage.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tsubu::checkpoint;
use tsubu::run::{self, RunOptions};
use tsubu::scene::Scene;

// Standard output that may be a closed pipe (`tsubu check scene.toml | head`): a broken pipe
// ends the program quietly with status 0 instead of std's panic; any other write error (a full
// disk) is reported and ends it with status 1.
fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("tsubu: error: writing to standard output: {e}");
    std::process::exit(1);
}
macro_rules! println {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            stdout_failed(e);
        }
    }};
}
macro_rules! print {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout(), $($t)*) {
            stdout_failed(e);
        }
    }};
}

const USAGE: &str = "\
tsubu — a deterministic DEM particle engine

USAGE:
    tsubu run [SCENE.toml] [--out DIR] [--steps N] [--quiet] [--threads N]
              [--checkpoint FILE] [--resume FILE]
    tsubu check SCENE.toml
    tsubu hash SCENE.toml [--steps N] [--threads N]
    tsubu repose [--n N] [--radius R] [--betas B,B,..] [--no-spheres]
                 [--shapes all|K,K,..] [--seed S] [--out DIR] [--threads N]
    tsubu help | --help | -h
    tsubu --version

COMMANDS:
    run      Run a scene (default: scenes/default.toml, a heap poured onto a floor) and write
             VTK snapshots, series.csv and summary.json to DIR (default: out/<scene name>).
    check    Parse and build a scene; report particles, walls, materials and the critical
             time steps. Fails if the time step would be refused.
    hash     Build a scene, run N steps (default: the scene's steps) without output, and print
             the state hash (16 hex digits).
    repose   The angle-of-repose test (seed §4.2): for spheres (rolling friction 0) and
             six-sphere clumps of each β (default 0.2,0.3,0.4,0.5), fill a cylinder of radius
             R D (default 8) on a disk with N particles (default 1500), lift it, measure the
             heap; with --shapes also superquadrics of the volume of a sphere of diameter D
             (seed §4.4: sq-sphere, ellipsoid, cylinder, cube, box; `all`); `--betas none`
             runs no clumps (nor their sphere reference); --seed S places and turns the
             particles from seed S (default 2026), for an ensemble of fills. Writes repose.csv, repose.md and surface_<case>.csv to DIR
             (default out/repose). Plots: python3 scripts/plot_repose.py DIR.

OPTIONS:
    --out DIR          Output directory of `run`.
    --steps N          Steps to run instead of the scene's.
    --quiet, -q        No progress bar and no report (errors are still printed).
    --threads N        Threads for stepping (results are identical for any number).
    --checkpoint FILE  `run`: also write a checkpoint of the final state to FILE.
    --resume FILE      `run`: continue from a checkpoint of the same scene; runs --steps N
                       more steps, or up to the scene's step count.

Scene files are documented in docs/SCENES.md. Exit status: 0 success, 1 the run failed,
2 usage error.";

/// A usage error (exit status 2).
struct Usage(String);

#[derive(Default)]
struct Args {
    command: String,
    scene: Option<PathBuf>,
    out: Option<PathBuf>,
    steps: Option<u64>,
    quiet: bool,
    threads: Option<usize>,
    checkpoint: Option<PathBuf>,
    resume: Option<PathBuf>,
}

fn parse_args(argv: &[String]) -> Result<Args, Usage> {
    let mut a = Args::default();
    let mut it = argv.iter();
    a.command = match it.next() {
        Some(c) => c.clone(),
        None => return Err(Usage("no command given".into())),
    };
    let mut positional: Vec<String> = Vec::new();
    while let Some(arg) = it.next() {
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        let mut value = |name: &str| -> Result<String, Usage> {
            match inline.clone() {
                Some(v) => Ok(v),
                None => it
                    .next()
                    .cloned()
                    .ok_or_else(|| Usage(format!("{name} needs a value"))),
            }
        };
        match flag.as_str() {
            "--out" | "-o" => a.out = Some(PathBuf::from(value("--out")?)),
            "--steps" | "-n" => {
                let v = value("--steps")?;
                a.steps = Some(v.parse().map_err(|_| {
                    Usage(format!(
                        "--steps: `{v}` is not a number of steps (0 or more)"
                    ))
                })?)
            }
            "--threads" | "-j" => {
                let v = value("--threads")?;
                let n: usize = v
                    .parse()
                    .map_err(|_| Usage(format!("--threads: `{v}` is not a number")))?;
                if n == 0 {
                    return Err(Usage("--threads must be at least 1".into()));
                }
                a.threads = Some(n);
            }
            "--checkpoint" => a.checkpoint = Some(PathBuf::from(value("--checkpoint")?)),
            "--resume" => a.resume = Some(PathBuf::from(value("--resume")?)),
            "--quiet" | "-q" => {
                if inline.is_some() {
                    return Err(Usage("--quiet takes no value".into()));
                }
                a.quiet = true
            }
            f if f.starts_with('-') && f.len() > 1 => {
                return Err(Usage(format!("unknown option `{f}`")))
            }
            _ => positional.push(arg.clone()),
        }
    }
    if positional.len() > 1 {
        return Err(Usage(format!(
            "one scene file expected, got {}: {}",
            positional.len(),
            positional.join(" ")
        )));
    }
    a.scene = positional.pop().map(PathBuf::from);
    let cmd = a.command.as_str();
    let only_run = |set: bool, name: &str| -> Result<(), Usage> {
        if set && cmd != "run" {
            Err(Usage(format!("{name} only applies to `tsubu run`")))
        } else {
            Ok(())
        }
    };
    only_run(a.out.is_some(), "--out")?;
    only_run(a.checkpoint.is_some(), "--checkpoint")?;
    only_run(a.resume.is_some(), "--resume")?;
    if cmd == "check" && (a.steps.is_some() || a.threads.is_some()) {
        return Err(Usage("`tsubu check` takes only a scene file".into()));
    }
    if (cmd == "check" || cmd == "hash") && a.scene.is_none() {
        return Err(Usage(format!("`tsubu {cmd}` needs a scene file")));
    }
    Ok(a)
}

/// `scenes/default.toml` of the crate that built this binary, else `./scenes/default.toml`.
fn default_scene() -> PathBuf {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    if built.is_file() {
        built
    } else {
        PathBuf::from("scenes/default.toml")
    }
}

/// Run `f` on a thread of a pool of `n` threads (default: one per core). Running the whole
/// command inside the pool, rather than handing each parallel stage over from the main thread,
/// saves a wake-up and a wait per stage.
#[cfg(feature = "rayon")]
fn in_pool<R: Send>(
    n: Option<usize>,
    f: impl FnOnce() -> Result<R, tsubu::Error> + Send,
) -> Result<R, tsubu::Error> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n.unwrap_or(0))
        .build()
        .map_err(|e| tsubu::Error::Other(format!("cannot start the thread pool: {e}")))?;
    pool.install(f)
}

#[cfg(not(feature = "rayon"))]
fn in_pool<R: Send>(
    _n: Option<usize>,
    f: impl FnOnce() -> Result<R, tsubu::Error> + Send,
) -> Result<R, tsubu::Error> {
    f()
}

fn load_scene(path: &Path, quiet: bool) -> Result<Scene, tsubu::Error> {
    let scene = Scene::load(path)?;
    if !quiet {
        for w in &scene.warnings {
            eprintln!("warning: {}: {w}", scene.file);
        }
    }
    Ok(scene)
}

fn cmd_run(a: &Args) -> Result<(), tsubu::Error> {
    let path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&path, a.quiet)?;
    let mut opts = RunOptions::for_scene(&scene);
    if let Some(o) = &a.out {
        opts.out_dir = o.clone();
    }
    opts.steps = a.steps;
    opts.progress = !a.quiet;
    opts.checkpoint = a.checkpoint.clone();
    let (world, fluid) = match &a.resume {
        Some(p) => {
            let (w, f) = checkpoint::load_with(p)?;
            run::check_resume(&scene, &w)?;
            run::check_resume_fluid(&scene, &w, f.as_ref())?;
            (w, f)
        }
        None => (scene.build()?, None),
    };
    if !a.quiet {
        println!(
            "tsubu {}: scene `{}` ({}), {} particles, {} walls{}, dt = {:e} s, {} steps from step {}",
            tsubu_core::VERSION,
            scene.name,
            scene.file,
            world.len(),
            world.walls().len(),
            match world.meshes().len() {
                0 => String::new(),
                1 => ", 1 mesh".to_string(),
                m => format!(", {m} meshes"),
            },
            world.dt(),
            a.steps
                .unwrap_or_else(|| scene.steps.saturating_sub(world.step_count())),
            world.step_count()
        );
    }
    let r = run::run_world_with(&scene, world, fluid, &opts)?;
    if !a.quiet {
        let s = &r.summary;
        println!(
            "done: {} steps ({:e} s simulated) in {:.2} s wall ({:.2} s stepping, {:.3} M particle-steps/s, {} threads)",
            s.steps,
            s.simulated_time,
            s.wall_time_s,
            s.step_time_s,
            s.particle_steps_per_s / 1e6,
            s.threads
        );
        println!(
            "particles {} (removed {}), contacts {}, wall contacts {}, kinetic energy {:e} J, list builds {}",
            s.particles, s.removed, s.contacts, s.wall_contacts, s.energy.kinetic, s.list_builds
        );
        if s.sq_not_converged > 0 || s.sq_wall_not_converged > 0 || s.rotation_not_converged > 0 {
            println!(
                "not converged: {} superquadric pair solves, {} superquadric cylinder-wall \
                 solves (no force from them that step), {} rigid-body rotation steps",
                s.sq_not_converged, s.sq_wall_not_converged, s.rotation_not_converged
            );
        }
        println!("state hash {}", s.state_hash);
        if !s.files.dir.is_empty() {
            println!(
                "output in {}: {} VTK snapshots, {} CSV rows{}{}",
                s.files.dir,
                s.files.vtk_snapshots,
                s.files.csv_rows,
                if scene.output.summary {
                    ", summary.json"
                } else {
                    ""
                },
                s.files
                    .checkpoint
                    .as_ref()
                    .map(|c| format!(", checkpoint {c}"))
                    .unwrap_or_default()
            );
        }
    }
    Ok(())
}

fn cmd_check(a: &Args) -> Result<(), tsubu::Error> {
    let path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&path, false)?;
    let world = scene.build()?;
    let cfg = world.config();
    println!("scene `{}` ({})", scene.name, scene.file);
    if !scene.description.is_empty() {
        for l in scene.description.lines() {
            println!("  {l}");
        }
    }
    println!("particles      {}", world.len());
    if world.clump_count() > 0 {
        let tmpl = world.clump_template_of();
        let per = |k: usize| tmpl.iter().filter(|&&t| t as usize == k).count();
        for (k, c) in scene.clumps.iter().enumerate() {
            let t = &c.template;
            println!(
                "clump          {}: {} bodies, {} members, volume {:e} m³, bounding radius {:e} m",
                c.name,
                per(k),
                t.members.len(),
                t.volume,
                t.bounding_radius
            );
        }
        for (k, q) in scene.superquadrics.iter().enumerate() {
            let h = q.shape.half_axes();
            let (n1, n2) = q.shape.exponents();
            println!(
                "superquadric   {}: {} bodies, half axes {:e} × {:e} × {:e} m, n1 {n1}, n2 {n2}, volume {:e} m³, bounding radius {:e} m",
                q.name,
                per(scene.clumps.len() + k),
                h.x,
                h.y,
                h.z,
                q.shape.volume(),
                q.shape.bounding_radius()
            );
        }
    }
    println!(
        "walls          {}{}",
        scene.walls.len(),
        if scene.walls.is_empty() {
            String::new()
        } else {
            format!(
                " ({})",
                scene
                    .walls
                    .iter()
                    .map(|w| format!("{}: {}", w.name, w.kind))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    for (k, m) in scene.meshes.iter().enumerate() {
        let mw = &world.meshes()[k];
        println!(
            "mesh           {}: {} ({} triangles, {} vertices, area {:e} m²)",
            m.name,
            scene.mesh_path(m).display(),
            mw.mesh.triangles().len(),
            mw.mesh.vertices().len(),
            mw.mesh.area()
        );
    }
    println!(
        "materials      {}",
        scene
            .materials
            .iter()
            .enumerate()
            .map(|(i, (n, m))| format!("{i} = {n}{}", if m.rigid { " (rigid)" } else { "" }))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "dt             {:e} s, {} steps ({:e} s)",
        cfg.dt,
        scene.steps,
        scene.steps as f64 * cfg.dt
    );
    println!(
        "max radius     {:e} m, skin {:e} m",
        cfg.max_radius, cfg.skin
    );
    let c = &cfg.capacity;
    println!(
        "capacity       particles {}, pairs {}, wall contacts {}, walls {}, materials {}",
        c.particles, c.pairs, c.wall_contacts, c.walls, c.materials
    );
    let (ray, col) = world.critical_steps();
    let t = cfg.timestep;
    let mut ok = true;
    if ray.is_finite() {
        let fr = cfg.dt / ray;
        let fc = cfg.dt / col;
        println!(
            "critical steps Rayleigh {ray:e} s (dt = {:.4} of it, allowed {}), collision {col:e} s at {} m/s (dt = {:.4} of it, allowed {})",
            fr, t.rayleigh_fraction, t.characteristic_velocity, fc, t.collision_fraction
        );
        ok = fr <= t.rayleigh_fraction && fc <= t.collision_fraction;
    } else {
        println!("critical steps (no particles)");
    }
    for w in &scene.warnings {
        println!("warning        {w}");
    }
    if !ok && !t.allow_unstable {
        return Err(tsubu::Error::Other(format!(
            "{}: the time step {:e} s would be refused (lower simulation.dt, or set \
             timestep_check.allow_unstable = true on purpose)",
            scene.file, cfg.dt
        )));
    }
    println!("ok");
    Ok(())
}

fn cmd_hash(a: &Args) -> Result<(), tsubu::Error> {
    let path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&path, true)?;
    let mut world = scene.build()?;
    let steps = a.steps.unwrap_or(scene.steps);
    for _ in 0..steps {
        world.step().map_err(|e| tsubu::Error::Step {
            scene: scene.name.clone(),
            step: world.step_count() + 1,
            time: world.time(),
            source: Box::new(e),
        })?;
    }
    println!("{}", tsubu::hash_hex(world.state_hash()));
    Ok(())
}

fn cmd_repose(argv: &[String]) -> Result<(), String> {
    use tsubu::repose::{self, Params, Shape};
    let mut n: u32 = 1500;
    let mut radius = 8.0;
    let mut betas = vec![0.2, 0.3, 0.4, 0.5];
    let mut spheres = true;
    let mut sq_kinds: Vec<repose::SqKind> = Vec::new();
    let mut out = PathBuf::from("out/repose");
    let mut threads: Option<usize> = None;
    let mut seed: Option<u64> = None;
    let mut it = argv.iter();
    while let Some(a) = it.next() {
        let mut val = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{name} needs a value"))
        };
        match a.as_str() {
            "--seed" => {
                let v = val("--seed")?;
                seed = Some(
                    v.parse()
                        .map_err(|_| format!("--seed: `{v}` is not a number >= 0"))?,
                );
            }
            "--n" => {
                let v = val("--n")?;
                n = v
                    .parse()
                    .ok()
                    .filter(|&x| x >= 10)
                    .ok_or(format!("--n: `{v}` is not a number of particles >= 10"))?;
            }
            "--radius" => {
                let v = val("--radius")?;
                radius = v
                    .parse()
                    .ok()
                    .filter(|&x: &f64| (2.0..=100.0).contains(&x))
                    .ok_or(format!(
                        "--radius: `{v}` is not a disk radius in D (2 ..= 100)"
                    ))?;
            }
            "--betas" => {
                let v = val("--betas")?;
                betas = if v == "none" {
                    Vec::new()
                } else {
                    v.split(',')
                        .map(|b| {
                            b.trim()
                                .parse::<f64>()
                                .ok()
                                .filter(|x| (0.0..=2.0).contains(x))
                                .ok_or(format!("--betas: `{b}` is not a β in 0 ..= 2"))
                        })
                        .collect::<Result<_, _>>()?
                };
            }
            "--no-spheres" => spheres = false,
            "--shapes" => {
                let v = val("--shapes")?;
                sq_kinds = if v == "all" {
                    repose::SqKind::ALL.to_vec()
                } else {
                    v.split(',')
                        .map(|k| {
                            repose::SqKind::from_name(k.trim()).ok_or(format!(
                                "--shapes: `{k}` is not one of all, {}",
                                repose::SqKind::ALL.map(|k| k.name()).join(", ")
                            ))
                        })
                        .collect::<Result<_, _>>()?
                };
            }
            "--out" | "-o" => out = PathBuf::from(val("--out")?),
            "--threads" | "-j" => {
                let v = val("--threads")?;
                threads = Some(
                    v.parse()
                        .ok()
                        .filter(|&x| x >= 1)
                        .ok_or(format!("--threads: `{v}` is not a number >= 1"))?,
                );
            }
            other => return Err(format!("repose: unknown option `{other}`")),
        }
    }
    let mut shapes = Vec::new();
    // The plain spheres are the clumps' reference (the volume of the largest β's clump).
    if spheres && !betas.is_empty() {
        shapes.push(Shape::Sphere {
            beta_volume: betas.iter().cloned().fold(0.0, f64::max),
        });
    }
    shapes.extend(betas.iter().map(|&beta| Shape::Clump { beta }));
    shapes.extend(sq_kinds.iter().map(|&k| Shape::Superquadric(k)));
    if shapes.is_empty() {
        return Err("repose: nothing to run (`--betas none` without `--shapes`)".into());
    }
    let d = 0.01;
    let r = in_pool(threads, || {
        let mut rows = Vec::new();
        for shape in shapes {
            let mut p = Params::reduced(shape, n);
            p.radius_d = radius;
            if let Some(s) = seed {
                p.seed = s;
            }
            let o = repose::run(&p)?;
            eprintln!(
                "{}: {} of {} on the disk, heap height {:.2} D, angle {:.1}° ({} points), {} steps ({} particles) in {:.1} s",
                o.label, o.on_disk, o.n, o.heap_height / d, o.angle_deg, o.fit_points, o.steps,
                o.particles, o.wall_s
            );
            rows.push(o);
        }
        std::fs::create_dir_all(&out).map_err(|e| tsubu::Error::Io {
            what: "creating the output directory".into(),
            path: out.clone(),
            source: e,
        })?;
        let write = |name: &str, text: String| {
            let path = out.join(name);
            std::fs::write(&path, text).map_err(|e| tsubu::Error::Io {
                what: "writing".into(),
                path,
                source: e,
            })
        };
        write("repose.csv", repose::csv(&rows, d))?;
        write("repose.md", repose::markdown(&rows, d))?;
        for o in &rows {
            let tag = &o.tag;
            let mut s = String::from("r_d,z_d\n");
            for (r, z) in &o.surface {
                s += &format!("{:.5},{:.5}\n", r / d, z / d);
            }
            write(&format!("surface_{tag}.csv"), s)?;
        }
        print!("{}", repose::markdown(&rows, d));
        Ok(())
    });
    r.map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.first().map(String::as_str) == Some("repose") {
        return match cmd_repose(&argv[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(m)
                if m.contains("needs a value")
                    || m.contains("is not")
                    || m.contains("unknown option")
                    || m.contains("nothing to run") =>
            {
                eprintln!("tsubu: {m}\n\n{USAGE}");
                ExitCode::from(2)
            }
            Err(m) => {
                eprintln!("tsubu: error: {m}");
                ExitCode::from(1)
            }
        };
    }
    match argv.first().map(String::as_str) {
        Some("help" | "--help" | "-h") => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some("--version" | "-V" | "version") => {
            println!("tsubu {}", tsubu_core::VERSION);
            return ExitCode::SUCCESS;
        }
        _ => {}
    }
    let args = match parse_args(&argv) {
        Ok(a) => a,
        Err(Usage(m)) => {
            eprintln!("tsubu: {m}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let r = match args.command.as_str() {
        "run" => in_pool(args.threads, || cmd_run(&args)),
        "check" => cmd_check(&args),
        "hash" => in_pool(args.threads, || cmd_hash(&args)),
        other => {
            eprintln!("tsubu: unknown command `{other}`\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tsubu: error: {e}");
            ExitCode::from(1)
        }
    }
}
