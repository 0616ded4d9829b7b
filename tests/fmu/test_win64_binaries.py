"""The win64 binaries of the native FMUs (cross-compiled with mingw-w64 by fgds build-fmus):
each committed FMU carries a 64-bit Windows DLL exporting the FMI 2.0 functions its
linux64 twin exports; where mingw-w64 and wine are installed, tools/win64_check.py loads
and steps each one under wine and compares it with the linux64 binary."""
from __future__ import annotations

import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fgds_fmu.cosim.release import NATIVE_FMUS as NATIVE
from fgds_fmu.fmu import build
from fgds_fmu.fmu.build import build_native_fmu, win64_available

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))

from win64_check import find_wine  # noqa: E402


def pe_exports(dll: bytes) -> tuple[int, int, list[str]]:
    """(machine, characteristics, exported names) of a PE image (Microsoft PE/COFF
    specification: COFF header after the "PE\\0\\0" signature at e_lfanew, the export table
    in data directory 0 of the PE32+ optional header)."""
    assert dll[:2] == b"MZ"
    pe = struct.unpack_from("<I", dll, 0x3C)[0]
    assert dll[pe:pe + 4] == b"PE\0\0"
    machine, n_sections, _, _, _, opt_size, characteristics = struct.unpack_from("<HHIIIHH", dll, pe + 4)
    opt = pe + 24
    assert struct.unpack_from("<H", dll, opt)[0] == 0x20B  # PE32+
    export_rva = struct.unpack_from("<I", dll, opt + 112)[0]
    sections = [struct.unpack_from("<8sIIII", dll, opt + opt_size + 40 * i) for i in range(n_sections)]

    def offset(rva: int) -> int:
        for _, vsize, vaddr, rawsize, rawptr in sections:
            if vaddr <= rva < vaddr + max(vsize, rawsize):
                return rva - vaddr + rawptr
        raise ValueError(f"RVA {rva:#x} in no section")

    e = offset(export_rva)
    n_names, _, names_rva = struct.unpack_from("<III", dll, e + 24)[0], None, struct.unpack_from("<I", dll, e + 32)[0]
    names = []
    for i in range(n_names):
        p = offset(struct.unpack_from("<I", dll, offset(names_rva) + 4 * i)[0])
        names.append(dll[p:dll.index(b"\0", p)].decode())
    return machine, characteristics, names


@pytest.mark.parametrize("name", NATIVE)
def test_each_native_fmu_carries_a_win64_dll_with_the_fmi_exports(name):
    with zipfile.ZipFile(ROOT / "fmus" / f"{name}.fmu") as z:
        dll = z.read(f"binaries/win64/{name}.dll")
    machine, characteristics, names = pe_exports(dll)
    assert machine == 0x8664 and characteristics & 0x2000  # x86-64, IMAGE_FILE_DLL
    fmi = {n for n in names if n.startswith("fmi2")}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2FreeInstance"} <= fmi
    assert len(fmi) == (44 if name == "PSMPlant" else 34)  # as the linux64 binary: + ME for the plant
    assert all(n.startswith("fmi2") or n.startswith("psm_plant_") for n in names)


@pytest.mark.skipif(not (win64_available() and find_wine()), reason="needs mingw-w64 and wine (tools/win64_check.py)")
def test_win64_binaries_step_under_wine_as_the_linux64_ones():
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "win64_check.py"), "--steps", "200"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.count(" pass ") == len(NATIVE), p.stdout


def test_without_mingw_the_staleness_check_skips_only_the_win64_dlls(tmp_path, monkeypatch, assert_same_archive):
    """A machine without the cross compiler builds no win64 DLL: the committed FMU still
    counts as current if everything else is identical, and a real difference still fails."""
    monkeypatch.setattr(build, "win64_available", lambda: False)
    built = build_native_fmu("Trajectory", tmp_path / "a")
    with zipfile.ZipFile(built) as z:
        assert not any(n.startswith("binaries/win64/") for n in z.namelist())
    assert_same_archive(built, ROOT / "fmus" / "Trajectory.fmu", "fmus/Trajectory.fmu")
    other = build_native_fmu("CTMControllerNative", tmp_path / "b")
    with pytest.raises(pytest.fail.Exception, match="stale"):
        assert_same_archive(other, ROOT / "fmus" / "Trajectory.fmu", "fmus/Trajectory.fmu")


def test_a_compile_time_variant_builds_for_linux64_only(tmp_path):
    """tools/bench_dynamics.py's CRBA variant: no win64 DLL, whatever the machine has."""
    fmu = build_native_fmu("Trajectory", tmp_path, defines=("PSM_RIGID_BODY_CRBA",))
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert "binaries/linux64/Trajectory.so" in names and not any(n.startswith("binaries/win64/") for n in names)
    with pytest.raises(ValueError, match="linux64 only"):
        build_native_fmu("Trajectory", tmp_path / "w", defines=("PSM_RIGID_BODY_CRBA",), win64=True)
