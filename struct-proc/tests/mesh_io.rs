//! Mesh generators, readers (Gmsh v2.2 / v4.1, OBJ), orientation and volume.

use membrane::mesh::{self, FixedGroup, MeshError};
use membrane::vec3::{area_vector, dot};
use std::path::PathBuf;

fn tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("membrane-mesh-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Two triangles on the unit square; the edge y = 0 (nodes 1, 2) in group "fixed".
const MSH2: &str = "$MeshFormat
2.2 0 8
$EndMeshFormat
$PhysicalNames
2
1 7 \"fixed\"
2 8 \"film\"
$EndPhysicalNames
$Nodes
5
1 0 0 0
2 1 0 0
3 1 1 0
4 0 1 0
9 5 5 5
$EndNodes
$Elements
3
1 1 2 7 1 1 2
2 2 2 8 1 1 2 3
3 2 2 8 1 1 3 4
$EndElements
";

const MSH4: &str = "$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
1
1 3 \"fixed\"
$EndPhysicalNames
$Entities
0 1 1 0
5 0 0 0 1 0 0 1 3 2 1 2
1 0 0 0 1 1 0 0 0
$EndEntities
$Nodes
2 4 1 4
1 5 0 2
1
2
0 0 0
1 0 0
2 1 0 2
3
4
1 1 0
0 1 0
$EndNodes
$Elements
2 3 1 3
1 5 1 1
1 1 2
2 1 2 2
2 1 2 3
3 1 3 4
$EndElements
";

#[test]
fn reads_gmsh_v2_with_fixed_group_and_drops_unused_nodes() {
    let m = mesh::read_msh(&tmp("a.msh", MSH2)).unwrap();
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.fixed, vec![0, 1]);
    let by_tag = mesh::read_msh_with(&tmp("b.msh", MSH2), &FixedGroup::Tag(8)).unwrap();
    assert_eq!(by_tag.fixed, vec![0, 1, 2, 3]);
}

#[test]
fn reads_gmsh_v4() {
    let m = mesh::read_msh(&tmp("c.msh", MSH4)).unwrap();
    assert_eq!(
        m.positions,
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0]
        ]
    );
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.fixed, vec![0, 1]);
}

#[test]
fn reads_obj_with_fan_triangulation_and_negative_indices() {
    let text = "# square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4 -2 -1\n";
    let m = mesh::read_obj(&tmp("a.obj", text)).unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    assert!(m.fixed.is_empty());
}

