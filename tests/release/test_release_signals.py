"""SIGINT and SIGTERM on the long-running commands: what was gathered is printed and written,
the exit code is 130 / 143, stderr ends with one ``interrupted`` line and no traceback."""
import signal

import numpy as np
import pytest

from fgds_fmu.sim import read_csv
from release_helpers import interrupt_fgds

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _check_interrupted(rc, out, err, sig, command):
    assert rc == EXIT[sig], (rc, out, err)
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == f"fgds {command}: interrupted ({sig.name})", err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_simulate_writes_what_it_ran(tmp_path, sig):
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    rc, out, err = interrupt_fgds("fgds_fmu.sim:_run", ["simulate", "--duration", 600, "--out", csv, "--plot", png],
                                  sig)
    _check_interrupted(rc, out, err, sig, "simulate")
    assert "(interrupted at t = " in out and f"wrote {csv}" in out and f"wrote {png}" in out
    run = read_csv(csv)
    n = len(run.data)
    assert 1 <= n < 600_000 and f"fgds: {n} steps of 1 ms" in out
    np.testing.assert_allclose(np.diff(run.data["time"]), 1e-3)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cosim_writes_what_it_ran(tmp_path, sig):
    """The controller FMU runs Python in this interpreter: the signal must not be raised
    inside it (it would die with fmi2DoStep Fatal); it is acted on between steps."""
    csv = tmp_path / "c.csv"
    rc, out, err = interrupt_fgds("fgds_fmu.cosim.master:CoSimulation._loop",
                                  ["cosim", "--duration", 600, "--out", csv], sig)
    _check_interrupted(rc, out, err, sig, "cosim")
    assert "Fatal" not in err and "(interrupted at t = " in out and "RMS tip error" in out
    run = read_csv(csv)
    assert 1 <= len(run.data) < 600_000 and np.all(np.isfinite(run.joint("tau")))


def test_table2_exits_143_on_sigterm():
    rc, out, err = interrupt_fgds("fgds_fmu.sim:_run", ["table2", "--duration", 600], signal.SIGTERM)
    _check_interrupted(rc, out, err, signal.SIGTERM, "table2")
