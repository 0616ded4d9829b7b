"""Closed loop: results, the paper's Table II conclusion and robustness over a grid."""
import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.model import EFFORT_MAX, PlantParams, PSMPlant
from fgds_fmu.scenario import PAPER_TABLE2, Scenario, table2
from fgds_fmu.sim import read_csv, simulate
from fgds_fmu.trajectory import SinusoidTrajectory


@pytest.fixture(scope="module")
def table():
    return table2()


def test_table2_fgds_is_at_least_3x_better_than_ctm_on_every_axis(table):
    for axis in "xyz":
        assert table["ctm"][axis] >= 3.0 * table["fgds"][axis], axis
    assert table["paper"] == PAPER_TABLE2


def test_table2_efforts_within_limits_and_k1_within_theorem1(table):
    for name in ("ctm", "fgds"):
        assert np.all(np.array(table["peak_effort"][name]) < EFFORT_MAX)
    from fgds_fmu.control import FGDSParams

    p = FGDSParams()
    assert np.all(np.array(table["fgds_k1_range"]["min"]) >= np.array(p.k1_min))
    assert np.all(np.array(table["fgds_k1_range"]["max"]) <= np.array(p.k1_max))
    assert table["fgds_theorem1_min_margin"] > 0


GRID = [(m, f, d) for m in (0.7, 1.0, 1.3) for f in (0.5, 1.0, 2.0) for d in (0.0, 1.0)]


@pytest.mark.parametrize("mass, friction, disturbance", GRID)
def test_fgds_bounded_and_better_than_ctm_over_the_uncertainty_grid(mass, friction, disturbance):
    plant = PlantParams(mass_scale=mass, friction_scale=friction, disturbance_amplitude=disturbance)
    sc = Scenario(duration=5.0, plant=plant)
    fg, ct = sc.run("fgds"), sc.run("ctm")
    err = np.abs(fg.joint("q") - fg.joint("q_ref")).max(axis=0)
    assert np.all(err < [0.01, 0.01, 0.015]), err  # bounded: a few mrad / mm (worst seen 5.8 mrad, 9.2 mm)
    assert np.all(fg.peak_effort() < EFFORT_MAX)
    assert np.all(fg.rms_tip_error() < ct.rms_tip_error()), (fg.rms_tip_error(), ct.rms_tip_error())


def test_result_fields_units_and_csv_round_trip(tmp_path):
    r = simulate(make_controller("fgds"), PSMPlant(), SinusoidTrajectory(), 0.2)
    assert len(r.data) == 200 and r.data["time"][-1] == pytest.approx(0.199)
    assert r.units["q[3]"] == "m" and r.units["tau[1]"] == "N.m" and r.units["K1[2]"] == "1/s"
    path = tmp_path / "run.csv"
    r.write_csv(path)
    back = read_csv(path)
    assert back.data.dtype.names == r.data.dtype.names and back.units == r.units
    for name in r.data.dtype.names:
        np.testing.assert_array_equal(back.data[name], r.data[name])


def test_default_integration_is_converged():
    """The plant's default RK4 sub-steps (2 per 1 ms) against 16: the same run to 1e-10."""
    coarse = Scenario(duration=3.0).run("fgds")
    fine = Scenario(duration=3.0, plant=PlantParams(substeps=16)).run("fgds")
    assert coarse.meta["plant"].substeps == 2
    np.testing.assert_allclose(coarse.joint("q"), fine.joint("q"), rtol=0, atol=1e-10)


def test_the_loop_is_deterministic_and_starts_on_the_reference():
    a = simulate(make_controller("fgds"), PSMPlant(), SinusoidTrajectory(), 0.5)
    b = simulate(make_controller("fgds"), PSMPlant(), SinusoidTrajectory(), 0.5)
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_allclose(a.joint("q")[0], a.joint("q_ref")[0])


def test_simulate_refuses_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        simulate(make_controller("ctm"), PSMPlant(), SinusoidTrajectory(), 0.0)
    with pytest.raises(ValueError, match="shorter than one period"):
        simulate(make_controller("ctm"), PSMPlant(), SinusoidTrajectory(), 1e-4)
