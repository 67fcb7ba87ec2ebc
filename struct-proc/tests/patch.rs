//! Patch tests of the constant-strain triangle: homogeneous deformations are reproduced
//! exactly, rigid rotations give no stress (objectivity), and the nodal forces are the exact
//! gradient of the strain energy.

use membrane::element::Element;
use membrane::material::Film;
use membrane::mesh;
use membrane::vec3::{sub, V3};
use membrane::wrinkle::stress_point;

fn film(prestress: f64) -> Film {
    Film {
        young: 2.0e9,
        poisson: 0.3,
        thickness: 1e-4,
        density: 1400.0,
        prestress,
    }
}

/// An arbitrary (non-right) triangle, tilted out of the x–y plane.
fn reference() -> [V3; 3] {
    [[0.1, 0.2, 0.05], [1.3, 0.4, -0.1], [0.5, 1.1, 0.3]]
}

/// Applies the 3×3 map `f` to `p`.
fn map(f: [[f64; 3]; 3], p: V3) -> V3 {
    [
        f[0][0] * p[0] + f[0][1] * p[1] + f[0][2] * p[2],
        f[1][0] * p[0] + f[1][1] * p[1] + f[1][2] * p[2],
        f[2][0] * p[0] + f[2][1] * p[1] + f[2][2] * p[2],
    ]
}

/// Green–Lagrange strain of the element for positions `x`.
fn strain(el: &Element, x0: [V3; 3], x: [V3; 3]) -> [f64; 3] {
    let u = [sub(x[0], x0[0]), sub(x[1], x0[1]), sub(x[2], x0[2])];
    el.green_lagrange(el.displacement_gradient(u))
}

/// The exact strain of a homogeneous 3-D map F restricted to the element plane:
/// E = ½ (Gᵀ FᵀF G − I).
fn exact_strain(el: &Element, f: [[f64; 3]; 3]) -> [f64; 3] {
    let [g1, g2] = el.basis;
    let (fg1, fg2) = (map(f, g1), map(f, g2));
    let d = |a: V3, b: V3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    [
        0.5 * (d(fg1, fg1) - 1.0),
        0.5 * (d(fg2, fg2) - 1.0),
        0.5 * d(fg1, fg2),
    ]
}

