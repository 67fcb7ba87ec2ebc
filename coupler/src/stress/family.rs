//! `coupler stress family`: scenes drawn from the scene family users write (docs/stress.md,
//! "The scene family"), each run with the default numerics in its own child process and judged
//! by the same criteria.
//!
//! A family scene sets physical inputs only (gas, tank, tube, film): every numerical key is
//! derived from them by the run plan ([`crate::numerics`]), as for a user's scene file. The
//! samples are a Latin hypercube over [`FAMILY`]: each input's range is cut into N strata of
//! equal probability (uniform, or uniform in the logarithm for the inputs spanning decades),
//! every stratum is hit by exactly one scene, and the strata are paired across inputs by
//! independent random permutations.
//!
//! Reproducible bit for bit: the generator is ChaCha8 (`rand::rngs::ChaCha8Rng`, seeded by
//! `SeedableRng::seed_from_u64`), a named algorithm whose stream is the same on every platform,
//! and every sampled value is rounded to [`SIGNIFICANT_DIGITS`] significant digits by Rust's
//! exact decimal formatting, so that a last-bit difference of a platform's `powf` cannot reach
//! the scene. The same seed and N give the same scene files; N + 1 gives other strata, hence
//! other scenes.

use crate::bench::config::{Config, Outcome};
use crate::run::interrupted;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// How an input's range is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Uniform in the value.
    Linear,
    /// Uniform in the logarithm (ranges over a decade or more).
    Log,
    /// Integers lo..=hi, each equally likely.
    Integer,
}

/// One input of the family: a scene key and its range.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Dimension {
    /// The scene key (`section.key`) the value is written to.
    pub key: &'static str,
    /// Column head of the table.
    pub symbol: &'static str,
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
    /// The sampled value is in units of this (earlier) key's value: the tube's length is
    /// sampled in radii and written as a length.
    pub per: Option<&'static str>,
    /// Unit of the table column, and the factor from the SI value to it.
    pub unit: &'static str,
    #[serde(skip)]
    pub show: f64,
}

const fn dim(
    key: &'static str,
    symbol: &'static str,
    lo: f64,
    hi: f64,
    scale: Scale,
    unit: &'static str,
    show: f64,
) -> Dimension {
    Dimension {
        key,
        symbol,
        lo,
        hi,
        scale,
        per: None,
        unit,
        show,
    }
}

/// The scene family, in the order the hypercube's columns are drawn (changing it changes every
/// scene of every seed). The tube is evacuated, its far end closed, as in the default scene.
pub const FAMILY: &[Dimension] = &[
    dim("gas.kappa", "κ", 1.1, 1.67, Scale::Linear, "", 1.0),
    dim(
        "gas.gas_constant",
        "R",
        150.0,
        2100.0,
        Scale::Log,
        "J/(kg K)",
        1.0,
    ),
    dim(
        "gas.temperature",
        "T",
        200.0,
        400.0,
        Scale::Linear,
        "K",
        1.0,
    ),
    dim("gas.pressure", "p0", 0.5e5, 10e5, Scale::Log, "bar", 1e-5),
    dim("tank.volume", "V", 5e-6, 100e-6, Scale::Log, "ml", 1e6),
    dim(
        "tank.particles_per_edge",
        "n",
        5.0,
        12.0,
        Scale::Integer,
        "",
        1.0,
    ),
    dim("tube.radius", "r", 3e-3, 20e-3, Scale::Linear, "mm", 1e3),
    Dimension {
        per: Some("tube.radius"),
        ..dim("tube.length", "L/r", 2.0, 20.0, Scale::Linear, "radii", 1.0)
    },
    dim("film.thickness", "t", 10e-6, 150e-6, Scale::Log, "µm", 1e6),
    dim("film.young", "E", 1e9, 10e9, Scale::Log, "GPa", 1e-9),
    dim("film.poisson", "ν", 0.3, 0.4, Scale::Linear, "", 1.0),
    dim(
        "film.density",
        "ρf",
        1000.0,
        2000.0,
        Scale::Linear,
        "kg/m³",
        1.0,
    ),
];

/// Significant digits of every sampled value (and of a length given in radii).
pub const SIGNIFICANT_DIGITS: usize = 4;

/// Pass criteria: largest |energy drift| (the audited one of summary.json).
pub const MAX_ENERGY_DRIFT: f64 = 0.01;
/// Largest relative gas mass error |m_in_domain − m_initial| / m_initial.
pub const MAX_MASS_ERROR: f64 = 1e-12;
/// The final thermodynamic mean pressure (κ−1)U_int/V_gas must lie within
/// [PRESSURE_LOW × p_adiabatic, PRESSURE_HIGH × p_isothermal], both estimates for the gas's
/// final volume V_gas (tank + the tube's enclosed volume then).
pub const PRESSURE_LOW: f64 = 0.8;
pub const PRESSURE_HIGH: f64 = 1.02;

/// `--quick`: scenes and the cap on their steps.
pub const QUICK_SAMPLES: usize = 4;
pub const QUICK_STEPS: u64 = 2000;

