//! The C ABI of the participant SDK: a structure solver written in C (or C++, Fortran, anything
//! that calls C) fills a [`FsiStructureCallbacks`] and calls [`fsi_structure_main`], which runs
//! the whole protocol with [`protocol::sdk::run_participant`], the Rust SDK: handshake, setup,
//! the step loop, requests, shutdown, error reporting, the coupler's death. The callbacks are the
//! methods of [`protocol::participant::Participant`]; the contract they follow is
//! `docs/structure-solver.md`.
//!
//! The header `include/fsi_participant.h` is generated from this file by cbindgen
//! (`cbindgen.toml`; `tests/header.rs` checks that the committed header is its output). The
//! example `examples/spring_net.c` is a complete solver.
//!
//! Memory: everything the SDK hands to a callback (setup, step input, report buffers) is owned
//! by the SDK and valid during that call only; a solver copies what it keeps. Every callback
//! runs on the thread that called [`fsi_structure_main`], one at a time.

use protocol::geometry::{Aabb, TriMesh};
use protocol::participant::{
    capability, Diagnostics, Field, OutputFrame, Participant, ParticipantError, SetupReply,
    StateReport, StepInput,
};
use protocol::sdk::{run_participant, ParticipantOptions, SdkError};
use protocol::setup::{PressureLoad, StructureSetup};
use protocol::Role;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// A callback succeeded.
pub const FSI_OK: i32 = 0;
/// The setup is not acceptable (`ParticipantError::Setup`).
pub const FSI_ERROR_SETUP: i32 = 1;
/// A stability guard stopped the integration (`ParticipantError::Unstable`).
pub const FSI_ERROR_UNSTABLE: i32 = 2;
/// The step input is inconsistent (`ParticipantError::Input`).
pub const FSI_ERROR_INPUT: i32 = 3;
/// Anything else (`ParticipantError::Other`); also any other non-zero value.
pub const FSI_ERROR_OTHER: i32 = 4;

/// `FsiPressureLoad::kind`: no pressure load (forces come only from the coupler).
pub const FSI_LOAD_NONE: u32 = 0;
/// `FsiPressureLoad::kind`: a constant follower pressure `pressure` [Pa] on the gas side.
pub const FSI_LOAD_CONSTANT: u32 = 1;
/// `FsiPressureLoad::kind`: the control-volume model, p V^κ = const (`pressure0`, `volume0`,
/// `tank_volume`, `kappa`).
pub const FSI_LOAD_CONTROL_VOLUME: u32 = 2;

/// `FsiStepInput::flags`: the last step of the run (informational; the physics must not
/// change with it).
pub const FSI_FLAG_FINAL: u32 = 2;

/// Bytes of [`FsiError::message`], the terminating NUL included.
pub const FSI_ERROR_MESSAGE_BYTES: usize = 1024;

/// Where a failing callback writes its reason: a NUL-terminated UTF-8 message naming the field
/// or quantity, the value and what was expected (`snprintf(e->message, sizeof e->message, …)`).
#[repr(C)]
pub struct FsiError {
    pub message: [c_char; 1024],
}

/// Film material (St. Venant–Kirchhoff plane stress).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FsiMaterial {
    /// Young's modulus E [Pa].
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// Thickness t [m].
    pub thickness: f64,
    /// Density ρ [kg/m³].
    pub density: f64,
}

/// The pressure load of the setup; the fields of other kinds are 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct FsiPressureLoad {
    /// `FSI_LOAD_NONE`, `FSI_LOAD_CONSTANT` or `FSI_LOAD_CONTROL_VOLUME`.
    pub kind: u32,
    /// Constant: pressure [Pa].
    pub pressure: f64,
    /// Control volume: initial pressure [Pa], initial volume [m³], tank volume [m³], κ.
    pub pressure0: f64,
    pub volume0: f64,
    pub tank_volume: f64,
    pub kappa: f64,
}

