"""The native build's one source of truth (fgds_fmu/fmu/build.py): start values and C
constants named in config.h come from the Python sources through the generated derived.h,
and model descriptions take their shared text from placeholders."""
from __future__ import annotations

import struct
import subprocess
import zipfile
from pathlib import Path

import pytest

from fgds_fmu.fmu.build import (DERIVED_HEADER, NATIVE_DIR, check_derived_header, derived_constants, derived_header,
                                model_description_xml,
                                read_model_config)
from fgds_fmu.fmu.sampling import SAMPLE_RTOL, SEMANTICS
from fgds_fmu.control import CTMParams, FGDSParams
from fgds_fmu.control.dynamic_surface import K1_BOUND
from fgds_fmu.model.kinematics import DH_ROWS, EFFORT_MAX, Q_MIN, TOOL_OFFSET_DEFAULT
from fgds_fmu.scenario import Scenario

FMUS = Path(__file__).resolve().parents[2] / "fmus"


def test_derived_constants_are_the_python_values():
    c = derived_constants()
    assert [c[f"SCENARIO_Q0_{i}"] for i in (1, 2, 3)] == Scenario().trajectory.sample(0.0)[0].tolist()
    assert c["SAMPLE_RTOL"] == SAMPLE_RTOL
    assert [c[f"PSM_EFFORT_MAX_{i}"] for i in (1, 2, 3)] == EFFORT_MAX.tolist()
    assert [c[f"PSM_Q_MIN_{i}"] for i in (1, 2, 3)] == Q_MIN.tolist()
    assert c["PSM_INSERTION_OFFSET"] == DH_ROWS[2][2] and c["PSM_TOOL_OFFSET"] == TOOL_OFFSET_DEFAULT
    assert c["FGDS_K1_BOUND"] == K1_BOUND and c["FGDS_TAU2"] == FGDSParams().tau2
    assert [c[f"CTM_KP_{i}"] for i in (1, 2, 3)] == list(CTMParams().kp)


def test_the_committed_derived_h_is_what_the_python_sources_give():
    """Stale after a change of a Python constant: run `python tools/gen_c_constants.py`."""
    assert DERIVED_HEADER.read_bytes() == derived_header(derived_constants())
    check_derived_header()


def test_the_build_refuses_a_stale_derived_h(monkeypatch, tmp_path):
    import fgds_fmu.fmu.build as build

    stale = tmp_path / "derived.h"
    stale.write_bytes(DERIVED_HEADER.read_bytes().replace(b"(0.4162)", b"(0.4)"))
    monkeypatch.setattr(build, "DERIVED_HEADER", stale)
    with pytest.raises(ValueError, match="stale or missing: run 'python tools/gen_c_constants.py'"):
        build.build_native_fmu("CTMControllerNative", tmp_path / "out")


def test_native_sources_hold_no_copy_of_the_python_constants():
    """The limits and defaults that derived.h names are not written out again in C."""
    for path in sorted(NATIVE_DIR.glob("*/*.[ch]")):
        if path == DERIVED_HEADER:
            continue
        text = path.read_text()
        for copy in ("-0.4318)", "{-1.588, -0.925025", "= 2.0;", "= 1.25;", "3.316101,", "9.877926,"):
            assert copy not in text, f"{path.relative_to(NATIVE_DIR)} holds {copy!r}"



def test_every_plant_parameter_starts_at_a_python_value_not_a_literal():
    """PSMPlant's table names a derived.h constant for every Real parameter; only the
    initial velocities (the scenario starts at rest) are literal zeros."""
    import re
    text = (NATIVE_DIR / "PSMPlant" / "config.h").read_text()
    literal = [m.group(1) for m in re.finditer(
        r'X\(Real, [^,]+, "([^"]+)", parameter, fixed, "[^"]*", (-?[0-9][0-9.eE+-]*),', text)]
    assert literal == ["qd0[1]", "qd0[2]", "qd0[3]"]


def test_the_native_controllers_nominal_model_is_the_python_one():
    """psm_nominal_model() holds no number of its own: NOMINAL_* of derived.h."""
    import re
    from fgds_fmu.model.parameters import GRAVITY, NOMINAL_INERTIA
    text = (NATIVE_DIR / "controller" / "psm_controller.c").read_text()
    body = text[text.index("void psm_nominal_model"):text.index("psm_rigid_body_setup(rb, NOMINAL")]
    assert not re.search(r"[^A-Z_0-9][0-9]+\.[0-9]", body), body
    constants = derived_constants()
    assert constants["NOMINAL_PITCH_COM_3"] == NOMINAL_INERTIA.pitch.com[2]
    assert constants["NOMINAL_COUNTERWEIGHT_IZZ"] == NOMINAL_INERTIA.counterweight.inertia[2][2]
    assert constants["NOMINAL_GRAVITY"] == GRAVITY

