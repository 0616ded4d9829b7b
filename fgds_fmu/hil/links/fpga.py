"""The emulated FPGA side of a dVRK controller box: several FPGA/QLA boards on one UDP link.

It answers what the real dVRK host library (jhu-cisst/mechatronics-software, ``lib/``)
sends, the way the public firmware (jhu-cisst/mechatronics-firmware, ``FPGA1394_QLA/
Verilog/``) answers it; ``docs/dvrk_protocol.md`` lists every register and each deviation.

* **Addressing** (``EthernetIO.v``: ``expected_node_id``, ``isLocal``): with the NOFORWARD
  control flag and firmware Rev 9 a request addresses the board whose *board ID* is its
  destination node (Ethernet-only network, FPGA V3); otherwise the board whose *FireWire
  node number* it is (Ethernet/FireWire bridge, Rev 8; nodes are numbered by board ID
  order). Node 0x3F is every board for writes, and the hub board alone for reads. A
  datagram that reached one board's own IP address (``via``, set by
  :class:`.fpga_udp.FpgaUdpTransport`) is seen by that board only, as on the wire.
* **Registers**: quadlet read of every board and channel register the host reads (STATUS,
  watchdog, HARDWARE_VERSION "QLA1", FIRMWARE_VERSION, temperatures, DOUT, DIGIN,
  IP_ADDR, ETH_STATUS of an FPGA V3, GIT_DESC, Dallas status, ADC, DAC, preload,
  encoder, period, QTR, running counter, motor config and status, hub registers); the
  rest reads 0. Quadlet writes: STATUS (power, relay, per-axis amp enable
  ``(mask << 8) | state``, resets), watchdog, DOUT, IP_ADDR (firmware Rev 9 adds the board
  ID to the last byte), per-axis DAC_CTRL (enable bits 29/28, setpoint with VALID),
  encoder preload, motor config, DOUT control; every write refreshes the board's watchdog.
* **Block transfers**: the 32-quadlet real-time read at 0; the real-time write at 0, to
  one board or to node 0x3F as every board's 6-quadlet block back to back
  (``BasePort::WriteAllBoardsBroadcast``); the broadcast query (quadlet write of
  ``seq << 16 | board mask`` to 0x1800), after which every board in the mask samples and
  the hub board answers at once with the hub memory (Rev 9 Ethernet-only, ``bcResp``) or
  keeps it for a block read of 0x1000 (bridge).
* **Labels and CRCs**: transaction labels are echoed, never ranked (the firmware has no
  notion of order). Responses carry zero CRCs as the firmware's do, unless ``crc=True``.
  Request CRCs are checked (the firmware does not): every host computes them, so a
  mismatch can only be corruption, which the fault-injection tests rely on.

Everything malformed is counted by reason and never applied (:class:`.link.LinkCounters`).
"""
from __future__ import annotations

import collections
import struct
from typing import Iterable, NamedTuple, cast

from ..wire import fw_packet as fw
from ..wire.eth_codec import PacketError, QlaEthCodec
from .eth_links import _Registers, realtime_read
from ..io_config import ENCODER_MIDRANGE, SYSCLK_HZ
from .base import (
    CHANNELS,
    AxisRequest,
    BoardRequest,
    LinkCounters,
    PreloadRequest,
    ReadRequest,
    Request,
)

# --- identification registers, as the host library checks them (BasePort.h, BoardIO.h) --
QLA1 = 0x514C4131                  #: HARDWARE_VERSION "QLA1"
IP_UNASSIGNED = 0xFFFFFFFF         #: IP_ADDR after power-up (EthernetIO.v)
#: ETH_STATUS of an FPGA V3 (bits 31:30 = 01) with the UDP bit, both clocks good, PS
#: Ethernet enabled and port 1 initialised, linked at 1000 Mbps (FpgaIO.h, EthStatus bits)
ETH_STATUS_V3 = 0x40000000 | 0x00800000 | 0x00200000 | 0x00100000 | 0x00010000 | 0xB0
#: ETH_STATUS of an FPGA V2 Ethernet hub (bit 31), initialised, UDP mode, link on (FpgaIO.h)
ETH_STATUS_V2 = 0x80000000 | 0x20000000 | 0x00100000 | 0x00080000
#: HUB registers and memory (HubReg.v): query/sequence at 0x1800, memory at 0x1000
HUB_QUERY_ADDRESS = 0x1800
HUB_MEMORY_ADDRESS = 0x1000
#: the hub response's timing quadlet counts in 125 MHz ticks (EthBasePort.cpp)
HUB_CLOCK_HZ = 125e6
FIRMWARE_VERSIONS = (8, 9)
#: QLA temperature register: two 8-bit sensors in 0.5 °C (AmpIO::GetAmpTemperature)
_TEMPERATURE_C = 32.0

