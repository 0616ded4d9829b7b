"""Rolling sequence counters: the sender side and the receive-side classifier.

Every CAN frame carries an 8-bit counter (``interfaces/qla_can.dbc``); on UDP the host
numbers its reads (the FPGA echoes the 6-bit 1394 label and ranks nothing,
``docs/dvrk_protocol.md``). The receiver accepts only frames that are strictly newer than
the last accepted one -- a modular distance in ``1 .. 2**(bits-1) - 1`` -- and rejects
repeats and older (reordered) frames, counting the frames skipped over as lost (the
"repeated / wrong sequence" states of AUTOSAR E2E profile 1, AUTOSAR_PRS_E2EProtocol).

A modular counter cannot tell "much newer" from "older": after an outage longer than half
the counter range every new frame would look stale. Frames up to a quarter of the range
behind the last accepted one are plausible late arrivals (delay, reordering, duplicates)
and always rejected. Frames further behind are implausible; ``resync_after`` of them in a
row, each one more than the previous received frame, are taken as a sender that moved on
during an outage: the last of them is accepted as new and counted in ``resyncs``. So a
late or repeated frame is never accepted, at the price of up to a quarter range of
rejected frames after some outages.
"""
from __future__ import annotations

import enum
import operator
from dataclasses import dataclass


class SeqClass(enum.Enum):
    """Classification of a received sequence number."""

    NEW = "new"
    DUPLICATE = "duplicate"
    STALE = "stale"


@dataclass
class SequenceCounters:
    """What a :class:`SequenceTracker` has seen so far."""

    new: int = 0
    duplicate: int = 0
    stale: int = 0
    #: Frames skipped over between two accepted frames (a lower bound after long outages,
    #: since the counter wraps).
    lost: int = 0
    #: Number of jumps that skipped at least one frame.
    gaps: int = 0
    #: Times the tracker re-synchronised after a run of in-order rejected frames.
    resyncs: int = 0


def _check_bits(bits: int) -> int:
    bits = operator.index(bits)
    if not 2 <= bits <= 32:
        raise ValueError(f"counter width must be 2..32 bits, got {bits}")
    return bits


class SequenceCounter:
    """Sender side: ``next()`` yields 0, 1, ..., 2**bits - 1, 0, ..."""

    def __init__(self, bits: int = 8, start: int = 0) -> None:
        self._mask = (1 << _check_bits(bits)) - 1
        start = operator.index(start)
        if not 0 <= start <= self._mask:
            raise ValueError(f"start must be 0..{self._mask}, got {start}")
        self._next = start

    def next(self) -> int:
        value = self._next
        self._next = (value + 1) & self._mask
        return value


class SequenceTracker:
    """Receive side of one stream (one CAN ID, or one kind of UDP request)."""

    def __init__(self, bits: int = 8, resync_after: int = 3) -> None:
        bits = _check_bits(bits)
        resync_after = operator.index(resync_after)
        if resync_after < 2:
            raise ValueError(f"resync_after must be >= 2, got {resync_after}")
        self._modulus = 1 << bits
        self._mask = self._modulus - 1
        self._half = self._modulus >> 1
        self._recent = self._modulus >> 2     # plausibly late: at most this far behind
        self._resync_after = resync_after
        self.counters = SequenceCounters()
        self._last: int | None = None       # last accepted sequence number
        self._previous: int | None = None   # last received sequence number, accepted or not
        self._run = 0                       # length of the current run of implausible frames

    @property
    def last(self) -> int | None:
        """Sequence number of the last accepted frame (None before the first)."""
        return self._last

    def reset(self) -> None:
        """Forget the stream state (keeps the counters), e.g. after a peer restart."""
        self._last = self._previous = None
        self._run = 0

    def classify(self, seq: int) -> SeqClass:
        """Classify ``seq`` and update the counters; NEW frames become the reference."""
        last = self._last
        if last is not None and type(seq) is int and seq == (last + 1) & self._mask:
            # The next number in order: what the checks below conclude, without them.
            self._last = self._previous = seq
            self._run = 0
            self.counters.new += 1
            return SeqClass.NEW
        seq = operator.index(seq)
        if not 0 <= seq <= self._mask:
            raise ValueError(f"sequence number must be 0..{self._mask}, got {seq}")
        counters = self.counters
        previous, self._previous = self._previous, seq
        if self._last is None:
            self._last = seq
            counters.new += 1
            return SeqClass.NEW
        distance = (seq - self._last) & self._mask
        if 0 < distance < self._half:
            if distance > 1:
                counters.lost += distance - 1
                counters.gaps += 1
            self._last = seq
            self._run = 0
            counters.new += 1
            return SeqClass.NEW
        implausible = self._half <= distance < self._modulus - self._recent
        if not implausible:
            self._run = 0
        elif self._run and previous is not None and seq == ((previous + 1) & self._mask):
            self._run += 1
        else:
            self._run = 1
        if self._run >= self._resync_after:
            self._last = seq
            self._run = 0
            counters.resyncs += 1
            counters.new += 1
            return SeqClass.NEW
        if distance == 0:
            counters.duplicate += 1
            return SeqClass.DUPLICATE
        counters.stale += 1
        return SeqClass.STALE
