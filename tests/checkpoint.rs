//! Checkpoints: a restored world continues bit for bit; damaged checkpoints are errors, never
//! panics.

mod common;
use proptest::prelude::*;
use std::path::Path;
use tsubu::checkpoint::{self, CheckpointError};
use tsubu::scene::Scene;
use tsubu_core::World;

fn small_box() -> Scene {
    Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_box.toml")).unwrap()
}

fn world_at(n: u64) -> World {
    let mut w = small_box().build().unwrap();
    w.run(n).unwrap();
    w
}

const N: u64 = 150;
const M: u64 = 300;

#[test]
fn restore_continues_bit_for_bit() {
    let mut straight = world_at(0);
    straight.run(M).unwrap();
    let golden = straight.state_hash();

    let mid = world_at(N);
    assert!(
        mid.contact_count() > 0,
        "the checkpoint should hold contact history"
    );
    let text = checkpoint::to_string(&mid).unwrap();
    let mut restored = checkpoint::from_str(&text).unwrap();
    assert_eq!(restored.state_hash(), mid.state_hash());
    assert_eq!(restored.step_count(), N);
    restored.run(M - N).unwrap();
    assert_eq!(restored.state_hash(), golden);

    // Through a file, too.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("checkpoint_test");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("mid.json");
    checkpoint::save(&mid, &p).unwrap();
    let mut from_file = checkpoint::load(&p).unwrap();
    from_file.run(M - N).unwrap();
    assert_eq!(from_file.state_hash(), golden);
}

#[test]
fn checkpoint_of_a_fresh_world_restores() {
    let w = world_at(0);
    let mut r = checkpoint::from_str(&checkpoint::to_string(&w).unwrap()).unwrap();
    let mut w = w;
    w.run(20).unwrap();
    r.run(20).unwrap();
    assert_eq!(w.state_hash(), r.state_hash());
}

#[test]
fn header_names_format_and_version() {
    let text = checkpoint::to_string(&world_at(10)).unwrap();
    let head = text.lines().next().unwrap();
    assert!(
        head.starts_with("{\"format\":\"tsubu-checkpoint\""),
        "{head}"
    );
    assert!(head.contains(&format!("\"tsubu_version\":\"{}\"", tsubu_core::VERSION)));
}

#[test]
fn other_version_is_refused() {
    let text = checkpoint::to_string(&world_at(10)).unwrap();
    let bad = text.replacen(
        &format!("\"tsubu_version\":\"{}\"", tsubu_core::VERSION),
        "\"tsubu_version\":\"0.0.1-old\"",
        1,
    );
    let e = checkpoint::from_str(&bad).expect_err("must fail");
    assert!(matches!(e, CheckpointError::Version { .. }), "{e}");
    let s = e.to_string();
    assert!(
        s.contains("0.0.1-old") && s.contains(tsubu_core::VERSION),
        "{s}"
    );

    let bad = text.replacen("\"format_version\":1", "\"format_version\":2", 1);
    let e = checkpoint::from_str(&bad).expect_err("must fail");
    assert!(matches!(e, CheckpointError::Version { .. }), "{e}");
}

#[test]
fn truncated_is_refused() {
    let text = checkpoint::to_string(&world_at(N)).unwrap();
    for cut in [0, 1, 10, text.len() / 3, text.len() / 2, text.len() - 3] {
        let e = checkpoint::from_str(&text[..cut]).expect_err("must fail");
        let s = e.to_string();
        assert!(
            s.contains("truncated") || s.contains("not a tsubu checkpoint"),
            "cut at {cut}: {s}"
        );
    }
}

#[test]
fn corrupted_is_refused() {
    let text = checkpoint::to_string(&world_at(N)).unwrap();
    let body_start = text.find('\n').unwrap() + 1;
    // Change one digit in the body.
    let mut bytes = text.clone().into_bytes();
    let k = (body_start..bytes.len())
        .find(|&k| bytes[k].is_ascii_digit() && bytes[k] != b'7')
        .unwrap();
    bytes[k] = b'7';
    let e = checkpoint::from_bytes(&bytes).expect_err("must fail");
    assert!(matches!(e, CheckpointError::Corrupted(_)), "{e}");
    assert!(e.to_string().contains("checksum"), "{e}");
    // Garbage and non-UTF-8.
    for junk in [&b"hello"[..], b"{}\n{}", b"\xff\xfe\n\x00", b"\n\n"] {
        let e = checkpoint::from_bytes(junk).expect_err("must fail");
        assert!(e.to_string().contains("not a tsubu checkpoint"), "{e}");
    }
}

