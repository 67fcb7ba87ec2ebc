//! Scene files (TOML): the paper's reference scene and variations of it.
//!
//! Every section may be omitted and then takes the paper scene's values (docs/physics.md, "The reference scene"); unknown keys
//! are errors; every value is range-checked and an error names the file, the line, the key and
//! the allowed range. The shipped scenes live in `coupler/scenes/` and are embedded in the binary.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Shipped scenes: (name, TOML source). The first is the default.
pub const SHIPPED: &[(&str, &str)] = &[
    ("paper", include_str!("../scenes/paper.toml")),
    ("improved", include_str!("../scenes/improved.toml")),
    (
        "paper-inviscid",
        include_str!("../scenes/paper-inviscid.toml"),
    ),
    (
        "free-expansion",
        include_str!("../scenes/free-expansion.toml"),
    ),
    ("tube-gas", include_str!("../scenes/tube-gas.toml")),
    ("thin-film", include_str!("../scenes/thin-film.toml")),
    (
        "high-pressure",
        include_str!("../scenes/high-pressure.toml"),
    ),
];

/// The source of a shipped scene by name.
pub fn shipped(name: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// A scene error: where, what, and what would be allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub file: String,
    pub line: Option<usize>,
    pub key: String,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: ", self.file, l)?,
            None => write!(f, "{}: ", self.file)?,
        }
        if self.key.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "key '{}': {}", self.key, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Run {
    /// Coupling steps to run (with `end_time` set, after [`Scene::parse`] the steps that
    /// reach it).
    pub steps: u64,
    /// Coupling time step [s]. Derived where not given (`numerics::coupling_dt`): the paper's
    /// 1 µs, less where the gas's escape speed would carry a particle more than half a spacing
    /// or half the tube's radius in a step.
    pub dt: f64,
    /// Simulated time [s] (optional, instead of `steps`): steps = ⌈end_time/dt⌉ for the dt in
    /// force. Neither given: 10 ms (`numerics::END_TIME`).
    pub end_time: Option<f64>,
    /// Steps between rows of history.csv.
    pub history_every: u64,
    /// Steps between ParaView frames (0: none besides the first and last).
    pub vtk_every: u64,
    /// Three processes with a serial fluid: run `fluid-proc` on the coupler's CPU. The two
    /// take turns every step, so a hand-over is a switch on one CPU instead of waking an idle
    /// one (tens of µs on a virtual machine); the structure keeps the other CPUs. No effect on
    /// the results.
    pub co_locate: bool,
}

