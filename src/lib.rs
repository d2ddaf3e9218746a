//! # tsubu
//!
//! The `std` side of tsubu (粒): scene files, output, checkpoints and the run driver used by the
//! `tsubu` command line tool. The engine itself is [`tsubu_core`].
//!
//! * [`scene`]: TOML scene files → a validated [`scene::Scene`] → a [`tsubu_core::World`]
//!   (reference: `docs/SCENES.md`).
//! * [`output`]: VTK legacy files (particles and walls), the CSV time series, the JSON summary.
//! * [`checkpoint`]: save and restore a whole world (JSON with a versioned, checksummed header).
//! * [`run`]: the driver that steps a world and writes the output (progress bar included).
//!
//! ```no_run
//! let scene = tsubu::scene::Scene::load("scenes/small_box.toml").unwrap();
//! let mut world = scene.build().unwrap();
//! world.run(100).unwrap();
//! println!("{:016x}", world.state_hash());
//! ```

pub mod checkpoint;
pub mod error;
pub mod fluid_scene;
pub mod output;
pub mod repose;
pub mod run;
pub mod scene;
pub mod stl;

pub use error::Error;

/// The README's Rust example is compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
pub use tsubu_core;

/// The state hash as the 16-hex-digit string used in summaries and by `tsubu hash`.
pub fn hash_hex(h: u64) -> String {
    format!("{h:016x}")
}
