//! The angle-of-repose test (seed §4.2, §4.4): a cylinder standing on a disk is filled with
//! randomly placed, randomly oriented particles that fall and settle; the cylinder is lifted at
//! constant speed; the heap that stays on the disk is measured.
//!
//! # Set-up (lengths in units of the member diameter `D`)
//!
//! * Disk of radius `R` at `z = 0` (two-sided); the cylinder (a thin open shell of the same
//!   radius `R`) stands on it. A catch floor lies `4 D` below the disk, with side walls
//!   `6 D` outside the disk, so that what falls off the disk stays in the domain and never
//!   touches the heap again. The cylinder's height is set below.
//! * Fill: `n` particles placed by random sequential addition of their bounding spheres
//!   (clumps: uniformly random orientations) in an upright cylinder region of radius
//!   `R − r_b` above the disk, all at once; they fall into the cylinder and settle
//!   (`t_fill = √(2 z_top/g) + 30 √(D/g)`).
//! * Cylinder height `L = max(height_d D, 1.3 h_fill + 2 D)` with `h_fill` the settled fill at
//!   a solid fraction of 0.55.
//! * Lift: the cylinder moves up at `v_lift` (default `0.2 √(g D)`) by `L + D`, then stops.
//! * Rest: the run continues until the kinetic energy of the particles still on the disk is
//!   below `5e-5 m g D` per particle (checked every `5 √(D/g)`), at most `t_rest_max`.
//!
//! # Measurement (documented method)
//!
//! Particles on the heap: centre above the disk (`z > 0`) and within `R + D` of the axis.
//! **Heap height**: the highest particle centre (as the seed's Fig. 13). **Angle of repose**:
//! the free surface is sampled by the highest particle centre in each cell of a polar grid
//! (8 sectors × radial bins of width `D`) restricted to `0.25 R ≤ r ≤ R`; a least-squares line
//! `z = a − b r` through these points gives `θ = atan(b)`. The apex and the rim are excluded
//! because the slope is undefined there; the fit's residual and point count are reported.
//!
//! Everything runs through the core (`World`), so a case gives the same bits for any thread
//! count.

use std::time::Instant;
use tsubu_core::insert::{self, InitialVelocity, Region};
use tsubu_core::math;
use tsubu_core::shape::clump::ClumpTemplate;
use tsubu_core::shape::superquadric::{SqParams, Superquadric};
use tsubu_core::{
    Capacity, ContactModel, Material, PairProps, ParticleSpec, Rolling, SqSpec, Wall, WallMotion,
    WallShape, World, WorldConfig, V3,
};

/// The particle shape of one case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Spheres of the volume of the six-sphere clump with `beta_volume` (so that the heap
    /// volume matches that case).
    Sphere { beta_volume: f64 },
    /// The seed's six-sphere clump with protruding coefficient `beta`.
    Clump { beta: f64 },
    /// A superquadric of the shape sweep (seed §4.4, Fig. 10), of the volume of a sphere of
    /// diameter D.
    Superquadric(SqKind),
}

/// The superquadric shapes of the sweep, all of the volume of a sphere of diameter `D`
/// (proportions and exponents below; the seed's Fig. 10 shows four such shapes and a sphere
/// without listing their parameters, so these are tsubu's choice, one per family that the
/// seed names: sphere, ellipsoid, cylinder, box).
///
/// In `(|x/a|^n2 + |y/b|^n2)^(n1/n2) + |z/c|^n1 = 1` the exponent `n2` shapes the cross-section
/// in the x-y plane and `n1` the profile along z: `n2 = 2, n1 ≫ 2` is a circular cylinder
/// with flat ends, `n1 = n2 ≫ 2` a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SqKind {
    /// `a = b = c`, `n1 = n2 = 2`: the sphere through the superquadric path.
    Sphere,
    /// Prolate ellipsoid `a : b : c = 1 : 1 : 2`, `n1 = n2 = 2`.
    Ellipsoid,
    /// Cylinder-like, length = diameter (`a = b = c`), `n1 = 8`, `n2 = 2`.
    Cylinder,
    /// Cube-like, `a = b = c`, `n1 = n2 = 8`.
    Cube,
    /// Elongated box `a : b : c = 1 : 1 : 2`, `n1 = n2 = 8`.
    Box,
}

