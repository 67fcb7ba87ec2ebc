//! `closed-mesh-leak`: no particle crosses a closed mesh; the collision response returns a
//! particle that jumps through the membrane or that the membrane sweeps over; the gas-domain
//! inside test.

use coupler::contact::collide::Collisions;
use coupler::contact::domain::GasDomain;
use coupler::contact::testmesh::{icosphere, tube};
use coupler::contact::verification::closed_mesh_leak;
use coupler::contact::{ContactError, ContactModel, ContactParams, ContactSearch, FallbackRule};
use protocol::geometry::Aabb;

#[test]
fn closed_mesh_leak_quick_has_no_crossing() {
    let r = closed_mesh_leak(true);
    assert_eq!(r.name, "closed-mesh-leak");
    assert!(r.passed, "{r:?}");
    assert_eq!(r.value, 0.0);
    let extra = |k: &str| r.extra.iter().find(|e| e.0 == k).map(|e| e.1).unwrap();
    assert!(extra("contacts") > 10_000.0, "{r:?}");
    assert!(
        extra("fallback_contacts") > 100.0,
        "ridges and valleys must be hit: {r:?}"
    );
    assert!(extra("energy_drift_sphere") < 0.05, "{r:?}");
}

/// The band contact of the paper's penalty on a sphere of radius 10 mm (band 1 mm).
fn sphere_search() -> (protocol::geometry::TriMesh, ContactSearch) {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let params = ContactParams {
        model: ContactModel::Band,
        penalty: 7000.0,
        offset: 1e-3,
        max_depth: 0.0,
        fallback: FallbackRule::ClosestFeature,
        restitution: 1.0,
    };
    let s = ContactSearch::new(&m.triangles, m.positions.len(), params).unwrap();
    (m, s)
}

/// One step of the collision response for particles `ids` moving to `x` (velocity `v`) on the
/// film at `nodes` (fixed: infinite node masses).
fn step(
    s: &mut ContactSearch,
    nodes: &[[f64; 3]],
    x: &mut [[f64; 3]],
    v: &mut [[f64; 3]],
    ids: &[u32],
) -> Collisions {
    let mut c = Collisions::default();
    let still = vec![[0.0; 3]; nodes.len()];
    let fixed = vec![0.0; nodes.len()];
    let inv_m = vec![1.0 / 1e-7; 16];
    s.respond(nodes, &still, &fixed, x, v, ids, &inv_m, true, &mut c)
        .unwrap();
    c
}

/// A particle that jumps from inside a sphere to 6 mm outside in one step is returned inside,
/// mirrored, its normal velocity reversed; the others are left alone.
#[test]
fn a_particle_that_jumps_through_the_membrane_is_returned() {
    let (m, mut s) = sphere_search();
    let ids = [4, 9, 2];
    let mut x = [[0.0; 3], [0.0, 0.0, 9.5e-3], [0.0, 9.0e-3, 0.0]];
    let mut v = [[0.0; 3]; 3];
    let c = step(&mut s, &m.positions, &mut x, &mut v, &ids);
    assert_eq!(c.stats.returned, 0, "the first report only records");
    let mut x = [[1e-4, 0.0, 0.0], [0.0, 0.0, 9.8e-3], [0.0, 16e-3, 0.0]];
    let mut v = [[0.0; 3], [0.0, 0.0, 300.0], [0.0, 7000.0, 0.0]];
    let c = step(&mut s, &m.positions, &mut x, &mut v, &ids);
    assert_eq!((c.stats.returned, c.stats.unresolved), (1, 0));
    assert_eq!(c.ids, vec![2]);
    assert!(x[2][1] > 0.0 && x[2][1] < 10e-3, "{:?}", x[2]);
    assert!(
        (x[2][1] - 4e-3).abs() < 0.4e-3,
        "mirrored ≈ 6 mm inside: {:?}",
        x[2]
    );
    // Elastic on a fixed film: the speed is kept; reflected about the facet it entered (an
    // icosphere's facet is tilted from the axis: the tangential part stays).
    let speed = (v[2][0].powi(2) + v[2][1].powi(2) + v[2][2].powi(2)).sqrt();
    assert!((speed - 7000.0).abs() < 1e-9 * 7000.0, "{:?}", v[2]);
    assert!(v[2][1] < -0.9 * 7000.0, "{:?}", v[2]);
    assert_eq!(x[1], [0.0, 0.0, 9.8e-3], "inside: untouched");
    let d = GasDomain::new(Aabb::EMPTY, &m.triangles, &[]).unwrap();
    assert_eq!(d.count_outside(&m.positions, &x).unwrap(), 0);
}

