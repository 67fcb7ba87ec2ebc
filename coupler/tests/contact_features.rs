//! Face, edge and vertex hits on a curved mesh, the fallback branch (paper step 4), the sign of
//! penetration for elements a particle is far "behind", open boundaries and input errors.

use coupler::contact::testmesh::{flat_patch, icosphere};
use coupler::contact::vec3::{add, dot, norm, normalize, scale, sub, tri_normal};
use coupler::contact::{
    ContactError, ContactForces, ContactModel, ContactParams, ContactSearch, FallbackRule,
};
use protocol::geometry::TriMesh;

const EPS: f64 = 7000.0;

fn params(rule: FallbackRule) -> ContactParams {
    ContactParams {
        model: ContactModel::Paper,
        restitution: 1.0,
        penalty: EPS,
        offset: 0.0,
        max_depth: 2e-3,
        fallback: rule,
    }
}

fn unit_normal(m: &TriMesh, t: usize) -> [f64; 3] {
    let x = m.triangles[t].map(|i| m.positions[i as usize]);
    normalize(tri_normal(x[0], x[1], x[2]))
}

/// Force on one particle at `s` and the stats.
fn probe(m: &TriMesh, rule: FallbackRule, s: [f64; 3]) -> ContactForces {
    let mut search = ContactSearch::new(&m.triangles, m.positions.len(), params(rule)).unwrap();
    let mut out = ContactForces::default();
    search.compute(&m.positions, &[s], &[7], &mut out).unwrap();
    out
}

fn force_of(out: &ContactForces) -> [f64; 3] {
    out.particle_forces.first().copied().unwrap_or([0.0; 3])
}

fn rel_err(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm(sub(a, b)) / norm(b)
}

/// Triangles sharing the edge (a, b).
fn edge_faces(m: &TriMesh, a: u32, b: u32) -> Vec<usize> {
    (0..m.triangles.len())
        .filter(|&t| m.triangles[t].contains(&a) && m.triangles[t].contains(&b))
        .collect()
}

#[test]
fn face_hits_give_the_plane_penalty_force() {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let d = 0.3e-3;
    for t in (0..m.triangles.len()).step_by(7) {
        let x = m.triangles[t].map(|i| m.positions[i as usize]);
        let centroid = scale(add(add(x[0], x[1]), x[2]), 1.0 / 3.0);
        let z = unit_normal(&m, t);
        // off-centre point inside the triangle, pushed d behind it (outside the sphere)
        let p = add(
            scale(centroid, 0.7),
            add(scale(x[0], 0.2), scale(x[1], 0.1)),
        );
        let s = sub(p, scale(z, d));
        let out = probe(&m, FallbackRule::ClosestFeature, s);
        assert_eq!(out.stats.contacts, 1);
        assert_eq!(
            out.stats.fallback_contacts, 0,
            "face hit must not use the fallback"
        );
        let exact = scale(z, EPS * d);
        assert!(rel_err(force_of(&out), exact) < 1e-9, "triangle {t}");
        assert!((out.stats.max_penetration - d).abs() < 1e-12);
        assert!((out.stats.penalty_energy - 0.5 * EPS * d * d).abs() < 1e-9 * EPS * d * d);
    }
}

#[test]
fn edge_hits_use_the_fallback_and_match_the_exact_surface() {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let d = 0.3e-3;
    let mut tested = 0;
    for t in (0..m.triangles.len()).step_by(11) {
        let [a, b, _] = m.triangles[t];
        let faces = edge_faces(&m, a, b);
        assert_eq!(faces.len(), 2);
        let ne = normalize(add(unit_normal(&m, faces[0]), unit_normal(&m, faces[1])));
        let mid = scale(add(m.positions[a as usize], m.positions[b as usize]), 0.5);
        let s = sub(mid, scale(ne, d));
        // S is behind both planes and projects into neither: the paper's leak situation
        let out = probe(&m, FallbackRule::ClosestFeature, s);
        assert_eq!(out.stats.contacts, 1);
        assert_eq!(
            out.stats.fallback_contacts, 1,
            "edge hit must use the fallback"
        );
        assert!(rel_err(force_of(&out), scale(ne, EPS * d)) < 1e-9);
        // the paper's average: close to the edge both faces see g = −d' cos(α/2) and no other
        // neighbour plane is behind S ⇒ ε d' cos²(α/2) along n_e (weaker than the exact ε d')
        let cos_half = dot(ne, unit_normal(&m, faces[0]));
        let d_small = 0.05e-3;
        let out = probe(&m, FallbackRule::PaperAverage, sub(mid, scale(ne, d_small)));
        assert_eq!(out.stats.fallback_contacts, 1);
        let paper = scale(ne, EPS * d_small * cos_half * cos_half);
        assert!(
            rel_err(force_of(&out), paper) < 1e-9,
            "{:?} {paper:?}",
            force_of(&out)
        );
        assert!(
            cos_half < 0.9999,
            "the curved mesh makes the two rules differ"
        );
        tested += 1;
    }
    assert!(tested > 10);
}

