"""The pythonfmu controller FMUs: contract, equivalence with the Python controllers,
state save/restore, error behaviour, several FMUs in one process."""
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

from fgds_fmu.control import make_controller
from fgds_fmu.fmu.instance import close_slave, open_slave
from fgds_fmu.fmu.controller_build import MODEL_NAMES, build_controller_fmu
from fgds_fmu.model import PSMPlant
from fgds_fmu.trajectory import SinusoidTrajectory

FMUS = Path(__file__).resolve().parents[2] / "fmus"
LAWS = tuple(MODEL_NAMES)
INPUT_NAMES = [f"{n}[{i}]" for n in ("q_ref", "qd_ref", "qdd_ref", "q", "qd", "F_e") for i in (1, 2, 3)]


class Controller:
    """A controller FMU instance on fmpy, with its log."""

    def __init__(self, law, instance="ctl", parameters=None, initialize=True):
        path = FMUS / f"{MODEL_NAMES[law]}.fmu"
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp())
        self.log = []
        self.slave = open_slave(self.md, self.dir, instance, self.log)
        self.slave.setupExperiment(startTime=0.0)
        for name, value in (parameters or {}).items():
            self.slave.setReal([self.vr[name]], [value])
        self.slave.enterInitializationMode()
        if initialize:
            self.slave.exitInitializationMode()
        self.ins = [self.vr[n] for n in INPUT_NAMES]
        self.tau = [self.vr[f"tau[{i}]"] for i in (1, 2, 3)]

    def step(self, t, inputs, h=1e-3):
        """inputs: the 18 values of INPUT_NAMES. Returns τ (or raises on a bad status)."""
        self.slave.setReal(self.ins, [float(v) for v in inputs])
        self.slave.doStep(t, h)
        return np.array(self.slave.getReal(self.tau))

    def free(self):
        close_slave(self.slave)


@pytest.mark.parametrize("law", LAWS)
def test_fmpy_validate_reports_no_problem(law):
    assert validate_fmu(str(FMUS / f"{MODEL_NAMES[law]}.fmu")) == []


@pytest.mark.parametrize("law", LAWS)
def test_committed_fmu_is_what_the_sources_build(law, tmp_path, assert_same_archive):
    built = build_controller_fmu(law, tmp_path)
    assert_same_archive(built, FMUS / built.name, f"fmus/{built.name}")


def test_variable_contract_names_units_and_start_values():
    md = read_model_description(str(FMUS / "FGDSController.fmu"))
    v = {x.name: x for x in md.modelVariables}
    for name in INPUT_NAMES:
        assert v[name].causality == "input" and float(v[name].start) == 0.0
    for name in ("tau", "K1", "K2", "S1", "S2"):
        for i in (1, 2, 3):
            assert v[f"{name}[{i}]"].causality == "output" and v[f"{name}[{i}]"].initial == "exact"
    assert (v["q[1]"].unit, v["q[3]"].unit, v["tau[1]"].unit, v["tau[3]"].unit) == ("rad", "m", "N.m", "N")
    assert v["tau2"].unit == "s" and float(v["tau2"].start) == 0.005 and v["tau2"].causality == "parameter"
    assert float(v["epsilon"].start) == 1.0 and v["k1_min[3]"].unit == "1/s"
    assert "fmi2DoStep(t, h)" in md.description and md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize  # the sample clock: test_sample_clock.py
    ctm = {x.name: x for x in read_model_description(str(FMUS / "CTMController.fmu")).modelVariables}
    assert [float(ctm[f"kp[{i}]"].start) for i in (1, 2, 3)] == [10.0, 8.0, 50.0]
    assert [float(ctm[f"kd[{i}]"].start) for i in (1, 2, 3)] == [5.0, 5.0, 25.0]


@pytest.mark.parametrize("law", LAWS)
def test_fmu_steps_exactly_like_the_python_controller(law):
    """The same controller object: identical efforts on 10 000 random inputs."""
    fmu, ref = Controller(law), make_controller(law)
    rng = np.random.default_rng(5)
    for k in range(10_000):
        q = rng.uniform([-1.2, -0.8, 0.02], [1.2, 0.8, 0.22])
        x = np.concatenate([q + rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.3, rng.normal(size=3),
                            q, rng.normal(size=3) * 0.3, rng.normal(size=3) if k % 7 == 0 else np.zeros(3)])
        tau = fmu.step(k * 1e-3, x)
        expected = ref.step(x[9:12], x[12:15], x[0:3], x[3:6], x[6:9], x[15:18])
        np.testing.assert_array_equal(tau, expected)
    fmu.free()


