//! Mesh topology needed by the contact search, built once: node → element adjacency (the
//! "neighbour elements" of a node in the paper's search, step 2) and edge → opposite triangle
//! (for the edge pseudo-normal). Construction checks that the membrane is a consistently wound
//! manifold: every interior edge is traversed in opposite directions by its two triangles, which
//! is exactly the condition for all normals ζ = (x2 − x1) × (x3 − x1) to point to the same side.

use super::ContactError;

/// No triangle across this edge (boundary edge of an open mesh).
pub const NONE: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct Topology {
    pub triangles: Vec<[u32; 3]>,
    pub n_nodes: usize,
    /// CSR: elements sharing node `n` are `node_elems[node_start[n]..node_start[n + 1]]`,
    /// in increasing element index (fixed order ⇒ deterministic results).
    pub node_start: Vec<u32>,
    pub node_elems: Vec<u32>,
    /// `across[t][k]`: the triangle on the other side of edge `k` (nodes `k`, `k+1 mod 3`) of
    /// triangle `t`, or [`NONE`].
    pub across: Vec<[u32; 3]>,
}

impl Topology {
    pub fn new(triangles: &[[u32; 3]], n_nodes: usize) -> Result<Self, ContactError> {
        if triangles.is_empty() || n_nodes == 0 {
            return Err(ContactError::EmptyMesh);
        }
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                if v as usize >= n_nodes {
                    return Err(ContactError::NodeOutOfRange {
                        triangle: t,
                        node: v,
                        n_nodes,
                    });
                }
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(ContactError::RepeatedNode {
                    triangle: t,
                    nodes: *tri,
                });
            }
        }
        // node → elements (counting sort keeps the element order increasing)
        let mut node_start = vec![0u32; n_nodes + 1];
        for tri in triangles {
            for &v in tri {
                node_start[v as usize + 1] += 1;
            }
        }
        for n in 0..n_nodes {
            node_start[n + 1] += node_start[n];
        }
        let mut fill = node_start.clone();
        let mut node_elems = vec![0u32; node_start[n_nodes] as usize];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                node_elems[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        // edges sorted by (min, max): directed use recorded to check the winding
        let mut edges: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(3 * triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), t as u32, k as u8));
            }
        }
        edges.sort_unstable();
        let mut across = vec![[NONE; 3]; triangles.len()];
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
                j += 1;
            }
            let count = j - i;
            if count > 2 {
                return Err(ContactError::NonManifoldEdge {
                    a: edges[i].0,
                    b: edges[i].1,
                    count,
                });
            }
            if count == 2 {
                let (e1, e2) = (edges[i], edges[i + 1]);
                let dir = |e: (u32, u32, u32, u8)| triangles[e.2 as usize][e.3 as usize] == e.0;
                if dir(e1) == dir(e2) {
                    return Err(ContactError::InconsistentWinding {
                        a: e1.0,
                        b: e1.1,
                        first: e1.2 as usize,
                        second: e2.2 as usize,
                    });
                }
                across[e1.2 as usize][e1.3 as usize] = e2.2;
                across[e2.2 as usize][e2.3 as usize] = e1.2;
            }
            i = j;
        }
        Ok(Topology {
            triangles: triangles.to_vec(),
            n_nodes,
            node_start,
            node_elems,
            across,
        })
    }

    /// Elements sharing node `n` (the paper's neighbour elements).
    #[inline]
    pub fn elements_of(&self, n: usize) -> &[u32] {
        &self.node_elems[self.node_start[n] as usize..self.node_start[n + 1] as usize]
    }
}
