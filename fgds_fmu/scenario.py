"""The default scenario of the paper's experiment (Section IV) and the Table II run.

The paper does not give its trajectory, tool-tip point or sample time; ours, all named
parameters with defaults:
* trajectory: :class:`fgds_fmu.trajectory.SinusoidTrajectory` defaults (all three joints,
  0.2-0.25 Hz, starting at rest), 10 s;
* control period 1 ms; plant: :class:`fgds_fmu.model.PlantParams` defaults (WPI-derived
  rigid body + friction + cable Stribeck + springs + stops, no external disturbance);
* nominal model: :data:`fgds_fmu.model.NOMINAL_INERTIA` (a different identification);
* tool tip: 0.4162 m along the shaft (LND 400006).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .control import make_controller
from .model import EFFORT_MAX, PlantParams, PSMPlant
from .sim import SimResult, simulate
from .trajectory import SinusoidTrajectory

#: Table II of the paper: RMS Cartesian position error of the tool tip (m).
PAPER_TABLE2 = {"ctm": {"x": 0.0160, "y": 0.0022, "z": 0.0342},
                "fgds": {"x": 0.0041, "y": 0.0002, "z": 0.0044}}


@dataclass(frozen=True)
class Scenario:
    duration: float = 10.0  # s
    period: float = 1e-3  # s
    plant: PlantParams = field(default_factory=PlantParams)
    trajectory: Any = field(default_factory=SinusoidTrajectory)  # anything with sample(t)

    def run(self, controller: str) -> SimResult:
        """One closed-loop run of the named controller (a name of fgds_fmu.control.registry)."""
        ctl = make_controller(controller, period=self.period)
        return simulate(ctl, PSMPlant(self.plant), self.trajectory, self.duration, self.period)


def _xyz(v) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def table2(scenario: Scenario | None = None) -> dict:
    """Case I (CTM) and Case II (FGDS) on the scenario, in the ``fgds table2 --json`` layout."""
    scenario = scenario or Scenario()
    runs = {name: scenario.run(name) for name in ("ctm", "fgds")}
    out: dict = {"paper": PAPER_TABLE2}
    for name, r in runs.items():
        out[name] = _xyz(r.rms_tip_error())
    fg = runs["fgds"]
    ratio = runs["ctm"].rms_tip_error() / fg.rms_tip_error()
    out["ratio_ctm_over_fgds"] = _xyz(ratio)
    out["peak_effort"] = {n: r.peak_effort().tolist() for n, r in runs.items()}
    out["effort_max"] = EFFORT_MAX.tolist()
    k1 = fg.joint("K1")
    out["fgds_k1_range"] = {"min": k1.min(axis=0).tolist(), "max": k1.max(axis=0).tolist()}
    out["fgds_theorem1_min_margin"] = float(np.min(fg.data["zeta"]))
    out["scenario"] = {"duration_s": scenario.duration, "period_s": scenario.period,
                       "trajectory": repr(scenario.trajectory)}
    return out
