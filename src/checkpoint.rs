//! Checkpoints: save and restore a whole [`World`].
//!
//! The format is two lines of JSON:
//!
//! 1. a header object: `{"format":"tsubu-checkpoint","format_version":1,"tsubu_version":"0.1.0",
//!    "step":..,"time":..,"particles":..,"body_bytes":..,"body_fnv1a":"<16 hex>",
//!    "state_hash":"<16 hex>"}`;
//! 2. the world, as serialised by `tsubu_core` (`serde` feature), exactly `body_bytes` bytes;
//! 3. only for a run with a `[fluid]`: the fluid's state ([`FluidRunState`]: the coupler's
//!    solver, void-fraction and exchange state, counters and output totals) as JSON, exactly
//!    `fluid_bytes` bytes with checksum `fluid_fnv1a` (both header fields are absent without a
//!    fluid, so dry checkpoints are unchanged).
//!
//! Reading checks, in order: the header (format, format version, tsubu version — a checkpoint is
//! only read by the version that wrote it), the body's length (truncation) and checksum
//! (corruption), the JSON, [`World::after_restore`] (consistency), and finally that the restored
//! world's state hash equals the one recorded. Every failure is a [`CheckpointError`], never a
//! panic. A restored world continues bit for bit as the original would have.

use crate::fluid_scene::FluidRunState;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use tsubu_core::hash::Fnv1a;
use tsubu_core::World;

/// The `format` field of the header.
pub const FORMAT: &str = "tsubu-checkpoint";
/// Version of the container layout (the header and body arrangement).
pub const FORMAT_VERSION: u32 = 1;

/// Why a checkpoint could not be written or read.
#[derive(Debug)]
pub enum CheckpointError {
    Io {
        path: String,
        source: std::io::Error,
    },
    /// Any other error of a checkpoint read from a file ([`load`]), with the file's path.
    InFile {
        path: String,
        error: Box<CheckpointError>,
    },
    /// Not a tsubu checkpoint (no or malformed header).
    NotACheckpoint(String),
    /// Written by another version of tsubu or of the format.
    Version {
        found_tsubu: String,
        found_format: u32,
    },
    /// The body is shorter (or longer) than the header says.
    Truncated { expected: u64, found: u64 },
    /// The body's checksum or the restored state hash does not match the header.
    Corrupted(String),
    /// The body is not a valid serialised world.
    Body(String),
    /// The world is internally inconsistent (reported by `World::after_restore`).
    Inconsistent(tsubu_core::Error),
    /// The world holds a value that JSON cannot (an infinity or NaN).
    Unrepresentable(String),
    /// The capacities recorded in the checkpoint need more memory than can be reserved.
    TooLarge(String),
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // What would be valid, for the errors of a damaged file.
        const WRITTEN: &str = "valid: the file exactly as `tsubu run --checkpoint` (or \
                               tsubu::checkpoint::save) wrote it";
        match self {
            CheckpointError::Io { path, source } => write!(f, "checkpoint `{path}`: {source}"),
            CheckpointError::InFile { path, error } => write!(f, "`{path}`: {error}"),
            CheckpointError::NotACheckpoint(m) => write!(
                f,
                "not a tsubu checkpoint: {m} (valid: a first line holding the JSON header \
                 {{\"format\":\"{FORMAT}\",...}} and a second line holding the world, as \
                 `tsubu run --checkpoint` writes them)"
            ),
            CheckpointError::Version {
                found_tsubu,
                found_format,
            } => write!(
                f,
                "checkpoint written by tsubu {found_tsubu} (format {found_format}); this is tsubu {} \
                 (format {FORMAT_VERSION}): line 1, fields tsubu_version and format_version: a \
                 checkpoint is only read by the version that wrote it (valid: tsubu_version = \
                 \"{}\" and format_version = {FORMAT_VERSION}; rerun the scene with this version \
                 to write a new checkpoint)",
                tsubu_core::VERSION,
                tsubu_core::VERSION
            ),
            CheckpointError::Truncated { expected, found } => write!(
                f,
                "checkpoint truncated: line 2 (the body) has {found} bytes but the header's \
                 body_bytes says {expected} ({WRITTEN}; this one was cut short or appended to)"
            ),
            CheckpointError::Corrupted(m) => write!(f, "checkpoint corrupted: {m} ({WRITTEN})"),
            CheckpointError::Body(m) => write!(
                f,
                "checkpoint body is not a valid world: {m} (valid: the JSON world that this \
                 version of tsubu writes)"
            ),
            CheckpointError::Inconsistent(e) => {
                write!(f, "checkpoint inconsistent: line 2 (the body): {e}")
            }
            CheckpointError::Unrepresentable(m) => {
                write!(f, "cannot checkpoint this world: {m}")
            }
            CheckpointError::TooLarge(m) => {
                write!(f, "checkpoint cannot be restored: line 2 (the body), config.capacity: {m}")
            }
        }
    }
}

impl std::error::Error for CheckpointError {}

