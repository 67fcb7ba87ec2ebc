//! The coupler's end of the link to one participant.

use super::channels::{Ports, Services};
use super::endpoint::{Endpoint, Waited};
use super::error::LinkError;
use super::node::create_node;
use super::slices;
use super::Ipc;
use crate::messages::{Down, Hello, Up};
use crate::naming::RunPrefix;
use crate::participant::{StateReport, StepInput};
use crate::wire::{StateHeader, StepHeader};
use crate::{Role, PROTOCOL_VERSION};
use iceoryx2::node::Node;
use std::time::Duration;

/// Name of the coupler's node for `role`; participants watch it to notice a dead coupler.
pub fn coupler_node_name(role: Role) -> String {
    format!("fsi_coupler_{}", role.as_str())
}

/// The coupler's end of the link to the participant of one role. Creates every service of that
/// role; dropping it removes them (call [`super::cleanup_prefix`] at the end of the run as well,
/// for what a crashed peer left behind).
pub struct CouplerLink {
    end: Endpoint<StepHeader, StateHeader>,
    /// Kept alive for the ports (declared after `end`: dropped after it).
    _services: Services,
    _node: Node<Ipc>,
    /// Step of the last step input sent (for messages).
    step: Option<u64>,
    hello: Option<Hello>,
}

fn variant(up: &Up) -> &'static str {
    match up {
        Up::Hello(_) => "Hello",
        Up::SetupDone(_) => "SetupDone",
        Up::Restored => "Restored",
        Up::Output(_) => "Output",
        Up::Checkpoint { .. } => "Checkpoint",
        Up::Error(_) => "Error",
        Up::Bye => "Bye",
    }
}

fn down_variant(down: &Down) -> &'static str {
    match down {
        Down::Welcome { .. } => "Welcome",
        Down::Refused { .. } => "Refused",
        Down::Setup { .. } => "Setup",
        Down::Restore { .. } => "Restore",
        Down::OutputRequest => "OutputRequest",
        Down::CheckpointRequest => "CheckpointRequest",
        Down::Shutdown => "Shutdown",
    }
}

impl CouplerLink {
    /// Creates all services of `role` under `prefix` and the coupler's ports. `run_id` (not 0)
    /// travels in every sample and is checked on receipt.
    pub fn create(prefix: &RunPrefix, role: Role, run_id: u64) -> Result<CouplerLink, LinkError> {
        let name = coupler_node_name(role);
        let node = create_node(prefix, &name).map_err(|detail| LinkError::Create {
            role,
            what: format!("node {name}"),
            detail,
        })?;
        let services = Services::create(&node, prefix, role)?;
        let ports = Ports::coupler(&services).map_err(|detail| LinkError::Create {
            role,
            what: format!(
                "coupler ports of {}",
                prefix.service(role, crate::naming::Channel::ControlDown)
            ),
            detail,
        })?;
        let peer = format!("{role} participant");
        Ok(CouplerLink {
            end: Endpoint::new(role, peer, run_id.max(1), ports),
            _services: services,
            _node: node,
            step: None,
            hello: None,
        })
    }

    pub fn role(&self) -> Role {
        self.end.role
    }

    pub fn run_id(&self) -> u64 {
        self.end.run_id
    }

    /// The participant's Hello, once [`CouplerLink::wait_hello`] accepted it.
    pub fn hello(&self) -> Option<&Hello> {
        self.hello.as_ref()
    }

    fn timeout_error(&self, what: &str, step: Option<u64>, timeout: Duration) -> LinkError {
        LinkError::Timeout {
            role: self.end.role,
            peer: self.end.peer.clone(),
            what: what.to_string(),
            step,
            timeout,
        }
    }

    /// After the peer was found dead or silent: an `Up::Error` it sent before is the better
    /// explanation.
    fn explain(&mut self, fallback: LinkError) -> LinkError {
        let step = self.step;
        match self.end.try_control::<Up>(step) {
            Ok(Some((_, Up::Error(error)))) => LinkError::Participant {
                role: self.end.role,
                error,
            },
            _ => fallback,
        }
    }

    fn dead(&mut self, detail: String) -> LinkError {
        let e = LinkError::PeerDied {
            role: self.end.role,
            peer: self.end.peer.clone(),
            step: self.step,
            detail,
        };
        self.explain(e)
    }

