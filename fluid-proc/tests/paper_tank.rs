//! The paper's tank (216 particles, 1512 wall particles, fixed h, RK4, no viscosity) at rest
//! must stay at rest: the wall extrapolation balances the pressure at the walls.

use fluid::setup::Integrator;
use fluid::verification::{paper_tank, run_isolated};

#[test]
fn paper_tank_at_rest_stays_at_rest() {
    let setup = paper_tank(Integrator::Rk4);
    let c0 = (1.4f64 * 100e3 / 1.1884).sqrt();
    let run = run_isolated(&setup, 300, |_| true).expect("stable");
    let s = &run.solver;
    let vmax = s
        .run
        .cur
        .v
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max);
    let d = fluid::diagnostics::diagnostics(s);
    eprintln!(
        "vmax/c = {:e}, p = {} .. {}, wall {:.3}s",
        vmax / c0,
        d.pressure_min,
        d.pressure_max,
        run.wall_seconds
    );
    assert!(vmax / c0 < 1e-3, "max speed / c = {:e}", vmax / c0);
    assert!(
        (d.pressure_mean - 100e3).abs() < 1e3,
        "mean pressure {}",
        d.pressure_mean
    );
}
