"""Rolling sequence counters: sender and receive-side classification."""
import pytest

from fgds_fmu.hil.wire.sequence import SeqClass, SequenceCounter, SequenceCounters, SequenceTracker

NEW, DUP, STALE = SeqClass.NEW, SeqClass.DUPLICATE, SeqClass.STALE


def test_crafted_sequence_with_wrap_around():
    tracker = SequenceTracker(bits=8, resync_after=3)
    script = [
        (250, NEW), (251, NEW), (252, NEW),
        (252, DUP),                   # repeated frame
        (251, STALE),                 # reordered, older
        (254, NEW),                   # 253 lost
        (255, NEW), (0, NEW), (1, NEW),   # across the wrap
        (0, STALE),                   # older across the wrap
        (5, NEW),                     # 2, 3, 4 lost
        (5, DUP),
        (133, STALE),                 # 128 ahead of 5: ambiguous, so not newer
        (134, STALE),
        (135, NEW),                   # third in-order reject: the sender moved on
        (136, NEW),
    ]
    assert [tracker.classify(seq) for seq, _ in script] == [kind for _, kind in script]
    assert tracker.counters == SequenceCounters(new=10, duplicate=2, stale=4, lost=4, gaps=2,
                                                resyncs=1)
    assert tracker.last == 136


def test_reordering_and_duplicates_never_resynchronise():
    tracker = SequenceTracker()
    for seq in (10, 12, 11, 13, 13, 12, 14, 16, 15, 15, 17):
        tracker.classify(seq)
    assert tracker.counters.resyncs == 0
    assert tracker.last == 17
    assert (tracker.counters.stale, tracker.counters.duplicate) == (4, 1)
    # Gaps are counted when first seen (11 and 15 arrived late, after 12 and 16).
    assert tracker.counters.lost == 2
    # Two late frames then a repeat of the last one, all in order: still rejected.
    assert [tracker.classify(s) for s in (15, 16, 17)] == [STALE, STALE, DUP]
    assert tracker.counters.resyncs == 0


def test_long_outage_resynchronises_after_the_configured_run():
    tracker = SequenceTracker(bits=6, resync_after=2)      # a 1394 transaction label
    for seq in range(10):
        assert tracker.classify(seq) is NEW
    # 40 frames lost: 49 is 40 ahead of 9, beyond the +31 window of a 6-bit counter.
    assert tracker.classify(49 % 64) is STALE
    assert tracker.classify(50 % 64) is NEW
    assert tracker.counters.resyncs == 1 and tracker.classify(51) is NEW


def test_sender_counter_wraps():
    counter = SequenceCounter(bits=8, start=254)
    assert [counter.next() for _ in range(4)] == [254, 255, 0, 1]
    assert [SequenceCounter(bits=6).next() for _ in range(1)] == [0]


def test_invalid_arguments():
    with pytest.raises(ValueError):
        SequenceTracker(bits=8).classify(256)
    with pytest.raises(ValueError):
        SequenceTracker(bits=8).classify(-1)
    with pytest.raises(TypeError):
        SequenceTracker().classify(1.0)
    with pytest.raises(ValueError):
        SequenceTracker(resync_after=1)
    with pytest.raises(ValueError):
        SequenceCounter(bits=1)
    tracker = SequenceTracker()
    tracker.classify(3)
    tracker.reset()
    assert tracker.last is None and tracker.classify(200) is NEW
