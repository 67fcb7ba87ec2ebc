//! Film self-contact: the forces are the exact gradient of the potential and conserve momentum;
//! two sheets thrown at each other bounce (and pass through each other without it), with the
//! energy conserved; a triangle folding over its neighbour is held open; the pairs do not
//! depend on how often they are listed; a gap the mesh does not allow at rest is refused with
//! the largest one it does; a coupling step shorter than the sub-step limit stiffens it.

use membrane::dynamics::ExplicitSolver;
use membrane::material::Film;
use membrane::membrane_film::MembraneFilm;
use membrane::mesh;
use membrane::self_contact::SelfContact;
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

/// Two free 0.1 m squares of 8 × 8 cells, the upper one `sep` above the lower and shifted by a
/// third of a cell (so that its nodes are over faces, not over nodes).
fn two_sheets(sep: f64) -> TriMesh {
    let a = mesh::rectangle(0.1, 0.1, 8, 8);
    let n = a.positions.len() as u32;
    let shift = 0.1 / 8.0 / 3.0;
    let mut m = TriMesh::default();
    m.positions.extend_from_slice(&a.positions);
    m.positions.extend(
        a.positions
            .iter()
            .map(|p| [p[0] + shift, p[1] + shift, sep]),
    );
    m.triangles.extend_from_slice(&a.triangles);
    m.triangles
        .extend(a.triangles.iter().map(|t| t.map(|v| v + n)));
    m
}

/// The wrinkling membrane of `m` (its fixed nodes held) at rest, at the wrinkle model's safety.
fn solver(m: &TriMesh) -> ExplicitSolver<MembraneFilm> {
    let film = MembraneFilm::new(
        Film::new(&material(), 0.0),
        true,
        &m.positions,
        &m.triangles,
    )
    .unwrap();
    let mut s = ExplicitSolver::new(
        film,
        m.positions.clone(),
        m.triangles.clone(),
        &m.fixed,
        material().density,
        material().thickness,
        0.0,
        PressureLoad::None,
    )
    .unwrap();
    s.safety = membrane::dynamics::safety_for(true);
    s
}

fn energy(s: &mut ExplicitSolver<MembraneFilm>) -> f64 {
    let d = s.diagnostics();
    d.kinetic_energy + d.strain_energy
}

#[test]
fn forces_are_the_gradient_of_the_potential_and_conserve_momentum() {
    let m = two_sheets(0.05);
    let n = m.positions.len();
    let gap = 3e-3;
    let mass: Vec<f64> = (0..n).map(|i| 1e-4 * (1.0 + (i % 5) as f64)).collect();
    let mut sc = SelfContact::new(gap, 1e-5, &mass, &m.positions, &m.triangles).unwrap();
    // Bring the upper sheet within the gap, tilted and warped, so that faces, edges and
    // vertices are all met.
    let mut x = m.positions.clone();
    for p in x.iter_mut().skip(n / 2) {
        p[2] = 1.2e-3 + 0.01 * p[0] + 4e-4 * (60.0 * p[1]).sin();
    }
    let mut f = vec![[0.0; 3]; n];
    sc.add_forces(&x, &m.triangles, &mut f);
    let st = sc.stats();
    assert!(st.active > 50, "{st:?}");
    assert!(st.closest > 0.0 && st.closest < gap);
    let (mut fsum, mut msum, mut fmax) = ([0.0f64; 3], [0.0f64; 3], 0.0f64);
    for (p, fi) in x.iter().zip(&f) {
        let c = [
            p[1] * fi[2] - p[2] * fi[1],
            p[2] * fi[0] - p[0] * fi[2],
            p[0] * fi[1] - p[1] * fi[0],
        ];
        for k in 0..3 {
            fsum[k] += fi[k];
            msum[k] += c[k];
        }
        fmax = fmax.max(fi.iter().map(|v| v.abs()).fold(0.0, f64::max));
    }
    assert!(fmax > 0.0);
    for k in 0..3 {
        assert!(fsum[k].abs() < 1e-12 * fmax * n as f64, "Σf {fsum:?}");
        assert!(
            msum[k].abs() < 1e-12 * fmax * 0.1 * n as f64,
            "Σx×f {msum:?}"
        );
    }
    // Central differences of the potential against the force, on nodes of both sheets.
    let e_at = |sc: &mut SelfContact, x: &[[f64; 3]]| {
        let mut g = vec![[0.0; 3]; n];
        sc.add_forces(x, &m.triangles, &mut g);
        sc.stats().energy
    };
    let mut checked = 0;
    for i in (0..n).step_by(7) {
        if f[i].iter().all(|v| *v == 0.0) {
            continue;
        }
        for k in 0..3 {
            let h = 1e-8;
            let mut xp = x.clone();
            xp[i][k] += h;
            let mut xm = x.clone();
            xm[i][k] -= h;
            let de = (e_at(&mut sc, &xp) - e_at(&mut sc, &xm)) / (2.0 * h);
            let scale = f[i].iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(
                (de + f[i][k]).abs() <= 1e-5 * scale,
                "node {i} axis {k}: −dπ/dx = {} vs f = {}",
                -de,
                f[i][k]
            );
            checked += 1;
        }
    }
    assert!(checked >= 30, "{checked}");
}

