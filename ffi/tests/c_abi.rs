//! The C side of the ABI, with the system C compiler:
//!
//! * every `examples-c/*.c` builds with `gcc -std=c11 -Wall -Wextra -Wpedantic -Werror
//!   -Iinclude FILE.c libtsubu_ffi.a -lpthread -ldl -lm`, runs from `examples-c/` and prints what
//!   it should (pour.c: the same state hash as the Rust API for the same scene);
//! * where valgrind is installed, every example also runs under
//!   `valgrind --error-exitcode=1 --leak-check=full` and must report no error and no leak (the
//!   output says when valgrind is not found);
//! * `include/tsubu.h` compiles as C11 and as C++17 (and a C++ program using it links and runs);
//! * `make tsubu.pc` in `examples-c/` fills the pkg-config template for a prefix.
//!
//! The static library is built by a nested `cargo build -p tsubu-ffi --profile test` into
//! `target/c-abi/` (its own target directory, so that it does not wait on the outer cargo's
//! lock). `CC` and `CXX` choose the compilers (default gcc and g++).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn out_dir() -> PathBuf {
    let base = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"));
    let base = if base.is_absolute() {
        base
    } else {
        root().join(base)
    };
    base.join("c-abi")
}

fn show(o: &Output) -> String {
    format!(
        "exit status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Build libtsubu_ffi.a once per test binary; returns its path.
fn staticlib() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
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
            .arg(out_dir())
            .env_remove("CARGO_TARGET_DIR")
            .output()
            .expect("run cargo");
        assert!(
            o.status.success(),
            "cargo build of the staticlib failed\n{}",
            show(&o)
        );
        let lib = out_dir().join("debug").join("libtsubu_ffi.a");
        assert!(lib.exists(), "no {}", lib.display());
        lib
    })
}

fn tool(var: &str, default: &str) -> String {
    std::env::var(var).unwrap_or_else(|_| default.to_string())
}

fn found(prog: &str) -> bool {
    Command::new(prog)
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// Compile one C (or C++) program against the header and the static library.
fn compile(compiler: &str, std_flag: &str, src: &Path, exe: &Path) {
    std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
    let o = Command::new(compiler)
        .current_dir(root())
        .args([
            std_flag,
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-Iinclude",
        ])
        .arg(src)
        .arg(staticlib())
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {compiler}: {e} (install it, or set CC/CXX)"));
    assert!(
        o.status.success(),
        "{compiler} {std_flag} failed on {}\n{}",
        src.display(),
        show(&o)
    );
}

/// Run a program from examples-c/, plainly and (where installed) under valgrind; returns the
/// plain run's stdout after checking both exit statuses.
fn run_example(exe: &Path, check: impl Fn(&str)) -> String {
    let o = Command::new(exe)
        .current_dir(root().join("examples-c"))
        .output()
        .expect("run example");
    assert!(o.status.success(), "{} failed\n{}", exe.display(), show(&o));
    let stdout = String::from_utf8(o.stdout.clone()).unwrap();
    check(&stdout);
    if found("valgrind") {
        let o = Command::new("valgrind")
            .current_dir(root().join("examples-c"))
            .args([
                "--error-exitcode=1",
                "--leak-check=full",
                "--errors-for-leak-kinds=definite,indirect,possible",
                "--show-leak-kinds=definite,indirect,possible",
            ])
            .arg(exe)
            .output()
            .expect("run valgrind");
        assert!(
            o.status.success(),
            "valgrind found errors or leaks in {}\n{}",
            exe.display(),
            show(&o)
        );
        let vstdout = String::from_utf8(o.stdout.clone()).unwrap();
        assert_eq!(vstdout, stdout, "output differs under valgrind");
        say(&format!(
            "{}: ran under valgrind: no errors, no leaks",
            exe.display()
        ));
    } else {
        // CI (.ci/run sets CI=true and installs valgrind) must not skip the memory check.
        assert!(
            std::env::var_os("CI").is_none(),
            "valgrind is required under CI (.ci/run installs it)"
        );
        say(&format!(
            "valgrind not found: {} ran without it (install valgrind to check for memory \
             errors and leaks)",
            exe.display()
        ));
    }
    stdout
}

/// A line on the real stderr, shown even when the test passes (not captured by the harness).
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "c_abi: {line}");
}

fn example(name: &str) -> PathBuf {
    let src = root().join("examples-c").join(format!("{name}.c"));
    let exe = out_dir().join("examples").join(name);
    compile(&tool("CC", "gcc"), "-std=c11", &src, &exe);
    exe
}

fn field<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|s| s.split_whitespace().next().unwrap_or(""))
}

// ---------------------------------------------------------------------------------------------
// The Rust side of pour.c (same scene, through tsubu_core)
// ---------------------------------------------------------------------------------------------

