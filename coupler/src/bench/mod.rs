//! `coupler bench`: run time against error over resolutions, time steps and model options.
//!
//! Every configuration runs in a child process (`coupler bench-worker <json>`, see [`child`])
//! so that its CPU time and peak memory are its own. The parent writes one row per run to
//! `bench.csv` as soon as it finishes, then `bench.png` (error against wall time, log–log, one
//! series per configuration, each case's Pareto front emphasised) and one plot per case, and
//! prints the fronts and the co-simulation overhead.

pub mod child;
pub mod config;
pub mod fault;
pub mod spread;
pub mod sweep;
pub mod worker;

use crate::output::csv::{Cell, CsvWriter};
use crate::output::plot::{pareto_front, write_png, Plot, Series};
use config::{Config, Outcome};
use spread::{compare, Spread};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Columns of bench.csv.
pub const COLUMNS: &[&str] = &[
    "case",
    "label",
    "resolution",
    "dt",
    "steps",
    "integrator",
    "kernel",
    "h_mode",
    "viscosity",
    "boundary",
    "mode",
    "status",
    "repeats",
    "wall_s",
    "wall_min_s",
    "wall_max_s",
    "cpu_s",
    "peak_rss_mb",
    "solve_s",
    "solve_min_s",
    "solve_max_s",
    "error",
    "error_metric",
    "energy_drift",
    "mass_error",
    "exchange_s",
    "message",
];

/// One configuration's finished runs: the configuration, the parent's measurements (medians
/// over the repeats) and the worker's outcome (its first run's; the first that did not end
/// "ok" if one did not).
#[derive(Debug, Clone)]
pub struct Row {
    pub config: Config,
    pub outcome: Outcome,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub peak_rss_mb: f64,
    /// Wall time of the whole child and the case's own solve time (`Outcome::solve_s`; the
    /// step loop of a scene run) over the repeats.
    pub wall: Spread,
    pub solve: Spread,
}

impl Row {
    /// A row of the runs `runs` of `config` (at least one).
    pub fn of(config: Config, runs: Vec<(child::ChildRun<Outcome>, Outcome)>) -> Row {
        let walls: Vec<f64> = runs.iter().map(|r| r.0.wall_s).collect();
        let cpus: Vec<f64> = runs.iter().map(|r| r.0.cpu_s).collect();
        let solves: Vec<f64> = runs.iter().map(|r| r.1.solve_s).collect();
        let rss = runs.iter().map(|r| r.0.peak_rss_mb).fold(0.0, f64::max);
        let outcome = runs
            .iter()
            .find(|r| r.1.status != "ok")
            .unwrap_or(&runs[0])
            .1
            .clone();
        let wall = Spread::of(&walls);
        Row {
            config,
            outcome,
            wall_s: wall.median,
            cpu_s: Spread::of(&cpus).median,
            peak_rss_mb: rss,
            wall,
            solve: Spread::of(&solves),
        }
    }
}

/// Options of a bench run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub cases: Vec<String>,
    pub quick: bool,
    pub out_dir: PathBuf,
    /// The `coupler` executable that serves `bench-worker`.
    pub exe: PathBuf,
    /// Wall-clock budget of one run.
    pub budget: Duration,
}

/// Checks case names (empty = all); an unknown one is an error listing the allowed names.
pub fn select_cases(names: &[String]) -> Result<Vec<String>, String> {
    let all = sweep::case_names();
    if names.is_empty() {
        return Ok(all.iter().map(|s| s.to_string()).collect());
    }
    for n in names {
        if !all.contains(&n.as_str()) {
            return Err(format!(
                "unknown bench case '{n}'; choose from {}",
                all.join(", ")
            ));
        }
    }
    Ok(names.to_vec())
}

