//! Slip condition at the fixed wall particles by Shepard extrapolation (docs/physics.md, "Tank walls").
//!
//! For every wall particle R that a fluid particle can reach, from its fluid neighbours L
//! (weights V_L W(r_RL, h_L), V_L = m_L/ρ_L) and, for the outer layers, from the already known
//! inner-layer walls K (weights V_K W(r_RK, h_ref)):
//!
//!   v_R = Σ w [v − n (v·n)] / Σ w        (zero normal velocity, mirrored tangential one)
//!   p_R = Σ w p / Σ w,   ρ_R = Σ w ρ / Σ w
//!
//! Layers are processed inner first, so the outer ones see their inner neighbours' new values.
//! A wall with no fluid neighbour within a cell of the search radius is inactive: neither
//! updated nor included in the sums.

use crate::grid::Grid;
use crate::kernel::SUPPORT;
use crate::physics::Physics;
use crate::state::Stage;

/// Extrapolated wall values, one entry per wall particle of the setup.
#[derive(Debug, Default, Clone)]
pub struct WallValues {
    pub active: Vec<bool>,
    pub v: Vec<[f64; 3]>,
    pub p: Vec<f64>,
    pub rho: Vec<f64>,
    /// Fluid part of the Shepard sums of each wall in use (Σw, Σw v_t, Σw p, Σw ρ), and
    /// whether a fluid support reaches it.
    sums: Vec<([f64; 6], bool)>,
}

impl WallValues {
    pub fn resize(&mut self, n: usize) {
        self.active.resize(n, false);
        self.v.resize(n, [0.0; 3]);
        self.p.resize(n, 0.0);
        self.rho.resize(n, 0.0);
    }
}

/// Below this many walls in use the fluid sums run on the calling thread.
const PARALLEL_MIN: usize = 256;

/// Updates `out` for the walls in use. `fluid_grid` bins the fluid positions of `stage`.
///
/// Two phases with the same operations in the same order as one serial loop: the fluid sums of
/// every wall (independent, parallel over walls on `pool`), then, serially inner layers first,
/// the inner-wall terms and the values.
pub fn extrapolate(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    stage: &Stage,
    fluid_grid: &Grid,
    hmin: f64,
    out: &mut WallValues,
) {
    let k = &phys.kernel;
    let mut sums = std::mem::take(&mut out.sums);
    sums.clear();
    sums.resize(phys.wall_used.len(), ([0.0; 6], false));
    let fluid_sums = |u: usize, o: &mut ([f64; 6], bool)| {
        let w = phys.wall_used[u] as usize;
        let wall = &phys.walls[w];
        let xr = wall.position;
        // Fluid supports reaching the wall: the largest h in the cells around it (fixed h:
        // the one support, no search).
        let mut rad = 0.0;
        if let Some(h) = phys.fixed_h {
            rad = SUPPORT * h;
        } else {
            let mut hl = fluid_grid.max_within(xr, SUPPORT * hmin.max(phys.wall_h_ref[w]));
            for _ in 0..4 {
                let r = SUPPORT * hl;
                if r <= rad {
                    break;
                }
                rad = r;
                hl = fluid_grid.max_within(xr, rad);
            }
        }
        if rad <= 0.0 {
            return;
        }
        // Kernel constants of the last h seen (one h for all with fixed h).
        let mut at = k.at(phys.fixed_h.unwrap_or(hmin.max(f64::MIN_POSITIVE)));
        let mut acc = [0.0; 6];
        fluid_grid.for_each_row_within(xr, rad, |range| {
            for slot in range {
                let l = fluid_grid.order[slot] as usize;
                let xl = stage.x[l];
                let d = [xr[0] - xl[0], xr[1] - xl[1], xr[2] - xl[2]];
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let h = stage.h[l];
                if r2 >= (SUPPORT * h) * (SUPPORT * h) {
                    continue;
                }
                if h != at.h {
                    at = k.at(h);
                }
                FluidAt::of(phys, stage, l).add_to(wall.normal, k.w_at(&at, r2.sqrt()), &mut acc);
            }
        });
        *o = (acc, true);
    };
    match pool {
        Some(p) if sums.len() >= PARALLEL_MIN => {
            use rayon::prelude::*;
            p.install(|| {
                sums.par_iter_mut()
                    .with_min_len(64)
                    .enumerate()
                    .for_each(|(u, o)| fluid_sums(u, o))
            })
        }
        _ => sums
            .iter_mut()
            .enumerate()
            .for_each(|(u, o)| fluid_sums(u, o)),
    }
    finish(phys, &sums, out);
    out.sums = sums;
}

