//! `coupler stress family` as a user and CI run it: the built binary, its stress-family.json
//! and its exit status. `--quick` is the robustness test of the default numerics: four scenes
//! of the family (seed 1), each run with the numerics the run plan derives from its physics,
//! and every one that the geometry admits must pass the family's criteria (docs/stress.md).

use coupler::stress::family::{self, Scale, FAMILY};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("coupler-family-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn coupler(args: &[&str], out: &Path) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_coupler"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("start coupler stress family");
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn read_json(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("stress-family.json"))
        .expect("stress-family.json written");
    serde_json::from_str(&text).expect("stress-family.json is JSON")
}

/// The verdict recomputed from a scene's own figures, independently of the command's.
fn meets_criteria(s: &serde_json::Value) -> bool {
    let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    s["status"] == "ok"
        && f("leaked_particles") == 0.0
        && f("energy_drift").abs() <= 0.01
        && f("mass_error") <= 1e-12
        && f("mean_pressure_final") >= 0.8 * f("p_adiabatic")
        && f("mean_pressure_final") <= 1.02 * f("p_isothermal")
}

/// Checks the shape of stress-family.json against the scenes `draw(samples, seed)` makes;
/// returns the scenes.
fn check_json(
    dir: &Path,
    samples: usize,
    seed: u64,
    cap: u64,
) -> (serde_json::Value, Vec<serde_json::Value>) {
    let v = read_json(dir);
    assert_eq!(v["seed"].as_u64(), Some(seed));
    assert_eq!(v["samples"].as_u64(), Some(samples as u64));
    assert_eq!(v["steps_cap"].as_u64(), Some(cap));
    assert_eq!(v["family"].as_array().map(|a| a.len()), Some(FAMILY.len()));
    let scenes = v["scenes"].as_array().expect("scenes").clone();
    assert_eq!(scenes.len(), samples, "every scene is reported");
    assert_eq!(v["run"].as_u64(), Some(samples as u64));
    let drawn = family::draw(samples, seed);
    let mut passed = 0;
    for (s, d) in scenes.iter().zip(&drawn) {
        let name = s["name"].as_str().expect("name");
        assert_eq!(name, d.name);
        let overrides: Vec<&str> = s["overrides"]
            .as_array()
            .expect("overrides")
            .iter()
            .map(|o| o.as_str().unwrap())
            .collect();
        assert_eq!(
            overrides, d.overrides,
            "{name}: the scene of draw({samples}, {seed})"
        );
        for dim in FAMILY {
            let key = match dim.per {
                Some(_) => format!("{}_radii", dim.key),
                None => dim.key.to_string(),
            };
            let x = s["inputs"][&key].as_f64().expect("input");
            assert!(x >= dim.lo && x <= dim.hi, "{name}: {key} = {x}");
            if dim.scale == Scale::Integer {
                assert_eq!(x, x.round());
            }
        }
        let status = s["status"].as_str().expect("status");
        assert!(
            ["ok", "unstable", "failed", "refused", "timeout"].contains(&status),
            "{name}: status {status}"
        );
        let reasons = s["reasons"].as_array().expect("reasons");
        let pass = s["passed"].as_bool().expect("passed");
        assert_eq!(pass, reasons.is_empty(), "{name}");
        assert_eq!(
            pass,
            meets_criteria(s),
            "{name}: the verdict follows the criteria: {s}"
        );
        passed += pass as u64;
        if status != "refused" {
            let done = s["steps_done"].as_u64().expect("steps_done");
            let planned = s["steps_planned"].as_u64().expect("steps_planned");
            assert!(
                planned <= cap && done <= planned,
                "{name}: {done} of {planned}"
            );
            assert!(s["wall_s"].as_f64().unwrap() > 0.0);
        } else {
            assert!(!reasons.is_empty());
        }
        // The scene file was written, and gives no numerical key.
        let file = std::fs::read_to_string(dir.join("scenes").join(format!("{name}.toml")))
            .expect("scene file written");
        for section in ["[run]", "[sph]", "[contact]", "[structure]"] {
            assert!(!file.contains(section), "{name}: {file}");
        }
    }
    assert_eq!(v["passed"].as_u64(), Some(passed));
    (v, scenes)
}

