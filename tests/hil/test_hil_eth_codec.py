"""FireWire-over-UDP codec against interfaces/qla_ethernet.json and the host library's layout (docs/dvrk_protocol.md)."""
import json

import numpy as np
import pytest

from fgds_fmu.hil import INTERFACES_DIR
from fgds_fmu.hil.wire.crc import crc32_1394
from fgds_fmu.hil.wire.eth_codec import (BlockReadRequest, BlockWrite, EthLayout, ExtraData,
                                    PacketError, QlaEthCodec, QuadletWrite, RealtimeRead)

BOARD = 6   # PSM1 (sawRobotIO1394-PSM1-28007.json)


def _status(layout, board=BOARD, channels=4, **flags):
    return layout.registers["STATUS"].pack(NUM_CHANNELS=channels, BOARD_ID=board, **flags)


def _read_data(layout, **status_kw):
    return RealtimeRead(
        timestamp=123, status=_status(layout, **status_kw), digio=0x0F000000, temp=0x3C3D,
        adc=(0x8000_8000, 0x7000_8100, 0x9000_7F00, 0),
        enc_position=(0x800000, 0x7FFFFF, 0x1800010, 0x800000),
        enc_period=(0x40000400, 0x80000000 | 0x3FFFFFF, 1000, 0),
        qtr1=(1, 2, 3, 4), qtr5=(5, 6, 7, 8), run_counter=(9, 10, 11, 12),
        motor_status=(0x20000000 | 0x8000, 0, 0x10000000, 0))


def _reason(decode, packet):
    with pytest.raises(PacketError) as err:
        decode(packet)
    return err.value.reason


def _recrc(packet, ranges):
    """Recompute the CRC quadlets of a patched packet (ranges: (start, end) -> CRC at end)."""
    packet = bytearray(packet)
    for start, end in ranges:
        packet[end:end + 4] = crc32_1394(packet[start:end]).to_bytes(4, "big")
    return bytes(packet)


REQUEST_CRC = [(2, 18)]
WRITE_CRC = [(2, 18), (22, 46)]
RESPONSE_CRC = [(0, 16), (20, 148)]


def test_layout_matches_the_reference(eth_layout):
    # The Rev 8/9 QLA block read, quadlet by quadlet (mechatronics-software AmpIO.h).
    expected_read = {("TIMESTAMP", 0): 0, ("STATUS", 0): 1, ("DIGIO", 0): 2, ("TEMP", 0): 3}
    for base, name in ((4, "ADC"), (8, "ENC_POSITION"), (12, "ENC_PERIOD"), (16, "QTR1"),
                       (20, "QTR5"), (24, "RUN_COUNTER"), (28, "MOTOR_STATUS")):
        expected_read.update({(name, ch): base + ch - 1 for ch in range(1, 5)})
    assert eth_layout.read_index == expected_read
    # §4.3: the Rev 8+ block write of NumMotors + 2 = 6 quadlets.
    assert eth_layout.write_index == {("WRITE_HEADER", 0): 0, ("DAC_COMMAND", 1): 1,
                                      ("DAC_COMMAND", 2): 2, ("DAC_COMMAND", 3): 3,
                                      ("DAC_COMMAND", 4): 4, ("BOARD_CONTROL", 0): 5}
    assert eth_layout.packet_sizes == {"block_read_request": 22, "quadlet_write": 22,
                                       "block_write": 50, "block_read_response": 160}
    assert eth_layout.default_port == 1394
    assert eth_layout.tcodes == {"QWRITE": 0, "BWRITE": 1, "QREAD": 4, "BREAD": 5,
                                 "QRESPONSE": 6, "BRESPONSE": 7}
    bits = {n: (f.high, f.low) for n, f in eth_layout.registers["STATUS"].fields.items()}
    assert bits["WATCHDOG_TIMEOUT"] == (23, 23) and bits["BOARD_ID"] == (27, 24)
    assert bits["AMP_FEEDBACK"] == (11, 8) and bits["AMP_ENABLED"] == (3, 0)
    dac = {n: (f.high, f.low) for n, f in eth_layout.registers["DAC_COMMAND"].fields.items()}
    assert dac == {"VALID": (31, 31), "COLLECT": (30, 30), "ENABLE_MASK": (29, 29),
                   "ENABLE": (28, 28), "CONTROL_MODE": (27, 24), "DAC": (15, 0)}
    # §4.3 quadlet values: power on/off, relay on/off.
    write = eth_layout.registers["STATUS_WRITE"]
    assert write.pack(PWR_ENABLE_MASK=1, PWR_ENABLE=1) == 0x000C0000
    assert write.pack(PWR_ENABLE_MASK=1) == 0x00080000
    assert write.pack(SAFETY_RELAY_MASK=1, SAFETY_RELAY=1) == 0x00030000
    assert write.pack(SAFETY_RELAY_MASK=1) == 0x00020000


