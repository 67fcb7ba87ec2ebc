//! `explicit-stability`: the printed stable time step against the measured limit.
//!
//! The exact limit of the central-difference scheme is `dt* = 2 / ω_max`, with ω_max the
//! largest eigenfrequency of the lumped-mass system linearised at the state (found by power
//! iteration on `M⁻¹ K`, K by central differences of the internal forces). The case checks
//! that the estimate `h_min / c` ([`crate::membrane_stable_dt`]) is conservative
//! (value = (dt* − dt_est)/dt*, must lie in [0, tolerance]), and that actual runs confirm the
//! limit: stable at 0.9 dt* (and at the estimate), blown up at 1.1 dt*.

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
/// whether the energy stayed bounded (grew less than `growth`-fold).
fn stays_bounded(
    mut solver: ExplicitSolver<crate::membrane_film::MembraneFilm>,
    dt: f64,
    steps: usize,
    growth: f64,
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
    e.is_finite() && e < growth * e0
}

/// Estimate, limit and the two runs for one mesh: (dt_est, dt_limit, stable at 0.9·limit and
/// at the estimate, unstable at 1.1·limit).
fn check_mesh(
    m: &protocol::geometry::TriMesh,
    material: Material,
    tension: f64,
    iterations: usize,
    steps: usize,
) -> (f64, f64, bool, bool) {
    let mut s = membrane_solver(m, material, tension, false, PressureLoad::None, 0.0);
    let dt_est = s.film.stable_dt();
    let dt_limit = 2.0 / max_frequency(&mut s, iterations);
    let stable = stays_bounded(s.clone(), 0.9 * dt_limit, steps, 1e3)
        && stays_bounded(s.clone(), dt_est, steps, 1e3);
    let unstable = !stays_bounded(s, 1.1 * dt_limit, steps, 1e3);
    (dt_est, dt_limit, stable, unstable)
}

pub fn explicit_stability(quick: bool) -> CaseResult {
    explicit_stability_at(quick, None)
}

/// [`explicit_stability`] with the wrinkling film run at `wrinkle_safety` × its stable step
/// instead of the wrinkle model's default safety factor ([`crate::dynamics::safety_for`]); a
/// factor at which the film blows up must fail the case.
pub fn explicit_stability_at(quick: bool, wrinkle_safety: Option<f64>) -> CaseResult {
    // A pre-tensioned square with only its corners fixed (all in-plane and out-of-plane modes
    // free), and the paper's tube (polyimide, 24 × 30, fixed ring).
    let n = if quick { 8 } else { 16 };
    let mut square = mesh::rectangle(1.0, 1.0, n, n);
    square.fixed = vec![0, n, n * (n + 1), n * (n + 1) + n];
    let film = Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    };
    let polyimide = Material {
        young: 3e9,
        poisson: 0.34,
        thickness: 50e-6,
        density: 1420.0,
    };
    let tube = mesh::tube(0.01, 0.058, 24, 30, true, [0.0; 3]);
    let (iterations, steps) = if quick { (300, 2000) } else { (1000, 10000) };
    let a = check_mesh(&square, film, 10.0, iterations, steps);
    let b = check_mesh(
        &tube,
        polyimide,
        0.0,
        iterations,
        if quick { 600 } else { steps },
    );
    // A wrinkling film (sheared square, disturbed) at the default wrinkle-model safety.
    let sq = super::shear::sheared_square(8, 0.3);
    let safety = wrinkle_safety.unwrap_or(sq.safety);
    let h = safety * sq.film.stable_dt();
    let wrinkled_ok = stays_bounded(sq, h, if quick { 10_000 } else { 40_000 }, 1.5);
    let conservatism = |r: &(f64, f64, bool, bool)| (r.1 - r.0) / r.1;
    let value = conservatism(&a).max(conservatism(&b));
    let ok = [&a, &b].iter().all(|r| r.0 <= r.1 && r.2 && r.3) && wrinkled_ok;
    result(
        "explicit-stability",
        "how conservative the printed stable dt h_min/c is: max over meshes of \
         (dt_limit − dt_estimate)/dt_limit with dt_limit = 2/ω_max (power iteration); the \
         estimate must not exceed the limit, runs must be stable at the estimate and at \
         0.9·dt_limit and blow up at 1.1·dt_limit; a wrinkling film must stay bounded at the \
         wrinkle-model safety factor",
        value,
        0.5,
        ok,
    )
    .with("square_dt_estimate", a.0)
    .with("square_dt_limit", a.1)
    .with("tube_dt_estimate", b.0)
    .with("tube_dt_limit", b.1)
    .with("wrinkled_safety", safety)
    .with("wrinkled_bounded", wrinkled_ok as u8 as f64)
}
