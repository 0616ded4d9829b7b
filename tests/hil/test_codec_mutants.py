"""Codecs: the properties mutation testing found unchecked (``docs/mutation_testing.md``).

CAN (``fgds_fmu.hil.wire.can_codec``): the keyword shortcuts and their inactive defaults,
byte for byte against the DBC layout; every field's range check on encode, one field at a
time, with the text that names it; the exact rejection text of every decode check and the
ID edges 0 and 0x7FF.
"""
from __future__ import annotations

import pytest

from fgds_fmu.hil.wire import can_codec as cc
from fgds_fmu.hil.wire.can_codec import (AdcFeedback, BoardControl, ChannelCommand,
                                         ControlMode, EncoderFeedback, FrameError,
                                         QlaCanCodec, Status, Timestamp)

BOARD = 6   # PSM1 board 6, the board the DBC is written for


@pytest.fixture
def codec():
    return QlaCanCodec(BOARD)


def _frame(ref, msg_type: int, payload7: bytes) -> tuple[int, bytes]:
    """The frame the DBC describes: ID type << 4 | board, 7 payload bytes, CRC-8."""
    arbitration_id = msg_type << 4 | BOARD
    return arbitration_id, payload7 + bytes((ref.frame_crc(arbitration_id, payload7),))


def _error(codec, arbitration_id, data) -> FrameError:
    with pytest.raises(FrameError) as err:
        codec.decode(arbitration_id, data)
    return err.value


# --- CAN: keyword shortcuts, byte-exact ---------------------------------------------------

def test_can_shortcut_defaults_are_the_inactive_values(codec, ref):
    """Only seq (and the status echo) given: every flag, mask and period is 0 on the wire."""
    assert codec.encode_board_control(seq=3) == _frame(ref, 0x1, bytes([0] * 6 + [3]))
    # DAC 0x8000, VALID set (the default of a command), no enable mask, no enable, current mode.
    assert codec.encode_command(2, 0x8000, seq=4) == _frame(ref, 0x3, bytes([0, 0x80, 0x01, 0,
                                                                              0, 0, 4]))
    # STATUS: only the board nibble 6 and the channel count 4 at bits 24-31, echo at 32-39.
    assert codec.encode_status(seq=5, cmd_seq_echo=0x21) == _frame(
        ref, 0x6, bytes([0, 0, 0, 0x46, 0x21, 0, 5]))
    assert codec.encode_encoder_feedback(1, 0x123456, -1, seq=6) == _frame(
        ref, 0x8, bytes([0x56, 0x34, 0x12, 0xFE, 0xFF, 0xFF, 6]))
    assert codec.encode_adc_feedback(4, 0x1234, 0xABCD, seq=7) == _frame(
        ref, 0xF, bytes([0x34, 0x12, 0xCD, 0xAB, 0, 0, 7]))
    assert codec.encode_timestamp(0x12345678, seq=8) == _frame(
        ref, 0x7, bytes([0x78, 0x56, 0x34, 0x12, 0, 0, 8]))


