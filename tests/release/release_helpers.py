"""Helpers of the release tests (imported as ``release_helpers``): the ``fgds`` command line
run as a user runs it, in a subprocess."""
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

#: Runs ``fgds ARGS...`` after wrapping one function (``module:attr.path``) so that it writes
#: READY to stderr each time it is entered: the test then knows the work has started and
#: sends its signal into it (instead of guessing with a sleep).
_MARKED = r"""
import importlib, sys
target, argv = sys.argv[1], sys.argv[2:]
mod, _, path = target.partition(":")
obj = importlib.import_module(mod)
*owners, name = path.split(".")
for o in owners:
    obj = getattr(obj, o)
orig = getattr(obj, name)
def marked(*a, **k):
    sys.stderr.write("READY\n")
    sys.stderr.flush()
    return orig(*a, **k)
setattr(obj, name, marked)
from fgds_fmu.cli import main
sys.exit(main(argv))
"""


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("FGDS_TRACEBACK", None)
    return env


def run_fgds(*args, cwd=None, timeout=300):
    """``python -m fgds_fmu.cli ARGS`` in a subprocess: CompletedProcess (text)."""
    return subprocess.run([sys.executable, "-m", "fgds_fmu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=_env(), stdin=subprocess.DEVNULL)


def assert_one_line_error(p, rc: int, *needles: str):
    """Exit ``rc``, stderr exactly one line ``fgds <cmd>: error: ...`` holding every needle."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == rc, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("fgds ") and ": error: " in lines[0], lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def interrupt_fgds(target: str, args, sig, ready_count: int = 1, cwd=None, timeout=240):
    """Run ``fgds ARGS`` with ``target`` marked (see _MARKED), send ``sig`` once it has been
    entered ``ready_count`` times; returns (returncode, stdout, stderr without READY lines)."""
    proc = subprocess.Popen([sys.executable, "-c", _MARKED, target, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=cwd, env=_env(), stdin=subprocess.DEVNULL)
    seen, err = 0, []
    deadline = time.monotonic() + timeout
    try:
        while seen < ready_count:
            line = proc.stderr.readline()
            if not line:
                break
            if line.strip() == "READY":
                seen += 1
            else:
                err.append(line)
            assert time.monotonic() < deadline, "the command never got to work"
        assert seen == ready_count, "".join(err)
        time.sleep(0.3)  # well inside the work
        proc.send_signal(sig)
        out, rest = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    err += [ln + "\n" for ln in rest.splitlines() if ln.strip() != "READY"]
    return proc.returncode, out, "".join(err)


__all__ = ["REPO", "assert_one_line_error", "interrupt_fgds", "run_fgds"]
