//! The worker side: runs one [`Config`] in this process and returns its [`Outcome`]
//! (`coupler bench-worker <json>` prints it as one JSON line).

use super::config::{Config, Outcome};
use crate::contact::verification::{
    bounce, Integrator as BounceIntegrator, PAPER_MASS, PAPER_PENALTY,
};
use crate::run::{self, InProcessLauncher, Mode, RunOptions};
use crate::scene::Scene;
use fluid::setup::*;
use fluid::verification::{self as fv, AcousticParams, SodParams};
use std::path::PathBuf;

/// Runs one configuration; never panics on a bad configuration (a failed outcome instead).
pub fn run_config(c: &Config) -> Outcome {
    let r = match c.kind.as_str() {
        "sod-1d" | "sod-3d" => sod(c),
        "acoustic" => acoustic(c),
        "cylinder-inflation" => Ok(cylinder(c)),
        "penalty-bounce" => Ok(penalty_bounce(c)),
        "scene" => scene_run(c),
        "jitter" => Ok(jitter(c)),
        "throughput" => throughput(c),
        "dead-peer" => super::fault::dead_peer(c),
        k => Err(format!(
            "unknown bench kind '{k}'; allowed: sod-1d, sod-3d, acoustic, cylinder-inflation, penalty-bounce, scene, jitter, throughput, dead-peer"
        )),
    };
    r.unwrap_or_else(|m| Outcome::failed("failed", m, "-"))
}

/// Particle updates per second: `c.steps` evaluations (after one untimed) of the periodic
/// `c.resolution`³ box on `c.param` threads, paper scheme (h mode "fixed": the pair lists kept,
/// as between two of their builds in a run; "fixed-fresh-lists": built at every evaluation)
/// or improved ("variable"). No exact answer: the figure is in `extra.updates_per_s`.
fn throughput(c: &Config) -> Result<Outcome, String> {
    use fluid::verification::SchemeChoice;
    let (choice, fresh_lists) = match c.h_mode.as_str() {
        "fixed" => (SchemeChoice::Paper, false),
        "fixed-fresh-lists" => (SchemeChoice::Paper, true),
        "variable" => (SchemeChoice::Improved, false),
        o => {
            return Err(format!(
                "h mode '{o}': allowed fixed (paper scheme), fixed-fresh-lists (the same, pair lists built at every evaluation), variable (improved)"
            ))
        }
    };
    let n = c.resolution.clamp(4, 200) as usize;
    let mut setup = fv::energy::energy_setup(n, choice.scheme(1.2, integrator(&c.integrator)?));
    setup.scheme.threads = c.param.max(1.0) as u32;
    let mut s = fluid::solver::Solver::new(&setup)?;
    s.ws.fresh_lists = fresh_lists;
    s.reevaluate()?;
    let reps = c.steps.max(1);
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        s.reevaluate()?;
    }
    let wall = t0.elapsed().as_secs_f64();
    let particles = s.run.cur.len() as f64;
    let mut o = Outcome::ok(
        f64::NAN,
        "particle updates per second (extra: updates_per_s)",
        wall,
    );
    o.extra
        .insert("updates_per_s".into(), particles * reps as f64 / wall);
    o.extra.insert("particles".into(), particles);
    o.extra
        .insert("threads".into(), setup.scheme.threads as f64);
    o.extra
        .insert("seconds_per_evaluation".into(), wall / reps as f64);
    Ok(o)
}

fn integrator(name: &str) -> Result<Integrator, String> {
    match name {
        "rk4" => Ok(Integrator::Rk4),
        "leapfrog" => Ok(Integrator::Leapfrog),
        o => Err(format!("integrator '{o}': allowed rk4, leapfrog")),
    }
}

fn kernel(name: &str) -> Result<KernelKind, String> {
    match name {
        "cubic-spline" => Ok(KernelKind::CubicSpline),
        "wendland-c2" => Ok(KernelKind::WendlandC2),
        o => Err(format!("kernel '{o}': allowed cubic-spline, wendland-c2")),
    }
}

/// Viscosity presets relative to the case's own scheme `own` (the one its verification uses):
/// "mm" is `own` itself (its Morris–Monaghan switch, α range and conductivity), "balsara" and
/// "constant" (no switch) keep its α, β and conductivity and change the switch, "none" turns
/// viscosity and conductivity off.
fn viscosity(name: &str, own: Viscosity) -> Result<Viscosity, String> {
    match name {
        "none" => Ok(Viscosity {
            alpha: 0.0,
            beta: 0.0,
            switch: ViscositySwitch::None,
            conductivity: 0.0,
        }),
        "mm" => Ok(own),
        "balsara" => Ok(Viscosity {
            switch: ViscositySwitch::Balsara,
            ..own
        }),
        "constant" => Ok(Viscosity {
            switch: ViscositySwitch::None,
            ..own
        }),
        o => Err(format!(
            "viscosity '{o}': allowed none, mm, balsara, constant"
        )),
    }
}

