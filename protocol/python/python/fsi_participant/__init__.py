"""Write a structure solver of the FSI co-simulation in Python.

The solver is a class with the methods of the Rust trait ``protocol::participant::Participant``;
:func:`run` hands it to the participant SDK (the Rust one, through the extension module
``fsi_participant._native``), which runs the whole exchange protocol: handshake, setup, the
step loop, requests, shutdown, error reporting, the coupler's death. Arrays are numpy arrays:
positions, velocities and forces of shape (nodes, 3), float64. The contract the methods follow
is docs/structure-solver.md of the repository (the same text as the ``protocol::contract``
crate documentation).

A minimal solver::

    import sys
    import numpy as np
    import fsi_participant as fsi

    class Rigid:
        name = "rigid-py 0.1"                     # name and version
        capabilities = ["checkpoint"]             # optional features

        def setup(self, s):                       # s: Setup
            self.x = s.positions.copy()
            self.step = 0
            return fsi.SetupReply(stable_dt=s.dt, substeps=1,
                                  initial={"mass": 1.0}, plan=["rigid film"])

        def advance(self, step):                  # step: StepInput (forces: (nodes, 3))
            self.step = step.step + 1

        def report(self):
            return fsi.Report(step=self.step, time=self.step * 1e-6, positions=self.x,
                              velocities=np.zeros_like(self.x), diagnostics={"mass": 1.0})

        def checkpoint(self):
            return self.step.to_bytes(8, "little")

        def restore(self, data):
            self.step = int.from_bytes(data, "little")

    sys.exit(fsi.run(Rigid()))

Errors: raise :class:`SetupError` (the setup is not acceptable), :class:`UnstableError` (a
stability guard stopped the integration) or :class:`InputError` (the step input is
inconsistent); any other exception is reported as an error too, its traceback printed to
stderr. The coupler stops the run with a message naming the solver and the step.
"""

import sys
import traceback

import numpy as np

from . import _native

__all__ = [
    "run",
    "Setup",
    "SetupReply",
    "StepInput",
    "Report",
    "Frame",
    "SetupError",
    "UnstableError",
    "InputError",
    "FLAG_FINAL",
    "PROTOCOL_VERSION",
]

PROTOCOL_VERSION = _native.PROTOCOL_VERSION
#: ``StepInput.flags``: the last step of the run (informational).
FLAG_FINAL = 2


class SetupError(Exception):
    """The setup is not acceptable (a field out of range, a feature not supported)."""


class UnstableError(Exception):
    """A stability guard stopped the integration (NaN, too many sub-steps)."""


class InputError(Exception):
    """The step input is inconsistent."""


class Setup:
    """The structure's setup (``protocol::setup::StructureSetup``).

    Attributes: ``scene`` (str); ``positions`` (nodes, 3) float64 [m], undeformed;
    ``triangles`` (triangles, 3) uint32, wound counter-clockwise seen from the gas; ``fixed``
    (k,) uint32, nodes held in place; ``material`` dict with ``young`` [Pa], ``poisson``,
    ``thickness`` [m], ``density`` [kg/m3]; ``dt`` coupling step [s]; ``damping`` α [1/s]
    (force −α m v); ``prestress`` [N/m]; ``pressure_load`` dict with ``kind`` "none",
    "constant" (``pressure``) or "control-volume" (``pressure0``, ``volume0``, ``tank_volume``,
    ``kappa``); ``wrinkling`` (bool, tension-only model); ``options`` list of "key=value"
    strings (refuse unknown keys).
    """

    def __init__(self, d):
        n = d["nodes"]
        self.scene = d["scene"]
        self.positions = np.frombuffer(d["positions"], dtype="<f8").reshape(n, 3).copy()
        self.triangles = np.frombuffer(d["triangles"], dtype="<u4").reshape(-1, 3).copy()
        self.fixed = np.frombuffer(d["fixed"], dtype="<u4").copy()
        self.material = dict(d["material"])
        self.dt = d["dt"]
        self.damping = d["damping"]
        self.prestress = d["prestress"]
        self.pressure_load = dict(d["pressure_load"])
        self.wrinkling = d["wrinkling"]
        self.options = list(d["options"])


class SetupReply:
    """What ``setup`` returns: the solver's own stable step [s] (finite, > 0), the sub-steps
    per coupling step (≥ 1), the diagnostics of the initial state (a dict of
    ``protocol::participant::Diagnostics`` field names; the accumulated ``external_work``,
    ``damping_loss`` and ``pressure_work`` 0) and plan lines. The counts and the mesh (the one
    sent) are filled in by the SDK."""

    def __init__(self, stable_dt, substeps=1, initial=None, plan=()):
        self.stable_dt = float(stable_dt)
        self.substeps = int(substeps)
        self.initial = dict(initial or {})
        self.plan = [str(p) for p in plan]


