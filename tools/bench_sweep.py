#!/usr/bin/env python3
"""Benchmark: sweep throughput (runs per hour) with the in-process loop and with 1 and 2
dask worker processes, side by side in one run, through the real ``fgds_fmu.sweep.sweep``
(planning, batching, streaming, CSV appends included).

    python tools/bench_sweep.py [--samples 12] [--controllers fgds,ctm] [--duration 10]
                                [--backend python|fmu|native] [--configs local,1,2] [--repeat 1]
                                [--baseline DIR [--rounds 2]] [--json]

Every configuration runs the same samples of the default box. Workers are warmed up
(imports, pinocchio models, FMU loading) before the clock starts, so the figures are the
steady state of a long sweep. The CPU time the runs got is printed beside the wall time:
a CPU share well under 100 % means other processes took the cores, and a CPU time per
run that grows with the workers means the cores slow each other down (shared host).

``--baseline DIR`` measures the code of an earlier revision side by side: DIR is a source
tree of it (``git worktree add /tmp/base REV``, or ``git archive REV | tar -x -C DIR``),
with its fmus/. Each round then runs every configuration twice, each time in a fresh
process (and fresh workers) importing ``fgds_fmu`` from this checkout or from DIR, in
alternating order (this, baseline; then baseline, this), and prints each round's ratio of
runs per hour and their range; the same bench code drives both, only the package differs.

Targets: >= 10 000 ten-second runs per hour on the 2-core machine (python and fmu backends;
issue 5), >= 100 000 on the native backend (issue "Speed"), >= 85 % scaling efficiency from
1 to 2 workers. The defaults (24 runs of 10 s per configuration)
take about 2 minutes with the python backend.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import tempfile
import time
from pathlib import Path

#: runs per hour, by backend (the module's docstring)
TARGET_RUNS_PER_HOUR = {"python": 10_000, "fmu": 10_000, "native": 100_000}
TARGET_EFFICIENCY = 0.85


def warm_up(controllers, backend):
    """Pay the one-off costs (imports, model building, FMU unpacking) of a worker."""
    from fgds_fmu.sweep.box import DEFAULT_BOX
    from fgds_fmu.sweep.run import RunSpec, run_one
    from fgds_fmu.sweep.sampling import draw

    for c in controllers:
        row = run_one(RunSpec(draw(DEFAULT_BOX, 0, 0), c, backend, 0, "warm-up", 0.05, 1e-3))
        if row["failed"]:
            raise RuntimeError(f"warm-up run of {c} on the {backend} backend failed: {row['reason']}")


def timed_sweep(args, out: Path, client=None) -> dict:
    """Wall time, runs and CPU time of one sweep into ``out``: in this process, or on the
    cluster of ``client`` (CPU time then summed over its workers)."""
    from fgds_fmu.sweep.box import DEFAULT_BOX
    from fgds_fmu.sweep.execute import sweep

    where = {"scheduler": client.scheduler.address} if client else {"workers": 0}

    def cpu():
        return sum(client.run(time.process_time).values()) if client else time.process_time()

    cpu0, t0 = cpu(), time.perf_counter()
    stats = sweep(DEFAULT_BOX, args.samples, 0, args.controllers, out, backend=args.backend,
                  duration=args.duration, period=args.period, batch_size=args.batch_size, progress=False, **where)
    wall, cpu_s = time.perf_counter() - t0, cpu() - cpu0
    if stats.failed:
        raise RuntimeError(f"{stats.failed} of {stats.ran} runs failed; see {out}")
    return {"wall_s": wall, "runs": stats.ran, "cpu_s": cpu_s}


def bench(args) -> dict:
    """Each configuration ``args.repeat`` times; the fastest repetition counts (the machine
    is shared: a slower one measures the neighbours, not the sweep)."""
    from distributed import Client, LocalCluster

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for config in args.configs:
            n = 0 if config == "local" else int(config)
            with contextlib.ExitStack() as stack:
                client = None
                if n:
                    cluster = stack.enter_context(LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.ERROR))
                    client = stack.enter_context(Client(cluster))
                    client.wait_for_workers(n)
                    client.run(warm_up, args.controllers, args.backend)
                else:
                    warm_up(args.controllers, args.backend)
                reps = [timed_sweep(args, Path(tmp) / f"{config}-{k}.csv", client) for k in range(args.repeat)]
            r = min(reps, key=lambda x: x["wall_s"])
            r.update(label=f"dask, {n} worker{'s' if n > 1 else ''}" if n else "local (in-process loop)",
                     runs_per_hour=r["runs"] / r["wall_s"] * 3600, cpu_s_per_run=r["cpu_s"] / r["runs"],
                     cpu_share=r["cpu_s"] / (r["wall_s"] * max(n, 1)))
            results[config] = r
    out = {"runs_per_config": args.samples * len(args.controllers), "duration_s": args.duration,
           "period_s": args.period, "backend": args.backend, "controllers": args.controllers,
           "cores": os.cpu_count(), "load_average_at_start": args.load, "configs": results}
    if "1" in results and "2" in results:
        out["efficiency_1_to_2"] = results["2"]["runs_per_hour"] / (2 * results["1"]["runs_per_hour"])
    out["best_runs_per_hour"] = max(r["runs_per_hour"] for r in results.values())
    return out


#: The checkout this bench belongs to (its fgds_fmu is "this" code against --baseline).
HERE = Path(__file__).resolve().parent.parent


def child_run(args, tree: Path) -> dict:
    """This bench's figures (``--json``) from a fresh process importing fgds_fmu from ``tree``
    (its dask workers, started by that process, inherit the path)."""
    import subprocess
    import sys

    cmd = [sys.executable, str(Path(__file__).resolve()), "--json", "--samples", str(args.samples),
           "--controllers", ",".join(args.controllers), "--duration", repr(args.duration), "--period",
           repr(args.period), "--backend", args.backend, "--configs", ",".join(args.configs), "--repeat",
           str(args.repeat)]
    if args.batch_size:
        cmd += ["--batch-size", str(args.batch_size)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    probe = subprocess.run([sys.executable, "-c", "import fgds_fmu; print(fgds_fmu.__file__)"], env=env,
                           capture_output=True, text=True, cwd=tree)
    if probe.returncode != 0 or not Path(probe.stdout.strip()).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"fgds_fmu does not import from {tree}: {probe.stdout.strip() or probe.stderr.strip()}")
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    if proc.returncode != 0:
        raise RuntimeError(f"bench in {tree} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout)


def compare(args) -> int:
    """``--baseline``: rounds of (this, baseline) and (baseline, this), each a fresh process."""
    trees = {"this": HERE, "baseline": args.baseline.resolve()}
    runs: dict[str, list[dict]] = {"this": [], "baseline": []}
    for k in range(args.rounds):
        for which in (("this", "baseline") if k % 2 == 0 else ("baseline", "this")):
            runs[which].append(child_run(args, trees[which]))
    if args.json:
        print(json.dumps({"this": runs["this"], "baseline": runs["baseline"], "baseline_dir": str(trees["baseline"])},
                         indent=2))
        return 0
    print(f"bench_sweep: {args.samples * len(args.controllers)} runs of {args.duration:g} s at "
          f"{args.period * 1e3:g} ms ({','.join(args.controllers)}, {args.backend} backend) per configuration; "
          f"{os.cpu_count()} cores, load average {args.load:.2f} at the start; this checkout ({HERE}) against "
          f"--baseline {trees['baseline']}, {args.rounds} rounds, each in fresh processes")
    print(f"{'configuration':<26}{'round':>6}{'this runs/h':>13}{'base runs/h':>13}{'ratio':>8}"
          f"{'CPU s/run':>11}{'base CPU':>10}{'CPU share':>11}")
    for config in args.configs:
        ratios = []
        for k, (new, old) in enumerate(zip(runs["this"], runs["baseline"])):
            a, b = new["configs"][config], old["configs"][config]
            ratios.append(a["runs_per_hour"] / b["runs_per_hour"])
            print(f"{a['label']:<26}{k + 1:>6}{a['runs_per_hour']:>13.0f}{b['runs_per_hour']:>13.0f}"
                  f"{ratios[-1]:>7.2f}x{a['cpu_s_per_run']:>11.3f}{b['cpu_s_per_run']:>10.3f}"
                  f"{100 * a['cpu_share']:>6.0f}/{100 * b['cpu_share']:.0f}%")
        print(f"{'':<26}{'range':>6}  ratio {min(ratios):.2f}x .. {max(ratios):.2f}x")
    print("(ratio: runs per hour of this checkout over the baseline's, in the same round; "
          "CPU share: this/baseline, of the wall time x workers)")
    for which in ("this", "baseline"):
        effs = [r["efficiency_1_to_2"] for r in runs[which] if "efficiency_1_to_2" in r]
        best = max(r["best_runs_per_hour"] for r in runs[which])
        line = f"{which:>8}: best {best:.0f} runs per hour"
        if effs:
            line += f"; scaling efficiency 1 -> 2 workers {100 * min(effs):.1f} .. {100 * max(effs):.1f} %"
        print(line)
    best = max(r["best_runs_per_hour"] for r in runs["this"])
    target = TARGET_RUNS_PER_HOUR[args.backend]
    effs = [r["efficiency_1_to_2"] for r in runs["this"] if "efficiency_1_to_2" in r]
    print(f"target >= {target} runs per hour on the {args.backend} backend: {'met' if best >= target else 'MISSED'}"
          + (f"; >= {100 * TARGET_EFFICIENCY:.0f} % scaling: {'met' if max(effs) >= TARGET_EFFICIENCY else 'MISSED'}"
             if effs else ""))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=12, help="samples per configuration (default 12)")
    p.add_argument("--controllers", default="fgds,ctm", help="comma-separated (default fgds,ctm)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated s per run (default 10)")
    p.add_argument("--period", type=float, default=1e-3, help="control period, s (default 0.001)")
    p.add_argument("--backend", choices=("python", "fmu", "native"), default="python")
    p.add_argument("--batch-size", type=int, help="runs per dask task (default: the sweep's choice)")
    p.add_argument("--configs", default="local,1,2", help="comma-separated: local and/or worker counts")
    p.add_argument("--repeat", type=int, default=1, help="repetitions per configuration, best counts (default 1)")
    p.add_argument("--baseline", type=Path, metavar="DIR",
                   help="also run the sweep code of the source tree DIR (an earlier revision), side by side")
    p.add_argument("--rounds", type=int, default=2, help="with --baseline: rounds of both (default 2)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = p.parse_args(argv)
    args.controllers = [c for c in args.controllers.split(",") if c]
    args.configs = [c for c in args.configs.split(",") if c]
    bad = [c for c in args.configs if c != "local" and not (c.isdigit() and int(c) > 0)]
    if bad:
        p.error(f"--configs: expected 'local' or worker counts, got {bad}")
    if args.repeat < 1 or args.samples < 1:
        p.error("--repeat and --samples must be >= 1")
    if args.baseline is not None:
        if not (args.baseline / "fgds_fmu" / "__init__.py").is_file():
            p.error(f"--baseline {args.baseline}: not a source tree of this project (no fgds_fmu/ there)")
        if args.rounds < 1:
            p.error("--rounds must be >= 1")
    args.load = os.getloadavg()[0]
    if args.baseline is not None:
        return compare(args)

    res = bench(args)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"bench_sweep: {res['runs_per_config']} runs of {args.duration:g} s at {args.period * 1e3:g} ms "
          f"({','.join(args.controllers)}, {args.backend} backend) per configuration; {res['cores']} cores, "
          f"load average {args.load:.2f} at the start")
    print(f"{'configuration':<26}{'wall [s]':>10}{'runs/hour':>12}{'CPU s/run':>11}{'CPU share':>11}")
    for r in res["configs"].values():
        print(f"{r['label']:<26}{r['wall_s']:>10.1f}{r['runs_per_hour']:>12.0f}{r['cpu_s_per_run']:>11.3f}"
              f"{100 * r['cpu_share']:>10.0f}%")
    print("(CPU s/run: CPU time of the executing processes per run; CPU share: of the wall time x workers)")
    if "efficiency_1_to_2" in res:
        e = res["efficiency_1_to_2"]
        print(f"scaling efficiency 1 -> 2 workers: {100 * e:.1f} % (target >= {100 * TARGET_EFFICIENCY:.0f} %: "
              f"{'met' if e >= TARGET_EFFICIENCY else 'MISSED'})")
    best = res["best_runs_per_hour"]
    what = "ten-second runs" if args.duration == 10.0 else f"{args.duration:g} s runs (target is for 10 s runs)"
    target = TARGET_RUNS_PER_HOUR[args.backend]
    print(f"best: {best:.0f} {what} per hour (target >= {target} on the {args.backend} backend: "
          f"{'met' if best >= target else 'MISSED'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
