//! The configurations of each bench case, quick (CI, about a minute in all) and full.
//!
//! The time comparisons (`skip`, `overhead`, `throughput`) and `dead-peer` repeat every
//! configuration, interleaved with the other configurations of the case ([`TIMED`] a side in
//! full, [`TIMED_QUICK`] quick: the fewest that resolve a difference, see
//! [`super::spread`]); the accuracy sweeps run each configuration once (their rows differ in
//! error, which does not vary from run to run, and in times over decades).

use super::config::Config;

/// Repeats of a timed configuration in the full sweep.
pub const TIMED: u32 = 9;
/// Repeats of a timed configuration with `--quick`.
pub const TIMED_QUICK: u32 = super::spread::MIN_RESOLVING as u32;

fn timed(quick: bool) -> u32 {
    if quick {
        TIMED_QUICK
    } else {
        TIMED
    }
}

/// Bench cases in the order they run.
pub const CASES: &[(&str, &str)] = &[
    ("sod-1d", "1-D Sod shock tube, L1 density error vs exact Riemann: resolution, dt, integrator, kernel, viscosity"),
    ("sod-3d", "Sod in a walled 3-D duct: resolution, integrator, kernel"),
    ("acoustic", "standing acoustic wave, frequency error: resolution, dt, integrator, kernel, h mode"),
    ("free-expansion", "Joule expansion into the rigid tube vs p0 V0/V1: resolution, integrator, membrane boundary"),
    ("cylinder-inflation", "closed-end tube under pressure vs thin-shell Δr: mesh resolution"),
    ("penalty-bounce", "particle rebound off a penalty patch, energy error: dt, integrator"),
    ("paper", "the paper scene vs its own finest run (+ energy, mass): dt, integrator, kernel, h mode, viscosity, boundary, exchange mode, resolution"),
    ("pressure", "the paper scene at 100× its tank pressure with the default numerics vs its own finest run: coupling steps from 0.125 to 1 µs"),
    ("skip", "saving of each optional stage of the run plan (energy equation, wall layers, structure, boundary, output)"),
    ("overhead", "co-simulation overhead: three processes vs in-process, small (paper) and large (20³ tank) run"),
    ("dead-peer", "three-process paper run: seconds from a participant's death (SIGKILL of fluid-proc, of struct-proc) or stop (SIGSTOP of fluid-proc, found by a 1 s step deadline) to the coupler's exit, which must report it and leave nothing in /dev/shm"),
    ("throughput", "SPH particle updates per second (one density + one force evaluation each) in a periodic 3-D box of 10⁵ particles (quick: 8000): scheme (paper / improved), threads (1 / 2)"),
];

pub fn case_names() -> Vec<&'static str> {
    CASES.iter().map(|c| c.0).collect()
}

/// All configurations of `case`.
pub fn configs(case: &str, quick: bool) -> Vec<Config> {
    match case {
        "sod-1d" | "sod-3d" => sod(case, quick),
        "acoustic" => acoustic(quick),
        "free-expansion" => free_expansion(quick),
        "cylinder-inflation" => cylinder(quick),
        "penalty-bounce" => bounce(quick),
        "paper" => paper(quick),
        "pressure" => pressure(quick),
        "skip" => skip(quick),
        "overhead" => overhead(quick),
        "throughput" => throughput(quick),
        "dead-peer" => dead_peer(quick),
        _ => Vec::new(),
    }
}

