"""FMI 2.0 unit definitions (SI base-unit exponents) for the units our FMUs use."""
from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

#: unit name → exponents of the SI base units (and rad), FMI 2.0 §2.2.2 BaseUnit.
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N/(m.s)": {"kg": 1, "s": -3},
    "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
    "J": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
}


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
