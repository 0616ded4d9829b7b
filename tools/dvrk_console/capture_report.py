"""What a dVRK host asked of `fgds amp` and how it was answered, from a `--capture` file.

    .venv/bin/python tools/dvrk_console/capture_report.py run.jsonl [--timeout-ms 20]

Prints, from the capture alone (fgds_fmu.hil.transport.capture, fw_packet):

* every kind of request (tcode, board, address space and register) with its count, how
  many reads were answered, and the worst answer latency;
* reads left unanswered, and reads answered later than the host's receive timeout
  (EthUdpPort: 20 ms, the library's default), which the host counts as failed;
* the host's I/O cycle: the interval between broadcast queries (write of 0x1800, protocol
  broadcast-query-read-write, the console's default) or else between real-time block
  reads of the lowest board: mean, standard deviation, percentiles, longest gap.

Exit status 0, or 1 if the capture cannot be read.
"""
from __future__ import annotations

import argparse
import collections
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from fgds_fmu.hil.wire import fw_packet as fw  # noqa: E402
from fgds_fmu.hil.wire.eth_codec import PacketError  # noqa: E402
from fgds_fmu.hil.transport.capture import read_capture  # noqa: E402

SPACES = {0x0: "main", 0x1: "hub", 0x2: "PROM", 0x3: "QLA-PROM", 0x4: "eth", 0x5: "fw",
          0x6: "Dallas", 0x7: "data-buf", 0x8: "waveform", 0x9: "ctrl", 0xA: "ESPM",
          0xB: "board-specific"}
BOARD_REGS = {0: "STATUS", 1: "PHY_REQ", 2: "PHY_RESP", 3: "WATCHDOG", 4: "HW_VERSION",
              5: "TEMP", 6: "DOUT", 7: "FW_VERSION", 8: "PROM_STATUS", 9: "PROM_RESULT",
              10: "DIGIN", 11: "IP_ADDR", 12: "ETH_STATUS", 13: "DALLAS_STATUS",
              14: "IO_EXP", 15: "GIT_DESC"}
CHANNEL_REGS = {0: "ADC", 1: "DAC", 4: "PRELOAD", 5: "ENC_POS", 6: "ENC_PERIOD", 7: "QTR1",
                8: "DOUT_CTRL", 9: "QTR5", 10: "RUN", 11: "MOTOR_CONFIG", 12: "MOTOR_STATUS"}


def register_name(address: int) -> str:
    address &= 0xFFFF
    space, channel, offset = address >> 12, (address >> 4) & 0xFF, address & 0xF
    if address == 0x1800:
        return "hub query 0x1800"
    if space == 0 and channel == 0:
        return f"{BOARD_REGS.get(offset, 'reg')} {address:#06x}"
    if space == 0:
        return f"ch{channel} {CHANNEL_REGS.get(offset, 'reg')} {address:#06x}"
    return f"{SPACES.get(space, 'space')} {address:#06x}"


def kind_of(req: fw.FwRequest) -> str:
    node = "all" if req.dest_node == fw.BROADCAST_NODE else f"board {req.dest_node}"
    name = register_name(req.address)
    if req.tcode in (fw.BREAD, fw.BWRITE) and req.address & 0xFFFF == 0:
        name = f"real-time block {req.length} B"
    size = f" {req.length} B" if req.tcode == fw.BREAD and "block" not in name else ""
    return f"{fw.TCODE_NAMES[req.tcode]:6} {node:8} {name}{size}"


def expects_answer(req: fw.FwRequest) -> bool:
    if req.tcode in (fw.QREAD, fw.BREAD):
        return req.dest_node != fw.BROADCAST_NODE or req.no_forward
    # the broadcast query is answered by the hub with its memory (Rev 9 Ethernet-only)
    return req.tcode == fw.QWRITE and req.address & 0xFFFF == 0x1800 and req.no_forward


