"""Bad calls and bad values: each gets an error status and a log line that says why, never a
crash. Plus memory over instantiate/free cycles, the FMU state round trip and resource
URIs (FMI 2.0.4 §2.1.5, fmi2Instantiate)."""
from __future__ import annotations

import ctypes
import math
import os

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

FMI2_ERROR = 3
FMI2_LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind
H = 1e-3


def assert_error(plant, call, *args, says: str) -> None:
    with pytest.raises(FMICallException) as err:
        call(*args)
    assert err.value.status == FMI2_ERROR
    assert says in plant.messages(FMI2_ERROR), plant.log


def test_do_step_before_initialization(make_plant):
    plant = make_plant(initialize=False)
    assert_error(plant, plant.slave.doStep, 0.0, H, says="fmi2DoStep: not allowed in state instantiated")


def test_fixed_parameter_after_initialization(make_plant):
    plant = make_plant()
    assert_error(plant, plant.set, {"mass_scale": 1.5},
                 says="fixed parameter mass_scale can only be set before fmi2ExitInitializationMode")
    # The instance is now in the error state: stepping is refused, and says so.
    assert_error(plant, plant.slave.doStep, 0.0, H, says="fmi2DoStep: not allowed in state error")


def test_outputs_cannot_be_set(make_plant):
    plant = make_plant()
    assert_error(plant, plant.set, {"q[1]": 0.3}, says="q[1] is an output and cannot be set")


def test_unknown_value_reference_and_wrong_type(make_plant):
    plant = make_plant()
    assert_error(plant, plant.slave.getReal, [100_000], says="unknown value reference 100000")
    plant = make_plant()
    assert_error(plant, plant.slave.getReal, plant.vr(["substeps"]), says="(substeps) is a Integer, not a Real")


@pytest.mark.parametrize("name, value", [("tau[2]", math.nan), ("F_e[3]", math.inf), ("tau[1]", -math.inf)])
def test_non_finite_input(make_plant, name, value):
    plant = make_plant()
    assert_error(plant, plant.set, {name: value}, says=f"{name} = {value:g} is not finite")


def test_non_finite_parameter(make_plant):
    plant = make_plant(initialize=False)
    plant.slave.enterInitializationMode()
    assert_error(plant, plant.set, {"gravity": math.nan}, says="gravity = nan is not finite")


@pytest.mark.parametrize("name, value, says", [
    ("mass_scale", 0.0, "mass_scale = 0 must be > 0"),
    ("mass_scale", -1.0, "mass_scale = -1 is below its minimum 0"),
    ("friction_scale", -0.5, "friction_scale = -0.5 is below its minimum 0"),
    ("disturbance_amplitude", -1.0, "disturbance_amplitude = -1 is below its minimum 0"),
    ("substeps", 0, "substeps = 0 is below its minimum 1"),
    ("substeps", 1001, "substeps = 1001 is above its maximum 1000"),
    ("tolerance", -1e-8, "tolerance = -1e-08 is below its minimum 0"),
    ("tolerance", 1.0, "tolerance = 1 must be in [0, 1)"),
    ("effort_max[2]", 0.0, "effort_max[2] = 0 must be > 0"),
    ("friction.v_smooth[3]", 0.0, "friction.v_smooth[3] = 0 must be > 0"),
    ("friction.stribeck_velocity", 0.0, "friction.stribeck_velocity = 0 must be > 0"),
    ("inertia.pitch.mass", -3.78, "inertia.pitch.mass = -3.78 is below its minimum 0"),
])
def test_parameter_out_of_range(make_plant, name, value, says):
    plant = make_plant(initialize=False)
    plant.slave.setupExperiment(startTime=0.0)
    plant.slave.enterInitializationMode()
    plant.set({name: value})
    assert_error(plant, plant.slave.exitInitializationMode, says=says)


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_non_positive_step(make_plant, h):
    plant = make_plant()
    assert_error(plant, plant.slave.doStep, 0.0, h, says="communicationStepSize")


def test_communication_point_must_match_the_fmu_time(make_plant):
    plant = make_plant()
    plant.slave.doStep(0.0, H)
    plant.slave.doStep(H * (1 + 1e-12), H)  # rounding in the master's time is fine
    assert_error(plant, plant.slave.doStep, 0.5, H, says="currentCommunicationPoint = 0.5 s does not match")