impl SqKind {
    /// All kinds, in table order.
    pub const ALL: [SqKind; 5] = [
        SqKind::Sphere,
        SqKind::Ellipsoid,
        SqKind::Cylinder,
        SqKind::Cube,
        SqKind::Box,
    ];

    /// The name used by `tsubu repose --shapes` and in the tables.
    pub fn name(self) -> &'static str {
        match self {
            SqKind::Sphere => "sq-sphere",
            SqKind::Ellipsoid => "ellipsoid",
            SqKind::Cylinder => "cylinder",
            SqKind::Cube => "cube",
            SqKind::Box => "box",
        }
    }

    /// The kind of a name of [`SqKind::name`].
    pub fn from_name(s: &str) -> Option<SqKind> {
        SqKind::ALL.into_iter().find(|k| k.name() == s)
    }

    /// Half axes (relative) and exponents `(n1, n2)`.
    fn proportions(self) -> ([f64; 3], f64, f64) {
        match self {
            SqKind::Sphere => ([1.0, 1.0, 1.0], 2.0, 2.0),
            SqKind::Ellipsoid => ([1.0, 1.0, 2.0], 2.0, 2.0),
            SqKind::Cylinder => ([1.0, 1.0, 1.0], 8.0, 2.0),
            SqKind::Cube => ([1.0, 1.0, 1.0], 8.0, 8.0),
            SqKind::Box => ([1.0, 1.0, 2.0], 8.0, 8.0),
        }
    }

    /// The shape scaled to the volume of a sphere of diameter `d` (closed-form volume,
    /// VALIDATION.md §5).
    pub fn shape(self, d: f64) -> Result<Superquadric, tsubu_core::Error> {
        let ([a, b, c], n1, n2) = self.proportions();
        let unit = Superquadric::new(a, b, c, n1, n2)?;
        let v = std::f64::consts::PI * d * d * d / 6.0;
        let k = math::cbrt(v / unit.volume());
        Superquadric::new(k * a, k * b, k * c, n1, n2)
    }
}

impl Shape {
    pub fn label(&self) -> String {
        match *self {
            Shape::Sphere { .. } => "sphere".into(),
            Shape::Clump { beta } => format!("clump b={beta:.2}"),
            Shape::Superquadric(k) => k.name().into(),
        }
    }

    /// The file tag of the case (`surface_<tag>.csv`).
    pub fn tag(&self) -> String {
        match *self {
            Shape::Sphere { .. } => "sphere".into(),
            Shape::Clump { beta } => format!("b{beta:.2}"),
            Shape::Superquadric(k) => k.name().into(),
        }
    }
}

/// Parameters of one case.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub shape: Shape,
    /// Number of particles (clumps or spheres).
    pub n: u32,
    /// Member diameter D (m).
    pub d: f64,
    /// Disk (and cylinder) radius, in D.
    pub radius_d: f64,
    /// Smallest cylinder height, in D (it is at least 1.3 × the settled fill + 2 D).
    pub height_d: f64,
    /// Lift speed (m/s); `None`: `0.2 √(g D)`.
    pub lift_speed: Option<f64>,
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
    pub restitution: f64,
    pub friction: f64,
    pub rolling_friction: f64,
    /// Wall friction (disk, cylinder, floor).
    pub wall_friction: f64,
    /// Longest rest phase after the lift (s).
    pub t_rest_max: f64,
    pub seed: u64,
}

impl Params {
    /// The reduced case of the test suite: `n` particles on a disk of radius 5 D.
    pub fn reduced(shape: Shape, n: u32) -> Params {
        Params {
            shape,
            n,
            d: 0.01,
            radius_d: 5.0,
            height_d: 4.0,
            lift_speed: None,
            youngs_modulus: 1e7,
            poisson_ratio: 0.3,
            density: 2500.0,
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.0,
            wall_friction: 0.5,
            t_rest_max: 1.5,
            seed: 2026,
        }
    }
}

