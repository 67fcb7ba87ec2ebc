//! `coupler stress`: drives scenes toward failure along one axis at a time and reports the
//! stable envelope found, against the limit the solvers predict.
//!
//! Every run is a child process under a wall-clock budget ([`crate::bench::child`]), so a run
//! that hangs is stopped and reported, never waited for. A run counts as stable when it
//! finished with status "ok", its final state is finite, no particle leaked out of the gas
//! domain, its output files hold no NaN/inf, and (scene runs) its energy drifted by less than
//! [`MAX_ENERGY_DRIFT`]; a penalty bounce must gain less than [`MAX_MEAN_IMPACT_GAIN`] per
//! impact averaged over the entry phase. An unstable run is reported with the reason its
//! stability guard gave (status "unstable" and message), or "failed"/"timeout" when no guard
//! caught it — which is itself a finding.

pub mod family;

use crate::bench::child::run_child;
use crate::bench::config::{Config, Outcome};
use crate::contact::penalty_step::{stable_dt, stable_penalty, HARD_OMEGA_DT, OMEGA_DT};
use crate::run::interrupted;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The axes, in the order they run: (name, what is varied).
pub const AXES: &[(&str, &str)] = &[
    ("pressure-ratio", "paper scene, tank pressure 100 kPa × r into the evacuated tube, the default numerics (the penalty derived with the particle mass)"),
    ("tube-gas", "paper scene with gas in the tube: tank 100 kPa, tube 100 kPa / r at the tank's temperature (tube.gas_pressure, sph.formulation = multiphase with sph.volume_cap = 1.75: particles on one lattice, the tube's about r times lighter, as in the shipped tube-gas scene); r = ∞ is the evacuated tube, the paper's scene"),
    ("dt-coupled", "paper scene, coupling dt (both participants sub-cycle; the penalty impulse F(t_n)·dt is given at the start of the step)"),
    ("dt-fluid-cfl", "rest tank alone, dt as a multiple k of the fluid's predicted CFL step (courant 0.3), no sub-cycling"),
    ("dt-membrane", "paper scene, membrane sub-step as a multiple (structure option safety=) of its predicted stable step"),
    ("dt-penalty", "particle bounce off a fixed patch with the penalty force applied as an impulse each step (as the coupler does), dt as a multiple of 2√(m/ε)"),
    ("penalty", "paper scene with the penalty band of half a spacing (contact.offset = dx/2), penalty constant ε over four decades at dt = 1 µs"),
    ("jitter", "rest tank, lattice jittered by ±a·dx per axis"),
    ("clump", "rest tank, lattice pairs pulled together by a·dx"),
    ("jitter-wendland", "as jitter, Wendland C2 at h = 2 dx (its transverse lattice mode is neutral)"),
    ("clump-wendland", "as clump, Wendland C2 at h = 2 dx"),
    ("long-run", "closed tank at rest (tube.enabled=false), three processes, number of steps"),
    ("film-thickness", "paper scene, film thickness 50 µm × f"),
    ("film-young", "paper scene, Young's modulus 3 GPa × f"),
];

pub fn axis_names() -> Vec<&'static str> {
    AXES.iter().map(|a| a.0).collect()
}

/// One run along an axis.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub value: f64,
    pub stable: bool,
    pub status: String,
    pub message: String,
    pub wall_s: f64,
    /// Figures of the run (penetration, leak count, predicted steps, …).
    pub details: std::collections::BTreeMap<String, f64>,
    /// A NaN or inf was found in an output file of the run.
    pub nan_in_output: bool,
}

