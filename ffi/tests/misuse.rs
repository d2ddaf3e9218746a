//! Misuse and bad input through the C ABI (called from Rust, exactly as C calls it): every NULL
//! pointer, wrong length, NaN or infinity, unknown enum value, misaligned or overlapping array
//! and stale id returns its error code and leaves the world as it was (no partial update).
//! Double free and use after free are documented as undefined behaviour and not exercised.
#![allow(clippy::missing_safety_doc)]

use core::ffi::{c_char, CStr};
use core::ptr::{null, null_mut};
use tsubu_ffi::*;

type Res = tsubu_result;
const OK: Res = tsubu_result::Ok;

fn v(x: f64, y: f64, z: f64) -> tsubu_vec3 {
    tsubu_vec3 { x, y, z }
}

fn config(n: u32) -> tsubu_world_config {
    let mut c = core::mem::MaybeUninit::uninit();
    let r = unsafe {
        tsubu_world_config_init(
            c.as_mut_ptr(),
            1e-5,
            v(0.0, 0.0, 0.0),
            v(0.1, 0.1, 0.1),
            1e-3,
            n,
        )
    };
    assert_eq!(r, OK);
    unsafe { c.assume_init() }
}

fn new_world(c: &tsubu_world_config) -> Result<*mut tsubu_world, Res> {
    let mut w = null_mut();
    match unsafe { tsubu_world_new(c, &mut w) } {
        OK => Ok(w),
        e => {
            assert!(w.is_null(), "out_world written on failure");
            Err(e)
        }
    }
}

fn glass() -> tsubu_material {
    tsubu_material {
        youngs_modulus: 5e6,
        poisson_ratio: 0.3,
        density: 2500.0,
        rigid: 0,
    }
}

/// A world with two materials (glass 0, rigid 1), a floor, and `n` resting particles (ids 0..n),
/// after a few steps (so that forces are non-trivial), capacity `n + 2`.
fn world(n: u32) -> *mut tsubu_world {
    let w = new_world(&config(n + 2)).unwrap();
    let rigid = tsubu_material {
        rigid: 1,
        ..glass()
    };
    let mut m = 0;
    unsafe {
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        assert_eq!(tsubu_world_add_material(w, &rigid, &mut m), OK);
        let floor = tsubu_wall_plane(v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), 1);
        assert_eq!(tsubu_world_add_wall(w, &floor, &mut m), OK);
        for k in 0..n {
            let p = tsubu_particle_at(v(0.01 + 0.003 * k as f64, 0.05, 0.0011), 1e-3, 0);
            let mut id = u32::MAX;
            assert_eq!(tsubu_world_add_particle(w, &p, &mut id), OK);
            assert_eq!(id, k);
        }
        assert_eq!(tsubu_world_step(w, 20), OK);
    }
    w
}

/// Everything observable that a failing call must not change.
#[derive(Debug, PartialEq)]
struct Snap {
    hash: u64,
    count: usize,
    materials: u32,
    walls: u32,
    steps: u64,
    poisoned: u32,
}

fn snap(w: *const tsubu_world) -> Snap {
    let mut s = Snap {
        hash: 0,
        count: 0,
        materials: 0,
        walls: 0,
        steps: 0,
        poisoned: 0,
    };
    unsafe {
        assert_eq!(tsubu_world_state_hash(w, &mut s.hash), OK);
        assert_eq!(tsubu_world_particle_count(w, &mut s.count), OK);
        assert_eq!(tsubu_world_material_count(w, &mut s.materials), OK);
        assert_eq!(tsubu_world_wall_count(w, &mut s.walls), OK);
        assert_eq!(tsubu_world_step_count(w, &mut s.steps), OK);
        assert_eq!(tsubu_world_is_poisoned(w, &mut s.poisoned), OK);
    }
    s
}

fn last_error(w: *const tsubu_world) -> String {
    let mut buf = [0 as c_char; 1024];
    assert_eq!(
        unsafe { tsubu_world_last_error(w, buf.as_mut_ptr(), buf.len()) },
        OK
    );
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_str()
        .unwrap()
        .to_string()
}

fn thread_error() -> String {
    let mut buf = [0 as c_char; 1024];
    assert_eq!(unsafe { tsubu_last_error(buf.as_mut_ptr(), buf.len()) }, OK);
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_str()
        .unwrap()
        .to_string()
}

/// Call `f`, expect `want`, and check that the world did not change.
fn refused(w: *mut tsubu_world, want: Res, what: &str, f: impl FnOnce() -> Res) {
    let before = snap(w);
    let got = f();
    assert_eq!(got, want, "{what}: {}", last_error(w));
    assert_eq!(snap(w), before, "{what} changed the world");
}

const BAD_FLOATS: [f64; 3] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];

// ---------------------------------------------------------------------------------------------

#[test]
fn free_null_is_a_no_op_and_results_have_messages() {
    unsafe { tsubu_world_free(null_mut()) };
    for c in all_results() {
        let m = unsafe { CStr::from_ptr(tsubu_result_message(c as u32)) };
        assert!(!m.to_bytes().is_empty());
        assert_ne!(m.to_str().unwrap(), "unknown result code");
    }
    let m = unsafe { CStr::from_ptr(tsubu_result_message(all_results().len() as u32)) };
    assert_eq!(m.to_str().unwrap(), "unknown result code");
}

