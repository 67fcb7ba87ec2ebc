//! `coupler`: runs the co-simulation (see `coupler --help`).

use clap::{Parser, Subcommand};
use coupler::run::{self, InProcessLauncher, Mode, RunOptions};
use coupler::scene::{self, Scene};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "coupler",
    version,
    about = "Fluid–structure co-simulation of an inflatable tube deploying in space: SPH gas, membrane FEM, penalty contact, three processes over iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (default: the paper's tank-and-tube example, built in).
    Run {
        /// Scene file (TOML), or the name of a shipped scene where no such file exists
        /// (`coupler scene NAME` prints it to start from).
        scene: Option<PathBuf>,
        /// Output folder (default: a new folder runs/<scene>-<timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Number of steps in all (overrides run.steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Structure solver command speaking the exchange protocol (overrides [structure]).
        /// A bare program name is looked up next to `coupler`, then on PATH.
        #[arg(long)]
        structure: Option<String>,
        /// Drive the same solver libraries inside the coupler, without IPC (bit-identical).
        #[arg(long)]
        in_process: bool,
        /// Write a checkpoint every K steps (for `coupler resume`).
        #[arg(long, value_name = "K")]
        checkpoint_every: Option<u64>,
        /// Validate the scene and print the run plan without running.
        #[arg(long)]
        check: bool,
        /// No VTK frames and no plots (summary.json and history.csv only).
        #[arg(long)]
        no_visual: bool,
        /// Deadline for one step of a participant, in seconds.
        #[arg(long, default_value_t = 30.0)]
        step_timeout: f64,
    },
    /// Print a shipped scene as TOML (the default without NAME), or the reference of every key.
    Scene {
        /// One of: paper, improved, paper-inviscid, free-expansion, tube-gas, thin-film,
        /// high-pressure.
        name: Option<String>,
        /// Print the reference of every scene key as Markdown (docs/scene-reference.md).
        #[arg(long, conflicts_with = "name")]
        reference: bool,
    },
    /// Run the verification cases of docs/verification.md and write DIR/verify.json.
    Verify {
        /// Smaller cases, about a minute in all (same tolerances).
        #[arg(long)]
        quick: bool,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measure run time against error over resolutions, time steps and model options; writes
    /// DIR/bench.csv and the time-vs-error plot DIR/bench.png.
    #[command(after_help = coupler::bench::help())]
    Bench {
        /// Cases to run (default: all; listed below).
        cases: Vec<String>,
        /// A few points per case, about a minute in all (for CI).
        #[arg(long)]
        quick: bool,
        /// Output folder (default: a new folder runs/bench-<timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wall-clock budget of one run in seconds (default 120 with --quick, 900 without).
        #[arg(long)]
        budget: Option<f64>,
    },
    /// Drive scenes toward instability (pressure ratio, dt/CFL, penalty stiffness, lattices,
    /// long runs, films); writes DIR/stress.json with the stable envelope found.
    #[command(after_help = coupler::stress::help(), args_conflicts_with_subcommands = true)]
    Stress {
        #[command(subcommand)]
        family: Option<StressCommand>,
        /// Axes to run (default: all; listed below).
        axes: Vec<String>,
        /// Fewer values per axis and shorter runs, about a minute in all (for CI).
        #[arg(long)]
        quick: bool,
        /// Output folder (default: a new folder runs/stress-<timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wall-clock budget of one run in seconds (default 60 with --quick, 600 without;
        /// long runs get at least 2 ms per step).
        #[arg(long)]
        budget: Option<f64>,
    },
    /// Runs one bench/stress configuration (JSON) and prints its outcome (internal).
    #[command(hide = true)]
    BenchWorker { config: String },
    /// A 1-D shock tube through the gas solver against the exact Riemann solution: writes
    /// DIR/riemann.csv (x,rho,u,p,e,m,h per particle), DIR/riemann.png, DIR/exact.csv and
    /// DIR/riemann.json with the L1 errors, which it also prints.
    #[command(after_help = coupler::riemann::help())]
    Riemann(RiemannArgs),
    /// Continue the run in DIR from its last checkpoint, up to N steps in all.
    Resume {
        dir: PathBuf,
        #[arg(long)]
        steps: Option<u64>,
    },
}

