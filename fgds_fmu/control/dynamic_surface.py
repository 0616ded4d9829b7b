"""The Fuzzy Gain Dynamic Surface (FGDS) controller, eqs. (8)-(22) of the paper.

Per control period T, with measured x1 = q, x2 = q̇ and reference x_d1, x_d2:

    S1   = x1 − x_d1                              (8)
    Ṡ1   = x2 − x_d2                              (9)
    K1   = fuzzy(S1, Ṡ1)        (Table I)          III.B
    K2   = ε·K1                                   III.B
    x̄2   = −K1·S1 + x_d2                          (10)
    S2   = x2 − x2f                               (12)
    T    = Jᵀ·F_e + G + V + H·(−K2·S2 + (x̄2 − x2f)/τ2)   (15)

and the first-order filter (11), τ2·ẋ2f + x2f = x̄2 with x2f(0) = x̄2(0), is advanced by
its exact zero-order-hold solution over one period,

    x2f ← x̄2 + (x2f − x̄2)·exp(−T/τ2),

which is exact for an input held constant over the period (and stable for any T/τ2,
unlike forward Euler, which diverges for T > 2·τ2).

H, V, G come from the nominal model; H·a + V + G is evaluated as one recursive
Newton-Euler pass (pinocchio's RNEA), which is the same quantity as eq. (15) computed
term by term.

Theorem 1 asks K1 ≥ 2 + K1*, K2 ≥ 5/4 + K2*, 1/τ2 ≥ 5/4 + λ2 with K1*, K2*, λ2 > 0.
Because the fuzzy output is a convex combination of its output range (see
:mod:`.fuzzy`), K1 ∈ [K1_min, K1_max] always; so the bounds hold at every step iff
K1_min > 2, ε·K1_min > 5/4 and 1/τ2 > 5/4, which the constructor enforces. The margins
K1* = K1 − 2, K2* = K2 − 5/4, λ2 = 1/τ2 − 5/4 and ζ (eq. 28, the decay-rate bound
min(K1*, K2*, λ2)) are reported after every step.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model.kinematics import TOOL_OFFSET_DEFAULT, tip_jacobian_fast
from .base import Controller, as_positive_vector
from .fuzzy import SIGMA_DEFAULT, FuzzyGain

#: Theorem 1 (eq. 22): K1 ≥ 2 + K1*, K2 ≥ 5/4 + K2*, 1/τ2 ≥ 5/4 + λ2.
K1_BOUND = 2.0
K2_BOUND = 1.25
INV_TAU2_BOUND = 1.25
#: Sampled-loop limit: the discrete surface dynamics S ← (1 − K·T)·S need K·T well below 1.
MAX_GAIN_TIMES_PERIOD = 0.2


@dataclass(frozen=True)
class FGDSParams:
    """Design parameters of the FGDS law; per-joint values are (yaw, pitch, insertion).

    Defaults are this project's tuning for the default scenario (the paper gives none):
    the fuzzy "Big" scales are about 3× the errors seen in CTM runs, so the gain rises
    well before the error becomes large; K1 ∈ [4, 40] 1/s, ε = 1 (the paper's K2 = K1).
    """

    period: float = 1e-3  # s, control period T
    tau2: float = 0.005  # s, filter time constant of eq. (11)
    epsilon: float = 1.0  # K2 = ε·K1
    k1_min: tuple[float, float, float] = (4.0, 4.0, 4.0)  # 1/s
    k1_max: tuple[float, float, float] = (40.0, 40.0, 40.0)  # 1/s
    s1_scale: tuple[float, float, float] = (0.004, 0.004, 0.002)  # rad, rad, m
    ds1_scale: tuple[float, float, float] = (0.04, 0.04, 0.02)  # rad/s, rad/s, m/s
    sigma: float = SIGMA_DEFAULT  # width of the input Gaussians (normalised)


class TheoremBoundError(ValueError):
    """A configuration that cannot satisfy Theorem 1 (eq. 22) at every step."""


def check_theorem1(params: FGDSParams) -> dict[str, float]:
    """Worst-case Theorem 1 margins of a configuration; TheoremBoundError if any ≤ 0."""
    k1_min = as_positive_vector(params.k1_min, "k1_min")
    k1_max = as_positive_vector(params.k1_max, "k1_max")
    for name in ("period", "tau2", "epsilon"):
        v = getattr(params, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"FGDS parameter {name} must be finite and > 0, got {v!r}")
    margins = {
        "k1_star": float(k1_min.min() - K1_BOUND),
        "k2_star": float(params.epsilon * k1_min.min() - K2_BOUND),
        "lambda2": 1.0 / params.tau2 - INV_TAU2_BOUND,
    }
    problems = []
    if margins["k1_star"] <= 0:
        problems.append(f"K1 ≥ 2 + K1* with K1* > 0 needs k1_min > 2 (got min k1_min = {k1_min.min():g})")
    if margins["k2_star"] <= 0:
        problems.append(
            f"K2 = ε·K1 ≥ 5/4 + K2* with K2* > 0 needs ε·k1_min > 1.25 "
            f"(got ε = {params.epsilon:g}, min k1_min = {k1_min.min():g})")
    if margins["lambda2"] <= 0:
        problems.append(f"1/τ2 ≥ 5/4 + λ2 with λ2 > 0 needs τ2 < 0.8 s (got τ2 = {params.tau2:g} s)")
    if problems:
        raise TheoremBoundError("FGDS configuration violates Theorem 1 (eq. 22): " + "; ".join(problems))
    k_times_t = float(max(k1_max.max(), params.epsilon * k1_max.max()) * params.period)
    if k_times_t > MAX_GAIN_TIMES_PERIOD:
        raise TheoremBoundError(
            f"FGDS gains too high for the control period: max(K1, K2)·T = {k_times_t:.3g} > "
            f"{MAX_GAIN_TIMES_PERIOD} (lower k1_max or epsilon, or shorten the period)")
    margins["zeta"] = min(margins.values())
    return margins


def theorem1_margin(k1, k2, tau2: float):
    """ζ of eq. (28) per sample: min(K1 − 2, K2 − 5/4, 1/τ2 − 5/4), the gains (1/s) given
    per sample and joint (shape (n, 3)) — the bound on the decay rate of Theorem 1."""
    k1, k2 = np.asarray(k1, dtype=float), np.asarray(k2, dtype=float)
    return np.minimum(np.minimum(k1.min(axis=-1) - K1_BOUND, k2.min(axis=-1) - K2_BOUND),
                      1.0 / tau2 - INV_TAU2_BOUND)


class FGDSController(Controller):
    """FGDS torque controller for the PSM joints 1-3 (the paper's Case II).

    ``model``: the nominal model, any object with ``inverse_dynamics(q, qd, qdd)`` returning
    H·q̈ + V + G (e.g. :class:`fgds_fmu.model.RigidBodyModel`). ``tool_offset`` (m) places
    the tip at which F_e acts.
    """

    name = "fgds"

    def __init__(self, model, params: FGDSParams | None = None, tool_offset: float = TOOL_OFFSET_DEFAULT):
        self.params = p = params or FGDSParams()
        self.design_margins = check_theorem1(p)
        self.model = model
        self.tool_offset = float(tool_offset)
        self.fuzzy = FuzzyGain(p.s1_scale, p.ds1_scale, p.k1_min, p.k1_max, p.sigma)
        self._decay = math.exp(-p.period / p.tau2)
        self._inv_tau2 = 1.0 / p.tau2
        self._eps = float(p.epsilon)
        self._lambda2 = 1.0 / p.tau2 - INV_TAU2_BOUND
        self.reset()

    def reset(self) -> None:
        self._x2f = [0.0, 0.0, 0.0]
        self._initialised = False
        self._last = {"K1": [0.0] * 3, "K2": [0.0] * 3, "S1": [0.0] * 3, "S2": [0.0] * 3,
                      "x2f": [0.0] * 3, "tau": [0.0] * 3}

    def step(self, q, qd, q_ref, qd_ref, qdd_ref, f_e=None) -> np.ndarray:
        (ql, vl, qrl, vrl, _), f_e = self._check_inputs(q, qd, q_ref, qd_ref, qdd_ref, f_e)
        s1 = [ql[0] - qrl[0], ql[1] - qrl[1], ql[2] - qrl[2]]  # (8)
        ds1 = [vl[0] - vrl[0], vl[1] - vrl[1], vl[2] - vrl[2]]  # (9)
        k1 = self.fuzzy.gains(s1, ds1)  # Table I
        x2f = self._x2f if self._initialised else None
        eps, inv_tau2, decay = self._eps, self._inv_tau2, self._decay
        k2, s2, accel, x2f_used, x2f_next = [], [], [], [], []
        for j in range(3):
            xbar2 = -k1[j] * s1[j] + vrl[j]  # (10)
            xf = xbar2 if x2f is None else x2f[j]  # (11): x2f(0) = x̄2(0)
            s2j = vl[j] - xf  # (12)
            k2j = eps * k1[j]
            k2.append(k2j)
            s2.append(s2j)
            accel.append(-k2j * s2j + (xbar2 - xf) * inv_tau2)  # bracket of (15)
            x2f_used.append(xf)
            x2f_next.append(xbar2 + (xf - xbar2) * decay)  # exact ZOH update of (11)
        tau = self.model.inverse_dynamics(ql, vl, accel)  # G + V + H·(...) of (15)
        if f_e is not None:
            tau = tau + tip_jacobian_fast(ql, self.tool_offset).T @ f_e
        self._x2f = x2f_next
        self._initialised = True
        self._last = {"K1": k1, "K2": k2, "S1": s1, "S2": s2, "x2f": x2f_used, "tau": tau.tolist()}
        return tau

    # -- Theorem 1 margins --------------------------------------------------------------
    def margins(self) -> dict[str, float]:
        """Theorem 1 margins of the last step: min over joints of K1 − 2, K2 − 5/4; λ2; ζ."""
        k1s = min(self._last["K1"]) - K1_BOUND
        k2s = min(self._last["K2"]) - K2_BOUND
        return {"k1_star": k1s, "k2_star": k2s, "lambda2": self._lambda2, "zeta": min(k1s, k2s, self._lambda2)}

    @property
    def last_step(self) -> dict[str, list[float]]:
        """K1, K2, S1, S2, x2f and tau of the last step as lists of floats, without copies
        (read them, do not modify them)."""
        return self._last

    @property
    def diagnostics(self) -> dict:
        out: dict[str, list[float] | float] = {k: v for k, v in self._last.items() if k != "tau"}
        out["zeta"] = self.margins()["zeta"] if self._initialised else self.design_margins["zeta"]
        return out

    # -- state --------------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"x2f": list(self._x2f), "initialised": self._initialised,
                "last": {k: list(v) for k, v in self._last.items()}}

    def set_state(self, state: dict) -> None:
        try:
            x2f = [float(v) for v in state["x2f"]]
            initialised = bool(state["initialised"])
            last = {k: [float(v) for v in state["last"][k]] for k in self._last}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not an FGDS controller state: {exc!r}") from None
        if len(x2f) != 3 or not all(map(math.isfinite, x2f)) or any(len(v) != 3 for v in last.values()):
            raise ValueError("FGDS controller state must hold 3 finite values per signal")
        self._x2f, self._initialised, self._last = x2f, initialised, last

    def describe(self) -> dict:
        """Parameters and design margins, e.g. for result metadata."""
        return {"controller": self.name, **asdict(self.params), "design_margins": self.design_margins}
