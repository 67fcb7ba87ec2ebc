//! Contact search and penalty coupling between fluid particles and the membrane mesh (docs/physics.md, "Contact").
//!
//! A fluid particle S (the contactor) must not cross the membrane (the target). The search
//! ([`search`]) follows the paper's steps with two corrections that make it leak-proof and its
//! forces correct:
//! - *candidates*: the paper's "elements sharing the nearest node" misses the closest element
//!   when elements are large or elongated (a particle just behind the middle of a fan triangle
//!   closing a tube end is nearer to a node of the side wall; it leaked in our tests). The
//!   candidates are instead all elements whose box comes within the contact reach of S (uniform
//!   [`grid`] over element boxes, rebuilt every step), which provably contains the closest one;
//!   the reach is bounded per particle from its previous penetration and travel, so particles
//!   far on the gas side cost one cell lookup;
//! - *which sign counts as penetration* where S projects into no element (ridges, valleys, step
//!   4): not "some candidate has g < 0" (a particle deep on the gas side of one face is "behind"
//!   the plane of a distant face sharing the node and would be pulled), but the sign of
//!   (S − C)·n at the closest point C, with n the angle-weighted pseudo-normal of the closest
//!   feature (Bærentzen & Aanæs 2005), exact for a closed, consistently wound mesh;
//! - *which force* there: by default the exact gradient of the penalty energy ½ ε d² of the
//!   piecewise-flat surface (force ε d along S → C, reaction at C), equal to the face force on
//!   faces and continuous across edges and vertices; the paper's average of the element
//!   reactions is [`FallbackRule::PaperAverage`], kept for comparison.
//!
//! The collision response ([`collide`]) tests every particle's path over a step against the
//! moving triangles, continuously in time, and returns a particle that entered the film's back
//! to the gas side with an elastic impulse: no particle ends a step behind the film. With it the
//! penalty is a band on the gas side ([`ContactModel::Band`]), its sign never read from a
//! normal. [`domain`] gives the robust inside test of the closed gas domain (tank ∪ tube).

pub mod collide;
pub mod domain;
mod error;
pub mod grid;
pub mod penalty;
pub mod penalty_step;
pub mod rng;
pub mod search;
pub mod testmesh;
pub mod topology;
pub mod vec3;
pub mod verification;

pub use error::ContactError;
pub use search::ContactSearch;

/// How the reaction is formed when the closest point of the mesh is on an edge or a vertex
/// (S projects into none of the candidate elements, paper step 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackRule {
    /// Force ε (offset − s) along S → C (C the closest point, s the signed distance), reaction
    /// at C: the gradient of ½ ε (offset − s)², conservative and exact on every feature.
    ClosestFeature,
    /// The paper's rule: the average of the reactions ε (−g_e) ζ_e of the neighbour elements
    /// that S is behind (g_e < 0), ignoring the inside test. At an edge whose normals differ by
    /// an angle α this gives ε d cos²(α/2) instead of ε d (weaker on coarse meshes).
    PaperAverage,
}

/// Which penalty the search applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactModel {
    /// A band on the gas side: ε (δ − d) along S − C for a particle closer than δ = `offset`
    /// to the film (d the unsigned distance to the closest point C), with the collision
    /// response ([`collide`]) keeping every particle on the gas side.
    Band,
    /// The paper's signed gap g = s_d − offset below the film (step 4 by the closest feature's
    /// pseudo-normal), penetration resolved up to `max_depth`; no collision response.
    Paper,
}

/// Parameters of the penalty contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    pub model: ContactModel,
    /// Penalty constant ε [N/m] (paper: 7000). A stable explicit step needs dt ≪ 2 √(m/ε).
    pub penalty: f64,
    /// Band contact: the band δ [m] on the gas side within which the penalty acts. Paper
    /// contact: the surface offset (a particle radius); the gap is g = s − offset (paper: 0).
    pub offset: f64,
    /// Deepest penetration the search must still resolve [m]: candidate elements are looked
    /// for within `offset + max_depth` of a particle (less when its previous report bounds it);
    /// a particle farther behind the membrane is beyond reach (counted by the guard if it went
    /// through). A particle arriving at normal speed v penetrates v √(m/ε): choose at least
    /// twice the largest such depth (see [`ContactParams::depth_for`]).
    pub max_depth: f64,
    pub fallback: FallbackRule,
    /// Band contact: restitution r ∈ [0, 1] of the collision response (1: elastic; below, the
    /// kinetic energy the impact takes becomes the particle's heat).
    pub restitution: f64,
}

impl ContactParams {
    /// The paper's penalty (ε = 7000 N/m, no offset) with the given depth reach and the
    /// closest-feature fallback.
    pub fn paper(max_depth: f64) -> Self {
        ContactParams {
            model: ContactModel::Paper,
            penalty: 7000.0,
            offset: 0.0,
            max_depth,
            fallback: FallbackRule::ClosestFeature,
            restitution: 1.0,
        }
    }

    /// Suggested `max_depth`: twice the penetration v √(m/ε) of a particle of mass `mass`
    /// arriving at speed `v_max` (the amplitude of the penalty oscillation).
    pub fn depth_for(v_max: f64, mass: f64, penalty: f64) -> f64 {
        2.0 * v_max * (mass / penalty).sqrt()
    }

    /// Checks ranges; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), ContactError> {
        if !(self.penalty.is_finite() && self.penalty > 0.0) {
            return Err(ContactError::Parameter {
                name: "penalty",
                value: self.penalty,
                allowed: "finite, > 0 N/m",
            });
        }
        if !(self.offset.is_finite() && self.offset >= 0.0) {
            return Err(ContactError::Parameter {
                name: "offset",
                value: self.offset,
                allowed: "finite, >= 0 m",
            });
        }
        let paper = self.model == ContactModel::Paper;
        if !(self.max_depth.is_finite()
            && (self.max_depth > 0.0 || !paper && self.max_depth == 0.0))
        {
            return Err(ContactError::Parameter {
                name: "max_depth",
                value: self.max_depth,
                allowed: "finite, > 0 m (the band contact: ≥ 0, unused)",
            });
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(ContactError::Parameter {
                name: "restitution",
                value: self.restitution,
                allowed: "0 to 1",
            });
        }
        Ok(())
    }
}

/// Counters of one contact evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactStats {
    /// Particles under penalty force (g < 0).
    pub contacts: usize,
    /// Of those, the ones whose closest point is on an edge or vertex (paper step 4).
    pub fallback_contacts: usize,
    /// Largest −g over the contacts [m]: the band contact's deepest compression of the band,
    /// the paper contact's deepest penetration behind the film.
    pub max_penetration: f64,
    /// Σ ½ ε g² over the contacts [J].
    pub penalty_energy: f64,
}

/// Result of one contact evaluation, reused across steps (no allocation after warm-up).
#[derive(Debug, Clone, Default)]
pub struct ContactForces {
    /// Global ids of the particles under penalty force, in input order.
    pub particle_ids: Vec<u32>,
    /// Penalty force on each of them [N].
    pub particle_forces: Vec<[f64; 3]>,
    pub particle_energies: Vec<f64>,
    /// Reaction on every mesh node [N] (length = number of nodes).
    pub node_forces: Vec<[f64; 3]>,
    pub stats: ContactStats,
}