#[test]
fn a_null_world_is_null_argument_everywhere() {
    const N: Res = tsubu_result::NullArgument;
    let wm: *mut tsubu_world = null_mut();
    let wc: *const tsubu_world = null();
    let mut u32_ = 0u32;
    let mut u64_ = 0u64;
    let mut f64_ = 0.0f64;
    let mut usz = 0usize;
    let mut e = tsubu_energy::default();
    let mut v3v = tsubu_vec3_view {
        ptr: null(),
        len: 0,
    };
    let mut fv = tsubu_f64_view {
        ptr: null(),
        len: 0,
    };
    let mut uv = tsubu_u32_view {
        ptr: null(),
        len: 0,
    };
    let mut st = tsubu_particle_state::default();
    let mut cfg = config(4);
    let mut buf = [0 as c_char; 64];
    let m = glass();
    let p = tsubu_particle_at(v(0.05, 0.05, 0.05), 1e-3, 0);
    let wall = tsubu_wall_plane(v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), 0);
    let pp = tsubu_pair_props_default();
    let z = v(0.0, 0.0, 0.0);
    let zs = [z];
    let ids = [0u32];
    let mut dst = [z];
    let mut dsf = [0.0f64];
    let mut dsu = [0u32];
    let results: Vec<(&str, Res)> = unsafe {
        vec![
            ("get_config", tsubu_world_get_config(wc, &mut cfg)),
            ("add_material", tsubu_world_add_material(wm, &m, &mut u32_)),
            ("set_pair", tsubu_world_set_pair(wm, 0, 0, &pp)),
            ("add_wall", tsubu_world_add_wall(wm, &wall, &mut u32_)),
            ("add_particle", tsubu_world_add_particle(wm, &p, &mut u32_)),
            (
                "add_particles",
                tsubu_world_add_particles(wm, &p, 1, &mut u32_),
            ),
            ("step", tsubu_world_step(wm, 1)),
            ("particle_count", tsubu_world_particle_count(wc, &mut usz)),
            ("material_count", tsubu_world_material_count(wc, &mut u32_)),
            ("wall_count", tsubu_world_wall_count(wc, &mut u32_)),
            ("step_count", tsubu_world_step_count(wc, &mut u64_)),
            ("time", tsubu_world_time(wc, &mut f64_)),
            ("state_hash", tsubu_world_state_hash(wc, &mut u64_)),
            ("energy", tsubu_world_energy(wc, &mut e)),
            ("removed_count", tsubu_world_removed_count(wc, &mut u64_)),
            ("is_poisoned", tsubu_world_is_poisoned(wc, &mut u32_)),
            (
                "contact_counts",
                tsubu_world_contact_counts(wc, &mut u64_, &mut u64_),
            ),
            (
                "critical_steps",
                tsubu_world_critical_steps(wc, &mut f64_, &mut f64_),
            ),
            ("positions", tsubu_world_positions(wc, &mut v3v)),
            ("velocities", tsubu_world_velocities(wc, &mut v3v)),
            (
                "angular_velocities",
                tsubu_world_angular_velocities(wc, &mut v3v),
            ),
            ("forces", tsubu_world_forces(wc, &mut v3v)),
            ("torques", tsubu_world_torques(wc, &mut v3v)),
            ("wall_forces", tsubu_world_wall_forces(wc, &mut v3v)),
            ("radii", tsubu_world_radii(wc, &mut fv)),
            ("masses", tsubu_world_masses(wc, &mut fv)),
            ("ids", tsubu_world_ids(wc, &mut uv)),
            (
                "particle_materials",
                tsubu_world_particle_materials(wc, &mut uv),
            ),
            (
                "copy_positions",
                tsubu_world_copy_positions(wc, dst.as_mut_ptr(), 1),
            ),
            (
                "copy_velocities",
                tsubu_world_copy_velocities(wc, dst.as_mut_ptr(), 1),
            ),
            (
                "copy_angular_velocities",
                tsubu_world_copy_angular_velocities(wc, dst.as_mut_ptr(), 1),
            ),
            (
                "copy_forces",
                tsubu_world_copy_forces(wc, dst.as_mut_ptr(), 1),
            ),
            (
                "copy_torques",
                tsubu_world_copy_torques(wc, dst.as_mut_ptr(), 1),
            ),
            (
                "copy_radii",
                tsubu_world_copy_radii(wc, dsf.as_mut_ptr(), 1),
            ),
            ("copy_ids", tsubu_world_copy_ids(wc, dsu.as_mut_ptr(), 1)),
            ("index_of", tsubu_world_index_of(wc, 0, &mut usz)),
            ("get_particle", tsubu_world_get_particle(wc, 0, &mut st)),
            (
                "get_particles_by_id",
                tsubu_world_get_particles_by_id(wc, ids.as_ptr(), 1, &mut st),
            ),
            (
                "set_external_loads",
                tsubu_world_set_external_loads(wm, zs.as_ptr(), null(), 1),
            ),
            (
                "set_external_loads_by_id",
                tsubu_world_set_external_loads_by_id(wm, ids.as_ptr(), zs.as_ptr(), null(), 1),
            ),
            (
                "set_external_load",
                tsubu_world_set_external_load(wm, 0, z, z),
            ),
            ("set_velocity", tsubu_world_set_velocity(wm, 0, z, z)),
            (
                "last_error",
                tsubu_world_last_error(wc, buf.as_mut_ptr(), buf.len()),
            ),
        ]
    };
    for (what, r) in results {
        assert_eq!(r, N, "{what} with a NULL world");
    }
    assert!(thread_error().contains("world is NULL"));
}

