//! Void fraction per fluid cell from particle positions and radii, and the particle-to-cell
//! weights that the momentum exchange reuses ([`super::exchange`]).
//!
//! Each particle `p` is represented by up to `stride` entries `(cell, w)` with `Σ w = 1`; cell
//! `c` gets the solid volume `s_c = Σ_p w_pc V_p` and the void fraction `ε_c = 1 − s_c/V_cell`,
//! clamped below at `eps_min`. The same weights distribute the particle's drag to the cells,
//! so what the void fraction counts and what the exchange pushes agree.
//!
//! Methods ([`VoidMethod`]):
//! * `Centre`: the whole volume to the cell holding the centre (one entry).
//! * `Divided`: a fixed 29-point equal-weight quadrature of the sphere (one point at the
//!   centre, then 14 directions — the 6 axes and the 8 cube diagonals, turned by a fixed
//!   rotation of 0.7 rad about (1, 2, 3)/√14 so that none lies in a grid plane — on each of two shells
//!   at radii `R (8/29)^{1/3}` and `R (22/29)^{1/3}`, the volume-median radii of the shells
//!   `R (1/29)^{1/3} .. R (15/29)^{1/3}` and `R (15/29)^{1/3} .. R`); each point carries
//!   `V_p/29` to the cell holding it. Points outside the grid (a particle touching the grid
//!   boundary) go to the nearest boundary cell, so the volume is kept.
//! * `Kernel { bandwidth }`: a smooth compact kernel `K(q) = (1 − q²)³`, `q = |x_c − x_p|/b`
//!   over cell centres `x_c` within the bandwidth `b` (m), normalised over the cells inside the
//!   grid (at a boundary the missing part of the support is renormalised onto the inside
//!   cells). `b` must exceed half the cell diagonal, so every particle inside the grid
//!   reaches at least the centre of its own cell.
//!
//! Bad input: a particle centre outside the grid is [`Error::OutOfDomain`]; with `Centre` or
//! `Divided`, a particle diameter larger than the smallest cell edge is an error
//! ([`Error::InvalidParameter`] whose value is the ratio d / h_min) — the unresolved methods
//! then put more than a cell's worth of solid into one cell; use `Kernel`. A raw void fraction
//! below `eps_min` is clamped and reported in [`VoidReport`] (count, smallest raw value and its
//! cell) under [`ClampPolicy::Warn`], or is an error under [`ClampPolicy::Error`].
//!
//! Determinism: particles in storage order, entries in a fixed order, one sequential
//! accumulation. No allocation after [`VoidFraction::new`].

use super::grid::Grid;
use crate::error::{CapacityKind, Error, Result};
use crate::math;
use crate::vec3::V3;
use alloc::vec;
use alloc::vec::Vec;

/// How a particle's volume is spread over cells.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum VoidMethod {
    Centre,
    /// 29-point quadrature of the sphere.
    Divided,
    /// Smooth kernel `(1 − q²)³` with support radius `bandwidth` (m).
    Kernel {
        bandwidth: f64,
    },
}

/// What a raw void fraction below the minimum does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ClampPolicy {
    /// Clamp and report it in [`VoidReport`] (a documented warning with the numbers).
    Warn,
    /// Fail with [`Error::InvalidParameter`] carrying the smallest raw value.
    Error,
}

/// Void-fraction settings (a scene choice).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct VoidConfig {
    pub method: VoidMethod,
    /// Minimum void fraction (clamp), in (0, 1).
    pub eps_min: f64,
    pub below_min: ClampPolicy,
}

impl Default for VoidConfig {
    fn default() -> Self {
        VoidConfig {
            method: VoidMethod::Divided,
            eps_min: 0.1,
            below_min: ClampPolicy::Warn,
        }
    }
}

/// What the last computation found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct VoidReport {
    /// Cells whose raw void fraction was below `eps_min` and were clamped.
    pub clamped_cells: u32,
    /// Smallest raw (unclamped) void fraction of any cell.
    pub min_raw: f64,
    /// The cell of `min_raw`.
    pub min_raw_cell: u32,
    /// Total solid volume put into the cells (Σ w V_p, before the clamp).
    pub solid_total: f64,
}

