//! A mass–spring film (cloth-style): every mesh edge is a spring, nodes carry the lumped
//! masses of the FEM membrane.
//!
//! Stiffness from the film: an edge of rest length L shared by triangles of total area ΣA gets
//! `k = E t ΣA / L²`; for a mesh of equilateral triangles this reproduces the in-plane Young's
//! modulus exactly (a triangular spring lattice has E₂D = 2k/√3, ν = 1/3). An isotropic
//! pre-tension N becomes the spring pre-force `f0 = (2/3) N ΣA / L` (the lattice's mean stress
//! `(1/A) Σ f L t⊗t` equals N I). With the wrinkle flag on, springs carry tension only
//! (`T = max(k (ℓ − L) + f0, 0)`): the spring analogue of the slack state.
//!
//! Energy per spring: `½ k δ² + f0 δ` (δ = ℓ − L) when in tension, its minimum `−f0²/(2k)`
//! when slack.

use crate::element::Element;
use crate::film::{ElementFields, FilmForces};
use crate::vec3::{add, area_vector, cross, dot, norm, scale, sub, unit, V3};
use crate::wrinkle::{principal, WrinkleState};

#[derive(Debug, Clone, Copy, PartialEq)]
struct Spring {
    nodes: [u32; 2],
    rest: f64,
    k: f64,
    f0: f64,
    /// ΣA of the adjacent triangles.
    area: f64,
}

/// Mass–spring internal forces.
#[derive(Debug, Clone)]
pub struct MassSpringFilm {
    springs: Vec<Spring>,
    /// Edge indices of each triangle.
    tri_edges: Vec<[u32; 3]>,
    elements: Vec<Element>,
    thickness: f64,
    tension_only: bool,
    /// Current spring forces T [N].
    tension: Vec<f64>,
    energy: f64,
    /// Gershgorin bound of ω² per unit of stiffness growth: `max_i 2 Σ k / m_i`.
    omega2_rest: f64,
    stiffening: f64,
}

impl MassSpringFilm {
    /// Springs on every edge of `triangles` at reference positions `x0`; `mass` are the lumped
    /// nodal masses (for the stable step), `tension` the pre-tension N [N/m].
    pub fn new(
        young: f64,
        thickness: f64,
        tension: f64,
        tension_only: bool,
        x0: &[V3],
        triangles: &[[u32; 3]],
        mass: &[f64],
    ) -> Result<MassSpringFilm, String> {
        let mut edges: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(triangles.len() * 3);
        let mut elements = Vec::with_capacity(triangles.len());
        for (e, t) in triangles.iter().enumerate() {
            elements.push(
                Element::new(*t, t.map(|v| x0[v as usize]))
                    .map_err(|m| format!("element {e}: {m}"))?,
            );
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), e as u32, k as u8));
            }
        }
        edges.sort_unstable();
        let mut springs: Vec<Spring> = Vec::new();
        let mut tri_edges = vec![[0u32; 3]; triangles.len()];
        for &(a, b, e, k) in &edges {
            let t = triangles[e as usize];
            let area = 0.5
                * norm(area_vector(
                    x0[t[0] as usize],
                    x0[t[1] as usize],
                    x0[t[2] as usize],
                ));
            let same = springs.last().is_some_and(|s| s.nodes == [a, b]);
            if !same {
                let rest = norm(sub(x0[b as usize], x0[a as usize]));
                springs.push(Spring {
                    nodes: [a, b],
                    rest,
                    k: 0.0,
                    f0: 0.0,
                    area: 0.0,
                });
            }
            springs.last_mut().expect("pushed").area += area;
            tri_edges[e as usize][k as usize] = springs.len() as u32 - 1;
        }
        let mut row = vec![0.0; x0.len()];
        for s in &mut springs {
            s.k = young * thickness * s.area / (s.rest * s.rest);
            s.f0 = 2.0 / 3.0 * tension * s.area / s.rest;
            for &n in &s.nodes {
                row[n as usize] += 2.0 * (s.k + s.f0.max(0.0) / s.rest);
            }
        }
        let omega2_rest = row
            .iter()
            .zip(mass)
            .map(|(r, m)| r / m)
            .fold(0.0f64, f64::max);
        Ok(MassSpringFilm {
            tension: vec![0.0; springs.len()],
            springs,
            tri_edges,
            elements,
            thickness,
            tension_only,
            energy: 0.0,
            omega2_rest,
            stiffening: 1.0,
        })
    }

    /// Number of springs (mesh edges).
    pub fn springs(&self) -> usize {
        self.springs.len()
    }
}

