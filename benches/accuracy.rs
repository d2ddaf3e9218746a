//! Speed/accuracy of the DEM step and the stability map (benches/RESULTS.md, sections "Speed and
//! accuracy of the DEM step" and "Stability map").
//!
//! ```text
//! cargo bench --bench accuracy          # tables on stdout, CSVs under target/tsubu-bench/accuracy/
//! python3 benches/plot_accuracy.py      # PNGs in docs/img/ from those CSVs
//! ```
//!
//! Every time step is given as a fraction of the Rayleigh step `Δt_R` of the scene's particles.
//! The core's guard accepts `dt ≤ 0.25 Δt_R` and `dt ≤ 0.05 t_c(1 m/s)`; a run beyond the guard
//! is made on purpose with `TimestepCheck { allow_unstable: true, .. }` and is flagged in the
//! tables (`guard = refused`).
//!
//! 1. Chung & Ooi (2011) impacts (shared/VALIDATION.md §1), undamped or e-damped, frictionless:
//!    test 1 (glass spheres head-on, 10 m/s), test 2 (Al alloy on a rigid plane, 0.2 m/s),
//!    test 3 (Al oxide on a rigid plane, 3.9 m/s, e = 0.2…1.0, unclipped damping). Hertz is
//!    compared with the published (Hertz) values; Hooke (`k_n` from `FromVelocity(v_rel)`, the
//!    approach speed (2v in test 1), i.e. the same peak overlap as Hertz at that speed) with its own analytic values
//!    `t_c = π√(m*/k_n)`, `δ_max = v√(m*/k_n)`, `F_max = k_n δ_max`. `δ_max`, `F_max` are the
//!    largest values seen at the step instants (what per-step output shows); the contact
//!    duration interpolates the overlap linearly across the entry and exit steps.
//! 2. Energy drift of a box of 200 spheres, e = 1, no friction, no gravity, six rigid planes,
//!    0.5 s simulated: `max_t |E(t) − E(0)| / E(0)` (100 samples) with its wall time.
//! 3. Stability map: a bed of 320 spheres settled under gravity (e = 0.3, frictionless, extra
//!    velocity damping), its positions and velocities copied into an e = 1 frictionless world
//!    with the step under test, run for 0.5 s: drift rate `max_t |E(t) − E(0)| / E(0) / T`, the
//!    potential measured from the floor (z = 0). The limit is the smallest fraction on the grid
//!    where it exceeds 1e-3 per simulated second, refined by bisection (the whole grid is run
//!    either way, to show where the run blows up).
//!
//! Everything runs on one thread (a rayon pool of 1 when the feature is on) and is
//! deterministic; only the wall times vary.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use tsubu_core::contact::hooke_kn;
use tsubu_core::insert::{fill_lattice, fill_random, InitialVelocity, Region, SizeDistribution};
use tsubu_core::timestep;
use tsubu_core::{
    ContactModel, Damping, HookeStiffness, Material, NormalModel, PairProps, ParticleSpec, Rolling,
    Tangential, Wall, WallMotion, WallShape, World, WorldConfig, V3,
};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

const PI: f64 = std::f64::consts::PI;
const IMPACT_FRACTIONS: [f64; 9] = [0.02, 0.05, 0.1, 0.2, 0.25, 0.3, 0.5, 0.75, 1.0];
const BOX_FRACTIONS: [f64; 10] = [0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.5, 0.75, 1.0];
const BED_FRACTIONS: [f64; 18] = [
    0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0,
];
const DRIFT_LIMIT: f64 = 1e-3;
const GUARD_RAYLEIGH: f64 = 0.25;
const GUARD_COLLISION: f64 = 0.05;

#[derive(Clone, Copy, PartialEq)]
enum Law {
    Hertz,
    Hooke,
}

