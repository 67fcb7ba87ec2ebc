//! 1-D shock tubes through the gas solver (`coupler riemann`): any pair of states that does not
//! generate a vacuum, equal-mass particles, fixed walls far enough from the measured window
//! that they do not disturb it by the end time, and the L1 errors against the exact solution.
//!
//! Layout: the diaphragm is at x = 0, the gas fills the domain [a, b] (a < 0 < b), closed at both
//! ends by fixed wall particles on the continued lattice of each side. With N particles in all
//! and total mass M = ρ_L |a| + ρ_R b, each side gets round(ρ |side| N / M) particles of (nearly)
//! equal mass M/N. The errors are the `sod-1d` metric: Σ V_i |q_i − q_exact(x_i)| / Σ V_i over
//! the particles inside the window, V_i = m_i/ρ_i, for q = ρ, u, p, e.
//!
//! A wall disturbs the gas in two ways: the diaphragm's waves reflect from it once they arrive,
//! and a wall next to moving gas sends a wave of its own from the start (a reflected shock when
//! the gas moves toward it, a rarefaction when it moves away). [`Problem::wall_notes`] checks
//! both against the exact wave speeds, with a margin of [`WALL_MARGIN_H`] smoothing lengths for
//! the smeared SPH fronts; [`auto_domain`] places the walls so that neither reaches the window.

use crate::exact::riemann::{Primitive, Riemann};
use crate::setup::*;
use crate::solver::Solver;
use std::time::Instant;

/// Smoothing lengths added to an exact wave front's reach for the width of the SPH front.
pub const WALL_MARGIN_H: f64 = 6.0;

/// Fewest particles on one side of the diaphragm.
pub const MIN_SIDE_PARTICLES: usize = 8;

/// Most particles in all (a 1-D tube beyond this is a benchmark, not a check).
pub const MAX_PARTICLES: usize = 1_000_000;

/// Sub-steps a step may take where the flow changes within it.
const MAX_SUBSTEPS: u32 = 64;

/// A named shock tube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    pub about: &'static str,
    /// (ρ, u, p) left and right of the diaphragm.
    pub left: [f64; 3],
    pub right: [f64; 3],
    pub gamma: f64,
    pub t: f64,
    /// Where the errors are measured.
    pub window: (f64, f64),
    /// The gas between the walls; None: [`auto_domain`].
    pub domain: Option<(f64, f64)>,
    /// Particles in all.
    pub particles: usize,
}

/// Toro's problems are his table 4.1 (Riemann Solvers, §4.3.3) on his [0, 1] with the diaphragm
/// at 0.5, shifted to [−0.5, 0.5], at the times of his figures 4.7–4.11; the window is all of it.
const fn toro(name: &'static str, about: &'static str, l: [f64; 3], r: [f64; 3], t: f64) -> Preset {
    Preset {
        name,
        about,
        left: l,
        right: r,
        gamma: 1.4,
        t,
        window: (-0.5, 0.5),
        domain: None,
        particles: 720,
    }
}

/// The presets of `coupler riemann`.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "sod",
        about: "Sod (1978) as the sod-1d verification case: t = 0.15 on [-0.5, 0.5], 640 + 80 particles, errors over |x| < 0.4",
        left: [1.0, 0.0, 1.0],
        right: [0.125, 0.0, 0.1],
        gamma: 1.4,
        t: 0.15,
        window: (-0.4, 0.4),
        domain: Some((-0.5, 0.5)),
        particles: 720,
    },
    Preset {
        name: "lax",
        about: "Lax (1954): a moving dense left state, t = 0.14 (Liska & Wendroff 2003) on [-0.5, 0.5]",
        left: [0.445, 0.698, 3.528],
        right: [0.5, 0.0, 0.571],
        gamma: 1.4,
        t: 0.14,
        window: (-0.5, 0.5),
        domain: None,
        particles: 720,
    },
    toro(
        "toro-1",
        "Toro test 1: Sod's states at t = 0.25 (left rarefaction with a sonic point near it, contact, right shock)",
        [1.0, 0.0, 1.0],
        [0.125, 0.0, 0.1],
        0.25,
    ),
    toro(
        "toro-2",
        "Toro test 2, the 123 problem: two strong rarefactions and a near-vacuum between them, t = 0.15",
        [1.0, -2.0, 0.4],
        [1.0, 2.0, 0.4],
        0.15,
    ),
    toro(
        "toro-3",
        "Toro test 3, the left half of the Woodward-Colella blast wave: pressure ratio 1e5, t = 0.012",
        [1.0, 0.0, 1000.0],
        [1.0, 0.0, 0.01],
        0.012,
    ),
    toro(
        "toro-4",
        "Toro test 4, the right half of the blast wave: pressure ratio 1e4 the other way, t = 0.035",
        [1.0, 0.0, 0.01],
        [1.0, 0.0, 100.0],
        0.035,
    ),
    toro(
        "toro-5",
        "Toro test 5: the collision of the two shocks of tests 3 and 4, t = 0.035",
        [5.99924, 19.5975, 460.894],
        [5.99242, -6.19633, 46.0950],
        0.035,
    ),
    Preset {
        name: "blastwave",
        about: "PySPH's gas_dynamics/blastwave.py: toro-3's states at t = 0.0075 on [-0.5, 0.5], 200 + 200 particles, errors over |x| < 0.4",
        left: [1.0, 0.0, 1000.0],
        right: [1.0, 0.0, 0.01],
        gamma: 1.4,
        t: 0.0075,
        window: (-0.4, 0.4),
        domain: Some((-0.5, 0.5)),
        particles: 400,
    },
];

