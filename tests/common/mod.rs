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
