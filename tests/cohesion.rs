//! Simplified JKR cohesion (contact.rs `Cohesion::Sjkr`): the attractive force is k_c times the
//! area of the overlap circle, for a pair (a² = r_i² − x², x = (d² + r_i² − r_j²)/(2d)) and a
//! wall (a² = 2rδ − δ²), on top of the Hertz repulsion; none without overlap.
mod common;
use common::*;
use tsubu_core::*;

const KC: f64 = 2e5; // J/m³

fn world_with(r: f64) -> World {
    let mut cfg = WorldConfig::new(
        1e-7,
        V3::new(-0.05, -0.05, -0.05),
        V3::new(0.05, 0.05, 0.05),
        r,
        4,
    );
    cfg.gravity = V3::ZERO;
    cfg.contact = ContactModel {
        tangential: Tangential::None,
        cohesion: Cohesion::Sjkr,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: 1.0,
        friction: 0.0,
        cohesion: KC,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
    w
}

fn hertz(e_star: f64, r_star: f64, delta: f64) -> f64 {
    (4.0 / 3.0) * e_star * r_star.sqrt() * delta.powf(1.5)
}

#[test]
fn pair_cohesion_is_kc_times_the_overlap_circle() {
    let (ri, rj) = (1e-3, 0.6e-3);
    let mut w = world_with(ri);
    let d0 = ri + rj - 2e-5;
    w.add_particle(ParticleSpec::at(V3::ZERO, ri, 0)).unwrap();
    w.add_particle(ParticleSpec::at(V3::new(d0, 0.0, 0.0), rj, 0))
        .unwrap();
    // Forces are evaluated at the positions after the step: take the geometry from there.
    w.step().unwrap();
    let p = w.positions();
    let d = (p[1] - p[0]).norm();
    let delta = ri + rj - d;
    let x = (d * d + ri * ri - rj * rj) / (2.0 * d);
    let area = core::f64::consts::PI * (ri * ri - x * x);
    let e_star = 1e7 / (2.0 * (1.0 - 0.09));
    let repulsion = hertz(e_star, ri * rj / (ri + rj), delta);
    let expect = repulsion - KC * area; // along -x on particle 0 (its partner is at +x)
    let f0 = w.forces()[w.index_of(0).unwrap()];
    assert!(
        rel(-f0.x, expect) < 1e-6,
        "force {} vs {expect} (cohesion {})",
        -f0.x,
        KC * area
    );
    assert!(
        KC * area > 0.05 * repulsion,
        "cohesion must matter in this test"
    );
}

#[test]
fn wall_cohesion_is_kc_times_the_cap_area_and_absent_without_overlap() {
    let r = 1e-3;
    let mut w = world_with(r);
    let rigid = w.add_material(Material::rigid()).unwrap();
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    w.add_particle(ParticleSpec::at(V3::new(0.0, 0.0, r - 2e-5), r, 0))
        .unwrap();
    w.add_particle(ParticleSpec::at(V3::new(0.01, 0.0, r + 1e-9), r, 0))
        .unwrap();
    w.step().unwrap();
    let i = w.index_of(0).unwrap();
    let delta = r - w.positions()[i].z;
    let area = core::f64::consts::PI * (2.0 * r * delta - delta * delta);
    let e_star = 1e7 / (1.0 - 0.09);
    let expect = hertz(e_star, r, delta) - KC * area;
    assert!(
        rel(w.forces()[i].z, expect) < 1e-6,
        "force {} vs {expect}",
        w.forces()[i].z
    );
    assert_eq!(
        w.forces()[w.index_of(1).unwrap()],
        V3::ZERO,
        "no cohesion without overlap"
    );
}