/// A body that is changed consistently (checksum recomputed) still fails the consistency or
/// hash checks instead of panicking.
#[test]
fn consistent_looking_tampering_is_refused() {
    let text = checkpoint::to_string(&world_at(N)).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let body = body.trim_end_matches('\n');
    let retag = |new_body: &str| -> String {
        let mut h: serde_json::Value = serde_json::from_str(head).unwrap();
        let mut f = tsubu_core::hash::Fnv1a::new();
        f.bytes(new_body.as_bytes());
        h["body_bytes"] = new_body.len().into();
        h["body_fnv1a"] = format!("{:016x}", f.finish()).into();
        format!("{h}\n{new_body}\n")
    };
    // Sanity: retagging an unchanged body restores.
    checkpoint::from_str(&retag(body)).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(body).unwrap();
    let obj = v.as_object_mut().unwrap();
    let mut cases: Vec<String> = Vec::new();
    // Drop a field.
    let mut c = obj.clone();
    let key = c.keys().next().unwrap().clone();
    c.remove(&key);
    cases.push(serde_json::Value::Object(c).to_string());
    // Shorten a per-particle array.
    for (k, val) in obj.iter() {
        if let Some(a) = val.as_array() {
            if a.len() == 216 {
                let mut c = obj.clone();
                c.insert(k.clone(), serde_json::Value::Array(a[..100].to_vec()));
                cases.push(serde_json::Value::Object(c).to_string());
            }
        }
    }
    assert!(cases.len() > 3);
    // Replace the body by valid JSON of another shape.
    cases.push("[1, 2, 3]".into());
    cases.push("null".into());
    for c in cases {
        let r = checkpoint::from_str(&retag(&c));
        assert!(r.is_err(), "tampered checkpoint accepted");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]
    /// Any truncation or byte flip is an error (the checksum sees it), never a panic.
    #[test]
    fn damage_never_panics(cut in 0.0f64..1.0, pos in 0.0f64..1.0, byte in any::<u8>()) {
        thread_local! {
            static TEXT: Vec<u8> = checkpoint::to_string(&world_at(40)).unwrap().into_bytes();
        }
        TEXT.with(|t| {
            let n = ((t.len() as f64) * cut) as usize;
            prop_assert!(checkpoint::from_bytes(&t[..n]).is_err());
            let mut b = t.clone();
            let k = ((b.len() as f64) * pos) as usize % b.len();
            if b[k] != byte {
                b[k] = byte;
                // A flip in the header's insignificant spots (e.g. the time's digits) can be
                // harmless; any other flip must be caught. Either way: no panic.
                let r = checkpoint::from_bytes(&b);
                let head_len = t.iter().position(|&c| c == b'\n').unwrap();
                if k > head_len {
                    prop_assert!(r.is_err());
                }
            }
            Ok(())
        })?;
    }
}

/// The small box with its walls tilted: normals and a rectangle axis that are not unit vectors
/// and not perpendicular, so that the stored (normalised) shapes do not renormalise to the same
/// bits.
fn tilted_box() -> Scene {
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_box.toml"),
    )
    .unwrap()
    .replace("normal = [-1.0, 0.0, 0.0]", "normal = [-1.0, 0.0, 20.0]")
    .replace("u = [1.0, 0.0, 0.0]", "u = [1.0, 0.3, 0.7]");
    Scene::parse(&src, "tilted.toml", "tilted").unwrap()
}

/// Regression (fuzz/regressions/scene/ckpt-wall-renormalise-*): a world whose wall normal was
/// normalised from (-1, 0, 20) wrote a checkpoint that its own loader refused ("wall shape
/// not normalised": normalising the stored unit normal again moved its last bit). It must
/// restore, bit for bit, and continue as the original does.
#[test]
fn tilted_walls_restore_bit_for_bit() {
    let scene = tilted_box();
    let mut w = scene.build().unwrap();
    w.run(5).unwrap();
    let text = checkpoint::to_string(&w).unwrap();
    let mut r = checkpoint::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.state_hash(), w.state_hash());
    w.run(10).unwrap();
    r.run(10).unwrap();
    assert_eq!(r.state_hash(), w.state_hash());
}

