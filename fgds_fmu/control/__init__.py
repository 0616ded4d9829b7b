"""Joint-torque controllers sharing one interface (:class:`.base.Controller`)."""
from .base import Controller
from .computed_torque import ComputedTorqueController, CTMParams
from .dynamic_surface import FGDSController, FGDSParams, TheoremBoundError, check_theorem1
from .fuzzy import FuzzyGain
from .pid import PIDController, PIDParams

CONTROLLERS = {"fgds": FGDSController, "ctm": ComputedTorqueController, "pid": PIDController}


def make_controller(name: str, model=None, params=None, period: float | None = None) -> Controller:
    """A controller by CLI name ('fgds', 'ctm', 'pid') on the nominal ``model``.

    ``period`` (s) overrides the control period of the default parameters."""
    from dataclasses import replace

    from ..model import nominal_model

    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}") from None
    if params is None:
        params = {"fgds": FGDSParams, "ctm": CTMParams, "pid": PIDParams}[name]()
    if period is not None:
        params = replace(params, period=period)
    return cls(model if model is not None else nominal_model(), params)


__all__ = ["CONTROLLERS", "Controller", "ComputedTorqueController", "CTMParams", "FGDSController",
           "FGDSParams", "FuzzyGain", "PIDController", "PIDParams", "TheoremBoundError", "check_theorem1",
           "make_controller"]
