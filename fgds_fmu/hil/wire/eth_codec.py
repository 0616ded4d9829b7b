"""Codec of the real-time packets of one QLA board (``interfaces/qla_ethernet.md``).

The register bit fields, quadlet indices, packet offsets and constants are loaded from
``interfaces/qla_ethernet.json`` (:class:`EthLayout`); the framing logic is code, and the
loader checks that the file describes the framing this code implements. The layouts are
the firmware Rev 8/9 ones of the dVRK (jhu-cisst/mechatronics-software ``lib/AmpIO.h``,
``AmpIO::InitWriteBuffer``; ``docs/dvrk_protocol.md``):

* host -> FPGA: 2-byte control word + 1394 request: block read request (22 B), quadlet
  write (22 B), real-time block write of 6 quadlets (50 B);
* FPGA -> host: block read response = 20 B header + 32 quadlets + data CRC + 8 extra
  bytes (160 B); :meth:`QlaEthCodec.pack_realtime_read` and ``unpack_realtime_read``
  handle the 32 quadlets alone, for the generic framing of :mod:`.fw_packet`.

Requests carry NOFORWARD by default, as the host library sends them on an Ethernet-only
network. Zero response CRCs, as the firmware sends them, pass the host-side decoder unless
``strict``; non-zero ones are checked. The bus generation is adopted, not checked.

Decoders raise :class:`PacketError` (a ``ValueError``) for every malformed packet of any
size and content, and ``TypeError`` only when not given bytes or bytearray.
"""
from __future__ import annotations

import json
import operator
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Sequence, Union

from .. import INTERFACES_DIR
from .crc import crc32_1394

DEFAULT_LAYOUT = INTERFACES_DIR / "qla_ethernet.json"
NUM_CHANNELS = 4
QUADLET = 4
_U32 = struct.Struct(">I")
_EXTRA = struct.Struct(">BBBBHH")   # checked against extra_data in the JSON at load


class PacketError(ValueError):
    """A received UDP payload that is not a valid packet of this protocol for this board."""

    REASONS = frozenset({
        "bad_length",       # size matches no packet of this direction
        "bad_header_crc",   # 1394 header CRC-32 mismatch
        "bad_data_crc",     # 1394 data CRC-32 mismatch
        "bad_control",      # control word: reserved flag set or foreign bus generation
        "bad_header",       # fixed 1394 header field (bus, source, rt, pri, ext tcode, ...) wrong
        "unknown_tcode",    # transaction code not expected for this size / direction
        "wrong_node",       # addressed to (or sent by) another node
        "bad_address",      # address not supported by this protocol
        "bad_data_length",  # 1394 data length field disagrees with the packet
        "bad_rcode",        # response code is not "complete"
        "bad_extra",        # extra bytes: reserved flag set or foreign bus generation
        "wrong_board",      # board ID inside the data is not this board
        "bad_field",        # reserved data bits set or an invalid field value
    })

    def __init__(self, reason: str, detail: str) -> None:
        if reason not in self.REASONS:
            raise ValueError(f"unknown PacketError reason {reason!r}")
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


# --- layout ------------------------------------------------------------------------------

@dataclass(frozen=True)
class BitField:
    name: str
    high: int
    low: int
    meaning: str
    mask: int                     #: right-aligned, (1 << (high - low + 1)) - 1


@dataclass(frozen=True)
class Register:
    """A register (or header word) with named bit fields; unnamed bits are reserved."""

    name: str
    width: int
    strict: bool                  #: reserved bits must be 0 on receive
    meaning: str
    fields: dict[str, BitField]
    reserved_mask: int            #: bits of no field

    def get(self, value: int, field: str) -> int:
        f = self.fields[field]
        return (value >> f.low) & f.mask

    def unpack(self, value: int) -> dict[str, int]:
        return {name: (value >> f.low) & f.mask for name, f in self.fields.items()}

    def pack(self, **values: int) -> int:
        """Build a register value; fields not given are 0."""
        word = 0
        for name, value in values.items():
            f = self.fields.get(name)
            if f is None:
                raise ValueError(f"{self.name} has no field {name!r}; "
                                 f"fields: {sorted(self.fields)}")
            value = operator.index(value)
            if not 0 <= value <= f.mask:
                raise ValueError(f"{self.name}.{name} = {value} outside 0..{f.mask}")
            word |= value << f.low
        return word


class PacketPart(NamedTuple):
    offset: int
    size: int

    @property
    def end(self) -> int:
        return self.offset + self.size


def _require(condition: bool, where: str, message: str) -> None:
    if not condition:
        raise ValueError(f"qla_ethernet.json: {where}: {message}")


