//! Verification cases of the penalty contact (docs/verification.md, `verify.json`):
//! `penalty-bounce` and `closed-mesh-leak`.

use super::collide::Collisions;
use super::domain::GasDomain;
use super::rng::SplitMix64;
use super::testmesh::{flat_patch, icosphere, perturb, tube};
use super::vec3::{axpy, dot, norm2, scale};
use super::{ContactForces, ContactModel, ContactParams, ContactSearch, FallbackRule};
use protocol::geometry::{Aabb, TriMesh};
use protocol::verify::CaseResult;

/// Particle mass of the paper's scene [kg] (216 particles, 19.7 ml at 1.1884 kg/m³).
pub const PAPER_MASS: f64 = 1.084e-7;
/// Penalty constant of the paper [N/m].
pub const PAPER_PENALTY: f64 = 7000.0;

/// How a particle is advanced under the penalty force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Velocity Verlet (symplectic, second order): the reference for the rebound energy.
    Verlet,
    /// Force evaluated at the start of the step and held over it (x += v dt + ½ a dt²,
    /// v += a dt): what a participant sees when the coupler holds the penalty force constant
    /// over one coupling step. Not symplectic: it gains energy in every contact.
    HeldForce,
    /// The force at the start of the step applied as an impulse, then a drift (v += a dt,
    /// x += v dt): what the coupler and the bundled participants do. Symplectic Euler for the
    /// penalty spring, stable for dt < 2 √(m/ε), with a bounded O(ω dt) energy error.
    Kick,
}

/// One normal-and-tangential bounce of a particle of mass `m` off a flat patch.
#[derive(Debug, Clone, Copy)]
pub struct Bounce {
    /// |E_after − E_before| / E_before (energy = kinetic + ½ ε g²).
    pub energy_error: f64,
    /// Measured contact time [s] (crossings of the surface, linearly interpolated).
    pub contact_time: f64,
    /// Ratio of outgoing to incoming normal speed.
    pub restitution: f64,
    /// Change of the tangential velocity relative to the normal speed (frictionless ⇒ 0).
    pub tangential_change: f64,
}

/// Throws a particle at a flat patch (gas side +z) with normal speed `vn` and tangential speed
/// `vt`; `phase` ∈ [0, 1) shifts the first contact within a step.
pub fn bounce(dt: f64, vn: f64, vt: f64, phase: f64, integrator: Integrator) -> Bounce {
    let (m, eps) = (PAPER_MASS, PAPER_PENALTY);
    let patch = flat_patch(8, 20e-3, 0.0);
    let params = ContactParams {
        model: ContactModel::Paper,
        penalty: eps,
        offset: 0.0,
        max_depth: ContactParams::depth_for(vn, m, eps).max(1e-6),
        fallback: FallbackRule::ClosestFeature,
        restitution: 1.0,
    };
    let mut search = ContactSearch::new(&patch.triangles, patch.positions.len(), params)
        .expect("flat patch is a valid mesh");
    let mut out = ContactForces::default();
    let mut x = [-1.3e-3, 0.7e-3, vn * dt * (3.0 + phase)];
    let mut v = [vt, 0.3 * vt, -vn];
    let energy = |x: [f64; 3], v: [f64; 3]| {
        0.5 * m * norm2(v)
            + if x[2] < 0.0 {
                0.5 * eps * x[2] * x[2]
            } else {
                0.0
            }
    };
    let e0 = energy(x, v);
    let v0 = v;
    let mut force = |x: [f64; 3], out: &mut ContactForces| -> [f64; 3] {
        search
            .compute(&patch.positions, &[x], &[0], out)
            .expect("valid input");
        out.particle_forces.first().copied().unwrap_or([0.0; 3])
    };
    let mut f = force(x, &mut out);
    let (mut t, mut t_in, mut t_out) = (0.0, f64::NAN, f64::NAN);
    let max_steps = 20 + (10.0 * (m / eps).sqrt() / dt) as usize + (3.0 + phase) as usize;
    for _ in 0..max_steps {
        let z_old = x[2];
        let a = scale(f, 1.0 / m);
        match integrator {
            Integrator::Verlet => {
                x = axpy(axpy(x, dt, v), 0.5 * dt * dt, a);
                f = force(x, &mut out);
                v = axpy(v, 0.5 * dt, axpy(a, 1.0 / m, f));
            }
            Integrator::HeldForce => {
                x = axpy(axpy(x, dt, v), 0.5 * dt * dt, a);
                v = axpy(v, dt, a);
                f = force(x, &mut out);
            }
            Integrator::Kick => {
                v = axpy(v, dt, a);
                x = axpy(x, dt, v);
                f = force(x, &mut out);
            }
        }
        if z_old >= 0.0 && x[2] < 0.0 {
            t_in = t + dt * z_old / (z_old - x[2]);
        }
        if z_old < 0.0 && x[2] >= 0.0 {
            t_out = t + dt * z_old / (z_old - x[2]);
            t += dt;
            break;
        }
        t += dt;
    }
    let _ = t;
    Bounce {
        energy_error: ((energy(x, v) - e0) / e0).abs(),
        contact_time: t_out - t_in,
        restitution: v[2] / vn,
        tangential_change: ((v[0] - v0[0]).powi(2) + (v[1] - v0[1]).powi(2)).sqrt() / vn,
    }
}

