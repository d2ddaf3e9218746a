//! Shared helpers for the integration tests: small worlds built directly through the core API.
#![allow(dead_code)]

use tsubu_core::*;

/// A world with one material `m` (index 0) and gravity off, for `n` particles of radius up to
/// `rmax`, in a cube of half-size `half` around the origin.
pub fn world(
    dt: f64,
    rmax: f64,
    half: f64,
    n: u32,
    model: ContactModel,
    pair: PairProps,
    m: Material,
) -> World {
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        rmax,
        n,
    );
    cfg.gravity = V3::ZERO;
    cfg.contact = model;
    cfg.default_pair = pair;
    let mut w = World::new(cfg).expect("world");
    w.add_material(m).expect("material");
    w
}

pub fn hertz_elastic() -> ContactModel {
    ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    }
}

pub fn pair(e: f64, mu: f64) -> PairProps {
    PairProps {
        restitution: e,
        friction: mu,
        ..PairProps::default()
    }
}

/// Relative error.
pub fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Plane walls on the faces of the cube `[-h, h]³` (normals pointing inwards) of material
/// `material`: the four sides and the floor, and the lid when `lid` is true.
pub fn add_box_walls(w: &mut World, h: f64, material: u32, lid: bool) {
    let faces = [
        (V3::new(-h, 0.0, 0.0), V3::X),
        (V3::new(h, 0.0, 0.0), -V3::X),
        (V3::new(0.0, -h, 0.0), V3::Y),
        (V3::new(0.0, h, 0.0), -V3::Y),
        (V3::new(0.0, 0.0, -h), V3::Z),
        (V3::new(0.0, 0.0, h), -V3::Z),
    ];
    let n = if lid { 6 } else { 5 };
    for &(point, normal) in &faces[..n] {
        w.add_wall(Wall {
            shape: WallShape::Plane { point, normal },
            material,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
}

/// What a head-on impact along x did (Chung & Ooi tests 1–3 and their superquadric limit).
pub struct Impact {
    pub delta_max: f64,
    pub force_max: f64,
    pub duration: f64,
    pub rebound: f64,
}

/// Step `w` through a head-on impact along x at speed `v` of spheres of radius `r`: particle 0
/// against the plane x = 0 (`wall`) or particle 0 against particle 1 (centres on the x axis).
/// Peak overlap and force on particle 0, contact duration (first to last step in contact),
/// rebound ratio of the particle with id `id0`.
pub fn measure_impact(w: &mut World, r: f64, v: f64, wall: bool, id0: u32) -> Impact {
    let overlap = |w: &World| -> f64 {
        if wall {
            r - w.positions()[0].x
        } else {
            let p = w.positions();
            2.0 * r - (p[1] - p[0]).norm()
        }
    };
    let mut dmax = 0.0f64;
    let mut fmax = 0.0f64;
    let mut t_in = None;
    let mut t_out = None;
    for _ in 0..20_000 {
        w.step().unwrap();
        let d = overlap(w);
        if d > 0.0 {
            if t_in.is_none() {
                t_in = Some(w.time());
            }
            dmax = dmax.max(d);
            fmax = fmax.max(w.forces()[0].x.abs());
        } else if t_in.is_some() && t_out.is_none() {
            t_out = Some(w.time());
            break;
        }
    }
    let duration = t_out.expect("contact ended") - t_in.expect("contact began");
    let i = w.index_of(id0).unwrap();
    let rebound = w.velocities()[i].x.abs() / v;
    Impact {
        delta_max: dmax,
        force_max: fmax,
        duration,
        rebound,
    }
}

/// `run()` twice (run to run) and, with rayon, on a pool of 1 and of 2 threads: the same
/// result every time (the determinism check of the test suite). Returns the result.
pub fn same_for_any_thread_count<T, F>(run: F) -> T
where
    T: PartialEq + std::fmt::Debug + Send,
    F: Fn() -> T + Sync + Send,
{
    let a = run();
    assert_eq!(a, run(), "run to run");
    #[cfg(feature = "rayon")]
    for t in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap();
        assert_eq!(pool.install(&run), a, "{t} threads");
    }
    a
}
