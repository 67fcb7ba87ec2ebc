//! One evaluation of the SPH equations at a stage (docs/physics.md, "Gas"): neighbour search, wall
//! extrapolation, images, density pass, force pass.
//!
//! Density (summation, fixed h):  ρ_i = Σ_j m_j W_ij(h)
//! Variable h (Springel & Hernquist 2002, Price 2012): h_i and ρ_i solve
//!   ρ_i = Σ_j m_j W_ij(h_i) = m_i (η/h_i)^d   (Newton, bracketed, per particle),
//!   Ω_i = 1 + h_i/(d ρ_i) Σ_j m_j ∂W_ij(h_i)/∂h_i.
//! Continuity: dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij.
//! Momentum: dv_i/dt = −Σ_j m_j [P_i ∇_iW_ij(h_i) + P_j ∇_iW_ij(h_j) + Π_ij ∇̄W_ij],
//!   P = p/(Ω ρ²) (Ω = 1, fixed h: the form of docs/physics.md with one kernel).
//! Energy: fixed h   de_i/dt = ½ Σ_j m_j (P_i + P_j + Π_ij) v_ij·∇_iW_ij  (docs/physics.md),
//!         variable  de_i/dt = Σ_j m_j [P_i v_ij·∇_iW_ij(h_i) + ½ Π_ij v_ij·∇̄W_ij],
//!   plus Price (2008) conductivity Σ_j m_j α_u v_u (e_i − e_j)/ρ̄ ∇̄W·r̂, v_u = √(|p_i−p_j|/ρ̄).
//! Monaghan viscosity: for v_ij·r_ij < 0, μ = h̄ v_ij·r_ij/(r² + 0.01h̄²),
//!   Π_ij = (−α_ij c̄ μ + β_ij μ²)/ρ̄, α_ij from the switch, β_ij = (β/α) α_ij.
//! Every particle's sums run over its neighbours in the cell-sorted order, independently of
//! the others: the result has the same bits for any number of threads.

use crate::ghosts::{self, Ghost, MirrorScratch};
use crate::grid::Grid;
use crate::kernel::SUPPORT;
use crate::physics::Physics;
use crate::setup::{Viscosity, ViscositySwitch};
use crate::state::{Eval, Stage};
use crate::walls::{self, WallValues};
use rayon::prelude::*;
use std::cell::RefCell;

mod pairs;
mod simd;

pub use simd::Lanes;

/// Fixed h: the skin of the kept fluid pair lists, in h. While no particle has moved more than
/// half of it since the lists were built, every pair now within the support is among them;
/// past it grid and lists are built again (0.2 h: 8.07·10⁹ instructions for the default run's
/// first 1000 steps, 8.21·10⁹ at 0.1 h, 8.03·10⁹ at 0.3 h).
pub const LIST_SKIN: f64 = 0.2;

thread_local! {
    /// Per-thread scratch of the density pass: (r², r, m) of each listed neighbour, so the
    /// smoothing-length iteration sums contiguous values (no allocation once grown).
    static NEAR: RefCell<Vec<[f64; 3]>> = const { RefCell::new(Vec::new()) };
    /// Per-thread scratch of the candidate scan (slots, compacted in place).
    static CAND: RefCell<Vec<u32>> = const { RefCell::new(Vec::new()) };
}

/// Below this many fluid particles the passes run serially (waking threads costs more). The
/// paper scene's 216 particles already gain: 1000 steps in three processes took 6.8 s wall
/// serially and 5.5 s with the passes (and the wall sums) on two threads (same bits).
pub const PARALLEL_MIN: usize = 128;

/// A neighbour as seen from a fluid particle, in cell-sorted order.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rec {
    pub x: [f64; 3],
    pub v: [f64; 3],
    /// Mass (walls: ρ_w V_w).
    pub m: f64,
    /// Smoothing length; 0 for a wall with variable h (the pair then uses h_i only).
    pub h: f64,
    /// P = p/(Ω ρ²).
    pub pterm: f64,
    pub p: f64,
    pub rho: f64,
    pub c: f64,
    /// Viscosity coefficient after the switch; negative for walls (the pair uses α_i).
    pub alpha: f64,
    pub e: f64,
    /// 1 for fluid and images, 0 for walls (no heat conduction into walls).
    pub conducts: f64,
}

impl Rec {
    /// The density-dependent fields of a wall particle from its extrapolated ρ and p (ideal
    /// gas sound speed; α < 0 marks a wall for the viscosity, e = 0 for no conduction).
    fn set_wall(&mut self, rho: f64, p: f64, kappa: f64) {
        self.rho = rho;
        self.p = p;
        self.pterm = p / (rho * rho);
        self.c = (kappa * p.max(0.0) / rho).sqrt();
        self.alpha = -1.0;
        self.e = 0.0;
    }

    /// The density-dependent fields of fluid particle (or image of) `i`.
    fn set_fluid(
        &mut self,
        i: usize,
        stage: &Stage,
        out: &Eval,
        ws_c: &[f64],
        pterm: &[f64],
        alpha: &[f64],
    ) {
        self.rho = stage.rho[i];
        self.p = out.p[i];
        self.pterm = pterm[i];
        self.c = ws_c[i];
        self.alpha = alpha[i];
        self.e = stage.e[i];
    }

    /// m/ρ, at most `cap`: a neighbour's weight in the multiphase formulation's sums (walls:
    /// V_w, as their mass is ρ_w V_w); 0 for an inactive wall (ρ = 0, no fluid in reach), not
    /// 0/0. Computed where used: a field would cost the standard scheme's records 8 bytes each.
    #[inline(always)]
    fn vol(&self, cap: f64) -> f64 {
        if self.rho > 0.0 {
            (self.m / self.rho).min(cap)
        } else {
            0.0
        }
    }

