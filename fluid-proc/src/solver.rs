//! The time integration of the gas over one coupling step: classical RK4 (the paper) or
//! kick–drift–kick leapfrog, sub-cycled when the fluid's stable step is below the coupling step.
//!
//! The coupler's penalty forces f_i (computed from the states at t_n, one set per step) are
//! applied as an impulse at the start of the coupling step, not as a constant acceleration:
//!
//! ```text
//! v_i ← v_i + f_i Δt / m_i          (the whole coupling step Δt, once, before any sub-step)
//! then integrate the SPH rates alone over [t_n, t_n + Δt) (RK4 or leapfrog, sub-cycled).
//! ```
//!
//! Why: for the penalty oscillator (ω = √(ε/m), ε = 7000 N/m, m = 1.08·10⁻⁷ kg, ω Δt ≈ 0.25 at
//! Δt = 1 µs) a force F(x_n) held as a constant acceleration gives the update
//! x ← x + v Δt + ½ F Δt²/m, v ← v + F Δt/m, whose map has determinant 1 + ½ (ω Δt)² > 1:
//! every contact step adds ≈ 3 % of the contact energy (≈ 50 % per bounce), which the paper
//! scene measured as both participants gaining energy from the contact. Kick-then-drift is
//! symplectic Euler for the penalty oscillator (determinant 1): the energy error stays bounded,
//! O(ω Δt), and no energy is pumped. The impulse is still exactly f_i Δt.
//!
//! The external work is the kinetic energy the kick adds, exactly:
//! `W += Σ f_i·v_i Δt + |f_i Δt|² / (2 m_i)` (v_i before the kick), so ΔE_gas = W holds to the
//! integrator's own (conservative) error. After a kick the rates are re-evaluated at the kicked
//! velocities (∇·v, the energy equation and viscosity depend on v) before integrating.
//!
//! After every sub-step the [`WallGuard`] reflects elastically any particle that crossed a
//! wall surface (counted in `RunState::wall_reflections`); the rates are then re-evaluated.

use crate::evaluate::{evaluate, Workspace};
use crate::physics::Physics;
use crate::setup::{FluidSetup, Integrator, ViscositySwitch};
use crate::state::{Eval, Stage};
use crate::wall_guard::WallGuard;
use protocol::geometry::Aabb;
use serde::{Deserialize, Serialize};

/// Everything that changes during a run (a checkpoint is this, encoded).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    pub step: u64,
    pub time: f64,
    pub cur: Stage,
    /// The evaluation at `cur` (RK4: k1 of the next step; leapfrog: the last kick's rates).
    pub eval: Eval,
    pub external_work: f64,
    pub external_force: [f64; 3],
    pub substeps: u32,
    /// Elastic reflections at the wall surfaces so far ([`WallGuard`]).
    pub wall_reflections: u64,
    /// Coupling steps taken again with more sub-steps so far.
    pub retried_steps: u64,
}

/// The continuity density of a particle never falls below this fraction of m_i Σ_j W_ij (its
/// kernel sum; the summation density of its neighbourhood). Integrated as ln ρ it stays
/// positive, but a particle whose continuity density has drifted far below its
/// neighbourhood's runs away: its pressure term p_i/ρ_i² pushes it from its neighbours, which
/// lowers ρ_i further (seen at the film, where the contact holds it beside them). Half: below
/// what a particle at a free surface or at the film (half its kernel empty) has, so a sound
/// flow never meets it; it acts only on that runaway. Mass, momentum and the energy equation
/// are untouched (the pressure of that one particle is raised).
pub const DENSITY_FLOOR: f64 = 0.5;

/// The coupler's collision response for particles whose path crossed the film: particle
/// `ids[k]` is set to `positions[k]`, `velocities[k]` and gains `heat[k]` (see
/// [`Solver::set_states`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Collisions<'a> {
    pub ids: &'a [u32],
    pub positions: &'a [[f64; 3]],
    pub velocities: &'a [[f64; 3]],
    /// Specific internal energy gained [J/kg].
    pub heat: &'a [f64],
}