/// The structure's setup (`protocol::setup::StructureSetup`), valid during the setup callback.
#[repr(C)]
pub struct FsiStructureSetup {
    /// Scene name, NUL-terminated.
    pub scene: *const c_char,
    /// Number of mesh nodes N, and their undeformed positions: 3 N doubles, x y z per node [m].
    pub nodes: usize,
    pub positions: *const f64,
    /// Number of triangles T, and their nodes: 3 T indices, wound counter-clockwise seen from
    /// the gas side.
    pub triangles: usize,
    pub triangle_nodes: *const u32,
    /// Fixed nodes (the ring glued to the tank outlet): `fixed_count` indices.
    pub fixed_count: usize,
    pub fixed: *const u32,
    pub material: FsiMaterial,
    /// Coupling time step [s].
    pub dt: f64,
    /// Mass-proportional damping α [1/s] (force −α m v).
    pub damping: f64,
    /// Isotropic pre-tension [N/m].
    pub prestress: f64,
    pub pressure_load: FsiPressureLoad,
    /// Tension-only (wrinkle/slack) model.
    pub wrinkling: bool,
    /// Model options, `key=value` strings (reject unknown keys): `option_count` pointers.
    pub option_count: usize,
    pub options: *const *const c_char,
}

/// What the setup callback answers. The SDK fills the counts and the mesh (the one sent); the
/// callback sets the rest.
#[repr(C)]
pub struct FsiSetupReply {
    /// The solver's own stable step [s], finite and > 0 (preset NaN: the coupler refuses a
    /// reply that leaves it unset).
    pub stable_dt: f64,
    /// Sub-steps per coupling step it will take, ≥ 1 (preset 1).
    pub substeps: u32,
    /// Diagnostics of the initial state (preset zero; set at least `mass`).
    pub initial: Diagnostics,
}

/// Lines of the run plan (opaque; add with [`fsi_plan_add`]).
pub struct FsiPlan {
    lines: Vec<String>,
}

/// A coupling step's input, valid during the advance callback.
#[repr(C)]
pub struct FsiStepInput {
    /// Step n of [t_n, t_{n+1}), t_n, and the coupling step Δt [s].
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    /// `FSI_FLAG_FINAL` on the last step.
    pub flags: u32,
    /// Penalty forces [N], one per node in node order (3 × `nodes` doubles), to apply as one
    /// impulse at the start of the step: v ← v + F Δt / m (free nodes).
    pub nodes: usize,
    pub forces: *const f64,
}

/// The report the report callback fills: `step`, `time`, every node's position and velocity
/// (buffers of 3 × `nodes` doubles, owned by the SDK) and the diagnostics (preset zero).
#[repr(C)]
pub struct FsiReport {
    pub step: u64,
    pub time: f64,
    pub nodes: usize,
    pub positions: *mut f64,
    pub velocities: *mut f64,
    pub diagnostics: Diagnostics,
}

/// A growing byte buffer (opaque; append with [`fsi_bytes_append`]).
pub struct FsiBytes {
    bytes: Vec<u8>,
}

/// An output frame (opaque; the SDK sets the positions of the last report, the callback adds
/// fields with [`fsi_frame_point_field`] and [`fsi_frame_cell_field`]).
pub struct FsiFrame {
    frame: OutputFrame,
    nodes: usize,
    triangles: usize,
}

// The callbacks' types (private: the header spells them out in `FsiStructureCallbacks`).
type SetupFn = unsafe extern "C" fn(
    *mut c_void,
    *const FsiStructureSetup,
    *mut FsiSetupReply,
    *mut FsiPlan,
    *mut FsiError,
) -> i32;
type AdvanceFn = unsafe extern "C" fn(*mut c_void, *const FsiStepInput, *mut FsiError) -> i32;
type ReportFn = unsafe extern "C" fn(*mut c_void, *mut FsiReport);
type CheckpointFn = unsafe extern "C" fn(*mut c_void, *mut FsiBytes, *mut FsiError) -> i32;
type RestoreFn = unsafe extern "C" fn(*mut c_void, *const u8, usize, *mut FsiError) -> i32;
type OutputFn = unsafe extern "C" fn(*mut c_void, *mut FsiFrame);