/// The outcome of one case.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub label: String,
    /// File tag of the case ([`Shape::tag`]).
    pub tag: String,
    /// β (NaN for spheres).
    pub beta: f64,
    pub n: u32,
    /// Particles that stayed on the disk.
    pub on_disk: u32,
    /// Highest particle centre above the disk (m).
    pub heap_height: f64,
    /// Angle of repose from the free-surface fit (degrees).
    pub angle_deg: f64,
    /// Surface points of the fit and the RMS residual of the fit (m).
    pub fit_points: u32,
    pub fit_rms: f64,
    /// The surface points (r, z) used by the fit.
    pub surface: Vec<(f64, f64)>,
    pub steps: u64,
    pub sim_time: f64,
    /// Particles (spheres or clump members) stepped.
    pub particles: u32,
    pub wall_s: f64,
    /// Kinetic energy per particle at the end, in units of m g D.
    pub final_ke: f64,
    /// Superquadric pair solves that did not converge (no force that step) and cylinder-wall
    /// solves whose fallback search failed (no force).
    pub not_converged: (u64, u64),
    /// Seed of the fill (`Params::seed`).
    pub seed: u64,
}

fn plane(point: V3, normal: V3, material: u32) -> Wall {
    Wall {
        shape: WallShape::Plane { point, normal },
        material,
        motion: WallMotion::default(),
    }
}

fn err(e: tsubu_core::Error) -> crate::Error {
    crate::Error::Other(format!("repose: {e}"))
}

/// Heap height and angle of repose of centres `x` on a disk of radius `r_disk` at `z = 0`
/// (method in the module docs). Returns (height, angle in degrees, surface points, RMS
/// residual, particles on the disk).
pub fn measure(x: &[V3], r_disk: f64, d: f64) -> (f64, f64, Vec<(f64, f64)>, f64, u32) {
    const SECTORS: usize = 8;
    let r_in = 0.25 * r_disk;
    let nbins = (((r_disk - r_in) / d).ceil() as usize).max(1);
    let mut best: Vec<Option<(f64, f64)>> = vec![None; SECTORS * nbins];
    let mut height = 0.0f64;
    let mut on = 0u32;
    for p in x {
        let r = math::sqrt(p.x * p.x + p.y * p.y);
        if p.z <= 0.0 || r > r_disk + d {
            continue;
        }
        on += 1;
        height = height.max(p.z);
        if r < r_in || r > r_disk {
            continue;
        }
        let a = math::atan2(p.y, p.x) + std::f64::consts::PI; // 0 ..= 2π
        let s = ((a / (2.0 * std::f64::consts::PI) * SECTORS as f64) as usize).min(SECTORS - 1);
        let b = (((r - r_in) / d) as usize).min(nbins - 1);
        let c = &mut best[s * nbins + b];
        if c.is_none_or(|(_, z)| p.z > z) {
            *c = Some((r, p.z));
        }
    }
    let pts: Vec<(f64, f64)> = best.into_iter().flatten().collect();
    let n = pts.len() as f64;
    if pts.len() < 3 {
        return (height, f64::NAN, pts, f64::NAN, on);
    }
    let (mr, mz) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &pts {
        sxy += (p.0 - mr) * (p.1 - mz);
        sxx += (p.0 - mr) * (p.0 - mr);
    }
    let slope = sxy / sxx; // dz/dr (negative on a heap)
    let mut ss = 0.0;
    for p in &pts {
        let e = p.1 - (mz + slope * (p.0 - mr));
        ss += e * e;
    }
    let angle = math::atan2(-slope, 1.0).to_degrees();
    (height, angle, pts, math::sqrt(ss / n), on)
}

