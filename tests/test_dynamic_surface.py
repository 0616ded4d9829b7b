"""The FGDS law, eqs. (8)-(22): one step by hand, the exact filter, Theorem 1, state."""
import math

import numpy as np
import pytest

from fgds_fmu.control import FGDSController, FGDSParams, TheoremBoundError, check_theorem1
from fgds_fmu.model import nominal_model


class KnownModel:
    """A model with constant, known H, V, G: inverse_dynamics = H·a + V + G."""

    H = np.array([[0.3, 0.01, 0.0], [0.01, 0.25, 0.02], [0.0, 0.02, 0.7]])
    V = np.array([0.05, -0.02, 0.1])
    G = np.array([0.3, -0.2, -0.5])

    def inverse_dynamics(self, q, qd, qdd):
        return self.H @ np.asarray(qdd) + self.V + self.G


PARAMS = FGDSParams(period=1e-3, tau2=0.01, epsilon=1.5, k1_min=(4.0, 5.0, 6.0), k1_max=(40.0, 30.0, 20.0))


def expected_k1(ctl, s1, ds1):
    w = ctl.fuzzy.rule_weights(s1, ds1)  # explicit 25-rule form, independent of gains()
    return ctl.fuzzy.k_min + (ctl.fuzzy.k_max - ctl.fuzzy.k_min) * (w * ctl.fuzzy.table).sum(axis=(1, 2))


def test_two_steps_match_hand_computation():
    ctl = FGDSController(KnownModel(), PARAMS)
    m = KnownModel
    q, qd = np.array([0.10, -0.20, 0.12]), np.array([0.30, 0.10, -0.02])
    qr, qdr = np.array([0.102, -0.197, 0.121]), np.array([0.28, 0.12, -0.01])
    tau = ctl.step(q, qd, qr, qdr, np.zeros(3))
    s1, ds1 = q - qr, qd - qdr  # (8), (9)
    k1 = expected_k1(ctl, s1, ds1)
    k2 = 1.5 * k1
    xbar2 = -k1 * s1 + qdr  # (10)
    x2f = xbar2  # (11) initial condition
    s2 = qd - x2f  # (12)
    expected = m.G + m.V + m.H @ (-k2 * s2 + (xbar2 - x2f) / 0.01)  # (15)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    d = ctl.diagnostics
    np.testing.assert_allclose(d["S1"], s1, rtol=1e-12)
    np.testing.assert_allclose(d["S2"], s2, rtol=1e-12)
    np.testing.assert_allclose(d["K1"], k1, rtol=1e-12)
    np.testing.assert_allclose(d["K2"], k2, rtol=1e-12)
    # Second step: the filter has moved by its exact ZOH update, x̄2 is new.
    x2f_1 = xbar2 + (x2f - xbar2) * math.exp(-1e-3 / 0.01)
    q2, qd2, qr2, qdr2 = q + 3e-4, qd + 0.01, qr + 2.8e-4, qdr - 0.004
    tau2 = ctl.step(q2, qd2, qr2, qdr2, np.zeros(3))
    s1b, ds1b = q2 - qr2, qd2 - qdr2
    k1b = expected_k1(ctl, s1b, ds1b)
    xbar2b = -k1b * s1b + qdr2
    s2b = qd2 - x2f_1
    expected2 = m.G + m.V + m.H @ (-1.5 * k1b * s2b + (xbar2b - x2f_1) / 0.01)
    np.testing.assert_allclose(tau2, expected2, rtol=1e-12)
    np.testing.assert_allclose(ctl.get_state()["x2f"], xbar2b + (x2f_1 - xbar2b) * math.exp(-0.1), rtol=1e-12)


def test_interaction_force_adds_jacobian_transpose():
    from fgds_fmu.model.kinematics import tip_jacobian

    a, b = FGDSController(KnownModel(), PARAMS), FGDSController(KnownModel(), PARAMS)
    args = (np.array([0.2, 0.1, 0.1]), np.zeros(3), np.array([0.2, 0.1, 0.1]), np.zeros(3), np.zeros(3))
    fe = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(b.step(*args, f_e=fe) - a.step(*args), tip_jacobian(args[0]).T @ fe, rtol=1e-12)


