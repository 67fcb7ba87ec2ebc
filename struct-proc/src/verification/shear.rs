//! `shear-wrinkle`: shear through the wrinkle/slack model.
//!
//! In shear γ the principal strains are ±γ/2 at 45°. The elastic answer would compress along
//! one diagonal (σ2 = −E γ / (2(1 + ν)) < 0), so the film wrinkles and carries the uniaxial
//! tension σw = E ε1 = E γ / 2 along the other diagonal; its shear component is
//! `τ = σw sin 45° cos 45° = E γ / 4`, and σ2 = 0. A compressed film is slack: zero stress.
//!
//! - One element, pure shear strain E = [[0, γ/2], [γ/2, 0]] (deformation F = (I + 2E)^{1/2},
//!   exact at any γ): τ = E γ/4, σ2 = 0 and state wrinkled to round-off; an equibiaxially
//!   compressed element is slack with zero stress; a stretched one taut.
//! - A mesh in simple shear u = (γ y, 0): edges prescribed, interior nodes started from the
//!   sheared state disturbed by up to ±0.3 γ h along the tension diagonal (deterministic
//!   pattern) and relaxed; mean τ over the
//!   elements against E γ/4 (γ = 10⁻³: the finite-strain deviation is γ/2). Starting from an
//!   undeformed interior would not do: an unstrained wrinkle-model film is slack and has no
//!   stiffness, so that state is itself an equilibrium (tension-field solutions are not
//!   unique in the slack directions).

use super::result;
use crate::dynamics::ExplicitSolver;
use crate::element::Element;
use crate::material::Film;
use crate::mesh;
use crate::relax::relax;
use crate::vec3::sub;
use crate::wrinkle::WrinkleState;
use protocol::setup::{Material, PressureLoad};
use protocol::verify::CaseResult;

fn material() -> Material {
    Material {
        young: 1e6,
        poisson: 0.3,
        thickness: 1e-3,
        density: 1000.0,
    }
}

/// Stress of one right triangle (legs 1 along x and y) deformed homogeneously by `f` (2×2).
fn one_element(f: [[f64; 2]; 2]) -> (crate::wrinkle::StressPoint, Element) {
    let x0 = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let el = Element::new([0, 1, 2], x0).expect("valid triangle");
    let film = Film::new(&material(), 0.0);
    let map = |p: [f64; 3]| {
        [
            f[0][0] * p[0] + f[0][1] * p[1],
            f[1][0] * p[0] + f[1][1] * p[1],
            0.0,
        ]
    };
    let u = x0.map(|p| sub(map(p), p));
    let mut forces = [[0.0; 3]; 3];
    (el.internal_forces(&film, true, u, &mut forces), el)
}

/// Relative errors of the one-element checks (max over τ, σ2, slack stress, taut stress).
pub fn simple_shear_one_element() -> CaseResult {
    let e = material().young;
    let gamma: f64 = 0.02;
    // F = (I + 2E)^{1/2}: eigenvalues sqrt(1 ± γ) on the diagonals (1, ±1)/√2.
    let (a, b) = ((1.0 + gamma).sqrt(), (1.0 - gamma).sqrt());
    let f = [
        [0.5 * (a + b), 0.5 * (a - b)],
        [0.5 * (a - b), 0.5 * (a + b)],
    ];
    let (sp, _) = one_element(f);
    let tau = e * gamma / 4.0;
    let (s1, s2, _) = crate::wrinkle::principal(sp.stress);
    let mut err = ((sp.stress[2] - tau) / tau).abs();
    err = err
        .max((s2 / tau).abs())
        .max(((s1 - 2.0 * tau) / (2.0 * tau)).abs());
    let wrinkled = sp.state == WrinkleState::Wrinkled;
    // Equibiaxial compression: slack, zero stress.
    let (slack, _) = one_element([[0.99, 0.0], [0.0, 0.99]]);
    err = err.max(
        slack
            .stress
            .iter()
            .map(|s| s.abs() / tau)
            .fold(0.0, f64::max),
    );
    // Equibiaxial stretch: taut, S = E ε/(1 − ν).
    let (taut, _) = one_element([[1.01, 0.0], [0.0, 1.01]]);
    let eps = 0.5 * (1.01f64 * 1.01 - 1.0);
    let s_exact = e * eps / (1.0 - material().poisson);
    err = err.max(((taut.stress[0] - s_exact) / s_exact).abs());
    let states_ok =
        wrinkled && slack.state == WrinkleState::Slack && taut.state == WrinkleState::Taut;
    result(
        "shear-wrinkle-element",
        "one element: max relative error of τ = Eγ/4, σ2 = 0, slack and taut stresses",
        err,
        1e-8,
        states_ok,
    )
}