/// The default wall-clock budget of a scene: a fixed allowance plus this much per particle
/// (fluid and wall) and step, about ten times what a scene costs on the reference machine.
pub const BUDGET_BASE_S: f64 = 120.0;
pub const BUDGET_PER_PARTICLE_STEP_S: f64 = 50e-6;

/// The unit hypercube: `n` points in `dims` dimensions, one in each of the n strata of every
/// dimension, from ChaCha8 seeded with `seed`.
pub fn latin_hypercube(n: usize, dims: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = vec![Vec::with_capacity(dims); n];
    for _ in 0..dims {
        // Fisher–Yates over the strata, then a uniform point inside each.
        let mut strata: Vec<u64> = (0..n as u64).collect();
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i as u64) as usize;
            strata.swap(i, j);
        }
        for (point, s) in u.iter_mut().zip(&strata) {
            let x: f64 = rng.random();
            point.push(((*s as f64 + x) / n as f64).min(1.0));
        }
    }
    u
}

/// `x` rounded to [`SIGNIFICANT_DIGITS`] significant digits (exact decimal rounding).
pub fn round_significant(x: f64) -> f64 {
    format!("{x:.prec$e}", prec = SIGNIFICANT_DIGITS - 1)
        .parse()
        .unwrap_or(x)
}

impl Dimension {
    /// The value at `u` ∈ [0, 1] of the range (rounded; an integer for [`Scale::Integer`]).
    pub fn value(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Linear => round_significant(self.lo + u * (self.hi - self.lo)),
            Scale::Log => round_significant(self.lo * (self.hi / self.lo).powf(u)),
            Scale::Integer => (self.lo + (u * (self.hi - self.lo + 1.0)).floor()).min(self.hi),
        }
    }

    /// Where `v` lies in the range, in [0, 1] (the inverse of [`Dimension::value`] up to its
    /// rounding; an integer maps to the middle of its stratum).
    pub fn unit(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => (v - self.lo) / (self.hi - self.lo),
            Scale::Log => (v / self.lo).ln() / (self.hi / self.lo).ln(),
            Scale::Integer => (v - self.lo + 0.5) / (self.hi - self.lo + 1.0),
        }
    }
}

/// `x` as a TOML float, in its shortest exact form: plain from 10⁻³ to 10⁵, else with an
/// exponent.
pub fn toml_float(x: f64) -> String {
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{x}");
        if s.contains('.') {
            s
        } else {
            s + ".0"
        }
    } else {
        format!("{x:e}")
    }
}

/// One scene of the family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyScene {
    pub index: usize,
    /// The scene's name (and its run folder's).
    pub name: String,
    /// The sampled inputs by [`Dimension::key`], SI units; the length sampled in radii also as
    /// `tube.length_radii`.
    pub inputs: BTreeMap<String, f64>,
    /// The scene as `section.key=value` lines (TOML values): the scene file holds these and
    /// nothing else.
    pub overrides: Vec<String>,
}

impl FamilyScene {
    pub fn input(&self, key: &str) -> f64 {
        self.inputs.get(key).copied().unwrap_or(f64::NAN)
    }
}

/// The `n` scenes of `seed`.
pub fn draw(n: usize, seed: u64) -> Vec<FamilyScene> {
    let width = n.saturating_sub(1).to_string().len().max(2);
    latin_hypercube(n, FAMILY.len(), seed)
        .into_iter()
        .enumerate()
        .map(|(index, u)| {
            let name = format!("family-{index:0width$}");
            let mut inputs = BTreeMap::new();
            let mut overrides = vec![format!("name=\"{name}\"")];
            for (d, &ud) in FAMILY.iter().zip(&u) {
                let v = d.value(ud);
                let written = match d.per {
                    Some(base) => {
                        inputs.insert(format!("{}_radii", d.key), v);
                        round_significant(v * inputs[base])
                    }
                    None => v,
                };
                inputs.insert(d.key.to_string(), written);
                overrides.push(match d.scale {
                    Scale::Integer => format!("{}={}", d.key, written as u64),
                    _ => format!("{}={}", d.key, toml_float(written)),
                });
            }
            FamilyScene {
                index,
                name,
                inputs,
                overrides,
            }
        })
        .collect()
}

/// What `coupler stress family` was asked.
#[derive(Debug, Clone)]
pub struct FamilyOptions {
    pub samples: usize,
    pub seed: u64,
    /// Cap on each scene's steps (None: the scene's own, 10 ms simulated).
    pub steps: Option<u64>,
    pub quick: bool,
    pub out_dir: PathBuf,
    pub exe: PathBuf,
    /// Wall-clock budget of one scene (None: from its size, [`default_budget`]).
    pub budget: Option<Duration>,
    /// Scenes run at once.
    pub jobs: usize,
}

