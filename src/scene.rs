//! Scene files: TOML → a validated [`Scene`] → a [`World`].
//!
//! Every key is documented in `docs/SCENES.md`. Parsing is strict: unknown keys, wrong types and
//! unknown model names are errors that name the key and its line; values outside their valid
//! range are errors that name the key path (`materials.glass.youngs_modulus`) and its line.
//!
//! A [`Scene`] holds plain validated data; [`Scene::build`] creates a fresh world from it each
//! time it is called (so a test can build the same scene twice and compare).

use crate::output::{OutputSettings, VtkFormat};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;
use tsubu_core::insert::{self, FractionBasis, InitialVelocity, Region, SizeDistribution};
use tsubu_core::mesh::TriMesh;
use tsubu_core::shape::clump::{ClumpTemplate, Sphere};
use tsubu_core::shape::superquadric::{
    CurvatureRadius, SqParams, Superquadric, MAX_EXPONENT, MIN_EXPONENT,
};
use tsubu_core::{
    Capacity, Cohesion, ContactModel, Damping, ExitPolicy, HookeStiffness, Material, NormalModel,
    PairProps, Rolling, Tangential, TimestepCheck, Wall, WallMotion, WallShape, World, WorldConfig,
    V3,
};

type S<T> = Spanned<T>;
type Vec3 = [f64; 3];

/// "Never ends" for wall motion windows. Finite (unlike `f64::INFINITY`) so that a checkpoint's
/// JSON can hold it.
pub const FOREVER: f64 = f64::MAX;

/// Young's modulus stored for a rigid material. A rigid material's compliance is zero whatever
/// this is; it is finite so that a checkpoint's JSON can hold it.
pub const RIGID_YOUNGS_MODULUS: f64 = f64::MAX;

/// A rough upper bound of the bytes `World::new` reserves for the capacities of `cfg` (`None`
/// when it does not fit in a `u64`). Used to refuse an impossible capacity with an error instead
/// of an allocation failure, which would abort the process.
pub fn reserved_bytes(cfg: &WorldConfig) -> Option<u64> {
    let c = cfg.capacity;
    let stride = cfg.contact.history_len().max(1) as u128;
    let ext = cfg.domain_hi - cfg.domain_lo;
    let cell = 2.0 * cfg.max_radius + cfg.skin;
    let dims = |e: f64| (e / cell).ceil().max(1.0);
    let ncells = dims(ext.x) * dims(ext.y) * dims(ext.z);
    // NaN (a bad configuration, refused by `World::new` itself) counts as the capacity.
    let ncells = if ncells < c.cells as f64 {
        ncells as u128
    } else {
        c.cells as u128
    };
    let n = c.particles as u128;
    // Over 256 materials the core refuses with its own message: not counted here.
    let m = c.materials.min(256) as u128;
    let bytes = n * 400
        + c.pairs as u128 * (2 * (8 + 8 * stride) + 80)
        + c.wall_contacts as u128 * (2 * (8 + 8 * stride) + 56)
        + c.walls as u128 * 128
        + m * m * 128
        + ncells * 4
        + c.removal_log as u128 * 64;
    u64::try_from(bytes).ok()
}

/// `Ok` when the memory for the capacities of `cfg` can be reserved now; otherwise a message
/// naming the capacities and the bytes they need.
pub fn check_reservable(cfg: &WorldConfig) -> Result<(), String> {
    let bytes = reserved_bytes(cfg);
    // Under the fuzzer a fixed limit stands in for the trial reservation (libFuzzer counts any
    // large allocation as out of memory, even a fallible one that would fail cleanly).
    #[cfg(fuzzing)]
    let ok = bytes.is_some_and(|b| b <= 256 << 20);
    #[cfg(not(fuzzing))]
    let ok = bytes
        .and_then(|b| usize::try_from(b).ok())
        .is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok());
    if ok {
        return Ok(());
    }
    let c = cfg.capacity;
    Err(format!(
        "cannot reserve memory for the capacities (about {} bytes for {} particles, {} pairs, \
         {} wall contacts, {} grid cells); valid: capacities whose memory this machine can \
         reserve (lower them)",
        bytes.map_or("more than 2^64".to_string(), |b| b.to_string()),
        c.particles,
        c.pairs,
        c.wall_contacts,
        c.cells
    ))
}

// ------------------------------------------------------------------------------------------------
// Errors
// ------------------------------------------------------------------------------------------------

/// An error in a scene file: the file, the key path, the line and column (where known), and
/// what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// The file (or `"<string>"` for a scene parsed from a string).
    pub file: String,
    /// The key path, e.g. `materials.glass.youngs_modulus` or `wall[2].radius` (0-based
    /// indices into arrays of tables); `None` for TOML syntax and type errors, whose message
    /// names the key.
    pub key: Option<String>,
    /// 1-based line and column.
    pub line: Option<u32>,
    pub column: Option<u32>,
    /// What is wrong.
    pub message: String,
    /// The source line, for display.
    pub source_line: Option<String>,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, ", line {l}, column {c}")?,
            (Some(l), None) => write!(f, ", line {l}")?,
            _ => {}
        }
        write!(f, ": ")?;
        if let Some(k) = &self.key {
            write!(f, "{k}: ")?;
        }
        write!(f, "{}", self.message)?;
        if let (Some(l), Some(s)) = (self.line, &self.source_line) {
            write!(f, "\n{l:>5} | {s}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneError {}

/// Where errors point: the file label and its text.
struct Cx<'a> {
    file: &'a str,
    src: &'a str,
}

impl Cx<'_> {
    fn line_col(&self, offset: usize) -> (u32, u32, String) {
        let offset = offset.min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let col = self.src[start..offset].chars().count() + 1;
        let end = self.src[start..]
            .find('\n')
            .map(|i| start + i)
            .unwrap_or(self.src.len());
        (
            u32::try_from(line).unwrap_or(u32::MAX),
            u32::try_from(col).unwrap_or(u32::MAX),
            self.src[start..end].trim_end().to_string(),
        )
    }

    fn err(
        &self,
        key: impl Into<String>,
        span: Option<Range<usize>>,
        msg: impl Into<String>,
    ) -> SceneError {
        let (line, column, source_line) = match span {
            Some(s) if !self.src.is_empty() => {
                let (l, c, t) = self.line_col(s.start);
                (Some(l), Some(c), Some(t))
            }
            _ => (None, None, None),
        };
        SceneError {
            file: self.file.to_string(),
            key: Some(key.into()),
            line,
            column,
            message: msg.into(),
            source_line,
        }
    }

    /// The innermost `[table]` or `[[array]]` header before `offset`, for TOML errors.
    fn table_at(&self, offset: usize) -> Option<String> {
        let offset = offset.min(self.src.len());
        self.src[..offset]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['))
            .map(|l| match l.find('#') {
                Some(i) => l[..i].trim().to_string(),
                None => l.to_string(),
            })
    }

    fn toml_err(&self, e: &toml::de::Error) -> SceneError {
        let msg = e.message().trim().to_string();
        match e.span() {
            Some(s) => {
                let (line, col, text) = self.line_col(s.start);
                let table = self
                    .table_at(s.start)
                    .map(|t| format!(" (in {t})"))
                    .unwrap_or_default();
                SceneError {
                    file: self.file.to_string(),
                    key: None,
                    line: Some(line),
                    column: Some(col),
                    message: format!("{msg}{table}"),
                    source_line: Some(text),
                }
            }
            None => SceneError {
                file: self.file.to_string(),
                key: None,
                line: None,
                column: None,
                message: msg,
                source_line: None,
            },
        }
    }

    // Typed checks --------------------------------------------------------------------------

    fn num(
        &self,
        key: &str,
        v: &S<f64>,
        ok: impl Fn(f64) -> bool,
        valid: &str,
    ) -> Result<f64, SceneError> {
        let x = *v.get_ref();
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.err(key, Some(v.span()), format!("must be {valid} (got {x})")))
        }
    }

    fn positive(&self, key: &str, v: &S<f64>) -> Result<f64, SceneError> {
        self.num(key, v, |x| x > 0.0, "> 0 and finite")
    }

    fn opt_positive(&self, key: &str, v: &Option<S<f64>>, default: f64) -> Result<f64, SceneError> {
        match v {
            Some(v) => self.positive(key, v),
            None => Ok(default),
        }
    }

    fn opt_range(
        &self,
        key: &str,
        v: &Option<S<f64>>,
        default: f64,
        ok: impl Fn(f64) -> bool,
        valid: &str,
    ) -> Result<f64, SceneError> {
        match v {
            Some(v) => self.num(key, v, ok, valid),
            None => Ok(default),
        }
    }

    fn vec3(&self, key: &str, v: &S<Vec3>) -> Result<V3, SceneError> {
        let a = *v.get_ref();
        if a.iter().all(|x| x.is_finite()) {
            Ok(V3::from_array(a))
        } else {
            Err(self.err(
                key,
                Some(v.span()),
                format!(
                    "must be three finite numbers (got [{}, {}, {}])",
                    a[0], a[1], a[2]
                ),
            ))
        }
    }

    fn opt_vec3(&self, key: &str, v: &Option<S<Vec3>>, default: V3) -> Result<V3, SceneError> {
        match v {
            Some(v) => self.vec3(key, v),
            None => Ok(default),
        }
    }

    /// `velocity`, `move_start`, `move_end` of a wall or mesh under `key`.
    fn motion(
        &self,
        key: &str,
        velocity: &Option<S<Vec3>>,
        move_start: &Option<S<f64>>,
        move_end: &Option<S<f64>>,
    ) -> Result<WallMotion, SceneError> {
        let kp = |s: &str| format!("{key}.{s}");
        let velocity = self.opt_vec3(&kp("velocity"), velocity, V3::ZERO)?;
        let start = self.opt_range(&kp("move_start"), move_start, 0.0, |x| x >= 0.0, ">= 0 (s)")?;
        let end = match move_end {
            Some(e) => self.num(
                &kp("move_end"),
                e,
                |x| x >= start,
                &format!(">= move_start = {start} (s)"),
            )?,
            None => FOREVER,
        };
        Ok(WallMotion {
            velocity,
            start,
            end,
        })
    }

    /// The `name` of a wall or mesh under `key` (it heads CSV columns): letters, digits and `_`,
    /// not `taken`; `default` when absent.
    fn column_name(
        &self,
        key: &str,
        name: &Option<S<String>>,
        kind: &str,
        others: &str,
        taken: impl Fn(&str) -> bool,
        default: String,
    ) -> Result<String, SceneError> {
        let Some(n) = name else {
            return Ok(default);
        };
        let s = n.get_ref();
        if s.is_empty() || !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(self.err(
                format!("{key}.name"),
                Some(n.span()),
                format!("{kind} names use only letters, digits and `_` (they head CSV columns)"),
            ));
        }
        if taken(s) {
            return Err(self.err(
                format!("{key}.name"),
                Some(n.span()),
                format!("the name `{s}` is used by {others}"),
            ));
        }
        Ok(s.clone())
    }

    fn unit(&self, key: &str, v: &S<Vec3>) -> Result<V3, SceneError> {
        let x = self.vec3(key, v)?;
        match x.normalized() {
            Some(u) => Ok(u),
            None => Err(self.err(
                key,
                Some(v.span()),
                "must be a non-zero vector (got [0, 0, 0])",
            )),
        }
    }

    fn nonzero_u32(&self, key: &str, v: &S<u32>) -> Result<u32, SceneError> {
        if *v.get_ref() >= 1 {
            Ok(*v.get_ref())
        } else {
            Err(self.err(key, Some(v.span()), "must be >= 1 (got 0)"))
        }
    }
}

