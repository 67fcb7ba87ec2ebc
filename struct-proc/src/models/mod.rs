//! The structure models of `struct-proc`, each a [`protocol::participant::Participant`] of the
//! structure role:
//!
//! - `membrane` ([`MembraneModel`]): the FEM membrane with the wrinkle/slack model;
//! - `rigid` ([`RigidModel`]): the mesh never moves; the coupler's forces are reported back as
//!   the reaction (`Diagnostics::external_force`);
//! - `mass-spring` ([`MassSpringModel`]): a cloth-style spring network on the mesh edges.

mod film_model;
mod options;
mod rigid;

pub use film_model::{FilmModel, MassSpringModel, MembraneModel};
pub use options::{validate_setup, ModelOptions};
pub use rigid::RigidModel;

use protocol::participant::Participant;
use protocol::setup::StructureSetup;

/// Names accepted by [`by_name`].
pub const MODEL_NAMES: [&str; 3] = ["membrane", "rigid", "mass-spring"];

/// The model called `name` (`"membrane"`, `"rigid"` or `"mass-spring"`).
pub fn by_name(name: &str) -> Result<Box<dyn Participant<Setup = StructureSetup>>, String> {
    match name {
        "membrane" => Ok(Box::new(MembraneModel::membrane())),
        "rigid" => Ok(Box::new(RigidModel::default())),
        "mass-spring" => Ok(Box::new(MassSpringModel::mass_spring())),
        _ => Err(format!(
            "unknown structure model {name:?}; allowed: {}",
            MODEL_NAMES.join(", ")
        )),
    }
}
