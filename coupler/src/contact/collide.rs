//! Collision response: no particle ends a coupling step on the far side of the film.
//!
//! The penalty contact ([`super::search`]) acts at the start of a step on the states at t_n; a
//! fast particle (a gas escaping into vacuum reaches 2c₀/(κ − 1), millimetres per step) or a
//! film sweeping over a slow one can still pass through the film within the step. So after
//! every step the coupler tests each reported particle's path from its (corrected) position at
//! t_n to its position at t_{n+1} against every triangle near it, both moving linearly over the
//! step, continuously in time: the particle lies in the moving triangle's plane when
//!
//! ```text
//! f(τ) = (p(τ) − a(τ)) · ((b(τ) − a(τ)) × (c(τ) − a(τ))) = 0,   τ ∈ [0, 1],
//! ```
//!
//! a cubic in τ, whose roots are bracketed between its turning points and bisected; a root at
//! which the particle is inside the triangle (barycentric coordinates ≥ −10⁻¹², so a path through
//! an edge or a vertex is seen by at least one of the triangles there) and f goes from ≥ 0 to < 0
//! is an entry into the film's back (the mesh's normals point into the gas).
//!
//! The side of the film is therefore state, changed only by a crossing; no normal decides it
//! at the moment of contact, and a crease folded flat (two neighbouring triangles with opposite
//! normals) is no special case: the path meets one of the two triangles first.
//!
//! The response at the earliest entry, triangle t at τ with barycentric weights λ:
//! - *position*: the particle's end point is mirrored across t's plane at t_{n+1} (a particle
//!   d behind it ends d in front, at least a separation σ), or, where it ends in front of that
//!   plane beside t (and at the last pass), put σ in front of the crossing point carried to
//!   t_{n+1} with the triangle;
//! - *velocity*: an impulse J n̂ along t's unit normal n̂ (t_{n+1}) between the particle
//!   (mass m_p) and the contact point, whose velocity is u = Σ λ_k v_k and whose inverse mass
//!   is Σ λ_k²/m_k (m_k the film's lumped node masses, fixed nodes infinite): with the normal
//!   relative velocity w = (v_p − u)·n̂ < 0 and the restitution r,
//!
//!   ```text
//!   J = −(1 + r) w / (1/m_p + Σ λ_k²/m_k),   v_p ← v_p + J n̂/m_p,   v_k ← v_k − λ_k J n̂/m_k,
//!   ```
//!
//!   which conserves momentum exactly; the normal relative velocity becomes −r w, and the
//!   kinetic energy the impact takes, ½ (1 − r²) w² / (1/m_p + Σ λ_k²/m_k), is given to the
//!   particle as heat, so that the total energy is exact too (w ≥ 0, already separating, gets
//!   no impulse). r = 0 (the default): a parcel of gas does not bounce off a wall; r = 1:
//!   elastic. The node impulses reach the
//!   structure as forces −λ_k J n̂/Δt of the next step (applied as one impulse at its start), the
//!   particle's state as a set position and velocity.
//!
//! The corrected path is tested again (a particle in a fold may meet a second layer), up to
//! [`MAX_PASSES`] impacts. A path that still enters the back then gets the fail-safe: the
//! particle stays at its start point if no film swept over that point, else σ in front of its
//! first crossing point carried with the triangle, whichever path enters no back first; its
//! velocity keeps the impulses (counted as `fail_safe`). A particle that neither returns is
//! counted as unresolved (reported in the run's audit, never silent). Particles are processed serially in input
//! order, each response seeing the node velocities the previous ones left: the result does not
//! depend on threads, and the kinetic energy of a sequence of impacts is conserved exactly.

use super::grid::CellGrid;
use super::topology::Topology;
use super::vec3::{add, axpy, cross, dot, scale, sub};
use protocol::geometry::Aabb;

/// Responses per particle and step before it is counted as unresolved.
pub const MAX_PASSES: usize = 32;

/// Tolerance of the barycentric inside test of a crossing point.
const INSIDE_TOL: f64 = -1e-12;

