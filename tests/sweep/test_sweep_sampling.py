"""Seeded samples: a pure function of (seed, index), inside the box, stable under extension."""
import pytest

from fgds_fmu.sweep.box import DEFAULT_BOX, FACTORS, parse_box
from fgds_fmu.sweep.sampling import check_seed, draw, draw_many


def test_same_seed_same_samples_and_a_different_seed_different_samples():
    assert draw_many(DEFAULT_BOX, 3, 8) == draw_many(DEFAULT_BOX, 3, 8)
    a, b = draw_many(DEFAULT_BOX, 3, 8), draw_many(DEFAULT_BOX, 4, 8)
    for sa, sb in zip(a, b):
        assert sa["sample"] == sb["sample"]
        assert all(sa[n] != sb[n] for n in DEFAULT_BOX.varying())


def test_sample_i_does_not_depend_on_how_many_are_drawn():
    assert draw_many(DEFAULT_BOX, 0, 16)[:5] == draw_many(DEFAULT_BOX, 0, 5)
    assert draw(DEFAULT_BOX, 0, 11) == draw_many(DEFAULT_BOX, 0, 12)[11]


def test_samples_stay_in_the_box_and_fixed_factors_are_nominal():
    box = parse_box("mass_scale=0.7:1.3,initial_offset=2")
    for s in draw_many(box, 1, 200):
        assert 0.7 <= s["mass_scale"] <= 1.3
        assert s["initial_offset"] == 2.0
        assert s["friction_scale"] == 1.0 and s["disturbance_amplitude"] == 0.0
        assert set(s) == {"sample"} | {f.name for f in FACTORS}


def test_changing_one_factor_range_leaves_the_others_values_unchanged():
    a = draw(parse_box("mass_scale=0.7:1.3,friction_scale=0.5:2"), 5, 3)
    b = draw(parse_box("mass_scale=0.9:1.1,friction_scale=0.5:2"), 5, 3)
    assert a["friction_scale"] == b["friction_scale"] and a["mass_scale"] != b["mass_scale"]


@pytest.mark.parametrize("seed", [-1, 1.5, True, "0"])
def test_bad_seeds_are_refused(seed):
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        check_seed(seed)


def test_bad_index_is_refused():
    with pytest.raises(ValueError, match="sample index"):
        draw(DEFAULT_BOX, 0, -1)
