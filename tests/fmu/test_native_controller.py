"""The native (C) controller FMUs, FGDSControllerNative.fmu and CTMControllerNative.fmu: no
Python at run time, the variables of the pythonfmu controller FMUs, the efforts of the
Python laws (fgds_fmu.control), the FMI error behaviour of the plant FMU.

Agreement bounds on the efforts tau (N.m, N.m, N): 1e-9 relative, with an absolute floor
for efforts near zero, because
* C evaluates H(q)·a + (V + G) from the CRBA mass matrix and the Newton-Euler bias, pinocchio
  one RNEA pass: equal up to rounding, ~1e-16 of the largest term (|H·a| up to ~200 N.m on
  the random inputs), which is not small against an effort crossing zero: ATOL = 1e-12;
* in the closed loop against the pure-Python run, the plant and trajectory FMUs are C twins
  of the Python ones too (q differs by ~3e-16 rad), and FGDS multiplies a position error by
  H·K1/tau2 ~ 1600 N.m/rad: LOOP_ATOL = 1e-10 (measured 1.3e-11).
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import sys
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions

from fgds_fmu.control import CTMParams, FGDSParams, make_controller
from fgds_fmu.cosim import CoSimulation
from fgds_fmu.cosim.closed_loop import as_sim_result, psm_system
from fgds_fmu.fmu.start_values import plant_parameters, trajectory_parameters
from fgds_fmu.fmu.instance import close_slave, open_slave
from fgds_fmu.fmu.build import build_native_fmu
from fgds_fmu.fmu.sampling import SEMANTICS
from fgds_fmu.model.kinematics import TOOL_OFFSET_DEFAULT
from fgds_fmu.scenario import Scenario
from fgds_fmu.trajectory import SinusoidTrajectory

FMUS = Path(__file__).resolve().parents[2] / "fmus"
NATIVE = {"fgds": "FGDSControllerNative", "ctm": "CTMControllerNative"}
PYTHONFMU = {"fgds": "FGDSController", "ctm": "CTMController"}
LAWS = tuple(NATIVE)
JOINTS = (1, 2, 3)
INPUT_NAMES = [f"{n}[{i}]" for n in ("q_ref", "qd_ref", "qdd_ref", "q", "qd", "F_e") for i in JOINTS]
DIAGNOSTICS = ("K1", "K2", "S1", "S2")
H = 1e-3  # s, the default period
RTOL, ATOL, LOOP_ATOL = 1e-9, 1e-12, 1e-10  # see the module docstring
FMI2_ERROR = 3


def fmu_path(law: str) -> Path:
    path = FMUS / f"{NATIVE[law]}.fmu"
    assert path.is_file(), f"{path} is missing: run 'python tools/build_fmus.py'"
    return path


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    """law → extracted native FMU."""
    return {law: extract(str(fmu_path(law)), unzipdir=str(tmp_path_factory.mktemp(NATIVE[law]))) for law in LAWS}


class Native:
    """One native controller instance on fmpy (logging on; ``log`` holds (status, category,
    message)), initialised with ``parameters`` unless ``initialize=False``."""

    def __init__(self, law, unzipdir, parameters=None, initialize=True):
        self.md = read_model_description(str(fmu_path(law)))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        self.slave = open_slave(self.md, unzipdir, f"native_{law}", self.log)
        self.ins = [self.vr[n] for n in INPUT_NAMES]
        self.outs = {n: [self.vr[f"{n}[{i}]"] for i in JOINTS] for n in ("tau", *DIAGNOSTICS) if f"{n}[1]" in self.vr}
        if initialize:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
            self.set(parameters or {})
            self.slave.exitInitializationMode()

    def set(self, values: dict) -> None:
        for name, value in values.items():
            self.slave.setReal([self.vr[name]], [float(value)])

    def get(self, name: str) -> np.ndarray:
        return np.array(self.slave.getReal(self.outs[name]))

    def step(self, t, inputs, h=H) -> np.ndarray:
        """Set the 18 inputs of INPUT_NAMES, doStep(t, h), return tau."""
        self.slave.setReal(self.ins, [float(v) for v in inputs])
        self.slave.doStep(t, h)
        return self.get("tau")

    def errors(self) -> str:
        return "\n".join(m for s, _, m in self.log if s == "Error")


@pytest.fixture
def make_native(unzipped):
    """``make_native(law, parameters=None, initialize=True) -> Native``, freed at teardown."""
    made = []

    def make(law, parameters=None, initialize=True):
        made.append(Native(law, unzipped[law], parameters, initialize))
        return made[-1]

    yield make
    for n in made:
        close_slave(n.slave)


def python_step(ctl, x):
    """The Python controller on the 18 values of INPUT_NAMES."""
    return ctl.step(x[9:12], x[12:15], x[0:3], x[3:6], x[6:9], x[15:18])


def random_inputs(rng, k):
    """Measured state near a random posture, reference close by, F_e on every 7th step."""
    q = rng.uniform([-1.2, -0.8, 0.02], [1.2, 0.8, 0.22])
    return np.concatenate([q + rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.3, rng.normal(size=3),
                           q, rng.normal(size=3) * 0.3, rng.normal(size=3) if k % 7 == 0 else np.zeros(3)])


def max_errors(actual, expected):
    """For the report: max |error| and the max relative error on efforts above 1 mN.m | mN."""
    expected = np.asarray(expected)
    err = np.abs(np.asarray(actual) - expected)
    big = np.abs(expected) > 1e-3
    return float(err.max()), float((err[big] / np.abs(expected[big])).max())


# -- the binary: self-contained, loads in FMI hosts -------------------------------------------

def _dynamic_section(so: Path) -> tuple[list[str], list[str]]:
    """NEEDED libraries (readelf -d) and undefined dynamic symbols (nm -D) of a library."""
    dyn = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    needed = [line.split("[", 1)[1].rstrip("]") for line in dyn.splitlines() if "(NEEDED)" in line]
    und = subprocess.run(["nm", "-D", "--undefined-only", str(so)], capture_output=True, text=True, check=True).stdout
    return needed, [line.split()[-1] for line in und.splitlines() if line.strip()]


def _python_dependencies(so: Path) -> list[str]:
    needed, undefined = _dynamic_section(so)
    return [n for n in needed if "python" in n.lower()] + [s for s in undefined if s.startswith(("Py", "_Py"))]


@pytest.mark.skipif(shutil.which("readelf") is None or shutil.which("nm") is None, reason="binutils not installed")
@pytest.mark.parametrize("law", LAWS)
def test_binary_needs_no_python(law, unzipped, tmp_path):
    so = Path(unzipped[law]) / "binaries" / "linux64" / f"{NATIVE[law]}.so"
    needed, _ = _dynamic_section(so)
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert _python_dependencies(so) == []
    # The check can fail: the pythonfmu FMU's binary resolves the interpreter's symbols.
    with zipfile.ZipFile(FMUS / f"{PYTHONFMU[law]}.fmu") as zf:
        zf.extract(f"binaries/linux64/{PYTHONFMU[law]}.so", tmp_path)
    assert _python_dependencies(tmp_path / "binaries" / "linux64" / f"{PYTHONFMU[law]}.so")


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
@pytest.mark.parametrize("law", LAWS)
def test_only_the_fmi_functions_are_exported(law, unzipped):
    so = Path(unzipped[law]) / "binaries" / "linux64" / f"{NATIVE[law]}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[1] == "T"}
    assert all(n.startswith("fmi2") for n in exported) and len(exported) == 34, sorted(exported)


@pytest.mark.parametrize("law", LAWS)
def test_fmpy_validate_finds_no_problem(law):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path(law))) == []


@pytest.mark.parametrize("law", LAWS)
def test_committed_fmu_is_what_the_sources_build(law, tmp_path, assert_same_archive):
    assert_same_archive(build_native_fmu(NATIVE[law], tmp_path), fmu_path(law), f"fmus/{NATIVE[law]}.fmu")


@pytest.mark.parametrize("law", LAWS)
def test_fmpy_simulate_fmu_loads_and_runs_it(law):
    """fmpy's own driver, all inputs at their start 0: the arm at q = 0, at rest."""
    result = simulate_fmu(str(fmu_path(law)), stop_time=0.01, output=["tau[1]", "tau[2]", "tau[3]"])
    expected = python_step(make_controller(law), np.zeros(18))
    assert len(result) == 11 and np.isfinite(result["tau[3]"]).all()
    np.testing.assert_allclose([result[f"tau[{i}]"][-1] for i in JOINTS], expected, rtol=RTOL, atol=ATOL)