#[test]
fn vertex_hits_use_the_fallback_and_match_the_exact_surface() {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let d = 0.3e-3;
    for v in (0..m.positions.len()).step_by(9) {
        // angle-weighted normal; for a convex vertex it lies in the normal cone
        let mut n = [0.0; 3];
        for (t, tri) in m.triangles.iter().enumerate() {
            if let Some(k) = tri.iter().position(|&i| i as usize == v) {
                let a = m.positions[tri[k] as usize];
                let b = m.positions[tri[(k + 1) % 3] as usize];
                let c = m.positions[tri[(k + 2) % 3] as usize];
                let ang = dot(normalize(sub(b, a)), normalize(sub(c, a))).acos();
                n = add(n, scale(unit_normal(&m, t), ang));
            }
        }
        let n = normalize(n);
        let s = sub(m.positions[v], scale(n, d));
        let out = probe(&m, FallbackRule::ClosestFeature, s);
        assert_eq!(out.stats.contacts, 1, "vertex {v}");
        assert_eq!(out.stats.fallback_contacts, 1);
        assert!(
            rel_err(force_of(&out), scale(n, EPS * d)) < 1e-9,
            "vertex {v}"
        );
        // the reaction acts on the vertex alone
        let nf = &out.node_forces[v];
        assert!(rel_err(*nf, scale(n, -EPS * d)) < 1e-9);
        // the paper's average pushes the same way, weaker by about cos² of the cone angle
        let out = probe(&m, FallbackRule::PaperAverage, s);
        let f = force_of(&out);
        assert!(dot(f, n) > 0.9 * EPS * d && dot(f, n) < EPS * d * (1.0 + 1e-12));
    }
}

#[test]
fn analytic_sphere_is_reproduced_on_a_fine_mesh() {
    // particle d behind the exact sphere along a radius: the force approaches ε d (−r̂) as the
    // mesh is refined. The magnitude is off by the sagitta (≈ edge²/8R) relative to d, the
    // direction by the angle between face normal and radius (≲ edge/R).
    let r = 10e-3;
    let m = icosphere(5, r, [0.0; 3]);
    let edge = norm(sub(
        m.positions[m.triangles[0][0] as usize],
        m.positions[m.triangles[0][1] as usize],
    ));
    let d = 0.5e-3;
    let mut rng = coupler::contact::rng::SplitMix64::new(3);
    let mut search = ContactSearch::new(
        &m.triangles,
        m.positions.len(),
        params(FallbackRule::ClosestFeature),
    )
    .unwrap();
    let mut out = ContactForces::default();
    for _ in 0..50 {
        let u = rng.unit_vector();
        search
            .compute(&m.positions, &[scale(u, r + d)], &[0], &mut out)
            .unwrap();
        let f = force_of(&out);
        assert!((norm(f) - EPS * d).abs() < 0.01 * EPS * d, "{f:?}");
        let cos = -dot(f, u) / norm(f);
        assert!(
            cos.min(1.0).acos() < edge / r,
            "angle {} vs {}",
            cos.acos(),
            edge / r
        );
    }
}

/// A steep pyramid whose apex points into the gas: near the apex a gas particle can be well
/// in front of one face yet behind the plane of the opposite face (g < 0 there) and project
/// into no face. It is not penetrating and must feel no force.
#[test]
fn particle_far_behind_a_distant_face_plane_is_not_pulled() {
    let (hw, h) = (1e-3, 5e-3);
    let positions = vec![
        [0.0, 0.0, h],
        [hw, -hw, 0.0],
        [hw, hw, 0.0],
        [-hw, hw, 0.0],
        [-hw, -hw, 0.0],
    ];
    // normals outward (gas outside the pyramid)
    let triangles = vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
    let m = TriMesh {
        positions,
        triangles,
        fixed: vec![],
    };
    let z: Vec<[f64; 3]> = (0..4).map(|t| unit_normal(&m, t)).collect();
    assert!(z[0][0] > 0.9, "face 0 faces +x: {:?}", z[0]);
    let sum = add(add(z[0], z[1]), add(z[2], z[3]));
    let u = normalize(add(z[0], scale(sum, 0.2)));
    let apex = m.positions[0];
    let s = add(apex, scale(u, 0.5e-3));
    let g_opposite = dot(sub(s, apex), z[2]);
    assert!(
        g_opposite < -1e-4,
        "setup: S is behind the opposite face's plane"
    );
    assert!(
        dot(sub(s, apex), z[0]) > 1e-4,
        "setup: S is in front of face 0"
    );
    for rule in [FallbackRule::ClosestFeature, FallbackRule::PaperAverage] {
        let out = probe(&m, rule, s);
        assert_eq!(
            out.stats.contacts, 0,
            "{rule:?}: gas particle must not be pulled"
        );
        assert!(out.node_forces.iter().all(|f| *f == [0.0; 3]));
    }
    // inside the pyramid's solid it is penetrating: pushed out through the nearest face
    let s = [0.2e-3, 0.0, 3e-3];
    let out = probe(&m, FallbackRule::ClosestFeature, s);
    assert_eq!(out.stats.contacts, 1);
    let g0 = dot(sub(s, apex), z[0]);
    assert!(g0 < 0.0);
    assert!(rel_err(force_of(&out), scale(z[0], -EPS * g0)) < 1e-9);
}

