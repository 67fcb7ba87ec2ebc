//! Film self-contact: a repulsive penalty between every node and the triangles that come within
//! a contact gap of it, so that a folding film cannot pass through itself.
//!
//! Potential: for each candidate pair (node i, triangle t) with i not a node of t, with d the
//! distance from x_i to its closest point C on t,
//!
//! ```text
//! π = k (g − d)³ / (3 g)  for d < g,     0 otherwise,
//! ```
//!
//! g the gap (a numerical thickness of the film, much larger than the real one). Its exact
//! gradient is the force F = k (g − d)²/g along n = (x_i − C)/d on the node, and −λ_a F n on
//! the triangle's nodes (λ the barycentric coordinates of C): the forces sum to zero and, all acting
//! along the line through x_i and C, form no couple, so linear and angular momentum are
//! conserved. The force rises from zero with zero slope (stiffness dF/dd = 2k (g − d)/g, up to
//! 2k at d = 0): a pair entering contact is a smooth event, and the explicit scheme conserves
//! strain + kinetic + contact energy to its usual O(h²) (the quadratic potential ½ k (g − d)²,
//! whose stiffness jumps from 0 to k at d = g, was measured to gain 1.3 % of the kinetic energy
//! in one bounce of two sheets at the same ω h). A node near an edge or a vertex meets
//! every triangle there (stiffer by up to their number): the price of a potential that is a sum
//! of smooth pair terms. Edge–edge contact is not modelled: on a mesh whose edges are a few gaps
//! long, a layer cannot pass another without one of its nodes meeting the other's faces.
//!
//! Stiffness, per pair: k = m (ω h₀)² / (2 h₀²) with ω h₀ = 1/2, h₀ the film's sub-step at
//! setup and m the smallest mass of the pair's four nodes, so that the pair at its stiffest (2k)
//! oscillates at ω h₀ = 1/2 on its lightest node; the sub-step never exceeds h₀ after (six pairs
//! at a vertex: ω h ≤ 1.22, inside the scheme's limit 2). The pair's node is stopped within the
//! gap if ½ m v² < k g²/3, i.e. when it meets the layer slower than v = (ω h₀) g / (√3 h₀),
//! the same for every pair (heavier pairs are stiffer in proportion).
//!
//! A node meets its neighbours' triangles too (only its own are left out), so the gap also
//! holds open a film that would crumple within one element: the tension-field (wrinkle/slack)
//! model carries no compression and has no bending stiffness, so nothing else stops a triangle
//! folding flat onto its neighbour or through it (inverted), and in such a crumple the fluid
//! contact's sign test cannot tell the gas side. The price: a slack region cannot shrink in
//! plane below about the gap (a node stays a gap away from the far edges of its neighbours'
//! triangles). Measured on the paper's tube (3 mm edges, gap 1.5 mm, particles held when they
//! cross): leaving the neighbours' triangles out (the one-ring) let those crumples through and
//! lost a particle in 11 of 15 runs of 3000 steps at 3, 5 and 7.5 µm; meeting them, 15 of 15
//! ran.
//!
//! Search: pairs within g + s (s = g, the skin) are listed from a uniform grid of the triangles'
//! boxes, and listed again only once some node has moved s/2 since (so no pair can come within
//! g unseen). Pairs are in node order and then in triangle order: the sums have a fixed order,
//! and the results do not depend on how often the list was rebuilt.

use crate::vec3::{add, dot, scale, sub, V3};
use protocol::geometry::closest_point_on_triangle;

/// ω h of one contact pair at the largest sub-step (see the module doc). Measured on two sheets
/// bouncing (`two_sheets_thrown_together…`): energy change per bounce −4.7e-5 at 1/4, −1.4e-4
/// at 1/2 (chosen: it stops layers twice as fast; with one k for all pairs, from the lightest
/// node, −1.1e-6 at 1/4, but a heavy node then meets a layer as softly as the lightest).
const OMEGA_H: f64 = 0.5;

