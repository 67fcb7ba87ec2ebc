//! Total-energy conservation of an isolated gas (docs/verification.md): a periodic box with a smooth velocity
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

/// Tolerance of `energy-conservation` for `setup` run `steps` steps. The semi-discrete scheme
/// conserves energy exactly (every term is symmetric); what is left is RK4's truncation error,
/// of order 4 in dt (measured: the drift falls 16.3× per halving of dt at 6³, 13.5× at 10³
/// down to the round-off floor of 2e-14), of the size of the kinetic energy's share changed at
/// the flow's rate ω = 2π v0 / L over the run: (KE/E)·(ω dt)⁴·(ω T) (measured 4.0× and 4.6×
/// of it at 6³ and 10³: 1.66e-11 and 1.47e-12). The tolerance is 20× that estimate (a margin
/// of 4–5 over the measured drift) plus one rounding per particle per step, √N·steps·ε. A
/// term that does not conserve energy does not shrink with dt: an energy rate off by 1 ppm
/// drifts 7.6e-10 at 6³ (measured), nine times the tolerance.
pub fn energy_tolerance(setup: &FluidSetup, steps: u64) -> f64 {
    let (mut ke, mut e, mut v2max) = (0.0, 0.0, 0.0f64);
    for p in &setup.particles {
        let v2: f64 = p.velocity.iter().map(|v| v * v).sum();
        ke += 0.5 * p.mass * v2;
        e += p.mass * p.internal_energy + 0.5 * p.mass * v2;
        v2max = v2max.max(v2);
    }
    let l = setup.periodic[0].map_or(1.0, |(a, b)| b - a);
    // The flow's amplitude v0 along one axis: |v|² ≤ 3 v0².
    let omega = 2.0 * PI * (v2max / 3.0).sqrt() / l;
    let (wdt, wt) = (omega * setup.dt, omega * setup.dt * steps as f64);
    let n = setup.particles.len() as f64;
    20.0 * (ke / e) * wdt.powi(4) * wt + n.sqrt() * steps as f64 * f64::EPSILON
}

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

/// The `energy-conservation` case: 6³ (quick) or 10³ particles, 100 RK4 steps, against
/// [`energy_tolerance`].
pub fn energy_conservation(quick: bool) -> CaseResult {
    let n = if quick { 6 } else { 10 };
    let mut scheme = SchemeChoice::Improved.scheme(1.2, Integrator::Rk4);
    scheme.threads = 1;
    let tolerance = energy_tolerance(&energy_setup(n, scheme), 100);
    let metric = "relative total-energy drift (isolated periodic gas, RK4)";
    match energy_conservation_with(n, 100, scheme) {
        Ok((e, p, w)) => CaseResult::new("energy-conservation", metric, e, tolerance)
            .with("momentum_drift", p)
            .with("wall_seconds", w)
            .with("particles", (n * n * n) as f64),
        Err(m) => {
            let mut r = CaseResult::new(
                "energy-conservation",
                &format!("{metric} (run failed: {m})"),
                f64::NAN,
                tolerance,
            );
            r.passed = false;
            r
        }
    }
}
