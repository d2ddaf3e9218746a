//! Property tests of the contact laws and the step (VALIDATION.md §0 contact relations): action = reaction, no force without overlap, no energy gain with damping, invariance under rotating the whole scene.
mod common;
use proptest::prelude::*;
use tsubu_core::*;

/// Largest particle radius in these tests.
const RMAX: f64 = 1e-3;
/// Neighbour-grid cell: 2·max_radius + skin (skin = 0.5·max_radius, the default).
const CELL: f64 = 2.5 * RMAX;

fn materials() -> [Material; 2] {
    [
        Material::new(5e7, 0.3, 2500.0),
        Material::new(2e8, 0.22, 1500.0),
    ]
}

#[derive(Clone, Copy, Debug)]
struct Setup {
    model: ContactModel,
    pair: PairProps,
}

/// Any combination of slots; `constant_torque`: whether Rolling::ConstantTorque may be drawn.
fn model_strategy(constant_torque: bool) -> impl Strategy<Value = ContactModel> {
    (
        prop::bool::ANY,
        prop::bool::ANY,
        prop::bool::ANY,
        0u8..3,
        prop::bool::ANY,
    )
        .prop_map(move |(hooke, clipped, history, mut rolling, cohesion)| {
            if !constant_torque && rolling == 1 {
                rolling = 2;
            }
            let tangential = if history || rolling == 2 {
                Tangential::History
            } else {
                Tangential::None
            };
            ContactModel {
                normal: if hooke {
                    NormalModel::Hooke {
                        stiffness: HookeStiffness::FromVelocity(1.0),
                    }
                } else {
                    NormalModel::Hertz
                },
                damping: if clipped {
                    Damping::Clipped
                } else {
                    Damping::Unclipped
                },
                tangential,
                rolling: match rolling {
                    0 => Rolling::None,
                    1 => Rolling::ConstantTorque,
                    _ => Rolling::ElasticPlastic,
                },
                cohesion: if cohesion {
                    Cohesion::Sjkr
                } else {
                    Cohesion::None
                },
            }
        })
}

fn setup_strategy(
    e_lo: f64,
    e_hi: f64,
    cohesion: bool,
    constant_torque: bool,
) -> impl Strategy<Value = Setup> {
    (
        model_strategy(constant_torque),
        e_lo..=e_hi,
        0.0f64..1.0,
        0.0f64..0.3,
        0.0f64..1.0,
        0.0f64..1e5,
    )
        .prop_map(move |(mut model, e, mu, mu_r, eta_r, k_c)| {
            if !cohesion {
                model.cohesion = Cohesion::None;
            }
            Setup {
                model,
                pair: PairProps {
                    restitution: e,
                    friction: mu,
                    rolling_friction: mu_r,
                    rolling_damping: eta_r,
                    cohesion: k_c,
                },
            }
        })
}

fn v3(range: f64) -> impl Strategy<Value = V3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| V3::new(x, y, z))
}

fn unit() -> impl Strategy<Value = V3> {
    v3(1.0)
        .prop_filter("non-degenerate direction", |v| v.norm() > 0.1)
        .prop_map(|v| v * (1.0 / v.norm()))
}

/// A world with both materials (0 and 1) and a rigid wall material (2), centred so that the
/// origin is the centre of a grid cell; `dt` is `fraction` of the largest step accepted for the
/// particles given (built once to probe it).
fn world_with<F: Fn(&mut World)>(
    s: &Setup,
    gravity: V3,
    half: f64,
    fraction: f64,
    fill: F,
) -> World {
    let build = |dt: f64| -> World {
        let mut cfg = WorldConfig::new(
            dt,
            V3::new(-half, -half, -half),
            V3::new(half, half, half),
            RMAX,
            16,
        );
        cfg.gravity = gravity;
        cfg.contact = s.model;
        cfg.default_pair = s.pair;
        let mut w = World::new(cfg).unwrap();
        for m in materials() {
            w.add_material(m).unwrap();
        }
        w.add_material(Material::rigid()).unwrap();
        fill(&mut w);
        w
    };
    let probe = build(1.0);
    let (ray, col) = probe.critical_steps();
    build(fraction * (0.25 * ray).min(0.05 * col))
}

/// Case count: `default`, or PROPTEST_CASES when set (for long local runs).
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn close(a: V3, b: V3, tol: f64) -> bool {
    (a - b).norm() <= tol
}

