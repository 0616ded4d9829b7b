"""CPU the emulated controller box spends per dVRK console cycle, against another revision.

    python tools/bench_emulator.py [--cycles 3000] [--rounds 5] [--plant fmu|python]
                                   [--baseline DIR]

The dVRK console (sawRobotIO1394 on the host library, broadcast-query-read-write at
1.5 kHz) asks the boards 6 and 7 of a PSM controller box, every cycle, for a broadcast
query (a quadlet write to 0x1800 through the multicast group, answered by the hub board
with both boards' real-time blocks) and writes both boards in one broadcast block write.
This replays exactly those two datagrams, as the real host library sent them
(``tests/data/dvrk_host/amp1394_check.jsonl``, captured by ``tools/dvrk_host_check.sh``),
after the same capture's start-up (power, relays, amplifiers on), into an in-process
emulator (:class:`fgds_fmu.hil.amplifier.EmulatedAmplifier` on a queue, a simulated clock
at 1.5 kHz), and prints the CPU time per cycle (``time.process_time``: what the
emulator's process needs of a core, without the sockets).

``--baseline DIR``: the same measurement, in alternating rounds, of the ``fgds_fmu``
package in DIR (a checkout of another revision, e.g. ``git worktree add /tmp/base HEAD~3``),
and the ratio baseline / this tree per round: compare the rows of one run, the absolute
figures move with the machine's load.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CAPTURE = ROOT / "tests" / "data" / "dvrk_host" / "amp1394_check.jsonl"
RATE_HZ = 1500.0


def measure(cycles: int, plant: str) -> float:
    """CPU s per console cycle of the fgds_fmu importable here."""
    from fgds_fmu.hil.amplifier import EmulatedAmplifier
    from fgds_fmu.hil.cli import default_box_config
    from fgds_fmu.hil.loop import SimClock
    from fgds_fmu.hil.transport.capture import read_capture
    from fgds_fmu.hil.transport.fpga_udp import Datagram
    from fgds_fmu.hil.wire import fw_packet as fw

    from fgds_fmu.hil.transport import Transport

    class QueueWire(Transport):
        """The emulator's UDP side without sockets: queued datagrams in, replies kept."""

        protocol = "eth"

        def __init__(self) -> None:
            super().__init__()
            self.queue: list = []
            self.sent: list[bytes] = []

        def send(self, frame: bytes) -> None:
            self.sent.append(frame)

        def _recv_internal(self, timeout):
            return (self.queue.pop(0) if self.queue else None), True

        def _close(self) -> None:
            pass

    rx = [p for p in read_capture(CAPTURE) if p.direction == "rx"]
    queries = [i for i, p in enumerate(rx) if fw.decode_request(p.payload).address == 0x1800]
    if len(queries) < 6:
        raise SystemExit(f"bench_emulator: {CAPTURE} holds no broadcast-query cycles")
    query = rx[queries[5]]
    write = next(p for p in rx[queries[5]:]
                 if fw.decode_request(p.payload).dest_node == fw.BROADCAST_NODE
                 and fw.decode_request(p.payload).tcode == fw.BWRITE)
    clock, wire = SimClock(), QueueWire()
    amp = EmulatedAmplifier(wire, io_config=default_box_config(), clock=clock, plant=plant,
                            brakes=(True, True, True))
    min_step = 0.1 / RATE_HZ            # as serve_amplifier polls at 1.5 kHz

    def feed(packet) -> None:
        d = Datagram(packet.payload)
        d.via = packet.via
        wire.queue.append(d)
        wire.sent.clear()
        amp.poll(0.0, min_step)

    amp.start()
    for packet in rx[:queries[0]]:      # start-up: identification, power, amplifiers on
        clock.t = packet.t
        feed(packet)
    if amp.amp_on_mask(6) != 0b1111:
        raise SystemExit("bench_emulator: the captured start-up did not enable the amplifiers")
    t = clock.t
    start = time.process_time()
    for k in range(cycles):
        clock.t = t + k / RATE_HZ
        feed(query)
        if len(wire.sent) != 1:
            raise SystemExit("bench_emulator: a broadcast query was not answered")
        clock.t += 20e-6
        feed(write)
    cpu = time.process_time() - start
    amp.close()
    if amp.link_counters()["rejected_total"]:
        raise SystemExit("bench_emulator: the emulator rejected a captured request")
    return cpu / cycles


def _in(directory: Path, cycles: int, plant: str) -> float:
    env = dict(os.environ, PYTHONPATH=str(directory))
    out = subprocess.run([sys.executable, __file__, "--child", "--cycles", str(cycles),
                          "--plant", plant], env=env, cwd=directory, capture_output=True,
                         text=True, timeout=600)
    if out.returncode:
        raise SystemExit(f"bench_emulator: the run in {directory} failed: "
                         f"{(out.stderr or out.stdout).strip().splitlines()[-1:]}")
    return float(json.loads(out.stdout)["cpu_per_cycle_s"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cycles", type=int, default=3000, help="console cycles per round")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--plant", choices=("fmu", "python"), default="fmu",
                   help="the emulator's plant (fgds amp's default: fmu)")
    p.add_argument("--baseline", type=Path, help="a checkout of another revision")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.cycles < 10 or args.rounds < 1:
        p.error("--cycles must be >= 10 and --rounds >= 1")
    if args.child:
        print(json.dumps({"cpu_per_cycle_s": measure(args.cycles, args.plant)}))
        return 0
    if args.baseline is not None and not (args.baseline / "fgds_fmu" / "hil").is_dir():
        p.error(f"--baseline {args.baseline}: no fgds_fmu package there")
    print(f"emulator CPU per console cycle (broadcast query + broadcast write, boards 6 "
          f"and 7, {args.plant} plant), {args.cycles} cycles per round")
    here, base = [], []
    for r in range(args.rounds):
        here.append(_in(ROOT, args.cycles, args.plant))
        line = f"  round {r + 1}: this tree {1e6 * here[-1]:7.1f} us"
        if args.baseline is not None:
            base.append(_in(args.baseline.resolve(), args.cycles, args.plant))
            line += (f", baseline {1e6 * base[-1]:7.1f} us, baseline/this "
                     f"{base[-1] / here[-1]:.2f}x")
        print(line, flush=True)
    summary = f"median: this tree {1e6 * statistics.median(here):.1f} us per cycle"
    summary += f" = {100 * statistics.median(here) * RATE_HZ:.0f} % of a core at 1.5 kHz"
    if base:
        ratios = sorted(b / h for b, h in zip(base, here))
        summary += (f"; baseline {1e6 * statistics.median(base):.1f} us; baseline/this "
                    f"{statistics.median(ratios):.2f}x (range {ratios[0]:.2f}-{ratios[-1]:.2f})")
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