/// The coupler's kick at ω·dt = `theta` (ω = √(ε/m)) against a flat penalty patch, exactly:
/// inside the contact the kick–drift map conserves Q = v² + ω²g² − ω²·dt·g·v (g the gap, v
/// the normal velocity after the kick that produced g). A particle that enters at the depth
/// g = −φ·v_in·dt (φ ∈ (0, 1], where its last free step lands) has Q = v_in²(1 − θ²φ(1 − φ)),
/// and one that leaves to g = ψ·v_out·dt has Q = v_out²(1 − θ²ψ(1 − ψ)); with φ(1 − φ) and
/// ψ(1 − ψ) in [0, ¼] the normal kinetic energy after a rebound is within
/// [−θ²/4, θ²/(4 − θ²)] of the one before, the larger bound reached for an entry at half a
/// step's depth and an exit at the surface (θ < 2). Returns θ²/(4 − θ²).
pub fn kick_energy_bound(theta: f64) -> f64 {
    theta * theta / (4.0 - theta * theta)
}

/// The contact time of the kick at ω·dt = `theta`, relative to the exact π/ω, off by its
/// frequency error: the map's rotation per step is 2 asin(θ/2) instead of θ, so its half
/// period is π/ω · θ/(2 asin(θ/2)) = π/ω (1 − θ²/24 + …). Returns 1 − θ/(2 asin(θ/2)).
pub fn kick_contact_time_error(theta: f64) -> f64 {
    1.0 - theta / (2.0 * (0.5 * theta).asin())
}

/// Coupling step of the case: the paper's 1 µs, at which the runs apply the penalty.
pub const BOUNCE_DT: f64 = 1e-6;

