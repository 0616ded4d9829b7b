"""The HIL subcommands of ``fgds``: ``hil`` (both sides), ``amp`` and ``adapter`` (one side).

``fgds_fmu/cli.py`` registers them with :func:`add_commands`; every command function takes
the parsed arguments and returns an exit code, and raises ``ValueError`` with a one-line
message on bad input (printed as ``fgds <command>: error: ...``).
``python -m fgds_fmu.hil.cli`` runs the same three commands on their own.

Transports: ``virtual`` (python-can, in one process), ``udp`` (FireWire-over-UDP on
127.0.0.1) or any python-can interface name (``socketcan``, ``pcan``, ``udp_multicast``,
...) with ``--channel``. UDP addresses: ``--bind`` defaults to 127.0.0.1 (for ``amp``
port 1394, the FPGA's, when free, else an ephemeral port; for ``adapter`` an ephemeral
port); ``--peer`` is the other side and required for both stand-alone UDP commands, since
a UDP endpoint only listens to its peer.
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
from typing import Any

from ..control.registry import NAMES as _CONTROLLERS
from ..errors import UsageError


def _int_in(low: int, high: int, what: str, name: str = "a number"):
    """An argparse type: an integer in ``low..high`` ("<what> must be low..high")."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {name}: {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{what} must be {low}..{high}, got {value}")
        return value
    return parse


_port = _int_in(0, 0xFFFF, "port", "a port number")
_priority = _int_in(1, 99, "priority")
#: up to 1 s: beyond, a timer slack is no longer a precision but a delay
_slack_ns = _int_in(1, 1_000_000_000, "timer slack", "a number of nanoseconds")
#: what fgds adapter asks of the kernel unless told: wake-ups on time (Linux's default
#: for a SCHED_OTHER process is 50 000 ns, by which every sleep may end late)
ADAPTER_TIMER_SLACK_NS = 1


def _cpu_list(text: str) -> tuple[int, ...]:
    try:
        cpus = tuple(sorted({int(part) for part in text.split(",")}))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected CPU numbers like 0 or 0,1, got {text!r}") \
            from None
    if not cpus or cpus[0] < 0:
        raise argparse.ArgumentTypeError(f"expected CPU numbers >= 0, got {text!r}")
    return cpus


