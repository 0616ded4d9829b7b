"""The true plant: energy, friction, every switch, bad input."""
import math

import numpy as np
import pytest

from fgds_fmu.model import PlantParams, PSMPlant
from fgds_fmu.model.kinematics import EFFORT_MAX, tip_jacobian

RNG = np.random.default_rng(20)


def states(n=200):
    for _ in range(n):
        yield (RNG.uniform([-1.7, -1.0, -0.02], [1.7, 1.0, 0.26]), RNG.normal(size=3) * 0.5,
               RNG.normal(size=3) * 2, RNG.uniform(0, 5))


@pytest.mark.parametrize("kw", [{}, {"disturbance_amplitude": 1.0},
                                {"mass_scale": 1.3, "counterweight_scale": 0.0, "gravity": 9.0},
                                {"mass_scale": 0.7, "counterweight_scale": 2.5, "friction_scale": 2.0}],
                         ids=["default", "disturbance", "heavy", "light"])
def test_scalar_hot_path_equals_the_vector_terms(kw):
    """_acc (the generated closed form's H and V + G) is pinocchio's forward dynamics of the
    vector terms (the implementation before it) to 1e-12, also for scaled plants."""
    plant = PSMPlant(PlantParams(**kw))
    rb = plant.rigid_body
    for q, qd, tau, t in states():
        ref = rb.forward_dynamics(q, qd, tau - plant.spring(q) - plant.friction(qd) - plant.stop(q, qd)
                                  - plant.disturbance(t))
        np.testing.assert_allclose(plant.acceleration(q, qd, tau, t), ref, rtol=1e-12, atol=1e-12)
    q, qd, tau, t = next(states(1))
    fe = np.array([0.5, -1.0, 2.0])
    np.testing.assert_allclose(plant.acceleration(q, qd, tau, t, f_e=fe),
                               plant.acceleration(q, qd, tau - tip_jacobian(q).T @ fe, t), rtol=1e-12)


@pytest.mark.parametrize("kw", [{}, {"mass_scale": 1.3, "counterweight_scale": 0.0, "gravity": 9.0},
                                {"mass_scale": 0.7, "counterweight_scale": 2.5, "spring_scale": 2.0},
                                {"hard_stops": False}], ids=["default", "heavy", "light", "no-stops"])
def test_energy_equals_pinocchio_plus_springs_and_stops(kw):
    """energy() by the generated closed form is the pinocchio kinetic and potential energy
    (the implementation before it) plus the springs and end-stop springs, to 1e-12, inside
    and beyond the end stops, for scaled plants."""
    plant = PSMPlant(PlantParams(**kw))
    rb = plant.rigid_body
    rng = np.random.default_rng(21)
    for _ in range(200):
        q = rng.uniform(plant._stop_lo - 0.05, plant._stop_hi + 0.05)
        qd = rng.normal(size=3)
        pen = np.minimum(q - plant._stop_lo, 0.0) + np.maximum(q - plant._stop_hi, 0.0)
        ref = (rb.kinetic_energy(q, qd) + rb.potential_energy(q) + float(np.sum(0.5 * plant._k * q * q + plant._o * q))
               + (float(np.sum(0.5 * plant._stop_k * pen * pen)) if plant.params.hard_stops else 0.0))
        assert plant.energy(q, qd) == pytest.approx(ref, rel=1e-12, abs=1e-12)


def test_energy_is_conserved_without_friction_and_effort():
    plant = PSMPlant(PlantParams(friction_scale=0.0, hard_stops=False))
    q, qd = np.array([0.2, -0.1, 0.12]), np.array([0.3, -0.2, 0.05])
    e0 = plant.energy(q, qd)
    for k in range(5000):  # 5 s at 1 ms
        q, qd, _ = plant.step(q, qd, np.zeros(3), k * 1e-3, 1e-3)
    assert abs(plant.energy(q, qd) - e0) / abs(e0) < 1e-6


def test_energy_never_rises_with_friction_and_stops():
    plant = PSMPlant(PlantParams())
    q, qd = np.array([0.2, -0.1, 0.12]), np.array([0.8, -0.6, 0.1])
    e = plant.energy(q, qd)
    contact = 0
    for k in range(4000):
        q, qd, _ = plant.step(q, qd, np.zeros(3), k * 1e-3, 1e-3)
        e_new = plant.energy(q, qd)
        assert e_new <= e + 1e-12 * max(1.0, abs(e)), f"energy rose at t={k * 1e-3:.3f}s"
        contact += bool(plant.stop(q, qd).any())
        e = e_new
    assert contact > 0  # the run did exercise the end stops


