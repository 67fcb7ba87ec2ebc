//! Fixed h: every fluid pair is evaluated once and both particles get their half (Newton's
//! third law in the sums), instead of each particle gathering all of its neighbours: half the
//! candidates to test and half the kernels and pair terms to compute. Walls and ghosts act on
//! fluid particles only, so a fluid particle still gathers those itself.
//!
//! The pair terms are those of the gather passes (docs/physics.md, "Gas"; see the module above), with
//! F = ∂W/∂r / r at the one h and x_ij = x_i − x_j:
//!   ρ_i += m_j W,  ρ_j += m_i W,  (∇·v) and (∇×v) sums likewise (both keep their sign);
//!   B = P_i F + P_j F + Π_ij F:  a_i −= m_j B x_ij,  a_j += m_i B x_ij,
//!   de_i += ½ m_j B v_ij·x_ij,  de_j += ½ m_i B v_ij·x_ij  (+ conductivity, antisymmetric).
//! The multiphase formulation ([`Formulation::Multiphase`], one sweep, scalar per-pair code)
//! weighs a neighbour by its volume V = m/ρ: div_i += V_j F v_ij·x_ij (dρ_i/dt = ρ_i div_i),
//! and replaces P_i + P_j in B by Hu & Adams' (V_i² + V_j²) p̃_ij/(m_i m_j) with the
//! inter-particle pressure p̃_ij = (ρ_j p_i + ρ_i p_j)/(ρ_i + ρ_j) ([`Rec::pressure_pair`]).
//!
//! Neighbours: each fluid slot keeps the later slots within the support plus a skin
//! ([`super::LIST_SKIN`]) of the positions where the fluid grid and these lists were built, and
//! filters them at every evaluation; grid and lists are built again when a particle has moved
//! more than half the skin ([`fluid_grid`]). Between builds no cell is searched.
//!
//! Determinism: fluid particles are taken in their cell-sorted order (slots of the fluid grid,
//! built at the lists' build positions) in fixed blocks of `block` slots — a function of those
//! positions only, never of the number of threads. A block adds its contributions into its
//! own partial sums, covering its slots and the `window` slots after them (a pair reaches no
//! farther forward); a particle's total is the sum of the blocks' partials in block order.
//! The same positions (and build positions) give the same bits on any number of threads.

use super::simd::{self, Rows, Soa, Terms, UAcc};
use super::*;

thread_local! {
    /// Per-thread pair terms of one neighbour list (no allocation once grown).
    static TERMS: RefCell<Terms> = RefCell::new(Terms::default());
}

/// Density-pass sums of one particle.
#[derive(Debug, Clone, Copy, Default)]
struct DAcc {
    rho: f64,
    nd: f64,
    div: f64,
    curl: [f64; 3],
    nn: u32,
}

/// Force-pass sums of one particle.
#[derive(Debug, Clone, Copy, Default)]
struct FAcc {
    acc: [f64; 3],
    dedt: f64,
    vsig: f64,
}

/// The partial sums of a particle in the one sweep ([`both`]): those of [`DAcc`] the sweep's
/// schemes use (no summed ρ, no curl) and [`FAcc`]'s, in one cache line.
impl UAcc {
    /// j's density terms of a fluid pair: those of [`DAcc::fluid_pair`].
    #[inline(always)]
    fn fluid_density(&mut self, tm: &Rows, e: usize, mi: f64) {
        let (w, f) = (tm.w[e], tm.f[e]);
        self.nd += w;
        self.nn += 1.0;
        self.div += mi * (f * tm.vd[e]);
    }

    /// j's view of its force sums ([`FAcc::fluid_pair`] and [`FAcc::fluid_terms`] add to it).
    #[inline(always)]
    fn force(&mut self) -> FView<'_> {
        FView {
            acc: &mut self.acc,
            dedt: &mut self.dedt,
            vsig: &mut self.vsig,
        }
    }

    /// Adds i's own sums after its pairs.
    fn add_own(&mut self, d: &DAcc, f: &FAcc) {
        self.nd += d.nd;
        self.nn += d.nn as f64;
        self.div += d.div;
        for c in 0..3 {
            self.acc[c] += f.acc[c];
        }
        self.dedt += f.dedt;
        if f.vsig > self.vsig {
            self.vsig = f.vsig;
        }
    }

    fn add(&mut self, o: &UAcc) {
        let (d, f) = o.split();
        self.add_own(&d, &f);
    }

    fn split(&self) -> (DAcc, FAcc) {
        (
            DAcc {
                nd: self.nd,
                div: self.div,
                nn: self.nn as u32,
                ..DAcc::default()
            },
            FAcc {
                acc: self.acc,
                dedt: self.dedt,
                vsig: self.vsig,
            },
        )
    }
}

/// i's own sums in eight lanes, `first` in lane 0. Entry e of a list (the fluid list, then the
/// walls and images, each from 0) goes to lane e mod 8, as the eight-lane loops add them, and
/// [`tree`] adds the lanes up in one fixed order: the same bits with and without the lanes.
fn lanes8<T: Copy + Default>(first: T) -> [T; 8] {
    let mut l = [T::default(); 8];
    l[0] = first;
    l
}

/// The sum of eight lanes, ((0 + 4) + (2 + 6)) + ((1 + 5) + (3 + 7)).
fn tree<T: Copy>(l: &[T; 8], add: impl Fn(&mut T, &T)) -> T {
    let pair = |a: T, b: &T| {
        let mut s = a;
        add(&mut s, b);
        s
    };
    let p = [0, 1, 2, 3].map(|k| pair(l[k], &l[k + 4]));
    pair(pair(p[0], &p[2]), &pair(p[1], &p[3]))
}

impl simd::Own8 {
    /// The lanes as [`DAcc`]s and [`FAcc`]s, `count` entries (with i itself) in lane 0.
    fn split(&self, count: u32) -> ([DAcc; 8], [FAcc; 8]) {
        let d = std::array::from_fn(|l| DAcc {
            nd: self.nd[l],
            div: self.div[l],
            nn: if l == 0 { count } else { 0 },
            ..DAcc::default()
        });
        let f = std::array::from_fn(|l| FAcc {
            acc: [self.acc[0][l], self.acc[1][l], self.acc[2][l]],
            dedt: self.dedt[l],
            vsig: self.vsig[l],
        });
        (d, f)
    }
}

