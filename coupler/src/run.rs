//! The staggered explicit exchange, sequenced by the coupler every step n:
//!
//! ```text
//!  structure ──nodes x_n, v_n──┐                 ┌──nodal forces──▶ structure advances to t_{n+1}
//!                               ├─▶ contact search ┤                  (concurrently)
//!  fluid ──particles near film──┘   at t_n         └──sparse forces──▶ fluid advances to t_{n+1}
//! ```
//!
//! Both participants apply the step's penalty forces as one impulse F_n Δt at t_n (v ← v +
//! F_n Δt/m, then their own dynamics over the step; `docs/structure-solver.md`). When the
//! states at t_{n+1} are in, the collision response (`contact::collide`) returns every particle
//! whose path entered the film's back to the gas side: its new state and the elastic impulse's
//! reaction on the film nodes travel with the inputs of step n+1. The loop is written once
//! against [`Endpoint`], so a run through processes and a run in-process execute the same
//! sequence on the same values and must agree bit for bit.

use crate::build::{self, Built};
use crate::contact::collide::{Collider, CollisionStats, Collisions};
use crate::contact::domain::GasDomain;
use crate::contact::penalty_step;
use crate::contact::{ContactForces, ContactModel, ContactParams, ContactSearch, FallbackRule};
use crate::driver::{Endpoint, RunError};
use crate::history::History;
use crate::scene::Scene;
use crate::summary::Summary;
use protocol::geometry::{Aabb, TriMesh};
use protocol::participant::{flags, Diagnostics, OutputFrame, StateReport, StepInput};
use std::path::{Path, PathBuf};

/// Relative drift of the total energy beyond which a finished run's message carries a warning.
pub const ENERGY_WARNING: f64 = 0.01;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How the participants run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Separate processes over iceoryx2 (the default).
    Processes,
    /// The same solver libraries called inside the coupler.
    InProcess,
}

/// Options of one run besides the scene.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    /// Total steps (overrides the scene's `run.steps`).
    pub steps: Option<u64>,
    pub mode: Mode,
    /// External structure command (overrides the scene's).
    pub structure_command: Option<String>,
    pub checkpoint_every: Option<u64>,
    pub progress: bool,
    /// Write VTK frames and PNG plots (off in benchmarks).
    pub visual_output: bool,
    /// Deadline for one step of a participant [s].
    pub step_timeout: f64,
}

impl RunOptions {
    pub fn new(out_dir: PathBuf) -> RunOptions {
        RunOptions {
            out_dir,
            steps: None,
            mode: Mode::Processes,
            structure_command: None,
            checkpoint_every: None,
            progress: false,
            visual_output: true,
            step_timeout: 30.0,
        }
    }
}

/// Set by the signal handler; checked once per step.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether Ctrl-C or SIGTERM has been received (see [`INTERRUPTED`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed)
}

/// The coupler-side state that a checkpoint must carry besides the participants' own.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CouplerState {
    pub step: u64,
    pub report_box: Option<Aabb>,
    pub mass_initial: f64,
    pub energy_initial: f64,
    pub max_penetration: f64,
    /// The collision response so far.
    pub collisions: CollisionStats,
    /// The response at `step` (made from the states at t_step, delivered with that step's
    /// inputs): a resumed run applies it to the restored states instead of recomputing it.
    pub pending: Collisions,
    /// Most sub-steps the fluid took in one coupling step so far.
    pub fluid_substeps_max: u64,
    /// Film self-contact so far: most pairs in contact at once, and the smallest distance of
    /// a pair [m] (0: none).
    pub self_contacts_max: u64,
    pub self_contact_closest: f64,
}

/// Everything needed to continue a run (written atomically as `checkpoint.bin`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    pub protocol_version: u32,
    pub scene_source: String,
    pub scene_file: String,
    pub in_process: bool,
    pub structure_command: Option<String>,
    pub coupler: CouplerState,
    /// The collision response's memory of the previous report; None without a membrane.
    pub contact_collider: Option<Collider>,
    pub fluid: Vec<u8>,
    pub structure: Option<Vec<u8>>,
}

/// Starts the participants of a run.
pub trait Launcher {
    fn fluid(&mut self) -> Result<Box<dyn Endpoint>, RunError>;
    fn structure(
        &mut self,
        model: &str,
        command: Option<&str>,
    ) -> Result<Box<dyn Endpoint>, RunError>;
    /// Before the fluid is launched: run it on the coupler's CPU if the launcher can (see
    /// `run.co_locate`); a line for the run plan if it does.
    fn co_locate(&mut self) -> Option<String> {
        None
    }
    /// Called at the very end (clean or not): remove shared memory etc.
    fn finish(&mut self) {}
}

/// The in-process launcher: the solver libraries inside the coupler.
pub struct InProcessLauncher;

impl Launcher for InProcessLauncher {
    fn fluid(&mut self) -> Result<Box<dyn Endpoint>, RunError> {
        Ok(Box::new(crate::driver::InProcess::new(
            fluid::FluidParticipant::new(),
        )))
    }

    fn structure(
        &mut self,
        model: &str,
        command: Option<&str>,
    ) -> Result<Box<dyn Endpoint>, RunError> {
        if let Some(cmd) = command {
            return Err(RunError::Other(in_process_refusal(
                cmd,
                "the structure command",
            )));
        }
        let p = membrane::models::by_name(model).map_err(RunError::Other)?;
        Ok(Box::new(crate::driver::InProcess::new(p)))
    }
}

