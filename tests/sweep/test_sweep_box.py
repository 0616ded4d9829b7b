"""The uncertainty box: spec and TOML parsing, validation errors, the default box's limits."""
import itertools

import pytest

from fgds_fmu.model import PlantParams
from fgds_fmu.sweep.box import (BASE_TRAJECTORY, DEFAULT_BOX, FACTORS, OFFSET_TO_SI, load_box, make_box,
                                parse_box, sampled_trajectory)
from fgds_fmu.sweep.sampling import draw


def test_spec_gives_ranges_fixed_values_and_nominal_for_the_rest():
    box = parse_box(" mass_scale = 0.7:1.3 , disturbance_amplitude=0.5")
    assert box.bounds("mass_scale") == (0.7, 1.3)
    assert box.bounds("disturbance_amplitude") == (0.5, 0.5)
    assert box.bounds("friction_scale") == (1.0, 1.0)
    assert box.bounds("initial_offset") == (0.0, 0.0)
    assert box.varying() == ("mass_scale",)


def test_spec_round_trips_and_the_digest_names_the_distribution():
    assert parse_box(DEFAULT_BOX.spec()) == DEFAULT_BOX
    a = parse_box("mass_scale=0.7:1.3")
    assert parse_box("friction_scale=1,mass_scale=0.7:1.3").digest() == a.digest()  # nominal = unnamed
    assert parse_box("mass_scale=0.7:1.31").digest() != a.digest()
    assert len(a.digest()) == 16


@pytest.mark.parametrize("spec, message", [
    ("", "empty box spec"),
    ("mass_scale", "expected NAME=MIN:MAX"),
    ("=1", "expected NAME=MIN:MAX"),
    ("mass_kg=1:2", "unknown uncertainty factor 'mass_kg'"),
    ("mass_scale=1.3:0.7", "min 1.3 > max 0.7"),
    ("mass_scale=nan:1", "must be finite"),
    ("friction_scale=1:inf", "must be finite"),
    ("mass_scale=abc", "'abc' is not a number"),
    ("mass_scale=1,mass_scale=2", "given twice"),
    ("mass_scale=0:1", "outside its physical range"),
    ("friction_scale=-1:1", "outside its physical range"),
    ("trajectory_frequency_scale=0.8:1.5", "dVRK limit"),
    ("trajectory_amplitude_scale=2,initial_offset=-1:0", "initial_offset -1"),
])
def test_bad_specs_raise_one_clear_value_error(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_box(spec)


def test_toml_file_is_the_same_box_as_the_spec(tmp_path):
    path = tmp_path / "box.toml"
    path.write_text("mass_scale = [0.7, 1.3]\nfriction_scale = [0.5, 2]\ndisturbance_amplitude = 0.5\n")
    assert load_box(path) == parse_box("mass_scale=0.7:1.3,friction_scale=0.5:2,disturbance_amplitude=0.5")


@pytest.mark.parametrize("text, message", [
    ("mass_scale = [0.7, 1.3", "not valid TOML"),
    ("", "no factors"),
    ("mass_scale = 'heavy'", "expected a number or \\[min, max\\]"),
    ("mass_scale = [0.7, 1.0, 1.3]", "expected a number or \\[min, max\\]"),
    ("mass_scale = true", "expected a number or \\[min, max\\]"),
    ("[mass_scale]\nmin = 0.7", "expected a number or \\[min, max\\]"),
    ("mass = [0.7, 1.3]", "unknown uncertainty factor 'mass'"),
    ("mass_scale = [1.3, 0.7]", "min 1.3 > max 0.7"),
])
def test_bad_toml_files_raise_with_the_file_name(tmp_path, text, message):
    path = tmp_path / "box.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as exc:
        load_box(path)
    assert str(path) in str(exc.value)


def test_factor_table_matches_the_plant_parameters():
    plant_fields = PlantParams.__dataclass_fields__
    for f in FACTORS:
        if f.name in plant_fields:
            assert plant_fields[f.name].default == f.nominal, f.name
        assert f.lo <= f.nominal <= f.hi, f.name
    make_box({f.name: (f.lo, f.hi) for f in FACTORS if not f.name.startswith(("trajectory", "initial"))})


def test_every_default_box_sample_is_a_valid_run_set_up():
    # Corners of the trajectory and offset factors, then many random samples.
    for a, f, o in itertools.product(*(DEFAULT_BOX.bounds(n) for n in (
            "trajectory_amplitude_scale", "trajectory_frequency_scale", "initial_offset"))):
        BASE_TRAJECTORY.limits.check_position(sampled_trajectory(a, f).sample(0.0)[0] + o * OFFSET_TO_SI)
    for i in range(500):
        s = draw(DEFAULT_BOX, 0, i)
        traj = sampled_trajectory(s["trajectory_amplitude_scale"], s["trajectory_frequency_scale"])
        traj.limits.check_position(traj.sample(0.0)[0] + s["initial_offset"] * OFFSET_TO_SI)
        PlantParams(**{k: s[k] for k in PlantParams.__dataclass_fields__ if k in s})


def test_default_box_is_the_documented_one():
    expected = {"mass_scale": (0.7, 1.3), "friction_scale": (0.5, 2.0), "cable_friction_scale": (0.5, 2.0),
                "disturbance_amplitude": (0.0, 1.0), "disturbance_frequency_scale": (0.5, 2.0),
                "initial_offset": (0.0, 5.0), "trajectory_amplitude_scale": (0.6, 1.0),
                "trajectory_frequency_scale": (0.8, 1.2)}
    assert {n: (lo, hi) for n, lo, hi in DEFAULT_BOX.ranges} == expected
