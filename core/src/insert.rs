//! Insertion: lattice and random non-overlapping fills of a box or a (z-axis) cylinder, with
//! discrete size distributions by number or mass fraction and the in-repo seeded PRNG.
//!
//! Insertion runs at setup, not inside a step; it may allocate temporary buffers.

use crate::error::{positive, Error, Result};
use crate::math;
use crate::rng::Rng;
use crate::world::{ParticleSpec, World};
use crate::V3;
use alloc::vec::Vec;

/// A region to fill.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    Box {
        lo: V3,
        hi: V3,
    },
    /// Upright cylinder: axis along z through (cx, cy), from `z_lo` to `z_hi`.
    Cylinder {
        cx: f64,
        cy: f64,
        radius: f64,
        z_lo: f64,
        z_hi: f64,
    },
}

impl Region {
    fn validate(&self) -> Result<()> {
        match *self {
            Region::Box { lo, hi } => {
                if !(lo.is_finite() && hi.is_finite()) {
                    return Err(Error::NonFinite {
                        field: "region corner",
                        id: None,
                    });
                }
                positive("region extent x", hi.x - lo.x)?;
                positive("region extent y", hi.y - lo.y)?;
                positive("region extent z", hi.z - lo.z)?;
            }
            Region::Cylinder {
                cx,
                cy,
                radius,
                z_lo,
                z_hi,
            } => {
                if !(cx.is_finite() && cy.is_finite()) {
                    return Err(Error::NonFinite {
                        field: "region centre",
                        id: None,
                    });
                }
                positive("region radius", radius)?;
                positive("region height", z_hi - z_lo)?;
            }
        }
        Ok(())
    }
    /// Axis-aligned bounding box (lo, hi).
    pub fn bounds(&self) -> (V3, V3) {
        match *self {
            Region::Box { lo, hi } => (lo, hi),
            Region::Cylinder {
                cx,
                cy,
                radius,
                z_lo,
                z_hi,
            } => (
                V3::new(cx - radius, cy - radius, z_lo),
                V3::new(cx + radius, cy + radius, z_hi),
            ),
        }
    }
    /// Whether a sphere of radius `r` at `x` lies fully inside.
    pub fn contains_sphere(&self, x: V3, r: f64) -> bool {
        match *self {
            Region::Box { lo, hi } => {
                x.x - r >= lo.x
                    && x.x + r <= hi.x
                    && x.y - r >= lo.y
                    && x.y + r <= hi.y
                    && x.z - r >= lo.z
                    && x.z + r <= hi.z
            }
            Region::Cylinder {
                cx,
                cy,
                radius,
                z_lo,
                z_hi,
            } => {
                let dx = x.x - cx;
                let dy = x.y - cy;
                let rr = radius - r;
                rr >= 0.0 && dx * dx + dy * dy <= rr * rr && x.z - r >= z_lo && x.z + r <= z_hi
            }
        }
    }
}

/// How size fractions are meant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FractionBasis {
    Number,
    /// By mass (all sizes of one material: mass ∝ r³).
    Mass,
}

/// A discrete size distribution: (radius, fraction) entries.
#[derive(Clone, Debug, PartialEq)]
pub struct SizeDistribution {
    pub sizes: Vec<(f64, f64)>,
    pub basis: FractionBasis,
}

impl SizeDistribution {
    pub fn mono(radius: f64) -> Self {
        SizeDistribution {
            sizes: alloc::vec![(radius, 1.0)],
            basis: FractionBasis::Number,
        }
    }

