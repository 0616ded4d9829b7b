"""The FireWire-over-UDP protocol as both sides see it (``docs/dvrk_protocol.md``).

:func:`realtime_read` packs one board's 32-quadlet real-time block from a reading (the
FPGA side, :mod:`.fpga`); :class:`EthHostLink` is the host side as the dVRK host library
talks to a board (jhu-cisst/mechatronics-software ``lib/code/EthBasePort.cpp``): one label
counter, NOFORWARD, the three protocols. Bit positions come from
``interfaces/qla_ethernet.json`` through the codec's layout, read once into (shift, mask)
pairs so that packing a block costs shifts and ORs only.
"""
from __future__ import annotations

import struct
from typing import TYPE_CHECKING, NamedTuple

from ..wire import fw_packet as fw
from ..wire.crc import crc32_1394
from ..wire.fw_packet import ToAll, ToSubnet
from ..wire.eth_codec import (
    PacketError,
    EthLayout,
    QlaEthCodec,
    RealtimeRead,
)
from ..io_config import (
    COUNTS_PER_ENCODER_CYCLE,
    ENCODER_PERIOD_MAX,
    SYSCLK_HZ,
    counts_per_s_to_encoder_period,
    encoder_period_to_counts_per_s,
)
from .base import (
    CHANNELS,
    AxisRequest,
    BoardRequest,
    ChannelReading,
    LinkCounters,
    Reading,
    sum_sequence_counters,
)
from ..wire.sequence import SeqClass, SequenceCounter, SequenceTracker

_U32_MAX = 0xFFFFFFFF


class _Bits:
    """Field (shift, mask) pairs of one register of the layout, as attributes."""

    def __init__(self, layout: EthLayout, register: str) -> None:
        for name, f in layout.registers[register].fields.items():
            setattr(self, name, (f.low, f.mask))

    if TYPE_CHECKING:  # the fields are the layout's, set above
        def __getattr__(self, name: str) -> tuple[int, int]: ...


def _get(word: int, field: tuple[int, int]) -> int:
    return (word >> field[0]) & field[1]


def _put(value: int, field: tuple[int, int]) -> int:
    return (value & field[1]) << field[0]


class _Registers:
    """The registers both sides pack or unpack."""

    STATUS: _Bits
    DIGIN: _Bits
    ADC: _Bits
    ENC_POSITION: _Bits
    ENC_PERIOD: _Bits
    ENC_QTR: _Bits
    RUN_COUNTER: _Bits
    MOTOR_STATUS: _Bits
    DAC_COMMAND: _Bits
    BOARD_CONTROL: _Bits
    STATUS_WRITE: _Bits
    WATCHDOG: _Bits
    ENC_PRELOAD: _Bits

    def __init__(self, layout: EthLayout) -> None:
        for name in ("STATUS", "DIGIN", "ADC", "ENC_POSITION", "ENC_PERIOD", "ENC_QTR",
                     "RUN_COUNTER", "MOTOR_STATUS", "DAC_COMMAND", "BOARD_CONTROL",
                     "STATUS_WRITE", "WATCHDOG", "ENC_PRELOAD"):
            setattr(self, name, _Bits(layout, name))
        m = self.MOTOR_STATUS
        #: the shifts :func:`_channel_quadlets` puts each channel field at
        self.channel_shifts = (
            self.ADC.POT[0], self.ADC.CURRENT[0],
            self.ENC_POSITION.POSITION[0], self.ENC_POSITION.OVERFLOW[0],
            self.ENC_PERIOD.PERIOD[0], self.ENC_PERIOD.DIRECTION[0], self.ENC_PERIOD.OVERFLOW[0],
            self.ENC_QTR.PERIOD[0], self.ENC_QTR.DIRECTION[0], self.ENC_QTR.OVERFLOW[0],
            self.RUN_COUNTER.TIME[0], _put(1, self.RUN_COUNTER.OVERFLOW),
            m.AMP_STATUS[0], m.AMP_ENABLE_REQUEST[0], m.CURRENT_CONTROL[0],
            m.SAFETY_AMP_DISABLE[0], m.LAST_SETPOINT[0])