/// Two sheets 6 mm apart meeting at 2 m/s; returns (upper minus lower mean height at the end,
/// relative energy change, largest |total momentum|, smallest node–triangle distance seen).
fn throw_together(gap: Option<f64>) -> (f64, f64, f64, f64) {
    let m = two_sheets(6e-3);
    let n = m.positions.len();
    let mut s = solver(&m);
    if let Some(g) = gap {
        s.enable_self_contact(g).unwrap();
    }
    for (i, v) in s.state.v.iter_mut().enumerate() {
        v[2] = if i < n / 2 { 1.0 } else { -1.0 };
    }
    let e0 = energy(&mut s);
    let dt = 1e-4;
    let (mut p_max, mut closest) = (0.0f64, f64::INFINITY);
    for _ in 0..80 {
        let k = s.substeps_for(dt);
        s.advance(dt, k);
        let d = s.diagnostics();
        p_max = p_max.max(d.momentum.iter().map(|v| v.abs()).fold(0.0, f64::max));
        if let Some(sc) = &s.self_contact {
            closest = closest.min(sc.stats().closest);
        }
    }
    let z = |r: std::ops::Range<usize>| {
        let len = r.len() as f64;
        r.map(|i| s.state.x[i][2]).sum::<f64>() / len
    };
    let dz = z(n / 2..n) - z(0..n / 2);
    let e1 = energy(&mut s);
    (dz, (e1 - e0) / e0, p_max, closest)
}

#[test]
fn two_sheets_thrown_together_bounce_with_self_contact_and_pass_through_without() {
    // Without: after 8 ms at a closing speed of 2 m/s from 6 mm the upper sheet is 10 mm below.
    let (dz, _, _, _) = throw_together(None);
    assert!(dz < -5e-3, "passed through: upper − lower = {dz}");
    // With a 2 mm gap (the contact stops nodes meeting a layer below ≈ 9 m/s here): they bounce.
    let (dz, de, p_max, closest) = throw_together(Some(2e-3));
    assert!(dz > 6e-3, "bounced back apart: upper − lower = {dz}");
    assert!(closest > 0.5e-3 && closest < 2e-3, "closest {closest}");
    assert!(de.abs() < 5e-4, "energy change {de}");
    // Momentum starts at zero: only round-off.
    assert!(p_max < 1e-12, "momentum {p_max}");
}

#[test]
fn the_forces_do_not_depend_on_how_often_the_pairs_are_listed() {
    let m = two_sheets(6e-3);
    let n = m.positions.len();
    let mut s = solver(&m);
    s.enable_self_contact(2e-3).unwrap();
    for (i, v) in s.state.v.iter_mut().enumerate() {
        v[2] = if i < n / 2 { 1.0 } else { -1.0 };
    }
    let mut fresh = s.self_contact.clone().unwrap();
    let mut compared = 0;
    for _ in 0..60 {
        s.advance(1e-4, s.substeps_for(1e-4));
        let mut a = vec![[0.0; 3]; n];
        let kept = s.self_contact.as_mut().unwrap();
        kept.add_forces(&s.state.x, &s.triangles, &mut a);
        fresh.forget_pairs();
        let mut b = vec![[0.0; 3]; n];
        fresh.add_forces(&s.state.x, &s.triangles, &mut b);
        assert_eq!(a, b);
        assert_eq!(
            kept.stats().energy.to_bits(),
            fresh.stats().energy.to_bits()
        );
        compared += (fresh.stats().active > 0) as usize;
    }
    let kept = s.self_contact.as_ref().unwrap().stats();
    assert!(compared >= 5, "{compared} steps in contact");
    assert!(
        kept.listings < 60,
        "kept list rebuilt {} times",
        kept.listings
    );
}