/// `penalty-bounce`: a particle of the paper's mass thrown at a flat penalty patch rebounds
/// with its energy (restitution 1) after the contact time π √(m/ε) (half a period of the
/// penalty oscillator), advanced as the runs advance it: the coupler's penalty force at the
/// start of the step as an impulse, then the drift ([`Integrator::Kick`], what the bundled
/// participants do with it), at the paper's dt = 1 µs (ω dt = 0.254, 12 steps per contact).
/// Value: the largest relative energy error over normal speeds (10, 100, 500 m/s; quick
/// 100) and entry phases (16; quick 4). Tolerance: the kick's exact worst case
/// [`kick_energy_bound`] (no margin needed: it is a bound, not an estimate; the tangential
/// energy, unchanged, only lowers the relative error). The contact time must lie within twice
/// the kick's frequency error [`kick_contact_time_error`] (as much again for where in a step
/// the particle enters and leaves) and the tangential velocity must not change (frictionless).
/// Extras: velocity Verlet at 0.4 µs (the symplectic reference) and a force held over the
/// step (not symplectic) at 1 µs.
pub fn penalty_bounce(quick: bool) -> CaseResult {
    let (m, eps) = (PAPER_MASS, PAPER_PENALTY);
    let t_exact = std::f64::consts::PI * (m / eps).sqrt();
    let dt = BOUNCE_DT;
    let theta = dt * (eps / m).sqrt();
    let speeds: &[f64] = if quick {
        &[100.0]
    } else {
        &[10.0, 100.0, 500.0]
    };
    let phases = if quick { 4 } else { 16 };
    let (mut e_err, mut t_err, mut r_err, mut tan) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for &vn in speeds {
        for k in 0..phases {
            let ph = (k as f64 + 0.37) / phases as f64;
            let b = bounce(dt, vn, 0.3 * vn, ph, Integrator::Kick);
            e_err = e_err.max(b.energy_error);
            t_err = t_err.max(((b.contact_time - t_exact) / t_exact).abs());
            r_err = r_err.max((b.restitution - 1.0).abs());
            tan = tan.max(b.tangential_change);
        }
    }
    let verlet = bounce(0.4e-6, 100.0, 30.0, 0.37, Integrator::Verlet);
    let held = bounce(dt, 100.0, 30.0, 0.37, Integrator::HeldForce);
    let t_tol = 2.0 * kick_contact_time_error(theta);
    let value = if t_err.is_finite() { e_err } else { f64::NAN };
    let mut r = CaseResult::new(
        "penalty-bounce",
        "relative energy error of a rebound off a penalty patch with the coupler's kick at dt = 1 us, against its exact bound θ²/(4 − θ²), θ = ω dt",
        value,
        kick_energy_bound(theta),
    )
    .with("omega_dt", theta)
    .with("steps_per_contact", t_exact / dt)
    .with("contact_time_exact_s", t_exact)
    .with("contact_time_rel_error", t_err)
    .with("contact_time_tolerance", t_tol)
    .with("restitution_error", r_err)
    .with("tangential_velocity_change", tan)
    .with("energy_error_verlet_dt_0.4us", verlet.energy_error)
    .with("energy_error_held_force_dt_1us", held.energy_error);
    if !(t_err <= t_tol && tan <= 1e-12) {
        r.passed = false;
    }
    r
}

/// Result of one leak run.
#[derive(Debug, Clone, Copy, Default)]
pub struct LeakRun {
    /// Particles whose path entered the film's back and stayed there (unresolved crossings).
    pub crossed: usize,
    /// Particles outside the closed mesh at the end (generalised winding number).
    pub escaped: usize,
    pub contacts: usize,
    pub fallback_contacts: usize,
    /// Particles returned to the inside by the collision response, over the run.
    pub returned: usize,
    pub max_penetration: f64,
    /// Relative drift of kinetic + penalty energy.
    pub energy_drift: f64,
}

/// Throws `n` particles with random velocities (speeds in [20, `v_max`] m/s) inside a closed,
/// fixed mesh and integrates them as the coupler does: the band penalty's impulse, a drift
/// (symplectic Euler), then the collision response, for `steps` steps.
pub fn leak_run(
    mesh: &TriMesh,
    interior: &dyn Fn(&mut SplitMix64) -> [f64; 3],
    n: usize,
    steps: usize,
    dt: f64,
    v_max: f64,
    seed: u64,
) -> LeakRun {
    let (m, eps) = (PAPER_MASS, PAPER_PENALTY);
    let params = ContactParams {
        model: ContactModel::Band,
        penalty: eps,
        offset: 0.5e-3,
        max_depth: 0.0,
        fallback: FallbackRule::ClosestFeature,
        restitution: 1.0,
    };
    let mut search = ContactSearch::new(&mesh.triangles, mesh.positions.len(), params)
        .expect("test mesh is valid");
    let mut rng = SplitMix64::new(seed);
    let mut x: Vec<[f64; 3]> = (0..n).map(|_| interior(&mut rng)).collect();
    let mut v: Vec<[f64; 3]> = (0..n)
        .map(|_| scale(rng.unit_vector(), rng.range(20.0, v_max)))
        .collect();
    let ids: Vec<u32> = (0..n as u32).collect();
    let (still, fixed) = (
        vec![[0.0; 3]; mesh.positions.len()],
        vec![0.0; mesh.positions.len()],
    );
    let inv_m = vec![1.0 / m; n];
    let mut out = ContactForces::default();
    let mut col = Collisions::default();
    let mut run = LeakRun::default();
    let kinetic = |v: &[[f64; 3]]| v.iter().map(|v| 0.5 * m * dot(*v, *v)).sum::<f64>();
    let mut respond =
        |search: &mut ContactSearch, x: &mut [[f64; 3]], v: &mut [[f64; 3]], run: &mut LeakRun| {
            search
                .respond(
                    &mesh.positions,
                    &still,
                    &fixed,
                    x,
                    v,
                    &ids,
                    &inv_m,
                    true,
                    &mut col,
                )
                .expect("valid input");
            run.returned += col.stats.returned as usize;
            run.crossed += col.stats.unresolved as usize;
        };
    respond(&mut search, &mut x, &mut v, &mut run);
    search
        .compute(&mesh.positions, &x, &ids, &mut out)
        .expect("valid input");
    let e0 = kinetic(&v) + out.stats.penalty_energy;
    for _ in 0..steps {
        run.contacts += out.stats.contacts;
        run.fallback_contacts += out.stats.fallback_contacts;
        run.max_penetration = run.max_penetration.max(out.stats.max_penetration);
        for (k, &id) in out.particle_ids.iter().enumerate() {
            let i = id as usize;
            v[i] = axpy(v[i], dt / m, out.particle_forces[k]);
        }
        for i in 0..n {
            x[i] = axpy(x[i], dt, v[i]);
        }
        respond(&mut search, &mut x, &mut v, &mut run);
        search
            .compute(&mesh.positions, &x, &ids, &mut out)
            .expect("valid input");
    }
    let e1 = kinetic(&v) + out.stats.penalty_energy;
    run.energy_drift = ((e1 - e0) / e0).abs();
    let domain = GasDomain::new(Aabb::EMPTY, &mesh.triangles, &[]).expect("closed test mesh");
    run.escaped = domain
        .count_outside(&mesh.positions, &x)
        .expect("closed test mesh") as usize;
    run
}

