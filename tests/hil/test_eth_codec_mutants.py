"""The QLA real-time codec (``fgds_fmu.hil.wire.eth_codec``): the properties mutation
testing found unchecked (``docs/mutation_testing.md``, module ``eth_codec``).

* Byte for byte against the real dVRK host library: every real-time request that
  jhu-cisst/mechatronics-software sent in the captures of ``tests/data/dvrk_host`` (block
  read requests, real-time block writes, quadlet writes, with their CRCs and bus
  generation 1) decodes to its fields, and encoding those fields gives the captured bytes
  again. Every captured 160-byte response decodes, and re-encodes to the same bytes but
  for its CRCs, which the firmware leaves at zero.
* The framing rules of the firmware (``EthernetIO.v``, ``WriteRtData.v``) and of the host
  library, one rejection at a time, with its reason and exact text.
* The range of every encoder argument, at its edges, with its message.
* The layout loader: each check of ``interfaces/qla_ethernet.json`` on a file broken in
  that one place, and a layout with the real-time quadlets in another order.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from fgds_fmu.hil import INTERFACES_DIR
from fgds_fmu.hil.transport.capture import read_capture
from fgds_fmu.hil.wire.eth_codec import (BlockReadRequest, BlockReadResponse, BlockWrite,
                                         EthLayout, ExtraData, PacketError, QlaEthCodec,
                                         QuadletWrite, RealtimeRead)

DATA = Path(__file__).resolve().parents[1] / "data" / "dvrk_host"
TOOLS = ("qlacommand", "qladisp", "dvrktest", "enctest", "amp1394_check")
BOARD = 6
DOC = json.loads((INTERFACES_DIR / "qla_ethernet.json").read_text())
REQUEST_CRC = [(2, 18)]
WRITE_CRC = [(2, 18), (22, 46)]
RESPONSE_CRC = [(0, 16), (20, 148)]


def _q(*quadlets: int) -> bytes:
    return b"".join(q.to_bytes(4, "big") for q in quadlets)


def _u32(packet: bytes, offset: int) -> int:
    return int.from_bytes(packet[offset:offset + 4], "big")


def _recrc(ref, packet, ranges) -> bytes:
    """The packet with the CRC quadlet after each (start, end) range recomputed."""
    out = bytearray(packet)
    for start, end in ranges:
        out[end:end + 4] = ref.crc32(bytes(out[start:end])).to_bytes(4, "big")
    return bytes(out)


def _patch(ref, packet, offset, quadlet, ranges) -> bytes:
    out = bytearray(packet)
    out[offset:offset + 4] = quadlet.to_bytes(4, "big")
    return _recrc(ref, out, ranges)


def _error(decode, packet, **kw) -> PacketError:
    with pytest.raises(PacketError) as err:
        decode(packet, **kw)
    return err.value


def _text(decode, packet, **kw) -> str:
    return str(_error(decode, packet, **kw))


def _value_error(call, *args, **kw) -> str:
    with pytest.raises(ValueError) as err:
        call(*args, **kw)
    return str(err.value)


def _status(layout, board=BOARD, channels=4, **flags) -> int:
    return layout.registers["STATUS"].pack(NUM_CHANNELS=channels, BOARD_ID=board, **flags)


def _read_data(layout, **status_kw) -> RealtimeRead:
    """Every quadlet distinct, so a quadlet in the wrong place shows."""
    return RealtimeRead(
        timestamp=0x01020304, status=_status(layout, **status_kw), digio=0x0F000001,
        temp=0x3C3D0002, adc=(0x80008000, 0x70008100, 0x90007F00, 0x00000003),
        enc_position=(0x800004, 0x7FFFFF, 0x1800010, 0x800005),
        enc_period=(0x40000400, 0x83FFFFFF, 1000, 6), qtr1=(11, 12, 13, 14),
        qtr5=(15, 16, 17, 18), run_counter=(19, 20, 21, 22),
        motor_status=(0x20008000, 23, 0x10000000, 24))


def _flatten(data: RealtimeRead) -> list[int]:
    return [*data[:4], *(v for group in data[4:] for v in group)]


# --- the captured traffic of the real host library ----------------------------------------

def _captured():
    """(request, via, [responses]) of every tool, in capture order."""
    out = []
    for tool in TOOLS:
        for packet in read_capture(DATA / f"{tool}.jsonl"):
            if packet.direction == "rx":
                out.append((packet.payload, packet.via, []))
            elif out:
                out[-1][2].append(packet.payload)
    return out


CAPTURED = _captured()


def test_captured_real_time_requests_decode_and_re_encode_byte_for_byte(eth_layout):
    """The library addressed board 6 and 7 as nodes 6 and 7, with bus generation 1 (the
    generation after its InitNodes) and NOFORWARD; every block read request, real-time
    block write and quadlet write it sent to one board is exactly what this codec builds
    from the decoded fields, CRCs included."""
    codecs = {b: QlaEthCodec(b, bus_generation=1, layout=eth_layout) for b in (6, 7)}
    seen = {"BREAD": 0, "BWRITE": 0, "QWRITE": 0}
    for packet, via, _ in CAPTURED:
        if via not in codecs or len(packet) not in (22, 50):
            continue
        codec = codecs[via]
        tcode, address = packet[5] >> 4, _u32(packet, 10)
        assert packet[:2] == b"\x01\x01"
        if tcode == 5 and address == 0:
            req = codec.decode_request(packet)
            assert req == BlockReadRequest(packet[4] >> 2, True)
            assert codec.encode_block_read_request(req.tl) == packet
            seen["BREAD"] += 1
        elif tcode == 1:
            req = codec.decode_request(packet)
            assert isinstance(req, BlockWrite) and req.no_forward and req.tl == packet[4] >> 2
            assert codec.encode_block_write(req.tl, req.dac, req.control) == packet
            assert codec.pack_write_block(req.dac, req.control) == packet[22:46]
            assert codec.unpack_write_block(packet[22:46], req.tl, True) == req
            seen["BWRITE"] += 1
        elif tcode == 0 and address == 0 and _u32(packet, 14) & AMP_ENABLE_BITS:
            continue       # AmpIO::WriteAmpEnable: see the expected failure below
        elif tcode == 0 and address in eth_layout.quadlet_writes:
            req = codec.decode_request(packet)
            assert req == QuadletWrite(packet[4] >> 2, address, _u32(packet, 14), True)
            assert codec.encode_quadlet_write(req.tl, address, req.value) == packet
            seen["QWRITE"] += 1
        else:
            # Block reads of other blocks, quadlet writes of other registers: not ours.
            err = _error(codec.decode_request, packet)
            assert err.reason == "bad_address"
    assert seen["BREAD"] > 1000 and seen["BWRITE"] > 600 and seen["QWRITE"] > 30, seen


#: bits 11-8 (enable mask) and 3-0 (enable) of a STATUS write, as AmpIO::WriteAmpEnable
#: sends them (STATUS_WRITE's AMP_ENABLE_MASK and AMP_ENABLE in interfaces/qla_ethernet.json)
AMP_ENABLE_BITS = 0x0F0F


def test_captured_amplifier_enable_writes_are_accepted(eth_layout):
    """qladisp's amplifier-disable write (all four channels masked, every enable off)."""
    codecs = {b: QlaEthCodec(b, bus_generation=1, layout=eth_layout) for b in (6, 7)}
    writes = [(p, via) for p, via, _ in CAPTURED if via in codecs and len(p) == 22
              and p[5] >> 4 == 0 and _u32(p, 10) == 0 and _u32(p, 14) & AMP_ENABLE_BITS]
    assert [_u32(p, 14) for p, _ in writes] == [0xF00, 0xF00]       # qladisp, boards 6, 7
    for packet, via in writes:
        req = codecs[via].decode_request(packet)
        assert req == QuadletWrite(packet[4] >> 2, 0, 0xF00, True)


