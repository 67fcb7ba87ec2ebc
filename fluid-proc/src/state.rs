//! The integrated state of the gas and the results of one evaluation of the SPH equations.
//! Both are serialisable: a checkpoint is these two plus the step counter, which is all a
//! restored run needs to continue with the same bits.

use serde::{Deserialize, Serialize};

/// The state variables of the fluid particles at one (sub)stage, index order = setup order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
    /// Specific internal energy e.
    pub e: Vec<f64>,
    /// Density: integrated (continuity) or the last summation result.
    pub rho: Vec<f64>,
    /// Morris–Monaghan viscosity coefficient α_i (constant otherwise).
    pub alpha: Vec<f64>,
    /// Smoothing length: fixed, or the last converged h_i = η (m_i/ρ_i)^(1/d).
    pub h: Vec<f64>,
}

impl Stage {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Copies `other` into `self` without reallocating once the sizes match.
    pub fn copy_from(&mut self, other: &Stage) {
        self.x.clone_from(&other.x);
        self.v.clone_from(&other.v);
        self.e.clone_from(&other.e);
        self.rho.clone_from(&other.rho);
        self.alpha.clone_from(&other.alpha);
        self.h.clone_from(&other.h);
    }
}

/// Time derivatives and derived fields from one evaluation at a [`Stage`].
/// `acc` is the internal (pressure + viscosity) acceleration; the penalty force f_i/m_i is added
/// by the integrator, so an evaluation does not depend on the coupler's forces.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    pub acc: Vec<[f64; 3]>,
    pub dedt: Vec<f64>,
    pub drhodt: Vec<f64>,
    pub dalphadt: Vec<f64>,
    /// Pressure p = (κ − 1) ρ e.
    pub p: Vec<f64>,
    /// Number density Σ_j W_ij (fluid, wall and ghost neighbours, self included).
    pub number_density: Vec<f64>,
    /// Neighbours within the kernel support (self excluded).
    pub neighbours: Vec<u32>,
    /// Grad-h factor Ω_i (1 for fixed h).
    pub omega: Vec<f64>,
    /// Largest stable step from the signal-velocity and force criteria (internal forces).
    pub dt_stable: f64,
    /// Per-particle max signal velocity (for the external-force criterion the integrator adds).
    pub vsig: Vec<f64>,
}

impl Eval {
    /// Copies `other` into `self` without reallocating once the sizes match.
    pub fn copy_from(&mut self, other: &Eval) {
        // Destructured: a new field cannot be forgotten here.
        let Eval {
            acc,
            dedt,
            drhodt,
            dalphadt,
            p,
            number_density,
            neighbours,
            omega,
            dt_stable,
            vsig,
        } = other;
        self.acc.clone_from(acc);
        self.dedt.clone_from(dedt);
        self.drhodt.clone_from(drhodt);
        self.dalphadt.clone_from(dalphadt);
        self.p.clone_from(p);
        self.number_density.clone_from(number_density);
        self.neighbours.clone_from(neighbours);
        self.omega.clone_from(omega);
        self.dt_stable = *dt_stable;
        self.vsig.clone_from(vsig);
    }

    pub fn resize(&mut self, n: usize) {
        self.acc.resize(n, [0.0; 3]);
        self.dedt.resize(n, 0.0);
        self.drhodt.resize(n, 0.0);
        self.dalphadt.resize(n, 0.0);
        self.p.resize(n, 0.0);
        self.number_density.resize(n, 0.0);
        self.neighbours.resize(n, 0);
        self.omega.resize(n, 1.0);
        self.vsig.resize(n, 0.0);
    }
}
