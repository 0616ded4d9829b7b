"""Build the pythonfmu controller FMUs (FGDSController.fmu, CTMController.fmu, PIDController.fmu).

Each FMU gets its own script module (``fgds_controller_fmu``, ...) holding a one-line
subclass of :class:`.controller_slave.ControllerSlave`, so several controller FMUs load in
one process (pythonfmu imports the script by module name: two FMUs with the same module
name collide, fmi_tooling.md §1.4). The law itself is not copied: the FMU's resources carry
the ``fgds_fmu`` modules it needs (control, model and this wrapper), the same files the
pure-Python loop runs. The zip is rewritten deterministically (sorted entries, fixed
timestamps), so the same sources give the same bytes and a test can tell a stale FMU.

The generated subclass defines ``__init__`` (calling ``super()``) although it adds
nothing: with pythonfmu 0.7.0, a slave class whose body has no method of its own, all of
them inherited from a class in another module, is lost after the second
instantiate/free cycle in a process ("module has no attribute 'FGDSController'", then a
segmentation fault); a method in the class body (its ``__class__`` cell) avoids it.
``tests/fmu/test_controller_fmu.py`` runs 1000 such cycles.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

# Imported here, at import time: a pythonfmu FMU instantiated in this process puts its
# resources/ (with a copy of pythonfmu's .py files but no binaries) first on sys.path,
# and a later first import of pythonfmu would pick that copy up.
from pythonfmu.builder import FmuBuilder

from .build import write_deterministic_zip

PACKAGE = Path(__file__).resolve().parents[1]  # .../fgds_fmu
#: What the controller FMU needs from the package (files or folders, relative to it).
BUNDLED = ("__init__.py", "control", "model", "fmu/__init__.py", "fmu/controller_slave.py", "fmu/units.py")
MODEL_NAMES = {"fgds": "FGDSController", "ctm": "CTMController", "pid": "PIDController"}


def _stage_package(dest: Path) -> Path:
    root = dest / "fgds_fmu"
    for rel in BUNDLED:
        src = PACKAGE / rel
        out = root / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, out, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(src, out)
    return root


def _documentation(dest: Path, law: str) -> Path:
    from .controller_slave import DESCRIPTIONS, INPUTS, OUTPUTS, OUTPUTS_OF

    doc = dest / "documentation"
    doc.mkdir()
    rows = "".join(f"<tr><td>{n}[1..3]</td><td>input</td><td>{', '.join(u)}</td><td>{t}</td></tr>"
                   for n, (u, t) in INPUTS.items())
    rows += "".join(f"<tr><td>{n}[1..3]</td><td>output</td><td>{', '.join(OUTPUTS[n][0])}</td>"
                    f"<td>{OUTPUTS[n][1]}</td></tr>" for n in OUTPUTS_OF[law])
    (doc / "index.html").write_text(
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{MODEL_NAMES[law]}</title></head><body>"
        f"<h1>{MODEL_NAMES[law]}</h1><p>{DESCRIPTIONS[law]}</p>"
        "<p>Needs a Python host (fmpy, ECOS, libcosimpy) with numpy and pin (pinocchio) installed; "
        "non-Python hosts: see the fgds-fmu README, section 'Loading the FMUs'.</p>"
        f"<table border='1'><tr><th>variable</th><th>causality</th><th>unit</th><th>meaning</th></tr>{rows}</table>"
        "<p>Parameters: see modelDescription.xml (all fixed, with units and start values).</p></body></html>\n")
    return doc


def build_controller_fmu(law: str, out_dir) -> Path:
    """Build the controller FMU of ``law`` ('fgds', 'ctm', 'pid') into ``out_dir``."""
    try:
        model = MODEL_NAMES[law]
    except KeyError:
        raise ValueError(f"unknown controller law {law!r}; choose one of {', '.join(MODEL_NAMES)}") from None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="fgds_ctlfmu_") as tmp:
        tmp = Path(tmp)
        script_dir = tmp / "script"
        script_dir.mkdir()
        script = script_dir / f"{law}_controller_fmu.py"
        script.write_text(
            f'"""pythonfmu entry point of {model}: the law lives in fgds_fmu.control."""\n'
            "from fgds_fmu.fmu.controller_slave import ControllerSlave\n\n\n"
            f"class {model}(ControllerSlave):\n    law = \"{law}\"\n\n"
            "    def __init__(self, **kwargs):\n        super().__init__(**kwargs)\n")
        package = _stage_package(tmp / "pkg")
        raw = FmuBuilder.build_FMU(
            script, dest=tmp / "out", project_files=[package], documentation_folder=_documentation(tmp, law),
            needsExecutionTool=True, canHandleVariableCommunicationStepSize=False,
            canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        with zipfile.ZipFile(raw) as z:
            files = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
        target = out_dir / f"{model}.fmu"
        write_deterministic_zip(files, target)
    return target
