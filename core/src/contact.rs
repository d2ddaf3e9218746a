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
    pub(crate) fn rolling_offset(&self) -> usize {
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

/// The particle-particle kernel of the pair pass (`pairs::pair_block`): one particle block's
/// rows, one owner and one contact at a time. Each contact performs exactly the IEEE operations
/// of the scalar path (`pair_geom` + [`contact_force`]) in the same order and without fused
/// multiply-add, with the model's branches taken per contact (they are the same for every
/// contact, so they predict perfectly); the bits are those of the scalar path.
pub(crate) mod pairs {
    use super::{hooke_kn, Cohesion, ContactModel, Damping, NormalModel, Rolling, Tangential};
    use crate::hist::{bit, Cursor};
    use crate::material::MaterialTable;
    use crate::math;
    use crate::vec3::V3;
    use crate::world::Spill;

    /// Correctly rounded square root (IEEE 754): with `std` the `llvm.sqrt` intrinsic (one
    /// instruction), otherwise the math backend's (the same bits either way).
    #[inline(always)]
    fn vsqrt(x: f64) -> f64 {
        #[cfg(feature = "std")]
        {
            x.sqrt()
        }
        #[cfg(not(feature = "std"))]
        {
            math::sqrt(x)
        }
    }

    /// `if c { a } else { b }` on floats.
    #[inline(always)]
    fn sel(c: bool, a: f64, b: f64) -> f64 {
        if c {
            a
        } else {
            b
        }
    }

    /// What the pair kernel reads.
    pub(crate) struct PairInputs<'a> {
        /// Row starts by owner particle (n + 1 entries).
        pub(crate) pair_start: &'a [u32],
        pub(crate) pair_j: &'a [u32],
        pub(crate) pos: &'a [V3],
        pub(crate) vel: &'a [V3],
        pub(crate) omega: &'a [V3],
        pub(crate) radius: &'a [f64],
        pub(crate) mass: &'a [f64],
        pub(crate) material: &'a [u32],
        pub(crate) materials: &'a MaterialTable,
    }

    /// What one particle block of the pair pass writes: the forces and torques of its
    /// particles `p0..p0 + force.len()` (already holding their base loads), and the block's
    /// spill: one bit per spill slot (a list pair whose partner lies outside the block, in pair
    /// order), set where the pair is in contact, and for each set bit, in the same order, an
    /// entry of the block's spill region `spill`.
    pub(crate) struct BlockOut<'a> {
        pub(crate) p0: usize,
        pub(crate) force: &'a mut [V3],
        pub(crate) torque: &'a mut [V3],
        pub(crate) spill: &'a mut [Spill],
        pub(crate) sbits: &'a mut [u64],
    }

    /// [`super::reproject`] of one history vector, without its `V3` temporaries.
    #[inline(always)]
    fn reproject1(h: [f64; 3], n: [f64; 3]) -> [f64; 3] {
        let [hx, hy, hz] = h;
        let [nx, ny, nz] = n;
        let m2 = hx * hx + hy * hy + hz * hz;
        let hn = hx * nx + hy * ny + hz * nz;
        let px = hx - nx * hn;
        let py = hy - ny * hn;
        let pz = hz - nz * hn;
        let p2 = px * px + py * py + pz * pz;
        if m2 == 0.0 {
            return h;
        }
        if p2 > 0.0 {
            let s = vsqrt(m2 / p2);
            [px * s, py * s, pz * s]
        } else {
            [0.0; 3]
        }
    }

    /// One contact of [`pair_block`]: the IEEE operations of the scalar path
    /// (`World::pair_geom` + [`super::contact_force`]) in the same order, without its generic
    /// geometry and output structs (so the same bits). Returns the force on the owner `i`, the
    /// torques on `i` and `j`, and whether the overlap exceeds the limit; the history values are
    /// updated in place.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn contact1(
        model: &ContactModel,
        c: &crate::material::PairCoeffs,
        d: V3,
        (ri, rj, mi, mj): (f64, f64, f64, f64),
        (vi, vj, wi, wj): (V3, V3, V3, V3),
        ht: &mut [f64; 3],
        hr: &mut [f64; 3],
        dt_hist: f64,
        lim: f64,
    ) -> (V3, V3, V3, bool) {
        let (dx, dy, dz) = (d.x, d.y, d.z);
        let sum = ri + rj;
        let d2 = dx * dx + dy * dy + dz * dz;
        let dist = vsqrt(d2);
        let pos = dist > 0.0;
        let inv = 1.0 / sel(pos, dist, 1.0);
        let nx = sel(pos, dx * inv, 0.0);
        let ny = sel(pos, dy * inv, 0.0);
        let nz = sel(pos, dz * inv, 1.0);
        let delta = sum - dist;
        let ai = ri - 0.5 * delta;
        let aj = rj - 0.5 * delta;
        let bad = delta > lim * math::min(ri, rj);
        let (ax, ay, az) = (nx * ai, ny * ai, nz * ai);
        let naj = -aj;
        let (bx, by, bz) = (nx * naj, ny * naj, nz * naj);
        let vix = vi.x + (wi.y * az - wi.z * ay);
        let viy = vi.y + (wi.z * ax - wi.x * az);
        let viz = vi.z + (wi.x * ay - wi.y * ax);
        let vjx = vj.x + (wj.y * bz - wj.z * by);
        let vjy = vj.y + (wj.z * bx - wj.x * bz);
        let vjz = vj.z + (wj.x * by - wj.y * bx);
        let (vrx, vry, vrz) = (vjx - vix, vjy - viy, vjz - viz);
        let r_star = ri * rj / sum;
        let m_star = mi * mj / (mi + mj);
        let vn = vrx * nx + vry * ny + vrz * nz;
        let (kn, gn, kt, gt) = match model.normal {
            NormalModel::Hertz => {
                let sq = vsqrt(math::max(0.0, r_star * delta));
                let es = c.e_star;
                let kn = (4.0 / 3.0) * es * sq;
                let sn = 2.0 * es * sq;
                let st = 8.0 * c.g_star * sq;
                let gn = c.damp * vsqrt(sn * m_star);
                let gt = c.damp * vsqrt(st * m_star);
                (kn, gn, st, gt)
            }
            NormalModel::Hooke { stiffness } => {
                let kn = hooke_kn(stiffness, c.e_star, r_star, m_star);
                let kt = c.kt_over_kn * kn;
                (
                    kn,
                    c.damp * vsqrt(kn * m_star),
                    kt,
                    c.damp * vsqrt(kt * m_star),
                )
            }
        };
        let f = kn * delta - gn * vn;
        let fn_mag = if model.damping == Damping::Clipped && f < 0.0 {
            0.0
        } else {
            f
        };
        let nf = -fn_mag;
        let (mut fx, mut fy, mut fz) = (nx * nf, ny * nf, nz * nf);
        if model.cohesion == Cohesion::Sjkr {
            let x = (d2 + ri * ri - rj * rj) / (2.0 * sel(dist > 0.0, dist, 1.0));
            let area = sel(dist > 0.0, math::PI * math::max(0.0, ri * ri - x * x), 0.0);
            let ca = c.cohesion * area;
            fx += nx * ca;
            fy += ny * ca;
            fz += nz * ca;
        }
        if model.tangential == Tangential::History {
            let h = reproject1(*ht, [nx, ny, nz]);
            let cap = c.friction * fn_mag.abs();
            let vtx = vrx - nx * vn;
            let vty = vry - ny * vn;
            let vtz = vrz - nz * vn;
            let xx = h[0] + vtx * dt_hist;
            let xy = h[1] + vty * dt_hist;
            let xz = h[2] + vtz * dt_hist;
            let tx = xx * kt + vtx * gt;
            let ty = xy * kt + vty * gt;
            let tz = xz * kt + vtz * gt;
            let ft2 = tx * tx + ty * ty + tz * tz;
            if ft2 > cap * cap && ft2 > 0.0 {
                let s = cap / vsqrt(ft2);
                let ikt = 1.0 / sel(kt > 0.0, kt, 1.0);
                let (sx, sy, sz) = (tx * s, ty * s, tz * s);
                *ht = [sx * ikt, sy * ikt, sz * ikt];
                fx += sx;
                fy += sy;
                fz += sz;
            } else {
                *ht = [xx, xy, xz];
                fx += tx;
                fy += ty;
                fz += tz;
            }
        }
        let (mut rx, mut ry, mut rz) = match model.rolling {
            Rolling::None => (0.0, 0.0, 0.0),
            Rolling::ConstantTorque => {
                let wrx = wi.x - wj.x;
                let wry = wi.y - wj.y;
                let wrz = wi.z - wj.z;
                let wn = wrx * nx + wry * ny + wrz * nz;
                let (tx, ty, tz) = (wrx - nx * wn, wry - ny * wn, wrz - nz * wn);
                let w2 = tx * tx + ty * ty + tz * tz;
                if w2 > 0.0 {
                    let coef = -c.rolling_friction * r_star * fn_mag.abs() / vsqrt(w2);
                    (tx * coef, ty * coef, tz * coef)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }
            Rolling::ElasticPlastic => {
                let h = reproject1(*hr, [nx, ny, nz]);
                let wrx = wi.x - wj.x;
                let wry = wi.y - wj.y;
                let wrz = wi.z - wj.z;
                let wn = wrx * nx + wry * ny + wrz * nz;
                let (tx, ty, tz) = (wrx - nx * wn, wry - ny * wn, wrz - nz * wn);
                let (rf, rs) = (c.rolling_friction, r_star);
                let kr = 2.25 * kn * rf * rf * rs * rs;
                let kd = kr * dt_hist;
                let mx = h[0] - tx * kd;
                let my = h[1] - ty * kd;
                let mz = h[2] - tz * kd;
                let mmax = rf * rs * fn_mag.abs();
                let m2 = mx * mx + my * my + mz * mz;
                let over = m2 > mmax * mmax;
                let (mx, my, mz) = if over && m2 > 0.0 {
                    let s = mmax / vsqrt(m2);
                    (mx * s, my * s, mz * s)
                } else {
                    (mx, my, mz)
                };
                *hr = [mx, my, mz];
                if over {
                    // `+ 0.0`, as `mk + damping` with no damping in `contact_force` (−0 becomes +0).
                    (mx + 0.0, my + 0.0, mz + 0.0)
                } else {
                    let ia = 1.4 * mi * ri * ri;
                    let ib = 1.4 * mj * rj * rj;
                    let i_roll = ia * ib / (ia + ib);
                    let ncr = -(c.rolling_damping * 2.0 * vsqrt(i_roll * kr));
                    (mx + tx * ncr, my + ty * ncr, mz + tz * ncr)
                }
            }
        };
        // Contacts with δ <= 0 (possible only by rounding) give nothing and forget their
        // history, as in `contact_force` (the torques below then come out as signed zeros,
        // the same bits as before).
        if delta <= 0.0 {
            (fx, fy, fz) = (0.0, 0.0, 0.0);
            (rx, ry, rz) = (0.0, 0.0, 0.0);
            *ht = [0.0; 3];
            *hr = [0.0; 3];
        }
        // n × F.
        let cx = ny * fz - nz * fy;
        let cy = nz * fx - nx * fz;
        let cz = nx * fy - ny * fx;
        let ti = V3::new(cx * ai + rx, cy * ai + ry, cz * ai + rz);
        let tj = V3::new(cx * aj - rx, cy * aj - ry, cz * aj - rz);
        (V3::new(fx, fy, fz), ti, tj, bad)
    }

    /// Evaluate the pairs `k0..k1` (the rows of one particle block, see [`BlockOut`]) and add
    /// each contact's force and torques to its two particles in pair order: directly where the
    /// particle is in the block, into the block's next spill entry (force on the owner, torque
    /// on the partner; the pair's spill bit set) where the partner is not. Pairs not in contact
    /// add nothing, lose their history slot and leave their spill bit clear. A block whose
    /// spill region is full stops before the contact as for a full history region.
    ///
    /// History (core/src/hist.rs): `hist` is the block's region of `cap` slots (`stride` values
    /// each), `bits` the block's touch bits. The old slots (`cur.r..cur.e`) are read in pair
    /// order and the contacts' new history written from `cur.w` on, advanced by `dt_hist`.
    /// Where a new contact would overwrite a slot not read yet, the unread slots move to the end
    /// of the region; where there is no room for that, the block stops before the contact
    /// (`cur.stopped`, the row's sums stored) and resumes from `cur` once its region has grown.
    /// `cur.bad` is the lowest pair index whose overlap exceeds `lim` times the smaller radius
    /// (`u32::MAX` for none).
    ///
    /// The pairs are taken row by row (one owner particle at a time, one contact at a time):
    /// the owner's data is loaded once per row and its force and torque are summed in
    /// registers, in pair order, between the partner contributions of earlier rows (already in
    /// `force`) and those of later rows (added after it is stored) — the order of the sums is
    /// the pair order.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn pair_block(
        model: &ContactModel,
        p: &PairInputs,
        k0: usize,
        k1: usize,
        out: BlockOut,
        (hist, bits, cap): (&mut [f64], &mut [u64], usize),
        cur: &mut Cursor,
        stride: usize,
        dt_hist: f64,
        lim: f64,
    ) {
        let hl = model.history_len();
        let ro = model.rolling_offset();
        let tang = model.tangential == Tangential::History;
        let epsd = model.rolling == Rolling::ElasticPlastic;
        let np = p.pos.len();
        let (p0, nb) = (out.p0, out.force.len());
        let (force, torque, spill, sbits) = (out.force, out.torque, out.spill, out.sbits);
        if cur.fresh {
            sbits.fill(0);
            cur.fresh = false;
        }
        let mut bad = cur.bad;
        if np == 0 || k1 <= k0 {
            *cur = Cursor {
                k: k1 as u32,
                row: nb as u32,
                bad,
                ..*cur
            };
            return;
        }
        let last = np - 1;
        let (pos, vel, omega) = (p.pos, &p.vel[..np], &p.omega[..np]);
        let (radius, mass, material) = (&p.radius[..np], &p.mass[..np], &p.material[..np]);
        let uniform = p.materials.len() == 1;
        let c0 = *p.materials.coeffs(0, 0);
        let kstart = cur.k as usize;
        let (mut w, mut r, mut e) = (cur.w as usize, cur.r as usize, cur.e as usize);
        let mut next_slot = cur.slot as usize;
        let mut ws = cur.ws as usize;
        for li in cur.row as usize..nb {
            let i = p0 + li;
            let (r0, r1) = (p.pair_start[i] as usize, p.pair_start[i + 1] as usize);
            if r1 <= r0 {
                continue;
            }
            let i = i.min(last);
            let (xi, ri, mi) = (pos[i], radius[i], mass[i]);
            let (vi, wi) = (vel[i], omega[i]);
            let (mut fi, mut ti) = (force[li], torque[li]);
            for k in r0.max(k0).max(kstart)..r1.min(k1) {
                let rel = k - k0;
                let old = bit(bits, rel);
                let j = (p.pair_j[k] as usize).min(last);
                let lj = j.wrapping_sub(p0);
                let ext = lj >= nb;
                let sl = next_slot;
                next_slot += ext as usize;
                let d = pos[j] - xi;
                let rj = radius[j];
                let sum = ri + rj;
                let touch = d.norm2() < sum * sum;
                let word = &mut bits[rel / 64];
                if !touch {
                    r += old as usize;
                    *word &= !(1u64 << (rel % 64));
                    continue;
                }
                if ext && ws >= spill.len() {
                    // No spill entry left for this contact: stop before it.
                    force[li] = fi;
                    torque[li] = ti;
                    *cur = Cursor::at([k, li, w, r, e, sl, ws], bad, true);
                    cur.spill_full = true;
                    return;
                }
                if !old && ((w == r && r < e) || w >= cap) {
                    // A new contact whose slot would overwrite an unread one (or lie beyond
                    // the region): move the unread slots to the end of the region, or stop.
                    if w < cap && e < cap {
                        let u = e - r;
                        hist.copy_within(r * stride..e * stride, (cap - u) * stride);
                        (r, e) = (cap - u, cap);
                    } else {
                        force[li] = fi;
                        torque[li] = ti;
                        *cur = Cursor::at([k, li, w, r, e, sl, ws], bad, true);
                        return;
                    }
                }
                *word |= 1u64 << (rel % 64);
                let c = if uniform {
                    &c0
                } else {
                    p.materials.coeffs(material[i], material[j])
                };
                let mut ht = [0.0; 3];
                let mut hr = [0.0; 3];
                if old {
                    let h = &hist[r * stride..r * stride + hl];
                    if tang {
                        ht = [h[0], h[1], h[2]];
                    }
                    if epsd {
                        hr = [h[ro], h[ro + 1], h[ro + 2]];
                    }
                    r += 1;
                }
                let (f, tii, tj, b) = contact1(
                    model,
                    c,
                    d,
                    (ri, rj, mi, mass[j]),
                    (vi, vel[j], wi, omega[j]),
                    &mut ht,
                    &mut hr,
                    dt_hist,
                    lim,
                );
                if b {
                    bad = bad.min(k as u32);
                }
                let h = &mut hist[w * stride..w * stride + hl];
                if tang {
                    h[0] = ht[0];
                    h[1] = ht[1];
                    h[2] = ht[2];
                }
                if epsd {
                    h[ro] = hr[0];
                    h[ro + 1] = hr[1];
                    h[ro + 2] = hr[2];
                }
                w += 1;
                fi += f;
                ti += tii;
                if ext {
                    if let Some(s) = spill.get_mut(ws) {
                        *s = Spill { f, t: tj };
                    }
                    ws += 1;
                    if let Some(b) = sbits.get_mut(sl / 64) {
                        *b |= 1u64 << (sl % 64);
                    }
                } else if lj == li {
                    // A pair with itself cannot be listed; kept exact anyway.
                    fi -= f;
                    ti += tj;
                } else {
                    let lj = lj.min(nb - 1);
                    force[lj] -= f;
                    torque[lj] += tj;
                }
            }
            force[li] = fi;
            torque[li] = ti;
        }
        *cur = Cursor::at([k1, nb, w, r, e, next_slot, ws], bad, false);
    }
}
