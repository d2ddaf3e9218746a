//! Long run: 10^6 steps of a few elastic (e = 1), frictionless spheres in a closed box of rigid
//! planes, gravity off. Criteria: the state stays finite, the particles stay in the box, and
//! the total energy (kinetic + elastic; the fixed walls do no work) stays within 1e-4 of its
//! initial value at every sample (every 100 steps) over the whole run.
//!
//! dt is a tenth of the largest step the time-step check accepts (as in tests/energy.rs, whose
//! measurements give a per-collision error of 6e-5 at the largest step and 2e-7 at a tenth).
mod common;
use common::add_box_walls;
use tsubu_core::*;

const R: f64 = 1e-3;
const H: f64 = 4e-3;
const STEPS: u64 = 1_000_000;

fn build(dt: f64, gravity: V3) -> World {
    let pad = 2.0 * R;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-H - pad, -H - pad, -H - pad),
        V3::new(H + pad, H + pad, H + pad),
        R,
        8,
    );
    cfg.gravity = gravity;
    cfg.contact = ContactModel {
        tangential: Tangential::None,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: 1.0,
        friction: 0.0,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    add_box_walls(&mut w, H, rigid, true);
    // Six spheres on a 2 × 3 lattice with incommensurate velocities (~1 m/s).
    let mut k = 0.0f64;
    for ix in [-1.0, 1.0] {
        for iy in [-1.0, 0.0, 1.0] {
            k += 1.0;
            w.add_particle(ParticleSpec {
                position: V3::new(ix * 1.6e-3, iy * 2.2e-3, 0.3e-3 * iy),
                velocity: V3::new(
                    0.7 * (0.37 * k).sin(),
                    0.6 * (1.13 * k).cos(),
                    0.5 * (0.71 * k + 0.4).sin(),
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

fn long_run(gravity: V3) {
    let probe = build(1.0, gravity);
    let (ray, col) = probe.critical_steps();
    let dt = 0.1 * (0.25 * ray).min(0.05 * col);
    let mut w = build(dt, gravity);
    let e0 = w.energy().total();
    let start = std::time::Instant::now();
    let (mut max_dev, mut pair_samples, mut wall_samples) = (0.0f64, 0u64, 0u64);
    let mut blocks = 0u64;
    while w.step_count() < STEPS {
        w.run(100).unwrap();
        blocks += 1;
        let e = w.energy().total();
        assert!(
            e.is_finite(),
            "non-finite energy at step {}",
            w.step_count()
        );
        max_dev = max_dev.max(((e - e0) / e0).abs());
        if w.contact_count() > 0 {
            pair_samples += 1;
        }
        if w.wall_contact_count() > 0 {
            wall_samples += 1;
        }
    }
    for i in 0..w.len() {
        let x = w.positions()[i];
        assert!(x.is_finite() && w.velocities()[i].is_finite());
        for c in x.to_array() {
            assert!(c.abs() < H, "id {} outside the box: {x:?}", w.ids()[i]);
        }
    }
    println!(
        "gravity {gravity:?}: {} steps of dt {dt:.3e} s ({:.3} s simulated), max |dE|/E {max_dev:.3e}, \
         final {:.3e}, samples with pair contacts {pair_samples} / wall contacts {wall_samples} \
         of {blocks}, {} list builds, {:?}",
        w.step_count(),
        w.time(),
        (w.energy().total() - e0) / e0,
        w.stats().list_builds,
        start.elapsed()
    );
    // The run must exercise collisions with walls and between spheres.
    assert!(wall_samples > 100 && pair_samples > 10, "too few contacts");
    assert!(max_dev < 1e-4, "energy drift {max_dev} over {STEPS} steps");
}

#[test]
fn million_steps_elastic_frictionless_box_stays_bounded() {
    long_run(V3::ZERO);
}

#[test]
fn million_steps_with_gravity_stays_bounded() {
    // Gravity on: −Σ m g·x is part of the total; the fixed walls still do no work.
    long_run(V3::new(0.0, 0.0, -9.81));
}
