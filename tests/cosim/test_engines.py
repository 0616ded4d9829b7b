"""The SSP files in fmpy's simulate_ssp, libcosim and ECOS against our master.

Every engine is Jacobi (fgds_fmu/cosim/engines.py): its plant integrates each step with
the effort computed one step earlier, where our Gauss-Seidel master steps the controller
first. The tolerances below come from that extra step of loop delay, measured over 10 s at
1 kHz against ``run_master`` (max |Δ| / RMS per joint, fmpy without its first row):

    FGDS   q [rad|m]                 tau j1, j2 [N.m]      tau j3 [N]
    fmpy     9.8e-5 / 1.4e-5           0.027 / 0.0013        3.0 / 0.163
    libcosim 7.3e-5 / 1.2e-5           0.027 / 0.0013        3.0 / 0.163
    ecos     7.3e-5 / 1.2e-5           0.027 / 0.0013        3.0 / 0.163
    CTM
    fmpy     3.5e-4 / 2.1e-4           0.0040 / 0.00062      0.0066 / 0.00053
    libcosim 2.9e-4 / 2.0e-4           0.0025 / 0.00057      0.0066 / 0.00054
    ecos     2.9e-4 / 2.0e-4           0.0025 / 0.00057      0.0066 / 0.00054

* CTM's q differs more than FGDS's: its tracking error is ~10x larger (RMS tip error
  12-30 mm against 1-3 mm), and the delay shifts it by a few per cent.
* FGDS joint 3: in two ~90 ms windows (t = 2.32-2.40 s and 7.31-7.40 s, while the
  insertion joint decelerates near the top of its stroke) the extra delay makes the
  high-gain law oscillate, |Δτ3| up to 3.0 N on 1.7 % of the samples, while q3 moves by
  < 7e-5 m. Hence the loose max on τ3; its RMS and q stay tight. The runs here (5 s)
  include the first window.
* fmpy's connectors start at 0.0 (fmpy/ssp/simulation.py), so its controller's first step
  sees zero state and reference: the first effort is off by up to 0.35 N.m. That row is
  left out of the comparison. libcosim and ECOS propagate the initial outputs, so their
  first effort is the master's (to ECOS's CSV rounding, 1e-6).

Tolerances are 2-3x the measured figures (1.7x for the limit cycle's amplitude).
"""
import importlib.abc
import importlib.metadata
import sys
from functools import cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fgds_fmu.cosim import engines
from fgds_fmu.cosim.engines import ENGINES, EngineError, EngineNotInstalled, run_fmpy_ssp, run_master
from fgds_fmu.cosim.ssp import read_ssp
from fgds_fmu.model.kinematics import tip_position_fast

FMUS = Path(__file__).resolve().parents[2] / "fmus"
SSP = {"FGDS": FMUS / "PSM_FGDS.ssp", "CTM": FMUS / "PSM_CTM.ssp"}
STOP, STEP = 5.0, 1e-3

# law → (q max, q RMS, tau max per joint, tau RMS per joint); see the module docstring.
TOLERANCE = {
    "FGDS": (3e-4, 5e-5, (0.1, 0.1, 5.0), (0.005, 0.005, 0.4)),
    "CTM": (1e-3, 6e-4, (0.02, 0.02, 0.02), (0.002, 0.002, 0.002)),
}


@cache
def _run(engine: str, law: str):
    """The result, or the EngineNotInstalled that says why the engine cannot run."""
    if engine == "master":
        return run_master(SSP[law], STOP, STEP)
    try:
        return ENGINES[engine](SSP[law], STOP, STEP)
    except EngineNotInstalled as exc:
        return exc


def result(engine: str, law: str):
    r = _run(engine, law)
    if isinstance(r, EngineNotInstalled):
        pytest.skip(str(r))
    return r


def joints(data, comp: str, name: str) -> np.ndarray:
    return np.column_stack([data[f"{comp}.{name}[{i}]"] for i in (1, 2, 3)])


def rms_tip_error(data) -> np.ndarray:
    """RMS Cartesian tool-tip error along X, Y, Z (m), from q and q_ref."""
    tip = np.array([tip_position_fast(q) for q in joints(data, "plant", "q")])
    ref = np.array([tip_position_fast(q) for q in joints(data, "trajectory", "q_ref")])
    return np.sqrt(np.mean((tip - ref) ** 2, axis=0))