/// One axis of the envelope (an entry of stress.json's "axes").
#[derive(Debug, Clone, Serialize)]
pub struct AxisResult {
    pub axis: String,
    pub description: String,
    pub unit: String,
    /// Direction of the stress: "up" (larger is harder) or "down".
    pub direction: String,
    pub values_tried: Vec<f64>,
    pub trials: Vec<Trial>,
    /// Largest (or, for "down", smallest) value that ran stably; None if none did.
    pub largest_stable: Option<f64>,
    pub first_unstable: Option<f64>,
    /// Values beyond `first_unstable` that ran stably (axes swept past a failure: a chaotic
    /// flow may fail at one value and not at harder ones).
    pub stable_beyond: Vec<f64>,
    /// An unstable value on the easy side of the stable block (e.g. too soft a penalty).
    pub unstable_below: Option<f64>,
    pub first_unstable_reason: Option<String>,
    /// Whether the first unstable run was stopped by a stability guard with a clear reason.
    pub guard_stopped: Option<bool>,
    /// The limit the solvers predict, in the axis' unit (None: no closed-form prediction).
    pub predicted_limit: Option<f64>,
    pub predicted_note: String,
    /// measured / predicted (largest stable over predicted).
    pub measured_over_predicted: Option<f64>,
    /// The value whose run did not finish within the wall-clock budget (healthy when
    /// stopped; not counted as unstable): the envelope is open above `largest_stable`.
    pub not_reached: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct StressOptions {
    pub axes: Vec<String>,
    pub quick: bool,
    pub out_dir: PathBuf,
    pub exe: PathBuf,
    pub budget: Duration,
}

pub fn select_axes(names: &[String]) -> Result<Vec<String>, String> {
    let all = axis_names();
    if names.is_empty() {
        return Ok(all.iter().map(|s| s.to_string()).collect());
    }
    for n in names {
        if n == "family" {
            return Err(
                "'family' is a command of its own: its options go after it (`coupler stress family --quick`)"
                    .into(),
            );
        }
        if !all.contains(&n.as_str()) {
            return Err(format!(
                "unknown stress axis '{n}'; choose from {}",
                all.join(", ")
            ));
        }
    }
    Ok(names.to_vec())
}

/// Paper mass and penalty: the two-sided linear oscillator's critical step 2√(m/ε) (the unit
/// of the dt-penalty axis; the one-sided contact's limit is √(μ/ε), see
/// [`crate::contact::penalty_step`]).
fn penalty_critical(m: f64, eps: f64) -> f64 {
    2.0 * (m / eps).sqrt()
}

/// The penalty oscillator of a paper-scene run with `overrides`: (particle mass, lightest free
/// film node, reduced mass μ, ε in force, ω Δt = Δt √(ε/μ)), the worst case of a contact at a
/// node (a contact inside a face sees a heavier target, [`crate::contact::penalty_step::target_mass`]).
pub fn penalty_oscillator(overrides: &[String], dt: Option<f64>) -> Option<[f64; 5]> {
    use crate::contact::penalty_step::{film_reduced_mass, lumped_node_masses};
    let (scene, _) = crate::bench::worker::scene_with("paper", overrides).ok()?;
    let built = crate::build::build(&scene).ok()?;
    let st = built.structure.as_ref()?;
    let m_node = lumped_node_masses(
        &st.mesh.positions,
        &st.mesh.triangles,
        &st.mesh.fixed,
        st.material.thickness,
        st.material.density,
    )
    .into_iter()
    .fold(f64::INFINITY, f64::min);
    let m_p = built.derived.particle_mass;
    let mu = film_reduced_mass(st, m_p);
    let eps = scene.contact.penalty;
    let dt = dt.unwrap_or(scene.run.dt);
    Some([m_p, m_node, mu, eps, dt * (eps / mu).sqrt()])
}

struct AxisPlan {
    unit: &'static str,
    direction: &'static str,
    values: Vec<f64>,
    /// Refine between the last stable and the first unstable value (geometric bisection).
    bisect: usize,
    /// Try every value even after a failure: where a failure need not mean that every harder
    /// value fails (a too soft penalty leaks; a chaotic flow fails by chance), the values
    /// beyond it that ran are reported (`stable_beyond`).
    past_failure: bool,
    make: Box<dyn Fn(f64) -> Config>,
}

fn paper(label: &str, steps: u64, overrides: Vec<String>) -> Config {
    let mut c = Config::scene("stress", label, "paper", &[]);
    c.overrides = overrides;
    c.steps = steps;
    c
}

/// The paper scene with the film 50 µm × f and the `extra` settings, thinner and thinner until
/// a failure.
fn film_thickness(
    axis: &str,
    steps: u64,
    values: Vec<f64>,
    extra: &'static [&'static str],
) -> AxisPlan {
    let label = axis.to_string();
    AxisPlan {
        unit: "× 50 µm",
        direction: "down",
        values,
        bisect: 0,
        past_failure: false,
        make: Box::new(move |f| {
            let mut o = vec![format!("film.thickness={:e}", 50e-6 * f)];
            o.extend(extra.iter().map(|e| e.to_string()));
            paper(&label, steps, o)
        }),
    }
}

