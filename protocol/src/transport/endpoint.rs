//! What both sides of a link share: sending and receiving control messages with sequence
//! numbers, and the blocking wait with deadline and liveness checks.

use super::channels::Ports;
use super::error::LinkError;
use super::TICK;
use crate::codec;
use crate::wire::ControlHeader;
use crate::Role;
use iceoryx2::prelude::ZeroCopySend;
use serde::{de::DeserializeOwned, Serialize};
use std::time::{Duration, Instant};

/// Result of a wait that did not fail inside iceoryx2.
pub(crate) enum Waited<T> {
    Ready(T),
    TimedOut,
    /// The `alive` callback reported the peer gone, with its reason.
    Dead(String),
}

/// One side of the link between the coupler and one participant.
pub(crate) struct Endpoint<OH: std::fmt::Debug + ZeroCopySend, IH: std::fmt::Debug + ZeroCopySend> {
    pub role: Role,
    /// Who is on the other side, for messages: "structure participant", "coupler".
    pub peer: String,
    pub run_id: u64,
    /// Whether incoming control messages must carry `run_id` (false until the handshake is done:
    /// the Hello is sent before the participant knows the run id).
    pub check_run_id: bool,
    pub ports: Ports<OH, IH>,
    seq_out: u64,
    seq_in: u64,
}

impl<OH: std::fmt::Debug + ZeroCopySend, IH: std::fmt::Debug + ZeroCopySend> Endpoint<OH, IH> {
    pub fn new(role: Role, peer: String, run_id: u64, ports: Ports<OH, IH>) -> Self {
        Endpoint {
            role,
            peer,
            run_id,
            check_run_id: false,
            ports,
            seq_out: 0,
            seq_in: 0,
        }
    }

    /// Wakes the peer after a sample was sent.
    pub fn wake(&self) {
        // A failed notification only costs the peer one TICK of latency; the sample is
        // already delivered.
        let _ = self.ports.notifier.notify();
    }

    /// Encodes and sends one control message. `what` names it in errors.
    pub fn send_control<T: Serialize>(
        &mut self,
        msg: &T,
        what: &str,
        step: Option<u64>,
    ) -> Result<(), LinkError> {
        let bytes = codec::encode(msg).map_err(|source| LinkError::Codec {
            role: self.role,
            source,
        })?;
        let send_err = |detail: String| LinkError::Send {
            role: self.role,
            what: format!("{what} to the {}", self.peer),
            step,
            detail,
        };
        let mut sample = self
            .ports
            .ctl_out
            .loan_slice_uninit(bytes.len())
            .map_err(|e| send_err(format!("cannot loan {} bytes: {e:?}", bytes.len())))?;
        *sample.user_header_mut() = ControlHeader {
            run_id: self.run_id,
            sequence: self.seq_out,
        };
        let sample = sample.write_from_slice(&bytes);
        let delivered = sample.send().map_err(|e| send_err(format!("{e:?}")))?;
        if delivered == 0 {
            return Err(send_err(format!(
                "the {} is not connected or does not consume its control messages",
                self.peer
            )));
        }
        self.seq_out += 1;
        self.wake();
        Ok(())
    }

    /// Takes one control message if there is one, checks run id and sequence, decodes it.
    pub fn try_control<T: DeserializeOwned>(
        &mut self,
        step: Option<u64>,
    ) -> Result<Option<(ControlHeader, T)>, LinkError> {
        let sample = match self.ports.ctl_in.receive() {
            Ok(Some(s)) => s,
            Ok(None) => return Ok(None),
            Err(e) => {
                return Err(LinkError::Receive {
                    role: self.role,
                    detail: format!("control message: {e:?}"),
                })
            }
        };
        let header = *sample.user_header();
        let protocol = |message: String| LinkError::Protocol {
            role: self.role,
            step,
            message,
        };
        if self.check_run_id && header.run_id != self.run_id {
            return Err(protocol(format!(
                "control message of run {} arrived, this is run {}",
                header.run_id, self.run_id
            )));
        }
        if header.sequence != self.seq_in {
            return Err(protocol(format!(
                "control message number {} arrived, expected number {} (messages were lost or \
                 repeated)",
                header.sequence, self.seq_in
            )));
        }
        self.seq_in += 1;
        let msg = codec::decode(sample.payload()).map_err(|source| LinkError::Codec {
            role: self.role,
            source,
        })?;
        Ok(Some((header, msg)))
    }

    /// Waits until `poll` yields a value, the timeout passes or `alive` reports the peer gone.
    /// Blocks on the event listener between polls, at most [`TICK`] at a time. `alive` is
    /// asked whenever a wait ends without a notification and at least once per [`TICK`], not
    /// on every wake-up: a lock-step exchange then costs no liveness syscalls.
    pub fn wait<T>(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
        mut poll: impl FnMut(&mut Self) -> Result<Option<T>, LinkError>,
    ) -> Result<Waited<T>, LinkError> {
        let start = Instant::now();
        let mut last_alive = start;
        let mut check_alive = false;
        loop {
            if let Some(v) = poll(self)? {
                return Ok(Waited::Ready(v));
            }
            let now = Instant::now();
            if check_alive || now.duration_since(last_alive) >= TICK {
                if let Err(reason) = alive() {
                    return Ok(Waited::Dead(reason));
                }
                last_alive = now;
            }
            let elapsed = now.duration_since(start);
            if elapsed >= timeout {
                return Ok(Waited::TimedOut);
            }
            let slice = (timeout - elapsed).min(TICK);
            // A signal caught by a handler of the process (the coupler's Ctrl-C flag) ends the
            // wait early: like a wait without notification, the loop asks `alive` (which may
            // report the interruption) and goes on; nothing is lost.
            let notifications = match self.ports.listener.timed_wait(|_| {}, slice) {
                Ok(n) => n,
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => 0,
                Err(e) => {
                    return Err(LinkError::Receive {
                        role: self.role,
                        detail: format!("waiting for the {}: {e:?}", self.peer),
                    })
                }
            };
            check_alive = notifications == 0;
        }
    }
}
