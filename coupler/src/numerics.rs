//! Numerical parameters derived from a scene's physics.
//!
//! A scene states the device and the gas (pressure, temperature, gas, tank, tube, film); every
//! numerical parameter the run needs follows from those unless the scene gives it explicitly
//! (then the scene's value stands). Each derivation is a rule over the whole scene family of
//! `docs/physics.md` ("Numerics"), printed in the run plan with its reason:
//!
//! | key | rule |
//! |---|---|
//! | `tank.outlet_radius` | the tube's radius (the tube is glued over the outlet) |
//! | `tube.segments_around` | edges around ≈ [`EDGE_PER_SPACING`] × the particle spacing dx, at least [`MIN_SEGMENTS_AROUND`] |
//! | `tube.segments_along` | rings [`RING_PER_EDGE`] × that edge apart |
//! | `run.dt` | [`DT_MAX`], or less where a particle at the escape speed v_max = 2c₀/(κ−1) would travel more than [`TRAVEL_PER_STEP`] × min(dx, tube radius) per step |
//! | `run.steps` | the steps that reach [`END_TIME`] |
//! | `contact.penalty` | ε = μ (Ω/Δt)²/3, Ω = [`PENALTY_OMEGA_DT`], μ the reduced mass of a particle and the lightest film node (the band's stiffness peaks at 3ε) |
//! | `contact.offset` | 0: no penalty band, the collision response alone |
//! | `film.self_contact` | [`GAP_PER_CLEARANCE`] × the film's clearance at rest (the nearest node to a triangle not its own) |
//!
//! Why these: the collision response (`contact::collide`) keeps every particle on the gas side
//! whatever its speed, and accounts every joule: its impulse conserves momentum, and the
//! kinetic energy it takes from the normal motion (restitution `contact.restitution`, default
//! 0: a parcel of gas does not bounce off a wall, its velocity normal to the film becomes the
//! film's) is the particle's heat. The gas presses on the film through those impulses alone,
//! so no penalty band is needed (`contact.offset` = 0); a band δ > 0 given in the scene adds a
//! smooth penalty on the gas side, whose stiffness `contact.penalty` is derived for the accuracy
//! of the kick–drift oscillator: an impact through the band gains energy on average,
//! ≈ 6·10⁻⁶ of the particle's kinetic energy at Ω = ω Δt = 0.1, 1–5·10⁻⁴ at 0.3, up to
//! 1.4·10⁻² at 0.6 (over entry phases, 100 to 3000 m/s). The defaults were chosen over six
//! scenes spanning the family of `docs/physics.md` (the paper's scene; 5 bar; a 15 µm film; a
//! 4 mm tube; a 100 ml tank; helium), 10 ms each: with the band of half a spacing and elastic
//! impacts the helium tank drifts +3.3 % and the Joule expansion keeps 2.7 % of its energy as
//! particle motion (its pressure that much low); with no band and elastic impacts the gas keeps
//! its motion as well; with no band and parcels that stop at the film all six finish within
//! 8·10⁻⁴ of their energy. The step bound keeps a particle's travel per step well inside the
//! spacing and the tube, so that one response per step suffices almost always; the paper's
//! 1 µs is the largest step (its scene travels 0.38 dx per step at the escape speed).

use crate::contact::penalty_step;
use crate::scene::Scene;

/// Largest coupling step [s] (the paper's).
pub const DT_MAX: f64 = 1.0e-6;
/// Simulated time of a scene that gives neither `run.steps` nor `run.end_time` [s].
pub const END_TIME: f64 = 1.0e-2;
/// Largest travel per step at the escape speed, in units of min(dx, tube radius).
pub const TRAVEL_PER_STEP: f64 = 0.5;
/// ω Δt of the penalty oscillator (particle against the lightest film node).
pub const PENALTY_OMEGA_DT: f64 = 0.1;
/// Mesh edge around the tube in particle spacings (the paper's tube: 3.1 mm for 4.5 mm).
pub const EDGE_PER_SPACING: f64 = 0.7;
/// Ring spacing along the tube in edge lengths (near-equilateral staggered rings).
pub const RING_PER_EDGE: f64 = 0.8;
/// Fewest segments around a tube (a 12-gon holds 98.9 % of the circle's area).
pub const MIN_SEGMENTS_AROUND: u32 = 12;
/// Most segments around a generated tube (memory and the film's cost).
pub const MAX_SEGMENTS_AROUND: u32 = 256;
/// Self-contact gap as a fraction of the film's clearance at rest.
pub const GAP_PER_CLEARANCE: f64 = 0.5;

