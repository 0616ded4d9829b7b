"""Errors a user sees: every refusal returns a non-OK status and reaches the importer's
logger even with loggingOn = false (FMI 2.0.4 §2.1.5 keeps loggingOn for debug messages;
the Reference FMUs log errors regardless), in both kinds of controller FMU; bad parameters
are refused at fmi2ExitInitializationMode.

The statuses differ by what each kind can express (docs/fmu_semantics.md): the native FMUs
answer fmi2Error; pythonfmu 0.7 answers fmi2Fatal from exitInitializationMode (its status
for a Python exception) and fmi2Discard from doStep, and cannot refuse a set at all (the
set is logged and the next doStep refused).
"""
from __future__ import annotations

import ctypes
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

from fgds_fmu.fmu.controller_slave import _HostLogger

FMUS = Path(__file__).resolve().parents[2] / "fmus"
OK, DISCARD, ERROR, FATAL = 0, 2, 3, 4
NATIVE = ("FGDSControllerNative", "CTMControllerNative")
PYTHONFMU = ("FGDSController", "CTMController", "PIDController")
#: FMU → a parameter set its law refuses, and words of the logged reason
BAD_PARAMETERS = {
    "FGDSControllerNative": ({"k1_min[2]": 1.5}, "Theorem 1"),
    "FGDSController": ({"k1_min[2]": 1.5}, "Theorem 1"),
    "CTMControllerNative": ({"period": -1e-3}, "period"),
    "CTMController": ({"period": -1e-3}, "period"),
    "PIDController": ({"period": 0.0}, "period"),
}
#: fmi2ExitInitializationMode's status for them (module docstring)
REFUSED_INIT = {name: ERROR for name in NATIVE} | {name: FATAL for name in PYTHONFMU}


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    return {n: extract(str(FMUS / f"{n}.fmu"), unzipdir=str(tmp_path_factory.mktemp(n))) for n in (*NATIVE, *PYTHONFMU)}