fn plan(axis: &str, quick: bool) -> AxisPlan {
    let steps = if quick { 100 } else { 3000 };
    let geo =
        |lo: f64, f: f64, n: usize| (0..n).map(|i| lo * f.powi(i as i32)).collect::<Vec<f64>>();
    let wendland = axis.ends_with("-wendland");
    match axis {
        "pressure-ratio" => AxisPlan {
            unit: "× 100 kPa",
            direction: "up",
            values: if quick {
                vec![1.0, 10.0, 100.0, 1000.0]
            } else {
                vec![1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0]
            },
            bisect: if quick { 0 } else { 2 },
            past_failure: false,
            make: Box::new(move |r| {
                paper(
                    "pressure-ratio",
                    steps,
                    vec![format!("gas.pressure={:e}", 1e5 * r)],
                )
            }),
        },
        "tube-gas" => AxisPlan {
            unit: "tank : tube pressure",
            direction: "up",
            values: if quick {
                vec![3.0, 30.0, 1000.0]
            } else {
                vec![10.0, 100.0, 1000.0, 1e4, 1e5]
            },
            bisect: if quick { 0 } else { 2 },
            past_failure: true,
            make: Box::new(move |r| {
                paper(
                    "tube-gas",
                    steps,
                    vec![
                        format!("tube.gas_pressure={:e}", 1e5 / r),
                        "sph.formulation=\"multiphase\"".into(),
                        format!("sph.volume_cap={}", fluid::setup::TUBE_GAS_VOLUME_CAP),
                    ],
                )
            }),
        },
        "dt-coupled" => AxisPlan {
            unit: "s",
            direction: "up",
            values: if quick {
                geo(1e-6, 4.0, 3)
            } else {
                geo(0.5e-6, 2.0, 7)
            },
            bisect: if quick { 0 } else { 3 },
            past_failure: false,
            make: Box::new(move |dt| {
                // Same simulated time for every dt.
                let t_end = if quick { 0.3e-3 } else { 3e-3 };
                let mut c = paper("dt-coupled", (t_end / dt).round().max(1.0) as u64, vec![]);
                c.dt = dt;
                c
            }),
        },
        "dt-fluid-cfl" => AxisPlan {
            unit: "× predicted fluid step",
            direction: "up",
            values: if quick {
                vec![0.5, 1.0, 2.0, 4.0]
            } else {
                vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.33, 4.0]
            },
            bisect: if quick { 0 } else { 2 },
            past_failure: false,
            make: Box::new(move |k| {
                let mut c = Config::new("jitter", "stress", "dt-fluid-cfl");
                c.param = 0.02;
                c.steps = if quick { 200 } else { 5000 };
                // The worker sets dt = k × the predicted step at courant 0.3, then courant 1
                // and max_substeps 1 so that the solver itself does not sub-cycle.
                c.overrides = vec![format!("cfl_multiple={k}")];
                c
            }),
        },
        "dt-membrane" => AxisPlan {
            unit: "× predicted membrane step (safety)",
            direction: "up",
            values: vec![0.25, 0.5, 0.75, 1.0, 1.5, 2.0],
            bisect: 0,
            past_failure: false,
            make: Box::new(move |s| {
                let mut c = paper(
                    "dt-membrane",
                    steps,
                    vec![format!("structure.options=[\"safety={s}\"]")],
                );
                c.param = s;
                c
            }),
        },
        "dt-penalty" => AxisPlan {
            unit: "× 2√(m/ε)",
            direction: "up",
            values: if quick {
                vec![0.1, 0.5, 1.0, 2.0]
            } else {
                vec![0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.5, 2.0]
            },
            bisect: if quick { 0 } else { 3 },
            past_failure: false,
            make: Box::new(|k| {
                let m = crate::contact::verification::PAPER_MASS;
                let eps = crate::contact::verification::PAPER_PENALTY;
                let mut c = Config::new("penalty-bounce", "stress", "dt-penalty");
                c.integrator = "kick".into();
                c.dt = k * penalty_critical(m, eps);
                c.param = 100.0;
                c
            }),
        },
        "penalty" => AxisPlan {
            unit: "N/m",
            direction: "up",
            values: if quick {
                vec![70.0, 7e3, 7e5]
            } else {
                geo(70.0, 10f64.sqrt(), 9)
            },
            bisect: if quick { 0 } else { 2 },
            past_failure: true,
            make: Box::new(move |eps| {
                paper(
                    "penalty",
                    steps,
                    vec![
                        format!("contact.penalty={eps:e}"),
                        format!("contact.offset={:e}", 0.5 * 27.008e-3 / 6.0),
                    ],
                )
            }),
        },
        "jitter" | "jitter-wendland" => AxisPlan {
            unit: "× dx",
            direction: "up",
            values: if quick {
                vec![0.0, 0.2, 0.45]
            } else {
                vec![0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.45, 0.49]
            },
            bisect: 0,
            past_failure: false,
            make: Box::new(move |a| {
                let mut c = rest_tank(wendland, "jitter");
                c.param = a.max(1e-12);
                c.steps = if quick { 200 } else { 5000 };
                c
            }),
        },
        "clump" | "clump-wendland" => AxisPlan {
            unit: "× dx",
            direction: "up",
            values: if quick {
                vec![0.2, 0.6, 0.9]
            } else {
                vec![0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95]
            },
            bisect: 0,
            past_failure: false,
            make: Box::new(move |a| {
                let mut c = rest_tank(wendland, "clump");
                c.param = -a;
                c.steps = if quick { 200 } else { 5000 };
                c
            }),
        },
        "long-run" => AxisPlan {
            unit: "steps",
            direction: "up",
            values: if quick {
                vec![1e3, 3e3]
            } else {
                vec![1e4, 1e5, 1e6]
            },
            bisect: 0,
            past_failure: false,
            make: Box::new(|n| {
                let mut c = Config::scene(
                    "stress",
                    "long-run",
                    "paper",
                    &["tube.enabled=false", "run.history_every=1000"],
                );
                c.steps = n as u64;
                c.mode = "processes".into();
                c
            }),
        },
        "film-thickness" => film_thickness(
            axis,
            steps,
            if quick {
                vec![1.0, 0.1, 0.01]
            } else {
                vec![1.0, 0.3, 0.1, 0.03, 0.01, 0.003]
            },
            &[],
        ),
        "film-young" => AxisPlan {
            unit: "× 3 GPa",
            direction: "up",
            values: if quick {
                vec![1.0, 100.0]
            } else {
                vec![1.0, 10.0, 100.0, 1000.0]
            },
            bisect: 0,
            past_failure: false,
            make: Box::new(move |f| {
                paper(
                    "film-young",
                    steps,
                    vec![format!("film.young={:e}", 3e9 * f)],
                )
            }),
        },
        _ => unreachable!("axis names are checked by select_axes"),
    }
}