/// Translational kinetic energy of the particles (clumps: bodies) above the disk plane and
/// within `reach` of the axis (what falls off the disk does not count).
fn heap_kinetic(w: &World, reach: f64, mass: f64) -> f64 {
    let (x, v) = if w.clump_count() > 0 {
        (w.clump_positions(), w.clump_velocities())
    } else {
        (w.positions(), w.velocities())
    };
    let mut e = 0.0;
    for (x, v) in x.iter().zip(v) {
        if x.z > 0.0 && x.x * x.x + x.y * x.y <= reach * reach {
            e += 0.5 * mass * v.norm2();
        }
    }
    e
}

/// Run one case.
pub fn run(p: &Params) -> Result<Outcome, crate::Error> {
    let t_wall = Instant::now();
    let d = p.d;
    let g = 9.81;
    let r_disk = p.radius_d * d;
    let tau = math::sqrt(d / g);
    let lift_v = p.lift_speed.unwrap_or(0.2 * math::sqrt(g * d));
    let mut sq = None;
    let (template, beta, rb, members) = match p.shape {
        Shape::Clump { beta } => {
            let t = ClumpTemplate::six_sphere(d, beta, 256).map_err(err)?;
            let rb = t.bounding_radius;
            (Some(t), beta, rb, 6u32)
        }
        Shape::Sphere { beta_volume } => {
            let t = ClumpTemplate::six_sphere(d, beta_volume, 256).map_err(err)?;
            let r = math::cbrt(t.volume * 3.0 / (4.0 * std::f64::consts::PI));
            (None, f64::NAN, r, 1u32)
        }
        Shape::Superquadric(k) => {
            let s = k.shape(d).map_err(err)?;
            sq = Some(s);
            (None, f64::NAN, s.bounding_radius(), 1u32)
        }
    };
    let r_member = match p.shape {
        Shape::Clump { .. } => 0.5 * d,
        Shape::Sphere { .. } | Shape::Superquadric(_) => rb,
    };
    // Bodies (clumps or superquadrics) or plain spheres.
    let bodies = template.is_some() || sq.is_some();
    // Fill region: tall enough for random sequential addition at ~25 % of the bounding
    // spheres' volume.
    let r_fill = r_disk - rb - 0.05 * d;
    // Cylinder: the settled fill (solid fraction ~0.55) with room to spare, at least
    // `height_d` D.
    let v_solid = p.n as f64
        * match (&template, &sq) {
            (Some(t), _) => t.volume,
            (None, Some(s)) => s.volume(),
            (None, None) => 4.0 / 3.0 * std::f64::consts::PI * rb * rb * rb,
        };
    let h_bed = v_solid / (0.55 * std::f64::consts::PI * r_disk * r_disk);
    let l_cyl = math::max(p.height_d * d, 1.3 * h_bed + 2.0 * d);
    let v_b = p.n as f64 * 4.0 / 3.0 * std::f64::consts::PI * rb * rb * rb;
    let h_fill = (v_b / 0.3 / (std::f64::consts::PI * r_fill * r_fill)).max(2.0 * rb + d);
    let z_top = 0.02 * d + h_fill;
    let half = r_disk + 6.0 * d;
    let z_floor = -4.0 * d;
    let np = p.n * members;
    let mut cap = Capacity::for_particles(np);
    cap.pairs = np.saturating_mul(24).max(64);
    cap.wall_contacts = np.saturating_mul(4).max(64);
    let mut cfg = WorldConfig::new(
        1.0, // set below from the critical steps
        V3::new(-half, -half, z_floor - d),
        V3::new(half, half, z_top + 2.0 * d),
        r_member,
        np,
    );
    cfg.capacity = cap;
    cfg.skin = 0.2 * d;
    cfg.contact = ContactModel {
        rolling: if p.rolling_friction > 0.0 {
            Rolling::ElasticPlastic
        } else {
            Rolling::None
        },
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: p.restitution,
        friction: p.friction,
        rolling_friction: p.rolling_friction,
        rolling_damping: 0.3,
        cohesion: 0.0,
    };
    // Pick dt: build once, read the critical steps of one particle.
    let dt = {
        let mut w = World::new(WorldConfig {
            timestep: tsubu_core::TimestepCheck {
                allow_unstable: true,
                ..cfg.timestep
            },
            ..cfg
        })
        .map_err(err)?;
        let m = w
            .add_material(Material::new(p.youngs_modulus, p.poisson_ratio, p.density))
            .map_err(err)?;
        w.add_material(Material::rigid()).map_err(err)?;
        if let Some(t) = &template {
            w.enable_clumps(std::slice::from_ref(t), 1).map_err(err)?;
            w.add_clump(tsubu_core::ClumpSpec::at(
                0,
                V3::new(0.0, 0.0, 0.5 * z_top),
                tsubu_core::rigid::Quat::IDENTITY,
                m,
            ))
            .map_err(err)?;
        } else if let Some(s) = sq {
            w.enable_superquadrics(&[s], 1, SqParams::default())
                .map_err(err)?;
            w.add_superquadric(SqSpec::at(
                0,
                V3::new(0.0, 0.0, 0.5 * z_top),
                tsubu_core::rigid::Quat::IDENTITY,
                m,
            ))
            .map_err(err)?;
        } else {
            w.add_particle(ParticleSpec::at(V3::new(0.0, 0.0, 0.5 * z_top), rb, m))
                .map_err(err)?;
        }
        let (ray, col) = w.critical_steps();
        0.8 * math::min(0.25 * ray, 0.05 * col)
    };
    cfg.dt = dt;
    let t_fill = math::sqrt(2.0 * z_top / g) + 30.0 * tau;
    let t_lift = (l_cyl + d) / lift_v;
    let mut w = World::new(cfg).map_err(err)?;
    let m = w
        .add_material(Material::new(p.youngs_modulus, p.poisson_ratio, p.density))
        .map_err(err)?;
    let steel = w.add_material(Material::rigid()).map_err(err)?;
    w.set_pair(
        m,
        steel,
        PairProps {
            friction: p.wall_friction,
            ..cfg.default_pair
        },
    )
    .map_err(err)?;
    w.add_wall(Wall {
        shape: WallShape::Disk {
            center: V3::ZERO,
            normal: V3::Z,
            radius: r_disk,
        },
        material: steel,
        motion: WallMotion::default(),
    })
    .map_err(err)?;
    w.add_wall(Wall {
        shape: WallShape::Cylinder {
            base: V3::ZERO,
            axis: V3::Z,
            radius: r_disk,
            length: l_cyl,
        },
        material: steel,
        motion: WallMotion {
            velocity: V3::new(0.0, 0.0, lift_v),
            start: t_fill,
            end: t_fill + t_lift,
        },
    })
    .map_err(err)?;
    w.add_wall(plane(V3::new(0.0, 0.0, z_floor), V3::Z, steel))
        .map_err(err)?;
    for (pt, nrm) in [
        (V3::new(-half, 0.0, 0.0), V3::X),
        (V3::new(half, 0.0, 0.0), -V3::X),
        (V3::new(0.0, -half, 0.0), V3::Y),
        (V3::new(0.0, half, 0.0), -V3::Y),
    ] {
        w.add_wall(plane(pt, nrm, steel)).map_err(err)?;
    }
    let region = Region::Cylinder {
        cx: 0.0,
        cy: 0.0,
        radius: r_fill + rb,
        z_lo: 0.02 * d,
        z_hi: z_top,
    };
    let vel = InitialVelocity {
        velocity: V3::ZERO,
        jitter: V3::new(0.05, 0.05, 0.05) * math::sqrt(g * d),
    };
    let mass = if bodies {
        if let Some(t) = &template {
            w.enable_clumps(std::slice::from_ref(t), p.n).map_err(err)?;
        } else if let Some(s) = sq {
            w.enable_superquadrics(&[s], p.n, SqParams::default())
                .map_err(err)?;
        }
        insert::fill_random_clumps(&mut w, region, &[(0, p.n)], m, vel, p.seed, 5000)
            .map_err(err)?;
        w.clump_masses()[0]
    } else {
        insert::fill_random(
            &mut w,
            region,
            p.n,
            &insert::SizeDistribution::mono(rb),
            m,
            vel,
            p.seed,
            5000,
        )
        .map_err(err)?;
        w.masses()[0]
    };
    let steps_to = |t: f64| (t / dt).ceil() as u64;
    let step_err = |w: &World, e: tsubu_core::Error| crate::Error::Step {
        scene: format!("repose {}", p.shape.label()),
        step: w.step_count() + 1,
        time: w.time(),
        source: Box::new(e),
    };
    let t_end_lift = t_fill + t_lift;
    while w.step_count() < steps_to(t_end_lift) {
        let r = w.step();
        r.map_err(|e| step_err(&w, e))?;
    }
    // Rest.
    let unit = p.n as f64 * mass * g * d;
    let chunk = steps_to(5.0 * tau).max(1);
    let rest_end = steps_to(t_end_lift + p.t_rest_max);
    let mut ke;
    loop {
        for _ in 0..chunk {
            let r = w.step();
            r.map_err(|e| step_err(&w, e))?;
        }
        ke = heap_kinetic(&w, r_disk + d, mass) / unit;
        if ke < 5e-5 || w.step_count() >= rest_end {
            break;
        }
    }
    let centres: Vec<V3> = if bodies {
        w.clump_positions().to_vec()
    } else {
        w.positions().to_vec()
    };
    let (height, angle, surface, rms, on) = measure(&centres, r_disk, d);
    Ok(Outcome {
        label: p.shape.label(),
        tag: p.shape.tag(),
        beta,
        n: p.n,
        on_disk: on,
        heap_height: height,
        angle_deg: angle,
        fit_points: surface.len() as u32,
        fit_rms: rms,
        surface,
        steps: w.step_count(),
        sim_time: w.time(),
        particles: w.len() as u32,
        wall_s: t_wall.elapsed().as_secs_f64(),
        final_ke: ke,
        not_converged: w.sq_not_converged(),
        seed: p.seed,
    })
}

