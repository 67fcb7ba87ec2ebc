//! Robust inside test of the closed gas domain: tank (axis-aligned box) ∪ tube (the membrane
//! mesh, its open end closed by a fan over the centroid of the fixed ring).
//!
//! For the tube the generalised winding number is used (Jacobson, Kavan & Sorkine-Hornung,
//! "Robust inside-outside segmentation using generalized winding numbers", 2013):
//! w(p) = (1/4π) Σ_t Ω_t(p), with the solid angle of triangle (a, b, c) seen from p by
//! van Oosterom & Strackee (1983),
//!     tan(Ω/2) = a·(b × c) / (|a||b||c| + (a·b)|c| + (b·c)|a| + (c·a)|b|),  a = x_a − p, …
//! w is 1 inside and 0 outside a closed surface and degrades gracefully for small holes or
//! self-intersections; a point counts inside if w > 0.5 (sign chosen for normals into the gas).

use super::topology::{Topology, NONE};
use super::vec3::{cross, dot, norm, scale, sub};
use super::ContactError;
use protocol::geometry::Aabb;
use rayon::prelude::*;

#[derive(Debug, Clone)]
pub struct GasDomain {
    tank: Aabb,
    /// mesh triangles followed by the cap fan; index `n_nodes` is the ring centroid
    triangles: Vec<[u32; 3]>,
    cap_ring: Vec<u32>,
    n_nodes: usize,
}

impl GasDomain {
    /// `cap_ring`: the nodes of the open end in order around it (empty if the mesh is closed).
    /// Each consecutive pair (cyclically) must be a boundary edge of the mesh.
    pub fn new(tank: Aabb, triangles: &[[u32; 3]], cap_ring: &[u32]) -> Result<Self, ContactError> {
        let n_nodes = triangles
            .iter()
            .flat_map(|t| t.iter())
            .chain(cap_ring.iter())
            .map(|&i| i as usize + 1)
            .max()
            .unwrap_or(0);
        let topo = Topology::new(triangles, n_nodes)?;
        let mut boundary: Vec<(u32, u32)> = Vec::new();
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                if topo.across[t][k] == NONE {
                    boundary.push((tri[k], tri[(k + 1) % 3]));
                }
            }
        }
        boundary.sort_unstable();
        let mut all = triangles.to_vec();
        let c = n_nodes as u32;
        if !cap_ring.is_empty() {
            if cap_ring.len() < 3 {
                return Err(ContactError::CapRing(format!(
                    "needs at least 3 nodes, got {}",
                    cap_ring.len()
                )));
            }
            for i in 0..cap_ring.len() {
                let (a, b) = (cap_ring[i], cap_ring[(i + 1) % cap_ring.len()]);
                if boundary.binary_search(&(a, b)).is_ok() {
                    all.push([c, b, a]);
                } else if boundary.binary_search(&(b, a)).is_ok() {
                    all.push([c, a, b]);
                } else {
                    return Err(ContactError::CapRing(format!(
                        "nodes {a} and {b} (positions {i} and {} in the ring) are not joined by a \
                         boundary edge of the mesh; give the open end's nodes in order around it",
                        (i + 1) % cap_ring.len()
                    )));
                }
            }
        }
        Ok(GasDomain {
            tank,
            triangles: all,
            cap_ring: cap_ring.to_vec(),
            n_nodes,
        })
    }

    fn check(&self, nodes: &[[f64; 3]]) -> Result<(), ContactError> {
        if nodes.len() < self.n_nodes {
            return Err(ContactError::NodeCount {
                expected: self.n_nodes,
                got: nodes.len(),
            });
        }
        Ok(())
    }

    fn centroid(&self, nodes: &[[f64; 3]]) -> [f64; 3] {
        let mut c = [0.0; 3];
        for &i in &self.cap_ring {
            c = super::vec3::add(c, nodes[i as usize]);
        }
        if self.cap_ring.is_empty() {
            c
        } else {
            scale(c, 1.0 / self.cap_ring.len() as f64)
        }
    }

    fn winding_with(&self, nodes: &[[f64; 3]], centroid: [f64; 3], p: [f64; 3]) -> f64 {
        let pos = |i: u32| {
            if i as usize == self.n_nodes {
                centroid
            } else {
                nodes[i as usize]
            }
        };
        let mut sum = 0.0;
        for t in &self.triangles {
            let a = sub(pos(t[0]), p);
            let b = sub(pos(t[1]), p);
            let c = sub(pos(t[2]), p);
            let (la, lb, lc) = (norm(a), norm(b), norm(c));
            let det = dot(a, cross(b, c));
            let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
            sum += 2.0 * det.atan2(den);
        }
        -sum / (4.0 * std::f64::consts::PI)
    }

    /// Generalised winding number of the capped tube at `p` (1 inside, 0 outside).
    pub fn winding_number(&self, nodes: &[[f64; 3]], p: [f64; 3]) -> Result<f64, ContactError> {
        self.check(nodes)?;
        Ok(self.winding_with(nodes, self.centroid(nodes), p))
    }

    /// Inside the tank box or inside the capped tube (w > 0.5).
    pub fn contains(&self, nodes: &[[f64; 3]], p: [f64; 3]) -> Result<bool, ContactError> {
        self.check(nodes)?;
        Ok(self.tank.contains(p) || self.winding_with(nodes, self.centroid(nodes), p) > 0.5)
    }

    /// Number of particles outside the gas domain (parallel over particles; the count does not
    /// depend on the thread schedule).
    pub fn count_outside(
        &self,
        nodes: &[[f64; 3]],
        particles: &[[f64; 3]],
    ) -> Result<usize, ContactError> {
        self.check(nodes)?;
        let centroid = self.centroid(nodes);
        let mesh_box = Aabb::of_points(&nodes[..self.n_nodes]);
        Ok(particles
            .par_iter()
            .map(|&p| {
                let inside = self.tank.contains(p)
                    || (mesh_box.contains(p) && self.winding_with(nodes, centroid, p) > 0.5);
                usize::from(!inside)
            })
            .sum())
    }
}
