//! `coupler riemann --scan`: the default gas scheme's parameters chosen over a family of shock
//! tubes. Every setting of the grid runs every problem of [`PROBLEMS`] at the preset's particle
//! count; a problem's error (L1 of ρ) is divided by the best peer's on that problem where one
//! was measured, else by the best of the grid; a setting is scored by its WORST ratio, and the
//! setting with the smallest score among those meeting the bars is chosen. The Markdown it
//! prints is `docs/gas-scheme.md`.

use fluid::gas_scheme::GasParams;
use fluid::shock_tube::{self, Problem, Request};
use rayon::prelude::*;
use std::fmt::Write as _;

/// The problems of the scan (presets of `coupler riemann`).
pub const PROBLEMS: &[&str] = &[
    "sod",
    "lax",
    "toro-1",
    "toro-2",
    "toro-3",
    "toro-4",
    "toro-5",
    "blastwave",
];

/// A peer's figure on a problem at the preset's particle count (L1 of ρ, the same metric).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peer {
    pub problem: &'static str,
    pub code: &'static str,
    pub error: f64,
    /// The figure is a bar the default scheme must meet.
    pub bar: bool,
}

/// The best peer figures known: PySPH 1.0b2, each of its schemes run on the same set-up (equal
/// masses, the same particle count, the same window and metric), the best kept.
pub const PEERS: &[Peer] = &[
    Peer {
        problem: "sod",
        code: "PySPH 1.0b2 MAGMA2",
        error: 2.62e-3,
        bar: true,
    },
    Peer {
        problem: "blastwave",
        code: "PySPH 1.0b2 MAGMA2",
        error: 2.93e-2,
        bar: true,
    },
];

/// The parameter grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub eta: Vec<f64>,
    pub conductivity: Vec<f64>,
    pub alpha_min: Vec<f64>,
    pub decay: Vec<f64>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            eta: vec![1.0, 1.1],
            conductivity: vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
            alpha_min: vec![0.1, 0.2],
            decay: vec![0.2],
        }
    }
}

impl Grid {
    pub fn settings(&self) -> Vec<GasParams> {
        let mut out = Vec::new();
        for &eta in &self.eta {
            for &conductivity in &self.conductivity {
                for &alpha_min in &self.alpha_min {
                    for &decay in &self.decay {
                        out.push(GasParams {
                            eta,
                            conductivity,
                            alpha_min,
                            decay,
                        });
                    }
                }
            }
        }
        out
    }
}

/// One setting's errors on every problem (∞: the run failed).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub params: GasParams,
    pub errors: Vec<f64>,
    pub seconds: Vec<f64>,
}

/// The scan's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub problems: Vec<Problem>,
    pub rows: Vec<Row>,
    /// Per problem: the reference error (best peer, else best of the grid) and its source.
    pub reference: Vec<(f64, String)>,
    /// Index of the chosen row (None: no setting meets the bars).
    pub chosen: Option<usize>,
}

fn bar_of(problem: &str) -> Option<f64> {
    PEERS
        .iter()
        .find(|p| p.problem == problem && p.bar)
        .map(|p| p.error)
}

impl Scan {
    /// ratio of row `r` on problem `k`.
    pub fn ratio(&self, r: usize, k: usize) -> f64 {
        self.rows[r].errors[k] / self.reference[k].0
    }

    /// The worst ratio of row `r` and the problem it is on.
    pub fn score(&self, r: usize) -> (f64, usize) {
        (0..self.problems.len())
            .map(|k| (self.ratio(r, k), k))
            .fold(
                (0.0, 0),
                |a, b| if b.0 > a.0 || b.0.is_nan() { b } else { a },
            )
    }

    /// Whether row `r` meets every bar.
    pub fn meets_bars(&self, r: usize) -> bool {
        self.problems
            .iter()
            .enumerate()
            .all(|(k, p)| bar_of(&p.name).is_none_or(|b| self.rows[r].errors[k] <= b))
    }
}

/// The problems at their presets, laid out for the largest η of the grid (every setting runs
/// the same tube).
pub fn problems(grid: &Grid) -> Result<Vec<Problem>, String> {
    let eta = grid.eta.iter().cloned().fold(0.0, f64::max);
    PROBLEMS
        .iter()
        .map(|name| {
            Problem::resolve(
                &Request {
                    preset: Some(name.to_string()),
                    ..Request::default()
                },
                eta,
            )
        })
        .collect()
}

