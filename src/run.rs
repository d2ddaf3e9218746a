//! The run driver: step a world, write snapshots, the time series and the summary, show progress.

use crate::checkpoint;
use crate::error::{io, Error};
use crate::fluid_scene::FluidRunState;
use crate::output::{
    self, CriticalReport, EnergyReport, FilesReport, RemovedReport, Series, Summary, WallReport,
};
use crate::scene::Scene;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tsubu_core::World;

/// How to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory (created if missing).
    pub out_dir: PathBuf,
    /// Steps to run (`None`: the scene's steps less the steps the world already made).
    pub steps: Option<u64>,
    /// Show a progress bar (still hidden when stdout or stderr is not a terminal).
    pub progress: bool,
    /// Write output files at all (VTK, CSV, summary, per the scene's `[output]`).
    pub write_files: bool,
    /// Also write a checkpoint here at the end.
    pub checkpoint: Option<PathBuf>,
}

impl RunOptions {
    /// The defaults of `tsubu run`: output in `out/<scene name>`, progress shown.
    pub fn for_scene(scene: &Scene) -> RunOptions {
        RunOptions {
            out_dir: default_out_dir(scene),
            steps: None,
            progress: true,
            write_files: true,
            checkpoint: None,
        }
    }
}

/// `out/<scene name>`, relative to the working directory.
pub fn default_out_dir(scene: &Scene) -> PathBuf {
    Path::new("out").join(&scene.name)
}

/// The result of a run.
pub struct RunReport {
    pub summary: Summary,
    pub world: World,
}

/// Threads stepping uses (rayon's pool, or 1 without the `rayon` feature).
pub fn threads() -> usize {
    #[cfg(feature = "rayon")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "rayon"))]
    {
        1
    }
}

fn progress_bar(steps: u64, show: bool) -> ProgressBar {
    let visible = show && std::io::stdout().is_terminal() && std::io::stderr().is_terminal();
    if !visible {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr_with_hz(10));
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps  {sps}  ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .with_key("sps", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.0} steps/s", s.per_sec());
        }),
    );
    pb
}

/// Build the scene's world and run it.
pub fn run_scene(scene: &Scene, opts: &RunOptions) -> Result<RunReport, Error> {
    let world = scene.build()?;
    run_world(scene, world, opts)
}

/// Run `world` (built from `scene`, or restored from a checkpoint of it) with the scene's output
/// settings.
///
/// With the `rayon` feature the loop runs on a thread of the current pool (the global one unless
/// called inside `ThreadPool::install`), so that each parallel stage of a step starts without
/// a hand-over from a thread outside the pool.
pub fn run_world(scene: &Scene, world: World, opts: &RunOptions) -> Result<RunReport, Error> {
    run_world_with(scene, world, None, opts)
}

/// [`run_world`] for a world restored from a checkpoint together with its fluid state
/// (`checkpoint::load_with`): a scene with a `[fluid]` continues from `fluid` bit for bit. A
/// scene with a `[fluid]` resumed at a step other than 0 needs the fluid state, and a fluid
/// state needs a scene with a `[fluid]` (both are errors naming what is valid).
pub fn run_world_with(
    scene: &Scene,
    world: World,
    fluid: Option<FluidRunState>,
    opts: &RunOptions,
) -> Result<RunReport, Error> {
    check_resume_fluid(scene, &world, fluid.as_ref())?;
    #[cfg(feature = "rayon")]
    {
        rayon::scope(|_| run_world_here(scene, world, fluid, opts))
    }
    #[cfg(not(feature = "rayon"))]
    {
        run_world_here(scene, world, fluid, opts)
    }
}

/// Check that a checkpoint's fluid state (or its absence) fits the scene it is resumed with.
pub fn check_resume_fluid(
    scene: &Scene,
    world: &World,
    fluid: Option<&FluidRunState>,
) -> Result<(), Error> {
    match (&scene.fluid, fluid) {
        (Some(_), None) if world.step_count() > 0 => Err(Error::Other(format!(
            "scene `{}` has a [fluid] but the checkpoint (step {}) holds no fluid state, so the \
             run cannot continue as it would have (valid: a checkpoint written by `tsubu run \
             --checkpoint` of this scene, which holds the fluid state on line 3)",
            scene.name,
            world.step_count()
        ))),
        (None, Some(_)) => Err(Error::Other(format!(
            "the checkpoint holds a fluid state but scene `{}` has no [fluid] (valid: resume \
             with the scene the checkpoint was written from)",
            scene.name
        ))),
        _ => Ok(()),
    }
}

