//! Membrane-side boundary (MembraneBoundary::Mirror): next to a flat film the mirror particles
//! complete the kernel support, so the number density of the particles next to it matches the
//! interior; without the treatment (None, the paper) it is truncated to about half.

use fluid::geometry::cubic_lattice;
use fluid::setup::*;
use fluid::verification::SchemeChoice;
use fluid::FluidParticipant;
use protocol::geometry::TriMesh;
use protocol::participant::{Participant, StateReport, StepInput};

fn film_setup(boundary: MembraneBoundary) -> FluidSetup {
    let n = 8;
    let dx = 1.0 / n as f64;
    // Periodic in x and y; the film is the plane z = 0 (two triangles, normal +z into the gas).
    let particles = cubic_lattice([0.0; 3], [n, n, n], dx)
        .into_iter()
        .map(|position| ParticleInit {
            position,
            velocity: [0.0; 3],
            mass: dx * dx * dx,
            density: 1.0,
            internal_energy: 2.5,
        })
        .collect();
    let mesh = TriMesh {
        positions: vec![
            [-1.0, -1.0, 0.0],
            [2.0, -1.0, 0.0],
            [2.0, 2.0, 0.0],
            [-1.0, 2.0, 0.0],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        fixed: vec![],
    };
    let mut scheme = SchemeChoice::Paper.scheme(1.2 * dx, Integrator::Rk4);
    scheme.membrane_boundary = boundary;
    FluidSetup {
        scene: "film".into(),
        dim: 3,
        gas: Gas {
            kappa: 1.4,
            gas_constant: 1.0,
        },
        scheme,
        particles,
        walls: vec![],
        periodic: [Some((0.0, 1.0)), Some((0.0, 1.0)), None],
        mesh: Some(mesh),
        tracked: vec![0],
        dt: 1e-4,
        max_substeps: 8,
        domain: None,
        openings: Vec::new(),
    }
}

fn number_density_ratio(boundary: MembraneBoundary) -> (f64, f64) {
    let setup = film_setup(boundary);
    let mesh = setup.mesh.clone().unwrap();
    let mut p = FluidParticipant::new();
    p.setup(setup).unwrap();
    let input = StepInput {
        step: 0,
        dt: 1e-4,
        mesh_positions: mesh.positions.clone(),
        ..Default::default()
    };
    p.advance(&input).unwrap();
    let frame = p.output_frame();
    let nd = &frame
        .point_fields
        .iter()
        .find(|f| f.name == "number_density")
        .unwrap()
        .values;
    // Layer next to the film (k = 0) against a mid-height layer (k = 4).
    let n = 8;
    let layer = |k: usize| (0..n * n).map(|j| nd[k * n * n + j]).sum::<f64>() / (n * n) as f64;
    let mut r = StateReport::default();
    p.report(None, &mut r);
    (layer(0) / layer(4), r.positions[0][2])
}

#[test]
fn mirror_particles_complete_the_support_at_the_film() {
    let (with, z_with) = number_density_ratio(MembraneBoundary::Mirror);
    let (without, _) = number_density_ratio(MembraneBoundary::None);
    eprintln!("number density next to the film / interior: mirror {with:.4}, none {without:.4}");
    assert!((with - 1.0).abs() < 0.02, "mirror: {with}");
    assert!(without < 0.8, "none: {without}");
    assert!(z_with > 0.0, "particles stay on the gas side");
}

#[test]
fn mirror_needs_mesh_positions_of_the_right_length() {
    let mut p = FluidParticipant::new();
    p.setup(film_setup(MembraneBoundary::Mirror)).unwrap();
    let input = StepInput {
        step: 0,
        dt: 1e-4,
        mesh_positions: vec![[0.0; 3]; 3],
        ..Default::default()
    };
    assert!(p.advance(&input).is_err());
}
