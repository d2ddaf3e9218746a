//! The error of the std runner: every variant says what failed and where.

use crate::checkpoint::CheckpointError;
use crate::scene::SceneError;
use std::fmt;
use std::path::PathBuf;

/// Anything that can stop a run.
#[derive(Debug)]
pub enum Error {
    /// The scene file could not be read, parsed, validated or built.
    Scene(Box<SceneError>),
    /// A file could not be read or written.
    Io {
        /// What was being done, e.g. `"writing the VTK snapshot"`.
        what: String,
        path: PathBuf,
        source: std::io::Error,
    },
    /// A step failed (the world is left at the point of failure).
    Step {
        scene: String,
        /// The step that failed (1-based: the world was at `step - 1`).
        step: u64,
        /// Simulated time at the start of the failed step (s).
        time: f64,
        source: Box<tsubu_core::Error>,
    },
    /// A checkpoint could not be written or read.
    Checkpoint(CheckpointError),
    /// Anything else: a checkpoint that does not fit the scene it resumes, a time step that
    /// `tsubu check` finds would be refused, a thread pool that cannot start.
    Other(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Scene(e) => write!(f, "{e}"),
            Error::Io { what, path, source } => {
                write!(f, "{what} `{}`: {source}", path.display())
            }
            Error::Step {
                scene,
                step,
                time,
                source,
            } => write!(
                f,
                "scene `{scene}`: step {step} (t = {time:e} s) failed: {source}"
            ),
            Error::Checkpoint(e) => write!(f, "{e}"),
            Error::Other(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Step { source, .. } => Some(source.as_ref()),
            Error::Scene(e) => Some(e.as_ref()),
            Error::Checkpoint(e) => Some(e),
            Error::Other(_) => None,
        }
    }
}

impl From<SceneError> for Error {
    fn from(e: SceneError) -> Self {
        Error::Scene(Box::new(e))
    }
}

impl From<CheckpointError> for Error {
    fn from(e: CheckpointError) -> Self {
        Error::Checkpoint(e)
    }
}

/// Shorthand for an [`Error::Io`].
pub(crate) fn io(
    what: impl Into<String>,
    path: impl Into<PathBuf>,
    source: std::io::Error,
) -> Error {
    Error::Io {
        what: what.into(),
        path: path.into(),
        source,
    }
}
