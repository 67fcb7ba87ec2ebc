//! `coupler riemann`: a 1-D shock tube through the gas solver ([`fluid::shock_tube`]) with the
//! default gas scheme, its particles in `riemann.csv`, a figure against the exact solution in
//! `riemann.png`, the L1 errors printed and in `riemann.json`; `--scan` runs the parameter scan
//! that chose the default scheme ([`scan`]).

pub mod scan;

use crate::output::csv::{Cell, CsvWriter};
use crate::output::plot::{write_png_grid, Plot, Series};
use fluid::gas_scheme::GasParams;
use fluid::setup::{Integrator, Scheme, SmoothingLength, ViscositySwitch};
use fluid::shock_tube::{self, Outcome, Problem, Request};
use fluid::verification::SchemeChoice;
use std::path::{Path, PathBuf};

/// The presets, one line each (for `--help`).
pub fn help() -> String {
    let mut s = String::from("Presets:\n");
    for p in shock_tube::PRESETS {
        s.push_str(&format!("  {:<10} {}\n", p.name, p.about));
    }
    s.push_str(
        "\nThe diaphragm is at x = 0. Without --domain the walls are placed so that they do not \
         disturb the window by t; a given domain that is too short is run and said so.\n\
         Exit status: 0 ran, 1 the run failed (unstable), 2 bad arguments.",
    );
    s
}

/// `ρ,u,p` → [ρ, u, p].
pub fn parse_state(s: &str) -> Result<[f64; 3], String> {
    let v = parse_list(s, 3, "ρ,u,p (density, velocity, pressure)")?;
    Ok([v[0], v[1], v[2]])
}

/// `A,B` → (A, B).
pub fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let v = parse_list(s, 2, "A,B (two numbers, A < B)")?;
    if v[0] >= v[1] {
        return Err(format!("'{s}': needs A < B"));
    }
    Ok((v[0], v[1]))
}

fn parse_list(s: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "'{s}': expected {what}, {n} numbers separated by commas"
        ));
    }
    parts
        .iter()
        .map(|p| match p.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "'{s}': '{p}' is not a finite number (expected {what})"
            )),
        })
        .collect()
}

/// The scheme choices of `--scheme`.
pub const SCHEMES: &[(&str, &str)] = &[
    ("default", "the default gas scheme (fluid::gas_scheme::GasParams::default)"),
    ("improved", "the `improved` scene's [sph] section: variable h η = 1.2, Morris–Monaghan α ∈ [0.1, 1] decay 0.1, conductivity 0.5, RK4, Courant 0.3"),
    ("paper", "the paper's: fixed h = 1.2 dx (the smaller spacing), continuity density, RK4, no viscosity"),
];