impl FamilyOptions {
    /// The command line that reproduces the sweep.
    pub fn command(&self) -> String {
        let mut c = if self.quick {
            format!("coupler stress family --quick --seed {}", self.seed)
        } else {
            format!(
                "coupler stress family --samples {} --seed {}",
                self.samples, self.seed
            )
        };
        if let (Some(k), false) = (self.steps, self.quick) {
            let _ = write!(c, " --steps {k}");
        }
        c
    }
}

/// The wall-clock budget of a scene of `particles` (fluid and wall) run for `steps` steps.
pub fn default_budget(particles: u64, steps: u64) -> Duration {
    Duration::from_secs_f64(
        BUDGET_BASE_S + BUDGET_PER_PARTICLE_STEP_S * particles as f64 * steps as f64,
    )
}

/// One scene's run and verdict (an entry of stress-family.json's "scenes").
#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    #[serde(flatten)]
    pub scene: FamilyScene,
    /// The scene file written for it (relative to the output folder), and the command that
    /// runs it again as the sweep did.
    pub scene_file: String,
    pub reproduce: String,
    /// "ok", "unstable", "failed" (as summary.json), "refused" (the scene did not validate),
    /// "timeout" (out of its wall-clock budget).
    pub status: String,
    pub message: String,
    pub passed: bool,
    /// Every criterion the scene misses (empty: passed).
    pub reasons: Vec<String>,
    /// The derived coupling step [s] and the steps the scene was run for (its own, or the
    /// cap), and the steps it completed.
    pub dt: Option<f64>,
    pub steps_planned: Option<u64>,
    pub steps_done: Option<u64>,
    pub t_end: Option<f64>,
    pub leaked_particles: Option<f64>,
    pub energy_drift: Option<f64>,
    pub mass_error: Option<f64>,
    pub mean_pressure_final: Option<f64>,
    pub p_adiabatic: Option<f64>,
    pub p_isothermal: Option<f64>,
    /// The child's wall time [s] (start-up, setup and the step loop), its budget, and the CPU
    /// time of the child and its threads [s] (on a shared machine the cost less the waiting).
    pub wall_s: f64,
    pub budget_s: f64,
    pub cpu_s: f64,
    /// The step loop's wall time per simulated millisecond [s], and over the fluid's own
    /// compute time in it (the cost of the coupling, contact and structure on top of the gas).
    pub seconds_per_simulated_ms: Option<f64>,
    pub loop_over_fluid: Option<f64>,
    /// The worker's figures (timing split, particle counts, stable steps, collisions, …).
    pub details: BTreeMap<String, f64>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The criteria a run misses, in the order of the table's reason column.
pub fn judge(status: &str, message: &str, o: &Outcome, nan_in_output: bool) -> Vec<String> {
    let mut r = Vec::new();
    if status != "ok" {
        r.push(format!("{status}: {message}"));
    }
    if nan_in_output {
        r.push("NaN or inf in summary.json or history.csv".into());
    }
    let leaked = o.get("leaked_particles");
    if !(leaked == 0.0) {
        r.push(if leaked.is_finite() {
            format!("{leaked} particles leaked out of the gas domain")
        } else {
            "no leak count reported".into()
        });
    }
    let drift = o.get("energy_drift");
    if !(drift.is_finite() && drift.abs() <= MAX_ENERGY_DRIFT) {
        r.push(format!(
            "energy drift {:+.3} % beyond ±{} %",
            100.0 * drift,
            100.0 * MAX_ENERGY_DRIFT
        ));
    }
    let mass = o.get("mass_error");
    if !(mass.is_finite() && mass <= MAX_MASS_ERROR) {
        r.push(format!("mass error {mass:.3e} beyond {MAX_MASS_ERROR:e}"));
    }
    let (p, pa, pi) = (
        o.get("mean_pressure_final"),
        o.get("p_adiabatic"),
        o.get("p_isothermal"),
    );
    if !(p >= PRESSURE_LOW * pa && p <= PRESSURE_HIGH * pi) {
        r.push(format!(
            "mean pressure {:.4e} Pa outside [{PRESSURE_LOW} p_adiabatic, {PRESSURE_HIGH} p_isothermal] = [{:.4e}, {:.4e}] Pa",
            p,
            PRESSURE_LOW * pa,
            PRESSURE_HIGH * pi
        ));
    }
    r
}

