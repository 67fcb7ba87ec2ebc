//! Structured meshes of the verification cases and of the paper's tube.
//!
//! Rings of nodes are joined by [`stitch`], which walks two rings by increasing angle and so
//! triangulates an annulus (or a fan around a centre) for any node counts. Alternate rings are
//! rotated by half a node spacing, which gives near-isosceles triangles whose smallest altitude
//! (and hence the stable time step, see [`crate::stable_dt`]) is about the ring spacing.

use crate::vec3::{area_vector, dot, norm, sub, V3};
use protocol::geometry::TriMesh;
use std::f64::consts::PI;

/// Node indices and angles of one ring: node `k` sits at angle `2π (k + phase) / n`.
struct Ring {
    first: u32,
    n: u32,
    phase: f64,
}

impl Ring {
    fn node(&self, k: u32) -> u32 {
        self.first + (k % self.n)
    }
    fn angle(&self, k: u32) -> f64 {
        2.0 * PI * (k as f64 + self.phase) / self.n as f64
    }
}

/// Triangulates the band between rings `a` and `b` (a ring of one node is a centre: a fan).
fn stitch(a: &Ring, b: &Ring, out: &mut Vec<[u32; 3]>) {
    let (mut i, mut j) = (0u32, 0u32);
    while i < a.n || j < b.n {
        let advance_a = j == b.n || (i < a.n && a.angle(i + 1) <= b.angle(j + 1));
        if advance_a {
            if a.n > 1 {
                out.push([a.node(i), a.node(i + 1), b.node(j)]);
            }
            i += 1;
        } else {
            if b.n > 1 {
                out.push([a.node(i), b.node(j + 1), b.node(j)]);
            }
            j += 1;
        }
    }
}

/// Flips every triangle whose area vector does not point along `gas_dir(centroid)`.
fn orient_by(mesh: &mut TriMesh, gas_dir: impl Fn(V3) -> V3) {
    for t in &mut mesh.triangles {
        let [x1, x2, x3] = t.map(|v| mesh.positions[v as usize]);
        let c = [
            (x1[0] + x2[0] + x3[0]) / 3.0,
            (x1[1] + x2[1] + x3[1]) / 3.0,
            (x1[2] + x2[2] + x3[2]) / 3.0,
        ];
        if dot(area_vector(x1, x2, x3), gas_dir(c)) < 0.0 {
            t.swap(1, 2);
        }
    }
}

/// Laplacian smoothing of the nodes `first..` (the cap's interior) over the triangles `tris`:
/// each node moves to the mean of its neighbours, `iterations` times. It evens out the
/// skewed triangles where rings of different node counts meet (their smallest altitude sets
/// the stable time step).
fn smooth(pos: &mut [V3], tris: &[[u32; 3]], first: usize, iterations: usize) {
    let n = pos.len();
    let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            nbrs[a].push(b);
            nbrs[b].push(a);
        }
    }
    for l in &mut nbrs {
        l.sort_unstable();
        l.dedup();
    }
    for _ in 0..iterations {
        for i in first..n {
            if nbrs[i].is_empty() {
                continue;
            }
            let mut c = [0.0; 3];
            for &j in &nbrs[i] {
                c = [c[0] + pos[j][0], c[1] + pos[j][1], c[2] + pos[j][2]];
            }
            let k = nbrs[i].len() as f64;
            pos[i] = [c[0] / k, c[1] / k, c[2] / k];
        }
    }
}

fn push_ring(pos: &mut Vec<V3>, centre: V3, radius: f64, n: u32, phase: f64) -> Ring {
    let ring = Ring {
        first: pos.len() as u32,
        n,
        phase,
    };
    for k in 0..n {
        let th = ring.angle(k);
        pos.push([
            centre[0] + radius * th.cos(),
            centre[1] + radius * th.sin(),
            centre[2],
        ]);
    }
    ring
}

/// Rings of a flat disc cap of radius `radius` inside an outer ring of `n_outer` nodes: ring
/// counts grow linearly from a centre node, ring spacing ≈ the outer node spacing.
fn cap_rings(n_outer: u32) -> u32 {
    ((n_outer as f64 / 6.0).round() as u32).max(1)
}