#[derive(Serialize, Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    format_version: u32,
    tsubu_version: String,
    step: u64,
    time: f64,
    particles: u64,
    body_bytes: u64,
    body_fnv1a: String,
    state_hash: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fluid_bytes: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fluid_fnv1a: Option<String>,
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::new();
    h.bytes(bytes);
    h.finish()
}

/// JSON holds no infinities: refuse worlds that carry one where the public API can see it.
fn check_representable(world: &World) -> Result<(), CheckpointError> {
    for (i, m) in world.materials().materials().iter().enumerate() {
        for (what, v) in [
            ("youngs_modulus", m.youngs_modulus),
            ("poisson_ratio", m.poisson_ratio),
            ("density", m.density),
        ] {
            if !v.is_finite() {
                return Err(CheckpointError::Unrepresentable(format!(
                    "material {i} has {what} = {v} (JSON holds finite numbers only; for a rigid \
                     material use a finite modulus such as f64::MAX, it is ignored)"
                )));
            }
        }
    }
    for (i, w) in world.walls().iter().enumerate() {
        let m = w.motion;
        if !(m.start.is_finite() && m.end.is_finite()) {
            return Err(CheckpointError::Unrepresentable(format!(
                "wall {i} has a motion window [{}, {}] (JSON holds finite numbers only; use \
                 f64::MAX for \"never ends\")",
                m.start, m.end
            )));
        }
    }
    Ok(())
}

/// Serialise `world` to checkpoint text.
pub fn to_string(world: &World) -> Result<String, CheckpointError> {
    to_string_with(world, None)
}

/// Serialise `world` and, for a coupled run, its fluid state to checkpoint text.
pub fn to_string_with(
    world: &World,
    fluid: Option<&FluidRunState>,
) -> Result<String, CheckpointError> {
    check_representable(world)?;
    let body = serde_json::to_string(world)
        .map_err(|e| CheckpointError::Unrepresentable(e.to_string()))?;
    let fluid = match fluid {
        Some(f) => Some(
            serde_json::to_string(f)
                .map_err(|e| CheckpointError::Unrepresentable(format!("the fluid state: {e}")))?,
        ),
        None => None,
    };
    let header = Header {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        tsubu_version: tsubu_core::VERSION.into(),
        step: world.step_count(),
        time: world.time(),
        particles: world.len() as u64,
        body_bytes: body.len() as u64,
        body_fnv1a: format!("{:016x}", fnv(body.as_bytes())),
        state_hash: format!("{:016x}", world.state_hash()),
        fluid_bytes: fluid.as_ref().map(|f| f.len() as u64),
        fluid_fnv1a: fluid
            .as_ref()
            .map(|f| format!("{:016x}", fnv(f.as_bytes()))),
    };
    let mut s = serde_json::to_string(&header)
        .map_err(|e| CheckpointError::Unrepresentable(e.to_string()))?;
    s.push('\n');
    s.push_str(&body);
    s.push('\n');
    if let Some(f) = fluid {
        s.push_str(&f);
        s.push('\n');
    }
    Ok(s)
}

/// Restore a world from checkpoint text (see the module docs for the checks).
pub fn from_str(text: &str) -> Result<World, CheckpointError> {
    from_bytes(text.as_bytes())
}

/// Restore a world from checkpoint bytes (need not be valid UTF-8: that is reported, not
/// panicked on). A fluid state in the checkpoint is checked and dropped; use
/// [`from_bytes_with`] to get it.
pub fn from_bytes(bytes: &[u8]) -> Result<World, CheckpointError> {
    from_bytes_with(bytes).map(|(w, _)| w)
}

