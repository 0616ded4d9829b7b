"""The hand-written CAN codec and interfaces/qla_can.dbc (through cantools) agree exactly."""
import random

import pytest

from fgds_fmu.hil.wire.can_codec import (COMMON_SIGNALS, MESSAGES, ControlMode, QlaCanCodec,
                                    frame_id)

BOARD = 6   # PSM1 (sawRobotIO1394-PSM1-28007.json); the DBC is written for this board

# Physical scalings the DBC must carry (psm_io.json, AmpIO.h, BoardRegs.v).
SYSCLK_HZ = 49.152e6
EXPECTED_SCALING = {
    "WATCHDOG_PERIOD": (256 / SYSCLK_HZ, 0.0, "s"),
    "TIMESTAMP": (1 / SYSCLK_HZ, 0.0, "s"),
    "POT": (4.5 / 65536, 0.0, "V"),
    "MOTOR_CURRENT": (6.25 / 32768, -6.25, "A"),
    "ENC_POSITION": (1.0, -0x800000, "count"),
    "ENC_VELOCITY": (1.0, 0.0, "count/s"),
    "DAC": (1.0, 0.0, "bit"),
}


def _fields(spec):
    return [s for s in spec.signals if s.kind not in ("const", "board")]


def _value(sig, how, rng):
    if sig.kind == "mode":
        if how == "random":
            return rng.choice(list(ControlMode))
        return ControlMode.CURRENT if how == "min" else ControlMode.VOLTAGE
    if sig.kind == "sint":
        low, high = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    else:
        low, high = 0, (1 << sig.length) - 1
    value = {"min": low, "max": high}.get(how)
    value = rng.randint(low, high) if value is None else value
    return bool(value) if sig.kind == "bool" else value


def _message(spec, how, rng, **override):
    values = {s.attr: _value(s, how, rng) for s in _fields(spec)}
    values["seq"] = {"min": 0, "max": 255}.get(how, rng.randint(0, 255))
    values.update(override)
    if spec.channel:
        values["channel"] = spec.channel
    return spec.cls(**values)


def _cases(rng):
    """Every message at its field minima, maxima, at random values, and at edge values."""
    edges = {
        "ChannelCommand": [dict(dac=0), dict(dac=0xFFFF), dict(dac=0x8000)],
        "EncoderFeedback": [dict(position=0, overflow=False), dict(position=0xFFFFFF),
                            dict(position=0x000005, overflow=True),     # wrapped past the top
                            dict(position=0x800000, overflow=True, velocity=0)],
        "BoardControl": [dict(watchdog_period=0x1680, watchdog_mask=True)],
        "Timestamp": [dict(ticks=0xFFFFFFFF)],
    }
    for spec in MESSAGES:
        yield spec, _message(spec, "min", rng)
        yield spec, _message(spec, "max", rng)
        for _ in range(12):
            yield spec, _message(spec, "random", rng)
        for override in edges.get(spec.cls.__name__, []):
            for seq in (0, 255):
                yield spec, _message(spec, "random", rng, seq=seq, **override)


def _dbc_raw(spec, message, board):
    raw = {s.name: int(getattr(message, s.attr)) for s in _fields(spec)}
    for s in spec.signals:
        if s.kind == "board":
            raw[s.name] = board
        elif s.kind == "const":
            raw[s.name] = s.const
    raw["SEQ"] = message.seq
    return raw


def test_dbc_messages_and_ids_match_codec(dbc):
    assert sorted(m.name for m in dbc.messages) == sorted(s.name for s in MESSAGES)
    for spec in MESSAGES:
        msg = dbc.get_message_by_name(spec.name)
        assert msg.frame_id == frame_id(spec.msg_type, BOARD) == (spec.msg_type << 4) | BOARD
        assert not msg.is_extended_frame and msg.length == 8
        assert msg.senders == (["HOST"] if spec.from_host else ["QLA"])
        assert msg.comment, f"{spec.name} lacks a CM_ comment"


def test_dbc_signal_layout_matches_codec(dbc):
    for spec in MESSAGES:
        msg = dbc.get_message_by_name(spec.name)
        expected = {s.name: (s.start, s.length, s.kind == "sint")
                    for s in (*spec.signals, *COMMON_SIGNALS)}
        actual = {s.name: (s.start, s.length, s.is_signed) for s in msg.signals}
        assert actual == expected, spec.name
        for s in msg.signals:
            assert s.byte_order == "little_endian"
            assert s.comment, f"{spec.name}.{s.name} lacks a CM_ comment"
            if s.name in EXPECTED_SCALING:
                scale, offset, unit = EXPECTED_SCALING[s.name]
                assert s.scale == pytest.approx(scale, rel=1e-12)
                assert s.offset == offset and s.unit == unit


@pytest.mark.parametrize("board", range(16))
def test_codec_and_cantools_give_identical_bytes_and_values(dbc, ref, board):
    codec = QlaCanCodec(board)
    rng = random.Random(board)
    for spec, message in _cases(rng):
        frame = codec.encode(message)
        assert frame.arbitration_id == (spec.msg_type << 4) | board
        dbc_message = dbc.get_message_by_name(spec.name)
        raw = _dbc_raw(spec, message, board)
        head = dbc_message.encode({**raw, "CRC": 0}, scaling=False, strict=True)[:7]
        expected = head + bytes((ref.frame_crc(frame.arbitration_id, head),))
        assert frame.data == expected, (spec.name, message)
        decoded = dbc_message.decode(frame.data, scaling=False, decode_choices=False)
        assert decoded == {**raw, "CRC": expected[7]}
        assert codec.decode(*frame) == message


def test_cantools_physical_values(dbc, can_codec):
    rng = random.Random(5)
    for spec, message in _cases(rng):
        frame = can_codec.encode(message)
        physical = dbc.decode_message(frame.arbitration_id, frame.data, decode_choices=False)
        if spec.cls.__name__ == "AdcFeedback":
            assert physical["POT"] == pytest.approx(message.pot * 4.5 / 65536)
            # AmpIO::GetMotorCurrent: amps = bits * (2.5 * 5 / 65536) - 6.25
            assert physical["MOTOR_CURRENT"] == pytest.approx(
                message.current * 2.5 * 5 / 65536 - 6.25)
        elif spec.cls.__name__ == "EncoderFeedback":
            assert physical["ENC_POSITION"] == message.position - 0x800000
            assert physical["ENC_VELOCITY"] == message.velocity
        elif spec.cls.__name__ == "BoardControl":
            assert physical["WATCHDOG_PERIOD"] == pytest.approx(
                message.watchdog_period * 5.208333333e-6, rel=1e-9)
        elif spec.cls.__name__ == "Timestamp":
            assert physical["TIMESTAMP"] == pytest.approx(message.ticks / SYSCLK_HZ)
        elif spec.cls.__name__ == "ChannelCommand":
            assert physical["DAC"] == message.dac


def test_watchdog_default_is_30_ms(dbc, can_codec):
    # 0x1680 ticks = 30 ms (BoardRegs.v reset value).
    frame = can_codec.encode_board_control(seq=0, watchdog_mask=True, watchdog_period=0x1680)
    physical = dbc.decode_message(frame.arbitration_id, frame.data)
    assert physical["WATCHDOG_PERIOD"] == pytest.approx(0.030, abs=1e-12)
