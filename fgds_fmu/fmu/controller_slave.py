"""The controller FMU: one pythonfmu slave class around the *same* controller objects as
the pure-Python loop (:mod:`fgds_fmu.control`); one FMU is built per law.

Sampling semantics (:data:`.sampling.SEMANTICS`, also in each modelDescription.xml and in
docs/fmu_semantics.md): an internal sample clock at the parameter ``period``, started at
fmi2SetupExperiment's startTime; ``fmi2DoStep(t, h)`` accepts any h > 0 and runs the law
once per sample instant in [t, t + h) on the inputs set at t, the outputs holding the last
sample's values. At h = period that is one call of the law per step, at t: the pure-Python
loop, bit for bit.

Errors (FMI 2.0.4 §2.1.3, §2.1.5) within what pythonfmu 0.7 can express:
* every refusal is logged at error level, even with logging off (:class:`_HostLogger`:
  pythonfmu 0.7 forwards ``Fmi2Slave.log`` messages only with debug logging on);
* parameters the law refuses (Theorem 1 bounds, a period <= 0, non-finite values) are
  refused at fmi2ExitInitializationMode: Python raises, which pythonfmu answers with
  fmi2Fatal, the only non-OK status it has for that call;
* a failing step (bad input, a communication point that is not the FMU time, a non-finite
  effort) answers fmi2Discard (pythonfmu's status for ``do_step`` returning False), as do
  all later steps until fmi2Reset or fmi2SetFMUstate restores a good state; a forbidden set
  (an output, a fixed parameter after initialization) cannot answer a status in pythonfmu,
  so it is refused, logged, and the instance stops stepping likewise.
The native C controller FMUs answer fmi2Error in all these cases.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import platform
import sys
import uuid
from dataclasses import fields

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from ..control import make_controller
from ..control.registry import REGISTRY
from ..model.kinematics import TOOL_OFFSET_DEFAULT
from .sampling import SEMANTICS, samples_in_step
from ..units import EFFORT, JOINT, JOINT_ACC, JOINT_RATE
from .units import add_unit_definitions

#: law → its parameter dataclass, from the registry
PARAMS = {law.name: law.params_class() for law in REGISTRY.values()}


#: name → (units per element, description)
INPUTS = {
    "q_ref": (JOINT, "reference position at t"),
    "qd_ref": (JOINT_RATE, "reference velocity at t"),
    "qdd_ref": (JOINT_ACC, "reference acceleration at t"),
    "q": (JOINT, "measured position at t"),
    "qd": (JOINT_RATE, "measured velocity at t"),
    "F_e": (("N", "N", "N"), "measured interaction force at the tool tip, RCM frame"),
}
OUTPUTS = {
    "tau": (EFFORT, "joint effort of the last sample, held until the next one"),
    "K1": (("1/s",) * 3, "fuzzy gain K1 of the last sample (Table I)"),
    "K2": (("1/s",) * 3, "K2 = epsilon*K1 of the last sample"),
    "S1": (JOINT, "first surface S1 = q - q_ref, eq. (8)"),
    "S2": (JOINT_RATE, "second surface S2 = qd - x2f, eq. (12)"),
}
#: law → its outputs: the effort, then the registry's diagnostics of the law
OUTPUTS_OF = {law.name: ("tau", *law.diagnostics) for law in REGISTRY.values()}
#: Units of the controller parameters (per element when a tuple).
PARAM_UNITS: dict[str | tuple[str, str], str | tuple[str, ...]] = {
    "period": "s", "tau2": "s", "epsilon": "", "sigma": "", "tool_offset": "m",
    "k1_min": ("1/s",) * 3, "k1_max": ("1/s",) * 3, "s1_scale": JOINT, "ds1_scale": JOINT_RATE,
    ("ctm", "kp"): ("1/s2",) * 3, ("ctm", "kd"): ("1/s",) * 3,
    ("pid", "kp"): ("N.m/rad", "N.m/rad", "N/m"), ("pid", "kd"): ("N.m.s/rad", "N.m.s/rad", "N.s/m"),
    ("pid", "ki"): ("N.m/(rad.s)", "N.m/(rad.s)", "N/(m.s)"), "i_limit": EFFORT,
    "tracking_tolerance": JOINT, "effort_max": EFFORT,
}
#: What a failure does in this FMU (the native twins answer fmi2Error instead).
ERRORS = (
    " Errors are logged even with logging off. Parameters the law refuses (Theorem 1 bounds, "
    "period <= 0, non-finite values) are refused at fmi2ExitInitializationMode (fmi2Fatal: pythonfmu "
    "0.7 has no other status for it); a failing step (bad input, a non-finite effort) answers "
    "fmi2Discard, and every later step is refused until fmi2Reset or fmi2SetFMUstate.")
DESCRIPTIONS = {law.name: f"{law.fmu_summary} {SEMANTICS}{ERRORS}" for law in REGISTRY.values()}


def _param_unit(law: str, name: str, index: int | None) -> str:
    unit = PARAM_UNITS.get((law, name), PARAM_UNITS.get(name, ""))
    if isinstance(unit, tuple):
        assert index is not None, f"{law} parameter {name}: a unit per joint for one value"
        return unit[index]
    return unit


_LOGGER_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                ctypes.c_char_p)


class _HostLogger:
    """Error messages straight to the importer's fmi2CallbackLogger, whatever loggingOn is.

    FMI 2.0.4 §2.1.5 reserves loggingOn for debug messages, and the Reference FMUs log
    errors regardless of it; pythonfmu 0.7 drops every ``Fmi2Slave.log`` message while
    debug logging is off (``PyLogger::log`` in its Logger.hpp filters on it; ``log``'s
    ``debug`` argument is deprecated and has no effect). Its wrapper passes the address of
    that logger object as the ``logger`` keyword. For pythonfmu 0.7 on 64-bit Linux
    (Itanium C++ ABI, libstdc++) the object (``Fmi2Logger`` of its fmi2.cpp) is

        +0 vtable, +8 bool debugLogging_, +16 std::string instanceName_,
        +48 std::vector<std::string> categories_, +72 const fmi2CallbackFunctions *f_

    and fmi2CallbackFunctions is {logger, allocateMemory, freeMemory, stepFinished,
    componentEnvironment}. :meth:`attach` reads it only after checking that layout
    (instanceName_ holds this instance's name, in its in-object buffer when short; a
    well-formed vector; non-NULL callbacks) and otherwise returns None: errors then go
    through ``Fmi2Slave.log``, shown only with logging on, as before."""

    def __init__(self, function: int, environment: int | None, instance_name: str):
        self._call = _LOGGER_TYPE(function)
        self._environment = environment
        self._name = instance_name.encode("utf-8", "replace")

    @classmethod
    def attach(cls, address, instance_name: str) -> "_HostLogger | None":
        import pythonfmu

        if not (isinstance(address, int) and address > 0 and pythonfmu.__version__.startswith("0.7.")
                and sys.platform.startswith("linux") and platform.machine() in ("x86_64", "aarch64")
                and ctypes.sizeof(ctypes.c_void_p) == 8):
            return None
        word = lambda offset: ctypes.c_size_t.from_address(address + offset).value  # noqa: E731
        name = instance_name.encode("utf-8")
        data, size = word(16), word(24)
        if size != len(name) or not data or (size < 16 and data != address + 32) or \
                ctypes.string_at(data, size) != name:
            return None
        begin, end, capacity = word(48), word(56), word(64)
        if not (begin <= end <= capacity and (end - begin) % 32 == 0):
            return None
        functions = word(72)
        if not functions:
            return None
        logger = ctypes.c_size_t.from_address(functions).value
        if not logger:
            return None
        return cls(logger, ctypes.c_void_p.from_address(functions + 32).value, instance_name)

    def error(self, message: str) -> None:
        # The logger reads the message as a printf format (FMI 2.0.4 §2.1.5): escape '%'.
        self._call(self._environment, self._name, int(Fmi2Status.error), b"logStatusError",
                   message.replace("%", "%%").encode("utf-8", "replace"))


_Py_IncRef = ctypes.PYFUNCTYPE(None, ctypes.py_object)(("Py_IncRef", ctypes.pythonapi))


class ControllerSlave(Fmi2Slave):
    """pythonfmu slave for one control law; subclasses set ``law`` (a name of the registry)."""

    law: str = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.law not in REGISTRY:
            raise TypeError(f"{type(self).__name__}.law must be one of {sorted(REGISTRY)}")
        self.description = DESCRIPTIONS[self.law]
        defaults = PARAMS[self.law]()
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=defaults.period)
        self._units: dict[str, str] = {}
        self._slots: list = []  # per value reference: (store, index, checked setter or None)
        self._in = {name: [0.0, 0.0, 0.0] for name in INPUTS}
        self._out = {name: [0.0, 0.0, 0.0] for name in OUTPUTS_OF[self.law]}
        for name, (units, text) in INPUTS.items():
            for i in range(3):
                self._register(f"{name}[{i + 1}]", units[i], text, self._in[name], i,
                               Fmi2Causality.input, Fmi2Variability.continuous, None)
        for name in OUTPUTS_OF[self.law]:
            units, text = OUTPUTS[name]
            for i in range(3):
                self._register(f"{name}[{i + 1}]", units[i], text, self._out[name], i,
                               Fmi2Causality.output, Fmi2Variability.discrete, Fmi2Initial.exact)
        # Parameters: every field of the law's parameter dataclass, then the tip offset.
        self._par: dict[str, list[float]] = {}
        for f in fields(defaults):
            value = getattr(defaults, f.name)
            values = list(value) if isinstance(value, tuple) else [value]
            self._par[f.name] = [float(v) for v in values]
            for i in range(len(values)):
                vname = f"{f.name}[{i + 1}]" if isinstance(value, tuple) else f.name
                self._register(vname, _param_unit(self.law, f.name, i if isinstance(value, tuple) else None),
                               f"{self.law} parameter {f.name}", self._par[f.name], i,
                               Fmi2Causality.parameter, Fmi2Variability.fixed, Fmi2Initial.exact)
        self._par["tool_offset"] = [TOOL_OFFSET_DEFAULT]
        self._register("tool_offset", "m", "tool-tip distance along the shaft from the adaptor (F_e acts there)",
                       self._par["tool_offset"], 0, Fmi2Causality.parameter, Fmi2Variability.fixed,
                       Fmi2Initial.exact)
        self._controller = None
        self._period = defaults.period  # s, of the controller built at initialization
        self._error: str | None = None
        self._initialized = False
        # The sample clock (sampling.py) and the FMU time: t0 (s), the FMU time (s), the
        # index of the next sample instant t0 + k·period, stopTime (s) or None.
        self._t0, self._time, self._next_sample, self._stop = 0.0, 0.0, 0, None
        # Set only inside pythonfmu's wrapper, which passes its logger's address.
        self._in_wrapper = isinstance(kwargs.get("logger"), int)
        self._host = _HostLogger.attach(kwargs.get("logger"), self.instance_name) if self._in_wrapper else None

    def _register(self, name, unit, description, store, index, causality, variability, initial):
        def setter(v, store=store, index=index):
            # FMI 2.0: outputs are never set, fixed parameters only before initialization is
            # complete. pythonfmu has no state machine and cannot return an error status
            # from a setter, so a forbidden set is refused and the instance stops stepping.
            if causality == Fmi2Causality.output:
                self._fail(f"output {name} cannot be set")
            elif causality == Fmi2Causality.parameter and self._initialized:
                self._fail(f"parameter {name} is fixed: it cannot be set after initialization")
            else:
                store[index] = float(v)  # validated in exit_initialization_mode / do_step

        self.register_variable(Real(name, causality=causality, variability=variability, initial=initial,
                                    description=description, getter=lambda: store[index], setter=setter))
        # value reference = registration order; inputs take the fast path of set_real
        self._slots.append((store, index, setter if causality != Fmi2Causality.input else None))
        if unit:
            self._units[name] = unit

    # -- fast get/set: every value is a Real in a store; pythonfmu's generic versions look
    # each variable up and call its getter/setter (~0.5 µs per value, 21 values per step).
    def set_real(self, vrs, values):
        slots = self._slots
        for vr, v in zip(vrs, values):
            store, index, checked = slots[vr]
            if checked is None:
                store[index] = v
            else:
                checked(v)

    def get_real(self, vrs):
        slots = self._slots
        return [slots[vr][0][slots[vr][1]] for vr in vrs]

    # -- model description -------------------------------------------------------------
    def to_xml(self, model_options=None):
        """pythonfmu's description plus units, the metadata of :mod:`.metadata` (with its
        fixed generationDateAndTime in place of the build time) and a deterministic GUID,
        so the same sources build the same FMU. Runs at build time only."""
        from .metadata import description_attributes

        root = super().to_xml(model_options or {})
        for key, value in description_attributes().items():
            root.set(key, value)
        for vr, sv in enumerate(root.find("ModelVariables")):
            real = sv.find("Real")
            unit = self._units.get(sv.get("name"))
            if unit:
                real.set("unit", unit)
            if real.get("start") is not None:  # pythonfmu writes %.16g: one ulp off at times
                store, index, _ = self._slots[vr]
                real.set("start", repr(float(store[index])))
        add_unit_definitions(root, set(self._units.values()))
        digest = hashlib.sha256()
        for sv in root.find("ModelVariables"):
            digest.update(repr(sorted(sv.attrib.items()) + sorted(sv[0].attrib.items())).encode())
        digest.update(self.description.encode())
        root.set("guid", "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}")
        return root

    # -- life cycle ----------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        # The sample clock starts at startTime (t_0 = t0); the first doStep must start there.
        if not math.isfinite(start_time) or (stop_time is not None and not stop_time >= start_time):
            self._fail(f"fmi2SetupExperiment: startTime = {start_time!r} s, stopTime = {stop_time!r} s: need a "
                       "finite startTime <= stopTime")
            return
        self._t0 = self._time = float(start_time)
        self._stop = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        self._initialized = True
        if self._error is None:  # else a call before this one was refused already
            self._build_controller()
        if self._error is not None:
            # A refusal needs a non-OK status (FMI 2.0.4 §2.1.3): pythonfmu 0.7 has only
            # fmi2Fatal, for an exception. Its handler (handle_py_exception) drops one
            # reference to the instance, its class and its log queue, and fmi2FreeInstance
            # drops them again: a use-after-free that crashed the process after 140-170
            # such cycles mixed with resets or good ones (measured; a minimal pythonfmu slave
            # within 20). One reference more each makes the first drop harmless.
            if self._in_wrapper:
                for obj in (self, type(self), self.log_queue):
                    _Py_IncRef(obj)
            raise ValueError(self._error)

    def _build_controller(self):
        self._controller = None
        try:
            for name, values in self._par.items():
                for v in values:
                    if not math.isfinite(v):
                        raise ValueError(f"parameter {name} must be finite, got {v!r}")
            kwargs = {k: (tuple(v) if len(v) > 1 else v[0]) for k, v in self._par.items() if k != "tool_offset"}
            params = PARAMS[self.law](**kwargs)
            self._controller = make_controller(self.law, params=params)
            if hasattr(self._controller, "tool_offset"):
                self._controller.tool_offset = self._par["tool_offset"][0]
            self._period = float(params.period)
        except (ValueError, TypeError) as exc:
            self._controller = None
            self._fail(f"fmi2ExitInitializationMode: parameters refused: {exc}")

    def _log_error(self, message: str) -> None:
        if self._host is not None:
            self._host.error(message)
        else:
            self.log(message, Fmi2Status.error)

    def _fail(self, message: str):
        self._error = message
        self._log_error(f"{self.instance_name}: {message}; doStep is refused until reset or a state restore")

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error is None and not self._initialized:
            self._fail("doStep called before initialization was completed (fmi2ExitInitializationMode)")
        if self._error is not None:
            self._log_error(f"{self.instance_name}: step at t={current_time:.9g} refused: {self._error}")
            return False
        t, h, now = current_time, step_size, self._time
        # The checks of the native layer (native/src/fmi2Functions.c, fmi2DoStep).
        if not (math.isfinite(h) and h > 0.0):
            self._fail(f"fmi2DoStep: communicationStepSize = {h!r} s must be finite and > 0")
            return False
        if not math.isfinite(t) or abs(t - now) > 1e-9 * max(abs(now), h):
            self._fail(f"fmi2DoStep: currentCommunicationPoint = {t!r} s does not match the FMU time {now!r} s")
            return False
        if self._stop is not None and t + h > self._stop + 1e-9 * max(abs(self._stop), h):
            self._fail(f"fmi2DoStep: the step to {t + h!r} s ends after stopTime = {self._stop!r} s")
            return False
        n = samples_in_step(self._t0, self._period, self._next_sample, t, h)
        if n:
            try:
                i, ctl = self._in, self._controller
                assert ctl is not None  # built by fmi2ExitInitializationMode, else _error is set
                for _ in range(n):  # zero-order hold: every sample sees the inputs set at t
                    tau = ctl.step(i["q"], i["qd"], i["q_ref"], i["qd_ref"], i["qdd_ref"], i["F_e"])
                tau = tau.tolist()
                if not math.isfinite(tau[0] + tau[1] + tau[2]):
                    raise ValueError(f"the effort {tau} is not finite")
            except Exception as exc:  # noqa: BLE001 - nothing may escape into pythonfmu (→ fmi2Fatal)
                # Outputs keep their values; the controller's state no longer matters: the
                # error state refuses every step until a reset or a state restore sets it.
                self._fail(f"step at t={t:.9g} failed: {exc}")
                return False
            self._out["tau"][:] = tau
            if self.law == "fgds":
                last = ctl.last_step
                for name in ("K1", "K2", "S1", "S2"):
                    self._out[name][:] = last[name]
            self._next_sample += n
        self._time = t + h
        return True

    # -- FMU state: registered variables + the controller's hidden state -----------------
    def _get_fmu_state(self):
        return {"initialized": self._initialized,
                "inputs": {k: list(v) for k, v in self._in.items()},
                "outputs": {k: list(v) for k, v in self._out.items()},
                "params": {k: list(v) for k, v in self._par.items()},
                "controller": None if self._controller is None else self._controller.get_state(),
                "clock": [self._t0, self._time, self._next_sample, self._stop],
                "error": self._error}

    def _set_fmu_state(self, state):
        self._initialized = state["initialized"]
        self._t0, self._time, self._next_sample, self._stop = state["clock"]
        for group, store in (("inputs", self._in), ("outputs", self._out), ("params", self._par)):
            for k, v in state[group].items():
                store[k][:] = v
        if state["controller"] is None:
            self._controller, self._error = None, state["error"]
            return
        self._error = None
        self._build_controller()
        if self._controller is not None:
            self._controller.set_state(state["controller"])
            self._error = state["error"]