impl Law {
    fn name(self) -> &'static str {
        match self {
            Law::Hertz => "hertz",
            Law::Hooke => "hooke",
        }
    }
    /// Frictionless model; Hooke's stiffness from the velocity `v`.
    fn model(self, v: f64, damping: Damping) -> ContactModel {
        ContactModel {
            normal: match self {
                Law::Hertz => NormalModel::Hertz,
                Law::Hooke => NormalModel::Hooke {
                    stiffness: HookeStiffness::FromVelocity(v),
                },
            },
            damping,
            tangential: Tangential::None,
            rolling: Rolling::None,
            ..ContactModel::default()
        }
    }
}

fn pair(e: f64) -> PairProps {
    PairProps {
        restitution: e,
        friction: 0.0,
        ..PairProps::default()
    }
}

/// The guard's largest dt as a fraction of the Rayleigh step, from a world's critical steps.
fn guard_fraction(w: &World) -> f64 {
    let (ray, col) = w.critical_steps();
    GUARD_RAYLEIGH.min(GUARD_COLLISION * col / ray)
}

fn guard_word(fraction: f64, guard: f64) -> &'static str {
    if fraction <= guard * (1.0 + 1e-12) {
        "accepted"
    } else {
        "refused"
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b
}

// ------------------------------------------------------------------------------------------
// 1. Impacts
// ------------------------------------------------------------------------------------------

struct ImpactCase {
    name: &'static str,
    material: Material,
    radius: f64,
    speed: f64,
    wall: bool,
}

impl ImpactCase {
    fn mass(&self) -> f64 {
        self.material.density * 4.0 / 3.0 * PI * self.radius.powi(3)
    }
    /// (E*, R*, m*) of the contact.
    fn star(&self) -> (f64, f64, f64) {
        let m = &self.material;
        let e1 = m.youngs_modulus / (1.0 - m.poisson_ratio * m.poisson_ratio);
        if self.wall {
            (e1, self.radius, self.mass())
        } else {
            (0.5 * e1, 0.5 * self.radius, 0.5 * self.mass())
        }
    }
    /// Approach speed of the contact (2v for two spheres at ±v).
    fn approach(&self) -> f64 {
        if self.wall {
            self.speed
        } else {
            2.0 * self.speed
        }
    }
    fn rayleigh(&self) -> f64 {
        timestep::rayleigh(self.radius, &self.material)
    }
    /// Analytic (δ_max, F_max, t_c) of the undamped impact under `law`.
    fn analytic(&self, law: Law) -> (f64, f64, f64) {
        let (es, rs, ms) = self.star();
        let v = self.approach();
        match law {
            Law::Hertz => {
                let d = timestep::hertz_max_overlap(es, rs, ms, v);
                (
                    d,
                    4.0 / 3.0 * es * rs.sqrt() * d.powf(1.5),
                    2.943_275_2 * d / v,
                )
            }
            Law::Hooke => {
                let k = hooke_kn(HookeStiffness::FromVelocity(v), es, rs, ms);
                let s = (ms / k).sqrt();
                (v * s, k * v * s, PI * s)
            }
        }
    }
}

struct Impact {
    delta_max: f64,
    force_max: f64,
    duration: f64,
    rebound: f64,
    steps_in_contact: u64,
    guard: f64,
}