fn sod(c: &Config) -> Result<Outcome, String> {
    let n = c.resolution.max(8) as usize;
    let mut p = if c.kind == "sod-1d" {
        SodParams::improved_1d(n)
    } else {
        SodParams::improved(n)
    };
    if c.integrator != "-" {
        p.scheme.integrator = integrator(&c.integrator)?;
    }
    if c.kernel != "-" {
        p.scheme.kernel = kernel(&c.kernel)?;
    }
    if c.viscosity != "-" {
        p.scheme.viscosity = viscosity(&c.viscosity, p.scheme.viscosity)?;
    }
    if c.steps > 0 {
        p.steps = c.steps;
    }
    let metric = "L1 density error vs exact Riemann (|x|<0.4)";
    let r = if c.kind == "sod-1d" {
        fv::sod_1d_with(&p)
    } else {
        fv::sod_3d_with(&p)
    };
    let dt = 0.15 / p.steps as f64;
    Ok(match r {
        Ok((e, w)) => Outcome {
            dt,
            ..Outcome::ok(e, metric, w)
        },
        Err(m) => Outcome {
            dt,
            ..Outcome::failed("unstable", m, metric)
        },
    })
}

fn acoustic(c: &Config) -> Result<Outcome, String> {
    let mut p = AcousticParams::new(c.resolution.max(16) as usize);
    if c.integrator != "-" {
        p.scheme.integrator = integrator(&c.integrator)?;
    }
    if c.kernel != "-" {
        p.scheme.kernel = kernel(&c.kernel)?;
    }
    if c.viscosity != "-" {
        p.scheme.viscosity = viscosity(&c.viscosity, p.scheme.viscosity)?;
    }
    if c.h_mode == "variable" {
        // η = 2 as the fixed preset's h = 2 dx; variable h needs summation density.
        p.scheme.smoothing = SmoothingLength::Variable { eta: 2.0 };
        p.scheme.density = DensityMode::Summation;
    }
    if c.steps > 0 {
        p.steps_per_period = c.steps;
    }
    let metric = "relative error of the standing-wave frequency c/(2L)";
    // Period 2L/c with L = 1, c = √1.4.
    let dt = 2.0 / 1.4f64.sqrt() / p.steps_per_period as f64;
    Ok(match fv::acoustic_with(&p) {
        Ok((e, w)) => Outcome {
            dt,
            ..Outcome::ok(e, metric, w)
        },
        Err(m) => Outcome {
            dt,
            ..Outcome::failed("unstable", m, metric)
        },
    })
}

/// `cylinder-inflation` with a chosen mesh: a closed-end tube (r = 10 mm, L = 60 mm, the
/// verification case's film) under uniform pressure p with p r/(E t) = 1e-4, relaxed to
/// equilibrium; error of the mid-length radial displacement against Δr = p r² (1 − ν/2)/(E t).
/// Built from the membrane crate's public API (the case itself has fixed meshes).
pub fn cylinder(c: &Config) -> Outcome {
    use membrane::dynamics::ExplicitSolver;
    use membrane::material::Film;
    use membrane::membrane_film::MembraneFilm;
    use protocol::setup::{Material, PressureLoad};
    let metric = "relative error of the mid-length radial displacement (cylinder)";
    let (r, length) = (0.01, 0.06);
    let n_around = c.resolution.max(8) as u32;
    let n_along = (n_around * 3 / 4).max(4);
    let material = Material {
        young: 3e9,
        poisson: 0.34,
        thickness: 50e-6,
        density: 1420.0,
    };
    let p = 1e-4 * material.young * material.thickness / r;
    let m = membrane::mesh::tube(r, length, n_around, n_along, true, [0.0; 3]);
    let film = match MembraneFilm::new(Film::new(&material, 0.0), true, &m.positions, &m.triangles)
    {
        Ok(f) => f,
        Err(e) => return Outcome::failed("failed", e, metric),
    };
    let mut s = match ExplicitSolver::new(
        film,
        m.positions.clone(),
        m.triangles.clone(),
        &m.fixed,
        material.density,
        material.thickness,
        0.0,
        PressureLoad::Constant { pressure: p },
    ) {
        Ok(s) => s,
        Err(e) => return Outcome::failed("failed", e, metric),
    };
    let t0 = std::time::Instant::now();
    let node_force = p * 2.0 * std::f64::consts::PI * r * length / (n_around * n_along) as f64;
    // Plain SVK first (the flat start compresses parts of the film), then with wrinkling.
    s.film.wrinkling = false;
    s.evaluate();
    let first = membrane::relax::relax(&mut s, node_force, 1e-6, 100_000);
    s.film.wrinkling = true;
    s.evaluate();
    let second = membrane::relax::relax(&mut s, node_force, 1e-6, 100_000);
    let solve = t0.elapsed().as_secs_f64();
    let (mut dr, mut count) = (0.0, 0usize);
    for (x, x0) in s.state.x.iter().zip(&s.x0) {
        if x0[2] > length / 3.0 && x0[2] < 2.0 * length / 3.0 {
            dr += (x[0] * x[0] + x[1] * x[1]).sqrt() - r;
            count += 1;
        }
    }
    dr /= count.max(1) as f64;
    let exact = p * r * r * (1.0 - material.poisson / 2.0) / (material.young * material.thickness);
    let err = (dr - exact).abs() / exact;
    let mut o = Outcome::ok(err, metric, solve)
        .with("relaxation_steps", (first.steps + second.steps) as f64)
        .with("converged", second.converged as u8 as f64)
        .with("elements", m.triangles.len() as f64);
    if !second.converged {
        o.message = format!(
            "relaxation not converged (residual {:.2e})",
            second.residual
        );
    }
    o
}

