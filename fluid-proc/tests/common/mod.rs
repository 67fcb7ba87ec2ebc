//! Shared builders for the integration tests.
#![allow(dead_code)]

use fluid::setup::*;
use fluid::verification::energy::energy_setup;
use fluid::verification::{paper_tank, SchemeChoice};

/// A periodic n³ box with a smooth velocity field (no walls, no forces).
pub fn periodic_box(n: usize, choice: SchemeChoice, integrator: Integrator) -> FluidSetup {
    energy_setup(n, choice.scheme(1.2, integrator))
}

pub fn bits(v: &[[f64; 3]]) -> Vec<[u64; 3]> {
    v.iter().map(|p| p.map(f64::to_bits)).collect()
}

/// A walled tank whose gas moves (a swirl and a compression), so that every pair term works.
pub fn moving_tank(scheme: impl Fn(&mut Scheme)) -> FluidSetup {
    let mut s = paper_tank(Integrator::Rk4);
    for p in &mut s.particles {
        let [x, y, z] = p.position;
        p.velocity = [
            -40.0 * y / 0.01 - 30.0 * x / 0.01,
            40.0 * x / 0.01,
            -25.0 * (z + 0.013) / 0.01,
        ];
        p.internal_energy *= 1.0 + 0.2 * (x / 0.01).sin();
    }
    scheme(&mut s.scheme);
    s
}
