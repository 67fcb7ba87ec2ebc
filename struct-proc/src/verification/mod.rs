//! The membrane verification cases of docs/verification.md, each against its exact answer.
//!
//! Every case returns a [`CaseResult`] whose `value` is the measured relative error. `quick`
//! uses coarser meshes that still meet the tolerance (seconds in release); the full variants
//! are what `coupler verify` runs without `--quick`.
//!
//! Static cases are solved by dynamic relaxation ([`crate::relax`]) of the same explicit
//! solver that runs the co-simulation, so they verify the production code path.

mod cylinder;
mod frequency;
mod hencky;
mod shear;
mod sphere;
mod stability;

pub use cylinder::cylinder_inflation;
pub use frequency::membrane_frequency;
pub use hencky::hencky;
pub use shear::{mesh_error, shear_wrinkle, simple_shear_one_element};
pub use sphere::sphere;
pub use stability::{explicit_stability, explicit_stability_at, max_frequency};

use crate::dynamics::ExplicitSolver;
use crate::material::Film;
use crate::membrane_film::MembraneFilm;
use protocol::geometry::TriMesh;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

/// Names of the cases, in the order [`all`] runs them.
pub const CASES: [&str; 6] = [
    "cylinder-inflation",
    "sphere",
    "hencky",
    "shear-wrinkle",
    "membrane-frequency",
    "explicit-stability",
];

/// Runs the case called `name`.
pub fn run(name: &str, quick: bool) -> Result<CaseResult, String> {
    Ok(match name {
        "cylinder-inflation" => cylinder_inflation(quick),
        "sphere" => sphere(quick),
        "hencky" => hencky(quick),
        "shear-wrinkle" => shear_wrinkle(quick),
        "membrane-frequency" => membrane_frequency(quick),
        "explicit-stability" => explicit_stability(quick),
        _ => {
            return Err(format!(
                "unknown membrane verification case {name:?}; allowed: {}",
                CASES.join(", ")
            ))
        }
    })
}

/// Runs every case.
pub fn all(quick: bool) -> Vec<CaseResult> {
    CASES
        .iter()
        .map(|n| run(n, quick).expect("listed case"))
        .collect()
}

/// A FEM membrane solver on `mesh` (helper of the cases).
pub(crate) fn membrane_solver(
    mesh: &TriMesh,
    material: Material,
    tension: f64,
    wrinkling: bool,
    load: PressureLoad,
    damping: f64,
) -> ExplicitSolver<MembraneFilm> {
    let film = MembraneFilm::new(
        Film::new(&material, tension),
        wrinkling,
        &mesh.positions,
        &mesh.triangles,
    )
    .expect("generated meshes are valid");
    let mut s = ExplicitSolver::new(
        film,
        mesh.positions.clone(),
        mesh.triangles.clone(),
        &mesh.fixed,
        material.density,
        material.thickness,
        damping,
        load,
    )
    .expect("generated meshes are valid");
    s.safety = crate::dynamics::safety_for(wrinkling);
    s
}

/// Static equilibrium of a pressurised membrane expected to be taut everywhere: dynamic
/// relaxation with plain SVK first (from the flat, unstressed start the transient compresses
/// parts of the film, and wrinkled regions are mechanisms that stall the relaxation), then
/// with the wrinkle model switched back on from that taut state. Returns the relaxation of the
/// second stage and whether every element ended taut.
pub(crate) fn static_taut(
    s: &mut ExplicitSolver<MembraneFilm>,
    force_scale: f64,
    tol: f64,
    max_steps: usize,
) -> (crate::relax::Relaxed, bool) {
    use crate::film::FilmForces;
    let (wrinkling, safety) = (s.film.wrinkling, s.safety);
    s.film.wrinkling = false;
    s.safety = crate::dynamics::safety_for(false);
    s.evaluate();
    let first = crate::relax::relax(s, force_scale, tol, max_steps);
    s.film.wrinkling = wrinkling;
    // Kinetic damping removes the energy the taut/wrinkled chatter gains at larger steps
    // (see `safety_for`), so the relaxation may use 0.5 where a dynamic run uses 0.25.
    s.safety = 0.5f64.max(safety);
    s.evaluate();
    let mut second = crate::relax::relax(s, force_scale, tol, max_steps);
    s.safety = safety;
    second.steps += first.steps;
    let c = s.film.state_counts();
    (second, c[1] == 0 && c[2] == 0)
}

/// A case result that also fails when `extra_ok` is false (a side condition of the case).
pub(crate) fn result(
    name: &str,
    metric: &str,
    value: f64,
    tolerance: f64,
    extra_ok: bool,
) -> CaseResult {
    let mut r = CaseResult::new(name, metric, value, tolerance);
    r.passed = r.passed && extra_ok;
    r
}
