"""The one table of physical units: per unit its FMI/Modelica name, its symbol in text, and
its SI base-unit exponents (with rad, as FMI 2.0 §2.2.2 ``BaseUnit`` allows).

FMI model descriptions, Modelica (modelica/PSM.mo), result files and the C sources spell a
unit the Modelica way ("N.m", "kg.m2", Modelica Language Specification 3.x §19.1 unit
expressions); printed text uses the symbol ("N·m"). Imports nothing, so every layer
(model and control at the bottom included) can use it.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Unit:
    name: str  #: FMI/Modelica spelling, e.g. "N.m"
    symbol: str  #: for text, e.g. "N·m"
    base: dict[str, int] = field(default_factory=dict)  #: SI base-unit exponents (kg, m, s, rad)


#: FMI name → Unit. The exponent order of each entry is the attribute order of its
#: <BaseUnit> in the model descriptions (kept, so they regenerate byte for byte).
UNITS: dict[str, Unit] = {u.name: u for u in (
    Unit("s", "s", {"s": 1}),
    Unit("1/s", "1/s", {"s": -1}),
    Unit("1/s2", "1/s²", {"s": -2}),
    Unit("m", "m", {"m": 1}),
    Unit("m/s", "m/s", {"m": 1, "s": -1}),
    Unit("m/s2", "m/s²", {"m": 1, "s": -2}),
    Unit("rad", "rad", {"rad": 1}),
    Unit("rad/s", "rad/s", {"rad": 1, "s": -1}),
    Unit("rad/s2", "rad/s²", {"rad": 1, "s": -2}),
    Unit("N", "N", {"kg": 1, "m": 1, "s": -2}),
    Unit("N.m", "N·m", {"kg": 1, "m": 2, "s": -2}),
    Unit("N/m", "N/m", {"kg": 1, "s": -2}),
    Unit("N.m/rad", "N·m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1}),
    Unit("N.s/m", "N·s/m", {"kg": 1, "s": -1}),
    Unit("N.m.s/rad", "N·m·s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}),
    Unit("N/(m.s)", "N/(m·s)", {"kg": 1, "s": -3}),
    Unit("N.m/(rad.s)", "N·m/(rad·s)", {"kg": 1, "m": 2, "s": -3, "rad": -1}),
    Unit("J", "J", {"kg": 1, "m": 2, "s": -2}),
    Unit("kg", "kg", {"kg": 1}),
    Unit("kg.m2", "kg·m²", {"kg": 1, "m": 2}),
)}


def symbol(name: str) -> str:
    """The text symbol of an FMI unit name ("N.m" → "N·m"); KeyError for one not in the table."""
    return UNITS[name].symbol


#: Per-joint units (yaw, pitch, insertion), FMI/Modelica spelling.
JOINT = ("rad", "rad", "m")
JOINT_RATE = ("rad/s", "rad/s", "m/s")
JOINT_ACC = ("rad/s2", "rad/s2", "m/s2")
EFFORT = ("N.m", "N.m", "N")
#: The same for text.
EFFORT_TEXT = tuple(symbol(u) for u in EFFORT)
