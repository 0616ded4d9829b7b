"""Start-up time of the ``fgds`` command line: ``fgds --help`` (and a few other cheap calls)
in this work tree against an earlier revision, and the heaviest imports of each.

    python tools/bench_cli.py                 # against HEAD
    python tools/bench_cli.py --before b549392 --runs 15

The earlier revision's ``fgds_fmu`` is exported with ``git archive`` into a temporary folder
(nothing in the work tree or the index changes) and run from there with the same Python.
Each figure is the best of ``--runs`` wall-clock times of a fresh process
(``python -m fgds_fmu.cli ARGS``), so a busy machine inflates it less than a mean would.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CALLS = (["--help"], ["simulate", "--help"], ["sweep", "--help"], ["cosim", "--help"], ["--version"])


def best_time(root: Path, args, runs: int) -> float:
    """Best wall time (s) of ``python -m fgds_fmu.cli ARGS`` with ``root`` first on the path."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    best = float("inf")
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "fgds_fmu.cli", *args], cwd=root, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        dt = time.perf_counter() - t0
        if p.returncode != 0:
            return float("nan")  # e.g. --version before it existed
        best = min(best, dt)
    return best


def heaviest_imports(root: Path, args, n: int = 5) -> list[tuple[float, str]]:
    """The ``n`` top-level imports with the largest cumulative time (s), from -X importtime."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "fgds_fmu.cli", *args], cwd=root, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rows = []
    for line in p.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line[len("import time:"):].split("|")
        if not name.startswith("  "):  # top level (no indentation beyond the one space)
            rows.append((int(cumulative) * 1e-6, name.strip()))
    return sorted(rows, reverse=True)[:n]


def export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev, "fgds_fmu", "pyproject.toml"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="HEAD", help="git revision to compare with (default HEAD)")
    ap.add_argument("--runs", type=int, default=10, help="fresh processes per figure (default 10)")
    args = ap.parse_args()
    t_python = min(_wall([sys.executable, "-c", "pass"]) for _ in range(args.runs))
    print(f"python -c pass: {t_python * 1e3:.0f} ms (interpreter start-up, the floor)")
    with tempfile.TemporaryDirectory(prefix="fgds_bench_cli_") as tmp:
        before = export(args.before, Path(tmp))
        print(f"{'call':<22}{args.before:>12}{'work tree':>12}{'ratio':>8}")
        for call in CALLS:
            tb, ta = best_time(before, call, args.runs), best_time(REPO, call, args.runs)
            ratio = f"{tb / ta:.1f}x" if tb == tb else "-"
            tb_text = f"{tb * 1e3:.0f} ms" if tb == tb else "n/a"
            print(f"{'fgds ' + ' '.join(call):<22}{tb_text:>12}{ta * 1e3:>9.0f} ms{ratio:>8}")
        for label, root in ((args.before, before), ("work tree", REPO)):
            top = ", ".join(f"{name} {t * 1e3:.0f} ms" for t, name in heaviest_imports(root, ["--help"]))
            print(f"heaviest imports of fgds --help, {label}: {top}")
    return 0


def _wall(cmd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    sys.exit(main())
