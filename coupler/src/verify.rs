//! `coupler verify`: every verification case of docs/verification.md against its exact answer.

use crate::run::{self, InProcessLauncher, Mode, RunOptions};
use crate::scene::Scene;
use protocol::verify::CaseResult;
use std::path::Path;

/// Tolerance of `free-expansion` (measured 8.4·10⁻⁴: the sum of what the case's comment lists,
/// with room for a coarser quick run).
pub const FREE_EXPANSION_TOLERANCE: f64 = 0.01;

/// Free expansion of the tank gas into the rigid tube (Joule expansion): the equilibrium
/// pressure is p0 V0 / (V0 + V_tube); all the gas mass stays inside the closed domain and no
/// particle may leak.
///
/// The pressure compared is the gas's thermodynamic mean (κ − 1) U/V (`crate::pressure`), over
/// the last fifth of the run. What is left between it and p0 V0/V1 is the energy not (yet)
/// internal: the gas's kinetic energy, the penalty energy held at the film and the energy
/// drift of the run (≈ 0.1 % each). The mass-weighted mean Σ m p / Σ m is reported beside: it
/// is ≈ 1.4 % low, because the particles next to the film (no boundary treatment on the fluid
/// side in this scene) sum a truncated kernel, so their density and pressure are low, and that
/// bias does not shrink with time.
pub fn free_expansion(quick: bool, dir: &Path) -> CaseResult {
    let src = crate::scene::shipped("free-expansion").expect("shipped");
    let scene = Scene::parse(src, "free-expansion").expect("valid shipped scene");
    let mut opts = RunOptions::new(dir.join("free-expansion"));
    opts.mode = Mode::InProcess;
    opts.visual_output = false;
    if quick {
        // Settled by about 1.5 ms: the quick run still averages a settled fifth.
        opts.steps = Some(scene.run.steps * 2 / 3);
    }
    let s = run::run(
        &scene,
        src,
        "free-expansion",
        &opts,
        &mut InProcessLauncher,
        None,
    );
    let metric = "relative error of the late-time mean pressure (κ−1)U/V against p0·V0/V1";
    if s.status != "ok" {
        return CaseResult::new(
            "free-expansion",
            metric,
            f64::INFINITY,
            FREE_EXPANSION_TOLERANCE,
        )
        .with("run_failed", 1.0);
    }
    // The mean pressure (κ − 1) U/V over the last fifth of the run (the gas still sloshes).
    let hist = dir.join("free-expansion/history.csv");
    let p_late =
        crate::history::late_mean(&hist, "pressure_thermodynamic").unwrap_or(s.mean_pressure_final);
    let p_mass_weighted =
        crate::history::late_mean(&hist, "pressure_mean").unwrap_or(s.mean_pressure_mass_weighted);
    let err = (p_late - s.p_isothermal).abs() / s.p_isothermal;
    // What is not yet internal energy: the gas's kinetic energy, late, over the total.
    let kinetic = crate::history::late_mean(&hist, "gas_kinetic_energy").unwrap_or(f64::NAN)
        / s.energy_initial;
    // The gas mass inside the closed domain (tank ∪ tube) at the end: the particles' masses
    // are constant, so what can change is where they are.
    let mass_err = (s.gas_mass_in_domain - s.gas_mass_initial).abs() / s.gas_mass_initial;
    let mut r = CaseResult::new("free-expansion", metric, err, FREE_EXPANSION_TOLERANCE)
        .with("p_late_mean", p_late)
        .with("p_late_mass_weighted", p_mass_weighted)
        .with("p_isothermal", s.p_isothermal)
        .with("gas_mass_in_domain_relative_error", mass_err)
        .with("energy_drift", s.energy_drift)
        .with("kinetic_fraction_late", kinetic)
        .with("leaked_particles", s.leaked_particles as f64);
    // All the gas in the domain and no leak are part of the case (the two sums have the same
    // bits when no particle left: the check is exact).
    if mass_err != 0.0 || s.leaked_particles > 0 {
        r.passed = false;
    }
    r
}

/// The case names, in the stable order of `verify.json`.
pub const CASES: &[&str] = &[
    "sod-1d",
    "lax",
    "toro-3",
    "sod-3d",
    "multiphase-tube",
    "rest-box",
    "acoustic",
    "free-expansion",
    "energy-conservation",
    "cylinder-inflation",
    "sphere",
    "hencky",
    "shear-wrinkle",
    "membrane-frequency",
    "explicit-stability",
    "penalty-bounce",
    "closed-mesh-leak",
];

/// Runs one case by name.
pub fn run_case(name: &str, quick: bool, dir: &Path) -> CaseResult {
    match name {
        "sod-1d" => fluid::verification::sod_1d(quick),
        "lax" => fluid::verification::lax(quick),
        "toro-3" => fluid::verification::toro_3(quick),
        "sod-3d" => fluid::verification::sod_3d(quick),
        "multiphase-tube" => fluid::verification::multiphase_tube(quick),
        "rest-box" => fluid::verification::rest_box(quick),
        "acoustic" => fluid::verification::acoustic(quick),
        "free-expansion" => free_expansion(quick, dir),
        "energy-conservation" => fluid::verification::energy_conservation(quick),
        "cylinder-inflation" => membrane::verification::cylinder_inflation(quick),
        "sphere" => membrane::verification::sphere(quick),
        "hencky" => membrane::verification::hencky(quick),
        "shear-wrinkle" => membrane::verification::shear_wrinkle(quick),
        "membrane-frequency" => membrane::verification::membrane_frequency(quick),
        "explicit-stability" => membrane::verification::explicit_stability(quick),
        "penalty-bounce" => crate::contact::verification::penalty_bounce(quick),
        "closed-mesh-leak" => crate::contact::verification::closed_mesh_leak(quick),
        other => CaseResult::new(other, "unknown case", f64::INFINITY, 0.0),
    }
}

/// All cases, in a stable order. Independent cases run on `workers` threads (each case is
/// deterministic on its own, so the results do not depend on the scheduling); every result
/// carries its wall time as the extra figure `seconds`.
pub fn all_cases(quick: bool, dir: &Path) -> Vec<CaseResult> {
    let workers = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 4);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<CaseResult>>> =
        std::sync::Mutex::new(vec![None; CASES.len()]);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if k >= CASES.len() {
                    break;
                }
                let t0 = std::time::Instant::now();
                let r = run_case(CASES[k], quick, dir).with("seconds", t0.elapsed().as_secs_f64());
                results.lock().expect("no panic while holding the lock")[k] = Some(r);
            });
        }
    });
    let mut cases: Vec<CaseResult> = results
        .into_inner()
        .expect("workers finished")
        .into_iter()
        .map(|r| r.expect("every case ran"))
        .collect();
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
        "{:<22} {:>12} {:>12}  {:<6} {:>8}  metric",
        "case", "value", "tolerance", "passed", "seconds"
    );
    for c in cases {
        let secs = c
            .extra
            .iter()
            .find(|(k, _)| k == "seconds")
            .map(|(_, v)| *v)
            .unwrap_or(f64::NAN);
        println!(
            "{:<22} {:>12.4e} {:>12.4e}  {:<6} {:>8.1}  {}",
            c.name,
            c.value,
            c.tolerance,
            if c.passed { "yes" } else { "NO" },
            secs,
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