    /// Exact particle counts per size for `total` particles (largest remainder), in the order of
    /// `sizes`.
    pub fn counts(&self, total: u32) -> Result<Vec<u32>> {
        if self.sizes.is_empty() {
            return Err(Error::InvalidParameter {
                what: "size distribution",
                value: 0.0,
                valid: "at least one size",
            });
        }
        let mut w = Vec::with_capacity(self.sizes.len());
        for &(r, f) in &self.sizes {
            positive("distribution radius", r)?;
            positive("distribution fraction", f)?;
            w.push(match self.basis {
                FractionBasis::Number => f,
                FractionBasis::Mass => f / (r * r * r),
            });
        }
        let sum: f64 = w.iter().sum();
        let mut counts: Vec<u32> = Vec::with_capacity(w.len());
        let mut rem: Vec<(f64, usize)> = Vec::with_capacity(w.len());
        let mut assigned = 0u64;
        for (k, x) in w.iter().enumerate() {
            let exact = total as f64 * x / sum;
            let c = math::floor(exact);
            counts.push(c as u32);
            assigned += c as u64;
            rem.push((exact - c, k));
        }
        // Largest remainders first; ties by index (deterministic).
        rem.sort_by(|a, b| {
            b.0.partial_cmp(&a.0)
                .unwrap_or(core::cmp::Ordering::Equal)
                .then(a.1.cmp(&b.1))
        });
        let mut left = total as u64 - assigned;
        for &(_, k) in &rem {
            if left == 0 {
                break;
            }
            counts[k] += 1;
            left -= 1;
        }
        Ok(counts)
    }
}

/// Initial velocity of inserted particles: `velocity` plus a uniform random part in
/// `±jitter` per component.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct InitialVelocity {
    pub velocity: V3,
    pub jitter: V3,
}

impl InitialVelocity {
    fn sample(&self, rng: &mut Rng) -> V3 {
        let j = self.jitter;
        V3::new(
            self.velocity.x + if j.x > 0.0 { rng.range(-j.x, j.x) } else { 0.0 },
            self.velocity.y + if j.y > 0.0 { rng.range(-j.y, j.y) } else { 0.0 },
            self.velocity.z + if j.z > 0.0 { rng.range(-j.z, j.z) } else { 0.0 },
        )
    }
}

/// Fill `region` with a simple-cubic lattice of spacing `spacing` (first site at spacing/2 from
/// the region's lower corner), each site displaced by up to `jitter` per component. Sizes cycle
/// through the distribution's exact counts in a seeded random order. At most `max_count`
/// particles are placed. Returns the ids.
#[allow(clippy::too_many_arguments)]
pub fn fill_lattice(
    world: &mut World,
    region: Region,
    spacing: f64,
    jitter: f64,
    dist: &SizeDistribution,
    material: u32,
    vel: InitialVelocity,
    max_count: u32,
    seed: u64,
) -> Result<Vec<u32>> {
    region.validate()?;
    positive("lattice spacing", spacing)?;
    if jitter.is_nan() || jitter < 0.0 {
        return Err(Error::InvalidParameter {
            what: "lattice jitter",
            value: jitter,
            valid: ">= 0",
        });
    }
    let rmax = dist.sizes.iter().fold(0.0f64, |a, s| math::max(a, s.0));
    let (lo, hi) = region.bounds();
    let n_axis = |l: f64, h: f64| -> u64 { math::floor((h - l) / spacing + 1e-9) as u64 };
    let (nx, ny, nz) = (n_axis(lo.x, hi.x), n_axis(lo.y, hi.y), n_axis(lo.z, hi.z));
    // Sites inside the region (for the largest size).
    let mut sites = Vec::new();
    for iz in 0..nz {
        for iy in 0..ny {
            for ix in 0..nx {
                if sites.len() as u64 >= max_count as u64 {
                    break;
                }
                let x = V3::new(
                    lo.x + (ix as f64 + 0.5) * spacing,
                    lo.y + (iy as f64 + 0.5) * spacing,
                    lo.z + (iz as f64 + 0.5) * spacing,
                );
                if region.contains_sphere(x, rmax) {
                    sites.push(x);
                }
            }
        }
    }
    let mut rng = Rng::new(seed);
    let radii = shuffled_radii(dist, sites.len() as u32, &mut rng)?;
    let mut ids = Vec::with_capacity(sites.len());
    for (k, x) in sites.iter().enumerate() {
        let d = if jitter > 0.0 {
            V3::new(
                rng.range(-jitter, jitter),
                rng.range(-jitter, jitter),
                rng.range(-jitter, jitter),
            )
        } else {
            V3::ZERO
        };
        let v = vel.sample(&mut rng);
        ids.push(world.add_particle(ParticleSpec {
            position: *x + d,
            velocity: v,
            omega: V3::ZERO,
            radius: radii[k],
            material,
        })?);
    }
    Ok(ids)
}

