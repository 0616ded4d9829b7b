"""Inertial, friction and spring parameters of the PSM joints 1-3, with their sources
(``docs/model_parameters.md`` lists every value with the file it comes from).

Two rigid-body parameter sets share one structure (see :mod:`fgds_fmu.model.rigid_body`):

* :data:`TRUE_INERTIA` — what the plant (the "real" arm) uses: a lumped equivalent of the
  WPI 2019 identification (Wang et al., RA-L 2019, ``WPI-AIM/dvrk_dynamics_identification``
  ``data/psm/dynamic_params/params.json``; docs/model_parameters.md §2).
* :data:`NOMINAL_INERTIA` — what the controllers believe: the insertion stage from
  Fontanelli et al. 2017 (``gafontanelli/DVRK-dynamicModel``, ``PSM_B.cpp``/``PSM_G.cpp``,
  M33 = 0.4167 kg, net insertion gravity 0.576 N) and the yaw/pitch bodies from the CAD
  masses (``WPI-AIM/dvrk_env`` URDF), i.e. a model taken from a *different* identification,
  as a user of the dVRK would have it.

Structure (a lumped equivalent of the parallelogram arm; the Classic URDF,
``jhu-dvrk/dvrk_model:urdf/Classic/PSM_base.urdf.xacro``, has no inertials, and the WPI
values on the parallelogram's unidentifiable axes, params.json keys 4 and 5, are not
physical; docs/model_parameters.md §2.1):

* ``yaw``: rigid body on joint 1 (frame 1).
* ``pitch``: the whole parallelogram lumped into one rigid body on joint 2 (frame 2).
* ``carriage``: the insertion carriage + instrument (WPI link 8, "pitch end"), moves with q3;
  its centre of mass sits at ``carriage_com`` metres along z3 from the frame-3 origin.
* ``counterweight``: the counter-moving mass (WPI link 9, "main insertion"; Fontanelli
  mass9), which slides along the insertion axis *opposite* to q3: its centre of mass is at
  ``counterweight_com - q3`` along z3 from the RCM. It is why M33 = m8 + m9 while the net
  insertion gravity is only (m8 − m9)·g·cos q1·cos q2 (the closed-form model of Ferro et al.
  2022, ``MedRobDIAG/dynamic-dvrk-coppeliasim-simulator:dvrkDynModelLib/dvrkDynamics.cpp``).

Values for ``TRUE_INERTIA`` were fitted (engineering estimate, stated) so that the model
reproduces the values derived by evaluating that closed-form model with the WPI parameters
(docs/model_parameters.md §2.1):
M11 ≈ 0.254 / 0.216 / 0.186 kg·m² at q3 = 0 / 0.1 / 0.24 m (M22 ≈ same), M33 = 0.713 kg,
gravity at q = (0, 0, 0.1): τ1 ≈ +0.274 N·m, τ2 ≈ −0.252 N·m, τ3 ≈ −0.128 N.
``tests/test_model.py`` checks the fit.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

GRAVITY = 9.81  # m/s^2, along -z of the RCM frame (gravity (0, 0, -9.81) in dvrkDynamics.cpp)


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), centre of mass (m, in its joint frame) and inertia
    about the centre of mass (kg·m², 3x3 in its joint frame)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

    def scaled(self, factor: float) -> "Body":
        """Mass and inertia scaled by ``factor`` (a uniformly denser body)."""
        i = np.asarray(self.inertia) * factor
        return Body(self.mass * factor, self.com, tuple(map(tuple, i)))  # type: ignore[arg-type]  # 3x3 rows of a 3x3 array


def _diag(xx: float, yy: float, zz: float):
    return ((xx, 0.0, 0.0), (0.0, yy, 0.0), (0.0, 0.0, zz))


@dataclass(frozen=True)
class InertialParams:
    """The four lumped bodies of the PSM joints 1-3 (see module docstring)."""

    yaw: Body
    pitch: Body
    carriage: Body
    counterweight: Body
    #: centre of mass of the carriage along z3 from the frame-3 origin (m)
    carriage_com: float
    #: centre of mass of the counterweight along z3 from the RCM at q3 = 0 (m)
    counterweight_com: float

    def scaled(self, mass_scale: float = 1.0, counterweight_scale: float = 1.0) -> "InertialParams":
        """All masses and inertias × ``mass_scale``; the counterweight also × ``counterweight_scale``."""
        if not (np.isfinite(mass_scale) and mass_scale > 0):
            raise ValueError(f"mass_scale must be a finite number > 0, got {mass_scale!r}")
        if not (np.isfinite(counterweight_scale) and counterweight_scale >= 0):
            raise ValueError(f"counterweight_scale must be finite and >= 0, got {counterweight_scale!r}")
        return replace(
            self,
            yaw=self.yaw.scaled(mass_scale),
            pitch=self.pitch.scaled(mass_scale),
            carriage=self.carriage.scaled(mass_scale),
            counterweight=self.counterweight.scaled(mass_scale * counterweight_scale),
        )


# Yaw link: CAD mass 1.4705 kg (WPI dvrk_env URDF); L1zz = 0.00093 kg·m² about its axis
# (Ferro et al. 2022 barycentric values, dvrkDynamics.hpp). The small COM offset carries the
# part of the yaw gravity torque that the parallelogram does not.
# Pitch: CAD masses of the parallelogram links summed (0.995 + 0.446 + 2.091 + 0.178 + 0.074
# = 3.78 kg). Its COM offset and inertia are fitted to the WPI-derived M11/M22 and gravity.
# Carriage/counterweight: WPI masses m8 = 0.363027 kg, m9 = 0.349940 kg and the
# rotational inertias L8xx ≈ L8yy ≈ 0.0038, L8zz ≈ 0.00037 kg·m² (Ferro, about the frame).
TRUE_INERTIA = InertialParams(
    yaw=Body(1.4705, (0.0, 0.0, 0.0190), _diag(0.0010, 0.0010, 0.00093)),
    pitch=Body(3.78, (-0.0068, 0.0, -0.00739), _diag(0.1640, 0.0200, 0.1630)),
    carriage=Body(0.363027, (0.0, 0.0, 0.0), _diag(0.0038, 0.0038, 0.00037)),
    counterweight=Body(0.349940, (0.0, 0.0, 0.0), _diag(0.0036, 0.0036, 0.00044)),
    carriage_com=0.0,
    counterweight_com=0.195,
)

# Nominal (controller) model: Fontanelli 2017 insertion stage (mass5 = 0.2377 kg,
# mass9 = 0.179 kg), CAD-mass yaw/pitch with a rounder inertia estimate.
NOMINAL_INERTIA = InertialParams(
    yaw=Body(1.4705, (0.0, 0.0, 0.0150), _diag(0.0012, 0.0012, 0.0010)),
    pitch=Body(3.78, (-0.0060, 0.0, -0.0065), _diag(0.1500, 0.0200, 0.1500)),
    carriage=Body(0.2377, (0.0, 0.0, 0.0), _diag(0.0030, 0.0030, 0.0003)),
    counterweight=Body(0.179, (0.0, 0.0, 0.0), _diag(0.0030, 0.0030, 0.0003)),
    carriage_com=0.0,
    counterweight_com=0.195,
)


@dataclass(frozen=True)
class FrictionParams:
    """Joint friction, τ_f = Fc·tanh(q̇/v_smooth) + Fv·q̇ + cable Stribeck term (joint 3).

    Coulomb ``coulomb`` and viscous ``viscous``: WPI 2019 identification (params.json keys
    1, 2, 8: Fc 0.0500 / 0.0668 / 0.4476, Fv 0.0905 / 0.2181 / 1.2036; docs/model_parameters.md §3).
    ``v_smooth`` = 1/50: Fontanelli's tanh(50·q̇) smooth sign (PSM_F.cpp).
    The insertion cable adds a Stribeck (breakaway) excess ``stribeck_force`` that decays
    with exp(−(q̇/``stribeck_velocity``)²) and a cable viscous term: the paper's "large and
    uncertain" prismatic-joint friction, which neither identification resolves (Fontanelli
    found Fs3 = 0.596 N and Fv3 = 2.69 N·s/m, WPI 0.448 N and 1.20 N·s/m — the difference is
    the uncertainty we model). Engineering estimate: breakaway excess 0.6 N decaying over
    0.04 m/s (so friction falls with speed between ~0.03 and ~0.1 m/s, a Stribeck curve),
    1.5 N·s/m cable viscous.
    """

    coulomb: tuple[float, float, float] = (0.050003, 0.066820, 0.447595)
    viscous: tuple[float, float, float] = (0.090533, 0.218062, 1.203565)
    v_smooth: tuple[float, float, float] = (0.02, 0.02, 0.02)
    stribeck_force: float = 0.6
    stribeck_velocity: float = 0.04
    cable_viscous: float = 1.5


@dataclass(frozen=True)
class SpringParams:
    """Joint springs and constant offsets, τ_k = K·q + O (a conservative, potential term).

    K1, K2 and O1, O2: Fontanelli 2017 (PSM_K.cpp: K 0.135145 / 0.355716 N·m/rad,
    O 0.00726 / 0.075896 N·m); no spring on insertion (docs/model_parameters.md §3). The WPI offsets
    Fo (−0.300, +0.142, +0.0039) are omitted: they absorb the gravity/spring bias of that
    identification and would double-count with the springs.
    """

    stiffness: tuple[float, float, float] = (0.135145, 0.355716, 0.0)
    offset: tuple[float, float, float] = (0.00726, 0.075896, 0.0)


@dataclass(frozen=True)
class HardStopParams:
    """Mechanical end stops just outside the soft limits: a unilateral spring (conservative,
    stored energy counted in E_mech) plus a damper active only while in contact.
    Engineering estimate; the PSM has stops a few degrees / mm beyond the soft limits.
    """

    margin: tuple[float, float, float] = (0.035, 0.035, 0.005)  # rad, rad, m beyond Q_MIN/Q_MAX
    stiffness: tuple[float, float, float] = (200.0, 200.0, 2.0e4)  # N·m/rad, N·m/rad, N/m
    damping: tuple[float, float, float] = (2.0, 2.0, 50.0)  # N·m·s/rad, N·m·s/rad, N·s/m


@dataclass(frozen=True)
class DisturbanceParams:
    """External disturbance F̃(t) of eq. (1): a_i·sin(2π·f_i·t + φ_i) per joint (N·m, N)."""

    amplitude: tuple[float, float, float] = (0.1, 0.1, 0.5)
    frequency: tuple[float, float, float] = (1.3, 1.7, 2.1)  # Hz
    phase: tuple[float, float, float] = (0.0, 0.5, 1.0)  # rad
