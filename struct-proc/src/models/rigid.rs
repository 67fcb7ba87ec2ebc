//! The rigid structure model: the mesh never moves. The coupler's penalty forces are summed and
//! reported back as the reaction (`Diagnostics::external_force`); they do no work.

use super::options::{validate_setup, ModelOptions};
use crate::film::lumped_masses;
use crate::mesh::CappedVolume;
use protocol::codec;
use protocol::geometry::{Aabb, TriMesh};
use protocol::participant::{
    Diagnostics, Field, OutputFrame, Participant, ParticipantError, SetupReply, StateReport,
    StepInput,
};
use protocol::setup::StructureSetup;
use protocol::Role;

/// The rigid model (`rigid`).
#[derive(Debug, Clone, Default)]
pub struct RigidModel {
    mesh: TriMesh,
    mass: f64,
    volume: f64,
    step: u64,
    time: f64,
    force: [f64; 3],
    ready: bool,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    model: String,
    step: u64,
    time: f64,
    force: [f64; 3],
}

impl RigidModel {
    fn diagnostics(&self) -> Diagnostics {
        Diagnostics {
            mass: self.mass,
            external_force: self.force,
            enclosed_volume: self.volume,
            ..Default::default()
        }
    }
}

impl Participant for RigidModel {
    type Setup = StructureSetup;

    fn role(&self) -> Role {
        Role::Structure
    }

    fn solver_name(&self) -> String {
        format!("struct-proc rigid {}", env!("CARGO_PKG_VERSION"))
    }

    fn capabilities(&self) -> Vec<String> {
        vec!["checkpoint".into(), "output".into()]
    }

    fn setup(&mut self, setup: StructureSetup) -> Result<SetupReply, ParticipantError> {
        validate_setup(&setup)?;
        ModelOptions::parse(&setup.options, &[])?;
        let m = &setup.material;
        self.mass = lumped_masses(
            &setup.mesh.positions,
            &setup.mesh.triangles,
            m.density,
            m.thickness,
        )
        .iter()
        .sum();
        self.volume = CappedVolume::new(&setup.mesh.triangles)
            .unwrap_or_default()
            .volume(&setup.mesh.positions, &setup.mesh.triangles);
        self.mesh = setup.mesh;
        self.step = 0;
        self.time = 0.0;
        self.force = [0.0; 3];
        self.ready = true;
        Ok(SetupReply {
            points: self.mesh.positions.len() as u64,
            secondary: self.mesh.triangles.len() as u64,
            stable_dt: setup.dt,
            substeps: 1,
            mesh: Some(self.mesh.clone()),
            plan: vec![format!(
                "structure model rigid: {} nodes, {} elements never move; pressure load, \
                 material stiffness and damping are not used (any dt is stable)",
                self.mesh.positions.len(),
                self.mesh.triangles.len()
            )],
            initial: self.diagnostics(),
        })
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
        if !self.ready {
            return Err(ParticipantError::Other("advance() before setup()".into()));
        }
        let step = self.step;
        let bad = |message: String| ParticipantError::Input { step, message };
        if input.step != step {
            return Err(bad(format!(
                "step index {} received, expected {step}",
                input.step
            )));
        }
        let n = self.mesh.positions.len();
        if input.forces.len() != n {
            return Err(bad(format!(
                "{} forces received, expected one per node ({n})",
                input.forces.len()
            )));
        }
        let mut f = [0.0; 3];
        for p in &input.forces {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(bad("a force is not finite".into()));
            }
            f = crate::vec3::add(f, *p);
        }
        self.force = f;
        self.step += 1;
        self.time += input.dt;
        Ok(())
    }

    fn output_frame(&self) -> OutputFrame {
        let n = self.mesh.positions.len();
        let e = self.mesh.triangles.len();
        let field = |name: &str, components: u8, len: usize| Field {
            name: name.into(),
            components,
            values: vec![0.0; len * components as usize],
        };
        OutputFrame {
            step: self.step,
            time: self.time,
            positions: self.mesh.positions.clone(),
            fixed_points: Vec::new(),
            point_fields: vec![field("velocity", 3, n), field("displacement", 3, n)],
            cell_fields: vec![
                field("stress_principal", 3, e),
                field("strain_principal", 3, e),
                field("wrinkle_state", 1, e),
            ],
        }
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        codec::encode(&Checkpoint {
            model: "rigid".into(),
            step: self.step,
            time: self.time,
            force: self.force,
        })
        .ok()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        let c: Checkpoint = codec::decode(bytes)
            .map_err(|e| ParticipantError::Other(format!("bad checkpoint: {e}")))?;
        if c.model != "rigid" {
            return Err(ParticipantError::Other(format!(
                "checkpoint of model {:?} cannot restore model \"rigid\"",
                c.model
            )));
        }
        self.step = c.step;
        self.time = c.time;
        self.force = c.force;
        Ok(())
    }
}