fn pour_hash_from_rust() -> u64 {
    use tsubu_core::*;
    const NX: i64 = 5;
    const NY: i64 = 5;
    const NZ: i64 = 6;
    let l = 0.02;
    let r = 1e-3;
    let cfg = WorldConfig::new(
        1e-5,
        V3::new(-0.002, -0.002, -0.002),
        V3::new(l + 0.002, l + 0.002, 0.06),
        r,
        (NX * NY * NZ) as u32,
    );
    let mut w = World::new(cfg).unwrap();
    let mg = w.add_material(Material::new(5e6, 0.3, 2500.0)).unwrap();
    let mw = w
        .add_material(Material {
            poisson_ratio: 0.25,
            ..Material::rigid()
        })
        .unwrap();
    for (point, normal) in [
        (V3::ZERO, V3::Z),
        (V3::ZERO, V3::X),
        (V3::new(l, 0.0, 0.0), V3::new(-1.0, 0.0, 0.0)),
        (V3::ZERO, V3::Y),
        (V3::new(0.0, l, 0.0), V3::new(0.0, -1.0, 0.0)),
    ] {
        w.add_wall(Wall {
            shape: WallShape::Plane { point, normal },
            material: mw,
            motion: WallMotion::default(),
        })
        .unwrap();
    }
    let mut k: i64 = 0;
    for lz in 0..NZ {
        for j in 0..NY {
            for i in 0..NX {
                let jx = 1e-5 * (((k * 7) % 11 - 5) as f64);
                let jy = 1e-5 * (((k * 3) % 7 - 3) as f64);
                let p = V3::new(
                    3e-3 + 3.5e-3 * i as f64 + jx,
                    3e-3 + 3.5e-3 * j as f64 + jy,
                    5e-3 + 3.5e-3 * lz as f64,
                );
                w.add_particle(ParticleSpec::at(p, r, mg)).unwrap();
                k += 1;
            }
        }
    }
    for _ in 0..10 {
        w.run(2000).unwrap();
    }
    w.state_hash()
}

#[test]
fn pour_prints_energy_and_the_rust_hash() {
    let exe = example("pour");
    let out = run_example(&exe, |out| {
        let ke: Vec<f64> = out
            .lines()
            .filter_map(|l| field(l, "step ").map(|_| l))
            .map(|l| {
                let v = l.split("kinetic ").nth(1).unwrap();
                v.split_whitespace().next().unwrap().parse().unwrap()
            })
            .collect();
        assert_eq!(ke.len(), 10, "ten energy lines\n{out}");
        let max = ke.iter().cloned().fold(0.0, f64::max);
        assert!(max > 0.0);
        assert!(
            *ke.last().unwrap() < 1e-3 * max,
            "the pour has not settled: {ke:?}"
        );
    });
    let hash = field(&out, "state_hash ").expect("state_hash line");
    let want = format!("0x{:016x}", pour_hash_from_rust());
    assert_eq!(hash, want, "pour.c and the Rust API disagree\n{out}");
}

#[test]
fn external_forces_reach_the_terminal_velocity() {
    let exe = example("external_forces");
    run_example(&exe, |out| {
        assert!(out.lines().any(|l| l == "OK"), "{out}");
        let line = out
            .lines()
            .find(|l| l.starts_with("terminal velocity:"))
            .expect("terminal velocity line");
        let nums: Vec<f64> = line
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        let (sim, want) = (nums[0], nums[1]);
        assert!(
            ((sim - want) / want).abs() < 1e-3,
            "simulated {sim}, expected {want}"
        );
    });
}

#[test]
fn errors_provokes_each_documented_error() {
    let exe = example("errors");
    run_example(&exe, |out| {
        let last = out.lines().last().unwrap_or("");
        assert!(
            last.starts_with("errors: ") && last.ends_with(" passed, 0 failed"),
            "{out}"
        );
        for code in [
            "NULL_ARGUMENT",
            "INVALID_ARGUMENT",
            "NON_FINITE",
            "CAPACITY",
            "UNSTABLE_TIMESTEP",
            "OUT_OF_DOMAIN",
            "BAD_ID",
            "UNKNOWN_MATERIAL",
            "UNSUPPORTED",
            "POISONED",
        ] {
            assert!(
                out.contains(&format!("-> TSUBU_RESULT_{code}:")),
                "errors.c does not provoke {code}\n{out}"
            );
        }
    });
}