/// Runs the grid over the problems on the current rayon pool (each run on one thread; the
/// results do not depend on the scheduling). `progress` is called after each setting.
pub fn scan(grid: &Grid, progress: impl Fn(usize, usize) + Sync) -> Result<Scan, String> {
    let problems = problems(grid)?;
    let settings = grid.settings();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let interrupted = || crate::run::INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed);
    let rows: Vec<Row> = settings
        .par_iter()
        .map(|params| {
            let scheme = params.scheme();
            if interrupted() {
                // Ctrl-C: the remaining settings are not run.
                return Row {
                    params: *params,
                    errors: vec![f64::NAN; problems.len()],
                    seconds: vec![f64::NAN; problems.len()],
                };
            }
            let (errors, seconds) = problems
                .iter()
                .map(|p| match shock_tube::run(p, &scheme) {
                    Ok(o) => (o.errors.rho, o.wall_seconds),
                    Err(_) => (f64::INFINITY, f64::NAN),
                })
                .unzip();
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(k, settings.len());
            Row {
                params: *params,
                errors,
                seconds,
            }
        })
        .collect();
    if interrupted() {
        return Err("interrupted: the scan stopped before its end".into());
    }
    let reference = problems
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let best = rows
                .iter()
                .map(|r| r.errors[k])
                .fold(f64::INFINITY, f64::min);
            match PEERS.iter().find(|q| q.problem == p.name) {
                Some(q) => (q.error, q.code.to_string()),
                None => (best, "best of this grid".to_string()),
            }
        })
        .collect();
    let mut s = Scan {
        problems,
        rows,
        reference,
        chosen: None,
    };
    s.chosen = (0..s.rows.len())
        .filter(|&r| s.meets_bars(r))
        .min_by(|&a, &b| s.score(a).0.total_cmp(&s.score(b).0));
    Ok(s)
}

fn params_cells(p: &GasParams) -> String {
    format!(
        "| {} | {} | {} | {} ",
        p.eta, p.conductivity, p.alpha_min, p.decay
    )
}

fn table_header(s: &Scan) -> String {
    let mut h = String::from("| η | α_u | α_min | decay ");
    let mut sep = String::from("|---:|---:|---:|---:");
    for p in &s.problems {
        let _ = write!(h, "| {} ", p.name);
        sep.push_str("|---:");
    }
    h.push_str("| worst ratio |\n");
    sep.push_str("|---|\n");
    h + &sep
}

fn table_row(s: &Scan, r: usize) -> String {
    let mut line = params_cells(&s.rows[r].params);
    for k in 0..s.problems.len() {
        let e = s.rows[r].errors[k];
        let flag = if bar_of(&s.problems[k].name).is_some_and(|b| e > b) {
            " ✗"
        } else {
            ""
        };
        let _ = write!(line, "| {e:.3e} ({:.2}){flag} ", s.ratio(r, k));
    }
    let (score, k) = s.score(r);
    let _ = writeln!(line, "| {score:.2} ({}) |", s.problems[k].name);
    line
}

/// The CSV of every run: one row per setting and problem.
pub fn csv_rows(s: &Scan) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (r, row) in s.rows.iter().enumerate() {
        for (k, p) in s.problems.iter().enumerate() {
            out.push(vec![
                row.params.eta.to_string(),
                row.params.conductivity.to_string(),
                row.params.alpha_min.to_string(),
                row.params.decay.to_string(),
                p.name.clone(),
                format!("{:e}", row.errors[k]),
                format!("{:e}", s.ratio(r, k)),
                format!("{:e}", row.seconds[k]),
            ]);
        }
    }
    out
}