#[derive(Clone, Copy, Debug)]
struct Body {
    x: V3,
    v: V3,
    w: V3,
    r: f64,
    m: u32,
}

impl Body {
    fn spec(&self) -> ParticleSpec {
        ParticleSpec {
            position: self.x,
            velocity: self.v,
            omega: self.w,
            radius: self.r,
            material: self.m,
        }
    }
}

/// Two spheres whose centres are `dist_fraction·(r1 + r2)` apart along `n`, midway point at the
/// origin (a cell centre, so both share a cell and keep the insertion order).
fn two_bodies() -> impl Strategy<Value = (Body, Body, V3)> {
    (
        0.5 * RMAX..=RMAX,
        0.5 * RMAX..=RMAX,
        unit(),
        v3(0.5),
        v3(0.5),
        v3(500.0),
        v3(500.0),
        0u32..2,
        0u32..2,
    )
        .prop_map(|(r1, r2, n, v1, v2, w1, w2, m1, m2)| {
            (
                Body {
                    x: V3::ZERO,
                    v: v1,
                    w: w1,
                    r: r1,
                    m: m1,
                },
                Body {
                    x: V3::ZERO,
                    v: v2,
                    w: w2,
                    r: r2,
                    m: m2,
                },
                n,
            )
        })
}

fn place(a: &mut Body, b: &mut Body, n: V3, dist: f64) {
    a.x = n * (-0.5 * dist);
    b.x = n * (0.5 * dist);
}

