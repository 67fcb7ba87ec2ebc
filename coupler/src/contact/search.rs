//! The contact search of the paper (§3.2.2, steps ①–④) with a leak-proof and force-correct
//! treatment of step ④.
//!
//! For each reported particle S:
//! 1–2. *Candidates.* The paper takes the elements sharing the node nearest to S, assuming
//!    that S touches one of them. That fails for large or elongated elements (a fan closing a
//!    tube end: S just behind the middle of a fan triangle is nearer to a node of the side wall
//!    than to any node of that triangle, and leaks). Here the candidates are the elements whose
//!    bounding box comes within the contact reach ρ of S (uniform [`CellGrid`] over element
//!    boxes, rebuilt every step), which provably contains the closest
//!    element. ρ is a bound on how far from the surface a contacting particle can
//!    be (see [`ContactSearch::search_reach`]), so particles far on the gas side cost one lookup.
//! 3. *Target segment.* On each candidate the closest point to S is found (Ericson's Voronoi
//!    regions; the face region is exactly the paper's three same-side tests of the projection
//!    S′). Closest point inside a face ⇒ that face is the target segment, with gap
//!    g = (X_S − X_m1)·ζ − offset.
//! 4. *Ridges and valleys.* Closest point on an edge or a vertex (S projects into no element
//!    near it): S is penetrating iff (S − C)·n < 0, with n the pseudo-normal of that feature
//!    (sum of the two face normals for an edge, angle-weighted sum for a vertex). This is the
//!    exact inside/outside sign for a closed, consistently wound mesh (Bærentzen & Aanæs, IEEE
//!    TVCG 11(3), 2005); "some neighbour element has g < 0" is not: a particle well on the gas
//!    side of one face can be behind the plane of another face sharing the node. The reaction
//!    then follows [`FallbackRule`]. Free boundary edges and vertices of an open mesh (the ring
//!    glued to the tank) give no contact: a particle beside a free edge has not gone through the
//!    sheet.
//!
//! Node reactions are accumulated serially in particle input order (deterministic).

use super::grid::CellGrid;
use super::guard::Guard;
use super::penalty::{
    angle_at, closest_point_on_triangle, penalty_energy, penalty_force, plane_barycentric, Closest,
    Feature,
};
use super::topology::{Topology, NONE};
use super::vec3::{add, axpy, dot, norm2, normalize, scale, sub, tri_normal};
use super::{ContactError, ContactForces, ContactParams, ContactStats, FallbackRule};
use protocol::geometry::Aabb;
use rayon::prelude::*;

/// Contact search between reported fluid particles and the membrane mesh, built once from the
/// topology; buffers are reused across steps.
#[derive(Debug, Clone)]
pub struct ContactSearch {
    topo: Topology,
    params: ContactParams,
    boundary_node: Vec<bool>,
    /// (x2 − x1) × (x3 − x1) per triangle, and its unit vector ζ (zero if degenerate).
    raw_normals: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    /// Element boxes grown by `grid_skin`, binned in a uniform grid when the node positions
    /// were `grid_nodes`, and kept while no node has moved farther than the skin from there
    /// (every current box lies inside its binned one, so a cell query still yields every
    /// element it must, and ties are broken by element index: the result does not depend on
    /// the grid). Per element its current box and the cell range it is binned in (each
    /// element is examined once per query, in the first cell it shares with it).
    tri_grid: CellGrid,
    grid_nodes: Vec<[f64; 3]>,
    grid_skin: f64,
    /// Grids laid out so far (tests and timing).
    grid_builds: u64,
    /// Rebinning at every call (tests: the kept grid must give the same bits).
    rebin_always: bool,
    tri_box: Vec<Aabb>,
    tri_range: Vec<([usize; 3], [usize; 3])>,
    /// Node positions of the previous call and the largest node displacement since then.
    prev_nodes: Vec<[f64; 3]>,
    mesh_motion: f64,
    guard: Guard,
    crossed_ids: Vec<u32>,
    results: Vec<Option<Contact>>,
    /// Hold the particles the guard saw go through the membrane (see
    /// [`ContactSearch::set_hold_crossed`]); off by default.
    hold_crossed: bool,
    /// The guard's test is the swept one (see [`ContactSearch::set_swept_guard`]).
    swept_guard: bool,
    /// Per particle id: m_i/m_max, the factor of its penalty (empty: all particles weigh the
    /// same, ε for every one; see [`ContactSearch::set_particle_masses`]).
    penalty_scale: Vec<f64>,
}

/// Below this many reported particles the search runs on the calling thread (waking a thread
/// costs tens of µs, PERF-NOTES.md).
const PARALLEL_MIN: usize = 4096;

