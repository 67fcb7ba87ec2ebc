#!/usr/bin/env python3
"""spring_net: a structure solver in Python (numpy) for the FSI co-simulation.

It adds in the order of the C example (spring_sum, seq_add), so the two compute the same
bits (tests/tests/other_languages.rs).

The model is the one of the Rust template protocol/examples/spring_film.rs and of the C example
protocol/capi/examples/spring_net.c: every mesh edge a tension-only linear spring, every node a
lumped mass m_i = sum of rho t A / 3 over its triangles; spring stiffness k = E t (sum of the
areas of its triangles) / L^2, pre-force f0 = (2/3) N (sum of areas) / L for the pre-tension N;
tension T = max(k (l - L) + f0, 0), so the net refuses wrinkling = false; a constant follower
pressure (-p a_T / 3 per node of triangle T); mass-proportional damping; fixed nodes never move.
Each coupling step: the coupler's forces as one impulse v += F dt / m, then velocity-Verlet
sub-steps of the net's own forces, as many as the Gershgorin bound of the stable step asks.
external_work, pressure_work and damping_loss as docs/structure-solver.md states them.

Options (scene [structure] options): safety in (0, 1] (default 0.25), substeps >= 1 (default
1), max_substeps >= 1 (default 100000); unknown keys are refused.

    pip install maturin numpy && pip install ./protocol/python
    target/release/coupler run --structure "python3 protocol/python/examples/spring_net.py"
"""

import sys

import numpy as np

import fsi_participant as fsi


def area_vectors(x, tri):
    """Half the cross product (x2 - x1) x (x3 - x1) of every triangle."""
    return 0.5 * np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])


def seq_add(acc, values):
    """acc + values[0] + values[1] + … from left to right (np.sum adds pairwise): the C
    example's sums, bit for bit."""
    for v in values.tolist():
        acc += v
    return acc


def dot(u, w):
    """Row-wise u·w, added as (u0 w0 + u1 w1) + u2 w2."""
    return np.sum(u * w, axis=1)


def spring_sum(a, b, va, vb, n):
    """out[a_e] += va_e and out[b_e] += vb_e for the springs e in order (np.add.at adds in
    index order), with rows of 1 or 3 values: the C example's order of additions, bit for
    bit."""
    out = np.zeros((n,) + va.shape[1:])
    np.add.at(out, np.stack([a, b], 1).ravel(), np.stack([va, vb], 1).reshape((-1,) + va.shape[1:]))
    return out