/// One impact at `dt = fraction · Δt_R` (the harness of tests/chung_ooi.rs, with interpolated
/// entry and exit).
fn impact(case: &ImpactCase, law: Law, e: f64, fraction: f64) -> Res<Impact> {
    let r = case.radius;
    let v = case.speed;
    let dt = fraction * case.rayleigh();
    let build = |allow: bool| -> Res<World> {
        let half = 20.0 * r;
        let mut cfg = WorldConfig::new(
            dt,
            V3::new(-half, -half, -half),
            V3::new(half, half, half),
            r,
            2,
        );
        cfg.gravity = V3::ZERO;
        cfg.contact = law.model(case.approach(), Damping::Unclipped);
        cfg.default_pair = pair(e);
        cfg.timestep.allow_unstable = allow;
        let mut w = World::new(cfg)?;
        let m = w.add_material(case.material)?;
        let gap = 1e-3 * r;
        if case.wall {
            let rigid = w.add_material(Material::rigid())?;
            w.add_wall(Wall {
                shape: WallShape::Plane {
                    point: V3::ZERO,
                    normal: V3::X,
                },
                material: rigid,
                motion: WallMotion::default(),
            })?;
            w.add_particle(ParticleSpec {
                velocity: V3::new(-v, 0.0, 0.0),
                ..ParticleSpec::at(V3::new(r + gap, 0.0, 0.0), r, m)
            })?;
        } else {
            for s in [-1.0, 1.0] {
                w.add_particle(ParticleSpec {
                    velocity: V3::new(-s * v, 0.0, 0.0),
                    ..ParticleSpec::at(V3::new(s * (r + 0.5 * gap), 0.0, 0.0), r, m)
                })?;
            }
        }
        Ok(w)
    };
    let guard = guard_fraction(&build(true)?);
    let mut w = build(fraction > guard * (1.0 + 1e-12))?;
    let overlap = |w: &World| -> f64 {
        let p = w.positions();
        if case.wall {
            r - p[0].x
        } else {
            2.0 * r - (p[1] - p[0]).norm()
        }
    };
    let (_, _, tc) = case.analytic(law);
    let max_steps = ((1e-3 * r / v + 5.0 * tc) / dt) as u64 + 100;
    let mut prev = overlap(&w);
    let mut prev_t = w.time();
    let (mut dmax, mut fmax) = (0.0f64, 0.0f64);
    let (mut t_in, mut t_out) = (None, None);
    let mut steps_in_contact = 0;
    for _ in 0..max_steps {
        w.step()?;
        let d = overlap(&w);
        let t = w.time();
        if d > 0.0 {
            if t_in.is_none() {
                t_in = Some(prev_t + (t - prev_t) * (-prev) / (d - prev));
            }
            steps_in_contact += 1;
            dmax = dmax.max(d);
            fmax = fmax.max(w.forces()[0].x.abs());
        } else if t_in.is_some() {
            t_out = Some(prev_t + (t - prev_t) * prev / (prev - d));
            break;
        }
        prev = d;
        prev_t = t;
    }
    let (t_in, t_out) = match (t_in, t_out) {
        (Some(a), Some(b)) => (a, b),
        _ => return Err(format!("{}: contact did not begin and end", case.name).into()),
    };
    Ok(Impact {
        delta_max: dmax,
        force_max: fmax,
        duration: t_out - t_in,
        rebound: w.velocities()[0].x.abs() / v,
        steps_in_contact,
        guard,
    })
}

