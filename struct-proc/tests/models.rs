//! The structure participants: by_name, setup validation, step input checks, reports, output
//! frames, checkpoints (bit-identical continuation) and the rigid model's reactions. The same
//! conformance checks run for every bundled model.

use membrane::mesh;
use membrane::models::{by_name, MODEL_NAMES};
use protocol::participant::{Participant, ParticipantError, StateReport, StepInput};
use protocol::setup::{Material, PressureLoad, StructureSetup};

fn setup() -> StructureSetup {
    StructureSetup {
        scene: "test".into(),
        mesh: mesh::tube(0.01, 0.03, 12, 8, true, [0.0; 3]),
        material: Material {
            young: 3e9,
            poisson: 0.34,
            thickness: 50e-6,
            density: 1420.0,
        },
        dt: 1e-6,
        damping: 0.0,
        prestress: 0.0,
        pressure_load: PressureLoad::Constant { pressure: 2e4 },
        wrinkling: true,
        options: vec![],
    }
}

type Model = Box<dyn Participant<Setup = StructureSetup>>;

/// Deterministic forces for step `k` (nonzero on some nodes).
fn input(k: u64, n: usize, dt: f64) -> StepInput {
    StepInput {
        step: k,
        time: k as f64 * dt,
        dt,
        forces: (0..n)
            .map(|i| {
                if i % 5 == 0 {
                    [1e-4 * ((i + k as usize) % 3) as f64, -2e-4, 1e-4]
                } else {
                    [0.0; 3]
                }
            })
            .collect(),
        ..Default::default()
    }
}

fn run(model: &mut Model, from: u64, to: u64, n: usize, dt: f64) -> StateReport {
    let mut r = StateReport::default();
    for k in from..to {
        model.advance(&input(k, n, dt)).unwrap();
    }
    model.report(None, &mut r);
    r
}

#[test]
fn by_name_knows_the_models_and_lists_them_on_error() {
    for n in MODEL_NAMES {
        let m = by_name(n).unwrap();
        assert_eq!(m.role(), protocol::Role::Structure);
        assert!(m.solver_name().contains(n));
        assert!(m.capabilities().contains(&"checkpoint".to_string()));
    }
    let e = by_name("shell").err().unwrap();
    for n in MODEL_NAMES {
        assert!(e.contains(n), "{e}");
    }
}

#[test]
fn setup_rejects_out_of_range_values_naming_the_field() {
    let cases: Vec<(&str, Box<dyn Fn(&mut StructureSetup)>)> = vec![
        ("material.young", Box::new(|s| s.material.young = 0.0)),
        ("material.poisson", Box::new(|s| s.material.poisson = 0.5)),
        ("material.poisson", Box::new(|s| s.material.poisson = -0.1)),
        (
            "material.thickness",
            Box::new(|s| s.material.thickness = -1.0),
        ),
        (
            "material.density",
            Box::new(|s| s.material.density = f64::NAN),
        ),
        ("dt", Box::new(|s| s.dt = 0.0)),
        ("damping", Box::new(|s| s.damping = -1.0)),
        (
            "unknown option",
            Box::new(|s| s.options = vec!["colour=red".into()]),
        ),
        ("key=value", Box::new(|s| s.options = vec!["safety".into()])),
        ("safety", Box::new(|s| s.options = vec!["safety=5".into()])),
        (
            "self_contact",
            Box::new(|s| s.options = vec!["self_contact=-1e-3".into()]),
        ),
        (
            "self_contact",
            Box::new(|s| s.options = vec!["self_contact=thin".into()]),
        ),
        // A gap of a metre: every node starts within it of some triangle of the mesh.
        (
            "allowed gap (0,",
            Box::new(|s| s.options = vec!["self_contact=1".into()]),
        ),
        ("mesh", Box::new(|s| s.mesh.triangles[0][1] = 10_000)),
        ("mesh", Box::new(|s| s.mesh.triangles[0].swap(1, 2))),
        (
            "kappa",
            Box::new(|s| {
                s.pressure_load = PressureLoad::ControlVolume {
                    pressure0: 1e5,
                    volume0: 1e-5,
                    tank_volume: 1e-5,
                    kappa: 0.5,
                }
            }),
        ),
    ];
    for name in MODEL_NAMES {
        for (what, change) in &cases {
            if name == "rigid"
                && (what.starts_with("safety")
                    || what.contains("gap")
                    || what.starts_with("self_contact"))
            {
                continue; // rigid accepts no options at all (covered by "unknown option")
            }
            let mut s = setup();
            change(&mut s);
            let mut m = by_name(name).unwrap();
            match m.setup(s) {
                Err(ParticipantError::Setup(msg)) => {
                    assert!(msg.contains(what), "{name}: {msg:?} should name {what}")
                }
                other => panic!("{name}: {what}: expected a setup error, got {other:?}"),
            }
        }
    }
}

