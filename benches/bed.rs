//! Benchmark scenes "bed", "bedcdt" and "pour" (see `/work/shared/bench/README.md` and the
//! LIGGGHTS inputs next to it), timed with the engine's own step loop, optionally side by side
//! with LIGGGHTS in the same run.
//!
//! ```text
//! cargo bench --bench bed                                   # bed, N = 10 000
//! TSUBU_BENCH_N=50000 cargo bench --bench bed               # bed, N = 50 000
//! TSUBU_BENCH_SCENE=bedcdt TSUBU_BENCH_N=50000 cargo bench --bench bed
//! TSUBU_BENCH_SCENE=pour TSUBU_BENCH_N=50000 TSUBU_BENCH_LIGGGHTS=1 cargo bench --bench bed
//! ```
//!
//! Environment: `TSUBU_BENCH_SCENE` (bed | bedcdt | pour, default bed), `TSUBU_BENCH_N` (bed:
//! 10000 | 50000 | 200000 | 1000000; pour: 10000 | 50000 | 200000), `TSUBU_BENCH_STEPS` (timed
//! steps; default as `liggghts/run.sh`: bed 5000 / 2000 / 1000 for 10k / 50k / 200k and 200 for
//! 1M, pour 10 000), `TSUBU_BENCH_THREADS` (comma list, default `1,2`), `TSUBU_BENCH_REPEAT`
//! (timed runs per thread count, best reported, default 1), `TSUBU_BENCH_RESETTLE=1` (ignore the
//! cached bed), `TSUBU_BENCH_STAGES=1` (one more run per thread count with per-stage timing),
//! `TSUBU_BENCH_LIGGGHTS=1` (after each thread count, run `../shared/bench/liggghts/run.sh SCENE
//! N RANKS` with as many ranks as threads and print the ratio; another value is taken as the
//! path of `run.sh`), `TSUBU_BENCH_ISA` (baseline | avx2 | avx512: the highest instruction set
//! of the pair kernel, default the best the processor has; the bits are the same).
//!
//! Bed (scene a): d = 2 mm, ρ = 2500 kg/m³, E = 5e6 Pa, ν = 0.3, e = 0.9, μ = 0.5, Hertz-Mindlin
//! with tangential history (unclipped damping, as LIGGGHTS), dt = 1e-5 s, skin 0.5 mm, gravity −z
//! 9.81, walls (same material) on the six faces of an NX·2.2 mm × NY·2.2 mm × (NZ+3)·2.2 mm box.
//! Particles start on a simple-cubic 2.2 mm lattice (first site 1.1 mm from the walls), each
//! displaced by up to ±0.09 mm per axis, with vx, vy uniform in ±0.05 m/s.
//!
//! Settling follows `in.settle`: 16 000 steps with a viscous drag `F = −γ v`, γ = 0.0002 kg/s
//! (LIGGGHTS `fix viscous 0.0002`), then 4 000 steps without it. tsubu has no drag fix, so the
//! drag is applied outside the engine as a velocity scale `exp(−γ K dt / m)` every K = 10 steps
//! (same time constant m/γ ≈ 52 ms; the angular velocity is not damped, as in LIGGGHTS). If the
//! bed is still moving after that (rms velocity above 1 mm/s) the damped/undamped pair of phases
//! is repeated. N = 200 000 is the settled 50 000 bed tiled 2×2 in x, y (as `replicate_data.py`)
//! and relaxed as `in.resettle` (1000 damped + 1000 free steps); N = 1 000 000 (tsubu only) is
//! the 50 000 bed tiled 4×5, relaxed 200 + 200 steps. Settled beds (with their contact history)
//! are cached as JSON checkpoints under `target/tsubu-bench/`; a loaded bed has its lists
//! marked stale, so the first warm-up step rebuilds them and sorts the particles along the
//! Morton curve.
//!
//! Bedcdt (scene b): the settled bed with constant-torque rolling friction μ_r = 0.1 (the
//! checkpoint's contact model and pair table are switched; the contact history is kept).
//!
//! Pour: N spheres on a 3 mm simple-cubic lattice (NX × NY × NZ as the bed) from 20 mm above
//! the floor, v = (±0.2, ±0.2, −1 ± 0.2) m/s uniform, in a closed NX·3 mm × NY·3 mm ×
//! (20 + NZ·3 + 5) mm box; timed from the first step (no warm-up), 10 000 steps = 0.1 s.
//!
//! Timing: a bed is warmed up for 200 steps, then cloned once per thread count and each clone
//! runs `World::run(steps)` inside a rayon pool of that many threads. The final state hashes of
//! all thread counts must be identical (the bench fails otherwise). Reported per run: wall and
//! CPU time of the step loop, particle-steps per second, ns per particle-step, contacts and
//! Verlet-list pairs per particle, list builds, the world's heap memory per particle (reserved /
//! in use) and the process's peak resident memory per particle (`VmHWM`).

