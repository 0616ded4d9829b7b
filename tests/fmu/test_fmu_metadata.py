"""What every shipped FMU says about itself (fgds_fmu/fmu/metadata.py): author, version,
license, copyright and a fixed generationDateAndTime in the model description, model.png
and documentation/index.html in the archive (FMI 2.0.4 §2.2.1, §2.3). That a rebuild gives
the committed bytes, metadata included, is each FMU's own test (test_*_fmu*.py)."""
from __future__ import annotations

import html
import re
import struct
import zipfile
import zlib
from datetime import datetime
from importlib import metadata
from pathlib import Path
from xml.etree.ElementTree import fromstring

import pytest

from fgds_fmu.fmu.metadata import AUTHOR, GENERATION_DATE_AND_TIME, ICON_SIZE, icon_png

FMUS = Path(__file__).resolve().parents[2] / "fmus"
NAMES = ("FGDSController", "CTMController", "PIDController", "FGDSControllerNative", "CTMControllerNative",
         "PSMPlant", "Trajectory")
#: Parameters per FMU, counted from the model descriptions (the README's figures).
PARAMETERS = {"FGDSController": 17, "FGDSControllerNative": 17, "CTMController": 8, "CTMControllerNative": 8,
              "PIDController": 20, "PSMPlant": 102, "Trajectory": 42}


def _read(name: str, member: str) -> bytes:
    with zipfile.ZipFile(FMUS / f"{name}.fmu") as z:
        return z.read(member)


def _root(name: str):
    return fromstring(_read(name, "modelDescription.xml"))


@pytest.mark.parametrize("name", NAMES)
def test_model_description_carries_the_package_metadata(name):
    root = _root(name)
    assert root.get("author") == AUTHOR
    assert root.get("version") == metadata.version("fgds-fmu")
    assert root.get("license") == "BSD-3-Clause"
    assert root.get("copyright") == f"Copyright (c) {GENERATION_DATE_AND_TIME[:4]} {AUTHOR}"
    stamp = root.get("generationDateAndTime")
    assert stamp == GENERATION_DATE_AND_TIME  # fixed: a rebuild must give the same bytes
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", stamp) and datetime.fromisoformat(stamp[:-1] + "+00:00")


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        assert struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])[0] == zlib.crc32(tag + body)
        chunks.setdefault(tag, b"")
        chunks[tag] += body
        pos += 12 + length
    width, height, depth, colour = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    assert (depth, colour) == (8, 2) and b"IEND" in chunks
    assert len(zlib.decompress(chunks[b"IDAT"])) == height * (1 + 3 * width)  # one filter byte per row
    return width, height


@pytest.mark.parametrize("name", NAMES)
def test_every_fmu_has_a_model_png_icon(name):
    data = _read(name, "model.png")
    assert _png_size(data) == (ICON_SIZE, ICON_SIZE)
    kind = {"PSMPlant": "plant", "Trajectory": "trajectory"}.get(name, "controller")
    assert data == icon_png(kind)  # drawn here, the same bytes every time


def test_the_icons_differ_by_kind_and_can_be_read_by_matplotlib(tmp_path):
    import matplotlib.image

    icons = {k: icon_png(k) for k in ("controller", "plant", "trajectory")}
    assert len(set(icons.values())) == 3
    for kind, data in icons.items():
        (tmp_path / f"{kind}.png").write_bytes(data)
        image = matplotlib.image.imread(tmp_path / f"{kind}.png")
        assert image.shape == (ICON_SIZE, ICON_SIZE, 3) and image.min() < 0.5 < image.max()


@pytest.mark.parametrize("name", NAMES)
def test_documentation_index_describes_every_variable(name):
    page = _read(name, "documentation/index.html").decode("utf-8")
    root = _root(name)
    assert page.startswith("<!DOCTYPE html>")
    assert html.escape(root.get("description")) in page
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    for n in names:
        assert f"<td>{html.escape(n)}</td>" in page, n
    assert f"Variables ({len(names)}: {PARAMETERS[name]} parameters)" in page


@pytest.mark.parametrize("name", NAMES)
def test_parameter_counts(name):
    params = [sv for sv in _root(name).find("ModelVariables") if sv.get("causality") == "parameter"]
    assert len(params) == PARAMETERS[name]
    assert all(sv.get("variability") == "fixed" for sv in params)


def test_the_twins_have_the_same_parameters():
    for python, native in (("FGDSController", "FGDSControllerNative"), ("CTMController", "CTMControllerNative")):
        names = [[sv.get("name") for sv in _root(n).find("ModelVariables") if sv.get("causality") == "parameter"]
                 for n in (python, native)]
        assert names[0] == names[1]


def test_the_plant_description_reads_right():
    text = _root("PSMPlant").get("description")
    assert "RK4 with substeps sub-steps" not in text
    assert "the parameter substeps sub-steps per communication step" in text
    assert "default scenario" in text
