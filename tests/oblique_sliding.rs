//! Oblique impact on a rigid wall in the rigid-body sliding limit (VALIDATION.md §1, Chung & Ooi Tests 4–6; tangential law §0): friction never pushes along the slip, Δv_t = μ(1+e)v_n and R·Δω = (5/2)μ(1+e)v_n.
mod common;
use common::*;
use tsubu_core::*;

const R: f64 = 0.01;
const VN: f64 = 0.5;
/// tan θ = VT/VN = 4 ≥ 3.5 μ (1 + e) for every μ, e below: sliding lasts the whole contact.
const VT: f64 = 2.0;

struct Impact {
    /// Rebound ratio of the normal velocity.
    e: f64,
    dvt: f64,
    /// R·Δω about the axis of rolling (+y for a slide along +x on a floor with normal +z).
    r_dw: f64,
    /// Contact steps at which the friction force on the sphere pointed along the slip (+x).
    wrong_way: u32,
    steps: u32,
}

fn impact(normal: NormalModel, damping: Damping, e: f64, mu: f64) -> Impact {
    let m = Material::new(7.0e10, 0.3, 2699.0);
    let model = ContactModel {
        normal,
        damping,
        ..ContactModel::default()
    };
    let build = |dt: f64| -> World {
        let mut w = world(dt, R, 0.5, 1, model, pair(e, mu), m);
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
        w.add_particle(ParticleSpec {
            velocity: V3::new(VT, 0.0, -VN),
            ..ParticleSpec::at(V3::new(0.0, 0.0, R + 1e-7), R, 0)
        })
        .unwrap();
        w
    };
    let (ray, col) = build(1.0).critical_steps();
    let mut w = build(0.1 * (0.25 * ray).min(0.05 * col));
    let (mut touched, mut wrong_way, mut steps) = (false, 0, 0);
    for _ in 0..1_000_000 {
        w.step().unwrap();
        if w.wall_contact_count() > 0 {
            touched = true;
            steps += 1;
            // Gravity is off: the force is the contact force. The contact point slides along
            // +x during the whole impact, so friction must point along −x (or vanish).
            if w.forces()[0].x > 0.0 {
                wrong_way += 1;
            }
        } else if touched {
            break;
        }
    }
    assert!(
        touched && w.wall_contact_count() == 0,
        "the impact must end"
    );
    let v = w.velocities()[0];
    let om = w.omegas()[0];
    assert!(v.x - om.y * R > 0.0, "must still slide at the end");
    Impact {
        e: v.z / VN,
        dvt: VT - v.x,
        r_dw: om.y * R,
        wrong_way,
        steps,
    }
}

#[test]
fn friction_never_pushes_along_the_slip() {
    let mut bad = vec![];
    for normal in [
        NormalModel::Hertz,
        NormalModel::Hooke {
            stiffness: HookeStiffness::FromVelocity(1.0),
        },
    ] {
        for damping in [Damping::Unclipped, Damping::Clipped] {
            for e in [0.1, 0.5, 0.9, 1.0] {
                let r = impact(normal, damping, e, 0.3);
                println!(
                    "{normal:?} {damping:?} e {e}: friction along the slip in {} of {} steps",
                    r.wrong_way, r.steps
                );
                if r.wrong_way > 0 {
                    bad.push(format!(
                        "{normal:?} {damping:?} e = {e}: friction pushed along the slip in {} of {} contact steps",
                        r.wrong_way, r.steps
                    ));
                }
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// With clipped damping (no tensile normal force) the friction impulse is μ times the normal
/// impulse m(1 + e)v_n, e the measured rebound ratio. (With unclipped damping the friction cap
/// μ|F_n| also acts during the tensile tail, so the impulse exceeds μ(1+e)v_n: not tested.)
#[test]
fn sliding_limit_impulse_with_clipped_damping() {
    let mut bad = vec![];
    for normal in [
        NormalModel::Hertz,
        NormalModel::Hooke {
            stiffness: HookeStiffness::FromVelocity(1.0),
        },
    ] {
        for (e, mu) in [(0.1, 0.3), (0.5, 0.3), (0.9, 0.3), (1.0, 0.3), (0.5, 0.1)] {
            let r = impact(normal, Damping::Clipped, e, mu);
            let expect = mu * (1.0 + r.e) * VN;
            println!(
                "{normal:?} e {e} (rebound {:.4}) mu {mu}: Δv_t {:.5} vs {expect:.5}, RΔω {:.5} vs {:.5}",
                r.e,
                r.dvt,
                r.r_dw,
                2.5 * expect
            );
            assert!(r.e > 0.0, "must rebound");
            if rel(r.dvt, expect) >= 0.005 || rel(r.r_dw, 2.5 * expect) >= 0.005 {
                bad.push(format!(
                    "{normal:?} e = {e} (rebound {:.4}), μ = {mu}: Δv_t = {:.5} vs μ(1+e)v_n = {expect:.5}, \
                     R·Δω = {:.5} vs {:.5}",
                    r.e,
                    r.dvt,
                    r.r_dw,
                    2.5 * expect
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
