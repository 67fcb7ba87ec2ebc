//! A participant for the integration tests, written against the SDK like any external solver.
//! It simulates the echo model ([`fsi_tests::echo`]); flags inject one fault each. Every "at S"
//! refers to the state of step S, the one the coupler is waiting for when the fault shows.
//!
//! ```text
//! scripted_participant --prefix P [--role fluid|structure]
//!     [--crash-at S] [--hang-at S] [--wrong-step-at S] [--short-at S] [--unstable-at S]
//!     [--fail-setup] [--mode normal|wrong-version|flood] [--idle-timeout-seconds T]
//!     [--compute-ms MS]   (busy time per step, standing in for a solver)
//! ```

use fsi_tests::echo::{EchoModel, ScriptSetup};
use protocol::geometry::Aabb;
use protocol::messages::{Hello, Up};
use protocol::participant::{
    OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use protocol::sdk::{main_exit_code, run_participant, usage_error, ParticipantOptions};
use protocol::transport::{CouplerWatch, ParticipantLink};
use protocol::{Role, PROTOCOL_VERSION};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Default, Clone)]
struct Faults {
    crash_at: Option<u64>,
    hang_at: Option<u64>,
    wrong_step_at: Option<u64>,
    short_at: Option<u64>,
    unstable_at: Option<u64>,
    fail_setup: bool,
    /// Busy time per step (a stand-in for a solver's compute), milliseconds.
    compute_ms: f64,
}

struct Scripted {
    role: Role,
    faults: Faults,
    model: Option<EchoModel>,
}

impl Scripted {
    fn model(&self) -> &EchoModel {
        self.model.as_ref().expect("setup came first")
    }
}

impl Participant for Scripted {
    type Setup = ScriptSetup;

    fn role(&self) -> Role {
        self.role
    }

    fn solver_name(&self) -> String {
        "scripted_participant echo".into()
    }

    fn capabilities(&self) -> Vec<String> {
        vec!["checkpoint".into(), "output".into()]
    }

    fn setup(&mut self, setup: ScriptSetup) -> Result<SetupReply, ParticipantError> {
        if self.faults.fail_setup {
            return Err(ParticipantError::Setup(
                "points = 0 is out of range [1, 10^7] (--fail-setup)".into(),
            ));
        }
        let model = EchoModel::new(self.role, &setup);
        self.model = Some(model);
        Ok(SetupReply {
            points: setup.points,
            stable_dt: setup.dt,
            substeps: 1,
            plan: vec!["echo model: p ← p + f·dt".into()],
            ..Default::default()
        })
    }

    fn report(&mut self, report_box: Option<&Aabb>, out: &mut StateReport) {
        let model = self.model();
        model.report(report_box, out);
        if self.faults.wrong_step_at == Some(model.step) {
            out.step += 1;
        }
        if self.faults.short_at == Some(model.step) {
            out.velocities.pop();
        }
    }

    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        let next = input.step + 1;
        if self.faults.crash_at == Some(next) {
            std::process::abort();
        }
        if self.faults.hang_at == Some(next) {
            loop {
                std::thread::sleep(Duration::from_secs(3600));
            }
        }
        if self.faults.unstable_at == Some(next) {
            return Err(ParticipantError::Unstable {
                step: next,
                message: "density ρ ≤ 0 at point 3 (--unstable-at)".into(),
            });
        }
        if self.faults.compute_ms > 0.0 {
            let t0 = std::time::Instant::now();
            while t0.elapsed().as_secs_f64() * 1e3 < self.faults.compute_ms {
                std::hint::spin_loop();
            }
        }
        self.model
            .as_mut()
            .expect("setup came first")
            .advance(input)
    }

    fn output_frame(&self) -> OutputFrame {
        self.model().frame()
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        Some(self.model().checkpoint())
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        self.model
            .as_mut()
            .expect("setup came first")
            .restore(bytes)
    }
}

fn value(rest: &[String], i: usize, flag: &str) -> Result<String, String> {
    rest.get(i + 1)
        .cloned()
        .ok_or_else(|| format!("{flag} needs a value"))
}

