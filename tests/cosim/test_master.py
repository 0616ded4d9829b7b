"""Our fixed-step master: the FMU closed loop reproduces the pure-Python loop, the SSPs
describe the same system, and set-up mistakes get clear errors."""
import subprocess
import sys

import numpy as np
import pytest

from fgds_fmu.cosim import CoSimError, CoSimulation
from fgds_fmu.cosim.closed_loop import FMU_DIR, as_sim_result, psm_system, simulate_fmu
from fgds_fmu.model.kinematics import TOOL_OFFSET_DEFAULT
from fgds_fmu.cosim.release import SYSTEMS, build_ssp
from fgds_fmu.scenario import Scenario


@pytest.fixture(scope="module")
def runs():
    """FGDS and CTM on the default scenario, through the FMUs and in Python."""
    return {law: (simulate_fmu(law, duration=10.0), Scenario().run(law)) for law in ("fgds", "ctm")}


@pytest.mark.parametrize("law", ["fgds", "ctm"])
def test_fmu_closed_loop_reproduces_the_python_loop(runs, law):
    fmu, py = runs[law]
    assert set(fmu.data.dtype.names) <= set(py.data.dtype.names)
    assert ("zeta" in fmu.data.dtype.names) == (law == "fgds")  # the Theorem 1 margin, from K1 and K2
    for name in fmu.data.dtype.names:
        np.testing.assert_allclose(fmu.data[name], py.data[name], rtol=0, atol=1e-6, err_msg=name)


def test_table2_conclusion_holds_through_the_fmus(runs):
    fg, ct = runs["fgds"][0].rms_tip_error(), runs["ctm"][0].rms_tip_error()
    assert np.all(ct >= 3 * fg), (ct, fg)


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_committed_ssp_is_what_the_fmus_build(name, tmp_path, assert_same_archive):
    assert_same_archive(build_ssp(tmp_path / name, SYSTEMS[name], FMU_DIR), FMU_DIR / name, f"fmus/{name}")


def test_ssp_runs_the_same_system_as_the_wired_master():
    ssp = CoSimulation.from_ssp(FMU_DIR / "PSM_FGDS.ssp")
    assert not ssp.unconnected_inputs()
    a = ssp.run(stop_time=1.0, step=1e-3)
    b = simulate_fmu("fgds", duration=1.0)
    np.testing.assert_array_equal(a.data["plant.q[3]"], b.data["q[3]"])
    np.testing.assert_array_equal(a.data["controller.tau[1]"], b.data["tau[1]"])
    assert a.meta["order"] == ["controller", "plant", "trajectory"]


def test_algebraic_loop_between_feedthrough_components_is_refused():
    sim = CoSimulation()
    sim.add_fmu("a", FMU_DIR / "CTMController.fmu")
    sim.add_fmu("b", FMU_DIR / "CTMController.fmu")
    sim.connect("a.tau[1]", "b.q[1]")
    sim.connect("b.tau[1]", "a.q[1]")
    with pytest.raises(CoSimError, match="algebraic loop"):
        sim.step_order()


@pytest.mark.parametrize("action, match", [
    (lambda s: s.connect("plant.q[1]", "controller.nope"), "has no variable 'nope'"),
    (lambda s: s.connect("nobody.q[1]", "controller.q[1]"), "no component 'nobody'"),
    (lambda s: s.connect("controller.q[1]", "plant.tau[1]"), "is a input, expected output"),
    (lambda s: s.connect("plant.q[1]", "controller.q[1]"), "connected twice"),
    (lambda s: s.record("plant.tau[1]"), "expected output"),
    (lambda s: s.add_fmu("plant", FMU_DIR / "PSMPlant.fmu"), "added twice"),
    (lambda s: s.add_fmu("x", FMU_DIR / "missing.fmu"), "no FMU at"),
    (lambda s: s.add_fmu("y", FMU_DIR / "PSMPlant.fmu", {"q[1]": 1.0}), "not a parameter or input"),
])
def test_set_up_mistakes_get_clear_errors(action, match):
    sim = psm_system(FMU_DIR / "CTMController.fmu")
    with pytest.raises(CoSimError, match=match):
        action(sim)


@pytest.mark.parametrize("controller", ["FGDSController.fmu", "FGDSControllerNative.fmu"])
def test_an_fmu_error_stops_the_run_with_its_message(controller):
    sim = psm_system(FMU_DIR / controller, controller_params={"tau2": 0.8})  # Theorem 1: tau2 < 0.8 s
    with pytest.raises(CoSimError, match="controller.*failed to initialise.*Theorem 1.*0.8 s"):
        sim.run(stop_time=0.1, step=1e-3)
    bad = psm_system(FMU_DIR / controller, plant_params={"mass_scale": -1.0})
    with pytest.raises(CoSimError, match="mass_scale"):
        bad.run(stop_time=0.1, step=1e-3)


@pytest.mark.parametrize("controller", ["FGDSController.fmu", "FGDSControllerNative.fmu"])
def test_a_master_step_of_two_periods_runs_and_still_tracks(controller):
    """The controller's sample clock (tests/fmu/test_sample_clock.py) under our master at
    h = 2 ms with the period at 1 ms: two samples per step on held inputs. The loop tracks
    as at 1 ms: RMS tip error within 5 % per axis (measured within 1 % over 2 s and 10 s)."""
    fine = simulate_fmu("fgds", duration=2.0).rms_tip_error()
    raw = psm_system(FMU_DIR / controller, controller_params={"period": 1e-3}).run(stop_time=2.0, step=2e-3)
    assert len(raw.data) == 1000 and np.all(np.isfinite(raw.data["controller.tau[3]"]))
    coarse = as_sim_result(raw, "fgds", TOOL_OFFSET_DEFAULT).rms_tip_error()
    np.testing.assert_allclose(coarse, fine, rtol=0.05)


def test_cli_cosim_writes_a_csv_like_fgds_simulate(tmp_path):
    out = tmp_path / "c.csv"
    p = subprocess.run([sys.executable, "-m", "fgds_fmu.cli", "cosim", "--ssp", str(FMU_DIR / "PSM_CTM.ssp"),
                        "--stop-time", "0.5", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "order controller -> plant -> trajectory" in p.stdout and "RMS tip error" in p.stdout
    assert out.read_text().startswith("time [s],q_ref[1] [rad]")
    bad = subprocess.run([sys.executable, "-m", "fgds_fmu.cli", "cosim", "--ssp", str(tmp_path / "none.ssp")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr and len(bad.stderr.splitlines()) == 1