def test_fmpy_compile_rebuilds_the_sources_of_three_folders(unzipped, tmp_path, monkeypatch):
    """The flat sources/ (src, psm, controller and the model folder) rebuild with cmake, as
    on a platform we ship no binary for, and step like the shipped binary."""
    from fmpy.build import build_platform_binary

    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not available (it is a pip dependency of fmpy: pip install cmake)")
    rebuilt = tmp_path / "rebuilt"
    shutil.copytree(unzipped["fgds"], rebuilt)
    shutil.rmtree(rebuilt / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(rebuilt), build_dir=tmp_path / "build")
    runs = []
    for d in (unzipped["fgds"], str(rebuilt)):
        n = Native("fgds", d)
        rng = np.random.default_rng(3)
        runs.append([n.step(k * H, random_inputs(rng, k)) for k in range(500)])
        close_slave(n.slave)
    np.testing.assert_allclose(runs[1], runs[0], rtol=1e-12, atol=ATOL)


# -- the variable contract: a drop-in for the pythonfmu FMU -----------------------------------

def _contract(md):
    """What an SSP or a master relies on, per variable. Start values to 16 significant
    digits: pythonfmu writes them with "%.16g", which puts sigma's start 1 ulp off the
    Python default 0.21233045007200477 that both FMUs run with (the native one writes it
    exactly, see below)."""
    return [(v.name, v.valueReference, v.causality, v.variability, v.initial, v.unit or "",
             None if v.start is None else f"{float(v.start):.16g}") for v in md.modelVariables]


