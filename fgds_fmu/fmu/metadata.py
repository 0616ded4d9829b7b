"""What every FMU of fgds-fmu says about itself, for both kinds of FMU (:mod:`.build`,
:mod:`.controller_build`): the model description's author, version, copyright, license and
generationDateAndTime (FMI 2.0.4 §2.2.1), ``model.png`` (§2.3, the icon) and the
``documentation/index.html`` page of the native FMUs (§2.3).

All of it is deterministic, because ``tests/fmu`` rebuilds every FMU and compares it byte
for byte with the committed one: the version and license come from the installed package's
metadata (pyproject.toml), the icon is drawn here pixel by pixel and written with zlib, and
the generation date is a constant of the release, not the clock.
"""
from __future__ import annotations

import html
import struct
import zlib
from importlib import metadata

DISTRIBUTION = "fgds-fmu"
AUTHOR = "fgds-fmu contributors"
#: generationDateAndTime (xs:dateTime, UTC) of every FMU built from this tree: the date
#: the FMUs were regenerated for this version, set by hand with a release, not the build
#: time (a rebuild must give the committed bytes).
GENERATION_DATE_AND_TIME = "2026-12-15T00:00:00Z"


def version() -> str:
    """The package version (pyproject.toml, through the installed distribution)."""
    return metadata.version(DISTRIBUTION)


def license_id() -> str:
    """The package's SPDX license identifier (pyproject.toml's ``license``)."""
    meta = metadata.metadata(DISTRIBUTION)
    expression = (meta.get_all("License-Expression") or [None])[0]  # PackageMetadata: no .get()
    return expression or meta["License"]


def copyright_notice() -> str:
    return f"Copyright (c) {GENERATION_DATE_AND_TIME[:4]} {AUTHOR}"


def description_attributes() -> dict[str, str]:
    """fmiModelDescription attributes, in the FMI 2.0 schema's order."""
    return {"author": AUTHOR, "version": version(), "copyright": copyright_notice(), "license": license_id(),
            "generationDateAndTime": GENERATION_DATE_AND_TIME}


# -- model.png ------------------------------------------------------------------------------

ICON_SIZE = 64
#: FMU kind → (frame colour, line colour) as RGB
_COLOURS = {"controller": ((31, 96, 170), (214, 93, 14)), "plant": ((120, 120, 120), (31, 96, 170)),
            "trajectory": ((44, 140, 70), (44, 140, 70))}


def _glyph(kind: str) -> list[list[tuple[float, float]]]:
    """Polylines in the unit square (y up): a damped step response, a three-link arm, a sine."""
    import math

    if kind == "controller":
        resp = [(0.15 + 0.7 * i / 40, 0.25 + 0.5 * (1 - math.exp(-6 * i / 40) * math.cos(9 * i / 40)))
                for i in range(41)]
        return [[(0.1, 0.25), (0.15, 0.25)] + resp]
    if kind == "plant":
        return [[(0.2, 0.15), (0.8, 0.15)], [(0.5, 0.15), (0.5, 0.45), (0.78, 0.72), (0.45, 0.86)]]
    return [[(0.1 + 0.8 * i / 48, 0.5 + 0.3 * math.sin(2 * math.pi * i / 24)) for i in range(49)]]


def icon_png(kind: str) -> bytes:
    """A 64x64 RGB ``model.png`` for an FMU kind ('controller', 'plant', 'trajectory'):
    a coloured frame around a line drawing, antialiased by distance to the lines."""
    frame, ink = _COLOURS[kind]
    n = ICON_SIZE
    segments = [(a, b) for line in _glyph(kind) for a, b in zip(line, line[1:])]
    half_width = 0.035
    rows = []
    for py in range(n):
        row = bytearray([0])  # PNG filter type 0 for the row
        y = 1 - (py + 0.5) / n
        for px in range(n):
            x = (px + 0.5) / n
            border = min(x, y, 1 - x, 1 - y)
            if border < 0.06:
                rgb: tuple[int, ...] = frame
            else:
                d = min(_distance(x, y, a, b) for a, b in segments)
                cover = max(0.0, min(1.0, (half_width - d) * n + 0.5))
                rgb = tuple(round(255 + (c - 255) * cover) for c in ink)
            row += bytes(rgb)
        rows.append(bytes(row))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", n, n, 8, 2, 0, 0, 0)  # 8-bit RGB, no interlace
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"".join(rows), 9))
            + chunk(b"IEND", b""))


def _distance(x, y, a, b) -> float:
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy or 1.0)))
    return ((x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2) ** 0.5


# -- documentation/index.html ---------------------------------------------------------------

def documentation_html(title: str, description: str, variables, extra: str = "") -> bytes:
    """A self-contained page: the description, ``extra`` (HTML), the metadata, and one table
    row per variable. ``variables``: (name, causality, variability, unit, start, description)."""
    e = html.escape
    rows = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in v) + "</tr>\n" for v in variables)
    meta = description_attributes()
    facts = "".join(f"<li>{e(k)}: {e(v)}</li>" for k, v in meta.items())
    n_par = sum(1 for v in variables if v[1] == "parameter")
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{e(title)}</title></head><body>\n"
            f"<h1>{e(title)}</h1>\n<p>{e(description)}</p>\n{extra}<ul>{facts}</ul>\n"
            f"<h2>Variables ({len(variables)}: {n_par} parameters)</h2>\n<table border='1'>"
            "<tr><th>name</th><th>causality</th><th>variability</th><th>unit</th><th>start</th>"
            f"<th>description</th></tr>\n{rows}</table>\n</body></html>\n").encode("utf-8")
