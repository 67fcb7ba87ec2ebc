//! Fixed h: every fluid pair is evaluated once and both particles get their half (Newton's
//! third law in the sums), instead of each particle gathering all of its neighbours: half the
//! candidates to test and half the kernels and pair terms to compute. Walls and ghosts act on
//! fluid particles only, so a fluid particle still gathers those itself.
//!
//! The pair terms are those of the gather passes (SPEC §1, see the module above), with
//! F = ∂W/∂r / r at the one h and x_ij = x_i − x_j:
//!   ρ_i += m_j W,  ρ_j += m_i W,  (∇·v) and (∇×v) sums likewise (both keep their sign);
//!   B = P_i F + P_j F + Π_ij F:  a_i −= m_j B x_ij,  a_j += m_i B x_ij,
//!   de_i += ½ m_j B v_ij·x_ij,  de_j += ½ m_i B v_ij·x_ij  (+ conductivity, antisymmetric).
//!
//! Determinism: fluid particles are taken in their cell-sorted order (slots of the fluid grid)
//! in fixed blocks of `block` slots — a function of the particle layout only, never of the
//! number of threads. A block adds its contributions into its own partial sums, covering its
//! slots and the `window` slots after them (a pair reaches no farther forward); a particle's
//! total is the sum of the blocks' partials in block order. The same positions give the same
//! bits on any number of threads.

