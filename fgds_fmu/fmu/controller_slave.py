"""The controller FMU: one pythonfmu slave class around the *same* controller objects as
the pure-Python loop (:mod:`fgds_fmu.control`); one FMU is built per law.

Sampling semantics (also written into each modelDescription.xml): the master sets the
inputs measured at communication point t, calls ``fmi2DoStep(t, h)``, and the outputs then
hold the effort to apply over [t, t + h] — a sampled controller with no added delay when
the master steps the controller before the plant (Gauss-Seidel). ``h`` must equal the
``period`` parameter (the FGDS filter is discretised for it), so the FMU declares
``canHandleVariableCommunicationStepSize="false"``.

Errors: pythonfmu turns an exception escaping Python into fmi2Fatal, so nothing escapes
here. Any failure (bad input such as NaN, a step size that is not the period, a parameter
set that violates Theorem 1) is logged at error level, ``doStep`` answers fmi2Discard, and
the instance refuses every later step until ``fmi2Reset`` or ``fmi2SetFMUstate`` restores a
good state. (pythonfmu 0.7 cannot return fmi2Error from Python code; the native C
controller FMU can.)
"""
from __future__ import annotations

import hashlib
import math
import uuid
from dataclasses import fields

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from ..control import CONTROLLERS, CTMParams, FGDSParams, PIDParams, make_controller
from ..model.kinematics import TOOL_OFFSET_DEFAULT
from .units import add_unit_definitions

PARAMS = {"fgds": FGDSParams, "ctm": CTMParams, "pid": PIDParams}

JOINT = ("rad", "rad", "m")
JOINT_RATE = ("rad/s", "rad/s", "m/s")
JOINT_ACC = ("rad/s2", "rad/s2", "m/s2")
EFFORT = ("N.m", "N.m", "N")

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
    "tau": (EFFORT, "joint effort to apply over [t, t+h]"),
    "K1": (("1/s",) * 3, "fuzzy gain K1 of the last step (Table I)"),
    "K2": (("1/s",) * 3, "K2 = epsilon*K1 of the last step"),
    "S1": (JOINT, "first surface S1 = q - q_ref, eq. (8)"),
    "S2": (JOINT_RATE, "second surface S2 = qd - x2f, eq. (12)"),
}
OUTPUTS_OF = {"fgds": ("tau", "K1", "K2", "S1", "S2"), "ctm": ("tau",), "pid": ("tau",)}
#: Units of the controller parameters (per element when a tuple).
PARAM_UNITS = {
    "period": "s", "tau2": "s", "epsilon": "", "sigma": "", "tool_offset": "m",
    "k1_min": ("1/s",) * 3, "k1_max": ("1/s",) * 3, "s1_scale": JOINT, "ds1_scale": JOINT_RATE,
    ("ctm", "kp"): ("1/s2",) * 3, ("ctm", "kd"): ("1/s",) * 3,
    ("pid", "kp"): ("N.m/rad", "N.m/rad", "N/m"), ("pid", "kd"): ("N.m.s/rad", "N.m.s/rad", "N.s/m"),
    ("pid", "ki"): ("N.m/(rad.s)", "N.m/(rad.s)", "N/(m.s)"), "i_limit": EFFORT,
    "tracking_tolerance": JOINT, "effort_max": EFFORT,
}
SEMANTICS = (
    "Sampled controller: the master sets the inputs measured at communication point t, calls "
    "doStep(t, h) with h = period, and the outputs then hold the effort to apply over [t, t+h] "
    "(no added delay when the controller is stepped before the plant, Gauss-Seidel). On a failure "
    "(bad input, h != period, parameters violating the law's bounds) doStep logs an error and "
    "answers fmi2Discard, and every later step is refused until fmi2Reset or fmi2SetFMUstate.")
DESCRIPTIONS = {
    "fgds": "Fuzzy Gain Dynamic Surface torque controller of the da Vinci PSM joints 1-3 "
            "(eqs. 8-22, Table I). " + SEMANTICS,
    "ctm": "Computed-torque controller of the da Vinci PSM joints 1-3 (the paper's Case I). " + SEMANTICS,
    "pid": "dVRK default PSM joint PID (sawControllersPID-PSM.json) for joints 1-3. " + SEMANTICS,
}


def _param_unit(law: str, name: str, index: int | None) -> str:
    unit = PARAM_UNITS.get((law, name), PARAM_UNITS.get(name, ""))
    return unit[index] if isinstance(unit, tuple) else unit


class ControllerSlave(Fmi2Slave):
    """pythonfmu slave for one control law; subclasses set ``law`` ('fgds', 'ctm', 'pid')."""

    law: str = ""
    author = "fgds-fmu"
    license = "BSD-3-Clause"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.law not in CONTROLLERS:
            raise TypeError(f"{type(self).__name__}.law must be one of {sorted(CONTROLLERS)}")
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
        self._error: str | None = None
        self._initialized = False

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
        """pythonfmu's description plus units, a deterministic GUID and no build date
        (so the same sources build the same FMU)."""
        root = super().to_xml(model_options or {})
        root.attrib.pop("generationDateAndTime", None)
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
    def exit_initialization_mode(self):
        self._initialized = True
        self._build_controller()

    def _build_controller(self):
        self._controller, self._error = None, None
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
        except (ValueError, TypeError) as exc:
            self._fail(f"parameters refused: {exc}")

    def _fail(self, message: str):
        self._error = message
        self.log(f"{self.instance_name}: {message}; doStep is refused until reset or a state restore",
                 Fmi2Status.error)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error is None and not self._initialized:
            self._fail("doStep called before initialization was completed (fmi2ExitInitializationMode)")
        if self._error is not None:
            self.log(f"{self.instance_name}: step at t={current_time:.9g} refused: {self._error}", Fmi2Status.error)
            return False
        try:
            period = self._controller.params.period
            if not abs(step_size - period) <= 1e-9 * period:
                raise ValueError(f"communication step {step_size!r} s differs from the parameter period {period!r} s")
            i = self._in
            tau = self._controller.step(i["q"], i["qd"], i["q_ref"], i["qd_ref"], i["qdd_ref"], i["F_e"])
            self._out["tau"][:] = tau.tolist()
            if self.law == "fgds":
                last = self._controller.last_step
                for name in ("K1", "K2", "S1", "S2"):
                    self._out[name][:] = last[name]
            return True
        except Exception as exc:  # noqa: BLE001 - nothing may escape into pythonfmu (→ fmi2Fatal)
            self._fail(f"step at t={current_time:.9g} failed: {exc}")
            return False

    # -- FMU state: registered variables + the controller's hidden state -----------------
    def _get_fmu_state(self):
        return {"initialized": self._initialized,
                "inputs": {k: list(v) for k, v in self._in.items()},
                "outputs": {k: list(v) for k, v in self._out.items()},
                "params": {k: list(v) for k, v in self._par.items()},
                "controller": None if self._controller is None else self._controller.get_state(),
                "error": self._error}

    def _set_fmu_state(self, state):
        self._initialized = state["initialized"]
        for group, store in (("inputs", self._in), ("outputs", self._out), ("params", self._par)):
            for k, v in state[group].items():
                store[k][:] = v
        if state["controller"] is None:
            self._controller, self._error = None, state["error"]
            return
        self._build_controller()
        if self._controller is not None:
            self._controller.set_state(state["controller"])
            self._error = state["error"]

