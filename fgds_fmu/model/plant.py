"""The "true" PSM plant, joints 1-3: what the arm really does, as opposed to what the
controller's nominal model believes.

    H(q)·q̈ + V(q, q̇) + G(q) + τ_k(q) + τ_stop(q, q̇) + τ_f(q̇) + Jᵀ(q)·F_e + F̃(t) = sat(τ)

* H, V, G: rigid body with the WPI-derived parameters (:data:`.parameters.TRUE_INERTIA`),
  all masses × ``mass_scale``, the counterweight also × ``counterweight_scale``;
* τ_k = K·q + O: pitch/yaw springs and offsets (Fontanelli 2017), × ``spring_scale``;
* τ_stop: mechanical end stops (unilateral spring + contact damper), ``hard_stops``;
* τ_f: friction (WPI 2019 Coulomb·tanh + viscous, plus the insertion cable's Stribeck
  and viscous terms), × ``friction_scale`` and per-term factors;
* F_e: interaction force at the tool tip (N, RCM frame), F̃(t): external disturbance,
  × ``disturbance_amplitude``;
* sat(τ): actuator effort limits ftmax (PSM.json), on unless ``effort_limits=False``.

This module is the reference the C plant FMU is checked against, so it is deliberately
plain: :meth:`PSMPlant.acceleration` is q̈ = f(q, q̇, τ, t), and :meth:`PSMPlant.step`
advances it over one step with τ held (zero-order hold): ``substeps`` RK4 sub-steps, each
split further where the error estimate exceeds ``tolerance`` or a joint enters or leaves
an end stop (:mod:`.integrator`; ``tolerance = 0``: plain fixed-step RK4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from . import integrator
from .closed_form import potential as closed_form_potential
from .closed_form import terms as closed_form_terms
from .kinematics import EFFORT_MAX, Q_MAX, Q_MIN, TOOL_OFFSET_DEFAULT, tip_jacobian_fast
from .parameters import (
    GRAVITY,
    TRUE_INERTIA,
    DisturbanceParams,
    FrictionParams,
    HardStopParams,
    InertialParams,
    SpringParams,
)
from .rigid_body import RigidBodyModel, solve_spd3


#: Default local error bound of the plant's sub-steps: with it the zero-torque fall of the
#: default plant stays within 1e-6 rad of a converged reference over 2 s at communication
#: steps from 1 ms to 20 ms, and the default closed loops at 1 ms never split a sub-step
#: (tests/test_plant_integrator.py).
DEFAULT_TOLERANCE = 1e-8


@dataclass(frozen=True)
class PlantParams:
    """Every term of the plant, each scalable or switchable by a named parameter."""

    inertia: InertialParams = TRUE_INERTIA
    mass_scale: float = 1.0
    counterweight_scale: float = 1.0
    friction: FrictionParams = field(default_factory=FrictionParams)
    friction_scale: float = 1.0  # all friction terms
    coulomb_scale: float = 1.0  # Coulomb terms, all joints
    viscous_scale: float = 1.0  # viscous terms, all joints
    cable_friction_scale: float = 1.0  # insertion cable Stribeck + cable viscous
    springs: SpringParams = field(default_factory=SpringParams)
    spring_scale: float = 1.0
    hard_stops: bool = True
    stops: HardStopParams = field(default_factory=HardStopParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    disturbance_amplitude: float = 0.0  # × DisturbanceParams.amplitude; 0 = off
    disturbance_frequency_scale: float = 1.0
    effort_limits: bool = True
    effort_max: tuple[float, float, float] = tuple(EFFORT_MAX)
    gravity: float = GRAVITY
    tool_offset: float = TOOL_OFFSET_DEFAULT
    substeps: int = 2  # RK4 sub-steps per step (at least; more where tolerance needs them)
    tolerance: float = DEFAULT_TOLERANCE  # local error bound per sub-step, x (1 + |q|), (1 + |q̇|); 0 = fixed RK4

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"plant parameter {f.name} must be finite, got {v!r}")
        nonneg = ("friction_scale", "coulomb_scale", "viscous_scale", "cable_friction_scale",
                  "spring_scale", "disturbance_amplitude", "disturbance_frequency_scale",
                  "counterweight_scale", "gravity")
        for name in nonneg:
            if getattr(self, name) < 0:
                raise ValueError(f"plant parameter {name} must be >= 0, got {getattr(self, name)!r}")
        if self.mass_scale <= 0:
            raise ValueError(f"plant parameter mass_scale must be > 0, got {self.mass_scale!r}")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1000):
            raise ValueError(f"plant parameter substeps must be an integer in 1..1000, got {self.substeps!r}")
        if not (isinstance(self.tolerance, (int, float)) and 0 <= self.tolerance < 1):
            raise ValueError(f"plant parameter tolerance must be in [0, 1) (0 = fixed-step RK4), "
                             f"got {self.tolerance!r}")
        if any(not (math.isfinite(e) and e > 0) for e in self.effort_max):
            raise ValueError(f"plant parameter effort_max must be finite and > 0, got {self.effort_max!r}")


def _finite3(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 elements (joints 1-3), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


class PSMPlant:
    """The true plant. Stateless apart from its parameters: state (q, q̇) is passed in."""

    # Python-float copies of the per-joint arrays, for the scalar hot path (set in __init__).
    _fc_l: list[float]
    _fv_l: list[float]
    _vs_l: list[float]
    _k_l: list[float]
    _o_l: list[float]
    _stop_lo_l: list[float]
    _stop_hi_l: list[float]
    _stop_k_l: list[float]
    _stop_d_l: list[float]
    _dist_a_l: list[float]
    _dist_w_l: list[float]
    _dist_phi_l: list[float]
    _effort_max_l: list[float]

    def __init__(self, params: PlantParams | None = None):
        self.params = p = params or PlantParams()
        self.rigid_body = RigidBodyModel(p.inertia.scaled(p.mass_scale, p.counterweight_scale), p.gravity)
        fr = p.friction
        s = p.friction_scale
        self._fc = np.array(fr.coulomb) * (s * p.coulomb_scale)
        self._fv = np.array(fr.viscous) * (s * p.viscous_scale)
        self._vs = np.array(fr.v_smooth)
        self._stribeck = fr.stribeck_force * s * p.cable_friction_scale
        self._cable_fv = fr.cable_viscous * s * p.cable_friction_scale
        self._vst = fr.stribeck_velocity
        self._k = np.array(p.springs.stiffness) * p.spring_scale
        self._o = np.array(p.springs.offset) * p.spring_scale
        self._stop_lo = Q_MIN - np.array(p.stops.margin)
        self._stop_hi = Q_MAX + np.array(p.stops.margin)
        self._stop_k = np.array(p.stops.stiffness)
        self._stop_d = np.array(p.stops.damping)
        d = p.disturbance
        self._dist_a = np.array(d.amplitude) * p.disturbance_amplitude
        self._dist_w = 2 * math.pi * np.array(d.frequency) * p.disturbance_frequency_scale
        self._dist_phi = np.array(d.phase)
        self._effort_max = np.array(p.effort_max)
        self._closed_form = self.rigid_body.closed_form
        # Python-float copies for the scalar hot path (_acc).
        for name in ("fc", "fv", "vs", "k", "o", "stop_lo", "stop_hi", "stop_k", "stop_d",
                     "dist_a", "dist_w", "dist_phi", "effort_max"):
            setattr(self, f"_{name}_l", getattr(self, f"_{name}").tolist())

    # -- individual terms (N·m / N) -------------------------------------------------------
    def saturate(self, tau) -> np.ndarray:
        """Actuator output: τ clipped to ±effort_max (a physical limit of the amplifiers)."""
        return np.array(self._saturated([float(v) for v in tau]))

    def _saturated(self, u: list) -> list:
        """:meth:`saturate` on the floats of the hot path."""
        if not self.params.effort_limits:
            return u
        return [min(max(ui, -m), m) for ui, m in zip(u, self._effort_max_l)]

    def friction(self, qd) -> np.ndarray:
        """τ_f(q̇): dissipative, τ_f·q̇ ≥ 0 for every joint."""
        sgn = np.tanh(qd / self._vs)
        tau = self._fc * sgn + self._fv * qd
        v3 = qd[2]
        tau[2] += self._stribeck * math.exp(-(v3 / self._vst) ** 2) * sgn[2] + self._cable_fv * v3
        return tau

    def spring(self, q) -> np.ndarray:
        """τ_k(q) = K·q + O, the gradient of ½·K·q² + O·q."""
        return self._k * q + self._o

    def stop(self, q, qd) -> np.ndarray:
        """End-stop effort: spring on the penetration, damper only while penetrating."""
        if not self.params.hard_stops:
            return np.zeros(3)
        pen = np.minimum(q - self._stop_lo, 0.0) + np.maximum(q - self._stop_hi, 0.0)
        return self._stop_k * pen + self._stop_d * qd * (pen != 0.0)

    def disturbance(self, t: float) -> np.ndarray:
        """F̃(t) of eq. (1)."""
        return self._dist_a * np.sin(self._dist_w * t + self._dist_phi)

    # -- dynamics -----------------------------------------------------------------------
    def acceleration(self, q, qd, tau_applied, t: float = 0.0, f_e=None) -> np.ndarray:
        """q̈ = f(q, q̇, τ, t): τ is the effort the actuators deliver (already saturated)."""
        tau = list(map(float, tau_applied))
        if f_e is not None:
            tau = (np.asarray(tau) - tip_jacobian_fast(q, self.params.tool_offset).T @ f_e).tolist()
        return np.array(self._acc(list(map(float, q)), list(map(float, qd)), tau, float(t)))

    def _acc(self, q: list, qd: list, tau: list, t: float) -> list:
        """Scalar core of :meth:`acceleration` (the hot path of every simulation): the same
        terms as the vector methods above, on Python floats, which is ~4× faster than numpy
        at n = 3, with H and V + G from the generated closed form (:mod:`.closed_form`, the
        C plant's expressions; cheaper than pinocchio's crba and nonLinearEffects through
        its bindings: docs/design.md, ``tools/bench_dynamics.py --python``). Equivalence is
        checked in the tests."""
        p = self.params
        q0, q1, q2 = q
        v0, v1, v2 = qd
        h00, h01, h02, h11, h12, h22, n0, n1, n2 = closed_form_terms(self._closed_form, q0, q1, q2,
                                                                     v0, v1, v2)
        # Per joint, written out (no loop: at n = 3 the loop costs more than its arithmetic),
        # the same operations in the same order as the vector methods and the C plant.
        tanh = math.tanh
        fc, fv, vs, k, o = self._fc_l, self._fv_l, self._vs_l, self._k_l, self._o_l
        sgn0, sgn1, sgn2 = tanh(v0 / vs[0]), tanh(v1 / vs[1]), tanh(v2 / vs[2])
        f2 = fc[2] * sgn2 + fv[2] * v2
        f2 += self._stribeck * math.exp(-(v2 / self._vst) ** 2) * sgn2 + self._cable_fv * v2
        r0 = tau[0] - n0 - k[0] * q0 - o[0] - (fc[0] * sgn0 + fv[0] * v0)
        r1 = tau[1] - n1 - k[1] * q1 - o[1] - (fc[1] * sgn1 + fv[1] * v1)
        r2 = tau[2] - n2 - k[2] * q2 - o[2] - f2
        if p.hard_stops:
            lo, hi, sk, sd = self._stop_lo_l, self._stop_hi_l, self._stop_k_l, self._stop_d_l
            if not lo[0] <= q0 <= hi[0]:
                r0 -= sk[0] * (q0 - lo[0] if q0 < lo[0] else q0 - hi[0]) + sd[0] * v0
            if not lo[1] <= q1 <= hi[1]:
                r1 -= sk[1] * (q1 - lo[1] if q1 < lo[1] else q1 - hi[1]) + sd[1] * v1
            if not lo[2] <= q2 <= hi[2]:
                r2 -= sk[2] * (q2 - lo[2] if q2 < lo[2] else q2 - hi[2]) + sd[2] * v2
        if p.disturbance_amplitude:
            a, w, phi, sin = self._dist_a_l, self._dist_w_l, self._dist_phi_l, math.sin
            r0 -= a[0] * sin(w[0] * t + phi[0])
            r1 -= a[1] * sin(w[1] * t + phi[1])
            r2 -= a[2] * sin(w[2] * t + phi[2])
        return list(solve_spd3(h00, h01, h02, h11, h12, h22, r0, r1, r2))  # H·q̈ = rhs

    def step(self, q, qd, tau, t: float, dt: float, f_e=None):
        """Advance (q, q̇) from t to t + dt under the commanded effort τ held constant.

        Returns (q, q̇, τ_applied) as arrays (:mod:`.integrator`).
        Raises ValueError for a non-finite state, effort or F_e, or a non-positive step, and
        integrator.StepFailed (a ValueError) when the tolerance needs too many evaluations.
        """
        # One array and one finiteness test on a sum (NaN/inf propagate); the per-input
        # checks only run to name the culprit.
        try:
            rows = np.array((q, qd, tau), dtype=float)
            ok = rows.shape == (3, 3)
        except (TypeError, ValueError):
            ok = False
        if ok:
            x, v, u = rows.tolist()
            ok = math.isfinite(sum(x) + sum(v) + sum(u))
        if not ok:
            x, v, u = (_finite3(a, name).tolist() for a, name in ((q, "q"), (qd, "qd"), (tau, "tau")))
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"step size must be finite and > 0, got {dt!r}")
        u = self._saturated(u)
        tau_applied = np.array(u)
        if f_e is not None:
            # Jᵀ·F_e is held with τ over the step (the contact force is a sampled input).
            u = (tau_applied - tip_jacobian_fast(x, self.params.tool_offset).T @ _finite3(f_e, "F_e")).tolist()
        p = self.params
        stops = (self._stop_lo_l, self._stop_hi_l) if p.hard_stops else None
        x, v, _ = integrator.step(self._acc, x, v, u, t, dt, p.substeps, float(p.tolerance), stops)
        return np.array(x), np.array(v), tau_applied

    # -- energy -------------------------------------------------------------------------
    def energy(self, q, qd) -> float:
        """Mechanical energy E_mech (J): kinetic + gravity + springs + end-stop springs."""
        # Evaluated once per period by the simulation loop, hence unrolled. The rigid-body part
        # is psm_rigid_body_energy's sum in its order (½·q̇_r·H_rc·q̇_c over rows, then columns,
        # plus U), so it is the C plant's double (tests/fmu/test_closed_form.py).
        q0, q1, q2 = q.tolist() if isinstance(q, np.ndarray) else map(float, q)
        v0, v1, v2 = qd.tolist() if isinstance(qd, np.ndarray) else map(float, qd)
        h00, h01, h02, h11, h12, h22, _, _, _ = closed_form_terms(self._closed_form, q0, q1, q2, v0, v1, v2)
        a0, a1, a2 = 0.5 * v0, 0.5 * v1, 0.5 * v2
        kinetic = (0.0 + a0 * h00 * v0 + a0 * h01 * v1 + a0 * h02 * v2
                   + a1 * h01 * v0 + a1 * h11 * v1 + a1 * h12 * v2
                   + a2 * h02 * v0 + a2 * h12 * v1 + a2 * h22 * v2)
        e = kinetic + closed_form_potential(self._closed_form, q0, q1, q2)
        k, o = self._k_l, self._o_l
        for i, qi in enumerate((q0, q1, q2)):
            e += 0.5 * k[i] * qi * qi + o[i] * qi
            if self.params.hard_stops:
                lo, hi = self._stop_lo_l[i], self._stop_hi_l[i]
                pen = qi - lo if qi < lo else (qi - hi if qi > hi else 0.0)
                e += 0.5 * self._stop_k_l[i] * pen * pen
        return e