/// The test is continuous in time: a membrane that sweeps over a resting particle has crossed
/// it, and the particle is returned to the gas side (it ends in front of the shrunken sphere).
#[test]
fn a_membrane_swept_over_a_resting_particle_returns_it() {
    let (m, mut s) = sphere_search();
    let p = [0.0, 0.0, 8e-3];
    let (mut x, mut v) = ([p], [[0.0; 3]]);
    step(&mut s, &m.positions, &mut x, &mut v, &[7]);
    // The sphere shrinks to 5 mm in one step: the particle, at rest, would be 3 mm outside.
    let small: Vec<[f64; 3]> = m.positions.iter().map(|x| x.map(|v| 0.5 * v)).collect();
    let c = step(&mut s, &small, &mut x, &mut v, &[7]);
    assert_eq!((c.stats.returned, c.stats.unresolved), (1, 0));
    let d = GasDomain::new(Aabb::EMPTY, &m.triangles, &[]).unwrap();
    assert!(d.contains(&small, x[0]).unwrap(), "{:?}", x[0]);
}

#[test]
fn winding_number_inside_and_outside_a_sphere() {
    let m = icosphere(2, 1.0, [0.0; 3]);
    let d = GasDomain::new(Aabb::EMPTY, &m.triangles, &[]).unwrap();
    assert!((d.winding_number(&m.positions, [0.1, -0.2, 0.3]).unwrap() - 1.0).abs() < 1e-9);
    assert!(
        d.winding_number(&m.positions, [1.5, 0.0, 0.0])
            .unwrap()
            .abs()
            < 1e-9
    );
    assert!(d.contains(&m.positions, [0.0, 0.0, 0.95]).unwrap());
    assert!(!d.contains(&m.positions, [0.0, 0.0, 1.05]).unwrap());
}

#[test]
fn tank_and_capped_tube_form_the_gas_domain() {
    // open tube from z = 0 to 58 mm over a tank below z = 0
    let m = tube(10e-3, 58e-3, 24, 20, false);
    let tank = Aabb {
        min: [-13.5e-3, -13.5e-3, -27e-3],
        max: [13.5e-3, 13.5e-3, 0.0],
    };
    let mut ring = m.fixed.clone();
    let d = GasDomain::new(tank, &m.triangles, &ring).unwrap();
    let pts = [
        [0.0, 0.0, 30e-3],     // in the tube
        [5e-3, 0.0, 0.5e-3],   // in the tube near the open end
        [12e-3, 12e-3, -1e-3], // in the tank
        [0.0, 12e-3, 20e-3],   // beside the tube
        [0.0, 0.0, 60e-3],     // beyond the closed end
        [0.0, 0.0, -30e-3],    // below the tank
    ];
    let inside = [true, true, true, false, false, false];
    for (p, want) in pts.iter().zip(inside) {
        assert_eq!(d.contains(&m.positions, *p).unwrap(), want, "{p:?}");
    }
    assert_eq!(d.count_outside(&m.positions, &pts).unwrap(), 3);
    // the ring given the other way round gives the same domain
    ring.reverse();
    let d2 = GasDomain::new(tank, &m.triangles, &ring).unwrap();
    assert!((d2.winding_number(&m.positions, [0.0, 0.0, 1e-3]).unwrap() - 1.0).abs() < 1e-9);
    // a ring that is not the open end is an error
    let bad = GasDomain::new(tank, &m.triangles, &[0, 2, 4]);
    assert!(matches!(bad, Err(ContactError::CapRing(_))));
}

#[test]
fn ring_capped_tube_is_a_consistent_closed_mesh() {
    let m = coupler::contact::testmesh::tube_ring_caps(10e-3, 58e-3, 40, 30);
    ContactSearch::new(&m.triangles, m.positions.len(), ContactParams::paper(1e-3)).unwrap();
    let d = GasDomain::new(Aabb::EMPTY, &m.triangles, &[]).unwrap();
    assert!((d.winding_number(&m.positions, [1e-3, 2e-3, 30e-3]).unwrap() - 1.0).abs() < 1e-9);
    assert!(
        d.winding_number(&m.positions, [0.0, 0.0, 59e-3])
            .unwrap()
            .abs()
            < 1e-9
    );
}
