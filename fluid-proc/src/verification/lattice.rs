//! Linear waves on the simple cubic lattice in 3-D, and the instability of its transverse
//! branch: why the lattice at rest is an unstable equilibrium of the scheme.
//!
//! Linearising the fixed-h scheme (continuity density, symmetric momentum equation, adiabatic
//! gas, P = ρ = 1, c² = γ) for displacements ξ_j = ξ e^{i(k x_j − ωt)} with k along x, as the
//! 1-D [`super::acoustic::lattice_dispersion`] does, gives for a displacement along x
//! (longitudinal) and along y (transverse)
//!
//!   ω_L² = (c² − 2P/ρ) S₁²/ρ² + 2 (P/ρ²) S_xx,    ω_T² = 2 (P/ρ²) S_yy,
//!   S₁ = Σ_j m sin(k x_j) ∂_x W,   S_aa = Σ_j m (1 − cos k x_j) ∂²_a W,
//!
//! over the lattice offsets j ≠ 0 (a transverse displacement changes no density to first
//! order, so only the pressure-tension term acts on it). With the cubic spline S_yy < 0 at
//! every h/dx tried: ω_T² < 0, an exponential growth at the rate √(−ω_T²) — fastest at
//! k dx = π (neighbouring planes moving oppositely), −0.20 c²/h² at h = 1.2 dx. The test below
//! measures that growth in a periodic box.

use crate::setup::KernelKind;
use std::f64::consts::PI;

