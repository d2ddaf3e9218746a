//! Cost of non-spherical pair detection (issue #5, "Speed"): a superquadric pair (several
//! exponents, cold and warm start) and a six-sphere clump pair (36 member pairs) against a
//! sphere pair (distance check + normal), and the cost of a *typical* neighbour-list pair in a
//! random dense packing of each shape.
//!
//! ```text
//! cargo bench --bench shapes
//! ```
//!
//! Environment: `TSUBU_BENCH_PAIRS` (configurations per contact case, default 4096),
//! `TSUBU_BENCH_REPEAT` (timed passes per case, default 21; the median is reported with the
//! min–max of the passes), `TSUBU_BENCH_TOL` (superquadric solver tolerance, default
//! `SqParams::default().tol`), `TSUBU_BENCH_PACK` (particles per packing, default 256),
//! `TSUBU_BENCH_PHI` (packing solid fraction, default 0.55; a packing of fewer than 2 bodies
//! skips the mix), `TSUBU_BENCH_ONLY` (run only the superquadric shapes whose name contains
//! it). A full run takes about half a minute.
//!
//! **Contact cases.** Every configuration is a pair *in contact*: for random orientations and
//! a random direction `u` the touching distance `d_t` along `u` is found (one solve at any
//! distance gives the common gauge level `s`, and `d_t = d/s` by homogeneity), and B is placed
//! at `d_t − 0.02·size` (overlap ≈ 1 % of the body's diameter, like the sphere pairs). "Warm"
//! starts each pair from the solution of the same pair one step earlier (B shifted by 0.13 % of
//! the size and turned by 1 mrad), as in a time step.
//!
//! **Packing mix.** `TSUBU_BENCH_PACK` bodies of one shape, random orientations, in a periodic
//! cube at solid fraction `TSUBU_BENCH_PHI`: random positions at a fiftieth of it, then
//! compressed in 2 % steps, each followed by push-apart sweeps (every overlapping pair moved
//! apart along its contact normal) until the largest overlap is below 0.5 % of the size, at
//! most 400 sweeps per step (the last column gives the sweeps and the final overlap). The
//! neighbour list holds every pair whose bounding spheres are closer than 10 % of the bounding
//! diameter (the skin); each pair is timed warm (from the same packing one step earlier, every
//! body shifted by 0.1 % of the size and turned by 1 mrad), the way a time step sees it.
//! The table says how the pairs split between the bounding-sphere pre-check, the box
//! pre-check, the warm-start separating plane (`SqStatus::SeparatedWarm`), "separated" after
//! the solve, and contacts.
//!
//! Times are ns per pair, single thread, measured as this thread's CPU time
//! (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on Linux, so the time the bench is descheduled by
//! other processes is not counted; wall clock elsewhere): the median over the passes with the
//! min–max in brackets. The CPU clock does not remove cache and memory-bandwidth interference
//! from other processes; the spread shows what is left.

use std::hint::black_box;

use tsubu_core::rigid::Quat;
use tsubu_core::rng::Rng;
use tsubu_core::shape::clump::{clump_pair, sphere_pair, ClumpTemplate, MemberContact};
use tsubu_core::shape::superquadric::{
    sq_pair, CurvatureRadius, Pose, SqParams, SqReuse, SqStatus, Superquadric, Warm,
};
use tsubu_core::V3;