/// Is a file of the run folder carrying a NaN or an infinity?
fn nan_in_outputs(dir: &Path) -> bool {
    for f in ["summary.json", "history.csv"] {
        if let Ok(t) = std::fs::read_to_string(dir.join(f)) {
            let lower = t.to_ascii_lowercase();
            if lower.contains("nan")
                || lower.contains("inf,")
                || lower.contains("inf\n")
                || lower.contains("infinity")
            {
                return true;
            }
        }
    }
    false
}

/// Largest |energy drift| of a scene run counted as stable (the paper scene drifts −1.7·10⁻⁴
/// in 3000 steps; +6 to +9 % where the penalty contact pumps energy at 1 < ω Δt < √2).
pub const MAX_ENERGY_DRIFT: f64 = 0.05;

/// Largest phase-averaged energy gain per impact a stable bounce may have (dt-penalty axis):
/// 20 impacts at 5 % would multiply a particle's energy by e.
pub const MAX_MEAN_IMPACT_GAIN: f64 = 0.05;

/// Normal-energy gain (v_out/v_in)² − 1 of the coupler's kick bounce off a fixed patch,
/// averaged over 16 entry phases, and the largest: (mean, max).
fn mean_impact_gain(dt: f64, vn: f64) -> (f64, f64) {
    use crate::contact::verification::{bounce, Integrator};
    let n = 16;
    let mut sum = 0.0;
    let mut max = f64::NEG_INFINITY;
    for k in 0..n {
        let b = bounce(
            dt,
            vn,
            0.3 * vn,
            (k as f64 + 0.5) / n as f64,
            Integrator::Kick,
        );
        let g = b.restitution * b.restitution - 1.0;
        sum += g;
        max = max.max(g);
    }
    (sum / n as f64, max)
}

