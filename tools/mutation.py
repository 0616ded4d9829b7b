#!/usr/bin/env python3
"""Mutation testing (mutmut 3) of the safety-relevant modules, one module at a time.

    .venv/bin/pip install mutmut          # not a project dependency: slow, kept off CI
    .venv/bin/python tools/mutation.py                  # every module below
    .venv/bin/python tools/mutation.py sequence crc     # some of them
    .venv/bin/python tools/mutation.py --list           # the modules, functions and tests

Each module is mutated in a scratch project ``mutants/<module>/`` (git-ignored): links to
``fgds_fmu``, ``tests``, ``interfaces`` and ``pyproject.toml`` plus a generated
``setup.cfg`` whose ``[mutmut]`` section names the one file to mutate and the only tests
run against it (the tests of that area, never the whole suite). For the big files only
the safety functions are mutated (mutant-name globs given to ``mutmut run``). Every run is
bounded by ``--timeout`` seconds (``timeout(1)``); mutmut itself kills a mutant whose
tests take far longer than on the unmutated code (counted as killed, "timeout").

It prints one line per module,

    module       killed/total  score   survived  no-tests  not-run

and, below, each surviving mutant as a diff (``mutmut show``). ``killed`` includes
mutants stopped by mutmut's timeout or a crash; ``no-tests`` are mutants no selected test
executes (they survive); ``not-run`` are left over when the time bound cut the run short.
A summary is also written to ``mutants/<module>/summary.json``.
``docs/mutation_testing.md`` has the scores and the explanation of each survivor.
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
WORK = REPO / "mutants"


@dataclass(frozen=True)
class Module:
    path: str                 # file to mutate, relative to the repository
    tests: tuple[str, ...]    # the only tests run against it
    functions: tuple[str, ...] = ()   # mutant-name globs (after the module name); () = all

    @property
    def dotted(self) -> str:
        return self.path[:-3].replace("/", ".")

    def globs(self) -> list[str]:
        return [f"{self.dotted}.{f}" for f in self.functions] or [f"{self.dotted}.*"]


def _methods(cls: str, *names: str) -> tuple[str, ...]:
    return tuple(f"x\u01c1{cls}\u01c1{n}__mutmut_*" for n in names)


def _functions(*names: str) -> tuple[str, ...]:
    return tuple(f"x_{n}__mutmut_*" for n in names)


H = "tests/hil/"
MODULES: dict[str, Module] = {
    "sequence": Module("fgds_fmu/hil/wire/sequence.py",
                       (H + "test_hil_sequence.py", H + "test_sequence_mutants.py")),
    "crc": Module("fgds_fmu/hil/wire/crc.py",
                  (H + "test_hil_crc.py", H + "test_crc_mutants.py")),
    "watchdog": Module(
        "fgds_fmu/hil/amplifier.py",
        (H + "test_hil_amplifier.py", H + "test_watchdog_mutants.py"),
        _methods("EmulatedAmplifier", "_watchdog_expiry", "_trip_watchdog", "_trip",
                 "_check_current", "_integrate_to", "_amp_on", "_set_dac")),
    "adapter": Module(
        "fgds_fmu/hil/adapter.py",
        (H + "test_hil_adapter.py", H + "test_hil_adapter_startup.py",
         H + "test_adapter_mutants.py"),
        _methods("ControllerAdapter", "control", "_supervise", "disable", "re_enable",
                 "_step_controller")),
    "can_codec": Module("fgds_fmu/hil/wire/can_codec.py",
                        (H + "test_hil_can_codec.py", H + "test_hil_can_dbc.py",
                         H + "test_codec_mutants.py")),
    "eth_codec": Module("fgds_fmu/hil/wire/eth_codec.py",
                        (H + "test_hil_eth_codec.py", H + "test_hil_dvrk_captures.py",
                         H + "test_hil_fpga_firmware.py", H + "test_codec_mutants.py",
                         H + "test_eth_codec_mutants.py")),
    "fw_packet": Module("fgds_fmu/hil/wire/fw_packet.py",
                        (H + "test_hil_fpga_firmware.py", H + "test_hil_dvrk_captures.py",
                         H + "test_hil_eth_codec.py", H + "test_codec_mutants.py")),
    "theorem1": Module(
        "fgds_fmu/control/dynamic_surface.py",
        ("tests/test_dynamic_surface.py", "tests/test_theorem1_mutants.py"),
        _functions("check_theorem1", "theorem1_margin") + _methods("FGDSController", "margins")),
    "fuzzy_bounds": Module(
        "fgds_fmu/control/fuzzy.py",
        ("tests/test_fuzzy.py", "tests/test_theorem1_mutants.py", "tests/test_fuzzy_mutants.py"),
        _methods("FuzzyGain", "__init__", "gains")),
    "effort_limits": Module(
        "fgds_fmu/model/plant.py",
        ("tests/test_plant.py", "tests/test_effort_limit_mutants.py"),
        _methods("PSMPlant", "saturate", "_saturated")),
    "dac_limits": Module(
        "fgds_fmu/hil/io_config.py",
        (H + "test_hil_io_config.py", "tests/test_effort_limit_mutants.py"),
        _methods("ActuatorIo", "current_to_dac", "effort_to_dac", "effort_to_current")),
}

KILLED = {"killed", "timeout", "segfault", "caught by type check"}


def _status(code) -> str:
    from mutmut.stats import status_by_exit_code   # mutmut's own reading of exit codes
    return status_by_exit_code[code]


def _prepare(name: str, m: Module) -> Path:
    root = WORK / name
    if root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    for link in ("fgds_fmu", "tests", "interfaces", "fmus", "pyproject.toml"):
        (root / link).symlink_to(REPO / link)
    tests = [t for t in m.tests if (REPO / t).exists()]
    lines = ["[mutmut]", "source_paths = fgds_fmu", f"only_mutate = {m.path}",
             "also_copy =", "    interfaces", "    fmus",
             "pytest_add_cli_args = -p no:cacheprovider -p no:randomly",
             "pytest_add_cli_args_test_selection ="]
    lines += [f"    {t}" for t in tests]
    (root / "setup.cfg").write_text("\n".join(lines) + "\n")
    return root


def _mutmut() -> str:
    exe = Path(sys.executable).with_name("mutmut")
    if not exe.exists():
        sys.exit("mutmut is not installed in this interpreter's environment: "
                 f"{Path(sys.executable).parent / 'pip'} install mutmut")
    return str(exe)


def measure(name: str, m: Module, timeout: int, jobs: int, show: bool,
            previous: dict | None = None) -> dict:
    """Mutate and test; with ``previous`` (a summary.json of this module), test only the
    mutants it left alive or unrun and carry its killed ones over."""
    root = _prepare(name, m)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    targets = m.globs()
    if previous is not None:
        targets = previous["survived"] + previous["no_tests"] + previous["not_run"]
    cmd = ["timeout", "--kill-after=30", str(timeout), _mutmut(), "run",
           "--max-children", str(jobs), *targets]
    with open(root / "run.log", "w") as log:
        rc = subprocess.run(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    meta = root / "mutants" / (m.path + ".meta")
    codes = json.loads(meta.read_text())["exit_code_by_key"] if meta.exists() else {}
    keys = sorted(k for k in codes if any(fnmatch.fnmatchcase(k, g) for g in targets))
    by_status: dict[str, list[str]] = {}
    for k in keys:
        by_status.setdefault(_status(codes[k]), []).append(k)
    killed = sum(len(v) for s, v in by_status.items() if s in KILLED)
    survived = by_status.get("survived", []) + by_status.get("suspicious", [])
    no_tests = by_status.get("no tests", [])
    not_run = by_status.get("not checked", [])
    total = len(keys)
    if previous is not None:
        killed += previous["killed"]
        total = previous["total"]
    summary: dict[str, Any] = {"module": name, "file": m.path, "functions": list(m.functions),
               "tests": list(m.tests), "mutmut_exit": rc, "total": total,
               "retested": previous is not None and len(keys),
               "killed": killed, "survived": survived, "no_tests": no_tests,
               "not_run": not_run, "log": str((root / "run.log").relative_to(REPO))}
    (root / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if show:
        for k in survived + no_tests:
            diff = subprocess.run([_mutmut(), "show", k], cwd=root, capture_output=True,
                                  text=True).stdout
            summary.setdefault("diffs", {})[k] = diff
    return summary


def _line(s: dict) -> str:
    total, killed = s["total"], s["killed"]
    score = f"{100.0 * killed / total:5.1f}%" if total else "   - "
    flag = "" if s["mutmut_exit"] == 0 else f"  (mutmut exit {s['mutmut_exit']}, see {s['log']})"
    return (f"{s['module']:<14} {killed:>4}/{total:<4} {score}  {len(s['survived']):>8}  "
            f"{len(s['no_tests']):>8}  {len(s['not_run']):>7}{flag}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", metavar="MODULE",
                    help=f"some of: {', '.join(MODULES)} (default: all)")
    ap.add_argument("--timeout", type=int, default=1200, help="bound of one module's run, s")
    ap.add_argument("--jobs", type=int, default=2, help="mutants tested at once")
    ap.add_argument("--no-diffs", action="store_true", help="do not print surviving mutants")
    ap.add_argument("--list", action="store_true", help="print the configuration and stop")
    ap.add_argument("--retest", metavar="SUMMARY", type=Path,
                    help="one module only: test just the mutants a previous summary.json of "
                         "it left alive or unrun (after adding tests); its kills carry over")
    args = ap.parse_args(argv)
    names = args.modules or list(MODULES)
    unknown = [n for n in names if n not in MODULES]
    if unknown:
        ap.error(f"unknown module(s) {', '.join(unknown)}; choose from {', '.join(MODULES)}")
    if args.list:
        for n in names:
            m = MODULES[n]
            print(f"{n}: {m.path} [{', '.join(m.functions) or 'all functions'}]\n    tests: "
                  + " ".join(m.tests))
        return 0
    print(f"{'module':<14} killed/total  score   survived  no-tests  not-run", flush=True)
    previous = None
    if args.retest is not None:
        if len(names) != 1:
            ap.error("--retest takes exactly one module")
        previous = json.loads(args.retest.read_text())
        if previous.get("module") != names[0]:
            ap.error(f"{args.retest} is a summary of {previous.get('module')!r}, not {names[0]!r}")
    results = []
    for n in names:
        s = measure(n, MODULES[n], args.timeout, args.jobs, not args.no_diffs, previous)
        results.append(s)
        print(_line(s), flush=True)
    for s in results:
        for k, diff in s.get("diffs", {}).items():
            kind = "no tests" if k in s["no_tests"] else "survived"
            print(f"\n--- {kind}: {k}\n{diff.rstrip()}")
    return 0 if all(s["mutmut_exit"] == 0 and not s["not_run"] for s in results) else 1


if __name__ == "__main__":
    sys.exit(main())
