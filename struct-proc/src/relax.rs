//! Static equilibrium by dynamic relaxation with kinetic damping (Cundall; Barnes for
//! membranes): run the undamped explicit scheme and, whenever the total kinetic energy passes
//! a peak, set every velocity to zero. The motion then descends the energy toward the nearest
//! equilibrium; the static answer does not depend on the (lumped) masses or the step.
//!
//! Used by the static verification cases (cylinder, sphere, Hencky, sheared mesh).

use crate::dynamics::ExplicitSolver;
use crate::film::FilmForces;

/// Outcome of a relaxation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxed {
    pub steps: usize,
    /// Final residual max-norm over the free nodes, relative to `force_scale`.
    pub residual: f64,
    pub converged: bool,
}

/// Relaxes `solver` to equilibrium: stops when the largest nodal residual is below
/// `tol · force_scale` or after `max_steps` sub-steps.
pub fn relax<M: FilmForces>(
    solver: &mut ExplicitSolver<M>,
    force_scale: f64,
    tol: f64,
    max_steps: usize,
) -> Relaxed {
    let damping = solver.damping;
    solver.damping = 0.0;
    let mut ke_prev = 0.0;
    let mut steps = 0;
    let mut residual = solver.residual_max() / force_scale;
    while steps < max_steps && residual > tol {
        let h = solver.safety * solver.film.stable_dt();
        // A coupling step of size h: the impulse of any coupler force, then the sub-step.
        solver.kick(h);
        solver.substep(h);
        steps += 1;
        let ke = solver.kinetic_energy();
        if ke < ke_prev {
            for v in solver.state.v.iter_mut() {
                *v = [0.0; 3];
            }
            ke_prev = 0.0;
        } else {
            ke_prev = ke;
        }
        if steps % 16 == 0 {
            residual = solver.residual_max() / force_scale;
        }
    }
    solver.damping = damping;
    residual = solver.residual_max() / force_scale;
    Relaxed {
        steps,
        residual,
        converged: residual <= tol,
    }
}
