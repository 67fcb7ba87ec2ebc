//! The participant SDK: everything a solver process needs to take part in a run, given a
//! [`Participant`] implementation.
//!
//! ```no_run
//! # use protocol::sdk::{run_participant, main_exit_code, ParticipantOptions};
//! # fn make_solver() -> Box<dyn protocol::participant::Participant<Setup = protocol::setup::StructureSetup>> { unimplemented!() }
//! fn main() -> std::process::ExitCode {
//!     let (options, _rest) = match ParticipantOptions::from_env_args() {
//!         Ok(v) => v,
//!         Err(e) => return protocol::sdk::usage_error(&e),
//!     };
//!     main_exit_code(run_participant(make_solver(), &options))
//! }
//! ```
//!
//! Sequence run by [`run_participant`] (the coupler side is [`crate::transport::CouplerLink`]):
//!
//! 1. open the run's services (retrying while the coupler creates them), send `Hello`
//!    (role, solver name, [`PROTOCOL_VERSION`], capabilities, pid), wait for `Welcome`;
//! 2. `Setup` → decode the setup with [`crate::codec`] → [`Participant::setup`] → `SetupDone`,
//!    then at once the report of the initial state (step 0, `report_box` of the setup);
//! 3. then serve, until `Shutdown`: a step input → [`Participant::advance`] → report;
//!    `Restore` → [`Participant::restore`] → `Restored` and a report of the restored state;
//!    `OutputRequest` → `Output`; `CheckpointRequest` → `Checkpoint`; `Shutdown` → `Bye`.
//!
//! Any [`ParticipantError`] is sent to the coupler as `Up::Error` before the function returns
//! it. The coupler's death is noticed while waiting (parent process changed, its iceoryx2 node
//! dead or gone, or no message for `idle_timeout`), and the function returns an error within
//! about a second; if no live process of the run remains, it removes the run's shared memory
//! first (the coupler no longer can).

use crate::geometry::Aabb;
use crate::messages::{Down, Hello, Up};
use crate::naming::RunPrefix;
use crate::participant::{
    OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use crate::transport::{CouplerWatch, Incoming, LinkError, ParticipantLink};
use crate::{Role, PROTOCOL_VERSION};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Default for [`ParticipantOptions::idle_timeout`].
pub const DEFAULT_IDLE_TIMEOUT: Duration = Duration::from_secs(120);
/// How long a participant waits for the coupler's services to appear.
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Command-line options every participant takes.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticipantOptions {
    /// The run's service prefix (`--prefix P`, given by the coupler).
    pub prefix: RunPrefix,
    /// Give up when the coupler sends nothing for this long (`--idle-timeout-seconds S`).
    pub idle_timeout: Duration,
}

impl ParticipantOptions {
    /// From the values of `--prefix` and `--idle-timeout-seconds` (for a clap-based main:
    /// declare `--prefix <P>` and `--idle-timeout-seconds <S>` (default 120) and call this).
    pub fn new(prefix: &str, idle_timeout_seconds: f64) -> Result<ParticipantOptions, String> {
        let prefix = RunPrefix::parse(prefix).map_err(|e| format!("--prefix: {e}"))?;
        if !(idle_timeout_seconds.is_finite()
            && idle_timeout_seconds > 0.0
            && idle_timeout_seconds <= 1e6)
        {
            return Err(format!(
                "--idle-timeout-seconds must be a number in (0, 1e6], got {idle_timeout_seconds}"
            ));
        }
        Ok(ParticipantOptions {
            prefix,
            idle_timeout: Duration::from_secs_f64(idle_timeout_seconds),
        })
    }

    /// Takes `--prefix P` (required) and `--idle-timeout-seconds S` (optional, also in the
    /// `--flag=value` form) out of `args` (without the program name) and returns the options
    /// and the remaining arguments, in order.
    pub fn parse_args<I: IntoIterator<Item = String>>(
        args: I,
    ) -> Result<(ParticipantOptions, Vec<String>), String> {
        let mut prefix = None;
        let mut idle = DEFAULT_IDLE_TIMEOUT.as_secs_f64();
        let mut rest = Vec::new();
        let mut it = args.into_iter();
        while let Some(arg) = it.next() {
            let (flag, inline) = match arg.split_once('=') {
                Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
                _ => (arg.clone(), None),
            };
            if flag != "--prefix" && flag != "--idle-timeout-seconds" {
                rest.push(arg);
                continue;
            }
            let value = match inline {
                Some(v) => v,
                None => it.next().ok_or_else(|| format!("{flag} needs a value"))?,
            };
            if flag == "--prefix" {
                prefix = Some(value);
            } else {
                idle = value.parse().map_err(|_| {
                    format!("--idle-timeout-seconds must be a number of seconds, got '{value}'")
                })?;
            }
        }
        let prefix = prefix.ok_or_else(|| {
            "--prefix <P> is required (the coupler passes the run's service prefix)".to_string()
        })?;
        Ok((ParticipantOptions::new(&prefix, idle)?, rest))
    }

    /// [`ParticipantOptions::parse_args`] on the process's arguments.
    pub fn from_env_args() -> Result<(ParticipantOptions, Vec<String>), String> {
        Self::parse_args(std::env::args().skip(1))
    }
}

/// Why [`run_participant`] ended with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SdkError {
    /// The link to the coupler failed (coupler gone, refused us, protocol violation).
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The solver failed; the coupler was told.
    #[error("{role} participant failed: {error}")]
    Participant { role: Role, error: ParticipantError },
    /// Invalid options (e.g. no `--prefix`).
    #[error("{0}")]
    Options(String),
}