/// Why a run with an external structure command `cmd` (given by `from`) cannot be in-process.
pub fn in_process_refusal(cmd: &str, from: &str) -> String {
    format!(
        "--in-process runs the bundled solver libraries inside the coupler; the structure program '{cmd}' ({from}) is a separate program and can only run as its own process: drop --in-process, or the command"
    )
}

/// Runs a scene and always writes `summary.json` into `opts.out_dir` (also on failure).
pub fn run(
    scene: &Scene,
    scene_source: &str,
    scene_file: &str,
    opts: &RunOptions,
    launcher: &mut dyn Launcher,
    resume: Option<Checkpoint>,
) -> Summary {
    let t_start = Instant::now();
    let mut summary = Summary {
        scene: scene.name.clone(),
        mode: match opts.mode {
            Mode::Processes => "processes".into(),
            Mode::InProcess => "in-process".into(),
        },
        dt: scene.run.dt,
        tank_volume: scene.tank.volume,
        coupler_version: env!("CARGO_PKG_VERSION").into(),
        protocol_version: protocol::PROTOCOL_VERSION,
        ..Default::default()
    };
    let mut session = Session::default();
    // A structure solver named on the command line takes its own options: the built-in film's
    // derived self-contact gap is not passed to it.
    let external;
    let scene = if opts.structure_command.is_some()
        && scene
            .derivations
            .iter()
            .any(|d| d.key == "film.self_contact")
    {
        let mut s = scene.clone();
        s.film.self_contact = 0.0;
        s.derivations.retain(|d| d.key != "film.self_contact");
        external = s;
        &external
    } else {
        scene
    };
    let result = run_inner(
        scene,
        scene_source,
        scene_file,
        opts,
        launcher,
        resume,
        &mut summary,
        &mut session,
    );
    match &result {
        Ok(()) => {
            summary.status = "ok".into();
            summary.message = format!(
                "completed {} steps ({:.3e} s simulated)",
                summary.steps, summary.t_end
            );
            // The audit: a run that finished but gained or lost more than this much energy
            // did so through a scheme's unaccounted work, and its results say little.
            if summary.energy_drift.abs() > ENERGY_WARNING {
                summary.message = format!(
                    "{}; WARNING: total energy drifted {:+.2} % (more than {} %): the results are not trustworthy",
                    summary.message,
                    100.0 * summary.energy_drift,
                    100.0 * ENERGY_WARNING
                );
            }
        }
        Err(e) => {
            summary.status = e.status().into();
            summary.message = e.to_string();
            // What the run had when it stopped.
            if !session.reports.is_empty() {
                summary.mass_final = session.reports.iter().map(|r| r.diagnostics.mass).sum();
                summary.energy_final = total_energy(&session.reports, session.penalty_energy);
                summary.energy_drift = crate::audit::drift(
                    summary.energy_final,
                    &session.reports,
                    summary.energy_initial,
                );
                (summary.damping_loss, summary.pressure_work) =
                    crate::audit::flows(&session.reports);
                session.gas.finish(
                    &mut summary,
                    &session.reports[FLUID].diagnostics,
                    session.reports.get(STRUCT).map(|r| &r.diagnostics),
                );
            }
            for ep in session.endpoints.iter_mut() {
                ep.abort();
            }
        }
    }
    if result.is_ok() {
        for ep in session.endpoints.iter_mut() {
            if let Err(e) = ep.shutdown() {
                summary.message = format!("{}; at shutdown: {e}", summary.message);
            }
        }
    }
    session.endpoints.clear();
    launcher.finish();
    summary.wall_seconds = t_start.elapsed().as_secs_f64();
    if let Some(h) = session.history.as_mut() {
        h.flush();
    }
    if opts.visual_output {
        if let Some(h) = session.history.as_ref() {
            if let Err(e) = crate::plots::write_run_plots(&opts.out_dir, h, &summary) {
                summary.message = format!("{}; plots not written: {e}", summary.message);
            }
        }
    }
    if let Err(e) = summary.write(&opts.out_dir) {
        eprintln!(
            "coupler: cannot write {}: {e}",
            opts.out_dir.join("summary.json").display()
        );
    }
    summary
}

/// The plan's lines for the numerical keys the scene does not give (`numerics::resolve`) and
/// for `run.end_time`.
fn derivation_plan(scene: &Scene, steps: u64) -> Vec<String> {
    let mut lines: Vec<String> = scene.derivations.iter().map(|d| d.to_string()).collect();
    let r = &scene.run;
    if let (Some(t), true) = (r.end_time, steps != r.steps) {
        lines.push(format!(
            "time: run.end_time {t:e} s is {} steps of {:.4e} s; this run is told {steps}",
            r.steps, r.dt
        ));
    }
    lines
}