#[test]
fn a_gap_the_mesh_does_not_allow_at_rest_is_refused_with_the_largest_it_does() {
    let m = two_sheets(5e-3);
    let mut s = solver(&m);
    let e = s.enable_self_contact(6e-3).unwrap_err();
    assert!(
        e.contains("allowed gap (0, 5.0000e-3) m"),
        "the sheets are 5 mm apart: {e}"
    );
    assert!(s.self_contact.is_none());
    s.enable_self_contact(4e-3).unwrap();
}

/// A square of two triangles hinged on its diagonal, folded 165° (one triangle nearly flat on
/// the other, strain-free) and closing at 3 m/s: returns the lowest height of the folding node
/// above the other triangle's plane over 3 ms.
fn fold_over(gap: Option<f64>) -> f64 {
    let a = 0.01;
    let m = TriMesh {
        positions: vec![[0.0, 0.0, 0.0], [a, 0.0, 0.0], [a, a, 0.0], [0.0, a, 0.0]],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        fixed: vec![0, 1, 2],
    };
    let mut s = solver(&m);
    if let Some(g) = gap {
        s.enable_self_contact(g).unwrap();
    }
    // Node 3 on its circle about the diagonal (centre c, radius r), at angle θ from flat
    // (θ = 180°: on node 1), moving toward θ = 180°.
    let (c, r) = ([0.5 * a, 0.5 * a, 0.0], a / 2f64.sqrt());
    let u = [-0.5f64.sqrt(), 0.5f64.sqrt(), 0.0]; // centre → node 3 when flat
    let th = 165f64.to_radians();
    let pos = |th: f64| {
        [
            c[0] + r * th.cos() * u[0],
            c[1] + r * th.cos() * u[1],
            r * th.sin(),
        ]
    };
    let mut st = s.state.clone();
    st.x[3] = pos(th);
    let v = 3.0;
    st.v[3] = [-v * th.sin() * u[0], -v * th.sin() * u[1], v * th.cos()];
    s.set_state(st).unwrap();
    let mut lowest = f64::INFINITY;
    for _ in 0..300 {
        s.advance(1e-5, s.substeps_for(1e-5));
        lowest = lowest.min(s.state.x[3][2]);
    }
    lowest
}

#[test]
fn a_triangle_folding_over_its_neighbour_is_held_open() {
    // The tension-field film carries no compression and has no bending stiffness: the fold
    // goes through (the triangle inverts) …
    let lowest = fold_over(None);
    assert!(lowest < -1e-3, "folded through: lowest {lowest}");
    // … unless the node meets its neighbour's triangle.
    let lowest = fold_over(Some(1.5e-3));
    assert!(
        lowest > 0.3e-3 && lowest < 1.5e-3,
        "held open: lowest {lowest}"
    );
}

#[test]
fn a_coupling_step_below_the_sub_step_limit_stiffens_the_contact_as_its_square() {
    let m = two_sheets(5e-3);
    let with = |dt: f64| {
        let mut s = solver(&m);
        s.enable_self_contact_within(4e-3, dt).unwrap();
        s
    };
    let mut a = solver(&m);
    a.enable_self_contact(4e-3).unwrap();
    let sc = |s: &ExplicitSolver<MembraneFilm>| {
        let c = s.self_contact.as_ref().unwrap();
        (c.stiffness_per_mass(), c.max_step())
    };
    let (k0, h0) = sc(&a);
    // A longer coupling step: the limit's contact, sub-cycled at the limit.
    let b = with(3.0 * h0);
    assert_eq!(sc(&b), (k0, h0));
    assert_eq!(b.substeps_for(3.0 * h0), a.substeps_for(3.0 * h0));
    // A quarter of the limit: one sub-step of it, and a contact 16 × stiffer (ω h = ½ kept).
    let c = with(0.25 * h0);
    let (k, h) = sc(&c);
    assert_eq!((h, c.substeps_for(0.25 * h0)), (0.25 * h0, 1));
    assert!((k / k0 - 16.0).abs() < 1e-9, "{}", k / k0);
    let stop = |s: &ExplicitSolver<MembraneFilm>| s.self_contact.as_ref().unwrap().stop_speed();
    assert!((stop(&c) / stop(&a) - 4.0).abs() < 1e-9);
}