    /// The pressure part of a pair's B/F: P_i + P_j = p_i/ρ_i² + p_j/ρ_j² (standard), or
    /// (multiphase, Hu & Adams 2006, J. Comput. Phys. 213) (V_i² + V_j²) p̃_ij/(m_i m_j) with
    /// V = m/ρ and the inter-particle pressure p̃_ij = (ρ_j p_i + ρ_i p_j)/(ρ_i + ρ_j).
    ///
    /// Both are 2p/ρ² for two equal particles. Across a density ratio the second takes the
    /// lighter particle's pressure at their interface (p̃ ≈ p_i + p_j ρ_i/ρ_j for ρ_i ≪ ρ_j), so
    /// a light particle is pushed by a pressure of its own size, and heavy gas around a light
    /// particle is not held off by its own pressure as P_i + P_j would (a light particle caught
    /// in the tank's gas is compressed, not shot through it).
    /// `cap`: the multiphase volume cap ([`Rec::vol`]).
    #[inline(always)]
    fn pressure_pair(&self, other: &Rec, multiphase: bool, cap: f64) -> f64 {
        if multiphase {
            let pt = (other.rho * self.p + self.rho * other.p) / (self.rho + other.rho);
            let (vi, vj) = (self.vol(cap), other.vol(cap));
            (vi * vi + vj * vj) * pt / (self.m * other.m)
        } else {
            self.pterm + other.pterm
        }
    }

    /// This particle's share of a multiphase pair's pressure work, V_i² p_i/(V_i² p_i + V_j² p_j)
    /// (½ for two equal particles or two at p = 0).
    #[inline(always)]
    fn work_share(&self, other: &Rec, cap: f64) -> f64 {
        let (vi, vj) = (self.vol(cap), other.vol(cap));
        let (a, b) = (vi * vi * self.p, vj * vj * other.p);
        if a + b > 0.0 {
            a / (a + b)
        } else {
            0.5
        }
    }

    /// The viscosity coefficient α_ij of a pair of particle i (α_i) and this neighbour: the
    /// mean, or α_i alone against a wall (whose α is negative).
    #[inline(always)]
    fn pair_alpha(&self, alpha_i: f64) -> f64 {
        if self.alpha < 0.0 {
            alpha_i
        } else {
            0.5 * (alpha_i + self.alpha)
        }
    }

