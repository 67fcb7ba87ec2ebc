//! Small geometric types shared by the participants and the coupler.

use serde::{Deserialize, Serialize};

/// Axis-aligned box `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    /// The empty box (contains nothing; grows with [`Aabb::include`]).
    pub const EMPTY: Aabb = Aabb {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    /// Smallest box holding all points.
    pub fn of_points(points: &[[f64; 3]]) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in points {
            b.include(*p);
        }
        b
    }

    pub fn include(&mut self, p: [f64; 3]) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(p[k]);
            self.max[k] = self.max[k].max(p[k]);
        }
    }

    /// The box grown by `margin` on every side.
    pub fn grown(&self, margin: f64) -> Aabb {
        Aabb {
            min: self.min.map(|v| v - margin),
            max: self.max.map(|v| v + margin),
        }
    }

    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// A triangle surface mesh: node positions, triangles (node indices) and fixed nodes.
///
/// Convention: triangles are wound counter-clockwise seen from the gas side, so the normal
/// `(x2 − x1) × (x3 − x1)` points into the gas (SPEC §4, ζ).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TriMesh {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Nodes held fixed (e.g. the ring glued to the tank outlet).
    pub fixed: Vec<u32>,
}

impl TriMesh {
    /// Checks indices and degeneracy; returns a human-readable reason on failure.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if n == 0 || self.triangles.is_empty() {
            return Err("mesh has no nodes or no triangles".into());
        }
        for (i, p) in self.positions.iter().enumerate() {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(format!("node {i} has a non-finite coordinate {p:?}"));
            }
        }
        for (e, t) in self.triangles.iter().enumerate() {
            for &v in t {
                if v as usize >= n {
                    return Err(format!(
                        "triangle {e} refers to node {v}, but the mesh has nodes 0..{}",
                        n - 1
                    ));
                }
            }
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return Err(format!("triangle {e} repeats a node: {t:?}"));
            }
        }
        for &f in &self.fixed {
            if f as usize >= n {
                return Err(format!(
                    "fixed node {f} is out of range 0..{}",
                    n.saturating_sub(1)
                ));
            }
        }
        Ok(())
    }
}