def pct(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("capture")
    parser.add_argument("--timeout-ms", type=float, default=20.0)
    args = parser.parse_args(argv)
    try:
        packets = list(read_capture(args.capture))
    except (OSError, ValueError) as exc:
        print(f"capture_report: error: {exc}", file=sys.stderr)
        return 1
    kinds: dict[str, list] = collections.defaultdict(lambda: [0, 0, 0.0, 0])
    pending: dict[tuple[int, int], tuple[float, str, object]] = {}
    unanswered: collections.Counter = collections.Counter()
    late: collections.Counter = collections.Counter()
    undecodable: collections.Counter = collections.Counter()
    first_unanswered: dict[str, float] = {}
    queries, hub_reads = [], []
    latencies = []
    t_end = packets[-1].t if packets else 0.0
    lowest = None
    for p in packets:
        if p.direction == "rx":
            try:
                req = fw.decode_request(p.payload)
            except PacketError as exc:
                undecodable[exc.reason] += 1
                continue
            k = kind_of(req)
            kinds[k][0] += 1
            if req.tcode == fw.QWRITE and req.address & 0xFFFF == 0x1800:
                queries.append(p.t)
            if req.tcode == fw.BREAD and req.address & 0xFFFF == 0 \
                    and req.dest_node != fw.BROADCAST_NODE:
                lowest = req.dest_node if lowest is None else min(lowest, req.dest_node)
                hub_reads.append((p.t, req.dest_node))
            if expects_answer(req):
                kinds[k][3] += 1
                response_tcode = fw.QRESPONSE if req.tcode == fw.QREAD else fw.BRESPONSE
                old = pending.pop((req.tl, response_tcode), None)
                if old is not None:
                    unanswered[old[1]] += 1
                    first_unanswered.setdefault(old[1], old[0])
                pending[(req.tl, response_tcode)] = (p.t, k, req)
        else:
            try:
                resp = fw.decode_response(p.payload)
            except PacketError as exc:
                undecodable["tx " + exc.reason] += 1
                continue
            item = pending.pop((resp.tl, resp.tcode), None)
            if item is None:
                continue
            t0, k, _ = item
            dt = p.t - t0
            latencies.append(dt)
            kinds[k][1] += 1
            kinds[k][2] = max(kinds[k][2], dt)
            if dt * 1e3 > args.timeout_ms:
                late[k] += 1
    for t0, k, _ in pending.values():
        if t_end - t0 > args.timeout_ms / 1e3:
            unanswered[k] += 1
            first_unanswered.setdefault(k, t0)
    rx = sum(p.direction == "rx" for p in packets)
    print(f"capture {args.capture}: {len(packets)} datagrams ({rx} received, "
          f"{len(packets) - rx} sent) over {t_end:.1f} s")
    print(f"{'requests':>9} {'answered':>8} {'max ms':>7}  kind")
    for k in sorted(kinds, key=lambda k: -kinds[k][0]):
        n, answered, worst, expected = kinds[k]
        ans = f"{answered}/{expected}" if expected else "-"
        print(f"{n:9d} {ans:>8} {worst * 1e3:7.2f}  {k}")
    if latencies:
        print(f"answer latency: median {statistics.median(latencies) * 1e3:.3f} ms, "
              f"p99 {pct(latencies, 0.99) * 1e3:.3f} ms, max {max(latencies) * 1e3:.3f} ms")
    for k, n in unanswered.most_common():
        print(f"UNANSWERED {n} x {k} (first at {first_unanswered[k]:.3f} s)")
    for k, n in late.most_common():
        print(f"LATE (> {args.timeout_ms:g} ms) {n} x {k}")
    for reason, n in undecodable.most_common():
        print(f"UNDECODABLE {n} x {reason}")
    if len(queries) > 2:
        times, what = queries, "broadcast query (0x1800)"
    else:
        times = [t for t, b in hub_reads if b == lowest]
        what = f"real-time block read of board {lowest}"
    gaps = [b - a for a, b in zip(times, times[1:])]
    if len(gaps) > 2:
        mean = statistics.fmean(gaps)
        print(f"host I/O cycle ({what}, {len(times)} cycles from {times[0]:.3f} s): "
              f"period mean {mean * 1e3:.3f} ms ({1 / mean:.0f} Hz), "
              f"std {statistics.pstdev(gaps) * 1e3:.3f} ms, "
              f"p1 {pct(gaps, 0.01) * 1e3:.3f} ms, p99 {pct(gaps, 0.99) * 1e3:.3f} ms, "
              f"max {max(gaps) * 1e3:.3f} ms at {times[gaps.index(max(gaps))]:.3f} s")
    else:
        print("host I/O cycle: too few cycles to time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
