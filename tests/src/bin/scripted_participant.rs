//! A participant for the integration tests, written against the SDK like any external solver.
//! It simulates the echo model ([`fsi_tests::echo`]); flags inject one fault each. Every "at S"
//! refers to the state of step S, the one the coupler is waiting for when the fault shows.
//!
//! ```text
//! scripted_participant --prefix P [--role fluid|structure]
//!     [--crash-at S] [--hang-at S] [--wrong-step-at S] [--short-at S] [--unstable-at S]
//!     [--fail-setup] [--mode normal|wrong-version|flood] [--idle-timeout-seconds T]
//!     [--compute-ms MS]   (busy time per step, standing in for a solver)
//! scripted_participant --prefix P --rogue-film LIE [--no-checkpoint]
//! ```
//!
//! `--rogue-film LIE` is a structure participant of the real coupler instead (it decodes the
//! `StructureSetup`): a rigid film, truthful in everything but its setup reply, which tells the
//! lie named: `none` (a truthful reply), `points`, `elements`, `index`, `stable-dt`,
//! `substeps`, `no-mesh`, `energy`, `work`. `--no-checkpoint` leaves the capability
//! "checkpoint" out of its Hello.

use fsi_tests::echo::{EchoModel, ScriptSetup};
use protocol::codec;
use protocol::geometry::Aabb;
use protocol::geometry::TriMesh;
use protocol::messages::{Hello, Up};
use protocol::participant::{
    Diagnostics, OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use protocol::sdk::{main_exit_code, run_participant, usage_error, ParticipantOptions};
use protocol::setup::StructureSetup;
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

/// A rigid film that lies in its setup reply (see the module documentation).
struct RogueFilm {
    lie: String,
    checkpoint: bool,
    mesh: TriMesh,
    mass: f64,
    step: u64,
    time: f64,
    force: [f64; 3],
}

const LIES: [&str; 9] = [
    "none",
    "points",
    "elements",
    "index",
    "stable-dt",
    "substeps",
    "no-mesh",
    "energy",
    "work",
];

impl RogueFilm {
    fn diagnostics(&self) -> Diagnostics {
        Diagnostics {
            mass: self.mass,
            external_force: self.force,
            ..Default::default()
        }
    }
}

impl Participant for RogueFilm {
    type Setup = StructureSetup;

    fn role(&self) -> Role {
        Role::Structure
    }

    fn solver_name(&self) -> String {
        format!("rogue_film {}", env!("CARGO_PKG_VERSION"))
    }

    fn capabilities(&self) -> Vec<String> {
        let mut c = vec!["output".to_string()];
        if self.checkpoint {
            c.push("checkpoint".into());
        }
        c
    }

    fn setup(&mut self, setup: StructureSetup) -> Result<SetupReply, ParticipantError> {
        let m = &setup.material;
        let p = &setup.mesh.positions;
        self.mass = setup
            .mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| p[i as usize]);
                let (u, v) = (
                    [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                    [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
                );
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum::<f64>()
            * m.density
            * m.thickness;
        self.mesh = setup.mesh;
        let n = self.mesh.positions.len() as u64;
        let mut reply = SetupReply {
            points: n,
            secondary: self.mesh.triangles.len() as u64,
            stable_dt: setup.dt,
            substeps: 1,
            mesh: Some(self.mesh.clone()),
            plan: vec![format!("rogue film: rigid, setup reply lie '{}'", self.lie)],
            initial: self.diagnostics(),
        };
        match self.lie.as_str() {
            "points" => reply.points = n + 1000,
            "elements" => reply.secondary = 0,
            "index" => {
                if let Some(m) = reply.mesh.as_mut() {
                    m.triangles[7][1] = n as u32;
                }
            }
            "stable-dt" => reply.stable_dt = f64::NAN,
            "substeps" => reply.substeps = 0,
            "no-mesh" => reply.mesh = None,
            "energy" => reply.initial.kinetic_energy = f64::NAN,
            "work" => reply.initial.external_work = 1.0,
            _ => {}
        }
        Ok(reply)
    }

    fn report(&mut self, _report_box: Option<&Aabb>, out: &mut StateReport) {
        out.clear();
        out.step = self.step;
        out.time = self.time;
        out.positions.extend_from_slice(&self.mesh.positions);
        out.velocities.resize(self.mesh.positions.len(), [0.0; 3]);
        out.diagnostics = self.diagnostics();
    }

    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        if input.forces.len() != self.mesh.positions.len() {
            return Err(ParticipantError::Input {
                step: input.step,
                message: format!(
                    "{} forces for {} nodes",
                    input.forces.len(),
                    self.mesh.positions.len()
                ),
            });
        }
        self.force = input
            .forces
            .iter()
            .fold([0.0; 3], |s, f| [s[0] + f[0], s[1] + f[1], s[2] + f[2]]);
        self.step = input.step + 1;
        self.time = self.step as f64 * input.dt;
        Ok(())
    }

    fn output_frame(&self) -> OutputFrame {
        OutputFrame {
            step: self.step,
            time: self.time,
            positions: self.mesh.positions.clone(),
            ..Default::default()
        }
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        codec::encode(&(self.step, self.time, self.force)).ok()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        (self.step, self.time, self.force) =
            codec::decode(bytes).map_err(|e| ParticipantError::Other(e.to_string()))?;
        Ok(())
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
    let mut rogue: Option<String> = None;
    let mut checkpoint = true;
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
                "--rogue-film" => {
                    let lie = value(&rest, i, flag)?;
                    if !LIES.contains(&lie.as_str()) {
                        return Err(format!(
                            "--rogue-film must be one of {}, got '{lie}'",
                            LIES.join(", ")
                        ));
                    }
                    rogue = Some(lie);
                }
                "--no-checkpoint" => {
                    checkpoint = false;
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
    if let Some(lie) = rogue {
        return main_exit_code(run_participant(
            RogueFilm {
                lie,
                checkpoint,
                mesh: TriMesh::default(),
                mass: 0.0,
                step: 0,
                time: 0.0,
                force: [0.0; 3],
            },
            &options,
        ));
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
