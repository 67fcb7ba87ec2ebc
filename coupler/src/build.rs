//! From a scene to the participants' setups: the tank lattice and its wall particles, the tube
//! mesh glued on the outlet, the scheme options, and the closed-form estimates.

use crate::scene::{Derived, Scene};
use fluid::geometry::{box_walls, cubic_lattice, WallHole};
use fluid::setup::*;
use protocol::geometry::{Aabb, TriMesh};
use protocol::setup::{Material, PressureLoad, StructureSetup};

/// Everything built from a scene.
#[derive(Debug, Clone)]
pub struct Built {
    pub derived: Derived,
    pub fluid: FluidSetup,
    /// None when the scene has no tube (no structure process).
    pub structure: Option<StructureSetup>,
    /// The tank's inner box (gas domain part 1).
    pub tank: Aabb,
    /// Volume enclosed by the initial tube mesh, open end capped [m³].
    pub tube_volume: f64,
    /// Closed-form estimates after expansion [Pa].
    pub p_adiabatic: f64,
    pub p_isothermal: f64,
}

/// Tank geometry: a cube of edge a with its top face at z = 0, centred on the z axis;
/// the outlet (and the tube's open end) is centred at the origin.
pub fn tank_box(edge: f64) -> Aabb {
    Aabb {
        min: [-0.5 * edge, -0.5 * edge, -edge],
        max: [0.5 * edge, 0.5 * edge, 0.0],
    }
}

