"""Reference trajectories for the PSM joints 1-3: position (rad, rad, m), velocity and
acceleration, always inside the dVRK joint limits (checked at construction).

* :class:`SinusoidTrajectory` — q_d = c + A·sin(2π·f·t + φ) per joint. The default starts
  at rest (φ = −π/2) and moves all three joints at once, like the paper's Figs. 3 and 6
  (whose amplitudes and periods are not given: these are our choice, documented below).
* :class:`PointToPointTrajectory` — rest-to-rest quintic moves through waypoints, each
  segment timed so that no joint exceeds the dVRK trajectory limits v_max = 90 °/s,
  0.2 m/s and a_max = 90 °/s², 0.2 m/s² (mtsIntuitiveResearchKitPSM.cpp).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model.kinematics import LIMITS, JointLimits

#: Peak |velocity| and |acceleration| of the normalised quintic 10s³ − 15s⁴ + 6s⁵ per unit
#: distance and duration: 15/8 and 10/√3.
QUINTIC_PEAK_VELOCITY = 15.0 / 8.0
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)


def _vec3(x, name: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(x, dtype=float), (3,)).copy()
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


@dataclass(frozen=True)
class SinusoidTrajectory:
    """q_d = center + amplitude·sin(2π·frequency·t + phase), per joint (SI units, Hz, rad)."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.12)
    amplitude: tuple[float, float, float] = (0.4, 0.3, 0.06)
    frequency: tuple[float, float, float] = (0.2, 0.25, 0.2)
    phase: tuple[float, float, float] = (-math.pi / 2, -math.pi / 2, -math.pi / 2)
    limits: JointLimits = field(default=LIMITS, repr=False)

    def __post_init__(self):
        c, a = _vec3(self.center, "center"), _vec3(self.amplitude, "amplitude")
        f, _ = _vec3(self.frequency, "frequency"), _vec3(self.phase, "phase")
        if (a < 0).any() or (f < 0).any():
            raise ValueError("amplitude and frequency must be >= 0")
        self.limits.check_position(c - a, "center - amplitude")
        self.limits.check_position(c + a, "center + amplitude")
        w = 2 * math.pi * f
        for what, peak, lim in (("velocity", a * w, self.limits.v_max), ("acceleration", a * w * w, self.limits.a_max)):
            bad = np.nonzero(peak > lim * (1 + 1e-12))[0]
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"sinusoid peak {what} of joint {i + 1} is {peak[i]:.4g}, above the dVRK limit {lim[i]:.4g}")
        # Python-float copies for sample(), set past the frozen dataclass's __setattr__.
        self._c: list[float]
        self._a: list[float]
        self._w: list[float]
        self._phi: list[float]
        object.__setattr__(self, "_c", c.tolist())
        object.__setattr__(self, "_a", a.tolist())
        object.__setattr__(self, "_w", w.tolist())
        object.__setattr__(self, "_phi", _vec3(self.phase, "phase").tolist())

    def sample(self, t: float):
        """(q_d, q̇_d, q̈_d) at time t (s), as arrays."""
        q, v, acc = [], [], []
        for c, a, w, phi in zip(self._c, self._a, self._w, self._phi):
            s, co = math.sin(w * t + phi), math.cos(w * t + phi)
            q.append(c + a * s)
            v.append(a * w * co)
            acc.append(-a * w * w * s)
        return np.array(q), np.array(v), np.array(acc)


@dataclass(frozen=True)
class PointToPointTrajectory:
    """Rest-to-rest quintic segments through ``waypoints`` (each 3 joint values), with a
    ``dwell`` (s) at every waypoint; holds the last waypoint after the end."""

    waypoints: tuple[tuple[float, float, float], ...] = (
        (0.0, 0.0, 0.05), (0.5, 0.3, 0.15), (-0.4, -0.2, 0.20), (0.0, 0.0, 0.05))
    dwell: float = 0.5
    limits: JointLimits = field(default=LIMITS, repr=False)

    def __post_init__(self):
        pts = np.array(self.waypoints, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError("waypoints must be at least two points of 3 joint values")
        if not np.isfinite(pts).all():
            raise ValueError("waypoints must be finite")
        if not (math.isfinite(self.dwell) and self.dwell >= 0):
            raise ValueError(f"dwell must be finite and >= 0, got {self.dwell!r}")
        for k, p in enumerate(pts):
            self.limits.check_position(p, f"waypoint {k}")
        starts, durations = [], []
        t = 0.0
        for a, b in zip(pts[:-1], pts[1:]):
            d = np.abs(b - a)
            # Shortest duration for which the quintic's peaks stay within v_max and a_max.
            tv = QUINTIC_PEAK_VELOCITY * d / self.limits.v_max
            ta = np.sqrt(QUINTIC_PEAK_ACCELERATION * d / self.limits.a_max)
            dur = max(float(np.max(tv)), float(np.max(ta)), 1e-3)
            t += self.dwell
            starts.append(t)
            durations.append(dur)
            t += dur
        self._pts: np.ndarray
        self._starts: np.ndarray
        self._durations: np.ndarray
        object.__setattr__(self, "_pts", pts)
        object.__setattr__(self, "_starts", np.array(starts))
        object.__setattr__(self, "_durations", np.array(durations))
        object.__setattr__(self, "duration", t + self.dwell)

    def sample(self, t: float):
        """(q_d, q̇_d, q̈_d) at time t (s), as arrays."""
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        if k < 0:
            return self._pts[0].copy(), np.zeros(3), np.zeros(3)
        a, b, dur = self._pts[k], self._pts[k + 1], self._durations[k]
        s = (t - self._starts[k]) / dur
        if s >= 1.0:
            return b.copy(), np.zeros(3), np.zeros(3)
        pos = s**3 * (10 - 15 * s + 6 * s * s)
        vel = 30 * s * s * (1 - s) ** 2 / dur
        acc = 60 * s * (1 - s) * (1 - 2 * s) / dur**2
        d = b - a
        return a + d * pos, d * vel, d * acc


TRAJECTORIES = {"sine": SinusoidTrajectory, "p2p": PointToPointTrajectory}


def make_trajectory(name: str):
    """The default trajectory of a kind, by name: 'sine' or 'p2p'."""
    try:
        return TRAJECTORIES[name]()
    except KeyError:
        raise ValueError(f"unknown trajectory {name!r}; choose one of {', '.join(TRAJECTORIES)}") from None
