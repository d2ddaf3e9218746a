//! Materials (per-material table) and pair properties (per-pair table), with the mixing rules.
//!
//! * Per material: Young's modulus `E`, Poisson ratio `ν`, density `ρ` (or `rigid`, for walls).
//! * Per pair of materials: restitution `e`, sliding friction `μ`, rolling friction `μ_r`,
//!   rolling damping ratio `η_r` (elastic-plastic rolling only), cohesion energy density `k_c`.
//!
//! Mixing: elastic constants always combine as
//! `E* = 1/[(1−ν1²)/E1 + (1−ν2²)/E2]` and `G* = 1/[2(2−ν1)(1+ν1)/E1 + 2(2−ν2)(1+ν2)/E2]`
//! (a rigid material contributes zero compliance). Pair properties are never mixed from
//! per-material values: each pair takes its own entry of the pair table, or the table's default
//! entry when the pair was not set. The table is symmetric: setting (a, b) sets (b, a).

use crate::contact::{ContactModel, NormalModel};
use crate::error::{in_range, positive, CapacityKind, Error, Result};
use crate::math;
use alloc::vec::Vec;

/// An elastic material.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Material {
    /// Young's modulus E in Pa.
    pub youngs_modulus: f64,
    /// Poisson ratio ν, in (-1, 0.5).
    pub poisson_ratio: f64,
    /// Density ρ in kg/m³ (particles need it; walls ignore it).
    pub density: f64,
    /// A rigid material (E → ∞): zero compliance in E* and G*. For walls.
    pub rigid: bool,
}

impl Material {
    /// A deformable material; checked by [`Material::validate`] when added to a world.
    pub fn new(youngs_modulus: f64, poisson_ratio: f64, density: f64) -> Material {
        Material {
            youngs_modulus,
            poisson_ratio,
            density,
            rigid: false,
        }
    }
    /// A rigid wall material (E → ∞: zero compliance). The stored modulus is `f64::MAX` so that
    /// the value stays finite in checkpoints; only the `rigid` flag is used.
    pub fn rigid() -> Material {
        Material {
            youngs_modulus: f64::MAX,
            poisson_ratio: 0.25,
            density: 1.0,
            rigid: true,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if !self.rigid {
            positive("Young's modulus", self.youngs_modulus)?;
        }
        in_range(
            "Poisson ratio",
            self.poisson_ratio,
            -0.999,
            0.4999,
            "-1 < nu < 0.5",
        )?;
        positive("density", self.density)?;
        Ok(())
    }

    /// Normal compliance (1−ν²)/E (0 when rigid).
    pub fn compliance_normal(&self) -> f64 {
        if self.rigid {
            0.0
        } else {
            (1.0 - self.poisson_ratio * self.poisson_ratio) / self.youngs_modulus
        }
    }
    /// Tangential compliance 2(2−ν)(1+ν)/E (0 when rigid).
    pub fn compliance_tangential(&self) -> f64 {
        if self.rigid {
            0.0
        } else {
            2.0 * (2.0 - self.poisson_ratio) * (1.0 + self.poisson_ratio) / self.youngs_modulus
        }
    }
    /// Shear modulus G = E/(2(1+ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
}

/// Properties of a pair of materials.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PairProps {
    /// Coefficient of restitution e in [0, 1].
    pub restitution: f64,
    /// Sliding (Coulomb) friction μ ≥ 0.
    pub friction: f64,
    /// Rolling friction μ_r ≥ 0 (dimensionless; torque = μ_r R* F_n).
    pub rolling_friction: f64,
    /// Rolling viscous damping ratio η_r in [0, 1] (elastic-plastic rolling only; Ai et al. 0.3).
    pub rolling_damping: f64,
    /// Cohesion energy density k_c ≥ 0 in J/m³ (simplified JKR: F = k_c · contact area).
    pub cohesion: f64,
}

impl Default for PairProps {
    fn default() -> Self {
        PairProps {
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.0,
            rolling_damping: 0.3,
            cohesion: 0.0,
        }
    }
}

impl PairProps {
    pub fn validate(&self) -> Result<()> {
        in_range("restitution", self.restitution, 0.0, 1.0, "0 <= e <= 1")?;
        in_range("friction", self.friction, 0.0, 1e6, "0 <= mu, finite")?;
        in_range(
            "rolling friction",
            self.rolling_friction,
            0.0,
            1e6,
            "0 <= mu_r, finite",
        )?;
        in_range(
            "rolling damping",
            self.rolling_damping,
            0.0,
            1.0,
            "0 <= eta_r <= 1",
        )?;
        in_range("cohesion", self.cohesion, 0.0, 1e300, "0 <= k_c, finite")?;
        Ok(())
    }
}

/// Coefficients of one material pair, precomputed once (not per contact).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PairCoeffs {
    /// Effective Young's modulus E*.
    pub e_star: f64,
    /// Effective shear modulus G*.
    pub g_star: f64,
    /// Hertz: `−2√(5/6)·β` with `β = ln e/√(ln²e + π²)`; Hooke: `2ζ` with
    /// `ζ = −ln e/√(π² + ln²e)`. Multiplies `√(S m*)` (Hertz) or `√(k m*)` (Hooke).
    pub damp: f64,
    pub friction: f64,
    pub rolling_friction: f64,
    pub rolling_damping: f64,
    pub cohesion: f64,
    /// Tangential/normal stiffness ratio for Hooke: `4G*/E*` (Mindlin's ratio).
    pub kt_over_kn: f64,
}