/// The element grid's largest skin, in cells: nodes may move this far before the grid is
/// rebinned.
const GRID_SKIN: f64 = 0.1;
/// The skin in steps of the current node speed: a mesh moving steadily is rebinned about this
/// often (unless the cap above comes first).
const GRID_SKIN_STEPS: f64 = 50.0;

/// How the reaction of one contact is spread on the nodes.
#[derive(Debug, Clone, Copy)]
enum Reaction {
    /// −F at a point of triangle `tri` with barycentric weights `bary`.
    Point { tri: u32, bary: [f64; 3] },
    /// The paper's average over the elements of `node` that S is behind (`count` of them).
    Average { node: u32, count: u32 },
}

/// One resolved contact.
#[derive(Debug, Clone, Copy)]
struct Contact {
    force: [f64; 3],
    gap: f64,
    energy: f64,
    fallback: bool,
    reaction: Reaction,
}

impl ContactSearch {
    /// Builds the search for a mesh of `n_nodes` nodes; checks indices, manifoldness and the
    /// winding consistency (all normals to the same side).
    pub fn new(
        triangles: &[[u32; 3]],
        n_nodes: usize,
        params: ContactParams,
    ) -> Result<Self, ContactError> {
        params.validate()?;
        let topo = Topology::new(triangles, n_nodes)?;
        let mut boundary_node = vec![false; n_nodes];
        for (t, tri) in topo.triangles.iter().enumerate() {
            for k in 0..3 {
                if topo.across[t][k] == NONE {
                    boundary_node[tri[k] as usize] = true;
                    boundary_node[tri[(k + 1) % 3] as usize] = true;
                }
            }
        }
        let nt = topo.triangles.len();
        Ok(ContactSearch {
            topo,
            params,
            boundary_node,
            raw_normals: vec![[0.0; 3]; nt],
            normals: vec![[0.0; 3]; nt],
            tri_grid: CellGrid::default(),
            grid_nodes: Vec::new(),
            grid_skin: 0.0,
            grid_builds: 0,
            rebin_always: false,
            tri_box: vec![Aabb::EMPTY; nt],
            tri_range: vec![([0; 3], [0; 3]); nt],
            prev_nodes: Vec::new(),
            mesh_motion: f64::INFINITY,
            guard: Guard::default(),
            crossed_ids: Vec::new(),
            results: Vec::new(),
            hold_crossed: false,
            swept_guard: false,
            penalty_scale: Vec::new(),
        })
    }

    /// The particles' masses by id: particle i gets the penalty ε m_i/m_max, so that every
    /// penalty oscillator has the heaviest particle's frequency √(ε/m_max) — the stable step
    /// the run plan checks holds for all, and a particle is stopped within the same depth per
    /// unit of approach speed whatever its mass. Without it a particle much lighter than the
    /// heaviest (the tube's gas at a fraction of the tank's pressure, `tube.gas_pressure`) would
    /// oscillate at ω Δt ≫ √2 and gain energy at every impact. Equal masses (the paper's): ε
    /// for every particle, the same bits as without the call.
    pub fn set_particle_masses(&mut self, masses: &[f64]) {
        let max = masses.iter().fold(0.0f64, |a, &m| a.max(m));
        self.penalty_scale.clear();
        if max > 0.0 && masses.iter().any(|&m| m != max) {
            self.penalty_scale.extend(masses.iter().map(|&m| m / max));
        }
    }

    /// The penalty of particle `id` (see [`ContactSearch::set_particle_masses`]).
    fn penalty_of(&self, id: u32) -> f64 {
        match self.penalty_scale.get(id as usize) {
            Some(&f) => self.params.penalty * f,
            None => self.params.penalty,
        }
    }

    /// Hold crossed particles: a particle whose path since its previous report went through
    /// triangle t from the gas side (the [`Guard`]) and that the closest-feature search does not
    /// hold gets the penalty of t's plane, ε (−g) ζ_t with g = (S − X_t1)·ζ_t − offset (< 0
    /// behind it), the reaction at the closest point of t, until it is back on the gas side.
    ///
    /// Why: the closest-feature sign (pseudo-normal) is exact for a closed mesh, but at a crease
    /// folded nearly flat (a pleat of the slack film, the two faces' normals ≈ 170–178° apart)
    /// the edge pseudo-normal ζ_1 + ζ_2 nearly vanishes and its sign is decided by rounding-size
    /// residues of the geometry: a particle that crossed one face of the pleat is then judged on
    /// the gas side, is never pushed back, and leaves through the film (found in the paper scene
    /// at 3× pressure with a stiff penalty and with 15 µm films). The crossing of the path is
    /// unambiguous. Penalty energy ½ ε g² (conservative for fixed t); the reaction at the
    /// closest point (not the projection) keeps the forces bounded when S is beside t, at the
    /// cost of a small couple.
    pub fn set_hold_crossed(&mut self, on: bool) {
        self.hold_crossed = on;
    }

