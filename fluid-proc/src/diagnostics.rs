//! Diagnostics of the gas state (reductions in index order: same bits for any thread count).

use crate::solver::Solver;
use protocol::participant::Diagnostics;

/// Fills the fluid fields of [`Diagnostics`] from the solver's current state.
pub fn diagnostics(s: &Solver) -> Diagnostics {
    let c = &s.run.cur;
    let ev = &s.run.eval;
    let ph = &s.phys;
    let n = c.len();
    let mut d = Diagnostics::default();
    let (mut pmin, mut pmax, mut pw) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let (mut ndmin, mut ndmax, mut ndsum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let (mut nnmin, mut nnmax, mut nnsum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let (mut hmin, mut hmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut amin, mut amax) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        let m = ph.mass[i];
        let v = c.v[i];
        let p = ph.pressure(c.rho[i], c.e[i]);
        d.mass += m;
        for k in 0..3 {
            d.momentum[k] += m * v[k];
        }
        d.internal_energy += m * c.e[i];
        d.kinetic_energy += 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        pw += m * p;
        pmin = pmin.min(p);
        pmax = pmax.max(p);
        let nd = ev.number_density[i];
        ndsum += nd;
        ndmin = ndmin.min(nd);
        ndmax = ndmax.max(nd);
        let nn = ev.neighbours[i] as f64;
        nnsum += nn;
        nnmin = nnmin.min(nn);
        nnmax = nnmax.max(nn);
        hmin = hmin.min(c.h[i]);
        hmax = hmax.max(c.h[i]);
        let a = p / c.rho[i].powf(ph.kappa) / s.entropy0[i];
        amin = amin.min(a);
        amax = amax.max(a);
    }
    if n > 0 {
        d.pressure_mean = pw / d.mass;
        d.pressure_min = pmin;
        d.pressure_max = pmax;
        d.number_density_mean = ndsum / n as f64;
        d.number_density_min = ndmin;
        d.number_density_max = ndmax;
        d.neighbours_mean = nnsum / n as f64;
        d.neighbours_min = nnmin;
        d.neighbours_max = nnmax;
        d.h_min = hmin;
        d.h_max = hmax;
        d.entropy_ratio_min = amin;
        d.entropy_ratio_max = amax;
    }
    if let Some(t) = s.tracked {
        d.tracked_pressure = ph.pressure(c.rho[t], c.e[t]);
        d.tracked_number_density = ev.number_density[t];
        d.tracked_position = c.x[t];
    }
    d.external_force = s.run.external_force;
    d.external_work = s.run.external_work;
    d.substeps = s.run.substeps as f64;
    d.retried_steps = s.run.retried_steps as f64;
    d
}