fn impacts(csv: &mut String) -> Res<()> {
    let glass = ImpactCase {
        name: "test1_glass",
        material: Material::new(4.8e10, 0.20, 2800.0),
        radius: 0.01,
        speed: 10.0,
        wall: false,
    };
    let al = ImpactCase {
        name: "test2_al",
        material: Material::new(7.0e10, 0.30, 2699.0),
        radius: 0.1,
        speed: 0.2,
        wall: true,
    };
    let oxide = ImpactCase {
        name: "test3_al_oxide",
        material: Material::new(3.8e11, 0.23, 4000.0),
        radius: 2.5e-3,
        speed: 3.9,
        wall: true,
    };
    // Published (Hertz) values of tests 1 and 2.
    let published = [
        (274.11e-6, 10.697e3, 40.34e-6),
        (49.72e-6, 11.370e3, 731.7e-6),
    ];
    writeln!(
        csv,
        "test,law,fraction,dt_s,guard_fraction,guard,steps_per_collision,delta_max_m,force_max_n,\
         duration_s,rebound,err_delta,err_force,err_duration,restitution"
    )?;
    for law in [Law::Hertz, Law::Hooke] {
        for (case, pubv) in [(&glass, published[0]), (&al, published[1])] {
            let reference = match law {
                Law::Hertz => pubv,
                Law::Hooke => case.analytic(Law::Hooke),
            };
            let hz = case.analytic(Law::Hertz);
            println!(
                "\n### {} {} (Δt_R = {:.4e} s; reference δ_max = {:.3} µm, F_max = {:.4} kN, \
                 t_c = {:.2} µs{})",
                case.name,
                law.name(),
                case.rayleigh(),
                reference.0 * 1e6,
                reference.1 * 1e-3,
                reference.2 * 1e6,
                match law {
                    Law::Hertz => format!(
                        "; Hertz formulas give {:.3} µm, {:.4} kN, {:.2} µs",
                        hz.0 * 1e6,
                        hz.1 * 1e-3,
                        hz.2 * 1e6
                    ),
                    Law::Hooke => format!(
                        "; vs Hertz: δ {:+.2} %, F {:+.2} %, t_c {:+.2} %",
                        100.0 * rel(reference.0, pubv.0),
                        100.0 * rel(reference.1, pubv.1),
                        100.0 * rel(reference.2, pubv.2)
                    ),
                }
            );
            println!(
                "| dt/Δt_R | guard | steps in contact | δ_max err | F_max err | t_c err | \
                 rebound − 1 |"
            );
            println!("|---|---|---|---|---|---|---|");
            for &f in &IMPACT_FRACTIONS {
                let r = match impact(case, law, 1.0, f) {
                    Ok(r) => r,
                    Err(e) => {
                        println!("| {f} | | failed: {e} | | | | |");
                        continue;
                    }
                };
                let (ed, ef, et) = (
                    rel(r.delta_max, reference.0),
                    rel(r.force_max, reference.1),
                    rel(r.duration, reference.2),
                );
                println!(
                    "| {f} | {} | {} | {:+.3} % | {:+.3} % | {:+.3} % | {:+.2e} |",
                    guard_word(f, r.guard),
                    r.steps_in_contact,
                    100.0 * ed,
                    100.0 * ef,
                    100.0 * et,
                    r.rebound - 1.0
                );
                writeln!(
                    csv,
                    "{},{},{f},{:e},{:.6},{},{:.3},{:e},{:e},{:e},{:.9},{:e},{:e},{:e},1",
                    case.name,
                    law.name(),
                    f * case.rayleigh(),
                    r.guard,
                    guard_word(f, r.guard),
                    reference.2 / (f * case.rayleigh()),
                    r.delta_max,
                    r.force_max,
                    r.duration,
                    r.rebound,
                    ed,
                    ef,
                    et
                )?;
            }
        }
        // Test 3: rebound ratio vs e.
        let es = [0.2, 0.4, 0.6, 0.8, 1.0];
        println!(
            "\n### {} {} rebound ratio (unclipped; Δt_R = {:.4e} s, t_c = {:.2} µs)",
            oxide.name,
            law.name(),
            oxide.rayleigh(),
            oxide.analytic(law).2 * 1e6
        );
        println!("| dt/Δt_R | guard | e=0.2 | e=0.4 | e=0.6 | e=0.8 | e=1.0 | max |rebound − e| |");
        println!("|---|---|---|---|---|---|---|---|");
        for &f in &IMPACT_FRACTIONS {
            let mut line = String::new();
            let mut worst = 0.0f64;
            let mut guard = 0.0;
            for &e in &es {
                let r = match impact(&oxide, law, e, f) {
                    Ok(r) => r,
                    Err(err) => {
                        write!(line, " failed: {err} |")?;
                        worst = f64::INFINITY;
                        continue;
                    }
                };
                guard = r.guard;
                worst = worst.max((r.rebound - e).abs());
                write!(line, " {:.4} |", r.rebound)?;
                writeln!(
                    csv,
                    "{},{},{f},{:e},{:.6},{},{:.3},{:e},{:e},{:e},{:.9},,,,{e}",
                    oxide.name,
                    law.name(),
                    f * oxide.rayleigh(),
                    r.guard,
                    guard_word(f, r.guard),
                    oxide.analytic(law).2 / (f * oxide.rayleigh()),
                    r.delta_max,
                    r.force_max,
                    r.duration,
                    r.rebound
                )?;
            }
            println!("| {f} | {} |{line} {worst:.4} |", guard_word(f, guard));
        }
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// Energy runs
// ------------------------------------------------------------------------------------------

struct Drift {
    /// max |E(t) − E(0)| / E(0) over the run (infinite if the run failed).
    max_rel: f64,
    final_rel: f64,
    steps: u64,
    wall_s: f64,
    failure: Option<String>,
}

/// Run `w` for `t_end` simulated seconds after one first step, sampling the total energy 100
/// times. E(0) is taken after that first step: before it the neighbour lists are not built and
/// `World::energy()` has no elastic term (1.4e-3 of the settled bed's energy).
fn drift(mut w: World, t_end: f64) -> Drift {
    if let Err(e) = w.step() {
        return Drift {
            max_rel: f64::INFINITY,
            final_rel: f64::INFINITY,
            steps: 1,
            wall_s: 0.0,
            failure: Some(format!("{e} at the first step")),
        };
    }
    let e0 = w.energy().total();
    let steps = (t_end / w.dt()).round() as u64;
    let samples = 100u64;
    let mut max_rel = 0.0f64;
    let mut final_rel = 0.0;
    let mut done = 0;
    let mut wall_s = 0.0;
    for s in 1..=samples {
        let target = steps * s / samples;
        let t0 = Instant::now();
        let r = w.run(target - done);
        wall_s += t0.elapsed().as_secs_f64();
        if let Err(e) = r {
            return Drift {
                max_rel: f64::INFINITY,
                final_rel: f64::INFINITY,
                steps: w.step_count(),
                wall_s,
                failure: Some(format!("{e} at t = {:.4e} s", w.time())),
            };
        }
        done = target;
        let e = w.energy().total();
        final_rel = (e - e0) / e0;
        if !final_rel.is_finite() {
            max_rel = f64::INFINITY;
            break;
        }
        max_rel = max_rel.max(final_rel.abs());
    }
    Drift {
        max_rel,
        final_rel,
        steps,
        wall_s,
        failure: None,
    }
}

fn planes(lo: V3, hi: V3) -> [(V3, V3); 6] {
    [
        (lo, V3::X),
        (hi, -V3::X),
        (lo, V3::Y),
        (hi, -V3::Y),
        (lo, V3::Z),
        (hi, -V3::Z),
    ]
}

// ------------------------------------------------------------------------------------------
// 2. Box, e = 1, no gravity
// ------------------------------------------------------------------------------------------

const BOX_R: f64 = 1e-3;
const BOX_L: f64 = 0.03;
const BOX_N: u32 = 200;
const BOX_T: f64 = 0.5;

fn box_world(law: Law, dt: f64, allow: bool) -> Res<World> {
    let h = 0.5 * BOX_L;
    let pad = 2.0 * BOX_R;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-h - pad, -h - pad, -h - pad),
        V3::new(h + pad, h + pad, h + pad),
        BOX_R,
        BOX_N,
    );
    cfg.gravity = V3::ZERO;
    cfg.contact = law.model(1.0, Damping::Unclipped);
    cfg.default_pair = pair(1.0);
    cfg.timestep.allow_unstable = allow;
    let mut w = World::new(cfg)?;
    let m = w.add_material(Material::new(1e8, 0.3, 2500.0))?;
    let rigid = w.add_material(Material::rigid())?;
    for (point, normal) in planes(V3::new(-h, -h, -h), V3::new(h, h, h)) {
        w.add_wall(Wall {
            shape: WallShape::Plane { point, normal },
            material: rigid,
            motion: WallMotion::default(),
        })?;
    }
    let ids = fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-h, -h, -h),
            hi: V3::new(h, h, h),
        },
        BOX_N,
        &SizeDistribution::mono(BOX_R),
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(1.0, 1.0, 1.0),
        },
        42,
        10_000,
    )?;
    if ids.len() != BOX_N as usize {
        return Err("box: not all spheres placed".into());
    }
    Ok(w)
}

