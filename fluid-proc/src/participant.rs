//! The fluid participant of the co-simulation (role Fluid): setup, report, advance, output and
//! checkpoints on top of [`Solver`].

use crate::diagnostics::diagnostics;
use crate::setup::FluidSetup;
use crate::solver::{RunState, Solver};
use crate::validate::validate;
use protocol::geometry::Aabb;
use protocol::participant::{
    Field, OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use protocol::Role;

/// Layout of the fluid's checkpoint (format, run state, kept pair lists' build positions);
/// 2 since the pair lists are kept across evaluations (1: the run state alone).
pub const CHECKPOINT_FORMAT: u32 = 2;

/// The SPH gas solver as a [`Participant`].
#[derive(Default)]
pub struct FluidParticipant {
    solver: Option<Solver>,
}

impl FluidParticipant {
    pub fn new() -> FluidParticipant {
        FluidParticipant { solver: None }
    }

    /// The solver after a successful setup.
    pub fn solver(&self) -> Option<&Solver> {
        self.solver.as_ref()
    }

    fn solver_or_err(&self, step: u64) -> Result<&Solver, ParticipantError> {
        self.solver.as_ref().ok_or(ParticipantError::Input {
            step,
            message: "advance before setup".into(),
        })
    }
}

impl Participant for FluidParticipant {
    type Setup = FluidSetup;

    fn role(&self) -> Role {
        Role::Fluid
    }

    fn solver_name(&self) -> String {
        format!("fluid-proc sph {}", env!("CARGO_PKG_VERSION"))
    }

    fn capabilities(&self) -> Vec<String> {
        vec!["checkpoint".into(), "output".into(), "mesh-boundary".into()]
    }

    fn setup(&mut self, setup: FluidSetup) -> Result<SetupReply, ParticipantError> {
        validate(&setup).map_err(ParticipantError::Setup)?;
        let solver = Solver::new(&setup).map_err(ParticipantError::Setup)?;
        let mut plan = solver.phys.plan.clone();
        let stable = solver.stable_dt();
        let substeps = solver.run.substeps;
        if substeps as u64 > setup.max_substeps as u64 {
            return Err(ParticipantError::Setup(format!(
                "dt = {:.3e} s exceeds the fluid's stable step {stable:.3e} s by more than max_substeps = {}",
                setup.dt, setup.max_substeps
            )));
        }
        plan.push(format!(
            "fluid: {} particles, {} wall particles, stable dt {:.3e} s, {} sub-step(s) per coupling step",
            setup.particles.len(),
            setup.walls.len(),
            stable,
            substeps
        ));
        if solver.guard.faces() > 0 {
            let holes = if setup.openings.is_empty() {
                "outside the holes of the wall lattice".to_string()
            } else {
                let r: Vec<String> = setup
                    .openings
                    .iter()
                    .map(|h| {
                        if h.polygon.len() >= 3 {
                            format!("the {}-gon of the film's ring", h.polygon.len())
                        } else {
                            format!("the circle of radius {} m", h.radius)
                        }
                    })
                    .collect();
                format!("outside the opening(s) {}", r.join(", "))
            };
            plan.push(format!(
                "fluid: wall guard on {} wall faces: a particle crossing a wall surface {holes} \
                 is reflected elastically (normal velocity reversed); reflections are counted",
                solver.guard.faces()
            ));
        }
        let initial = diagnostics(&solver);
        let reply = SetupReply {
            points: setup.particles.len() as u64,
            secondary: setup.walls.len() as u64,
            stable_dt: stable,
            substeps,
            mesh: None,
            plan,
            initial,
        };
        self.solver = Some(solver);
        Ok(reply)
    }

    fn report(&mut self, report_box: Option<&Aabb>, out: &mut StateReport) {
        out.clear();
        let Some(s) = &self.solver else {
            return;
        };
        out.step = s.run.step;
        out.time = s.run.time;
        let c = &s.run.cur;
        for i in 0..c.len() {
            if report_box.is_none_or(|b| b.contains(c.x[i])) {
                out.positions.push(c.x[i]);
                out.velocities.push(c.v[i]);
                out.ids.push(i as u32);
            }
        }
        out.diagnostics = diagnostics(s);
    }

    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        let step = input.step;
        let s = self.solver_or_err(step)?;
        let bad = |message: String| ParticipantError::Input { step, message };
        if step != s.run.step {
            return Err(bad(format!(
                "step index {step} does not follow the fluid's step {}",
                s.run.step
            )));
        }
        if !(input.dt > 0.0 && input.dt.is_finite()) {
            return Err(bad(format!("dt = {} must be > 0", input.dt)));
        }
        if (input.dt - s.dt).abs() > 1e-9 * s.dt {
            return Err(bad(format!(
                "dt = {:e} differs from the setup's coupling step {:e}",
                input.dt, s.dt
            )));
        }
        if input.forces.len() != input.force_ids.len() {
            return Err(bad(format!(
                "forces has {} entries but force_ids has {}",
                input.forces.len(),
                input.force_ids.len()
            )));
        }
        let n = s.run.cur.len();
        for (k, (&id, f)) in input.force_ids.iter().zip(&input.forces).enumerate() {
            if id as usize >= n {
                return Err(bad(format!(
                    "force_ids[{k}] = {id} is out of range 0..{}",
                    n - 1
                )));
            }
            if !f.iter().all(|x| x.is_finite()) {
                return Err(bad(format!("forces[{k}] = {f:?} is not finite")));
            }
        }
        let ns = input.set_ids.len();
        if input.set_positions.len() != ns
            || input.set_velocities.len() != ns
            || input.set_heat.len() != ns
        {
            return Err(bad(format!(
                "set_ids has {ns} entries but set_positions {}, set_velocities {} and set_heat {}",
                input.set_positions.len(),
                input.set_velocities.len(),
                input.set_heat.len()
            )));
        }
        for (k, &id) in input.set_ids.iter().enumerate() {
            if id as usize >= n {
                return Err(bad(format!(
                    "set_ids[{k}] = {id} is out of range 0..{}",
                    n - 1
                )));
            }
            let (x, v, q) = (
                input.set_positions[k],
                input.set_velocities[k],
                input.set_heat[k],
            );
            if !x.iter().chain(&v).all(|c| c.is_finite()) || !(q.is_finite() && q >= 0.0) {
                return Err(bad(format!(
                    "set state {k} (particle {id}) is not finite or its heat is negative: position {x:?}, velocity {v:?}, heat {q:e} J/kg"
                )));
            }
        }
        if s.phys.mirror {
            if input.mesh_positions.len() != s.phys.mesh_nodes {
                return Err(bad(format!(
                    "mesh_positions has {} nodes, the membrane mesh has {}",
                    input.mesh_positions.len(),
                    s.phys.mesh_nodes
                )));
            }
            if !input.mesh_positions.iter().flatten().all(|x| x.is_finite()) {
                return Err(bad("mesh_positions holds a non-finite coordinate".into()));
            }
        }
        let s = self.solver.as_mut().expect("checked above");
        if s.phys.mirror {
            s.ws.mesh_nodes.clear();
            s.ws.mesh_nodes.extend_from_slice(&input.mesh_positions);
        }
        let set = crate::solver::Collisions {
            ids: &input.set_ids,
            positions: &input.set_positions,
            velocities: &input.set_velocities,
            heat: &input.set_heat,
        };
        s.advance_with(&set, &input.force_ids, &input.forces)
            .map_err(|message| ParticipantError::Unstable { step, message })
    }

    fn output_frame(&self) -> OutputFrame {
        let Some(s) = &self.solver else {
            return OutputFrame::default();
        };
        let c = &s.run.cur;
        let ev = &s.run.eval;
        let ph = &s.phys;
        let n = c.len();
        let scalar = |name: &str, values: Vec<f64>| Field {
            name: name.into(),
            components: 1,
            values,
        };
        OutputFrame {
            step: s.run.step,
            time: s.run.time,
            positions: c.x.clone(),
            fixed_points: ph.walls.iter().map(|w| w.position).collect(),
            point_fields: vec![
                Field {
                    name: "velocity".into(),
                    components: 3,
                    values: c.v.iter().flatten().copied().collect(),
                },
                scalar("density", c.rho.clone()),
                scalar(
                    "pressure",
                    (0..n).map(|i| ph.pressure(c.rho[i], c.e[i])).collect(),
                ),
                scalar("internal_energy", c.e.clone()),
                scalar("smoothing_length", c.h.clone()),
                scalar("number_density", ev.number_density.clone()),
                scalar(
                    "neighbours",
                    ev.neighbours.iter().map(|&k| k as f64).collect(),
                ),
            ],
            cell_fields: Vec::new(),
        }
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        let s = self.solver.as_ref()?;
        // The kept pair lists' build positions with the state: a resumed run builds the same
        // grid and lists from them (same bits as a run without the resume).
        protocol::codec::encode(&(CHECKPOINT_FORMAT, &s.run, s.ws.lists_at())).ok()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        let s = self
            .solver
            .as_mut()
            .ok_or_else(|| ParticipantError::Other("restore before setup".into()))?;
        let (format, run, lists_at): (u32, RunState, Vec<[f64; 3]>) =
            protocol::codec::decode(bytes).map_err(|e| {
                ParticipantError::Other(format!(
                    "fluid checkpoint: {e} (this fluid-proc reads format {CHECKPOINT_FORMAT}; one written by another version cannot be resumed)"
                ))
            })?;
        if format != CHECKPOINT_FORMAT {
            return Err(ParticipantError::Other(format!(
                "fluid checkpoint: format {format}, this fluid-proc reads format {CHECKPOINT_FORMAT}"
            )));
        }
        let n = s.run.cur.len();
        if run.cur.len() != n || run.eval.acc.len() != n {
            return Err(ParticipantError::Other(format!(
                "fluid checkpoint holds {} particles, the setup has {n}",
                run.cur.len()
            )));
        }
        if !(lists_at.is_empty() || lists_at.len() == n) {
            return Err(ParticipantError::Other(format!(
                "fluid checkpoint holds {} pair-list build positions for {n} particles",
                lists_at.len()
            )));
        }
        s.run = run;
        s.ws.restore_lists_at(lists_at);
        Ok(())
    }
}
