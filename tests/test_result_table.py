"""One result builder (fgds_fmu/result_table.py): the Python loop, the FMU closed loop, the HIL
loop and the engine tables build their columns there, by name, with units from the units
table; a missing, extra or misshapen column is an error naming it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.control.registry import REGISTRY
from fgds_fmu.model.plant import PlantParams, PSMPlant
from fgds_fmu.result_table import CLOSED_LOOP, DIAGNOSTICS, ColumnError, Layout, closed_loop, joint, scalar
from fgds_fmu.sim import simulate
from fgds_fmu.trajectory import SinusoidTrajectory

FMUS = Path(__file__).resolve().parents[1] / "fmus"
DURATION, PERIOD = 0.01, 1e-3  # s: ten rows, enough to fix the columns


def fields(result) -> list[tuple[str, str]]:
    """(name, unit) of every column of a SimResult, in order."""
    return [(n, result.units[n]) for n in result.data.dtype.names]


@pytest.mark.parametrize("law", sorted(REGISTRY))
def test_python_fmu_and_hil_loops_give_the_same_columns(law):
    from fgds_fmu.cosim.closed_loop import simulate_fmu
    from fgds_fmu.hil.loop import HIL_RESULT
    from fgds_fmu.hil.session import open_session

    python = simulate(make_controller(law), PSMPlant(PlantParams()), SinusoidTrajectory(), DURATION, PERIOD)
    fmu = simulate_fmu(law, duration=DURATION, period=PERIOD)
    with open_session("virtual", controller=law, plant="python") as s:
        hil = s.run(DURATION).result
    base = list(CLOSED_LOOP.fields)
    for result in (python, fmu, hil):
        assert fields(result)[:len(base)] == base
        assert len(result.data) == round(DURATION / PERIOD)
    # The controller FMUs output the registry's diagnostics (and the FMU loop adds FGDS's
    # zeta); the Python controllers report more (x2f, PID's saturated and enabled).
    fmu_diagnostics = {*REGISTRY[law].diagnostics, "zeta"}
    python_only = {f for name, c in DIAGNOSTICS.items() if name not in fmu_diagnostics for f, _ in c.fields}
    assert fields(fmu) == [f for f in fields(python) if f[0] not in python_only]
    assert fields(hil) == list(HIL_RESULT.fields)


def test_the_per_joint_units_come_from_the_units_table():
    units = closed_loop(["S1", "S2", "zeta"]).units
    assert [units[f"S1[{i}]"] for i in (1, 2, 3)] == ["rad", "rad", "m"]
    assert [units[f"S2[{i}]"] for i in (1, 2, 3)] == ["rad/s", "rad/s", "m/s"]
    assert units["tau[3]"] == "N" and units["qdd_ref[3]"] == "m/s2" and units["zeta"] == "1/s"


def test_the_engine_tables_have_the_masters_columns_and_units():
    from fgds_fmu.cosim.engines import run_master, table_layout
    from fgds_fmu.cosim.master import CoSimulation

    ssp = FMUS / "PSM_CTM.ssp"
    layout = table_layout(ssp)
    assert run_master(ssp, 2 * PERIOD, PERIOD).dtype.names == tuple(n for n, _ in layout.fields)
    raw = CoSimulation.from_ssp(ssp).run(PERIOD, PERIOD)
    assert layout.units == {n: raw.units[n] for n in raw.data.dtype.names}
    assert layout.units["controller.tau[3]"] == "N"


def _values(layout: Layout, n: int = 2) -> dict:
    return {c.name: np.zeros((n, 3) if c.per_joint else n) for c in layout.columns}


def test_the_builder_names_columns_and_keeps_their_order():
    layout = closed_loop(["zeta", "K1"])  # recorded in DIAGNOSTICS order, not the order given
    values = _values(layout)
    values["q"] = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    data, units = layout.build(dict(reversed(values.items())))
    assert data.dtype.names[-4:] == ("K1[1]", "K1[2]", "K1[3]", "zeta")
    assert data["q[2]"].tolist() == [2.0, 5.0] and data["q[3]"].tolist() == [3.0, 6.0]
    assert list(units) == list(data.dtype.names)


def test_a_missing_or_extra_column_is_an_error_naming_it():
    values = _values(CLOSED_LOOP)
    del values["x_tip_ref"]
    with pytest.raises(ColumnError, match=r"^closed-loop result: missing column\(s\) x_tip_ref$"):
        CLOSED_LOOP.build(values)
    values = _values(CLOSED_LOOP) | {"K1": np.zeros((2, 3))}
    with pytest.raises(ColumnError, match=r"unexpected column\(s\) K1"):
        CLOSED_LOOP.build(values)


def test_a_misshapen_column_is_an_error():
    values = _values(CLOSED_LOOP) | {"tau": np.zeros(2)}
    with pytest.raises(ColumnError, match=r"column 'tau' has shape \(2,\), expected \(2, 3\)"):
        CLOSED_LOOP.build(values)
    values = _values(CLOSED_LOOP) | {"E_mech": np.zeros(3)}  # a row more than the time column
    with pytest.raises(ColumnError, match="'E_mech'"):
        CLOSED_LOOP.build(values)


def test_an_empty_run_builds_an_empty_table():
    data, _ = CLOSED_LOOP.build({c.name: [] for c in CLOSED_LOOP.columns})
    assert len(data) == 0 and data.dtype.names == tuple(n for n, _ in CLOSED_LOOP.fields)


def test_units_outside_the_table_unknown_diagnostics_and_duplicates_are_errors():
    with pytest.raises(ColumnError, match=r"'rad\|m' not in the units table"):
        joint("S1", "rad|m")
    with pytest.raises(ColumnError, match="diagnostic.*x9 have no entry"):
        closed_loop(["K1", "x9"])
    with pytest.raises(ColumnError, match="time appear twice"):
        CLOSED_LOOP + [scalar("time", "s")]


def test_an_engine_table_without_a_connected_output_is_an_error():
    from fgds_fmu.cosim.engines import _table, table_layout

    layout = table_layout(FMUS / "PSM_CTM.ssp")
    columns = {n: np.zeros(2) for n, _ in layout.fields[1:]}
    del columns["plant.q[1]"]
    with pytest.raises(ColumnError, match=r"^engine table: missing column\(s\) plant.q\[1\]$"):
        _table(layout, 2, PERIOD, columns)
