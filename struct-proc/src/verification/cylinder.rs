//! `cylinder-inflation`: a closed-end tube under uniform internal pressure p.
//!
//! Thin-walled, small strain: hoop stress σθ = p r / t, axial stress σx = p r / (2t) (the end
//! cap's load p π r² carried by the wall), hence the radial displacement
//! `Δr = r (σθ − ν σx)/E = p r² (1 − ν/2) / (E t)`. The tube of [`crate::mesh::tube`] (fixed
//! ring at the open end, flat cap at the far end) is relaxed to equilibrium; Δr and σθ are
//! measured over the middle third of its length, away from the boundary layers at the fixed
//! ring and the cap (a membrane's boundary layer is short: ~sqrt(Δr r)). The flat cap bulges and
//! pulls the tube's rim inward, so a few elements next to the cap wrinkle (hoop compression):
//! physical, and outside the measured region.

use super::{membrane_solver, result, static_taut};
use crate::mesh;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

pub fn cylinder_inflation(quick: bool) -> CaseResult {
    let (r, length) = (0.01, 0.06);
    let (n_around, n_along) = if quick { (40, 30) } else { (48, 36) };
    let material = Material {
        young: 3e9,
        poisson: 0.34,
        thickness: 50e-6,
        density: 1420.0,
    };
    // Small strain: p r / (E t) = 1e-4.
    let p = 1e-4 * material.young * material.thickness / r;
    let m = mesh::tube(r, length, n_around, n_along, true, [0.0; 3]);
    let mut s = membrane_solver(
        &m,
        material,
        0.0,
        true,
        PressureLoad::Constant { pressure: p },
        0.0,
    );
    let node_force = p * 2.0 * std::f64::consts::PI * r * length / (n_around * n_along) as f64;
    let (relaxed, _) = static_taut(&mut s, node_force, 1e-6, 100_000);
    let (mut dr, mut count) = (0.0, 0usize);
    for (x, x0) in s.state.x.iter().zip(&s.x0) {
        if x0[2] > length / 3.0 && x0[2] < 2.0 * length / 3.0 {
            dr += (x[0] * x[0] + x[1] * x[1]).sqrt() - r;
            count += 1;
        }
    }
    dr /= count as f64;
    let nu = material.poisson;
    let exact = p * r * r * (1.0 - nu / 2.0) / (material.young * material.thickness);
    let err = (dr - exact).abs() / exact;
    // Hoop stress: the larger principal stress of the mid-length elements.
    let fields = s.fields().0.clone();
    let (mut hoop, mut ne) = (0.0, 0usize);
    for (el, sp) in s.film.elements.iter().zip(&fields.stress_principal) {
        let z = el.nodes.iter().map(|&v| s.x0[v as usize][2]).sum::<f64>() / 3.0;
        if z > length / 3.0 && z < 2.0 * length / 3.0 {
            hoop += sp[0];
            ne += 1;
        }
    }
    hoop /= ne as f64;
    let hoop_exact = p * r / material.thickness;
    let hoop_err = (hoop - hoop_exact).abs() / hoop_exact;
    result(
        "cylinder-inflation",
        "relative error of the mid-length radial displacement against p r² (1 − ν/2)/(E t); \
         hoop stress p r / t within the same tolerance",
        err,
        5e-3,
        relaxed.converged && hoop_err <= 5e-3,
    )
    .with("radial_displacement", dr)
    .with("radial_displacement_exact", exact)
    .with("hoop_stress_error", hoop_err)
    .with("relaxation_steps", relaxed.steps as f64)
    .with("relaxation_residual", relaxed.residual)
}
