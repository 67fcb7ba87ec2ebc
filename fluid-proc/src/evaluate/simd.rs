//! The two innermost loops of the fixed-h pair passes, eight lanes at a time where the CPU has
//! AVX-512 and four where it has AVX2 only (checked at run time, [`Lanes::best`];
//! `Workspace::lanes` caps the width, down to the scalar loops):
//!
//! - the candidate scan: r² of every slot of a cell row against the query point, and the slots
//!   closer than the support compacted in order (one compress-store per eight slots);
//! - the pair terms of a neighbour list: x_ij, r, 1/r, W, F = ∂W/∂r / r, v_ij·x_ij and v_ij × x_ij
//!   for every entry (gathers from structure-of-arrays copies of the records).
//!
//! Both compute each lane with the same IEEE operations in the same order as the scalar loops
//! (no fused multiply–add: Rust never contracts, and `fma` is not enabled here), so the lists and
//! the terms — and everything summed from them, in list order, by the scalar code — are the same
//! bits either way. `fluid-proc/tests/pairs.rs` checks this on this machine.

use crate::kernel::{AtH, Kernel};
use crate::setup::KernelKind;

/// Positions, velocities and masses of the records in slot order, one array per component.
#[derive(Debug, Default)]
pub(super) struct Soa {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    pub m: Vec<f64>,
    /// P = p/ρ², c and whether it conducts (1, fluid and images; 0, walls) of the records
    /// (after their density-dependent fields are set).
    pub pt: Vec<f64>,
    pub c: Vec<f64>,
    pub conducts: Vec<f64>,
    /// α (negative for a wall) and ρ of the records (the viscosity).
    pub alpha: Vec<f64>,
    pub rho: Vec<f64>,
}

impl Soa {
    /// Positions of `pts` taken in `order` (a grid's slot order), before the records exist.
    pub fn set_points(&mut self, pts: &[[f64; 3]], order: &[u32]) {
        for (c, dst) in [&mut self.x, &mut self.y, &mut self.z]
            .into_iter()
            .enumerate()
        {
            dst.clear();
            dst.extend(order.iter().map(|&k| pts[k as usize][c]));
        }
    }

    /// Positions, velocities and masses of the records.
    pub fn set_records(&mut self, recs: &[super::Rec]) {
        let [x, y, z, vx, vy, vz, m] = [
            &mut self.x,
            &mut self.y,
            &mut self.z,
            &mut self.vx,
            &mut self.vy,
            &mut self.vz,
            &mut self.m,
        ];
        for v in [
            &mut *x, &mut *y, &mut *z, &mut *vx, &mut *vy, &mut *vz, &mut *m,
        ] {
            v.clear();
        }
        for r in recs {
            x.push(r.x[0]);
            y.push(r.x[1]);
            z.push(r.x[2]);
            vx.push(r.v[0]);
            vy.push(r.v[1]);
            vz.push(r.v[2]);
            m.push(r.m);
        }
    }
}

impl Soa {
    /// P, c, `conducts`, α and ρ of the records.
    pub fn set_state(&mut self, recs: &[super::Rec]) {
        let cols = [
            &mut self.pt,
            &mut self.c,
            &mut self.conducts,
            &mut self.alpha,
            &mut self.rho,
        ];
        for v in cols {
            v.clear();
        }
        for r in recs {
            self.pt.push(r.pterm);
            self.c.push(r.c);
            self.conducts.push(r.conducts);
            self.alpha.push(r.alpha);
            self.rho.push(r.rho);
        }
    }
}

/// What the inviscid force terms of a pair need of particle i: P_i, c_i, m_i, v_i, the signal
/// velocity's β, and whether the list holds fluid (both get their half) or walls and images
/// (i alone).
#[derive(Debug, Clone, Copy)]
pub(super) struct ForceOwn {
    pub pterm: f64,
    pub c: f64,
    pub m: f64,
    pub v: [f64; 3],
    pub beta_sig: f64,
    pub side: bool,
    /// Monaghan's viscosity with i's α_i, ρ_i, h and β/α (`None`: inviscid).
    pub visc: Option<ViscOwn>,
}

/// What Monaghan's Π_ij needs of particle i.
#[derive(Debug, Clone, Copy)]
pub(super) struct ViscOwn {
    pub alpha: f64,
    pub rho: f64,
    pub h: f64,
    pub beta_ratio: f64,
}

impl ForceOwn {
    /// Π_ij against slot `t` of `soa` (v_ij·x_ij = `vr`), as `Rec::viscosity` with the fluid
    /// loop's mean α or the wall loop's `pair_alpha`.
    #[inline(always)]
    fn viscosity(&self, soa: &Soa, t: usize, vr: f64, r2: f64) -> f64 {
        let Some(v) = self.visc else {
            return 0.0;
        };
        if !(vr < 0.0) {
            return 0.0;
        }
        let aj = soa.alpha[t];
        let aij = if self.side && aj < 0.0 {
            v.alpha
        } else {
            0.5 * (v.alpha + aj)
        };
        let (cb, rhob) = (0.5 * (self.c + soa.c[t]), 0.5 * (v.rho + soa.rho[t]));
        super::monaghan(v.beta_ratio, v.h, vr, r2, cb, rhob, aij)
    }
}

/// The pair terms of one neighbour list, entry by entry.
#[derive(Debug, Default)]
pub(super) struct Terms {
    pub w: Vec<f64>,
    pub f: Vec<f64>,
    pub inv_r: Vec<f64>,
    /// m_j.
    pub m: Vec<f64>,
    /// v_ij·x_ij.
    pub vd: Vec<f64>,
    /// v_ij × x_ij (filled only when asked for).
    pub cr: [Vec<f64>; 3],
    /// x_ij and r² (filled only when asked for: the force terms of the fused pass).
    pub d: [Vec<f64>; 3],
    pub r2: Vec<f64>,
    /// The inviscid force terms (filled only when asked for). Fluid pairs, B = (P_i + P_j + 0) F:
    /// m_j B x_ij and m_i B x_ij, ½ m_j B v_ij·x_ij and ½ m_i B v_ij·x_ij. Walls and images,
    /// S = m_j (P_i + P_j + 0) F: S x_ij in `fi`, and in `ei` S v_i·x_ij for a wall (which does
    /// no work) or ½ S v_ij·x_ij for an image. Both: the signal velocity
    /// c_i + c_j − β min(v_ij·x_ij/r, 0).
    pub fi: [Vec<f64>; 3],
    pub fj: [Vec<f64>; 3],
    pub ei: Vec<f64>,
    pub ej: Vec<f64>,
    pub vs: Vec<f64>,
}

impl Terms {
    /// At least `n` entries in each array asked for. The arrays only grow (the entries past
    /// a list's length are never read), so a thread's buffers stop being written to once they
    /// are as long as its longest list.
    fn size(&mut self, n: usize, curl: bool, geo: bool, force: bool) {
        let grow = |v: &mut Vec<f64>| {
            if v.len() < n {
                v.resize(n, 0.0)
            }
        };
        for v in [
            &mut self.w,
            &mut self.f,
            &mut self.inv_r,
            &mut self.m,
            &mut self.vd,
        ] {
            grow(v);
        }
        if curl {
            self.cr.iter_mut().for_each(grow);
        }
        if geo {
            self.d.iter_mut().chain([&mut self.r2]).for_each(grow);
        }
        if force {
            self.fi
                .iter_mut()
                .chain(&mut self.fj)
                .chain([&mut self.ei, &mut self.ej, &mut self.vs])
                .for_each(grow);
        }
    }
}

/// The first `n` entries of [`Terms`]' arrays as slices of length `n` (those not filled:
/// empty), for the loops that add them up: one length known for the whole list, so the
/// entries are read without a bound check or a reloaded pointer each.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rows<'a> {
    pub w: &'a [f64],
    pub f: &'a [f64],
    pub inv_r: &'a [f64],
    pub m: &'a [f64],
    pub vd: &'a [f64],
    pub cr: [&'a [f64]; 3],
    pub d: [&'a [f64]; 3],
    pub r2: &'a [f64],
    pub fi: [&'a [f64]; 3],
    pub fj: [&'a [f64]; 3],
    pub ei: &'a [f64],
    pub ej: &'a [f64],
    pub vs: &'a [f64],
}

impl Terms {
    /// The rows of a list of `n` entries whose terms were computed with these flags.
    pub fn rows<'a>(&'a self, n: usize, curl: bool, geo: bool, force: bool) -> Rows<'a> {
        fn cut(v: &[f64], n: usize, on: bool) -> &[f64] {
            &v[..if on { n } else { 0 }]
        }
        let cut3 = |v: &'a [Vec<f64>; 3], on: bool| {
            [cut(&v[0], n, on), cut(&v[1], n, on), cut(&v[2], n, on)]
        };
        let cut = |v: &'a [f64], on: bool| cut(v, n, on);
        Rows {
            w: &self.w[..n],
            f: &self.f[..n],
            inv_r: &self.inv_r[..n],
            m: &self.m[..n],
            vd: &self.vd[..n],
            cr: cut3(&self.cr, curl),
            d: cut3(&self.d, geo),
            r2: cut(&self.r2, geo),
            fi: cut3(&self.fi, force),
            fj: cut3(&self.fj, force),
            ei: cut(&self.ei, force),
            ej: cut(&self.ej, force),
            vs: cut(&self.vs, force),
        }
    }
}

