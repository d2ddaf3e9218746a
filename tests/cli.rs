//! The `tsubu` binary: run, check, hash, usage errors; the files it writes hold what they claim.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tsubu::scene::Scene;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tsubu"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn small_box() -> PathBuf {
    root().join("scenes/small_box.toml")
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn library_hash(steps: u64) -> String {
    let mut w = Scene::load(small_box()).unwrap().build().unwrap();
    w.run(steps).unwrap();
    format!("{:016x}", w.state_hash())
}

/// A minimal legacy-VTK reader: the header lines and each section's declared sizes, walking
/// over binary (big-endian) or ASCII blocks. Returns (keyword line, values) per section.
struct Vtk {
    binary: bool,
    sections: Vec<(String, Vec<f64>)>,
}

fn read_vtk(path: &Path) -> Vtk {
    let b = std::fs::read(path).unwrap();
    let mut pos = 0usize;
    let next_line = |pos: &mut usize| -> String {
        let end = b[*pos..]
            .iter()
            .position(|&c| c == b'\n')
            .map(|i| *pos + i)
            .unwrap();
        let s = String::from_utf8(b[*pos..end].to_vec()).unwrap();
        *pos = end + 1;
        s
    };
    assert_eq!(next_line(&mut pos), "# vtk DataFile Version 3.0");
    let _title = next_line(&mut pos);
    let enc = next_line(&mut pos);
    let binary = match enc.as_str() {
        "BINARY" => true,
        "ASCII" => false,
        e => panic!("bad encoding line {e}"),
    };
    assert_eq!(next_line(&mut pos), "DATASET POLYDATA");
    let mut sections = Vec::new();
    let mut point_n = 0usize;
    while pos < b.len() {
        let line = next_line(&mut pos);
        if line.is_empty() {
            continue;
        }
        let w: Vec<&str> = line.split_whitespace().collect();
        // (number of values, bytes per value, is float)
        let (count, size, float) = match w[0] {
            "FIELD" => {
                sections.push((line.clone(), vec![]));
                continue;
            }
            "TIME" => (1, 8, true),
            "CYCLE" => (1, 4, false),
            "POINTS" => {
                point_n = w[1].parse().unwrap();
                (3 * point_n, 8, true)
            }
            "VERTICES" | "POLYGONS" => (w[2].parse::<usize>().unwrap(), 4, false),
            "POINT_DATA" | "CELL_DATA" => {
                sections.push((line.clone(), vec![]));
                continue;
            }
            "SCALARS" => {
                let l = next_line(&mut pos);
                assert_eq!(l, "LOOKUP_TABLE default");
                // Components per value (1 ..= 4), the count encoded below the markers.
                let comps: usize = w.get(3).map_or(1, |c| c.parse().unwrap());
                (
                    usize::MAX - 1 - comps,
                    if w[2] == "double" { 8 } else { 4 },
                    w[2] == "double",
                )
            }
            "VECTORS" => (usize::MAX - 1 - 3, 8, true),
            k => panic!("unexpected keyword {k} in {}", path.display()),
        };
        // Data arrays: their length follows the last POINT_DATA / CELL_DATA.
        let count = if count >= usize::MAX - 5 {
            let n: usize = sections
                .iter()
                .rev()
                .find(|(l, _)| l.starts_with("POINT_DATA") || l.starts_with("CELL_DATA"))
                .map(|(l, _)| l.split_whitespace().nth(1).unwrap().parse().unwrap())
                .unwrap();
            (usize::MAX - 1 - count) * n
        } else {
            count
        };
        let mut vals = Vec::with_capacity(count);
        if binary {
            for k in 0..count {
                let s = &b[pos + k * size..pos + (k + 1) * size];
                vals.push(if float {
                    f64::from_be_bytes(s.try_into().unwrap())
                } else {
                    i32::from_be_bytes(s.try_into().unwrap()) as f64
                });
            }
            pos += count * size;
            assert_eq!(
                b[pos], b'\n',
                "binary block of {line} not followed by a newline"
            );
            pos += 1;
        } else {
            while vals.len() < count {
                let l = next_line(&mut pos);
                vals.extend(l.split_whitespace().map(|x| x.parse::<f64>().unwrap()));
            }
            assert_eq!(vals.len(), count, "{line}");
        }
        sections.push((line, vals));
    }
    let _ = point_n;
    Vtk { binary, sections }
}

