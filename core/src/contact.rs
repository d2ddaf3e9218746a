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
/// rows, screened one owner and one pair at a time; the contacts queued and evaluated
/// [`pairs::LANES`] at a time in SIMD lanes. Each lane performs exactly the IEEE operations of
/// the scalar path (`pair_geom` + [`contact_force`]) in the same order and without fused
/// multiply-add; the bits are those of the scalar path, on every instruction set
/// ([`crate::simd`]).
pub(crate) mod pairs {
    use super::{hooke_kn, Cohesion, ContactModel, Damping, NormalModel, Rolling, Tangential};
    use crate::hist::{bit, Cursor};
    use crate::material::{MaterialTable, PairCoeffs};
    use crate::math;
    use crate::simd::Isa;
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

    /// Contacts evaluated together, one per SIMD lane (8 doubles: one AVX-512 register).
    pub(crate) const LANES: usize = 8;
    type Ln = [f64; LANES];

    /// Up to [`LANES`] contacts of one block, queued in pair order: where their results go,
    /// their inputs, and (after [`compute`]) their results. Before a batch is evaluated, the
    /// lanes past `n` are made copies of lane 0 ([`Batch::pad`]), so their starting values
    /// never matter.
    #[derive(Default)]
    struct Batch {
        n: usize,
        /// Pair index.
        k: [u32; LANES],
        /// Owner, block-local.
        li: [u32; LANES],
        /// Partner, block-local, or (`ext`) the contact's spill entry.
        to: [u32; LANES],
        ext: [bool; LANES],
        /// History slot the contact writes.
        w: [u32; LANES],
        d: [Ln; 3],
        ri: Ln,
        rj: Ln,
        mi: Ln,
        mj: Ln,
        vi: [Ln; 3],
        vj: [Ln; 3],
        wi: [Ln; 3],
        wj: [Ln; 3],
        /// Tangential and rolling history: old values in, new values out.
        ht: [Ln; 3],
        hr: [Ln; 3],
        /// Pair coefficients: E*, G*, damping, friction, rolling friction, rolling damping,
        /// cohesion, k_t/k_n.
        c: [Ln; 8],
        f: [Ln; 3],
        ti: [Ln; 3],
        tj: [Ln; 3],
        bad: [bool; LANES],
    }

    impl Batch {
        /// An empty batch, with the pair coefficients `c` in every lane (a world of one
        /// material keeps them).
        fn new(c: &PairCoeffs) -> Batch {
            let mut b = Batch::default();
            for q in 0..LANES {
                b.set_coeffs(q, c);
            }
            b
        }

        /// Fill the lanes past `n` (> 0) with a copy of lane 0, so that every lane evaluates
        /// a contact of this batch: a lane computes nothing a contact's own evaluation does
        /// not.
        #[inline(always)]
        fn pad(&mut self) {
            if self.n == LANES {
                return;
            }
            let n = self.n;
            let one = |a: &mut Ln| {
                let x = a[0];
                for v in a[n..].iter_mut() {
                    *v = x;
                }
            };
            for a in self
                .d
                .iter_mut()
                .chain(self.vi.iter_mut())
                .chain(self.vj.iter_mut())
            {
                one(a);
            }
            for a in self
                .wi
                .iter_mut()
                .chain(self.wj.iter_mut())
                .chain(self.ht.iter_mut())
            {
                one(a);
            }
            for a in self.hr.iter_mut().chain(self.c.iter_mut()) {
                one(a);
            }
            for a in [&mut self.ri, &mut self.rj, &mut self.mi, &mut self.mj] {
                one(a);
            }
        }

        #[inline(always)]
        fn set_coeffs(&mut self, q: usize, c: &PairCoeffs) {
            let cs = [
                c.e_star,
                c.g_star,
                c.damp,
                c.friction,
                c.rolling_friction,
                c.rolling_damping,
                c.cohesion,
                c.kt_over_kn,
            ];
            for (a, x) in self.c.iter_mut().zip(cs) {
                a[q] = x;
            }
        }
    }