/// The plan's lines about gas in the tube (`tube.gas_pressure`), with a warning where the
/// standard formulation meets particles of very different masses.
pub fn tube_gas_plan(scene: &Scene, built: &Built) -> Vec<String> {
    let n_tank = (scene.tank.particles_per_edge as usize).pow(3);
    let tube = &built.fluid.particles[n_tank.min(built.fluid.particles.len())..];
    let Some(first) = tube.first() else {
        return Vec::new();
    };
    let ratio = built.derived.particle_mass / first.mass;
    let mut lines = vec![format!(
        "gas in the tube: {} particles at {} Pa ({:.3e} kg each, {ratio:.3} times lighter than the tank's)",
        tube.len(),
        scene.tube.gas_pressure,
        first.mass
    )];
    if scene.sph.formulation == "standard" && ratio > 2.0 {
        lines.push(format!(
            "note: sph.formulation = \"standard\" weighs neighbours by mass: beside particles {ratio:.3} times heavier a tube particle's density and energy rates are that much too large (its density held by the continuity floor, fluid::solver::DENSITY_FLOOR); sph.formulation = \"multiphase\" weighs them by volume"
        ));
    }
    let pressure_ratio = scene.gas.pressure / scene.tube.gas_pressure;
    if scene.sph.formulation == "multiphase"
        && pressure_ratio > 25.0
        && scene.sph.volume_cap == f64::INFINITY
    {
        lines.push(format!(
            "note: tank : tube pressure {pressure_ratio:.0}:1 with the multiphase sums uncapped: the jet's front runs far past what its fixed-h kernel resolves and a light particle there counts with its whole, growing volume; sph.volume_cap = {} (the tube-gas scene's) bounds that",
            fluid::setup::TUBE_GAS_VOLUME_CAP
        ));
    }
    lines
}

#[derive(Default)]
struct Session {
    endpoints: Vec<Box<dyn Endpoint>>,
    history: Option<History>,
    /// The gas's volumes for the mean pressure and the estimates.
    gas: crate::pressure::GasVolume,
    /// Last states received (for the audit of a run that stops early).
    reports: Vec<StateReport>,
    penalty_energy: f64,
}

const FLUID: usize = 0;
const STRUCT: usize = 1;

