//! `sphere`: a St. Venant–Kirchhoff spherical membrane inflated to a large stretch.
//!
//! Equibiaxial stretch λ: Green–Lagrange strain ε = (λ² − 1)/2, 2nd PK stress
//! S = E ε / (1 − ν), membrane force per current length t S (the area ratio λ² cancels the
//! push-forward λ²), and the equilibrium of a half sphere `p π r² = 2π r t S` with r = λR gives
//!
//! ```text
//! p = E t (λ² − 1) / (R (1 − ν) λ)
//! ```
//!
//! The icosphere is loaded with the p of λ = 1.5 and relaxed; the measured stretch is the mean
//! node radius over R. Value: relative error of the radial displacement (λ_h − λ)/(λ − 1) on
//! the finer mesh; the case also requires second-order convergence between two meshes (the
//! observed order log₂(e_coarse / e_fine) ≥ 1.8, each subdivision halving h).

use super::{membrane_solver, result, static_taut};
use crate::mesh;
use crate::vec3::norm;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

const LAMBDA: f64 = 1.5;

/// Relative error of the radial displacement on an icosphere of `subdivisions`, and whether
/// the relaxation converged with every element taut.
fn sphere_error(subdivisions: u32) -> (f64, bool, usize) {
    let (r, material) = (
        1.0,
        Material {
            young: 1e6,
            poisson: 0.3,
            thickness: 1e-3,
            density: 1000.0,
        },
    );
    let p = material.young * material.thickness * (LAMBDA * LAMBDA - 1.0)
        / (r * (1.0 - material.poisson) * LAMBDA);
    let m = mesh::sphere(r, subdivisions);
    let mut s = membrane_solver(
        &m,
        material,
        0.0,
        true,
        PressureLoad::Constant { pressure: p },
        0.0,
    );
    let node_force = p * 4.0 * std::f64::consts::PI * r * r / m.positions.len() as f64;
    let (relaxed, taut) = static_taut(&mut s, node_force, 1e-7, 200_000);
    let mean_r = s.state.x.iter().map(|x| norm(*x)).sum::<f64>() / s.state.x.len() as f64;
    let err = ((mean_r / r - LAMBDA) / (LAMBDA - 1.0)).abs();
    (err, relaxed.converged && taut, relaxed.steps)
}

pub fn sphere(quick: bool) -> CaseResult {
    let (coarse, fine) = if quick { (2, 3) } else { (3, 4) };
    let (e_c, ok_c, _) = sphere_error(coarse);
    let (e_f, ok_f, steps) = sphere_error(fine);
    let order = (e_c / e_f).log2();
    result(
        "sphere",
        "relative error of the radial displacement of an SVK sphere inflated to λ = 1.5 \
         (p = E t (λ² − 1)/(R (1 − ν) λ)); observed mesh order ≥ 1.8 required",
        e_f,
        5e-3,
        ok_c && ok_f && order >= 1.8,
    )
    .with("error_coarse", e_c)
    .with("observed_order", order)
    .with("subdivisions_fine", fine as f64)
    .with("relaxation_steps_fine", steps as f64)
}
