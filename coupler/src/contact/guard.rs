//! Collision guard: every reported particle's path since its previous report (by global id) is
//! tested against the triangles near it. A particle whose last crossing went from the gas side
//! to the back of a triangle is "behind" until a crossing brings it back; a particle behind the
//! membrane that the penalty does not hold has gone through it (a leak in the making).
//!
//! The segment–triangle test is the orientation form (signs of the volumes spanned by the
//! segment and each edge, plus the two sides of the plane). Edge volumes are evaluated in a
//! canonical node order, so the two triangles of a shared edge see exactly opposite signs and a
//! path through an edge or vertex is never missed by both. Limitation: the test uses the
//! current triangle positions, so a membrane sweeping over a particle is not seen as a
//! crossing (the penalty search still treats it); a particle found back on the gas side of the
//! triangle it crossed is no longer counted behind it.

use super::grid::CellGrid;
use super::topology::{Topology, NONE};
use super::vec3::{cross, dot, sub};
use protocol::geometry::Aabb;

/// Its state is part of a run's checkpoint (it decides which particles are behind the film).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Guard {
    prev: Vec<[f64; 3]>,
    /// step stamp of the last report (0 = never)
    seen: Vec<u64>,
    /// triangle last crossed into its back, or NONE
    behind: Vec<u32>,
    /// penetration −g at the last report (0 if not in contact)
    pen: Vec<f64>,
    tri_stamp: Vec<u64>,
    stamp: u64,
    step: u64,
}

/// Volume sign of segment (p, q) against edge (u, v), in canonical node order.
#[inline]
fn side(p: [f64; 3], q: [f64; 3], u: ([f64; 3], u32), v: ([f64; 3], u32)) -> f64 {
    let (a, b, flip) = if u.1 < v.1 {
        (u.0, v.0, 1.0)
    } else {
        (v.0, u.0, -1.0)
    };
    flip * dot(cross(sub(a, p), sub(b, p)), sub(q, p))
}

/// Where segment p → q crosses triangle `tri` (normal `n` into the gas): the segment
/// parameter and whether it enters the back (true) or leaves it (false).
#[inline]
pub fn segment_crossing(
    p: [f64; 3],
    q: [f64; 3],
    nodes: &[[f64; 3]],
    tri: [u32; 3],
    n: [f64; 3],
) -> Option<(f64, bool)> {
    let a = nodes[tri[0] as usize];
    let op = dot(sub(p, a), n);
    let oq = dot(sub(q, a), n);
    let into_back = op > 0.0 && oq <= 0.0;
    let out_of_back = op <= 0.0 && oq > 0.0;
    if !(into_back || out_of_back) {
        return None;
    }
    let x = tri.map(|i| (nodes[i as usize], i));
    let s1 = side(p, q, x[0], x[1]);
    let s2 = side(p, q, x[1], x[2]);
    let s3 = side(p, q, x[2], x[0]);
    let all_pos = s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0;
    let all_neg = s1 <= 0.0 && s2 <= 0.0 && s3 <= 0.0;
    if (all_pos || all_neg) && !(s1 == 0.0 && s2 == 0.0 && s3 == 0.0) {
        Some((op / (op - oq), into_back))
    } else {
        None
    }
}

impl Guard {
    /// Starts a new step.
    pub fn begin_step(&mut self, n_triangles: usize) {
        self.step += 1;
        if self.tri_stamp.len() != n_triangles {
            self.tri_stamp.clear();
            self.tri_stamp.resize(n_triangles, 0);
        }
    }

    /// For a particle reported in the previous step: its penetration then and its travel since.
    pub fn motion_hint(&self, id: u32, s: [f64; 3]) -> Option<(f64, f64)> {
        let id = id as usize;
        if id < self.seen.len() && self.seen[id] != 0 && self.seen[id] + 1 == self.step {
            let d = sub(s, self.prev[id]);
            Some((self.pen[id], dot(d, d).sqrt()))
        } else {
            None
        }
    }

    /// Overrides the penetration recorded for `id` at this step (a particle held after it
    /// crossed, see `ContactSearch::set_hold_crossed`), which bounds its search reach next step.
    pub fn set_penetration(&mut self, id: u32, pen: f64) {
        if let Some(p) = self.pen.get_mut(id as usize) {
            *p = pen;
        }
    }

    /// Tracks particle `id` now at `s` with penetration `pen` (0 if free); returns the triangle it is behind (crossed into and not
    /// crossed back), or `None`.
    #[allow(clippy::too_many_arguments)]
    pub fn track(
        &mut self,
        id: u32,
        s: [f64; 3],
        pen: f64,
        nodes: &[[f64; 3]],
        topo: &Topology,
        raw_normals: &[[f64; 3]],
        tri_grid: &CellGrid,
    ) -> Option<u32> {
        let id = id as usize;
        if id >= self.seen.len() {
            let n = (id + 1).max(2 * self.seen.len());
            self.prev.resize(n, [0.0; 3]);
            self.seen.resize(n, 0);
            self.behind.resize(n, NONE);
            self.pen.resize(n, 0.0);
        }
        if self.seen[id] + 1 == self.step && self.seen[id] != 0 {
            let p = self.prev[id];
            let mut seg = Aabb::EMPTY;
            seg.include(p);
            seg.include(s);
            self.stamp += 1;
            let mut last: Option<(f64, bool, u32)> = None;
            let (lo, hi) = tri_grid.cell_range(&seg);
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        for &t in tri_grid.cell([x, y, z]) {
                            if self.tri_stamp[t as usize] == self.stamp {
                                continue;
                            }
                            self.tri_stamp[t as usize] = self.stamp;
                            let tri = topo.triangles[t as usize];
                            if let Some((tau, into)) =
                                segment_crossing(p, s, nodes, tri, raw_normals[t as usize])
                            {
                                // the latest crossing; ties to the smaller triangle index
                                if last.is_none_or(|l| tau > l.0 || (tau == l.0 && t < l.2)) {
                                    last = Some((tau, into, t));
                                }
                            }
                        }
                    }
                }
            }
            if let Some((_, into, t)) = last {
                self.behind[id] = if into { t } else { NONE };
            }
        } else {
            self.behind[id] = NONE;
        }
        // A film that moved on past the particle (swept back over it, which the path test with
        // the current triangles does not see) leaves it on the gas side of the triangle it had
        // crossed: it is no longer behind it.
        let b = self.behind[id];
        if b != NONE {
            let tri = topo.triangles[b as usize];
            if dot(sub(s, nodes[tri[0] as usize]), raw_normals[b as usize]) > 0.0 {
                self.behind[id] = NONE;
            }
        }
        self.prev[id] = s;
        self.pen[id] = pen;
        self.seen[id] = self.step;
        let b = self.behind[id];
        (b != NONE).then_some(b)
    }
}
