//! Penalty contact between one contactor point S and one target triangle (m1, m2, m3): the gap,
//! the projection test of the paper and the closest point of the triangle.
//!
//! Gap (paper eq. 3.2-2): g = (X_S − X_m1)·ζ, ζ the unit normal into the gas. Penalty energy
//! π_c = ½ ε g² for g < 0 (eq. 3.2-4) gives the force ε (−g) ζ on S and −ε (−g) ζ on the triangle,
//! applied at the projection S′ = S − g ζ and distributed to the nodes with the barycentric
//! coordinates λ of S′. Since Σ λ_i = 1 and Σ λ_i X_mi = S′, the nodal forces sum to the
//! reaction and their moment equals that of the reaction at S′; S − S′ is parallel to ζ, so the
//! particle force and the reaction form no couple: linear and angular momentum are conserved.

use super::vec3::{add, cross, dot, scale, sub};

/// Barycentric coordinates of the projection of `s` onto the plane of (a, b, c), where
/// `n = (b − a) × (c − a)` (not normalised). They are the paper's inside tests (eqs. 3.2-6 to
/// 3.2-8) divided by the positive |n|²: S′ lies inside the triangle iff all three are positive.
/// Outside the triangle they are extrapolated (still Σ λ = 1 and Σ λ_i X_i = S′).
#[inline]
pub fn plane_barycentric(
    s: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    n: [f64; 3],
) -> [f64; 3] {
    let inv = 1.0 / dot(n, n);
    let la = dot(cross(sub(c, b), sub(s, b)), n) * inv;
    let lb = dot(cross(sub(a, c), sub(s, c)), n) * inv;
    [la, lb, 1.0 - la - lb]
}

/// Which part of a triangle holds the point closest to S.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The interior: S projects inside the triangle (the paper's target segment test passes).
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

/// Penalty force on the contactor for penalty constant `eps` and gap `g` (< 0 when
/// penetrating) along the unit direction `dir` into the gas: ε (−g) dir, zero for g ≥ 0.
#[inline]
pub fn penalty_force(eps: f64, g: f64, dir: [f64; 3]) -> [f64; 3] {
    if g < 0.0 {
        scale(dir, -eps * g)
    } else {
        [0.0; 3]
    }
}

/// Penalty energy ½ ε g² for g < 0 (paper eq. 3.2-4).
#[inline]
pub fn penalty_energy(eps: f64, g: f64) -> f64 {
    if g < 0.0 {
        0.5 * eps * g * g
    } else {
        0.0
    }
}

/// Interior angle of triangle (a, b, c) at a (for the angle-weighted vertex pseudo-normal).
#[inline]
pub fn angle_at(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let u = sub(b, a);
    let v = sub(c, a);
    let cr = cross(u, v);
    dot(cr, cr).sqrt().atan2(dot(u, v))
}
