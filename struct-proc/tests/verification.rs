//! The membrane verification cases meet their tolerances (each compares against its exact
//! solution; see `membrane::verification`): at the full size `coupler verify` runs, except
//! `cylinder-inflation`, whose full mesh takes minutes (its quick size here; `coupler verify
//! --quick` runs every case again in `coupler/tests/verify.rs`).

use membrane::verification;

/// The full size of case `name`.
fn check(name: &str) {
    check_at(name, false);
}

fn check_at(name: &str, quick: bool) {
    let r = verification::run(name, quick).unwrap();
    assert_eq!(r.name, name);
    assert!(r.value.is_finite());
    assert!(r.passed, "{name} failed: {r:?}");
}

#[test]
fn cylinder_inflation_quick() {
    check_at("cylinder-inflation", true);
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

/// The case's side condition counts: the sheared, wrinkled square run at 1.0 × its estimated
/// stable step (an elastic film is stable there: the estimate lies 13–19 % below the exact
/// limit) blows up in the taut/wrinkled chatter (measured: bounded at 0.8, blown up from
/// 0.95), and that fails the case although the meshes' estimates and limits agree.
#[test]
fn explicit_stability_fails_when_the_wrinkling_film_blows_up() {
    let r = verification::explicit_stability_at(true, Some(1.0));
    let extra = |k: &str| r.extra.iter().find(|e| e.0 == k).map(|e| e.1).unwrap();
    assert_eq!(extra("wrinkled_bounded"), 0.0, "{r:?}");
    assert!(
        r.value <= r.tolerance,
        "the meshes pass on their own: {r:?}"
    );
    assert!(!r.passed, "a blown-up wrinkling film passed: {r:?}");
}

#[test]
fn unknown_case_is_an_error_listing_the_names() {
    let e = verification::run("nope", true).unwrap_err();
    for n in verification::CASES {
        assert!(e.contains(n), "{e}");
    }
}