def test_captured_requests_to_other_nodes_sizes_and_generations_are_refused(eth_layout):
    codec = QlaEthCodec(BOARD, bus_generation=1, layout=eth_layout)
    gen0 = QlaEthCodec(BOARD, layout=eth_layout)
    sizes = set()
    for packet, via, _ in CAPTURED:
        if len(packet) not in (22, 50):
            # Quadlet reads (18 bytes) and broadcast block writes (74 bytes) are not ours.
            sizes.add(len(packet))
            assert _text(codec.decode_request, packet) == (
                f"bad_length: {len(packet)} bytes; requests are 22 or 50")
        elif via == 7:
            assert _text(codec.decode_request, packet) == (
                "wrong_node: addressed to node 7, this is node 6")
        elif via == 6 and packet[1] == 1:
            assert _text(gen0.decode_request, packet) == (
                "bad_control: bus generation 1, expected 0")
    assert sizes == {18, 74}


def test_captured_responses_decode_and_re_encode_but_for_the_zero_crcs(eth_layout, ref):
    """The emulator's 160-byte responses, which the real library took: the header and data
    CRCs are zero, as the firmware sends them. They pass unless ``strict``; re-encoding
    the decoded fields gives the same bytes with the CRCs filled in."""
    count = 0
    blocks = [(request, via, packet) for request, via, responses in CAPTURED
              for packet in responses if len(packet) == 160]
    assert len(blocks) > 1000
    for request, via, packet in blocks[::10]:        # a tenth: the bitwise CRC is slow
        codec = QlaEthCodec(via, layout=eth_layout)
        r = codec.decode_response(packet)
        assert r.tl == _u32(packet, 0) >> 10 & 0x3F == request[4] >> 2
        assert codec.unpack_realtime_read(packet[20:148]) == r.data
        assert codec.pack_realtime_read(r.data) == packet[20:148]
        again = codec.encode_block_read_response(r.tl, r.data, r.extra)
        assert again == _recrc(ref, packet, RESPONSE_CRC)
        assert again[16:20] != bytes(4) and again[148:152] != bytes(4)
        assert codec.decode_response(again, strict=True) == r
        assert _text(codec.decode_response, packet, strict=True) == (
            "bad_header_crc: block_read_response HEADER_CRC mismatch")
        half = again[:16] + bytes(4) + again[20:]
        assert codec.decode_response(half) == r
        assert _text(codec.decode_response, half, strict=True) == (
            "bad_header_crc: block_read_response HEADER_CRC mismatch")
        half = again[:148] + bytes(4) + again[152:]
        assert _text(codec.decode_response, half, strict=True) == (
            "bad_data_crc: block_read_response DATA_CRC mismatch")
        count += 1
    assert count > 100


# --- encoding: the layout of AmpIO / EthBasePort, field by field --------------------------

def test_request_encodings_are_byte_exact(eth_codec, eth_layout, ref):
    """q0 = (0x3FF << 6 | node) << 16 | tl << 10 | tcode << 4, q1 = 0xFFD0 << 16, the
    control word NOFORWARD << 8 | generation, the header and data CRCs."""
    codec = QlaEthCodec(7, node=0x3E, bus_generation=0xFF, layout=eth_layout)
    head = _q(0xFFFE << 16 | 0x3F << 10 | 5 << 4, 0xFFD0 << 16, 0, 128 << 16)
    assert codec.encode_block_read_request(0x3F, no_forward=False) == (
        b"\x00\xff" + head + _q(ref.crc32(head)))
    head = _q(0xFFC6 << 16 | 0 << 4, 0xFFD0 << 16, 3, 0x8000FFFF)
    assert eth_codec.encode_quadlet_write(0, 3, 0x8000FFFF) == (
        b"\x01\x00" + head + _q(ref.crc32(head)))
    dac = (0x80000000 | 0x1234, 0x40000000, 0x21000000 | 0xFFFF, 0x10000000)
    block = _q(BOARD << 8 | 6, *dac, 0x01CF0000)
    head = _q(0xFFC6 << 16 | 1 << 10 | 1 << 4, 0xFFD0 << 16, 0, 24 << 16)
    assert eth_codec.encode_block_write(1, dac, 0x01CF0000, no_forward=False) == (
        b"\x00\x00" + head + _q(ref.crc32(head)) + block + _q(ref.crc32(block)))
    assert eth_codec.write_block_bytes == 24
    # The default is NOFORWARD, as the library sends on an Ethernet-only network.
    assert eth_codec.encode_block_write(1, dac, 0)[:2] == b"\x01\x00"
    assert eth_codec.encode_quadlet_write(1, 0, 0)[:2] == b"\x01\x00"
    assert eth_codec.encode_block_read_request(1)[:2] == b"\x01\x00"


def test_response_encoding_is_byte_exact(eth_layout, ref):
    """q0 = 0xFFD0 << 16 | tl << 10 | 7 << 4, q1 = (0x3FF << 6 | node) << 16 (rcode 0),
    q2 = 0, q3 = 128 << 16, then the 32 quadlets, their CRC and the 8 extra bytes."""
    codec = QlaEthCodec(9, node=0x21, layout=eth_layout)
    data = _read_data(eth_layout, board=9)
    extra = ExtraData(0x7F, 0xFE, 0xFD, 0xFC, 0xFFFF, 0x1234)
    packet = codec.encode_block_read_response(0x2A, data, extra)
    head = _q(0xFFD0 << 16 | 0x2A << 10 | 7 << 4, 0xFFE1 << 16, 0, 128 << 16)
    payload = _q(*_flatten(data))
    assert packet == (head + _q(ref.crc32(head)) + payload + _q(ref.crc32(payload))
                      + bytes([0x7F, 0xFE, 0xFD, 0xFC, 0xFF, 0xFF, 0x12, 0x34]))
    assert codec.decode_response(packet, strict=True) == BlockReadResponse(0x2A, data, extra)