/// One derived parameter: its key, value and the reason, for the run plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivation {
    pub key: &'static str,
    pub value: String,
    pub reason: String,
}

impl std::fmt::Display for Derivation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} (derived: {})",
            self.key, self.value, self.reason
        )
    }
}

/// Which keys the scene file gives (the others are derived).
pub trait Given {
    fn has(&self, section: &str, key: &str) -> bool;
}

impl Given for toml::Table {
    fn has(&self, section: &str, key: &str) -> bool {
        self.get(section)
            .and_then(|s| s.as_table())
            .is_some_and(|t| t.contains_key(key))
    }
}

/// Segments around a tube of `radius` for particle spacing `dx`.
pub fn segments_around(radius: f64, dx: f64) -> u32 {
    let n = (2.0 * std::f64::consts::PI * radius / (EDGE_PER_SPACING * dx)).ceil();
    (n as u32).clamp(MIN_SEGMENTS_AROUND, MAX_SEGMENTS_AROUND)
}

/// Rings along a tube of `length` and `radius` with `around` segments.
pub fn segments_along(radius: f64, length: f64, around: u32) -> u32 {
    let edge = 2.0 * std::f64::consts::PI * radius / around as f64;
    ((length / (RING_PER_EDGE * edge)).ceil() as u32).max(1)
}

/// Coupling step for particle spacing `dx`, tube radius `radius` (∞ without a tube) and
/// escape speed `v_max`.
pub fn coupling_dt(dx: f64, radius: f64, v_max: f64) -> f64 {
    DT_MAX.min(TRAVEL_PER_STEP * dx.min(radius) / v_max)
}

/// Penalty constant for reduced mass `mu` at coupling step `dt`: the band's largest stiffness
/// is 3ε (`contact::search`, the band contact), so ε = μ (Ω/Δt)²/3 gives ω Δt = Ω there.
pub fn penalty(mu: f64, dt: f64) -> f64 {
    mu * (PENALTY_OMEGA_DT / dt).powi(2) / 3.0
}

/// Self-contact gap of a film whose clearance at rest is `clearance`.
pub fn self_contact_gap(clearance: f64) -> f64 {
    GAP_PER_CLEARANCE * clearance
}

