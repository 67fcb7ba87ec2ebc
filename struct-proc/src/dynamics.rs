//! Explicit central-difference dynamics with lumped mass (velocity-Verlet form), with the
//! coupler's penalty forces applied as an impulse at the start of each coupling step.
//!
//! A coupling step of size Δt with the coupler forces `f_ext` (computed at t_n, held for the
//! step) first kicks the free nodes, then integrates the film's own forces in sub-steps:
//!
//! ```text
//! v ← v + Δt f_ext / m                                  (once per coupling step)
//! then, each sub-step of size h, with f = f_int(x) + f_p(x) and damping −α m v:
//! v^{n+½} = (1 − αh/2) v^n + (h/2) f^n / m
//! x^{n+1} = x^n + h v^{n+½}
//! v^{n+1} = (v^{n+½} + (h/2) f^{n+1} / m) / (1 + αh/2)
//! ```
//!
//! The sub-step is the central-difference scheme with velocities also at whole steps (reported
//! to the coupler). Fixed nodes never move.
//!
//! Why a kick and not a constant acceleration: the penalty force is a stiff spring between a
//! fluid particle and the film, evaluated once per coupling step. Held as a constant
//! acceleration over the step (x gains ½ f Δt²/m) its update map has determinant
//! 1 + ½ (ω Δt)² > 1 and pumps energy into every contact; kick-then-drift is symplectic Euler
//! for it (determinant 1), with a bounded O(ω Δt) energy error. The impulse is still f_ext Δt.
//!
//! Energy book-keeping: `external_work += Σ f_ext·v Δt + |f_ext Δt|²/(2m)` (the kinetic energy
//! the kick adds, exactly, v before the kick), `pressure_work += Σ ½ (f_p^n + f_p^{n+1})·Δx`
//! (trapezoidal), and `damping_loss += h Σ α m |v^{n+½}|²`. In free undamped motion strain +
//! kinetic energy is conserved up to the O(h²) oscillation of the symplectic scheme.

use crate::film::{lumped_masses, ElementFields, FilmForces};
use crate::pressure::Pressure;
use crate::self_contact::SelfContact;
use crate::vec3::{add, dot, scale, V3};
use protocol::participant::Diagnostics;
use protocol::setup::PressureLoad;
use serde::{Deserialize, Serialize};

/// Default safety factor on the stable step: 0.9 for an elastic film; 0.1 with the
/// wrinkle/slack model. Each state's tangent is no stiffer than the elastic one, but elements
/// switching between taut and wrinkled act like a unilateral spring, and the explicit scheme
/// pumps energy into that chatter unless ω h is small; the gain falls as (ω h)². Measured: a
/// sheared, wrinkled square blows up at 0.7 × h_min/c (fixed step) and stays bounded at 0.5 ×;
/// the paper's tube (24 × 30, control-volume inflation from 100 kPa, 10 ms) gains 21 % energy
/// at 0.5 ×, 3.5 % at 0.35 × and 0.8 % at 0.25 × (strain + kinetic against pressure work); the
/// paper's scene at 5 × its pressure, the film hit by the gas, gains 0.25 % in 4 ms at 0.25 × and
/// 0.056 % at 0.1 ×. The option `safety=` overrides it.
pub fn safety_for(wrinkling: bool) -> f64 {
    if wrinkling {
        0.1
    } else {
        0.9
    }
}

/// The part of the state that is not derived from positions (what a checkpoint holds).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DynamicState {
    pub step: u64,
    pub time: f64,
    pub x: Vec<V3>,
    pub v: Vec<V3>,
    /// Coupler forces of the last step [N].
    pub f_ext: Vec<V3>,
    pub external_work: f64,
    pub pressure_work: f64,
    pub damping_loss: f64,
}

/// Explicit solver of a film model `M`.
#[derive(Debug, Clone)]
pub struct ExplicitSolver<M: FilmForces> {
    pub film: M,
    pub triangles: Vec<[u32; 3]>,
    pub x0: Vec<V3>,
    pub mass: Vec<f64>,
    /// 1/m for free nodes, 0 for fixed nodes.
    inv_mass: Vec<f64>,
    free: Vec<u32>,
    pub damping: f64,
    pub pressure: Pressure,
    pub state: DynamicState,
    f_int: Vec<V3>,
    f_p: Vec<V3>,
    dx: Vec<V3>,
    fields: ElementFields,
    /// Safety factor on the stable step when choosing sub-steps (0, 1] (see [`safety_for`]).
    pub safety: f64,
    /// Last pressure applied [Pa].
    pub last_pressure: f64,
    /// Film self-contact, if on ([`ExplicitSolver::enable_self_contact`]).
    pub self_contact: Option<SelfContact>,
}

