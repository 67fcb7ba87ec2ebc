//! Bad setups and bad step inputs are errors naming the field, never panics; a step that the
//! fluid cannot take within max_substeps is refused with a clear message.

mod common;
use fluid::setup::*;
use fluid::verification::{paper_tank, SchemeChoice};
use fluid::FluidParticipant;
use protocol::participant::{Participant, ParticipantError, StepInput};

fn setup_error(s: FluidSetup) -> String {
    match FluidParticipant::new().setup(s) {
        Err(ParticipantError::Setup(m)) => m,
        other => panic!("expected a setup error, got {other:?}"),
    }
}

#[test]
fn bad_setups_name_the_field() {
    let base = paper_tank(Integrator::Rk4);
    let cases: Vec<(Box<dyn Fn(&mut FluidSetup)>, &str)> = vec![
        (Box::new(|s| s.dim = 4), "dim"),
        (Box::new(|s| s.gas.kappa = 1.0), "kappa"),
        (Box::new(|s| s.gas.gas_constant = -1.0), "gas_constant"),
        (Box::new(|s| s.scheme.courant = 1.5), "courant"),
        (Box::new(|s| s.scheme.courant = 0.0), "courant"),
        (
            Box::new(|s| s.scheme.smoothing = SmoothingLength::Fixed { h: 0.0 }),
            "smoothing.h",
        ),
        (
            Box::new(|s| s.scheme.smoothing = SmoothingLength::Variable { eta: 0.1 }),
            "eta",
        ),
        (Box::new(|s| s.particles[3].mass = 0.0), "particles[3].mass"),
        (
            Box::new(|s| s.particles[5].density = f64::NAN),
            "particles[5].density",
        ),
        (
            Box::new(|s| s.particles[0].internal_energy = -1.0),
            "internal_energy",
        ),
        (Box::new(|s| s.particles.clear()), "particles"),
        (
            Box::new(|s| s.walls[2].normal = [0.0, 0.0, 0.0]),
            "walls[2].normal",
        ),
        (Box::new(|s| s.walls[2].layer = 0), "walls[2].layer"),
        (Box::new(|s| s.dt = 0.0), "dt"),
        (Box::new(|s| s.max_substeps = 0), "max_substeps"),
        (Box::new(|s| s.tracked = vec![9999]), "tracked"),
        (
            Box::new(|s| s.scheme.membrane_boundary = MembraneBoundary::Mirror),
            "mesh",
        ),
        (Box::new(|s| s.scheme.viscosity.alpha = -1.0), "alpha"),
        (
            Box::new(|s| s.periodic[0] = Some((1.0, 0.0))),
            "periodic[0]",
        ),
        (Box::new(|s| s.particles[1].position[0] = 1.0), "domain"),
    ];
    for (edit, field) in cases {
        let mut s = base.clone();
        edit(&mut s);
        let m = setup_error(s);
        assert!(m.contains(field), "error {m:?} should name {field}");
    }
}

#[test]
fn bad_step_inputs_are_input_errors() {
    let setup = common::periodic_box(4, SchemeChoice::Paper, Integrator::Rk4);
    let dt = setup.dt;
    let mut p = FluidParticipant::new();
    let mut input = StepInput {
        step: 0,
        dt,
        ..Default::default()
    };
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "advance before setup"
    );
    p.setup(setup).unwrap();
    input.step = 1;
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "wrong step index"
    );
    input.step = 0;
    input.force_ids = vec![1000];
    input.forces = vec![[0.0; 3]];
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "id out of range"
    );
    input.force_ids = vec![1, 2];
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "length mismatch"
    );
    input.force_ids = vec![1];
    input.forces = vec![[f64::NAN, 0.0, 0.0]];
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "non-finite force"
    );
    input.forces = vec![[0.0; 3]];
    input.dt = -1.0;
    assert!(
        matches!(p.advance(&input), Err(ParticipantError::Input { .. })),
        "negative dt"
    );
    input.dt = dt;
    p.advance(&input)
        .expect("a good input is accepted after bad ones");
}

#[test]
fn a_step_beyond_max_substeps_is_refused() {
    let mut setup = common::periodic_box(4, SchemeChoice::Paper, Integrator::Rk4);
    setup.dt *= 100.0;
    setup.max_substeps = 2;
    let m = setup_error(setup.clone());
    assert!(m.contains("max_substeps"), "{m}");
    // Accepted at setup, but a huge penalty force makes the step unstable: refused, no blow-up.
    setup.dt /= 100.0;
    let mut p = FluidParticipant::new();
    p.setup(setup.clone()).unwrap();
    let input = StepInput {
        step: 0,
        dt: setup.dt,
        forces: vec![[1e9, 0.0, 0.0]],
        force_ids: vec![0],
        ..Default::default()
    };
    match p.advance(&input) {
        Err(ParticipantError::Unstable { step: 0, message }) => {
            assert!(message.contains("sub-steps"), "{message}")
        }
        other => panic!("expected Unstable, got {other:?}"),
    }
}

#[test]
fn leaving_the_domain_is_unstable_naming_the_particle_and_quantity() {
    let mut setup = common::periodic_box(4, SchemeChoice::Paper, Integrator::Leapfrog);
    setup.periodic = [None; 3];
    setup.domain = Some(protocol::geometry::Aabb {
        min: [-0.01; 3],
        max: [1.01; 3],
    });
    setup.max_substeps = 100_000;
    let mut p = FluidParticipant::new();
    p.setup(setup.clone()).unwrap();
    let mut err = None;
    for n in 0..200 {
        let input = StepInput {
            step: n,
            dt: setup.dt,
            forces: vec![[-1e-2, 0.0, 0.0]],
            force_ids: vec![0],
            ..Default::default()
        };
        if let Err(e) = p.advance(&input) {
            err = Some(e);
            break;
        }
    }
    match err {
        // The free gas expands in all directions: some particle leaves the box first.
        Some(ParticipantError::Unstable { message, .. }) => assert!(
            message.contains("particle ") && message.contains("left the domain"),
            "{message}"
        ),
        other => panic!("expected the domain guard, got {other:?}"),
    }
}
