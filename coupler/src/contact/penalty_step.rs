//! The coupling-step limit of the penalty contact as the coupler applies it, and the penalty
//! that keeps a particle's penetration inside a budget.
//!
//! # The oscillator is the relative motion of particle and film
//!
//! The coupler computes the penalty force F = ε (−g) n from the states at t_n and both
//! participants apply its impulse at the start of the step (F Δt on the particle, −λ_i F Δt on
//! node i of the target element, λ the barycentric weights of the contact point), then drift.
//! The contact point of the film moves by Σ λ_i (λ_i F Δt / m_i), so the film acts on the gap
//! g as a point of mass m_t = 1 / Σ λ_i² / m_i ([`target_mass`]): m_n at a node, up to 3 m_n at
//! the centre of a triangle of equal nodes. The gap then follows
//!
//! ```text
//! ġ ← ġ − (ε/μ) g Δt   (g < 0),   g ← g + ġ Δt,    μ = m_p m_t / (m_p + m_t)
//! ```
//!
//! i.e. symplectic Euler for a spring of frequency ω = √(ε/μ) with the reduced mass μ
//! ([`reduced_mass`]), not the particle mass: the lighter the film node, the stiffer the contact
//! (paper scene: m_p = 1.08·10⁻⁷ kg, lightest free node 5.4·10⁻⁷ kg, μ = 0.83 m_p).
//!
//! # A one-sided spring is not a linear oscillator
//!
//! For a two-sided spring the map is stable for ω Δt < 2 (the textbook 2√(m/ε)). The penalty
//! acts only while g < 0: an impact enters at an arbitrary phase within a step and leaves when
//! g turns positive. Inside the contact the map conserves the modified energy
//! ½ ġ² + ½ ω² g² − ½ ω² Δt g ġ, but at entry and exit the mismatch between it and the true
//! energy depends on where in its step the contact began and ended, so an impact is not
//! elastic. The discrete half-period is π/θ steps with cos θ = 1 − ½ (ω Δt)². Where it is a
//! whole number n of steps, ω Δt = 2 sin(π/2n) (= √2, 1, 0.765, 0.618, …), the exit mirrors the
//! entry and the impact is elastic for every phase; between them the phase-averaged energy gain
//! per impact has humps ([`impact_energy_gain`], tested below): at most ≈ 1.5 % for ω Δt < 1
//! (contact ≥ 3 steps), up to ≈ 6.6 % for 1 < ω Δt < √2 (2 to 3 steps), and once the contact
//! lasts fewer than 2 steps, ω Δt > √2, without bound: +16 % at 1.55, +43 % at 1.65, +107 % at
//! 1.8. A gas particle rebounds from the film many times, so the humps compound.
//!
//! So the limit is not 2√(m/ε) but
//!
//! ```text
//! Δt ≤ √(μ/ε)   (ω Δt ≤ 1: the contact resolved by ≥ 3 steps)   ⇔   ε ≤ μ / Δt²
//! ```
//!
//! ([`stable_dt`], [`stable_penalty`]) — a quarter of the linear 4 m/Δt² in ε (half from the
//! one-sided contact's ω Δt = √2, the rest from the practical margin ω Δt ≤ 1 and μ < m_p),
//! and half the linear step in Δt. The hard wall is ω Δt = √2 ([`HARD_OMEGA_DT`]).
//!
//! # A penetration budget
//!
//! A particle arriving at normal speed v penetrates v √(m_p/ε). Gas expanding into vacuum
//! cannot move faster than the escape speed 2 c₀/(κ − 1) ([`escape_speed`]), and c₀ does not
//! depend on the tank pressure, while the particle mass is ∝ p. A fixed ε therefore lets the
//! particles of a high-pressure tank through a tube of fixed radius. The penalty
//! ε = m_p (v_max/δ)² ([`penalty_for_budget`]) keeps the penetration at v_max below δ for any
//! mass; its oscillator then has √(m_p/ε) = δ/v_max, so the step limit ω Δt ≤ 1 becomes
//! δ ≥ v_max Δt, independent of the pressure.

/// ω Δt up to which an impact of the one-sided kick–drift contact gains at most ≈ 1.5 % energy
/// (phase average; the contact spans at least 3 steps).
pub const OMEGA_DT: f64 = 1.0;

/// ω Δt beyond which the energy gain per impact grows without bound (contact < 2 steps).
pub const HARD_OMEGA_DT: f64 = std::f64::consts::SQRT_2;