/// A fluid particle's partial sums in the one sweep, one cache line in the order of the eight
/// lanes' rows: number density, ∇·v sum, acceleration, de/dt, signal velocity, neighbours.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct UAcc {
    pub nd: f64,
    pub div: f64,
    pub acc: [f64; 3],
    pub dedt: f64,
    pub vsig: f64,
    pub nn: f64,
}

/// i's own sums of the one sweep in eight lanes: entry e of a list (the fluid list, then the
/// walls and images, each from 0) in lane e mod 8.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Own8 {
    pub nd: [f64; 8],
    pub div: [f64; 8],
    pub acc: [[f64; 8]; 3],
    pub dedt: [f64; 8],
    pub vsig: [f64; 8],
}

/// The one sweep's sums of i (at `xi`, moving at `vi`) with `list` (records `soa`) in eight
/// lanes, where the CPU has them: i's into `own`, and for a fluid list (`fo.side` false) j's
/// halves into `part[t − start]`, one slot t after another. False where it has not (the caller
/// then adds up [`terms`] in its scalar loop, to the same bits).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn sweep(
    fast: Lanes,
    fo: ForceOwn,
    kc: &KConst,
    xi: [f64; 3],
    vi: [f64; 3],
    list: &[u32],
    soa: &Soa,
    own: &mut Own8,
    part: &mut [UAcc],
    start: usize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if fast != Lanes::Scalar && kc.shape != Shape::Wendland1 {
        if list.is_empty() {
            return true;
        }
        let q = (kc, xi, vi, fo, list, soa);
        // SAFETY: as in `scan`; every slot of `list` indexes the arrays of `soa`, and `sweep`
        // checks each fluid slot against `part` before it writes there.
        unsafe {
            use x86::{FLUID, SIDE};
            if fast == Lanes::Avx512 {
                match (fo.side, fo.visc.is_some()) {
                    (false, false) => x86::sweep::<FLUID, false>(q, own, part, start),
                    (false, true) => x86::sweep::<FLUID, true>(q, own, part, start),
                    (true, false) => x86::sweep::<SIDE, false>(q, own, part, start),
                    (true, true) => x86::sweep::<SIDE, true>(q, own, part, start),
                }
            } else {
                match (fo.side, fo.visc.is_some()) {
                    (false, false) => avx2::sweep::<FLUID, false>(q, own, part, start),
                    (false, true) => avx2::sweep::<FLUID, true>(q, own, part, start),
                    (true, false) => avx2::sweep::<SIDE, false>(q, own, part, start),
                    (true, true) => avx2::sweep::<SIDE, true>(q, own, part, start),
                }
            }
        }
        return true;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (fast, fo, kc, xi, vi, list, soa, own, part, start);
    false
}

/// Kernel shapes f(q) of `kernel.rs` (`Kernel::shape_d`), written out in the eight-lane loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Shape {
    Cubic,
    /// Wendland C2 in 2-D and 3-D.
    Wendland,
    /// Wendland C2 in 1-D (scalar loop only).
    Wendland1,
}

/// The kernel's constants at the one h: W = s·f(q), F = g·f'(q)·h/r.
#[derive(Debug, Clone, Copy)]
pub(super) struct KConst {
    pub kernel: Kernel,
    pub shape: Shape,
    pub s: f64,
    pub g: f64,
    pub h: f64,
    pub inv_h: f64,
}

impl KConst {
    pub fn new(k: &Kernel, a: &AtH) -> KConst {
        let shape = match (k.kind, k.dim) {
            (KernelKind::CubicSpline, _) => Shape::Cubic,
            (KernelKind::WendlandC2, 1) => Shape::Wendland1,
            (KernelKind::WendlandC2, _) => Shape::Wendland,
        };
        let (s, g) = k.scales(a);
        KConst {
            kernel: *k,
            shape,
            s,
            g,
            h: a.h,
            inv_h: a.inv_h,
        }
    }
}

/// The inner loops a pair pass takes: one lane at a time, four (AVX2) or eight (AVX-512 F and
/// VL; the four-lane [`sweep`] keeps i's eight lanes as two halves). All give the same bits.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum Lanes {
    #[default]
    Scalar,
    Avx2,
    Avx512,
}

impl Lanes {
    /// The widest loops this CPU runs (checked at run time; scalar off x86-64).
    pub fn best() -> Lanes {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return Lanes::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Lanes::Avx2;
            }
        }
        Lanes::Scalar
    }

    /// Every vector width this CPU runs, widest first (empty: scalar only).
    pub fn vector_here() -> Vec<Lanes> {
        [Lanes::Avx512, Lanes::Avx2]
            .into_iter()
            .filter(|&l| l <= Lanes::best())
            .collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Lanes::Scalar => "scalar (one lane)",
            Lanes::Avx2 => "AVX2 (four lanes)",
            Lanes::Avx512 => "AVX-512 (eight lanes)",
        }
    }
}

