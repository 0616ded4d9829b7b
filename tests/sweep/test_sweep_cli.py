"""``fgds sweep`` and ``fgds report`` as registered by add_commands on a top-level parser."""
import argparse
import json

import pytest

from fgds_fmu.sweep.cli import add_commands
from fgds_fmu.sweep.results import read_rows


def fgds(*argv):
    parser = argparse.ArgumentParser(prog="fgds")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args([str(a) for a in argv])
    return args.func(args)


def test_sweep_then_report_from_the_command_line(tmp_path, capsys):
    out, box = tmp_path / "r.csv", tmp_path / "box.toml"
    box.write_text("mass_scale = [0.8, 1.2]\ninitial_offset = [0, 3]\n")
    argv = ["sweep", "--box-file", box, "--samples", 3, "--seed", 2, "--controllers", "fgds,ctm",
            "--duration", 0.2, "--workers", 0, "--out", out, "--no-progress"]
    assert fgds(*argv) == 0
    assert "6 runs done (0 failed), 0 were already in" in capsys.readouterr().out
    assert fgds(*argv) == 0
    assert "0 runs done (0 failed), 6 were already in" in capsys.readouterr().out
    rows = read_rows(out)[0]
    assert {r["seed"] for r in rows} == {2} and all(0.8 <= r["mass_scale"] <= 1.2 for r in rows)

    assert fgds("report", out, "--out-dir", tmp_path / "rep", "--json") == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 6 and set(summary["backends"]["python"]["controllers"]) == {"fgds", "ctm"}
    assert set(summary["factors"]) == {"mass_scale", "initial_offset"}
    assert fgds("report", out, "--out-dir", tmp_path / "rep") == 0
    text = capsys.readouterr().out
    assert "RMS tip error X [mm]" in text and "report.html" in text and (tmp_path / "rep/report.html").exists()


@pytest.mark.parametrize("argv, message", [
    (["sweep", "--box", "mass_scale=2:1"], "min 2 > max 1"),
    (["sweep", "--box", "weight=1"], "unknown uncertainty factor"),
    (["sweep", "--controllers", "fgds,lqr"], "unknown controller 'lqr'"),
])
def test_bad_input_raises_a_one_line_value_error(tmp_path, argv, message):
    with pytest.raises(ValueError, match=message) as exc:
        fgds(*argv, "--out", tmp_path / "r.csv", "--workers", 0)
    assert "\n" not in str(exc.value)
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("argv", [
    ["sweep", "--samples", "0"], ["sweep", "--seed", "-1"], ["sweep", "--duration", "nan"],
    ["sweep", "--backend", "hil"], ["sweep", "--workers", "2", "--scheduler", "tcp://h:1"],
    ["sweep", "--box", "mass_scale=1", "--box-file", "b.toml"], ["sweep", "--batch-size", "0"], ["report"],
])
def test_bad_options_are_argparse_errors(argv):
    with pytest.raises(SystemExit) as exc:
        fgds(*argv)
    assert exc.value.code == 2


def test_missing_box_file_is_an_os_error(tmp_path):
    with pytest.raises(OSError):
        fgds("sweep", "--box-file", tmp_path / "nope.toml", "--workers", 0, "--out", tmp_path / "r.csv")
