"""The control laws, each named once: the one list every other place derives from (CLI
choices and help, the sweep and its report, the controller FMU builds, the co-simulation's
FMU lookup, HIL). A law added here and not handled somewhere fails tests/test_registry.py.

Imports nothing at all (classes are named, resolved on use), so ``fgds --help`` can list the
laws without importing numpy or pinocchio, and every layer may import it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Law:
    """One control law and what is built from it."""

    name: str  #: the name on the command line and in result files
    summary: str  #: one line, for --help and reports
    controller: str  #: its class, "module:Class" in fgds_fmu.control
    params: str  #: its parameter dataclass (the defaults), "module:Class"
    fmu_model: str  #: pythonfmu controller FMU: model identifier, fmus/<fmu_model>.fmu
    fmu_summary: str  #: first sentence of that FMU's modelDescription description
    native_model: str | None = None  #: native C controller FMU's model identifier, if there is one
    diagnostics: tuple[str, ...] = ()  #: per-joint outputs besides tau (controller FMU outputs)

    @property
    def fmu_file(self) -> str:
        return f"{self.fmu_model}.fmu"

    @property
    def native_fmu_file(self) -> str | None:
        return f"{self.native_model}.fmu" if self.native_model else None

    def controller_class(self) -> type:
        return _resolve(self.controller)

    def params_class(self) -> type:
        return _resolve(self.params)


def _resolve(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(f"{__package__}.{module}"), attr)


#: In the paper's order (FGDS is Case II, CTM Case I), then the dVRK baseline; reports
#: list the laws in this order.
REGISTRY: dict[str, Law] = {law.name: law for law in (
    Law("fgds", "Fuzzy Gain Dynamic Surface control (the paper's Case II)",
        "dynamic_surface:FGDSController", "dynamic_surface:FGDSParams", "FGDSController",
        "Fuzzy Gain Dynamic Surface torque controller of the da Vinci PSM joints 1-3 (eqs. 8-22, Table I).",
        native_model="FGDSControllerNative", diagnostics=("K1", "K2", "S1", "S2")),
    Law("ctm", "computed-torque control (the paper's Case I)",
        "computed_torque:ComputedTorqueController", "computed_torque:CTMParams", "CTMController",
        "Computed-torque controller of the da Vinci PSM joints 1-3 (the paper's Case I).",
        native_model="CTMControllerNative"),
    Law("pid", "the dVRK's default PSM joint PID",
        "pid:PIDController", "pid:PIDParams", "PIDController",
        "dVRK default PSM joint PID (sawControllersPID-PSM.json) for joints 1-3."),
)}
#: The law names, in registry order (argparse choices).
NAMES: tuple[str, ...] = tuple(REGISTRY)
#: Native controller FMU model identifiers, in registry order.
NATIVE_MODELS: tuple[str, ...] = tuple(law.native_model for law in REGISTRY.values() if law.native_model)


def law(name: str) -> Law:
    """The law called ``name``; ValueError (one line) naming the known ones otherwise."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(NAMES)}") from None


def help_text() -> str:
    """"name: summary; ..." for --help."""
    return "; ".join(f"{law.name}: {law.summary}" for law in REGISTRY.values())