#[allow(clippy::too_many_arguments)]
fn run_inner(
    scene: &Scene,
    scene_source: &str,
    scene_file: &str,
    opts: &RunOptions,
    launcher: &mut dyn Launcher,
    resume: Option<Checkpoint>,
    summary: &mut Summary,
    session: &mut Session,
) -> Result<(), RunError> {
    let t_setup = Instant::now();
    prepare_out_dir(&opts.out_dir)?;
    let built: Built = build::build(scene).map_err(RunError::Other)?;
    summary.p_adiabatic = built.p_adiabatic;
    summary.p_isothermal = built.p_isothermal;
    session.gas = crate::pressure::GasVolume::of(scene, &built);
    summary.tube_volume = built.tube_volume;
    let steps = opts.steps.unwrap_or(scene.run.steps);
    let dt = scene.run.dt;
    // The penalty oscillator's reduced mass: a particle against the lightest film node (the
    // mass `numerics::resolve` derived the penalty from).
    let penalty_mu = built
        .structure
        .as_ref()
        .map(|st| penalty_step::film_reduced_mass(st, built.derived.particle_mass));
    let mut plan = Vec::new();
    plan.extend(derivation_plan(scene, steps));
    plan.extend(tube_gas_plan(scene, &built));

    // Participants: structure first (its mesh is authoritative for the contact search).
    if scene.run.co_locate && fluid::solver::runs_serially(&built.fluid) {
        plan.extend(launcher.co_locate());
    }
    let checkpoints = opts.checkpoint_every.is_some() || resume.is_some();
    session.endpoints.push(launcher.fluid()?);
    summary.fluid_solver = session.endpoints[FLUID].solver();
    summary.fluid_capabilities = session.endpoints[FLUID].capabilities();
    crate::capabilities::require(
        session.endpoints[FLUID].as_ref(),
        &crate::capabilities::fluid_needs(checkpoints, built.fluid.mesh.is_some()),
    )?;
    let structure_command = opts
        .structure_command
        .clone()
        .or_else(|| scene.structure.command.clone());
    summary.structure_command = structure_command.clone().unwrap_or_default();
    crate::run_folder::write_scene(&opts.out_dir, scene, steps, structure_command.as_deref())?;
    let mut struct_reply = None;
    if let Some(setup) = &built.structure {
        let mut ep = launcher.structure(scene.structure_model(), structure_command.as_deref())?;
        summary.structure_solver = ep.solver();
        summary.structure_capabilities = ep.capabilities();
        crate::capabilities::require(
            ep.as_ref(),
            &crate::capabilities::needed_by_all(checkpoints),
        )?;
        let payload = protocol::codec::encode(setup).map_err(|e| RunError::Other(e.to_string()))?;
        let reply = ep.setup(&payload, None)?;
        crate::setup_check::accept(ep.as_ref(), &reply, &crate::setup_check::structure(setup))?;
        session.endpoints.push(ep);
        struct_reply = Some(reply);
    } else {
        plan.push("no tube: no membrane, no structure process, no contact search".into());
    }
    let mesh: Option<TriMesh> = struct_reply.as_ref().map(|r| {
        r.mesh
            .clone()
            .unwrap_or_else(|| built.structure.as_ref().unwrap().mesh.clone())
    });
    let mut contact = match &mesh {
        Some(m) => Some(
            ContactSearch::new(
                &m.triangles,
                m.positions.len(),
                ContactParams {
                    model: match scene.contact.model {
                        crate::scene::ContactModelKey::Band => ContactModel::Band,
                        crate::scene::ContactModelKey::Paper => ContactModel::Paper,
                    },
                    penalty: scene.contact.penalty,
                    offset: scene.contact.offset,
                    // Reach of the search: twice the penetration of a particle arriving at the
                    // escape speed of the gas into vacuum, 2c0/(κ−1).
                    max_depth: ContactParams::depth_for(
                        2.0 * built.derived.sound_speed / (scene.gas.kappa - 1.0),
                        built.derived.particle_mass,
                        scene.contact.penalty,
                    ),
                    fallback: FallbackRule::ClosestFeature,
                    restitution: scene.contact.restitution,
                },
            )
            .map_err(|e| RunError::Other(format!("contact search setup: {e}")))?,
        ),
        None => None,
    };
    if let Some(c) = contact.as_mut() {
        let masses: Vec<f64> = built.fluid.particles.iter().map(|p| p.mass).collect();
        c.set_particle_masses(&masses);
        if let Some(g) = resume.as_ref().and_then(|cp| cp.contact_collider.clone()) {
            c.restore_collider(g);
        }
    }
    // The collision response needs the masses its impulse moves: 1/m of every particle, and
    // of every film node as the film lumps them (0 for the fixed ring; all 0 for a rigid film).
    let particle_inv_mass: Vec<f64> = built.fluid.particles.iter().map(|p| 1.0 / p.mass).collect();
    let node_inv_mass: Vec<f64> = match (&mesh, &built.structure) {
        (Some(m), Some(st)) if scene.structure_model() != "rigid" => {
            penalty_step::lumped_node_masses(
                &m.positions,
                &m.triangles,
                &m.fixed,
                st.material.thickness,
                st.material.density,
            )
            .into_iter()
            .map(|m| 1.0 / m)
            .collect()
        }
        (Some(m), _) => vec![0.0; m.positions.len()],
        _ => Vec::new(),
    };
    let respond = scene.contact.model == crate::scene::ContactModelKey::Band;
    let domain = match &mesh {
        Some(m) => Some(
            GasDomain::new(built.tank, &m.triangles, &build::ring_nodes(m))
                .map_err(|e| RunError::Other(format!("gas domain of the mesh: {e}")))?,
        ),
        None => None,
    };
    // The fluid reports only particles that can touch the film: the mesh box grown by a margin
    // larger than any particle travels in a step.
    let margin = 2.0 * built.derived.h;
    let mut fluid_setup = built.fluid.clone();
    if fluid_setup.mesh.is_some() {
        fluid_setup.mesh = mesh.clone();
    }
    let mut coupler_state = CouplerState::default();
    let initial_box = match (&resume, &mesh) {
        (Some(cp), _) => cp.coupler.report_box,
        (None, Some(_)) if !scene.contact.restrict_to_membrane_box => None,
        (None, Some(m)) => Some(ContactSearch::report_box(&m.positions, margin)),
        (None, None) => Some(Aabb::EMPTY),
    };
    let payload =
        protocol::codec::encode(&fluid_setup).map_err(|e| RunError::Other(e.to_string()))?;
    let fluid_reply = session.endpoints[FLUID].setup(&payload, initial_box)?;
    crate::setup_check::accept(
        session.endpoints[FLUID].as_ref(),
        &fluid_reply,
        &crate::setup_check::fluid(&fluid_setup),
    )?;
    summary.fluid_particles = fluid_reply.points;
    summary.wall_particles = fluid_reply.secondary;
    summary.stable_dt_fluid = fluid_reply.stable_dt;
    plan.extend(fluid_reply.plan.iter().map(|l| format!("fluid: {l}")));
    if let Some(r) = &struct_reply {
        summary.structure_nodes = r.points;
        summary.structure_elements = r.secondary;
        summary.stable_dt_structure = r.stable_dt;
        plan.extend(r.plan.iter().map(|l| format!("structure: {l}")));
        let m = built.derived.particle_mass;
        let eps = scene.contact.penalty;
        let mu = penalty_mu.unwrap_or(m);
        summary.stable_dt_penalty = penalty_step::stable_dt(mu, eps);
        // The penalty acts with the paper's model, or in a band the scene gives.
        let penalty_acts = !respond || scene.contact.offset > 0.0;
        if penalty_acts {
            plan.push(format!(
            "contact: penalty ε = {eps} N/m against reduced mass μ = {mu:.3e} kg (particle {m:.3e} kg, lightest film node): stable coupling dt √(μ/ε) = {:.3e} s vs dt {dt:.3e} s (ω dt = {:.2}; one-sided contact: ≤ 1 keeps an impact within 1.5 % of elastic, beyond √2 it gains without bound)",
            summary.stable_dt_penalty,
            dt * (eps / mu).sqrt()
        ));
            if dt * (eps / mu).sqrt() > penalty_step::OMEGA_DT {
                plan.push(format!(
                "contact: WARNING dt {dt:.3e} s exceeds the penalty's stable step {:.3e} s: rebounds will gain energy (lower run.dt or contact.penalty)",
                summary.stable_dt_penalty
            ));
            }
        }
        plan.push(if respond {
            format!(
                "contact: every particle whose path over a step enters the film's back (a test continuous in time against the moving film) is returned to the gas side by an impulse of restitution {} (the kinetic energy it takes becomes the particle's heat), its reaction on the film nodes; {}",
                scene.contact.restitution,
                if scene.contact.offset > 0.0 {
                    format!("a penalty band acts within {:.3e} m of the film on its gas side", scene.contact.offset)
                } else {
                    "no penalty band".to_string()
                }
            )
        } else {
            "contact: the paper's signed penalty below the film, no collision response (particles that go through the film are counted as unresolved crossings)".to_string()
        });
        plan.push(if scene.contact.restrict_to_membrane_box {
            format!(
                "contact: only particles inside the membrane's box grown by {margin:.3e} m are sent and searched"
            )
        } else {
            "contact: every particle is sent and searched (restrict_to_membrane_box = false)"
                .to_string()
        });
    }
    if !opts.visual_output {
        plan.push("output: VTK frames and plots off".into());
    }
    for line in &plan {
        if opts.progress {
            eprintln!("plan: {line}");
        }
    }
    crate::run_folder::write_plan(&opts.out_dir, &plan)?;
    summary.plan = plan;

    let mut start_step = 0u64;
    if let Some(cp) = &resume {
        let at = cp.coupler.step;
        session.endpoints[FLUID].restore(at, &cp.fluid)?;
        if let (Some(bytes), Some(_)) = (&cp.structure, session.endpoints.get(STRUCT)) {
            session.endpoints[STRUCT].restore(at, bytes)?;
        }
        coupler_state = cp.coupler.clone();
        start_step = at;
    }
    let n_eps = session.endpoints.len();
    let mut reports: Vec<StateReport> = vec![StateReport::default(); n_eps];
    for (i, ep) in session.endpoints.iter_mut().enumerate() {
        ep.initial_report(start_step, &mut reports[i])?;
    }
    let mut history = History::open(
        &opts.out_dir.join("history.csv"),
        resume.as_ref().map(|c| c.coupler.step),
    )
    .map_err(|e| RunError::Other(format!("cannot write history.csv: {e}")))?;
    history.gas = session.gas;
    summary.timing.setup_seconds = t_setup.elapsed().as_secs_f64();

    let mut forces = ContactForces::default();
    let mut inputs: Vec<StepInput> = vec![StepInput::default(); n_eps];
    let mirror = fluid_setup.mesh.is_some();
    if resume.is_none() {
        if let (Some(c), Some(_)) = (contact.as_mut(), mesh.as_ref()) {
            c.compute(
                &reports[STRUCT].positions,
                &reports[FLUID].positions,
                &reports[FLUID].ids,
                &mut forces,
            )
            .map_err(|e| RunError::Other(format!("contact search: {e}")))?;
        }
        coupler_state.mass_initial = reports.iter().map(|r| r.diagnostics.mass).sum::<f64>();
        coupler_state.energy_initial = total_energy(&reports, forces.stats.penalty_energy);
    }
    summary.mass_initial = coupler_state.mass_initial;
    summary.energy_initial = coupler_state.energy_initial;
    summary.started = true;
    let mut vtk = if opts.visual_output {
        Some(crate::vtkout::VtkOutput::new(
            &opts.out_dir,
            mesh.clone(),
            resume.as_ref().map(|c| c.coupler.step as f64 * dt),
        ))
    } else {
        None
    };
    let progress = crate::progress::Progress::new(opts.progress, start_step, steps, dt);
    let t_loop = Instant::now();
    let mut step = start_step;
    let mut report_box = initial_box;
    let mut penalty_energy;
    let mut collisions = Collisions::default();
    loop {
        // Collision response, then contact search, on the states at t_n.
        let tc = Instant::now();
        if let Some(c) = contact.as_mut() {
            let (fl, st) = reports.split_at_mut(STRUCT);
            let (fluid_r, struct_r) = (&mut fl[FLUID], &st[0]);
            match resume.as_ref().filter(|_| step == start_step) {
                // The response of this step was made before the checkpoint: apply it again.
                Some(cp) => {
                    collisions.clone_from(&cp.coupler.pending);
                    apply_collisions(&collisions, fluid_r);
                }
                None => {
                    c.respond(
                        &struct_r.positions,
                        &struct_r.velocities,
                        &node_inv_mass,
                        &mut fluid_r.positions,
                        &mut fluid_r.velocities,
                        &fluid_r.ids,
                        &particle_inv_mass,
                        respond,
                        &mut collisions,
                    )
                    .map_err(|e| RunError::Unstable {
                        step,
                        message: format!("collision response: {e}"),
                    })?;
                    coupler_state.collisions.add(&collisions.stats);
                }
            }
            c.compute(
                &reports[STRUCT].positions,
                &reports[FLUID].positions,
                &reports[FLUID].ids,
                &mut forces,
            )
            .map_err(|e| RunError::Unstable {
                step,
                message: format!("contact search: {e}"),
            })?;
            coupler_state.max_penetration = coupler_state
                .max_penetration
                .max(forces.stats.max_penetration);
            report_box = scene
                .contact
                .restrict_to_membrane_box
                .then(|| ContactSearch::report_box(&reports[STRUCT].positions, margin));
        }
        penalty_energy = forces.stats.penalty_energy;
        summary.timing.contact_seconds += tc.elapsed().as_secs_f64();

        // Outputs of the state at t_n.
        let to = Instant::now();
        let last = step == steps;
        if step % scene.run.history_every == 0 || last {
            history.row(
                step,
                step as f64 * dt,
                &reports,
                &forces,
                &collisions.stats,
                penalty_energy,
                coupler_state.energy_initial,
            );
        }
        if let Some(v) = vtk.as_mut() {
            if step == start_step
                || last
                || (scene.run.vtk_every > 0 && step % scene.run.vtk_every == 0)
            {
                let mut frames: Vec<OutputFrame> = session
                    .endpoints
                    .iter_mut()
                    .zip(&reports)
                    .map(|(ep, r)| crate::capabilities::frame(ep.as_mut(), step, r))
                    .collect::<Result<_, _>>()?;
                apply_collisions_to_frame(&collisions, &mut frames[FLUID]);
                v.write(step, step as f64 * dt, &frames)
                    .map_err(|e| RunError::Other(format!("cannot write VTK output: {e}")))?;
            }
        }
        if let Some(k) = opts.checkpoint_every {
            // Also at the last step: a finished run can be extended (`coupler resume`).
            if k > 0 && step > start_step && (step.is_multiple_of(k) || last) {
                coupler_state.step = step;
                coupler_state.report_box = report_box;
                coupler_state.pending.clone_from(&collisions);
                write_checkpoint(
                    &opts.out_dir,
                    scene_source,
                    scene_file,
                    opts,
                    structure_command.clone(),
                    &coupler_state,
                    contact.as_ref(),
                    &mut session.endpoints,
                    step,
                )?;
                history.flush();
            }
        }
        summary.timing.output_seconds += to.elapsed().as_secs_f64();
        summary.steps = step;
        summary.t_end = step as f64 * dt;
        session.reports.clone_from(&reports);
        session.penalty_energy = penalty_energy;
        summary.max_penetration = coupler_state.max_penetration;
        summary.collisions = coupler_state.collisions.returned;
        summary.unresolved_crossings = coupler_state.collisions.unresolved;
        let fd = &reports[FLUID].diagnostics;
        coupler_state.fluid_substeps_max = coupler_state.fluid_substeps_max.max(fd.substeps as u64);
        summary.fluid_substeps_max = coupler_state.fluid_substeps_max;
        summary.fluid_retried_steps = fd.retried_steps as u64;
        // A scene without a membrane has no structure report.
        if let Some(r) = reports.get(STRUCT) {
            let sd = &r.diagnostics;
            coupler_state.self_contacts_max =
                coupler_state.self_contacts_max.max(sd.self_contacts as u64);
            if sd.self_contact_closest > 0.0 {
                let c = &mut coupler_state.self_contact_closest;
                *c = if *c > 0.0 {
                    c.min(sd.self_contact_closest)
                } else {
                    sd.self_contact_closest
                };
            }
        }
        summary.self_contacts_max = coupler_state.self_contacts_max;
        summary.self_contact_closest = coupler_state.self_contact_closest;
        guard(step, &reports, penalty_energy, coupler_state.energy_initial)?;
        if last {
            break;
        }
        if interrupted() {
            return Err(RunError::Interrupted { step });
        }

        // Hand the forces over; both participants advance concurrently.
        let flags_now = if step + 1 == steps { flags::FINAL } else { 0 };
        {
            let (fl, rest) = inputs.split_at_mut(1);
            let fin = &mut fl[0];
            fin.clear();
            fin.step = step;
            fin.time = step as f64 * dt;
            fin.dt = dt;
            fin.flags = flags_now;
            fin.force_ids.extend_from_slice(&forces.particle_ids);
            fin.forces.extend_from_slice(&forces.particle_forces);
            fin.report_box = report_box;
            fin.set_ids.extend_from_slice(&collisions.ids);
            fin.set_positions.extend_from_slice(&collisions.positions);
            fin.set_velocities.extend_from_slice(&collisions.velocities);
            fin.set_heat.extend_from_slice(&collisions.heat);
            if mirror {
                fin.mesh_positions
                    .extend_from_slice(&reports[STRUCT].positions);
            }
            if let Some(sin) = rest.first_mut() {
                sin.clear();
                sin.step = step;
                sin.time = step as f64 * dt;
                sin.dt = dt;
                sin.flags = flags_now;
                // The penalty's reactions and the collision impulses' (as forces of the step).
                sin.forces.extend_from_slice(&forces.node_forces);
                if !collisions.ids.is_empty() {
                    for (f, j) in sin.forces.iter_mut().zip(&collisions.node_impulses) {
                        for k in 0..3 {
                            f[k] += j[k] / dt;
                        }
                    }
                }
            }
        }
        let tx = Instant::now();
        // The structure first: a fluid on the coupler's CPU (run.co_locate) may take the CPU
        // as soon as it is told, and the structure would then wait for it.
        for (i, ep) in session.endpoints.iter_mut().enumerate().rev() {
            ep.start_step(&inputs[i])?;
        }
        for (i, ep) in session.endpoints.iter_mut().enumerate() {
            ep.finish_step(step + 1, &mut reports[i])?;
        }
        let waited = tx.elapsed().as_secs_f64();
        let fs = reports[FLUID].compute_seconds;
        let ss = reports
            .get(STRUCT)
            .map(|r| r.compute_seconds)
            .unwrap_or(0.0);
        summary.timing.fluid_seconds += fs;
        summary.timing.structure_seconds += ss;
        let busy = match opts.mode {
            Mode::Processes => fs.max(ss),
            Mode::InProcess => fs + ss,
        };
        summary.timing.exchange_seconds += (waited - busy).max(0.0);
        step += 1;
        progress.set(step);
    }
    progress.finish();
    summary.timing.loop_seconds = t_loop.elapsed().as_secs_f64();
    history.flush();

    // Final audit.
    summary.mass_final = reports.iter().map(|r| r.diagnostics.mass).sum::<f64>();
    summary.energy_final = total_energy(&reports, penalty_energy);
    summary.energy_drift =
        crate::audit::drift(summary.energy_final, &reports, summary.energy_initial);
    (summary.damping_loss, summary.pressure_work) = crate::audit::flows(&reports);
    summary.max_penetration = coupler_state.max_penetration;
    summary.collisions = coupler_state.collisions.returned;
    summary.unresolved_crossings = coupler_state.collisions.unresolved;
    session.gas.finish(
        summary,
        &reports[FLUID].diagnostics,
        reports.get(STRUCT).map(|r| &r.diagnostics),
    );
    // The response of the last step is the fluid's next step's input: the state as it stands
    // has it applied.
    let mut frame = session.endpoints[FLUID].output_frame(step)?;
    apply_collisions_to_frame(&collisions, &mut frame);
    // A particle behind the film but still under penalty force is being pushed back (its depth
    // is in max_penetration); leaked are the particles outside the gas domain with no force
    // holding them.
    let mut outside = 0u64;
    let mut in_contact = vec![false; frame.positions.len()];
    for &id in &forces.particle_ids {
        if let Some(c) = in_contact.get_mut(id as usize) {
            *c = true;
        }
    }
    // The gas mass in the domain: Σ m_i of the particles not leaked, in particle order, as
    // the initial gas mass is summed (equal bits when none left).
    let gas_mass = |i: usize| fluid_setup.particles.get(i).map_or(0.0, |p| p.mass);
    summary.gas_mass_initial = (0..fluid_setup.particles.len()).map(gas_mass).sum();
    let mut mass_in = 0.0;
    for (i, p) in frame.positions.iter().enumerate() {
        let inside = match &domain {
            Some(d) => d
                .contains(&reports[STRUCT].positions, *p)
                .map_err(|e| RunError::Other(format!("leak test: {e}")))?,
            None => built.tank.contains(*p),
        };
        if !inside {
            if in_contact[i] {
                summary.penetrating_particles += 1;
            } else {
                outside += 1;
                continue;
            }
        }
        mass_in += gas_mass(i);
    }
    summary.leaked_particles = outside;
    summary.gas_mass_in_domain = mass_in;
    let mut held = Vec::new();
    for (i, ep) in session.endpoints.iter_mut().enumerate() {
        held.push(final_parts(ep.as_mut(), step, i != FLUID)?);
    }
    let parts: Vec<FinalState> = (0..reports.len())
        .map(|i| FinalState {
            report: &reports[i],
            frame: if i == FLUID {
                Some(&frame)
            } else {
                held[i].0.as_ref()
            },
            checkpoint: held[i].1.as_deref(),
        })
        .collect();
    summary.state_hash = state_hash(&parts);
    session.history = Some(history);
    Ok(())
}