/// What the collision response keeps from one report to the next: the particles' (corrected)
/// positions by id and the film nodes. Part of a run's checkpoint.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Collider {
    nodes_prev: Vec<[f64; 3]>,
    prev: Vec<[f64; 3]>,
    /// Step stamp of a particle's last report (0: never).
    seen: Vec<u64>,
    step: u64,
    /// Scratch: per triangle, the stamp of the last query that examined it.
    #[serde(skip)]
    tri_stamp: Vec<u64>,
    #[serde(skip)]
    stamp: u64,
    /// Scratch: node velocities as the impulses of the current call leave them.
    #[serde(skip)]
    node_v: Vec<[f64; 3]>,
}

/// Counters of one response (and, summed, of a run).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollisionStats {
    /// Particles whose path entered the film's back and that were returned to the gas side.
    pub returned: u64,
    /// Responses (a particle meeting two layers of a fold counts two).
    pub impacts: u64,
    /// Particles whose path still entered the back after [`MAX_PASSES`] impacts and were put
    /// back by the fail-safe.
    pub fail_safe: u64,
    /// Particles the fail-safe could not return either (or, without the response, every
    /// particle whose path entered the back).
    pub unresolved: u64,
    /// Largest depth behind the crossed triangle's plane of an uncorrected end point [m].
    pub max_depth: f64,
}

impl CollisionStats {
    pub fn add(&mut self, o: &CollisionStats) {
        self.returned += o.returned;
        self.impacts += o.impacts;
        self.fail_safe += o.fail_safe;
        self.unresolved += o.unresolved;
        self.max_depth = self.max_depth.max(o.max_depth);
    }
}

/// The response of one step: the particles' new states and the impulses on the film nodes.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Collisions {
    pub ids: Vec<u32>,
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    /// Specific internal energy each particle gains [J/kg]: the kinetic energy an inelastic
    /// impact removes (0 for an elastic one).
    pub heat: Vec<f64>,
    /// Impulse on every film node [N s] (length = nodes; zero where nothing hit).
    pub node_impulses: Vec<[f64; 3]>,
    pub stats: CollisionStats,
}

impl Collisions {
    pub fn clear(&mut self, n_nodes: usize) {
        self.ids.clear();
        self.positions.clear();
        self.velocities.clear();
        self.heat.clear();
        self.node_impulses.clear();
        self.node_impulses.resize(n_nodes, [0.0; 3]);
        self.stats = CollisionStats::default();
    }
}

/// The film as the response sees it at the end of a step.
pub struct Film<'a> {
    pub topo: &'a Topology,
    /// Node positions and velocities at t_{n+1}.
    pub nodes: &'a [[f64; 3]],
    pub velocities: &'a [[f64; 3]],
    /// 1/m_k of every node (0 for a fixed node).
    pub inv_mass: &'a [f64],
    /// Element grid and boxes at t_{n+1} (see `ContactSearch`).
    pub grid: &'a CellGrid,
    pub boxes: &'a [Aabb],
    /// Separation σ in front of the film after a response [m].
    pub separation: f64,
    /// Coefficient of restitution r ∈ [0, 1] of the normal relative velocity (1: elastic).
    pub restitution: f64,
}

/// The particles of one report (modified in place by the response).
pub struct Particles<'a> {
    pub positions: &'a mut [[f64; 3]],
    pub velocities: &'a mut [[f64; 3]],
    pub ids: &'a [u32],
    /// 1/m_p by particle id.
    pub inv_mass: &'a [f64],
}

#[inline]
fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    axpy(a, t, sub(b, a))
}

