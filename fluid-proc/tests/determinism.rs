//! Same input, same bits: one thread and two threads give identical states (variable h, the
//! gather passes; the fixed-h pair passes are checked in `pairs.rs`). The box has 13³ = 2197
//! particles, well above the 128 where the passes go parallel (and the 500 below which
//! `threads = 0` runs serially).

mod common;
use fluid::setup::Integrator;
use fluid::verification::{run_isolated, SchemeChoice};

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let mut out = Vec::new();
    for threads in [1, 2] {
        let mut setup = common::periodic_box(13, SchemeChoice::Improved, Integrator::Rk4);
        setup.scheme.threads = threads;
        let run = run_isolated(&setup, 3, |_| true).unwrap();
        let c = &run.solver.run.cur;
        out.push((
            common::bits(&c.x),
            common::bits(&c.v),
            c.e.iter().map(|e| e.to_bits()).collect::<Vec<_>>(),
        ));
    }
    assert!(out[0] == out[1], "threads = 1 and threads = 2 differ");
}

#[test]
fn automatic_threads_go_serial_below_the_crossover_and_say_so() {
    use fluid::solver::{Solver, AUTO_SERIAL_BELOW};
    let says_serial = |s: &Solver| {
        s.phys
            .plan
            .iter()
            .any(|l| l.contains("threads: automatic → 1"))
    };
    // 6³ = 216 particles (the paper's tank size): serial, in the plan.
    let mut small = common::periodic_box(6, SchemeChoice::Paper, Integrator::Rk4);
    small.scheme.threads = 0;
    assert!(small.particles.len() < AUTO_SERIAL_BELOW);
    assert!(says_serial(&Solver::new(&small).unwrap()));
    // 13³ = 2197: all cores; an explicit `threads = 2` is kept below the crossover too.
    let mut large = common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4);
    large.scheme.threads = 0;
    assert!(!says_serial(&Solver::new(&large).unwrap()));
    small.scheme.threads = 2;
    assert!(!says_serial(&Solver::new(&small).unwrap()));
}