@pytest.mark.parametrize("law", LAWS)
def test_variables_are_those_of_the_pythonfmu_fmu(law):
    native = read_model_description(str(fmu_path(law)))
    python = read_model_description(str(FMUS / f"{PYTHONFMU[law]}.fmu"))
    assert _contract(native) == _contract(python)
    for md in (native, python):
        assert md.coSimulation.canHandleVariableCommunicationStepSize  # the sample clock
        assert float(md.defaultExperiment.stepSize) == H
        assert SEMANTICS in md.description  # one text for both (test_sample_clock.py)
    assert not native.coSimulation.needsExecutionTool and native.coSimulation.canGetAndSetFMUstate
    # Parameter starts are the Python defaults (controller_slave.py takes them from there).
    params = FGDSParams() if law == "fgds" else CTMParams()
    starts = {v.name: float(v.start) for v in native.modelVariables if v.causality == "parameter"}
    for name, value in vars(params).items():
        values = value if isinstance(value, tuple) else (value,)
        names = [f"{name}[{i}]" for i in JOINTS] if isinstance(value, tuple) else [name]
        assert [starts[n] for n in names] == list(values), name
    assert starts["tool_offset"] == TOOL_OFFSET_DEFAULT


@pytest.mark.parametrize("law", LAWS)
def test_outputs_declare_feedthrough_so_the_master_steps_the_controller_first(law):
    md = read_model_description(str(fmu_path(law)))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert set(deps) == {v.name for v in md.modelVariables if v.causality == "output"}
    assert all(d and d <= inputs for d in deps.values()), deps
    # Every effort depends on the measured state and the reference of all joints (H couples them).
    state_and_reference = {f"{n}[{i}]" for n in ("q_ref", "qd_ref", "q", "qd") for i in JOINTS}
    assert all(state_and_reference <= deps[f"tau[{i}]"] for i in JOINTS)
    sim = psm_system(fmu_path(law))
    assert sim.components["controller"].feedthrough == set(deps)
    assert sim.step_order() == ["controller", "plant", "trajectory"]


