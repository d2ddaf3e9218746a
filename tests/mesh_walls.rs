//! Triangle-mesh walls in a World: a triangulated floor must act exactly like the plane it
//! triangulates (bounce, rest, sliding across triangle edges with tangential history), corners
//! give one contact per face, moving meshes carry their load, checkpoints keep meshes.
mod common;
use common::*;
use tsubu_core::mesh::TriMesh;
use tsubu_core::rng::Rng;
use tsubu_core::*;

const G: f64 = 9.81;

fn gravity_world(dt: f64, r: f64, p: PairProps, n: u32) -> (World, u32) {
    let mut cfg = WorldConfig::new(dt, V3::new(-0.2, -0.2, -0.2), V3::new(0.2, 0.2, 0.2), r, n);
    cfg.gravity = V3::new(0.0, 0.0, -G);
    cfg.default_pair = p;
    // Fine meshes: a sphere on 1 mm triangles has ~250 of them within reach.
    cfg.capacity.wall_contacts = 1024;
    let mut w = World::new(cfg).unwrap();
    w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    (w, rigid)
}

/// The square [-h, h]² at height z, as an irregular triangulation (interior vertices jittered
/// in the plane, alternating diagonals), normals up.
fn floor_mesh(h: f64, z: f64, n: u32, seed: u64) -> TriMesh {
    let mut rng = Rng::new(seed);
    let s = 2.0 * h / n as f64;
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (mut x, mut y) = (-h + i as f64 * s, -h + j as f64 * s);
            if i > 0 && i < n && j > 0 && j < n {
                x += 0.3 * s * (rng.uniform() - 0.5);
                y += 0.3 * s * (rng.uniform() - 0.5);
            }
            v.push(V3::new(x, y, z));
        }
    }
    let id = |i: u32, j: u32| i + (n + 1) * j;
    let mut t = Vec::new();
    for j in 0..n {
        for i in 0..n {
            if (i + j) % 2 == 0 {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                t.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                t.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    TriMesh::new(&v, &t, h / 10.0, 1 << 20).unwrap()
}

fn plane_world(r: f64, p: PairProps) -> World {
    let (mut w, rigid) = gravity_world(2e-6, r, p, 4);
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::ZERO,
            normal: V3::Z,
        },
        material: rigid,
        motion: WallMotion::default(),
    })
    .unwrap();
    w
}

fn mesh_world(r: f64, p: PairProps, tri_per_side: u32) -> World {
    let (mut w, rigid) = gravity_world(2e-6, r, p, 4);
    w.add_mesh(
        floor_mesh(0.1, 0.0, tri_per_side, 3),
        rigid,
        WallMotion::default(),
    )
    .unwrap();
    w
}

#[test]
fn a_triangulated_floor_bounces_and_loads_like_the_plane() {
    let r = 5e-3;
    let p = pair(0.5, 0.3);
    let start = ParticleSpec {
        velocity: V3::new(0.0, 0.0, -0.5),
        ..ParticleSpec::at(V3::new(0.0123, -0.0071, r + 1e-4), r, 0)
    };
    let mut a = plane_world(r, p);
    // 1 mm triangles: much smaller than the sphere, so it touches many at once.
    let mut b = mesh_world(r, p, 200);
    a.add_particle(start).unwrap();
    b.add_particle(start).unwrap();
    let mut max_dz = 0.0f64;
    for _ in 0..50 {
        a.run(1000).unwrap();
        b.run(1000).unwrap();
        let (za, zb) = (a.positions()[0].z, b.positions()[0].z);
        max_dz = max_dz.max((za - zb).abs());
        assert_eq!(b.mesh_contact_count(), a.wall_contact_count());
    }
    assert!(max_dz < 1e-12, "height differs by {max_dz:e} m");
    // At rest: the mesh carries the weight.
    b.run(50_000).unwrap();
    let f = b.mesh_forces()[0];
    let weight = b.masses()[0] * G;
    assert!(
        rel(-f.z, weight) < 1e-4,
        "mesh reaction {f:?} vs weight {weight}"
    );
    assert!(b.velocities()[0].norm() < 1e-4);
}

#[test]
fn sliding_across_triangle_edges_keeps_the_tangential_history() {
    // A sphere launched sideways with spin slides over ~40 triangle edges until it rolls: the
    // trajectory must match the plane's (which has no edges), so history moves with the contact.
    let r = 5e-3;
    let p = pair(0.5, 0.3);
    let start = ParticleSpec {
        velocity: V3::new(0.4, 0.25, 0.0),
        omega: V3::new(30.0, 0.0, 0.0),
        ..ParticleSpec::at(V3::new(-0.05, -0.05, r - 2.0e-6), r, 0)
    };
    let mut a = plane_world(r, p);
    let mut b = mesh_world(r, p, 40); // 5 mm triangles
    a.add_particle(start).unwrap();
    b.add_particle(start).unwrap();
    a.run(60_000).unwrap();
    b.run(60_000).unwrap();
    let (xa, xb) = (a.positions()[0], b.positions()[0]);
    let (va, vb) = (a.velocities()[0], b.velocities()[0]);
    let (wa, wb) = (a.omegas()[0], b.omegas()[0]);
    assert!(xa.x > -0.05 + 0.02, "it moved: {xa:?}");
    assert!((xa - xb).norm() < 1e-9, "position {xa:?} vs {xb:?}");
    assert!((va - vb).norm() < 1e-7, "velocity {va:?} vs {vb:?}");
    assert!((wa - wb).norm() < 1e-4, "spin {wa:?} vs {wb:?}");
}