#[test]
fn open_patch_edge_gives_no_contact_beside_the_sheet() {
    let m = flat_patch(4, 10e-3, 0.0);
    // below the plane but beside the patch: not through the sheet
    let out = probe(&m, FallbackRule::ClosestFeature, [5.5e-3, 0.0, -0.2e-3]);
    assert_eq!(out.stats.contacts, 0);
    // below the patch interior: penetrating, pushed up
    let out = probe(&m, FallbackRule::ClosestFeature, [1.1e-3, 0.3e-3, -0.2e-3]);
    assert_eq!(out.stats.contacts, 1);
    assert!(rel_err(force_of(&out), [0.0, 0.0, EPS * 0.2e-3]) < 1e-9);
    // above it: free
    let out = probe(&m, FallbackRule::ClosestFeature, [1.1e-3, 0.3e-3, 0.2e-3]);
    assert_eq!(out.stats.contacts, 0);
}

#[test]
fn offset_makes_contact_before_the_surface() {
    let m = flat_patch(4, 10e-3, 0.0);
    let p = ContactParams {
        offset: 0.1e-3,
        ..params(FallbackRule::ClosestFeature)
    };
    let mut search = ContactSearch::new(&m.triangles, m.positions.len(), p).unwrap();
    let mut out = ContactForces::default();
    search
        .compute(&m.positions, &[[0.3e-3, 0.2e-3, 0.04e-3]], &[0], &mut out)
        .unwrap();
    assert_eq!(out.stats.contacts, 1);
    assert!(rel_err(out.particle_forces[0], [0.0, 0.0, EPS * 0.06e-3]) < 1e-9);
}

#[test]
fn bad_meshes_and_inputs_are_errors() {
    let mut m = icosphere(1, 1.0, [0.0; 3]);
    m.triangles[5].swap(1, 2);
    let e = ContactSearch::new(
        &m.triangles,
        m.positions.len(),
        params(FallbackRule::ClosestFeature),
    );
    assert!(
        matches!(e, Err(ContactError::InconsistentWinding { .. })),
        "{e:?}"
    );
    let tris = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
    let e = ContactSearch::new(&tris, 5, params(FallbackRule::ClosestFeature));
    assert!(
        matches!(e, Err(ContactError::NonManifoldEdge { count: 3, .. })),
        "{e:?}"
    );
    let e = ContactSearch::new(&[[0, 1, 9]], 3, params(FallbackRule::ClosestFeature));
    assert!(matches!(
        e,
        Err(ContactError::NodeOutOfRange { node: 9, .. })
    ));
    let e = ContactSearch::new(&[[0, 1, 1]], 3, params(FallbackRule::ClosestFeature));
    assert!(matches!(e, Err(ContactError::RepeatedNode { .. })));
    let bad = ContactParams {
        model: ContactModel::Paper,
        restitution: 1.0,
        penalty: -1.0,
        ..params(FallbackRule::ClosestFeature)
    };
    let e = ContactSearch::new(&[[0, 1, 2]], 3, bad);
    assert!(matches!(
        e,
        Err(ContactError::Parameter {
            name: "penalty",
            ..
        })
    ));
    let bad = ContactParams {
        max_depth: f64::NAN,
        ..params(FallbackRule::ClosestFeature)
    };
    assert!(ContactSearch::new(&[[0, 1, 2]], 3, bad).is_err());
    let m = flat_patch(2, 1.0, 0.0);
    let mut s = ContactSearch::new(
        &m.triangles,
        m.positions.len(),
        params(FallbackRule::ClosestFeature),
    )
    .unwrap();
    let mut out = ContactForces::default();
    let e = s.compute(&m.positions[..3], &[[0.0; 3]], &[0], &mut out);
    assert!(matches!(e, Err(ContactError::NodeCount { .. })));
    let e = s.compute(&m.positions, &[[0.0; 3]], &[0, 1], &mut out);
    assert!(matches!(e, Err(ContactError::IdCount { .. })));
    let e = s.compute(&m.positions, &[[0.0, f64::NAN, 0.0]], &[17], &mut out);
    assert!(
        matches!(e, Err(ContactError::NonFinite { index: 17, .. })),
        "{e:?}"
    );
    let mut bad_nodes = m.positions.clone();
    bad_nodes[2][0] = f64::INFINITY;
    let e = s.compute(&bad_nodes, &[[0.0; 3]], &[0], &mut out);
    assert!(
        matches!(
            e,
            Err(ContactError::NonFinite {
                what: "node",
                index: 2,
                ..
            })
        ),
        "{e:?}"
    );
}
