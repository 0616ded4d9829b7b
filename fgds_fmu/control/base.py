"""The common interface of every joint-torque controller of fgds-fmu.

One controller object is driven by the pure-Python loop (:mod:`fgds_fmu.sim`), by the
controller FMU and by the HIL adapter: all three call the same :meth:`Controller.step`.

Sampling contract: ``step`` receives the measurement (q, q̇) taken at time t_k and the
reference at t_k, and returns the effort to hold over [t_k, t_k + period]. A controller
whose law is discrete-time (the FGDS filter) advances its internal state inside ``step``,
so ``step`` must be called exactly once per control period.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

N_JOINTS = 3


def as_joint_vector(x, name: str) -> np.ndarray:
    """A finite float vector of the 3 joints, or ValueError naming the input."""
    a = np.asarray(x, dtype=float)
    if a.shape != (N_JOINTS,):
        raise ValueError(f"{name} must have {N_JOINTS} elements (joints 1-3), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def as_positive_vector(x, name: str, lower: float = 0.0) -> np.ndarray:
    """A per-joint parameter: a scalar or 3 values, each finite and > ``lower``."""
    a = np.broadcast_to(np.asarray(x, dtype=float), (N_JOINTS,)).copy()
    if not np.isfinite(a).all() or (a <= lower).any():
        raise ValueError(f"{name} must be finite and > {lower:g} for every joint, got {a.tolist()}")
    return a


class Controller(ABC):
    """State held inside; ``reset`` returns to the initial state; ``get_state``/``set_state``
    save and restore *all* of it (what an FMU's fmi2Get/SetFMUstate needs)."""

    #: short name used by the CLI and in result files
    name: str = "controller"

    @abstractmethod
    def reset(self) -> None:
        """Forget all history: the next ``step`` behaves like the first one."""

    @abstractmethod
    def step(self, q, qd, q_ref, qd_ref, qdd_ref, f_e=None) -> np.ndarray:
        """Joint efforts (N·m, N·m, N) for measured q (rad, rad, m), q̇ (per s) and the
        reference position, velocity, acceleration. ``f_e``: measured interaction force at
        the tool tip (N, RCM frame), zero when None. Raises ValueError on bad input and then
        leaves the internal state untouched."""

    @abstractmethod
    def get_state(self) -> dict:
        """The full internal state as a JSON-serialisable dict (lists of floats)."""

    @abstractmethod
    def set_state(self, state: dict) -> None:
        """Restore a state returned by ``get_state``; ValueError if it does not fit."""

    @property
    def diagnostics(self) -> dict:
        """Signals of the last step worth recording (e.g. gains, surfaces), each a float or
        a sequence of floats (one per joint); may be empty. Read, do not modify."""
        return {}

    _INPUT_NAMES = ("q", "qd", "q_ref", "qd_ref", "qdd_ref")

    def _check_inputs(self, q, qd, q_ref, qd_ref, qdd_ref, f_e):
        """Validate every input before touching any state (bad input loses nothing).

        Returns [q, q̇, q_ref, q̇_ref, q̈_ref] as five lists of 3 Python floats (what the
        laws compute with: at n = 3 float arithmetic is cheaper than numpy's per-call
        overhead) and F_e as an array, or None when absent or zero.

        Fast path: one (5, 3) array and one finiteness test on the sum of its values
        (NaN and ±inf propagate through a sum); only when that fails are the inputs
        checked one by one, to name the culprit (a finite sum that overflows is accepted
        there)."""
        inputs = (q, qd, q_ref, qd_ref, qdd_ref)
        try:
            x = np.array(inputs, dtype=float)
            ok = x.shape == (5, N_JOINTS)
        except (TypeError, ValueError):
            ok = False
        if ok:
            rows = x.tolist()
            ok = math.isfinite(sum(rows[0]) + sum(rows[1]) + sum(rows[2]) + sum(rows[3]) + sum(rows[4]))
        if not ok:
            rows = [as_joint_vector(v, n).tolist() for v, n in zip(inputs, self._INPUT_NAMES)]
        fe = None if f_e is None else as_joint_vector(f_e, "F_e")
        if fe is not None and not fe.any():
            fe = None
        return rows, fe