    /// The collision guard's test continuous in time (particle and triangle nodes moving
    /// linearly over the step: a film sweeping over a particle is a crossing) instead of the
    /// particle's path against the triangles where they are now (the default); see
    /// [`super::guard`].
    pub fn set_swept_guard(&mut self, on: bool) {
        self.swept_guard = on;
    }

    pub fn params(&self) -> &ContactParams {
        &self.params
    }

    pub fn n_nodes(&self) -> usize {
        self.topo.n_nodes
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.topo.triangles
    }

    /// The crossing guard's memory of the previous reports (for a checkpoint).
    pub fn guard(&self) -> &Guard {
        &self.guard
    }

    /// Restores the crossing guard's memory from a checkpoint: the next
    /// [`ContactSearch::compute`] continues as the interrupted run did.
    pub fn restore_guard(&mut self, guard: Guard) {
        self.guard = guard;
    }

    /// Ids of the particles counted in `stats.crossed` by the last [`ContactSearch::compute`].
    pub fn crossed_ids(&self) -> &[u32] {
        &self.crossed_ids
    }

    /// Box the fluid must report next step: the mesh box grown by `margin` (choose at least
    /// 2 × the largest particle travel per step + the kernel support + `max_depth`).
    pub fn report_box(nodes: &[[f64; 3]], margin: f64) -> Aabb {
        Aabb::of_points(nodes).grown(margin)
    }