/// The earliest time τ ∈ [0, 1] at which a particle moving linearly from `p0` to `p1` enters the
/// back of a triangle whose nodes move linearly from `x0` to `x1` (through its area, from the
/// side its normal (b − a) × (c − a) points to), with the barycentric weights of the crossing
/// point; see the module doc.
pub fn first_entry(
    p0: [f64; 3],
    p1: [f64; 3],
    x0: [[f64; 3]; 3],
    x1: [[f64; 3]; 3],
) -> Option<(f64, [f64; 3])> {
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
    // Monotone pieces of [0, 1]: between the turning points of f (roots of f′), in order.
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
    for w in cuts[..=n].windows(2) {
        let (mut lo, mut hi) = (w[0], w[1]);
        if !(f(lo) >= 0.0 && f(hi) < 0.0) {
            continue;
        }
        // Bisect to the first τ behind the plane.
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if f(mid) >= 0.0 {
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
        if la >= INSIDE_TOL && lb >= INSIDE_TOL && lc >= INSIDE_TOL {
            return Some((tau, [la, lb, lc]));
        }
    }
    None
}

impl Collider {
    /// Whether a previous report is known (the first call only records).
    pub fn has_previous(&self) -> bool {
        self.step > 0
    }

    /// Tests the reported particles' paths since their previous report against the film moving
    /// from its previous nodes to `film.nodes`; with `respond`, returns every particle that
    /// entered the film's back to the gas side (updating `parts` in place and filling `out`),
    /// else only counts them (`out.stats.unresolved`). Records the (corrected) positions and
    /// the nodes for the next call.
    pub fn step(
        &mut self,
        film: &Film<'_>,
        parts: &mut Particles<'_>,
        respond: bool,
        out: &mut Collisions,
    ) {
        let nodes = film.nodes;
        out.clear(nodes.len());
        self.step += 1;
        let nt = film.topo.triangles.len();
        if self.tri_stamp.len() != nt {
            self.tri_stamp.clear();
            self.tri_stamp.resize(nt, 0);
        }
        let moved = self.nodes_prev.len() == nodes.len();
        let mut motion2: f64 = 0.0;
        if moved {
            for (a, b) in nodes.iter().zip(&self.nodes_prev) {
                let d = sub(*a, *b);
                motion2 = motion2.max(dot(d, d));
            }
        }
        let motion = motion2.sqrt();
        // Node velocities as the impulses of this call leave them (serial, input order).
        let mut node_v = std::mem::take(&mut self.node_v);
        node_v.clear();
        node_v.extend_from_slice(film.velocities);
        for k in 0..parts.ids.len() {
            let id = parts.ids[k] as usize;
            if id >= self.seen.len() {
                let n = (id + 1).max(2 * self.seen.len());
                self.prev.resize(n, [0.0; 3]);
                self.seen.resize(n, 0);
            }
            let known = moved && self.seen[id] != 0 && self.seen[id] + 1 == self.step;
            if known {
                let p0 = self.prev[id];
                let inv_mp = parts.inv_mass.get(id).copied().unwrap_or(0.0);
                let mut p1 = parts.positions[k];
                let mut v1 = parts.velocities[k];
                let mut heat = 0.0;
                let passes = if respond {
                    self.respond_one(
                        film,
                        motion,
                        &mut node_v,
                        p0,
                        &mut p1,
                        &mut v1,
                        &mut heat,
                        inv_mp,
                        out,
                    )
                } else {
                    self.count_one(film, motion, p0, p1, out);
                    0
                };
                if passes > 0 {
                    out.stats.returned += 1;
                    parts.positions[k] = p1;
                    parts.velocities[k] = v1;
                    out.ids.push(id as u32);
                    out.positions.push(p1);
                    out.velocities.push(v1);
                    out.heat.push(heat);
                }
            }
            self.prev[id] = parts.positions[k];
            self.seen[id] = self.step;
        }
        self.node_v = node_v;
        self.nodes_prev.clear();
        self.nodes_prev.extend_from_slice(nodes);
    }

    /// Without a response: counts a particle whose path p0 → p1 enters the film's back.
    fn count_one(
        &mut self,
        film: &Film<'_>,
        motion: f64,
        p0: [f64; 3],
        p1: [f64; 3],
        out: &mut Collisions,
    ) {
        if let Some((t, _, _)) = self.earliest_entry(film, motion, p0, p1) {
            out.stats.unresolved += 1;
            let x = film.topo.triangles[t as usize].map(|i| film.nodes[i as usize]);
            if let Some(nh) = unit_normal(x) {
                out.stats.max_depth = out.stats.max_depth.max(-dot(sub(p1, x[0]), nh));
            }
        }
    }

    /// The response to one particle whose path runs from `p0` (t_n) to `p1` (t_{n+1}, velocity
    /// `v1`): impacts until its path enters no triangle's back, at most [`MAX_PASSES`]; then the
    /// fail-safe (see the module doc). Returns the number of impacts (0: none was needed).
    #[allow(clippy::too_many_arguments)]
    fn respond_one(
        &mut self,
        film: &Film<'_>,
        motion: f64,
        node_v: &mut [[f64; 3]],
        p0: [f64; 3],
        p1: &mut [f64; 3],
        v1: &mut [f64; 3],
        heat: &mut f64,
        inv_mp: f64,
        out: &mut Collisions,
    ) -> usize {
        let r = film.restitution;
        let nodes = film.nodes;
        let mut passes = 0;
        // The first impact's triangle, crossing point and normal (for the fail-safe).
        let mut first: Option<([usize; 3], [f64; 3], [f64; 3])> = None;
        while let Some((t, _, bary)) = self.earliest_entry(film, motion, p0, *p1) {
            let tri = film.topo.triangles[t as usize].map(|i| i as usize);
            let x = tri.map(|i| nodes[i]);
            let Some(nh) = unit_normal(x).or_else(|| unit_normal(tri.map(|i| self.nodes_prev[i])))
            else {
                break; // a triangle collapsed to a segment at both ends: no side to return to
            };
            let depth = -dot(sub(*p1, x[0]), nh);
            if passes == 0 {
                out.stats.max_depth = out.stats.max_depth.max(depth);
                first = Some((tri, bary, nh));
            }
            if passes == MAX_PASSES {
                break;
            }
            passes += 1;
            out.stats.impacts += 1;
            // Position: mirrored across the plane (d in front of it, at least σ), whatever the
            // restitution: a parcel that stops at the film would sit on it, and the next fold to
            // close would find it there; or, ending in front of the plane beside the triangle,
            // σ in front of the crossing point.
            *p1 = if depth > 0.0 {
                axpy(*p1, depth + depth.max(film.separation), nh)
            } else {
                axpy(point_at(x, bary), film.separation, nh)
            };
            // Velocity: the impulse against the contact point, the kinetic energy it removes
            // (½ (1 − r²) w²/(1/m_p + Σ λ²/m)) given to the particle as heat.
            let u = (0..3).fold([0.0; 3], |u, j| axpy(u, bary[j], node_v[tri[j]]));
            let w = dot(sub(*v1, u), nh);
            let inv_t: f64 = (0..3)
                .map(|j| bary[j] * bary[j] * film.inv_mass[tri[j]])
                .sum();
            let inv_w = inv_mp + inv_t;
            if w < 0.0 && inv_w > 0.0 {
                let j_n = -(1.0 + r) * w / inv_w;
                if inv_mp > 0.0 {
                    *heat += 0.5 * (1.0 - r * r) * w * w / inv_w * inv_mp;
                }
                *v1 = axpy(*v1, j_n * inv_mp, nh);
                for j in 0..3 {
                    let imp = scale(nh, -bary[j] * j_n);
                    let i = tri[j];
                    out.node_impulses[i] = add(out.node_impulses[i], imp);
                    node_v[i] = axpy(node_v[i], film.inv_mass[i], imp);
                }
            }
        }
        if passes == 0 || self.earliest_entry(film, motion, p0, *p1).is_none() {
            return passes;
        }
        // Fail-safe: the start point, if no film swept over it, else σ in front of the first
        // crossing point carried with its triangle; the velocity keeps its impulses.
        out.stats.fail_safe += 1;
        if self.earliest_entry(film, motion, p0, p0).is_none() {
            *p1 = p0;
            return passes;
        }
        if let Some((tri, bary, nh)) = first {
            let c = axpy(point_at(tri.map(|i| nodes[i]), bary), film.separation, nh);
            if self.earliest_entry(film, motion, p0, c).is_none() {
                *p1 = c;
                return passes;
            }
            // The start point carried with the first triangle (its offset from the plane and
            // its barycentric position kept): a particle riding a fold that closes or lifts.
            let x0 = tri.map(|i| self.nodes_prev[i]);
            if let Some(n0) = unit_normal(x0) {
                let h = dot(sub(p0, x0[0]), n0).max(film.separation);
                let b0 = plane_weights(x0, p0);
                let c = axpy(point_at(tri.map(|i| nodes[i]), b0), h, nh);
                if self.earliest_entry(film, motion, p0, c).is_none() {
                    *p1 = c;
                    return passes;
                }
            }
        }
        out.stats.unresolved += 1;
        passes
    }

    /// The earliest entry into the back of any triangle along p0 → p1 over the step: triangle,
    /// τ and barycentric weights (ties to the smaller triangle index).
    fn earliest_entry(
        &mut self,
        film: &Film<'_>,
        motion: f64,
        p0: [f64; 3],
        p1: [f64; 3],
    ) -> Option<(u32, f64, [f64; 3])> {
        let mut seg = Aabb::EMPTY;
        seg.include(p0);
        seg.include(p1);
        // A triangle whose nodes moved by up to `motion` may have swept the path: its box now,
        // grown by that motion, meets the path's box.
        let swept = seg.grown(motion);
        self.stamp += 1;
        let mut best: Option<(u32, f64, [f64; 3])> = None;
        let (lo, hi) = film.grid.cell_range(&swept);
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    for &t in film.grid.cell([x, y, z]) {
                        let ti = t as usize;
                        if self.tri_stamp[ti] == self.stamp {
                            continue;
                        }
                        self.tri_stamp[ti] = self.stamp;
                        let b = &film.boxes[ti];
                        if (0..3).any(|k| {
                            b.min[k] - motion > seg.max[k] || b.max[k] + motion < seg.min[k]
                        }) {
                            continue;
                        }
                        let tri = film.topo.triangles[ti].map(|i| i as usize);
                        let x0 = tri.map(|i| self.nodes_prev[i]);
                        let x1 = tri.map(|i| film.nodes[i]);
                        if let Some((tau, bary)) = first_entry(p0, p1, x0, x1) {
                            if best.is_none_or(|b| tau < b.1 || (tau == b.1 && t < b.0)) {
                                best = Some((t, tau, bary));
                            }
                        }
                    }
                }
            }
        }
        best
    }
}

