//! Gases of very different densities on one lattice: the multiphase formulation
//! (volume-weighted sums, Hu & Adams' inter-particle pressure) against the exact Riemann
//! solution, where the paper's mass-weighted sums fail.

use fluid::setup::*;
use fluid::verification::sod::{sod_1d_with, SodParams};

/// Sod's tube (density ratio 8 in the masses) and an isothermal-start tube at 1000:1 (density
/// and pressure), both on one lattice: L1 density errors 0.030 and 0.073 measured (the
/// equal-mass Sod of the same left resolution: 0.05; the 1000:1 error does not fall with the
/// spacing, see `MULTIPHASE_TUBE_TOLERANCE`).
#[test]
fn multiphase_shock_tubes_on_one_lattice_match_the_exact_solution() {
    let cases = [
        ([0.125, 0.1], 0.035),
        (
            [1e-3, 1e-3],
            fluid::verification::sod::MULTIPHASE_TUBE_TOLERANCE,
        ),
    ];
    for (right, tol) in cases {
        let (err, _) = sod_1d_with(&SodParams::one_lattice(right, Formulation::multiphase()))
            .unwrap_or_else(|m| panic!("multiphase, right state {right:?}: {m}"));
        assert!(
            err < tol,
            "right state {right:?}: L1 density error {err:e} ≥ {tol}"
        );
    }
}

/// The same tubes with the volume cap of the `tube-gas` scene (a limiter for the jet front
/// outrunning its kernel): it binds in Sod's rarefaction (the gas expands past 1.75 lattice
/// volumes), L1 0.038 against 0.030 uncapped, and in the 1000:1 tube's, 0.077 against 0.073 —
/// the price stated in the scene file; the uncapped runs are the first test.
#[test]
fn the_volume_cap_costs_accuracy_where_it_binds() {
    let cap = Formulation::Multiphase {
        volume_cap: TUBE_GAS_VOLUME_CAP,
    };
    for (right, lo, hi) in [([0.125, 0.1], 0.034, 0.040), ([1e-3, 1e-3], 0.074, 0.080)] {
        let (err, _) = sod_1d_with(&SodParams::one_lattice(right, cap))
            .unwrap_or_else(|m| panic!("capped, right state {right:?}: {m}"));
        assert!(
            err > lo && err < hi,
            "right state {right:?}: L1 density error {err:e} outside ({lo}, {hi})"
        );
    }
}

/// The multiphase formulation needs fixed h and continuity density: refused otherwise, with
/// the field named.
#[test]
fn multiphase_with_summation_density_is_refused() {
    let mut p = SodParams::one_lattice([0.125, 0.1], Formulation::multiphase());
    p.scheme.density = DensityMode::Summation;
    let setup = fluid::verification::sod::sod_setup(&p, 1);
    let e = fluid::validate::validate(&setup).unwrap_err();
    assert!(e.contains("scheme.formulation"), "{e}");
}