    /// Monaghan's Π_ij of particle i (c_i, ρ_i) and this neighbour approaching at v_ij·x_ij =
    /// `vr` < 0 (0 when receding), with mean smoothing length `hb` and coefficient `aij`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn viscosity(
        &self,
        beta_ratio: f64,
        hb: f64,
        vr: f64,
        r2: f64,
        ci: f64,
        rho_i: f64,
        aij: f64,
    ) -> f64 {
        if vr < 0.0 {
            monaghan(
                beta_ratio,
                hb,
                vr,
                r2,
                0.5 * (ci + self.c),
                0.5 * (rho_i + self.rho),
                aij,
            )
        } else {
            0.0
        }
    }

    /// x_ij, r² and v_ij·x_ij of particle i at `xi` moving at `vi` and this neighbour.
    #[inline(always)]
    fn approach(&self, xi: [f64; 3], vi: [f64; 3]) -> ([f64; 3], f64, f64) {
        let d = [xi[0] - self.x[0], xi[1] - self.x[1], xi[2] - self.x[2]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let dv = [vi[0] - self.v[0], vi[1] - self.v[1], vi[2] - self.v[2]];
        (d, r2, dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2])
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct DensOut {
    rho: f64,
    h: f64,
    omega: f64,
    nd: f64,
    nn: u32,
    /// Σ m_j v_ij·∇W (continuity dρ/dt).
    div_sum: f64,
    curl: f64,
    /// Entries in the neighbour list.
    count: u32,
    /// 0 ok, 1 h reached the search radius, 2 iteration did not converge.
    status: u8,
}

#[derive(Debug, Clone, Copy, Default)]
struct ForceOut {
    acc: [f64; 3],
    dedt: f64,
    vsig: f64,
}

/// A fluid particle's neighbour list and, per entry, what the density pass already knows of
/// the pair: F_ij = ∂W/∂r / r at h_i (0 beyond i's support) and 1/r, so that the force pass
/// needs no square root, division or kernel for them (the same values it would compute).
#[derive(Debug, Default)]
struct Nbrs {
    slot: Vec<u32>,
    geo: Vec<[f64; 2]>,
    /// The pair passes' wall lists: W(r) of each entry (the walls' Shepard weights).
    w: Vec<f64>,
}

#[derive(Debug, Clone, Copy)]
enum Src {
    Fluid(u32),
    Wall(u32),
    Ghost(u32),
}

/// Scratch reused by every evaluation.
#[derive(Debug, Default)]
pub struct Workspace {
    grid_a: Grid,
    grid_b: Grid,
    pts_b: Vec<[f64; 3]>,
    src_b: Vec<Src>,
    recs: Vec<Rec>,
    pub walls: WallValues,
    pub ghosts: Vec<Ghost>,
    mirror: MirrorScratch,
    dens: Vec<DensOut>,
    force: Vec<ForceOut>,
    /// Neighbour lists (sorted slots within the search radius), one per fluid particle; each
    /// keeps its capacity from evaluation to evaluation.
    lists: Vec<Nbrs>,
    c: Vec<f64>,
    hb: Vec<f64>,
    xh: Vec<[f64; 4]>,
    /// Sorted (v_x, v_y, v_z, m) of the records, beside `xh` for the density pass.
    vm: Vec<[f64; 4]>,
    alpha_eff: Vec<f64>,
    pterm: Vec<f64>,
    /// Membrane node positions of the current coupling step (mirror boundary).
    pub mesh_nodes: Vec<[f64; 3]>,
    /// Fixed h: the buffers of the pair passes (each fluid pair once).
    pairs: pairs::PairWork,
    /// Fixed h evaluated by gathering every neighbour, as for variable h, instead of the pair
    /// passes: the reference the pair passes are tested against (same sums, other order).
    pub gather: bool,
    /// The widest inner loops the pair passes may take (None: the widest this CPU has,
    /// [`Lanes::best`]; a width the CPU lacks falls back to the widest it has). The scalar
    /// loops are the reference the vector loops are tested against: the same bits.
    pub lanes: Option<Lanes>,
    /// The density and force sums in two passes even where one sweep serves (`pairs::fused`:
    /// the reference the sweep is tested against, the same bits).
    pub unfused: bool,
    /// Every fluid particle's walls searched afresh at every evaluation instead of filtered
    /// from the candidates kept while it moves less than a skin (the reference the kept
    /// candidates are tested against: the same bits).
    pub fresh_walls: bool,
    /// Fixed h: the fluid grid and pair lists built afresh at every evaluation instead of kept
    /// while the particles move less than a skin (the reference the kept lists are tested
    /// against: the same pairs, summed in another order).
    pub fresh_lists: bool,
}

/// Fixed h and not told to gather: the pair passes.
fn pairs_on(phys: &Physics, ws: &Workspace) -> bool {
    // The multiphase formulation exists in the one sweep only (the test switches yield).
    phys.fixed_h.is_some() && (!ws.gather || phys.multiphase)
}

impl Workspace {
    /// Number of ghost particles of the last evaluation.
    pub fn ghost_count(&self) -> usize {
        self.ghosts.len()
    }

    /// Positions at which the kept pair lists were built (empty: none): part of a checkpoint.
    pub fn lists_at(&self) -> &[[f64; 3]] {
        &self.pairs.at
    }

    /// Takes the kept lists' build positions from a checkpoint: the next evaluation builds
    /// the grid and lists from them (as the run that wrote the checkpoint had them) if they
    /// still hold.
    pub fn restore_lists_at(&mut self, at: Vec<[f64; 3]>) {
        self.pairs.at = at;
        self.pairs.stale = true;
    }

    /// Number of times the kept pair lists were built.
    pub fn list_builds(&self) -> u64 {
        self.pairs.builds
    }
}

/// Runs `f(i, out_i)` for every element, on `pool` if given and the set is large.
fn for_each<T: Send>(
    pool: Option<&rayon::ThreadPool>,
    out: &mut [T],
    f: impl Fn(usize, &mut T) + Sync + Send,
) {
    match pool {
        Some(p) if out.len() >= PARALLEL_MIN => p.install(|| {
            out.par_iter_mut()
                .with_min_len(64)
                .enumerate()
                .for_each(|(i, o)| f(i, o))
        }),
        _ => out.iter_mut().enumerate().for_each(|(i, o)| f(i, o)),
    }
}

/// Like [`for_each`] over two slices of equal length, element by element.
fn for_each2<T: Send, U: Send>(
    pool: Option<&rayon::ThreadPool>,
    out: &mut [T],
    other: &mut [U],
    f: impl Fn(usize, &mut T, &mut U) + Sync + Send,
) {
    match pool {
        Some(p) if out.len() >= PARALLEL_MIN => p.install(|| {
            out.par_iter_mut()
                .zip(other.par_iter_mut())
                .with_min_len(64)
                .enumerate()
                .for_each(|(i, (o, c))| f(i, o, c))
        }),
        _ => out
            .iter_mut()
            .zip(other.iter_mut())
            .enumerate()
            .for_each(|(i, (o, c))| f(i, o, c)),
    }
}

/// Evaluates the rates at `stage` into `out`. With summation density (and variable h) the
/// stage's ρ and h are updated in place. Errors name the particle and the quantity.
pub fn evaluate(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &mut Stage,
    out: &mut Eval,
) -> Result<(), String> {
    let n = stage.len();
    out.resize(n);
    let hmax = stage.h.iter().cloned().fold(0.0, f64::max);
    // Variable h: each h_i may grow by `grow` over its guess within one evaluation; the lists
    // hold every pair closer than 2·grow·max(h_i, h_j), which covers the final supports. The
    // guess is the last evaluation's h, a few per cent off at most: 1.1 keeps the lists at
    // 1.1³ ≈ 1.33 supports (1.3 gave 2.2, and the improved box 28 % more CPU time); a particle
    // that needs more retries the pass with grow × 1.5.
    if let (Some(h), true) = (phys.fixed_h, pairs_on(phys, ws)) {
        // Fixed h: cells of h, each fluid pair evaluated once.
        prepare(phys, pool, ws, stage, SUPPORT * h, h);
        if pairs::fused(phys) && (!ws.unfused || phys.multiphase) {
            // ρ is the state's: p, c, P and α first (the same check of ρ), one sweep for
            // both sums, then the values the density pass takes from its sums.
            ws.dens.clear();
            ws.dens.extend(stage.rho.iter().map(|&rho| DensOut {
                rho,
                h,
                omega: 1.0,
                ..DensOut::default()
            }));
            finish_density(phys, pool, ws, stage, out)?;
            fill_records(phys, pool, ws, stage, out);
            pairs::both(phys, pool, ws, stage, &PairCtx::of(phys));
            finish_sums(phys, pool, ws, stage, out);
            finish_force(phys, pool, ws, stage, out);
            return Ok(());
        }
        pairs::density(phys, pool, ws, stage);
        finish_density(phys, pool, ws, stage, out)?;
        fill_records(phys, pool, ws, stage, out);
        force_pass(phys, pool, ws, stage, out);
        return Ok(());
    }
    let mut grow: f64 = if phys.fixed_h.is_some() { 1.0 } else { 1.1 };
    let mut attempt = 0;
    loop {
        // Cells of grow·h (at least a quarter of the largest h): a particle searches as many
        // cells as its own and its neighbours' supports need.
        let hmin = stage.h.iter().cloned().fold(f64::INFINITY, f64::min);
        let cell = grow * hmin.max(0.25 * hmax);
        prepare(phys, pool, ws, stage, SUPPORT * hmax * grow, cell);
        let status = density_pass(phys, pool, ws, stage, grow);
        match status {
            Ok(()) => break,
            Err((i, 1)) if attempt < 8 => {
                let _ = i;
                grow *= 1.5;
                attempt += 1;
            }
            Err((i, _)) => {
                return Err(format!(
                    "smoothing length iteration failed to converge for particle {i} (h = {:.4e}, ρ = {:.4e})",
                    ws.dens[i].h, ws.dens[i].rho
                ))
            }
        }
    }
    finish_density(phys, pool, ws, stage, out)?;
    fill_records(phys, pool, ws, stage, out);
    force_pass(phys, pool, ws, stage, out);
    Ok(())
}

/// Grid over the fluid, wall extrapolation, images, and the combined grid with its records.
fn prepare(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    radius: f64,
    cell: f64,
) {
    let n = stage.len();
    if pairs_on(phys, ws) {
        // Kept with the pair lists while the particles stay within their skin.
        pairs::fluid_grid(phys, ws, stage, cell);
    } else {
        ws.grid_a.build_cells(&stage.x, cell);
        ws.grid_a.set_cell_max(&stage.h);
    }
    // The pair passes extrapolate the walls from the fluid's own wall lists (pairs::prepare).
    if !phys.wall_used.is_empty() && !pairs_on(phys, ws) {
        let hmin = stage.h.iter().cloned().fold(f64::INFINITY, f64::min);
        walls::extrapolate(phys, pool, stage, &ws.grid_a, hmin, &mut ws.walls);
    }
    ws.ghosts.clear();
    if phys.mirror && !ws.mesh_nodes.is_empty() {
        ghosts::mirror_images(
            phys,
            stage,
            &ws.grid_a,
            &ws.mesh_nodes,
            &mut ws.mirror,
            &mut ws.ghosts,
        );
    }
    if phys.periodic.iter().any(|p| p.is_some()) {
        ghosts::periodic_images(phys, stage, radius, &mut ws.ghosts);
    }
    if pairs_on(phys, ws) {
        pairs::prepare(phys, pool, ws, stage, cell);
        return;
    }
    ws.pts_b.clear();
    ws.src_b.clear();
    for i in 0..n {
        ws.pts_b.push(stage.x[i]);
        ws.src_b.push(Src::Fluid(i as u32));
    }
    for &w in &phys.wall_used {
        if ws.walls.active[w as usize] {
            ws.pts_b.push(phys.walls[w as usize].position);
            ws.src_b.push(Src::Wall(w));
        }
    }
    for (g, gh) in ws.ghosts.iter().enumerate() {
        ws.pts_b.push(gh.x);
        ws.src_b.push(Src::Ghost(g as u32));
    }
    ws.grid_b.build_cells(&ws.pts_b, cell);
    ws.recs.clear();
    ws.recs.resize(ws.pts_b.len(), Rec::default());
    ws.hb.clear();
    for slot in 0..ws.pts_b.len() {
        let k = ws.grid_b.order[slot] as usize;
        let r = &mut ws.recs[slot];
        r.x = ws.pts_b[k];
        match ws.src_b[k] {
            Src::Fluid(i) => {
                let i = i as usize;
                r.v = stage.v[i];
                r.m = phys.mass[i];
                r.h = stage.h[i];
                r.conducts = 1.0;
            }
            Src::Wall(w) => {
                let w = w as usize;
                r.v = ws.walls.v[w];
                r.m = ws.walls.rho[w] * phys.wall_volume[w];
                r.h = phys.fixed_h.unwrap_or(0.0);
                r.conducts = 0.0;
            }
            Src::Ghost(g) => {
                let gh = ws.ghosts[g as usize];
                let i = gh.src as usize;
                r.v = gh.v;
                r.m = phys.mass[i];
                r.h = stage.h[i];
                r.conducts = 1.0;
            }
        }
    }
    for k in 0..ws.pts_b.len() {
        let h = ws.recs[ws.grid_b.slot[k] as usize].h;
        ws.hb.push(h);
    }
    ws.grid_b.set_cell_max(&ws.hb);
    // Compact sorted (x, y, z, h) for the candidate scan: 32 bytes per neighbour candidate
    // instead of a whole record keeps the scan in L1.
    ws.xh.clear();
    ws.xh
        .extend(ws.recs.iter().map(|r| [r.x[0], r.x[1], r.x[2], r.h]));
    ws.vm.clear();
    ws.vm
        .extend(ws.recs.iter().map(|r| [r.v[0], r.v[1], r.v[2], r.m]));
}

/// Compacts into `cand[n..]` the slots of `range` (records `xs`: x, y, z and one more value)
/// for which `near(record, r²)` holds, in order, and returns the new count. Branch-free: every
/// slot is written at the cursor, which advances only for a neighbour (≈ a quarter of the
/// candidates: too random a branch to predict).
#[inline(always)]
fn scan(
    xi: [f64; 3],
    range: std::ops::Range<usize>,
    xs: &[[f64; 4]],
    cand: &mut Vec<u32>,
    n: usize,
    near: impl Fn(&[f64; 4], f64) -> bool,
) -> usize {
    let base = range.start;
    let need = n + range.len();
    if cand.len() < need {
        cand.resize(need, 0);
    }
    let buf = &mut cand[n..need];
    let mut k = 0usize;
    for (off, p) in xs[range].iter().enumerate() {
        let d = [xi[0] - p[0], xi[1] - p[1], xi[2] - p[2]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        buf[k] = (base + off) as u32;
        k += near(p, r2) as usize;
    }
    n + k
}

/// Monaghan's viscosity of an approaching pair (v_ij·r_ij < 0): μ = h̄ v_ij·r_ij/(r² + 0.01 h̄²),
/// Π_ij = (−α_ij c̄ μ + (β/α) α_ij μ²)/ρ̄.
#[inline(always)]
fn monaghan(beta_ratio: f64, hb: f64, vr: f64, r2: f64, cb: f64, rhob: f64, aij: f64) -> f64 {
    let mu = hb * vr / (r2 + 0.01 * hb * hb);
    (-aij * cb * mu + beta_ratio * aij * mu * mu) / rhob
}

/// Fixed h: the density-pass sums over i's list in its order (`CURL`: |∇×v| for the Balsara
/// switch), and each entry's (F_ij, 1/r) into `geo`. `count` is the list length.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fixed_sums<const CURL: bool>(
    k: &crate::kernel::Kernel,
    h: f64,
    xi: [f64; 3],
    vi: [f64; 3],
    list: &[u32],
    geo: &mut Vec<[f64; 2]>,
    xh: &[[f64; 4]],
    vm: &[[f64; 4]],
    count: u32,
) -> DensOut {
    let a = k.at(h);
    let (mut rho, mut nd, mut div) = (0.0, 0.0, 0.0);
    let mut curl = [0.0; 3];
    geo.clear();
    for &slot in list {
        let p = &xh[slot as usize];
        let q = &vm[slot as usize];
        let d = [xi[0] - p[0], xi[1] - p[1], xi[2] - p[2]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let inv_r = 1.0 / r2.max(1e-300).sqrt();
        let (w, f, _) = k.eval_at(&a, r2 * inv_r, inv_r);
        geo.push([f, inv_r]);
        let m = q[3];
        rho += m * w;
        nd += w;
        let dv = [vi[0] - q[0], vi[1] - q[1], vi[2] - q[2]];
        let mf = m * f;
        div += mf * (dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2]);
        if CURL {
            curl[0] += mf * (dv[1] * d[2] - dv[2] * d[1]);
            curl[1] += mf * (dv[2] * d[0] - dv[0] * d[2]);
            curl[2] += mf * (dv[0] * d[1] - dv[1] * d[0]);
        }
    }
    DensOut {
        rho,
        h,
        omega: 1.0,
        nd,
        nn: count.saturating_sub(1),
        div_sum: div,
        curl: (curl[0] * curl[0] + curl[1] * curl[1] + curl[2] * curl[2]).sqrt(),
        count,
        status: 0,
    }
}

/// Density, number density, neighbour count, ∇·v, |∇×v| (and h for variable h).
fn density_pass(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    grow: f64,
) -> Result<(), (usize, u8)> {
    let n = stage.len();
    ws.dens.clear();
    ws.dens.resize(n, DensOut::default());
    ws.lists.resize_with(n, Nbrs::default);
    let grid = &ws.grid_b;
    let xh = &ws.xh;
    let k = phys.kernel;
    let dim = phys.dim as f64;
    let summation = phys.summation;
    let reach = SUPPORT * grow;
    let fixed_h = phys.fixed_h.is_some();
    let eta_d = phys.eta.powi(phys.dim as i32);
    let powd = |h: f64| match phys.dim {
        1 => h,
        2 => h * h,
        _ => h * h * h,
    };
    let vm = &ws.vm;
    let curl_on = matches!(phys.viscosity.switch, ViscositySwitch::Balsara);
    let sums_fixed = if curl_on {
        fixed_sums::<true>
    } else {
        fixed_sums::<false>
    };
    for_each2(pool, &mut ws.dens, &mut ws.lists, |i, o, nbrs| {
        let Nbrs {
            slot: list, geo, ..
        } = nbrs;
        NEAR.with(|cell| {
            CAND.with(|cand| {
                let near = &mut *cell.borrow_mut();
                let cand = &mut *cand.borrow_mut();
                let xi = stage.x[i];
                let vi = stage.v[i];
                let mi = phys.mass[i];
                let hi0 = stage.h[i];
                // Neighbour list: every record within the list radius, in sorted order.
                list.clear();
                near.clear();
                // Search radius: own support and the largest support around (iterated to a fixed point).
                let mut rad = reach * hi0;
                for _ in 0..if fixed_h { 0 } else { 4 } {
                    let r = reach * hi0.max(grid.max_within(xi, rad));
                    if r <= rad {
                        break;
                    }
                    rad = r;
                }
                // The scan keeps every candidate within the list radius without a branch: each slot
                // is written at the cursor, which advances only if the candidate is near (a
                // neighbour is ≈ a quarter of the candidates, too random a branch to predict).
                let mut n = 0usize;
                if let Some(h) = phys.fixed_h {
                    // Fixed h: one list radius (the support) for every pair.
                    let rl2 = (reach * h) * (reach * h);
                    grid.for_each_row_within(xi, rad, |range| {
                        n = scan(xi, range, xh, cand, n, |_, r2| r2 < rl2)
                    });
                    list.clear();
                    list.extend_from_slice(&cand[..n]);
                    o.count = n as u32;
                    *o = sums_fixed(&k, h, xi, vi, list, geo, xh, vm, o.count);
                    if !summation {
                        o.rho = stage.rho[i];
                    }
                    return;
                }
                grid.for_each_row_within(xi, rad, |range| {
                    n = scan(xi, range, xh, cand, n, |p, r2| {
                        let hm = if p[3] > hi0 { p[3] } else { hi0 };
                        let rl = reach * hm;
                        r2 < rl * rl
                    })
                });
                list.clear();
                list.extend_from_slice(&cand[..n]);
                o.count = n as u32;
                for &slot in list.iter() {
                    let p = &xh[slot as usize];
                    let d = [xi[0] - p[0], xi[1] - p[1], xi[2] - p[2]];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    near.push([r2, 0.0, vm[slot as usize][3]]);
                }
                let list = &list[..];
                // r once per pair, not once per Newton iteration.
                for e in near.iter_mut() {
                    e[1] = e[0].sqrt();
                }
                let near = &near[..];
                // Sum at a given h: (ρ, Σ m ∂W/∂h).
                let sums = |h: f64| -> (f64, f64) {
                    let r2max = (SUPPORT * h) * (SUPPORT * h);
                    let a = k.at(h);
                    let (mut rho, mut drho) = (0.0, 0.0);
                    for e in near {
                        if e[0] < r2max {
                            let (w, dwdh) = k.w_dh_at(&a, e[1]);
                            rho += e[2] * w;
                            drho += e[2] * dwdh;
                        }
                    }
                    (rho, drho)
                };
                // g(h) = h^d ρ_sum(h) − m η^d is non-decreasing in h: Newton inside a bracket.
                let target = mi * eta_d;
                let hcap = grow * hi0;
                let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
                let mut h = stage.h[i].min(hcap);
                let mut converged = false;
                for _ in 0..100 {
                    let (rho, drho) = sums(h);
                    let hd = powd(h);
                    let g = hd * rho - target;
                    if g < 0.0 {
                        lo = lo.max(h);
                    } else {
                        hi = hi.min(h);
                    }
                    let dg = dim * hd / h * rho + hd * drho;
                    let newton = if dg > 0.0 { h - g / dg } else { f64::NAN };
                    // Converged when the Newton step itself is small: its result is then
                    // within ≈ step² ≤ 1e-16 h of the root (quadratic convergence), so a step
                    // of 1e-8 h is the last one needed. Tested before the bracket: at (or a
                    // rounding from) the root, h is also the bracket's end, and a step of ≈0
                    // onto it is no overshoot to bisect (it was: ≈40 bisections for a lattice
                    // particle whose h already solved it).
                    if (newton - h).abs() <= 1e-8 * h {
                        if newton > lo && newton < hi && newton <= hcap {
                            h = newton;
                        }
                        converged = true;
                        break;
                    }
                    let mut hn = newton;
                    if !(hn > lo && hn < hi) || !hn.is_finite() {
                        hn = if hi.is_finite() {
                            0.5 * (lo + hi)
                        } else {
                            2.0 * h
                        };
                    }
                    if hn > hcap {
                        if h >= hcap && g < 0.0 {
                            o.status = 1;
                            o.h = h;
                            return;
                        }
                        hn = hcap;
                    }
                    let done = (hn - h).abs() <= 1e-11 * h;
                    h = hn;
                    if done {
                        converged = true;
                        break;
                    }
                }
                if !converged {
                    o.status = 2;
                    o.h = h;
                    return;
                }
                // Full pass at the final h.
                let r2max = (SUPPORT * h) * (SUPPORT * h);
                let a = k.at(h);
                let (mut rho, mut drho, mut nd, mut nn, mut div) = (0.0, 0.0, 0.0, 0u32, 0.0);
                let mut curl = [0.0; 3];
                geo.clear();
                for (&slot, e) in list.iter().zip(near) {
                    let r2 = e[0];
                    let inv_r = 1.0 / r2.max(1e-300).sqrt();
                    if r2 < r2max {
                        let p = &xh[slot as usize];
                        let q = &vm[slot as usize];
                        let d = [xi[0] - p[0], xi[1] - p[1], xi[2] - p[2]];
                        let (w, f, dwdh) = k.eval_at(&a, r2 * inv_r, inv_r);
                        geo.push([f, inv_r]);
                        let m = q[3];
                        rho += m * w;
                        drho += m * dwdh;
                        nd += w;
                        nn += 1;
                        let dv = [vi[0] - q[0], vi[1] - q[1], vi[2] - q[2]];
                        let mf = m * f;
                        div += mf * (dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2]);
                        if curl_on {
                            curl[0] += mf * (dv[1] * d[2] - dv[2] * d[1]);
                            curl[1] += mf * (dv[2] * d[0] - dv[0] * d[2]);
                            curl[2] += mf * (dv[0] * d[1] - dv[1] * d[0]);
                        }
                    } else {
                        // Beyond i's support (inside j's): the kernel gradient there is +0.
                        geo.push([0.0, inv_r]);
                    }
                }
                // Variable h always sums the density.
                o.rho = rho;
                o.h = h;
                o.omega = 1.0 + h / (dim * rho) * drho;
                o.nd = nd;
                o.nn = nn.saturating_sub(1);
                o.div_sum = div;
                o.curl = (curl[0] * curl[0] + curl[1] * curl[1] + curl[2] * curl[2]).sqrt();
                o.status = 0;
            })
        })
    });
    for (i, o) in ws.dens.iter().enumerate() {
        if o.status != 0 {
            return Err((i, o.status));
        }
    }
    Ok(())
}