def test_realtime_read_is_packed_in_the_order_of_ampio(eth_codec, eth_layout):
    """TIMESTAMP, STATUS, DIGIO, TEMP, then ADC, ENC_POSITION, ENC_PERIOD, QTR1, QTR5,
    RUN_COUNTER and MOTOR_STATUS of channels 1-4 (AmpIO.h, Rev 8/9)."""
    data = _read_data(eth_layout)
    block = eth_codec.pack_realtime_read(data)
    assert block == _q(*_flatten(data))
    assert eth_codec.unpack_realtime_read(block) == data
    top = data._replace(timestamp=0xFFFFFFFF, temp=0)
    assert eth_codec.unpack_realtime_read(eth_codec.pack_realtime_read(top)) == top


def test_encoder_arguments_at_and_beyond_their_edges(eth_layout):
    lay = eth_layout
    assert QlaEthCodec(0, layout=lay).node == 0
    assert QlaEthCodec(15, layout=lay).board_id == 15
    assert QlaEthCodec(3, node=62, layout=lay).node == 62
    assert QlaEthCodec(3, node=0, layout=lay).node == 0
    assert QlaEthCodec(3, bus_generation=255, layout=lay).bus_generation == 255
    cases = [
        (dict(board_id=16), "board_id must be 0..15, got 16"),
        (dict(board_id=-1), "board_id must be 0..15, got -1"),
        (dict(board_id=1, node=63), "node must be 0..62, got 63"),
        (dict(board_id=1, node=-1), "node must be 0..62, got -1"),
        (dict(board_id=1, bus_generation=256), "bus_generation must be 0..255, got 256"),
        (dict(board_id=1, bus_generation=-1), "bus_generation must be 0..255, got -1"),
    ]
    for kw, text in cases:
        assert _value_error(QlaEthCodec, layout=lay, **kw) == text
    with pytest.raises(TypeError):
        QlaEthCodec(1.0, layout=lay)
    codec = QlaEthCodec(BOARD, layout=lay)
    assert codec.decode_request(codec.encode_block_read_request(63)).tl == 63
    assert codec.decode_request(codec.encode_block_read_request(0)).tl == 0
    for tl in (64, -1):
        assert _value_error(codec.encode_block_read_request, tl) == (
            f"transaction label must be 0..63, got {tl}")
        assert _value_error(codec.encode_block_write, tl, [0] * 4, 0) == (
            f"transaction label must be 0..63, got {tl}")
        assert _value_error(codec.encode_quadlet_write, tl, 0, 0) == (
            f"transaction label must be 0..63, got {tl}")
        assert _value_error(codec.encode_block_read_response, tl, _read_data(lay),
                            ExtraData(0, 0, 0, 0, 0, 0)) == (
            f"transaction label must be 0..63, got {tl}")


def test_write_block_values_are_checked_quadlet_by_quadlet(eth_codec):
    ok = [0] * 4
    for channel in (1, 4):
        dac = list(ok)
        dac[channel - 1] = 1 << 32
        assert _value_error(eth_codec.pack_write_block, dac, 0) == (
            f"DAC_COMMAND channel {channel} = 4294967296 is not a 32-bit value")
        dac[channel - 1] = -1
        assert _value_error(eth_codec.pack_write_block, dac, 0) == (
            f"DAC_COMMAND channel {channel} = -1 is not a 32-bit value")
        dac[channel - 1] = 0x00FF0000
        assert _value_error(eth_codec.pack_write_block, dac, 0) == (
            f"DAC_COMMAND channel {channel} = 0x00ff0000 sets reserved bits 0xff0000 "
            f"of DAC_COMMAND")
        dac[channel - 1] = 2 << 24
        assert _value_error(eth_codec.pack_write_block, dac, 0) == (
            f"DAC_COMMAND channel {channel}: control mode 2 is neither current (0) "
            f"nor voltage (1)")
    # Mode 1 (voltage) and every defined bit are accepted; the whole quadlet range too.
    full = 0xFF00FFFF & ~(0xE << 24)
    block = eth_codec.pack_write_block([full, 1 << 24, 0, 0xFFFF], 0xFFFFFFFF & 0x01CF0000)
    assert block == _q(BOARD << 8 | 6, full, 1 << 24, 0, 0xFFFF, 0x01CF0000)
    assert _value_error(eth_codec.pack_write_block, ok, 1 << 32) == (
        "BOARD_CONTROL = 4294967296 is not a 32-bit value")
    assert _value_error(eth_codec.pack_write_block, ok, 0x00200001) == (
        "BOARD_CONTROL = 0x00200001 sets reserved bits 0x200001 of BOARD_CONTROL")
    assert _value_error(eth_codec.pack_write_block, [0] * 3, 0) == "dac needs 4 quadlets, got 3"
    assert _value_error(eth_codec.pack_write_block, [0] * 5, 0) == "dac needs 4 quadlets, got 5"


def test_quadlet_writes_of_each_supported_register(eth_codec, eth_layout):
    """STATUS (power, relay), WATCHDOG, and the encoder preloads of channels 1-4."""
    for address, value in ((0, 0x000F0000), (3, 0x8000FFFF), (20, 0xFFFFFF), (36, 1),
                           (52, 0x800000), (68, 0)):
        packet = eth_codec.encode_quadlet_write(5, address, value)
        assert _u32(packet, 10) == address and _u32(packet, 14) == value
        assert eth_codec.decode_request(packet) == QuadletWrite(5, address, value, True)
    assert _value_error(eth_codec.encode_quadlet_write, 0, 5, 0) == (
        "quadlet write to unsupported address 0x0005; supported: [0, 3, 20, 36, 52, 68]")
    assert _value_error(eth_codec.encode_quadlet_write, 0, 0, 0x10) == (
        "quadlet write STATUS = 0x00000010 sets reserved bits 0x10 of STATUS_WRITE")
    assert _value_error(eth_codec.encode_quadlet_write, 0, 20, 1 << 24) == (
        "quadlet write ENC_PRELOAD = 0x01000000 sets reserved bits 0x1000000 of ENC_PRELOAD")
    assert _value_error(eth_codec.encode_quadlet_write, 0, 3, 1 << 32) == (
        "quadlet write WATCHDOG = 4294967296 is not a 32-bit value")