/// Mean shear stress error on a sheared mesh of `n × n` cells.
/// Shear strain of the sheared-mesh checks.
const GAMMA: f64 = 1e-3;

/// A square of `n × n` cells in simple shear u = (γ y, 0) with the wrinkle model; interior
/// nodes disturbed along the tension diagonal by up to ±`amp`·γ h (deterministic pattern).
pub(crate) fn sheared_square(
    n: u32,
    amp: f64,
) -> ExplicitSolver<crate::membrane_film::MembraneFilm> {
    let m = mesh::rectangle(1.0, 1.0, n, n);
    let mut s = super::membrane_solver(&m, material(), 0.0, true, PressureLoad::None, 0.0);
    let h = 1.0 / n as f64;
    let mut seed = 0x853C49E6748FEA9Bu64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let is_fixed = |i: usize| m.fixed.contains(&(i as u32));
    for (i, x) in s.state.x.iter_mut().enumerate() {
        x[0] += GAMMA * m.positions[i][1];
        if !is_fixed(i) {
            // Along the tension diagonal n = (1, 1)/√2 only: across it a wrinkled film has
            // no elastic stiffness (only the tiny geometric one), so a disturbance there
            // would relax at a crawl (and the solution is not unique there anyway).
            let d = amp * GAMMA * h * rnd();
            x[0] += d;
            x[1] += d;
        }
    }
    s.evaluate();
    s
}

/// Mean shear stress error on a sheared mesh of `n × n` cells: (error, max |σ2|/τ, converged
/// with every element wrinkled, relaxation).
pub fn mesh_error(n: u32) -> (f64, f64, bool, crate::relax::Relaxed) {
    let gamma = GAMMA;
    let mat = material();
    let mut s = sheared_square(n, 0.3);
    let tau = mat.young * gamma / 4.0;
    let node_force = tau * mat.thickness / n as f64;
    let relaxed = relax(&mut s, node_force, 1e-6, 50_000);
    let (mut mean, mut s2max, mut all_wrinkled) = (0.0, 0.0f64, true);
    let ne = s.film.elements.len();
    for e in 0..ne {
        let st = s.film.stress(e);
        // Shear component in the global x–y axes: S_xy = Σ g_k,x S_kl g_l,y.
        let [g1, g2] = s.film.elements[e].basis;
        let sxy =
            g1[0] * g1[1] * st[0] + (g1[0] * g2[1] + g2[0] * g1[1]) * st[2] + g2[0] * g2[1] * st[1];
        mean += sxy / ne as f64;
        s2max = s2max.max(crate::wrinkle::principal(st).1.abs() / tau);
        all_wrinkled &= s.film.state(e) == WrinkleState::Wrinkled;
    }
    (
        ((mean - tau) / tau).abs(),
        s2max,
        relaxed.converged && all_wrinkled,
        relaxed,
    )
}

pub fn shear_wrinkle(quick: bool) -> CaseResult {
    let one = simple_shear_one_element();
    let (err, s2, ok, relaxed) = mesh_error(if quick { 6 } else { 16 });
    result(
        "shear-wrinkle",
        "relative error of the mean wrinkled shear stress Eγ/4 on a mesh in simple shear \
         (γ = 1e-3); the one-element checks (τ, σ2 = 0, slack, taut) must be ≤ 1e-8",
        err,
        1e-2,
        ok && one.passed && s2 <= 1e-8,
    )
    .with("one_element_error", one.value)
    .with("sigma2_over_tau_max", s2)
    .with("relaxation_steps", relaxed.steps as f64)
    .with("relaxation_residual", relaxed.residual)
}
