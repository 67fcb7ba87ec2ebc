//! The participant around the explicit solver of a deformable film (FEM membrane or
//! mass–spring): setup, step input checks, reports, output frames and checkpoints.

use super::options::{validate_setup, ModelOptions};
use crate::dynamics::{DynamicState, ExplicitSolver};
use crate::film::{lumped_masses, FilmForces};
use crate::mass_spring::MassSpringFilm;
use crate::material::Film;
use crate::membrane_film::MembraneFilm;
use crate::vec3::sub;
use protocol::codec;
use protocol::geometry::{Aabb, TriMesh};
use protocol::participant::{
    Field, OutputFrame, Participant, ParticipantError, SetupReply, StateReport, StepInput,
};
use protocol::setup::{PressureLoad, StructureSetup};
use protocol::Role;

/// Most sub-steps a film takes per coupling step before it refuses (setup) or stops (unstable):
/// beyond this a setup is almost surely a unit mistake, and a step would take minutes.
pub const MAX_SUBSTEPS: u32 = 100_000;

/// Builds the film forces of a model from its setup and options.
type Builder<M> = fn(&StructureSetup, &ModelOptions) -> Result<M, String>;

/// A deformable-film structure model.
pub struct FilmModel<M: FilmForces> {
    name: &'static str,
    allowed_options: &'static [&'static str],
    build: Builder<M>,
    solver: Option<ExplicitSolver<M>>,
    mesh: TriMesh,
    options: ModelOptions,
}

/// The FEM membrane model (`membrane`).
pub type MembraneModel = FilmModel<MembraneFilm>;
/// The mass–spring film model (`mass-spring`).
pub type MassSpringModel = FilmModel<MassSpringFilm>;

impl FilmModel<MembraneFilm> {
    pub fn membrane() -> MembraneModel {
        FilmModel {
            name: "membrane",
            allowed_options: &["safety", "substeps", "parallel", "self_contact"],
            build: |s, o| {
                let mut f = MembraneFilm::new(
                    Film::new(&s.material, s.prestress),
                    s.wrinkling,
                    &s.mesh.positions,
                    &s.mesh.triangles,
                )?;
                if let Some(p) = o.parallel {
                    f.set_parallel(p);
                }
                Ok(f)
            },
            solver: None,
            mesh: TriMesh::default(),
            options: ModelOptions::default(),
        }
    }
}

impl Default for MembraneModel {
    fn default() -> Self {
        Self::membrane()
    }
}

impl FilmModel<MassSpringFilm> {
    pub fn mass_spring() -> MassSpringModel {
        FilmModel {
            name: "mass-spring",
            allowed_options: &["safety", "substeps", "self_contact"],
            build: |s, _| {
                let m = &s.material;
                let mass =
                    lumped_masses(&s.mesh.positions, &s.mesh.triangles, m.density, m.thickness);
                MassSpringFilm::new(
                    m.young,
                    m.thickness,
                    s.prestress,
                    s.wrinkling,
                    &s.mesh.positions,
                    &s.mesh.triangles,
                    &mass,
                )
            },
            solver: None,
            mesh: TriMesh::default(),
            options: ModelOptions::default(),
        }
    }
}

impl Default for MassSpringModel {
    fn default() -> Self {
        Self::mass_spring()
    }
}

/// What a checkpoint holds.
#[derive(serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    model: String,
    state: DynamicState,
}

fn describe_load(load: &PressureLoad) -> String {
    match load {
        PressureLoad::None => {
            "pressure load: none (forces from the gas through the coupler)".into()
        }
        PressureLoad::Constant { pressure } => {
            format!("pressure load: constant {pressure} Pa (follower)")
        }
        PressureLoad::ControlVolume {
            pressure0,
            volume0,
            tank_volume,
            kappa,
        } => format!(
            "pressure load: control volume p = {pressure0} Pa·({volume0} m³/V)^{kappa}, \
             V = {tank_volume} m³ + enclosed volume (follower)"
        ),
    }
}

impl<M: FilmForces> FilmModel<M> {
    /// The solver (after setup).
    pub fn solver(&self) -> Option<&ExplicitSolver<M>> {
        self.solver.as_ref()
    }