/// Prints `error` and the usage to stderr; exit code 2.
pub fn usage_error(error: &str) -> ExitCode {
    let program = program_name();
    eprintln!("{program}: {error}");
    eprintln!(
        "usage: {program} --prefix <P> [--idle-timeout-seconds <S>] [solver options]\n\
         (started by the coupler, which passes the run's service prefix)"
    );
    ExitCode::from(2)
}

fn program_name() -> String {
    std::env::args()
        .next()
        .and_then(|a| {
            std::path::Path::new(&a)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "participant".into())
}

/// Exit code of a participant's `main`: success, or the error printed to stderr and 1
/// (2 for invalid options).
pub fn main_exit_code(result: Result<(), SdkError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(SdkError::Options(e)) => usage_error(&e),
        Err(e) => {
            eprintln!("{}: {e}", program_name());
            ExitCode::from(1)
        }
    }
}

/// Runs the whole protocol for `participant` until the coupler shuts it down (`Ok`) or
/// something fails (`Err`, after telling the coupler when it can still listen).
pub fn run_participant<P: Participant>(
    participant: P,
    options: &ParticipantOptions,
) -> Result<(), SdkError> {
    let role = participant.role();
    let mut watch = CouplerWatch::new(&options.prefix, role).map_err(SdkError::Options)?;
    let link = ParticipantLink::open(&options.prefix, role, OPEN_TIMEOUT, &mut || watch.check())?;
    watch.coupler_seen();
    let result = {
        let mut alive = || watch.check();
        let mut session = Session {
            participant,
            link,
            idle: options.idle_timeout,
            report: StateReport::default(),
            input: StepInput::default(),
            report_box: None,
        };
        session.run(&mut alive)
        // The session drops here: our ports and node are closed before looking for others.
    };
    if result.is_err() {
        // If the coupler is gone, nobody else will remove the run's shared memory: the last
        // process out does (only when no live node of the run remains).
        let _ = crate::transport::cleanup_if_abandoned(&options.prefix);
    }
    result
}

struct Session<P: Participant> {
    participant: P,
    link: ParticipantLink,
    idle: Duration,
    report: StateReport,
    input: StepInput,
    report_box: Option<Aabb>,
}

impl<P: Participant> Session<P> {
    /// Tells the coupler and returns the error.
    fn fail(&mut self, error: ParticipantError) -> SdkError {
        let _ = self.link.send(&Up::Error(error.clone()));
        SdkError::Participant {
            role: self.participant.role(),
            error,
        }
    }

    fn next(
        &mut self,
        alive: &mut dyn FnMut() -> Result<(), String>,
    ) -> Result<Incoming, SdkError> {
        Ok(self.link.recv_next(self.idle, alive, &mut self.input)?)
    }

    /// Reports the current state (measured from `since`) and sends it.
    fn report_and_send(&mut self, since: Instant) -> Result<(), SdkError> {
        self.participant
            .report(self.report_box.as_ref(), &mut self.report);
        self.report.compute_seconds = since.elapsed().as_secs_f64();
        match self.link.send_state(&self.report) {
            Ok(()) => Ok(()),
            Err(e @ LinkError::Send { .. }) => {
                let message = e.to_string();
                Err(self.fail(ParticipantError::Other(message)))
            }
            Err(e) => Err(e.into()),
        }
    }

    fn unexpected(&mut self, what: &str, down: &Down) -> SdkError {
        let error = ParticipantError::Other(format!(
            "protocol violation: {} arrived while {what} was expected",
            down_name(down)
        ));
        self.fail(error)
    }