/// Reduced mass of a particle of mass `m_p` against a target point of mass `m_t`
/// (`f64::INFINITY` for a fixed or rigid target gives `m_p`).
pub fn reduced_mass(m_p: f64, m_t: f64) -> f64 {
    if m_t.is_infinite() {
        m_p
    } else {
        m_p * m_t / (m_p + m_t)
    }
}

/// Effective mass of the contact point with barycentric weights `bary` on nodes of masses
/// `node_masses` (infinite for a fixed node): 1 / Σ λ_i² / m_i.
pub fn target_mass(bary: [f64; 3], node_masses: [f64; 3]) -> f64 {
    let inv: f64 = bary.iter().zip(node_masses).map(|(l, m)| l * l / m).sum();
    1.0 / inv
}

/// Lumped node masses of a film of `thickness` and `density` (a third of every adjacent
/// triangle's area), the fixed nodes `fixed` infinite: the same lumping as the membrane solver.
pub fn lumped_node_masses(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    fixed: &[u32],
    thickness: f64,
    density: f64,
) -> Vec<f64> {
    use super::vec3::{cross, dot, sub};
    let mut m = vec![0.0; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let share = density * thickness * 0.5 * dot(n, n).sqrt() / 3.0;
        for &i in t {
            m[i as usize] += share;
        }
    }
    for &f in fixed {
        m[f as usize] = f64::INFINITY;
    }
    m
}

/// Reduced mass of a gas particle of mass `m_p` against the lightest free node of the film
/// `st`: the worst case, a contact at a node (inside a face the target is heavier,
/// [`target_mass`]).
pub fn film_reduced_mass(st: &protocol::setup::StructureSetup, m_p: f64) -> f64 {
    mesh_reduced_mass(&st.mesh, st.material.thickness, st.material.density, m_p)
}

/// [`film_reduced_mass`] of a film `mesh` of `thickness` and `density`.
pub fn mesh_reduced_mass(
    mesh: &protocol::geometry::TriMesh,
    thickness: f64,
    density: f64,
    m_p: f64,
) -> f64 {
    let masses = lumped_node_masses(
        &mesh.positions,
        &mesh.triangles,
        &mesh.fixed,
        thickness,
        density,
    );
    reduced_mass(m_p, masses.iter().copied().fold(f64::INFINITY, f64::min))
}

/// Largest coupling step of the penalty contact: √(μ/ε) (ω Δt ≤ 1, see the module doc).
pub fn stable_dt(reduced_mass: f64, penalty: f64) -> f64 {
    OMEGA_DT * (reduced_mass / penalty).sqrt()
}

/// Largest penalty constant at coupling step `dt`: μ/Δt² (ω Δt ≤ 1).
pub fn stable_penalty(reduced_mass: f64, dt: f64) -> f64 {
    OMEGA_DT * OMEGA_DT * reduced_mass / (dt * dt)
}

/// Escape speed of an ideal gas of sound speed `c0` expanding into vacuum, 2 c₀/(κ − 1): the
/// bound on any gas speed (the unsteady rarefaction's front).
pub fn escape_speed(c0: f64, kappa: f64) -> f64 {
    2.0 * c0 / (kappa - 1.0)
}

/// Penalty ε = m (v_max/δ)² under which a particle of mass `mass` arriving at `v_max`
/// penetrates at most `budget` = δ (the amplitude v √(m/ε) of its penalty oscillation).
pub fn penalty_for_budget(mass: f64, v_max: f64, budget: f64) -> f64 {
    mass * (v_max / budget).powi(2)
}

