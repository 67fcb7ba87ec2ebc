//! Fixed h: the pair passes (each fluid pair evaluated once, both particles given their half)
//! against the gather passes (every particle sums all of its neighbours) — the same sums in
//! another order, so equal to round-off — and their bits on one and two threads.

mod common;
use fluid::evaluate::{Lanes, Workspace};
use fluid::setup::*;
use fluid::solver::Solver;
use fluid::verification::SchemeChoice;

/// Largest difference of `a` and `b` relative to the largest magnitude of `b`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn flat(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

/// The rates of `setup`'s initial state by both passes agree to round-off.
fn pairs_match_gather(setup: &FluidSetup) {
    // Both evaluated twice: with summation density the walls extrapolate the first
    // evaluation's densities.
    let mut pairs = Solver::new(setup).unwrap();
    pairs.reevaluate().unwrap();
    let mut gather = Solver::new(setup).unwrap();
    gather.ws.gather = true;
    gather.reevaluate().unwrap();
    let (a, b) = (&pairs.run.eval, &gather.run.eval);
    for (name, e) in [
        ("acceleration", rel(&flat(&a.acc), &flat(&b.acc))),
        ("de/dt", rel(&a.dedt, &b.dedt)),
        ("dρ/dt", rel(&a.drhodt, &b.drhodt)),
        ("signal velocity", rel(&a.vsig, &b.vsig)),
        ("number density", rel(&a.number_density, &b.number_density)),
        ("pressure", rel(&a.p, &b.p)),
        ("density", rel(&pairs.run.cur.rho, &gather.run.cur.rho)),
    ] {
        assert!(e < 1e-12, "{}: {name} differs by {e:e}", setup.scene);
    }
    assert_eq!(
        a.neighbours, b.neighbours,
        "{}: neighbour counts",
        setup.scene
    );
    assert!((a.dt_stable - b.dt_stable).abs() <= 1e-12 * b.dt_stable);
}

#[test]
fn the_pair_passes_equal_the_gather_passes() {
    // The paper's scheme: walls, continuity density, no viscosity.
    pairs_match_gather(&common::moving_tank(|_| {}));
    // Viscosity with the Balsara switch (|∇×v|), conductivity, summation density.
    pairs_match_gather(&common::moving_tank(|s| {
        s.viscosity = Viscosity {
            alpha: 1.0,
            beta: 2.0,
            switch: ViscositySwitch::Balsara,
            conductivity: 0.5,
        };
        s.density = DensityMode::Summation;
    }));
    // Periodic images instead of walls, on two threads.
    let mut b = common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4);
    for p in &mut b.particles {
        // A compression along x (the box's own field is divergence-free).
        p.velocity[0] += 0.05 * (2.0 * std::f64::consts::PI * p.position[0]).sin();
    }
    b.scheme.threads = 2;
    b.scheme.viscosity.alpha = 1.0;
    b.scheme.viscosity.beta = 2.0;
    pairs_match_gather(&b);
}

#[test]
fn the_pair_passes_give_the_same_bits_on_one_and_two_threads() {
    for setup in [
        common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4),
        common::moving_tank(|_| {}),
    ] {
        let mut out = Vec::new();
        for threads in [1, 2] {
            let mut s = setup.clone();
            s.scheme.threads = threads;
            let mut solver = Solver::new(&s).unwrap();
            for _ in 0..3 {
                solver.advance(&[], &[]).unwrap();
            }
            let c = &solver.run.cur;
            out.push((
                common::bits(&c.x),
                common::bits(&c.v),
                common::bits(&solver.run.eval.acc),
            ));
        }
        assert!(
            out[0] == out[1],
            "{}: threads = 1 and 2 differ",
            setup.scene
        );
    }
}

/// Constant-α Monaghan viscosity without conductivity (the lanes' Π_ij).
fn viscous_only(s: &mut Scheme) {
    s.viscosity = Viscosity {
        alpha: 1.0,
        beta: 2.0,
        switch: ViscositySwitch::None,
        conductivity: 0.0,
    };
}

/// Positions, velocities and accelerations after three RK4 steps with the pair passes' inner
/// loops at most `lanes` wide.
fn three_steps(setup: &FluidSetup, lanes: Lanes) -> Vec<Vec<[u64; 3]>> {
    let mut solver = Solver::new(setup).unwrap();
    solver.ws.lanes = Some(lanes);
    for _ in 0..3 {
        solver.advance(&[], &[]).unwrap();
    }
    let c = &solver.run.cur;
    vec![
        common::bits(&c.x),
        common::bits(&c.v),
        common::bits(&solver.run.eval.acc),
    ]
}

