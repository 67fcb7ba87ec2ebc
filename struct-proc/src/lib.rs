//! `membrane`: the nonlinear membrane finite-element library of the FSI co-simulation
//! (docs/physics.md, "Membrane"), and the structure models the `struct-proc` binary offers.
//!
//! Pipeline of one step, by module:
//! - [`mesh`]: the membrane geometry (generators, Gmsh/OBJ readers, orientation, volume);
//! - [`element`]: the total-Lagrangian constant-strain triangle (Green–Lagrange strain);
//! - [`material`] and [`wrinkle`]: St. Venant–Kirchhoff plane stress and the wrinkle/slack
//!   (tension-field) model;
//! - [`membrane_film`] / [`mass_spring`]: internal forces of a film behind [`film::FilmForces`];
//! - [`pressure`]: the uniform-pressure follower load (constant or control volume);
//! - [`self_contact`]: optional film self-contact (node–triangle penalty within a gap);
//! - [`dynamics`]: explicit central-difference integration with lumped mass, damping, fixed
//!   nodes and sub-cycling; [`relax`]: dynamic relaxation to static equilibrium;
//! - [`models`]: the participants (`membrane`, `rigid`, `mass-spring`) the coupler drives;
//! - [`verification`]: the membrane cases of docs/verification.md against their exact answers.
//!
//! No IO except the mesh readers; no IPC (that is `main.rs` and `protocol`).

pub mod dynamics;
pub mod element;
pub mod film;
pub mod mass_spring;
pub mod material;
pub mod membrane_film;
pub mod mesh;
pub mod models;
pub mod pressure;
pub mod relax;
pub mod self_contact;
pub mod vec3;
pub mod verification;
pub mod wrinkle;

pub use membrane_film::membrane_stable_dt;
pub use wrinkle::WrinkleState;