class Quiet:
    """An instance with loggingOn = false and our own logger callback (through fmpy's
    variadic proxy), whose messages land in ``log`` as (status, category, message)."""

    def __init__(self, name, unzipdir):
        self.md = read_model_description(str(FMUS / f"{name}.fmu"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self._logger = fmi2CallbackLoggerTYPE(self._on_log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(ctypes.byref(self.callbacks))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir, modelIdentifier=name, instanceName=name)
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def _on_log(self, env, instance, status, category, message):
        self.log.append((status, (category or b"").decode(), message.decode()))

    def call(self, function, *args) -> int:
        """The status a call returns (fmpy raises for a status above fmi2Warning)."""
        try:
            function(*args)
        except FMICallException as exc:
            return exc.status
        return OK

    def set(self, name, value) -> int:
        return self.call(self.slave.setReal, [self.vr[name]], [value])

    def errors(self) -> list[str]:
        return [m for s, _, m in self.log if s >= ERROR]

    def close(self):
        self.call(self.slave.terminate)
        self.slave.freeInstance()


@pytest.fixture
def quiet(unzipped):
    made = []

    def make(name):
        made.append(Quiet(name, unzipped[name]))
        return made[-1]

    yield make
    for q in made:
        q.close()


@pytest.mark.parametrize("name", [*NATIVE, *PYTHONFMU])
def test_bad_parameters_are_refused_at_exit_initialization_mode_and_logged(name, quiet):
    params, words = BAD_PARAMETERS[name]
    fmu = quiet(name)
    for pname, value in params.items():
        assert fmu.set(pname, value) == OK  # refused only once all parameters are known
    assert fmu.call(fmu.slave.exitInitializationMode) == REFUSED_INIT[name]
    assert any(words in m and "fmi2ExitInitializationMode" in m for m in fmu.errors()), fmu.log
    # ...and the instance does not step (error state / refused until reset or restore).
    assert fmu.call(fmu.slave.doStep, 0.0, 1e-3) in (DISCARD, ERROR)
    assert len(fmu.errors()) >= 2, fmu.log


@pytest.mark.parametrize("name", [*NATIVE, *PYTHONFMU])
def test_a_good_run_logs_nothing_with_logging_off(name, quiet):
    fmu = quiet(name)
    assert fmu.call(fmu.slave.exitInitializationMode) == OK
    for k in range(5):
        assert fmu.call(fmu.slave.doStep, k * 1e-3, 1e-3) == OK
    assert fmu.log == []


def _refusals(name):
    """(what, call on a Quiet instance after initialization -> status, accepted statuses, words)."""
    native = name in NATIVE
    bad_step = (ERROR,) if native else (DISCARD,)
    return [
        ("zero step", lambda f: f.call(f.slave.doStep, 0.0, 0.0), bad_step, "must be finite and > 0"),
        ("wrong communication point", lambda f: f.call(f.slave.doStep, 0.5, 1e-3), bad_step,
         "does not match the FMU time"),
        ("NaN input", lambda f: f.set("q[2]", float("nan")) if native else
         (f.set("q[2]", float("nan")), f.call(f.slave.doStep, 0.0, 1e-3))[1], bad_step, "finite"),
        ("output set", lambda f: f.set("tau[1]", 1.0) if native else
         (f.set("tau[1]", 1.0), f.call(f.slave.doStep, 0.0, 1e-3))[1], bad_step, "tau[1]"),
        ("fixed parameter set", lambda f: f.set("period", 2e-3) if native else
         (f.set("period", 2e-3), f.call(f.slave.doStep, 0.0, 1e-3))[1], bad_step, "period"),
        ("non-finite effort", lambda f: (f.set("qd[1]", 1e300), f.call(f.slave.doStep, 0.0, 1e-3))[1], bad_step,
         "not finite"),  # the Coriolis terms overflow
    ]


@pytest.mark.parametrize("case", range(6))
@pytest.mark.parametrize("name", [*NATIVE, *PYTHONFMU])
def test_every_refused_call_returns_a_non_ok_status_and_is_logged_with_logging_off(name, case, quiet):
    what, call, statuses, words = _refusals(name)[case]
    if what == "non-finite effort" and name == "PIDController":
        pytest.skip("the PID saturates its effort to effort_max: it is always finite")
    fmu = quiet(name)
    assert fmu.call(fmu.slave.exitInitializationMode) == OK
    assert call(fmu) in statuses, what
    assert any(words in m for m in fmu.errors()), (what, fmu.log)


@pytest.mark.parametrize("name", [*NATIVE, *PYTHONFMU])
def test_a_step_before_initialization_is_refused_and_logged(name, quiet):
    fmu = quiet(name)  # still in initialization mode
    assert fmu.call(fmu.slave.doStep, 0.0, 1e-3) in ((ERROR,) if name in NATIVE else (DISCARD,))
    assert fmu.errors(), fmu.log


@pytest.mark.parametrize("name", ["PSMPlant", "Trajectory"])
def test_the_other_native_fmus_log_errors_with_logging_off_too(name, tmp_path):
    """The same FMI layer (native/src): one refusal each."""
    fmu = Quiet(name, extract(str(FMUS / f"{name}.fmu"), unzipdir=str(tmp_path)))
    bad = {"PSMPlant": ("mass_scale", -1.0), "Trajectory": ("dwell", -1.0)}[name]
    assert fmu.set(*bad) == OK
    assert fmu.call(fmu.slave.exitInitializationMode) == ERROR
    assert any(bad[0] in m for m in fmu.errors()), fmu.log
    fmu.close()


@pytest.mark.parametrize("name", ["FGDSControllerNative", "FGDSController"])
def test_fmpy_simulate_fmu_passes_the_error_to_its_logger_with_debug_logging_off(name):
    """What a user of `fmpy simulate` sees: the reason, although debug logging is off."""
    seen = []

    def logger(component, instance, status, category, message):
        seen.append((status, message.decode()))

    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(FMUS / f"{name}.fmu"), stop_time=0.01, start_values={"tau2": 0.9}, logger=logger,
                     debug_logging=False)
    assert any(s >= ERROR and "Theorem 1" in m and "0.8 s" in m for s, m in seen), seen


# -- the pythonfmu side's mechanics ---------------------------------------------------------

def _fake_pythonfmu_logger(name: bytes, function, environment: int):
    """A buffer laid out like pythonfmu 0.7's Fmi2Logger (controller_slave._HostLogger)."""
    callbacks = (ctypes.c_void_p * 5)(ctypes.cast(function, ctypes.c_void_p).value, None, None, None, environment)
    obj = (ctypes.c_size_t * 10)()
    base = ctypes.addressof(obj)
    text = ctypes.create_string_buffer(name, 16)
    ctypes.memmove(base + 32, text, 16)  # the short-string buffer inside the object
    obj[2], obj[3] = base + 32, len(name)  # data pointer, size
    obj[6] = obj[7] = obj[8] = 0  # empty vector
    obj[9] = ctypes.addressof(callbacks)
    return obj, callbacks


def test_host_logger_calls_the_importers_logger_when_the_layout_checks_out():
    got = []
    fn = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: got.append((env, inst, status, cat, msg)))
    proxy = fmi2CallbackFunctions()
    proxy.logger = fn
    addLoggerProxy(ctypes.byref(proxy))  # fmpy's variadic C proxy, as a real importer passes
    obj, callbacks = _fake_pythonfmu_logger(b"ctl", proxy.logger, 1234)
    host = _HostLogger.attach(ctypes.addressof(obj), "ctl")
    assert host is not None
    host.error("50 % refused")
    assert got == [(1234, b"ctl", ERROR, b"logStatusError", b"50 % refused")]  # '%' escaped for the printf


