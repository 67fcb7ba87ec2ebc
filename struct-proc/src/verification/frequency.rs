//! `membrane-frequency`: free vibration of a pre-tensioned square membrane.
//!
//! A square of edge a under isotropic tension N, edges fixed, vibrates out of plane with the
//! wave speed `c = sqrt(N / (ρ t))`; its fundamental mode sin(πx/a) sin(πy/a) has
//! `f₁₁ = (c/2) √2 / a`. The mesh is started at rest in that shape with a tiny amplitude
//! (10⁻⁶ a: the stretching nonlinearity shifts f by ~(w/a)² E/S0, negligible) and run with the
//! explicit solver, undamped. The modal coordinate `q(t) = Σ m_i w_i φ_i` (which filters the
//! other modes the initial shape excites slightly) is timed by its zero crossings (linear
//! interpolation), over several periods.

use super::{membrane_solver, result};
use crate::film::FilmForces;
use crate::mesh;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;
use std::f64::consts::PI;

pub fn membrane_frequency(quick: bool) -> CaseResult {
    let n = if quick { 16 } else { 32 };
    let periods = if quick { 3 } else { 6 };
    let a = 1.0;
    let material = Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    };
    let tension = 10.0; // N/m: S0/E = 1 %.
    let m = mesh::rectangle(a, a, n, n);
    let mut s = membrane_solver(&m, material, tension, true, PressureLoad::None, 0.0);
    let phi: Vec<f64> = m
        .positions
        .iter()
        .map(|p| (PI * p[0] / a).sin() * (PI * p[1] / a).sin())
        .collect();
    for (x, f) in s.state.x.iter_mut().zip(&phi) {
        x[2] = 1e-6 * a * f;
    }
    s.evaluate();
    let c = (tension / (material.density * material.thickness)).sqrt();
    let f_exact = 0.5 * c * 2f64.sqrt() / a;
    let dt = s.safety * s.film.stable_dt();
    let steps = (periods as f64 / f_exact / dt).ceil() as usize + 1;
    let modal = |x: &[[f64; 3]], mass: &[f64]| -> f64 {
        x.iter()
            .zip(mass)
            .zip(&phi)
            .map(|((x, m), f)| m * x[2] * f)
            .sum()
    };
    let mut q_prev = modal(&s.state.x, &s.mass);
    let mut crossings = Vec::new();
    for k in 0..steps {
        s.substep(dt);
        let q = modal(&s.state.x, &s.mass);
        if q_prev * q < 0.0 || (q == 0.0 && q_prev != 0.0) {
            crossings.push(dt * (k as f64 + q_prev / (q_prev - q)));
        }
        q_prev = q;
    }
    let (f_measured, ok) = if crossings.len() >= 3 {
        let span = crossings[crossings.len() - 1] - crossings[0];
        (0.5 * (crossings.len() - 1) as f64 / span, true)
    } else {
        (0.0, false)
    };
    let err = (f_measured - f_exact).abs() / f_exact;
    result(
        "membrane-frequency",
        "relative error of the fundamental frequency of a pre-tensioned square membrane \
         against (c/2)·√2/a, c = sqrt(N/(ρ t))",
        err,
        1e-2,
        ok,
    )
    .with("f_measured", f_measured)
    .with("f_exact", f_exact)
    .with("half_periods", crossings.len().saturating_sub(1) as f64)
}
