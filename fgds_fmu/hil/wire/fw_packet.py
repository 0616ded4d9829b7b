"""FireWire-over-UDP framing as the real dVRK host library and FPGA firmware use it.

Every packet kind, any node, address, transaction label and length: this is the layer the
emulated FPGA/QLA boards (:mod:`.fpga`) and the host side (:mod:`.eth_host`) share. The
fixed real-time layout of one board lives in :mod:`.eth_codec`; here nothing assumes it.

Host -> FPGA (``EthBasePort::make_*_packet``, jhu-cisst/mechatronics-software
``lib/code/EthBasePort.cpp``): a 2-byte control word (flags, FireWire bus generation),
then an IEEE 1394 asynchronous request, quadlets big-endian:

* q0 = dest_id << 16 | tl << 10 | rt << 8 | tcode << 4 | pri, dest_id = bus << 6 | node
* q1 = src_id << 16 | address[47:32];  q2 = address[31:0]
* quadlet read (tcode 4): q3 header CRC (16 B); quadlet write (0): q3 data, q4 CRC (20 B);
  block read (5): q3 length << 16, q4 CRC (20 B); block write (1): q3 length << 16,
  q4 CRC, data, data CRC (24 B + data).

FPGA -> host (firmware ``FPGA1394_QLA/Verilog/EthernetIO.v``, ``Firewire_Header_Reply``):
the 1394 response -- quadlet response (6): q0, q1 = src_id << 16 | rcode << 12, q2 = 0,
q3 data, q4 header CRC (20 B); block response (7): q3 = length << 16, q4 header CRC, data,
data CRC (24 B + data) -- then 8 extra bytes (flags, bus generation, two error counters,
two 16-bit times in 49.152 MHz ticks; ``EthBasePort::ProcessExtraData``). The firmware
sends both CRCs as 0 and the host library never checks them (``EthBasePort::checkCRC``
returns true); :func:`encode_response` fills them in when asked (``crc=True``), and the
decoders check a CRC only when it is non-zero, or always with ``strict=True``.

Decoders raise :class:`~.eth_codec.PacketError` for every malformed packet, whatever its
size and content, and ``TypeError`` only when not given bytes.
"""
from __future__ import annotations

import struct
from typing import NamedTuple

from .crc import crc32_1394
from .eth_codec import PacketError

QWRITE, BWRITE, WRESPONSE, QREAD, BREAD, QRESPONSE, BRESPONSE = 0, 1, 2, 4, 5, 6, 7
TCODE_NAMES = {QWRITE: "qwrite", BWRITE: "bwrite", WRESPONSE: "wresponse", QREAD: "qread",
               BREAD: "bread", QRESPONSE: "qresponse", BRESPONSE: "bresponse"}
LOCAL_BUS = 0x3FF                  #: the "local bus" ID every dVRK packet carries
HOST_NODE = 0x10                   #: source node of the host library's requests (0xFFD0)
BROADCAST_NODE = 0x3F              #: FW_NODE_BROADCAST
TL_MASK = 0x3F
CTRL_NOFORWARD = 0x01              #: control-word flag: Ethernet only, not to FireWire
EXTRA_NOFORWARD = 0x10             #: extra-data flag echoing it (EthBasePort.h)
EXTRA_SIZE = 8
MAX_DATA_BYTES = 2048              #: EthUdpPort::GetMaxReadDataSize upper bound

_Q = struct.Struct(">I")
_HEADER3 = struct.Struct(">III")
_HEADER4 = struct.Struct(">IIII")
_EXTRA = struct.Struct(">BBBBHH")


class ToAll(bytes):
    """A request for node 0x3F (every board): a UDP transport sends it to the dVRK's
    multicast group instead of its peer (``EthUdpPort::PacketSend``, DEST_MULTICAST)."""


class ToSubnet(bytes):
    """A request for every board sent to the subnet broadcast address, as the library
    sends the IP assignment while it does not yet know the hub's firmware (DEST_BROADCAST)."""


