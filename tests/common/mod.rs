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

/// A burst: a ball of about 300 spheres flying apart, out of a small open domain (no walls;
/// `on_exit` says what happens at its faces), with particle capacity `capacity`.
pub fn burst(on_exit: ExitPolicy, capacity: u32) -> World {
    use tsubu_core::insert::{
        fill_random, FractionBasis, InitialVelocity, Region, SizeDistribution,
    };
    let half = 0.01;
    let mut cfg = WorldConfig::new(
        5e-6,
        V3::new(-half, -half, -half),
        V3::new(half, half, half),
        1.0e-3,
        capacity,
    );
    cfg.gravity = V3::ZERO;
    cfg.on_exit = on_exit;
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let dist = SizeDistribution {
        sizes: vec![(1.0e-3, 0.5), (0.7e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-0.8 * half, -0.8 * half, -0.8 * half),
            hi: V3::new(0.8 * half, 0.8 * half, 0.8 * half),
        },
        300,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(0.5, 0.5, 0.5),
        },
        3,
        1000,
    )
    .unwrap();
    for i in 0..w.len() {
        let x = w.positions()[i];
        w.set_velocity(i, w.velocities()[i] + x * 150.0, V3::ZERO)
            .unwrap();
    }
    w
}

/// A box with five walls and a tube lowered into the falling spheres (2 sizes by mass, two
/// materials, friction, `rolling`): `n` spheres asked for, particle capacity `capacity`.
pub fn falling_box(rolling: Rolling, n: u32, capacity: u32) -> World {
    falling_box_with(
        ContactModel {
            rolling,
            ..ContactModel::default()
        },
        n,
        capacity,
    )
}

/// [`falling_box`] with contact model `model`.
pub fn falling_box_with(model: ContactModel, n: u32, capacity: u32) -> World {
    use tsubu_core::insert::{
        fill_random, FractionBasis, InitialVelocity, Region, SizeDistribution,
    };
    let half = 0.02;
    let mut cfg = WorldConfig::new(
        1e-5,
        V3::new(-half, -half, -half),
        V3::new(half, half, 3.0 * half),
        1.5e-3,
        capacity,
    );
    cfg.contact = model;
    cfg.default_pair = PairProps {
        restitution: 0.6,
        friction: 0.5,
        rolling_friction: 0.1,
        rolling_damping: 0.3,
        cohesion: 0.0,
    };
    cfg.skin = 0.4e-3;
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let steel = w.add_material(Material::new(2e8, 0.3, 7800.0)).unwrap();
    w.set_pair(
        m,
        steel,
        PairProps {
            restitution: 0.5,
            friction: 0.3,
            ..cfg.default_pair
        },
    )
    .unwrap();
    for (p, nrm) in [
        (V3::new(-half, 0.0, 0.0), V3::X),
        (V3::new(half, 0.0, 0.0), -V3::X),
        (V3::new(0.0, -half, 0.0), V3::Y),
        (V3::new(0.0, half, 0.0), -V3::Y),
        (V3::new(0.0, 0.0, -half), V3::Z),
    ] {
        w.add_wall(Wall {
            shape: WallShape::Plane {
                point: p,
                normal: nrm,
            },
            material: steel,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
    w.add_wall(Wall {
        // A tube above the fill region, lowered into the falling particles.
        shape: WallShape::Cylinder {
            base: V3::new(0.0, 0.0, 2.55 * half),
            axis: V3::Z,
            radius: 0.9 * half,
            length: 0.4 * half,
        },
        material: steel,
        motion: WallMotion {
            velocity: V3::new(0.0, 0.0, -0.05),
            start: 0.0,
            end: 1.0,
        },
    })
    .unwrap();
    let dist = SizeDistribution {
        sizes: vec![(1.5e-3, 0.5), (1.0e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, 2.5 * half),
        },
        n,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::new(0.0, 0.0, -0.5),
            jitter: V3::new(0.2, 0.2, 0.2),
        },
        42,
        1000,
    )
    .unwrap();
    w
}