/// The preset named `name`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

fn prim(s: [f64; 3]) -> Primitive {
    Primitive {
        rho: s[0],
        u: s[1],
        p: s[2],
    }
}

/// A shock tube to run: states, time, where the gas and the walls are, where it is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub name: String,
    pub left: Primitive,
    pub right: Primitive,
    pub gamma: f64,
    pub t: f64,
    /// The gas between the walls, diaphragm at 0.
    pub domain: (f64, f64),
    pub window: (f64, f64),
    pub particles: usize,
}

/// A user's request: a preset and overrides (every field optional).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Request {
    pub preset: Option<String>,
    pub left: Option<[f64; 3]>,
    pub right: Option<[f64; 3]>,
    pub gamma: Option<f64>,
    pub t: Option<f64>,
    pub domain: Option<(f64, f64)>,
    pub window: Option<(f64, f64)>,
    pub particles: Option<usize>,
}

/// Particle spacings (left, right) of a domain holding `n` equal-mass particles, and the counts.
pub fn spacings(
    left: &Primitive,
    right: &Primitive,
    domain: (f64, f64),
    n: usize,
) -> ((f64, usize), (f64, usize)) {
    let (ml, mr) = (left.rho * -domain.0, right.rho * domain.1);
    let nl = ((ml / (ml + mr) * n as f64).round() as usize).clamp(1, n.saturating_sub(1).max(1));
    let nr = n - nl;
    (
        (-domain.0 / nl as f64, nl),
        (domain.1 / nr.max(1) as f64, nr),
    )
}

/// Where each wall must be at least (x ≤ a, x ≥ b) so that neither the diaphragm's waves nor its
/// own wave disturb the window by t, with [`WALL_MARGIN_H`] smoothing lengths `h` of each side.
fn wall_limits(ex: &Riemann, t: f64, window: (f64, f64), h: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = ex.extent();
    let wl = Riemann::wall_front(ex.left, ex.gamma, true);
    let wr = Riemann::wall_front(ex.right, ex.gamma, false);
    let (ml, mr) = (WALL_MARGIN_H * h.0, WALL_MARGIN_H * h.1);
    (
        (lo * t - ml).min(window.0 - wl * t - ml),
        (hi * t + mr).max(window.1 - wr * t + mr),
    )
}

/// The default domain for a window: the window widened by a tenth of its width on each side,
/// and further where a wall would disturb it (at the resolution of `n` particles and η).
pub fn auto_domain(ex: &Riemann, t: f64, window: (f64, f64), n: usize, eta: f64) -> (f64, f64) {
    let pad = 0.1 * (window.1 - window.0);
    let mut d = (window.0.min(0.0) - pad, window.1.max(0.0) + pad);
    // The spacing depends (weakly) on the domain: a few rounds settle it.
    for _ in 0..4 {
        let ((dxl, _), (dxr, _)) = spacings(&ex.left, &ex.right, d, n);
        let (a, b) = wall_limits(ex, t, window, (eta * dxl, eta * dxr));
        d = (
            (window.0.min(0.0) - pad).min(a),
            (window.1.max(0.0) + pad).max(b),
        );
    }
    // Round outwards to three significant digits (a domain a user can type again).
    let r = |x: f64, up: bool| {
        let s = 10f64.powf(x.abs().log10().floor() - 2.0);
        if up {
            (x / s).ceil() * s
        } else {
            (x / s).floor() * s
        }
    };
    (r(d.0, false), r(d.1, true))
}

