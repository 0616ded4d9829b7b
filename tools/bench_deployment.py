"""Timing of a real deployment: the adapter alone in its process against the emulated boards
in another, side by side with the real dVRK host library doing the same exchange.

    sudo .venv/bin/python tools/bench_deployment.py [--rate 1500] [--seconds 60]
                                                    [--amp1394-loop PATH] [--rt-priority N]
                                                    [--host-rt-priority N] [--host-cpu LIST]
                                                    [--rounds K] [--baseline DIR]
                                                    [--library-work-us LIST]
                                                    [--host-timer-slack-ns NS]
                                                    [--host-idle sleep|spin]

Both runs use a fresh ``fgds amp --transport udp`` (boards 6 and 7, the native plant) in a
network namespace holding only loopback (the script re-runs itself under ``unshare -n``;
the library broadcasts at start-up). First ``fgds adapter --ip 127.0.0.1`` (FGDS on the PSM
joints, board 6), then -- if ``--amp1394-loop`` names a build of
``tools/dvrk_host/amp1394_loop.cpp`` (compile it as ``tools/dvrk_host_check.sh`` compiles
amp1394_check) -- the library's ReadAllBoards/WriteAllBoards loop at the same rate. It
prints one row each: overruns (cycles ending after the next deadline), the exchange time
(adapter: read request to response; library: ReadAllBoards + WriteAllBoards) p50/p99,
feedback losses (20 ms without a sample: the adapter disables), and the ratio of the
overrun shares. Timings on a shared 2-core machine vary by 2-5x between runs: compare the
rows of one run. Each row also shows the wake-up lateness (a cycle's start after its
deadline) and the control time (adapter: its ``control()``, the controller step with the
conversions, supervision and command; library: the ``--library-work-us`` busy work), the
two shares of the period besides the exchange. ``--rounds K`` runs the two sides K times,
alternating (adapter, library, adapter, ...), so that both see the same load; the table
has one row per run and the ratio is that of the summed overruns.

``--baseline DIR``: in each round also the adapter of the ``fgds_fmu`` package in DIR (a
checkout of another revision, e.g. ``git archive HEAD~3 | tar -x -C DIR``), against the
same emulator (this tree's), with that revision's own defaults (its timer slack too, if it
had no ``--timer-slack-ns``); the summary gives its overrun share beside this tree's.
``--library-work-us LIST`` (e.g. ``0,60,120``): one library run per value in each round,
with that many microseconds of busy work between its read and its write (``amp1394_loop
-w``): how the overruns grow as the time left in the period shrinks, which is what the
adapter's controller step, conversions and supervision take from it.

``--rt-priority`` puts the emulator under SCHED_FIFO; ``--host-rt-priority`` and
``--host-cpu`` put both host sides -- ``fgds adapter --rt-priority N --cpu LIST`` and the
library's loop under ``chrt -f N`` / ``taskset -c LIST`` -- under the same scheduling, as a
dVRK host runs its IO thread; ``--host-timer-slack-ns`` (default 1, fgds adapter's own
default) sets both hosts' Linux timer slack (``--timer-slack-ns`` / ``amp1394_loop -s``);
50000 is the kernel's default, by which every sleep may end 50 us late.
``--host-idle spin`` makes both hosts wait for the next deadline by polling the clock
(``fgds adapter --idle spin``, which also polls its socket for the answer; ``amp1394_loop
-S``, whose receive still blocks in the library's select); each then takes a whole CPU.
The adapter waits for each answer as the library's
``ReadAllBoards`` does (``--response-wait receive``, up to the 20 ms receive timeout);
``--response-wait period`` measures its default instead (answers after 3/4 of the period
are missed).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FGDS = [sys.executable, "-m", "fgds_fmu.cli"]


def _amp(seconds: float, rt_priority: int | None) -> subprocess.Popen:
    command = FGDS + ["amp", "--transport", "udp", "--plant", "fmu", "--hold",
                      "--duration", f"{seconds:g}"]
    if rt_priority:
        command += ["--rt-priority", str(rt_priority)]
    amp = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                           text=True, cwd=ROOT)
    assert amp.stdout is not None  # stdout=PIPE
    banner = amp.stdout.readline()
    if not banner.startswith("fgds amp: emulated FPGA/QLA"):
        amp.kill()
        raise SystemExit(f"bench_deployment: fgds amp did not start: {banner.strip()!r}")
    time.sleep(0.5)
    return amp


def run_adapter(rate: float, seconds: float, rt_priority: int | None,
                host_priority: int | None = None, host_cpu: str | None = None,
                slack_ns: int | None = None, idle: str = "sleep",
                response_wait: str = "receive", tree: Path | None = None) -> dict:
    """One run of ``fgds adapter``: this tree's, or with ``tree`` the package there."""
    amp = _amp(seconds + 5, rt_priority)
    scheduling = ((["--rt-priority", str(host_priority)] if host_priority else [])
                  + (["--cpu", host_cpu] if host_cpu else [])
                  + (["--timer-slack-ns", str(slack_ns)] if slack_ns else [])
                  + (["--idle", idle] if idle != "sleep" else []))
    env = dict(os.environ, PYTHONPATH=str(tree)) if tree is not None else None
    try:
        out = subprocess.run(FGDS + ["adapter", "--transport", "udp", "--ip", "127.0.0.1",
                                     "--rate", f"{rate:g}", "--duration", f"{seconds:g}",
                                     "--json", "--response-wait", response_wait,
                                     *scheduling],
                             capture_output=True, text=True, cwd=tree or ROOT, env=env,
                             timeout=seconds + 60)
    finally:
        amp.kill()
        amp.wait()
    # Exit 1 with the statistics on stdout: the adapter disabled the loop (a result of the
    # run, reported in the table); anything else is a failure of the bench.
    try:
        d = json.loads(out.stdout) if out.returncode in (0, 1) else None
    except json.JSONDecodeError:
        d = None
    if d is None:
        raise SystemExit(f"bench_deployment: fgds adapter failed: {out.stderr.strip()}")
    t = d["timing"]
    # The run ends with the adapter's own power-off: any other disable, or no sample at
    # all, is a failure (as fgds adapter's exit status says).
    disabled = [k for k in d["adapter"]["disables"] if k != "power off"]
    end = (d["reason"] if disabled else "no feedback" if not d["adapter"]["fresh"]
           else "ran to the end")
    return {"side": "fgds adapter" if tree is None else "baseline adapter",
            "cycles": t["cycles"],
            "overrun_percent": t["schedule"]["overrun_percent"],
            "wake_us": t["schedule"]["wake_lateness"]["p50_us"],
            "control_us": ((t["control"]["p50_us"], t["control"]["p99_us"]) if "control" in t
                           else None),
            "p50_us": t["latency"]["p50_us"], "p99_us": t["latency"]["p99_us"],
            "feedback_losses": d["adapter"]["disables"].get("feedback lost", 0),
            "missed": d["adapter"]["missed"], "end": end}