#[derive(Subcommand)]
enum StressCommand {
    /// Run N scenes drawn from the scene family (Latin hypercube, seeded) with the default
    /// numerics, each in its own child process; writes DIR/stress-family.json and
    /// DIR/stress-family.md and prints the pass table.
    #[command(after_help = coupler::stress::family::help())]
    Family(FamilyArgs),
}

#[derive(clap::Args)]
struct FamilyArgs {
    /// Scenes to draw.
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    samples: u64,
    /// Seed of the sampler: the same seed and N give the same scenes on any machine.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Run each scene for at most K steps (default: its own, 10 ms simulated).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    steps: Option<u64>,
    /// 4 scenes of at most 2000 steps (for CI).
    #[arg(long, conflicts_with_all = ["samples", "steps"])]
    quick: bool,
    /// Output folder (default: a new folder runs/stress-family-<timestamp>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Wall-clock budget of one scene in seconds (default: 120 s + 50 µs per particle and
    /// step, about ten times what a scene costs).
    #[arg(long, value_name = "SECONDS")]
    budget: Option<f64>,
    /// Scenes run at once (each a child process; the wall times then share the cores).
    #[arg(long, value_name = "J", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
    jobs: u64,
    /// Exit with status 1 when fewer than this fraction of the scenes pass (0 to 1).
    #[arg(long, value_name = "P")]
    require: Option<f64>,
    /// Print the tables as Markdown (as DIR/stress-family.md) instead of aligned text.
    #[arg(long)]
    markdown: bool,
}

#[derive(clap::Args)]
struct RiemannArgs {
    /// A preset (listed below); without one and without --left/--right: sod.
    preset: Option<String>,
    /// Left state ρ,u,p (density, velocity, pressure; ρ, p > 0), e.g. --left 1,0,1.
    #[arg(long, value_name = "ρ,u,p", allow_hyphen_values = true, value_parser = coupler::riemann::parse_state)]
    left: Option<[f64; 3]>,
    /// Right state ρ,u,p.
    #[arg(long, value_name = "ρ,u,p", allow_hyphen_values = true, value_parser = coupler::riemann::parse_state)]
    right: Option<[f64; 3]>,
    /// Ratio of specific heats γ (> 1; default the preset's, else 1.4).
    #[arg(long, value_name = "G")]
    gamma: Option<f64>,
    /// End time (default the preset's; for other states the time at which the fastest front
    /// is 0.35 from the diaphragm).
    #[arg(long, value_name = "T")]
    t: Option<f64>,
    /// The gas between the walls, A < 0 < B (the diaphragm is at 0); default: the preset's, or
    /// wide enough that the walls do not disturb the window by t.
    #[arg(long, value_name = "A,B", allow_hyphen_values = true, value_parser = coupler::riemann::parse_range)]
    domain: Option<(f64, f64)>,
    /// Where the errors are measured (default the preset's; with --domain its inner 80 %).
    #[arg(long, value_name = "A,B", allow_hyphen_values = true, value_parser = coupler::riemann::parse_range)]
    window: Option<(f64, f64)>,
    /// Particles in all (equal masses; default the preset's).
    #[arg(long, value_name = "N")]
    particles: Option<usize>,
    /// default (the default gas scheme), improved (the `improved` scene's) or paper.
    #[arg(long, value_name = "S", default_value = "default")]
    scheme: String,
    /// The default scheme's smoothing length factor η (h = η m/ρ).
    #[arg(long)]
    eta: Option<f64>,
    /// The default scheme's artificial conductivity α_u.
    #[arg(long)]
    conductivity: Option<f64>,
    /// The default scheme's floor of the viscosity switch.
    #[arg(long)]
    alpha_min: Option<f64>,
    /// The default scheme's decay constant of the viscosity switch.
    #[arg(long)]
    decay: Option<f64>,
    /// Output folder (default: a new folder runs/riemann-<preset>-<timestamp>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run the parameter scan of the default scheme over the shock-tube family instead: prints
    /// the Markdown of docs/gas-scheme.md, writes DIR/scan.csv.
    #[arg(long)]
    scan: bool,
}

