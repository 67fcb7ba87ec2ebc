//! Penalty contact between one contactor point S and one target triangle (m1, m2, m3): the gap,
//! the projection test of the paper and the closest point of the triangle.
//!
//! Gap (paper eq. 3.2-2): g = (X_S − X_m1)·ζ, ζ the unit normal into the gas. Penalty energy
//! π_c = ½ ε g² for g < 0 (eq. 3.2-4) gives the force ε (−g) ζ on S and −ε (−g) ζ on the triangle,
//! applied at the projection S′ = S − g ζ and distributed to the nodes with the barycentric
//! coordinates λ of S′. Since Σ λ_i = 1 and Σ λ_i X_mi = S′, the nodal forces sum to the
//! reaction and their moment equals that of the reaction at S′; S − S′ is parallel to ζ, so the
//! particle force and the reaction form no couple: linear and angular momentum are conserved.

use super::vec3::{cross, dot, scale, sub};
pub use protocol::geometry::{closest_point_on_triangle, Closest, Feature};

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
