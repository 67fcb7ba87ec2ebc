//! Control messages, sent as bincode bytes (see [`crate::codec`]) on the control channels.

use crate::participant::{OutputFrame, ParticipantError, SetupReply};
use crate::Role;
use serde::{Deserialize, Serialize};

/// First message of a participant after it opened the services.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub role: Role,
    pub solver: String,
    pub protocol_version: u32,
    pub capabilities: Vec<String>,
    pub pid: u32,
}

/// Coupler → participant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Down {
    /// Answer to [`Up::Hello`]: accepted (run id) or refused (reason; the participant exits).
    Welcome {
        run_id: u64,
    },
    Refused {
        reason: String,
    },
    /// The participant's setup, bincode bytes of its `Participant::Setup`, and the box for
    /// its first report.
    Setup {
        payload: Vec<u8>,
        report_box: Option<crate::geometry::Aabb>,
    },
    /// Restore this checkpoint. Sent after a successful setup; the coupler discards the report of
    /// the fresh step-0 state, and the participant then reports the restored state.
    Restore {
        payload: Vec<u8>,
    },
    /// Send an output frame of the current state.
    OutputRequest,
    /// Send a checkpoint of the current state.
    CheckpointRequest,
    /// End of the run; exit cleanly.
    Shutdown,
}

/// Participant → coupler.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Up {
    Hello(Hello),
    SetupDone(SetupReply),
    Restored,
    Output(OutputFrame),
    Checkpoint {
        payload: Option<Vec<u8>>,
    },
    /// The participant gives up; it exits after sending this.
    Error(ParticipantError),
    /// Acknowledges shutdown.
    Bye,
}