impl<M: FilmForces> ExplicitSolver<M> {
    /// A solver at rest in the reference configuration `x0`.
    pub fn new(
        film: M,
        x0: Vec<V3>,
        triangles: Vec<[u32; 3]>,
        fixed: &[u32],
        density: f64,
        thickness: f64,
        damping: f64,
        load: PressureLoad,
    ) -> Result<ExplicitSolver<M>, String> {
        let n = x0.len();
        let mass = lumped_masses(&x0, &triangles, density, thickness);
        if let Some(i) = mass.iter().position(|&m| !(m > 0.0)) {
            return Err(format!("node {i} belongs to no triangle (zero mass)"));
        }
        let mut is_fixed = vec![false; n];
        for &f in fixed {
            is_fixed[f as usize] = true;
        }
        let inv_mass: Vec<f64> = (0..n)
            .map(|i| if is_fixed[i] { 0.0 } else { 1.0 / mass[i] })
            .collect();
        let free = (0..n as u32).filter(|&i| !is_fixed[i as usize]).collect();
        let pressure = Pressure::new(load, &triangles)?;
        let mut s = ExplicitSolver {
            film,
            pressure,
            mass,
            inv_mass,
            free,
            damping,
            state: DynamicState {
                x: x0.clone(),
                v: vec![[0.0; 3]; n],
                f_ext: vec![[0.0; 3]; n],
                ..Default::default()
            },
            f_int: vec![[0.0; 3]; n],
            f_p: vec![[0.0; 3]; n],
            dx: vec![[0.0; 3]; n],
            fields: ElementFields::default(),
            x0,
            triangles,
            safety: 0.9,
            last_pressure: 0.0,
            self_contact: None,
        };
        s.evaluate();
        Ok(s)
    }

    /// Turns film self-contact on with gap `gap` [m] (see [`crate::self_contact`]), its
    /// stiffness from the current sub-step (set [`ExplicitSolver::safety`] first) and the node
    /// masses; the sub-step never exceeds the current one after.
    pub fn enable_self_contact(&mut self, gap: f64) -> Result<(), String> {
        self.enable_self_contact_within(gap, f64::INFINITY)
    }

    /// [`ExplicitSolver::enable_self_contact`] for coupling steps of `dt`: where `dt` is shorter
    /// than the sub-step limit, the sub-step is `dt` and the stiffness follows it (k ∝ 1/h²,
    /// ω h ≤ ½ still). A coupling step that shrinks as the loads grow (the coupler's derived
    /// `run.dt` follows the gas's escape speed) so gives a contact as much stiffer as the loads
    /// are higher.
    pub fn enable_self_contact_within(&mut self, gap: f64, dt: f64) -> Result<(), String> {
        let h = (self.safety * self.film.stable_dt()).min(dt);
        self.self_contact = Some(SelfContact::new(
            gap,
            h,
            &self.mass,
            &self.state.x,
            &self.triangles,
        )?);
        self.evaluate();
        Ok(())
    }

    /// Recomputes the position-dependent forces (internal, self-contact and pressure).
    pub fn evaluate(&mut self) {
        let x = &self.state.x;
        self.film.compute(&self.x0, x, &mut self.f_int);
        if let Some(sc) = &mut self.self_contact {
            sc.add_forces(x, &self.triangles, &mut self.f_int);
        }
        self.last_pressure = self.pressure.forces(x, &self.triangles, &mut self.f_p);
    }

    /// Replaces the dynamic state (checkpoint restore) and re-derives the forces.
    pub fn set_state(&mut self, state: DynamicState) -> Result<(), String> {
        let n = self.x0.len();
        if state.x.len() != n || state.v.len() != n || state.f_ext.len() != n {
            return Err(format!(
                "state has {} positions, {} velocities, {} forces; the mesh has {n} nodes",
                state.x.len(),
                state.v.len(),
                state.f_ext.len()
            ));
        }
        self.state = state;
        self.evaluate();
        Ok(())
    }

    /// Number of equal sub-steps for a coupling step `dt` at the current state.
    pub fn substeps_for(&self, dt: f64) -> u32 {
        let mut h = self.safety * self.film.stable_dt();
        if let Some(sc) = &self.self_contact {
            h = h.min(sc.max_step());
        }
        ((dt / h).ceil().max(1.0)).min(u32::MAX as f64) as u32
    }

    /// Advances one coupling step `dt`: the impulse `f_ext dt` of the coupler forces (already
    /// stored in the state, see [`ExplicitSolver::kick`]), then `substeps` equal sub-steps of
    /// the film's own forces.
    pub fn advance(&mut self, dt: f64, substeps: u32) {
        self.kick(dt);
        let h = dt / substeps as f64;
        for _ in 0..substeps {
            self.substep(h);
        }
        self.state.step += 1;
        self.state.time += dt;
    }