fn state_of(w: &World, id: u32) -> (V3, V3, V3, V3, V3) {
    let i = w.index_of(id).unwrap();
    (
        w.positions()[i],
        w.velocities()[i],
        w.omegas()[i],
        w.forces()[i],
        w.torques()[i],
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]

    /// F_ij = −F_ji: the two forces after one step are opposite, and a world with the particles
    /// added in the other order (the kernel called with i and j swapped) gives the same force
    /// and torque on each particle.
    #[test]
    fn action_equals_reaction(
        s in setup_strategy(0.05, 1.0, true, true),
        (mut a, mut b, n) in two_bodies(),
        overlap in 0.01f64..0.05,
    ) {
        let dist = (a.r + b.r) - overlap * a.r.min(b.r);
        place(&mut a, &mut b, n, dist);
        let half = 2.5 * CELL; // the origin is the centre of the middle cell
        let mut w1 = world_with(&s, V3::ZERO, half, 0.25, |w| {
            w.add_particle(a.spec()).unwrap();
            w.add_particle(b.spec()).unwrap();
        });
        let mut w2 = world_with(&s, V3::ZERO, half, 0.25, |w| {
            w.add_particle(b.spec()).unwrap();
            w.add_particle(a.spec()).unwrap();
        });
        w1.step().unwrap();
        w2.step().unwrap();
        // Ids: in w1 a = 0, b = 1; in w2 b = 0, a = 1.
        let (xa1, _, _, fa1, ta1) = state_of(&w1, 0);
        let (_, _, _, fb1, tb1) = state_of(&w1, 1);
        let (xa2, _, _, fa2, ta2) = state_of(&w2, 1);
        let (_, _, _, fb2, tb2) = state_of(&w2, 0);
        prop_assert_eq!(w1.contact_count(), 1, "still in contact after one step");
        // Scale of the comparisons (the force may vanish: clipped damping while separating);
        // 1e-15 N is 1e-10 of the weakest elastic force in these cases.
        let f = fa1.norm().max(fb1.norm()).max(fa2.norm()).max(fb2.norm()).max(1e-15);
        prop_assert!(close(fa1, -fb1, 1e-12 * f), "F_a {:?} F_b {:?}", fa1, fb1);
        prop_assert!(close(fa2, -fb2, 1e-12 * f), "F_a {:?} F_b {:?}", fa2, fb2);
        prop_assert!(close(xa1, xa2, 1e-12 * RMAX), "positions {:?} {:?}", xa1, xa2);
        prop_assert!(close(fa1, fa2, 1e-9 * f), "order: F_a {:?} vs {:?}", fa1, fa2);
        prop_assert!(close(fb1, fb2, 1e-9 * f), "order: F_b {:?} vs {:?}", fb1, fb2);
        let t = ta1.norm().max(tb1.norm()).max(f * RMAX);
        prop_assert!(close(ta1, ta2, 1e-9 * t), "order: T_a {:?} vs {:?}", ta1, ta2);
        prop_assert!(close(tb1, tb2, 1e-9 * t), "order: T_b {:?} vs {:?}", tb1, tb2);
        // Angular momentum: both forces act at one contact point (x_a + n·a_a = x_b − n·a_b)
        // and the rolling torques are opposite, so T_a + T_b + x_a × F_a + x_b × F_b = 0.
        let (xb1, ..) = state_of(&w1, 1);
        let l = ta1 + tb1 + xa1.cross(fa1) + xb1.cross(fb1);
        prop_assert!(l.norm() <= 1e-9 * t, "angular momentum not conserved: {:?}", l);
    }

    /// No force without overlap: separated spheres (gap from 1e-9 to 0.4 radii, within the
    /// Verlet skin so that the pair is in the list) and a sphere near each kind of wall feel
    /// gravity only, cohesion included.
    #[test]
    fn no_force_without_overlap(
        s in setup_strategy(0.05, 1.0, true, true),
        (mut a, mut b, n) in two_bodies(),
        gap_exp in -9.0f64..-0.4,
        g in v3(10.0),
        wall_n in unit(),
    ) {
        let gap = 10f64.powf(gap_exp) * RMAX;
        let dist = a.r + b.r + gap;
        place(&mut a, &mut b, n, dist);
        let half = 2.5 * CELL;
        // Still separated after one step: drop an approaching relative normal velocity (spins
        // and tangential motion do not close the gap; both feel the same gravity).
        let vn = (b.v - a.v).dot(n);
        if vn < 0.0 {
            b.v -= n * vn;
        }
        let mut w = world_with(&s, g, half, 0.25, |w| {
            w.add_particle(a.spec()).unwrap();
            w.add_particle(b.spec()).unwrap();
        });
        w.step().unwrap();
        let p = w.positions();
        let d = (p[1] - p[0]).norm();
        prop_assert!(d > a.r + b.r, "pair came into contact: gap {}", d - a.r - b.r);
        prop_assert_eq!(w.contact_count(), 0);
        for i in 0..2 {
            prop_assert_eq!(w.forces()[i], g * w.masses()[i], "particle {}", i);
            prop_assert_eq!(w.torques()[i], V3::ZERO);
        }
        // One sphere at the origin, `gap` from each kind of wall (the wall on the side −wall_n);
        // gravity along the wall so that it cannot close the gap within the step.
        let gt = g - wall_n * g.dot(wall_n);
        let c = Body { x: V3::ZERO, v: V3::ZERO, w: a.w, r: RMAX, m: a.m };
        let p = -wall_n * (RMAX + gap);
        let u = wall_n.any_perpendicular();
        for shape in [
            WallShape::Plane { point: p, normal: wall_n },
            WallShape::Rect { center: p, normal: wall_n, u, half_u: 2.0 * RMAX, half_v: 3.0 * RMAX },
            WallShape::Disk { center: p, normal: wall_n, radius: 2.0 * RMAX },
            // A tube (axis along u through +wall_n·(RMAX + gap)), the sphere inside it, whose
            // surface passes `gap` beyond the sphere on the −wall_n side.
            WallShape::Cylinder {
                base: wall_n * (RMAX + gap) - u * (3.0 * RMAX),
                axis: u,
                radius: 2.0 * RMAX + 2.0 * gap,
                length: 6.0 * RMAX,
            },
        ] {
            let mut w = world_with(&s, gt, half, 0.25, |w| {
                w.add_particle(c.spec()).unwrap();
                w.add_wall(Wall { shape, material: 2, motion: WallMotion::default() }).unwrap();
            });
            w.step().unwrap();
            prop_assert_eq!(w.wall_contact_count(), 0, "wall {:?}", shape);
            prop_assert_eq!(w.forces()[0], gt * w.masses()[0], "wall {:?}", shape);
            prop_assert_eq!(w.torques()[0], V3::ZERO, "wall {:?}", shape);
            prop_assert_eq!(w.wall_forces()[0], V3::ZERO);
        }
    }

    /// No energy gain with damping (e < 1): an oblique two-sphere collision with friction, spin
    /// and rolling resistance ends with total energy ≤ the initial one (within round-off).
    #[test]
    fn no_energy_gain_two_spheres(
        s in setup_strategy(0.05, 0.99, false, true),
        (mut a, mut b, n) in two_bodies(),
        speed in 0.05f64..1.0,
    ) {
        let dist = a.r + b.r + 1e-6;
        place(&mut a, &mut b, n, dist);
        // Approach along n with the given normal speed, keep random tangential parts.
        a.v = a.v - n * a.v.dot(n) + n * speed;
        b.v = b.v - n * b.v.dot(n) - n * speed;
        let mut w = world_with(&s, V3::ZERO, 10.0 * CELL, 0.5, |w| {
            w.add_particle(a.spec()).unwrap();
            w.add_particle(b.spec()).unwrap();
        });
        let e0 = w.energy().total();
        let (touched, e1) = collide(&mut w);
        prop_assert!(touched);
        prop_assert!(e1 <= e0 * (1.0 + 1e-12), "energy gain: {} -> {} ({:e})", e0, e1, (e1 - e0) / e0);
    }

    /// No energy gain with damping (e < 1): a sphere hitting a rigid plane obliquely, with
    /// friction, spin and rolling resistance.
    #[test]
    fn no_energy_gain_sphere_wall(
        s in setup_strategy(0.05, 0.99, false, true),
        (mut a, _b, n) in two_bodies(),
        speed in 0.05f64..1.0,
    ) {
        a.x = V3::ZERO;
        a.v = a.v - n * a.v.dot(n) + n * speed;
        let mut w = world_with(&s, V3::ZERO, 10.0 * CELL, 0.5, |w| {
            w.add_particle(a.spec()).unwrap();
            w.add_wall(Wall {
                shape: WallShape::Plane { point: n * (a.r + 1e-6), normal: -n },
                material: 2,
                motion: WallMotion::default(),
            })
            .unwrap();
        });
        let e0 = w.energy().total();
        let (touched, e1) = collide(&mut w);
        prop_assert!(touched);
        prop_assert!(e1 <= e0 * (1.0 + 1e-12), "energy gain: {} -> {} ({:e})", e0, e1, (e1 - e0) / e0);
    }
}