@pytest.mark.parametrize("spoil", ["name", "size", "vector", "callbacks", "address"])
def test_host_logger_falls_back_when_the_layout_does_not_check_out(spoil):
    fn = fmi2CallbackLoggerTYPE(lambda *a: None)
    obj, callbacks = _fake_pythonfmu_logger(b"ctl", fn, 0)
    address = ctypes.addressof(obj)
    if spoil == "name":
        assert _HostLogger.attach(address, "other") is None
        return
    if spoil == "size":
        obj[3] = 2
    elif spoil == "vector":
        obj[7] = 8
    elif spoil == "callbacks":
        obj[9] = 0
    elif spoil == "address":
        address = None
    assert _HostLogger.attach(address, "ctl") is None


def test_refused_initializations_do_not_crash_the_process():
    """pythonfmu 0.7 drops one reference too many on a Python exception (controller_slave.py,
    exit_initialization_mode); uncompensated, this loop segfaulted (SIGSEGV after 140-170
    cycles, measured). Run in a child process, so a crash fails this test, not pytest."""
    script = textwrap.dedent(f"""
        import tempfile
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        path = {str(FMUS / "FGDSController.fmu")!r}
        md = read_model_description(path)
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=tempfile.mkdtemp()),
                      modelIdentifier="FGDSController", instanceName="cycle")
        fatal = 0
        for k in range(200):
            s.instantiate(loggingOn=k % 2 == 0)
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.setReal([vr["tau2"]], [-1.0 if k % 4 else 0.005])
            try:
                s.exitInitializationMode()
            except Exception:
                fatal += 1
            if k % 5 == 0:
                s.reset()
            try:
                s.terminate()
            except Exception:
                pass
            s.fmi2FreeInstance(s.component)
        print("fatal", fatal)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert proc.stdout.split()[-2:] == ["fatal", "150"]


def test_the_native_error_status_is_error_not_fatal(quiet):
    """fmi2Error leaves the other instances usable (FMI 2.0.4 §2.1.3): a second instance of
    the same FMU runs while the first is refused."""
    bad, good = quiet("FGDSControllerNative"), quiet("FGDSControllerNative")
    bad.set("tau2", 0.8)
    assert bad.call(bad.slave.exitInitializationMode) == ERROR
    assert good.call(good.slave.exitInitializationMode) == OK
    assert good.call(good.slave.doStep, 0.0, 1e-3) == OK
    assert np.isfinite(good.slave.getReal([good.vr["tau[3]"]])).all()