/// Applies a collision response to the fluid's report (the particles it lists that the report
/// holds get their new state).
fn apply_collisions(c: &Collisions, fluid: &mut StateReport) {
    for (k, &id) in c.ids.iter().enumerate() {
        if let Ok(i) = fluid.ids.binary_search(&id) {
            fluid.positions[i] = c.positions[k];
            fluid.velocities[i] = c.velocities[k];
        }
    }
}

/// Applies a collision response to a fluid output frame (positions and the velocity field):
/// the state the fluid takes at the start of its next step.
fn apply_collisions_to_frame(c: &Collisions, frame: &mut OutputFrame) {
    if c.ids.is_empty() {
        return;
    }
    let vel = frame
        .point_fields
        .iter_mut()
        .find(|f| f.name == "velocity" && f.components == 3);
    let mut vel = vel.map(|f| &mut f.values);
    for (k, &id) in c.ids.iter().enumerate() {
        let i = id as usize;
        if let Some(p) = frame.positions.get_mut(i) {
            *p = c.positions[k];
        }
        if let Some(v) = vel.as_mut() {
            if let Some(s) = v.get_mut(3 * i..3 * i + 3) {
                s.copy_from_slice(&c.velocities[k]);
            }
        }
    }
}

/// Total energy: gas internal + gas kinetic + membrane strain + membrane kinetic + penalty.
fn total_energy(reports: &[StateReport], penalty: f64) -> f64 {
    reports
        .iter()
        .map(|r| {
            r.diagnostics.internal_energy
                + r.diagnostics.kinetic_energy
                + r.diagnostics.strain_energy
        })
        .sum::<f64>()
        + penalty
}