/// Step until a contact has begun and ended; returns (touched, total energy after).
fn collide(w: &mut World) -> (bool, f64) {
    let mut touched = false;
    for _ in 0..200_000 {
        w.step().unwrap();
        let c = w.contact_count() + w.wall_contact_count();
        if c > 0 {
            touched = true;
        } else if touched {
            break;
        }
    }
    let c = w.contact_count() + w.wall_contact_count();
    (touched && c == 0, w.energy().total())
}

// -------------------------------------------------------------------------------------------
// Rotation invariance
// -------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug)]
struct Rot([[f64; 3]; 3]);

impl Rot {
    fn from_quaternion(q: [f64; 4]) -> Rot {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        let [w, x, y, z] = q.map(|c| c / n);
        Rot([
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ])
    }
    fn apply(&self, v: V3) -> V3 {
        let m = &self.0;
        V3::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        )
    }
    fn shape(&self, s: WallShape) -> WallShape {
        match s {
            WallShape::Plane { point, normal } => WallShape::Plane {
                point: self.apply(point),
                normal: self.apply(normal),
            },
            WallShape::Rect {
                center,
                normal,
                u,
                half_u,
                half_v,
            } => WallShape::Rect {
                center: self.apply(center),
                normal: self.apply(normal),
                u: self.apply(u),
                half_u,
                half_v,
            },
            WallShape::Disk {
                center,
                normal,
                radius,
            } => WallShape::Disk {
                center: self.apply(center),
                normal: self.apply(normal),
                radius,
            },
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => WallShape::Cylinder {
                base: self.apply(base),
                axis: self.apply(axis),
                radius,
                length,
            },
        }
    }
}

/// Steps of the rotation test (about 0.6 ms: each sphere meets its target once).
const ROT_STEPS: u64 = 600;
/// Initial distance of each thrown sphere from its target surface.
const GAP: f64 = 0.02 * RMAX;

/// Random part of one thrown sphere.
#[derive(Clone, Copy, Debug)]
struct Throw {
    /// Tilt of the approach direction (each component in ±1).
    tilt: V3,
    /// Approach speed (m/s).
    speed: f64,
    /// Tangential velocity (m/s).
    slide: V3,
    spin: V3,
    radius: f64,
    material: u32,
}

