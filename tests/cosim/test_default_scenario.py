"""The FMUs' start values are the default scenario (fgds_fmu/scenario.py), so a tool that
ignores the SSPs' parameter bindings still runs it: PSMPlant starts on the trajectory's
start, at rest; the trajectory and controller defaults are the scenario's; what the SSDs
bind equals the FMUs' starts."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from fgds_fmu.cosim.closed_loop import as_sim_result, psm_system
from fgds_fmu.cosim.release import SYSTEMS
from fgds_fmu.cosim.ssp import read_ssp
from fgds_fmu.model.kinematics import TOOL_OFFSET_DEFAULT
from fgds_fmu.scenario import Scenario

FMUS = Path(__file__).resolve().parents[2] / "fmus"
JOINTS = (1, 2, 3)


def _starts(fmu: Path) -> dict[str, float]:
    md = read_model_description(str(fmu))
    return {v.name: float(v.start) if v.type == "Real" else v.start for v in md.modelVariables
            if v.causality == "parameter"}


def test_the_plant_starts_where_the_scenario_starts():
    starts = _starts(FMUS / "PSMPlant.fmu")
    q0 = Scenario().trajectory.sample(0.0)[0]
    assert [starts[f"q0[{i}]"] for i in JOINTS] == q0.tolist()
    assert [starts[f"qd0[{i}]"] for i in JOINTS] == [0.0, 0.0, 0.0]  # sim.simulate starts at rest
    assert q0.tolist() != [0.0, 0.0, 0.12]  # the former default, the dVRK homing posture


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_every_parameter_the_ssd_binds_is_already_the_fmus_start(name):
    system = read_ssp(FMUS / name)
    try:
        for comp in system.components:
            starts = _starts(comp.fmu)
            for pname, value in comp.parameters.items():
                start = starts[pname]
                assert (float(start) if not isinstance(value, (bool, int)) else int(start)) == value, \
                    (comp.name, pname)
    finally:
        system.close()


@pytest.mark.parametrize("controller, law", [("FGDSController.fmu", "fgds"), ("CTMControllerNative.fmu", "ctm")])
def test_the_fmus_with_no_parameter_set_run_the_default_scenario(controller, law):
    """Our master with nothing set (every FMU at its start values) against
    Scenario().run(law): the pure-Python default scenario, 10 s at 1 kHz."""
    raw = psm_system(FMUS / controller).run(stop_time=10.0, step=Scenario().period)
    fmu, python = as_sim_result(raw, law, TOOL_OFFSET_DEFAULT), Scenario().run(law)
    for name in ("q", "tau"):
        for i in JOINTS:
            column = f"{name}[{i}]"
            np.testing.assert_allclose(fmu.data[column], python.data[column], rtol=1e-9, atol=1e-10, err_msg=column)


def test_fmpy_simulate_ssp_without_the_bindings_starts_the_plant_on_the_reference():
    """fmpy's simulate_ssp applies no ParameterBindings of its own (engines.py passes them
    as a parameter set; here none): the plant still starts at q_ref(0)."""
    from fmpy.ssp.simulation import simulate_ssp

    raw = simulate_ssp(str(FMUS / "PSM_FGDS_native.ssp"), stop_time=0.0095, step_size=1e-3)
    q_ref0 = Scenario().trajectory.sample(0.0)[0]
    first = np.array([raw[f"plant.q[{i}]"][0] for i in JOINTS])
    np.testing.assert_allclose(first, q_ref0, atol=1e-5)  # one 1 ms step from it