pub fn build(scene: &Scene) -> Result<Built, String> {
    let d = scene.derived();
    let tank = tank_box(d.edge);
    let n = scene.tank.particles_per_edge as usize;
    let positions = cubic_lattice(tank.min, [n, n, n], d.dx);
    let mut particles: Vec<ParticleInit> = positions
        .iter()
        .map(|&position| ParticleInit {
            position,
            velocity: [0.0; 3],
            mass: d.particle_mass,
            density: d.density,
            internal_energy: d.internal_energy,
        })
        .collect();
    let mesh = if scene.tube.enabled {
        Some(tube_mesh(scene)?)
    } else {
        None
    };
    let tube_volume = mesh.as_ref().map_or(0.0, |mesh| {
        let ring = ring_nodes(mesh);
        membrane::mesh::enclosed_volume(&mesh.positions, &mesh.triangles, Some(&ring)).abs()
    });
    let tube_gas = scene.tube.enabled && scene.tube.gas_pressure > 0.0;
    if tube_gas {
        let sites = tube_lattice(&tank, n, d.dx, scene.tube.radius, scene.tube.length);
        if sites.is_empty() {
            return Err(format!(
                "tube.gas_pressure = {} Pa: no site of the tank's lattice (dx = {:.4e} m) lies inside the tube at least dx/2 from its film (radius {} m, length {} m); raise tank.particles_per_edge or set tube.gas_pressure = 0",
                scene.tube.gas_pressure, d.dx, scene.tube.radius, scene.tube.length
            ));
        }
        // The tank's temperature, so the same internal energy per mass; the tube's gas mass
        // (its enclosed volume at the tube's pressure) shared equally among the sites.
        let density = scene.tube.gas_pressure / (scene.gas.gas_constant * scene.gas.temperature);
        let mass = density * tube_volume / sites.len() as f64;
        particles.extend(sites.into_iter().map(|position| ParticleInit {
            position,
            velocity: [0.0; 3],
            mass,
            density,
            internal_energy: d.internal_energy,
        }));
    }
    let holes = if scene.tube.enabled {
        vec![WallHole {
            axis: 2,
            positive_side: true,
            center: [0.0, 0.0],
            radius: scene.tank.outlet_radius,
            polygon: mesh.as_ref().map(outlet_polygon).unwrap_or_default(),
        }]
    } else {
        Vec::new()
    };
    let walls: Vec<WallParticle> =
        box_walls(tank.min, tank.max, d.dx, scene.tank.wall_layers, &holes)
            .into_iter()
            .map(|w| WallParticle {
                position: w.position,
                normal: w.normal,
                layer: w.layer,
                mass: d.particle_mass,
                density: d.density,
            })
            .collect();

    let s = &scene.sph;
    let scheme = Scheme {
        kernel: match s.kernel.as_str() {
            "wendland-c2" => KernelKind::WendlandC2,
            _ => KernelKind::CubicSpline,
        },
        smoothing: if s.smoothing == "variable" {
            SmoothingLength::Variable { eta: s.h_factor }
        } else {
            SmoothingLength::Fixed { h: d.h }
        },
        density: if s.density == "summation" {
            DensityMode::Summation
        } else {
            DensityMode::Continuity
        },
        integrator: if s.integrator == "leapfrog" {
            Integrator::Leapfrog
        } else {
            Integrator::Rk4
        },
        viscosity: Viscosity {
            alpha: s.viscosity_alpha,
            beta: 2.0 * s.viscosity_alpha,
            switch: match s.viscosity_switch.as_str() {
                "balsara" => ViscositySwitch::Balsara,
                "morris-monaghan" => ViscositySwitch::MorrisMonaghan {
                    alpha_min: 0.1 * s.viscosity_alpha,
                    decay: 0.1,
                },
                _ => ViscositySwitch::None,
            },
            conductivity: s.conductivity,
        },
        energy_equation: s.energy_equation,
        courant: s.courant,
        membrane_boundary: if s.membrane_boundary == "mirror" && mesh.is_some() {
            MembraneBoundary::Mirror
        } else {
            MembraneBoundary::None
        },
        formulation: if s.formulation == "multiphase" {
            Formulation::Multiphase {
                volume_cap: s.volume_cap,
            }
        } else {
            Formulation::Standard
        },
        threads: s.threads,
    };
    let tracked = tracked_particles(&positions, &tank);
    // Particles may be anywhere inside the tank or the tube's possible extent; well outside that
    // a particle has leaked through the film and the run is unstable.
    let mut domain = tank;
    if scene.tube.enabled {
        let r = scene.tube.radius;
        domain.include([-3.0 * r, -3.0 * r, 3.0 * scene.tube.length]);
        domain.include([3.0 * r, 3.0 * r, 0.0]);
    }
    let domain = domain.grown(d.edge);
    let fluid = FluidSetup {
        scene: scene.name.clone(),
        dim: 3,
        gas: Gas {
            kappa: scene.gas.kappa,
            gas_constant: scene.gas.gas_constant,
        },
        scheme,
        particles,
        walls,
        periodic: [None, None, None],
        mesh: if scheme.membrane_boundary == MembraneBoundary::Mirror {
            mesh.clone()
        } else {
            None
        },
        tracked,
        dt: scene.run.dt,
        max_substeps: s.max_substeps,
        domain: Some(domain),
        openings: holes.clone(),
    };
    let v0 = scene.tank.volume;
    let structure = match mesh {
        Some(mesh) => {
            let f = &scene.film;
            let load = match scene.structure.pressure_load.as_deref() {
                Some("constant") => PressureLoad::Constant {
                    pressure: scene.structure.load_pressure.unwrap_or(0.0),
                },
                Some("control-volume") => PressureLoad::ControlVolume {
                    pressure0: scene.gas.pressure,
                    volume0: v0,
                    tank_volume: v0,
                    kappa: scene.gas.kappa,
                },
                _ => PressureLoad::None,
            };
            let setup = StructureSetup {
                scene: scene.name.clone(),
                mesh,
                material: Material {
                    young: f.young,
                    poisson: f.poisson,
                    thickness: f.thickness,
                    density: f.density,
                },
                dt: scene.run.dt,
                damping: f.damping,
                prestress: f.prestress,
                pressure_load: load,
                wrinkling: f.wrinkling,
                options: structure_options(scene),
            };
            Some(setup)
        }
        None => None,
    };
    let (p_adiabatic, p_isothermal) = estimates(
        scene.gas.pressure,
        v0,
        if tube_gas {
            scene.tube.gas_pressure
        } else {
            0.0
        },
        tube_volume,
        scene.gas.kappa,
    );
    Ok(Built {
        derived: d,
        fluid,
        structure,
        tank,
        tube_volume,
        p_adiabatic,
        p_isothermal,
    })
}

/// Closed-form pressures after the tank's gas (p0, v0) has filled the tube (p1, v1) [Pa]:
/// - adiabatic: both gases change reversibly until their pressures are equal,
///   p0 (v0/v0')^κ = p1 (v1/v1')^κ = p with v0' + v1' = v0 + v1, so
///   p = ((p0^(1/κ) v0 + p1^(1/κ) v1)/(v0 + v1))^κ;
/// - isothermal (the equilibrium of a free expansion, docs/physics.md, "The reference scene"): p = (p0 v0 + p1 v1)/(v0 + v1).
///
/// An evacuated tube (p1 = 0) gives p0 (v0/(v0 + v1))^κ and p0 v0/(v0 + v1).
pub fn estimates(p0: f64, v0: f64, p1: f64, v1: f64, kappa: f64) -> (f64, f64) {
    estimates_at(p0, v0, p1, v1, v0 + v1, kappa)
}