#[test]
fn a_sphere_in_a_mesh_box_corner_rests_on_three_faces() {
    // A cube [0, 0.05]³ as 12 inward-facing triangles; gravity along (-1, -1, -1).
    let r = 5e-3;
    let (mut w, rigid) = gravity_world(2e-6, r, pair(0.3, 0.0), 4);
    let l = 0.05;
    let mut v = Vec::new();
    for k in 0..2 {
        for j in 0..2 {
            for i in 0..2 {
                v.push(V3::new(i as f64 * l, j as f64 * l, k as f64 * l));
            }
        }
    }
    let q = |a: u32, b: u32, c: u32, d: u32| [[a, b, c], [a, c, d]];
    let mut t = Vec::new();
    for f in [
        q(0, 1, 3, 2),
        q(4, 6, 7, 5),
        q(0, 4, 5, 1),
        q(2, 3, 7, 6),
        q(0, 2, 6, 4),
        q(1, 5, 7, 3),
    ] {
        t.extend_from_slice(&f);
    }
    w.add_mesh(
        TriMesh::new(&v, &t, 0.01, 1000).unwrap(),
        rigid,
        WallMotion::default(),
    )
    .unwrap();
    let g = V3::new(-1.0, -1.0, -1.0) * (G / 3f64.sqrt());
    w.add_particle(ParticleSpec::at(V3::new(0.02, 0.03, 0.025), r, 0))
        .unwrap();
    let m = w.masses()[0];
    let idx = w.index_of(w.ids()[0]).unwrap();
    w.set_external(idx, g * m - w.config().gravity * m, V3::ZERO)
        .unwrap();
    w.run(200_000).unwrap();
    assert_eq!(w.mesh_contact_count(), 3);
    let x = w.positions()[0];
    for c in [x.x, x.y, x.z] {
        assert!(c > r * 0.99 && c < r, "centre {x:?}");
    }
    // The three faces together carry the (tilted) weight.
    let f = w.mesh_forces()[0];
    assert!((f - g * m).norm() < 1e-4 * m * G, "{f:?} vs {:?}", g * m);
}

#[test]
fn a_rising_mesh_plate_lifts_a_sphere_and_bad_input_is_refused() {
    let r = 5e-3;
    let (mut w, rigid) = gravity_world(2e-6, r, pair(0.3, 0.3), 4);
    let lift = WallMotion {
        velocity: V3::new(0.0, 0.0, 0.05),
        start: 0.02,
        end: 0.12,
    };
    w.add_mesh(floor_mesh(0.05, -0.05, 10, 9), rigid, lift)
        .unwrap();
    w.add_particle(ParticleSpec::at(V3::new(0.001, 0.002, -0.05 + r), r, 0))
        .unwrap();
    w.run(75_000).unwrap(); // t = 0.15 s: lifted by 5 mm, then at rest again
    let z = w.positions()[0].z;
    assert!((z - (-0.05 + 0.005 + r)).abs() < 1e-5, "z = {z}");
    assert!(rel(-w.mesh_forces()[0].z, w.masses()[0] * G) < 1e-3);
    // Unknown material and bad motion are errors, never panics.
    let mesh = floor_mesh(0.05, 0.0, 2, 1);
    assert!(w.add_mesh(mesh.clone(), 9, WallMotion::default()).is_err());
    let bad = WallMotion {
        velocity: V3::new(f64::NAN, 0.0, 0.0),
        ..WallMotion::default()
    };
    assert!(w.add_mesh(mesh, rigid, bad).is_err());
}

#[test]
fn meshes_survive_a_checkpoint_and_are_part_of_the_state_hash() {
    let r = 5e-3;
    let mut w = mesh_world(r, pair(0.5, 0.3), 20);
    for k in 0..3 {
        w.add_particle(ParticleSpec::at(
            V3::new(-0.02 + 0.02 * k as f64, 0.0, r + 1e-3 * k as f64),
            r,
            0,
        ))
        .unwrap();
    }
    w.run(5_000).unwrap();
    let text = tsubu::checkpoint::to_string(&w).unwrap();
    let mut back = tsubu::checkpoint::from_str(&text).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
    w.run(5_000).unwrap();
    back.run(5_000).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
    // The same world without the mesh hashes differently.
    let mut plain = plane_world(r, pair(0.5, 0.3));
    plain
        .add_particle(ParticleSpec::at(V3::ZERO, r, 0))
        .unwrap();
    assert_ne!(plain.state_hash(), w.state_hash());
}

