"""The source part of PSMPlant.fmu rebuilds with ``fmpy compile`` (cmake + the FMU's
<SourceFiles>), as on a platform we ship no binary for, and simulates the same."""
from __future__ import annotations

import math
import os
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract
from fmpy.build import build_platform_binary
from fmpy.fmi2 import FMU2Slave


def _trajectory(md, unzipdir: str, steps: int = 2000) -> np.ndarray:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PSMPlant", instanceName="compiled")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["disturbance_amplitude"]], [1.0])
    s.exitInitializationMode()
    outs = [vr[n] for n in ("q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]", "E_mech")]
    rows = []
    for k in range(steps):
        t = k * 1e-3
        s.setReal([vr["tau[2]"], vr["tau[3]"]], [math.sin(5 * t), 12 * math.cos(t)])
        s.doStep(t, 1e-3)
        rows.append(s.getReal(outs))
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def test_fmpy_compile_rebuilds_a_working_binary(plant_fmu, model_description, unzipdir, tmp_path, monkeypatch):
    # cmake comes with fmpy as a pip dependency, next to this interpreter.
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not available (it is a pip dependency of fmpy: pip install cmake)")
    source_only = tmp_path / "PSMPlant-sources.fmu"
    with zipfile.ZipFile(plant_fmu) as zin, zipfile.ZipFile(source_only, "w") as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/"):
                zout.writestr(info, zin.read(info))
    rebuilt_dir = extract(str(source_only), unzipdir=str(tmp_path / "rebuilt"))
    (tmp_path / "build").mkdir()
    build_platform_binary(rebuilt_dir, build_dir=tmp_path / "build")
    assert (Path(rebuilt_dir) / "binaries" / "linux64" / "PSMPlant.so").is_file()
    np.testing.assert_allclose(_trajectory(model_description, rebuilt_dir),
                               _trajectory(model_description, unzipdir), rtol=1e-12, atol=1e-15)
