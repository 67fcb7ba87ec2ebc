//! The participant side of the protocol, independent of any transport.
//!
//! A solver implements [`Participant`]. The coupler drives it through the same sequence whether
//! it runs in-process (the trait called directly) or in its own process (the transport carries
//! the same values over iceoryx2), which is what makes the two modes bit-identical.
//!
//! Step sequence for step n (t_n = n·dt), seen by one participant:
//!
//! 1. after [`Participant::setup`] (n = 0) or after an advance: [`Participant::report`] fills a
//!    [`StateReport`] with its state at t_n (positions, velocities, diagnostics);
//! 2. the coupler runs the contact search on both reports and sends a [`StepInput`] holding the
//!    penalty forces F_n computed at t_n;
//! 3. [`Participant::advance`] applies them as one impulse at t_n (v ← v + F_n Δt/m) and then
//!    integrates its own dynamics to t_{n+1}; both participants do this concurrently.
//!
//! The whole contract (forces, energy book-keeping, setup fields, the checks of the setup
//! reply, capabilities, option keys, errors) is [`crate::contract`].

use crate::geometry::{Aabb, TriMesh};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Error raised by a participant; travels to the coupler as a message before it gives up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[non_exhaustive]
pub enum ParticipantError {
    /// The setup is not acceptable (out of range, inconsistent, unsupported).
    #[error("invalid setup: {0}")]
    Setup(String),
    /// A stability guard stopped the integration (NaN, ρ ≤ 0, CFL violated, …).
    #[error("unstable at step {step}: {message}")]
    Unstable { step: u64, message: String },
    /// The input of a step is inconsistent (wrong length, wrong step index).
    #[error("bad step input at step {step}: {message}")]
    Input { step: u64, message: String },
    /// Anything else.
    #[error("{0}")]
    Other(String),
}

impl ParticipantError {
    /// The error without its step number, for a message that names the step once itself (the
    /// coupler's "… at step n: unstable: …"; the step of an error is the coupler's, the step
    /// whose exchange failed).
    pub fn without_step(&self) -> String {
        match self {
            ParticipantError::Setup(m) => format!("invalid setup: {m}"),
            ParticipantError::Unstable { message, .. } => format!("unstable: {message}"),
            ParticipantError::Input { message, .. } => format!("bad step input: {message}"),
            ParticipantError::Other(m) => m.clone(),
        }
    }
}

/// What a participant tells the coupler after setup.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SetupReply {
    /// Number of moving points it reports each step (fluid particles, structure nodes).
    pub points: u64,
    /// Fluid: fixed wall particles; structure: elements.
    pub secondary: u64,
    /// Largest stable time step of the participant alone [s] (informational; the participant
    /// sub-cycles or refuses if the coupling step exceeds it). Finite and > 0.
    pub stable_dt: f64,
    /// Sub-steps per coupling step it will take (≥ 1).
    pub substeps: u32,
    /// Structure: the mesh it simulates, required (the coupler's contact search uses it): the
    /// sent nodes, triangles and fixed nodes (positions may differ). Fluid: None.
    pub mesh: Option<TriMesh>,
    /// Lines for the run plan (what is on, what is skipped and why).
    pub plan: Vec<String>,
    /// Diagnostics of the initial state: finite, with the accumulated `external_work`,
    /// `damping_loss` and `pressure_work` 0.
    pub initial: Diagnostics,
}