fn trial(o: &StressOptions, axis: &str, value: f64, k: usize, cfg: Config) -> Trial {
    let mut cfg = cfg;
    let dir = o.out_dir.join("runs").join(format!("{axis}-{k:02}"));
    cfg.out_dir = dir.display().to_string();
    let budget = if axis == "long-run" {
        // The 216-particle tank in three processes cost 5.6–6.1 ms per step in session 2 and
        // 2.3 ms in session 4 (10⁵ steps in 235 s; 10⁶ ≈ 40 min): allow 8 ms per step.
        o.budget
            .max(Duration::from_secs_f64(8e-3 * cfg.steps as f64))
    } else {
        o.budget
    };
    let (out, wall_s, _) = run_worker(&o.exe, &cfg, budget);
    let nan = cfg.kind == "scene" && nan_in_outputs(&dir);
    let leaked = out.get("leaked_particles");
    let mut message = out.message.clone();
    let mut stable = out.status == "ok" && !nan;
    if stable && leaked.is_finite() && leaked > 0.0 {
        stable = false;
        message = format!("{} particles leaked out of the gas domain", leaked);
    }
    let drift = out.get("energy_drift");
    if stable && cfg.kind == "scene" && drift.is_finite() && drift.abs() > MAX_ENERGY_DRIFT {
        // Not a blow-up, but a conservative system that gained (or lost) this much energy in
        // a few ms is being pumped: the step is beyond what its scheme resolves.
        stable = false;
        message = format!(
            "energy drift {drift:+.3e} beyond ±{MAX_ENERGY_DRIFT} of the initial energy (completed, not stopped by a guard)"
        );
    }
    let mut impact_gain = None;
    if stable && cfg.kind == "penalty-bounce" {
        // A bounce is stable while it returns the particle with bounded energy error.
        if !matches!(out.error, Some(e) if e < 1.0) {
            stable = false;
            message = format!("energy error {:.3e} ≥ 1", out.error.unwrap_or(f64::NAN));
        } else if cfg.integrator == "kick" {
            // One rebound at one entry phase says little: a gas particle rebounds many times
            // at every phase, so what accumulates is the phase-averaged gain per impact.
            let (mean, max) =
                mean_impact_gain(cfg.dt, if cfg.param > 0.0 { cfg.param } else { 100.0 });
            impact_gain = Some((mean, max));
            if !(mean.is_finite() && mean < MAX_MEAN_IMPACT_GAIN) {
                stable = false;
                message = format!(
                    "phase-averaged energy gain per impact {mean:.3e} ≥ {MAX_MEAN_IMPACT_GAIN} (largest {max:.3e})"
                );
            }
        }
    }
    if stable && cfg.kind == "jitter" && !matches!(out.error, Some(e) if e < 1.0) {
        stable = false;
        message = format!(
            "max speed {:.3e} c from a rest state",
            out.error.unwrap_or(f64::NAN)
        );
    }
    let mut details = out.extra.clone();
    if cfg.kind == "scene" && cfg.scene == "paper" {
        let dt = (cfg.dt > 0.0).then_some(cfg.dt);
        if let Some([_, m_node, mu, _, w]) = penalty_oscillator(&cfg.overrides, dt) {
            details.insert("lightest_node_mass".into(), m_node);
            details.insert("reduced_mass".into(), mu);
            details.insert("omega_dt_penalty".into(), w);
        }
    }
    if let Some((mean, max)) = impact_gain {
        details.insert("mean_impact_energy_gain".into(), mean);
        details.insert("max_impact_energy_gain".into(), max);
    }
    if let Some(e) = out.error {
        details.insert("error".into(), e);
    }
    if out.dt > 0.0 {
        details.insert("dt".into(), out.dt);
    }
    Trial {
        value,
        stable,
        status: out.status.clone(),
        message,
        wall_s,
        details,
        nan_in_output: nan,
    }
}

/// Runs `cfg` in a `bench-worker` child under `budget`: its outcome (status "timeout" past the
/// budget, "interrupted" when stopped from outside), the child's wall and CPU time [s].
pub(crate) fn run_worker(exe: &Path, cfg: &Config, budget: Duration) -> (Outcome, f64, f64) {
    let r = run_child::<_, Outcome>(exe, "bench-worker", cfg, budget);
    let mut out = r.result.unwrap_or_else(|m| {
        Outcome::failed(if r.timed_out { "timeout" } else { "failed" }, m, "-")
    });
    if r.timed_out {
        out.status = "timeout".into();
        out.message = format!(
            "wall-clock budget of {:.0} s exceeded, stopped ({})",
            budget.as_secs_f64(),
            out.message
        );
    }
    if out.status == "failed" && out.message.contains("interrupted by a signal") {
        // Stopped from outside (the trial's process group was signalled), not by the scheme:
        // no verdict, as a timeout.
        out.status = "interrupted".into();
    }
    (out, r.wall_s, r.cpu_s)
}