fn shuffled_radii(dist: &SizeDistribution, total: u32, rng: &mut Rng) -> Result<Vec<f64>> {
    let counts = dist.counts(total)?;
    let mut radii = Vec::with_capacity(total as usize);
    for (k, &c) in counts.iter().enumerate() {
        for _ in 0..c {
            radii.push(dist.sizes[k].0);
        }
    }
    for i in (1..radii.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        radii.swap(i, j);
    }
    Ok(radii)
}

/// Randomly place `count` non-overlapping spheres in `region` (random sequential addition),
/// largest first, avoiding the particles already in the world. Fails with an error naming how
/// many were placed if `count` cannot be reached within `max_attempts` tries per particle.
#[allow(clippy::too_many_arguments)]
pub fn fill_random(
    world: &mut World,
    region: Region,
    count: u32,
    dist: &SizeDistribution,
    material: u32,
    vel: InitialVelocity,
    seed: u64,
    max_attempts: u32,
) -> Result<Vec<u32>> {
    region.validate()?;
    let mut rng = Rng::new(seed);
    let counts = dist.counts(count)?;
    let mut radii = Vec::with_capacity(count as usize);
    for (k, &c) in counts.iter().enumerate() {
        for _ in 0..c {
            radii.push(dist.sizes[k].0);
        }
    }
    // Largest first (stable: ties keep distribution order).
    radii.sort_by(|a, b| b.partial_cmp(a).unwrap_or(core::cmp::Ordering::Equal));
    place_random(
        world,
        region,
        &radii,
        max_attempts,
        &mut rng,
        |world, rng, _, x, r| {
            let v = vel.sample(rng);
            world.add_particle(ParticleSpec {
                position: x,
                velocity: v,
                omega: V3::ZERO,
                radius: r,
                material,
            })
        },
    )
}

/// A uniformly distributed random orientation (unit quaternion): four uniform numbers in
/// `[-1, 1]` accepted inside the unit 4-ball (and not too near 0), then normalised — uniform on
/// the rotation group, no transcendental function.
pub fn random_orientation(rng: &mut Rng) -> crate::rigid::Quat {
    loop {
        let q = crate::rigid::Quat::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let n2 = q.norm2();
        if n2 > 1e-6 && n2 <= 1.0 {
            if let Some(u) = q.normalized() {
                return u;
            }
        }
    }
}

/// Randomly place clumps (random sequential addition of their bounding spheres, largest
/// first; ties in `counts` order) with uniformly random orientations ([`random_orientation`])
/// into `region`, avoiding the particles already in the world. `counts` lists
/// `(template index, number)`; the templates are the world's ([`World::enable_clumps`]).
/// Returns the body indices in placement order. Each placed clump draws its position, then
/// its orientation, then its velocity from the seeded generator.
#[allow(clippy::too_many_arguments)]
pub fn fill_random_clumps(
    world: &mut World,
    region: Region,
    counts: &[(u32, u32)],
    material: u32,
    vel: InitialVelocity,
    seed: u64,
    max_attempts: u32,
) -> Result<Vec<u32>> {
    region.validate()?;
    let nt = world.clump_templates().len();
    let mut items: Vec<(u32, f64)> = Vec::new();
    for &(t, c) in counts {
        if t as usize >= nt {
            return Err(Error::InvalidParameter {
                what: "clump fill template index",
                value: t as f64,
                valid: "< number of templates given to enable_clumps",
            });
        }
        let rb = world.clump_templates()[t as usize].bounding_radius;
        for _ in 0..c {
            items.push((t, rb));
        }
    }
    items.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(core::cmp::Ordering::Equal));
    let radii: Vec<f64> = items.iter().map(|x| x.1).collect();
    let mut rng = Rng::new(seed);
    place_random(
        world,
        region,
        &radii,
        max_attempts,
        &mut rng,
        |world, rng, k, x, _| {
            let q = random_orientation(rng);
            let v = vel.sample(rng);
            world.add_clump(crate::world_clump::ClumpSpec {
                template: items[k].0,
                position: x,
                orientation: q,
                velocity: v,
                omega: V3::ZERO,
                material,
            })
        },
    )
}

