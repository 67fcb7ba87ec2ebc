//! A participant's end of the link: opens the services the coupler created, and watches the
//! coupler's liveness.

use super::channels::{OpenFailure, Ports, Services};
use super::coupler_link::coupler_node_name;
use super::endpoint::{Endpoint, Waited};
use super::error::LinkError;
use super::node::{create_node, run_config};
use super::slices;
use super::Ipc;
use crate::messages::{Down, Hello, Up};
use crate::naming::RunPrefix;
use crate::participant::{StateReport, StepInput};
use crate::wire::{StateHeader, StepHeader};
use crate::Role;
use iceoryx2::node::{Node, NodeState, NodeView};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// What [`ParticipantLink::recv_next`] received.
#[derive(Debug, Clone, PartialEq)]
pub enum Incoming {
    /// A control message (never `Welcome`/`Refused`, which only answer the Hello).
    Control(Down),
    /// A step input, decoded into the caller's buffer.
    Step,
}

/// A participant's end of the link to the coupler.
pub struct ParticipantLink {
    end: Endpoint<StateHeader, StepHeader>,
    _services: Services,
    _node: Node<Ipc>,
    /// Step of the last state sent (for messages).
    step: Option<u64>,
}

impl ParticipantLink {
    /// Opens the services of `role`, retrying for up to `open_timeout` while the coupler has
    /// not created them yet; `alive` is asked between attempts.
    pub fn open(
        prefix: &RunPrefix,
        role: Role,
        open_timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<ParticipantLink, LinkError> {
        let name = format!("fsi_{}_participant", role.as_str());
        let node = create_node(prefix, &name).map_err(|detail| LinkError::Create {
            role,
            what: format!("node {name}"),
            detail,
        })?;
        let start = Instant::now();
        let services = loop {
            match Services::open(&node, prefix, role) {
                Ok(s) => break s,
                Err(OpenFailure::Fatal(detail)) => {
                    return Err(LinkError::Create {
                        role,
                        what: format!("services of run {prefix}"),
                        detail,
                    })
                }
                Err(OpenFailure::NotYet(detail)) => {
                    if let Err(reason) = alive() {
                        return Err(LinkError::PeerDied {
                            role,
                            peer: "coupler".into(),
                            step: None,
                            detail: reason,
                        });
                    }
                    if start.elapsed() >= open_timeout {
                        return Err(LinkError::Timeout {
                            role,
                            peer: "coupler".into(),
                            what: format!("services of run {prefix} ({detail})"),
                            step: None,
                            timeout: open_timeout,
                        });
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        };
        let ports = Ports::participant(&services).map_err(|detail| LinkError::Create {
            role,
            what: format!("participant ports of run {prefix}"),
            detail,
        })?;
        Ok(ParticipantLink {
            end: Endpoint::new(role, "coupler".into(), 0, ports),
            _services: services,
            _node: node,
            step: None,
        })
    }

    pub fn role(&self) -> Role {
        self.end.role
    }

    /// The run id the coupler assigned (0 before the Welcome).
    pub fn run_id(&self) -> u64 {
        self.end.run_id
    }

    fn timeout_error(&self, what: &str, timeout: Duration) -> LinkError {
        LinkError::Timeout {
            role: self.end.role,
            peer: self.end.peer.clone(),
            what: what.into(),
            step: self.step,
            timeout,
        }
    }

    fn dead(&self, detail: String) -> LinkError {
        LinkError::PeerDied {
            role: self.end.role,
            peer: self.end.peer.clone(),
            step: self.step,
            detail,
        }
    }

    /// Sends the Hello and waits for the answer: the run id on `Welcome`,
    /// [`LinkError::Refused`] on `Refused`.
    pub fn hello(
        &mut self,
        hello: &Hello,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<u64, LinkError> {
        self.send(&Up::Hello(hello.clone()))?;
        let waited = self
            .end
            .wait(timeout, alive, |end| end.try_control::<Down>(None))?;
        match waited {
            Waited::Ready((header, Down::Welcome { run_id })) => {
                if header.run_id != run_id || run_id == 0 {
                    return Err(LinkError::Protocol {
                        role: self.end.role,
                        step: None,
                        message: format!(
                            "Welcome names run {run_id} but its header run {}",
                            header.run_id
                        ),
                    });
                }
                self.end.run_id = run_id;
                self.end.check_run_id = true;
                Ok(run_id)
            }
            Waited::Ready((_, Down::Refused { reason })) => Err(LinkError::Refused {
                role: self.end.role,
                reason,
            }),
            Waited::Ready((_, other)) => Err(LinkError::Protocol {
                role: self.end.role,
                step: None,
                message: format!("expected Welcome or Refused, got {other:?}"),
            }),
            Waited::TimedOut => Err(self.timeout_error("answer to Hello", timeout)),
            Waited::Dead(detail) => Err(self.dead(detail)),
        }
    }

    /// Sends a control message.
    pub fn send(&mut self, msg: &Up) -> Result<(), LinkError> {
        let what = match msg {
            Up::Hello(_) => "Hello",
            Up::SetupDone(_) => "SetupDone",
            Up::Restored => "Restored",
            Up::Output(_) => "output frame",
            Up::Checkpoint { .. } => "checkpoint",
            Up::Error(_) => "error report",
            Up::Bye => "Bye",
        };
        let step = self.step;
        self.end.send_control(msg, what, step)
    }

    /// Waits for the next control message or step input (decoded into `step_out`, buffers
    /// reused). Control messages are looked at first.
    pub fn recv_next(
        &mut self,
        timeout: Duration,
        alive: &mut dyn FnMut() -> Result<(), String>,
        step_out: &mut StepInput,
    ) -> Result<Incoming, LinkError> {
        let role = self.end.role;
        let run_id = self.end.run_id;
        let step = self.step;
        let waited = self.end.wait(timeout, alive, |end| {
            if let Some((_, down)) = end.try_control::<Down>(step)? {
                return Ok(Some(Incoming::Control(down)));
            }
            let sample = match end.ports.data_in.receive() {
                Ok(Some(s)) => s,
                Ok(None) => return Ok(None),
                Err(e) => {
                    return Err(LinkError::Receive {
                        role,
                        detail: format!("step input: {e:?}"),
                    })
                }
            };
            let header = sample.user_header();
            let protocol = |message: String| LinkError::Protocol {
                role,
                step: Some(header.step),
                message,
            };
            if header.run_id != run_id {
                return Err(protocol(format!(
                    "step input of run {} arrived, this is run {run_id}",
                    header.run_id
                )));
            }
            slices::read_step(header, sample.payload(), step_out).map_err(protocol)?;
            Ok(Some(Incoming::Step))
        })?;
        match waited {
            Waited::Ready(incoming) => Ok(incoming),
            Waited::TimedOut => Err(self.timeout_error("message", timeout)),
            Waited::Dead(detail) => Err(self.dead(detail)),
        }
    }

    /// Sends the state report (checked for consistent lengths first).
    pub fn send_state(&mut self, report: &StateReport) -> Result<(), LinkError> {
        let role = self.end.role;
        let run_id = self.end.run_id;
        let send_err = |detail: String| LinkError::Send {
            role,
            what: "state to the coupler".into(),
            step: Some(report.step),
            detail,
        };
        slices::check_report(report).map_err(send_err)?;
        let len = slices::state_len(report);
        let mut sample = self
            .end
            .ports
            .data_out
            .loan_slice_uninit(len)
            .map_err(|e| send_err(format!("cannot loan {len} elements: {e:?}")))?;
        let mut header = StateHeader::default();
        slices::write_state(report, run_id, &mut header, sample.payload_mut());
        *sample.user_header_mut() = header;
        // SAFETY: write_state initialised all `len` elements.
        let sample = unsafe { sample.assume_init() };
        let delivered = sample.send().map_err(|e| send_err(format!("{e:?}")))?;
        if delivered == 0 {
            return Err(send_err(
                "the coupler is not connected or has not consumed the previous state".into(),
            ));
        }
        self.step = Some(report.step);
        self.end.wake();
        Ok(())
    }
}

/// How often the coupler's node is looked up (listing the nodes reads a directory).
const NODE_CHECK_INTERVAL: Duration = Duration::from_millis(300);

/// Notices the death of the coupler: the parent process changed (the coupler launched us and
/// died, we were re-parented), or the coupler's iceoryx2 node is dead or gone after it had
/// been seen.
pub struct CouplerWatch {
    parent: libc::pid_t,
    config: Config,
    node_name: String,
    seen: bool,
    last_check: Option<Instant>,
}

impl CouplerWatch {
    pub fn new(prefix: &RunPrefix, role: Role) -> Result<CouplerWatch, String> {
        Ok(CouplerWatch {
            // SAFETY: getppid has no preconditions and cannot fail.
            parent: unsafe { libc::getppid() },
            config: run_config(prefix)?,
            node_name: coupler_node_name(role),
            seen: false,
            last_check: None,
        })
    }

    /// Records that the coupler existed (its services were opened): from now on a missing
    /// coupler node means it closed the link.
    pub fn coupler_seen(&mut self) {
        self.seen = true;
    }

    /// `Err(reason)` once the coupler is gone. Cheap: the node lookup is rate-limited.
    pub fn check(&mut self) -> Result<(), String> {
        // SAFETY: as above.
        let parent = unsafe { libc::getppid() };
        if parent != self.parent {
            return Err(format!(
                "the coupler (parent process {}) exited",
                self.parent
            ));
        }
        if self
            .last_check
            .is_some_and(|t| t.elapsed() < NODE_CHECK_INTERVAL)
        {
            return Ok(());
        }
        self.last_check = Some(Instant::now());
        let mut alive = false;
        let mut dead = false;
        let name = self.node_name.as_str();
        let is_coupler = |d: &Option<iceoryx2::node::NodeDetails>| {
            d.as_ref().is_some_and(|d| d.name().as_str() == name)
        };
        let listed = Node::<Ipc>::list(&self.config, |state| {
            match &state {
                NodeState::Alive(view) if is_coupler(view.details()) => alive = true,
                NodeState::Dead(view) if is_coupler(view.details()) => dead = true,
                _ => {}
            }
            CallbackProgression::Continue
        });
        if listed.is_err() {
            return Ok(()); // cannot tell; the parent check and the idle timeout remain
        }
        if alive {
            self.seen = true;
            Ok(())
        } else if dead {
            Err("the coupler's node is dead (the coupler crashed)".into())
        } else if self.seen {
            Err("the coupler closed the link".into())
        } else {
            Ok(())
        }
    }
}