/// Runs one axis: the geometric sweep, then bisection between the last stable and the first
/// unstable value. Ctrl-C ends it after the running trial (which is dropped: it was cut short).
pub fn run_axis(o: &StressOptions, axis: &str) -> AxisResult {
    let p = plan(axis, o.quick);
    let mut trials: Vec<Trial> = Vec::new();
    let mut timeouts: Vec<Trial> = Vec::new();
    let mut k = 0;
    for &v in &p.values {
        let t = trial(o, axis, v, k, (p.make)(v));
        k += 1;
        print_trial(axis, &t);
        let unstable = !t.stable;
        if t.status == "timeout" || t.status == "interrupted" {
            // Out of time (or stopped from outside) is not unstable: the run was healthy when
            // stopped. It ends the sweep (larger values cost more) without bounding the
            // envelope.
            println!(
                "  {axis}: {} not reached ({}); the envelope stops below",
                t.value,
                if t.status == "timeout" {
                    "out of the wall-clock budget"
                } else {
                    "the trial was stopped from outside"
                }
            );
            timeouts.push(t);
            break;
        }
        trials.push(t);
        if interrupted() {
            // The last trial was cut short: it measured nothing.
            trials.pop();
            break;
        }
        if unstable && !p.past_failure {
            // Beyond the first failure the sweep only gets harder.
            break;
        }
    }
    // Bisection (geometric mean) inside the bracket.
    for _ in 0..p.bisect {
        if interrupted() {
            break;
        }
        let last_ok = trials
            .iter()
            .filter(|t| t.stable)
            .map(|t| t.value)
            .fold(f64::NAN, f64::max);
        let first_bad = trials
            .iter()
            .filter(|t| !t.stable && t.value > last_ok)
            .map(|t| t.value)
            .fold(f64::NAN, f64::min);
        if !(last_ok.is_finite() && first_bad.is_finite()) {
            break;
        }
        let mid = if last_ok > 0.0 {
            (last_ok * first_bad).sqrt()
        } else {
            0.5 * (last_ok + first_bad)
        };
        let t = trial(o, axis, mid, k, (p.make)(mid));
        k += 1;
        print_trial(axis, &t);
        if interrupted() {
            break;
        }
        trials.push(t);
    }
    let mut sorted = trials.clone();
    sorted.sort_by(|a, b| a.value.total_cmp(&b.value));
    if p.direction == "down" {
        sorted.reverse();
    }
    // The envelope: the contiguous block of stable values that starts at the first stable one
    // in the direction of stress; the first failure after it bounds it. Failures before it
    // (e.g. too soft a penalty lets particles leak) are reported as `unstable_below`.
    let start = sorted.iter().position(|t| t.stable);
    let mut largest_stable = None;
    let first_unstable: Option<&Trial>;
    let mut unstable_below = None;
    match start {
        Some(s0) => {
            if s0 > 0 {
                unstable_below = Some(sorted[s0 - 1].value);
            }
            let mut i = s0;
            while i < sorted.len() && sorted[i].stable {
                largest_stable = Some(sorted[i].value);
                i += 1;
            }
            first_unstable = sorted.get(i);
        }
        None => first_unstable = sorted.first(),
    }
    let stable_beyond: Vec<f64> = match start {
        Some(s0) => sorted
            .iter()
            .skip(s0)
            .skip_while(|t| t.stable)
            .filter(|t| t.stable)
            .map(|t| t.value)
            .collect(),
        None => Vec::new(),
    };
    let (predicted_limit, predicted_note) = predicted(axis, &trials);
    let measured_over_predicted = match (largest_stable, predicted_limit) {
        (Some(m), Some(p)) if p > 0.0 => Some(m / p),
        _ => None,
    };
    AxisResult {
        axis: axis.into(),
        description: AXES
            .iter()
            .find(|a| a.0 == axis)
            .map(|a| a.1)
            .unwrap_or("")
            .into(),
        unit: p.unit.into(),
        direction: p.direction.into(),
        values_tried: trials.iter().map(|t| t.value).collect(),
        largest_stable,
        first_unstable: first_unstable.map(|t| t.value),
        stable_beyond,
        unstable_below,
        // A run that completed ("ok") but that a stability rule rejects (energy drift, impact
        // gain, leak) says so rather than "ok".
        first_unstable_reason: first_unstable.map(|t| match t.status.as_str() {
            "ok" => format!("completed, rejected: {}", t.message),
            s => format!("{s}: {}", t.message),
        }),
        guard_stopped: first_unstable.map(|t| t.status == "unstable" && !t.message.is_empty()),
        predicted_limit,
        predicted_note,
        measured_over_predicted,
        not_reached: timeouts.first().map(|t| t.value),
        trials: trials.into_iter().chain(timeouts).collect(),
    }
}

/// The solvers' predicted limit along an axis, from what the runs reported.
/// The rest-tank trial of the `jitter`/`clump` axes (label `label`): the paper's cubic spline at
/// h = 1.2 dx, or (`wendland`, the `-wendland` axes) Wendland C2 at h = 2 dx.
fn rest_tank(wendland: bool, label: &str) -> Config {
    let mut c = Config::new("jitter", "stress", label);
    if wendland {
        c.label = format!("{label} wendland-c2 h=2dx");
        c.kernel = "wendland-c2".into();
        c.overrides.push("h_dx=2".into());
    }
    c
}

