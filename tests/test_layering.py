"""Data flows one way: model/control at the bottom, the FMU layer above them, cosim and hil
(siblings) above that, the command line on top. Every import of every module is checked,
including the ones inside functions (lazy imports), which a plain import at start-up would
not catch."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fgds_fmu"

#: package (or module) → what it must not import (module names; a prefix covers submodules).
FORBIDDEN = {
    "fgds_fmu.model": ("fgds_fmu.control", "fgds_fmu.fmu", "fgds_fmu.cosim", "fgds_fmu.hil", "fgds_fmu.sweep",
                       "fgds_fmu.cli"),
    "fgds_fmu.control": ("fgds_fmu.fmu", "fgds_fmu.cosim", "fgds_fmu.hil", "fgds_fmu.sweep", "fgds_fmu.cli"),
    "fgds_fmu.fmu": ("fgds_fmu.cosim", "fgds_fmu.hil", "fgds_fmu.sweep", "fgds_fmu.cli"),
    "fgds_fmu.hil": ("fgds_fmu.cosim", "fgds_fmu.sweep", "fgds_fmu.cli"),
    "fgds_fmu.cosim": ("fgds_fmu.hil", "fgds_fmu.sweep", "fgds_fmu.cli"),
    "fgds_fmu.sweep": ("fgds_fmu.hil", "fgds_fmu.cli"),
}
#: Bottom modules every layer may import: of the package, at most the units table.
BOTTOM = {"fgds_fmu.units": (), "fgds_fmu.result_table": ("fgds_fmu.units",)}
#: Nothing but the top imports the top.
TOP = "fgds_fmu.cli"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every fgds_fmu module ``source`` imports, anywhere in it. ``from X import y`` counts
    as importing X and X.y (y may be a submodule)."""
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names)
    return {m for m in found if m == "fgds_fmu" or m.startswith("fgds_fmu.")}


def _covers(prefix: str, module: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def violations() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = module_name(path)
        imports = imported_modules(path.read_text(encoding="utf-8"), module, path.name == "__init__.py")
        for layer, forbidden in FORBIDDEN.items():
            if _covers(layer, module):
                bad += [f"{module} imports {m}" for m in sorted(imports)
                        if any(_covers(f, m) for f in forbidden)]
        if module != TOP:
            bad += [f"{module} imports {m}" for m in sorted(imports) if _covers(TOP, m)]
    return sorted(set(bad))


def test_no_module_imports_a_layer_above_it():
    assert violations() == []


@pytest.mark.parametrize("module, allowed", sorted(BOTTOM.items()))
def test_the_bottom_modules_import_nothing_above_them(module, allowed):
    path = PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")
    imports = imported_modules(path.read_text(encoding="utf-8"), module)
    # ``from .units import JOINT`` also counts as importing fgds_fmu.units.JOINT.
    assert [m for m in sorted(imports) if not any(_covers(a, m) for a in allowed)] == []


@pytest.mark.parametrize("source, module, expected", [
    ("def f():\n    from ..cosim.master import CoSimulation\n", "fgds_fmu.hil.plants", "fgds_fmu.cosim.master"),
    ("from . import cli\n", "fgds_fmu", "fgds_fmu.cli"),
    ("import fgds_fmu.sweep.run as r\n", "fgds_fmu.model.plant", "fgds_fmu.sweep.run"),
    ("from .. import fmu\n", "fgds_fmu.control.pid", "fgds_fmu.fmu"),
])
def test_the_check_sees_lazy_relative_and_absolute_imports(source, module, expected):
    assert expected in imported_modules(source, module, is_package=module == "fgds_fmu")


def test_the_package_is_found():
    names = {module_name(p) for p in PACKAGE.rglob("*.py")}
    assert {"fgds_fmu.cli", "fgds_fmu.fmu.instance", "fgds_fmu.hil.plants", "fgds_fmu.model.plant"} <= names
