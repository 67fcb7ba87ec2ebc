//! The wrinkle/slack model (tension field theory, after Miyazaki, IJNME 66(7), 2006).
//!
//! A membrane carries no compression: where an elastic solution would compress, it wrinkles.
//! With the principal Green–Lagrange strains ε1 ≥ ε2 (directions n1, n2; for an isotropic film
//! the trial stress has the same axes) and the trial principal stresses
//! `σ1 = S0 + Ē (ε1 + ν ε2)`, `σ2 = S0 + Ē (ε2 + ν ε1)`, the mixed stress–strain criterion is
//!
//! - **taut** if σ2 > 0: the elastic stress;
//! - **wrinkled** if σ2 ≤ 0 and the uniaxial stress `σw = E ε1 + (1 − ν) S0 > 0`: uniaxial
//!   tension `S = σw n1 ⊗ n1` (σw is the elastic stress along n1 when the lateral strain is left
//!   free, i.e. with the wrinkling strain that makes σ2 = 0: `ε2' = −S0/Ē − ν ε1`);
//! - **slack** otherwise (no tension in any direction; for S0 = 0 this is ε1 ≤ 0): S = 0.
//!
//! The energy is the relaxed one, ψ minimised over the free (compressive) strain components:
//! `ψ(ε1, ε2')` when wrinkled and `ψ(εs, εs)` with `εs = −S0/(Ē (1 + ν))` when slack, so the
//! stress is always its derivative and energy is conserved in free motion.

use crate::material::Film;

/// State of an element under the wrinkle/slack model (the `wrinkle_state` output field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum WrinkleState {
    #[default]
    Taut = 0,
    Wrinkled = 1,
    Slack = 2,
}

/// Stress of one element: 2nd PK components `[S11, S22, S12]`, state, energy density ψ,
/// the principal strains (ε1, ε2) and the major principal stress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressPoint {
    pub stress: [f64; 3],
    pub state: WrinkleState,
    pub energy_density: f64,
    pub strain_principal: [f64; 2],
    /// Major principal 2nd PK stress (the uniaxial tension when wrinkled, 0 when slack).
    pub sigma1: f64,
}

/// Principal values (λ1 ≥ λ2) of the symmetric tensor `[a11, a22, a12]` and the radius of its
/// Mohr circle.
#[inline(always)]
pub fn principal(a: [f64; 3]) -> (f64, f64, f64) {
    let m = 0.5 * (a[0] + a[1]);
    let d = 0.5 * (a[0] - a[1]);
    let r = (d * d + a[2] * a[2]).sqrt();
    (m + r, m - r, r)
}

/// The stress at Green–Lagrange strain `e = [E11, E22, E12]`: plain SVK when `wrinkling` is
/// false, else through the wrinkle/slack model above.
#[inline(always)]
pub fn stress_point(film: &Film, e: [f64; 3], wrinkling: bool) -> StressPoint {
    let (e1, e2, r) = principal(e);
    let elastic = |state| StressPoint {
        stress: film.elastic_stress(e),
        state,
        energy_density: film.energy_principal(e1, e2),
        strain_principal: [e1, e2],
        sigma1: film.prestress + film.plane_modulus() * (e1 + film.poisson * e2),
    };
    if !wrinkling {
        return elastic(WrinkleState::Taut);
    }
    let eb = film.plane_modulus();
    let nu = film.poisson;
    let s0 = film.prestress;
    let sigma2 = s0 + eb * (e2 + nu * e1);
    if sigma2 > 0.0 {
        return elastic(WrinkleState::Taut);
    }
    let sigma_w = film.young * e1 + (1.0 - nu) * s0;
    if sigma_w > 0.0 && r > 0.0 {
        // n1 ⊗ n1 = (E − ε2 I) / (ε1 − ε2): the projector on the major strain axis.
        let inv = sigma_w / (2.0 * r);
        let e2w = -s0 / eb - nu * e1;
        return StressPoint {
            stress: [(e[0] - e2) * inv, (e[1] - e2) * inv, e[2] * inv],
            state: WrinkleState::Wrinkled,
            energy_density: film.energy_principal(e1, e2w),
            strain_principal: [e1, e2],
            sigma1: sigma_w,
        };
    }
    let es = -s0 / (eb * (1.0 + nu));
    StressPoint {
        stress: [0.0; 3],
        state: WrinkleState::Slack,
        energy_density: film.energy_principal(es, es),
        strain_principal: [e1, e2],
        sigma1: 0.0,
    }
}