/// A wall normal that is really not unit length (tampered, checksum recomputed) is still
/// refused.
#[test]
fn non_unit_wall_normal_is_refused() {
    let text = checkpoint::to_string(&world_at(0)).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let body = body.trim_end_matches('\n');
    let mut v: serde_json::Value = serde_json::from_str(body).unwrap();
    let walls = v["walls"].as_array_mut().expect("walls array");
    let shape = walls[0]["shape"]["Plane"]["normal"].clone();
    assert!(shape.is_object() || shape.is_array(), "{shape}");
    let z = if shape.is_array() {
        &mut walls[0]["shape"]["Plane"]["normal"][2]
    } else {
        &mut walls[0]["shape"]["Plane"]["normal"]["z"]
    };
    *z = serde_json::json!(1.001);
    let e = checkpoint::from_str(&retag(head, &v.to_string())).expect_err("must fail");
    let s = e.to_string();
    assert!(s.contains("wall shape"), "{s}");
}

/// The wall rows of a checkpoint (format 1) start per particle (`wall_start`, each particle's
/// entries with its index in `wall_p`), as written by the engine that stored them so; the
/// engine keeps only each particle block's first entry and reads the rows back from `wall_p`,
/// so entries out of particle order are refused.
#[test]
fn wall_rows_are_written_per_particle_and_read_in_order() {
    let mut w = common::falling_box(tsubu_core::Rolling::ElasticPlastic, 3000, 3000);
    w.run(170).unwrap();
    let text = checkpoint::to_string(&w).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let mut v: serde_json::Value = serde_json::from_str(body.trim_end_matches('\n')).unwrap();
    let ints = |x: &serde_json::Value| -> Vec<usize> {
        let a = x.as_array().expect("array");
        a.iter().map(|e| e.as_u64().unwrap() as usize).collect()
    };
    let (starts, p) = (ints(&v["lists"]["wall_start"]), ints(&v["lists"]["wall_p"]));
    let n = w.len();
    assert!(
        n > 2 * 1024 && p.len() > 100,
        "{n} particles, {} walls",
        p.len()
    );
    assert_eq!(starts.len(), n + 1);
    assert_eq!(starts[n], p.len());
    for i in 0..n {
        assert!(starts[i] <= starts[i + 1]);
        assert!(
            p[starts[i]..starts[i + 1]].iter().all(|&q| q == i),
            "row {i}"
        );
    }
    let mut back = checkpoint::from_str(&text).unwrap();
    back.run(20).unwrap();
    w.run(20).unwrap();
    assert_eq!(back.state_hash(), w.state_hash());
    // Rows that disagree with the entries' particles.
    let mut bad = v.clone();
    let ws = bad["lists"]["wall_start"].as_array_mut().unwrap();
    let at = starts.iter().position(|&s| s > 0).unwrap();
    ws[at] = serde_json::json!(starts[at] - 1);
    let e = checkpoint::from_str(&retag(head, &bad.to_string())).expect_err("must fail");
    assert!(e.to_string().contains("wall list"), "{e}");
    // Two entries of different particles swapped: out of order.
    let wp = v["lists"]["wall_p"].as_array_mut().unwrap();
    let last = wp.len() - 1;
    assert_ne!(wp[0], wp[last]);
    wp.swap(0, last);
    let e = checkpoint::from_str(&retag(head, &v.to_string())).expect_err("must fail");
    assert!(e.to_string().contains("wall list"), "{e}");
}

/// Rewrite a header around a changed body (length and checksum recomputed).
fn retag(head: &str, new_body: &str) -> String {
    let mut h: serde_json::Value = serde_json::from_str(head).unwrap();
    let mut f = tsubu_core::hash::Fnv1a::new();
    f.bytes(new_body.as_bytes());
    h["body_bytes"] = new_body.len().into();
    h["body_fnv1a"] = format!("{:016x}", f.finish()).into();
    format!("{h}\n{new_body}\n")
}