fn run_world_here(
    scene: &Scene,
    mut world: World,
    fluid_state: Option<FluidRunState>,
    opts: &RunOptions,
) -> Result<RunReport, Error> {
    let t_all = Instant::now();
    let first_step = world.step_count();
    let steps = opts
        .steps
        .unwrap_or_else(|| scene.steps.saturating_sub(first_step));
    let out = &scene.output;
    let every = out.snapshot_every(steps);
    let csv_every = out.csv_every(steps);
    let files = opts.write_files;
    let dir = &opts.out_dir;
    if files {
        std::fs::create_dir_all(dir).map_err(|e| io("creating the output directory", dir, e))?;
    }
    let wall_names: Vec<String> = scene
        .walls
        .iter()
        .map(|w| w.name.clone())
        .chain(scene.meshes.iter().map(|m| m.name.clone()))
        .collect();
    let mut series = if files && out.csv {
        let p = dir.join("series.csv");
        Some(Series::create(&p, &wall_names).map_err(|e| io("creating", &p, e))?)
    } else {
        None
    };
    let mut snapshots = 0u64;
    let snapshot = |world: &World, snapshots: &mut u64| -> Result<(), Error> {
        if !(files && out.vtk) {
            return Ok(());
        }
        let s = world.step_count();
        let title = format!(
            "tsubu {} scene {} step {s} time {:e} s",
            tsubu_core::VERSION,
            scene.name,
            world.time()
        );
        let p = dir.join(format!("particles_{s:08}.vtk"));
        output::write_particles_vtk(&p, world, out.vtk_format, &title)
            .map_err(|e| io("writing the VTK snapshot", &p, e))?;
        if out.vtk_walls && !world.walls().is_empty() {
            let p = dir.join(format!("walls_{s:08}.vtk"));
            output::write_walls_vtk(&p, world, out.vtk_format, &title)
                .map_err(|e| io("writing the VTK walls", &p, e))?;
        }
        *snapshots += 1;
        Ok(())
    };
    let row = |world: &World, series: &mut Option<Series>| -> Result<(), Error> {
        if let Some(s) = series {
            s.row(world)
                .map_err(|e| io("writing", dir.join("series.csv"), e))?;
        }
        Ok(())
    };

    // With a [fluid] the steps go through the coupler (src/fluid_scene.rs), which also writes
    // `fluid_<step>.vtk` with each snapshot and a `bed.csv` row with each series row.
    let mut fluid = match &scene.fluid {
        Some(spec) => {
            let step_err = |e| Error::Step {
                scene: scene.name.clone(),
                step: world.step_count() + 1,
                time: world.time(),
                source: Box::new(e),
            };
            let mut f = crate::fluid_scene::FluidRun::new(spec, &world).map_err(step_err)?;
            if let Some(st) = &fluid_state {
                f.restore_state(st, &world).map_err(step_err)?;
            }
            Some(f)
        }
        None => None,
    };
    let fluid_out = |f: &mut Option<crate::fluid_scene::FluidRun>,
                     world: &World,
                     vtk: bool,
                     csv: bool|
     -> Result<(), Error> {
        let Some(f) = f else { return Ok(()) };
        if files && out.vtk && vtk {
            let s = world.step_count();
            let p = dir.join(format!("fluid_{s:08}.vtk"));
            let title = format!(
                "tsubu scene {} fluid step {s} time {:e} s",
                scene.name,
                world.time()
            );
            f.write_vtk(&p, &title)
                .map_err(|e| io("writing the fluid VTK", &p, e))?;
        }
        if files && out.csv && csv {
            let p = dir.join("bed.csv");
            if world.step_count() == first_step {
                f.start_bed_csv(&p).map_err(|e| io("creating", &p, e))?;
            }
            f.bed_row(world).map_err(|e| io("writing", &p, e))?;
        }
        Ok(())
    };

    let particles_initial = world.len() as u64;
    snapshot(&world, &mut snapshots)?;
    row(&world, &mut series)?;
    fluid_out(&mut fluid, &world, true, true)?;

    let pb = progress_bar(steps, opts.progress);
    let mut step_time = Duration::ZERO;
    let mut particle_steps = 0u128;
    let mut last_pb = Instant::now();
    for k in 1..=steps {
        let n = world.len() as u128;
        let t0 = Instant::now();
        let r = match fluid.as_mut() {
            Some(f) => f.step(&mut world),
            None => world.step(),
        };
        step_time += t0.elapsed();
        if let Err(e) = r {
            pb.finish_and_clear();
            if let Some(s) = series.take() {
                let _ = s.finish();
            }
            return Err(Error::Step {
                scene: scene.name.clone(),
                step: world.step_count() + 1,
                time: world.time(),
                source: Box::new(e),
            });
        }
        particle_steps += n;
        let last = k == steps;
        let snap = last || (every > 0 && k % every == 0);
        if snap {
            snapshot(&world, &mut snapshots)?;
        }
        let csv = last || (csv_every > 0 && k % csv_every == 0);
        if csv {
            row(&world, &mut series)?;
        }
        fluid_out(&mut fluid, &world, snap, csv)?;
        if k % 64 == 0 || last {
            let now = Instant::now();
            if last || now.duration_since(last_pb) > Duration::from_millis(50) {
                pb.set_position(k);
                last_pb = now;
            }
        }
    }
    pb.finish_and_clear();
    if let Some(f) = fluid.as_mut() {
        f.finish()
            .map_err(|e| io("writing", dir.join("bed.csv"), e))?;
    }
    let csv_rows = series.as_ref().map(|s| s.rows).unwrap_or(0);
    if let Some(s) = series.take() {
        s.finish()
            .map_err(|e| io("writing", dir.join("series.csv"), e))?;
    }

    let mut ckpt = None;
    let fluid_state = fluid.as_ref().map(|f| f.save_state());
    if files && out.checkpoint {
        let p = dir.join("checkpoint.json");
        checkpoint::save_with(&world, fluid_state.as_ref(), &p)?;
        ckpt = Some(p.display().to_string());
    }
    if let Some(p) = &opts.checkpoint {
        checkpoint::save_with(&world, fluid_state.as_ref(), p)?;
        ckpt = Some(p.display().to_string());
    }

    let secs = step_time.as_secs_f64();
    let hash = world.state_hash();
    let summary = Summary {
        scene: scene.name.clone(),
        scene_file: scene.file.clone(),
        tsubu_version: tsubu_core::VERSION.to_string(),
        steps,
        first_step,
        last_step: world.step_count(),
        dt: world.dt(),
        simulated_time: steps as f64 * world.dt(),
        final_time: world.time(),
        wall_time_s: t_all.elapsed().as_secs_f64(),
        step_time_s: secs,
        particle_steps_per_s: if secs > 0.0 {
            particle_steps as f64 / secs
        } else {
            0.0
        },
        threads: threads(),
        particles: world.len() as u64,
        particles_initial,
        removed: world.removed_total(),
        removal_log: world
            .removed_log()
            .iter()
            .map(|r| RemovedReport {
                id: r.id,
                step: r.step,
                position: r.position.to_array(),
                velocity: r.velocity.to_array(),
            })
            .collect(),
        removal_log_overflow: world.removed_log_overflow(),
        list_builds: world.stats().list_builds,
        sq_not_converged: world.sq_not_converged().0,
        sq_wall_not_converged: world.sq_not_converged().1,
        sq_reused: world.sq_reused(),
        rotation_not_converged: world.clump_rotation_not_converged(),
        contacts: world.contact_count(),
        wall_contacts: world.wall_contact_count() + world.mesh_contact_count(),
        energy: EnergyReport::of(&world),
        walls: scene
            .walls
            .iter()
            .enumerate()
            .map(|(i, w)| WallReport {
                name: w.name.clone(),
                kind: w.kind.to_string(),
                force: world
                    .wall_forces()
                    .get(i)
                    .map(|f| f.to_array())
                    .unwrap_or([0.0; 3]),
                offset: world.wall_offset(i).to_array(),
            })
            .chain(scene.meshes.iter().enumerate().map(|(i, m)| {
                WallReport {
                    name: m.name.clone(),
                    kind: "mesh".to_string(),
                    force: world
                        .mesh_forces()
                        .get(i)
                        .map(|f| f.to_array())
                        .unwrap_or([0.0; 3]),
                    offset: world
                        .meshes()
                        .get(i)
                        .map(|mw| mw.motion.offset(world.time()).to_array())
                        .unwrap_or([0.0; 3]),
                }
            }))
            .collect(),
        state_hash: crate::hash_hex(hash),
        state_hash_u64: hash,
        critical_steps: CriticalReport::of(&world),
        files: FilesReport {
            dir: if files {
                dir.display().to_string()
            } else {
                String::new()
            },
            vtk_snapshots: snapshots,
            csv_rows,
            checkpoint: ckpt,
        },
    };
    if files && out.summary {
        let p = dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).map_err(|e| {
            io(
                "serialising",
                &p,
                std::io::Error::new(std::io::ErrorKind::InvalidData, e),
            )
        })?;
        std::fs::write(&p, text + "\n").map_err(|e| io("writing", &p, e))?;
    }
    Ok(RunReport { summary, world })
}

