//! Standing acoustic wave (docs/verification.md). A closed box of length L has the fundamental c/(2L); the
//! same mode lives in a periodic box of length 2L: v(x, t) = A c sin(πx/L) cos(ωt), ω = πc/L.
//! The modal amplitude a(t) = Σ m_i v_i sin(πx_i/L) is tracked; its zero crossings (linearly
//! interpolated) give the period. Metric: |f − c/(2L)| / (c/(2L)), c = √(γ p/ρ).
//!
//! The error is not a resolution error: at 200 particles per wavelength it is set by the ratio
//! h/dx through the linear dispersion relation of SPH on a lattice ([`lattice_dispersion`]),
//! which the case reproduces to within a few per cent of itself for both kernels and any h.
//! With the cubic spline, h = 2 dx sits where the lattice sums are nearly exact (1.3·10⁻⁴),
//! h = 1.5 dx gives −16 %; with the Wendland C2 kernel the lattice error falls as (dx/h)²,
//! −5 % at 3 dx, −1 % near 7 dx.

use super::run_isolated;
use super::scenes::SchemeChoice;
use crate::setup::*;
use protocol::verify::CaseResult;
use std::f64::consts::PI;

pub const ACOUSTIC_TOLERANCE: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcousticParams {
    /// Particles over the periodic length 2L.
    pub n: usize,
    /// Steps per period (coupling steps).
    pub steps_per_period: u64,
    pub periods: f64,
    pub scheme: Scheme,
    /// Velocity amplitude as a fraction of c.
    pub amplitude: f64,
}

impl AcousticParams {
    pub fn new(n: usize) -> AcousticParams {
        AcousticParams {
            n,
            steps_per_period: 6 * n as u64,
            periods: 2.0,
            // h = 2 dx: in 1-D, h = 1.2 dx (≈5 neighbours) has a kernel-gradient consistency
            // error Σ_j V_j x_ji ∂_x W_ij − 1 ≈ 2 % that raises the wave speed by ≈3 %.
            scheme: SchemeChoice::Paper.scheme(2.0, Integrator::Rk4),
            amplitude: 1e-3,
        }
    }
}

/// Relative frequency error (ω/(ck) − 1) of a linear wave of wavenumber k = 2π/(n dx) on the
/// 1-D lattice of the acoustic case: n particles of spacing dx over the periodic length, fixed
/// h = `h_over_dx`·dx, continuity density, the symmetric momentum equation, adiabatic gas
/// (P = ρ = 1, c² = γ). Linearising the scheme for displacements ξ_j = ξ e^{i(k x_j − ωt)}:
///
///   δρ = i ξ S₁,  S₁ = Σ_{x≠0} m sin(kx) W′(x),
///   ω² = (c² − 2P/ρ) S₁²/ρ² + 2 (P/ρ²) S₂,  S₂ = Σ_{x≠0} m (1 − cos kx) W″(x),
///
/// the sums over the lattice offsets x = ±dx, ±2dx, … (in the continuum S₁/ρ → −kŴ(k),
/// S₂/ρ → k²Ŵ(k), and ω → ck). The second, "pressure tension" term weighs lattice errors of
/// Σ W″ by 2P/(ρc²) ≈ 1.4: that is why the error depends so strongly on h/dx.
pub fn lattice_dispersion(kernel: KernelKind, h_over_dx: f64, n: usize, gamma: f64) -> f64 {
    let (rho, pr) = (1.0f64, 1.0f64);
    let c2 = gamma * pr / rho;
    let dx = 2.0 / n as f64;
    let h = h_over_dx * dx;
    let k = 2.0 * PI / 2.0;
    let m = rho * dx;
    // Shape derivatives in q = |x|/h of the 1-D kernels: (σ f′(q), σ f″(q)).
    let d12 = |q: f64| -> (f64, f64) {
        match kernel {
            KernelKind::CubicSpline => {
                let (a, b) = ((2.0 - q).max(0.0), (1.0 - q).max(0.0));
                let s = 2.0 / 3.0;
                (s * (-0.75 * a * a + 3.0 * b * b), s * (1.5 * a - 6.0 * b))
            }
            KernelKind::WendlandC2 => {
                let a = (1.0 - 0.5 * q).max(0.0);
                let s = 5.0 / 8.0;
                (s * (-3.0 * q * a * a), s * (-3.0 * a * a + 3.0 * q * a))
            }
        }
    };
    let (mut s1, mut s2) = (0.0, 0.0);
    let reach = (2.0 * h_over_dx).ceil() as i64;
    for j in 1..=reach {
        for sign in [1.0, -1.0] {
            let x = sign * j as f64 * dx;
            let (fp, fpp) = d12(x.abs() / h);
            let w1 = sign * fp / (h * h);
            let w2 = fpp / (h * h * h);
            s1 += m * (k * x).sin() * w1;
            s2 += m * (1.0 - (k * x).cos()) * w2;
        }
    }
    let w2 = (c2 - 2.0 * pr / rho) * s1 * s1 / (rho * rho) + 2.0 * pr / (rho * rho) * s2;
    w2.sqrt() / (c2.sqrt() * k) - 1.0
}

