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
//! The band contact ([`ContactModel::Band`], the default) replaces step 4's sign by the side a
//! particle is known to be on: the collision response ([`super::collide`]) returns every
//! particle whose path entered the film's back, so at the start of a step every particle is
//! on the gas side, and the penalty ε (δ − d) acts along S − C on a particle closer than the
//! band δ = `offset` to the closest point C of any face, edge or vertex (unsigned distance d).
//! The paper's signed contact ([`ContactModel::Paper`]) keeps steps 1–4 as above, with
//! g = s_d − offset.
//!
//! Node reactions are accumulated serially in particle input order (deterministic).

use super::collide::{Collider, Collisions, Film, Particles};
use super::grid::CellGrid;
use super::penalty::{
    angle_at, closest_point_on_triangle, penalty_energy, penalty_force, plane_barycentric, Closest,
    Feature,
};
use super::topology::{Topology, NONE};
use super::vec3::{add, axpy, dot, norm2, normalize, scale, sub, tri_normal};
use super::{ContactError, ContactForces, ContactModel, ContactParams, ContactStats, FallbackRule};
use protocol::geometry::Aabb;
use rayon::prelude::*;

/// Contact search between reported fluid particles and the membrane mesh, built once from the
/// topology; buffers are reused across steps.
#[derive(Debug, Clone)]
pub struct ContactSearch {
    topo: Topology,
    params: ContactParams,
    boundary_node: Vec<bool>,
    /// Band weight w_k of every node (see [`ContactSearch::band_contact`]).
    band_weight: Vec<f64>,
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
    /// Node positions the normals, boxes and grid were last prepared for, and the largest node
    /// displacement between the two last distinct preparations.
    prev_nodes: Vec<[f64; 3]>,
    mesh_motion: f64,
    /// The collision response's memory of the previous report (see [`super::collide`]).
    collider: Collider,
    results: Vec<Option<Contact>>,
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

/// The separation σ a returned particle keeps in front of the film, in mean edge lengths: far
/// above rounding (a crossing is a sign change of a volume of size edge³), far below any
/// physical length.
const SEPARATION: f64 = 1e-6;

/// Most triangles a band contact spreads its reaction on (the nearest within its reach; a
/// tight fold may hold more, whose farthest then drop out).
const MAX_SHARES: usize = 32;

/// One triangle's share of a band contact's reaction: the force on its closest point to the
/// particle, barycentric weights `bary`.
#[derive(Debug, Clone, Copy, Default)]
struct Share {
    tri: u32,
    bary: [f64; 3],
    force: [f64; 3],
}

/// The soft-min width of the band contact in band widths (see [`ContactSearch::band_contact`]).
const SOFT_MIN: f64 = 0.05;
/// The band contact's reach beyond δ, in soft-min widths: triangles farther off have weight
/// below e⁻⁸ of a triangle at δ.
const SOFT_MIN_CUT: f64 = 8.0;

/// How the reaction of one contact is spread on the nodes.
#[derive(Debug, Clone, Copy)]
enum Reaction {
    /// −F at a point of triangle `tri` with barycentric weights `bary`.
    Point { tri: u32, bary: [f64; 3] },
    /// The band contact's shares, `n` of them.
    Shares { n: u8, shares: [Share; MAX_SHARES] },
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
        // Band weights: 0 on a free boundary, 1 elsewhere (rising over the first row of
        // elements, see `band_contact`).
        let band_weight: Vec<f64> = boundary_node
            .iter()
            .map(|&b| if b { 0.0 } else { 1.0 })
            .collect();
        Ok(ContactSearch {
            topo,
            params,
            boundary_node,
            band_weight,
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
            collider: Collider::default(),
            results: Vec::new(),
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

    pub fn params(&self) -> &ContactParams {
        &self.params
    }

    pub fn n_nodes(&self) -> usize {
        self.topo.n_nodes
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.topo.triangles
    }

    /// The collision response's memory of the previous report (for a checkpoint).
    pub fn collider(&self) -> &Collider {
        &self.collider
    }

    /// Restores the collision response's memory from a checkpoint: the next
    /// [`ContactSearch::respond`] continues as the interrupted run did.
    pub fn restore_collider(&mut self, collider: Collider) {
        self.collider = collider;
    }

    /// Box the fluid must report next step: the mesh box grown by `margin` (choose at least
    /// 2 × the largest particle travel per step + the kernel support + `max_depth`).
    pub fn report_box(nodes: &[[f64; 3]], margin: f64) -> Aabb {
        Aabb::of_points(nodes).grown(margin)
    }

    /// Checks the inputs of a call: node count, ids, finite coordinates.
    fn check_input(
        &self,
        nodes: &[[f64; 3]],
        particles: &[[f64; 3]],
        ids: &[u32],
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
        Ok(())
    }

    /// The collision response at the end of a step (see [`super::collide`]): the reported
    /// particles (`positions[i]`, `velocities[i]` of id `ids[i]`, modified in place) whose path
    /// since their previous report entered the film's back, the film moving from its previous
    /// nodes to `nodes` (velocities `node_velocities`, inverse masses `node_inv_mass`, 0 for a
    /// fixed node), are returned to the gas side with an elastic impulse. `particle_inv_mass`
    /// is 1/m by id. Without `respond` (the paper's contact) they are only counted. Call once
    /// per report, before [`ContactSearch::compute`] on the same nodes.
    #[allow(clippy::too_many_arguments)]
    pub fn respond(
        &mut self,
        nodes: &[[f64; 3]],
        node_velocities: &[[f64; 3]],
        node_inv_mass: &[f64],
        positions: &mut [[f64; 3]],
        velocities: &mut [[f64; 3]],
        ids: &[u32],
        particle_inv_mass: &[f64],
        respond: bool,
        out: &mut Collisions,
    ) -> Result<(), ContactError> {
        self.check_input(nodes, positions, ids)?;
        if node_velocities.len() != nodes.len() || node_inv_mass.len() != nodes.len() {
            return Err(ContactError::NodeCount {
                expected: nodes.len(),
                got: node_velocities.len().min(node_inv_mass.len()),
            });
        }
        if velocities.len() != positions.len() {
            return Err(ContactError::IdCount {
                particles: positions.len(),
                ids: velocities.len(),
            });
        }
        self.prepare(nodes);
        let n_edges = 3 * self.topo.triangles.len();
        let mut sum_edge = 0.0;
        for tri in &self.topo.triangles {
            let x = tri.map(|i| nodes[i as usize]);
            for k in 0..3 {
                sum_edge += norm2(sub(x[(k + 1) % 3], x[k])).sqrt();
            }
        }
        let film = Film {
            topo: &self.topo,
            nodes,
            velocities: node_velocities,
            inv_mass: node_inv_mass,
            grid: &self.tri_grid,
            boxes: &self.tri_box,
            separation: SEPARATION * sum_edge / n_edges.max(1) as f64,
            restitution: self.params.restitution,
        };
        let mut parts = Particles {
            positions,
            velocities,
            ids,
            inv_mass: particle_inv_mass,
        };
        self.collider.step(&film, &mut parts, respond, out);
        Ok(())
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
        self.check_input(nodes, particles, ids)?;
        self.prepare(nodes);
        out.particle_ids.clear();
        out.particle_forces.clear();
        out.particle_energies.clear();
        out.node_forces.clear();
        out.node_forces.resize(nodes.len(), [0.0; 3]);
        let mut stats = ContactStats::default();
        // Resolution is a pure function of (mesh, particle): parallel over particles into a
        // reused buffer, then the reactions serially in input order, so the bits do not depend
        // on the thread count.
        let mut results = std::mem::take(&mut self.results);
        results.clear();
        results.resize(particles.len(), None);
        {
            let this = &*self;
            let reach = this.search_reach();
            let job = |(r, (s, id)): (&mut Option<Contact>, (&[f64; 3], &u32))| {
                *r = this.resolve(nodes, *s, reach, this.penalty_of(*id));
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
            if let Some(c) = results[i] {
                stats.contacts += 1;
                stats.fallback_contacts += c.fallback as usize;
                stats.max_penetration = stats.max_penetration.max(-c.gap);
                stats.penalty_energy += c.energy;
                out.particle_ids.push(ids[i]);
                out.particle_forces.push(c.force);
                out.particle_energies.push(c.energy);
                self.apply_reaction(nodes, s, &c, &mut out.node_forces);
            }
        }
        self.results = results;
        out.stats = stats;
        Ok(())
    }

    /// Distance from the film within which a particle can be in contact: the band δ =
    /// `offset` of the band contact; for the paper's signed contact the offset plus the deepest
    /// penetration it must resolve, `max_depth`.
    pub fn search_reach(&self) -> f64 {
        match self.params.model {
            ContactModel::Band => self.params.offset,
            ContactModel::Paper => self.params.offset + self.params.max_depth,
        }
    }

    /// Normals and boxes for the current node positions; the element grid is rebinned only
    /// once a node has moved farther than its skin since the last binning.
    fn prepare(&mut self, nodes: &[[f64; 3]]) {
        if self.prev_nodes.as_slice() == nodes && self.grid_builds > 0 {
            return; // prepared for these nodes already (respond, then compute)
        }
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
        let max_reach = self.search_reach();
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

    /// Calls `f(t, d², closest)` for every element t within `reach` of `s` (each once, in the
    /// order the grid yields them; degenerate elements left out).
    fn for_each_within(
        &self,
        nodes: &[[f64; 3]],
        s: [f64; 3],
        reach: f64,
        mut f: impl FnMut(u32, f64, Closest),
    ) {
        let g = &self.tri_grid;
        let c = g.coords(s);
        if !g.inside(c) {
            return; // the grid covers the mesh box grown by the largest reach
        }
        let lo = g.clamp(g.coords(sub(s, [reach; 3])));
        let hi = g.clamp(g.coords(add(s, [reach; 3])));
        let d2 = reach * reach;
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
                        let zn = self.normals[e as usize];
                        let xe = self.topo.triangles[e as usize].map(|i| nodes[i as usize]);
                        let dp = dot(sub(s, xe[0]), zn);
                        if dp * dp > d2 || zn == [0.0; 3] {
                            continue;
                        }
                        let ce = closest_point_on_triangle(s, xe[0], xe[1], xe[2]);
                        let de = norm2(sub(s, ce.point));
                        if de <= d2 {
                            f(e, de, ce);
                        }
                    }
                }
            }
        }
    }