def test_filter_update_is_exact_for_a_constant_input():
    """(11) with x̄2 held constant: x2f(nT) = x̄2 + (x2f(0) − x̄2)·exp(−nT/τ2), exactly,
    even for T > 2·τ2 where forward Euler would diverge."""
    for tau2 in (0.05, 0.0004):
        p = FGDSParams(period=1e-3, tau2=tau2)
        ctl = FGDSController(KnownModel(), p)
        q = np.array([0.1, 0.2, 0.1])
        ctl.step(q, np.zeros(3), q, np.zeros(3), np.zeros(3))  # S1 = 0 -> x̄2 = q̇_ref = 0
        x0 = np.array([0.5, -0.3, 0.2])
        state = ctl.get_state()
        state["x2f"] = x0.tolist()
        ctl.set_state(state)
        for n in range(1, 60):
            ctl.step(q, np.zeros(3), q, np.zeros(3), np.zeros(3))
            np.testing.assert_allclose(ctl.get_state()["x2f"], x0 * math.exp(-n * 1e-3 / tau2), rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("change, match", [
    (dict(k1_min=(2.0, 5.0, 5.0)), "k1_min > 2"),
    (dict(k1_min=(2.2, 5.0, 5.0), epsilon=0.5), "ε·k1_min > 1.25"),
    (dict(tau2=0.8), "τ2 < 0.8"),
    (dict(tau2=2.0), "τ2 < 0.8"),
    (dict(k1_max=(400.0, 40.0, 40.0)), "too high for the control period"),
    (dict(epsilon=-1.0), "epsilon"),
    (dict(period=float("nan")), "period"),
])
def test_configurations_violating_theorem1_are_refused(change, match):
    params = FGDSParams(**{**FGDSParams().__dict__, **change})
    with pytest.raises(ValueError, match=match):
        FGDSController(KnownModel(), params)


def test_theorem1_bounds_hold_and_margins_reported_every_step():
    ctl = FGDSController(nominal_model())
    design = check_theorem1(ctl.params)
    assert design["zeta"] > 0 and design == ctl.design_margins
    rng = np.random.default_rng(3)
    for _ in range(2000):
        q = rng.uniform([-1, -0.8, 0.02], [1, 0.8, 0.22])
        ctl.step(q, rng.normal(size=3), q + rng.normal(size=3) * 0.02, rng.normal(size=3), rng.normal(size=3))
        m = ctl.margins()
        k1 = np.asarray(ctl.diagnostics["K1"])
        assert np.all(k1 >= 2.0 + design["k1_star"] - 1e-12)
        assert m["k1_star"] > 0 and m["k2_star"] > 0 and m["lambda2"] > 0
        assert m["zeta"] == min(m["k1_star"], m["k2_star"], m["lambda2"]) >= design["zeta"] - 1e-12


def test_theorem_error_is_a_value_error():
    assert issubclass(TheoremBoundError, ValueError)


@pytest.mark.parametrize("bad", [
    dict(q=[np.nan, 0, 0.1]), dict(qd=[0, np.inf, 0]), dict(q_ref=[0, 0]), dict(qdd_ref="abc"),
    dict(f_e=[0, 0, np.nan]),
])
def test_bad_input_is_refused_and_loses_nothing(bad):
    ctl = FGDSController(nominal_model())
    args = dict(q=[0.1, 0.1, 0.1], qd=[0.0, 0.0, 0.0], q_ref=[0.11, 0.1, 0.1], qd_ref=[0.0, 0.0, 0.0],
                qdd_ref=[0.0, 0.0, 0.0])
    ctl.step(**args)
    before = ctl.get_state()
    with pytest.raises(ValueError):
        ctl.step(**{**args, **bad})
    assert ctl.get_state() == before


def test_state_save_restore_and_reset_reproduce_the_run():
    ctl = FGDSController(nominal_model())
    rng = np.random.default_rng(4)
    inputs = [(rng.uniform(0.05, 0.2, 3), rng.normal(size=3) * 0.1, rng.uniform(0.05, 0.2, 3),
               rng.normal(size=3) * 0.1, rng.normal(size=3)) for _ in range(200)]
    first = [ctl.step(*x) for x in inputs]
    ctl.reset()
    for x in inputs[:100]:
        ctl.step(*x)
    saved = ctl.get_state()
    tail = [ctl.step(*x) for x in inputs[100:]]
    ctl.set_state(saved)
    again = [ctl.step(*x) for x in inputs[100:]]
    np.testing.assert_array_equal(np.array(tail), np.array(again))
    np.testing.assert_array_equal(np.array(first[100:]), np.array(tail))
    with pytest.raises(ValueError):
        ctl.set_state({"x2f": [1.0, 2.0]})