    /// Penalty forces for the reported particles (`particles[i]` has global id `ids[i]`) on the
    /// mesh at `nodes`. Particles are processed in input order; `out` is overwritten.
    pub fn compute(
        &mut self,
        nodes: &[[f64; 3]],
        particles: &[[f64; 3]],
        ids: &[u32],
        out: &mut ContactForces,
    ) -> Result<(), ContactError> {
        if nodes.len() != self.topo.n_nodes {
            return Err(ContactError::NodeCount {
                expected: self.topo.n_nodes,
                got: nodes.len(),
            });
        }
        if ids.len() != particles.len() {
            return Err(ContactError::IdCount {
                particles: particles.len(),
                ids: ids.len(),
            });
        }
        if let Some(i) = nodes.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(ContactError::NonFinite {
                what: "node",
                index: i as u64,
                position: nodes[i],
            });
        }
        if let Some(i) = particles
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            return Err(ContactError::NonFinite {
                what: "particle id",
                index: ids[i] as u64,
                position: particles[i],
            });
        }
        self.prepare(nodes);
        out.particle_ids.clear();
        out.particle_forces.clear();
        out.node_forces.clear();
        out.node_forces.resize(nodes.len(), [0.0; 3]);
        let mut stats = ContactStats::default();
        self.crossed_ids.clear();
        self.guard
            .begin_step(self.swept_guard.then_some(nodes), self.topo.triangles.len());
        // Resolution is a pure function of (mesh, particle, its previous report): parallel over
        // particles into a reused buffer, then everything order-dependent (reactions, guard)
        // serially in input order, so the bits do not depend on the thread count.
        let mut results = std::mem::take(&mut self.results);
        results.clear();
        results.resize(particles.len(), None);
        {
            let this = &*self;
            let job = |(r, (s, id)): (&mut Option<Contact>, (&[f64; 3], &u32))| {
                *r = this.resolve(nodes, *s, this.search_reach(*id, *s), this.penalty_of(*id));
            };
            if particles.len() >= PARALLEL_MIN {
                results
                    .par_iter_mut()
                    .zip(particles.par_iter().zip(ids.par_iter()))
                    .with_min_len(1024)
                    .for_each(job);
            } else {
                results
                    .iter_mut()
                    .zip(particles.iter().zip(ids.iter()))
                    .for_each(job);
            }
        }
        for (i, &s) in particles.iter().enumerate() {
            let contact = results[i];
            if let Some(c) = contact {
                stats.contacts += 1;
                stats.fallback_contacts += c.fallback as usize;
                stats.max_penetration = stats.max_penetration.max(-c.gap);
                stats.penalty_energy += c.energy;
                out.particle_ids.push(ids[i]);
                out.particle_forces.push(c.force);
                self.apply_reaction(nodes, s, &c, &mut out.node_forces);
            }
            let behind = self.guard.track(
                ids[i],
                s,
                contact.map_or(0.0, |c| -c.gap),
                nodes,
                &self.topo,
                &self.raw_normals,
                &self.tri_grid,
                &self.tri_box,
                self.swept_guard,
            );
            if let (Some(t), None) = (behind, contact) {
                let tri = self.topo.triangles[t as usize];
                let x = tri.map(|k| nodes[k as usize]);
                let z = self.normals[t as usize];
                let depth = -dot(sub(s, x[0]), z);
                let g = -depth - self.params.offset;
                if self.hold_crossed && g < 0.0 && z != [0.0; 3] {
                    let eps = self.penalty_of(ids[i]);
                    let cl = closest_point_on_triangle(s, x[0], x[1], x[2]);
                    let c = Contact {
                        force: penalty_force(eps, g, z),
                        gap: g,
                        energy: penalty_energy(eps, g),
                        fallback: false,
                        reaction: Reaction::Point {
                            tri: t,
                            bary: cl.bary,
                        },
                    };
                    stats.contacts += 1;
                    stats.held_crossed += 1;
                    stats.max_penetration = stats.max_penetration.max(-g);
                    stats.penalty_energy += c.energy;
                    out.particle_ids.push(ids[i]);
                    out.particle_forces.push(c.force);
                    self.apply_reaction(nodes, s, &c, &mut out.node_forces);
                    self.guard.set_penetration(ids[i], -g);
                } else {
                    stats.crossed += 1;
                    stats.crossed_max_depth = stats.crossed_max_depth.max(depth);
                    self.crossed_ids.push(ids[i]);
                }
            }
        }
        self.results = results;
        out.stats = stats;
        Ok(())
    }

    /// Bound ρ on the distance between particle `id` at `s` and the membrane if it is in
    /// contact now.
    ///
    /// The signed distance to the membrane is 1-Lipschitz in the particle position and changes
    /// by at most the largest node displacement δ_m when the mesh moves (every surface point
    /// is a convex combination of nodes). A particle with penetration p' = max(0, −g') at its
    /// previous report, having moved by δ since, has now p ≤ p' + δ + δ_m, and if in contact
    /// its distance to the surface is at most offset + p' + δ + δ_m. Particles not reported in
    /// the previous step get offset + `max_depth`.
    pub fn search_reach(&self, id: u32, s: [f64; 3]) -> f64 {
        let depth = match self.guard.motion_hint(id, s) {
            Some((pen, travel)) => (pen + travel + self.mesh_motion).min(self.params.max_depth),
            None => self.params.max_depth,
        };
        self.params.offset + depth
    }

    /// Normals and boxes for the current node positions; the element grid is rebinned only
    /// once a node has moved farther than its skin since the last binning.
    fn prepare(&mut self, nodes: &[[f64; 3]]) {
        if self.prev_nodes.len() == nodes.len() {
            let mut m2: f64 = 0.0;
            for (a, b) in nodes.iter().zip(&self.prev_nodes) {
                m2 = m2.max(norm2(sub(*a, *b)));
            }
            self.mesh_motion = m2.sqrt();
        } else {
            self.mesh_motion = f64::INFINITY;
        }
        self.prev_nodes.clear();
        self.prev_nodes.extend_from_slice(nodes);
        for (t, tri) in self.topo.triangles.iter().enumerate() {
            let x = tri.map(|i| nodes[i as usize]);
            let n = tri_normal(x[0], x[1], x[2]);
            self.raw_normals[t] = n;
            self.normals[t] = normalize(n);
            let mut b = Aabb::EMPTY;
            for p in x {
                b.include(p);
            }
            self.tri_box[t] = b;
        }
        let kept = !self.rebin_always
            && self.grid_nodes.len() == nodes.len()
            && nodes
                .iter()
                .zip(&self.grid_nodes)
                .all(|(a, b)| norm2(sub(*a, *b)) <= self.grid_skin * self.grid_skin);
        if !kept {
            self.rebin(nodes);
        }
    }

    /// Lays the element grid out for `nodes` (cells of 1.5 mean edges) and bins every element
    /// box grown by the skin: [`GRID_SKIN_STEPS`] times the last step's largest node
    /// displacement, at most [`GRID_SKIN`] cells (a mesh that has not moved gets none, and its
    /// queries meet no more elements than with a fresh grid).
    fn rebin(&mut self, nodes: &[[f64; 3]]) {
        let mut sum_edge = 0.0;
        for tri in &self.topo.triangles {
            let x = tri.map(|i| nodes[i as usize]);
            for k in 0..3 {
                sum_edge += norm2(sub(x[(k + 1) % 3], x[k])).sqrt();
            }
        }
        let mean_edge = sum_edge / (3 * self.topo.triangles.len()) as f64;
        let motion = if self.mesh_motion.is_finite() {
            self.mesh_motion
        } else {
            0.0
        };
        let skin = (GRID_SKIN * 1.5 * mean_edge).min(GRID_SKIN_STEPS * motion);
        let max_reach = self.params.offset + self.params.max_depth;
        let bounds = Aabb::of_points(nodes).grown((max_reach + skin) * (1.0 + 1e-9) + 1e-300);
        let max_cells = (4 * self.topo.triangles.len()).max(1 << 12);
        self.tri_grid.layout(&bounds, 1.5 * mean_edge, max_cells);
        for (r, b) in self.tri_range.iter_mut().zip(&self.tri_box) {
            // binned a little wider than the kept test's skin: rounding cannot let a box out
            *r = self.tri_grid.cell_range(&b.grown(skin * (1.0 + 1e-6)));
        }
        self.tri_grid.bin_ranges(&self.tri_range);
        self.grid_nodes.clear();
        self.grid_nodes.extend_from_slice(nodes);
        self.grid_skin = skin;
        self.grid_builds += 1;
    }

    /// Steps 1–3: the closest point of the membrane to `s` if nearer than `reach`: distance²,
    /// element and closest point.
    fn closest_element(
        &self,
        nodes: &[[f64; 3]],
        s: [f64; 3],
        reach: f64,
    ) -> Option<(f64, u32, Closest)> {
        let g = &self.tri_grid;
        let c = g.coords(s);
        if !g.inside(c) {
            return None; // the grid covers the mesh box grown by the largest reach
        }
        let lo = g.clamp(g.coords(sub(s, [reach; 3])));
        let hi = g.clamp(g.coords(add(s, [reach; 3])));
        let mut best: Option<(f64, u32, Closest)> = None;
        let mut d2 = reach * reach;
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    for &e in g.cell([x, y, z]) {
                        let tl = &self.tri_range[e as usize].0;
                        if lo[0].max(tl[0]) != x || lo[1].max(tl[1]) != y || lo[2].max(tl[2]) != z {
                            continue;
                        }
                        // culls: distance to the element's box, then to its plane
                        let b = &self.tri_box[e as usize];
                        let mut db = 0.0;
                        for k in 0..3 {
                            let o = (b.min[k] - s[k]).max(s[k] - b.max[k]).max(0.0);
                            db += o * o;
                        }
                        if db > d2 {
                            continue;
                        }
                        let z = self.normals[e as usize];
                        let xe = self.topo.triangles[e as usize].map(|i| nodes[i as usize]);
                        let dp = dot(sub(s, xe[0]), z);
                        if dp * dp > d2 || z == [0.0; 3] {
                            continue;
                        }
                        let ce = closest_point_on_triangle(s, xe[0], xe[1], xe[2]);
                        let de = norm2(sub(s, ce.point));
                        // Ties go to the smaller element index: the result does not depend
                        // on the order the grid yields the candidates in.
                        if de < d2 || (de == d2 && best.is_none_or(|b| e < b.1)) {
                            d2 = de;
                            best = Some((de, e, ce));
                        }
                    }
                }
            }
        }
        best
    }

    /// Steps 1–4 for one particle with penalty `eps`: the contact, if S is penetrating.
    fn resolve(&self, nodes: &[[f64; 3]], s: [f64; 3], reach: f64, eps: f64) -> Option<Contact> {
        let (d2, t, cl) = self.closest_element(nodes, s, reach)?;
        // the paper's "nearest node": the node of the target element nearest to C
        let c = {
            let tri = self.topo.triangles[t as usize];
            let k = (0..3).fold(0, |k, j| if cl.bary[j] > cl.bary[k] { j } else { k });
            tri[k] as usize
        };
        let offset = self.params.offset;
        let tri = self.topo.triangles[t as usize];
        // signed distance s_d (positive on the gas side) and the pseudo-normal of the feature
        let (pseudo, fallback) = match cl.feature {
            Feature::Face => (self.normals[t as usize], false),
            Feature::Edge(k) => {
                let other = self.topo.across[t as usize][k as usize];
                if other == NONE {
                    return None; // free boundary edge
                }
                (
                    add(self.normals[t as usize], self.normals[other as usize]),
                    true,
                )
            }
            Feature::Vertex(k) => {
                let v = tri[k as usize] as usize;
                if self.boundary_node[v] {
                    return None; // free boundary vertex
                }
                (self.vertex_pseudo_normal(nodes, v), true)
            }
        };
        let dist = d2.sqrt();
        let (sd, dir) = if !fallback {
            (dot(sub(s, nodes[tri[0] as usize]), pseudo), pseudo)
        } else {
            let rel = sub(s, cl.point);
            let side = dot(rel, pseudo);
            let sign = if side < 0.0 { -1.0 } else { 1.0 };
            let dir = if dist > 0.0 {
                scale(rel, sign / dist)
            } else {
                normalize(pseudo)
            };
            (sign * dist, dir)
        };
        let gap = sd - offset;
        if gap >= 0.0 {
            return None;
        }
        if !fallback || self.params.fallback == FallbackRule::ClosestFeature {
            return Some(Contact {
                force: penalty_force(eps, gap, dir),
                gap,
                energy: penalty_energy(eps, gap),
                fallback,
                reaction: Reaction::Point {
                    tri: t,
                    bary: cl.bary,
                },
            });
        }
        // the paper's average over the neighbour elements S is behind
        let mut force = [0.0; 3];
        let mut energy = 0.0;
        let mut count = 0u32;
        for &e in self.topo.elements_of(c) {
            let z = self.normals[e as usize];
            if z == [0.0; 3] {
                continue;
            }
            let m1 = nodes[self.topo.triangles[e as usize][0] as usize];
            let g = dot(sub(s, m1), z) - offset;
            if g < 0.0 {
                force = add(force, penalty_force(eps, g, z));
                energy += penalty_energy(eps, g);
                count += 1;
            }
        }
        if count == 0 {
            return None;
        }
        let inv = 1.0 / count as f64;
        Some(Contact {
            force: scale(force, inv),
            gap,
            energy: energy * inv,
            fallback,
            reaction: Reaction::Average {
                node: c as u32,
                count,
            },
        })
    }

    /// Angle-weighted pseudo-normal Σ α_e ζ_e over the elements sharing node v.
    fn vertex_pseudo_normal(&self, nodes: &[[f64; 3]], v: usize) -> [f64; 3] {
        let mut n = [0.0; 3];
        for &e in self.topo.elements_of(v) {
            let tri = self.topo.triangles[e as usize];
            let k = tri.iter().position(|&i| i as usize == v).unwrap_or(0);
            let a = nodes[tri[k] as usize];
            let b = nodes[tri[(k + 1) % 3] as usize];
            let c = nodes[tri[(k + 2) % 3] as usize];
            n = axpy(n, angle_at(a, b, c), self.normals[e as usize]);
        }
        n
    }

    /// Spreads the reaction −F of one contact on the nodes (moment-conserving weights).
    fn apply_reaction(
        &self,
        nodes: &[[f64; 3]],
        s: [f64; 3],
        c: &Contact,
        node_forces: &mut [[f64; 3]],
    ) {
        match c.reaction {
            Reaction::Point { tri, bary } => {
                let tri = self.topo.triangles[tri as usize];
                for k in 0..3 {
                    let f = &mut node_forces[tri[k] as usize];
                    *f = axpy(*f, -bary[k], c.force);
                }
            }
            Reaction::Average { node, count } => {
                let eps = self.params.penalty;
                let inv = 1.0 / count as f64;
                for &e in self.topo.elements_of(node as usize) {
                    let z = self.normals[e as usize];
                    if z == [0.0; 3] {
                        continue;
                    }
                    let tri = self.topo.triangles[e as usize];
                    let x = tri.map(|i| nodes[i as usize]);
                    let g = dot(sub(s, x[0]), z) - self.params.offset;
                    if g < 0.0 {
                        let r = scale(penalty_force(eps, g, z), inv);
                        let lam =
                            plane_barycentric(s, x[0], x[1], x[2], self.raw_normals[e as usize]);
                        for k in 0..3 {
                            let f = &mut node_forces[tri[k] as usize];
                            *f = axpy(*f, -lam[k], r);
                        }
                    }
                }
            }
        }
    }
}

