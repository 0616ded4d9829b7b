"""FMI 2.0 unit definitions (§2.2.2) of the units our FMUs use, from the one units table
(:mod:`fgds_fmu.units`)."""
from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from ..units import UNITS

#: unit name → exponents of the SI base units (and rad), FMI 2.0 §2.2.2 BaseUnit.
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {name: unit.base for name, unit in UNITS.items()}


def add_unit_definitions(root: Element, units: set[str]) -> None:
    """Insert <UnitDefinitions> for ``units`` right after <CoSimulation>/<ModelExchange>,
    where the FMI 2.0 schema wants it. KeyError for a unit not in the table."""
    node = Element("UnitDefinitions")
    for name in sorted(units):
        unit = SubElement(node, "Unit", {"name": name})
        SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNIT_DEFINITIONS[name].items()})
    tags = [child.tag for child in root]
    pos = max((i for i, t in enumerate(tags) if t in ("ModelExchange", "CoSimulation")), default=-1) + 1
    root.insert(pos, node)
