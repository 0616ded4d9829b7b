"""Sequence tracking: the window edges and counters that mutation testing found unpinned.

Each test states a property of ``fgds_fmu.hil.wire.sequence`` that a plausible slip in the code
(an off-by-one window, a wrong default, a counter overwritten instead of incremented)
would break; ``docs/mutation_testing.md`` lists the mutants they kill and the ones that
change nothing observable.
"""
import pytest

from fgds_fmu.hil.wire.sequence import SeqClass, SequenceCounter, SequenceTracker

NEW, DUP, STALE = SeqClass.NEW, SeqClass.DUPLICATE, SeqClass.STALE


def _tracker_at(last: int, **kw) -> SequenceTracker:
    tracker = SequenceTracker(**kw)
    assert tracker.classify(last) is NEW
    return tracker


@pytest.mark.parametrize("bits", [6, 8])
def test_a_late_burst_within_a_quarter_range_is_never_accepted(bits):
    """Frames up to a quarter of the range late, even a long in-order burst of them (a
    delayed queue flushed at once), are rejected: they are old commands. On 8 bits a burst
    40 frames late; on the 6-bit 1394 label one 12 late."""
    late = 40 if bits == 8 else 12
    modulus = 1 << bits
    last = 100 % modulus
    tracker = _tracker_at(last, bits=bits, resync_after=2)
    burst = [(last - late + i) % modulus for i in range(late)]     # up to 1 behind
    assert [tracker.classify(s) for s in burst] == [STALE] * late
    assert tracker.last == last and tracker.counters.resyncs == 0


def test_the_late_window_ends_exactly_a_quarter_range_behind():
    """8 bits, last accepted 100: an in-order run of three frames whose last one is 64
    behind is still a late burst (rejected); one whose last frame is 65 behind is a sender
    that moved on during an outage (resynchronised on its third frame)."""
    tracker = _tracker_at(100)
    assert [tracker.classify(s) for s in (34, 35, 36)] == [STALE, STALE, STALE]   # 66, 65, 64 behind
    assert tracker.last == 100 and tracker.counters.resyncs == 0
    tracker = _tracker_at(100)
    assert [tracker.classify(s) for s in (33, 34, 35)] == [STALE, STALE, NEW]     # 67, 66, 65 behind
    assert tracker.last == 35 and tracker.counters.resyncs == 1


def test_anything_up_to_half_the_range_ahead_is_new():
    """8 bits: 127 ahead is new (126 counted lost), 128 ahead is ambiguous and rejected."""
    tracker = _tracker_at(0)
    assert tracker.classify(100) is NEW
    assert tracker.classify(227) is NEW
    c = tracker.counters
    assert (c.lost, c.gaps) == (99 + 126, 2)
    assert tracker.classify((227 + 128) % 256) is STALE
    assert tracker.last == 227


def test_only_consecutive_implausible_frames_resynchronise():
    """A run counts only frames each one more than the previous received frame: scattered
    implausible frames (noise, a second sender) never move the reference."""
    tracker = _tracker_at(100)
    for seq in (250, 240, 230, 20, 10, 0):        # 128..191 from 100: implausible, scattered
        assert tracker.classify(seq) is STALE
    assert tracker.counters.resyncs == 0 and tracker.last == 100
    # A plausible late frame (99) ends a run: 250, 251 (run of 2), 99, 252, 253 (run of 2).
    assert [tracker.classify(s) for s in (250, 251, 99, 252, 253)] == [STALE] * 5
    assert tracker.counters.resyncs == 0 and tracker.last == 100


def test_resync_makes_the_frame_the_reference_and_counts_every_resync():
    tracker = SequenceTracker()                    # 8 bits, resync after 3 (the defaults)
    assert tracker.classify(5) is NEW
    assert [tracker.classify(s) for s in (133, 134, 135)] == [STALE, STALE, NEW]
    assert tracker.last == 135
    assert tracker.classify(135) is DUP            # the reference is the resync frame
    assert tracker.classify(136) is NEW
    assert [tracker.classify(s) for s in (8, 9, 10)] == [STALE, STALE, NEW]
    assert tracker.counters.resyncs == 2 and tracker.last == 10


def test_default_tracker_is_8_bit_and_resyncs_after_three():
    tracker = SequenceTracker()
    assert tracker.classify(255) is NEW
    assert tracker.classify(0) is NEW              # wraps at 256
    assert [tracker.classify(s) for s in (128, 129)] == [STALE, STALE]
    assert tracker.classify(130) is NEW
    with pytest.raises(ValueError):
        tracker.classify(256)


def test_counters_survive_reset():
    tracker = SequenceTracker()
    for seq in (1, 2, 3):
        tracker.classify(seq)
    tracker.reset()
    assert tracker.classify(77) is NEW
    assert tracker.counters.new == 4


@pytest.mark.parametrize("bits, top", [(2, 3), (32, 2**32 - 1)])
def test_extreme_counter_widths_work(bits, top):
    counter = SequenceCounter(bits=bits, start=top)
    assert [counter.next(), counter.next()] == [top, 0]
    tracker = SequenceTracker(bits=bits, resync_after=2)
    assert [tracker.classify(s) for s in (top, 0, 0)] == [NEW, NEW, DUP]
    with pytest.raises(ValueError, match=r"must be 0\.\."):
        tracker.classify(top + 1)


def test_default_sender_counter_is_8_bit():
    counter = SequenceCounter(start=255)
    assert [counter.next(), counter.next()] == [255, 0]


@pytest.mark.parametrize("make, message", [
    (lambda: SequenceCounter(bits=33), "counter width must be 2..32 bits, got 33"),
    (lambda: SequenceTracker(bits=1), "counter width must be 2..32 bits, got 1"),
    (lambda: SequenceCounter(bits=4, start=16), "start must be 0..15, got 16"),
    (lambda: SequenceTracker(resync_after=1), "resync_after must be >= 2, got 1"),
    (lambda: SequenceTracker(bits=4).classify(16), "sequence number must be 0..15, got 16"),
])
def test_errors_name_the_bad_value(make, message):
    with pytest.raises(ValueError) as err:
        make()
    assert str(err.value) == message
