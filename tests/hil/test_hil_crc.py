"""CRC-8/SAE-J1850 and the IEEE-1394 CRC-32."""
import random
import zlib

import pytest

from fgds_fmu.hil.wire.can_codec import FrameError, QlaCanCodec
from fgds_fmu.hil.wire.crc import crc8_sae_j1850, crc8_update, crc32_1394


def test_crc8_check_value():
    # Catalogued check value of CRC-8/SAE-J1850 (the CRC catalogue's check value 0x4B).
    assert crc8_sae_j1850(b"123456789") == 0x4B


def test_crc8_table_matches_bitwise(ref):
    rng = random.Random(8)
    for length in range(0, 20):
        data = bytes(rng.getrandbits(8) for _ in range(length))
        assert crc8_sae_j1850(data) == ref.crc8(data)
    # The codec seeds the register with the ID bytes: same result as one pass.
    seeded = crc8_update(crc8_update(0xFF, b"\x00\x26"), b"1234567") ^ 0xFF
    assert seeded == ref.crc8(b"\x00\x261234567")


def _one_frame_per_message(codec):
    return [
        codec.encode_board_control(seq=1, power_enable_mask=True, power_enable=True),
        *(codec.encode_command(ch, 0x8000 + ch, seq=2) for ch in range(1, 5)),
        codec.encode_status(seq=3, cmd_seq_echo=2, amp_enabled=0b0111, power_enable=True),
        codec.encode_timestamp(0x12345678, seq=4),
        *(codec.encode_encoder_feedback(ch, 0x800000 - ch, -ch, seq=5) for ch in range(1, 5)),
        *(codec.encode_adc_feedback(ch, 30000, 33000, seq=6) for ch in range(1, 5)),
    ]


def test_every_single_bit_error_is_detected():
    codec = QlaCanCodec(6)
    for arbitration_id, data in _one_frame_per_message(codec):
        for bit in range(64):
            corrupted = bytearray(data)
            corrupted[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(FrameError) as err:
                codec.decode(arbitration_id, bytes(corrupted))
            assert err.value.reason == "bad_crc"
        # The ID is covered too: a flipped ID bit is another, foreign or unknown ID, or
        # a protocol ID whose CRC no longer matches.
        for bit in range(11):
            with pytest.raises(FrameError):
                codec.decode(arbitration_id ^ (1 << bit), data)


def test_crc32_check_value_and_bitwise_reference(ref):
    # "123456789" -> 0xFC891918 is the catalogued check value of the MSB-first CRC-32
    # with polynomial 0x04C11DB7, init/xorout 0xFFFFFFFF (CRC-32/BZIP2).
    assert crc32_1394(b"123456789") == 0xFC891918
    assert ref.crc32(b"123456789") == 0xFC891918
    rng = random.Random(32)
    for length in (0, 1, 4, 16, 24, 128, 1000):
        data = bytes(rng.getrandbits(8) for _ in range(length))
        assert crc32_1394(data) == ref.crc32(data)


def test_crc32_follows_the_dvrk_recipe():
    """mechatronics-software EthBasePort.cpp: reflected crc32 table over bit-reversed bytes, BitReverse32 of the
    result. Written out literally here, separately from the implementation."""
    def bit_reverse(value, width):
        return int(f"{value:0{width}b}"[::-1], 2)

    rng = random.Random(1394)
    for length in (4, 16, 128):
        data = bytes(rng.getrandbits(8) for _ in range(length))
        reversed_bytes = bytes(bit_reverse(b, 8) for b in data)
        assert crc32_1394(data) == bit_reverse(zlib.crc32(reversed_bytes), 32)


def test_crc32_of_a_block_read_request_header(ref):
    # q0..q3 of a block read request to board/node 6, tl 5, address 0, 128 bytes:
    # q0 = (0xFFC0 | 6) << 16 | 5 << 10 | 5 << 4, q1 = 0xFFD0 << 16, q2 = 0, q3 = 128 << 16.
    header = bytes.fromhex("ffc61450" "ffd00000" "00000000" "00800000")
    # Value computed by the bit-by-bit long division (conftest) and frozen here.
    assert ref.crc32(header) == 0x63838846
    assert crc32_1394(header) == 0x63838846
