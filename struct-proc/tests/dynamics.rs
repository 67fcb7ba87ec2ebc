//! Explicit dynamics: energy and momentum balance, fixed nodes, damping and pressure work.

use membrane::dynamics::ExplicitSolver;
use membrane::film::FilmForces;
use membrane::material::Film;
use membrane::membrane_film::{MembraneFilm, PARALLEL_ELEMENTS};
use membrane::mesh;
use protocol::geometry::TriMesh;
use protocol::setup::{Material, PressureLoad};

fn material() -> Material {
    Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    }
}

fn solver(
    m: &TriMesh,
    tension: f64,
    damping: f64,
    load: PressureLoad,
) -> ExplicitSolver<MembraneFilm> {
    let film = MembraneFilm::new(
        Film::new(&material(), tension),
        true,
        &m.positions,
        &m.triangles,
    )
    .unwrap();
    ExplicitSolver::new(
        film,
        m.positions.clone(),
        m.triangles.clone(),
        &m.fixed,
        material().density,
        material().thickness,
        damping,
        load,
    )
    .unwrap()
}

/// Deterministic pseudo-random numbers in [−0.5, 0.5).
fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

/// Largest relative deviation of strain + kinetic energy over `t_end` of free vibration with
/// sub-step `frac · stable_dt`.
fn energy_drift(frac: f64, t_end: f64) -> f64 {
    let m = mesh::rectangle(1.0, 1.0, 8, 8);
    let mut s = solver(&m, 10.0, 0.0, PressureLoad::None);
    // A smooth start (low modes) with a stretching nonlinearity (w/a = 2 %).
    use std::f64::consts::PI;
    for (x, p) in s.state.x.iter_mut().zip(&m.positions) {
        let (sx, sy) = ((PI * p[0]).sin(), (PI * p[1]).sin());
        x[2] += 0.02 * sx * sy;
        x[0] += 0.002 * (2.0 * PI * p[0]).sin() * sy;
    }
    s.evaluate();
    let e0 = s.film.strain_energy() + s.kinetic_energy();
    assert!(e0 > 0.0);
    let dt = frac * s.film.stable_dt();
    let mut drift = 0.0f64;
    for _ in 0..(t_end / dt).ceil() as usize {
        s.substep(dt);
        let e = s.film.strain_energy() + s.kinetic_energy();
        drift = drift.max((e - e0).abs() / e0);
    }
    assert!(s.kinetic_energy() > 0.0);
    drift
}

#[test]
fn free_vibration_conserves_strain_plus_kinetic_energy() {
    // Velocity Verlet: no secular drift, an O(dt²) bounded oscillation of the energy.
    let t_end = 0.6; // about one period of the fundamental mode
    let coarse = energy_drift(0.2, t_end);
    let fine = energy_drift(0.1, t_end);
    assert!(fine < 1e-3, "energy deviation {fine}");
    let ratio = coarse / fine;
    assert!(
        (3.0..5.0).contains(&ratio),
        "energy error not O(dt²): ratio {ratio}"
    );
}

#[test]
fn free_film_keeps_zero_momentum_and_fixed_nodes_stay_fixed() {
    // A sphere without fixed nodes: internal forces sum to zero, momentum stays 0.
    let m = mesh::sphere(1.0, 2);
    let mut s = solver(&m, 0.0, 0.0, PressureLoad::Constant { pressure: 500.0 });
    for _ in 0..300 {
        let dt = 0.9 * s.film.stable_dt();
        s.substep(dt);
    }
    let d = s.diagnostics();
    let pscale = d.mass
        * s.state
            .v
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()).max(v[2].abs()))
            .fold(0.0, f64::max);
    assert!(pscale > 0.0);
    for c in d.momentum {
        assert!(c.abs() <= 1e-9 * pscale, "momentum {:?}", d.momentum);
    }
    // The tube: the fixed ring never moves, under pressure and coupler forces.
    let t = mesh::tube(0.01, 0.05, 12, 10, true, [0.0, 0.0, 0.1]);
    let mut s = solver(&t, 0.0, 0.0, PressureLoad::Constant { pressure: 1e3 });
    for f in s.state.f_ext.iter_mut() {
        *f = [1e-3, 0.0, 2e-3];
    }
    let dt = 0.9 * s.film.stable_dt();
    for _ in 0..200 {
        // One coupling step: the coupler forces' impulse, then one sub-step.
        s.advance(dt, 1);
    }
    for &i in &t.fixed {
        assert_eq!(s.state.x[i as usize], t.positions[i as usize]);
        assert_eq!(s.state.v[i as usize], [0.0; 3]);
    }
    assert!(s.state.x.iter().zip(&t.positions).any(|(a, b)| a != b));
}

#[test]
fn work_of_loads_balances_energy_with_damping() {
    // Pressurised disc with damping and a coupler force (applied as a kick each coupling step,
    // its work the kinetic energy it adds): the work done by the loads equals
    // strain + kinetic energy + damping loss (to the time-discretisation error).
    let m = mesh::disc(1.0, 6);
    let mut s = solver(&m, 5.0, 2.0, PressureLoad::Constant { pressure: 20.0 });
    for f in s.state.f_ext.iter_mut() {
        *f = [0.0, 0.0, 1e-3];
    }
    let dt = 0.5 * s.film.stable_dt();
    let e_strain0 = s.film.strain_energy();
    for _ in 0..4000 {
        // Coupling steps: impulse f_ext dt (work = kinetic energy it adds), then the film.
        s.advance(dt, 1);
    }
    let d = s.diagnostics();
    let stored = d.strain_energy - e_strain0 + d.kinetic_energy + d.damping_loss;
    let work = d.external_work + d.pressure_work;
    assert!(d.damping_loss > 0.0 && work.abs() > 0.0);
    assert!(
        (stored - work).abs() <= 1e-2 * work.abs(),
        "stored {stored} vs work {work}"
    );
}