/// `f` with the signature that ties the rows it returns to the terms it is lent.
fn lend<F>(f: F) -> F
where
    F: for<'a> Fn(simd::ForceOwn, &[u32], &Soa, &'a mut Terms) -> Rows<'a>,
{
    f
}

/// The force sums of the other particle of a pair, wherever they are kept.
struct FView<'a> {
    acc: &'a mut [f64; 3],
    dedt: &'a mut f64,
    vsig: &'a mut f64,
}

impl<'a> From<&'a mut FAcc> for FView<'a> {
    fn from(f: &'a mut FAcc) -> FView<'a> {
        FView {
            acc: &mut f.acc,
            dedt: &mut f.dedt,
            vsig: &mut f.vsig,
        }
    }
}

/// Buffers of the pair passes, kept from evaluation to evaluation.
#[derive(Debug, Default)]
pub(super) struct PairWork {
    /// Walls in use and ghosts, binned with the fluid's cell size.
    grid_w: Grid,
    /// `grid_w` holds the walls alone, for this (cell size bits, number of walls): kept.
    walls_only: Option<(u64, usize)>,
    pts_w: Vec<[f64; 3]>,
    src_w: Vec<Src>,
    /// Records of the fluid in fluid-grid slot order, and of walls and ghosts in `grid_w` order.
    recs_f: Vec<Rec>,
    recs_w: Vec<Rec>,
    /// Positions, velocities and masses of the same, one array per component (candidate
    /// scans and pair terms).
    soa_f: Soa,
    soa_w: Soa,
    /// The inner loops (`simd`) of this evaluation.
    fast: simd::Lanes,
    /// Per fluid slot: the later fluid slots within the support, and the walls and ghosts
    /// within it, each with (F, 1/r).
    half: Vec<Nbrs>,
    side: Vec<Nbrs>,
    /// Per slot of `grid_w`: the wall's index in `phys.wall_used` (u32::MAX for a ghost) and
    /// its normal (zero for a ghost), for the walls' Shepard sums (one load per pair instead of
    /// four dependent ones).
    slot_u: Vec<u32>,
    slot_normal: Vec<[f64; 3]>,
    /// The walls' Shepard sums (fluid part), one per wall in use.
    wall_sums: Vec<([f64; 6], bool)>,
    block: usize,
    window: usize,
    dpart: Vec<Vec<DAcc>>,
    fpart: Vec<Vec<FAcc>>,
    /// Both passes' partial sums in one sweep ([`both`]).
    upart: Vec<Vec<UAcc>>,
    /// Walls alone: per fluid particle (by index), the walls within the support and a skin of
    /// where it was when they were found ([`Near`]), for this (cell size bits, number of
    /// walls, support bits).
    near: Vec<Near>,
    near_key: Option<(u64, usize, u64)>,
    /// Fluid pairs kept from evaluation to evaluation (Verlet lists, [`fluid_grid`]): per
    /// fluid slot of `grid_a`, the later slots within the support plus [`super::LIST_SKIN`] of the
    /// positions `at`, where `grid_a` and these lists were built.
    kept: Vec<Vec<u32>>,
    /// Positions (by particle) at which `grid_a` and `kept` were built; empty: none yet.
    pub(super) at: Vec<[f64; 3]>,
    /// `grid_a` and `kept` were built from `at` for this (list radius bits, cell bits, n).
    kept_key: Option<(u64, u64, usize)>,
    /// `at` was set from a checkpoint: `grid_a` and `kept` are built again from it.
    pub(super) stale: bool,
    /// `kept` is to be built from `at` in [`prepare`] (the grid was just built).
    rebuild: bool,
    /// Sorted positions `at` (the candidate scan of a build).
    soa_at: Soa,
    /// Number of builds of `kept` so far (diagnostics).
    pub(super) builds: u64,
}

/// The walls (slots of `grid_w`, ascending) within the support plus [`SKIN`] of `at`.
#[derive(Debug, Clone)]
struct Near {
    at: [f64; 3],
    cand: Vec<u32>,
}

impl Default for Near {
    fn default() -> Near {
        Near {
            at: [f64::NAN; 3],
            cand: Vec::new(),
        }
    }
}

/// The skin of the kept wall candidates, in h: a particle that moved less than this since its
/// walls were found has every wall now within its support among them.
const SKIN: f64 = 0.2;

/// Radius of the kept pair lists: the support plus the skin.
fn list_radius(h: f64) -> f64 {
    (SUPPORT + LIST_SKIN) * h
}

