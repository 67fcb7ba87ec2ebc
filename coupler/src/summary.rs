//! `summary.json`: written at the end of every run, also a failed one (docs/outputs.md).

use serde::Serialize;

#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Timing {
    pub fluid_seconds: f64,
    pub structure_seconds: f64,
    pub contact_seconds: f64,
    /// Time the coupler spent moving data and waiting on the exchange beyond the slower
    /// participant's compute time of each step.
    pub exchange_seconds: f64,
    /// Time writing history, VTK and checkpoints.
    pub output_seconds: f64,
    /// Time to launch and set up the participants.
    pub setup_seconds: f64,
    /// Wall time of the step loop.
    pub loop_seconds: f64,
}

#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Summary {
    pub status: String,
    pub message: String,
    pub scene: String,
    /// "processes" or "in-process".
    pub mode: String,
    pub fluid_solver: String,
    pub structure_solver: String,
    pub steps: u64,
    pub dt: f64,
    pub t_end: f64,
    pub wall_seconds: f64,
    pub timing: Timing,
    pub fluid_particles: u64,
    pub wall_particles: u64,
    pub structure_nodes: u64,
    pub structure_elements: u64,
    pub mass_initial: f64,
    pub mass_final: f64,
    pub energy_initial: f64,
    pub energy_final: f64,
    /// The audited drift (energy_final + damping_loss − pressure_work − energy_initial) /
    /// energy_initial (`audit`).
    pub energy_drift: f64,
    /// Energy removed by damping over the run, Σ of the participants' `damping_loss` [J] (≥ 0).
    pub damping_loss: f64,
    /// Work of a pressure load that is not part of the gas over the run, Σ `pressure_work` [J].
    pub pressure_work: f64,
    /// Fluid particles outside the closed gas domain (tank ∪ capped tube, by generalised
    /// winding number) at the end with no penalty force holding them.
    pub leaked_particles: u64,
    /// Particles behind the film at the end but under penalty force (being pushed back).
    pub penetrating_particles: u64,
    /// Gas mass of the scene's particles [kg] (`mass_initial` also counts the film's), and the
    /// part of it inside the closed gas domain at the end (particles inside it, or behind the
    /// film and held by its penalty: all but the leaked ones), summed in the same order: the
    /// two are the same bits when no gas left the domain.
    pub gas_mass_initial: f64,
    pub gas_mass_in_domain: f64,
    pub max_penetration: f64,
    /// Collision response over the run (`contact::collide`): particles whose path entered the
    /// film's back and were returned to the gas side, and those left behind it (0 in a sound
    /// run; with the paper's contact, every particle that went through the film).
    pub collisions: u64,
    pub unresolved_crossings: u64,
    /// Most sub-steps the fluid took in one coupling step, and the coupling steps it took
    /// again with more sub-steps after an attempt failed (its retry), over the run.
    pub fluid_substeps_max: u64,
    pub fluid_retried_steps: u64,
    /// Film self-contact over the run (`film.self_contact`): most node–triangle pairs closer
    /// than the gap at once, and the smallest distance of such a pair [m] (both 0: none).
    pub self_contacts_max: u64,
    pub self_contact_closest: f64,
    /// Mean gas pressure at the end, (κ − 1) U_int / V_gas [Pa], with V_gas the tank and the
    /// tube's enclosed volume then (`pressure` module): what the estimates predict.
    pub mean_pressure_final: f64,
    /// Mass-weighted mean Σ m p / Σ m at the end [Pa] (leans to the dense gas of the tank).
    pub mean_pressure_mass_weighted: f64,
    /// V_gas at the end [m³].
    pub gas_volume_final: f64,
    /// Closed-form estimates (adiabatic, isothermal) for V_gas at the end [Pa].
    pub p_adiabatic: f64,
    pub p_isothermal: f64,
    /// The same estimates for the tube's initial volume [Pa].
    pub p_adiabatic_initial_volume: f64,
    pub p_isothermal_initial_volume: f64,
    pub tube_volume: f64,
    pub tank_volume: f64,
    /// Stable steps predicted by each participant and the penalty oscillator, vs dt (the
    /// penalty's √(μ/ε), μ the reduced mass against the lightest film node:
    /// `contact::penalty_step`).
    pub stable_dt_fluid: f64,
    pub stable_dt_structure: f64,
    pub stable_dt_penalty: f64,
    /// The run plan: what is on, what is skipped and why.
    pub plan: Vec<String>,
    /// Fingerprint of the whole final state both participants hold (reports, output frames and
    /// checkpoints, [`crate::run::state_hash`]), to compare runs bit for bit.
    pub state_hash: String,
    /// Version of the coupler and of the exchange protocol it speaks.
    pub coupler_version: String,
    pub protocol_version: u32,
    /// The structure command run in place of `struct-proc` (empty: the bundled model).
    pub structure_command: String,
    /// Capabilities each participant announced in its Hello.
    pub fluid_capabilities: Vec<String>,
    pub structure_capabilities: Vec<String>,
    /// The step loop began (false: the run stopped at setup; nothing was audited).
    #[serde(skip)]
    pub started: bool,
}

impl Summary {
    /// Write atomically (temporary file + rename) so that a reader never sees half a file.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        let tmp = dir.join(".summary.json.tmp");
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(tmp, dir.join("summary.json"))
    }
}