    /// Steps 1–3: the closest point of the membrane to `s` if nearer than `reach`: distance²,
    /// element and closest point.
    fn closest_element(
        &self,
        nodes: &[[f64; 3]],
        s: [f64; 3],
        reach: f64,
    ) -> Option<(f64, u32, Closest)> {
        let mut best: Option<(f64, u32, Closest)> = None;
        self.for_each_within(nodes, s, reach, |e, de, ce| {
            // Ties go to the smaller element index: the result does not depend on the order
            // the grid yields the candidates in.
            if best.is_none_or(|b| de < b.0 || (de == b.0 && e < b.1)) {
                best = Some((de, e, ce));
            }
        });
        best
    }

    /// Steps 1–4 for one particle with penalty `eps`: the contact, if S is penetrating.
    fn resolve(&self, nodes: &[[f64; 3]], s: [f64; 3], reach: f64, eps: f64) -> Option<Contact> {
        if self.params.model == ContactModel::Band {
            return self.band_contact(nodes, s, eps);
        }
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
                    return None; // free boundary edge (band weight 0 at both ends)
                }
                (
                    add(self.normals[t as usize], self.normals[other as usize]),
                    true,
                )
            }
            Feature::Vertex(k) => {
                let v = tri[k as usize] as usize;
                if self.boundary_node[v] {
                    return None; // free boundary vertex (band weight 0)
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

    /// The band contact of particle `s` with penalty `eps`, if it is within the band δ of the
    /// film.
    ///
    /// The collision response keeps every particle on the gas side, so no normal decides the
    /// side (a crease folded flat has none to trust): the potential is a function of the
    /// unsigned distances d_t from S to the triangles t near it (closest points C_t),
    ///
    /// ```text
    /// U = ½ ε δ² W φ(d_s/δ),   φ(s) = (1 − s)² (1 + 2s) for s < 1, 0 beyond,
    /// d_s = −λ ln Σ_t ω_t  (the soft minimum, λ = SOFT_MIN δ),  ω_t = (e^(−d_t/λ) − e^(−R/λ))₊,
    /// W = Σ_t ω_t w(C_t) / Σ ω_t,     R = δ + SOFT_MIN_CUT λ the reach.
    /// ```
    ///
    /// φ falls from 1 at the film to 0 at δ with zero slope at both ends: a particle entering
    /// the band feels no jump in stiffness, and one that reaches the film (the collision
    /// response mirrors it) no jump in force — mirrored, the two sides join smoothly. The soft
    /// minimum joins the triangles of a concave crease (the cap's rim seen from inside, a fold)
    /// smoothly too, where the plain nearest distance has a kink along the bisector (a particle
    /// resting there is kicked across it every step and gains energy); on a flat stretch it
    /// lies below the nearest distance by at most λ ln k beside a vertex of k triangles. w is the
    /// band weight interpolated from the nodes (0 on a free boundary, the ring glued to the
    /// tank, rising to 1 one row of elements away): U is continuous where a particle passing the
    /// open end starts to project onto the film. The largest stiffness |U''| is 3ε (at the film
    /// and at δ), so ε = μ (Ω/Δt)²/3 keeps ω Δt = Ω (`numerics::penalty`).
    ///
    /// The force is the exact gradient, F = −Σ_t (∂U/∂d_t) u_t − ½ ε δ² φ Σ_t (ω_t/Σω) ∇w_t with
    /// u_t = (S − C_t)/d_t, q_t = e^(−d_t/λ)/Σω and ∂U/∂d_t = ½ ε δ² q_t [W φ′/δ + φ (W −
    /// w_t)/λ] (ω_t vanishes at the reach R, so U is continuous there); triangle t takes the
    /// reaction of its part at C_t (barycentric weights): momentum is exact, and the
    /// reactions are the exact gradient for the nodes away from the ring.
    fn band_contact(&self, nodes: &[[f64; 3]], s: [f64; 3], eps: f64) -> Option<Contact> {
        let delta = self.params.offset;
        if !(delta > 0.0) {
            return None;
        }
        let lam = SOFT_MIN * delta;
        let reach = delta + SOFT_MIN_CUT * lam;
        // The nearest triangles within reach (by distance, ties by index), at most MAX_SHARES.
        let mut near: [(f64, u32, Closest); MAX_SHARES] = [(
            f64::INFINITY,
            0,
            Closest {
                point: [0.0; 3],
                bary: [0.0; 3],
                feature: Feature::Face,
            },
        ); MAX_SHARES];
        let mut count = 0usize;
        self.for_each_within(nodes, s, reach, |t, d2, cl| {
            let key = (d2, t);
            let pos = near[..count]
                .iter()
                .position(|e| key < (e.0, e.1))
                .unwrap_or(count);
            if pos < MAX_SHARES {
                let end = count.min(MAX_SHARES - 1);
                near.copy_within(pos..end, pos + 1);
                near[pos] = (d2, t, cl);
                count = (count + 1).min(MAX_SHARES);
            }
        });
        if count == 0 {
            return None;
        }
        // Weights exp(−d_t/λ) − exp(−R/λ), clipped at 0: they vanish at the reach R, so a
        // triangle entering it changes nothing (scaled by exp(d_min/λ) against underflow).
        let d_min = near[0].0.sqrt();
        let cut = (-(reach - d_min) / lam).exp();
        let mut raw = [0.0; MAX_SHARES];
        let mut z = 0.0;
        for k in 0..count {
            raw[k] = (-(near[k].0.sqrt() - d_min) / lam).exp();
            z += (raw[k] - cut).max(0.0);
        }
        if !(z > 0.0) {
            return None;
        }
        let d_s = d_min - lam * z.ln();
        if d_s >= delta {
            return None;
        }
        let mut w_sum = 0.0;
        let mut wt = [0.0; MAX_SHARES];
        for k in 0..count {
            let tri = self.topo.triangles[near[k].1 as usize];
            wt[k] = (0..3)
                .map(|j| near[k].2.bary[j] * self.band_weight[tri[j] as usize])
                .sum();
            w_sum += (raw[k] - cut).max(0.0) / z * wt[k];
        }
        if w_sum <= 0.0 {
            return None;
        }
        let sn = d_s / delta;
        let phi = (1.0 - sn) * (1.0 - sn) * (1.0 + 2.0 * sn);
        let dphi = -6.0 * sn * (1.0 - sn);
        let amp = 0.5 * eps * delta * delta;
        let mut shares = [Share::default(); MAX_SHARES];
        let mut force = [0.0; 3];
        for k in 0..count {
            let (d2, t, cl) = near[k];
            let d = d2.sqrt();
            let u = if d > 0.0 {
                scale(sub(s, cl.point), 1.0 / d)
            } else {
                self.normals[t as usize]
            };
            let q = raw[k] / z;
            let du = amp * q * (w_sum * dphi / delta + phi * (w_sum - wt[k]) / lam);
            let mut f = scale(u, -du);
            if wt[k] < 1.0 {
                let share = (raw[k] - cut).max(0.0) / z;
                f = axpy(
                    f,
                    -amp * phi * share,
                    self.band_weight_gradient(nodes, t, &cl),
                );
            }
            force = add(force, f);
            shares[k] = Share {
                tri: t,
                bary: cl.bary,
                force: scale(f, -1.0),
            };
        }
        let n = count;
        Some(Contact {
            force,
            gap: d_s - delta,
            energy: amp * w_sum * phi,
            fallback: !matches!(near[0].2.feature, Feature::Face),
            reaction: Reaction::Shares { n: n as u8, shares },
        })
    }

    /// ∇w at the closest point `cl` of triangle `t` (band weights interpolated from the
    /// nodes): constant on the face, along an edge, 0 at a vertex.
    fn band_weight_gradient(&self, nodes: &[[f64; 3]], t: u32, cl: &Closest) -> [f64; 3] {
        let tri = self.topo.triangles[t as usize];
        let wk = tri.map(|i| self.band_weight[i as usize]);
        let x = tri.map(|i| nodes[i as usize]);
        match cl.feature {
            Feature::Face => {
                let n = self.raw_normals[t as usize];
                let inv = 1.0 / dot(n, n);
                (0..3).fold([0.0; 3], |g, k| {
                    let (b, c) = (x[(k + 1) % 3], x[(k + 2) % 3]);
                    axpy(g, wk[k] * inv, super::vec3::cross(n, sub(c, b)))
                })
            }
            Feature::Edge(k) => {
                let (a, b) = (k as usize, (k as usize + 1) % 3);
                let e = sub(x[b], x[a]);
                scale(e, (wk[b] - wk[a]) / dot(e, e))
            }
            Feature::Vertex(_) => [0.0; 3],
        }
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
            Reaction::Shares { n, shares } => {
                for sh in &shares[..n as usize] {
                    let tri = self.topo.triangles[sh.tri as usize];
                    for k in 0..3 {
                        let f = &mut node_forces[tri[k] as usize];
                        *f = axpy(*f, sh.bary[k], sh.force);
                    }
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
        model: ContactModel::Paper,
        penalty: 7000.0,
        offset: 0.0,
        max_depth,
        fallback: FallbackRule::ClosestFeature,
        restitution: 1.0,
    };
    let search =
        ContactSearch::new(&patch.triangles, patch.positions.len(), params).expect("valid patch");
    (patch, search)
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
            model: ContactModel::Paper,
            penalty: 7000.0,
            offset: 0.0,
            max_depth: 1e-3,
            fallback: FallbackRule::ClosestFeature,
            restitution: 1.0,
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

#[cfg(test)]
mod band_tests {
    use super::*;
    use crate::contact::rng::SplitMix64;
    use crate::contact::testmesh::tube;

    /// The band force is the exact gradient of its energy, also where the band tapers to the
    /// free rim of an open tube: central differences of the energy agree with the force.
    #[test]
    fn the_band_force_is_the_gradient_of_its_energy_near_the_rim() {
        let m = tube(10e-3, 30e-3, 20, 12, false);
        let params = ContactParams {
            model: ContactModel::Band,
            penalty: 7000.0,
            offset: 2e-3,
            max_depth: 0.0,
            fallback: FallbackRule::ClosestFeature,
            restitution: 1.0,
        };
        let mut s = ContactSearch::new(&m.triangles, m.positions.len(), params).unwrap();
        let mut out = ContactForces::default();
        let mut energy = |s: &mut ContactSearch, p: [f64; 3]| {
            s.compute(&m.positions, &[p], &[0], &mut out).unwrap();
            (
                out.stats.penalty_energy,
                out.particle_forces.first().copied().unwrap_or([0.0; 3]),
            )
        };
        let mut rng = SplitMix64::new(5);
        let mut checked = 0;
        for _ in 0..400 {
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let r = rng.range(8.2e-3, 9.9e-3);
            let p = [r * phi.cos(), r * phi.sin(), rng.range(0.1e-3, 6e-3)];
            let (e, f) = energy(&mut s, p);
            if e == 0.0 {
                continue;
            }
            let h = 1e-8;
            for k in 0..3 {
                let (mut a, mut b) = (p, p);
                a[k] += h;
                b[k] -= h;
                let fd = -(energy(&mut s, a).0 - energy(&mut s, b).0) / (2.0 * h);
                assert!(
                    (fd - f[k]).abs() < 1e-5 * (1.0 + f[k].abs()),
                    "{p:?} k {k}: force {} vs −dU/dx {fd}",
                    f[k]
                );
            }
            checked += 1;
        }
        assert!(checked > 100, "{checked}");
    }
}
