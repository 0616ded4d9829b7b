"""Rigid-body dynamics of the PSM joints 1-3, built with pinocchio.

The arm is modelled as a 4-joint pinocchio tree — yaw (RZ), pitch (RZ), insertion carriage
(PZ) and the counter-moving counterweight (PZ, child of the pitch body) — and the
counterweight coordinate is tied to the insertion by q4 = −q3. With the constant map
``S`` (4x3) from the 3 generalised coordinates to the 4 tree coordinates the constrained
dynamics are exact:

    H = Sᵀ·M_tree·S,    V + G = Sᵀ·nle_tree(S·q, S·q̇),    τ = Sᵀ·rnea(S·q, S·q̇, S·q̈)

because Ṡ = 0. Joint frames follow the modified DH chain of :mod:`.kinematics`, so the
pinocchio joint placements are exactly the DH rows (checked in the tests).

Following pinocchio's own examples, the model is built once and every call reuses the
same ``data`` (no per-step allocation of models).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from . import closed_form
from .kinematics import DH_ROWS
from .parameters import GRAVITY, Body, InertialParams

#: Map from the 3 generalised coordinates to the 4 tree coordinates (q4 = -q3).
S_MAP = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])


def _placement(alpha: float, a: float, theta: float, d: float) -> pin.SE3:
    """Fixed part of one modified-DH row: RotX(alpha)·TransX(a)·RotZ(theta)·TransZ(d)."""
    rx = pin.SE3(pin.utils.rotate("x", alpha), np.array([0.0, 0.0, 0.0]))
    tx = pin.SE3(np.eye(3), np.array([a, 0.0, 0.0]))
    rz = pin.SE3(pin.utils.rotate("z", theta), np.array([0.0, 0.0, 0.0]))
    tz = pin.SE3(np.eye(3), np.array([0.0, 0.0, d]))
    return rx * tx * rz * tz


def _inertia(body: Body, extra_z: float = 0.0) -> pin.Inertia:
    com = np.array(body.com, dtype=float) + np.array([0.0, 0.0, extra_z])
    return pin.Inertia(body.mass, com, np.array(body.inertia, dtype=float))


def build_pinocchio_model(params: InertialParams, gravity: float = GRAVITY) -> pin.Model:
    """The 4-joint pinocchio tree described in the module docstring."""
    model = pin.Model()
    model.name = "psm_j123"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
    (a1, l1, off1, _), (a2, l2, off2, _), (a3, l3, off3, _) = DH_ROWS
    j1 = model.addJoint(0, pin.JointModelRZ(), _placement(a1, l1, off1, 0.0), "yaw")
    model.appendBodyToJoint(j1, _inertia(params.yaw), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(), _placement(a2, l2, off2, 0.0), "pitch")
    model.appendBodyToJoint(j2, _inertia(params.pitch), pin.SE3.Identity())
    j3 = model.addJoint(j2, pin.JointModelPZ(), _placement(a3, l3, 0.0, off3), "insertion")
    model.appendBodyToJoint(j3, _inertia(params.carriage, params.carriage_com), pin.SE3.Identity())
    # Counterweight slides on the same axis, starting counterweight_com from the RCM.
    j4 = model.addJoint(j2, pin.JointModelPZ(), _placement(a3, l3, 0.0, 0.0), "counterweight")
    model.appendBodyToJoint(j4, _inertia(params.counterweight, params.counterweight_com), pin.SE3.Identity())
    return model


class RigidBodyModel:
    """H(q), V(q, q̇), G(q) and energies of the lumped PSM joints 1-3 (SI units).

    ``V`` is the Coriolis/centrifugal *vector* V(q, q̇) of eq. (1) (pinocchio's
    nonLinearEffects minus gravity), not a matrix.
    """

    def __init__(self, params: InertialParams, gravity: float = GRAVITY):
        self.params = params
        self.gravity_accel = gravity
        self.model = build_pinocchio_model(params, gravity)
        self.data = self.model.createData()
        self._qf = np.zeros(4)
        self._vf = np.zeros(4)
        self._af = np.zeros(4)
        self._zero4 = np.zeros(4)
        #: the coefficients of the generated closed form (closed_form.py) for these parameters
        self.closed_form = closed_form.coefficients(closed_form_parameters(params, gravity))

    def terms(self, q, qd) -> tuple[float, ...]:
        """(H00, H01, H02, H11, H12, H22, N0, N1, N2) on floats: the upper triangle of H(q)
        and V(q, q̇) + G(q) by the generated closed form (pinocchio's values to rounding)."""
        return closed_form.terms(self.closed_form, q[0], q[1], q[2], qd[0], qd[1], qd[2])

    # -- tree coordinates --------------------------------------------------------------
    def _lift(self, q, qd=None, qdd=None):
        qf, vf, af = self._qf, self._vf, self._af
        qf[0], qf[1], qf[2], qf[3] = q[0], q[1], q[2], -q[2]
        if qd is not None:
            vf[0], vf[1], vf[2], vf[3] = qd[0], qd[1], qd[2], -qd[2]
        if qdd is not None:
            af[0], af[1], af[2], af[3] = qdd[0], qdd[1], qdd[2], -qdd[2]
        return qf, vf, af

    @staticmethod
    def _project(tf: np.ndarray) -> np.ndarray:
        """Sᵀ·tf for a tree effort vector."""
        return np.array([tf[0], tf[1], tf[2] - tf[3]])

    # -- dynamics terms ----------------------------------------------------------------
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """H(q)·q̈ + V(q, q̇) + G(q) in N·m / N (one RNEA pass)."""
        qf, vf, af = self._lift(q, qd, qdd)
        return self._project(pin.rnea(self.model, self.data, qf, vf, af))

    def mass_matrix(self, q) -> np.ndarray:
        """H(q), 3x3, symmetric positive definite (kg·m², kg·m, kg)."""
        qf, _, _ = self._lift(q)
        m = pin.crba(self.model, self.data, qf)
        m = np.triu(m) + np.triu(m, 1).T
        return S_MAP.T @ m @ S_MAP

    def gravity(self, q) -> np.ndarray:
        """G(q) = ∂U_g/∂q in N·m / N."""
        qf, _, _ = self._lift(q)
        return self._project(pin.computeGeneralizedGravity(self.model, self.data, qf))

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        """V(q, q̇) + G(q)."""
        qf, vf, _ = self._lift(q, qd)
        return self._project(pin.nonLinearEffects(self.model, self.data, qf, vf))

    def coriolis(self, q, qd) -> np.ndarray:
        """V(q, q̇): the Coriolis/centrifugal vector (N·m / N)."""
        return self.nonlinear_effects(q, qd) - self.gravity(q)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q̈ = H⁻¹·(τ − V − G) for a generalised effort τ (N·m / N)."""
        h = self.mass_matrix(q)
        return _solve_spd3(h, np.asarray(tau, dtype=float) - self.nonlinear_effects(q, qd))

    def kinetic_energy(self, q, qd) -> float:
        """½·q̇ᵀ·H·q̇ (J)."""
        qf, vf, _ = self._lift(q, qd)
        return float(pin.computeKineticEnergy(self.model, self.data, qf, vf))

    def potential_energy(self, q) -> float:
        """Gravitational potential energy (J), zero for all bodies at the RCM height."""
        qf, _, _ = self._lift(q)
        return float(pin.computePotentialEnergy(self.model, self.data, qf))


def closed_form_parameters(params: InertialParams, gravity: float) -> list[float]:
    """The body parameters of :mod:`.closed_form` (its ``PARAMETERS`` order) of ``params``
    (masses and inertias as given, i.e. already scaled)."""
    values: dict[str, float] = {"carriage_com": params.carriage_com,
                                "counterweight_com": params.counterweight_com, "g": gravity}
    for name in ("yaw", "pitch", "carriage", "counterweight"):
        body = getattr(params, name)
        values[f"m_{name}"] = body.mass
        for i in (1, 2, 3):
            values[f"{name}_c{i}"] = body.com[i - 1]
        for key, (r, c) in zip(("xx", "xy", "xz", "yy", "yz", "zz"), ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
            values[f"I_{name}_{key}"] = body.inertia[r][c]
    return [float(values[n]) for n in closed_form.PARAMETERS]


def solve_spd3(h00, h01, h02, h11, h12, h22, b0, b1, b2) -> tuple[float, float, float]:
    """Solve H·x = b for a 3x3 symmetric positive definite H (upper triangle given) by an
    unrolled Cholesky factorisation, on floats: several times cheaper than
    numpy.linalg.solve at this size. The C plant repeats these operations in this order."""
    l00 = math.sqrt(h00)
    l10, l20 = h01 / l00, h02 / l00
    l11 = math.sqrt(h11 - l10 * l10)
    l21 = (h12 - l20 * l10) / l11
    l22 = math.sqrt(h22 - l20 * l20 - l21 * l21)
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return x0, x1, x2


def _solve_spd3(h: np.ndarray, b) -> np.ndarray:
    """:func:`solve_spd3` for a 3x3 array and a 3-vector."""
    return np.array(solve_spd3(h[0, 0], h[0, 1], h[0, 2], h[1, 1], h[1, 2], h[2, 2], b[0], b[1], b[2]))