def test_read_values_out_of_range_are_refused(eth_codec, eth_layout):
    data = _read_data(eth_layout)
    for bad in (data._replace(temp=1 << 32), data._replace(adc=(0, 0, -1, 0))):
        assert _value_error(eth_codec.pack_realtime_read, bad).startswith(
            "real-time read value out of range: ")
    for extra in (ExtraData(256, 0, 0, 0, 0, 0), ExtraData(0, 0, 0, 0, 0, 1 << 16)):
        assert _value_error(eth_codec.encode_block_read_response, 0, data, extra).startswith(
            "block read response value out of range: ")


def test_register_pack_checks_names_and_ranges():
    # Loaded here, not from the session fixture, so that the loader runs in this test.
    eth_layout = EthLayout.load()
    status = eth_layout.registers["STATUS"]
    assert status.pack() == 0
    assert status.pack(NUM_CHANNELS=15, AMP_ENABLED=15) == 0xF000000F
    assert status.pack(BOARD_ID=0) == 0
    text = _value_error(status.pack, WATCHDOG=1)
    assert text == f"STATUS has no field 'WATCHDOG'; fields: {sorted(status.fields)}"
    assert _value_error(status.pack, BOARD_ID=16) == "STATUS.BOARD_ID = 16 outside 0..15"
    assert _value_error(status.pack, BOARD_ID=-1) == "STATUS.BOARD_ID = -1 outside 0..15"
    with pytest.raises(TypeError):
        status.pack(BOARD_ID=1.0)
    assert status.get(0x6C000000, "BOARD_ID") == 0xC
    assert status.unpack(0xF0000001)["NUM_CHANNELS"] == 0xF
    # Reserved bits: those of no field (bit 13 on STATUS; bits 12-31 of the write header).
    assert status.reserved_mask == 1 << 13 and not status.strict
    assert eth_layout.registers["DAC_COMMAND"].strict and eth_layout.registers["WATCHDOG"].strict
    assert eth_layout.registers["WRITE_HEADER"].reserved_mask == 0xFFFFF000
    assert eth_layout.registers["DAC_COMMAND"].reserved_mask == 0x00FF0000
    assert eth_layout.registers["CONTROL_WORD"].reserved_mask == 0xFE00
    assert eth_layout.registers["EXTRA_FLAGS"].reserved_mask == 0x80
    assert eth_layout.registers["FW_RESPONSE_Q2"].reserved_mask == 0xFFFFFFFF
    field = eth_layout.registers["FW_Q0"].fields["DEST_BUS"]
    assert (field.high, field.low, field.mask) == (31, 22, 0x3FF)


# --- decode_request: each rule, reason and text -------------------------------------------

def test_request_rejections_name_the_rule(eth_codec, eth_layout, ref):
    decode = eth_codec.decode_request
    read = eth_codec.encode_block_read_request(1)
    write = eth_codec.encode_block_write(1, [0] * 4, 0)
    qwrite = eth_codec.encode_quadlet_write(1, 3, 0x1680)
    cases = [
        (read[:21], "bad_length: 21 bytes; requests are 22 or 50"),
        (write[:49], "bad_length: 49 bytes; requests are 22 or 50"),
        (read[:9] + bytes([read[9] ^ 1]) + read[10:],
         "bad_header_crc: block_read_request HEADER_CRC mismatch"),
        (qwrite[:17] + bytes([qwrite[17] ^ 1]) + qwrite[18:],
         "bad_header_crc: block_read_request HEADER_CRC mismatch"),
        (write[:9] + bytes([write[9] ^ 1]) + write[10:],
         "bad_header_crc: block_write HEADER_CRC mismatch"),
        (write[:45] + bytes([write[45] ^ 1]) + write[46:],
         "bad_data_crc: block_write DATA_CRC mismatch"),
        (b"\x03" + read[1:], "bad_control: reserved control flags 0x03"),
        (b"\x80" + read[1:], "bad_control: reserved control flags 0x80"),
        (b"\x01\x05" + read[2:], "bad_control: bus generation 5, expected 0"),
    ]
    q0 = _u32(read, 2)
    q0w = _u32(write, 2)
    cases += [
        (_patch(ref, read, 2, q0 & ~0xF0 | 1 << 4, REQUEST_CRC),
         "unknown_tcode: tcode 1 (BWRITE) in a 22-byte request"),
        (_patch(ref, read, 2, q0 & ~0xF0 | 4 << 4, REQUEST_CRC),
         "unknown_tcode: tcode 4 (QREAD) in a 22-byte request"),
        (_patch(ref, read, 2, q0 & ~0xF0 | 0xE << 4, REQUEST_CRC),
         "unknown_tcode: tcode 14 (?) in a 22-byte request"),
        (_patch(ref, write, 2, q0w & ~0xF0 | 5 << 4, WRITE_CRC),
         "unknown_tcode: tcode 5 (BREAD) in a 50-byte request"),
        (_patch(ref, write, 2, q0w & ~0xF0 | 0 << 4, WRITE_CRC),
         "unknown_tcode: tcode 0 (QWRITE) in a 50-byte request"),
        (_patch(ref, read, 2, q0 & ~(0x3F << 16) | 7 << 16, REQUEST_CRC),
         "wrong_node: addressed to node 7, this is node 6"),
        (_patch(ref, read, 2, q0 | 0x3F << 16, REQUEST_CRC),
         "wrong_node: addressed to node 63, this is node 6"),
    ]
    q1 = _u32(read, 6)
    for name, bad in (("DEST_BUS", q0 & ~(1 << 22)), ("RT", q0 | 1 << 8), ("RT", q0 | 2 << 8),
                      ("PRI", q0 | 1), ("PRI", q0 | 8)):
        fields = eth_layout.registers["FW_Q0"].unpack(bad)
        assert fields[name]
        cases.append((_patch(ref, read, 2, bad, REQUEST_CRC), f"bad_header: q0 fields {fields}"))
    for bad in (q1 & ~(1 << 22), q1 & ~(0x3F << 16) | 0x11 << 16, q1 | 1, q1 | 0x8000):
        fields = eth_layout.registers["FW_REQUEST_Q1"].unpack(bad)
        cases.append((_patch(ref, read, 6, bad, REQUEST_CRC), f"bad_header: q1 fields {fields}"))
        cases.append((_patch(ref, qwrite, 6, bad, REQUEST_CRC), f"bad_header: q1 fields {fields}"))
    cases += [
        (_patch(ref, qwrite, 10, 5, REQUEST_CRC), "bad_address: quadlet write to 0x5"),
        (_patch(ref, qwrite, 14, 0x10000, REQUEST_CRC),
         "bad_field: quadlet write WATCHDOG sets reserved bits 0x10000"),
        (_patch(ref, read, 10, 4, REQUEST_CRC),
         "bad_address: block_read_request of address 0x4, only 0x0 is supported"),
        (_patch(ref, write, 10, 0x1000, WRITE_CRC),
         "bad_address: block_write of address 0x1000, only 0x0 is supported"),
        (_patch(ref, read, 14, 384 << 16, REQUEST_CRC),
         "bad_data_length: block_read_request of 384 bytes, expected 128"),
        (_patch(ref, read, 14, 24 << 16, REQUEST_CRC),
         "bad_data_length: block_read_request of 24 bytes, expected 128"),
        (_patch(ref, write, 14, 128 << 16, WRITE_CRC),
         "bad_data_length: block_write of 128 bytes, expected 24"),
        (_patch(ref, read, 14, 128 << 16 | 1, REQUEST_CRC), "bad_header: extended tcode 0x1"),
        (_patch(ref, write, 14, 24 << 16 | 0x8000, WRITE_CRC),
         "bad_header: extended tcode 0x8000"),
    ]
    for packet, text in cases:
        assert _text(decode, packet) == text, packet.hex()
    # A zero header CRC is no exemption on the FPGA side: requests are always checked.
    assert _error(decode, read[:18] + bytes(4)).reason == "bad_header_crc"
    assert _error(decode, write[:46] + bytes(4)).reason == "bad_data_crc"
    # A bytearray is taken as its bytes.
    assert decode(bytearray(read)) == BlockReadRequest(1, True)
    assert decode(eth_codec.encode_block_read_request(2, no_forward=False)) == (
        BlockReadRequest(2, False))
    with pytest.raises(TypeError) as err:
        decode(memoryview(read))
    assert str(err.value) == "packet must be bytes or bytearray, not memoryview"


