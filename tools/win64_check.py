#!/usr/bin/env python3
"""Load and step the win64 binaries of the native FMUs under wine, against their linux64 twins.

    python tools/win64_check.py [--fmu-dir fmus] [--steps 1000] [--step 1e-3]

Needs mingw-w64 (Debian: gcc-mingw-w64-x86-64) to cross-compile the small Windows host
``tools/win64_host.c``, and wine (Debian: wine64). Each native FMU's
``binaries/win64/<id>.dll`` is loaded by that host under wine (a throwaway WINEPREFIX in a
scratch folder), stepped ``--steps`` times at ``--step`` from its start values, and its
outputs at the end are compared with the same run of ``binaries/linux64`` through fmpy.
Prints one row per FMU; exits 1 if any FMU failed to load or step, or an output other than
the plant's friction efforts differs by more than 1e-7 (scaled by max(1, |value|)): the Windows C library's sin/cos/exp/tanh may differ from
glibc's in the last bit, which in the plant can move a located end-stop crossing or flip
a sub-step split, bounded by its tolerance (1e-8 per piece), as between the C plant and
the Python one (tests/fmu/test_plant_fmu_simulation.py).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import fmpy
from fmpy import extract, read_model_description, simulate_fmu

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fgds_fmu.cosim.release import NATIVE_FMUS  # noqa: E402
from fgds_fmu.fmu.build import WIN64_CC, win64_available  # noqa: E402


def find_wine() -> str | None:
    for candidate in ("wine64", "wine", "/usr/lib/wine/wine64"):
        path = shutil.which(candidate) or (candidate if os.access(candidate, os.X_OK) else None)
        if path:
            return path
    return None


def build_host(out: Path) -> Path:
    exe = out / "win64_host.exe"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    subprocess.run([WIN64_CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{headers}",
                    str(ROOT / "tools" / "win64_host.c"), "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


def check(fmu: Path, exe: Path, wine: str, work: Path, steps: int, step: float) -> tuple[bool, str]:
    md = read_model_description(str(fmu))
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzip = Path(extract(str(fmu), unzipdir=work / fmu.stem))
    dll = unzip / "binaries" / "win64" / f"{md.coSimulation.modelIdentifier}.dll"
    if not dll.is_file():
        return False, "no binaries/win64 in the FMU"
    env = dict(os.environ, WINEPREFIX=str(work / "wineprefix"), WINEDEBUG="-all")
    argv = [wine, str(exe), str(dll), md.guid, (unzip / "resources").as_uri(), str(steps), repr(step),
            *[str(v.valueReference) for v in outputs]]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    if proc.returncode != 0:
        return False, f"wine run failed (rc {proc.returncode}): {proc.stderr.strip().splitlines()[-1:]}"
    win = [float(x) for x in proc.stdout.split()]
    linux = simulate_fmu(str(fmu), stop_time=steps * step, step_size=step, output_interval=steps * step,
                         output=[v.name for v in outputs])
    last = linux[-1]
    diff = {v.name: abs(w - float(last[v.name])) / max(1.0, abs(float(last[v.name]))) for w, v in zip(win, outputs)}
    # The friction outputs are steep functions of the velocity near rest (Coulomb tanh over
    # v_smooth = 0.02: 52 N per m/s on the insertion), so they show a state difference
    # amplified; they are printed, not judged.
    judged = {n: d for n, d in diff.items() if not n.startswith("tau_friction")}
    worst = max(judged.values())
    ok = len(win) == len(outputs) and worst <= 1e-7
    extra = (f"; friction outputs {max(d for n, d in diff.items() if n.startswith('tau_friction')):.1e}"
             if len(judged) < len(diff) else "")
    return ok, (f"{len(outputs)} outputs after {steps} steps, largest scaled difference to linux64 "
                f"{worst:.1e}{extra}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "fmus")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--step", type=float, default=1e-3)
    args = ap.parse_args()
    wine = find_wine()
    if not win64_available() or wine is None:
        print(f"win64_check: needs {WIN64_CC} (gcc-mingw-w64-x86-64) and wine (wine64)", file=sys.stderr)
        return 2
    failed = 0
    with tempfile.TemporaryDirectory(prefix="fgds_win64_") as tmp:
        work = Path(tmp)
        exe = build_host(work)
        for name in NATIVE_FMUS:
            ok, what = check(args.fmu_dir / f"{name}.fmu", exe, wine, work, args.steps, args.step)
            failed += not ok
            print(f"{name + '.fmu':<28} {'pass' if ok else 'FAIL'}  {what}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