MULTICAST_GROUP = "224.0.0.100"   #: UDP_MULTICAST_FPGA_DEFAULT (firmware Constants.v)


def subnet_broadcast(ip: str) -> str:
    """The broadcast address the host library uses for ``ip`` (``SocketInternals::Open``):
    classful on the little-endian s_addr -- /8 below 128, /16 below 192, /24 below 224."""
    parts = [int(p) for p in ip.split(".")]
    keep = 1 if parts[0] < 128 else 2 if parts[0] < 192 else 3 if parts[0] < 224 else 0
    return ".".join(str(p) for p in parts[:keep] + [255] * (4 - keep))


class FwRequest(NamedTuple):
    """One decoded host request."""

    no_forward: bool
    bus_generation: int
    dest_node: int
    tl: int
    tcode: int
    src_node: int
    address: int                   #: 48-bit 1394 offset; the FPGA decodes the low 16 bits
    data: int | None               #: quadlet write value
    length: int | None             #: block read/write length in bytes
    block: bytes | None            #: block write data


class FwResponse(NamedTuple):
    """One decoded FPGA response."""

    tl: int
    tcode: int
    src_node: int
    rcode: int
    data: int | None               #: quadlet response value
    block: bytes | None            #: block response data
    extra_flags: int
    bus_generation: int
    num_state_invalid: int
    num_packet_error: int
    fpga_recv_ticks: int
    fpga_total_ticks: int


def _check_bytes(packet: object) -> bytes:
    if not isinstance(packet, (bytes, bytearray, memoryview)):
        raise TypeError(f"packet must be bytes, not {type(packet).__name__}")
    return bytes(packet)


def _crc_ok(packet: bytes, start: int, end: int, strict: bool) -> bool:
    stored = _Q.unpack_from(packet, end)[0]
    return (stored == 0 and not strict) or stored == crc32_1394(packet[start:end])


# --- host -> FPGA -------------------------------------------------------------------------

def _request_header(node: int, tl: int, tcode: int, address: int) -> bytes:
    if not 0 <= node <= BROADCAST_NODE:
        raise ValueError(f"node must be 0..{BROADCAST_NODE}, got {node}")
    if not 0 <= tl <= TL_MASK:
        raise ValueError(f"transaction label must be 0..{TL_MASK}, got {tl}")
    if not 0 <= address < 1 << 48:
        raise ValueError(f"address {address:#x} is not a 48-bit 1394 offset")
    q0 = ((LOCAL_BUS << 6 | node) << 16) | tl << 10 | tcode << 4
    q1 = ((LOCAL_BUS << 6 | HOST_NODE) << 16) | address >> 32
    return _HEADER3.pack(q0, q1, address & 0xFFFFFFFF)


def _control(no_forward: bool, bus_generation: int) -> bytes:
    if not 0 <= bus_generation <= 0xFF:
        raise ValueError(f"bus generation must be 0..255, got {bus_generation}")
    return bytes((CTRL_NOFORWARD if no_forward else 0, bus_generation))


def _with_crc(header: bytes) -> bytes:
    return header + _Q.pack(crc32_1394(header))


def encode_quadlet_read(node: int, tl: int, address: int, *, no_forward: bool,
                        bus_generation: int = 0) -> bytes:
    return (_control(no_forward, bus_generation)
            + _with_crc(_request_header(node, tl, QREAD, address)))


def encode_quadlet_write(node: int, tl: int, address: int, value: int, *, no_forward: bool,
                         bus_generation: int = 0) -> bytes:
    if not 0 <= value <= 0xFFFFFFFF:
        raise ValueError(f"quadlet value {value!r} is not 32-bit")
    return (_control(no_forward, bus_generation)
            + _with_crc(_request_header(node, tl, QWRITE, address) + _Q.pack(value)))


