"""The PSM closed loop as FMUs: Trajectory.fmu → <Law>Controller.fmu ↔ PSMPlant.fmu.

:func:`psm_system` wires the three FMUs on a :class:`CoSimulation` (every input
connected, F_e from the trajectory's constant force), :func:`simulate_fmu` runs it and
returns the same :class:`fgds_fmu.sim.SimResult` (same field names and units) as the
pure-Python :func:`fgds_fmu.sim.simulate`, so both can be compared column by column.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.kinematics import tip_positions
from ..control.registry import REGISTRY
from ..fmu.start_values import joint as _joint
from ..fmu.start_values import plant_parameters, trajectory_parameters
from ..model.plant import PlantParams
from ..resources import fmu_dir
from ..result_table import closed_loop
from ..sim import SimResult
from .master import CoSimError, CoSimulation

#: The shipped FMUs and SSPs: fmus/ of a checkout, or the installed package's copy
#: (:func:`fgds_fmu.resources.fmu_dir`).
FMU_DIR = fmu_dir()
#: law → its pythonfmu controller FMU (file name), from the registry
CONTROLLER_FMUS = {law.name: law.fmu_file for law in REGISTRY.values()}
#: Diagnostic outputs of any law, recorded when the controller FMU has them.
DIAGNOSTICS = tuple(dict.fromkeys(d for law in REGISTRY.values() for d in law.diagnostics))
def law_fmu_parameters(params) -> dict[str, float]:
    """A law's parameters (a dataclass of fgds_fmu.control, e.g. FGDSParams) as its
    controller FMUs' parameters: a per-joint field f becomes f[1], f[2], f[3]; the period
    is left to the caller (the FMU's period follows the master's step)."""
    from dataclasses import fields

    out: dict[str, float] = {}
    for f in fields(params):
        value = getattr(params, f.name)
        if f.name == "period":
            continue
        if isinstance(value, tuple):
            out.update(zip(_joint(f.name), map(float, value)))
        else:
            out[f.name] = float(value)
    return out


def controller_fmu_path(controller: str, fmu_dir=FMU_DIR, native: bool = False) -> Path:
    """The shipped controller FMU of a law of the registry: its pythonfmu FMU, or with
    ``native`` its C twin (CoSimError for a law without one)."""
    if controller not in CONTROLLER_FMUS:
        raise CoSimError(f"unknown controller {controller!r}; choose one of {', '.join(CONTROLLER_FMUS)}")
    if native:
        file = REGISTRY[controller].native_fmu_file
        if file is None:
            with_native = [n for n, law in REGISTRY.items() if law.native_fmu_file]
            raise CoSimError(f"controller {controller!r} has no native FMU; those with one: {', '.join(with_native)}")
        return Path(fmu_dir) / file
    return Path(fmu_dir) / CONTROLLER_FMUS[controller]


def psm_system(controller_fmu, plant_fmu=FMU_DIR / "PSMPlant.fmu", trajectory_fmu=FMU_DIR / "Trajectory.fmu",
               plant_params: dict | None = None, trajectory_params: dict | None = None,
               controller_params: dict | None = None, loop: str = "python", cache_fmus: bool = False) -> CoSimulation:
    """Trajectory → controller ↔ plant on a master, every input connected (F_e from the
    trajectory's constant force) and everything of interest recorded, including the
    controller's diagnostics (K1, K2, S1, S2) when its FMU has them."""
    sim = CoSimulation(loop, cache_fmus)
    sim.add_fmu("trajectory", trajectory_fmu, trajectory_params)
    sim.add_fmu("controller", controller_fmu, controller_params)
    sim.add_fmu("plant", plant_fmu, plant_params)
    for name in ("q_ref", "qd_ref", "qdd_ref"):
        for v in _joint(name):
            sim.connect(f"trajectory.{v}", f"controller.{v}")
    for name in ("q", "qd"):
        for v in _joint(name):
            sim.connect(f"plant.{v}", f"controller.{v}")
    for i in (1, 2, 3):
        sim.connect(f"controller.tau[{i}]", f"plant.tau[{i}]")
        sim.connect(f"trajectory.F_e[{i}]", f"controller.F_e[{i}]")
        sim.connect(f"trajectory.F_e[{i}]", f"plant.F_e[{i}]")
    record_closed_loop(sim)
    return sim


def record_closed_loop(sim: CoSimulation) -> None:
    """Record what :func:`as_sim_result` needs from a trajectory/controller/plant system."""
    for name in ("q_ref", "qd_ref", "qdd_ref"):
        for v in _joint(name):
            sim.record(f"trajectory.{v}")
    for name in ("q", "qd"):
        for v in _joint(name):
            sim.record(f"plant.{v}")
    for v in _joint("tau"):
        sim.record(f"controller.{v}")
    for name in ("tau_applied", "x_tip"):
        for v in _joint(name):
            sim.record(f"plant.{v}")
    sim.record("plant.E_mech")
    for name in diagnostics_of(sim):
        for v in _joint(name):
            sim.record(f"controller.{v}")


def diagnostics_of(sim: CoSimulation) -> list[str]:
    variables = sim.components["controller"].variables
    return [n for n in DIAGNOSTICS if f"{n}[1]" in variables]


def parameter_value(sim: CoSimulation, component: str, name: str) -> float:
    """A parameter as the component runs it: the value set on the master, else the FMU's start."""
    comp = sim.components[component]
    return float(comp.parameters.get(name, comp.variables[name].start))


def as_sim_result(raw: SimResult, controller: str, tool_offset: float, tau2: float | None = None) -> SimResult:
    """The master's ``comp.var`` columns renamed to :func:`fgds_fmu.sim.simulate`'s fields;
    with ``tau2`` (s) and the FGDS gains recorded, also the Theorem 1 margin ``zeta``."""
    d = raw.data
    values = {"time": d["time"], "E_mech": d["plant.E_mech"]}
    for name, comp in (("q_ref", "trajectory"), ("qd_ref", "trajectory"), ("qdd_ref", "trajectory"),
                       ("q", "plant"), ("qd", "plant"), ("tau", "controller"), ("tau_applied", "plant"),
                       ("x_tip", "plant")):
        values[name] = np.column_stack([d[f"{comp}.{v}"] for v in _joint(name)])
    diagnostics = [name for name in DIAGNOSTICS if f"controller.{name}[1]" in (d.dtype.names or ())]
    for name in diagnostics:
        values[name] = np.column_stack([d[f"controller.{v}"] for v in _joint(name)])
    # The trajectory FMU has no tip output: the reference tip from q_ref, as the Python loop.
    values["x_tip_ref"] = tip_positions(values["q_ref"], tool_offset)
    if tau2 is not None and "K1" in diagnostics and "K2" in diagnostics:
        from ..control.dynamic_surface import theorem1_margin

        values["zeta"] = theorem1_margin(values["K1"], values["K2"], tau2)
        diagnostics.append("zeta")
    data, units = closed_loop(diagnostics).build(values)
    return SimResult(data, units, {**raw.meta, "controller": controller, "backend": "fmu"})


def simulate_fmu(controller: str = "fgds", plant: dict | PlantParams | None = None,
                 trajectory: dict | None = None, duration: float = 10.0, period: float = 1e-3,
                 q0=None, qd0=None, fmu_dir=FMU_DIR, native: bool = False, loop: str = "python",
                 cache_fmus: bool = False, controller_params: dict | None = None) -> SimResult:
    """The closed loop through the FMUs; the same result layout as ``fgds_fmu.sim.simulate``.

    ``plant``: PlantParams or a dict of its fields; ``trajectory``: SinusoidTrajectory
    fields (center, amplitude, frequency, phase) or waypoints/dwell, and F_e (N);
    ``q0``/``qd0``: initial plant state (default: the reference at t = 0, at rest);
    ``native``: the law's C controller FMU instead of its pythonfmu one; ``loop``: the
    master's loop, "python" or "c", and ``cache_fmus`` (:class:`CoSimulation`);
    ``controller_params``: more controller FMU parameters by name (the period is ``period``)."""
    from ..trajectory import PointToPointTrajectory, SinusoidTrajectory

    traj_settings = dict(trajectory or {})
    py_traj = (PointToPointTrajectory(**{k: v for k, v in traj_settings.items() if k in ("waypoints", "dwell")})
               if "waypoints" in traj_settings else
               SinusoidTrajectory(**{k: tuple(np.broadcast_to(v, 3)) for k, v in traj_settings.items()  # type: ignore[arg-type]  # 3-tuples, never limits
                                     if k in ("center", "amplitude", "frequency", "phase")}))
    q_start = py_traj.sample(0.0)[0] if q0 is None else np.asarray(q0, dtype=float)
    pp = plant_parameters(plant, q_start, np.zeros(3) if qd0 is None else qd0)
    fmu_dir = Path(fmu_dir)
    sim = psm_system(controller_fmu_path(controller, fmu_dir, native), fmu_dir / "PSMPlant.fmu",
                     fmu_dir / "Trajectory.fmu", pp, trajectory_parameters(trajectory),
                     {**(controller_params or {}), "period": period}, loop=loop,
                     cache_fmus=cache_fmus)
    tau2 = parameter_value(sim, "controller", "tau2") if "tau2" in sim.components["controller"].variables else None
    raw = sim.run(stop_time=duration, step=period)
    tool = float(pp.get("tool_offset", PlantParams().tool_offset))
    return as_sim_result(raw, controller, tool, tau2)
