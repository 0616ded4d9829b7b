"""The C plant against the Python reference, term by term: accelerations at random states
(plant.py PSMPlant.acceleration), the rigid body against pinocchio on the same 4-joint
tree, and the outputs (tip, energy, friction, saturation)."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from fgds_fmu.model.parameters import TRUE_INERTIA
from fgds_fmu.model.rigid_body import S_MAP, build_pinocchio_model
from fgds_fmu.model.kinematics import tip_position_fast

TOL = 1e-9  # relative, the agreement asked of the C plant
RIGID_ONLY = {"friction_scale": 0.0, "spring_scale": 0.0, "hard_stops": False, "disturbance_amplitude": 0.0}


def rel_err(actual, expected) -> float:
    """Norm-wise relative error max|a - e| / max|e| of one vector."""
    expected = np.asarray(expected, dtype=float)
    return float(np.max(np.abs(np.asarray(actual) - expected)) / max(np.max(np.abs(expected)), 1e-300))


def random_states(rng, n):
    """States inside and a bit beyond the end stops (Q_MIN/Q_MAX ± 0.1 rad / 0.02 m), so the
    stop springs and dampers are exercised; efforts past effort_max; contact forces."""
    for _ in range(n):
        yield (rng.uniform([-1.7, -1.05, -0.02], [1.7, 1.05, 0.26]), rng.normal(size=3) * [1.0, 1.0, 0.1],
               rng.uniform(-4, 4, 3) * [1, 1, 3], rng.uniform(0, 10), rng.normal(size=3) * 2)


@pytest.mark.parametrize("hard_stops", [True, False])
@pytest.mark.parametrize("disturbance", [0.0, 1.0])
def test_acceleration_equals_python_at_random_states(make_plant, reference_plant, hard_stops, disturbance):
    params = {"hard_stops": hard_stops, "disturbance_amplitude": disturbance}
    fmu, ref = make_plant(params), reference_plant(params)
    rng = np.random.default_rng(1 + hard_stops + int(2 * disturbance))
    worst, in_stop = 0.0, 0
    for q, qd, tau, t, f_e in random_states(rng, 1000):
        worst = max(worst, rel_err(fmu.acceleration(q, qd, tau, t, f_e), ref.acceleration(q, qd, tau, t, f_e)))
        in_stop += bool(np.any(ref.stop(q, qd)))
    assert worst < TOL, f"max relative error {worst:.3g}"
    assert not hard_stops or in_stop > 50  # the stop branch was exercised


def _pinocchio_acceleration(model, data, q, qd, tau):
    """q'' of the constrained tree by CRBA + RNEA and the S projection (rigid_body.py)."""
    qf, vf = S_MAP @ q, S_MAP @ qd
    m = pin.crba(model, data, qf)
    m = np.triu(m) + np.triu(m, 1).T
    h = S_MAP.T @ m @ S_MAP
    nle = S_MAP.T @ pin.rnea(model, data, qf, vf, np.zeros(4))
    return h, nle, np.linalg.solve(h, tau - nle)


def _random_inertia_parameters(rng) -> dict:
    """FMU parameters for bodies with off-centre COMs and full inertia tensors (kept positive
    definite: diagonal dominance), plus random COM offsets along the insertion."""
    params = {}
    for body in ("yaw", "pitch", "carriage", "counterweight"):
        params[f"inertia.{body}.mass"] = rng.uniform(0.2, 4.0)
        for i in (1, 2, 3):
            params[f"inertia.{body}.com[{i}]"] = rng.uniform(-0.05, 0.05)
        diag = rng.uniform(0.001, 0.1, 3)
        params.update({f"inertia.{body}.I{a}": d for a, d in zip(("xx", "yy", "zz"), diag)})
        off = rng.uniform(-0.2, 0.2, 3) * min(diag)
        params.update({f"inertia.{body}.I{a}": o for a, o in zip(("xy", "xz", "yz"), off)})
    params["inertia.carriage_com"] = rng.uniform(-0.05, 0.05)
    params["inertia.counterweight_com"] = rng.uniform(0.1, 0.3)
    return params


@pytest.mark.parametrize("seed", [None, 11, 12])
def test_rigid_body_equals_pinocchio_on_the_same_tree(make_plant, reference_plant, seed):
    params = dict(RIGID_ONLY)
    if seed is not None:
        params.update(_random_inertia_parameters(np.random.default_rng(seed)))
        params.update({"mass_scale": 1.3, "counterweight_scale": 0.8, "gravity": 9.7})
    fmu = make_plant(params)
    ip = reference_plant(params).params
    model = build_pinocchio_model(ip.inertia.scaled(ip.mass_scale, ip.counterweight_scale), ip.gravity)
    data = model.createData()
    rng = np.random.default_rng(seed or 10)
    worst = {"H": 0.0, "V+G": 0.0, "qdd": 0.0}
    for q, qd, tau, t, _f_e in random_states(rng, 300):
        h_ref, nle_ref, qdd_ref = _pinocchio_acceleration(model, data, q, qd, tau)
        h, nle = fmu.rigid_body(q, qd)
        worst["H"] = max(worst["H"], rel_err(h, h_ref))
        worst["V+G"] = max(worst["V+G"], rel_err(nle, nle_ref))
        worst["qdd"] = max(worst["qdd"], rel_err(fmu.acceleration(q, qd, tau, t, np.zeros(3)), qdd_ref))
    assert max(worst.values()) < TOL, worst


def test_default_inertia_is_the_true_plant(reference_plant):
    assert reference_plant({}).params.inertia == TRUE_INERTIA


def test_outputs_equal_the_python_definitions(make_plant, reference_plant):
    """After each step: x_tip (kinematics.tip_position_fast), E_mech (PSMPlant.energy),
    tau_friction (PSMPlant.friction at qd) and tau_applied (PSMPlant.saturate of the input)."""
    params = {"qd0[1]": 0.8, "qd0[2]": -0.5, "qd0[3]": 0.05, "tool_offset": 0.425}
    fmu, ref = make_plant(params), reference_plant({"tool_offset": 0.425})
    names = ([f"q[{i}]" for i in (1, 2, 3)] + [f"qd[{i}]" for i in (1, 2, 3)] + [f"x_tip[{i}]" for i in (1, 2, 3)]
             + ["E_mech"] + [f"tau_friction[{i}]" for i in (1, 2, 3)] + [f"tau_applied[{i}]" for i in (1, 2, 3)])
    worst = 0.0
    for k in range(300):
        tau = [4.0 * math.sin(0.03 * k), -1.0, 12.0 * math.cos(0.02 * k)]  # saturates on joints 1 and 3
        fmu.set({f"tau[{i}]": v for i, v in enumerate(tau, 1)})
        y = fmu.get(names)
        q, qd = y[0:3], y[3:6]
        expected = np.concatenate([tip_position_fast(q, 0.425), [ref.energy(q, qd)], ref.friction(qd),
                                   ref.saturate(tau)])
        worst = max(worst, max(rel_err(y[6:9], expected[0:3]), rel_err(y[9:10], expected[3:4]),
                               rel_err(y[10:13], expected[4:7]), rel_err(y[13:16], expected[7:10])))
        fmu.slave.doStep(k * 1e-3, 1e-3)
    assert worst < TOL, worst
