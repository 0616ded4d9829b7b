"""The one part of the build that pyproject.toml cannot say: the repository's top-level data
folders become package data of fgds_fmu.

``interfaces/`` (wire contracts) and ``fmus/`` (built FMUs and SSPs) stay where they are in
the repository; setuptools maps them to the packages ``fgds_fmu._data.interfaces`` and
``fgds_fmu._data.fmus``, so the wheel installs them as ``fgds_fmu/_data/<folder>/`` and the
sdist carries them as ``interfaces/`` and ``fmus/`` (its own build does the same mapping).
:mod:`fgds_fmu.resources` finds them in either layout. Everything else is in pyproject.toml.
"""
from setuptools import find_namespace_packages, setup

#: repository folder → package it is installed as (see fgds_fmu.resources)
DATA_FOLDERS = {"interfaces": "fgds_fmu._data.interfaces", "fmus": "fgds_fmu._data.fmus"}

setup(
    packages=find_namespace_packages(include=["fgds_fmu", "fgds_fmu.*"]) + list(DATA_FOLDERS.values()),
    package_dir={package: folder for folder, package in DATA_FOLDERS.items()},
)