fn predicted(axis: &str, trials: &[Trial]) -> (Option<f64>, String) {
    let first = |key: &str| {
        trials
            .iter()
            .map(|t| t.details.get(key).copied())
            .find_map(|v| v)
    };
    match axis {
        "dt-coupled" => {
            // One-sided penalty contact under the kick–drift update, reduced mass μ of the
            // particle and the lightest film node: Δt ≤ √(μ/ε) (ω Δt ≤ 1), hard wall at √2.
            let mu = first("reduced_mass");
            let eps = first("penalty");
            let fl = first("stable_dt_fluid");
            let st = first("stable_dt_structure");
            let m = first("particle_mass");
            let pred = match (mu, eps) {
                (Some(mu), Some(e)) => Some(stable_dt(mu, e)),
                _ => None,
            };
            let f = |v: Option<f64>| v.map(|v| format!("{v:.3e} s")).unwrap_or("?".into());
            (
                pred,
                format!(
                    "one-sided penalty contact, kick–drift: Δt ≤ √(μ/ε) = {} (ω Δt ≤ 1, μ = {} kg the reduced mass of the particle and the lightest film node; the energy gain per impact is ≤ 1.5 % below, up to 6.6 % for 1 < ω Δt < √2, unbounded beyond √2 = {}); the linear two-sided 2√(m/ε) = {} does not apply. The fluid ({}) and the membrane ({}) sub-cycle inside dt (fluid up to sph.max_substeps = 16)",
                    f(pred),
                    mu.map(|v| format!("{v:.4e}")).unwrap_or("?".into()),
                    f(pred.map(|p| p * HARD_OMEGA_DT)),
                    f(match (m, eps) {
                        (Some(m), Some(e)) => Some(penalty_critical(m, e)),
                        _ => None,
                    }),
                    f(fl),
                    f(st)
                ),
            )
        }
        "dt-fluid-cfl" => (
            Some(1.0 / 0.3),
            "explicit CFL: dt ≤ h/v_signal, i.e. 1/0.3 = 3.33 × the predicted step (which carries courant 0.3)".into(),
        ),
        "dt-membrane" => (Some(1.0), "membrane sub-step h_min/c_wave × safety: stable for safety ≤ 1".into()),
        "dt-penalty" => (
            Some(OMEGA_DT / 2.0),
            "one-sided penalty contact off a fixed patch (μ = m), kick–drift: Δt ≤ √(m/ε) = 0.5 × 2√(m/ε) (ω Δt ≤ 1; energy gain per impact unbounded beyond ω Δt = √2, i.e. 0.707 × 2√(m/ε)); stable = the energy gain per impact averaged over 16 entry phases < 5 % (it has a hump up to 6.6 % at ω Δt ≈ 1.2, between the elastic points ω Δt = 1 and √2)".into(),
        ),
        "penalty" => {
            let m = first("particle_mass").unwrap_or(crate::contact::verification::PAPER_MASS);
            let mu = first("reduced_mass").unwrap_or(m);
            let dt = first("dt").unwrap_or(1e-6);
            (
                Some(stable_penalty(mu, dt)),
                format!(
                    "one-sided penalty contact, kick–drift: ε ≤ μ/Δt² (ω Δt ≤ 1) with μ = {mu:.4e} kg (particle {m:.4e} kg against the lightest film node), dt = {dt:.1e} s; hard wall ω Δt = √2 at ε = 2μ/Δt² = {:.3e} N/m (the linear 4m/Δt² = {:.3e} does not apply); between the two the energy drift grows (details: energy_drift, omega_dt_penalty)",
                    2.0 * mu / (dt * dt),
                    4.0 * m / (dt * dt)
                ),
            )
        }
        "jitter" | "jitter-wendland" => {
            (Some(0.5), "a jitter of ±0.5 dx lets two particles coincide".into())
        }
        "clump" | "clump-wendland" => {
            (Some(1.0), "pulled together by 1 dx two particles coincide".into())
        }
        "pressure-ratio" => (
            None,
            "no closed-form limit. c0 does not depend on p; the particle mass (∝ p) sets the derived penalty (the same ω Δt at every pressure) and the collision response keeps every particle inside whatever its speed; against loads ∝ p the film's self-contact and the film itself are what give way (details: omega_dt_penalty, reduced_mass)".into(),
        ),
        "tube-gas" => (
            None,
            "no closed-form limit; the evacuated tube (r = ∞) is the paper's scene and runs. With fixed h the front of the tank's gas expands into the light gas ahead of it far past what its kernel resolves (≈ 500 lattice volumes measured at 1000:1); sph.volume_cap bounds the volume it counts with (uncapped the scene stopped from 31.6:1). Higher ratios make the tube's gas lighter and, behind the jet's shock, hotter: its sound speed sets the fluid's sub-steps (details: fluid_substeps_max against max_substeps)".into(),
        ),
        "long-run" => (None, "a conservative scheme has none; measured drift in details (energy_drift, mass_error)".into()),
        "film-thickness" => {
            // The node mass ∝ thickness: the penalty oscillator reaches ω Δt = 1 when
            // μ = ε Δt², i.e. at m_node = μ m_p/(m_p − μ).
            let note = match (
                first("particle_mass"),
                first("lightest_node_mass"),
                first("penalty"),
                first("dt"),
            ) {
                (Some(m), Some(mn), Some(e), Some(dt)) => {
                    let mu = e * dt * dt / (OMEGA_DT * OMEGA_DT);
                    let f = if mu < m { mu * m / (m - mu) / mn } else { f64::INFINITY };
                    format!(
                        "the membrane sub-cycles to its stable step (stable_dt_structure, independent of the thickness); the penalty oscillator with the lighter nodes (reduced mass, details: omega_dt_penalty) reaches ω Δt = 1 only at f = {f:.3e} (thickness {:.3e} m), so a failure above that is not the penalty step",
                        f * 50e-6
                    )
                }
                _ => "the membrane sub-cycles to its stable step (stable_dt_structure in details)".into(),
            };
            (None, note)
        }
        "film-young" => (
            None,
            "the membrane sub-cycles to its stable step (stable_dt_structure in details) so no limit is predicted on the coupling step".into(),
        ),
        _ => (None, String::new()),
    }
}

