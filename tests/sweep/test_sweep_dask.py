"""Sweeps on a 2-worker dask LocalCluster (worker processes): resume after a SIGKILL,
reproducibility across executors, and the paper's claim on the default box.

One cluster serves the module (start-up costs seconds); the killed sweep makes its own, as
``fgds sweep`` does by default, and the resumed one reaches this one by its address."""
import logging
import os
import signal
import subprocess
import sys
import time
from collections import Counter

import pytest

from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.execute import sweep
from fgds_fmu.sweep.report import format_text, report
from fgds_fmu.sweep.results import read_rows

distributed = pytest.importorskip("distributed")

SAMPLES, SEED, CONTROLLERS, DURATION = 16, 7, ("fgds", "ctm"), 1.0  # 32 runs of ~0.15 s
KILLED_SWEEP = f"""
import sys
from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.execute import sweep

if __name__ == "__main__":
    sweep(DEFAULT_BOX, {SAMPLES}, {SEED}, {list(CONTROLLERS)}, sys.argv[1], duration={DURATION}, workers=2,
          batch_size=1, progress=False)
"""


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as c:
        yield c


def complete_lines(path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def without_wall_time(rows):
    return sorted(({k: v for k, v in r.items() if k != "wall_s"} for r in rows),
                  key=lambda r: (r["sample"], r["controller"]))


def test_a_sigkilled_sweep_resumes_with_only_the_missing_runs_and_the_same_results(tmp_path, cluster):
    out, script = tmp_path / "results.csv", tmp_path / "killed_sweep.py"
    script.write_text(KILLED_SWEEP)
    log = open(tmp_path / "killed_sweep.log", "wb")
    # Own session, so the kill takes its cluster's worker processes too, and nothing else.
    proc = subprocess.Popen([sys.executable, str(script), str(out)], stdout=log, stderr=log, start_new_session=True)
    deadline = time.monotonic() + 120
    while proc.poll() is None and complete_lines(out) < 1 + 8 and time.monotonic() < deadline:
        time.sleep(0.01)
    log_text = (tmp_path / "killed_sweep.log").read_text
    assert proc.poll() is None, f"the sweep ended before it could be killed:\n{log_text()}"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    log.close()

    before, _ = read_rows(out)
    assert 8 <= len(before) < SAMPLES * len(CONTROLLERS), len(before)
    stats = sweep(DEFAULT_BOX, SAMPLES, SEED, CONTROLLERS, out, duration=DURATION,
                  scheduler=cluster.scheduler_address, progress=False)
    assert (stats.skipped, stats.ran, stats.failed, stats.workers) == (
        len(before), SAMPLES * len(CONTROLLERS) - len(before), 0, 2)

    rows, truncated = read_rows(out)
    assert not truncated
    assert Counter((r["sample"], r["controller"]) for r in rows) == Counter(
        {(i, c): 1 for i in range(SAMPLES) for c in CONTROLLERS})
    assert not any(r["failed"] for r in rows)

    # Same seed, another executor (this process), uninterrupted: the same rows, bit for bit.
    again = tmp_path / "again.csv"
    sweep(DEFAULT_BOX, SAMPLES, SEED, CONTROLLERS, again, duration=DURATION, workers=0, progress=False)
    assert without_wall_time(read_rows(again)[0]) == without_wall_time(rows)


def test_on_the_default_box_fgds_beats_ctm_in_every_sample_and_the_report_says_so(tmp_path, cluster):
    out = tmp_path / "results.csv"
    stats = sweep(DEFAULT_BOX, 16, 0, ["fgds", "ctm"], out, duration=10.0, scheduler=cluster.scheduler_address,
                  progress=False)
    assert (stats.ran, stats.failed) == (32, 0)
    summary, files = report(out, tmp_path / "report")
    cmp = summary["backends"]["python"]["fgds_vs_ctm"]
    assert cmp["paired"] == 16 and cmp["every_sample"] and cmp["fraction"]["all"] == 1.0
    assert min(cmp["error_ratio"]["min"].values()) > 2.0  # not a near thing: > 2x lower error everywhere
    sentence = "on all three axes in 16 of 16 paired samples (100.0 %): in every sample"
    assert sentence in format_text(summary, str(out)) and sentence in files[-1].read_text()
    assert summary["backends"]["python"]["controllers"]["fgds"]["metrics"]["theorem1_margin_per_s"]["worst"] > 0