/// Parses, writes and runs one scene in a child process; never panics on a bad scene.
pub fn run_scene(o: &FamilyOptions, s: &FamilyScene) -> SceneResult {
    let scene_file = format!("scenes/{}.toml", s.name);
    let mut res = SceneResult {
        scene: s.clone(),
        scene_file: scene_file.clone(),
        reproduce: String::new(),
        status: String::new(),
        message: String::new(),
        passed: false,
        reasons: Vec::new(),
        dt: None,
        steps_planned: None,
        steps_done: None,
        t_end: None,
        leaked_particles: None,
        energy_drift: None,
        mass_error: None,
        mean_pressure_final: None,
        p_adiabatic: None,
        p_isothermal: None,
        wall_s: 0.0,
        budget_s: 0.0,
        cpu_s: 0.0,
        seconds_per_simulated_ms: None,
        loop_over_fluid: None,
        details: BTreeMap::new(),
    };
    let refuse = |mut res: SceneResult, why: String| {
        res.status = "refused".into();
        res.reasons = vec![format!("refused: {why}")];
        res.message = why;
        res
    };
    // The scene as a user's file would hold it, written before it is validated: a refusal is
    // the validation's own message, naming the file's line.
    let text = match crate::bench::worker::scene_source("", &s.overrides) {
        Ok(t) => format!(
            "# Scene {} of `{}`: physical inputs only, every numerical key derived by the run plan.\n{t}",
            s.index,
            o.command()
        ),
        Err(e) => return refuse(res, e),
    };
    let path = o.out_dir.join(&scene_file);
    if let Err(e) = std::fs::write(&path, &text) {
        return refuse(res, format!("cannot write {}: {e}", path.display()));
    }
    let scene = match crate::scene::Scene::parse(&text, &path.display().to_string()) {
        Ok(v) => v,
        Err(e) => return refuse(res, e.to_string()),
    };
    let built = match crate::build::build(&scene) {
        Ok(b) => b,
        Err(e) => return refuse(res, e),
    };
    let steps = o.steps.map_or(scene.run.steps, |k| k.min(scene.run.steps));
    res.dt = Some(scene.run.dt);
    res.steps_planned = Some(steps);
    res.reproduce = format!(
        "coupler run {} --in-process --no-visual{}",
        path.display(),
        if steps < scene.run.steps {
            format!(" --steps {steps}")
        } else {
            String::new()
        }
    );
    let particles = built.fluid.particles.len() as u64 + built.fluid.walls.len() as u64;
    let budget = o.budget.unwrap_or_else(|| default_budget(particles, steps));
    res.budget_s = budget.as_secs_f64();
    let dir = o.out_dir.join("runs").join(&s.name);
    let mut cfg = Config::scene("stress-family", &s.name, "", &[]);
    cfg.overrides = s.overrides.clone();
    cfg.steps = steps;
    cfg.out_dir = dir.display().to_string();
    let (out, wall_s, cpu_s) = super::run_worker(&o.exe, &cfg, budget);
    res.wall_s = wall_s;
    res.cpu_s = cpu_s;
    let nan = super::nan_in_outputs(&dir);
    res.reasons = judge(&out.status, &out.message, &out, nan);
    res.passed = res.reasons.is_empty();
    res.status = out.status.clone();
    res.message = out.message.clone();
    res.steps_done = finite(out.get("steps")).map(|v| v as u64);
    res.t_end = finite(out.get("t_end"));
    res.leaked_particles = finite(out.get("leaked_particles"));
    res.energy_drift = finite(out.get("energy_drift"));
    res.mass_error = finite(out.get("mass_error"));
    res.mean_pressure_final = finite(out.get("mean_pressure_final"));
    res.p_adiabatic = finite(out.get("p_adiabatic"));
    res.p_isothermal = finite(out.get("p_isothermal"));
    let (loop_s, fluid_s) = (out.get("loop_seconds"), out.get("fluid_seconds"));
    res.seconds_per_simulated_ms = res
        .t_end
        .filter(|t| *t > 0.0)
        .and_then(|t| finite(loop_s / (t * 1e3)));
    res.loop_over_fluid = finite(loop_s / fluid_s).filter(|_| fluid_s > 0.0);
    res.details = out.extra;
    res
}

