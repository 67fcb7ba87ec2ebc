//! Errors of the transport, one variant per way an exchange can fail. The messages are meant
//! for the user of a run: they name the participant role, the step and what was expected.

use crate::participant::ParticipantError;
use crate::Role;
use std::time::Duration;

/// Failure of a [`super::CouplerLink`] or [`super::ParticipantLink`] operation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// A node, service or port could not be created or opened.
    #[error("cannot set up the {role} channel '{what}': {detail}")]
    Create {
        role: Role,
        what: String,
        detail: String,
    },
    /// The peer did not answer in time (hung, or far too slow).
    #[error("{peer} stopped answering{} (no {what} within {} s)", step_suffix(*step), seconds(*timeout))]
    Timeout {
        role: Role,
        /// Who did not answer: "structure participant", "coupler".
        peer: String,
        /// What was awaited: "state", "control message", "Hello".
        what: String,
        step: Option<u64>,
        timeout: Duration,
    },
    /// The peer process is gone (exited, crashed, killed).
    #[error("{peer} died{}: {detail}", step_suffix(*step))]
    PeerDied {
        role: Role,
        peer: String,
        step: Option<u64>,
        detail: String,
    },
    /// The peer speaks another protocol version.
    #[error("{role} participant '{solver}' speaks protocol version {theirs}, this coupler speaks version {ours}")]
    Version {
        role: Role,
        solver: String,
        theirs: u32,
        ours: u32,
    },
    /// The peer sent something that violates the protocol (wrong step, run id, lengths, order).
    #[error("protocol violation on the {role} link{}: {message}", step_suffix(*step))]
    Protocol {
        role: Role,
        step: Option<u64>,
        message: String,
    },
    /// The participant gave up and said why.
    #[error("{role} participant failed: {error}")]
    Participant { role: Role, error: ParticipantError },
    /// The coupler refused this participant.
    #[error("the coupler refused the {role} participant: {reason}")]
    Refused { role: Role, reason: String },
    /// A control message could not be encoded or decoded.
    #[error("{role} control message: {source}")]
    Codec {
        role: Role,
        #[source]
        source: crate::codec::CodecError,
    },
    /// Sending failed (loan, shared memory exhausted, receiver not connected or not consuming).
    #[error("cannot send the {what}{}: {detail}", step_suffix(*step))]
    Send {
        role: Role,
        /// What to whom: "step input to the fluid participant", "state to the coupler".
        what: String,
        step: Option<u64>,
        detail: String,
    },
    /// Receiving or waiting failed inside iceoryx2.
    #[error("cannot receive from the {role} side: {detail}")]
    Receive { role: Role, detail: String },
}

fn seconds(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s >= 10.0 || s == s.round() {
        format!("{s:.0}")
    } else {
        format!("{s:.2}")
    }
}

fn step_suffix(step: Option<u64>) -> String {
    match step {
        Some(s) => format!(" at step {s}"),
        None => String::new(),
    }
}

impl LinkError {
    /// The role of the participant the failing link belongs to.
    pub fn role(&self) -> Role {
        match self {
            LinkError::Create { role, .. }
            | LinkError::Timeout { role, .. }
            | LinkError::PeerDied { role, .. }
            | LinkError::Version { role, .. }
            | LinkError::Protocol { role, .. }
            | LinkError::Participant { role, .. }
            | LinkError::Refused { role, .. }
            | LinkError::Codec { role, .. }
            | LinkError::Send { role, .. }
            | LinkError::Receive { role, .. } => *role,
        }
    }

    /// The step at which the failure happened, when known.
    pub fn step(&self) -> Option<u64> {
        match self {
            LinkError::Timeout { step, .. }
            | LinkError::PeerDied { step, .. }
            | LinkError::Protocol { step, .. }
            | LinkError::Send { step, .. } => *step,
            LinkError::Participant {
                error:
                    ParticipantError::Unstable { step, .. } | ParticipantError::Input { step, .. },
                ..
            } => Some(*step),
            _ => None,
        }
    }
}