def realtime_read(r: _Registers, board_id: int, reading: Reading,
                  last_read: float | None, temperature: int = 0,
                  cache: dict | None = None) -> RealtimeRead:
    """The Rev 8/9 real-time block of one board for the sample ``reading``.

    ``last_read`` is the clock of the previous block read (None: none yet): TIMESTAMP is the
    sysclk ticks since then, less one (the counter clears on read and the host adds 1).
    ``cache`` (a dict the caller keeps) holds the quadlets of channels at rest, which on a
    PSM controller box are most of them (the instrument's four actuators): a channel
    reading at rest gives the same quadlets every period.
    """
    assert reading.clock is not None  # the amplifier's own sample
    elapsed = reading.clock - (0.0 if last_read is None else last_read)
    timestamp = min(_U32_MAX, max(0, round(elapsed * SYSCLK_HZ) - 1))
    channels = reading.channels
    enabled = safety = 0
    for ch in CHANNELS:
        c = channels[ch]
        enabled |= c.amp_status << (ch - 1)
        safety |= c.safety_amp_disable << (ch - 1)
    key = (board_id, reading.watchdog_timeout, reading.mv_good, reading.power,
           reading.relay, enabled, safety)
    words_of_state = cache.get(key) if cache is not None else None
    if words_of_state is None:
        words_of_state = _status_digin(r, *key)
        if cache is not None:
            cache[key] = words_of_state
    status, digin = words_of_state
    shifts = r.channel_shifts
    words = []
    for ch in CHANNELS:
        c = channels[ch]
        if cache is not None and c.velocity == 0.0:
            w = cache.get(c)
            if w is None:
                if len(cache) > _CHANNEL_CACHE_MAX:
                    cache.clear()
                w = cache[c] = _channel_quadlets(c, shifts)
        else:
            w = _channel_quadlets(c, shifts)
        words.append(w)
    adc, pos, period, qtr, run, mstat = zip(*words)
    return RealtimeRead(timestamp, status, digin, temperature, adc, pos, period, qtr, qtr,
                        run, mstat)


#: channel readings at rest kept by a cache of :func:`realtime_read` (beyond: start again)
_CHANNEL_CACHE_MAX = 4096


def _status_digin(r: _Registers, board_id: int, watchdog_timeout: bool, mv_good: bool,
                  power: bool, relay: bool, enabled: int, safety: int) -> tuple[int, int]:
    """STATUS and DIGIN quadlets of a board in this state."""
    s = r.STATUS
    status = (_put(4, s.NUM_CHANNELS) | _put(board_id, s.BOARD_ID)
              | _put(watchdog_timeout, s.WATCHDOG_TIMEOUT) | _put(1, s.QUAD_DAC)
              | _put(mv_good, s.MV_GOOD) | _put(power, s.PWR_ENABLE)
              | _put(relay, s.RELAY_FB) | _put(relay, s.RELAY_ON)
              | _put(enabled, s.AMP_FEEDBACK) | _put(safety, s.SAFETY_AMP_DISABLE)
              | _put(enabled, s.AMP_ENABLED))
    # Home and limit inputs are active low on the QLA (sawRobotIO1394 mtsDigitalInput1394:
    # a low bit is "pressed"): with every switch open they read high. The dVRK's clutch,
    # adapter and tool inputs are among them, so an emulated arm reports none of them.
    digin = (_put(mv_good, r.DIGIN.MV_FB) | _put(0xF, r.DIGIN.HOME)
             | _put(0xF, r.DIGIN.POS_LIMIT) | _put(0xF, r.DIGIN.NEG_LIMIT))
    return status, digin


def _channel_quadlets(c: ChannelReading, shifts: tuple) -> tuple[int, ...]:
    """ADC, encoder position, period, quarter period, running counter and motor status
    quadlets of one channel."""
    (pot_s, cur_s, pos_s, ovf_s, per_s, dir_s, pov_s, qtr_s, qdir_s, qov_s, run_s, run_ov,
     on_s, req_s, cc_s, saf_s, set_s) = shifts
    ticks, direction, overflow = counts_per_s_to_encoder_period(c.velocity)
    assert c.since_edge_s is not None and c.setpoint is not None  # the amplifier's sample
    since = c.since_edge_s * SYSCLK_HZ          # inf at standstill
    return (c.pot << pot_s | c.current << cur_s,
            c.encoder << pos_s | c.overflow << ovf_s,
            ticks << per_s | direction << dir_s | overflow << pov_s,
            # Constant velocity over the last cycle: each quarter took a quarter period.
            (ticks >> 2) << qtr_s | direction << qdir_s | overflow << qov_s,
            round(since) << run_s if since <= ENCODER_PERIOD_MAX
            else ENCODER_PERIOD_MAX << run_s | run_ov,
            # Current mode always (bit 20, MotorChannelQLA.v cur_ctrl); the emulator's
            # clamp has no firmware bit, so it is not reported here.
            c.amp_status << on_s | c.enable_request << req_s | 1 << cc_s
            | c.safety_amp_disable << saf_s | c.setpoint << set_s)


