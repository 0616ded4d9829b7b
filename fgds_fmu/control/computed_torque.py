"""Computed-torque method (CTM), the paper's Case I baseline.

    τ = H(q)·(q̈_d + Kd·ė + Kp·e) + V(q, q̇) + G(q) + Jᵀ(q)·F_e,   e = q_d − q

with the nominal model and the paper's gains Kp = [10 8 50] 1/s², Kd = [5 5 25] 1/s
(Section IV.A). With an exact model the error obeys ë + Kd·ė + Kp·e = 0; with a wrong
model (friction, mass errors) it is driven by H⁻¹·Δ and settles at Δ/(H·Kp) — which is
the sensitivity to modelling errors that the paper shows.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..model.kinematics import TOOL_OFFSET_DEFAULT, tip_jacobian_fast
from .base import Controller, as_positive_vector


@dataclass(frozen=True)
class CTMParams:
    kp: tuple[float, float, float] = (10.0, 8.0, 50.0)  # 1/s², Section IV.A
    kd: tuple[float, float, float] = (5.0, 5.0, 25.0)  # 1/s, Section IV.A
    period: float = 1e-3  # s (CTM is memoryless; kept for the FMU's parameter set)


class ComputedTorqueController(Controller):
    """Computed torque with the nominal ``model`` (``inverse_dynamics(q, qd, qdd)``)."""

    name = "ctm"

    def __init__(self, model, params: CTMParams | None = None, tool_offset: float = TOOL_OFFSET_DEFAULT):
        self.params = p = params or CTMParams()
        self._kp = as_positive_vector(p.kp, "kp").tolist()
        self._kd = as_positive_vector(p.kd, "kd").tolist()
        as_positive_vector(p.period, "period")
        self.model = model
        self.tool_offset = float(tool_offset)
        self.reset()

    def reset(self) -> None:
        self._last_tau = [0.0, 0.0, 0.0]

    def step(self, q, qd, q_ref, qd_ref, qdd_ref, f_e=None) -> np.ndarray:
        (ql, vl, qr, vr, a), f_e = self._check_inputs(q, qd, q_ref, qd_ref, qdd_ref, f_e)
        kp, kd = self._kp, self._kd
        accel = [a[j] + kd[j] * (vr[j] - vl[j]) + kp[j] * (qr[j] - ql[j]) for j in range(3)]
        tau = self.model.inverse_dynamics(ql, vl, accel)
        if f_e is not None:
            tau = tau + tip_jacobian_fast(ql, self.tool_offset).T @ f_e
        self._last_tau = tau.tolist()
        return tau

    def get_state(self) -> dict:
        return {"last_tau": list(self._last_tau)}

    def set_state(self, state: dict) -> None:
        try:
            last = [float(v) for v in state["last_tau"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a CTM controller state: {exc!r}") from None
        if len(last) != 3:
            raise ValueError("CTM controller state must hold 3 efforts")
        self._last_tau = last

    def describe(self) -> dict:
        return {"controller": self.name, **asdict(self.params)}
