//! Benchmark scene "bed" (see `/work/shared/bench/README.md` and the LIGGGHTS inputs
//! `in.settle` / `in.bench` next to it): a settled random bed of N monodisperse spheres in a box
//! with six wall planes, under gravity, timed with the engine's own step loop.
//!
//! ```text
//! cargo bench --bench bed                       # N = 10 000 (20×20×25 lattice)
//! TSUBU_BENCH_N=50000 cargo bench --bench bed   # N = 50 000 (50×40×25 lattice)
//! ```
//!
//! Environment: `TSUBU_BENCH_N` (10000 | 50000), `TSUBU_BENCH_STEPS` (timed steps; default 5000
//! for 10 000 and 2000 for 50 000, as `liggghts/run.sh`), `TSUBU_BENCH_THREADS` (comma list,
//! default `1,2`), `TSUBU_BENCH_REPEAT` (timed runs per thread count, best reported, default 1),
//! `TSUBU_BENCH_RESETTLE=1` (ignore the cached bed).
//!
//! Scene: d = 2 mm, ρ = 2500 kg/m³, E = 5e6 Pa, ν = 0.3, e = 0.9, μ = 0.5, Hertz-Mindlin with
//! tangential history (unclipped damping, as LIGGGHTS), dt = 1e-5 s, skin 0.5 mm, gravity −z
//! 9.81, walls (same material) on the six faces of an NX·2.2 mm × NY·2.2 mm × (NZ+3)·2.2 mm box.
//! Particles start on a simple-cubic 2.2 mm lattice (first site 1.1 mm from the walls), each
//! displaced by up to ±0.09 mm per axis, with vx, vy uniform in ±0.05 m/s.
//!
//! Settling follows `in.settle`: 16 000 steps with a viscous drag `F = −γ v`, γ = 0.0002 kg/s
//! (LIGGGHTS `fix viscous 0.0002`), then 4 000 steps without it. tsubu has no drag fix, so the
//! drag is applied outside the engine as a velocity scale `exp(−γ K dt / m)` every K = 10 steps
//! (same time constant m/γ ≈ 52 ms; the angular velocity is not damped, as in LIGGGHTS). If the
//! bed is still moving after that (rms velocity above 1 mm/s) the damped/undamped pair of phases
//! is repeated. The settled world (with its contact history) is cached as a JSON checkpoint under
//! `target/tsubu-bench/`.
//!
//! Timing: the settled world is warmed up for 200 steps, then cloned once per thread count and
//! each clone runs `World::run(steps)` inside a rayon pool of that many threads. The final state
//! hashes of all thread counts must be identical (the bench fails otherwise).

use std::path::PathBuf;
use std::time::Instant;

use tsubu_core::insert::{fill_lattice, InitialVelocity, Region, SizeDistribution};
use tsubu_core::{Material, PairProps, Wall, WallMotion, WallShape, World, WorldConfig, V3};

const D: f64 = 0.002;
const SPACING: f64 = 0.0022;
const DT: f64 = 1e-5;
const SKIN: f64 = 0.0005;
const DENSITY: f64 = 2500.0;
const YOUNG: f64 = 5e6;
const POISSON: f64 = 0.3;
const RESTITUTION: f64 = 0.9;
const FRICTION: f64 = 0.5;
const JITTER: f64 = 0.00009;
const VXY: f64 = 0.05;
const SEED: u64 = 15_485_863;
/// LIGGGHTS `fix viscous` γ (kg/s) and the settling protocol of `in.settle`.
const VISCOUS_GAMMA: f64 = 0.0002;
const SETTLE_DAMPED: u64 = 16_000;
const SETTLE_FREE: u64 = 4_000;
const DAMP_EVERY: u64 = 10;
const SETTLED_VRMS: f64 = 1e-3;
const MAX_SETTLE_ROUNDS: u32 = 4;
const WARMUP: u64 = 200;
/// Bump when the scene or the settling changes, so old caches are not reused.
const CACHE_TAG: &str = "v2";

type Res<T> = Result<T, Box<dyn std::error::Error>>;

struct Scene {
    n: u32,
    nx: u32,
    ny: u32,
    nz: u32,
    default_steps: u64,
}

impl Scene {
    fn from_n(n: u32) -> Res<Scene> {
        let (nx, ny, nz, default_steps) = match n {
            10_000 => (20, 20, 25, 5000),
            50_000 => (50, 40, 25, 2000),
            _ => return Err(format!("TSUBU_BENCH_N must be 10000 or 50000, not {n}").into()),
        };
        Ok(Scene {
            n,
            nx,
            ny,
            nz,
            default_steps,
        })
    }

