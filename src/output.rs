//! Output: VTK legacy snapshots (particles; walls as geometry), the CSV time series and the JSON
//! summary.
//!
//! VTK files are legacy `DataFile Version 3.0` POLYDATA (ParaView, VisIt and meshio read them),
//! binary (big-endian, the legacy format's byte order) or ASCII. Particles are points with one
//! vertex cell each and point data `radius`, `velocity`, `omega`, `force` (vectors), `id` and
//! `material`; walls are polygons (triangles for disks and cylinders) at their current offset,
//! with cell data `wall` (index) and `wall_force`.

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;
use tsubu_core::{WallShape, World, V3};

/// VTK encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VtkFormat {
    /// Big-endian binary (smaller, faster; the default).
    #[default]
    Binary,
    /// Human-readable text.
    Ascii,
}

/// The `[output]` section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputSettings {
    /// Steps between VTK snapshots (`None`: a 50th of the run, at least 1; `Some(0)`: none).
    pub every: Option<u64>,
    /// Steps between CSV rows (`None`: same as `every`; `Some(0)`: first and last row only).
    pub csv_every: Option<u64>,
    pub vtk: bool,
    pub vtk_walls: bool,
    pub vtk_format: VtkFormat,
    pub csv: bool,
    pub summary: bool,
    /// Write `checkpoint.json` at the end of the run.
    pub checkpoint: bool,
}

impl Default for OutputSettings {
    fn default() -> Self {
        OutputSettings {
            every: None,
            csv_every: None,
            vtk: true,
            vtk_walls: true,
            vtk_format: VtkFormat::Binary,
            csv: true,
            summary: true,
            checkpoint: false,
        }
    }
}

impl OutputSettings {
    /// Steps between snapshots for a run of `steps` steps (0 = no snapshots but the first and
    /// the last).
    pub fn snapshot_every(&self, steps: u64) -> u64 {
        match self.every {
            Some(e) => e,
            None => steps.div_ceil(50).max(1),
        }
    }
    /// Steps between CSV rows for a run of `steps` steps.
    pub fn csv_every(&self, steps: u64) -> u64 {
        match self.csv_every {
            Some(e) => e,
            None => self.snapshot_every(steps),
        }
    }
}

// ------------------------------------------------------------------------------------------------
// VTK
// ------------------------------------------------------------------------------------------------

struct Vtk {
    buf: Vec<u8>,
    fmt: VtkFormat,
}

impl Vtk {
    fn new(fmt: VtkFormat, title: &str) -> Vtk {
        let mut v = Vtk {
            buf: Vec::new(),
            fmt,
        };
        v.line("# vtk DataFile Version 3.0");
        // The title line is at most 256 characters, without newlines.
        let t: String = title
            .chars()
            .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
            .take(255)
            .collect();
        v.line(&t);
        v.line(match fmt {
            VtkFormat::Binary => "BINARY",
            VtkFormat::Ascii => "ASCII",
        });
        v
    }
    fn line(&mut self, s: &str) {
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(b'\n');
    }
    /// Values, `per_line` per text line in ASCII.
    fn f64s(&mut self, vals: impl Iterator<Item = f64>, per_line: usize) {
        match self.fmt {
            VtkFormat::Binary => {
                for v in vals {
                    self.buf.extend_from_slice(&v.to_be_bytes());
                }
                self.buf.push(b'\n');
            }
            VtkFormat::Ascii => {
                let mut s = String::new();
                for (k, v) in vals.enumerate() {
                    if k > 0 {
                        s.push(if k % per_line == 0 { '\n' } else { ' ' });
                    }
                    // Finite by construction; legacy readers parse C floats.
                    let _ = write!(s, "{v:e}");
                }
                self.line(&s);
            }
        }
    }
    fn i32s(&mut self, vals: impl Iterator<Item = i32>, per_line: usize) {
        match self.fmt {
            VtkFormat::Binary => {
                for v in vals {
                    self.buf.extend_from_slice(&v.to_be_bytes());
                }
                self.buf.push(b'\n');
            }
            VtkFormat::Ascii => {
                let mut s = String::new();
                for (k, v) in vals.enumerate() {
                    if k > 0 {
                        s.push(if k % per_line == 0 { '\n' } else { ' ' });
                    }
                    let _ = write!(s, "{v}");
                }
                self.line(&s);
            }
        }
    }
    fn v3s(&mut self, vals: &[V3]) {
        self.f64s(vals.iter().flat_map(|v| [v.x, v.y, v.z]), 3);
    }
    fn field_time(&mut self, time: f64, step: u64) {
        self.line("FIELD FieldData 2");
        self.line("TIME 1 1 double");
        self.f64s(std::iter::once(time), 1);
        self.line("CYCLE 1 1 int");
        self.i32s(std::iter::once(step.min(i32::MAX as u64) as i32), 1);
    }
    fn save(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, &self.buf)
    }
}

