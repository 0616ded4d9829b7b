"""FaultInjector: spec parsing, reproducibility, rates, blackout, delay and reorder."""
import collections
import math
import time

import pytest

from fgds_fmu.hil.wire.can_codec import CanFrame
from fgds_fmu.hil.transport.faults import FaultInjector, FaultSpec
from fgds_fmu.hil.transport import CanTransport, Transport

SPEC = "drop=0.05,dup=0.05,reorder=0.05,corrupt=0.05,delay=0.01,blackout=0.5@0.040"


class MemoryTransport(Transport):
    """Records what is sent; recv returns what a test queued."""

    def __init__(self):
        super().__init__()
        self.sent = []
        self.inbox = collections.deque()

    def send(self, frame):
        self.sent.append(frame)

    def _recv_internal(self, timeout):
        return self.inbox.popleft() if self.inbox else None, True

    def _close(self):
        pass


class SimClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _payload(index):
    # The index four times: a single flipped bit leaves a majority that identifies it.
    return index.to_bytes(4, "big") * 4


def _index_of(payload):
    copies = collections.Counter(payload[i:i + 4] for i in range(0, 16, 4))
    return int.from_bytes(copies.most_common(1)[0][0], "big")


def _run(spec, seed, n, step=1e-3):
    inner, clock = MemoryTransport(), SimClock()
    injector = FaultInjector(inner, spec, seed=seed, now=clock)
    for i in range(n):
        clock.t = i * step
        injector.send(_payload(i))
    injector.flush()
    return inner.sent, injector.send_faults


def test_spec_parsing():
    spec = FaultSpec.parse(SPEC)
    assert (spec.drop, spec.dup, spec.reorder, spec.corrupt, spec.delay) == (0.05,) * 4 + (0.01,)
    assert spec.blackouts == ((0.5, 0.040),)
    assert FaultSpec.parse(str(spec)) == spec
    assert FaultSpec.parse("") == FaultSpec()
    both = FaultSpec.parse(" blackout=0.1@0.01 , blackout=1@2,delay=0.2,delay_s=0.003 ")
    assert both.blackouts == ((0.1, 0.01), (1.0, 2.0)) and both.delay_s == 0.003


@pytest.mark.parametrize("bad, message", [
    ("drop", "not key=value"), ("drop=", "not key=value"), ("=0.1", "not key=value"),
    ("drop=0.1,", "not key=value"), ("drop=x", "expected a number"),
    ("drop=1.5", "probability"), ("drop=-0.1", "probability"), ("drop=nan", "finite"),
    ("drop=0.1,drop=0.2", "twice"), ("jitter=0.1", "unknown fault spec key"),
    ("blackout=0.5", "start@duration"), ("blackout=0.5@0", "duration > 0"),
    ("blackout=-1@0.1", "start >= 0"), ("delay_frames=0", ">= 1"),
    ("delay_frames=2.5", "integer"), ("delay_frames=2,delay_s=0.1", "not both"),
    ("corrupt_bits=0", ">= 1"),
])
def test_bad_specs_are_rejected(bad, message):
    with pytest.raises(ValueError, match=message):
        FaultSpec.parse(bad)


def test_same_seed_same_faults():
    first, counters_1 = _run(SPEC, seed=42, n=3000)
    second, counters_2 = _run(SPEC, seed=42, n=3000)
    other, _ = _run(SPEC, seed=43, n=3000)
    assert first == second and counters_1 == counters_2
    assert first != other


def test_rates_are_within_binomial_bounds():
    n = 20_000
    spec = "drop=0.05,dup=0.05,reorder=0.05,corrupt=0.05,delay=0.01"
    sent, c = _run(spec, seed=7, n=n)

    def within(count, trials, p):
        mean, sigma = trials * p, math.sqrt(trials * p * (1 - p))
        assert abs(count - mean) < 5 * sigma, (count, mean, sigma)

    survivors = n - c.dropped
    within(c.dropped, n, 0.05)
    within(c.corrupted, survivors, 0.05)
    within(c.duplicated, survivors, 0.05)
    within(c.delayed, survivors, 0.01)
    within(c.reordered, survivors - c.delayed, 0.05)
    # Every frame is accounted for once flushed: duplicates add one, drops remove one.
    assert c.frames == n and c.delivered == len(sent) == n - c.dropped + c.duplicated
    # A corrupted frame differs from its original in exactly one bit and keeps its length.
    corrupted = 0
    for payload in sent:
        original = _payload(_index_of(payload))
        assert len(payload) == len(original)
        flips = sum(bin(a ^ b).count("1") for a, b in zip(payload, original))
        assert flips in (0, 1)
        corrupted += flips
    # Duplicates of corrupted frames repeat the same corruption.
    assert c.corrupted <= corrupted <= 2 * c.corrupted
    # Delays and reorders move frames, never by more than the configured 3 frames.
    order = [_index_of(p) for p in sent]
    assert order != sorted(order)
    assert max(a - b for a, b in zip(order, order[1:])) <= 3


