//! Validation of a [`StructureSetup`] and of the models' `key=value` options.

use crate::mesh::check_winding;
use protocol::participant::ParticipantError;
use protocol::setup::{PressureLoad, StructureSetup};

/// Options every bundled model understands (unknown keys are rejected).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// `safety=` factor on the stable step when choosing sub-steps, in (0, 4] (above 1 the
    /// predicted stable step is exceeded: for stress tests); default
    /// [`crate::dynamics::safety_for`] (0.9, or 0.25 with the wrinkle model).
    pub safety: Option<f64>,
    /// `substeps=` smallest number of sub-steps per coupling step, ≥ 1; default 1.
    pub min_substeps: u32,
    /// `parallel=` element evaluation on the thread pool: `auto` (default: from 20 000
    /// elements), `on`, `off`. Results are bit-identical either way.
    pub parallel: Option<bool>,
    /// `self_contact=` film self-contact gap [m] (`off`: none, the default); see
    /// [`crate::self_contact`]. Range (0, the nearest rest distance of a node to a triangle it
    /// meets), checked at setup.
    pub self_contact: Option<f64>,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            safety: None,
            min_substeps: 1,
            parallel: None,
            self_contact: None,
        }
    }
}

fn setup_err(m: String) -> ParticipantError {
    ParticipantError::Setup(m)
}

impl ModelOptions {
    /// Parses `key=value` strings; `allowed` lists the keys this model accepts.
    pub fn parse(options: &[String], allowed: &[&str]) -> Result<ModelOptions, ParticipantError> {
        let mut o = ModelOptions::default();
        for opt in options {
            let (key, value) = opt
                .split_once('=')
                .ok_or_else(|| setup_err(format!("option {opt:?} is not of the form key=value")))?;
            let (key, value) = (key.trim(), value.trim());
            if !allowed.contains(&key) {
                return Err(setup_err(format!(
                    "unknown option {key:?}; allowed: {}",
                    if allowed.is_empty() {
                        "none".to_string()
                    } else {
                        allowed.join(", ")
                    }
                )));
            }
            match key {
                "safety" => {
                    let v: f64 = value.parse().map_err(|_| {
                        setup_err(format!("option safety={value:?} is not a number"))
                    })?;
                    // Above 1 the sub-step exceeds the predicted stable step: allowed up to 4
                    // so that `coupler stress` can find where the film really goes unstable.
                    if !(v > 0.0 && v <= 4.0) {
                        return Err(setup_err(format!(
                            "option safety = {v} out of range (0, 4]"
                        )));
                    }
                    o.safety = Some(v);
                }
                "substeps" => {
                    let v: u32 = value.parse().map_err(|_| {
                        setup_err(format!("option substeps={value:?} is not an integer ≥ 1"))
                    })?;
                    if v == 0 {
                        return Err(setup_err("option substeps = 0 out of range (≥ 1)".into()));
                    }
                    o.min_substeps = v;
                }
                "parallel" => {
                    o.parallel = match value {
                        "auto" => None,
                        "on" => Some(true),
                        "off" => Some(false),
                        _ => {
                            return Err(setup_err(format!(
                                "option parallel={value:?}; allowed: auto, on, off"
                            )))
                        }
                    }
                }
                "self_contact" => {
                    o.self_contact = if value == "off" {
                        None
                    } else {
                        let g: f64 = value.parse().map_err(|_| {
                            setup_err(format!("option self_contact={value:?}: a gap in m, or off"))
                        })?;
                        if !(g > 0.0 && g.is_finite()) {
                            return Err(setup_err(format!(
                                "option self_contact = {g} m out of range (0, ∞) (or off)"
                            )));
                        }
                        Some(g)
                    }
                }
                _ => unreachable!("checked against allowed"),
            }
        }
        Ok(o)
    }
}

fn check(ok: bool, what: &str, value: f64, range: &str) -> Result<(), ParticipantError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(setup_err(format!("{what} = {value} out of range {range}")))
    }
}

/// Checks material, step, damping, pre-stress, pressure load and mesh of a setup.
pub fn validate_setup(s: &StructureSetup) -> Result<(), ParticipantError> {
    let m = &s.material;
    check(m.young > 0.0, "material.young", m.young, "(0, ∞) Pa")?;
    check(
        (0.0..0.5).contains(&m.poisson),
        "material.poisson",
        m.poisson,
        "[0, 0.5)",
    )?;
    check(
        m.thickness > 0.0,
        "material.thickness",
        m.thickness,
        "(0, ∞) m",
    )?;
    check(
        m.density > 0.0,
        "material.density",
        m.density,
        "(0, ∞) kg/m³",
    )?;
    check(s.dt > 0.0, "dt", s.dt, "(0, ∞) s")?;
    check(s.damping >= 0.0, "damping", s.damping, "[0, ∞) 1/s")?;
    check(s.prestress >= 0.0, "prestress", s.prestress, "[0, ∞) N/m")?;
    match s.pressure_load {
        PressureLoad::None => {}
        PressureLoad::Constant { pressure } => {
            check(true, "pressure_load.pressure", pressure, "finite Pa")?
        }
        PressureLoad::ControlVolume {
            pressure0,
            volume0,
            tank_volume,
            kappa,
        } => {
            check(
                pressure0 >= 0.0,
                "pressure_load.pressure0",
                pressure0,
                "[0, ∞) Pa",
            )?;
            check(volume0 > 0.0, "pressure_load.volume0", volume0, "(0, ∞) m³")?;
            check(
                tank_volume >= 0.0,
                "pressure_load.tank_volume",
                tank_volume,
                "[0, ∞) m³",
            )?;
            check(kappa >= 1.0, "pressure_load.kappa", kappa, "[1, ∞)")?;
        }
    }
    s.mesh
        .validate()
        .map_err(|e| setup_err(format!("mesh: {e}")))?;
    check_winding(&s.mesh.triangles).map_err(|e| setup_err(format!("mesh: {e}")))?;
    Ok(())
}
