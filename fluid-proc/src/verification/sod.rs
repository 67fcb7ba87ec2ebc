//! Sod's shock tube (docs/verification.md): ρ, v, p = 1, 0, 1 left and 0.125, 0, 0.1 right of x = 0,
//! γ = 1.4, t = 0.15 on x ∈ [−0.5, 0.5], equal-mass particles (640 + 80 at full size). The ends
//! are closed by three layers of fixed wall particles carrying the end states (the waves do not
//! reach them by t = 0.15). Metric: L1 density error, volume-weighted over |x| < 0.4,
//! Σ V_i |ρ_i − ρ_exact(x_i)| / Σ V_i, V_i = m_i/ρ_i, against the exact Riemann solution.

use super::run_isolated;
use super::tubes;
use crate::exact::riemann::{Primitive, Riemann};
use crate::gas_scheme::GasParams;
use crate::geometry::{box_walls, cubic_lattice};
use crate::setup::*;
use crate::solver::Solver;
use protocol::verify::CaseResult;

pub const SOD_TOLERANCE: f64 = 3.5e-3;
const GAMMA: f64 = 1.4;
const T_END: f64 = 0.15;

/// Parameters of a Sod run (the knobs of `coupler bench`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SodParams {
    /// Particles left of the membrane (right: n_left/8 in 1-D, equal masses).
    pub n_left: usize,
    /// Coupling steps to t = 0.15 (sub-cycled further if the CFL step is smaller).
    pub steps: u64,
    pub scheme: Scheme,
    /// Cross-section of the 3-D duct in right-side spacings (ignored in 1-D).
    pub duct_cells: usize,
    /// One lattice spacing on both sides, the right's masses 1/8 of the left's (a density
    /// ratio carried by the masses, as gases of different densities on one lattice); false:
    /// equal masses, the right's spacing 8× (1-D) or 2× per axis (3-D).
    pub equal_spacing: bool,
    /// Right state (ρ, p); Sod's is (0.125, 0.1), the left (1, 1).
    pub right: [f64; 2],
}

impl SodParams {
    /// The default gas scheme in 3-D ([`GasParams::default_3d`]) for the duct, leapfrog at
    /// Courant 0.25.
    pub fn improved(n_left: usize) -> SodParams {
        let mut scheme = GasParams::default_3d().scheme();
        scheme.courant = 0.25;
        SodParams {
            n_left,
            steps: (n_left as u64 * 5 / 2).max(200),
            scheme,
            duct_cells: 4,
            equal_spacing: false,
            right: [0.125, 0.1],
        }
    }

    /// The default gas scheme ([`GasParams::default`]) in the 1-D tube, with 1.5 n_left
    /// coupling steps (sub-cycled where the flow needs smaller ones): the knobs of
    /// `coupler bench sod-1d`. The `sod-1d` case itself runs the `sod` preset of
    /// [`crate::shock_tube`], whose step follows the flow.
    pub fn improved_1d(n_left: usize) -> SodParams {
        let mut p = SodParams::improved(n_left);
        p.scheme = GasParams::default().scheme();
        p.steps = (n_left as u64 * 3 / 2).max(120);
        p
    }

    /// A 1-D tube on one lattice spacing (320 + 320 particles, the right's masses ρ_right/ρ_left
    /// of the left's), fixed h = 1.5 dx, continuity density, Monaghan viscosity α = 1 with the
    /// Morris–Monaghan switch, no conductivity: gases of very different densities on one
    /// lattice, for `formulation`.
    pub fn one_lattice(right: [f64; 2], formulation: Formulation) -> SodParams {
        let mut p = SodParams::improved(320);
        p.scheme.smoothing = SmoothingLength::Fixed { h: 1.5 };
        p.scheme.density = DensityMode::Continuity;
        p.scheme.viscosity.conductivity = 0.0;
        p.scheme.formulation = formulation;
        p.equal_spacing = true;
        p.right = right;
        p.steps = 2000;
        p
    }
}

fn exact(right: [f64; 2]) -> Riemann {
    Riemann::new(
        Primitive {
            rho: 1.0,
            u: 0.0,
            p: 1.0,
        },
        Primitive {
            rho: right[0],
            u: 0.0,
            p: right[1],
        },
        GAMMA,
    )
}