#[test]
fn fluid_exchange_settles_at_the_schiller_naumann_terminal_velocity() {
    let exe = example("fluid_exchange");
    run_example(&exe, |out| {
        assert!(out.lines().any(|l| l == "OK"), "{out}");
        let nums = |prefix: &str| -> Vec<f64> {
            out.lines()
                .find(|l| l.starts_with(prefix))
                .unwrap_or_else(|| panic!("no {prefix:?} line\n{out}"))
                .split(|c: char| c.is_whitespace() || c == ',' || c == '(' || c == ')')
                .filter_map(|t| t.parse().ok())
                .collect()
        };
        let t = nums("terminal velocity:");
        let (sim, want) = (t[0], t[1]);
        // VALIDATION.md §3: 0.14607 m/s (Schiller-Naumann), 2 %.
        assert!((want - 0.14607).abs() < 1e-5, "reference {want}");
        assert!(
            ((sim - want) / want).abs() < 0.02,
            "simulated {sim}, expected {want}"
        );
        let b = nums("momentum balance:");
        assert!(b[0] < 1e-12, "momentum balance mismatch {}", b[0]);
    });
}

#[test]
fn every_example_builds_and_runs() {
    // Any example added later runs here too (the three above also get their output checked).
    let mut n = 0;
    for e in std::fs::read_dir(root().join("examples-c")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "c") {
            let name = p.file_stem().unwrap().to_str().unwrap().to_string();
            if ["pour", "external_forces", "errors", "fluid_exchange"].contains(&name.as_str()) {
                n += 1;
                continue;
            }
            let exe = example(&name);
            run_example(&exe, |_| {});
            n += 1;
        }
    }
    assert!(n >= 3, "examples-c/ has fewer than three examples");
}

