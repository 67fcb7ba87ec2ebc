//! Gas at rest in a closed walled box (docs/verification.md): it must stay at rest, pressure uniform, number
//! density steady. Metric: max speed / c after the run; the number-density drift
//! max_i |n_i(T)/n_i(0) − 1| must stay ≤ 1 %.
//!
//! The simple cubic lattice is an *unstable* equilibrium of SPH (Lombardi et al. 1999): round-off
//! grows into a lattice rearrangement at ≈0.1 c within ≈10³ steps, with or without walls. So the
//! case first relaxes the gas to a stable equilibrium by dynamic relaxation with kinetic damping
//! (Cundall; Barnes for form-finding): the scheme's own dynamics, velocities scaled by `damping`
//! each step and set to zero whenever the power Σ m a·v of the forces turns negative (the
//! kinetic energy has passed a peak), from the lattice with every coordinate moved by up to
//! `jitter` dx (deterministic) to leave the unstable point. It stops once the residual
//! max |a| h / c² ≤ `relax_residual` (the case fails if `relax_steps` steps do not get there),
//! then sets the velocities to zero and runs the undamped scheme for `steps` steps from that
//! equilibrium. A constant damping alone (0.99 per step) leaves the gas
//! drifting between rearrangements: after 6000 such steps the paper tank reached 2·10⁻² c.

use super::scenes::paper_tank;
use crate::diagnostics::diagnostics;
use crate::geometry::{box_walls, cubic_lattice};
use crate::setup::*;
use crate::solver::Solver;
use protocol::verify::CaseResult;

pub const REST_TOLERANCE: f64 = 1e-6;
pub const DRIFT_TOLERANCE: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestParams {
    /// Particles per box edge (6 is the paper's tank).
    pub n: usize,
    pub steps: u64,
    pub integrator: Integrator,
    /// Coupling step [s].
    pub dt: f64,
    /// Initial displacement of each coordinate, up to this fraction of the spacing.
    pub jitter: f64,
    /// Most relaxation steps before the measured run (0: start from the lattice).
    pub relax_steps: u64,
    /// Velocity factor per relaxation step (besides the kinetic damping).
    pub damping: f64,
    /// The relaxation stops once max |a| h / c² is at most this.
    pub relax_residual: f64,
}

impl RestParams {
    pub fn quick() -> RestParams {
        RestParams {
            n: 4,
            steps: 10_000,
            integrator: Integrator::Leapfrog,
            dt: 2e-6,
            jitter: 0.05,
            relax_steps: 10_000,
            damping: 0.999,
            relax_residual: 1e-8,
        }
    }
    /// The paper's tank and scheme: 6³ particles, RK4, dt = 1 µs.
    pub fn paper() -> RestParams {
        RestParams {
            n: 6,
            steps: 10_000,
            integrator: Integrator::Rk4,
            dt: 1e-6,
            jitter: 0.05,
            relax_steps: 30_000,
            damping: 0.999,
            relax_residual: 1e-8,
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
    let dx = 4.501e-3;
    if p.n != 6 {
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
    let mut st = 7u64;
    for q in s.particles.iter_mut() {
        for k in 0..3 {
            q.position[k] += p.jitter * dx * noise(&mut st);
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

/// The outcome of [`rest_box_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestOutcome {
    /// Max speed / c at the end of the measured run.
    pub speed: f64,
    /// Number-density drift max_i |n_i(T)/n_i(0) − 1|.
    pub drift: f64,
    /// Pressure spread (max − min) / mean at the end.
    pub spread: f64,
    /// Relaxation steps taken and the residual max |a| h / c² reached.
    pub relax_steps: u64,
    pub relax_residual: f64,
    /// Wall time of the measured run [s].
    pub wall: f64,
}

/// max_i |a_i| h_i / c²: the residual force of the current state, dimensionless.
fn residual(s: &Solver, c: f64) -> f64 {
    let a = &s.run.eval.acc;
    a.iter()
        .zip(&s.run.cur.h)
        .map(|(a, h)| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() * h)
        .fold(0.0, f64::max)
        / (c * c)
}

/// Dynamic relaxation with kinetic damping (see the module note): returns the steps taken
/// and the residual reached.
fn relax(s: &mut Solver, p: &RestParams, c: f64) -> Result<(u64, f64), String> {
    let mut r = residual(s, c);
    let mut k = 0;
    while k < p.relax_steps && r > p.relax_residual {
        s.advance(&[], &[])?;
        k += 1;
        let run = &mut s.run;
        let power: f64 = run
            .cur
            .v
            .iter()
            .zip(&run.eval.acc)
            .zip(&s.phys.mass)
            .map(|((v, a), m)| m * (v[0] * a[0] + v[1] * a[1] + v[2] * a[2]))
            .sum();
        let f = if power < 0.0 { 0.0 } else { p.damping };
        for v in run.cur.v.iter_mut() {
            *v = v.map(|x| x * f);
        }
        r = residual(s, c);
    }
    Ok((k, r))
}

/// Runs the rest box.
pub fn rest_box_with(p: &RestParams) -> Result<RestOutcome, String> {
    let setup = rest_setup(p);
    crate::validate::validate(&setup)?;
    let c = (1.4f64 * 0.4 * setup.particles[0].internal_energy).sqrt();
    let mut s = Solver::new(&setup)?;
    let (relax_steps, relax_residual) = relax(&mut s, p, c)?;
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
    Ok(RestOutcome {
        speed: max_speed(&s) / c,
        drift,
        spread: (d.pressure_max - d.pressure_min) / d.pressure_mean,
        relax_steps,
        relax_residual,
        wall,
    })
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
        Ok(o) => {
            let mut r = CaseResult::new("rest-box", metric, o.speed, REST_TOLERANCE)
                .with("number_density_drift", o.drift)
                .with("pressure_spread", o.spread)
                .with("relax_steps", o.relax_steps as f64)
                .with("relax_residual", o.relax_residual)
                .with("wall_seconds", o.wall)
                .with("particles", (p.n * p.n * p.n) as f64);
            // The measured run must start from a converged relaxation.
            r.passed =
                r.passed && o.drift <= DRIFT_TOLERANCE && o.relax_residual <= p.relax_residual;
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
