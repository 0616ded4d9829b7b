"""Codecs: the properties mutation testing found unchecked (``docs/mutation_testing.md``).

CAN (``fgds_fmu.hil.wire.can_codec``): the keyword shortcuts and their inactive defaults,
byte for byte against the DBC layout; every field's range check on encode, one field at a
time, with the text that names it; the exact rejection text of every decode check and the
ID edges 0 and 0x7FF.

FireWire framing (``fgds_fmu.hil.wire.fw_packet``): every request and response encoding
byte for byte against the host library's and the firmware's layout (``EthBasePort::make_*``,
``EthernetIO.v``), the edges of every encode check, every decode rejection with its reason
and text, and the rule that a zero CRC passes unless ``strict`` while a non-zero one is
checked.
"""
from __future__ import annotations

import pytest

from fgds_fmu.hil.wire import can_codec as cc
from fgds_fmu.hil.wire import fw_packet as fw
from fgds_fmu.hil.wire.can_codec import (AdcFeedback, BoardControl, ChannelCommand,
                                         ControlMode, EncoderFeedback, FrameError,
                                         QlaCanCodec, Status, Timestamp)
from fgds_fmu.hil.wire.eth_codec import PacketError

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


# --- FireWire framing (fw_packet): byte-exact against EthBasePort / EthernetIO.v ----------

_HOST_Q1 = 0xFFD0 << 16          # local bus 0x3FF, host node 0x10


def _q(*quadlets: int) -> bytes:
    return b"".join(q.to_bytes(4, "big") for q in quadlets)


def _crc(ref, data: bytes) -> bytes:
    return ref.crc32(data).to_bytes(4, "big")


def _pkt_error(decode, packet, **kw) -> PacketError:
    with pytest.raises(PacketError) as err:
        decode(packet, **kw)
    return err.value


