"""fgds_fmu.resources finds the shipped interfaces/ and fmus/ in a checkout and in an installed
package (fgds_fmu/_data/...), and every user of those folders goes through it."""
import subprocess
import sys

import pytest

from fgds_fmu import resources
from release_helpers import REPO, run_fgds


def test_a_checkout_uses_the_top_level_folders():
    assert resources.interfaces_dir() == REPO / "interfaces"
    assert resources.fmu_dir() == REPO / "fmus"
    assert resources.checkout_dir("fmus") == REPO / "fmus"
    assert resources.interface_path("psm_io.json") == REPO / "interfaces" / "psm_io.json"
    assert resources.fmu_path("PSM_FGDS.ssp").is_file()


def test_an_installed_package_uses_its_own_copy(tmp_path, monkeypatch):
    package = tmp_path / "site-packages" / "fgds_fmu"
    for kind, name in (("interfaces", "psm_io.json"), ("fmus", "PSMPlant.fmu")):
        (package / "_data" / kind).mkdir(parents=True)
        (package / "_data" / kind / name).write_text("x")
    monkeypatch.setattr(resources, "_package_dir", lambda: package)
    assert resources.interface_path("psm_io.json") == package / "_data" / "interfaces" / "psm_io.json"
    assert resources.fmu_path("PSMPlant.fmu") == package / "_data" / "fmus" / "PSMPlant.fmu"
    assert resources.checkout_dir("fmus") is None
    with pytest.raises(FileNotFoundError, match="no PSM_FGDS.ssp shipped with fgds-fmu .*it has PSMPlant.fmu"):
        resources.fmu_path("PSM_FGDS.ssp")


def test_bad_names_are_refused():
    with pytest.raises(ValueError, match="unknown data kind"):
        resources.data_dir("models")
    with pytest.raises(ValueError, match="plain file name"):
        resources.interface_path("../pyproject.toml")
    with pytest.raises(FileNotFoundError, match="fgds build-fmus"):
        resources.fmu_path("Nope.fmu")


def test_the_users_of_the_folders_go_through_resources():
    from fgds_fmu.cosim.closed_loop import FMU_DIR
    from fgds_fmu.hil import INTERFACES_DIR

    assert INTERFACES_DIR == resources.interfaces_dir()
    assert FMU_DIR == resources.fmu_dir()
    # No module of the package derives them from its own location any more (hil/plants.py:
    # another engineer's; it still does, see the release notes).
    offenders = []
    for path in (REPO / "fgds_fmu").rglob("*.py"):
        if path.name == "resources.py" or path.parts[-2] == "hil" and path.name == "plants.py":
            continue
        text = path.read_text(encoding="utf-8")
        if '/ "fmus"' in text or '/ "interfaces"' in text:
            offenders.append(str(path.relative_to(REPO)))
    assert offenders == []


def test_version_prints_the_distribution_version():
    version = next(line.split("=", 1)[1].strip().strip('"') for line in (REPO / "pyproject.toml").read_text()
                   .splitlines() if line.startswith("version"))
    p = run_fgds("--version")
    assert p.returncode == 0 and p.stderr == ""
    assert p.stdout.startswith(f"fgds (fgds-fmu) {version}")


def test_version_without_an_installed_distribution(monkeypatch):
    import importlib.metadata

    from fgds_fmu import cli

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    assert cli.version().endswith("(not installed)")


def test_help_imports_nothing_heavy():
    """``fgds --help`` and each non-HIL command's --help stay fast: no numpy, pinocchio,
    python-can, fmpy, dask or matplotlib (measured by tools/bench_cli.py, not here)."""
    code = (
        "import sys\n"
        "from fgds_fmu.cli import main\n"
        "heavy = ('numpy', 'pinocchio', 'can', 'fmpy', 'dask', 'distributed', 'matplotlib', 'tqdm', 'scipy')\n"
        "for argv in ([], ['simulate'], ['table2'], ['cosim'], ['build-fmus'], ['sweep'], ['report']):\n"
        "    try:\n"
        "        main([*argv, '--help'])\n"
        "    except SystemExit as e:\n"
        "        assert e.code == 0, (argv, e.code)\n"
        "    loaded = [m for m in heavy if m in sys.modules]\n"
        "    assert not loaded, (argv, loaded)\n"
        "print('ok')\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0 and p.stdout.endswith("ok\n"), p.stderr


def test_the_listed_hil_commands_are_the_real_ones():
    from fgds_fmu.cli import HIL_COMMANDS, build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")  # every command, HIL built
    real = {a.dest: a.help for a in sub._choices_actions if a.dest in HIL_COMMANDS}
    assert real == HIL_COMMANDS
    lazy = next(a for a in build_parser("simulate")._actions if a.dest == "command")
    assert [a.dest for a in lazy._choices_actions] == [a.dest for a in sub._choices_actions]


def test_hil_help_still_shows_its_options():
    p = run_fgds("hil", "--help")
    assert p.returncode == 0 and "--transport" in p.stdout and "--faults" in p.stdout
    top = run_fgds("--help")
    assert top.returncode == 0 and all(name in top.stdout for name in ("hil", "amp", "adapter", "sweep", "cosim"))
