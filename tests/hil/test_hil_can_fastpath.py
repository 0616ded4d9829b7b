"""The fast paths of the CAN layer decide exactly as the checks they skip.

* ``QlaCanCodec.decode`` takes a known-good ID and 8 ``bytes`` through one dict lookup and
  an unrolled CRC (``crc8_update7``); here it is compared, on valid, corrupted and foreign
  frames of every role, with the one-check-at-a-time decode it replaced (kept below as the
  reference): same message, or the same exception type, reason and text.
* ``SharedPayloadVirtualBus.send_standard`` delivers what ``send(Message(...))`` does.
* ``Transport.recv(0)`` without the clock gives what the deadline loop gave.
"""
from __future__ import annotations

import random

import can
import pytest

from fgds_fmu.hil.transport.base import Transport
from fgds_fmu.hil.transport.can_bus import CanTransport, SharedPayloadVirtualBus
from fgds_fmu.hil.wire import can_codec as cc
from fgds_fmu.hil.wire.can_codec import (AdcFeedback, BoardControl, ChannelCommand,
                                         ControlMode, EncoderFeedback, FrameError,
                                         QlaCanCodec, Status, Timestamp)
from fgds_fmu.hil.wire.crc import CRC8_XOROUT, crc8_update, crc8_update7

BOARD = 6


def reference_decode(codec: QlaCanCodec, arbitration_id, data):
    """decode as it was before the fast path: every check in order, looped CRC."""
    if isinstance(arbitration_id, bool) or not isinstance(arbitration_id, int):
        raise TypeError(f"arbitration_id must be an int, not {type(arbitration_id).__name__}")
    if not isinstance(data, (bytes, bytearray)):
        raise TypeError(f"data must be bytes or bytearray, not {type(data).__name__}")
    if not 0 <= arbitration_id <= cc.MAX_STANDARD_ID:
        raise FrameError("bad_id", arbitration_id, "not an 11-bit standard ID")
    compiled = codec._by_type.get(arbitration_id >> 4)
    if compiled is None:
        raise FrameError("unknown_id", arbitration_id, "no such message type")
    if arbitration_id & 0xF != codec.board_id:
        raise FrameError("wrong_board", arbitration_id,
                         f"board {arbitration_id & 0xF}, expected {codec.board_id}")
    spec = compiled.spec
    if (codec.role == "host" and spec.from_host) or (codec.role == "amplifier"
                                                     and not spec.from_host):
        raise FrameError("wrong_direction", arbitration_id,
                         f"{spec.name} is not received by the {codec.role}")
    if len(data) != cc.DLC:
        raise FrameError("bad_dlc", arbitration_id, f"{len(data)} bytes, expected {cc.DLC}")
    head = data[:7]
    if crc8_update(compiled.crc_state, head) ^ CRC8_XOROUT != data[7]:
        raise FrameError("bad_crc", arbitration_id, f"{spec.name} CRC-8 mismatch")
    value = int.from_bytes(head, "little")
    if value & compiled.reserved_mask:
        raise FrameError("bad_field", arbitration_id,
                         f"{spec.name} reserved bits set: {value & compiled.reserved_mask:#x}")
    if value & compiled.const_mask != compiled.consts:
        raise FrameError("bad_field", arbitration_id,
                         f"{spec.name} board ID / channel count fields disagree with the ID")
    return compiled.unpack(value, spec.channel, data[6], arbitration_id)


def outcome(decode, *args):
    try:
        return ("ok", decode(*args))
    except FrameError as exc:
        return ("FrameError", exc.reason, str(exc))
    except (TypeError, ValueError) as exc:
        return (type(exc).__name__, str(exc))


def valid_frames():
    codec = QlaCanCodec(BOARD)
    messages = [BoardControl(True, True, True, False, True, 1234, 9)]
    messages += [ChannelCommand(ch, 30000 + ch, True, ch % 2 == 0, True, ControlMode.CURRENT,
                                ch) for ch in range(1, 5)]
    messages.append(Status(5, 2, 5, False, True, False, True, True, True, True, False, False,
                           True, False, 77, 200))
    messages.append(Timestamp(0xDEADBEEF, 3))
    messages += [EncoderFeedback(ch, 0x800000 + 999 * ch, False, -321 * ch, 255)
                 for ch in range(1, 5)]
    messages += [AdcFeedback(ch, 30000, 33100, False, True, False, False, False,
                             ControlMode.CURRENT, True, True, 7) for ch in range(1, 5)]
    return [codec.encode(m) for m in messages]


