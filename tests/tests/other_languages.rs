//! The participant SDK in C and Python: their example structure solvers run the default scene
//! (the paper's example, 10 000 steps) to `status: "ok"` with the gas held and the energy
//! audited within the coupler's warning limit. (The C example is a subject of `conformance.rs`;
//! `.ci/run` runs that suite on the Python example with `FSI_CONFORMANCE_CMD`.)
//!
//! C: `protocol/capi/examples/spring_net.c`, compiled by [`c_example`] with the system's `cc`.
//! Python: `protocol/python/examples/spring_net.py` on the package `fsi_participant`, which must
//! be installed in the interpreter named by `FSI_PYTHON` (docs/structure-solver.md, "Install and
//! run"); `.ci/run` makes a virtual environment, installs it with maturin and runs these tests
//! with `--ignored`. Without `FSI_PYTHON` the Python tests fail saying so; they are
//! `#[ignore]`d so that `cargo test --workspace` needs no Python package.

use fsi_tests::binaries::{c_example, workspace_binary};
use fsi_tests::harness::Watchdog;
use fsi_tests::real::{read_summary, Scratch};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The interpreter with `fsi_participant` installed, and the example's command line.
fn python_command() -> String {
    let python = std::env::var("FSI_PYTHON").unwrap_or_else(|_| {
        panic!(
            "FSI_PYTHON is not set: name a Python interpreter with the package fsi_participant \
             installed (python3 -m venv v && v/bin/pip install maturin numpy && \
             v/bin/pip install ./protocol/python; FSI_PYTHON=v/bin/python)"
        )
    });
    let script = root().join("protocol/python/examples/spring_net.py");
    format!("'{python}' '{}'", script.canonicalize().unwrap().display())
}

/// `coupler run --structure CMD --no-visual`: the default scene, all its steps; asserts a
/// sound run and returns the summary.
fn default_scene(tag: &str, structure: &str) -> serde_json::Value {
    let _dog = Watchdog::new(tag, Duration::from_secs(900));
    let s = Scratch::new(tag);
    let out = s.path("out");
    let t0 = Instant::now();
    let o = Command::new(workspace_binary("coupler"))
        .args(["run", "--no-visual", "--structure", structure, "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .output()
        .expect("run the coupler");
    let summary = read_summary(&out);
    eprintln!(
        "{tag}: {:.1} s wall, {} steps, energy drift {}, leaked {}, solver {}",
        t0.elapsed().as_secs_f64(),
        summary["steps"],
        summary["energy_drift"],
        summary["leaked_particles"],
        summary["structure_solver"]
    );
    assert!(
        o.status.success(),
        "{tag}: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(summary["status"], "ok", "{summary}");
    assert_eq!(summary["steps"], 10_000);
    assert_eq!(summary["leaked_particles"], 0, "{summary}");
    let drift = summary["energy_drift"].as_f64().unwrap();
    assert!(
        drift.abs() < coupler::run::ENERGY_WARNING,
        "{tag}: energy drift {drift}"
    );
    summary
}

#[test]
fn the_c_example_runs_the_default_scene() {
    let c = c_example();
    let s = default_scene("c-default-scene", c.to_str().unwrap());
    assert_eq!(s["structure_solver"], "spring_net C example 0.1.0");
}

#[test]
#[ignore = "needs the Python package (FSI_PYTHON); .ci/run installs it and runs this"]
fn the_python_example_runs_the_default_scene() {
    let s = default_scene("python-default-scene", &python_command());
    assert_eq!(s["structure_solver"], "spring_net Python example 0.1.0");
}

/// The two examples compute the same film: the Python one adds in the C one's order
/// (`spring_sum`, `seq_add`), so 300 steps of the default scene give the same history (every
/// diagnostic of both participants, every 10 steps) and the same final figures, bit for bit.
/// (Not the state_hash: it covers each participant's checkpoint bytes, whose encoding is each
/// example's own.)
#[test]
#[ignore = "needs the Python package (FSI_PYTHON); .ci/run installs it and runs this"]
fn the_c_and_python_examples_compute_the_same_bits() {
    let _dog = Watchdog::new("c-python-bits", Duration::from_secs(300));
    let s = Scratch::new("c-python-bits");
    let c = c_example();
    let hash = |structure: &str, tag: &str| {
        let out = s.path(tag);
        let o = Command::new(workspace_binary("coupler"))
            .args([
                "run",
                "--steps",
                "300",
                "--no-visual",
                "--structure",
                structure,
            ])
            .arg("--out")
            .arg(&out)
            .stdin(Stdio::null())
            .output()
            .expect("run the coupler");
        assert!(
            o.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let summary = read_summary(&out);
        let finals: Vec<String> = [
            "energy_final",
            "mass_final",
            "mean_pressure_final",
            "max_penetration",
            "collisions",
        ]
        .iter()
        .map(|k| summary[*k].to_string())
        .collect();
        let history = std::fs::read_to_string(out.join("history.csv")).expect("history.csv");
        (finals, history)
    };
    assert_eq!(
        hash(c.to_str().unwrap(), "c"),
        hash(&python_command(), "python"),
        "the C and Python examples differ after 300 steps"
    );
}