#[test]
fn the_quick_family_passes_every_scene() {
    let dir = tmp("quick");
    let out = coupler(&["stress", "family", "--quick", "--jobs", "2"], &dir);
    assert!(
        out.status.success(),
        "exit status {} without --require: scene failures are not a harness error",
        out.status
    );
    let (v, scenes) = check_json(&dir, family::QUICK_SAMPLES, 1, family::QUICK_STEPS);
    let md = std::fs::read_to_string(dir.join("stress-family.md")).expect("stress-family.md");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = format!("passed {} of {}", v["passed"], family::QUICK_SAMPLES);
    assert!(md.contains(&line) && stdout.contains(&line), "{line}");
    // The one refusal the family meets today is the documented limit of the geometry (an outlet
    // wider than the tank's top face, docs/limitations.md); every scene that runs must pass,
    // and most of them run.
    let outlet_limit = |s: &serde_json::Value| {
        s["status"] == "refused" && s["reasons"].to_string().contains("half the tank edge")
    };
    let ran = scenes.iter().filter(|s| !outlet_limit(s)).count();
    assert!(ran >= 3, "{ran} of {} scenes ran", scenes.len());
    let failed: Vec<String> = scenes
        .iter()
        .filter(|s| s["passed"] != true && !outlet_limit(s))
        .map(|s| {
            format!(
                "{} ({}): {}",
                s["name"].as_str().unwrap(),
                s["overrides"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .skip(1)
                    .map(|o| o.as_str().unwrap())
                    .collect::<Vec<_>>()
                    .join(" "),
                s["reasons"]
            )
        })
        .collect();
    assert!(
        failed.is_empty(),
        "quick family scenes that fail with the default numerics:\n{}",
        failed.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--require P` turns too few passes into exit status 1, whatever the scenes did; a bad
/// fraction is an argument error (2).
#[test]
fn require_sets_the_exit_status_from_the_passes() {
    let dir = tmp("require");
    let run = |p: &str| {
        let args = "stress family --samples 3 --seed 5 --steps 2 --jobs 2 --require";
        let mut a: Vec<&str> = args.split(' ').collect();
        a.push(p);
        coupler(&a, &dir)
    };
    let out = run("1");
    let (v, _) = check_json(&dir, 3, 5, 2);
    let passed = v["passed"].as_u64().unwrap();
    assert_eq!(
        out.status.code(),
        Some(if passed == 3 { 0 } else { 1 }),
        "{passed} of 3 passed"
    );
    let _ = std::fs::remove_dir_all(&dir);
    // The same sweep asked for no more than it got exits 0.
    let p = format!("{:.6}", (passed as f64 / 3.0 - 1e-6).max(0.0));
    let out = run(&p);
    assert_eq!(
        out.status.code(),
        Some(0),
        "--require {p} with {passed} of 3 passed"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let bad = coupler(&["stress", "family", "--require", "1.5"], &dir);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--require"));
    assert!(!dir.exists(), "an argument error starts no sweep");
}

/// A scene past its wall-clock budget is stopped and fails with status "timeout" (a hang is a
/// failure, never a wait), and the sweep goes on to the next scene.
#[test]
fn a_scene_past_its_budget_is_a_timeout() {
    let dir = tmp("timeout");
    let args = "stress family --samples 4 --seed 1 --budget 2 --jobs 2";
    let out = coupler(&args.split(' ').collect::<Vec<_>>(), &dir);
    assert!(out.status.success(), "{}", out.status);
    let v = read_json(&dir);
    let scenes = v["scenes"].as_array().expect("scenes");
    assert_eq!(scenes.len(), 4);
    let mut timed_out = 0;
    for s in scenes {
        if s["status"] == "refused" {
            continue;
        }
        let name = s["name"].as_str().unwrap();
        assert_eq!(
            s["status"], "timeout",
            "{name}: a 10 ms scene does not finish in 2 s"
        );
        assert_eq!(s["passed"], false);
        let reason = s["reasons"][0].as_str().unwrap();
        assert!(
            reason.starts_with("timeout: wall-clock budget of 2 s"),
            "{reason}"
        );
        let wall = s["wall_s"].as_f64().unwrap();
        assert!(
            (2.0..10.0).contains(&wall),
            "{name}: stopped after {wall} s"
        );
        timed_out += 1;
    }
    assert!(timed_out >= 2, "{timed_out} scenes ran");
    let _ = std::fs::remove_dir_all(&dir);
}