# -- the law: the Python controllers' efforts ----------------------------------------------------

@pytest.mark.parametrize("law", LAWS)
def test_efforts_equal_the_python_controller_on_random_inputs(law, make_native):
    """10 000 steps of random inputs through one instance and one Python controller (the
    FGDS filter state carries over): efforts and diagnostics agree (module docstring)."""
    fmu, ref = make_native(law), make_controller(law)
    rng = np.random.default_rng(5)
    taus, expected, diag, diag_expected = [], [], [], []
    for k in range(10_000):
        x = random_inputs(rng, k)
        taus.append(fmu.step(k * H, x))
        expected.append(python_step(ref, x))
        if law == "fgds":
            diag.append([fmu.get(n) for n in DIAGNOSTICS])
            diag_expected.append([ref.diagnostics[n] for n in DIAGNOSTICS])
    np.testing.assert_allclose(taus, expected, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(diag, diag_expected, rtol=RTOL, atol=ATOL)
    abs_err, rel_err = max_errors(taus, expected)
    print(f"\n{NATIVE[law]}: random inputs, tau max |error| {abs_err:.2e}, "
          f"max relative (|tau| > 1e-3) {rel_err:.2e}")


@pytest.fixture(scope="module")
def closed_loops():
    """law → (the default scenario through Trajectory.fmu → native controller ↔ PSMPlant.fmu,
    the same scenario in pure Python)."""
    q0 = SinusoidTrajectory().sample(0.0)[0]
    out = {}
    for law in LAWS:
        sim = psm_system(fmu_path(law), plant_params=plant_parameters(None, q0, np.zeros(3)),
                         trajectory_params=trajectory_parameters(None), controller_params={"period": H})
        out[law] = (as_sim_result(sim.run(stop_time=10.0, step=H), law, TOOL_OFFSET_DEFAULT), Scenario().run(law))
    return out


def _joint(result, name):
    return np.column_stack([result.data[f"{name}[{i}]"] for i in JOINTS])


@pytest.mark.parametrize("law", LAWS)
def test_closed_loop_efforts_equal_the_python_controller_on_the_same_inputs(law, closed_loops):
    """The controller alone: the Python law replayed on the inputs the native FMU saw in
    the FMU closed loop (10 s at 1 kHz) gives the same efforts."""
    native, _ = closed_loops[law]
    ref = make_controller(law)
    q, qd, q_ref, qd_ref, qdd_ref = (_joint(native, n) for n in ("q", "qd", "q_ref", "qd_ref", "qdd_ref"))
    expected = [ref.step(*x) for x in zip(q, qd, q_ref, qd_ref, qdd_ref)]
    np.testing.assert_allclose(_joint(native, "tau"), expected, rtol=RTOL, atol=ATOL)
    abs_err, rel_err = max_errors(_joint(native, "tau"), expected)
    print(f"\n{NATIVE[law]}: closed-loop replay, tau max |error| {abs_err:.2e}, "
          f"max relative (|tau| > 1e-3) {rel_err:.2e}")


@pytest.mark.parametrize("law", LAWS)
def test_fmu_closed_loop_equals_the_python_scenario(law, closed_loops):
    """Trajectory.fmu → native controller ↔ PSMPlant.fmu against Scenario().run(law)."""
    native, python = closed_loops[law]
    np.testing.assert_allclose(_joint(native, "tau"), _joint(python, "tau"), rtol=RTOL, atol=LOOP_ATOL)
    np.testing.assert_allclose(_joint(native, "q"), _joint(python, "q"), rtol=0, atol=1e-12)
    if law == "fgds":
        for name in DIAGNOSTICS:
            np.testing.assert_allclose(_joint(native, name), _joint(python, name), rtol=RTOL, atol=LOOP_ATOL)
    abs_err, rel_err = max_errors(_joint(native, "tau"), _joint(python, "tau"))
    print(f"\n{NATIVE[law]}: closed loop vs Scenario, tau max |error| {abs_err:.2e}, "
          f"max relative (|tau| > 1e-3) {rel_err:.2e}")


# -- the SSP variant and other engines -------------------------------------------------------

def test_native_ssp_runs_the_wired_system():
    ssp = CoSimulation.from_ssp(FMUS / "PSM_FGDS_native.ssp")
    assert ssp.components["controller"].md.coSimulation.modelIdentifier == "FGDSControllerNative"
    assert not ssp.unconnected_inputs()
    a = ssp.run(stop_time=1.0, step=H)
    q0 = SinusoidTrajectory().sample(0.0)[0]
    b = psm_system(fmu_path("fgds"), plant_params=plant_parameters(None, q0, np.zeros(3)),
                   trajectory_params=trajectory_parameters(None), controller_params={"period": H}).run(1.0, H)
    assert a.meta["order"] == ["controller", "plant", "trajectory"]
    for name in ("plant.q[3]", "controller.tau[1]", "controller.tau[3]"):
        np.testing.assert_array_equal(a.data[name], b.data[name])


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_native_ssp_in_other_engines_equals_the_pythonfmu_ssp(engine):
    """The same engine on PSM_FGDS_native.ssp and PSM_FGDS.ssp: only the controller FMU
    differs, so the results agree to the controllers' rounding (measured 9e-14)."""
    try:
        from fgds_fmu.cosim import engines
    except ImportError:
        pytest.skip("engines adapter not available")
    run = {"libcosim": engines.run_libcosim, "ecos": engines.run_ecos}[engine]
    try:
        native = run(FMUS / "PSM_FGDS_native.ssp", 1.0, H)
        python = run(FMUS / "PSM_FGDS.ssp", 1.0, H)
    except engines.EngineNotInstalled as exc:
        pytest.skip(str(exc))
    assert native.dtype.names == python.dtype.names
    for name in native.dtype.names:
        np.testing.assert_allclose(native[name], python[name], rtol=0, atol=1e-9, err_msg=name)


# -- FMU state ----------------------------------------------------------------------------------

def test_fmu_state_restore_includes_the_filter_and_the_initialised_flag(make_native):
    fmu = make_native("fgds")
    rng = np.random.default_rng(6)
    xs = [random_inputs(rng, k) for k in range(60)]
    before_first_step = fmu.slave.getFMUstate()
    first = fmu.step(0.0, xs[0])
    for k in range(1, 30):
        fmu.step(k * H, xs[k])
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    run = [fmu.step(k * H, xs[k]) for k in range(30, 60)]
    fmu.slave.setFMUstate(state)
    again = [fmu.step(k * H, xs[k]) for k in range(30, 60)]
    other = make_native("fgds", {"tau2": 0.01})  # other parameters: the state carries them
    restored = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(restored)
    third = [other.step(k * H, xs[k]) for k in range(30, 60)]
    np.testing.assert_array_equal(run, again)
    np.testing.assert_array_equal(run, third)
    # Before the first step the filter has no value yet: x2f(0) = xbar2(0) again after a restore.
    fmu.slave.setFMUstate(before_first_step)
    np.testing.assert_array_equal(fmu.step(0.0, xs[0]), first)
    for s in (before_first_step, state):
        fmu.slave.freeFMUstate(s)
    other.slave.freeFMUstate(restored)


def test_reset_restarts_the_filter_and_the_outputs(make_native):
    fmu = make_native("fgds")
    x = random_inputs(np.random.default_rng(7), 0)
    first = fmu.step(0.0, x)
    fmu.step(H, x)
    fmu.slave.reset()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.slave.exitInitializationMode()
    assert fmu.get("tau").tolist() == [0.0, 0.0, 0.0]  # the start values, until the first step
    np.testing.assert_array_equal(fmu.step(0.0, x), first)


# -- misuse: an error status and a log line that says why -----------------------------------

def assert_error(fmu, call, *args, says: str) -> None:
    with pytest.raises(FMICallException) as err:
        call(*args)
    assert err.value.status == FMI2_ERROR
    assert says in fmu.errors(), fmu.log


@pytest.mark.parametrize("law", LAWS)
def test_do_step_before_initialization(law, make_native):
    fmu = make_native(law, initialize=False)
    assert_error(fmu, fmu.slave.doStep, 0.0, H, says="fmi2DoStep: not allowed in state instantiated")


def test_fixed_parameter_after_initialization(make_native):
    fmu = make_native("fgds")
    assert_error(fmu, fmu.set, {"tau2": 0.01},
                 says="fixed parameter tau2 can only be set before fmi2ExitInitializationMode")
    assert_error(fmu, fmu.slave.doStep, 0.0, H, says="fmi2DoStep: not allowed in state error")


def test_outputs_cannot_be_set(make_native):
    fmu = make_native("fgds")
    assert_error(fmu, fmu.set, {"K1[2]": 5.0}, says="K1[2] is an output and cannot be set")


def test_terminate_then_step(make_native):
    fmu = make_native("ctm")
    fmu.step(0.0, np.zeros(18))
    fmu.slave.terminate()
    assert np.isfinite(fmu.get("tau")).all()  # outputs stay readable
    assert_error(fmu, fmu.slave.doStep, H, H, says="fmi2DoStep: not allowed in state terminated")


def test_communication_point_must_match_the_fmu_time(make_native):
    fmu = make_native("fgds")
    fmu.step(0.0, np.zeros(18))
    assert_error(fmu, fmu.slave.doStep, 0.5, H, says="currentCommunicationPoint = 0.5 s does not match")


@pytest.mark.parametrize("law, name, value", [
    ("fgds", "q[2]", math.nan), ("fgds", "F_e[3]", math.inf), ("ctm", "qd_ref[1]", -math.inf),
    ("ctm", "qdd_ref[3]", math.nan),
])
def test_non_finite_input_is_refused_at_set_time(law, name, value, make_native):
    fmu = make_native(law)
    assert_error(fmu, fmu.set, {name: value}, says=f"{name} = {value:g} is not finite")


@pytest.mark.parametrize("law, h, says", [
    ("fgds", 0.0, "communicationStepSize = 0 must be finite and > 0"),
    ("ctm", -1e-3, "communicationStepSize = -0.001 must be finite and > 0"),
])
def test_a_step_size_that_is_not_positive_is_refused(law, h, says, make_native):
    """Every h > 0 is a step of the sample clock (test_sample_clock.py); h <= 0 is not."""
    fmu = make_native(law)
    assert_error(fmu, fmu.step, 0.0, np.zeros(18), h, says=says)


@pytest.mark.parametrize("law", LAWS)
def test_non_finite_effort_is_refused_and_the_state_kept(law, make_native):
    fmu = make_native(law)
    good = fmu.step(0.0, np.zeros(18))
    saved = fmu.slave.getFMUstate()
    huge = np.zeros(18)
    huge[12:15] = 1e300  # qd: the Coriolis terms overflow
    assert_error(fmu, fmu.step, H, huge, says="is not finite; the state at t is kept")
    assert fmu.get("tau").tolist() == good.tolist()
    fmu.slave.setFMUstate(saved)  # a restore leaves the error state
    fmu.step(H, np.zeros(18))
    fmu.slave.freeFMUstate(saved)


def _python_params(law, fmu_values: dict):
    """The FGDSParams/CTMParams the FMU parameters (by FMU name) stand for."""
    params = FGDSParams() if law == "fgds" else CTMParams()
    for name, value in fmu_values.items():
        base, _, index = name.partition("[")
        if index:
            values = list(getattr(params, base))
            values[int(index[:-1]) - 1] = value
            value = tuple(values)
        params = replace(params, **{base: value})
    return params


@pytest.mark.parametrize("law, parameters, says", [
    ("fgds", {"k1_min[1]": 2.0}, "needs k1_min > 2 (min k1_min = 2 1/s)"),
    ("fgds", {"epsilon": 0.3}, "needs epsilon*k1_min > 1.25 (epsilon = 0.3, min k1_min = 4 1/s)"),
    ("fgds", {"tau2": 0.8}, "needs tau2 < 0.8 s (tau2 = 0.8 s)"),
    ("fgds", {"k1_max[3]": 250.0}, "max(K1, K2)*T = 0.25 > 0.2"),
    ("fgds", {"epsilon": 6.0}, "max(K1, K2)*T = 0.24 > 0.2"),
    ("fgds", {"k1_max[2]": 3.5}, "parameter k1_max[2] = 3.5 must exceed k1_min[2] = 4"),
    ("fgds", {"s1_scale[3]": 0.0}, "parameter s1_scale[3] = 0 must be > 0"),
    ("fgds", {"ds1_scale[1]": -0.1}, "parameter ds1_scale[1] = -0.1 is below its minimum 0"),
    ("fgds", {"tau2": 0.0}, "parameter tau2 = 0 must be > 0"),
    ("fgds", {"period": 0.0}, "parameter period = 0 must be > 0"),
    ("fgds", {"sigma": 0.01}, "parameter sigma = 0.01 is below its minimum 0.1"),
    ("fgds", {"sigma": 2.5}, "parameter sigma = 2.5 is above its maximum 2"),
    ("ctm", {"kp[2]": 0.0}, "parameter kp[2] = 0 must be > 0"),
    ("ctm", {"kd[1]": -5.0}, "parameter kd[1] = -5 is below its minimum 0"),
    ("ctm", {"period": 0.0}, "parameter period = 0 must be > 0"),
])
def test_parameters_the_python_law_refuses_are_refused_at_initialization(law, parameters, says, make_native):
    with pytest.raises(ValueError):  # the Python law refuses them too (TheoremBoundError is one)
        make_controller(law, params=_python_params(law, parameters))
    fmu = make_native(law, initialize=False)
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.set(parameters)
    assert_error(fmu, fmu.slave.exitInitializationMode, says=says)
    assert_error(fmu, fmu.slave.doStep, 0.0, H, says="fmi2DoStep: not allowed in state error")


def test_parameters_inside_the_bounds_are_accepted(make_native):
    """Just inside every bound (sigma at its upper end here; its lower end, 0.1, is covered
    by tests/test_fuzzy.py, which checks that saturated inputs stay finite there)."""
    edge = {"k1_min[1]": 2.001, "k1_min[2]": 2.001, "k1_min[3]": 2.001, "epsilon": 1.25 / 2.001 * 1.001,
            "tau2": 0.79, "k1_max[1]": 200.0, "sigma": 2.0}
    ref = make_controller("fgds", params=_python_params("fgds", edge))
    fmu = make_native("fgds", edge)
    x = random_inputs(np.random.default_rng(8), 0)
    np.testing.assert_allclose(fmu.step(0.0, x), python_step(ref, x), rtol=RTOL, atol=ATOL)


def test_mismatched_guid_is_refused(unzipped):
    md = read_model_description(str(fmu_path("fgds")))
    log = []
    md.guid = "{00000000-0000-0000-0000-000000000000}"
    with pytest.raises(Exception, match="Failed to instantiate"):
        open_slave(md, unzipped["fgds"], "guid", log)
    assert any("GUID {00000000-0000-0000-0000-000000000000} does not match this FMU" in m for _, _, m in log), log


# -- resources and cost ------------------------------------------------------------------------

def _resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.parametrize("law", LAWS)
def test_instantiate_free_cycles_do_not_leak(law, unzipped):
    """1000 full life cycles (with a step and an FMU state) on one loaded library: RSS grows
    < 1 MB (as tests/fmu/test_plant_fmu_robustness.py does for the plant)."""
    md = read_model_description(str(fmu_path(law)))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped[law], modelIdentifier=NATIVE[law], instanceName="cycle")
    callbacks = fmi2CallbackFunctions()  # no logger: NULL, which the FMU accepts
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    uri = f"file://{unzipped[law]}/resources".encode()

    def cycles(n):
        for _ in range(n):
            c = s.fmi2Instantiate(b"cycle", 1, md.guid.encode(), uri, ctypes.byref(callbacks), 0, 0)
            assert c
            assert s.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
            assert s.fmi2EnterInitializationMode(c) == 0 and s.fmi2ExitInitializationMode(c) == 0
            assert s.fmi2DoStep(c, 0.0, H, 1) == 0
            state = ctypes.c_void_p()
            s.fmi2GetFMUstate(c, ctypes.byref(state))
            s.fmi2FreeFMUstate(c, ctypes.byref(state))
            s.fmi2FreeInstance(c)

    cycles(100)  # warm up the allocator
    before = _resident_bytes()
    cycles(1000)
    assert _resident_bytes() - before < 1 << 20
    s.freeLibrary()