def encode_block_read(node: int, tl: int, address: int, nbytes: int, *, no_forward: bool,
                      bus_generation: int = 0) -> bytes:
    if not 0 < nbytes <= MAX_DATA_BYTES or nbytes % 4:
        raise ValueError(f"block length must be a multiple of 4 in 4..{MAX_DATA_BYTES}")
    return (_control(no_forward, bus_generation)
            + _with_crc(_request_header(node, tl, BREAD, address) + _Q.pack(nbytes << 16)))


def encode_block_write(node: int, tl: int, address: int, data: bytes, *, no_forward: bool,
                       bus_generation: int = 0) -> bytes:
    if not 0 < len(data) <= MAX_DATA_BYTES or len(data) % 4:
        raise ValueError(f"block length must be a multiple of 4 in 4..{MAX_DATA_BYTES}")
    header = _with_crc(_request_header(node, tl, BWRITE, address) + _Q.pack(len(data) << 16))
    return _control(no_forward, bus_generation) + header + data + _Q.pack(crc32_1394(data))


def decode_request(packet: bytes | bytearray, *, strict: bool = False) -> FwRequest:
    """FPGA side: any request of the host library, validated as far as framing goes."""
    packet = _check_bytes(packet)
    size = len(packet)
    if size < 18:
        raise PacketError("bad_length", f"{size} bytes; the shortest request is 18")
    flags, generation = packet[0], packet[1]
    if flags & ~CTRL_NOFORWARD & 0xFF:
        raise PacketError("bad_control", f"reserved control flags {flags:#04x}")
    q0, q1, q2 = _HEADER3.unpack_from(packet, 2)
    tcode, tl = (q0 >> 4) & 0xF, (q0 >> 10) & TL_MASK
    if q0 >> 22 != LOCAL_BUS or q1 >> 22 != LOCAL_BUS:
        raise PacketError("bad_header", f"bus IDs {q0 >> 22:#x}/{q1 >> 22:#x}")
    expected = {QREAD: 18, QWRITE: 22, BREAD: 22}.get(tcode)
    if tcode == BWRITE:
        if size < 26:
            raise PacketError("bad_length", f"{size}-byte block write")
        expected = 26 + (_Q.unpack_from(packet, 14)[0] >> 16)
    elif expected is None:
        raise PacketError("unknown_tcode", f"tcode {tcode} "
                                           f"({TCODE_NAMES.get(tcode, '?')}) in a request")
    if size != expected:
        raise PacketError("bad_length", f"{size} bytes for a {TCODE_NAMES[tcode]} "
                                        f"of {expected}")
    header_end = 14 if tcode == QREAD else 18
    if not _crc_ok(packet, 2, header_end, strict):
        raise PacketError("bad_header_crc", f"{TCODE_NAMES[tcode]} header CRC mismatch")
    address = (q1 & 0xFFFF) << 32 | q2
    data = length = block = None
    if tcode == QWRITE:
        data = _Q.unpack_from(packet, 14)[0]
    elif tcode in (BREAD, BWRITE):
        q3 = _Q.unpack_from(packet, 14)[0]
        length = q3 >> 16
        if q3 & 0xFFFF:
            raise PacketError("bad_header", f"extended tcode {q3 & 0xFFFF:#x}")
        if length == 0 or length % 4 or length > MAX_DATA_BYTES:
            raise PacketError("bad_data_length", f"block of {length} bytes")
        if tcode == BWRITE:
            if not _crc_ok(packet, 22, size - 4, strict):
                raise PacketError("bad_data_crc", "block write data CRC mismatch")
            block = packet[22:size - 4]
    return FwRequest(bool(flags & CTRL_NOFORWARD), generation, (q0 >> 16) & 0x3F, tl, tcode,
                     (q1 >> 16) & 0x3F, address, data, length, block)


# --- FPGA -> host -------------------------------------------------------------------------