/// Capacities that cannot be reserved (a hand-edited checkpoint asking for 2^31 particles
/// and 2^32 pairs) are an error naming them, not an allocation failure that aborts.
#[test]
fn impossible_capacity_is_refused_not_aborted() {
    let text = checkpoint::to_string(&world_at(0)).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let body = body.trim_end_matches('\n');
    let mut v: serde_json::Value = serde_json::from_str(body).unwrap();
    let cap = &mut v["cfg"]["capacity"];
    assert!(cap.is_object(), "{v:.200}");
    cap["particles"] = serde_json::json!(u32::MAX / 2);
    cap["pairs"] = serde_json::json!(u32::MAX);
    cap["wall_contacts"] = serde_json::json!(u32::MAX);
    let e = checkpoint::from_str(&retag(head, &v.to_string())).expect_err("must fail");
    assert!(matches!(e, CheckpointError::TooLarge(_)), "{e}");
    let s = e.to_string();
    assert!(
        s.contains("cannot reserve memory") && s.contains("2147483647 particles"),
        "{s}"
    );
}

/// Every cut of a small checkpoint, at every byte, is refused with a truncation or "not a
/// checkpoint" error (none panics, none restores).
#[test]
fn every_truncation_is_refused() {
    let mut w = small_box().build().unwrap();
    w.run(3).unwrap();
    let text = checkpoint::to_string(&w).unwrap().into_bytes();
    // The trailing newline is optional: cutting only it leaves a complete checkpoint.
    for cut in 0..text.len() - 1 {
        let e = match checkpoint::from_bytes(&text[..cut]) {
            Ok(_) => panic!("cut at {cut} of {} restored", text.len()),
            Err(e) => e,
        };
        assert!(
            matches!(
                e,
                CheckpointError::Truncated { .. } | CheckpointError::NotACheckpoint(_)
            ),
            "cut at {cut}: {e}"
        );
    }
    checkpoint::from_bytes(&text[..text.len() - 1]).unwrap();
    // Seeds for the fuzz target `checkpoint` (fuzz/corpus/checkpoint/): mode 0 is a whole
    // file, mode 1 a body (the target writes the header).
    if let Some(dir) = std::env::var_os("TSUBU_FUZZ_SEEDS") {
        let dir = Path::new(&dir);
        std::fs::create_dir_all(dir).unwrap();
        let nl = text.iter().position(|&b| b == b'\n').unwrap();
        // And of a world of 4 particles (small inputs run faster).
        let src = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_box.toml"),
        )
        .unwrap()
        .replace("spacing = 0.0021", "count = 4\nspacing = 0.0021");
        let mut w4 = Scene::parse(&src, "four.toml", "four")
            .unwrap()
            .build()
            .unwrap();
        w4.run(30).unwrap();
        let t4 = checkpoint::to_string(&w4).unwrap().into_bytes();
        let nl4 = t4.iter().position(|&b| b == b'\n').unwrap();
        for (name, mode, bytes) in [
            ("file", 0u8, &text[..]),
            ("file-cut", 0, &text[..text.len() / 2]),
            ("body", 1, &text[nl + 1..text.len() - 1]),
            ("file4", 0, &t4[..]),
            ("body4", 1, &t4[nl4 + 1..t4.len() - 1]),
        ] {
            let mut seed = vec![mode];
            seed.extend_from_slice(bytes);
            std::fs::write(dir.join(format!("seed-{name}")), seed).unwrap();
        }
    }
}

/// Errors of `checkpoint::load` name the file.
#[test]
fn load_errors_name_the_file() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("checkpoint_test");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("cut.json");
    let text = checkpoint::to_string(&world_at(0)).unwrap();
    std::fs::write(&p, &text[..text.len() / 2]).unwrap();
    let e = checkpoint::load(&p).expect_err("must fail");
    let s = e.to_string();
    assert!(s.contains("cut.json") && s.contains("truncated"), "{s}");
    let e = checkpoint::load(dir.join("missing.json")).expect_err("must fail");
    assert!(matches!(e, CheckpointError::Io { .. }), "{e}");
}

