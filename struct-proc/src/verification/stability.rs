//! `explicit-stability`: the printed stable time step against the measured limit.
//!
//! The exact limit of the central-difference scheme is `dt* = 2 / ω_max`, with ω_max the
//! largest eigenfrequency of the lumped-mass system linearised at the state (found by power
//! iteration on `M⁻¹ K`, K by central differences of the internal forces). The case checks
//! that the estimate `h_min / c` ([`crate::membrane_stable_dt`]) is conservative and close
//! (value = (dt* − dt_est)/dt*, must lie in [0, tolerance]), and that actual runs are stable at
//! 0.9 dt* and blow up at 1.1 dt*.

use super::{membrane_solver, result};
use crate::dynamics::ExplicitSolver;
use crate::film::FilmForces;
use crate::mesh;
use crate::vec3::{dot, V3};
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

/// Largest eigenfrequency ω_max [rad/s] of the lumped-mass system linearised at the current
/// state (free nodes only), by `iterations` power iterations from a fixed start vector.
pub fn max_frequency<M: FilmForces>(solver: &mut ExplicitSolver<M>, iterations: usize) -> f64 {
    let n = solver.x0.len();
    let x_ref = solver.state.x.clone();
    let free = solver.free_nodes().to_vec();
    let scale = solver
        .x0
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f64, |a, &b| a.max(b.abs()))
        .max(1e-30);
    let eps = 1e-7 * scale;
    // Start vector: a deterministic pseudo-random pattern.
    let mut u: Vec<V3> = vec![[0.0; 3]; n];
    let mut seed = 0x2545F4914F6CDD1Du64;
    for &i in &free {
        for c in 0..3 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            u[i as usize][c] = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
    }
    let mut fp = vec![[0.0; 3]; n];
    let mut fm = vec![[0.0; 3]; n];
    let mut lambda = 0.0;
    for _ in 0..iterations {
        let norm = u.iter().map(|v| dot(*v, *v)).sum::<f64>().sqrt();
        for v in &mut u {
            *v = [v[0] / norm, v[1] / norm, v[2] / norm];
        }
        for sign in [1.0, -1.0] {
            for &i in &free {
                let i = i as usize;
                for c in 0..3 {
                    solver.state.x[i][c] = x_ref[i][c] + sign * eps * u[i][c];
                }
            }
            solver.evaluate();
            let f = if sign > 0.0 { &mut fp } else { &mut fm };
            f.copy_from_slice(solver.internal_forces());
        }
        // w = M⁻¹ K u,  K u = −(f(x + εu) − f(x − εu)) / 2ε
        let mut w = vec![[0.0; 3]; n];
        let mut num = 0.0;
        for &i in &free {
            let i = i as usize;
            for c in 0..3 {
                w[i][c] = -(fp[i][c] - fm[i][c]) / (2.0 * eps) / solver.mass[i];
                num += w[i][c] * u[i][c];
            }
        }
        lambda = num;
        u = w;
    }
    solver.state.x.copy_from_slice(&x_ref);
    solver.evaluate();
    lambda.max(0.0).sqrt()
}

/// Runs `steps` sub-steps of size `dt` from a small deterministic perturbation and tells
/// whether the energy stayed bounded (grew less than 10³-fold).
fn stays_bounded(
    mut solver: ExplicitSolver<crate::membrane_film::MembraneFilm>,
    dt: f64,
    steps: usize,
) -> bool {
    let mut seed = 0x9E3779B97F4A7C15u64;
    let amp = 1e-6 * solver.film.elements[0].min_altitude;
    for &i in &solver.free_nodes().to_vec() {
        for c in 0..3 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            solver.state.x[i as usize][c] +=
                amp * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
        }
    }
    solver.evaluate();
    let e0 = solver.film.strain_energy() + solver.kinetic_energy();
    for _ in 0..steps {
        solver.substep(dt);
        if !solver.is_finite() {
            return false;
        }
    }
    let e = solver.film.strain_energy() + solver.kinetic_energy();
    e.is_finite() && e < 1e3 * e0
}

pub fn explicit_stability(quick: bool) -> CaseResult {
    let n = if quick { 8 } else { 16 };
    let mut m = mesh::rectangle(1.0, 1.0, n, n);
    // Keep the corners fixed only, so that in-plane and out-of-plane modes are all free.
    m.fixed = vec![0, n, n * (n + 1), n * (n + 1) + n];
    let material = Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    };
    let mut s = membrane_solver(&m, material, 10.0, false, PressureLoad::None, 0.0);
    let dt_est = s.film.stable_dt();
    let omega = max_frequency(&mut s, if quick { 300 } else { 600 });
    let dt_limit = 2.0 / omega;
    let steps = if quick { 3000 } else { 10000 };
    let stable_below = stays_bounded(s.clone(), 0.9 * dt_limit, steps);
    let unstable_above = !stays_bounded(s.clone(), 1.1 * dt_limit, steps);
    let stable_at_estimate = stays_bounded(s.clone(), dt_est, steps);
    let value = (dt_limit - dt_est) / dt_limit;
    result(
        "explicit-stability",
        "(dt_limit − dt_estimate)/dt_limit, dt_limit = 2/ω_max; must be ≥ 0, runs stable at \
         0.9·dt_limit and unstable at 1.1·dt_limit",
        value,
        0.35,
        value >= 0.0 && stable_below && unstable_above && stable_at_estimate,
    )
    .with("dt_estimate", dt_est)
    .with("dt_limit", dt_limit)
    .with("stable_at_0.9_limit", stable_below as u8 as f64)
    .with("unstable_at_1.1_limit", unstable_above as u8 as f64)
}
