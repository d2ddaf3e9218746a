//! Unresolved CFD-DEM: a locally volume-averaged incompressible fluid on a uniform Cartesian
//! grid, coupled to the particles of a [`World`](crate::World) (seed paper eqs. 1–3).
//!
//! * [`grid`]: the grid geometry and the one cell-index convention every fluid module uses.
//! * [`solver`]: the volume-averaged incompressible Navier–Stokes solver ([`FluidSolver`]:
//!   staggered finite volume, projection, implicit `K_sl`), with its boundary conditions
//!   ([`bc`]) and the pressure equation's preconditioned CG ([`linear`]).
//! * [`voidfrac`]: void fraction per cell (centre, divided, kernel) and the particle-to-cell
//!   weights.
//! * [`interp`]: cell fields at a particle (cell value, trilinear, void-fraction weights).
//! * [`drag`]: drag laws (Schiller–Naumann, Di Felice, Gidaspow, Koch–Hill, Beetstra).
//! * [`exchange`]: fluid forces on particles and the implicit/explicit cell momentum source.
//! * [`couple`]: the coupler that owns a fluid ([`couple::CoupledFluid`]) and drives a world.
//!
//! Field layout (shared by every fluid module and the C ABI): a cell-centred scalar field is a
//! slice of `f64` of length [`Grid::cells`], cell `(i, j, k)` at index `i + nx·(j + ny·k)`
//! ([`Grid::index`]); a cell-centred vector field is a slice of [`V3`](crate::V3) in the same order.
pub mod bc;
pub mod couple;
pub mod drag;
pub mod exchange;
pub mod grid;
pub mod interp;
pub mod linear;
pub mod solver;
pub mod voidfrac;

pub use bc::{Bc, Boundaries};
pub use grid::Grid;
pub use linear::Preconditioner;
pub use solver::{
    Advection, FluidConfig, FluidInput, FluidSolver, PressureSolver, SolverState, StepStats,
};