/// `β = ln e / √(ln² e + π²)` (≤ 0); `−1` for `e = 0`.
pub fn restitution_beta(e: f64) -> f64 {
    if e <= 0.0 {
        return -1.0;
    }
    if e >= 1.0 {
        return 0.0;
    }
    let l = math::ln(e);
    l / math::sqrt(l * l + math::PI * math::PI)
}

impl PairCoeffs {
    pub fn compute(
        a: &Material,
        b: &Material,
        p: &PairProps,
        model: &ContactModel,
    ) -> Result<Self> {
        let cn = a.compliance_normal() + b.compliance_normal();
        let ct = a.compliance_tangential() + b.compliance_tangential();
        if cn <= 0.0 || ct <= 0.0 {
            return Err(Error::Unsupported {
                what: "contact between two rigid materials",
            });
        }
        let e_star = 1.0 / cn;
        let g_star = 1.0 / ct;
        let beta = restitution_beta(p.restitution);
        let damp = match model.normal {
            NormalModel::Hertz => -2.0 * math::sqrt(5.0 / 6.0) * beta,
            NormalModel::Hooke { .. } => 2.0 * (-beta),
        };
        Ok(PairCoeffs {
            e_star,
            g_star,
            damp,
            friction: p.friction,
            rolling_friction: p.rolling_friction,
            rolling_damping: p.rolling_damping,
            cohesion: p.cohesion,
            kt_over_kn: 4.0 * g_star / e_star,
        })
    }
}

/// The material table and the pair table, with precomputed pair coefficients.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MaterialTable {
    capacity: u32,
    materials: Vec<Material>,
    /// `capacity × capacity`, symmetric; `None` = use `default_pair`.
    pairs: Vec<Option<PairProps>>,
    default_pair: PairProps,
    /// `capacity × capacity` precomputed coefficients (valid for existing materials).
    coeffs: Vec<PairCoeffs>,
}

impl MaterialTable {
    pub fn new(capacity: u32, default_pair: PairProps) -> Result<Self> {
        default_pair.validate()?;
        if capacity == 0 || capacity > 256 {
            return Err(Error::InvalidParameter {
                what: "material capacity",
                value: capacity as f64,
                valid: "1..=256",
            });
        }
        let c = capacity as usize;
        let mut pairs = Vec::new();
        pairs.resize(c * c, None);
        let mut coeffs = Vec::new();
        coeffs.resize(c * c, PairCoeffs::default());
        Ok(MaterialTable {
            capacity,
            materials: Vec::with_capacity(c),
            pairs,
            default_pair,
            coeffs,
        })
    }

    pub fn len(&self) -> u32 {
        self.materials.len() as u32
    }
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }
    pub fn get(&self, i: u32) -> Result<&Material> {
        self.materials
            .get(i as usize)
            .ok_or(Error::UnknownMaterial {
                index: i,
                count: self.len(),
            })
    }
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }
    pub fn default_pair(&self) -> &PairProps {
        &self.default_pair
    }

    pub(crate) fn add(&mut self, m: Material, model: &ContactModel) -> Result<u32> {
        m.validate()?;
        if self.materials.len() >= self.capacity as usize {
            return Err(Error::Capacity {
                kind: CapacityKind::Materials,
                capacity: self.capacity as u64,
                needed: self.materials.len() as u64 + 1,
            });
        }
        let idx = self.materials.len() as u32;
        self.materials.push(m);
        // Coefficients of the new material with every existing one (a rigid-rigid pair is left
        // unset: it can never be in contact since walls do not touch walls).
        for j in 0..=idx {
            let _ = self.recompute(idx, j, model);
        }
        Ok(idx)
    }

    pub(crate) fn set_pair(
        &mut self,
        a: u32,
        b: u32,
        p: PairProps,
        model: &ContactModel,
    ) -> Result<()> {
        self.get(a)?;
        self.get(b)?;
        p.validate()?;
        let c = self.capacity as usize;
        self.pairs[a as usize * c + b as usize] = Some(p);
        self.pairs[b as usize * c + a as usize] = Some(p);
        let _ = self.recompute(a, b, model);
        Ok(())
    }

    /// The pair properties in force for (a, b).
    pub fn pair(&self, a: u32, b: u32) -> PairProps {
        let c = self.capacity as usize;
        self.pairs
            .get(a as usize * c + b as usize)
            .copied()
            .flatten()
            .unwrap_or(self.default_pair)
    }

    fn recompute(&mut self, a: u32, b: u32, model: &ContactModel) -> Result<()> {
        let ma = self.materials[a as usize];
        let mb = self.materials[b as usize];
        let p = self.pair(a, b);
        let k = PairCoeffs::compute(&ma, &mb, &p, model)?;
        let c = self.capacity as usize;
        self.coeffs[a as usize * c + b as usize] = k;
        self.coeffs[b as usize * c + a as usize] = k;
        Ok(())
    }

    /// Precomputed coefficients of (a, b). Both must exist.
    #[inline(always)]
    pub fn coeffs(&self, a: u32, b: u32) -> &PairCoeffs {
        &self.coeffs[a as usize * self.capacity as usize + b as usize]
    }

    /// Check that a pair can be in contact (not rigid-rigid) and return its coefficients.
    pub fn checked_coeffs(&self, a: u32, b: u32) -> Result<&PairCoeffs> {
        let ma = self.get(a)?;
        let mb = self.get(b)?;
        if ma.rigid && mb.rigid {
            return Err(Error::Unsupported {
                what: "contact between two rigid materials",
            });
        }
        Ok(self.coeffs(a, b))
    }
}
