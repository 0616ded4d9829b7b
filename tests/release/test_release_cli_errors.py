"""Every non-HIL command fails loudly: one line ``fgds <cmd>: error: ...``, no traceback, exit 2
for a bad argument (argparse's convention, output paths included, checked before any work)
and exit 1 for bad input data (damaged SSP/FMU files, an FMU binary that cannot be loaded)."""
import io
import json
import math
import zipfile

import pytest

from fgds_fmu.resources import fmu_path
from release_helpers import assert_one_line_error, run_fgds

SSP = fmu_path("PSM_FGDS.ssp")
PLANT = fmu_path("PSMPlant.fmu")


def _rewrite_zip(src, dst, change):
    """Copy zip ``src`` to ``dst`` with ``change(name, data) -> data`` applied to every member."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for name in zi.namelist():
            zo.writestr(name, change(name, zi.read(name)))
    return dst


def _truncated_library(name, data):
    return data[: len(data) // 2] if name.startswith("binaries/linux64/") and name.endswith(".so") else data


# -- damaged input files: exit 1 ------------------------------------------------------------------
def test_truncated_ssp(tmp_path):
    bad = tmp_path / "trunc.ssp"
    bad.write_bytes(SSP.read_bytes()[:100_000])  # was: zipfile.BadZipFile traceback
    assert_one_line_error(run_fgds("cosim", "--ssp", bad, "--duration", 0.1), 1, "not an SSP file")


def test_an_fmu_given_as_ssp(tmp_path):
    # was: KeyError "There is no item named 'SystemStructure.ssd' in the archive"
    assert_one_line_error(run_fgds("cosim", "--ssp", PLANT), 1, "no SystemStructure.ssd", "it is an FMU")


def test_malformed_ssd_xml(tmp_path):
    bad = _rewrite_zip(SSP, tmp_path / "xml.ssp",
                       lambda n, d: d[: len(d) // 2] if n == "SystemStructure.ssd" else d)
    assert_one_line_error(run_fgds("cosim", "--ssp", bad), 1, "not a valid SSP file", "XMLSyntaxError")


def test_damaged_ssp_member(tmp_path):
    raw = bytearray(SSP.read_bytes())
    raw[5000:5100] = bytes(100)  # inside a member: the zip directory is intact
    bad = tmp_path / "crc.ssp"
    bad.write_bytes(raw)
    assert_one_line_error(run_fgds("cosim", "--ssp", bad), 1, "damaged SSP file", "CRC")


def test_malformed_model_description(tmp_path):
    bad = _rewrite_zip(PLANT, tmp_path / "md.fmu", lambda n, d: d.replace(b"</fmiModelDescription>", b"")
                       if n == "modelDescription.xml" else d)
    line = assert_one_line_error(run_fgds("cosim", "--controller", "ctm", "--plant", bad), 1, "not a valid FMU")
    assert "md.fmu" in line


def test_fmu_with_a_truncated_shared_library(tmp_path):
    """Was: the process died of SIGBUS mapping the library (exit 135, no message)."""
    bad = _rewrite_zip(PLANT, tmp_path / "so.fmu", _truncated_library)
    assert_one_line_error(run_fgds("cosim", "--controller", "ctm", "--plant", bad, "--duration", 0.1), 1,
                          "so.fmu", "binaries/linux64/PSMPlant.so", "truncated")


def test_ssp_holding_an_fmu_with_a_truncated_shared_library(tmp_path):
    def change(name, data):
        return _rewrite_zip_bytes(data, _truncated_library) if name == "resources/PSMPlant.fmu" else data

    bad = _rewrite_zip(SSP, tmp_path / "so.ssp", change)
    assert_one_line_error(run_fgds("cosim", "--ssp", bad, "--duration", 0.1), 1, "PSMPlant.so", "truncated")


def _rewrite_zip_bytes(data, change):
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as zi, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zo:
        for name in zi.namelist():
            zo.writestr(name, change(name, zi.read(name)))
    return out.getvalue()


def test_a_library_that_kills_its_loader_is_caught_by_the_probe(tmp_path):
    """Past the header check, the library is loaded in a child process first: a crash there
    (the truncated library, loaded without the check) is a message, not our death."""
    from fgds_fmu.fmu.instance import _probe, elf_problem

    with zipfile.ZipFile(PLANT) as z:
        data = z.read("binaries/linux64/PSMPlant.so")
    assert elf_problem(data) is None
    lib = tmp_path / "PSMPlant.so"
    lib.write_bytes(data[: len(data) // 2])
    assert elf_problem(lib.read_bytes()).startswith("truncated")
    assert "SIGBUS" in _probe(lib) or "SIGSEGV" in _probe(lib)
    (tmp_path / "junk.so").write_bytes(b"not a library")
    assert elf_problem(b"not a library") == "not an ELF shared library"
    assert _probe(tmp_path / "junk.so").startswith("cannot be loaded: OSError")


def test_missing_input_files_exit_1(tmp_path):
    assert_one_line_error(run_fgds("cosim", "--ssp", tmp_path / "none.ssp"), 1, "no SSP file at")
    assert_one_line_error(run_fgds("cosim", "--controller", tmp_path / "none.fmu"), 1, "no FMU at")
    assert_one_line_error(run_fgds("report", tmp_path / "none.csv", "--out-dir", tmp_path / "r"), 1,
                          "No such file")


# -- outputs are checked before the work: exit 2, nothing run ----------------------------------------
@pytest.mark.parametrize("args, needle", [
    (["simulate", "--out", "/nonexistent/dir/run.csv"], "does not exist"),
    (["simulate", "--plot", "/nonexistent/dir/run.png"], "does not exist"),
    (["simulate", "--plot", "{tmp}/run.xyz"], "unknown figure format"),
    (["simulate", "--out", "{tmp}"], "is a folder"),
    (["simulate", "--out", "{tmp}/file.txt/run.csv"], "does not exist"),
    (["cosim", "--out", "/nonexistent/dir/c.csv"], "does not exist"),
    (["cosim", "--plot", "{tmp}/c.bogus"], "unknown figure format"),
    (["sweep", "--out", "/nonexistent/dir/r.csv", "--workers", "0"], "does not exist"),
    (["report", "{tmp}/file.txt", "--out-dir", "{tmp}/file.txt/rep"], "cannot write there"),
    (["build-fmus", "--out-dir", "{tmp}/file.txt/fmus"], "cannot write there"),
])
def test_unwritable_outputs_are_refused_before_the_run(tmp_path, args, needle):
    (tmp_path / "file.txt").write_text("x")
    p = run_fgds(*[a.format(tmp=tmp_path) for a in args], "--duration", 600) if args[0] in (
        "simulate", "cosim", "sweep") else run_fgds(*[a.format(tmp=tmp_path) for a in args])
    # A 600 s run would time the test out: it must fail before running.
    assert_one_line_error(p, 2, needle)
    assert p.stdout == ""
    assert sorted(x.name for x in tmp_path.iterdir()) == ["file.txt"]


# -- argument errors exit 2 --------------------------------------------------------------------------
@pytest.mark.parametrize("args, needle", [
    (["table2", "--duration", "0.001"], "too short"),  # was: nan in the table, NaN in --json
    (["simulate", "--duration", "0.0005"], "shorter than one control period"),
    (["simulate", "--friction-scale", "-2"], ">= 0"),
    (["simulate", "--controller", "pid", "--k1-max", "20"], "only for --controller fgds"),
    (["simulate", "--k1-max", "1,2"], "one value or three"),
    (["simulate", "--period", "0.01", "--duration", "0.1"], "--k1-max"),  # was: advice no flag could follow
    (["simulate", "--k1-min", "1", "--duration", "0.1"], "Theorem 1"),
    (["cosim", "--ssp", "x.ssp", "--plant", "y.fmu"], "not both"),
    (["cosim", "--ssp", str(SSP).replace("FGDS", "CTM"), "--k1-max", "20"], "no parameter k1_max[1]"),
    (["sweep", "--box", "mass_scale=2:1", "--workers", "0"], "min 2 > max 1"),  # was: exit 1
    (["sweep", "--controllers", "fgds,lqr", "--workers", "0"], "unknown controller"),  # was: exit 1
    (["sweep", "--period", "1", "--duration", "0.5", "--workers", "0"], "longer than --duration"),
])
def test_argument_errors_exit_2(tmp_path, args, needle):
    p = run_fgds(*args, cwd=tmp_path)
    assert_one_line_error(p, 2, needle)
    assert list(tmp_path.iterdir()) == []


def test_build_fmus_of_an_installed_package_needs_an_out_dir(monkeypatch, capsys):
    from fgds_fmu import cli, resources

    monkeypatch.setattr(resources, "checkout_dir", lambda kind: None)
    assert cli.main(["build-fmus"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "give --out-dir" in err


def test_an_unexpected_exception_is_one_line_too(monkeypatch, capsys):
    from fgds_fmu import cli

    def broken(args):
        raise TypeError("a bug\nover two lines")

    monkeypatch.setattr(cli, "cmd_table2", broken)
    assert cli.main(["table2"]) == 1
    err = capsys.readouterr().err
    assert err == ("fgds table2: error: unexpected TypeError: a bug over two lines "
                   "(FGDS_TRACEBACK=1 shows the traceback)\n")


# -- what works now ----------------------------------------------------------------------------------
def test_table2_json_is_strict_json():
    p = run_fgds("table2", "--duration", 0.1, "--json")
    assert p.returncode == 0, p.stderr

    def refuse(name):
        raise AssertionError(f"{name} in the JSON")

    out = json.loads(p.stdout, parse_constant=refuse)
    assert all(math.isfinite(v) and v > 0 for v in out["ratio_ctm_over_fgds"].values())


def test_json_dumps_writes_null_for_non_finite_values():
    from fgds_fmu.cli import json_dumps

    assert json.loads(json_dumps({"a": [math.nan, 1.0], "b": {"c": math.inf}})) == {"a": [None, 1.0], "b": {"c": None}}


def test_cosim_step_sets_the_controller_period():
    """Was: --step 5e-4 failed with 'fmi2DoStep returned Discard' (period parameter 1 ms)."""
    p = run_fgds("cosim", "--step", 5e-4, "--duration", 0.05)
    assert p.returncode == 0, p.stderr
    assert "100 steps of 0.5 ms" in p.stdout and "PSM_FGDS.ssp (shipped)" in p.stdout


def test_cosim_runs_the_shipped_fmus_by_law_name_with_fgds_gains():
    p = run_fgds("cosim", "--controller", "fgds", "--duration", 0.05, "--k1-max", "30,30,20", "--epsilon", 1.2)
    assert p.returncode == 0, p.stderr
    assert "FGDSController.fmu + PSMPlant.fmu" in p.stdout


def test_simulate_gains_make_a_slow_period_possible(tmp_path):
    p = run_fgds("simulate", "--period", 0.01, "--duration", 0.2, "--k1-max", 15, "--out", tmp_path / "r.csv")
    assert p.returncode == 0, p.stderr
    assert "20 steps of 10 ms" in p.stdout and (tmp_path / "r.csv").read_text().count("\n") == 21
