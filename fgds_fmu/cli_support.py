"""What the command-line modules share (fgds_fmu.cli, fgds_fmu.sweep.cli): output paths
checked before any work is done, strict JSON. Below every CLI module, so that none of them
imports ``fgds_fmu.cli`` (the top); imports nothing heavy (``fgds --help`` stays fast)."""
from __future__ import annotations

from .errors import UsageError


def check_output_file(path, option: str) -> None:
    """UsageError unless ``path`` can be written as a file: its folder exists, it is not a
    folder, and opening it for writing works. Nothing is left behind (a probe file that
    did not exist is removed again)."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {path}: is a folder, not a file")
    if not p.parent.is_dir():
        raise UsageError(f"{option} {path}: folder {p.parent} does not exist")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot be written ({exc.strerror or exc})") from None
    if not existed:
        try:
            p.unlink()
        except OSError:
            pass


def check_output_dir(path, option: str) -> None:
    """UsageError unless ``path`` is (or can be made) a folder that files can be written to;
    the folder is created."""
    import tempfile
    from pathlib import Path

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None


_FIGURE_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp", "pgf")


def check_figure_file(path, option: str = "--plot") -> None:
    """A writable file with a figure format matplotlib writes (by its suffix)."""
    from pathlib import Path

    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in _FIGURE_FORMATS:
        raise UsageError(f"{option} {path}: unknown figure format {suffix or '(no suffix)'!r}; "
                         f"use one of {', '.join(_FIGURE_FORMATS)}")
    check_output_file(path, option)


def json_dumps(obj) -> str:
    """JSON with non-finite floats as null (strict JSON has no NaN or Infinity)."""
    import json
    import math

    def clean(o):
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(obj), indent=2, allow_nan=False)
