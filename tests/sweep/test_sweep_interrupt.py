"""An interrupted sweep keeps every finished run, says what it did and exits 130 (SIGINT) or
143 (SIGTERM); run again, it resumes."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fgds_fmu.sweep import run as run_mod
from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.execute import sweep
from fgds_fmu.sweep.results import open_for_append, read_rows

REPO = Path(__file__).resolve().parents[2]
DURATION = 0.1  # s
ARGS = ["sweep", "--samples", 400, "--controllers", "pid", "--duration", DURATION, "--no-progress"]


def test_keyboard_interrupt_keeps_the_finished_runs_and_the_stats(tmp_path, monkeypatch):
    out = tmp_path / "r.csv"
    real, calls = run_mod.run_one, []

    def run_one(spec):
        calls.append(spec)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(spec)

    monkeypatch.setattr(run_mod, "run_one", run_one)
    with pytest.raises(KeyboardInterrupt) as exc:
        sweep(DEFAULT_BOX, 5, 0, ["pid"], out, duration=DURATION, workers=0, progress=False)
    stats = exc.value.stats
    assert (stats.planned, stats.ran, stats.skipped) == (5, 2, 0)
    assert len(read_rows(out)[0]) == 2
    writer, done = open_for_append(out, {"seed": 0, "box_hash": DEFAULT_BOX.digest(), "duration_s": DURATION,
                                         "period_s": 1e-3})  # the lock was released
    writer.close()
    assert len(done) == 2


def _start(out, *extra):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "fgds_fmu.cli", *map(str, ARGS), "--out", str(out), *map(str, extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            stdin=subprocess.DEVNULL)


def _wait_for_rows(proc, out, n, timeout=180):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.read_text().count("\n") > n:
            return
        time.sleep(0.2)
    raise AssertionError(f"no {n} rows in {out} in time: {proc.poll()}")


@pytest.mark.parametrize("sig, workers", [(signal.SIGTERM, 0), (signal.SIGINT, 0), (signal.SIGTERM, 2)])
def test_the_command_reports_and_keeps_the_rows(tmp_path, sig, workers):
    out = tmp_path / "r.csv"
    proc = _start(out, "--workers", workers)
    try:
        _wait_for_rows(proc, out, 2)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], stderr
    assert "Traceback" not in stderr and stderr.strip().splitlines()[-1] == f"fgds sweep: interrupted ({sig.name})"
    rows = read_rows(out)[0]
    assert f"sweep: interrupted: {len(rows)} runs done (0 failed) and written to {out}" in stdout
    assert 2 <= len(rows) < 400 and len({r["sample"] for r in rows}) == len(rows)

    n = max(r["sample"] for r in rows) + 2  # dask may finish batches out of order
    again = _start(out, "--workers", 0, "--samples", n)
    stdout, stderr = again.communicate(timeout=300)
    assert again.returncode == 0, stderr
    assert f"{n - len(rows)} runs done (0 failed), {len(rows)} were already in" in stdout
