//! `coupler bench` and `coupler stress` machinery on one tiny case / axis each: child workers,
//! wait4 measurements, bench.csv / bench.png / stress.json structure; and the whole `--quick`
//! sweeps of both commands (every case, every axis), as CI runs them.

use coupler::bench::{self, BenchOptions};
use coupler::stress::{self, StressOptions};
use std::path::PathBuf;
use std::time::Duration;

fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_coupler"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("coupler-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn bench_writes_csv_and_png_for_one_case() {
    let dir = tmp("bench");
    let opts = BenchOptions {
        cases: vec!["penalty-bounce".into()],
        quick: true,
        out_dir: dir.clone(),
        exe: exe(),
        budget: Duration::from_secs(30),
    };
    let rows = bench::run_bench(&opts).expect("bench runs");
    assert_eq!(
        rows.len(),
        bench::sweep::configs("penalty-bounce", true).len()
    );
    let text = std::fs::read_to_string(dir.join("bench.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, bench::COLUMNS);
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), rows.len());
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    for l in &body {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{l}");
        assert_eq!(cells[col("case")], "penalty-bounce");
        assert_eq!(cells[col("status")], "ok", "{l}");
        let wall: f64 = cells[col("wall_s")].parse().unwrap();
        let rss: f64 = cells[col("peak_rss_mb")].parse().unwrap();
        let err: f64 = cells[col("error")].parse().unwrap();
        assert!(wall > 0.0 && wall < 30.0, "{l}");
        // A child process of this program holds at least a megabyte resident.
        assert!(rss > 1.0, "{l}");
        assert!(err.is_finite() && err >= 0.0, "{l}");
    }
    // Velocity Verlet at 0.4 µs meets the verify tolerance of the case (1 %).
    let verlet = rows
        .iter()
        .find(|r| r.config.integrator == "verlet" && (r.config.dt - 0.4e-6).abs() < 1e-12)
        .unwrap();
    assert!(verlet.outcome.error.unwrap() < 0.01, "{:?}", verlet.outcome);
    let png = std::fs::read(dir.join("bench.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(dir.join("bench-penalty-bounce.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stress_writes_envelope_for_one_axis() {
    let dir = tmp("stress");
    let opts = StressOptions {
        axes: vec!["dt-penalty".into()],
        quick: true,
        out_dir: dir.clone(),
        exe: exe(),
        budget: Duration::from_secs(30),
    };
    let res = stress::run_stress(&opts).expect("stress runs");
    assert_eq!(res.len(), 1);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stress.json")).unwrap()).unwrap();
    let axes = v["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 1);
    let a = &axes[0];
    assert_eq!(a["axis"], "dt-penalty");
    for key in [
        "values_tried",
        "largest_stable",
        "predicted_limit",
        "first_unstable_reason",
        "trials",
    ] {
        assert!(a.get(key).is_some(), "stress.json axis lacks {key}");
    }
    let tried = a["values_tried"].as_array().unwrap();
    assert!(!tried.is_empty());
    // The one-sided contact's kick–drift limit √(m/ε) in units of 2√(m/ε).
    assert_eq!(
        a["predicted_limit"].as_f64(),
        Some(coupler::contact::penalty_step::OMEGA_DT / 2.0)
    );
    // A tenth of the critical step is well inside the envelope.
    assert!(a["trials"][0]["stable"].as_bool().unwrap(), "{a}");
    let ls = a["largest_stable"].as_f64().unwrap();
    assert!(ls >= 0.1, "{a}");
    // Tried values are reported in order, and the envelope is one of them.
    assert!(tried.iter().any(|t| t.as_f64() == Some(ls)));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `coupler bench --quick` and `coupler stress --quick`, all cases and axes, as CI runs them.
/// Every bench configuration is expected to run: each row must end "ok" (a timeout, an
/// unstable or a failed run is a miss). The time comparisons carry their spread (repeats,
/// interleaved) and print a saving only where it is resolved. A stress trial may fail only
/// where the axis names it: its first unstable value (with the reason), a value on the easy
/// side of the envelope (`unstable_below`), or one past the first failure on an axis swept
/// past it; none may run out of time.
#[test]
fn the_quick_sweeps_cover_every_case_and_axis() {
    let dir = tmp("quick-bench");
    let cases: Vec<String> = bench::sweep::case_names()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let rows = bench::run_bench(&BenchOptions {
        cases: cases.clone(),
        quick: true,
        out_dir: dir.clone(),
        exe: exe(),
        budget: Duration::from_secs(120),
    })
    .expect("bench --quick runs");
    for case in &cases {
        let of: Vec<_> = rows.iter().filter(|r| &r.config.case == case).collect();
        assert!(!of.is_empty(), "no rows for {case}");
        for r in of {
            assert_eq!(
                r.outcome.status, "ok",
                "{case} / {}: {}",
                r.config.label, r.outcome.message
            );
            assert_eq!(
                r.wall.n, r.config.repeats as usize,
                "{case} / {}",
                r.config.label
            );
        }
    }
    for case in ["skip", "overhead", "throughput"] {
        for r in rows.iter().filter(|r| r.config.case == case) {
            assert!(
                r.solve.n >= bench::spread::MIN_RESOLVING,
                "{case} / {}: {} repeats cannot resolve a difference",
                r.config.label,
                r.solve.n
            );
            assert!(r.solve.min <= r.solve.median && r.solve.median <= r.solve.max);
        }
    }
    let table = bench::skip_table(&rows);
    let variants = rows.iter().filter(|r| r.config.case == "skip").count();
    assert_eq!(table.len(), 2 + variants, "{table:#?}");
    for line in &table[3..] {
        assert!(
            line.contains("saves ") || line.contains("costs ") || line.contains("not resolved"),
            "{line}"
        );
    }
    let through: Vec<_> = rows
        .iter()
        .filter(|r| r.config.case == "throughput")
        .collect();
    assert!(through.iter().all(|r| r.outcome.get("updates_per_s") > 0.0));
    for r in rows.iter().filter(|r| r.config.case == "dead-peer") {
        let latency = r.outcome.get("exit_after_fault_s");
        assert!(latency > 0.0 && latency.is_finite(), "{:?}", r.outcome);
        if r.config.fault == "stop-fluid" {
            // Found by the deadline, not before it (the wait began at most a step earlier).
            assert!(
                latency > 0.5 * bench::fault::STOP_DEADLINE_S,
                "{:?}",
                r.outcome
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);

    let dir = tmp("quick-stress");
    let axes = stress::axis_names();
    let res = stress::run_stress(&StressOptions {
        axes: axes.iter().map(|a| a.to_string()).collect(),
        quick: true,
        out_dir: dir.clone(),
        exe: exe(),
        budget: Duration::from_secs(120),
    })
    .expect("stress --quick runs");
    assert_eq!(res.len(), axes.len());
    for a in &res {
        let name = &a.axis;
        assert!(
            a.largest_stable.is_some(),
            "{name}: nothing ran stably: {a:?}"
        );
        assert!(a.not_reached.is_none(), "{name}: ran out of time: {a:?}");
        let harder = |v: f64, than: f64| {
            if a.direction == "down" {
                v < than
            } else {
                v > than
            }
        };
        for t in &a.trials {
            assert!(
                t.status != "timeout" && t.status != "interrupted",
                "{name} at {}: {}",
                t.value,
                t.status
            );
            if t.stable {
                continue;
            }
            let named = a.first_unstable == Some(t.value)
                || a.unstable_below == Some(t.value)
                || a.first_unstable.is_some_and(|f| harder(t.value, f));
            assert!(
                named,
                "{name}: the run at {} failed ({}: {}) where the axis expects it to run: {a:?}",
                t.value, t.status, t.message
            );
            assert!(!t.message.is_empty(), "{name} at {}: no reason", t.value);
        }
        if a.first_unstable.is_some() {
            assert!(
                a.first_unstable_reason
                    .as_deref()
                    .is_some_and(|r| !r.is_empty()),
                "{name}: first unstable value without a reason: {a:?}"
            );
        }
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stress.json")).unwrap()).unwrap();
    for a in v["axes"].as_array().unwrap() {
        assert!(a["largest_stable"].as_f64().is_some(), "{a}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The skip table from rows of known samples: a variant whose step-loop times overlap the
/// baseline's is "not resolved" even though its median is 30 % lower (a single run each would
/// have printed a 30 % saving); one below every baseline sample is a saving.
#[test]
fn the_skip_table_prints_no_saving_inside_the_spread() {
    use bench::child::ChildRun;
    use bench::config::{Config, Outcome};
    let row = |label: &str, loops: &[f64]| {
        let cfg = Config::scene("skip", label, "paper", &[]);
        let runs = loops
            .iter()
            .map(|&l| {
                let mut o = Outcome::ok(f64::NAN, "-", l);
                o.extra.insert("output_seconds".into(), 0.0);
                let r = ChildRun {
                    result: Ok(o.clone()),
                    wall_s: l + 0.1,
                    cpu_s: l,
                    peak_rss_mb: 10.0,
                    timed_out: false,
                };
                (r, o)
            })
            .collect();
        bench::Row::of(cfg, runs)
    };
    let rows = vec![
        row("baseline", &[0.20, 0.21, 0.19, 0.22, 0.20]),
        row("noisy", &[0.14, 0.13, 0.14, 0.21, 0.14]),
        row("faster", &[0.14, 0.13, 0.14, 0.15, 0.14]),
        row("once", &[0.10]),
    ];
    let t = bench::skip_table(&rows);
    let line = |l: &str| t.iter().find(|x| x.starts_with(l)).unwrap().clone();
    assert!(line("noisy").contains("not resolved"), "{t:#?}");
    assert!(line("faster").contains("saves 30.0%"), "{t:#?}");
    assert!(line("once").contains("not resolved"), "{t:#?}");
    assert!(line("baseline").contains("baseline"), "{t:#?}");
    assert!(line("noisy").contains("0.140 [0.130–0.210] ×5"), "{t:#?}");
}

#[test]
fn unknown_names_are_clear_errors() {
    let e = bench::select_cases(&["nope".into()]).unwrap_err();
    assert!(e.contains("nope") && e.contains("sod-1d"), "{e}");
    let e = stress::select_axes(&["nope".into()]).unwrap_err();
    assert!(e.contains("nope") && e.contains("dt-coupled"), "{e}");
    let e = stress::select_axes(&["family".into()]).unwrap_err();
    assert!(e.contains("coupler stress family --quick"), "{e}");
}

#[test]
fn scene_overrides_apply_and_are_validated() {
    let (s, _) = bench::worker::scene_with(
        "paper",
        &[
            "sph.integrator=\"leapfrog\"".into(),
            "tube.enabled=false".into(),
        ],
    )
    .unwrap();
    assert_eq!(s.sph.integrator, "leapfrog");
    assert!(!s.tube.enabled);
    let e = bench::worker::scene_with("paper", &["gas.pressure=-1.0".into()]).unwrap_err();
    assert!(e.contains("gas.pressure"), "{e}");
}
