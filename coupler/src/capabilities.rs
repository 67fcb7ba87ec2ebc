//! What the coupler asks of a participant's capabilities (`protocol::participant::capability`):
//! a run that needs one the participant did not announce is refused at setup, before step 0,
//! naming the solver; an optional one that is missing changes what the coupler asks for.

use crate::driver::{Endpoint, RunError};
use protocol::participant::{capability, Field, OutputFrame, StateReport};

/// Whether `ep` announced `name` in its Hello.
pub fn has(ep: &dyn Endpoint, name: &str) -> bool {
    ep.capabilities().iter().any(|c| c == name)
}

/// Refuses `ep` unless it announced every capability of `needed` ((name, what needs it)).
pub fn require(ep: &dyn Endpoint, needed: &[(&str, &str)]) -> Result<(), RunError> {
    match needed.iter().find(|(name, _)| !has(ep, name)) {
        None => Ok(()),
        Some((name, why)) => Err(RunError::Setup {
            role: ep.role(),
            solver: Some(ep.solver()),
            message: format!(
                "{why} needs the capability \"{name}\", which this participant does not announce (it announces: {})",
                match ep.capabilities() {
                    c if c.is_empty() => "none".to_string(),
                    c => c.join(", "),
                }
            ),
        }),
    }
}

/// The capabilities a run needs of every participant (`checkpoints`: the run writes or
/// resumes from checkpoints).
pub fn needed_by_all(checkpoints: bool) -> Vec<(&'static str, &'static str)> {
    if checkpoints {
        vec![(
            capability::CHECKPOINT,
            "a run with checkpoints (--checkpoint-every, coupler resume)",
        )]
    } else {
        Vec::new()
    }
}

/// What a run needs of the fluid: [`needed_by_all`], its output frames (the final leak count
/// reads every particle's position from one) and, with the membrane-side boundary (`mirror`),
/// "mesh-boundary".
pub fn fluid_needs(checkpoints: bool, mirror: bool) -> Vec<(&'static str, &'static str)> {
    let mut v = needed_by_all(checkpoints);
    v.push((
        capability::OUTPUT,
        "the final leak count (every particle's position)",
    ));
    if mirror {
        v.push((
            capability::MESH_BOUNDARY,
            "sph.membrane_boundary = \"mirror\"",
        ));
    }
    v
}

/// The output frame of `ep` at `step`: its own (capability "output"), or else the positions
/// and velocities of its last `report`.
pub fn frame(
    ep: &mut dyn Endpoint,
    step: u64,
    report: &StateReport,
) -> Result<OutputFrame, RunError> {
    if has(ep, capability::OUTPUT) {
        return ep.output_frame(step);
    }
    Ok(OutputFrame {
        step: report.step,
        time: report.time,
        positions: report.positions.clone(),
        point_fields: vec![Field {
            name: "velocity".into(),
            components: 3,
            values: report.velocities.iter().flatten().copied().collect(),
        }],
        ..Default::default()
    })
}
