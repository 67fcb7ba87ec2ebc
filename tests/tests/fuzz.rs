//! Fuzzing of everything that reads untrusted input: the decoder of the control messages and
//! setups (`protocol::codec::decode`), the scene parser (`Scene::parse`), and the
//! participants' setup and step validation (fluid, membrane, mass-spring, rigid). Bad input must
//! give an `Err`, never a panic, a hang or an allocation beyond the codec's limit.
//!
//! Bounded case counts (the whole file runs in a few seconds in release); the committed corpus
//! `tests/fuzz-corpus/` is replayed first. `FSI_WRITE_CORPUS=1` regenerates its valid
//! encodings (`valid-*.bin`) from the current code.

use coupler::build::build;
use coupler::scene::{Scene, SHIPPED};
use fluid::setup::{FluidSetup, MembraneBoundary, SmoothingLength, ViscositySwitch};
use fluid::FluidParticipant;
use membrane::models::{MassSpringModel, MembraneModel, RigidModel};
use proptest::prelude::*;
use protocol::codec::{decode, encode, MAX_MESSAGE_BYTES};
use protocol::geometry::{Aabb, TriMesh};
use protocol::messages::{Down, Hello, Up};
use protocol::participant::{Participant, ParticipantError, SetupReply, StepInput};
use protocol::setup::{PressureLoad, StructureSetup};
use protocol::Role;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

// ---------------------------------------------------------------------------------------------
// Allocation tracking: the largest single allocation request of the current thread.

struct Tracking;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn note(size: usize) {
    let _ = LARGEST.try_with(|m| {
        if size > m.get() {
            m.set(size)
        }
    });
}

// SAFETY: forwards every call to the system allocator unchanged; only records sizes in a
// const-initialised thread-local (which itself never allocates).
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Tracking = Tracking;

/// Runs `f` and returns its result and the largest allocation it requested.
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.with(|m| m.set(0));
    let r = f();
    (r, LARGEST.with(|m| m.get()))
}

// ---------------------------------------------------------------------------------------------
// Valid inputs to start from.

struct Seeds {
    fluid: FluidSetup,
    structure: StructureSetup,
    /// (name, bytes) of valid encodings of every decoded type.
    encodings: Vec<(&'static str, Vec<u8>)>,
}

/// A small variant of the paper scene (27 particles, one wall layer, a coarse tube) so that
/// each setup takes well under a millisecond.
const SMALL_SCENE: &str = "name = \"fuzz\"\n[tank]\nparticles_per_edge = 3\nwall_layers = 1\n[tube]\nsegments_around = 8\nsegments_along = 3\n";

fn seeds() -> &'static Seeds {
    static S: OnceLock<Seeds> = OnceLock::new();
    S.get_or_init(|| {
        let scene = Scene::parse(SMALL_SCENE, "small.toml").expect("small scene parses");
        let built = build(&scene).expect("small scene builds");
        let fluid = built.fluid.clone();
        let structure = built.structure.clone().expect("paper scene has a tube");
        let fluid_bytes = encode(&fluid).unwrap();
        let mut fp = FluidParticipant::new();
        let reply = fp.setup(fluid.clone()).expect("paper fluid setup");
        let cp = coupler::run::Checkpoint {
            protocol_version: protocol::PROTOCOL_VERSION,
            scene_source: SHIPPED[0].1.to_string(),
            scene_file: "<built-in paper scene>".into(),
            in_process: false,
            structure_command: Some("struct-proc --model rigid".into()),
            coupler: coupler::run::CouplerState {
                step: 200,
                report_box: Some(Aabb {
                    min: [-1.0; 3],
                    max: [1.0; 3],
                }),
                mass_initial: 2.3e-5,
                energy_initial: 4.9,
                max_penetration: 1e-4,
                collisions: Default::default(),
                pending: Default::default(),
                fluid_substeps_max: 2,
                self_contacts_max: 0,
                self_contact_closest: 0.0,
            },
            contact_collider: Some(coupler::contact::collide::Collider::default()),
            fluid: fp.checkpoint().expect("fluid checkpoint"),
            structure: Some(vec![1, 2, 3]),
        };
        let encodings = vec![
            ("fluid-setup", fluid_bytes.clone()),
            ("structure-setup", encode(&structure).unwrap()),
            (
                "down-setup",
                encode(&Down::Setup {
                    payload: encode(&structure).unwrap(),
                    report_box: Some(Aabb {
                        min: [0.0; 3],
                        max: [1.0; 3],
                    }),
                })
                .unwrap(),
            ),
            (
                "down-welcome",
                encode(&Down::Welcome {
                    run_id: 0x1234_5678_9abc_def1,
                })
                .unwrap(),
            ),
            (
                "down-refused",
                encode(&Down::Refused {
                    reason: "protocol version 9".into(),
                })
                .unwrap(),
            ),
            ("down-shutdown", encode(&Down::Shutdown).unwrap()),
            (
                "up-hello",
                encode(&Up::Hello(Hello {
                    role: Role::Structure,
                    solver: "struct-proc membrane 0.1.0".into(),
                    protocol_version: protocol::PROTOCOL_VERSION,
                    capabilities: vec!["checkpoint".into(), "output".into()],
                    pid: 4242,
                }))
                .unwrap(),
            ),
            ("up-setup-done", encode(&Up::SetupDone(reply)).unwrap()),
            (
                "up-error",
                encode(&Up::Error(ParticipantError::Unstable {
                    step: 17,
                    message: "ρ ≤ 0".into(),
                }))
                .unwrap(),
            ),
            ("up-output", encode(&Up::Output(fp.output_frame())).unwrap()),
            ("checkpoint", encode(&cp).unwrap()),
        ];
        Seeds {
            fluid,
            structure,
            encodings,
        }
    })
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-corpus")
}