/// The paper's tube along +z: the open end at `origin` (its ring of `n_around` nodes is
/// **fixed**, glued on the tank outlet), a cylinder of `radius` up to `origin.z + length` in
/// `n_along` rings of elements, and, when `closed_far_end`, a flat cap (triangulated disc)
/// closing the far end. Gas inside: triangles are wound counter-clockwise seen from inside, so
/// area vectors point toward the axis on the cylinder and along −z on the cap.
///
/// Nodes: ring `i` (z = origin.z + i·length/n_along) holds nodes `i·n_around ..`, rotated by
/// half a spacing on odd rings; the cap nodes follow, its centre last.
pub fn tube(
    radius: f64,
    length: f64,
    n_around: u32,
    n_along: u32,
    closed_far_end: bool,
    origin: [f64; 3],
) -> TriMesh {
    let n_around = n_around.max(3);
    let n_along = n_along.max(1);
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    let mut rings = Vec::new();
    for i in 0..=n_along {
        let z = origin[2] + length * i as f64 / n_along as f64;
        let phase = 0.5 * (i % 2) as f64;
        rings.push(push_ring(
            &mut pos,
            [origin[0], origin[1], z],
            radius,
            n_around,
            phase,
        ));
    }
    for i in 0..n_along as usize {
        stitch(&rings[i], &rings[i + 1], &mut tris);
    }
    let z_end = origin[2] + length;
    if closed_far_end {
        let k_rings = cap_rings(n_around);
        let mut outer = &rings[n_along as usize];
        let mut cap = Vec::new();
        for k in (1..k_rings).rev() {
            let n = ((n_around as f64 * k as f64 / k_rings as f64).round() as u32).max(3);
            let r = radius * k as f64 / k_rings as f64;
            cap.push(push_ring(
                &mut pos,
                [origin[0], origin[1], z_end],
                r,
                n,
                0.5 * (k % 2) as f64,
            ));
        }
        cap.push(push_ring(
            &mut pos,
            [origin[0], origin[1], z_end],
            0.0,
            1,
            0.0,
        ));
        let first_cap_tri = tris.len();
        for r in &cap {
            stitch(r, outer, &mut tris);
            outer = r;
        }
        smooth(&mut pos, &tris[first_cap_tri..], cap[0].first as usize, 30);
    }
    let mut mesh = TriMesh {
        positions: pos,
        triangles: tris,
        fixed: (0..n_around).collect(),
    };
    let (ox, oy) = (origin[0], origin[1]);
    orient_by(&mut mesh, |c| {
        if closed_far_end && (c[2] - z_end).abs() < 1e-9 * length.max(radius) {
            [0.0, 0.0, -1.0]
        } else {
            [ox - c[0], oy - c[1], 0.0]
        }
    });
    mesh
}

/// A flat rectangle `[0, a] × [0, b]` in the plane z = 0 of `nx × ny` cells, each split into
/// two triangles along alternating diagonals (a symmetric pattern). Gas on the +z side (area
/// vectors along +z). Fixed: every boundary node. Node (i, j) has index `j·(nx+1) + i`.
pub fn rectangle(a: f64, b: f64, nx: u32, ny: u32) -> TriMesh {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let id = |i: u32, j: u32| j * (nx + 1) + i;
    let mut pos = Vec::new();
    let mut fixed = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            pos.push([a * i as f64 / nx as f64, b * j as f64 / ny as f64, 0.0]);
            if i == 0 || j == 0 || i == nx || j == ny {
                fixed.push(id(i, j));
            }
        }
    }
    let mut tris = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (p00, p10, p01, p11) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            if (i + j) % 2 == 0 {
                tris.push([p00, p10, p11]);
                tris.push([p00, p11, p01]);
            } else {
                tris.push([p00, p10, p01]);
                tris.push([p10, p11, p01]);
            }
        }
    }
    TriMesh {
        positions: pos,
        triangles: tris,
        fixed,
    }
}

/// A flat disc of `radius` in the plane z = 0, centred at the origin: a centre node and
/// `n_rings` rings of `6k` nodes (near-equilateral triangles). Gas on the +z side. Fixed: the
/// outer ring (a clamped edge).
pub fn disc(radius: f64, n_rings: u32) -> TriMesh {
    let n_rings = n_rings.max(1);
    let mut pos = Vec::new();
    let mut rings = vec![push_ring(&mut pos, [0.0; 3], 0.0, 1, 0.0)];
    for k in 1..=n_rings {
        let r = radius * k as f64 / n_rings as f64;
        rings.push(push_ring(&mut pos, [0.0; 3], r, 6 * k, 0.0));
    }
    let mut tris = Vec::new();
    for k in 0..n_rings as usize {
        stitch(&rings[k], &rings[k + 1], &mut tris);
    }
    let outer = &rings[n_rings as usize];
    let mut mesh = TriMesh {
        positions: pos,
        triangles: tris,
        fixed: (outer.first..outer.first + outer.n).collect(),
    };
    orient_by(&mut mesh, |_| [0.0, 0.0, 1.0]);
    mesh
}

/// An icosphere of `radius` centred at the origin: the icosahedron with each face split into
/// four `subdivisions` times, new nodes projected onto the sphere (20·4^s triangles). Gas
/// inside (area vectors point to the centre). No fixed nodes.
pub fn sphere(radius: f64, subdivisions: u32) -> TriMesh {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<V3> = vec![
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ];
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
    let project = |p: V3| {
        let n = norm(p);
        [p[0] / n, p[1] / n, p[2] / n]
    };
    for p in &mut pos {
        *p = project(*p);
    }
    for _ in 0..subdivisions {
        let mut mid = std::collections::BTreeMap::new();
        let mut next = Vec::with_capacity(tris.len() * 4);
        for t in &tris {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[k] = *mid.entry(key).or_insert_with(|| {
                    let (pa, pb) = (pos[a as usize], pos[b as usize]);
                    pos.push(project([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                    pos.len() as u32 - 1
                });
            }
            next.push([t[0], m[0], m[2]]);
            next.push([t[1], m[1], m[0]]);
            next.push([t[2], m[2], m[1]]);
            next.push([m[0], m[1], m[2]]);
        }
        tris = next;
    }
    for p in &mut pos {
        *p = [p[0] * radius, p[1] * radius, p[2] * radius];
    }
    let mut mesh = TriMesh {
        positions: pos,
        triangles: tris,
        fixed: Vec::new(),
    };
    orient_by(&mut mesh, |c| sub([0.0; 3], c));
    mesh
}