/// Runs the sweep and writes bench.csv, bench.png and bench-<case>.png.
pub fn run_bench(o: &BenchOptions) -> Result<Vec<Row>, String> {
    let cases = select_cases(&o.cases)?;
    std::fs::create_dir_all(&o.out_dir)
        .map_err(|e| format!("cannot create {}: {e}", o.out_dir.display()))?;
    let csv_path = o.out_dir.join("bench.csv");
    let mut csv = CsvWriter::create(&csv_path, COLUMNS)
        .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let mut rows: Vec<Row> = Vec::new();
    'cases: for case in &cases {
        let configs = sweep::configs(case, o.quick);
        let repeats = configs.iter().map(|c| c.repeats.max(1)).max().unwrap_or(1);
        let runs_total: u32 = configs.iter().map(|c| c.repeats.max(1)).sum();
        if repeats > 1 {
            println!(
                "── {case}: {} configurations, {runs_total} runs (each repeated, interleaved)",
                configs.len()
            );
        } else {
            println!("── {case}: {} runs", configs.len());
        }
        let mut runs: Vec<Vec<(child::ChildRun<Outcome>, Outcome)>> =
            vec![Vec::new(); configs.len()];
        // Repeat-major: every configuration once, then again, so that the load of the machine
        // drifts over all of them alike.
        for rep in 0..repeats {
            for (k, cfg) in configs.iter().enumerate() {
                if rep >= cfg.repeats.max(1) {
                    continue;
                }
                if crate::run::interrupted() {
                    println!("interrupted: stopping the sweep; writing what was measured");
                    flush_case(&mut csv, &csv_path, &mut rows, case, &configs, runs)?;
                    break 'cases;
                }
                let mut cfg = cfg.clone();
                let tag = if cfg.repeats > 1 {
                    format!("{case}-{k:02}-{rep}")
                } else {
                    format!("{case}-{k:02}")
                };
                cfg.out_dir = o.out_dir.join("runs").join(tag).display().to_string();
                let r = child::run_child::<_, Outcome>(&o.exe, "bench-worker", &cfg, o.budget);
                let mut outcome = r.result.clone().unwrap_or_else(|m| {
                    Outcome::failed(if r.timed_out { "timeout" } else { "failed" }, m, "-")
                });
                if r.timed_out && outcome.status != "timeout" {
                    outcome.status = "timeout".into();
                    outcome.message =
                        format!("wall-clock budget exceeded, stopped ({})", outcome.message);
                }
                print_progress(&cfg, &r, &outcome, rep, cfg.repeats);
                runs[k].push((r, outcome));
            }
        }
        flush_case(&mut csv, &csv_path, &mut rows, case, &configs, runs)?;
    }
    write_plots(&rows, &o.out_dir).map_err(|e| format!("plot: {e}"))?;
    print_fronts(&rows);
    print_overhead(&rows);
    print_skip(&rows);
    print_throughput(&rows);
    print_dead_peer(&rows);
    Ok(rows)
}

/// The rows of one case from its runs: errors of the scene cases against the case's first
/// configuration, then one csv row each.
fn flush_case(
    csv: &mut CsvWriter,
    csv_path: &Path,
    rows: &mut Vec<Row>,
    case: &str,
    configs: &[Config],
    runs: Vec<Vec<(child::ChildRun<Outcome>, Outcome)>>,
) -> Result<(), String> {
    let mut reference: Option<f64> = None;
    for (k, (cfg, runs)) in configs.iter().zip(runs).enumerate() {
        if runs.is_empty() {
            continue;
        }
        let mut row = Row::of(cfg.clone(), runs);
        let outcome = &mut row.outcome;
        // Scene cases without an exact answer: against the first (finest / baseline) run.
        if cfg.kind == "scene" && cfg.scene != "free-expansion" {
            let p = outcome.get("mean_pressure_final");
            if k == 0 {
                reference = (outcome.status == "ok" && p.is_finite()).then_some(p);
                if reference.is_some() {
                    outcome.error = Some(0.0);
                }
            } else if let (Some(pr), true) = (reference, outcome.status == "ok") {
                outcome.error = Some((p - pr).abs() / pr.abs());
            }
            if case != "paper" {
                outcome.metric =
                    "relative change of the final mean pressure vs the first row of this case"
                        .into();
            }
        }
        write_row(csv, &row).map_err(|e| format!("{}: {e}", csv_path.display()))?;
        rows.push(row);
    }
    Ok(())
}

fn fmt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "-".into()
    }
}