/// Number of points of the divided quadrature.
pub const DIVIDED_POINTS: usize = 29;

/// The state of a [`VoidFraction`] after a computation (for checkpoints): the per-particle
/// entries of the particles of the last computation (`stride` slots each, `count` used), the
/// solid volume and void fraction per cell, and the report.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct VoidState {
    pub count: Vec<u32>,
    pub cell: Vec<u32>,
    pub weight: Vec<f64>,
    pub solid: Vec<f64>,
    pub eps: Vec<f64>,
    pub report: VoidReport,
}

/// Void fraction of a grid, with fixed capacity for `max_particles`.
#[derive(Clone, Debug)]
pub struct VoidFraction {
    grid: Grid,
    cfg: VoidConfig,
    stride: usize,
    cap: usize,
    n: usize,
    /// Divided quadrature offsets in units of the radius.
    offsets: [V3; DIVIDED_POINTS],
    /// Kernel: cells per axis the support can span.
    kspan: [u32; 3],
    count: Vec<u32>,
    cell: Vec<u32>,
    weight: Vec<f64>,
    solid: Vec<f64>,
    eps: Vec<f64>,
    report: VoidReport,
}

/// `(i, j, k)` of the cell nearest to `x` (clamped into the grid).
pub(crate) fn clamped_ijk(g: &Grid, x: V3) -> (u32, u32, u32) {
    let f = |v: f64, lo: f64, h: f64, n: u32| -> u32 {
        let s = (v - lo) / h;
        if s >= 0.0 && s < n as f64 {
            let i = s as u32;
            if i >= n {
                n - 1
            } else {
                i
            }
        } else if s >= n as f64 {
            n - 1
        } else {
            0
        }
    };
    (
        f(x.x, g.lo.x, g.h.x, g.n[0]),
        f(x.y, g.lo.y, g.h.y, g.n[1]),
        f(x.z, g.lo.z, g.h.z, g.n[2]),
    )
}

fn divided_offsets() -> [V3; DIVIDED_POINTS] {
    let mut o = [V3::ZERO; DIVIDED_POINTS];
    let r1 = math::cbrt(8.0 / 29.0);
    let r2 = math::cbrt(22.0 / 29.0);
    let s = 1.0 / math::sqrt(3.0);
    let mut dirs = [V3::ZERO; 14];
    dirs[0] = V3::X;
    dirs[1] = -V3::X;
    dirs[2] = V3::Y;
    dirs[3] = -V3::Y;
    dirs[4] = V3::Z;
    dirs[5] = -V3::Z;
    let mut k = 6;
    for sx in [1.0, -1.0] {
        for sy in [1.0, -1.0] {
            for sz in [1.0, -1.0] {
                dirs[k] = V3::new(sx * s, sy * s, sz * s);
                k += 1;
            }
        }
    }
    // A fixed rotation (axis (1, 2, 3)/√14, angle 0.7 rad) so that no direction lies in a
    // grid plane: a particle centred on a cell face then puts 14 + 1 points on one side and 14
    // on the other (15/29 = 0.517 against the exact 0.5), instead of 19/29 unrotated.
    let inv = 1.0 / math::sqrt(14.0);
    let ax = V3::new(inv, 2.0 * inv, 3.0 * inv);
    let (sn, cs) = (math::sin(0.7), math::cos(0.7));
    for (d, dir) in dirs.iter().enumerate() {
        // Rodrigues: v cos + (a × v) sin + a (a·v)(1 − cos).
        let v = *dir;
        let rot = v * cs + ax.cross(v) * sn + ax * (ax.dot(v) * (1.0 - cs));
        o[1 + d] = rot * r1;
        o[15 + d] = rot * r2;
    }
    o
}

