//! Python bindings of the participant SDK: the extension module `fsi_participant._native`.
//!
//! [`protocol::sdk::run_participant`], the Rust SDK, runs the whole protocol; the participant
//! it drives is a Python object, the adapter `fsi_participant._Adapter` around the user's
//! solver class (`python/fsi_participant/__init__.py`), which converts between numpy arrays
//! and the flat buffers this module passes: positions, velocities and forces as little-endian
//! `float64` bytes, 3 per node, triangles and fixed nodes as `uint32` bytes. The contract is
//! `docs/structure-solver.md`.
//!
//! Built only with the feature `python` (maturin turns it on, `pyproject.toml`): without it the
//! crate is empty, so the workspace builds and tests without Python's development files.

#[cfg(feature = "python")]
mod native {
    use protocol::geometry::Aabb;
    use protocol::participant::{
        Diagnostics, Field, OutputFrame, Participant, ParticipantError, SetupReply, StateReport,
        StepInput,
    };
    use protocol::sdk::{run_participant, ParticipantOptions, SdkError};
    use protocol::setup::{PressureLoad, StructureSetup};
    use protocol::Role;
    use pyo3::exceptions::PyValueError;
    use pyo3::prelude::*;
    use pyo3::types::{PyBytes, PyDict, PyList};

    fn f64_bytes(v: &[[f64; 3]]) -> Vec<u8> {
        v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect()
    }