    /// A divisor that is replaced (by 1) in the lanes whose quotient is discarded, made opaque
    /// to the optimiser: without the barrier it may see that the quotient is only used where
    /// the original divisor stands and drop the replacement, so that a discarded lane divides
    /// by zero (a `FE_DIVBYZERO` or `FE_INVALID` flag, fatal to a host that traps them). The
    /// kept lanes divide by their own divisor, bit for bit.
    #[inline(always)]
    fn guarded(keep: [bool; LANES], x: &Ln) -> Ln {
        let mut d = [1.0; LANES];
        for l in 0..LANES {
            d[l] = sel(keep[l], x[l], 1.0);
        }
        core::hint::black_box(d)
    }

    /// Lane-wise [`super::reproject`] of `h` in place.
    #[inline(always)]
    fn reproject(h: &mut [Ln; 3], n: &[Ln; 3]) {
        let z = [0.0; LANES];
        let (mut m2, mut p, mut p2, mut pos) = (z, [z; 3], z, [false; LANES]);
        for l in 0..LANES {
            let (hx, hy, hz) = (h[0][l], h[1][l], h[2][l]);
            let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
            m2[l] = hx * hx + hy * hy + hz * hz;
            let hn = hx * nx + hy * ny + hz * nz;
            let px = hx - nx * hn;
            let py = hy - ny * hn;
            let pz = hz - nz * hn;
            p2[l] = px * px + py * py + pz * pz;
            pos[l] = p2[l] > 0.0;
            (p[0][l], p[1][l], p[2][l]) = (px, py, pz);
        }
        let den = guarded(pos, &p2);
        for l in 0..LANES {
            let keep = m2[l] == 0.0;
            let s = vsqrt(m2[l] / den[l]);
            for c in 0..3 {
                h[c][l] = sel(keep, h[c][l], sel(pos[l], p[c][l] * s, 0.0));
            }
        }
    }