fn print_progress(c: &Config, r: &child::ChildRun<Outcome>, o: &Outcome, rep: u32, repeats: u32) {
    let label = if repeats > 1 {
        format!("{} [{}/{}]", c.label, rep + 1, repeats)
    } else {
        c.label.clone()
    };
    println!(
        "  {:<52} n={:<5} dt={:<9} {:<9} wall {:>7.2} s cpu {:>7.2} s rss {:>6.1} MB error {:>10} {}",
        label,
        c.resolution,
        fmt(o.dt),
        o.status,
        r.wall_s,
        r.cpu_s,
        r.peak_rss_mb,
        o.error.map(fmt).unwrap_or("-".into()),
        if o.status != "ok" { o.message.as_str() } else { "" }
    );
}

fn write_row(csv: &mut CsvWriter, r: &Row) -> std::io::Result<()> {
    let c = &r.config;
    let o = &r.outcome;
    let opt = |v: f64| {
        if v.is_finite() {
            Cell::Num(v)
        } else {
            Cell::Text("")
        }
    };
    csv.row(&[
        Cell::Text(&c.case),
        Cell::Text(&c.label),
        Cell::Int(c.resolution as i64),
        opt(if o.dt > 0.0 { o.dt } else { f64::NAN }),
        opt(if c.steps > 0 {
            c.steps as f64
        } else {
            o.get("steps")
        }),
        Cell::Text(&c.integrator),
        Cell::Text(&c.kernel),
        Cell::Text(&c.h_mode),
        Cell::Text(&c.viscosity),
        Cell::Text(&c.boundary),
        Cell::Text(&c.mode),
        Cell::Text(&o.status),
        Cell::Int(r.wall.n as i64),
        Cell::Num(r.wall_s),
        opt(r.wall.min),
        opt(r.wall.max),
        Cell::Num(r.cpu_s),
        Cell::Num(r.peak_rss_mb),
        opt(r.solve.median),
        opt(r.solve.min),
        opt(r.solve.max),
        opt(o.error.unwrap_or(f64::NAN)),
        Cell::Text(&o.metric),
        opt(o.get("energy_drift")),
        opt(o.get("mass_error")),
        opt(o.get("exchange_seconds")),
        Cell::Text(&o.message),
    ])
}

/// Finite, positive (wall, error) points of a row set.
fn points(rows: &[&Row]) -> Vec<(f64, f64)> {
    rows.iter()
        .filter_map(|r| match r.outcome.error {
            Some(e) if e > 0.0 && e.is_finite() && r.outcome.status == "ok" && r.wall_s > 0.0 => {
                Some((r.wall_s, e))
            }
            _ => None,
        })
        .collect()
}

/// Rows of one case on its Pareto front of (wall time, error).
pub fn front<'a>(rows: &[&'a Row]) -> Vec<&'a Row> {
    let usable: Vec<&Row> = rows
        .iter()
        .copied()
        .filter(|r| {
            matches!(r.outcome.error, Some(e) if e > 0.0 && e.is_finite())
                && r.outcome.status == "ok"
        })
        .collect();
    let pts: Vec<(f64, f64)> = usable
        .iter()
        .map(|r| (r.wall_s, r.outcome.error.unwrap()))
        .collect();
    pareto_front(&pts).into_iter().map(|i| usable[i]).collect()
}

fn cases_of(rows: &[Row]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.contains(&r.config.case) {
            v.push(r.config.case.clone());
        }
    }
    v
}

fn case_series(rows: &[&Row], case_tag: bool) -> Vec<Series> {
    let mut labels: Vec<&str> = Vec::new();
    for r in rows {
        if !labels.contains(&r.config.label.as_str()) {
            labels.push(&r.config.label);
        }
    }
    let mut out = Vec::new();
    for l in labels {
        let mut sel: Vec<&Row> = rows
            .iter()
            .copied()
            .filter(|r| r.config.label == l)
            .collect();
        sel.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
        let pts = points(&sel);
        if !pts.is_empty() {
            out.push(Series::line_markers(l, pts));
        }
    }
    let f = front(rows);
    if f.len() > 0 {
        let pts: Vec<(f64, f64)> = f
            .iter()
            .map(|r| (r.wall_s, r.outcome.error.unwrap()))
            .collect();
        let name = if case_tag {
            format!("Pareto front {}", rows[0].config.case)
        } else {
            "Pareto front".into()
        };
        out.push(Series::line_markers(name, pts).emphasized());
    }
    out
}