/// The coupler's own stability guard: NaN anywhere in the audit quantities.
fn guard(step: u64, reports: &[StateReport], penalty: f64, e0: f64) -> Result<(), RunError> {
    let e = total_energy(reports, penalty);
    if !e.is_finite() {
        return Err(RunError::Unstable {
            step,
            message: "total energy is not finite".into(),
        });
    }
    if e0 > 0.0 && e > 10.0 * e0 {
        return Err(RunError::Unstable {
            step,
            message: format!(
                "total energy grew to {:.3}× its initial value (penalty energy {penalty:.3e} J): reduce run.dt or contact.penalty (the derived penalty follows run.dt)",
                e / e0
            ),
        });
    }
    Ok(())
}

/// What a participant holds at the end of a run, for [`state_hash`]: its last report, its
/// output frame (capability "output") and its checkpoint (capability "checkpoint").
pub struct FinalState<'a> {
    pub report: &'a StateReport,
    pub frame: Option<&'a OutputFrame>,
    pub checkpoint: Option<&'a [u8]>,
}

/// Fetches what [`FinalState`] holds of participant `ep` beside its report (the frame only
/// if `frame`: the caller may have it already).
fn final_parts(
    ep: &mut dyn Endpoint,
    step: u64,
    frame: bool,
) -> Result<(Option<OutputFrame>, Option<Vec<u8>>), RunError> {
    let caps = ep.capabilities();
    let frame = match frame && caps.iter().any(|c| c == "output") {
        true => Some(ep.output_frame(step)?),
        false => None,
    };
    let checkpoint = match caps.iter().any(|c| c == "checkpoint") {
        true => ep.checkpoint(step)?,
        false => None,
    };
    Ok((frame, checkpoint))
}