/// What a fluid particle l gives the walls' Shepard sums: V_l = m_l/ρ_l, v_l, p_l, ρ_l.
#[derive(Debug, Clone, Copy)]
pub struct FluidAt {
    vol: f64,
    v: [f64; 3],
    p: f64,
    rho: f64,
}

impl FluidAt {
    #[inline(always)]
    pub fn of(phys: &Physics, stage: &Stage, l: usize) -> FluidAt {
        let rho = stage.rho[l];
        FluidAt {
            vol: phys.mass[l] / rho,
            v: stage.v[l],
            p: phys.pressure(rho, stage.e[l]),
            rho,
        }
    }

    /// The fluid part of the Shepard sums of a wall with normal `n` at kernel value `w_of_r`
    /// from this particle: the weight V_l W and the terms it carries (Σw, Σw v_t, Σw p, Σw ρ,
    /// in that order).
    #[inline(always)]
    pub fn add_to(&self, n: [f64; 3], w_of_r: f64, sums: &mut [f64; 6]) {
        let wgt = self.vol * w_of_r;
        let vl = self.v;
        let vn = vl[0] * n[0] + vl[1] * n[1] + vl[2] * n[2];
        for c in 0..3 {
            sums[1 + c] += wgt * (vl[c] - vn * n[c]);
        }
        sums[0] += wgt;
        sums[4] += wgt * self.p;
        sums[5] += wgt * self.rho;
    }
}

/// Completes the walls in use from the fluid parts of their sums (one per entry of
/// `phys.wall_used`, with whether a fluid support reaches the wall): serially, inner layers
/// first, the inner-wall terms, then the values; sets `out.active`.
pub fn finish(phys: &Physics, sums: &[([f64; 6], bool)], out: &mut WallValues) {
    out.resize(phys.walls.len());
    for a in out.active.iter_mut() {
        *a = false;
    }
    for (u, &w) in phys.wall_used.iter().enumerate() {
        let w = w as usize;
        let (s, reached) = sums[u];
        if !reached {
            continue;
        }
        let n = phys.walls[w].normal;
        let (mut sw, mut sv, mut sp, mut sr) = (s[0], [s[1], s[2], s[3]], s[4], s[5]);
        let (a, b) = (
            phys.wall_inner_start[u] as usize,
            phys.wall_inner_start[u + 1] as usize,
        );
        for &(kw, wgt) in &phys.wall_inner[a..b] {
            let kw = kw as usize;
            if !out.active[kw] {
                continue;
            }
            let vk = out.v[kw];
            for c in 0..3 {
                sv[c] += wgt * vk[c];
            }
            sw += wgt;
            sp += wgt * out.p[kw];
            sr += wgt * out.rho[kw];
        }
        if sw <= 0.0 {
            continue;
        }
        let inv = 1.0 / sw;
        let mut v = [sv[0] * inv, sv[1] * inv, sv[2] * inv];
        // Inner walls of another face (edges, corners) may carry a normal part of this one.
        let vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
        for c in 0..3 {
            v[c] -= vn * n[c];
        }
        out.v[w] = v;
        out.p[w] = sp * inv;
        out.rho[w] = sr * inv;
        out.active[w] = true;
    }
}