    fn extent(&self) -> V3 {
        V3::new(
            self.nx as f64 * SPACING,
            self.ny as f64 * SPACING,
            (self.nz + 3) as f64 * SPACING,
        )
    }

    /// The unsettled scene: box, walls, lattice with jitter and random horizontal velocities.
    fn build(&self) -> Res<World> {
        let r = 0.5 * D;
        let hi = self.extent();
        let mut cfg = WorldConfig::new(DT, V3::ZERO, hi, r, self.n);
        cfg.skin = SKIN;
        cfg.gravity = V3::new(0.0, 0.0, -9.81);
        cfg.default_pair = PairProps {
            restitution: RESTITUTION,
            friction: FRICTION,
            ..PairProps::default()
        };
        let mut w = World::new(cfg)?;
        let m = w.add_material(Material::new(YOUNG, POISSON, DENSITY))?;
        let planes = [
            (V3::ZERO, V3::new(1.0, 0.0, 0.0)),
            (hi, V3::new(-1.0, 0.0, 0.0)),
            (V3::ZERO, V3::new(0.0, 1.0, 0.0)),
            (hi, V3::new(0.0, -1.0, 0.0)),
            (V3::ZERO, V3::new(0.0, 0.0, 1.0)),
            (hi, V3::new(0.0, 0.0, -1.0)),
        ];
        for (point, normal) in planes {
            w.add_wall(Wall {
                shape: WallShape::Plane { point, normal },
                material: m,
                // A finite `end`, stated here because cores before 9d71501 defaulted to +inf,
                // which serde_json writes as `null` and cannot read back (the cache would not
                // load).
                motion: WallMotion {
                    end: f64::MAX,
                    ..WallMotion::default()
                },
            })?;
        }
        let region = Region::Box {
            lo: V3::ZERO,
            hi: V3::new(hi.x, hi.y, self.nz as f64 * SPACING),
        };
        let ids = fill_lattice(
            &mut w,
            region,
            SPACING,
            JITTER,
            &SizeDistribution::mono(r),
            m,
            InitialVelocity {
                velocity: V3::ZERO,
                jitter: V3::new(VXY, VXY, 0.0),
            },
            self.n,
            SEED,
        )?;
        if ids.len() != self.n as usize {
            return Err(format!("lattice gave {} particles, not {}", ids.len(), self.n).into());
        }
        Ok(w)
    }
}

fn vrms(w: &World) -> f64 {
    let s: f64 = w.velocities().iter().map(|v| v.norm2()).sum();
    (s / w.len() as f64).sqrt()
}

fn contacts_per_particle(w: &World) -> f64 {
    w.contact_count() as f64 * 2.0 / w.len() as f64
}

/// Solid fraction from the particle centres in the middle half of the bed's height.
fn solid_fraction(w: &World, ext: V3) -> f64 {
    let r = 0.5 * D;
    let top = w.positions().iter().fold(0.0f64, |a, x| a.max(x.z)) + r;
    let (z0, z1) = (0.25 * top, 0.75 * top);
    let inside = w
        .positions()
        .iter()
        .filter(|x| x.z >= z0 && x.z < z1)
        .count();
    let vp = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    inside as f64 * vp / (ext.x * ext.y * (z1 - z0))
}

/// `steps` steps with the `in.settle` viscous drag applied as a velocity scale every
/// `DAMP_EVERY` steps.
fn run_damped(w: &mut World, steps: u64) -> Res<()> {
    let mut done = 0;
    while done < steps {
        let k = DAMP_EVERY.min(steps - done);
        w.run(k)?;
        done += k;
        for i in 0..w.len() {
            let s = (-VISCOUS_GAMMA * k as f64 * DT / w.masses()[i]).exp();
            let (v, om) = (w.velocities()[i], w.omegas()[i]);
            w.set_velocity(i, v * s, om)?;
        }
    }
    Ok(())
}

fn cache_path(scene: &Scene) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    target
        .join("tsubu-bench")
        .join(format!("bed_n{}_{CACHE_TAG}.json", scene.n))
}

fn load_cached(scene: &Scene) -> Option<World> {
    if std::env::var("TSUBU_BENCH_RESETTLE").is_ok_and(|v| v == "1") {
        return None;
    }
    let path = cache_path(scene);
    let text = std::fs::read_to_string(&path).ok()?;
    match serde_json::from_str::<World>(&text) {
        Ok(mut w) => match w.after_restore() {
            Ok(()) if w.len() == scene.n as usize => {
                eprintln!("bed: settled bed from {}", path.display());
                Some(w)
            }
            _ => {
                eprintln!("bed: ignoring inconsistent cache {}", path.display());
                None
            }
        },
        Err(e) => {
            eprintln!("bed: ignoring unreadable cache {} ({e})", path.display());
            None
        }
    }
}

