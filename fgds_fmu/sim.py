"""The pure-Python closed loop: sampled controller + true plant.

Timing (the same as the FMU co-simulation, Gauss-Seidel, controller first): at
t_k = k·T the controller receives the reference at t_k and the plant state measured at
t_k, returns τ_k, and the plant integrates [t_k, t_k + T] with τ_k held (zero-order
hold), RK4 with the plant's sub-steps. Row k of the result holds everything at t_k.

Results are a numpy structured array whose field names follow the FMU variable names
(``q[1]``, ``tau[3]``, ...), with a unit per field in :attr:`SimResult.units`.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import numpy as np

from .control.base import Controller
from .model.kinematics import tip_position_fast
from .model.plant import PSMPlant
from .units import EFFORT as _EFFORT_UNITS
from .units import JOINT as _JU


def _joint_fields(name: str, units, suffix: str = ""):
    return [(f"{name}[{i + 1}]", u + suffix) for i, u in enumerate(units)]


BASE_FIELDS = (
    [("time", "s")]
    + _joint_fields("q_ref", _JU) + _joint_fields("qd_ref", _JU, "/s") + _joint_fields("qdd_ref", _JU, "/s2")
    + _joint_fields("q", _JU) + _joint_fields("qd", _JU, "/s")
    + _joint_fields("tau", _EFFORT_UNITS) + _joint_fields("tau_applied", _EFFORT_UNITS)
    + [(f"x_tip_ref[{i}]", "m") for i in (1, 2, 3)] + [(f"x_tip[{i}]", "m") for i in (1, 2, 3)]
    + [("E_mech", "J")]
)
#: Units of the controller diagnostics that are recorded when the controller has them.
DIAGNOSTIC_UNITS = {"K1": "1/s", "K2": "1/s", "S1": "rad|m", "S2": "rad/s|m/s", "x2f": "rad/s|m/s",
                    "zeta": "1/s", "saturated": "1", "enabled": "1"}


@dataclass
class SimResult:
    """A closed-loop run: ``data`` (structured array, one row per control period),
    ``units`` (field → unit) and ``meta`` (what was run)."""

    data: np.ndarray
    units: dict[str, str]
    meta: dict = field(default_factory=dict)

    def joint(self, name: str) -> np.ndarray:
        """Columns ``name[1..3]`` as an (N, 3) array."""
        return np.column_stack([self.data[f"{name}[{i}]"] for i in (1, 2, 3)])

    def rms_tip_error(self) -> np.ndarray:
        """RMS Cartesian tool-tip error along X, Y, Z of the RCM frame (m), Table II's metric."""
        err = self.joint("x_tip") - self.joint("x_tip_ref")
        return np.sqrt(np.mean(err**2, axis=0))

    def rms_joint_error(self) -> np.ndarray:
        """RMS joint error q − q_ref (rad, rad, m)."""
        return np.sqrt(np.mean((self.joint("q") - self.joint("q_ref")) ** 2, axis=0))

    def peak_effort(self) -> np.ndarray:
        """max |τ| commanded per joint (N·m, N·m, N)."""
        return np.max(np.abs(self.joint("tau")), axis=0)

    def write_csv(self, path) -> None:
        """CSV with a header row ``name [unit]``, full float precision."""
        names = self.data.dtype.names
        assert names is not None  # a structured array
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([f"{n} [{self.units[n]}]" for n in names])
            for row in self.data.tolist():
                w.writerow([repr(v) for v in row])


