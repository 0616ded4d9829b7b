"""The files fgds-fmu ships besides its code: the wire contracts and the built FMUs and SSPs.

The repository keeps them in two top-level folders, ``interfaces/`` (``.dbc``, ``.json``,
``.md``) and ``fmus/`` (``.fmu``, ``.ssp``); a wheel or sdist carries them inside the
package as ``fgds_fmu/_data/interfaces`` and ``fgds_fmu/_data/fmus`` (``setup.py`` maps the
folders to those package names at build time). The functions here find them in either
layout through :mod:`importlib.resources`:

* installed wheel: ``<site-packages>/fgds_fmu/_data/<kind>``;
* source checkout or editable install: ``<repository>/<kind>`` next to the package.

Nothing heavy is imported, so ``fgds --help`` stays fast.
"""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: kind → what it holds
KINDS = {"interfaces": "wire contracts (DBC, Ethernet layout, IO configuration)",
         "fmus": "built FMUs and SSP system files"}
#: Sub-folder of the package holding the data of an installed distribution.
PACKAGE_DATA = "_data"


def _package_dir() -> Path:
    return Path(str(files("fgds_fmu")))


def data_dir(kind: str) -> Path:
    """The folder of ``kind`` ('interfaces' or 'fmus'): the package's own copy when there is
    one (installed wheel), else the repository's top-level folder (checkout, editable
    install). The path is returned even when it does not exist (a checkout before
    ``fgds build-fmus``); :func:`interface_path` and :func:`fmu_path` check the file."""
    if kind not in KINDS:
        raise ValueError(f"unknown data kind {kind!r}; choose one of {', '.join(KINDS)}")
    package = _package_dir()
    installed = package / PACKAGE_DATA / kind
    if installed.is_dir():
        return installed
    return package.parent / kind


def checkout_dir(kind: str) -> Path | None:
    """``<repository>/<kind>`` when fgds_fmu runs from a source checkout, else None (an
    installed wheel: its data is read-only package data)."""
    package = _package_dir()
    if (package / PACKAGE_DATA / kind).is_dir():
        return None
    return package.parent / kind if (package.parent / "pyproject.toml").is_file() else None


def interfaces_dir() -> Path:
    """Folder of the wire contracts (``psm_io.json``, ``qla_can.dbc``, ``qla_ethernet.json``)."""
    return data_dir("interfaces")


def fmu_dir() -> Path:
    """Folder of the built FMUs and SSPs (``PSMPlant.fmu``, ``PSM_FGDS.ssp``, ...)."""
    return data_dir("fmus")


def _existing(kind: str, name: str, hint: str) -> Path:
    if not name or Path(name).name != name:
        raise ValueError(f"{kind} file name must be a plain file name, got {name!r}")
    path = data_dir(kind) / name
    if not path.is_file():
        have = sorted(p.name for p in path.parent.glob("*")) if path.parent.is_dir() else []
        raise FileNotFoundError(f"no {name} shipped with fgds-fmu (looked in {path.parent}"
                                + (f"; it has {', '.join(have)}" if have else "") + f"){hint}")
    return path


def interface_path(name: str) -> Path:
    """Path of a shipped wire-contract file, e.g. ``interface_path("psm_io.json")``;
    FileNotFoundError when it is not there."""
    return _existing("interfaces", name, "")


def fmu_path(name: str) -> Path:
    """Path of a shipped FMU or SSP, e.g. ``fmu_path("PSM_FGDS.ssp")``; FileNotFoundError
    when it is not there (in a checkout: run ``fgds build-fmus``)."""
    return _existing("fmus", name, "; in a checkout run 'fgds build-fmus'")


__all__ = ["KINDS", "PACKAGE_DATA", "checkout_dir", "data_dir", "fmu_dir", "fmu_path", "interface_path",
           "interfaces_dir"]
