"""The results file of a sweep: an append-only CSV, one row per run (:data:`.run.ROW_FIELDS`).

* Each row is one physical line, written with a single write and flushed at once, so a
  killed sweep (even SIGKILL) loses at most the line being written. Flushing hands the
  line to the OS; it survives the process, not a power cut (no fsync per row).
* A last line without its newline is a row cut short by such a kill: readers ignore it
  and :func:`open_for_append` cuts it off before appending.
* One file holds one experiment: the same seed, box, duration and period in every row
  (the backend may differ, so python and fmu runs of the same samples can sit side by
  side). Appending a different experiment is refused unless the file is started anew;
  the old file is then kept as ``<name>.bak`` (``<name>.bak.2``, ``.bak.3``, ... when
  that exists: no backup is ever overwritten).
* One writer at a time: the writer holds an exclusive ``flock`` on the file from before
  it reads the runs already done until it closes, and a second sweep on the same file
  fails at once with :class:`ResultsLocked` (two writers would run, and append, the same
  runs twice). Readers (``fgds report``) take no lock.

Floats are written with ``repr`` (exact round trip), NaN as an empty field, booleans as
``True``/``False`` — readable by the csv module, pandas and spreadsheets alike.
"""
from __future__ import annotations

import csv
import fcntl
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


class ResultsLocked(RuntimeError):
    """The results file is being written by another sweep."""


def parse_rows(text: str, path) -> tuple[list[dict], bool]:
    """(rows, truncated) of the text of a results file (see :func:`read_rows`)."""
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


def read_rows(path) -> tuple[list[dict], bool]:
    """(rows, truncated): the complete rows of a results file as typed dicts, and whether an
    unfinished last line was ignored. Raises ValueError for a file that is not a results file."""
    raw = Path(path).read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a sweep results file (not UTF-8 text)") from None
    return parse_rows(text.replace("\r\n", "\n"), path)


def row_key(row: dict) -> tuple:
    return tuple(row[f] for f in KEY_FIELDS)


#: What makes two rows the same run for a report: one backend's run of a sample by a controller.
RUN_FIELDS = ("sample", "controller", "backend")


def duplicates(rows: list[dict]) -> list[dict]:
    """The rows whose (sample, controller, backend) an earlier row already has (a file two
    writers appended to at once, before results files were locked)."""
    seen, extra = set(), []
    for r in rows:
        k = tuple(r[f] for f in RUN_FIELDS)
        if k in seen:
            extra.append(r)
        seen.add(k)
    return extra


def unique_rows(rows: list[dict]) -> list[dict]:
    """``rows`` without :func:`duplicates` (the first row of each run is kept)."""
    seen, out = set(), []
    for r in rows:
        k = tuple(r[f] for f in RUN_FIELDS)
        if k not in seen:
            seen.add(k)
            out.append(r)
    return out


class ResultsWriter:
    """Appends rows to an open, locked results file, one flushed line each; closing it
    releases the lock."""

    def __init__(self, fh, backup: Path | None = None):
        self._fh = fh  # binary, opened for appending, flock'ed
        #: Where an earlier experiment in the file was moved to (force_new), else None.
        self.backup = backup

    def append(self, row: dict) -> None:
        self._fh.write(format_line(row).encode("utf-8"))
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


def _lock(fh, path: Path) -> None:
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise ResultsLocked(f"{path} is being written by another sweep (it holds the file's lock): "
                            "wait for it to finish, or use another --out") from None


def _open_locked(path: Path):
    """``path`` opened for appending (created if missing) with its lock held. Retries when
    the file was replaced between opening and locking (a --force-new of another process)."""
    for _ in range(10):
        fh = open(path, "a+b")
        try:
            _lock(fh, path)
            if os.fstat(fh.fileno()).st_ino == os.stat(path).st_ino:
                return fh
        except BaseException:
            fh.close()
            raise
        fh.close()
    raise ResultsLocked(f"{path} keeps being replaced by another process")


def backup_path(path) -> Path:
    """The first free name of ``<name>.bak``, ``<name>.bak.2``, ``<name>.bak.3``, ..."""
    path = Path(path)
    n = 1
    while True:
        candidate = path.with_name(path.name + (".bak" if n == 1 else f".bak.{n}"))
        if not os.path.lexists(candidate):
            return candidate
        n += 1


def _move_to_backup(path: Path) -> Path:
    """Move ``path`` to a new backup name without ever replacing an existing file."""
    while True:
        candidate = backup_path(path)
        try:
            os.link(path, candidate)  # fails if candidate exists: no overwrite, ever
        except FileExistsError:
            continue  # taken meanwhile: next number
        except OSError:  # no hard links here: reserve the name, then move onto the reservation
            try:
                os.close(os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                continue
            os.replace(path, candidate)
            return candidate
        return candidate


def _start_new(path: Path):
    """A new results file (header only) put at ``path`` atomically, its lock held."""
    tmp = path.with_name(f".{path.name}.new-{os.getpid()}")
    fh = open(tmp, "w+b")
    try:
        _lock(fh, tmp)
        fh.write(HEADER.encode("utf-8"))
        fh.flush()
        os.replace(tmp, path)
    except BaseException:
        fh.close()
        tmp.unlink(missing_ok=True)
        raise
    return fh


def open_for_append(path, experiment: dict, force_new: bool = False) -> tuple[ResultsWriter, set]:
    """Open ``path`` to add rows of ``experiment`` ({seed, box_hash, duration_s, period_s}).

    Returns the writer, which holds the file's lock until closed, and the keys
    (:data:`.run.KEY_FIELDS`) of the runs already in the file. A truncated last line is
    cut off first. A file of another experiment raises ValueError; with ``force_new`` it is
    moved to a new backup name (:func:`backup_path`, ``writer.backup``) and a new file
    started. A file locked by another writer raises :class:`ResultsLocked`."""
    path = Path(path)
    fh = _open_locked(path)
    backup = None
    try:
        fh.seek(0)
        raw = fh.read()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a sweep results file (not UTF-8 text)") from None
        rows, truncated = parse_rows(text, path)
        other = next((r for r in rows if any(r[f] != experiment[f] for f in EXPERIMENT_FIELDS)), None)
        if other is not None:
            if not force_new:
                raise ValueError(f"{path} holds another sweep ({_describe(other)}; this one is "
                                 f"{_describe(experiment)}): use another --out or --force-new")
            backup = _move_to_backup(path)
            old, fh = fh, _start_new(path)
            old.close()  # the old file is the backup now; a waiting writer re-checks the inode
            rows = []
        else:
            if truncated:
                fh.truncate(raw.rfind(b"\n") + 1)
            if fh.seek(0, os.SEEK_END) == 0:
                fh.write(HEADER.encode("utf-8"))
                fh.flush()
    except BaseException:
        fh.close()
        raise
    return ResultsWriter(fh, backup), {row_key(r) for r in rows}
