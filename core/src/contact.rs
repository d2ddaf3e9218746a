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

/// The particle-particle kernel in lanes: the contacts of a chunk of the pair list are gathered,
/// [`lanes::BATCH`] at a time, into structure-of-arrays batches of fixed width, and each stage of
/// the contact law is a branch-free loop over the batch that the compiler turns into SIMD
/// instructions (every branch of [`contact_force`] becomes a lane-wise select). Each lane performs
/// exactly the IEEE operations of the scalar path (`pair_geom` + [`contact_force`]), in the same
/// order and without fused multiply-add, so the results are bit-identical to the scalar kernel
/// whatever the vector width or instruction set. Spare lanes of the last batch repeat a real
/// contact and store nothing.
pub(crate) mod lanes {
    use super::{hooke_kn, Cohesion, ContactModel, Damping, NormalModel, Rolling, Tangential};
    use crate::material::MaterialTable;
    use crate::math;
    use crate::par::CONTACT_CHUNK;
    use crate::vec3::V3;
    use crate::world::Spill;

    /// Contacts per batch.
    pub(crate) const BATCH: usize = 64;
    type A = [f64; BATCH];

    /// Correctly rounded square root (IEEE 754), in a form the vectoriser can widen: with `std`
    /// the `llvm.sqrt` intrinsic, otherwise the math backend's (the same bits either way).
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
        pub(crate) pair_i: &'a [u32],
        pub(crate) pair_j: &'a [u32],
        pub(crate) pos: &'a [V3],
        pub(crate) vel: &'a [V3],
        pub(crate) omega: &'a [V3],
        pub(crate) radius: &'a [f64],
        pub(crate) mass: &'a [f64],
        pub(crate) material: &'a [u32],
        pub(crate) materials: &'a MaterialTable,
    }

    /// One batch in structure-of-arrays form: gathered inputs, then the intermediate values of
    /// each stage.
    struct Batch {
        d: [A; 3],
        ri: A,
        rj: A,
        mi: A,
        mj: A,
        vi: [A; 3],
        vj: [A; 3],
        wi: [A; 3],
        wj: [A; 3],
        ht: [A; 3],
        hr: [A; 3],
        e_star: A,
        g_star: A,
        damp: A,
        fric: A,
        rf: A,
        rd: A,
        coh: A,
        ktkn: A,
        // Stages.
        n: [A; 3],
        dist: A,
        d2: A,
        delta: A,
        r_star: A,
        m_star: A,
        ai: A,
        aj: A,
        vr: [A; 3],
        vn: A,
        kn: A,
        gn: A,
        kt: A,
        gt: A,
        fn_mag: A,
        f: [A; 3],
        roll: [A; 3],
        bad: [bool; BATCH],
    }

    const Z: A = [0.0; BATCH];
    const Z3: [A; 3] = [Z; 3];

    impl Batch {
        fn new() -> Batch {
            Batch {
                d: Z3,
                ri: Z,
                rj: Z,
                mi: Z,
                mj: Z,
                vi: Z3,
                vj: Z3,
                wi: Z3,
                wj: Z3,
                ht: Z3,
                hr: Z3,
                e_star: Z,
                g_star: Z,
                damp: Z,
                fric: Z,
                rf: Z,
                rd: Z,
                coh: Z,
                ktkn: Z,
                n: Z3,
                dist: Z,
                d2: Z,
                delta: Z,
                r_star: Z,
                m_star: Z,
                ai: Z,
                aj: Z,
                vr: Z3,
                vn: Z,
                kn: Z,
                gn: Z,
                kt: Z,
                gt: Z,
                fn_mag: Z,
                f: Z3,
                roll: Z3,
                bad: [false; BATCH],
            }
        }
    }

    /// Lane-wise [`super::reproject`] of `h` in place.
    #[inline(always)]
    fn reproject(h: &mut [A; 3], n: &[A; 3]) {
        for l in 0..BATCH {
            let (hx, hy, hz) = (h[0][l], h[1][l], h[2][l]);
            let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
            let m2 = hx * hx + hy * hy + hz * hz;
            let hn = hx * nx + hy * ny + hz * nz;
            let px = hx - nx * hn;
            let py = hy - ny * hn;
            let pz = hz - nz * hn;
            let p2 = px * px + py * py + pz * pz;
            let keep = m2 == 0.0;
            let pos = p2 > 0.0;
            // The divisor is replaced where the quotient is discarded, so that no lane raises
            // an invalid-operation or division-by-zero flag (hosts may trap them).
            let s = vsqrt(m2 / sel(pos, p2, 1.0));
            h[0][l] = sel(keep, hx, sel(pos, px * s, 0.0));
            h[1][l] = sel(keep, hy, sel(pos, py * s, 0.0));
            h[2][l] = sel(keep, hz, sel(pos, pz * s, 0.0));
        }
    }

    /// What one particle block of the pair pass writes: the forces and torques of its
    /// particles `p0..p0 + force.len()` (already holding their base loads), and the block's
    /// spill slots (one per list pair whose partner lies outside the block, in pair order).
    pub(crate) struct BlockOut<'a> {
        pub(crate) p0: usize,
        pub(crate) force: &'a mut [V3],
        pub(crate) torque: &'a mut [V3],
        pub(crate) spill: &'a mut [Spill],
    }

    /// Evaluate the pairs `k0..k1` (the rows of one particle block, see [`BlockOut`]) and add
    /// each contact's force and torques to its two particles in pair order: directly where the
    /// particle is in the block, into the pair's spill slot (force on the owner, torque on the
    /// partner) where the partner is not. Pairs not in contact add nothing, forget their history
    /// and leave a zero spill slot. History is advanced by `dt_hist` in `hist` (the block's rows,
    /// `stride` values per pair). Returns the lowest pair index whose overlap exceeds `lim`
    /// times the smaller radius (`u32::MAX` for none).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn pair_block(
        model: &ContactModel,
        p: &PairInputs,
        k0: usize,
        k1: usize,
        out: BlockOut,
        hist: &mut [f64],
        stride: usize,
        dt_hist: f64,
        lim: f64,
    ) -> u32 {
        let hl = model.history_len();
        let ro = model.rolling_offset();
        let tang = model.tangential == Tangential::History;
        let epsd = model.rolling == Rolling::ElasticPlastic;
        let mut bad = u32::MAX;
        // All particle arrays cut to the same length, and indices clamped into it (they always
        // are in range: the lists are built and checked that way), so that the loads below
        // need no bounds checks.
        let np = p.pos.len();
        if np == 0 || k1 <= k0 {
            return bad;
        }
        let last = np - 1;
        let (pos, vel, omega) = (p.pos, &p.vel[..np], &p.omega[..np]);
        let (radius, mass, material) = (&p.radius[..np], &p.mass[..np], &p.material[..np]);
        let (p0, nb) = (out.p0, out.force.len());
        let (force, torque, spill) = (out.force, out.torque, out.spill);
        let nk = k1 - k0;
        let hist = &mut hist[..nk * stride];
        let mut b = Batch::new();
        // One material (the common case): the pair coefficients are the same for every lane.
        let uniform = p.materials.len() == 1;
        if uniform {
            let c = p.materials.coeffs(0, 0);
            b.e_star = [c.e_star; BATCH];
            b.g_star = [c.g_star; BATCH];
            b.damp = [c.damp; BATCH];
            b.fric = [c.friction; BATCH];
            b.rf = [c.rolling_friction; BATCH];
            b.rd = [c.rolling_damping; BATCH];
            b.coh = [c.cohesion; BATCH];
            b.ktkn = [c.kt_over_kn; BATCH];
        }
        // Contacts queued for the batches: list offset from `k0`, and spill slot (or NO_SLOT).
        const NO_SLOT: u32 = u32::MAX;
        let mut idx = [0u32; CONTACT_CHUNK + 1];
        let mut slot = [NO_SLOT; CONTACT_CHUNK + 1];
        let mut next_slot = 0usize;
        // Slots of pairs not in contact must read as zero in the gather pass.
        spill.fill(Spill::default());
        let mut s0 = k0;
        while s0 < k1 {
            let s1 = k1.min(s0 + CONTACT_CHUNK);
            // Screen (branch-free: contact or not is a coin toss in a dense bed): pairs not in
            // contact get zero history (their spill slots were zeroed with the block's); every
            // pair is written to the queue and only pairs in contact advance it.
            let mut m = 0usize;
            for k in s0..s1 {
                let l = k - k0;
                let i = (p.pair_i[k] as usize).min(last);
                let j = (p.pair_j[k] as usize).min(last);
                let ext = j.wrapping_sub(p0) >= nb;
                let sl = next_slot;
                next_slot += ext as usize;
                let d = pos[j] - pos[i];
                let sum = radius[i] + radius[j];
                let touch = d.norm2() < sum * sum;
                for x in hist[l * stride..l * stride + hl].iter_mut() {
                    *x = sel(touch, *x, 0.0);
                }
                idx[m] = l as u32;
                slot[m] = if ext { sl as u32 } else { NO_SLOT };
                m += touch as usize;
            }
            let mut g = 0;
            while g < m {
                let cnt = BATCH.min(m - g);
                // Gather (spare lanes repeat the batch's last contact).
                for q in 0..BATCH {
                    let l = (idx[g + q.min(cnt - 1)] as usize).min(nk - 1);
                    let k = k0 + l;
                    let i = (p.pair_i[k] as usize).min(last);
                    let j = (p.pair_j[k] as usize).min(last);
                    let (xi, xj) = (pos[i], pos[j]);
                    b.d[0][q] = xj.x - xi.x;
                    b.d[1][q] = xj.y - xi.y;
                    b.d[2][q] = xj.z - xi.z;
                    b.ri[q] = radius[i];
                    b.rj[q] = radius[j];
                    b.mi[q] = mass[i];
                    b.mj[q] = mass[j];
                    let (vi, vj, wi, wj) = (vel[i], vel[j], omega[i], omega[j]);
                    b.vi[0][q] = vi.x;
                    b.vi[1][q] = vi.y;
                    b.vi[2][q] = vi.z;
                    b.vj[0][q] = vj.x;
                    b.vj[1][q] = vj.y;
                    b.vj[2][q] = vj.z;
                    b.wi[0][q] = wi.x;
                    b.wi[1][q] = wi.y;
                    b.wi[2][q] = wi.z;
                    b.wj[0][q] = wj.x;
                    b.wj[1][q] = wj.y;
                    b.wj[2][q] = wj.z;
                    if !uniform {
                        let c = p.materials.coeffs(material[i], material[j]);
                        b.e_star[q] = c.e_star;
                        b.g_star[q] = c.g_star;
                        b.damp[q] = c.damp;
                        b.fric[q] = c.friction;
                        b.rf[q] = c.rolling_friction;
                        b.rd[q] = c.rolling_damping;
                        b.coh[q] = c.cohesion;
                        b.ktkn[q] = c.kt_over_kn;
                    }
                    if tang {
                        let h = &hist[l * stride..l * stride + 3];
                        b.ht[0][q] = h[0];
                        b.ht[1][q] = h[1];
                        b.ht[2][q] = h[2];
                    }
                    if epsd {
                        let h = &hist[l * stride + ro..l * stride + ro + 3];
                        b.hr[0][q] = h[0];
                        b.hr[1][q] = h[1];
                        b.hr[2][q] = h[2];
                    }
                }
                compute(model, &mut b, dt_hist, lim);
                // Scatter, in pair order.
                for q in 0..cnt {
                    let l = (idx[g + q] as usize).min(nk - 1);
                    let k = k0 + l;
                    if b.bad[q] {
                        bad = bad.min(k as u32);
                    }
                    let (ai, aj) = (b.ai[q], b.aj[q]);
                    let (nx, ny, nz) = (b.n[0][q], b.n[1][q], b.n[2][q]);
                    let (mut fx, mut fy, mut fz) = (b.f[0][q], b.f[1][q], b.f[2][q]);
                    let (mut rx, mut ry, mut rz) = (b.roll[0][q], b.roll[1][q], b.roll[2][q]);
                    // Contacts with δ <= 0 (possible only by rounding) give nothing and forget
                    // their history, as in `contact_force`.
                    if b.delta[q] <= 0.0 {
                        (fx, fy, fz, rx, ry, rz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                        for c in 0..3 {
                            b.ht[c][q] = 0.0;
                            b.hr[c][q] = 0.0;
                        }
                    }
                    // n × F.
                    let cx = ny * fz - nz * fy;
                    let cy = nz * fx - nx * fz;
                    let cz = nx * fy - ny * fx;
                    let f = V3::new(fx, fy, fz);
                    let ti = V3::new(cx * ai + rx, cy * ai + ry, cz * ai + rz);
                    let tj = V3::new(cx * aj - rx, cy * aj - ry, cz * aj - rz);
                    let li = (p.pair_i[k] as usize).wrapping_sub(p0).min(nb - 1);
                    force[li] += f;
                    torque[li] += ti;
                    let sl = slot[g + q];
                    if sl == NO_SLOT {
                        let lj = (p.pair_j[k] as usize).wrapping_sub(p0).min(nb - 1);
                        force[lj] -= f;
                        torque[lj] += tj;
                    } else if let Some(s) = spill.get_mut(sl as usize) {
                        *s = Spill { f, t: tj };
                    }
                    let h = &mut hist[l * stride..l * stride + hl];
                    if tang {
                        h[0] = b.ht[0][q];
                        h[1] = b.ht[1][q];
                        h[2] = b.ht[2][q];
                    }
                    if epsd {
                        h[ro] = b.hr[0][q];
                        h[ro + 1] = b.hr[1][q];
                        h[ro + 2] = b.hr[2][q];
                    }
                }
                g += BATCH;
            }
            s0 = s1;
        }
        bad
    }

    /// The contact law on a gathered batch: geometry, stiffness, normal force, cohesion,
    /// tangential and rolling history (the rounding-only δ <= 0 lanes are zeroed when stored).
    #[inline(never)]
    fn compute(model: &ContactModel, b: &mut Batch, dt_hist: f64, lim: f64) {
        // Geometry and contact-point velocities (pair_geom and the pair loop).
        for l in 0..BATCH {
            let (dx, dy, dz) = (b.d[0][l], b.d[1][l], b.d[2][l]);
            let (ri, rj, mi, mj) = (b.ri[l], b.rj[l], b.mi[l], b.mj[l]);
            let sum = ri + rj;
            let d2 = dx * dx + dy * dy + dz * dz;
            let dist = vsqrt(d2);
            let pos = dist > 0.0;
            // Divisors and square-root arguments are replaced (by 1 or 0) in the lanes whose
            // result is discarded by a select, here and below: no lane may raise an invalid or
            // division-by-zero flag, since hosts such as OpenFOAM trap them (SIGFPE). The kept
            // lanes compute exactly what they did before.
            let inv = 1.0 / sel(pos, dist, 1.0);
            let nx = sel(pos, dx * inv, 0.0);
            let ny = sel(pos, dy * inv, 0.0);
            let nz = sel(pos, dz * inv, 1.0);
            let delta = sum - dist;
            let ai = ri - 0.5 * delta;
            let aj = rj - 0.5 * delta;
            b.bad[l] = delta > lim * math::min(ri, rj);
            // v_i + ω_i × (n a_i), v_j + ω_j × (n (−a_j)).
            let (ax, ay, az) = (nx * ai, ny * ai, nz * ai);
            let naj = -aj;
            let (bx, by, bz) = (nx * naj, ny * naj, nz * naj);
            let (wix, wiy, wiz) = (b.wi[0][l], b.wi[1][l], b.wi[2][l]);
            let (wjx, wjy, wjz) = (b.wj[0][l], b.wj[1][l], b.wj[2][l]);
            let vix = b.vi[0][l] + (wiy * az - wiz * ay);
            let viy = b.vi[1][l] + (wiz * ax - wix * az);
            let viz = b.vi[2][l] + (wix * ay - wiy * ax);
            let vjx = b.vj[0][l] + (wjy * bz - wjz * by);
            let vjy = b.vj[1][l] + (wjz * bx - wjx * bz);
            let vjz = b.vj[2][l] + (wjx * by - wjy * bx);
            let (vrx, vry, vrz) = (vjx - vix, vjy - viy, vjz - viz);
            b.n[0][l] = nx;
            b.n[1][l] = ny;
            b.n[2][l] = nz;
            b.dist[l] = dist;
            b.d2[l] = d2;
            b.delta[l] = delta;
            b.r_star[l] = ri * rj / sum;
            b.m_star[l] = mi * mj / (mi + mj);
            b.ai[l] = ai;
            b.aj[l] = aj;
            b.vr[0][l] = vrx;
            b.vr[1][l] = vry;
            b.vr[2][l] = vrz;
            b.vn[l] = vrx * nx + vry * ny + vrz * nz;
        }
        // Stiffness and damping coefficients.
        match model.normal {
            NormalModel::Hertz => {
                for l in 0..BATCH {
                    // δ <= 0 only by rounding (such lanes are zeroed when stored).
                    let sq = vsqrt(math::max(0.0, b.r_star[l] * b.delta[l]));
                    let es = b.e_star[l];
                    b.kn[l] = (4.0 / 3.0) * es * sq;
                    let sn = 2.0 * es * sq;
                    let st = 8.0 * b.g_star[l] * sq;
                    b.gn[l] = b.damp[l] * vsqrt(sn * b.m_star[l]);
                    b.gt[l] = b.damp[l] * vsqrt(st * b.m_star[l]);
                    b.kt[l] = st;
                }
            }
            NormalModel::Hooke { stiffness } => {
                for l in 0..BATCH {
                    b.kn[l] = hooke_kn(stiffness, b.e_star[l], b.r_star[l], b.m_star[l]);
                }
                for l in 0..BATCH {
                    let kn = b.kn[l];
                    let kt = b.ktkn[l] * kn;
                    b.kt[l] = kt;
                    b.gn[l] = b.damp[l] * vsqrt(kn * b.m_star[l]);
                    b.gt[l] = b.damp[l] * vsqrt(kt * b.m_star[l]);
                }
            }
        }
        // Normal force.
        let clipped = model.damping == Damping::Clipped;
        for l in 0..BATCH {
            let f = b.kn[l] * b.delta[l] - b.gn[l] * b.vn[l];
            let f = if clipped && f < 0.0 { 0.0 } else { f };
            b.fn_mag[l] = f;
            let nf = -f;
            b.f[0][l] = b.n[0][l] * nf;
            b.f[1][l] = b.n[1][l] * nf;
            b.f[2][l] = b.n[2][l] * nf;
        }
        if model.cohesion == Cohesion::Sjkr {
            for l in 0..BATCH {
                let (ri, rj, dist) = (b.ri[l], b.rj[l], b.dist[l]);
                let x = (b.d2[l] + ri * ri - rj * rj) / (2.0 * sel(dist > 0.0, dist, 1.0));
                let area = sel(dist > 0.0, math::PI * math::max(0.0, ri * ri - x * x), 0.0);
                let ca = b.coh[l] * area;
                b.f[0][l] += b.n[0][l] * ca;
                b.f[1][l] += b.n[1][l] * ca;
                b.f[2][l] += b.n[2][l] * ca;
            }
        }
        // Tangential spring-dashpot with history, capped at μ|F_n|.
        if model.tangential == Tangential::History {
            reproject(&mut b.ht, &b.n);
            for l in 0..BATCH {
                let (nx, ny, nz) = (b.n[0][l], b.n[1][l], b.n[2][l]);
                let vn = b.vn[l];
                let cap = b.fric[l] * b.fn_mag[l].abs();
                let vtx = b.vr[0][l] - nx * vn;
                let vty = b.vr[1][l] - ny * vn;
                let vtz = b.vr[2][l] - nz * vn;
                let xx = b.ht[0][l] + vtx * dt_hist;
                let xy = b.ht[1][l] + vty * dt_hist;
                let xz = b.ht[2][l] + vtz * dt_hist;
                let (kt, gt) = (b.kt[l], b.gt[l]);
                let fx = xx * kt + vtx * gt;
                let fy = xy * kt + vty * gt;
                let fz = xz * kt + vtz * gt;
                let ft2 = fx * fx + fy * fy + fz * fz;
                let slide = ft2 > cap * cap && ft2 > 0.0;
                let s = cap / vsqrt(sel(slide, ft2, 1.0));
                let ikt = 1.0 / sel(kt > 0.0, kt, 1.0);
                let (sx, sy, sz) = (fx * s, fy * s, fz * s);
                let fx = sel(slide, sx, fx);
                let fy = sel(slide, sy, fy);
                let fz = sel(slide, sz, fz);
                b.ht[0][l] = sel(slide, fx * ikt, xx);
                b.ht[1][l] = sel(slide, fy * ikt, xy);
                b.ht[2][l] = sel(slide, fz * ikt, xz);
                b.f[0][l] += fx;
                b.f[1][l] += fy;
                b.f[2][l] += fz;
            }
        }
        // Rolling resistance (tangential part of ω_i − ω_j).
        match model.rolling {
            Rolling::None => {
                b.roll = Z3;
            }
            Rolling::ConstantTorque => {
                for l in 0..BATCH {
                    let (nx, ny, nz) = (b.n[0][l], b.n[1][l], b.n[2][l]);
                    let wrx = b.wi[0][l] - b.wj[0][l];
                    let wry = b.wi[1][l] - b.wj[1][l];
                    let wrz = b.wi[2][l] - b.wj[2][l];
                    let wn = wrx * nx + wry * ny + wrz * nz;
                    let (tx, ty, tz) = (wrx - nx * wn, wry - ny * wn, wrz - nz * wn);
                    let w2 = tx * tx + ty * ty + tz * tz;
                    let on = w2 > 0.0;
                    let coef = -b.rf[l] * b.r_star[l] * b.fn_mag[l].abs() / vsqrt(sel(on, w2, 1.0));
                    b.roll[0][l] = sel(on, tx * coef, 0.0);
                    b.roll[1][l] = sel(on, ty * coef, 0.0);
                    b.roll[2][l] = sel(on, tz * coef, 0.0);
                }
            }
            Rolling::ElasticPlastic => {
                reproject(&mut b.hr, &b.n);
                for l in 0..BATCH {
                    let (nx, ny, nz) = (b.n[0][l], b.n[1][l], b.n[2][l]);
                    let wrx = b.wi[0][l] - b.wj[0][l];
                    let wry = b.wi[1][l] - b.wj[1][l];
                    let wrz = b.wi[2][l] - b.wj[2][l];
                    let wn = wrx * nx + wry * ny + wrz * nz;
                    let (tx, ty, tz) = (wrx - nx * wn, wry - ny * wn, wrz - nz * wn);
                    let (rf, rs) = (b.rf[l], b.r_star[l]);
                    let kr = 2.25 * b.kn[l] * rf * rf * rs * rs;
                    let kd = kr * dt_hist;
                    let mx = b.hr[0][l] - tx * kd;
                    let my = b.hr[1][l] - ty * kd;
                    let mz = b.hr[2][l] - tz * kd;
                    let mmax = rf * rs * b.fn_mag[l].abs();
                    let m2 = mx * mx + my * my + mz * mz;
                    let over = m2 > mmax * mmax;
                    let sc = over && m2 > 0.0;
                    let s = mmax / vsqrt(sel(sc, m2, 1.0));
                    let (ri, rj, mi, mj) = (b.ri[l], b.rj[l], b.mi[l], b.mj[l]);
                    let ia = 1.4 * mi * ri * ri;
                    let ib = 1.4 * mj * rj * rj;
                    let i_roll = ia * ib / (ia + ib);
                    let cr = b.rd[l] * 2.0 * vsqrt(i_roll * kr);
                    let ncr = -cr;
                    let mx = sel(sc, mx * s, mx);
                    let my = sel(sc, my * s, my);
                    let mz = sel(sc, mz * s, mz);
                    b.hr[0][l] = mx;
                    b.hr[1][l] = my;
                    b.hr[2][l] = mz;
                    b.roll[0][l] = mx + sel(over, 0.0, tx * ncr);
                    b.roll[1][l] = my + sel(over, 0.0, ty * ncr);
                    b.roll[2][l] = mz + sel(over, 0.0, tz * ncr);
                }
            }
        }
    }
}