def test_c_reads_the_same_doubles_from_derived_h(tmp_path):
    """Compile a program printing each macro's bytes; they equal the Python doubles'."""
    constants = derived_constants()
    (tmp_path / "derived.h").write_bytes(derived_header(constants))
    names = sorted(constants)
    body = "\n".join(f'    {{ double x = {n}; unsigned char b[8]; memcpy(b, &x, 8); '
                     f'for (int i = 0; i < 8; i++) printf("%02x", b[i]); printf("\\n"); }}' for n in names)
    (tmp_path / "p.c").write_text(f'#include <stdio.h>\n#include <string.h>\n#include "derived.h"\n'
                                  f"int main(void) {{\n{body}\n    return 0;\n}}\n")
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(tmp_path),
                    str(tmp_path / "p.c"), "-o", str(tmp_path / "p")], check=True, capture_output=True)
    out = subprocess.run([str(tmp_path / "p")], check=True, capture_output=True, text=True).stdout.split()
    assert out == [struct.pack("<d", constants[n]).hex() for n in names]


def test_every_native_fmu_ships_the_derived_header_it_was_built_with():
    expected = DERIVED_HEADER.read_bytes()
    for name in ("PSMPlant", "Trajectory", "FGDSControllerNative", "CTMControllerNative"):
        with zipfile.ZipFile(FMUS / f"{name}.fmu") as z:
            assert z.read("sources/derived.h") == expected, name


def test_plant_q0_starts_name_the_derived_constants():
    text = (NATIVE_DIR / "PSMPlant" / "config.h").read_text()
    for i in (1, 2, 3):
        assert f'"q0[{i}]", parameter, fixed, "{("rad", "rad", "m")[i - 1]}", SCENARIO_Q0_{i},' in text
    config = read_model_config(NATIVE_DIR / "PSMPlant")
    starts = {v.name: float(v.start) for v in config.variables if v.name.startswith("q0[")}
    assert list(starts.values()) == Scenario().trajectory.sample(0.0)[0].tolist()


def test_controller_descriptions_take_the_semantics_from_sampling_py():
    for name in ("FGDSControllerNative", "CTMControllerNative"):
        assert "@SAMPLED_CONTROLLER_SEMANTICS@" in (NATIVE_DIR / name / "config.h").read_text()
        assert SEMANTICS in read_model_config(NATIVE_DIR / name).description


def test_an_unknown_placeholder_or_a_misused_constant_is_refused(tmp_path):
    config = (NATIVE_DIR / "CTMControllerNative" / "config.h").read_text()
    bad = tmp_path / "a"
    bad.mkdir()
    (bad / "config.h").write_text(config.replace("@SAMPLED_CONTROLLER_SEMANTICS@", "@NO_SUCH_TEXT@"))
    with pytest.raises(ValueError, match="unknown placeholder @NO_SUCH_TEXT@"):
        read_model_config(bad)
    traj = (NATIVE_DIR / "Trajectory" / "config.h").read_text()
    worse = tmp_path / "b"
    worse.mkdir()
    (worse / "config.h").write_text(traj.replace('"kind", parameter, fixed, "", 1,',
                                                 '"kind", parameter, fixed, "", SAMPLE_RTOL,'))
    with pytest.raises(ValueError, match="derived constant SAMPLE_RTOL used for a Integer variable"):
        read_model_config(worse)


def test_a_start_of_nomin_is_refused_with_the_variable_named(tmp_path):
    # NOMIN/NOMAX read as "no value": as a start it used to reach the XML writer as None,
    # which failed there with a TypeError ("argument of type 'NoneType' is not iterable").
    config = (NATIVE_DIR / "CTMControllerNative" / "config.h").read_text()
    row = '"q_ref[1]", input, continuous, "rad", 0.0, NOMIN,'
    assert row in config
    bad = tmp_path / "a"
    bad.mkdir()
    (bad / "config.h").write_text(config.replace(row, row.replace("0.0", "NOMIN")))
    with pytest.raises(ValueError, match=r"variable q_ref\[1\] needs a start value"):
        model_description_xml(read_model_config(bad), "{00000000-0000-0000-0000-000000000000}", [])
