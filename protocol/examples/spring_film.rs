//! # `spring_film`: an external structure solver, written against the `protocol` crate only
//!
//! This is the template to copy when you want to swap your own structure solver into the
//! co-simulation. It uses nothing but the public API of `protocol` (plus `serde` for its
//! checkpoint): no `membrane`, no `coupler`. Everything the coupler expects from a structure
//! participant is here, commented, in one file.
//!
//! ```text
//! cargo build --release -p protocol --example spring_film     # → target/release/examples/spring_film
//! target/release/coupler run --structure target/release/examples/spring_film --steps 200
//! ```
//!
//! The coupler starts the program with `--prefix P` appended (the run's shared-memory prefix);
//! [`ParticipantOptions::from_env_args`] takes it out. Model options come from the scene
//! (`[structure] options = ["safety=0.8"]`), not from the command line.
//!
//! ## The model: a mass–spring film
//!
//! Every edge of the triangle mesh is a linear spring, every node a point mass.
//!
//! - **Lumped masses**: node `i` carries a third of the mass of every triangle around it,
//!   `m_i = Σ_T ρ t A_T / 3` (the total is the film's mass `ρ t A`).
//! - **Stiffness** of the spring on edge `e` of rest length `L_e`: every triangle `T` that
//!   shares the edge contributes `E t A_T / L_e²`, so `k_e = E t ΣA_e / L_e²` with `ΣA_e` the
//!   area of the (one or two) triangles on the edge. Why: a lattice of equilateral triangles
//!   with springs k has the in-plane Young's modulus `E₂D = 2k/√3` (and Poisson's ratio 1/3,
//!   whatever ν the scene gives). An interior edge has `ΣA_e = 2·(√3/4)L²`, hence
//!   `k = (√3/2) E t` and `E₂D = E t`: the film's membrane stiffness is reproduced exactly on
//!   an equilateral mesh, and approximately on a mesh of near-equilateral triangles.
//! - **Pre-tension** N [N/m] (isotropic, `StructureSetup::prestress`) becomes a spring
//!   pre-force `f0_e = (2/3) N ΣA_e / L_e`: the lattice's mean stress
//!   `(1/A) Σ_e f_e L_e t_e⊗t_e` is then `N I` (check on the equilateral lattice:
//!   `f0 = N L/√3`, three edge directions with `Σ t⊗t = (3/2) I` per node area `(√3/2) L²`).
//! - **Spring force** `T_e = k_e (ℓ_e − L_e) + f0_e` along the current edge. With the scene's
//!   wrinkle model on (`wrinkling = true`) springs carry tension only, `T_e = max(T_e, 0)`: a
//!   film cannot carry compression, it wrinkles (the spring analogue of the slack state).
//! - **Strain energy** `Σ_e ½ k_e δ_e² + f0_e δ_e` (δ = ℓ − L), or its minimum `−f0²/(2k)`
//!   while a tension-only spring is slack, so that the energy stays continuous.
//! - **Pressure load** (`PressureLoad::Constant`, the simplified airbag model): a follower
//!   load `−p a_T / 3` on each node of triangle T, with `a_T = ½ (x2 − x1) × (x3 − x1)` the
//!   area vector, which points into the gas (the mesh convention), so the gas pushes the film
//!   away from itself. (`ControlVolume` is refused: it needs the enclosed volume of an open
//!   tube, which this template does not compute.)
//! - **Damping**: mass-proportional, force `−α m v` (`StructureSetup::damping` = α).
//! - **Fixed nodes** (`TriMesh::fixed`, the ring glued to the tank outlet) never move.
//! - **Coupler forces** `StepInput::forces` (penalty contact, one per node, computed by the
//!   coupler at t_n) enter as one impulse at the start of the coupling step, `v ← v + Δt f/m`,
//!   as the bundled models do (README "Coupling"). The penalty is a stiff spring between a gas
//!   particle and the film evaluated once per step; held as a constant acceleration over the
//!   step its update map has determinant 1 + ½ (ωΔt)² and pumps energy into every contact,
//!   the kick is symplectic Euler for it (determinant 1).
//!
//! ## Time integration: impulse, then velocity Verlet with sub-steps
//!
//! After the kick, one sub-step of size h with the film's own force
//! `f = f_spring(x) + f_pressure(x)`:
//!
//! ```text
//! v^{n+½} = (1 − αh/2) v^n + (h/2) f^n / m
//! x^{n+1} = x^n + h v^{n+½}
//! v^{n+1} = (v^{n+½} + (h/2) f^{n+1} / m) / (1 + αh/2)
//! ```
//!
//! It is explicit, so it is stable only for `h < 2/ω_max`. The largest eigenfrequency is
//! bounded by Gershgorin's theorem on `M⁻¹K`: the tangent stiffness of a spring is
//! `k t⊗t + (T/ℓ)(I − t⊗t)`, whose norm is at most `k + max(T, 0)/ℓ`, and a node's row of K
//! holds it twice (diagonal and off-diagonal), so
//! `ω_max² ≤ max_i (2/m_i) Σ_{e∋i} (k_e + max(T_e, 0)/ℓ_e)` and `dt_stable = 2/ω_max`.
//! The coupling step is cut into `ceil(dt / (safety · dt_stable))` equal sub-steps; the bound
//! is re-evaluated every coupling step, because stretched springs get stiffer sideways.
//!
//! ## Energy book-keeping (reported in `Diagnostics`)
//!
//! - `strain_energy` (springs), `kinetic_energy` `Σ ½ m v²`;
//! - `external_work` `+= Σ_i (J_i · v_i + |J_i|²/(2 m_i))` for the impulse `J_i = Δt f_ext,i`
//!   (v before the kick): exactly the kinetic energy the kick adds;
//! - `pressure_work` `+= Σ_i ½ (f_p,i^n + f_p,i^{n+1}) · Δx_i` (trapezoidal rule);
//! - `damping_loss` `+= h Σ_i α m_i |v_i^{n+½}|²`.
//!
//! Without damping, `strain + kinetic − external_work − pressure_work` stays constant up to
//! the small, bounded oscillation of the symplectic scheme; the conformance suite checks it.
//!
//! ## Options (`[structure] options = ["key=value", …]` in the scene)
//!
//! - `safety` ∈ (0, 1], default 0.25: fraction of `dt_stable` a sub-step may use. Springs
//!   switching between taut and slack act like unilateral springs and the explicit scheme pumps
//!   energy into that chatter unless ω h is small: on the default scene the total energy drifts
//!   2.6 % over 10 000 steps at 0.9 and 0.11 % at 0.25 (the bundled membrane model with its
//!   wrinkle model uses 0.25 for the same reason);
//! - `substeps` ≥ 1, default 1: smallest number of sub-steps per coupling step;
//! - `max_substeps` ≥ 1, default 100 000: the step is refused (unstable) beyond this.
//!
//! Unknown keys are refused: a typo must not be ignored silently.

