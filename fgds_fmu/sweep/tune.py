"""``fgds tune``: FGDS parameters for the worst case over an uncertainty box, at no more peak
effort than the dVRK PID, and the answer to "does FGDS, tuned, beat the stiff PID?".

The search runs on the sweep's machinery: box samples (:func:`.sampling.draw`), one
:class:`.run.RunSpec` per run, :func:`.run.run_one` on a dask cluster. FGDS runs on the
native backend (the C controller FMU on the master's C loop), the PID on the Python one
(it has no C FMU).

Search space (7 numbers, each mapped from [0, 1], log-scaled where marked):

* ``k1_max[j]`` per joint, 5 … 200 1/s (log), capped so that max(K1, K2)·T ≤ 0.2;
* ``k1_min = max(2.1, ρ·k1_max)`` with ρ in 0.05 … 1 (one for all joints);
* ``epsilon`` 0.6 … 4 (log), so ε·k1_min ≥ 1.26 > 5/4;
* ``tau2`` 1 … 50 ms (log);
* one factor, 0.25 … 4 (log), on both fuzzy "Big" scales (``s1_scale``, ``ds1_scale``).

Every point of the space satisfies Theorem 1 (eq. 22) by construction; each candidate is
still checked with :func:`fgds_fmu.control.check_theorem1`. The cost of a candidate is the
worst, over the tuning samples, of the RMS tool-tip error's norm (m), plus a penalty of
1 + the largest relative excess when, on any joint, its peak effort over the samples
exceeds the effort budget, and 1 per failed run. The budget of a joint is the PID's peak
effort over the same samples, capped at the actuator limit ftmax: the same actuators. Powell's
method (scipy.optimize.minimize, bounded) searches from the default parameters for
``evaluations`` candidates. The result is then checked on fresh samples (the next seed)
against the default FGDS, CTM and the PID.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..control import FGDSParams, check_theorem1
from ..model.kinematics import EFFORT_MAX
from .box import Box
from .run import RunSpec, run_one
from .sampling import draw

#: (name, low, high, log-scaled) of the search space, in the order of the vector.
SPACE = (("k1_max[1]", 5.0, 200.0, True), ("k1_max[2]", 5.0, 200.0, True), ("k1_max[3]", 5.0, 200.0, True),
         ("k1_min_ratio", 0.05, 1.0, False), ("epsilon", 0.6, 4.0, True), ("tau2", 1e-3, 0.05, True),
         ("fuzzy_scale", 0.25, 4.0, True))
K1_MIN_FLOOR = 2.1  # 1/s, above Theorem 1's 2
PENALTY = 1.0  # m, far above any tracking error of a working controller


def _value(u: float, lo: float, hi: float, log: bool) -> float:
    u = min(max(float(u), 0.0), 1.0)
    return lo * (hi / lo) ** u if log else lo + (hi - lo) * u


def _coordinate(v: float, lo: float, hi: float, log: bool) -> float:
    return math.log(v / lo) / math.log(hi / lo) if log else (v - lo) / (hi - lo)


def params_of(u, period: float = 1e-3, base: FGDSParams | None = None) -> FGDSParams:
    """The FGDS parameters of a point u ∈ [0, 1]^7 of :data:`SPACE`."""
    base = base or FGDSParams()
    v = [_value(x, lo, hi, log) for x, (_, lo, hi, log) in zip(u, SPACE)]
    epsilon, tau2, scale = v[4], v[5], v[6]
    cap = 0.2 / (period * max(1.0, epsilon)) * (1 - 1e-9)  # max(K1, K2)·T ≤ 0.2
    k1_max = tuple(min(k, cap) for k in v[:3])
    k1_min = tuple(max(K1_MIN_FLOOR, v[3] * k) for k in k1_max)
    return replace(base, period=period, k1_max=k1_max, k1_min=k1_min, epsilon=epsilon, tau2=tau2,
                   s1_scale=tuple(scale * s for s in base.s1_scale),
                   ds1_scale=tuple(scale * s for s in base.ds1_scale))


def default_point() -> np.ndarray:
    """The point of :data:`SPACE` nearest the default FGDSParams (this project's tuning)."""
    d = FGDSParams()
    values = [*d.k1_max, min(d.k1_min) / max(d.k1_max), d.epsilon, d.tau2, 1.0]
    return np.array([min(max(_coordinate(v, lo, hi, log), 0.0), 1.0) for v, (_, lo, hi, log) in zip(values, SPACE)])


@dataclass
class Evaluation:
    """What a set of runs of one controller gave (errors in m, efforts in N·m / N)."""

    tip_norm: list[float]  # per sample: norm of the RMS tool-tip error (X, Y, Z)
    peak: list[list[float]]  # per sample: peak |τ| per joint
    failed: int = 0
    reasons: list[str] = field(default_factory=list)

    @property
    def worst(self) -> float:
        return max(self.tip_norm) if self.tip_norm else math.nan

    @property
    def median(self) -> float:
        return float(np.median(self.tip_norm)) if self.tip_norm else math.nan


def _evaluation(rows: list[dict]) -> Evaluation:
    ev = Evaluation([], [])
    for r in rows:
        if r["failed"]:
            ev.failed += 1
            ev.reasons.append(r["reason"])
            continue
        ev.tip_norm.append(math.sqrt(r["rms_tip_x_m"] ** 2 + r["rms_tip_y_m"] ** 2 + r["rms_tip_z_m"] ** 2))
        ev.peak.append([r["peak_tau1_Nm"], r["peak_tau2_Nm"], r["peak_tau3_N"]])
    return ev


class Runner:
    """Runs specs on a dask client, or in this process when there is none."""

    def __init__(self, client=None):
        self.client = client

    def __call__(self, specs: list[RunSpec]) -> list[dict]:
        if self.client is None:
            return [run_one(s) for s in specs]
        return self.client.gather(self.client.map(run_one, specs, pure=False))


def _specs(samples, controller, backend, params, duration, period, box_hash) -> list[RunSpec]:
    return [RunSpec(s, controller, backend, 0, box_hash, duration, period, params) for s in samples]


@dataclass
class Candidate:
    """One searched point: its cost (m, penalties included), worst RMS tip-error norm (m),
    largest relative excess over the effort budget (≤ 0: within it) and failed runs."""

    u: np.ndarray
    cost: float
    worst: float
    excess: float
    failed: int

    @property
    def feasible(self) -> bool:
        return self.excess <= 0.0 and self.failed == 0 and math.isfinite(self.worst)


@dataclass
class TuneResult:
    params: FGDSParams
    best: Candidate  # the chosen candidate: the lowest worst error within the budget, else the lowest cost
    evaluations: int
    theorem1: dict
    check: dict  # label -> Evaluation on the check samples
    budget: list[float]  # per joint: the PID's peak effort over the tuning samples, capped at ftmax
    check_budget: list[float]  # the same over the check samples
    history: list[Candidate]  # every candidate, in order


def tune(box: Box, samples: int = 12, check_samples: int = 24, seed: int = 0, duration: float = 5.0,
         period: float = 1e-3, evaluations: int = 120, runner: Runner | None = None, progress=None) -> TuneResult:
    """Search :data:`SPACE` (module docstring) and check the result; ``progress(i, cost,
    best)`` is called after each candidate."""
    from scipy.optimize import minimize

    runner = runner or Runner()
    if samples < 1 or check_samples < 1 or evaluations < 1:
        raise ValueError("samples, check_samples and evaluations must be >= 1")
    box_hash = box.digest()
    tune_samples = [draw(box, i, seed) for i in range(samples)]
    check_set = [draw(box, i, seed + 1) for i in range(check_samples)]

    def budget(sample_set) -> tuple[list[float], Evaluation]:
        pid = _evaluation(runner(_specs(sample_set, "pid", "python", None, duration, period, box_hash)))
        if pid.failed:
            raise RuntimeError(f"a PID reference run failed: {pid.reasons[0]}")
        return [min(max(pk[j] for pk in pid.peak), EFFORT_MAX[j]) for j in range(3)], pid

    tune_budget, _ = budget(tune_samples)
    history: list[Candidate] = []

    def cost(u) -> float:
        if len(history) >= evaluations:
            return min(c.cost for c in history) + 1.0  # budget spent: nothing new is run
        p = params_of(u, period)
        try:
            check_theorem1(p)
        except ValueError:
            cand = Candidate(np.array(u, dtype=float), 10 * PENALTY, math.inf, math.inf, 0)
        else:
            ev = _evaluation(runner(_specs(tune_samples, "fgds", "native", p, duration, period, box_hash)))
            excess = max(max(pk[j] for pk in ev.peak) / tune_budget[j] - 1.0 for j in range(3)) if ev.peak else math.inf
            c = (ev.worst if ev.tip_norm else PENALTY) + PENALTY * ev.failed
            if excess > 0:
                c += PENALTY * (1.0 + excess)
            cand = Candidate(np.array(u, dtype=float), c, ev.worst, excess, ev.failed)
        history.append(cand)
        if progress:
            progress(len(history), cand.cost, min(h.cost for h in history))
        return cand.cost

    minimize(cost, default_point(), method="Powell", bounds=[(0.0, 1.0)] * len(SPACE),
             options={"maxfev": evaluations, "xtol": 1e-3, "ftol": 1e-4})
    feasible = [c for c in history if c.feasible]
    best = min(feasible, key=lambda c: c.worst) if feasible else min(history, key=lambda c: c.cost)
    tuned = params_of(best.u, period)
    check_budget, pid = budget(check_set)
    check = {"FGDS tuned": _evaluation(runner(_specs(check_set, "fgds", "native", tuned, duration, period, box_hash))),
             "FGDS default": _evaluation(runner(_specs(check_set, "fgds", "native", None, duration, period, box_hash))),
             "CTM": _evaluation(runner(_specs(check_set, "ctm", "native", None, duration, period, box_hash))),
             "dVRK PID": pid}
    return TuneResult(tuned, best, len(history), check_theorem1(tuned), check, tune_budget, check_budget, history)


def peak_over_samples(ev: Evaluation) -> list[float]:
    """Per joint, the largest peak effort over the samples (N·m, N·m, N)."""
    return [max(pk[j] for pk in ev.peak) if ev.peak else math.nan for j in range(3)]


__all__ = ["SPACE", "Candidate", "Evaluation", "Runner", "TuneResult", "default_point", "params_of", "peak_over_samples", "tune"]
