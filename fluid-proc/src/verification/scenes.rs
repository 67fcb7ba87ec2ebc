//! Setups shared by the cases, tests and benches: the paper's tank and scheme presets.

use crate::geometry::{box_walls, cubic_lattice};
use crate::setup::*;

/// Scheme presets: the paper's configuration and the improved one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SchemeChoice {
    /// Fixed h, continuity density, RK4, no viscosity (the paper).
    Paper,
    /// Variable h with grad-h, summation density, Morris–Monaghan viscosity, conductivity.
    Improved,
}

impl SchemeChoice {
    pub fn scheme(self, h: f64, integrator: Integrator) -> Scheme {
        match self {
            SchemeChoice::Paper => Scheme {
                kernel: KernelKind::CubicSpline,
                smoothing: SmoothingLength::Fixed { h },
                density: DensityMode::Continuity,
                integrator,
                viscosity: Viscosity {
                    alpha: 0.0,
                    beta: 0.0,
                    switch: ViscositySwitch::None,
                    conductivity: 0.0,
                },
                energy_equation: true,
                courant: 0.3,
                membrane_boundary: MembraneBoundary::None,
                formulation: Formulation::Standard,
                threads: 1,
            },
            SchemeChoice::Improved => Scheme {
                kernel: KernelKind::CubicSpline,
                smoothing: SmoothingLength::Variable { eta: h },
                density: DensityMode::Summation,
                integrator,
                viscosity: Viscosity {
                    alpha: 1.0,
                    beta: 2.0,
                    switch: ViscositySwitch::MorrisMonaghan {
                        alpha_min: 0.1,
                        decay: 0.1,
                    },
                    conductivity: 1.0,
                },
                energy_equation: true,
                courant: 0.3,
                membrane_boundary: MembraneBoundary::None,
                formulation: Formulation::Standard,
                threads: 1,
            },
        }
    }
}

/// The paper's tank at rest (docs/physics.md, "The reference scene"): 6×6×6 particles at dx = 4.501 mm in the 27.01 mm cube,
/// h = 1.2 dx, 3 wall layers, 100 kPa, 293.15 K, air; e0 = p/((κ − 1) ρ0).
pub fn paper_tank(integrator: Integrator) -> FluidSetup {
    rest_tank(integrator, KernelKind::CubicSpline, 1.2)
}

/// The paper's tank with another kernel and h = `h_dx`·dx: as many wall layers as the
/// support needs (3 for the paper's 1.2 dx, whose third lies beyond it).
pub fn rest_tank(integrator: Integrator, kernel: KernelKind, h_dx: f64) -> FluidSetup {
    let dx = 4.501e-3;
    let n = 6;
    let edge = n as f64 * dx;
    let kappa = 1.4;
    let r_gas = 287.05;
    let p0 = 100e3;
    let t0 = 293.15;
    let rho0 = p0 / (r_gas * t0);
    let e0 = p0 / ((kappa - 1.0) * rho0);
    let mass = rho0 * dx * dx * dx;
    let min = [-0.5 * edge, -0.5 * edge, -edge];
    let max = [0.5 * edge, 0.5 * edge, 0.0];
    let particles = cubic_lattice(min, [n, n, n], dx)
        .into_iter()
        .map(|position| ParticleInit {
            position,
            velocity: [0.0; 3],
            mass,
            density: rho0,
            internal_energy: e0,
        })
        .collect();
    let layers = ((2.0 * h_dx).ceil() as u32).max(3);
    let walls = box_walls(min, max, dx, layers, &[])
        .into_iter()
        .map(|w| WallParticle {
            position: w.position,
            normal: w.normal,
            layer: w.layer,
            mass,
            density: rho0,
        })
        .collect();
    FluidSetup {
        scene: "paper-tank".into(),
        dim: 3,
        gas: Gas {
            kappa,
            gas_constant: r_gas,
        },
        scheme: Scheme {
            kernel,
            ..SchemeChoice::Paper.scheme(h_dx * dx, integrator)
        },
        particles,
        walls,
        periodic: [None; 3],
        mesh: None,
        tracked: vec![0],
        dt: 1e-6,
        max_substeps: 16,
        domain: Some(protocol::geometry::Aabb { min, max }.grown(edge)),
        openings: Vec::new(),
    }
}