/// (ω_L², ω_T²) in units of c²/h² of the wave k along x on the simple cubic lattice with
/// h = `h_over_dx` dx, `kernel`, adiabatic index `gamma`.
pub fn lattice_modes(kernel: KernelKind, h_over_dx: f64, k_dx: f64, gamma: f64) -> (f64, f64) {
    let (dx, rho, p) = (1.0f64, 1.0f64, 1.0f64);
    let c2 = gamma * p / rho;
    let h = h_over_dx * dx;
    let m = rho * dx * dx * dx;
    let k = k_dx / dx;
    // 3-D normalisations and the shape's first and second derivatives in q = r/h.
    let d12 = |q: f64| -> (f64, f64) {
        match kernel {
            KernelKind::CubicSpline => {
                let (a, b) = ((2.0 - q).max(0.0), (1.0 - q).max(0.0));
                let s = 1.0 / PI;
                (s * (-0.75 * a * a + 3.0 * b * b), s * (1.5 * a - 6.0 * b))
            }
            KernelKind::WendlandC2 => {
                let a = (1.0 - 0.5 * q).max(0.0);
                let s = 21.0 / (16.0 * PI);
                (
                    s * (-5.0 * q * a * a * a),
                    s * (-5.0 * a * a * a + 7.5 * q * a * a),
                )
            }
        }
    };
    let reach = (2.0 * h_over_dx).ceil() as i64;
    let (mut s1, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            for l in -reach..=reach {
                if i == 0 && j == 0 && l == 0 {
                    continue;
                }
                let (x, y, z) = (i as f64 * dx, j as f64 * dx, l as f64 * dx);
                let r = (x * x + y * y + z * z).sqrt();
                if r >= 2.0 * h {
                    continue;
                }
                let (fp, fpp) = d12(r / h);
                let (w1, w2) = (fp / (h.powi(3) * h), fpp / (h.powi(3) * h * h));
                let wxx = w2 * x * x / (r * r) + w1 * (1.0 / r - x * x / (r * r * r));
                let wyy = w2 * y * y / (r * r) + w1 * (1.0 / r - y * y / (r * r * r));
                s1 += m * (k * x).sin() * w1 * x / r;
                sxx += m * (1.0 - (k * x).cos()) * wxx;
                syy += m * (1.0 - (k * x).cos()) * wyy;
            }
        }
    }
    let wl = (c2 - 2.0 * p / rho) * s1 * s1 / (rho * rho) + 2.0 * p / (rho * rho) * sxx;
    let wt = 2.0 * p / (rho * rho) * syy;
    (wl * h * h / c2, wt * h * h / c2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::*;
    use crate::solver::Solver;
    use crate::verification::energy::energy_setup;
    use crate::verification::SchemeChoice;

    #[test]
    fn long_waves_travel_at_the_sound_speed_and_the_transverse_branch_is_unstable() {
        // k h small: ω_L → c k up to the lattice error of the sums (the cubic spline at
        // 1.2 dx: 0.4 %; Wendland C2: −4.1 % at 1.2 dx, +0.4 % at 2.4 dx).
        let long = |kind, hf: f64| lattice_modes(kind, hf, 0.05, 1.4).0.sqrt() / (0.05 * hf);
        assert!((long(KernelKind::CubicSpline, 1.2) - 1.0).abs() < 0.01);
        let (w12, w24) = (
            long(KernelKind::WendlandC2, 1.2) - 1.0,
            long(KernelKind::WendlandC2, 2.4) - 1.0,
        );
        assert!(
            w12.abs() < 0.05 && w24.abs() < 0.25 * w12.abs(),
            "{w12} {w24}"
        );
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let (_, wt) = lattice_modes(kind, 1.2, PI, 1.4);
            assert!(wt < 0.0, "{kind:?}: ω_T² = {wt}");
        }
        let (_, wt) = lattice_modes(KernelKind::CubicSpline, 1.2, PI, 1.4);
        assert!((wt + 0.197).abs() < 0.002, "{wt}");
    }

    /// A transverse displacement ±ε of alternate x-planes (k dx = π) in a periodic box at rest
    /// grows as cosh(γt) with γ = √(−ω_T²): the box measures the predicted rate to 10⁻³ (it
    /// agrees to ≈10⁻⁵: the linearisation is that of the discrete scheme itself).
    #[test]
    fn the_box_grows_the_transverse_mode_at_the_predicted_rate() {
        let n = 12;
        let mut setup = energy_setup(n, SchemeChoice::Paper.scheme(1.2, Integrator::Rk4));
        let dx = 1.0 / n as f64;
        let eps = 1e-9 * dx;
        for p in &mut setup.particles {
            p.velocity = [0.0; 3];
            p.position[1] += eps * (PI * p.position[0] / dx).sin();
        }
        let x0: Vec<[f64; 3]> = setup.particles.iter().map(|p| p.position).collect();
        let c = 1.4f64.sqrt();
        let h = 1.2 * dx;
        let (_, wt) = lattice_modes(KernelKind::CubicSpline, 1.2, PI, 1.4);
        let gamma = (-wt).sqrt() * c / h;
        setup.dt = 0.1 * h / c;
        let mut s = Solver::new(&setup).unwrap();
        // Modal amplitude: the y-displacement from the lattice projected on the mode (ε at 0).
        let mode = |x: &[f64; 3]| (PI * x[0] / dx).sin();
        let amplitude = |s: &Solver| -> f64 {
            let cur = &s.run.cur;
            let sum: f64 = (0..cur.len())
                .map(|i| (cur.x[i][1] - x0[i][1] + eps * mode(&x0[i])) * mode(&x0[i]))
                .sum();
            sum / cur.len() as f64
        };
        // acosh(A/ε) = γ t for A = ε cosh(γt): the rate from two times 4 and 8 e-folds in.
        let mut t = 0.0;
        let mut at = Vec::new();
        for target in [4.0 / gamma, 8.0 / gamma] {
            while t < target {
                s.advance(&[], &[]).unwrap();
                t += setup.dt;
            }
            at.push(((amplitude(&s) / eps).acosh(), t));
        }
        let measured = (at[1].0 - at[0].0) / (at[1].1 - at[0].1);
        assert!(
            (measured / gamma - 1.0).abs() < 1e-3,
            "growth rate {measured:.4} against the predicted {gamma:.4}"
        );
    }
}