    fn solver_ref(&self) -> &ExplicitSolver<M> {
        self.solver.as_ref().expect("setup() must be called first")
    }

    fn substeps(&self, dt: f64) -> u32 {
        self.solver_ref()
            .substeps_for(dt)
            .max(self.options.min_substeps)
    }
}

impl<M: FilmForces> Participant for FilmModel<M> {
    type Setup = StructureSetup;

    fn role(&self) -> Role {
        Role::Structure
    }

    fn solver_name(&self) -> String {
        format!("struct-proc {} {}", self.name, env!("CARGO_PKG_VERSION"))
    }

    fn capabilities(&self) -> Vec<String> {
        vec!["checkpoint".into(), "output".into()]
    }

    fn setup(&mut self, setup: StructureSetup) -> Result<SetupReply, ParticipantError> {
        validate_setup(&setup)?;
        let options = ModelOptions::parse(&setup.options, self.allowed_options)?;
        let film = (self.build)(&setup, &options).map_err(ParticipantError::Setup)?;
        let mut solver = ExplicitSolver::new(
            film,
            setup.mesh.positions.clone(),
            setup.mesh.triangles.clone(),
            &setup.mesh.fixed,
            setup.material.density,
            setup.material.thickness,
            setup.damping,
            setup.pressure_load,
        )
        .map_err(|e| ParticipantError::Setup(format!("mesh: {e}")))?;
        solver.safety = options
            .safety
            .unwrap_or(crate::dynamics::safety_for(setup.wrinkling));
        if let Some(gap) = options.self_contact {
            solver
                .enable_self_contact_within(gap, setup.dt)
                .map_err(|e| ParticipantError::Setup(format!("option self_contact: {e}")))?;
        }
        self.options = options;
        let stable_dt = solver.film.stable_dt();
        let nodes = setup.mesh.positions.len();
        let elements = setup.mesh.triangles.len();
        self.solver = Some(solver);
        self.mesh = setup.mesh;
        let substeps = self.substeps(setup.dt);
        if substeps > MAX_SUBSTEPS {
            return Err(ParticipantError::Setup(format!(
                "the coupling step dt = {:e} s needs {substeps} sub-steps of the film's stable step                  {stable_dt:.3e} s, more than the {MAX_SUBSTEPS} allowed: reduce run.dt or check                  the film's young, density and thickness",
                setup.dt
            )));
        }
        let m = &setup.material;
        let mut plan = vec![
            format!(
                "structure model {}: {nodes} nodes ({} fixed), {elements} elements, \
                 E = {} Pa, ν = {}, t = {} m, ρ = {} kg/m³, pre-tension {} N/m, \
                 wrinkle/slack model {}",
                self.name,
                self.mesh.fixed.len(),
                m.young,
                m.poisson,
                m.thickness,
                m.density,
                setup.prestress,
                if setup.wrinkling { "on" } else { "off" }
            ),
            format!(
                "structure stable dt = {stable_dt:.4e} s (safety {}), coupling dt = {:.4e} s → \
                 {substeps} sub-step(s) per step (re-checked every step as the film stretches)",
                self.solver.as_ref().expect("set").safety,
                setup.dt
            ),
            describe_load(&setup.pressure_load),
            format!("mass-proportional damping α = {} 1/s", setup.damping),
        ];
        if let Some(sc) = &self.solver.as_ref().expect("set").self_contact {
            plan.push(format!(
                "film self-contact: gap {:e} m, F = k (g − d)²/g, k = {:.4e}/s² × the lightest \
                 mass of each pair (ω h ≤ 1/2 at the sub-step limit {:.4e} s); stops a node \
                 meeting a layer slower than {:.0} m/s",
                sc.gap(),
                sc.stiffness_per_mass(),
                sc.max_step(),
                sc.stop_speed()
            ));
        }
        let initial = self.solver.as_mut().expect("set").diagnostics();
        Ok(SetupReply {
            points: nodes as u64,
            secondary: elements as u64,
            stable_dt,
            substeps,
            mesh: Some(self.mesh.clone()),
            plan,
            initial,
        })
    }

