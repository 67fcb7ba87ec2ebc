//! Contact search time per step (docs/physics.md, "Contact"): 10⁵ particles against a 10⁴-node closed tube, and
//! 10³ particles near a 10⁵-node tube. Each iteration is one step: the element grid is rebuilt
//! from the node positions and every reported particle is resolved; particles alternate
//! between two positions 0.3 mm apart (≈ 300 m/s at dt = 1 µs), so the reach bound sees a
//! realistic travel.
//!
//! Run: `CARGO_TARGET_DIR=/work/target-contact cargo bench -p coupler --bench contact`

use coupler::contact::rng::SplitMix64;
use coupler::contact::testmesh::tube_ring_caps;
use coupler::contact::vec3::{add, scale};
use coupler::contact::{ContactForces, ContactParams, ContactSearch};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

const R: f64 = 10e-3;
const L: f64 = 58e-3;

/// Particles in the tube (radius up to 10.5 mm, so a few penetrate) or, if `shell`, within
/// ±0.5 mm of its side wall.
fn particles(n: usize, shell: bool, rng: &mut SplitMix64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| {
            let th = rng.range(0.0, std::f64::consts::TAU);
            let r = if shell {
                R + rng.range(-0.5e-3, 0.5e-3)
            } else {
                (R + 0.5e-3) * rng.uniform().sqrt()
            };
            [r * th.cos(), r * th.sin(), rng.range(0.5e-3, L - 0.5e-3)]
        })
        .collect()
}

fn bench_case(
    c: &mut Criterion,
    name: &str,
    n_around: usize,
    n_along: usize,
    n: usize,
    shell: bool,
) {
    let mesh = tube_ring_caps(R, L, n_around, n_along);
    let mut rng = SplitMix64::new(42);
    let a = particles(n, shell, &mut rng);
    let b: Vec<[f64; 3]> = a
        .iter()
        .map(|p| add(*p, scale(rng.unit_vector(), 0.3e-3)))
        .collect();
    let ids: Vec<u32> = (0..n as u32).collect();
    let params = ContactParams::paper(ContactParams::depth_for(700.0, 1.084e-7, 7000.0));
    let mut search = ContactSearch::new(&mesh.triangles, mesh.positions.len(), params).unwrap();
    let mut out = ContactForces::default();
    search.compute(&mesh.positions, &a, &ids, &mut out).unwrap();
    search.compute(&mesh.positions, &b, &ids, &mut out).unwrap();
    eprintln!(
        "{name}: {} nodes, {} triangles, {n} particles, {} contacts ({} fallback)",
        mesh.positions.len(),
        mesh.triangles.len(),
        out.stats.contacts,
        out.stats.fallback_contacts
    );
    let mut flip = false;
    c.bench_function(name, |bch| {
        bch.iter(|| {
            flip = !flip;
            let x = if flip { &a } else { &b };
            search.compute(&mesh.positions, x, &ids, &mut out).unwrap();
            black_box(out.stats.contacts)
        })
    });
}

fn contact(c: &mut Criterion) {
    bench_case(
        c,
        "contact_step/1e5_particles_1e4_nodes",
        96,
        104,
        100_000,
        false,
    );
    bench_case(
        c,
        "contact_step/1e3_particles_1e5_nodes",
        300,
        333,
        1_000,
        true,
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(5));
    targets = contact
}
criterion_main!(benches);