/// The Markdown of `docs/gas-scheme.md`.
pub fn markdown(s: &Scan, grid: &Grid) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# The default gas scheme, chosen over shock tubes\n");
    let _ = writeln!(
        m,
        "This page is the output of `coupler riemann --scan` (the command prints it; \
         `scan.csv` in its output folder has every run). The gas scheme of `coupler riemann` and \
         of the gas verification cases is `fluid::gas_scheme::GasParams::default()`: cubic \
         spline, variable smoothing length h = η m/ρ with grad-h terms, density by summation, \
         Monaghan viscosity (α = 1, β = 2) under the Morris–Monaghan switch (α relaxing to \
         α_min over h/(decay·c)), Price's artificial conductivity α_u, leapfrog at Courant 0.5. \
         Its free parameters are scanned here over a family of shock tubes, and one setting \
         is chosen for all of them: no problem gets its own. The 3-D default \
         (`GasParams::default_3d()`, the `sod-3d` case) is the same with η = 1.2.\n"
    );
    let _ = writeln!(m, "## Problems\n");
    let _ = writeln!(
        m,
        "Each runs with equal-mass particles at the preset's count (`coupler riemann PRESET`), \
         walls where they do not disturb the window by t. Metric: the L1 density error over \
         the window, Σ V_i |ρ_i − ρ_exact(x_i)| / Σ V_i with V_i = m_i/ρ_i (the `sod-1d` metric). \
         The reference of a problem is the best peer's error on the same set-up where one was \
         measured, else the smallest error of the grid. Peer figures: PySPH 1.0b2 on this \
         machine with its own set-ups of Sod (`sod_shocktube.py`, 640 + 80 particles) and of the \
         blast wave (`blastwave.py`, 200 + 200), every one of its schemes run and the best \
         (MAGMA2) kept; none is measured on the other problems, whose reference is therefore \
         the best of the grid (a ratio of 1 there says the setting is the grid's best, not that \
         it matches a peer).\n"
    );
    let _ = writeln!(
        m,
        "| problem | left ρ, u, p | right ρ, u, p | t | domain | window | particles | reference | bar |"
    );
    let _ = writeln!(m, "|---|---|---|---:|---|---|---:|---|---|");
    for (k, p) in s.problems.iter().enumerate() {
        let (ref_e, src) = &s.reference[k];
        let _ = writeln!(
            m,
            "| {} | {}, {}, {} | {}, {}, {} | {} | [{}, {}] | [{}, {}] | {} | {ref_e:.3e} ({src}) | {} |",
            p.name,
            p.left.rho,
            p.left.u,
            p.left.p,
            p.right.rho,
            p.right.u,
            p.right.p,
            p.t,
            p.domain.0,
            p.domain.1,
            p.window.0,
            p.window.1,
            p.particles,
            bar_of(&p.name).map_or("—".to_string(), |b| format!("≤ {b:.3e}"))
        );
    }
    let _ = writeln!(
        m,
        "\nGrid: η ∈ {:?}, α_u ∈ {:?}, α_min ∈ {:?}, decay ∈ {:?}: {} settings × {} problems.\n",
        grid.eta,
        grid.conductivity,
        grid.alpha_min,
        grid.decay,
        s.rows.len(),
        s.problems.len()
    );
    let _ = writeln!(m, "## Choice\n");
    match s.chosen {
        Some(c) => {
            let p = s.rows[c].params;
            let (score, k) = s.score(c);
            let _ = writeln!(
                m,
                "Chosen (smallest worst ratio among the settings that meet both bars): η = {}, \
                 α_u = {}, α_min = {}, decay = {}; its worst ratio is {score:.2}, on {}.\n",
                p.eta, p.conductivity, p.alpha_min, p.decay, s.problems[k].name,
            );
        }
        None => {
            let _ = writeln!(m, "No setting of the grid meets both bars.\n");
        }
    }
    let _ = writeln!(
        m,
        "Each cell: the error and, in brackets, its ratio to the problem's reference; ✗ marks \
         a miss of a bar.\n"
    );
    let mut order: Vec<usize> = (0..s.rows.len()).collect();
    order.sort_by(|&a, &b| s.score(a).0.total_cmp(&s.score(b).0));
    let _ = writeln!(m, "### The 15 settings of smallest worst ratio\n");
    m.push_str(&table_header(s));
    for &r in order.iter().take(15) {
        m.push_str(&table_row(s, r));
    }
    if let Some(c) = s.chosen {
        let p = s.rows[c].params;
        type Axis = (&'static str, fn(&GasParams) -> f64);
        let axes: [Axis; 4] = [
            ("η", |q| q.eta),
            ("α_u", |q| q.conductivity),
            ("α_min", |q| q.alpha_min),
            ("decay", |q| q.decay),
        ];
        for (a, (name, _)) in axes.iter().enumerate() {
            let _ = writeln!(m, "\n### {name} varied, the others at the choice\n");
            m.push_str(&table_header(s));
            for r in 0..s.rows.len() {
                let q = s.rows[r].params;
                let same = axes
                    .iter()
                    .enumerate()
                    .all(|(b, (_, g))| b == a || g(&q) == g(&p));
                if same {
                    m.push_str(&table_row(s, r));
                }
            }
        }
    }
    m
}