impl Problem {
    /// Resolves a request: the preset's values where the request gives none (without a preset:
    /// `sod` if no state is given; both states are needed otherwise). The states are checked
    /// (positivity, vacuum), the time, window, domain and particle count range-checked; the
    /// domain is [`auto_domain`] unless given. `eta` is the scheme's smoothing length factor.
    pub fn resolve(req: &Request, eta: f64) -> Result<Problem, String> {
        let base = match &req.preset {
            Some(name) => Some(preset(name).ok_or_else(|| {
                let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
                format!("no preset '{name}'; choose one of {}", names.join(", "))
            })?),
            None if req.left.is_none() && req.right.is_none() => preset("sod"),
            None => None,
        };
        let (left, right) = match (req.left, req.right, base) {
            (l, r, Some(b)) => (l.unwrap_or(b.left), r.unwrap_or(b.right)),
            (Some(l), Some(r), None) => (l, r),
            _ => {
                return Err(
                    "--left and --right are both needed without a preset (each ρ,u,p)".into(),
                )
            }
        };
        let gamma = req.gamma.or(base.map(|b| b.gamma)).unwrap_or(1.4);
        let ex = Riemann::checked(prim(left), prim(right), gamma)?;
        let states_changed =
            base.is_none_or(|b| b.left != left || b.right != right || b.gamma != gamma);
        let t = match req.t {
            Some(t) => t,
            None if !states_changed => base.map(|b| b.t).unwrap_or(0.15),
            // The fastest front reaches 0.35 from the diaphragm.
            None => {
                let (lo, hi) = ex.extent();
                0.35 / lo.abs().max(hi.abs())
            }
        };
        if !(t > 0.0 && t.is_finite()) {
            return Err(format!("--t {t}: the end time must be > 0"));
        }
        let particles = req.particles.or(base.map(|b| b.particles)).unwrap_or(720);
        if !(2 * MIN_SIDE_PARTICLES..=MAX_PARTICLES).contains(&particles) {
            return Err(format!(
                "--particles {particles} is out of range {}..={MAX_PARTICLES}",
                2 * MIN_SIDE_PARTICLES
            ));
        }
        if let Some((a, b)) = req.domain {
            if !(a < 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
                return Err(format!(
                    "--domain {a},{b}: the tube must hold the diaphragm at x = 0 (a < 0 < b)"
                ));
            }
        }
        let window = match (req.window, req.domain) {
            (Some(w), _) => w,
            (None, Some((a, b))) if base.is_none_or(|p| p.domain != Some((a, b))) => {
                (a + 0.1 * (b - a), b - 0.1 * (b - a))
            }
            _ => base.map(|b| b.window).unwrap_or((-0.4, 0.4)),
        };
        if !(window.0 < window.1 && window.0.is_finite() && window.1.is_finite()) {
            return Err(format!("--window {},{}: needs a < b", window.0, window.1));
        }
        let domain = match req.domain.or(if states_changed || req.t.is_some() {
            None
        } else {
            base.and_then(|b| b.domain)
        }) {
            Some(d) => d,
            None => auto_domain(&ex, t, window, particles, eta),
        };
        if window.0 < domain.0 || window.1 > domain.1 {
            return Err(format!(
                "the window [{}, {}] must lie inside the domain [{}, {}]",
                window.0, window.1, domain.0, domain.1
            ));
        }
        let ((_, nl), (_, nr)) = spacings(&ex.left, &ex.right, domain, particles);
        if nl.min(nr) < MIN_SIDE_PARTICLES {
            return Err(format!(
                "{particles} equal-mass particles put {nl} left and {nr} right of the diaphragm; each side needs at least {MIN_SIDE_PARTICLES} (more --particles)"
            ));
        }
        let name = match base {
            Some(b) if !states_changed => b.name.to_string(),
            _ => "custom".to_string(),
        };
        Ok(Problem {
            name,
            left: prim(left),
            right: prim(right),
            gamma,
            t,
            domain,
            window,
            particles,
        })
    }