def test_request_headers_follow_make_1394_header(eth_codec, ref):
    packet = eth_codec.encode_block_read_request(tl=5)
    # NOFORWARD, bus generation 0: what the host library sends on an Ethernet-only network
    # (make_write_header: NOFORWARD whenever it does not use the FireWire bridge)
    assert packet[:2] == b"\x01\x00"
    q = [int.from_bytes(packet[2 + 4 * i:6 + 4 * i], "big") for i in range(5)]
    assert q[0] == (0xFFC0 | BOARD) << 16 | 5 << 10 | 5 << 4         # BREAD
    assert q[1] == 0xFFD0 << 16 and q[2] == 0 and q[3] == 128 << 16
    assert q[4] == ref.crc32(packet[2:18])
    write = eth_codec.encode_block_write(63, [0x80008000] * 4, 0x000C0000, no_forward=True)
    assert write[0] == 0x01
    assert int.from_bytes(write[2:6], "big") == (0xFFC0 | BOARD) << 16 | 63 << 10 | 1 << 4
    assert int.from_bytes(write[22:26], "big") == (BOARD << 8) | 6       # write header
    assert int.from_bytes(write[46:50], "big") == ref.crc32(write[22:46])


def test_round_trips(eth_codec, eth_layout):
    assert eth_codec.decode_request(eth_codec.encode_block_read_request(7)) == \
        BlockReadRequest(7, True)
    dac = [eth_layout.registers["DAC_COMMAND"].pack(VALID=1, ENABLE_MASK=1, ENABLE=1,
                                                    DAC=0x8000 + ch) for ch in range(4)]
    packet = eth_codec.encode_block_write(8, dac, 0x000C0000)
    assert eth_codec.decode_request(packet) == BlockWrite(8, tuple(dac), 0x000C0000, True)
    packet = eth_codec.encode_quadlet_write(9, 0x0003, 0x1680)     # watchdog 30 ms
    assert eth_codec.decode_request(packet) == QuadletWrite(9, 3, 0x1680, True)
    data, extra = _read_data(eth_layout, PWR_ENABLE=1), ExtraData(0x10, 0, 1, 2, 300, 400)
    response = eth_codec.encode_block_read_response(10, data, extra)
    assert len(response) == 160
    decoded = eth_codec.decode_response(response)
    assert decoded.tl == 10 and decoded.data == data and decoded.extra == extra
    status = eth_layout.registers["STATUS"]
    assert status.get(decoded.data.status, "PWR_ENABLE") == 1
    adc_ch2 = eth_layout.read_registers[("ADC", 2)]
    assert adc_ch2.unpack(decoded.data.adc[1]) == {"POT": 0x7000, "CURRENT": 0x8100}


def test_request_rejections(eth_codec, eth_layout):
    decode = eth_codec.decode_request
    read = eth_codec.encode_block_read_request(1)
    write = eth_codec.encode_block_write(1, [0] * 4, 0)
    assert _reason(decode, read[:-1]) == "bad_length"
    assert _reason(decode, read + b"\x00") == "bad_length"
    assert _reason(decode, read[:10] + bytes([read[10] ^ 1]) + read[11:]) == "bad_header_crc"
    assert _reason(decode, write[:30] + bytes([write[30] ^ 4]) + write[31:]) == "bad_data_crc"
    assert _reason(decode, b"\x02" + read[1:]) == "bad_control"            # reserved flag
    assert _reason(QlaEthCodec(BOARD, bus_generation=3, layout=eth_layout).decode_request,
                   read) == "bad_control"
    assert _reason(QlaEthCodec(7, layout=eth_layout).decode_request, read) == "wrong_node"
    # Board 7 addressed as node 6: the node matches, the write header does not.
    foreign = QlaEthCodec(7, node=BOARD, layout=eth_layout).encode_block_write(1, [0] * 4, 0)
    assert _reason(decode, foreign) == "wrong_board"
    # Fields behind valid CRCs.
    patched = bytearray(read)
    patched[5] = (patched[5] & 0x0F) | (1 << 4)                      # BWRITE in 22 bytes
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "unknown_tcode"
    patched = bytearray(read)
    patched[13] = 4                                                  # block read of 0x0004
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "bad_address"
    patched = bytearray(eth_codec.encode_quadlet_write(1, 3, 0))
    patched[13] = 5                                                  # quadlet write to 0x0005
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "bad_address"
    patched = bytearray(eth_codec.encode_quadlet_write(1, 3, 0))
    patched[15] = 0x01                                               # WATCHDOG bit 16 reserved
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "bad_field"
    patched = bytearray(read)
    patched[14] = 0x01                                               # 256 + 128 bytes
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "bad_data_length"
    patched = bytearray(read)
    patched[7] = 0xD1                                                # source node 17
    assert _reason(decode, _recrc(patched, REQUEST_CRC)) == "bad_header"
    patched = bytearray(write)
    patched[27] = 0x01                                               # DAC ch1 bit 16 reserved
    assert _reason(decode, _recrc(patched, WRITE_CRC)) == "bad_field"
    patched = bytearray(write)
    patched[26] = 0x02                                               # control mode 2
    assert _reason(decode, _recrc(patched, WRITE_CRC)) == "bad_field"
    patched = bytearray(write)
    patched[25] = 7                                                  # header: 7 quadlets
    assert _reason(decode, _recrc(patched, WRITE_CRC)) == "bad_field"


