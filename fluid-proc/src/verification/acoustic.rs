//! Standing acoustic wave (SPEC §6). A closed box of length L has the fundamental c/(2L); the
//! same mode lives in a periodic box of length 2L: v(x, t) = A c sin(πx/L) cos(ωt), ω = πc/L.
//! The modal amplitude a(t) = Σ m_i v_i sin(πx_i/L) is tracked; its zero crossings (linearly
//! interpolated) give the period. Metric: |f − c/(2L)| / (c/(2L)), c = √(γ p/ρ).

use super::run_isolated;
use super::scenes::SchemeChoice;
use crate::setup::*;
use protocol::verify::CaseResult;
use std::f64::consts::PI;

pub const ACOUSTIC_TOLERANCE: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcousticParams {
    /// Particles over the periodic length 2L.
    pub n: usize,
    /// Steps per period (coupling steps).
    pub steps_per_period: u64,
    pub periods: f64,
    pub scheme: Scheme,
    /// Velocity amplitude as a fraction of c.
    pub amplitude: f64,
}

impl AcousticParams {
    pub fn new(n: usize) -> AcousticParams {
        AcousticParams {
            n,
            steps_per_period: 6 * n as u64,
            periods: 2.0,
            // h = 2 dx: in 1-D, h = 1.2 dx (≈5 neighbours) has a kernel-gradient consistency
            // error Σ_j V_j x_ji ∂_x W_ij − 1 ≈ 2 % that raises the wave speed by ≈3 %.
            scheme: SchemeChoice::Paper.scheme(2.0, Integrator::Rk4),
            amplitude: 1e-3,
        }
    }
}

/// Runs the wave: (relative frequency error, wall seconds).
pub fn acoustic_with(p: &AcousticParams) -> Result<(f64, f64), String> {
    let (l, rho, pr, gamma) = (1.0f64, 1.0f64, 1.0f64, 1.4f64);
    let c = (gamma * pr / rho).sqrt();
    let dx = 2.0 * l / p.n as f64;
    let mut scheme = p.scheme;
    if let SmoothingLength::Fixed { h } = scheme.smoothing {
        scheme.smoothing = SmoothingLength::Fixed { h: h * dx };
    }
    let particles = (0..p.n)
        .map(|i| {
            let x = (i as f64 + 0.5) * dx;
            ParticleInit {
                position: [x, 0.0, 0.0],
                velocity: [p.amplitude * c * (PI * x / l).sin(), 0.0, 0.0],
                mass: rho * dx,
                density: rho,
                internal_energy: pr / ((gamma - 1.0) * rho),
            }
        })
        .collect();
    let period = 2.0 * l / c;
    let steps = (p.periods * p.steps_per_period as f64).ceil() as u64;
    let setup = FluidSetup {
        scene: "acoustic".into(),
        dim: 1,
        gas: Gas {
            kappa: gamma,
            gas_constant: 1.0,
        },
        scheme,
        particles,
        walls: vec![],
        periodic: [Some((0.0, 2.0 * l)), None, None],
        mesh: None,
        tracked: vec![],
        dt: period / p.steps_per_period as f64,
        max_substeps: 64,
        domain: None,
        openings: Vec::new(),
    };
    let dt = setup.dt;
    let mut prev = (0.0, 0.0f64);
    let mut crossings = Vec::new();
    let mut first = true;
    let run = run_isolated(&setup, steps, |s| {
        let a: f64 = (0..s.run.cur.len())
            .map(|i| s.phys.mass[i] * s.run.cur.v[i][0] * (PI * s.run.cur.x[i][0] / l).sin())
            .sum();
        let t = s.run.step as f64 * dt;
        if first {
            first = false;
        } else if prev.1 * a < 0.0 || (a == 0.0 && prev.1 != 0.0) {
            crossings.push(prev.0 + (t - prev.0) * prev.1 / (prev.1 - a));
        }
        prev = (t, a);
        true
    })
    .map_err(|e| e.to_string())?;
    if crossings.len() < 2 {
        return Err(format!(
            "only {} zero crossings of the modal amplitude",
            crossings.len()
        ));
    }
    let half_periods = (crossings.len() - 1) as f64;
    let measured = 2.0 * (crossings[crossings.len() - 1] - crossings[0]) / half_periods;
    let f = 1.0 / measured;
    let exact = c / (2.0 * l);
    Ok(((f - exact).abs() / exact, run.wall_seconds))
}

/// The `acoustic` case: 200 (quick) or 400 particles over the periodic length 2L, two periods.
pub fn acoustic(quick: bool) -> CaseResult {
    let p = AcousticParams::new(if quick { 200 } else { 400 });
    let metric = "relative error of the standing-wave frequency c/(2L)";
    match acoustic_with(&p) {
        Ok((e, w)) => CaseResult::new("acoustic", metric, e, ACOUSTIC_TOLERANCE)
            .with("wall_seconds", w)
            .with("particles", p.n as f64),
        Err(m) => {
            let mut r = CaseResult::new(
                "acoustic",
                &format!("{metric} (run failed: {m})"),
                f64::NAN,
                ACOUSTIC_TOLERANCE,
            );
            r.passed = false;
            r
        }
    }
}
