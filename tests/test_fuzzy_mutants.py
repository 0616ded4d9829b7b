"""The fuzzy gain's parameter checks: what mutation testing found unpinned
(``docs/mutation_testing.md``, module ``fuzzy_bounds``).

A refused parameter is named in the message, so a configuration error points at the
value to fix; and the documented range of σ, [0.1, 2], is closed at both ends.
"""
import numpy as np
import pytest

from fgds_fmu.control.fuzzy import SIGMA_MIN, FuzzyGain

GOOD = dict(s1_scale=[0.004, 0.004, 0.002], ds1_scale=[0.04, 0.04, 0.02], k_min=4.0,
            k_max=40.0)


@pytest.mark.parametrize("name, bad", [
    ("s1_scale", [0.004, 0.0, 0.002]),
    ("ds1_scale", [0.04, 0.04, -0.02]),
    ("k_min", [4.0, float("inf"), 4.0]),
    ("k_max", 0.0),
])
def test_a_refused_parameter_is_named_with_its_values(name, bad):
    with pytest.raises(ValueError) as err:
        FuzzyGain(**{**GOOD, name: bad})
    shown = np.broadcast_to(np.asarray(bad, dtype=float), (3,)).tolist()
    assert str(err.value) == f"{name} must be finite and > 0 for every joint, got {shown}"


@pytest.mark.parametrize("sigma", [SIGMA_MIN, 1.0, 2.0])
def test_sigma_range_is_closed_at_both_ends(sigma):
    fz = FuzzyGain(**GOOD, sigma=sigma)
    assert fz.sigma == sigma
    # The widest Gaussians still give a gain inside [k_min, k_max] at the corners.
    for s in (-1.0, 0.0, 1.0):
        k = fz(np.full(3, s), np.full(3, -s))
        assert np.all((k >= 4.0) & (k <= 40.0))


@pytest.mark.parametrize("sigma", [float(np.nextafter(2.0, 3.0)), 2.5, 3.0,
                                   float(np.nextafter(SIGMA_MIN, 0.0))])
def test_sigma_just_outside_its_range_is_refused(sigma):
    with pytest.raises(ValueError) as err:
        FuzzyGain(**GOOD, sigma=sigma)
    assert str(err.value) == f"sigma must be in [0.1, 2] (normalised units), got {sigma!r}"