impl FilmForces for MassSpringFilm {
    fn compute(&mut self, _x0: &[V3], x: &[V3], f: &mut [V3]) {
        for fi in f.iter_mut() {
            *fi = [0.0; 3];
        }
        let mut energy = 0.0;
        let mut stiff = 1.0f64;
        for (s, t_out) in self.springs.iter().zip(self.tension.iter_mut()) {
            let [a, b] = s.nodes.map(|v| v as usize);
            let d = sub(x[b], x[a]);
            let l = norm(d);
            let delta = l - s.rest;
            let mut t = s.k * delta + s.f0;
            if self.tension_only && t <= 0.0 {
                t = 0.0;
                energy += -s.f0 * s.f0 / (2.0 * s.k);
            } else {
                energy += 0.5 * s.k * delta * delta + s.f0 * delta;
            }
            *t_out = t;
            if l > 0.0 {
                let fa = scale(d, t / l);
                f[a] = add(f[a], fa);
                f[b] = sub(f[b], fa);
                stiff = stiff.max((s.k + t.max(0.0) / l) / (s.k + s.f0.max(0.0) / s.rest));
            }
        }
        self.energy = energy;
        self.stiffening = stiff;
    }

    fn strain_energy(&self) -> f64 {
        self.energy
    }

    /// `2/ω_max` with the Gershgorin bound `ω² ≤ max_i 2 Σ_e (k + T/ℓ) / m_i` (exact for a
    /// uniform chain), scaled by the largest growth of an edge's tangent stiffness.
    fn stable_dt(&self) -> f64 {
        2.0 / (self.omega2_rest * self.stiffening).sqrt()
    }

    fn state_counts(&self) -> [usize; 3] {
        let mut c = [0usize; 3];
        for te in &self.tri_edges {
            c[self.tri_state(te) as usize] += 1;
        }
        c
    }

    fn element_fields(&self, x0: &[V3], x: &[V3], out: &mut ElementFields) -> f64 {
        out.stress_principal.clear();
        out.strain_principal.clear();
        out.state.clear();
        let mut smax = 0.0f64;
        for (el, te) in self.elements.iter().zip(&self.tri_edges) {
            let [i, j, k] = el.nodes.map(|v| v as usize);
            let u = [sub(x[i], x0[i]), sub(x[j], x0[j]), sub(x[k], x0[k])];
            let (e1, e2, _) = principal(el.green_lagrange(el.displacement_gradient(u)));
            // Homogenised stress: each edge's T ℓ t⊗t shared by area among its triangles.
            let b1 = unit(sub(x[j], x[i]));
            let b2 = unit(cross(unit(area_vector(x[i], x[j], x[k])), b1));
            let mut s = [0.0; 3];
            for &e in te {
                let sp = &self.springs[e as usize];
                let d = sub(x[sp.nodes[1] as usize], x[sp.nodes[0] as usize]);
                let l = norm(d);
                if l == 0.0 {
                    continue;
                }
                let c = self.tension[e as usize] / (l * sp.area * self.thickness);
                let (d1, d2) = (dot(d, b1), dot(d, b2));
                s[0] += c * d1 * d1;
                s[1] += c * d2 * d2;
                s[2] += c * d1 * d2;
            }
            let (s1, s2, _) = principal(s);
            smax = smax.max(s1);
            out.stress_principal.push([s1, s2]);
            out.strain_principal.push([e1, e2]);
            out.state.push(self.tri_state(te));
        }
        smax
    }

    /// The largest spring stress T / (t ΣA / ℓ)… summarised per triangle by
    /// [`FilmForces::element_fields`]; here the cheap bound over springs `T ℓ / (ΣA t)`.
    fn stress_max(&self) -> f64 {
        self.springs
            .iter()
            .zip(&self.tension)
            .map(|(s, t)| t * s.rest / (s.area * self.thickness))
            .fold(0.0f64, f64::max)
    }

    fn elements(&self) -> usize {
        self.elements.len()
    }
}

impl MassSpringFilm {
    /// Taut: all three edges in tension; slack: none; wrinkled: some.
    fn tri_state(&self, te: &[u32; 3]) -> WrinkleState {
        let n = te
            .iter()
            .filter(|&&e| self.tension[e as usize] > 0.0)
            .count();
        match n {
            3 => WrinkleState::Taut,
            0 => WrinkleState::Slack,
            _ => WrinkleState::Wrinkled,
        }
    }
}