/// `closed-mesh-leak`: particles with random velocities up to 3400 m/s inside a randomly
/// perturbed closed icosphere and a closed tube (ridges at the end caps, random ridges and
/// valleys), long run at dt = 0.5 µs. Value: particles left behind the mesh or outside it
/// (count).
pub fn closed_mesh_leak(quick: bool) -> CaseResult {
    let (n, steps) = if quick { (4_000, 250) } else { (50_000, 2_000) };
    let dt = 0.5e-6;
    let r = 10e-3;
    let mut rng = SplitMix64::new(0x5EED_1EAC);
    let mut sphere = icosphere(3, r, [0.0; 3]);
    perturb(&mut sphere, 0.2e-3, &mut rng);
    let mut tube_mesh = tube(r, 58e-3, 32, 48, true);
    perturb(&mut tube_mesh, 0.25e-3, &mut rng);
    let r_in = r - 2e-3;
    let in_ball = move |g: &mut SplitMix64| loop {
        let p = [
            g.range(-r_in, r_in),
            g.range(-r_in, r_in),
            g.range(-r_in, r_in),
        ];
        if dot(p, p) <= r_in * r_in {
            return p;
        }
    };
    let in_tube = move |g: &mut SplitMix64| loop {
        let p = [
            g.range(-r_in, r_in),
            g.range(-r_in, r_in),
            g.range(2e-3, 56e-3),
        ];
        if p[0] * p[0] + p[1] * p[1] <= r_in * r_in {
            return p;
        }
    };
    // Up to twice the escape speed of air from the paper's tank: a particle travels up to
    // 1.7 mm per step, five penalty bands, so the response, not the penalty, keeps it in.
    let v_max = 3400.0;
    let a = leak_run(&sphere, &in_ball, n, steps, dt, v_max, 1);
    let b = leak_run(&tube_mesh, &in_tube, n, steps, dt, v_max, 2);
    let value = (a.crossed + a.escaped + b.crossed + b.escaped) as f64;
    CaseResult::new(
        "closed-mesh-leak",
        "count of particles that crossed a closed mesh (sphere + tube, random velocities)",
        value,
        0.0,
    )
    .with("particles", (2 * n) as f64)
    .with("steps", steps as f64)
    .with("contacts", (a.contacts + b.contacts) as f64)
    .with(
        "fallback_contacts",
        (a.fallback_contacts + b.fallback_contacts) as f64,
    )
    .with(
        "max_penetration_m",
        a.max_penetration.max(b.max_penetration),
    )
    .with("escaped_at_end", (a.escaped + b.escaped) as f64)
    .with("returned", (a.returned + b.returned) as f64)
    .with("energy_drift_sphere", a.energy_drift)
    .with("energy_drift_tube", b.energy_drift)
}
