#!/usr/bin/env python3
"""Benchmark: real-time factor of the PSM closed loop (Trajectory + FGDS controller + plant
FMUs, fmus/PSM_FGDS.ssp, 10 s at 1 kHz) in our master, fmpy's simulate_ssp, libcosim and
ECOS, measured side by side in one run.

    python tools/bench_cosim.py [--reps 5] [--stop-time 10]

Targets (issue 3): >= 50x real time with our master, and our master >= 1.5x faster than
the fastest other engine.

Method: every engine runs the same SSP through its adapter (fgds_fmu/cosim/engines.py; our
master through ``CoSimulation.from_ssp(...).run``), recording the connected outputs. One
short warm-up run per engine is not timed (first imports, first pythonfmu instantiation).
Then, for each of ``--reps`` rounds, every engine in turn runs the full time and a
one-step run; the engines alternate so that machine noise spreads over all of them. RTF
= simulated time / wall time of the full run, set-up included (best and median of the
rounds); µs per macro-step = (full run - one-step run) / (n - 1), i.e. without set-up.

If the master misses a target, the breakdown below the table says where its step goes:
each FMU's fmi2SetReal / fmi2DoStep / fmi2GetReal timed inside the master's loop, the
master's own work (the rest), the FGDS law called directly from Python (the floor of the
pythonfmu controller) and the master's step without the controller's calls (the bound for
any controller, native or not).

The same system with the native C controller (fmus/PSM_FGDS_native.ssp, whose controller
is fmus/FGDSControllerNative.fmu) is benchmarked the same way when that file exists
(SYSTEMS).
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections import defaultdict
from importlib import metadata
from pathlib import Path

import numpy as np

from fgds_fmu.cosim.engines import ENGINES, EngineError
from fgds_fmu.cosim import CoSimError, CoSimulation

FMUS = Path(__file__).resolve().parents[1] / "fmus"
STEP = 1e-3
RTF_TARGET, RATIO_TARGET = 50.0, 1.5
NATIVE_RTF_TARGET = 1000.0  # issue 6: the native controller closed loop
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")


#: system label → (its SSP file, whether its controller is the pythonfmu one); a system
#: whose file is absent gets a "not built" row.
SYSTEMS = {
    "FGDS controller: pythonfmu (fmus/PSM_FGDS.ssp)": (FMUS / "PSM_FGDS.ssp", True),
    "FGDS controller: native C (fmus/PSM_FGDS_native.ssp)": (FMUS / "PSM_FGDS_native.ssp", False),
}


def run_master(ssp, stop_time, step):
    return CoSimulation.from_ssp(ssp).run(stop_time, step)


RUNNERS = {"master (ours)": run_master, **{name: ENGINES[name] for name in ("fmpy", "libcosim", "ecos")}}


def wall(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def bench_system(ssp: Path, stop: float, reps: int) -> dict:
    """name → {"full": [s], "one": [s]} or {"error": message}."""
    n = int(round(stop / STEP))
    out: dict[str, dict] = {}
    for name, run in RUNNERS.items():
        try:
            run(ssp, 0.05, STEP)  # warm-up, not timed
            out[name] = {"full": [], "one": []}
        except (EngineError, CoSimError) as exc:
            out[name] = {"error": str(exc)}
    for _ in range(reps):
        for name, run in RUNNERS.items():
            if "error" not in out[name]:
                out[name]["full"].append(wall(run, ssp, n * STEP, STEP))
                out[name]["one"].append(wall(run, ssp, STEP, STEP))
    return out


def report_system(label: str, times: dict, stop: float) -> dict:
    """Print the table; returns engine → best RTF."""
    n = int(round(stop / STEP))
    print(f"\n{label}: {stop:g} s at {1 / STEP:g} Hz ({n} macro-steps)")
    print(f"  {'engine':14} {'RTF best':>9} {'RTF median':>11} {'µs/step best':>13} {'µs/step median':>15} "
          f"{'set-up ms':>10}")
    best = {}
    for name, t in times.items():
        if "error" in t:
            print(f"  {name:14} {t['error']}")
            continue
        full, one = t["full"], t["one"]
        setup = statistics.median(one)
        best[name] = stop / min(full)
        print(f"  {name:14} {stop / min(full):9.1f} {stop / statistics.median(full):11.1f} "
              f"{(min(full) - min(one)) / (n - 1) * 1e6:13.1f} "
              f"{(statistics.median(full) - setup) / (n - 1) * 1e6:15.1f} {setup * 1e3:10.1f}")
    ours = best.get("master (ours)")
    others = {k: v for k, v in best.items() if k != "master (ours)"}
    if ours is None:
        return best
    verdict = "met" if ours >= RTF_TARGET else "MISSED"
    print(f"  our master: {ours:.1f}x real time (best) -- target >= {RTF_TARGET:g}x: {verdict}")
    if others:
        fastest = max(others, key=lambda k: others[k])
        ratio = ours / others[fastest]
        verdict = "met" if ratio >= RATIO_TARGET else "MISSED"
        print(f"  our master / fastest other ({fastest}): {ratio:.2f}x -- target >= {RATIO_TARGET:g}x: {verdict}")
    return best


class TimedCoSimulation(CoSimulation):
    """Our master with its stepping loop and each FMU's fmi2SetReal / fmi2DoStep /
    fmi2GetReal timed; hooks into the master's ``_functions`` and ``_loop``
    (fgds_fmu/cosim/master.py)."""

    def __init__(self):
        super().__init__()
        self.ns = defaultdict(int)
        self.count = defaultdict(int)
        self.loop_ns = 0

    def _functions(self, comp):
        return tuple(self.timed(f, (comp.name, fn)) for f, fn in zip(super()._functions(comp), CALLS))

    def _loop(self, *args):
        t0 = time.perf_counter_ns()
        result = super()._loop(*args)
        self.loop_ns = time.perf_counter_ns() - t0
        return result

    def timed(self, call, key):
        ns, count, clock = self.ns, self.count, time.perf_counter_ns

        def timed(*args):
            t0 = clock()
            status = call(*args)
            ns[key] += clock() - t0
            count[key] += 1
            return status

        return timed


def timer_cost_ns(calls: int = 200_000) -> tuple[float, float]:
    """What the timing wrapper adds per call: (inside the timed interval, outside it), ns."""
    sim = TimedCoSimulation()

    def noop(*args):
        return 0

    wrapped = sim.timed(noop, "noop")
    t0 = time.perf_counter_ns()
    for _ in range(calls):
        noop(1, 2, 3, 4)
    direct = time.perf_counter_ns() - t0
    t0 = time.perf_counter_ns()
    for _ in range(calls):
        wrapped(1, 2, 3, 4)
    total = time.perf_counter_ns() - t0
    inside = sim.ns["noop"]
    return (inside - direct) / calls, (total - inside) / calls


def law_us_per_call(data: np.ndarray, reps: int) -> float:
    """The FGDS law's step called directly from Python on the inputs of a recorded run, as
    the controller FMU calls it (lists of 3 floats): median µs per call."""
    from fgds_fmu.control import make_controller

    def col(comp, name):
        return np.column_stack([data[f"{comp}.{name}[{i}]"] for i in (1, 2, 3)]).tolist()

    inputs = list(zip(col("plant", "q"), col("plant", "qd"), col("trajectory", "q_ref"), col("trajectory", "qd_ref"),
                      col("trajectory", "qdd_ref"), col("trajectory", "F_e")))
    per_call = []
    for _ in range(reps):
        ctl = make_controller("fgds")
        t0 = time.perf_counter()
        for args in inputs:
            ctl.step(*args)
        per_call.append((time.perf_counter() - t0) / len(inputs) * 1e6)
    return statistics.median(per_call)


def report_breakdown(ssp: Path, stop: float, reps: int, python_controller: bool, untimed_us: float) -> None:
    """Our master's macro-step split into FMI calls per component and the master's own
    work, from the timed run with the shortest loop of ``reps``."""
    n = int(round(stop / STEP))
    runs = []
    for _ in range(reps):
        sim = TimedCoSimulation.from_ssp(ssp)
        assert isinstance(sim, TimedCoSimulation)  # from_ssp is typed as returning the base class
        result = sim.run(stop, STEP)
        runs.append((sim.loop_ns, sim, result))
    loop_ns, sim, result = min(runs, key=lambda r: r[0])
    inside, outside = timer_cost_ns()
    calls = {k: (sim.ns[k] - inside * sim.count[k]) / n / 1e3 for k in sim.ns}
    per_step = sum(sim.count.values()) / n
    loop_us = loop_ns / n / 1e3 - per_step * outside / 1e3
    print(f"\nwhere our master's macro-step goes (best of {reps} timed runs; timer cost removed: "
          f"{inside:.0f} + {outside:.0f} ns per call), µs per macro-step:")
    print(f"  {'component':12} {'set':>7} {'doStep':>8} {'get':>7} {'sum':>8}")
    per = {}
    for name in sim.components:
        us = [calls.get((name, fn), 0.0) for fn in CALLS]
        per[name] = sum(us)
        print(f"  {name:12} {us[0]:7.1f} {us[1]:8.1f} {us[2]:7.1f} {sum(us):8.1f}")
    fmi = sum(per.values())
    print(f"  {'FMI calls':12} {fmi:33.1f}   (raw ctypes calls, status checked by the master)")
    print(f"  {'master own':12} {loop_us - fmi:33.1f}   (gathering inputs with numpy, two buffer snapshots, the "
          "loop)")
    print(f"  {'loop total':12} {loop_us:33.1f}   (untimed run: {untimed_us:.1f}; the difference is what the "
          "timer-cost estimate misses)")
    if python_controller:
        law = law_us_per_call(result.data, reps)
        ctl = calls[("controller", "fmi2DoStep")]
        print(f"  FGDS law called directly from Python: {law:.1f} µs/call; the pythonfmu layer adds "
              f"{ctl - law:.1f} µs to the controller's doStep ({ctl:.1f} µs)")
    rest = loop_us - per.get("controller", 0.0)
    print(f"  without the controller's calls (the bound for any controller FMU with this master): "
          f"{rest:.1f} µs/step = {STEP / rest * 1e6:.0f}x real time")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=5, help="timed rounds per engine (best and median are shown)")
    ap.add_argument("--stop-time", type=float, default=10.0, help="simulated time per run (s)")
    args = ap.parse_args()
    versions = []
    for pkg in ("fmpy", "libcosimpy", "ecospy", "pythonfmu"):
        try:
            versions.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{pkg} not installed")
    print(f"Python {platform.python_version()}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f} at start; {', '.join(versions)}")
    for label, (ssp, python_controller) in SYSTEMS.items():
        if not ssp.is_file():
            print(f"\n{label}: not built")
            continue
        times = bench_system(ssp, args.stop_time, args.reps)
        best = report_system(label, times, args.stop_time)
        ours = best.pop("master (ours)", None)
        if ours is not None and (ours < RTF_TARGET or (best and ours < RATIO_TARGET * max(best.values()))):
            t = times["master (ours)"]
            untimed_us = (min(t["full"]) - min(t["one"])) / (int(round(args.stop_time / STEP)) - 1) * 1e6
            report_breakdown(ssp, args.stop_time, args.reps, python_controller, untimed_us)
    native = FMUS / "FGDSControllerNative.fmu"
    if native.is_file():
        import native_loop  # tools/native_loop.py: the all-native loop in a small C host

        us = min(native_loop.run(args.stop_time, STEP)[0] for _ in range(args.reps))
        rtf = STEP * 1e6 / us
        verdict = "met" if rtf >= NATIVE_RTF_TARGET else "MISSED"
        print(f"\nnative closed loop (Trajectory + FGDSControllerNative + PSMPlant) in a C host, no Python per step: "
              f"{us:.2f} µs/step = {rtf:.0f}x real time (best of {args.reps}) -- target >= {NATIVE_RTF_TARGET:g}x: "
              f"{verdict}")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