fn saturating_i32(x: u32) -> i32 {
    x.min(i32::MAX as u32) as i32
}

/// The particles as VTK POLYDATA bytes.
pub fn particles_vtk(world: &World, fmt: VtkFormat, title: &str) -> Vec<u8> {
    let n = world.len();
    let mut v = Vtk::new(fmt, title);
    v.line("DATASET POLYDATA");
    v.field_time(world.time(), world.step_count());
    v.line(&format!("POINTS {n} double"));
    v.v3s(world.positions());
    if n > 0 {
        v.line(&format!("VERTICES {n} {}", 2 * n));
        v.i32s(
            (0..n).flat_map(|i| [1i32, i.min(i32::MAX as usize) as i32]),
            2,
        );
        v.line(&format!("POINT_DATA {n}"));
        v.line("SCALARS radius double 1");
        v.line("LOOKUP_TABLE default");
        v.f64s(world.radii().iter().copied(), 9);
        v.line("VECTORS velocity double");
        v.v3s(world.velocities());
        v.line("VECTORS omega double");
        v.v3s(world.omegas());
        v.line("VECTORS force double");
        v.v3s(world.forces());
        v.line("SCALARS id int 1");
        v.line("LOOKUP_TABLE default");
        v.i32s(world.ids().iter().map(|&x| saturating_i32(x)), 9);
        v.line("SCALARS material int 1");
        v.line("LOOKUP_TABLE default");
        v.i32s(
            world
                .particle_materials()
                .iter()
                .map(|&x| saturating_i32(x)),
            9,
        );
        body_fields(world, &mut v);
    }
    v.buf
}

/// With clumps or superquadrics on: each particle's body (−1 for a free sphere) and the
/// body's orientation quaternion (w, x, y, z; body → world; identity for a free sphere); with
/// superquadrics also the shape index (−1 for a sphere), half axes and exponents (n1, n2), so
/// that a glyph can draw each body. Sphere-only worlds write none of these.
fn body_fields(world: &World, v: &mut Vtk) {
    let bodies = world.particle_bodies();
    if bodies.is_empty() {
        return;
    }
    let q = world.clump_orientations();
    let quat = |i: usize| match bodies[i] {
        tsubu_core::NO_BODY => tsubu_core::rigid::Quat::IDENTITY,
        b => q[b as usize],
    };
    let n = bodies.len();
    v.line("SCALARS body int 1");
    v.line("LOOKUP_TABLE default");
    v.i32s(
        bodies.iter().map(|&b| match b {
            tsubu_core::NO_BODY => -1,
            b => saturating_i32(b),
        }),
        9,
    );
    v.line("SCALARS orientation double 4");
    v.line("LOOKUP_TABLE default");
    v.f64s(
        (0..n).flat_map(|i| {
            let q = quat(i);
            [q.w, q.x, q.y, q.z]
        }),
        8,
    );
    let shapes = world.particle_shapes();
    if shapes.is_empty() {
        return;
    }
    let sq = world.sq_shapes();
    let shape = |i: usize| sq.get(shapes[i] as usize);
    v.line("SCALARS shape int 1");
    v.line("LOOKUP_TABLE default");
    v.i32s(
        shapes.iter().map(|&k| match k {
            tsubu_core::NO_SHAPE => -1,
            k => saturating_i32(k),
        }),
        9,
    );
    let r = world.radii();
    let axes: Vec<V3> = (0..n)
        .map(|i| shape(i).map_or(V3::new(r[i], r[i], r[i]), |s| s.half_axes()))
        .collect();
    v.line("VECTORS half_axes double");
    v.v3s(&axes);
    v.line("SCALARS exponents double 2");
    v.line("LOOKUP_TABLE default");
    v.f64s(
        (0..n).flat_map(|i| {
            let (n1, n2) = shape(i).map_or((2.0, 2.0), |s| s.exponents());
            [n1, n2]
        }),
        8,
    );
}

/// Write the particles of `world` to a VTK file.
pub fn write_particles_vtk(
    path: &Path,
    world: &World,
    fmt: VtkFormat,
    title: &str,
) -> std::io::Result<()> {
    Vtk {
        buf: particles_vtk(world, fmt, title),
        fmt,
    }
    .save(path)
}