/// Pressures, switches, the per-particle terms the force pass needs; records updated.
fn finish_density(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &mut Stage,
    out: &mut Eval,
) -> Result<(), String> {
    let n = stage.len();
    ws.c.resize(n, 0.0);
    ws.alpha_eff.resize(n, 0.0);
    ws.pterm.resize(n, 0.0);
    // The first particle (lowest index) with a bad density or Ω stops the evaluation.
    let positive = |v: f64| v > 0.0 && v.is_finite();
    let bad = |d: &DensOut| !positive(d.rho) || !positive(d.omega);
    let first_bad = match pool {
        Some(p) if n >= PARALLEL_MIN => p.install(|| ws.dens.par_iter().position_first(bad)),
        _ => ws.dens.iter().position(bad),
    };
    if let Some(i) = first_bad {
        let d = ws.dens[i];
        return Err(if !positive(d.rho) {
            format!(
                "density of particle {i} is {:e} (must be > 0; at {:?}, velocity {:?})",
                d.rho, stage.x[i], stage.v[i]
            )
        } else {
            format!("grad-h factor Ω of particle {i} is {:e}", d.omega)
        });
    }
    let visc = phys.viscosity;
    let (dens, e_of, alpha_of) = (&ws.dens, &stage.e, &stage.alpha);
    // One chunk of particles from `i0`: the per-particle values of the density pass.
    type Chunk<'a> = (
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [u32],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
        &'a mut [f64],
    );
    let fill = |i0: usize, (rho, h, p_out, nd, nn, om, drho, c_out, pt, al, dal): Chunk| {
        for o in 0..h.len() {
            let i = i0 + o;
            let d = dens[i];
            if phys.summation {
                rho[o] = d.rho;
            }
            h[o] = d.h;
            let e = e_of[i];
            let p = phys.pressure(d.rho, e);
            let c = (phys.kappa * (phys.kappa - 1.0) * e.max(0.0)).sqrt();
            p_out[o] = p;
            nd[o] = d.nd;
            nn[o] = d.nn;
            om[o] = d.omega;
            drho[o] = if phys.summation { 0.0 } else { d.div_sum };
            c_out[o] = c;
            pt[o] = p / (d.omega * d.rho * d.rho);
            let (a, dadt) = switch(visc, &d, c, alpha_of[i]);
            al[o] = a;
            dal[o] = dadt;
        }
    };
    match pool {
        Some(pl) if n >= PARALLEL_MIN => {
            const C: usize = 512;
            pl.install(|| {
                (
                    (
                        stage.rho.par_chunks_mut(C),
                        stage.h.par_chunks_mut(C),
                        out.p.par_chunks_mut(C),
                        out.number_density.par_chunks_mut(C),
                        out.neighbours.par_chunks_mut(C),
                        out.omega.par_chunks_mut(C),
                    ),
                    (
                        out.drhodt.par_chunks_mut(C),
                        ws.c.par_chunks_mut(C),
                        ws.pterm.par_chunks_mut(C),
                        ws.alpha_eff.par_chunks_mut(C),
                        out.dalphadt.par_chunks_mut(C),
                    ),
                )
                    .into_par_iter()
                    .enumerate()
                    .for_each(|(k, ((a, b, c, d, e, f), (g, h, i, j, l)))| {
                        fill(k * C, (a, b, c, d, e, f, g, h, i, j, l))
                    })
            })
        }
        _ => fill(
            0,
            (
                &mut stage.rho,
                &mut stage.h,
                &mut out.p,
                &mut out.number_density,
                &mut out.neighbours,
                &mut out.omega,
                &mut out.drhodt,
                &mut ws.c,
                &mut ws.pterm,
                &mut ws.alpha_eff,
                &mut out.dalphadt,
            ),
        ),
    }
    Ok(())
}

