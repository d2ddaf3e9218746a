//! Walls (planes, rectangles, disks, cylinders, prescribed motion): rest heights against Hertz
//! statics, edges, both sides of a cylinder shell, moving walls, wall reaction forces.
mod common;
use common::*;
use tsubu_core::*;

const G: f64 = 9.81;

fn gravity_world(dt: f64, r: f64, model: ContactModel, p: PairProps, m: Material) -> (World, u32) {
    let mut cfg = WorldConfig::new(dt, V3::new(-0.2, -0.2, -0.2), V3::new(0.2, 0.2, 0.2), r, 8);
    cfg.gravity = V3::new(0.0, 0.0, -G);
    cfg.contact = model;
    cfg.default_pair = p;
    let mut w = World::new(cfg).unwrap();
    w.add_material(m).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    (w, rigid)
}

/// Static Hertz overlap under weight m g on a rigid flat: m g = (4/3) E* √R δ^{3/2}.
fn hertz_static_overlap(m: &Material, r: f64, mass: f64) -> f64 {
    let e_star = m.youngs_modulus / (1.0 - m.poisson_ratio * m.poisson_ratio);
    (mass * G / ((4.0 / 3.0) * e_star * r.sqrt())).powf(2.0 / 3.0)
}

#[test]
fn sphere_rests_on_disk_and_rect_at_hertz_height_and_loads_them_with_its_weight() {
    let mat = Material::new(1e7, 0.3, 2500.0);
    let r = 5e-3;
    for shape in [
        WallShape::Disk {
            center: V3::ZERO,
            normal: V3::Z,
            radius: 0.05,
        },
        WallShape::Rect {
            center: V3::ZERO,
            normal: V3::Z,
            u: V3::X,
            half_u: 0.05,
            half_v: 0.02,
        },
        WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
    ] {
        let (mut w, rigid) = gravity_world(2e-6, r, ContactModel::default(), pair(0.3, 0.5), mat);
        w.add_wall(Wall {
            shape,
            material: rigid,
            motion: WallMotion::default(),
        })
        .unwrap();
        w.add_particle(ParticleSpec::at(V3::new(0.01, 0.005, r + 1e-4), r, 0))
            .unwrap();
        w.run(100_000).unwrap();
        let mass = w.masses()[0];
        let d = hertz_static_overlap(&mat, r, mass);
        let z = w.positions()[0].z;
        assert!(
            rel(r - z, d) < 0.01,
            "{shape:?}: overlap {} vs Hertz {d}",
            r - z
        );
        let f = w.wall_forces()[0];
        assert!(
            rel(-f.z, mass * G) < 1e-4,
            "wall reaction {f:?} vs weight {}",
            mass * G
        );
        assert!(w.velocities()[0].norm() < 1e-4);
    }
}

