"""The results file of a sweep: an append-only CSV, one row per run (:data:`.run.ROW_FIELDS`).

* Each row is one physical line, written with a single write and flushed at once, so a
  killed sweep (even SIGKILL) loses at most the line being written. Flushing hands the
  line to the OS; it survives the process, not a power cut (no fsync per row).
* A last line without its newline is a row cut short by such a kill: readers ignore it
  and :func:`open_for_append` cuts it off before appending.
* One file holds one experiment: the same seed, box, duration and period in every row
  (the backend may differ, so python and fmu runs of the same samples can sit side by
  side). Appending a different experiment is refused unless the file is started anew.

Floats are written with ``repr`` (exact round trip), NaN as an empty field, booleans as
``True``/``False`` — readable by the csv module, pandas and spreadsheets alike.
"""
from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from .run import KEY_FIELDS, ROW_FIELDS

_INT_FIELDS = {"sample", "seed"}
_STR_FIELDS = {"controller", "backend", "box_hash", "reason"}
#: Row fields that must be equal in every row of one file.
EXPERIMENT_FIELDS = ("seed", "box_hash", "duration_s", "period_s")


def _format(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _parse(name: str, text: str):
    if name in _STR_FIELDS:
        return text
    if name in _INT_FIELDS:
        return int(text)
    if name == "failed":
        if text not in ("True", "False"):
            raise ValueError(f"failed must be True or False, got {text!r}")
        return text == "True"
    return float(text) if text else math.nan


def format_line(row: dict) -> str:
    """One CSV line (with its newline) of a row in :data:`ROW_FIELDS` order."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_format(row[f]) for f in ROW_FIELDS])
    return buf.getvalue()


HEADER = ",".join(ROW_FIELDS) + "\n"


def read_rows(path) -> tuple[list[dict], bool]:
    """(rows, truncated): the complete rows of a results file as typed dicts, and whether an
    unfinished last line was ignored. Raises ValueError for a file that is not a results file."""
    text = Path(path).read_text(encoding="utf-8")
    complete, _, tail = text.rpartition("\n")
    truncated = bool(tail)
    lines = complete.split("\n") if complete else []
    if not lines:
        return [], truncated
    if lines[0] + "\n" != HEADER:
        raise ValueError(f"{path}: not a sweep results file of this version (header {lines[0][:60]!r}...)")
    rows = []
    for lineno, fields in enumerate(csv.reader(lines[1:]), start=2):
        if len(fields) != len(ROW_FIELDS):
            raise ValueError(f"{path}:{lineno}: {len(fields)} fields, expected {len(ROW_FIELDS)}")
        try:
            rows.append({name: _parse(name, v) for name, v in zip(ROW_FIELDS, fields)})
        except ValueError as exc:
            raise ValueError(f"{path}:{lineno}: {exc}") from None
    return rows, truncated


def row_key(row: dict) -> tuple:
    return tuple(row[f] for f in KEY_FIELDS)


class ResultsWriter:
    """Appends rows to an open results file, one flushed line each."""

    def __init__(self, fh):
        self._fh = fh

    def append(self, row: dict) -> None:
        self._fh.write(format_line(row))
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _describe(exp: dict) -> str:
    return (f"seed {exp['seed']}, box {exp['box_hash']}, {exp['duration_s']:g} s runs "
            f"at {exp['period_s'] * 1e3:g} ms")


def open_for_append(path, experiment: dict, force_new: bool = False) -> tuple[ResultsWriter, set]:
    """Open ``path`` to add rows of ``experiment`` ({seed, box_hash, duration_s, period_s}).

    Returns the writer and the keys (:data:`.run.KEY_FIELDS`) of the runs already in the
    file. A truncated last line is cut off first. A file of another experiment raises
    ValueError; with ``force_new`` it is moved to ``<name>.bak`` and a new file started."""
    path = Path(path)
    rows: list[dict] = []
    if path.exists():
        rows, truncated = read_rows(path)
        other = next((r for r in rows if any(r[f] != experiment[f] for f in EXPERIMENT_FIELDS)), None)
        if other is not None:
            if not force_new:
                raise ValueError(f"{path} holds another sweep ({_describe(other)}; this one is "
                                 f"{_describe(experiment)}): use another --out or --force-new")
            os.replace(path, path.with_name(path.name + ".bak"))
            rows = []
        elif truncated:
            with open(path, "r+b") as fh:
                data = fh.read()
                fh.truncate(data.rfind(b"\n") + 1)
    new = not path.exists() or path.stat().st_size == 0
    fh = open(path, "a", encoding="utf-8", newline="")
    if new:
        fh.write(HEADER)
        fh.flush()
    return ResultsWriter(fh), {row_key(r) for r in rows}