use std::path::PathBuf;
use std::time::Instant;

use tsubu_core::insert::{fill_lattice, InitialVelocity, Region, SizeDistribution};
use tsubu_core::simd::Isa;
use tsubu_core::{
    ContactModel, Material, PairProps, ParticleSpec, Rolling, Wall, WallMotion, WallShape, World,
    WorldConfig, V3,
};

const D: f64 = 0.002;
const SPACING: f64 = 0.0022;
const POUR_SPACING: f64 = 0.003;
const POUR_Z0: f64 = 0.02;
const DT: f64 = 1e-5;
const SKIN: f64 = 0.0005;
const DENSITY: f64 = 2500.0;
const YOUNG: f64 = 5e6;
const POISSON: f64 = 0.3;
const RESTITUTION: f64 = 0.9;
const FRICTION: f64 = 0.5;
const ROLLING_FRICTION: f64 = 0.1;
const JITTER: f64 = 0.00009;
const VXY: f64 = 0.05;
const SEED: u64 = 15_485_863;
const POUR_SEED: u64 = 32_452_843;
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

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Bed,
    BedCdt,
    Pour,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Bed => "bed",
            Kind::BedCdt => "bedcdt",
            Kind::Pour => "pour",
        }
    }
}

struct Scene {
    kind: Kind,
    n: u32,
    nx: u32,
    ny: u32,
    nz: u32,
    /// Tiles of the 50 000 bed (1 = none).
    tiles: (u32, u32),
    relax: u64,
    default_steps: u64,
}

impl Scene {
    fn new(kind: Kind, n: u32) -> Res<Scene> {
        let lattice = |n: u32| match n {
            10_000 => Some((20, 20, 25)),
            50_000 => Some((50, 40, 25)),
            _ => None,
        };
        let (nx, ny, nz, tiles, relax, default_steps) = match (kind, n) {
            (Kind::Pour, 200_000) => (100, 80, 25, (1, 1), 0, 10_000),
            (Kind::Pour, _) => {
                let (x, y, z) = lattice(n).ok_or(format!(
                    "pour: TSUBU_BENCH_N must be 10000, 50000 or 200000, not {n}"
                ))?;
                (x, y, z, (1, 1), 0, 10_000)
            }
            (_, 10_000) => (20, 20, 25, (1, 1), 0, 5000),
            (_, 50_000) => (50, 40, 25, (1, 1), 0, 2000),
            (_, 200_000) => (50, 40, 25, (2, 2), 1000, 1000),
            (_, 1_000_000) => (50, 40, 25, (4, 5), 200, 200),
            _ => {
                return Err(format!(
                    "bed: TSUBU_BENCH_N must be 10000, 50000, 200000 or 1000000, not {n}"
                )
                .into())
            }
        };
        Ok(Scene {
            kind,
            n,
            nx,
            ny,
            nz,
            tiles,
            relax,
            default_steps,
        })
    }

    /// The untiled bed this scene is made from.
    fn base_bed(&self) -> Scene {
        Scene {
            kind: Kind::Bed,
            n: self.nx * self.ny * self.nz,
            tiles: (1, 1),
            relax: 0,
            ..*self
        }
    }

    fn extent(&self) -> V3 {
        if self.kind == Kind::Pour {
            return V3::new(
                self.nx as f64 * POUR_SPACING,
                self.ny as f64 * POUR_SPACING,
                POUR_Z0 + self.nz as f64 * POUR_SPACING + 0.005,
            );
        }
        V3::new(
            (self.nx * self.tiles.0) as f64 * SPACING,
            (self.ny * self.tiles.1) as f64 * SPACING,
            (self.nz + 3) as f64 * SPACING,
        )
    }