/// α_i and dα_i/dt of the viscosity switch for particle i: its density-pass values `d`, sound
/// speed `c` and integrated α `alpha_i` (the time-dependent switch).
#[inline(always)]
fn switch(visc: Viscosity, d: &DensOut, c: f64, alpha_i: f64) -> (f64, f64) {
    let div_v = -d.div_sum / d.rho;
    match visc.switch {
        ViscositySwitch::None => (visc.alpha, 0.0),
        ViscositySwitch::Balsara => {
            let curl_v = d.curl / d.rho;
            let f = div_v.abs() / (div_v.abs() + curl_v + 1e-4 * c / d.h + 1e-300);
            (visc.alpha * f, 0.0)
        }
        ViscositySwitch::MorrisMonaghan { alpha_min, decay } => {
            let tau = d.h / (decay * c).max(1e-300);
            let source = (-div_v).max(0.0) * (visc.alpha - alpha_i);
            (alpha_i, -(alpha_i - alpha_min) / tau + source)
        }
    }
}

/// After the one sweep ([`pairs::both`]), the values [`finish_density`] takes from the sums
/// (number density, neighbours, dρ/dt, dα/dt); the rest it already had from the state.
fn finish_sums(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &Workspace,
    stage: &Stage,
    out: &mut Eval,
) {
    let (visc, dens, c, alpha) = (phys.viscosity, &ws.dens, &ws.c, &stage.alpha);
    let set = |i: usize, (nd, nn, drho, dal): (&mut f64, &mut u32, &mut f64, &mut f64)| {
        let d = &dens[i];
        *nd = d.nd;
        *nn = d.nn;
        *drho = d.div_sum;
        *dal = switch(visc, d, c[i], alpha[i]).1;
    };
    let cols = (
        &mut out.number_density,
        &mut out.neighbours,
        &mut out.drhodt,
        &mut out.dalphadt,
    );
    match pool {
        Some(p) if dens.len() >= PARALLEL_MIN => p.install(|| {
            (
                cols.0.par_iter_mut(),
                cols.1.par_iter_mut(),
                cols.2.par_iter_mut(),
                cols.3.par_iter_mut(),
            )
                .into_par_iter()
                .with_min_len(512)
                .enumerate()
                .for_each(|(i, t)| set(i, t))
        }),
        _ => cols
            .0
            .iter_mut()
            .zip(cols.1.iter_mut())
            .zip(cols.2.iter_mut())
            .zip(cols.3.iter_mut())
            .enumerate()
            .for_each(|(i, (((a, b), c), d))| set(i, (a, b, c, d))),
    }
}

