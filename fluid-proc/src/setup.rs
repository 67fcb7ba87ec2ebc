//! The fluid participant's part of the scene, built by the coupler from the scene file and sent
//! as bincode bytes. Every physics option of docs/physics.md ("Gas", "Tank walls") is a field here, so that the `paper`
//! configuration and the improved ones can be compared run against run.

use protocol::geometry::{Aabb, TriMesh};
use serde::{Deserialize, Serialize};

/// Ideal gas p = (κ − 1) ρ e, T = p / (ρ R).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gas {
    /// Ratio of specific heats κ (> 1).
    pub kappa: f64,
    /// Specific gas constant R [J/(kg K)].
    pub gas_constant: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum KernelKind {
    /// Cubic B-spline M4, support 2h (the paper).
    CubicSpline,
    /// Wendland C2, support 2h (pairing-stable).
    WendlandC2,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SmoothingLength {
    /// Fixed h [m] for every particle (the paper).
    Fixed { h: f64 },
    /// h_i = η (m_i/ρ_i)^(1/d), with grad-h terms; density by summation is implied.
    Variable { eta: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DensityMode {
    /// dρ/dt by the continuity equation (the paper).
    Continuity,
    /// ρ_i = Σ_j m_j W_ij.
    Summation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Integrator {
    /// Classical 4th-order Runge–Kutta (the paper).
    Rk4,
    /// Kick–drift–kick leapfrog, one force evaluation per step.
    Leapfrog,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ViscositySwitch {
    /// Constant α.
    None,
    /// Balsara factor |∇·v| / (|∇·v| + |∇×v| + 0.0001 c/h).
    Balsara,
    /// Morris–Monaghan time-dependent α_i in [alpha_min, alpha], decay constant `decay` (≈0.1).
    MorrisMonaghan { alpha_min: f64, decay: f64 },
}

/// Monaghan artificial viscosity Π_ij with β = 2α by default. `alpha = 0` switches it off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Viscosity {
    pub alpha: f64,
    pub beta: f64,
    pub switch: ViscositySwitch,
    /// Artificial conductivity coefficient α_u (0 = off).
    pub conductivity: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MembraneBoundary {
    /// No treatment (the paper): one-sided kernel next to the film.
    None,
    /// Mirror (ghost) particles reflected across the membrane triangles each evaluation.
    Mirror,
}

/// How the pair sums weigh a neighbour (fixed h, continuity density).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Formulation {
    /// The paper's (docs/physics.md, "Gas"): dρ_i/dt = Σ m_j v_ij·∇W, a_i = −Σ m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij)∇W,
    /// de_i/dt = ½ Σ m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) v_ij·∇W. A neighbour counts by its mass, so
    /// a light particle beside heavy ones (gases of very different densities on one lattice)
    /// gets a density and energy rate too large by their mass ratio.
    #[default]
    Standard,
    /// Volume-weighted, for gases of very different densities on one lattice: dρ_i/dt =
    /// ρ_i Σ V_j v_ij·∇W with V_j = m_j/ρ_j (Colagrossi & Landrini 2003), and in the momentum
    /// equation Hu & Adams' (2006) (V_i² + V_j²) p̃_ij/(m_i m_j) in place of p_i/ρ_i² + p_j/ρ_j²,
    /// with the inter-particle pressure p̃_ij = (ρ_j p_i + ρ_i p_j)/(ρ_i + ρ_j); a pair's pressure
    /// work is shared as V_i² p_i : V_j² p_j, walls push with the particle's own pressure, and
    /// the step keeps the relative change of ρ and e within the Courant number. Equal particles
    /// get the standard terms; across a mass ratio the rates stay bounded and momentum and
    /// total energy are conserved pair by pair. Fixed h with continuity density, no Balsara
    /// switch, no conductivity.
    ///
    /// `volume_cap` (> 0, below 1 it binds from the start; `f64::INFINITY`: none; a scene allows
    /// 1 to inf) is a limiter: it bounds the volume a particle
    /// counts with in every sum, V = min(m/ρ, V_cap) with V_cap = volume_cap × the smallest
    /// initial particle volume (the lattice's, for gases on one lattice). With fixed h a heavy
    /// particle running ahead of its gas into a much lighter one expands far beyond what its
    /// kernel resolves (≈ 500 lattice volumes measured at 1000:1 with a support of ≈ 2h): its
    /// V² in the pressure term then shoots the light particles around it, and no sub-step
    /// resolves the rates. The cap is the same for both particles of a pair, so momentum and
    /// total energy stay conserved pair by pair. Its price: it binds wherever the gas has
    /// expanded past `volume_cap` lattice volumes, resolved or not (Sod's rarefaction on one
    /// lattice: L1 0.030 uncapped, 0.038 at 1.75).
    Multiphase { volume_cap: f64 },
}

/// The volume cap of the shipped `tube-gas` scene (× the smallest initial particle volume),
/// chosen from measurements (README, "Gas in the tube"): the paper scene's tube at 1000:1 runs
/// 10 000 steps with it (energy drift 0.9 %) and stops at step 208 without; at 2.5 the drift
/// over those steps is 1.6 %, at 2 one run in three stops.
pub const TUBE_GAS_VOLUME_CAP: f64 = 1.75;

impl Formulation {
    /// The multiphase formulation without a volume cap (the form verified against the exact
    /// Riemann solutions).
    pub fn multiphase() -> Formulation {
        Formulation::Multiphase {
            volume_cap: f64::INFINITY,
        }
    }

    /// Volume-weighted sums, capped or not.
    pub fn is_multiphase(&self) -> bool {
        matches!(self, Formulation::Multiphase { .. })
    }
}

/// Numerical scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scheme {
    pub kernel: KernelKind,
    pub smoothing: SmoothingLength,
    pub density: DensityMode,
    pub integrator: Integrator,
    pub viscosity: Viscosity,
    /// Solve the energy equation; false: isothermal (e held constant per particle).
    pub energy_equation: bool,
    /// Courant number for the CFL check (signal velocity) and sub-cycling.
    pub courant: f64,
    pub membrane_boundary: MembraneBoundary,
    /// Weighting of the pair sums (standard: the paper's).
    pub formulation: Formulation,
    /// Number of rayon threads for the physics (0: rayon's default; 1: serial). Results are
    /// identical for any value.
    pub threads: u32,
}

/// Initial state of one fluid particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleInit {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub mass: f64,
    pub density: f64,
    /// Specific internal energy e [J/kg].
    pub internal_energy: f64,
}

/// One fixed wall particle (docs/physics.md, "Tank walls"): it never moves; velocity and pressure are extrapolated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallParticle {
    pub position: [f64; 3],
    /// Unit normal of its wall, pointing into the fluid.
    pub normal: [f64; 3],
    /// 1 = the layer next to the fluid, 2, 3 further out.
    pub layer: u8,
    pub mass: f64,
    pub density: f64,
}

/// Everything the fluid participant needs to start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidSetup {
    pub scene: String,
    /// Spatial dimension 1, 2 or 3 (unused coordinates are 0).
    pub dim: u8,
    pub gas: Gas,
    pub scheme: Scheme,
    pub particles: Vec<ParticleInit>,
    pub walls: Vec<WallParticle>,
    /// Periodic box per axis (None on an axis: not periodic).
    pub periodic: [Option<(f64, f64)>; 3],
    /// Membrane topology for the membrane-side boundary treatment (positions follow each step).
    pub mesh: Option<TriMesh>,
    /// Indices of the tracked particles of the paper's figures.
    pub tracked: Vec<u32>,
    /// Coupling time step [s]; the fluid sub-cycles if its stable step is smaller.
    pub dt: f64,
    /// Sub-steps allowed per coupling step before refusing.
    pub max_substeps: u32,
    /// Optional bounding box limiting where particles may be (outside → unstable); None: none.
    pub domain: Option<Aabb>,
    /// The exact openings of the wall faces (the outlet): the wall guard lets a particle through
    /// a face only inside one of them. Empty: a face is open where its wall sites are missing.
    #[serde(default)]
    pub openings: Vec<crate::geometry::WallHole>,
}