#[test]
fn header_compiles_as_c11_and_links_as_cpp17() {
    let c_src = root().join("ffi/tests/c/header_c11.c");
    let exe = out_dir().join("examples").join("header_c11");
    compile(&tool("CC", "gcc"), "-std=c11", &c_src, &exe);
    let o = Command::new(&exe).output().unwrap();
    assert!(o.status.success(), "{}", show(&o));

    let cxx = tool("CXX", "g++");
    let src = root().join("ffi/tests/c/header_cpp17.cpp");
    let exe = out_dir().join("examples").join("header_cpp17");
    compile(&cxx, "-std=c++17", &src, &exe);
    let o = Command::new(&exe).output().unwrap();
    assert!(o.status.success(), "{}", show(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("c++17: ok"));
}

#[test]
fn pkg_config_file_is_filled_for_a_prefix() {
    if !found("make") {
        say("make not found: examples-c/Makefile not tested");
        return;
    }
    let dir = out_dir().join("pc");
    std::fs::create_dir_all(&dir).unwrap();
    let pc = dir.join("tsubu.pc");
    let o = Command::new("make")
        .current_dir(root().join("examples-c"))
        .arg("--no-print-directory")
        .arg(format!("PC_FILE={}", pc.display()))
        .arg("PREFIX=/opt/tsubu")
        .arg(format!("{}", pc.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "make tsubu.pc failed\n{}", show(&o));
    let text = std::fs::read_to_string(&pc).unwrap();
    let v = env!("CARGO_PKG_VERSION");
    for want in [
        "prefix=/opt/tsubu",
        "libdir=${prefix}/lib",
        "includedir=${prefix}/include",
        &format!("Version: {v}"),
        "Libs: -L${libdir} -ltsubu_ffi",
        "Libs.private: -lpthread -ldl -lm",
        "Cflags: -I${includedir}",
    ] {
        assert!(text.lines().any(|l| l == want), "{want:?} not in\n{text}");
    }
    if found("pkg-config") {
        let o = Command::new("pkg-config")
            .env("PKG_CONFIG_PATH", &dir)
            .args(["--cflags", "--libs", "--static", "tsubu"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", show(&o));
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(s.contains("-ltsubu_ffi") && s.contains("-lm"), "{s}");
    }
}

#[test]
fn examples_run_with_floating_point_traps_on() {
    // Hosts such as OpenFOAM trap FE_INVALID, FE_DIVBYZERO and FE_OVERFLOW (SIGFPE): tsubu
    // must not raise them, not even for results it discards (the pair kernel guards its
    // divisions and square roots by branches; this checks the compiled code). Each example runs
    // under the traps and must print exactly what it prints without them.
    for name in ["pour", "external_forces", "fluid_exchange", "errors"] {
        // Its own copy of the plain build (the other tests run examples/NAME concurrently).
        let src = root().join("examples-c").join(format!("{name}.c"));
        let plain_exe = out_dir().join("examples").join(format!("{name}_fp_plain"));
        compile(&tool("CC", "gcc"), "-std=c11", &src, &plain_exe);
        let plain = Command::new(&plain_exe)
            .current_dir(root().join("examples-c"))
            .output()
            .expect("run example");
        assert!(plain.status.success(), "{name} failed\n{}", show(&plain));
        let exe = out_dir().join("examples").join(format!("{name}_fp_traps"));
        let o = Command::new(tool("CC", "gcc"))
            .current_dir(root())
            .args([
                "-std=c11",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-I.",
                "-Iinclude",
            ])
            .arg(format!("-DEXAMPLE=\"examples-c/{name}.c\""))
            .arg("ffi/tests/c/fp_traps.c")
            .arg(staticlib())
            .args(["-lpthread", "-ldl", "-lm", "-o"])
            .arg(&exe)
            .output()
            .expect("run the C compiler");
        assert!(o.status.success(), "fp_traps.c with {name}\n{}", show(&o));
        let t = Command::new(&exe)
            .current_dir(root().join("examples-c"))
            .output()
            .expect("run example");
        assert!(
            t.status.success(),
            "{name} under floating-point traps failed (SIGFPE is signal 8)\n{}",
            show(&t)
        );
        assert_eq!(t.stdout, plain.stdout, "{name}: output differs under traps");
        say(&format!(
            "{name}: same output with FE_INVALID/DIVBYZERO/OVERFLOW trapped"
        ));
    }
}

#[test]
fn scenes_with_every_contact_model_run_with_floating_point_traps_on() {
    // The scenes of scenes/ (mesh walls, cylinders, moving walls) and small_box.toml with each
    // contact slot switched, stepped through the C ABI with FE_INVALID/DIVBYZERO/OVERFLOW
    // trapped: same state hash as without the traps.
    let exe = out_dir().join("examples").join("scene_traps");
    compile(
        &tool("CC", "gcc"),
        "-std=c11",
        &root().join("ffi/tests/c/scene_traps.c"),
        &exe,
    );
    let dir = out_dir().join("trap-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(root().join("scenes/small_box.toml")).unwrap();
    let contact = "normal = \"hertz\"\ndamping = \"unclipped\"\ntangential = \"history\"\n\
                   rolling = \"none\"\ncohesion = \"none\"\n";
    assert!(
        base.contains(contact),
        "small_box.toml's [contact] table changed"
    );
    let pair = "[pair_default]\nrestitution = 0.9\nfriction = 0.5\n";
    assert!(
        base.contains(pair),
        "small_box.toml's [pair_default] table changed"
    );
    let variants: [(&str, &str, &str); 6] = [
        ("hooke_clipped", "normal = \"hooke\"\nhooke_velocity = 1.0\ndamping = \"clipped\"\ntangential = \"history\"\n\
          rolling = \"none\"\ncohesion = \"none\"\n", ""),
        ("frictionless", "normal = \"hertz\"\ndamping = \"unclipped\"\ntangential = \"none\"\n\
          rolling = \"none\"\ncohesion = \"none\"\n", ""),
        ("constant_torque", "normal = \"hertz\"\ndamping = \"unclipped\"\ntangential = \"history\"\n\
          rolling = \"constant_torque\"\ncohesion = \"none\"\n", "rolling_friction = 0.1\n"),
        ("elastic_plastic", "normal = \"hertz\"\ndamping = \"unclipped\"\ntangential = \"history\"\n\
          rolling = \"elastic_plastic\"\ncohesion = \"none\"\n", "rolling_friction = 0.1\n"),
        ("sjkr", "normal = \"hertz\"\ndamping = \"unclipped\"\ntangential = \"history\"\n\
          rolling = \"none\"\ncohesion = \"sjkr\"\n", "cohesion = 3e4\n"),
        ("zero_friction", contact, ""),
    ];
    let mut scenes: Vec<(PathBuf, u64)> = Vec::new();
    for (name, c, extra) in variants {
        let mut text = base
            .replace(contact, c)
            .replace(pair, &format!("{pair}{extra}"));
        if name == "zero_friction" {
            text = text.replace("friction = 0.5\n", "friction = 0.0\n");
        }
        let p = dir.join(format!("small_box_{name}.toml"));
        std::fs::write(&p, text).unwrap();
        scenes.push((p, 400));
    }
    for (s, n) in [("small_box", 400), ("default", 3000), ("hopper", 3000)] {
        scenes.push((root().join("scenes").join(format!("{s}.toml")), n));
    }
    for (scene, n) in &scenes {
        let run = |mode: &str| {
            let o = Command::new(&exe)
                .current_dir(root().join("scenes"))
                .arg(scene)
                .arg(n.to_string())
                .arg(mode)
                .output()
                .expect("run scene_traps");
            assert!(
                o.status.success(),
                "{} ({mode}) failed (SIGFPE is signal 8)\n{}",
                scene.display(),
                show(&o)
            );
            String::from_utf8(o.stdout).unwrap()
        };
        let plain = run("plain");
        assert!(plain.starts_with("steps "), "{plain}");
        assert_eq!(
            run("trap"),
            plain,
            "{}: hash differs under traps",
            scene.display()
        );
        say(&format!(
            "{}: {} under traps",
            scene.display(),
            plain.trim()
        ));
    }
}
