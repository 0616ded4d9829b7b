"""Kinematics of the dVRK Classic PSM, joints 1-3 (yaw R, pitch R, insertion P).

Source of every constant: ``jhu-dvrk/sawIntuitiveResearchKit:share/kinematic/PSM.json``
(modified DH, Craig convention); ``docs/model_parameters.md`` §1 lists them with the
frame facts derived from them.

Frame conventions
-----------------
* Base frame = the remote centre of motion (RCM). The yaw and pitch axes intersect there.
* Modified DH: ``T(i-1, i) = RotX(alpha_i) · TransX(a_i) · RotZ(theta_i) · TransZ(d_i)``
  with ``theta_i = q_i + offset_i`` (revolute) or ``d_i = q_i + offset_i`` (prismatic).
* At q = 0 the frame-3 origin (instrument adaptor) is at (0, 0, +0.4318) m and the
  insertion axis z3 points along -z of the base frame.
* Tool tip: the point ``tool_offset`` metres along z3 from the frame-3 origin. The default
  0.4162 m is the shaft length of the Large Needle Driver (``share/tool/
  LARGE_NEEDLE_DRIVER_400006.json``, joint 4 D), i.e. the wrist-pitch axis, 15.6 mm outside
  the RCM at q3 = 0. Pass another value to place the tip elsewhere (e.g. + 0.0091 m for the
  wrist-yaw axis).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..units import EFFORT_TEXT, JOINT

#: Number of controlled joints.
N_JOINTS = 3
JOINT_NAMES = ("yaw", "pitch", "insertion")
#: Unit of each joint coordinate.
JOINT_UNITS = JOINT
#: Unit of each joint effort.
EFFORT_UNITS = EFFORT_TEXT

#: Modified DH rows (alpha rad, a m, offset rad|m, type) from PSM.json.
DH_ROWS = (
    (math.pi / 2, 0.0, math.pi / 2, "R"),
    (-math.pi / 2, 0.0, -math.pi / 2, "R"),
    (math.pi / 2, 0.0, -0.4318, "P"),
)

#: Soft joint limits, PSM.json / IO json ``position_limits_soft`` (rad, rad, m).
Q_MIN = np.array([-1.588, -0.925025, 0.0])
Q_MAX = np.array([1.588, 0.925025, 0.240])
#: Joint effort limits ftmax, PSM.json (N·m, N·m, N) = max_current · gear · Kt.
EFFORT_MAX = np.array([3.316101, 3.316101, 9.877926])
#: Trajectory limits, mtsIntuitiveResearchKitPSM.cpp: 90 deg/s, 90 deg/s^2; 0.2 m/s, 0.2 m/s^2.
V_MAX = np.array([math.radians(90.0), math.radians(90.0), 0.2])
A_MAX = np.array([math.radians(90.0), math.radians(90.0), 0.2])
#: Distance from the frame-3 origin to the tool tip along z3 (m), LND 400006 shaft length.
TOOL_OFFSET_DEFAULT = 0.4162


def _rot_x(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


def _trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x
    t[2, 3] = z
    return t


def mdh_transform(alpha: float, a: float, theta: float, d: float) -> np.ndarray:
    """Homogeneous transform of one modified-DH row (Craig): RotX·TransX·RotZ·TransZ."""
    return _rot_x(alpha) @ _trans(x=a) @ _rot_z(theta) @ _trans(z=d)


def joint_transforms(q) -> list[np.ndarray]:
    """Base-to-frame-i transforms T0i for i = 1..3 (4x4, metres)."""
    q = np.asarray(q, dtype=float)
    t = np.eye(4)
    out = []
    for (alpha, a, offset, kind), qi in zip(DH_ROWS, q):
        theta, d = (qi + offset, 0.0) if kind == "R" else (0.0, qi + offset)
        t = t @ mdh_transform(alpha, a, theta, d)
        out.append(t)
    return out


def tip_position(q, tool_offset: float = TOOL_OFFSET_DEFAULT) -> np.ndarray:
    """Tool-tip position in the RCM frame (m), by the DH chain."""
    t03 = joint_transforms(q)[-1]
    return t03[:3, 3] + t03[:3, 2] * tool_offset


def insertion_axis(q1: float, q2: float) -> np.ndarray:
    """Unit vector z3 of the insertion axis in the RCM frame (closed form of the DH chain)."""
    # Derived from the MDH rows above: z3 = -(sin q1 cos q2, sin q2, cos q1 cos q2)
    # after the ±pi/2 offsets; checked against joint_transforms in the tests.
    c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
    return np.array([s1 * c2, -s2, -c1 * c2])


def tip_position_fast(q, tool_offset: float = TOOL_OFFSET_DEFAULT) -> np.ndarray:
    """Same as :func:`tip_position`, closed form: p = z3 · (q3 - 0.4318 + tool_offset)."""
    return insertion_axis(q[0], q[1]) * (q[2] + DH_ROWS[2][2] + tool_offset)


def tip_positions(q: np.ndarray, tool_offset: float = TOOL_OFFSET_DEFAULT) -> np.ndarray:
    """:func:`tip_position_fast` for every row of an (N, 3) array of joint positions, (N, 3) m."""
    q = np.asarray(q, dtype=float)
    s1, c1, s2, c2 = np.sin(q[:, 0]), np.cos(q[:, 0]), np.sin(q[:, 1]), np.cos(q[:, 1])
    r = q[:, 2] + DH_ROWS[2][2] + tool_offset
    return np.column_stack([s1 * c2 * r, -s2 * r, -c1 * c2 * r])


def tip_jacobian_fast(q, tool_offset: float = TOOL_OFFSET_DEFAULT) -> np.ndarray:
    """Same as :func:`tip_jacobian`, closed form: the derivative of p = z3(q1, q2)·r(q3)."""
    c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1])
    r = q[2] + DH_ROWS[2][2] + tool_offset
    return np.array([
        [c1 * c2 * r, -s1 * s2 * r, s1 * c2],
        [0.0, -c2 * r, -s2],
        [s1 * c2 * r, c1 * s2 * r, -c1 * c2],
    ])


def tip_jacobian(q, tool_offset: float = TOOL_OFFSET_DEFAULT) -> np.ndarray:
    """Geometric (linear-velocity) Jacobian of the tool tip, 3x3, RCM frame.

    Column i is z_i × (p - o_i) for a revolute joint and z_i for the prismatic one, where
    z_i and o_i are the axis and origin of DH frame i (modified DH: joint i moves about z_i).
    """
    ts = joint_transforms(q)
    p = ts[-1][:3, 3] + ts[-1][:3, 2] * tool_offset
    jac = np.empty((3, 3))
    for i, (t, row) in enumerate(zip(ts, DH_ROWS)):
        z, o = t[:3, 2], t[:3, 3]
        jac[:, i] = np.cross(z, p - o) if row[3] == "R" else z
    return jac


@dataclass(frozen=True)
class JointLimits:
    """Position, velocity, acceleration and effort limits of joints 1-3 (SI)."""

    q_min: np.ndarray = field(default_factory=Q_MIN.copy)
    q_max: np.ndarray = field(default_factory=Q_MAX.copy)
    v_max: np.ndarray = field(default_factory=V_MAX.copy)
    a_max: np.ndarray = field(default_factory=A_MAX.copy)
    effort_max: np.ndarray = field(default_factory=EFFORT_MAX.copy)

    def check_position(self, q, what: str = "q") -> None:
        """Raise ValueError naming the joint if q is outside the soft limits."""
        q = np.asarray(q, dtype=float)
        for i in range(N_JOINTS):
            if not (self.q_min[i] - 1e-12 <= q[i] <= self.q_max[i] + 1e-12):
                raise ValueError(
                    f"{what}[{i + 1}] ({JOINT_NAMES[i]}) = {q[i]:.6g} {JOINT_UNITS[i]} is outside "
                    f"the joint limits [{self.q_min[i]:.6g}, {self.q_max[i]:.6g}]"
                )


LIMITS = JointLimits()