#: The host library's three protocols (BasePort::ParseProtocol short names): sequential
#: read and write, sequential read with broadcast write, broadcast query-read-write.
PROTOCOLS = ("srw", "srbw", "bqrw")
HUB_QUERY_ADDRESS = 0x1800
_HUB_BLOCK_QUADLETS = 33            # header quadlet + the 32 real-time quadlets
#: A block response carrying the 32-quadlet real-time block, at once: the five header
#: quadlets (q0..q3, header CRC), the block, its CRC, then the extra bytes' flags and bus
#: generation (the other six extra bytes are not used by the host).
_RT_RESPONSE = struct.Struct(">38IBB6x")
_RT_QUADLETS = 32
#: framed block read requests an EthHostLink keeps (64 labels per bus generation)
_READ_REQUESTS_MAX = 256
_new_tuple = tuple.__new__


class QuadletAnswer(NamedTuple):
    board: int
    address: int
    value: int
    bus_generation: int


class EthHostLink:
    """Host side, as the dVRK host library talks to a board (``EthBasePort.cpp``).

    One 6-bit transaction label counter for every request (``fw_tl``), the NOFORWARD flag
    (an Ethernet-only network, firmware Rev 9), the board addressed by its ID. A response
    counts if it is a block response from this board to the outstanding read, with its
    label and length -- what the library checks (``CheckFirewirePacket``); CRCs are
    checked when non-zero (real firmware sends zeros) and always with ``strict=True``. The
    bus generation is adopted from the responses, as ``InitNodes`` does.

    ``protocol`` (:data:`PROTOCOLS`): "srw" reads and writes the board; "srbw" reads it and
    writes node 0x3F (``WriteAllBoardsBroadcast``: every board's block back to back, here
    this board's); "bqrw" also reads by broadcast query -- a quadlet write of ``seq << 16 |
    board mask`` to node 0x3F at 0x1800, answered by the hub board with every board's
    block (``ReadAllBoardsBroadcast``). Duplicate, late and lost responses are counted
    against the reads alone, so labels taken by writes are no gap.
    """

    def __init__(self, board_id: int, channels: tuple[int, ...],
                 layout: EthLayout | None = None, *, strict: bool = False,
                 protocol: str = "srw") -> None:
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
        self.codec = QlaEthCodec(board_id, layout=layout)
        self.channels = tuple(channels)
        self.board_id = board_id
        self.node = board_id
        self.protocol = protocol
        self.strict = strict
        self.bus_generation = 0
        lay = self.codec.layout
        self._r = _Registers(lay)
        self._watchdog_address = next(a for a, (name, _, _) in lay.quadlet_writes.items()
                                      if name == "WATCHDOG")
        self._tl = SequenceCounter(lay.tl_bits)
        self._read_index = SequenceCounter(lay.tl_bits)
        self._read_of_label: dict[int, int] = {}  # label -> index of the read that used it
        self._tracker = SequenceTracker(lay.tl_bits)
        self._counters = LinkCounters()
        self._pending: int | None = None     # label of the outstanding read request
        self._sequence = 0                   # broadcast query sequence (16 bits)
        self._sample: Reading | None = None
        self._clock = 0.0
        #: valid, new responses to an earlier request than the outstanding one (too late)
        self.unexpected_label = 0
        # accept()'s fast path: a real-time block response exactly as this board sends it
        # (every header field at its one nominal value) is unpacked in one go; anything
        # else takes the general, checked path, which decides and counts why.
        self._nominal_size = _RT_RESPONSE.size if (
            protocol != "bqrw" and lay.read_quadlets == _RT_QUADLETS
            and self.codec.natural_read_order) else -1
        self._nominal_q0 = (fw.LOCAL_BUS << 6 | fw.HOST_NODE) << 16 | fw.BRESPONSE << 4
        self._nominal_q1 = (fw.LOCAL_BUS << 6 | self.node) << 16     # rcode 0
        self._nominal_q3 = (4 * _RT_QUADLETS) << 16
        self._board_field = self._r.STATUS.BOARD_ID
        d = self._r.DAC_COMMAND
        #: command_frames(): DAC_COMMAND (shift, mask) pairs and the constant bits
        self._dac_fields = (d.CONTROL_MODE, _put(1, d.VALID), d.DAC, _put(1, d.ENABLE_MASK),
                            d.ENABLE)
        self._write_prefixes: dict[tuple[int, int, int], bytes] = {}
        # _reading(): the (shift, mask) of each channel field it takes, flat, and the
        # channels with an actuator, by their index in the block
        r, m = self._r, self._r.MOTOR_STATUS
        self._reading_fields = (
            *r.ENC_POSITION.POSITION, r.ENC_POSITION.OVERFLOW[0], *r.ENC_PERIOD.PERIOD,
            r.ENC_PERIOD.DIRECTION[0], r.ENC_PERIOD.OVERFLOW[0],
            r.ENC_PERIOD.DIRECTION_CHANGE[0], *r.RUN_COUNTER.TIME, r.RUN_COUNTER.OVERFLOW[0],
            r.ADC.POT[0], r.ADC.CURRENT[0], m.AMP_STATUS[0], m.AMP_ENABLE_REQUEST[0],
            m.SAFETY_AMP_DISABLE[0], *m.LAST_SETPOINT)
        self._channel_slots = tuple((i, ch) for i, ch in enumerate(CHANNELS)
                                    if ch in self.channels)
        st = r.STATUS
        self._status_fields = (st.PWR_ENABLE, st.MV_GOOD, st.RELAY_ON, st.WATCHDOG_TIMEOUT)
        #: open_cycle(): the block read request per (label, bus generation), framed once
        self._read_requests: dict[tuple[int, int], bytes] = {}
        #: _reading(): encoder_period_to_counts_per_s inline, whose range check cannot fail
        #: when the PERIOD field is no wider than the period counter (the layout's is)
        self._speed_numerator = (COUNTS_PER_ENCODER_CYCLE * SYSCLK_HZ
                                 if r.ENC_PERIOD.PERIOD[1] <= ENCODER_PERIOD_MAX else None)

    @property
    def counters(self) -> LinkCounters:
        sum_sequence_counters([self._tracker], self._counters)
        return self._counters

    def _label(self) -> int:
        tl = self._tl.next()
        self._read_of_label.pop(tl, None)     # a label reused by a write is no read's
        return tl

    def open_cycle(self) -> list[bytes]:
        """The read request of this cycle; an unanswered earlier one is abandoned."""
        tl = self._label()
        self._pending = tl
        self._read_of_label[tl] = self._read_index.next()
        if self.protocol == "bqrw":
            # 16-bit sequence, skipping 0 as the library does (BroadcastReadInfo).
            self._sequence = self._sequence % 0xFFFF + 1
            return [ToAll(fw.encode_quadlet_write(
                fw.BROADCAST_NODE, tl, HUB_QUERY_ADDRESS,
                self._sequence << 16 | 1 << self.board_id, no_forward=True,
                bus_generation=self.bus_generation))]
        key = (tl, self.bus_generation)
        packet = self._read_requests.get(key)
        if packet is None:
            if len(self._read_requests) >= _READ_REQUESTS_MAX:
                self._read_requests.clear()
            packet = self._read_requests[key] = fw.encode_block_read(
                self.node, tl, 0, 4 * self.codec.layout.read_quadlets, no_forward=True,
                bus_generation=self.bus_generation)
        return [packet]

    def accept(self, packet: bytes) -> bool:
        """Decode one response; True if it answers the outstanding request."""
        counters = self._counters
        nominal = self._nominal(packet)
        data: RealtimeRead | None
        if nominal is not None:
            counters.received += 1
            tl, data, generation = nominal
        else:
            response = counters.admit(self._decode, packet)
            if response is None:
                return False
            tl, block, generation = response
            data = None
        index = self._read_of_label.get(tl)
        if index is None:
            self.unexpected_label += 1        # answers nothing this host read
            return False
        if self._tracker.classify(index) is not SeqClass.NEW:
            return False
        if tl != self._pending:
            self.unexpected_label += 1
            return False
        if data is None:
            try:
                data = self.codec.unpack_realtime_read(self._own_block(block))
            except PacketError as exc:
                counters.rejected[exc.reason] += 1
                return False
        counters.accepted += 1
        self._pending = None
        self.bus_generation = generation
        self._sample = self._reading(data)
        return True

    def _nominal(self, packet: bytes) -> tuple[int, RealtimeRead, int] | None:
        """(label, block, bus generation) of a real-time block response that every check of
        the general path (:meth:`_decode`, ``unpack_realtime_read``) would pass: 160
        bytes, q0 from this board to the host with tcode 7, q1 this board with rcode 0, q2
        0, 128 data bytes, CRCs zero or right (right with ``strict``), this board's ID in
        STATUS. None for anything else, which then takes the general path."""
        if type(packet) is not bytes or len(packet) != self._nominal_size:
            return None
        q = _RT_RESPONSE.unpack(packet)
        q0 = q[0]
        if (q0 & ~(fw.TL_MASK << 10) != self._nominal_q0 or q[1] != self._nominal_q1
                or q[2] or q[3] != self._nominal_q3):
            return None
        strict = self.strict
        if (q[4] or strict) and q[4] != crc32_1394(packet[:16]):
            return None
        if (q[37] or strict) and q[37] != crc32_1394(packet[20:148]):
            return None
        shift, mask = self._board_field
        if q[6] >> shift & mask != self.board_id:
            return None
        return ((q0 >> 10) & fw.TL_MASK,
                RealtimeRead(q[5], q[6], q[7], q[8], q[9:13], q[13:17], q[17:21], q[21:25],
                             q[25:29], q[29:33], q[33:37]),
                q[39])

    def _own_block(self, block: bytes) -> bytes:
        """The real-time block of this board: the whole response, or (bqrw) its block in
        the hub data, whose header must carry this query's sequence."""
        if self.protocol != "bqrw":
            return block
        step = 4 * _HUB_BLOCK_QUADLETS
        for offset in range(0, len(block) - step + 1, step):
            header = int.from_bytes(block[offset:offset + 4], "big")
            status = int.from_bytes(block[offset + 8:offset + 12], "big")
            if (status >> 24) & 0xF != self.board_id:
                continue
            if header >> 24 != _HUB_BLOCK_QUADLETS:
                raise PacketError("bad_field", f"hub block of {header >> 24} quadlets")
            if (header >> 16) & 0xFF != self._sequence & 0xFF or header & 0x8000:
                raise PacketError("bad_field", f"hub block of sequence {(header >> 16) & 0xFF}, "
                                               f"expected {self._sequence & 0xFF}")
            return block[offset + 4:offset + step]
        raise PacketError("wrong_board", f"no block of board {self.board_id} in the hub data")

    def _decode(self, packet: bytes):
        r = fw.decode_response(packet, strict=self.strict)
        if r.tcode != fw.BRESPONSE:
            raise PacketError("unknown_tcode", f"tcode {r.tcode} where a block response "
                                               f"was expected")
        if r.src_node != self.node and self.protocol != "bqrw":
            raise PacketError("wrong_node", f"response from node {r.src_node}, expected "
                                            f"{self.node}")
        if r.rcode:
            raise PacketError("bad_rcode", f"response code {r.rcode}")
        return r.tl, r.block, r.bus_generation

    # --- start-up (BasePort::ScanNodes, EthUdpPort::InitNodes) ---------------------------
    def ip_assignment(self, server_ip: str) -> bytes:
        """The IP_ADDR write InitNodes broadcasts: ``server_ip`` as the host's s_addr
        (last byte in bits 31:24); a Rev 9 board adds its ID to the last byte."""
        s_addr = int.from_bytes(bytes(int(p) for p in server_ip.split(".")), "little")
        return ToSubnet(fw.encode_quadlet_write(fw.BROADCAST_NODE, self._label(), 11, s_addr,
                                                no_forward=True))

    def quadlet_read(self, address: int) -> tuple[int, bytes]:
        """(label, packet) of a quadlet read of this board."""
        tl = self._label()
        return tl, fw.encode_quadlet_read(self.node, tl, address, no_forward=True,
                                          bus_generation=self.bus_generation)

    def quadlet_answer(self, packet: bytes, tl: int) -> QuadletAnswer | None:
        """The quadlet response to the read with label ``tl``, or None (counted)."""
        r = self._counters.admit(lambda p: fw.decode_response(p, strict=self.strict), packet)
        if r is None or r.tcode != fw.QRESPONSE or r.tl != tl or r.src_node != self.node:
            return None
        return QuadletAnswer(r.src_node, 0, r.data, r.bus_generation)

    def take_sample(self) -> Reading | None:
        sample, self._sample = self._sample, None
        return sample

    def _reading(self, d: RealtimeRead) -> Reading:
        self._clock += (d.timestamp + 1) / SYSCLK_HZ
        s = d.status
        (pos_s, pos_m, ovf_s, per_s, per_m, dir_s, pov_s, chg_s, run_s, run_m, run_ov,
         pot_s, cur_s, on_s, req_s, saf_s, set_s, set_m) = self._reading_fields
        enc_position, enc_period, run_counter, adc, motor_status = (
            d.enc_position, d.enc_period, d.run_counter, d.adc, d.motor_status)
        channels = {}
        numerator = self._speed_numerator
        for i, ch in self._channel_slots:
            period, mstat, run, a, pos = (enc_period[i], motor_status[i], run_counter[i],
                                          adc[i], enc_position[i])
            # encoder_period_to_counts_per_s, inline (once per channel and period)
            if numerator is None:
                velocity = encoder_period_to_counts_per_s(
                    period >> per_s & per_m, bool(period >> dir_s & 1),
                    bool(period >> pov_s & 1), bool(period >> chg_s & 1))
            elif period >> pov_s & 1 or period >> chg_s & 1:
                velocity = 0.0
            else:
                ticks = period >> per_s & per_m
                velocity = numerator / (ticks if ticks > 1 else 1)
                if not period >> dir_s & 1:
                    velocity = -velocity
            # ChannelReading(...) without its Python-level __new__: the same tuple
            channels[ch] = _new_tuple(ChannelReading, (
                pos >> pos_s & pos_m, bool(pos >> ovf_s & 1), velocity,
                None if run >> run_ov & 1 else (run >> run_s & run_m) / SYSCLK_HZ,
                a >> pot_s & 0xFFFF, a >> cur_s & 0xFFFF,
                bool(mstat >> on_s & 1), bool(mstat >> req_s & 1), bool(mstat >> saf_s & 1),
                False, mstat >> set_s & set_m))
        (pwr_s, pwr_m), (mv_s, mv_m), (relay_s, relay_m), (wdog_s, wdog_m) = self._status_fields
        return _new_tuple(Reading, (self._clock, bool(s >> pwr_s & pwr_m),
                                    bool(s >> mv_s & mv_m), bool(s >> relay_s & relay_m),
                                    bool(s >> wdog_s & wdog_m), channels))

    def command_frames(self, board: BoardRequest | None,
                       axes: list[AxisRequest]) -> list[bytes]:
        """A watchdog quadlet write (if ``board`` sets it), then the real-time block write."""
        r = self._r
        packets: list[bytes] = []
        gen = self.bus_generation
        if board is not None and board.watchdog_ticks is not None:
            packets.append(fw.encode_quadlet_write(
                self.node, self._label(), self._watchdog_address,
                _put(board.watchdog_ticks, r.WATCHDOG.PERIOD), no_forward=True,
                bus_generation=gen))
        words = [0] * len(CHANNELS)
        (mode_s, mode_m), valid, (dac_s, dac_m), enable_mask, (en_s, en_m) = self._dac_fields
        for axis in axes:
            word = (axis.mode & mode_m) << mode_s
            if axis.dac is not None:
                word |= valid | (axis.dac & dac_m) << dac_s
            if axis.enable is not None:
                word |= enable_mask | (axis.enable & en_m) << en_s
            words[axis.channel - 1] = word
        b = r.BOARD_CONTROL
        control = 0
        if board is not None and board.power is not None:
            control |= _put(1, b.PWR_ENABLE_MASK) | _put(board.power, b.PWR_ENABLE)
        if board is not None and board.relay is not None:
            control |= _put(1, b.SAFETY_RELAY_MASK) | _put(board.relay, b.SAFETY_RELAY)
        block = self.codec.pack_write_block(words, control)
        packets.append(self._block_write(self._label(), block))
        return packets

    def _block_write(self, tl: int, block: bytes) -> bytes:
        """The real-time block write with label ``tl``: to this board (srw) or node 0x3F.
        Control word, header and header CRC depend only on the label, the bus generation
        and the block's length: each is framed once by ``fw.encode_block_write`` and
        kept; the data and its CRC are appended per packet."""
        key = (tl, self.bus_generation, len(block))
        prefix = self._write_prefixes.get(key)
        if prefix is None:
            node = self.node if self.protocol == "srw" else fw.BROADCAST_NODE
            packet = fw.encode_block_write(node, tl, 0, block, no_forward=True,
                                           bus_generation=self.bus_generation)
            prefix = self._write_prefixes[key] = packet[:len(packet) - len(block) - 4]
        packet = prefix + block + crc32_1394(block).to_bytes(4, "big")
        return packet if self.protocol == "srw" else ToAll(packet)