/// FNV-1a over the bits of the whole final state the participants hold, one after the other:
/// the report (positions, velocities and ids of the reported points, diagnostics), the output
/// frame (every point's position, the fixed points, every point and cell field: for the gas
/// the velocity, density, internal energy and smoothing length of every particle, inside the
/// contact box or not) and the checkpoint's bytes (the state a resume continues from: what
/// the frame does not show, such as the rates of the last evaluation). Two runs with the same
/// hash ended in the same state, bit for bit.
pub fn state_hash(parts: &[FinalState]) -> String {
    let mut h = Fnv(0xcbf29ce484222325);
    for p in parts {
        let r = p.report;
        h.points(&r.positions);
        h.points(&r.velocities);
        h.len(r.ids.len());
        r.ids.iter().for_each(|&i| h.bytes(&i.to_le_bytes()));
        diagnostics_values(&r.diagnostics)
            .into_iter()
            .for_each(|v| h.f64(v));
        if let Some(f) = p.frame {
            h.points(&f.positions);
            h.points(&f.fixed_points);
            for field in f.point_fields.iter().chain(&f.cell_fields) {
                h.len(field.name.len());
                h.bytes(field.name.as_bytes());
                h.bytes(&[field.components]);
                h.len(field.values.len());
                field.values.iter().for_each(|&v| h.f64(v));
            }
        }
        if let Some(c) = p.checkpoint {
            h.len(c.len());
            h.bytes(c);
        }
    }
    format!("{:016x}", h.0)
}

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }

    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_bits().to_le_bytes());
    }

    /// A length before a sequence: [a] then [b] differs from [a, b] then [].
    fn len(&mut self, n: usize) {
        self.bytes(&(n as u64).to_le_bytes());
    }

    fn points(&mut self, points: &[[f64; 3]]) {
        self.len(points.len());
        points.iter().flatten().for_each(|&v| self.f64(v));
    }
}