    /// The exact solution (the states were checked by [`Problem::resolve`]).
    pub fn exact(&self) -> Riemann {
        Riemann::new(self.left, self.right, self.gamma)
    }

    /// Sentences saying where a wall disturbs the window by t (empty: neither does), with the
    /// domain that would keep it out, at smoothing length factor `eta`.
    pub fn wall_notes(&self, eta: f64) -> Vec<String> {
        let ex = self.exact();
        let ((dxl, _), (dxr, _)) = spacings(&self.left, &self.right, self.domain, self.particles);
        let (a, b) = wall_limits(&ex, self.t, self.window, (eta * dxl, eta * dxr));
        let mut notes = Vec::new();
        let (lo, hi) = ex.extent();
        let (wl, wr) = (
            Riemann::wall_front(ex.left, ex.gamma, true),
            Riemann::wall_front(ex.right, ex.gamma, false),
        );
        let reach = |front: f64, end: f64| end + front * self.t;
        if self.domain.0 > a {
            notes.push(format!(
                "the domain is too short on the left: the wall at x = {} disturbs the window [{}, {}] by t = {} (the left wave's front reaches {:.4}, the wall's own wave {:.4}, ± {} h); a domain from x = {:.4} keeps it out",
                self.domain.0, self.window.0, self.window.1, self.t, lo * self.t, reach(wl, self.domain.0), WALL_MARGIN_H, a
            ));
        }
        if self.domain.1 < b {
            notes.push(format!(
                "the domain is too short on the right: the wall at x = {} disturbs the window [{}, {}] by t = {} (the right wave's front reaches {:.4}, the wall's own wave {:.4}, ± {} h); a domain to x = {:.4} keeps it out",
                self.domain.1, self.window.0, self.window.1, self.t, hi * self.t, reach(wr, self.domain.1), WALL_MARGIN_H, b
            ));
        }
        notes
    }

    /// The 1-D setup with `scheme`: equal-mass particles on each side's lattice, three or more
    /// wall layers at each end (enough for the support 2h of η).
    pub fn setup(&self, scheme: &Scheme) -> FluidSetup {
        let ((dxl, nl), (dxr, nr)) = spacings(&self.left, &self.right, self.domain, self.particles);
        let eta = match scheme.smoothing {
            SmoothingLength::Variable { eta } => eta,
            SmoothingLength::Fixed { h } => h / dxl.min(dxr),
        };
        let layers = ((2.0 * eta).ceil() as usize + 1).max(3);
        let g1 = self.gamma - 1.0;
        let mut particles = Vec::with_capacity(self.particles);
        let mut walls = Vec::new();
        for (s, dx, n, x0, outward) in [
            (self.left, dxl, nl, self.domain.0, -1.0),
            (self.right, dxr, nr, 0.0, 1.0),
        ] {
            let mass = s.rho * dx;
            for i in 0..n {
                particles.push(ParticleInit {
                    position: [x0 + (i as f64 + 0.5) * dx, 0.0, 0.0],
                    velocity: [s.u, 0.0, 0.0],
                    mass,
                    density: s.rho,
                    internal_energy: s.p / (g1 * s.rho),
                });
            }
            // The wall continues this side's lattice beyond its end.
            let end = if outward < 0.0 {
                self.domain.0
            } else {
                self.domain.1
            };
            for k in 0..layers {
                walls.push(WallParticle {
                    position: [end + outward * (k as f64 + 0.5) * dx, 0.0, 0.0],
                    normal: [-outward, 0.0, 0.0],
                    layer: k as u8 + 1,
                    mass,
                    density: s.rho,
                });
            }
        }
        let mut scheme = *scheme;
        if let SmoothingLength::Fixed { h } = scheme.smoothing {
            // A fixed h is given as a factor of the smaller spacing.
            scheme.smoothing = SmoothingLength::Fixed {
                h: h * dxl.min(dxr),
            };
        }
        FluidSetup {
            scene: format!("riemann-{}", self.name),
            dim: 1,
            gas: Gas {
                kappa: self.gamma,
                gas_constant: 1.0,
            },
            scheme,
            particles,
            walls,
            periodic: [None; 3],
            mesh: None,
            tracked: vec![],
            dt: self.t,
            max_substeps: MAX_SUBSTEPS,
            domain: None,
            openings: Vec::new(),
        }
    }
}