def test_mismatched_guid_is_refused(make_plant):
    plant = make_plant(instantiate=False, guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        plant.slave.instantiate(callbacks=plant.callbacks)
    assert "GUID {00000000-0000-0000-0000-000000000000} does not match this FMU" in plant.messages(FMI2_ERROR)


def test_non_finite_state_keeps_the_last_good_one(make_plant):
    plant = make_plant({"effort_limits": False})
    plant.slave.doStep(0.0, H)
    good = plant.get(["q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]"])
    saved = plant.slave.getFMUstate()
    plant.set({"tau[1]": 1e308, "tau[3]": -1e308})
    assert_error(plant, plant.slave.doStep, H, H, says="the state became non-finite")
    assert plant.get(["q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]"]).tolist() == good.tolist()
    t = ctypes.c_double()
    plant.slave.fmi2GetRealStatus(plant.slave.component, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(t))
    assert t.value == H
    plant.slave.setFMUstate(saved)  # restoring a saved state leaves the error state (FMI 2.0.4 §2.1.3)
    plant.set({"tau[1]": 0.0, "tau[3]": 0.0})
    plant.slave.doStep(H, H)
    plant.slave.freeFMUstate(saved)


def test_terminate_then_step_is_refused(make_plant):
    plant = make_plant()
    plant.slave.doStep(0.0, H)
    plant.slave.terminate()
    assert plant.get(["q[3]"])[0] > 0  # outputs stay readable
    assert_error(plant, plant.slave.doStep, H, H, says="fmi2DoStep: not allowed in state terminated")


def test_reset_restores_the_start_values(make_plant):
    plant = make_plant({"q0[3]": 0.2})
    plant.slave.doStep(0.0, H)
    plant.slave.reset()
    plant.slave.setupExperiment(startTime=0.0)
    plant.slave.enterInitializationMode()
    plant.slave.exitInitializationMode()
    assert plant.get(["q[3]"])[0] == float(plant.variables["q0[3]"].start) != 0.2


def _resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_instantiate_free_cycles_do_not_leak(make_plant, unzipdir):
    """1000 full life cycles (with an FMU state) on one loaded library: RSS grows < 1 MB."""
    plant = make_plant(instantiate=False)
    s = plant.slave
    uri = f"file://{unzipdir}/resources".encode()
    guid = plant.md.guid.encode()

    def cycles(n):
        for _ in range(n):
            c = s.fmi2Instantiate(b"cycle", 1, guid, uri, ctypes.byref(plant.callbacks), 0, 0)
            assert c
            s.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
            s.fmi2EnterInitializationMode(c)
            s.fmi2ExitInitializationMode(c)
            s.fmi2DoStep(c, 0.0, H, 1)
            state = ctypes.c_void_p()
            s.fmi2GetFMUstate(c, ctypes.byref(state))
            s.fmi2FreeFMUstate(c, ctypes.byref(state))
            s.fmi2FreeInstance(c)

    cycles(100)  # warm up the allocator
    before = _resident_bytes()
    cycles(1000)
    assert _resident_bytes() - before < 1 << 20


def _run(plant, k0: int, k1: int) -> np.ndarray:
    names = [f"q[{i}]" for i in (1, 2, 3)] + [f"qd[{i}]" for i in (1, 2, 3)] + ["E_mech", "tau_applied[3]"]
    rows = []
    for k in range(k0, k1):
        t = k * H
        plant.set({"tau[1]": 0.5 * math.sin(3 * t), "tau[3]": 15.0 * math.cos(2 * t), "F_e[2]": math.sin(t)})
        plant.slave.doStep(t, H)
        rows.append(plant.get(names))
    return np.array(rows)


def test_fmu_state_round_trip_restores_the_trajectory_exactly(make_plant):
    params = {"disturbance_amplitude": 1.0, "qd0[2]": 0.4}
    plant = make_plant(params)
    _run(plant, 0, 100)
    state = plant.slave.getFMUstate()
    blob = plant.slave.serializeFMUstate(state)
    first = _run(plant, 100, 400)
    plant.slave.setFMUstate(state)
    again = _run(plant, 100, 400)
    other = make_plant()  # another instance, other parameters: the state carries everything
    restored = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(restored)
    third = _run(other, 100, 400)
    assert np.array_equal(first, again) and np.array_equal(first, third)
    plant.slave.freeFMUstate(state)
    other.slave.freeFMUstate(restored)


def test_corrupt_serialized_state_is_refused(make_plant):
    plant = make_plant()
    state = plant.slave.getFMUstate()
    blob = plant.slave.serializeFMUstate(state)
    plant.slave.freeFMUstate(state)
    assert_error(plant, plant.slave.deSerializeFMUstate, blob[:-1], says="fmi2DeSerializeFMUstate:")
    plant = make_plant()
    assert_error(plant, plant.slave.deSerializeFMUstate, b"x" + blob[1:],
                 says="the state was serialized by another FMU or build")


@pytest.mark.parametrize("uri, path", [
    ("file:///tmp/a%20b/resources", "/tmp/a b/resources"),
    ("file:/tmp/a%20b/resources", "/tmp/a b/resources"),
    ("file://localhost/tmp/r", "/tmp/r"),
    ("file:///tmp/%E2%82%AC", "/tmp/\u20ac"),
])
def test_resource_uri_forms_are_decoded(make_plant, uri, path):
    plant = make_plant(instantiate=False)
    s = plant.slave
    c = s.fmi2Instantiate(b"uri", 1, plant.md.guid.encode(), uri.encode(), ctypes.byref(plant.callbacks), 0, 1)
    s.fmi2FreeInstance(c)
    assert f'resources at "{path}"' in plant.messages(0)


@pytest.mark.parametrize("uri, why", [
    ("http://example.org/resources", "not a file: URI"),
    ("file://server/share/resources", "remote hosts are not supported"),
    ("file:///tmp/bad%2", "invalid percent-encoding"),
    ("file:relative/resources", "the path is not absolute"),
])
def test_unusable_resource_uri_is_a_warning(make_plant, uri, why):
    plant = make_plant(instantiate=False)
    s = plant.slave
    c = s.fmi2Instantiate(b"uri", 1, plant.md.guid.encode(), uri.encode(), ctypes.byref(plant.callbacks), 0, 0)
    assert c  # the plant reads no resources: it still instantiates
    s.fmi2FreeInstance(c)
    assert f'resource location "{uri}" ignored: {why}' in plant.messages(1)


def test_a_step_the_tolerance_cannot_meet_is_refused_and_the_state_kept(make_plant):
    """A tolerance no piece can meet: the step stops after its evaluation budget with
    fmi2Error and a log line, and the state at t is kept (the PSMPlant.step twin raises
    integrator.StepFailed)."""
    plant = make_plant({"tolerance": 1e-300})
    before = plant.get(["q[1]", "q[2]", "q[3]"])
    assert_error(plant, plant.slave.doStep, 0.0, 0.5, says="needed more than 100000 evaluations")
    assert np.array_equal(plant.get(["q[1]", "q[2]", "q[3]"]), before)