/// Every vector width this CPU runs (AVX-512 and AVX2 on an AVX-512 host, AVX2 on an AVX2
/// host) against the scalar loops, bit for bit; the test says which it compared and fails
/// where it could compare none (a CPU without AVX2, or a build off x86-64: no vector loops to
/// check). AVX-512 is only checked on a CPU that has it.
#[test]
fn the_vector_loops_give_the_bits_of_the_scalar_loops() {
    let widths = Lanes::vector_here();
    let names: Vec<&str> = widths.iter().map(|l| l.name()).collect();
    eprintln!(
        "pair-pass inner loops compared with {}: {}{}",
        Lanes::Scalar.name(),
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        },
        if widths.contains(&Lanes::Avx512) {
            ""
        } else {
            " (no AVX-512 on this CPU: its eight-lane loops are not checked here)"
        }
    );
    assert!(
        !widths.is_empty(),
        "this CPU has neither AVX-512 nor AVX2: no vector loop was compared with the scalar one"
    );
    let mut periodic = common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4);
    periodic.scheme.threads = 2;
    for setup in [
        periodic,
        common::moving_tank(|_| {}),
        // |∇×v| for the Balsara switch.
        common::moving_tank(|s| {
            s.viscosity = Viscosity {
                alpha: 1.0,
                beta: 2.0,
                switch: ViscositySwitch::Balsara,
                conductivity: 0.5,
            };
        }),
        common::moving_tank(|s| s.kernel = KernelKind::WendlandC2),
        // Viscosity without conductivity (Π_ij in the lanes), fluid pairs and walls.
        common::moving_tank(viscous_only),
    ] {
        let scalar = three_steps(&setup, Lanes::Scalar);
        for &w in &widths {
            assert!(
                three_steps(&setup, w) == scalar,
                "{}: {} and {} differ",
                setup.scene,
                w.name(),
                Lanes::Scalar.name()
            );
        }
    }
}

/// Everything an evaluation returns after `steps` steps, as bits (`set`: the workspace's
/// switches).
fn rates_after(setup: &FluidSetup, steps: usize, set: impl Fn(&mut Workspace)) -> Vec<Vec<u64>> {
    let mut solver = Solver::new(setup).unwrap();
    set(&mut solver.ws);
    for _ in 0..steps {
        solver.advance(&[], &[]).unwrap();
    }
    let (c, e) = (&solver.run.cur, &solver.run.eval);
    let scalars = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let mut out: Vec<Vec<u64>> = [&c.x, &c.v, &e.acc]
        .into_iter()
        .map(|a| common::bits(a).into_iter().flatten().collect())
        .collect();
    for v in [
        &c.rho,
        &c.e,
        &e.dedt,
        &e.drhodt,
        &e.vsig,
        &e.p,
        &e.number_density,
        &e.dalphadt,
    ] {
        out.push(scalars(v));
    }
    out.push(e.neighbours.iter().map(|&n| n as u64).collect());
    out.push(vec![e.dt_stable.to_bits()]);
    out
}

#[test]
fn kept_wall_candidates_give_the_bits_of_fresh_searches() {
    // Forty RK4 steps of the stirred tank (up to ≈50 m/s: 2 mm, past the 0.2 h skin): the
    // walls filtered from kept candidates, and refreshed as particles move out of the skin,
    // against every evaluation searching its walls afresh; one sweep and two passes.
    for setup in [
        common::moving_tank(|_| {}),
        common::moving_tank(viscous_only),
    ] {
        for unfused in [false, true] {
            let kept = rates_after(&setup, 40, |w| w.unfused = unfused);
            let fresh = rates_after(&setup, 40, |w| {
                w.unfused = unfused;
                w.fresh_walls = true;
            });
            assert!(
                kept == fresh,
                "{}: kept wall candidates changed the bits",
                setup.scene
            );
        }
    }
}