fn step_value(rest: &[String], i: usize, flag: &str) -> Result<Option<u64>, String> {
    let v = value(rest, i, flag)?;
    v.parse()
        .map(Some)
        .map_err(|_| format!("{flag} needs a step number, got '{v}'"))
}

/// Raw modes that break the protocol on purpose, below the SDK.
fn raw_mode(mode: &str, role: Role, options: &ParticipantOptions) -> ExitCode {
    let mut watch = CouplerWatch::new(&options.prefix, role).expect("watch");
    let opened = ParticipantLink::open(&options.prefix, role, Duration::from_secs(10), &mut || {
        watch.check()
    });
    let mut link = match opened {
        Ok(l) => l,
        Err(e) => {
            eprintln!("scripted_participant: {e}");
            return ExitCode::from(1);
        }
    };
    watch.coupler_seen();
    let mut alive = || watch.check();
    let version = if mode == "wrong-version" {
        PROTOCOL_VERSION + 998
    } else {
        PROTOCOL_VERSION
    };
    let hello = Hello {
        role,
        solver: format!("scripted_participant {mode}"),
        protocol_version: version,
        capabilities: Vec::new(),
        pid: std::process::id(),
    };
    if let Err(e) = link.hello(&hello, options.idle_timeout, &mut alive) {
        eprintln!("scripted_participant: {e}");
        return ExitCode::from(3);
    }
    // flood: answer the setup with a stream of messages nobody asked for.
    let mut sent = 0;
    for _ in 0..100 {
        if link.send(&Up::Restored).is_ok() {
            sent += 1;
        }
    }
    eprintln!("scripted_participant: flooded {sent} unexpected messages");
    // Stay until the coupler is gone (or 10 s).
    let start = std::time::Instant::now();
    while alive().is_ok() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    ExitCode::from(4)
}

fn main() -> ExitCode {
    let (options, rest) = match ParticipantOptions::from_env_args() {
        Ok(v) => v,
        Err(e) => return usage_error(&e),
    };
    let mut role = Role::Structure;
    let mut mode = "normal".to_string();
    let mut faults = Faults::default();
    let mut i = 0;
    while i < rest.len() {
        let flag = rest[i].as_str();
        let parsed: Result<usize, String> = (|| {
            match flag {
                "--role" => {
                    role = match value(&rest, i, flag)?.as_str() {
                        "fluid" => Role::Fluid,
                        "structure" => Role::Structure,
                        other => {
                            return Err(format!("--role must be fluid or structure, got '{other}'"))
                        }
                    };
                }
                "--mode" => mode = value(&rest, i, flag)?,
                "--crash-at" => faults.crash_at = step_value(&rest, i, flag)?,
                "--hang-at" => faults.hang_at = step_value(&rest, i, flag)?,
                "--wrong-step-at" => faults.wrong_step_at = step_value(&rest, i, flag)?,
                "--short-at" => faults.short_at = step_value(&rest, i, flag)?,
                "--unstable-at" => faults.unstable_at = step_value(&rest, i, flag)?,
                "--compute-ms" => {
                    let v = value(&rest, i, flag)?;
                    faults.compute_ms = v
                        .parse()
                        .map_err(|_| format!("--compute-ms needs milliseconds, got '{v}'"))?;
                }
                "--fail-setup" => {
                    faults.fail_setup = true;
                    return Ok(1);
                }
                other => return Err(format!("unknown argument '{other}'")),
            }
            Ok(2)
        })();
        match parsed {
            Ok(n) => i += n,
            Err(e) => return usage_error(&e),
        }
    }
    match mode.as_str() {
        "normal" => main_exit_code(run_participant(
            Scripted {
                role,
                faults,
                model: None,
            },
            &options,
        )),
        "wrong-version" | "flood" => raw_mode(&mode, role, &options),
        other => usage_error(&format!(
            "--mode must be normal, wrong-version or flood, got '{other}'"
        )),
    }
}
