#!/usr/bin/env python3
"""Run every shipped FMU and SSP through whichever foreign FMI tools are installed, with the
tools' default options and with a 1 ms step, and print one table.

    python tools/fmi_crosscheck.py [--fmu-dir fmus] [--stop-time 2]

Tools, each used when found on PATH (how to get them: README, "Loading the FMUs in other
hosts"):

* ``fmpy simulate`` (FMPy's command line; always here) and fmpy's ``simulate_ssp`` for SSPs;
* ``fmuCheck.linux64`` (the FMI Compliance Checker, modelica-tools/FMUComplianceChecker),
  FMUs only: defaults and ``-h 1e-3``;
* ``OMSimulator`` (OpenModelica/OMSimulator): FMUs and SSPs;
* ``fmusim`` (the FMI project's simulator), FMUs only: defaults and ``--output-interval 1e-3``.

A cell passes when the tool exits 0 and prints no error line. Exits 1 if any run of an
installed tool failed, 0 otherwise; a tool that is not installed is a column of "-".
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ERROR_LINE = re.compile(r"^\s*(\[?error\]?|fatal)[:\s]", re.I | re.M)


def _fmpy(path: Path, step: float | None, stop: float) -> list[str] | None:
    if path.suffix == ".ssp":
        code = ("import sys; from fmpy.ssp.simulation import simulate_ssp; "
                f"simulate_ssp(sys.argv[1], stop_time={stop!r}" + (f", step_size={step!r})" if step else ")"))
        return [sys.executable, "-c", code, str(path)]
    cmd = [sys.executable, "-c", "import sys; from fmpy.cli import main; sys.argv[0] = 'fmpy'; main()",
           "simulate", str(path)]
    return cmd + (["--output-interval", repr(step), "--stop-time", repr(stop)] if step else [])


def _fmucheck(path: Path, step: float | None, stop: float) -> list[str] | None:
    if path.suffix == ".ssp":
        return None
    return ["fmuCheck.linux64"] + (["-h", repr(step), "-s", repr(stop)] if step else []) + [str(path)]


def _omsimulator(path: Path, step: float | None, stop: float) -> list[str] | None:
    return ["OMSimulator"] + ([f"--stepSize={step!r}", f"--stopTime={stop!r}"] if step else []) + [str(path)]


def _fmusim(path: Path, step: float | None, stop: float) -> list[str] | None:
    if path.suffix == ".ssp":
        return None
    return ["fmusim"] + (["--output-interval", repr(step), "--stop-time", repr(stop)] if step else []) + [str(path)]


TOOLS = {"fmpy": (None, _fmpy), "fmuCheck": ("fmuCheck.linux64", _fmucheck),
         "OMSimulator": ("OMSimulator", _omsimulator), "fmusim": ("fmusim", _fmusim)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "fmus")
    ap.add_argument("--stop-time", type=float, default=2.0, help="s, for the runs with a 1 ms step (default 2)")
    args = ap.parse_args()
    files = sorted(args.fmu_dir.glob("*.fmu")) + sorted(args.fmu_dir.glob("*.ssp"))
    if not files:
        print(f"fmi_crosscheck: no FMU or SSP in {args.fmu_dir}", file=sys.stderr)
        return 2
    installed = {name for name, (exe, _) in TOOLS.items() if exe is None or shutil.which(exe)}
    columns = [(name, step) for name in TOOLS for step in (None, 1e-3)]
    header = ["file"] + [f"{name} {'defaults' if step is None else 'h=1e-3'}" for name, step in columns]
    rows, failed = [], 0
    with tempfile.TemporaryDirectory(prefix="fgds_crosscheck_") as tmp:
        for f in files:
            row = [f.name]
            for name, step in columns:
                cmd = TOOLS[name][1](f, step, args.stop_time) if name in installed else None
                if cmd is None:
                    row.append("-")
                    continue
                p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, timeout=900)
                ok = p.returncode == 0 and not ERROR_LINE.search(p.stdout + p.stderr)
                failed += not ok
                row.append("pass" if ok else f"FAIL (rc {p.returncode})")
            rows.append(row)
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip())
    missing = [n for n in TOOLS if n not in installed]
    if missing:
        print(f"not installed here: {', '.join(missing)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