/// The SPH solver: constants, run state, scratch and the thread pool.
pub struct Solver {
    pub phys: Physics,
    pub run: RunState,
    pub dt: f64,
    pub max_substeps: u32,
    pub domain: Option<Aabb>,
    pub tracked: Option<usize>,
    /// Entropy function A0 = p/ρ^κ of each particle at the start.
    pub entropy0: Vec<f64>,
    pub ws: Workspace,
    /// No-penetration guard of the fixed walls.
    pub guard: WallGuard,
    pool: Option<rayon::ThreadPool>,
    tmp: Stage,
    tmp_eval: Eval,
    sum: Stage,
    x_prev: Vec<[f64; 3]>,
    /// The state at the start of the step (taken again with more sub-steps if it fails).
    saved: Stage,
    saved_eval: Eval,
    /// Tests: attempts of a step to fail after their first sub-step.
    #[cfg(test)]
    inject_failures: u32,
}

/// With `threads = 0` (automatic) a scene with fewer fluid particles than this runs serially:
/// waking the second thread for each pass costs more than the pass gains. Measured here
/// (`SPH_ONLY=threads cargo bench -p fluid-proc --bench sph`, wall per evaluation, 2 threads /
/// 1): periodic boxes of 216 / 343 / 512 / 1000 particles 1.32 / 1.18 / 0.87 / 0.94, the paper
/// scene (216 fluid, 784 walls) 1.20 per RK4 step. The results are the same bits either way.
pub const AUTO_SERIAL_BELOW: usize = 500;

/// True if a setup runs its physics on one thread: `threads = 1`, or automatic (0) below
/// [`AUTO_SERIAL_BELOW`] fluid particles.
pub fn runs_serially(setup: &FluidSetup) -> bool {
    match setup.scheme.threads {
        0 => setup.particles.len() < AUTO_SERIAL_BELOW,
        t => t == 1,
    }
}