/// The tests' 20 mm flat patch (8 × 8 quads at z = 0) and its search with the paper's ε and
/// search depth `max_depth`.
#[cfg(test)]
fn patch_search(max_depth: f64) -> (protocol::geometry::TriMesh, ContactSearch) {
    let patch = crate::contact::testmesh::flat_patch(8, 20e-3, 0.0);
    let params = ContactParams {
        penalty: 7000.0,
        offset: 0.0,
        max_depth,
        fallback: FallbackRule::ClosestFeature,
    };
    let search =
        ContactSearch::new(&patch.triangles, patch.positions.len(), params).expect("valid patch");
    (patch, search)
}

#[cfg(test)]
mod hold_crossed_tests {
    use super::*;

    /// A particle that jumps through a flat patch deeper than the search reach in one step: the
    /// closest-feature search does not see it, the guard does; held, it is pushed back.
    fn jump(hold: bool) -> (ContactForces, Vec<u32>) {
        let (patch, mut search) = patch_search(1e-4);
        search.set_hold_crossed(hold);
        let mut out = ContactForces::default();
        let x0 = [-1.3e-3, 0.7e-3, 2e-4];
        search
            .compute(&patch.positions, &[x0], &[0], &mut out)
            .expect("valid input");
        assert!(out.particle_ids.is_empty());
        let x1 = [-1.3e-3, 0.7e-3, -5e-4];
        search
            .compute(&patch.positions, &[x1], &[0], &mut out)
            .expect("valid input");
        let crossed = search.crossed_ids().to_vec();
        (out, crossed)
    }

