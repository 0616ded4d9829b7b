"""Build the pythonfmu controller FMUs, one per law of fgds_fmu.control.registry (FGDSController.fmu, ...).

Each FMU gets its own script module (``fgds_controller_fmu``, ...) holding a one-line
subclass of :class:`.controller_slave.ControllerSlave`, so several controller FMUs load in
one process (pythonfmu imports the script by module name: two FMUs with the same module
name collide, NTNU-IHB/PythonFMU issue #228). The law itself is not copied: the FMU's resources carry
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

from ..control.registry import REGISTRY
from .build import write_deterministic_zip
from .metadata import icon_png

PACKAGE = Path(__file__).resolve().parents[1]  # .../fgds_fmu
#: What the controller FMU needs from the package (files or folders, relative to it).
BUNDLED = ("__init__.py", "control", "model", "fmu/__init__.py", "fmu/controller_slave.py", "fmu/sampling.py",
            "fmu/units.py", "units.py")
#: law → model identifier of its pythonfmu FMU, from the registry
MODEL_NAMES = {law.name: law.fmu_model for law in REGISTRY.values()}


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


def _documentation(model_description: bytes, law: str) -> bytes:
    """documentation/index.html: the description (with the sampling semantics) and every
    variable of the built model description, parameters included."""
    import xml.etree.ElementTree as ET

    from .metadata import documentation_html

    root = ET.fromstring(model_description)
    rows = []
    for sv in root.iterfind("ModelVariables/*"):
        real = sv.find("Real")
        assert real is not None  # the controller FMU's variables are all Real
        rows.append((sv.get("name"), sv.get("causality", "local"), sv.get("variability", "continuous"),
                     real.get("unit", ""), real.get("start", ""), sv.get("description", "")))
    return documentation_html(
        MODEL_NAMES[law], root.get("description", ""), rows,
        "<p>Needs a Python host (fmpy, ECOS, libcosimpy) with numpy and pin (pinocchio) installed; "
        "non-Python hosts: see the fgds-fmu README, section 'Loading the FMUs'.</p>\n")


def build_controller_fmu(law: str, out_dir) -> Path:
    """Build the controller FMU of ``law`` (a name of the registry) into ``out_dir``."""
    try:
        model = MODEL_NAMES[law]
    except KeyError:
        raise ValueError(f"unknown controller law {law!r}; choose one of {', '.join(MODEL_NAMES)}") from None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="fgds_ctlfmu_") as tmp_name:
        tmp = Path(tmp_name)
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
            script, dest=tmp / "out", project_files=[package], needsExecutionTool=True,
            canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        with zipfile.ZipFile(raw) as z:
            files = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
        # FMI 2.0.4 §2.3: the documentation entry point and the icon, in the FMU's root.
        files["documentation/index.html"] = _documentation(files["modelDescription.xml"], law)
        files["model.png"] = icon_png("controller")
        target = out_dir / f"{model}.fmu"
        write_deterministic_zip(files, target)
    return target
