"""The sdist and the wheel carry the wire contracts (interfaces/) and the built FMUs and SSPs
(fmus/) as package data (fgds_fmu/_data/...), with every module of the package. The wheel is
built the way pip builds it from the sdist (as ``python -m build`` does), so both are checked.
tools/wheel_smoke.sh then installs a wheel and runs every command (in .ci/run)."""
import shutil
import subprocess
import sys
import tarfile
import zipfile

import pytest

from release_helpers import REPO

#: What a build needs from the checkout (setup.py maps interfaces/ and fmus/ into the package).
SOURCES = ("pyproject.toml", "setup.py", "README.md", "fgds_fmu", "interfaces", "fmus")
DATA = {"interfaces": ("*.json", "*.dbc", "*.md"), "fmus": ("*.fmu", "*.ssp")}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(sdist member names, wheel member names), built from a copy of the sources."""
    tmp = tmp_path_factory.mktemp("build")
    src = tmp / "src"
    src.mkdir()
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "_data"))
        else:
            shutil.copy2(path, src / name)
    sdist_dir, wheel_dir = tmp / "sdist", tmp / "wheel"
    p = subprocess.run([sys.executable, "-c", "import sys, setuptools.build_meta as b; "
                        "print(b.build_sdist(sys.argv[1]))", str(sdist_dir)],
                       cwd=src, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    sdist = sdist_dir / p.stdout.strip().splitlines()[-1]
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--disable-pip-version-check",
                        "-w", str(wheel_dir), str(sdist)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    (wheel,) = wheel_dir.glob("fgds_fmu-*.whl")
    with tarfile.open(sdist) as t:
        sdist_names = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    with zipfile.ZipFile(wheel) as z:
        wheel_names = set(z.namelist())
        entry_points = next(z.read(n).decode() for n in wheel_names if n.endswith("entry_points.txt"))
    return sdist_names, wheel_names, entry_points


def _shipped(kind):
    return sorted(p.name for pattern in DATA[kind] for p in (REPO / kind).glob(pattern))


@pytest.mark.parametrize("kind", sorted(DATA))
def test_the_wheel_carries_the_data_as_package_data(built, kind):
    _, wheel, _ = built
    files = _shipped(kind)
    assert files, f"nothing in {kind}/"
    missing = [f for f in files if f"fgds_fmu/_data/{kind}/{f}" not in wheel]
    assert missing == []
    assert not any(n.startswith(f"{kind}/") for n in wheel)  # inside the package, not top level


@pytest.mark.parametrize("kind", sorted(DATA))
def test_the_sdist_carries_the_data_in_the_repository_layout(built, kind):
    sdist, _, _ = built
    assert [f for f in _shipped(kind) if f"{kind}/{f}" not in sdist] == []
    assert "setup.py" in sdist and "pyproject.toml" in sdist


def test_the_wheel_has_every_module_and_the_c_sources(built):
    _, wheel, entry_points = built
    package = REPO / "fgds_fmu"
    wanted = sorted(str(p.relative_to(REPO)) for ext in ("*.py", "*.c", "*.h") for p in package.rglob(ext)
                    if "__pycache__" not in p.parts)
    assert [w for w in wanted if w not in wheel] == []
    assert "fgds_fmu/resources.py" in wheel
    assert "fgds = fgds_fmu.cli:main" in entry_points
    assert not any(n.startswith(("tests/", "tools/")) for n in wheel)