fn sod(case: &str, quick: bool) -> Vec<Config> {
    let mk = |integ: &str, kern: &str, visc: &str, n: u64, steps_factor: f64, tag: &str| {
        let steps = if steps_factor == 1.0 {
            0
        } else {
            (((n * 5 / 2).max(200)) as f64 * steps_factor) as u64
        };
        Config::new(
            case,
            case,
            &format!("{case} {integ} {kern} visc={visc}{tag}"),
        )
        .with(|c| {
            c.resolution = n;
            c.integrator = integ.into();
            c.kernel = kern.into();
            c.h_mode = "variable".into();
            c.viscosity = visc.into();
            c.steps = steps;
        })
    };
    let mut v = Vec::new();
    let one_d = case == "sod-1d";
    let base: &[u64] = match (one_d, quick) {
        (true, true) => &[80, 160, 320],
        (true, false) => &[80, 160, 320, 640, 1280],
        (false, true) => &[40],
        (false, false) => &[40, 60, 100, 160],
    };
    for &n in base {
        v.push(mk("leapfrog", "cubic-spline", "mm", n, 1.0, ""));
    }
    let mid = if one_d { 160 } else { 40 };
    let alt: &[u64] = match (one_d, quick) {
        // rk4 in 3-D costs 4× leapfrog for the same error: the full sweep shows it.
        (true, true) => &[mid],
        (false, true) => &[],
        (true, false) => &[80, 160, 320, 640],
        (false, false) => &[40, 60],
    };
    for &n in alt {
        v.push(mk("rk4", "cubic-spline", "mm", n, 1.0, ""));
        if !quick || one_d {
            v.push(mk("leapfrog", "wendland-c2", "mm", n, 1.0, ""));
        }
    }
    if !quick {
        let ns: &[u64] = if one_d { &[160, 640] } else { &[60] };
        for &n in ns {
            v.push(mk("leapfrog", "cubic-spline", "balsara", n, 1.0, ""));
            v.push(mk("leapfrog", "cubic-spline", "constant", n, 1.0, ""));
            v.push(mk("leapfrog", "cubic-spline", "mm", n, 2.0, " dt/2"));
            v.push(mk("leapfrog", "cubic-spline", "mm", n, 0.5, " dt×2"));
        }
        v.push(mk("leapfrog", "cubic-spline", "none", mid, 1.0, ""));
    }
    v
}

fn acoustic(quick: bool) -> Vec<Config> {
    let mk = |integ: &str, kern: &str, h: &str, n: u64, spp_factor: u64, tag: &str| {
        Config::new(
            "acoustic",
            "acoustic",
            &format!("acoustic {integ} {kern} h={h}{tag}"),
        )
        .with(|c| {
            c.resolution = n;
            c.integrator = integ.into();
            c.kernel = kern.into();
            c.h_mode = h.into();
            c.viscosity = "none".into();
            c.steps = if spp_factor == 6 { 0 } else { spp_factor * n };
        })
    };
    let mut v = Vec::new();
    let base: &[u64] = if quick {
        &[100, 200]
    } else {
        &[50, 100, 200, 400]
    };
    for &n in base {
        v.push(mk("rk4", "cubic-spline", "fixed", n, 6, ""));
    }
    let alt: &[u64] = if quick { &[100] } else { &[100, 200, 400] };
    for &n in alt {
        v.push(mk("leapfrog", "cubic-spline", "fixed", n, 6, ""));
    }
    if !quick {
        for n in [100, 200] {
            v.push(mk("rk4", "cubic-spline", "variable", n, 6, ""));
            v.push(mk("rk4", "wendland-c2", "fixed", n, 6, ""));
            v.push(mk("rk4", "cubic-spline", "fixed", n, 3, " dt×2"));
            v.push(mk("leapfrog", "cubic-spline", "fixed", n, 3, " dt×2"));
        }
    }
    v
}

fn scene_labels(c: &mut Config, sc: &str) {
    let (integ, kern, h, visc, bnd) = match sc {
        // The shipped paper scene has the Morris–Monaghan switch (see its scene file).
        "paper" => ("rk4", "cubic-spline", "fixed", "mm", "none"),
        _ => ("rk4", "cubic-spline", "variable", "mm", "mirror"),
    };
    c.integrator = integ.into();
    c.kernel = kern.into();
    c.h_mode = h.into();
    c.viscosity = visc.into();
    c.boundary = bnd.into();
    for o in c.overrides.clone() {
        let (k, v) = o.split_once('=').unwrap_or((&o, ""));
        let v = v.trim_matches('"').to_string();
        match k {
            "sph.integrator" => c.integrator = v,
            "sph.kernel" => c.kernel = v,
            "sph.smoothing" => c.h_mode = v,
            "sph.viscosity_switch" => {
                c.viscosity = match v.as_str() {
                    "morris-monaghan" => "mm".into(),
                    o => o.into(),
                }
            }
            "sph.membrane_boundary" => c.boundary = v,
            "tank.particles_per_edge" => c.resolution = v.parse().unwrap_or(6),
            _ => {}
        }
    }
}