/// The scheme named `name` with `params` (the default scheme's parameters; ignored by the
/// others).
pub fn scheme(name: &str, params: &GasParams) -> Result<Scheme, String> {
    match name {
        "default" => Ok(params.scheme()),
        "improved" => {
            let mut s = SchemeChoice::Improved.scheme(1.2, Integrator::Rk4);
            s.viscosity.conductivity = 0.5;
            s.threads = 1;
            Ok(s)
        }
        "paper" => {
            let mut s = SchemeChoice::Paper.scheme(1.2, Integrator::Rk4);
            s.threads = 1;
            Ok(s)
        }
        o => Err(format!(
            "--scheme {o}: choose one of {}",
            SCHEMES.iter().map(|s| s.0).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// One line describing a scheme.
pub fn describe(s: &Scheme) -> String {
    let h = match s.smoothing {
        SmoothingLength::Variable { eta } => format!("variable h, η = {eta}"),
        SmoothingLength::Fixed { h } => format!("fixed h = {h:.4e}"),
    };
    let v = &s.viscosity;
    let visc = if v.alpha == 0.0 {
        "no viscosity".to_string()
    } else {
        match v.switch {
            ViscositySwitch::MorrisMonaghan { alpha_min, decay } => format!(
                "Morris–Monaghan viscosity α ∈ [{alpha_min}, {}], decay {decay}, β = {}",
                v.alpha, v.beta
            ),
            ViscositySwitch::Balsara => format!("Balsara viscosity α = {}", v.alpha),
            ViscositySwitch::None => format!("viscosity α = {}, β = {}", v.alpha, v.beta),
        }
    };
    format!(
        "{h}, {:?} density, {visc}, conductivity {}, {:?}, Courant {}",
        s.density, v.conductivity, s.integrator, s.courant
    )
}

/// What `coupler riemann` was asked.
#[derive(Debug, Clone)]
pub struct RiemannOptions {
    pub request: Request,
    pub scheme: Scheme,
    pub scheme_name: String,
    pub out_dir: PathBuf,
}

/// The smoothing length factor a scheme's tube layout is checked with.
pub fn layout_eta(s: &Scheme) -> f64 {
    match s.smoothing {
        SmoothingLength::Variable { eta } => eta,
        SmoothingLength::Fixed { .. } => 1.2,
    }
}

/// A finished `coupler riemann`: the resolved problem, the run (or why it failed) and the
/// sentences about the walls.
pub struct Report {
    pub problem: Problem,
    pub outcome: Result<Outcome, String>,
    pub notes: Vec<String>,
}

/// Resolves, runs and writes DIR/riemann.csv, riemann.png, exact.csv and riemann.json (also for
/// a failed run: then riemann.json says why). Err: the request itself is bad (nothing run).
pub fn run(opts: &RiemannOptions) -> Result<Report, String> {
    let eta = layout_eta(&opts.scheme);
    let problem = Problem::resolve(&opts.request, eta)?;
    let notes = problem.wall_notes(eta);
    let outcome = shock_tube::run(&problem, &opts.scheme);
    let report = Report {
        problem,
        outcome,
        notes,
    };
    write(&report, opts)
        .map_err(|e| format!("cannot write into {}: {e}", opts.out_dir.display()))?;
    Ok(report)
}

/// Six significant digits, fixed-point where that reads well.
fn sig(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        let digits = (5 - x.abs().log10().floor().max(-3.0) as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.5e}")
    }
}

fn fmt_state(s: &fluid::exact::riemann::Primitive) -> String {
    format!("{}, {}, {}", s.rho, s.u, s.p)
}

/// The lines `coupler riemann` prints.
pub fn summary_lines(r: &Report, opts: &RiemannOptions) -> Vec<String> {
    let p = &r.problem;
    let ex = p.exact();
    let ((dxl, nl), (dxr, nr)) = shock_tube::spacings(&p.left, &p.right, p.domain, p.particles);
    let mut out = vec![
        format!(
            "riemann {}: ρ,u,p = {} | {}, γ = {}, t = {}",
            p.name,
            fmt_state(&p.left),
            fmt_state(&p.right),
            p.gamma,
            p.t
        ),
        format!(
            "tube         [{}, {}], {nl} + {nr} equal-mass particles (dx {dxl:.4e} | {dxr:.4e}), window [{}, {}]",
            p.domain.0, p.domain.1, p.window.0, p.window.1
        ),
        format!("scheme       {}: {}", opts.scheme_name, describe(&opts.scheme)),
        format!(
            "exact        p* = {}, u* = {}",
            sig(ex.p_star),
            sig(ex.u_star)
        ),
    ];
    for n in &r.notes {
        out.push(format!("warning      {n}"));
    }
    match &r.outcome {
        Ok(o) => {
            out.push(format!(
                "run          {} steps (up to {} sub-steps each) in {:.3} s",
                o.steps, o.substeps_max, o.wall_seconds
            ));
            out.push(format!(
                "L1 errors    ρ {:.4e}   u {:.4e}   p {:.4e}   e {:.4e}   ({} particles in the window, volume-weighted)",
                o.errors.rho, o.errors.u, o.errors.p, o.errors.e, o.in_window
            ));
        }
        Err(m) => out.push(format!("failed       {m}")),
    }
    out.push(format!("output       {}", opts.out_dir.display()));
    out
}

fn write(r: &Report, opts: &RiemannOptions) -> std::io::Result<()> {
    let dir = &opts.out_dir;
    std::fs::create_dir_all(dir)?;
    let p = &r.problem;
    let ex = p.exact();
    let g1 = p.gamma - 1.0;
    // The exact solution, finely sampled over the domain.
    let samples = 4000;
    let exact: Vec<[f64; 5]> = (0..=samples)
        .map(|k| {
            let x = p.domain.0 + (p.domain.1 - p.domain.0) * k as f64 / samples as f64;
            let s = ex.sample(x / p.t);
            [x, s.rho, s.u, s.p, s.p / (g1 * s.rho)]
        })
        .collect();
    let mut w = CsvWriter::create(&dir.join("exact.csv"), &["x", "rho", "u", "p", "e"])?;
    for row in &exact {
        w.row(&row.map(Cell::Num))?;
    }
    if let Ok(o) = &r.outcome {
        let mut w = CsvWriter::create(
            &dir.join("riemann.csv"),
            &["x", "rho", "u", "p", "e", "m", "h"],
        )?;
        for k in 0..o.x.len() {
            w.row(&[o.x[k], o.rho[k], o.u[k], o.p[k], o.e[k], o.m[k], o.h[k]].map(Cell::Num))?;
        }
        let panels: Vec<Plot> = [
            ("density", "ρ", 1, &o.rho),
            ("velocity", "u", 2, &o.u),
            ("pressure", "p", 3, &o.p),
            ("specific internal energy", "e", 4, &o.e),
        ]
        .into_iter()
        .map(|(title, sym, k, sph)| Plot {
            title: format!("{title} {sym} at t = {}", p.t),
            x_label: "x".into(),
            y_label: sym.into(),
            log_x: false,
            log_y: false,
            series: vec![
                Series::line("exact", exact.iter().map(|e| (e[0], e[k])).collect()),
                Series::markers(
                    format!("SPH ({})", opts.scheme_name),
                    o.x.iter().zip(sph.iter()).map(|(&x, &v)| (x, v)).collect(),
                ),
            ],
            hlines: vec![],
        })
        .collect();
        write_png_grid(&panels, 2, &dir.join("riemann.png"), 800, 520)?;
    }
    let text = serde_json::to_string_pretty(&json(r, opts)).map_err(std::io::Error::other)?;
    crate::output::write_atomic(&dir.join("riemann.json"), |f| {
        f.write_all((text + "\n").as_bytes())
    })
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

fn json(r: &Report, opts: &RiemannOptions) -> serde_json::Value {
    let p = &r.problem;
    let ex = p.exact();
    let ((dxl, nl), (dxr, nr)) = shock_tube::spacings(&p.left, &p.right, p.domain, p.particles);
    let st = |s: &fluid::exact::riemann::Primitive| serde_json::json!({"rho": s.rho, "u": s.u, "p": s.p});
    let mut v = serde_json::json!({
        "problem": {
            "name": p.name,
            "left": st(&p.left),
            "right": st(&p.right),
            "gamma": p.gamma,
            "t": p.t,
            "domain": [p.domain.0, p.domain.1],
            "window": [p.window.0, p.window.1],
            "particles": p.particles,
            "particles_left": nl,
            "particles_right": nr,
            "dx_left": dxl,
            "dx_right": dxr,
        },
        "scheme": { "name": opts.scheme_name, "description": describe(&opts.scheme) },
        "exact": { "p_star": ex.p_star, "u_star": ex.u_star },
        "metric": "L1 error over the window, volume-weighted: Σ V_i |q_i − q_exact(x_i)| / Σ V_i, V_i = m_i/ρ_i",
        "warnings": r.notes,
    });
    match &r.outcome {
        Ok(o) => {
            v["status"] = "ok".into();
            v["errors"] = serde_json::json!({
                "rho": finite(o.errors.rho),
                "u": finite(o.errors.u),
                "p": finite(o.errors.p),
                "e": finite(o.errors.e),
            });
            v["particles_in_window"] = o.in_window.into();
            v["steps"] = o.steps.into();
            v["substeps_max"] = o.substeps_max.into();
            v["wall_seconds"] = o.wall_seconds.into();
        }
        Err(m) => {
            v["status"] = "failed".into();
            v["message"] = m.clone().into();
        }
    }
    v
}

/// Reads DIR/riemann.json back (tests and scripts).
pub fn read_report(dir: &Path) -> std::io::Result<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("riemann.json"))?;
    serde_json::from_str(&text).map_err(std::io::Error::other)
}