    /// An empty world with the scene's box, material and walls.
    fn empty(&self) -> Res<World> {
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
        Ok(w)
    }

    /// The unsettled bed (lattice with jitter and random horizontal velocities), or the pour.
    fn build(&self) -> Res<World> {
        let r = 0.5 * D;
        let hi = self.extent();
        let mut w = self.empty()?;
        let ids = if self.kind == Kind::Pour {
            let region = Region::Box {
                lo: V3::new(0.0, 0.0, POUR_Z0),
                hi: V3::new(hi.x, hi.y, POUR_Z0 + self.nz as f64 * POUR_SPACING),
            };
            fill_lattice(
                &mut w,
                region,
                POUR_SPACING,
                0.0,
                &SizeDistribution::mono(r),
                0,
                InitialVelocity {
                    velocity: V3::new(0.0, 0.0, -1.0),
                    jitter: V3::new(0.2, 0.2, 0.2),
                },
                self.n,
                POUR_SEED,
            )?
        } else {
            let region = Region::Box {
                lo: V3::ZERO,
                hi: V3::new(hi.x, hi.y, self.nz as f64 * SPACING),
            };
            fill_lattice(
                &mut w,
                region,
                SPACING,
                JITTER,
                &SizeDistribution::mono(r),
                0,
                InitialVelocity {
                    velocity: V3::ZERO,
                    jitter: V3::new(VXY, VXY, 0.0),
                },
                self.n,
                SEED,
            )?
        };
        if ids.len() != self.n as usize {
            return Err(format!("lattice gave {} particles, not {}", ids.len(), self.n).into());
        }
        Ok(w)
    }

    /// The settled bed tiled `tiles` times in x and y (positions, velocities, spins; the
    /// contact history is rebuilt by the relaxation).
    fn tile(&self, base: &World) -> Res<World> {
        let one = self.base_bed().extent();
        let mut w = self.empty()?;
        let mut specs = Vec::with_capacity(self.n as usize);
        for tx in 0..self.tiles.0 {
            for ty in 0..self.tiles.1 {
                let off = V3::new(tx as f64 * one.x, ty as f64 * one.y, 0.0);
                for i in 0..base.len() {
                    specs.push(ParticleSpec {
                        position: base.positions()[i] + off,
                        velocity: base.velocities()[i],
                        omega: base.omegas()[i],
                        radius: base.radii()[i],
                        material: 0,
                    });
                }
            }
        }
        w.add_particles(&specs)?;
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
    // The cached bed keeps the storage order of the engine that settled it (an older one may
    // not have sorted along the Morton curve, and a settled bed may never rebuild its lists):
    // mark its lists stale so that the first warm-up step rebuilds them and sorts the
    // particles, as a world built by this engine is sorted at its first step.
    let text = text.replacen("\"lists_valid\":true", "\"lists_valid\":false", 1);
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

fn store_cached(scene: &Scene, w: &World) -> Res<()> {
    let path = cache_path(scene);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&path, serde_json::to_string(w)?)?;
    eprintln!("bed: cached the settled bed in {}", path.display());
    Ok(())
}

fn settle(scene: &Scene) -> Res<World> {
    let t0 = Instant::now();
    let mut w = if scene.tiles != (1, 1) {
        let base = bed(&scene.base_bed())?;
        let mut w = scene.tile(&base)?;
        eprintln!(
            "bed: tiled {}×{} → {} particles; relaxing {} + {} steps",
            scene.tiles.0,
            scene.tiles.1,
            w.len(),
            scene.relax,
            scene.relax
        );
        run_damped(&mut w, scene.relax)?;
        w.run(scene.relax)?;
        w
    } else {
        let mut w = scene.build()?;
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
        w
    };
    eprintln!(
        "bed: settled N={} in {:.0} s, vrms={:.3e}",
        w.len(),
        t0.elapsed().as_secs_f64(),
        vrms(&w)
    );
    w.set_stage_timing(false);
    store_cached(scene, &w)?;
    Ok(w)
}

/// The settled bed of `scene` (cached).
fn bed(scene: &Scene) -> Res<World> {
    match load_cached(scene) {
        Some(w) => Ok(w),
        None => settle(scene),
    }
}

/// The settled bed with constant-torque rolling friction μ_r = 0.1: the checkpoint's contact
/// model and pair table are switched (same history layout, so the contact history is kept).
fn to_cdt(w: &World) -> Res<World> {
    let mut v = serde_json::to_value(w)?;
    let model = ContactModel {
        rolling: Rolling::ConstantTorque,
        ..w.config().contact
    };
    v["cfg"]["contact"] = serde_json::to_value(model)?;
    let pair = PairProps {
        rolling_friction: ROLLING_FRICTION,
        ..w.config().default_pair
    };
    v["cfg"]["default_pair"] = serde_json::to_value(pair)?;
    v["materials"]["default_pair"] = serde_json::to_value(pair)?;
    // Pairs already set explicitly (a restored checkpoint sets them all).
    if let Some(pairs) = v["materials"]["pairs"].as_array_mut() {
        for p in pairs.iter_mut().filter(|p| !p.is_null()) {
            p["rolling_friction"] = serde_json::to_value(ROLLING_FRICTION)?;
        }
    }
    let mut c: World = serde_json::from_value(v)?;
    c.after_restore()?;
    if c.config().contact.rolling != Rolling::ConstantTorque
        || c.materials().pair(0, 0).rolling_friction != ROLLING_FRICTION
    {
        return Err(format!(
            "bedcdt: could not switch the checkpoint to constant-torque rolling ({:?}, {:?})",
            c.config().contact,
            c.materials().pair(0, 0)
        )
        .into());
    }
    Ok(c)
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

/// CPU seconds (user + system) of this process so far (`/proc/self/stat`, 100 ticks/s).
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = s.rsplit_once(')').map(|x| x.1).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |k: usize| {
        f.get(k)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(11) + tick(12)) / 100.0
}

/// Peak resident memory of this process in bytes (`VmHWM`).
fn peak_rss() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|x| x.parse::<f64>().ok()))
                .flatten()
        })
        .map_or(f64::NAN, |kb| kb * 1024.0)
}