def test_friction_is_dissipative_and_has_the_cable_breakaway():
    plant = PSMPlant()
    for _, qd, _, _ in states():
        assert np.all(plant.friction(qd) * qd >= 0)
    # Insertion: the cable's Stribeck excess makes the non-viscous friction fall with speed
    # after the breakaway (a Stribeck curve), ending at the Coulomb level.
    def dry(v):
        return plant.friction(np.array([0.0, 0.0, v]))[2] - (1.203565 + 1.5) * v

    assert dry(0.03) > dry(0.08) > dry(0.3)
    assert dry(0.03) > 0.447595 + 0.25
    assert dry(0.3) == pytest.approx(0.447595, rel=1e-3)


@pytest.mark.parametrize("name, check", [
    ("friction_scale", lambda p: np.allclose(p.friction(np.array([0.3, -0.2, 0.05])), 0)),
    ("spring_scale", lambda p: np.allclose(p.spring(np.array([0.3, -0.2, 0.05])), 0)),
    ("disturbance_amplitude", lambda p: np.allclose(p.disturbance(0.37), 0)),
])
def test_each_term_switches_off(name, check):
    assert check(PSMPlant(PlantParams(**{name: 0.0})))
    assert not check(PSMPlant(PlantParams(disturbance_amplitude=1.0)))


def test_counterweight_and_mass_scale_change_the_rigid_body():
    base = PSMPlant().rigid_body.mass_matrix([0, 0, 0.1])[2, 2]
    assert PSMPlant(PlantParams(counterweight_scale=0.0)).rigid_body.mass_matrix([0, 0, 0.1])[2, 2] == pytest.approx(0.363027)
    assert PSMPlant(PlantParams(mass_scale=1.3)).rigid_body.mass_matrix([0, 0, 0.1])[2, 2] == pytest.approx(1.3 * base)


def test_effort_limits_saturate_the_actuators():
    plant = PSMPlant()
    tau = np.array([10.0, -10.0, 30.0])
    np.testing.assert_allclose(plant.saturate(tau), [EFFORT_MAX[0], -EFFORT_MAX[1], EFFORT_MAX[2]])
    _, _, applied = plant.step(np.array([0, 0, 0.1]), np.zeros(3), tau, 0.0, 1e-3)
    np.testing.assert_allclose(applied, plant.saturate(tau))
    assert np.array_equal(PSMPlant(PlantParams(effort_limits=False)).saturate(tau), tau)


def test_gravity_loaded_joints_fall_without_effort():
    plant = PSMPlant()
    q, qd = np.array([0.0, 0.0, 0.12]), np.zeros(3)
    for k in range(500):
        q, qd, _ = plant.step(q, qd, np.zeros(3), k * 1e-3, 1e-3)
    assert abs(q[0]) > 0.01  # yaw swings under gravity (offset COM) against the spring


def test_rk4_converges_at_fourth_order():
    q0, qd0, tau = np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.3, 0.05]), np.array([0.2, -0.1, 0.3])

    def final(substeps):
        p = PSMPlant(PlantParams(substeps=substeps, friction_scale=0.0, hard_stops=False))
        q, qd = q0, qd0
        for k in range(100):
            q, qd, _ = p.step(q, qd, tau, k * 1e-2, 1e-2)
        return q

    ref = final(64)
    e1, e2 = np.abs(final(2) - ref).max(), np.abs(final(4) - ref).max()
    assert 10 < e1 / e2 < 24  # 2^4 = 16


@pytest.mark.parametrize("kwargs, match", [
    (dict(mass_scale=0.0), "mass_scale"), (dict(friction_scale=-1.0), "friction_scale"),
    (dict(substeps=0), "substeps"), (dict(gravity=float("nan")), "gravity"),
    (dict(effort_max=(1.0, 0.0, 1.0)), "effort_max"),
])
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PSMPlant(PlantParams(**kwargs))


@pytest.mark.parametrize("q, qd, tau, dt, match", [
    ([0, 0, 0.1], [0, 0, 0], [np.nan, 0, 0], 1e-3, "tau"),
    ([0, 0, np.inf], [0, 0, 0], [0, 0, 0], 1e-3, "q"),
    ([0, 0, 0.1], [0, 0], [0, 0, 0], 1e-3, "qd"),
    ([0, 0, 0.1], [0, 0, 0], [0, 0, 0], 0.0, "step size"),
    ([0, 0, 0.1], [0, 0, 0], [0, 0, 0], -1e-3, "step size"),
])
def test_bad_step_input_is_refused(q, qd, tau, dt, match):
    with pytest.raises(ValueError, match=match):
        PSMPlant().step(q, qd, tau, 0.0, dt)
    assert math.isfinite(PSMPlant().energy([0, 0, 0.1], [0, 0, 0]))
