//! The run's mean gas pressure and the closed-form estimates, both for the gas's current volume.
//!
//! The mean pressure that the estimates predict is the thermodynamic one of the whole gas,
//! p̄ = (κ − 1) U_int / V_gas, with U_int = Σ m e the gas's internal energy and V_gas the tank
//! plus the volume the tube encloses now (the structure reports it; a rigid tube keeps its
//! initial volume). A mass-weighted mean Σ m p / Σ m leans to the dense gas of the tank and is kept
//! beside it under its own name. The estimates ([`crate::build::estimates_at`]) are evaluated for
//! the same current volume, so that the film's motion (which changes V_gas and takes energy from
//! the gas) does not show up as a disagreement between them.

use crate::build::{estimates_at, Built};
use crate::scene::Scene;
use crate::summary::Summary;
use protocol::participant::Diagnostics;

/// What the pressure and the estimates need from the scene.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GasVolume {
    pub kappa: f64,
    /// Tank pressure and volume at the start.
    pub p0: f64,
    pub v0: f64,
    /// Pressure of the gas in the tube at the start (0: evacuated) and the tube's initial
    /// enclosed volume.
    pub p1: f64,
    pub v1: f64,
    /// The scene has a tube.
    pub tube: bool,
}

impl GasVolume {
    pub fn of(scene: &Scene, built: &Built) -> GasVolume {
        let tube = scene.tube.enabled;
        GasVolume {
            kappa: scene.gas.kappa,
            p0: scene.gas.pressure,
            v0: scene.tank.volume,
            p1: if tube { scene.tube.gas_pressure } else { 0.0 },
            v1: built.tube_volume,
            tube,
        }
    }

    /// V_gas = tank + the tube's enclosed volume as the structure reports it (its initial volume
    /// when the structure reports none: a solver that does not compute it).
    pub fn gas_volume(&self, enclosed: f64) -> f64 {
        if !self.tube {
            self.v0
        } else if enclosed > 0.0 && enclosed.is_finite() {
            self.v0 + enclosed
        } else {
            self.v0 + self.v1
        }
    }

    /// (κ − 1) U_int / V_gas.
    pub fn mean_pressure(&self, fluid: &Diagnostics, enclosed: f64) -> f64 {
        (self.kappa - 1.0) * fluid.internal_energy / self.gas_volume(enclosed)
    }

    /// (adiabatic, isothermal) estimates for the gas in V_gas.
    pub fn estimates(&self, enclosed: f64) -> (f64, f64) {
        estimates_at(
            self.p0,
            self.v0,
            self.p1,
            self.v1,
            self.gas_volume(enclosed),
            self.kappa,
        )
    }

    /// The summary's pressures from the last diagnostics of the fluid and the structure (None:
    /// no structure).
    pub fn finish(&self, s: &mut Summary, fluid: &Diagnostics, structure: Option<&Diagnostics>) {
        let enclosed = structure.map_or(0.0, |d| d.enclosed_volume);
        s.gas_volume_final = self.gas_volume(enclosed);
        s.mean_pressure_final = self.mean_pressure(fluid, enclosed);
        s.mean_pressure_mass_weighted = fluid.pressure_mean;
        (s.p_adiabatic, s.p_isothermal) = self.estimates(enclosed);
        (s.p_adiabatic_initial_volume, s.p_isothermal_initial_volume) = self.estimates(self.v1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_is_the_internal_energy_over_the_current_volume() {
        let g = GasVolume {
            kappa: 1.4,
            p0: 100e3,
            v0: 2e-5,
            p1: 0.0,
            v1: 1e-5,
            tube: true,
        };
        // The tank's gas at rest in the tank and the tube: U = p0 V0/(κ − 1).
        let d = Diagnostics {
            internal_energy: 100e3 * 2e-5 / 0.4,
            pressure_mean: 1.0,
            ..Diagnostics::default()
        };
        // Rigid: the isothermal estimate p0 V0/(V0 + V1) is the mean pressure itself.
        let mut s = Summary::default();
        g.finish(
            &mut s,
            &d,
            Some(&Diagnostics {
                enclosed_volume: 1e-5,
                ..Diagnostics::default()
            }),
        );
        assert!((s.mean_pressure_final - 100e3 * 2.0 / 3.0).abs() < 1e-6);
        assert!((s.p_isothermal - s.mean_pressure_final).abs() < 1e-6);
        assert_eq!(s.mean_pressure_mass_weighted, 1.0);
        assert!((s.gas_volume_final - 3e-5).abs() < 1e-18);
        // The tube grew to 2e-5: both the pressure and the estimates are for 4e-5.
        g.finish(
            &mut s,
            &d,
            Some(&Diagnostics {
                enclosed_volume: 2e-5,
                ..Diagnostics::default()
            }),
        );
        assert!((s.mean_pressure_final - 50e3).abs() < 1e-6);
        assert!((s.p_isothermal - 50e3).abs() < 1e-6);
        assert!((s.p_adiabatic - 100e3 * 0.5f64.powf(1.4)).abs() < 1e-6);
        assert!((s.p_isothermal_initial_volume - 100e3 * 2.0 / 3.0).abs() < 1e-6);
        // A structure that reports no volume: the initial one.
        g.finish(&mut s, &d, Some(&Diagnostics::default()));
        assert!((s.gas_volume_final - 3e-5).abs() < 1e-18);
        // No tube: the tank alone.
        let tank = GasVolume { tube: false, ..g };
        tank.finish(&mut s, &d, None);
        assert!((s.mean_pressure_final - 100e3).abs() < 1e-6);
    }
}