/// Runs the wave: (relative frequency error, wall seconds).
pub fn acoustic_with(p: &AcousticParams) -> Result<(f64, f64), String> {
    let (l, rho, pr, gamma) = (1.0f64, 1.0f64, 1.0f64, 1.4f64);
    let c = (gamma * pr / rho).sqrt();
    let dx = 2.0 * l / p.n as f64;
    let mut scheme = p.scheme;
    if let SmoothingLength::Fixed { h } = scheme.smoothing {
        scheme.smoothing = SmoothingLength::Fixed { h: h * dx };
    }
    let particles = (0..p.n)
        .map(|i| {
            let x = (i as f64 + 0.5) * dx;
            ParticleInit {
                position: [x, 0.0, 0.0],
                velocity: [p.amplitude * c * (PI * x / l).sin(), 0.0, 0.0],
                mass: rho * dx,
                density: rho,
                internal_energy: pr / ((gamma - 1.0) * rho),
            }
        })
        .collect();
    let period = 2.0 * l / c;
    let steps = (p.periods * p.steps_per_period as f64).ceil() as u64;
    let setup = FluidSetup {
        scene: "acoustic".into(),
        dim: 1,
        gas: Gas {
            kappa: gamma,
            gas_constant: 1.0,
        },
        scheme,
        particles,
        walls: vec![],
        periodic: [Some((0.0, 2.0 * l)), None, None],
        mesh: None,
        tracked: vec![],
        dt: period / p.steps_per_period as f64,
        max_substeps: 64,
        domain: None,
        openings: Vec::new(),
    };
    let dt = setup.dt;
    let mut prev = (0.0, 0.0f64);
    let mut crossings = Vec::new();
    let mut first = true;
    let run = run_isolated(&setup, steps, |s| {
        let a: f64 = (0..s.run.cur.len())
            .map(|i| s.phys.mass[i] * s.run.cur.v[i][0] * (PI * s.run.cur.x[i][0] / l).sin())
            .sum();
        let t = s.run.step as f64 * dt;
        if first {
            first = false;
        } else if prev.1 * a < 0.0 || (a == 0.0 && prev.1 != 0.0) {
            crossings.push(prev.0 + (t - prev.0) * prev.1 / (prev.1 - a));
        }
        prev = (t, a);
        true
    })
    .map_err(|e| e.to_string())?;
    if crossings.len() < 2 {
        return Err(format!(
            "only {} zero crossings of the modal amplitude",
            crossings.len()
        ));
    }
    let half_periods = (crossings.len() - 1) as f64;
    let measured = 2.0 * (crossings[crossings.len() - 1] - crossings[0]) / half_periods;
    let f = 1.0 / measured;
    let exact = c / (2.0 * l);
    Ok(((f - exact).abs() / exact, run.wall_seconds))
}

/// The `acoustic` case: 200 (quick) or 400 particles over the periodic length 2L, two periods.
pub fn acoustic(quick: bool) -> CaseResult {
    let p = AcousticParams::new(if quick { 200 } else { 400 });
    let metric = "relative error of the standing-wave frequency c/(2L)";
    match acoustic_with(&p) {
        Ok((e, w)) => CaseResult::new("acoustic", metric, e, ACOUSTIC_TOLERANCE)
            .with("wall_seconds", w)
            .with("particles", p.n as f64),
        Err(m) => {
            let mut r = CaseResult::new(
                "acoustic",
                &format!("{metric} (run failed: {m})"),
                f64::NAN,
                ACOUSTIC_TOLERANCE,
            );
            r.passed = false;
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The measured frequency follows the lattice dispersion relation for both kernels and
    /// three ratios h/dx, including the badly dispersive ones (−16 %, −20 %): the case measures
    /// what the scheme does, and the scheme is the one derived above.
    #[test]
    fn the_wave_follows_the_lattice_dispersion_relation() {
        for (kind, hf) in [
            (KernelKind::CubicSpline, 1.5),
            (KernelKind::CubicSpline, 3.0),
            (KernelKind::WendlandC2, 1.5),
            (KernelKind::WendlandC2, 3.0),
        ] {
            let mut p = AcousticParams::new(200);
            p.scheme = SchemeChoice::Paper.scheme(hf, Integrator::Rk4);
            p.scheme.kernel = kind;
            let (measured, _) = acoustic_with(&p).unwrap();
            let predicted = lattice_dispersion(kind, hf, p.n, 1.4).abs();
            assert!(
                (measured - predicted).abs() <= 0.05 * predicted + 1e-3,
                "{kind:?} h = {hf} dx: measured {measured:.4e}, predicted {predicted:.4e}"
            );
        }
    }

    #[test]
    fn the_chosen_resolution_is_a_near_exact_point_of_the_dispersion_relation() {
        let e = lattice_dispersion(KernelKind::CubicSpline, 2.0, 200, 1.4);
        assert!(e.abs() < 1e-3, "{e}");
        // Wendland C2: the lattice error falls as (dx/h)² towards the continuum (ω = ck).
        let (a, b) = (
            lattice_dispersion(KernelKind::WendlandC2, 8.0, 2000, 1.4),
            lattice_dispersion(KernelKind::WendlandC2, 16.0, 2000, 1.4),
        );
        assert!((a / b - 4.0).abs() < 0.4 && b.abs() < 2e-3, "{a} {b}");
    }
}
