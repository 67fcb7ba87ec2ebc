//! Volume enclosed by the membrane, by the divergence theorem.
//!
//! With the area vector `a = (x2 − x1) × (x3 − x1)` pointing into the gas, the gas volume of a
//! closed surface is `V = −(1/6) Σ x1 · (x2 × x3)` (the outward-normal formula with the sign
//! reversed). An open end (the ring glued on the tank outlet) is closed by a fan of triangles on
//! the ring's centroid, so the volume is that of the tube itself, excluding the tank.

use crate::vec3::{add, cross, dot, scale, V3};

/// Signed contribution `−x1 · (x2 × x3) / 6` of one triangle.
#[inline]
pub(crate) fn triangle_volume(x1: V3, x2: V3, x3: V3) -> f64 {
    -dot(x1, cross(x2, x3)) / 6.0
}

/// Gas volume enclosed by `triangles`, the open end capped by a fan on the centroid of
/// `cap_ring` when given. The ring is taken in either direction: its orientation is found from
/// the triangles (the cap must run each ring edge opposite to the triangle that owns it).
pub fn enclosed_volume(positions: &[V3], triangles: &[[u32; 3]], cap_ring: Option<&[u32]>) -> f64 {
    let mut v = 0.0;
    for t in triangles {
        v += triangle_volume(
            positions[t[0] as usize],
            positions[t[1] as usize],
            positions[t[2] as usize],
        );
    }
    if let Some(ring) = cap_ring {
        if ring.len() >= 2 {
            let (a, b) = (ring[0], ring[1]);
            let forward = triangles
                .iter()
                .any(|t| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b));
            let c = cap_volume(positions, ring);
            v += if forward { c } else { -c };
        }
    }
    v
}

/// Volume contribution of the cap fan of a ring given in the direction its triangles run it:
/// fan triangles `(ring[k+1], ring[k], centroid)`.
pub(crate) fn cap_volume(positions: &[V3], ring: &[u32]) -> f64 {
    let n = ring.len();
    let mut c = [0.0; 3];
    for &r in ring {
        c = add(c, positions[r as usize]);
    }
    c = scale(c, 1.0 / n as f64);
    let mut v = 0.0;
    for k in 0..n {
        let a = positions[ring[k] as usize];
        let b = positions[ring[(k + 1) % n] as usize];
        v += triangle_volume(b, a, c);
    }
    v
}

/// The enclosed volume of a mesh with its boundary loops capped, prepared once for repeated
/// evaluation in the step loop (no allocation per call).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CappedVolume {
    loops: Vec<Vec<u32>>,
}

impl CappedVolume {
    /// Prepares the caps of every boundary loop of a consistently wound mesh.
    pub fn new(triangles: &[[u32; 3]]) -> Result<CappedVolume, String> {
        Ok(CappedVolume {
            loops: super::boundary_loops(triangles)?,
        })
    }

    /// The boundary loops that are capped.
    pub fn loops(&self) -> &[Vec<u32>] {
        &self.loops
    }

    /// Gas volume at `positions`.
    pub fn volume(&self, positions: &[V3], triangles: &[[u32; 3]]) -> f64 {
        let mut v = enclosed_volume(positions, triangles, None);
        for l in &self.loops {
            v += cap_volume(positions, l);
        }
        v
    }
}
