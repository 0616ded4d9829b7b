"""Validation of received CAN frames, encode errors, and a 100 000-frame fuzz of decode."""
import math

import numpy as np
import pytest

from fgds_fmu.hil.wire.can_codec import (MESSAGES, AdcFeedback, ChannelCommand, ControlMode,
                                    EncoderFeedback, FrameError, QlaCanCodec, Status)

BOARD = 6   # PSM1 (sawRobotIO1394-PSM1-28007.json)


def _reason(codec, arbitration_id, data):
    with pytest.raises(FrameError) as err:
        codec.decode(arbitration_id, data)
    return err.value.reason


def _with_crc(ref, arbitration_id, payload7):
    return payload7 + bytes((ref.frame_crc(arbitration_id, payload7),))


def test_round_trip_of_typical_cycle(can_codec):
    frames = [can_codec.encode_command(ch, 0x8000 + 100 * ch, seq=7, enable_mask=True,
                                       enable=True) for ch in (1, 2, 3)]
    frames.append(can_codec.encode_board_control(seq=7, power_enable_mask=True,
                                                 power_enable=True, watchdog_mask=True,
                                                 watchdog_period=0x1680))
    decoded = [can_codec.decode(*f) for f in frames]
    assert [m.dac for m in decoded[:3]] == [0x8064, 0x80C8, 0x812C]
    assert all(m.enable and m.enable_mask and m.valid and m.seq == 7 for m in decoded[:3])
    assert decoded[3].watchdog_period == 0x1680 and decoded[3].power_enable
    fb = can_codec.decode(*can_codec.encode_encoder_feedback(2, 0x7FFFFF, -4194304, seq=9,
                                                             overflow=True))
    assert fb == EncoderFeedback(2, 0x7FFFFF, True, -4194304, 9)


def test_decode_rejects_ids(can_codec):
    data = bytes(8)
    assert _reason(can_codec, -1, data) == "bad_id"
    assert _reason(can_codec, 0x800, data) == "bad_id"
    assert _reason(can_codec, 0x1FFFFFFF, data) == "bad_id"
    assert _reason(can_codec, 2**100, data) == "bad_id"
    assert _reason(can_codec, 0x006, data) == "unknown_id"       # type 0 is not used
    assert _reason(can_codec, 0x106, data) == "unknown_id"       # types stop at 0xF
    assert _reason(can_codec, 0x027, data) == "wrong_board"      # COMMAND_CH1 of board 7


def test_decode_rejects_by_role():
    command = QlaCanCodec(BOARD).encode_command(1, 0x8000, seq=0)
    status = QlaCanCodec(BOARD).encode_status(seq=0, cmd_seq_echo=0)
    assert _reason(QlaCanCodec(BOARD, role="host"), *command) == "wrong_direction"
    assert _reason(QlaCanCodec(BOARD, role="amplifier"), *status) == "wrong_direction"
    assert QlaCanCodec(BOARD, role="amplifier").decode(*command).channel == 1
    assert QlaCanCodec(BOARD, role="host").decode(*status).seq == 0


def test_decode_rejects_dlc_and_crc(can_codec):
    arbitration_id, data = can_codec.encode_command(1, 0x8000, seq=1)
    for length in (0, 1, 7, 9, 64):
        assert _reason(can_codec, arbitration_id, (data * 8)[:length]) == "bad_dlc"
    assert _reason(can_codec, arbitration_id, data[:7] + bytes((data[7] ^ 0xFF,))) == "bad_crc"
    assert can_codec.decode(arbitration_id, bytearray(data)).dac == 0x8000


def test_decode_rejects_fields_behind_a_valid_crc(can_codec, ref):
    command_id = (0x2 << 4) | BOARD
    # Reserved bit 19 of a command, with a correct CRC.
    assert _reason(can_codec, command_id,
                   _with_crc(ref, command_id, bytes([0, 0x80, 0x08, 0, 0, 0, 1]))) == "bad_field"
    # Control mode 2.
    assert _reason(can_codec, command_id,
                   _with_crc(ref, command_id, bytes([0, 0x80, 0x20, 0, 0, 0, 1]))) == "bad_field"
    status_id = (0x6 << 4) | BOARD
    good = can_codec.encode_status(seq=1, cmd_seq_echo=0).data
    # STATUS claiming board 7 inside a frame of board 6, and a channel count of 8.
    other_board = good[:3] + bytes(((good[3] & 0xF0) | 7,)) + good[4:7]
    eight_channels = good[:3] + bytes(((good[3] & 0x0F) | 0x80,)) + good[4:7]
    assert _reason(can_codec, status_id, _with_crc(ref, status_id, other_board)) == "bad_field"
    assert _reason(can_codec, status_id, _with_crc(ref, status_id, eight_channels)) == "bad_field"