    fn report(&mut self, _report_box: Option<&Aabb>, out: &mut StateReport) {
        let s = self.solver.as_mut().expect("setup() must be called first");
        out.clear();
        out.step = s.state.step;
        out.time = s.state.time;
        out.positions.extend_from_slice(&s.state.x);
        out.velocities.extend_from_slice(&s.state.v);
        out.diagnostics = s.diagnostics();
    }

    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        let s = self
            .solver
            .as_ref()
            .ok_or_else(|| ParticipantError::Other("advance() before setup()".into()))?;
        let step = s.state.step;
        let bad = |message: String| ParticipantError::Input { step, message };
        if input.step != step {
            return Err(bad(format!(
                "step index {} received, expected {step}",
                input.step
            )));
        }
        let n = s.state.x.len();
        if input.forces.len() != n {
            return Err(bad(format!(
                "{} forces received, expected one per node ({n})",
                input.forces.len()
            )));
        }
        if !(input.dt > 0.0 && input.dt.is_finite()) {
            return Err(bad(format!("dt = {} out of range (0, ∞)", input.dt)));
        }
        if let Some(i) = input
            .forces
            .iter()
            .position(|f| f.iter().any(|c| !c.is_finite()))
        {
            return Err(bad(format!("force on node {i} is not finite")));
        }
        let substeps = self.substeps(input.dt);
        if substeps > MAX_SUBSTEPS {
            return Err(ParticipantError::Unstable {
                step,
                message: format!(
                    "the film's stable step fell to {:.3e} s: {substeps} sub-steps per coupling                      step, more than the {MAX_SUBSTEPS} allowed",
                    self.solver.as_ref().expect("checked").film.stable_dt()
                ),
            });
        }
        let s = self.solver.as_mut().expect("checked");
        s.state.f_ext.copy_from_slice(&input.forces);
        s.advance(input.dt, substeps);
        if !s.is_finite() {
            return Err(ParticipantError::Unstable {
                step,
                message: format!(
                    "non-finite node position or velocity (stable dt {:.3e} s, {substeps} \
                     sub-steps of {:.3e} s)",
                    s.film.stable_dt(),
                    input.dt / substeps as f64
                ),
            });
        }
        Ok(())
    }

    fn output_frame(&self) -> OutputFrame {
        let s = self.solver_ref();
        let x = &s.state.x;
        let mut fields = crate::film::ElementFields::default();
        s.film.element_fields(&s.x0, x, &mut fields);
        let flat3 = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
        let disp: Vec<[f64; 3]> = x.iter().zip(&s.x0).map(|(a, b)| sub(*a, *b)).collect();
        let field = |name: &str, components: u8, values: Vec<f64>| Field {
            name: name.into(),
            components,
            values,
        };
        OutputFrame {
            step: s.state.step,
            time: s.state.time,
            positions: x.clone(),
            fixed_points: Vec::new(),
            point_fields: vec![
                field("velocity", 3, flat3(&s.state.v)),
                field("displacement", 3, flat3(&disp)),
            ],
            cell_fields: vec![
                field(
                    "stress_principal",
                    3,
                    fields
                        .stress_principal
                        .iter()
                        .flat_map(|p| [p[0], p[1], 0.0])
                        .collect(),
                ),
                field(
                    "strain_principal",
                    3,
                    fields
                        .strain_principal
                        .iter()
                        .flat_map(|p| [p[0], p[1], 0.0])
                        .collect(),
                ),
                field(
                    "wrinkle_state",
                    1,
                    fields.state.iter().map(|s| *s as u8 as f64).collect(),
                ),
            ],
        }
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        let s = self.solver.as_ref()?;
        codec::encode(&Checkpoint {
            model: self.name.to_string(),
            state: s.state.clone(),
        })
        .ok()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        let c: Checkpoint = codec::decode(bytes)
            .map_err(|e| ParticipantError::Other(format!("bad checkpoint: {e}")))?;
        if c.model != self.name {
            return Err(ParticipantError::Other(format!(
                "checkpoint of model {:?} cannot restore model {:?}",
                c.model, self.name
            )));
        }
        let s = self
            .solver
            .as_mut()
            .ok_or_else(|| ParticipantError::Other("restore() before setup()".into()))?;
        s.set_state(c.state)
            .map_err(|e| ParticipantError::Other(format!("checkpoint does not fit: {e}")))
    }
}
