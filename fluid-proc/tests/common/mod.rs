//! Shared builders for the integration tests.
#![allow(dead_code)]

use fluid::setup::*;
use fluid::verification::energy::energy_setup;
use fluid::verification::SchemeChoice;

/// A periodic n³ box with a smooth velocity field (no walls, no forces).
pub fn periodic_box(n: usize, choice: SchemeChoice, integrator: Integrator) -> FluidSetup {
    energy_setup(n, choice.scheme(1.2, integrator))
}

pub fn bits(v: &[[f64; 3]]) -> Vec<[u64; 3]> {
    v.iter().map(|p| p.map(f64::to_bits)).collect()
}