/// A polygon mesh of one wall: points and polygons (indices into the points).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub points: Vec<V3>,
    pub polygons: Vec<Vec<u32>>,
}

/// Segments of disks and cylinders.
pub const SEGMENTS: u32 = 48;

/// The polygon through which a plane cuts the box `[lo, hi]` (3 to 6 vertices, in order), or
/// `None` when it misses the box.
pub fn clip_plane_to_box(point: V3, normal: V3, lo: V3, hi: V3) -> Option<Vec<V3>> {
    let corner = |k: usize| {
        V3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let dist = |x: V3| (x - point).dot(normal);
    let mut pts: Vec<V3> = Vec::new();
    let scale = (hi - lo).norm();
    let push = |p: V3, pts: &mut Vec<V3>| {
        if !pts.iter().any(|q| (*q - p).norm() <= 1e-9 * scale) {
            pts.push(p);
        }
    };
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (pa, pb) = (corner(a), corner(b));
            let (da, db) = (dist(pa), dist(pb));
            if da == 0.0 {
                push(pa, &mut pts);
            }
            if db == 0.0 {
                push(pb, &mut pts);
            }
            if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                let t = da / (da - db);
                push(pa + (pb - pa) * t, &mut pts);
            }
        }
    }
    if pts.len() < 3 {
        return None;
    }
    let c = pts.iter().fold(V3::ZERO, |a, p| a + *p) * (1.0 / pts.len() as f64);
    let u = normal.any_perpendicular();
    let v = normal.cross(u);
    pts.sort_by(|p, q| {
        let ap = (*p - c).dot(v).atan2((*p - c).dot(u));
        let aq = (*q - c).dot(v).atan2((*q - c).dot(u));
        ap.partial_cmp(&aq).unwrap_or(std::cmp::Ordering::Equal)
    });
    Some(pts)
}

/// The mesh of a wall shape displaced by `off`, planes clipped to the box `[lo, hi]`.
pub fn wall_mesh(shape: &WallShape, off: V3, lo: V3, hi: V3) -> Mesh {
    let mut m = Mesh::default();
    let ring = |c: V3, n: V3, r: f64| -> Vec<V3> {
        let u = n.any_perpendicular();
        let v = n.cross(u);
        (0..SEGMENTS)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / SEGMENTS as f64;
                c + u * (r * a.cos()) + v * (r * a.sin())
            })
            .collect()
    };
    match *shape {
        WallShape::Plane { point, normal } => {
            let p = point + off;
            let poly = clip_plane_to_box(p, normal, lo, hi).unwrap_or_else(|| {
                // The plane misses the domain: a square the size of the domain, centred on the
                // projection of the domain's centre.
                let c = (lo + hi) * 0.5;
                let c = c - normal * (c - p).dot(normal);
                let h = 0.5 * (hi - lo).norm();
                let u = normal.any_perpendicular();
                let v = normal.cross(u);
                vec![
                    c - u * h - v * h,
                    c + u * h - v * h,
                    c + u * h + v * h,
                    c - u * h + v * h,
                ]
            });
            m.polygons.push((0..poly.len() as u32).collect());
            m.points = poly;
        }
        WallShape::Rect {
            center,
            normal,
            u,
            half_u,
            half_v,
        } => {
            let c = center + off;
            let v = normal.cross(u);
            m.points = vec![
                c - u * half_u - v * half_v,
                c + u * half_u - v * half_v,
                c + u * half_u + v * half_v,
                c - u * half_u + v * half_v,
            ];
            m.polygons.push(vec![0, 1, 2, 3]);
        }
        WallShape::Disk {
            center,
            normal,
            radius,
        } => {
            let c = center + off;
            m.points.push(c);
            m.points.extend(ring(c, normal, radius));
            for k in 0..SEGMENTS {
                m.polygons.push(vec![0, 1 + k, 1 + (k + 1) % SEGMENTS]);
            }
        }
        WallShape::Cylinder {
            base,
            axis,
            radius,
            length,
            ..
        } => {
            let b = base + off;
            m.points.extend(ring(b, axis, radius));
            m.points.extend(ring(b + axis * length, axis, radius));
            for k in 0..SEGMENTS {
                let k1 = (k + 1) % SEGMENTS;
                m.polygons.push(vec![k, k1, SEGMENTS + k1]);
                m.polygons.push(vec![k, SEGMENTS + k1, SEGMENTS + k]);
            }
        }
    }
    m
}

