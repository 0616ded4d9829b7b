"""The ``fgds sweep``, ``fgds report`` and ``fgds tune`` subcommands, registered by :func:`add_commands` on
the top-level parser's subparsers. Each command is a few lines over :func:`.execute.sweep`
and :func:`.report.report`; bad input raises ValueError with a one-line message (a bad
argument :class:`fgds_fmu.errors.UsageError`, exit 2). Registering imports nothing heavy."""
from __future__ import annotations

import argparse
import math
import os
import sys

from ..control.registry import NAMES
from ..cli_support import check_output_dir, check_output_file, json_dumps
from ..errors import UsageError


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0 < v < math.inf):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v
    return parse


def cmd_sweep(args) -> int:
    from .box import load_box, parse_box

    try:
        box = parse_box(args.box) if args.box else None
        from .execute import check_controllers

        controllers = check_controllers((c.strip() for c in args.controllers.split(",") if c.strip()),
                                        args.backend)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.period > args.duration:
        raise UsageError(f"--period {args.period:g} s is longer than --duration {args.duration:g} s")
    if box is None:
        box = load_box(args.box_file) if args.box_file else _default_box()
    check_output_file(args.out, "--out")

    from .execute import sweep

    where = (f"the cluster at {args.scheduler}" if args.scheduler else "this process" if args.workers == 0
             else f"{args.workers or os.cpu_count()} local worker processes")

    def announce(stats) -> None:  # once --out is open and locked
        _backup_note(stats, args.out)
        print(f"sweep: {args.samples} samples x {len(controllers)} controllers ({','.join(controllers)}), "
              f"{args.backend} backend, {args.duration:g} s runs, box {box.digest()}, seed {args.seed}, on {where}",
              file=sys.stderr, flush=True)

    try:
        stats = sweep(box, args.samples, args.seed, controllers, args.out, backend=args.backend,
                      duration=args.duration, period=args.period, workers=args.workers, scheduler=args.scheduler,
                      batch_size=args.batch_size, force_new=args.force_new, progress=not args.no_progress,
                      on_start=announce)
    except KeyboardInterrupt as exc:
        partial = getattr(exc, "stats", None)
        if partial is not None:
            print(f"sweep: interrupted: {partial.ran} runs done ({partial.failed} failed) and written to {args.out}, "
                  f"{partial.skipped} were already there, {partial.planned - partial.ran - partial.skipped} not run; "
                  "run the same command again to resume", flush=True)
        raise
    print(f"sweep: {stats.ran} runs done ({stats.failed} failed), {stats.skipped} were already in {args.out}")
    return 0


def _default_box():
    from .box import DEFAULT_BOX

    return DEFAULT_BOX


def _backup_note(stats, out) -> None:
    if stats.backup:
        print(f"sweep: {out} held another sweep: moved to {stats.backup}", file=sys.stderr, flush=True)


def cmd_report(args) -> int:
    check_output_dir(args.out_dir, "--out-dir")
    from .report import format_text, report

    summary, files = report(args.results, args.out_dir)
    if summary.get("duplicate_rows"):
        print(f"fgds report: warning: {args.results} repeats {summary['duplicate_rows']} runs (same sample, "
              "controller and backend; two sweeps wrote it at once?): the first row of each is used",
              file=sys.stderr)
    if args.json:
        print(json_dumps(summary))
    else:
        print(format_text(summary, args.results))
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def _tune_summary(result, args) -> dict:
    from dataclasses import asdict

    from .tune import peak_over_samples

    rows = {}
    for label, ev in result.check.items():
        rows[label] = {"median_tip_error_m": ev.median, "worst_tip_error_m": ev.worst,
                       "peak_effort": peak_over_samples(ev), "failed": ev.failed}
    params = {k: (list(v) if isinstance(v, tuple) else float(v)) for k, v in asdict(result.params).items()}
    best = result.best
    return {"tuned_params": params, "within_effort_budget": best.feasible, "tuning_worst_tip_error_m": best.worst,
            "tuning_effort_excess": best.excess, "candidates": result.evaluations,
            "theorem1_margins_per_s": result.theorem1, "effort_budget": result.budget,
            "check_effort_budget": result.check_budget, "check": rows,
            "settings": {"samples": args.samples, "check_samples": args.check_samples, "seed": args.seed,
                         "duration_s": args.duration, "evaluations": args.evaluations}}


