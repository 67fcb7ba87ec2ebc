//! `penalty-bounce`: a particle thrown at a flat penalty patch rebounds with its energy
//! (restitution 1) after the contact time π √(m/ε).

use coupler::contact::verification::{
    bounce, penalty_bounce, Integrator, PAPER_MASS, PAPER_PENALTY,
};

#[test]
fn penalty_bounce_quick_passes() {
    let r = penalty_bounce(true);
    assert_eq!(r.name, "penalty-bounce");
    assert!(r.passed, "{r:?}");
    assert!(r.value <= 0.01);
    let extra = |k: &str| r.extra.iter().find(|e| e.0 == k).map(|e| e.1).unwrap();
    assert!(extra("steps_per_contact") >= 30.0);
    assert!(extra("contact_time_rel_error") < 0.01, "{r:?}");
    assert!(extra("restitution_error") < 0.01);
    assert!(
        extra("tangential_velocity_change") < 1e-12,
        "frictionless contact"
    );
}

#[test]
fn contact_time_and_restitution_match_the_oscillator() {
    let t_exact = std::f64::consts::PI * (PAPER_MASS / PAPER_PENALTY).sqrt();
    // half period of the paper's penalty oscillator: 24.7 µs / 2
    assert!((t_exact - 12.36e-6).abs() < 0.01e-6);
    for (vn, phase) in [(5.0, 0.1), (300.0, 0.8)] {
        let b = bounce(0.2e-6, vn, 0.0, phase, Integrator::Verlet);
        assert!(
            ((b.contact_time - t_exact) / t_exact).abs() < 0.005,
            "{b:?}"
        );
        assert!((b.restitution - 1.0).abs() < 0.005, "{b:?}");
        assert!(b.energy_error < 0.005, "{b:?}");
    }
}

#[test]
fn held_force_over_a_step_gains_energy() {
    // the force held over each step (as when the coupler freezes it over a coupling step) is
    // not symplectic: the rebound comes out faster, and more so with a longer step
    let a = bounce(1e-6, 100.0, 0.0, 0.3, Integrator::HeldForce);
    let b = bounce(0.25e-6, 100.0, 0.0, 0.3, Integrator::HeldForce);
    assert!(a.restitution > 1.0 && b.restitution > 1.0);
    assert!(a.energy_error > b.energy_error);
}
