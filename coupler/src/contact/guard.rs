//! Collision guard: every reported particle's path since its previous report (by global id) is
//! tested against the triangles near it. A particle whose last crossing went from the gas side
//! to the back of a triangle is "behind" until a crossing brings it back; a particle behind the
//! membrane that the penalty does not hold has gone through it (a leak in the making).
//!
//! Two tests. The path test (the default) is the orientation form (signs of the volumes spanned
//! by the segment and each edge, plus the two sides of the plane), against the triangles where
//! they are now; edge volumes are evaluated in a canonical node order, so the two triangles of a
//! shared edge see exactly opposite signs and a path through an edge or vertex is never missed
//! by both. It does not see a membrane sweeping over a particle.
//!
//! The swept test (`ContactSearch::set_swept_guard`, session 10) is continuous in time:
//! particle and triangle nodes move linearly from
//! their previous report to the current one, and a crossing is a time τ in [0, 1] at which the
//! particle lies in the moving triangle's plane ((p − a)·((b − a) × (c − a)) = 0, a cubic in τ,
//! its roots bracketed between the cubic's turning points and bisected) and inside it, the sign
//! of that volume telling into or out of the back. So a membrane sweeping over a particle is a
//! crossing too. Measured: it lets the light gas of the `tube-gas` scene hold to 10⁵:1 (the
//! path test lost particles from 100:1), and films with self-contact run as before; but a
//! 15 µm film held without self-contact, which runs 10 000 steps with the path test, loses a
//! particle at step 580 with it — so it is a choice of the scene. The barycentric inside test has a
//! tolerance of 10⁻¹² so that a path through an edge or vertex is never missed by both
//! triangles there (the latest crossing wins, ties to the smaller triangle index). Without the
//! previous mesh (the first report) the triangles are taken as fixed. With either test, a particle found back on
//! the gas side of the triangle it crossed is no longer counted behind it.

use super::grid::CellGrid;
use super::topology::{Topology, NONE};
use super::vec3::{add, cross, dot, sub};
use protocol::geometry::Aabb;

/// Its state is part of a run's checkpoint (it decides which particles are behind the film).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Guard {
    /// Node positions at the previous and at the current report.
    nodes_prev: Vec<[f64; 3]>,
    nodes_now: Vec<[f64; 3]>,
    /// Largest node displacement between the two [m].
    motion: f64,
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

#[inline]
fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}

/// Where a particle moving linearly from `p0` to `p1` crosses a triangle whose nodes move
/// linearly from `x0` to `x1` over the same interval: the last crossing's time τ in [0, 1] and
/// whether it enters the back (true: from the side the normal (b − a) × (c − a) points to).
pub fn moving_crossing(
    p0: [f64; 3],
    p1: [f64; 3],
    x0: [[f64; 3]; 3],
    x1: [[f64; 3]; 3],
) -> Option<(f64, bool)> {
    // f(τ) = (p − a)·((b − a) × (c − a)) = k0 + k1 τ + k2 τ² + k3 τ³.
    let a0 = sub(x0[1], x0[0]);
    let av = sub(sub(x1[1], x1[0]), a0);
    let b0 = sub(x0[2], x0[0]);
    let bv = sub(sub(x1[2], x1[0]), b0);
    let c0 = sub(p0, x0[0]);
    let cv = sub(sub(p1, x1[0]), c0);
    let n0 = cross(a0, b0);
    let n1 = add(cross(a0, bv), cross(av, b0));
    let n2 = cross(av, bv);
    let k = [
        dot(c0, n0),
        dot(cv, n0) + dot(c0, n1),
        dot(cv, n1) + dot(c0, n2),
        dot(cv, n2),
    ];
    let f = |t: f64| k[0] + t * (k[1] + t * (k[2] + t * k[3]));
    // Monotone pieces of [0, 1]: between the turning points of f (roots of f′).
    let mut cuts = [0.0, 1.0, 1.0, 1.0];
    let mut n = 1;
    let (qa, qb, qc) = (3.0 * k[3], 2.0 * k[2], k[1]);
    let mut turn = |t: f64| {
        if t > 0.0 && t < 1.0 {
            cuts[n] = t;
            n += 1;
        }
    };
    if qa != 0.0 {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            let r = disc.sqrt();
            let (t1, t2) = ((-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa));
            turn(t1.min(t2));
            turn(t1.max(t2));
        }
    } else if qb != 0.0 {
        turn(-qc / qb);
    }
    cuts[n] = 1.0;
    let mut last = None;
    for w in cuts[..=n].windows(2) {
        let (mut lo, mut hi) = (w[0], w[1]);
        let (flo, fhi) = (f(lo), f(hi));
        let into_back = flo > 0.0 && fhi <= 0.0;
        let out_of_back = flo <= 0.0 && fhi > 0.0;
        if !(into_back || out_of_back) {
            continue;
        }
        // Bisect to the first τ with the far side's sign.
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if (f(mid) > 0.0) == (flo > 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let tau = hi;
        let x = [0, 1, 2].map(|i| lerp(x0[i], x1[i], tau));
        let p = lerp(p0, p1, tau);
        let nrm = cross(sub(x[1], x[0]), sub(x[2], x[0]));
        let nn = dot(nrm, nrm);
        if nn == 0.0 {
            continue;
        }
        let la = dot(cross(sub(x[2], x[1]), sub(p, x[1])), nrm) / nn;
        let lb = dot(cross(sub(x[0], x[2]), sub(p, x[2])), nrm) / nn;
        let lc = 1.0 - la - lb;
        const TOL: f64 = -1e-12;
        if la >= TOL && lb >= TOL && lc >= TOL {
            last = Some((tau, into_back));
        }
    }
    last
}

