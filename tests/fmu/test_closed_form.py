"""The generated closed-form dynamics of the native FMUs (fgds_fmu/fmu/native/psm/
psm_closed_form.c, tools/gen_dynamics.py) against pinocchio and against the spatial-algebra
CRBA + Newton-Euler C code it replaced (still built with -DPSM_RIGID_BODY_CRBA); the
generator's staleness check of it and of the Python plant's fgds_fmu/model/closed_form.py
(compared with pinocchio in tests/test_model.py).

Both C variants are compiled here from the package's sources into small test libraries; the
FMUs use the default (closed-form) one, which the FMU tests exercise through the plant.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fgds_fmu.model.parameters import GRAVITY, NOMINAL_INERTIA, TRUE_INERTIA, Body, InertialParams
from fgds_fmu.model.rigid_body import RigidBodyModel
from random_inertia import random_inertia

ROOT = Path(__file__).resolve().parents[2]
NATIVE = ROOT / "fgds_fmu" / "fmu" / "native"


class BodyParams(ctypes.Structure):
    """BodyParams of psm_rigid_body.h."""
    _fields_ = [("mass", ctypes.c_double), ("com", ctypes.c_double * 3), ("inertia", ctypes.c_double * 6)]


def _compile(tmp: Path, name: str, defines: tuple[str, ...]) -> ctypes.CDLL:
    out = tmp / f"{name}.so"
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fPIC", "-shared",
           *defines, f"-I{NATIVE / 'src'}", f"-I{NATIVE / 'psm'}",
           str(NATIVE / "psm" / "psm_rigid_body.c"), str(NATIVE / "psm" / "psm_closed_form.c"),
           "-o", str(out), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(out))
    lib.psm_rigid_body_energy.restype = ctypes.c_double
    return lib


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("closed_form")
    return {"closed_form": _compile(tmp, "closed_form", ()),
            "crba": _compile(tmp, "crba", ("-DPSM_RIGID_BODY_CRBA",))}


class NativeRigidBody:
    """psm_rigid_body_setup / _terms / _energy of one compiled variant."""

    def __init__(self, lib, params: InertialParams, mass_scale=1.0, counterweight_scale=1.0, gravity=GRAVITY):
        self.lib = lib
        self.buf = ctypes.create_string_buffer(1 << 14)  # PsmRigidBody is ~1.1 kB
        bodies = (BodyParams * 4)()
        for i, name in enumerate(("yaw", "pitch", "carriage", "counterweight")):
            b: Body = getattr(params, name)
            ii = b.inertia
            bodies[i] = BodyParams(b.mass, (ctypes.c_double * 3)(*b.com),
                                   (ctypes.c_double * 6)(ii[0][0], ii[1][1], ii[2][2], ii[0][1], ii[0][2], ii[1][2]))
        d = ctypes.c_double
        lib.psm_rigid_body_setup(self.buf, bodies, d(params.carriage_com), d(params.counterweight_com),
                                 d(mass_scale), d(counterweight_scale), d(gravity))

    def terms(self, q, qd):
        h, nle = (ctypes.c_double * 9)(), (ctypes.c_double * 3)()
        self.lib.psm_rigid_body_terms(self.buf, (ctypes.c_double * 3)(*q), (ctypes.c_double * 3)(*qd), h, nle)
        return np.array(h[:]).reshape(3, 3), np.array(nle[:])

    def energy(self, q, qd) -> float:
        return self.lib.psm_rigid_body_energy(self.buf, (ctypes.c_double * 3)(*q), (ctypes.c_double * 3)(*qd))


def _random_state(rng):
    q = np.array([rng.uniform(-1.6, 1.6), rng.uniform(-0.9, 0.9), rng.uniform(-0.05, 0.30)])
    qd = rng.normal(scale=[2.0, 2.0, 0.5])
    return q, qd


def _close(a, b, tol=1e-12):
    """Equal to tol relative to the larger magnitude (and to tol absolute near zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.max(np.abs(a))), float(np.max(np.abs(b))))
    return float(np.max(np.abs(a - b))) <= tol * scale


@pytest.mark.parametrize("params_name", ["true", "nominal", "random"])
def test_closed_form_equals_pinocchio_and_crba(libs, params_name):
    """H and V + G of the closed form agree with pinocchio's CRBA/RNEA and with the C
    spatial-algebra code to 1e-12 at 200 random states, for the true, the nominal and
    random (fully populated) parameter sets, with mass and counterweight scaling."""
    rng = np.random.default_rng(12)
    for trial in range(4 if params_name == "random" else 1):
        params = {"true": TRUE_INERTIA, "nominal": NOMINAL_INERTIA}.get(params_name) or random_inertia(rng)
        ms, cs = (1.0, 1.0) if trial == 0 else (rng.uniform(0.7, 1.4), rng.uniform(0.7, 1.4))
        g = GRAVITY if trial < 2 else rng.uniform(5.0, 12.0)
        pin_model = RigidBodyModel(params.scaled(ms, cs), g)
        cf = NativeRigidBody(libs["closed_form"], params, ms, cs, g)
        crba = NativeRigidBody(libs["crba"], params, ms, cs, g)
        for _ in range(50):
            q, qd = _random_state(rng)
            h_ref, n_ref = pin_model.mass_matrix(q), pin_model.nonlinear_effects(q, qd)
            e_ref = pin_model.kinetic_energy(q, qd) + pin_model.potential_energy(q)
            for impl in (cf, crba):
                h, n = impl.terms(q, qd)
                assert _close(h, h_ref) and _close(n, n_ref), (params_name, q, qd, h - h_ref, n - n_ref)
                assert math.isclose(impl.energy(q, qd), e_ref, rel_tol=1e-12, abs_tol=1e-12)
            h_cf, _ = cf.terms(q, qd)
            assert np.array_equal(h_cf, h_cf.T)


