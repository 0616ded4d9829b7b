"""Whole runs through fmpy's FMU2Slave: against the Python PSMPlant.step loop, and the
energy balance (conservative without friction, dissipative with it)."""
from __future__ import annotations

import math

import numpy as np
import pytest

H = 1e-3  # s, communication step
STATE = [f"q[{i}]" for i in (1, 2, 3)] + [f"qd[{i}]" for i in (1, 2, 3)]
INPUTS = [f"tau[{i}]" for i in (1, 2, 3)] + [f"F_e[{i}]" for i in (1, 2, 3)]


def scripted_inputs(t: float) -> tuple[list[float], list[float]]:
    """Efforts that drive every joint into its end stops and past effort_max (insertion
    ±12 N > 9.88 N), and a varying contact force at the tip."""
    tau = [0.8 * math.sin(2 * math.pi * 0.5 * t) + 0.3 * math.sin(2 * math.pi * 1.3 * t),
           0.6 + 0.8 * math.sin(2 * math.pi * 0.7 * t),
           -0.2 + 12.0 * math.sin(2 * math.pi * 0.4 * t)]
    f_e = [0.5 * math.sin(t), 0.3, -1.0 + 0.5 * math.cos(2 * t)]
    return tau, f_e


@pytest.mark.parametrize("tolerance, bound", [(0.0, 1e-9), (None, 1e-7)])
def test_ten_seconds_equal_the_python_step_loop(make_plant, reference_plant, tolerance, bound):
    """10 s at 1 ms, stops and disturbance on. Bound per state component:
    |fmu - python| <= bound * max(1, |python|) (relative above 1 rad or 1 m, absolute below).

    With tolerance 0 (fixed-step RK4) the twins differ by rounding only. With the default
    tolerance the end stops are located as events and sub-steps split on the error
    estimate; a rounding difference (the C closed-form dynamics against pinocchio) can then
    move a located crossing or flip a split, which the tolerance (1e-8 per piece) bounds:
    hence 1e-7 over the run."""
    params = {"disturbance_amplitude": 1.0} | ({} if tolerance is None else {"tolerance": tolerance})
    start = {"q0[1]": 0.0, "q0[2]": 0.0, "q0[3]": 0.12}  # the homing posture, the scripted efforts' origin
    fmu, ref = make_plant({**params, **start}), reference_plant(params)
    vr_in, vr_out = fmu.vr(INPUTS), fmu.vr(STATE)
    q, qd = np.array([0.0, 0.0, 0.12]), np.zeros(3)
    worst, in_stop = 0.0, 0
    for k in range(10_000):
        t = k * H
        tau, f_e = scripted_inputs(t)
        q, qd, _ = ref.step(q, qd, tau, t, H, f_e)
        fmu.slave.setReal(vr_in, tau + f_e)
        fmu.slave.doStep(t, H)
        expected = np.concatenate([q, qd])
        worst = max(worst, float(np.max(np.abs(fmu.slave.getReal(vr_out) - expected) / np.maximum(1.0, np.abs(expected)))))
        in_stop += bool(np.any(ref.stop(q, np.zeros(3))))
    assert worst < bound, f"max scaled state difference {worst:.3g}"
    assert in_stop > 100  # the run went into the end stops


def _energies(fmu, steps: int) -> np.ndarray:
    (vr,) = fmu.vr(["E_mech"])
    e = [fmu.slave.getReal([vr])[0]]
    for k in range(steps):
        fmu.slave.doStep(k * H, H)
        e.append(fmu.slave.getReal([vr])[0])
    return np.array(e)


def test_energy_is_conserved_without_friction(make_plant, reference_plant):
    params = {"friction_scale": 0.0, "hard_stops": False, "q0[1]": 0.2, "q0[2]": -0.1, "q0[3]": 0.12, "qd0[1]": 0.5,
              "qd0[2]": -0.3, "qd0[3]": 0.02}
    e = _energies(make_plant(params), 5000)  # 5 s, tau = 0
    assert abs(e[0]) > 0.1
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6
    ref = reference_plant({"friction_scale": 0.0, "hard_stops": False})
    assert abs(e[0] - ref.energy([0.2, -0.1, 0.12], [0.5, -0.3, 0.02])) < 1e-12 * abs(e[0])


def test_energy_never_rises_with_friction(make_plant):
    """tau = 0, disturbance off, stops on (the yaw runs into its stop): E_mech may only fall.
    Allowance 1e-12 J per step for rounding once the arm is nearly at rest."""
    e = _energies(make_plant({"qd0[1]": 3.0, "qd0[2]": 3.0, "qd0[3]": 0.5}), 5000)
    assert np.max(np.diff(e)) <= 1e-12
    assert e[-1] < 0.2 * e[0]


@pytest.mark.parametrize("dt", [1e-3, 0.02])
def test_zero_torque_fall_equals_the_python_plant_at_any_step(make_plant, reference_plant, dt):
    """The 2 s zero-torque fall through the end stops, default settings: the FMU ends where
    the Python plant does (to 1e-7; tests/test_plant_integrator.py puts the Python plant
    within 1e-6 of the converged answer at these steps)."""
    start = {"q0[1]": 0.0, "q0[2]": 0.0, "q0[3]": 0.12}
    fmu, ref = make_plant(start), reference_plant({})
    q, qd = np.array([0.0, 0.0, 0.12]), np.zeros(3)
    for k in range(int(round(2.0 / dt))):
        q, qd, _ = ref.step(q, qd, np.zeros(3), k * dt, dt)
        fmu.slave.doStep(k * dt, dt)
    assert np.max(np.abs(fmu.get(STATE[:3]) - q)) < 1e-7