/// Restore a world and, where the checkpoint holds one (a run with a `[fluid]`), its fluid state.
pub fn from_bytes_with(bytes: &[u8]) -> Result<(World, Option<FluidRunState>), CheckpointError> {
    let nl = bytes.iter().position(|&b| b == b'\n').ok_or_else(|| {
        if bytes.is_empty() {
            CheckpointError::NotACheckpoint("the file is empty".into())
        } else {
            CheckpointError::NotACheckpoint(
                "line 1: no end of line (the header line is missing or incomplete)".into(),
            )
        }
    })?;
    let head = std::str::from_utf8(&bytes[..nl]).map_err(|_| {
        CheckpointError::NotACheckpoint("line 1: the header is not UTF-8 text".into())
    })?;
    // Look at the format fields first, so that another version's header (which may have other
    // fields) is reported as a version mismatch rather than a parse error.
    let loose: serde_json::Value = serde_json::from_str(head).map_err(|e| {
        CheckpointError::NotACheckpoint(format!("line 1: the header is not JSON ({e})"))
    })?;
    if loose.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
        return Err(CheckpointError::NotACheckpoint(format!(
            "line 1: the header has no field \"format\": \"{FORMAT}\""
        )));
    }
    let found_format = loose
        .get("format_version")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    let found_tsubu = loose
        .get("tsubu_version")
        .and_then(|v| v.as_str())
        .unwrap_or("(unknown)")
        .to_string();
    if found_format != FORMAT_VERSION as u64 || found_tsubu != tsubu_core::VERSION {
        return Err(CheckpointError::Version {
            found_tsubu,
            found_format: found_format.min(u32::MAX as u64) as u32,
        });
    }
    let header: Header = serde_json::from_value(loose)
        .map_err(|e| CheckpointError::NotACheckpoint(format!("line 1: malformed header ({e})")))?;
    let mut rest = &bytes[nl + 1..];
    if rest.last() == Some(&b'\n') {
        rest = &rest[..rest.len() - 1];
    }
    // With a fluid: body, end of line, fluid state (line 3).
    let (body, fluid) = match (header.fluid_bytes, &header.fluid_fnv1a) {
        (None, None) => (rest, None),
        (Some(fb), Some(sum)) => {
            let expected = header.body_bytes.saturating_add(1).saturating_add(fb);
            if rest.len() as u64 != expected {
                return Err(CheckpointError::Truncated {
                    expected,
                    found: rest.len() as u64,
                });
            }
            let b = header.body_bytes as usize;
            if rest[b] != b'\n' {
                return Err(CheckpointError::Corrupted(format!(
                    "line 2 (the body) does not end after the header's body_bytes = {b} bytes"
                )));
            }
            (&rest[..b], Some((&rest[b + 1..], sum.clone())))
        }
        _ => {
            return Err(CheckpointError::NotACheckpoint(
                "line 1: the header has only one of fluid_bytes and fluid_fnv1a (a checkpoint \
                 of a run with a fluid has both, one without has neither)"
                    .into(),
            ))
        }
    };
    if fluid.is_none() && body.len() as u64 != header.body_bytes {
        return Err(CheckpointError::Truncated {
            expected: header.body_bytes,
            found: body.len() as u64,
        });
    }
    let sum = format!("{:016x}", fnv(body));
    if sum != header.body_fnv1a {
        return Err(CheckpointError::Corrupted(format!(
            "line 2 (the body): its checksum {sum} does not match the header's body_fnv1a {}",
            header.body_fnv1a
        )));
    }
    let mut world: World = serde_json::from_slice(body).map_err(|e| {
        // The body is line 2 of the file (and one line of JSON unless edited by hand).
        let text = e.to_string();
        let msg = match text.rfind(" at line ") {
            Some(i) => &text[..i],
            None => &text,
        };
        CheckpointError::Body(format!(
            "line {}, column {}: {msg}",
            e.line() + 1,
            e.column()
        ))
    })?;
    crate::scene::check_reservable(world.config()).map_err(CheckpointError::TooLarge)?;
    world
        .after_restore()
        .map_err(CheckpointError::Inconsistent)?;
    let h = format!("{:016x}", world.state_hash());
    if h != header.state_hash {
        return Err(CheckpointError::Corrupted(format!(
            "the restored world's state hash {h} does not match the header's state_hash {}",
            header.state_hash
        )));
    }
    if world.step_count() != header.step || world.len() as u64 != header.particles {
        return Err(CheckpointError::Corrupted(format!(
            "line 1: the header's step = {} and particles = {} differ from the body's step {} \
             and {} particles",
            header.step,
            header.particles,
            world.step_count(),
            world.len()
        )));
    }
    let fluid = match fluid {
        None => None,
        Some((text, want)) => {
            let sum = format!("{:016x}", fnv(text));
            if sum != want {
                return Err(CheckpointError::Corrupted(format!(
                    "line 3 (the fluid state): its checksum {sum} does not match the header's \
                     fluid_fnv1a {want}"
                )));
            }
            let f: FluidRunState = serde_json::from_slice(text).map_err(|e| {
                CheckpointError::Body(format!(
                    "line 3 (the fluid state), column {}: {e}",
                    e.column()
                ))
            })?;
            Some(f)
        }
    };
    Ok((world, fluid))
}

/// Write a checkpoint file (written to a temporary name first, then renamed, so an interrupted
/// write never leaves a half file under the final name).
pub fn save(world: &World, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
    save_with(world, None, path)
}

/// [`save`] with the fluid state of a coupled run.
pub fn save_with(
    world: &World,
    fluid: Option<&FluidRunState>,
    path: impl AsRef<Path>,
) -> Result<(), CheckpointError> {
    let path = path.as_ref();
    let text = to_string_with(world, fluid)?;
    let io = |e| CheckpointError::Io {
        path: path.display().to_string(),
        source: e,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)?;
    Ok(())
}

/// Read a checkpoint file.
pub fn load(path: impl AsRef<Path>) -> Result<World, CheckpointError> {
    load_with(path).map(|(w, _)| w)
}

/// Read a checkpoint file with its fluid state, if it holds one.
pub fn load_with(
    path: impl AsRef<Path>,
) -> Result<(World, Option<FluidRunState>), CheckpointError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    from_bytes_with(&bytes).map_err(|e| CheckpointError::InFile {
        path: path.display().to_string(),
        error: Box::new(e),
    })
}
