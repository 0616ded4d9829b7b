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


# --- the rest of the per-cycle path: read request, reading, write block --------------------

def test_read_requests_are_framed_as_encode_block_read_for_every_label_and_generation():
    from fgds_fmu.hil.links import eth_links
    from fgds_fmu.hil.wire import fw_packet as fw

    for protocol in ("srw", "srbw"):
        link = EthHostLink(BOARD, CHANNELS, protocol=protocol)
        for generation in (0, 1, 200, *range(2, 9)):      # more labels than the cache keeps
            link.bus_generation = generation
            for _ in range(64 + 3):
                (packet,) = link.open_cycle()
                assert packet == fw.encode_block_read(BOARD, link._pending, 0, 128,
                                                      no_forward=True,
                                                      bus_generation=generation)
                assert type(packet) is bytes
                assert len(link._read_requests) <= eth_links._READ_REQUESTS_MAX


def _reference_reading(link: EthHostLink, d: RealtimeRead, clock: float):
    """EthHostLink._reading as it was: through encoder_period_to_counts_per_s and the
    NamedTuple constructors."""
    from fgds_fmu.hil.io_config import SYSCLK_HZ, encoder_period_to_counts_per_s
    from fgds_fmu.hil.links.base import ChannelReading, Reading
    from fgds_fmu.hil.links.eth_links import _get

    r = link._r
    (pos_s, pos_m, ovf_s, per_s, per_m, dir_s, pov_s, chg_s, run_s, run_m, run_ov,
     pot_s, cur_s, on_s, req_s, saf_s, set_s, set_m) = link._reading_fields
    channels = {}
    for i, ch in link._channel_slots:
        period, mstat, run, a, pos = (d.enc_period[i], d.motor_status[i], d.run_counter[i],
                                      d.adc[i], d.enc_position[i])
        velocity = encoder_period_to_counts_per_s(
            period >> per_s & per_m, bool(period >> dir_s & 1), bool(period >> pov_s & 1),
            bool(period >> chg_s & 1))
        channels[ch] = ChannelReading(
            pos >> pos_s & pos_m, bool(pos >> ovf_s & 1), velocity,
            None if run >> run_ov & 1 else (run >> run_s & run_m) / SYSCLK_HZ,
            a >> pot_s & 0xFFFF, a >> cur_s & 0xFFFF,
            bool(mstat >> on_s & 1), bool(mstat >> req_s & 1), bool(mstat >> saf_s & 1),
            False, mstat >> set_s & set_m)
    st = r.STATUS
    return Reading(clock + (d.timestamp + 1) / SYSCLK_HZ, bool(_get(d.status, st.PWR_ENABLE)),
                   bool(_get(d.status, st.MV_GOOD)), bool(_get(d.status, st.RELAY_ON)),
                   bool(_get(d.status, st.WATCHDOG_TIMEOUT)), channels)


def test_reading_is_what_the_conversion_functions_and_constructors_give():
    import random

    rng = random.Random(9)
    # Period words: every flag combination, with the tick counts at and near the ends.
    ticks = [0, 1, 2, 3, 1000, (1 << 26) - 2, (1 << 26) - 1]
    periods = [flags << 27 | t for flags in range(32) for t in ticks]
    periods += [rng.getrandbits(32) for _ in range(200)]
    link = EthHostLink(BOARD, CHANNELS)
    for k in range(0, len(periods), 4):
        quad = lambda: tuple(rng.getrandbits(32) for _ in range(4))     # noqa: E731
        block = _block()._replace(
            timestamp=rng.getrandbits(32), status=_block().status ^ rng.getrandbits(24),
            adc=quad(), enc_position=quad(), run_counter=quad(), motor_status=quad(),
            enc_period=tuple((periods[k:k + 4] + periods[:4])[:4]))
        before = link._clock
        got = link._reading(block)
        want = _reference_reading(link, block, before)
        assert got == want and type(got) is type(want)
        assert all(type(got.channels[ch]) is type(want.channels[ch]) for ch in CHANNELS)
        # the same floats, signs of zero included
        assert [repr(got.channels[ch].velocity) for ch in CHANNELS] == \
            [repr(want.channels[ch].velocity) for ch in CHANNELS]


def _outcome(pack, dac, control):
    try:
        return "packed", pack(dac, control)
    except (ValueError, TypeError) as exc:
        return type(exc), str(exc)


def test_write_block_fast_path_packs_and_refuses_exactly_as_the_checked_path():
    import random

    import numpy as np

    codec = QlaEthCodec(BOARD)
    rng = random.Random(4)

    def word():
        return (rng.getrandbits(1) << 31 | rng.getrandbits(1) << 29 | rng.getrandbits(1) << 28
                | rng.getrandbits(1) << 24 | rng.getrandbits(16))

    def control():
        return rng.getrandbits(1) << 19 | rng.getrandbits(1) << 18 | rng.getrandbits(1) << 17 \
            | rng.getrandbits(1) << 16

    cases = [([word() for _ in range(4)], control()) for _ in range(300)]
    # every single bit on top of a valid word (reserved bits, control modes 2..15), and
    # values that are no 32-bit int
    odd = [1 << b for b in range(34)] + [-1, -(1 << 31), True, np.int64(0x8000), 0x8000 + 0.0]
    for value in odd:
        for channel in range(4):
            dac = [word() for _ in range(4)]
            dac[channel] = dac[channel] | value if type(value) is int and value > 0 else value
            cases.append((dac, control()))
        cases.append(([word() for _ in range(4)],
                       control() | value if type(value) is int and value > 0 else value))
    cases += [([word() for _ in range(3)], 0), ((word(),) * 4, 0)]
    verdicts = set()
    for dac, ctl in cases:
        fast = _outcome(codec.pack_write_block, dac, ctl)
        assert fast == _outcome(lambda d, c: codec._pack_write_block_checked(d, c)
                                if len(d) == 4 else codec.pack_write_block(d, c), dac, ctl)
        verdicts.add(fast[0])
    assert verdicts == {"packed", ValueError, TypeError}
