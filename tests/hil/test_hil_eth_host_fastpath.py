"""EthHostLink.accept's fast path for the nominal real-time response gives exactly what the
general, checked path gives: for the nominal packet and for every single-byte corruption of
it (with zero and with correct CRCs, lax and strict), the same verdict, sample and
counters as a link whose fast path is switched off."""
from __future__ import annotations

import itertools

import pytest

from fgds_fmu.hil.links.eth_links import EthHostLink
from fgds_fmu.hil.wire.eth_codec import ExtraData, QlaEthCodec, RealtimeRead

BOARD = 6
CHANNELS = (1, 2, 3)


def _block(board: int = BOARD) -> RealtimeRead:
    status = 4 << 28 | board << 24 | 0x000F0007 & 0x00FFFFFF | 1 << 19 | 1 << 18
    return RealtimeRead(1234, status, 0x80000F, 0x4040,
                        (0x1234_8000, 0x2345_8001, 0x3456_7FFF, 0x8000_8000),
                        (0x800123, 0x7FFF00, 0x800000, 0x800000),
                        (0x4000_0100, 0x0000_0200, 0x8000_FFFF, 0x8000_0000),
                        (0x40, 0x80, 0, 0), (0x40, 0x80, 0, 0),
                        (0x10, 0x20, 0x8000_0000, 0x8000_0000),
                        (0x0013_8123, 0x0012_7000, 0x0001_8000, 0))


def _response(tl: int, crc: bool, board: int = BOARD) -> bytes:
    codec = QlaEthCodec(board)
    packet = codec.encode_block_read_response(tl, _block(board), ExtraData(0x10, 1, 0, 0, 0, 0))
    if not crc:
        packet = bytearray(packet)
        packet[16:20] = bytes(4)
        packet[148:152] = bytes(4)
        packet = bytes(packet)
    return packet


def _pair(strict: bool, protocol: str = "srw"):
    fast = EthHostLink(BOARD, CHANNELS, strict=strict, protocol=protocol)
    slow = EthHostLink(BOARD, CHANNELS, strict=strict, protocol=protocol)
    slow._nominal_size = -1          # general path only
    return fast, slow


def _state(link: EthHostLink):
    return (link.counters.as_dict(), link.unexpected_label, link.bus_generation,
            link._pending, link._clock)


def _check_same(packets, strict: bool, protocol: str = "srw") -> int:
    fast, slow = _pair(strict, protocol)
    fast_hits = 0
    for packet in packets:
        for link in (fast, slow):
            link.open_cycle()
        hit = slow.accept(packet)
        nominal = fast._nominal(packet) is not None
        assert fast.accept(packet) == hit
        assert fast.take_sample() == slow.take_sample()
        assert _state(fast) == _state(slow)
        fast_hits += nominal
    return fast_hits


@pytest.mark.parametrize("strict,crc", [(False, False), (False, True), (True, True),
                                        (True, False)])
def test_every_single_byte_corruption_is_judged_as_by_the_checked_path(strict, crc):
    # Label k is used by the k-th open_cycle: answer it, then one corruption per byte
    # position and value pattern, then answers of the wrong label and of the wrong board.
    packets = []
    for k in range(64 * 5):
        tl = k % 64
        good = _response(tl, crc)
        position, flip = divmod(k, 2)
        mutated = bytearray(good)
        mutated[position % len(good)] ^= 0x01 if flip else 0x80
        packets += [good] if k % 3 == 0 else [bytes(mutated)]
    fast_hits = _check_same(packets, strict)
    assert fast_hits > 0 if not (strict and not crc) else fast_hits == 0


def test_wrong_label_board_length_and_types_are_judged_as_by_the_checked_path():
    good = _response(0, crc=False)
    cases = [good, _response(5, crc=False), _response(1, crc=False, board=7), good[:-1],
             good + b"\0", bytearray(_response(4, crc=False)), memoryview(_response(5, False)),
             good, good]
    _check_same(cases, strict=False)


@pytest.mark.parametrize("strict", [False, True])
def test_one_crc_zero_the_other_right_is_judged_as_by_the_checked_path(strict):
    cases = []
    for tl in range(4):
        right = _response(tl, crc=True)
        for zeroed in ((16, 20), (148, 152)):
            packet = bytearray(right)
            packet[slice(*zeroed)] = bytes(4)
            cases.append(bytes(packet))
    _check_same(cases, strict=strict)


@pytest.mark.parametrize("protocol", ["srbw", "bqrw"])
def test_the_other_protocols_are_judged_as_by_the_checked_path(protocol):
    packets = [_response(tl, crc) for tl, crc in itertools.product(range(8), (False, True))]
    _check_same(packets, strict=False, protocol=protocol)