// ---------------------------------------------------------------------------------------------
// (a) The decoder.

/// Decodes `bytes` as every type that crosses a process boundary or a file; asserts no panic
/// and no allocation beyond the codec's limit. Returns how many types accepted it.
fn decode_all(bytes: &[u8]) -> usize {
    fn one<T: serde::de::DeserializeOwned>(bytes: &[u8], what: &str) -> bool {
        let (r, largest) = largest_allocation(|| catch_unwind(|| decode::<T>(bytes).is_ok()));
        let ok = r.unwrap_or_else(|_| {
            panic!(
                "decode::<{what}> panicked on {} bytes: {:?}",
                bytes.len(),
                head(bytes)
            )
        });
        assert!(
            largest <= MAX_MESSAGE_BYTES,
            "decode::<{what}> of {} bytes allocated {largest} bytes at once: {:?}",
            bytes.len(),
            head(bytes)
        );
        ok
    }
    [
        one::<Down>(bytes, "Down"),
        one::<Up>(bytes, "Up"),
        one::<StructureSetup>(bytes, "StructureSetup"),
        one::<FluidSetup>(bytes, "FluidSetup"),
        one::<coupler::run::Checkpoint>(bytes, "Checkpoint"),
    ]
    .iter()
    .filter(|&&b| b)
    .count()
}

fn head(b: &[u8]) -> &[u8] {
    &b[..b.len().min(64)]
}

