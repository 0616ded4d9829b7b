"""PSMPlant.fmu as a Model Exchange FMU: a tool's own solver (fmpy's CVODE here) integrates
the states q, q̇ with the end stops as state events, and ends where the co-simulation
plant does; misuse of the model-exchange calls gets an error status and a log line."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.validation import validate_fmu

Q = [f"q[{i}]" for i in (1, 2, 3)]
HOMING = {"q0[1]": 0.0, "q0[2]": 0.0, "q0[3]": 0.12}
FMI2_ERROR = 3


def test_the_model_description_is_valid(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


@pytest.mark.parametrize("effort", [(0.0, 0.0, 0.0), (0.4, -0.3, 3.0)])
def test_cvode_model_exchange_run_equals_the_co_simulation_plant(plant_fmu, effort):
    """2 s from the homing posture through the end stops, zero and constant effort: fmpy's
    CVODE (rtol 1e-10) on the Model Exchange interface ends within 1e-6 (rad, m) of the
    co-simulation plant at 1 ms steps and of the same plant at 20 ms steps."""
    start = HOMING | {f"tau[{i}]": e for i, e in enumerate(effort, 1)}
    me = simulate_fmu(str(plant_fmu), fmi_type="ModelExchange", stop_time=2.0, start_values=start,
                      relative_tolerance=1e-10, output=Q)
    ends = {"ME": np.array([me[-1][q] for q in Q])}
    for dt in (1e-3, 0.02):
        cs = simulate_fmu(str(plant_fmu), fmi_type="CoSimulation", stop_time=2.0, step_size=dt, start_values=start,
                          output=Q)
        ends[dt] = np.array([cs[-1][q] for q in Q])
    assert np.max(np.abs(ends["ME"] - ends[1e-3])) < 1e-6, ends
    assert np.max(np.abs(ends["ME"] - ends[0.02])) < 1e-6, ends
    assert abs(ends["ME"][0]) > 1.0  # the yaw fell far, into its stop


class Model:
    """One Model Exchange instance through fmpy's FMU2Model, log lines in ``self.log``."""

    def __init__(self, unzipdir, md):
        self.log: list[tuple[int, str]] = []
        self._cb = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.log.append((status, msg.decode())))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = self._cb
        callbacks.allocateMemory = defaultCallbacks.allocateMemory
        callbacks.freeMemory = defaultCallbacks.freeMemory
        self.callbacks = callbacks
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PSMPlant", instanceName="me")
        self.fmu.instantiate(callbacks=callbacks)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.vr = {v.name: v.valueReference for v in md.modelVariables}

    def errors(self) -> str:
        return "\n".join(m for s, m in self.log if s == FMI2_ERROR)


@pytest.fixture
def model(unzipdir, model_description):
    m = Model(unzipdir, model_description)
    yield m
    m.fmu.freeInstance()


def _array(values):
    return (ctypes.c_double * len(values))(*values)


def _indicators(fmu) -> np.ndarray:
    z = np.zeros(6)
    fmu.getEventIndicators(z.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 6)
    return z


def test_event_indicators_change_sign_at_the_end_stop_boundaries(model):
    """z = (q − stop_lo, stop_hi − q) per joint: positive inside the travel, negative in a stop."""
    from fgds_fmu.model import PSMPlant
    plant = PSMPlant()
    fmu = model.fmu
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    lo, hi = plant._stop_lo_l, plant._stop_hi_l
    inside = [0.5 * (lo[i] + hi[i]) for i in range(3)]
    fmu.setContinuousStates(_array(inside + [0.0] * 3), 6)
    z = _indicators(fmu)
    assert np.all(z > 0)
    assert np.allclose(z, [inside[i] - lo[i] for i in range(3)] + [hi[i] - inside[i] for i in range(3)], atol=1e-15)
    past = [lo[0] - 1e-3, inside[1], hi[2] + 1e-4]
    fmu.setContinuousStates(_array(past + [0.0] * 3), 6)
    z = _indicators(fmu)
    assert z[0] < 0 and z[5] < 0 and np.all(np.delete(z, [0, 5]) > 0)


def test_derivatives_are_the_velocity_and_the_python_acceleration(model):
    from fgds_fmu.model import PSMPlant
    plant = PSMPlant()
    fmu = model.fmu
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    q, qd, tau = [0.2, -0.3, 0.1], [0.4, 0.2, -0.05], [0.3, -0.2, 1.5]
    fmu.setReal([model.vr[f"tau[{i}]"] for i in (1, 2, 3)], tau)
    fmu.setTime(0.25)
    fmu.setContinuousStates(_array(q + qd), 6)
    dx = np.zeros(6)
    fmu.getDerivatives(dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 6)
    assert np.array_equal(dx[:3], qd)
    expected = plant.acceleration(np.array(q), np.array(qd), plant.saturate(tau), 0.25)
    assert np.allclose(dx[3:], expected, rtol=1e-12, atol=1e-12)
    # the der(...) variables read the same values
    got = fmu.getReal([model.vr[f"der(qd[{i}])"] for i in (1, 2, 3)])
    assert np.array_equal(got, dx[3:])


def test_non_finite_or_wrongly_sized_states_are_refused_and_logged(model):
    fmu = model.fmu
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    with pytest.raises(FMICallException):
        fmu.setContinuousStates(_array([0.0, math.nan, 0.1, 0.0, 0.0, 0.0]), 6)
    assert "fmi2SetContinuousStates: x[1] = nan is not finite" in model.errors()


def test_a_wrong_array_length_is_refused_and_logged(model):
    fmu = model.fmu
    dll = fmu.dll
    dll.fmi2GetDerivatives.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_size_t]
    dll.fmi2GetDerivatives.restype = ctypes.c_int
    assert dll.fmi2GetDerivatives(fmu.component, _array([0.0] * 4), 4) == FMI2_ERROR
    assert "fmi2GetDerivatives: derivatives has 4 elements, this FMU has 6" in model.errors()


def test_a_model_exchange_instance_cannot_do_step(unzipdir, model_description):
    m = Model(unzipdir, model_description)
    try:
        dll = m.fmu.dll
        dll.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        dll.fmi2DoStep.restype = ctypes.c_int
        assert dll.fmi2DoStep(m.fmu.component, 0.0, 1e-3, 1) == FMI2_ERROR
        assert "fmi2DoStep: not allowed in state eventMode" in m.errors()
    finally:
        m.fmu.freeInstance()
