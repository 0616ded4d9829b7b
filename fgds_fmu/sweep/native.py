"""The native backend's run: the law's C controller FMU, PSMPlant.fmu and Trajectory.fmu on
the master's C loop, reduced to what a sweep row needs.

The closed loop is :func:`fgds_fmu.cosim.closed_loop.simulate_fmu`'s (the same system from
:func:`~fgds_fmu.cosim.closed_loop.psm_system`, the same C loop, the same values at every
step); what is cut is the work around it that a row never reads:

* the system (components, connections, recordings) is built once per process and law and
  run again with each sample's parameters, instead of being built, parsed and validated
  per run;
* only the outputs the metrics read are recorded (q_ref, q, tau, x_tip and, for FGDS, K1
  and K2), so the loop fetches and stores fewer values per step;
* the metrics are computed from the master's float table directly, without the
  :class:`~fgds_fmu.sim.SimResult` of every closed-loop column that ``simulate_fmu``
  builds (renaming, the reference tip and the Theorem 1 margin of every row, units).

The metrics are those of :func:`.run.run_one` on ``simulate_fmu``'s result, by the same
numpy operations on the same values, so they are equal bit for bit (tested).
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..model.kinematics import tip_positions

#: (law, parameter names of plant, trajectory, controller) → (file stamps, CoSimulation)
_SYSTEMS: dict[tuple, tuple] = {}

#: What the metrics read, per component: the recorded outputs of a native run.
_RECORDED = {"trajectory": ("q_ref",), "plant": ("q", "x_tip"), "controller": ("tau", "K1", "K2")}


def _joint(name: str) -> list[str]:
    return [f"{name}[{i}]" for i in (1, 2, 3)]


def _stamp(paths) -> tuple:
    """(size, mtime) of each file: a rebuilt FMU is another system (its value references)."""
    out = []
    for p in paths:
        st = os.stat(p)
        out.append((st.st_size, st.st_mtime_ns))
    return tuple(out)


def _system(controller: str, pp: dict, tp: dict, cp: dict):
    """The closed-loop system of ``controller`` with these parameters, built on first use
    and reused (with the new values) while the FMU files and parameter names are the same."""
    from ..cosim.closed_loop import FMU_DIR, controller_fmu_path, psm_system

    paths = (controller_fmu_path(controller, FMU_DIR, native=True), FMU_DIR / "PSMPlant.fmu",
             FMU_DIR / "Trajectory.fmu")
    key = (controller, tuple(pp), tuple(tp), tuple(cp))
    stamp = _stamp(paths)
    cached = _SYSTEMS.get(key)
    if cached is not None and cached[0] == stamp:
        sim = cached[1]
        # The names were validated when the system was built: only the values change.
        for name, values in (("plant", pp), ("trajectory", tp), ("controller", cp)):
            sim.components[name].parameters = dict(values)
        return sim
    sim = psm_system(paths[0], paths[1], paths[2], pp, tp, cp, loop="c", cache_fmus=True)
    sim.recorded = [(c, v) for c, names in _RECORDED.items() for n in names for v in _joint(n)
                    if f"{n}[1]" in sim.components[c].variables]
    _SYSTEMS[key] = (stamp, sim)
    return sim


def native_metrics(controller: str, plant: dict, trajectory: dict, q0, qd0, duration: float, period: float,
                   controller_params: dict | None = None) -> list[float]:
    """The closed loop on the native backend and its row's metrics, in
    :data:`.run.METRIC_FIELDS` order: RMS tip error X/Y/Z (m), RMS joint error, peak |tau|
    and the minimum Theorem 1 margin (NaN for a law without K1/K2). Arguments as
    :func:`fgds_fmu.cosim.closed_loop.simulate_fmu`'s (``plant``: PlantParams fields,
    ``trajectory``: SinusoidTrajectory fields)."""
    from ..cosim.closed_loop import parameter_value
    from ..fmu.start_values import plant_parameters, trajectory_parameters
    from ..model.plant import PlantParams

    pp = plant_parameters(plant, q0, qd0)
    tp = trajectory_parameters(trajectory)
    cp = {**(controller_params or {}), "period": period}
    sim = _system(controller, pp, tp, cp)
    variables = sim.components["controller"].variables
    tau2 = parameter_value(sim, "controller", "tau2") if "tau2" in variables else None
    raw = sim.run(stop_time=duration, step=period)
    names = raw.data.dtype.names
    assert names is not None  # the master's structured view of its float table
    table = raw.data.view(np.float64).reshape(len(raw.data), len(names))
    col = {n: i for i, n in enumerate(names)}

    def joint(comp: str, name: str) -> np.ndarray:
        # (N, 3), C order like SimResult.joint's: the same summation order in the means
        return np.column_stack([table[:, col[f"{comp}.{v}"]] for v in _joint(name)])

    q_ref, q = joint("trajectory", "q_ref"), joint("plant", "q")
    tool = float(pp.get("tool_offset", PlantParams().tool_offset))
    tip = np.sqrt(np.mean((joint("plant", "x_tip") - tip_positions(q_ref, tool)) ** 2, axis=0))
    rms_q = np.sqrt(np.mean((q - q_ref) ** 2, axis=0))
    peak = np.max(np.abs(joint("controller", "tau")), axis=0)
    margin = math.nan
    if tau2 is not None and "controller.K1[1]" in col and "controller.K2[1]" in col:
        from ..control.dynamic_surface import theorem1_margin

        margin = float(np.min(theorem1_margin(joint("controller", "K1"), joint("controller", "K2"), tau2)))
    return [*map(float, tip), *map(float, rms_q), *map(float, peak), margin]