def corrupted(rng: random.Random, frames, n: int):
    """Valid frames with bit flips, wrong IDs, other lengths and types."""
    for _ in range(n):
        fid, data = rng.choice(frames)
        kind = rng.randrange(8)
        if kind == 0:
            buf = bytearray(data)
            buf[rng.randrange(8)] ^= 1 << rng.randrange(8)
            yield fid, bytes(buf)
        elif kind == 1:
            yield fid ^ (1 << rng.randrange(12)), data
        elif kind == 2:
            yield fid, data[:rng.randrange(8)] + bytes(rng.randrange(3) * 2)
        elif kind == 3:
            yield fid, bytearray(data)
        elif kind == 4:
            yield rng.choice([-1, 0x800, True, False, 2.0, None]), data
        elif kind == 5:
            yield fid, rng.choice([list(data), memoryview(data), "abcdefgh", None])
        elif kind == 6:
            yield rng.randrange(0x800), bytes(rng.randrange(256) for _ in range(8))
        else:
            yield fid, data


@pytest.mark.parametrize("role", ["host", "amplifier", "monitor"])
def test_decode_decides_as_the_checked_decode(role):
    codec = QlaCanCodec(BOARD, role=role)
    frames = valid_frames()
    rng = random.Random(role)
    cases = [*frames, *corrupted(rng, frames, 6000)]
    kinds = set()
    for fid, data in cases:
        got, want = outcome(codec.decode, fid, data), outcome(reference_decode, codec, fid, data)
        assert got == want, (fid, data)
        kinds.add(want[1] if want[0] == "FrameError" else want[0])
    # the sample reaches every check (and passes some frames)
    assert {"ok", "TypeError", "bad_id", "unknown_id", "wrong_board", "bad_dlc",
            "bad_crc"} <= kinds
    if role != "monitor":
        assert "wrong_direction" in kinds


def test_decode_with_a_crc_that_fits_and_a_reserved_bit_set():
    codec = QlaCanCodec(BOARD, role="host")
    fid, data = codec.encode(Timestamp(5, 1))
    compiled = codec._receivable[fid]
    head = bytearray(data[:7])
    head[5] |= 0x80                           # bits 32-47 are reserved in TIMESTAMP
    crc = crc8_update(compiled.crc_state, bytes(head)) ^ CRC8_XOROUT
    frame = bytes(head) + bytes((crc,))
    assert outcome(codec.decode, fid, frame) == outcome(reference_decode, codec, fid, frame)
    assert outcome(codec.decode, fid, frame)[1] == "bad_field"


def test_crc8_update7_is_crc8_update_of_seven_bytes():
    rng = random.Random(7)
    for _ in range(5000):
        data = bytes(rng.randrange(256) for _ in range(8))
        state = rng.randrange(256)
        assert crc8_update7(state, data) == crc8_update(state, data[:7])
    with pytest.raises(IndexError):
        crc8_update7(0, b"123456")


def test_send_standard_delivers_what_send_does():
    channel = f"fastpath-{random.random()}"
    tx = SharedPayloadVirtualBus(channel=channel)
    plain = can.Bus(interface="virtual", channel=channel)
    shared = SharedPayloadVirtualBus(channel=channel)
    try:
        for payload in (b"\x01\x02\x03\x04\x05\x06\x07\x08", bytearray(b"\x09" * 8), b""):
            tx.send(can.Message(arbitration_id=0x123, data=payload, is_extended_id=False))
            tx.send_standard(0x123, payload)
            for rx in (plain, shared):
                a, b = rx.recv(1.0), rx.recv(1.0)
                assert a is not None and b is not None
                for attr in ("arbitration_id", "is_extended_id", "is_remote_frame",
                             "is_error_frame", "channel", "dlc", "data", "is_fd", "is_rx",
                             "bitrate_switch", "error_state_indicator"):
                    assert getattr(a, attr) == getattr(b, attr), attr
                assert type(b.data) is bytearray
                assert abs(a.timestamp - b.timestamp) < 1.0
        assert plain.recv(0) is None and shared.recv(0) is None
        tx.shutdown()
        with pytest.raises(can.CanOperationError):
            tx.send_standard(0x123, b"")
        shared.shutdown()
        with pytest.raises(can.CanOperationError):
            shared.recv(0)
    finally:
        for bus in (tx, plain, shared):
            bus.shutdown()


class _Scripted(Transport):
    """Gives (frame, ours) pairs in order, then nothing."""

    def __init__(self, items):
        super().__init__()
        self.items = list(items)

    def send(self, frame):
        raise NotImplementedError

    def _recv_internal(self, timeout):
        return self.items.pop(0) if self.items else (None, True)

    def _close(self):
        pass


def test_a_poll_drops_a_foreign_frame_and_ends_as_the_deadline_loop_did():
    t = _Scripted([("x", False), ("y", True)])
    assert t.recv(0) is None                # the foreign frame ends the poll
    assert (t.counters.received, t.counters.dropped) == (0, 1)
    assert t.recv(0.0) == "y"
    assert t.recv(0) is None
    assert (t.counters.received, t.counters.dropped) == (1, 1)
    with pytest.raises(ValueError):
        t.recv(-1.0)


