//! SPH throughput (PERF-NOTES): particle updates per second — one density and one force pass
//! per particle — for a 3-D periodic box of ≈10⁵ particles (h = 1.2 dx, ≈57 neighbours), with
//! the paper scheme (fixed h) and the improved one (variable h, grad-h Newton, viscosity switch,
//! conductivity); and the step time of the paper scene (216 fluid + 1512 wall particles, RK4).
//!
//! Run: `cargo bench -p fluid-proc --bench sph` (criterion, wall time; threads: 1 and rayon's
//! default, i.e. all cores).
//!
//! On a shared machine wall time measures the other jobs too. `SPH_CPU=1 cargo bench -p
//! fluid-proc --bench sph` instead runs each case a fixed number of times and reports the CPU
//! time of the process (all its threads, from /proc/self/task/*/schedstat, in ns), which does
//! not depend on the load: updates per CPU-second, and for several threads the rate the cores
//! would give if they were all ours (updates/CPU-s × threads). `SPH_CPU=N` scales the counts.
//! `SPH_SCALAR=1` runs the pair passes' scalar inner loops where the CPU has AVX-512.
//! `SPH_ONLY=threads` compares one and two threads over box sizes (where a pool stops paying).
//! The paper scheme (fixed h) keeps its pair lists while no particle moves more than half a
//! skin: re-evaluating the resting box measures evaluations between two builds; the
//! `_fresh_lists` cases (and "lists built afresh") build them at every evaluation.

use criterion::{Criterion, Throughput};
use fluid::setup::Integrator;
use fluid::solver::Solver;
use fluid::verification::energy::energy_setup;
use fluid::verification::{paper_tank, SchemeChoice};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// SPH_SCALAR=1: the pair passes' scalar inner loops; SPH_AVX2=1: the four-lane ones even on an
/// AVX-512 CPU (A/B against the widest loops the CPU has).
fn lanes_from_env() -> Option<fluid::evaluate::Lanes> {
    use fluid::evaluate::Lanes;
    let on = |k: &str| std::env::var(k).is_ok_and(|v| v == "1");
    if on("SPH_SCALAR") {
        Some(Lanes::Scalar)
    } else if on("SPH_AVX2") {
        Some(Lanes::Avx2)
    } else {
        None
    }
}

fn box_solver(choice: SchemeChoice, threads: u32) -> Solver {
    let mut setup = energy_setup(46, choice.scheme(1.2, Integrator::Leapfrog));
    setup.scheme.threads = threads;
    let mut s = Solver::new(&setup).expect("bench setup");
    s.ws.lanes = lanes_from_env();
    s
}

fn throughput(c: &mut Criterion) {
    let mut g = c.benchmark_group("particle_updates");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(2));
    for (name, choice) in [
        ("paper", SchemeChoice::Paper),
        ("improved", SchemeChoice::Improved),
    ] {
        for threads in [1u32, 0] {
            let mut s = box_solver(choice, threads);
            g.throughput(Throughput::Elements(s.run.cur.len() as u64));
            let label = format!(
                "{name}_97336_threads{}",
                if threads == 0 {
                    "all".into()
                } else {
                    threads.to_string()
                }
            );
            g.bench_function(&label, |b| b.iter(|| black_box(s.reevaluate().unwrap())));
            if matches!(choice, SchemeChoice::Paper) {
                // Fixed h keeps its pair lists while the particles stay within a skin (the
                // evaluations above, at rest); here built afresh at every evaluation.
                s.ws.fresh_lists = true;
                g.bench_function(format!("{label}_fresh_lists"), |b| {
                    b.iter(|| black_box(s.reevaluate().unwrap()))
                });
            }
        }
    }
    g.finish();
}

fn paper_scene(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_scene");
    g.sample_size(20).measurement_time(Duration::from_secs(5));
    let setup = paper_tank(Integrator::Rk4);
    let mut s = Solver::new(&setup).unwrap();
    g.bench_function("rk4_step_216_fluid_1512_wall", |b| {
        b.iter(|| black_box(s.advance(&[], &[]).unwrap()))
    });
    g.finish();
}

/// CPU time of this process so far (every thread, running time in ns).
fn cpu_ns() -> u64 {
    let mut total = 0;
    if let Ok(dir) = std::fs::read_dir("/proc/self/task") {
        for t in dir.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("schedstat")) {
                total += s
                    .split_whitespace()
                    .next()
                    .and_then(|v| v.parse::<u64>().ok())
                    .unwrap_or(0);
            }
        }
    }
    total
}

/// (CPU seconds, wall seconds) of `reps` calls of `f` after one warm-up call.
fn measure(reps: u32, mut f: impl FnMut()) -> (f64, f64) {
    f();
    let (c0, t0) = (cpu_ns(), Instant::now());
    for _ in 0..reps {
        f();
    }
    ((cpu_ns() - c0) as f64 * 1e-9, t0.elapsed().as_secs_f64())
}

/// FNV-1a over the bits of the state and the last rates: equal digests, equal results.
fn digest(s: &Solver) -> u64 {
    let c = &s.run.cur;
    let e = &s.run.eval;
    let mut h = 0xcbf29ce484222325u64;
    let mut eat = |v: f64| {
        h ^= v.to_bits();
        h = h.wrapping_mul(0x100000001b3);
    };
    for i in 0..c.len() {
        c.x[i]
            .iter()
            .chain(&c.v[i])
            .chain(&e.acc[i])
            .for_each(|&v| eat(v));
        for v in [
            c.e[i],
            c.rho[i],
            c.h[i],
            c.alpha[i],
            e.dedt[i],
            e.drhodt[i],
            e.vsig[i],
        ] {
            eat(v);
        }
    }
    eat(e.dt_stable);
    h
}

