//! The energy audit of a run. The coupled system's energy is the sum the contract names
//! (`summary.json` `energy_initial`/`energy_final`): gas internal, gas kinetic, membrane strain,
//! membrane kinetic and penalty energy. Two flows the participants report cross its boundary:
//! the energy damping removed (`Diagnostics::damping_loss`, ≥ 0, accumulated since t = 0) and the
//! work of a pressure load that is not part of the gas (`Diagnostics::pressure_work`, the
//! simplified airbag models). The audited drift credits both,
//!
//! ```text
//! drift = (E + Σ damping_loss − Σ pressure_work − E₀) / E₀,
//! ```
//!
//! so that a damped or pressure-loaded run's drift measures the integrators and the coupling,
//! not the damping or the load (both flows are 0 at t = 0: `setup_check`).

use protocol::participant::StateReport;

/// Σ damping_loss and Σ pressure_work over the participants' reports.
pub fn flows(reports: &[StateReport]) -> (f64, f64) {
    reports.iter().fold((0.0, 0.0), |(d, w), r| {
        (
            d + r.diagnostics.damping_loss,
            w + r.diagnostics.pressure_work,
        )
    })
}

/// The audited relative drift of `energy` (the five-term sum at the reports' time) from the
/// initial `e0` (0 when `e0` is 0).
pub fn drift(energy: f64, reports: &[StateReport], e0: f64) -> f64 {
    if e0 == 0.0 {
        return 0.0;
    }
    let (damping, load) = flows(reports);
    (energy + damping - load - e0) / e0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_is_credited_and_load_work_debited() {
        let mut a = StateReport::default();
        let mut b = StateReport::default();
        a.diagnostics.damping_loss = 0.0;
        b.diagnostics.damping_loss = 0.07;
        b.diagnostics.pressure_work = 0.02;
        // Started at 1 J; 0.95 J left after 0.07 J damped and 0.02 J supplied by the load.
        let d = drift(0.95, &[a, b], 1.0);
        assert!(d.abs() < 1e-15, "{d}");
        assert_eq!(drift(3.0, &[], 0.0), 0.0);
    }
}