fn write_plots(rows: &[Row], dir: &Path) -> std::io::Result<()> {
    let mut all = Vec::new();
    for case in cases_of(rows) {
        if matches!(
            case.as_str(),
            "skip" | "overhead" | "throughput" | "dead-peer"
        ) {
            continue;
        }
        let sel: Vec<&Row> = rows.iter().filter(|r| r.config.case == case).collect();
        let series = case_series(&sel, true);
        if series.is_empty() {
            continue;
        }
        let plot = Plot {
            title: format!("{case}: error against wall time (Pareto front emphasised)"),
            x_label: "wall time per run [s]".into(),
            y_label: sel[0].outcome.metric.clone(),
            log_x: true,
            log_y: true,
            series: series.clone(),
            hlines: vec![],
        };
        write_png(&plot, &dir.join(format!("bench-{case}.png")), 1000, 650)?;
        // In the plot of all cases only the fronts are named: forty legend entries would
        // cover the points (each case's own plot names every series).
        all.extend(series.into_iter().map(|mut s| {
            if !s.emphasis {
                s.label.clear();
            }
            s
        }));
    }
    let plot = Plot {
        title: "coupler bench: error against wall time, all cases (Pareto fronts emphasised; bench-<case>.png names every series)".into(),
        x_label: "wall time per run [s]".into(),
        y_label: "error (the case's metric, see bench.csv)".into(),
        log_x: true,
        log_y: true,
        series: all,
        hlines: vec![],
    };
    write_png(&plot, &dir.join("bench.png"), 1400, 900)
}

fn print_fronts(rows: &[Row]) {
    println!("\nPareto front (wall time vs error) per case:");
    println!(
        "{:<20} {:<50} {:>6} {:>10} {:>9} {:>9} {:>8} {:>11}",
        "case", "configuration", "res", "dt [s]", "wall [s]", "cpu [s]", "RSS MB", "error"
    );
    for case in cases_of(rows) {
        if matches!(
            case.as_str(),
            "skip" | "overhead" | "throughput" | "dead-peer"
        ) {
            continue;
        }
        let sel: Vec<&Row> = rows.iter().filter(|r| r.config.case == case).collect();
        for r in front(&sel) {
            println!(
                "{:<20} {:<50} {:>6} {:>10} {:>9.3} {:>9.3} {:>8.1} {:>11.3e}",
                case,
                r.config.label,
                r.config.resolution,
                fmt(r.outcome.dt),
                r.wall_s,
                r.cpu_s,
                r.peak_rss_mb,
                r.outcome.error.unwrap_or(f64::NAN)
            );
        }
    }
}

fn print_overhead(rows: &[Row]) {
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| r.config.case == "overhead")
        .collect();
    if sel.is_empty() {
        return;
    }
    println!(
        "\nCo-simulation overhead (three processes vs in-process; median [min–max] ×repeats):"
    );
    println!(
        "{:<34} {:>8} {:>28} {:>28} {:>12} {:>9}",
        "run", "steps", "loop [s]", "wall [s]", "exchange [s]", "cpu [s]"
    );
    for r in &sel {
        println!(
            "{:<34} {:>8} {:>28} {:>28} {:>12.4} {:>9.2}",
            r.config.label,
            r.config.steps,
            r.solve.show(3),
            r.wall.show(3),
            r.outcome.get("exchange_seconds"),
            r.cpu_s
        );
    }
    for pair in sel.chunks(2) {
        if let [a, b] = pair {
            println!(
                "  {} → {}: step loop {}, whole run {}",
                a.config.label,
                b.config.label,
                compare(&a.solve, &b.solve),
                compare(&a.wall, &b.wall)
            );
        }
    }
}

fn print_throughput(rows: &[Row]) {
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| r.config.case == "throughput")
        .collect();
    if sel.is_empty() {
        return;
    }
    println!("\nSPH throughput (periodic box, one density + one force evaluation per update; median [min–max] ×repeats):");
    println!(
        "{:<40} {:>10} {:>36} {:>12}",
        "scheme, threads", "particles", "updates/s", "s/eval"
    );
    for r in &sel {
        let o = &r.outcome;
        // updates/s = particles · evaluations / solve time: the spread of the solve times.
        let work = o.get("particles") * r.config.steps.max(1) as f64;
        println!(
            "{:<40} {:>10} {:>11.3e} [{:.3e}–{:.3e}] ×{} {:>12.4}",
            r.config.label,
            o.get("particles"),
            work / r.solve.median,
            work / r.solve.max,
            work / r.solve.min,
            r.solve.n,
            r.solve.median / r.config.steps.max(1) as f64
        );
    }
}