/// The density-dependent fields of the records (after [`finish_density`]).
fn fill_records(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    out: &Eval,
) {
    if pairs_on(phys, ws) {
        pairs::fill_records(phys, pool, ws, stage, out);
        return;
    }
    let kappa = phys.kappa;
    for slot in 0..ws.recs.len() {
        let k = ws.grid_b.order[slot] as usize;
        let r = &mut ws.recs[slot];
        let i = match ws.src_b[k] {
            Src::Fluid(i) => i as usize,
            Src::Ghost(g) => ws.ghosts[g as usize].src as usize,
            Src::Wall(w) => {
                r.set_wall(ws.walls.rho[w as usize], ws.walls.p[w as usize], kappa);
                continue;
            }
        };
        r.h = stage.h[i];
        r.set_fluid(i, stage, out, &ws.c, &ws.pterm, &ws.alpha_eff);
    }
}

/// The scheme's constants for the pair sums.
struct PairCtx {
    k: crate::kernel::Kernel,
    beta_ratio: f64,
    beta_sig: f64,
    cond: f64,
    /// Volume-weighted sums ([`Formulation::Multiphase`]).
    multiphase: bool,
    /// Their volume cap [m^d] ([`Physics::volume_cap`]).
    vcap: f64,
}

impl PairCtx {
    fn of(phys: &Physics) -> PairCtx {
        let visc = phys.viscosity;
        let visc_on = visc.alpha > 0.0;
        PairCtx {
            k: phys.kernel,
            beta_ratio: if visc_on { visc.beta / visc.alpha } else { 0.0 },
            beta_sig: if visc_on { visc.beta.max(1.0) } else { 2.0 },
            cond: visc.conductivity,
            multiphase: phys.multiphase,
            vcap: phys.volume_cap,
        }
    }
}