def _ipv4(text: str) -> str:
    import ipaddress
    try:
        return str(ipaddress.IPv4Address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an IPv4 address: {text!r}") from None


def _tolerance(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not three numbers: {text!r}") from None
    if len(values) != 3 or not all(0 < v < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"need three finite numbers > 0, got {text!r}")
    return values


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0 < value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _common(parser: argparse.ArgumentParser, *, duration_default: float | None,
            transport: str = "virtual") -> None:
    parser.add_argument("--transport", default=transport,
                        help=f"virtual, udp or a python-can interface (default: {transport}"
                             f"{'; the virtual bus joins sides of one process only' if transport == 'udp' else ''})")
    parser.add_argument("--channel", help="python-can channel (virtual: a private one)")
    parser.add_argument("--rate", type=_positive_float, default=1000.0,
                        help="control rate in Hz (default 1000; dVRK's arm rate is 1500)")
    parser.add_argument("--duration", type=_positive_float, default=duration_default,
                        help="s" + (f" (default {duration_default:g})" if duration_default
                                    else " (default: until interrupted)"))
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")


def add_commands(subparsers) -> None:
    """Register ``hil``, ``amp`` and ``adapter`` on an argparse subparsers object."""
    from .plants import PLANT_KINDS
    from .session import MODES

    h = subparsers.add_parser(
        "hil", help="controller and emulated amplifier over a CAN or UDP link",
        description="Run the emulated QLA amplifier (with the PSM plant) and the controller "
                    "adapter in one process over a real transport and report tracking, "
                    "fault and reject counters (and timing in real time).")
    _common(h, duration_default=10.0)
    h.add_argument("--mode", choices=MODES, default="lockstep",
                   help="lockstep: simulated time, deterministic; realtime: wall clock")
    h.add_argument("--controller", choices=_CONTROLLERS, default="fgds")
    h.add_argument("--plant", choices=PLANT_KINDS, default="python",
                   help="python: fgds_fmu.model.plant; fmu: fmus/PSMPlant.fmu")
    h.add_argument("--faults", default="",
                   help="e.g. drop=0.05,dup=0.05,reorder=0.05,corrupt=0.05,blackout=1@0.05")
    h.add_argument("--seed", type=int, default=0, help="fault injection seed (default 0)")
    h.add_argument("--log", help="write the adapter's CAN frames (.log candump, .asc, .blf)")
    h.add_argument("--tracking-tolerance", type=_tolerance, metavar="YAW,PITCH,INS",
                   help="rad,rad,m beyond which the adapter disables (default dVRK's "
                        "0.5,0.5,0.05; the paper's CTM needs e.g. 1,1,0.1)")
    h.add_argument("--io-config", help="IO configuration (psm_io.json format or a "
                                       "sawRobotIO1394 JSON file; default psm_io.json)")
    h.add_argument("--protocol", choices=("srw", "srbw", "bqrw"), default="srw",
                   help="udp: the host library's protocol (srbw and bqrw multicast to "
                        "224.0.0.100: run them in a network namespace, README)")
    h.set_defaults(func=cmd_hil)

    a = subparsers.add_parser(
        "amp", help="only the emulated amplifier, for another process or tool",
        description="Run the emulated QLA amplifier with the PSM plant in real time.")
    _common(a, duration_default=None, transport="udp")
    a.add_argument("--ip", default="127.0.0.1", type=_ipv4,
                   help="udp: the address the host is given (-pudp:IP); with firmware 9 board "
                        "b answers at IP + b in the last byte (default 127.0.0.1: boards 6 "
                        "and 7 at 127.0.0.7 and 127.0.0.8)")
    a.add_argument("--port", type=_port, default=1394,
                   help="udp port (default 1394, the FPGA's)")
    a.add_argument("--firmware", type=int, choices=(8, 9), default=9,
                   help="udp: firmware revision emulated: 9 Ethernet-only network (default), "
                        "8 Ethernet/FireWire bridge (one hub at IP)")
    a.add_argument("--no-broadcast", action="store_true",
                   help="udp: do not listen on the subnet broadcast and multicast addresses "
                        "(the project's adapter does not need them; a real host does)")
    a.add_argument("--rt-priority", type=_priority, metavar="N",
                   help="run under SCHED_FIFO priority N (1-99; needs root or CAP_SYS_NICE): a "
                        "real FPGA answers in microseconds, a Python emulator on a busy "
                        "machine can be descheduled for longer than the host's 20 ms timeout")
    a.add_argument("--capture", help="udp: write every datagram received and sent to this "
                                     "JSON-lines file (refuses to overwrite one)")
    a.add_argument("--io-config", help="IO configuration: the project's psm_io.json format or a "
                                       "sawRobotIO1394 JSON file (default: the shipped PSM1)")
    a.add_argument("--plant", choices=PLANT_KINDS, default="fmu",
                   help="fmu: the native PSMPlant.fmu (default, ~100x faster than python, "
                        "equal to 1e-12); python: fgds_fmu.model.plant")
    a.add_argument("--hold", action="store_true",
                   help="hold the joints (as power-off brakes would) while the amps are off, e.g. while "
                        "waiting for an adapter; the Classic PSM has none, so by default the arm falls")
    a.set_defaults(func=cmd_amp)

    d = subparsers.add_parser(
        "adapter", help="only the controller side, against a link",
        description="Run the controller adapter in real time against an amplifier on a "
                    "link: the same code on virtual, socketcan, pcan, ... or a UDP socket.")
    _common(d, duration_default=10.0, transport="udp")
    d.add_argument("--bind", help="UDP HOST:PORT (default 127.0.0.1, ephemeral port)")
    d.add_argument("--ip", type=_ipv4, help="udp: the controller box's address, as given to the dVRK host "
                                "library (-pudp:IP, real default 169.254.0.100); the board "
                                "answers at IP + board ID, port 1394 (firmware Rev 9)")
    d.add_argument("--peer", help="udp: HOST:PORT of the board itself, instead of --ip")
    d.add_argument("--protocol", choices=("srw", "srbw", "bqrw"), default="srw",
                   help="udp: the host library's protocols: sequential read-write (default), "
                        "sequential read + broadcast write, broadcast query-read-write (the "
                        "last two multicast to 224.0.0.100: on a real link, or in a "
                        "network namespace)")
    d.add_argument("--assign-ip", action="store_true",
                   help="udp: first broadcast the box's IP address, as the host library does "
                        "(a freshly powered FPGA answers no unicast before); needs --ip")
    d.add_argument("--no-discover", action="store_true",
                   help="udp: skip the start-up reads (hardware, firmware, board ID)")
    d.add_argument("--strict-crc", action="store_true",
                   help="udp: require correct response CRCs (the emulator with crc filled "
                        "in; real firmware sends zeros)")
    d.add_argument("--io-config", help="IO configuration (psm_io.json format or a "
                                       "sawRobotIO1394 JSON file; default: the shipped PSM1)")
    d.add_argument("--controller", choices=_CONTROLLERS, default="fgds")
    d.add_argument("--rt-priority", type=_priority, metavar="N",
                   help="run under SCHED_FIFO priority N (1-99; needs root or CAP_SYS_NICE), "
                        "as a dVRK host runs its IO thread: other processes on the machine "
                        "then cannot delay a cycle")
    d.add_argument("--response-wait", choices=("period", "receive"), default="period",
                   help="udp: how long to wait for a read's answer: period (default) until "
                        "3/4 of the period, a later answer is a missed period; receive: as "
                        "the dVRK host library's blocking read, up to its 20 ms receive "
                        "timeout, a late answer making the cycle late (an overrun)")
    d.add_argument("--cpu", type=_cpu_list, metavar="LIST",
                   help="run only on these CPUs (comma-separated numbers, e.g. 1), away from "
                        "other real-time work")
    d.add_argument("--idle", choices=("sleep", "spin"), default="sleep",
                   help="how to wait for the next period and for an answer: sleep (default) "
                        "in the kernel; spin: poll without sleeping, which wakes on time and "
                        "keeps the caches warm but takes a whole CPU (use it with --cpu on "
                        "a core of its own)")
    d.add_argument("--timer-slack-ns", type=_slack_ns, metavar="NS",
                   help=f"Linux timer slack of the process (default "
                        f"{ADAPTER_TIMER_SLACK_NS} ns where the kernel offers it: a period's "
                        f"sleep ends on time; the kernel's own default, 50000, lets every "
                        f"wake-up come up to 50 us late; SCHED_FIFO has none)")
    d.set_defaults(func=cmd_adapter)


# --- hil --------------------------------------------------------------------------------

def cmd_hil(args) -> int:
    from .io_config import load_io_config
    from .session import open_session

    io = load_io_config(args.io_config) if args.io_config else None
    for note in getattr(io, "notes", ()):
        print(f"fgds hil: io config: {note}", file=sys.stderr)
    adapter_options = ({"tracking_tolerance": args.tracking_tolerance}
                       if args.tracking_tolerance else None)
    with open_session(args.transport, channel=args.channel, mode=args.mode, rate=args.rate,
                      controller=args.controller, plant=args.plant, faults=args.faults,
                      seed=args.seed, log=args.log, protocol=args.protocol,
                      io_config=io, adapter_options=adapter_options) as session:
        run = session.run(args.duration)
    summary = run.summary()
    summary.update(transport=args.transport, controller=args.controller, plant=args.plant)
    failure = _hil_failure(summary)
    interrupted = summary.get("timing", {}).get("interrupted")
    if interrupted:
        failure = ""
    if args.json:
        print(json.dumps(summary, indent=2))
        if failure:
            print(f"fgds hil: error: {failure}", file=sys.stderr)
        if interrupted:
            return 143 if interrupted == "SIGTERM" else 130
        return 1 if failure else 0
    print(f"fgds hil: {run.mode}, {args.transport} ({run.protocol}), {args.controller}, "
          f"plant {args.plant}: {summary['cycles']} cycles at {args.rate:g} Hz")
    rms = summary["rms_joint_error"]
    tip = summary["rms_tip_error_m"]
    print(f"  RMS joint error {rms[0]:.3e} rad {rms[1]:.3e} rad {rms[2]:.3e} m; "
          f"RMS tip error X/Y/Z {tip[0]:.5f} {tip[1]:.5f} {tip[2]:.5f} m")
    for side in ("adapter", "amplifier"):
        print(f"  {side}: " + _counters_line(summary[side]))
    if summary["watchdog_trips"] or summary["safety_trips"] or summary["disables"]:
        print(f"  watchdog trips at {summary['watchdog_trips']} s; safety trips "
              f"{summary['safety_trips']}; adapter disables {summary['disables']}")
    for name, counts in summary.get("faults", {}).items():
        injected = {k: v for k, v in counts.items() if v and k not in ("frames", "delivered")}
        print(f"  injected {name.replace('_', ' ')}: {injected} of {counts['frames']} frames")
    if "timing" in summary:
        print("  " + _timing_line(summary["timing"]))
    if interrupted:
        print(f"fgds hil: interrupted ({interrupted}); the figures above are those gathered",
              file=sys.stderr)
        return 143 if interrupted == "SIGTERM" else 130
    if failure:
        print(f"fgds hil: error: {failure}", file=sys.stderr)
        return 1
    return 0


def _hil_failure(summary: dict) -> str:
    """Why the run failed at its job ("" if it did not): the loop disabled, or a link that
    delivered nothing."""
    if summary["disables"]:
        t, reason = summary["disables"][0]
        return f"the adapter disabled the loop at {t:.3f} s ({reason})"
    for side in ("adapter", "amplifier"):
        if summary[side]["link"]["accepted"] == 0:
            return f"the {side} accepted no frame of {summary[side]['link']['received']}"
    return ""


def _counters_line(side: dict) -> str:
    link = side["link"]
    parts = [f"accepted {link['accepted']}/{link['received']}",
             f"rejected {link['rejected_total']} {link['rejected'] or ''}".rstrip(),
             f"duplicate {link['duplicate']}", f"stale {link['stale']}",
             f"lost {link['lost']} in {link['gaps']} gaps"]
    if "missed" in side:
        parts += [f"missed periods {side['missed']}", f"saturated {side['saturated']}"]
    else:
        parts += [f"clamped {side['clamped']}", f"refused {side['refused']}"]
        if side.get("superseded"):
            parts.append(f"superseded reads {side['superseded']}")
        if side.get("answer_lag_max_s"):
            parts.append(f"answered after 1 ms {side['answered_after_1ms']}, after 20 ms "
                         f"{side['answered_after_20ms']}, longest "
                         f"{1e3 * side['answer_lag_max_s']:.2f} ms")
    return ", ".join(parts)


def _timing_line(timing: dict) -> str:
    jitter, latency = timing["period_jitter"], timing["latency"]
    text = (f"timing: overruns {timing['overruns']} ({timing['overrun_percent']:.2f} %), "
            f"period jitter p50 {jitter['p50_us']:.0f} us p99 {jitter['p99_us']:.0f} us")
    if latency:
        text += (f", command-to-feedback p50 {latency['p50_us']:.0f} us "
                 f"p99 {latency['p99_us']:.0f} us")
    return text


def _adapter_timing_line(timing: dict) -> str:
    """How fgds adapter's periods were spent (docs/deployment_timing.md): overruns and
    wake-up lateness (UDP, where the adapter keeps the schedule), its control() time, the
    exchange (read request to answer)."""
    control, parts = timing["control"], []
    schedule, latency = timing.get("schedule"), timing.get("latency")
    if schedule:
        parts.append(f"overruns {schedule['overruns']} ({schedule['overrun_percent']:.2f} %), "
                     f"wake-up p50 {schedule['wake_lateness']['p50_us']:.0f} us")
    parts.append(f"control p50 {control['p50_us']:.0f} us p99 {control['p99_us']:.0f} us")
    if latency:
        parts.append(f"exchange p50 {latency['p50_us']:.0f} us p99 {latency['p99_us']:.0f} us")
    return "timing: " + ", ".join(parts)


# --- amp --------------------------------------------------------------------------------

def cmd_amp(args) -> int:
    from .loop import serve_amplifier
    from .session import open_amplifier

    from .io_config import load_io_config

    if args.rt_priority is not None:
        set_realtime_priority(args.rt_priority)
    io = load_io_config(args.io_config) if args.io_config else default_box_config()
    options = {"io_config": io, "link_options": {"firmware_version": args.firmware}}
    if args.hold:
        options["brakes"] = (True, True, True)
    if args.transport != "udp":
        del options["link_options"]
    amplifier = open_amplifier(args.transport, channel=args.channel, ip=args.ip,
                               port=args.port, plant=args.plant, amplifier_options=options,
                               broadcast=not args.no_broadcast, capture=args.capture)
    # eth: an FpgaUdpTransport, or a PacketCapture passing its attributes on (addresses, ...)
    transport: Any = amplifier.transport
    if amplifier.protocol == "eth":
        where = ", ".join(f"{'board ' + str(k) if isinstance(k, int) else k} {a[0]}:{a[1]}"
                          for k, a in transport.addresses.items())
        boards = "boards " + ", ".join(map(str, amplifier.board_ids))
        print(f"fgds amp: emulated FPGA/QLA {boards} (firmware Rev {args.firmware}) on {where}",
              flush=True)
        if transport.multicast_error:
            print(f"fgds amp: warning: {transport.multicast_error}", file=sys.stderr, flush=True)
    else:
        print(f"fgds amp: emulated QLA board {io.board_id} on {args.transport} channel "
              f"{args.channel}", flush=True)
    for note in getattr(io, "notes", ()):
        print(f"fgds amp: io config: {note}", file=sys.stderr, flush=True)
    stop = threading.Event()
    timer = threading.Timer(args.duration, stop.set) if args.duration else None
    interrupted = None
    try:
        if timer is not None:
            timer.start()
        serve_amplifier(amplifier, 1.0 / args.rate, stop)
    except KeyboardInterrupt as exc:
        interrupted = "SIGTERM" if type(exc).__name__ == "Terminated" else "SIGINT"
    finally:
        if timer is not None:
            timer.cancel()
        amplifier.close()
        transport.close()
    counters = amplifier.counters_dict()
    if args.json:
        print(json.dumps({"amplifier": counters, "trips": amplifier.trips}, indent=2))
    else:
        print("  amplifier: " + _counters_line(counters))
        if amplifier.trips_by_board:
            print("  " + _trips_line(amplifier.trips_by_board))
    if interrupted:
        # A stopped emulator is its normal end (it runs until stopped): say so, exit 0.
        print(f"fgds amp: stopped ({interrupted})", file=sys.stderr)
    return 0


def _trips_line(trips: list[tuple[float, str, int, int]], shown: int = 8) -> str:
    """The boards' watchdog and safety trips, (t s, kind, board, channel) each, in order."""
    words = [f"{kind} board {board}{f' axis {ch}' if ch else ''} at {t:.3f} s"
             for t, kind, board, ch in trips[:shown]]
    more = f" and {len(trips) - shown} more" if len(trips) > shown else ""
    return f"trips ({len(trips)}): " + ", ".join(words) + more


def set_realtime_priority(priority: int) -> None:
    """SCHED_FIFO at ``priority`` for this process; ValueError with the reason if refused."""
    import os

    if not 1 <= priority <= 99:
        raise ValueError(f"--rt-priority must be 1..99, got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        raise ValueError(f"--rt-priority {priority}: SCHED_FIFO refused "
                         f"({getattr(exc, 'strerror', None) or exc}); run as root or grant "
                         f"CAP_SYS_NICE") from None


def set_timer_slack(ns: int, *, required: bool = True) -> bool:
    """Set this process's timer slack (Linux ``prctl(PR_SET_TIMERSLACK)``): by how much
    the kernel may defer the end of a sleep to group wake-ups. True if set; without the
    call (another OS) False, or ValueError with the reason when ``required``."""
    import ctypes
    import os

    pr_set_timerslack = 29                  # linux/prctl.h
    if not 1 <= ns <= 1_000_000_000:
        raise ValueError(f"--timer-slack-ns must be 1..1000000000, got {ns}")
    if not sys.platform.startswith("linux"):
        if required:
            raise ValueError(f"--timer-slack-ns {ns}: timer slack is a Linux setting")
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(pr_set_timerslack, ctypes.c_ulong(ns), 0, 0, 0) != 0:
        error = ctypes.get_errno()
        if required:
            raise ValueError(f"--timer-slack-ns {ns}: refused ({os.strerror(error)})")
        return False
    return True


def set_cpu_affinity(cpus: tuple[int, ...]) -> None:
    """Run this process on ``cpus`` only; ValueError with the reason if refused."""
    import os

    try:
        os.sched_setaffinity(0, cpus)
    except (OSError, AttributeError) as exc:
        available = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        raise ValueError(f"--cpu {','.join(map(str, cpus))}: affinity refused "
                         f"({getattr(exc, 'strerror', None) or exc}); this process may run on "
                         f"CPUs {','.join(map(str, available)) or '?'}") from None


def default_box_config():
    """The shipped PSM1 configuration with its instrument actuators (boards 6 and 7) when
    the sawRobotIO1394-format file is there, else the joints-only psm_io.json."""
    from .io_config import DEFAULT_IO_CONFIG, load_io_config

    box = DEFAULT_IO_CONFIG.with_name("sawRobotIO1394-PSM1-fgds.json")
    return load_io_config(box if box.exists() else None)


# --- adapter ----------------------------------------------------------------------------

def cmd_adapter(args) -> int:
    import numpy as np

    from .loop import drive_adapter
    from .session import open_adapter
    from .timing import RoundTripMeter

    from .io_config import load_io_config

    meter = RoundTripMeter() if args.transport == "udp" else None
    if args.assign_ip and args.ip is None:
        raise UsageError("--assign-ip needs --ip (the address to give the boards)")
    # Scheduling first: refused, nothing has been sent to the board yet.
    if args.cpu is not None:
        set_cpu_affinity(args.cpu)
    if args.rt_priority is not None:
        set_realtime_priority(args.rt_priority)
    set_timer_slack(args.timer_slack_ns or ADAPTER_TIMER_SLACK_NS,
                    required=args.timer_slack_ns is not None)
    io = load_io_config(args.io_config) if args.io_config else None
    adapter = open_adapter(args.transport, channel=args.channel, bind=args.bind,
                           peer=args.peer, ip=args.ip, controller=args.controller,
                           rate=args.rate, meter=meter, io_config=io,
                           eth_protocol=args.protocol, strict_crc=args.strict_crc)
    if adapter.protocol == "eth" and not args.no_discover:
        try:
            found = adapter.discover(assign_ip=args.ip if args.assign_ip else None)
        except ValueError:
            adapter.transport.close()
            raise
        from .transport import UdpTransport
        assert isinstance(adapter.transport, UdpTransport)  # eth: UDP
        peer = adapter.transport.peer
        print(f"fgds adapter: board {found['board']} at {peer[0]}:{peer[1]}: QLA1, firmware "
              f"Rev {found['firmware_version']}, FPGA V3, bus generation "
              f"{found['bus_generation']}; protocol {args.protocol}",
              file=sys.stderr if args.json else sys.stdout, flush=True)
    errors = []

    def on_cycle(cycle) -> None:
        if cycle.fresh:
            errors.append(cycle.q - cycle.q_ref)

    try:
        stats = drive_adapter(adapter, 1.0 / args.rate, args.duration, on_cycle,
                              response_wait=args.response_wait, idle=args.idle)
        adapter.power_off()
    finally:
        adapter.transport.close()
    rms = np.sqrt(np.mean(np.square(errors), axis=0)).tolist() if errors else None
    summary: dict[str, Any] = {"state": adapter.state.value, "reason": adapter.reason,
               "rms_joint_error_measured": rms, "adapter": adapter.counters_dict(),
               "timing": {**stats, "latency": meter.stats() if meter else None}}
    # The run ends with the adapter's own power-off; any other disable, or no sample at
    # all, means it failed at its job.
    disabled = {k: v for k, v in summary["adapter"]["disables"].items() if k != "power off"}
    failure = ("the adapter received no feedback" if not summary["adapter"]["fresh"] else
               f"the adapter disabled the loop ({', '.join(disabled)})" if disabled else "")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"fgds adapter: {args.controller} on {args.transport}, {stats['cycles']} cycles; "
              f"last state {summary['state']} ({summary['reason'] or 'no disable'})")
        if rms:
            print(f"  RMS joint error (measured) {rms[0]:.3e} rad {rms[1]:.3e} rad "
                  f"{rms[2]:.3e} m")
        print("  adapter: " + _counters_line(summary["adapter"]))
        print("  " + _adapter_timing_line(summary["timing"]))
    if stats.get("interrupted"):
        print(f"fgds adapter: interrupted ({stats['interrupted']}) after {stats['cycles']} "
              f"cycles; the figures above are those gathered", file=sys.stderr)
        return 143 if stats["interrupted"] == "SIGTERM" else 130
    if failure:
        print(f"fgds adapter: error: {failure}", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    """``python -m fgds_fmu.hil.cli {hil,amp,adapter} ...``, with fgds's error style."""
    parser = argparse.ArgumentParser(prog="fgds")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"fgds {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"fgds {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