/// The fluid's cell grid for the pair passes: kept with the pair lists built on it while every
/// particle stays within half of [`super::LIST_SKIN`] of where it was at the build (`at`), else built
/// afresh at the current positions (and the lists with it, in [`prepare`]). Whether the lists
/// are kept is a function of the positions and `at` alone, and `at` goes into the checkpoint
/// (a resumed run builds the same grid from it): the same bits with or without a resume.
/// Built at every evaluation with the mirror boundary (its images search the fluid grid at
/// the current positions) or when told ([`Workspace::fresh_lists`]).
pub(super) fn fluid_grid(phys: &Physics, ws: &mut Workspace, stage: &Stage, cell: f64) {
    let n = stage.len();
    let h = phys.fixed_h.expect("pair passes need a fixed h");
    let far = list_radius(h);
    let key = (far.to_bits(), cell.to_bits(), n);
    let pw = &mut ws.pairs;
    let fresh = ws.fresh_lists || (phys.mirror && !ws.mesh_nodes.is_empty());
    // Moved less than half the skin, less a margin over the rounding of the distance.
    let lim = 0.5 * LIST_SKIN * h * 0.99;
    let holds = !fresh
        && pw.kept_key == Some(key)
        && pw.at.len() == n
        && stage.x.iter().zip(&pw.at).all(|(x, a)| {
            let d = [x[0] - a[0], x[1] - a[1], x[2] - a[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= lim * lim
        });
    if holds && !pw.stale {
        return;
    }
    if !holds {
        pw.at.clear();
        pw.at.extend_from_slice(&stage.x);
    }
    ws.grid_a.build_cells(&pw.at, cell);
    pw.kept_key = Some(key);
    pw.stale = false;
    pw.rebuild = true;
}

/// Block size and forward window for `n` fluid slots of `grid`, query radius `radius`.
fn blocks(grid: &Grid, n: usize, radius: f64) -> (usize, usize) {
    let window = grid.forward_window(radius).min(n);
    (window.max(64), window)
}

/// Runs `f(start, half, side, part)` for every block of `block` fluid slots, in parallel on
/// `pool` for large sets; `part` is the block's partial sums, zeroed and sized to cover its
/// slots and the `window` after them (within the `n` slots).
#[allow(clippy::too_many_arguments)]
fn for_blocks<P: Clone + Default + Send>(
    pool: Option<&rayon::ThreadPool>,
    n: usize,
    block: usize,
    window: usize,
    half: &mut [Nbrs],
    side: &mut [Nbrs],
    parts: &mut [Vec<P>],
    f: impl Fn(usize, &mut [Nbrs], &mut [Nbrs], &mut [P]) + Sync + Send,
) {
    let run = |k: usize, h: &mut [Nbrs], sd: &mut [Nbrs], part: &mut Vec<P>| {
        let start = k * block;
        part.clear();
        part.resize((start + block + window).min(n) - start, P::default());
        f(start, h, sd, part)
    };
    match pool {
        Some(p) if n >= PARALLEL_MIN && parts.len() > 1 => p.install(|| {
            half.par_chunks_mut(block)
                .zip(side.par_chunks_mut(block))
                .zip(parts.par_iter_mut())
                .enumerate()
                .for_each(|(k, ((h, sd), part))| run(k, h, sd, part))
        }),
        _ => half
            .chunks_mut(block)
            .zip(side.chunks_mut(block))
            .zip(parts.iter_mut())
            .enumerate()
            .for_each(|(k, ((h, sd), part))| run(k, h, sd, part)),
    }
}

/// The blocks whose partial sums cover slot `s`, in order.
#[inline]
fn covering(s: usize, block: usize, window: usize, blocks: usize) -> std::ops::Range<usize> {
    let first = if s < window + block {
        0
    } else {
        (s - window) / block
    };
    first..(s / block + 1).min(blocks)
}

/// Records, grid and buffers for the pair passes (after the fluid grid, the walls and the
/// ghosts of [`super::prepare`]).
pub(super) fn prepare(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    cell: f64,
) {
    let n = stage.len();
    let h = phys.fixed_h.expect("pair passes need a fixed h");
    let rad = SUPPORT * h;
    let pw = &mut ws.pairs;
    // Without ghosts the points of `grid_w` are the walls in use, which never move: their grid
    // is built once (per cell size) and kept.
    let key = (cell.to_bits(), phys.wall_used.len());
    if !(ws.ghosts.is_empty() && pw.walls_only == Some(key)) {
        pw.pts_w.clear();
        pw.src_w.clear();
        for &w in &phys.wall_used {
            pw.pts_w.push(phys.walls[w as usize].position);
            pw.src_w.push(Src::Wall(w));
        }
        for (g, gh) in ws.ghosts.iter().enumerate() {
            pw.pts_w.push(gh.x);
            pw.src_w.push(Src::Ghost(g as u32));
        }
        pw.grid_w.build_cells(&pw.pts_w, cell);
        pw.soa_w.set_points(&pw.pts_w, &pw.grid_w.order);
        pw.slot_u.clear();
        pw.slot_normal.clear();
        // Point k of `pts_w` is wall `phys.wall_used[k]`, the ghosts follow.
        for &k in &pw.grid_w.order {
            let (u, normal) = match pw.src_w[k as usize] {
                Src::Wall(w) => (k, phys.walls[w as usize].normal),
                _ => (u32::MAX, [0.0; 3]),
            };
            pw.slot_u.push(u);
            pw.slot_normal.push(normal);
        }
        pw.walls_only = ws.ghosts.is_empty().then_some(key);
    }
    pw.fast = ws
        .lanes
        .map_or(simd::Lanes::best(), |l| l.min(simd::Lanes::best()));
    // Each fluid particle's walls and ghosts within its support (positions only).
    pw.side.resize_with(n, Nbrs::default);
    let rl2 = rad * rad;
    let (grid_a, grid_w, soa_w, fast) = (&ws.grid_a, &pw.grid_w, &pw.soa_w, pw.fast);
    let order_w = &grid_w.order;
    let walls = !phys.wall_used.is_empty();
    let kc = simd::KConst::new(&phys.kernel, &phys.kernel.at(h));
    // Walls alone (their grid kept): each particle's walls within its support and a skin are
    // kept while it stays within the skin of where they were found (the RK4 stages and the
    // next steps), and its side list is those within the support — a fresh scan's list in the
    // same (slot) order, since the scan too meets the walls in slot order.
    let keep = ws.ghosts.is_empty() && !ws.fresh_walls;
    if keep {
        let key = (cell.to_bits(), phys.wall_used.len(), rad.to_bits());
        if pw.near_key != Some(key) || pw.near.len() != n {
            pw.near.clear();
            pw.near.resize_with(n, Near::default);
            pw.near_key = Some(key);
        }
        let skin = SKIN * h;
        // Found within rad + 1.01 skin: a margin over the rounding of the moved distance.
        let (far, skin2) = (rad + 1.01 * skin, skin * skin);
        let refresh = |i: usize, nb: &mut Near| {
            let xi = stage.x[i];
            let d = [xi[0] - nb.at[0], xi[1] - nb.at[1], xi[2] - nb.at[2]];
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= skin2 {
                return; // NaN (never found) fails the test too
            }
            nb.at = xi;
            let mut c = 0;
            grid_w.for_each_row_within(xi, far, |r| {
                c = simd::scan(fast, xi, r, soa_w, far * far, &mut nb.cand, c)
            });
        };
        for_each(pool, &mut pw.near, refresh);
    }
    let near = &pw.near;
    let side_of = |s: usize, sl: &mut Nbrs| {
        let i = grid_a.order[s] as usize;
        let xi = stage.x[i];
        if keep {
            simd::filter(fast, xi, &near[i].cand, soa_w, rl2, &mut sl.slot);
        } else {
            sl.slot.clear();
            let mut c = 0;
            grid_w.for_each_row_within(xi, rad, |r| {
                c = simd::scan(fast, xi, r, soa_w, rl2, &mut sl.slot, c)
            });
        }
        if walls {
            simd::shepard(fast, &kc, xi, &sl.slot, soa_w, &mut sl.w);
        }
    };
    for_each(pool, &mut pw.side, side_of);
    // The walls' Shepard sums from the same pairs, transposed: fluid slots in order, which is
    // the order a wall's own search would meet them in (same sums, same bits).
    if walls {
        let sums = &mut pw.wall_sums;
        sums.clear();
        sums.resize(phys.wall_used.len(), ([0.0; 6], false));
        let (slot_u, slot_normal) = (&pw.slot_u, &pw.slot_normal);
        for (s, sl) in pw.side.iter().enumerate() {
            let l = walls::FluidAt::of(phys, stage, grid_a.order[s] as usize);
            for (&t, &w_of_r) in sl.slot.iter().zip(&sl.w) {
                let u = slot_u[t as usize];
                if u == u32::MAX {
                    continue;
                }
                let e = &mut sums[u as usize];
                l.add_to(slot_normal[t as usize], w_of_r, &mut e.0);
                e.1 = true;
            }
        }
        walls::finish(phys, sums, &mut ws.walls);
        // A wall left inactive (no weight) takes no part in the sums. Every wall of a side list
        // was reached; one that ended inactive (its weights summed to zero: fluid only at the
        // support's edge) is rare, and without one the lists stand as they are.
        let active = &ws.walls.active;
        let dropped = sums
            .iter()
            .zip(&phys.wall_used)
            .any(|(e, &w)| e.1 && !active[w as usize]);
        if dropped {
            let src_w = &pw.src_w;
            for sl in pw.side.iter_mut() {
                sl.slot
                    .retain(|&t| match src_w[order_w[t as usize] as usize] {
                        Src::Wall(w) => active[w as usize],
                        _ => true,
                    });
            }
        }
    }
    // Every field of every record is written below or by `fill_records`: no clearing.
    pw.recs_f.resize(n, Rec::default());
    let order = &ws.grid_a.order;
    for_each(pool, &mut pw.recs_f, |slot, r| {
        let i = order[slot] as usize;
        r.x = stage.x[i];
        r.v = stage.v[i];
        r.m = phys.mass[i];
        r.h = h;
        r.conducts = 1.0;
    });
    pw.recs_w.resize(pw.pts_w.len(), Rec::default());
    let (order_w, pts_w, src_w) = (&pw.grid_w.order, &pw.pts_w, &pw.src_w);
    let (walls, ghosts) = (&ws.walls, &ws.ghosts);
    for_each(pool, &mut pw.recs_w, |slot, r| {
        let k = order_w[slot] as usize;
        r.x = pts_w[k];
        r.h = h;
        match src_w[k] {
            Src::Wall(w) => {
                let w = w as usize;
                r.v = walls.v[w];
                r.m = walls.rho[w] * phys.wall_volume[w];
                r.conducts = 0.0;
            }
            Src::Ghost(g) => {
                let gh = ghosts[g as usize];
                r.v = gh.v;
                r.m = phys.mass[gh.src as usize];
                r.conducts = 1.0;
            }
            Src::Fluid(_) => unreachable!("no fluid among the walls and ghosts"),
        }
    });
    pw.soa_f.set_records(&pw.recs_f);
    pw.soa_w.set_records(&pw.recs_w);
    if pw.rebuild {
        // The kept lists: each slot's later slots within the list radius at `at`.
        let far = list_radius(h);
        let grid_a = &ws.grid_a;
        pw.soa_at.set_points(&pw.at, &grid_a.order);
        let (at, soa_at) = (&pw.at, &pw.soa_at);
        pw.kept.resize_with(n, Vec::new);
        for_each(pool, &mut pw.kept, |s, list| {
            let xi = at[grid_a.order[s] as usize];
            later_within(grid_a, fast, soa_at, xi, far, far * far, s, list);
        });
        // A kept pair reaches no farther forward than the list radius did at the build.
        (pw.block, pw.window) = blocks(grid_a, n, far);
        pw.rebuild = false;
        pw.builds += 1;
    }
    let nb = n.div_ceil(pw.block).max(1);
    pw.half.resize_with(n, Nbrs::default);
    pw.side.resize_with(n, Nbrs::default);
    pw.dpart.resize_with(nb, Vec::new);
    pw.fpart.resize_with(nb, Vec::new);
    pw.upart.resize_with(nb, Vec::new);
    pw.dpart.truncate(nb);
    pw.fpart.truncate(nb);
    pw.upart.truncate(nb);
}

impl DAcc {
    /// i's own term (r = 0).
    fn own(mi: f64, w0: f64) -> DAcc {
        DAcc {
            rho: mi * w0,
            nd: w0,
            nn: 1,
            ..DAcc::default()
        }
    }

    /// The density terms of a fluid pair, entry `e` of `tm`: i's (mass `mi`) into `self`,
    /// j's into `other`.
    #[inline(always)]
    fn fluid_pair<const CURL: bool>(&mut self, other: &mut DAcc, tm: &Rows, e: usize, mi: f64) {
        let (w, f) = (tm.w[e], tm.f[e]);
        let vd = f * tm.vd[e];
        let mj = tm.m[e];
        self.rho += mj * w;
        self.nd += w;
        self.nn += 1;
        self.div += mj * vd;
        other.rho += mi * w;
        other.nd += w;
        other.nn += 1;
        other.div += mi * vd;
        if CURL {
            for c in 0..3 {
                let cr = f * tm.cr[c][e];
                self.curl[c] += mj * cr;
                other.curl[c] += mi * cr;
            }
        }
    }

    /// i's density terms of a fluid pair without the summed ρ (the one sweep's part of
    /// [`DAcc::fluid_pair`]: continuity, no curl).
    #[inline(always)]
    fn fluid_half(&mut self, tm: &Rows, e: usize) {
        self.fluid_half_by(tm, e, tm.m[e]);
    }

    /// [`DAcc::fluid_half`] with j weighted by `wj` (its mass, or its volume m/ρ in the
    /// multiphase formulation).
    #[inline(always)]
    fn fluid_half_by(&mut self, tm: &Rows, e: usize, wj: f64) {
        let (w, f) = (tm.w[e], tm.f[e]);
        self.nd += w;
        self.nn += 1;
        self.div += wj * (f * tm.vd[e]);
    }

    /// The density terms of a wall or image weighted by its volume `vw` (multiphase: no
    /// summed ρ, no curl).
    #[inline(always)]
    fn side_by_volume(&mut self, tm: &Rows, e: usize, vw: f64) {
        let (w, f) = (tm.w[e], tm.f[e]);
        self.nd += w;
        self.nn += 1;
        self.div += (vw * f) * tm.vd[e];
    }

    /// The density terms of a wall or image, entry `e` of `tm`: on i alone.
    #[inline(always)]
    fn side_pair<const CURL: bool>(&mut self, tm: &Rows, e: usize) {
        let (w, f) = (tm.w[e], tm.f[e]);
        let mf = tm.m[e] * f;
        self.rho += tm.m[e] * w;
        self.nd += w;
        self.nn += 1;
        self.div += mf * tm.vd[e];
        if CURL {
            for c in 0..3 {
                self.curl[c] += mf * tm.cr[c][e];
            }
        }
    }

    fn add(&mut self, o: &DAcc) {
        self.rho += o.rho;
        self.nd += o.nd;
        self.nn += o.nn;
        self.div += o.div;
        for c in 0..3 {
            self.curl[c] += o.curl[c];
        }
    }

    /// The particle's density-pass values from its total (`rho`: the state's, used unless
    /// the density is summed). `multiphase`: the divergence sum is Σ V_j v_ij·∇W, and
    /// dρ/dt = ρ_i times it.
    fn out(&self, summation: bool, multiphase: bool, rho: f64, h: f64, count: usize) -> DensOut {
        let c = self.curl;
        DensOut {
            rho: if summation { self.rho } else { rho },
            h,
            omega: 1.0,
            nd: self.nd,
            nn: self.nn.saturating_sub(1),
            div_sum: if multiphase { rho * self.div } else { self.div },
            curl: (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt(),
            count: count as u32,
            status: 0,
        }
    }
}

/// One pair as seen from i: x_ij, r², v_ij·x_ij, F and 1/r.
#[derive(Debug, Clone, Copy)]
struct Pair {
    d: [f64; 3],
    r2: f64,
    vr: f64,
    f: f64,
    inv_r: f64,
}

impl Rows<'_> {
    /// Entry `e` (computed with `geo`).
    #[inline(always)]
    fn pair(&self, e: usize) -> Pair {
        Pair {
            d: [self.d[0][e], self.d[1][e], self.d[2][e]],
            r2: self.r2[e],
            vr: self.vd[e],
            f: self.f[e],
            inv_r: self.inv_r[e],
        }
    }
}

impl FAcc {
    /// i's sums before its pairs (sound speed `ci`).
    fn start(ci: f64) -> FAcc {
        FAcc {
            vsig: 2.0 * ci,
            ..FAcc::default()
        }
    }

    /// The force terms of a fluid pair, i = `me`, j = `rec`: i's into `self`, j's into `other`.
    #[inline(always)]
    fn fluid_pair<const VISC: bool, const COND: bool>(
        &mut self,
        other: FView,
        ctx: &PairCtx,
        me: &Rec,
        rec: &Rec,
        p: Pair,
    ) {
        let Pair {
            d,
            r2,
            vr,
            f,
            inv_r,
        } = p;
        let (ci, mi) = (me.c, me.m);
        let pi_visc = if VISC {
            let aij = 0.5 * (me.alpha + rec.alpha);
            rec.viscosity(ctx.beta_ratio, me.h, vr, r2, ci, me.rho, aij)
        } else {
            0.0
        };
        let pp = me.pressure_pair(rec, ctx.multiphase, ctx.vcap);
        let b = (pp + pi_visc) * f;
        let (bi, bj) = (rec.m * b, mi * b);
        for c in 0..3 {
            self.acc[c] -= bi * d[c];
            other.acc[c] += bj * d[c];
        }
        if ctx.multiphase {
            // The pressure work shared as V_i² p_i : V_j² p_j (each particle's −p dV: a share
            // that vanishes with the particle's own pressure, so the work never takes more than
            // a particle's internal energy), the viscous heat in halves.
            let si = me.work_share(rec, ctx.vcap);
            let hv = 0.5 * pi_visc;
            self.dedt += rec.m * ((si * pp + hv) * f) * vr;
            *other.dedt += mi * (((1.0 - si) * pp + hv) * f) * vr;
        } else {
            // Each particle's own p dV: e_i gains P_i (+ half the viscous heat), so a
            // particle's internal energy changes in proportion to itself in pure compression
            // or expansion and cannot be driven negative by a neighbour's pressure.
            self.dedt += rec.m * ((me.pterm + 0.5 * pi_visc) * f) * vr;
            *other.dedt += mi * ((rec.pterm + 0.5 * pi_visc) * f) * vr;
        }
        if COND {
            let rhob = 0.5 * (me.rho + rec.rho);
            let vu = ((me.p - rec.p).abs() / rhob).sqrt();
            let q = ctx.cond * vu * (me.e - rec.e) / rhob * f * (r2 * inv_r);
            self.dedt += rec.m * q;
            *other.dedt -= mi * q;
        }
        let w = vr * inv_r;
        let vs = ci + rec.c - ctx.beta_sig * w.min(0.0);
        if vs > self.vsig {
            self.vsig = vs;
        }
        if vs > *other.vsig {
            *other.vsig = vs;
        }
    }

    /// The force terms of a wall or image `rec` on i = `me`.
    #[inline(always)]
    fn side_pair<const VISC: bool, const COND: bool>(
        &mut self,
        ctx: &PairCtx,
        me: &Rec,
        rec: &Rec,
        p: Pair,
    ) {
        let Pair {
            d,
            r2,
            vr,
            f,
            inv_r,
        } = p;
        let (vi, ci) = (me.v, me.c);
        let pi_visc = if VISC {
            let aij = rec.pair_alpha(me.alpha);
            rec.viscosity(ctx.beta_ratio, me.h, vr, r2, ci, me.rho, aij)
        } else {
            0.0
        };
        let s = if ctx.multiphase && rec.conducts == 0.0 {
            // A wall mirrors i (p̃ = p_i, mass ρ_i V_w): its pressure extrapolated from the gas
            // around it may be a much denser gas's (the tank's at the outlet), whose push, paid
            // from i's internal energy (the wall does no work), would exceed a light
            // particle's.
            let (vi, vw) = (me.vol(ctx.vcap), rec.vol(ctx.vcap));
            ((vi * vi + vw * vw) * me.p / me.m + rec.m * pi_visc) * f
        } else {
            rec.m * (me.pressure_pair(rec, ctx.multiphase, ctx.vcap) + pi_visc) * f
        };
        for c in 0..3 {
            self.acc[c] -= s * d[c];
        }
        if rec.conducts == 0.0 {
            // A fixed wall does no work on the gas (see the gather pass).
            self.dedt += s * (vi[0] * d[0] + vi[1] * d[1] + vi[2] * d[2]);
        } else if ctx.multiphase {
            // An image: i's share of the pressure work as for a fluid pair.
            let si = me.work_share(rec, ctx.vcap);
            let pp = me.pressure_pair(rec, true, ctx.vcap);
            self.dedt += rec.m * ((si * pp + 0.5 * pi_visc) * f) * vr;
        } else {
            self.dedt += rec.m * ((me.pterm + 0.5 * pi_visc) * f) * vr;
        }
        if COND {
            let rhob = 0.5 * (me.rho + rec.rho);
            let vu = ((me.p - rec.p).abs() / rhob).sqrt();
            self.dedt +=
                rec.conducts * rec.m * ctx.cond * vu * (me.e - rec.e) / rhob * f * (r2 * inv_r);
        }
        let w = vr * inv_r;
        let vs = ci + rec.c - ctx.beta_sig * w.min(0.0);
        if vs > self.vsig {
            self.vsig = vs;
        }
    }

    /// [`FAcc::fluid_pair`] of an inviscid pair from its terms, entry `e` of `tm`.
    #[inline(always)]
    fn fluid_terms(&mut self, other: FView, tm: &Rows, e: usize) {
        for c in 0..3 {
            self.acc[c] -= tm.fi[c][e];
            other.acc[c] += tm.fj[c][e];
        }
        self.dedt += tm.ei[e];
        *other.dedt += tm.ej[e];
        let vs = tm.vs[e];
        if vs > self.vsig {
            self.vsig = vs;
        }
        if vs > *other.vsig {
            *other.vsig = vs;
        }
    }

    /// [`FAcc::side_pair`] of an inviscid wall or image from its terms, entry `e` of `tm`.
    #[inline(always)]
    fn side_terms(&mut self, tm: &Rows, e: usize) {
        for c in 0..3 {
            self.acc[c] -= tm.fi[c][e];
        }
        self.dedt += tm.ei[e];
        if tm.vs[e] > self.vsig {
            self.vsig = tm.vs[e];
        }
    }

    fn add(&mut self, o: &FAcc) {
        for c in 0..3 {
            self.acc[c] += o.acc[c];
        }
        self.dedt += o.dedt;
        if o.vsig > self.vsig {
            self.vsig = o.vsig;
        }
    }

    fn out(&self, energy: bool) -> ForceOut {
        ForceOut {
            acc: self.acc,
            dedt: if energy { self.dedt } else { 0.0 },
            vsig: self.vsig,
        }
    }
}

/// The later fluid slots than `s` within √`rl2` of `xi` (each pair once), into `out`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn later_within(
    grid: &Grid,
    fast: simd::Lanes,
    soa: &Soa,
    xi: [f64; 3],
    rad: f64,
    rl2: f64,
    s: usize,
    out: &mut Vec<u32>,
) {
    out.clear();
    let mut c = 0;
    grid.for_each_row_after(xi, rad, s, |r| {
        c = simd::scan(fast, xi, r, soa, rl2, out, c)
    });
}

/// Each particle's total of `parts` (the covering blocks' partials in block order), by its
/// index `i` and slot `s`.
fn totals<P: Clone + Default + Send + Sync, O: Send + Default + Clone>(
    pool: Option<&rayon::ThreadPool>,
    grid: &Grid,
    parts: &[Vec<P>],
    (block, window): (usize, usize),
    add: impl Fn(&mut P, &P) + Sync + Send,
    finish: impl Fn(usize, usize, &P) -> O + Sync + Send,
    out: &mut Vec<O>,
) {
    let nb = parts.len();
    out.clear();
    out.resize(grid.order.len(), O::default());
    for_each(pool, out, |i, o| {
        let s = grid.slot[i] as usize;
        let mut t = P::default();
        for b in covering(s, block, window, nb) {
            if let Some(p) = parts[b].get(s - b * block) {
                add(&mut t, p);
            }
        }
        *o = finish(i, s, &t);
    });
}

/// Density pass: `ws.dens` per particle, and the pair lists for the force pass.
pub(super) fn density(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
) {
    if matches!(phys.viscosity.switch, ViscositySwitch::Balsara) {
        density_with::<true>(phys, pool, ws, stage)
    } else {
        density_with::<false>(phys, pool, ws, stage)
    }
}

fn density_with<const CURL: bool>(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
) {
    let h = phys.fixed_h.expect("pair passes need a fixed h");
    let k = phys.kernel;
    let a = k.at(h);
    let w0 = k.w_at(&a, 0.0);
    let rad = SUPPORT * h;
    let rl2 = rad * rad;
    let grid_a = &ws.grid_a;
    let pw = &mut ws.pairs;
    let (block, window) = (pw.block, pw.window);
    let kept = &pw.kept;
    let recs_f = &pw.recs_f;
    let (soa_f, soa_w, fast) = (&pw.soa_f, &pw.soa_w, pw.fast);
    let kc = simd::KConst::new(&k, &a);
    for_blocks(
        pool,
        stage.len(),
        block,
        window,
        &mut pw.half,
        &mut pw.side,
        &mut pw.dpart,
        |start, half, side, part| {
            TERMS.with(|tm| {
                let tm = &mut *tm.borrow_mut();
                for (o, (hl, sl)) in half.iter_mut().zip(side.iter_mut()).enumerate() {
                    let s = start + o;
                    let (xi, mi, vi) = (recs_f[s].x, recs_f[s].m, recs_f[s].v);
                    simd::filter(fast, xi, &kept[s], soa_f, rl2, &mut hl.slot);
                    let mut own = lanes8(DAcc::own(mi, w0));
                    let tr = simd::terms(
                        fast, CURL, false, None, &kc, xi, vi, &hl.slot, soa_f, &mut *tm,
                    );
                    hl.geo.clear();
                    for (e, &t) in hl.slot.iter().enumerate() {
                        hl.geo.push([tr.f[e], tr.inv_r[e]]);
                        own[e & 7].fluid_pair::<CURL>(&mut part[t as usize - start], &tr, e, mi);
                    }
                    let tr = simd::terms(
                        fast, CURL, false, None, &kc, xi, vi, &sl.slot, soa_w, &mut *tm,
                    );
                    sl.geo.clear();
                    for e in 0..sl.slot.len() {
                        sl.geo.push([tr.f[e], tr.inv_r[e]]);
                        own[e & 7].side_pair::<CURL>(&tr, e);
                    }
                    part[o].add(&tree(&own, DAcc::add));
                }
            })
        },
    );
    let (half, side) = (&pw.half, &pw.side);
    let count = |s: usize| half[s].slot.len() + side[s].slot.len();
    totals(
        pool,
        grid_a,
        &pw.dpart,
        (block, window),
        DAcc::add,
        |i, s, t| t.out(phys.summation, false, stage.rho[i], h, count(s)),
        &mut ws.dens,
    );
}

/// True if the density and force sums can share one pass ([`both`]): the force needs none of
/// the density sums where ρ is integrated (continuity: ρ, hence p, c and P, are the state's)
/// and no switch reads ∇·v or ∇×v of this evaluation (Balsara).
pub(super) fn fused(phys: &Physics) -> bool {
    !phys.summation && !matches!(phys.viscosity.switch, ViscositySwitch::Balsara)
}

/// Density and force pass in one sweep ([`fused`] schemes, records filled from the state):
/// `ws.dens` and `ws.force` per particle. Each pair's terms are computed once for both, and
/// every sum meets the same terms in the same order as in the two passes: the same bits.
pub(super) fn both(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    ctx: &PairCtx,
) {
    let visc_on = phys.viscosity.alpha > 0.0;
    let cond = phys.viscosity.conductivity > 0.0;
    let f = match (visc_on, cond) {
        (false, false) => both_with::<false, false>,
        (true, false) => both_with::<true, false>,
        (false, true) => both_with::<false, true>,
        (true, true) => both_with::<true, true>,
    };
    f(phys, pool, ws, stage, ctx)
}

fn both_with<const VISC: bool, const COND: bool>(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    ctx: &PairCtx,
) {
    let h = phys.fixed_h.expect("pair passes need a fixed h");
    let k = phys.kernel;
    let a = k.at(h);
    let w0 = k.w_at(&a, 0.0);
    let rad = SUPPORT * h;
    let rl2 = rad * rad;
    let grid_a = &ws.grid_a;
    let pw = &mut ws.pairs;
    let (block, window) = (pw.block, pw.window);
    let kept = &pw.kept;
    let (recs_f, recs_w) = (&pw.recs_f, &pw.recs_w);
    let (soa_f, soa_w, fast) = (&pw.soa_f, &pw.soa_w, pw.fast);
    let kc = simd::KConst::new(&k, &a);
    let mp = ctx.multiphase;
    for_blocks(
        pool,
        stage.len(),
        block,
        window,
        &mut pw.half,
        &mut pw.side,
        &mut pw.upart,
        |start, half, side, part| {
            // The lists are not kept (the one sweep is their only use): one per thread.
            CAND.with(|cand| {
                TERMS.with(|tm| {
                    let (list, tm) = (&mut *cand.borrow_mut(), &mut *tm.borrow_mut());
                    for (o, sl) in side.iter().enumerate().take(half.len()) {
                        let s = start + o;
                        let me = &recs_f[s];
                        let (xi, vi, mi) = (me.x, me.v, me.m);
                        simd::filter(fast, xi, &kept[s], soa_f, rl2, list);
                        let (dn, fo) = (DAcc::own(mi, w0), FAcc::start(me.c));
                        let (mut dn, mut fo) = (lanes8(dn), lanes8(fo));
                        let side = &sl.slot;
                        if COND || mp {
                            // Conductivity or the multiphase formulation: the scalar per-pair
                            // code on the pair terms (multiphase: neighbours weighted by m/ρ).
                            let tr = simd::terms(
                                fast, false, true, None, &kc, xi, vi, list, soa_f, &mut *tm,
                            );
                            let vol_i = me.vol(ctx.vcap);
                            for (e, &t) in list.iter().enumerate() {
                                let t = t as usize;
                                let rec = &recs_f[t];
                                let other = &mut part[t - start];
                                if mp {
                                    dn[e & 7].fluid_half_by(&tr, e, rec.vol(ctx.vcap));
                                    other.fluid_density(&tr, e, vol_i);
                                } else {
                                    dn[e & 7].fluid_half(&tr, e);
                                    other.fluid_density(&tr, e, mi);
                                }
                                let p = tr.pair(e);
                                if p.r2 != 0.0 {
                                    let f = &mut fo[e & 7];
                                    f.fluid_pair::<VISC, COND>(other.force(), ctx, me, rec, p);
                                }
                            }
                            let tr = simd::terms(
                                fast, false, true, None, &kc, xi, vi, side, soa_w, &mut *tm,
                            );
                            for (e, &t) in side.iter().enumerate() {
                                let rec = &recs_w[t as usize];
                                if mp {
                                    dn[e & 7].side_by_volume(&tr, e, rec.vol(ctx.vcap));
                                } else {
                                    dn[e & 7].side_pair::<false>(&tr, e);
                                }
                                let p = tr.pair(e);
                                if p.r2 != 0.0 {
                                    fo[e & 7].side_pair::<VISC, COND>(ctx, me, rec, p);
                                }
                            }
                        } else {
                            // The force terms (and Π_ij) come with the pair terms: the
                            // operations of `FAcc::fluid_pair`/`side_pair`, the sums in order.
                            let mut own = simd::ForceOwn {
                                pterm: me.pterm,
                                c: me.c,
                                m: mi,
                                v: vi,
                                beta_sig: ctx.beta_sig,
                                side: false,
                                visc: VISC.then_some(simd::ViscOwn {
                                    alpha: me.alpha,
                                    rho: me.rho,
                                    h: me.h,
                                    beta_ratio: ctx.beta_ratio,
                                }),
                            };
                            let mut o8 = simd::Own8::default();
                            o8.nd[0] = dn[0].nd;
                            o8.vsig[0] = fo[0].vsig;
                            let lanes = simd::sweep(
                                fast, own, &kc, xi, vi, list, soa_f, &mut o8, part, start,
                            ) && {
                                own.side = true;
                                simd::sweep(
                                    fast, own, &kc, xi, vi, side, soa_w, &mut o8, part, start,
                                )
                            };
                            if lanes {
                                let count = 1 + (list.len() + side.len()) as u32;
                                (dn, fo) = o8.split(count);
                            } else {
                                // The scalar loops on the stored terms.
                                let terms = lend(|own, list, soa, tm| {
                                    simd::terms(
                                        fast,
                                        false,
                                        true,
                                        Some(own),
                                        &kc,
                                        xi,
                                        vi,
                                        list,
                                        soa,
                                        tm,
                                    )
                                });
                                own.side = false;
                                let tr = terms(own, list, soa_f, &mut *tm);
                                for (e, &t) in list.iter().enumerate() {
                                    let other = &mut part[t as usize - start];
                                    dn[e & 7].fluid_half(&tr, e);
                                    other.fluid_density(&tr, e, mi);
                                    if tr.r2[e] != 0.0 {
                                        fo[e & 7].fluid_terms(other.force(), &tr, e);
                                    }
                                }
                                own.side = true;
                                let tr = terms(own, side, soa_w, &mut *tm);
                                for e in 0..side.len() {
                                    dn[e & 7].side_pair::<false>(&tr, e);
                                    if tr.r2[e] != 0.0 {
                                        fo[e & 7].side_terms(&tr, e);
                                    }
                                }
                            }
                        }
                        part[o].add_own(&tree(&dn, DAcc::add), &tree(&fo, FAcc::add));
                    }
                })
            })
        },
    );
    let bw = (block, window);
    // The pair lists are not kept: no count (only the gather passes read it).
    totals(
        pool,
        grid_a,
        &pw.upart,
        bw,
        UAcc::add,
        |i, _, t| t.split().0.out(false, mp, stage.rho[i], h, 0),
        &mut ws.dens,
    );
    let energy = phys.energy_equation;
    totals(
        pool,
        grid_a,
        &pw.upart,
        bw,
        UAcc::add,
        |_, _, t| t.split().1.out(energy),
        &mut ws.force,
    );
}

/// The density-dependent fields of the records (after [`super::finish_density`]'s per-particle
/// values).
pub(super) fn fill_records(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    stage: &Stage,
    out: &Eval,
) {
    let kappa = phys.kappa;
    let pw = &mut ws.pairs;
    let particle =
        |r: &mut Rec, i: usize| r.set_fluid(i, stage, out, &ws.c, &ws.pterm, &ws.alpha_eff);
    let order = &ws.grid_a.order;
    for_each(pool, &mut pw.recs_f, |slot, r| {
        particle(r, order[slot] as usize)
    });
    for (slot, r) in pw.recs_w.iter_mut().enumerate() {
        match pw.src_w[pw.grid_w.order[slot] as usize] {
            Src::Wall(w) => r.set_wall(ws.walls.rho[w as usize], ws.walls.p[w as usize], kappa),
            Src::Ghost(g) => particle(r, ws.ghosts[g as usize].src as usize),
            Src::Fluid(_) => unreachable!("no fluid among the walls and ghosts"),
        }
    }
    pw.soa_f.set_state(&pw.recs_f);
    pw.soa_w.set_state(&pw.recs_w);
}

/// Force pass: `ws.force` per particle.
pub(super) fn force(
    phys: &Physics,
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    ctx: &PairCtx,
    energy: bool,
) {
    let visc_on = phys.viscosity.alpha > 0.0;
    let cond = phys.viscosity.conductivity > 0.0;
    let f = match (visc_on, cond) {
        (false, false) => force_with::<false, false>,
        (true, false) => force_with::<true, false>,
        (false, true) => force_with::<false, true>,
        (true, true) => force_with::<true, true>,
    };
    f(pool, ws, ctx, energy)
}

fn force_with<const VISC: bool, const COND: bool>(
    pool: Option<&rayon::ThreadPool>,
    ws: &mut Workspace,
    ctx: &PairCtx,
    energy: bool,
) {
    let pw = &mut ws.pairs;
    let n = pw.recs_f.len();
    let (block, window) = (pw.block, pw.window);
    let (recs_f, recs_w) = (&pw.recs_f, &pw.recs_w);
    for_blocks(
        pool,
        n,
        block,
        window,
        &mut pw.half,
        &mut pw.side,
        &mut pw.fpart,
        |start, half, side, part| {
            for (o, (hl, sl)) in half.iter().zip(side.iter()).enumerate() {
                let me = &recs_f[start + o];
                let mut acc = lanes8(FAcc::start(me.c));
                let pair = |rec: &Rec, [f, inv_r]: [f64; 2]| {
                    let (d, r2, vr) = rec.approach(me.x, me.v);
                    Pair {
                        d,
                        r2,
                        vr,
                        f,
                        inv_r,
                    }
                };
                for (e, (&t, &geo)) in hl.slot.iter().zip(&hl.geo).enumerate() {
                    let t = t as usize;
                    let p = pair(&recs_f[t], geo);
                    if p.r2 != 0.0 {
                        let other = (&mut part[t - start]).into();
                        acc[e & 7].fluid_pair::<VISC, COND>(other, ctx, me, &recs_f[t], p);
                    }
                }
                for (e, (&t, &geo)) in sl.slot.iter().zip(&sl.geo).enumerate() {
                    let rec = &recs_w[t as usize];
                    let p = pair(rec, geo);
                    if p.r2 != 0.0 {
                        acc[e & 7].side_pair::<VISC, COND>(ctx, me, rec, p);
                    }
                }
                part[o].add(&tree(&acc, FAcc::add));
            }
        },
    );
    totals(
        pool,
        &ws.grid_a,
        &pw.fpart,
        (block, window),
        FAcc::add,
        |_, _, t| t.out(energy),
        &mut ws.force,
    );
}