class SpringNet:
    name = "spring_net Python example 0.1.0"
    capabilities = ["checkpoint", "output"]

    # ---- setup -----------------------------------------------------------------------------

    def options(self, options):
        self.safety, self.min_substeps, self.max_substeps = 0.25, 1, 100000
        for opt in options:
            key, _, value = opt.partition("=")
            try:
                v = float(value)
            except ValueError:
                v = float("nan")
            if key == "safety" and 0.0 < v <= 1.0:
                self.safety = v
            elif key == "substeps" and v >= 1 and v == int(v):
                self.min_substeps = int(v)
            elif key == "max_substeps" and v >= 1 and v == int(v):
                self.max_substeps = int(v)
            else:
                raise fsi.SetupError(
                    f"option {opt!r} not accepted; allowed: safety=(0, 1], "
                    "substeps=integer >= 1, max_substeps=integer >= 1"
                )

    def setup(self, s):
        m = s.material
        for key, value, ok, allowed in [
            ("material.young", m["young"], m["young"] > 0, "(0, inf) Pa"),
            ("material.thickness", m["thickness"], m["thickness"] > 0, "(0, inf) m"),
            ("material.density", m["density"], m["density"] > 0, "(0, inf) kg/m3"),
            ("dt", s.dt, s.dt > 0, "(0, inf) s"),
            ("damping", s.damping, s.damping >= 0, "[0, inf) 1/s"),
            ("prestress", s.prestress, s.prestress >= 0, "[0, inf) N/m"),
        ]:
            if not (ok and np.isfinite(value)):
                raise fsi.SetupError(f"{key} = {value} out of range {allowed}")
        if not s.wrinkling:
            raise fsi.SetupError(
                "wrinkling = false is not supported: this spring net is tension-only "
                "(it carries no compression)"
            )
        if s.pressure_load["kind"] == "control-volume":
            raise fsi.SetupError(
                "pressure_load = ControlVolume is not supported by this solver; "
                "supported: None, Constant"
            )
        self.options(s.options)
        x0, tri = s.positions, s.triangles.astype(np.int64)
        n = len(x0)
        area = np.linalg.norm(area_vectors(x0, tri), axis=1)
        share = m["density"] * m["thickness"] * area / 3.0
        self.mass = np.bincount(tri.ravel(), weights=np.repeat(share, 3), minlength=n)
        if np.any(self.mass <= 0):
            i = int(np.argmin(self.mass))
            raise fsi.SetupError(f"mesh: node {i} belongs to no triangle")
        self.inv_mass = 1.0 / self.mass
        self.inv_mass[s.fixed.astype(np.int64)] = 0.0
        self.free = self.inv_mass > 0
        # One spring per distinct edge, with the area of the (one or two) triangles on it.
        edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        sides = np.tile(area, 3)
        keys, inverse = np.unique(edges[:, 0] * n + edges[:, 1], return_inverse=True)
        edge_area = np.bincount(inverse, weights=sides)
        self.a, self.b = keys // n, keys % n
        self.rest = np.linalg.norm(x0[self.b] - x0[self.a], axis=1)
        if np.any(self.rest <= 0):
            raise fsi.SetupError("mesh: an edge has zero length")
        self.k = m["young"] * m["thickness"] * edge_area / self.rest**2
        self.f0 = 2.0 / 3.0 * s.prestress * edge_area / self.rest
        self.tri, self.x0, self.n = tri, x0, n
        self.pressure = s.pressure_load.get("pressure", 0.0) if s.pressure_load["kind"] == "constant" else 0.0
        self.damping = s.damping
        self.x, self.v = x0.copy(), np.zeros_like(x0)
        self.step, self.time, self.last_substeps = 0, 0.0, 0
        self.external_work = self.pressure_work = self.damping_loss = 0.0
        self.external_force = np.zeros(3)
        self.evaluate()
        substeps = self.substeps_for(s.dt)
        return fsi.SetupReply(
            stable_dt=self.stable_dt,
            substeps=substeps,
            initial=self.diagnostics(),
            plan=[
                f"spring_net (Python): {n} nodes, {len(tri)} triangles, {len(self.k)} "
                "tension-only springs k = E t A/L^2",
                f"spring_net (Python): stable dt {self.stable_dt:.4e} s, coupling dt "
                f"{s.dt:.4e} s: {substeps} velocity-Verlet sub-step(s) (safety {self.safety}, "
                "re-checked every step)",
            ],
        )

    # ---- the net's own forces ----------------------------------------------------------------

    def evaluate(self):
        d = self.x[self.b] - self.x[self.a]
        l = np.linalg.norm(d, axis=1)
        delta = l - self.rest
        t = self.k * delta + self.f0
        slack = t < 0.0
        t[slack] = 0.0
        energy = np.where(
            slack, -(self.f0 * self.f0) / (2.0 * self.k), 0.5 * self.k * delta * delta + self.f0 * delta
        )
        self.strain_energy = seq_add(0.0, energy)
        f = t[:, None] * d / l[:, None]
        self.f_int = spring_sum(self.a, self.b, f, -f, self.n)
        stiff = 2.0 * (self.k + t / l)
        row = spring_sum(self.a, self.b, stiff, stiff, self.n)
        if self.pressure != 0.0:
            fa = -self.pressure * area_vectors(self.x, self.tri) / 3.0
            self.f_p = np.zeros_like(self.x)
            np.add.at(self.f_p, self.tri.ravel(), np.repeat(fa, 3, axis=0))
        else:
            self.f_p = np.zeros_like(self.x)
        omega2 = float(np.max(row * self.inv_mass))
        self.stable_dt = 2.0 / np.sqrt(omega2) if omega2 > 0 else float("inf")

    def substeps_for(self, dt):
        return max(int(np.ceil(dt / (self.safety * self.stable_dt))), self.min_substeps)

    def substep(self, h):
        alpha, im = self.damping, self.inv_mass[:, None]
        free = self.free
        v = (1.0 - 0.5 * alpha * h) * self.v + 0.5 * h * im * (self.f_int + self.f_p)
        v[~free] = 0.0
        dx = h * v
        self.x = self.x + dx
        w_p = seq_add(0.0, (0.5 * dot(self.f_p, dx))[free])
        loss = seq_add(0.0, (alpha * h * self.mass * dot(v, v))[free])
        self.evaluate()
        close = 1.0 / (1.0 + 0.5 * alpha * h)
        self.v = close * (v + 0.5 * h * im * (self.f_int + self.f_p))
        self.v[~free] = 0.0
        self.pressure_work += seq_add(w_p, (0.5 * dot(self.f_p, dx))[free])
        self.damping_loss += loss

    # ---- the participant ---------------------------------------------------------------------

    def advance(self, step):
        substeps = self.substeps_for(step.dt)
        if substeps > self.max_substeps:
            raise fsi.UnstableError(
                f"the net needs {substeps} sub-steps (stable dt {self.stable_dt:.3e} s), "
                f"more than max_substeps = {self.max_substeps}"
            )
        # The coupler's forces: one impulse J = F dt at the start of the step.
        j = step.forces * step.dt
        self.external_force = np.array([seq_add(0.0, step.forces[:, k]) for k in range(3)])
        im = self.inv_mass
        work = dot(j, self.v) + 0.5 * im * dot(j, j)
        self.external_work = seq_add(self.external_work, work[self.free])
        self.v = self.v + j * im[:, None]
        h = step.dt / substeps
        for _ in range(substeps):
            self.substep(h)
        self.last_substeps = substeps
        self.step = step.step + 1
        self.time = self.step * step.dt
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.v))):
            raise fsi.UnstableError(f"non-finite position or velocity after {substeps} sub-step(s)")

    def diagnostics(self):
        mv = self.mass[:, None] * self.v
        return {
            "mass": seq_add(0.0, self.mass),
            "momentum": [seq_add(0.0, mv[:, k]) for k in range(3)],
            "kinetic_energy": seq_add(0.0, 0.5 * self.mass * dot(self.v, self.v)),
            "strain_energy": self.strain_energy,
            "external_force": self.external_force,
            "external_work": self.external_work,
            "pressure_work": self.pressure_work,
            "damping_loss": self.damping_loss,
            "substeps": float(self.last_substeps),
        }

    def report(self):
        return fsi.Report(self.step, self.time, self.x, self.v, self.diagnostics())

    def output(self):
        return fsi.Frame(
            self.step,
            self.time,
            self.x,
            point_fields=[("velocity", self.v), ("displacement", self.x - self.x0)],
        )

    def checkpoint(self):
        head = np.array(
            [self.step, self.time, self.external_work, self.pressure_work, self.damping_loss,
             self.last_substeps, *self.external_force],
            dtype="<f8",
        )
        return head.tobytes() + self.x.astype("<f8").tobytes() + self.v.astype("<f8").tobytes()

    def restore(self, data):
        a = np.frombuffer(data, dtype="<f8")
        if len(a) != 9 + 6 * self.n:
            raise fsi.InputError(f"checkpoint of {len(a)} values, expected {9 + 6 * self.n}")
        self.step, self.time = int(a[0]), float(a[1])
        self.external_work, self.pressure_work, self.damping_loss = map(float, a[2:5])
        self.last_substeps = int(a[5])
        self.external_force = a[6:9].copy()
        self.x = a[9 : 9 + 3 * self.n].reshape(self.n, 3).copy()
        self.v = a[9 + 3 * self.n :].reshape(self.n, 3).copy()
        self.evaluate()


if __name__ == "__main__":
    sys.exit(fsi.run(SpringNet()))