    /// The part of `ω_i − ω_j` tangent to `n`, lane by lane (the rolling laws' input).
    #[inline(always)]
    fn spin_tangent(b: &Batch, n: &[Ln; 3]) -> [Ln; 3] {
        let mut t = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
            let wrx = b.wi[0][l] - b.wj[0][l];
            let wry = b.wi[1][l] - b.wj[1][l];
            let wrz = b.wi[2][l] - b.wj[2][l];
            let wn = wrx * nx + wry * ny + wrz * nz;
            (t[0][l], t[1][l], t[2][l]) = (wrx - nx * wn, wry - ny * wn, wrz - nz * wn);
        }
        t
    }

    /// The contact law on every lane of `b`: the IEEE operations of the scalar path
    /// (`World::pair_geom` + [`super::contact_force`]) in the same order, as stage loops without
    /// branches (the model's choices are taken once per stage), so that the compiler can run
    /// each stage on all lanes at once. Fills `f` (force on the owner), `ti`, `tj` (torques on
    /// owner and partner), `bad` (overlap beyond `lim` times the smaller radius) and the new
    /// history.
    #[inline(always)]
    fn compute(model: &ContactModel, b: &mut Batch, dt_hist: f64, lim: f64) {
        let z = [0.0; LANES];
        let (mut n, mut delta, mut d2, mut dist) = ([z; 3], z, z, z);
        let (mut ai, mut aj, mut vr, mut vn) = (z, z, [z; 3], z);
        let (mut rs, mut ms) = (z, z);
        let mut apart = [false; LANES];
        for l in 0..LANES {
            let (dx, dy, dz) = (b.d[0][l], b.d[1][l], b.d[2][l]);
            d2[l] = dx * dx + dy * dy + dz * dz;
            dist[l] = vsqrt(d2[l]);
            apart[l] = dist[l] > 0.0;
        }
        let dden = guarded(apart, &dist);
        for l in 0..LANES {
            let (dx, dy, dz) = (b.d[0][l], b.d[1][l], b.d[2][l]);
            let (ri, rj, mi, mj) = (b.ri[l], b.rj[l], b.mi[l], b.mj[l]);
            let sum = ri + rj;
            let ds = dist[l];
            let pos = apart[l];
            let inv = 1.0 / dden[l];
            let nx = sel(pos, dx * inv, 0.0);
            let ny = sel(pos, dy * inv, 0.0);
            let nz = sel(pos, dz * inv, 1.0);
            let de = sum - ds;
            let a = ri - 0.5 * de;
            let c = rj - 0.5 * de;
            b.bad[l] = de > lim * math::min(ri, rj);
            let (ax, ay, az) = (nx * a, ny * a, nz * a);
            let nc = -c;
            let (bx, by, bz) = (nx * nc, ny * nc, nz * nc);
            let (wix, wiy, wiz) = (b.wi[0][l], b.wi[1][l], b.wi[2][l]);
            let (wjx, wjy, wjz) = (b.wj[0][l], b.wj[1][l], b.wj[2][l]);
            let vix = b.vi[0][l] + (wiy * az - wiz * ay);
            let viy = b.vi[1][l] + (wiz * ax - wix * az);
            let viz = b.vi[2][l] + (wix * ay - wiy * ax);
            let vjx = b.vj[0][l] + (wjy * bz - wjz * by);
            let vjy = b.vj[1][l] + (wjz * bx - wjx * bz);
            let vjz = b.vj[2][l] + (wjx * by - wjy * bx);
            let (vrx, vry, vrz) = (vjx - vix, vjy - viy, vjz - viz);
            rs[l] = ri * rj / sum;
            ms[l] = mi * mj / (mi + mj);
            vn[l] = vrx * nx + vry * ny + vrz * nz;
            (n[0][l], n[1][l], n[2][l]) = (nx, ny, nz);
            (vr[0][l], vr[1][l], vr[2][l]) = (vrx, vry, vrz);
            (delta[l], ai[l], aj[l]) = (de, a, c);
        }
        let [es, gs, damp, fric, rf, rd, coh, ktkn] = &b.c;
        let (mut kn, mut gn, mut kt, mut gt) = (z, z, z, z);
        match model.normal {
            NormalModel::Hertz => {
                for l in 0..LANES {
                    let sq = vsqrt(math::max(0.0, rs[l] * delta[l]));
                    kn[l] = (4.0 / 3.0) * es[l] * sq;
                    let sn = 2.0 * es[l] * sq;
                    let st = 8.0 * gs[l] * sq;
                    gn[l] = damp[l] * vsqrt(sn * ms[l]);
                    gt[l] = damp[l] * vsqrt(st * ms[l]);
                    kt[l] = st;
                }
            }
            NormalModel::Hooke { stiffness } => {
                for l in 0..LANES {
                    let k = hooke_kn(stiffness, es[l], rs[l], ms[l]);
                    let t = ktkn[l] * k;
                    kn[l] = k;
                    kt[l] = t;
                    gn[l] = damp[l] * vsqrt(k * ms[l]);
                    gt[l] = damp[l] * vsqrt(t * ms[l]);
                }
            }
        }
        let clip = model.damping == Damping::Clipped;
        let mut fnm = z;
        let mut f = [z; 3];
        for l in 0..LANES {
            let x = kn[l] * delta[l] - gn[l] * vn[l];
            let m = sel(clip & (x < 0.0), 0.0, x);
            let nf = -m;
            fnm[l] = m;
            f[0][l] = n[0][l] * nf;
            f[1][l] = n[1][l] * nf;
            f[2][l] = n[2][l] * nf;
        }
        if model.cohesion == Cohesion::Sjkr {
            for l in 0..LANES {
                let (ri, rj) = (b.ri[l], b.rj[l]);
                let x = (d2[l] + ri * ri - rj * rj) / (2.0 * dden[l]);
                let area = sel(apart[l], math::PI * math::max(0.0, ri * ri - x * x), 0.0);
                let ca = coh[l] * area;
                f[0][l] += n[0][l] * ca;
                f[1][l] += n[1][l] * ca;
                f[2][l] += n[2][l] * ca;
            }
        }
        if model.tangential == Tangential::History {
            reproject(&mut b.ht, &n);
            let (mut x, mut t, mut ft2, mut cap) = ([z; 3], [z; 3], z, z);
            let (mut slide, mut kpos) = ([false; LANES], [false; LANES]);
            for l in 0..LANES {
                cap[l] = fric[l] * fnm[l].abs();
                let (nx, ny, nz, v) = (n[0][l], n[1][l], n[2][l], vn[l]);
                let vtx = vr[0][l] - nx * v;
                let vty = vr[1][l] - ny * v;
                let vtz = vr[2][l] - nz * v;
                let xx = b.ht[0][l] + vtx * dt_hist;
                let xy = b.ht[1][l] + vty * dt_hist;
                let xz = b.ht[2][l] + vtz * dt_hist;
                let tx = xx * kt[l] + vtx * gt[l];
                let ty = xy * kt[l] + vty * gt[l];
                let tz = xz * kt[l] + vtz * gt[l];
                ft2[l] = tx * tx + ty * ty + tz * tz;
                slide[l] = (ft2[l] > cap[l] * cap[l]) & (ft2[l] > 0.0);
                kpos[l] = kt[l] > 0.0;
                (x[0][l], x[1][l], x[2][l]) = (xx, xy, xz);
                (t[0][l], t[1][l], t[2][l]) = (tx, ty, tz);
            }
            let (fden, kden) = (guarded(slide, &ft2), guarded(kpos, &kt));
            for l in 0..LANES {
                let s = cap[l] / vsqrt(fden[l]);
                let ikt = 1.0 / kden[l];
                for c in 0..3 {
                    let sc = t[c][l] * s;
                    b.ht[c][l] = sel(slide[l], sc * ikt, x[c][l]);
                    f[c][l] += sel(slide[l], sc, t[c][l]);
                }
            }
        }
        let mut roll = [z; 3];
        match model.rolling {
            Rolling::None => {}
            Rolling::ConstantTorque => {
                let t = spin_tangent(b, &n);
                let (mut w2, mut on) = (z, [false; LANES]);
                for l in 0..LANES {
                    let (tx, ty, tz) = (t[0][l], t[1][l], t[2][l]);
                    w2[l] = tx * tx + ty * ty + tz * tz;
                    on[l] = w2[l] > 0.0;
                }
                let wden = guarded(on, &w2);
                for l in 0..LANES {
                    let coef = -rf[l] * rs[l] * fnm[l].abs() / vsqrt(wden[l]);
                    for c in 0..3 {
                        roll[c][l] = sel(on[l], t[c][l] * coef, 0.0);
                    }
                }
            }
            Rolling::ElasticPlastic => {
                reproject(&mut b.hr, &n);
                let t = spin_tangent(b, &n);
                let (mut m, mut m2, mut kr, mut mmax) = ([z; 3], z, z, z);
                let (mut over, mut cut) = ([false; LANES], [false; LANES]);
                for l in 0..LANES {
                    let (tx, ty, tz) = (t[0][l], t[1][l], t[2][l]);
                    let (f_r, r_s) = (rf[l], rs[l]);
                    kr[l] = 2.25 * kn[l] * f_r * f_r * r_s * r_s;
                    let kd = kr[l] * dt_hist;
                    let mx = b.hr[0][l] - tx * kd;
                    let my = b.hr[1][l] - ty * kd;
                    let mz = b.hr[2][l] - tz * kd;
                    mmax[l] = f_r * r_s * fnm[l].abs();
                    m2[l] = mx * mx + my * my + mz * mz;
                    over[l] = m2[l] > mmax[l] * mmax[l];
                    cut[l] = over[l] & (m2[l] > 0.0);
                    (m[0][l], m[1][l], m[2][l]) = (mx, my, mz);
                }
                let mden = guarded(cut, &m2);
                for l in 0..LANES {
                    let s = mmax[l] / vsqrt(mden[l]);
                    let (ri, rj) = (b.ri[l], b.rj[l]);
                    let ia = 1.4 * b.mi[l] * ri * ri;
                    let ib = 1.4 * b.mj[l] * rj * rj;
                    let i_roll = ia * ib / (ia + ib);
                    let ncr = -(rd[l] * 2.0 * vsqrt(i_roll * kr[l]));
                    for c in 0..3 {
                        let mc = sel(cut[l], m[c][l] * s, m[c][l]);
                        b.hr[c][l] = mc;
                        // `+ 0.0`, as `mk + damping` with no damping in `contact_force` (−0
                        // becomes +0).
                        roll[c][l] = sel(over[l], mc + 0.0, mc + t[c][l] * ncr);
                    }
                }
            }
        }
        for l in 0..LANES {
            // Contacts with δ <= 0 (possible only by rounding) give nothing and forget their
            // history, as in `contact_force` (the torques then come out as signed zeros).
            let gone = delta[l] <= 0.0;
            let fx = sel(gone, 0.0, f[0][l]);
            let fy = sel(gone, 0.0, f[1][l]);
            let fz = sel(gone, 0.0, f[2][l]);
            let rx = sel(gone, 0.0, roll[0][l]);
            let ry = sel(gone, 0.0, roll[1][l]);
            let rz = sel(gone, 0.0, roll[2][l]);
            for c in 0..3 {
                b.ht[c][l] = sel(gone, 0.0, b.ht[c][l]);
                b.hr[c][l] = sel(gone, 0.0, b.hr[c][l]);
            }
            let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
            // n × F.
            let cx = ny * fz - nz * fy;
            let cy = nz * fx - nx * fz;
            let cz = nx * fy - ny * fx;
            let (a, c) = (ai[l], aj[l]);
            (b.f[0][l], b.f[1][l], b.f[2][l]) = (fx, fy, fz);
            (b.ti[0][l], b.ti[1][l], b.ti[2][l]) = (cx * a + rx, cy * a + ry, cz * a + rz);
            (b.tj[0][l], b.tj[1][l], b.tj[2][l]) = (cx * c - rx, cy * c - ry, cz * c - rz);
        }
    }

    /// Where [`flush`] puts a batch's results.
    struct Sink<'a, 'b> {
        force: &'a mut [V3],
        torque: &'a mut [V3],
        spill: &'a mut [Spill],
        hist: &'a mut [f64],
        stride: usize,
        hl: usize,
        ro: usize,
        tang: bool,
        epsd: bool,
        model: &'b ContactModel,
        dt_hist: f64,
        lim: f64,
    }

    /// Evaluate the queued contacts and add them, in queue (= pair) order: the force and the
    /// owner's torque to the owner, then the negative force and the partner's torque to the
    /// partner or to the contact's spill entry; the new history to the contact's slot.
    #[inline(always)]
    fn flush(b: &mut Batch, s: &mut Sink, bad: &mut u32) {
        if b.n == 0 {
            return;
        }
        b.pad();
        compute(s.model, b, s.dt_hist, s.lim);
        let nb = s.force.len();
        for q in 0..b.n {
            if b.bad[q] {
                *bad = (*bad).min(b.k[q]);
            }
            let w = b.w[q] as usize;
            let h = &mut s.hist[w * s.stride..w * s.stride + s.hl];
            if s.tang {
                h[0] = b.ht[0][q];
                h[1] = b.ht[1][q];
                h[2] = b.ht[2][q];
            }
            if s.epsd {
                let ro = s.ro;
                h[ro] = b.hr[0][q];
                h[ro + 1] = b.hr[1][q];
                h[ro + 2] = b.hr[2][q];
            }
            let f = V3::new(b.f[0][q], b.f[1][q], b.f[2][q]);
            let ti = V3::new(b.ti[0][q], b.ti[1][q], b.ti[2][q]);
            let tj = V3::new(b.tj[0][q], b.tj[1][q], b.tj[2][q]);
            let li = (b.li[q] as usize).min(nb - 1);
            s.force[li] += f;
            s.torque[li] += ti;
            let to = b.to[q] as usize;
            if b.ext[q] {
                if let Some(e) = s.spill.get_mut(to) {
                    *e = Spill { f, t: tj };
                }
            } else {
                let lj = to.min(nb - 1);
                s.force[lj] -= f;
                s.torque[lj] += tj;
            }
        }
        b.n = 0;
    }

    /// [`pair_block_impl`], compiled for the best instruction set up to `isa` that the processor
    /// supports (the same bits on each: see [`crate::simd`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn pair_block(
        isa: Isa,
        model: &ContactModel,
        p: &PairInputs,
        k0: usize,
        k1: usize,
        out: BlockOut,
        h: (&mut [f64], &mut [u64], usize),
        cur: &mut Cursor,
        stride: usize,
        dt_hist: f64,
        lim: f64,
    ) {
        crate::simd::dispatch(
            isa,
            #[inline(always)]
            || pair_block_impl(model, p, k0, k1, out, h, cur, stride, dt_hist, lim),
        )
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
    /// (`cur.stopped`) and resumes from `cur` once its region has grown.
    /// `cur.bad` is the lowest pair index whose overlap exceeds `lim` times the smaller radius
    /// (`u32::MAX` for none).
    ///
    /// The pairs are screened row by row (one owner particle at a time); each contact is
    /// queued, with its inputs and the old history it reads, into a batch of [`LANES`]
    /// contacts, and a full batch is evaluated at once ([`compute`]) and added to the forces in
    /// queue order ([`flush`]). Queue order is pair order, so every particle's force and torque
    /// receive the same additions in the same order as one contact at a time would give them.
    /// A slot is written only after it has been read (a contact's write slot is never past its
    /// read slot, and later contacts read further on), so deferring the writes to the batch's
    /// evaluation changes nothing.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair_block_impl(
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
        let (spill_len, sbits) = (out.spill.len(), out.sbits);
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
        let mut b = Batch::new(p.materials.coeffs(0, 0));
        let mut s = Sink {
            force: out.force,
            torque: out.torque,
            spill: out.spill,
            hist,
            stride,
            hl,
            ro,
            tang,
            epsd,
            model,
            dt_hist,
            lim,
        };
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
                if ext && ws >= spill_len {
                    // No spill entry left for this contact: stop before it.
                    flush(&mut b, &mut s, &mut bad);
                    *cur = Cursor::at([k, li, w, r, e, sl, ws], bad, true);
                    cur.spill_full = true;
                    return;
                }
                if !old && ((w == r && r < e) || w >= cap) {
                    // A new contact whose slot would overwrite an unread one (or lie beyond
                    // the region): move the unread slots to the end of the region, or stop.
                    if w < cap && e < cap {
                        let u = e - r;
                        s.hist
                            .copy_within(r * stride..e * stride, (cap - u) * stride);
                        (r, e) = (cap - u, cap);
                    } else {
                        flush(&mut b, &mut s, &mut bad);
                        *cur = Cursor::at([k, li, w, r, e, sl, ws], bad, true);
                        return;
                    }
                }
                *word |= 1u64 << (rel % 64);
                let q = b.n;
                if !uniform {
                    b.set_coeffs(q, p.materials.coeffs(material[i], material[j]));
                }
                let (mut ht, mut hr) = ([0.0; 3], [0.0; 3]);
                if old {
                    let h = &s.hist[r * stride..r * stride + hl];
                    if tang {
                        ht = [h[0], h[1], h[2]];
                    }
                    if epsd {
                        hr = [h[ro], h[ro + 1], h[ro + 2]];
                    }
                    r += 1;
                }
                let (vj, wj) = (vel[j], omega[j]);
                for c in 0..3 {
                    b.ht[c][q] = ht[c];
                    b.hr[c][q] = hr[c];
                }
                (b.d[0][q], b.d[1][q], b.d[2][q]) = (d.x, d.y, d.z);
                (b.ri[q], b.rj[q], b.mi[q], b.mj[q]) = (ri, rj, mi, mass[j]);
                (b.vi[0][q], b.vi[1][q], b.vi[2][q]) = (vi.x, vi.y, vi.z);
                (b.vj[0][q], b.vj[1][q], b.vj[2][q]) = (vj.x, vj.y, vj.z);
                (b.wi[0][q], b.wi[1][q], b.wi[2][q]) = (wi.x, wi.y, wi.z);
                (b.wj[0][q], b.wj[1][q], b.wj[2][q]) = (wj.x, wj.y, wj.z);
                b.k[q] = k as u32;
                b.li[q] = li as u32;
                b.w[q] = w as u32;
                b.ext[q] = ext;
                b.to[q] = if ext { ws as u32 } else { lj as u32 };
                if ext {
                    ws += 1;
                    if let Some(x) = sbits.get_mut(sl / 64) {
                        *x |= 1u64 << (sl % 64);
                    }
                }
                w += 1;
                b.n = q + 1;
                if b.n == LANES {
                    flush(&mut b, &mut s, &mut bad);
                }
            }
        }
        flush(&mut b, &mut s, &mut bad);
        *cur = Cursor::at([k1, nb, w, r, e, next_slot, ws], bad, false);
    }
}