fn energy_box(csv: &mut String) -> Res<()> {
    writeln!(
        csv,
        "law,fraction,dt_s,guard_fraction,guard,steps,max_rel_drift,final_rel_drift,wall_s,\
         wall_s_per_sim_s,failure"
    )?;
    for law in [Law::Hertz, Law::Hooke] {
        let probe = box_world(law, 1.0, true)?;
        let (ray, col) = probe.critical_steps();
        let guard = guard_fraction(&probe);
        println!(
            "\n### box {} (N = {BOX_N}, R = 1 mm, E = 1e8 Pa, ±1 m/s, {BOX_T} s simulated; \
             Δt_R = {ray:.4e} s, t_c(1 m/s) = {col:.4e} s, guard = {guard:.3} Δt_R)",
            law.name()
        );
        println!("| dt/Δt_R | guard | steps | max abs(ΔE)/E₀ | final ΔE/E₀ | wall s | wall s per simulated s | |");
        println!("|---|---|---|---|---|---|---|---|");
        for &f in &BOX_FRACTIONS {
            let w = box_world(law, f * ray, f > guard * (1.0 + 1e-12))?;
            let d = drift(w, BOX_T);
            println!(
                "| {f} | {} | {} | {:.2e} | {:+.2e} | {:.2} | {:.1} | {} |",
                guard_word(f, guard),
                d.steps,
                d.max_rel,
                d.final_rel,
                d.wall_s,
                d.wall_s / BOX_T,
                d.failure.as_deref().unwrap_or("")
            );
            writeln!(
                csv,
                "{},{f},{:e},{guard:.6},{},{},{:e},{:e},{:.4},{:.4},{}",
                law.name(),
                f * ray,
                guard_word(f, guard),
                d.steps,
                d.max_rel,
                d.final_rel,
                d.wall_s,
                d.wall_s / BOX_T,
                d.failure.unwrap_or_default().replace(',', ";")
            )?;
        }
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// 3. Stability map: settled bed, e = 1, gravity on
// ------------------------------------------------------------------------------------------

const BED_R: f64 = 1e-3;
const BED_SPACING: f64 = 0.0022;
const BED_NX: u32 = 8;
const BED_NZ: u32 = 5;
const BED_T: f64 = 0.5;
const SETTLE_FRACTION: f64 = 0.05;
const SETTLE_E: f64 = 0.3;
/// Velocity damping while settling: scale by exp(−dt_block / τ) every 10 steps.
const SETTLE_TAU: f64 = 0.01;
const SETTLE_DAMPED_T: f64 = 0.4;
const SETTLE_FREE_T: f64 = 0.02;

fn bed_material() -> Material {
    Material::new(5e6, 0.3, 2500.0)
}

fn bed_extent() -> V3 {
    let l = BED_NX as f64 * BED_SPACING;
    V3::new(l, l, (BED_NZ + 3) as f64 * BED_SPACING)
}

fn bed_config(law: Law, dt: f64, e: f64, allow: bool) -> WorldConfig {
    let hi = bed_extent();
    let pad = V3::new(2.0 * BED_R, 2.0 * BED_R, 2.0 * BED_R);
    let n = BED_NX * BED_NX * BED_NZ;
    let mut cfg = WorldConfig::new(dt, V3::ZERO - pad, hi + pad, BED_R, n);
    cfg.skin = 0.5 * BED_R;
    cfg.gravity = V3::new(0.0, 0.0, -9.81);
    cfg.contact = law.model(1.0, Damping::Unclipped);
    cfg.default_pair = pair(e);
    cfg.timestep.allow_unstable = allow;
    cfg
}

fn add_bed_walls(w: &mut World, m: u32) -> Res<()> {
    for (point, normal) in planes(V3::ZERO, bed_extent()) {
        w.add_wall(Wall {
            shape: WallShape::Plane { point, normal },
            material: m,
            motion: WallMotion::default(),
        })?;
    }
    Ok(())
}

fn settle_bed(law: Law) -> Res<World> {
    let probe = {
        let mut w = World::new(bed_config(law, 1.0, SETTLE_E, true))?;
        let m = w.add_material(bed_material())?;
        w.add_particle(ParticleSpec::at(bed_extent() * 0.5, BED_R, m))?;
        w
    };
    let dt = SETTLE_FRACTION * probe.critical_steps().0;
    let mut w = World::new(bed_config(law, dt, SETTLE_E, false))?;
    let m = w.add_material(bed_material())?;
    add_bed_walls(&mut w, m)?;
    let ext = bed_extent();
    let n = BED_NX * BED_NX * BED_NZ;
    let ids = fill_lattice(
        &mut w,
        Region::Box {
            lo: V3::ZERO,
            hi: V3::new(ext.x, ext.y, BED_NZ as f64 * BED_SPACING),
        },
        BED_SPACING,
        0.09 * BED_R,
        &SizeDistribution::mono(BED_R),
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(0.05, 0.05, 0.0),
        },
        n,
        15_485_863,
    )?;
    if ids.len() != n as usize {
        return Err(format!("bed: lattice gave {} spheres, not {n}", ids.len()).into());
    }
    let block = 10u64;
    let scale = (-(block as f64) * dt / SETTLE_TAU).exp();
    for _ in 0..(SETTLE_DAMPED_T / dt / block as f64) as u64 {
        w.run(block)?;
        for i in 0..w.len() {
            let (v, om) = (w.velocities()[i], w.omegas()[i]);
            w.set_velocity(i, v * scale, om * scale)?;
        }
    }
    w.run((SETTLE_FREE_T / dt) as u64)?;
    Ok(w)
}

/// A copy of the settled bed (positions, velocities, spins) in an e = 1 world with step `dt`.
fn bed_copy(law: Law, settled: &World, dt: f64, allow: bool) -> Res<World> {
    let mut w = World::new(bed_config(law, dt, 1.0, allow))?;
    let m = w.add_material(bed_material())?;
    add_bed_walls(&mut w, m)?;
    for i in 0..settled.len() {
        w.add_particle(ParticleSpec {
            position: settled.positions()[i],
            velocity: settled.velocities()[i],
            omega: settled.omegas()[i],
            radius: settled.radii()[i],
            material: m,
        })?;
    }
    Ok(w)
}

fn stability(csv: &mut String, summary: &mut String) -> Res<()> {
    writeln!(
        csv,
        "law,fraction,dt_s,guard_fraction,guard,steps,max_rel_drift,drift_per_s,wall_s,failure"
    )?;
    for law in [Law::Hertz, Law::Hooke] {
        let t0 = Instant::now();
        let settled = settle_bed(law)?;
        let vrms = (settled.velocities().iter().map(|v| v.norm2()).sum::<f64>()
            / settled.len() as f64)
            .sqrt();
        let (ray, col) = settled.critical_steps();
        let guard = guard_fraction(&settled);
        let e = settled.energy();
        println!(
            "\n### stability {} (N = {}, d = 2 mm, E = 5e6 Pa, settled in {:.1} s wall: vrms = \
             {vrms:.2e} m/s, {:.2} contacts/particle, E = {:.4e} J of which elastic {:.2e} J; \
             Δt_R = {ray:.4e} s, t_c(1 m/s) = {col:.4e} s, guard = {guard:.3} Δt_R, {BED_T} s \
             simulated)",
            law.name(),
            settled.len(),
            t0.elapsed().as_secs_f64(),
            2.0 * settled.contact_count() as f64 / settled.len() as f64,
            e.total(),
            e.elastic
        );
        println!("| dt/Δt_R | guard | steps | max abs(ΔE)/E₀ | per simulated s | wall s | |");
        println!("|---|---|---|---|---|---|---|");
        let run = |f: f64, csv: &mut String| -> Res<f64> {
            let w = bed_copy(law, &settled, f * ray, f > guard * (1.0 + 1e-12))?;
            let d = drift(w, BED_T);
            let rate = d.max_rel / BED_T;
            println!(
                "| {f:.4} | {} | {} | {:.2e} | {:.2e} | {:.2} | {}{} |",
                guard_word(f, guard),
                d.steps,
                d.max_rel,
                rate,
                d.wall_s,
                if rate > DRIFT_LIMIT { "**over** " } else { "" },
                d.failure.as_deref().unwrap_or("")
            );
            writeln!(
                csv,
                "{},{f},{:e},{guard:.6},{},{},{:e},{:e},{:.4},{}",
                law.name(),
                f * ray,
                guard_word(f, guard),
                d.steps,
                d.max_rel,
                rate,
                d.wall_s,
                d.failure.unwrap_or_default().replace(',', ";")
            )?;
            Ok(rate)
        };
        let mut last_ok = None;
        let mut first_bad = None;
        for &f in &BED_FRACTIONS {
            let rate = run(f, csv)?;
            if first_bad.is_some() {
                continue;
            }
            if rate > DRIFT_LIMIT {
                first_bad = Some(f);
            } else {
                last_ok = Some(f);
            }
        }
        let limit = match (last_ok, first_bad) {
            (Some(mut lo), Some(mut hi)) => {
                println!("| bisection | | | | | | |");
                for _ in 0..5 {
                    let mid = 0.5 * (lo + hi);
                    if run(mid, csv)? > DRIFT_LIMIT {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                format!("between {lo:.4} and {hi:.4} Δt_R")
            }
            (None, Some(hi)) => format!("below {hi} Δt_R"),
            (_, None) => "above the largest fraction tried".to_string(),
        };
        let line = format!(
            "stability limit {}: drift > {DRIFT_LIMIT:e}/s {limit}; default guard {guard:.3} Δt_R",
            law.name()
        );
        println!("\n{line}");
        writeln!(summary, "{line}")?;
    }
    Ok(())
}

fn out_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"))
        .join("tsubu-bench")
        .join("accuracy")
}

fn with_one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> Res<R> {
    #[cfg(feature = "rayon")]
    {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        Ok(pool.install(f))
    }
    #[cfg(not(feature = "rayon"))]
    {
        Ok(f())
    }
}

fn main() -> Res<()> {
    let dir = out_dir();
    std::fs::create_dir_all(&dir)?;
    let t0 = Instant::now();
    let only = std::env::var("TSUBU_ACCURACY_ONLY").unwrap_or_default();
    with_one_thread(|| -> Result<(), String> {
        let go = |part: &str| only.is_empty() || only == part;
        let err = |e: Box<dyn std::error::Error>| e.to_string();
        if go("impacts") {
            let mut csv = String::new();
            impacts(&mut csv).map_err(err)?;
            std::fs::write(dir.join("impacts.csv"), csv).map_err(|e| e.to_string())?;
        }
        if go("box") {
            let mut csv = String::new();
            energy_box(&mut csv).map_err(err)?;
            std::fs::write(dir.join("box.csv"), csv).map_err(|e| e.to_string())?;
        }
        if go("stability") {
            let mut csv = String::new();
            let mut summary = String::new();
            stability(&mut csv, &mut summary).map_err(err)?;
            std::fs::write(dir.join("stability.csv"), csv).map_err(|e| e.to_string())?;
            std::fs::write(dir.join("stability_summary.txt"), summary)
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })??;
    println!(
        "\naccuracy bench: {:.1} s wall, CSVs in {}",
        t0.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(())
}
