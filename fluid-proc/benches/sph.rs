//! SPH throughput (PERF-NOTES): particle updates per second — one density and one force pass
//! per particle — for a 3-D periodic box of ≈10⁵ particles (h = 1.2 dx, ≈57 neighbours), with
//! the paper scheme (fixed h) and the improved one (variable h, grad-h Newton, viscosity switch,
//! conductivity); and the step time of the paper scene (216 fluid + 1512 wall particles, RK4).
//!
//! Run: `cargo bench -p fluid-proc --bench sph` (threads: rayon default, i.e. all cores).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fluid::setup::Integrator;
use fluid::solver::Solver;
use fluid::verification::energy::energy_setup;
use fluid::verification::{paper_tank, SchemeChoice};
use std::hint::black_box;
use std::time::Duration;

fn box_solver(choice: SchemeChoice, threads: u32) -> Solver {
    let mut setup = energy_setup(46, choice.scheme(1.2, Integrator::Leapfrog));
    setup.scheme.threads = threads;
    Solver::new(&setup).expect("bench setup")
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
            g.bench_function(label, |b| b.iter(|| black_box(s.reevaluate().unwrap())));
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

criterion_group!(benches, throughput, paper_scene);
criterion_main!(benches);