/// The production switch: a mesh of [`PARALLEL_ELEMENTS`] or more elements evaluates on the
/// rayon pool. On a pool of four threads (whatever the host has) rayon's splitter cuts the
/// element and node loops of this ≈ 20 500-element tube (`with_min_len(1024)`) into at least
/// four pieces, so every reduction runs split; forces, strain energy and a pressurised run of
/// 20 sub-steps must keep the bits of the serial evaluation.
#[test]
fn parallel_and_serial_forces_have_the_same_bits() {
    let m = mesh::tube(0.01, 0.05, 128, 80, true, [0.0; 3]);
    assert!(
        m.triangles.len() >= PARALLEL_ELEMENTS,
        "{}",
        m.triangles.len()
    );
    let load = PressureLoad::Constant { pressure: 1e3 };
    let mut a = solver(&m, 1.0, 0.0, load);
    let mut b = solver(&m, 1.0, 0.0, load);
    assert!(
        b.film.is_parallel(),
        "the production threshold switches it on"
    );
    a.film.set_parallel(false);
    let mut seed = 3u64;
    let x: Vec<_> = m
        .positions
        .iter()
        .map(|p| {
            [
                p[0] + 1e-4 * rng(&mut seed),
                p[1] + 1e-4 * rng(&mut seed),
                p[2],
            ]
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    pool.install(|| {
        let (mut fa, mut fb) = (vec![[0.0; 3]; x.len()], vec![[0.0; 3]; x.len()]);
        a.film.compute(&m.positions, &x, &mut fa);
        b.film.compute(&m.positions, &x, &mut fb);
        assert!(fa == fb, "forces differ");
        assert_eq!(
            a.film.strain_energy().to_bits(),
            b.film.strain_energy().to_bits()
        );
        for s in [&mut a, &mut b] {
            s.state.x.clone_from(&x);
            s.evaluate();
            let dt = 0.25 * s.film.stable_dt();
            for _ in 0..20 {
                s.substep(dt);
            }
        }
    });
    assert!(
        a.state.x == b.state.x && a.state.v == b.state.v,
        "runs differ"
    );
    let (da, db) = (a.diagnostics(), b.diagnostics());
    assert_eq!(da.strain_energy.to_bits(), db.strain_energy.to_bits());
    assert_eq!(da.kinetic_energy.to_bits(), db.kinetic_energy.to_bits());
}

#[test]
fn control_volume_pressure_follows_the_adiabat() {
    let t = mesh::tube(0.01, 0.05, 16, 12, true, [0.0; 3]);
    let v_tube = membrane::mesh::CappedVolume::new(&t.triangles)
        .unwrap()
        .volume(&t.positions, &t.triangles);
    let (p0, tank, kappa) = (1e4, 2e-5, 1.4);
    let load = PressureLoad::ControlVolume {
        pressure0: p0,
        volume0: tank + v_tube,
        tank_volume: tank,
        kappa,
    };
    let mut s = solver(&t, 0.0, 50.0, load);
    let dt = 0.9 * s.film.stable_dt();
    for _ in 0..500 {
        s.substep(dt);
    }
    let v = s.pressure.enclosed_volume(&s.state.x, &s.triangles);
    assert!(v > v_tube, "inflation grows the volume");
    let expected = p0 * ((tank + v_tube) / (tank + v)).powf(kappa);
    assert!((s.last_pressure - expected).abs() <= 1e-12 * p0);
    assert!(s.last_pressure < p0);
}

#[test]
fn coupler_forces_act_as_an_impulse_per_coupling_step() {
    // A free sphere under a uniform coupler force: after N coupling steps (each the kick
    // f_ext dt, then sub-steps of the film) the momentum is exactly N dt Σ f_ext (internal and
    // pressure forces cancel), whatever the number of sub-steps; the external work is the
    // kinetic energy the kicks added, so the energy balance closes (to 1e-6 here: a rigid
    // translation). A constant acceleration instead would report F·Δx, which exceeds the
    // kinetic energy gained by one step's worth (ratio (N+1)/N).
    let m = mesh::sphere(1.0, 2);
    for substeps in [1u32, 3] {
        // Unstressed, so the uniform kicks translate it rigidly (no strain, no wrinkle chatter).
        let mut s = solver(&m, 0.0, 0.0, PressureLoad::None);
        let f = [1e-3, -2e-3, 5e-4];
        for fe in s.state.f_ext.iter_mut() {
            *fe = f;
        }
        let nodes = s.state.x.len() as f64;
        // The wrinkle model's default safety (see `safety_for`).
        let dt = 0.25 * s.film.stable_dt() * substeps as f64;
        let e0 = s.film.strain_energy();
        let steps = 200;
        for _ in 0..steps {
            s.advance(dt, substeps);
        }
        let d = s.diagnostics();
        for k in 0..3 {
            let expect = steps as f64 * dt * nodes * f[k];
            assert!(
                (d.momentum[k] - expect).abs() <= 1e-9 * expect.abs(),
                "{substeps} sub-steps: P[{k}] = {:e}, expected {expect:e}",
                d.momentum[k]
            );
        }
        let stored = d.strain_energy - e0 + d.kinetic_energy;
        assert!(d.external_work > 0.0);
        assert!(
            (stored - d.external_work).abs() <= 1e-6 * d.external_work,
            "{substeps} sub-steps: stored {stored:e} vs work {:e}",
            d.external_work
        );
    }
}
