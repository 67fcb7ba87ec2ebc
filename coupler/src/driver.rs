//! One interface through which the coupler drives a participant, whether it runs inside the
//! coupler ([`InProcess`]) or as its own process over iceoryx2 (`remote::Remote`). The run loop
//! only sees [`Endpoint`], so the two modes execute the same sequence on the same values.

use protocol::geometry::Aabb;
use protocol::participant::{
    OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use protocol::Role;
use std::time::Instant;

/// Why a run stopped early. Every message names the participant's role and solver (name and
/// version, from its Hello; the command before it said Hello) and one stage: "at setup" (before
/// step 0), or "at step n", n the coupling step [t_n, t_{n+1}) whose exchange failed (for a
/// restore, the checkpoint's step).
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// A participant reported an error (its own words), or broke the contract in a step.
    #[error("{role} participant ({solver}) at step {step}: {}", error.without_step())]
    Participant {
        role: Role,
        solver: String,
        step: u64,
        error: ParticipantError,
    },
    /// The link to a participant failed: it died, hung, or broke the protocol.
    #[error("{role} process{} at step {step}: {message}", solver_suffix(solver))]
    Link {
        role: Role,
        /// The solver's name from its Hello (None before it).
        solver: Option<String>,
        step: u64,
        message: String,
    },
    /// Before step 0: the participant could not be started or set up, refused its setup, or
    /// answered it with a reply the coupler refuses (`setup_check`).
    #[error("{role} participant{} at setup: {message}", solver_suffix(solver))]
    Setup {
        role: Role,
        solver: Option<String>,
        message: String,
    },
    /// The coupler's own guard stopped the run (e.g. energy or penetration limits).
    #[error("coupler at step {step}: {message}")]
    Unstable { step: u64, message: String },
    /// Ctrl-C / SIGTERM.
    #[error("interrupted by a signal at step {step}")]
    Interrupted { step: u64 },
    /// Anything else (output folder, setup building).
    #[error("{0}")]
    Other(String),
}

fn solver_suffix(solver: &Option<String>) -> String {
    match solver {
        Some(s) => format!(" ({s})"),
        None => String::new(),
    }
}

impl RunError {
    /// `summary.json` status: "unstable" when a stability guard stopped the run.
    pub fn status(&self) -> &'static str {
        match self {
            RunError::Participant {
                error: ParticipantError::Unstable { .. },
                ..
            }
            | RunError::Unstable { .. } => "unstable",
            _ => "failed",
        }
    }
}