/// Barycentric weights of the projection of `p` on the plane of triangle `x`.
fn plane_weights(x: [[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    let n = cross(sub(x[1], x[0]), sub(x[2], x[0]));
    let inv = 1.0 / dot(n, n);
    let la = dot(cross(sub(x[2], x[1]), sub(p, x[1])), n) * inv;
    let lb = dot(cross(sub(x[0], x[2]), sub(p, x[2])), n) * inv;
    [la, lb, 1.0 - la - lb]
}

/// The point of triangle `x` with barycentric weights `bary`.
fn point_at(x: [[f64; 3]; 3], bary: [f64; 3]) -> [f64; 3] {
    (0..3).fold([0.0; 3], |c, j| axpy(c, bary[j], x[j]))
}

/// Unit normal (b − a) × (c − a) / |…| of a triangle, None if degenerate.
fn unit_normal(x: [[f64; 3]; 3]) -> Option<[f64; 3]> {
    let n = cross(sub(x[1], x[0]), sub(x[2], x[0]));
    let l = dot(n, n).sqrt();
    (l > 0.0).then(|| scale(n, 1.0 / l))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRI: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

    /// A path through a resting triangle from its front (+z) enters its back at the time it
    /// meets the plane, with the barycentric weights of the crossing point; from the back, or
    /// beside the triangle, there is no entry.
    #[test]
    fn a_path_through_a_triangle_enters_its_back_once() {
        let (tau, bary) = first_entry([0.2, 0.3, 0.3], [0.2, 0.3, -0.1], TRI, TRI).unwrap();
        assert!((tau - 0.75).abs() < 1e-15, "{tau}");
        for (b, e) in bary.iter().zip([0.5, 0.2, 0.3]) {
            assert!((b - e).abs() < 1e-12, "{bary:?}");
        }
        assert_eq!(
            first_entry([0.2, 0.3, -0.1], [0.2, 0.3, 0.3], TRI, TRI),
            None
        );
        assert_eq!(
            first_entry([0.8, 0.8, 0.3], [0.8, 0.8, -0.3], TRI, TRI),
            None
        );
        // Ending exactly on the plane is not yet an entry; leaving it for the back is.
        assert_eq!(
            first_entry([0.2, 0.3, 0.3], [0.2, 0.3, 0.0], TRI, TRI),
            None
        );
        assert!(first_entry([0.2, 0.3, 0.0], [0.2, 0.3, -1e-9], TRI, TRI).is_some());
    }

    /// A triangle sweeping over a resting particle: an entry, at the time it passes it.
    #[test]
    fn a_triangle_swept_over_a_resting_particle_is_an_entry() {
        let up = TRI.map(|p| [p[0], p[1], p[2] + 1.0]);
        let p = [0.25, 0.25, 0.4];
        let (tau, _) = first_entry(p, p, TRI, up).unwrap();
        assert!((tau - 0.4).abs() < 1e-12, "{tau}");
        // Moving away from it: none.
        let down = TRI.map(|p| [p[0], p[1], p[2] - 1.0]);
        assert_eq!(first_entry(p, p, TRI, down), None);
    }
}