/// A checkpoint written between an addition and the next step (the lists not rebuilt yet)
/// restores: a mesh added after particles, and a particle added after the mesh, each have a
/// row in the mesh list (regression: both were refused as "checkpoint mesh list").
#[test]
fn a_checkpoint_right_after_an_addition_restores() {
    let r = 5e-3;
    let (mut w, rigid) = gravity_world(2e-6, r, pair(0.5, 0.3), 4);
    w.add_particle(ParticleSpec::at(V3::new(0.0, 0.0, r + 1e-3), r, 0))
        .unwrap();
    w.add_mesh(floor_mesh(0.1, 0.0, 8, 3), rigid, WallMotion::default())
        .unwrap();
    let restore = |w: &World| {
        let text = tsubu::checkpoint::to_string(w).unwrap();
        let back = tsubu::checkpoint::from_str(&text).expect("restores");
        assert_eq!(back.state_hash(), w.state_hash());
        back
    };
    let mut back = restore(&w);
    w.run(200).unwrap();
    back.run(200).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
    w.add_particle(ParticleSpec::at(V3::new(0.03, 0.0, r + 2e-3), r, 0))
        .unwrap();
    let mut back = restore(&w);
    w.run(200).unwrap();
    back.run(200).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
}

/// A scene whose floor is `floor.stl` in `dir`.
fn mesh_scene(dir: &std::path::Path, file: &str) -> String {
    let _ = dir;
    format!(
        r#"
[simulation]
dt = 2e-6
steps = 20000
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [-0.05, -0.05, -0.01]
hi = [0.05, 0.05, 0.05]
[materials.beads]
youngs_modulus = 1e7
poisson_ratio = 0.3
density = 2500.0
[materials.steel]
rigid = true
[[mesh]]
name = "floor"
file = "{file}"
scale = 0.001
material = "steel"
[[insert]]
type = "lattice"
region = {{ box = {{ lo = [-0.02, -0.02, 0.0052], hi = [0.02, 0.02, 0.018] }} }}
spacing = 0.012
sizes = [{{ radius = 0.005, fraction = 1.0 }}]
material = "beads"
"#
    )
}

#[test]
fn scene_meshes_load_from_stl_and_missing_or_broken_files_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("tsubu-mesh-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // An STL floor in mm, 100 × 100 mm at z = 0.
    let m = floor_mesh(50.0, 0.0, 8, 5);
    let tris: Vec<[u32; 3]> = m.triangles().to_vec();
    std::fs::write(
        dir.join("floor.stl"),
        tsubu::stl::to_ascii("floor", m.vertices(), &tris),
    )
    .unwrap();
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, mesh_scene(&dir, "floor.stl")).unwrap();
    let scene = tsubu::scene::Scene::load(&scene_path).unwrap();
    assert_eq!(scene.meshes.len(), 1);
    let mut w = scene.build().unwrap();
    assert_eq!(w.meshes().len(), 1);
    assert_eq!(w.meshes()[0].mesh.triangles().len(), 128);
    w.run(100_000).unwrap();
    assert!(w.len() >= 4, "{} spheres", w.len());
    // Every sphere rests on the mesh floor.
    assert_eq!(w.mesh_contact_count(), w.len() as u64);
    for x in w.positions() {
        assert!(x.z > 0.0049 && x.z < 0.005, "{x:?}");
    }
    // A missing file: the error names the scene file, the line of `file`, the key and the path.
    std::fs::write(&scene_path, mesh_scene(&dir, "missing.stl")).unwrap();
    let e = tsubu::scene::Scene::load(&scene_path)
        .unwrap()
        .build()
        .unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("scene.toml"), "{msg}");
    let file_line = mesh_scene(&dir, "missing.stl")
        .lines()
        .position(|l| l.starts_with("file = "))
        .unwrap()
        + 1;
    assert_eq!(e.line, Some(file_line as u32), "{msg}");
    assert!(msg.contains(&format!("line {file_line}")), "{msg}");
    assert!(msg.contains("mesh[0].file"), "{msg}");
    assert!(
        msg.contains("missing.stl") && msg.contains("cannot be read"),
        "{msg}"
    );
    // A broken file: the STL line and what was expected.
    std::fs::write(
        dir.join("broken.stl"),
        "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 zero\n",
    )
    .unwrap();
    std::fs::write(&scene_path, mesh_scene(&dir, "broken.stl")).unwrap();
    let msg = tsubu::scene::Scene::load(&scene_path)
        .unwrap()
        .build()
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("broken.stl`, line 4") && msg.contains("`zero` is not a number"),
        "{msg}"
    );
    // A degenerate triangle: named by index.
    std::fs::write(
        dir.join("flat.stl"),
        "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 2 0 0\nendloop\nendfacet\nendsolid x\n",
    )
    .unwrap();
    std::fs::write(&scene_path, mesh_scene(&dir, "flat.stl")).unwrap();
    let msg = tsubu::scene::Scene::load(&scene_path)
        .unwrap()
        .build()
        .unwrap_err()
        .to_string();
    assert!(msg.contains("degenerate mesh triangle"), "{msg}");
    // An empty file name is refused when parsing.
    let msg = tsubu::scene::Scene::from_str_named(&mesh_scene(&dir, " "), "x")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("mesh[0].file") && msg.contains("must name an STL file"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