fn env_u(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn env_f(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn random_quat(rng: &mut Rng) -> Quat {
    loop {
        let q = Quat::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if q.norm2() > 0.05 && q.norm2() <= 1.0 {
            return q.normalized().unwrap();
        }
    }
}

fn random_dir(rng: &mut Rng) -> V3 {
    loop {
        let v = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if v.norm2() > 0.01 && v.norm2() <= 1.0 {
            return v.normalized().unwrap();
        }
    }
}

/// Median, min and max over the passes of the time per item (ns).
#[derive(Clone, Copy)]
struct Stat {
    med: f64,
    min: f64,
    max: f64,
}

impl Stat {
    fn cell(&self) -> String {
        format!("{:.1} ({:.1}–{:.1})", self.med, self.min, self.max)
    }
}

/// A clock of this thread's CPU time (ns), so that time the thread spends descheduled (other
/// processes on a shared machine) is not counted; wall-clock time elsewhere.
#[cfg(target_os = "linux")]
fn now_ns() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 * 1e9 + t.tv_nsec as f64
}
#[cfg(not(target_os = "linux"))]
fn now_ns() -> f64 {
    use std::sync::OnceLock;
    use std::time::Instant;
    static T0: OnceLock<Instant> = OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e9
}

/// One untimed warm-up pass, then `repeat` timed passes of `f` over `n` items.
fn time_ns<F: FnMut() -> u64>(repeat: usize, n: usize, mut f: F) -> (Stat, u64) {
    let check = black_box(f());
    let mut v = Vec::with_capacity(repeat);
    for _ in 0..repeat.max(1) {
        let t = now_ns();
        let c = black_box(f());
        v.push((now_ns() - t) / n as f64);
        assert_eq!(c, check, "passes disagree");
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (
        Stat {
            med: v[v.len() / 2],
            min: v[0],
            max: v[v.len() - 1],
        },
        check,
    )
}

/// Periodic image of `d` in a cube of side `l`.
fn wrap(d: V3, l: f64) -> V3 {
    let w = |x: f64| x - l * (x / l).round();
    V3::new(w(d.x), w(d.y), w(d.z))
}

struct Packing {
    pos: Vec<V3>,
    ori: Vec<Quat>,
    side: f64,
    sweeps: u32,
    max_overlap: f64,
}

/// Random dense packing of `n` copies of `s` at solid fraction `phi` (see the module docs).
fn make_packing(s: &Superquadric, n: usize, phi: f64, size: f64, rng: &mut Rng) -> Packing {
    let p = SqParams::default();
    let side = (n as f64 * s.volume() / phi).cbrt();
    let mut l = side * 50f64.cbrt();
    let mut pos: Vec<V3> = (0..n)
        .map(|_| V3::new(rng.range(0.0, l), rng.range(0.0, l), rng.range(0.0, l)))
        .collect();
    let ori: Vec<Quat> = (0..n).map(|_| random_quat(rng)).collect();
    let r2 = 2.0 * s.bounding_radius();
    let mut disp = vec![V3::ZERO; n];
    let mut sweeps = 0u32;
    let mut max_ov = 0.0;
    loop {
        let target = (l * 0.98).max(side);
        for x in pos.iter_mut() {
            *x *= target / l;
        }
        l = target;
        // Relax overlaps at this density.
        for _ in 0..400 {
            sweeps += 1;
            max_ov = 0.0f64;
            disp.iter_mut().for_each(|d| *d = V3::ZERO);
            for i in 0..n {
                for j in i + 1..n {
                    let t = wrap(pos[j] - pos[i], l);
                    if t.norm2() >= r2 * r2 {
                        continue;
                    }
                    let pa = Pose::new(pos[i], ori[i]);
                    let pb = Pose::new(pos[i] + t, ori[j]);
                    let o = sq_pair(s, &pa, s, &pb, None, &p);
                    let (dv, ov) = match (o.status, o.contact) {
                        (SqStatus::Contact, Some(c)) => (c.normal * (0.6 * c.overlap), c.overlap),
                        (SqStatus::NotConverged, _) => {
                            // Deep or coincident: push apart along the centre line.
                            let u = t.normalized().unwrap_or(V3::X);
                            (u * (0.1 * size), size)
                        }
                        _ => continue,
                    };
                    max_ov = max_ov.max(ov);
                    disp[i] -= dv * 0.5;
                    disp[j] += dv * 0.5;
                }
            }
            for (x, d) in pos.iter_mut().zip(&disp) {
                *x += *d;
            }
            if max_ov < 0.005 * size {
                break;
            }
        }
        if l <= side {
            break;
        }
    }
    Packing {
        pos,
        ori,
        side: l,
        sweeps,
        max_overlap: max_ov,
    }
}

fn main() {
    let n = env_u("TSUBU_BENCH_PAIRS", 4096);
    let repeat = env_u("TSUBU_BENCH_REPEAT", 21);
    let npack = env_u("TSUBU_BENCH_PACK", 256);
    let phi = env_f("TSUBU_BENCH_PHI", 0.55);
    let size = 1e-3;
    let mut rng = Rng::new(20_170_101);

    // Sphere pairs: radius 1 mm, overlap 2 % of the radius.
    let sph: Vec<(V3, V3)> = (0..n)
        .map(|_| {
            let xa = V3::new(
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
            );
            (xa, xa + random_dir(&mut rng) * (2.0 * size * 0.99))
        })
        .collect();
    let (t_sphere, c_sphere) = time_ns(repeat, n, || {
        let mut k = 0u64;
        for &(a, b) in &sph {
            if let Some((ov, nrm)) = sphere_pair(black_box(a), size, black_box(b), size) {
                black_box((ov, nrm));
                k += 1;
            }
        }
        k
    });
    assert_eq!(c_sphere, n as u64);
    let ts = t_sphere.med;

    println!(
        "# tsubu shapes bench: {n} configurations per case, median (min–max) of {repeat} passes"
    );
    println!();
    println!("## Pairs in contact");
    println!();
    println!("| case | ns / pair | × sphere pair | mean iterations | contacts / pairs |");
    println!("|---|---:|---:|---:|---:|");
    println!(
        "| sphere pair (distance + normal) | {} | 1.0 | – | {c_sphere}/{n} |",
        t_sphere.cell()
    );

    // Clump pairs: six-sphere element, D = 1 mm, β = 0.4, overlapping bounding spheres.
    let tmpl = ClumpTemplate::six_sphere(size, 0.4, 256).unwrap();
    let rb = tmpl.bounding_radius;
    let clumps: Vec<(V3, Quat, V3, Quat)> = (0..n)
        .map(|_| {
            let xa = V3::new(
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
            );
            let xb = xa + random_dir(&mut rng) * (2.0 * rb * 0.9);
            (xa, random_quat(&mut rng), xb, random_quat(&mut rng))
        })
        .collect();
    let mut out = [MemberContact::default(); 36];
    let (t_clump, c_clump) = time_ns(repeat, n, || {
        let mut k = 0u64;
        let mut pa = [V3::ZERO; 6];
        let mut pb = [V3::ZERO; 6];
        for &(xa, qa, xb, qb) in &clumps {
            tmpl.member_positions(black_box(xa), black_box(qa), &mut pa);
            tmpl.member_positions(black_box(xb), black_box(qb), &mut pb);
            let m = clump_pair(&tmpl, xa, &pa, &tmpl, xb, &pb, &mut out);
            black_box(&out);
            k += (m > 0) as u64;
        }
        k
    });
    println!(
        "| six-sphere clump pair (β = 0.4, 36 member pairs + member positions) | {} | {:.1} | – | {c_clump}/{n} |",
        t_clump.cell(),
        t_clump.med / ts
    );

    // Superquadric pairs.
    let mut p = SqParams::default();
    if let Some(t) = std::env::var("TSUBU_BENCH_TOL")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        p.tol = t;
    }
    let shapes: [(&str, Superquadric); 5] = [
        (
            "sphere as superquadric (n1 = n2 = 2)",
            Superquadric::sphere(size).unwrap(),
        ),
        (
            "ellipsoid 1 : 0.7 : 0.5 (n = 2)",
            Superquadric::new(size, 0.7 * size, 0.5 * size, 2.0, 2.0).unwrap(),
        ),
        (
            "n1 = n2 = 4",
            Superquadric::new(size, 0.8 * size, 0.8 * size, 4.0, 4.0).unwrap(),
        ),
        (
            "cube-like n1 = n2 = 8",
            Superquadric::new(size, size, size, 8.0, 8.0).unwrap(),
        ),
        (
            "cylinder-like n1 = 2, n2 = 7.5 (non-integer exponent)",
            Superquadric::new(0.6 * size, 0.6 * size, size, 2.0, 7.5).unwrap(),
        ),
    ];
    let only = std::env::var("TSUBU_BENCH_ONLY").unwrap_or_default();
    let mut mix_rows = Vec::new();
    for (name, s) in &shapes {
        if !name.contains(only.as_str()) {
            continue;
        }
        // (A, B now, B one step earlier), all in contact.
        let mut cfg: Vec<(Pose, Pose, Pose)> = Vec::with_capacity(n);
        let mut skipped = 0u32;
        while cfg.len() < n {
            let qa = random_quat(&mut rng);
            let qb = random_quat(&mut rng);
            let u = random_dir(&mut rng);
            let ha = s.support(qa.rotate_inv(u)).dot(qa.rotate_inv(u));
            let hb = s.support(qb.rotate_inv(-u)).dot(qb.rotate_inv(-u));
            let xa = V3::new(
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
                rng.range(0.0, 0.1),
            );
            let pa = Pose::new(xa, qa);
            // Any distance where the solve runs gives the touching distance d0/level (the box
            // pre-check may reject a pair whose projections on u overlap: move closer).
            let mut d0 = (ha + hb) * 0.98;
            let mut o = sq_pair(s, &pa, s, &Pose::new(xa + u * d0, qb), None, &p);
            for _ in 0..20 {
                if o.status != SqStatus::SeparatedPrecheck {
                    break;
                }
                d0 *= 0.9;
                o = sq_pair(s, &pa, s, &Pose::new(xa + u * d0, qb), None, &p);
            }
            if !(o.level > 0.0 && o.level.is_finite()) {
                skipped += 1;
                continue;
            }
            let dt = d0 / o.level;
            let xb = xa + u * (dt - 0.02 * size);
            let pb = Pose::new(xb, qb);
            let pb_prev = Pose::new(
                xb - V3::new(1e-3, -0.5e-3, 0.7e-3) * size,
                qb * Quat::from_axis_angle(V3::new(0.3, 1.0, -0.2), -1e-3),
            );
            let now = sq_pair(s, &pa, s, &pb, None, &p);
            let prev = sq_pair(s, &pa, s, &pb_prev, None, &p);
            if now.status != SqStatus::Contact || prev.status != SqStatus::Contact {
                skipped += 1;
                continue;
            }
            cfg.push((pa, pb, pb_prev));
        }
        let (t_cold, c_cold) = time_ns(repeat, n, || {
            let mut k = 0u64;
            for (pa, pb, _) in &cfg {
                let o = sq_pair(s, black_box(pa), s, black_box(pb), None, &p);
                black_box(&o);
                k += (o.status == SqStatus::Contact) as u64;
            }
            k
        });
        let warms: Vec<Option<Warm>> = cfg
            .iter()
            .map(|(pa, _, pbp)| Some(sq_pair(s, pa, s, pbp, None, &p).warm))
            .collect();
        let (t_warm, c_warm) = time_ns(repeat, n, || {
            let mut k = 0u64;
            for ((pa, pb, _), w) in cfg.iter().zip(&warms) {
                let o = sq_pair(s, black_box(pa), s, black_box(pb), black_box(*w), &p);
                black_box(&o);
                k += (o.status == SqStatus::Contact) as u64;
            }
            k
        });
        // Warm, no curvature radius (a Hooke contact law).
        let ph = SqParams {
            curvature: CurvatureRadius::Skip,
            ..p
        };
        let (t_hooke, c_hooke) = time_ns(repeat, n, || {
            let mut k = 0u64;
            for ((pa, pb, _), w) in cfg.iter().zip(&warms) {
                let o = sq_pair(s, black_box(pa), s, black_box(pb), black_box(*w), &ph);
                black_box(&o);
                k += (o.status == SqStatus::Contact) as u64;
            }
            k
        });
        let it_hooke: u64 = cfg
            .iter()
            .zip(&warms)
            .map(|((pa, pb, _), w)| sq_pair(s, pa, s, pb, *w, &ph).iterations as u64)
            .sum();
        let it_cold: u64 = cfg
            .iter()
            .map(|(pa, pb, _)| sq_pair(s, pa, s, pb, None, &p).iterations as u64)
            .sum();
        let it_warm: u64 = cfg
            .iter()
            .zip(&warms)
            .map(|((pa, pb, _), w)| sq_pair(s, pa, s, pb, *w, &p).iterations as u64)
            .sum();
        println!(
            "| superquadric {name}, cold | {} | {:.1} | {:.2} | {c_cold}/{n} |",
            t_cold.cell(),
            t_cold.med / ts,
            it_cold as f64 / n as f64
        );
        println!(
            "| superquadric {name}, warm | {} | {:.1} | {:.2} | {c_warm}/{n} |",
            t_warm.cell(),
            t_warm.med / ts,
            it_warm as f64 / n as f64
        );
        println!(
            "| superquadric {name}, warm, no curvature radius (Hooke) | {} | {:.1} | {:.2} | {c_hooke}/{n} |",
            t_hooke.cell(),
            t_hooke.med / ts,
            it_hooke as f64 / n as f64
        );
        // Contact reuse (`SqParams::reuse`): the contact solved one step earlier, moved to
        // the poses now (what a World step costs for a pair within the reuse threshold).
        let kept: Vec<SqReuse> = cfg
            .iter()
            .map(|(pa, _, pbp)| {
                let c = sq_pair(s, pa, s, pbp, None, &p).contact.unwrap();
                SqReuse::new(&c, pa, pbp)
            })
            .collect();
        let len = s.bounding_radius();
        let (t_moved, c_moved) = time_ns(repeat, n, || {
            let mut k = 0u64;
            for ((pa, pb, _), r) in cfg.iter().zip(&kept) {
                let o = black_box(r).moved(black_box(pa), black_box(pb), len, 1.0);
                black_box(&o);
                k += o.is_some() as u64;
            }
            k
        });
        println!(
            "| superquadric {name}, contact moved from the step before (reuse) | {} | {:.1} | 0 | {c_moved}/{n} |",
            t_moved.cell(),
            t_moved.med / ts,
        );
        if skipped > 0 {
            eprintln!("({name}: {skipped} candidate configurations skipped: not in contact or not converged)");
        }

        // Packing mix.
        if npack < 2 {
            continue;
        }
        let pk = make_packing(s, npack, phi, size, &mut rng);
        let skin = 0.1 * 2.0 * s.bounding_radius();
        let rcut = 2.0 * s.bounding_radius() + skin;
        let mut pairs: Vec<(Pose, Pose, Option<Warm>)> = Vec::new();
        let mut moved: Vec<(V3, Quat)> = Vec::with_capacity(npack);
        for i in 0..npack {
            let dv = random_dir(&mut rng) * (1e-3 * size);
            let q = pk.ori[i] * Quat::from_axis_angle(random_dir(&mut rng), 1e-3);
            moved.push((pk.pos[i] + dv, q));
        }
        for i in 0..npack {
            for j in i + 1..npack {
                let t = wrap(pk.pos[j] - pk.pos[i], pk.side);
                if t.norm() >= rcut {
                    continue;
                }
                // Previous step: the packing; now: every body moved a little.
                let prev = sq_pair(
                    s,
                    &Pose::new(pk.pos[i], pk.ori[i]),
                    s,
                    &Pose::new(pk.pos[i] + t, pk.ori[j]),
                    None,
                    &p,
                );
                let w = match prev.status {
                    SqStatus::Contact | SqStatus::Separated => Some(prev.warm),
                    _ => None,
                };
                let tm = wrap(moved[j].0 - moved[i].0, pk.side);
                pairs.push((
                    Pose::new(moved[i].0, moved[i].1),
                    Pose::new(moved[i].0 + tm, moved[j].1),
                    w,
                ));
            }
        }
        let m = pairs.len();
        let mut counts = [0u64; 5];
        for (pa, pb, w) in &pairs {
            let o = sq_pair(s, pa, s, pb, *w, &p);
            let d = (pb.position - pa.position).norm();
            let k = match o.status {
                SqStatus::SeparatedPrecheck if d >= 2.0 * s.bounding_radius() => 0,
                SqStatus::SeparatedPrecheck => 1,
                SqStatus::SeparatedWarm => 2,
                SqStatus::Separated | SqStatus::NotConverged => 3,
                SqStatus::Contact => 4,
            };
            counts[k] += 1;
        }
        let (t_mix, c_mix) = time_ns(repeat, m, || {
            let mut k = 0u64;
            for (pa, pb, w) in &pairs {
                let o = sq_pair(s, black_box(pa), s, black_box(pb), black_box(*w), &p);
                black_box(&o);
                k += (o.status == SqStatus::Contact) as u64;
            }
            k
        });
        // The same neighbour list timed as spheres of the bounding radius (what a sphere
        // simulation pays per neighbour-list pair).
        let rbd = s.bounding_radius();
        let (t_mix_sph, _) = time_ns(repeat, m, || {
            let mut k = 0u64;
            for (pa, pb, _) in &pairs {
                if let Some(r) =
                    sphere_pair(black_box(pa.position), rbd, black_box(pb.position), rbd)
                {
                    black_box(r);
                    k += 1;
                }
            }
            k
        });
        mix_rows.push(format!(
            "| {name} | {:.3} | {:.2} | {} | {:.1} | {:.2} | {} / {} / {} / {} / {} | {} | {:.1} | {} |",
            phi,
            2.0 * m as f64 / npack as f64,
            t_mix.cell(),
            t_mix.med / ts,
            t_mix_sph.med,
            counts[0],
            counts[1],
            counts[2],
            counts[3],
            counts[4],
            m,
            2.0 * c_mix as f64 / npack as f64,
            format_args!(
                "{} sweeps, max overlap {:.2} % of size",
                pk.sweeps,
                100.0 * pk.max_overlap / size
            ),
        ));
    }
    if !mix_rows.is_empty() {
        print_mix(npack, &mix_rows);
    }
    println!();
    println!(
        "iterations = Newton iterations of the midway-point solve + 1-D surface solves; tol = {:e}, cap = {}",
        p.tol, p.max_iter
    );
}

fn print_mix(npack: usize, mix_rows: &[String]) {
    println!();
    println!(
        "## Packing mix: warm neighbour-list pairs ({npack} bodies, periodic, skin 10 % of the bounding diameter)"
    );
    println!();
    println!("| shape | solid fraction | neighbours / body | ns / pair | × sphere pair | same list as spheres, ns / pair | bounding sphere / box / warm plane / solve: separated / contact | pairs | contacts / body | packing |");
    println!("|---|---:|---:|---:|---:|---:|---|---:|---:|---|");
    for r in mix_rows {
        println!("{r}");
    }
}
