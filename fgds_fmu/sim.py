"""The pure-Python closed loop: sampled controller + true plant.

Timing (the same as the FMU co-simulation, Gauss-Seidel, controller first): at
t_k = k·T the controller receives the reference at t_k and the plant state measured at
t_k, returns τ_k, and the plant integrates [t_k, t_k + T] with τ_k held (zero-order
hold), RK4 with the plant's sub-steps. Row k of the result holds everything at t_k.

Results are a numpy structured array whose field names follow the FMU variable names
(``q[1]``, ``tau[3]``, ...), with a unit per field in :attr:`SimResult.units`; their
columns are :func:`fgds_fmu.result_table.closed_loop`'s.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import numpy as np

from .control.base import Controller
from .model.kinematics import tip_position_fast
from .model.plant import PSMPlant
from .result_table import CLOSED_LOOP, DIAGNOSTICS, closed_loop

#: (field, unit) of every closed-loop result, in column order (fgds_fmu.result_table.CLOSED_LOOP).
BASE_FIELDS = list(CLOSED_LOOP.fields)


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

    # The controller's diagnostics (probed once) fix the columns.
    layout = closed_loop(list(controller.diagnostics))
    columns: dict[str, list] = {name: [] for name in layout.names}
    try:
        _run(controller, plant, trajectory, period, n, q, qd, f_e, tool, columns)
    except KeyboardInterrupt as exc:
        # The interruption may fall between two appends of a period: keep whole periods.
        done = min(map(len, columns.values()))
        exc.partial = _result(layout, {k: v[:done] for k, v in columns.items()}, controller, plant,  # type: ignore[attr-defined]  # for the CLI
                              period)
        raise
    return _result(layout, columns, controller, plant, period)


def _run(controller, plant, trajectory, period, n, q, qd, f_e, tool, columns) -> None:
    """The loop of :func:`simulate`: appends each period's values to ``columns`` (column
    name → list), as Python floats and lists: cheaper than numpy stores per row."""
    time, q_ref_, qd_ref_, qdd_ref_, q_, qd_, tau_, applied_, x_tip_ref, x_tip, e_mech = (
        columns[name].append for name in ("time", "q_ref", "qd_ref", "qdd_ref", "q", "qd", "tau",
                                          "tau_applied", "x_tip_ref", "x_tip", "E_mech"))
    # Per-joint diagnostics are lists or arrays, scalar ones numbers or 1-element arrays.
    diagnostics = [(name, columns[name].append, DIAGNOSTICS[name].per_joint)
                   for name in columns if name in DIAGNOSTICS]
    for k in range(n):
        t = k * period
        q_ref, qd_ref, qdd_ref = trajectory.sample(t)
        tau = controller.step(q, qd, q_ref, qd_ref, qdd_ref, f_e)
        energy = plant.energy(q, qd)
        diag = controller.diagnostics
        q_next, qd_next, applied = plant.step(q, qd, tau, t, period, f_e)
        time(t)
        q_ref_(q_ref.tolist())
        qd_ref_(qd_ref.tolist())
        qdd_ref_(qdd_ref.tolist())
        q_(q.tolist())
        qd_(qd.tolist())
        tau_(tau.tolist())
        applied_(applied.tolist())
        x_tip_ref(tip_position_fast(q_ref, tool).tolist())
        x_tip(tip_position_fast(q, tool).tolist())
        e_mech(energy)
        for name, append, per_joint in diagnostics:
            value = diag[name]
            if per_joint:
                append(value.tolist() if isinstance(value, np.ndarray) else list(value))
            else:
                append(float(value))
        if not math.isfinite(float(q_next.sum() + qd_next.sum())):
            raise ValueError(f"plant state became non-finite at t = {t + period:.6g} s")
        q, qd = q_next, qd_next


def _result(layout, columns, controller, plant, period) -> SimResult:
    data, units = layout.build(columns)
    n = len(data)
    meta = {"controller": getattr(controller, "name", type(controller).__name__), "period": period,
            "duration": n * period, "plant": plant.params}
    return SimResult(data, units, meta)