def test_block_write_data_rules_of_write_rt_data(eth_codec, ref):
    """The write header names this board and 6 quadlets; DAC quadlets set no reserved bit
    and a control mode of 0 or 1, on every channel; BOARD_CONTROL sets no reserved bit."""
    decode = eth_codec.decode_request
    write = eth_codec.encode_block_write(2, [0] * 4, 0)
    header = BOARD << 8 | 6
    cases = [
        (22, header | 0x1000, "bad_field: WRITE_HEADER sets reserved bits 0x1000"),
        (22, header | 0x80000000, "bad_field: WRITE_HEADER sets reserved bits 0x80000000"),
        (22, 7 << 8 | 6, "wrong_board: block write for board 7"),
        (22, BOARD << 8 | 5, "bad_field: WRITE_HEADER announces 5 quadlets"),
        (22, BOARD << 8 | 7, "bad_field: WRITE_HEADER announces 7 quadlets"),
        (42, 0x00200000, "bad_field: BOARD_CONTROL sets reserved bits 0x200000"),
        (42, 0x1, "bad_field: BOARD_CONTROL sets reserved bits 0x1"),
    ]
    for channel in (1, 2, 3, 4):
        offset = 22 + 4 * channel
        cases += [
            (offset, 0x00010000, f"bad_field: DAC_COMMAND channel {channel} sets reserved "
                                 f"bits 0x10000"),
            (offset, 2 << 24, f"bad_field: DAC_COMMAND channel {channel} control mode 2"),
            (offset, 0xF << 24, f"bad_field: DAC_COMMAND channel {channel} control mode 15"),
        ]
    for offset, quadlet, text in cases:
        assert _text(decode, _patch(ref, write, offset, quadlet, WRITE_CRC)) == text
        block = _patch(ref, write, offset, quadlet, WRITE_CRC)[22:46]
        assert _text(eth_codec.unpack_write_block, block) == text
    voltage = _patch(ref, write, 34, 0x81000000 | 0x7FFF, WRITE_CRC)     # channel 3
    assert decode(voltage) == BlockWrite(2, (0, 0, 0x81007FFF, 0), 0, True)
    assert eth_codec.unpack_write_block(voltage[22:46]) == BlockWrite(
        0, (0, 0, 0x81007FFF, 0), 0, False)
    assert eth_codec.unpack_write_block(voltage[22:46], 9, True) == BlockWrite(
        9, (0, 0, 0x81007FFF, 0), 0, True)
    for size in (20, 28, 0):
        assert _text(eth_codec.unpack_write_block, bytes(size)) == (
            f"bad_data_length: write block of {size} bytes, expected 24")


# --- decode_response: each rule, reason and text ------------------------------------------

def test_response_rejections_name_the_rule(eth_codec, eth_layout, ref):
    decode = eth_codec.decode_response
    data = _read_data(eth_layout)
    good = eth_codec.encode_block_read_response(3, data, ExtraData(0, 0, 0, 0, 0, 0))
    assert decode(good, strict=True) == BlockReadResponse(3, data, ExtraData(0, 0, 0, 0, 0, 0))
    q0, q1 = _u32(good, 0), _u32(good, 4)
    cases = [
        (good[:159], "bad_length: 159 bytes; a block read response is 160"),
        (good + b"\0", "bad_length: 161 bytes; a block read response is 160"),
        (good[:3] + bytes([good[3] ^ 1]) + good[4:],
         "bad_header_crc: block_read_response HEADER_CRC mismatch"),
        (good[:21] + bytes([good[21] ^ 1]) + good[22:],
         "bad_data_crc: block_read_response DATA_CRC mismatch"),
        (_patch(ref, good, 0, q0 & ~0xF0 | 6 << 4, RESPONSE_CRC),
         "unknown_tcode: tcode 6 in a response"),
        (_patch(ref, good, 4, q1 & ~(0x3F << 16) | 9 << 16, RESPONSE_CRC),
         "wrong_node: response from node 9, expected 6"),
        (_patch(ref, good, 4, q1 | 4 << 12, RESPONSE_CRC), "bad_rcode: response code 4"),
        (_patch(ref, good, 4, q1 | 0xF << 12, RESPONSE_CRC), "bad_rcode: response code 15"),
        (_patch(ref, good, 12, 384 << 16, RESPONSE_CRC),
         "bad_data_length: response carries 384 bytes, expected 128"),
        (_patch(ref, good, 12, 128 << 16 | 1, RESPONSE_CRC),
         "bad_data_length: response carries 128 bytes, expected 128"),
        (good[:152] + b"\x80" + good[153:], "bad_extra: reserved extra flags 0x80"),
    ]
    for bad in (q0 & ~(1 << 22), q0 & ~(0x3F << 16) | 6 << 16, q0 | 1 << 8, q0 | 2 << 8,
                q0 | 1, q0 | 8):
        fields = eth_layout.registers["FW_Q0"].unpack(bad)
        cases.append((_patch(ref, good, 0, bad, RESPONSE_CRC), f"bad_header: q0 fields {fields}"))
    for bad in (q1 & ~(1 << 22), q1 | 1, q1 | 0x800):
        fields = eth_layout.registers["FW_RESPONSE_Q1"].unpack(bad)
        cases.append((_patch(ref, good, 4, bad, RESPONSE_CRC),
                      f"bad_header: q1/q2 fields {fields}"))
    fields = eth_layout.registers["FW_RESPONSE_Q1"].unpack(q1)
    for q2 in (1, 0x80000000):
        cases.append((_patch(ref, good, 8, q2, RESPONSE_CRC), f"bad_header: q1/q2 fields {fields}"))
    status = _u32(good, 24)
    for bad, text in ((status & ~(0xF << 24) | 7 << 24, "wrong_board: STATUS of board 7"),
                      (status & ~(0xF << 28) | 8 << 28,
                       "bad_field: STATUS reports 8 channels, a QLA has 4"),
                      (status & ~(0xF << 28) | 3 << 28,
                       "bad_field: STATUS reports 3 channels, a QLA has 4")):
        cases.append((_patch(ref, good, 24, bad, RESPONSE_CRC), text))
    for packet, text in cases:
        assert _text(decode, packet) == text, packet.hex()
    # The extra bytes are read field by field; every defined flag is accepted.
    extra = ExtraData(0x7F, 0x12, 0x34, 0x56, 0x789A, 0xBCDE)
    assert decode(good[:152] + bytes([0x7F, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC, 0xDE])) == (
        BlockReadResponse(3, data, extra))
    assert decode(bytearray(good)).tl == 3
    with pytest.raises(TypeError) as err:
        decode([0] * 160)
    assert str(err.value) == "packet must be bytes or bytearray, not list"