fn rel_err(a: [f64; 3], b: [f64; 3]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(&b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn uniform_stretch_and_shear_are_exact() {
    let x0 = reference();
    let el = Element::new([0, 1, 2], x0).unwrap();
    let maps = [
        [[1.1, 0.0, 0.0], [0.0, 0.95, 0.0], [0.0, 0.0, 1.0]],
        [[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [[1.02, 0.01, -0.03], [0.02, 0.97, 0.05], [-0.01, 0.04, 1.01]],
    ];
    for f in maps {
        let x = x0.map(|p| map(f, p));
        let e = strain(&el, x0, x);
        let exact = exact_strain(&el, f);
        assert!(rel_err(e, exact) < 1e-10, "strain {e:?} vs {exact:?}");
        // Stress: SVK of the exact strain.
        let s = stress_point(&film(0.0), e, false).stress;
        let s_exact = film(0.0).elastic_stress(exact);
        assert!(rel_err(s, s_exact) < 1e-10);
    }
}

#[test]
fn rigid_rotation_gives_zero_stress_and_rotated_stretch_the_same_stress() {
    let x0 = reference();
    let el = Element::new([0, 1, 2], x0).unwrap();
    let film = film(0.0);
    // 90° about z, and 90° about an oblique axis (Rodrigues).
    let rz = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    let k = {
        let n = (1.0f64 + 4.0 + 9.0).sqrt();
        [1.0 / n, 2.0 / n, 3.0 / n]
    };
    let r_obl = [
        [k[0] * k[0], k[0] * k[1] - k[2], k[0] * k[2] + k[1]],
        [k[1] * k[0] + k[2], k[1] * k[1], k[1] * k[2] - k[0]],
        [k[2] * k[0] - k[1], k[2] * k[1] + k[0], k[2] * k[2]],
    ];
    let stretch = [[1.05, 0.02, 0.0], [0.0, 0.98, 0.01], [0.0, 0.0, 1.0]];
    let s_stretch = stress_point(&film, strain(&el, x0, x0.map(|p| map(stretch, p))), false);
    for r in [rz, r_obl] {
        let x = x0.map(|p| map(r, p));
        let e = strain(&el, x0, x);
        let sp = stress_point(&film, e, false);
        let smax = sp.stress.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(smax <= 1e-10 * film.young, "stress under rotation {smax}");
        let mut f = [[0.0; 3]; 3];
        let u = [sub(x[0], x0[0]), sub(x[1], x0[1]), sub(x[2], x0[2])];
        el.internal_forces(&film, true, u, &mut f);
        let fmax = f.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(fmax <= 1e-10 * film.young * film.thickness, "forces {fmax}");
        // A stretch followed by the rotation has the stress of the stretch alone.
        let xs = x0.map(|p| map(r, map(stretch, p)));
        let sp2 = stress_point(&film, strain(&el, x0, xs), false);
        assert!(rel_err(sp2.stress, s_stretch.stress) < 1e-10);
    }
}

#[test]
fn nodal_forces_are_the_energy_gradient() {
    let x0 = reference();
    let el = Element::new([0, 1, 2], x0).unwrap();
    for (wrinkling, f) in [
        (
            false,
            [[1.05, 0.02, 0.0], [0.01, 0.97, 0.02], [0.0, 0.03, 1.0]],
        ),
        (true, [[1.03, 0.04, 0.0], [0.0, 0.96, 0.0], [0.0, 0.0, 1.0]]),
    ] {
        let film = film(1e5);
        let x = x0.map(|p| map(f, p));
        let energy = |x: [V3; 3]| {
            let u = [sub(x[0], x0[0]), sub(x[1], x0[1]), sub(x[2], x0[2])];
            let mut g = [[0.0; 3]; 3];
            el.internal_forces(&film, wrinkling, u, &mut g)
                .energy_density
                * el.area
                * film.thickness
        };
        let u = [sub(x[0], x0[0]), sub(x[1], x0[1]), sub(x[2], x0[2])];
        let mut force = [[0.0; 3]; 3];
        el.internal_forces(&film, wrinkling, u, &mut force);
        let fscale = force.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-7;
        for a in 0..3 {
            for c in 0..3 {
                let (mut xp, mut xm) = (x, x);
                xp[a][c] += h;
                xm[a][c] -= h;
                let fd = -(energy(xp) - energy(xm)) / (2.0 * h);
                assert!(
                    (fd - force[a][c]).abs() <= 1e-6 * fscale,
                    "node {a} comp {c}: {fd} vs {} (wrinkling {wrinkling})",
                    force[a][c]
                );
            }
        }
    }
}

#[test]
fn mesh_patch_in_homogeneous_deformation_has_no_interior_residual() {
    use membrane::film::FilmForces;
    use membrane::membrane_film::MembraneFilm;
    let m = mesh::rectangle(1.0, 0.7, 5, 4);
    let film = film(0.0);
    let mut mf = MembraneFilm::new(film, true, &m.positions, &m.triangles).unwrap();
    let f = [[1.04, 0.01, 0.0], [0.02, 1.03, 0.0], [0.0, 0.0, 1.0]];
    let x: Vec<V3> = m.positions.iter().map(|p| map(f, *p)).collect();
    let mut forces = vec![[0.0; 3]; x.len()];
    mf.compute(&m.positions, &x, &mut forces);
    let scale = forces.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(scale > 0.0);
    for (i, fi) in forces.iter().enumerate() {
        if !m.fixed.contains(&(i as u32)) {
            let r = fi.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(r <= 1e-10 * scale, "interior node {i} residual {r}");
        }
    }
    // All elements see the same stress.
    let s0 = mf.stress(0);
    for e in 1..mf.elements.len() {
        let (a, b, _) = membrane::wrinkle::principal(mf.stress(e));
        let (a0, b0, _) = membrane::wrinkle::principal(s0);
        assert!((a - a0).abs() <= 1e-10 * a0.abs() && (b - b0).abs() <= 1e-10 * a0.abs());
    }
}