/// The walls of `world` at the current time as VTK POLYDATA bytes.
pub fn walls_vtk(world: &World, fmt: VtkFormat, title: &str) -> Vec<u8> {
    let cfg = world.config();
    let mut points: Vec<V3> = Vec::new();
    let mut polys: Vec<Vec<u32>> = Vec::new();
    let mut cell_wall: Vec<i32> = Vec::new();
    let forces = world.wall_forces();
    let mut cell_force: Vec<V3> = Vec::new();
    for (w, wall) in world.walls().iter().enumerate() {
        let m = wall_mesh(
            &wall.shape,
            world.wall_offset(w),
            cfg.domain_lo,
            cfg.domain_hi,
        );
        let base = points.len() as u32;
        points.extend_from_slice(&m.points);
        for p in m.polygons {
            polys.push(p.iter().map(|i| i + base).collect());
            cell_wall.push(w as i32);
            cell_force.push(forces.get(w).copied().unwrap_or(V3::ZERO));
        }
    }
    // Mesh walls: their triangles at the current offset, numbered after the other walls.
    let t = world.time();
    for (m, mw) in world.meshes().iter().enumerate() {
        let off = mw.motion.offset(t);
        let base = points.len() as u32;
        points.extend(mw.mesh.vertices().iter().map(|&p| p + off));
        let f = world.mesh_forces().get(m).copied().unwrap_or(V3::ZERO);
        for tri in mw.mesh.triangles() {
            polys.push(tri.iter().map(|i| i + base).collect());
            cell_wall.push(saturating_i32((world.walls().len() + m) as u32));
            cell_force.push(f);
        }
    }
    let mut v = Vtk::new(fmt, title);
    v.line("DATASET POLYDATA");
    v.field_time(world.time(), world.step_count());
    v.line(&format!("POINTS {} double", points.len()));
    v.v3s(&points);
    if !polys.is_empty() {
        let size: usize = polys.iter().map(|p| p.len() + 1).sum();
        v.line(&format!("POLYGONS {} {size}", polys.len()));
        match fmt {
            VtkFormat::Binary => v.i32s(
                polys.iter().flat_map(|p| {
                    std::iter::once(p.len() as i32).chain(p.iter().map(|&i| i as i32))
                }),
                1,
            ),
            VtkFormat::Ascii => {
                let mut s = String::new();
                for p in &polys {
                    let _ = write!(s, "{}", p.len());
                    for i in p {
                        let _ = write!(s, " {i}");
                    }
                    s.push('\n');
                }
                s.pop();
                v.line(&s);
            }
        }
        v.line(&format!("CELL_DATA {}", polys.len()));
        v.line("SCALARS wall int 1");
        v.line("LOOKUP_TABLE default");
        v.i32s(cell_wall.into_iter(), 9);
        v.line("VECTORS wall_force double");
        v.v3s(&cell_force);
    }
    v.buf
}

/// Write the walls of `world` to a VTK file.
pub fn write_walls_vtk(
    path: &Path,
    world: &World,
    fmt: VtkFormat,
    title: &str,
) -> std::io::Result<()> {
    std::fs::write(path, walls_vtk(world, fmt, title))
}

// ------------------------------------------------------------------------------------------------
// CSV time series
// ------------------------------------------------------------------------------------------------

/// The header of `series.csv` for walls named `wall_names`.
pub fn csv_header(wall_names: &[String]) -> String {
    let mut h = String::from(
        "time,step,particles,kinetic,kinetic_translational,kinetic_rotational,potential,elastic,total_energy,contacts,wall_contacts",
    );
    for n in wall_names {
        let _ = write!(h, ",{n}_fx,{n}_fy,{n}_fz");
    }
    h
}

/// One row of `series.csv` for the current state of `world` (numbers in Rust's shortest
/// round-trip exponent form).
pub fn csv_row(world: &World) -> String {
    let e = world.energy();
    let mut r = String::new();
    let _ = write!(
        r,
        "{:e},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
        world.time(),
        world.step_count(),
        world.len(),
        e.kinetic(),
        e.kinetic_translational,
        e.kinetic_rotational,
        e.potential_gravity,
        e.elastic,
        e.total(),
        world.contact_count(),
        world.wall_contact_count() + world.mesh_contact_count(),
    );
    // Mesh walls follow the other walls (their names follow in the header too).
    for f in world.wall_forces().iter().chain(world.mesh_forces()) {
        let _ = write!(r, ",{:e},{:e},{:e}", f.x, f.y, f.z);
    }
    r
}

/// A `series.csv` being written.
pub struct Series {
    w: std::io::BufWriter<std::fs::File>,
    pub rows: u64,
}