/// Runs the sweep: writes DIR/stress-family.json after every scene (a stopped sweep keeps what
/// it has), DIR/stress-family.md at the end, and prints the tables. Err: the harness itself
/// failed (the output folder), never a scene.
pub fn run_family(o: &FamilyOptions) -> Result<Vec<SceneResult>, String> {
    let scenes = draw(o.samples, o.seed);
    let scene_dir = o.out_dir.join("scenes");
    std::fs::create_dir_all(&scene_dir)
        .map_err(|e| format!("cannot create {}: {e}", scene_dir.display()))?;
    let json = o.out_dir.join("stress-family.json");
    println!(
        "{}: {} scenes, {}; {} at a time",
        o.command(),
        scenes.len(),
        match o.steps {
            Some(k) => format!("at most {k} steps each"),
            None => "10 ms simulated each (the scene's own steps)".into(),
        },
        o.jobs.max(1)
    );
    let done: Mutex<Vec<Option<SceneResult>>> = Mutex::new(vec![None; scenes.len()]);
    let next = AtomicUsize::new(0);
    let write_err: Mutex<Option<String>> = Mutex::new(None);
    std::thread::scope(|sc| {
        for _ in 0..o.jobs.clamp(1, scenes.len().max(1)) {
            sc.spawn(|| loop {
                if interrupted() {
                    break;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(s) = scenes.get(i) else { break };
                let r = run_scene(o, s);
                if r.status == "interrupted" {
                    // Cut short from outside: it measured nothing.
                    break;
                }
                let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
                println!("  {}", progress_line(&r));
                d[i] = Some(r);
                let so_far: Vec<&SceneResult> = d.iter().flatten().collect();
                if let Err(e) = write_json(o, scenes.len(), &so_far, &json) {
                    *write_err.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                }
            });
        }
    });
    if let Some(e) = write_err.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let results: Vec<SceneResult> = done
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect();
    let refs: Vec<&SceneResult> = results.iter().collect();
    write_json(o, scenes.len(), &refs, &json)?;
    let md = o.out_dir.join("stress-family.md");
    crate::output::write_atomic(&md, |w| {
        std::io::Write::write_all(w, markdown(o, scenes.len(), &refs).as_bytes())
    })
    .map_err(|e| format!("{}: {e}", md.display()))?;
    if results.len() < scenes.len() {
        println!(
            "interrupted: {} of {} scenes run",
            results.len(),
            scenes.len()
        );
    }
    Ok(results)
}

fn progress_line(r: &SceneResult) -> String {
    format!(
        "{} {:<11} {:<5} {:>7.1} s  {}",
        r.scene.name,
        r.status,
        if r.passed { "pass" } else { "FAIL" },
        r.wall_s,
        r.reasons.first().map(String::as_str).unwrap_or("")
    )
}

/// The pass criteria as one line.
pub fn criteria_line() -> String {
    format!(
        "pass = status ok, 0 leaked, |energy drift| ≤ {} %, mass error ≤ {MAX_MASS_ERROR:e}, final (κ−1)U_int/V_gas within [{PRESSURE_LOW} p_adiabatic, {PRESSURE_HIGH} p_isothermal] for the final V_gas",
        100.0 * MAX_ENERGY_DRIFT
    )
}

fn write_json(
    o: &FamilyOptions,
    total: usize,
    results: &[&SceneResult],
    path: &Path,
) -> Result<(), String> {
    let passed = results.iter().filter(|r| r.passed).count();
    let v = serde_json::json!({
        "command": o.command(),
        "seed": o.seed,
        "samples": total,
        "steps_cap": o.steps,
        "quick": o.quick,
        "sampler": format!("Latin hypercube over the family, ChaCha8 seeded by seed_from_u64({}), values rounded to {SIGNIFICANT_DIGITS} significant digits", o.seed),
        "family": FAMILY,
        "criteria": {
            "status": "ok",
            "leaked_particles": 0,
            "max_abs_energy_drift": MAX_ENERGY_DRIFT,
            "max_mass_error": MAX_MASS_ERROR,
            "pressure_low_times_adiabatic": PRESSURE_LOW,
            "pressure_high_times_isothermal": PRESSURE_HIGH,
        },
        "run": results.len(),
        "passed": passed,
        "scenes": results,
    });
    let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
    crate::output::write_atomic(path, |w| {
        std::io::Write::write_all(w, (text + "\n").as_bytes())
    })
    .map_err(|e| format!("{}: {e}", path.display()))
}

/// A table rendered as aligned text or as Markdown.
struct Table {
    head: Vec<String>,
    /// Right-aligned columns (numbers).
    right: Vec<bool>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn new(head: &[(&str, bool)]) -> Table {
        Table {
            head: head.iter().map(|h| h.0.to_string()).collect(),
            right: head.iter().map(|h| h.1).collect(),
            rows: Vec::new(),
        }
    }

    fn plain(&self) -> String {
        let n = self.head.len();
        let mut w = vec![0; n];
        for row in std::iter::once(&self.head).chain(&self.rows) {
            for (k, c) in row.iter().enumerate().take(n) {
                w[k] = w[k].max(c.chars().count());
            }
        }
        let mut s = String::new();
        for row in std::iter::once(&self.head).chain(&self.rows) {
            let mut line = String::new();
            for (k, c) in row.iter().enumerate().take(n) {
                let pad = " ".repeat(w[k] - c.chars().count());
                // The last column is free text: no trailing padding.
                if self.right[k] {
                    let _ = write!(line, "{pad}{c}  ");
                } else if k + 1 == n {
                    line.push_str(c);
                } else {
                    let _ = write!(line, "{c}{pad}  ");
                }
            }
            s.push_str(line.trim_end());
            s.push('\n');
        }
        s
    }

    fn markdown(&self) -> String {
        let mut s = format!("| {} |\n|", self.head.join(" | "));
        for r in &self.right {
            s.push_str(if *r { "---:|" } else { "---|" });
        }
        s.push('\n');
        for row in &self.rows {
            let cells: Vec<String> = row.iter().map(|c| c.replace('|', "\\|")).collect();
            let _ = writeln!(s, "| {} |", cells.join(" | "));
        }
        s
    }
}

/// `x` with about four significant digits in plain notation.
fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-3..=5).contains(&mag) {
        return format!("{x:.3e}");
    }
    format!("{x:.prec$}", prec = (3 - mag).max(0) as usize)
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "-".into())
}