def test_unpack_realtime_read_checks_size_and_board(eth_codec, eth_layout):
    data = _read_data(eth_layout)
    block = eth_codec.pack_realtime_read(data)
    for size in (127, 129, 0):
        assert _text(eth_codec.unpack_realtime_read, (block * 2)[:size]) == (
            f"bad_data_length: real-time block of {size} bytes, expected 128")
    other = QlaEthCodec(7, layout=eth_layout)
    assert _text(other.unpack_realtime_read, block) == "wrong_board: STATUS of board 6"
    assert other.unpack_realtime_read(other.pack_realtime_read(
        _read_data(eth_layout, board=7))).status >> 24 & 0xF == 7


# --- a layout in another order: the general packing path ----------------------------------

def _layout(change) -> EthLayout:
    doc = copy.deepcopy(DOC)
    change(doc)
    return EthLayout(doc)


def _permute(doc):
    """Reverse the real-time read block and move the write header to the end."""
    for q in doc["realtime_block_read"]["quadlets"]:
        q["index"] = 31 - q["index"]
    for q in doc["realtime_block_write"]["quadlets"]:
        q["index"] = {0: 5, 5: 4, 4: 0}.get(q["index"], q["index"])


def test_a_layout_in_another_order_places_each_quadlet_where_it_says(ref):
    layout = _layout(_permute)
    codec = QlaEthCodec(BOARD, layout=layout)
    data = _read_data(layout)
    block = codec.pack_realtime_read(data)
    assert block == _q(*reversed(_flatten(data)))
    assert codec.unpack_realtime_read(block) == data
    packet = codec.encode_block_read_response(4, data, ExtraData(0, 0, 0, 0, 0, 0))
    assert codec.decode_response(packet, strict=True).data == data
    # Write block: DAC 1-3 at 1-3, DAC 4 at 0, BOARD_CONTROL at 4, the header at 5.
    dac = (0x80000001, 0x80000002, 0x80000003, 0x80000004)
    block = codec.pack_write_block(dac, 0x000C0000)
    assert block == _q(0x80000004, 0x80000001, 0x80000002, 0x80000003, 0x000C0000,
                       BOARD << 8 | 6)
    assert codec.unpack_write_block(block) == BlockWrite(0, dac, 0x000C0000, False)
    assert codec.decode_request(codec.encode_block_write(1, dac, 0x000C0000)) == (
        BlockWrite(1, dac, 0x000C0000, True))
    short = data._replace(qtr5=(1, 2, 3))
    assert _value_error(codec.pack_realtime_read, short) == (
        "per-channel quadlets need 4 values, got (1, 2, 3)")
    assert _value_error(codec.pack_realtime_read, data._replace(digio=-1)).startswith(
        "real-time read value out of range: ")
    # The shipped order takes the same values to the same places by its fast path.
    natural = QlaEthCodec(BOARD, layout=_layout(lambda d: None))
    assert natural.pack_realtime_read(data) == _q(*_flatten(data))


def test_a_layout_with_only_the_scalars_moved_is_not_packed_as_the_natural_order():
    def swap(doc):
        for q in doc["realtime_block_read"]["quadlets"]:
            q["index"] = {0: 3, 3: 0}.get(q["index"], q["index"])
    codec = QlaEthCodec(BOARD, layout=_layout(swap))
    data = _read_data(codec.layout)
    flat = _flatten(data)
    flat[0], flat[3] = flat[3], flat[0]
    assert codec.pack_realtime_read(data) == _q(*flat)

    def swap_channels(doc):
        for q in doc["realtime_block_read"]["quadlets"]:
            q["index"] = {4: 31, 31: 4}.get(q["index"], q["index"])
    codec = QlaEthCodec(BOARD, layout=_layout(swap_channels))
    flat = _flatten(data)
    flat[4], flat[31] = flat[31], flat[4]
    assert codec.pack_realtime_read(data) == _q(*flat)


# --- the layout loader: each check on a file broken in one place --------------------------

def _reg(doc, name):
    return doc["registers"][name]


def _field(doc, reg, name):
    return next(f for f in _reg(doc, reg)["fields"] if f["name"] == name)


def _part(doc, packet, name):
    return next(p for p in doc["packets"][packet]["layout"] if p["name"] == name)