/// Run LIGGGHTS on the same scene (`run.sh SCENE N RANKS`); returns its particle-steps/s.
fn liggghts(script: &str, scene: &Scene, ranks: usize) -> Res<f64> {
    let out = std::process::Command::new(script)
        .args([scene.kind.name(), &scene.n.to_string(), &ranks.to_string()])
        .output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| l.contains("particle_steps_per_s="))
        .ok_or_else(|| {
            format!(
                "{script}: no result line (status {}; stderr: {})",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )
        })?;
    println!("{line}");
    let v = line
        .rsplit_once("particle_steps_per_s=")
        .map(|x| x.1.trim())
        .ok_or("no figure")?;
    Ok(v.parse()?)
}

struct Measurement {
    threads: usize,
    wall_s: f64,
    hash: u64,
}

fn main() -> Res<()> {
    let kind = match env_or("TSUBU_BENCH_SCENE", String::from("bed"))?.as_str() {
        "bed" => Kind::Bed,
        "bedcdt" => Kind::BedCdt,
        "pour" => Kind::Pour,
        other => return Err(format!("TSUBU_BENCH_SCENE: bed, bedcdt or pour, not {other}").into()),
    };
    let scene = Scene::new(kind, env_or("TSUBU_BENCH_N", 10_000u32)?)?;
    let steps: u64 = env_or("TSUBU_BENCH_STEPS", scene.default_steps)?;
    let repeat: u32 = env_or("TSUBU_BENCH_REPEAT", 1u32)?.max(1);
    let stages = env_or("TSUBU_BENCH_STAGES", 0u32)? == 1;
    let threads: Vec<usize> = env_or("TSUBU_BENCH_THREADS", String::from("1,2"))?
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("TSUBU_BENCH_THREADS: {e}"))?;
    let lig: Option<String> = match std::env::var("TSUBU_BENCH_LIGGGHTS") {
        Ok(v) if v == "1" => Some(
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../shared/bench/liggghts/run.sh")
                .to_string_lossy()
                .into_owned(),
        ),
        Ok(v) if !v.is_empty() && v != "0" => Some(v),
        _ => None,
    };
    let name = kind.name();
    let mut base = match kind {
        Kind::Pour => scene.build()?,
        Kind::Bed => bed(&scene)?,
        Kind::BedCdt => to_cdt(&bed(&Scene {
            kind: Kind::Bed,
            ..scene
        })?)?,
    };
    let ext = scene.extent();
    if kind != Kind::Pour {
        println!(
            "tsubu-settled scene={name} N={} step={} vrms={:.4e} contacts_per_particle={:.3} \
             wall_contacts_per_particle={:.3} solid_fraction={:.3}",
            base.len(),
            base.step_count(),
            vrms(&base),
            contacts_per_particle(&base),
            base.wall_contact_count() as f64 / base.len() as f64,
            solid_fraction(&base, ext)
        );
        base.run(WARMUP)?;
    }
    base.set_isa_limit(match std::env::var("TSUBU_BENCH_ISA") {
        Err(_) => None,
        Ok(v) => Some(
            Isa::from_name(&v)
                .ok_or_else(|| format!("TSUBU_BENCH_ISA: baseline, avx2 or avx512, not {v}"))?,
        ),
    });
    let np = base.len() as f64;
    let mut results: Vec<Measurement> = Vec::new();
    for &t in &threads {
        let mut best: Option<Measurement> = None;
        for _ in 0..repeat {
            let mut w = base.clone();
            let builds0 = w.stats().list_builds;
            let repacks0 = w.history_repacks();
            let spills0 = w.spill_overflows();
            let c0 = cpu_seconds();
            let (wall_s, r) = with_threads(t, || {
                let t0 = Instant::now();
                let r = w.run(steps);
                (t0.elapsed().as_secs_f64(), r)
            })?;
            let cpu_s = cpu_seconds() - c0;
            r?;
            let hash = w.state_hash();
            // Reserved capacity from the world as built (a clone reserves only what it holds).
            let (mem_res, _) = base.memory_bytes();
            let (_, mem_used) = w.memory_bytes();
            let (lp, _) = w.list_lengths();
            println!(
                "tsubu scene={name} N={} threads={t} isa={} steps={steps} wall_s={wall_s:.3} \
                 cpu_s={cpu_s:.2} particle_steps_per_s={:.4e} ns_per_particle_step={:.1} \
                 contacts_per_particle={:.3} list_pairs_per_particle={:.3} list_builds={} \
                 history_repacks={} spill_overflows={} mem_reserved_B_per_particle={:.0} mem_in_use_B_per_particle={:.0} \
                 peak_rss_B_per_particle={:.0} hash={hash:016x}",
                w.len(),
                w.isa().name(),
                np * steps as f64 / wall_s,
                wall_s * 1e9 / (np * steps as f64),
                contacts_per_particle(&w),
                lp as f64 / np,
                w.stats().list_builds - builds0,
                w.history_repacks() - repacks0,
                w.spill_overflows() - spills0,
                mem_res as f64 / np,
                mem_used as f64 / np,
                peak_rss() / np,
            );
            if best.as_ref().is_none_or(|b| wall_s < b.wall_s) {
                best = Some(Measurement {
                    threads: t,
                    wall_s,
                    hash,
                });
            }
        }
        if let (Some(script), Some(b)) = (&lig, &best) {
            let l = liggghts(script, &scene, t)?;
            let ours = np * steps as f64 / b.wall_s;
            println!(
                "ratio scene={name} N={} threads={t} tsubu={ours:.4e} liggghts={l:.4e} \
                 tsubu/liggghts={:.2}",
                scene.n,
                ours / l
            );
        }
        results.extend(best);
    }
    for &t in threads.iter().filter(|_| stages) {
        let mut w = base.clone();
        w.set_stage_timing(true);
        let (wall_s, r) = with_threads(t, || {
            let t0 = Instant::now();
            let r = w.run(steps);
            (t0.elapsed().as_secs_f64(), r)
        })?;
        r?;
        let st = w.stage_times();
        let sum: f64 = st.iter().map(|x| x.1).sum();
        let mut line = format!(
            "tsubu-stages scene={name} N={} threads={t} wall_s={wall_s:.3}",
            w.len()
        );
        for (k, v) in st {
            line += &format!(" {k}={v:.3}s({:.1}%)", 100.0 * v / wall_s);
        }
        line += &format!(" other={:.3}s", wall_s - sum);
        println!("{line}");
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
            "tsubu-check scene={name} N={} hashes_identical=true threads={:?}",
            scene.n,
            results.iter().map(|m| m.threads).collect::<Vec<_>>()
        );
    }
    Ok(())
}