use protocol::codec;
use protocol::geometry::{Aabb, TriMesh};
use protocol::participant::{
    Diagnostics, Field, OutputFrame, Participant, ParticipantError, SetupReply, StateReport,
    StepInput,
};
use protocol::sdk::{main_exit_code, run_participant, usage_error, ParticipantOptions};
use protocol::setup::{PressureLoad, StructureSetup};
use protocol::Role;
use serde::{Deserialize, Serialize};
use std::process::ExitCode;

// ---------------------------------------------------------------------------------------------
// main: the whole process. The SDK does the protocol (handshake, setup, step loop, requests,
// shutdown, error reporting); we only hand it a `Participant`.
// ---------------------------------------------------------------------------------------------

fn main() -> ExitCode {
    // Takes `--prefix P` (required, given by the coupler) and `--idle-timeout-seconds S`
    // (optional) out of the arguments; `rest` is everything else.
    let (options, rest) = match ParticipantOptions::from_env_args() {
        Ok(v) => v,
        Err(e) => return usage_error(&e),
    };
    // This solver has no command-line options of its own (its options come with the setup).
    // Refuse anything else instead of ignoring it.
    if let Some(arg) = rest.first() {
        return usage_error(&format!(
            "unknown argument '{arg}'; spring_film takes its options from the scene: \
             [structure] options = [\"safety=0.8\", \"substeps=2\"]"
        ));
    }
    // Runs until the coupler says Shutdown (exit 0) or something fails (message on stderr,
    // exit 1; the coupler has been told through an `Up::Error` when it can still listen).
    main_exit_code(run_participant(SpringFilm::default(), &options))
}