/// For the commands that only print (`scene`, `run --check`): a reader that closes the pipe
/// early (`coupler scene | head`) ends the process quietly, as it does any Unix filter, instead
/// of a panic on the failed write (Rust ignores SIGPIPE by default). Not for runs: they have
/// children and a summary to write.
fn quiet_on_closed_stdout() {
    // SAFETY: restores the default disposition of one signal before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    install_signal_handlers();
    match cli.command {
        Command::Scene { name, reference } => {
            quiet_on_closed_stdout();
            if reference {
                print!("{}", coupler::scene_reference::markdown());
                return ExitCode::SUCCESS;
            }
            let name = name.unwrap_or_else(|| scene::SHIPPED[0].0.to_string());
            match scene::shipped(&name) {
                Some(src) => {
                    print!("{src}");
                    ExitCode::SUCCESS
                }
                None => {
                    let names: Vec<&str> = scene::SHIPPED.iter().map(|(n, _)| *n).collect();
                    eprintln!(
                        "coupler: no shipped scene '{name}'; choose one of {}",
                        names.join(", ")
                    );
                    ExitCode::from(2)
                }
            }
        }
        Command::Run {
            scene,
            out,
            steps,
            structure,
            in_process,
            checkpoint_every,
            check,
            no_visual,
            step_timeout,
        } => {
            let (src, file) = match &scene {
                Some(p) => match std::fs::read_to_string(p) {
                    Ok(s) => (s, p.display().to_string()),
                    // A file wins; otherwise a shipped scene of that name.
                    Err(_) if !p.exists() && scene::shipped(&p.to_string_lossy()).is_some() => {
                        let name = p.to_string_lossy();
                        (
                            scene::shipped(&name).unwrap_or_default().to_string(),
                            format!("<shipped scene {name}>"),
                        )
                    }
                    Err(e) => {
                        let names: Vec<&str> = scene::SHIPPED.iter().map(|(n, _)| *n).collect();
                        eprintln!(
                            "coupler: cannot read the scene file {}: {e} (nor is it a shipped scene: {})",
                            p.display(),
                            names.join(", ")
                        );
                        return ExitCode::from(2);
                    }
                },
                None => (
                    scene::SHIPPED[0].1.to_string(),
                    "<built-in paper scene>".to_string(),
                ),
            };
            let sc = match Scene::parse(&src, &file) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("coupler: {e}");
                    return ExitCode::from(2);
                }
            };
            if let Some(0) = checkpoint_every {
                eprintln!("coupler: --checkpoint-every must be at least 1");
                return ExitCode::from(2);
            }
            if check {
                quiet_on_closed_stdout();
                return check_scene(&sc);
            }
            if in_process {
                if let Some(cmd) = structure.as_ref().or(sc.structure.command.as_ref()) {
                    let from = if structure.is_some() {
                        "--structure"
                    } else {
                        "the scene's [structure] command"
                    };
                    eprintln!("coupler: {}", run::in_process_refusal(cmd, from));
                    return ExitCode::from(2);
                }
            }
            let mut opts = RunOptions::new(out.unwrap_or_else(|| default_out(&sc.name)));
            opts.steps = steps;
            opts.mode = if in_process {
                Mode::InProcess
            } else {
                Mode::Processes
            };
            opts.structure_command = structure;
            opts.checkpoint_every = checkpoint_every;
            opts.progress = true;
            opts.visual_output = !no_visual;
            opts.step_timeout = step_timeout;
            execute(&sc, &src, &file, &opts, None)
        }
        Command::Resume { dir, steps } => {
            let cp = match run::read_checkpoint(&dir) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("coupler: {e}");
                    return ExitCode::from(2);
                }
            };
            let sc = match Scene::parse(&cp.scene_source, &cp.scene_file) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("coupler: {e}");
                    return ExitCode::from(2);
                }
            };
            let mut opts = RunOptions::new(dir);
            opts.steps = Some(steps.unwrap_or(sc.run.steps));
            if opts.steps.unwrap() <= cp.coupler.step {
                eprintln!(
                    "coupler: the checkpoint is at step {}; --steps must be larger",
                    cp.coupler.step
                );
                return ExitCode::from(2);
            }
            opts.mode = if cp.in_process {
                Mode::InProcess
            } else {
                Mode::Processes
            };
            opts.structure_command = cp.structure_command.clone();
            opts.progress = true;
            let (src, file) = (cp.scene_source.clone(), cp.scene_file.clone());
            execute(&sc, &src, &file, &opts, Some(cp))
        }
        Command::Riemann(args) => riemann(args),
        Command::BenchWorker { config } => {
            ExitCode::from(coupler::bench::worker_main(&config) as u8)
        }
        Command::Bench {
            cases,
            quick,
            out,
            budget,
        } => {
            let Some(exe) = self_exe() else {
                return ExitCode::FAILURE;
            };
            let opts = coupler::bench::BenchOptions {
                cases,
                quick,
                out_dir: out.unwrap_or_else(|| default_out("bench")),
                exe,
                budget: std::time::Duration::from_secs_f64(budget.unwrap_or(if quick {
                    120.0
                } else {
                    900.0
                })),
            };
            match coupler::bench::run_bench(&opts) {
                Ok(_) => {
                    println!("wrote {}", opts.out_dir.join("bench.csv").display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("coupler: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Stress {
            family: Some(StressCommand::Family(a)),
            ..
        } => family(a),
        Command::Stress {
            family: None,
            axes,
            quick,
            out,
            budget,
        } => {
            let Some(exe) = self_exe() else {
                return ExitCode::FAILURE;
            };
            let opts = coupler::stress::StressOptions {
                axes,
                quick,
                out_dir: out.unwrap_or_else(|| default_out("stress")),
                exe,
                budget: std::time::Duration::from_secs_f64(budget.unwrap_or(if quick {
                    60.0
                } else {
                    600.0
                })),
            };
            match coupler::stress::run_stress(&opts) {
                Ok(_) => {
                    println!("wrote {}", opts.out_dir.join("stress.json").display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("coupler: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Verify { quick, out } => {
            let dir = out.unwrap_or_else(|| default_out("verify"));
            let cases = coupler::verify::all_cases(quick, &dir);
            if let Err(e) = coupler::verify::report(&cases, &dir) {
                eprintln!(
                    "coupler: cannot write {}: {e}",
                    dir.join("verify.json").display()
                );
                return ExitCode::FAILURE;
            }
            let failed = cases.iter().filter(|c| !c.passed).count();
            println!("{} passed, {} failed", cases.len() - failed, failed);
            println!("wrote {}", dir.join("verify.json").display());
            if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn family(a: FamilyArgs) -> ExitCode {
    use coupler::stress::family as fam;
    if let Some(p) = a.require {
        if !(0.0..=1.0).contains(&p) {
            eprintln!("coupler: --require {p}: allowed a fraction from 0 to 1");
            return ExitCode::from(2);
        }
    }
    if let Some(b) = a.budget {
        if !(b.is_finite() && b > 0.0) {
            eprintln!("coupler: --budget {b}: allowed a number of seconds > 0");
            return ExitCode::from(2);
        }
    }
    let Some(exe) = self_exe() else {
        return ExitCode::from(2);
    };
    let opts = fam::FamilyOptions {
        samples: if a.quick {
            fam::QUICK_SAMPLES
        } else {
            a.samples as usize
        },
        seed: a.seed,
        steps: if a.quick {
            Some(fam::QUICK_STEPS)
        } else {
            a.steps
        },
        quick: a.quick,
        out_dir: a.out.unwrap_or_else(|| default_out("stress-family")),
        exe,
        budget: a.budget.map(std::time::Duration::from_secs_f64),
        jobs: a.jobs as usize,
    };
    match fam::run_family(&opts) {
        Ok(results) => {
            let refs: Vec<&fam::SceneResult> = results.iter().collect();
            if a.markdown {
                print!("{}", fam::markdown(&opts, opts.samples, &refs));
            } else {
                print!("{}", fam::plain(opts.samples, &refs));
            }
            println!(
                "wrote {}",
                opts.out_dir.join("stress-family.json").display()
            );
            let passed = results.iter().filter(|r| r.passed).count();
            match a.require {
                Some(p) if (passed as f64) < p * opts.samples as f64 => {
                    eprintln!(
                        "coupler: {passed} of {} scenes passed, fewer than --require {p}",
                        opts.samples
                    );
                    ExitCode::FAILURE
                }
                _ => ExitCode::SUCCESS,
            }
        }
        Err(e) => {
            eprintln!("coupler: {e}");
            ExitCode::from(2)
        }
    }
}

fn riemann(a: RiemannArgs) -> ExitCode {
    use coupler::riemann as rm;
    let mut params = fluid::gas_scheme::GasParams::default();
    if let Some(v) = a.eta {
        params.eta = v;
    }
    if let Some(v) = a.conductivity {
        params.conductivity = v;
    }
    if let Some(v) = a.alpha_min {
        params.alpha_min = v;
    }
    if let Some(v) = a.decay {
        params.decay = v;
    }
    if a.scan {
        let dir = a.out.unwrap_or_else(|| default_out("riemann-scan"));
        let grid = rm::scan::Grid::default();
        let scan = match rm::scan::scan(&grid, |k, n| eprint!("\rscan: {k}/{n} settings")) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("coupler: {e}");
                return ExitCode::from(2);
            }
        };
        eprintln!();
        let written = std::fs::create_dir_all(&dir).and_then(|_| {
            let mut w = coupler::output::csv::CsvWriter::create(
                &dir.join("scan.csv"),
                &[
                    "eta",
                    "conductivity",
                    "alpha_min",
                    "decay",
                    "problem",
                    "error_rho",
                    "ratio",
                    "seconds",
                ],
            )?;
            for row in rm::scan::csv_rows(&scan) {
                let cells: Vec<coupler::output::csv::Cell> = row
                    .iter()
                    .map(|c| coupler::output::csv::Cell::Text(c))
                    .collect();
                w.row(&cells)?;
            }
            Ok(())
        });
        if let Err(e) = written {
            eprintln!(
                "coupler: cannot write {}: {e}",
                dir.join("scan.csv").display()
            );
            return ExitCode::FAILURE;
        }
        print!("{}", rm::scan::markdown(&scan, &grid));
        eprintln!("wrote {}", dir.join("scan.csv").display());
        return ExitCode::SUCCESS;
    }
    let scheme = match rm::scheme(&a.scheme, &params) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("coupler: {e}");
            return ExitCode::from(2);
        }
    };
    let name = a.preset.clone().unwrap_or_else(|| {
        if a.left.is_some() || a.right.is_some() {
            "custom".into()
        } else {
            "sod".into()
        }
    });
    let opts = rm::RiemannOptions {
        request: fluid::shock_tube::Request {
            preset: a.preset,
            left: a.left,
            right: a.right,
            gamma: a.gamma,
            t: a.t,
            domain: a.domain,
            window: a.window,
            particles: a.particles,
        },
        scheme,
        scheme_name: a.scheme,
        out_dir: a
            .out
            .unwrap_or_else(|| default_out(&format!("riemann-{name}"))),
    };
    match rm::run(&opts) {
        Ok(report) => {
            for line in rm::summary_lines(&report, &opts) {
                println!("{line}");
            }
            if report.outcome.is_ok() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("coupler: {e}");
            ExitCode::from(2)
        }
    }
}

fn execute(
    sc: &Scene,
    src: &str,
    file: &str,
    opts: &RunOptions,
    resume: Option<run::Checkpoint>,
) -> ExitCode {
    let summary = match opts.mode {
        Mode::InProcess => run::run(sc, src, file, opts, &mut InProcessLauncher, resume),
        Mode::Processes => {
            let mut launcher = coupler::remote::ProcessLauncher::new(opts.step_timeout);
            run::run(sc, src, file, opts, &mut launcher, resume)
        }
    };
    print_summary(&summary, &opts.out_dir);
    if summary.status == "ok" {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn print_summary(s: &coupler::summary::Summary, dir: &Path) {
    println!("status       {}: {}", s.status, s.message);
    if !s.started {
        // Stopped at setup: no state was audited, there is nothing to report but the folder.
        println!("output       {}", dir.display());
        return;
    }
    println!(
        "particles    {} fluid + {} wall; membrane {} nodes, {} elements",
        s.fluid_particles, s.wall_particles, s.structure_nodes, s.structure_elements
    );
    println!(
        "pressure     mean (κ−1)U/V {:.1} kPa in V = {:.4e} m³ (adiabatic estimate {:.1} kPa, isothermal {:.1} kPa for that volume); mass-weighted mean {:.1} kPa",
        s.mean_pressure_final * 1e-3,
        s.gas_volume_final,
        s.p_adiabatic * 1e-3,
        s.p_isothermal * 1e-3,
        s.mean_pressure_mass_weighted * 1e-3
    );
    println!(
        "audit        mass {:.3e} → {:.3e} kg, energy drift {:.2e}, leaked {}, max penetration {:.3e} m",
        s.mass_initial, s.mass_final, s.energy_drift, s.leaked_particles, s.max_penetration
    );
    println!(
        "sub-steps    fluid up to {} per coupling step; {} step(s) taken again with more",
        s.fluid_substeps_max, s.fluid_retried_steps
    );
    if s.self_contacts_max > 0 {
        println!(
            "self-contact film pairs in contact up to {} at once, closest {:.3e} m",
            s.self_contacts_max, s.self_contact_closest
        );
    }
    println!(
        "time         {:.2} s wall ({} mode): fluid {:.2} s, structure {:.2} s, contact {:.3} s, exchange {:.3} s",
        s.wall_seconds,
        s.mode,
        s.timing.fluid_seconds,
        s.timing.structure_seconds,
        s.timing.contact_seconds,
        s.timing.exchange_seconds
    );
    println!("output       {}", dir.display());
}

fn check_scene(sc: &Scene) -> ExitCode {
    match coupler::build::build(sc) {
        Ok(b) => {
            let d = b.derived;
            println!("scene '{}' is valid", sc.name);
            // The tank's own particles (gas in the tube, if any, has its own line below).
            let n_tank = (sc.tank.particles_per_edge as usize)
                .pow(3)
                .min(b.fluid.particles.len());
            println!(
                "tank: edge {:.4e} m, dx {:.4e} m, {} fluid + {} wall particles, ρ0 {:.4} kg/m³, e0 {:.4e} J/kg, c0 {:.1} m/s, m {:.4e} kg",
                d.edge, d.dx, n_tank, b.fluid.walls.len(), d.density, d.internal_energy, d.sound_speed, d.particle_mass
            );
            for line in coupler::run::tube_gas_plan(sc, &b) {
                println!("{line}");
            }
            if let Some(st) = &b.structure {
                println!(
                    "tube: {} nodes, {} triangles, {} fixed; enclosed volume {:.4e} m³",
                    st.mesh.positions.len(),
                    st.mesh.triangles.len(),
                    st.mesh.fixed.len(),
                    b.tube_volume
                );
            }
            println!(
                "estimates after expansion: adiabatic {:.1} kPa, isothermal {:.1} kPa",
                b.p_adiabatic * 1e-3,
                b.p_isothermal * 1e-3
            );
            let cfl = sc.sph.courant * d.h / d.sound_speed;
            let mu = match &b.structure {
                Some(st) => coupler::contact::penalty_step::film_reduced_mass(st, d.particle_mass),
                None => d.particle_mass,
            };
            println!(
                "time steps: dt {:.3e} s; fluid CFL ({} × h/c) {:.3e} s; penalty √(μ/ε) {:.3e} s (reduced mass μ {:.3e} kg against the lightest film node)",
                sc.run.dt,
                sc.sph.courant,
                cfl,
                coupler::contact::penalty_step::stable_dt(mu, sc.contact.penalty),
                mu
            );
            for d in &sc.derivations {
                println!("{d}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("coupler: {e}");
            ExitCode::from(2)
        }
    }
}

/// This executable (it serves the `bench-worker` children).
fn self_exe() -> Option<PathBuf> {
    match std::env::current_exe() {
        Ok(p) => Some(p),
        Err(e) => {
            eprintln!("coupler: cannot locate the coupler executable for the bench workers: {e}");
            None
        }
    }
}

/// runs/<name>-<UTC timestamp>, made unique with a counter if needed.
fn default_out(name: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    let stamp = format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    );
    let base = PathBuf::from("runs").join(format!("{name}-{stamp}"));
    let mut p = base.clone();
    let mut k = 1;
    while p.exists() {
        p = PathBuf::from(format!("{}-{k}", base.display()));
        k += 1;
    }
    p
}

/// Days since 1970-01-01 → (year, month, day) (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

extern "C" fn on_signal(_: libc::c_int) {
    run::INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Ctrl-C / SIGTERM: stop cleanly at the end of the current step (outputs flushed, summary
/// written, participants shut down, shared memory removed).
fn install_signal_handlers() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}
