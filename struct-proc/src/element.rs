//! The 3-node constant-strain membrane triangle, total Lagrangian.
//!
//! Each triangle keeps its reference frame: the orthonormal basis `G = [g1 g2]` of its
//! undeformed plane (g1 along edge 1→2) and the constant gradients ∇N_a of its linear shape
//! functions in that frame. With nodal displacements `u_a = x_a − X_a`, the displacement
//! gradient is `H = Σ u_a ⊗ ∇N_a` (3×2), the deformation gradient `F = G + H` and the
//! Green–Lagrange strain
//!
//! ```text
//! E = ½ (FᵀF − I) = ½ (GᵀH + HᵀG + HᵀH)
//! ```
//!
//! (computed from displacements, not positions, so that small strains keep their digits).
//! The nodal internal forces are `f_a = −A t F S ∇N_a` with the reference area A and the
//! 2nd Piola–Kirchhoff stress S ([`crate::wrinkle::stress_point`]).

use crate::material::Film;
use crate::vec3::{add, area_vector, cross, dot, norm, scale, sub, unit, V3};
use crate::wrinkle::{stress_point, StressPoint};

/// Reference data of one triangle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Element {
    pub nodes: [u32; 3],
    /// Reference basis g1, g2 of the undeformed plane.
    pub basis: [V3; 2],
    /// ∇N_a in the reference basis.
    pub grad: [[f64; 2]; 3],
    /// Reference area A.
    pub area: f64,
    /// Smallest altitude of the undeformed triangle (for the stable time step).
    pub min_altitude: f64,
}

impl Element {
    /// Builds the reference data; fails on a degenerate triangle.
    pub fn new(nodes: [u32; 3], x: [V3; 3]) -> Result<Element, String> {
        let d2 = sub(x[1], x[0]);
        let d3 = sub(x[2], x[0]);
        let a = area_vector(x[0], x[1], x[2]);
        let two_area = norm(a);
        let longest = norm(d2).max(norm(d3)).max(norm(sub(x[2], x[1])));
        if !(two_area > 1e-12 * longest * longest) || longest == 0.0 {
            return Err(format!("triangle {nodes:?} is degenerate (zero area)"));
        }
        let g1 = unit(d2);
        let n = scale(a, 1.0 / two_area);
        let g2 = cross(n, g1);
        // Local coordinates: node 1 at (0,0), node 2 at (x2,0), node 3 at (x3,y3).
        let (x2, x3, y3) = (dot(d2, g1), dot(d3, g1), dot(d3, g2));
        let inv = 1.0 / (x2 * y3);
        let grad = [
            [-y3 * inv, (x3 - x2) * inv],
            [y3 * inv, -x3 * inv],
            [0.0, x2 * inv],
        ];
        Ok(Element {
            nodes,
            basis: [g1, g2],
            grad,
            area: 0.5 * two_area,
            min_altitude: two_area / longest,
        })
    }

    /// Displacement gradient columns h1, h2.
    #[inline(always)]
    pub fn displacement_gradient(&self, u: [V3; 3]) -> [V3; 2] {
        let mut h = [[0.0; 3]; 2];
        for a in 0..3 {
            h[0] = add(h[0], scale(u[a], self.grad[a][0]));
            h[1] = add(h[1], scale(u[a], self.grad[a][1]));
        }
        h
    }

    /// Green–Lagrange strain `[E11, E22, E12]` from the displacement gradient.
    #[inline(always)]
    pub fn green_lagrange(&self, h: [V3; 2]) -> [f64; 3] {
        let [g1, g2] = self.basis;
        [
            dot(g1, h[0]) + 0.5 * dot(h[0], h[0]),
            dot(g2, h[1]) + 0.5 * dot(h[1], h[1]),
            0.5 * (dot(g1, h[1]) + dot(g2, h[0]) + dot(h[0], h[1])),
        ]
    }

    /// Stress state and nodal internal forces `f_a = −A t F S ∇N_a` at nodal displacements
    /// `u`. Returns the stress point (with ψ per reference volume).
    #[inline(always)]
    pub fn internal_forces(
        &self,
        film: &Film,
        wrinkling: bool,
        u: [V3; 3],
        f: &mut [V3; 3],
    ) -> StressPoint {
        let h = self.displacement_gradient(u);
        let e = self.green_lagrange(h);
        let sp = stress_point(film, e, wrinkling);
        let fc1 = add(self.basis[0], h[0]);
        let fc2 = add(self.basis[1], h[1]);
        let s = sp.stress;
        let w = -self.area * film.thickness;
        // F S = [fc1 fc2] S: columns p1 = S11 fc1 + S12 fc2, p2 = S12 fc1 + S22 fc2.
        let p1 = add(scale(fc1, s[0]), scale(fc2, s[2]));
        let p2 = add(scale(fc1, s[2]), scale(fc2, s[1]));
        for a in 0..3 {
            f[a] = scale(
                add(scale(p1, self.grad[a][0]), scale(p2, self.grad[a][1])),
                w,
            );
        }
        sp
    }

    /// Principal Cauchy stresses of the membrane (σ1 ≥ σ2), referred to the undeformed
    /// thickness: the eigenvalues of `S C / J` with `C = FᵀF`, `J = sqrt(det C)` (the area
    /// ratio). For the small strains of the verification cases they equal the 2nd PK values.
    pub fn cauchy_principal(&self, u: [V3; 3], s: [f64; 3]) -> [f64; 2] {
        let h = self.displacement_gradient(u);
        cauchy_from(add(self.basis[0], h[0]), add(self.basis[1], h[1]), s)
    }
}

/// Principal Cauchy stresses from the deformation-gradient columns and the 2nd PK stress
/// (see [`Element::cauchy_principal`]).
#[inline(always)]
fn cauchy_from(fc1: V3, fc2: V3, s: [f64; 3]) -> [f64; 2] {
    let c = [dot(fc1, fc1), dot(fc2, fc2), dot(fc1, fc2)];
    let j = (c[0] * c[1] - c[2] * c[2]).max(0.0).sqrt();
    if j == 0.0 {
        return [0.0, 0.0];
    }
    // M = S C (2×2, not symmetric); its eigenvalues are real.
    let m11 = s[0] * c[0] + s[2] * c[2];
    let m12 = s[0] * c[2] + s[2] * c[1];
    let m21 = s[2] * c[0] + s[1] * c[2];
    let m22 = s[2] * c[2] + s[1] * c[1];
    let tr = 0.5 * (m11 + m22);
    let det = m11 * m22 - m12 * m21;
    let disc = (tr * tr - det).max(0.0).sqrt();
    [(tr + disc) / j, (tr - disc) / j]
}