// ---------------------------------------------------------------------------------------------
// Small vector helpers (the wire carries `[f64; 3]`; we compute on them directly).
// ---------------------------------------------------------------------------------------------

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// Area vector `½ (x2 − x1) × (x3 − x1)` of a triangle: its length is the area, its direction
/// the normal, which points into the gas for a mesh wound as the protocol prescribes.
fn area_vector(x: &[V3], t: [u32; 3]) -> V3 {
    let [a, b, c] = t.map(|v| x[v as usize]);
    scale(cross(sub(b, a), sub(c, a)), 0.5)
}

// ---------------------------------------------------------------------------------------------
// Options and validation. Every check names the field and the allowed range, because the
// message travels to the user of `coupler run` as it is.
// ---------------------------------------------------------------------------------------------

/// The model options of the scene (`key=value`).
#[derive(Debug, Clone, Copy)]
struct Options {
    safety: f64,
    min_substeps: u32,
    max_substeps: u32,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            safety: 0.25,
            min_substeps: 1,
            max_substeps: 100_000,
        }
    }
}

const OPTION_KEYS: [&str; 3] = ["safety", "substeps", "max_substeps"];

fn setup_error(message: String) -> ParticipantError {
    ParticipantError::Setup(message)
}

impl Options {
    fn parse(options: &[String]) -> Result<Options, ParticipantError> {
        let mut o = Options::default();
        for opt in options {
            let Some((key, value)) = opt.split_once('=') else {
                return Err(setup_error(format!(
                    "option {opt:?} is not of the form key=value (allowed keys: {})",
                    OPTION_KEYS.join(", ")
                )));
            };
            let (key, value) = (key.trim(), value.trim());
            let integer = |min: u32| -> Result<u32, ParticipantError> {
                match value.parse::<u32>() {
                    Ok(v) if v >= min => Ok(v),
                    _ => Err(setup_error(format!(
                        "option {key} = {value:?} out of range: an integer ≥ {min}"
                    ))),
                }
            };
            match key {
                "safety" => match value.parse::<f64>() {
                    Ok(v) if v > 0.0 && v <= 1.0 => o.safety = v,
                    _ => {
                        return Err(setup_error(format!(
                            "option safety = {value:?} out of range (0, 1]"
                        )))
                    }
                },
                "substeps" => o.min_substeps = integer(1)?,
                "max_substeps" => o.max_substeps = integer(1)?,
                _ => {
                    return Err(setup_error(format!(
                        "unknown option {key:?} for spring_film; allowed: {}",
                        OPTION_KEYS.join(", ")
                    )))
                }
            }
        }
        if o.min_substeps > o.max_substeps {
            return Err(setup_error(format!(
                "option substeps = {} exceeds max_substeps = {}",
                o.min_substeps, o.max_substeps
            )));
        }
        Ok(o)
    }
}

/// `Ok` if `value` is finite and `ok`; otherwise an error naming the field and the range.
fn check(ok: bool, field: &str, value: f64, range: &str) -> Result<(), ParticipantError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(setup_error(format!(
            "{field} = {value} out of range {range}"
        )))
    }
}

/// Checks the numbers of a setup (the mesh is checked while the springs are built).
fn validate(s: &StructureSetup) -> Result<(), ParticipantError> {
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
            check(true, "pressure_load.pressure", pressure, "(-∞, ∞) Pa")?
        }
        PressureLoad::ControlVolume { .. } => {
            return Err(setup_error(
                "pressure_load = control-volume is not supported by spring_film \
                 (allowed: none, constant); use struct-proc for it"
                    .into(),
            ))
        }
    }
    // Indices in range, finite coordinates, no repeated node in a triangle.
    s.mesh
        .validate()
        .map_err(|e| setup_error(format!("mesh: {e}")))
}

// ---------------------------------------------------------------------------------------------
// The spring network, built once from the undeformed mesh.
// ---------------------------------------------------------------------------------------------

/// One spring on a mesh edge.
#[derive(Debug, Clone, Copy)]
struct Spring {
    /// End nodes, `a < b`.
    a: u32,
    b: u32,
    /// Rest length L [m].
    rest: f64,
    /// Stiffness k = E t ΣA / L² [N/m].
    k: f64,
    /// Pre-force f0 = (2/3) N ΣA / L [N].
    f0: f64,
    /// ΣA: area of the triangles sharing the edge [m²].
    area: f64,
}

