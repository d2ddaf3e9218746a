//! Contact laws as slots: normal, damping, tangential, rolling, cohesion.
//!
//! Each slot is an enum with (where it makes sense) a `None` variant. The combination is checked
//! once ([`ContactModel::validate`]); the kernel [`contact_force`] is then a pure function of the
//! pair coefficients, the contact geometry, the relative kinematics and the per-contact history.
//! A slot that is `None` is skipped with one predictable branch and keeps no history, so a scene
//! that does not use a model pays (almost) nothing for it.
//!
//! Sign conventions: `n` is the unit vector from particle *i* to its partner *j* (a wall's contact
//! point for walls). `v_rel` is the velocity of *j*'s contact point minus that of *i*. The kernel
//! returns the force on *i*; *j* receives its negative.

use crate::error::{positive, Error, Result};
use crate::material::PairCoeffs;
use crate::math;
use crate::vec3::V3;

/// How the spring stiffness of the Hooke (linear) law is set.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum HookeStiffness {
    /// A given normal stiffness k_n in N/m for every pair.
    Given(f64),
    /// From a characteristic impact velocity V in m/s, per pair:
    /// `k_n = (16/15)√R* E* [15 m* V²/(16√R* E*)]^{1/5}` (same peak overlap as Hertz at V).
    FromVelocity(f64),
}

/// Normal elastic law.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum NormalModel {
    /// Hertz: `F = (4/3)E*√R* δ^{3/2}`.
    Hertz,
    /// Linear spring: `F = k_n δ`.
    Hooke { stiffness: HookeStiffness },
}

/// Normal damping, from the coefficient of restitution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Damping {
    /// The normal force may become tensile (attractive) at the end of a contact: the rebound
    /// ratio equals `e` exactly (Hooke exactly; Hertz to the accuracy of the Tsuji form).
    /// **The default**, as in LIGGGHTS (`limitForce off`).
    Unclipped,
    /// No tension: `F_n = max(F_n, 0)`; the rebound ratio is then higher than `e`.
    Clipped,
}

/// Tangential law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Tangential {
    /// No tangential force (frictionless).
    None,
    /// Spring-dashpot on the accumulated shear displacement, capped at `μ|F_n|` (Mindlin
    /// no-slip stiffness for Hertz, `k_t = (4G*/E*) k_n` for Hooke); while sliding the spring is
    /// rescaled to carry the capped force. Three history values.
    History,
}

/// Rolling resistance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Rolling {
    None,
    /// Constant directional torque: `M_r = −μ_r R* F_n ω̂_rel` (tangential part of ω_i − ω_j).
    ConstantTorque,
    /// Elastic-plastic spring-dashpot (Ai et al. 2011, model C): `k_r = 2.25 k_n μ_r² R*²`,
    /// spring torque capped at `μ_r R* F_n`, viscous part `C_r = η_r · 2√(I_r k_r)` while the
    /// spring is below the cap. Three history values.
    ElasticPlastic,
}

/// Cohesion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Cohesion {
    None,
    /// Simplified JKR (as LIGGGHTS `sjkr`): attractive `F = k_c A`, `A` the area of the overlap
    /// circle, while the particles overlap.
    Sjkr,
}

/// One combination of slots, used by every contact in a world (particle-particle and walls).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactModel {
    pub normal: NormalModel,
    pub damping: Damping,
    pub tangential: Tangential,
    pub rolling: Rolling,
    pub cohesion: Cohesion,
}

impl Default for ContactModel {
    /// Hertz-Mindlin with tangential history, unclipped damping, no rolling, no cohesion.
    fn default() -> Self {
        ContactModel {
            normal: NormalModel::Hertz,
            damping: Damping::Unclipped,
            tangential: Tangential::History,
            rolling: Rolling::None,
            cohesion: Cohesion::None,
        }
    }
}

impl ContactModel {
    /// Check the combination once, before stepping.
    pub fn validate(&self) -> Result<()> {
        if let NormalModel::Hooke { stiffness } = self.normal {
            match stiffness {
                HookeStiffness::Given(k) => {
                    positive("Hooke normal stiffness k_n", k)?;
                }
                HookeStiffness::FromVelocity(v) => {
                    positive("Hooke characteristic velocity", v)?;
                }
            }
        }
        if self.rolling == Rolling::ElasticPlastic && self.tangential == Tangential::None {
            // Not a physical requirement of the torque itself, but a rolling spring without a
            // tangential force lets spheres slide freely; refuse the odd combination loudly.
            return Err(Error::Unsupported {
                what:
                    "elastic-plastic rolling without tangential friction (set tangential = history)",
            });
        }
        Ok(())
    }