    /// Waits for the participant's Hello and answers it: `Welcome` if role and protocol version
    /// match, otherwise `Refused` (and an error naming both versions).
    pub fn wait_hello(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<Hello, LinkError> {
        let role = self.end.role;
        let up = self.recv_inner(timeout, alive, "Hello")?;
        let hello = match up {
            Up::Hello(h) => h,
            other => {
                return Err(LinkError::Protocol {
                    role,
                    step: None,
                    message: format!("expected Hello as first message, got {}", variant(&other)),
                })
            }
        };
        if hello.protocol_version != PROTOCOL_VERSION {
            let reason = format!(
                "protocol version {} is not supported, this coupler speaks version {}",
                hello.protocol_version, PROTOCOL_VERSION
            );
            let _ = self.send(&Down::Refused { reason });
            return Err(LinkError::Version {
                role,
                solver: hello.solver,
                theirs: hello.protocol_version,
                ours: PROTOCOL_VERSION,
            });
        }
        if hello.role != role {
            let reason = format!(
                "this channel is for the {role} participant, but '{}' says it is the {} participant",
                hello.solver, hello.role
            );
            let _ = self.send(&Down::Refused {
                reason: reason.clone(),
            });
            return Err(LinkError::Protocol {
                role,
                step: None,
                message: reason,
            });
        }
        let run_id = self.end.run_id;
        self.send(&Down::Welcome { run_id })?;
        self.end.check_run_id = true;
        self.hello = Some(hello.clone());
        Ok(hello)
    }

    /// Sends a control message.
    pub fn send(&mut self, msg: &Down) -> Result<(), LinkError> {
        let step = self.step;
        self.end.send_control(msg, down_variant(msg), step)
    }

    fn recv_inner(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
        what: &str,
    ) -> Result<Up, LinkError> {
        let step = self.step;
        match self
            .end
            .wait(timeout, alive, |end| end.try_control::<Up>(step))?
        {
            Waited::Ready((_, Up::Error(error))) => Err(LinkError::Participant {
                role: self.end.role,
                error,
            }),
            Waited::Ready((_, up)) => Ok(up),
            Waited::TimedOut => Err(self.timeout_error(what, step, timeout)),
            Waited::Dead(detail) => Err(self.dead(detail)),
        }
    }

    /// Waits for the next control message. An `Up::Error` is returned as
    /// [`LinkError::Participant`].
    pub fn recv(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<Up, LinkError> {
        self.recv_inner(timeout, alive, "control message")
    }

    /// Sends the input of step `input.step`.
    pub fn send_step(&mut self, input: &StepInput) -> Result<(), LinkError> {
        let role = self.end.role;
        let run_id = self.end.run_id;
        let len = slices::step_len(input);
        let peer = &self.end.peer;
        let send_err = |detail: String| LinkError::Send {
            role,
            what: format!("step input to the {peer}"),
            step: Some(input.step),
            detail,
        };
        if !input.force_ids.is_empty() && input.force_ids.len() != input.forces.len() {
            return Err(send_err(format!(
                "{} forces but {} force ids",
                input.forces.len(),
                input.force_ids.len()
            )));
        }
        let ns = input.set_ids.len();
        if input.set_positions.len() != ns
            || input.set_velocities.len() != ns
            || input.set_heat.len() != ns
        {
            return Err(send_err(format!(
                "{ns} set ids but {} set positions, {} set velocities and {} set heats",
                input.set_positions.len(),
                input.set_velocities.len(),
                input.set_heat.len()
            )));
        }
        let mut sample = self
            .end
            .ports
            .data_out
            .loan_slice_uninit(len)
            .map_err(|e| send_err(format!("cannot loan {len} elements: {e:?}")))?;
        let mut header = StepHeader::default();
        slices::write_step(input, run_id, &mut header, sample.payload_mut());
        *sample.user_header_mut() = header;
        // SAFETY: write_step initialised all `len` elements.
        let sample = unsafe { sample.assume_init() };
        let delivered = sample.send().map_err(|e| send_err(format!("{e:?}")))?;
        if delivered == 0 {
            return Err(send_err(format!(
                "the {} is not connected or has not consumed its previous step",
                self.end.peer
            )));
        }
        self.step = Some(input.step);
        self.end.wake();
        Ok(())
    }

    /// Waits for the state of `expected_step` and copies it into `out` (buffers reused). An
    /// `Up::Error` arriving meanwhile is returned as [`LinkError::Participant`]; a wrong step
    /// index, run id or inconsistent lengths are [`LinkError::Protocol`] errors naming the role
    /// and the step.
    pub fn recv_state(
        &mut self,
        expected_step: u64,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
        out: &mut StateReport,
    ) -> Result<(), LinkError> {
        let role = self.end.role;
        let run_id = self.end.run_id;
        let waited = self.end.wait(timeout, alive, |end| {
            let protocol = |message: String| LinkError::Protocol {
                role,
                step: Some(expected_step),
                message,
            };
            match end.try_control::<Up>(Some(expected_step))? {
                Some((_, Up::Error(error))) => {
                    return Err(LinkError::Participant { role, error });
                }
                Some((_, other)) => {
                    return Err(protocol(format!(
                        "{} arrived while the state was expected",
                        variant(&other)
                    )));
                }
                None => {}
            }
            let sample = match end.ports.data_in.receive() {
                Ok(Some(s)) => s,
                Ok(None) => return Ok(None),
                Err(e) => {
                    return Err(LinkError::Receive {
                        role,
                        detail: format!("state: {e:?}"),
                    })
                }
            };
            let header = sample.user_header();
            if header.run_id != run_id {
                return Err(protocol(format!(
                    "state of run {} arrived, this is run {run_id}",
                    header.run_id
                )));
            }
            if header.step != expected_step {
                return Err(protocol(format!(
                    "state of step {} arrived, expected step {expected_step}",
                    header.step
                )));
            }
            slices::read_state(header, sample.payload(), out).map_err(protocol)?;
            Ok(Some(()))
        })?;
        match waited {
            Waited::Ready(()) => Ok(()),
            Waited::TimedOut => {
                let e = self.timeout_error("state", Some(expected_step), timeout);
                Err(self.explain(e))
            }
            Waited::Dead(detail) => {
                self.step = Some(expected_step);
                Err(self.dead(detail))
            }
        }
    }

    /// Sends the setup and waits for `SetupDone`. The participant reports its initial state
    /// (step 0) right after; take it with [`CouplerLink::recv_state`]`(0, …)`, or call
    /// [`CouplerLink::restore`], which discards it.
    pub fn setup(
        &mut self,
        payload: Vec<u8>,
        report_box: Option<crate::geometry::Aabb>,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<crate::participant::SetupReply, LinkError> {
        self.send(&Down::Setup {
            payload,
            report_box,
        })?;
        match self.recv_inner(timeout, alive, "setup reply")? {
            Up::SetupDone(reply) => Ok(reply),
            other => Err(self.unexpected("SetupDone", &other)),
        }
    }

    /// After [`CouplerLink::setup`]: discards the initial report, sends the checkpoint and
    /// waits for `Restored`. The participant then reports the restored state; take it with
    /// [`CouplerLink::recv_state`] at the checkpoint's step.
    pub fn restore(
        &mut self,
        payload: Vec<u8>,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<(), LinkError> {
        let mut discard = StateReport::default();
        self.recv_state(0, timeout, alive, &mut discard)?;
        self.send(&Down::Restore { payload })?;
        match self.recv_inner(timeout, alive, "answer to Restore")? {
            Up::Restored => Ok(()),
            other => Err(self.unexpected("Restored", &other)),
        }
    }

    /// Asks for an output frame of the current state and waits for it.
    pub fn output_frame(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<crate::participant::OutputFrame, LinkError> {
        self.send(&Down::OutputRequest)?;
        match self.recv_inner(timeout, alive, "output frame")? {
            Up::Output(frame) => Ok(frame),
            other => Err(self.unexpected("Output", &other)),
        }
    }

    /// Asks for a checkpoint of the current state and waits for it (None: not supported).
    pub fn checkpoint(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<Option<Vec<u8>>, LinkError> {
        self.send(&Down::CheckpointRequest)?;
        match self.recv_inner(timeout, alive, "checkpoint")? {
            Up::Checkpoint { payload } => Ok(payload),
            other => Err(self.unexpected("Checkpoint", &other)),
        }
    }

    /// Clean end: sends `Shutdown` and waits for `Bye`.
    pub fn shutdown(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<(), LinkError> {
        self.send(&Down::Shutdown)?;
        match self.recv_inner(timeout, alive, "Bye")? {
            Up::Bye => Ok(()),
            other => Err(self.unexpected("Bye", &other)),
        }
    }

    fn unexpected(&self, expected: &str, got: &Up) -> LinkError {
        LinkError::Protocol {
            role: self.end.role,
            step: self.step,
            message: format!("expected {expected}, got {}", variant(got)),
        }
    }
}
