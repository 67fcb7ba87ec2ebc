//! The fixed part of a run, derived once from a validated [`FluidSetup`]: kernel, gas, scheme
//! switches, particle masses, and the wall particles that can matter (docs/physics.md, "Tank walls").

use crate::grid::Grid;
use crate::kernel::{Kernel, SUPPORT};
use crate::setup::*;

/// Scheme and constant data used by every evaluation.
#[derive(Debug, Clone)]
pub struct Physics {
    pub dim: u8,
    pub kernel: Kernel,
    pub kappa: f64,
    pub gas_constant: f64,
    /// Some(h): fixed smoothing length (paper); None: variable h with η.
    pub fixed_h: Option<f64>,
    pub eta: f64,
    /// Density by summation (always with variable h).
    pub summation: bool,
    pub integrator: Integrator,
    pub viscosity: Viscosity,
    pub energy_equation: bool,
    pub courant: f64,
    pub mirror: bool,
    /// Volume-weighted pair sums ([`Formulation::Multiphase`]).
    pub multiphase: bool,
    /// Largest volume a particle counts with in the multiphase sums [m^d] (infinite: none).
    pub volume_cap: f64,
    pub mass: Vec<f64>,
    pub walls: Vec<WallParticle>,
    /// V_w = m_w/ρ_w: the wall particle's share of volume (fixed; its effective mass in the
    /// sums is ρ_w(extrapolated)·V_w).
    pub wall_volume: Vec<f64>,
    /// Walls that take part, sorted by layer (inner first), then by index.
    pub wall_used: Vec<u32>,
    /// For each entry of `wall_used`: its inner-layer neighbours (wall index, V_k W(r, h_ref))
    /// in CSR form, `wall_inner_start[u]..wall_inner_start[u+1]`.
    pub wall_inner_start: Vec<u32>,
    pub wall_inner: Vec<(u32, f64)>,
    /// Reference smoothing length of each wall particle: fixed h, or η V_w^(1/d).
    pub wall_h_ref: Vec<f64>,
    pub periodic: [Option<(f64, f64)>; 3],
    pub triangles: Vec<[u32; 3]>,
    pub mesh_nodes: usize,
    /// Lines for the run plan.
    pub plan: Vec<String>,
}

