//! # tsubu-core
//!
//! The `no_std`, fixed-capacity, deterministic DEM engine of tsubu (粒).
//!
//! * [`World`] holds particles (structure of arrays), walls, materials and Verlet lists with
//!   contact history; [`World::step`] advances one velocity-Verlet step.
//! * Contact laws are slots ([`contact`]); walls are planes, rectangles, disks and cylinders with
//!   prescribed translation ([`wall`]).
//! * Every fallible call returns [`Result`]; capacities are fixed at creation and stepping never
//!   allocates.
//! * Same input ⇒ same bits, for any thread count ([`par`]); [`World::state_hash`] is the
//!   golden value of regression tests.
//!
//! Features: `libm` (math backend, default), `std`, `rayon` (parallel stepping), `serde`
//! (serialisable state for checkpoints). The core needs `alloc` for the buffers it reserves at
//! creation.
#![no_std]
// `unsafe` only in `simd`: the pair kernel's AVX2 / AVX-512 copies (`unsafe fn`s with
// `#[target_feature]`) and the one block that calls them after asking the processor.
#![deny(unsafe_code)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod contact;
pub mod error;
pub mod fluid;
pub mod hash;
mod hist;
pub mod insert;
pub mod material;
pub mod math;
pub mod mesh;
pub mod par;
pub mod rigid;
pub mod rng;
pub mod shape;
pub mod simd;
mod state;
pub mod timestep;
mod vec3;
pub mod wall;
mod world;
mod world_clump;
mod world_mesh;
mod world_sq;

pub use contact::{
    Cohesion, ContactModel, Damping, HookeStiffness, NormalModel, Rolling, Tangential,
};
pub use error::{CapacityKind, Error, Result};
pub use material::{Material, PairProps};
pub use vec3::V3;
pub use wall::{Wall, WallMotion, WallShape};
pub use world::{
    Capacity, Energy, ExitPolicy, ParticleSpec, Removed, Stats, TimestepCheck, World, WorldConfig,
};
pub use world_clump::{ClumpSpec, NO_BODY};
pub use world_mesh::{MeshWall, MESH_CANDIDATES, MESH_KEPT};
pub use world_sq::{SqSpec, NO_SHAPE};

/// Version of the crate (also the checkpoint format's version tag).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