#[test]
fn setup_reply_report_and_output_frame_are_complete() {
    for name in MODEL_NAMES {
        let s = setup();
        let (n, e) = (s.mesh.positions.len(), s.mesh.triangles.len());
        let mut m = by_name(name).unwrap();
        let reply = m.setup(s.clone()).unwrap();
        assert_eq!(reply.points, n as u64);
        assert_eq!(reply.secondary, e as u64);
        assert!(reply.stable_dt > 0.0 && reply.substeps >= 1);
        assert_eq!(reply.mesh.as_ref().unwrap(), &s.mesh);
        assert!(!reply.plan.is_empty());
        assert!(reply.initial.mass > 0.0);
        assert!(reply.initial.enclosed_volume > 0.0);
        let mut r = StateReport::default();
        m.report(None, &mut r);
        assert_eq!(
            (r.positions.len(), r.velocities.len(), r.ids.len()),
            (n, n, 0)
        );
        let f = m.output_frame();
        assert_eq!(f.positions.len(), n);
        let names: Vec<_> = f
            .point_fields
            .iter()
            .map(|f| (f.name.as_str(), f.components, f.values.len()))
            .collect();
        assert_eq!(
            names,
            vec![("velocity", 3, 3 * n), ("displacement", 3, 3 * n)]
        );
        let cells: Vec<_> = f
            .cell_fields
            .iter()
            .map(|f| (f.name.as_str(), f.components, f.values.len()))
            .collect();
        assert_eq!(
            cells,
            vec![
                ("stress_principal", 3, 3 * e),
                ("strain_principal", 3, 3 * e),
                ("wrinkle_state", 1, e)
            ]
        );
    }
}

#[test]
fn advance_checks_the_input() {
    for name in MODEL_NAMES {
        let s = setup();
        let n = s.mesh.positions.len();
        let mut m = by_name(name).unwrap();
        m.setup(s).unwrap();
        let mut bad = input(0, n, 1e-6);
        bad.forces.pop();
        assert!(matches!(
            m.advance(&bad),
            Err(ParticipantError::Input { step: 0, .. })
        ));
        let wrong_step = input(3, n, 1e-6);
        assert!(matches!(
            m.advance(&wrong_step),
            Err(ParticipantError::Input { .. })
        ));
        let mut nan = input(0, n, 1e-6);
        nan.forces[1][0] = f64::NAN;
        assert!(matches!(
            m.advance(&nan),
            Err(ParticipantError::Input { .. })
        ));
        m.advance(&input(0, n, 1e-6)).unwrap();
        let mut r = StateReport::default();
        m.report(None, &mut r);
        assert_eq!(r.step, 1);
    }
}

#[test]
fn checkpoint_restore_continues_bit_identically() {
    for name in MODEL_NAMES {
        let s = setup();
        let (n, dt) = (s.mesh.positions.len(), s.dt);
        let mut a = by_name(name).unwrap();
        a.setup(s.clone()).unwrap();
        run(&mut a, 0, 30, n, dt);
        let bytes = a.checkpoint().unwrap();
        let ra = run(&mut a, 30, 60, n, dt);
        let mut b = by_name(name).unwrap();
        b.setup(s.clone()).unwrap();
        b.restore(&bytes).unwrap();
        let rb = run(&mut b, 30, 60, n, dt);
        assert_eq!(ra, rb, "{name}: restored run differs");
        // A checkpoint of another model is refused.
        let other = if name == "rigid" { "membrane" } else { "rigid" };
        let mut c = by_name(other).unwrap();
        c.setup(s.clone()).unwrap();
        assert!(c.restore(&bytes).is_err());
        assert!(c.restore(&bytes[..bytes.len() / 2]).is_err());
    }
}

