//! Mesh topology: node → element incidence, consistent winding, boundary loops.
//!
//! Edge look-ups go through a sorted edge list (never a hash map iterated), so every result is
//! independent of hashing and deterministic.

use super::volume::enclosed_volume;
use protocol::geometry::TriMesh;

/// Node → (element, local corner) incidence in compressed rows: the elements around node `i`
/// are `entries[offsets[i]..offsets[i + 1]]`, in increasing element order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeElements {
    pub offsets: Vec<u32>,
    pub entries: Vec<(u32, u8)>,
}

impl NodeElements {
    pub fn of(&self, node: usize) -> &[(u32, u8)] {
        &self.entries[self.offsets[node] as usize..self.offsets[node + 1] as usize]
    }
}

/// Builds the node → element incidence of `n_nodes` nodes.
pub fn node_elements(n_nodes: usize, triangles: &[[u32; 3]]) -> NodeElements {
    let mut counts = vec![0u32; n_nodes + 1];
    for t in triangles {
        for &v in t {
            counts[v as usize + 1] += 1;
        }
    }
    for i in 0..n_nodes {
        counts[i + 1] += counts[i];
    }
    let mut fill = counts.clone();
    let mut entries = vec![(0u32, 0u8); triangles.len() * 3];
    for (e, t) in triangles.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            let slot = &mut fill[v as usize];
            entries[*slot as usize] = (e as u32, k as u8);
            *slot += 1;
        }
    }
    NodeElements {
        offsets: counts,
        entries,
    }
}

/// Undirected edges `(lo, hi, triangle, directed_forward)` sorted by `(lo, hi, triangle)`;
/// `directed_forward` tells whether the triangle runs the edge `lo → hi`.
fn sorted_edges(triangles: &[[u32; 3]]) -> Vec<(u32, u32, u32, bool)> {
    let mut edges = Vec::with_capacity(triangles.len() * 3);
    for (e, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), e as u32, a < b));
        }
    }
    edges.sort_unstable();
    edges
}

/// Checks that the winding is consistent: every edge is shared by at most two triangles, which
/// run it in opposite directions. Returns the first offending edge otherwise.
pub fn check_winding(triangles: &[[u32; 3]]) -> Result<(), String> {
    let edges = sorted_edges(triangles);
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        let (a, b) = (edges[i].0, edges[i].1);
        if j - i > 2 {
            return Err(format!(
                "edge {a}-{b} is shared by {} triangles (non-manifold)",
                j - i
            ));
        }
        if j - i == 2 && edges[i].3 == edges[i + 1].3 {
            return Err(format!(
                "triangles {} and {} run their shared edge {a}-{b} in the same direction \
                 (inconsistent winding)",
                edges[i].2,
                edges[i + 1].2
            ));
        }
        i = j;
    }
    Ok(())
}

/// Makes the winding consistent by flipping triangles, component by component (breadth-first
/// from the lowest-numbered triangle of each component, whose winding is kept). Returns the
/// number of triangles flipped; fails on a non-manifold edge or a non-orientable surface.
pub fn orient_consistently(mesh: &mut TriMesh) -> Result<usize, String> {
    let tris = &mut mesh.triangles;
    let edges = sorted_edges(tris);
    // Neighbour pairs through each shared edge.
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); tris.len()];
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        if j - i > 2 {
            return Err(format!(
                "edge {}-{} is shared by {} triangles (non-manifold)",
                edges[i].0,
                edges[i].1,
                j - i
            ));
        }
        if j - i == 2 {
            adj[edges[i].2 as usize].push(edges[i + 1].2);
            adj[edges[i + 1].2 as usize].push(edges[i].2);
        }
        i = j;
    }
    let runs = |t: &[u32; 3], a: u32, b: u32| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
    let mut done = vec![false; tris.len()];
    let mut flipped = 0;
    let mut queue = std::collections::VecDeque::new();
    for seed in 0..tris.len() {
        if done[seed] {
            continue;
        }
        done[seed] = true;
        queue.push_back(seed);
        while let Some(e) = queue.pop_front() {
            let t = tris[e];
            for &n in &adj[e] {
                let n = n as usize;
                // The shared edge, as run by e.
                let (a, b) = (0..3)
                    .map(|k| (t[k], t[(k + 1) % 3]))
                    .find(|&(a, b)| tris[n].contains(&a) && tris[n].contains(&b))
                    .expect("neighbours share an edge");
                let same = runs(&tris[n], a, b);
                if done[n] {
                    if same {
                        return Err(format!(
                            "surface is not orientable (triangles {e} and {n} cannot agree)"
                        ));
                    }
                    continue;
                }
                if same {
                    tris[n].swap(1, 2);
                    flipped += 1;
                }
                done[n] = true;
                queue.push_back(n);
            }
        }
    }
    Ok(flipped)
}

/// Orients a consistently wound mesh so that the gas is inside: if the volume enclosed (open
/// boundaries capped) is negative, every triangle is flipped. Returns whether it flipped.
pub fn orient_gas_inside(mesh: &mut TriMesh) -> Result<bool, String> {
    orient_consistently(mesh)?;
    let loops = boundary_loops(&mesh.triangles)?;
    let mut v = enclosed_volume(&mesh.positions, &mesh.triangles, None);
    for l in &loops {
        v += super::volume::cap_volume(&mesh.positions, l);
    }
    if v < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
        return Ok(true);
    }
    Ok(false)
}

/// The boundary loops of a consistently wound mesh, each in the direction its triangles run
/// their boundary edges (so a cap fan `(next, node, centre)` continues the winding). Loops are
/// ordered by their lowest node; each starts at its lowest node.
pub fn boundary_loops(triangles: &[[u32; 3]]) -> Result<Vec<Vec<u32>>, String> {
    let edges = sorted_edges(triangles);
    let mut directed: Vec<(u32, u32)> = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        if j - i == 1 {
            let (lo, hi, _, fwd) = edges[i];
            directed.push(if fwd { (lo, hi) } else { (hi, lo) });
        }
        i = j;
    }
    directed.sort_unstable();
    for w in directed.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(format!(
                "boundary node {} starts two boundary edges (pinched boundary)",
                w[0].0
            ));
        }
    }
    let next = |a: u32| -> Option<u32> {
        directed
            .binary_search_by(|e| e.0.cmp(&a))
            .ok()
            .map(|k| directed[k].1)
    };
    let mut used = vec![false; directed.len()];
    let mut loops = Vec::new();
    for k in 0..directed.len() {
        if used[k] {
            continue;
        }
        let start = directed[k].0;
        let mut lp = vec![start];
        used[k] = true;
        let mut cur = directed[k].1;
        while cur != start {
            let idx = directed
                .binary_search_by(|e| e.0.cmp(&cur))
                .map_err(|_| format!("boundary is not closed at node {cur}"))?;
            if used[idx] {
                return Err(format!("boundary loop through node {cur} is not simple"));
            }
            used[idx] = true;
            lp.push(cur);
            cur = next(cur).expect("found above");
        }
        loops.push(lp);
    }
    Ok(loops)
}