/// The CSV table of a sweep.
pub fn csv(rows: &[Outcome], d: f64) -> String {
    let mut s = String::from(
        "shape,beta,n,on_disk,heap_height_m,heap_height_d,angle_deg,fit_points,fit_rms_m,steps,sim_time_s,particles,wall_s,final_ke_mgd,not_converged_pair,not_converged_wall,seed\n",
    );
    for o in rows {
        s += &format!(
            "{},{},{},{},{:.6e},{:.4},{:.3},{},{:.3e},{},{:.4},{},{:.2},{:.2e},{},{},{}\n",
            o.label.split(' ').next().unwrap_or(""),
            if o.beta.is_nan() {
                String::new()
            } else {
                format!("{:.2}", o.beta)
            },
            o.n,
            o.on_disk,
            o.heap_height,
            o.heap_height / d,
            o.angle_deg,
            o.fit_points,
            o.fit_rms,
            o.steps,
            o.sim_time,
            o.particles,
            o.wall_s,
            o.final_ke,
            o.not_converged.0,
            o.not_converged.1,
            o.seed
        );
    }
    s
}

/// The markdown table of a sweep (`d`: the member diameter, for the heights in D).
pub fn markdown(rows: &[Outcome], d: f64) -> String {
    let mut s = String::from(
        "| shape | n | on disk | heap height (D) | angle of repose (°) | fit points | fit RMS (D) | steps | wall time (s) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for o in rows {
        s += &format!(
            "| {} | {} | {} | {:.2} | {:.1} | {} | {:.2} | {} | {:.1} |\n",
            o.label,
            o.n,
            o.on_disk,
            o.heap_height / d,
            o.angle_deg,
            o.fit_points,
            o.fit_rms / d,
            o.steps,
            o.wall_s
        );
    }
    s
}
