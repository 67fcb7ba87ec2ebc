//! The quick variants of the membrane verification cases meet their tolerances (each
//! compares against its exact solution; see `membrane::verification`).

use membrane::verification;

fn check(name: &str) {
    let r = verification::run(name, true).unwrap();
    assert_eq!(r.name, name);
    assert!(r.value.is_finite());
    assert!(r.passed, "{name} failed: {r:?}");
}

#[test]
fn cylinder_inflation() {
    check("cylinder-inflation");
}

#[test]
fn sphere() {
    check("sphere");
}

#[test]
fn hencky() {
    check("hencky");
}

#[test]
fn shear_wrinkle() {
    check("shear-wrinkle");
}

#[test]
fn membrane_frequency() {
    check("membrane-frequency");
}

#[test]
fn explicit_stability() {
    check("explicit-stability");
}

#[test]
fn unknown_case_is_an_error_listing_the_names() {
    let e = verification::run("nope", true).unwrap_err();
    for n in verification::CASES {
        assert!(e.contains(n), "{e}");
    }
}