impl VoidFraction {
    /// A void-fraction field for `grid`, holding weights for up to `max_particles` particles.
    ///
    /// Errors: `eps_min` outside (0, 1), a kernel bandwidth not above half the cell diagonal or
    /// not finite, a kernel support wider than 4096 cells per particle.
    pub fn new(grid: Grid, cfg: VoidConfig, max_particles: u32) -> Result<VoidFraction> {
        if !(cfg.eps_min > 0.0 && cfg.eps_min < 1.0) {
            return Err(Error::InvalidParameter {
                what: "void fraction minimum eps_min",
                value: cfg.eps_min,
                valid: "in (0, 1)",
            });
        }
        // Half the cell diagonal: the farthest a point can be from its own cell's centre.
        let half_diag = 0.5 * grid.h.norm();
        let mut kspan = [1u32; 3];
        let stride = match cfg.method {
            VoidMethod::Centre => 1,
            VoidMethod::Divided => DIVIDED_POINTS,
            VoidMethod::Kernel { bandwidth } => {
                if !(bandwidth.is_finite() && bandwidth > half_diag) {
                    return Err(Error::InvalidParameter {
                        what: "void fraction kernel bandwidth (m)",
                        value: bandwidth,
                        valid: "> half the cell diagonal ½√(hx² + hy² + hz²), finite",
                    });
                }
                let h = grid.h.to_array();
                let mut total = 1u64;
                for a in 0..3 {
                    // Centres within [x − b, x + b]: at most floor(2b/h) + 1 per axis.
                    let m = math::floor(2.0 * bandwidth / h[a]) + 1.0;
                    let m = math::min(m, grid.n[a] as f64) as u32;
                    kspan[a] = m;
                    total *= m as u64;
                }
                if total > 4096 {
                    return Err(Error::InvalidParameter {
                        what: "void fraction kernel: cells in the support of one particle",
                        value: total as f64,
                        valid: "<= 4096 (a smaller bandwidth or coarser cells)",
                    });
                }
                total as usize
            }
        };
        let cap = max_particles as usize;
        let cells = grid.cells();
        Ok(VoidFraction {
            grid,
            cfg,
            stride,
            cap,
            n: 0,
            offsets: divided_offsets(),
            kspan,
            count: vec![0; cap],
            cell: vec![0; cap * stride],
            weight: vec![0.0; cap * stride],
            solid: vec![0.0; cells],
            eps: vec![1.0; cells],
            report: VoidReport {
                min_raw: 1.0,
                ..VoidReport::default()
            },
        })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    pub fn config(&self) -> &VoidConfig {
        &self.cfg
    }
    /// Void fraction per cell (clamped), flat index order of [`Grid`].
    pub fn eps(&self) -> &[f64] {
        &self.eps
    }
    /// Solid volume per cell before the clamp (m³).
    pub fn solid(&self) -> &[f64] {
        &self.solid
    }
    /// Report of the last [`VoidFraction::compute`].
    pub fn report(&self) -> VoidReport {
        self.report
    }
    /// Particles of the last computation.
    pub fn len(&self) -> usize {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// Entries per particle at most.
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// The `(cells, weights)` of particle `p` (storage index of the last computation).
    pub fn weights(&self, p: usize) -> (&[u32], &[f64]) {
        if p >= self.n {
            return (&[], &[]);
        }
        let a = p * self.stride;
        let b = a + self.count[p] as usize;
        (&self.cell[a..b], &self.weight[a..b])
    }

    /// A copy of the state (see [`VoidState`]).
    pub fn save_state(&self) -> VoidState {
        let m = self.n * self.stride;
        VoidState {
            count: self.count[..self.n].to_vec(),
            cell: self.cell[..m].to_vec(),
            weight: self.weight[..m].to_vec(),
            solid: self.solid.clone(),
            eps: self.eps.clone(),
            report: self.report,
        }
    }

    /// Restore a state saved by [`VoidFraction::save_state`] of a field with the same grid and
    /// settings. Checked: the particle count against the capacity (`Capacity`), the
    /// lengths (`FieldLength`), each particle's entry count against the stride and each cell
    /// index against the grid (`InvalidParameter`), finite numbers (`NonFinite`); on error the
    /// field is unchanged.
    pub fn restore_state(&mut self, s: &VoidState) -> Result<()> {
        let n = s.count.len();
        if n > self.cap {
            return Err(Error::Capacity {
                kind: crate::error::CapacityKind::Particles,
                capacity: self.cap as u64,
                needed: n as u64,
            });
        }
        let m = n * self.stride;
        let cells = self.grid.cells();
        for (field, len, expected) in [
            ("void fraction state: cell entries", s.cell.len(), m),
            ("void fraction state: weights", s.weight.len(), m),
            ("void fraction state: solid volume", s.solid.len(), cells),
            ("void fraction state: void fraction", s.eps.len(), cells),
        ] {
            if len != expected {
                return Err(Error::FieldLength {
                    field,
                    len: len as u64,
                    expected: expected as u64,
                });
            }
        }
        if let Some(&c) = s.count.iter().find(|&&c| c as usize > self.stride) {
            return Err(Error::InvalidParameter {
                what: "void fraction state: entries of one particle",
                value: c as f64,
                valid: "<= the method's entries per particle (stride)",
            });
        }
        if let Some(&c) = s.cell.iter().find(|&&c| c as usize >= cells) {
            return Err(Error::InvalidParameter {
                what: "void fraction state: cell index of an entry",
                value: c as f64,
                valid: "< the number of fluid cells",
            });
        }
        let finite = s
            .weight
            .iter()
            .chain(&s.solid)
            .chain(&s.eps)
            .all(|x| x.is_finite())
            && s.report.min_raw.is_finite()
            && s.report.solid_total.is_finite();
        if !finite {
            return Err(Error::NonFinite {
                field: "void fraction state (weights, solid volume, void fraction or report)",
                id: None,
            });
        }
        self.count[..n].copy_from_slice(&s.count);
        self.cell[..m].copy_from_slice(&s.cell);
        self.weight[..m].copy_from_slice(&s.weight);
        self.solid.copy_from_slice(&s.solid);
        self.eps.copy_from_slice(&s.eps);
        self.report = s.report;
        self.n = n;
        Ok(())
    }

    /// Compute weights, solid volume and void fraction for particles at `pos` with `radius`
    /// (`ids` only name particles in errors). On error the previous field is left partly
    /// overwritten and must not be used.
    pub fn compute(&mut self, pos: &[V3], radius: &[f64], ids: &[u32]) -> Result<VoidReport> {
        let n = pos.len();
        if radius.len() != n || ids.len() != n {
            return Err(Error::InvalidParameter {
                what: "void fraction: radii/ids length (must equal positions length)",
                value: radius.len().min(ids.len()) as f64,
                valid: "== number of positions",
            });
        }
        if n > self.cap {
            return Err(Error::Capacity {
                kind: CapacityKind::Particles,
                capacity: self.cap as u64,
                needed: n as u64,
            });
        }
        let g = self.grid;
        let hmin = math::min(g.h.x, math::min(g.h.y, g.h.z));
        let lo = g.lo;
        let hi = g.hi();
        // Checks first (nothing written on a bad particle).
        for p in 0..n {
            let x = pos[p];
            let r = radius[p];
            if !x.is_finite() {
                return Err(Error::NonFinite {
                    field: "void fraction: particle position",
                    id: Some(ids[p]),
                });
            }
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::InvalidParameter {
                    what: "void fraction: particle radius",
                    value: r,
                    valid: "> 0 and finite",
                });
            }
            if g.cell_of(x).is_none() {
                return Err(Error::OutOfDomain {
                    id: ids[p],
                    position: x.to_array(),
                    lo: lo.to_array(),
                    hi: hi.to_array(),
                });
            }
            if !matches!(self.cfg.method, VoidMethod::Kernel { .. }) && 2.0 * r > hmin {
                return Err(Error::InvalidParameter {
                    what: "void fraction: particle diameter / smallest fluid cell edge \
                           (centre and divided methods need cells at least one diameter \
                           wide; coarsen the grid or use the kernel method)",
                    value: 2.0 * r / hmin,
                    valid: "<= 1",
                });
            }
        }
        for s in self.solid.iter_mut() {
            *s = 0.0;
        }
        let mut total = 0.0;
        for p in 0..n {
            let x = pos[p];
            let r = radius[p];
            let vp = 4.0 / 3.0 * math::PI * r * r * r;
            let base = p * self.stride;
            let cnt = match self.cfg.method {
                VoidMethod::Centre => {
                    let (i, j, k) = clamped_ijk(&g, x);
                    self.cell[base] = g.index(i, j, k);
                    self.weight[base] = 1.0;
                    1
                }
                VoidMethod::Divided => {
                    let w = 1.0 / DIVIDED_POINTS as f64;
                    for q in 0..DIVIDED_POINTS {
                        let (i, j, k) = clamped_ijk(&g, x + self.offsets[q] * r);
                        self.cell[base + q] = g.index(i, j, k);
                        self.weight[base + q] = w;
                    }
                    DIVIDED_POINTS
                }
                VoidMethod::Kernel { bandwidth } => self.kernel_entries(p, x, bandwidth),
            };
            self.count[p] = cnt as u32;
            for e in base..base + cnt {
                let v = self.weight[e] * vp;
                self.solid[self.cell[e] as usize] += v;
                total += v;
            }
        }
        self.n = n;
        let vc = g.cell_volume();
        let mut rep = VoidReport {
            clamped_cells: 0,
            min_raw: f64::INFINITY,
            min_raw_cell: 0,
            solid_total: total,
        };
        for (c, (e, s)) in self.eps.iter_mut().zip(self.solid.iter()).enumerate() {
            let raw = 1.0 - s / vc;
            if raw < rep.min_raw {
                rep.min_raw = raw;
                rep.min_raw_cell = c as u32;
            }
            if raw < self.cfg.eps_min {
                rep.clamped_cells += 1;
                *e = self.cfg.eps_min;
            } else {
                *e = raw;
            }
        }
        self.report = rep;
        if rep.clamped_cells > 0 && self.cfg.below_min == ClampPolicy::Error {
            return Err(Error::InvalidParameter {
                what: "void fraction below the minimum clamp eps_min (value: smallest raw \
                       void fraction; see VoidReport for the cell)",
                value: rep.min_raw,
                valid: ">= eps_min (coarser cells, fewer particles, or ClampPolicy::Warn)",
            });
        }
        Ok(rep)
    }