fn scene_cfg(
    case: &str,
    label: &str,
    sc: &str,
    overrides: &[&str],
    dt: f64,
    t_end: f64,
    mode: &str,
) -> Config {
    let mut c = Config::scene(case, label, sc, overrides);
    c.resolution = 6;
    c.dt = dt;
    c.steps = (t_end / dt).round() as u64;
    c.mode = mode.into();
    scene_labels(&mut c, sc);
    c
}

fn free_expansion(quick: bool) -> Vec<Config> {
    let t_end = if quick { 0.1e-3 } else { 3e-3 };
    let fe = |label: &str, ov: &[&str], dt: f64| {
        let mut c = scene_cfg(
            "free-expansion",
            label,
            "free-expansion",
            ov,
            dt,
            t_end,
            "in-process",
        );
        // The scene's tank is 8³ unless an override says otherwise (the csv's resolution).
        c.resolution = ov
            .iter()
            .find_map(|o| o.strip_prefix("tank.particles_per_edge="))
            .and_then(|n| n.parse().ok())
            .unwrap_or(8);
        c
    };
    let mut v = vec![fe("free-expansion paper+switch", &[], 1e-6)];
    if !quick {
        for n in ["6", "10"] {
            v.push(fe(
                "free-expansion paper+switch",
                &[&format!("tank.particles_per_edge={n}")],
                1e-6,
            ));
        }
        v.push(fe("free-expansion paper+switch", &[], 2e-6));
        v.push(fe(
            "free-expansion leapfrog",
            &["sph.integrator=\"leapfrog\""],
            1e-6,
        ));
        v.push(fe(
            "free-expansion leapfrog",
            &["sph.integrator=\"leapfrog\""],
            0.5e-6,
        ));
        v.push(fe(
            "free-expansion improved",
            &[
                "sph.smoothing=\"variable\"",
                "sph.density=\"summation\"",
                "sph.conductivity=0.5",
                "sph.membrane_boundary=\"mirror\"",
            ],
            1e-6,
        ));
        v.push(fe(
            "free-expansion wendland",
            &["sph.kernel=\"wendland-c2\""],
            1e-6,
        ));
    }
    v
}

fn cylinder(quick: bool) -> Vec<Config> {
    let ns: &[u64] = if quick { &[12, 16] } else { &[12, 16, 24, 32] };
    ns.iter()
        .map(|&n| {
            Config::new(
                "cylinder-inflation",
                "cylinder-inflation",
                "cylinder CST wrinkling",
            )
            .with(|c| {
                c.resolution = n;
            })
        })
        .collect()
}

fn bounce(quick: bool) -> Vec<Config> {
    let dts: &[f64] = if quick {
        &[0.2e-6, 0.4e-6, 1e-6]
    } else {
        &[0.05e-6, 0.1e-6, 0.2e-6, 0.4e-6, 0.8e-6, 1e-6, 2e-6, 4e-6]
    };
    let mut v = Vec::new();
    for integ in ["verlet", "kick", "held-force"] {
        for &dt in dts {
            v.push(
                Config::new(
                    "penalty-bounce",
                    "penalty-bounce",
                    &format!("bounce {integ}"),
                )
                .with(|c| {
                    c.integrator = integ.into();
                    c.dt = dt;
                    c.param = 100.0;
                    // Steps per contact π√(m/ε)/dt.
                    let t = std::f64::consts::PI
                        * (crate::contact::verification::PAPER_MASS
                            / crate::contact::verification::PAPER_PENALTY)
                            .sqrt();
                    c.resolution = (t / dt).round() as u64;
                }),
            );
        }
    }
    v
}