def _parse_register(name: str, obj: Any) -> Register:
    _require(isinstance(obj, dict) and {"width", "strict", "meaning", "fields"} <= obj.keys(),
             f"registers.{name}", "needs width, strict, meaning and fields")
    width = obj["width"]
    _require(width in (8, 16, 32), f"registers.{name}", f"width {width!r} is not 8, 16 or 32")
    fields: dict[str, BitField] = {}
    used = 0
    for entry in obj["fields"]:
        high, low = entry["bits"]
        _require(isinstance(high, int) and isinstance(low, int) and width > high >= low >= 0,
                 f"registers.{name}.{entry.get('name')}", f"bad bit range {entry['bits']}")
        field = BitField(entry["name"], high, low, entry["meaning"], (1 << (high - low + 1)) - 1)
        _require(not used & (field.mask << low), f"registers.{name}.{field.name}",
                 "overlaps another field")
        _require(field.name not in fields, f"registers.{name}.{field.name}", "duplicate field")
        used |= field.mask << low
        fields[field.name] = field
    return Register(name, width, bool(obj["strict"]), obj["meaning"], fields,
                    ((1 << width) - 1) & ~used)


# Order of the real-time read quadlets in RealtimeRead; the JSON says where each one is.
_READ_SCALARS = ("TIMESTAMP", "STATUS", "DIGIO", "TEMP")
_READ_PER_CHANNEL = ("ADC", "ENC_POSITION", "ENC_PERIOD", "QTR1", "QTR5", "RUN_COUNTER",
                     "MOTOR_STATUS")


def _block_index(obj: Any, where: str, scalars: tuple[str, ...],
                 per_channel: tuple[str, ...]) -> dict[tuple[str, int], int]:
    """Map (name, channel or 0) -> quadlet index, checking the block is exactly covered."""
    num = obj["num_quadlets"]
    index: dict[tuple[str, int], int] = {}
    for entry in obj["quadlets"]:
        key = (entry["name"], entry.get("channel", 0))
        _require(key not in index, where, f"duplicate quadlet {key}")
        index[key] = entry["index"]
    expected = {(n, 0) for n in scalars} | {(n, c) for n in per_channel
                                            for c in range(1, NUM_CHANNELS + 1)}
    _require(set(index) == expected, where, f"quadlets must be exactly {sorted(expected)}")
    _require(sorted(index.values()) == list(range(num)), where,
             f"indices must cover 0..{num - 1} once")
    return index


