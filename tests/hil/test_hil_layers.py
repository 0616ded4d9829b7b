"""The HIL package's layers import only downwards: wire < io_config < transport < links <
devices < runners (fgds_fmu/hil/__init__.py). Function-level imports count too."""
from __future__ import annotations

import ast
from pathlib import Path

import fgds_fmu.hil

HIL = Path(fgds_fmu.hil.__file__).parent

#: layer of each part of the package (a sub-package or a flat module), lowest first
LAYERS = {
    "wire": 0,
    "io_config": 1, "sawrobotio_config": 1,
    "transport": 2,
    "links": 3,
    "plants": 4, "amplifier": 4, "adapter": 4,
    "timing": 4,         # statistics the devices keep (no I/O)
    "loop": 5, "session": 5, "cli": 5,
}


def _part(module: str) -> str | None:
    """The HIL part of a dotted module name (fgds_fmu.hil.X...), else None."""
    parts = module.split(".")
    if parts[:2] != ["fgds_fmu", "hil"] or len(parts) < 3:
        return None
    return parts[2]


def _imports(path: Path) -> list[str]:
    """Absolute names of every module ``path`` imports, relative imports resolved."""
    package = ["fgds_fmu", "hil", *path.relative_to(HIL).parts[:-1]]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            out.append(module)
            out += [f"{module}.{alias.name}" for alias in node.names]
    return out


def _modules():
    return [p for p in sorted(HIL.rglob("*.py")) if p != HIL / "__init__.py"]


def test_every_part_of_the_package_has_a_layer():
    parts = {p.relative_to(HIL).parts[0].removesuffix(".py") for p in _modules()}
    assert parts == set(LAYERS)


def test_no_module_imports_a_layer_above_its_own():
    wrong = []
    for path in _modules():
        own = path.relative_to(HIL).parts[0].removesuffix(".py")
        for name in _imports(path):
            part = _part(name)
            if part in LAYERS and part != own and LAYERS[part] > LAYERS[own]:
                wrong.append(f"{path.relative_to(HIL)} imports {name}")
    assert not wrong, "\n".join(wrong)


def test_the_wire_layer_imports_nothing_of_the_package_but_itself():
    wrong = []
    for path in sorted((HIL / "wire").glob("*.py")):
        for name in _imports(path):
            if name.startswith("fgds_fmu.") and not name.startswith("fgds_fmu.hil.wire") \
                    and name not in ("fgds_fmu.hil", "fgds_fmu.hil.INTERFACES_DIR"):
                wrong.append(f"wire/{path.name} imports {name}")
    assert not wrong, "\n".join(wrong)