    #[test]
    fn a_crossed_particle_is_held_only_when_asked() {
        let (out, crossed) = jump(false);
        assert!(out.particle_ids.is_empty());
        assert_eq!(out.stats.crossed, 1);
        assert_eq!(crossed, vec![0]);

        let (out, crossed) = jump(true);
        assert!(crossed.is_empty());
        assert_eq!(out.stats.crossed, 0);
        assert_eq!(out.stats.held_crossed, 1);
        assert_eq!(out.particle_ids, vec![0]);
        let f = out.particle_forces[0];
        assert!(
            (f[2] - 7000.0 * 5e-4).abs() < 1e-9 && f[0] == 0.0 && f[1] == 0.0,
            "{f:?}"
        );
        // Newton's third law: the nodal reactions sum to −f.
        let r = out
            .node_forces
            .iter()
            .fold([0.0; 3], |a, n| [a[0] + n[0], a[1] + n[1], a[2] + n[2]]);
        for k in 0..3 {
            assert!((r[k] + f[k]).abs() < 1e-12, "{r:?}");
        }
        assert!((out.stats.penalty_energy - 0.5 * 7000.0 * 25e-8).abs() < 1e-15);
    }
}

#[cfg(test)]
mod particle_mass_tests {
    use super::*;

    /// Forces on two particles 0.1 mm behind a flat patch, with the given masses (None: not
    /// set).
    fn forces(masses: Option<&[f64]>) -> Vec<[f64; 3]> {
        let (patch, mut search) = patch_search(1e-3);
        if let Some(m) = masses {
            search.set_particle_masses(m);
        }
        let mut out = ContactForces::default();
        let xs = [[-1.3e-3, 0.7e-3, -1e-4], [2.1e-3, -0.4e-3, -1e-4]];
        search
            .compute(&patch.positions, &xs, &[0, 1], &mut out)
            .expect("valid input");
        assert_eq!(out.particle_ids, vec![0, 1]);
        out.particle_forces
    }