/// Particle i's own values in the pair sums.
struct Own {
    x: [f64; 3],
    v: [f64; 3],
    h: f64,
    pterm: f64,
    c: f64,
    rho: f64,
    alpha: f64,
    e: f64,
    p: f64,
}

/// Σ_j over i's list: acceleration, energy rate, signal velocity. `FIXED`: one h for all;
/// `VISC`: artificial viscosity on (α > 0); `COND`: artificial conductivity on.
#[inline(always)]
fn pair_sums<const FIXED: bool, const VISC: bool, const COND: bool>(
    ctx: &PairCtx,
    own: &Own,
    nbrs: &Nbrs,
    recs: &[Rec],
) -> ForceOut {
    let k = ctx.k;
    let (xi, vi, hi, pi, ci) = (own.x, own.v, own.h, own.pterm, own.c);
    let mut acc = [0.0; 3];
    let mut dedt = 0.0;
    let mut vsig = 2.0 * ci;
    for (&slot, &[fi, inv_r]) in nbrs.slot.iter().zip(&nbrs.geo) {
        let rec = &recs[slot as usize];
        let (d, r2, vr) = rec.approach(xi, vi);
        let hj = if FIXED || rec.h > 0.0 { rec.h } else { hi };
        let hm = if FIXED || hj <= hi { hi } else { hj };
        if r2 >= (SUPPORT * hm) * (SUPPORT * hm) || r2 == 0.0 {
            continue;
        }
        let r = r2 * inv_r;
        let fj = if FIXED || hj == hi {
            fi
        } else {
            k.grad_at(&k.at(hj), r, inv_r)
        };
        let fb = 0.5 * (fi + fj);
        let pi_visc = if VISC {
            let aij = rec.pair_alpha(own.alpha);
            rec.viscosity(ctx.beta_ratio, 0.5 * (hi + hj), vr, r2, ci, own.rho, aij)
        } else {
            0.0
        };
        let m = rec.m;
        let coef_i = m * pi * fi;
        let coef_j = m * rec.pterm * fj;
        let coef_v = m * pi_visc * fb;
        let s = coef_i + coef_j + coef_v;
        acc[0] -= s * d[0];
        acc[1] -= s * d[1];
        acc[2] -= s * d[2];
        if rec.conducts == 0.0 {
            // A fixed wall particle never moves, so it does no work on the gas: the heat
            // of the pair must balance the work of its force on i exactly,
            // m_i de_i = −m_i a_i·v_i, i.e. de_i += s (v_i·r_ij) with the wall's true
            // velocity 0 (its extrapolated slip velocity enters only the continuity
            // equation and the viscosity switch). The symmetric ½ (v_i − v_j) form
            // would let the walls heat or cool the gas.
            dedt += s * (vi[0] * d[0] + vi[1] * d[1] + vi[2] * d[2]);
        } else {
            // i's own p dV (+ half the viscous heat): both formulations' energy equation.
            dedt += (coef_i + 0.5 * coef_v) * vr;
        }
        if COND {
            let rhob = 0.5 * (own.rho + rec.rho);
            let vu = ((own.p - rec.p).abs() / rhob).sqrt();
            dedt += rec.conducts * m * ctx.cond * vu * (own.e - rec.e) / rhob * fb * r;
        }
        let w = vr * inv_r;
        let vs = ci + rec.c - ctx.beta_sig * w.min(0.0);
        if vs > vsig {
            vsig = vs;
        }
    }
    ForceOut { acc, dedt, vsig }
}