fn cpu_report(scale: u32) {
    // SPH_ONLY=scene: the paper scene alone; SPH_ONLY=paper or improved: that box scheme on one
    // thread alone (profiling).
    let only = std::env::var("SPH_ONLY").unwrap_or_default();
    // The solvers stay alive to the end: a dropped pool's threads exit, and a thread that exits
    // between two readings would take its CPU time out of the sum.
    let mut keep = Vec::new();
    for (name, choice) in [
        ("paper", SchemeChoice::Paper),
        ("improved", SchemeChoice::Improved),
    ] {
        for threads in [1u32, 2] {
            let want = format!("{name}{threads}");
            if only == "scene"
                || (!only.is_empty() && only != name && only != want)
                || (only == name && threads != 1)
            {
                continue;
            }
            let mut s = box_solver(choice, threads);
            let n = s.run.cur.len() as f64;
            let reps = 5 * scale;
            // Fixed h: with the pair lists kept (as between their builds in a run), then
            // built afresh at every evaluation.
            let modes: &[bool] = match choice {
                SchemeChoice::Paper => &[false, true],
                _ => &[false],
            };
            for &fresh in modes {
                s.ws.fresh_lists = fresh;
                let (cpu, wall) = measure(reps, || black_box(s.reevaluate().unwrap()));
                let per_cpu_s = n * reps as f64 / cpu;
                println!(
                    "{name:8} {} particles, {threads} thread(s){}: {:.3e} updates/CPU-s, {:.3e} updates/s on {threads} free core(s) (CPU {:.1} ms/eval; wall {:.1} ms/eval)",
                    n,
                    if fresh { ", lists built afresh" } else if modes.len() > 1 { ", lists kept" } else { "" },
                    per_cpu_s,
                    per_cpu_s * threads as f64,
                    cpu / reps as f64 * 1e3,
                    wall / reps as f64 * 1e3
                );
            }
            s.ws.fresh_lists = false;
            // One step from the evaluated state: the digest checks that a change kept the bits.
            s.advance(&[], &[]).unwrap();
            println!("         digest after one step {:016x}", digest(&s));
            keep.push(s);
        }
    }
    if !only.is_empty() && only != "scene" {
        return;
    }
    let mut s = Solver::new(&paper_tank(Integrator::Rk4)).unwrap();
    s.ws.lanes = lanes_from_env();
    // SPH_REPS: the scene's step count (instruction counts under callgrind).
    let reps = std::env::var("SPH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200 * scale);
    let (cpu, wall) = measure(reps, || black_box(s.advance(&[], &[]).unwrap()));
    println!(
        "paper scene (216 fluid, {} walls in use), RK4: {:.3} ms CPU per step (wall {:.3} ms)",
        s.phys.wall_used.len(),
        cpu / reps as f64 * 1e3,
        wall / reps as f64 * 1e3
    );
    println!(
        "         digest after {} steps {:016x}",
        reps + 1,
        digest(&s)
    );
}

/// SPH_ONLY=threads: wall time per evaluation on one and two threads for periodic boxes of n³
/// particles and for the paper scene's RK4 step (where two threads stop paying).
fn thread_crossover(scale: u32) {
    println!(
        "{:>8} {:>12} {:>12} {:>7}",
        "points", "1 thread", "2 threads", "2 / 1"
    );
    for n in [6usize, 7, 8, 10, 13, 16, 20, 26, 32] {
        let mut t = [0.0; 2];
        for (k, threads) in [1u32, 2].into_iter().enumerate() {
            let mut setup = energy_setup(n, SchemeChoice::Paper.scheme(1.2, Integrator::Leapfrog));
            setup.scheme.threads = threads;
            let mut s = Solver::new(&setup).unwrap();
            let reps = (scale as usize * 2_000_000 / (n * n * n)).clamp(5, 20_000) as u32;
            t[k] = measure(reps, || black_box(s.reevaluate().unwrap())).1 / reps as f64;
        }
        println!(
            "{:>8} {:>9.1} µs {:>9.1} µs {:>7.2}",
            n * n * n,
            t[0] * 1e6,
            t[1] * 1e6,
            t[1] / t[0]
        );
    }
    let mut t = [0.0; 2];
    for (k, threads) in [1u32, 2].into_iter().enumerate() {
        let mut setup = paper_tank(Integrator::Rk4);
        setup.scheme.threads = threads;
        let mut s = Solver::new(&setup).unwrap();
        let reps = 300 * scale;
        t[k] = measure(reps, || black_box(s.advance(&[], &[]).unwrap())).1 / reps as f64;
    }
    println!(
        "{:>8} {:>9.1} µs {:>9.1} µs {:>7.2}   (paper scene, RK4 step)",
        216,
        t[0] * 1e6,
        t[1] * 1e6,
        t[1] / t[0]
    );
}

fn main() {
    if std::env::var("SPH_ONLY").is_ok_and(|v| v == "threads") {
        thread_crossover(
            std::env::var("SPH_CPU")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(1),
        );
        return;
    }
    if let Ok(v) = std::env::var("SPH_CPU") {
        cpu_report(v.parse().unwrap_or(1).max(1));
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    throughput(&mut c);
    paper_scene(&mut c);
    c.final_summary();
}