fn diagnostics_values(d: &Diagnostics) -> Vec<f64> {
    let mut v = vec![
        d.mass,
        d.internal_energy,
        d.kinetic_energy,
        d.strain_energy,
        d.external_work,
        d.pressure_mean,
        d.pressure_min,
        d.pressure_max,
        d.number_density_mean,
        d.tracked_pressure,
        d.tracked_number_density,
        d.enclosed_volume,
    ];
    v.extend_from_slice(&d.momentum);
    v.extend_from_slice(&d.external_force);
    v
}

fn prepare_out_dir(dir: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        RunError::Other(format!(
            "cannot create the output folder {}: {e}",
            dir.display()
        ))
    })?;
    let probe = dir.join(".write-test");
    std::fs::write(&probe, b"ok").map_err(|e| {
        RunError::Other(format!(
            "the output folder {} is not writable: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn write_checkpoint(
    dir: &Path,
    scene_source: &str,
    scene_file: &str,
    opts: &RunOptions,
    structure_command: Option<String>,
    state: &CouplerState,
    contact: Option<&ContactSearch>,
    endpoints: &mut [Box<dyn Endpoint>],
    step: u64,
) -> Result<(), RunError> {
    let fluid = endpoints[FLUID]
        .checkpoint(step)?
        .ok_or_else(|| RunError::Other("the fluid participant cannot write checkpoints".into()))?;
    let structure = match endpoints.get_mut(STRUCT) {
        Some(ep) => Some(ep.checkpoint(step)?.ok_or_else(|| {
            RunError::Other(format!(
                "the structure participant ({}) does not support checkpoints (capability 'checkpoint')",
                ep.solver()
            ))
        })?),
        None => None,
    };
    let cp = Checkpoint {
        protocol_version: protocol::PROTOCOL_VERSION,
        scene_source: scene_source.to_string(),
        scene_file: scene_file.to_string(),
        in_process: opts.mode == Mode::InProcess,
        structure_command,
        coupler: state.clone(),
        contact_collider: contact.map(|c| c.collider().clone()),
        fluid,
        structure,
    };
    let bytes = protocol::codec::encode(&cp).map_err(|e| RunError::Other(e.to_string()))?;
    let tmp = dir.join(".checkpoint.bin.tmp");
    std::fs::write(&tmp, &bytes)
        .and_then(|_| std::fs::rename(&tmp, dir.join("checkpoint.bin")))
        .map_err(|e| RunError::Other(format!("cannot write checkpoint in {}: {e}", dir.display())))
}

/// Read the checkpoint of a run folder.
pub fn read_checkpoint(dir: &Path) -> Result<Checkpoint, String> {
    let path = dir.join("checkpoint.bin");
    let bytes = std::fs::read(&path).map_err(|e| {
        format!(
            "{}: no checkpoint to resume from ({e}); run with --checkpoint-every K first",
            path.display()
        )
    })?;
    let cp: Checkpoint = protocol::codec::decode(&bytes)
        .map_err(|e| format!("{}: damaged checkpoint: {e}", path.display()))?;
    if cp.protocol_version != protocol::PROTOCOL_VERSION {
        return Err(format!(
            "{}: written by protocol version {}, this coupler speaks {}",
            path.display(),
            cp.protocol_version,
            protocol::PROTOCOL_VERSION
        ));
    }
    Ok(cp)
}
