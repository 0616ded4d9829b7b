"""The report: statistics and the FGDS-vs-CTM verdict come from the rows (synthetic here)."""
import base64
import re

import numpy as np
import pytest

from fgds_fmu.sweep.box import DEFAULT_BOX
from fgds_fmu.sweep.report import claim, compare, format_text, report, summarize
from fgds_fmu.sweep.results import format_line, HEADER
from fgds_fmu.sweep.run import RunSpec, base_row, failed_row
from fgds_fmu.sweep.sampling import draw


def row(sample, controller, tip, failed=False):
    spec = RunSpec(draw(DEFAULT_BOX, 0, sample), controller, "python", 0, DEFAULT_BOX.digest(), 10.0, 1e-3)
    if failed:
        return failed_row(spec, "ValueError: plant state became non-finite")
    r = base_row(spec)
    r.update(rms_tip_x_m=tip[0], rms_tip_y_m=tip[1], rms_tip_z_m=tip[2], rms_q1_rad=1e-3, rms_q2_rad=1e-3,
             rms_q3_m=1e-3, peak_tau1_Nm=1.0, peak_tau2_Nm=1.0, peak_tau3_N=2.0, wall_s=1.0,
             theorem1_margin_per_s=3.0 if controller == "fgds" else float("nan"))
    return r


def rows_where_fgds_wins(n=10, ratio=5.0):
    return [r for i in range(n) for r in (row(i, "fgds", [1e-3, 2e-3, 3e-3]),
                                          row(i, "ctm", [ratio * 1e-3, ratio * 2e-3, ratio * 3e-3]))]


def test_fgds_beating_ctm_everywhere_is_reported_as_such():
    cmp = compare(rows_where_fgds_wins())
    assert cmp["paired"] == 10 and cmp["every_sample"] and cmp["fraction"] == {"x": 1, "y": 1, "z": 1, "all": 1}
    assert cmp["error_ratio"]["min"] == pytest.approx({"x": 5.0, "y": 5.0, "z": 5.0})
    assert "on all three axes in 10 of 10 paired samples (100.0 %): in every sample" in claim(cmp)


def test_one_lost_axis_or_a_failed_fgds_run_breaks_every_sample():
    rows = rows_where_fgds_wins()
    rows[2 * 3 + 1] = row(3, "ctm", [0.5e-3, 10e-3, 10e-3])  # CTM better on X in sample 3
    rows[2 * 7] = row(7, "fgds", None, failed=True)
    cmp = compare(rows)
    assert not cmp["every_sample"] and cmp["not_beaten"] == [3, 7]
    assert cmp["beats"] == {"x": 8, "y": 9, "z": 9, "all": 8}
    assert "8 of 10" in claim(cmp) and "not in samples [3, 7]" in claim(cmp)


def test_a_failed_ctm_run_is_beaten_by_a_finished_fgds_run():
    rows = rows_where_fgds_wins(2)
    rows[1] = row(0, "ctm", None, failed=True)
    assert compare(rows)["every_sample"]


def test_statistics_per_controller_use_finished_runs_and_the_right_tail():
    rows = [row(i, "fgds", [i * 1e-3, 0, 0]) for i in range(1, 101)] + [row(0, "fgds", None, failed=True)]
    for i, r in enumerate(rows[:100]):
        r["theorem1_margin_per_s"] = float(i + 1)
    s = summarize(rows)
    g = s["backends"]["python"]["controllers"]["fgds"]
    assert (g["runs"], g["failed"]) == (101, 1)
    x = g["metrics"]["rms_tip_x_m"]
    assert x["median"] == pytest.approx(50.5e-3) and x["worst"] == 0.1
    assert x["p95"] == pytest.approx(np.percentile(np.arange(1, 101) * 1e-3, 95))
    m = g["metrics"]["theorem1_margin_per_s"]
    assert m["worst"] == 1.0 and m["p95"] == pytest.approx(np.percentile(np.arange(1, 101), 5))
    assert s["failure_reasons"] == {"ValueError: plant state became non-finite": 1}
    assert s["backends"]["python"]["fgds_vs_ctm"] is None
    assert set(s["factors"]) == set(DEFAULT_BOX.varying())


def test_report_writes_pngs_and_one_self_contained_html(tmp_path):
    results = tmp_path / "r.csv"
    results.write_text(HEADER + "".join(format_line(r) for r in rows_where_fgds_wins(6)))
    summary, files = report(results, tmp_path / "rep")
    names = [f.name for f in files]
    assert names == ["error_distribution.png", "error_vs_factors.png", "ratio_ctm_over_fgds.png", "report.html"]
    for f in files[:-1]:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = files[-1].read_text()
    images = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert len(images) == 3 and base64.b64decode(images[0])[:4] == b"\x89PNG"
    assert "http" not in page.replace("<!DOCTYPE html>", "")  # nothing fetched from elsewhere
    assert "in every sample" in page and "in every sample" in format_text(summary, "r.csv")


def test_report_of_an_empty_file_is_an_error(tmp_path):
    results = tmp_path / "r.csv"
    results.write_text(HEADER)
    with pytest.raises(ValueError, match="no finished runs"):
        report(results, tmp_path / "rep")