#[test]
fn null_inputs_and_outputs_are_null_argument_and_change_nothing() {
    const N: Res = tsubu_result::NullArgument;
    let w = world(3);
    let z = v(0.0, 0.0, 0.0);
    let zs = [z; 3];
    let ids = [0u32, 1, 2];
    let mut u32_ = 0u32;
    let m = glass();
    let p = tsubu_particle_at(v(0.05, 0.05, 0.05), 1e-3, 0);
    let wall = tsubu_wall_plane(v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), 1);
    unsafe {
        refused(w, N, "add_material(NULL)", || {
            tsubu_world_add_material(w, null(), &mut u32_)
        });
        refused(w, N, "add_material(out NULL)", || {
            tsubu_world_add_material(w, &m, null_mut())
        });
        refused(w, N, "set_pair(NULL)", || {
            tsubu_world_set_pair(w, 0, 0, null())
        });
        refused(w, N, "add_wall(NULL)", || {
            tsubu_world_add_wall(w, null(), &mut u32_)
        });
        refused(w, N, "add_wall(out NULL)", || {
            tsubu_world_add_wall(w, &wall, null_mut())
        });
        refused(w, N, "add_particle(NULL)", || {
            tsubu_world_add_particle(w, null(), &mut u32_)
        });
        refused(w, N, "add_particle(out NULL)", || {
            tsubu_world_add_particle(w, &p, null_mut())
        });
        refused(w, N, "add_particles(NULL, 1)", || {
            tsubu_world_add_particles(w, null(), 1, &mut u32_)
        });
        refused(w, N, "add_particles(out NULL)", || {
            tsubu_world_add_particles(w, &p, 1, null_mut())
        });
        refused(w, N, "set_external_loads(NULL)", || {
            tsubu_world_set_external_loads(w, null(), zs.as_ptr(), 3)
        });
        refused(w, N, "set_external_loads_by_id(ids NULL)", || {
            tsubu_world_set_external_loads_by_id(w, null(), zs.as_ptr(), null(), 3)
        });
        refused(w, N, "set_external_loads_by_id(forces NULL)", || {
            tsubu_world_set_external_loads_by_id(w, ids.as_ptr(), null(), null(), 3)
        });
        refused(w, N, "get_particles_by_id(ids NULL)", || {
            let mut st = [tsubu_particle_state::default(); 3];
            tsubu_world_get_particles_by_id(w, null(), 3, st.as_mut_ptr())
        });
        refused(w, N, "get_particles_by_id(out NULL)", || {
            tsubu_world_get_particles_by_id(w, ids.as_ptr(), 3, null_mut())
        });
        let out_nulls: Vec<(&str, Res)> = vec![
            ("get_config", tsubu_world_get_config(w, null_mut())),
            ("particle_count", tsubu_world_particle_count(w, null_mut())),
            ("material_count", tsubu_world_material_count(w, null_mut())),
            ("wall_count", tsubu_world_wall_count(w, null_mut())),
            ("step_count", tsubu_world_step_count(w, null_mut())),
            ("time", tsubu_world_time(w, null_mut())),
            ("state_hash", tsubu_world_state_hash(w, null_mut())),
            ("energy", tsubu_world_energy(w, null_mut())),
            ("removed_count", tsubu_world_removed_count(w, null_mut())),
            ("is_poisoned", tsubu_world_is_poisoned(w, null_mut())),
            (
                "contact_counts a",
                tsubu_world_contact_counts(w, null_mut(), &mut 0),
            ),
            (
                "contact_counts b",
                tsubu_world_contact_counts(w, &mut 0, null_mut()),
            ),
            (
                "critical_steps a",
                tsubu_world_critical_steps(w, null_mut(), &mut 0.0),
            ),
            (
                "critical_steps b",
                tsubu_world_critical_steps(w, &mut 0.0, null_mut()),
            ),
            ("positions", tsubu_world_positions(w, null_mut())),
            ("velocities", tsubu_world_velocities(w, null_mut())),
            (
                "angular_velocities",
                tsubu_world_angular_velocities(w, null_mut()),
            ),
            ("forces", tsubu_world_forces(w, null_mut())),
            ("torques", tsubu_world_torques(w, null_mut())),
            ("wall_forces", tsubu_world_wall_forces(w, null_mut())),
            ("radii", tsubu_world_radii(w, null_mut())),
            ("masses", tsubu_world_masses(w, null_mut())),
            ("ids", tsubu_world_ids(w, null_mut())),
            (
                "particle_materials",
                tsubu_world_particle_materials(w, null_mut()),
            ),
            (
                "copy_positions",
                tsubu_world_copy_positions(w, null_mut(), 3),
            ),
            (
                "copy_velocities",
                tsubu_world_copy_velocities(w, null_mut(), 3),
            ),
            (
                "copy_angular_velocities",
                tsubu_world_copy_angular_velocities(w, null_mut(), 3),
            ),
            ("copy_forces", tsubu_world_copy_forces(w, null_mut(), 3)),
            ("copy_torques", tsubu_world_copy_torques(w, null_mut(), 3)),
            ("copy_radii", tsubu_world_copy_radii(w, null_mut(), 3)),
            ("copy_ids", tsubu_world_copy_ids(w, null_mut(), 3)),
            ("index_of", tsubu_world_index_of(w, 0, null_mut())),
            ("get_particle", tsubu_world_get_particle(w, 0, null_mut())),
            ("last_error", tsubu_world_last_error(w, null_mut(), 10)),
            ("tsubu_last_error", tsubu_last_error(null_mut(), 10)),
            ("config_init", {
                tsubu_world_config_init(null_mut(), 1e-5, z, z, 1e-3, 1)
            }),
            (
                "world_new(config NULL)",
                tsubu_world_new(null(), &mut null_mut()),
            ),
            (
                "world_new(out NULL)",
                tsubu_world_new(&config(4), null_mut()),
            ),
        ];
        let before = snap(w);
        for (what, r) in out_nulls {
            assert_eq!(r, N, "{what} with a NULL out-pointer");
        }
        assert_eq!(snap(w), before);
        tsubu_world_free(w);
    }
}