# Board register offsets (channel 0) and channel offsets (BoardIO.h, AmpIO.h, Constants.v).
REG_STATUS, REG_PHY_REQ, REG_PHY_RESP, REG_WATCHDOG, REG_HW_VERSION, REG_TEMP = 0, 1, 2, 3, 4, 5
REG_DOUT, REG_FW_VERSION, REG_PROM_STATUS, REG_PROM_RESULT, REG_DIGIN = 6, 7, 8, 9, 10
REG_IP_ADDR, REG_ETH_STATUS, REG_DALLAS, REG_IOEXP, REG_GIT_DESC = 11, 12, 13, 14, 15
CH_ADC, CH_DAC, CH_PRELOAD, CH_ENC_POS, CH_ENC_PERIOD, CH_QTR1 = 0, 1, 4, 5, 6, 7
CH_DOUT_CTRL, CH_QTR5, CH_RUN, CH_MOTOR_CONFIG, CH_MOTOR_STATUS = 8, 9, 10, 11, 12

_U32 = struct.Struct(">I")
_RT_READ_QUADLETS = 32


class _HubTask(NamedTuple):
    """A broadcast-query step: a board samples for the hub, or the hub answers."""

    kind: str                          #: "sample" or "hub_response"
    request: fw.FwRequest


class _BoardRegs:
    """What the FPGA stores itself, per board, beside the amplifier core's state."""

    def __init__(self, board_id: int, node: int) -> None:
        self.board_id = board_id
        self.node = node
        self.ip = IP_UNASSIGNED
        self.dout = 0
        self.watchdog_led = 0
        self.preload = {ch: ENCODER_MIDRANGE for ch in CHANNELS}
        self.dout_ctrl = {ch: 0 for ch in CHANNELS}
        # Power-up motor configuration: amp enable delay 120 ticks (bits 23:16) and the
        # voltage-mode current limit 0x0418 (~200 mA, bits 15:0) (MotorChannelQLA.v).
        self.motor_config = {ch: 120 << 16 | 0x0418 for ch in CHANNELS}
        self.last_read: float | None = None
        self.hub_block: bytes | None = None       # this board's last broadcast sample