def test_closed_loop_with_the_fmu_equals_the_python_loop():
    fmu, ref = Controller("fgds"), make_controller("fgds")
    plant, traj = PSMPlant(), SinusoidTrajectory()
    q, qd = traj.sample(0.0)[0], np.zeros(3)
    for k in range(1000):
        t = k * 1e-3
        qr, vr, ar = traj.sample(t)
        tau = fmu.step(t, np.concatenate([qr, vr, ar, q, qd, np.zeros(3)]))
        np.testing.assert_array_equal(tau, ref.step(q, qd, qr, vr, ar))
        q, qd, _ = plant.step(q, qd, tau, t, 1e-3)
    fmu.free()


def test_fmu_state_restore_includes_the_filter():
    fmu = Controller("fgds")
    rng = np.random.default_rng(6)
    xs = [np.concatenate([rng.normal(size=15) * 0.1 + [0, 0, 0.1] * 5, np.zeros(3)]) for _ in range(60)]
    for k in range(30):
        fmu.step(k * 1e-3, xs[k])
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    first = [fmu.step(k * 1e-3, xs[k]) for k in range(30, 60)]
    fmu.slave.setFMUstate(state)
    again = [fmu.step(k * 1e-3, xs[k]) for k in range(30, 60)]
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
    third = [fmu.step(k * 1e-3, xs[k]) for k in range(30, 60)]
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, third)
    fmu.slave.freeFMUstate(state)
    fmu.free()


def test_nan_input_is_refused_logged_and_recoverable_by_state_restore():
    fmu = Controller("fgds")
    good = np.concatenate([[0.1, 0.1, 0.1] * 2, np.zeros(3), [0.1, 0.1, 0.1], np.zeros(6)])
    fmu.step(0.0, good)
    state = fmu.slave.getFMUstate()
    bad = good.copy()
    bad[10] = np.nan
    with pytest.raises(Exception, match="discard"):
        fmu.step(1e-3, bad)
    assert any(s == "Error" and "finite" in m for s, _, m in fmu.log), fmu.log
    with pytest.raises(Exception, match="discard"):
        fmu.step(1e-3, good)  # refused until restored
    assert any("refused" in m for _, _, m in fmu.log)
    fmu.slave.setFMUstate(state)
    fmu.step(1e-3, good)
    fmu.free()


@pytest.mark.parametrize("t, h, words", [
    (0.0, 0.0, "must be finite and > 0"), (0.0, float("nan"), "must be finite and > 0"),
    (0.5, 1e-3, "does not match the FMU time"),
])
def test_a_step_the_clock_cannot_take_is_refused_with_a_log_line(t, h, words):
    """Any h > 0 is a step (test_sample_clock.py); h <= 0, NaN or a communication point
    that is not the FMU time are refused, as the native layer does."""
    fmu = Controller("ctm")
    with pytest.raises(Exception, match="discard"):
        fmu.step(t, np.zeros(18), h=h)
    assert any(s == "Error" and words in m for s, _, m in fmu.log), fmu.log
    fmu.free()


@pytest.mark.parametrize("params, words", [
    ({"k1_min[1]": 2.0}, "Theorem 1"), ({"tau2": -1.0}, "tau2"), ({"epsilon": float("inf")}, "finite"),
    ({"period": 0.0}, "period"), ({"period": 0.02}, "too high for the control period"),
])
def test_bad_parameters_are_refused_at_exit_initialization_mode(params, words):
    """pythonfmu 0.7's only non-OK status there is fmi2Fatal (the native twin: fmi2Error,
    test_native_controller.py); the reason is logged, and no step is taken after."""
    fmu = Controller("fgds", parameters=params, initialize=False)
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed with status 4"):
        fmu.slave.exitInitializationMode()
    assert any(s == "Error" and words in m for s, _, m in fmu.log), fmu.log
    with pytest.raises(Exception, match="discard"):
        fmu.step(0.0, np.zeros(18))
    fmu.free()