impl Series {
    pub fn create(path: &Path, wall_names: &[String]) -> std::io::Result<Series> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "{}", csv_header(wall_names))?;
        Ok(Series { w, rows: 0 })
    }
    pub fn row(&mut self, world: &World) -> std::io::Result<()> {
        writeln!(self.w, "{}", csv_row(world))?;
        self.rows += 1;
        Ok(())
    }
    pub fn finish(mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

// ------------------------------------------------------------------------------------------------
// JSON summary
// ------------------------------------------------------------------------------------------------

/// Energies in the summary (J).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EnergyReport {
    pub kinetic: f64,
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    pub potential: f64,
    pub elastic: f64,
    pub total: f64,
}

impl EnergyReport {
    pub fn of(world: &World) -> EnergyReport {
        let e = world.energy();
        EnergyReport {
            kinetic: e.kinetic(),
            kinetic_translational: e.kinetic_translational,
            kinetic_rotational: e.kinetic_rotational,
            potential: e.potential_gravity,
            elastic: e.elastic,
            total: e.total(),
        }
    }
}

/// Critical steps in the summary (s); `None` without particles.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CriticalReport {
    pub rayleigh: Option<f64>,
    pub collision: Option<f64>,
    /// dt as a fraction of the Rayleigh step.
    pub dt_over_rayleigh: Option<f64>,
    /// dt as a fraction of the collision-time step.
    pub dt_over_collision: Option<f64>,
    pub allowed_rayleigh_fraction: f64,
    pub allowed_collision_fraction: f64,
    pub characteristic_velocity: f64,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl CriticalReport {
    pub fn of(world: &World) -> CriticalReport {
        let (r, c) = world.critical_steps();
        let dt = world.dt();
        let t = world.config().timestep;
        CriticalReport {
            rayleigh: finite(r),
            collision: finite(c),
            dt_over_rayleigh: finite(r).map(|r| dt / r),
            dt_over_collision: finite(c).map(|c| dt / c),
            allowed_rayleigh_fraction: t.rayleigh_fraction,
            allowed_collision_fraction: t.collision_fraction,
            characteristic_velocity: t.characteristic_velocity,
        }
    }
}

/// One removed particle.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RemovedReport {
    pub id: u32,
    pub step: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
}

/// Final force on a wall (N).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WallReport {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: String,
    pub force: [f64; 3],
    pub offset: [f64; 3],
}

/// What was written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
pub struct FilesReport {
    pub dir: String,
    pub vtk_snapshots: u64,
    pub csv_rows: u64,
    pub checkpoint: Option<String>,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub scene: String,
    pub scene_file: String,
    pub tsubu_version: String,
    /// Steps run by this invocation.
    pub steps: u64,
    /// Step count of the world before and after the run.
    pub first_step: u64,
    pub last_step: u64,
    pub dt: f64,
    /// Simulated time covered by this run (s).
    pub simulated_time: f64,
    /// Time of the world at the end (s).
    pub final_time: f64,
    /// Wall-clock seconds of the whole run (stepping and output).
    pub wall_time_s: f64,
    /// Wall-clock seconds spent in `World::step`.
    pub step_time_s: f64,
    /// particles × steps / step_time_s (particles counted at each step).
    pub particle_steps_per_s: f64,
    pub threads: usize,
    /// Particles at the end.
    pub particles: u64,
    /// Particles at the start of the run.
    pub particles_initial: u64,
    /// Particles removed at outlets (whole life of the world).
    pub removed: u64,
    pub removal_log: Vec<RemovedReport>,
    pub removal_log_overflow: u64,
    pub list_builds: u64,
    pub contacts: u64,
    pub wall_contacts: u64,
    /// Superquadric pair solves that did not converge (no force that step; whole life of the
    /// world, `World::sq_not_converged`).
    #[serde(default)]
    pub sq_not_converged: u64,
    /// Superquadric cylinder-wall solves that did not converge.
    #[serde(default)]
    pub sq_wall_not_converged: u64,
    /// Superquadric pair contacts moved from their last solve instead of solved
    /// (`[superquadric_solver] reuse`; `World::sq_reused`).
    #[serde(default)]
    pub sq_reused: u64,
    /// Rigid-body rotation steps (clumps, superquadrics) whose Newton solve hit its cap.
    #[serde(default)]
    pub rotation_not_converged: u64,
    pub energy: EnergyReport,
    pub walls: Vec<WallReport>,
    /// State hash as 16 hex digits (`tsubu hash` prints the same).
    pub state_hash: String,
    pub state_hash_u64: u64,
    pub critical_steps: CriticalReport,
    pub files: FilesReport,
}