/// Builds one spring per edge and, per triangle, the indices of its three springs. Refuses a
/// mesh whose winding is inconsistent (an edge run in the same direction by its two
/// triangles) or that is not a surface (an edge shared by three or more triangles).
fn build_springs(
    x0: &[V3],
    triangles: &[[u32; 3]],
    young: f64,
    thickness: f64,
    prestress: f64,
) -> Result<(Vec<Spring>, Vec<[u32; 3]>), ParticipantError> {
    // (low node, high node, triangle, corner, runs low→high). Sorting groups each edge's
    // occurrences; the order is fixed, so the spring numbering is deterministic.
    let mut edges: Vec<(u32, u32, u32, u8, bool)> = Vec::with_capacity(3 * triangles.len());
    for (e, t) in triangles.iter().enumerate() {
        for c in 0..3 {
            let (p, q) = (t[c], t[(c + 1) % 3]);
            edges.push((p.min(q), p.max(q), e as u32, c as u8, p < q));
        }
    }
    edges.sort_unstable();
    let mut springs: Vec<Spring> = Vec::with_capacity(edges.len() / 2 + 1);
    let mut tri_springs = vec![[0u32; 3]; triangles.len()];
    let mut i = 0;
    while i < edges.len() {
        let (a, b) = (edges[i].0, edges[i].1);
        let mut j = i;
        while j < edges.len() && edges[j].0 == a && edges[j].1 == b {
            j += 1;
        }
        if j - i > 2 {
            return Err(setup_error(format!(
                "mesh: edge {a}-{b} is shared by {} triangles (not a surface)",
                j - i
            )));
        }
        if j - i == 2 && edges[i].4 == edges[i + 1].4 {
            return Err(setup_error(format!(
                "mesh: triangles {} and {} run their shared edge {a}-{b} in the same \
                 direction (inconsistent winding; wind every triangle counter-clockwise seen \
                 from the gas side)",
                edges[i].2,
                edges[i + 1].2
            )));
        }
        let rest = norm(sub(x0[b as usize], x0[a as usize]));
        let mut area = 0.0;
        for &(_, _, e, c, _) in &edges[i..j] {
            area += norm(area_vector(x0, triangles[e as usize]));
            tri_springs[e as usize][c as usize] = springs.len() as u32;
        }
        if !(rest > 0.0 && area > 0.0) {
            return Err(setup_error(format!(
                "mesh: edge {a}-{b} has length {rest} m and its triangles area {area} m² \
                 (degenerate element)"
            )));
        }
        springs.push(Spring {
            a,
            b,
            rest,
            k: young * thickness * area / (rest * rest),
            f0: 2.0 / 3.0 * prestress * area / rest,
            area,
        });
        i = j;
    }
    Ok((springs, tri_springs))
}

// ---------------------------------------------------------------------------------------------
// The solver state. Everything the step loop touches is allocated in `setup`, never in
// `advance` (the hot loop allocates nothing).
// ---------------------------------------------------------------------------------------------

/// The part of the state a checkpoint must carry (everything else is derived from the setup
/// and the positions).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Dynamic {
    step: u64,
    time: f64,
    x: Vec<V3>,
    v: Vec<V3>,
    /// Σ of the coupler's forces of the last step [N] (reported as the reaction).
    external_force: V3,
    external_work: f64,
    pressure_work: f64,
    damping_loss: f64,
}

/// A checkpoint: tagged, so that a checkpoint of another solver is refused with a message.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    solver: String,
    state: Dynamic,
}

const CHECKPOINT_TAG: &str = "spring_film/1";