def test_can_transport_over_the_shared_bus_round_trip_and_checks():
    channel = f"fastpath-{random.random()}"
    a, b = CanTransport("virtual", channel), CanTransport("virtual", channel)
    try:
        a.send(cc.CanFrame(0x7FF, b"\x00" * 8))
        a.send(cc.CanFrame(0, b""))
        assert b.recv(1.0) == (0x7FF, b"\x00" * 8)
        assert b.recv(0) == (0, b"")
        assert b.recv(0) is None
        for bad in ((0x800, b""), (-1, b""), (True, b""), (1, b"123456789"), (1, "ab")):
            with pytest.raises(ValueError):
                a.send(bad)
        assert a.counters.sent == 2
    finally:
        a.close()
        b.close()


def test_shared_bus_receive_queue_with_plain_virtual_buses_and_filters():
    """The shared bus's SimpleQueue takes frames from a plain VirtualBus; filters still
    apply; a bounded rx_queue_size keeps python-can's Queue; shutdown leaves the channel."""
    from can.interfaces.virtual import channels

    channel = f"fastpath-{random.random()}"
    plain = can.Bus(interface="virtual", channel=channel)
    shared = SharedPayloadVirtualBus(channel=channel)
    bounded = SharedPayloadVirtualBus(channel=channel, rx_queue_size=4)
    try:
        import queue
        assert type(shared.queue) is queue.SimpleQueue
        assert type(bounded.queue) is queue.Queue
        assert shared.queue in channels[channel] and bounded.queue in channels[channel]
        plain.send(can.Message(arbitration_id=0x10, data=b"\x01", is_extended_id=False))
        for rx in (shared, bounded):
            m = rx.recv(1.0)
            assert m is not None and m.arbitration_id == 0x10 and m.data == b"\x01"
        shared.set_filters([{"can_id": 0x20, "can_mask": 0x7FF, "extended": False}])
        plain.send(can.Message(arbitration_id=0x10, data=b"\x02", is_extended_id=False))
        plain.send(can.Message(arbitration_id=0x20, data=b"\x03", is_extended_id=False))
        m = shared.recv(1.0)
        assert m is not None and m.arbitration_id == 0x20
        assert shared.recv(0) is None
        shared.shutdown()
        assert all(type(q) is not queue.SimpleQueue for q in channels[channel])
    finally:
        for bus in (plain, shared, bounded):
            bus.shutdown()


def test_kind_encoders_give_the_frames_and_errors_of_encode():
    codec = QlaCanCodec(BOARD)
    decoded = [QlaCanCodec(BOARD).decode(*f) for f in valid_frames()]
    bad = [ChannelCommand(1, 0x10000, True, False, False, ControlMode.CURRENT, 1),
           ChannelCommand(1, 5, True, False, False, ControlMode.CURRENT, 256),
           ChannelCommand(1, 5.0, True, False, False, ControlMode.CURRENT, 1),
           EncoderFeedback(2, 0x800000, False, 1 << 22, 1), Timestamp(-1, 0),
           Timestamp(1, "x"), AdcFeedback(1, 1, 1, 2, False, False, False, False,
                                          ControlMode.CURRENT, False, False, 1)]
    for message in decoded + bad:
        channel = message[0] if type(message) in (ChannelCommand, EncoderFeedback,
                                                  AdcFeedback) else 0
        for kind in {(type(message), channel), (Timestamp, 0), (ChannelCommand, 3)}:
            encode = codec.encoder(*kind)
            assert outcome(encode, message) == outcome(codec.encode, message), (kind, message)
    with pytest.raises(ValueError):
        codec.encoder(Status, 1)


class _Index:
    """An integer that is not an int: SequenceTracker.classify takes its checked path."""

    def __init__(self, value: int) -> None:
        self.value = value

    def __index__(self) -> int:
        return self.value


@pytest.mark.parametrize("bits", [2, 3, 8])
def test_classify_in_order_shortcut_decides_as_the_checked_path(bits):
    from fgds_fmu.hil.wire.sequence import SequenceTracker

    rng = random.Random(bits)
    mask = (1 << bits) - 1
    fast, checked = SequenceTracker(bits), SequenceTracker(bits)
    seq = 0
    for _ in range(20000):
        step = rng.choice([1, 1, 1, 1, 0, 2, 3, -1, -2, mask // 2, mask // 2 + 1, rng.randrange(mask + 1)])
        seq = (seq + step) & mask
        assert fast.classify(seq) == checked.classify(_Index(seq))
        assert (fast.last, fast._previous, fast._run) == (checked.last, checked._previous,
                                                          checked._run)
    assert fast.counters == checked.counters
    assert fast.counters.new > 1000 and fast.counters.duplicate and fast.counters.stale
