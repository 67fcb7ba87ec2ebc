//! Errors of the transport, one variant per way an exchange can fail. The messages are meant
//! for the user of a run: they name the participant role, the step and what was expected.

use crate::participant::ParticipantError;
use crate::Role;
use std::time::Duration;

/// Failure of a [`super::CouplerLink`] or [`super::ParticipantLink`] operation. Its message
/// names the step where one is known; [`LinkError::without_step`] is the same message without
/// it, for a caller that names the step itself.
#[derive(Debug)]
#[non_exhaustive]
pub enum LinkError {
    /// A node, service or port could not be created or opened.
    Create {
        role: Role,
        what: String,
        detail: String,
    },
    /// The peer did not answer in time (hung, or far too slow).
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
    PeerDied {
        role: Role,
        peer: String,
        step: Option<u64>,
        detail: String,
    },
    /// The peer speaks another protocol version.
    Version {
        role: Role,
        solver: String,
        theirs: u32,
        ours: u32,
    },
    /// The peer sent something that violates the protocol (wrong step, run id, lengths, order).
    Protocol {
        role: Role,
        step: Option<u64>,
        message: String,
    },
    /// The participant gave up and said why.
    Participant { role: Role, error: ParticipantError },
    /// The coupler refused this participant.
    Refused { role: Role, reason: String },
    /// A control message could not be encoded or decoded.
    Codec {
        role: Role,
        source: crate::codec::CodecError,
    },
    /// Sending failed (loan, shared memory exhausted, receiver not connected or not consuming).
    Send {
        role: Role,
        /// What to whom: "step input to the fluid participant", "state to the coupler".
        what: String,
        step: Option<u64>,
        detail: String,
    },
    /// Receiving or waiting failed inside iceoryx2.
    Receive { role: Role, detail: String },
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        Rendered {
            error: self,
            step: true,
        }
        .fmt(f)
    }
}

impl std::error::Error for LinkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LinkError::Codec { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// [`LinkError`]'s message, with or without the step.
struct Rendered<'a> {
    error: &'a LinkError,
    step: bool,
}

impl std::fmt::Display for Rendered<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = |step: &Option<u64>| match (self.step, step) {
            (true, Some(s)) => format!(" at step {s}"),
            _ => String::new(),
        };
        match self.error {
            LinkError::Create { role, what, detail } => {
                write!(f, "cannot set up the {role} channel '{what}': {detail}")
            }
            LinkError::Timeout {
                peer,
                what,
                step,
                timeout,
                ..
            } => write!(
                f,
                "{peer} stopped answering{} (no {what} within {} s)",
                at(step),
                seconds(*timeout)
            ),
            LinkError::PeerDied {
                peer, step, detail, ..
            } => write!(f, "{peer} died{}: {detail}", at(step)),
            LinkError::Version {
                role,
                solver,
                theirs,
                ours,
            } => write!(
                f,
                "{role} participant '{solver}' speaks protocol version {theirs}, this coupler speaks version {ours}"
            ),
            LinkError::Protocol {
                role,
                step,
                message,
            } => write!(f, "protocol violation on the {role} link{}: {message}", at(step)),
            LinkError::Participant { role, error } => {
                if self.step {
                    write!(f, "{role} participant failed: {error}")
                } else {
                    write!(f, "{role} participant failed: {}", error.without_step())
                }
            }
            LinkError::Refused { role, reason } => {
                write!(f, "the coupler refused the {role} participant: {reason}")
            }
            LinkError::Codec { role, source } => write!(f, "{role} control message: {source}"),
            LinkError::Send {
                what, step, detail, ..
            } => write!(f, "cannot send the {what}{}: {detail}", at(step)),
            LinkError::Receive { role, detail } => {
                write!(f, "cannot receive from the {role} side: {detail}")
            }
        }
    }
}

fn seconds(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s >= 10.0 || s == s.round() {
        format!("{s:.0}")
    } else {
        format!("{s:.2}")
    }
}

impl LinkError {
    /// The message without the step (for the coupler, whose message names the step whose
    /// exchange failed, once).
    pub fn without_step(&self) -> String {
        Rendered {
            error: self,
            step: false,
        }
        .to_string()
    }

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
