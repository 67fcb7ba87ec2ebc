//! The FEM membrane: constant-strain triangles ([`crate::element`]) with the wrinkle/slack
//! model ([`crate::wrinkle`]).
//!
//! Assembly is a two-pass gather: each element writes its three nodal forces to its own slot
//! (in parallel on large meshes), then each node sums the slots of its elements in increasing
//! element order. The order of additions is the same with one thread or many, so the result
//! has the same bits either way.

use crate::element::Element;
use crate::film::{ElementFields, FilmForces};
use crate::material::Film;
use crate::mesh::{node_elements, NodeElements};
use crate::vec3::{add, sub, V3};
use crate::wrinkle::WrinkleState;
use rayon::prelude::*;

/// Meshes with at least this many elements evaluate their elements on the rayon pool.
pub const PARALLEL_ELEMENTS: usize = 20_000;

/// Per-element result slot of a force evaluation (the nodal forces live in their own array,
/// which is all the gather pass reads).
#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    stress: [f64; 3],
    strain: [f64; 2],
    sigma1: f64,
    energy: f64,
    state: WrinkleState,
}

/// FEM membrane internal forces.
#[derive(Debug, Clone)]
pub struct MembraneFilm {
    pub film: Film,
    pub wrinkling: bool,
    pub elements: Vec<Element>,
    incidence: NodeElements,
    slots: Vec<Slot>,
    /// Nodal forces of each element, `[f_a; 3]`.
    element_forces: Vec<[V3; 3]>,
    min_altitude: f64,
    parallel: bool,
}

impl MembraneFilm {
    pub fn new(
        film: Film,
        wrinkling: bool,
        x0: &[V3],
        triangles: &[[u32; 3]],
    ) -> Result<MembraneFilm, String> {
        let mut elements = Vec::with_capacity(triangles.len());
        for (e, t) in triangles.iter().enumerate() {
            let x = t.map(|v| x0[v as usize]);
            elements.push(Element::new(*t, x).map_err(|m| format!("element {e}: {m}"))?);
        }
        let min_altitude = elements
            .iter()
            .map(|e| e.min_altitude)
            .fold(f64::INFINITY, f64::min);
        Ok(MembraneFilm {
            film,
            wrinkling,
            incidence: node_elements(x0.len(), triangles),
            slots: vec![Slot::default(); elements.len()],
            element_forces: vec![[[0.0; 3]; 3]; elements.len()],
            parallel: elements.len() >= PARALLEL_ELEMENTS,
            elements,
            min_altitude,
        })
    }

    /// Forces evaluation on the rayon pool on or off (results are bit-identical either way).
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// Whether forces are evaluated on the rayon pool.
    pub fn is_parallel(&self) -> bool {
        self.parallel
    }

    /// 2nd PK stress `[S11, S22, S12]` of element `e` at the last evaluation.
    pub fn stress(&self, e: usize) -> [f64; 3] {
        self.slots[e].stress
    }

    /// Wrinkle state of element `e` at the last evaluation.
    pub fn state(&self, e: usize) -> WrinkleState {
        self.slots[e].state
    }

    /// Largest principal Green–Lagrange strain over the elements of the last evaluation.
    pub fn max_strain(&self) -> f64 {
        self.slots
            .iter()
            .map(|s| s.strain[0])
            .fold(0.0f64, f64::max)
    }
}