impl Vtk {
    fn has(&self, prefix: &str) -> bool {
        self.sections.iter().any(|(l, _)| l.starts_with(prefix))
    }

    fn get(&self, prefix: &str) -> &(String, Vec<f64>) {
        self.sections
            .iter()
            .find(|(l, _)| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("no section {prefix}"))
    }
}

/// Bodies in the particle VTK: each particle's body, its orientation quaternion (the
/// library's bits), shape index, half axes and exponents; a sphere-only scene writes none.
#[test]
fn superquadric_snapshots_carry_body_orientation_and_shape() {
    let out = out_dir("sq_vtk");
    let scene = root().join("scenes/superquadric_pour.toml");
    let o = bin()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "2000", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v = read_vtk(&out.join("particles_00002000.vtk"));
    let mut w = Scene::load(&scene).unwrap().build().unwrap();
    w.run(2000).unwrap();
    let n = w.len();
    let body = &v.get("SCALARS body int 1").1;
    let quat = &v.get("SCALARS orientation double 4").1;
    let shape = &v.get("SCALARS shape int 1").1;
    let axes = &v.get("VECTORS half_axes double").1;
    let expo = &v.get("SCALARS exponents double 2").1;
    assert_eq!((body.len(), quat.len(), shape.len()), (n, 4 * n, n));
    assert_eq!((axes.len(), expo.len()), (3 * n, 2 * n));
    let q = w.clump_orientations();
    let mut seen = vec![false; w.clump_count()];
    let mut spheres = 0;
    for i in 0..n {
        let qi = &quat[4 * i..4 * i + 4];
        let ax = &axes[3 * i..3 * i + 3];
        let ex = &expo[2 * i..2 * i + 2];
        match body[i] {
            b if b < 0.0 => {
                spheres += 1;
                assert_eq!(qi, [1.0, 0.0, 0.0, 0.0]);
                assert_eq!(shape[i], -1.0);
                assert_eq!(ax, [0.0008; 3]);
                assert_eq!(ex, [2.0, 2.0]);
            }
            b => {
                let b = b as usize;
                assert!(!seen[b], "body {b} twice");
                seen[b] = true;
                assert_eq!(qi, [q[b].w, q[b].x, q[b].y, q[b].z], "body {b}");
                match shape[i] {
                    0.0 => {
                        assert_eq!(ax, [0.0012, 0.0009, 0.0006]);
                        assert_eq!(ex, [2.0, 2.0]);
                    }
                    1.0 => {
                        assert_eq!(ax, [0.0008; 3]);
                        assert_eq!(ex, [8.0, 8.0]);
                    }
                    k => panic!("shape {k}"),
                }
            }
        }
    }
    assert_eq!(spheres, 10);
    assert!(seen.iter().all(|&x| x));
    assert_eq!(shape.iter().filter(|&&k| k == 0.0).count(), 25);
    // A world without bodies writes no body fields.
    let out = out_dir("sphere_vtk");
    let o = bin()
        .arg("run")
        .arg(small_box())
        .args(["--steps", "10", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v = read_vtk(&out.join("particles_00000010.vtk"));
    assert!(!v.has("SCALARS body") && !v.has("SCALARS orientation"));
    // `tsubu check` lists the shapes with their body counts.
    let o = bin().arg("check").arg(&scene).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains(
            "superquadric   ellipsoid: 25 bodies, half axes 1.2e-3 × 9e-4 × 6e-4 m, n1 2, n2 2"
        ),
        "{t}"
    );
    assert!(t.contains("superquadric   box: 15 bodies"), "{t}");
}

#[test]
fn run_writes_vtk_csv_and_summary() {
    let out = out_dir("run");
    let o = bin()
        .arg("run")
        .arg(small_box())
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(o.stdout.is_empty(), "--quiet prints nothing: {}", text(&o));

    // VTK snapshots: steps 0, 100, ..., 400.
    for s in [0, 100, 200, 300, 400] {
        let p = out.join(format!("particles_{s:08}.vtk"));
        let v = read_vtk(&p);
        assert!(v.binary);
        let (l, pts) = v.get("POINTS");
        assert_eq!(l, "POINTS 216 double");
        assert_eq!(pts.len(), 3 * 216);
        assert_eq!(v.get("CYCLE").1, vec![s as f64]);
        assert_eq!(v.get("VERTICES").0, "VERTICES 216 432");
        assert_eq!(v.get("POINT_DATA").0, "POINT_DATA 216");
        let radius = &v.get("SCALARS radius").1;
        assert!(radius.iter().all(|&r| r == 0.001));
        let ids = &v.get("SCALARS id").1;
        let mut sorted = ids.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sorted, (0..216).map(|i| i as f64).collect::<Vec<_>>());
        for name in ["VECTORS velocity", "VECTORS omega", "VECTORS force"] {
            assert_eq!(v.get(name).1.len(), 3 * 216, "{name}");
        }
        // Walls: 6 quads.
        let w = read_vtk(&out.join(format!("walls_{s:08}.vtk")));
        let (l, _) = w.get("POLYGONS");
        assert!(l.starts_with("POLYGONS 6 "), "{l}");
        assert_eq!(w.get("SCALARS wall").1, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }
    // Positions of the last snapshot equal the library's world after 400 steps.
    let mut world = Scene::load(small_box()).unwrap().build().unwrap();
    world.run(400).unwrap();
    let last = read_vtk(&out.join("particles_00000400.vtk"));
    let pts = &last.get("POINTS").1;
    for (k, x) in world.positions().iter().enumerate() {
        assert_eq!(pts[3 * k], x.x);
        assert_eq!(pts[3 * k + 2], x.z);
    }

    // CSV: header and a row every 20 steps plus the initial one.
    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(&header[..3], &["time", "step", "particles"]);
    for k in [
        "kinetic",
        "potential",
        "elastic",
        "contacts",
        "wall_contacts",
        "floor_fz",
        "lid_fx",
    ] {
        assert!(header.contains(&k), "no column {k}: {}", lines[0]);
    }
    assert_eq!(header.len(), 11 + 3 * 6);
    assert_eq!(lines.len(), 1 + 21);
    for (r, l) in lines[1..].iter().enumerate() {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), header.len(), "row {r}");
        assert_eq!(cells[1], (20 * r).to_string());
        for c in &cells {
            assert!(c.parse::<f64>().map(f64::is_finite).unwrap_or(false), "{c}");
        }
    }
    let last_row: Vec<f64> = lines[21].split(',').map(|c| c.parse().unwrap()).collect();
    let contacts_col = header.iter().position(|&h| h == "contacts").unwrap();
    assert_eq!(last_row[contacts_col], world.contact_count() as f64);
    assert!((last_row[0] - 400.0 * 1e-5).abs() < 1e-15);

    // Summary.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["scene"], "small_box");
    assert_eq!(s["steps"], 400);
    assert_eq!(s["particles"], 216);
    assert_eq!(s["removed"], 0);
    assert_eq!(s["state_hash"], library_hash(400));
    assert_eq!(s["state_hash_u64"].as_u64().unwrap(), world.state_hash());
    assert_eq!(s["files"]["vtk_snapshots"], 5);
    assert_eq!(s["files"]["csv_rows"], 21);
    assert_eq!(s["contacts"].as_u64().unwrap(), world.contact_count());
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(s["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(s["critical_steps"]["rayleigh"].as_f64().unwrap() > 0.0);
    assert_eq!(s["walls"].as_array().unwrap().len(), 6);
    assert_eq!(
        s["energy"]["kinetic"].as_f64().unwrap(),
        world.energy().kinetic()
    );
}

#[test]
fn steps_option_ascii_output_and_checkpoint_resume() {
    // An ASCII variant of the scene, run for 120 steps with a checkpoint, then resumed.
    let out = out_dir("resume");
    std::fs::create_dir_all(&out).unwrap();
    let src = std::fs::read_to_string(small_box())
        .unwrap()
        .replace("vtk_format = \"binary\"", "vtk_format = \"ascii\"");
    let scene = out.join("small_ascii.toml");
    std::fs::write(&scene, src).unwrap();
    let ck = out.join("ck.json");
    let o = bin()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "120", "-q", "--checkpoint"])
        .arg(&ck)
        .arg("--out")
        .arg(out.join("a"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v = read_vtk(&out.join("a/particles_00000120.vtk"));
    assert!(!v.binary);
    assert_eq!(v.get("POINTS").0, "POINTS 216 double");
    assert_eq!(v.get("POINTS").1.len(), 3 * 216);
    read_vtk(&out.join("a/walls_00000120.vtk"));
    let o = bin()
        .arg("run")
        .arg(&scene)
        .arg("--resume")
        .arg(&ck)
        .args(["--steps", "280", "-q", "--out"])
        .arg(out.join("b"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("b/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["first_step"], 120);
    assert_eq!(s["last_step"], 400);
    assert_eq!(s["state_hash"], library_hash(400));
}

#[test]
fn hash_prints_the_library_hash() {
    let o = bin()
        .arg("hash")
        .arg(small_box())
        .args(["--steps", "50"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), library_hash(50));
    // Any thread count gives the same bits.
    let o = bin()
        .arg("hash")
        .arg(small_box())
        .args(["--steps=50", "--threads", "1"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), library_hash(50));
}

#[test]
fn check_reports_particles_and_critical_steps() {
    let o = bin().arg("check").arg(small_box()).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("particles      216"), "{s}");
    assert!(s.contains("Rayleigh") && s.contains("collision"), "{s}");
    // A time step that the core would refuse.
    let dir = out_dir("check");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("big_dt.toml");
    std::fs::write(
        &p,
        std::fs::read_to_string(small_box())
            .unwrap()
            .replace("dt = 1e-5", "dt = 1e-4"),
    )
    .unwrap();
    let o = bin().arg("check").arg(&p).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("time step"),
        "{}",
        text(&o)
    );
}

/// A closed standard output (`tsubu check scene.toml | head -1`) ends the program quietly.
#[test]
fn closed_stdout_is_not_a_panic() {
    let mut c = bin()
        .arg("check")
        .arg(small_box())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(c.stdout.take()); // the reader goes away before the report is written
    let o = c.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
    // Any other write error is one (Linux: /dev/full refuses every write).
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let o = bin()
            .arg("check")
            .arg(small_box())
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("writing to standard output"), "{err}");
    }
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &[][..],
        &["frobnicate"][..],
        &["run", "--bogus"][..],
        &["run", "--steps", "many"][..],
        &["run", "--steps"][..],
        &["check"][..],
        &["hash"][..],
        &["check", "a.toml", "b.toml"][..],
        &["hash", "a.toml", "--out", "x"][..],
    ] {
        let o = bin().args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("USAGE"),
            "{args:?}"
        );
    }
    let o = bin().arg("--help").output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("tsubu run [SCENE.toml]"));
}