/// A structure solver: its name and version, and its callbacks. `setup`, `advance` and
/// `report` are required; with `checkpoint` and `restore` both set it announces the capability
/// "checkpoint", with `output` set "output".
#[repr(C)]
pub struct FsiStructureCallbacks {
    /// Passed to every callback.
    pub user: *mut c_void,
    /// Name and version, NUL-terminated, e.g. "my-solver 1.2" (in summary.json and every error).
    pub solver_name: *const c_char,
    /// Builds the initial state from `setup` and fills `reply` (and `plan`); returns `FSI_OK`
    /// or `FSI_ERROR_SETUP` with the reason in `error` (refuse what you do not support).
    pub setup: Option<
        unsafe extern "C" fn(
            user: *mut c_void,
            setup: *const FsiStructureSetup,
            reply: *mut FsiSetupReply,
            plan: *mut FsiPlan,
            error: *mut FsiError,
        ) -> i32,
    >,
    /// Integrates [t_n, t_{n+1}): the forces as one impulse at its start, then the solver's own
    /// dynamics; returns `FSI_OK`, `FSI_ERROR_UNSTABLE` or `FSI_ERROR_INPUT` (reason in `error`).
    pub advance: Option<
        unsafe extern "C" fn(
            user: *mut c_void,
            input: *const FsiStepInput,
            error: *mut FsiError,
        ) -> i32,
    >,
    /// Fills `out` with the current state (after setup, restore and every advance).
    pub report: Option<unsafe extern "C" fn(user: *mut c_void, out: *mut FsiReport)>,
    /// Appends the complete state to `out` (`fsi_bytes_append`); optional, with `restore`.
    pub checkpoint: Option<
        unsafe extern "C" fn(user: *mut c_void, out: *mut FsiBytes, error: *mut FsiError) -> i32,
    >,
    /// Restores a state written by `checkpoint` (called right after `setup` with the same
    /// setup); the run must then continue bit-identically.
    pub restore: Option<
        unsafe extern "C" fn(
            user: *mut c_void,
            bytes: *const u8,
            len: usize,
            error: *mut FsiError,
        ) -> i32,
    >,
    /// Adds fields to an output frame (`fsi_frame_point_field`, `fsi_frame_cell_field`);
    /// optional.
    pub output: Option<unsafe extern "C" fn(user: *mut c_void, frame: *mut FsiFrame)>,
}

/// Adds a line to the run plan (shown in summary.json and plan.txt). NULL is ignored.
///
/// # Safety
/// `plan` is the pointer the setup callback received; `line` is NULL or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn fsi_plan_add(plan: *mut FsiPlan, line: *const c_char) {
    if let (Some(plan), Some(line)) = (plan.as_mut(), text(line)) {
        plan.lines.push(line);
    }
}

/// Appends `len` bytes to a checkpoint.
///
/// # Safety
/// `bytes` is the pointer the checkpoint callback received; `data` points to `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn fsi_bytes_append(bytes: *mut FsiBytes, data: *const u8, len: usize) {
    if let Some(b) = bytes.as_mut() {
        if len > 0 && !data.is_null() {
            b.bytes
                .extend_from_slice(std::slice::from_raw_parts(data, len));
        }
    }
}

/// Adds a per-node field `name` of `components` values per node (`count` doubles in all, which
/// must be nodes × components). Returns `FSI_OK`, or `FSI_ERROR_INPUT` for a wrong count.
///
/// # Safety
/// `frame` is the pointer the output callback received; `name` is NUL-terminated; `values`
/// points to `count` doubles.
#[no_mangle]
pub unsafe extern "C" fn fsi_frame_point_field(
    frame: *mut FsiFrame,
    name: *const c_char,
    components: u8,
    values: *const f64,
    count: usize,
) -> i32 {
    add_field(frame, name, components, values, count, true)
}

