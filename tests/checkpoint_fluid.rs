//! Checkpoints of coupled runs (a scene with `[fluid]`): the fluid state (solver, void-fraction
//! weights, exchange history, counters, output totals) is saved on line 3, and a run resumed
//! from it ends with exactly the files and state of the uninterrupted run.
use std::path::{Path, PathBuf};
use tsubu::checkpoint::{self, CheckpointError};
use tsubu::run::{run_scene, run_world_with, RunOptions};
use tsubu::scene::Scene;

fn scene() -> Scene {
    Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fluidized_bed_small.toml"))
        .unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("checkpoint_fluid_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(out: &Path, steps: u64, ckpt: &Path) -> RunOptions {
    RunOptions {
        out_dir: out.to_path_buf(),
        steps: Some(steps),
        progress: false,
        write_files: false,
        checkpoint: Some(ckpt.to_path_buf()),
    }
}

/// 1500 coupled steps straight, and 705 + 795 through a checkpoint (705 is not a multiple of
/// the coupling interval 10: the resumed run starts between two fluid steps, on weights and
/// fluid fields of the saved state). The final checkpoints — world and fluid state, as text —
/// must be the same: the world's state hash and the fluid state's text, byte for byte.
#[test]
fn coupled_run_resumes_bit_for_bit() {
    let sc = scene();
    assert_eq!(sc.fluid.as_ref().unwrap().coupling_interval, 10);
    let d = dir("resume");
    let (a, b, c) = (d.join("a.json"), d.join("b.json"), d.join("c.json"));
    let straight = run_scene(&sc, &opts(&d, 1500, &a)).unwrap();
    run_scene(&sc, &opts(&d, 705, &b)).unwrap();
    let (w, f) = checkpoint::load_with(&b).unwrap();
    let f = f.expect("a coupled run's checkpoint holds the fluid state");
    assert_eq!(w.step_count(), 705);
    assert_eq!(f.coupler.steps, 705);
    assert_eq!(f.coupler.fluid_steps, 71);
    let resumed = run_world_with(&sc, w, Some(f), &opts(&d, 795, &c)).unwrap();
    assert_eq!(resumed.world.step_count(), 1500);
    assert_eq!(
        resumed.summary.state_hash, straight.summary.state_hash,
        "world state after resuming"
    );
    let ta = std::fs::read_to_string(&a).unwrap();
    let tc = std::fs::read_to_string(&c).unwrap();
    assert_eq!(ta.lines().count(), 3, "header, world, fluid");
    let (fa, fc) = (ta.lines().nth(2).unwrap(), tc.lines().nth(2).unwrap());
    assert!(fa.contains("\"solver\"") && fa.contains("\"net_inflow\""));
    assert!(fa == fc, "the fluid states differ");
    // (The world lines are not compared as text: a restored world's material table fills its
    // pair entries lazily, which the state hash — compared above — does not cover.)

    // Without the fluid state the resumed run would not be the same run: refused.
    let (w, _) = checkpoint::load_with(&b).unwrap();
    let Err(e) = run_world_with(&sc, w, None, &opts(&d, 10, &c)) else {
        panic!("resumed without the fluid state")
    };
    let m = e.to_string();
    assert!(
        m.contains("holds no fluid state") && m.contains("valid:"),
        "{m}"
    );
    // A fluid state for a dry scene: refused.
    let dry =
        Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_box.toml")).unwrap();
    let (w, f) = checkpoint::load_with(&b).unwrap();
    let Err(e) = run_world_with(&dry, w, f, &opts(&d, 10, &c)) else {
        panic!("a fluid state resumed in a dry scene")
    };
    assert!(e.to_string().contains("has no [fluid]"), "{e}");
}

#[test]
fn damaged_fluid_line_is_an_error() {
    let sc = scene();
    let d = dir("damaged");
    let p = d.join("b.json");
    run_scene(&sc, &opts(&d, 25, &p)).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    // One digit of the fluid state changed: checksum mismatch, naming line 3.
    let fl = lines[2];
    let i = fl.find(|c: char| c.is_ascii_digit()).unwrap();
    let mut bad = fl.to_string();
    let digit = fl.as_bytes()[i];
    bad.replace_range(i..i + 1, if digit == b'1' { "2" } else { "1" });
    let t2 = format!("{}\n{}\n{}\n", lines[0], lines[1], bad);
    match checkpoint::from_bytes_with(t2.as_bytes()) {
        Err(CheckpointError::Corrupted(m)) => assert!(m.contains("line 3"), "{m}"),
        other => panic!("{:?}", other.map(|_| ())),
    }
    // The fluid line cut off: truncated.
    let t3 = format!("{}\n{}\n", lines[0], lines[1]);
    match checkpoint::from_bytes_with(t3.as_bytes()) {
        Err(CheckpointError::Truncated { .. }) => {}
        other => panic!("{:?}", other.map(|_| ())),
    }
    // The world alone still reads (the fluid state is checked and dropped).
    let w = checkpoint::from_str(&text).unwrap();
    assert_eq!(w.step_count(), 25);
}