fn inputs_table(results: &[&SceneResult]) -> Table {
    let mut head: Vec<(String, bool)> = vec![("#".into(), true)];
    for d in FAMILY {
        head.push((
            if d.unit.is_empty() || d.per.is_some() {
                d.symbol.to_string()
            } else {
                format!("{} {}", d.symbol, d.unit)
            },
            true,
        ));
    }
    head.push(("dt µs".into(), true));
    head.push(("steps".into(), true));
    let h: Vec<(&str, bool)> = head.iter().map(|(s, r)| (s.as_str(), *r)).collect();
    let mut t = Table::new(&h);
    for r in results {
        let mut row = vec![r.scene.index.to_string()];
        for d in FAMILY {
            let v = match d.per {
                Some(_) => r.scene.input(&format!("{}_radii", d.key)),
                None => r.scene.input(d.key) * d.show,
            };
            row.push(match d.scale {
                Scale::Integer => format!("{}", v as u64),
                _ => sig(v),
            });
        }
        row.push(opt(r.dt, |v| sig(v * 1e6)));
        row.push(opt(r.steps_planned.map(|v| v as f64), |v| {
            format!("{}", v as u64)
        }));
        t.rows.push(row);
    }
    t
}

fn results_table(results: &[&SceneResult]) -> Table {
    let mut t = Table::new(&[
        ("#", true),
        ("status", false),
        ("steps done", true),
        ("leaked", true),
        ("drift %", true),
        ("mass err", true),
        ("p̄/p_ad", true),
        ("p̄/p_iso", true),
        ("wall s", true),
        ("cpu s", true),
        ("s/ms", true),
        ("loop/fluid", true),
        ("pass", false),
        ("reason", false),
    ]);
    for r in results {
        let ratio = |p: Option<f64>| match (r.mean_pressure_final, p) {
            (Some(a), Some(b)) if b > 0.0 => format!("{:.3}", a / b),
            _ => "-".into(),
        };
        let reason = match r.reasons.len() {
            0 => String::new(),
            1 => r.reasons[0].clone(),
            n => format!("{} (+{} more)", r.reasons[0], n - 1),
        };
        t.rows.push(vec![
            r.scene.index.to_string(),
            r.status.clone(),
            opt(r.steps_done.map(|v| v as f64), |v| format!("{}", v as u64)),
            opt(r.leaked_particles, |v| format!("{v}")),
            opt(r.energy_drift, |v| format!("{:+.3}", 100.0 * v)),
            opt(r.mass_error, |v| {
                if v == 0.0 {
                    "0".into()
                } else {
                    format!("{v:.1e}")
                }
            }),
            ratio(r.p_adiabatic),
            ratio(r.p_isothermal),
            format!("{:.1}", r.wall_s),
            format!("{:.1}", r.cpu_s),
            opt(r.seconds_per_simulated_ms, sig),
            opt(r.loop_over_fluid, |v| format!("{v:.2}")),
            if r.passed { "pass" } else { "FAIL" }.into(),
            reason,
        ]);
    }
    t
}

/// The closing line: passed X of N.
pub fn summary_line(total: usize, results: &[&SceneResult]) -> String {
    let passed = results.iter().filter(|r| r.passed).count();
    let mut s = format!("passed {passed} of {total}");
    if results.len() < total {
        let _ = write!(s, " ({} run)", results.len());
    }
    let refused = results.iter().filter(|r| r.status == "refused").count();
    if refused > 0 {
        let _ = write!(s, "; {refused} refused by validation");
    }
    s
}

const COLUMNS_NOTE: &str = "steps done: coupling steps completed (of the steps column above); drift: the audited energy drift; mass err: |gas mass in the domain − initial| / initial; p̄: the final (κ−1)U_int/V_gas against the estimates for the final V_gas; wall s, cpu s: the scene's child process (its wall and CPU time); s/ms: the step loop's wall time per simulated millisecond; loop/fluid: the step loop's time over the fluid's own compute time in it (structure, contact and exchange on top of the gas)";

/// The plain tables and the summary line (what the command prints).
pub fn plain(total: usize, results: &[&SceneResult]) -> String {
    format!(
        "\nScenes (inputs; dt and steps derived by the run plan):\n{}\nResults ({}):\n{}{COLUMNS_NOTE}.\n\n{}\n",
        inputs_table(results).plain(),
        criteria_line(),
        results_table(results).plain(),
        summary_line(total, results)
    )
}

/// The same as Markdown (DIR/stress-family.md; `--markdown` prints it).
pub fn markdown(o: &FamilyOptions, total: usize, results: &[&SceneResult]) -> String {
    format!(
        "# `{}`\n\nGenerated by the command (DIR/stress-family.md; the data in DIR/stress-family.json). \
         Every scene sets the physical inputs below and nothing else; its numerical keys are \
         derived by the run plan.\n\n## Scenes\n\n{}\n## Results\n\n{}.\n\n{}\n{COLUMNS_NOTE}.\n\n**{}**\n",
        o.command(),
        inputs_table(results).markdown(),
        criteria_line(),
        results_table(results).markdown(),
        summary_line(total, results)
    )
}

