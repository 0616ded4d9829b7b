"""Start values of the shipped FMUs (PSMPlant.fmu, Trajectory.fmu) from the Python
settings they mirror: :class:`fgds_fmu.model.plant.PlantParams` and the trajectory classes
of :mod:`fgds_fmu.trajectory`. Used by the co-simulation (fgds_fmu.cosim) and the HIL plant
(fgds_fmu.hil.plants), which sit above this layer."""
from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from ..model.plant import PlantParams
from .instance import CoSimError

#: PlantParams fields with a scalar FMU parameter of the same name.
PLANT_SCALARS = ("mass_scale", "counterweight_scale", "friction_scale", "coulomb_scale", "viscous_scale",
                 "cable_friction_scale", "spring_scale", "hard_stops", "disturbance_amplitude",
                 "disturbance_frequency_scale", "effort_limits", "gravity", "tool_offset", "substeps",
                 "tolerance")


def joint(name: str) -> list[str]:
    """The FMI names of a per-joint variable: name[1], name[2], name[3] (FMI arrays are 1-based)."""
    return [f"{name}[{i}]" for i in (1, 2, 3)]


def plant_parameters(plant: dict | PlantParams | None, q0, qd0) -> dict:
    """FMU start values of PSMPlant for PlantParams-like settings and an initial state."""
    if isinstance(plant, PlantParams):
        plant = {f.name: getattr(plant, f.name) for f in fields(plant)}
    plant = dict(plant or {})
    params = {}
    for key in list(plant):
        if key in PLANT_SCALARS:
            params[key] = plant.pop(key)
        elif key == "effort_max":
            params.update(zip(joint("effort_max"), plant.pop(key)))
    defaults = PlantParams()
    # Structured sub-parameters (friction, springs, ...) must be the FMU's defaults here.
    for key, value in plant.items():
        if not hasattr(defaults, key) or value != getattr(defaults, key):
            raise CoSimError(f"plant parameter {key!r} cannot be passed to PSMPlant.fmu by simulate_fmu; "
                             "set the FMU variables directly with CoSimulation")
    params.update(zip(joint("q0"), map(float, q0)))
    params.update(zip(joint("qd0"), map(float, qd0)))
    return params


_INERTIA_ENTRY = {"Ixx": (0, 0), "Iyy": (1, 1), "Izz": (2, 2), "Ixy": (0, 1), "Ixz": (0, 2), "Iyz": (1, 2)}


def plant_default(name: str):
    """The Python default of the PSMPlant parameter ``name`` (FMI name, e.g.
    ``friction.coulomb[1]``, ``inertia.yaw.Ixx``): PlantParams and the bodies of
    fgds_fmu.model.parameters. KeyError for a name PlantParams does not hold."""
    p = PlantParams()
    base, _, index = name.partition("[")
    i = int(index[:-1]) - 1 if index else None
    parts = base.split(".")
    try:
        if parts[0] == "inertia" and len(parts) == 3:
            body = getattr(p.inertia, parts[1])
            if parts[2] == "mass":
                return body.mass
            if parts[2] == "com":
                return body.com[i]
            r, c = _INERTIA_ENTRY[parts[2]]
            return body.inertia[r][c]
        value: Any = p
        for part in parts:
            value = getattr(value, part)
        return value[i] if i is not None else value
    except (AttributeError, IndexError, KeyError, TypeError):
        raise KeyError(f"PlantParams has no parameter {name!r}") from None


def plant_macro(name: str) -> str:
    """The C macro of derived.h holding the default of the PSMPlant parameter ``name``."""
    return "PLANT_" + name.replace(".", "_").replace("[", "_").replace("]", "").upper()


def trajectory_parameters(trajectory: dict | None) -> dict:
    """FMU start values of Trajectory for SinusoidTrajectory-like settings (kind 1), or
    PointToPointTrajectory-like ones (``waypoints``, ``dwell``: kind 2)."""
    trajectory = dict(trajectory or {})
    if "waypoints" in trajectory:
        pts = np.asarray(trajectory.pop("waypoints"), dtype=float)
        params: dict[str, float] = {"kind": 2, "n_waypoints": len(pts)}
        for k, p in enumerate(pts):
            params.update({f"waypoints[{k + 1},{i + 1}]": float(v) for i, v in enumerate(p)})
        if "dwell" in trajectory:
            params["dwell"] = float(trajectory.pop("dwell"))
    else:
        params = {"kind": 1}
        for key in ("center", "amplitude", "frequency", "phase"):
            if key in trajectory:
                params.update(zip(joint(key), map(float, np.broadcast_to(trajectory.pop(key), 3))))
    if "F_e" in trajectory:
        params.update(zip(joint("F_e_const"), map(float, trajectory.pop("F_e"))))
    if trajectory:
        raise CoSimError(f"unknown trajectory settings {sorted(trajectory)}")
    return params
