//! Total-energy conservation of an isolated gas (SPEC §6): a periodic box with a smooth velocity
//! field v = 0.1 c (sin 2πy/L, sin 2πz/L, sin 2πx/L), integrated with RK4 and the improved
//! scheme (variable h with grad-h, viscosity switch, conductivity: every term is conservative).
//! Metric: |E(T) − E(0)| / E(0), E = Σ m (e + ½v²).

use super::run_isolated;
use super::scenes::SchemeChoice;
use crate::diagnostics::diagnostics;
use crate::geometry::cubic_lattice;
use crate::setup::*;
use protocol::verify::CaseResult;
use std::f64::consts::PI;

pub const ENERGY_TOLERANCE: f64 = 1e-6;

/// Periodic box of n³ particles: the setup.
pub fn energy_setup(n: usize, scheme: Scheme) -> FluidSetup {
    let (rho, p, gamma) = (1.0f64, 1.0f64, 1.4f64);
    let c = (gamma * p / rho).sqrt();
    let l = 1.0;
    let dx = l / n as f64;
    let mut scheme = scheme;
    if let SmoothingLength::Fixed { h } = scheme.smoothing {
        scheme.smoothing = SmoothingLength::Fixed { h: h * dx };
    }
    let particles = cubic_lattice([0.0; 3], [n; 3], dx)
        .into_iter()
        .map(|x| ParticleInit {
            position: x,
            velocity: [
                0.1 * c * (2.0 * PI * x[1] / l).sin(),
                0.1 * c * (2.0 * PI * x[2] / l).sin(),
                0.1 * c * (2.0 * PI * x[0] / l).sin(),
            ],
            mass: rho * dx * dx * dx,
            density: rho,
            internal_energy: p / ((gamma - 1.0) * rho),
        })
        .collect();
    // dt at about a third of the CFL step (signal velocity ≈ 2c).
    let dt = 0.1 * 1.2 * dx / (2.0 * c);
    FluidSetup {
        scene: "energy-conservation".into(),
        dim: 3,
        gas: Gas {
            kappa: gamma,
            gas_constant: 1.0,
        },
        scheme,
        particles,
        walls: vec![],
        periodic: [Some((0.0, l)); 3],
        mesh: None,
        tracked: vec![0],
        dt,
        max_substeps: 64,
        domain: None,
        openings: Vec::new(),
    }
}

/// Runs the box: (relative energy drift, relative momentum drift, wall seconds).
pub fn energy_conservation_with(
    n: usize,
    steps: u64,
    scheme: Scheme,
) -> Result<(f64, f64, f64), String> {
    let setup = energy_setup(n, scheme);
    let probe = crate::solver::Solver::new(&setup)?;
    let d0 = diagnostics(&probe);
    let e0 = d0.internal_energy + d0.kinetic_energy;
    let pscale: f64 = (0..setup.particles.len())
        .map(|i| {
            setup.particles[i].mass
                * setup.particles[i]
                    .velocity
                    .iter()
                    .map(|v| v * v)
                    .sum::<f64>()
                    .sqrt()
        })
        .sum();
    let run = run_isolated(&setup, steps, |_| true).map_err(|e| e.to_string())?;
    let d = diagnostics(&run.solver);
    let e1 = d.internal_energy + d.kinetic_energy;
    let dp = (0..3)
        .map(|k| (d.momentum[k] - d0.momentum[k]).abs())
        .fold(0.0, f64::max);
    Ok(((e1 - e0).abs() / e0, dp / pscale, run.wall_seconds))
}

/// The `energy-conservation` case: 6³ (quick) or 10³ particles, 100 RK4 steps.
pub fn energy_conservation(quick: bool) -> CaseResult {
    let n = if quick { 6 } else { 10 };
    let mut scheme = SchemeChoice::Improved.scheme(1.2, Integrator::Rk4);
    scheme.threads = 1;
    let metric = "relative total-energy drift (isolated periodic gas, RK4)";
    match energy_conservation_with(n, 100, scheme) {
        Ok((e, p, w)) => CaseResult::new("energy-conservation", metric, e, ENERGY_TOLERANCE)
            .with("momentum_drift", p)
            .with("wall_seconds", w)
            .with("particles", (n * n * n) as f64),
        Err(m) => {
            let mut r = CaseResult::new(
                "energy-conservation",
                &format!("{metric} (run failed: {m})"),
                f64::NAN,
                ENERGY_TOLERANCE,
            );
            r.passed = false;
            r
        }
    }
}