def cmd_tune(args) -> int:
    from pathlib import Path

    from .box import DEFAULT_BOX, load_box, parse_box
    from .execute import dask_client
    from .tune import Runner, tune

    try:
        box = parse_box(args.box) if args.box else (load_box(args.box_file) if args.box_file else DEFAULT_BOX)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.out:
        if Path(args.out).exists() and not args.force:
            raise UsageError(f"--out {args.out}: exists; give --force to replace it")
        check_output_file(args.out, "--out")
    print(f"tune: FGDS over {args.samples} samples of box {box.digest()} (seed {args.seed}), {args.duration:g} s "
          f"runs, at most {args.evaluations} candidates; check on {args.check_samples} fresh samples", flush=True)

    def progress(i, cost, best):
        if not args.quiet and (i == 1 or i % 10 == 0 or i == args.evaluations):
            print(f"  candidate {i}: cost {cost:.6f}, best {best:.6f} (worst tip error in m, +1 per failed run "
                  "and +1 + the excess over the effort budget)" if i == 1 else
                  f"  candidate {i}: cost {cost:.6f}, best {best:.6f}", flush=True)

    def run(runner):
        return tune(box, args.samples, args.check_samples, args.seed, args.duration, 1e-3, args.evaluations,
                    runner, progress)

    if args.workers == 0:
        result = run(Runner())
    else:
        with dask_client(args.workers) as client:
            result = run(Runner(client))
    summary = _tune_summary(result, args)
    p = result.params
    print(f"tuned: k1_min {', '.join(f'{v:.3g}' for v in p.k1_min)} 1/s, k1_max {', '.join(f'{v:.3g}' for v in p.k1_max)}"
          f" 1/s, epsilon {p.epsilon:.3g}, tau2 {p.tau2 * 1e3:.3g} ms, s1_scale x{p.s1_scale[0] / 0.004:.3g}; "
          f"Theorem 1 margin {result.theorem1['zeta']:.3g} 1/s; worst tip error on the tuning samples "
          f"{result.best.worst * 1e3:.3f} mm, "
          + ("within the effort budget" if result.best.feasible else
             f"NOT within the effort budget: no candidate was; this one exceeds it by {result.best.excess:.1%}"))
    b = result.check_budget
    print(f"check on {args.check_samples} fresh samples; effort budget (the PID's peak, capped at ftmax): "
          f"{b[0]:.3g} N.m, {b[1]:.3g} N.m, {b[2]:.3g} N")
    print(f"{'controller':<14}{'median tip error':>18}{'worst':>10}   peak effort (N.m, N.m, N)")
    for label, row in summary["check"].items():
        pk = row["peak_effort"]
        print(f"{label:<14}{row['median_tip_error_m'] * 1e3:>15.2f} mm{row['worst_tip_error_m'] * 1e3:>7.2f} mm"
              f"   {pk[0]:.3g}, {pk[1]:.3g}, {pk[2]:.3g}" + (f"   {row['failed']} failed" if row["failed"] else ""))
    if args.out:
        Path(args.out).write_text(json_dumps(summary) + "\n")
        print(f"wrote {args.out}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``sweep``, ``report`` and ``tune`` on an argparse subparsers object."""
    from .box import FACTORS, default_spec

    factors = "; ".join(f"{f.name} [{f.unit}] {f.lo:g}..{f.hi:g} (nominal {f.nominal:g})" for f in FACTORS)
    s = subparsers.add_parser(
        "sweep", help="Monte Carlo sweep of controllers over an uncertainty box",
        description="Run every controller on the same seeded samples of an uncertainty box and append one "
                    "row per run to a CSV; an interrupted sweep resumes where it stopped. "
                    f"Factors: {factors}. Default box: {default_spec()}. A results file is locked "
                    "while a sweep writes it; interrupted (Ctrl-C, SIGTERM), a sweep keeps every finished run.")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--box", metavar="SPEC", help="NAME=MIN:MAX or NAME=VALUE, comma separated; "
                                                "unnamed factors stay nominal (default: the default box)")
    g.add_argument("--box-file", metavar="TOML", help="the box as TOML: NAME = [MIN, MAX] or NAME = VALUE")
    s.add_argument("--samples", type=_int_at_least(1), default=64, help="number of samples (default 64)")
    s.add_argument("--seed", type=_int_at_least(0), default=0, help="sampling seed (default 0)")
    s.add_argument("--controllers", default=",".join(NAMES),
                   help=f"comma-separated, of {', '.join(NAMES)} (default {','.join(NAMES)})")
    s.add_argument("--backend", choices=("python", "fmu", "native"), default="python",
                   help="pure-Python loop, FMU co-simulation (pythonfmu controller, Python master), or the "
                        "C controller FMUs on the master's C loop (fgds, ctm; needs a C compiler) (default python)")
    s.add_argument("--duration", type=_positive_float, default=10.0, help="s per run (default 10)")
    s.add_argument("--period", type=_positive_float, default=1e-3, help="control period, s (default 0.001)")
    w = s.add_mutually_exclusive_group()
    w.add_argument("--workers", type=_int_at_least(0),
                   help="local dask worker processes (default: one per core; 0 = run in this process)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="use an existing dask cluster, e.g. tcp://host:8786")
    s.add_argument("--batch-size", type=_int_at_least(1), help="runs per task (default: about 1 s of work)")
    s.add_argument("--out", default="results.csv", help="results CSV, appended to (default results.csv)")
    s.add_argument("--force-new", action="store_true",
                   help="start a new file when --out holds another sweep (the old one is kept as <out>.bak, or "
                        "<out>.bak.2, .bak.3, ...: an earlier backup is never overwritten)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)

    r = subparsers.add_parser("report", help="summary table and figures of a sweep's results",
                              description="Median, 95th percentile and worst case per controller, the fraction "
                                          "of samples where FGDS beats CTM, PNG figures and one HTML page.")
    r.add_argument("results", metavar="RESULTS", help="a results CSV written by fgds sweep")
    r.add_argument("--out-dir", default="report", help="where the PNGs and report.html go (default report/)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    r.set_defaults(func=cmd_report)

    t = subparsers.add_parser(
        "tune", help="tune FGDS for the worst case over a box, within the dVRK PID's peak effort",
        description="Search FGDS's gains (K1 range per joint, epsilon, tau2, the fuzzy scales) for the lowest worst-"
                    "case RMS tip error over seeded samples of an uncertainty box, under Theorem 1 and at no more "
                    "peak effort per joint than the dVRK PID on the same samples (capped at ftmax); then run the "
                    "tuned FGDS, the default FGDS, CTM and the PID on fresh samples and print the table. FGDS and "
                    "CTM run on the native backend (needs a C compiler), the PID on the Python one.")
    g = t.add_mutually_exclusive_group()
    g.add_argument("--box", metavar="SPEC", help="NAME=MIN:MAX or NAME=VALUE, comma separated (default: the default box)")
    g.add_argument("--box-file", metavar="TOML", help="the box as TOML")
    t.add_argument("--samples", type=_int_at_least(1), default=12, help="tuning samples (default 12)")
    t.add_argument("--check-samples", type=_int_at_least(1), default=24, help="fresh samples for the check (default 24)")
    t.add_argument("--seed", type=_int_at_least(0), default=0, help="tuning seed; the check uses seed + 1 (default 0)")
    t.add_argument("--duration", type=_positive_float, default=5.0, help="s per run (default 5)")
    t.add_argument("--evaluations", type=_int_at_least(1), default=120, help="candidates at most (default 120)")
    t.add_argument("--workers", type=_int_at_least(0), help="local dask workers (default: one per core; 0 = this process)")
    t.add_argument("--out", help="write the result as JSON")
    t.add_argument("--force", action="store_true", help="replace an existing --out")
    t.add_argument("--quiet", action="store_true", help="no progress lines")
    t.set_defaults(func=cmd_tune)