/// Phase-averaged relative energy gain of one impact of the one-sided kick–drift contact at
/// `omega_dt` = ω Δt (unit mass and stiffness, `phases` entry phases evenly spaced in one
/// step): mean of (v_out/v_in)² − 1. The map of [`super::verification::Integrator::Kick`].
pub fn impact_energy_gain(omega_dt: f64, phases: usize) -> f64 {
    let dt = omega_dt;
    let mut sum = 0.0;
    for k in 0..phases {
        // Free flight at speed 1 towards g = 0; first contact evaluation at depth phase·dt.
        let mut g = -dt * (k as f64 + 0.5) / phases as f64;
        let mut v = -1.0;
        for _ in 0..100_000 {
            let f = if g < 0.0 { -g } else { 0.0 };
            v += f * dt;
            g += v * dt;
            if g >= 0.0 && v > 0.0 {
                break;
            }
        }
        sum += v * v - 1.0;
    }
    sum / phases as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impacts_are_elastic_where_the_contact_spans_whole_steps() {
        // ω Δt = 2 sin(π/2n): n = 2, 3, 4 steps per discrete half-period.
        for n in [2.0f64, 3.0, 4.0] {
            let w = 2.0 * (std::f64::consts::PI / (2.0 * n)).sin();
            let g = impact_energy_gain(w, 400);
            assert!(g.abs() < 1e-9, "n = {n}: gain {g:e}");
        }
    }

    #[test]
    fn energy_gain_per_impact_small_below_one_unbounded_beyond_sqrt2() {
        let below: f64 = [0.3, 0.5, 0.7, 0.85, 0.9, 0.95]
            .iter()
            .map(|&w| impact_energy_gain(w, 400))
            .fold(0.0, f64::max);
        assert!(below < 0.02, "max mean gain below ω Δt = 1: {below}");
        let hump = impact_energy_gain(1.2, 400);
        assert!(hump > 0.04 && hump < 0.08, "gain at 1.2: {hump}");
        let beyond = impact_energy_gain(1.8, 400);
        assert!(beyond > 0.8, "gain at 1.8: {beyond}");
        assert!(impact_energy_gain(1.65, 400) > impact_energy_gain(1.55, 400));
    }

    #[test]
    fn the_coupler_bounce_has_the_same_impact_map() {
        // The full contact search (flat patch, paper mass and penalty) with the coupler's kick
        // at ω Δt = 1.8: the rebound gains energy as the unit map says for some phase.
        let (m, eps) = (
            super::super::verification::PAPER_MASS,
            super::super::verification::PAPER_PENALTY,
        );
        let dt = 1.8 * (m / eps).sqrt();
        let gain = (0..8)
            .map(|k| {
                let b = super::super::verification::bounce(
                    dt,
                    100.0,
                    0.0,
                    k as f64 / 8.0,
                    super::super::verification::Integrator::Kick,
                );
                b.restitution * b.restitution - 1.0
            })
            .sum::<f64>()
            / 8.0;
        assert!(
            gain > 0.5,
            "mean gain of the coupler's bounce at ω Δt 1.8: {gain}"
        );
        let dt = 0.5 * (m / eps).sqrt();
        let b = super::super::verification::bounce(
            dt,
            100.0,
            0.0,
            0.37,
            super::super::verification::Integrator::Kick,
        );
        assert!((b.restitution - 1.0).abs() < 0.02, "{}", b.restitution);
    }

    #[test]
    fn reduced_and_target_mass() {
        assert_eq!(reduced_mass(2.0, f64::INFINITY), 2.0);
        assert!((reduced_mass(1.0, 1.0) - 0.5).abs() < 1e-15);
        // At a node the target is the node; at the centre of equal nodes three times it.
        assert!((target_mass([1.0, 0.0, 0.0], [2.0, 5.0, 7.0]) - 2.0).abs() < 1e-12);
        let c = 1.0 / 3.0;
        assert!((target_mass([c, c, c], [2.0, 2.0, 2.0]) - 6.0).abs() < 1e-12);
        assert!((target_mass([0.5, 0.5, 0.0], [2.0, f64::INFINITY, 3.0]) - 8.0).abs() < 1e-12);
    }

    #[test]
    fn lumped_masses_sum_to_the_film_mass() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        let t = [[0, 1, 2], [1, 3, 2]];
        let m = lumped_node_masses(&p, &t, &[], 0.1, 10.0);
        assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let m = lumped_node_masses(&p, &t, &[3], 0.1, 10.0);
        assert!(m[3].is_infinite());
    }

    #[test]
    fn budget_penalty_gives_the_budget_and_a_pressure_free_step() {
        let (m, v, d) = (2.5e-6, 1716.0, 5e-3);
        let eps = penalty_for_budget(m, v, d);
        assert!((v * (m / eps).sqrt() - d).abs() < 1e-15);
        // √(m/ε) = δ/v for every mass: the step limit does not depend on the pressure.
        let e10 = penalty_for_budget(10.0 * m, v, d);
        assert!((stable_dt(10.0 * m, e10) - stable_dt(m, eps)).abs() < 1e-18);
        assert!((stable_dt(m, eps) - d / v).abs() < 1e-15);
        assert!((escape_speed(343.2, 1.4) - 1716.0).abs() < 1e-9);
        assert!((stable_penalty(m, stable_dt(m, eps)) - eps).abs() / eps < 1e-12);
    }
}