class StepInput:
    """A coupling step's input: ``step`` n, ``time`` t_n, ``dt``, ``flags`` and ``forces``
    (nodes, 3) [N], to apply as one impulse at the start of the step: v += forces dt / m."""

    def __init__(self, step, time, dt, flags, forces):
        self.step = step
        self.time = time
        self.dt = dt
        self.flags = flags
        self.forces = forces


class Report:
    """The state at the current time: ``step``, ``time``, ``positions`` and ``velocities``
    (nodes, 3) in node order, and ``diagnostics`` (a dict of Diagnostics field names)."""

    def __init__(self, step, time, positions, velocities, diagnostics):
        self.step = step
        self.time = time
        self.positions = positions
        self.velocities = velocities
        self.diagnostics = diagnostics


class Frame:
    """An output frame (capability "output") of the current state: ``step``, ``time``,
    ``positions`` (nodes, 3) and fields, each a (name, array) pair; an array of shape (nodes,)
    or (nodes, c) per node, (triangles,) or (triangles, c) per triangle."""

    def __init__(self, step, time, positions, point_fields=(), cell_fields=()):
        self.step = step
        self.time = time
        self.positions = positions
        self.point_fields = list(point_fields)
        self.cell_fields = list(cell_fields)


def _vectors(a, n, what):
    a = np.ascontiguousarray(a, dtype="<f8")
    if a.shape != (n, 3):
        raise InputError(f"{what} of shape {a.shape}, expected ({n}, 3)")
    return a.tobytes()


def _diagnostics(d):
    out = {}
    for k, v in d.items():
        a = np.asarray(v, dtype=float)
        out[k] = [float(x) for x in a] if a.ndim == 1 else float(a)
    return out


def _fields(fields):
    out = []
    for name, values in fields:
        a = np.ascontiguousarray(values, dtype="<f8")
        components = 1 if a.ndim == 1 else a.shape[1]
        out.append((str(name), int(components), a.tobytes()))
    return out


class _Adapter:
    """Between the SDK (flat buffers) and the solver (numpy arrays); used by :func:`run`."""

    _known = (SetupError, UnstableError, InputError)

    def __init__(self, solver):
        self.solver = solver
        self.nodes = 0

    def _guard(self, method, *args):
        try:
            return method(*args)
        except self._known:
            raise
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            raise RuntimeError(f"{type(e).__name__}: {e}") from e

    def solver_name(self):
        return str(getattr(self.solver, "name", "") or "")

    def capabilities(self):
        caps = list(getattr(self.solver, "capabilities", []))
        if hasattr(self.solver, "output") and "output" not in caps:
            caps.append("output")
        return caps

    def setup(self, d):
        s = Setup(d)
        self.nodes = len(s.positions)
        r = self._guard(self.solver.setup, s)
        if not isinstance(r, SetupReply):
            raise SetupError(f"setup() returned {type(r).__name__}, expected a SetupReply")
        return (r.stable_dt, r.substeps, _diagnostics(r.initial), r.plan)

    def advance(self, step, time, dt, flags, forces):
        f = np.frombuffer(forces, dtype="<f8").reshape(self.nodes, 3)
        self._guard(self.solver.advance, StepInput(step, time, dt, flags, f))

    def report(self):
        r = self._guard(self.solver.report)
        return (
            int(r.step),
            float(r.time),
            _vectors(r.positions, self.nodes, "positions"),
            _vectors(r.velocities, self.nodes, "velocities"),
            _diagnostics(r.diagnostics),
        )

    def output(self):
        f = self._guard(self.solver.output)
        return (
            int(f.step),
            float(f.time),
            _vectors(f.positions, self.nodes, "positions"),
            _fields(f.point_fields),
            _fields(f.cell_fields),
        )

    def checkpoint(self):
        return bytes(self._guard(self.solver.checkpoint))

    def restore(self, data):
        self._guard(self.solver.restore, bytes(data))


def run(solver, argv=None):
    """Runs ``solver`` as the structure participant until the coupler shuts the run down;
    returns the process's exit code (0 clean shutdown, 1 failed, 2 bad arguments).

    ``argv``: the command line without the program name (default ``sys.argv[1:]``); the
    coupler passes ``--prefix P`` and optionally ``--idle-timeout-seconds S``."""
    if argv is None:
        argv = sys.argv[1:]
    return _native.run_structure(_Adapter(solver), list(argv))