fn print_trial(axis: &str, t: &Trial) {
    println!(
        "  {:<15} {:>11.4e} {:<8} {:<8} {:>7.2} s  {}",
        axis,
        t.value,
        if t.stable { "stable" } else { "UNSTABLE" },
        t.status,
        t.wall_s,
        if t.stable { "" } else { t.message.as_str() }
    );
}

/// Runs the axes, writes stress.json and prints the envelope table.
pub fn run_stress(o: &StressOptions) -> Result<Vec<AxisResult>, String> {
    let axes = select_axes(&o.axes)?;
    std::fs::create_dir_all(&o.out_dir)
        .map_err(|e| format!("cannot create {}: {e}", o.out_dir.display()))?;
    let mut results = Vec::new();
    let path = o.out_dir.join("stress.json");
    for a in &axes {
        if interrupted() {
            println!("interrupted: stopping the sweep; stress.json holds the axes done");
            break;
        }
        println!("── {a}");
        results.push(run_axis(o, a));
        // Rewritten after every axis, so a stopped sweep keeps what it found.
        write_json(&results, &path)?;
    }
    print_table(&results);
    Ok(results)
}

fn write_json(results: &[AxisResult], path: &Path) -> Result<(), String> {
    let text = serde_json::to_string_pretty(&serde_json::json!({ "axes": results }))
        .map_err(|e| e.to_string())?;
    crate::output::write_atomic(path, |w| {
        std::io::Write::write_all(w, (text + "\n").as_bytes())
    })
    .map_err(|e| format!("{}: {e}", path.display()))
}

fn print_table(results: &[AxisResult]) {
    let f = |v: Option<f64>| v.map(|v| format!("{v:.4e}")).unwrap_or("-".into());
    println!("\nStable envelope:");
    println!(
        "{:<15} {:<36} {:>11} {:>11} {:>11} {:>8}  first unstable: reason",
        "axis", "unit", "stable to", "predicted", "1st unstab.", "meas/pr"
    );
    for r in results {
        println!(
            "{:<15} {:<36} {:>11} {:>11} {:>11} {:>8}  {}",
            r.axis,
            r.unit,
            f(r.largest_stable),
            f(r.predicted_limit),
            f(r.first_unstable),
            r.measured_over_predicted
                .map(|v| format!("{v:.2}"))
                .unwrap_or("-".into()),
            match (&r.first_unstable_reason, r.not_reached) {
                (Some(m), _) if !r.stable_beyond.is_empty() => format!(
                    "{m} (stable again at {})",
                    r.stable_beyond
                        .iter()
                        .map(|v| format!("{v:.4e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                (Some(m), _) => m.clone(),
                (None, Some(v)) => format!(
                    "none found; {v:e} not reached within the wall-clock budget (healthy when stopped)"
                ),
                (None, None) => "none found in the range tried".into(),
            }
        );
    }
}

/// The axis list for `coupler stress --help`.
pub fn help() -> String {
    let mut s = String::from("Axes (default: all):\n");
    for (n, d) in AXES {
        s.push_str(&format!("  {n:<15} {d}\n"));
    }
    s.push_str(
        "\nEvery run is a child process under a wall-clock budget. DIR/stress.json: {\"axes\": [{axis, \
         values_tried, largest_stable, predicted_limit, first_unstable, stable_beyond, first_unstable_reason, \
         guard_stopped, trials, …}]}.\n\n`coupler stress family` runs scenes drawn from the scene family with the \
         default numerics instead (its own --help).",
    );
    s
}