#[test]
fn empty_arrays_may_be_null() {
    let w = new_world(&config(4)).unwrap();
    unsafe {
        let mut m = 0;
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        // An empty world: views are {NULL, 0}; zero-length arrays may be NULL.
        let mut view = tsubu_vec3_view {
            ptr: core::ptr::dangling::<tsubu_vec3>(),
            len: 9,
        };
        assert_eq!(tsubu_world_positions(w, &mut view), OK);
        assert!(view.ptr.is_null() && view.len == 0);
        assert_eq!(tsubu_world_set_external_loads(w, null(), null(), 0), OK);
        assert_eq!(
            tsubu_world_set_external_loads_by_id(w, null(), null(), null(), 0),
            OK
        );
        assert_eq!(tsubu_world_add_particles(w, null(), 0, null_mut()), OK);
        assert_eq!(tsubu_world_copy_positions(w, null_mut(), 0), OK);
        assert_eq!(
            tsubu_world_get_particles_by_id(w, null(), 0, null_mut()),
            OK
        );
        assert_eq!(tsubu_world_step(w, 0), OK);
        assert_eq!(tsubu_world_step(w, 3), OK);
        tsubu_world_free(w);
    }
}

#[test]
fn every_double_of_the_config_must_be_finite() {
    type Set = fn(&mut tsubu_world_config, f64);
    let fields: Vec<(&str, Set)> = vec![
        ("config.dt", |c, x| c.dt = x),
        ("config.gravity.x", |c, x| c.gravity.x = x),
        ("config.gravity.z", |c, x| c.gravity.z = x),
        ("config.domain_lo.y", |c, x| c.domain_lo.y = x),
        ("config.domain_hi.z", |c, x| c.domain_hi.z = x),
        ("config.skin", |c, x| c.skin = x),
        ("config.max_radius", |c, x| c.max_radius = x),
        ("config.contact.hooke_value", |c, x| {
            c.contact.hooke_value = x
        }),
        ("config.default_pair.restitution", |c, x| {
            c.default_pair.restitution = x
        }),
        ("config.default_pair.friction", |c, x| {
            c.default_pair.friction = x
        }),
        ("config.default_pair.rolling_friction", |c, x| {
            c.default_pair.rolling_friction = x
        }),
        ("config.default_pair.rolling_damping", |c, x| {
            c.default_pair.rolling_damping = x
        }),
        ("config.default_pair.cohesion", |c, x| {
            c.default_pair.cohesion = x
        }),
        ("config.timestep.rayleigh_fraction", |c, x| {
            c.timestep.rayleigh_fraction = x
        }),
        ("config.timestep.collision_fraction", |c, x| {
            c.timestep.collision_fraction = x
        }),
        ("config.timestep.characteristic_velocity", |c, x| {
            c.timestep.characteristic_velocity = x
        }),
    ];
    for (name, set) in fields {
        for bad in BAD_FLOATS {
            let mut c = config(4);
            set(&mut c, bad);
            assert_eq!(
                new_world(&c).err(),
                Some(tsubu_result::NonFinite),
                "{name} = {bad}"
            );
            let e = thread_error();
            assert!(e.contains(name), "{name}: {e}");
        }
    }
}

#[test]
fn enum_values_flags_and_ranges_of_the_config_are_checked() {
    type Set = fn(&mut tsubu_world_config);
    let cases: Vec<(&str, Res, Set)> = vec![
        ("config.on_exit", tsubu_result::InvalidArgument, |c| {
            c.on_exit = 2
        }),
        (
            "config.contact.normal",
            tsubu_result::InvalidArgument,
            |c| c.contact.normal = 9,
        ),
        (
            "config.contact.hooke_stiffness",
            tsubu_result::InvalidArgument,
            |c| c.contact.hooke_stiffness = 2,
        ),
        (
            "config.contact.damping",
            tsubu_result::InvalidArgument,
            |c| c.contact.damping = u32::MAX,
        ),
        (
            "config.contact.tangential",
            tsubu_result::InvalidArgument,
            |c| c.contact.tangential = 2,
        ),
        (
            "config.contact.rolling",
            tsubu_result::InvalidArgument,
            |c| c.contact.rolling = 3,
        ),
        (
            "config.contact.cohesion",
            tsubu_result::InvalidArgument,
            |c| c.contact.cohesion = 2,
        ),
        (
            "config.timestep.allow_unstable",
            tsubu_result::InvalidArgument,
            |c| c.timestep.allow_unstable = 2,
        ),
        ("time step dt", tsubu_result::InvalidArgument, |c| {
            c.dt = 0.0
        }),
        ("skin", tsubu_result::InvalidArgument, |c| c.skin = -1.0),
        ("domain extent", tsubu_result::InvalidArgument, |c| {
            c.domain_hi.x = -1.0
        }),
        ("particle capacity", tsubu_result::InvalidArgument, |c| {
            c.capacity.particles = 0
        }),
        ("material capacity", tsubu_result::InvalidArgument, |c| {
            c.capacity.materials = 1000
        }),
        ("restitution", tsubu_result::InvalidArgument, |c| {
            c.default_pair.restitution = 2.0
        }),
        ("grid cells", tsubu_result::Capacity, |c| {
            c.capacity.cells = 10
        }),
        ("cannot reserve memory", tsubu_result::Capacity, |c| {
            c.capacity.pairs = u32::MAX;
            c.capacity.particles = (u32::MAX - 1) / 2;
        }),
        (
            "Hooke normal stiffness",
            tsubu_result::InvalidArgument,
            |c| {
                c.contact.normal = tsubu_normal_model::Hooke as u32;
                c.contact.hooke_stiffness = tsubu_hooke_stiffness::Given as u32;
                c.contact.hooke_value = -5.0;
            },
        ),
        ("elastic-plastic rolling", tsubu_result::Unsupported, |c| {
            c.contact.rolling = tsubu_rolling::ElasticPlastic as u32;
            c.contact.tangential = tsubu_tangential::None as u32;
        }),
    ];
    // With `vm.overcommit_memory = 1` any reservation succeeds: the memory probe cannot fail.
    let overcommit_always =
        std::fs::read_to_string("/proc/sys/vm/overcommit_memory").is_ok_and(|s| s.trim() == "1");
    for (name, want, set) in cases {
        if overcommit_always && name == "cannot reserve memory" {
            continue;
        }
        let mut c = config(4);
        set(&mut c);
        assert_eq!(
            new_world(&c).err(),
            Some(want),
            "{name}: {}",
            thread_error()
        );
        let e = thread_error();
        assert!(e.contains(name), "{name}: {e}");
    }
    // The config round-trips through a world.
    let c = config(4);
    let w = new_world(&c).unwrap();
    let mut back = config(1);
    unsafe {
        assert_eq!(tsubu_world_get_config(w, &mut back), OK);
        tsubu_world_free(w);
    }
    assert_eq!(back, c);
}