LOADER_CASES = [
    (lambda d: d["registers"].update(X=[]), "registers.X: needs width, strict, meaning and fields"),
    (lambda d: _reg(d, "STATUS").pop("meaning"),
     "registers.STATUS: needs width, strict, meaning and fields"),
    (lambda d: _reg(d, "STATUS").pop("strict"),
     "registers.STATUS: needs width, strict, meaning and fields"),
    (lambda d: _reg(d, "STATUS").update(width=24), "registers.STATUS: width 24 is not 8, 16 or 32"),
    (lambda d: _reg(d, "STATUS").update(width=64), "registers.STATUS: width 64 is not 8, 16 or 32"),
    (lambda d: _field(d, "STATUS", "NUM_CHANNELS").update(bits=[32, 28]),
     "registers.STATUS.NUM_CHANNELS: bad bit range [32, 28]"),
    (lambda d: _field(d, "STATUS", "AMP_ENABLED").update(bits=[3, -1]),
     "registers.STATUS.AMP_ENABLED: bad bit range [3, -1]"),
    (lambda d: _field(d, "STATUS", "AMP_ENABLED").update(bits=[0, 3]),
     "registers.STATUS.AMP_ENABLED: bad bit range [0, 3]"),
    (lambda d: _field(d, "STATUS", "AMP_ENABLED").update(bits=[3.0, 0]),
     "registers.STATUS.AMP_ENABLED: bad bit range [3.0, 0]"),
    (lambda d: _field(d, "STATUS", "AMP_ENABLED").update(bits=[3, 0.0]),
     "registers.STATUS.AMP_ENABLED: bad bit range [3, 0.0]"),
    (lambda d: _field(d, "EXTRA_FLAGS", "SOURCE_PORT").update(bits=[8, 5]),
     "registers.EXTRA_FLAGS.SOURCE_PORT: bad bit range [8, 5]"),
    (lambda d: _field(d, "STATUS", "AMP_ENABLED").update(bits=[4, 1]),
     "registers.STATUS.AMP_ENABLED: overlaps another field"),
    (lambda d: _field(d, "STATUS", "IO_EXPANDER").update(name="AMP_ENABLED"),
     "registers.STATUS.AMP_ENABLED: duplicate field"),
    (lambda d: _part(d, "block_write", "DATA").update(offset=21),
     "packets.block_write.DATA: offset 21 should be 22 (parts are contiguous)"),
    (lambda d: _part(d, "block_write", "DATA").update(size=28),
     "packets.block_write.DATA_CRC: offset 46 should be 50 (parts are contiguous)"),
    (lambda d: d["packets"]["block_write"].update(size_bytes=54),
     "packets.block_write: parts add up to 50 bytes, size_bytes is 54"),
    (lambda d: _part(d, "block_write", "DATA_CRC").update(crc_over=[22, 42]),
     "packets.block_write.DATA_CRC: a CRC quadlet follows its range"),
    (lambda d: _part(d, "block_read_request", "Q3").update(crc_over=[2, 10]),
     "packets.block_read_request.Q3: a CRC quadlet follows its range"),
    (lambda d: d["extra_data"]["fields"][5].update(size=1),
     "extra_data: layout differs from flags, generation, 2 counters, 2 times"),
    (lambda d: d["extra_data"]["fields"][0].update(offset=1),
     "extra_data: layout differs from flags, generation, 2 counters, 2 times"),
    (lambda d: d["extra_data"].update(size_bytes=7),
     "extra_data: layout differs from flags, generation, 2 counters, 2 times"),
    (lambda d: d["realtime_block_read"]["quadlets"].append(
        dict(d["realtime_block_read"]["quadlets"][4])),
     "realtime_block_read: duplicate quadlet ('ADC', 1)"),
    (lambda d: d["realtime_block_write"]["quadlets"].append(
        dict(d["realtime_block_write"]["quadlets"][0])),
     "realtime_block_write: duplicate quadlet ('WRITE_HEADER', 0)"),
    (lambda d: d["realtime_block_read"]["quadlets"][5].update(index=4),
     "realtime_block_read: indices must cover 0..31 once"),
    (lambda d: d["realtime_block_write"]["quadlets"][5].update(index=6),
     "realtime_block_write: indices must cover 0..5 once"),
]


@pytest.mark.parametrize("change, text", LOADER_CASES)
def test_layout_loader_names_each_broken_rule(change, text):
    with pytest.raises(ValueError) as err:
        _layout(change)
    assert str(err.value) == f"qla_ethernet.json: {text}"


def test_layout_loader_requires_exactly_the_quadlets_of_the_code():
    def drop(doc):
        doc["realtime_block_write"]["quadlets"].pop()
        doc["realtime_block_write"]["num_quadlets"] = 5
    text = str(pytest.raises(ValueError, _layout, drop).value)
    expected = sorted({("WRITE_HEADER", 0), ("BOARD_CONTROL", 0)}
                      | {("DAC_COMMAND", c) for c in range(1, 5)})
    assert text == f"qla_ethernet.json: realtime_block_write: quadlets must be exactly {expected}"

    def rename(doc):
        doc["realtime_block_read"]["quadlets"][0]["name"] = "TIME"
    text = str(pytest.raises(ValueError, _layout, rename).value)
    assert text.startswith("qla_ethernet.json: realtime_block_read: quadlets must be exactly "
                           "[('ADC', 1), ")
    assert "('TIMESTAMP', 0)" in text and "('MOTOR_STATUS', 4)" in text


FRAMING_CASES: list = []


def _grow(packet, part, by):
    """Make ``part`` of ``packet`` ``by`` bytes longer, keeping the parts contiguous."""
    def change(doc):
        p = doc["packets"][packet]
        seen = False
        for entry in p["layout"]:
            if seen:
                entry["offset"] += by
                if "crc_over" in entry:
                    entry["crc_over"] = [entry["crc_over"][0] + (by if entry["crc_over"][0]
                                                                  > _part(doc, packet, part)["offset"]
                                                                  else 0),
                                         entry["crc_over"][1] + by]
            if entry["name"] == part:
                entry["size"] += by
                seen = True
        p["size_bytes"] += by
    return change


def _swap_parts(packet, a, b):
    """Exchange two equal-size parts of a request (their offsets stay contiguous)."""
    def change(doc):
        pa, pb = _part(doc, packet, a), _part(doc, packet, b)
        pa["name"], pb["name"] = b, a
    return change


FRAMING_CASES += [
    (lambda d: _part(d, "quadlet_write", "HEADER_CRC").update(crc_over=[6, 18]),
     "packets: block read request and quadlet write share one size and header CRC here"),
    (_grow("block_write", "DATA", 4),
     "packets.block_write: DATA size must be num_quadlets of realtime_block_write"),
    (_grow("block_read_response", "DATA", 4),
     "packets.block_read_response: DATA size must be num_quadlets of realtime_block_read"),
    (_grow("quadlet_write", "DATA", 4),
     "packets: block read request and quadlet write share one size and header CRC here"),
    (_swap_parts("block_write", "Q1", "Q2"), "packets: Q1 must sit at the same offset in every request"),
    (_swap_parts("quadlet_write", "Q0", "Q1"), "packets: Q0 must sit at the same offset in every request"),
    (_swap_parts("block_read_request", "Q2", "Q3"),
     "packets: Q2 must sit at the same offset in every request"),
]
for _name in ("CONTROL_WORD", "FW_Q0", "FW_REQUEST_Q1", "FW_RESPONSE_Q1", "FW_BLOCK_Q3",
              "EXTRA_FLAGS", "STATUS", "WRITE_HEADER", "DAC_COMMAND", "BOARD_CONTROL"):
    FRAMING_CASES.append((lambda d, n=_name: _rename_register(d, n),
                          f"registers: {_name} is required"))


