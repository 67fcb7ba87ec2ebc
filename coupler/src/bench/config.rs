//! One configuration of the sweep (what the parent sends a worker) and its outcome (what the
//! worker prints back), both as JSON.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A configuration: the case, its knobs, and how to label it in `bench.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Case: sod-1d, sod-3d, acoustic, cylinder-inflation, penalty-bounce, scene, jitter,
    /// throughput, dead-peer.
    pub kind: String,
    /// Case name written in bench.csv (`paper`, `free-expansion`, `skip`, `overhead`, …).
    pub case: String,
    /// Series label (the configuration without its resolution / time step).
    pub label: String,
    /// Particles (Sod: left of the diaphragm; acoustic: over 2L; scene: per tank edge),
    /// elements around (cylinder), steps per contact (bounce).
    pub resolution: u64,
    /// Coupling time step [s] (0: the case's default).
    pub dt: f64,
    /// Steps (0: the case's default).
    pub steps: u64,
    pub integrator: String,
    pub kernel: String,
    pub h_mode: String,
    pub viscosity: String,
    pub boundary: String,
    /// "processes", "in-process" or "-" (not a coupled run).
    pub mode: String,
    /// Shipped scene the scene cases start from.
    pub scene: String,
    /// Scene overrides `section.key=<TOML value>`.
    pub overrides: Vec<String>,
    /// VTK frames and plots on (scene cases).
    pub visual: bool,
    /// A free parameter of the case (jitter amplitude, bounce speed, …).
    pub param: f64,
    /// Where a scene run writes its folder.
    pub out_dir: String,
    /// Runs of this configuration, interleaved with the other configurations of its case
    /// (a time comparison needs several: [`crate::bench::spread`]).
    #[serde(default = "one")]
    pub repeats: u32,
    /// The fault a `dead-peer` run injects: "kill-fluid", "kill-structure" (SIGKILL) or
    /// "stop-fluid" (SIGSTOP, found by the step deadline).
    #[serde(default)]
    pub fault: String,
}

fn one() -> u32 {
    1
}

impl Config {
    pub fn new(kind: &str, case: &str, label: &str) -> Config {
        Config {
            kind: kind.into(),
            case: case.into(),
            label: label.into(),
            resolution: 0,
            dt: 0.0,
            steps: 0,
            integrator: "-".into(),
            kernel: "-".into(),
            h_mode: "-".into(),
            viscosity: "-".into(),
            boundary: "-".into(),
            mode: "-".into(),
            scene: String::new(),
            overrides: Vec::new(),
            visual: false,
            param: 0.0,
            out_dir: String::new(),
            repeats: 1,
            fault: String::new(),
        }
    }

    /// A coupled run of a shipped scene with `overrides`.
    pub fn scene(case: &str, label: &str, scene: &str, overrides: &[&str]) -> Config {
        let mut c = Config::new("scene", case, label);
        c.scene = scene.into();
        c.overrides = overrides.iter().map(|s| s.to_string()).collect();
        c.mode = "in-process".into();
        c
    }

    pub fn with(mut self, f: impl FnOnce(&mut Config)) -> Config {
        f(&mut self);
        self
    }
}

/// What one run produced.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// "ok", "unstable" or "failed" (as summary.json).
    pub status: String,
    pub message: String,
    /// The error against the exact answer (None: not measurable, e.g. the run failed).
    pub error: Option<f64>,
    pub metric: String,
    /// Wall time the case itself reports for its solve (without process start-up) [s].
    pub solve_s: f64,
    /// Further figures (finite values only).
    pub extra: BTreeMap<String, f64>,
    /// Time step actually used [s] and resolution (filled in by the case).
    pub dt: f64,
}

impl Outcome {
    pub fn ok(error: f64, metric: &str, solve_s: f64) -> Outcome {
        Outcome {
            status: "ok".into(),
            message: String::new(),
            error: error.is_finite().then_some(error),
            metric: metric.into(),
            solve_s,
            ..Default::default()
        }
    }

    pub fn failed(status: &str, message: impl Into<String>, metric: &str) -> Outcome {
        Outcome {
            status: status.into(),
            message: message.into(),
            error: None,
            metric: metric.into(),
            ..Default::default()
        }
    }

    /// Adds an extra figure, dropping a non-finite one (JSON has no NaN).
    pub fn with(mut self, key: &str, v: f64) -> Outcome {
        if v.is_finite() {
            self.extra.insert(key.into(), v);
        }
        self
    }

    pub fn get(&self, key: &str) -> f64 {
        self.extra.get(key).copied().unwrap_or(f64::NAN)
    }
}