fn throw() -> impl Strategy<Value = Throw> {
    (
        v3(1.0),
        0.2f64..0.6,
        v3(0.2),
        v3(100.0),
        0.8 * RMAX..=RMAX,
        0u32..2,
    )
        .prop_map(|(tilt, speed, slide, spin, radius, material)| Throw {
            tilt,
            speed,
            slide,
            spin,
            radius,
            material,
        })
}

/// A sphere thrown at the point `target` of a surface with unit normal `dir` (pointing from the
/// sphere side into the surface), along `dir` tilted by `t.tilt` (up to about 30°), starting
/// `GAP` from the surface's tangent plane; the sliding part of the velocity is parallel to it.
fn aim(t: &Throw, target: V3, dir: V3) -> Body {
    let d = (dir + t.tilt * 0.35).normalized().unwrap_or(dir);
    let x = target - d * ((t.radius + GAP) / d.dot(dir));
    Body {
        x,
        v: d * t.speed + (t.slide - dir * t.slide.dot(dir)),
        w: t.spin,
        r: t.radius,
        m: t.material,
    }
}

/// The scene: a floor plane, a vertical tube, a tilted rectangle and a disk; one sphere thrown
/// at each wall (from inside the tube) and two spheres thrown at each other, far enough apart
/// that each sphere has exactly one collision (the property checks that each is touched). A
/// chain of collisions would amplify round-off beyond the tolerance: a single Hertz contact
/// already turns a position difference into a velocity difference about R/δ_max ≈ 100 times
/// larger (relative).
fn scene(th: &[Throw; 6]) -> (Vec<Body>, Vec<WallShape>) {
    let walls = vec![
        WallShape::Plane {
            point: V3::new(0.0, 0.0, -6.0 * RMAX),
            normal: V3::new(0.05, -0.1, 1.0),
        },
        WallShape::Cylinder {
            base: V3::new(0.0, 0.0, -6.0 * RMAX),
            axis: V3::Z,
            radius: 9.0 * RMAX,
            length: 14.0 * RMAX,
        },
        WallShape::Rect {
            center: V3::new(-4.0 * RMAX, -3.0 * RMAX, 5.0 * RMAX),
            normal: V3::new(0.3, 0.2, -1.0),
            u: V3::X,
            half_u: 2.5 * RMAX,
            half_v: 2.0 * RMAX,
        },
        WallShape::Disk {
            center: V3::new(4.0 * RMAX, -4.0 * RMAX, 0.0),
            normal: V3::new(-1.0, 0.2, 0.1),
            radius: 2.0 * RMAX,
        },
    ];
    let floor_n = V3::new(0.05, -0.1, 1.0).normalized().unwrap();
    let floor_at = |x: f64, y: f64| -> V3 {
        // The point of the floor plane below (x, y).
        let p = V3::new(0.0, 0.0, -6.0 * RMAX);
        let z = p.z - (floor_n.x * x + floor_n.y * y) / floor_n.z;
        V3::new(x, y, z)
    };
    let rect_n = V3::new(0.3, 0.2, -1.0).normalized().unwrap();
    let disk_n = V3::new(-1.0, 0.2, 0.1).normalized().unwrap();
    let bodies = vec![
        aim(&th[0], floor_at(-4.0 * RMAX, 4.0 * RMAX), -floor_n),
        // The tube wall at +y, from inside.
        aim(&th[1], V3::new(0.0, 9.0 * RMAX, 0.0), V3::Y),
        aim(
            &th[2],
            V3::new(-4.0 * RMAX, -3.0 * RMAX, 5.0 * RMAX),
            -rect_n,
        ),
        aim(&th[3], V3::new(4.0 * RMAX, -4.0 * RMAX, 0.0), -disk_n),
    ];
    // A pair thrown at each other along one (tilted) line through (3, 3, 2)·RMAX, 2·GAP apart.
    let mut bodies = bodies;
    let meet = V3::new(3.0 * RMAX, 3.0 * RMAX, 2.0 * RMAX);
    let d = (V3::X + th[4].tilt * 0.35).normalized().unwrap_or(V3::X);
    for (t, side) in [(&th[4], -1.0), (&th[5], 1.0)] {
        bodies.push(Body {
            x: meet + d * (side * (t.radius + GAP)),
            v: d * (-side * t.speed) + (t.slide - d * t.slide.dot(d)),
            w: t.spin,
            r: t.radius,
            m: t.material,
        });
    }
    (bodies, walls)
}