def test_wrong_call_order_is_refused_with_a_log_line():
    # doStep before fmi2ExitInitializationMode
    path = FMUS / "FGDSController.fmu"
    md = read_model_description(str(path))
    log = []
    s = open_slave(md, extract(str(path), unzipdir=tempfile.mkdtemp()), "early", log)
    s.setupExperiment(startTime=0.0)
    with pytest.raises(Exception, match="discard"):
        s.doStep(0.0, 1e-3)
    assert any(st == "Error" and "before initialization" in m for st, _, m in log), log
    close_slave(s)
    # a fixed parameter set after initialization, an output set at all
    for name, words in (("tau2", "cannot be set after initialization"), ("tau[1]", "output tau[1] cannot be set")):
        fmu = Controller("fgds")
        fmu.slave.setReal([fmu.vr[name]], [0.01])
        with pytest.raises(Exception, match="discard"):
            fmu.step(0.0, np.zeros(18))
        assert any(st == "Error" and words in m for st, _, m in fmu.log), fmu.log
        fmu.free()


def test_inf_input_is_refused():
    fmu = Controller("ctm")
    x = np.zeros(18)
    x[0] = np.inf
    with pytest.raises(Exception, match="discard"):
        fmu.step(0.0, x)
    assert any(st == "Error" and "finite" in m for st, _, m in fmu.log)
    fmu.free()


def test_two_controller_fmus_and_the_plant_in_one_process():
    fg, ct = Controller("fgds", "a"), Controller("ctm", "b")
    x = np.concatenate([[0.1, 0.0, 0.1], np.zeros(6), [0.11, 0.0, 0.1], np.zeros(6)])
    tau_fg, tau_ct = fg.step(0.0, x), ct.step(0.0, x)
    assert not np.array_equal(tau_fg, tau_ct)
    np.testing.assert_array_equal(tau_ct, make_controller("ctm").step(x[9:12], x[12:15], x[:3], x[3:6], x[6:9]))
    plant_md = read_model_description(str(FMUS / "PSMPlant.fmu"))
    log = []
    plant = open_slave(plant_md, extract(str(FMUS / "PSMPlant.fmu"), unzipdir=tempfile.mkdtemp()), "p", log)
    plant.setupExperiment(startTime=0.0)
    plant.enterInitializationMode()
    plant.exitInitializationMode()
    plant.doStep(0.0, 1e-3)
    for s in (fg, ct):
        s.free()
    close_slave(plant)


def _rss_kb():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def _cycle_growth_kb(path, cycles=1000):
    """RSS growth over ``cycles`` instantiate/init/step/free cycles of one FMU."""
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=tempfile.mkdtemp()),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="leak")

    def cycle():
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 1e-3)
        slave.terminate()
        slave.fmi2FreeInstance(slave.component)  # keep the library loaded: measure the FMU, not dlopen

    for _ in range(50):  # warm-up: imports, caches, allocator pools
        cycle()
    before = _rss_kb()
    for _ in range(cycles):
        cycle()
    return _rss_kb() - before


def test_instantiate_free_cycles_keep_no_controller_behind():
    """pythonfmu 0.7.0's native wrapper keeps ~5-8 KB per instantiate/free cycle even for a
    two-variable FMU (measured here, 1000 cycles: 5-7.5 MB), so the issue's "< 1 MB over
    1000 cycles" cannot hold for any pythonfmu FMU; the native controller FMU meets it.
    What this wrapper controls: no Python object of ours survives a cycle, and the growth
    stays at that floor's order (a leaked controller with its pinocchio model and data
    adds ~73 KB per cycle, measured)."""
    import gc

    from fgds_fmu.fmu.controller_slave import ControllerSlave

    def live_slaves():
        gc.collect()
        return {id(o) for o in gc.get_objects() if isinstance(o, ControllerSlave)}

    before = live_slaves()  # other tests may leave instances a host never freed
    growth = _cycle_growth_kb(FMUS / "FGDSController.fmu")
    assert growth < 16 * 1024, growth
    assert live_slaves() <= before
