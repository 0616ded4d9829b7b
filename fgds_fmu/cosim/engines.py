"""Run an SSP system file in other co-simulation engines: fmpy's ``simulate_ssp``,
libcosim (``libcosimpy``) and ECOS (``ecospy``), for comparison with our master.

Every adapter takes ``(ssp, stop_time, step)``, runs n = round(stop_time / step) macro-steps
and returns a numpy structured array with ``time`` and one ``component.variable`` column
per connected output (the start of an SSD connection, in the order of
:meth:`CoSimulation.from_ssp`). Row k holds the outputs as the engine reads them after its
step from t_k = k·h, at time t_{k+1} = (k + 1)·h: the plant's q(t_{k+1}), the trajectory at
t_{k+1}, and the effort the controller computed for [t_k, t_{k+1}].
:func:`run_master` gives our master's result in that layout.

What the engines do (read from their sources: ``fmpy/ssp/simulation.py`` of CATIA-Systems/FMPy,
``src/cosim/algorithm/fixed_step_algorithm.cpp`` of open-simulation-platform/libcosim,
``src/ecos/algorithm/fixed_step_algorithm.cpp`` of Ecos-platform/ecos; what was observed
with them is in docs/design.md §4):

* all three are **Jacobi**: every FMU steps from the inputs latched at t_k, then the
  outputs are copied along the connections. The plant therefore integrates [t_k, t_{k+1}]
  with the effort computed at t_{k-1}: one step of extra loop delay against our
  Gauss-Seidel master (controller before plant, fgds_fmu/cosim/master.py).
* at t = 0, fmpy's connectors start at 0.0: the controller's first step sees zero state
  and reference, the plant's first step zero effort. libcosim and ECOS propagate the
  initial outputs during initialisation (N rounds of get → transfer → set), so the
  controller's first step sees q0 and q_ref(0); the plant's first step gets the
  controller's start output, 0.
* parameters: fmpy ignores the SSD's ParameterBindings (an SSV ParameterSet is passed);
  libcosim applies them itself; ECOS turns each ``ssv:ParameterSet`` into a named set, of
  which ``init`` applies at most one, and the SSD has one per component, so they are set
  one by one before ``init`` instead.
"""
from __future__ import annotations

import contextlib
import ctypes
import math

import numpy as np
from fmpy import read_model_description

from ..fmu.instance import unit_of
from ..result_table import Layout, scalar
from .master import CoSimulation
from .ssp import read_ssp


class EngineError(RuntimeError):
    """An engine failed to load or run a system; the message names the engine."""


class EngineNotInstalled(EngineError):
    """The engine's Python package (or a library it needs) is not installed."""


@contextlib.contextmanager
def _failures(engine: str):
    try:
        yield
    except EngineError:
        raise
    except Exception as exc:  # noqa: BLE001 - engines raise AssertionError, OSError, bare Exception
        raise EngineError(f"{engine} failed: {type(exc).__name__}: {exc}") from exc


def _steps(stop_time: float, step: float) -> int:
    if not (math.isfinite(step) and step > 0 and math.isfinite(stop_time) and stop_time >= step):
        raise ValueError(f"need step > 0 and stop_time >= step, got step={step!r}, stop_time={stop_time!r}")
    return int(round(stop_time / step))


def _describe(system):
    """An SSP's parameters (component → {variable: value}), connected outputs, the
    ``period`` parameter (SSD value, else the FMU's start) of the components that have one,
    and the layout of the adapters' table (units from the FMUs' model descriptions)."""
    params = {c.name: c.parameters for c in system.components}
    outputs = list(dict.fromkeys((se, sc) for se, sc, _, _ in system.connections))
    periods, variables = {}, {}
    for c in system.components:
        md = read_model_description(str(c.fmu), validate=False)
        variables[c.name] = {v.name: v for v in md.modelVariables}
        start = next((v.start for v in md.modelVariables if v.name == "period" and v.causality == "parameter"), None)
        if start is not None:
            periods[c.name] = float(c.parameters.get("period", start))
    layout = _layout({f"{c}.{v}": unit_of(variables[c][v]) for c, v in outputs})
    return params, outputs, periods, layout


def _layout(units: dict) -> Layout:
    """``time`` then one column per ``component.variable`` (→ its unit), in that order."""
    return Layout((scalar("time", "s"), *(scalar(name, unit) for name, unit in units.items())), "engine table")


def table_layout(ssp) -> Layout:
    """The columns (names, order, units) of every adapter's table for ``ssp``."""
    with contextlib.closing(read_ssp(ssp)) as system:
        return _describe(system)[3]


def _table(layout: Layout, n: int, step: float, columns: dict) -> np.ndarray:
    """The adapters' table; ``columns``: component.variable → its n values."""
    data, _ = layout.build({"time": (np.arange(n) + 1) * step, **columns})
    return data


