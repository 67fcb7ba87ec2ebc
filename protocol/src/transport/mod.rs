//! The iceoryx2 transport between the coupler and its participants.
//!
//! Per participant role there are six services below the run prefix (see
//! [`crate::naming::Channel`]): control messages both ways (codec bytes in `[u8]` slices with a
//! [`crate::wire::ControlHeader`]), the per-step input down and the state up (`[[f64; 3]]`
//! slices with [`crate::wire::StepHeader`] / [`crate::wire::StateHeader`]), and one event
//! service per direction that wakes the receiver. The coupler creates every service
//! ([`CouplerLink::create`]); a participant only opens them.
//!
//! Waiting never spins: a receiver blocks on its event listener with a timeout of at most
//! [`TICK`], checks for data, and in between asks its `alive` callback whether the peer still
//! exists, so a dead peer is noticed within a fraction of a second and a hung one at the
//! deadline.

mod channels;
mod cleanup;
mod coupler_link;
mod endpoint;
mod error;
mod node;
mod participant_link;
mod slices;

pub use cleanup::{
    any_node_alive, cleanup_dead_nodes, cleanup_if_abandoned, cleanup_prefix, leftovers,
};
pub use coupler_link::{coupler_node_name, CouplerLink};
pub use error::LinkError;
pub use node::{create_node, iceoryx_prefix, run_config};
pub use participant_link::{CouplerWatch, Incoming, ParticipantLink};

/// The iceoryx2 service variant used everywhere (inter-process, ports not `Send`).
pub type Ipc = iceoryx2::service::ipc::Service;

/// Longest a wait blocks before the liveness of the peer is checked again.
pub const TICK: std::time::Duration = std::time::Duration::from_millis(25);