#[test]
fn materials_pairs_and_walls_reject_bad_values_without_change() {
    let w = world(2);
    let mut idx = 0u32;
    unsafe {
        type SetM = fn(&mut tsubu_material, f64);
        let mats: Vec<(&str, SetM)> = vec![
            ("material.youngs_modulus", |m, x| m.youngs_modulus = x),
            ("material.poisson_ratio", |m, x| m.poisson_ratio = x),
            ("material.density", |m, x| m.density = x),
        ];
        for (name, set) in mats {
            for bad in BAD_FLOATS {
                for rigid in [0, 1] {
                    let mut m = glass();
                    m.rigid = rigid;
                    set(&mut m, bad);
                    refused(w, tsubu_result::NonFinite, name, || {
                        tsubu_world_add_material(w, &m, &mut idx)
                    });
                    assert!(last_error(w).contains(name));
                }
            }
        }
        let mut m = glass();
        m.rigid = 2;
        refused(w, tsubu_result::InvalidArgument, "rigid = 2", || {
            tsubu_world_add_material(w, &m, &mut idx)
        });
        let mut m = glass();
        m.poisson_ratio = 0.5;
        refused(w, tsubu_result::InvalidArgument, "nu = 0.5", || {
            tsubu_world_add_material(w, &m, &mut idx)
        });

        type SetP = fn(&mut tsubu_pair_props, f64);
        let pairs: Vec<(&str, SetP)> = vec![
            ("restitution", |p, x| p.restitution = x),
            ("friction", |p, x| p.friction = x),
            ("rolling_friction", |p, x| p.rolling_friction = x),
            ("rolling_damping", |p, x| p.rolling_damping = x),
            ("cohesion", |p, x| p.cohesion = x),
        ];
        for (name, set) in pairs {
            for bad in BAD_FLOATS {
                let mut p = tsubu_pair_props_default();
                set(&mut p, bad);
                refused(w, tsubu_result::NonFinite, name, || {
                    tsubu_world_set_pair(w, 0, 1, &p)
                });
            }
        }
        let p = tsubu_pair_props_default();
        refused(w, tsubu_result::UnknownMaterial, "set_pair(0, 5)", || {
            tsubu_world_set_pair(w, 0, 5, &p)
        });

        type SetW = fn(&mut tsubu_wall, f64);
        let walls: Vec<(&str, SetW)> = vec![
            ("wall.point.x", |w, x| w.point.x = x),
            ("wall.normal.y", |w, x| w.normal.y = x),
            ("wall.u.z", |w, x| w.u.z = x),
            ("wall.half_u", |w, x| w.half_u = x),
            ("wall.half_v", |w, x| w.half_v = x),
            ("wall.radius", |w, x| w.radius = x),
            ("wall.length", |w, x| w.length = x),
            ("wall.velocity.x", |w, x| w.velocity.x = x),
            ("wall.motion_start", |w, x| w.motion_start = x),
        ];
        let shapes = [
            tsubu_wall_plane(v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), 1),
            tsubu_wall_rect(
                v(0.05, 0.05, 0.0),
                v(0.0, 0.0, 1.0),
                v(1.0, 0.0, 0.0),
                0.01,
                0.01,
                1,
            ),
            tsubu_wall_disk(v(0.05, 0.05, 0.0), v(0.0, 0.0, 1.0), 0.01, 1),
            tsubu_wall_cylinder(v(0.05, 0.05, 0.0), v(0.0, 0.0, 1.0), 0.01, 0.02, 1),
        ];
        for shape in shapes {
            for (name, set) in &walls {
                for bad in BAD_FLOATS {
                    let mut wl = shape;
                    set(&mut wl, bad);
                    refused(w, tsubu_result::NonFinite, name, || {
                        tsubu_world_add_wall(w, &wl, &mut idx)
                    });
                    assert!(last_error(w).contains(name));
                }
            }
            for bad in [f64::NAN, f64::NEG_INFINITY] {
                let mut wl = shape;
                wl.motion_end = bad;
                refused(w, tsubu_result::NonFinite, "motion_end", || {
                    tsubu_world_add_wall(w, &wl, &mut idx)
                });
            }
            let mut wl = shape;
            wl.normal = v(0.0, 0.0, 0.0);
            refused(w, tsubu_result::InvalidArgument, "zero normal", || {
                tsubu_world_add_wall(w, &wl, &mut idx)
            });
            let mut wl = shape;
            wl.material = 9;
            refused(w, tsubu_result::UnknownMaterial, "wall material", || {
                tsubu_world_add_wall(w, &wl, &mut idx)
            });
        }
        let mut wl = shapes[0];
        wl.shape = 4;
        refused(w, tsubu_result::InvalidArgument, "wall.shape = 4", || {
            tsubu_world_add_wall(w, &wl, &mut idx)
        });
        // +INFINITY is a valid motion end (the default): accepted.
        let mut wl = shapes[1];
        wl.motion_end = f64::INFINITY;
        assert_eq!(tsubu_world_add_wall(w, &wl, &mut idx), OK);
        tsubu_world_free(w);
    }
}