/// Appends to `cand[..n]` the slots of `range` closer to `xi` than √`rl2` (r² < rl2), in
/// order; returns the new length.
#[inline(always)]
pub(super) fn scan(
    fast: Lanes,
    xi: [f64; 3],
    range: std::ops::Range<usize>,
    soa: &Soa,
    rl2: f64,
    cand: &mut Vec<u32>,
    n: usize,
) -> usize {
    // The slots are written into the spare capacity past `n` (no clearing), `cand` is then
    // cut to the neighbours found.
    cand.truncate(n);
    cand.reserve(range.len());
    #[cfg(target_arch = "x86_64")]
    if fast != Lanes::Scalar {
        // SAFETY: `fast` is at most what `Lanes::best()` found on this CPU; the range lies within the
        // arrays (slots of the grid built over them); at most `range.len()` slots are stored
        // past `n`, within the capacity, and `set_len` covers only those stored.
        unsafe {
            let out = cand.as_mut_ptr().add(n);
            let k = if fast == Lanes::Avx512 {
                x86::scan(xi, range, soa, rl2, out)
            } else {
                avx2::scan(xi, range, soa, rl2, out)
            };
            cand.set_len(n + k);
        }
        return cand.len();
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = fast; // only the x86-64 build has the eight-lane loops
    let buf = &mut cand.spare_capacity_mut()[..range.len()];
    let mut k = 0usize;
    for t in range {
        let d = [xi[0] - soa.x[t], xi[1] - soa.y[t], xi[2] - soa.z[t]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        buf[k].write(t as u32);
        k += (r2 < rl2) as usize;
    }
    // SAFETY: the first k entries past `n` were written just now.
    unsafe { cand.set_len(n + k) };
    n + k
}

/// The slots of `list` closer to `xi` than √`rl2` (r² < rl2, computed as [`scan`] does), in
/// order, into `out`.
#[inline(always)]
pub(super) fn filter(
    fast: Lanes,
    xi: [f64; 3],
    list: &[u32],
    soa: &Soa,
    rl2: f64,
    out: &mut Vec<u32>,
) {
    out.clear();
    out.reserve(list.len());
    #[cfg(target_arch = "x86_64")]
    if fast != Lanes::Scalar {
        // SAFETY: as in `scan`; every slot of `list` indexes the arrays of `soa`, at most
        // `list.len()` slots are stored, within the capacity, and `set_len` covers those.
        unsafe {
            let k = if fast == Lanes::Avx512 {
                x86::filter(xi, list, soa, rl2, out.as_mut_ptr())
            } else {
                avx2::filter(xi, list, soa, rl2, out.as_mut_ptr())
            };
            out.set_len(k);
        }
        return;
    }
    out.extend(list.iter().copied().filter(|&t| {
        let t = t as usize;
        let d = [xi[0] - soa.x[t], xi[1] - soa.y[t], xi[2] - soa.z[t]];
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < rl2
    }));
}

/// The kernel W(r) of `xi` and each slot of `list` as [`Kernel::w_at`] computes it (r = √r²:
/// the weights of the walls' Shepard sums), into `out`.
#[inline(always)]
pub(super) fn shepard(
    fast: Lanes,
    kc: &KConst,
    xi: [f64; 3],
    list: &[u32],
    soa: &Soa,
    out: &mut Vec<f64>,
) {
    out.clear();
    #[cfg(target_arch = "x86_64")]
    if fast != Lanes::Scalar && kc.shape != Shape::Wendland1 {
        out.reserve(list.len());
        // SAFETY: as in `terms`; `out` has room for the list and `set_len` covers what was
        // stored.
        unsafe {
            if fast == Lanes::Avx512 {
                x86::shepard(kc, xi, list, soa, out.as_mut_ptr());
                out.set_len(list.len());
            } else {
                // Whole groups of four are stored: room for them, then cut to the list.
                out.reserve(list.len().next_multiple_of(4));
                avx2::shepard(kc, xi, list, soa, out.as_mut_ptr());
                out.set_len(list.len());
            }
        }
        return;
    }
    out.extend(list.iter().map(|&t| {
        let t = t as usize;
        let d = [xi[0] - soa.x[t], xi[1] - soa.y[t], xi[2] - soa.z[t]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        kc.s * kc.kernel.shape_d(r2.sqrt() * kc.inv_h).0
    }));
}

/// The pair terms of `i` (at `xi`, moving at `vi`) with each slot of `list` (records `soa`);
/// `curl`: v_ij × x_ij too, `geo`: x_ij and r² too, `force`: the inviscid force terms too
/// (with `geo`; `soa` then holds P and c). Returns the rows of `out` filled.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn terms<'t>(
    fast: Lanes,
    curl: bool,
    geo: bool,
    force: Option<ForceOwn>,
    kc: &KConst,
    xi: [f64; 3],
    vi: [f64; 3],
    list: &[u32],
    soa: &Soa,
    out: &'t mut Terms,
) -> Rows<'t> {
    let n = list.len();
    out.size(n, curl, geo, force.is_some());
    if list.is_empty() {
        return out.rows(0, curl, geo, force.is_some());
    }
    #[cfg(target_arch = "x86_64")]
    if fast != Lanes::Scalar && kc.shape != Shape::Wendland1 {
        // SAFETY: as in `scan`; every slot of `list` indexes the arrays of `soa`.
        unsafe {
            let fo = force.unwrap_or(ForceOwn {
                pterm: 0.0,
                c: 0.0,
                m: 0.0,
                v: [0.0; 3],
                beta_sig: 0.0,
                side: false,
                visc: None,
            });
            use x86::{FLUID, NONE, SIDE};
            let kind = (curl, geo, force.map(|f| (f.side, f.visc.is_some())));
            if fast == Lanes::Avx512 {
                let q = (kc, xi, vi, fo, list, soa, &mut *out);
                match kind {
                    (true, _, _) => x86::terms::<true, false, NONE, false>(q),
                    (false, false, _) => x86::terms::<false, false, NONE, false>(q),
                    (false, true, None) => x86::terms::<false, true, NONE, false>(q),
                    (false, true, Some((false, false))) => {
                        x86::terms::<false, true, FLUID, false>(q)
                    }
                    (false, true, Some((true, false))) => x86::terms::<false, true, SIDE, false>(q),
                    (false, true, Some((false, true))) => x86::terms::<false, true, FLUID, true>(q),
                    (false, true, Some((true, true))) => x86::terms::<false, true, SIDE, true>(q),
                }
            } else {
                // Whole groups of four are stored: room for them (the rows are cut to n).
                out.size(n.next_multiple_of(4), curl, geo, force.is_some());
                let q = (kc, xi, vi, fo, list, soa, &mut *out);
                match kind {
                    (true, _, _) => avx2::terms::<true, false, NONE, false>(q),
                    (false, false, _) => avx2::terms::<false, false, NONE, false>(q),
                    (false, true, None) => avx2::terms::<false, true, NONE, false>(q),
                    (false, true, Some((false, false))) => {
                        avx2::terms::<false, true, FLUID, false>(q)
                    }
                    (false, true, Some((true, false))) => {
                        avx2::terms::<false, true, SIDE, false>(q)
                    }
                    (false, true, Some((false, true))) => {
                        avx2::terms::<false, true, FLUID, true>(q)
                    }
                    (false, true, Some((true, true))) => avx2::terms::<false, true, SIDE, true>(q),
                }
            }
        }
        return out.rows(n, curl, geo, force.is_some());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = fast; // only the x86-64 build has the eight-lane loops
    for (k, &t) in list.iter().enumerate() {
        let t = t as usize;
        let d = [xi[0] - soa.x[t], xi[1] - soa.y[t], xi[2] - soa.z[t]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let inv_r = 1.0 / r2.max(1e-300).sqrt();
        let q = r2 * inv_r * kc.inv_h;
        let (f, fp) = kc.kernel.shape_d(q);
        let dv = [vi[0] - soa.vx[t], vi[1] - soa.vy[t], vi[2] - soa.vz[t]];
        out.w[k] = kc.s * f;
        out.f[k] = kc.g * fp * kc.h * inv_r;
        out.inv_r[k] = inv_r;
        out.m[k] = soa.m[t];
        out.vd[k] = dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2];
        if curl {
            out.cr[0][k] = dv[1] * d[2] - dv[2] * d[1];
            out.cr[1][k] = dv[2] * d[0] - dv[0] * d[2];
            out.cr[2][k] = dv[0] * d[1] - dv[1] * d[0];
        }
        if geo {
            for c in 0..3 {
                out.d[c][k] = d[c];
            }
            out.r2[k] = r2;
        }
        if let Some(fo) = force {
            let vr = out.vd[k];
            let pv = fo.viscosity(soa, t, vr, r2);
            if fo.side {
                let s = soa.m[t] * (fo.pterm + soa.pt[t] + pv) * out.f[k];
                for c in 0..3 {
                    out.fi[c][k] = s * d[c];
                }
                let vi = fo.v;
                out.ei[k] = if soa.conducts[t] == 0.0 {
                    s * (vi[0] * d[0] + vi[1] * d[1] + vi[2] * d[2])
                } else {
                    soa.m[t] * ((fo.pterm + 0.5 * pv) * out.f[k]) * vr
                };
            } else {
                let b = (fo.pterm + soa.pt[t] + pv) * out.f[k];
                let (bi, bj) = (soa.m[t] * b, fo.m * b);
                for c in 0..3 {
                    out.fi[c][k] = bi * d[c];
                    out.fj[c][k] = bj * d[c];
                }
                // Each particle's own p dV: e_i gains P_i (+ half the viscous heat).
                out.ei[k] = soa.m[t] * ((fo.pterm + 0.5 * pv) * out.f[k]) * vr;
                out.ej[k] = fo.m * ((soa.pt[t] + 0.5 * pv) * out.f[k]) * vr;
            }
            let w = vr * inv_r;
            out.vs[k] = fo.c + soa.c[t] - fo.beta_sig * w.min(0.0);
        }
    }
    out.rows(n, curl, geo, force.is_some())
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{ForceOwn, KConst, Own8, Shape, Soa, Terms, UAcc};
    use std::arch::x86_64::*;

    /// Lanes of the last, partial group of eight.
    #[inline(always)]
    fn lanes(rem: usize) -> __mmask8 {
        if rem >= 8 {
            0xff
        } else {
            ((1u32 << rem) - 1) as __mmask8
        }
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    pub(super) unsafe fn scan(
        xi: [f64; 3],
        range: std::ops::Range<usize>,
        soa: &Soa,
        rl2: f64,
        out: *mut u32,
    ) -> usize {
        let (bx, by, bz) = (
            _mm512_set1_pd(xi[0]),
            _mm512_set1_pd(xi[1]),
            _mm512_set1_pd(xi[2]),
        );
        let lim = _mm512_set1_pd(rl2);
        let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let (px, py, pz) = (soa.x.as_ptr(), soa.y.as_ptr(), soa.z.as_ptr());
        let mut k = 0usize;
        let mut s = range.start;
        while s < range.end {
            let m = lanes(range.end - s);
            let dx = _mm512_sub_pd(bx, _mm512_maskz_loadu_pd(m, px.add(s)));
            let dy = _mm512_sub_pd(by, _mm512_maskz_loadu_pd(m, py.add(s)));
            let dz = _mm512_sub_pd(bz, _mm512_maskz_loadu_pd(m, pz.add(s)));
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                _mm512_mul_pd(dz, dz),
            );
            let near = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, r2, lim);
            let idx = _mm256_add_epi32(_mm256_set1_epi32(s as i32), iota);
            _mm256_mask_compressstoreu_epi32(out.add(k) as *mut i32, near, idx);
            k += near.count_ones() as usize;
            s += 8;
        }
        k
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    pub(super) unsafe fn filter(
        xi: [f64; 3],
        list: &[u32],
        soa: &Soa,
        rl2: f64,
        out: *mut u32,
    ) -> usize {
        let b = [
            _mm512_set1_pd(xi[0]),
            _mm512_set1_pd(xi[1]),
            _mm512_set1_pd(xi[2]),
        ];
        let lim = _mm512_set1_pd(rl2);
        let n = list.len();
        let (mut k, mut e) = (0usize, 0usize);
        while e < n {
            let m = lanes(n - e);
            let idx = _mm256_maskz_loadu_epi32(m, list.as_ptr().add(e) as *const i32);
            let (_, r2) = separation(b, idx, soa);
            let near = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, r2, lim);
            _mm256_mask_compressstoreu_epi32(out.add(k) as *mut i32, near, idx);
            k += near.count_ones() as usize;
            e += 8;
        }
        k
    }

    /// The arguments of [`terms`]: constants, i's position, velocity and force values, the
    /// list, the records, the output.
    pub(super) type Query<'a> = (
        &'a KConst,
        [f64; 3],
        [f64; 3],
        ForceOwn,
        &'a [u32],
        &'a Soa,
        &'a mut Terms,
    );

    /// The kernel's shape f(q) and f'(q) of `kc`, lane by lane as `Kernel::shape_d`.
    #[inline(always)]
    unsafe fn shape(kc: &KConst, q: __m512d) -> (__m512d, __m512d) {
        let set = |v: f64| _mm512_set1_pd(v);
        let (zero, one, two) = (set(0.0), set(1.0), set(2.0));
        if kc.shape == Shape::Cubic {
            let a = _mm512_max_pd(_mm512_sub_pd(two, q), zero);
            let b = _mm512_max_pd(_mm512_sub_pd(one, q), zero);
            let f = _mm512_sub_pd(
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(set(0.25), a), a), a),
                _mm512_mul_pd(_mm512_mul_pd(b, b), b),
            );
            let fp = _mm512_add_pd(
                _mm512_mul_pd(_mm512_mul_pd(set(-0.75), a), a),
                _mm512_mul_pd(_mm512_mul_pd(set(3.0), b), b),
            );
            (f, fp)
        } else {
            let a = _mm512_max_pd(_mm512_sub_pd(one, _mm512_mul_pd(set(0.5), q)), zero);
            let a3 = _mm512_mul_pd(_mm512_mul_pd(a, a), a);
            let f = _mm512_mul_pd(
                _mm512_mul_pd(a3, a),
                _mm512_add_pd(_mm512_mul_pd(two, q), one),
            );
            let fp = _mm512_mul_pd(_mm512_mul_pd(set(-5.0), q), a3);
            (f, fp)
        }
    }

    /// x_ij (i at `b`) and r² of eight slots `idx` of `soa`, as the scalar loops compute them.
    #[inline(always)]
    unsafe fn separation(b: [__m512d; 3], idx: __m256i, soa: &Soa) -> ([__m512d; 3], __m512d) {
        let gather = |p: *const f64| _mm512_i32gather_pd::<8>(idx, p);
        let dx = _mm512_sub_pd(b[0], gather(soa.x.as_ptr()));
        let dy = _mm512_sub_pd(b[1], gather(soa.y.as_ptr()));
        let dz = _mm512_sub_pd(b[2], gather(soa.z.as_ptr()));
        let r2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
            _mm512_mul_pd(dz, dz),
        );
        ([dx, dy, dz], r2)
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    pub(super) unsafe fn shepard(
        kc: &KConst,
        xi: [f64; 3],
        list: &[u32],
        soa: &Soa,
        out: *mut f64,
    ) {
        let set = |v: f64| _mm512_set1_pd(v);
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let (s, inv_h) = (set(kc.s), set(kc.inv_h));
        let n = list.len();
        let mut k = 0usize;
        while k < n {
            let m = lanes(n - k);
            let idx = _mm256_maskz_loadu_epi32(m, list.as_ptr().add(k) as *const i32);
            let (_, r2) = separation(b, idx, soa);
            let q = _mm512_mul_pd(_mm512_sqrt_pd(r2), inv_h);
            let (f, _) = shape(kc, q);
            _mm512_mask_storeu_pd(out.add(k), m, _mm512_mul_pd(s, f));
            k += 8;
        }
    }

    /// The force terms of [`terms`]: none, fluid pairs, walls and images.
    pub(super) const NONE: u8 = 0;
    pub(super) const FLUID: u8 = 1;
    pub(super) const SIDE: u8 = 2;

    /// The pair terms of eight lanes, as the scalar loops compute them (the fields a
    /// combination of flags does not ask for are zero and optimised away).
    #[derive(Clone, Copy)]
    struct Lane {
        w: __m512d,
        f: __m512d,
        inv_r: __m512d,
        mj: __m512d,
        vd: __m512d,
        cr: [__m512d; 3],
        d: [__m512d; 3],
        r2: __m512d,
        fi: [__m512d; 3],
        fj: [__m512d; 3],
        ei: __m512d,
        ej: __m512d,
        vs: __m512d,
    }

    /// Lanes `idx` of `soa` against i at `b` moving at `bv`.
    #[inline(always)]
    unsafe fn lane<const CURL: bool, const FORCE: u8, const VISC: bool>(
        kc: &KConst,
        b: [__m512d; 3],
        bv: [__m512d; 3],
        fo: &ForceOwn,
        idx: __m256i,
        soa: &Soa,
    ) -> Lane {
        let set = |v: f64| _mm512_set1_pd(v);
        let (zero, one, tiny) = (set(0.0), set(1.0), set(1e-300));
        let (s, g, h, inv_h) = (set(kc.s), set(kc.g), set(kc.h), set(kc.inv_h));
        let gather = |p: *const f64| _mm512_i32gather_pd::<8>(idx, p);
        let ([dx, dy, dz], r2) = separation(b, idx, soa);
        let inv_r = _mm512_div_pd(one, _mm512_sqrt_pd(_mm512_max_pd(r2, tiny)));
        let q = _mm512_mul_pd(_mm512_mul_pd(r2, inv_r), inv_h);
        let (f, fp) = shape(kc, q);
        let dvx = _mm512_sub_pd(bv[0], gather(soa.vx.as_ptr()));
        let dvy = _mm512_sub_pd(bv[1], gather(soa.vy.as_ptr()));
        let dvz = _mm512_sub_pd(bv[2], gather(soa.vz.as_ptr()));
        let vd = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dvx, dx), _mm512_mul_pd(dvy, dy)),
            _mm512_mul_pd(dvz, dz),
        );
        let mj = gather(soa.m.as_ptr());
        let fk = _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(g, fp), h), inv_r);
        let mut out = Lane {
            w: _mm512_mul_pd(s, f),
            f: fk,
            inv_r,
            mj,
            vd,
            cr: [zero; 3],
            d: [dx, dy, dz],
            r2,
            fi: [zero; 3],
            fj: [zero; 3],
            ei: zero,
            ej: zero,
            vs: zero,
        };
        if CURL {
            out.cr = [
                _mm512_sub_pd(_mm512_mul_pd(dvy, dz), _mm512_mul_pd(dvz, dy)),
                _mm512_sub_pd(_mm512_mul_pd(dvz, dx), _mm512_mul_pd(dvx, dz)),
                _mm512_sub_pd(_mm512_mul_pd(dvx, dy), _mm512_mul_pd(dvy, dx)),
            ];
        }
        if FORCE != NONE {
            // The scalar loop's operations lane by lane: (P_i + P_j + Π_ij), then B or S, …
            let half = set(0.5);
            let cj = gather(soa.c.as_ptr());
            let pv = if VISC {
                // `Rec::viscosity`: Π_ij where v_ij·x_ij < 0, +0 elsewhere (and for NaN).
                let v = fo.visc.unwrap_or(super::ViscOwn {
                    alpha: 0.0,
                    rho: 0.0,
                    h: 0.0,
                    beta_ratio: 0.0,
                });
                let (ai, aj) = (set(v.alpha), gather(soa.alpha.as_ptr()));
                let mean = _mm512_mul_pd(half, _mm512_add_pd(ai, aj));
                let aij = if FORCE == SIDE {
                    let wall = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(aj, zero);
                    _mm512_mask_blend_pd(wall, mean, ai)
                } else {
                    mean
                };
                let hb = set(v.h);
                let cb = _mm512_mul_pd(half, _mm512_add_pd(set(fo.c), cj));
                let rhob = _mm512_mul_pd(half, _mm512_add_pd(set(v.rho), gather(soa.rho.as_ptr())));
                let mu = _mm512_div_pd(
                    _mm512_mul_pd(hb, vd),
                    _mm512_add_pd(r2, _mm512_mul_pd(_mm512_mul_pd(set(0.01), hb), hb)),
                );
                // −α_ij by its sign bit, as the scalar negation.
                let neg = _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(aij),
                    _mm512_set1_epi64(i64::MIN),
                ));
                let num = _mm512_add_pd(
                    _mm512_mul_pd(_mm512_mul_pd(neg, cb), mu),
                    _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(set(v.beta_ratio), aij), mu), mu),
                );
                let approaching = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(vd, zero);
                _mm512_maskz_mov_pd(approaching, _mm512_div_pd(num, rhob))
            } else {
                zero
            };
            let pt = _mm512_add_pd(_mm512_add_pd(set(fo.pterm), gather(soa.pt.as_ptr())), pv);
            let d = [dx, dy, dz];
            if FORCE == FLUID {
                let b = _mm512_mul_pd(pt, fk);
                let (bi, bj) = (_mm512_mul_pd(mj, b), _mm512_mul_pd(set(fo.m), b));
                for c in 0..3 {
                    out.fi[c] = _mm512_mul_pd(bi, d[c]);
                    out.fj[c] = _mm512_mul_pd(bj, d[c]);
                }
                let hv = _mm512_mul_pd(half, pv);
                let own_i = _mm512_mul_pd(_mm512_add_pd(set(fo.pterm), hv), fk);
                let own_j = _mm512_mul_pd(_mm512_add_pd(gather(soa.pt.as_ptr()), hv), fk);
                out.ei = _mm512_mul_pd(_mm512_mul_pd(mj, own_i), vd);
                out.ej = _mm512_mul_pd(_mm512_mul_pd(set(fo.m), own_j), vd);
            } else {
                let sc = _mm512_mul_pd(_mm512_mul_pd(mj, pt), fk);
                for c in 0..3 {
                    out.fi[c] = _mm512_mul_pd(sc, d[c]);
                }
                let vid = _mm512_add_pd(
                    _mm512_add_pd(
                        _mm512_mul_pd(set(fo.v[0]), dx),
                        _mm512_mul_pd(set(fo.v[1]), dy),
                    ),
                    _mm512_mul_pd(set(fo.v[2]), dz),
                );
                let wall = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(gather(soa.conducts.as_ptr()), zero);
                let own_i =
                    _mm512_mul_pd(_mm512_add_pd(set(fo.pterm), _mm512_mul_pd(half, pv)), fk);
                out.ei = _mm512_mask_blend_pd(
                    wall,
                    _mm512_mul_pd(_mm512_mul_pd(mj, own_i), vd),
                    _mm512_mul_pd(sc, vid),
                );
            }
            // min(w, 0) gives 0 for a NaN w, as f64::min; a zero's sign cannot reach vs
            // (c_i + c_j ≥ 0 minus ±0).
            let w = _mm512_min_pd(_mm512_mul_pd(vd, inv_r), zero);
            out.vs = _mm512_sub_pd(
                _mm512_add_pd(set(fo.c), cj),
                _mm512_mul_pd(set(fo.beta_sig), w),
            );
        }
        out
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    pub(super) unsafe fn terms<
        const CURL: bool,
        const GEO: bool,
        const FORCE: u8,
        const VISC: bool,
    >(
        (kc, xi, vi, fo, list, soa, out): Query,
    ) {
        let set = |v: f64| _mm512_set1_pd(v);
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let bv = [set(vi[0]), set(vi[1]), set(vi[2])];
        let n = list.len();
        let mut k = 0usize;
        while k < n {
            let m = lanes(n - k);
            // Lanes past the end gather slot 0 (present: the list is not empty) and are not
            // stored.
            let idx = _mm256_maskz_loadu_epi32(m, list.as_ptr().add(k) as *const i32);
            let l = lane::<CURL, FORCE, VISC>(kc, b, bv, &fo, idx, soa);
            let store = |dst: &mut Vec<f64>, v: __m512d| {
                _mm512_mask_storeu_pd(dst.as_mut_ptr().add(k), m, v)
            };
            store(&mut out.w, l.w);
            store(&mut out.inv_r, l.inv_r);
            store(&mut out.m, l.mj);
            store(&mut out.vd, l.vd);
            if CURL {
                for (dst, v) in out.cr.iter_mut().zip(l.cr) {
                    store(dst, v);
                }
            }
            if GEO {
                for (dst, v) in out.d.iter_mut().zip(l.d) {
                    store(dst, v);
                }
                store(&mut out.r2, l.r2);
            }
            if FORCE != NONE {
                for (dst, v) in out.fi.iter_mut().zip(l.fi) {
                    store(dst, v);
                }
                if FORCE == FLUID {
                    for (dst, v) in out.fj.iter_mut().zip(l.fj) {
                        store(dst, v);
                    }
                    store(&mut out.ej, l.ej);
                }
                store(&mut out.ei, l.ei);
                store(&mut out.vs, l.vs);
            }
            store(&mut out.f, l.f);
            k += 8;
        }
    }

    /// Rows `r[k]` of the 8×8 matrix whose columns are `c`: r[k][f] = c[f][k].
    #[inline(always)]
    unsafe fn transpose(c: [__m512d; 8]) -> [__m512d; 8] {
        let a = [
            _mm512_unpacklo_pd(c[0], c[1]),
            _mm512_unpackhi_pd(c[0], c[1]),
            _mm512_unpacklo_pd(c[2], c[3]),
            _mm512_unpackhi_pd(c[2], c[3]),
            _mm512_unpacklo_pd(c[4], c[5]),
            _mm512_unpackhi_pd(c[4], c[5]),
            _mm512_unpacklo_pd(c[6], c[7]),
            _mm512_unpackhi_pd(c[6], c[7]),
        ];
        // b[0]: lanes 0 and 4 of columns 0–3, b[1]: lanes 2, 6, b[2]: 1, 5, b[3]: 3, 7; b[4..]
        // the same of columns 4–7.
        let b = [
            _mm512_shuffle_f64x2::<0x88>(a[0], a[2]),
            _mm512_shuffle_f64x2::<0xDD>(a[0], a[2]),
            _mm512_shuffle_f64x2::<0x88>(a[1], a[3]),
            _mm512_shuffle_f64x2::<0xDD>(a[1], a[3]),
            _mm512_shuffle_f64x2::<0x88>(a[4], a[6]),
            _mm512_shuffle_f64x2::<0xDD>(a[4], a[6]),
            _mm512_shuffle_f64x2::<0x88>(a[5], a[7]),
            _mm512_shuffle_f64x2::<0xDD>(a[5], a[7]),
        ];
        [
            _mm512_shuffle_f64x2::<0x88>(b[0], b[4]),
            _mm512_shuffle_f64x2::<0x88>(b[2], b[6]),
            _mm512_shuffle_f64x2::<0x88>(b[1], b[5]),
            _mm512_shuffle_f64x2::<0x88>(b[3], b[7]),
            _mm512_shuffle_f64x2::<0xDD>(b[0], b[4]),
            _mm512_shuffle_f64x2::<0xDD>(b[2], b[6]),
            _mm512_shuffle_f64x2::<0xDD>(b[1], b[5]),
            _mm512_shuffle_f64x2::<0xDD>(b[3], b[7]),
        ]
    }

    /// The arguments of [`sweep`]: constants, i's position, velocity and force values, the
    /// list, the records.
    pub(super) type SweepQuery<'a> = (&'a KConst, [f64; 3], [f64; 3], ForceOwn, &'a [u32], &'a Soa);

    /// [`super::sweep`] of a non-empty list: the scalar loops' sums lane by lane — i's of
    /// entry e in lane e mod 8, j's (FLUID) one slot after another as their rows.
    #[target_feature(enable = "avx512f,avx512vl")]
    pub(super) unsafe fn sweep<const FORCE: u8, const VISC: bool>(
        (kc, xi, vi, fo, list, soa): SweepQuery,
        own: &mut Own8,
        part: &mut [UAcc],
        start: usize,
    ) {
        let set = |v: f64| _mm512_set1_pd(v);
        let (zero, one) = (set(0.0), set(1.0));
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let bv = [set(vi[0]), set(vi[1]), set(vi[2])];
        let mi = set(fo.m);
        let ld = |a: &[f64; 8]| _mm512_loadu_pd(a.as_ptr());
        let (mut nd, mut div, mut de, mut vs) =
            (ld(&own.nd), ld(&own.div), ld(&own.dedt), ld(&own.vsig));
        let mut acc = [ld(&own.acc[0]), ld(&own.acc[1]), ld(&own.acc[2])];
        let n = list.len();
        let mut k = 0usize;
        while k < n {
            let m = lanes(n - k);
            let idx = _mm256_maskz_loadu_epi32(m, list.as_ptr().add(k) as *const i32);
            let l = lane::<false, FORCE, VISC>(kc, b, bv, &fo, idx, soa);
            // The force terms where r² ≠ 0 (`!=`: true for a NaN too).
            let nz = _mm512_mask_cmp_pd_mask::<_CMP_NEQ_UQ>(m, l.r2, zero);
            nd = _mm512_mask_add_pd(nd, m, nd, l.w);
            // `DAcc::fluid_half`: m_j (F v_ij·x_ij); `DAcc::side_pair`: (m_j F) v_ij·x_ij.
            let dv = if FORCE == FLUID {
                _mm512_mul_pd(l.mj, _mm512_mul_pd(l.f, l.vd))
            } else {
                _mm512_mul_pd(_mm512_mul_pd(l.mj, l.f), l.vd)
            };
            div = _mm512_mask_add_pd(div, m, div, dv);
            for c in 0..3 {
                acc[c] = _mm512_mask_sub_pd(acc[c], nz, acc[c], l.fi[c]);
            }
            de = _mm512_mask_add_pd(de, nz, de, l.ei);
            // `if vs > v_sig { v_sig = vs }`: MAX(vs, v_sig) is vs where vs > v_sig, else v_sig.
            vs = _mm512_mask_max_pd(vs, nz, l.vs, vs);
            if FORCE == FLUID {
                // j's halves (`UAcc::fluid_density`, `FAcc::fluid_terms`) as rows of UAcc.
                let dj = _mm512_mul_pd(mi, _mm512_mul_pd(l.f, l.vd));
                let rows = transpose([l.w, dj, l.fj[0], l.fj[1], l.fj[2], l.ej, l.vs, one]);
                for (j, row) in rows.iter().enumerate().take((n - k).min(8)) {
                    let t = *list.get_unchecked(k + j) as usize - start;
                    assert!(t < part.len(), "pair slot outside the block's window");
                    let p = part.as_mut_ptr().add(t) as *mut f64;
                    let cur = _mm512_load_pd(p);
                    let sum = _mm512_add_pd(cur, *row);
                    // Lane 6 (v_sig) the maximum, the rest sums; r² = 0: density terms only.
                    let new = _mm512_mask_blend_pd(0x40, sum, _mm512_max_pd(*row, cur));
                    let keep = if nz >> j & 1 == 1 { 0xFF } else { 0x83 };
                    _mm512_mask_store_pd(p, keep, new);
                }
            }
            k += 8;
        }
        let st = |a: &mut [f64; 8], v: __m512d| _mm512_storeu_pd(a.as_mut_ptr(), v);
        st(&mut own.nd, nd);
        st(&mut own.div, div);
        st(&mut own.dedt, de);
        st(&mut own.vsig, vs);
        for c in 0..3 {
            st(&mut own.acc[c], acc[c]);
        }
    }
}