/// Random sequential addition of spheres of radii `radii` (in that order) into `region`,
/// avoiding each other and the particles already in the world; `add(world, rng, k, x, r)`
/// adds item `k` at `x` (it may draw more numbers from `rng`) and returns its id.
fn place_random<F>(
    world: &mut World,
    region: Region,
    radii: &[f64],
    max_attempts: u32,
    rng: &mut Rng,
    mut add: F,
) -> Result<Vec<u32>>
where
    F: FnMut(&mut World, &mut Rng, usize, V3, f64) -> Result<u32>,
{
    let rmax = radii.first().copied().unwrap_or(0.0);
    let rmax = radii.iter().fold(rmax, |a, &b| math::max(a, b));
    let (lo, hi) = region.bounds();
    // Temporary hash grid of placed + existing particles near the region.
    let cell = 2.0 * math::max(rmax, world.config().max_radius);
    let dims =
        |a: f64, b: f64| -> usize { (math::floor((b - a) / cell) as usize).clamp(1, 1 << 10) };
    let (gx, gy, gz) = (dims(lo.x, hi.x), dims(lo.y, hi.y), dims(lo.z, hi.z));
    let ncell = gx * gy * gz;
    if ncell > (1 << 24) {
        return Err(Error::InvalidParameter {
            what: "random fill region (too many cells for its particle size)",
            value: ncell as f64,
            valid: "fewer than 2^24 cells of 2*max_radius",
        });
    }
    let cell_of = |x: V3| -> usize {
        let c = |v: f64, l: f64, n: usize| -> usize {
            let f = math::floor((v - l) / cell);
            if f <= 0.0 {
                0
            } else if f as usize >= n {
                n - 1
            } else {
                f as usize
            }
        };
        c(x.x, lo.x, gx) + gx * (c(x.y, lo.y, gy) + gy * c(x.z, lo.z, gz))
    };
    let mut buckets: Vec<Vec<(V3, f64)>> = (0..ncell).map(|_| Vec::new()).collect();
    let reach = 2.0 * math::max(rmax, world.config().max_radius);
    for (x, &r) in world.positions().iter().zip(world.radii()) {
        if x.x > lo.x - reach
            && x.x < hi.x + reach
            && x.y > lo.y - reach
            && x.y < hi.y + reach
            && x.z > lo.z - reach
            && x.z < hi.z + reach
        {
            buckets[cell_of(*x)].push((*x, r));
        }
    }
    let mut ids = Vec::with_capacity(radii.len());
    for (k, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..max_attempts {
            let x = V3::new(
                rng.range(lo.x + r, hi.x - r),
                rng.range(lo.y + r, hi.y - r),
                rng.range(lo.z + r, hi.z - r),
            );
            if !region.contains_sphere(x, r) {
                continue;
            }
            let c = cell_of(x);
            let (cx, cy, cz) = (c % gx, (c / gx) % gy, c / (gx * gy));
            let mut ok = true;
            'search: for z in cz.saturating_sub(1)..(cz + 2).min(gz) {
                for y in cy.saturating_sub(1)..(cy + 2).min(gy) {
                    for xx in cx.saturating_sub(1)..(cx + 2).min(gx) {
                        for &(q, rq) in &buckets[xx + gx * (y + gy * z)] {
                            let s = r + rq;
                            if (q - x).norm2() < s * s {
                                ok = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if ok {
                ids.push(add(world, rng, k, x, r)?);
                buckets[c].push((x, r));
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::InvalidParameter {
                what: "random fill (region too full: particles placed before giving up)",
                value: ids.len() as f64,
                valid: "a larger region, fewer particles, or more attempts",
            });
        }
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Material, WorldConfig};

    fn world(n: u32, rmax: f64) -> World {
        let mut cfg = WorldConfig::new(
            1e-6,
            V3::new(-0.1, -0.1, -0.1),
            V3::new(0.1, 0.1, 0.1),
            rmax,
            n,
        );
        cfg.gravity = V3::ZERO;
        let mut w = World::new(cfg).unwrap();
        w.add_material(Material::new(1e7, 0.3, 2500.0)).unwrap();
        w
    }

    #[test]
    fn counts_by_number_and_mass_are_exact() {
        let d = SizeDistribution {
            sizes: alloc::vec![(1e-3, 0.5), (0.5e-3, 0.5)],
            basis: FractionBasis::Number,
        };
        assert_eq!(d.counts(101).unwrap(), alloc::vec![51, 50]);
        // 50/50 by mass with a 2:1 radius ratio: 8 small per large (seed §3.1: 22 222 + 2 778).
        let d = SizeDistribution {
            sizes: alloc::vec![(1e-3, 0.5), (0.5e-3, 0.5)],
            basis: FractionBasis::Mass,
        };
        assert_eq!(d.counts(25_000).unwrap(), alloc::vec![2778, 22_222]);
        assert!(SizeDistribution {
            sizes: alloc::vec![],
            basis: FractionBasis::Mass
        }
        .counts(3)
        .is_err());
        assert!(SizeDistribution {
            sizes: alloc::vec![(-1.0, 1.0)],
            basis: FractionBasis::Mass
        }
        .counts(3)
        .is_err());
    }

    #[test]
    fn random_fill_does_not_overlap_and_stays_inside() {
        let mut w = world(3000, 1e-3);
        let region = Region::Cylinder {
            cx: 0.0,
            cy: 0.0,
            radius: 0.02,
            z_lo: -0.02,
            z_hi: 0.02,
        };
        let d = SizeDistribution {
            sizes: alloc::vec![(1e-3, 0.5), (0.5e-3, 0.5)],
            basis: FractionBasis::Mass,
        };
        let ids = fill_random(
            &mut w,
            region,
            2000,
            &d,
            0,
            InitialVelocity::default(),
            3,
            1000,
        )
        .unwrap();
        assert_eq!(ids.len(), 2000);
        let p = w.positions();
        let r = w.radii();
        for i in 0..w.len() {
            assert!(region.contains_sphere(p[i], r[i]));
            for j in i + 1..w.len() {
                let s = r[i] + r[j];
                assert!((p[j] - p[i]).norm2() >= s * s, "overlap {i} {j}");
            }
        }
        // Same seed, same scene.
        let mut w2 = world(3000, 1e-3);
        fill_random(
            &mut w2,
            region,
            2000,
            &d,
            0,
            InitialVelocity::default(),
            3,
            1000,
        )
        .unwrap();
        assert_eq!(w.state_hash(), w2.state_hash());
        // Too full: an error that says how many were placed, never a silent shortfall.
        let mut w3 = world(3000, 1e-3);
        let tiny = Region::Box {
            lo: V3::new(0.0, 0.0, 0.0),
            hi: V3::new(0.005, 0.005, 0.005),
        };
        let e = fill_random(
            &mut w3,
            tiny,
            500,
            &SizeDistribution::mono(1e-3),
            0,
            InitialVelocity::default(),
            1,
            200,
        );
        assert!(matches!(e, Err(Error::InvalidParameter { .. })));
    }

    #[test]
    fn lattice_fill_counts_sites_and_jitters_within_bounds() {
        let mut w = world(2000, 1e-3);
        let region = Region::Box {
            lo: V3::new(0.0, 0.0, 0.0),
            hi: V3::new(0.022, 0.022, 0.011),
        };
        let vel = InitialVelocity {
            velocity: V3::new(0.0, 0.0, -1.0),
            jitter: V3::new(0.2, 0.2, 0.0),
        };
        let ids = fill_lattice(
            &mut w,
            region,
            2.2e-3,
            0.09e-3,
            &SizeDistribution::mono(1e-3),
            0,
            vel,
            10_000,
            5,
        )
        .unwrap();
        assert_eq!(ids.len(), 10 * 10 * 5);
        for (x, v) in w.positions().iter().zip(w.velocities()) {
            let fx = x.x / 2.2e-3 - 0.5;
            assert!((fx - crate::math::floor(fx + 0.5)).abs() * 2.2e-3 <= 0.09e-3 + 1e-12);
            assert!(v.z == -1.0 && v.x.abs() <= 0.2 && v.y.abs() <= 0.2);
        }
        let mut w2 = world(2000, 1e-3);
        let ids = fill_lattice(
            &mut w2,
            region,
            2.2e-3,
            0.0,
            &SizeDistribution::mono(1e-3),
            0,
            vel,
            77,
            5,
        )
        .unwrap();
        assert_eq!(ids.len(), 77, "max_count caps the fill");
    }
}
