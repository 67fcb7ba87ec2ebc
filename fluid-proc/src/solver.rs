//! The time integration of the gas over one coupling step: classical RK4 (the paper) or
//! kick–drift–kick leapfrog, sub-cycled when the fluid's stable step is below the coupling step,
//! with the penalty forces f_i held constant (added as f_i/m_i to the acceleration).
//!
//! The external work is accumulated consistently with the integrator: RK4 weighs the stage
//! powers Σ f·v_k by dt·(1, 2, 2, 1)/6, leapfrog uses Σ f·v_{n+½} dt (= Σ f·Δx exactly).

use crate::evaluate::{evaluate, Workspace};
use crate::physics::Physics;
use crate::setup::{FluidSetup, Integrator, ViscositySwitch};
use crate::state::{Eval, Stage};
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
    pool: Option<rayon::ThreadPool>,
    tmp: Stage,
    tmp_eval: Eval,
    sum: Stage,
    ext_acc: Vec<[f64; 3]>,
}

impl Solver {
    /// Builds the solver from a validated setup and evaluates the initial state.
    pub fn new(setup: &FluidSetup) -> Result<Solver, String> {
        let phys = Physics::new(setup);
        let n = setup.particles.len();
        let pool = match setup.scheme.threads {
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
            pool,
            tmp: Stage::default(),
            tmp_eval: Eval::default(),
            sum: Stage::default(),
            ext_acc: vec![[0.0; 3]; n],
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

    /// Integrates one coupling step [t_n, t_n + dt) with the penalty forces held constant.
    pub fn advance(&mut self, ids: &[u32], forces: &[[f64; 3]]) -> Result<(), String> {
        let nsub = self.substeps_for(ids, forces)?;
        self.run.substeps = nsub;
        let n = self.run.cur.len();
        self.ext_acc.clear();
        self.ext_acc.resize(n, [0.0; 3]);
        let mut total = [0.0; 3];
        for (&id, f) in ids.iter().zip(forces) {
            let i = id as usize;
            let m = self.phys.mass[i];
            for c in 0..3 {
                self.ext_acc[i][c] += f[c] / m;
                total[c] += f[c];
            }
        }
        self.run.external_force = total;
        let dt = self.dt / nsub as f64;
        for _ in 0..nsub {
            match self.phys.integrator {
                Integrator::Rk4 => self.rk4(dt, ids, forces)?,
                Integrator::Leapfrog => self.leapfrog(dt, ids, forces)?,
            }
            self.wrap_periodic();
            self.check()?;
        }
        self.run.step += 1;
        self.run.time = self.run.step as f64 * self.dt;
        Ok(())
    }

    fn power(ids: &[u32], forces: &[[f64; 3]], v: &[[f64; 3]]) -> f64 {
        let mut p = 0.0;
        for (&id, f) in ids.iter().zip(forces) {
            let vi = v[id as usize];
            p += f[0] * vi[0] + f[1] * vi[1] + f[2] * vi[2];
        }
        p
    }

    /// dst = base + c·k, k the rates of (`src`, `ev`).
    fn combine(phys: &Physics, ext: &[[f64; 3]], dst: &mut Stage, base: &Stage, c: f64, ev: &Eval) {
        let n = base.len();
        for i in 0..n {
            let vs = dst.v[i];
            let a = ev.acc[i];
            let f = ext[i];
            for k in 0..3 {
                dst.x[i][k] = base.x[i][k] + c * vs[k];
                dst.v[i][k] = base.v[i][k] + c * (a[k] + f[k]);
            }
            dst.e[i] = base.e[i] + c * ev.dedt[i];
            if !phys.summation {
                dst.rho[i] = base.rho[i] + c * ev.drhodt[i];
            }
            dst.alpha[i] = base.alpha[i] + c * ev.dalphadt[i];
        }
    }

    /// sum += w·k.
    fn accumulate(ext: &[[f64; 3]], sum: &mut Stage, w: f64, v: &[[f64; 3]], ev: &Eval) {
        for i in 0..v.len() {
            let a = ev.acc[i];
            let f = ext[i];
            for k in 0..3 {
                sum.x[i][k] += w * v[i][k];
                sum.v[i][k] += w * (a[k] + f[k]);
            }
            sum.e[i] += w * ev.dedt[i];
            sum.rho[i] += w * ev.drhodt[i];
            sum.alpha[i] += w * ev.dalphadt[i];
        }
    }

    fn rk4(&mut self, dt: f64, ids: &[u32], forces: &[[f64; 3]]) -> Result<(), String> {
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
        let ext = &self.ext_acc;
        let mut work = 0.0;
        // k1
        Self::accumulate(ext, sum, 1.0, &cur.v, &self.run.eval);
        work += Self::power(ids, forces, &cur.v);
        self.tmp.copy_from(cur);
        Self::combine(
            &self.phys,
            ext,
            &mut self.tmp,
            cur,
            0.5 * dt,
            &self.run.eval,
        );
        for (stage, (w, c)) in [(2.0, 0.5), (2.0, 1.0), (1.0, 0.0)].into_iter().enumerate() {
            evaluate(
                &self.phys,
                self.pool.as_ref(),
                &mut self.ws,
                &mut self.tmp,
                &mut self.tmp_eval,
            )
            .map_err(|m| format!("RK4 stage {}: {m}", stage + 2))?;
            Self::accumulate(ext, sum, w, &self.tmp.v, &self.tmp_eval);
            work += w * Self::power(ids, forces, &self.tmp.v);
            if c > 0.0 {
                // tmp = cur + c dt k (k from tmp itself: combine reads tmp.v before writing it).
                Self::combine(&self.phys, ext, &mut self.tmp, cur, c * dt, &self.tmp_eval);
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
                cur.rho[i] += w * sum.rho[i];
            }
            cur.alpha[i] += w * sum.alpha[i];
        }
        self.run.external_work += w * work;
        evaluate(
            &self.phys,
            self.pool.as_ref(),
            &mut self.ws,
            cur,
            &mut self.run.eval,
        )
    }

    fn leapfrog(&mut self, dt: f64, ids: &[u32], forces: &[[f64; 3]]) -> Result<(), String> {
        let n = self.run.cur.len();
        let cur = &mut self.run.cur;
        let ext = &self.ext_acc;
        let half = 0.5 * dt;
        // Kick: tmp = state at n+½ (velocity, energy, density, α).
        self.tmp.copy_from(cur);
        let ev = &self.run.eval;
        for i in 0..n {
            for k in 0..3 {
                self.tmp.v[i][k] = cur.v[i][k] + half * (ev.acc[i][k] + ext[i][k]);
            }
            self.tmp.e[i] = cur.e[i] + half * ev.dedt[i];
            self.tmp.rho[i] = cur.rho[i] + half * ev.drhodt[i];
            self.tmp.alpha[i] = cur.alpha[i] + half * ev.dalphadt[i];
        }
        self.run.external_work += dt * Self::power(ids, forces, &self.tmp.v);
        // Drift, and predict the rest at n+1 for the evaluation.
        for i in 0..n {
            for k in 0..3 {
                cur.x[i][k] += dt * self.tmp.v[i][k];
                cur.v[i][k] = self.tmp.v[i][k] + half * (ev.acc[i][k] + ext[i][k]);
            }
            cur.e[i] = self.tmp.e[i] + half * ev.dedt[i];
            if !self.phys.summation {
                cur.rho[i] = self.tmp.rho[i] + half * ev.drhodt[i];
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
                cur.v[i][k] = self.tmp.v[i][k] + half * (ev.acc[i][k] + ext[i][k]);
            }
            cur.e[i] = self.tmp.e[i] + half * ev.dedt[i];
            if !self.phys.summation {
                cur.rho[i] = self.tmp.rho[i] + half * ev.drhodt[i];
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
                        "particle {i} left the domain {:?}–{:?} at {x:?}",
                        d.min, d.max
                    ));
                }
            }
        }
        Ok(())
    }
}