@pytest.mark.parametrize("law", LAWS)
def test_step_cost_through_fmpy(law, make_native):
    """A timing print, no assertion on it: set 18 inputs + doStep + get 3 outputs, and
    doStep alone, through fmpy's FMU2Slave wrappers."""
    fmu = make_native(law)
    x = [float(v) for v in random_inputs(np.random.default_rng(9), 1)]
    n = 10_000
    t0 = time.perf_counter()
    for k in range(n):
        fmu.step(k * H, x)
    full = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for k in range(n, 2 * n):
        fmu.slave.doStep(k * H, H)
    alone = (time.perf_counter() - t0) / n
    print(f"\n{NATIVE[law]} through fmpy: set+doStep+get {full * 1e6:.2f} us, doStep {alone * 1e6:.2f} us per step")


def test_python_is_not_needed_to_run_it(unzipped, tmp_path):
    """A process with no Python in it: a C host dlopens the FMU and runs the closed-loop
    calling sequence (FMI 2.0.4 §4.2.4)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    from fgds_fmu.fmu.build import FMI_HEADERS_DIR

    md = read_model_description(str(fmu_path("fgds")))
    host = tmp_path / "host.c"
    host.write_text(HOST_C)
    exe = tmp_path / "host"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", f"-I{FMI_HEADERS_DIR}", str(host), "-o", str(exe), "-ldl"],
                   check=True, capture_output=True)
    so = Path(unzipped["fgds"]) / "binaries" / "linux64" / "FGDSControllerNative.so"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    proc = subprocess.run([str(exe), str(so), md.guid, str(vr["q[3]"]), str(vr["tau[3]"])], capture_output=True,
                          text=True, env={"PATH": "/usr/bin:/bin"}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    tau3 = float(proc.stdout.split()[-1])
    ref = make_controller("fgds")
    x = np.zeros(18)
    x[11] = 0.1  # q[3] = 0.1 m, everything else 0, for 1000 steps
    for _ in range(1000):
        expected = python_step(ref, x)[2]
    assert tau3 == pytest.approx(expected, rel=RTOL, abs=ATOL)
    maps = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    assert "python" not in maps.lower()


HOST_C = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)i; (void)c;
    fprintf(stderr, "[%d] %s\n", (int)s, m);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 2

int main(int argc, char **argv) {
    void *lib;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    fmi2ValueReference q3, tau3;
    fmi2Real x = 0.1, tau = 0.0;
    int k;
    if (argc != 5 || !(lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL))) return 1;
    q3 = (fmi2ValueReference)atoi(argv[3]);
    tau3 = (fmi2ValueReference)atoi(argv[4]);
    {
        LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
        LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2DoStep); LOAD(fmi2GetReal);
        LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
        if (!(c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], NULL, &cb, fmi2False, fmi2False))) return 3;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || fmi2EnterInitializationMode(c) ||
            fmi2ExitInitializationMode(c))
            return 4;
        for (k = 0; k < 1000; k++)
            if (fmi2SetReal(c, &q3, 1, &x) || fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True) || fmi2GetReal(c, &tau3, 1, &tau))
                return 5;
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    printf("tau3 %.17g\n", tau);
    return 0;
}
"""
