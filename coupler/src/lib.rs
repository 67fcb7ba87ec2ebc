//! The coupler: launches the participants, sequences the staggered exchange every step and owns
//! the contact search between fluid particles and the membrane mesh.
//!
//! - [`scene`]: the scene format (TOML), validation, shipped scenes;
//! - [`scene_reference`]: the generated key reference, `docs/scene-reference.md`;
//! - [`numerics`]: the numerical parameters a scene does not give, derived from its physics;
//! - [`build`]: from a scene to the participants' setups (tank lattice, walls, tube mesh);
//! - [`driver`]: the one [`driver::Endpoint`] interface, and the in-process implementation;
//! - [`remote`]: participants as processes over iceoryx2;
//! - [`run`]: the staggered exchange loop, audit, guards, checkpoints;
//! - [`setup_check`], [`capabilities`]: what the coupler refuses of a participant at setup;
//! - [`audit`]: the energy audit (damping and pressure-load work credited);
//! - [`run_folder`]: the run folder's `scene.toml` and `plan.txt`;
//! - [`contact`]: contact search and penalty forces (docs/physics.md, "Contact");
//! - [`output`], [`vtkout`], [`plots`], [`history`], [`summary`]: the run folder, with
//!   [`pressure`]: the mean gas pressure and the estimates for the current volume;
//! - [`verify`]: the verification cases of docs/verification.md;
//! - [`bench`], [`stress`]: run time against error, and the stable envelope;
//! - [`riemann`]: 1-D shock tubes through the gas solver, and the scan of its default scheme.

pub mod audit;
pub mod bench;
pub mod build;
pub mod capabilities;
pub mod contact;
pub mod driver;
pub mod history;
pub mod numerics;
pub mod output;
pub mod plots;
pub mod pressure;
pub mod progress;
pub mod remote;
pub mod riemann;
pub mod run;
pub mod run_folder;
pub mod scene;
pub mod scene_reference;
pub mod setup_check;
pub mod stress;
pub mod summary;
pub mod verify;
pub mod vtkout;
