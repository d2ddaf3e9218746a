//! Critical time steps.
//!
//! * Rayleigh step: `Δt_R = πR√(ρ/G)/(0.1631ν + 0.8766)`, `G = E/(2(1+ν))`.
//! * Collision time at an impact velocity `v`: Hertz `t_c = 2.9432752 δ_max/v` with
//!   `δ_max = [15 m* v²/(16 E*√R*)]^{2/5}`; Hooke `t_c = π√(m*/k_n)` (undamped).
//!
//! A world refuses to step when `dt` exceeds `rayleigh_fraction · Δt_R` (default 0.25) or
//! `collision_fraction · t_c` (default 0.05, i.e. at least 20 steps per collision), unless
//! `allow_unstable` is set on purpose.

use crate::contact::{hooke_kn, ContactModel, NormalModel};
use crate::material::Material;
use crate::math;

/// Rayleigh critical step of a sphere of radius `r` of material `m`.
pub fn rayleigh(r: f64, m: &Material) -> f64 {
    let g = m.shear_modulus();
    math::PI * r * math::sqrt(m.density / g) / (0.1631 * m.poisson_ratio + 0.8766)
}

/// Hertz peak overlap of an undamped impact at speed `v`.
pub fn hertz_max_overlap(e_star: f64, r_star: f64, m_star: f64, v: f64) -> f64 {
    math::pow(
        15.0 * m_star * v * v / (16.0 * e_star * math::sqrt(r_star)),
        0.4,
    )
}

/// Duration of an undamped collision at impact speed `v` under the world's normal law.
pub fn collision_time(model: &ContactModel, e_star: f64, r_star: f64, m_star: f64, v: f64) -> f64 {
    match model.normal {
        NormalModel::Hertz => 2.943_275_2 * hertz_max_overlap(e_star, r_star, m_star, v) / v,
        NormalModel::Hooke { stiffness } => {
            let k = hooke_kn(stiffness, e_star, r_star, m_star);
            math::PI * math::sqrt(m_star / k)
        }
    }
}
