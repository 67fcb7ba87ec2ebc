//! Smoothing kernels W(r, h) with support radius 2h, in 1, 2 and 3 dimensions.
//!
//! Both kernels are written as W = σ_d / h^d · f(q), q = r/h, so that
//! ∇_i W = (σ_d / h^{d+2}) f'(q)/q · r_ij  and  ∂W/∂h = −σ_d / h^{d+1} · (d f + q f').
//! The cubic spline is evaluated branch-free, f = ¼(2−q)₊³ − (1−q)₊³, which equals the
//! textbook 1 − 1.5q² + 0.75q³ on [0,1) and ¼(2−q)³ on [1,2) (docs/physics.md, "Gas"; the paper's missing ¼
//! is a typo, W must be continuous at q = 1).

use crate::setup::KernelKind;
use std::f64::consts::PI;

/// A kernel bound to a dimension: normalisation σ_d is precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kernel {
    pub kind: KernelKind,
    pub dim: u8,
    sigma: f64,
}

/// Per-h constants: h, 1/h, σ/h^d, σ/h^{d+2}, σ/h^{d+1}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtH {
    pub h: f64,
    pub inv_h: f64,
    s: f64,
    g: f64,
    sh: f64,
}

/// Support radius in units of h.
pub const SUPPORT: f64 = 2.0;

impl Kernel {
    pub fn new(kind: KernelKind, dim: u8) -> Kernel {
        let sigma = match (kind, dim) {
            (KernelKind::CubicSpline, 1) => 2.0 / 3.0,
            (KernelKind::CubicSpline, 2) => 10.0 / (7.0 * PI),
            (KernelKind::CubicSpline, _) => 1.0 / PI,
            // Wendland C2 with support 2h: 1-D (1−q/2)³(1.5q+1)·5/8, 2-D/3-D (1−q/2)⁴(2q+1).
            (KernelKind::WendlandC2, 1) => 5.0 / 8.0,
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (KernelKind::WendlandC2, _) => 21.0 / (16.0 * PI),
        };
        Kernel { kind, dim, sigma }
    }

    /// h^−d.
    #[inline(always)]
    fn inv_hd(&self, inv_h: f64) -> f64 {
        match self.dim {
            1 => inv_h,
            2 => inv_h * inv_h,
            _ => inv_h * inv_h * inv_h,
        }
    }

    /// Shape f(q) and f'(q)/q (finite at q = 0; zero beyond the support).
    #[inline(always)]
    fn shape(&self, q: f64) -> (f64, f64) {
        match self.kind {
            KernelKind::CubicSpline => {
                let a = (2.0 - q).max(0.0);
                let b = (1.0 - q).max(0.0);
                let f = 0.25 * a * a * a - b * b * b;
                // f' = −¾a² + 3b²; f'/q is −3 + 2.25q on [0,1): divide by a safe q.
                let df = -0.75 * a * a + 3.0 * b * b;
                (f, df / q.max(1e-12))
            }
            KernelKind::WendlandC2 => {
                let a = (1.0 - 0.5 * q).max(0.0);
                if self.dim == 1 {
                    let a2 = a * a;
                    (a2 * a * (1.5 * q + 1.0), -3.0 * a2)
                } else {
                    let a3 = a * a * a;
                    (a3 * a * (2.0 * q + 1.0), -5.0 * a3)
                }
            }
        }
    }

    /// Shape f(q) and f'(q), without any division.
    #[inline(always)]
    pub(crate) fn shape_d(&self, q: f64) -> (f64, f64) {
        match self.kind {
            KernelKind::CubicSpline => {
                let a = (2.0 - q).max(0.0);
                let b = (1.0 - q).max(0.0);
                (0.25 * a * a * a - b * b * b, -0.75 * a * a + 3.0 * b * b)
            }
            KernelKind::WendlandC2 => {
                let a = (1.0 - 0.5 * q).max(0.0);
                if self.dim == 1 {
                    let a2 = a * a;
                    (a2 * a * (1.5 * q + 1.0), -3.0 * q * a2)
                } else {
                    let a3 = a * a * a;
                    (a3 * a * (2.0 * q + 1.0), -5.0 * q * a3)
                }
            }
        }
    }

    /// Constants of one smoothing length, for many evaluations at that h.
    #[inline(always)]
    pub fn at(&self, h: f64) -> AtH {
        let inv_h = 1.0 / h;
        let s = self.sigma * self.inv_hd(inv_h);
        AtH {
            h,
            inv_h,
            s,
            g: s * inv_h * inv_h,
            sh: s * inv_h,
        }
    }

    /// (σ/h^d, σ/h^{d+2}) of `a`: W = σ/h^d · f(q) and F = σ/h^{d+2} · f'(q) · h/r, as
    /// [`Kernel::eval_at`] computes them.
    pub fn scales(&self, a: &AtH) -> (f64, f64) {
        (a.s, a.g)
    }

    /// W at distance r for the constants `a` (no division; the same bits as [`Kernel::w`]).
    #[inline(always)]
    pub fn w_at(&self, a: &AtH, r: f64) -> f64 {
        a.s * self.shape_d(r * a.inv_h).0
    }

    /// (W, ∂W/∂h) at distance r for the constants `a` (no division).
    #[inline(always)]
    pub fn w_dh_at(&self, a: &AtH, r: f64) -> (f64, f64) {
        let q = r * a.inv_h;
        let (f, fp) = self.shape_d(q);
        (a.s * f, -a.sh * (self.dim as f64 * f + q * fp))
    }