/// The paper scene: the first configuration is the reference (finest time step, RK4, the
/// paper's options); every other's error is its final mean pressure's relative difference.
fn paper(quick: bool) -> Vec<Config> {
    let t_end = if quick { 0.2e-3 } else { 10e-3 };
    let p = |label: &str, ov: &[&str], dt: f64, mode: &str| {
        scene_cfg("paper", label, "paper", ov, dt, t_end, mode)
    };
    let mut v = vec![if quick {
        p("paper reference (dt 0.5 µs)", &[], 0.5e-6, "in-process")
    } else {
        p("paper reference (dt 0.25 µs)", &[], 0.25e-6, "in-process")
    }];
    let dts: &[f64] = if quick {
        &[1e-6, 2e-6]
    } else {
        &[0.5e-6, 1e-6, 2e-6, 4e-6]
    };
    for &dt in dts {
        v.push(p("paper rk4", &[], dt, "in-process"));
    }
    let lf: &[f64] = if quick {
        &[1e-6]
    } else {
        &[0.5e-6, 1e-6, 2e-6]
    };
    for &dt in lf {
        v.push(p(
            "paper leapfrog",
            &["sph.integrator=\"leapfrog\""],
            dt,
            "in-process",
        ));
    }
    v.push(p("paper processes", &[], 1e-6, "processes"));
    if !quick {
        v.push(p(
            "paper wendland",
            &["sph.kernel=\"wendland-c2\""],
            1e-6,
            "in-process",
        ));
        v.push(p(
            "paper variable h",
            &["sph.smoothing=\"variable\"", "sph.density=\"summation\""],
            1e-6,
            "in-process",
        ));
        v.push(p(
            "paper inviscid (the paper's choice)",
            &["sph.viscosity_alpha=0.0", "sph.viscosity_switch=\"none\""],
            1e-6,
            "in-process",
        ));
        v.push(p(
            "paper mirror",
            &["sph.membrane_boundary=\"mirror\""],
            1e-6,
            "in-process",
        ));
        v.push(p(
            "paper 8³",
            &["tank.particles_per_edge=8"],
            1e-6,
            "in-process",
        ));
        v.push(
            p("paper improved scene", &[], 1e-6, "in-process").with(|c| {
                c.scene = "improved".into();
                scene_labels(c, "improved");
            }),
        );
    }
    v
}

/// The paper scene at 100× its tank pressure with the default numerics, at coupling steps
/// halving from 1 µs (the derived penalty follows each step), each against the first (the
/// finest) by the final mean pressure; the energy drift is in the row too.
fn pressure(quick: bool) -> Vec<Config> {
    let t_end = if quick { 0.1e-3 } else { 3e-3 };
    let base = [format!("gas.pressure={:e}", 1e7)];
    let base_refs: Vec<&str> = base.iter().map(|o| o.as_str()).collect();
    let run = |label: &str, dt: f64| {
        scene_cfg(
            "pressure",
            label,
            "paper",
            &base_refs,
            dt,
            t_end,
            "in-process",
        )
    };
    let dts: &[f64] = if quick {
        &[0.5e-6, 1e-6]
    } else {
        &[0.125e-6, 0.25e-6, 0.5e-6, 1e-6]
    };
    dts.iter()
        .enumerate()
        .map(|(k, &dt)| {
            run(
                if k == 0 {
                    "pressure 100× reference (finest dt)"
                } else {
                    "pressure 100× dt"
                },
                dt,
            )
        })
        .collect()
}