    /// The impulse of the coupler forces over a coupling step `dt`: `v ← v + dt f_ext / m` on
    /// the free nodes, `external_work += f_ext·v dt + |f_ext dt|²/(2m)` (the kinetic energy
    /// added, exactly).
    pub fn kick(&mut self, dt: f64) {
        let st = &mut self.state;
        let mut w = 0.0;
        for &i in &self.free {
            let i = i as usize;
            let j = scale(st.f_ext[i], dt);
            w += dot(j, st.v[i]) + 0.5 * self.inv_mass[i] * dot(j, j);
            st.v[i] = add(st.v[i], scale(j, self.inv_mass[i]));
        }
        st.external_work += w;
    }

    /// One velocity-Verlet sub-step of size h under the film's internal and pressure forces
    /// (the coupler forces enter only through [`ExplicitSolver::kick`]).
    pub fn substep(&mut self, h: f64) {
        let alpha = self.damping;
        let (damp_open, damp_close) = (1.0 - 0.5 * alpha * h, 1.0 / (1.0 + 0.5 * alpha * h));
        let st = &mut self.state;
        let (mut w_p, mut loss) = (0.0, 0.0);
        for &i in &self.free {
            let i = i as usize;
            let f = add(self.f_int[i], self.f_p[i]);
            let v = add(
                scale(st.v[i], damp_open),
                scale(f, 0.5 * h * self.inv_mass[i]),
            );
            let d = scale(v, h);
            st.v[i] = v;
            self.dx[i] = d;
            st.x[i] = add(st.x[i], d);
            w_p += 0.5 * dot(self.f_p[i], d);
            loss += alpha * h * self.mass[i] * dot(v, v);
        }
        self.evaluate();
        let st = &mut self.state;
        for &i in &self.free {
            let i = i as usize;
            let f = add(self.f_int[i], self.f_p[i]);
            st.v[i] = scale(
                add(st.v[i], scale(f, 0.5 * h * self.inv_mass[i])),
                damp_close,
            );
            w_p += 0.5 * dot(self.f_p[i], self.dx[i]);
        }
        st.pressure_work += w_p;
        st.damping_loss += loss;
    }

    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.state
            .x
            .iter()
            .chain(&self.state.v)
            .all(|p| p.iter().all(|c| c.is_finite()))
    }

    pub fn kinetic_energy(&self) -> f64 {
        let mut k = 0.0;
        for (m, v) in self.mass.iter().zip(&self.state.v) {
            k += 0.5 * m * dot(*v, *v);
        }
        k
    }

    /// Internal + pressure force at node i (for tests and reactions).
    pub fn node_force(&self, i: usize) -> V3 {
        add(self.f_int[i], self.f_p[i])
    }

    /// Internal forces of the last evaluation.
    pub fn internal_forces(&self) -> &[V3] {
        &self.f_int
    }

    /// Residual `f_int + f_p + f_ext` on free nodes: max norm [N].
    pub fn residual_max(&self) -> f64 {
        let mut r = 0.0f64;
        for &i in &self.free {
            let i = i as usize;
            let f = add(add(self.f_int[i], self.f_p[i]), self.state.f_ext[i]);
            r = r.max(dot(f, f).sqrt());
        }
        r
    }

    /// Free (not fixed) nodes.
    pub fn free_nodes(&self) -> &[u32] {
        &self.free
    }

    /// Element output fields of the current state (buffer reused), and σ_max.
    pub fn fields(&mut self) -> (&ElementFields, f64) {
        let smax = self
            .film
            .element_fields(&self.x0, &self.state.x, &mut self.fields);
        (&self.fields, smax)
    }

    /// Diagnostics of the current state.
    pub fn diagnostics(&mut self) -> Diagnostics {
        let mut d = Diagnostics::default();
        let mut p = [0.0; 3];
        let mut fe = [0.0; 3];
        for i in 0..self.mass.len() {
            p = add(p, scale(self.state.v[i], self.mass[i]));
            fe = add(fe, self.state.f_ext[i]);
        }
        d.mass = self.mass.iter().sum();
        d.momentum = p;
        d.kinetic_energy = self.kinetic_energy();
        d.strain_energy = self.film.strain_energy();
        d.external_force = fe;
        d.external_work = self.state.external_work;
        d.pressure_work = self.state.pressure_work;
        d.damping_loss = self.state.damping_loss;
        let c = self.film.state_counts();
        d.taut = c[0] as f64;
        d.wrinkled = c[1] as f64;
        d.slack = c[2] as f64;
        d.enclosed_volume = self
            .pressure
            .enclosed_volume(&self.state.x, &self.triangles);
        d.stress_max = self.film.stress_max();
        if let Some(sc) = &self.self_contact {
            let st = sc.stats();
            // The contact potential counts with the strain energy: the energy balance closes.
            d.strain_energy += st.energy;
            d.self_contacts = st.active as f64;
            d.self_contact_closest = if st.active > 0 { st.closest } else { 0.0 };
        }
        d
    }
}
