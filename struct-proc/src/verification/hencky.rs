//! `hencky`: a clamped circular membrane under uniform pressure q (Hencky's problem).
//!
//! Hencky's large-deflection membrane solution (no bending, linear elastic, edge clamped in
//! all directions) gives the centre deflection `w₀ = C(ν) a (q a / (E t))^{1/3}` with
//! C = 0.6534 for ν = 0.3. It is nonlinear in q: the membrane only gains stiffness by
//! stretching. Load level q a/(E t) = 2·10⁻⁴ keeps w₀/a ≈ 4 % and the strains ≈ 10⁻³, where
//! the exact Green–Lagrange kinematics of the FEM agree with Hencky's moderate-rotation theory
//! to ≈ 10⁻³. The flat disc of [`crate::mesh::disc`] is relaxed to equilibrium.

use super::{membrane_solver, result, static_taut};
use crate::mesh;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

/// Hencky's coefficient for ν = 0.3.
const C_HENCKY: f64 = 0.6534;

pub fn hencky(quick: bool) -> CaseResult {
    let n_rings = if quick { 12 } else { 24 };
    let a = 1.0;
    let material = Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    };
    let load = 2e-4;
    let q = load * material.young * material.thickness / a;
    let m = mesh::disc(a, n_rings);
    let mut s = membrane_solver(
        &m,
        material,
        0.0,
        true,
        PressureLoad::Constant { pressure: q },
        0.0,
    );
    let node_force = q * std::f64::consts::PI * a * a / m.positions.len() as f64;
    let (relaxed, taut) = static_taut(&mut s, node_force, 1e-7, 400_000);
    // The centre node is node 0; the gas is on +z, so the film bulges to −z.
    let w0 = -s.state.x[0][2];
    let exact = C_HENCKY * a * load.powf(1.0 / 3.0);
    let err = (w0 - exact).abs() / exact;
    result(
        "hencky",
        "relative error of the centre deflection against Hencky's w0 = 0.6534 a (q a/(E t))^(1/3) \
         (ν = 0.3)",
        err,
        1e-2,
        relaxed.converged && taut,
    )
    .with("w0", w0)
    .with("w0_exact", exact)
    .with("relaxation_steps", relaxed.steps as f64)
}
