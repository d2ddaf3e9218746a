//! tsubuFoam, the OpenFOAM solver with tsubu as its particle phase (`examples-c/openfoam/`):
//! runs `examples-c/openfoam/run.sh` (build the solver with wmake against this crate's
//! staticlib, run the Ergun packed bed, the settling sphere and the small fluidised bed, check
//! their numbers: Ergun within 5 % below U_mf, plateau at the bed weight within 5 %, terminal
//! velocity within 2 %, fluid and particle VTK at the same times; the settling case again under
//! `mpirun -np 2 -parallel`, same speed as serial to 1e-9).
//!
//! Needs OpenFOAM v1912 as `examples-c/openfoam/install.sh` sets it up (Debian's `openfoam`
//! package plus the headers and wmake of its source package). Without it the test prints why
//! it skips and passes — unless `TSUBU_REQUIRE_OPENFOAM=1` (CI), where a skip is a failure.
//!
//! The staticlib is built by a nested `cargo build -p tsubu-ffi --profile test` into
//! `target/c-abi/` (the same build as `tests/c_abi.rs`, its own target directory so that it
//! does not wait on the outer cargo's lock); the solver and the case runs go to
//! `target/openfoam/`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn target_base() -> PathBuf {
    let base = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"));
    if base.is_absolute() {
        base
    } else {
        root().join(base)
    }
}

/// Why OpenFOAM is not usable here, or None when it is.
fn openfoam_missing() -> Option<String> {
    let installed = Command::new("dpkg")
        .args(["-s", "openfoam"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !installed {
        return Some("the Debian package `openfoam` is not installed".into());
    }
    let src = match std::env::var_os("TSUBU_OPENFOAM_SRC_DIR") {
        Some(d) => PathBuf::from(d),
        None => match std::env::var_os("HOME") {
            Some(h) => Path::new(&h).join(".cache/tsubu-openfoam"),
            None => return Some("neither TSUBU_OPENFOAM_SRC_DIR nor HOME is set".into()),
        },
    };
    let env = src.join("env.sh");
    if !env.exists() || !src.join(".built").exists() {
        return Some(format!(
            "no headers/wmake set up ({} or {} missing)",
            env.display(),
            src.join(".built").display()
        ));
    }
    None
}

#[test]
fn tsubufoam_cases_match_their_references() {
    if let Some(why) = openfoam_missing() {
        let msg = format!(
            "SKIPPED tsubufoam_cases_match_their_references: OpenFOAM is not available ({why}); \
             run examples-c/openfoam/install.sh to set it up"
        );
        if std::env::var("TSUBU_REQUIRE_OPENFOAM").as_deref() == Ok("1") {
            panic!("{msg}, and TSUBU_REQUIRE_OPENFOAM=1 makes a skip a failure");
        }
        eprintln!("{msg}");
        return;
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let lib_dir = target_base().join("c-abi");
    let o = Command::new(cargo)
        .current_dir(root())
        .args([
            "build",
            "-p",
            "tsubu-ffi",
            "--profile",
            "test",
            "--target-dir",
        ])
        .arg(&lib_dir)
        .env_remove("CARGO_TARGET_DIR")
        .output()
        .expect("run cargo");
    assert!(
        o.status.success(),
        "cargo build of the staticlib failed\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lib = lib_dir.join("debug").join("libtsubu_ffi.a");
    assert!(lib.exists(), "no {}", lib.display());

    let o = Command::new("bash")
        .current_dir(root())
        .arg(root().join("examples-c/openfoam/run.sh"))
        .env("TSUBU_FFI_LIB", &lib)
        .env("TSUBU_OPENFOAM_OUT", target_base().join("openfoam"))
        .output()
        .expect("run examples-c/openfoam/run.sh");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stdout}{stderr}");
    assert!(
        o.status.success(),
        "examples-c/openfoam/run.sh failed (exit status {:?})",
        o.status.code()
    );
    for case in ["ergun", "settling", "fluidbed"] {
        assert!(
            stdout.contains(&format!("\n{case}: PASS\n")),
            "no `{case}: PASS` in the output"
        );
    }
    // The settling case again on 2 MPI ranks (mpirun from install.sh's openmpi-bin).
    assert!(
        stdout.contains("PASS: final velocity on 2 ranks"),
        "no parallel settling run"
    );
    assert!(!stdout.contains("FAIL"), "a check failed");
    assert!(stdout.contains("all cases PASS"));
}