/// L1 density error of the solver's state at t (volume-weighted, |x| < 0.4) against the
/// exact solution with right state `right`.
pub fn density_error(s: &Solver, t: f64, right: [f64; 2]) -> f64 {
    let ex = exact(right);
    let c = &s.run.cur;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..c.len() {
        let x = c.x[i][0];
        if x.abs() < 0.4 {
            let v = s.phys.mass[i] / c.rho[i];
            num += v * (c.rho[i] - ex.sample(x / t).rho).abs();
            den += v;
        }
    }
    num / den
}

fn side(x: f64, right: [f64; 2]) -> (f64, f64) {
    if x < 0.0 {
        (1.0, 1.0)
    } else {
        (right[0], right[1])
    }
}

/// The 1-D or 3-D Sod setup.
pub fn sod_setup(p: &SodParams, dim: u8) -> FluidSetup {
    let dxl = 0.5 / p.n_left as f64;
    // Equal masses: spacing ratio 8 in 1-D, 2 per axis in 3-D.
    let ratio = if p.equal_spacing {
        1.0
    } else if dim == 1 {
        8.0
    } else {
        2.0
    };
    let dxr = ratio * dxl;
    let width = if dim == 1 {
        0.0
    } else {
        p.duct_cells as f64 * dxr
    };
    let mut particles = Vec::new();
    let mut walls = Vec::new();
    for (x0, x1, dx) in [(-0.5, 0.0, dxl), (0.0, 0.5, dxr)] {
        let nx = ((x1 - x0) / dx).round() as usize;
        let (rho, pr) = side(0.5 * (x0 + x1), p.right);
        let mass = rho * dx.powi(dim as i32);
        let e = pr / ((GAMMA - 1.0) * rho);
        let nyz = if dim == 1 {
            1
        } else {
            (width / dx).round() as usize
        };
        let (min, n) = if dim == 1 {
            ([x0, -0.5 * dx, -0.5 * dx], [nx, 1, 1])
        } else {
            ([x0, 0.0, 0.0], [nx, nyz, nyz])
        };
        for mut pos in cubic_lattice(min, n, dx) {
            if dim == 1 {
                pos[1] = 0.0;
                pos[2] = 0.0;
            }
            particles.push(ParticleInit {
                position: pos,
                velocity: [0.0; 3],
                mass,
                density: rho,
                internal_energy: e,
            });
        }
        let (bmin, bmax) = if dim == 1 {
            ([x0, 0.0, 0.0], [x1, 0.0, 0.0])
        } else {
            ([x0, 0.0, 0.0], [x1, width, width])
        };
        for w in box_walls(bmin, bmax, dx, 3, &[]) {
            // Drop the walls of the inner face x = 0 (the two halves meet there).
            if (x0 < 0.0 && w.position[0] > 0.0) || (x0 >= 0.0 && w.position[0] < 0.0) {
                continue;
            }
            walls.push(WallParticle {
                position: w.position,
                normal: w.normal,
                layer: w.layer,
                mass,
                density: rho,
            });
        }
    }
    let mut scheme = p.scheme;
    if let SmoothingLength::Fixed { h } = scheme.smoothing {
        // A fixed-h scheme gets h as a factor of the left spacing.
        scheme.smoothing = SmoothingLength::Fixed { h: h * dxl };
    }
    FluidSetup {
        scene: format!("sod-{dim}d"),
        dim,
        gas: Gas {
            kappa: GAMMA,
            gas_constant: 1.0,
        },
        scheme,
        particles,
        walls,
        periodic: [None; 3],
        mesh: None,
        tracked: vec![],
        dt: T_END / p.steps as f64,
        max_substeps: 64,
        domain: None,
        openings: Vec::new(),
    }
}

/// Runs one Sod case: (L1 density error, wall seconds, particles).
pub fn sod_run(p: &SodParams, dim: u8) -> Result<(f64, f64, usize), String> {
    let setup = sod_setup(p, dim);
    let n = setup.particles.len();
    let run = run_isolated(&setup, p.steps, |_| true).map_err(|e| e.to_string())?;
    Ok((
        density_error(&run.solver, T_END, p.right),
        run.wall_seconds,
        n,
    ))
}

/// 1-D Sod with the given parameters: (L1 density error, wall seconds).
pub fn sod_1d_with(p: &SodParams) -> Result<(f64, f64), String> {
    sod_run(p, 1).map(|(e, w, _)| (e, w))
}

/// 3-D Sod in a walled duct: (L1 density error, wall seconds).
pub fn sod_3d_with(p: &SodParams) -> Result<(f64, f64), String> {
    sod_run(p, 3).map(|(e, w, _)| (e, w))
}