fn print_dead_peer(rows: &[Row]) {
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| r.config.case == "dead-peer")
        .collect();
    if sel.is_empty() {
        return;
    }
    println!("\nDead peer (three processes): seconds from the fault to the coupler's exit, median [min–max] ×repeats:");
    for r in &sel {
        let note = if r.config.fault == "stop-fluid" {
            format!(
                " (step deadline {} s: found {:.3} s after it)",
                fault::STOP_DEADLINE_S,
                r.solve.median - fault::STOP_DEADLINE_S
            )
        } else {
            String::new()
        };
        if r.outcome.status != "ok" {
            println!(
                "{:<34} {}: {}",
                r.config.label, r.outcome.status, r.outcome.message
            );
        } else {
            println!("{:<34} {}{note}", r.config.label, r.solve.show(3));
        }
    }
}

/// The lines of the skip table: each variant's step loop against the baseline's (the first
/// row), as a saving or cost only where [`spread::compare`] resolves it.
pub fn skip_table(rows: &[Row]) -> Vec<String> {
    let sel: Vec<&Row> = rows.iter().filter(|r| r.config.case == "skip").collect();
    let Some(base) = sel.first() else {
        return Vec::new();
    };
    let mut out = vec![
        "Skip what a scene does not need (paper scene, in-process): each variant's step loop against the baseline's, median [min–max] ×repeats, interleaved".to_string(),
        format!(
            "{:<56} {:>28} {:>9} {:>18} {:>11}",
            "variant", "loop [s]", "output", "vs baseline", "Δp/p"
        ),
    ];
    for r in &sel {
        if r.outcome.status != "ok" {
            out.push(format!(
                "{:<56} {}: {}",
                r.config.label, r.outcome.status, r.outcome.message
            ));
            continue;
        }
        let verdict = if std::ptr::eq(*r, *base) {
            "baseline".to_string()
        } else {
            compare(&base.solve, &r.solve).to_string()
        };
        out.push(format!(
            "{:<56} {:>28} {:>9.3} {:>18} {:>11}",
            r.config.label,
            r.solve.show(3),
            r.outcome.get("output_seconds"),
            verdict,
            r.outcome.error.map(fmt).unwrap_or("-".into())
        ));
    }
    out
}

fn print_skip(rows: &[Row]) {
    let lines = skip_table(rows);
    if !lines.is_empty() {
        println!();
    }
    for l in lines {
        println!("{l}");
    }
}

/// `coupler bench-worker <json>`: runs one configuration, prints its outcome line.
pub fn worker_main(json: &str) -> i32 {
    match serde_json::from_str::<Config>(json) {
        Ok(c) => {
            let o = worker::run_config(&c);
            child::print_result(&o);
            0
        }
        Err(e) => {
            eprintln!("coupler bench-worker: bad configuration: {e}");
            2
        }
    }
}

/// The case list for `coupler bench --help`.
pub fn help() -> String {
    let mut s = String::from("Cases (default: all):\n");
    for (n, d) in sweep::CASES {
        s.push_str(&format!("  {n:<20} {d}\n"));
    }
    s.push_str(
        "\nEach configuration runs in its own child process: wall_s, cpu_s (user + system of the run and \
         its participant processes) and peak_rss_mb (largest process) come from wait4. \
         DIR/bench.csv has one row per configuration, DIR/bench.png error against wall time (log–log, \
         Pareto fronts emphasised), DIR/bench-<case>.png one plot per case. The time comparisons \
         (skip, overhead, throughput) and dead-peer run every configuration several times, \
         interleaved with the others of the case: their rows carry repeats and the median, smallest \
         and largest wall_s and solve_s, and a difference is printed as a saving or cost only where \
         the two sets of samples do not overlap (else \"not resolved\").",
    );
    s
}
