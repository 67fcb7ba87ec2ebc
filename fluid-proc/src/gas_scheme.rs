//! The default gas scheme for compressible flow with shocks: variable smoothing length with
//! grad-h terms, density by summation, Monaghan viscosity under the Morris–Monaghan switch,
//! Price's artificial conductivity, leapfrog. Its free parameters are [`GasParams`]; their
//! defaults were chosen over a family of shock tubes, not one (`coupler riemann --scan`,
//! `docs/gas-scheme.md`).

use crate::setup::*;

// The defaults below were chosen together by `coupler riemann --scan` (docs/gas-scheme.md):
// every setting of a grid over η, α_u and α_min runs Sod, Lax, Toro's tests 1–5 and PySPH's
// blast wave; each error is divided by the best peer's on that problem (PySPH 1.0b2 MAGMA2 on
// Sod and the blast wave) or else by the best of the grid, and the setting whose worst ratio is
// smallest among those meeting both peer bars (Sod ≤ 2.62·10⁻³ at 720 particles, the blast
// wave ≤ 2.93·10⁻² at 400) is the default: worst ratio 1.42 (on Lax), Sod 2.53·10⁻³, blast
// wave 2.45·10⁻². One setting for every problem.

/// Smoothing length factor η of the default scheme in 1-D (h = η m/ρ). 1.1 against 1.0: the
/// strong blast waves (Toro 3 and 4, the blast wave) lose 30–40 % less at their contacts with
/// the wider kernel, while Sod and Lax gain less than that at 1.0 (Sod 2.21·10⁻³ at 1.0, α_u 0.4).
pub const ETA_1D: f64 = 1.1;

/// Smoothing length factor η of the default scheme in 3-D: η = 1.2 (≈ 57 neighbours). The 1-D
/// value leaves ≈ 44 in 3-D; the `sod-3d` duct's error is 2.39·10⁻² at η = 1.0 against
/// 1.55·10⁻² at 1.2 (80 particles across the left half).
pub const ETA_3D: f64 = 1.2;

/// Artificial conductivity α_u of the default scheme (Price 2008, signal √(|Δp|/ρ̄)). Without it
/// the blast waves' contacts (an energy jump of 10⁵ at one density) keep a pressure blip that
/// throws the star state off (the blast wave's error 0.377, 13× the peer). At η = 1.1 both 0.3
/// and 0.4 meet both bars with worst ratios 1.43 and 1.42, a tie: 0.4 keeps the wider margin
/// on the blast wave (2.45·10⁻² against 2.84·10⁻²), and more smears the shocks (Toro 3
/// 2.6·10⁻² at 0.5 against 2.2·10⁻² at 0.4). Toro 5 (two shocks colliding, no strong contact)
/// is the one problem that loses with it: 0.109 against 0.080 without.
pub const CONDUCTIVITY: f64 = 0.4;

/// Floor α_min of the Morris–Monaghan viscosity switch: 0.2 damps the post-shock ringing that
/// 0.1 leaves (Sod 2.53·10⁻³ against 2.67·10⁻³ at α_u = 0.4, above the bar).
pub const ALPHA_MIN: f64 = 0.2;

/// Decay constant of the Morris–Monaghan switch: α relaxes to α_min over h/(decay · c).
pub const ALPHA_DECAY: f64 = 0.2;

/// Courant number of the default scheme (the step is not what limits the shock-tube errors).
pub const COURANT: f64 = 0.5;

/// The free parameters of the default gas scheme.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GasParams {
    /// Smoothing length factor η.
    pub eta: f64,
    /// Artificial conductivity α_u.
    pub conductivity: f64,
    /// Floor of the viscosity switch.
    pub alpha_min: f64,
    /// Decay constant of the viscosity switch.
    pub decay: f64,
}

impl Default for GasParams {
    /// The 1-D defaults: [`ETA_1D`], [`CONDUCTIVITY`], [`ALPHA_MIN`], [`ALPHA_DECAY`].
    fn default() -> Self {
        GasParams {
            eta: ETA_1D,
            conductivity: CONDUCTIVITY,
            alpha_min: ALPHA_MIN,
            decay: ALPHA_DECAY,
        }
    }
}

impl GasParams {
    /// The defaults with the 3-D smoothing length factor [`ETA_3D`].
    pub fn default_3d() -> GasParams {
        GasParams {
            eta: ETA_3D,
            ..GasParams::default()
        }
    }

    /// The scheme with these parameters: cubic spline, variable h (η), summation density,
    /// Monaghan viscosity α = 1, β = 2 under the Morris–Monaghan switch, conductivity,
    /// energy equation, leapfrog at [`COURANT`], one thread.
    pub fn scheme(&self) -> Scheme {
        Scheme {
            kernel: KernelKind::CubicSpline,
            smoothing: SmoothingLength::Variable { eta: self.eta },
            density: DensityMode::Summation,
            integrator: Integrator::Leapfrog,
            viscosity: Viscosity {
                alpha: 1.0,
                beta: 2.0,
                switch: ViscositySwitch::MorrisMonaghan {
                    alpha_min: self.alpha_min,
                    decay: self.decay,
                },
                conductivity: self.conductivity,
            },
            energy_equation: true,
            courant: COURANT,
            membrane_boundary: MembraneBoundary::None,
            formulation: Formulation::Standard,
            threads: 1,
        }
    }
}