/// Adds a per-triangle field (`count` = triangles × components).
///
/// # Safety
/// As [`fsi_frame_point_field`].
#[no_mangle]
pub unsafe extern "C" fn fsi_frame_cell_field(
    frame: *mut FsiFrame,
    name: *const c_char,
    components: u8,
    values: *const f64,
    count: usize,
) -> i32 {
    add_field(frame, name, components, values, count, false)
}

unsafe fn add_field(
    frame: *mut FsiFrame,
    name: *const c_char,
    components: u8,
    values: *const f64,
    count: usize,
    per_node: bool,
) -> i32 {
    let (Some(f), Some(name)) = (frame.as_mut(), text(name)) else {
        return FSI_ERROR_INPUT;
    };
    let items = if per_node { f.nodes } else { f.triangles };
    if components == 0 || count != items * components as usize || (count > 0 && values.is_null()) {
        return FSI_ERROR_INPUT;
    }
    let field = Field {
        name,
        components,
        values: if count == 0 {
            Vec::new()
        } else {
            std::slice::from_raw_parts(values, count).to_vec()
        },
    };
    if per_node {
        f.frame.point_fields.push(field);
    } else {
        f.frame.cell_fields.push(field);
    }
    FSI_OK
}

/// Runs the participant: takes `--prefix P` and `--idle-timeout-seconds S` from the arguments
/// (the coupler passes them; any other argument is a usage error), then serves the coupler
/// until it shuts the run down. Returns the process's exit code: 0 after a clean shutdown, 1
/// when the run failed (the reason printed to stderr and sent to the coupler), 2 for bad
/// arguments or callbacks.
///
/// # Safety
/// `callbacks` points to a valid [`FsiStructureCallbacks`] that outlives the call; `argv` holds
/// `argc` NUL-terminated strings (as `main` receives them).
#[no_mangle]
pub unsafe extern "C" fn fsi_structure_main(
    callbacks: *const FsiStructureCallbacks,
    argc: c_int,
    argv: *const *const c_char,
) -> c_int {
    let args: Vec<String> = (0..argc.max(0) as usize)
        .filter_map(|i| text(*argv.add(i)))
        .collect();
    let program = args
        .first()
        .and_then(|a| a.rsplit('/').next())
        .unwrap_or("participant")
        .to_string();
    let usage = |e: &str| {
        eprintln!("{program}: {e}");
        eprintln!(
            "usage: {program} --prefix <P> [--idle-timeout-seconds <S>]\n\
             (started by the coupler, which passes the run's service prefix)"
        );
        2
    };
    let Some(cb) = callbacks.as_ref() else {
        return usage("fsi_structure_main: no callbacks");
    };
    let participant = match CParticipant::new(cb) {
        Ok(p) => p,
        Err(e) => return usage(&format!("fsi_structure_main: {e}")),
    };
    let (options, rest) = match ParticipantOptions::parse_args(args.into_iter().skip(1)) {
        Ok(v) => v,
        Err(e) => return usage(&e),
    };
    if let Some(arg) = rest.first() {
        return usage(&format!("unknown argument '{arg}'"));
    }
    match catch_unwind(AssertUnwindSafe(|| run_participant(participant, &options))) {
        Ok(Ok(())) => 0,
        Ok(Err(SdkError::Options(e))) => usage(&e),
        Ok(Err(e)) => {
            eprintln!("{program}: {e}");
            1
        }
        Err(_) => {
            eprintln!("{program}: internal error in the participant SDK");
            1
        }
    }
}

/// A NUL-terminated string as UTF-8 (lossy); None for NULL.
unsafe fn text(p: *const c_char) -> Option<String> {
    (!p.is_null()).then(|| CStr::from_ptr(p).to_string_lossy().into_owned())
}

/// The C solver as a [`Participant`].
struct CParticipant {
    user: *mut c_void,
    name: String,
    setup: SetupFn,
    advance: AdvanceFn,
    report: ReportFn,
    checkpoint: Option<(CheckpointFn, RestoreFn)>,
    output: Option<OutputFn>,
    nodes: usize,
    triangles: usize,
    /// Step, time and positions of the last report (an output frame's).
    last_step: u64,
    last_time: f64,
    last_positions: Vec<[f64; 3]>,
}