class EthLayout:
    """``qla_ethernet.json`` parsed and checked."""

    def __init__(self, doc: dict[str, Any]) -> None:
        self.default_port: int = doc["udp"]["default_port"]
        fw = doc["firewire"]
        self.tcodes: dict[str, int] = dict(fw["tcodes"])
        self.local_bus: int = fw["local_bus"]
        self.host_node: int = fw["host_node"]
        self.broadcast_node: int = fw["broadcast_node"]
        self.tl_bits: int = fw["tl_bits"]
        self.rcode_complete: int = fw["rcode_complete"]
        self.registers = {name: _parse_register(name, obj)
                          for name, obj in doc["registers"].items()}
        self.packets: dict[str, dict[str, PacketPart]] = {}
        self.packet_sizes: dict[str, int] = {}
        self.crc_ranges: dict[str, dict[str, tuple[int, int]]] = {}
        for name, packet in doc["packets"].items():
            parts, crcs, offset = {}, {}, 0
            for part in packet["layout"]:
                _require(part["offset"] == offset, f"packets.{name}.{part['name']}",
                         f"offset {part['offset']} should be {offset} (parts are contiguous)")
                parts[part["name"]] = PacketPart(part["offset"], part["size"])
                if "crc_over" in part:
                    start, end = part["crc_over"]
                    _require(part["size"] == QUADLET and end == part["offset"],
                             f"packets.{name}.{part['name']}", "a CRC quadlet follows its range")
                    crcs[part["name"]] = (start, end)
                offset += part["size"]
            _require(offset == packet["size_bytes"], f"packets.{name}",
                     f"parts add up to {offset} bytes, size_bytes is {packet['size_bytes']}")
            self.packets[name], self.crc_ranges[name] = parts, crcs
            self.packet_sizes[name] = offset
        read, write = doc["realtime_block_read"], doc["realtime_block_write"]
        self.read_address: int = read["address"]
        self.write_address: int = write["address"]
        self.read_quadlets: int = read["num_quadlets"]
        self.write_quadlets: int = write["num_quadlets"]
        self.read_index = _block_index(read, "realtime_block_read", _READ_SCALARS,
                                       _READ_PER_CHANNEL)
        self.write_index = _block_index(write, "realtime_block_write",
                                        ("WRITE_HEADER", "BOARD_CONTROL"), ("DAC_COMMAND",))
        #: (name, channel or 0) -> Register of each real-time read quadlet, for field access
        self.read_registers = {(q["name"], q.get("channel", 0)): self.registers[q["register"]]
                               for q in read["quadlets"]}
        #: address -> (name, channel, register) of the supported quadlet writes
        self.quadlet_writes: dict[int, tuple[str, int, Register]] = {
            q["address"]: (q["name"], q.get("channel", 0), self.registers[q["register"]])
            for q in doc["quadlet_write_addresses"]}
        extra = doc["extra_data"]
        _require([(f["offset"], f["size"]) for f in extra["fields"]]
                 == [(0, 1), (1, 1), (2, 1), (3, 1), (4, 2), (6, 2)]
                 and extra["size_bytes"] == _EXTRA.size,
                 "extra_data", "layout differs from flags, generation, 2 counters, 2 times")
        self._check_framing()

    def _check_framing(self) -> None:
        """The framing code below assumes these; fail at load, not on the first packet."""
        parts = self.packets["block_write"]
        _require(parts["DATA"].size == QUADLET * self.write_quadlets, "packets.block_write",
                 "DATA size must be num_quadlets of realtime_block_write")
        parts = self.packets["block_read_response"]
        _require(parts["DATA"].size == QUADLET * self.read_quadlets,
                 "packets.block_read_response",
                 "DATA size must be num_quadlets of realtime_block_read")
        requests = ("block_read_request", "quadlet_write", "block_write")
        _require(self.packet_sizes["block_read_request"] == self.packet_sizes["quadlet_write"]
                 and self.crc_ranges["block_read_request"]["HEADER_CRC"]
                 == self.crc_ranges["quadlet_write"]["HEADER_CRC"]
                 == self.crc_ranges["block_write"]["HEADER_CRC"], "packets",
                 "block read request and quadlet write share one size and header CRC here")
        for part in ("CONTROL_WORD", "Q0", "Q1", "Q2"):
            _require(len({self.packets[r][part] for r in requests}) == 1, "packets",
                     f"{part} must sit at the same offset in every request")
        for name in ("CONTROL_WORD", "FW_Q0", "FW_REQUEST_Q1", "FW_RESPONSE_Q1",
                     "FW_BLOCK_Q3", "EXTRA_FLAGS", "STATUS", "WRITE_HEADER", "DAC_COMMAND",
                     "BOARD_CONTROL"):
            _require(name in self.registers, "registers", f"{name} is required")

    @classmethod
    def load(cls, path: str | Path | None = None) -> "EthLayout":
        path = Path(path) if path is not None else DEFAULT_LAYOUT
        with path.open(encoding="utf-8") as stream:
            doc = json.load(stream)
        try:
            return cls(doc)
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{path.name}: malformed layout "
                             f"({type(exc).__name__}: {exc})") from exc


# --- messages ----------------------------------------------------------------------------

class RealtimeRead(NamedTuple):
    """The 32 quadlets of the Rev 8/9 real-time block read, raw; per-channel ones as 4-tuples."""

    timestamp: int
    status: int
    digio: int
    temp: int
    adc: tuple[int, int, int, int]
    enc_position: tuple[int, int, int, int]
    enc_period: tuple[int, int, int, int]
    qtr1: tuple[int, int, int, int]
    qtr5: tuple[int, int, int, int]
    run_counter: tuple[int, int, int, int]
    motor_status: tuple[int, int, int, int]


class ExtraData(NamedTuple):
    """The 8 bytes the FPGA appends to a response (EthBasePort::ProcessExtraData)."""

    flags: int
    fw_bus_generation: int
    num_state_invalid: int
    num_packet_error: int
    fpga_recv_time: int       #: 49.152 MHz ticks
    fpga_total_time: int      #: 49.152 MHz ticks


class BlockReadRequest(NamedTuple):
    tl: int
    no_forward: bool


class QuadletWrite(NamedTuple):
    tl: int
    address: int
    value: int
    no_forward: bool


class BlockWrite(NamedTuple):
    """Real-time block write: 4 DAC_COMMAND quadlets (channels 1-4) and BOARD_CONTROL."""

    tl: int
    dac: tuple[int, int, int, int]
    control: int
    no_forward: bool


class BlockReadResponse(NamedTuple):
    tl: int
    data: RealtimeRead
    extra: ExtraData


Request = Union[BlockReadRequest, QuadletWrite, BlockWrite]


def _u32(packet: bytes, part: PacketPart) -> int:
    return int.from_bytes(packet[part.offset:part.end], "big")