    /// ε m_i/m_max: equal masses change no bit, a particle 100 times lighter gets a hundredth
    /// of the force at the same depth (the heaviest's oscillator frequency).
    #[test]
    fn the_penalty_follows_the_particle_mass_relative_to_the_heaviest() {
        let plain = forces(None);
        assert_eq!(forces(Some(&[1.08e-7, 1.08e-7])), plain);
        let scaled = forces(Some(&[1.08e-7, 1.08e-9]));
        assert_eq!(scaled[0], plain[0]);
        assert!(
            (scaled[1][2] - 0.01 * plain[1][2]).abs() < 1e-15,
            "{scaled:?}"
        );
        assert!((plain[1][2] - 7000.0 * 1e-4).abs() < 1e-12, "{plain:?}");
    }
}

#[cfg(test)]
mod kept_grid_tests {
    use super::*;
    use crate::contact::rng::SplitMix64;
    use crate::contact::testmesh::icosphere;

    /// A search with the grid kept and the same search rebinning at every call, fed alike.
    struct Twins {
        kept: ContactSearch,
        fresh: ContactSearch,
        a: ContactForces,
        b: ContactForces,
    }

    impl Twins {
        fn new(search: ContactSearch) -> Twins {
            let mut fresh = search.clone();
            fresh.rebin_always = true;
            Twins {
                kept: search,
                fresh,
                a: ContactForces::default(),
                b: ContactForces::default(),
            }
        }

