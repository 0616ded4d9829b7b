"""A results file has one writer at a time (an OS lock), --force-new never destroys an earlier
result (numbered backups), and ``fgds report`` warns about rows that repeat a run."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.execute import sweep
from fgds_fmu.sweep.report import report
from fgds_fmu.sweep.results import HEADER, ResultsLocked, backup_path, open_for_append, read_rows

REPO = Path(__file__).resolve().parents[2]
DURATION = 0.1  # s


def experiment(seed=0):
    return {"seed": seed, "box_hash": DEFAULT_BOX.digest(), "duration_s": DURATION, "period_s": 1e-3}


def small_sweep(out, seed=0, samples=1, **kw):
    return sweep(DEFAULT_BOX, samples, seed, ["pid"], out, duration=DURATION, workers=0, progress=False, **kw)


def fgds(*args):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "fgds_fmu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300, env=env, stdin=subprocess.DEVNULL)


def test_a_second_writer_is_refused_while_the_first_holds_the_file(tmp_path):
    out = tmp_path / "r.csv"
    writer, done = open_for_append(out, experiment())
    with writer:
        with pytest.raises(ResultsLocked, match="being written by another sweep"):
            open_for_append(out, experiment())
        with pytest.raises(ResultsLocked):
            small_sweep(out)  # was: both ran every run and appended duplicate rows
        with pytest.raises(ResultsLocked):
            small_sweep(out, seed=1, force_new=True)  # nor may it move the file away
    assert out.read_text() == HEADER and sorted(tmp_path.iterdir()) == [out]
    assert small_sweep(out).ran == 1  # released on close


def test_a_second_sweep_command_gets_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "r.csv"
    writer, _ = open_for_append(out, experiment())  # another sweep, as far as the command can tell
    with writer:
        p = fgds("sweep", "--samples", 1, "--controllers", "pid", "--duration", DURATION, "--workers", 0,
                 "--out", out, "--no-progress")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("fgds sweep: error: ") and "another sweep" in p.stderr
    assert out.read_text() == HEADER


def test_force_new_keeps_every_earlier_file(tmp_path):
    """Was: the second --force-new replaced the first one's .bak."""
    out = tmp_path / "r.csv"
    backups = [tmp_path / "r.csv.bak", tmp_path / "r.csv.bak.2", tmp_path / "r.csv.bak.3"]
    contents = []
    for seed in range(4):
        stats = small_sweep(out, seed=seed, force_new=True)
        assert stats.backup == (None if seed == 0 else str(backups[seed - 1]))
        contents.append(out.read_text())
    assert sorted(tmp_path.iterdir()) == sorted([out, *backups])
    assert [b.read_text() for b in backups] == contents[:3]
    assert {r["seed"] for r in read_rows(out)[0]} == {3}


def test_force_new_on_the_command_line_names_the_backup(tmp_path):
    out = tmp_path / "r.csv"
    for seed in (0, 1, 2):
        p = fgds("sweep", "--samples", 1, "--controllers", "pid", "--duration", DURATION, "--workers", 0,
                 "--out", out, "--no-progress", "--seed", seed, "--force-new")
        assert p.returncode == 0, p.stderr
    assert f"moved to {out}.bak.2" in p.stderr
    assert (tmp_path / "r.csv.bak").exists() and (tmp_path / "r.csv.bak.2").exists()


def test_backup_names_skip_existing_files(tmp_path):
    out = tmp_path / "r.csv"
    assert backup_path(out) == tmp_path / "r.csv.bak"
    (tmp_path / "r.csv.bak").write_text("mine")
    (tmp_path / "r.csv.bak.2").write_text("mine too")
    assert backup_path(out) == tmp_path / "r.csv.bak.3"


def test_report_warns_about_duplicate_runs(tmp_path):
    out = tmp_path / "r.csv"
    sweep(DEFAULT_BOX, 2, 0, ["fgds", "ctm"], out, duration=DURATION, workers=0, progress=False)
    lines = out.read_text().splitlines(keepends=True)
    out.write_text("".join(lines + lines[1:3]))  # what two unlocked writers left behind
    summary, _ = report(out, tmp_path / "rep")
    assert summary["duplicate_rows"] == 2 and summary["runs"] == 4

    p = fgds("report", out, "--out-dir", tmp_path / "rep2", "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr.count("\n") == 1 and "warning" in p.stderr and "repeats 2 runs" in p.stderr
    assert json.loads(p.stdout)["runs"] == 4
    other = tmp_path / "other.csv"
    sweep(DEFAULT_BOX, 1, 0, ["fgds"], other, duration=DURATION, workers=0, progress=False)
    clean = fgds("report", other, "--out-dir", tmp_path / "rep3")
    assert clean.returncode == 0 and clean.stderr == ""