/// Diagnostics reported with every state. One layout for both roles; a field that does not
/// apply to a role stays 0. `#[repr(C)]` so that it travels in the zero-copy header.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[repr(C)]
pub struct Diagnostics {
    /// Total mass [kg].
    pub mass: f64,
    /// Total linear momentum [kg m/s].
    pub momentum: [f64; 3],
    /// Gas internal energy Σ m e [J].
    pub internal_energy: f64,
    /// Kinetic energy Σ ½ m v² [J].
    pub kinetic_energy: f64,
    /// Membrane strain energy [J].
    pub strain_energy: f64,
    /// Total coupler force received over the last step [N] (the reaction a rigid model reports).
    pub external_force: [f64; 3],
    /// Work of the coupler's forces, accumulated from t = 0 [J]: the kinetic energy their
    /// impulses added, Σ (F·v Δt + |F Δt|²/(2m)) with v the velocity before the impulse.
    pub external_work: f64,
    /// Energy removed by damping, accumulated from t = 0 [J], ≥ 0 (a loss is positive; the
    /// coupler's energy audit credits it). Heating by artificial viscosity is internal energy,
    /// not a loss.
    pub damping_loss: f64,
    /// Work of a pressure load that is not part of the gas (constant or control-volume
    /// model), accumulated from t = 0 [J] (the coupler's energy audit debits it).
    pub pressure_work: f64,
    /// Mass-weighted mean pressure, min and max [Pa].
    pub pressure_mean: f64,
    pub pressure_min: f64,
    pub pressure_max: f64,
    /// Particle number density Σ_j W_ij: mean, min, max [1/m³].
    pub number_density_mean: f64,
    pub number_density_min: f64,
    pub number_density_max: f64,
    /// Neighbour count: mean, min, max.
    pub neighbours_mean: f64,
    pub neighbours_min: f64,
    pub neighbours_max: f64,
    /// Smoothing length range [m].
    pub h_min: f64,
    pub h_max: f64,
    /// Entropy function A = p/ρ^κ relative to its initial value: min and max over particles.
    pub entropy_ratio_min: f64,
    pub entropy_ratio_max: f64,
    /// The tracked particle of the paper's figures: pressure [Pa], number density [1/m³],
    /// position [m].
    pub tracked_pressure: f64,
    pub tracked_number_density: f64,
    pub tracked_position: [f64; 3],
    /// Wrinkle model element counts.
    pub taut: f64,
    pub wrinkled: f64,
    pub slack: f64,
    /// Volume enclosed by the membrane (with its open end capped) [m³].
    pub enclosed_volume: f64,
    /// Largest membrane principal stress [Pa].
    pub stress_max: f64,
    /// Sub-steps the participant took within its last coupling step (0: not reported).
    pub substeps: f64,
    /// Coupling steps the participant took again so far: a step that failed was restored and
    /// redone with more sub-steps (0: none, or not reported).
    pub retried_steps: f64,
    /// Film self-contact: node–triangle pairs closer than the contact gap at the last
    /// evaluation, and the smallest such distance [m] (both 0: none, or no self-contact).
    pub self_contacts: f64,
    pub self_contact_closest: f64,
}

/// State reported at t_n. Buffers are reused from step to step (no allocation in the loop).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StateReport {
    pub step: u64,
    pub time: f64,
    /// Positions of the reported points [m].
    pub positions: Vec<[f64; 3]>,
    /// Velocities of the reported points [m/s].
    pub velocities: Vec<[f64; 3]>,
    /// Fluid: global indices of the reported particles (only those inside the requested
    /// contact box); empty for the structure, which reports every node in order.
    pub ids: Vec<u32>,
    pub diagnostics: Diagnostics,
    /// Seconds the participant spent computing this state (advance + report). Filled by the
    /// driver (in-process) or the SDK (remote), not by the solver; timing only, never compared.
    pub compute_seconds: f64,
}

impl StateReport {
    pub fn clear(&mut self) {
        self.positions.clear();
        self.velocities.clear();
        self.ids.clear();
    }
}

/// The capabilities a participant may announce in its Hello ([`Participant::capabilities`]).
/// The coupler ignores names it does not know, so a participant may announce more.
pub mod capability {
    /// [`super::Participant::checkpoint`] and [`super::Participant::restore`] work: needed by
    /// `coupler run --checkpoint-every K` and `coupler resume` (refused at setup without it).
    pub const CHECKPOINT: &str = "checkpoint";
    /// [`super::Participant::output_frame`] gives fields for ParaView. Without it the coupler
    /// never asks for a frame and writes the reported positions and velocities instead.
    pub const OUTPUT: &str = "output";
    /// Fluid only: the participant builds its membrane-side boundary from
    /// [`super::StepInput::mesh_positions`] (scene `sph.membrane_boundary = "mirror"`, refused
    /// at setup without it). A structure participant never needs it.
    pub const MESH_BOUNDARY: &str = "mesh-boundary";
    /// Every capability the coupler knows.
    pub const ALL: [&str; 3] = [CHECKPOINT, OUTPUT, MESH_BOUNDARY];
}

/// Flags of a [`StepInput`].
pub mod flags {
    /// Reserved: an output frame will be asked for after this step (not set by this coupler,
    /// which asks with a request instead).
    pub const OUTPUT_NEXT: u32 = 1;
    /// This is the last step of the run (informational: the physics must not change with it,
    /// since a finished run can be extended from its last checkpoint).
    pub const FINAL: u32 = 2;
}

