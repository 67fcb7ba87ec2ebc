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
/// `(x2 − x1) × (x3 − x1)` points into the gas (docs/physics.md, "Contact": ζ).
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

/// Which part of a triangle holds the point closest to a given point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The interior: the point projects inside the triangle.
    Face,
    /// Edge `k`, from local node `k` to node `(k + 1) % 3`.
    Edge(u8),
    /// Local node `k`.
    Vertex(u8),
}

/// Closest point of a triangle to a point.
#[derive(Debug, Clone, Copy)]
pub struct Closest {
    pub point: [f64; 3],
    /// Barycentric coordinates of `point` (all in [0, 1]).
    pub bary: [f64; 3],
    pub feature: Feature,
}

/// Closest point on triangle (a, b, c) to p, by the Voronoi-region tests of
/// C. Ericson, *Real-Time Collision Detection* (2005), §5.1.5.
#[inline]
pub fn closest_point_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Closest {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return Closest {
            point: a,
            bary: [1.0, 0.0, 0.0],
            feature: Feature::Vertex(0),
        };
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return Closest {
            point: b,
            bary: [0.0, 1.0, 0.0],
            feature: Feature::Vertex(1),
        };
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return Closest {
            point: add(a, scale(ab, v)),
            bary: [1.0 - v, v, 0.0],
            feature: Feature::Edge(0),
        };
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return Closest {
            point: c,
            bary: [0.0, 0.0, 1.0],
            feature: Feature::Vertex(2),
        };
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return Closest {
            point: add(a, scale(ac, w)),
            bary: [1.0 - w, 0.0, w],
            feature: Feature::Edge(2),
        };
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return Closest {
            point: add(b, scale(sub(c, b), w)),
            bary: [0.0, 1.0 - w, w],
            feature: Feature::Edge(1),
        };
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    Closest {
        point: add(a, add(scale(ab, v), scale(ac, w))),
        bary: [1.0 - v - w, v, w],
        feature: Feature::Face,
    }
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
