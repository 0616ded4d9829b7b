"""Joint-torque controllers sharing one interface (:class:`.base.Controller`).

The laws are listed once, in :mod:`.registry`. The classes below are imported on first use
(PEP 562), so importing the registry (``fgds --help``) does not import numpy or pinocchio."""
from __future__ import annotations

import importlib

from .registry import NAMES, REGISTRY, law

#: name → module of this package that defines it
_LAZY = {
    "Controller": "base", "ComputedTorqueController": "computed_torque", "CTMParams": "computed_torque",
    "FGDSController": "dynamic_surface", "FGDSParams": "dynamic_surface", "TheoremBoundError": "dynamic_surface",
    "check_theorem1": "dynamic_surface", "FuzzyGain": "fuzzy", "PIDController": "pid", "PIDParams": "pid",
}


def __getattr__(name: str):
    if name == "CONTROLLERS":  # law name → controller class, from the registry
        value = {n: REGISTRY[n].controller_class() for n in NAMES}
    elif name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def make_controller(name: str, model=None, params=None, period: float | None = None):
    """A controller by its registry name (:data:`.registry.NAMES`) on the nominal ``model``,
    with ``params`` or the law's default parameters.

    ``period`` (s) overrides the control period of the parameters."""
    from dataclasses import replace

    from ..model import nominal_model

    entry = law(name)
    if params is None:
        params = entry.params_class()()
    if period is not None:
        params = replace(params, period=period)
    return entry.controller_class()(model if model is not None else nominal_model(), params)


__all__ = ["CONTROLLERS", "Controller", "ComputedTorqueController", "CTMParams", "FGDSController",
           "FGDSParams", "FuzzyGain", "NAMES", "PIDController", "PIDParams", "REGISTRY", "TheoremBoundError",
           "check_theorem1", "law", "make_controller"]