/// A participant as the run loop sees it.
pub trait Endpoint {
    fn role(&self) -> Role;
    /// Solver name from the handshake.
    fn solver(&self) -> String;
    fn capabilities(&self) -> Vec<String>;
    /// Send the setup (codec bytes of the participant's setup type) and wait for the reply.
    fn setup(&mut self, payload: &[u8], report_box: Option<Aabb>) -> Result<SetupReply, RunError>;
    /// Restore a checkpoint written by [`Endpoint::checkpoint`] at `step`, after setup (an
    /// error names that step).
    fn restore(&mut self, step: u64, payload: &[u8]) -> Result<(), RunError>;
    /// The state at the current time (step 0 after setup, or after restore).
    fn initial_report(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError>;
    /// Hand over the step input; a remote participant starts computing at once.
    fn start_step(&mut self, input: &StepInput) -> Result<(), RunError>;
    /// The state after the step started by [`Endpoint::start_step`].
    fn finish_step(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError>;
    fn output_frame(&mut self, step: u64) -> Result<OutputFrame, RunError>;
    fn checkpoint(&mut self, step: u64) -> Result<Option<Vec<u8>>, RunError>;
    /// Clean end of the run.
    fn shutdown(&mut self) -> Result<(), RunError>;
    /// Forced end after a failure elsewhere (kill the process, if any). Never fails.
    fn abort(&mut self) {}
}

/// A participant driven by direct calls inside the coupler's process.
pub struct InProcess<P: Participant> {
    participant: P,
    report_box: Option<Aabb>,
    /// Seconds the last `start_step` took (its advance): in one process the participants
    /// advance one after the other, so each one's compute is timed on its own.
    advanced: Option<f64>,
}

impl<P: Participant> InProcess<P> {
    pub fn new(participant: P) -> Self {
        InProcess {
            participant,
            report_box: None,
            advanced: None,
        }
    }

    fn error(&self, step: u64, error: ParticipantError) -> RunError {
        RunError::Participant {
            role: self.participant.role(),
            solver: self.participant.solver_name(),
            step,
            error,
        }
    }

    fn setup_error(&self, error: ParticipantError) -> RunError {
        RunError::Setup {
            role: self.participant.role(),
            solver: Some(self.participant.solver_name()),
            message: error.without_step(),
        }
    }
}

impl<P: Participant> Endpoint for InProcess<P> {
    fn role(&self) -> Role {
        self.participant.role()
    }

    fn solver(&self) -> String {
        self.participant.solver_name()
    }

    fn capabilities(&self) -> Vec<String> {
        self.participant.capabilities()
    }

    fn setup(&mut self, payload: &[u8], report_box: Option<Aabb>) -> Result<SetupReply, RunError> {
        // Decode the same bytes a remote participant would receive: both modes start from
        // identical values.
        let setup: P::Setup = protocol::codec::decode(payload)
            .map_err(|e| self.setup_error(ParticipantError::Setup(e.to_string())))?;
        self.report_box = report_box;
        self.participant
            .setup(setup)
            .map_err(|e| self.setup_error(e))
    }

    fn restore(&mut self, step: u64, payload: &[u8]) -> Result<(), RunError> {
        self.participant
            .restore(payload)
            .map_err(|e| self.error(step, e))
    }

    fn initial_report(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError> {
        let t0 = Instant::now();
        self.participant.report(self.report_box.as_ref(), out);
        out.compute_seconds = t0.elapsed().as_secs_f64();
        check_report_step(self.role(), &self.solver(), step, step, out)
    }

    fn start_step(&mut self, input: &StepInput) -> Result<(), RunError> {
        let t0 = Instant::now();
        self.report_box = input.report_box;
        self.participant
            .advance(input)
            .map_err(|e| self.error(input.step, e))?;
        self.advanced = Some(t0.elapsed().as_secs_f64());
        Ok(())
    }

    fn finish_step(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError> {
        let t0 = Instant::now();
        self.participant.report(self.report_box.as_ref(), out);
        out.compute_seconds = self.advanced.take().unwrap_or(0.0) + t0.elapsed().as_secs_f64();
        check_report_step(self.role(), &self.solver(), step - 1, step, out)
    }

    fn output_frame(&mut self, _step: u64) -> Result<OutputFrame, RunError> {
        Ok(self.participant.output_frame())
    }

    fn checkpoint(&mut self, _step: u64) -> Result<Option<Vec<u8>>, RunError> {
        Ok(self.participant.checkpoint())
    }

    fn shutdown(&mut self) -> Result<(), RunError> {
        Ok(())
    }
}

/// The state must be the one the coupler expects (the state of `step`), with consistent
/// lengths; an error names `exchange`, the step whose exchange delivered it (`step` − 1 after
/// an advance, `step` itself for the state after setup or restore).
pub fn check_report_step(
    role: Role,
    solver: &str,
    exchange: u64,
    step: u64,
    out: &StateReport,
) -> Result<(), RunError> {
    let bad = |message: String| RunError::Participant {
        role,
        solver: solver.to_string(),
        step: exchange,
        error: ParticipantError::Other(message),
    };
    if out.step != step {
        return Err(bad(format!(
            "reported the state of step {} where step {step} was expected",
            out.step
        )));
    }
    if out.velocities.len() != out.positions.len() {
        return Err(bad(format!(
            "reported {} positions but {} velocities",
            out.positions.len(),
            out.velocities.len()
        )));
    }
    if role == Role::Fluid && out.ids.len() != out.positions.len() {
        return Err(bad(format!(
            "reported {} positions but {} particle ids",
            out.positions.len(),
            out.ids.len()
        )));
    }
    Ok(())
}