/// Fills every numerical key `given` does not hold with its derived value; returns the
/// derivations in the order they were made (later rules use earlier results). An error names
/// the key (`section.key`, empty for the scene as a whole) and why.
pub fn resolve(
    scene: &mut Scene,
    given: &dyn Given,
) -> Result<Vec<Derivation>, (&'static str, String)> {
    let mut out = Vec::new();
    let d = scene.derived();
    let tube = scene.tube.enabled;
    let r = scene.tube.radius;
    if tube && !given.has("tank", "outlet_radius") {
        scene.tank.outlet_radius = r;
        out.push(Derivation {
            key: "tank.outlet_radius",
            value: format!("{r} m"),
            reason: "the tube's radius (the tube is glued over the outlet)".into(),
        });
    }
    let generated = tube && scene.tube.mesh_file.is_none();
    if generated && !given.has("tube", "segments_around") {
        let n = segments_around(r, d.dx);
        scene.tube.segments_around = n;
        out.push(Derivation {
            key: "tube.segments_around",
            value: n.to_string(),
            reason: format!(
                "edges of {:.3e} m around, ≈ {EDGE_PER_SPACING} × the particle spacing {:.3e} m (at least {MIN_SEGMENTS_AROUND}, at most {MAX_SEGMENTS_AROUND})",
                2.0 * std::f64::consts::PI * r / n as f64,
                d.dx
            ),
        });
    }
    if generated && !given.has("tube", "segments_along") {
        let n = segments_along(r, scene.tube.length, scene.tube.segments_around);
        scene.tube.segments_along = n;
        out.push(Derivation {
            key: "tube.segments_along",
            value: n.to_string(),
            reason: format!(
                "rings {:.3e} m apart, {RING_PER_EDGE} × the edge around",
                scene.tube.length / n as f64
            ),
        });
    }
    let v_max = penalty_step::escape_speed(d.sound_speed, scene.gas.kappa);
    if !given.has("run", "dt") {
        let reach = if tube { r } else { f64::INFINITY };
        let dt = coupling_dt(d.dx, reach, v_max);
        scene.run.dt = dt;
        out.push(Derivation {
            key: "run.dt",
            value: format!("{dt:.4e} s"),
            reason: if dt == DT_MAX {
                format!(
                    "the paper's step; a particle at the escape speed {v_max:.0} m/s travels {:.2} × min(dx, radius) in it (at most {TRAVEL_PER_STEP})",
                    v_max * dt / d.dx.min(reach)
                )
            } else {
                format!(
                    "a particle at the escape speed 2c₀/(κ−1) = {v_max:.0} m/s travels {TRAVEL_PER_STEP} × min(dx, radius) = {:.3e} m per step",
                    TRAVEL_PER_STEP * d.dx.min(reach)
                )
            },
        });
    }
    if !given.has("run", "steps") && !given.has("run", "end_time") {
        scene.run.end_time = Some(END_TIME);
    }
    if let Some(t) = scene.run.end_time {
        let n = crate::scene::steps_to_reach(t, scene.run.dt);
        if n > 1e9 {
            // The key the file gives is the one to change.
            return Err(if given.has("run", "end_time") {
                (
                    "run.end_time",
                    format!(
                        "value {t} s needs {n:.3e} steps of {:.3e} s; allowed at most 1e9 steps",
                        scene.run.dt
                    ),
                )
            } else {
                (
                    "run.dt",
                    format!(
                        "value {:e} s needs {n:.3e} steps to reach the default end time {t} s; allowed at most 1e9 steps (or give run.steps)",
                        scene.run.dt
                    ),
                )
            });
        }
        scene.run.steps = n as u64;
        out.push(Derivation {
            key: "run.steps",
            value: scene.run.steps.to_string(),
            reason: format!("the steps of {:.4e} s that reach {t:e} s", scene.run.dt),
        });
    }
    if !tube {
        return Ok(out);
    }
    let mesh = crate::build::tube_mesh(scene).map_err(|e| match &scene.tube.mesh_file {
        Some(_) => (
            "tube.mesh_file",
            e.strip_prefix("tube.mesh_file ").unwrap_or(&e).to_string(),
        ),
        None => ("", e),
    })?;
    if !given.has("contact", "penalty") {
        let f = &scene.film;
        let mu = penalty_step::mesh_reduced_mass(&mesh, f.thickness, f.density, d.particle_mass);
        let eps = penalty(mu, scene.run.dt);
        scene.contact.penalty = eps;
        out.push(Derivation {
            key: "contact.penalty",
            value: format!("{eps:.5e} N/m"),
            reason: format!(
                "ω Δt = {PENALTY_OMEGA_DT} at the band's stiffest (3ε) for the reduced mass μ = {mu:.3e} kg of a particle ({:.3e} kg) and the lightest film node",
                d.particle_mass
            ),
        });
    }
    if !given.has("contact", "offset") && scene.contact.model == crate::scene::ContactModelKey::Band
    {
        scene.contact.offset = 0.0;
        out.push(Derivation {
            key: "contact.offset",
            value: "0 m".into(),
            reason: "no penalty band: the collision response alone keeps the gas on its side and carries its load to the film".into(),
        });
    }
    let deformable = scene.structure.command.is_none() && scene.structure_model() != "rigid";
    let in_options = scene
        .structure
        .options
        .iter()
        .any(|o| o.trim_start().starts_with("self_contact"));
    if deformable && !in_options && !given.has("film", "self_contact") {
        let clearance =
            membrane::self_contact::SelfContact::clearance(&mesh.positions, &mesh.triangles);
        let gap = if clearance.is_finite() {
            self_contact_gap(clearance)
        } else {
            0.0
        };
        scene.film.self_contact = gap;
        out.push(Derivation {
            key: "film.self_contact",
            value: format!("{gap:.4e} m"),
            reason: format!(
                "{GAP_PER_CLEARANCE} × the film's clearance at rest {clearance:.4e} m (the nearest node to a triangle not its own)"
            ),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's tube: 3.1 mm edges for its 4.5 mm spacing (20 around), rings 2.5 mm apart
    /// (24 along its 58 mm), as the paper's mesh.
    #[test]
    fn the_mesh_follows_the_particle_spacing() {
        let dx = 27.01e-3 / 6.0;
        assert_eq!(segments_around(10e-3, dx), 20);
        assert_eq!(segments_along(10e-3, 58e-3, 20), 24);
        // A narrow tube keeps 12 segments; a wide one at a fine spacing is capped.
        assert_eq!(segments_around(3e-3, dx), MIN_SEGMENTS_AROUND);
        assert_eq!(segments_around(20e-3, 1e-4), MAX_SEGMENTS_AROUND);
        let e = 2.0 * std::f64::consts::PI * 10e-3 / 20.0;
        assert_eq!(
            segments_along(10e-3, 58e-3, 20),
            (58e-3 / (RING_PER_EDGE * e)).ceil() as u32
        );
    }

    /// Δt = min(1 µs, ½ min(dx, r)/v_max): the paper's step where the jet travels less.
    #[test]
    fn the_step_follows_the_escape_speed() {
        let dx = 4.5e-3;
        assert_eq!(coupling_dt(dx, 10e-3, 1716.0), DT_MAX);
        let dt = coupling_dt(dx, 3e-3, 3000.0);
        assert!((dt - 0.5 * 3e-3 / 3000.0).abs() < 1e-20, "{dt}");
        assert!((coupling_dt(dx, f64::INFINITY, 9000.0) - 0.5 * dx / 9000.0).abs() < 1e-20);
    }

    /// ε = μ (Ω/Δt)²/3: ω Δt = Ω at the band's stiffest, 3ε, for the reduced mass.
    #[test]
    fn the_penalty_follows_the_reduced_mass_and_the_step() {
        let (mu, dt) = (8.73e-8, 1e-6);
        let eps = penalty(mu, dt);
        assert!(((3.0 * eps / mu).sqrt() * dt - PENALTY_OMEGA_DT).abs() < 1e-12);
        assert!((eps - 291.0).abs() < 0.1, "{eps}");
        assert!((penalty(mu, 0.5e-6) - 4.0 * eps).abs() < 1e-9 * eps);
    }

    #[test]
    fn the_self_contact_gap_is_half_the_clearance() {
        assert_eq!(self_contact_gap(2e-3), GAP_PER_CLEARANCE * 2e-3);
    }

    /// A scene of physical inputs only gets no band and the collision response with parcels
    /// that stop at the film; a band the scene gives stands.
    #[test]
    fn no_band_unless_the_scene_gives_one() {
        let s = crate::scene::Scene::parse("name = \"x\"\n", "x.toml").unwrap();
        assert_eq!(s.contact.offset, 0.0);
        assert_eq!(s.contact.restitution, 0.0);
        let d = s
            .derivations
            .iter()
            .find(|d| d.key == "contact.offset")
            .unwrap();
        assert!(d.reason.contains("collision response"), "{d:?}");
        let s = crate::scene::Scene::parse("name = \"x\"\n[contact]\noffset = 1e-3\n", "x.toml")
            .unwrap();
        assert_eq!(s.contact.offset, 1e-3);
        assert!(s.derivations.iter().all(|d| d.key != "contact.offset"));
    }
}