/// The coupler's input for the step [t_n, t_{n+1}).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepInput {
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub flags: u32,
    /// Penalty forces [N] computed at t_n, applied as one impulse F Δt at t_n. Structure: one
    /// per node, in node order. Fluid: one per entry of `force_ids`.
    pub forces: Vec<[f64; 3]>,
    /// Fluid only: global particle indices the forces act on (sparse: only particles in contact).
    pub force_ids: Vec<u32>,
    /// Fluid only, when the membrane-side boundary treatment is on: the membrane node positions
    /// at t_n (topology came with the setup).
    pub mesh_positions: Vec<[f64; 3]>,
    /// Fluid only: report only particles inside this box next time (None: report all).
    pub report_box: Option<Aabb>,
    /// Fluid only: the coupler's collision response at t_n (see `docs/physics.md`, "Contact"):
    /// particle `set_ids[k]` takes the position `set_positions[k]` and the velocity
    /// `set_velocities[k]`, and gains the specific internal energy `set_heat[k]` [J/kg], before
    /// the step's impulse. The coupler found its path over the previous step entering the
    /// film's back and returned it to the gas side with an impulse whose reaction is in the
    /// structure's `forces` of this step; an inelastic impact's lost kinetic energy is the heat.
    /// The energy this adds (kinetic + m·heat) counts as external work.
    pub set_ids: Vec<u32>,
    pub set_positions: Vec<[f64; 3]>,
    pub set_velocities: Vec<[f64; 3]>,
    pub set_heat: Vec<f64>,
}

impl StepInput {
    /// Structure: one force per node, `nodes` of them; otherwise the [`ParticipantError::Input`]
    /// a participant answers with (an SDK checks this before handing the forces to a solver in
    /// another language, which would read past their end).
    pub fn check_node_forces(&self, nodes: usize) -> Result<(), ParticipantError> {
        if self.forces.len() == nodes {
            return Ok(());
        }
        Err(ParticipantError::Input {
            step: self.step,
            message: format!(
                "{} forces received for {nodes} nodes (one per node expected)",
                self.forces.len()
            ),
        })
    }

    pub fn clear(&mut self) {
        self.forces.clear();
        self.force_ids.clear();
        self.mesh_positions.clear();
        self.set_ids.clear();
        self.set_positions.clear();
        self.set_velocities.clear();
        self.set_heat.clear();
    }
}

/// One field of an output frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    pub name: String,
    /// Components per point/cell (1 scalar, 3 vector).
    pub components: u8,
    pub values: Vec<f64>,
}

/// Full fields for visualisation, produced at output steps.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OutputFrame {
    pub step: u64,
    pub time: f64,
    /// Point positions (all particles, or all nodes).
    pub positions: Vec<[f64; 3]>,
    /// Fluid: wall particle positions (first frame only; they never move). Empty otherwise.
    pub fixed_points: Vec<[f64; 3]>,
    pub point_fields: Vec<Field>,
    /// Structure: per-element fields (stress, strain, wrinkle state).
    pub cell_fields: Vec<Field>,
}

/// A solver taking part in the co-simulation. See the module documentation for the sequence.
pub trait Participant {
    /// The participant's part of the scene (decoded from bincode bytes by the transport).
    type Setup: Serialize + serde::de::DeserializeOwned;

    fn role(&self) -> crate::Role;
    /// Name and version of the solver, e.g. `"struct-proc membrane 0.1.0"`.
    fn solver_name(&self) -> String;
    /// Optional features, names of [`capability`]: `"checkpoint"`, `"output"`,
    /// `"mesh-boundary"` (fluid only).
    fn capabilities(&self) -> Vec<String> {
        Vec::new()
    }
    /// Build the initial state. `report_box` (fluid) limits the first report.
    fn setup(&mut self, setup: Self::Setup) -> Result<SetupReply, ParticipantError>;
    /// Fill `out` with the state at the current time (called once after setup and once after
    /// every advance). `report_box`: report only points inside (fluid).
    fn report(&mut self, report_box: Option<&Aabb>, out: &mut StateReport);
    /// Integrate over one coupling step: apply `input.forces` as one impulse at the start of the
    /// step (v ← v + F Δt/m on the free nodes), then the participant's own dynamics to t_{n+1}.
    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError>;
    /// Full fields of the current state.
    fn output_frame(&self) -> OutputFrame;
    /// Complete state as bytes, for checkpoints (None: not supported).
    fn checkpoint(&self) -> Option<Vec<u8>> {
        None
    }
    /// Restore a state written by [`Participant::checkpoint`] (after setup with the same setup).
    fn restore(&mut self, _bytes: &[u8]) -> Result<(), ParticipantError> {
        Err(ParticipantError::Other(
            "this participant does not support checkpoints".into(),
        ))
    }
}
