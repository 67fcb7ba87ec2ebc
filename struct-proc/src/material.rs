//! St. Venant–Kirchhoff plane-stress film with an optional isotropic pre-stress.
//!
//! With the Green–Lagrange strain `E` (components E11, E22, E12 in the element's reference
//! frame) the second Piola–Kirchhoff stress is
//!
//! ```text
//! S = S0 I + D : E,   S11 = Ē (E11 + ν E22),  S22 = Ē (E22 + ν E11),  S12 = Ē (1 − ν) E12
//! ```
//!
//! with `Ē = E / (1 − ν²)` and the pre-stress `S0 = N / t` of a membrane tension `N` [N/m]. The
//! strain-energy density per reference volume is
//! `ψ = S0 (E11 + E22) + ½ Ē (E11² + E22² + 2ν E11 E22 + 2 (1 − ν) E12²)`.

/// Material constants of the film used by the element routines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Film {
    /// Young's modulus E [Pa].
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// Thickness t [m].
    pub thickness: f64,
    /// Density ρ_s [kg/m³].
    pub density: f64,
    /// Isotropic initial 2nd Piola–Kirchhoff stress S0 = N / t [Pa].
    pub prestress: f64,
}

impl Film {
    pub fn new(m: &protocol::setup::Material, tension: f64) -> Film {
        Film {
            young: m.young,
            poisson: m.poisson,
            thickness: m.thickness,
            density: m.density,
            prestress: tension / m.thickness,
        }
    }

    /// Plane-stress modulus Ē = E / (1 − ν²).
    #[inline]
    pub fn plane_modulus(&self) -> f64 {
        self.young / (1.0 - self.poisson * self.poisson)
    }

    /// Longitudinal wave speed of the film, `c = sqrt((Ē + S0) / ρ_s)` (the pre-stress adds
    /// its geometric stiffness).
    pub fn wave_speed(&self) -> f64 {
        ((self.plane_modulus() + self.prestress.max(0.0)) / self.density).sqrt()
    }

    /// Elastic (taut) stress `S0 I + D : E` for strain `[E11, E22, E12]`.
    #[inline(always)]
    pub fn elastic_stress(&self, e: [f64; 3]) -> [f64; 3] {
        let eb = self.plane_modulus();
        let nu = self.poisson;
        [
            self.prestress + eb * (e[0] + nu * e[1]),
            self.prestress + eb * (e[1] + nu * e[0]),
            eb * (1.0 - nu) * e[2],
        ]
    }

    /// Strain-energy density ψ at principal strains (ε1, ε2) (isotropic, so principal axes
    /// suffice).
    #[inline(always)]
    pub fn energy_principal(&self, e1: f64, e2: f64) -> f64 {
        let eb = self.plane_modulus();
        self.prestress * (e1 + e2) + 0.5 * eb * (e1 * e1 + e2 * e2 + 2.0 * self.poisson * e1 * e2)
    }
}
