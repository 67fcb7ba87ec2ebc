//! `coupler verify`: every verification case of SPEC §6 against its exact answer.

use crate::run::{self, InProcessLauncher, Mode, RunOptions};
use crate::scene::Scene;
use protocol::verify::CaseResult;
use std::path::Path;

/// Free expansion of the tank gas into the rigid tube (Joule expansion): the equilibrium
/// pressure is p0 V0 / (V0 + V_tube); mass is exact and no particle may leak.
pub fn free_expansion(quick: bool, dir: &Path) -> CaseResult {
    let src = crate::scene::shipped("free-expansion").expect("shipped");
    let scene = Scene::parse(src, "free-expansion").expect("valid shipped scene");
    let mut opts = RunOptions::new(dir.join("free-expansion"));
    opts.mode = Mode::InProcess;
    opts.visual_output = false;
    if quick {
        opts.steps = Some(scene.run.steps / 2);
    }
    let s = run::run(
        &scene,
        src,
        "free-expansion",
        &opts,
        &mut InProcessLauncher,
        None,
    );
    let metric = "relative error of the late-time mean pressure against p0·V0/V1";
    if s.status != "ok" {
        return CaseResult::new("free-expansion", metric, f64::INFINITY, 0.02)
            .with("run_failed", 1.0);
    }
    // Average the mean pressure over the last fifth of the run (the gas still sloshes).
    let hist = std::fs::read_to_string(dir.join("free-expansion/history.csv")).unwrap_or_default();
    let cols: Vec<&str> = hist.lines().next().unwrap_or("").split(',').collect();
    let kp = cols.iter().position(|c| *c == "pressure_mean");
    let rows: Vec<Vec<f64>> = hist
        .lines()
        .skip(1)
        .map(|l| l.split(',').filter_map(|v| v.parse().ok()).collect())
        .collect();
    let late: Vec<f64> = match kp {
        Some(k) => rows[rows.len() * 4 / 5..].iter().map(|r| r[k]).collect(),
        None => vec![s.mean_pressure_final],
    };
    let p_late = late.iter().sum::<f64>() / late.len().max(1) as f64;
    let err = (p_late - s.p_isothermal).abs() / s.p_isothermal;
    let mass_err = (s.mass_final - s.mass_initial).abs() / s.mass_initial;
    let mut r = CaseResult::new("free-expansion", metric, err, 0.02)
        .with("p_late_mean", p_late)
        .with("p_isothermal", s.p_isothermal)
        .with("mass_relative_error", mass_err)
        .with("energy_drift", s.energy_drift)
        .with("leaked_particles", s.leaked_particles as f64);
    // Mass exact and no leak are part of the case.
    if mass_err > 1e-12 || s.leaked_particles > 0 {
        r.passed = false;
    }
    r
}

/// All cases, in a stable order.
pub fn all_cases(quick: bool, dir: &Path) -> Vec<CaseResult> {
    let mut cases = vec![
        fluid::verification::sod_1d(quick),
        fluid::verification::sod_3d(quick),
        fluid::verification::rest_box(quick),
        fluid::verification::acoustic(quick),
        free_expansion(quick, dir),
        fluid::verification::energy_conservation(quick),
        membrane::verification::cylinder_inflation(quick),
        membrane::verification::sphere(quick),
        membrane::verification::hencky(quick),
        membrane::verification::shear_wrinkle(quick),
        membrane::verification::membrane_frequency(quick),
        membrane::verification::explicit_stability(quick),
        crate::contact::verification::penalty_bounce(quick),
        crate::contact::verification::closed_mesh_leak(quick),
    ];
    for c in cases.iter_mut() {
        if !c.value.is_finite() {
            c.passed = false;
        }
    }
    cases
}

/// Prints the table and writes `verify.json`.
pub fn report(cases: &[CaseResult], dir: &Path) -> std::io::Result<()> {
    println!(
        "{:<22} {:>12} {:>12}  {:<6} metric",
        "case", "value", "tolerance", "passed"
    );
    for c in cases {
        println!(
            "{:<22} {:>12.4e} {:>12.4e}  {:<6} {}",
            c.name,
            c.value,
            c.tolerance,
            if c.passed { "yes" } else { "NO" },
            c.metric
        );
    }
    #[derive(serde::Serialize)]
    struct Row<'a> {
        name: &'a str,
        metric: &'a str,
        value: Option<f64>,
        tolerance: f64,
        passed: bool,
        extra: serde_json::Map<String, serde_json::Value>,
    }
    let rows: Vec<Row> = cases
        .iter()
        .map(|c| Row {
            name: &c.name,
            metric: &c.metric,
            // JSON has no infinity: a case that could not be measured has value null.
            value: c.value.is_finite().then_some(c.value),
            tolerance: c.tolerance,
            passed: c.passed,
            extra: c
                .extra
                .iter()
                .map(|(k, v)| {
                    (
                        k.clone(),
                        serde_json::json!(if v.is_finite() { Some(*v) } else { None }),
                    )
                })
                .collect(),
        })
        .collect();
    std::fs::create_dir_all(dir)?;
    let text = serde_json::to_string_pretty(&serde_json::json!({ "cases": rows }))
        .map_err(std::io::Error::other)?;
    std::fs::write(dir.join("verify.json"), text + "\n")
}
