//! The pair pass over particle blocks (core/src/world.rs `compute_forces`, core/src/contact.rs
//! `pairs::pair_block`): each block adds its contacts to its own particles directly and to
//! particles of other blocks through spill slots. Nothing may be lost or counted twice: in a
//! dense cloud of 3000 spheres in 3 blocks, without gravity or walls, the contact forces sum to
//! zero and the contact torques balance the moments of the forces, at every step. The cloud's
//! state hash is also a golden (a dense scene: the summation order of every force shows in it)
//! and the same for 1, 2 and 4 threads; so is the same cloud under every contact model.
use tsubu_core::insert::{fill_random, FractionBasis, InitialVelocity, Region, SizeDistribution};
use tsubu_core::simd::Isa;
use tsubu_core::*;

const PROPS: PairProps = PairProps {
    restitution: 0.6,
    friction: 0.5,
    rolling_friction: 0.1,
    rolling_damping: 0.3,
    cohesion: 0.0,
};

fn cloud(n: u32) -> World {
    let model = ContactModel {
        rolling: Rolling::ElasticPlastic,
        ..ContactModel::default()
    };
    cloud_with(n, 5e-6, model, PROPS, false)
}

/// A cloud of two sizes with the given contact model; with `two_materials`, every other
/// particle is of a second, stiffer and lighter material, whose pairs have other coefficients
/// (restitution, friction, rolling friction and damping, cohesion).
fn cloud_with(
    n: u32,
    dt: f64,
    model: ContactModel,
    props: PairProps,
    two_materials: bool,
) -> World {
    let half = 0.016;
    let mut cfg = WorldConfig::new(
        dt,
        V3::new(-2.0 * half, -2.0 * half, -2.0 * half),
        V3::new(2.0 * half, 2.0 * half, 2.0 * half),
        1.0e-3,
        n,
    );
    cfg.gravity = V3::ZERO;
    cfg.skin = 0.3e-3;
    cfg.contact = model;
    cfg.default_pair = props;
    let mut w = World::new(cfg).unwrap();
    let m = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let dist = SizeDistribution {
        sizes: vec![(1.0e-3, 0.5), (0.7e-3, 0.5)],
        basis: FractionBasis::Mass,
    };
    fill_random(
        &mut w,
        Region::Box {
            lo: V3::new(-half, -half, -half),
            hi: V3::new(half, half, half),
        },
        n,
        &dist,
        m,
        InitialVelocity {
            velocity: V3::ZERO,
            jitter: V3::new(0.3, 0.3, 0.3),
        },
        7,
        1000,
    )
    .unwrap();
    if two_materials {
        // The same particles, every other one of a second, stiffer and lighter material.
        let mut w2 = World::new(*w.config()).unwrap();
        let m1 = w2.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
        let m2 = w2.add_material(Material::new(2e7, 0.25, 1500.0)).unwrap();
        let stiff = PairProps {
            restitution: 0.4,
            friction: 0.3,
            rolling_friction: 0.2,
            rolling_damping: 0.5,
            cohesion: 0.5 * props.cohesion,
        };
        w2.set_pair(m1, m2, stiff).unwrap();
        w2.set_pair(m2, m2, stiff).unwrap();
        for i in 0..w.len() {
            let mut sp = ParticleSpec::at(w.positions()[i], w.radii()[i], [m1, m2][i % 2]);
            sp.velocity = w.velocities()[i];
            w2.add_particle(sp).unwrap();
        }
        return w2;
    }
    w
}

/// A converging cloud: every particle moves towards the centre, so contacts form everywhere.
fn converging(n: u32) -> World {
    let w = converge(cloud(n));
    assert_eq!(w.len(), n as usize);
    w
}

/// Every particle of `w` also moves towards the centre (100 /s times its distance).
fn converge(mut w: World) -> World {
    for i in 0..w.len() {
        let x = w.positions()[i];
        let v = w.velocities()[i];
        w.set_velocity(i, v - x * 100.0, V3::ZERO).unwrap();
    }
    w
}

/// Re-mint only with a commit that changes the arithmetic on purpose (see tests/determinism.rs).
const GOLDEN_CLOUD: u64 = 0xfe9a25ead6800636;

