//! Uniform internal pressure as a follower load (the "simplified model" of the paper).
//!
//! A uniform gas pressure p on a flat triangle with area vector `a` (pointing into the gas)
//! does the virtual work `δW = −p Σ_a δx_a · a / 6` (∫ N_a dA = A/3), so each of its nodes
//! receives `−p a / 6`: the load follows the current geometry. With the control-volume model
//! the pressure follows the adiabat `p = p0 (V0 / V)^κ` of the gas volume
//! `V = V_tank + V_enclosed(x)` (open end capped by its ring, see [`crate::mesh::CappedVolume`]).

use crate::mesh::CappedVolume;
use crate::vec3::{add, area_vector, scale, V3};
use protocol::setup::PressureLoad;

/// The pressure load of a run, with the capped-volume evaluator it needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Pressure {
    pub load: PressureLoad,
    volume: CappedVolume,
}

impl Pressure {
    pub fn new(load: PressureLoad, triangles: &[[u32; 3]]) -> Result<Pressure, String> {
        // Only the control-volume model needs well-formed caps; otherwise a mesh with an odd
        // boundary still runs (its reported volume is then uncapped).
        let volume = match (CappedVolume::new(triangles), load) {
            (Ok(v), _) => v,
            (Err(e), PressureLoad::ControlVolume { .. }) => {
                return Err(format!(
                    "control-volume pressure needs capped boundaries: {e}"
                ))
            }
            (Err(_), _) => CappedVolume::default(),
        };
        Ok(Pressure { load, volume })
    }

    /// Whether any pressure acts.
    pub fn active(&self) -> bool {
        !matches!(self.load, PressureLoad::None)
    }

    /// Gas volume enclosed by the mesh with its open ends capped [m³].
    pub fn enclosed_volume(&self, x: &[V3], triangles: &[[u32; 3]]) -> f64 {
        self.volume.volume(x, triangles)
    }

    /// Pressure at the configuration `x` [Pa].
    pub fn pressure(&self, x: &[V3], triangles: &[[u32; 3]]) -> f64 {
        match self.load {
            PressureLoad::None => 0.0,
            PressureLoad::Constant { pressure } => pressure,
            PressureLoad::ControlVolume {
                pressure0,
                volume0,
                tank_volume,
                kappa,
            } => {
                let v = tank_volume + self.enclosed_volume(x, triangles);
                pressure0 * (volume0 / v.max(f64::MIN_POSITIVE)).powf(kappa)
            }
        }
    }

    /// Overwrites `f` with the nodal follower forces `−p a / 6` at `x`; returns p.
    pub fn forces(&self, x: &[V3], triangles: &[[u32; 3]], f: &mut [V3]) -> f64 {
        for fi in f.iter_mut() {
            *fi = [0.0; 3];
        }
        if !self.active() {
            return 0.0;
        }
        let p = self.pressure(x, triangles);
        for t in triangles {
            let [i, j, k] = t.map(|v| v as usize);
            let fa = scale(area_vector(x[i], x[j], x[k]), -p / 6.0);
            f[i] = add(f[i], fa);
            f[j] = add(f[j], fa);
            f[k] = add(f[k], fa);
        }
        p
    }
}