class FpgaLink:
    """FPGA side of the Ethernet link for the boards ``board_ids`` of one controller box.

    ``firmware_version`` 9 (Ethernet-only network, FPGA V3) or 8 (Ethernet/FireWire
    bridge); ``hub`` the board on the host's Ethernet port (default: the lowest ID);
    ``crc`` fills in response CRCs (real firmware: zeros); ``bus_generation`` the FireWire
    bus generation reported in every response.
    """

    pushes_feedback = False

    def __init__(self, board_ids: Iterable[int], *, firmware_version: int = 9,
                 hub: int | None = None, crc: bool = False, bus_generation: int = 1,
                 git_desc: int = 0) -> None:
        ids = sorted(set(int(b) for b in board_ids))
        if not ids or not all(0 <= b <= 15 for b in ids):
            raise ValueError(f"board IDs must be 0..15, got {list(board_ids)}")
        if firmware_version not in FIRMWARE_VERSIONS:
            raise ValueError(f"firmware_version must be one of {FIRMWARE_VERSIONS}, "
                             f"got {firmware_version!r}")
        if hub is None:
            hub = ids[0]
        if hub not in ids:
            raise ValueError(f"hub board {hub} is not one of the boards {ids}")
        self.firmware_version = firmware_version
        self.hub = hub
        self.crc = bool(crc)
        self.bus_generation = int(bus_generation) & 0xFF
        self.git_desc = git_desc
        self.boards = {b: _BoardRegs(b, node) for node, b in enumerate(ids)}
        self._by_node = {r.node: b for b, r in self.boards.items()}
        self._codecs = {b: QlaEthCodec(b) for b in ids}
        self._r = _Registers(self._codecs[ids[0]].layout)
        self._channel_cache: dict = {}      # realtime_read: quadlets of channels at rest
        #: per board, the last real-time write block and the requests it gave (_rt_write)
        self._last_write: dict[int, tuple[bytes, tuple[Request, ...]]] = {}
        self._counters = LinkCounters()
        #: requests ignored as the firmware ignores them, by reason (not errors)
        self.ignored: collections.Counter = collections.Counter()
        #: what the host did, by request kind, for reports and tests
        self.seen: collections.Counter = collections.Counter()
        self.hub_sequence = 0
        self.hub_mask = 0
        self.ip_writes = 0

    @property
    def counters(self) -> LinkCounters:
        return self._counters

    # --- addressing -------------------------------------------------------------------
    def _targets(self, req: fw.FwRequest, via) -> list[int]:
        """Boards that take ``req`` as theirs (EthernetIO.v isLocal), in board-ID order."""
        reached = list(self.boards) if not isinstance(via, int) else [via]
        if req.dest_node == fw.BROADCAST_NODE:
            if req.tcode in (fw.QWRITE, fw.BWRITE):
                return [b for b in reached if b in self.boards]
            # A broadcast read is answered by the hub alone, and only with NOFORWARD.
            return [self.hub] if req.no_forward and self.hub in reached else []
        if req.no_forward and self.firmware_version >= 9:
            board = req.dest_node if req.dest_node in self.boards else None
        else:
            board = self._by_node.get(req.dest_node)
        return [board] if board is not None and board in reached else []

    # --- receive ------------------------------------------------------------------------
    def accept(self, packet) -> tuple[Request, ...] | None:
        """Requests of one received datagram for the amplifier core; None if none."""
        counters = self._counters
        req = counters.admit(fw.decode_request, packet)
        if req is None:
            return None
        if (not req.no_forward and req.bus_generation != self.bus_generation
                and self.firmware_version < 9):
            # Bridge: a request of another bus generation is not forwarded.
            self.ignored["bus_generation"] += 1
            return None
        targets = self._targets(req, getattr(packet, "via", None))
        if not targets:
            self.ignored["not_addressed"] += 1
            return None
        counters.accepted += 1
        self.seen[fw.TCODE_NAMES[req.tcode]] += 1
        out: list[Request] = []
        try:
            if req.tcode in (fw.QREAD, fw.BREAD):
                out.extend(ReadRequest(req.tl, b, req) for b in targets)
            elif req.tcode == fw.QWRITE:
                if req.address & 0xFFFF == HUB_QUERY_ADDRESS:
                    return self._query(targets, req)
                for b in targets:
                    out.extend(self._quadlet_write(b, req))
            else:
                out.extend(self._block_write(targets, req))
        except PacketError as exc:
            counters.accepted -= 1
            counters.rejected[exc.reason] += 1
            return None
        return tuple(out)

    def _query(self, targets: list[int], req: fw.FwRequest) -> tuple[Request, ...]:
        """A broadcast query (quadlet write of ``seq << 16 | board mask`` to 0x1800).

        HubReg.v: a board outside the query's mask takes no part (no sample, no write);
        every board in it samples, and the hub -- if it is in the mask itself -- answers
        once they all have."""
        value = req.data
        assert value is not None  # a quadlet write carries its value (fw.decode_request)
        mask = value & 0xFFFF
        out: list[Request] = []
        for b in targets:
            if not mask >> b & 1:
                self.ignored["query_not_in_mask"] += 1
                continue
            self.hub_sequence, self.hub_mask = value >> 16, mask
            out += (BoardRequest(board=b), ReadRequest(req.tl, b, _HubTask("sample", req)))
        if (self.hub in targets and mask >> self.hub & 1 and self.firmware_version >= 9
                and req.no_forward):
            out.append(ReadRequest(req.tl, self.hub, _HubTask("hub_response", req)))
        return tuple(out)

    def _quadlet_write(self, b: int, req: fw.FwRequest) -> list[Request]:
        regs, value, address = self.boards[b], req.data, req.address & 0xFFFF
        assert value is not None  # a quadlet write carries its value (fw.decode_request)
        refresh = BoardRequest(board=b)      # any register write refreshes the watchdog
        space, channel, offset = address >> 12, (address >> 4) & 0xFF, address & 0xF
        r = self._r
        if space != 0:
            self.ignored["write_other_space"] += 1
            return [refresh]
        if channel == 0:
            if offset == REG_STATUS:
                return self._status_write(b, value)
            if offset == REG_WATCHDOG:
                regs.watchdog_led = value >> 31
                return [BoardRequest(watchdog_ticks=value & 0xFFFF, board=b)]
            if offset == REG_DOUT:
                mask, bits = (value >> 8) & 0xF, value & 0xF
                regs.dout = (regs.dout & ~mask) | (bits & mask)
            elif offset == REG_IP_ADDR:
                self.ip_writes += 1
                regs.ip = self.assigned_ip(value, b)
            elif offset not in (REG_PHY_REQ, REG_ETH_STATUS, REG_DALLAS, REG_IOEXP,
                                REG_PROM_STATUS):
                self.ignored["write_read_only"] += 1
            return [refresh]
        if channel > len(CHANNELS):
            self.ignored["write_no_channel"] += 1
            return [refresh]
        if offset == CH_DAC:
            d = r.DAC_COMMAND
            valid, mask = value >> d.VALID[0] & 1, value >> d.ENABLE_MASK[0] & 1
            if not (valid or mask):
                return [refresh]
            return [AxisRequest(channel, value & 0xFFFF if valid else None,
                                bool(value >> d.ENABLE[0] & 1) if mask else None,
                                value >> d.CONTROL_MODE[0] & d.CONTROL_MODE[1], board=b)]
        if offset == CH_PRELOAD:
            preload = value & 0xFFFFFF
            regs.preload[channel] = preload
            return [PreloadRequest(channel, preload - ENCODER_MIDRANGE, board=b)]
        if offset == CH_DOUT_CTRL:
            regs.dout_ctrl[channel] = value
        elif offset == CH_MOTOR_CONFIG:
            # Bits 31:24 are read-only capability bits; the rest is stored (AmpIO.h MCFG_*).
            regs.motor_config[channel] = (regs.motor_config[channel] & 0xFF000000
                                          | value & 0x00FFFFFF)
        else:
            self.ignored["write_read_only"] += 1
        return [refresh]

    def _status_write(self, b: int, value: int) -> list[Request]:
        # BoardRegs-QLA.v: 19/18 power mask/value, 17/16 relay; MotorChannelQLA.v: amp
        # enable of channel c by mask bit c+7 and value bit c-1.
        power = bool(value >> 18 & 1) if value >> 19 & 1 else None
        relay = bool(value >> 16 & 1) if value >> 17 & 1 else None
        out: list[Request] = [BoardRequest(power, relay, board=b)]
        for ch in CHANNELS:
            if value >> (ch + 7) & 1:
                out.append(AxisRequest(ch, None, bool(value >> (ch - 1) & 1), board=b))
        return out

    def _block_write(self, targets: list[int], req: fw.FwRequest) -> list[Request]:
        address, block = req.address & 0xFFFF, req.block or b""
        if address != 0:
            self.ignored["block_write_other"] += 1
            return [BoardRequest(board=b) for b in targets]
        out: list[Request] = []
        if req.dest_node != fw.BROADCAST_NODE:
            return self._rt_write(targets[0], block, req)
        # Every board's block back to back; each board takes the block with its own ID
        # (WriteRtData.v: header quadlet = board ID << 8 | number of quadlets).
        offset, found = 0, set()
        while offset + 4 <= len(block):
            header = _U32.unpack_from(block, offset)[0]
            size = 4 * (header & 0xFF)
            board = (header >> 8) & 0xF
            if size == 0 or offset + size > len(block):
                raise PacketError("bad_field", f"broadcast write block header {header:#x} "
                                               f"at byte {offset}")
            if board in targets:
                out.extend(self._rt_write(board, block[offset:offset + size], req))
                found.add(board)
            offset += size
        # A board without a block in the broadcast write writes nothing: its watchdog is
        # not refreshed (WriteRtData.v).
        return out

    def _rt_write(self, b: int, block: bytes, req: fw.FwRequest) -> list[Request]:
        # The requests of a block are a function of its bytes alone: a board written the
        # same block as last time (the idle instrument board, a held setpoint) reuses them.
        cached = self._last_write.get(b)
        if cached is not None and cached[0] == block:
            return list(cached[1])
        out = self._decode_rt_write(b, block, req)
        self._last_write[b] = (block, tuple(out))
        return out

    def _decode_rt_write(self, b: int, block: bytes, req: fw.FwRequest) -> list[Request]:
        write = self._codecs[b].unpack_write_block(block, req.tl, req.no_forward)
        r = self._r
        dac = r.DAC_COMMAND
        out: list[Request] = []
        for channel, word in zip(CHANNELS, write.dac):
            valid, mask = word >> dac.VALID[0] & 1, word >> dac.ENABLE_MASK[0] & 1
            if valid or mask:
                out.append(AxisRequest(channel, word & 0xFFFF if valid else None,
                                       bool(word >> dac.ENABLE[0] & 1) if mask else None,
                                       word >> dac.CONTROL_MODE[0] & dac.CONTROL_MODE[1],
                                       board=b))
        c = write.control
        power = bool(c >> 18 & 1) if c >> 19 & 1 else None
        relay = bool(c >> 16 & 1) if c >> 17 & 1 else None
        # The control quadlet comes last, as the firmware writes it after the DAC quadlets
        # (WriteAddressTranslation.v): enables in the write that powers the board on find
        # it unpowered and are refused (MotorChannelQLA.v stores an enable only with power).
        out.append(BoardRequest(power, relay, board=b))
        return out

    def assigned_ip(self, value: int, board: int) -> int:
        """IP_ADDR after a write of ``value`` (the host's s_addr, last byte in bits 31:24):
        firmware Rev 9 adds the board ID to the last byte (EthernetIO.v
        desired_ip_address), Rev 8 keeps it."""
        if value == IP_UNASSIGNED or self.firmware_version < 9:
            return value
        return (((value >> 24) + board) & 0xFF) << 24 | (value & 0xFFFFFF)

    @staticmethod
    def read_key(request: ReadRequest) -> tuple | None:
        """What a read asks, for :meth:`EmulatedAmplifier.poll` to see that a later read of
        the same host asks it again: board, tcode, register or block address and length.
        None for the steps of a broadcast query, which are never superseded."""
        req = request.packet
        if type(req) is not fw.FwRequest:
            return None
        return request.board, req.tcode, req.address & 0xFFFF, req.length

    # --- answer -------------------------------------------------------------------------
    def response(self, amp, request: ReadRequest) -> list[bytes]:
        """Packets answering ``request``; ``amp`` is the core (readings, watchdog)."""
        b, what = request.board, request.packet
        assert b is not None  # every read is addressed to a board (accept)
        if type(what) is _HubTask:
            kind, req = what
            if kind == "sample":
                self._sample_for_hub(amp, b)
                return []
            return [self._reply(req, self.boards[b], block=self._hub_memory(),
                                q2=HUB_MEMORY_ADDRESS)]
        req = cast(fw.FwRequest, what)  # the packet of a read is its request, or a _HubTask
        regs = self.boards[b]
        if req.tcode == fw.QREAD:
            return [self._reply(req, regs, data=self.read_register(amp, b, req.address))]
        address, length = req.address & 0xFFFF, req.length
        assert length is not None  # a block read carries its length (fw.decode_request)
        if address == 0 and length == 4 * _RT_READ_QUADLETS:
            return [self._reply(req, regs, block=self._rt_block(amp, b))]
        if address == HUB_MEMORY_ADDRESS:
            data = self._hub_memory()
            return [self._reply(req, regs, block=(data + bytes(length))[:length])]
        if address == 0:
            # A real-time read of another size: what the firmware has, cut or zero-padded.
            return [self._reply(req, regs,
                                block=(self._rt_block(amp, b) + bytes(length))[:length])]
        return [self._reply(req, regs, block=bytes(length))]

    def _reply(self, req: fw.FwRequest, regs: _BoardRegs, **payload) -> bytes:
        node = regs.board_id if req.no_forward else regs.node
        return fw.encode_response(req, node, bus_generation=self.bus_generation, crc=self.crc,
                                  num_packet_error=sum(self._counters.rejected.values()),
                                  **payload)

    def _rt_block(self, amp, b: int, *, restart_timestamp: bool = True) -> bytes:
        """The board's real-time block now; ``restart_timestamp``: the read clears the
        TIMESTAMP counter, as a block read or a broadcast query does (a quadlet read of
        STATUS or DIGIN does not)."""
        regs = self.boards[b]
        reading = amp.reading(b)
        data = realtime_read(self._r, b, reading, regs.last_read, self._temperature(),
                             self._channel_cache)
        if restart_timestamp:
            regs.last_read = reading.clock
        return self._codecs[b].pack_realtime_read(data)

    def _sample_for_hub(self, amp, b: int) -> None:
        self.boards[b].hub_block = self._rt_block(amp, b)

    def _hub_memory(self) -> bytes:
        """Blocks of the boards in the query's mask, each after its header quadlet
        (size, sequence LSB, update time), then the timing quadlet (HubReg.v)."""
        out, t = [], 0
        for b, regs in self.boards.items():
            if not self.hub_mask >> b & 1 or regs.hub_block is None:
                continue
            t += 40                    # update times rise board after board (~0.3 µs)
            header = (_RT_READ_QUADLETS + 1) << 24 | (self.hub_sequence & 0xFF) << 16 | t
            out.append(_U32.pack(header) + regs.hub_block)
        start = t + 10
        out.append(_U32.pack((start & 0xFFFF) << 16 | ((start + 20) & 0xFFFF)))
        return b"".join(out)

    @staticmethod
    def _temperature() -> int:
        half_degrees = round(_TEMPERATURE_C * 2)
        return half_degrees << 8 | half_degrees

    def read_register(self, amp, b: int, address: int) -> int:
        """The quadlet read value of ``address`` on board ``b``."""
        address &= 0xFFFF
        regs = self.boards[b]
        space, channel, offset = address >> 12, (address >> 4) & 0xFF, address & 0xF
        if address == HUB_QUERY_ADDRESS:
            return self.hub_sequence << 16 | self.hub_mask
        if space != 0:
            return 0
        if channel == 0:
            if offset in (REG_STATUS, REG_DIGIN):
                block = self._rt_block(amp, b, restart_timestamp=False)
                return _U32.unpack_from(block, 4 if offset == REG_STATUS else 8)[0]
            return {REG_WATCHDOG: regs.watchdog_led << 31 | amp.watchdog_ticks(b),
                    REG_HW_VERSION: QLA1, REG_TEMP: self._temperature(),
                    REG_DOUT: regs.dout, REG_FW_VERSION: self.firmware_version,
                    REG_IP_ADDR: regs.ip,
                    REG_ETH_STATUS: ETH_STATUS_V3 if self.firmware_version >= 9
                    else ETH_STATUS_V2,
                    REG_GIT_DESC: self.git_desc,
                    REG_PHY_RESP: 63}.get(offset, 0)
        if channel > len(CHANNELS):
            return 0
        if offset == CH_PRELOAD:
            return regs.preload[channel]
        if offset == CH_DOUT_CTRL:
            return regs.dout_ctrl[channel]
        if offset == CH_MOTOR_CONFIG:
            return regs.motor_config[channel]
        if offset == CH_DAC:
            return amp.reading(b).channels[channel].setpoint or 0
        # The real-time quadlets of the channel, from one sample (RT block layout).
        index = {CH_ADC: 4, CH_ENC_POS: 8, CH_ENC_PERIOD: 12, CH_QTR1: 16, CH_QTR5: 20,
                 CH_RUN: 24, CH_MOTOR_STATUS: 28}.get(offset)
        if index is None:
            return 0
        block = self._rt_block(amp, b, restart_timestamp=False)
        return _U32.unpack_from(block, 4 * (index + channel - 1))[0]


__all__ = ["FpgaLink", "QLA1", "IP_UNASSIGNED", "ETH_STATUS_V3", "HUB_QUERY_ADDRESS",
           "HUB_MEMORY_ADDRESS", "SYSCLK_HZ", "HUB_CLOCK_HZ"]