@pytest.mark.parametrize("engine", sorted(ENGINES))
def test_engine_applies_the_ssd_parameters_and_reproduces_the_trajectory(engine):
    r, m = result(engine, "FGDS"), result("master", "FGDS")
    assert r.dtype.names == m.dtype.names
    assert np.array_equal(r["time"], m["time"])
    # The plant starts at the SSD's q0 (also the FMU's default now, the default scenario's
    # start, tests/cosim/test_default_scenario.py), then moves ~1e-6 in the first step.
    system = read_ssp(SSP["FGDS"])
    system.close()
    plant = next(c for c in system.components if c.name == "plant").parameters
    np.testing.assert_allclose(joints(r, "plant", "q")[0], [plant[f"q0[{i}]"] for i in (1, 2, 3)], atol=1e-5)
    # The trajectory has no inputs: the same in every engine, up to fmpy's accumulated
    # time (1e-12) and ECOS's 6-decimal CSV (5e-7).
    for name in r.dtype.names:
        if name.startswith("trajectory."):
            np.testing.assert_allclose(r[name], m[name], rtol=0, atol=1e-6, err_msg=name)


@pytest.mark.parametrize("law", sorted(SSP))
@pytest.mark.parametrize("engine", sorted(ENGINES))
def test_engine_agrees_with_our_master(engine, law):
    r, m = result(engine, law), result("master", law)
    q_max, q_rms, tau_max, tau_rms = TOLERANCE[law]
    dtau = joints(r, "controller", "tau") - joints(m, "controller", "tau")
    if engine == "fmpy":
        dtau = dtau[1:]  # its first effort comes from zero inputs (module docstring)
    else:
        np.testing.assert_allclose(dtau[0], 0.0, atol=1e-6, err_msg="first effort")
    dq = joints(r, "plant", "q") - joints(m, "plant", "q")
    figures = {"q max": np.abs(dq).max(), "q RMS": np.sqrt(np.mean(dq**2, axis=0)).max(),
               "tau max": np.abs(dtau).max(axis=0), "tau RMS": np.sqrt(np.mean(dtau**2, axis=0))}
    assert figures["q max"] <= q_max, figures
    assert figures["q RMS"] <= q_rms, figures
    assert np.all(figures["tau max"] <= tau_max), figures
    assert np.all(figures["tau RMS"] <= tau_rms), figures


@pytest.mark.parametrize("engine", ["master", *sorted(ENGINES)])
def test_fgds_beats_ctm_on_every_axis_in_every_engine(engine):
    fgds, ctm = rms_tip_error(result(engine, "FGDS")), rms_tip_error(result(engine, "CTM"))
    # At least 3x, as Table II's check (tests/test_closed_loop.py); measured 9-14x over 5 s.
    assert np.all(3 * fgds <= ctm), (fgds, ctm)


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_engine_runs_the_ssp_at_a_step_other_than_the_period(engine):
    """The controller's sample clock (tests/fmu/test_sample_clock.py): at h = 2 ms, twice its
    period, the engine runs the SSP (two samples per step on held inputs) and tracks as at
    1 ms: RMS tip error within 5 % (measured within 1 %, 5 s). (ECOS's adapter,
    fgds_fmu/cosim/engines.py, still refuses such a step, from the time the controller did.)"""
    at_period = result(engine, "FGDS")  # skips when the engine is not installed
    coarse = ENGINES[engine](SSP["FGDS"], STOP, 2 * STEP)
    assert len(coarse) == round(STOP / (2 * STEP)) and np.all(np.isfinite(joints(coarse, "controller", "tau")))
    np.testing.assert_allclose(rms_tip_error(coarse), rms_tip_error(at_period), rtol=0.05)


def test_a_missing_file_is_an_error_naming_the_engine(tmp_path):
    with pytest.raises(EngineError, match="^fmpy failed: .*no SSP file"):
        run_fmpy_ssp(tmp_path / "missing.ssp", STOP, STEP)


class _EcospyWithoutTbb(importlib.abc.MetaPathFinder):
    """``import ecospy`` fails as it does when libecosc.so cannot find libtbb.so.12."""

    def find_spec(self, name, path, target=None):
        if name == "ecospy":
            raise OSError("libtbb.so.12: cannot open shared object file: No such file or directory")
        return None


def test_ecos_without_a_tbb_file_list_is_not_installed(monkeypatch):
    # A tbb distribution without a RECORD (Distribution.files is None) used to end the
    # look-up for libtbb.so.12 with "TypeError: 'NoneType' object is not iterable".
    monkeypatch.delitem(sys.modules, "ecospy", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_EcospyWithoutTbb(), *sys.meta_path])
    monkeypatch.setattr(importlib.metadata, "distribution", lambda name: SimpleNamespace(files=None))
    with pytest.raises(EngineNotInstalled, match="pip install tbb"):
        engines._import_ecospy()