def test_response_rejections(eth_codec, eth_layout):
    decode = eth_codec.decode_response
    data, extra = _read_data(eth_layout), ExtraData(0, 0, 0, 0, 0, 0)
    good = eth_codec.encode_block_read_response(1, data, extra)
    assert _reason(decode, good[:159]) == "bad_length"
    assert _reason(decode, good[:8] + bytes([good[8] ^ 0x80]) + good[9:]) == "bad_header_crc"
    assert _reason(decode, good[:100] + bytes([good[100] ^ 1]) + good[101:]) == "bad_data_crc"
    other_node = QlaEthCodec(BOARD, node=9, layout=eth_layout)
    assert _reason(decode, other_node.encode_block_read_response(1, data, extra)) == "wrong_node"
    assert _reason(decode, good[:152] + b"\x80" + good[153:]) == "bad_extra"    # reserved flag
    # The bus generation is adopted, not checked (EthBasePort::ProcessExtraData)
    assert decode(good[:153] + b"\x05" + good[154:]).extra.fw_bus_generation == 5
    assert _reason(decode, eth_codec.encode_block_read_response(
        1, _read_data(eth_layout, board=7), extra)) == "wrong_board"
    assert _reason(decode, eth_codec.encode_block_read_response(
        1, _read_data(eth_layout, channels=8), extra)) == "bad_field"
    patched = bytearray(good)
    patched[6] = 0x40                                                # rcode 4
    assert _reason(decode, _recrc(patched, RESPONSE_CRC)) == "bad_rcode"
    patched = bytearray(good)
    patched[3] = 0x60                                                # QRESPONSE
    assert _reason(decode, _recrc(patched, RESPONSE_CRC)) == "unknown_tcode"
    patched = bytearray(good)
    patched[12] = 0x01                                               # data length 384
    assert _reason(decode, _recrc(patched, RESPONSE_CRC)) == "bad_data_length"
    patched = bytearray(good)
    patched[11] = 0x01                                               # q2 must be 0
    assert _reason(decode, _recrc(patched, RESPONSE_CRC)) == "bad_header"