def _rename_register(doc, name):
    """Give register ``name`` another name, in the quadlets that use it too."""
    doc["registers"][name + "_2"] = doc["registers"].pop(name)
    for q in doc["realtime_block_read"]["quadlets"] + doc["quadlet_write_addresses"]:
        if q["register"] == name:
            q["register"] = name + "_2"


@pytest.mark.parametrize("change, text", FRAMING_CASES)
def test_layout_loader_refuses_a_framing_the_code_does_not_implement(change, text):
    with pytest.raises(ValueError) as err:
        _layout(change)
    assert str(err.value) == f"qla_ethernet.json: {text}"


def test_load_reads_the_default_file_and_names_a_malformed_one(tmp_path):
    default = EthLayout.load()
    assert default.packet_sizes == EthLayout.load(INTERFACES_DIR / "qla_ethernet.json").packet_sizes
    assert EthLayout.load(str(INTERFACES_DIR / "qla_ethernet.json")).read_address == 0
    assert (default.local_bus, default.host_node, default.broadcast_node, default.tl_bits,
            default.rcode_complete, default.default_port) == (0x3FF, 0x10, 63, 6, 0, 1394)
    assert (default.read_quadlets, default.write_quadlets) == (32, 6)
    assert default.quadlet_writes[20][:2] == ("ENC_PRELOAD", 1)
    assert default.quadlet_writes[0][:2] == ("STATUS", 0)
    assert default.read_registers[("ADC", 4)].name == "ADC"
    assert default.read_registers[("TIMESTAMP", 0)].name == "TIMESTAMP"
    assert default.crc_ranges["block_write"] == {"HEADER_CRC": (2, 18), "DATA_CRC": (22, 46)}
    assert default.packets["block_read_response"]["EXTRA"] == (152, 8)
    assert default.packets["block_read_response"]["EXTRA"].end == 160
    for change, text in ((lambda d: d.pop("firewire"), "KeyError: 'firewire'"),
                         (lambda d: d["udp"].pop("default_port"), "KeyError: 'default_port'"),
                         (lambda d: d.update(registers=[]), "AttributeError")):
        doc = copy.deepcopy(DOC)
        change(doc)
        path = tmp_path / "broken.json"
        path.write_text(json.dumps(doc))
        if text == "AttributeError":
            with pytest.raises(AttributeError):
                EthLayout.load(path)
            continue
        with pytest.raises(ValueError) as err:
            EthLayout.load(path)
        assert str(err.value) == f"broken.json: malformed layout ({text})"
        assert isinstance(err.value.__cause__, KeyError)
    doc = copy.deepcopy(DOC)
    doc["realtime_block_read"]["quadlets"][0]["index"] = "0"
    path = tmp_path / "typed.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError) as err:
        EthLayout.load(path)
    assert str(err.value).startswith("typed.json: malformed layout (TypeError: ")


def test_packet_error_reasons_are_closed():
    err = PacketError("bad_field", "x")
    assert (err.reason, str(err), isinstance(err, ValueError)) == ("bad_field", "bad_field: x", True)
    with pytest.raises(ValueError) as bad:
        PacketError("bogus", "x")
    assert str(bad.value) == "unknown PacketError reason 'bogus'"


def test_loaded_registers_keep_the_file_s_names_and_meanings():
    """The parsed layout is the file's, documentation included: each register and field
    keeps its name, width, strictness and meaning."""
    eth_layout = EthLayout.load()
    for name, obj in DOC["registers"].items():
        reg = eth_layout.registers[name]
        assert (reg.name, reg.width, reg.strict, reg.meaning) == (
            name, obj["width"], obj["strict"], obj["meaning"])
        assert [(f.name, [f.high, f.low], f.meaning) for f in reg.fields.values()] == [
            (f["name"], f["bits"], f["meaning"]) for f in obj["fields"]]


def test_the_framing_constants_come_from_the_layout(ref):
    """Bus, host node, the "complete" response code and the block addresses are the
    file's: with other values there, every header carries them and the decoders expect
    them (block reads and block writes each at their own address)."""
    def change(doc):
        doc["firewire"].update(local_bus=0x3FE, host_node=0x11, rcode_complete=1)
        doc["realtime_block_write"]["address"] = 0x10
    codec = QlaEthCodec(BOARD, layout=_layout(change))
    read = codec.encode_block_read_request(1)
    assert [_u32(read, o) for o in (2, 6, 10, 14)] == [
        0x3FE << 22 | BOARD << 16 | 1 << 10 | 5 << 4, 0x3FE << 22 | 0x11 << 16, 0, 128 << 16]
    assert codec.decode_request(read) == BlockReadRequest(1, True)
    write = codec.encode_block_write(2, [0] * 4, 0)
    assert _u32(write, 10) == 0x10
    assert codec.decode_request(write) == BlockWrite(2, (0, 0, 0, 0), 0, True)
    assert _text(codec.decode_request, _patch(ref, read, 10, 0x10, REQUEST_CRC)) == (
        "bad_address: block_read_request of address 0x10, only 0x0 is supported")
    assert _text(codec.decode_request, _patch(ref, write, 10, 0, WRITE_CRC)) == (
        "bad_address: block_write of address 0x0, only 0x10 is supported")
    data = _read_data(codec.layout)
    response = codec.encode_block_read_response(3, data, ExtraData(0, 0, 0, 0, 0, 0))
    assert [_u32(response, o) for o in (0, 4, 8, 12)] == [
        0x3FE << 22 | 0x11 << 16 | 3 << 10 | 7 << 4, 0x3FE << 22 | BOARD << 16 | 1 << 12, 0,
        128 << 16]
    assert codec.decode_response(response, strict=True).data == data
    assert _text(codec.decode_response, _patch(ref, response, 4, 0x3FE << 22 | BOARD << 16,
                                               RESPONSE_CRC)) == "bad_rcode: response code 0"


def test_a_zero_crc_exempts_only_itself(eth_codec, eth_layout):
    """Unless ``strict``, a zero header CRC is skipped, but the data CRC after it is still
    checked (EthernetIO.v leaves both at zero; a non-zero one is a real CRC)."""
    good = eth_codec.encode_block_read_response(3, _read_data(eth_layout),
                                                ExtraData(0, 0, 0, 0, 0, 0))
    damaged = good[:16] + bytes(4) + good[20:148] + bytes([good[148] ^ 1]) + good[149:]
    assert _text(eth_codec.decode_response, damaged) == (
        "bad_data_crc: block_read_response DATA_CRC mismatch")
    assert eth_codec.decode_response(good[:16] + bytes(4) + good[20:]).tl == 3