/// Accelerations, energy rates and signal velocities.
fn force_pass(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    out: &mut Eval,
) {
    let n = stage.len();
    ws.force.clear();
    ws.force.resize(n, ForceOut::default());
    let recs = &ws.recs;
    let fixed = phys.fixed_h.is_some();
    let visc_on = phys.viscosity.alpha > 0.0;
    let cond = phys.viscosity.conductivity;
    let energy = phys.energy_equation;
    let (c, alpha_eff, pterm) = (&ws.c, &ws.alpha_eff, &ws.pterm);
    let p_all = &out.p;
    let lists = &ws.lists;
    let ctx = PairCtx::of(phys);
    if pairs_on(phys, ws) {
        pairs::force(phys, pool, ws, &ctx, energy);
        finish_force(phys, pool, ws, stage, out);
        return;
    }
    // One loop per combination of the scheme's switches: the per-pair work holds no test of a
    // switch and keeps to the fields it needs (same operations, same order: same bits).
    let sums: fn(&PairCtx, &Own, &Nbrs, &[Rec]) -> ForceOut = match (fixed, visc_on, cond > 0.0) {
        (true, false, false) => pair_sums::<true, false, false>,
        (true, true, false) => pair_sums::<true, true, false>,
        (true, false, true) => pair_sums::<true, false, true>,
        (true, true, true) => pair_sums::<true, true, true>,
        (false, false, false) => pair_sums::<false, false, false>,
        (false, true, false) => pair_sums::<false, true, false>,
        (false, false, true) => pair_sums::<false, false, true>,
        (false, true, true) => pair_sums::<false, true, true>,
    };
    for_each(pool, &mut ws.force, |i, o| {
        let hi = stage.h[i];
        let own = Own {
            x: stage.x[i],
            v: stage.v[i],
            h: hi,
            pterm: pterm[i],
            c: c[i],
            rho: stage.rho[i],
            alpha: alpha_eff[i],
            e: stage.e[i],
            p: p_all[i],
        };
        *o = sums(&ctx, &own, &lists[i], recs);
        if !energy {
            o.dedt = 0.0;
        }
    });
    finish_force(phys, pool, ws, stage, out);
}

/// Rates and the stable step from the per-particle force sums.
fn finish_force(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &Workspace,
    stage: &Stage,
    out: &mut Eval,
) {
    // Per particle: the rates and its stable step (CFL with the signal velocity, force
    // criterion); the smallest over all (a minimum: the same for any grouping).
    let drhodt = &out.drhodt;
    let step = |i: usize, acc: &mut [f64; 3], dedt: &mut f64, vsig: &mut f64| -> f64 {
        let f = ws.force[i];
        *acc = f.acc;
        *dedt = f.dedt;
        *vsig = f.vsig;
        let h = stage.h[i];
        let a = (f.acc[0] * f.acc[0] + f.acc[1] * f.acc[1] + f.acc[2] * f.acc[2]).sqrt();
        let dt_cfl = if f.vsig > 0.0 {
            phys.courant * h / f.vsig
        } else {
            f64::INFINITY
        };
        let dt_force = if a > 0.0 {
            phys.courant * (h / a).sqrt()
        } else {
            f64::INFINITY
        };
        let dt = dt_cfl.min(dt_force);
        if !phys.multiphase {
            return dt;
        }
        // Volume-weighted sums let a light particle beside heavy ones expand or cool at rates
        // neither its signal velocity nor its acceleration bounds: keep the relative change of
        // ρ and e within the Courant number per step.
        let rate = |q: f64, dq: f64| {
            if dq != 0.0 {
                phys.courant * q.abs() / dq.abs()
            } else {
                f64::INFINITY
            }
        };
        dt.min(rate(stage.rho[i], drhodt[i]))
            .min(if phys.energy_equation {
                rate(stage.e[i], f.dedt)
            } else {
                f64::INFINITY
            })
    };
    let (acc, dedt, vsig) = (&mut out.acc, &mut out.dedt, &mut out.vsig);
    out.dt_stable = match pool {
        Some(p) if acc.len() >= PARALLEL_MIN => p.install(|| {
            acc.par_iter_mut()
                .zip(dedt.par_iter_mut())
                .zip(vsig.par_iter_mut())
                .with_min_len(64)
                .enumerate()
                .map(|(i, ((a, d), v))| step(i, a, d, v))
                .reduce(|| f64::INFINITY, f64::min)
        }),
        _ => acc
            .iter_mut()
            .zip(dedt.iter_mut())
            .zip(vsig.iter_mut())
            .enumerate()
            .map(|(i, ((a, d), v))| step(i, a, d, v))
            .fold(f64::INFINITY, f64::min),
    };
}