/// Penalty bounce at speed `param` (default 100 m/s) with velocity Verlet (`integrator` =
/// "verlet"), the force held over the step ("held-force") or the coupler's impulse ("kick"),
/// at `dt`.
pub fn penalty_bounce(c: &Config) -> Outcome {
    let metric = "relative energy error of a rebound off a penalty patch";
    let integ = match c.integrator.as_str() {
        "held-force" => BounceIntegrator::HeldForce,
        "kick" => BounceIntegrator::Kick,
        _ => BounceIntegrator::Verlet,
    };
    let vn = if c.param > 0.0 { c.param } else { 100.0 };
    let dt = if c.dt > 0.0 { c.dt } else { 0.4e-6 };
    let t0 = std::time::Instant::now();
    let b = bounce(dt, vn, 0.3 * vn, 0.37, integ);
    let solve = t0.elapsed().as_secs_f64();
    let t_exact = std::f64::consts::PI * (PAPER_MASS / PAPER_PENALTY).sqrt();
    let mut o = Outcome {
        dt,
        ..Outcome::ok(b.energy_error, metric, solve)
    }
    .with("steps_per_contact", t_exact / dt)
    .with("restitution", b.restitution)
    .with(
        "contact_time_rel_error",
        (b.contact_time - t_exact) / t_exact,
    );
    if !b.energy_error.is_finite() || !b.contact_time.is_finite() {
        o.status = "unstable".into();
        o.message = "the particle did not rebound (non-finite energy or no exit crossing)".into();
    }
    o
}

/// A shipped scene with `section.key=value` overrides (values in TOML syntax). `base` "" is no
/// shipped scene: a scene file holding only the overrides (every key they do not give is the
/// default scene's, and the numerical keys are derived from the physics they set).
pub fn scene_with(base: &str, overrides: &[String]) -> Result<(Scene, String), String> {
    let text = scene_source(base, overrides)?;
    let file = if base.is_empty() {
        "scene of overrides".to_string()
    } else {
        format!("{base} (bench overrides)")
    };
    let scene = Scene::parse(&text, &file).map_err(|e| e.to_string())?;
    Ok((scene, text))
}

