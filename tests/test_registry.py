"""Every consumer of the control laws knows every law of fgds_fmu.control.registry: a law
registered there and missed by one of them fails here."""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from fgds_fmu.control.registry import NAMES, NATIVE_MODELS, REGISTRY, help_text, law

REPO = Path(__file__).resolve().parents[1]
LAWS = list(REGISTRY.values())


def _choices(parser: argparse.ArgumentParser, command: str, option: str):
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return next(a for a in sub.choices[command]._actions if option in a.option_strings)


@pytest.mark.parametrize("entry", LAWS, ids=NAMES)
def test_the_law_resolves_and_builds_with_its_defaults(entry):
    from fgds_fmu.control import CONTROLLERS, make_controller

    params = entry.params_class()()
    assert dataclasses.is_dataclass(params) and params.period > 0
    assert isinstance(make_controller(entry.name), entry.controller_class())
    assert CONTROLLERS[entry.name] is entry.controller_class()


@pytest.mark.parametrize("entry", LAWS, ids=NAMES)
def test_every_command_line_offers_the_law(entry):
    from fgds_fmu.cli import build_parser

    parser = build_parser()
    assert entry.name in _choices(parser, "simulate", "--controller").choices
    assert entry.name in _choices(parser, "simulate", "--controller").help
    assert entry.name in _choices(parser, "cosim", "--controller").help
    assert entry.name in _choices(parser, "sweep", "--controllers").default.split(",")
    for command in ("hil", "adapter"):
        assert entry.name in _choices(parser, command, "--controller").choices
    assert f"{entry.name}: {entry.summary}" in help_text()


@pytest.mark.parametrize("entry", LAWS, ids=NAMES)
def test_the_sweep_and_its_report_know_the_law(entry):
    from fgds_fmu.sweep.execute import check_controllers
    from fgds_fmu.sweep.report import _controller_order

    assert check_controllers([entry.name]) == (entry.name,)
    assert _controller_order(entry.name)[0] == NAMES.index(entry.name)  # not "unknown, alphabetical"


@pytest.mark.parametrize("entry", LAWS, ids=NAMES)
def test_the_fmu_builds_and_the_cosim_lookup_know_the_law(entry):
    from fgds_fmu.cosim.closed_loop import DIAGNOSTICS, controller_fmu_path
    from fgds_fmu.cosim.release import NATIVE_CONTROLLERS
    from fgds_fmu.fmu.build import NATIVE_DIR
    from fgds_fmu.fmu.controller_build import MODEL_NAMES
    from fgds_fmu.fmu.controller_slave import DESCRIPTIONS, OUTPUTS, OUTPUTS_OF, PARAMS
    from fgds_fmu.result_table import DIAGNOSTICS as RESULT_DIAGNOSTICS

    assert MODEL_NAMES[entry.name] == entry.fmu_model
    assert PARAMS[entry.name] is entry.params_class()
    assert DESCRIPTIONS[entry.name].startswith(entry.fmu_summary)
    assert OUTPUTS_OF[entry.name] == ("tau", *entry.diagnostics)
    for name in entry.diagnostics:  # each diagnostic has FMU units and result units
        assert name in OUTPUTS and name in RESULT_DIAGNOSTICS and name in DIAGNOSTICS
        assert RESULT_DIAGNOSTICS[name].units == tuple(OUTPUTS[name][0]), name  # the FMU's, per joint
    path = controller_fmu_path(entry.name, REPO / "fmus")
    assert path.name == entry.fmu_file and path.is_file()
    if entry.native_model:
        assert entry.native_model in NATIVE_CONTROLLERS
        assert (NATIVE_DIR / entry.native_model / "config.h").is_file()
        assert (REPO / "fmus" / entry.native_fmu_file).is_file()


def test_the_native_models_are_those_of_the_registry():
    from fgds_fmu.cosim.release import NATIVE_CONTROLLERS

    assert NATIVE_CONTROLLERS == NATIVE_MODELS == tuple(e.native_model for e in LAWS if e.native_model)


def test_an_unknown_law_is_a_one_line_value_error():
    with pytest.raises(ValueError, match=r"^unknown controller 'lqr'; choose one of fgds, ctm, pid$"):
        law("lqr")


def test_importing_the_registry_imports_nothing_heavy():
    import subprocess
    import sys

    code = ("import sys, fgds_fmu.control.registry; "
            "print([m for m in ('numpy', 'pinocchio', 'fmpy') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