/// `coupler stress family --help`'s closing text.
pub fn help() -> String {
    let mut s = String::from("The family (Latin hypercube; log: uniform in the logarithm):\n");
    for d in FAMILY {
        let show = |v: f64| match (d.per, d.scale) {
            (_, Scale::Integer) => format!("{}", v as u64),
            (Some(_), _) => sig(v),
            (None, _) => sig(v * d.show),
        };
        let line = format!(
            "  {:<24} {:>7} – {:<7} {:<9} {}",
            d.key,
            show(d.lo),
            show(d.hi),
            d.unit,
            match (d.scale, d.per) {
                (_, Some(p)) => format!("× {p}"),
                (Scale::Log, _) => "log".into(),
                (Scale::Integer, _) => "integer".into(),
                (Scale::Linear, _) => String::new(),
            }
        );
        let _ = writeln!(s, "{}", line.trim_end());
    }
    let _ = write!(
        s,
        "\nThe tube is evacuated with its far end closed; every other key is the default scene's, and \
         the numerical keys (dt, steps to 10 ms, penalty, band, mesh, self-contact gap, outlet) are \
         derived from the scene's physics. Each scene runs in its own child process (in-process \
         mode, no VTK) under a wall-clock budget; one past it is a failure, \"timeout\".\n\n{}.\n\n\
         DIR/stress-family.json: {{command, seed, samples, family, criteria, passed, scenes: [{{name, \
         inputs, overrides, status, message, passed, reasons, steps_done, energy_drift, mass_error, \
         mean_pressure_final, p_adiabatic, p_isothermal, wall_s, …}}]}}; DIR/stress-family.md: the \
         tables as Markdown; DIR/scenes/NAME.toml: each scene file (`coupler run` runs it again); \
         DIR/runs/NAME: its run folder.\n\nExit status: 0 when the sweep ran, whatever its scenes \
         did; 1 when --require P is given and fewer than P × N scenes passed; 2 when the harness \
         itself failed (arguments, output folder).",
        criteria_line()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every dimension has one point in each of its n strata.
    #[test]
    fn the_hypercube_hits_every_stratum_once() {
        for n in [1usize, 4, 7, 64] {
            let u = latin_hypercube(n, FAMILY.len(), 3);
            assert_eq!(u.len(), n);
            for d in 0..FAMILY.len() {
                let mut strata: Vec<usize> = u
                    .iter()
                    .map(|p| (p[d] * n as f64).floor() as usize)
                    .collect();
                strata.sort_unstable();
                assert_eq!(strata, (0..n).collect::<Vec<_>>(), "n {n}, dimension {d}");
            }
        }
    }

    /// The same seed and N give the same bits; another seed gives other scenes.
    #[test]
    fn the_draw_is_reproducible() {
        let a = draw(8, 1);
        assert_eq!(a, draw(8, 1));
        assert_ne!(a, draw(8, 2));
        // The stream of the named generator, pinned: a change of rand's ChaCha8, of
        // seed_from_u64 or of the sampler shows here (and would change every family scene).
        assert_eq!(
            draw(4, 1)[0].overrides,
            PINNED_SEED1_SCENE0
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
        );
    }

    const PINNED_SEED1_SCENE0: &[&str] = &[
        "name=\"family-00\"",
        "gas.kappa=1.416",
        "gas.gas_constant=1493.0",
        "gas.temperature=345.6",
        "gas.pressure=2.32e5",
        "tank.volume=3.763e-5",
        "tank.particles_per_edge=11",
        "tube.radius=0.01542",
        "tube.length=0.2629",
        "film.thickness=1.47e-5",
        "film.young=2.265e9",
        "film.poisson=0.3914",
        "film.density=1235.0",
    ];

    /// Values stay inside their ranges, are rounded, and map back to their stratum.
    #[test]
    fn the_values_follow_the_ranges_and_scales() {
        let scenes = draw(64, 7);
        for (k, d) in FAMILY.iter().enumerate() {
            let key = match d.per {
                Some(_) => format!("{}_radii", d.key),
                None => d.key.to_string(),
            };
            let mut strata = Vec::new();
            for s in &scenes {
                let v = s.input(&key);
                assert!(v >= d.lo && v <= d.hi, "{key} = {v}");
                assert_eq!(v, round_significant(v), "{key} = {v} is rounded");
                strata.push((d.unit(v) * 64.0).floor() as i64);
            }
            if d.scale != Scale::Integer {
                // Rounding to 4 digits moves a value by < 5e-4 relative: a stratum of 1/64
                // keeps nearly all; at most a few cross a boundary.
                strata.sort_unstable();
                strata.dedup();
                assert!(strata.len() >= 60, "{key}: {} strata of 64", strata.len());
            } else {
                // 8 integers over 64 scenes: each 8 times.
                for i in 5..=12 {
                    let c = scenes.iter().filter(|s| s.input(&key) == i as f64).count();
                    assert_eq!(c, 8, "{key} = {i}");
                }
            }
            let _ = k;
        }
        // Log scales: half of the scenes below the geometric mean of the range.
        let below = scenes
            .iter()
            .filter(|s| s.input("gas.pressure") < (0.5e5f64 * 10e5).sqrt())
            .count();
        assert_eq!(below, 32);
        // The length is the radius times the sampled number of radii.
        for s in &scenes {
            let l = s.input("tube.length");
            let want = round_significant(s.input("tube.length_radii") * s.input("tube.radius"));
            assert_eq!(l, want);
        }
    }

    /// A sampled scene is a scene file of physical keys only: it parses, and the run plan
    /// derives its numerics (a 10 ms end time among them).
    #[test]
    fn a_family_scene_sets_physics_only() {
        let s = &draw(4, 1)[0];
        for o in &s.overrides {
            let key = o.split('=').next().unwrap();
            assert!(
                key == "name" || FAMILY.iter().any(|d| d.key == key),
                "{key} is not a physical input"
            );
        }
        let physics = [
            "gas.",
            "tank.volume",
            "tank.particles_per_edge",
            "tube.",
            "film.",
            "name",
        ];
        assert!(s
            .overrides
            .iter()
            .all(|o| physics.iter().any(|p| o.starts_with(p))));
        match crate::bench::worker::scene_with("", &s.overrides) {
            Ok((scene, _)) => {
                assert_eq!(scene.run.end_time, Some(crate::numerics::END_TIME));
                assert!(scene.derivations.iter().any(|d| d.key == "run.dt"));
                assert_eq!(scene.gas.kappa, s.input("gas.kappa"));
            }
            // A refusal must be the validation's message naming the key.
            Err(e) => assert!(e.contains("key '"), "{e}"),
        }
    }

    fn outcome(pairs: &[(&str, f64)]) -> Outcome {
        let mut o = Outcome::ok(f64::NAN, "-", 1.0);
        for (k, v) in pairs {
            o = o.with(k, *v);
        }
        o
    }

    #[test]
    fn the_criteria_reject_each_miss() {
        let good = [
            ("leaked_particles", 0.0),
            ("energy_drift", -0.009),
            ("mass_error", 0.0),
            ("mean_pressure_final", 50e3),
            ("p_adiabatic", 40e3),
            ("p_isothermal", 55e3),
        ];
        assert!(judge("ok", "", &outcome(&good), false).is_empty());
        let with = |k: &str, v: f64| {
            let mut p = good.to_vec();
            p.iter_mut().find(|(n, _)| *n == k).unwrap().1 = v;
            judge("ok", "", &outcome(&p), false)
        };
        assert_eq!(with("leaked_particles", 1.0).len(), 1);
        assert_eq!(with("energy_drift", 0.0101).len(), 1);
        assert_eq!(with("energy_drift", -0.0101).len(), 1);
        assert_eq!(with("mass_error", 2e-12).len(), 1);
        // The pressure band [0.8 p_ad, 1.02 p_iso] = [32, 56.1] kPa.
        assert!(with("mean_pressure_final", 32.1e3).is_empty());
        assert_eq!(with("mean_pressure_final", 31.9e3).len(), 1);
        assert!(with("mean_pressure_final", 56.0e3).is_empty());
        assert_eq!(with("mean_pressure_final", 56.2e3).len(), 1);
        // A missing figure is a miss, never a pass.
        let mut p = good.to_vec();
        p.retain(|(k, _)| *k != "energy_drift");
        assert_eq!(judge("ok", "", &outcome(&p), false).len(), 1);
        let r = judge("unstable", "coupler at step 400: x", &outcome(&good), false);
        assert_eq!(r, vec!["unstable: coupler at step 400: x".to_string()]);
        assert_eq!(judge("ok", "", &outcome(&good), true).len(), 1);
    }

    #[test]
    fn tables_render_plain_and_markdown() {
        let mut t = Table::new(&[("#", true), ("name", false)]);
        t.rows.push(vec!["10".into(), "a|b".into()]);
        assert_eq!(t.plain(), " #  name\n10  a|b\n");
        assert_eq!(t.markdown(), "| # | name |\n|---:|---|\n| 10 | a\\|b |\n");
        assert_eq!(sig(1234.6), "1235");
        assert_eq!(sig(3.172e5 * 1e-5), "3.172");
        assert_eq!(sig(0.01234), "0.01234");
        assert_eq!(sig(2.5e-7), "2.500e-7");
        assert_eq!(toml_float(1.416), "1.416");
        assert_eq!(toml_float(1235.0), "1235.0");
        assert_eq!(toml_float(2.32e5), "2.32e5");
        assert_eq!(toml_float(3.763e-5), "3.763e-5");
        for x in [1.416, 1235.0, 2.32e5, 3.763e-5, 1e9] {
            let t: toml::Table = toml::from_str(&format!("v = {}", toml_float(x))).unwrap();
            assert_eq!(t["v"].as_float(), Some(x));
        }
    }
}
