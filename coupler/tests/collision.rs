//! The collision response: no particle ends a step behind the film, whatever its speed, the
//! film's motion or its folds; the impulse conserves momentum and kinetic energy.

use coupler::contact::collide::Collisions;
use coupler::contact::rng::SplitMix64;
use coupler::contact::testmesh::flat_patch;
use coupler::contact::{ContactModel, ContactParams, ContactSearch, FallbackRule};
use protocol::geometry::TriMesh;

const DT: f64 = 1e-6;
const SPEED: f64 = 3000.0;
const M_P: f64 = 1.0e-7;
const M_NODE: f64 = 4.0e-7;

/// A 20 mm sheet folded along x = 0 into a V of opening angle 2(90° − α), its gas side (the
/// sheet's +z normals) inside the V; `lift` moves it up (toward the particles).
fn folded(alpha: f64, lift: f64) -> TriMesh {
    let mut m = flat_patch(8, 20e-3, 0.0);
    for p in m.positions.iter_mut() {
        let x = p[0];
        *p = [
            x.signum() * x.abs() * alpha.cos(),
            p[1],
            x.abs() * alpha.sin() + lift,
        ];
    }
    m
}

/// Whether `p` is inside the V (in front of both halves at the fold's position `m`).
fn inside(m: &TriMesh, p: [f64; 3], alpha: f64) -> bool {
    let lift = m.positions[4][2]; // node (i = 4, j = 0) lies on the crease x = 0
    let (s, c) = (alpha.sin(), alpha.cos());
    let z = p[2] - lift;
    // half x > 0 has inward normal (−sin α, 0, cos α), half x < 0 (sin α, 0, cos α)
    -s * p[0] + c * z >= 0.0 && s * p[0] + c * z >= 0.0
}

struct Outcome {
    /// Particles found behind the film (outside the V) after some step.
    escaped: usize,
    returned: u64,
    unresolved: u64,
    /// Largest relative error of the total momentum and kinetic energy over the run.
    momentum_error: f64,
    energy_error: f64,
}

/// Particles inside the V shot at `SPEED` toward the crease while the fold moves up at 20 m/s
/// and closes (α from 75° to 85°) over `steps` steps of 1 µs; the film nodes are free (mass
/// `M_NODE`) and take the impulses. With `respond` off the particles are only counted.
fn shoot(respond: bool, steps: usize) -> Outcome {
    let n = 400;
    let alpha = |k: usize| (75.0 + 10.0 * k as f64 / steps as f64).to_radians();
    let mesh0 = folded(alpha(0), 0.0);
    let params = ContactParams {
        model: ContactModel::Band,
        penalty: 1e3,
        offset: 0.2e-3,
        max_depth: 0.0,
        fallback: FallbackRule::ClosestFeature,
        restitution: 1.0,
    };
    let mut search = ContactSearch::new(&mesh0.triangles, mesh0.positions.len(), params).unwrap();
    let mut rng = SplitMix64::new(3);
    let mut x: Vec<[f64; 3]> = Vec::new();
    while x.len() < n {
        let p = [
            rng.range(-3e-3, 3e-3),
            rng.range(-8e-3, 8e-3),
            rng.range(4e-3, 9e-3),
        ];
        if inside(&mesh0, p, alpha(0)) {
            x.push(p);
        }
    }
    // toward the crease (down), with a sideways part
    let mut v: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            let d = [rng.range(-1.0, 1.0), rng.range(-0.3, 0.3), -1.0];
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            d.map(|c| SPEED * c / l)
        })
        .collect();
    let ids: Vec<u32> = (0..n as u32).collect();
    let inv_mp = vec![1.0 / M_P; n];
    let inv_mn = vec![1.0 / M_NODE; mesh0.positions.len()];
    let mut nodes = mesh0.positions.clone();
    let mut node_v = vec![[0.0; 3]; nodes.len()];
    let mut col = Collisions::default();
    let total = |v: &[[f64; 3]], nv: &[[f64; 3]]| {
        let mut p = [0.0; 3];
        let mut e = 0.0;
        for (vs, m) in [(v, M_P), (nv, M_NODE)] {
            for q in vs {
                for k in 0..3 {
                    p[k] += m * q[k];
                }
                e += 0.5 * m * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
            }
        }
        (p, e)
    };
    search
        .respond(
            &nodes, &node_v, &inv_mn, &mut x, &mut v, &ids, &inv_mp, respond, &mut col,
        )
        .unwrap();
    let mut out = Outcome {
        escaped: 0,
        returned: 0,
        unresolved: 0,
        momentum_error: 0.0,
        energy_error: 0.0,
    };
    let mut escaped = vec![false; n];
    for k in 1..=steps {
        // The film's prescribed motion (its velocity is what the impulses act on) and the
        // particles' drift.
        let next = folded(alpha(k), 20.0 * DT * k as f64).positions;
        for i in 0..nodes.len() {
            for c in 0..3 {
                node_v[i][c] = (next[i][c] - nodes[i][c]) / DT;
            }
        }
        nodes = next;
        for i in 0..n {
            for c in 0..3 {
                x[i][c] += DT * v[i][c];
            }
        }
        let (p0, e0) = total(&v, &node_v);
        search
            .respond(
                &nodes, &node_v, &inv_mn, &mut x, &mut v, &ids, &inv_mp, respond, &mut col,
            )
            .unwrap();
        // The impulses on the nodes, as the structure would apply them.
        let mut nv = node_v.clone();
        for (q, j) in nv.iter_mut().zip(&col.node_impulses) {
            for c in 0..3 {
                q[c] += j[c] / M_NODE;
            }
        }
        let (p1, e1) = total(&v, &nv);
        let scale_p = M_P * SPEED * n as f64;
        for c in 0..3 {
            out.momentum_error = out.momentum_error.max((p1[c] - p0[c]).abs() / scale_p);
        }
        out.energy_error = out.energy_error.max((e1 - e0).abs() / e0);
        out.returned += col.stats.returned;
        out.unresolved += col.stats.unresolved;
        let m = TriMesh {
            positions: nodes.clone(),
            ..mesh0.clone()
        };
        let lift = 20.0 * DT * k as f64;
        for i in 0..n {
            // Within the sheet's extent (beyond it a particle has flown off the fold's open
            // sides, which is no crossing).
            let in_sheet = x[i][1].abs() < 9.5e-3 && x[i][2] - lift < 9.5e-3 * alpha(k).sin();
            if in_sheet && !inside(&m, x[i], alpha(k)) {
                escaped[i] = true;
            }
        }
    }
    out.escaped = escaped.iter().filter(|&&e| e).count();
    out
}

/// Shot at 3000 m/s (3 mm a step, ten times the fold's width near the crease) at a folding,
/// moving film: every particle stays on the gas side, most after several impacts; without the
/// response most leave through the film.
#[test]
fn a_particle_shot_at_3000_m_per_s_at_a_moving_folded_film_does_not_cross_it() {
    let with = shoot(true, 12);
    assert!(with.returned > 400, "returned {}", with.returned);
    assert_eq!(with.unresolved, 0);
    assert_eq!(with.escaped, 0, "particles outside the fold");
    assert!(with.momentum_error < 1e-12, "{}", with.momentum_error);
    assert!(with.energy_error < 1e-10, "{}", with.energy_error);
    let without = shoot(false, 12);
    assert!(
        without.escaped > 200,
        "{} escaped without the response",
        without.escaped
    );
    assert!(without.unresolved > 200);
}