def test_can_shortcuts_pass_every_argument_to_its_field(codec, ref):
    frame = codec.encode_adc_feedback(3, 0xBEEF, 0x0102, seq=0x99, amp_fault=True,
                                      safety_amp_disable=True, disable_f_error=True,
                                      current_control_error=True, current_control=True,
                                      control_mode=ControlMode.VOLTAGE,
                                      amp_enable_request=True, amp_status=True)
    # Bits 32-36 = 0x1F, CONTROL_MODE 1 at bits 40-43, bits 44 and 45.
    assert frame == _frame(ref, 0xE, bytes([0xEF, 0xBE, 0x02, 0x01, 0x1F, 0x31, 0x99]))
    assert codec.decode(*frame) == AdcFeedback(3, 0xBEEF, 0x0102, True, True, True, True, True,
                                               ControlMode.VOLTAGE, True, True, 0x99)
    # One flag at a time: each keyword lands on its own bit.
    names = ("amp_fault", "safety_amp_disable", "disable_f_error", "current_control_error",
             "current_control", None, None, None, None, None, None, None,
             "amp_enable_request", "amp_status")
    for bit, name in enumerate(names, start=32):
        if name is not None:
            data = codec.encode_adc_feedback(1, 0, 0, seq=0, **{name: True}).data
            assert int.from_bytes(data[:6], "little") == 1 << bit, name
    assert codec.encode_timestamp(0xFFFFFFFF, seq=0xFF) == _frame(
        ref, 0x7, bytes([0xFF] * 4 + [0, 0, 0xFF]))
    assert codec.decode(*codec.encode_timestamp(7, seq=9)) == Timestamp(7, 9)

    board = codec.encode_board_control(seq=1, power_enable_mask=True, power_enable=True,
                                       relay_mask=True, relay=True, watchdog_mask=True,
                                       watchdog_period=0x1680)
    assert board == _frame(ref, 0x1, bytes([0x1F, 0x80, 0x16, 0, 0, 0, 1]))
    status = codec.encode_status(seq=2, cmd_seq_echo=0, amp_enabled=0x1, safety_amp_disable=0x2,
                                 amp_feedback=0x4, io_expander=True, safety_feedback=True,
                                 motor_supply_fault=True, relay_on=True, relay_feedback=True,
                                 power_enable=True, mv_good=True, dout_cfg_bidir=True,
                                 dout_cfg_valid=True, quad_dac=True, watchdog_timeout=True)
    # Bit 13 is reserved on a QLA STATUS; the board and channel nibbles fill byte 3.
    assert status == _frame(ref, 0x6, bytes([0x21, 0xD4, 0xFF, 0x46, 0, 0, 2]))
    enc = codec.encode_encoder_feedback(4, 0, 0, seq=0, overflow=True)
    assert enc.data[:6] == bytes([0, 0, 0, 0x01, 0, 0])
    command = codec.encode_command(1, 0, seq=0, valid=False, enable_mask=True, enable=True)
    assert command.data[:6] == bytes([0, 0, 0x06, 0, 0, 0])


# --- CAN: encode range checks, one field at a time ----------------------------------------

def _messages():
    """A valid message of each class, all fields zero (mode CURRENT)."""
    return {
        BoardControl: BoardControl(False, False, False, False, False, 0, 0),
        ChannelCommand: ChannelCommand(1, 0, False, False, False, ControlMode.CURRENT, 0),
        Status: Status(*([0] * 16)),
        Timestamp: Timestamp(0, 0),
        EncoderFeedback: EncoderFeedback(1, 0, False, 0, 0),
        AdcFeedback: AdcFeedback(1, 0, 0, False, False, False, False, False,
                                 ControlMode.CURRENT, False, False, 0),
    }


def _field_cases():
    """(message, field, bad value, expected message) for each field's first bad values."""
    for cls, base in _messages().items():
        spec = cc._SPEC_BY_KEY[(cls, getattr(base, "channel", 0))]
        for sig in (*spec.signals, cc.COMMON_SIGNALS[0]):
            if sig.kind in ("const", "board", "mode"):
                continue
            if sig.kind == "sint":
                low, high = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
            else:
                low, high = 0, (1 << sig.length) - 1
            for bad in (high + 1, low - 1, 2 * (high + 1)):
                yield (base._replace(**{sig.attr: bad}), sig.attr,
                       f"{spec.name}.{sig.attr} = {bad} outside {low}..{high}")


@pytest.mark.parametrize("message, field, text", list(_field_cases()))
def test_can_encode_rejects_each_field_just_out_of_range(codec, message, field, text):
    with pytest.raises(ValueError) as err:
        codec.encode(message)
    assert str(err.value) == text


def test_can_encode_accepts_each_field_at_its_limits(codec):
    for cls, base in _messages().items():
        spec = cc._SPEC_BY_KEY[(cls, getattr(base, "channel", 0))]
        for sig in (*spec.signals, cc.COMMON_SIGNALS[0]):
            if sig.kind in ("const", "board", "mode"):
                continue
            limits = ((-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1)
                      if sig.kind == "sint" else (0, (1 << sig.length) - 1))
            for value in limits:
                message = base._replace(**{sig.attr: value})
                assert codec.decode(*codec.encode(message)) == message


def test_can_encode_names_an_unknown_control_mode(codec):
    for message in (ChannelCommand(1, 0, True, False, False, 5, 0),
                    AdcFeedback(2, 0, 0, False, False, False, False, False, 2, False, False, 0)):
        spec = cc._SPEC_BY_KEY[(type(message), message.channel)]
        with pytest.raises(ValueError) as err:
            codec.encode(message)
        assert str(err.value) == (f"{spec.name}.control_mode = "
                                  f"{message.control_mode!r}: not a ControlMode")