def run_library(loop: str, rate: float, seconds: float, rt_priority: int | None,
                host_priority: int | None = None, host_cpu: str | None = None,
                slack_ns: int | None = None, idle: str = "sleep",
                work_us: float = 0.0) -> dict:
    amp = _amp(seconds + 10, rt_priority)
    scheduling = ((["chrt", "-f", str(host_priority)] if host_priority else [])
                  + (["taskset", "-c", host_cpu] if host_cpu else []))
    try:
        # Board 6 alone: the same exchange as the adapter (one read, one write a cycle).
        out = subprocess.run([*scheduling, loop, "-pudp:127.0.0.1", "-b6", f"-r{rate:g}",
                              f"-t{seconds:g}", f"-w{work_us:g}",
                              *([f"-s{slack_ns}"] if slack_ns else []),
                              *(["-S"] if idle == "spin" else [])],
                             capture_output=True, text=True, timeout=seconds + 60)
    finally:
        amp.kill()
        amp.wait()
    if out.returncode:
        raise SystemExit(f"bench_deployment: {loop} failed: {out.stderr.strip()}")
    d = json.loads(out.stdout.strip().splitlines()[-1])
    return {"side": "Amp1394 library" if not work_us else f"Amp1394 +{work_us:g} us",
            "cycles": d["cycles"],
            "overrun_percent": d["overrun_percent"], "wake_us": d["wake_us"]["p50"],
            "control_us": (work_us, work_us), "p50_us": d["exchange_us"]["p50"],
            "p99_us": d["exchange_us"]["p99"], "feedback_losses": d["feedback_losses"],
            "missed": d["read_failures"], "end": "ran to the end"}


