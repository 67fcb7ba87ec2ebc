//! The structure participant's part of the scene: public, so that an external structure solver
//! can decode it (see the README, "Write your own structure solver").

use crate::geometry::TriMesh;
use serde::{Deserialize, Serialize};

/// Film material (St. Venant–Kirchhoff plane stress).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Young's modulus E [Pa].
    pub young: f64,
    /// Poisson's ratio ν [-].
    pub poisson: f64,
    /// Thickness t [m].
    pub thickness: f64,
    /// Density ρ_s [kg/m³].
    pub density: f64,
}

/// A uniform internal pressure load (follower load) on the membrane: the simplified airbag model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PressureLoad {
    /// No pressure load (forces come from the gas through the coupler).
    None,
    /// Constant pressure [Pa] acting on the gas side.
    Constant { pressure: f64 },
    /// Control volume: adiabatic p V^κ = const, with V = `tank_volume` + the volume enclosed by
    /// the mesh (open end capped), starting from `pressure0` at volume `volume0`.
    ControlVolume {
        pressure0: f64,
        volume0: f64,
        tank_volume: f64,
        kappa: f64,
    },
}

/// Everything a structure participant needs to start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StructureSetup {
    /// Name of the scene (for messages).
    pub scene: String,
    /// Undeformed mesh; triangles wound counter-clockwise seen from the gas side.
    pub mesh: TriMesh,
    pub material: Material,
    /// Coupling time step [s].
    pub dt: f64,
    /// Mass-proportional damping coefficient α [1/s] (force −α m v).
    pub damping: f64,
    /// Isotropic pre-stress (membrane tension) [N/m], 0 for none.
    pub prestress: f64,
    pub pressure_load: PressureLoad,
    /// Use the wrinkle/slack model (tension field); false: plain SVK (allows compression).
    pub wrinkling: bool,
    /// Model-specific options as `key=value` strings (unknown keys must be rejected).
    pub options: Vec<String>,
}
