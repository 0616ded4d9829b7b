"""The fuzzy gain of Table I: reproduction at the rule centres, bounds, symmetry."""
import numpy as np
import pytest

from fgds_fmu.control.fuzzy import INPUT_CENTRES, OUTPUT_CENTRES, OUTPUT_TERMS, TABLE_I, FuzzyGain, table_matrix

SCALES = (np.array([0.004, 0.004, 0.002]), np.array([0.04, 0.04, 0.02]))


@pytest.fixture
def fuzzy():
    return FuzzyGain(*SCALES, k_min=[4.0, 5.0, 6.0], k_max=[40.0, 30.0, 20.0])


def at_centre(fz, r, c):
    """Normalised output at the centre of rule (Ṡ1 term r, S1 term c), all joints."""
    return fz.normalised(INPUT_CENTRES[c] * SCALES[0], INPUT_CENTRES[r] * SCALES[1])


def test_table_reproduced_at_rule_centres(fuzzy):
    table = table_matrix()
    for r in range(5):
        for c in range(5):
            k = at_centre(fuzzy, r, c)
            # Overlapping Gaussians blur the singleton values, but each rule centre stays
            # well within half a term spacing (0.125) of its Table I consequent ...
            assert np.all(np.abs(k - table[r, c]) < 0.1), (r, c, k, table[r, c])
            # ... so the nearest output term is the table's, on every joint.
            nearest = [OUTPUT_TERMS[i] for i in np.argmin(np.abs(k[:, None] - OUTPUT_CENTRES), axis=1)]
            assert nearest == [TABLE_I[r][c]] * 3


def test_blank_cell_is_vl_by_point_symmetry(fuzzy):
    assert TABLE_I[4][4] == "VL" == TABLE_I[0][0]
    # Equal up to the far tail of the two asymmetric Z-row rules (see the symmetry test).
    np.testing.assert_allclose(at_centre(fuzzy, 4, 4), at_centre(fuzzy, 0, 0), atol=1e-6)


def test_output_bounded_by_range_for_any_input(fuzzy):
    rng = np.random.default_rng(0)
    for scale in (1e-4, 1.0, 1e3, 1e12):
        for _ in range(300):
            s1, ds1 = rng.normal(size=3) * scale * SCALES[0], rng.normal(size=3) * scale * SCALES[1]
            k = fuzzy(s1, ds1)
            assert np.all(k >= fuzzy.k_min) and np.all(k <= fuzzy.k_max)
    # Corners of the universe: the extremes saturate, they do not overflow, even at the
    # narrowest Gaussians allowed.
    narrow = FuzzyGain(*SCALES, k_min=1.0, k_max=2.0, sigma=0.1)
    for s in (-1e300, 1e300):
        for sign in (1, -1):
            assert np.all(np.isfinite(fuzzy(np.full(3, s), np.full(3, sign * s))))
            assert np.all(np.isfinite(narrow(np.full(3, s), np.full(3, sign * s))))


def test_closed_form_equals_explicit_25_rule_average(fuzzy):
    rng = np.random.default_rng(1)
    for _ in range(500):
        s1, ds1 = rng.normal(size=3) * SCALES[0] * 1.5, rng.normal(size=3) * SCALES[1] * 1.5
        w = fuzzy.rule_weights(s1, ds1)
        np.testing.assert_allclose(w.sum(axis=(1, 2)), 1.0, rtol=1e-12)
        explicit = (w * fuzzy.table).sum(axis=(1, 2))
        np.testing.assert_allclose(fuzzy.normalised(s1, ds1), explicit, rtol=0, atol=1e-12)


def test_point_symmetry_of_the_table_carries_to_the_surface(fuzzy):
    # Table I is point-symmetric, T[r, c] = T[4-r, 4-c], except (Z, SN) = S vs (Z, SP) = VS.
    table = table_matrix()
    asym = [(r, c) for r in range(5) for c in range(5) if table[r, c] != table[4 - r, 4 - c]]
    assert asym == [(2, 1), (2, 3)]
    # Gaussians are symmetric, so K(s, d) - K(-s, -d) = Σ w_rc·(T_rc - T_4-r,4-c)
    # = 0.25·(w(Z,SN) - w(Z,SP)) exactly: zero wherever those two rules do not fire.
    rng = np.random.default_rng(2)
    for _ in range(500):
        s1, ds1 = rng.uniform(-1.2, 1.2, 3) * SCALES[0], rng.uniform(-1.2, 1.2, 3) * SCALES[1]
        w = fuzzy.rule_weights(s1, ds1)
        diff = fuzzy.normalised(s1, ds1) - fuzzy.normalised(-s1, -ds1)
        np.testing.assert_allclose(diff, 0.25 * (w[:, 2, 1] - w[:, 2, 3]), atol=1e-12)
    far = fuzzy.normalised(SCALES[0], SCALES[1]) - fuzzy.normalised(-SCALES[0], -SCALES[1])
    assert np.all(np.abs(far) < 1e-6)


def test_gain_rises_with_error_and_is_lowest_at_zero(fuzzy):
    k0 = fuzzy.normalised(np.zeros(3), np.zeros(3))
    kbig = fuzzy.normalised(-SCALES[0], -SCALES[1])
    assert np.all(k0 < 0.1) and np.all(kbig > 0.9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(k_min=5.0, k_max=5.0), "k_max must exceed k_min"),
    (dict(k_min=-1.0, k_max=5.0), "k_min"),
    (dict(k_min=1.0, k_max=float("nan")), "k_max"),
    (dict(k_min=1.0, k_max=5.0, sigma=0.0), "sigma"),
    (dict(k_min=1.0, k_max=5.0, sigma=0.09), "sigma"),
])
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FuzzyGain(*SCALES, **kwargs)
    with pytest.raises(ValueError, match="s1_scale"):
        FuzzyGain([0.1, 0.0, 0.1], SCALES[1], 1.0, 2.0)
