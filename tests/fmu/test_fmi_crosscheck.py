"""tools/fmi_crosscheck.py: every shipped FMU and SSP through the FMI tools found on this
machine (at least fmpy's command line and simulate_ssp), defaults and a 1 ms step."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_crosscheck_passes_every_fmu_and_ssp_through_fmpy():
    """fmpy only (PATH without other tools: fmuCheck's default forward-Euler ME run of the
    plant fails by design, README)."""
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin", "/bin"]))
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "fmi_crosscheck.py"), "--stop-time", "0.5"],
                       capture_output=True, text=True, timeout=900, env=env)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = [line for line in p.stdout.splitlines() if line.endswith((".fmu", ".ssp")) or ".fmu " in line
            or ".ssp " in line]
    shipped = sorted(f.name for f in (ROOT / "fmus").iterdir() if f.suffix in (".fmu", ".ssp"))
    assert sorted(r.split()[0] for r in rows) == shipped
    assert all(r.split()[1:3] == ["pass", "pass"] for r in rows), p.stdout  # fmpy, defaults and h = 1e-3
    assert "FAIL" not in p.stdout


def test_the_captured_fmucheck_table_matches_the_readme():
    """The table captured with the FMI Compliance Checker (tests/data/fmi_crosscheck): every
    shipped file is in it, and its only failure is the one the README explains (PSMPlant's
    forward-Euler Model Exchange run at fmuCheck's default 20 ms)."""
    lines = (ROOT / "tests" / "data" / "fmi_crosscheck" / "fmucheck_fmpy.txt").read_text().splitlines()
    header = next(line for line in lines if line.startswith("file "))
    assert "fmuCheck defaults" in header and "fmuCheck h=1e-3" in header
    rows = {line.split()[0]: line for line in lines if line.split() and line.split()[0].endswith((".fmu", ".ssp"))}
    shipped = sorted(f.name for f in (ROOT / "fmus").iterdir() if f.suffix in (".fmu", ".ssp"))
    assert sorted(rows) == shipped
    failing = [name for name, line in rows.items() if "FAIL" in line]
    assert failing == ["PSMPlant.fmu"]
    cells = rows["PSMPlant.fmu"].split()
    assert cells[1:4] == ["pass", "pass", "FAIL"] and cells[6] == "pass"  # fmuCheck -h 1e-3 passes