    /// (W, F, ∂W/∂h) with F = (1/r) ∂W/∂r; `inv_r` = 1/r (any finite value at r = 0, where
    /// f'(0) = 0 makes F·r_ij vanish).
    #[inline(always)]
    pub fn eval_at(&self, a: &AtH, r: f64, inv_r: f64) -> (f64, f64, f64) {
        let q = r * a.inv_h;
        let (f, fp) = self.shape_d(q);
        (
            a.s * f,
            a.g * fp * a.h * inv_r,
            -a.sh * (self.dim as f64 * f + q * fp),
        )
    }

    /// F = (1/r) ∂W/∂r only (force pass).
    #[inline(always)]
    pub fn grad_at(&self, a: &AtH, r: f64, inv_r: f64) -> f64 {
        let (_, fp) = self.shape_d(r * a.inv_h);
        a.g * fp * a.h * inv_r
    }

    /// W(r, h).
    #[inline(always)]
    pub fn w(&self, r: f64, h: f64) -> f64 {
        let inv_h = 1.0 / h;
        let (f, _) = self.shape(r * inv_h);
        self.sigma * self.inv_hd(inv_h) * f
    }

    /// (W, F, ∂W/∂h) with F = (1/r) ∂W/∂r, so that ∇_i W_ij = F · (x_i − x_j).
    #[inline(always)]
    pub fn eval(&self, r: f64, h: f64) -> (f64, f64, f64) {
        let inv_h = 1.0 / h;
        let q = r * inv_h;
        let (f, dfq) = self.shape(q);
        let s = self.sigma * self.inv_hd(inv_h);
        let w = s * f;
        let fgrad = s * inv_h * inv_h * dfq;
        // ∂W/∂h = −(s/h)(d f + q f'), q f' = q² (f'/q).
        let dwdh = -s * inv_h * (self.dim as f64 * f + q * q * dfq);
        (w, fgrad, dwdh)
    }

    /// F = (1/r) ∂W/∂r only (force pass).
    #[inline(always)]
    pub fn grad_factor(&self, r: f64, h: f64) -> f64 {
        let inv_h = 1.0 / h;
        let (_, dfq) = self.shape(r * inv_h);
        self.sigma * self.inv_hd(inv_h) * inv_h * inv_h * dfq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn integrate(k: &Kernel, h: f64, f: impl Fn(f64) -> f64) -> f64 {
        // ∫ f(r) dV over the support, radial measure for the kernel's dimension.
        let n = 20000;
        let rmax = 2.0 * h;
        let dr = rmax / n as f64;
        let mut s = 0.0;
        for i in 0..n {
            let r = (i as f64 + 0.5) * dr;
            let measure = match k.dim {
                1 => 2.0,
                2 => 2.0 * PI * r,
                _ => 4.0 * PI * r * r,
            };
            s += f(r) * measure * dr;
        }
        s
    }

    #[test]
    fn kernels_are_normalised_in_every_dimension() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            for dim in 1..=3u8 {
                let k = Kernel::new(kind, dim);
                let h = 0.37;
                let total = integrate(&k, h, |r| k.w(r, h));
                assert!((total - 1.0).abs() < 1e-6, "{kind:?} d={dim}: ∫W = {total}");
            }
        }
    }

    #[test]
    fn spline_matches_textbook_branches_and_is_continuous() {
        let k = Kernel::new(KernelKind::CubicSpline, 3);
        let h = 1.0;
        for i in 0..=300 {
            let q = i as f64 * 0.01;
            let f = if q < 1.0 {
                1.0 - 1.5 * q * q + 0.75 * q * q * q
            } else if q < 2.0 {
                0.25 * (2.0 - q).powi(3)
            } else {
                0.0
            };
            assert!((k.w(q, h) - f / PI).abs() < 1e-14, "q={q}");
        }
        let eps = 1e-9;
        assert!((k.w(1.0 - eps, h) - k.w(1.0 + eps, h)).abs() < 1e-8);
        assert_eq!(k.w(2.0, h), 0.0);
        assert_eq!(k.w(2.5, h), 0.0);
    }

    #[test]
    fn gradient_and_h_derivative_match_finite_differences() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            for dim in 1..=3u8 {
                let k = Kernel::new(kind, dim);
                let h = 0.8;
                for i in 1..40 {
                    let r = i as f64 * 0.04;
                    let d = 1e-6;
                    let dwdr = (k.w(r + d, h) - k.w(r - d, h)) / (2.0 * d);
                    let dwdh_fd = (k.w(r, h + d) - k.w(r, h - d)) / (2.0 * d);
                    let (_, f, dwdh) = k.eval(r, h);
                    assert!((f * r - dwdr).abs() < 1e-6, "{kind:?} d={dim} r={r}");
                    assert!((dwdh - dwdh_fd).abs() < 1e-6, "{kind:?} d={dim} r={r}");
                    assert_eq!(k.grad_factor(r, h), f);
                    let a = k.at(h);
                    let (w2, f2, dh2) = k.eval_at(&a, r, 1.0 / r);
                    assert!(
                        (w2 - k.w(r, h)).abs() < 1e-12
                            && (f2 - f).abs() < 1e-9 * f.abs().max(1.0)
                            && (dh2 - dwdh).abs() < 1e-9 * dwdh.abs().max(1.0)
                    );
                    assert!((k.w_dh_at(&a, r).1 - dwdh).abs() < 1e-9 * dwdh.abs().max(1.0));
                    assert!((k.grad_at(&a, r, 1.0 / r) - f).abs() < 1e-9 * f.abs().max(1.0));
                }
                // Gradient vanishes at r = 0 (self term) and is finite there.
                let (_, f0, _) = k.eval(0.0, h);
                assert!(f0.is_finite());
            }
        }
    }
}
