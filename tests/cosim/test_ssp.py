"""The SSP files' machine-readable communication step: OMSimulator's FixedStepMaster
annotation, placed and namespaced as OMSimulator exports it (fgds_fmu/cosim/ssp.py), in
files fmpy's SSD schema accepts; the engines loading them are tests/cosim/test_engines.py."""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree.ElementTree import fromstring

import pytest
from fmpy.ssp.ssd import read_ssd

from fgds_fmu.cosim.release import STEP, SYSTEMS
from fgds_fmu.cosim.ssp import NS, SspComponent, read_ssp, write_ssp

FMUS = Path(__file__).resolve().parents[2] / "fmus"
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"


def _ssd(path) -> bytes:
    with zipfile.ZipFile(path) as z:
        return z.read("SystemStructure.ssd")


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_the_step_is_omsimulators_fixed_step_master_annotation_on_the_system(name):
    root = fromstring(_ssd(FMUS / name))
    system = root.find("ssd:System", NS)
    last = list(system)[-1]  # TSystem's Annotations come after Elements and Connections
    assert last.tag == f"{{{NS['ssd']}}}Annotations"
    (note,) = last.findall("ssc:Annotation", NS)
    assert note.get("type") == "org.openmodelica"
    (master,) = note.findall(f"{{{OMS}}}Annotations/{{{OMS}}}SimulationInformation/{{{OMS}}}FixedStepMaster")
    assert master.attrib == {"description": "oms-ma", "stepSize": repr(STEP)}
    assert b'xmlns:oms="' + OMS.encode() + b'"' in _ssd(FMUS / name)
    assert root.find("ssd:DefaultExperiment", NS).get("stopTime") == "10.0"


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_fmpy_validates_the_ssd_against_the_ssp_schema(name):
    ssd = read_ssd(str(FMUS / name), validate=True)  # raises on a schema violation
    assert [c.name for c in ssd.system.elements] == ["trajectory", "controller", "plant"]


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_read_ssp_reads_the_step_back(name):
    system = read_ssp(FMUS / name)
    system.close()
    assert system.step == STEP and system.stop_time == 10.0


def test_the_step_written_is_the_step_given(tmp_path):
    fmu = FMUS / "Trajectory.fmu"
    path = write_ssp(tmp_path / "t.ssp", "t", [SspComponent("trajectory", fmu)], [], stop_time=2.0, step=2.5e-4)
    system = read_ssp(path)
    system.close()
    assert system.step == 2.5e-4
    read_ssd(str(path), validate=True)