#[test]
fn dense_cloud_golden_for_1_2_4_threads() {
    let run = || {
        let mut w = converging(3000);
        w.run(300).unwrap();
        w.state_hash()
    };
    let one = run();
    assert_eq!(one, GOLDEN_CLOUD, "golden moved: got {one:#018x}");
    #[cfg(feature = "rayon")]
    for t in [2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap();
        assert_eq!(pool.install(run), one, "{t} threads");
    }
}

/// The contact models of the golden and trap tests: name, model, pair properties, two
/// materials, golden hash of the converging cloud after 1500 steps.
type ModelCase = (&'static str, ContactModel, PairProps, bool, u64);

fn model_cases() -> [ModelCase; 10] {
    let props = PROPS;
    let coh = PairProps {
        cohesion: 3e4,
        ..props
    };
    let hooke = |s| NormalModel::Hooke { stiffness: s };
    let given = hooke(HookeStiffness::Given(2e3));
    let d = ContactModel::default();
    let cdt = Rolling::ConstantTorque;
    let epsd = Rolling::ElasticPlastic;
    [
        ("hertz", d, props, false, 0x55af93f8a590add9),
        (
            "hertz, constant-torque rolling",
            ContactModel { rolling: cdt, ..d },
            props,
            false,
            0x2a109ce744d1b99d,
        ),
        (
            "hertz, two materials, constant-torque rolling",
            ContactModel { rolling: cdt, ..d },
            props,
            true,
            0x8a2f4370f899e623,
        ),
        (
            "hertz, clipped, elastic-plastic rolling, two materials",
            ContactModel {
                damping: Damping::Clipped,
                rolling: epsd,
                ..d
            },
            props,
            true,
            0x4b20b2adfe42583b,
        ),
        (
            "hertz, SJKR cohesion",
            ContactModel {
                cohesion: Cohesion::Sjkr,
                ..d
            },
            coh,
            false,
            0x252786d2f4e07301,
        ),
        (
            "hertz, SJKR cohesion, two materials",
            ContactModel {
                cohesion: Cohesion::Sjkr,
                ..d
            },
            coh,
            true,
            0x10f766c5de4a0824,
        ),
        (
            "hooke (given k), no tangential",
            ContactModel {
                normal: given,
                tangential: Tangential::None,
                ..d
            },
            props,
            false,
            0x361df4ed2f86a058,
        ),
        (
            "hooke (from velocity), clipped, two materials",
            ContactModel {
                normal: hooke(HookeStiffness::FromVelocity(1.0)),
                damping: Damping::Clipped,
                ..d
            },
            props,
            true,
            0xc0d024713331215a,
        ),
        (
            "hooke (given k), elastic-plastic rolling, cohesion",
            ContactModel {
                normal: given,
                rolling: epsd,
                cohesion: Cohesion::Sjkr,
                ..d
            },
            coh,
            false,
            0x3c754b98887ea90c,
        ),
        (
            "hertz, no tangential, constant-torque rolling",
            ContactModel {
                tangential: Tangential::None,
                rolling: cdt,
                ..d
            },
            props,
            false,
            0x44f48cae0b8ef1af,
        ),
    ]
}

/// The contact models of the pair kernel, each in a dense converging cloud (3000 particles in
/// 3 blocks; two materials with their own pair coefficients where marked). The goldens were
/// minted with the batch kernel this one replaced (the kernel of `d97620e` with blocks of
/// 1024), so they hold the bits of every model, and the order of each particle's sums,
/// across that change.
#[test]
fn every_contact_model_keeps_its_golden() {
    let cases = model_cases();
    // Every instruction set the pair kernel is compiled for and this processor has (the
    // baseline always; AVX2 and AVX-512 on x86-64 processors with them) gives the golden.
    let isas: Vec<Isa> = Isa::ALL
        .into_iter()
        .filter(|i| i.supported() == *i)
        .collect();
    println!("instruction sets tested: {isas:?}");
    let mut got = Vec::new();
    for (name, model, pp, two, _) in cases {
        for &isa in &isas {
            let mut w = converge(cloud_with(3000, 2e-6, model, pp, two));
            w.set_isa_limit(Some(isa));
            assert_eq!(w.isa(), isa);
            let mut most = 0.0f64;
            for _ in 0..6 {
                w.run(250).unwrap();
                most = most.max(w.contact_count() as f64 / w.len() as f64);
            }
            got.push((name, isa, w.state_hash(), most));
        }
    }
    for (name, isa, h, most) in &got {
        println!("{name} ({isa:?}): {h:#018x}, at most {most:.2} pair contacts per particle");
    }
    for (name, isa, h, most) in &got {
        let case = cases.iter().find(|c| c.0 == *name).unwrap();
        // Dense: most particles touch others, many across blocks, so the order of their sums
        // shows in the hash.
        assert!(
            *most > 0.9,
            "{name}: only {most:.2} pair contacts per particle"
        );
        assert_eq!(*h, case.4, "{name} ({isa:?}): golden moved: got {h:#018x}");
    }
}

#[test]
fn block_split_loses_no_contact_force_or_torque() {
    let n = 3000;
    let mut w = converging(n);
    let mut max_contacts = 0.0f64;
    for step in 0..600 {
        w.step().unwrap();
        let (mut f, mut scale, mut l, mut lscale) = (V3::ZERO, 0.0, V3::ZERO, 0.0);
        for i in 0..w.len() {
            let (x, fi, ti) = (w.positions()[i], w.forces()[i], w.torques()[i]);
            f += fi;
            scale += fi.norm();
            l += x.cross(fi) + ti;
            lscale += x.norm() * fi.norm() + ti.norm();
        }
        assert!(
            f.norm() <= 1e-12 * scale.max(1e-30),
            "step {step}: forces sum to {f:?} (sum of magnitudes {scale:e})"
        );
        assert!(
            l.norm() <= 1e-10 * lscale.max(1e-30),
            "step {step}: moments sum to {l:?} (sum of magnitudes {lscale:e})"
        );
        max_contacts = max_contacts.max(w.contact_count() as f64 / w.len() as f64);
    }
    println!("pair contacts per particle: at most {max_contacts:.2}");
    // The cloud was dense enough that most particles touched several others (many pairs with
    // partners in other blocks of 1024 particles).
    assert!(
        max_contacts > 1.5,
        "pair contacts per particle at most {max_contacts}"
    );
}

/// Hosts such as OpenFOAM (`FOAM_SIGFPE`) trap invalid operations, divisions by zero and
/// overflows. The pair kernel evaluates both sides of every choice in its SIMD lanes and keeps
/// one: the other side must not raise a flag either (a contact without tangential load, two
/// particles spinning alike, a new contact with zero history). Every contact model of the
/// golden test, on every instruction set this processor has, in the dense converging cloud
/// with the traps on: a flag kills the test with SIGFPE. (glibc on x86-64 only:
/// `feenableexcept`.)
#[cfg(all(
    target_os = "linux",
    target_env = "gnu",
    target_arch = "x86_64",
    feature = "rayon"
))]
#[test]
fn no_contact_model_raises_a_floating_point_exception() {
    use std::os::raw::c_int;
    extern "C" {
        fn feenableexcept(excepts: c_int) -> c_int;
        fn fedisableexcept(excepts: c_int) -> c_int;
    }
    // <fenv.h> on x86-64: FE_INVALID, FE_DIVBYZERO, FE_OVERFLOW.
    const TRAPS: c_int = 0x01 | 0x04 | 0x08;
    let models = model_cases();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for isa in Isa::ALL {
        if isa.supported() != isa {
            continue;
        }
        for (name, model, pp, two, _) in models.iter() {
            let mut w = converge(cloud_with(3000, 2e-6, *model, *pp, *two));
            w.set_isa_limit(Some(isa));
            let contacts = pool.install(|| {
                // SAFETY: glibc's feenableexcept/fedisableexcept change this thread's
                // floating-point control word only; the world runs on this thread (one worker).
                unsafe { feenableexcept(TRAPS) };
                let r = w.run(800);
                unsafe { fedisableexcept(TRAPS) };
                r.unwrap();
                w.contact_count()
            });
            println!("{isa:?}, {name}: {contacts} contacts after 800 steps, no trap");
            assert!(contacts > 400, "{isa:?}, {name}: only {contacts} contacts");
        }
    }
}