#[test]
fn particles_reject_bad_values_and_batches_are_all_or_nothing() {
    let w = world(2);
    unsafe {
        type SetP = fn(&mut tsubu_particle, f64);
        let fields: Vec<(&str, SetP)> = vec![
            ("position", |p, x| p.position.y = x),
            ("velocity", |p, x| p.velocity.z = x),
            ("angular velocity", |p, x| p.omega.x = x),
            ("radius", |p, x| p.radius = x),
        ];
        let good = tsubu_particle_at(v(0.05, 0.05, 0.05), 1e-3, 0);
        for (name, set) in &fields {
            for bad in BAD_FLOATS {
                let mut p = good;
                set(&mut p, bad);
                let mut id = 77;
                refused(w, tsubu_result::NonFinite, name, || {
                    tsubu_world_add_particle(w, &p, &mut id)
                });
                assert_eq!(id, 77, "out_id written on failure");
                assert!(last_error(w).contains(name));
                // The same bad particle last in a batch: nothing of the batch is added.
                let batch = [good, p];
                let mut ids = [77u32; 2];
                refused(w, tsubu_result::NonFinite, name, || {
                    tsubu_world_add_particles(w, batch.as_ptr(), 2, ids.as_mut_ptr())
                });
                assert_eq!(ids, [77, 77]);
                assert!(last_error(w).contains("particles[1]"), "{}", last_error(w));
            }
        }
        let cases: Vec<(Res, &str, tsubu_particle)> = vec![
            (
                tsubu_result::InvalidArgument,
                "particle radius",
                tsubu_particle {
                    radius: -1e-3,
                    ..good
                },
            ),
            (
                tsubu_result::InvalidArgument,
                "max_radius",
                tsubu_particle {
                    radius: 2e-3,
                    ..good
                },
            ),
            (
                tsubu_result::UnknownMaterial,
                "unknown material",
                tsubu_particle {
                    material: 2,
                    ..good
                },
            ),
            (
                tsubu_result::Unsupported,
                "rigid",
                tsubu_particle {
                    material: 1,
                    ..good
                },
            ),
            (
                tsubu_result::OutOfDomain,
                "domain",
                tsubu_particle {
                    position: v(0.05, 0.05, 0.2),
                    ..good
                },
            ),
        ];
        for (want, what, p) in cases {
            let mut id = 0;
            refused(w, want, what, || tsubu_world_add_particle(w, &p, &mut id));
            assert!(last_error(w).contains(what), "{what}: {}", last_error(w));
            let batch = [good, good, p];
            let mut ids = [0u32; 3];
            refused(w, want, what, || {
                tsubu_world_add_particles(w, batch.as_ptr(), 3, ids.as_mut_ptr())
            });
            assert!(last_error(w).contains(what), "{what}: {}", last_error(w));
        }
        // Capacity: 2 particles + room for 2; a batch of 3 adds none.
        let batch = [good, good, good];
        let mut ids = [0u32; 3];
        refused(w, tsubu_result::Capacity, "batch over capacity", || {
            tsubu_world_add_particles(w, batch.as_ptr(), 3, ids.as_mut_ptr())
        });
        assert!(last_error(w).contains("capacity of particles"));
        // Overlapping particles and out_ids.
        let mut raw = [0u64; 32];
        let pp = raw.as_mut_ptr() as *mut tsubu_particle;
        pp.write(good);
        refused(w, tsubu_result::InvalidArgument, "out_ids overlaps", || {
            tsubu_world_add_particles(w, pp, 1, pp as *mut u32)
        });
        // A good batch of two gets consecutive fresh ids.
        assert_eq!(
            tsubu_world_add_particles(w, batch.as_ptr(), 2, ids.as_mut_ptr()),
            OK
        );
        assert_eq!(&ids[..2], &[2, 3]);
        tsubu_world_free(w);
    }
}