/// The loops of [`x86`] four lanes at a time with AVX2, for CPUs without AVX-512: the same
/// IEEE operations lane by lane (no fused multiply–add), so the same bits as the scalar loops.
/// Records are loaded slot by slot (AVX2's gathers are no faster than that on the CPUs that
/// lack AVX-512). The sweep keeps i's eight lanes as two halves of four (entry e in lane
/// e mod 8, as the scalar loops and the eight-lane sweep) and adds j's halves slot by slot.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::x86::{Query, SweepQuery, FLUID, NONE, SIDE};
    use super::{ForceOwn, KConst, Own8, Shape, Soa, UAcc};
    use std::arch::x86_64::*;

    /// Four values of `p` at the slots `i`.
    #[inline(always)]
    unsafe fn load(p: &[f64], i: [usize; 4]) -> __m256d {
        _mm256_setr_pd(
            *p.get_unchecked(i[0]),
            *p.get_unchecked(i[1]),
            *p.get_unchecked(i[2]),
            *p.get_unchecked(i[3]),
        )
    }

    /// Entries `k..k+4` of `list`, slot 0 past its end (present: the list is not empty).
    #[inline(always)]
    unsafe fn slots(list: &[u32], k: usize) -> [usize; 4] {
        let mut i = [0usize; 4];
        for (j, s) in i.iter_mut().enumerate() {
            if k + j < list.len() {
                *s = *list.get_unchecked(k + j) as usize;
            }
        }
        i
    }

    /// x_ij (i at `b`) and r² of slots `i`, as the scalar loops compute them.
    #[inline(always)]
    unsafe fn separation(b: [__m256d; 3], i: [usize; 4], soa: &Soa) -> ([__m256d; 3], __m256d) {
        let dx = _mm256_sub_pd(b[0], load(&soa.x, i));
        let dy = _mm256_sub_pd(b[1], load(&soa.y, i));
        let dz = _mm256_sub_pd(b[2], load(&soa.z, i));
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        ([dx, dy, dz], r2)
    }

    /// Appends the lanes of `bits` among the first `valid` of `slot`, in order, at `out[k]`;
    /// returns the new count (one write per lane, the cursor advances for the near ones).
    #[inline(always)]
    unsafe fn compact(
        bits: i32,
        slot: [u32; 4],
        valid: usize,
        out: *mut u32,
        mut k: usize,
    ) -> usize {
        for (j, &s) in slot.iter().enumerate().take(valid) {
            *out.add(k) = s;
            k += (bits >> j & 1) as usize;
        }
        k
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn scan(
        xi: [f64; 3],
        range: std::ops::Range<usize>,
        soa: &Soa,
        rl2: f64,
        out: *mut u32,
    ) -> usize {
        let b = [
            _mm256_set1_pd(xi[0]),
            _mm256_set1_pd(xi[1]),
            _mm256_set1_pd(xi[2]),
        ];
        let lim = _mm256_set1_pd(rl2);
        let mut k = 0usize;
        let mut s = range.start;
        while s + 4 <= range.end {
            let dx = _mm256_sub_pd(b[0], _mm256_loadu_pd(soa.x.as_ptr().add(s)));
            let dy = _mm256_sub_pd(b[1], _mm256_loadu_pd(soa.y.as_ptr().add(s)));
            let dz = _mm256_sub_pd(b[2], _mm256_loadu_pd(soa.z.as_ptr().add(s)));
            let r2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                _mm256_mul_pd(dz, dz),
            );
            let bits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, lim));
            let t = s as u32;
            k = compact(bits, [t, t + 1, t + 2, t + 3], 4, out, k);
            s += 4;
        }
        if s < range.end {
            let valid = range.end - s;
            let i = [s, s + (valid > 1) as usize, s + 2 * (valid > 2) as usize, s];
            let (_, r2) = separation(b, i, soa);
            let bits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, lim));
            let t = s as u32;
            k = compact(bits, [t, t + 1, t + 2, t + 3], valid, out, k);
        }
        k
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn filter(
        xi: [f64; 3],
        list: &[u32],
        soa: &Soa,
        rl2: f64,
        out: *mut u32,
    ) -> usize {
        let b = [
            _mm256_set1_pd(xi[0]),
            _mm256_set1_pd(xi[1]),
            _mm256_set1_pd(xi[2]),
        ];
        let lim = _mm256_set1_pd(rl2);
        let n = list.len();
        let (mut k, mut e) = (0usize, 0usize);
        while e < n {
            let i = slots(list, e);
            let (_, r2) = separation(b, i, soa);
            let bits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, lim));
            let slot = i.map(|s| s as u32);
            k = compact(bits, slot, (n - e).min(4), out, k);
            e += 4;
        }
        k
    }

    /// The kernel's shape f(q) and f'(q) of `kc`, lane by lane as `Kernel::shape_d`.
    #[inline(always)]
    unsafe fn shape(kc: &KConst, q: __m256d) -> (__m256d, __m256d) {
        let set = |v: f64| _mm256_set1_pd(v);
        let (zero, one, two) = (set(0.0), set(1.0), set(2.0));
        if kc.shape == Shape::Cubic {
            let a = _mm256_max_pd(_mm256_sub_pd(two, q), zero);
            let b = _mm256_max_pd(_mm256_sub_pd(one, q), zero);
            let f = _mm256_sub_pd(
                _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(set(0.25), a), a), a),
                _mm256_mul_pd(_mm256_mul_pd(b, b), b),
            );
            let fp = _mm256_add_pd(
                _mm256_mul_pd(_mm256_mul_pd(set(-0.75), a), a),
                _mm256_mul_pd(_mm256_mul_pd(set(3.0), b), b),
            );
            (f, fp)
        } else {
            let a = _mm256_max_pd(_mm256_sub_pd(one, _mm256_mul_pd(set(0.5), q)), zero);
            let a3 = _mm256_mul_pd(_mm256_mul_pd(a, a), a);
            let f = _mm256_mul_pd(
                _mm256_mul_pd(a3, a),
                _mm256_add_pd(_mm256_mul_pd(two, q), one),
            );
            let fp = _mm256_mul_pd(_mm256_mul_pd(set(-5.0), q), a3);
            (f, fp)
        }
    }

    /// Stores whole groups of four: `out` has room up to the list's length rounded up.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn shepard(
        kc: &KConst,
        xi: [f64; 3],
        list: &[u32],
        soa: &Soa,
        out: *mut f64,
    ) {
        let set = |v: f64| _mm256_set1_pd(v);
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let (s, inv_h) = (set(kc.s), set(kc.inv_h));
        let mut k = 0usize;
        while k < list.len() {
            let (_, r2) = separation(b, slots(list, k), soa);
            let q = _mm256_mul_pd(_mm256_sqrt_pd(r2), inv_h);
            let (f, _) = shape(kc, q);
            _mm256_storeu_pd(out.add(k), _mm256_mul_pd(s, f));
            k += 4;
        }
    }

    /// The pair terms of four lanes, as the scalar loops compute them.
    struct Lane {
        w: __m256d,
        f: __m256d,
        inv_r: __m256d,
        mj: __m256d,
        vd: __m256d,
        cr: [__m256d; 3],
        d: [__m256d; 3],
        r2: __m256d,
        fi: [__m256d; 3],
        fj: [__m256d; 3],
        ei: __m256d,
        ej: __m256d,
        vs: __m256d,
    }

    /// Lanes `i` of `soa` against i at `b` moving at `bv` (`x86::lane`, four lanes).
    #[inline(always)]
    unsafe fn lane<const CURL: bool, const FORCE: u8, const VISC: bool>(
        kc: &KConst,
        b: [__m256d; 3],
        bv: [__m256d; 3],
        fo: &ForceOwn,
        i: [usize; 4],
        soa: &Soa,
    ) -> Lane {
        let set = |v: f64| _mm256_set1_pd(v);
        let (zero, one, tiny) = (set(0.0), set(1.0), set(1e-300));
        let (s, g, h, inv_h) = (set(kc.s), set(kc.g), set(kc.h), set(kc.inv_h));
        let ([dx, dy, dz], r2) = separation(b, i, soa);
        let inv_r = _mm256_div_pd(one, _mm256_sqrt_pd(_mm256_max_pd(r2, tiny)));
        let q = _mm256_mul_pd(_mm256_mul_pd(r2, inv_r), inv_h);
        let (f, fp) = shape(kc, q);
        let dvx = _mm256_sub_pd(bv[0], load(&soa.vx, i));
        let dvy = _mm256_sub_pd(bv[1], load(&soa.vy, i));
        let dvz = _mm256_sub_pd(bv[2], load(&soa.vz, i));
        let vd = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dvx, dx), _mm256_mul_pd(dvy, dy)),
            _mm256_mul_pd(dvz, dz),
        );
        let mj = load(&soa.m, i);
        let fk = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(g, fp), h), inv_r);
        let mut out = Lane {
            w: _mm256_mul_pd(s, f),
            f: fk,
            inv_r,
            mj,
            vd,
            cr: [zero; 3],
            d: [dx, dy, dz],
            r2,
            fi: [zero; 3],
            fj: [zero; 3],
            ei: zero,
            ej: zero,
            vs: zero,
        };
        if CURL {
            out.cr = [
                _mm256_sub_pd(_mm256_mul_pd(dvy, dz), _mm256_mul_pd(dvz, dy)),
                _mm256_sub_pd(_mm256_mul_pd(dvz, dx), _mm256_mul_pd(dvx, dz)),
                _mm256_sub_pd(_mm256_mul_pd(dvx, dy), _mm256_mul_pd(dvy, dx)),
            ];
        }
        if FORCE != NONE {
            let half = set(0.5);
            let cj = load(&soa.c, i);
            let pv = if VISC {
                let v = fo.visc.unwrap_or(super::ViscOwn {
                    alpha: 0.0,
                    rho: 0.0,
                    h: 0.0,
                    beta_ratio: 0.0,
                });
                let (ai, aj) = (set(v.alpha), load(&soa.alpha, i));
                let mean = _mm256_mul_pd(half, _mm256_add_pd(ai, aj));
                let aij = if FORCE == SIDE {
                    let wall = _mm256_cmp_pd::<_CMP_LT_OQ>(aj, zero);
                    _mm256_blendv_pd(mean, ai, wall)
                } else {
                    mean
                };
                let hb = set(v.h);
                let cb = _mm256_mul_pd(half, _mm256_add_pd(set(fo.c), cj));
                let rhob = _mm256_mul_pd(half, _mm256_add_pd(set(v.rho), load(&soa.rho, i)));
                let mu = _mm256_div_pd(
                    _mm256_mul_pd(hb, vd),
                    _mm256_add_pd(r2, _mm256_mul_pd(_mm256_mul_pd(set(0.01), hb), hb)),
                );
                // −α_ij by its sign bit, as the scalar negation.
                let neg = _mm256_xor_pd(aij, set(-0.0));
                let num = _mm256_add_pd(
                    _mm256_mul_pd(_mm256_mul_pd(neg, cb), mu),
                    _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(set(v.beta_ratio), aij), mu), mu),
                );
                let approaching = _mm256_cmp_pd::<_CMP_LT_OQ>(vd, zero);
                _mm256_and_pd(approaching, _mm256_div_pd(num, rhob))
            } else {
                zero
            };
            let pt = _mm256_add_pd(_mm256_add_pd(set(fo.pterm), load(&soa.pt, i)), pv);
            let d = [dx, dy, dz];
            if FORCE == FLUID {
                let b = _mm256_mul_pd(pt, fk);
                let (bi, bj) = (_mm256_mul_pd(mj, b), _mm256_mul_pd(set(fo.m), b));
                for c in 0..3 {
                    out.fi[c] = _mm256_mul_pd(bi, d[c]);
                    out.fj[c] = _mm256_mul_pd(bj, d[c]);
                }
                let hv = _mm256_mul_pd(half, pv);
                let own_i = _mm256_mul_pd(_mm256_add_pd(set(fo.pterm), hv), fk);
                let own_j = _mm256_mul_pd(_mm256_add_pd(load(&soa.pt, i), hv), fk);
                out.ei = _mm256_mul_pd(_mm256_mul_pd(mj, own_i), vd);
                out.ej = _mm256_mul_pd(_mm256_mul_pd(set(fo.m), own_j), vd);
            } else {
                let sc = _mm256_mul_pd(_mm256_mul_pd(mj, pt), fk);
                for c in 0..3 {
                    out.fi[c] = _mm256_mul_pd(sc, d[c]);
                }
                let vid = _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_mul_pd(set(fo.v[0]), dx),
                        _mm256_mul_pd(set(fo.v[1]), dy),
                    ),
                    _mm256_mul_pd(set(fo.v[2]), dz),
                );
                let wall = _mm256_cmp_pd::<_CMP_EQ_OQ>(load(&soa.conducts, i), zero);
                let own_i =
                    _mm256_mul_pd(_mm256_add_pd(set(fo.pterm), _mm256_mul_pd(half, pv)), fk);
                out.ei = _mm256_blendv_pd(
                    _mm256_mul_pd(_mm256_mul_pd(mj, own_i), vd),
                    _mm256_mul_pd(sc, vid),
                    wall,
                );
            }
            let w = _mm256_min_pd(_mm256_mul_pd(vd, inv_r), zero);
            out.vs = _mm256_sub_pd(
                _mm256_add_pd(set(fo.c), cj),
                _mm256_mul_pd(set(fo.beta_sig), w),
            );
        }
        out
    }

    /// Stores whole groups of four: the arrays asked for hold the list's length rounded up.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn terms<
        const CURL: bool,
        const GEO: bool,
        const FORCE: u8,
        const VISC: bool,
    >(
        (kc, xi, vi, fo, list, soa, out): Query,
    ) {
        let set = |v: f64| _mm256_set1_pd(v);
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let bv = [set(vi[0]), set(vi[1]), set(vi[2])];
        let n = list.len();
        let mut k = 0usize;
        while k < n {
            let l = lane::<CURL, FORCE, VISC>(kc, b, bv, &fo, slots(list, k), soa);
            let store = |dst: &mut Vec<f64>, v: __m256d| {
                debug_assert!(dst.len() >= k + 4);
                _mm256_storeu_pd(dst.as_mut_ptr().add(k), v)
            };
            store(&mut out.w, l.w);
            store(&mut out.inv_r, l.inv_r);
            store(&mut out.m, l.mj);
            store(&mut out.vd, l.vd);
            if CURL {
                for (dst, v) in out.cr.iter_mut().zip(l.cr) {
                    store(dst, v);
                }
            }
            if GEO {
                for (dst, v) in out.d.iter_mut().zip(l.d) {
                    store(dst, v);
                }
                store(&mut out.r2, l.r2);
            }
            if FORCE != NONE {
                for (dst, v) in out.fi.iter_mut().zip(l.fi) {
                    store(dst, v);
                }
                if FORCE == FLUID {
                    for (dst, v) in out.fj.iter_mut().zip(l.fj) {
                        store(dst, v);
                    }
                    store(&mut out.ej, l.ej);
                }
                store(&mut out.ei, l.ei);
                store(&mut out.vs, l.vs);
            }
            store(&mut out.f, l.f);
            k += 4;
        }
    }

    /// Lanes below `rem` (all for rem ≥ 4), as a mask of whole lanes.
    #[inline(always)]
    unsafe fn valid(rem: usize) -> __m256d {
        let iota = _mm256_setr_epi64x(0, 1, 2, 3);
        _mm256_castsi256_pd(_mm256_cmpgt_epi64(
            _mm256_set1_epi64x(rem.min(4) as i64),
            iota,
        ))
    }

    /// Four of i's eight lanes of the one sweep's sums.
    struct Half {
        nd: __m256d,
        div: __m256d,
        de: __m256d,
        vs: __m256d,
        acc: [__m256d; 3],
    }

    impl Half {
        #[inline(always)]
        unsafe fn load(own: &Own8, at: usize) -> Half {
            let ld = |a: &[f64; 8]| _mm256_loadu_pd(a.as_ptr().add(at));
            Half {
                nd: ld(&own.nd),
                div: ld(&own.div),
                de: ld(&own.dedt),
                vs: ld(&own.vsig),
                acc: [ld(&own.acc[0]), ld(&own.acc[1]), ld(&own.acc[2])],
            }
        }

        #[inline(always)]
        unsafe fn store(&self, own: &mut Own8, at: usize) {
            let st = |a: &mut [f64; 8], v: __m256d| _mm256_storeu_pd(a.as_mut_ptr().add(at), v);
            st(&mut own.nd, self.nd);
            st(&mut own.div, self.div);
            st(&mut own.dedt, self.de);
            st(&mut own.vsig, self.vs);
            for c in 0..3 {
                st(&mut own.acc[c], self.acc[c]);
            }
        }
    }

    /// Entries `k..k+4` of the list into `hf` (and j's halves into `part`); `TAIL`: fewer than
    /// four are left, the lanes past the end keep their sums.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    unsafe fn group<const FORCE: u8, const VISC: bool, const TAIL: bool>(
        (kc, _, _, fo, list, soa): SweepQuery,
        b: [__m256d; 3],
        bv: [__m256d; 3],
        hf: &mut Half,
        part: &mut [UAcc],
        start: usize,
        k: usize,
    ) {
        let zero = _mm256_setzero_pd();
        let n = list.len();
        let l = lane::<false, FORCE, VISC>(kc, b, bv, &fo, slots(list, k), soa);
        // The force terms where r² ≠ 0 (`!=`: true for a NaN too).
        let nzr = _mm256_cmp_pd::<_CMP_NEQ_UQ>(l.r2, zero);
        let (m, nz) = if TAIL {
            let m = valid(n - k);
            (m, _mm256_and_pd(m, nzr))
        } else {
            (zero, nzr)
        };
        let dv = if FORCE == FLUID {
            _mm256_mul_pd(l.mj, _mm256_mul_pd(l.f, l.vd))
        } else {
            _mm256_mul_pd(_mm256_mul_pd(l.mj, l.f), l.vd)
        };
        let (nd, div) = (_mm256_add_pd(hf.nd, l.w), _mm256_add_pd(hf.div, dv));
        if TAIL {
            hf.nd = _mm256_blendv_pd(hf.nd, nd, m);
            hf.div = _mm256_blendv_pd(hf.div, div, m);
        } else {
            hf.nd = nd;
            hf.div = div;
        }
        for c in 0..3 {
            hf.acc[c] = _mm256_blendv_pd(hf.acc[c], _mm256_sub_pd(hf.acc[c], l.fi[c]), nz);
        }
        hf.de = _mm256_blendv_pd(hf.de, _mm256_add_pd(hf.de, l.ei), nz);
        hf.vs = _mm256_blendv_pd(hf.vs, _mm256_max_pd(l.vs, hf.vs), nz);
        if FORCE == FLUID {
            // j's halves (`UAcc::fluid_density`, `FAcc::fluid_terms`), as the eight-lane rows:
            // sums, v_sig the larger (MAX: the row's where greater), r² = 0 density terms and
            // the count only.
            let dj = _mm256_mul_pd(_mm256_set1_pd(fo.m), _mm256_mul_pd(l.f, l.vd));
            let st = |v: __m256d| {
                let mut a = [0.0f64; 4];
                _mm256_storeu_pd(a.as_mut_ptr(), v);
                a
            };
            let (w, dj, ej, vsj) = (st(l.w), st(dj), st(l.ej), st(l.vs));
            let fj = [st(l.fj[0]), st(l.fj[1]), st(l.fj[2])];
            let nzb = _mm256_movemask_pd(nz);
            for j in 0..(n - k).min(4) {
                let t = *list.get_unchecked(k + j) as usize - start;
                assert!(t < part.len(), "pair slot outside the block's window");
                let p = part.get_unchecked_mut(t);
                p.nd += w[j];
                p.div += dj[j];
                p.nn += 1.0;
                if nzb >> j & 1 == 1 {
                    for c in 0..3 {
                        p.acc[c] += fj[c][j];
                    }
                    p.dedt += ej[j];
                    p.vsig = if vsj[j] > p.vsig { vsj[j] } else { p.vsig };
                }
            }
        }
    }

    /// [`super::sweep`] of a non-empty list: `x86::sweep`'s sums, i's in two halves of four
    /// lanes (entries 8g..8g+4 in the low half, 8g+4..8g+8 in the high one: two sets of
    /// registers, so no lane is chosen at run time), j's (FLUID) slot by slot in list order.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn sweep<const FORCE: u8, const VISC: bool>(
        q: SweepQuery,
        own: &mut Own8,
        part: &mut [UAcc],
        start: usize,
    ) {
        let (_, xi, vi, _, list, _) = q;
        let set = |v: f64| _mm256_set1_pd(v);
        let b = [set(xi[0]), set(xi[1]), set(xi[2])];
        let bv = [set(vi[0]), set(vi[1]), set(vi[2])];
        let (mut lo, mut hi) = (Half::load(own, 0), Half::load(own, 4));
        let n = list.len();
        let mut k = 0usize;
        while k + 8 <= n {
            group::<FORCE, VISC, false>(q, b, bv, &mut lo, part, start, k);
            group::<FORCE, VISC, false>(q, b, bv, &mut hi, part, start, k + 4);
            k += 8;
        }
        match n - k {
            0 => {}
            1..=3 => group::<FORCE, VISC, true>(q, b, bv, &mut lo, part, start, k),
            4 => group::<FORCE, VISC, false>(q, b, bv, &mut lo, part, start, k),
            _ => {
                group::<FORCE, VISC, false>(q, b, bv, &mut lo, part, start, k);
                group::<FORCE, VISC, true>(q, b, bv, &mut hi, part, start, k + 4);
            }
        }
        lo.store(own, 0);
        hi.store(own, 4);
    }
}