/// The TOML source of [`scene_with`] (not yet validated).
pub fn scene_source(base: &str, overrides: &[String]) -> Result<String, String> {
    let src = if base.is_empty() {
        ""
    } else {
        crate::scene::shipped(base).ok_or_else(|| format!("no shipped scene '{base}'"))?
    };
    let mut table: toml::Table = toml::from_str(src).map_err(|e| e.to_string())?;
    for o in overrides {
        let (key, value) = o
            .split_once('=')
            .ok_or_else(|| format!("override '{o}' is not section.key=value"))?;
        let v: toml::Table =
            toml::from_str(&format!("v = {value}")).map_err(|e| format!("override '{o}': {e}"))?;
        let v = v["v"].clone();
        match key.trim().split_once('.') {
            Some((sec, k)) => {
                let entry = table
                    .entry(sec.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                let section = entry
                    .as_table_mut()
                    .ok_or_else(|| format!("override '{o}': '{sec}' is not a section"))?;
                if sec == "run" && k == "end_time" {
                    // The two are alternatives (a scene may not give both).
                    section.remove("steps");
                }
                section.insert(k.to_string(), v);
            }
            None => {
                table.insert(key.trim().to_string(), v);
            }
        }
    }
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// A coupled run of a scene; error: free expansion against p0 V0/V1 (late mean), otherwise
/// filled in by the parent (against the sweep's finest run).
fn scene_run(c: &Config) -> Result<Outcome, String> {
    // The step as a key of the scene, so that the numerics derived from it follow.
    let mut overrides = c.overrides.clone();
    if c.dt > 0.0 {
        overrides.push(format!("run.dt={:e}", c.dt));
    }
    let (scene, src) = scene_with(&c.scene, &overrides)?;
    let out = PathBuf::from(&c.out_dir);
    let mut opts = RunOptions::new(out.clone());
    opts.steps = (c.steps > 0).then_some(c.steps);
    opts.visual_output = c.visual;
    opts.mode = if c.mode == "processes" {
        Mode::Processes
    } else {
        Mode::InProcess
    };
    let file = format!(
        "{} (bench)",
        if c.scene.is_empty() {
            &scene.name
        } else {
            &c.scene
        }
    );
    let s = match opts.mode {
        Mode::InProcess => run::run(&scene, &src, &file, &opts, &mut InProcessLauncher, None),
        Mode::Processes => {
            let mut l = crate::remote::ProcessLauncher::new(opts.step_timeout);
            run::run(&scene, &src, &file, &opts, &mut l, None)
        }
    };
    let metric = if c.scene == "free-expansion" {
        "relative error of the late mean pressure against p0·V0/V1"
    } else {
        "relative difference of the final mean pressure from the sweep's finest run"
    };
    let mut o = Outcome {
        status: s.status.clone(),
        message: s.message.clone(),
        error: None,
        metric: metric.into(),
        solve_s: s.timing.loop_seconds,
        dt: scene.run.dt,
        ..Default::default()
    };
    // The gas that left the closed domain (particle masses are constant: where they are is
    // what can change).
    let mass_err = if s.gas_mass_initial > 0.0 {
        (s.gas_mass_in_domain - s.gas_mass_initial).abs() / s.gas_mass_initial
    } else {
        f64::NAN
    };
    o = o
        .with("steps", s.steps as f64)
        .with("t_end", s.t_end)
        .with("wall_seconds", s.wall_seconds)
        .with("fluid_seconds", s.timing.fluid_seconds)
        .with("structure_seconds", s.timing.structure_seconds)
        .with("contact_seconds", s.timing.contact_seconds)
        .with("exchange_seconds", s.timing.exchange_seconds)
        .with("output_seconds", s.timing.output_seconds)
        .with("setup_seconds", s.timing.setup_seconds)
        .with("loop_seconds", s.timing.loop_seconds)
        .with("fluid_particles", s.fluid_particles as f64)
        .with("wall_particles", s.wall_particles as f64)
        .with("mean_pressure_final", s.mean_pressure_final)
        .with("p_isothermal", s.p_isothermal)
        .with("p_adiabatic", s.p_adiabatic)
        .with("energy_drift", s.energy_drift)
        .with("mass_error", mass_err)
        .with("leaked_particles", s.leaked_particles as f64)
        .with("collisions", s.collisions as f64)
        .with("unresolved_crossings", s.unresolved_crossings as f64)
        .with("fluid_substeps_max", s.fluid_substeps_max as f64)
        .with("self_contacts_max", s.self_contacts_max as f64)
        .with("self_contact_closest", s.self_contact_closest)
        .with("max_penetration", s.max_penetration)
        .with("stable_dt_fluid", s.stable_dt_fluid)
        .with("stable_dt_structure", s.stable_dt_structure)
        .with("stable_dt_penalty", s.stable_dt_penalty)
        .with("particle_mass", scene.derived().particle_mass)
        .with("penalty", scene.contact.penalty);
    if s.status == "ok" && !s.mean_pressure_final.is_finite() {
        o.status = "unstable".into();
        o.message = "non-finite mean pressure at the end".into();
    }
    if c.scene == "free-expansion" && s.status == "ok" {
        let late = crate::history::late_mean(&out.join("history.csv"), "pressure_thermodynamic")
            .unwrap_or(s.mean_pressure_final);
        o.error = Some((late - s.p_isothermal).abs() / s.p_isothermal);
    }
    Ok(o)
}

/// The paper tank at rest with a disturbed lattice, run isolated for `steps` steps:
/// `param` > 0 jitters every particle uniformly by ±param·dx per axis; `param` < 0 clumps the
/// lattice: neighbouring pairs along x are pulled together by |param|·dx (each moves half).
/// Error: the largest speed over the sound speed at the end (a rest state stays at rest).
pub fn jitter(c: &Config) -> Outcome {
    let metric = "max speed / sound speed after the run (disturbed rest lattice)";
    let integ = integrator(if c.integrator == "-" {
        "rk4"
    } else {
        &c.integrator
    })
    .unwrap_or(Integrator::Rk4);
    // `kernel` and the override `h_dx=<h/dx>` (default the paper's cubic spline at 1.2 dx).
    let k = match c.kernel.as_str() {
        "-" => Ok(KernelKind::CubicSpline),
        name => kernel(name),
    };
    let h_dx = c
        .overrides
        .iter()
        .find_map(|o| o.strip_prefix("h_dx=").map(|v| v.parse::<f64>()))
        .unwrap_or(Ok(1.2));
    let (k, h_dx) = match (k, h_dx) {
        (Ok(k), Ok(h)) if (1.0..=4.0).contains(&h) => (k, h),
        (Err(e), _) => return Outcome::failed("failed", e, metric),
        _ => {
            return Outcome::failed(
                "failed",
                "override h_dx: allowed a number in [1, 4]".to_string(),
                metric,
            )
        }
    };
    let mut setup = fv::rest_tank(integ, k, h_dx);
    let dx = 4.501e-3;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let n = 6usize;
    for (i, q) in setup.particles.iter_mut().enumerate() {
        if c.param > 0.0 {
            for k in 0..3 {
                q.position[k] += c.param * dx * fv::rest::noise_pub(&mut state);
            }
        } else if c.param < 0.0 {
            // cubic_lattice orders x fastest: index i has x index i % n.
            let ix = i % n;
            let sign = if ix % 2 == 0 { 1.0 } else { -1.0 };
            q.position[0] += sign * 0.5 * c.param.abs() * dx;
        }
    }
    if c.dt > 0.0 {
        setup.dt = c.dt;
    }
    // `cfl_multiple=k`: dt = k × the fluid's predicted stable step at the preset's courant
    // number, then courant 1 and no sub-cycling, so that the step really is k × predicted.
    let mut predicted = f64::NAN;
    for o in &c.overrides {
        if let Some(k) = o
            .strip_prefix("cfl_multiple=")
            .and_then(|v| v.parse::<f64>().ok())
        {
            match fluid::solver::Solver::new(&setup) {
                Ok(s) => predicted = s.stable_dt(),
                Err(e) => return Outcome::failed("failed", e, metric),
            }
            setup.dt = k * predicted;
            setup.scheme.courant = 1.0;
            setup.max_substeps = 1;
        }
    }
    let steps = if c.steps > 0 { c.steps } else { 2000 };
    let cs = (1.4f64 * 0.4 * setup.particles[0].internal_energy).sqrt();
    let dt = setup.dt;
    match fv::run_isolated(&setup, steps, |_| true) {
        Ok(run) => {
            let v = run
                .solver
                .run
                .cur
                .v
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .fold(0.0, f64::max);
            let finite = run
                .solver
                .run
                .cur
                .x
                .iter()
                .all(|x| x.iter().all(|c| c.is_finite()));
            let mut o = Outcome {
                dt,
                ..Outcome::ok(v / cs, metric, run.wall_seconds)
            }
            .with("steps", run.steps as f64)
            .with("stable_dt_fluid_predicted", predicted);
            if !finite || !v.is_finite() {
                o.status = "unstable".into();
                o.message = "non-finite particle state".into();
                o.error = None;
            }
            o
        }
        Err(e) => Outcome {
            dt,
            ..Outcome::failed("unstable", e.to_string(), metric)
        }
        .with("stable_dt_fluid_predicted", predicted),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_throughput_case_counts_every_particle_of_the_box() {
        for h_mode in ["fixed", "variable"] {
            let c = Config::new("throughput", "throughput", "t").with(|c| {
                c.resolution = 8;
                c.steps = 2;
                c.h_mode = h_mode.into();
                c.integrator = "leapfrog".into();
                c.param = 1.0;
            });
            let o = run_config(&c);
            assert_eq!(o.status, "ok", "{}", o.message);
            assert_eq!(o.get("particles"), 512.0);
            let rate = o.get("updates_per_s");
            let per_eval = o.get("seconds_per_evaluation");
            assert!(rate > 0.0 && (rate * per_eval - 512.0).abs() < 1e-6 * 512.0);
        }
        let bad = Config::new("throughput", "throughput", "t").with(|c| c.h_mode = "nope".into());
        assert_eq!(run_config(&bad).status, "failed");
    }
}