def _share(rows: list[dict]) -> float:
    """The overrun share (%) of these runs together."""
    return (sum(r["overrun_percent"] * r["cycles"] for r in rows)
            / max(1, sum(r["cycles"] for r in rows)))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=1500.0, help="Hz (default 1500, dVRK's)")
    p.add_argument("--seconds", type=float, default=60.0, help="per side (default 60)")
    p.add_argument("--amp1394-loop", help="a build of tools/dvrk_host/amp1394_loop.cpp")
    p.add_argument("--rt-priority", type=int, help="run the emulator under SCHED_FIFO N")
    p.add_argument("--host-rt-priority", type=int,
                   help="run both host sides under SCHED_FIFO N (adapter --rt-priority, chrt)")
    p.add_argument("--host-cpu", help="run both host sides on these CPUs (adapter --cpu, "
                                      "taskset -c), e.g. 1")
    p.add_argument("--response-wait", choices=("receive", "period"), default="receive",
                   help="the adapter's --response-wait (default receive: a blocking read "
                        "with the 20 ms receive timeout, as the library's loop does)")
    p.add_argument("--rounds", type=int, default=1,
                   help="alternate the two sides this many times (default 1)")
    p.add_argument("--baseline", type=Path,
                   help="also run the adapter of the fgds_fmu package in this checkout")
    p.add_argument("--library-work-us", default="0",
                   help="library runs with this busy work (us) between read and write, a "
                        "comma list (default 0; needs --amp1394-loop)")
    p.add_argument("--host-timer-slack-ns", type=int, default=1,
                   help="both hosts' Linux timer slack (default 1, fgds adapter's default; "
                        "50000 is the kernel's)")
    p.add_argument("--host-idle", choices=("sleep", "spin"), default="sleep",
                   help="how both hosts wait for the next period (default sleep; spin: "
                        "fgds adapter --idle spin and amp1394_loop -S)")
    p.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if not (args.rate > 0 and args.seconds > 0):
        p.error("--rate and --seconds must be > 0")
    for name in ("rt_priority", "host_rt_priority"):
        value = getattr(args, name)
        if value is not None and not 1 <= value <= 99:
            p.error(f"--{name.replace('_', '-')} must be 1..99")
    if args.rounds < 1:
        p.error("--rounds must be >= 1")
    if not 1 <= args.host_timer_slack_ns <= 1_000_000_000:
        p.error("--host-timer-slack-ns must be 1..1000000000")
    if args.host_cpu is not None and not all(c.isdigit() for c in args.host_cpu.split(",")):
        p.error(f"--host-cpu {args.host_cpu!r}: expected CPU numbers like 1 or 0,1")
    for tool, needed in (("chrt", args.host_rt_priority), ("taskset", args.host_cpu)):
        if needed is not None and args.amp1394_loop and not shutil.which(tool):
            p.error(f"--host-{'rt-priority' if tool == 'chrt' else 'cpu'} needs {tool}")
    if args.amp1394_loop and not os.access(args.amp1394_loop, os.X_OK):
        p.error(f"--amp1394-loop {args.amp1394_loop}: not an executable")
    if args.baseline is not None and not (args.baseline / "fgds_fmu" / "hil").is_dir():
        p.error(f"--baseline {args.baseline}: no fgds_fmu package there")
    try:
        works = [float(w) for w in args.library_work_us.split(",")]
    except ValueError:
        works = []
    if not works or not all(0 <= w < 1e6 / args.rate for w in works):
        p.error(f"--library-work-us {args.library_work_us!r}: expected microseconds >= 0 "
                f"and shorter than the period, like 0,60,120")
    if works != [0.0] and not args.amp1394_loop:
        p.error("--library-work-us needs --amp1394-loop")
    if not args.inside:
        if os.geteuid() != 0 or not shutil.which("unshare"):
            p.error("needs root and unshare: it runs in a private network namespace")
        setup = ("ip link set lo up && ip link set lo multicast on && "
                 "ip route add 224.0.0.0/4 dev lo && exec \"$@\"")
        command = ["unshare", "-n", "sh", "-c", setup, "sh", sys.executable,
                   str(Path(__file__).resolve()), "--inside", *(argv if argv is not None
                                                                   else sys.argv[1:])]
        return subprocess.call(command)
    host = (args.host_rt_priority, args.host_cpu, args.host_timer_slack_ns, args.host_idle)
    baseline = args.baseline.resolve() if args.baseline is not None else None
    rows = []
    for _ in range(args.rounds):
        rows.append(run_adapter(args.rate, args.seconds, args.rt_priority, *host,
                                args.response_wait))
        if baseline is not None:
            rows.append(run_adapter(args.rate, args.seconds, args.rt_priority,
                                    *host[:2], None, "sleep", args.response_wait,
                                    tree=baseline))
        if args.amp1394_loop:
            for work in works:
                rows.append(run_library(args.amp1394_loop, args.rate, args.seconds,
                                        args.rt_priority, *host, work_us=work))
    print(f"deployment timing at {args.rate:g} Hz, {args.seconds:g} s each, emulator "
          f"{'SCHED_FIFO ' + str(args.rt_priority) if args.rt_priority else 'SCHED_OTHER'}, "
          f"hosts {'SCHED_FIFO ' + str(args.host_rt_priority) if args.host_rt_priority else 'SCHED_OTHER'}"
          f"{' on CPU ' + args.host_cpu if args.host_cpu else ''}, timer slack "
          f"{args.host_timer_slack_ns} ns, idle {args.host_idle}; adapter --response-wait "
          f"{args.response_wait}")
    print(f"{'side':<18} {'cycles':>7} {'overruns':>9} {'wake p50':>9} {'control p50/p99':>16} "
          f"{'exchange p50':>13} {'p99':>8} {'missed':>7} {'losses':>7}  end")
    for r in rows:
        control = ("-" if r["control_us"] is None
                   else "{:.0f}/{:.0f} us".format(*r["control_us"]))
        print(f"{r['side']:<18} {r['cycles']:>7} {r['overrun_percent']:>8.2f}% "
              f"{r['wake_us']:>6.0f} us {control:>16} "
              f"{r['p50_us']:>10.0f} us {r['p99_us']:>5.0f} us {r['missed']:>7} "
              f"{r['feedback_losses']:>7}  {r['end']}")
    share = {side: _share([r for r in rows if r["side"] == side])
             for side in dict.fromkeys(r["side"] for r in rows)}
    if len(share) > 1:
        print("overruns of all rounds: " + ", ".join(f"{side} {value:.2f} %"
                                                    for side, value in share.items()))
    library = share.get("Amp1394 library")
    if library is not None:
        if library > 0:
            print(f"overrun ratio adapter / library: {share['fgds adapter'] / library:.2f} "
                  f"({share['fgds adapter']:.2f} % vs {library:.2f} %)")
        else:
            print("overrun ratio adapter / library: library had no overrun")
    disabled = [r["side"] for r in rows if r["end"] != "ran to the end" or r["feedback_losses"]]
    if disabled:
        print(f"bench_deployment: the loop did not run to the end on: {', '.join(disabled)}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