def test_closed_form_detects_a_wrong_parameter(libs):
    """The comparison above can fail: one centre-of-mass coordinate of the pitch body moved by
    1 mm changes the closed form's H and G by far more than the tolerance."""
    rng = np.random.default_rng(3)
    params = TRUE_INERTIA
    moved = replace(params, pitch=replace(params.pitch, com=(params.pitch.com[0] + 1e-3, *params.pitch.com[1:])))
    a, b = NativeRigidBody(libs["closed_form"], params), NativeRigidBody(libs["closed_form"], moved)
    q, qd = _random_state(rng)
    (ha, na), (hb, nb) = a.terms(q, qd), b.terms(q, qd)
    assert not (_close(ha, hb, 1e-6) and _close(na, nb, 1e-6))


@pytest.mark.parametrize("params_name", ["true", "random"])
def test_python_closed_form_is_the_c_closed_form(libs, params_name):
    """The Python plant's closed form (fgds_fmu/model/closed_form.py, PSMPlant's H, V + G and
    energy) is the C plant's bit for bit — the same expressions in the same order, and no FMA
    contraction in ISO C99 mode — and the spatial-algebra CRBA + Newton-Euler C code's to
    1e-12, at 100 random states per parameter set, with mass, counterweight and gravity
    scaling (the coefficients of InertialParams.scaled equal the C setup's scaling)."""
    from fgds_fmu.model.plant import PlantParams, PSMPlant

    rng = np.random.default_rng(44)
    for trial in range(3):
        params = TRUE_INERTIA if params_name == "true" else random_inertia(rng)
        ms, cs, g = (1.0, 1.0, GRAVITY) if trial == 0 else (rng.uniform(0.7, 1.4), rng.uniform(0.0, 3.0),
                                                           rng.uniform(5.0, 12.0))
        # springs off and end stops off: energy() is then the rigid body's alone
        plant = PSMPlant(PlantParams(inertia=params, mass_scale=ms, counterweight_scale=cs, gravity=g,
                                     spring_scale=0.0, hard_stops=False))
        cf = NativeRigidBody(libs["closed_form"], params, ms, cs, g)
        crba = NativeRigidBody(libs["crba"], params, ms, cs, g)
        for _ in range(100):
            q, qd = _random_state(rng)
            h00, h01, h02, h11, h12, h22, n0, n1, n2 = plant.rigid_body.terms(q.tolist(), qd.tolist())
            h, n = np.array([[h00, h01, h02], [h01, h11, h12], [h02, h12, h22]]), np.array([n0, n1, n2])
            h_c, n_c = cf.terms(q, qd)
            assert np.array_equal(h, h_c) and np.array_equal(n, n_c), (params_name, q, qd, h - h_c, n - n_c)
            assert plant.energy(q, qd) == cf.energy(q, qd)
            h_r, n_r = crba.terms(q, qd)
            assert _close(h, h_r) and _close(n, n_r), (params_name, q, qd, h - h_r, n - n_r)
            assert math.isclose(plant.energy(q, qd), crba.energy(q, qd), rel_tol=1e-12, abs_tol=1e-12)


def test_generated_sources_are_up_to_date():
    """psm_closed_form.{h,c} and the Python plant's fgds_fmu/model/closed_form.py are what
    tools/gen_dynamics.py writes from the derivation."""
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_dynamics.py"), "--check"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "closed_form.py are up to date" in p.stdout


def _gen(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(root / "tools" / "gen_dynamics.py"), *args],
                          capture_output=True, text=True, timeout=300, cwd=root)


def test_a_stale_or_missing_python_closed_form_is_told_and_regenerated(tmp_path):
    """In a copy of the generator and the package: --check exits 1 naming a hand-edited or a
    missing closed_form.py (the generator imports fgds_fmu.model, whose plant imports that
    module, and must still run), and a run writes it back byte for byte as committed."""
    for name in ("gen_dynamics.py", "psm_derivation.py"):
        (tmp_path / "tools").mkdir(exist_ok=True)
        shutil.copy2(ROOT / "tools" / name, tmp_path / "tools" / name)
    shutil.copytree(ROOT / "fgds_fmu", tmp_path / "fgds_fmu", ignore=shutil.ignore_patterns("__pycache__", "_data"))
    module = tmp_path / "fgds_fmu" / "model" / "closed_form.py"
    committed = (ROOT / "fgds_fmu" / "model" / "closed_form.py").read_bytes()
    edited = committed.replace(b"k_1*w1 + k_2\n", b"k_1*w1 + k_3\n")  # one coefficient of H00
    assert edited != committed
    module.write_bytes(edited)
    p = _gen(tmp_path, "--check")
    assert p.returncode == 1 and p.stderr.splitlines() == [
        "fgds_fmu/model/closed_form.py is stale: run python tools/gen_dynamics.py"], p.stderr
    module.unlink()
    p = _gen(tmp_path, "--check")
    assert p.returncode == 1 and "closed_form.py is stale" in p.stderr, p.stderr
    p = _gen(tmp_path)
    assert p.returncode == 0, p.stderr
    assert module.read_bytes() == committed
    for name in ("psm_closed_form.h", "psm_closed_form.c"):
        rel = Path("fgds_fmu/fmu/native/psm") / name
        assert (tmp_path / rel).read_bytes() == (ROOT / rel).read_bytes()
