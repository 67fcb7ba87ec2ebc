//! `fluid`: the compressible SPH gas solver of the co-simulation (docs/physics.md, "Gas", "Tank walls").
//!
//! Pipeline of one evaluation, by module: [`grid`] (cell lists) → [`walls`] (Shepard
//! extrapolation on the fixed wall particles) → [`ghosts`] (periodic and membrane mirror
//! images) → [`evaluate`] (density and force passes with [`kernel`]) → [`solver`] (RK4 /
//! leapfrog, sub-cycling, stability guard) with [`wall_guard`] (no penetration of the walls). [`participant`] wraps it for the coupler;
//! [`geometry`] builds lattices and tank walls; [`exact`] and [`verification`] hold the exact
//! solutions and the cases of docs/verification.md; [`shock_tube`] runs any 1-D Riemann problem with the default
//! gas scheme of [`gas_scheme`].

pub mod diagnostics;
pub mod evaluate;
pub mod exact;
pub mod gas_scheme;
pub mod geometry;
pub mod ghosts;
pub mod grid;
pub mod kernel;
pub mod participant;
pub mod physics;
pub mod setup;
pub mod shock_tube;
pub mod solver;
pub mod state;
pub mod validate;
pub mod verification;
pub mod wall_guard;
pub mod walls;

pub use participant::FluidParticipant;