#[test]
fn external_loads_are_checked_whole_before_any_is_applied() {
    let w = world(4);
    unsafe {
        let f = [v(0.0, 0.0, 1e-4); 4];
        for k in 0..4 {
            for c in 0..3 {
                for bad in BAD_FLOATS {
                    let mut fb = f;
                    match c {
                        0 => fb[k].x = bad,
                        1 => fb[k].y = bad,
                        _ => fb[k].z = bad,
                    }
                    refused(w, tsubu_result::NonFinite, "forces", || {
                        tsubu_world_set_external_loads(w, fb.as_ptr(), null(), 4)
                    });
                    assert!(last_error(w).contains("external force"));
                    refused(w, tsubu_result::NonFinite, "torques", || {
                        tsubu_world_set_external_loads(w, f.as_ptr(), fb.as_ptr(), 4)
                    });
                    assert!(last_error(w).contains("external torque"));
                    let ids = [3u32, 2, 1, 0];
                    refused(w, tsubu_result::NonFinite, "by id", || {
                        tsubu_world_set_external_loads_by_id(
                            w,
                            ids.as_ptr(),
                            fb.as_ptr(),
                            null(),
                            4,
                        )
                    });
                    refused(w, tsubu_result::NonFinite, "one", || {
                        tsubu_world_set_external_load(w, 0, fb[k], v(0.0, 0.0, 0.0))
                    });
                    refused(w, tsubu_result::NonFinite, "one torque", || {
                        tsubu_world_set_external_load(w, 0, f[0], fb[k])
                    });
                    refused(w, tsubu_result::NonFinite, "velocity", || {
                        tsubu_world_set_velocity(w, 1, fb[k], v(0.0, 0.0, 0.0))
                    });
                    refused(w, tsubu_result::NonFinite, "angular velocity", || {
                        tsubu_world_set_velocity(w, 1, v(0.0, 0.0, 0.0), fb[k])
                    });
                }
            }
        }
        // Wrong lengths (storage order needs exactly the particle count).
        for len in [0usize, 3, 5] {
            let f5 = [v(0.0, 0.0, 0.0); 5];
            refused(w, tsubu_result::InvalidArgument, "wrong len", || {
                tsubu_world_set_external_loads(w, f5.as_ptr(), null(), len)
            });
            assert!(last_error(w).contains("len is"));
        }
        // Bad and stale ids.
        let ids = [0u32, 1, 99];
        refused(w, tsubu_result::BadId, "bad id in batch", || {
            tsubu_world_set_external_loads_by_id(w, ids.as_ptr(), f.as_ptr(), null(), 3)
        });
        assert!(last_error(w).contains("ids[2]: no particle with id 99"));
        refused(w, tsubu_result::BadId, "bad id", || {
            tsubu_world_set_external_load(w, 4, f[0], f[0])
        });
        refused(w, tsubu_result::BadId, "bad id velocity", || {
            tsubu_world_set_velocity(w, u32::MAX, f[0], f[0])
        });
        // A view passed back in is refused (it aliases the world's storage).
        let mut fv = tsubu_vec3_view {
            ptr: null(),
            len: 0,
        };
        assert_eq!(tsubu_world_forces(w, &mut fv), OK);
        refused(w, tsubu_result::InvalidArgument, "view passed back", || {
            tsubu_world_set_external_loads(w, fv.ptr, null(), fv.len)
        });
        assert!(last_error(w).contains("overlaps"));
        // Misaligned arrays.
        let raw = [0u8; 200];
        let mis = raw
            .as_ptr()
            .wrapping_add(if raw.as_ptr() as usize % 8 == 0 { 1 } else { 0 })
            as *const tsubu_vec3;
        refused(w, tsubu_result::InvalidArgument, "misaligned", || {
            tsubu_world_set_external_loads(w, mis, null(), 4)
        });
        assert!(last_error(w).contains("misaligned"));
        // And a good call does change the world, in the order of the ids given.
        let before = snap(w);
        let ids = [2u32];
        let one = [v(0.0, 0.0, 5e-4)];
        assert_eq!(
            tsubu_world_set_external_loads_by_id(w, ids.as_ptr(), one.as_ptr(), null(), 1),
            OK
        );
        assert_ne!(snap(w), before);
        let mut st = tsubu_particle_state::default();
        assert_eq!(tsubu_world_get_particle(w, 2, &mut st), OK);
        let mut st_other = tsubu_particle_state::default();
        assert_eq!(tsubu_world_get_particle(w, 1, &mut st_other), OK);
        let diff = st.force.z - st_other.force.z;
        assert!(
            (diff - 5e-4).abs() < 1e-9,
            "external load applied to id 2: {diff}"
        );
        tsubu_world_free(w);
    }
}

#[test]
fn copy_out_checks_lengths_overlap_and_ids() {
    let w = world(3);
    unsafe {
        let mut dst = [v(9.0, 9.0, 9.0); 4];
        refused(w, tsubu_result::InvalidArgument, "short dst", || {
            tsubu_world_copy_positions(w, dst.as_mut_ptr(), 2)
        });
        assert_eq!(dst[0], v(9.0, 9.0, 9.0), "written on failure");
        // A larger buffer is fine: exactly the particle count is written.
        assert_eq!(tsubu_world_copy_positions(w, dst.as_mut_ptr(), 4), OK);
        assert_eq!(dst[3], v(9.0, 9.0, 9.0));
        let mut view = tsubu_vec3_view {
            ptr: null(),
            len: 0,
        };
        assert_eq!(tsubu_world_positions(w, &mut view), OK);
        let seen = core::slice::from_raw_parts(view.ptr, view.len);
        assert_eq!(&dst[..3], seen);
        // Copying into the world's own view is refused before anything is written.
        refused(w, tsubu_result::InvalidArgument, "copy into a view", || {
            tsubu_world_copy_velocities(w, view.ptr as *mut tsubu_vec3, view.len)
        });
        refused(
            w,
            tsubu_result::InvalidArgument,
            "out-pointer into a view",
            || tsubu_world_state_hash(w, view.ptr as *mut u64),
        );
        refused(
            w,
            tsubu_result::InvalidArgument,
            "view out into a view",
            || tsubu_world_forces(w, view.ptr as *mut tsubu_vec3_view),
        );
        let mut ids = [0u32; 3];
        assert_eq!(tsubu_world_copy_ids(w, ids.as_mut_ptr(), 3), OK);
        let mut r = [0.0; 3];
        assert_eq!(tsubu_world_copy_radii(w, r.as_mut_ptr(), 3), OK);
        assert_eq!(r, [1e-3; 3]);
        // By id: all looked up before any is written.
        let want = [2u32, 0, 7];
        let mut st = [tsubu_particle_state::default(); 3];
        refused(w, tsubu_result::BadId, "stale id", || {
            tsubu_world_get_particles_by_id(w, want.as_ptr(), 3, st.as_mut_ptr())
        });
        assert_eq!(st[0], tsubu_particle_state::default());
        assert_eq!(
            tsubu_world_get_particles_by_id(w, want.as_ptr(), 2, st.as_mut_ptr()),
            OK
        );
        assert_eq!((st[0].id, st[1].id), (2, 0));
        let mut idx = 0usize;
        assert_eq!(tsubu_world_index_of(w, 2, &mut idx), OK);
        assert_eq!(ids[idx], 2);
        assert_eq!(tsubu_world_index_of(w, 3, &mut idx), tsubu_result::BadId);
        // Error buffers: too small is truncated, 0 is invalid.
        let mut tiny = [1 as c_char; 4];
        assert_eq!(tsubu_world_last_error(w, tiny.as_mut_ptr(), 4), OK);
        assert_eq!(tiny[3], 0);
        assert_eq!(
            tsubu_world_last_error(w, tiny.as_mut_ptr(), 0),
            tsubu_result::InvalidArgument
        );
        assert_eq!(
            tsubu_last_error(tiny.as_mut_ptr(), 0),
            tsubu_result::InvalidArgument
        );
        tsubu_world_free(w);
    }
}

