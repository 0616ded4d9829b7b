"""The symbolic PSM joint 1-3 rigid-body model that the generators share.

Euler-Lagrange with sympy on the modified-DH frames of PSM.json
(:data:`fgds_fmu.model.kinematics.DH_ROWS`): the yaw and pitch bodies, the carriage on the
insertion axis and the counterweight sliding opposite to it (q4 = -q3), every inertial
parameter kept symbolic — the structure of :mod:`fgds_fmu.model.rigid_body`.
``tools/gen_modelica.py`` writes it as Modelica equations, ``tools/gen_dynamics.py`` as the
closed-form C dynamics of the native FMUs; both are checked for staleness in the tests.
"""
from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from fgds_fmu.model.kinematics import DH_ROWS  # noqa: E402

BODIES = ("yaw", "pitch", "carriage", "counterweight")
INERTIA_KEYS = ("xx", "xy", "xz", "yy", "yz", "zz")


def _mdh(alpha, a, theta, d):
    ca, sa, ct, st = sp.cos(alpha), sp.sin(alpha), sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


def _exact(x: float):
    """±pi/2 as the exact symbol (so cos(pi/2) is 0), other values as Rationals-free floats."""
    for k in (-1, 1):
        if abs(x - k * float(sp.pi) / 2) < 1e-12:
            return k * sp.pi / 2
    return sp.Float(x)


def derive():
    """Symbolic M(q), V(q, q̇), G(q), U(q) in terms of q, q̇ and the body parameters."""
    q = sp.symbols("q1:4")
    qd = sp.symbols("qd1:4")
    g = sp.Symbol("g")
    cw_com, car_com = sp.Symbol("counterweight_com"), sp.Symbol("carriage_com")
    (a1, l1, o1, _), (a2, l2, o2, _), (a3, l3, o3, _) = DH_ROWS
    t1 = _mdh(_exact(a1), l1, q[0] + _exact(o1), 0)
    t2 = t1 * _mdh(_exact(a2), l2, q[1] + _exact(o2), 0)
    t3 = t2 * _mdh(_exact(a3), l3, 0, q[2] + o3)
    t3 = t3 * _mdh(0, 0, 0, car_com)
    t4 = t2 * _mdh(_exact(a3), l3, 0, cw_com - q[2])  # counterweight: q4 = -q3
    frames = {"yaw": t1, "pitch": t2, "carriage": t3, "counterweight": t4}
    # Angular velocity columns: yaw body turns with q1 about z1; the others with q1, q2.
    z1, z2 = t1[:3, 2], t2[:3, 2]
    jw = {"yaw": sp.Matrix.hstack(z1, sp.zeros(3, 2)),
          "pitch": sp.Matrix.hstack(z1, z2, sp.zeros(3, 1))}
    jw["carriage"] = jw["counterweight"] = jw["pitch"]
    m_mat = sp.zeros(3, 3)
    potential = 0
    params = {}
    for name in BODIES:
        # m_* and I_* are the scaled (effective) values; the coms are the parameters.
        m = sp.Symbol(f"m_{name}")
        c = sp.Matrix(sp.symbols(f"{name}_c1:4"))
        ixx, ixy, ixz, iyy, iyz, izz = sp.symbols([f"I_{name}_{k}" for k in INERTIA_KEYS])
        inertia = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        params[name] = (m, c, (ixx, ixy, ixz, iyy, iyz, izz))
        t = frames[name]
        rot, org = t[:3, :3], t[:3, 3]
        p = org + rot * c
        jv = p.jacobian(q)
        m_mat += m * jv.T * jv + jw[name].T * rot * inertia * rot.T * jw[name]
        potential += m * g * p[2]
    m_mat = m_mat.applyfunc(sp.expand)
    grav = sp.Matrix([sp.diff(potential, qi) for qi in q])
    # Coriolis/centrifugal vector from the Christoffel symbols of M.
    dm = [m_mat.diff(qk) for qk in q]
    v = sp.zeros(3, 1)
    for i in range(3):
        v[i] = sum(sp.Rational(1, 2) * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * qd[j] * qd[k]
                   for j in range(3) for k in range(3))
    return q, qd, m_mat, v, grav, potential, params