impl Solver {
    /// Builds the solver from a validated setup and evaluates the initial state.
    pub fn new(setup: &FluidSetup) -> Result<Solver, String> {
        let mut phys = Physics::new(setup);
        let n = setup.particles.len();
        let threads = match setup.scheme.threads {
            0 if runs_serially(setup) => {
                phys.plan.push(format!(
                    "threads: automatic → 1 ({n} fluid particles, below {AUTO_SERIAL_BELOW}: a second thread costs more than it gains)"
                ));
                1
            }
            t => t,
        };
        let pool = match threads {
            1 => None,
            t => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(if t == 0 { 0 } else { t as usize })
                    .build()
                    .map_err(|e| format!("cannot start the thread pool: {e}"))?,
            ),
        };
        let alpha0 = match setup.scheme.viscosity.switch {
            ViscositySwitch::MorrisMonaghan { alpha_min, .. } => alpha_min,
            _ => setup.scheme.viscosity.alpha,
        };
        let mut cur = Stage::default();
        for (i, p) in setup.particles.iter().enumerate() {
            cur.x.push(p.position);
            cur.v.push(p.velocity);
            cur.e.push(p.internal_energy);
            cur.rho.push(p.density);
            cur.alpha.push(alpha0);
            cur.h.push(phys.h_of(i, p.density));
        }
        let mut ws = Workspace::default();
        if let Some(m) = &setup.mesh {
            ws.mesh_nodes = m.positions.clone();
        }
        let mut eval = Eval::default();
        evaluate(&phys, pool.as_ref(), &mut ws, &mut cur, &mut eval)
            .map_err(|m| format!("initial state: {m}"))?;
        let entropy0 = (0..n)
            .map(|i| phys.pressure(cur.rho[i], cur.e[i]) / cur.rho[i].powf(phys.kappa))
            .collect();
        let run = RunState {
            step: 0,
            time: 0.0,
            cur,
            eval,
            external_work: 0.0,
            external_force: [0.0; 3],
            substeps: 1,
            wall_reflections: 0,
            retried_steps: 0,
        };
        let mut s = Solver {
            phys,
            run,
            dt: setup.dt,
            max_substeps: setup.max_substeps,
            domain: setup.domain,
            tracked: setup.tracked.first().map(|&t| t as usize),
            entropy0,
            ws,
            guard: WallGuard::new(&setup.walls, &setup.openings),
            pool,
            tmp: Stage::default(),
            tmp_eval: Eval::default(),
            sum: Stage::default(),
            x_prev: Vec::with_capacity(n),
            saved: Stage::default(),
            saved_eval: Eval::default(),
            #[cfg(test)]
            inject_failures: 0,
        };
        s.run.substeps = s.substeps_for(&[], &[]).unwrap_or(u32::MAX);
        Ok(s)
    }

    /// Sub-steps needed for the coupling step with the given forces.
    pub fn substeps_for(&self, ids: &[u32], forces: &[[f64; 3]]) -> Result<u32, String> {
        let mut dt_stable = self.run.eval.dt_stable;
        for (&id, f) in ids.iter().zip(forces) {
            let i = id as usize;
            let m = self.phys.mass[i];
            let a0 = self.run.eval.acc[i];
            let a = [a0[0] + f[0] / m, a0[1] + f[1] / m, a0[2] + f[2] / m];
            let an = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if an > 0.0 {
                dt_stable = dt_stable.min(self.phys.courant * (self.run.cur.h[i] / an).sqrt());
            }
        }
        let n = (self.dt / dt_stable).ceil();
        if !(n <= self.max_substeps as f64) {
            return Err(format!(
                "stable step {dt_stable:.3e} s needs {n} sub-steps of the coupling step {:.3e} s, more than max_substeps = {}",
                self.dt, self.max_substeps
            ));
        }
        Ok((n as u32).max(1))
    }

    /// One evaluation (density + force pass) at the current state, replacing the cached one
    /// (benchmarks; the state itself is unchanged apart from summation ρ and h).
    pub fn reevaluate(&mut self) -> Result<(), String> {
        evaluate(
            &self.phys,
            self.pool.as_ref(),
            &mut self.ws,
            &mut self.run.cur,
            &mut self.run.eval,
        )
    }

    /// Re-evaluates the rates at the current state (after the state was edited, e.g. velocities
    /// set by a relaxation) and resets the step counter and the external work.
    pub fn restart(&mut self) -> Result<(), String> {
        evaluate(
            &self.phys,
            self.pool.as_ref(),
            &mut self.ws,
            &mut self.run.cur,
            &mut self.run.eval,
        )?;
        self.run.step = 0;
        self.run.time = 0.0;
        self.run.external_work = 0.0;
        Ok(())
    }

    /// Stable step of the fluid alone at the current state [s].
    pub fn stable_dt(&self) -> f64 {
        self.run.eval.dt_stable
    }

    /// Integrates one coupling step [t_n, t_n + dt): the penalty forces' impulse f_i dt is
    /// given at the start ([`Solver::kick`]), then the gas's own rates are integrated.
    pub fn advance(&mut self, ids: &[u32], forces: &[[f64; 3]]) -> Result<(), String> {
        self.advance_with(&Collisions::default(), ids, forces)
    }

    /// [`Solver::advance`] after the coupler's collision response `set` (positions and
    /// velocities of the particles it returned to the gas side, [`Solver::set_states`]).
    pub fn advance_with(
        &mut self,
        set: &Collisions<'_>,
        ids: &[u32],
        forces: &[[f64; 3]],
    ) -> Result<(), String> {
        let moved = self.set_states(set);
        // The sub-step count is chosen at the pre-kick state with the penalty acceleration
        // included (as if it acted over the step): a conservative bound on the step.
        let mut nsub = self.substeps_for(ids, forces)?;
        if self.kick(ids, forces) | moved {
            evaluate(
                &self.phys,
                self.pool.as_ref(),
                &mut self.ws,
                &mut self.run.cur,
                &mut self.run.eval,
            )
            .map_err(|m| format!("after the penalty kick: {m}"))?;
        }
        // A step whose rates outgrow the step within it (a stage or sub-step with ρ ≤ 0, e < 0,
        // a NaN or a particle out of the domain) is taken again from its start with twice the
        // sub-steps, up to max_substeps: a function of the state alone (same bits every run),
        // and a step that succeeds the first time is untouched.
        self.saved.copy_from(&self.run.cur);
        self.saved_eval.copy_from(&self.run.eval);
        let reflections = self.run.wall_reflections;
        let first = nsub;
        loop {
            match self.substeps(nsub) {
                Ok(()) => break,
                Err(_) if nsub < self.max_substeps => {
                    self.run.cur.copy_from(&self.saved);
                    self.run.eval.copy_from(&self.saved_eval);
                    self.run.wall_reflections = reflections;
                    nsub = (2 * nsub).min(self.max_substeps);
                    self.run.retried_steps += 1;
                }
                Err(m) if nsub > first => {
                    return Err(format!(
                        "{m} (the step was taken again with up to {nsub} sub-steps = max_substeps)"
                    ))
                }
                Err(m) => return Err(m),
            }
        }
        self.run.substeps = nsub;
        self.run.step += 1;
        self.run.time = self.run.step as f64 * self.dt;
        Ok(())
    }

    /// `nsub` equal sub-steps of the coupling step from the current state.
    fn substeps(&mut self, nsub: u32) -> Result<(), String> {
        let dt = self.dt / nsub as f64;
        for _ in 0..nsub {
            self.x_prev.clear();
            self.x_prev.extend_from_slice(&self.run.cur.x);
            match self.phys.integrator {
                Integrator::Rk4 => self.rk4(dt)?,
                Integrator::Leapfrog => self.leapfrog(dt)?,
            }
            let c = &mut self.run.cur;
            let hits = self.guard.apply(&self.x_prev, &mut c.x, &mut c.v);
            if hits > 0 {
                self.run.wall_reflections += hits;
                evaluate(
                    &self.phys,
                    self.pool.as_ref(),
                    &mut self.ws,
                    &mut self.run.cur,
                    &mut self.run.eval,
                )
                .map_err(|m| format!("after a wall reflection: {m}"))?;
            }
            self.wrap_periodic();
            self.check()?;
            #[cfg(test)]
            if self.inject_failures > 0 {
                self.inject_failures -= 1;
                return Err("injected failure".into());
            }
        }
        Ok(())
    }

    /// Sets the state of the particles in `set` (the coupler's collision response): position and
    /// velocity replaced, the heat added to the internal energy; the energy this adds (kinetic
    /// and m·heat) counted as external work (the film's kinetic energy loses the rest). Returns
    /// whether any particle was set.
    pub fn set_states(&mut self, set: &Collisions<'_>) -> bool {
        let mut work = 0.0;
        for (((&id, x), v), &q) in set
            .ids
            .iter()
            .zip(set.positions)
            .zip(set.velocities)
            .zip(set.heat)
        {
            let i = id as usize;
            let m = self.phys.mass[i];
            let old = self.run.cur.v[i];
            let (e0, e1): (f64, f64) = (
                old.iter().map(|c| c * c).sum(),
                v.iter().map(|c| c * c).sum(),
            );
            work += 0.5 * m * (e1 - e0) + m * q;
            self.run.cur.e[i] += q;
            self.run.cur.x[i] = *x;
            self.run.cur.v[i] = *v;
        }
        self.run.external_work += work;
        !set.ids.is_empty()
    }

    /// The penalty impulse of one coupling step: v_i ← v_i + f_i dt / m_i for the particles in
    /// `ids`, with the external work W += f_i·v_i dt + |f_i dt|²/(2 m_i) (the kinetic energy
    /// added, exactly). Records the total force. Returns whether any velocity changed.
    fn kick(&mut self, ids: &[u32], forces: &[[f64; 3]]) -> bool {
        let dt = self.dt;
        let mut total = [0.0; 3];
        let mut work = 0.0;
        let mut kicked = false;
        for (&id, f) in ids.iter().zip(forces) {
            let i = id as usize;
            let m = self.phys.mass[i];
            let v = &mut self.run.cur.v[i];
            let mut imp2 = 0.0;
            for c in 0..3 {
                let j = f[c] * dt;
                work += j * v[c];
                imp2 += j * j;
                v[c] += j / m;
                total[c] += f[c];
            }
            work += imp2 / (2.0 * m);
            kicked |= imp2 > 0.0;
        }
        self.run.external_force = total;
        self.run.external_work += work;
        kicked
    }

    /// dst = base + c·k, k the rates of (`dst`, `ev`) (the stage state `dst` held when `ev` was
    /// evaluated; read before it is overwritten). The continuity density advances in ln ρ:
    /// ρ = ρ_base exp(c ρ̇/ρ_stage) (see [`Solver::rk4`]).
    fn combine(phys: &Physics, dst: &mut Stage, base: &Stage, c: f64, ev: &Eval) {
        let n = base.len();
        for i in 0..n {
            let vs = dst.v[i];
            let a = ev.acc[i];
            for k in 0..3 {
                dst.x[i][k] = base.x[i][k] + c * vs[k];
                dst.v[i][k] = base.v[i][k] + c * a[k];
            }
            dst.e[i] = base.e[i] + c * ev.dedt[i];
            if !phys.summation {
                let r = base.rho[i] * (c * ev.drhodt[i] / dst.rho[i]).exp();
                dst.rho[i] = r.max(DENSITY_FLOOR * phys.mass[i] * ev.number_density[i]);
            }
            dst.alpha[i] = base.alpha[i] + c * ev.dalphadt[i];
        }
    }

    /// sum += w·k for the stage state `st` and its rates `ev` (the density's as d ln ρ/dt).
    fn accumulate(sum: &mut Stage, w: f64, st: &Stage, ev: &Eval) {
        for i in 0..st.v.len() {
            let a = ev.acc[i];
            for k in 0..3 {
                sum.x[i][k] += w * st.v[i][k];
                sum.v[i][k] += w * a[k];
            }
            sum.e[i] += w * ev.dedt[i];
            sum.rho[i] += w * ev.drhodt[i] / st.rho[i];
            sum.alpha[i] += w * ev.dalphadt[i];
        }
    }

    fn rk4(&mut self, dt: f64) -> Result<(), String> {
        let n = self.run.cur.len();
        let cur = &mut self.run.cur;
        let sum = &mut self.sum;
        sum.x.clear();
        sum.x.resize(n, [0.0; 3]);
        sum.v.clear();
        sum.v.resize(n, [0.0; 3]);
        for b in [&mut sum.e, &mut sum.rho, &mut sum.alpha] {
            b.clear();
            b.resize(n, 0.0);
        }
        // k1
        Self::accumulate(sum, 1.0, cur, &self.run.eval);
        self.tmp.copy_from(cur);
        Self::combine(&self.phys, &mut self.tmp, cur, 0.5 * dt, &self.run.eval);
        for (stage, (w, c)) in [(2.0, 0.5), (2.0, 1.0), (1.0, 0.0)].into_iter().enumerate() {
            evaluate(
                &self.phys,
                self.pool.as_ref(),
                &mut self.ws,
                &mut self.tmp,
                &mut self.tmp_eval,
            )
            .map_err(|m| format!("RK4 stage {}: {m}", stage + 2))?;
            Self::accumulate(sum, w, &self.tmp, &self.tmp_eval);
            if c > 0.0 {
                // tmp = cur + c dt k (k from tmp itself: combine reads tmp.v before writing it).
                Self::combine(&self.phys, &mut self.tmp, cur, c * dt, &self.tmp_eval);
            }
        }
        let w = dt / 6.0;
        for i in 0..n {
            for k in 0..3 {
                cur.x[i][k] += w * sum.x[i][k];
                cur.v[i][k] += w * sum.v[i][k];
            }
            cur.e[i] += w * sum.e[i];
            if !self.phys.summation {
                let floor = DENSITY_FLOOR * self.phys.mass[i] * self.run.eval.number_density[i];
                cur.rho[i] = (cur.rho[i] * (w * sum.rho[i]).exp()).max(floor);
            }
            cur.alpha[i] += w * sum.alpha[i];
        }
        evaluate(
            &self.phys,
            self.pool.as_ref(),
            &mut self.ws,
            cur,
            &mut self.run.eval,
        )
    }

    fn leapfrog(&mut self, dt: f64) -> Result<(), String> {
        let n = self.run.cur.len();
        let cur = &mut self.run.cur;
        let half = 0.5 * dt;
        // Kick: tmp = state at n+½ (velocity, energy, density, α).
        self.tmp.copy_from(cur);
        let ev = &self.run.eval;
        for i in 0..n {
            for k in 0..3 {
                self.tmp.v[i][k] = cur.v[i][k] + half * ev.acc[i][k];
            }
            self.tmp.e[i] = cur.e[i] + half * ev.dedt[i];
            self.tmp.rho[i] = cur.rho[i] * (half * ev.drhodt[i] / cur.rho[i]).exp();
            self.tmp.alpha[i] = cur.alpha[i] + half * ev.dalphadt[i];
        }
        // Drift, and predict the rest at n+1 for the evaluation.
        for i in 0..n {
            for k in 0..3 {
                cur.x[i][k] += dt * self.tmp.v[i][k];
                cur.v[i][k] = self.tmp.v[i][k] + half * ev.acc[i][k];
            }
            cur.e[i] = self.tmp.e[i] + half * ev.dedt[i];
            if !self.phys.summation {
                let r = self.tmp.rho[i] * (half * ev.drhodt[i] / cur.rho[i]).exp();
                cur.rho[i] = r.max(DENSITY_FLOOR * self.phys.mass[i] * ev.number_density[i]);
            }
            cur.alpha[i] = self.tmp.alpha[i] + half * ev.dalphadt[i];
        }
        evaluate(
            &self.phys,
            self.pool.as_ref(),
            &mut self.ws,
            cur,
            &mut self.run.eval,
        )?;
        // Kick with the new rates.
        let ev = &self.run.eval;
        for i in 0..n {
            for k in 0..3 {
                cur.v[i][k] = self.tmp.v[i][k] + half * ev.acc[i][k];
            }
            cur.e[i] = self.tmp.e[i] + half * ev.dedt[i];
            if !self.phys.summation {
                let r = self.tmp.rho[i] * (half * ev.drhodt[i] / cur.rho[i]).exp();
                cur.rho[i] = r.max(DENSITY_FLOOR * self.phys.mass[i] * ev.number_density[i]);
            }
            cur.alpha[i] = self.tmp.alpha[i] + half * ev.dalphadt[i];
        }
        Ok(())
    }

    fn wrap_periodic(&mut self) {
        for axis in 0..3 {
            if let Some((lo, hi)) = self.phys.periodic[axis] {
                let len = hi - lo;
                for x in self.run.cur.x.iter_mut() {
                    if x[axis] < lo {
                        x[axis] += len;
                    } else if x[axis] >= hi {
                        x[axis] -= len;
                    }
                }
            }
        }
    }

    /// Stability guard on the current state: names the particle and the quantity.
    fn check(&self) -> Result<(), String> {
        let c = &self.run.cur;
        for i in 0..c.len() {
            let x = c.x[i];
            let v = c.v[i];
            if !x.iter().chain(v.iter()).all(|q| q.is_finite()) {
                return Err(format!(
                    "particle {i}: non-finite position {x:?} or velocity {v:?}"
                ));
            }
            if !(c.rho[i] > 0.0) || !c.rho[i].is_finite() {
                return Err(format!(
                    "particle {i}: density {:e} (must be > 0)",
                    c.rho[i]
                ));
            }
            if !(c.e[i] >= 0.0) || !c.e[i].is_finite() {
                return Err(format!(
                    "particle {i}: internal energy {:e} (must be ≥ 0)",
                    c.e[i]
                ));
            }
            if let Some(d) = &self.domain {
                if !d.contains(x) {
                    return Err(format!(
                        "particle {i} left the domain {:?}–{:?} at {x:?} (velocity {v:?}; {} wall \
                         reflection(s) so far)",
                        d.min, d.max, self.run.wall_reflections
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verification::scenes::paper_tank;

    fn bits(s: &Solver) -> Vec<u64> {
        let c = &s.run.cur;
        c.x.iter()
            .chain(&c.v)
            .flat_map(|p| p.map(f64::to_bits))
            .chain(c.e.iter().chain(&c.rho).map(|v| v.to_bits()))
            .collect()
    }

    /// A step that fails (here: two injected failures, each after a sub-step has changed the
    /// state) is taken again from its start with twice the sub-steps each time: the result is
    /// bit for bit that of the step taken with four times the sub-steps in the first place, and
    /// a failure with max_substeps already reached is reported.
    #[test]
    fn a_failed_step_is_taken_again_from_its_start_with_more_sub_steps() {
        let mut setup = paper_tank(Integrator::Rk4);
        // A coupling step of several sub-steps, and room to double them twice.
        setup.dt = 2e-6;
        setup.max_substeps = 64;
        let mut a = Solver::new(&setup).unwrap();
        let mut b = Solver::new(&setup).unwrap();
        let n0 = a.substeps_for(&[], &[]).unwrap();
        a.inject_failures = 2;
        a.advance(&[], &[]).unwrap();
        assert_eq!((a.run.retried_steps, a.run.substeps), (2, 4 * n0));
        // Both are reported with the state (the coupler's summary and history.csv show them).
        let d = crate::diagnostics::diagnostics(&a);
        assert_eq!((d.retried_steps, d.substeps), (2.0, (4 * n0) as f64));
        b.substeps(4 * n0).unwrap();
        assert_eq!(
            bits(&a),
            bits(&b),
            "the retried step is not the step with 4×{n0} sub-steps"
        );
        assert_eq!(a.run.wall_reflections, b.run.wall_reflections);

        let mut c = Solver::new(&setup).unwrap();
        c.max_substeps = n0;
        c.inject_failures = 1;
        let e = c.advance(&[], &[]).unwrap_err();
        assert!(e.contains("injected failure"), "{e}");
    }
}