impl CParticipant {
    fn new(cb: &FsiStructureCallbacks) -> Result<CParticipant, String> {
        let name = unsafe { text(cb.solver_name) }
            .filter(|n| !n.trim().is_empty())
            .ok_or(
                "solver_name is NULL or empty (give a name and version, e.g. \"my-solver 1.2\")",
            )?;
        let missing = |what: &str| format!("the {what} callback is NULL (required)");
        Ok(CParticipant {
            user: cb.user,
            name,
            setup: cb.setup.ok_or_else(|| missing("setup"))?,
            advance: cb.advance.ok_or_else(|| missing("advance"))?,
            report: cb.report.ok_or_else(|| missing("report"))?,
            checkpoint: match (cb.checkpoint, cb.restore) {
                (Some(c), Some(r)) => Some((c, r)),
                (None, None) => None,
                _ => return Err("checkpoint and restore must be given together".into()),
            },
            output: cb.output,
            nodes: 0,
            triangles: 0,
            last_step: 0,
            last_time: 0.0,
            last_positions: Vec::new(),
        })
    }
}

/// A fresh error buffer, and the [`ParticipantError`] a callback's code and message make.
fn new_error() -> Box<FsiError> {
    Box::new(FsiError { message: [0; 1024] })
}

fn to_error(code: i32, error: &FsiError, step: u64, what: &str) -> ParticipantError {
    let bytes: Vec<u8> = error
        .message
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    let mut message = String::from_utf8_lossy(&bytes).into_owned();
    if message.is_empty() {
        message = format!("the {what} callback returned {code} without a message");
    }
    match code {
        FSI_ERROR_SETUP => ParticipantError::Setup(message),
        FSI_ERROR_UNSTABLE => ParticipantError::Unstable { step, message },
        FSI_ERROR_INPUT => ParticipantError::Input { step, message },
        _ => ParticipantError::Other(message),
    }
}

fn flat(v: &[[f64; 3]]) -> *const f64 {
    v.as_ptr() as *const f64
}

impl Participant for CParticipant {
    type Setup = StructureSetup;

    fn role(&self) -> Role {
        Role::Structure
    }

    fn solver_name(&self) -> String {
        self.name.clone()
    }

    fn capabilities(&self) -> Vec<String> {
        let mut c = Vec::new();
        if self.checkpoint.is_some() {
            c.push(capability::CHECKPOINT.to_string());
        }
        if self.output.is_some() {
            c.push(capability::OUTPUT.to_string());
        }
        c
    }

    fn setup(&mut self, setup: StructureSetup) -> Result<SetupReply, ParticipantError> {
        let cstring = |s: &str| CString::new(s.replace('\0', " ")).unwrap_or_default();
        let scene = cstring(&setup.scene);
        let options: Vec<CString> = setup.options.iter().map(|o| cstring(o)).collect();
        let option_ptrs: Vec<*const c_char> = options.iter().map(|o| o.as_ptr()).collect();
        let m = &setup.mesh;
        let load = match setup.pressure_load {
            PressureLoad::None => FsiPressureLoad::default(),
            PressureLoad::Constant { pressure } => FsiPressureLoad {
                kind: FSI_LOAD_CONSTANT,
                pressure,
                ..Default::default()
            },
            PressureLoad::ControlVolume {
                pressure0,
                volume0,
                tank_volume,
                kappa,
            } => FsiPressureLoad {
                kind: FSI_LOAD_CONTROL_VOLUME,
                pressure0,
                volume0,
                tank_volume,
                kappa,
                ..Default::default()
            },
        };
        let view = FsiStructureSetup {
            scene: scene.as_ptr(),
            nodes: m.positions.len(),
            positions: flat(&m.positions),
            triangles: m.triangles.len(),
            triangle_nodes: m.triangles.as_ptr() as *const u32,
            fixed_count: m.fixed.len(),
            fixed: m.fixed.as_ptr(),
            material: FsiMaterial {
                young: setup.material.young,
                poisson: setup.material.poisson,
                thickness: setup.material.thickness,
                density: setup.material.density,
            },
            dt: setup.dt,
            damping: setup.damping,
            prestress: setup.prestress,
            pressure_load: load,
            wrinkling: setup.wrinkling,
            option_count: option_ptrs.len(),
            options: option_ptrs.as_ptr(),
        };
        let mut reply = FsiSetupReply {
            stable_dt: f64::NAN,
            substeps: 1,
            initial: Diagnostics::default(),
        };
        let mut plan = FsiPlan { lines: Vec::new() };
        let mut error = new_error();
        let code = unsafe { (self.setup)(self.user, &view, &mut reply, &mut plan, &mut *error) };
        if code != FSI_OK {
            // A setup error is a setup error whatever the code says.
            let e = to_error(code, &error, 0, "setup");
            return Err(match e {
                ParticipantError::Setup(_) => e,
                other => ParticipantError::Setup(other.without_step()),
            });
        }
        self.nodes = m.positions.len();
        self.triangles = m.triangles.len();
        self.last_positions = m.positions.clone();
        let mesh: TriMesh = setup.mesh;
        Ok(SetupReply {
            points: self.nodes as u64,
            secondary: self.triangles as u64,
            stable_dt: reply.stable_dt,
            substeps: reply.substeps,
            mesh: Some(mesh),
            plan: plan.lines,
            initial: reply.initial,
        })
    }