def run_master(ssp, stop_time: float, step: float) -> np.ndarray:
    """Our :class:`CoSimulation` in the adapters' layout. The master records an output
    without feedthrough before its component steps (fgds_fmu/cosim/master.py), so it runs
    one step more and those columns are shifted by one row."""
    n = _steps(stop_time, step)
    sim = CoSimulation.from_ssp(ssp)
    feedthrough = {f"{c.name}.{v}" for c in sim.components.values() for v in c.feedthrough}
    raw = sim.run((n + 1) * step, step)
    data = raw.data
    layout = _layout({name: raw.units[name] for name in (data.dtype.names or ())[1:]})
    return _table(layout, n, step, {name: data[name][:n] if name in feedthrough else data[name][1:]
                                    for name in (data.dtype.names or ())[1:]})


def run_fmpy_ssp(ssp, stop_time: float, step: float) -> np.ndarray:
    """fmpy 0.3's ``simulate_ssp``: Jacobi, per-value wrapper calls, connectors start at
    0.0, time accumulated by float addition (``fmpy/ssp/simulation.py``). The SSD's parameters go
    in as an SSV ParameterSet named ``component.variable``."""
    with _failures("fmpy"):
        try:
            from fmpy.ssp.simulation import simulate_ssp
            from fmpy.ssp.ssd import Parameter, ParameterSet
        except ImportError as exc:
            raise EngineNotInstalled(f"fmpy: fmpy.ssp is not importable ({exc}); pip install fmpy") from exc
        n = _steps(stop_time, step)
        with contextlib.closing(read_ssp(ssp)) as system:
            params, outputs, _, layout = _describe(system)
        pset = ParameterSet(name="ssd", parameters=[
            Parameter(name=f"{comp}.{var}", value=value) for comp, values in params.items()
            for var, value in values.items()])
        # `while time < stop_time` on an accumulated time: stopping half a step early makes
        # it exactly n steps (with stop_time itself, rounding can add one).
        raw = simulate_ssp(str(ssp), start_time=0.0, stop_time=(n - 0.5) * step, step_size=step,
                           parameter_set=pset)
        if len(raw) != n:
            raise EngineError(f"fmpy: simulate_ssp ran {len(raw)} steps, expected {n}")
        # fmpy's row k is labelled t_k and holds the values after the step from t_k.
        return _table(layout, n, step, {f"{c}.{v}": raw[f"{c}.{v}"] for c, v in outputs})


def run_libcosim(ssp, stop_time: float, step: float) -> np.ndarray:
    """libcosim 0.0.6 (libcosimpy): ``CosimExecution.from_ssp_file`` with a fixed step in
    nanoseconds, a buffered time-series observer on the connected outputs,
    ``simulate_until``. Its fixed-step algorithm steps all slaves on a worker pool, then
    transfers (Jacobi); it applies the SSD's ParameterBindings itself."""
    with _failures("libcosim"):
        try:
            from libcosimpy.CosimEnums import CosimVariableType
            from libcosimpy.CosimExecution import CosimExecution
            from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
            from libcosimpy.CosimObserver import CosimObserver
            from libcosimpy._internal import get_last_error_message
        except ImportError as exc:
            raise EngineNotInstalled(f"libcosim: libcosimpy is not installed ({exc}); "
                                     "pip install libcosimpy==0.0.6") from exc
        n = _steps(stop_time, step)
        with contextlib.closing(read_ssp(ssp)) as system:
            _, outputs, _, layout = _describe(system)
        step_ns = int(round(step * 1e9))
        if abs(step_ns - step * 1e9) > 1e-6 * step * 1e9:
            raise EngineError(f"libcosim: step {step!r} s is not a whole number of nanoseconds")
        log_output_level(CosimLogLevel.WARNING)  # info/debug logging slows stepping 3-4x (docs/design.md §4)
        try:
            execution = CosimExecution.from_ssp_file(str(ssp), step_size=step_ns)
        except AssertionError:
            raise EngineError(f"libcosim: cannot load {ssp}: {get_last_error_message()}") from None
        index = {s.name.decode(): s.index for s in execution.slave_infos()}
        refs = {}
        for comp, var in outputs:
            found = [v.reference for v in execution.slave_variables(index[comp]) if v.name.decode() == var]
            if not found:
                raise EngineError(f"libcosim: {comp} has no variable {var!r}")
            refs[(comp, var)] = found[0]
        observer = CosimObserver.create_time_series(buffer_size=n + 1)
        execution.add_observer(observer)
        for (comp, _var), ref in refs.items():
            observer.start_time_series(index[comp], ref, CosimVariableType.REAL)
        if not execution.simulate_until(n * step_ns):
            raise EngineError(f"libcosim: simulation failed at t = {execution.status().current_time * 1e-9:.9g} s: "
                              f"{get_last_error_message()}")
        columns = {}
        for (comp, var), ref in refs.items():
            # From step 1: libcosimpy trims as many trailing samples as there are step
            # numbers equal to 0, so a read that includes step 0 loses the last sample.
            _, steps, values = observer.time_series_real_samples(index[comp], ref, from_step=1, sample_count=n)
            if list(steps) != list(range(1, n + 1)):
                raise EngineError(f"libcosim: observer returned steps {steps[:1]}..{steps[-1:]} for {comp}.{var}, "
                                  f"expected 1..{n}")
            columns[f"{comp}.{var}"] = values
        return _table(layout, n, step, columns)


