//! Energy conservation with e = 1 and no friction (VALIDATION.md §0, undamped Hertz: rebound speed = v0): 1000 spheres in a box of six planes, relative drift of World::energy().total() < 1e-6 over 10^5 steps.
//!
//! Measured (R = 1 mm, E = 1e8, box 75 mm, solid fraction 0.01, ±1 m/s per component), largest
//! |E(t) − E(0)|/E(0) over 10^5 steps, sampled every 10 steps, gravity off:
//! dt = dt_max (the largest the time-step check accepts, 20 steps per 1 m/s collision): 6.3e-5
//! (5.4e-5 even at instants without any contact, so it is the per-collision error of velocity
//! Verlet on the non-smooth Hertz law, not the instantaneous shadow-energy error);
//! dt_max/4: 1.7e-6; dt_max/8: 3.2e-7; dt_max/10: 2.2e-7. A denser box (35 mm, fraction 0.1)
//! gives 4.9e-4 at dt_max and 1.1e-6 at dt_max/8. Hence dt = dt_max/10 here.
mod common;
use common::add_box_walls;
use tsubu_core::insert::{fill_random, InitialVelocity, Region, SizeDistribution};
use tsubu_core::*;

const R: f64 = 1e-3;
/// Box edge: 1000 spheres of R = 1 mm give a solid fraction of 0.0099.
const L: f64 = 0.075;
const N: u32 = 1000;
const STEPS: u64 = 100_000;
/// Fraction of the largest accepted time step.
const DT_FRACTION: f64 = 0.1;

fn build(dt: f64, gravity: V3) -> World {
    let h = 0.5 * L;
    let pad = 2.0 * R;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-h - pad, -h - pad, -h - pad),
        V3::new(h + pad, h + pad, h + pad),
        R,
        N,
    );
    cfg.gravity = gravity;
    cfg.contact = ContactModel {
        tangential: Tangential::None,
        rolling: Rolling::None,
        ..ContactModel::default()
    };
    cfg.default_pair = PairProps {
        restitution: 1.0,
        friction: 0.0,
        ..PairProps::default()
    };
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(1e8, 0.3, 2500.0)).unwrap();
    let rigid = w.add_material(Material::rigid()).unwrap();
    add_box_walls(&mut w, h, rigid, true);
    let ids = fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-h, -h, -h),
            hi: V3::new(h, h, h),
        },
        N,
        &SizeDistribution::mono(R),
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(1.0, 1.0, 1.0),
        },
        42,
        10_000,
    )
    .unwrap();
    assert_eq!(ids.len(), N as usize);
    w
}

fn conserves_energy(gravity: V3) {
    let probe = build(1.0, gravity);
    let (ray, col) = probe.critical_steps();
    let dt_max = (0.25 * ray).min(0.05 * col);
    let mut w = build(DT_FRACTION * dt_max, gravity);
    let e0 = w.energy().total();
    assert!(e0 > 0.0);
    let start = std::time::Instant::now();
    let mut max_dev = 0.0f64;
    let mut max_elastic = 0.0f64;
    let mut contact_samples = 0u64;
    let mut samples = 0u64;
    for k in 1..=STEPS {
        w.step().unwrap();
        if k % 10 == 0 {
            let e = w.energy();
            max_dev = max_dev.max((e.total() - e0).abs() / e0);
            max_elastic = max_elastic.max(e.elastic / e0);
            samples += 1;
            if w.contact_count() > 0 {
                contact_samples += 1;
            }
        }
    }
    let e1 = w.energy().total();
    println!(
        "gravity {gravity:?}: dt {:.3e} s ({DT_FRACTION} of {dt_max:.3e}), final drift {:.3e}, \
         max |dE|/E {max_dev:.3e}, max elastic/E {max_elastic:.3e}, contacts in {contact_samples} \
         of {samples} samples, {:?}",
        w.dt(),
        (e1 - e0) / e0,
        start.elapsed()
    );
    // The run must exercise the contacts: many samples with pairs in contact, and elastic energy
    // large enough that leaving it out (or a factor of 2 in it) would break the bound.
    assert!(
        contact_samples > samples / 2,
        "too few contacts: {contact_samples} of {samples}"
    );
    assert!(
        max_elastic > 1e-4,
        "elastic energy too small to test: {max_elastic}"
    );
    assert!(
        max_dev < 1e-6,
        "relative energy drift {max_dev} exceeds 1e-6 (final {})",
        (e1 - e0) / e0
    );
}

#[test]
fn gas_in_box_without_gravity_conserves_energy() {
    conserves_energy(V3::ZERO);
}

#[test]
fn gas_in_box_with_gravity_conserves_energy() {
    // Gravity on: the potential −Σ m g·x is part of the total.
    conserves_energy(V3::new(0.0, 0.0, -9.81));
}