def read_csv(path) -> SimResult:
    """Read a CSV written by :meth:`SimResult.write_csv` (or the co-simulation)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty file")
    names, units = [], {}
    for h in rows[0]:
        name, _, unit = h.partition(" [")
        names.append(name)
        units[name] = unit.rstrip("]")
    values = np.array([[float(v) for v in r] for r in rows[1:]])
    data = np.zeros(len(values), dtype=[(n, float) for n in names])
    for i, n in enumerate(names):
        data[n] = values[:, i]
    return SimResult(data, units, {"source": str(path)})


def simulate(controller: Controller, plant: PSMPlant, trajectory, duration: float,
             period: float = 1e-3, q0=None, qd0=None, f_e=None) -> SimResult:
    """Run the closed loop for ``duration`` seconds at control ``period`` (s).

    ``q0``/``qd0``: initial plant state (default: the reference at t = 0, at rest).
    ``f_e``: constant interaction force at the tip (N), seen by plant and controller.
    A non-finite plant state stops the run with a ValueError naming the time. An
    interruption (KeyboardInterrupt, or a subclass raised by a signal handler) propagates
    with the periods completed so far as a SimResult in the exception's ``partial``.
    """
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(period) and period > 0):
        raise ValueError(f"duration and period must be finite and > 0, got {duration!r}, {period!r}")
    n = int(round(duration / period))
    if n < 1:
        raise ValueError(f"duration {duration} s is shorter than one period {period} s")
    q_ref0, _, _ = trajectory.sample(0.0)
    q = np.array(q_ref0 if q0 is None else q0, dtype=float)
    qd = np.zeros(3) if qd0 is None else np.array(qd0, dtype=float)
    controller.reset()
    tool = plant.params.tool_offset

    diag_names = []
    cols = [name for name, _ in BASE_FIELDS]
    # Probe the controller's diagnostics once to fix the columns.
    probe = controller.diagnostics
    for key, val in probe.items():
        size = np.size(val)
        diag_names.append((key, size))
        cols += [f"{key}[{i + 1}]" for i in range(size)] if size > 1 else [key]
    rows: list[list] = []
    try:
        _run(controller, plant, trajectory, period, n, q, qd, f_e, tool, diag_names, rows)
    except KeyboardInterrupt as exc:
        exc.partial = _result(rows, cols, controller, plant, period)  # type: ignore[attr-defined]  # for the CLI
        raise
    return _result(rows, cols, controller, plant, period)


def _run(controller, plant, trajectory, period, n, q, qd, f_e, tool, diag_names, rows) -> None:
    """The loop of :func:`simulate`: appends one row (a list) per period to ``rows``."""
    for k in range(n):
        t = k * period
        q_ref, qd_ref, qdd_ref = trajectory.sample(t)
        tau = controller.step(q, qd, q_ref, qd_ref, qdd_ref, f_e)
        energy = plant.energy(q, qd)
        diag = controller.diagnostics
        q_next, qd_next, applied = plant.step(q, qd, tau, t, period, f_e)
        # Rows as Python lists, one array at the end: cheaper than numpy slice stores.
        row = [t, *q_ref.tolist(), *qd_ref.tolist(), *qdd_ref.tolist(), *q.tolist(), *qd.tolist(),
               *tau.tolist(), *applied.tolist(), *tip_position_fast(q_ref, tool).tolist(),
               *tip_position_fast(q, tool).tolist(), energy]
        for key, size in diag_names:
            value = diag[key]
            if size > 1:
                row.extend(value.tolist() if isinstance(value, np.ndarray) else value)
            else:
                row.append(float(value))
        rows.append(row)
        if not math.isfinite(float(q_next.sum() + qd_next.sum())):
            raise ValueError(f"plant state became non-finite at t = {t + period:.6g} s")
        q, qd = q_next, qd_next


def _result(rows, cols, controller, plant, period) -> SimResult:
    n = len(rows)
    out = np.array(rows, dtype=float).reshape(n, len(cols))
    data = np.zeros(n, dtype=[(c, float) for c in cols])
    for i, c in enumerate(cols):
        data[c] = out[:, i]
    units = dict(BASE_FIELDS)
    for c in cols[len(BASE_FIELDS):]:
        units[c] = DIAGNOSTIC_UNITS.get(c.split("[")[0], "")
    meta = {"controller": getattr(controller, "name", type(controller).__name__), "period": period,
            "duration": n * period, "plant": plant.params}
    return SimResult(data, units, meta)