    fn report(&mut self, _report_box: Option<&Aabb>, out: &mut StateReport) {
        out.clear();
        out.positions.resize(self.nodes, [0.0; 3]);
        out.velocities.resize(self.nodes, [0.0; 3]);
        let mut view = FsiReport {
            step: 0,
            time: 0.0,
            nodes: self.nodes,
            positions: out.positions.as_mut_ptr() as *mut f64,
            velocities: out.velocities.as_mut_ptr() as *mut f64,
            diagnostics: Diagnostics::default(),
        };
        unsafe { (self.report)(self.user, &mut view) };
        out.step = view.step;
        out.time = view.time;
        out.diagnostics = view.diagnostics;
        self.last_step = view.step;
        self.last_time = view.time;
        self.last_positions.clone_from(&out.positions);
    }

    fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
        input.check_node_forces(self.nodes)?;
        let view = FsiStepInput {
            step: input.step,
            time: input.time,
            dt: input.dt,
            flags: input.flags,
            nodes: self.nodes,
            forces: flat(&input.forces),
        };
        let mut error = new_error();
        match unsafe { (self.advance)(self.user, &view, &mut *error) } {
            FSI_OK => Ok(()),
            code => Err(to_error(code, &error, input.step, "advance")),
        }
    }

    fn output_frame(&self) -> OutputFrame {
        let mut f = FsiFrame {
            frame: OutputFrame {
                step: self.last_step,
                time: self.last_time,
                positions: self.last_positions.clone(),
                ..Default::default()
            },
            nodes: self.nodes,
            triangles: self.triangles,
        };
        if let Some(output) = self.output {
            unsafe { output(self.user, &mut f) };
        }
        f.frame
    }

    fn checkpoint(&self) -> Option<Vec<u8>> {
        let (checkpoint, _) = self.checkpoint?;
        let mut b = FsiBytes { bytes: Vec::new() };
        let mut error = new_error();
        match unsafe { checkpoint(self.user, &mut b, &mut *error) } {
            FSI_OK => Some(b.bytes),
            code => {
                eprintln!(
                    "{}: checkpoint failed: {}",
                    self.name,
                    to_error(code, &error, 0, "checkpoint")
                );
                None
            }
        }
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
        let Some((_, restore)) = self.checkpoint else {
            return Err(ParticipantError::Other(
                "this participant does not support checkpoints".into(),
            ));
        };
        let mut error = new_error();
        match unsafe { restore(self.user, bytes.as_ptr(), bytes.len(), &mut *error) } {
            FSI_OK => Ok(()),
            code => Err(to_error(code, &error, 0, "restore")),
        }
    }
}
