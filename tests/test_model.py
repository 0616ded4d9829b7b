"""Kinematics (DH chain), the pinocchio rigid-body model and its fitted parameters, and the
generated closed form (fgds_fmu/model/closed_form.py) against pinocchio."""
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from fgds_fmu.model import NOMINAL_INERTIA, TRUE_INERTIA, RigidBodyModel
from fgds_fmu.model.kinematics import (
    LIMITS, joint_transforms, mdh_transform, tip_jacobian, tip_jacobian_fast, tip_position, tip_position_fast,
    tip_positions)
from fgds_fmu.model import closed_form
from fgds_fmu.model.parameters import GRAVITY
from fgds_fmu.model.rigid_body import closed_form_parameters
from random_inertia import random_inertia

RNG = np.random.default_rng(10)


def random_q(n=50):
    return RNG.uniform(LIMITS.q_min, LIMITS.q_max, size=(n, 3))


def test_dh_rows_are_psm_json():
    # At q = 0: adaptor at (0, 0, +0.4318) in the RCM frame, insertion along -z
    # (derived from PSM.json, docs/model_parameters.md §1).
    t03 = joint_transforms([0, 0, 0])[-1]
    np.testing.assert_allclose(t03[:3, 3], [0, 0, 0.4318], atol=1e-15)
    np.testing.assert_allclose(t03[:3, 2], [0, 0, -1], atol=1e-15)
    # Positive yaw about -y, positive pitch about -x of the RCM frame.
    np.testing.assert_allclose(joint_transforms([0, 0, 0])[0][:3, 2], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(joint_transforms([0, 0, 0])[1][:3, 2], [-1, 0, 0], atol=1e-15)
    # One MDH row by hand: RotX(a)·TransX(r)·RotZ(t)·TransZ(d).
    a, r, t, d = 0.3, 0.2, -0.7, 0.05
    ca, sa, ct, st = np.cos(a), np.sin(a), np.cos(t), np.sin(t)
    craig = np.array([[ct, -st, 0, r], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])
    np.testing.assert_allclose(mdh_transform(a, r, t, d), craig, atol=1e-15)


def test_tip_positions_of_many_rows_equal_the_one_row_closed_form():
    qs = np.array(list(random_q()))
    rows = np.array([tip_position_fast(q, 0.3) for q in qs])
    assert np.array_equal(tip_positions(qs, 0.3), rows)


def test_forward_kinematics_closed_form_and_pinocchio_match_the_dh_chain():
    rb = RigidBodyModel(NOMINAL_INERTIA)
    for q in random_q():
        np.testing.assert_allclose(tip_position_fast(q), tip_position(q), atol=1e-14)
        pin.forwardKinematics(rb.model, rb.data, np.array([q[0], q[1], q[2], -q[2]]))
        for i, t in enumerate(joint_transforms(q)):
            np.testing.assert_allclose(rb.data.oMi[i + 1].homogeneous, t, atol=1e-14)


def test_tip_point_is_the_tool_offset_along_the_shaft():
    q = np.array([0.2, -0.3, 0.1])
    t03 = joint_transforms(q)[-1]
    for off in (0.0, 0.4162, 0.5):
        np.testing.assert_allclose(tip_position(q, off), t03[:3, 3] + off * t03[:3, 2], atol=1e-15)
    # At q3 = 0 the default tip (wrist pitch) is 15.6 mm outside the RCM
    # (PSM.json and LARGE_NEEDLE_DRIVER_400006.json, docs/model_parameters.md §1).
    assert np.linalg.norm(tip_position([0, 0, 0])) == pytest.approx(0.0156, abs=1e-12)


def test_jacobian_is_the_derivative_of_the_tip_position():
    for q in random_q(30):
        jac = tip_jacobian(q)
        np.testing.assert_allclose(tip_jacobian_fast(q), jac, atol=1e-14)
        h = 1e-6
        fd = np.column_stack([(tip_position(q + h * e) - tip_position(q - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(jac, fd, atol=1e-8)


@pytest.mark.parametrize("params", [NOMINAL_INERTIA, TRUE_INERTIA], ids=["nominal", "true"])
def test_mass_matrix_is_symmetric_positive_definite(params):
    rb = RigidBodyModel(params)
    for q in random_q():
        h = rb.mass_matrix(q)
        np.testing.assert_allclose(h, h.T, atol=1e-15)
        assert np.linalg.eigvalsh(h).min() > 1e-4
        qd = RNG.normal(size=3)
        assert rb.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ h @ qd, rel=1e-12)


@pytest.mark.parametrize("params", [NOMINAL_INERTIA, TRUE_INERTIA], ids=["nominal", "true"])
def test_gravity_is_the_gradient_of_the_potential_energy(params):
    rb = RigidBodyModel(params)
    h = 1e-6
    for q in random_q():
        fd = np.array([(rb.potential_energy(q + h * e) - rb.potential_energy(q - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(rb.gravity(q), fd, atol=1e-8)


def test_coriolis_vector_is_quadratic_in_velocity_and_passive():
    rb = RigidBodyModel(TRUE_INERTIA)
    for q in random_q(20):
        qd = RNG.normal(size=3)
        v = rb.coriolis(q, qd)
        np.testing.assert_allclose(rb.coriolis(q, 2 * qd), 4 * v, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(rb.coriolis(q, np.zeros(3)), 0, atol=1e-14)
        # dT/dt along a motion equals q̇ᵀ(H·q̈ + V): the skew-symmetry (passivity) property.
        qdd = RNG.normal(size=3)
        dt = 1e-6
        dT = (rb.kinetic_energy(q + dt * qd, qd + dt * qdd) - rb.kinetic_energy(q - dt * qd, qd - dt * qdd)) / (2 * dt)
        assert dT == pytest.approx(qd @ (rb.mass_matrix(q) @ qdd + v), rel=1e-6, abs=1e-9)
        # inverse dynamics = H·q̈ + V + G, forward dynamics its inverse.
        tau = rb.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(tau, rb.mass_matrix(q) @ qdd + v + rb.gravity(q), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(rb.forward_dynamics(q, qd, tau), qdd, rtol=1e-9, atol=1e-10)


def test_counterweight_makes_m33_the_sum_and_gravity_the_difference():
    for params in (TRUE_INERTIA, NOMINAL_INERTIA):
        rb = RigidBodyModel(params)
        m8, m9 = params.carriage.mass, params.counterweight.mass
        for q in random_q(20):
            assert rb.mass_matrix(q)[2, 2] == pytest.approx(m8 + m9, rel=1e-12)
            g3 = -(m8 - m9) * GRAVITY * np.cos(q[0]) * np.cos(q[1])  # dvrkDynamics.cpp (Ferro et al.)
            assert rb.gravity(q)[2] == pytest.approx(g3, rel=1e-10, abs=1e-12)


def test_true_model_reproduces_the_wpi_derived_values():
    """docs/model_parameters.md §2.1: the Ferro et al. closed form evaluated with the WPI 2019
    parameters."""
    rb = RigidBodyModel(TRUE_INERTIA)
    for q3, m11, m22 in ((0.0, 0.254, 0.253), (0.1, 0.216, 0.214), (0.24, 0.186, 0.184)):
        h = rb.mass_matrix([0, 0, q3])
        assert h[0, 0] == pytest.approx(m11, rel=0.02)
        assert h[1, 1] == pytest.approx(m22, rel=0.02)
        assert h[2, 2] == pytest.approx(0.713, rel=0.005)
    np.testing.assert_allclose(rb.gravity([0, 0, 0.1]), [0.274, -0.252, -0.128], rtol=0.01)


def test_nominal_model_differs_from_the_true_one():
    """The controller's model must be wrong in a known way (what FGDS has to be robust to)."""
    nom, true = RigidBodyModel(NOMINAL_INERTIA), RigidBodyModel(TRUE_INERTIA)
    q = np.array([0.0, 0.0, 0.1])
    assert nom.mass_matrix(q)[2, 2] == pytest.approx(0.4167, rel=1e-3)  # Fontanelli M33
    assert nom.gravity(q)[2] == pytest.approx(-0.576, rel=0.01)  # Fontanelli net insertion load
    assert abs(true.mass_matrix(q)[0, 0] / nom.mass_matrix(q)[0, 0] - 1) > 0.1


def _close(a, b, tol=1e-12):
    """Equal to ``tol`` relative to the larger magnitude of the set (absolute below 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b))) <= tol * max(1.0, float(np.max(np.abs(a))), float(np.max(np.abs(b))))


@pytest.mark.parametrize("which", ["true", "nominal", "random"])
def test_closed_form_terms_equal_pinocchio(which):
    """RigidBodyModel.terms and closed_form.potential (the generated Python closed form,
    which PSMPlant evaluates) agree with pinocchio's CRBA, nonLinearEffects and potential
    energy to 1e-12 at random states, inside and beyond the joint limits, for the true, the nominal and fully
    populated random parameters, with the plant's uncertainty scaling (mass, counterweight —
    0 included — and gravity)."""
    rng = np.random.default_rng(34)
    base = {"true": TRUE_INERTIA, "nominal": NOMINAL_INERTIA}.get(which)
    scalings = [(1.0, 1.0, GRAVITY), (0.7, 1.0, GRAVITY), (1.3, 0.0, GRAVITY), (5.0, 5.0, GRAVITY),
                (0.1, 2.0, 0.0), (float(rng.uniform(0.7, 1.3)), float(rng.uniform(0, 5)), float(rng.uniform(5, 12)))]
    for ms, cs, g in scalings:
        rb = RigidBodyModel((base or random_inertia(rng)).scaled(ms, cs), g)
        for _ in range(40):
            q = rng.uniform(np.array(LIMITS.q_min) - 0.3, np.array(LIMITS.q_max) + 0.3)
            qd = rng.normal(scale=[2.0, 2.0, 0.5])
            h00, h01, h02, h11, h12, h22, n0, n1, n2 = rb.terms(q.tolist(), qd.tolist())
            h = np.array([[h00, h01, h02], [h01, h11, h12], [h02, h12, h22]])
            assert _close(h, rb.mass_matrix(q)), (which, ms, cs, g, q, h - rb.mass_matrix(q))
            assert _close([n0, n1, n2], rb.nonlinear_effects(q, qd)), (which, ms, cs, g, q, qd)
            u = closed_form.potential(rb.closed_form, *q.tolist())
            assert u == pytest.approx(rb.potential_energy(q), rel=1e-12, abs=1e-12)


def test_closed_form_tells_a_wrong_parameter():
    """The comparison above can fail: the pitch body's centre of mass moved by 1 mm changes
    the closed form's terms by far more than its tolerance."""
    p = TRUE_INERTIA
    moved = replace(p, pitch=replace(p.pitch, com=(p.pitch.com[0] + 1e-3, *p.pitch.com[1:])))
    q, qd = [0.3, -0.2, 0.1], [0.5, -0.4, 0.1]
    assert not _close(RigidBodyModel(p).terms(q, qd), RigidBodyModel(moved).terms(q, qd), 1e-6)


def test_closed_form_parameters_are_the_generated_order():
    """closed_form_parameters puts every body's mass, centre of mass and inertia where the
    generated module's PARAMETERS says, inertia products from the upper triangle."""
    values = dict(zip(closed_form.PARAMETERS, closed_form_parameters(TRUE_INERTIA, 9.5)))
    assert len(values) == len(closed_form.PARAMETERS)
    c = TRUE_INERTIA.carriage
    assert (values["m_carriage"], values["carriage_c2"], values["I_carriage_yz"]) == (c.mass, c.com[1], c.inertia[1][2])
    assert (values["g"], values["counterweight_com"]) == (9.5, TRUE_INERTIA.counterweight_com)


def test_closed_form_comparison_tells_every_coefficient_off_by_1e_9():
    """Mutants of the generated module: each of its N_COEFFS polynomial coefficients moved by
    1e-9 (in its own unit: kg·m², kg·m, N·m, J) is caught by the 1e-12 comparison with
    pinocchio above at some of 20 random states — no coefficient goes unchecked."""
    rng = np.random.default_rng(8)
    rb = RigidBodyModel(random_inertia(rng).scaled(1.1, 0.9), GRAVITY)
    states = [(rng.uniform(LIMITS.q_min, LIMITS.q_max), rng.normal(scale=[2.0, 2.0, 0.5])) for _ in range(20)]
    refs = [(rb.mass_matrix(q), rb.nonlinear_effects(q, qd), rb.potential_energy(q)) for q, qd in states]
    good = list(rb.closed_form)
    assert len(good) == closed_form.N_COEFFS

    def caught() -> bool:
        for (q, qd), (h_ref, n_ref, u_ref) in zip(states, refs):
            h00, h01, h02, h11, h12, h22, n0, n1, n2 = rb.terms(q.tolist(), qd.tolist())
            h = np.array([[h00, h01, h02], [h01, h11, h12], [h02, h12, h22]])
            u = closed_form.potential(rb.closed_form, *q.tolist())
            if not (_close(h, h_ref) and _close([n0, n1, n2], n_ref) and u == pytest.approx(u_ref, rel=1e-12, abs=1e-12)):
                return True
        return False

    assert not caught()
    missed = []
    for i in range(len(good)):
        rb.closed_form = [*good[:i], good[i] + 1e-9, *good[i + 1:]]
        if not caught():
            missed.append(i)
    rb.closed_form = good
    assert missed == []
