"""The ``fgds`` command line, run as a user would."""
import json
import subprocess
import sys

import pytest


def fgds(*args, check=True):
    p = subprocess.run([sys.executable, "-m", "fgds_fmu.cli", *args], capture_output=True, text=True, timeout=300)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def test_table2_json_has_the_promised_layout():
    out = json.loads(fgds("table2", "--json", "--duration", "2").stdout)
    for key in ("ctm", "fgds"):
        assert set(out["paper"][key]) == {"x", "y", "z"}
        assert set(out[key]) == {"x", "y", "z"} and all(isinstance(v, float) for v in out[key].values())
    assert out["paper"]["ctm"] == {"x": 0.0160, "y": 0.0022, "z": 0.0342}


def test_table2_text_prints_both_rows():
    text = fgds("table2", "--duration", "1").stdout
    assert "paper Case I  (CTM)" in text and "this run FGDS" in text and "CTM / FGDS" in text


def test_simulate_writes_csv_and_plot(tmp_path):
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    out = fgds("simulate", "--controller", "pid", "--duration", "0.5", "--out", str(csv), "--plot", str(png)).stdout
    assert "RMS tip error" in out
    assert csv.read_text().startswith("time [s],q_ref[1] [rad]")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args", [
    ["simulate", "--controller", "lqr"], ["simulate", "--duration", "-1"], ["simulate", "--duration", "nan"],
    ["simulate", "--friction-scale", "-2", "--duration", "0.1"], ["table2", "--bogus"], ["nosuchcommand"],
    ["simulate", "--out", "/nonexistent/dir/run.csv", "--duration", "0.01"],
])
def test_bad_arguments_give_one_line_not_a_traceback(args):
    p = fgds(*args, check=False)
    assert p.returncode in (1, 2)
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "error" in p.stderr


@pytest.mark.parametrize("cmd", [[], ["simulate"], ["table2"]])
def test_every_command_has_help(cmd):
    assert "usage" in fgds(*cmd, "--help").stdout
