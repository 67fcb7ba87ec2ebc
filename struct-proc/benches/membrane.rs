//! Element updates per second of the FEM membrane on a 10⁵-element tube.
//!
//! `cargo bench -p struct-proc --bench membrane` — criterion reports the throughput in
//! elements per second for one internal-force evaluation (serial and on the thread pool) and
//! for one full explicit sub-step (forces, pressure, update); and, on the paper's tube (20 × 24
//! and the cap, 1020 elements), the film self-contact's force pass with its pairs kept and with
//! them listed afresh, beside the film's own force pass.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use membrane::dynamics::ExplicitSolver;
use membrane::film::FilmForces;
use membrane::material::Film;
use membrane::membrane_film::MembraneFilm;
use membrane::mesh;
use protocol::geometry::TriMesh;
use protocol::setup::{Material, PressureLoad};
use std::hint::black_box;

/// A polyimide tube of `around × along` elements and its cap, `thickness` thick, inflated for
/// 200 sub-steps of `safety` × the stable step by a constant `pressure` so that its elements are
/// strained (taut and wrinkled ones); with film self-contact of gap `gap` if given.
fn inflated_tube(
    around: u32,
    along: u32,
    thickness: f64,
    pressure: f64,
    safety: f64,
    gap: Option<f64>,
) -> (TriMesh, ExplicitSolver<MembraneFilm>) {
    let m = mesh::tube(0.01, 0.058, around, along, true, [0.0; 3]);
    let material = Material {
        young: 3e9,
        poisson: 0.34,
        thickness,
        density: 1420.0,
    };
    let film =
        MembraneFilm::new(Film::new(&material, 0.0), true, &m.positions, &m.triangles).unwrap();
    let mut solver = ExplicitSolver::new(
        film,
        m.positions.clone(),
        m.triangles.clone(),
        &m.fixed,
        material.density,
        material.thickness,
        0.0,
        PressureLoad::Constant { pressure },
    )
    .unwrap();
    solver.safety = safety;
    if let Some(g) = gap {
        solver.enable_self_contact(g).unwrap();
    }
    for _ in 0..200 {
        let h = safety * solver.film.stable_dt();
        solver.substep(h);
    }
    (m, solver)
}

fn bench(c: &mut Criterion) {
    // 200 around × 250 along: 100 000 cylinder elements + the cap.
    let (m, mut solver) = inflated_tube(200, 250, 50e-6, 1e5, 0.9, None);
    let x = solver.state.x.clone();
    let mut f = vec![[0.0; 3]; x.len()];
    let ne = m.triangles.len() as u64;
    let mut g = c.benchmark_group("membrane");
    g.throughput(Throughput::Elements(ne));
    g.sample_size(20);
    for parallel in [false, true] {
        let mut film = solver.film.clone();
        film.set_parallel(parallel);
        let name = if parallel {
            "forces_parallel"
        } else {
            "forces_serial"
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                film.compute(&m.positions, black_box(&x), &mut f);
                black_box(&f);
            })
        });
    }
    let h = 0.5 * solver.film.stable_dt();
    g.bench_function("substep", |b| b.iter(|| solver.substep(black_box(h))));
    g.finish();
}

fn self_contact(c: &mut Criterion) {
    let (m, solver) = inflated_tube(20, 24, 15e-6, 5e4, 0.25, Some(1.5e-3));
    let x = solver.state.x.clone();
    let mut f = vec![[0.0; 3]; x.len()];
    let mut g = c.benchmark_group("self_contact");
    g.throughput(Throughput::Elements(m.triangles.len() as u64));
    let mut film = solver.film.clone();
    g.bench_function("film_forces_paper_tube", |b| {
        b.iter(|| {
            film.compute(&m.positions, black_box(&x), &mut f);
            black_box(&f);
        })
    });
    let mut sc = solver.self_contact.clone().unwrap();
    g.bench_function("kept_pairs", |b| {
        b.iter(|| {
            sc.add_forces(black_box(&x), &m.triangles, &mut f);
            black_box(&f);
        })
    });
    g.bench_function("listed_pairs", |b| {
        b.iter(|| {
            sc.forget_pairs();
            sc.add_forces(black_box(&x), &m.triangles, &mut f);
            black_box(&f);
        })
    });
    g.finish();
}

criterion_group!(benches, bench, self_contact);
criterion_main!(benches);