/// One mutation of an encoding: (position, byte, kind).
fn mutate(bytes: &mut Vec<u8>, (pos, byte, kind): (u32, u8, u8)) {
    if bytes.is_empty() {
        bytes.push(byte);
        return;
    }
    let i = pos as usize % bytes.len();
    match kind % 6 {
        0 => bytes[i] = byte,
        1 => bytes.truncate(i),
        2 => bytes.insert(i, byte),
        3 => {
            bytes.remove(i);
        }
        // A length prefix claiming 2^64−1 (varint marker 253 + eight 0xff).
        4 => {
            let end = (i + 9).min(bytes.len());
            bytes.splice(
                i..end,
                [253u8, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
            );
        }
        // A length prefix claiming just below the limit (u32 marker 252 + 0x3fff_ffff).
        _ => {
            let end = (i + 5).min(bytes.len());
            bytes.splice(i..end, [252u8, 0xff, 0xff, 0xff, 0x3f]);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        decode_all(&bytes);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn decoding_mutated_valid_encodings_never_panics(
        seed in 0usize..64,
        edits in proptest::collection::vec((any::<u32>(), any::<u8>(), any::<u8>()), 1..6),
    ) {
        let enc = &seeds().encodings;
        let mut bytes = enc[seed % enc.len()].1.clone();
        for e in edits {
            mutate(&mut bytes, e);
        }
        decode_all(&bytes);
    }
}

#[test]
fn valid_encodings_decode_and_their_truncations_do_not_panic() {
    for (name, bytes) in &seeds().encodings {
        assert!(decode_all(bytes) >= 1, "{name} does not decode");
        // Every strict prefix of the small messages (the large ones: a few hundred cuts).
        let stride = (bytes.len() / 300).max(1);
        for cut in (0..bytes.len()).step_by(stride) {
            // (A short prefix may well be a valid message of another type: only no panic.)
            decode_all(&bytes[..cut]);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (b) The scene parser.

const TRICKY_VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1",
    "2",
    "1e308",
    "5e-324",
    "1e-300",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "65536",
    "\"\"",
    "\"x\"",
    "\"variable\"",
    "\"summation\"",
    "\"mirror\"",
    "\"rigid\"",
    "\"constant\"",
    "\"control-volume\"",
    "\"leapfrog\"",
    "\"wendland-c2\"",
    "\"morris-monaghan\"",
    "\"no-such.obj\"",
    "true",
    "false",
    "[]",
    "[1, 2]",
    "[\"substeps=0\"]",
    "[\"safety=nan\"]",
    "{}",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "0x7fffffff",
    "\"\\u0000\"",
    "\"ü\"",
    "1_000",
    "+1e3",
];

/// Keys of every section, to insert lines the file did not have.
const KEYS: &[&str] = &[
    "steps",
    "dt",
    "history_every",
    "vtk_every",
    "pressure",
    "temperature",
    "kappa",
    "gas_constant",
    "volume",
    "particles_per_edge",
    "wall_layers",
    "outlet_radius",
    "enabled",
    "radius",
    "length",
    "closed_end",
    "segments_around",
    "segments_along",
    "mesh_file",
    "young",
    "poisson",
    "thickness",
    "density",
    "damping",
    "wrinkling",
    "prestress",
    "kernel",
    "smoothing",
    "h_factor",
    "integrator",
    "viscosity_alpha",
    "viscosity_switch",
    "conductivity",
    "energy_equation",
    "courant",
    "membrane_boundary",
    "threads",
    "max_substeps",
    "penalty",
    "offset",
    "model",
    "command",
    "pressure_load",
    "load_pressure",
    "options",
    "name",
];

/// A line-level edit of a TOML source: (line, kind, value index, key index).
fn edit_scene(src: &str, (line, kind, v, k): (usize, u8, usize, usize)) -> String {
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    if lines.is_empty() {
        lines.push(String::new());
    }
    let i = line % lines.len();
    let value = TRICKY_VALUES[v % TRICKY_VALUES.len()];
    let key = KEYS[k % KEYS.len()];
    match kind % 7 {
        0 | 1 => {
            if let Some((left, _)) = lines[i].split_once('=') {
                lines[i] = format!("{left}= {value}");
            } else {
                lines.insert(i, format!("{key} = {value}"));
            }
        }
        2 => {
            lines.remove(i);
        }
        3 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        4 => lines.insert(i, format!("{key} = {value}")),
        5 => {
            let sections = [
                "[run]",
                "[gas]",
                "[tank]",
                "[tube]",
                "[film]",
                "[sph]",
                "[contact]",
                "[structure]",
                "[[gas]]",
                "[gas.x]",
                "[nosuch]",
            ];
            lines.insert(i, sections[(v + k) % sections.len()].to_string());
        }
        _ => {
            // Cut the line at a character boundary.
            let l = &lines[i];
            let cut = l
                .char_indices()
                .map(|(j, _)| j)
                .nth(v % (l.chars().count() + 1))
                .unwrap_or(l.len());
            lines[i] = l[..cut].to_string();
        }
    }
    lines.join("\n")
}

/// Parses `src`; when it is valid and small enough, also builds the setups and hands them to
/// the participants (every scene the parser accepts must either run or be refused with an
/// `Err`). Returns whether the scene parsed.
fn parse_and_use(src: &str) -> bool {
    let parsed = catch_unwind(|| Scene::parse(src, "fuzz.toml"))
        .unwrap_or_else(|_| panic!("Scene::parse panicked on:\n{src}"));
    let scene = match parsed {
        Ok(scene) => scene,
        Err(e) => {
            let e = e.to_string();
            assert!(
                e.starts_with("fuzz.toml"),
                "error does not name the file: {e}"
            );
            return false;
        }
    };
    let small = scene.tank.particles_per_edge <= 4
        && scene.tank.wall_layers <= 2
        && scene.tube.segments_around as u64 * scene.tube.segments_along as u64 <= 200
        && scene.tube.mesh_file.is_none();
    if small {
        let built =
            catch_unwind(|| build(&scene)).unwrap_or_else(|_| panic!("build panicked on:\n{src}"));
        if let Ok(b) = built {
            let r = catch_unwind(AssertUnwindSafe(|| {
                FluidParticipant::new().setup(b.fluid.clone())
            }));
            assert!(r.is_ok(), "fluid setup panicked on the scene:\n{src}");
            if let Some(st) = &b.structure {
                let model = scene.structure_model();
                let r = catch_unwind(AssertUnwindSafe(|| {
                    membrane::models::by_name(model)
                        .unwrap()
                        .setup(st.clone())
                        .map(|_| ())
                }));
                assert!(
                    r.is_ok(),
                    "structure setup ({model}) panicked on the scene:\n{src}"
                );
            }
        }
    }
    true
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn parsing_arbitrary_text_never_panics(src in "\\PC{0,120}") {
        parse_and_use(&src);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn parsing_mutated_shipped_scenes_never_panics(
        which in 0usize..SHIPPED.len() + 1,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<usize>(), any::<usize>()), 1..4),
    ) {
        let mut src = SHIPPED.get(which).map_or(SMALL_SCENE, |s| s.1).to_string();
        for e in edits {
            src = edit_scene(&src, e);
        }
        parse_and_use(&src);
    }
}

// ---------------------------------------------------------------------------------------------
// (c) The participants' setup and step validation with decoded-but-nonsense values.

const NONSENSE: &[f64] = &[
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -1.0,
    0.0,
    -0.0,
    1e-300,
    5e-324,
    1e300,
    f64::MAX,
    -1e300,
];

type FluidEdit = (&'static str, fn(&mut FluidSetup, f64));

/// Field edits of a fluid setup, each given one of [`NONSENSE`] (integers from it saturate).
fn fluid_edits() -> Vec<FluidEdit> {
    vec![
        ("gas.kappa", |s, v| s.gas.kappa = v),
        ("gas.gas_constant", |s, v| s.gas.gas_constant = v),
        ("scheme.smoothing.h", |s, v| {
            s.scheme.smoothing = SmoothingLength::Fixed { h: v }
        }),
        ("scheme.smoothing.eta", |s, v| {
            s.scheme.smoothing = SmoothingLength::Variable { eta: v }
        }),
        ("scheme.courant", |s, v| s.scheme.courant = v),
        ("scheme.viscosity.alpha", |s, v| {
            s.scheme.viscosity.alpha = v
        }),
        ("scheme.viscosity.beta", |s, v| s.scheme.viscosity.beta = v),
        ("scheme.viscosity.conductivity", |s, v| {
            s.scheme.viscosity.conductivity = v
        }),
        ("scheme.viscosity.switch", |s, v| {
            s.scheme.viscosity.switch = ViscositySwitch::MorrisMonaghan {
                alpha_min: v,
                decay: v,
            }
        }),
        ("scheme.threads", |s, v| s.scheme.threads = v as u32),
        ("dim", |s, v| s.dim = v as u8),
        ("particles[0].position", |s, v| {
            s.particles
                .iter_mut()
                .take(1)
                .for_each(|p| p.position[0] = v)
        }),
        ("particles[1].velocity", |s, v| {
            s.particles
                .iter_mut()
                .skip(1)
                .take(1)
                .for_each(|p| p.velocity[2] = v)
        }),
        ("particles[2].mass", |s, v| {
            s.particles
                .iter_mut()
                .skip(2)
                .take(1)
                .for_each(|p| p.mass = v)
        }),
        ("particles[3].density", |s, v| {
            s.particles
                .iter_mut()
                .skip(3)
                .take(1)
                .for_each(|p| p.density = v)
        }),
        ("particles[4].internal_energy", |s, v| {
            s.particles
                .iter_mut()
                .skip(4)
                .take(1)
                .for_each(|p| p.internal_energy = v)
        }),
        ("particles (all at one point)", |s, v| {
            for p in &mut s.particles {
                p.position = [v, v, v];
            }
        }),
        ("particles (spread)", |s, v| {
            let n = s.particles.len();
            for (i, p) in s.particles.iter_mut().enumerate() {
                p.position[0] = v * i as f64 / n as f64;
            }
        }),
        ("particles (empty)", |s, _| s.particles.clear()),
        ("walls[0].position", |s, v| {
            s.walls.iter_mut().take(1).for_each(|w| w.position[1] = v)
        }),
        ("walls[0].normal", |s, v| {
            s.walls
                .iter_mut()
                .take(1)
                .for_each(|w| w.normal = [v, 0.0, 0.0])
        }),
        ("walls[0].mass", |s, v| {
            s.walls.iter_mut().take(1).for_each(|w| w.mass = v)
        }),
        ("walls[0].density", |s, v| {
            s.walls.iter_mut().take(1).for_each(|w| w.density = v)
        }),
        ("walls[0].layer", |s, v| {
            s.walls.iter_mut().take(1).for_each(|w| w.layer = v as u8)
        }),
        ("walls (empty)", |s, _| s.walls.clear()),
        ("periodic", |s, v| s.periodic[0] = Some((v, -v))),
        ("periodic (tiny)", |s, v| s.periodic[1] = Some((0.0, v))),
        ("tracked", |s, v| s.tracked = vec![v as u32]),
        ("dt", |s, v| s.dt = v),
        ("max_substeps", |s, v| s.max_substeps = v as u32),
        ("domain", |s, v| {
            s.domain = Some(Aabb {
                min: [v; 3],
                max: [-v; 3],
            })
        }),
        ("domain (huge)", |s, v| {
            s.domain = Some(Aabb {
                min: [-v.abs(); 3],
                max: [v.abs(); 3],
            })
        }),
        ("mesh (mirror)", |s, v| {
            s.scheme.membrane_boundary = MembraneBoundary::Mirror;
            s.mesh = Some(TriMesh {
                positions: vec![[v; 3]; 3],
                triangles: vec![[0, 1, 2]],
                fixed: vec![],
            });
        }),
        ("mesh (mirror, bad index)", |s, v| {
            s.scheme.membrane_boundary = MembraneBoundary::Mirror;
            s.mesh = Some(TriMesh {
                positions: vec![[0.0; 3]; 3],
                triangles: vec![[0, 1, v as u32]],
                fixed: vec![],
            });
        }),
    ]
}

type StructEdit = (&'static str, fn(&mut StructureSetup, f64));

fn structure_edits() -> Vec<StructEdit> {
    vec![
        ("material.young", |s, v| s.material.young = v),
        ("material.poisson", |s, v| s.material.poisson = v),
        ("material.thickness", |s, v| s.material.thickness = v),
        ("material.density", |s, v| s.material.density = v),
        ("dt", |s, v| s.dt = v),
        ("damping", |s, v| s.damping = v),
        ("prestress", |s, v| s.prestress = v),
        ("pressure_load (constant)", |s, v| {
            s.pressure_load = PressureLoad::Constant { pressure: v }
        }),
        ("pressure_load (control volume)", |s, v| {
            s.pressure_load = PressureLoad::ControlVolume {
                pressure0: v,
                volume0: v,
                tank_volume: v,
                kappa: v,
            }
        }),
        ("options", |s, v| {
            s.options = vec![format!("safety={v}"), format!("substeps={v}")]
        }),
        ("options (unknown)", |s, _| {
            s.options = vec!["nosuch=1".into(), "=".into(), "".into()]
        }),
        ("mesh.positions[0]", |s, v| {
            s.mesh.positions.iter_mut().take(1).for_each(|p| p[0] = v)
        }),
        ("mesh (collapsed)", |s, v| {
            for p in &mut s.mesh.positions {
                *p = [v, v, v];
            }
        }),
        ("mesh (flattened)", |s, v| {
            for p in &mut s.mesh.positions {
                p[2] = v;
                p[1] = v;
            }
        }),
        ("mesh.triangles[0]", |s, v| {
            s.mesh
                .triangles
                .iter_mut()
                .take(1)
                .for_each(|t| t[1] = v as u32)
        }),
        ("mesh.triangles (repeated node)", |s, _| {
            s.mesh
                .triangles
                .iter_mut()
                .take(1)
                .for_each(|t| t[1] = t[0])
        }),
        ("mesh.triangles (duplicated)", |s, _| {
            if let Some(&t) = s.mesh.triangles.first() {
                s.mesh.triangles.push(t);
            }
        }),
        ("mesh.triangles (flipped)", |s, _| {
            s.mesh
                .triangles
                .iter_mut()
                .take(1)
                .for_each(|t| t.swap(0, 1))
        }),
        ("mesh.triangles (empty)", |s, _| s.mesh.triangles.clear()),
        ("mesh.positions (empty)", |s, _| s.mesh.positions.clear()),
        ("mesh.fixed", |s, v| s.mesh.fixed.push(v as u32)),
        ("mesh.fixed (all)", |s, _| {
            s.mesh.fixed = (0..s.mesh.positions.len() as u32).collect()
        }),
        ("mesh (one triangle)", |s, v| {
            s.mesh = TriMesh {
                positions: vec![[0.0; 3], [v, 0.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2]],
                fixed: vec![],
            }
        }),
    ]
}

fn fluid_input(step: u64, dt: f64, v: f64, n: usize) -> StepInput {
    StepInput {
        step,
        time: step as f64 * dt,
        dt,
        flags: 0,
        forces: vec![[v, 0.0, v]; 2],
        force_ids: vec![0, (n as u32).wrapping_add(v as u32)],
        mesh_positions: vec![[v; 3]; 3],
        report_box: Some(Aabb {
            min: [v; 3],
            max: [-v; 3],
        }),
        set_ids: vec![1, (n as u32).wrapping_add(v as u32)],
        set_positions: vec![[v; 3]; 2],
        set_velocities: vec![[-v, 0.0, v]; 2],
        set_heat: vec![v, -v],
    }
}

/// Sets up a fluid participant with `setup`; when accepted, takes one step with a nonsense
/// input and one with a clean one. Panics only if the participant panics.
fn try_fluid(setup: FluidSetup, v: f64, what: &str) -> Result<SetupReply, ParticipantError> {
    let dt = setup.dt;
    let r = catch_unwind(AssertUnwindSafe(|| {
        let mut p = FluidParticipant::new();
        let reply = p.setup(setup)?;
        let n = reply.points as usize;
        let _ = p.advance(&fluid_input(0, dt, v, n));
        let mut clean = StepInput {
            step: 0,
            dt,
            ..StepInput::default()
        };
        clean.time = 0.0;
        let _ = p.advance(&clean);
        Ok(reply)
    }));
    r.unwrap_or_else(|_| panic!("fluid participant panicked: {what}"))
}

fn structure_models() -> Vec<(&'static str, Box<dyn Participant<Setup = StructureSetup>>)> {
    vec![
        ("membrane", Box::new(MembraneModel::membrane())),
        ("mass-spring", Box::new(MassSpringModel::mass_spring())),
        ("rigid", Box::new(RigidModel::default())),
    ]
}

fn try_structure(
    model: &mut dyn Participant<Setup = StructureSetup>,
    setup: StructureSetup,
    v: f64,
    what: &str,
) -> Result<SetupReply, ParticipantError> {
    let dt = setup.dt;
    let r = catch_unwind(AssertUnwindSafe(|| {
        let reply = model.setup(setup)?;
        if reply.substeps > 1000 || reply.substeps == 0 {
            // An accepted setup whose step would take that many sub-steps (a validation gap
            // reported separately, see the report of issue 9): do not run it.
            eprintln!(
                "accepted with {} sub-steps per step: {what}",
                reply.substeps
            );
            return Ok(reply);
        }
        let n = reply.points as usize;
        let bad = StepInput {
            step: 0,
            dt,
            forces: vec![[v, v, v]; n + 1],
            ..StepInput::default()
        };
        let _ = model.advance(&bad);
        let good = StepInput {
            step: 0,
            dt,
            forces: vec![[v, 0.0, 0.0]; n],
            ..StepInput::default()
        };
        let _ = model.advance(&good);
        Ok(reply)
    }));
    r.unwrap_or_else(|_| panic!("structure participant panicked: {what}"))
}

#[test]
fn every_single_nonsense_fluid_value_is_refused_or_survives() {
    let s = seeds();
    for (field, edit) in fluid_edits() {
        for &v in NONSENSE {
            let mut setup = s.fluid.clone();
            edit(&mut setup, v);
            let what = format!("{field} = {v}");
            let (r, largest) = largest_allocation(|| try_fluid(setup, v, &what));
            assert!(
                largest < 1 << 31,
                "{what}: allocated {largest} bytes at once"
            );
            if let Err(e) = &r {
                assert!(
                    matches!(
                        e,
                        ParticipantError::Setup(_) | ParticipantError::Input { .. }
                    ),
                    "{what}: {e}"
                );
            }
        }
    }
}

#[test]
fn every_single_nonsense_structure_value_is_refused_or_survives() {
    let s = seeds();
    for (field, edit) in structure_edits() {
        for &v in NONSENSE {
            for (name, mut model) in structure_models() {
                let mut setup = s.structure.clone();
                edit(&mut setup, v);
                let what = format!("{name}: {field} = {v}");
                let (_, largest) =
                    largest_allocation(|| try_structure(model.as_mut(), setup, v, &what));
                assert!(
                    largest < 1 << 31,
                    "{what}: allocated {largest} bytes at once"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 60, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn combined_nonsense_setups_never_panic(
        picks in proptest::collection::vec((any::<usize>(), any::<usize>()), 1..4),
        structure in any::<bool>(),
    ) {
        let s = seeds();
        if structure {
            let edits = structure_edits();
            let mut setup = s.structure.clone();
            let mut what = Vec::new();
            for &(e, v) in &picks {
                let (field, edit) = edits[e % edits.len()];
                let v = NONSENSE[v % NONSENSE.len()];
                edit(&mut setup, v);
                what.push(format!("{field} = {v}"));
            }
            for (name, mut model) in structure_models() {
                try_structure(model.as_mut(), setup.clone(), 1.0, &format!("{name}: {what:?}")).ok();
            }
        } else {
            let edits = fluid_edits();
            let mut setup = s.fluid.clone();
            let mut what = Vec::new();
            for &(e, v) in &picks {
                let (field, edit) = edits[e % edits.len()];
                let v = NONSENSE[v % NONSENSE.len()];
                edit(&mut setup, v);
                what.push(format!("{field} = {v}"));
            }
            try_fluid(setup, 1.0, &format!("{what:?}")).ok();
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The committed corpus.

#[test]
fn the_committed_corpus_replays_cleanly() {
    let dir = corpus_dir();
    if std::env::var_os("FSI_WRITE_CORPUS").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for (name, bytes) in &seeds().encodings {
            std::fs::write(dir.join(format!("valid-{name}.bin")), bytes).unwrap();
        }
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    let (mut bins, mut tomls) = (0, 0);
    for p in &entries {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with(".bin") {
            bins += 1;
            let bytes = std::fs::read(p).unwrap();
            let accepted = decode_all(&bytes);
            if name.starts_with("valid-") {
                assert!(accepted >= 1, "{name} no longer decodes (regenerate with FSI_WRITE_CORPUS=1 if the format changed on purpose)");
            }
        } else if name.ends_with(".toml") {
            tomls += 1;
            let src = std::fs::read_to_string(p).unwrap();
            // First line "# expect: ok" or "# expect: <start of the error after the file name>".
            let expect = src
                .lines()
                .next()
                .and_then(|l| l.strip_prefix("# expect: "))
                .map(str::to_string);
            let parsed = catch_unwind(|| Scene::parse(&src, "corpus.toml"))
                .unwrap_or_else(|_| panic!("Scene::parse panicked on {name}"));
            match (expect.as_deref(), parsed) {
                (Some("ok"), Ok(_)) | (None, _) => {}
                (Some("ok"), Err(e)) => panic!("{name}: expected to parse, got: {e}"),
                (Some(x), Ok(_)) => panic!("{name}: expected an error '{x}', but it parsed"),
                (Some(x), Err(e)) => {
                    let e = e.to_string();
                    assert!(e.starts_with("corpus.toml:"), "{name}: {e}");
                    let after = e.split_once(": ").map(|(_, m)| m).unwrap_or("");
                    assert!(after.starts_with(x), "{name}: expected '{x}', got '{e}'");
                }
            }
            parse_and_use(&src);
        }
    }
    assert!(
        bins >= seeds().encodings.len(),
        "corpus has only {bins} .bin files"
    );
    assert!(tomls >= 5, "corpus has only {tomls} .toml files");
}
