//! Σ forces and Σ moments of the penalty coupling vanish (particle forces + nodal reactions)
//! for random contacts on a randomly deforming mesh, for both fallback rules; results are
//! bit-reproducible.

use coupler::contact::rng::SplitMix64;
use coupler::contact::testmesh::{icosphere, perturb, tube};
use coupler::contact::vec3::{add, cross, norm, normalize, scale, sub, tri_normal};
use coupler::contact::{ContactForces, ContactModel, ContactParams, ContactSearch, FallbackRule};
use protocol::geometry::TriMesh;

/// Random particles near the surface: a random point of a random triangle moved along the
/// normal by [−1.5, +0.5] mm (behind or in front) and jittered tangentially.
fn particles_near(m: &TriMesh, n: usize, rng: &mut SplitMix64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| {
            let t = (rng.next_u64() % m.triangles.len() as u64) as usize;
            let x = m.triangles[t].map(|i| m.positions[i as usize]);
            let (mut a, mut b) = (rng.uniform(), rng.uniform());
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let p = add(
                x[0],
                add(scale(sub(x[1], x[0]), a), scale(sub(x[2], x[0]), b)),
            );
            let z = normalize(tri_normal(x[0], x[1], x[2]));
            let jitter = scale(rng.unit_vector(), 0.3e-3);
            add(add(p, scale(z, rng.range(-1.5e-3, 0.5e-3))), jitter)
        })
        .collect()
}

fn check_balance(m: &TriMesh, x: &[[f64; 3]], out: &ContactForces, about: [f64; 3]) {
    let (mut f, mut mom) = ([0.0; 3], [0.0; 3]);
    let (mut f_scale, mut m_scale) = (0.0, 0.0);
    for (k, &id) in out.particle_ids.iter().enumerate() {
        let fp = out.particle_forces[k];
        let r = sub(x[id as usize], about);
        f = add(f, fp);
        mom = add(mom, cross(r, fp));
        f_scale += norm(fp);
        m_scale += norm(r) * norm(fp);
    }
    for (i, fnode) in out.node_forces.iter().enumerate() {
        let r = sub(m.positions[i], about);
        f = add(f, *fnode);
        mom = add(mom, cross(r, *fnode));
        f_scale += norm(*fnode);
        m_scale += norm(r) * norm(*fnode);
    }
    assert!(f_scale > 0.0);
    assert!(norm(f) <= 1e-12 * f_scale, "Σ F = {f:?} (scale {f_scale})");
    assert!(
        norm(mom) <= 1e-12 * m_scale,
        "Σ M = {mom:?} (scale {m_scale})"
    );
}

fn run(mut m: TriMesh, rule: FallbackRule, seed: u64) {
    let mut rng = SplitMix64::new(seed);
    let params = ContactParams {
        model: ContactModel::Paper,
        restitution: 1.0,
        penalty: 7000.0,
        offset: 0.0,
        max_depth: 3e-3,
        fallback: rule,
    };
    let mut search = ContactSearch::new(&m.triangles, m.positions.len(), params).unwrap();
    let mut out = ContactForces::default();
    let (mut contacts, mut fallback) = (0, 0);
    for _step in 0..5 {
        perturb(&mut m, 0.3e-3, &mut rng); // the mesh deforms between steps
        let x = particles_near(&m, 2000, &mut rng);
        let ids: Vec<u32> = (0..x.len() as u32).collect();
        search.compute(&m.positions, &x, &ids, &mut out).unwrap();
        contacts += out.stats.contacts;
        fallback += out.stats.fallback_contacts;
        for about in [[0.0; 3], [0.31, -0.27, 0.55], [-1e-3, 2e-3, 7e-3]] {
            check_balance(&m, &x, &out, about);
        }
    }
    assert!(contacts > 1000, "{contacts}");
    assert!(
        fallback > 20,
        "the fallback branch must be exercised: {fallback}"
    );
}

#[test]
fn momentum_is_conserved_on_a_deforming_sphere() {
    run(
        icosphere(2, 10e-3, [0.0; 3]),
        FallbackRule::ClosestFeature,
        11,
    );
    run(
        icosphere(2, 10e-3, [0.0; 3]),
        FallbackRule::PaperAverage,
        12,
    );
}

#[test]
fn momentum_is_conserved_on_a_deforming_tube() {
    run(
        tube(10e-3, 58e-3, 24, 30, true),
        FallbackRule::ClosestFeature,
        13,
    );
    run(
        tube(10e-3, 58e-3, 24, 30, true),
        FallbackRule::PaperAverage,
        14,
    );
}

#[test]
fn results_are_bit_identical_between_runs() {
    let mut m = icosphere(3, 10e-3, [0.0; 3]);
    let mut rng = SplitMix64::new(5);
    perturb(&mut m, 0.2e-3, &mut rng);
    let x = particles_near(&m, 3000, &mut rng);
    let ids: Vec<u32> = (0..x.len() as u32).rev().collect();
    let params = ContactParams::paper(3e-3);
    let go = || {
        let mut s = ContactSearch::new(&m.triangles, m.positions.len(), params).unwrap();
        let mut out = ContactForces::default();
        s.compute(&m.positions, &x, &ids, &mut out).unwrap();
        s.compute(&m.positions, &x, &ids, &mut out).unwrap();
        out
    };
    let (a, b) = (go(), go());
    assert!(a.stats.contacts > 100);
    assert_eq!(a.particle_ids, b.particle_ids);
    let bits = |v: &[[f64; 3]]| {
        v.iter()
            .flat_map(|f| f.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a.particle_forces), bits(&b.particle_forces));
    assert_eq!(bits(&a.node_forces), bits(&b.node_forces));
    assert_eq!(a.stats, b.stats);
}

#[test]
fn thread_count_does_not_change_the_bits() {
    let mut m = tube(10e-3, 58e-3, 24, 30, true);
    let mut rng = SplitMix64::new(8);
    perturb(&mut m, 0.3e-3, &mut rng);
    let x = particles_near(&m, 6000, &mut rng); // above the parallel threshold
    let ids: Vec<u32> = (0..x.len() as u32).collect();
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let params = ContactParams::paper(3e-3);
            let mut s = ContactSearch::new(&m.triangles, m.positions.len(), params).unwrap();
            let mut out = ContactForces::default();
            s.compute(&m.positions, &x, &ids, &mut out).unwrap();
            out
        })
    };
    let (a, b) = (go(1), go(2));
    assert!(a.stats.contacts > 100);
    let bits = |v: &[[f64; 3]]| {
        v.iter()
            .flat_map(|f| f.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(a.particle_ids, b.particle_ids);
    assert_eq!(bits(&a.particle_forces), bits(&b.particle_forces));
    assert_eq!(bits(&a.node_forces), bits(&b.node_forces));
}
