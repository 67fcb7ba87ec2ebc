//! `penalty-bounce`: a particle thrown at a flat penalty patch rebounds with its energy after
//! the contact time π √(m/ε), advanced with the coupler's kick (the penalty force at the start
//! of the step as an impulse, then the drift): within the kick's exact bounds, and the gas
//! solver's own kick is that kick.

use coupler::contact::testmesh::flat_patch;
use coupler::contact::verification::{
    bounce, kick_contact_time_error, kick_energy_bound, penalty_bounce, Integrator, BOUNCE_DT,
    PAPER_MASS, PAPER_PENALTY,
};
use coupler::contact::{ContactForces, ContactParams, ContactSearch, FallbackRule};

fn omega() -> f64 {
    (PAPER_PENALTY / PAPER_MASS).sqrt()
}

/// The case at its full size (three speeds, sixteen entry phases: milliseconds).
#[test]
fn penalty_bounce_passes() {
    let r = penalty_bounce(false);
    assert_eq!(r.name, "penalty-bounce");
    assert!(r.passed, "{r:?}");
    let extra = |k: &str| r.extra.iter().find(|e| e.0 == k).map(|e| e.1).unwrap();
    let theta = omega() * BOUNCE_DT;
    assert_eq!(extra("omega_dt"), theta);
    assert_eq!(r.tolerance, kick_energy_bound(theta));
    assert!(r.value <= r.tolerance, "{r:?}");
    assert!(
        extra("contact_time_rel_error") <= 2.0 * kick_contact_time_error(theta),
        "{r:?}"
    );
    assert!(
        extra("tangential_velocity_change") < 1e-12,
        "frictionless contact"
    );
}

/// The kick's rebound energy error against its exact bound θ²/(4 − θ²), over entry phases and
/// four steps: never above it, and up to ≥ ½ of it where a contact spans ≥ 12 steps (the
/// bound is sharp: an entry at half a step's depth and an exit at the surface; with fewer
/// steps the exit's phase follows the entry's and the worst pair is not met: 0.39 of it at
/// 6 steps), so the case measures the scheme and not a tolerance with room for anything.
/// Normal incidence (no tangential energy to dilute it).
#[test]
fn the_kick_rebound_stays_within_its_exact_bound_and_reaches_it() {
    for dt in [0.2e-6, 0.5e-6, 1e-6, 2e-6] {
        let theta = omega() * dt;
        let bound = kick_energy_bound(theta);
        let (mut worst, mut t_worst) = (0.0f64, 0.0f64);
        for k in 0..64 {
            let phase = (k as f64 + 0.5) / 64.0;
            let b = bounce(dt, 100.0, 0.0, phase, Integrator::Kick);
            worst = worst.max(b.energy_error);
            let t = std::f64::consts::PI / omega();
            t_worst = t_worst.max(((b.contact_time - t) / t).abs());
        }
        eprintln!(
            "dt {dt:e}: θ = {theta:.3}, largest energy error {worst:.3e} of the bound {bound:.3e}, contact time {t_worst:.3e} (frequency error {:.3e})",
            kick_contact_time_error(theta)
        );
        // 1e-9: the round-off of the crossing and energy sums.
        assert!(
            worst <= bound * (1.0 + 1e-9),
            "dt {dt:e}: {worst:e} > {bound:e}"
        );
        if dt <= BOUNCE_DT {
            assert!(worst >= 0.5 * bound, "dt {dt:e}: {worst:e} ≪ {bound:e}");
        }
        assert!(t_worst <= 2.0 * kick_contact_time_error(theta), "dt {dt:e}");
    }
}

/// A force held over the step (as a participant would apply it as a constant acceleration)
/// is not symplectic: it gains energy in every rebound, and more than the kick may lose or
/// gain at all: the case would fail with it.
#[test]
fn held_force_over_a_step_gains_more_than_the_kick_bound() {
    let a = bounce(1e-6, 100.0, 0.0, 0.3, Integrator::HeldForce);
    let b = bounce(0.25e-6, 100.0, 0.0, 0.3, Integrator::HeldForce);
    assert!(a.restitution > 1.0 && b.restitution > 1.0);
    assert!(a.energy_error > b.energy_error);
    assert!(a.energy_error > kick_energy_bound(omega() * 1e-6), "{a:?}");
}