    fn kernel_entries(&mut self, p: usize, x: V3, b: f64) -> usize {
        let g = self.grid;
        let base = p * self.stride;
        let xs = [x.x, x.y, x.z];
        let lo = g.lo.to_array();
        let h = g.h.to_array();
        let mut first = [0u32; 3];
        let mut last = [0u32; 3];
        for a in 0..3 {
            // Cell centres lo + (i + 0.5) h within [x − b, x + b].
            let s0 = math::ceil((xs[a] - b - lo[a]) / h[a] - 0.5);
            let s1 = math::floor((xs[a] + b - lo[a]) / h[a] - 0.5);
            let n = g.n[a] as f64;
            let i0 = math::clamp(s0, 0.0, n - 1.0) as u32;
            let i1 = math::clamp(s1, 0.0, n - 1.0) as u32;
            first[a] = i0;
            // Never more than the span reserved at creation.
            last[a] = i1.min(i0 + self.kspan[a] - 1);
        }
        let inv_b2 = 1.0 / (b * b);
        let mut cnt = 0usize;
        let mut sum = 0.0;
        for k in first[2]..=last[2] {
            for j in first[1]..=last[1] {
                for i in first[0]..=last[0] {
                    let d = g.centre(i, j, k) - x;
                    let q2 = d.norm2() * inv_b2;
                    if q2 < 1.0 {
                        let t = 1.0 - q2;
                        let w = t * t * t;
                        self.cell[base + cnt] = g.index(i, j, k);
                        self.weight[base + cnt] = w;
                        sum += w;
                        cnt += 1;
                    }
                }
            }
        }
        if cnt == 0 || sum <= 0.0 {
            // Cannot happen for b > half the cell diagonal and x inside the grid; keep the volume.
            let (i, j, k) = clamped_ijk(&g, x);
            self.cell[base] = g.index(i, j, k);
            self.weight[base] = 1.0;
            return 1;
        }
        let inv = 1.0 / sum;
        for e in base..base + cnt {
            self.weight[e] *= inv;
        }
        cnt
    }
}
