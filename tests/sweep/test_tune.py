"""fgds tune (fgds_fmu/sweep/tune.py): the search space keeps Theorem 1, the search honours
the effort budget and its evaluation count, and the command runs end to end."""
from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fgds_fmu.control import FGDSParams, check_theorem1
from fgds_fmu.control.dynamic_surface import MAX_GAIN_TIMES_PERIOD
from fgds_fmu.model.kinematics import EFFORT_MAX
from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.run import base_row
from fgds_fmu.sweep.tune import SPACE, default_point, params_of, tune


def test_every_point_of_the_space_satisfies_theorem1_and_the_period_limit():
    rng = np.random.default_rng(0)
    points = [np.array(c, dtype=float) for c in itertools.product((0.0, 1.0), repeat=len(SPACE))]
    points += list(rng.uniform(0, 1, (200, len(SPACE))))
    for u in points:
        p = params_of(u)
        margins = check_theorem1(p)  # raises if any bound fails
        assert margins["zeta"] > 0
        assert max(max(p.k1_max), p.epsilon * max(p.k1_max)) * p.period <= MAX_GAIN_TIMES_PERIOD
        assert all(lo <= hi for lo, hi in zip(p.k1_min, p.k1_max))


def test_the_search_starts_at_the_default_parameters():
    p, d = params_of(default_point()), FGDSParams()
    for name in ("k1_min", "k1_max", "s1_scale", "ds1_scale"):
        np.testing.assert_allclose(getattr(p, name), getattr(d, name), rtol=1e-12)
    assert math.isclose(p.epsilon, d.epsilon) and math.isclose(p.tau2, d.tau2)


class FakeRunner:
    """Synthetic runs: FGDS's error falls and its effort rises with k1_max[1]; the PID's
    peak efforts are fixed, the insertion's above ftmax (so the budget caps it)."""

    PID_PEAK = (0.5, 0.4, 20.0)

    def __init__(self):
        self.calls = 0

    def __call__(self, specs):
        rows = []
        for s in specs:
            self.calls += 1
            row = base_row(s)
            if s.controller == "pid":
                peaks, tip = self.PID_PEAK, 1e-3
            else:
                k = (s.params or FGDSParams()).k1_max[0]
                peaks, tip = (0.02 * k, 0.1, 1.0), 1.0 / k
            row.update(rms_tip_x_m=tip, rms_tip_y_m=0.0, rms_tip_z_m=0.0, peak_tau1_Nm=peaks[0],
                       peak_tau2_Nm=peaks[1], peak_tau3_N=peaks[2])
            rows.append(row)
        return rows


def test_the_best_candidate_within_the_effort_budget_is_chosen():
    runner = FakeRunner()
    r = tune(DEFAULT_BOX, samples=2, check_samples=2, evaluations=40, runner=runner)
    assert r.budget == [0.5, 0.4, EFFORT_MAX[2]]  # the PID's peaks, the insertion capped at ftmax
    assert r.best.feasible and r.params.k1_max[0] <= 25.0 + 1e-9  # 0.02·k ≤ 0.5
    infeasible = [c for c in r.history if not c.feasible]
    assert infeasible and all(c.cost > 1.0 for c in infeasible)  # penalised, never chosen
    assert r.best.worst == min(c.worst for c in r.history if c.feasible)
    assert len(r.history) == r.evaluations <= 40
    # 2 PID reference runs, 2 per candidate, then 4 controllers on 2 check samples + 2 PID budget runs
    assert runner.calls == 2 + 2 * len(r.history) + 2 + 3 * 2
    assert set(r.check) == {"FGDS tuned", "FGDS default", "CTM", "dVRK PID"}


def test_fgds_tune_runs_end_to_end_and_keeps_an_existing_result(tmp_path):
    out = tmp_path / "tune.json"
    cmd = [sys.executable, "-m", "fgds_fmu.cli", "tune", "--samples", "1", "--check-samples", "1", "--duration", "0.3",
           "--evaluations", "3", "--workers", "0", "--out", str(out), "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    summary = json.loads(out.read_text())
    assert summary["candidates"] == 3 and set(summary["check"]) == {"FGDS tuned", "FGDS default", "CTM", "dVRK PID"}
    assert "dVRK PID" in p.stdout and "effort budget" in p.stdout
    before = out.read_bytes()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "exists; give --force" in again.stderr and "Traceback" not in again.stderr
    assert out.read_bytes() == before


@pytest.mark.parametrize("bad", [["--samples", "0"], ["--evaluations", "-1"], ["--duration", "nan"]])
def test_bad_arguments_are_usage_errors(bad):
    p = subprocess.run([sys.executable, "-m", "fgds_fmu.cli", "tune", *bad], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
