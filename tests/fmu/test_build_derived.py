"""The native build's one source of truth (fgds_fmu/fmu/build.py): start values and C
constants named in config.h come from the Python sources through the generated derived.h,
and model descriptions take their shared text from placeholders."""
from __future__ import annotations

import struct
import subprocess
import zipfile
from pathlib import Path

import pytest

from fgds_fmu.fmu.build import (NATIVE_DIR, derived_constants, derived_header, model_description_xml,
                                read_model_config)
from fgds_fmu.fmu.sampling import SAMPLE_RTOL, SEMANTICS
from fgds_fmu.scenario import Scenario

FMUS = Path(__file__).resolve().parents[2] / "fmus"


def test_derived_constants_are_the_python_values():
    c = derived_constants()
    assert [c[f"SCENARIO_Q0_{i}"] for i in (1, 2, 3)] == Scenario().trajectory.sample(0.0)[0].tolist()
    assert c["SAMPLE_RTOL"] == SAMPLE_RTOL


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
    expected = derived_header(derived_constants())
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
