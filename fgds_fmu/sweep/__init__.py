"""Monte Carlo sweeps of the controllers over an uncertainty box, and their report.

box (what varies) → sampling (seeded samples) → run (one closed loop → one row) →
execute (in-process or dask, batched) → results (append-only CSV, resumable) →
report (statistics, figures, HTML; import :mod:`.report` itself: it loads matplotlib,
which workers do not need). ``fgds sweep`` and ``fgds report`` are registered by
:func:`.cli.add_commands`.
"""
from .box import DEFAULT_BOX, FACTORS, Box, load_box, make_box, parse_box
from .execute import SweepStats, sweep
from .results import read_rows
from .sampling import draw, draw_many

__all__ = ["Box", "DEFAULT_BOX", "FACTORS", "SweepStats", "draw", "draw_many", "load_box", "make_box",
           "parse_box", "read_rows", "sweep"]