/// Check that a restored world fits the scene it is resumed with.
pub fn check_resume(scene: &Scene, world: &World) -> Result<(), Error> {
    let cfg = world.config();
    if world.walls().len() != scene.walls.len() {
        return Err(Error::Other(format!(
            "the checkpoint has {} walls, scene `{}` has {} (valid: resume with the scene the checkpoint was written from, same walls, meshes and materials)",
            world.walls().len(),
            scene.name,
            scene.walls.len()
        )));
    }
    if world.meshes().len() != scene.meshes.len() {
        return Err(Error::Other(format!(
            "the checkpoint has {} mesh walls, scene `{}` has {} (valid: resume with the scene the checkpoint was written from, same walls, meshes and materials)",
            world.meshes().len(),
            scene.name,
            scene.meshes.len()
        )));
    }
    if world.materials().len() as usize != scene.materials.len() {
        return Err(Error::Other(format!(
            "the checkpoint has {} materials, scene `{}` has {} (valid: resume with the scene the checkpoint was written from, same walls, meshes and materials)",
            world.materials().len(),
            scene.name,
            scene.materials.len()
        )));
    }
    if cfg.dt != scene.config.dt {
        return Err(Error::Other(format!(
            "the checkpoint's dt is {:e} s, scene `{}` has {:e} s (valid: the same dt; resume with the scene the checkpoint was written from)",
            cfg.dt, scene.name, scene.config.dt
        )));
    }
    Ok(())
}