/// Stable explicit step of a constant-strain triangle mesh with lumped masses:
/// `dt = h_min / c` with the smallest element altitude `h_min` and the wave speed
/// `c = sqrt((Ē (1 + 3 ε1⁺) + S0⁺) / ρ_s)`. The factor `1 + 3 ε1` is the tangent stiffness of a
/// St. Venant–Kirchhoff film stretched to ε1 (`d(λ S)/dλ = E (3λ² − 1)/2`, λ² = 1 + 2ε1), so
/// the estimate follows the film as it stiffens. Measured against the exact limit 2/ω_max
/// (`explicit-stability`), it is conservative: by ≈ 13–18 % on a structured square mesh and
/// ≈ 18 % on the paper's 24 × 30 tube (whose smallest altitudes sit in the cap). (The
/// element-eigenvalue bound, tried as an alternative, is more conservative on these meshes.)
/// With the wrinkle model the solver applies a smaller safety factor
/// ([`crate::dynamics::safety_for`]).
pub fn membrane_stable_dt(film: &Film, min_altitude: f64, max_strain: f64) -> f64 {
    let stiff = film.plane_modulus() * (1.0 + 3.0 * max_strain.max(0.0)) + film.prestress.max(0.0);
    min_altitude / (stiff / film.density).sqrt()
}

impl FilmForces for MembraneFilm {
    fn compute(&mut self, x0: &[V3], x: &[V3], f: &mut [V3]) {
        let (film, wrinkling) = (&self.film, self.wrinkling);
        let eval = |((el, slot), fe): ((&Element, &mut Slot), &mut [V3; 3])| {
            let [a, b, c] = el.nodes.map(|v| v as usize);
            let u = [sub(x[a], x0[a]), sub(x[b], x0[b]), sub(x[c], x0[c])];
            let sp = el.internal_forces(film, wrinkling, u, fe);
            slot.stress = sp.stress;
            slot.strain = sp.strain_principal;
            slot.sigma1 = sp.sigma1;
            slot.state = sp.state;
            slot.energy = sp.energy_density * el.area * film.thickness;
        };
        if self.parallel {
            self.elements
                .par_iter()
                .zip(self.slots.par_iter_mut())
                .zip(self.element_forces.par_iter_mut())
                .with_min_len(1024)
                .for_each(eval);
        } else {
            self.elements
                .iter()
                .zip(self.slots.iter_mut())
                .zip(self.element_forces.iter_mut())
                .for_each(eval);
        }
        let (inc, forces) = (&self.incidence, &self.element_forces);
        let gather = |(i, fi): (usize, &mut V3)| {
            let mut s = [0.0; 3];
            for &(e, k) in inc.of(i) {
                s = add(s, forces[e as usize][k as usize]);
            }
            *fi = s;
        };
        if self.parallel {
            f.par_iter_mut()
                .enumerate()
                .with_min_len(1024)
                .for_each(gather);
        } else {
            f.iter_mut().enumerate().for_each(gather);
        }
    }

    fn strain_energy(&self) -> f64 {
        self.slots.iter().map(|s| s.energy).sum()
    }

    /// `h_min / c` at the current largest stretch ([`membrane_stable_dt`]).
    fn stable_dt(&self) -> f64 {
        membrane_stable_dt(&self.film, self.min_altitude, self.max_strain())
    }

    fn state_counts(&self) -> [usize; 3] {
        let mut c = [0usize; 3];
        for s in &self.slots {
            c[s.state as usize] += 1;
        }
        c
    }

    fn element_fields(&self, x0: &[V3], x: &[V3], out: &mut ElementFields) -> f64 {
        out.stress_principal.clear();
        out.strain_principal.clear();
        out.state.clear();
        let mut smax = 0.0f64;
        for (el, s) in self.elements.iter().zip(&self.slots) {
            let [a, b, c] = el.nodes.map(|v| v as usize);
            let u = [sub(x[a], x0[a]), sub(x[b], x0[b]), sub(x[c], x0[c])];
            let sp = el.cauchy_principal(u, s.stress);
            smax = smax.max(sp[0]);
            out.stress_principal.push(sp);
            out.strain_principal.push(s.strain);
            out.state.push(s.state);
        }
        smax
    }

    /// Largest major principal 2nd PK stress, from the force pass (no extra work; equals the
    /// Cauchy value of the output field to O(strain)).
    fn stress_max(&self) -> f64 {
        self.slots.iter().map(|s| s.sigma1).fold(0.0f64, f64::max)
    }

    fn elements(&self) -> usize {
        self.elements.len()
    }
}