impl Guard {
    /// Starts a new step; `nodes`: the membrane's nodes now, for the swept test (None: the
    /// path test).
    pub fn begin_step(&mut self, nodes: Option<&[[f64; 3]]>, n_triangles: usize) {
        self.step += 1;
        if self.tri_stamp.len() != n_triangles {
            self.tri_stamp.clear();
            self.tri_stamp.resize(n_triangles, 0);
        }
        // Only the swept test needs the mesh's previous positions.
        let Some(nodes) = nodes else {
            self.nodes_prev.clear();
            self.nodes_now.clear();
            return;
        };
        if self.nodes_now.len() == nodes.len() {
            std::mem::swap(&mut self.nodes_prev, &mut self.nodes_now);
        } else {
            self.nodes_prev.clear();
            self.nodes_prev.extend_from_slice(nodes);
        }
        self.nodes_now.clear();
        self.nodes_now.extend_from_slice(nodes);
        let mut m2: f64 = 0.0;
        for (a, b) in self.nodes_now.iter().zip(&self.nodes_prev) {
            let d = sub(*a, *b);
            m2 = m2.max(dot(d, d));
        }
        self.motion = m2.sqrt();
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
        tri_box: &[Aabb],
        swept: bool,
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
            // A triangle whose nodes moved by up to the mesh's motion may have swept the path:
            // its box now, grown by that motion, meets the path's box.
            let moved = swept && self.nodes_prev.len() == nodes.len();
            let reach = if moved { self.motion } else { 0.0 };
            let swept = seg.grown(reach);
            self.stamp += 1;
            let mut last: Option<(f64, bool, u32)> = None;
            let (lo, hi) = tri_grid.cell_range(&swept);
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        for &t in tri_grid.cell([x, y, z]) {
                            if self.tri_stamp[t as usize] == self.stamp {
                                continue;
                            }
                            self.tri_stamp[t as usize] = self.stamp;
                            let b = &tri_box[t as usize];
                            if (0..3).any(|k| {
                                b.min[k] - reach > seg.max[k] || b.max[k] + reach < seg.min[k]
                            }) {
                                continue;
                            }
                            let tri = topo.triangles[t as usize];
                            let crossing = if moved {
                                let tri = tri.map(|i| i as usize);
                                let now = tri.map(|i| nodes[i]);
                                moving_crossing(p, s, tri.map(|i| self.nodes_prev[i]), now)
                            } else {
                                segment_crossing(p, s, nodes, tri, raw_normals[t as usize])
                            };
                            if let Some((tau, into)) = crossing {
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