#[test]
fn run_errors_exit_1_with_the_message() {
    // Missing file.
    let o = bin()
        .args(["check", "no/such/scene.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such/scene.toml"));
    // A scene error names the key and line.
    let dir = out_dir("errors");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.toml");
    std::fs::write(
        &p,
        std::fs::read_to_string(small_box())
            .unwrap()
            .replace("density = 2500.0", "density = -1.0"),
    )
    .unwrap();
    let o = bin()
        .arg("run")
        .arg(&p)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("materials.glass.density") && e.contains("line "),
        "{e}"
    );
    // A step error (particles leave a domain with on_exit = "error") names the step.
    let p = dir.join("escape.toml");
    std::fs::write(
        &p,
        std::fs::read_to_string(small_box())
            .unwrap()
            .replace("velocity = [0.0, 0.0, -0.3]", "velocity = [0.0, 0.0, 3.0]")
            .replace("hi = [0.017, 0.017, 0.025]", "hi = [0.017, 0.017, 0.0165]"),
    )
    .unwrap();
    let o = bin()
        .arg("run")
        .arg(&p)
        .args(["-q", "--out"])
        .arg(dir.join("o2"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("step ") && e.contains("left the domain"), "{e}");
}

#[test]
fn repose_writes_its_table_and_surface_points() {
    let out = out_dir("repose");
    let o = bin()
        .args([
            "repose",
            "--n",
            "20",
            "--radius",
            "3",
            "--betas",
            "0.3",
            "--no-spheres",
        ])
        .args(["--threads", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("repose.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 2, "{csv}");
    assert!(lines[0].starts_with("shape,beta,n,on_disk,heap_height_m"));
    assert!(lines[1].starts_with("clump,0.30,20,"), "{csv}");
    assert!(std::fs::read_to_string(out.join("repose.md"))
        .unwrap()
        .contains("| clump b=0.30 | 20 |"));
    assert!(out.join("surface_b0.30.csv").is_file());
    let bad = bin().args(["repose", "--betas", "0.2,x"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    let bad = bin().args(["repose", "--betas", "none"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(text(&bad).contains("nothing to run"), "{}", text(&bad));
    let bad = bin()
        .args(["repose", "--shapes", "sphere"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(
        text(&bad).contains("sq-sphere, ellipsoid"),
        "{}",
        text(&bad)
    );
}
