//! Verification cases of docs/verification.md for the gas solver, each against an exact answer, and the
//! generic driver [`run_isolated`] that runs a [`FluidSetup`] without coupler forces.

pub mod acoustic;
pub mod energy;
pub mod lattice;
pub mod rest;
pub mod scenes;
pub mod sod;
pub mod tubes;

pub use acoustic::{acoustic, acoustic_with, AcousticParams};
pub use energy::{energy_conservation, energy_conservation_with};
pub use rest::{rest_box, rest_box_with, RestOutcome, RestParams};
pub use scenes::{paper_tank, rest_tank, SchemeChoice};
pub use sod::{
    multiphase_tube, sod_1d, sod_1d_convergence, sod_1d_with, sod_3d, sod_3d_with, SodParams,
};
pub use tubes::{lax, toro_3};

use crate::setup::FluidSetup;
use crate::solver::Solver;
use crate::validate::validate;
use protocol::participant::ParticipantError;
use std::time::Instant;

/// A finished isolated run: the solver at the end and the wall-clock time of the step loop.
pub struct IsolatedRun {
    pub solver: Solver,
    pub wall_seconds: f64,
    pub steps: u64,
}

/// Runs `setup` for `steps` coupling steps with no external forces, calling `each(solver)`
/// after every step (return false to stop early).
pub fn run_isolated(
    setup: &FluidSetup,
    steps: u64,
    mut each: impl FnMut(&Solver) -> bool,
) -> Result<IsolatedRun, ParticipantError> {
    validate(setup).map_err(ParticipantError::Setup)?;
    let mut solver = Solver::new(setup).map_err(ParticipantError::Setup)?;
    let t0 = Instant::now();
    let mut done = 0;
    for _ in 0..steps {
        let step = solver.run.step;
        solver
            .advance(&[], &[])
            .map_err(|message| ParticipantError::Unstable { step, message })?;
        done += 1;
        if !each(&solver) {
            break;
        }
    }
    Ok(IsolatedRun {
        solver,
        wall_seconds: t0.elapsed().as_secs_f64(),
        steps: done,
    })
}