/// External loads exist only once set: a dry world stores (and its step reads) none; setting a
/// zero load creates them, costs 48 B per particle and changes no bit; a world with real loads
/// round-trips through a checkpoint and continues bit for bit; a dry or all-zero checkpoint
/// restores dry.
#[test]
fn external_loads_are_stored_only_once_set_and_restore() {
    use tsubu_core::V3;
    let mut dry = world_at(N);
    assert!(dry.external_forces().is_empty() && dry.external_torques().is_empty());
    let mut zero = world_at(N);
    zero.set_external(0, V3::ZERO, V3::ZERO).unwrap();
    assert_eq!(zero.external_forces().len(), zero.len());
    assert_eq!(zero.external_torques().len(), zero.len());
    assert_eq!(zero.state_hash(), dry.state_hash());
    let (used_dry, used_zero) = (dry.memory_bytes().1, zero.memory_bytes().1);
    assert_eq!(used_zero - used_dry, 48 * zero.len() as u64);
    dry.run(M - N).unwrap();
    zero.run(M - N).unwrap();
    assert_eq!(zero.state_hash(), dry.state_hash());
    // Real loads change the run and survive a checkpoint.
    let mut wet = world_at(N);
    for i in 0..wet.len() {
        let f = V3::new(0.0, 0.0, 1e-7 * i as f64);
        wet.set_external(i, f, V3::new(1e-10, 0.0, 0.0)).unwrap();
    }
    let mut restored = checkpoint::from_str(&checkpoint::to_string(&wet).unwrap()).unwrap();
    assert_eq!(restored.external_forces(), wet.external_forces());
    assert_eq!(restored.state_hash(), wet.state_hash());
    wet.run(M - N).unwrap();
    restored.run(M - N).unwrap();
    assert_eq!(restored.state_hash(), wet.state_hash());
    assert_ne!(wet.state_hash(), dry.state_hash());
    let r = checkpoint::from_str(&checkpoint::to_string(&dry).unwrap()).unwrap();
    assert!(r.external_forces().is_empty());
    assert_eq!(r.state_hash(), dry.state_hash());
    // All-zero loads (also those of checkpoints written before loads were created on first
    // use) are dropped on restore, with the same hash.
    let r = checkpoint::from_str(&checkpoint::to_string(&zero).unwrap()).unwrap();
    assert!(r.external_forces().is_empty());
    assert_eq!(r.state_hash(), zero.state_hash());
}

/// A checkpoint whose superquadric shapes disagree with the bodies' templates (a hand edit
/// that keeps every array length and index in range) is refused: the narrow phase would use
/// one shape while the body moves with another one's mass and inertia.
#[test]
fn superquadric_shapes_must_match_their_bodies() {
    let scene =
        Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mixed_pour.toml")).unwrap();
    let mut w = scene.build().unwrap();
    w.run(50).unwrap();
    let text = checkpoint::to_string(&w).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let body = body.trim_end_matches('\n');
    // Unchanged, it restores.
    checkpoint::from_str(&retag(head, body)).unwrap();
    let v: serde_json::Value = serde_json::from_str(body).unwrap();
    let shape_of: Vec<u64> = v["sqs"]["shape_of"]
        .as_array()
        .expect("sqs.shape_of in the checkpoint")
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    let no_shape = u64::from(u32::MAX);
    let sq = shape_of.iter().position(|&s| s != no_shape).unwrap();
    let sphere = shape_of.iter().position(|&s| s == no_shape).unwrap();
    // An ellipsoid marked as a sphere (a clump member), a clump member marked as an ellipsoid.
    for (i, s) in [(sq, no_shape), (sphere, 0)] {
        let mut t = v.clone();
        t["sqs"]["shape_of"][i] = s.into();
        let e = checkpoint::from_str(&retag(head, &t.to_string())).expect_err("must fail");
        // (A clump member marked as an ellipsoid may be caught by its radius first.)
        assert!(
            e.to_string().contains("shape and body template differ")
                || e.to_string().contains("not the bounding radius"),
            "{e}"
        );
    }
    // A shape whose derived bounding radius was edited, a superquadric particle whose radius
    // is not its shape's bounding radius, solver parameters out of range.
    let mut t = v.clone();
    let b = t["sqs"]["shapes"][0]["bound"]
        .as_f64()
        .expect("shape bound");
    t["sqs"]["shapes"][0]["bound"] = (b * 1.01).into();
    let e = checkpoint::from_str(&retag(head, &t.to_string())).expect_err("must fail");
    assert!(e.to_string().contains("superquadric shape"), "{e}");
    let mut t = v.clone();
    let r = t["radius"][sq].as_f64().expect("radius");
    t["radius"][sq] = (r * 0.99).into();
    let e = checkpoint::from_str(&retag(head, &t.to_string())).expect_err("must fail");
    assert!(e.to_string().contains("bounding radius"), "{e}");
    for (key, val) in [("tol", 0.5), ("radius_cap", 0.0), ("reuse", 0.5)] {
        let mut t = v.clone();
        t["sqs"]["params"][key] = val.into();
        let e = checkpoint::from_str(&retag(head, &t.to_string())).expect_err("must fail");
        assert!(e.to_string().contains("superquadric"), "{key}: {e}");
    }
}
