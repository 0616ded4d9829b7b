"""The emulated boards after a stall: queued requests are taken in arrival order, and a read
the same host asked again is answered once, the latest (EmulatedAmplifier.poll)."""
from __future__ import annotations

import select
import socket
import time

import pytest
from hil_wire_double import QueueWire

from fgds_fmu.hil.wire import fw_packet as fw
from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.cli import default_box_config
from fgds_fmu.hil.transport.fpga_udp import Datagram, FpgaUdpTransport
from fgds_fmu.hil.io_config import WATCHDOG_TICK_S
from fgds_fmu.hil.loop import SimClock

RT_BYTES = 4 * 32                 # the Rev 8/9 real-time block read
HOST = ("127.0.0.1", 40000)
OTHER_HOST = ("127.0.0.1", 40001)


class AddressedWire(QueueWire):
    """QueueWire that remembers whom each reply went to, as the UDP side does."""

    def __init__(self) -> None:
        super().__init__()
        self.to: list = []
        self._peer = None

    def reply_to(self, frame) -> None:
        self._peer = frame.source

    def send(self, frame: bytes) -> None:
        super().send(frame)
        self.to.append(self._peer)


@pytest.fixture
def box():
    clock, wire = SimClock(), AddressedWire()
    amp = EmulatedAmplifier(wire, io_config=default_box_config(), clock=clock)
    amp.start()
    yield amp, wire
    amp.close()


def queue(wire, packet: bytes, via, source=HOST, stamp=None) -> None:
    d = Datagram(packet)
    d.via, d.source, d.stamp = via, source, stamp
    wire.queue.append(d)


def rt_read(board: int, tl: int) -> bytes:
    return fw.encode_block_read(board, tl, 0, RT_BYTES, no_forward=True)


def answers(wire) -> list[tuple[int, int]]:
    """(tl, source node) of each response sent."""
    out = []
    for packet in wire.sent:
        r = fw.decode_response(packet)
        out.append((r.tl, r.src_node))
    return out


def test_a_read_asked_again_is_answered_once_with_the_latest_label(box):
    amp, wire = box
    # Sequential read-write after a stall: the host timed out on board 6 (tl 1) and board 7
    # (tl 2), wrote, and is now waiting for board 6 again (tl 5).
    queue(wire, rt_read(6, 1), 6)
    queue(wire, rt_read(7, 2), 7)
    queue(wire, rt_read(6, 5), 6)
    assert amp.poll() == 3
    assert answers(wire) == [(2, 7), (5, 6)]
    assert amp.counters.superseded == 1


def test_reads_of_different_boards_registers_or_hosts_are_all_answered(box):
    amp, wire = box
    queue(wire, rt_read(6, 1), 6)
    queue(wire, rt_read(7, 2), 7)                                           # another board
    queue(wire, fw.encode_quadlet_read(6, 3, 0, no_forward=True), 6)       # a register
    queue(wire, fw.encode_quadlet_read(6, 4, 4, no_forward=True), 6)       # another register
    queue(wire, rt_read(6, 9), 6, source=OTHER_HOST)                        # another host
    amp.poll()
    assert [tl for tl, _ in answers(wire)] == [1, 2, 3, 4, 9]
    assert wire.to == [HOST] * 4 + [OTHER_HOST]
    assert amp.counters.superseded == 0


def test_each_answer_goes_to_the_host_that_asked(box):
    amp, wire = box
    queue(wire, rt_read(6, 1), 6, source=OTHER_HOST)
    queue(wire, rt_read(7, 2), 7)
    amp.poll()
    assert wire.to == [OTHER_HOST, HOST]


def test_a_batch_is_taken_in_the_order_it_arrived(box):
    amp, wire = box
    # Taken from board 6's socket first, but board 7's request came first.
    queue(wire, rt_read(6, 8), 6, stamp=2.0)
    queue(wire, rt_read(7, 7), 7, stamp=1.0)
    amp.poll()
    assert answers(wire) == [(7, 7), (8, 6)]


def test_writes_are_never_dropped_with_the_reads(box):
    amp, wire = box
    on = fw.encode_quadlet_write(6, 1, 0, 0x000C0000, no_forward=True)    # power on
    queue(wire, rt_read(6, 1), 6)
    queue(wire, on, 6)
    queue(wire, rt_read(6, 3), 6)
    amp.poll()
    assert amp.board_state(6).power
    assert answers(wire) == [(3, 6)]


def test_a_long_queue_is_taken_in_bounded_batches(box):
    amp, wire = box
    for tl in range(100):
        queue(wire, rt_read(6, tl % 64), 6)
    assert amp.poll() == 100
    # Batches of 64 and 36: the last read of each is answered.
    assert [tl for tl, _ in answers(wire)] == [63, 99 % 64]
    assert amp.counters.superseded == 98


def test_the_udp_side_stamps_datagrams_with_their_arrival():
    transport = FpgaUdpTransport([6, 7], "127.0.0.1", port=0, broadcast=False, multicast=False)
    host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        host.bind(("127.0.0.1", 0))
        b6, b7 = transport.addresses[6], transport.addresses[7]
        host.sendto(rt_read(7, 1), b7)
        host.sendto(rt_read(6, 2), b6)
        # Both queued before the first read (loopback may deliver the second one later on
        # a busy machine; then the read order would be the arrival order, not the test).
        board_sockets, deadline = list(transport._by_node.values()), time.monotonic() + 2.0
        while len(select.select(board_sockets, [], [], 0.1)[0]) < 2:
            assert time.monotonic() < deadline, "the two datagrams did not both arrive"
        got = []
        while len(got) < 2 and time.monotonic() < deadline:
            d = transport.recv(0.1)
            if d is not None:
                got.append(d)
        assert len(got) == 2
        # The sockets are read in a fixed order (board 6 first); the stamps tell the truth.
        assert [d.via for d in got] == [6, 7]
        assert all(d.stamp is not None for d in got)
        assert sorted(got, key=lambda d: d.stamp)[0].via == 7
        assert all(d.source == host.getsockname() for d in got)
    finally:
        host.close()
        transport.close()


