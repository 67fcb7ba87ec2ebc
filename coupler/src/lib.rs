//! The coupler: launches the participants, sequences the staggered exchange every step and owns
//! the contact search between fluid particles and the membrane mesh.

pub mod contact;
pub mod output;