fn span_of<T>(v: &Option<S<T>>) -> Option<Range<usize>> {
    v.as_ref().map(|s| s.span())
}

// ------------------------------------------------------------------------------------------------
// The file format (serde). Every struct denies unknown keys.
// ------------------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: Option<S<String>>,
    description: Option<S<String>>,
    simulation: S<SimulationDef>,
    domain: S<DomainDef>,
    neighbor: Option<S<NeighborDef>>,
    contact: Option<S<ContactDef>>,
    timestep_check: Option<S<TimestepDef>>,
    #[serde(default)]
    materials: BTreeMap<String, S<MaterialDef>>,
    pair_default: Option<S<PairDef>>,
    #[serde(default)]
    pair: Vec<S<PairEntry>>,
    #[serde(default)]
    wall: Vec<S<WallDef>>,
    #[serde(default)]
    mesh: Vec<S<MeshDef>>,
    #[serde(default)]
    clump: Vec<S<ClumpDef>>,
    #[serde(default)]
    superquadric: Vec<S<SuperquadricDef>>,
    superquadric_solver: Option<S<SqSolverDef>>,
    #[serde(default)]
    insert: Vec<S<InsertDef>>,
    capacity: Option<S<CapacityDef>>,
    output: Option<S<OutputDef>>,
    fluid: Option<S<crate::fluid_scene::FluidDef>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SimulationDef {
    dt: S<f64>,
    steps: Option<S<u64>>,
    duration: Option<S<f64>>,
    gravity: Option<S<Vec3>>,
    seed: Option<S<u64>>,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum ExitName {
    Error,
    Remove,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DomainDef {
    lo: S<Vec3>,
    hi: S<Vec3>,
    on_exit: Option<S<ExitName>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NeighborDef {
    skin: Option<S<f64>>,
    max_radius: Option<S<f64>>,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum NormalName {
    Hertz,
    Hooke,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum DampingName {
    Unclipped,
    Clipped,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum TangentialName {
    None,
    History,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum RollingName {
    None,
    ConstantTorque,
    ElasticPlastic,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum CohesionName {
    None,
    Sjkr,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactDef {
    normal: Option<S<NormalName>>,
    hooke_stiffness: Option<S<f64>>,
    hooke_velocity: Option<S<f64>>,
    damping: Option<S<DampingName>>,
    tangential: Option<S<TangentialName>>,
    rolling: Option<S<RollingName>>,
    cohesion: Option<S<CohesionName>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TimestepDef {
    rayleigh_fraction: Option<S<f64>>,
    collision_fraction: Option<S<f64>>,
    characteristic_velocity: Option<S<f64>>,
    allow_unstable: Option<S<bool>>,
    max_overlap_fraction: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialDef {
    youngs_modulus: Option<S<f64>>,
    poisson_ratio: Option<S<f64>>,
    density: Option<S<f64>>,
    rigid: Option<S<bool>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PairDef {
    restitution: Option<S<f64>>,
    friction: Option<S<f64>>,
    rolling_friction: Option<S<f64>>,
    rolling_damping: Option<S<f64>>,
    cohesion: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PairEntry {
    materials: S<[String; 2]>,
    restitution: Option<S<f64>>,
    friction: Option<S<f64>>,
    rolling_friction: Option<S<f64>>,
    rolling_damping: Option<S<f64>>,
    cohesion: Option<S<f64>>,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum WallType {
    Plane,
    Rect,
    Disk,
    Cylinder,
}

impl WallType {
    fn name(self) -> &'static str {
        match self {
            WallType::Plane => "plane",
            WallType::Rect => "rect",
            WallType::Disk => "disk",
            WallType::Cylinder => "cylinder",
        }
    }
    /// Geometry keys of this type (required, then optional).
    fn keys(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            WallType::Plane => (&["point", "normal"], &[]),
            WallType::Rect => (&["center", "normal", "u", "half_u", "half_v"], &[]),
            WallType::Disk => (&["center", "normal", "radius"], &[]),
            WallType::Cylinder => (&["base", "axis", "radius", "length"], &[]),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WallDef {
    #[serde(rename = "type")]
    kind: S<WallType>,
    name: Option<S<String>>,
    material: S<String>,
    point: Option<S<Vec3>>,
    normal: Option<S<Vec3>>,
    center: Option<S<Vec3>>,
    u: Option<S<Vec3>>,
    half_u: Option<S<f64>>,
    half_v: Option<S<f64>>,
    radius: Option<S<f64>>,
    base: Option<S<Vec3>>,
    axis: Option<S<Vec3>>,
    length: Option<S<f64>>,
    velocity: Option<S<Vec3>>,
    move_start: Option<S<f64>>,
    move_end: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshDef {
    name: Option<S<String>>,
    material: S<String>,
    file: S<String>,
    scale: Option<S<f64>>,
    offset: Option<S<Vec3>>,
    bin: Option<S<f64>>,
    velocity: Option<S<Vec3>>,
    move_start: Option<S<f64>>,
    move_end: Option<S<f64>>,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum InsertType {
    Lattice,
    Random,
}

#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum BasisName {
    Number,
    Mass,
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum RegionDef {
    Box {
        lo: S<Vec3>,
        hi: S<Vec3>,
    },
    Cylinder {
        center: S<[f64; 2]>,
        radius: S<f64>,
        z_lo: S<f64>,
        z_hi: S<f64>,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SizeDef {
    radius: S<f64>,
    fraction: S<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SixSphereDef {
    diameter: S<f64>,
    beta: S<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MemberDef {
    center: S<Vec3>,
    radius: S<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ClumpDef {
    name: S<String>,
    six_sphere: Option<S<SixSphereDef>>,
    members: Option<S<Vec<MemberDef>>>,
    quadrature: Option<S<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SuperquadricDef {
    name: S<String>,
    /// Half axes a, b, c (m).
    half_axes: S<Vec3>,
    /// Exponents (default 2, 2: an ellipsoid).
    n1: Option<S<f64>>,
    n2: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SqSolverDef {
    tolerance: Option<S<f64>>,
    max_iterations: Option<S<u32>>,
    /// `gaussian` (default), `mean` or `skip`.
    curvature: Option<S<String>>,
    radius_cap: Option<S<f64>>,
    /// Contact reuse threshold (0: off).
    reuse: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InsertDef {
    #[serde(rename = "type")]
    kind: S<InsertType>,
    region: S<RegionDef>,
    material: S<String>,
    clump: Option<S<String>>,
    superquadric: Option<S<String>>,
    count: Option<S<u32>>,
    spacing: Option<S<f64>>,
    jitter: Option<S<f64>>,
    radius: Option<S<f64>>,
    sizes: Option<S<Vec<SizeDef>>>,
    basis: Option<S<BasisName>>,
    velocity: Option<S<Vec3>>,
    velocity_jitter: Option<S<Vec3>>,
    seed: Option<S<u64>>,
    max_attempts: Option<S<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CapacityDef {
    particles: Option<S<u32>>,
    pairs: Option<S<u32>>,
    wall_contacts: Option<S<u32>>,
    walls: Option<S<u32>>,
    materials: Option<S<u32>>,
    cells: Option<S<u32>>,
    removal_log: Option<S<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputDef {
    every: Option<S<u64>>,
    csv_every: Option<S<u64>>,
    vtk: Option<S<bool>>,
    vtk_walls: Option<S<bool>>,
    vtk_format: Option<S<VtkFormat>>,
    csv: Option<S<bool>>,
    summary: Option<S<bool>>,
    checkpoint: Option<S<bool>>,
}

// ------------------------------------------------------------------------------------------------
// The validated scene
// ------------------------------------------------------------------------------------------------

/// A named wall of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct WallSpec {
    /// The wall's name (`name` key, default `wall<i>`): CSV column prefix.
    pub name: String,
    /// `plane`, `rect`, `disk` or `cylinder`.
    pub kind: &'static str,
    /// Line of the `[[wall]]` table (for errors found when the world is built).
    pub line: Option<u32>,
    pub wall: Wall,
}

/// A triangle-mesh wall of the scene (`[[mesh]]`): an STL file read when the world is built.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSpec {
    /// The mesh's name (`name` key, default `mesh<i>`).
    pub name: String,
    /// The STL file as written in the scene (relative paths are relative to the scene file).
    pub file: String,
    /// 1-based line of the `file` key (for errors at build time).
    pub line: Option<u32>,
    /// Coordinates are multiplied by `scale`, then `offset` is added.
    pub scale: f64,
    pub offset: V3,
    /// Bin edge of the mesh's query grid (m).
    pub bin: f64,
    pub material: u32,
    pub motion: WallMotion,
}

/// How an insert places its particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InsertKind {
    /// Simple-cubic lattice; at most `max_count` particles (`None`: every site).
    Lattice {
        spacing: f64,
        jitter: f64,
        max_count: Option<u32>,
    },
    /// Random sequential addition of `count` particles.
    Random { count: u32, max_attempts: u32 },
}

/// A validated `[[insert]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct InsertSpec {
    /// `insert[i]`.
    pub key: String,
    /// Line of the `[[insert]]` table.
    pub line: Option<u32>,
    pub kind: InsertKind,
    pub region: Region,
    pub sizes: SizeDistribution,
    pub material: u32,
    pub velocity: InitialVelocity,
    pub seed: u64,
    /// `Some((template, members))`: the insert places clumps of this `[[clump]]` template
    /// (`sizes` then holds its largest member radius).
    pub clump: Option<(u32, u32)>,
}

/// A validated `[[superquadric]]`: a named shape.
#[derive(Clone, Debug, PartialEq)]
pub struct SuperquadricSpecScene {
    pub name: String,
    pub shape: Superquadric,
}

/// A validated `[[clump]]`: a named template (in its principal frame).
#[derive(Clone, Debug, PartialEq)]
pub struct ClumpSpecScene {
    pub name: String,
    pub template: ClumpTemplate,
}

/// Largest number of members of a `[[clump]]` given by `members` (set-up cost bound).
pub const SCENE_MAX_MEMBERS: usize = 64;
/// Largest `quadrature` of a `[[clump]]` (set-up cost bound).
pub const SCENE_MAX_QUADRATURE: u32 = 2048;

impl InsertSpec {
    /// The most particles this insert can place (exact for random fills, an upper bound for
    /// lattices).
    pub fn max_particles(&self) -> u64 {
        match self.kind {
            InsertKind::Random { count, .. } => count as u64 * self.clump.map_or(1, |c| c.1 as u64),
            InsertKind::Lattice {
                spacing, max_count, ..
            } => {
                let (lo, hi) = self.region.bounds();
                let n = |l: f64, h: f64| ((h - l) / spacing + 1e-9).floor().max(0.0) as u64;
                let sites = n(lo.x, hi.x)
                    .saturating_mul(n(lo.y, hi.y))
                    .saturating_mul(n(lo.z, hi.z));
                match max_count {
                    Some(c) => sites.min(c as u64),
                    None => sites,
                }
            }
        }
    }
}

/// A validated scene: everything needed to build its world and run it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// `name` key, or the file's stem.
    pub name: String,
    pub description: String,
    /// The file it was read from (`"<string>"` when parsed from a string).
    pub file: String,
    /// Directory of the file (for nothing but reports; output paths are relative to the
    /// working directory).
    pub dir: Option<PathBuf>,
    pub config: WorldConfig,
    /// Steps of a full run (`simulation.steps`, or `simulation.duration / dt` rounded).
    pub steps: u64,
    pub seed: u64,
    /// Materials in index order (alphabetical by name).
    pub materials: Vec<(String, Material)>,
    /// Explicit pairs: (material a, material b, properties).
    pub pairs: Vec<(u32, u32, PairProps)>,
    pub walls: Vec<WallSpec>,
    /// Triangle-mesh walls (added after `walls`).
    pub meshes: Vec<MeshSpec>,
    pub inserts: Vec<InsertSpec>,
    /// Clump templates (`[[clump]]`, file order).
    pub clumps: Vec<ClumpSpecScene>,
    /// Superquadric shapes (`[[superquadric]]`, file order); an insert's `clump` index counts
    /// the `[[clump]]` templates first, then these (the world's template order).
    pub superquadrics: Vec<SuperquadricSpecScene>,
    /// `[superquadric_solver]` (defaults: `SqParams::default()`).
    pub sq_params: SqParams,
    pub output: OutputSettings,
    /// Things that are valid but probably not meant (unused model parameters...).
    pub warnings: Vec<String>,
    /// The `[fluid]` table (unresolved CFD-DEM gas; `None`: a dry scene).
    pub fluid: Option<crate::fluid_scene::FluidSpec>,
}

impl Scene {
    /// Read and validate a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: file.clone(),
            key: None,
            line: None,
            column: None,
            message: format!("cannot read the scene file: {e} (valid: a readable UTF-8 TOML file)"),
            source_line: None,
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        let mut s = Scene::parse(&src, &file, &stem)?;
        s.dir = path.parent().map(Path::to_path_buf);
        Ok(s)
    }

    /// Parse and validate scene text. `file` labels errors; `default_name` is used when the
    /// scene has no `name` key.
    pub fn parse(src: &str, file: &str, default_name: &str) -> Result<Scene, SceneError> {
        let cx = Cx { file, src };
        let def: SceneFile = toml::from_str(src).map_err(|e| cx.toml_err(&e))?;
        validate(&cx, def, default_name)
    }

    /// Parse a scene from a string (errors are labelled `<string>`).
    pub fn from_str_named(src: &str, default_name: &str) -> Result<Scene, SceneError> {
        Scene::parse(src, "<string>", default_name)
    }

    /// Number of particles the inserts place at most (the default particle capacity).
    pub fn max_particles(&self) -> u64 {
        self.inserts.iter().map(InsertSpec::max_particles).sum()
    }

    fn build_err(&self, key: &str, line: Option<u32>, msg: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.clone(),
            key: Some(key.to_string()),
            line,
            column: None,
            message: msg.into(),
            source_line: None,
        }
    }

    /// Where the STL file of a mesh is: as written when absolute, else relative to the scene
    /// file's directory (the working directory for scenes parsed from a string).
    pub fn mesh_path(&self, m: &MeshSpec) -> PathBuf {
        let p = Path::new(&m.file);
        match &self.dir {
            Some(d) if p.is_relative() => d.join(p),
            _ => p.to_path_buf(),
        }
    }

    /// Build a fresh world: materials, pairs, walls, then the inserts in file order.
    pub fn build(&self) -> Result<World, SceneError> {
        check_reservable(&self.config).map_err(|m| self.build_err("capacity", None, m))?;
        let mut w = World::new(self.config)
            .map_err(|e| self.build_err("scene", None, format!("cannot create the world: {e}")))?;
        for (name, m) in &self.materials {
            w.add_material(*m)
                .map_err(|e| self.build_err(&format!("materials.{name}"), None, e.to_string()))?;
        }
        for (k, &(a, b, p)) in self.pairs.iter().enumerate() {
            w.set_pair(a, b, p)
                .map_err(|e| self.build_err(&format!("pair[{k}]"), None, e.to_string()))?;
        }
        for (k, ws) in self.walls.iter().enumerate() {
            w.add_wall(ws.wall)
                .map_err(|e| self.build_err(&format!("wall[{k}]"), ws.line, e.to_string()))?;
        }
        for (k, ms) in self.meshes.iter().enumerate() {
            let key = format!("mesh[{k}].file");
            let path = self.mesh_path(ms);
            let stl = crate::stl::read(&path, ms.scale, ms.offset)
                .map_err(|e| self.build_err(&key, ms.line, e.to_string()))?;
            let max_bins = 1u32 << 24;
            let mesh =
                TriMesh::new(&stl.vertices, &stl.triangles, ms.bin, max_bins).map_err(|e| {
                    self.build_err(
                        &key,
                        ms.line,
                        format!(
                            "`{}`: {e} (bin = {} m; at most {max_bins} bins: raise mesh[{k}].bin)",
                            path.display(),
                            ms.bin
                        ),
                    )
                })?;
            w.add_mesh(mesh, ms.material, ms.motion)
                .map_err(|e| self.build_err(&format!("mesh[{k}]"), ms.line, e.to_string()))?;
        }
        // Bodies per kind: an insert's template index counts the clumps first, then the
        // superquadric shapes (the world's template order).
        let nc = self.clumps.len() as u32;
        let bodies = |sq: bool| -> u32 {
            let n: u64 = self
                .inserts
                .iter()
                .filter_map(|i| match (i.clump, i.kind) {
                    (Some((t, _)), InsertKind::Random { count, .. }) if (t >= nc) == sq => {
                        Some(count as u64)
                    }
                    _ => None,
                })
                .sum();
            n.clamp(1, self.config.capacity.particles as u64) as u32
        };
        if !self.clumps.is_empty() {
            let t: Vec<ClumpTemplate> = self.clumps.iter().map(|c| c.template.clone()).collect();
            w.enable_clumps(&t, bodies(false))
                .map_err(|e| self.build_err("clump", None, e.to_string()))?;
        }
        if !self.superquadrics.is_empty() {
            let t: Vec<Superquadric> = self.superquadrics.iter().map(|c| c.shape).collect();
            w.enable_superquadrics(&t, bodies(true), self.sq_params)
                .map_err(|e| self.build_err("superquadric", None, e.to_string()))?;
        }
        for ins in &self.inserts {
            if let (
                Some((t, _)),
                InsertKind::Random {
                    count,
                    max_attempts,
                },
            ) = (ins.clump, ins.kind)
            {
                insert::fill_random_clumps(
                    &mut w,
                    ins.region,
                    &[(t, count)],
                    ins.material,
                    ins.velocity,
                    ins.seed,
                    max_attempts,
                )
                .map_err(|e| self.build_err(&ins.key, ins.line, e.to_string()))?;
                continue;
            }
            let placed = match ins.kind {
                InsertKind::Lattice {
                    spacing,
                    jitter,
                    max_count,
                } => insert::fill_lattice(
                    &mut w,
                    ins.region,
                    spacing,
                    jitter,
                    &ins.sizes,
                    ins.material,
                    ins.velocity,
                    max_count.unwrap_or(u32::MAX),
                    ins.seed,
                ),
                InsertKind::Random {
                    count,
                    max_attempts,
                } => insert::fill_random(
                    &mut w,
                    ins.region,
                    count,
                    &ins.sizes,
                    ins.material,
                    ins.velocity,
                    ins.seed,
                    max_attempts,
                ),
            }
            .map_err(|e| self.build_err(&ins.key, ins.line, e.to_string()))?;
            if let InsertKind::Lattice {
                max_count: Some(c), ..
            } = ins.kind
            {
                if (placed.len() as u64) < c as u64 {
                    return Err(self.build_err(
                        &ins.key,
                        ins.line,
                        format!(
                            "the lattice has only {} sites in the region but count = {c} \
                             (enlarge the region, reduce the spacing, or lower count)",
                            placed.len()
                        ),
                    ));
                }
            }
        }
        Ok(w)
    }
}

// ------------------------------------------------------------------------------------------------
// Validation
// ------------------------------------------------------------------------------------------------

fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
}

fn validate(cx: &Cx, f: SceneFile, default_name: &str) -> Result<Scene, SceneError> {
    let mut warnings = Vec::new();

    // Name.
    let name = match &f.name {
        Some(n) => {
            if !valid_name(n.get_ref()) {
                return Err(cx.err(
                    "name",
                    Some(n.span()),
                    "must be non-empty and use only letters, digits, `_`, `-` and `.` \
                     (it names the output directory)",
                ));
            }
            n.get_ref().clone()
        }
        None => {
            let n: String = default_name
                .chars()
                .map(|c| if valid_name(&c.to_string()) { c } else { '_' })
                .collect();
            if n.is_empty() {
                "scene".into()
            } else {
                n
            }
        }
    };
    let description = f
        .description
        .as_ref()
        .map(|d| d.get_ref().clone())
        .unwrap_or_default();

    // [simulation]
    let sim = f.simulation.get_ref();
    let dt = cx.positive("simulation.dt", &sim.dt)?;
    let steps = match (&sim.steps, &sim.duration) {
        (Some(_), Some(d)) => {
            return Err(cx.err(
                "simulation.duration",
                Some(d.span()),
                "give either steps or duration, not both",
            ))
        }
        (Some(s), None) => *s.get_ref(),
        (None, Some(d)) => {
            let d = cx.positive("simulation.duration", d)?;
            let n = (d / dt).round();
            if !(1.0..1e18).contains(&n) {
                return Err(cx.err(
                    "simulation.duration",
                    span_of(&sim.duration),
                    format!("duration / dt = {n} steps: must be between 1 and 1e18"),
                ));
            }
            n as u64
        }
        (None, None) => {
            return Err(cx.err(
                "simulation",
                Some(f.simulation.span()),
                "needs `steps` (a number of steps) or `duration` (seconds)",
            ))
        }
    };
    let gravity = cx.opt_vec3("simulation.gravity", &sim.gravity, V3::new(0.0, 0.0, -9.81))?;
    let seed = sim.seed.as_ref().map(|s| *s.get_ref()).unwrap_or(0);

    // [domain]
    let dom = f.domain.get_ref();
    let lo = cx.vec3("domain.lo", &dom.lo)?;
    let hi = cx.vec3("domain.hi", &dom.hi)?;
    for (a, b, c) in [(lo.x, hi.x, "x"), (lo.y, hi.y, "y"), (lo.z, hi.z, "z")] {
        if b <= a {
            return Err(cx.err(
                "domain.hi",
                Some(dom.hi.span()),
                format!("must be greater than domain.lo in {c} ({b} <= {a})"),
            ));
        }
    }
    let on_exit = match dom.on_exit.as_ref().map(|s| *s.get_ref()) {
        None | Some(ExitName::Error) => ExitPolicy::Error,
        Some(ExitName::Remove) => ExitPolicy::Remove,
    };

    // [contact]
    let mut contact = ContactModel::default();
    if let Some(c) = &f.contact {
        let c = c.get_ref();
        let normal = c
            .normal
            .as_ref()
            .map(|s| *s.get_ref())
            .unwrap_or(NormalName::Hertz);
        contact.normal = match normal {
            NormalName::Hertz => {
                for (k, v) in [
                    ("contact.hooke_stiffness", &c.hooke_stiffness),
                    ("contact.hooke_velocity", &c.hooke_velocity),
                ] {
                    if let Some(v) = v {
                        return Err(cx.err(
                            k,
                            Some(v.span()),
                            "only applies to normal = \"hooke\" (normal is \"hertz\")",
                        ));
                    }
                }
                NormalModel::Hertz
            }
            NormalName::Hooke => match (&c.hooke_stiffness, &c.hooke_velocity) {
                (Some(k), None) => NormalModel::Hooke {
                    stiffness: HookeStiffness::Given(cx.positive("contact.hooke_stiffness", k)?),
                },
                (None, Some(v)) => NormalModel::Hooke {
                    stiffness: HookeStiffness::FromVelocity(
                        cx.positive("contact.hooke_velocity", v)?,
                    ),
                },
                (Some(_), Some(v)) => {
                    return Err(cx.err(
                        "contact.hooke_velocity",
                        Some(v.span()),
                        "give either hooke_stiffness (N/m) or hooke_velocity (m/s), not both",
                    ))
                }
                (None, None) => {
                    return Err(cx.err(
                        "contact.normal",
                        span_of(&c.normal),
                        "normal = \"hooke\" needs hooke_stiffness (N/m) or hooke_velocity (m/s)",
                    ))
                }
            },
        };
        if let Some(d) = &c.damping {
            contact.damping = match d.get_ref() {
                DampingName::Unclipped => Damping::Unclipped,
                DampingName::Clipped => Damping::Clipped,
            };
        }
        if let Some(t) = &c.tangential {
            contact.tangential = match t.get_ref() {
                TangentialName::None => Tangential::None,
                TangentialName::History => Tangential::History,
            };
        }
        if let Some(r) = &c.rolling {
            contact.rolling = match r.get_ref() {
                RollingName::None => Rolling::None,
                RollingName::ConstantTorque => Rolling::ConstantTorque,
                RollingName::ElasticPlastic => Rolling::ElasticPlastic,
            };
        }
        if let Some(h) = &c.cohesion {
            contact.cohesion = match h.get_ref() {
                CohesionName::None => Cohesion::None,
                CohesionName::Sjkr => Cohesion::Sjkr,
            };
        }
        if let Err(e) = contact.validate() {
            return Err(cx.err(
                "contact",
                Some(f.contact.as_ref().unwrap().span()),
                e.to_string(),
            ));
        }
    }

    // [timestep_check]
    let mut timestep = TimestepCheck::default();
    if let Some(t) = &f.timestep_check {
        let t = t.get_ref();
        let frac = |x: f64| x > 0.0 && x <= 1.0;
        timestep.rayleigh_fraction = cx.opt_range(
            "timestep_check.rayleigh_fraction",
            &t.rayleigh_fraction,
            timestep.rayleigh_fraction,
            frac,
            "in (0, 1]",
        )?;
        timestep.collision_fraction = cx.opt_range(
            "timestep_check.collision_fraction",
            &t.collision_fraction,
            timestep.collision_fraction,
            frac,
            "in (0, 1]",
        )?;
        timestep.characteristic_velocity = cx.opt_positive(
            "timestep_check.characteristic_velocity",
            &t.characteristic_velocity,
            timestep.characteristic_velocity,
        )?;
        timestep.allow_unstable = t
            .allow_unstable
            .as_ref()
            .map(|b| *b.get_ref())
            .unwrap_or(false);
        timestep.max_overlap_fraction = cx.opt_range(
            "timestep_check.max_overlap_fraction",
            &t.max_overlap_fraction,
            timestep.max_overlap_fraction,
            |x| x > 0.0 && x <= 2.0,
            "in (0, 2]",
        )?;
    }

    // [materials.NAME]
    let mut materials: Vec<(String, Material)> = Vec::new();
    for (mname, m) in &f.materials {
        let key = format!("materials.{mname}");
        if !valid_name(mname) {
            return Err(cx.err(
                &key,
                Some(m.span()),
                "material names use only letters, digits, `_`, `-` and `.`",
            ));
        }
        let d = m.get_ref();
        let rigid = d.rigid.as_ref().map(|b| *b.get_ref()).unwrap_or(false);
        let mat = if rigid {
            for (k, v) in [
                ("youngs_modulus", &d.youngs_modulus),
                ("poisson_ratio", &d.poisson_ratio),
                ("density", &d.density),
            ] {
                if let Some(v) = v {
                    return Err(cx.err(
                        format!("{key}.{k}"),
                        Some(v.span()),
                        "has no meaning for a rigid material (rigid = true): remove it",
                    ));
                }
            }
            Material {
                youngs_modulus: RIGID_YOUNGS_MODULUS,
                poisson_ratio: 0.25,
                density: 1.0,
                rigid: true,
            }
        } else {
            let need = |k: &str, v: &Option<S<f64>>| -> Result<(), SceneError> {
                if v.is_none() {
                    Err(cx.err(
                        format!("{key}.{k}"),
                        Some(m.span()),
                        "is required for a deformable material (or set rigid = true)",
                    ))
                } else {
                    Ok(())
                }
            };
            need("youngs_modulus", &d.youngs_modulus)?;
            need("poisson_ratio", &d.poisson_ratio)?;
            need("density", &d.density)?;
            let e = cx.positive(
                &format!("{key}.youngs_modulus"),
                d.youngs_modulus.as_ref().unwrap(),
            )?;
            let nu = cx.num(
                &format!("{key}.poisson_ratio"),
                d.poisson_ratio.as_ref().unwrap(),
                |x| x > -1.0 && x < 0.5,
                "in (-1, 0.5)",
            )?;
            let rho = cx.positive(&format!("{key}.density"), d.density.as_ref().unwrap())?;
            Material::new(e, nu, rho)
        };
        if let Err(e) = mat.validate() {
            return Err(cx.err(&key, Some(m.span()), e.to_string()));
        }
        materials.push((mname.clone(), mat));
    }
    let mat_index = |key: &str, v: &S<String>| -> Result<u32, SceneError> {
        match materials.iter().position(|(n, _)| n == v.get_ref()) {
            Some(i) => Ok(i as u32),
            None => {
                let names: Vec<&str> = materials.iter().map(|(n, _)| n.as_str()).collect();
                Err(cx.err(
                    key,
                    Some(v.span()),
                    if names.is_empty() {
                        format!(
                            "unknown material `{}`: the scene defines no [materials.NAME]",
                            v.get_ref()
                        )
                    } else {
                        format!(
                            "unknown material `{}` (defined: {})",
                            v.get_ref(),
                            names.join(", ")
                        )
                    },
                ))
            }
        }
    };

    // [pair_default], [[pair]]
    let base = PairProps::default();
    let read_pair = |key: &str,
                     defaults: PairProps,
                     restitution: &Option<S<f64>>,
                     friction: &Option<S<f64>>,
                     rolling_friction: &Option<S<f64>>,
                     rolling_damping: &Option<S<f64>>,
                     cohesion: &Option<S<f64>>|
     -> Result<PairProps, SceneError> {
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        let nonneg = |x: f64| x >= 0.0;
        Ok(PairProps {
            restitution: cx.opt_range(
                &format!("{key}.restitution"),
                restitution,
                defaults.restitution,
                unit,
                "in [0, 1]",
            )?,
            friction: cx.opt_range(
                &format!("{key}.friction"),
                friction,
                defaults.friction,
                nonneg,
                ">= 0",
            )?,
            rolling_friction: cx.opt_range(
                &format!("{key}.rolling_friction"),
                rolling_friction,
                defaults.rolling_friction,
                nonneg,
                ">= 0",
            )?,
            rolling_damping: cx.opt_range(
                &format!("{key}.rolling_damping"),
                rolling_damping,
                defaults.rolling_damping,
                unit,
                "in [0, 1]",
            )?,
            cohesion: cx.opt_range(
                &format!("{key}.cohesion"),
                cohesion,
                defaults.cohesion,
                nonneg,
                ">= 0 (J/m³)",
            )?,
        })
    };
    let default_pair = match &f.pair_default {
        Some(p) => {
            let p = p.get_ref();
            read_pair(
                "pair_default",
                base,
                &p.restitution,
                &p.friction,
                &p.rolling_friction,
                &p.rolling_damping,
                &p.cohesion,
            )?
        }
        None => base,
    };
    let mut pairs: Vec<(u32, u32, PairProps)> = Vec::new();
    for (k, p) in f.pair.iter().enumerate() {
        let key = format!("pair[{k}]");
        let d = p.get_ref();
        let names = d.materials.get_ref();
        let find = |n: &String| -> Result<u32, SceneError> {
            let s = S::new(d.materials.span(), n.clone());
            mat_index(&format!("{key}.materials"), &s)
        };
        let a = find(&names[0])?;
        let b = find(&names[1])?;
        if materials[a as usize].1.rigid && materials[b as usize].1.rigid {
            return Err(cx.err(
                format!("{key}.materials"),
                Some(d.materials.span()),
                "both materials are rigid: two rigid bodies never touch",
            ));
        }
        if pairs
            .iter()
            .any(|&(x, y, _)| (x, y) == (a, b) || (x, y) == (b, a))
        {
            return Err(cx.err(
                format!("{key}.materials"),
                Some(d.materials.span()),
                format!("the pair ({}, {}) is given twice", names[0], names[1]),
            ));
        }
        let props = read_pair(
            &key,
            default_pair,
            &d.restitution,
            &d.friction,
            &d.rolling_friction,
            &d.rolling_damping,
            &d.cohesion,
        )?;
        pairs.push((a, b, props));
    }
    // Warn about pair parameters the contact model ignores.
    {
        let all = std::iter::once(("pair_default".to_string(), default_pair)).chain(
            pairs
                .iter()
                .enumerate()
                .map(|(k, p)| (format!("pair[{k}]"), p.2)),
        );
        for (key, p) in all {
            if p.rolling_friction > 0.0 && contact.rolling == Rolling::None {
                warnings.push(format!(
                    "{key}.rolling_friction = {} has no effect: [contact] rolling = \"none\"",
                    p.rolling_friction
                ));
            }
            if p.cohesion > 0.0 && contact.cohesion == Cohesion::None {
                warnings.push(format!(
                    "{key}.cohesion = {} has no effect: [contact] cohesion = \"none\"",
                    p.cohesion
                ));
            }
        }
    }

    // [[wall]]
    let mut walls: Vec<WallSpec> = Vec::new();
    for (k, w) in f.wall.iter().enumerate() {
        let key = format!("wall[{k}]");
        let d = w.get_ref();
        let kind = *d.kind.get_ref();
        let present: [(&str, Option<Range<usize>>); 10] = [
            ("point", span_of(&d.point)),
            ("normal", span_of(&d.normal)),
            ("center", span_of(&d.center)),
            ("u", span_of(&d.u)),
            ("half_u", span_of(&d.half_u)),
            ("half_v", span_of(&d.half_v)),
            ("radius", span_of(&d.radius)),
            ("base", span_of(&d.base)),
            ("axis", span_of(&d.axis)),
            ("length", span_of(&d.length)),
        ];
        let (req, opt) = kind.keys();
        for (pk, sp) in &present {
            if let Some(sp) = sp {
                if !req.contains(pk) && !opt.contains(pk) {
                    let mut all: Vec<&str> = req.to_vec();
                    all.extend_from_slice(opt);
                    return Err(cx.err(
                        format!("{key}.{pk}"),
                        Some(sp.clone()),
                        format!(
                            "is not a key of a {} wall (it takes {})",
                            kind.name(),
                            all.join(", ")
                        ),
                    ));
                }
            }
        }
        for rk in req {
            if present.iter().any(|(pk, sp)| pk == rk && sp.is_none()) {
                return Err(cx.err(
                    format!("{key}.{rk}"),
                    Some(w.span()),
                    format!(
                        "is required for a {} wall (it takes {})",
                        kind.name(),
                        req.join(", ")
                    ),
                ));
            }
        }
        let kp = |s: &str| format!("{key}.{s}");
        let shape = match kind {
            WallType::Plane => WallShape::Plane {
                point: cx.vec3(&kp("point"), d.point.as_ref().unwrap())?,
                normal: cx.unit(&kp("normal"), d.normal.as_ref().unwrap())?,
            },
            WallType::Rect => {
                let normal = cx.unit(&kp("normal"), d.normal.as_ref().unwrap())?;
                let u = cx.unit(&kp("u"), d.u.as_ref().unwrap())?;
                if (u - normal * u.dot(normal)).norm() < 1e-6 {
                    return Err(cx.err(
                        kp("u"),
                        span_of(&d.u),
                        "must not be parallel to the normal",
                    ));
                }
                WallShape::Rect {
                    center: cx.vec3(&kp("center"), d.center.as_ref().unwrap())?,
                    normal,
                    u,
                    half_u: cx.positive(&kp("half_u"), d.half_u.as_ref().unwrap())?,
                    half_v: cx.positive(&kp("half_v"), d.half_v.as_ref().unwrap())?,
                }
            }
            WallType::Disk => WallShape::Disk {
                center: cx.vec3(&kp("center"), d.center.as_ref().unwrap())?,
                normal: cx.unit(&kp("normal"), d.normal.as_ref().unwrap())?,
                radius: cx.positive(&kp("radius"), d.radius.as_ref().unwrap())?,
            },
            WallType::Cylinder => WallShape::Cylinder {
                base: cx.vec3(&kp("base"), d.base.as_ref().unwrap())?,
                axis: cx.unit(&kp("axis"), d.axis.as_ref().unwrap())?,
                radius: cx.positive(&kp("radius"), d.radius.as_ref().unwrap())?,
                length: cx.positive(&kp("length"), d.length.as_ref().unwrap())?,
            },
        };
        let shape = shape
            .normalized()
            .map_err(|e| cx.err(&key, Some(w.span()), e.to_string()))?;
        let material = mat_index(&kp("material"), &d.material)?;
        let motion = cx.motion(&key, &d.velocity, &d.move_start, &d.move_end)?;
        let wname = cx.column_name(
            &key,
            &d.name,
            "wall",
            "another wall",
            |n| walls.iter().any(|x| x.name == n),
            format!("wall{k}"),
        )?;
        walls.push(WallSpec {
            name: wname,
            kind: kind.name(),
            line: (!cx.src.is_empty()).then(|| cx.line_col(w.span().start).0),
            wall: Wall {
                shape,
                material,
                motion,
            },
        });
    }

    // [[mesh]]
    let mut meshes: Vec<MeshSpec> = Vec::new();
    for (k, m) in f.mesh.iter().enumerate() {
        let key = format!("mesh[{k}]");
        let kp = |s: &str| format!("{key}.{s}");
        let d = m.get_ref();
        let file = d.file.get_ref().clone();
        if file.trim().is_empty() {
            return Err(cx.err(
                kp("file"),
                Some(d.file.span()),
                "must name an STL file (ASCII or binary), e.g. `file = \"floor.stl\"`",
            ));
        }
        let (line, _, _) = cx.line_col(d.file.span().start);
        let scale = cx.opt_positive(&kp("scale"), &d.scale, 1.0)?;
        let offset = cx.opt_vec3(&kp("offset"), &d.offset, V3::ZERO)?;
        let material = mat_index(&kp("material"), &d.material)?;
        let motion = cx.motion(&key, &d.velocity, &d.move_start, &d.move_end)?;
        let name = cx.column_name(
            &key,
            &d.name,
            "mesh",
            "another wall or mesh",
            |n| walls.iter().any(|x| x.name == n) || meshes.iter().any(|x| x.name == n),
            format!("mesh{k}"),
        )?;
        meshes.push(MeshSpec {
            name,
            file,
            line: Some(line),
            scale,
            offset,
            bin: f64::NAN, // set below from the neighbour settings unless given
            material,
            motion,
        });
        if let Some(b) = &d.bin {
            let last = meshes.len() - 1;
            meshes[last].bin = cx.positive(&kp("bin"), b)?;
        }
    }

    // [[clump]]
    let mut clumps: Vec<ClumpSpecScene> = Vec::new();
    for (k, c) in f.clump.iter().enumerate() {
        let key = format!("clump[{k}]");
        let kp = |s: &str| format!("{key}.{s}");
        let d = c.get_ref();
        let name = d.name.get_ref().clone();
        if !valid_name(&name) || clumps.iter().any(|x| x.name == name) {
            return Err(cx.err(
                kp("name"),
                Some(d.name.span()),
                "must be a unique non-empty name of letters, digits, `_`, `-` and `.`",
            ));
        }
        let n = match &d.quadrature {
            Some(q) => {
                let n = *q.get_ref();
                if !(16..=SCENE_MAX_QUADRATURE).contains(&n) {
                    return Err(cx.err(
                        kp("quadrature"),
                        Some(q.span()),
                        format!(
                            "must be 16 ..= {SCENE_MAX_QUADRATURE} (columns per axis of the \
                             mass quadrature)"
                        ),
                    ));
                }
                n
            }
            None => tsubu_core::shape::clump::DEFAULT_QUADRATURE_N,
        };
        let template = match (&d.six_sphere, &d.members) {
            (Some(ss), None) => {
                let ssd = ss.get_ref();
                let dia = cx.positive(&kp("six_sphere.diameter"), &ssd.diameter)?;
                let beta = cx.num(
                    &kp("six_sphere.beta"),
                    &ssd.beta,
                    |x| (0.0..=2.0).contains(&x),
                    "0 ..= 2 (protruding coefficient; the seed sweeps 0.2 ... 0.5)",
                )?;
                ClumpTemplate::six_sphere(dia, beta, n)
                    .map_err(|e| cx.err(kp("six_sphere"), Some(ss.span()), e.to_string()))?
            }
            (None, Some(list)) => {
                let l = list.get_ref();
                if l.is_empty() || l.len() > SCENE_MAX_MEMBERS {
                    return Err(cx.err(
                        kp("members"),
                        Some(list.span()),
                        format!("needs 1 ..= {SCENE_MAX_MEMBERS} {{ center = [..], radius = .. }}"),
                    ));
                }
                let mut v = Vec::new();
                for (j, m) in l.iter().enumerate() {
                    let c = cx.vec3(&kp(&format!("members[{j}].center")), &m.center)?;
                    let r = cx.positive(&kp(&format!("members[{j}].radius")), &m.radius)?;
                    v.push(Sphere::new(c, r));
                }
                ClumpTemplate::new(&v, n)
                    .map_err(|e| cx.err(kp("members"), Some(list.span()), e.to_string()))?
            }
            _ => {
                return Err(cx.err(
                    &key,
                    Some(c.span()),
                    "needs exactly one of `six_sphere = { diameter = .., beta = .. }` or \
                     `members = [{ center = [x, y, z], radius = .. }, ..]`",
                ))
            }
        };
        clumps.push(ClumpSpecScene { name, template });
    }

    // [[superquadric]]
    let mut superquadrics: Vec<SuperquadricSpecScene> = Vec::new();
    for (k, c) in f.superquadric.iter().enumerate() {
        let key = format!("superquadric[{k}]");
        let kp = |s: &str| format!("{key}.{s}");
        let d = c.get_ref();
        let name = d.name.get_ref().clone();
        if !valid_name(&name)
            || superquadrics.iter().any(|x| x.name == name)
            || clumps.iter().any(|x| x.name == name)
        {
            return Err(cx.err(
                kp("name"),
                Some(d.name.span()),
                "must be a unique non-empty name of letters, digits, `_`, `-` and `.`",
            ));
        }
        let ax = cx.vec3(&kp("half_axes"), &d.half_axes)?;
        let ex = |k: &str, v: &Option<S<f64>>| -> Result<f64, SceneError> {
            match v {
                Some(v) => cx.num(
                    &kp(k),
                    v,
                    |x| (MIN_EXPONENT..=MAX_EXPONENT).contains(&x),
                    &format!("{MIN_EXPONENT} ..= {MAX_EXPONENT}"),
                ),
                None => Ok(2.0),
            }
        };
        let (n1, n2) = (ex("n1", &d.n1)?, ex("n2", &d.n2)?);
        let shape = Superquadric::new(ax.x, ax.y, ax.z, n1, n2)
            .map_err(|e| cx.err(kp("half_axes"), Some(d.half_axes.span()), e.to_string()))?;
        superquadrics.push(SuperquadricSpecScene { name, shape });
    }
    let sq_params = match &f.superquadric_solver {
        None => SqParams::default(),
        Some(sd) => {
            let d = sd.get_ref();
            let def = SqParams::default();
            let curvature = match d
                .curvature
                .as_ref()
                .map(|c| (c.get_ref().as_str(), c.span()))
            {
                None | Some(("gaussian", _)) => CurvatureRadius::Gaussian,
                Some(("mean", _)) => CurvatureRadius::Mean,
                Some(("skip", _)) => CurvatureRadius::Skip,
                Some((_, sp)) => {
                    return Err(cx.err(
                        "superquadric_solver.curvature",
                        Some(sp),
                        "must be \"gaussian\", \"mean\" or \"skip\"",
                    ))
                }
            };
            let tol = cx.opt_positive("superquadric_solver.tolerance", &d.tolerance, def.tol)?;
            let it = d
                .max_iterations
                .as_ref()
                .map_or(def.max_iter, |v| *v.get_ref());
            let cap = cx.opt_positive(
                "superquadric_solver.radius_cap",
                &d.radius_cap,
                def.radius_cap,
            )?;
            let p = SqParams::new(tol, it, curvature, cap)
                .map_err(|e| cx.err("superquadric_solver", Some(sd.span()), e.to_string()))?;
            match &d.reuse {
                None => p,
                Some(r) => p.with_reuse(*r.get_ref()).map_err(|e| {
                    cx.err("superquadric_solver.reuse", Some(r.span()), e.to_string())
                })?,
            }
        }
    };

    // [[insert]]
    let mut inserts: Vec<InsertSpec> = Vec::new();
    for (k, ins) in f.insert.iter().enumerate() {
        let key = format!("insert[{k}]");
        let kp = |s: &str| format!("{key}.{s}");
        let d = ins.get_ref();
        let kind = *d.kind.get_ref();
        let tname = match kind {
            InsertType::Lattice => "lattice",
            InsertType::Random => "random",
        };
        let not_for = |k: &str, sp: Option<Range<usize>>| -> Result<(), SceneError> {
            match sp {
                Some(sp) => Err(cx.err(
                    kp(k),
                    Some(sp),
                    format!("does not apply to type = \"{tname}\""),
                )),
                None => Ok(()),
            }
        };
        let region = match d.region.get_ref() {
            RegionDef::Box { lo, hi } => {
                let l = cx.vec3(&kp("region.box.lo"), lo)?;
                let h = cx.vec3(&kp("region.box.hi"), hi)?;
                if !(h.x > l.x && h.y > l.y && h.z > l.z) {
                    return Err(cx.err(
                        kp("region.box.hi"),
                        Some(hi.span()),
                        "must be greater than region.box.lo in x, y and z",
                    ));
                }
                Region::Box { lo: l, hi: h }
            }
            RegionDef::Cylinder {
                center,
                radius,
                z_lo,
                z_hi,
            } => {
                let c = *center.get_ref();
                if !c.iter().all(|x| x.is_finite()) {
                    return Err(cx.err(
                        kp("region.cylinder.center"),
                        Some(center.span()),
                        "must be two finite numbers [x, y]",
                    ));
                }
                let r = cx.positive(&kp("region.cylinder.radius"), radius)?;
                let zl = cx.num(&kp("region.cylinder.z_lo"), z_lo, |_| true, "finite")?;
                let zh = cx.num(
                    &kp("region.cylinder.z_hi"),
                    z_hi,
                    |x| x > zl,
                    &format!("> z_lo = {zl}"),
                )?;
                Region::Cylinder {
                    cx: c[0],
                    cy: c[1],
                    radius: r,
                    z_lo: zl,
                    z_hi: zh,
                }
            }
        };
        let (rlo, rhi) = region.bounds();
        if rlo.x < lo.x
            || rlo.y < lo.y
            || rlo.z < lo.z
            || rhi.x > hi.x
            || rhi.y > hi.y
            || rhi.z > hi.z
        {
            return Err(cx.err(
                kp("region"),
                Some(d.region.span()),
                format!(
                    "the region ({:?} to {:?}) is not inside the domain ({:?} to {:?})",
                    rlo.to_array(),
                    rhi.to_array(),
                    lo.to_array(),
                    hi.to_array()
                ),
            ));
        }
        // A superquadric insert: random only, no radius/sizes (placed as bodies, like clumps).
        let mut sq_radius = None;
        if let Some(sn) = &d.superquadric {
            if d.clump.is_some() {
                return Err(cx.err(
                    kp("superquadric"),
                    Some(sn.span()),
                    "an insert places either `clump` or `superquadric` bodies",
                ));
            }
            if kind != InsertType::Random {
                return Err(cx.err(
                    kp("superquadric"),
                    Some(sn.span()),
                    "superquadrics are placed by type = \"random\" only",
                ));
            }
            if let Some(sp) = span_of(&d.radius).or(span_of(&d.sizes)) {
                return Err(cx.err(
                    kp("superquadric"),
                    Some(sp),
                    "a superquadric insert takes its size from the [[superquadric]]: no radius \
                     or sizes",
                ));
            }
            match superquadrics.iter().position(|c| c.name == *sn.get_ref()) {
                Some(t) => sq_radius = Some((t as u32, superquadrics[t].shape.bounding_radius())),
                None => {
                    let names: Vec<&str> = superquadrics.iter().map(|c| c.name.as_str()).collect();
                    return Err(cx.err(
                        kp("superquadric"),
                        Some(sn.span()),
                        format!(
                            "unknown superquadric `{}` (defined by [[superquadric]]: {})",
                            sn.get_ref(),
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        ),
                    ));
                }
            }
        }
        // A clump insert: random only, no radius/sizes.
        let clump = match &d.clump {
            Some(cn) => {
                if kind != InsertType::Random {
                    return Err(cx.err(
                        kp("clump"),
                        Some(cn.span()),
                        "clumps are placed by type = \"random\" only",
                    ));
                }
                if let Some(sp) = span_of(&d.radius).or(span_of(&d.sizes)) {
                    return Err(cx.err(
                        kp("clump"),
                        Some(sp),
                        "a clump insert takes its sizes from the [[clump]]: no radius or sizes",
                    ));
                }
                match clumps.iter().position(|c| c.name == *cn.get_ref()) {
                    Some(t) => Some((t as u32, clumps[t].template.members.len() as u32)),
                    None => {
                        let names: Vec<&str> = clumps.iter().map(|c| c.name.as_str()).collect();
                        return Err(cx.err(
                            kp("clump"),
                            Some(cn.span()),
                            format!(
                                "unknown clump `{}` (defined by [[clump]]: {})",
                                cn.get_ref(),
                                if names.is_empty() {
                                    "none".to_string()
                                } else {
                                    names.join(", ")
                                }
                            ),
                        ));
                    }
                }
            }
            // The world's template index: the shapes' templates follow the clumps'.
            None => sq_radius.map(|(t, _)| (t + clumps.len() as u32, 1)),
        };
        // Sizes.
        let sizes = match (&d.radius, &d.sizes) {
            _ if sq_radius.is_some() => SizeDistribution::mono(sq_radius.unwrap().1),
            _ if clump.is_some() => {
                let t = &clumps[clump.unwrap().0 as usize].template;
                SizeDistribution::mono(t.members.iter().fold(0.0f64, |a, m| a.max(m.radius)))
            }
            (Some(r), None) => {
                if let Some(b) = &d.basis {
                    return Err(cx.err(kp("basis"), Some(b.span()), "only applies with `sizes`"));
                }
                SizeDistribution::mono(cx.positive(&kp("radius"), r)?)
            }
            (None, Some(list)) => {
                if list.get_ref().is_empty() {
                    return Err(cx.err(
                        kp("sizes"),
                        Some(list.span()),
                        "needs at least one {radius, fraction}",
                    ));
                }
                let mut v = Vec::new();
                for (j, s) in list.get_ref().iter().enumerate() {
                    let r = cx.positive(&kp(&format!("sizes[{j}].radius")), &s.radius)?;
                    let fr = cx.positive(&kp(&format!("sizes[{j}].fraction")), &s.fraction)?;
                    v.push((r, fr));
                }
                let basis = match d.basis.as_ref().map(|b| *b.get_ref()) {
                    None | Some(BasisName::Number) => FractionBasis::Number,
                    Some(BasisName::Mass) => FractionBasis::Mass,
                };
                SizeDistribution { sizes: v, basis }
            }
            (Some(_), Some(l)) => {
                return Err(cx.err(
                    kp("sizes"),
                    Some(l.span()),
                    "give either radius or sizes, not both",
                ))
            }
            (None, None) => {
                return Err(cx.err(
                    &key,
                    Some(ins.span()),
                    "needs `radius` (one size) or `sizes = [{ radius = .., fraction = .. }, ..]`",
                ))
            }
        };
        let rmax = sizes.sizes.iter().fold(0.0f64, |a, s| a.max(s.0));
        let ikind = match kind {
            InsertType::Lattice => {
                not_for("max_attempts", span_of(&d.max_attempts))?;
                let sp = match &d.spacing {
                    Some(s) => cx.num(
                        &kp("spacing"),
                        s,
                        |x| x >= 2.0 * rmax,
                        &format!(">= the largest diameter {}", 2.0 * rmax),
                    )?,
                    None => {
                        return Err(cx.err(
                            kp("spacing"),
                            Some(ins.span()),
                            "is required for type = \"lattice\" (m)",
                        ))
                    }
                };
                let jitter =
                    cx.opt_range(&kp("jitter"), &d.jitter, 0.0, |x| x >= 0.0, ">= 0 (m)")?;
                if 2.0 * jitter > sp - 2.0 * rmax + 1e-12 {
                    warnings.push(format!(
                        "{key}.jitter = {jitter} is more than half the gap between lattice neighbours \
                         ({}): particles may start overlapping",
                        0.5 * (sp - 2.0 * rmax)
                    ));
                }
                let max_count = match &d.count {
                    Some(c) => Some(cx.nonzero_u32(&kp("count"), c)?),
                    None => None,
                };
                InsertKind::Lattice {
                    spacing: sp,
                    jitter,
                    max_count,
                }
            }
            InsertType::Random => {
                not_for("spacing", span_of(&d.spacing))?;
                not_for("jitter", span_of(&d.jitter))?;
                let count = match &d.count {
                    Some(c) => cx.nonzero_u32(&kp("count"), c)?,
                    None => {
                        return Err(cx.err(
                            kp("count"),
                            Some(ins.span()),
                            "is required for type = \"random\"",
                        ))
                    }
                };
                let max_attempts = match &d.max_attempts {
                    Some(m) => cx.nonzero_u32(&kp("max_attempts"), m)?,
                    None => 1000,
                };
                InsertKind::Random {
                    count,
                    max_attempts,
                }
            }
        };
        let material = mat_index(&kp("material"), &d.material)?;
        if materials[material as usize].1.rigid {
            return Err(cx.err(
                kp("material"),
                Some(d.material.span()),
                format!(
                    "material `{}` is rigid: particles need a deformable material",
                    d.material.get_ref()
                ),
            ));
        }
        let velocity = cx.opt_vec3(&kp("velocity"), &d.velocity, V3::ZERO)?;
        let jit = cx.opt_vec3(&kp("velocity_jitter"), &d.velocity_jitter, V3::ZERO)?;
        if jit.x < 0.0 || jit.y < 0.0 || jit.z < 0.0 {
            return Err(cx.err(
                kp("velocity_jitter"),
                span_of(&d.velocity_jitter),
                "components must be >= 0 (m/s)",
            ));
        }
        let iseed = match &d.seed {
            Some(s) => *s.get_ref(),
            None => seed.wrapping_add(k as u64),
        };
        let (line, _, _) = cx.line_col(ins.span().start);
        inserts.push(InsertSpec {
            key,
            line: Some(line),
            kind: ikind,
            region,
            sizes,
            material,
            velocity: InitialVelocity {
                velocity,
                jitter: jit,
            },
            seed: iseed,
            clump,
        });
    }

    // [neighbor]
    let insert_rmax = inserts
        .iter()
        .flat_map(|i| i.sizes.sizes.iter().map(|s| s.0))
        .fold(0.0f64, f64::max);
    let nb = f.neighbor.as_ref().map(|n| n.get_ref());
    let max_radius = match nb.and_then(|n| n.max_radius.as_ref()) {
        Some(m) => cx.num(
            "neighbor.max_radius",
            m,
            |x| x > 0.0 && x >= insert_rmax,
            &format!("> 0 and >= the largest insert radius {insert_rmax}"),
        )?,
        None if insert_rmax > 0.0 => insert_rmax,
        None => {
            return Err(cx.err(
                "neighbor.max_radius",
                span_of(&f.neighbor).or(Some(f.domain.span())),
                "is required when the scene has no [[insert]] (largest particle radius, m)",
            ))
        }
    };
    let skin = match nb.and_then(|n| n.skin.as_ref()) {
        Some(s) => cx.positive("neighbor.skin", s)?,
        None => 0.5 * max_radius,
    };
    for m in &mut meshes {
        if m.bin.is_nan() {
            // One neighbour cell: a particle's reach (r + skin) spans at most two bins per axis.
            m.bin = 2.0 * max_radius + skin;
        }
    }

    // [capacity]
    let n_est = Scene::max_particles_of(&inserts).max(1);
    let n_est = u32::try_from(n_est).unwrap_or(u32::MAX);
    let mut capacity = Capacity::for_particles(n_est);
    if inserts.iter().any(|i| i.clump.is_some()) {
        // Members of touching clumps list many pairs (each member sees several members of
        // each neighbour body): 24 per particle instead of 8.
        capacity.pairs = n_est.saturating_mul(24).max(64);
    }
    capacity.walls = capacity.walls.max(walls.len().max(meshes.len()) as u32);
    capacity.materials = capacity.materials.max(materials.len() as u32).min(256);
    if let Some(c) = &f.capacity {
        let c = c.get_ref();
        let set = |key: &str, v: &Option<S<u32>>, slot: &mut u32| -> Result<(), SceneError> {
            if let Some(v) = v {
                *slot = cx.nonzero_u32(key, v)?;
            }
            Ok(())
        };
        if let Some(p) = &c.particles {
            let n = cx.nonzero_u32("capacity.particles", p)?;
            let scaled = Capacity::for_particles(n);
            capacity.particles = n;
            capacity.pairs = if inserts.iter().any(|i| i.clump.is_some()) {
                n.saturating_mul(24).max(64)
            } else {
                scaled.pairs
            };
            capacity.wall_contacts = scaled.wall_contacts;
        }
        set("capacity.pairs", &c.pairs, &mut capacity.pairs)?;
        set(
            "capacity.wall_contacts",
            &c.wall_contacts,
            &mut capacity.wall_contacts,
        )?;
        set("capacity.walls", &c.walls, &mut capacity.walls)?;
        set("capacity.materials", &c.materials, &mut capacity.materials)?;
        set("capacity.cells", &c.cells, &mut capacity.cells)?;
        set(
            "capacity.removal_log",
            &c.removal_log,
            &mut capacity.removal_log,
        )?;
        if (capacity.walls as usize) < walls.len() {
            return Err(cx.err(
                "capacity.walls",
                span_of(&c.walls),
                format!("is below the {} walls of the scene", walls.len()),
            ));
        }
        if (capacity.materials as usize) < materials.len() || capacity.materials > 256 {
            return Err(cx.err(
                "capacity.materials",
                span_of(&c.materials),
                format!(
                    "must be between the {} materials of the scene and 256",
                    materials.len()
                ),
            ));
        }
    }

    // [output]
    let mut output = OutputSettings::default();
    if let Some(o) = &f.output {
        let o = o.get_ref();
        output.every = o.every.as_ref().map(|v| *v.get_ref());
        output.csv_every = o.csv_every.as_ref().map(|v| *v.get_ref());
        if let Some(v) = &o.vtk {
            output.vtk = *v.get_ref();
        }
        if let Some(v) = &o.vtk_walls {
            output.vtk_walls = *v.get_ref();
        }
        if let Some(v) = &o.vtk_format {
            output.vtk_format = *v.get_ref();
        }
        if let Some(v) = &o.csv {
            output.csv = *v.get_ref();
        }
        if let Some(v) = &o.summary {
            output.summary = *v.get_ref();
        }
        if let Some(v) = &o.checkpoint {
            output.checkpoint = *v.get_ref();
        }
    }

    let config = WorldConfig {
        dt,
        gravity,
        domain_lo: lo,
        domain_hi: hi,
        on_exit,
        skin,
        max_radius,
        capacity,
        contact,
        default_pair,
        timestep,
    };
    // Let the core check what remains (grid size against cell capacity...), pointing at the
    // sections that set it; first that the capacities' memory can be reserved at all (an
    // allocation failure would abort the process).
    if let Err(m) = check_reservable(&config) {
        return Err(cx.err(
            "capacity",
            span_of(&f.capacity).or(Some(f.domain.span())),
            m,
        ));
    }
    if let Err(e) = World::new(config) {
        let key = match e {
            tsubu_core::Error::Capacity { .. } => "capacity",
            _ => "domain",
        };
        return Err(cx.err(
            key,
            span_of(&f.capacity).or(Some(f.domain.span())),
            e.to_string(),
        ));
    }
    // The particle capacity must hold what the inserts place.
    let need = Scene::max_particles_of(&inserts);
    if (capacity.particles as u64) < need {
        if let Some(c) = f
            .capacity
            .as_ref()
            .and_then(|c| c.get_ref().particles.as_ref())
        {
            // Lattice counts are upper bounds: only refuse when random fills alone overflow.
            let random: u64 = inserts
                .iter()
                .filter(|i| matches!(i.kind, InsertKind::Random { .. }))
                .map(InsertSpec::max_particles)
                .sum();
            if (capacity.particles as u64) < random {
                return Err(cx.err(
                    "capacity.particles",
                    Some(c.span()),
                    format!("is below the {random} particles that the random inserts place"),
                ));
            }
        }
    }

    // [fluid] (src/fluid_scene.rs).
    let fluid = match &f.fluid {
        Some(d) => Some(crate::fluid_scene::validate(
            cx.file,
            cx.src,
            d,
            &crate::fluid_scene::SceneContext {
                domain_lo: config.domain_lo,
                domain_hi: config.domain_hi,
                gravity: config.gravity,
                dt: config.dt,
                max_radius: insert_rmax,
            },
        )?),
        None => None,
    };

    Ok(Scene {
        fluid,
        name,
        description,
        file: cx.file.to_string(),
        dir: None,
        config,
        steps,
        seed,
        materials,
        pairs,
        walls,
        meshes,
        inserts,
        clumps,
        superquadrics,
        sq_params,
        output,
        warnings,
    })
}

impl Scene {
    fn max_particles_of(inserts: &[InsertSpec]) -> u64 {
        inserts.iter().map(InsertSpec::max_particles).sum()
    }
}
