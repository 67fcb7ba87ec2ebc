//! The internal-force models a film can have, behind one trait so that the explicit
//! integrator ([`crate::dynamics`]) drives the FEM membrane and the mass–spring film alike.

use crate::vec3::V3;
use crate::wrinkle::WrinkleState;

/// Per-element results of the last force evaluation (for output fields).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ElementFields {
    /// Principal Cauchy stresses (σ1, σ2) per element [Pa] (referred to the reference
    /// thickness).
    pub stress_principal: Vec<[f64; 2]>,
    /// Principal Green–Lagrange strains (ε1, ε2).
    pub strain_principal: Vec<[f64; 2]>,
    pub state: Vec<WrinkleState>,
}

/// An internal-force model of the film.
pub trait FilmForces {
    /// Overwrites `f` with the internal nodal forces at positions `x` (reference `x0`) and
    /// keeps the per-element state of that evaluation.
    fn compute(&mut self, x0: &[V3], x: &[V3], f: &mut [V3]);
    /// Strain energy of the last evaluation [J].
    fn strain_energy(&self) -> f64;
    /// Stable explicit time step of the last evaluated state [s] (lumped mass).
    fn stable_dt(&self) -> f64;
    /// Numbers of (taut, wrinkled, slack) elements of the last evaluation.
    fn state_counts(&self) -> [usize; 3];
    /// Output fields of the last evaluation, and the largest principal stress [Pa].
    fn element_fields(&self, x0: &[V3], x: &[V3], out: &mut ElementFields) -> f64;
    /// Largest principal stress of the last evaluation [Pa] (cheap: from the force pass).
    fn stress_max(&self) -> f64;
    /// Number of elements.
    fn elements(&self) -> usize;
}

/// Lumped nodal masses `m_a = Σ ρ t A / 3` over the triangles around each node.
pub fn lumped_masses(x0: &[V3], triangles: &[[u32; 3]], density: f64, thickness: f64) -> Vec<f64> {
    let mut m = vec![0.0; x0.len()];
    for t in triangles {
        let [i, j, k] = t.map(|v| v as usize);
        let a = 0.5 * crate::vec3::norm(crate::vec3::area_vector(x0[i], x0[j], x0[k]));
        let share = density * thickness * a / 3.0;
        m[i] += share;
        m[j] += share;
        m[k] += share;
    }
    m
}