def test_blackout_window_is_exact():
    sent, c = _run("blackout=0.5@0.040", seed=1, n=1000)          # one frame per ms
    lost = sorted(set(range(1000)) - {_index_of(p) for p in sent})
    assert lost == [i for i in range(1000) if 0.5 <= i * 1e-3 < 0.5 + 0.040]
    assert len(lost) == 40 and c.blackout == 40 and c.dropped == 0


def test_reorder_swaps_with_the_next_frame():
    inner, clock = MemoryTransport(), SimClock()
    injector = FaultInjector(inner, FaultSpec(reorder=1.0), seed=0, now=clock)
    injector.send(b"a")
    assert inner.sent == []
    injector.send(b"b")          # b is held as well; a is released after it
    assert inner.sent == [b"a"]
    injector.flush()
    assert inner.sent == [b"a", b"b"]


def test_delay_by_frames_and_by_sim_time():
    inner, clock = MemoryTransport(), SimClock()
    by_frames = FaultInjector(inner, "delay=1,delay_frames=2", seed=0, now=clock)
    by_frames.send(b"x")
    by_frames.send(b"1")
    assert inner.sent == []
    by_frames.send(b"2")                                # 2 frames after x: x is due
    assert inner.sent == [b"x"]
    by_frames.flush()
    assert inner.sent == [b"x", b"1", b"2"]
    assert by_frames.send_faults.delayed == 3

    inner, clock = MemoryTransport(), SimClock()
    by_time = FaultInjector(inner, "delay=1,delay_s=0.005", seed=0, now=clock)
    by_time.send(b"y")
    clock.t = 0.004
    by_time.poll()
    assert inner.sent == []
    clock.t = 0.005
    by_time.poll()
    assert inner.sent == [b"y"]


def test_can_frames_keep_id_and_length():
    inner, clock = MemoryTransport(), SimClock()
    injector = FaultInjector(inner, "corrupt=1,corrupt_bits=3", seed=5, now=clock)
    frame = CanFrame(0x026, bytes(8))
    for _ in range(50):
        injector.send(frame)
    assert injector.send_faults.corrupted == 50
    for out in inner.sent:
        assert out.arbitration_id == 0x026 and len(out.data) == 8
        assert sum(bin(b).count("1") for b in out.data) == 3


def test_recv_direction_with_wall_clock_delay(virtual_channel):
    sender = CanTransport("virtual", virtual_channel)
    receiver = FaultInjector(CanTransport("virtual", virtual_channel), "delay=1,delay_s=0.05",
                             seed=3, direction="recv")
    with sender, receiver:
        sender.send(CanFrame(0x026, b"\x01"))
        start = time.monotonic()
        frame = receiver.recv(timeout=2.0)
        elapsed = time.monotonic() - start
        assert frame == CanFrame(0x026, b"\x01")
        assert 0.045 <= elapsed < 1.0
        assert receiver.recv_faults.delayed == 1 and receiver.send_faults.frames == 0
        assert receiver.recv(timeout=0.01) is None


def test_recv_direction_drops_and_keeps_waiting(virtual_channel):
    sender = CanTransport("virtual", virtual_channel)
    receiver = FaultInjector(CanTransport("virtual", virtual_channel), "blackout=0@1000",
                             seed=3, direction="both")
    with sender, receiver:
        for i in range(5):
            sender.send(CanFrame(0x026, bytes([i])))
        assert receiver.recv(timeout=0.05) is None
        assert receiver.recv_faults.blackout == 5