    /// f64 history values kept per contact.
    pub fn history_len(&self) -> usize {
        let t = if self.tangential == Tangential::History {
            3
        } else {
            0
        };
        let r = if self.rolling == Rolling::ElasticPlastic {
            3
        } else {
            0
        };
        t + r
    }

    /// Offset of the rolling history within a contact's history values.
    #[inline(always)]
    fn rolling_offset(&self) -> usize {
        if self.tangential == Tangential::History {
            3
        } else {
            0
        }
    }
}

/// Geometry of one contact.
#[derive(Clone, Copy, Debug)]
pub struct Geom {
    /// Unit normal from i to j.
    pub n: V3,
    /// Overlap δ (> 0 in contact).
    pub delta: f64,
    /// Effective radius R*.
    pub r_star: f64,
    /// Effective mass m*.
    pub m_star: f64,
    /// Rolling inertia I_r about the contact point (elastic-plastic rolling damping only).
    pub i_roll: f64,
    /// Area of the overlap circle (cohesion only).
    pub area: f64,
}

/// What a contact does to particle i.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Out {
    /// Force on i (j gets −force).
    pub force: V3,
    /// Rolling-resistance torque on i (j gets −roll).
    pub roll: V3,
}

#[inline(always)]
fn stiffness(model: &ContactModel, c: &PairCoeffs, g: &Geom) -> (f64, f64, f64, f64) {
    // Returns (k_n secant: F_el = k_n δ, γ_n, k_t, γ_t).
    match model.normal {
        NormalModel::Hertz => {
            let sq = math::sqrt(g.r_star * g.delta);
            let kn = (4.0 / 3.0) * c.e_star * sq;
            let sn = 2.0 * c.e_star * sq;
            let st = 8.0 * c.g_star * sq;
            let gn = c.damp * math::sqrt(sn * g.m_star);
            let gt = c.damp * math::sqrt(st * g.m_star);
            (kn, gn, st, gt)
        }
        NormalModel::Hooke { stiffness } => {
            let kn = hooke_kn(stiffness, c.e_star, g.r_star, g.m_star);
            let kt = c.kt_over_kn * kn;
            let gn = c.damp * math::sqrt(kn * g.m_star);
            let gt = c.damp * math::sqrt(kt * g.m_star);
            (kn, gn, kt, gt)
        }
    }
}

/// Hooke normal stiffness for a pair.
#[inline]
pub fn hooke_kn(s: HookeStiffness, e_star: f64, r_star: f64, m_star: f64) -> f64 {
    match s {
        HookeStiffness::Given(k) => k,
        HookeStiffness::FromVelocity(v) => {
            let sr = math::sqrt(r_star);
            (16.0 / 15.0)
                * sr
                * e_star
                * math::pow(15.0 * m_star * v * v / (16.0 * sr * e_star), 0.2)
        }
    }
}

/// Elastic energy stored in a contact (normal + tangential + rolling springs).
pub fn elastic_energy(model: &ContactModel, c: &PairCoeffs, g: &Geom, hist: &[f64]) -> f64 {
    if g.delta <= 0.0 {
        return 0.0;
    }
    let (kn, _, kt, _) = stiffness(model, c, g);
    let mut e = match model.normal {
        NormalModel::Hertz => 0.4 * kn * g.delta * g.delta,
        NormalModel::Hooke { .. } => 0.5 * kn * g.delta * g.delta,
    };
    if model.tangential == Tangential::History {
        let xi = V3::new(hist[0], hist[1], hist[2]);
        e += 0.5 * kt * xi.norm2();
    }
    if model.rolling == Rolling::ElasticPlastic {
        let o = model.rolling_offset();
        let m = V3::new(hist[o], hist[o + 1], hist[o + 2]);
        let kr = 2.25 * kn * c.rolling_friction * c.rolling_friction * g.r_star * g.r_star;
        if kr > 0.0 {
            e += 0.5 * m.norm2() / kr;
        }
    }
    e
}