/// The same estimates when the gases end up in the volume `v` (the tank and the tube as it is
/// then, which the film's motion changes): v in place of v0 + v1 in both.
pub fn estimates_at(p0: f64, v0: f64, p1: f64, v1: f64, v: f64, kappa: f64) -> (f64, f64) {
    if p1 == 0.0 {
        let ratio = v0 / v;
        return (p0 * ratio.powf(kappa), p0 * ratio);
    }
    let k = 1.0 / kappa;
    (
        ((p0.powf(k) * v0 + p1.powf(k) * v1) / v).powf(kappa),
        (p0 * v0 + p1 * v1) / v,
    )
}

/// The tank's lattice continued through the outlet into the tube (axis z, open end at z = 0):
/// the sites at least dx/2 from the cylinder wall and from the far end, in lattice order.
fn tube_lattice(tank: &Aabb, n: usize, dx: f64, radius: f64, length: f64) -> Vec<[f64; 3]> {
    let layers = (length / dx).floor() as usize + 1;
    let reach = radius - 0.5 * dx;
    cubic_lattice([tank.min[0], tank.min[1], 0.0], [n, n, layers], dx)
        .into_iter()
        .filter(|p| {
            reach > 0.0 && p[0] * p[0] + p[1] * p[1] <= reach * reach && p[2] <= length - 0.5 * dx
        })
        .collect()
}

/// The tube mesh: generated from the scene, or read from `tube.mesh_file`.
pub fn tube_mesh(scene: &Scene) -> Result<TriMesh, String> {
    let t = &scene.tube;
    if let Some(path) = &t.mesh_file {
        let p = std::path::Path::new(path);
        let mesh = match p.extension().and_then(|e| e.to_str()) {
            Some("msh") => membrane::mesh::read_msh(p).map_err(|e| e.to_string()),
            Some("obj") => membrane::mesh::read_obj(p).map_err(|e| e.to_string()),
            _ => Err(format!(
                "tube.mesh_file '{path}': unknown mesh format; allowed: .msh (Gmsh), .obj (Wavefront)"
            )),
        }?;
        mesh.validate()
            .map_err(|e| format!("tube.mesh_file '{path}': {e}"))?;
        return Ok(mesh);
    }
    Ok(membrane::mesh::tube(
        t.radius,
        t.length,
        t.segments_around,
        t.segments_along,
        t.closed_end,
        [0.0, 0.0, 0.0],
    ))
}

/// The opening the film's ring leaves in the tank's top face (z = 0): its nodes in order of
/// angle about their centroid, in (x, y); empty when the ring is not in that plane (the circle
/// of the outlet then stands for it).
fn outlet_polygon(mesh: &TriMesh) -> Vec<[f64; 2]> {
    let ring = ring_nodes(mesh);
    let pts: Vec<[f64; 3]> = ring.iter().map(|&i| mesh.positions[i as usize]).collect();
    let scale = pts
        .iter()
        .fold(0.0f64, |a, p| a.max(p[0].abs()).max(p[1].abs()));
    if pts.len() < 3 || pts.iter().any(|p| p[2].abs() > 1e-9 * scale.max(1e-300)) {
        return Vec::new();
    }
    let n = pts.len() as f64;
    let c = pts
        .iter()
        .fold([0.0; 2], |c, p| [c[0] + p[0] / n, c[1] + p[1] / n]);
    let mut v: Vec<(f64, [f64; 2])> = pts
        .iter()
        .map(|p| ((p[1] - c[1]).atan2(p[0] - c[0]), [p[0], p[1]]))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v.into_iter().map(|(_, p)| p).collect()
}

/// The fixed nodes (the ring glued to the outlet), in mesh order.
pub fn ring_nodes(mesh: &TriMesh) -> Vec<u32> {
    let mut ring = mesh.fixed.clone();
    ring.sort_unstable();
    ring.dedup();
    ring
}

/// The paper's figures follow a particle in the tank; we track the particle of the top layer
/// nearest the outlet axis (it leaves first) and report its pressure and number density.
fn tracked_particles(positions: &[[f64; 3]], tank: &Aabb) -> Vec<u32> {
    let top = positions
        .iter()
        .map(|p| p[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let mut best = 0usize;
    let mut best_d = f64::INFINITY;
    for (i, p) in positions.iter().enumerate() {
        if (p[2] - top).abs() > 1e-12 * (tank.max[2] - tank.min[2]) {
            continue;
        }
        let d = p[0] * p[0] + p[1] * p[1];
        if d < best_d - 1e-30 {
            best_d = d;
            best = i;
        }
    }
    vec![best as u32]
}

/// The structure model's options: the scene's `structure.options`, and `self_contact=` when
/// `film.self_contact` is set.
fn structure_options(scene: &Scene) -> Vec<String> {
    let mut o = scene.structure.options.clone();
    if scene.film.self_contact > 0.0 {
        o.push(format!("self_contact={:e}", scene.film.self_contact));
    }
    o
}