#[test]
fn not_a_handle_is_refused() {
    // A zeroed, aligned buffer of the handle's size is not a live world (best effort: the
    // magic number does not match). Misaligned handle pointers are refused too.
    let mut raw = vec![0u64; core::mem::size_of::<tsubu_world>() / 8 + 2];
    let fake = raw.as_mut_ptr() as *mut tsubu_world;
    let mut n = 0usize;
    unsafe {
        assert_eq!(tsubu_world_step(fake, 1), tsubu_result::InvalidArgument);
        assert_eq!(
            tsubu_world_particle_count(fake, &mut n),
            tsubu_result::InvalidArgument
        );
        let mis = (raw.as_mut_ptr() as *mut u8).wrapping_add(1) as *mut tsubu_world;
        assert_eq!(tsubu_world_step(mis, 1), tsubu_result::InvalidArgument);
        tsubu_world_free(mis); // ignored
    }
    assert!(thread_error().contains("tsubu_world"));
}

#[test]
fn stale_ids_after_removal_and_poisoned_worlds() {
    let mut c = config(4);
    c.on_exit = tsubu_exit_policy::Remove as u32;
    let w = new_world(&c).unwrap();
    unsafe {
        let mut m = 0;
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        let mut p = tsubu_particle_at(v(0.05, 0.05, 0.001), 1e-3, 0);
        p.velocity = v(0.0, 0.0, -1.0);
        let mut gone = 0;
        assert_eq!(tsubu_world_add_particle(w, &p, &mut gone), OK);
        let stay = tsubu_particle_at(v(0.05, 0.05, 0.09), 1e-3, 0);
        let mut kept = 0;
        assert_eq!(tsubu_world_add_particle(w, &stay, &mut kept), OK);
        assert_eq!(tsubu_world_step(w, 500), OK);
        let mut st = tsubu_particle_state::default();
        assert_eq!(
            tsubu_world_get_particle(w, gone, &mut st),
            tsubu_result::BadId
        );
        assert_eq!(tsubu_world_get_particle(w, kept, &mut st), OK);
        let f = v(0.0, 0.0, 0.0);
        assert_eq!(
            tsubu_world_set_external_load(w, gone, f, f),
            tsubu_result::BadId
        );
        let mut removed = 0;
        assert_eq!(tsubu_world_removed_count(w, &mut removed), OK);
        assert_eq!(removed, 1);
        tsubu_world_free(w);
    }
    // Poisoned: state readable, steps refused, other setters still validated.
    let w = new_world(&config(4)).unwrap();
    unsafe {
        let mut m = 0;
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        let mut p = tsubu_particle_at(v(0.05, 0.05, 0.001), 1e-3, 0);
        p.velocity = v(0.0, 0.0, -1.0);
        let mut id = 0;
        assert_eq!(tsubu_world_add_particle(w, &p, &mut id), OK);
        assert_eq!(tsubu_world_step(w, 500), tsubu_result::OutOfDomain);
        assert!(last_error(w).contains(&format!("particle id {id}")));
        refused(w, tsubu_result::Poisoned, "poisoned step", || {
            tsubu_world_step(w, 1)
        });
        let mut st = tsubu_particle_state::default();
        assert_eq!(tsubu_world_get_particle(w, id, &mut st), OK);
        tsubu_world_free(w);
    }
}

#[test]
fn unstable_time_step_leaves_the_world_usable() {
    let mut c = config(4);
    c.dt = 1e-3;
    let w = new_world(&c).unwrap();
    unsafe {
        let mut m = 0;
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        let p = tsubu_particle_at(v(0.05, 0.05, 0.05), 1e-3, 0);
        let mut id = 0;
        assert_eq!(tsubu_world_add_particle(w, &p, &mut id), OK);
        refused(w, tsubu_result::UnstableTimestep, "dt", || {
            tsubu_world_step(w, 1)
        });
        let e = last_error(w);
        assert!(e.contains("Rayleigh") && e.contains("collision"), "{e}");
        tsubu_world_free(w);
    }
    // allow_unstable on purpose: steps.
    let mut c = config(4);
    c.dt = 1e-3;
    c.timestep.allow_unstable = 1;
    let w = new_world(&c).unwrap();
    unsafe {
        let mut m = 0;
        assert_eq!(tsubu_world_add_material(w, &glass(), &mut m), OK);
        let p = tsubu_particle_at(v(0.05, 0.05, 0.05), 1e-3, 0);
        let mut id = 0;
        assert_eq!(tsubu_world_add_particle(w, &p, &mut id), OK);
        assert_eq!(tsubu_world_step(w, 1), OK);
        tsubu_world_free(w);
    }
}

#[test]
fn read_only_calls_run_concurrently_on_one_world() {
    struct Shared(*const tsubu_world);
    unsafe impl Send for Shared {}
    unsafe impl Sync for Shared {}
    let w = world(6);
    let want = snap(w);
    let shared = Shared(w);
    std::thread::scope(|s| {
        for t in 0..4 {
            let shared = &shared;
            let want = &want;
            s.spawn(move || {
                for k in 0..200u32 {
                    let w = shared.0;
                    assert_eq!(&snap(w), want);
                    let mut st = tsubu_particle_state::default();
                    // Errors recorded concurrently (under the world's lock).
                    let r = unsafe { tsubu_world_get_particle(w, 1000 + k + t, &mut st) };
                    assert_eq!(r, tsubu_result::BadId);
                    let r = unsafe { tsubu_world_get_particle(w, k % 6, &mut st) };
                    assert_eq!(r, OK);
                    assert_eq!(st.id, k % 6);
                    assert!(thread_error().contains(&format!("id {}", 1000 + k + t)));
                }
            });
        }
    });
    unsafe { tsubu_world_free(w) };
}
