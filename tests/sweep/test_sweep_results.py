"""The results file: rows round-trip, a cut-off last line is ignored and repaired, another
experiment is refused, failures are recorded and do not stop the sweep (in-process executor)."""
import math

import pytest

from fgds_fmu.sweep import run as run_mod
from fgds_fmu.sweep.box import DEFAULT_BOX, parse_box
from fgds_fmu.sweep.execute import sweep
from fgds_fmu.sweep.results import HEADER, read_rows
from fgds_fmu.sweep.sampling import draw

DURATION = 0.2  # s


def small_sweep(out, samples=3, **kw):
    kw.setdefault("seed", 0)
    return sweep(DEFAULT_BOX, samples, kw.pop("seed"), ["fgds", "pid"], out, duration=kw.pop("duration", DURATION),
                 workers=0, progress=False, **kw)


def keys(rows):
    return sorted((r["sample"], r["controller"]) for r in rows)


def test_rows_round_trip_exactly(tmp_path):
    out = tmp_path / "r.csv"
    stats = small_sweep(out)
    assert (stats.planned, stats.ran, stats.skipped, stats.failed) == (6, 6, 0, 0)
    rows, truncated = read_rows(out)
    assert not truncated and keys(rows) == [(i, c) for i in range(3) for c in ("fgds", "pid")]
    s1 = draw(DEFAULT_BOX, 0, 1)
    row = next(r for r in rows if r["sample"] == 1)
    assert all(row[k] == v for k, v in s1.items())  # floats written exactly
    assert row["box_hash"] == DEFAULT_BOX.digest() and row["backend"] == "python" and row["failed"] is False
    assert math.isnan(next(r for r in rows if r["controller"] == "pid")["theorem1_margin_per_s"])


def test_a_truncated_last_line_is_ignored_then_cut_off_on_resume(tmp_path):
    out = tmp_path / "r.csv"
    small_sweep(out, samples=2)
    whole = out.read_text()
    out.write_text(whole + whole.splitlines()[-1][:40])  # a row cut short by a kill
    rows, truncated = read_rows(out)
    assert truncated and len(rows) == 4
    stats = small_sweep(out, samples=3)
    assert (stats.skipped, stats.ran) == (4, 2)
    text = out.read_text()
    assert text.startswith(HEADER) and text.endswith("\n") and text.count("\n") == 7
    rows, truncated = read_rows(out)
    assert not truncated and keys(rows) == [(i, c) for i in range(3) for c in ("fgds", "pid")]


def test_a_cut_off_header_starts_the_file_again(tmp_path):
    out = tmp_path / "r.csv"
    out.write_text(HEADER[:25])
    assert read_rows(out) == ([], True)
    small_sweep(out, samples=1)
    assert out.read_text().startswith(HEADER) and len(read_rows(out)[0]) == 2


def test_finished_file_reruns_nothing(tmp_path):
    out = tmp_path / "r.csv"
    small_sweep(out, samples=2)
    before = out.read_bytes()
    stats = small_sweep(out, samples=2)
    assert (stats.ran, stats.skipped) == (0, 4) and out.read_bytes() == before


def test_another_experiment_is_refused_unless_forced_new(tmp_path):
    out = tmp_path / "r.csv"
    small_sweep(out, samples=1)
    for kw in ({"seed": 1}, {"duration": 0.3}):
        with pytest.raises(ValueError, match="holds another sweep .* use another --out or --force-new"):
            small_sweep(out, samples=1, **kw)
    with pytest.raises(ValueError, match="another sweep"):
        sweep(parse_box("mass_scale=0.7:1.3"), 1, 0, ["fgds"], out, duration=DURATION, workers=0, progress=False)
    old = out.read_text()
    stats = small_sweep(out, samples=1, seed=1, force_new=True)
    assert stats.ran == 2 and (tmp_path / "r.csv.bak").read_text() == old
    assert {r["seed"] for r in read_rows(out)[0]} == {1}


def test_not_a_results_file_or_a_corrupt_row_is_an_error(tmp_path):
    other = tmp_path / "run.csv"
    other.write_text("time [s],q[1] [rad]\n0.0,0.1\n")
    with pytest.raises(ValueError, match="not a sweep results file"):
        small_sweep(other, force_new=True)
    out = tmp_path / "r.csv"
    small_sweep(out, samples=1)
    lines = out.read_text().splitlines(keepends=True)
    out.write_text(lines[0] + "1,fgds,python\n" + lines[1])
    with pytest.raises(ValueError, match=r"r.csv:2: 3 fields"):
        read_rows(out)


def test_a_failing_sample_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    bad_mass = draw(DEFAULT_BOX, 0, 1)["mass_scale"]
    real = run_mod.simulate

    def simulate(controller, plant, *args, **kwargs):
        if plant.params.mass_scale == bad_mass:
            raise FloatingPointError("overflow in the plant")
        return real(controller, plant, *args, **kwargs)

    monkeypatch.setattr(run_mod, "simulate", simulate)
    out = tmp_path / "r.csv"
    stats = small_sweep(out)
    assert (stats.ran, stats.failed) == (6, 2)
    rows = read_rows(out)[0]
    for r in rows:
        assert r["failed"] == (r["sample"] == 1)
        assert r["reason"] == ("FloatingPointError: overflow in the plant" if r["sample"] == 1 else "")
    assert keys(rows) == [(i, c) for i in range(3) for c in ("fgds", "pid")]
    # Recorded failures are finished runs: a resume does not repeat them.
    monkeypatch.setattr(run_mod, "simulate", real)
    assert small_sweep(out).ran == 0


def test_the_fmu_backend_missing_fails_every_run_but_not_the_sweep(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "fgds_fmu.cosim.closed_loop", None)
    out = tmp_path / "r.csv"
    stats = small_sweep(out, samples=2, backend="fmu")
    assert (stats.ran, stats.failed) == (4, 4)
    assert all("closed_loop" in r["reason"] and r["backend"] == "fmu" for r in read_rows(out)[0])


@pytest.mark.parametrize("kw, message", [
    ({"controllers": ["fgds", "lqr"]}, "unknown controller 'lqr'"),
    ({"controllers": ["fgds", "fgds"]}, "given twice"),
    ({"controllers": []}, "no controllers"),
    ({"backend": "hil"}, "unknown backend"),
    ({"samples": 0}, "samples must be"),
    ({"duration": 0.0}, "period <= duration"),
    ({"period": float("nan")}, "period <= duration"),
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "not both"),
    ({"batch_size": 0}, "batch size"),
])
def test_bad_sweep_arguments_are_refused_before_anything_runs(tmp_path, kw, message):
    args = {"controllers": ["fgds"], "backend": "python", "samples": 1, "duration": DURATION, "period": 1e-3,
            "workers": 0, "progress": False, **kw}
    controllers, samples = args.pop("controllers"), args.pop("samples")
    with pytest.raises(ValueError, match=message):
        sweep(DEFAULT_BOX, samples, 0, controllers, tmp_path / "r.csv", **args)
    assert not (tmp_path / "r.csv").exists()
