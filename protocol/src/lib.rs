//! The exchange protocol of the FSI co-simulation.
//!
//! Everything the three processes (`coupler`, `fluid-proc`, `struct-proc`, or a user's own
//! structure solver) must agree on lives here, and only here, so that a type is never defined
//! twice (iceoryx2 matches payload types across processes by layout and name):
//!
//! - [`contract`]: the participant contract (what a solver must do, what the coupler checks and
//!   refuses), the same text as the user documentation `docs/structure-solver.md`;
//! - [`codec`]: the one place that knows bincode; setup and control messages are bincode bytes.
//! - [`naming`]: per-run unique service prefixes and the service names under them.
//! - [`wire`]: the `#[repr(C)]` zero-copy headers that travel with every per-step sample.
//! - [`messages`]: control messages (handshake, setup, shutdown, error, checkpoint).
//! - [`setup`]: the structure participant's part of the scene, public for external solvers.
//! - [`participant`]: the IPC-agnostic [`participant::Participant`] trait a solver implements;
//!   the coupler drives it in-process or through the transport, with identical results.
//! - [`transport`]: the iceoryx2 services of a run, the coupler's [`transport::CouplerLink`],
//!   a participant's [`transport::ParticipantLink`], cleanup of a run's shared memory.
//! - [`sdk`]: [`sdk::run_participant`], the whole participant side of the protocol for any
//!   [`participant::Participant`].
//! - [`verify`]: the result type of a verification case.
//! - [`geometry`]: small shared geometric types (boxes, meshes) used on both sides.

pub mod codec;
pub mod contract;
pub mod geometry;
pub mod messages;
pub mod naming;
pub mod participant;
pub mod sdk;
pub mod setup;
pub mod transport;
pub mod verify;
pub mod wire;

/// Version of the exchange protocol. Bumped on any change to a wire type, a control message
/// or the step sequence; participants and coupler refuse a peer with another version.
pub const PROTOCOL_VERSION: u32 = 4;

/// The two participant roles of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Role {
    /// The gas solver (`fluid-proc`).
    Fluid,
    /// The structure solver (`struct-proc` or a user's own).
    Structure,
}

impl Role {
    /// Short lowercase name used in service names and messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Fluid => "fluid",
            Role::Structure => "structure",
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
