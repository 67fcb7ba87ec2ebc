//! Same input, same bits: one thread and two threads give identical states (variable h, the
//! gather passes; the fixed-h pair passes are checked in `pairs.rs`). The box has 13³ = 2197
//! particles, well above the 128 where the passes go parallel.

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