def test_encode_errors(eth_codec, eth_layout):
    with pytest.raises(ValueError, match="transaction label"):
        eth_codec.encode_block_read_request(64)
    with pytest.raises(ValueError, match="reserved"):
        eth_codec.encode_block_write(0, [1 << 16, 0, 0, 0], 0)
    with pytest.raises(ValueError, match="control mode"):
        eth_codec.encode_block_write(0, [2 << 24, 0, 0, 0], 0)
    with pytest.raises(ValueError, match="needs 4"):
        eth_codec.encode_block_write(0, [0, 0, 0], 0)
    with pytest.raises(ValueError, match="unsupported address"):
        eth_codec.encode_quadlet_write(0, 0x0005, 0)
    with pytest.raises(ValueError, match="reserved"):
        eth_codec.encode_quadlet_write(0, 0x0000, 0x10)
    with pytest.raises(ValueError, match="out of range"):
        eth_codec.encode_block_read_response(0, _read_data(eth_layout)._replace(temp=-1),
                                             ExtraData(0, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="no field"):
        eth_layout.registers["STATUS"].pack(WATCHDOG=1)
    for bad in (None, "packet", memoryview(bytes(22)), [0] * 22):
        with pytest.raises(TypeError):
            eth_codec.decode_request(bad)
        with pytest.raises(TypeError):
            eth_codec.decode_response(bad)


def _modified_layout(tmp_path, change):
    doc = json.loads((INTERFACES_DIR / "qla_ethernet.json").read_text())
    change(doc)
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("change, message", [
    (lambda d: d["registers"]["STATUS"]["fields"][0].update(bits=[31, 27]), "overlaps"),
    (lambda d: d["realtime_block_read"]["quadlets"][5].update(index=4), "indices"),
    (lambda d: d["realtime_block_read"]["quadlets"].pop(), "exactly"),
    (lambda d: d["packets"]["block_write"]["layout"][6].update(size=28), "offset"),
    (lambda d: d["registers"]["DAC_COMMAND"]["fields"][0].update(bits=[32, 31]), "bit range"),
    (lambda d: d.pop("firewire"), "malformed"),
])
def test_layout_loader_rejects_bad_files(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        EthLayout.load(_modified_layout(tmp_path, change))


def test_fuzz_decoders_raise_only_packet_error(eth_codec, eth_layout):
    """Random datagrams of any size, random headers with valid CRCs and bit-flipped valid
    packets: only PacketError escapes, and an accepted damaged packet differs from the
    original only in the bytes no CRC covers (control word, extra bytes)."""
    rng = np.random.default_rng(1394)
    decoders = (eth_codec.decode_request, eth_codec.decode_response)
    reasons = set()

    def feed(packet):
        results = []
        for decode in decoders:
            try:
                results.append(decode(packet))
            except PacketError as err:
                reasons.add(err.reason)
                results.append(None)
        return results

    for size in rng.integers(0, 2049, 20_000):
        assert feed(rng.integers(0, 256, int(size), dtype=np.uint8).tobytes()) == [None, None]
    for _ in range(3_000):                     # right sizes, random contents
        size = int(rng.choice([22, 50, 160]))
        assert feed(rng.integers(0, 256, size, dtype=np.uint8).tobytes()) == [None, None]
    for _ in range(3_000):                     # random headers behind valid CRCs
        size = int(rng.choice([22, 50, 160]))
        packet = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        ranges = {22: REQUEST_CRC, 50: WRITE_CRC, 160: RESPONSE_CRC}[size]
        feed(_recrc(packet, ranges))

    dac = [eth_layout.registers["DAC_COMMAND"].pack(VALID=1, DAC=0x8000)] * 4
    valid = [(eth_codec.encode_block_read_request(3), set(range(0, 2))),
             (eth_codec.encode_quadlet_write(3, 0x14, 0x800000), set(range(0, 2))),
             (eth_codec.encode_block_write(3, dac, 0x000C0000), set(range(0, 2))),
             (eth_codec.encode_block_read_response(3, _read_data(eth_layout),
                                                   ExtraData(0, 0, 0, 0, 0, 0)),
              set(range(152, 160)))]
    accepted_damaged = 0
    for i in range(6_000):
        original, unprotected = valid[i % len(valid)]
        damaged = bytearray(original)
        for bit in rng.choice(8 * len(original), int(rng.integers(1, 4)), replace=False):
            damaged[bit // 8] ^= 1 << (bit % 8)
        results = feed(bytes(damaged))
        if any(r is not None for r in results):
            accepted_damaged += 1
            changed = {k for k, (a, b) in enumerate(zip(original, damaged)) if a != b}
            assert changed <= unprotected, (i, changed)
    for i in range(4_000):                     # valid packets, one byte rewritten, CRCs redone
        original, _ = valid[i % len(valid)]
        mutated = bytearray(original)
        mutated[int(rng.integers(0, len(original)))] = int(rng.integers(0, 256))
        ranges = {22: REQUEST_CRC, 50: WRITE_CRC, 160: RESPONSE_CRC}[len(original)]
        feed(_recrc(mutated, ranges))
    for packet in (b"", bytes(2048), bytes(65535)):
        assert feed(packet) == [None, None]
    assert reasons <= PacketError.REASONS
    # Every check was reached; a random rcode byte also sets the reserved bits beside it,
    # which fail first (bad_rcode has its own test above).
    assert PacketError.REASONS - reasons <= {"bad_rcode"}
    assert accepted_damaged < 6_000 * 0.05
