"""Theorem 1 (eq. 22) checks of the FGDS law: the exact bounds, the margins reported per
step and per sample, and the messages -- what mutation testing found unpinned
(``docs/mutation_testing.md``)."""
import numpy as np
import pytest

from fgds_fmu.control import FGDSController, FGDSParams, TheoremBoundError, check_theorem1
from fgds_fmu.control.dynamic_surface import theorem1_margin


class ZeroModel:
    """inverse_dynamics = 0: the margins do not depend on the model."""

    def inverse_dynamics(self, q, qd, qdd):
        return np.zeros(3)


def _params(**change):
    return FGDSParams(**{**FGDSParams().__dict__, **change})


@pytest.mark.parametrize("change, margin, value", [
    (dict(k1_min=(2.5, 5.0, 5.0)), "k1_star", 0.5),            # K1* = 0.5: allowed
    (dict(epsilon=0.4375), "k2_star", 0.5),                     # 0.4375·4 − 1.25
    (dict(tau2=1 / 1.75), "lambda2", 0.5),                      # 1.75 − 1.25
    (dict(k1_max=(200.0, 40.0, 40.0)), "zeta", None),          # K·T = 0.2: the limit itself
])
def test_small_positive_margins_are_accepted(change, margin, value):
    margins = check_theorem1(_params(**change))
    if value is not None:
        assert margins[margin] == pytest.approx(value, rel=1e-12)
    assert margins["zeta"] == min(margins["k1_star"], margins["k2_star"], margins["lambda2"]) > 0


@pytest.mark.parametrize("change, match", [
    (dict(epsilon=0.3125), r"ε·k1_min > 1\.25"),              # K2* = 0.3125·4 − 1.25 = 0 exactly
    (dict(epsilon=6.0), r"max\(K1, K2\)·T = 0\.24 > 0\.2"),     # K2 = 6·40 dominates K1 = 40
    (dict(k1_min=(0.0, 5.0, 5.0)), r"^k1_min must be finite and > 0"),
    (dict(k1_max=(40.0, -1.0, 40.0)), r"^k1_max must be finite and > 0"),
    (dict(period=0.0), r"^FGDS parameter period must be finite and > 0, got 0\.0$"),
    (dict(tau2=0), r"^FGDS parameter tau2 must be finite and > 0, got 0$"),
])
def test_configurations_at_or_beyond_a_bound_are_refused_by_name(change, match):
    with pytest.raises(ValueError, match=match):
        check_theorem1(_params(**change))


def test_every_violated_bound_is_named_in_one_message():
    with pytest.raises(TheoremBoundError) as err:
        check_theorem1(_params(k1_min=(2.0, 5.0, 5.0), epsilon=0.5, tau2=1.0))
    head = "FGDS configuration violates Theorem 1 (eq. 22): "
    text = str(err.value)
    assert text.startswith(head)
    parts = text[len(head):].split("; ")
    assert [p.split(" ")[0] for p in parts] == ["K1", "K2", "1/τ2"]
    assert parts[0] == "K1 ≥ 2 + K1* with K1* > 0 needs k1_min > 2 (got min k1_min = 2)"


@pytest.mark.parametrize("change, smallest", [
    (dict(), "k1_star"),
    (dict(epsilon=0.35), "k2_star"),       # K2 = 0.35·K1 ≥ 1.4: K2* ≥ 0.15
    (dict(tau2=0.7), "lambda2"),           # 1/0.7 − 1.25 = 0.18
])
def test_margins_of_a_step_are_the_gains_minus_their_bounds(change, smallest):
    ctl = FGDSController(ZeroModel(), _params(**change))
    q = np.array([0.1, -0.2, 0.1])
    ctl.step(q, np.zeros(3), q + [0.003, -0.001, 0.0005], np.zeros(3), np.zeros(3))
    k1, k2 = ctl.last_step["K1"], ctl.last_step["K2"]
    m = ctl.margins()
    assert m["k1_star"] == pytest.approx(min(k1) - 2.0, rel=1e-12)
    assert m["k2_star"] == pytest.approx(min(k2) - 1.25, rel=1e-12)
    assert m["lambda2"] == pytest.approx(1.0 / ctl.params.tau2 - 1.25, rel=1e-12)
    assert m["zeta"] == m[smallest] == min(m["k1_star"], m["k2_star"], m["lambda2"])


def test_theorem1_margin_per_sample():
    k1 = np.array([[4.0, 5.0, 6.0], [10.0, 3.0, 9.0], [40.0, 40.0, 40.0]])
    k2 = np.array([[4.0, 5.0, 6.0], [10.0, 3.0, 9.0], [1.5, 40.0, 40.0]])
    zeta = theorem1_margin(k1, k2, tau2=0.25)         # 1/τ2 − 5/4 = 2.75
    np.testing.assert_allclose(zeta, [2.0, 1.0, 0.25], rtol=0, atol=1e-15)
    assert zeta.shape == (3,)
    np.testing.assert_allclose(theorem1_margin(k1, k2, tau2=0.5), [0.75, 0.75, 0.25], rtol=0)
    np.testing.assert_allclose(theorem1_margin(k1[0], k2[0], tau2=0.005), 2.0, rtol=0)