def test_can_field_error_fallback_and_type_error_texts(codec):
    """The slow paths' last resort, when no single field is at fault (called directly: the
    fast checks never send a message that fits every field there)."""
    good = _messages()[ChannelCommand]
    assert str(cc._field_error(good)) == f"QLA_COMMAND_CH1: invalid field values {good!r}"
    assert str(cc._type_error(good)) == "ChannelCommand: fields must be integers"
    with pytest.raises(TypeError) as err:
        codec.encode(good._replace(dac=1.5))
    assert str(err.value) == "ChannelCommand.dac must be an integer, not float"
    with pytest.raises(TypeError) as err:
        codec.encode(Timestamp("7", 0))
    assert str(err.value) == "Timestamp.ticks must be an integer, not str"
    with pytest.raises(ValueError) as err:
        codec.encode(good._replace(channel=5))
    assert str(err.value) == "cannot encode ChannelCommand with channel 5"


def test_can_codec_constructor_errors():
    with pytest.raises(ValueError) as err:
        QlaCanCodec(16)
    assert str(err.value) == "board_id must be 0..15, got 16"
    with pytest.raises(ValueError) as err:
        QlaCanCodec(1, role="bus")
    assert str(err.value) == "role must be 'host', 'amplifier' or 'monitor', got 'bus'"


# --- CAN: decode rejections, exact reason and text ----------------------------------------

def test_can_frame_error_text_and_attributes():
    err = FrameError("bad_crc", 0x26, "x")
    assert (err.reason, err.arbitration_id, str(err)) == ("bad_crc", 0x26, "bad_crc: frame 0x026: x")
    assert str(FrameError("bad_id", 0, "x")) == "bad_id: frame 0x000: x"
    assert str(FrameError("bad_id", 0x7FF, "x")) == "bad_id: frame 0x7ff: x"
    assert str(FrameError("bad_id", 0x800, "x")) == "bad_id: frame 2048: x"
    assert str(FrameError("bad_id", -1, "x")) == "bad_id: frame -1: x"
    with pytest.raises(ValueError) as bad:
        FrameError("bogus", 0x26, "x")
    assert str(bad.value) == "unknown FrameError reason 'bogus'"


def test_can_decode_id_edges_are_11_bit(codec):
    """IDs 0 and 0x7FF are standard IDs (of no message type here), 0x800 and -1 are not."""
    assert str(_error(codec, 0, bytes(8))) == "unknown_id: frame 0x000: no such message type"
    assert str(_error(codec, 0x7FF, bytes(8))) == "unknown_id: frame 0x7ff: no such message type"
    assert str(_error(codec, 0x800, bytes(8))) == "bad_id: frame 2048: not an 11-bit standard ID"
    assert str(_error(codec, -1, bytes(8))) == "bad_id: frame -1: not an 11-bit standard ID"


def test_can_decode_rejection_texts(codec, ref):
    command_id, good = codec.encode_command(1, 0x8000, seq=1)
    assert str(_error(codec, 0x027, good)) == "wrong_board: frame 0x027: board 7, expected 6"
    assert str(_error(QlaCanCodec(BOARD, role="host"), command_id, good)) == (
        "wrong_direction: frame 0x026: QLA_COMMAND_CH1 is not received by the host")
    assert str(_error(codec, command_id, good[:7])) == (
        "bad_dlc: frame 0x026: 7 bytes, expected 8")
    assert str(_error(codec, command_id, good[:7] + bytes((good[7] ^ 1,)))) == (
        "bad_crc: frame 0x026: QLA_COMMAND_CH1 CRC-8 mismatch")
    # Reserved bit 19 and bit 47 of a command, behind a correct CRC.
    err = _error(codec, *_frame(ref, 0x2, bytes([0, 0x80, 0x08, 0, 0, 0x80, 1])))
    assert str(err) == "bad_field: frame 0x026: QLA_COMMAND_CH1 reserved bits set: 0x800000080000"
    err = _error(codec, *_frame(ref, 0x2, bytes([0, 0x80, 0x20, 0, 0, 0, 1])))
    assert str(err) == "bad_field: frame 0x026: control mode 2 unknown"
    err = _error(codec, *_frame(ref, 0x6, bytes([0, 0, 0, 0x47, 0, 0, 1])))
    assert str(err) == ("bad_field: frame 0x066: QLA_STATUS board ID / channel count fields "
                        "disagree with the ID")
    with pytest.raises(TypeError) as type_err:
        codec.decode("0x26", good)
    assert str(type_err.value) == "arbitration_id must be an int, not str"
    with pytest.raises(TypeError) as type_err:
        codec.decode(command_id, "abcdefgh")
    assert str(type_err.value) == "data must be bytes or bytearray, not str"
