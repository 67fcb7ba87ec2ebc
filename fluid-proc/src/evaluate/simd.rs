//! The two innermost loops of the fixed-h pair passes, eight lanes at a time where the CPU has
//! AVX-512 (checked at run time; `Workspace::scalar` forces the scalar loops):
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
}

impl Terms {
    /// At least `n` entries in each array asked for. The arrays only grow (the entries past
    /// a list's length are never read), so a thread's buffers stop being written to once they
    /// are as long as its longest list.
    fn size(&mut self, n: usize, curl: bool, geo: bool) {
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
    }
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

/// True if this CPU runs the eight-lane loops.
pub(super) fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Appends to `cand[..n]` the slots of `range` closer to `xi` than √`rl2` (r² < rl2), in
/// order; returns the new length.
#[inline(always)]
pub(super) fn scan(
    fast: bool,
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
    if fast {
        // SAFETY: `fast` is only set where `available()` said yes; the range lies within the
        // arrays (slots of the grid built over them); at most `range.len()` slots are stored
        // past `n`, within the capacity, and `set_len` covers only those stored.
        unsafe {
            let k = x86::scan(xi, range, soa, rl2, cand.as_mut_ptr().add(n));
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

/// The pair terms of `i` (at `xi`, moving at `vi`) with each slot of `list` (records `soa`);
/// `curl`: v_ij × x_ij too, `geo`: x_ij and r² too.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn terms(
    fast: bool,
    curl: bool,
    geo: bool,
    kc: &KConst,
    xi: [f64; 3],
    vi: [f64; 3],
    list: &[u32],
    soa: &Soa,
    out: &mut Terms,
) {
    out.size(list.len(), curl, geo);
    if list.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if fast && kc.shape != Shape::Wendland1 {
        // SAFETY: as in `scan`; every slot of `list` indexes the arrays of `soa`.
        unsafe {
            match (curl, geo) {
                (true, true) => x86::terms::<true, true>(kc, xi, vi, list, soa, out),
                (true, false) => x86::terms::<true, false>(kc, xi, vi, list, soa, out),
                (false, true) => x86::terms::<false, true>(kc, xi, vi, list, soa, out),
                (false, false) => x86::terms::<false, false>(kc, xi, vi, list, soa, out),
            }
        }
        return;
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
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{KConst, Shape, Soa, Terms};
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
    pub(super) unsafe fn terms<const CURL: bool, const GEO: bool>(
        kc: &KConst,
        xi: [f64; 3],
        vi: [f64; 3],
        list: &[u32],
        soa: &Soa,
        out: &mut Terms,
    ) {
        let set = |v: f64| _mm512_set1_pd(v);
        let (bx, by, bz) = (set(xi[0]), set(xi[1]), set(xi[2]));
        let (bvx, bvy, bvz) = (set(vi[0]), set(vi[1]), set(vi[2]));
        let (zero, one, two, tiny) = (set(0.0), set(1.0), set(2.0), set(1e-300));
        let (s, g, h, inv_h) = (set(kc.s), set(kc.g), set(kc.h), set(kc.inv_h));
        let n = list.len();
        let mut k = 0usize;
        while k < n {
            let m = lanes(n - k);
            // Lanes past the end gather slot 0 (present: the list is not empty) and are not
            // stored.
            let idx = _mm256_maskz_loadu_epi32(m, list.as_ptr().add(k) as *const i32);
            let gather = |p: *const f64| _mm512_i32gather_pd::<8>(idx, p);
            let dx = _mm512_sub_pd(bx, gather(soa.x.as_ptr()));
            let dy = _mm512_sub_pd(by, gather(soa.y.as_ptr()));
            let dz = _mm512_sub_pd(bz, gather(soa.z.as_ptr()));
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                _mm512_mul_pd(dz, dz),
            );
            let inv_r = _mm512_div_pd(one, _mm512_sqrt_pd(_mm512_max_pd(r2, tiny)));
            let q = _mm512_mul_pd(_mm512_mul_pd(r2, inv_r), inv_h);
            let (f, fp) = if kc.shape == Shape::Cubic {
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
            };
            let dvx = _mm512_sub_pd(bvx, gather(soa.vx.as_ptr()));
            let dvy = _mm512_sub_pd(bvy, gather(soa.vy.as_ptr()));
            let dvz = _mm512_sub_pd(bvz, gather(soa.vz.as_ptr()));
            let vd = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dvx, dx), _mm512_mul_pd(dvy, dy)),
                _mm512_mul_pd(dvz, dz),
            );
            let store = |dst: &mut Vec<f64>, v: __m512d| {
                _mm512_mask_storeu_pd(dst.as_mut_ptr().add(k), m, v)
            };
            store(&mut out.w, _mm512_mul_pd(s, f));
            store(
                &mut out.f,
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(g, fp), h), inv_r),
            );
            store(&mut out.inv_r, inv_r);
            store(&mut out.m, gather(soa.m.as_ptr()));
            store(&mut out.vd, vd);
            if CURL {
                let [c0, c1, c2] = &mut out.cr;
                store(
                    c0,
                    _mm512_sub_pd(_mm512_mul_pd(dvy, dz), _mm512_mul_pd(dvz, dy)),
                );
                store(
                    c1,
                    _mm512_sub_pd(_mm512_mul_pd(dvz, dx), _mm512_mul_pd(dvx, dz)),
                );
                store(
                    c2,
                    _mm512_sub_pd(_mm512_mul_pd(dvx, dy), _mm512_mul_pd(dvy, dx)),
                );
            }
            if GEO {
                let [d0, d1, d2] = &mut out.d;
                store(d0, dx);
                store(d1, dy);
                store(d2, dz);
                store(&mut out.r2, r2);
            }
            k += 8;
        }
    }
}