/// The mass–spring film participant. `Default` is the state before `setup`.
#[derive(Debug, Default)]
struct SpringFilm {
    ready: bool,
    mesh: TriMesh,
    springs: Vec<Spring>,
    tri_springs: Vec<[u32; 3]>,
    tension_only: bool,
    thickness: f64,
    pressure: f64,
    damping: f64,
    options: Options,
    mass: Vec<f64>,
    /// 1/m for free nodes, 0 for fixed nodes (they never move).
    inv_mass: Vec<f64>,
    state: Dynamic,
    /// Coupler forces of the current step, applied as the impulse Δt f at its start [N].
    f_ext: Vec<V3>,
    /// Spring forces and pressure forces at the current positions [N].
    f_int: Vec<V3>,
    f_p: Vec<V3>,
    /// Spring tensions T at the current positions [N].
    tension: Vec<f64>,
    /// Displacements of the last sub-step (for the pressure work).
    dx: Vec<V3>,
    /// Σ_e 2 (k + max(T, 0)/ℓ) per node, for the stable-step bound.
    row: Vec<f64>,
    strain_energy: f64,
    /// Stable step of the current state [s].
    stable_dt: f64,
}

impl SpringFilm {
    /// Recomputes everything that depends on the positions only: spring tensions, spring and
    /// pressure forces, strain energy and the stable step.
    fn evaluate(&mut self) {
        let x = &self.state.x;
        for i in 0..x.len() {
            self.f_int[i] = [0.0; 3];
            self.f_p[i] = [0.0; 3];
            self.row[i] = 0.0;
        }
        let mut energy = 0.0;
        for (s, tension) in self.springs.iter().zip(self.tension.iter_mut()) {
            let (a, b) = (s.a as usize, s.b as usize);
            let d = sub(x[b], x[a]);
            let l = norm(d);
            let delta = l - s.rest;
            let mut t = s.k * delta + s.f0;
            if self.tension_only && t < 0.0 {
                // Slack: no force, energy at its minimum (continuous at the transition).
                t = 0.0;
                energy -= s.f0 * s.f0 / (2.0 * s.k);
            } else {
                energy += 0.5 * s.k * delta * delta + s.f0 * delta;
            }
            *tension = t;
            if l > 0.0 {
                // Tension pulls the two ends together: +T d/ℓ on a, −T d/ℓ on b.
                let f = scale(d, t / l);
                self.f_int[a] = add(self.f_int[a], f);
                self.f_int[b] = sub(self.f_int[b], f);
                let stiffness = 2.0 * (s.k + t.max(0.0) / l);
                self.row[a] += stiffness;
                self.row[b] += stiffness;
            } else {
                // Both ends on one point: the direction is undefined, the stiffness is not.
                self.row[a] += 2.0 * s.k;
                self.row[b] += 2.0 * s.k;
            }
        }
        self.strain_energy = energy;
        if self.pressure != 0.0 {
            // Follower load −p a_T / 3 on each node of every triangle.
            for t in &self.mesh.triangles {
                let f = scale(area_vector(x, *t), -self.pressure / 3.0);
                for &v in t {
                    self.f_p[v as usize] = add(self.f_p[v as usize], f);
                }
            }
        }
        // Gershgorin bound of ω² over the free nodes; dt_stable = 2/ω_max.
        let mut omega2 = 0.0f64;
        for (r, im) in self.row.iter().zip(&self.inv_mass) {
            omega2 = omega2.max(r * im);
        }
        self.stable_dt = if omega2 > 0.0 {
            2.0 / omega2.sqrt()
        } else {
            f64::INFINITY
        };
    }

    /// Sub-steps for a coupling step `dt` at the current state.
    fn substeps_for(&self, dt: f64) -> f64 {
        (dt / (self.options.safety * self.stable_dt))
            .ceil()
            .max(self.options.min_substeps as f64)
    }

    /// One velocity-Verlet sub-step of size `h` (see the module documentation).
    fn substep(&mut self, h: f64) {
        let alpha = self.damping;
        let open = 1.0 - 0.5 * alpha * h;
        let close = 1.0 / (1.0 + 0.5 * alpha * h);
        let (mut w_p, mut loss) = (0.0, 0.0);
        // Half kick with the forces at x^n, then drift.
        for i in 0..self.state.x.len() {
            let im = self.inv_mass[i];
            if im == 0.0 {
                continue; // fixed node
            }
            let f = add(self.f_int[i], self.f_p[i]);
            let v = add(scale(self.state.v[i], open), scale(f, 0.5 * h * im));
            let d = scale(v, h);
            self.state.v[i] = v;
            self.state.x[i] = add(self.state.x[i], d);
            self.dx[i] = d;
            w_p += 0.5 * dot(self.f_p[i], d);
            loss += alpha * h * self.mass[i] * dot(v, v);
        }
        // Forces at x^{n+1}, then the second half kick.
        self.evaluate();
        for i in 0..self.state.x.len() {
            let im = self.inv_mass[i];
            if im == 0.0 {
                continue;
            }
            let f = add(self.f_int[i], self.f_p[i]);
            self.state.v[i] = scale(add(self.state.v[i], scale(f, 0.5 * h * im)), close);
            w_p += 0.5 * dot(self.f_p[i], self.dx[i]);
        }
        self.state.pressure_work += w_p;
        self.state.damping_loss += loss;
    }