/// Pairs of runs of the paper scene that differ in one optional stage; the first is the
/// baseline (the paper scene as shipped, no visual output).
fn skip(quick: bool) -> Vec<Config> {
    let steps = if quick { 100 } else { 10_000 };
    let s = |label: &str, ov: &[&str]| {
        let mut c = scene_cfg(
            "skip",
            label,
            "paper",
            ov,
            1e-6,
            steps as f64 * 1e-6,
            "in-process",
        );
        c.steps = steps;
        c.repeats = timed(quick);
        c
    };
    let mut v = vec![
        s("baseline (paper, history every 10, no visual)", &[]),
        s(
            "energy equation off (isothermal)",
            &["sph.energy_equation=false"],
        ),
        s(
            "wall layers 2 (3rd layer unreachable at h=1.2dx)",
            &["tank.wall_layers=2"],
        ),
        s(
            "h_factor 1.7, wall layers 3 (3rd reachable)",
            &["sph.h_factor=1.7"],
        ),
        s(
            "h_factor 1.7, wall layers 2",
            &["sph.h_factor=1.7", "tank.wall_layers=2"],
        ),
        s(
            "no membrane (tube.enabled=false, no structure process)",
            &["tube.enabled=false"],
        ),
        s(
            "fluid membrane boundary mirror",
            &["sph.membrane_boundary=\"mirror\""],
        ),
        s(
            "contact search over every particle (no membrane box)",
            &["contact.restrict_to_membrane_box=false"],
        ),
        s(
            "film self-contact 1.5 mm (an added stage, off in the paper scene)",
            &["film.self_contact=1.5e-3"],
        ),
        s("history every step", &["run.history_every=1"]),
        s("visual output on (VTK every 500, plots)", &[]).with(|c| c.visual = true),
        s("fluid single-threaded (sph.threads=1)", &["sph.threads=1"]),
    ];
    if !quick {
        v.push(s("history every 100", &["run.history_every=100"]));
        v.push(s("visual output, VTK every 50", &["run.vtk_every=50"]).with(|c| c.visual = true));
    }
    v
}

/// Processes vs in-process, for a small (paper) and a large (20³ tank) run.
fn overhead(quick: bool) -> Vec<Config> {
    let (steps_small, n_large, steps_large) = if quick {
        (200, 10, 30)
    } else {
        (10_000, 20, 300)
    };
    let mut v = Vec::new();
    for mode in ["in-process", "processes"] {
        let mut c = scene_cfg(
            "overhead",
            &format!("small paper {mode}"),
            "paper",
            &[],
            1e-6,
            1.0,
            mode,
        );
        c.steps = steps_small;
        c.repeats = timed(quick);
        v.push(c);
    }
    let ppe = format!("tank.particles_per_edge={n_large}");
    for mode in ["in-process", "processes"] {
        let mut c = scene_cfg(
            "overhead",
            &format!("large {n_large}³ tank {mode}"),
            "paper",
            &[ppe.as_str()],
            1e-6,
            1.0,
            mode,
        );
        c.steps = steps_large;
        c.repeats = timed(quick);
        v.push(c);
    }
    v
}

/// The gas solver's throughput: n³ periodic box (46³ = 97 336, quick 20³), evaluations timed
/// in the worker; h mode "fixed" is the paper scheme (its pair lists kept, as between two
/// builds; "fixed-fresh-lists" builds them at every evaluation), "variable" the improved one.
fn throughput(quick: bool) -> Vec<Config> {
    let (n, reps) = if quick { (20, 3) } else { (46, 10) };
    let mut v = Vec::new();
    for (scheme, h_mode) in [
        ("paper", "fixed"),
        ("paper, lists built afresh", "fixed-fresh-lists"),
        ("improved", "variable"),
    ] {
        for threads in [1.0, 2.0] {
            v.push(
                Config::new(
                    "throughput",
                    "throughput",
                    &format!("{scheme}, {threads} thread(s)"),
                )
                .with(|c| {
                    c.resolution = n;
                    c.steps = reps;
                    c.h_mode = h_mode.into();
                    c.integrator = "leapfrog".into();
                    c.kernel = "cubic-spline".into();
                    c.param = threads;
                    c.repeats = timed(quick);
                }),
            );
        }
    }
    v
}

/// A participant killed or stopped mid-run, three processes (see [`super::fault`]): the
/// latency figures carry their spread over the repeats (3 quick: nothing is compared).
fn dead_peer(quick: bool) -> Vec<Config> {
    ["kill-fluid", "kill-structure", "stop-fluid"]
        .iter()
        .map(|f| {
            Config::new("dead-peer", "dead-peer", &format!("dead peer: {f}")).with(|c| {
                c.fault = f.to_string();
                c.mode = "processes".into();
                c.resolution = 6;
                c.repeats = if quick { 3 } else { 10 };
            })
        })
        .collect()
}