/// The gas solver applies the coupler's force as the case's kick does: a lone particle (no
/// neighbours, so no pressure force) in `fluid::solver::Solver` bounced off the patch with
/// the coupler's `ContactSearch` gives the case's energy error and contact time (to the
/// round-off of its RK4 drift).
#[test]
fn the_gas_solvers_kick_is_the_cases_kick() {
    use fluid::setup::{FluidSetup, Gas, ParticleInit};
    use fluid::verification::SchemeChoice;
    let (m, eps, dt, vn) = (PAPER_MASS, PAPER_PENALTY, BOUNCE_DT, 100.0);
    let phase = 0.37;
    let patch = flat_patch(8, 20e-3, 0.0);
    let params = ContactParams {
        model: coupler::contact::ContactModel::Paper,
        restitution: 1.0,
        penalty: eps,
        offset: 0.0,
        max_depth: ContactParams::depth_for(vn, m, eps),
        fallback: FallbackRule::ClosestFeature,
    };
    let mut search = ContactSearch::new(&patch.triangles, patch.positions.len(), params).unwrap();
    let x0 = [-1.3e-3, 0.7e-3, vn * dt * (3.0 + phase)];
    let v0 = [30.0, 9.0, -vn];
    let setup = FluidSetup {
        scene: "lone-particle".into(),
        dim: 3,
        gas: Gas {
            kappa: 1.4,
            gas_constant: 287.05,
        },
        scheme: SchemeChoice::Paper.scheme(5.4e-3, fluid::setup::Integrator::Rk4),
        particles: vec![ParticleInit {
            position: x0,
            velocity: v0,
            mass: m,
            density: 1.1884,
            internal_energy: 210_372.0,
        }],
        walls: vec![],
        periodic: [None; 3],
        mesh: None,
        tracked: vec![0],
        dt,
        max_substeps: 16,
        domain: None,
        openings: Vec::new(),
    };
    let mut s = fluid::solver::Solver::new(&setup).unwrap();
    let mut out = ContactForces::default();
    let energy = |x: [f64; 3], v: [f64; 3]| {
        0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            + if x[2] < 0.0 {
                0.5 * eps * x[2] * x[2]
            } else {
                0.0
            }
    };
    let e0 = energy(x0, v0);
    let (mut t, mut t_in, mut t_out) = (0.0, f64::NAN, f64::NAN);
    for _ in 0..100 {
        let x = s.run.cur.x[0];
        search
            .compute(&patch.positions, &[x], &[0], &mut out)
            .unwrap();
        s.advance(&out.particle_ids, &out.particle_forces).unwrap();
        let xn = s.run.cur.x[0];
        if x[2] >= 0.0 && xn[2] < 0.0 {
            t_in = t + dt * x[2] / (x[2] - xn[2]);
        }
        t += dt;
        if x[2] < 0.0 && xn[2] >= 0.0 {
            t_out = t - dt + dt * x[2] / (x[2] - xn[2]);
            break;
        }
    }
    let (x, v) = (s.run.cur.x[0], s.run.cur.v[0]);
    let solver_error = ((energy(x, v) - e0) / e0).abs();
    let case = bounce(dt, vn, 0.3 * vn, phase, Integrator::Kick);
    eprintln!(
        "gas solver: energy error {solver_error:.6e}, contact {:.6e} s; the case's kick: {:.6e}, {:.6e} s",
        t_out - t_in,
        case.energy_error,
        case.contact_time
    );
    assert!(solver_error > 0.0);
    assert!(
        (solver_error - case.energy_error).abs() <= 1e-9 * case.energy_error.max(1e-6),
        "{solver_error:e} vs {:e}",
        case.energy_error
    );
    assert!(((t_out - t_in) - case.contact_time).abs() <= 1e-9 * case.contact_time);
}