/// Re-project a history vector onto the plane normal to `n`, keeping its magnitude.
#[inline(always)]
fn reproject(h: V3, n: V3) -> V3 {
    let m2 = h.norm2();
    if m2 == 0.0 {
        return h;
    }
    let p = h - n * h.dot(n);
    let p2 = p.norm2();
    if p2 > 0.0 {
        p * math::sqrt(m2 / p2)
    } else {
        V3::ZERO
    }
}

/// The contact kernel.
///
/// * `v_rel`: velocity of j's contact point minus i's.
/// * `w_rel`: `ω_i − ω_j` (rolling only).
/// * `hist`: this contact's history values (`model.history_len()` of them).
/// * `dt_hist`: the step used to advance history springs (0 to evaluate without advancing).
///
/// For `g.delta <= 0` the history is reset and the result is zero.
#[inline]
pub fn contact_force(
    model: &ContactModel,
    c: &PairCoeffs,
    g: &Geom,
    v_rel: V3,
    w_rel: V3,
    hist: &mut [f64],
    dt_hist: f64,
) -> Out {
    if g.delta <= 0.0 {
        for h in hist.iter_mut() {
            *h = 0.0;
        }
        return Out::default();
    }
    let n = g.n;
    let (kn, gn, kt, gt) = stiffness(model, c, g);
    let vn = v_rel.dot(n);
    // Repulsive normal magnitude: elastic + damping (approach rate is −vn).
    let mut fn_mag = kn * g.delta - gn * vn;
    if model.damping == Damping::Clipped && fn_mag < 0.0 {
        fn_mag = 0.0;
    }
    let mut force = n * (-fn_mag);
    if model.cohesion == Cohesion::Sjkr {
        force += n * (c.cohesion * g.area);
    }
    let cap = c.friction * fn_mag.abs();

    if model.tangential == Tangential::History {
        let vt = v_rel - n * vn;
        let mut xi = reproject(V3::new(hist[0], hist[1], hist[2]), n);
        xi += vt * dt_hist;
        let mut ft = xi * kt + vt * gt;
        let ft2 = ft.norm2();
        if ft2 > cap * cap && ft2 > 0.0 {
            ft *= cap / math::sqrt(ft2);
            // Sliding: the spring carries the whole capped force (ξ = F_t/k_t). Subtracting the
            // damping part here (ξ = (F_t − γ_t v_t)/k_t) makes ξ point against the slip at the
            // start of a Hertz contact, where γ_t v_t exceeds the small cap; with k_t growing
            // like √δ, friction then pushes along the slip for several steps.
            xi = ft * (1.0 / kt);
        }
        hist[0] = xi.x;
        hist[1] = xi.y;
        hist[2] = xi.z;
        force += ft;
    }

    let mut roll = V3::ZERO;
    match model.rolling {
        Rolling::None => {}
        Rolling::ConstantTorque => {
            let wr = w_rel - n * w_rel.dot(n);
            let w2 = wr.norm2();
            if w2 > 0.0 {
                roll = wr * (-c.rolling_friction * g.r_star * fn_mag.abs() / math::sqrt(w2));
            }
        }
        Rolling::ElasticPlastic => {
            let o = model.rolling_offset();
            let wr = w_rel - n * w_rel.dot(n);
            let kr = 2.25 * kn * c.rolling_friction * c.rolling_friction * g.r_star * g.r_star;
            let mut mk = reproject(V3::new(hist[o], hist[o + 1], hist[o + 2]), n);
            mk -= wr * (kr * dt_hist);
            let mmax = c.rolling_friction * g.r_star * fn_mag.abs();
            let m2 = mk.norm2();
            let damping = if m2 > mmax * mmax {
                if m2 > 0.0 {
                    mk *= mmax / math::sqrt(m2);
                }
                V3::ZERO
            } else {
                let cr = c.rolling_damping * 2.0 * math::sqrt(g.i_roll * kr);
                wr * (-cr)
            };
            hist[o] = mk.x;
            hist[o + 1] = mk.y;
            hist[o + 2] = mk.z;
            roll = mk + damping;
        }
    }
    Out { force, roll }
}