@pytest.mark.parametrize("arbitration_id, data", [
    (None, bytes(8)), ("0x26", bytes(8)), (38.0, bytes(8)), (True, bytes(8)),
    (0x26, None), (0x26, "abcdefgh"), (0x26, list(range(8))), (0x26, memoryview(bytes(8))),
])
def test_decode_type_errors(can_codec, arbitration_id, data):
    with pytest.raises(TypeError):
        can_codec.decode(arbitration_id, data)


def test_encode_errors_name_the_field(can_codec):
    with pytest.raises(ValueError, match="QLA_COMMAND_CH2.dac = 70000"):
        can_codec.encode_command(2, 70000, seq=0)
    with pytest.raises(ValueError, match="seq = 256"):
        can_codec.encode_command(1, 0, seq=256)
    with pytest.raises(ValueError, match="velocity"):
        can_codec.encode_encoder_feedback(1, 0, 1 << 22, seq=0)
    with pytest.raises(ValueError, match="control_mode"):
        can_codec.encode(ChannelCommand(1, 0, True, False, False, 5, 0))
    with pytest.raises(ValueError, match="channel 5"):
        can_codec.encode_command(5, 0, seq=0)
    with pytest.raises(ValueError, match="amp_enabled"):
        can_codec.encode_status(seq=0, cmd_seq_echo=0, amp_enabled=16)
    with pytest.raises(TypeError, match="dac must be an integer"):
        can_codec.encode_command(1, 1.5, seq=0)
    with pytest.raises(TypeError, match="pot must be an integer"):
        can_codec.encode(AdcFeedback(1, math.nan, 0, 0, 0, 0, 0, 0, ControlMode.CURRENT, 0, 0, 0))
    with pytest.raises(ValueError):
        QlaCanCodec(16)


def test_status_masks_are_per_channel(can_codec):
    status = can_codec.decode(*can_codec.encode_status(seq=4, cmd_seq_echo=3,
                                                       amp_enabled=0b0101, amp_feedback=0b1111,
                                                       watchdog_timeout=True))
    assert isinstance(status, Status)
    assert [bool(status.amp_enabled >> i & 1) for i in range(4)] == [True, False, True, False]
    assert status.watchdog_timeout and status.cmd_seq_echo == 3


def test_fuzz_decode_raises_only_frame_error(ref):
    """100 000 random frames; only FrameError escapes, and random payloads on protocol IDs
    pass the CRC at the rate a CRC-8 allows (1/256), each of them with a correct CRC."""
    codec = QlaCanCodec(BOARD)            # monitor role: every protocol ID is eligible
    rng = np.random.default_rng(2024)
    n = 100_000
    protocol_ids = np.array([(s.msg_type << 4) | BOARD for s in MESSAGES])
    kind = rng.integers(0, 5, n)
    ids = np.select(
        [kind <= 1, kind == 2, kind == 3],
        [rng.choice(protocol_ids, n),                                       # own IDs
         (rng.choice(protocol_ids, n) & ~0xF) | rng.integers(0, 16, n),     # any board
         rng.integers(0, 0x800, n)],                                        # any 11-bit
        rng.integers(0, 1 << 29, n))                                        # 29-bit
    # Own IDs mostly with DLC 8 so that the CRC statistics have enough samples.
    dlcs = np.where((kind <= 1) & (rng.random(n) < 0.8), 8, rng.integers(0, 9, n))
    payload = rng.integers(0, 256, 8 * n, dtype=np.uint8).tobytes()

    eligible = passed_crc = accepted = 0
    reasons = {}
    own = set(protocol_ids.tolist())
    for i in range(n):
        arbitration_id, dlc = int(ids[i]), int(dlcs[i])
        data = payload[8 * i:8 * i + dlc]
        on_protocol_id = arbitration_id in own and dlc == 8
        eligible += on_protocol_id
        try:
            message = codec.decode(arbitration_id, data)
        except FrameError as err:
            reasons[err.reason] = reasons.get(err.reason, 0) + 1
            if err.reason == "bad_field":
                passed_crc += 1
            continue
        accepted += 1
        passed_crc += 1
        assert on_protocol_id
        assert data[7] == ref.frame_crc(arbitration_id, data[:7])
        assert codec.encode(message) == (arbitration_id, data)
    for junk in (-1, -(2**70), 2**64, 0x7FF, 0x800):
        with pytest.raises(FrameError):
            codec.decode(junk, b"\x00" * 8)

    assert set(reasons) <= FrameError.REASONS
    p = 1 / 256
    mean, sigma = eligible * p, math.sqrt(eligible * p * (1 - p))
    assert eligible > 30_000
    assert abs(passed_crc - mean) < 5 * sigma + 1, (passed_crc, mean, sigma)
    # Reserved bits and the control-mode check reject most CRC passes; the rest decode.
    assert 0 < accepted <= passed_crc
