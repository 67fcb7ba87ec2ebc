//! The result of one verification case (docs/verification.md), shared by the solver libraries that implement
//! the cases and the coupler that prints them and writes `verify.json`.

use serde::{Deserialize, Serialize};

/// One row of `verify.json`: `passed` is `value <= tolerance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// Stable case name (docs/verification.md), e.g. `"sod-1d"`.
    pub name: String,
    /// What `value` measures, e.g. `"L1 density error (volume-weighted, |x|<0.4)"`.
    pub metric: String,
    /// The measured error (relative unless `metric` says otherwise).
    pub value: f64,
    pub tolerance: f64,
    pub passed: bool,
    /// Further figures worth reporting beside the metric (name, value).
    pub extra: Vec<(String, f64)>,
}

impl CaseResult {
    /// A result with `passed` computed from value and tolerance (NaN never passes).
    pub fn new(name: &str, metric: &str, value: f64, tolerance: f64) -> CaseResult {
        CaseResult {
            name: name.to_string(),
            metric: metric.to_string(),
            value,
            tolerance,
            passed: value <= tolerance,
            extra: Vec::new(),
        }
    }

    /// Adds a named extra figure.
    pub fn with(mut self, name: &str, value: f64) -> CaseResult {
        self.extra.push((name.to_string(), value));
        self
    }
}
