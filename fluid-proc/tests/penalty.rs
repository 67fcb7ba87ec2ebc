//! External (penalty) forces: the coupler's force F is applied as an impulse F dt at the start of
//! each coupling step. A constant force F on one particle for N coupling steps gives the
//! momentum N dt F exactly (internal forces cancel pairwise), the reported external force is F,
//! the accumulated external work is the kinetic energy the kicks added (Σ F·v_n dt +
//! |F dt|²/(2m)), so the gas's energy gain equals it, and it approaches F·Δx to O(1/N) (for a
//! free particle W/F·Δx = N/(N+1)).

mod common;
use fluid::setup::Integrator;
use fluid::verification::SchemeChoice;
use fluid::FluidParticipant;
use protocol::participant::{Participant, StateReport, StepInput};

#[test]
fn constant_force_gives_the_expected_impulse_and_work() {
    for integ in [Integrator::Leapfrog, Integrator::Rk4] {
        let mut setup = common::periodic_box(5, SchemeChoice::Paper, integ);
        for p in setup.particles.iter_mut() {
            p.velocity = [0.0; 3];
        }
        let dt = setup.dt;
        let mut fp = FluidParticipant::new();
        fp.setup(setup.clone()).unwrap();
        let f = [2e-4, -1e-4, 3e-4];
        let id = 7u32;
        let x0 = setup.particles[id as usize].position;
        let steps = 30;
        for n in 0..steps {
            let input = StepInput {
                step: n,
                time: n as f64 * dt,
                dt,
                forces: vec![f],
                force_ids: vec![id],
                ..Default::default()
            };
            fp.advance(&input).unwrap();
        }
        let mut r = StateReport::default();
        fp.report(None, &mut r);
        let d = r.diagnostics;
        let t = steps as f64 * dt;
        for k in 0..3 {
            let expect = f[k] * t;
            assert!(
                (d.momentum[k] - expect).abs() < 1e-10 * f[k].abs() * t,
                "{integ:?}: P[{k}] = {:e}, expected {expect:e}",
                d.momentum[k]
            );
            assert_eq!(d.external_force[k], f[k]);
        }
        let x1 = r.positions[id as usize];
        let w: f64 = (0..3).map(|k| f[k] * (x1[k] - x0[k])).sum();
        assert!(w > 0.0, "the pushed particle moves along the force");
        // Kick then drift: the displacement runs one step ahead of the work (free particle:
        // W = F·Δx · N/(N+1)); the neighbours' pressure changes it only slightly.
        let free_ratio = steps as f64 / (steps as f64 + 1.0);
        let ratio = d.external_work / w;
        assert!(
            (ratio - free_ratio).abs() < 0.02,
            "{integ:?}: work {:e} vs F·Δx {w:e}: ratio {ratio}, free particle {free_ratio}",
            d.external_work
        );
        // Energy balance: ΔE = W (no walls, conservative scheme).
        let e0 = setup
            .particles
            .iter()
            .map(|p| p.mass * p.internal_energy)
            .sum::<f64>();
        let e1 = d.internal_energy + d.kinetic_energy;
        // Leapfrog's energy error is O(dt²) (≈2·10⁻⁴ of W here), RK4's O(dt⁴).
        let tol = if integ == Integrator::Leapfrog {
            1e-3
        } else {
            1e-6
        };
        assert!(
            (e1 - e0 - d.external_work).abs() < tol * d.external_work.abs(),
            "{integ:?}: ΔE {:e} vs W {:e}",
            e1 - e0,
            d.external_work
        );
    }
}