    fn run(&mut self, alive: &mut dyn FnMut() -> Result<(), String>) -> Result<(), SdkError> {
        let hello = Hello {
            role: self.participant.role(),
            solver: self.participant.solver_name(),
            protocol_version: PROTOCOL_VERSION,
            capabilities: self.participant.capabilities(),
            pid: std::process::id(),
        };
        self.link.hello(&hello, self.idle, alive)?;

        // Setup.
        let (payload, report_box) = match self.next(alive)? {
            Incoming::Control(Down::Setup {
                payload,
                report_box,
            }) => (payload, report_box),
            Incoming::Control(other) => return Err(self.unexpected("Setup", &other)),
            Incoming::Step => {
                let step = self.input.step;
                return Err(self.fail(ParticipantError::Input {
                    step,
                    message: "a step input arrived before the setup".into(),
                }));
            }
        };
        let t0 = Instant::now();
        let setup: P::Setup = match crate::codec::decode(&payload) {
            Ok(s) => s,
            Err(e) => {
                return Err(self.fail(ParticipantError::Setup(format!(
                    "cannot decode the setup sent by the coupler: {e}"
                ))))
            }
        };
        let reply: SetupReply = match self.participant.setup(setup) {
            Ok(r) => r,
            Err(e) => return Err(self.fail(e)),
        };
        self.link.send(&Up::SetupDone(reply))?;
        self.report_box = report_box;
        self.report_and_send(t0)?;

        // Serve steps and requests.
        loop {
            match self.next(alive)? {
                Incoming::Step => {
                    let t0 = Instant::now();
                    if self.input.step != self.report.step {
                        let error = ParticipantError::Input {
                            step: self.input.step,
                            message: format!(
                                "the input is for step {} but this participant is at step {}",
                                self.input.step, self.report.step
                            ),
                        };
                        return Err(self.fail(error));
                    }
                    if let Err(e) = self.participant.advance(&self.input) {
                        return Err(self.fail(e));
                    }
                    self.report_box = self.input.report_box;
                    self.report_and_send(t0)?;
                }
                Incoming::Control(Down::OutputRequest) => {
                    let frame: OutputFrame = self.participant.output_frame();
                    self.link.send(&Up::Output(frame))?;
                }
                Incoming::Control(Down::CheckpointRequest) => {
                    let payload = self.participant.checkpoint();
                    self.link.send(&Up::Checkpoint { payload })?;
                }
                Incoming::Control(Down::Restore { payload }) => {
                    let t0 = Instant::now();
                    if let Err(e) = self.participant.restore(&payload) {
                        return Err(self.fail(e));
                    }
                    self.link.send(&Up::Restored)?;
                    self.report_and_send(t0)?;
                }
                Incoming::Control(Down::Shutdown) => {
                    self.link.send(&Up::Bye)?;
                    return Ok(());
                }
                Incoming::Control(other) => {
                    return Err(self.unexpected("a step input or request", &other))
                }
            }
        }
    }
}

fn down_name(down: &Down) -> &'static str {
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

/// A boxed participant is a participant (so `Box<dyn Participant<Setup = S>>` can be chosen at
/// run time and handed to [`run_participant`]).
impl<T: Participant + ?Sized> Participant for Box<T> {
    type Setup = T::Setup;

    fn role(&self) -> Role {
        (**self).role()
    }
    fn solver_name(&self) -> String {
        (**self).solver_name()
    }
    fn capabilities(&self) -> Vec<String> {
        (**self).capabilities()
    }
    fn setup(&mut self, setup: Self::Setup) -> Result<SetupReply, ParticipantError> {
        (**self).setup(setup)
    }
    fn report(&mut self, report_box: Option<&Aabb>, out: &mut StateReport) {
        (**self).report(report_box, out)
    }
    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        (**self).advance(input)
    }
    fn output_frame(&self) -> OutputFrame {
        (**self).output_frame()
    }
    fn checkpoint(&self) -> Option<Vec<u8>> {
        (**self).checkpoint()
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        (**self).restore(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn options_are_taken_out_and_the_rest_kept_in_order() {
        let (o, rest) = ParticipantOptions::parse_args(args(&[
            "--model",
            "rigid",
            "--prefix",
            "fsi_1",
            "--idle-timeout-seconds=2.5",
            "-v",
        ]))
        .unwrap();
        assert_eq!(o.prefix.as_str(), "fsi_1");
        assert_eq!(o.idle_timeout, Duration::from_millis(2500));
        assert_eq!(rest, args(&["--model", "rigid", "-v"]));
        let (o, _) = ParticipantOptions::parse_args(args(&["--prefix=abc"])).unwrap();
        assert_eq!(o.idle_timeout, DEFAULT_IDLE_TIMEOUT);
    }

    #[test]
    fn bad_options_name_the_flag() {
        let e = ParticipantOptions::parse_args(args(&["--model", "x"])).unwrap_err();
        assert!(e.contains("--prefix"), "{e}");
        let e = ParticipantOptions::parse_args(args(&["--prefix", "a/b"])).unwrap_err();
        assert!(e.contains("--prefix"), "{e}");
        let e = ParticipantOptions::parse_args(args(&[
            "--prefix",
            "a",
            "--idle-timeout-seconds",
            "-1",
        ]))
        .unwrap_err();
        assert!(e.contains("--idle-timeout-seconds"), "{e}");
        let e = ParticipantOptions::parse_args(args(&["--prefix"])).unwrap_err();
        assert!(e.contains("needs a value"), "{e}");
    }
}
