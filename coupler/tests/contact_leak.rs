//! `closed-mesh-leak`: no particle crosses a closed mesh; the collision guard sees a particle
//! that jumps through the membrane; the gas-domain inside test.

use coupler::contact::domain::GasDomain;
use coupler::contact::testmesh::{icosphere, tube};
use coupler::contact::verification::closed_mesh_leak;
use coupler::contact::{ContactError, ContactForces, ContactParams, ContactSearch};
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

#[test]
fn guard_counts_a_particle_that_jumps_through_the_membrane() {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let mut s =
        ContactSearch::new(&m.triangles, m.positions.len(), ContactParams::paper(1e-3)).unwrap();
    let mut out = ContactForces::default();
    // particle 4 stays inside, particle 9 penetrates a little, particle 2 jumps far outside
    s.compute(
        &m.positions,
        &[[0.0; 3], [0.0, 0.0, 9.5e-3], [0.0, 9.0e-3, 0.0]],
        &[4, 9, 2],
        &mut out,
    )
    .unwrap();
    assert_eq!(out.stats.crossed, 0);
    s.compute(
        &m.positions,
        &[[1e-4, 0.0, 0.0], [0.0, 0.0, 10.2e-3], [0.0, 16e-3, 0.0]],
        &[4, 9, 2],
        &mut out,
    )
    .unwrap();
    assert_eq!(out.stats.contacts, 1, "particle 9 is held by the penalty");
    assert_eq!(out.stats.crossed, 1);
    assert_eq!(s.crossed_ids(), &[2]);
    assert!((out.stats.crossed_max_depth - 6e-3).abs() < 0.5e-3);
    // coming back inside clears it
    s.compute(
        &m.positions,
        &[[1e-4, 0.0, 0.0], [0.0, 0.0, 9.9e-3], [0.0, 5e-3, 0.0]],
        &[4, 9, 2],
        &mut out,
    )
    .unwrap();
    assert_eq!(out.stats.crossed, 0);
}

/// The swept guard's test is continuous in time: a membrane that sweeps over a resting
/// particle has crossed it; the path test (the default) does not see it.
#[test]
fn guard_sees_a_membrane_swept_over_a_resting_particle() {
    for swept in [false, true] {
        swept_over(swept);
    }
}

fn swept_over(swept: bool) {
    let m = icosphere(2, 10e-3, [0.0; 3]);
    let mut s =
        ContactSearch::new(&m.triangles, m.positions.len(), ContactParams::paper(1e-3)).unwrap();
    s.set_swept_guard(swept);
    let mut out = ContactForces::default();
    let p = [[0.0, 0.0, 8e-3]];
    s.compute(&m.positions, &p, &[7], &mut out).unwrap();
    assert_eq!((out.stats.contacts, out.stats.crossed), (0, 0));
    // The sphere shrinks to 5 mm in one step: the particle, at rest, is 3 mm outside now,
    // beyond the penalty's 1 mm reach.
    let small: Vec<[f64; 3]> = m.positions.iter().map(|x| x.map(|v| 0.5 * v)).collect();
    s.compute(&small, &p, &[7], &mut out).unwrap();
    assert_eq!(out.stats.contacts, 0);
    if !swept {
        assert_eq!(out.stats.crossed, 0, "the path test does not see a sweep");
        return;
    }
    assert_eq!(out.stats.crossed, 1);
    assert_eq!(s.crossed_ids(), &[7]);
    // Grown back over it, the particle is on the gas side again.
    s.compute(&m.positions, &p, &[7], &mut out).unwrap();
    assert_eq!(out.stats.crossed, 0);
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