    /// Diagnostics of the current state (the coupler's energy audit and `history.csv`).
    fn diagnostics(&self) -> Diagnostics {
        let mut momentum = [0.0; 3];
        let mut kinetic = 0.0;
        for (m, v) in self.mass.iter().zip(&self.state.v) {
            momentum = add(momentum, scale(*v, *m));
            kinetic += 0.5 * m * dot(*v, *v);
        }
        // Wrinkle-state counts per triangle: taut = all three springs in tension, slack =
        // none, wrinkled = some.
        let mut counts = [0.0; 3];
        for ts in &self.tri_springs {
            let taut = ts
                .iter()
                .filter(|&&s| self.tension[s as usize] > 0.0)
                .count();
            counts[match taut {
                3 => 0,
                0 => 2,
                _ => 1,
            }] += 1.0;
        }
        // Equivalent membrane stress of a spring, σ = (3/2) T L / (ΣA t): the inverse of the
        // pre-tension rule above, exact for an isotropically stretched equilateral lattice.
        let stress_max = self
            .springs
            .iter()
            .zip(&self.tension)
            .map(|(s, t)| 1.5 * t * s.rest / (s.area * self.thickness))
            .fold(0.0f64, f64::max);
        Diagnostics {
            mass: self.mass.iter().sum(),
            momentum,
            kinetic_energy: kinetic,
            strain_energy: self.strain_energy,
            external_force: self.state.external_force,
            external_work: self.state.external_work,
            pressure_work: self.state.pressure_work,
            damping_loss: self.state.damping_loss,
            taut: counts[0],
            wrinkled: counts[1],
            slack: counts[2],
            stress_max,
            // Not computed by this template (they stay 0): enclosed_volume (needs the open
            // end capped), gas-side fields.
            ..Default::default()
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The participant: what the coupler calls, in this order (see `protocol::participant`):
// setup → report (step 0) → { advance(step n) → report (step n+1) }* → shutdown.
// output_frame / checkpoint may be asked for between steps; restore right after setup.
// ---------------------------------------------------------------------------------------------

impl Participant for SpringFilm {
    /// The structure role's setup type, decoded by the SDK from the coupler's bytes.
    type Setup = StructureSetup;

    fn role(&self) -> Role {
        Role::Structure
    }

    fn solver_name(&self) -> String {
        format!("spring_film example {}", env!("CARGO_PKG_VERSION"))
    }

    /// "checkpoint": `coupler run --checkpoint-every K` and `coupler resume` work with us;
    /// "output": we produce VTK fields on request.
    fn capabilities(&self) -> Vec<String> {
        vec!["checkpoint".into(), "output".into()]
    }

    fn setup(&mut self, setup: StructureSetup) -> Result<SetupReply, ParticipantError> {
        validate(&setup)?;
        let options = Options::parse(&setup.options)?;
        let m = setup.material;
        let x0 = setup.mesh.positions.clone();
        let n = x0.len();
        let (springs, tri_springs) = build_springs(
            &x0,
            &setup.mesh.triangles,
            m.young,
            m.thickness,
            setup.prestress,
        )?;
        // Lumped masses ρ t A / 3 per triangle corner.
        let mut mass = vec![0.0; n];
        for t in &setup.mesh.triangles {
            let share = m.density * m.thickness * norm(area_vector(&x0, *t)) / 3.0;
            for &v in t {
                mass[v as usize] += share;
            }
        }
        if let Some(i) = mass.iter().position(|&mi| mi <= 0.0) {
            return Err(setup_error(format!(
                "mesh: node {i} belongs to no triangle (it would have no mass)"
            )));
        }
        let mut inv_mass: Vec<f64> = mass.iter().map(|mi| 1.0 / mi).collect();
        for &f in &setup.mesh.fixed {
            inv_mass[f as usize] = 0.0;
        }
        if inv_mass.iter().all(|&im| im == 0.0) {
            return Err(setup_error(
                "mesh: every node is fixed; nothing can move".into(),
            ));
        }
        *self = SpringFilm {
            ready: true,
            tension: vec![0.0; springs.len()],
            springs,
            tri_springs,
            tension_only: setup.wrinkling,
            thickness: m.thickness,
            pressure: match setup.pressure_load {
                PressureLoad::Constant { pressure } => pressure,
                _ => 0.0,
            },
            damping: setup.damping,
            options,
            mass,
            inv_mass,
            state: Dynamic {
                x: x0,
                v: vec![[0.0; 3]; n],
                ..Default::default()
            },
            f_ext: vec![[0.0; 3]; n],
            f_int: vec![[0.0; 3]; n],
            f_p: vec![[0.0; 3]; n],
            dx: vec![[0.0; 3]; n],
            row: vec![0.0; n],
            strain_energy: 0.0,
            stable_dt: 0.0,
            mesh: setup.mesh,
        };
        self.evaluate();
        let substeps = self.substeps_for(setup.dt);
        let (k_min, k_max) = self
            .springs
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
                (lo.min(s.k), hi.max(s.k))
            });
        let plan = vec![
            format!(
                "spring_film: {n} nodes ({} fixed), {} triangles, {} springs with \
                 k = E t ΣA/L² in [{k_min:.3e}, {k_max:.3e}] N/m (Poisson's ratio of the \
                 lattice 1/3; scene ν = {} not used), {}",
                self.mesh.fixed.len(),
                self.mesh.triangles.len(),
                self.springs.len(),
                m.poisson,
                if self.tension_only {
                    "tension-only springs (wrinkle model on)"
                } else {
                    "springs carry compression (wrinkle model off)"
                }
            ),
            format!(
                "spring_film: stable dt = {:.4e} s (Gershgorin bound), coupling dt = {:.4e} s \
                 → {substeps} velocity-Verlet sub-step(s) (safety {}, re-checked every step)",
                self.stable_dt, setup.dt, self.options.safety
            ),
            format!(
                "spring_film: pre-tension {} N/m, pressure load {} Pa, damping α = {} 1/s",
                setup.prestress, self.pressure, self.damping
            ),
        ];
        Ok(SetupReply {
            points: n as u64,
            secondary: self.mesh.triangles.len() as u64,
            stable_dt: self.stable_dt,
            substeps: substeps.min(u32::MAX as f64) as u32,
            // We simulate the mesh we were given, unchanged (the coupler's contact search uses
            // the mesh of this reply).
            mesh: Some(self.mesh.clone()),
            plan,
            initial: self.diagnostics(),
        })
    }

    /// The state at the current time: every node, in mesh order (the structure reports all
    /// nodes; `report_box` is for the fluid). `out`'s buffers are reused from step to step.
    fn report(&mut self, _report_box: Option<&Aabb>, out: &mut StateReport) {
        out.clear();
        out.step = self.state.step;
        out.time = self.state.time;
        out.positions.extend_from_slice(&self.state.x);
        out.velocities.extend_from_slice(&self.state.v);
        out.diagnostics = self.diagnostics();
    }

    /// Integrates [t_n, t_{n+1}): the impulse of the coupler's forces, then the sub-steps. A bad input is an
    /// `Input` error, a blow-up an `Unstable` error: the SDK sends it to the coupler, which
    /// stops the run with our message.
    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        if !self.ready {
            return Err(ParticipantError::Other("advance() before setup()".into()));
        }
        let step = self.state.step;
        let bad = |message: String| ParticipantError::Input { step, message };
        let n = self.state.x.len();
        if input.forces.len() != n {
            return Err(bad(format!(
                "{} forces received, expected one per node ({n})",
                input.forces.len()
            )));
        }
        if !(input.dt > 0.0 && input.dt.is_finite()) {
            return Err(bad(format!("dt = {} out of range (0, ∞) s", input.dt)));
        }
        let mut total = [0.0; 3];
        for (i, f) in input.forces.iter().enumerate() {
            if f.iter().any(|c| !c.is_finite()) {
                return Err(bad(format!("the force on node {i} is not finite: {f:?}")));
            }
            self.f_ext[i] = *f;
            total = add(total, *f);
        }
        self.state.external_force = total;
        let substeps = self.substeps_for(input.dt);
        if substeps > self.options.max_substeps as f64 {
            return Err(ParticipantError::Unstable {
                step,
                message: format!(
                    "the film needs {substeps} sub-steps (stable dt {:.3e} s, coupling dt \
                     {:.3e} s), more than max_substeps = {}",
                    self.stable_dt, input.dt, self.options.max_substeps
                ),
            });
        }
        let substeps = substeps as u32;
        let h = input.dt / substeps as f64;
        // The impulse of the coupler forces, then the film's own dynamics.
        let mut w_ext = 0.0;
        for i in 0..n {
            let im = self.inv_mass[i];
            if im == 0.0 {
                continue; // fixed node
            }
            let j = scale(self.f_ext[i], input.dt);
            w_ext += dot(j, self.state.v[i]) + 0.5 * im * dot(j, j);
            self.state.v[i] = add(self.state.v[i], scale(j, im));
        }
        self.state.external_work += w_ext;
        for _ in 0..substeps {
            self.substep(h);
        }
        self.state.step += 1;
        self.state.time += input.dt;
        let finite = |p: &V3| p.iter().all(|c| c.is_finite());
        if !(self.state.x.iter().all(finite) && self.state.v.iter().all(finite)) {
            return Err(ParticipantError::Unstable {
                step,
                message: format!(
                    "non-finite node position or velocity after {substeps} sub-step(s) of \
                     {h:.3e} s"
                ),
            });
        }
        Ok(())
    }