impl Physics {
    /// Builds the run constants; `setup` must have been validated.
    pub fn new(s: &FluidSetup) -> Physics {
        let dim = s.dim;
        let kernel = Kernel::new(s.scheme.kernel, dim);
        let mut plan = Vec::new();
        let (fixed_h, eta) = match s.scheme.smoothing {
            SmoothingLength::Fixed { h } => (Some(h), 0.0),
            SmoothingLength::Variable { eta } => (None, eta),
        };
        let summation = fixed_h.is_none() || s.scheme.density == DensityMode::Summation;
        if fixed_h.is_none() && s.scheme.density == DensityMode::Continuity {
            plan.push(
                "variable h: density by summation (grad-h), continuity setting ignored".into(),
            );
        }
        if !s.scheme.energy_equation {
            plan.push("isothermal: energy equation off".into());
        }
        if s.scheme.viscosity.alpha == 0.0 {
            plan.push("artificial viscosity off".into());
        }
        let mass = s.particles.iter().map(|p| p.mass).collect();
        let wall_volume: Vec<f64> = s.walls.iter().map(|w| w.mass / w.density).collect();

        // Wall layers beyond the kernel support of any fluid particle are dropped: layer k lies
        // at depth (k − ½)·s behind the wall surface (s the wall lattice spacing V^(1/d)),
        // and a fluid particle cannot come closer to it than that.
        let mut layer_used = [true; 256];
        if s.walls.is_empty() {
            plan.push("no walls: wall pass off".into());
        } else if let Some(h) = fixed_h {
            let max_layer = s.walls.iter().map(|w| w.layer).max().unwrap_or(1);
            for layer in 1..=max_layer {
                let mut spacing = f64::INFINITY;
                for (w, v) in s.walls.iter().zip(&wall_volume) {
                    if w.layer == layer {
                        spacing = spacing.min(v.powf(1.0 / dim as f64));
                    }
                }
                if !spacing.is_finite() {
                    continue;
                }
                let depth = (layer as f64 - 0.5) * spacing;
                if depth >= SUPPORT * h {
                    layer_used[layer as usize] = false;
                    plan.push(format!(
                        "wall layer {layer} skipped: beyond kernel support (depth {:.3} dx ≥ 2h = {:.3} dx)",
                        depth / spacing,
                        SUPPORT * h / spacing
                    ));
                }
            }
        } else {
            plan.push("variable h: all wall layers kept".into());
        }
        let mut wall_used: Vec<u32> = (0..s.walls.len() as u32)
            .filter(|&w| layer_used[s.walls[w as usize].layer as usize])
            .collect();
        wall_used.sort_by_key(|&w| (s.walls[w as usize].layer, w));

        // Static inner-neighbour lists for the outer layers (walls never move).
        let wall_h_ref: Vec<f64> = wall_volume
            .iter()
            .map(|v| fixed_h.unwrap_or(eta * v.powf(1.0 / dim as f64)))
            .collect();
        let mut wall_inner_start = vec![0u32];
        let mut wall_inner = Vec::new();
        if !wall_used.is_empty() {
            let h_ref: Vec<f64> = wall_used
                .iter()
                .map(|&w| fixed_h.unwrap_or(eta * wall_volume[w as usize].powf(1.0 / dim as f64)))
                .collect();
            let rmax = SUPPORT * h_ref.iter().cloned().fold(0.0, f64::max);
            let pos: Vec<[f64; 3]> = wall_used
                .iter()
                .map(|&w| s.walls[w as usize].position)
                .collect();
            let mut grid = Grid::default();
            grid.build(&pos, rmax);
            for (u, &w) in wall_used.iter().enumerate() {
                let wp = &s.walls[w as usize];
                if wp.layer > 1 {
                    let h = h_ref[u];
                    let mut list: Vec<(u32, f64)> = Vec::new();
                    grid.for_each_row(wp.position, |range| {
                        for slot in range {
                            let k = wall_used[grid.order[slot] as usize];
                            let wk = &s.walls[k as usize];
                            if wk.layer >= wp.layer {
                                continue;
                            }
                            let r = dist(wp.position, wk.position);
                            if r < SUPPORT * h {
                                list.push((k, wall_volume[k as usize] * kernel.w(r, h)));
                            }
                        }
                    });
                    list.sort_by_key(|e| e.0);
                    wall_inner.extend_from_slice(&list);
                }
                wall_inner_start.push(wall_inner.len() as u32);
            }
            plan.push(format!(
                "wall particles: {} of {} in use (far ones skipped each evaluation)",
                wall_used.len(),
                s.walls.len()
            ));
        }
        let mirror = s.scheme.membrane_boundary == MembraneBoundary::Mirror;
        let (triangles, mesh_nodes) = match (&s.mesh, mirror) {
            (Some(m), true) => (m.triangles.clone(), m.positions.len()),
            _ => (Vec::new(), 0),
        };
        if mirror {
            plan.push(format!(
                "membrane boundary: mirror particles across {} triangles",
                triangles.len()
            ));
        }
        if s.periodic.iter().any(|p| p.is_some()) {
            plan.push("periodic boundaries by image particles".into());
        }
        if let Some(h) = fixed_h {
            plan.push(if mirror && s.mesh.is_some() {
                "pair lists: built at every evaluation (the mirror particles search the fluid grid at the current positions)".into()
            } else {
                format!(
                    "pair lists: kept across evaluations, built again when a particle has moved {:.3e} m (half the skin of {} h)",
                    0.5 * crate::evaluate::LIST_SKIN * h,
                    crate::evaluate::LIST_SKIN
                )
            });
        }
        let multiphase = s.scheme.formulation.is_multiphase();
        let mut volume_cap = f64::INFINITY;
        if let Formulation::Multiphase { volume_cap: cap } = s.scheme.formulation {
            let lo = s
                .particles
                .iter()
                .fold(f64::INFINITY, |v, p| v.min(p.mass / p.density));
            volume_cap = cap * lo;
            if volume_cap.is_finite() {
                let above = s
                    .particles
                    .iter()
                    .filter(|p| p.mass / p.density > volume_cap)
                    .count();
                plan.push(format!(
                    "multiphase volume cap: a particle counts with at most {volume_cap:.3e} m^{dim} in the sums ({cap} × the smallest initial particle volume; {above} start above it)"
                ));
            }
        }
        if multiphase {
            let (lo, hi) = s
                .particles
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
                    (lo.min(p.mass), hi.max(p.mass))
                });
            plan.push(format!(
                "multiphase formulation: neighbours weighted by volume m/ρ (particle masses {lo:.3e}–{hi:.3e} kg, ratio {:.3e}); scalar pair loop",
                hi / lo
            ));
        }
        Physics {
            dim,
            kernel,
            kappa: s.gas.kappa,
            gas_constant: s.gas.gas_constant,
            fixed_h,
            eta,
            summation,
            integrator: s.scheme.integrator,
            viscosity: s.scheme.viscosity,
            energy_equation: s.scheme.energy_equation,
            courant: s.scheme.courant,
            mirror,
            multiphase,
            volume_cap,
            mass,
            walls: s.walls.clone(),
            wall_volume,
            wall_used,
            wall_inner_start,
            wall_inner,
            wall_h_ref,
            periodic: s.periodic,
            triangles,
            mesh_nodes,
            plan,
        }
    }

    /// h_i = η (m_i/ρ_i)^(1/d) (or the fixed h).
    pub fn h_of(&self, i: usize, rho: f64) -> f64 {
        match self.fixed_h {
            Some(h) => h,
            None => self.eta * (self.mass[i] / rho).powf(1.0 / self.dim as f64),
        }
    }

    /// Pressure of the ideal gas p = (κ − 1) ρ e.
    #[inline(always)]
    pub fn pressure(&self, rho: f64, e: f64) -> f64 {
        (self.kappa - 1.0) * rho * e
    }
}

#[inline(always)]
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}
