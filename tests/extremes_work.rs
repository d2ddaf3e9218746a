//! Energy accounting with work done on the system: a piston (the top plane of a box, moving
//! down at 0.1 m/s), gravity and a constant external force on one particle.
//!
//! E = `World::energy().total()` (kinetic + gravity potential −Σ m g·x + Hertz normal elastic;
//! no tangential spring: tangential = None). The work done on the particles per step is
//! counted as
//!
//! * external: `Σ F_ext · Δx` (by id, across the list rebuilds that reorder storage);
//! * piston: `−½(F_w(t) + F_w(t + dt)) · Δoffset`, `F_w` being `World::wall_forces()` (the
//!   reaction of the particles on the wall, so the wall pushes with −F_w);
//! * gravity: part of E through the potential.
//!
//! Criteria: with e = 1, `|E(t) − E(0) − W(t)| ≤ 1e-3 (E(0) + |W|)` at every step (the
//! balance is closed: a sign or factor error in the accounting breaks it); with e = 0.3,
//! `E(t) ≤ E(0) + W(t) + 1e-3 (E(0) + |W|)` at every step and the dissipated energy is
//! positive; the state stays finite.
//!
//! Measured (R = 1 mm, E = 1e7, 4 spheres, dt = a quarter of the largest accepted step, 18 026
//! steps): e = 1: W = 2.15e-6 J against E(0) = 4.01e-6 J, balance within [−1.3e-4, 6.7e-5];
//! e = 0.3: E − E(0) − W at most 1.3e-13 (round-off), down to −1.19 (dissipated).
mod common;
use common::add_box_walls;
use tsubu_core::*;

const R: f64 = 1e-3;
const H: f64 = 4e-3;
const V_PISTON: f64 = 0.1;

fn build(dt: f64, e: f64) -> World {
    let pad = 2.0 * R;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-H - pad, -H - pad, -H - pad),
        V3::new(H + pad, H + pad, H + pad),
        R,
        8,
    );
    cfg.gravity = V3::new(0.0, 0.0, -9.81);
    cfg.contact = ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: e,
        friction: 0.0,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    add_box_walls(&mut w, H, rigid, false);
    // The piston: moves down by 2 R over the run, then stops.
    w.add_wall(Wall {
        shape: WallShape::Plane {
            point: V3::new(0.0, 0.0, H),
            normal: -V3::Z,
        },
        material: rigid,
        motion: WallMotion {
            velocity: V3::new(0.0, 0.0, -V_PISTON),
            start: 0.0,
            end: 2.0 * R / V_PISTON,
        },
    })
    .unwrap();
    let mut k = 0.0f64;
    for ix in [-1.0, 1.0] {
        for iy in [-1.0, 1.0] {
            k += 1.0;
            w.add_particle(ParticleSpec {
                position: V3::new(ix * 1.8e-3, iy * 1.8e-3, 0.5e-3 * ix * iy + 1e-3),
                velocity: V3::new(
                    0.3 * (0.37 * k).sin(),
                    0.3 * (1.13 * k).cos(),
                    0.4 * (0.71 * k + 0.4).sin(),
                ),
                omega: V3::ZERO,
                radius: R,
                material: m,
            })
            .unwrap();
        }
    }
    w
}

fn by_id(w: &World) -> Vec<V3> {
    let mut x = vec![V3::ZERO; w.len()];
    for i in 0..w.len() {
        x[w.ids()[i] as usize] = w.positions()[i];
    }
    x
}

/// Returns (largest E − E0 − W relative to E0 + |W|, smallest, final W, steps).
fn run(e: f64) -> (f64, f64, f64, u64) {
    let probe = build(1.0, e);
    let (ray, col) = probe.critical_steps();
    let dt = 0.25 * (0.25 * ray).min(0.05 * col);
    let mut w = build(dt, e);
    // A constant external force on particle id 2: half its weight, sideways and up.
    let i2 = w.index_of(2).unwrap();
    let f_ext = V3::new(0.5, 0.0, 0.5) * (9.81 * w.masses()[i2]);
    w.set_external(i2, f_ext, V3::ZERO).unwrap();
    let piston = w.walls().len() - 1;
    let e0 = w.energy().total();
    let mut work = 0.0;
    let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
    let x_init = by_id(&w);
    // Wall forces are those of the last evaluation; the first step evaluates them first (the
    // piston starts out of contact, so its force at t = 0 is zero).
    w.step().unwrap();
    let mut x = by_id(&w);
    let mut fw = w.wall_forces()[piston];
    let mut off = w.wall_offset(piston);
    work += f_ext.dot(x[2] - x_init[2]);
    work -= fw.dot(off);
    let steps = (4.0 * R / V_PISTON / dt) as u64;
    for _ in 1..steps {
        w.step().unwrap();
        let x1 = by_id(&w);
        let fw1 = w.wall_forces()[piston];
        let off1 = w.wall_offset(piston);
        work += f_ext.dot(x1[2] - x[2]);
        work -= 0.5 * (fw + fw1).dot(off1 - off);
        x = x1;
        fw = fw1;
        off = off1;
        let en = w.energy().total();
        assert!(en.is_finite());
        let r = (en - e0 - work) / (e0.abs() + work.abs());
        hi = hi.max(r);
        lo = lo.min(r);
    }
    for i in 0..w.len() {
        assert!(w.positions()[i].is_finite() && w.velocities()[i].is_finite());
    }
    println!(
        "e {e}: dt {dt:.3e}, {steps} steps, E0 {e0:.3e} J, work {work:.3e} J (piston offset \
         {:.2e} m), E - E0 - W in [{lo:.2e}, {hi:.2e}] of E0 + |W|",
        off.z
    );
    (hi, lo, work, steps)
}

#[test]
fn elastic_energy_balance_closes_with_piston_gravity_and_external_work() {
    let (hi, lo, work, _) = run(1.0);
    // Most of the work is the piston's (the external force does ~5e-8 J): leaving it out, or
    // a sign error, breaks the balance by ~0.3 of E0 + |W|.
    assert!(
        work > 0.0,
        "the piston and the external force must do work: {work}"
    );
    assert!(hi < 1e-3 && lo > -1e-3, "balance off by [{lo:e}, {hi:e}]");
}

#[test]
fn damped_energy_never_exceeds_initial_plus_work() {
    let (hi, lo, work, _) = run(0.3);
    assert!(work > 0.0);
    assert!(hi < 1e-3, "energy exceeded E0 + W by {hi:e} of E0 + |W|");
    assert!(lo < -1e-2, "no dissipation measured: {lo:e}");
}
