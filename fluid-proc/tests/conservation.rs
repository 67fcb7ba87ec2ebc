//! With no walls and no external force the discrete equations conserve momentum and total
//! energy exactly (docs/physics.md, "Gas"): Σ m_i a_i = 0 and Σ m_i (v_i·a_i + ė_i) = 0 to round-off at every
//! evaluation, for the paper scheme and for the improved one (grad-h, viscosity, conductivity).

mod common;
use fluid::setup::{FluidSetup, Formulation, Integrator, Viscosity, ViscositySwitch};
use fluid::solver::Solver;
use fluid::verification::SchemeChoice;

fn check_rates(choice: SchemeChoice) {
    let mut setup = common::periodic_box(6, choice, Integrator::Rk4);
    // Uneven pressure so that the pressure forces are not zero by symmetry.
    for (i, p) in setup.particles.iter_mut().enumerate() {
        p.internal_energy *= 1.0 + 0.2 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
    }
    check_setup(&format!("{choice:?}"), &setup);
}

fn check_setup(choice: &str, setup: &FluidSetup) {
    let s = Solver::new(setup).unwrap();
    let ev = &s.run.eval;
    let c = &s.run.cur;
    let (mut p, mut pscale, mut de, mut escale) = ([0.0f64; 3], 0.0f64, 0.0f64, 0.0f64);
    for i in 0..c.len() {
        let m = s.phys.mass[i];
        for k in 0..3 {
            p[k] += m * ev.acc[i][k];
            pscale += (m * ev.acc[i][k]).abs();
        }
        let w =
            m * (c.v[i][0] * ev.acc[i][0] + c.v[i][1] * ev.acc[i][1] + c.v[i][2] * ev.acc[i][2]);
        de += w + m * ev.dedt[i];
        escale += w.abs() + (m * ev.dedt[i]).abs();
    }
    assert!(
        pscale > 0.0 && escale > 0.0,
        "the test field must produce forces"
    );
    for k in 0..3 {
        assert!(
            p[k].abs() < 1e-13 * pscale,
            "{choice}: Σ m a[{k}] = {:e} of {pscale:e}",
            p[k]
        );
    }
    assert!(
        de.abs() < 1e-13 * escale,
        "{choice}: dE/dt = {de:e} of {escale:e}"
    );
}

#[test]
fn rates_conserve_momentum_and_energy_paper_scheme() {
    check_rates(SchemeChoice::Paper);
}

#[test]
fn rates_conserve_momentum_and_energy_improved_scheme() {
    check_rates(SchemeChoice::Improved);
}

/// The multiphase formulation across a mass ratio of 1000 (every other particle of a plane
/// 1000 times lighter at the same temperature, so 1000 times lower pressure), with Monaghan's
/// viscosity: its pairs conserve momentum and energy as the standard ones do.
#[test]
fn rates_conserve_momentum_and_energy_multiphase_across_a_mass_ratio() {
    let mut setup = common::periodic_box(6, SchemeChoice::Paper, Integrator::Rk4);
    setup.scheme.formulation = Formulation::multiphase();
    setup.scheme.viscosity = Viscosity {
        alpha: 1.0,
        beta: 2.0,
        switch: ViscositySwitch::None,
        conductivity: 0.0,
    };
    let z0 = setup.particles[0].position[2];
    for (i, p) in setup.particles.iter_mut().enumerate() {
        p.internal_energy *= 1.0 + 0.2 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
        if (p.position[2] - z0) > 1e-9 && i % 2 == 0 {
            p.mass *= 1e-3;
            p.density *= 1e-3;
        }
    }
    check_setup("multiphase", &setup);
}

/// The same with the multiphase volume cap binding: every third particle starts at a quarter of
/// its density (four lattice volumes, above the cap of 1.75), so its pairs use the capped
/// volume; they still conserve momentum and energy pair by pair.
#[test]
fn rates_conserve_momentum_and_energy_multiphase_with_the_volume_cap_binding() {
    let mut setup = common::periodic_box(6, SchemeChoice::Paper, Integrator::Rk4);
    setup.scheme.formulation = Formulation::Multiphase { volume_cap: 1.75 };
    setup.scheme.viscosity = Viscosity {
        alpha: 1.0,
        beta: 2.0,
        switch: ViscositySwitch::None,
        conductivity: 0.0,
    };
    let mut expanded = 0;
    for (i, p) in setup.particles.iter_mut().enumerate() {
        p.internal_energy *= 1.0 + 0.2 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
        if i % 3 == 0 {
            p.density *= 0.25;
            expanded += 1;
        }
    }
    let s = Solver::new(&setup).unwrap();
    let v0 = setup.particles[1].mass / setup.particles[1].density;
    assert!(
        (s.phys.volume_cap - 1.75 * v0).abs() < 1e-12 * v0,
        "cap {:e} against the lattice volume {v0:e}",
        s.phys.volume_cap
    );
    let plan = s.phys.plan.join("\n");
    assert!(
        plan.contains(&format!("{expanded} start above it")),
        "{plan}"
    );
    check_setup("multiphase capped", &setup);
    // The cap binds: without it the same state has other rates.
    let mut uncapped = setup.clone();
    uncapped.scheme.formulation = Formulation::Multiphase {
        volume_cap: f64::INFINITY,
    };
    let u = Solver::new(&uncapped).unwrap();
    assert_ne!(s.run.eval.acc, u.run.eval.acc);
    assert_ne!(s.run.eval.dedt, u.run.eval.dedt);
}

#[test]
fn momentum_is_conserved_over_steps() {
    for integrator in [Integrator::Rk4, Integrator::Leapfrog] {
        let setup = common::periodic_box(5, SchemeChoice::Improved, integrator);
        let run = fluid::verification::run_isolated(&setup, 20, |_| true).unwrap();
        let d = fluid::diagnostics::diagnostics(&run.solver);
        let scale: f64 = setup
            .particles
            .iter()
            .map(|p| p.mass * p.velocity[0].abs())
            .sum();
        for k in 0..3 {
            assert!(
                d.momentum[k].abs() < 1e-13 * scale,
                "{integrator:?}: P[{k}] = {:e}",
                d.momentum[k]
            );
        }
    }
}