fn parse_error(r: Result<protocol::geometry::TriMesh, MeshError>) -> (usize, String) {
    match r {
        Err(MeshError::Parse {
            line,
            message,
            file,
        }) => {
            assert!(file.contains("bad"), "{file}");
            (line, message)
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn malformed_files_give_errors_with_file_and_line() {
    let (line, msg) = parse_error(mesh::read_msh(&tmp(
        "bad1.msh",
        &MSH2.replace("2 1 0 0\n", "2 x 0 0\n"),
    )));
    assert_eq!(line, 12);
    assert!(msg.contains("node"), "{msg}");
    let (line, msg) = parse_error(mesh::read_msh(&tmp(
        "bad2.msh",
        &MSH2.replace("3 2 2 8 1 1 3 4", "3 2 2 8 1 1 3 44"),
    )));
    assert_eq!(line, 21);
    assert!(msg.contains("undefined node 44"), "{msg}");
    let (_, msg) = parse_error(mesh::read_msh(&tmp(
        "bad3.msh",
        &MSH2.replace("2.2 0 8", "3.0 0 8"),
    )));
    assert!(msg.contains("version"), "{msg}");
    let (_, msg) = parse_error(mesh::read_msh(&tmp("bad4.msh", &MSH2[..MSH2.len() - 40])));
    assert!(!msg.is_empty());
    let (line, msg) = parse_error(mesh::read_obj(&tmp(
        "bad5.obj",
        "v 0 0 0\nv 1 0 0\nf 1 2 3\n",
    )));
    assert_eq!(line, 3);
    assert!(msg.contains("out of range"), "{msg}");
    let (line, _) = parse_error(mesh::read_obj(&tmp("bad6.obj", "v 0 0\n")));
    assert_eq!(line, 1);
    match mesh::read_obj(&tmp("bad7.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 2\n")) {
        Err(MeshError::Invalid { message, .. }) => assert!(message.contains("repeats")),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        mesh::read_obj(std::path::Path::new("/nonexistent/x.obj")),
        Err(MeshError::Io { .. })
    ));
    // Arbitrary bytes never panic.
    for cut in (0..MSH4.len()).step_by(7) {
        let _ = mesh::read_msh(&tmp("bad8.msh", &MSH4[..cut]));
    }
}

/// Every triangle's area vector points to the gas side given by `gas`.
fn assert_gas_side(m: &protocol::geometry::TriMesh, gas: impl Fn([f64; 3]) -> [f64; 3]) {
    for t in &m.triangles {
        let x = t.map(|v| m.positions[v as usize]);
        let c = [
            (x[0][0] + x[1][0] + x[2][0]) / 3.0,
            (x[0][1] + x[1][1] + x[2][1]) / 3.0,
            (x[0][2] + x[1][2] + x[2][2]) / 3.0,
        ];
        assert!(
            dot(area_vector(x[0], x[1], x[2]), gas(c)) > 0.0,
            "triangle {t:?}"
        );
    }
}

#[test]
fn generators_are_consistently_wound_toward_the_gas() {
    let t = mesh::tube(0.01, 0.058, 20, 24, true, [0.0, 0.0, 0.03]);
    mesh::check_winding(&t.triangles).unwrap();
    t.validate().unwrap();
    assert_eq!(t.fixed.len(), 20);
    assert!(t
        .fixed
        .iter()
        .all(|&i| (t.positions[i as usize][2] - 0.03).abs() < 1e-15));
    assert_gas_side(&t, |c| {
        if (c[2] - 0.088).abs() < 1e-12 {
            [0.0, 0.0, -1.0]
        } else {
            [-c[0], -c[1], 0.0]
        }
    });
    // One boundary loop (the open end = the fixed ring).
    let loops = mesh::boundary_loops(&t.triangles).unwrap();
    assert_eq!(loops.len(), 1);
    let mut ring = loops[0].clone();
    ring.sort();
    assert_eq!(ring, t.fixed);
    let s = mesh::sphere(1.0, 2);
    mesh::check_winding(&s.triangles).unwrap();
    assert_eq!(s.triangles.len(), 320);
    assert_gas_side(&s, |c| [-c[0], -c[1], -c[2]]);
    for m in [mesh::disc(1.0, 4), mesh::rectangle(2.0, 1.0, 4, 3)] {
        mesh::check_winding(&m.triangles).unwrap();
        assert_gas_side(&m, |_| [0.0, 0.0, 1.0]);
    }
}

#[test]
fn enclosed_volume_of_sphere_and_capped_tube() {
    let s = mesh::sphere(2.0, 4);
    let v = mesh::enclosed_volume(&s.positions, &s.triangles, None);
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 8.0;
    assert!((v - exact).abs() / exact < 5e-3, "{v} vs {exact}");
    // Tube: alternate rings are rotated by half a spacing, so each band is a prismatoid of
    // volume h/6 (A_bottom + A_top + 4 A_mid) with the n-gons A = ½ n r² sin(2π/n) and the
    // mid-section a 2n-gon of radius r cos(π/2n); the caps are flat.
    let (n, r, l) = (24u32, 0.01, 0.05);
    let t = mesh::tube(r, l, n, 10, true, [0.1, 0.2, 0.3]);
    let loops = mesh::boundary_loops(&t.triangles).unwrap();
    let v = mesh::enclosed_volume(&t.positions, &t.triangles, Some(&loops[0]));
    let pi = std::f64::consts::PI;
    let nf = n as f64;
    let a_end = 0.5 * nf * r * r * (2.0 * pi / nf).sin();
    let a_mid = nf * (r * (pi / (2.0 * nf)).cos()).powi(2) * (pi / nf).sin();
    let exact = l / 6.0 * (2.0 * a_end + 4.0 * a_mid);
    assert!((v - exact).abs() / exact < 1e-12, "{v} vs {exact}");
    // The ring may be given in either direction.
    let rev: Vec<u32> = loops[0].iter().rev().copied().collect();
    let v2 = mesh::enclosed_volume(&t.positions, &t.triangles, Some(&rev));
    assert!((v2 - v).abs() <= 1e-12 * v);
    let capped = mesh::CappedVolume::new(&t.triangles).unwrap();
    assert!((capped.volume(&t.positions, &t.triangles) - v).abs() <= 1e-12 * v);
}

#[test]
fn orientation_is_repaired() {
    let mut s = mesh::sphere(1.0, 1);
    // Flip a few triangles, then everything: orient_gas_inside restores gas inside.
    for k in [0usize, 5, 17, 33] {
        s.triangles[k].swap(1, 2);
    }
    assert!(mesh::check_winding(&s.triangles).is_err());
    mesh::orient_consistently(&mut s).unwrap();
    mesh::check_winding(&s.triangles).unwrap();
    for t in &mut s.triangles {
        t.swap(1, 2);
    }
    mesh::orient_gas_inside(&mut s).unwrap();
    assert!(mesh::enclosed_volume(&s.positions, &s.triangles, None) > 0.0);
    // A non-manifold edge is reported.
    let mut bad = mesh::rectangle(1.0, 1.0, 1, 1);
    bad.positions.push([0.5, 0.5, 1.0]);
    bad.triangles.push([0, 1, 4]);
    bad.triangles.push([0, 4, 1]);
    assert!(mesh::orient_consistently(&mut bad).is_err());
}