#[test]
fn sphere_beyond_a_rect_edge_falls_past_it_and_one_on_the_rim_is_deflected() {
    let mat = Material::new(1e7, 0.3, 2500.0);
    let r = 5e-3;
    let (mut w, rigid) = gravity_world(2e-6, r, ContactModel::default(), pair(0.3, 0.5), mat);
    w.add_wall(Wall {
        shape: WallShape::Rect {
            center: V3::ZERO,
            normal: V3::Z,
            u: V3::X,
            half_u: 0.02,
            half_v: 0.02,
        },
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    let miss = w
        .add_particle(ParticleSpec::at(
            V3::new(0.02 + r + 1e-4, 0.015, 0.01),
            r,
            0,
        ))
        .unwrap();
    let rim = w
        .add_particle(ParticleSpec::at(V3::new(0.02 + 0.5 * r, 0.0, 0.01), r, 0))
        .unwrap();
    w.run(40_000).unwrap();
    let a = w.positions()[w.index_of(miss).unwrap()];
    let b = w.positions()[w.index_of(rim).unwrap()];
    assert!(
        a.z < -0.02 && (a.x - (0.02 + r + 1e-4)).abs() < 1e-9,
        "missed sphere {a:?}"
    );
    // The rim pushes the second sphere outwards (+x) while it falls past the edge.
    assert!(b.z < 0.0 && b.x > 0.02 + 0.5 * r + 1e-4, "rim sphere {b:?}");
}

#[test]
fn cylinder_shell_reflects_from_inside_and_outside() {
    let mat = Material::new(1e8, 0.3, 2500.0);
    let r = 2e-3;
    let v = 0.5;
    let model = ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    for (x0, vx) in [(0.02 - r - 1e-4, v), (0.02 + r + 1e-4, -v)] {
        let mut cfg = WorldConfig::new(
            1e-6,
            V3::new(-0.1, -0.1, -0.1),
            V3::new(0.1, 0.1, 0.1),
            r,
            2,
        );
        cfg.gravity = V3::ZERO;
        cfg.contact = model;
        cfg.default_pair = pair(1.0, 0.0);
        let mut w = World::new(cfg).unwrap();
        w.add_material(mat).unwrap();
        let rigid = w.add_material(Material::rigid()).unwrap();
        w.add_wall(Wall {
            shape: WallShape::Cylinder {
                base: V3::new(0.0, 0.0, -0.05),
                axis: V3::Z,
                radius: 0.02,
                length: 0.1,
            },
            material: rigid,
            motion: WallMotion::default(),
        })
        .unwrap();
        w.add_particle(ParticleSpec {
            velocity: V3::new(vx, 0.0, 0.0),
            ..ParticleSpec::at(V3::new(x0, 0.0, 0.0), r, 0)
        })
        .unwrap();
        w.run(5_000).unwrap();
        let vel = w.velocities()[0];
        assert!(rel(vel.x, -vx) < 1e-5, "start {x0}: velocity after {vel:?}");
    }
}

#[test]
fn moving_plane_pushes_a_sphere_and_a_lifted_cylinder_moves_at_its_speed() {
    let mat = Material::new(1e7, 0.3, 2500.0);
    let r = 2e-3;
    let mut cfg = WorldConfig::new(
        2e-6,
        V3::new(-0.1, -0.1, -0.1),
        V3::new(0.1, 0.1, 0.1),
        r,
        2,
    );
    cfg.gravity = V3::ZERO;
    cfg.default_pair = pair(0.5, 0.3);
    let mut w = World::new(cfg).unwrap();
    w.add_material(mat).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    let vw = 0.2;
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::new(-0.01, 0.0, 0.0),
            normal: V3::X,
        },
        material: rigid,
        motion: WallMotion {
            velocity: V3::new(vw, 0.0, 0.0),
            start: 0.0,
            end: 0.2,
        },
    })
    .unwrap();
    w.add_wall(Wall {
        shape: WallShape::Cylinder {
            base: V3::new(0.0, 0.0, -0.09),
            axis: V3::Z,
            radius: 0.05,
            length: 0.01,
        },
        material: rigid,
        motion: WallMotion {
            velocity: V3::new(0.0, 0.0, 0.1),
            start: 0.01,
            end: f64::INFINITY,
        },
    })
    .unwrap();
    w.add_particle(ParticleSpec::at(V3::new(0.0, 0.0, 0.0), r, 0))
        .unwrap();
    w.run(50_000).unwrap(); // t = 0.1 s: the plane has moved 0.02 m, the sphere was hit at ~0.04 s
    let x = w.positions()[0].x;
    let v = w.velocities()[0].x;
    assert!(
        v >= vw * 0.99,
        "sphere must move at least with the wall: {v}"
    );
    assert!(
        x > -0.01 + vw * 0.1 + r * 0.9,
        "sphere ahead of the wall: {x}"
    );
    let off = w.wall_offset(1);
    assert!(
        rel(off.z, 0.1 * (w.time() - 0.01)) < 1e-9,
        "cylinder offset {off:?}"
    );
}