        /// One call of both: the kept grid's result must be the fresh one's, bit for bit.
        fn call(&mut self, nodes: &[[f64; 3]], xs: &[[f64; 3]], step: usize) -> &ContactForces {
            let ids: Vec<u32> = (0..xs.len() as u32).collect();
            self.kept
                .compute(nodes, xs, &ids, &mut self.a)
                .expect("valid");
            self.fresh
                .compute(nodes, xs, &ids, &mut self.b)
                .expect("valid");
            let (a, b) = (&self.a, &self.b);
            assert_eq!(a.particle_ids, b.particle_ids, "step {step}");
            assert_eq!(a.particle_forces, b.particle_forces, "step {step}");
            assert_eq!(a.node_forces, b.node_forces, "step {step}");
            assert_eq!(format!("{:?}", a.stats), format!("{:?}", b.stats));
            &self.a
        }
    }

    /// A breathing, wobbling sphere with particles in a shell about its surface, both moving
    /// every call: the grid kept within its skin must give every bit of a grid rebinned at
    /// every call, while rebinning only now and then.
    #[test]
    fn the_kept_element_grid_gives_the_bits_of_a_fresh_one() {
        let mesh = icosphere(3, 10e-3, [0.0; 3]);
        let params = ContactParams::paper(1e-3);
        let n = mesh.positions.len();
        let mut twins =
            Twins::new(ContactSearch::new(&mesh.triangles, n, params).expect("valid sphere"));
        let mut rng = SplitMix64::new(11);
        let mut xs: Vec<[f64; 3]> = (0..2000)
            .map(|_| scale(rng.unit_vector(), 10e-3 + rng.range(-0.6e-3, 0.6e-3)))
            .collect();
        let steps = 80;
        let mut contacts = 0;
        for step in 0..steps {
            let t = step as f64 / steps as f64;
            let nodes: Vec<[f64; 3]> = mesh
                .positions
                .iter()
                .map(|p| {
                    let wobble = 1.0 + 0.05 * (7.0 * t + 300.0 * p[2]).sin();
                    add(scale(*p, wobble), [4e-3 * t, 1e-3 * t, 0.0])
                })
                .collect();
            contacts += twins.call(&nodes, &xs, step).stats.contacts;
            for x in xs.iter_mut() {
                *x = add(*x, scale(rng.unit_vector(), 0.1e-3));
            }
        }
        assert!(
            contacts > steps,
            "the particles must touch the film: {contacts}"
        );
        assert_eq!(twins.fresh.grid_builds, steps as u64);
        let builds = twins.kept.grid_builds;
        assert!(
            builds > 1 && builds < steps as u64 / 2,
            "{builds} rebinnings in {steps} calls"
        );
    }

    /// A flat patch sliding 6 µm per call under particles held 50 µm behind it: the search
    /// reach is then ≈ 56 µm while the patch has moved up to 0.23 mm (0.85 skins) since its
    /// grid was binned at the second call (the first, with no motion seen, has no skin), so a
    /// grid binned without the skin misses the elements that slid into cells they were not
    /// binned in (the 12.5 mm patch has an element edge 22 µm below a cell border then). Same
    /// bits as rebinning at every call, with two binnings.
    #[test]
    fn a_slowly_sliding_patch_is_searched_with_a_kept_grid() {
        let patch = crate::contact::testmesh::flat_patch(8, 12.5e-3, 0.0);
        let params = ContactParams {
            penalty: 7000.0,
            offset: 0.0,
            max_depth: 1e-3,
            fallback: FallbackRule::ClosestFeature,
        };
        let mut twins = Twins::new(
            ContactSearch::new(&patch.triangles, patch.positions.len(), params)
                .expect("valid patch"),
        );
        let xs: Vec<[f64; 3]> = (0..600)
            .flat_map(|i| {
                let x = -6e-3 + 12e-3 * i as f64 / 599.0;
                [[x, 0.37e-3, -5e-5], [x, -3.1e-3, -5e-5]]
            })
            .collect();
        for step in 0..40 {
            let shift = 6e-6 * step as f64;
            let nodes: Vec<[f64; 3]> = patch
                .positions
                .iter()
                .map(|p| [p[0] + shift, p[1], p[2]])
                .collect();
            let held = twins.call(&nodes, &xs, step).particle_ids.len();
            assert!(held > 1000, "step {step}: {held}");
        }
        assert_eq!(twins.kept.grid_builds, 2);
    }

    /// A mesh that does not move is binned once, without a skin: its queries meet exactly the
    /// elements of a fresh grid.
    #[test]
    fn a_resting_mesh_is_binned_once_without_a_skin() {
        let (patch, mut search) = patch_search(1e-3);
        let mut out = ContactForces::default();
        for _ in 0..5 {
            search
                .compute(&patch.positions, &[[0.3e-3, 0.2e-3, -1e-4]], &[0], &mut out)
                .expect("valid");
        }
        assert_eq!((search.grid_builds, search.grid_skin), (1, 0.0));
        assert_eq!(out.particle_ids, vec![0]);
    }
}
