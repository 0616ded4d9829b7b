"""One run: the row it returns, that it is the closed loop it claims, and that it never raises."""
import math
import sys

import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.model import PlantParams, PSMPlant
from fgds_fmu.sim import simulate
from fgds_fmu.sweep import run as run_mod
from fgds_fmu.sweep.box import DEFAULT_BOX, PLANT_FACTORS, sampled_trajectory
from fgds_fmu.sweep.run import ROW_FIELDS, RunSpec, run_batch, run_one
from fgds_fmu.sweep.sampling import draw

DURATION = 0.3  # s: the plumbing, not the physics


def spec(controller="fgds", backend="python", index=1):
    return RunSpec(draw(DEFAULT_BOX, 0, index), controller, backend, 0, DEFAULT_BOX.digest(), DURATION, 1e-3)


def test_a_run_is_the_closed_loop_of_its_sample():
    s = spec()
    row = run_one(s)
    assert set(row) == set(ROW_FIELDS) and not row["failed"] and row["reason"] == ""
    smp = s.sample
    traj = sampled_trajectory(smp["trajectory_amplitude_scale"], smp["trajectory_frequency_scale"])
    q0 = traj.sample(0.0)[0] + smp["initial_offset"] * 1e-3
    ref = simulate(make_controller("fgds"), PSMPlant(PlantParams(**{k: smp[k] for k in PLANT_FACTORS})),
                   traj, DURATION, 1e-3, q0=q0)
    assert [row[f"rms_tip_{a}_m"] for a in "xyz"] == ref.rms_tip_error().tolist()
    assert [row["rms_q1_rad"], row["rms_q2_rad"], row["rms_q3_m"]] == ref.rms_joint_error().tolist()
    assert [row["peak_tau1_Nm"], row["peak_tau2_Nm"], row["peak_tau3_N"]] == ref.peak_effort().tolist()
    assert row["theorem1_margin_per_s"] == float(np.min(ref.data["zeta"])) > 0
    assert row["initial_offset"] == smp["initial_offset"] > 0  # the offset really is applied
    assert row["wall_s"] > 0


def test_controllers_without_theorem1_have_no_margin():
    row = run_one(spec("ctm"))
    assert not row["failed"] and math.isnan(row["theorem1_margin_per_s"])


def test_any_exception_becomes_a_failed_row(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("plant exploded\nat t = 0.1 s")

    monkeypatch.setattr(run_mod, "simulate", boom)
    rows = run_batch([spec(index=0), spec(index=1)])
    assert [r["sample"] for r in rows] == [0, 1]
    for row in rows:
        assert row["failed"] and row["reason"] == "RuntimeError: plant exploded at t = 0.1 s"  # one line
        assert math.isnan(row["rms_tip_x_m"]) and row["mass_scale"] == draw(DEFAULT_BOX, 0, row["sample"])["mass_scale"]


def test_unknown_backend_is_a_failed_row_not_an_exception():
    row = run_one(spec(backend="hil"))
    assert row["failed"] and "unknown backend 'hil'" in row["reason"]


def test_fmu_backend_without_the_cosim_loop_fails_with_the_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "fgds_fmu.cosim.closed_loop", None)  # import now raises
    row = run_one(spec(backend="fmu"))
    assert row["failed"] and "closed_loop" in row["reason"] and "Error" in row["reason"].split(":")[0]


def test_fmu_backend_gives_the_python_results():
    pytest.importorskip("fgds_fmu.cosim.closed_loop",
                        reason="fgds_fmu.cosim.closed_loop (simulate_fmu) is not written yet")
    for controller in ("fgds", "ctm"):
        py, fmu = run_one(spec(controller)), run_one(spec(controller, "fmu"))
        assert not fmu["failed"], fmu["reason"]
        for a in "xyz":
            # The same loop, timing and models through the FMUs: equal to float round-off.
            assert fmu[f"rms_tip_{a}_m"] == pytest.approx(py[f"rms_tip_{a}_m"], rel=1e-6), (controller, a)


@pytest.mark.parametrize("controller", ["fgds", "ctm"])
def test_native_backend_metrics_are_those_of_simulate_fmus_result(controller):
    """The native backend's row (sweep.native: the system reused, fewer outputs recorded,
    metrics from the C loop's table) is bit for bit the row of simulate_fmu's SimResult."""
    pytest.importorskip("fgds_fmu.cosim.closed_loop")
    for index in (0, 2):  # the second run of a law reuses the system with other values
        s = spec(controller, "native", index)
        expected = run_mod.result_metrics(run_mod._simulate(s))
        got = run_mod._metrics(s)
        assert got[:9] == expected[:9]
        assert got[9] == expected[9] if controller == "fgds" else math.isnan(got[9])
