"""One run of a sweep: a sample and a controller in, one flat result row out.

A run never raises: any exception (a diverging plant, a missing FMU back end, a bug) is
caught into ``failed=True`` with ``reason`` = the exception type and message, so one bad
sample costs one row, not the sweep. :func:`run_batch` is what an executor ships to a
worker: several runs per task to keep scheduling overhead small against the runs.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control import make_controller
from ..model import PlantParams, PSMPlant
from ..sim import simulate
from .box import FACTORS, OFFSET_TO_SI, PLANT_FACTORS, sampled_trajectory

#: python: fgds_fmu.sim with the Python plant; fmu: the FMUs with the law's pythonfmu
#: controller on the Python master loop; native: the FMUs with the law's C controller on
#: the master's C loop (fgds_fmu.cosim.c_loop), for the laws with a native FMU.
BACKENDS = ("python", "fmu", "native")

#: What identifies a run in a results file (resume skips rows with a key already present).
KEY_FIELDS = ("sample", "controller", "backend", "seed", "box_hash")
METRIC_FIELDS = (
    "rms_tip_x_m", "rms_tip_y_m", "rms_tip_z_m",  # RMS Cartesian tool-tip error, RCM frame
    "rms_q1_rad", "rms_q2_rad", "rms_q3_m",  # RMS joint error q − q_ref
    "peak_tau1_Nm", "peak_tau2_Nm", "peak_tau3_N",  # max |commanded effort|
    "theorem1_margin_per_s",  # FGDS only: min over the run of Theorem 1's ζ (> 0 = bound holds)
)
#: Columns of a results row, in file order.
ROW_FIELDS = (KEY_FIELDS + ("duration_s", "period_s") + tuple(f.name for f in FACTORS)
              + METRIC_FIELDS + ("failed", "reason", "wall_s"))


@dataclass(frozen=True)
class RunSpec:
    """Everything one run depends on: the sample (from :func:`.sampling.draw`) and the set-up."""

    sample: dict
    controller: str
    backend: str
    seed: int
    box_hash: str
    duration: float  # s
    period: float  # s
    params: Any = None  # the law's parameters (e.g. FGDSParams); None: its defaults (fgds tune sets them)

    def key(self) -> tuple:
        """The run's identity in a results file (:data:`KEY_FIELDS`)."""
        return (self.sample["sample"], self.controller, self.backend, self.seed, self.box_hash)


def _setup(spec: RunSpec):
    """The plant settings, reference trajectory and initial state of a spec's sample."""
    s = spec.sample
    plant = {name: s[name] for name in PLANT_FACTORS}
    traj = sampled_trajectory(s["trajectory_amplitude_scale"], s["trajectory_frequency_scale"])
    q0 = traj.sample(0.0)[0] + s["initial_offset"] * OFFSET_TO_SI
    return plant, traj, q0, np.zeros(3)


def _simulate(spec: RunSpec):
    """The SimResult of a spec on the python or fmu backend: plant, trajectory and start
    from the sample."""
    plant, traj, q0, qd0 = _setup(spec)
    if spec.backend == "python":
        ctl = make_controller(spec.controller, params=spec.params, period=spec.period)
        return simulate(ctl, PSMPlant(PlantParams(**plant)), traj, spec.duration, spec.period, q0=q0, qd0=qd0)
    if spec.backend in ("fmu", "native"):
        # Imported here: it needs fmpy and the built FMUs, which the python backend does not.
        from ..cosim.closed_loop import law_fmu_parameters, simulate_fmu

        native = spec.backend == "native"
        return simulate_fmu(spec.controller, plant=plant, trajectory=_trajectory_settings(traj), duration=spec.duration,
                            period=spec.period, q0=q0.tolist(), qd0=qd0.tolist(), native=native,
                            loop="c" if native else "python", cache_fmus=True,
                            controller_params=law_fmu_parameters(spec.params) if spec.params is not None else None)
    raise ValueError(f"unknown backend {spec.backend!r}; choose one of {', '.join(BACKENDS)}")


def _trajectory_settings(traj) -> dict:
    return {"center": traj.center, "amplitude": traj.amplitude, "frequency": traj.frequency, "phase": traj.phase}


def _metrics(spec: RunSpec) -> list[float]:
    """The values of :data:`METRIC_FIELDS` of a spec's closed loop. The native backend
    computes them from the C loop's table (:func:`.native.native_metrics`: the same values
    as through ``simulate_fmu``'s SimResult, without building it)."""
    if spec.backend == "native":
        from ..cosim.closed_loop import law_fmu_parameters
        from .native import native_metrics

        plant, traj, q0, qd0 = _setup(spec)
        return native_metrics(spec.controller, plant, _trajectory_settings(traj), q0.tolist(), qd0.tolist(),
                              spec.duration, spec.period,
                              law_fmu_parameters(spec.params) if spec.params is not None else None)
    return result_metrics(_simulate(spec))


def result_metrics(result) -> list[float]:
    """The values of :data:`METRIC_FIELDS` of a closed loop's SimResult."""
    tip, joint, effort = result.rms_tip_error(), result.rms_joint_error(), result.peak_effort()
    names = result.data.dtype.names
    margin = float(np.min(result.data["zeta"])) if "zeta" in names else math.nan
    return [*map(float, tip), *map(float, joint), *map(float, effort), margin]


def base_row(spec: RunSpec) -> dict:
    """The row's key, set-up and sample columns; metrics NaN, not failed."""
    row = {"sample": spec.sample["sample"], "controller": spec.controller, "backend": spec.backend,
           "seed": spec.seed, "box_hash": spec.box_hash, "duration_s": spec.duration, "period_s": spec.period}
    row.update({f.name: spec.sample[f.name] for f in FACTORS})
    row.update({m: math.nan for m in METRIC_FIELDS})
    row.update(failed=False, reason="", wall_s=math.nan)
    return row


#: Longest reason kept (characters): enough for any message, not for a dumped array.
MAX_REASON = 500


def failed_row(spec: RunSpec, reason: str) -> dict:
    """The row of a run that did not finish, with its reason on one line."""
    row = base_row(spec)
    row.update(failed=True, reason=" ".join(reason.split())[:MAX_REASON])
    return row


def run_one(spec: RunSpec) -> dict:
    """Run one closed loop and return its row (see :data:`ROW_FIELDS`); never raises."""
    t0 = time.perf_counter()
    try:
        metrics = _metrics(spec)
    except Exception as exc:  # noqa: BLE001 - a run's failure is data, whatever it is
        row = failed_row(spec, f"{type(exc).__name__}: {exc}")
    else:
        row = base_row(spec)
        row.update(zip(METRIC_FIELDS, metrics))
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_batch(specs: list[RunSpec]) -> list[dict]:
    """Several runs in one task; one row each, in order."""
    return [run_one(s) for s in specs]