def test_fw_request_encodings_are_byte_exact(ref):
    """q0 = (0x3FF << 6 | node) << 16 | tl << 10 | tcode << 4; q1 = 0xFFD0 << 16 | addr hi."""
    head = _q(0xFFC6 << 16 | 5 << 10 | fw.QREAD << 4, _HOST_Q1 | 0x1234, 0x89ABCDEF)
    assert fw.encode_quadlet_read(6, 5, 0x1234_89ABCDEF, no_forward=True,
                                  bus_generation=7) == b"\x01\x07" + head + _crc(ref, head)
    head = _q(0xFFFF << 16 | 0x3F << 10 | fw.QWRITE << 4, _HOST_Q1 | 0xFFFF, 0xFFFFFFFF,
              0xFFFFFFFF)
    assert fw.encode_quadlet_write(0x3F, 0x3F, (1 << 48) - 1, 0xFFFFFFFF, no_forward=False,
                                   bus_generation=0xFF) == b"\x00\xff" + head + _crc(ref, head)
    head = _q(0xFFC0 << 16 | fw.BREAD << 4, _HOST_Q1, 0, 4 << 16)
    assert fw.encode_block_read(0, 0, 0, 4, no_forward=False) == b"\0\0" + head + _crc(ref, head)
    data = bytes(range(256)) * (fw.MAX_DATA_BYTES // 256)
    head = _q(0xFFC7 << 16 | 1 << 10 | fw.BWRITE << 4, _HOST_Q1, 0x10, fw.MAX_DATA_BYTES << 16)
    assert fw.encode_block_write(7, 1, 0x10, data, no_forward=True) == (
        b"\x01\x00" + head + _crc(ref, head) + data + _crc(ref, data))
    assert len(data) == fw.MAX_DATA_BYTES
    assert len(fw.encode_block_read(1, 1, 0, fw.MAX_DATA_BYTES, no_forward=True)) == 22


@pytest.mark.parametrize("call, text", [
    (lambda: fw.encode_quadlet_read(0x40, 0, 0, no_forward=True), "node must be 0..63, got 64"),
    (lambda: fw.encode_quadlet_read(-1, 0, 0, no_forward=True), "node must be 0..63, got -1"),
    (lambda: fw.encode_quadlet_read(0, 0x40, 0, no_forward=True),
     "transaction label must be 0..63, got 64"),
    (lambda: fw.encode_quadlet_read(0, -1, 0, no_forward=True),
     "transaction label must be 0..63, got -1"),
    (lambda: fw.encode_quadlet_read(0, 0, 1 << 48, no_forward=True),
     "address 0x1000000000000 is not a 48-bit 1394 offset"),
    (lambda: fw.encode_quadlet_read(0, 0, -1, no_forward=True),
     "address -0x1 is not a 48-bit 1394 offset"),
    (lambda: fw.encode_quadlet_read(0, 0, 0, no_forward=True, bus_generation=256),
     "bus generation must be 0..255, got 256"),
    (lambda: fw.encode_quadlet_read(0, 0, 0, no_forward=True, bus_generation=-1),
     "bus generation must be 0..255, got -1"),
    (lambda: fw.encode_quadlet_write(0, 0, 0, 1 << 32, no_forward=True),
     "quadlet value 4294967296 is not 32-bit"),
    (lambda: fw.encode_quadlet_write(0, 0, 0, -1, no_forward=True),
     "quadlet value -1 is not 32-bit"),
    (lambda: fw.encode_block_read(0, 0, 0, 0, no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
    (lambda: fw.encode_block_read(0, 0, 0, 2052, no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
    (lambda: fw.encode_block_read(0, 0, 0, 6, no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
    (lambda: fw.encode_block_write(0, 0, 0, b"", no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
    (lambda: fw.encode_block_write(0, 0, 0, bytes(2052), no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
    (lambda: fw.encode_block_write(0, 0, 0, bytes(6), no_forward=True),
     "block length must be a multiple of 4 in 4..2048"),
])
def test_fw_encode_rejects_values_just_out_of_range(call, text):
    with pytest.raises(ValueError) as err:
        call()
    assert str(err.value) == text


def test_fw_decode_request_fields(ref):
    req = fw.decode_request(fw.encode_quadlet_write(0x3F, 0x2A, 0xABCD_12345678, 0xCAFEF00D,
                                                    no_forward=True, bus_generation=9))
    assert req == fw.FwRequest(True, 9, 0x3F, 0x2A, fw.QWRITE, fw.HOST_NODE, 0xABCD_12345678,
                               0xCAFEF00D, None, None)
    req = fw.decode_request(bytearray(fw.encode_quadlet_read(1, 2, 3, no_forward=False)))
    assert req == fw.FwRequest(False, 0, 1, 2, fw.QREAD, fw.HOST_NODE, 3, None, None, None)
    req = fw.decode_request(fw.encode_block_read(4, 3, 0x10, 2048, no_forward=True))
    assert (req.tcode, req.length, req.block, req.data) == (fw.BREAD, 2048, None, None)
    req = fw.decode_request(fw.encode_block_write(5, 4, 0, bytes(range(8)), no_forward=True),
                            strict=True)
    assert (req.tcode, req.length, req.block) == (fw.BWRITE, 8, bytes(range(8)))


def _zero_crcs(packet: bytes, *offsets: int) -> bytes:
    out = bytearray(packet)
    for o in offsets:
        out[o:o + 4] = bytes(4)
    return bytes(out)


def test_fw_decode_request_rejections(ref):
    qread = fw.encode_quadlet_read(6, 1, 0, no_forward=True)
    bwrite = fw.encode_block_write(6, 1, 0, bytes(8), no_forward=True)
    bread = fw.encode_block_read(6, 1, 0, 8, no_forward=True)
    cases = [
        (qread[:17], "bad_length", "17 bytes; the shortest request is 18"),
        (b"\x02" + qread[1:], "bad_control", "reserved control flags 0x02"),
        (b"\x80" + qread[1:], "bad_control", "reserved control flags 0x80"),
        (qread[:2] + b"\xff\x7f" + qread[4:], "bad_header", "bus IDs 0x3fd/0x3ff"),
        (qread[:6] + b"\xff\x3f" + qread[8:], "bad_header", "bus IDs 0x3ff/0x3fc"),
        (qread + bytes(4), "bad_length", "22 bytes for a qread of 18"),
        (bread[:18], "bad_length", "18 bytes for a bread of 22"),
        (bwrite[:25], "bad_length", "25-byte block write"),
        (bwrite + bytes(4), "bad_length", "38 bytes for a bwrite of 34"),
        (qread[:13] + bytes([qread[13] ^ 1]) + qread[14:], "bad_header_crc",
         "qread header CRC mismatch"),
        (bwrite[:-1] + bytes([bwrite[-1] ^ 1]), "bad_data_crc", "block write data CRC mismatch"),
    ]
    # A response tcode (6) in a request, with a correct header CRC.
    head = _q(0xFFC6 << 16 | fw.QRESPONSE << 4, _HOST_Q1, 0)
    cases.append((b"\x01\x00" + head + _crc(ref, head), "unknown_tcode",
                   "tcode 6 (qresponse) in a request"))
    head = _q(0xFFC6 << 16 | 0xE << 4, _HOST_Q1, 0)
    cases.append((b"\x01\x00" + head + _crc(ref, head), "unknown_tcode",
                   "tcode 14 (?) in a request"))
    for length, extended in ((6, 0), (0, 0), (2052, 0), (8, 1)):
        head = _q(0xFFC6 << 16 | fw.BREAD << 4, _HOST_Q1, 0, length << 16 | extended)
        packet = b"\x01\x00" + head + _crc(ref, head)
        if extended:
            cases.append((packet, "bad_header", "extended tcode 0x1"))
        else:
            cases.append((packet, "bad_data_length", f"block of {length} bytes"))
    for packet, reason, detail in cases:
        err = _pkt_error(fw.decode_request, packet)
        assert (err.reason, str(err)) == (reason, f"{reason}: {detail}"), packet.hex()

    # Zero CRCs, as the host library may leave them, pass unless strict.
    loose = _zero_crcs(bwrite, 18, len(bwrite) - 4)
    assert fw.decode_request(loose).block == bytes(8)
    assert _pkt_error(fw.decode_request, loose, strict=True).reason == "bad_header_crc"
    assert _pkt_error(fw.decode_request, _zero_crcs(bwrite, len(bwrite) - 4),
                      strict=True).reason == "bad_data_crc"
    assert fw.decode_request(_zero_crcs(qread, 14)).tcode == fw.QREAD
    assert fw.decode_request(_zero_crcs(bread, 18), strict=False).length == 8
    with pytest.raises(TypeError) as err:
        fw.decode_request("abc")
    assert str(err.value) == "packet must be bytes, not str"


def test_fw_response_encodings_are_byte_exact(ref):
    request = fw.decode_request(fw.encode_block_read(6, 0x2B, 0, 8, no_forward=True))
    block = bytes(range(8))
    head = _q(0xFFD0 << 16 | 0x2B << 10 | fw.BRESPONSE << 4, 0xFFC6 << 16, 0x1000, 8 << 16)
    extra = bytes([fw.EXTRA_NOFORWARD, 0x34, 0, 0x56]) + _q(0x1234_5678)
    packet = fw.encode_response(request, 6, block=block, bus_generation=0x1234, crc=True,
                                num_packet_error=0x156, fpga_recv_ticks=0x11234,
                                fpga_total_ticks=0x15678, q2=0x1000)
    assert packet == head + _crc(ref, head) + block + _crc(ref, block) + extra
    assert fw.encode_response(request, 0x46, block=block) == (
        head[:4] + _q(0xFFC6 << 16, 0, 8 << 16) + bytes(4) + block + bytes(4)
        + bytes([0x10, 0, 0, 0, 0, 0, 0, 0]))
    quad = fw.decode_request(fw.encode_quadlet_read(6, 3, 0, no_forward=False))
    head = _q(0xFFD0 << 16 | 3 << 10 | fw.QRESPONSE << 4, 0xFFC6 << 16, 0, 0xDEADBEEF)
    assert fw.encode_response(quad, 6, data=0xDEADBEEF, crc=True) == (
        head + _crc(ref, head) + bytes(8))
    assert fw.encode_response(quad, 6, data=1, extra_flags=0x20)[-8] == 0x20
    with pytest.raises(ValueError) as err:
        fw.encode_response(quad, 6)
    assert str(err.value) == "a response needs data (quadlet) or block"


def test_fw_decode_response_fields_and_rejections(ref):
    request = fw.decode_request(fw.encode_block_read(6, 0x2B, 0, 8, no_forward=True))
    packet = fw.encode_response(request, 6, block=bytes(range(8)), bus_generation=3, crc=True,
                                num_packet_error=4, fpga_recv_ticks=5, fpga_total_ticks=6)
    assert fw.decode_response(bytearray(packet), strict=True) == fw.FwResponse(
        0x2B, fw.BRESPONSE, 6, 0, None, bytes(range(8)), fw.EXTRA_NOFORWARD, 3, 0, 4, 5, 6)
    quad = fw.decode_request(fw.encode_quadlet_read(6, 3, 0, no_forward=False))
    qpacket = fw.encode_response(quad, 9, data=0xDEADBEEF, crc=True)
    assert fw.decode_response(qpacket, strict=True) == fw.FwResponse(
        3, fw.QRESPONSE, 9, 0, 0xDEADBEEF, None, 0, 0, 0, 0, 0, 0)
    # rcode sits at q1 bits 12-15.
    zero_crc = fw.encode_response(quad, 9, data=0xDEADBEEF)
    assert fw.decode_response(zero_crc[:6] + b"\x70" + zero_crc[7:]).rcode == 7
    cases = [
        (qpacket[:27], "bad_length", "27 bytes; the shortest response is 28"),
        (b"\xff\x7f" + qpacket[2:], "bad_header", "bus IDs 0x3fd/0x3ff"),
        (qpacket[:4] + b"\xff\x3f" + qpacket[6:], "bad_header", "bus IDs 0x3ff/0x3fc"),
        (qpacket + bytes(4), "bad_length", "32-byte quadlet response (28 expected)"),
        (qpacket[:19] + bytes([qpacket[19] ^ 1]) + qpacket[20:], "bad_header_crc",
         "quadlet response header CRC mismatch"),
        (packet[:-1], "bad_data_length", "39-byte block response announcing 8 data bytes"),
        (packet[:19] + bytes([packet[19] ^ 1]) + packet[20:], "bad_header_crc",
         "block response header CRC mismatch"),
        (packet[:31] + bytes([packet[31] ^ 1]) + packet[32:], "bad_data_crc",
         "block response data CRC mismatch"),
    ]
    head = _q(0xFFD0 << 16 | fw.WRESPONSE << 4, 0xFFC6 << 16, 0, 0)
    cases.append((head + _crc(ref, head) + bytes(8), "unknown_tcode",
                   "tcode 2 (wresponse) in a response"))
    head = _q(0xFFD0 << 16 | 0xD << 4, 0xFFC6 << 16, 0, 0)
    cases.append((head + _crc(ref, head) + bytes(8), "unknown_tcode",
                   "tcode 13 (?) in a response"))
    for bad, reason, detail in cases:
        err = _pkt_error(fw.decode_response, bad)
        assert (err.reason, str(err)) == (reason, f"{reason}: {detail}"), bad.hex()
    # Zero CRCs, as the firmware sends them, pass unless strict.
    loose = fw.encode_response(request, 6, block=bytes(range(8)))
    assert fw.decode_response(loose).block == bytes(range(8))
    assert _pkt_error(fw.decode_response, loose, strict=True).reason == "bad_header_crc"
    half = _zero_crcs(packet, 36 - 8)
    assert fw.decode_response(half).block == bytes(range(8))
    assert _pkt_error(fw.decode_response, half, strict=True).reason == "bad_data_crc"
    qloose = fw.encode_response(quad, 9, data=1)
    assert fw.decode_response(qloose).data == 1
    assert _pkt_error(fw.decode_response, qloose, strict=True).reason == "bad_header_crc"
    with pytest.raises(TypeError):
        fw.decode_response([0] * 28)


@pytest.mark.parametrize("ip, broadcast", [
    ("10.1.2.3", "10.255.255.255"), ("127.0.0.1", "127.255.255.255"),
    ("128.1.2.3", "128.1.255.255"), ("191.9.2.3", "191.9.255.255"),
    ("192.168.1.7", "192.168.1.255"), ("223.1.2.3", "223.1.2.255"),
    ("224.1.2.3", "255.255.255.255"),
])
def test_fw_subnet_broadcast_is_classful(ip, broadcast):
    assert fw.subnet_broadcast(ip) == broadcast


def test_fw_quadlet_write_of_zero_and_default_generation():
    """Writing 0 is a valid quadlet write (it clears a register); the generation defaults
    to 0, as the library sends it on Ethernet only."""
    packet = fw.encode_quadlet_write(6, 1, 0, 0, no_forward=True)
    assert packet[:2] == b"\x01\x00" and packet[14:18] == bytes(4)
    assert fw.decode_request(packet).data == 0
    assert fw.encode_block_read(6, 1, 0, 4, no_forward=True)[1] == 0
    assert fw.encode_block_write(6, 1, 0, bytes(4), no_forward=True)[1] == 0


def test_fw_header_only_block_write_is_a_zero_length_block(ref):
    """26 bytes = control word + header + CRC + data CRC, announcing 0 data bytes: long
    enough to be framed, so it is refused for its length field, not its size."""
    head = _q(0xFFC6 << 16 | fw.BWRITE << 4, _HOST_Q1, 0, 0)
    packet = b"\x01\x00" + head + _crc(ref, head) + bytes(4)
    assert len(packet) == 26
    err = _pkt_error(fw.decode_request, packet)
    assert (err.reason, str(err)) == ("bad_data_length", "bad_data_length: block of 0 bytes")