    /// Fields for ParaView: per node velocity and displacement, per triangle the wrinkle state
    /// (0 taut, 1 wrinkled, 2 slack). Lengths: nodes (or triangles) × components.
    fn output_frame(&self) -> OutputFrame {
        let x0 = &self.mesh.positions;
        let flat = |v: &mut dyn Iterator<Item = V3>| v.flatten().collect::<Vec<f64>>();
        let displacement = flat(&mut self.state.x.iter().zip(x0).map(|(x, x0)| sub(*x, *x0)));
        let velocity = flat(&mut self.state.v.iter().copied());
        let state: Vec<f64> = self
            .tri_springs
            .iter()
            .map(|ts| {
                match ts
                    .iter()
                    .filter(|&&s| self.tension[s as usize] > 0.0)
                    .count()
                {
                    3 => 0.0,
                    0 => 2.0,
                    _ => 1.0,
                }
            })
            .collect();
        let field = |name: &str, components: u8, values: Vec<f64>| Field {
            name: name.into(),
            components,
            values,
        };
        OutputFrame {
            step: self.state.step,
            time: self.state.time,
            positions: self.state.x.clone(),
            fixed_points: Vec::new(),
            point_fields: vec![
                field("velocity", 3, velocity),
                field("displacement", 3, displacement),
            ],
            cell_fields: vec![field("wrinkle_state", 1, state)],
        }
    }

    /// The dynamic state through `protocol::codec` (the one serialisation of the project).
    fn checkpoint(&self) -> Option<Vec<u8>> {
        if !self.ready {
            return None;
        }
        codec::encode(&Checkpoint {
            solver: CHECKPOINT_TAG.into(),
            state: self.state.clone(),
        })
        .ok()
    }

    /// Called after `setup` with the same setup; afterwards the run continues bit-identically.
    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        if !self.ready {
            return Err(ParticipantError::Other("restore() before setup()".into()));
        }
        let c: Checkpoint = codec::decode(bytes)
            .map_err(|e| ParticipantError::Other(format!("bad checkpoint: {e}")))?;
        if c.solver != CHECKPOINT_TAG {
            return Err(ParticipantError::Other(format!(
                "the checkpoint was written by {:?}, not by {CHECKPOINT_TAG:?}",
                c.solver
            )));
        }
        let n = self.mesh.positions.len();
        if c.state.x.len() != n || c.state.v.len() != n {
            return Err(ParticipantError::Other(format!(
                "the checkpoint has {} positions and {} velocities, the mesh {n} nodes",
                c.state.x.len(),
                c.state.v.len()
            )));
        }
        self.state = c.state;
        self.evaluate();
        Ok(())
    }
}