fn failed(name: &str, metric: &str, tol: f64, msg: String) -> CaseResult {
    let mut r = CaseResult::new(
        name,
        &format!("{metric} (run failed: {msg})"),
        f64::NAN,
        tol,
    );
    r.passed = false;
    r
}

const METRIC: &str = "L1 density error (volume-weighted, |x|<0.4)";

/// The `sod-1d` case: the `sod` preset of [`crate::shock_tube`] (640 + 80 particles, the
/// default gas scheme); the same in quick: it takes about a second.
pub fn sod_1d(_quick: bool) -> CaseResult {
    match tubes::density_error("sod", None) {
        Ok((e, w, n)) => CaseResult::new("sod-1d", METRIC, e, SOD_TOLERANCE)
            .with("wall_seconds", w)
            .with("particles", n as f64),
        Err(m) => failed("sod-1d", METRIC, SOD_TOLERANCE, m),
    }
}

/// Errors of the `sod` preset at 90, 180, 360 and 720 particles (n_left = 80 … 640) and the
/// least-squares order of error ∝ dx^order.
pub fn sod_1d_convergence() -> (Vec<(usize, f64)>, f64) {
    let mut out = Vec::new();
    for n in [80, 160, 320, 640] {
        let e = tubes::density_error("sod", Some(n * 9 / 8))
            .map(|r| r.0)
            .unwrap_or(f64::NAN);
        out.push((n, e));
    }
    let (_, order) = tubes::fit(&out);
    (out, order)
}

/// Tolerance of the `multiphase-tube` case. The method's error here is not a discretisation
/// error that falls with the spacing: 7.26e-2, 7.27e-2, 7.30e-2, 7.31e-2 at 80, 160, 320, 640
/// left particles (steps in proportion), so the expected error is that plateau, 7.3e-2, at
/// any resolution; the margin is 25 % of it (ten times its spread over an 8-fold refinement),
/// which a scheme change that moves the plateau by more fails.
pub const MULTIPHASE_TUBE_TOLERANCE: f64 = 1.25 * 7.3e-2;

/// The `multiphase-tube` case: a shock tube at 1000:1 in density and pressure (the same
/// temperature both sides, as the tank's gas against the tube's at `tube.gas_pressure`) on one
/// lattice, 320 + 320 particles of masses 1000:1, multiphase formulation; L1 density error
/// against the exact Riemann solution (the standard formulation stops within a few steps).
pub fn multiphase_tube(_quick: bool) -> CaseResult {
    let name = "multiphase-tube";
    let p = SodParams::one_lattice([1e-3, 1e-3], Formulation::multiphase());
    match sod_run(&p, 1) {
        Ok((e, w, n)) => CaseResult::new(name, METRIC, e, MULTIPHASE_TUBE_TOLERANCE)
            .with("wall_seconds", w)
            .with("particles", n as f64)
            .with("mass_ratio", 1e3),
        Err(m) => failed(name, METRIC, MULTIPHASE_TUBE_TOLERANCE, m),
    }
}

/// The `sod-3d` duct's error law E(n) = C·n^(−p) over the left particles n along the duct:
/// the improved scheme in the walled duct (4 × 4 right spacings across) converges more slowly
/// than first order at these resolutions: L1 2.109e-2, 1.828e-2, 1.377e-2, 1.178e-2 at n =
/// 40, 60, 100, 160, fitted by C = 0.106, p = 0.436 (residuals within ±3.5 %).
pub const SOD_3D_LAW: (f64, f64) = (0.106, 0.436);

/// Tolerance of `sod-3d` at n left particles: 1.5 × the law (a margin of 50 %, fifteen times
/// the fit's residuals), on its own (not tied to the 1-D case's error).
pub fn sod_3d_tolerance(n: usize) -> f64 {
    let (c, p) = SOD_3D_LAW;
    1.5 * c * (n as f64).powf(-p)
}

/// The `sod-3d` case: the duct (4 × 4 right-side spacings across, walls around), 160 left
/// particles along it (quick: 40), against [`sod_3d_tolerance`].
pub fn sod_3d(quick: bool) -> CaseResult {
    let n = if quick { 40 } else { 160 };
    let tol = sod_3d_tolerance(n);
    match sod_run(&SodParams::improved(n), 3) {
        Ok((e3, w, n3)) => CaseResult::new("sod-3d", METRIC, e3, tol)
            .with("wall_seconds", w)
            .with("particles", n3 as f64)
            .with("n_left", n as f64),
        Err(m) => failed("sod-3d", METRIC, tol, m),
    }
}