use super::simd::{self, Soa, Terms};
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
    /// The eight-lane loops (`simd`) for this evaluation.
    fast: bool,
    /// Per fluid slot: the later fluid slots within the support, and the walls and ghosts
    /// within it, each with (F, 1/r).
    half: Vec<Nbrs>,
    side: Vec<Nbrs>,
    /// Per point of `pts_w`: its index in `phys.wall_used` (u32::MAX for a ghost).
    wall_u: Vec<u32>,
    /// The walls' Shepard sums (fluid part), one per wall in use.
    wall_sums: Vec<([f64; 6], bool)>,
    block: usize,
    window: usize,
    dpart: Vec<Vec<DAcc>>,
    fpart: Vec<Vec<FAcc>>,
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
        pw.wall_u.clear();
        for (u, &w) in phys.wall_used.iter().enumerate() {
            pw.pts_w.push(phys.walls[w as usize].position);
            pw.src_w.push(Src::Wall(w));
            pw.wall_u.push(u as u32);
        }
        for (g, gh) in ws.ghosts.iter().enumerate() {
            pw.pts_w.push(gh.x);
            pw.src_w.push(Src::Ghost(g as u32));
            pw.wall_u.push(u32::MAX);
        }
        pw.grid_w.build_cells(&pw.pts_w, cell);
        pw.soa_w.set_points(&pw.pts_w, &pw.grid_w.order);
        pw.walls_only = ws.ghosts.is_empty().then_some(key);
    }
    pw.fast = !ws.scalar && simd::available();
    // Each fluid particle's walls and ghosts within its support (positions only).
    pw.side.resize_with(n, Nbrs::default);
    let rl2 = rad * rad;
    let (grid_a, grid_w, soa_w, fast) = (&ws.grid_a, &pw.grid_w, &pw.soa_w, pw.fast);
    let xw: &[[f64; 3]] = &pw.pts_w;
    let order_w = &grid_w.order;
    let side_of = |s: usize, sl: &mut Nbrs| {
        let xi = stage.x[grid_a.order[s] as usize];
        sl.slot.clear();
        let mut c = 0;
        grid_w.for_each_row_within(xi, rad, |r| {
            c = simd::scan(fast, xi, r, soa_w, rl2, &mut sl.slot, c)
        });
    };
    match pool {
        Some(p) if n >= PARALLEL_MIN => p.install(|| {
            pw.side
                .par_iter_mut()
                .with_min_len(64)
                .enumerate()
                .for_each(|(s, sl)| side_of(s, sl))
        }),
        _ => pw
            .side
            .iter_mut()
            .enumerate()
            .for_each(|(s, sl)| side_of(s, sl)),
    }
    // The walls' Shepard sums from the same pairs, transposed: fluid slots in order, which is
    // the order a wall's own search would meet them in (same sums, same bits).
    if !phys.wall_used.is_empty() {
        let k = phys.kernel;
        let a = k.at(h);
        let sums = &mut pw.wall_sums;
        sums.clear();
        sums.resize(phys.wall_used.len(), ([0.0; 6], false));
        for (s, sl) in pw.side.iter().enumerate() {
            let l = grid_a.order[s] as usize;
            let xl = stage.x[l];
            for &t in &sl.slot {
                let k_w = order_w[t as usize] as usize;
                let u = pw.wall_u[k_w];
                if u == u32::MAX {
                    continue;
                }
                let w = phys.wall_used[u as usize] as usize;
                let xr = xw[k_w];
                let d = [xr[0] - xl[0], xr[1] - xl[1], xr[2] - xl[2]];
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let e = &mut sums[u as usize];
                walls::add_fluid(phys, stage, w, l, k.w_at(&a, r2.sqrt()), &mut e.0);
                e.1 = true;
            }
        }
        walls::finish(phys, sums, &mut ws.walls);
        // A wall left inactive (no weight) takes no part in the sums.
        let (src_w, active) = (&pw.src_w, &ws.walls.active);
        for sl in pw.side.iter_mut() {
            sl.slot
                .retain(|&t| match src_w[order_w[t as usize] as usize] {
                    Src::Wall(w) => active[w as usize],
                    _ => true,
                });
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
    let (block, window) = blocks(&ws.grid_a, n, SUPPORT * h);
    pw.block = block;
    pw.window = window;
    let nb = n.div_ceil(block).max(1);
    pw.half.resize_with(n, Nbrs::default);
    pw.side.resize_with(n, Nbrs::default);
    pw.dpart.resize_with(nb, Vec::new);
    pw.fpart.resize_with(nb, Vec::new);
    pw.dpart.truncate(nb);
    pw.fpart.truncate(nb);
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
    let n = stage.len();
    let h = phys.fixed_h.expect("pair passes need a fixed h");
    let k = phys.kernel;
    let a = k.at(h);
    let w0 = k.w_at(&a, 0.0);
    let rad = SUPPORT * h;
    let rl2 = rad * rad;
    let grid_a = &ws.grid_a;
    let pw = &mut ws.pairs;
    let (block, window) = (pw.block, pw.window);
    let recs_f = &pw.recs_f;
    let (soa_f, soa_w, fast) = (&pw.soa_f, &pw.soa_w, pw.fast);
    let kc = simd::KConst::new(&k, &a);
    for_blocks(
        pool,
        n,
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
                    hl.slot.clear();
                    let mut c = 0;
                    grid_a.for_each_row_after(xi, rad, s, |r| {
                        c = simd::scan(fast, xi, r, soa_f, rl2, &mut hl.slot, c)
                    });
                    let mut own = DAcc {
                        rho: mi * w0,
                        nd: w0,
                        nn: 1,
                        ..DAcc::default()
                    };
                    simd::terms(fast, CURL, &kc, xi, vi, &hl.slot, soa_f, tm);
                    hl.geo.clear();
                    for (e, &t) in hl.slot.iter().enumerate() {
                        let t = t as usize;
                        let (w, f) = (tm.w[e], tm.f[e]);
                        hl.geo.push([f, tm.inv_r[e]]);
                        let vd = f * tm.vd[e];
                        let mj = tm.m[e];
                        own.rho += mj * w;
                        own.nd += w;
                        own.nn += 1;
                        own.div += mj * vd;
                        let other = &mut part[t - start];
                        other.rho += mi * w;
                        other.nd += w;
                        other.nn += 1;
                        other.div += mi * vd;
                        if CURL {
                            for c in 0..3 {
                                let cr = f * tm.cr[c][e];
                                own.curl[c] += mj * cr;
                                other.curl[c] += mi * cr;
                            }
                        }
                    }
                    simd::terms(fast, CURL, &kc, xi, vi, &sl.slot, soa_w, tm);
                    sl.geo.clear();
                    for e in 0..sl.slot.len() {
                        let (w, f) = (tm.w[e], tm.f[e]);
                        sl.geo.push([f, tm.inv_r[e]]);
                        let mj = tm.m[e];
                        let mf = mj * f;
                        own.rho += mj * w;
                        own.nd += w;
                        own.nn += 1;
                        own.div += mf * tm.vd[e];
                        if CURL {
                            for c in 0..3 {
                                own.curl[c] += mf * tm.cr[c][e];
                            }
                        }
                    }
                    let me = &mut part[o];
                    me.rho += own.rho;
                    me.nd += own.nd;
                    me.nn += own.nn;
                    me.div += own.div;
                    for c in 0..3 {
                        me.curl[c] += own.curl[c];
                    }
                }
            })
        },
    );
    // Each particle's total: the covering blocks' partials in block order.
    let nb = pw.dpart.len();
    let (dpart, half, side) = (&pw.dpart, &pw.half, &pw.side);
    let summation = phys.summation;
    ws.dens.clear();
    ws.dens.resize(n, DensOut::default());
    for_each(pool, &mut ws.dens, |i, o| {
        let s = grid_a.slot[i] as usize;
        let mut t = DAcc::default();
        for b in covering(s, block, window, nb) {
            if let Some(p) = dpart[b].get(s - b * block) {
                t.rho += p.rho;
                t.nd += p.nd;
                t.nn += p.nn;
                t.div += p.div;
                for c in 0..3 {
                    t.curl[c] += p.curl[c];
                }
            }
        }
        *o = DensOut {
            rho: if summation { t.rho } else { stage.rho[i] },
            h,
            omega: 1.0,
            nd: t.nd,
            nn: t.nn.saturating_sub(1),
            div_sum: t.div,
            curl: (t.curl[0] * t.curl[0] + t.curl[1] * t.curl[1] + t.curl[2] * t.curl[2]).sqrt(),
            count: (half[s].slot.len() + side[s].slot.len()) as u32,
            status: 0,
        };
    });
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
                let s = start + o;
                let me = &recs_f[s];
                let (xi, vi, hi, pi, ci, mi) = (me.x, me.v, me.h, me.pterm, me.c, me.m);
                let mut acc = [0.0; 3];
                let mut dedt = 0.0;
                let mut vsig = 2.0 * ci;
                for (&t, &[f, inv_r]) in hl.slot.iter().zip(&hl.geo) {
                    let t = t as usize;
                    let rec = &recs_f[t];
                    let (d, r2, vr) = rec.approach(xi, vi);
                    if r2 == 0.0 {
                        continue;
                    }
                    let pi_visc = if VISC {
                        let aij = 0.5 * (me.alpha + rec.alpha);
                        rec.viscosity(ctx.beta_ratio, hi, vr, r2, ci, me.rho, aij)
                    } else {
                        0.0
                    };
                    let b = (pi + rec.pterm + pi_visc) * f;
                    let (bi, bj) = (rec.m * b, mi * b);
                    let other = &mut part[t - start];
                    for c in 0..3 {
                        acc[c] -= bi * d[c];
                        other.acc[c] += bj * d[c];
                    }
                    dedt += 0.5 * bi * vr;
                    other.dedt += 0.5 * bj * vr;
                    if COND {
                        let rhob = 0.5 * (me.rho + rec.rho);
                        let vu = ((me.p - rec.p).abs() / rhob).sqrt();
                        let q = ctx.cond * vu * (me.e - rec.e) / rhob * f * (r2 * inv_r);
                        dedt += rec.m * q;
                        other.dedt -= mi * q;
                    }
                    let w = vr * inv_r;
                    let vs = ci + rec.c - ctx.beta_sig * w.min(0.0);
                    if vs > vsig {
                        vsig = vs;
                    }
                    if vs > other.vsig {
                        other.vsig = vs;
                    }
                }
                for (&t, &[f, inv_r]) in sl.slot.iter().zip(&sl.geo) {
                    let rec = &recs_w[t as usize];
                    let (d, r2, vr) = rec.approach(xi, vi);
                    if r2 == 0.0 {
                        continue;
                    }
                    let pi_visc = if VISC {
                        let aij = rec.pair_alpha(me.alpha);
                        rec.viscosity(ctx.beta_ratio, hi, vr, r2, ci, me.rho, aij)
                    } else {
                        0.0
                    };
                    let s = rec.m * (pi + rec.pterm + pi_visc) * f;
                    for c in 0..3 {
                        acc[c] -= s * d[c];
                    }
                    if rec.conducts == 0.0 {
                        // A fixed wall does no work on the gas (see the gather pass).
                        dedt += s * (vi[0] * d[0] + vi[1] * d[1] + vi[2] * d[2]);
                    } else {
                        dedt += 0.5 * s * vr;
                    }
                    if COND {
                        let rhob = 0.5 * (me.rho + rec.rho);
                        let vu = ((me.p - rec.p).abs() / rhob).sqrt();
                        dedt += rec.conducts * rec.m * ctx.cond * vu * (me.e - rec.e) / rhob
                            * f
                            * (r2 * inv_r);
                    }
                    let w = vr * inv_r;
                    let vs = ci + rec.c - ctx.beta_sig * w.min(0.0);
                    if vs > vsig {
                        vsig = vs;
                    }
                }
                let me = &mut part[o];
                for c in 0..3 {
                    me.acc[c] += acc[c];
                }
                me.dedt += dedt;
                if vsig > me.vsig {
                    me.vsig = vsig;
                }
            }
        },
    );
    let nb = pw.fpart.len();
    let (fpart, grid_a) = (&pw.fpart, &ws.grid_a);
    ws.force.clear();
    ws.force.resize(n, ForceOut::default());
    for_each(pool, &mut ws.force, |i, o| {
        let s = grid_a.slot[i] as usize;
        let mut t = FAcc::default();
        for b in covering(s, block, window, nb) {
            if let Some(p) = fpart[b].get(s - b * block) {
                for c in 0..3 {
                    t.acc[c] += p.acc[c];
                }
                t.dedt += p.dedt;
                if p.vsig > t.vsig {
                    t.vsig = p.vsig;
                }
            }
        }
        *o = ForceOut {
            acc: t.acc,
            dedt: if energy { t.dedt } else { 0.0 },
            vsig: t.vsig,
        };
    });
}
