"""One units table (fgds_fmu/units.py): every unit the FMUs, the results and the text use
comes from it, spelled the FMI/Modelica way in files and with its symbol in text."""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from fgds_fmu import units
from fgds_fmu.units import UNITS

FMUS = Path(__file__).resolve().parents[1] / "fmus"


def test_every_unit_of_every_shipped_fmu_is_in_the_table_with_its_exponents():
    for path in sorted(FMUS.glob("*.fmu")):
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        defined = {u.get("name"): {k: int(v) for k, v in u.find("BaseUnit").attrib.items()}
                   for u in root.iter("Unit")}
        used = {r.get("unit") for r in root.iter("Real") if r.get("unit")}
        assert used <= set(defined), path.name
        for name, base in defined.items():
            assert UNITS[name].base == base, f"{path.name}: {name}"


def test_results_use_the_fmi_spelling_and_text_the_symbol():
    from fgds_fmu.model.kinematics import EFFORT_UNITS
    from fgds_fmu.sim import BASE_FIELDS

    for name, unit in BASE_FIELDS:
        assert unit in UNITS, name
    assert dict(BASE_FIELDS)["tau[1]"] == "N.m" and EFFORT_UNITS == ("N·m", "N·m", "N")
    assert units.symbol("kg.m2") == "kg·m²"


def test_the_fmu_unit_definitions_are_the_table():
    from fgds_fmu.fmu.units import UNIT_DEFINITIONS

    assert UNIT_DEFINITIONS == {n: u.base for n, u in UNITS.items()}


def test_a_symbol_is_the_name_with_the_text_operators():
    for name, unit in UNITS.items():
        plain = unit.symbol.replace("·", ".").replace("²", "2")
        assert plain == name, name
