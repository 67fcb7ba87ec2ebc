//! Small mesh generators for the contact tests, verification cases and benches: a flat patch,
//! an icosphere and closed / open tubes, all wound counter-clockwise seen from the gas side
//! (normals ζ into the gas; for closed meshes the gas is inside).

use super::rng::SplitMix64;
use super::vec3::{add, dot, normalize, scale, sub, tri_normal};
use protocol::geometry::TriMesh;
use std::collections::BTreeMap;

/// Square patch [−size/2, size/2]² at height `z` with `n × n` quads (2 triangles each), gas on
/// the +z side.
pub fn flat_patch(n: usize, size: f64, z: f64) -> TriMesh {
    let n = n.max(1);
    let mut positions = Vec::with_capacity((n + 1) * (n + 1));
    for j in 0..=n {
        for i in 0..=n {
            let x = -0.5 * size + size * i as f64 / n as f64;
            let y = -0.5 * size + size * j as f64 / n as f64;
            positions.push([x, y, z]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut triangles = Vec::with_capacity(2 * n * n);
    for j in 0..n {
        for i in 0..n {
            // alternate the diagonal so that nodes have mixed valence
            if (i + j) % 2 == 0 {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                triangles.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                triangles.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    TriMesh {
        positions,
        triangles,
        fixed: Vec::new(),
    }
}

/// Icosphere of `level` subdivisions (10·4^level + 2 nodes), gas inside.
pub fn icosphere(level: u32, radius: f64, center: [f64; 3]) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| normalize(*p))
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        let mut next = Vec::with_capacity(tris.len() * 4);
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                pos.push(normalize(scale(add(pos[a as usize], pos[b as usize]), 0.5)));
                (pos.len() - 1) as u32
            })
        };
        for &[a, b, c] in &tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    let positions = pos.iter().map(|p| add(center, scale(*p, radius))).collect();
    let mut mesh = TriMesh {
        positions,
        triangles: tris,
        fixed: Vec::new(),
    };
    orient_inward(&mut mesh, center);
    mesh
}

/// Tube of `radius` along z from 0 to `length`, `n_around` × `n_along` quads on the side;
/// closed by centre fans at both ends (`closed_bottom`) or only at z = length (then the ring at
/// z = 0 is returned as `fixed`, in order around the axis). Gas inside.
pub fn tube(
    radius: f64,
    length: f64,
    n_around: usize,
    n_along: usize,
    closed_bottom: bool,
) -> TriMesh {
    let (na, nl) = (n_around.max(3), n_along.max(1));
    let mut positions = Vec::new();
    for j in 0..=nl {
        for i in 0..na {
            let th = 2.0 * std::f64::consts::PI * i as f64 / na as f64;
            positions.push([
                radius * th.cos(),
                radius * th.sin(),
                length * j as f64 / nl as f64,
            ]);
        }
    }
    let id = |i: usize, j: usize| (j * na + i % na) as u32;
    let mut triangles = Vec::new();
    for j in 0..nl {
        for i in 0..na {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let top = positions.len() as u32;
    positions.push([0.0, 0.0, length]);
    for i in 0..na {
        triangles.push([top, id(i, nl), id(i + 1, nl)]);
    }
    let mut fixed = Vec::new();
    if closed_bottom {
        let bottom = positions.len() as u32;
        positions.push([0.0, 0.0, 0.0]);
        for i in 0..na {
            triangles.push([bottom, id(i + 1, 0), id(i, 0)]);
        }
    } else {
        fixed = (0..na).map(|i| id(i, 0)).collect();
    }
    let mut mesh = TriMesh {
        positions,
        triangles,
        fixed,
    };
    orient_inward(&mut mesh, [0.0, 0.0, 0.5 * length]);
    mesh
}

/// Closed tube of `radius` along z from 0 to `length` with flat end caps meshed in
/// concentric rings (element size close to the side wall's, as a membrane mesher makes them).
/// Gas inside.
pub fn tube_ring_caps(radius: f64, length: f64, n_around: usize, n_along: usize) -> TriMesh {
    let (na, nl) = (n_around.max(3), n_along.max(1));
    let tau = 2.0 * std::f64::consts::PI;
    let mut positions = Vec::new();
    for j in 0..=nl {
        for i in 0..na {
            let th = tau * i as f64 / na as f64;
            positions.push([
                radius * th.cos(),
                radius * th.sin(),
                length * j as f64 / nl as f64,
            ]);
        }
    }
    let id = |i: usize, j: usize| (j * na + i % na) as u32;
    let mut triangles = Vec::new();
    for j in 0..nl {
        for i in 0..na {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let edge = tau * radius / na as f64;
    let k_rings = ((radius / edge).round() as usize).max(1);
    for (z, outer_first) in [(0.0, 0usize), (length, nl * na)] {
        // rings from the outer one (the tube's end ring) inward; the last is the centre
        let mut rings: Vec<(u32, usize)> = vec![(outer_first as u32, na)];
        for k in (0..k_rings).rev() {
            let n_k = if k == 0 {
                1
            } else {
                ((na * k) as f64 / k_rings as f64).round().max(3.0) as usize
            };
            let first = positions.len() as u32;
            let r_k = radius * k as f64 / k_rings as f64;
            for i in 0..n_k {
                let th = tau * i as f64 / n_k as f64;
                positions.push([r_k * th.cos(), r_k * th.sin(), z]);
            }
            rings.push((first, n_k));
        }
        for w in rings.windows(2) {
            let ((fa, na_), (fb, nb)) = (w[0], w[1]);
            let a = |i: usize| fa + (i % na_) as u32;
            let b = |j: usize| fb + (j % nb) as u32;
            let (mut i, mut j) = (0, 0);
            while i < na_ || j < nb {
                let next_a = (i + 1) as f64 / na_ as f64;
                let next_b = (j + 1) as f64 / nb as f64;
                if j == nb || (i < na_ && next_a <= next_b) {
                    triangles.push([a(i), a(i + 1), b(j)]);
                    i += 1;
                } else {
                    triangles.push([a(i), b(j + 1), b(j)]);
                    j += 1;
                }
            }
        }
    }
    // orient every element toward the inside (the shape is convex)
    let centre = [0.0, 0.0, 0.5 * length];
    for t in &mut triangles {
        let x = t.map(|i| positions[i as usize]);
        let n = tri_normal(x[0], x[1], x[2]);
        let c = scale(add(add(x[0], x[1]), x[2]), 1.0 / 3.0);
        if dot(n, sub(centre, c)) < 0.0 {
            t.swap(1, 2);
        }
    }
    triangles.retain(|t| {
        let x = t.map(|i| positions[i as usize]);
        dot(tri_normal(x[0], x[1], x[2]), tri_normal(x[0], x[1], x[2])) > 0.0
    });
    TriMesh {
        positions,
        triangles,
        fixed: Vec::new(),
    }
}

/// Moves every node by a random vector with components uniform in [−amplitude, amplitude]
/// (nodes listed in `mesh.fixed` stay), creating ridges and valleys.
pub fn perturb(mesh: &mut TriMesh, amplitude: f64, rng: &mut SplitMix64) {
    let mut fixed = vec![false; mesh.positions.len()];
    for &f in &mesh.fixed {
        fixed[f as usize] = true;
    }
    for (p, &fx) in mesh.positions.iter_mut().zip(&fixed) {
        let d = [0, 1, 2].map(|_| rng.range(-amplitude, amplitude));
        if !fx {
            *p = add(*p, d);
        }
    }
}

/// Reverses the winding of every triangle.
pub fn flip(mesh: &mut TriMesh) {
    for t in &mut mesh.triangles {
        t.swap(1, 2);
    }
}

/// Makes the normals of a star-shaped closed-ish mesh point toward `center` (gas inside).
fn orient_inward(mesh: &mut TriMesh, center: [f64; 3]) {
    let mut s = 0.0;
    for t in &mesh.triangles {
        let x = t.map(|i| mesh.positions[i as usize]);
        let n = tri_normal(x[0], x[1], x[2]);
        s += dot(n, sub(center, x[0]));
    }
    if s < 0.0 {
        flip(mesh);
    }
}
