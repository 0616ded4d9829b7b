"""The PSM plant behind the emulated amplifier: the Python reference or the native FMU.

Both backends hold the state (q, q̇), advance it under an effort held over a step and can
be put into a given state (what a holding brake does). Same physics: the FMU is the C
twin of :class:`fgds_fmu.model.plant.PSMPlant` (~1-3 µs per 1 ms step against ~110 µs).
"""
from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

from ..resources import fmu_dir

FMU_PATH = fmu_dir() / "PSMPlant.fmu"
PLANT_KINDS = ("python", "fmu")


class PythonPlant:
    """:class:`~fgds_fmu.model.plant.PSMPlant` with its state kept here."""

    def __init__(self, params, q0, qd0) -> None:
        from ..model.plant import PSMPlant

        self._plant = PSMPlant(params)
        self.q = [float(v) for v in q0]
        self.qd = [float(v) for v in qd0]

    def step(self, tau, t: float, dt: float) -> list[float]:
        """Advance over [t, t + dt] under ``tau`` (N·m, N·m, N); returns the effort applied."""
        q, qd, applied = self._plant.step(self.q, self.qd, tau, t, dt)
        self.q, self.qd = q.tolist(), qd.tolist()
        return applied.tolist()

    def set_state(self, q, qd, t: float) -> None:
        self.q, self.qd = [float(v) for v in q], [float(v) for v in qd]

    def close(self) -> None:
        """Nothing to release."""


_FMI2_WARNING = 1


class FmuPlant:
    """``fmus/PSMPlant.fmu``: set-up through fmpy, steps through the library's own
    ctypes functions with preallocated buffers (fmpy's checking wrappers cost ~8 µs a step).
    """

    def __init__(self, params, q0, qd0, path: str | Path | None = None) -> None:
        from fmpy import extract, read_model_description

        from ..fmu.instance import CoSimError, check_binary, library_path, open_slave
        from ..fmu.start_values import plant_parameters

        path = Path(path) if path is not None else FMU_PATH
        if not path.is_file():
            raise ValueError(f"no plant FMU at {path}: run 'python tools/build_fmus.py'")
        md = read_model_description(str(path), validate=False)
        self._unzipdir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="fgds_hil_plant_"))
        self.log: list = []
        try:
            # A damaged binary gets a one-line error here instead of taking the process down.
            check_binary(library_path(self._unzipdir, md.coSimulation.modelIdentifier),
                         path.name)
            self._slave = open_slave(md, self._unzipdir, "hil_plant", self.log)
        except CoSimError as exc:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise ValueError(str(exc)) from None
        except Exception:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise
        self._variables = {v.name: v for v in md.modelVariables}
        self._start = plant_parameters(params, q0, qd0)
        vr = lambda names: (ctypes.c_uint32 * len(names))(  # noqa: E731
            *[self._variables[n].valueReference for n in names])
        self._vr_tau = vr(["tau[1]", "tau[2]", "tau[3]"])
        self._vr_out = vr(["q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]",
                           "tau_applied[1]", "tau_applied[2]", "tau_applied[3]"])
        self._tau = (ctypes.c_double * 3)()
        self._out = (ctypes.c_double * 9)()
        dll = self._slave.dll
        self._set_real, self._do_step, self._get_real = (dll.fmi2SetReal, dll.fmi2DoStep,
                                                          dll.fmi2GetReal)
        self._initialize(0.0, self._start)

    def _initialize(self, t: float, values: dict) -> None:
        from ..fmu.instance import set_start_values

        slave = self._slave
        slave.setupExperiment(startTime=t)
        set_start_values(slave, self._variables, values)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        self._read()

    def _check(self, status: int, call: str) -> None:
        if status > _FMI2_WARNING:
            messages = "; ".join(m for _, _, m in self.log[-3:]) or "no message logged"
            raise RuntimeError(f"PSMPlant.fmu: {call} failed ({messages})")

    def _read(self) -> None:
        out = self._out
        self._check(self._get_real(self._slave.component, self._vr_out, 9, out), "fmi2GetReal")
        self.q, self.qd = [out[0], out[1], out[2]], [out[3], out[4], out[5]]

    def step(self, tau, t: float, dt: float) -> list[float]:
        """Advance over [t, t + dt] under ``tau``; returns the effort applied."""
        component, buf = self._slave.component, self._tau
        buf[0], buf[1], buf[2] = tau
        self._check(self._set_real(component, self._vr_tau, 3, buf), "fmi2SetReal")
        self._check(self._do_step(component, t, dt, 1), f"fmi2DoStep at t = {t:.9g} s")
        self._read()
        return [self._out[6], self._out[7], self._out[8]]

    def set_state(self, q, qd, t: float) -> None:
        """Restart the FMU from (q, q̇) at t: fmi2Reset, then the start values again."""
        values = dict(self._start)
        for i in range(3):
            values[f"q0[{i + 1}]"], values[f"qd0[{i + 1}]"] = float(q[i]), float(qd[i])
        self._slave.reset()
        self._initialize(t, values)

    def close(self) -> None:
        from ..fmu.instance import close_slave

        try:
            close_slave(self._slave)
        finally:
            shutil.rmtree(self._unzipdir, ignore_errors=True)


def make_plant(kind: str, params, q0, qd0):
    """A plant backend by name: "python" or "fmu"."""
    if kind == "python":
        return PythonPlant(params, q0, qd0)
    if kind == "fmu":
        return FmuPlant(params, q0, qd0)
    raise ValueError(f"unknown plant {kind!r}; choose one of {', '.join(PLANT_KINDS)}")