#[test]
fn one_sweep_gives_the_bits_of_the_two_passes() {
    // Continuity density without the Balsara switch: the density and force sums share a sweep.
    let mut periodic = common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4);
    periodic.scheme.threads = 2;
    for p in &mut periodic.particles {
        p.velocity[0] += 0.05 * (2.0 * std::f64::consts::PI * p.position[0]).sin();
    }
    let mut viscous = periodic.clone();
    viscous.scheme.viscosity = Viscosity {
        alpha: 1.0,
        beta: 2.0,
        switch: ViscositySwitch::MorrisMonaghan {
            alpha_min: 0.1,
            decay: 0.2,
        },
        conductivity: 0.5,
    };
    let mut viscous_periodic = viscous.clone();
    viscous_periodic.scheme.viscosity.conductivity = 0.0;
    for setup in [
        periodic,
        viscous,
        viscous_periodic,
        common::moving_tank(|_| {}),
        common::moving_tank(|s| {
            s.viscosity.alpha = 1.0;
            s.viscosity.beta = 2.0;
            s.viscosity.conductivity = 0.5;
        }),
        // Viscosity without conductivity: Π_ij with the pair terms, eight lanes.
        common::moving_tank(viscous_only),
    ] {
        assert!(
            rates_after(&setup, 3, |_| {}) == rates_after(&setup, 3, |w| w.unfused = true),
            "{}: one sweep and two passes differ",
            setup.scene
        );
    }
}

#[test]
fn a_reused_workspace_gives_the_bits_of_a_fresh_one() {
    // The lists and records kept from evaluation to evaluation must not leak into the next:
    // evaluate another state first, then this one, against a fresh solver at this one.
    for setup in [
        common::periodic_box(13, SchemeChoice::Paper, Integrator::Rk4),
        common::moving_tank(|_| {}),
    ] {
        let mut fresh = Solver::new(&setup).unwrap();
        let mut warm = Solver::new(&setup).unwrap();
        // Another state: the gas moved by 2.5 h along each axis (other cells and lists: slots
        // whose neighbours, walls or images were near now see none, and their lists must empty).
        let c = &mut warm.run.cur;
        for i in 0..c.len() {
            let d = 2.5 * c.h[i];
            c.x[i].iter_mut().for_each(|x| *x += d);
        }
        warm.reevaluate().unwrap();
        warm.run.cur = fresh.run.cur.clone();
        warm.reevaluate().unwrap();
        fresh.reevaluate().unwrap();
        assert!(
            common::bits(&warm.run.eval.acc) == common::bits(&fresh.run.eval.acc)
                && warm.run.eval.dedt == fresh.run.eval.dedt
                && warm.run.eval.drhodt == fresh.run.eval.drhodt
                && warm.run.eval.vsig == fresh.run.eval.vsig
                && warm.run.eval.neighbours == fresh.run.eval.neighbours,
            "{}: a reused workspace changed the rates",
            setup.scene
        );
    }
}

#[test]
fn kept_pair_lists_hold_every_pair_of_a_fresh_search() {
    // Forty RK4 steps of the stirred tank (up to ≈50 m/s: 2 mm, past half the 0.2 h list
    // skin) and of a periodic box drifting across its boundary: after every step, the rates
    // from the kept lists against the same state evaluated with the lists built afresh — the
    // same pairs (equal neighbour counts) and the same sums to round-off — and the lists were
    // both kept and built again on the way.
    let mut drifting = common::periodic_box(8, SchemeChoice::Paper, Integrator::Rk4);
    let (dx, dt) = (1.0 / 8.0, drifting.dt);
    for p in &mut drifting.particles {
        // A drift and a compression wave (∇·v ≠ 0: every rate far from round-off).
        p.velocity[0] +=
            dx / (10.0 * dt) + 0.05 * (2.0 * std::f64::consts::PI * p.position[0]).sin();
    }
    for setup in [
        common::moving_tank(|_| {}),
        common::moving_tank(viscous_only),
        drifting,
    ] {
        let mut kept = Solver::new(&setup).unwrap();
        let mut fresh = Solver::new(&setup).unwrap();
        fresh.ws.fresh_lists = true;
        let builds0 = kept.ws.list_builds();
        let mut worst: f64 = 0.0;
        for step in 0..40 {
            kept.advance(&[], &[]).unwrap();
            fresh.run.cur = kept.run.cur.clone();
            fresh.reevaluate().unwrap();
            let (a, b) = (&kept.run.eval, &fresh.run.eval);
            assert_eq!(
                a.neighbours, b.neighbours,
                "{}: step {step}: the kept lists miss or add pairs",
                setup.scene
            );
            for e in [
                rel(&flat(&a.acc), &flat(&b.acc)),
                rel(&a.dedt, &b.dedt),
                rel(&a.drhodt, &b.drhodt),
                rel(&a.vsig, &b.vsig),
            ] {
                worst = worst.max(e);
            }
        }
        assert!(
            worst < 1e-12,
            "{}: kept lists differ by {worst:e}",
            setup.scene
        );
        // Five evaluations a step: kept through most, built again at least once.
        let builds = kept.ws.list_builds() - builds0;
        assert!(
            (1..=100).contains(&builds),
            "{}: {builds} list builds in 200 evaluations",
            setup.scene
        );
    }
}
