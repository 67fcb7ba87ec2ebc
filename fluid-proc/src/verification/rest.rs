//! Gas at rest in a closed walled box (SPEC §6): it must stay at rest, pressure uniform, number
//! density steady. Metric: max speed / c after the run; the number-density drift
//! max_i |n_i(T)/n_i(0) − 1| must stay ≤ 1 %.
//!
//! The simple cubic lattice is an *unstable* equilibrium of SPH (Lombardi et al. 1999): round-off
//! grows into a lattice rearrangement at ≈0.1 c within ≈10³ steps, with or without walls. So the
//! case first relaxes the lattice by damped dynamics (velocities scaled by `damping` each step,
//! `relax_steps` steps; start from the lattice plus a 10⁻⁵ c velocity noise to leave the unstable
//! point), then sets the velocities to zero and runs the undamped scheme for `steps` steps from
//! that equilibrium.

use super::scenes::paper_tank;
use crate::diagnostics::diagnostics;
use crate::geometry::{box_walls, cubic_lattice};
use crate::setup::*;
use crate::solver::Solver;
use protocol::verify::CaseResult;

pub const REST_TOLERANCE: f64 = 1e-3;
pub const DRIFT_TOLERANCE: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestParams {
    /// Particles per box edge (6 is the paper's tank).
    pub n: usize,
    pub steps: u64,
    pub integrator: Integrator,
    /// Coupling step [s].
    pub dt: f64,
    /// Relative velocity noise (fraction of c).
    pub noise: f64,
    /// Damped relaxation steps before the measured run (0: start from the lattice).
    pub relax_steps: u64,
    /// Velocity factor per relaxation step.
    pub damping: f64,
}

impl RestParams {
    pub fn quick() -> RestParams {
        RestParams {
            n: 4,
            steps: 10_000,
            integrator: Integrator::Leapfrog,
            dt: 2e-6,
            noise: 1e-5,
            relax_steps: 3000,
            damping: 0.98,
        }
    }
    /// The paper's tank and scheme: 6³ particles, RK4, dt = 1 µs.
    pub fn paper() -> RestParams {
        RestParams {
            n: 6,
            steps: 10_000,
            integrator: Integrator::Rk4,
            dt: 1e-6,
            noise: 1e-5,
            relax_steps: 6000,
            damping: 0.99,
        }
    }
}

/// A deterministic uniform variate in [−1, 1) (LCG), for noise.
pub fn noise_pub(state: &mut u64) -> f64 {
    noise(state)
}

/// Deterministic noise.
pub(crate) fn noise(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// The rest-box setup: the paper tank geometry with n³ particles.
pub fn rest_setup(p: &RestParams) -> FluidSetup {
    let mut s = paper_tank(p.integrator);
    if p.n != 6 {
        let dx = 4.501e-3;
        let edge = p.n as f64 * dx;
        let min = [-0.5 * edge, -0.5 * edge, -edge];
        let max = [0.5 * edge, 0.5 * edge, 0.0];
        let proto = s.particles[0];
        s.particles = cubic_lattice(min, [p.n; 3], dx)
            .into_iter()
            .map(|position| ParticleInit { position, ..proto })
            .collect();
        s.walls = box_walls(min, max, dx, 3, &[])
            .into_iter()
            .map(|w| WallParticle {
                position: w.position,
                normal: w.normal,
                layer: w.layer,
                mass: proto.mass,
                density: proto.density,
            })
            .collect();
        s.domain = Some(protocol::geometry::Aabb { min, max }.grown(edge));
    }
    let c = (1.4f64 * (1.4 - 1.0) * s.particles[0].internal_energy).sqrt();
    let mut st = 7u64;
    for q in s.particles.iter_mut() {
        for k in 0..3 {
            q.velocity[k] = p.noise * c * noise(&mut st);
        }
    }
    s.dt = p.dt;
    s.scene = "rest-box".into();
    s
}

fn max_speed(s: &Solver) -> f64 {
    s.run
        .cur
        .v
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max)
}

/// Runs the rest box: (max speed / c, number-density drift, pressure spread / mean, wall s).
pub fn rest_box_with(p: &RestParams) -> Result<(f64, f64, f64, f64), String> {
    let setup = rest_setup(p);
    crate::validate::validate(&setup)?;
    let c = (1.4f64 * 0.4 * setup.particles[0].internal_energy).sqrt();
    let mut s = Solver::new(&setup)?;
    for _ in 0..p.relax_steps {
        s.advance(&[], &[])?;
        for v in s.run.cur.v.iter_mut() {
            *v = v.map(|x| x * p.damping);
        }
    }
    for v in s.run.cur.v.iter_mut() {
        *v = [0.0; 3];
    }
    // Restart the clock from the relaxed state (its rates are re-evaluated by the solver).
    s.restart()?;
    let nd0 = s.run.eval.number_density.clone();
    let t0 = std::time::Instant::now();
    for _ in 0..p.steps {
        s.advance(&[], &[])?;
    }
    let wall = t0.elapsed().as_secs_f64();
    let drift = s
        .run
        .eval
        .number_density
        .iter()
        .zip(&nd0)
        .map(|(a, b)| (a / b - 1.0).abs())
        .fold(0.0, f64::max);
    let d = diagnostics(&s);
    let spread = (d.pressure_max - d.pressure_min) / d.pressure_mean;
    Ok((max_speed(&s) / c, drift, spread, wall))
}

/// The `rest-box` case (quick: 4³ particles, leapfrog; full: the paper tank, RK4, 10⁴ steps).
pub fn rest_box(quick: bool) -> CaseResult {
    let p = if quick {
        RestParams::quick()
    } else {
        RestParams::paper()
    };
    let metric = "max speed / sound speed after 10^4 steps (number-density drift <= 1 %)";
    match rest_box_with(&p) {
        Ok((v, drift, spread, w)) => {
            let mut r = CaseResult::new("rest-box", metric, v, REST_TOLERANCE)
                .with("number_density_drift", drift)
                .with("pressure_spread", spread)
                .with("wall_seconds", w)
                .with("particles", (p.n * p.n * p.n) as f64);
            r.passed = r.passed && drift <= DRIFT_TOLERANCE;
            r
        }
        Err(m) => {
            let mut r = CaseResult::new(
                "rest-box",
                &format!("{metric} (run failed: {m})"),
                f64::NAN,
                REST_TOLERANCE,
            );
            r.passed = false;
            r
        }
    }
}