    fn u32_bytes<'a>(v: impl Iterator<Item = &'a u32>) -> Vec<u8> {
        v.flat_map(|x| x.to_le_bytes()).collect()
    }

    /// 3-vectors from little-endian float64 bytes; `n` of them expected.
    fn vectors(bytes: &[u8], n: usize, what: &str) -> Result<Vec<[f64; 3]>, String> {
        if bytes.len() != 24 * n {
            return Err(format!(
                "{what}: {} values, expected {} (3 per node for {n} nodes)",
                bytes.len() / 8,
                3 * n
            ));
        }
        Ok(bytes
            .chunks_exact(24)
            .map(|c| {
                let v = |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap());
                [v(0), v(1), v(2)]
            })
            .collect())
    }

    /// Number of `f64` in a [`Diagnostics`]: it is `#[repr(C)]` of `f64` and `[f64; 3]` fields
    /// only, so it is laid out as that many `f64` with no padding.
    const SLOTS: usize = std::mem::size_of::<Diagnostics>() / 8;
    const _: () = assert!(std::mem::size_of::<Diagnostics>() == 8 * SLOTS);
    const _: () = assert!(std::mem::align_of::<Diagnostics>() == 8);

    fn slots(d: &mut Diagnostics) -> &mut [f64; SLOTS] {
        // SAFETY: `Diagnostics` is `#[repr(C)]` of f64 and [f64; 3] fields only: SLOTS f64, no
        // padding (size and alignment asserted above).
        unsafe { &mut *(d as *mut Diagnostics as *mut [f64; SLOTS]) }
    }

    /// Each field of [`Diagnostics`] by name: its first slot and its length (1 or 3), found
    /// through serde once (a field's name is serde's; its slot is where a marker lands).
    fn field_slots() -> &'static std::collections::BTreeMap<String, (usize, usize)> {
        static TABLE: std::sync::OnceLock<std::collections::BTreeMap<String, (usize, usize)>> =
            std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let serde_json::Value::Object(zero) =
                serde_json::to_value(Diagnostics::default()).expect("serialisable")
            else {
                unreachable!("a struct serialises to an object")
            };
            let mut table = std::collections::BTreeMap::new();
            for (key, value) in &zero {
                let len = if value.is_array() { 3 } else { 1 };
                let mut marked = zero.clone();
                marked[key] = if len == 3 {
                    serde_json::json!([1.0, 1.0, 1.0])
                } else {
                    serde_json::json!(1.0)
                };
                let mut d: Diagnostics =
                    serde_json::from_value(serde_json::Value::Object(marked)).expect("fields");
                let at = slots(&mut d)
                    .iter()
                    .position(|&x| x == 1.0)
                    .expect("marker");
                table.insert(key.clone(), (at, len));
            }
            table
        })
    }

    /// Diagnostics from a dict of field name → number (or 3 numbers); unknown names refused.
    /// Non-finite values are kept (the coupler's guards must see them).
    fn diagnostics(d: &Bound<'_, PyAny>) -> Result<Diagnostics, String> {
        let dict = d
            .cast::<PyDict>()
            .map_err(|_| "diagnostics must be a dict of field name → value".to_string())?;
        let mut out = Diagnostics::default();
        let table = field_slots();
        for (k, v) in dict.iter() {
            let key: String = k.extract().map_err(|_| "a diagnostics key is not a str")?;
            let Some(&(at, len)) = table.get(&key) else {
                return Err(format!(
                    "unknown diagnostics field {key:?} (the fields of protocol::participant::Diagnostics)"
                ));
            };
            let s = slots(&mut out);
            if len == 3 {
                let x: [f64; 3] = v
                    .extract()
                    .map_err(|_| format!("diagnostics {key:?} must be 3 numbers"))?;
                s[at..at + 3].copy_from_slice(&x);
            } else {
                s[at] = v
                    .extract()
                    .map_err(|_| format!("diagnostics {key:?} must be a number"))?;
            }
        }
        Ok(out)
    }

    /// The Python solver, through its adapter, as a [`Participant`].
    struct PyParticipant {
        adapter: Py<PyAny>,
        name: String,
        capabilities: Vec<String>,
        nodes: usize,
        triangles: usize,
    }

    /// A Python exception as the participant error it stands for (by the adapter's exception
    /// classes: SetupError, UnstableError, InputError; any other is Other).
    fn to_error(py: Python<'_>, e: PyErr, step: u64) -> ParticipantError {
        let kind = e
            .get_type(py)
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default();
        let message = e
            .value(py)
            .str()
            .map(|s| s.to_string())
            .unwrap_or_else(|_| kind.clone());
        match kind.as_str() {
            "SetupError" => ParticipantError::Setup(message),
            "UnstableError" => ParticipantError::Unstable { step, message },
            "InputError" => ParticipantError::Input { step, message },
            // The adapter turns every other exception into a RuntimeError whose message starts
            // with the original exception's type.
            "RuntimeError" => ParticipantError::Other(message),
            _ => ParticipantError::Other(format!("{kind}: {message}")),
        }
    }

    impl PyParticipant {
        fn call<'py>(
            &self,
            py: Python<'py>,
            method: &str,
            args: impl pyo3::call::PyCallArgs<'py>,
            step: u64,
        ) -> Result<Bound<'py, PyAny>, ParticipantError> {
            self.adapter
                .bind(py)
                .call_method1(method, args)
                .map_err(|e| to_error(py, e, step))
        }
    }

    impl Participant for PyParticipant {
        type Setup = StructureSetup;

        fn role(&self) -> Role {
            Role::Structure
        }

        fn solver_name(&self) -> String {
            self.name.clone()
        }

        fn capabilities(&self) -> Vec<String> {
            self.capabilities.clone()
        }

        fn setup(&mut self, s: StructureSetup) -> Result<SetupReply, ParticipantError> {
            Python::attach(|py| {
                let bad = |e: PyErr| ParticipantError::Setup(e.to_string());
                let d = PyDict::new(py);
                let m = &s.mesh;
                d.set_item("scene", &s.scene).map_err(bad)?;
                d.set_item("nodes", m.positions.len()).map_err(bad)?;
                d.set_item("positions", PyBytes::new(py, &f64_bytes(&m.positions)))
                    .map_err(bad)?;
                d.set_item(
                    "triangles",
                    PyBytes::new(py, &u32_bytes(m.triangles.iter().flatten())),
                )
                .map_err(bad)?;
                d.set_item("fixed", PyBytes::new(py, &u32_bytes(m.fixed.iter())))
                    .map_err(bad)?;
                let mat = PyDict::new(py);
                mat.set_item("young", s.material.young).map_err(bad)?;
                mat.set_item("poisson", s.material.poisson).map_err(bad)?;
                mat.set_item("thickness", s.material.thickness)
                    .map_err(bad)?;
                mat.set_item("density", s.material.density).map_err(bad)?;
                d.set_item("material", mat).map_err(bad)?;
                d.set_item("dt", s.dt).map_err(bad)?;
                d.set_item("damping", s.damping).map_err(bad)?;
                d.set_item("prestress", s.prestress).map_err(bad)?;
                let load = PyDict::new(py);
                match s.pressure_load {
                    PressureLoad::None => load.set_item("kind", "none"),
                    PressureLoad::Constant { pressure } => load
                        .set_item("kind", "constant")
                        .and_then(|_| load.set_item("pressure", pressure)),
                    PressureLoad::ControlVolume {
                        pressure0,
                        volume0,
                        tank_volume,
                        kappa,
                    } => load
                        .set_item("kind", "control-volume")
                        .and_then(|_| load.set_item("pressure0", pressure0))
                        .and_then(|_| load.set_item("volume0", volume0))
                        .and_then(|_| load.set_item("tank_volume", tank_volume))
                        .and_then(|_| load.set_item("kappa", kappa)),
                }
                .map_err(bad)?;
                d.set_item("pressure_load", load).map_err(bad)?;
                d.set_item("wrinkling", s.wrinkling).map_err(bad)?;
                d.set_item("options", PyList::new(py, &s.options).map_err(bad)?)
                    .map_err(bad)?;
                let r = self.call(py, "setup", (d,), 0)?;
                let (stable_dt, substeps, initial, plan): (f64, u32, Bound<PyAny>, Vec<String>) =
                    r.extract().map_err(|e| {
                        ParticipantError::Setup(format!(
                            "setup() must return a SetupReply (stable_dt, substeps, initial, plan): {e}"
                        ))
                    })?;
                let initial = diagnostics(&initial).map_err(ParticipantError::Setup)?;
                self.nodes = m.positions.len();
                self.triangles = m.triangles.len();
                Ok(SetupReply {
                    points: self.nodes as u64,
                    secondary: self.triangles as u64,
                    stable_dt,
                    substeps,
                    mesh: Some(s.mesh.clone()),
                    plan,
                    initial,
                })
            })
        }

        fn report(&mut self, _report_box: Option<&Aabb>, out: &mut StateReport) {
            out.clear();
            Python::attach(|py| {
                let result = self.call(py, "report", (), 0).and_then(|r| {
                    let (step, time, x, v, d): (u64, f64, Vec<u8>, Vec<u8>, Bound<PyAny>) = r
                        .extract()
                        .map_err(|e: PyErr| ParticipantError::Other(e.to_string()))?;
                    let x =
                        vectors(&x, self.nodes, "positions").map_err(ParticipantError::Other)?;
                    let v =
                        vectors(&v, self.nodes, "velocities").map_err(ParticipantError::Other)?;
                    let d = diagnostics(&d).map_err(ParticipantError::Other)?;
                    Ok((step, time, x, v, d))
                });
                match result {
                    Ok((step, time, x, v, d)) => {
                        out.step = step;
                        out.time = time;
                        out.positions = x;
                        out.velocities = v;
                        out.diagnostics = d;
                    }
                    Err(e) => {
                        // report() cannot fail in the protocol: an empty report is refused by
                        // the coupler, which names the step; the reason goes to stderr.
                        eprintln!("{}: report() failed: {e}", self.name);
                        out.step = u64::MAX;
                    }
                }
            })
        }

        fn advance(&mut self, input: &StepInput) -> Result<(), ParticipantError> {
            input.check_node_forces(self.nodes)?;
            Python::attach(|py| {
                let forces = PyBytes::new(py, &f64_bytes(&input.forces));
                self.call(
                    py,
                    "advance",
                    (input.step, input.time, input.dt, input.flags, forces),
                    input.step,
                )
                .map(|_| ())
            })
        }

        fn output_frame(&self) -> OutputFrame {
            Python::attach(|py| {
                let mut frame = OutputFrame::default();
                let result = self.call(py, "output", (), 0).and_then(|r| {
                    type Fields = Vec<(String, u8, Vec<u8>)>;
                    let (step, time, x, points, cells): (u64, f64, Vec<u8>, Fields, Fields) = r
                        .extract()
                        .map_err(|e: PyErr| ParticipantError::Other(e.to_string()))?;
                    frame.step = step;
                    frame.time = time;
                    frame.positions =
                        vectors(&x, self.nodes, "positions").map_err(ParticipantError::Other)?;
                    let field = |(name, components, bytes): (String, u8, Vec<u8>)| Field {
                        name,
                        components,
                        values: bytes
                            .chunks_exact(8)
                            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                            .collect(),
                    };
                    frame.point_fields = points.into_iter().map(field).collect();
                    frame.cell_fields = cells.into_iter().map(field).collect();
                    Ok(())
                });
                if let Err(e) = result {
                    eprintln!("{}: output() failed: {e}", self.name);
                }
                frame
            })
        }

        fn checkpoint(&self) -> Option<Vec<u8>> {
            Python::attach(|py| match self.call(py, "checkpoint", (), 0) {
                Ok(b) => b.extract::<Vec<u8>>().ok(),
                Err(e) => {
                    eprintln!("{}: checkpoint() failed: {e}", self.name);
                    None
                }
            })
        }

        fn restore(&mut self, bytes: &[u8]) -> Result<(), ParticipantError> {
            Python::attach(|py| {
                self.call(py, "restore", (PyBytes::new(py, bytes),), 0)
                    .map(|_| ())
            })
        }
    }

    /// `run_structure(adapter, argv) -> int`: runs the protocol for the adapter (see the module
    /// documentation) with the command line `argv` (without the program name); the process's
    /// exit code: 0 after a clean shutdown, 1 when the run failed, 2 for bad arguments.
    #[pyfunction]
    fn run_structure(adapter: Py<PyAny>, argv: Vec<String>) -> PyResult<i32> {
        let (name, capabilities) = Python::attach(|py| -> PyResult<(String, Vec<String>)> {
            let a = adapter.bind(py);
            Ok((
                a.call_method0("solver_name")?.extract()?,
                a.call_method0("capabilities")?.extract()?,
            ))
        })?;
        if name.trim().is_empty() {
            return Err(PyValueError::new_err(
                "the solver's name is empty (give a name and version, e.g. \"my-solver 1.2\")",
            ));
        }
        let program = "python participant";
        let usage = |e: &str| {
            eprintln!("{name}: {e}");
            eprintln!(
                "usage: {program} --prefix <P> [--idle-timeout-seconds <S>]\n\
                 (started by the coupler, which passes the run's service prefix)"
            );
            2
        };
        let (options, rest) = match ParticipantOptions::parse_args(argv) {
            Ok(v) => v,
            Err(e) => return Ok(usage(&e)),
        };
        if let Some(arg) = rest.first() {
            return Ok(usage(&format!("unknown argument '{arg}'")));
        }
        let participant = PyParticipant {
            adapter,
            name: name.clone(),
            capabilities,
            nodes: 0,
            triangles: 0,
        };
        Ok(match run_participant(participant, &options) {
            Ok(()) => 0,
            Err(SdkError::Options(e)) => usage(&e),
            Err(e) => {
                eprintln!("{name}: {e}");
                1
            }
        })
    }

    /// The extension module.
    #[pymodule]
    fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add_function(wrap_pyfunction!(run_structure, m)?)?;
        m.add("PROTOCOL_VERSION", protocol::PROTOCOL_VERSION)?;
        Ok(())
    }
}