class QlaEthCodec:
    """Encoder/decoder of the UDP packets exchanged with one QLA board.

    ``node`` is the board's 1394 node number (default: the board ID; a real chain numbers
    its nodes at bus enumeration). ``bus_generation`` is the FireWire bus generation both
    sides expect; with Ethernet only it never changes.
    """

    def __init__(self, board_id: int, *, node: int | None = None, bus_generation: int = 0,
                 layout: EthLayout | None = None) -> None:
        self.layout = layout if layout is not None else EthLayout.load()
        lay = self.layout
        self.board_id = operator.index(board_id)
        if not 0 <= self.board_id <= 0xF:
            raise ValueError(f"board_id must be 0..15, got {self.board_id}")
        self.node = self.board_id if node is None else operator.index(node)
        if not 0 <= self.node < lay.broadcast_node:
            raise ValueError(f"node must be 0..{lay.broadcast_node - 1}, got {self.node}")
        self.bus_generation = operator.index(bus_generation)
        if not 0 <= self.bus_generation <= 0xFF:
            raise ValueError(f"bus_generation must be 0..255, got {bus_generation}")
        reg = lay.registers
        self._control, self._q0 = reg["CONTROL_WORD"], reg["FW_Q0"]
        self._rq1, self._sq1 = reg["FW_REQUEST_Q1"], reg["FW_RESPONSE_Q1"]
        self._q3, self._status = reg["FW_BLOCK_Q3"], reg["STATUS"]
        self._dac, self._board = reg["DAC_COMMAND"], reg["BOARD_CONTROL"]
        self._header, self._extra_flags = reg["WRITE_HEADER"], reg["EXTRA_FLAGS"]
        self._tl_mask = (1 << lay.tl_bits) - 1
        self._tcode_names = {v: k for k, v in lay.tcodes.items()}
        self._read_bytes = QUADLET * lay.read_quadlets
        self._write_bytes = QUADLET * lay.write_quadlets
        self._request_size = lay.packet_sizes["block_read_request"]
        self._write_size = lay.packet_sizes["block_write"]
        self._response_size = lay.packet_sizes["block_read_response"]
        self._read_struct = struct.Struct(f">{lay.read_quadlets}I")
        self._write_struct = struct.Struct(f">{lay.write_quadlets}I")
        ri = lay.read_index
        self._read_order = (tuple(ri[(n, 0)] for n in _READ_SCALARS),
                            tuple(tuple(ri[(n, c)] for c in range(1, NUM_CHANNELS + 1))
                                  for n in _READ_PER_CHANNEL))
        self._natural_read_order = (
            self._read_order[0] == tuple(range(len(_READ_SCALARS)))
            and [i for group in self._read_order[1] for i in group]
            == list(range(len(_READ_SCALARS), lay.read_quadlets)))
        wi = lay.write_index
        self._write_header_index = wi[("WRITE_HEADER", 0)]
        self._write_control_index = wi[("BOARD_CONTROL", 0)]
        self._write_dac_index = tuple(wi[("DAC_COMMAND", c)] for c in range(1, NUM_CHANNELS + 1))
        self._write_header_value = self._header.pack(BOARD_ID=self.board_id,
                                                     NUM_QUADLETS=lay.write_quadlets)
        # pack_write_block's fast check: a word passes every check of the checked path
        # (an int of the register's width, no reserved bit of a strict register, control
        # mode 0 or 1) exactly when it is a plain int with none of these bits set; ORed
        # over the DAC words, one test covers all four (a negative int sets them all).
        mode = self._dac.fields["CONTROL_MODE"]
        self._write_dac_bad = (-1 << self._dac.width
                               | (self._dac.reserved_mask if self._dac.strict else 0)
                               | (mode.mask & ~1) << mode.low)
        self._write_control_bad = (-1 << self._board.width
                                   | (self._board.reserved_mask if self._board.strict else 0))
        self._write_natural_order = (self._write_header_index == 0
                                     and self._write_dac_index == tuple(range(1, NUM_CHANNELS + 1))
                                     and self._write_control_index == NUM_CHANNELS + 1
                                     and lay.write_quadlets == NUM_CHANNELS + 2)
        # The header words that do not change from packet to packet, packed once (the
        # generic, checked Register.pack costs µs per call, several calls per packet).
        self._tl_shift = self._q0.fields["TL"].low
        self._request_q0_base = {tcode: self._q0.pack(DEST_BUS=lay.local_bus, DEST_NODE=self.node, TL=0,
                                                      TCODE=lay.tcodes[tcode])
                                 for tcode in ("BREAD", "QWRITE", "BWRITE")}
        self._response_q0_base = self._q0.pack(DEST_BUS=lay.local_bus, DEST_NODE=lay.host_node, TL=0,
                                               TCODE=lay.tcodes["BRESPONSE"])
        self._request_q1_bytes = _U32.pack(self._rq1.pack(SRC_BUS=lay.local_bus, SRC_NODE=lay.host_node))
        self._read_request_tail = _U32.pack(lay.read_address) + _U32.pack(self._q3.pack(DATA_LENGTH=self._read_bytes))
        self._write_tail = _U32.pack(lay.write_address) + _U32.pack(self._q3.pack(DATA_LENGTH=self._write_bytes))
        self._response_q1_to_q3 = (_U32.pack(self._sq1.pack(SRC_BUS=lay.local_bus, SRC_NODE=self.node,
                                                            RCODE=lay.rcode_complete))
                                   + _U32.pack(0) + _U32.pack(self._q3.pack(DATA_LENGTH=self._read_bytes)))
        self._control_bytes = {flag: self._control.pack(NO_FORWARD=flag, FW_BUS_GENERATION=self.bus_generation)
                               .to_bytes(2, "big") for flag in (False, True)}

    # --- helpers -----------------------------------------------------------------------
    def _request_q0(self, tl: int, tcode: str) -> bytes:
        return _U32.pack(self._request_q0_base[tcode] | self._check_tl(tl) << self._tl_shift)

    def _control_word(self, no_forward: bool) -> bytes:
        return self._control_bytes[bool(no_forward)]

    def _check_tl(self, tl: int) -> int:
        tl = operator.index(tl)
        if not 0 <= tl <= self._tl_mask:
            raise ValueError(f"transaction label must be 0..{self._tl_mask}, got {tl}")
        return tl

    @staticmethod
    def _checked_value(register: Register, value: int, what: str) -> int:
        value = operator.index(value)
        if not 0 <= value < 1 << register.width:
            raise ValueError(f"{what} = {value} is not a {register.width}-bit value")
        if register.strict and value & register.reserved_mask:
            raise ValueError(f"{what} = {value:#010x} sets reserved bits "
                             f"{value & register.reserved_mask:#x} of {register.name}")
        return value

    def _check_mode(self, dac_quadlet: int, what: str) -> None:
        mode = self._dac.get(dac_quadlet, "CONTROL_MODE")
        if mode > 1:
            raise ValueError(f"{what}: control mode {mode} is neither current (0) nor voltage (1)")

    # --- encode ------------------------------------------------------------------------
    def encode_block_read_request(self, tl: int, *, no_forward: bool = True) -> bytes:
        """Request the 32-quadlet real-time block (address 0, 128 bytes)."""
        header = self._request_q0(tl, "BREAD") + self._request_q1_bytes + self._read_request_tail
        return self._control_word(no_forward) + header + _U32.pack(crc32_1394(header))

    def encode_quadlet_write(self, tl: int, address: int, value: int, *,
                             no_forward: bool = True) -> bytes:
        """Write one supported register (see ``quadlet_write_addresses`` in the JSON)."""
        address = operator.index(address)
        target = self.layout.quadlet_writes.get(address)
        if target is None:
            raise ValueError(f"quadlet write to unsupported address {address:#06x}; supported: "
                             f"{sorted(self.layout.quadlet_writes)}")
        value = self._checked_value(target[2], value, f"quadlet write {target[0]}")
        header = self._request_q0(tl, "QWRITE") + self._request_q1_bytes + _U32.pack(address) + _U32.pack(value)
        return self._control_word(no_forward) + header + _U32.pack(crc32_1394(header))

    def encode_block_write(self, tl: int, dac: Sequence[int], control: int, *,
                           no_forward: bool = True) -> bytes:
        """Real-time block write: ``dac`` = 4 DAC_COMMAND quadlets, ``control`` = BOARD_CONTROL."""
        data = self.pack_write_block(dac, control)
        header = self._request_q0(tl, "BWRITE") + self._request_q1_bytes + self._write_tail
        return (self._control_word(no_forward) + header + _U32.pack(crc32_1394(header))
                + data + _U32.pack(crc32_1394(data)))

    def pack_realtime_read(self, data: RealtimeRead) -> bytes:
        """The 32 real-time quadlets (128 bytes), as a block response carries them."""
        if self._natural_read_order:
            # The Rev 8/9 layout is RealtimeRead's own order: pack it as it is.
            try:
                return self._read_struct.pack(data[0], data[1], data[2], data[3], *data[4],
                                              *data[5], *data[6], *data[7], *data[8],
                                              *data[9], *data[10])
            except struct.error as exc:
                raise ValueError(f"real-time read value out of range: {exc}") from None
        quadlets = [0] * self.layout.read_quadlets
        scalars, per_channel = self._read_order
        fields: tuple[Any, ...] = data      # the scalar quadlets, then the per-channel 4-tuples
        for index, value in zip(scalars, fields[:len(scalars)]):
            quadlets[index] = value
        for indices, values in zip(per_channel, fields[len(scalars):]):
            if len(values) != NUM_CHANNELS:
                raise ValueError(f"per-channel quadlets need {NUM_CHANNELS} values, got {values!r}")
            for index, value in zip(indices, values):
                quadlets[index] = value
        try:
            return self._read_struct.pack(*quadlets)
        except struct.error as exc:
            raise ValueError(f"real-time read value out of range: {exc}") from None

    def unpack_realtime_read(self, block: bytes) -> RealtimeRead:
        """Inverse of :meth:`pack_realtime_read`; PacketError on a wrong size or board."""
        if len(block) != self._read_bytes:
            raise PacketError("bad_data_length", f"real-time block of {len(block)} bytes, "
                                                 f"expected {self._read_bytes}")
        quadlets = self._read_struct.unpack(block)
        scalars, per_channel = self._read_order
        data = RealtimeRead(*(quadlets[i] for i in scalars),
                            *(tuple(quadlets[i] for i in indices) for indices in per_channel))
        if self._status.get(data.status, "BOARD_ID") != self.board_id:
            raise PacketError("wrong_board", f"STATUS of board "
                                             f"{self._status.get(data.status, 'BOARD_ID')}")
        return data

    @property
    def natural_read_order(self) -> bool:
        """True if the layout's real-time read is in :class:`RealtimeRead`'s own order (the
        Rev 8/9 block: scalars, then each per-channel group channel by channel)."""
        return self._natural_read_order

    @property
    def write_block_bytes(self) -> int:
        return self._write_bytes

    def pack_write_block(self, dac: Sequence[int], control: int) -> bytes:
        """The 6-quadlet real-time write block (header, 4 DAC quadlets, control)."""
        if len(dac) != NUM_CHANNELS:
            raise ValueError(f"dac needs {NUM_CHANNELS} quadlets, got {len(dac)}")
        if self._write_natural_order:
            # Once per control period: words that pass every check are packed at once;
            # anything else takes the checked path, which raises what is wrong.
            d0, d1, d2, d3 = dac
            if (type(d0) is int and type(d1) is int and type(d2) is int and type(d3) is int
                    and type(control) is int and not (d0 | d1 | d2 | d3) & self._write_dac_bad
                    and not control & self._write_control_bad):
                return self._write_struct.pack(self._write_header_value, d0, d1, d2, d3,
                                               control)
        return self._pack_write_block_checked(dac, control)

    def _pack_write_block_checked(self, dac: Sequence[int], control: int) -> bytes:
        quadlets = [0] * self.layout.write_quadlets
        quadlets[self._write_header_index] = self._write_header_value
        for channel, (index, word) in enumerate(zip(self._write_dac_index, dac), start=1):
            what = f"DAC_COMMAND channel {channel}"
            quadlets[index] = self._checked_value(self._dac, word, what)
            self._check_mode(quadlets[index], what)
        quadlets[self._write_control_index] = self._checked_value(self._board, control,
                                                                  "BOARD_CONTROL")
        return self._write_struct.pack(*quadlets)

    def unpack_write_block(self, block: bytes, tl: int = 0,
                           no_forward: bool = False) -> BlockWrite:
        """Validate and decode a 6-quadlet real-time write block of this board."""
        if len(block) != self._write_bytes:
            raise PacketError("bad_data_length", f"write block of {len(block)} bytes, "
                                                 f"expected {self._write_bytes}")
        return self._decode_write_block(b"\0" * self.layout.packets["block_write"]["DATA"].offset
                                        + block, tl, no_forward)

    def encode_block_read_response(self, tl: int, data: RealtimeRead, extra: ExtraData) -> bytes:
        """FPGA side: the response to a block read request with transaction label ``tl``."""
        payload = self.pack_realtime_read(data)
        try:
            trailer = _EXTRA.pack(*extra)
        except struct.error as exc:
            raise ValueError(f"block read response value out of range: {exc}") from None
        header = _U32.pack(self._response_q0_base | self._check_tl(tl) << self._tl_shift) + self._response_q1_to_q3
        return (header + _U32.pack(crc32_1394(header)) + payload
                + _U32.pack(crc32_1394(payload)) + trailer)

    # --- decode ------------------------------------------------------------------------
    @staticmethod
    def _check_bytes(packet: object) -> None:
        if not isinstance(packet, (bytes, bytearray)):
            raise TypeError(f"packet must be bytes or bytearray, not {type(packet).__name__}")

    def _check_crcs(self, packet: bytes, kind: str, strict: bool = True) -> None:
        parts = self.layout.packets[kind]
        for name, (start, end) in self.layout.crc_ranges[kind].items():
            stored = _u32(packet, parts[name])
            if stored == 0 and not strict:
                continue               # real firmware sends zero CRCs (EthernetIO.v)
            if crc32_1394(packet[start:end]) != stored:
                reason = "bad_header_crc" if name == "HEADER_CRC" else "bad_data_crc"
                raise PacketError(reason, f"{kind} {name} mismatch")

    @staticmethod
    def _check_strict(register: Register, value: int, where: str) -> None:
        if register.strict and value & register.reserved_mask:
            raise PacketError("bad_field", f"{where} sets reserved bits "
                                           f"{value & register.reserved_mask:#x}")

    def decode_request(self, packet: bytes | bytearray) -> Request:
        """FPGA side: validate and decode a block read request, quadlet write or block write."""
        self._check_bytes(packet)
        packet = bytes(packet)
        lay = self.layout
        if len(packet) == self._request_size:
            # Quadlet write and block read request have the same size; the header CRC is
            # at the same place in both, so it can be checked before the tcode is known.
            self._check_crcs(packet, "block_read_request")
        elif len(packet) == self._write_size:
            self._check_crcs(packet, "block_write")
        else:
            raise PacketError("bad_length", f"{len(packet)} bytes; requests are "
                                            f"{self._request_size} or {self._write_size}")
        parts = lay.packets["block_read_request"]
        control = int.from_bytes(packet[:2], "big")
        if control & self._control.reserved_mask:
            raise PacketError("bad_control", f"reserved control flags {control >> 8:#04x}")
        if self._control.get(control, "FW_BUS_GENERATION") != self.bus_generation:
            raise PacketError("bad_control", f"bus generation {control & 0xFF}, "
                                             f"expected {self.bus_generation}")
        no_forward = self._control.get(control, "NO_FORWARD") == 1
        q0 = self._q0.unpack(_u32(packet, parts["Q0"]))
        tcode = q0["TCODE"]
        expected = ("BREAD", "QWRITE") if len(packet) == self._request_size else ("BWRITE",)
        if tcode not in [lay.tcodes[name] for name in expected]:
            raise PacketError("unknown_tcode", f"tcode {tcode} "
                                               f"({self._tcode_names.get(tcode, '?')}) in a "
                                               f"{len(packet)}-byte request")
        if q0["DEST_NODE"] != self.node:
            raise PacketError("wrong_node", f"addressed to node {q0['DEST_NODE']}, "
                                            f"this is node {self.node}")
        if q0["DEST_BUS"] != lay.local_bus or q0["RT"] or q0["PRI"]:
            raise PacketError("bad_header", f"q0 fields {q0}")
        q1 = self._rq1.unpack(_u32(packet, parts["Q1"]))
        if (q1["SRC_BUS"] != lay.local_bus or q1["SRC_NODE"] != lay.host_node
                or q1["DEST_OFFSET_HI"]):
            raise PacketError("bad_header", f"q1 fields {q1}")
        address = _u32(packet, parts["Q2"])
        tl = q0["TL"]
        if tcode == lay.tcodes["QWRITE"]:
            target = lay.quadlet_writes.get(address)
            if target is None:
                raise PacketError("bad_address", f"quadlet write to {address:#x}")
            value = _u32(packet, lay.packets["quadlet_write"]["DATA"])
            self._check_strict(target[2], value, f"quadlet write {target[0]}")
            return QuadletWrite(tl, address, value, no_forward)
        kind = "block_read_request" if tcode == lay.tcodes["BREAD"] else "block_write"
        wanted = lay.read_address if kind == "block_read_request" else lay.write_address
        if address != wanted:
            raise PacketError("bad_address", f"{kind} of address {address:#x}, "
                                             f"only {wanted:#x} is supported")
        q3 = self._q3.unpack(_u32(packet, lay.packets[kind]["Q3"]))
        length = self._read_bytes if kind == "block_read_request" else self._write_bytes
        if q3["DATA_LENGTH"] != length:
            raise PacketError("bad_data_length", f"{kind} of {q3['DATA_LENGTH']} bytes, "
                                                 f"expected {length}")
        if q3["EXT_TCODE"]:
            raise PacketError("bad_header", f"extended tcode {q3['EXT_TCODE']:#x}")
        if kind == "block_read_request":
            return BlockReadRequest(tl, no_forward)
        return self._decode_write_block(packet, tl, no_forward)

    def _decode_write_block(self, packet: bytes, tl: int, no_forward: bool) -> BlockWrite:
        part = self.layout.packets["block_write"]["DATA"]
        quadlets = self._write_struct.unpack(packet[part.offset:part.end])
        header = quadlets[self._write_header_index]
        self._check_strict(self._header, header, "WRITE_HEADER")
        if self._header.get(header, "BOARD_ID") != self.board_id:
            raise PacketError("wrong_board", f"block write for board "
                                             f"{self._header.get(header, 'BOARD_ID')}")
        if self._header.get(header, "NUM_QUADLETS") != self.layout.write_quadlets:
            raise PacketError("bad_field", f"WRITE_HEADER announces "
                                           f"{self._header.get(header, 'NUM_QUADLETS')} quadlets")
        dac = tuple(quadlets[i] for i in self._write_dac_index)
        for channel, word in enumerate(dac, start=1):
            self._check_strict(self._dac, word, f"DAC_COMMAND channel {channel}")
            if self._dac.get(word, "CONTROL_MODE") > 1:
                raise PacketError("bad_field", f"DAC_COMMAND channel {channel} control mode "
                                               f"{self._dac.get(word, 'CONTROL_MODE')}")
        control = quadlets[self._write_control_index]
        self._check_strict(self._board, control, "BOARD_CONTROL")
        return BlockWrite(tl, dac, control, no_forward)

    def decode_response(self, packet: bytes | bytearray, *,
                        strict: bool = False) -> BlockReadResponse:
        """Host side: validate and decode a block read response. Zero CRCs, as the real
        firmware sends them, pass unless ``strict``."""
        self._check_bytes(packet)
        packet = bytes(packet)
        lay = self.layout
        if len(packet) != self._response_size:
            raise PacketError("bad_length", f"{len(packet)} bytes; a block read response is "
                                            f"{self._response_size}")
        self._check_crcs(packet, "block_read_response", strict)
        parts = lay.packets["block_read_response"]
        q0 = self._q0.unpack(_u32(packet, parts["Q0"]))
        if q0["TCODE"] != lay.tcodes["BRESPONSE"]:
            raise PacketError("unknown_tcode", f"tcode {q0['TCODE']} in a response")
        if q0["DEST_BUS"] != lay.local_bus or q0["DEST_NODE"] != lay.host_node \
                or q0["RT"] or q0["PRI"]:
            raise PacketError("bad_header", f"q0 fields {q0}")
        q1_value = _u32(packet, parts["Q1"])
        q1 = self._sq1.unpack(q1_value)
        if q1["SRC_NODE"] != self.node:
            raise PacketError("wrong_node", f"response from node {q1['SRC_NODE']}, "
                                            f"expected {self.node}")
        if q1["SRC_BUS"] != lay.local_bus or q1_value & self._sq1.reserved_mask \
                or _u32(packet, parts["Q2"]):
            raise PacketError("bad_header", f"q1/q2 fields {q1}")
        if q1["RCODE"] != lay.rcode_complete:
            raise PacketError("bad_rcode", f"response code {q1['RCODE']}")
        q3 = self._q3.unpack(_u32(packet, parts["Q3"]))
        if q3["DATA_LENGTH"] != self._read_bytes or q3["EXT_TCODE"]:
            raise PacketError("bad_data_length", f"response carries {q3['DATA_LENGTH']} bytes, "
                                                 f"expected {self._read_bytes}")
        extra = ExtraData(*_EXTRA.unpack(packet[parts["EXTRA"].offset:parts["EXTRA"].end]))
        if extra.flags & self._extra_flags.reserved_mask:
            raise PacketError("bad_extra", f"reserved extra flags {extra.flags:#04x}")
        # The bus generation is adopted, not checked: a host follows the FPGA's (InitNodes).
        quadlets = self._read_struct.unpack(packet[parts["DATA"].offset:parts["DATA"].end])
        scalars, per_channel = self._read_order
        data = RealtimeRead(*(quadlets[i] for i in scalars),
                            *(tuple(quadlets[i] for i in indices) for indices in per_channel))
        if self._status.get(data.status, "BOARD_ID") != self.board_id:
            raise PacketError("wrong_board", f"STATUS of board "
                                             f"{self._status.get(data.status, 'BOARD_ID')}")
        if self._status.get(data.status, "NUM_CHANNELS") != NUM_CHANNELS:
            raise PacketError("bad_field", f"STATUS reports "
                                           f"{self._status.get(data.status, 'NUM_CHANNELS')} "
                                           f"channels, a QLA has {NUM_CHANNELS}")
        return BlockReadResponse(q0["TL"], data, extra)