def _import_ecospy():
    """ecospy 0.7.2's libecosc.so needs libtbb.so.12 (docs/design.md §4) and loads when
    ecospy is imported. LD_LIBRARY_PATH is read only at process start, so the library from
    the ``tbb`` wheel is loaded globally first; the dynamic loader then resolves
    libecosc's dependency to it by soname."""
    try:
        import ecospy
        return ecospy
    except ImportError as exc:
        raise EngineNotInstalled(f"ecos: ecospy is not installed ({exc}); pip install ecospy==0.7.2 tbb") from exc
    except OSError as exc:
        if "libtbb" not in str(exc):
            raise
        first = exc
    from importlib import metadata

    try:
        lib = next(f for f in metadata.distribution("tbb").files or () if f.name == "libtbb.so.12")
    except (metadata.PackageNotFoundError, StopIteration):
        raise EngineNotInstalled(f"ecos: ecospy cannot load ({first}); pip install tbb") from None
    ctypes.CDLL(str(lib.locate()), mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def run_ecos(ssp, stop_time: float, step: float) -> np.ndarray:
    """ECOS 0.7.2 (ecospy), in-process: ``EcosSimulation(ssp_path=<extracted SSP folder>,
    step_size=...)``, the SSD's parameters set with typed setters (``component::variable``)
    before ``init()``, ``step(n)``, the connected outputs recorded by ECOS's CSV writer. Its fixed-step
    algorithm steps every instance, then transfers all connections (Jacobi).

    ECOS 0.7.2 discards the status of doStep, set and get (``fmi_model_instance::step``):
    an FMU that refuses a step does not stop it. The one refusal known here, a controller
    stepped at other than its ``period``, is therefore checked before the run. Its CSV
    writer formats values with ``std::to_string``: the results are rounded to 6 decimals
    in their SI unit."""
    with _failures("ecos"):
        ecospy = _import_ecospy()
        n = _steps(stop_time, step)
        # ECOS runs from the extracted directory: given the .ssp file, it unzips it into a
        # /tmp/ecos_ssp_* folder that it never removes.
        with contextlib.closing(read_ssp(ssp)) as system:
            params, outputs, periods, layout = _describe(system)
            for comp, period in periods.items():
                if not math.isclose(period, step, rel_tol=1e-9):
                    raise EngineError(f"ecos: {comp} steps only at its period {period!r} s, not {step!r} s; ECOS "
                                      "ignores doStep's status, so the refused steps would go unnoticed")
            ecospy.EcosLib.set_log_level("warn")
            sim = ecospy.EcosSimulation(step_size=step, ssp_path=str(system.workdir))
            try:
                setters = {bool: sim.set_bool, int: sim.set_integer, float: sim.set_real, str: sim.set_string}
                for comp, values in params.items():
                    for var, value in values.items():
                        setters[type(value)](f"{comp}::{var}", value)
                csv = system.workdir / "ecos_outputs.csv"
                sim.add_csv_writer(str(csv), identifiers=[f"{c}::{v}" for c, v in outputs])
                if not sim.init():
                    raise EngineError(f"ecos: init failed: {ecospy.EcosLib.get_last_error()}")
                t_end = sim.step(n)
                if not math.isclose(t_end, n * step, rel_tol=1e-9):
                    raise EngineError(f"ecos: stopped at t = {t_end!r} s, expected {n * step!r} s: "
                                      f"{ecospy.EcosLib.get_last_error()}")
                sim.terminate()  # flushes and closes the CSV file
                with open(csv) as fh:
                    header = [h.strip() for h in fh.readline().split(",")]
                    table = np.loadtxt(fh, delimiter=",", ndmin=2)
            finally:
                sim.free()
        if len(table) != n + 1:  # the first row is written after init
            raise EngineError(f"ecos: CSV has {len(table)} rows, expected {n + 1}")
        col = {name.removesuffix("[REAL]"): i for i, name in enumerate(header)}
        return _table(layout, n, step, {f"{c}.{v}": table[1:, col[f"{c}::{v}"]] for c, v in outputs})


#: engine name → adapter ``(ssp, stop_time, step) -> structured array``
ENGINES = {"fmpy": run_fmpy_ssp, "libcosim": run_libcosim, "ecos": run_ecos}
