//! Shock tubes beyond Sod as verification cases (`lax`, `toro-3`): the preset of
//! [`crate::shock_tube`] with the default gas scheme, L1 density error against the exact
//! solution.
//!
//! Tolerance: the method's expected error at the case's resolution with a margin. SPH with
//! artificial dissipation converges at first order or below at discontinuities, and the error
//! of one run oscillates about its trend as the fronts move across the lattice; the expected
//! error is the least-squares fit e = C N^(−order) over [`LEVELS`] (N/4 … N particles) evaluated
//! at N, and the tolerance is [`MARGIN`] times that. The convergence test in
//! `tests/verification.rs` checks the order itself.

use crate::gas_scheme::GasParams;
use crate::shock_tube::{self, Problem, Request};
use protocol::verify::CaseResult;

/// Tolerance over the expected error (the fit at the case's resolution).
pub const MARGIN: f64 = 1.25;

/// Particle counts of the convergence fit, as fractions of the preset's.
pub const LEVELS: [f64; 3] = [0.25, 0.5, 1.0];

/// Expected errors (the fit at the preset's count, measured with the default scheme by
/// [`convergence`]) and the observed orders they came with: (preset, expected error, order).
pub const EXPECTED: &[(&str, f64, f64)] = &[("lax", 5.42e-3, 0.85), ("toro-3", 2.11e-2, 0.51)];

/// The tolerance of a tube case: [`MARGIN`] × its expected error.
pub fn tolerance(preset: &str) -> f64 {
    EXPECTED
        .iter()
        .find(|e| e.0 == preset)
        .map_or(f64::NAN, |e| MARGIN * e.1)
}

fn problem(preset: &str, particles: Option<usize>) -> Result<Problem, String> {
    let params = GasParams::default();
    Problem::resolve(
        &Request {
            preset: Some(preset.into()),
            particles,
            ..Request::default()
        },
        params.eta,
    )
}

/// L1 density error of `preset` with the default scheme at `particles` (None: the preset's).
pub fn density_error(preset: &str, particles: Option<usize>) -> Result<(f64, f64, usize), String> {
    let p = problem(preset, particles)?;
    let o = shock_tube::run(&p, &GasParams::default().scheme())?;
    Ok((o.errors.rho, o.wall_seconds, p.particles))
}

/// (particles, error) at each level, C and the order of the fit e = C N^(−order).
pub type Convergence = (Vec<(usize, f64)>, f64, f64);

/// Errors at [`LEVELS`] of the preset's count, and the least-squares (C, order) of
/// e = C N^(−order); the expected error at the preset's count is C N^(−order).
pub fn convergence(preset: &str) -> Result<Convergence, String> {
    let n = problem(preset, None)?.particles;
    let mut pts = Vec::new();
    for f in LEVELS {
        let k = (f * n as f64).round() as usize;
        pts.push((k, density_error(preset, Some(k))?.0));
    }
    let (c, order) = fit(&pts);
    Ok((pts, c, order))
}

/// Least-squares fit of e = C N^(−order) to (N, e): (C, order).
pub fn fit(pts: &[(usize, f64)]) -> (f64, f64) {
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .map(|&(n, e)| ((n as f64).ln(), e.ln()))
        .collect();
    let m = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / m,
        xy.iter().map(|p| p.1).sum::<f64>() / m,
    );
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &xy {
        sxy += (p.0 - mx) * (p.1 - my);
        sxx += (p.0 - mx) * (p.0 - mx);
    }
    let slope = sxy / sxx;
    ((my - slope * mx).exp(), -slope)
}

const METRIC: &str = "L1 density error (volume-weighted, over the window)";

/// The case `name` (= its preset): the error at the preset's count against [`tolerance`].
pub fn case(name: &str) -> CaseResult {
    let tol = tolerance(name);
    match density_error(name, None) {
        Ok((e, w, n)) => CaseResult::new(name, METRIC, e, tol)
            .with("wall_seconds", w)
            .with("particles", n as f64),
        Err(m) => {
            let mut r =
                CaseResult::new(name, &format!("{METRIC} (run failed: {m})"), f64::NAN, tol);
            r.passed = false;
            r
        }
    }
}

/// The `lax` case.
pub fn lax(_quick: bool) -> CaseResult {
    case("lax")
}

/// The `toro-3` case (the left half of the blast wave).
pub fn toro_3(_quick: bool) -> CaseResult {
    case("toro-3")
}