#[test]
fn deformable_models_inflate_under_pressure_and_keep_the_ring_fixed() {
    for name in ["membrane", "mass-spring"] {
        let s = setup();
        let (n, dt) = (s.mesh.positions.len(), s.dt);
        let mut m = by_name(name).unwrap();
        let reply = m.setup(s.clone()).unwrap();
        let r = run(&mut m, 0, 200, n, dt);
        assert!(
            r.diagnostics.enclosed_volume > reply.initial.enclosed_volume,
            "{name}"
        );
        assert!(r.diagnostics.strain_energy > 0.0 && r.diagnostics.pressure_work > 0.0);
        assert!(r.diagnostics.external_work != 0.0);
        for &i in &s.mesh.fixed {
            assert_eq!(r.positions[i as usize], s.mesh.positions[i as usize]);
        }
        let counts = r.diagnostics.taut + r.diagnostics.wrinkled + r.diagnostics.slack;
        assert_eq!(counts as usize, s.mesh.triangles.len());
        assert!(r.diagnostics.stress_max > 0.0);
    }
}

#[test]
fn rigid_model_reports_reactions_and_never_moves() {
    let s = setup();
    let (n, dt) = (s.mesh.positions.len(), s.dt);
    let mut m = by_name("rigid").unwrap();
    m.setup(s.clone()).unwrap();
    let inp = input(0, n, dt);
    let total = inp
        .forces
        .iter()
        .fold([0.0; 3], |a, f| [a[0] + f[0], a[1] + f[1], a[2] + f[2]]);
    m.advance(&inp).unwrap();
    let mut r = StateReport::default();
    m.report(None, &mut r);
    assert_eq!(r.positions, s.mesh.positions);
    assert!(r.velocities.iter().all(|v| *v == [0.0; 3]));
    assert_eq!(r.diagnostics.external_force, total);
    assert_eq!(r.diagnostics.external_work, 0.0);
}

#[test]
fn coupling_step_beyond_the_stable_step_is_sub_cycled() {
    let mut s = setup();
    s.dt = 2e-4;
    let n = s.mesh.positions.len();
    let mut m = by_name("membrane").unwrap();
    let reply = m.setup(s.clone()).unwrap();
    assert!(reply.stable_dt < s.dt);
    assert!(
        reply.substeps as f64 >= s.dt / reply.stable_dt,
        "{}",
        reply.substeps
    );
    m.advance(&input(0, n, s.dt)).unwrap();
    let mut r = StateReport::default();
    m.report(None, &mut r);
    assert!(r.positions.iter().flatten().all(|c| c.is_finite()));
    assert!(r.diagnostics.enclosed_volume > reply.initial.enclosed_volume);
}

#[test]
fn wrinkling_inflation_balances_pressure_work_at_the_default_step() {
    // The paper's tube inflated by the control-volume pressure (wrinkled and slack regions
    // appear): strain + kinetic energy must equal the pressure work. At the elastic safety
    // factor the taut/wrinkled chatter gains > 1 % here; the wrinkle-model default keeps it
    // well below.
    let s = StructureSetup {
        mesh: mesh::tube(0.01, 0.058, 16, 20, true, [0.0; 3]),
        pressure_load: PressureLoad::ControlVolume {
            pressure0: 1e5,
            volume0: 19.7e-6,
            tank_volume: 19.7e-6,
            kappa: 1.4,
        },
        ..setup()
    };
    let n = s.mesh.positions.len();
    let mut m = by_name("membrane").unwrap();
    m.setup(s).unwrap();
    let mut inp = StepInput {
        dt: 1e-6,
        forces: vec![[0.0; 3]; n],
        ..Default::default()
    };
    for k in 0..10_000u64 {
        inp.step = k;
        m.advance(&inp).unwrap();
    }
    let mut r = StateReport::default();
    m.report(None, &mut r);
    let d = r.diagnostics;
    assert!(d.wrinkled > 0.0 && d.pressure_work > 0.0);
    let balance = (d.strain_energy + d.kinetic_energy - d.pressure_work) / d.pressure_work;
    assert!(balance.abs() < 5e-3, "energy balance {balance}");
}