/// Film self-contact (see the module doc).
#[derive(Debug, Clone)]
pub struct SelfContact {
    gap: f64,
    /// k / m of a pair [1/s²] (see the module doc).
    k_per_mass: f64,
    mass: Vec<f64>,
    /// Largest sub-step the contact allows [s].
    max_step: f64,
    skin: f64,
    /// Triangles node i never meets (its own): `excluded[excluded_start[i]..excluded_start[i +
    /// 1]]`, sorted.
    excluded_start: Vec<u32>,
    excluded: Vec<u32>,
    /// Candidate pairs (node, triangle) within g + s at the last listing.
    pairs: Vec<(u32, u32)>,
    /// Node positions at the last listing.
    listed_at: Vec<V3>,
    listed: bool,
    listings: u64,
    // Grid scratch (reused).
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_fill: Vec<u32>,
    boxes: Vec<[V3; 2]>,
    tri_cells: Vec<[[u32; 3]; 2]>,
    // Results of the last evaluation.
    energy: f64,
    active: usize,
    closest: f64,
}

/// What the last evaluation found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfContactStats {
    /// Contact potential Σ k (g − d)³/(3g) [J].
    pub energy: f64,
    /// Pairs closer than the gap.
    pub active: usize,
    /// Smallest node–triangle distance among them [m] (∞ when none).
    pub closest: f64,
    /// Times the candidate pairs were listed.
    pub listings: u64,
}

impl SelfContact {
    /// Self-contact with gap `gap` [m] for a film whose sub-step at setup is `substep` [s] and
    /// whose node masses are `mass` [kg]; checks that no node is within the gap of a
    /// triangle it meets in the reference configuration `x0` (else the film would start in
    /// contact: the error names the largest gap allowed).
    pub fn new(
        gap: f64,
        substep: f64,
        mass: &[f64],
        x0: &[V3],
        triangles: &[[u32; 3]],
    ) -> Result<SelfContact, String> {
        if !(gap > 0.0 && gap.is_finite()) {
            return Err(format!("self-contact gap = {gap} m out of range (0, ∞)"));
        }
        let n = x0.len();
        if !(substep > 0.0 && substep.is_finite())
            || mass.len() != n
            || mass.iter().any(|m| !(*m > 0.0 && m.is_finite()))
        {
            return Err(format!(
                "self-contact needs a positive sub-step and one positive mass per node (got \
                 {substep} s, {} masses for {n} nodes)",
                mass.len()
            ));
        }
        let mut sc = SelfContact::unchecked(gap, substep, mass, triangles);
        let mut f = vec![[0.0; 3]; n];
        sc.add_forces(x0, triangles, &mut f);
        if sc.active > 0 {
            return Err(format!(
                "self-contact gap = {gap} m: at rest a node is already {:.4e} m from a triangle \
                 that is not its own; allowed gap (0, {:.4e}) m for this mesh",
                sc.closest, sc.closest
            ));
        }
        Ok(sc)
    }

