//! The cases of docs/verification.md of the gas solver, each against its exact answer and tolerance: `sod-1d`
//! (one size), `energy-conservation` at the full size `coupler verify` runs, the others at
//! their quick sizes (the full ones take minutes; `coupler verify --quick` runs every case
//! again in `coupler/tests/verify.rs`).

use fluid::verification::*;

fn assert_case(r: &protocol::verify::CaseResult) {
    eprintln!(
        "{}: {} = {:e} (tolerance {:e}) {:?}",
        r.name, r.metric, r.value, r.tolerance, r.extra
    );
    assert!(
        r.passed,
        "{} failed: {:e} > {:e} ({})",
        r.name, r.value, r.tolerance, r.metric
    );
}

#[test]
fn sod_1d_error_and_observed_order() {
    let (errors, order) = sod_1d_convergence();
    eprintln!("sod-1d errors {errors:?}, order {order:.3}");
    let (n, e) = *errors.last().unwrap();
    assert_eq!(n, 640);
    assert!(
        e <= sod::SOD_TOLERANCE,
        "sod-1d L1 density error {e:e} > {:e}",
        sod::SOD_TOLERANCE
    );
    assert!(order >= 0.8, "observed order {order:.3} < 0.8");
    for w in errors.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "error must fall with resolution: {errors:?}"
        );
    }
}

#[test]
fn sod_3d_duct_quick() {
    assert_case(&sod_3d(true));
}

#[test]
fn rest_box_quick() {
    assert_case(&rest_box(true));
}

#[test]
fn acoustic_quick() {
    assert_case(&acoustic(true));
}

#[test]
fn energy_conservation() {
    assert_case(&fluid::verification::energy_conservation(false));
}

/// `lax` and `toro-3` (the cases of `coupler verify`): the convergence fit over a quarter, a
/// half and all of the preset's particles matches the expected error and order the tolerance
/// is set from (so the tolerance follows the method, not one run), and the case passes.
#[test]
fn lax_and_toro_3_converge_as_their_tolerances_expect() {
    for &(name, expected, order) in tubes::EXPECTED {
        let (pts, c, p) = tubes::convergence(name).expect("runs");
        let n = pts.last().unwrap().0 as f64;
        let fit = c * n.powf(-p);
        eprintln!("{name}: errors {pts:?}, order {p:.3}, fit at {n}: {fit:.4e}");
        assert!(
            (fit / expected - 1.0).abs() < 0.1,
            "{name}: fit {fit:.4e} against the expected {expected:.4e}"
        );
        assert!(
            (p - order).abs() < 0.1 && p >= 0.4,
            "{name}: order {p:.3} against {order}"
        );
        assert!(
            pts.windows(2).all(|w| w[1].1 < w[0].1),
            "{name}: error must fall with resolution: {pts:?}"
        );
        assert_case(&tubes::case(name));
    }
}
