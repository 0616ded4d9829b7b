"""Trajectory.fmu: the same references as fgds_fmu.trajectory, and its limit checks."""
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

from fgds_fmu.fmu.instance import close_slave, open_slave, set_start_values
from fgds_fmu.fmu.build import build_native_fmu
from fgds_fmu.trajectory import PointToPointTrajectory, SinusoidTrajectory

FMU = Path(__file__).resolve().parents[2] / "fmus" / "Trajectory.fmu"
OUTS = [f"{n}[{i}]" for n in ("q_ref", "qd_ref", "qdd_ref", "F_e") for i in (1, 2, 3)]


def run(params, t_end, h=1e-3):
    md = read_model_description(str(FMU))
    vars_ = {v.name: v for v in md.modelVariables}
    log = []
    slave = open_slave(md, extract(str(FMU), unzipdir=tempfile.mkdtemp()), "traj", log)
    slave.setupExperiment(startTime=0.0)
    try:  # a bad value is refused when set (NaN, outside min/max) or at initialization
        set_start_values(slave, vars_, params)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
    except Exception:
        close_slave(slave)
        return None, log
    vrs = [vars_[n].valueReference for n in OUTS]
    rows = [slave.getReal(vrs)]
    for k in range(int(round(t_end / h))):
        slave.doStep(k * h, h)
        rows.append(slave.getReal(vrs))
    close_slave(slave)
    return np.array(rows), log


def expected(traj, t_end, h=1e-3):
    return np.array([np.concatenate(traj.sample(k * h)) for k in range(int(round(t_end / h)) + 1)])


def test_validates_and_matches_its_sources(tmp_path, assert_same_archive):
    assert validate_fmu(str(FMU)) == []
    assert_same_archive(build_native_fmu("Trajectory", tmp_path), FMU, "fmus/Trajectory.fmu")


def test_default_sinusoid_equals_the_python_trajectory():
    out, _ = run({}, 10.0)
    np.testing.assert_allclose(out[:, :9], expected(SinusoidTrajectory(), 10.0), rtol=0, atol=1e-12)
    assert not out[:, 9:].any()


def test_point_to_point_equals_the_python_trajectory():
    wps = ((0.0, 0.0, 0.05), (0.6, -0.3, 0.2), (-0.5, 0.4, 0.1))
    params = {"kind": 2, "n_waypoints": 3, "dwell": 0.3, "F_e_const[3]": -1.5}
    params.update({f"waypoints[{k + 1},{i + 1}]": v for k, p in enumerate(wps) for i, v in enumerate(p)})
    traj = PointToPointTrajectory(waypoints=wps, dwell=0.3)
    out, _ = run(params, traj.duration + 0.5)
    np.testing.assert_allclose(out[:, :9], expected(traj, traj.duration + 0.5), rtol=0, atol=1e-12)
    assert np.all(out[:, 11] == -1.5)


@pytest.mark.parametrize("params, words", [
    ({"center[3]": 0.2}, "joint limits"),
    ({"amplitude[1]": 1.0, "frequency[1]": 1.0}, "dVRK limits"),
    ({"kind": 2, "waypoints[2,3]": 0.3}, "joint limits"),
    ({"kind": 3}, "kind"),
    ({"n_waypoints": 9}, "n_waypoints"),
    ({"amplitude[2]": float("nan")}, "amplitude[2]"),
])
def test_bad_parameters_are_refused_with_a_log_line(params, words):
    out, log = run(params, 0.01)
    assert out is None
    assert any(s == "Error" and words in m for s, _, m in log), log


def test_wrong_call_order_is_refused_with_a_log_line():
    md = read_model_description(str(FMU))
    log = []
    slave = open_slave(md, extract(str(FMU), unzipdir=tempfile.mkdtemp()), "early", log)
    slave.setupExperiment(startTime=0.0)
    with pytest.raises(Exception, match="error"):
        slave.doStep(0.0, 1e-3)
    assert any(s == "Error" and "fmi2DoStep" in m for s, _, m in log), log
    close_slave(slave)
