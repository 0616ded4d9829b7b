"""The dVRK's default PSM joint PID, as the industry baseline.

Gains and tolerances from ``jhu-dvrk/sawIntuitiveResearchKit:share/pid/sawControllersPID-PSM.json``
and the law of ``jhu-saw/sawControllers:core/components/code/mtsPID.cpp`` (see also
``docs/model_parameters.md`` §5):

    e = q_d − q,  ė = q̇_d − q̇,  τ = Kp·e + Kd·ė + Ki·∫e,  τ clamped to ±EffortMax

with Kp = 120 / 120 / 6000, Kd = 6 / 5 / 200, Ki = 0 (N·m/rad, N·m·s/rad; N/m, N·s/m), no
gravity compensation or feed-forward (the json's defaults), the effort clamp at ftmax
(PSM.json) and the tracking-error check: |e| above 0.5 rad / 0.5 rad / 0.05 m disables the
PID (zero effort) until :meth:`reset` or :meth:`enable`, as mtsPID does. The clamp is the
dVRK's behaviour, not a silent one: ``diagnostics['saturated']`` reports it per joint.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..model.kinematics import EFFORT_MAX
from .base import Controller, as_positive_vector


@dataclass(frozen=True)
class PIDParams:
    kp: tuple[float, float, float] = (120.0, 120.0, 6000.0)
    kd: tuple[float, float, float] = (6.0, 5.0, 200.0)
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)
    i_limit: tuple[float, float, float] = (1.0, 1.0, 1.0)  # clamp of Ki·∫e (N·m, N·m, N)
    tracking_tolerance: tuple[float, float, float] = (0.5, 0.5, 0.05)  # rad, rad, m
    effort_max: tuple[float, float, float] = tuple(EFFORT_MAX)
    period: float = 1e-3  # s, integration step of ∫e


class PIDController(Controller):
    name = "pid"

    def __init__(self, model=None, params: PIDParams | None = None):
        # ``model`` is accepted for a uniform constructor; the dVRK PID uses no model.
        self.params = p = params or PIDParams()
        self._kp = as_positive_vector(p.kp, "kp")
        self._kd = as_positive_vector(p.kd, "kd")
        self._ki = np.broadcast_to(np.asarray(p.ki, float), (3,)).copy()
        if not np.isfinite(self._ki).all() or (self._ki < 0).any():
            raise ValueError(f"ki must be finite and >= 0, got {self._ki.tolist()}")
        self._i_limit = as_positive_vector(p.i_limit, "i_limit")
        self._tol = as_positive_vector(p.tracking_tolerance, "tracking_tolerance")
        self._effort_max = as_positive_vector(p.effort_max, "effort_max")
        self._period = float(as_positive_vector(p.period, "period")[0])
        self.reset()

    def reset(self) -> None:
        self._integral = np.zeros(3)
        self.enabled = True
        self._saturated = np.zeros(3, dtype=bool)
        self._tracking_error = np.zeros(3)

    def enable(self) -> None:
        """Re-enable after a tracking-error disable (the integral restarts from zero)."""
        self._integral = np.zeros(3)
        self.enabled = True

    def step(self, q, qd, q_ref, qd_ref, qdd_ref, f_e=None) -> np.ndarray:
        rows, _ = self._check_inputs(q, qd, q_ref, qd_ref, qdd_ref, f_e)
        q, qd, q_ref, qd_ref = (np.array(r) for r in rows[:4])
        e = q_ref - q
        self._tracking_error = e
        if self.enabled and (np.abs(e) > self._tol).any():
            self.enabled = False  # mtsPID: tracking error above tolerance disables the PID
        if not self.enabled:
            self._saturated = np.zeros(3, dtype=bool)
            return np.zeros(3)
        integral = self._integral + e * self._period
        i_term = np.clip(self._ki * integral, -self._i_limit, self._i_limit)
        tau = self._kp * e + self._kd * (qd_ref - qd) + i_term
        self._integral = integral
        self._saturated = np.abs(tau) > self._effort_max
        return np.clip(tau, -self._effort_max, self._effort_max)

    @property
    def diagnostics(self) -> dict[str, np.ndarray]:
        return {"saturated": self._saturated.astype(float), "enabled": np.array(float(self.enabled))}

    def get_state(self) -> dict:
        return {"integral": self._integral.tolist(), "enabled": self.enabled,
                "saturated": self._saturated.tolist(), "tracking_error": self._tracking_error.tolist()}

    def set_state(self, state: dict) -> None:
        try:
            integral = np.array([float(v) for v in state["integral"]])
            enabled = bool(state["enabled"])
            saturated = np.array([bool(v) for v in state["saturated"]])
            err = np.array([float(v) for v in state["tracking_error"]])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a PID controller state: {exc!r}") from None
        if integral.shape != (3,) or saturated.shape != (3,) or err.shape != (3,):
            raise ValueError("PID controller state must hold 3 values per signal")
        self._integral, self.enabled, self._saturated, self._tracking_error = integral, enabled, saturated, err

    def describe(self) -> dict:
        return {"controller": self.name, **asdict(self.params)}
