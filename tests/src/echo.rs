//! The echo model of the scripted participant: a set of points that moves exactly by the
//! forces it receives (p ← p + f·dt), so that a test can predict every bit of every state it
//! receives and check that the transport delivered both directions intact.

use protocol::codec;
use protocol::geometry::Aabb;
use protocol::participant::{Field, OutputFrame, ParticipantError, StateReport, StepInput};
use protocol::Role;
use serde::{Deserialize, Serialize};

/// The setup the test-side coupler sends to a scripted participant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScriptSetup {
    /// Number of points.
    pub points: u64,
    /// Coupling time step [s].
    pub dt: f64,
}

/// Deterministic initial position of point `i` (distinct, non-trivial bit patterns).
pub fn initial_position(i: usize) -> [f64; 3] {
    let x = i as f64;
    [0.5 * x + 0.1, -x / 3.0, 1.0 / (x + 1.0)]
}

/// Deterministic velocity of point `i`.
pub fn initial_velocity(i: usize) -> [f64; 3] {
    let x = i as f64;
    [1e-3 * x, -2e-3 * x, std::f64::consts::PI * x]
}

/// A deterministic force on point `i` at `step`, for tests.
pub fn test_force(i: usize, step: u64) -> [f64; 3] {
    let x = i as f64 + 1.0;
    let s = step as f64 + 1.0;
    [x.sqrt() / s, -x * s * 1e-3, (x * s).sin()]
}

/// The state of the echo model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EchoModel {
    pub role: Role,
    pub step: u64,
    pub time: f64,
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
}

impl EchoModel {
    pub fn new(role: Role, setup: &ScriptSetup) -> EchoModel {
        let n = setup.points as usize;
        EchoModel {
            role,
            step: 0,
            time: 0.0,
            positions: (0..n).map(initial_position).collect(),
            velocities: (0..n).map(initial_velocity).collect(),
        }
    }

    /// p ← p + f·dt for every force (sparse by `force_ids`, or one per point in order).
    pub fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        let n = self.positions.len();
        let bad = |message: String| ParticipantError::Input {
            step: input.step,
            message,
        };
        if input.force_ids.is_empty() {
            if !input.forces.is_empty() && input.forces.len() != n {
                return Err(bad(format!(
                    "{} forces for {n} points without ids",
                    input.forces.len()
                )));
            }
            for (p, f) in self.positions.iter_mut().zip(&input.forces) {
                for k in 0..3 {
                    p[k] += f[k] * input.dt;
                }
            }
        } else {
            for (&id, f) in input.force_ids.iter().zip(&input.forces) {
                let p = self
                    .positions
                    .get_mut(id as usize)
                    .ok_or_else(|| bad(format!("force on point {id}, but there are {n}")))?;
                for k in 0..3 {
                    p[k] += f[k] * input.dt;
                }
            }
        }
        self.step += 1;
        self.time = self.step as f64 * input.dt;
        Ok(())
    }

    /// Fluid role: the points inside the box (all without a box), with their ids. Structure
    /// role: every point in order, no ids.
    pub fn report(&self, report_box: Option<&Aabb>, out: &mut StateReport) {
        out.clear();
        out.step = self.step;
        out.time = self.time;
        for (i, (p, v)) in self.positions.iter().zip(&self.velocities).enumerate() {
            let inside = self.role == Role::Structure || report_box.is_none_or(|b| b.contains(*p));
            if inside {
                out.positions.push(*p);
                out.velocities.push(*v);
                if self.role == Role::Fluid {
                    out.ids.push(i as u32);
                }
            }
        }
        out.diagnostics.mass = self.positions.len() as f64;
    }

    pub fn frame(&self) -> OutputFrame {
        OutputFrame {
            step: self.step,
            time: self.time,
            positions: self.positions.clone(),
            fixed_points: Vec::new(),
            point_fields: vec![Field {
                name: "velocity".into(),
                components: 3,
                values: self.velocities.iter().flatten().copied().collect(),
            }],
            cell_fields: Vec::new(),
        }
    }

    pub fn checkpoint(&self) -> Vec<u8> {
        codec::encode(self).expect("the echo model always encodes")
    }

    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        let back: EchoModel = codec::decode(bytes)
            .map_err(|e| ParticipantError::Other(format!("bad checkpoint: {e}")))?;
        if back.role != self.role || back.positions.len() != self.positions.len() {
            return Err(ParticipantError::Other(
                "checkpoint of another setup".into(),
            ));
        }
        *self = back;
        Ok(())
    }
}