    /// The contact without the at-rest check (inputs checked by the caller).
    fn unchecked(gap: f64, substep: f64, mass: &[f64], triangles: &[[u32; 3]]) -> SelfContact {
        let n = mass.len();
        // The triangles holding each node (in ascending order, as they are visited).
        let mut holding: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                holding[v as usize].push(t as u32);
            }
        }
        let mut excluded_start = Vec::with_capacity(n + 1);
        excluded_start.push(0u32);
        for h in &holding {
            excluded_start.push(excluded_start.last().expect("pushed") + h.len() as u32);
        }
        let excluded = holding.concat();
        let k_per_mass = 0.5 * (OMEGA_H / substep).powi(2);
        SelfContact {
            gap,
            k_per_mass,
            mass: mass.to_vec(),
            max_step: substep,
            skin: gap,
            excluded_start,
            excluded,
            pairs: Vec::new(),
            listed_at: Vec::new(),
            listed: false,
            listings: 0,
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            cell_fill: Vec::new(),
            boxes: Vec::new(),
            tri_cells: Vec::new(),
            energy: 0.0,
            active: 0,
            closest: f64::INFINITY,
        }
    }

    pub fn gap(&self) -> f64 {
        self.gap
    }

    /// The film's clearance at rest: the smallest distance from a node of `x0` to a triangle
    /// that is not its own (∞ for a single triangle). A self-contact gap must stay below it
    /// ([`SelfContact::new`] refuses one that does not), so a gap derived from the mesh is a
    /// fraction of it.
    pub fn clearance(x0: &[V3], triangles: &[[u32; 3]]) -> f64 {
        let mut longest: f64 = 0.0;
        for t in triangles {
            for k in 0..3 {
                let d = sub(x0[t[(k + 1) % 3] as usize], x0[t[k] as usize]);
                longest = longest.max(dot(d, d).sqrt());
            }
        }
        // Every node lies within one edge of a triangle of its neighbours: a probe gap of two
        // longest edges finds the closest one.
        let probe = 2.0 * longest;
        if !(probe > 0.0 && probe.is_finite()) {
            return f64::INFINITY;
        }
        let mass = vec![1.0; x0.len()];
        let mut sc = SelfContact::unchecked(probe, 1.0, &mass, triangles);
        let mut f = vec![[0.0; 3]; x0.len()];
        sc.add_forces(x0, triangles, &mut f);
        sc.closest
    }

    /// k / m of a pair [1/s²]: its k is this times the smallest mass of its four nodes (the
    /// stiffness at d = 0 is 2k).
    pub fn stiffness_per_mass(&self) -> f64 {
        self.k_per_mass
    }

    /// Fastest approach the gap stops [m/s]: √(2 k g²/(3 m)), the same for every pair.
    pub fn stop_speed(&self) -> f64 {
        (2.0 * self.k_per_mass / 3.0).sqrt() * self.gap
    }

    /// Largest sub-step the contact allows [s] (the film's sub-step at setup).
    pub fn max_step(&self) -> f64 {
        self.max_step
    }

    /// Results of the last [`SelfContact::add_forces`].
    pub fn stats(&self) -> SelfContactStats {
        SelfContactStats {
            energy: self.energy,
            active: self.active,
            closest: self.closest,
            listings: self.listings,
        }
    }

    /// Adds the contact forces at positions `x` to `f` and keeps the potential, the number of
    /// pairs in contact and the closest distance.
    pub fn add_forces(&mut self, x: &[V3], triangles: &[[u32; 3]], f: &mut [V3]) {
        // Each triangle's box: a node farther than the gap from it is farther from the
        // triangle (most candidates end here, before the closest-point test).
        self.fill_boxes(x, triangles);
        if self.needs_listing(x) {
            self.list_pairs(x, triangles);
        }
        let (g, kpm) = (self.gap, self.k_per_mass);
        let (mut energy, mut active, mut closest) = (0.0, 0usize, f64::INFINITY);
        for &(i, t) in &self.pairs {
            let i = i as usize;
            let p = x[i];
            if box_distance2(p, &self.boxes[t as usize]) >= g * g {
                continue;
            }
            let [a, b, c] = triangles[t as usize].map(|v| v as usize);
            let cl = closest_point_on_triangle(p, x[a], x[b], x[c]);
            let r = sub(x[i], cl.point);
            let d2 = dot(r, r);
            if d2 >= g * g || d2 == 0.0 {
                continue;
            }
            let d = d2.sqrt();
            let pen = g - d;
            let m = self.mass[i]
                .min(self.mass[a])
                .min(self.mass[b])
                .min(self.mass[c]);
            let k = kpm * m;
            // F = k (g − d)²/g along n = r / d.
            let fv = scale(r, k * pen * pen / (g * d));
            f[i] = add(f[i], fv);
            f[a] = sub(f[a], scale(fv, cl.bary[0]));
            f[b] = sub(f[b], scale(fv, cl.bary[1]));
            f[c] = sub(f[c], scale(fv, cl.bary[2]));
            energy += k * pen * pen * pen / (3.0 * g);
            active += 1;
            closest = closest.min(d);
        }
        self.energy = energy;
        self.active = active;
        self.closest = closest;
    }

    /// The triangles' bounding boxes at `x`, into `self.boxes`.
    fn fill_boxes(&mut self, x: &[V3], triangles: &[[u32; 3]]) {
        self.boxes.clear();
        self.boxes.extend(triangles.iter().map(|t| {
            let [p, q, r] = t.map(|v| x[v as usize]);
            [
                [0, 1, 2].map(|k| p[k].min(q[k]).min(r[k])),
                [0, 1, 2].map(|k| p[k].max(q[k]).max(r[k])),
            ]
        }));
    }

    /// Forgets the candidate pairs: the next evaluation lists them afresh (for tests; the
    /// forces do not change).
    pub fn forget_pairs(&mut self) {
        self.listed = false;
    }

    fn needs_listing(&self, x: &[V3]) -> bool {
        if !self.listed || self.listed_at.len() != x.len() {
            return true;
        }
        let lim = 0.25 * self.skin * self.skin;
        x.iter().zip(&self.listed_at).any(|(p, q)| {
            let d = sub(*p, *q);
            dot(d, d) > lim
        })
    }

    /// Lists the pairs (node, triangle) within g + s, from a uniform grid of the triangle boxes
    /// (`self.boxes`, filled at `x`).
    fn list_pairs(&mut self, x: &[V3], triangles: &[[u32; 3]]) {
        let reach = self.gap + self.skin;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in x {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // Cells twice the reach wide (measured: a third faster to list than one reach), and
        // not many more than there are items.
        let budget = 4.0 * (x.len() + triangles.len()).max(1) as f64;
        let ext = [0, 1, 2].map(|k| hi[k] - lo[k] + 2.0 * reach);
        let mut cell = 2.0 * reach;
        while ext
            .iter()
            .map(|e| (e / cell).ceil().max(1.0))
            .product::<f64>()
            > budget
        {
            cell *= 1.5;
        }
        let dims = ext.map(|e| ((e / cell).ceil().max(1.0)) as u32);
        let origin = lo.map(|v| v - reach);
        let cell_of = |v: f64, k: usize| -> u32 {
            (((v - origin[k]) / cell).floor().max(0.0) as u32).min(dims[k] - 1)
        };
        let index = |c: [u32; 3]| (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as usize;
        let n_cells = (dims[0] * dims[1] * dims[2]) as usize;
        // Count, prefix-sum, fill: each triangle in every cell its box grown by the reach meets.
        self.tri_cells.clear();
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &[blo, bhi] in &self.boxes {
            let c0 = [0, 1, 2].map(|k| cell_of(blo[k] - reach, k));
            let c1 = [0, 1, 2].map(|k| cell_of(bhi[k] + reach, k));
            self.tri_cells.push([c0, c1]);
            for cz in c0[2]..=c1[2] {
                for cy in c0[1]..=c1[1] {
                    for cx in c0[0]..=c1[0] {
                        self.cell_start[index([cx, cy, cz]) + 1] += 1;
                    }
                }
            }
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(self.cell_start[n_cells] as usize, 0);
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start);
        for (t, [c0, c1]) in self.tri_cells.iter().enumerate() {
            for cz in c0[2]..=c1[2] {
                for cy in c0[1]..=c1[1] {
                    for cx in c0[0]..=c1[0] {
                        let s = &mut self.cell_fill[index([cx, cy, cz])];
                        self.cell_items[*s as usize] = t as u32;
                        *s += 1;
                    }
                }
            }
        }
        // Each node against the triangles of its cell whose box is nearer than the reach (a
        // superset of the triangles nearer than it), not its own.
        self.pairs.clear();
        let r2 = reach * reach;
        for (i, p) in x.iter().enumerate() {
            let c = index([0, 1, 2].map(|k| cell_of(p[k], k)));
            let mine = &self.excluded
                [self.excluded_start[i] as usize..self.excluded_start[i + 1] as usize];
            for &t in &self.cell_items[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
            {
                if box_distance2(*p, &self.boxes[t as usize]) < r2
                    && mine.binary_search(&t).is_err()
                {
                    self.pairs.push((i as u32, t));
                }
            }
        }
        self.listed_at.clear();
        self.listed_at.extend_from_slice(x);
        self.listed = true;
        self.listings += 1;
    }
}

/// Squared distance from `p` to the box `[lo, hi]` (0 inside).
#[inline]
fn box_distance2(p: V3, b: &[V3; 2]) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let e = (b[0][k] - p[k]).max(p[k] - b[1][k]).max(0.0);
        d2 += e * e;
    }
    d2
}
