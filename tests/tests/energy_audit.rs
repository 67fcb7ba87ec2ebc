//! The energy audit credits the energy damping removes: a strongly damped film (film.damping =
//! 2·10⁴ 1/s, the default scene otherwise, 1500 steps) loses about 6 % of the initial energy
//! to damping, and the audited drift (E + Σ damping_loss − Σ pressure_work − E₀)/E₀ still
//! measures only the integrators (within 2·10⁻³; without the credit it would be −0.06).

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{read_summary, CouplerProc, Scratch};
use std::time::Duration;

#[test]
fn a_damped_run_drifts_by_its_integrators_not_by_its_damping() {
    let _dog = Watchdog::new("energy-audit", Duration::from_secs(120));
    let s = Scratch::new("energy-audit");
    let scene = s.path("damped.toml");
    std::fs::write(&scene, "name = \"damped\"\n[film]\ndamping = 20000.0\n").unwrap();
    let out = s.path("out");
    let (status, stdout, stderr) = CouplerProc::run(
        &[
            "run",
            scene.to_str().unwrap(),
            "--steps",
            "1500",
            "--in-process",
            "--no-visual",
            "--out",
            out.to_str().unwrap(),
        ],
        &s.dir,
        "damped",
        Duration::from_secs(100),
    );
    assert!(status.success(), "{status}\n{stdout}\n{stderr}");
    let sum = read_summary(&out);
    let f = |k: &str| sum[k].as_f64().unwrap_or_else(|| panic!("{k} in {sum}"));
    let (e0, e1, damped, drift) = (
        f("energy_initial"),
        f("energy_final"),
        f("damping_loss"),
        f("energy_drift"),
    );
    assert!(
        damped > 0.04 * e0,
        "damping removed only {damped} J of {e0} J: the test needs strong damping"
    );
    assert!(
        (e1 - e0).abs() > 0.04 * e0,
        "the five-term energy should fall with the damping: {e0} → {e1} J"
    );
    assert!(
        drift.abs() < 2e-3,
        "audited drift {drift} (E {e0} → {e1} J, damping {damped} J)"
    );
    // The last history row audits the same way.
    let h = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let header: Vec<&str> = h.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = h
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let col = |name: &str| last[header.iter().position(|c| *c == name).unwrap()];
    // (history.csv keeps the shortest decimal of 15 digits: equal to rounding)
    assert!(
        (col("damping_loss") - damped).abs() < 1e-12 * damped,
        "history {} vs summary {damped}",
        col("damping_loss")
    );
    // (the row adds the five terms in another order: equal to rounding)
    assert!(
        (col("energy_drift") - drift).abs() < 1e-12,
        "history {} vs summary {drift}",
        col("energy_drift")
    );
}