def encode_response(request: FwRequest, node: int, *, data: int | None = None,
                    block: bytes | None = None, bus_generation: int = 0, crc: bool = False,
                    extra_flags: int | None = None, num_packet_error: int = 0,
                    fpga_recv_ticks: int = 0, fpga_total_ticks: int = 0,
                    q2: int = 0) -> bytes:
    """The reply to ``request`` from ``node``: a quadlet response (``data``) or a block
    response (``block``), addressed back to the requester, then the 8 extra bytes.

    ``crc`` False sends zero CRCs as the firmware does; the extra flags echo NOFORWARD
    unless given; ``q2`` is the third header quadlet (the hub's query answer: 0x1000).
    """
    dest = (LOCAL_BUS << 6 | request.src_node) << 16
    src = (LOCAL_BUS << 6 | (node & 0x3F)) << 16
    if extra_flags is None:
        extra_flags = EXTRA_NOFORWARD if request.no_forward else 0
    extra = _EXTRA.pack(extra_flags, bus_generation & 0xFF, 0, num_packet_error & 0xFF,
                        fpga_recv_ticks & 0xFFFF, fpga_total_ticks & 0xFFFF)
    if block is None:
        if data is None:
            raise ValueError("a response needs data (quadlet) or block")
        header = _HEADER4.pack(dest | request.tl << 10 | QRESPONSE << 4, src, q2, data)
        return header + _Q.pack(crc32_1394(header) if crc else 0) + extra
    header = _HEADER4.pack(dest | request.tl << 10 | BRESPONSE << 4, src, q2, len(block) << 16)
    return (header + _Q.pack(crc32_1394(header) if crc else 0) + block
            + _Q.pack(crc32_1394(block) if crc else 0) + extra)


def decode_response(packet: bytes | bytearray, *, strict: bool = False) -> FwResponse:
    """Host side: a quadlet or block response with its extra bytes."""
    packet = _check_bytes(packet)
    size = len(packet)
    if size < 28:
        raise PacketError("bad_length", f"{size} bytes; the shortest response is 28")
    q0, q1, q2, q3 = _HEADER4.unpack_from(packet, 0)
    tcode, tl = (q0 >> 4) & 0xF, (q0 >> 10) & TL_MASK
    if q0 >> 22 != LOCAL_BUS or q1 >> 22 != LOCAL_BUS:
        raise PacketError("bad_header", f"bus IDs {q0 >> 22:#x}/{q1 >> 22:#x}")
    data = block = None
    if tcode == QRESPONSE:
        if size != 28:
            raise PacketError("bad_length", f"{size}-byte quadlet response (28 expected)")
        if not _crc_ok(packet, 0, 16, strict):
            raise PacketError("bad_header_crc", "quadlet response header CRC mismatch")
        data = q3
    elif tcode == BRESPONSE:
        length = q3 >> 16
        if size != 32 + length:
            raise PacketError("bad_data_length", f"{size}-byte block response announcing "
                                                 f"{length} data bytes")
        if not _crc_ok(packet, 0, 16, strict):
            raise PacketError("bad_header_crc", "block response header CRC mismatch")
        if not _crc_ok(packet, 20, 20 + length, strict):
            raise PacketError("bad_data_crc", "block response data CRC mismatch")
        block = packet[20:20 + length]
    else:
        raise PacketError("unknown_tcode", f"tcode {tcode} ({TCODE_NAMES.get(tcode, '?')}) "
                                           f"in a response")
    # q2 is 0 in most responses; the hub's answer to a broadcast query carries 0x1000 (the
    # hub memory address, EthernetIO.v Write_Reply_Addr): not checked, as by the library.
    flags, generation, invalid, errors, recv_t, total_t = _EXTRA.unpack_from(packet, size - 8)
    return FwResponse(tl, tcode, (q1 >> 16) & 0x3F, (q1 >> 12) & 0xF, data, block, flags,
                      generation, invalid, errors, recv_t, total_t)
