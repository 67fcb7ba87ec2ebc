//! A run restored from a checkpoint continues with exactly the bits of the uninterrupted run.

mod common;
use fluid::setup::{FluidSetup, Integrator};
use fluid::verification::SchemeChoice;
use fluid::FluidParticipant;
use protocol::participant::{Participant, StateReport, StepInput};

fn step(p: &mut FluidParticipant, n: u64, dt: f64) {
    let input = StepInput {
        step: n,
        time: n as f64 * dt,
        dt,
        forces: vec![[1e-3, 0.0, 0.0]],
        force_ids: vec![3],
        ..Default::default()
    };
    p.advance(&input).unwrap();
}

/// `setup` run for `total` steps without a stop, and restored into a new participant from
/// the checkpoint at step `split` and run to `total`: both final reports, and the checkpoint.
fn interrupted_and_restored(
    setup: &FluidSetup,
    split: u64,
    total: u64,
) -> (StateReport, StateReport, Vec<u8>, FluidParticipant) {
    let dt = setup.dt;
    let mut a = FluidParticipant::new();
    a.setup(setup.clone()).unwrap();
    for n in 0..split {
        step(&mut a, n, dt);
    }
    let bytes = a.checkpoint().expect("checkpoint supported");
    for n in split..total {
        step(&mut a, n, dt);
    }
    let mut b = FluidParticipant::new();
    b.setup(setup.clone()).unwrap();
    b.restore(&bytes).unwrap();
    for n in split..total {
        step(&mut b, n, dt);
    }
    let (mut ra, mut rb) = (StateReport::default(), StateReport::default());
    a.report(None, &mut ra);
    b.report(None, &mut rb);
    (ra, rb, bytes, b)
}

#[test]
fn restore_continues_bit_identically() {
    for (choice, integ) in [
        (SchemeChoice::Improved, Integrator::Leapfrog),
        (SchemeChoice::Paper, Integrator::Rk4),
    ] {
        let setup = common::periodic_box(5, choice, integ);
        let (ra, rb, bytes, mut b) = interrupted_and_restored(&setup, 4, 8);
        assert_eq!(
            common::bits(&ra.positions),
            common::bits(&rb.positions),
            "{choice:?}"
        );
        assert_eq!(
            common::bits(&ra.velocities),
            common::bits(&rb.velocities),
            "{choice:?}"
        );
        assert_eq!(ra.diagnostics, rb.diagnostics);
        assert!(
            b.restore(&bytes[..bytes.len() - 1]).is_err(),
            "a truncated checkpoint is an error"
        );
    }
}

#[test]
fn restore_builds_the_kept_pair_lists_of_the_interrupted_run() {
    // The stirred paper tank (up to ≈50 m/s): its particles change cells and its pair lists
    // (kept while they move less than a skin, summed in the order of their build) are built
    // again within the first steps. A run restored at step 17 must build its grid and lists
    // where the interrupted run had built them, not at the restored positions.
    let (ra, rb, _, _) = interrupted_and_restored(&common::moving_tank(|_| {}), 17, 30);
    assert!(
        common::bits(&ra.positions) == common::bits(&rb.positions)
            && common::bits(&ra.velocities) == common::bits(&rb.velocities),
        "the restored run left the interrupted run's bits"
    );
}