fn run_scene(
    s: &Setup,
    rot: Option<Rot>,
    bodies: &[Body],
    walls: &[WallShape],
    gravity: V3,
) -> (World, Vec<bool>) {
    let r = |v: V3| rot.map_or(v, |q| q.apply(v));
    let mut w = world_with(s, r(gravity), 16.0 * RMAX, 0.5, |w| {
        for b in bodies {
            w.add_particle(ParticleSpec {
                position: r(b.x),
                velocity: r(b.v),
                omega: r(b.w),
                ..b.spec()
            })
            .unwrap();
        }
        for &shape in walls {
            let shape = rot.map_or(shape, |q| q.shape(shape));
            w.add_wall(Wall {
                shape,
                material: 2,
                motion: WallMotion::default(),
            })
            .unwrap();
        }
    });
    // Which particles (by id) have felt more than gravity.
    let mut touched = vec![false; bodies.len()];
    for _ in 0..ROT_STEPS {
        w.step().unwrap();
        for (i, &id) in w.ids().iter().enumerate() {
            if w.forces()[i] != w.config().gravity * w.masses()[i] {
                touched[id as usize] = true;
            }
        }
    }
    (w, touched)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(32), ..ProptestConfig::default() })]

    /// Rotating the whole scene (particles, spins, walls, gravity) by a random rotation rotates
    /// the trajectories: after ROT_STEPS steps positions, velocities and spins agree with the
    /// rotated original to 1e-9 relative (bits need not match: the grid order differs).
    ///
    /// Rolling::ConstantTorque is left out: its torque −μ_r R* F_n ω̂_rel is discontinuous at
    /// ω_rel = 0 and explicit stepping drives ω_rel into a chatter around 0 where the direction
    /// ω̂_rel (hence a full-size torque) is set by round-off. Round-off differences between the
    /// two orientations then grow past the tolerance (seen: 5e-9 of the spin with Hooke + SJKR,
    /// no friction), which is chaos, not a lack of covariance; every other slot is continuous.
    ///
    /// With the sliding rescale of the tangential spring as it is (ξ = (F_cap − γ_t v_t)/k_t) a
    /// few cases in 10 000 fail at 1e-9..3e-9: at the onset of a sliding Hertz contact
    /// ξ ∝ δ^(−1/4) turns the round-off of the first, tiny overlap into a 1e-8 force difference
    /// that the spring remembers (the stored seed reproduces one; see tests/oblique_sliding.rs).
    /// With ξ = F_cap/k_t, 4000 cases stay below 3.5e-11.
    #[test]
    fn invariant_under_rotation(
        s in setup_strategy(0.3, 0.9, true, false),
        q in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
            .prop_filter("non-degenerate quaternion", |q| q.0 * q.0 + q.1 * q.1 + q.2 * q.2 + q.3 * q.3 > 0.05),
        th in prop::array::uniform6(throw()),
    ) {
        let rot = Rot::from_quaternion([q.0, q.1, q.2, q.3]);
        let (bodies, walls) = scene(&th);
        let g = V3::new(0.0, 0.0, -9.81);
        let (w0, c0) = run_scene(&s, None, &bodies, &walls, g);
        let (w1, _) = run_scene(&s, Some(rot), &bodies, &walls, g);
        prop_assert!(c0.iter().all(|&t| t), "a sphere missed its target: {:?}", c0);
        let n = bodies.len() as u32;
        let vmax = (0..n).map(|id| state_of(&w0, id).1.norm()).fold(0.0, f64::max);
        let wmax = (0..n).map(|id| state_of(&w0, id).2.norm()).fold(0.0, f64::max);
        let mut err = [0.0f64; 3];
        for id in 0..n {
            let (x0, v0, om0, ..) = state_of(&w0, id);
            let (x1, v1, om1, ..) = state_of(&w1, id);
            err[0] = err[0].max((rot.apply(x0) - x1).norm() / RMAX);
            err[1] = err[1].max((rot.apply(v0) - v1).norm() / vmax);
            err[2] = err[2].max((rot.apply(om0) - om1).norm() / wmax);
        }
        prop_assert!(err[0] < 1e-9, "positions differ by {:e} of R", err[0]);
        prop_assert!(err[1] < 1e-9, "velocities differ by {:e} of the largest", err[1]);
        prop_assert!(err[2] < 1e-9, "spins differ by {:e} of the largest", err[2]);
    }
}