def test_broadcast_query_steps_queued_together_are_all_carried_out(box):
    amp, wire = box
    # Broadcast-query-read-write: each query makes the boards sample and the hub answer.
    for tl in (4, 5):
        query = fw.encode_quadlet_write(fw.BROADCAST_NODE, tl, 0x1800,
                                        6 << 16 | 1 << 6 | 1 << 7, no_forward=True)
        queue(wire, query, "multicast")
    amp.poll()
    assert [tl for tl, _ in answers(wire)] == [4, 5]
    assert amp.counters.superseded == 0


def test_answer_lag_is_counted_from_the_kernel_receive_stamp(box):
    amp, wire = box
    now = time.time()
    # One datagram waited 0.5 s in the socket (a stalled emulator), one carries a stamp
    # from the future (no lag): only the first is late, by more than 1 ms and 20 ms.
    queue(wire, rt_read(6, 1), 6, stamp=now - 0.5)
    queue(wire, rt_read(7, 2), 7, stamp=now + 0.5)
    amp.poll()
    c = amp.counters
    assert (c.answered_after_1ms, c.answered_after_20ms) == (1, 1)
    assert 0.5 <= c.answer_lag_max_s < 10.0
    assert len(wire.sent) == 2
    queue(wire, rt_read(6, 3), 6, stamp=time.time() + 0.5)
    amp.poll()
    assert (c.answered_after_1ms, c.answered_after_20ms) == (1, 1)
    assert amp.counters_dict()["answered_after_20ms"] == 1


def test_frames_without_a_receive_stamp_count_no_lag(box):
    amp, wire = box
    queue(wire, rt_read(6, 1), 6)
    amp.poll()
    assert amp.counters.answer_lag_max_s == 0.0
    assert amp.counters.answered_after_1ms == 0


@pytest.fixture
def wall_box():
    """Boards on the wall clock, as `fgds amp` runs them: datagram stamps are arrivals."""
    wire = AddressedWire()
    amp = EmulatedAmplifier(wire, io_config=default_box_config())
    amp.start()
    yield amp, wire, time.time()
    amp.close()


def board6_watchdog_trips(amp) -> list[float]:
    return [t for t, kind, board, _ in amp.trips_by_board if kind == "watchdog" and board == 6]


def test_writes_that_arrived_in_time_keep_the_watchdog_across_a_stall(wall_box):
    amp, wire, start = wall_box
    period = amp.watchdog_ticks(6) * WATCHDOG_TICK_S
    # The host wrote every 2/3 of the watchdog period; the emulator was stalled meanwhile
    # and takes them all at once, four periods after start.
    arrivals = [start + k * 2 / 3 * period for k in range(6)]
    time.sleep(max(0.0, arrivals[-1] + 0.2 * period - time.time()))
    for stamp in arrivals:
        queue(wire, fw.encode_quadlet_write(6, 1, 0, 0x000C0000, no_forward=True), 6,
              stamp=stamp)
    amp.poll()
    assert board6_watchdog_trips(amp) == []
    # Without further writes it trips one watchdog period after the last one arrived.
    time.sleep(1.5 * period)
    amp.tick()
    (trip,) = board6_watchdog_trips(amp)
    assert trip == pytest.approx(arrivals[-1] - start + period, abs=0.25 * period)


def test_a_write_that_arrived_late_does_not_save_the_board(wall_box):
    amp, wire, start = wall_box
    period = amp.watchdog_ticks(6) * WATCHDOG_TICK_S
    arrivals = [start + 0.1 * period, start + 1.6 * period]    # a gap of 1.5 periods
    time.sleep(max(0.0, arrivals[-1] + 0.2 * period - time.time()))
    for stamp in arrivals:
        queue(wire, fw.encode_quadlet_write(6, 1, 0, 0x000C0000, no_forward=True), 6,
              stamp=stamp)
    amp.poll()
    (trip,) = board6_watchdog_trips(amp)
    assert trip == pytest.approx(1.1 * period, abs=0.25 * period)


def test_a_read_is_answered_from_the_state_at_its_arrival(wall_box):
    amp, wire, start = wall_box
    time.sleep(0.05)
    queue(wire, rt_read(6, 1), 6, stamp=start + 0.01)
    amp.poll()
    assert amp.time == pytest.approx(0.01, abs=0.005)


def test_a_stamp_ahead_of_the_clock_is_not_integrated_into_the_future(wall_box):
    amp, wire, start = wall_box
    queue(wire, rt_read(6, 1), 6, stamp=start + 10.0)       # a clock step, not an arrival
    amp.poll()
    assert amp.time < 1.0


def test_the_real_time_loop_takes_what_queued_before_each_tick():
    import threading

    from fgds_fmu.hil.loop import serve_amplifier

    calls: list[str] = []
    stop = threading.Event()

    class Recorder:
        protocol = "eth"

        def start(self):
            pass

        def poll(self, timeout, min_step):
            calls.append("poll" if timeout == 0.0 else "wait")
            return 0

        def tick(self, max_age):
            calls.append("tick")
            if calls.count("tick") == 3:
                stop.set()

    serve_amplifier(Recorder(), 0.001, stop)       # type: ignore[arg-type]
    ticks = [i for i, c in enumerate(calls) if c == "tick"]
    assert len(ticks) == 3 and all(calls[i - 1] == "poll" for i in ticks)
