"""Monte Carlo sweeps of the controllers over an uncertainty box, and their report.

box (what varies) → sampling (seeded samples) → run (one closed loop → one row) →
execute (in-process or dask, batched) → results (append-only CSV, resumable, locked
against a second writer) → report (statistics, figures, HTML; import :mod:`.report`
itself: it loads matplotlib, which workers do not need). ``fgds sweep`` and ``fgds report``
are registered by :func:`.cli.add_commands`.

The names below load their module on first use, so that ``import fgds_fmu.sweep.cli``
(``fgds --help``) imports neither numpy, pinocchio nor tqdm.
"""
from importlib import import_module

_LAZY = {"Box": ".box", "DEFAULT_BOX": ".box", "FACTORS": ".box", "load_box": ".box", "make_box": ".box",
         "parse_box": ".box", "SweepStats": ".execute", "sweep": ".execute", "read_rows": ".results",
         "draw": ".sampling", "draw_many": ".sampling"}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(module, __name__), name)
