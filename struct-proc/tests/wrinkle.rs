//! The wrinkle/slack model's three states, its continuity and the verification case's
//! one-element checks.

use membrane::material::Film;
use membrane::verification::simple_shear_one_element;
use membrane::wrinkle::{principal, stress_point, WrinkleState};

fn film(prestress: f64) -> Film {
    Film {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
        prestress,
    }
}

#[test]
fn taut_wrinkled_and_slack_states() {
    let f = film(0.0);
    // Biaxial stretch: taut, elastic stress.
    let t = stress_point(&f, [0.01, 0.005, 0.0], true);
    assert_eq!(t.state, WrinkleState::Taut);
    assert_eq!(t.stress, f.elastic_stress([0.01, 0.005, 0.0]));
    // Uniaxial stretch with lateral compression beyond Poisson: wrinkled, uniaxial E ε1.
    let w = stress_point(&f, [0.01, -0.01, 0.0], true);
    assert_eq!(w.state, WrinkleState::Wrinkled);
    assert!((w.stress[0] - f.young * 0.01).abs() <= 1e-12 * f.young);
    assert_eq!(w.stress[1], 0.0);
    let (_, s2, _) = principal(w.stress);
    assert!(s2.abs() <= 1e-12 * f.young);
    // Compression in both directions: slack, zero stress and zero energy.
    let s = stress_point(&f, [-0.01, -0.002, 0.001], true);
    assert_eq!(s.state, WrinkleState::Slack);
    assert_eq!(s.stress, [0.0; 3]);
    assert_eq!(s.energy_density, 0.0);
    // Without the model, compression is carried.
    let c = stress_point(&f, [-0.01, -0.002, 0.0], false);
    assert!(c.stress[0] < 0.0);
}

#[test]
fn wrinkled_stress_is_continuous_at_the_taut_boundary_and_with_prestress() {
    for s0 in [0.0, 5e3] {
        let f = film(s0);
        let eb = f.plane_modulus();
        let e1 = 0.01;
        // σ2 = 0 exactly at ε2 = −S0/Ē − ν ε1.
        let e2 = -s0 / eb - f.poisson * e1;
        let taut = stress_point(&f, [e1, e2 + 1e-9, 0.0], true);
        let wr = stress_point(&f, [e1, e2 - 1e-9, 0.0], true);
        assert_eq!(taut.state, WrinkleState::Taut);
        assert_eq!(wr.state, WrinkleState::Wrinkled);
        assert!((taut.stress[0] - wr.stress[0]).abs() < 1e-6 * taut.stress[0]);
        assert!((taut.energy_density - wr.energy_density).abs() < 1e-6 * taut.energy_density.abs());
    }
}

#[test]
fn one_element_shear_meets_its_tolerance() {
    let r = simple_shear_one_element();
    assert!(r.passed, "{r:?}");
    assert!(r.value <= 1e-8);
}