fn settle(scene: &Scene) -> Res<World> {
    let mut w = scene.build()?;
    let t0 = Instant::now();
    let mut rounds = 0;
    loop {
        rounds += 1;
        run_damped(&mut w, SETTLE_DAMPED)?;
        w.run(SETTLE_FREE)?;
        let v = vrms(&w);
        eprintln!(
            "bed: settle round {rounds}: step {} vrms={v:.3e} m/s ({:.0} s)",
            w.step_count(),
            t0.elapsed().as_secs_f64()
        );
        if v < SETTLED_VRMS || rounds >= MAX_SETTLE_ROUNDS {
            break;
        }
    }
    let path = cache_path(scene);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&path, serde_json::to_string(&w)?)?;
    eprintln!("bed: cached the settled bed in {}", path.display());
    Ok(w)
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> Res<T> {
    match std::env::var(name) {
        Ok(s) => s
            .trim()
            .parse()
            .map_err(|_| format!("{name}: cannot parse {s:?}").into()),
        Err(_) => Ok(default),
    }
}

/// Run `f` with `threads` worker threads (sequential build: only 1 is possible).
fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Res<R> {
    #[cfg(feature = "rayon")]
    {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        Ok(pool.install(f))
    }
    #[cfg(not(feature = "rayon"))]
    {
        if threads != 1 {
            return Err("built without the `rayon` feature: only 1 thread".into());
        }
        Ok(f())
    }
}

struct Measurement {
    threads: usize,
    wall_s: f64,
    hash: u64,
}

fn main() -> Res<()> {
    let scene = Scene::from_n(env_or("TSUBU_BENCH_N", 10_000u32)?)?;
    let steps: u64 = env_or("TSUBU_BENCH_STEPS", scene.default_steps)?;
    let repeat: u32 = env_or("TSUBU_BENCH_REPEAT", 1u32)?.max(1);
    let threads: Vec<usize> = env_or("TSUBU_BENCH_THREADS", String::from("1,2"))?
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("TSUBU_BENCH_THREADS: {e}"))?;
    let mut base = match load_cached(&scene) {
        Some(w) => w,
        None => settle(&scene)?,
    };
    let ext = scene.extent();
    println!(
        "tsubu-settled scene=bed N={} step={} vrms={:.4e} contacts_per_particle={:.3} \
         wall_contacts_per_particle={:.3} solid_fraction={:.3}",
        base.len(),
        base.step_count(),
        vrms(&base),
        contacts_per_particle(&base),
        base.wall_contact_count() as f64 / base.len() as f64,
        solid_fraction(&base, ext)
    );
    base.run(WARMUP)?;
    let mut results: Vec<Measurement> = Vec::new();
    for &t in &threads {
        let mut best: Option<Measurement> = None;
        for _ in 0..repeat {
            let mut w = base.clone();
            let builds0 = w.stats().list_builds;
            let (wall_s, r) = with_threads(t, || {
                let t0 = Instant::now();
                let r = w.run(steps);
                (t0.elapsed().as_secs_f64(), r)
            })?;
            r?;
            let hash = w.state_hash();
            println!(
                "tsubu scene=bed N={} threads={t} steps={steps} wall_s={wall_s:.3} \
                 particle_steps_per_s={:.4e} contacts_per_particle={:.3} list_builds={} \
                 hash={hash:016x}",
                w.len(),
                w.len() as f64 * steps as f64 / wall_s,
                contacts_per_particle(&w),
                w.stats().list_builds - builds0,
            );
            if best.as_ref().is_none_or(|b| wall_s < b.wall_s) {
                best = Some(Measurement {
                    threads: t,
                    wall_s,
                    hash,
                });
            }
        }
        results.extend(best);
    }
    if let Some(first) = results.first() {
        for m in &results {
            if m.hash != first.hash {
                return Err(format!(
                    "state hash differs: {:016x} with {} thread(s), {:016x} with {}",
                    first.hash, first.threads, m.hash, m.threads
                )
                .into());
            }
        }
        println!(
            "tsubu-check scene=bed N={} hashes_identical=true threads={:?}",
            scene.n,
            results.iter().map(|m| m.threads).collect::<Vec<_>>()
        );
    }
    Ok(())
}