/// L1 errors over the window (the `sod-1d` metric, absolute).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Errors {
    pub rho: f64,
    pub u: f64,
    pub p: f64,
    pub e: f64,
}

/// A finished tube: the particles at t (ordered along x) and their errors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outcome {
    pub x: Vec<f64>,
    pub rho: Vec<f64>,
    pub u: Vec<f64>,
    pub p: Vec<f64>,
    pub e: Vec<f64>,
    pub m: Vec<f64>,
    pub h: Vec<f64>,
    pub errors: Errors,
    /// Particles inside the window.
    pub in_window: usize,
    pub steps: u64,
    /// Most sub-steps of one coupling step.
    pub substeps_max: u32,
    pub wall_seconds: f64,
}

/// The L1 errors of particles (x, ρ, u, p, e, m) inside `window` against `ex` at t.
pub fn errors(
    ex: &Riemann,
    t: f64,
    window: (f64, f64),
    parts: impl Iterator<Item = [f64; 6]>,
) -> (Errors, usize) {
    let g1 = ex.gamma - 1.0;
    let (mut sum, mut vol, mut n) = ([0.0; 4], 0.0, 0);
    for [x, rho, u, p, e, m] in parts {
        if x > window.0 && x < window.1 {
            let s = ex.sample(x / t);
            let v = m / rho;
            sum[0] += v * (rho - s.rho).abs();
            sum[1] += v * (u - s.u).abs();
            sum[2] += v * (p - s.p).abs();
            sum[3] += v * (e - s.p / (g1 * s.rho)).abs();
            vol += v;
            n += 1;
        }
    }
    let q = |k: usize| sum[k] / vol;
    (
        Errors {
            rho: q(0),
            u: q(1),
            p: q(2),
            e: q(3),
        },
        n,
    )
}

/// Most coupling steps of one tube (a flow that needs more has a stable step out of proportion
/// to its end time).
pub const MAX_STEPS: u64 = 10_000_000;

/// Runs the tube with `scheme` to t. The step follows the flow: each is the solver's stable
/// step at its start (the remaining time split into whole steps of at most that), so a step
/// needs one evaluation unless the flow changes within it (then the solver sub-cycles it).
pub fn run(problem: &Problem, scheme: &Scheme) -> Result<Outcome, String> {
    let setup = problem.setup(scheme);
    crate::validate::validate(&setup)?;
    let t0 = Instant::now();
    let mut solver = Solver::new(&setup)?;
    let (mut time, mut steps, mut substeps_max) = (0.0, 0u64, 0);
    while time < problem.t {
        let stable = solver.stable_dt();
        let remaining = problem.t - time;
        let n = (remaining / stable).ceil();
        if !(n.is_finite() && stable > 0.0) || steps >= MAX_STEPS {
            return Err(format!(
                "at t = {time:.6e} the stable step is {stable:.3e}: {steps} steps done, more than {MAX_STEPS} needed"
            ));
        }
        // The solver's own clock assumes one step length; the tube keeps its time here.
        solver.dt = remaining / n.max(1.0);
        solver
            .advance(&[], &[])
            .map_err(|m| format!("step {steps} at t = {time:.6e}: {m}"))?;
        steps += 1;
        substeps_max = substeps_max.max(solver.run.substeps);
        time = if n <= 1.0 {
            problem.t
        } else {
            time + solver.dt
        };
    }
    let wall_seconds = t0.elapsed().as_secs_f64();
    let c = &solver.run.cur;
    let mut order: Vec<usize> = (0..c.len()).collect();
    order.sort_by(|&i, &j| c.x[i][0].total_cmp(&c.x[j][0]));
    let mut out = Outcome {
        steps,
        substeps_max,
        wall_seconds,
        ..Outcome::default()
    };
    for &i in &order {
        out.x.push(c.x[i][0]);
        out.rho.push(c.rho[i]);
        out.u.push(c.v[i][0]);
        out.p.push(solver.phys.pressure(c.rho[i], c.e[i]));
        out.e.push(c.e[i]);
        out.m.push(solver.phys.mass[i]);
        out.h.push(c.h[i]);
    }
    let (errs, n) = errors(
        &problem.exact(),
        problem.t,
        problem.window,
        (0..out.x.len()).map(|k| [out.x[k], out.rho[k], out.u[k], out.p[k], out.e[k], out.m[k]]),
    );
    out.errors = errs;
    out.in_window = n;
    Ok(out)
}