impl Default for Run {
    fn default() -> Self {
        Run {
            steps: 10_000,
            dt: 1.0e-6,
            end_time: None,
            history_every: 10,
            vtk_every: 500,
            co_locate: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GasSection {
    /// Initial tank pressure [Pa].
    pub pressure: f64,
    /// Initial tank temperature [K].
    pub temperature: f64,
    pub kappa: f64,
    pub gas_constant: f64,
}

impl Default for GasSection {
    fn default() -> Self {
        GasSection {
            pressure: 100.0e3,
            temperature: 293.15,
            kappa: 1.4,
            gas_constant: 287.05,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TankSection {
    /// Tank volume [m³]; the tank is a cube.
    pub volume: f64,
    /// Fluid particles along one edge (n³ in all).
    pub particles_per_edge: u32,
    /// Layers of fixed wall particles behind every face.
    pub wall_layers: u32,
    /// Radius of the circular outlet in the top face [m].
    pub outlet_radius: f64,
}

impl Default for TankSection {
    fn default() -> Self {
        TankSection {
            volume: 19.7e-6,
            particles_per_edge: 6,
            wall_layers: 3,
            outlet_radius: 0.010,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TubeSection {
    /// false: no tube, the gas stays in the (then closed) tank; no structure process.
    pub enabled: bool,
    pub radius: f64,
    pub length: f64,
    pub closed_end: bool,
    pub segments_around: u32,
    pub segments_along: u32,
    /// Optional mesh file (.msh or .obj) replacing the generated tube.
    pub mesh_file: Option<String>,
    /// Pressure of the gas initially in the tube [Pa], at the tank's temperature; 0 (default):
    /// the tube is evacuated. Its particles sit on the tank's lattice continued into the tube,
    /// at least dx/2 from the film, with the tube's gas mass shared among them (lighter than
    /// the tank's by about the pressure ratio).
    pub gas_pressure: f64,
}

impl Default for TubeSection {
    fn default() -> Self {
        TubeSection {
            enabled: true,
            radius: 0.010,
            length: 0.058,
            closed_end: true,
            segments_around: 20,
            segments_along: 24,
            mesh_file: None,
            gas_pressure: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilmSection {
    pub young: f64,
    pub poisson: f64,
    pub thickness: f64,
    pub density: f64,
    pub damping: f64,
    pub wrinkling: bool,
    /// Isotropic pre-tension [N/m].
    pub prestress: f64,
    /// Film self-contact gap [m] (0: none, the paper): a node closer than this to a triangle of
    /// another part of the film is pushed away (`membrane::self_contact`; passed to the
    /// structure model as its option `self_contact=`).
    pub self_contact: f64,
}

impl Default for FilmSection {
    fn default() -> Self {
        FilmSection {
            young: 3.0e9,
            poisson: 0.34,
            thickness: 50.0e-6,
            density: 1420.0,
            damping: 0.0,
            wrinkling: true,
            prestress: 0.0,
            self_contact: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphSection {
    pub kernel: String,
    pub smoothing: String,
    pub h_factor: f64,
    pub density: String,
    pub integrator: String,
    pub viscosity_alpha: f64,
    pub viscosity_switch: String,
    pub conductivity: f64,
    pub energy_equation: bool,
    pub courant: f64,
    pub membrane_boundary: String,
    /// "standard" (the paper's mass-weighted sums) or "multiphase" (volume-weighted, for gases
    /// of very different densities on one lattice: `tube.gas_pressure`).
    pub formulation: String,
    /// Multiphase only: the largest volume a particle counts with in the sums, in units of the
    /// smallest initial particle volume (1 to inf; inf, the default: no cap). See
    /// `fluid::setup::Formulation::Multiphase`.
    pub volume_cap: f64,
    /// Threads for the fluid physics (0: automatic, all cores from `fluid::solver::
    /// AUTO_SERIAL_BELOW` = 500 fluid particles and serial below; 1: serial; results identical).
    pub threads: u32,
    pub max_substeps: u32,
}

impl Default for SphSection {
    fn default() -> Self {
        SphSection {
            kernel: "cubic-spline".into(),
            smoothing: "fixed".into(),
            h_factor: 1.2,
            density: "continuity".into(),
            integrator: "rk4".into(),
            viscosity_alpha: 1.0,
            viscosity_switch: "morris-monaghan".into(),
            conductivity: 0.0,
            energy_equation: true,
            courant: 0.3,
            membrane_boundary: "none".into(),
            formulation: "standard".into(),
            volume_cap: f64::INFINITY,
            threads: 0,
            max_substeps: 16,
        }
    }
}

/// The contact model (`contact.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactModelKey {
    /// A penalty band on the gas side of the film, every particle kept on that side by the
    /// collision response (`contact::collide`).
    Band,
    /// The paper's signed penalty below the film, no collision response.
    Paper,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSection {
    /// `"band"` (default) or `"paper"`.
    pub model: ContactModelKey,
    /// Penalty constant ε [N/m]. Derived where not given (`numerics::penalty`): ω Δt = 0.3 for
    /// the reduced mass of a particle and the lightest film node.
    pub penalty: f64,
    /// Band contact: the band δ [m] on the gas side in which the penalty acts (0 where not
    /// given: the collision response alone). Paper contact: the surface offset (a particle
    /// radius, the paper's 0).
    pub offset: f64,
    /// Band contact: restitution of the collision response, 0 to 1. 0 (default): a parcel of gas
    /// does not bounce, its velocity normal to the film becomes the film's; the kinetic energy
    /// the impact takes turns into the particle's heat (momentum and energy exact). 1: elastic.
    pub restitution: f64,
    /// Only particles inside the membrane's box (grown by 2h) are reported by the fluid and
    /// searched; `false` sends and searches every particle (to measure what the box saves).
    pub restrict_to_membrane_box: bool,
}

impl Default for ContactSection {
    fn default() -> Self {
        ContactSection {
            model: ContactModelKey::Band,
            penalty: 7000.0,
            offset: 0.0,
            restitution: 0.0,
            restrict_to_membrane_box: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StructureSection {
    /// Bundled model: "membrane", "rigid", "mass-spring".
    pub model: Option<String>,
    /// External structure solver command (replaces `struct-proc --model …`).
    pub command: Option<String>,
    /// "none", "constant", "control-volume".
    pub pressure_load: Option<String>,
    /// Pressure of the "constant" load [Pa].
    pub load_pressure: Option<f64>,
    /// Extra `key=value` options passed to the structure model.
    pub options: Vec<String>,
}

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    #[serde(default)]
    pub run: Run,
    #[serde(default)]
    pub gas: GasSection,
    #[serde(default)]
    pub tank: TankSection,
    #[serde(default)]
    pub tube: TubeSection,
    #[serde(default)]
    pub film: FilmSection,
    #[serde(default)]
    pub sph: SphSection,
    #[serde(default)]
    pub contact: ContactSection,
    #[serde(default)]
    pub structure: StructureSection,
    /// The numerical keys the scene file does not give, derived from its physics when it was
    /// parsed (`numerics::resolve`), with their reasons for the run plan.
    #[serde(skip)]
    pub derivations: Vec<crate::numerics::Derivation>,
}

/// Quantities derived from a scene (docs/physics.md, "The reference scene").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derived {
    /// Tank edge [m].
    pub edge: f64,
    /// Lattice spacing [m].
    pub dx: f64,
    /// Initial density ρ0 = p/(R T) [kg/m³].
    pub density: f64,
    /// Initial specific internal energy e0 = p/((κ−1)ρ0) [J/kg].
    pub internal_energy: f64,
    /// Sound speed c0 = sqrt(κ p/ρ0) [m/s].
    pub sound_speed: f64,
    /// Particle mass ρ0 dx³ [kg].
    pub particle_mass: f64,
    /// Smoothing length h = h_factor dx [m].
    pub h: f64,
    /// Tube volume of the ideal cylinder π r² L [m³] (0 without tube).
    pub tube_volume: f64,
}

impl Scene {
    /// Parse and validate TOML source; `file` names the source in errors.
    pub fn parse(source: &str, file: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(source).map_err(|e| {
            let (key, message) = readable_toml_error(source, e.span(), e.message().trim());
            // A missing key has no line of its own (toml points at the start of its table).
            let line = if message.starts_with("is required") {
                None
            } else {
                e.span().map(|s| line_at(source, s.start))
            };
            SceneError {
                file: file.to_string(),
                line,
                key,
                message,
            }
        })?;
        let mut scene = scene;
        scene.validate(source, file)?;
        // The keys the file gives: a table parse of the same source (it parsed above).
        let given: toml::Table = toml::from_str(source).unwrap_or_default();
        scene.derivations =
            crate::numerics::resolve(&mut scene, &given).map_err(|(key, message)| {
                let (section, name) = key.split_once('.').unwrap_or(("", key));
                SceneError {
                    file: file.to_string(),
                    line: line_of_key(source, section, name),
                    key: key.to_string(),
                    message,
                }
            })?;
        // The derived values are checked as given ones are.
        scene.validate(source, file)?;
        Ok(scene)
    }

    /// Read, parse and validate a scene file.
    pub fn load(path: &std::path::Path) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: file.clone(),
            line: None,
            key: String::new(),
            message: format!("cannot read the scene file: {e}"),
        })?;
        Scene::parse(&source, &file)
    }

    /// The default scene (the paper's example).
    pub fn default_scene() -> Scene {
        Scene::parse(SHIPPED[0].1, "<built-in paper scene>").expect("shipped scene is valid")
    }

    pub fn derived(&self) -> Derived {
        let g = &self.gas;
        let edge = self.tank.volume.cbrt();
        let dx = edge / self.tank.particles_per_edge as f64;
        let density = g.pressure / (g.gas_constant * g.temperature);
        let tube_volume = if self.tube.enabled {
            std::f64::consts::PI * self.tube.radius.powi(2) * self.tube.length
        } else {
            0.0
        };
        Derived {
            edge,
            dx,
            density,
            internal_energy: g.pressure / ((g.kappa - 1.0) * density),
            sound_speed: (g.kappa * g.pressure / density).sqrt(),
            particle_mass: density * dx.powi(3),
            h: self.sph.h_factor * dx,
            tube_volume,
        }
    }

    /// The structure model actually used ("membrane" unless set).
    pub fn structure_model(&self) -> &str {
        self.structure.model.as_deref().unwrap_or("membrane")
    }

    fn validate(&self, source: &str, file: &str) -> Result<(), SceneError> {
        let err = |section: &str, key: &str, message: String| SceneError {
            file: file.to_string(),
            line: line_of_key(source, section, key),
            key: if section.is_empty() {
                key.to_string()
            } else {
                format!("{section}.{key}")
            },
            message,
        };
        let range = |section: &str, key: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(
                    section,
                    key,
                    format!("value {v} is out of range; allowed {lo} to {hi}{unit}"),
                ))
            }
        };
        let open_low = |section: &str, key: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && v > lo && v <= hi {
                Ok(())
            } else {
                Err(err(
                    section,
                    key,
                    format!("value {v} is out of range; allowed > {lo} and ≤ {hi}{unit}"),
                ))
            }
        };
        let choice = |section: &str, key: &str, v: &str, allowed: &[&str]| {
            if allowed.contains(&v) {
                Ok(())
            } else {
                Err(err(
                    section,
                    key,
                    format!("'{v}' is not allowed; choose one of {}", allowed.join(", ")),
                ))
            }
        };
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(err(
                "",
                "name",
                format!(
                    "'{}' must be 1 or more ASCII letters, digits, '-' or '_' (it names the run folder)",
                    self.name
                ),
            ));
        }
        let r = &self.run;
        range("run", "steps", r.steps as f64, 1.0, 1e9, "")?;
        open_low("run", "dt", r.dt, 0.0, 1.0, " s")?;
        if let Some(t) = r.end_time {
            open_low("run", "end_time", t, 0.0, 1e3, " s")?;
            if line_of_key(source, "run", "steps").is_some() {
                return Err(err(
                    "run",
                    "end_time",
                    "give run.steps or run.end_time, not both".into(),
                ));
            }
        }
        range("run", "history_every", r.history_every as f64, 1.0, 1e9, "")?;
        range("run", "vtk_every", r.vtk_every as f64, 0.0, 1e9, "")?;
        let g = &self.gas;
        open_low("gas", "pressure", g.pressure, 0.0, 1e9, " Pa")?;
        open_low("gas", "temperature", g.temperature, 0.0, 1e5, " K")?;
        open_low("gas", "kappa", g.kappa, 1.0, 3.0, "")?;
        open_low("gas", "gas_constant", g.gas_constant, 0.0, 1e5, " J/(kg K)")?;
        let t = &self.tank;
        open_low("tank", "volume", t.volume, 0.0, 1e3, " m³")?;
        range(
            "tank",
            "particles_per_edge",
            t.particles_per_edge as f64,
            2.0,
            200.0,
            "",
        )?;
        range("tank", "wall_layers", t.wall_layers as f64, 1.0, 4.0, "")?;
        let edge = t.volume.cbrt();
        let tb = &self.tube;
        if tb.enabled {
            // Not given, the outlet is the tube's (`numerics::resolve`), checked as the tube's.
            let given = line_of_key(source, "tank", "outlet_radius").is_some();
            if given {
                open_low(
                    "tank",
                    "outlet_radius",
                    t.outlet_radius,
                    0.0,
                    0.5 * edge,
                    " m (half the tank edge)",
                )?;
            }
            open_low(
                "tube",
                "radius",
                tb.radius,
                0.0,
                0.5 * edge,
                " m (half the tank edge)",
            )?;
            if given && (tb.radius - t.outlet_radius).abs() > 1e-9 * edge {
                return Err(err(
                    "tube",
                    "radius",
                    format!(
                        "{} m must equal tank.outlet_radius = {} m (the tube is glued over the outlet)",
                        tb.radius, t.outlet_radius
                    ),
                ));
            }
            open_low("tube", "length", tb.length, 0.0, 1e3, " m")?;
            range(
                "tube",
                "segments_around",
                tb.segments_around as f64,
                6.0,
                2000.0,
                "",
            )?;
            range(
                "tube",
                "segments_along",
                tb.segments_along as f64,
                1.0,
                20000.0,
                "",
            )?;
            range(
                "tube",
                "gas_pressure",
                tb.gas_pressure,
                0.0,
                self.gas.pressure,
                " Pa (0: evacuated; at most gas.pressure, the tank's)",
            )?;
            if tb.gas_pressure > 0.0 && tb.mesh_file.is_some() {
                return Err(err(
                    "tube",
                    "gas_pressure",
                    format!(
                        "{} Pa needs the generated tube: the gas is placed in its cylinder, and tube.mesh_file replaces it; set tube.gas_pressure = 0 or drop tube.mesh_file",
                        tb.gas_pressure
                    ),
                ));
            }
            let f = &self.film;
            open_low("film", "young", f.young, 0.0, 1e13, " Pa")?;
            range("film", "poisson", f.poisson, 0.0, 0.499, "")?;
            open_low("film", "thickness", f.thickness, 0.0, 1.0, " m")?;
            open_low("film", "density", f.density, 0.0, 1e5, " kg/m³")?;
            range("film", "damping", f.damping, 0.0, 1e9, " 1/s")?;
            range("film", "prestress", f.prestress, 0.0, 1e9, " N/m")?;
            range("film", "self_contact", f.self_contact, 0.0, tb.radius, " m")?;
            if f.self_contact > 0.0 {
                let st = &self.structure;
                if st.model.as_deref() == Some("rigid") || st.command.is_some() {
                    return Err(err(
                        "film",
                        "self_contact",
                        format!(
                            "{} m needs a deformable film model (structure.model = \"membrane\" or \"mass-spring\"); an external solver takes its own options in structure.options",
                            f.self_contact
                        ),
                    ));
                }
                if st
                    .options
                    .iter()
                    .any(|o| o.trim_start().starts_with("self_contact"))
                {
                    return Err(err(
                        "film",
                        "self_contact",
                        "is also given in structure.options: set it once".into(),
                    ));
                }
            }
        }
        let s = &self.sph;
        choice("sph", "kernel", &s.kernel, &["cubic-spline", "wendland-c2"])?;
        choice("sph", "smoothing", &s.smoothing, &["fixed", "variable"])?;
        range("sph", "h_factor", s.h_factor, 0.8, 2.5, "")?;
        choice("sph", "density", &s.density, &["continuity", "summation"])?;
        if s.smoothing == "variable" && s.density != "summation" {
            let mut e = err(
                "sph",
                "density",
                format!(
                    "'{}' does not work with smoothing = \"variable\"; it needs density = \"summation\" (h follows ρ through the summation)",
                    s.density
                ),
            );
            // Not written in the file (the default): point at the smoothing line instead.
            e.line = e.line.or_else(|| line_of_key(source, "sph", "smoothing"));
            return Err(e);
        }
        choice("sph", "integrator", &s.integrator, &["rk4", "leapfrog"])?;
        range("sph", "viscosity_alpha", s.viscosity_alpha, 0.0, 10.0, "")?;
        choice(
            "sph",
            "viscosity_switch",
            &s.viscosity_switch,
            &["none", "balsara", "morris-monaghan"],
        )?;
        range("sph", "conductivity", s.conductivity, 0.0, 10.0, "")?;
        open_low("sph", "courant", s.courant, 0.0, 1.0, "")?;
        choice(
            "sph",
            "membrane_boundary",
            &s.membrane_boundary,
            &["none", "mirror"],
        )?;
        choice(
            "sph",
            "formulation",
            &s.formulation,
            &["standard", "multiphase"],
        )?;
        if s.formulation == "multiphase"
            && (s.smoothing != "fixed"
                || s.density != "continuity"
                || s.viscosity_switch == "balsara"
                || s.conductivity != 0.0)
        {
            return Err(err(
                "sph",
                "formulation",
                format!(
                    "\"multiphase\" needs smoothing = \"fixed\", density = \"continuity\", a viscosity_switch other than \"balsara\" and conductivity = 0 (have {:?}, {:?}, {:?}, {}): its volume-weighted sums exist for the fixed-h continuity scheme, and the conduction term still weighs by mass",
                    s.smoothing, s.density, s.viscosity_switch, s.conductivity
                ),
            ));
        }
        if !(s.volume_cap >= 1.0) {
            return Err(err(
                "sph",
                "volume_cap",
                format!(
                    "value {} is out of range; allowed 1 to inf (× the smallest initial particle volume; inf: no cap)",
                    s.volume_cap
                ),
            ));
        }
        if s.formulation != "multiphase" && s.volume_cap != f64::INFINITY {
            return Err(err(
                "sph",
                "volume_cap",
                format!(
                    "applies to formulation = \"multiphase\" only (have {:?})",
                    s.formulation
                ),
            ));
        }
        range("sph", "threads", s.threads as f64, 0.0, 256.0, "")?;
        range(
            "sph",
            "max_substeps",
            s.max_substeps as f64,
            1.0,
            10000.0,
            "",
        )?;
        let c = &self.contact;
        open_low("contact", "penalty", c.penalty, 0.0, 1e15, " N/m")?;
        range("contact", "offset", c.offset, 0.0, edge, " m")?;
        range("contact", "restitution", c.restitution, 0.0, 1.0, "")?;
        let st = &self.structure;
        if let Some(m) = &st.model {
            choice(
                "structure",
                "model",
                m,
                &["membrane", "rigid", "mass-spring"],
            )?;
        }
        if let Some(l) = &st.pressure_load {
            choice(
                "structure",
                "pressure_load",
                l,
                &["none", "constant", "control-volume"],
            )?;
            if l == "constant" && st.load_pressure.is_none() {
                return Err(err(
                    "structure",
                    "load_pressure",
                    "is required when pressure_load = \"constant\" (Pa, > 0)".into(),
                ));
            }
        }
        if let Some(p) = st.load_pressure {
            open_low("structure", "load_pressure", p, 0.0, 1e9, " Pa")?;
        }
        if let Some(cmd) = &st.command {
            if cmd.trim().is_empty() {
                return Err(err("structure", "command", "must not be empty".into()));
            }
        }
        // Memory guard: particles + wall particles (≈ 6·layers·n² for n per edge).
        let n = t.particles_per_edge as f64;
        let total =
            n.powi(3) + 6.0 * t.wall_layers as f64 * (n + 2.0 * t.wall_layers as f64).powi(2);
        if total > 5.0e7 {
            return Err(err(
                "tank",
                "particles_per_edge",
                format!(
                    "{} gives ≈{total:.2e} particles, beyond the 5e7 this machine's memory allows",
                    t.particles_per_edge
                ),
            ));
        }
        Ok(())
    }
}

/// 1-based line number of a byte offset.
fn line_at(source: &str, offset: usize) -> usize {
    source[..offset.min(source.len())].matches('\n').count() + 1
}

/// Steps of `dt` that reach `t`: ⌈t/dt⌉, where a quotient within 10⁻⁹ of a whole number counts
/// as that number (3 ms in steps of 1 µs is 3000 steps, not the 3001 its rounding gives).
pub fn steps_to_reach(t: f64, dt: f64) -> f64 {
    let x = t / dt;
    if (x - x.round()).abs() <= 1e-9 * x {
        x.round().max(1.0)
    } else {
        x.ceil().max(1.0)
    }
}

/// Line of `key = …` inside `[section]` (or at the top for section ""), if present.
pub fn line_of_key(source: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, raw) in source.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with('[') {
            current = line
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
            continue;
        }
        if current == section {
            if let Some((k, _)) = line.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// The key (`section.key`) on the line at byte `offset`, if that line is a `key = value` line
/// or a `[section]` header.
fn key_at(source: &str, offset: usize) -> Option<String> {
    let offset = offset.min(source.len());
    let start = source[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = source[start..].lines().next().unwrap_or("").trim();
    let bare = |k: &str| {
        let k = k.trim().trim_matches('"');
        (!k.is_empty() && k.chars().all(|c| c.is_alphanumeric() || "_-.".contains(c)))
            .then(|| k.to_string())
    };
    if line.starts_with('[') {
        return bare(line.trim_matches(|c| c == '[' || c == ']'));
    }
    let key = bare(line.split_once('=')?.0)?;
    let section = source[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .and_then(|l| bare(l.trim_matches(|c| c == '[' || c == ']')));
    Some(match section {
        Some(s) => format!("{s}.{key}"),
        None => key,
    })
}

/// Rust type names in serde's messages, in words.
fn type_in_words(t: &str) -> String {
    match t.trim() {
        "f64" | "f32" => "a number".into(),
        "u64" => "a whole number ≥ 0".into(),
        "u32" => format!("a whole number from 0 to {}", u32::MAX),
        "u8" => "a whole number from 0 to 255".into(),
        "a boolean" | "bool" => "true or false".into(),
        "a string" | "string" => "a string".into(),
        "a sequence" => "an array".into(),
        t if t.starts_with("struct ") => "a table".into(),
        t => t.to_string(),
    }
}

/// Closest of `allowed` to `word` within two edits (a likely typo), if any.
fn closest<'a>(word: &str, allowed: &[&'a str]) -> Option<&'a str> {
    let distance = |a: &str, b: &str| {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for j in 0..b.len() {
                let cur = row[j + 1];
                row[j + 1] = (prev + (ca != b[j]) as usize).min(row[j] + 1).min(cur + 1);
                prev = cur;
            }
        }
        row[b.len()]
    };
    allowed
        .iter()
        .map(|a| (distance(word, a), *a))
        .filter(|(d, _)| *d <= 2)
        .min()
        .map(|(_, a)| a)
}

/// The key an error of the TOML deserializer is about, and its message in the scene's terms
/// (serde speaks of fields and Rust types; a scene has keys and numbers).
fn readable_toml_error(
    source: &str,
    span: Option<std::ops::Range<usize>>,
    message: &str,
) -> (String, String) {
    let key = span
        .and_then(|s| key_at(source, s.start))
        .unwrap_or_default();
    let ticked = |s: &str| s.split('`').nth(1).map(str::to_string);
    if let Some(rest) = message.strip_prefix("unknown field ") {
        let field = ticked(rest).unwrap_or_default();
        let allowed: Vec<&str> = rest.split('`').skip(3).step_by(2).collect();
        let key = if key.rsplit('.').next() == Some(field.as_str()) {
            key
        } else {
            field.clone()
        };
        let mut m = if allowed.is_empty() {
            "is not a key of the scene format".to_string()
        } else {
            format!("is not a known key here; allowed: {}", allowed.join(", "))
        };
        if let Some(c) = closest(&field, &allowed) {
            m.push_str(&format!(" (did you mean '{c}'?)"));
        }
        return (key, m);
    }
    if let Some(rest) = message.strip_prefix("missing field ") {
        return (ticked(rest).unwrap_or(key), "is required".into());
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = message.strip_prefix(prefix) {
            if let Some((found, expected)) = rest.rsplit_once(", expected ") {
                return (
                    key,
                    format!("expected {}, found {found}", type_in_words(expected)),
                );
            }
        }
    }
    // A syntax error: the line says where, and the key of that line, if any, what.
    (key, message.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_scenes_parse() {
        for (name, src) in SHIPPED {
            let s = Scene::parse(src, name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(&s.name, name);
        }
    }

    #[test]
    fn derived_values_match_spec() {
        let d = Scene::default_scene().derived();
        assert!((d.edge - 27.01e-3).abs() < 0.01e-3);
        assert!((d.dx - 4.501e-3).abs() < 0.001e-3);
        assert!((d.density - 1.1884).abs() < 1e-4);
        assert!((d.internal_energy - 210_372.0).abs() / 210_372.0 < 1e-4);
        assert!((d.sound_speed - 343.2).abs() < 0.1);
        assert!((d.particle_mass - 1.084e-7).abs() < 0.001e-7);
    }

    #[test]
    fn unknown_key_names_line_and_key() {
        let src = "name = \"x\"\n[gas]\npresure = 1.0\n";
        let e = Scene::parse(src, "s.toml").unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(e.to_string().contains("presure"), "{e}");
    }

    /// A small tank with a narrow tube: the outlet not given is the tube's, and the default
    /// outlet (10 mm, wider than this tank's half edge) is not what is checked.
    #[test]
    fn an_outlet_not_given_follows_the_tube_in_a_small_tank() {
        let src = "name = \"x\"\n[tank]\nvolume = 6.235e-6\n[tube]\nradius = 8.66e-3\n";
        let s = Scene::parse(src, "s.toml").unwrap();
        assert_eq!(s.tank.outlet_radius, 8.66e-3);
        let wide = "name = \"x\"\n[tank]\nvolume = 6.235e-6\n[tube]\nradius = 9.5e-3\n";
        let m = Scene::parse(wide, "s.toml").unwrap_err().to_string();
        assert!(
            m.contains("key 'tube.radius'") && m.contains("half the tank edge"),
            "{m}"
        );
    }

    #[test]
    fn end_time_out_of_range_names_key_and_range() {
        let e = |src: &str| Scene::parse(src, "s.toml").unwrap_err().to_string();
        let m = e("name = \"x\"\n[run]\nsteps = 100\nend_time = 1.0e-3\n");
        assert!(
            m.starts_with("s.toml:4: key 'run.end_time': give run.steps or run.end_time, not both"),
            "{m}"
        );
        let m = e("name = \"x\"\n[run]\nend_time = -1.0\n");
        assert!(
            m.starts_with("s.toml:3: key 'run.end_time': value -1 is out of range"),
            "{m}"
        );
        let m = e("name = \"x\"\n[run]\ndt = 1.0e-9\nend_time = 10.0\n");
        assert!(
            m.starts_with("s.toml:4: key 'run.end_time': value 10 s needs 1.000e10 steps"),
            "{m}"
        );
    }

    #[test]
    fn tube_gas_and_formulation_are_checked_against_their_neighbours() {
        let src = "name = \"x\"\n[gas]\npressure = 1.0e5\n[tube]\ngas_pressure = 2.0e5\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(m.starts_with("s.toml:5: key 'tube.gas_pressure': value 200000 is out of range; allowed 0 to 100000 Pa"), "{m}");
        let src = "name = \"x\"\n[tube]\ngas_pressure = 1.0e3\nmesh_file = \"t.obj\"\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(
            m.contains("'tube.gas_pressure'") && m.contains("tube.mesh_file"),
            "{m}"
        );
        let src = "name = \"x\"\n[sph]\nformulation = \"multiphase\"\ndensity = \"summation\"\nsmoothing = \"variable\"\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(
            m.starts_with("s.toml:3: key 'sph.formulation'") && m.contains("fixed"),
            "{m}"
        );
        let src = "name = \"x\"\n[sph]\nformulation = \"multiphase\"\nconductivity = 0.5\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(
            m.contains("'sph.formulation'") && m.contains("conductivity = 0"),
            "{m}"
        );
        let src = "name = \"x\"\n[sph]\nformulation = \"volume\"\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(m.contains("standard") && m.contains("multiphase"), "{m}");
        // The volume cap: multiphase only, from 1 (the lattice's volume) to inf (no cap).
        let mp = "name = \"x\"\n[sph]\nformulation = \"multiphase\"\n";
        for (cap, ok) in [("0.5", false), ("nan", false), ("1.0", true), ("inf", true)] {
            let src = format!("{mp}volume_cap = {cap}\n");
            match Scene::parse(&src, "s.toml") {
                Ok(sc) => assert!(ok, "{cap} accepted: {:?}", sc.sph.volume_cap),
                Err(e) => {
                    let m = e.to_string();
                    assert!(!ok, "{cap} refused: {m}");
                    assert!(
                        m.starts_with("s.toml:4: key 'sph.volume_cap'") && m.contains("1 to inf"),
                        "{m}"
                    );
                }
            }
        }
        let src = "name = \"x\"\n[sph]\nvolume_cap = 3.0\n";
        let m = Scene::parse(src, "s.toml").unwrap_err().to_string();
        assert!(
            m.starts_with("s.toml:3: key 'sph.volume_cap'") && m.contains("multiphase"),
            "{m}"
        );
    }

    /// Film self-contact: a gap from 0 (off) to the tube's radius, for the bundled deformable
    /// models only, given once; it reaches the structure model as its option.
    #[test]
    fn film_self_contact_is_checked_and_passed_to_the_model() {
        for (gap, ok) in [
            ("-1e-3", false),
            ("0.02", false),
            ("0.0", true),
            ("1.5e-3", true),
        ] {
            let src = format!("name = \"x\"\n[film]\nself_contact = {gap}\n");
            match Scene::parse(&src, "s.toml") {
                Ok(sc) => {
                    assert!(ok, "{gap} accepted");
                    let b = crate::build::build(&sc).unwrap();
                    let opts = b.structure.unwrap().options;
                    let passed = opts.iter().any(|o| o.starts_with("self_contact="));
                    assert_eq!(passed, sc.film.self_contact > 0.0, "{opts:?}");
                }
                Err(e) => {
                    let m = e.to_string();
                    assert!(!ok, "{gap} refused: {m}");
                    assert!(
                        m.starts_with("s.toml:3: key 'film.self_contact'") && m.contains("0.01 m"),
                        "{m}"
                    );
                }
            }
        }
        let rigid = "name = \"x\"\n[film]\nself_contact = 1e-3\n[structure]\nmodel = \"rigid\"\n";
        let m = Scene::parse(rigid, "s.toml").unwrap_err().to_string();
        assert!(
            m.contains("'film.self_contact'") && m.contains("deformable"),
            "{m}"
        );
        let twice = "name = \"x\"\n[film]\nself_contact = 1e-3\n[structure]\noptions = [\"self_contact=2e-3\"]\n";
        let m = Scene::parse(twice, "s.toml").unwrap_err().to_string();
        assert!(
            m.contains("'film.self_contact'") && m.contains("set it once"),
            "{m}"
        );
    }

    /// Gas in the tube: lattice sites inside the cylinder at least dx/2 from the film, sharing
    /// the tube's gas mass p_t V_t/(R T); the estimates reduce to the evacuated ones at p_t = 0
    /// and to p0 at p_t = p0.
    #[test]
    fn tube_gas_fills_the_cylinder_with_its_mass() {
        let mut scene = Scene::default_scene();
        let n_tank = 216;
        let empty = crate::build::build(&scene).unwrap();
        assert_eq!(empty.fluid.particles.len(), n_tank);
        scene.tube.gas_pressure = 1e3;
        let b = crate::build::build(&scene).unwrap();
        let tube = &b.fluid.particles[n_tank..];
        assert!(!tube.is_empty());
        let (r, l, dx) = (scene.tube.radius, scene.tube.length, b.derived.dx);
        for p in tube {
            let [x, y, z] = p.position;
            assert!(
                (x * x + y * y).sqrt() <= r - 0.5 * dx + 1e-12 && z > 0.0 && z <= l - 0.5 * dx,
                "{p:?}"
            );
        }
        let g = &scene.gas;
        let mass: f64 = tube.iter().map(|p| p.mass).sum();
        let expect = 1e3 / (g.gas_constant * g.temperature) * b.tube_volume;
        assert!((mass - expect).abs() < 1e-12 * expect, "{mass} vs {expect}");
        assert!(tube
            .iter()
            .all(|p| p.internal_energy == b.derived.internal_energy));
        assert_eq!(
            (empty.p_adiabatic, empty.p_isothermal),
            crate::build::estimates(g.pressure, scene.tank.volume, 0.0, b.tube_volume, g.kappa)
        );
        let (pa, pi) = crate::build::estimates(1e5, 2e-5, 1e5, 1.8e-5, 1.4);
        assert!(
            (pa - 1e5).abs() < 1e-9 && (pi - 1e5).abs() < 1e-9,
            "{pa} {pi}"
        );
        assert!(b.p_isothermal > empty.p_isothermal && b.p_adiabatic > empty.p_adiabatic);
    }

    #[test]
    fn out_of_range_names_key_and_range() {
        let src = "name = \"x\"\n[gas]\npressure = -5.0\n";
        let e = Scene::parse(src, "s.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml:3: key 'gas.pressure': value -5 is out of range; allowed > 0 and ≤ 1000000000 Pa"
        );
    }
}
