"""The CAN protocol (``interfaces/qla_can.dbc``) as seen by the amplifier and by the host.

Exchange per period, amplifier-clocked: after every sample the amplifier pushes one
*feedback burst* -- ENC and ADC frames of each channel that has an actuator, then
QLA_TIMESTAMP, then QLA_STATUS -- and the host answers with its QLA_COMMAND_CHn frames
(and a QLA_BOARD_CONTROL when it changes power, relay or watchdog). The amplifier is the
sampling clock, as an FPGA sampling at a fixed rate or a CANopen drive with cyclic TPDOs.

All feedback streams of one board share one sequence counter, so every frame of a burst
carries the same SEQ. Each stream still counts +1 per frame, as the DBC requires, and the
host can tell which frames belong to one burst: it uses a sample only when STATUS and the
ENC frame of every joint carry the same SEQ, so a reordered or lost frame never mixes
two sampling instants into one measurement.
"""
from __future__ import annotations

from typing import Any

from ..wire.can_codec import (
    MESSAGES,
    AdcFeedback,
    BoardControl,
    CanFrame,
    ChannelCommand,
    ControlMode,
    EncoderFeedback,
    QlaCanCodec,
    Status,
    Timestamp,
    frame_id,
)
from ..io_config import SYSCLK_HZ
from .base import (
    AxisRequest,
    BoardRequest,
    ChannelReading,
    LinkCounters,
    Reading,
    Request,
    sum_sequence_counters,
)
from ..wire.sequence import SeqClass, SequenceCounter, SequenceTracker

_TICKS_MOD = 1 << 32
_MODES = {mode.value: mode for mode in ControlMode}   # ControlMode(value) without the call
_VELOCITY_MAX = (1 << 22) - 1     # signed 23-bit ENC_VELOCITY field


def _ids(board_id: int, from_host: bool) -> list[int]:
    return [frame_id(s.msg_type, board_id) for s in MESSAGES if s.from_host == from_host]


def _spec_id(board_id: int, cls: type, channel: int = 0) -> int:
    spec = next(s for s in MESSAGES if s.cls is cls and s.channel == channel)
    return frame_id(spec.msg_type, board_id)


class CanAmpLink:
    """Amplifier side: host frames in, feedback bursts out."""

    pushes_feedback = True

    def __init__(self, board_id: int, channels: tuple[int, ...]) -> None:
        self.codec = QlaCanCodec(board_id, role="amplifier")
        self.channels = tuple(channels)
        self._trackers = {fid: SequenceTracker() for fid in _ids(board_id, from_host=True)}
        self._counters = LinkCounters()
        self._seq = SequenceCounter()
        self._echo = 0
        codec = self.codec
        self._encode_enc = {ch: codec.encoder(EncoderFeedback, ch) for ch in self.channels}
        self._encode_adc = {ch: codec.encoder(AdcFeedback, ch) for ch in self.channels}
        self._encode_timestamp = codec.encoder(Timestamp)
        self._encode_status = codec.encoder(Status)

    @property
    def counters(self) -> LinkCounters:
        sum_sequence_counters(list(self._trackers.values()), self._counters)
        return self._counters

    def accept(self, frame: CanFrame) -> tuple[Request, ...] | None:
        """Requests of one received frame; None if it is invalid, a repeat or older."""
        msg = self._counters.admit(self.codec.decode, frame[0], frame[1])
        if msg is None or self._trackers[frame[0]].classify(msg.seq) is not SeqClass.NEW:
            return None
        self._counters.accepted += 1
        self._echo = msg.seq
        if type(msg) is ChannelCommand:
            return (AxisRequest(msg.channel, msg.dac if msg.valid else None,
                                msg.enable if msg.enable_mask else None, int(msg.control_mode)),)
        return (BoardRequest(msg.power_enable if msg.power_enable_mask else None,
                             msg.relay if msg.relay_mask else None,
                             msg.watchdog_period if msg.watchdog_mask else None),)

    def feedback(self, reading: Reading) -> list[CanFrame]:
        """The burst of one sample: ENC and ADC per channel, TIMESTAMP, STATUS last."""
        seq = self._seq.next()
        frames = []
        channels, encode_enc, encode_adc = reading.channels, self._encode_enc, self._encode_adc
        for ch in self.channels:
            c = channels[ch]
            # Clamped only beyond 291 motor turns/s (the DBC's field range), never reached.
            velocity = max(-_VELOCITY_MAX, min(_VELOCITY_MAX, round(c.velocity)))
            frames.append(encode_enc[ch](EncoderFeedback(ch, c.encoder, c.overflow, velocity,
                                                         seq)))
        for ch in self.channels:
            c = channels[ch]
            frames.append(encode_adc[ch](AdcFeedback(
                ch, c.pot, c.current, False, c.safety_amp_disable, False, c.current_limited,
                False, ControlMode.CURRENT, c.enable_request, c.amp_status, seq)))
        assert reading.clock is not None  # the amplifier's own sample
        ticks = round(reading.clock * SYSCLK_HZ) % _TICKS_MOD
        frames.append(self._encode_timestamp(Timestamp(ticks, seq)))
        enabled = reading.amp_enabled_mask
        frames.append(self._encode_status(Status(
            amp_enabled=enabled, safety_amp_disable=reading.safety_mask, amp_feedback=enabled,
            io_expander=False, safety_feedback=False, motor_supply_fault=False,
            relay_on=reading.relay, relay_feedback=reading.relay, power_enable=reading.power,
            mv_good=reading.mv_good, dout_cfg_bidir=False, dout_cfg_valid=False, quad_dac=True,
            watchdog_timeout=reading.watchdog_timeout, cmd_seq_echo=self._echo, seq=seq)))
        return frames


class CanHostLink:
    """Host side: feedback bursts in, command frames out."""

    def __init__(self, board_id: int, channels: tuple[int, ...]) -> None:
        self.codec = QlaCanCodec(board_id, role="host")
        self.channels = tuple(channels)
        self._status_id = _spec_id(board_id, Status)
        self._timestamp_id = _spec_id(board_id, Timestamp)
        self._enc_ids = {ch: _spec_id(board_id, EncoderFeedback, ch) for ch in self.channels}
        self._adc_ids = {ch: _spec_id(board_id, AdcFeedback, ch) for ch in self.channels}
        self._trackers = {fid: SequenceTracker() for fid in _ids(board_id, from_host=False)}
        self._tx = {fid: SequenceCounter() for fid in _ids(board_id, from_host=True)}
        self._board_id = _spec_id(board_id, BoardControl)
        self._cmd_ids = {ch: _spec_id(board_id, ChannelCommand, ch) for ch in range(1, 5)}
        self._encode_cmd = {ch: self.codec.encoder(ChannelCommand, ch) for ch in range(1, 5)}
        self._encode_board = self.codec.encoder(BoardControl)
        self._counters = LinkCounters()
        self._latest: dict[int, Any] = {}  # frame ID → its newest message (type by ID)
        self._taken: int | None = None        # SEQ of the last sample handed out
        self._ticks: int | None = None        # last TIMESTAMP, to unwrap the clock
        self._clock = 0.0
        #: samples handed out whose ADC frame (currents, MOTOR_STATUS bits) was one burst old
        self.stale_adc = 0
        #: samples handed out without their TIMESTAMP frame (clock unknown)
        self.missing_timestamp = 0

    @property
    def counters(self) -> LinkCounters:
        sum_sequence_counters(list(self._trackers.values()), self._counters)
        return self._counters

    def open_cycle(self) -> list[CanFrame]:
        """Frames that start an exchange: none, the amplifier pushes its samples."""
        return []

    def accept(self, frame: CanFrame) -> bool:
        """Store one received frame; True if it was valid and new."""
        msg = self._counters.admit(self.codec.decode, frame[0], frame[1])
        if msg is None or self._trackers[frame[0]].classify(msg.seq) is not SeqClass.NEW:
            return False
        self._counters.accepted += 1
        self._latest[frame[0]] = msg
        return True

    def take_sample(self) -> Reading | None:
        """The newest complete burst not yet handed out, or None.

        Complete = STATUS and every joint's ENC frame with the same SEQ. The ADC frame
        (currents, enable request, clamp flag) may be one burst older; amp on/off and the
        safety trip come from STATUS, which is always of this burst.
        """
        latest = self._latest
        status = latest.get(self._status_id)
        if status is None or status.seq == self._taken:
            return None
        seq = status.seq
        encs: list[Any] = [latest.get(self._enc_ids[ch]) for ch in self.channels]
        adcs: list[Any] = [latest.get(self._adc_ids[ch]) for ch in self.channels]
        if any(e is None or e.seq != seq for e in encs) or any(a is None for a in adcs):
            return None
        self._taken = seq
        if any(a.seq != seq for a in adcs):
            self.stale_adc += 1
        timestamp = latest.get(self._timestamp_id)
        if timestamp is not None and timestamp.seq == seq:
            if self._ticks is not None:
                self._clock += ((timestamp.ticks - self._ticks) % _TICKS_MOD) / SYSCLK_HZ
            else:
                self._clock = timestamp.ticks / SYSCLK_HZ
            self._ticks = timestamp.ticks
            clock = self._clock
        else:
            self.missing_timestamp += 1
            clock = None
        channels = {}
        for ch, enc, adc in zip(self.channels, encs, adcs):
            bit = 1 << (ch - 1)
            channels[ch] = ChannelReading(
                encoder=enc.position, overflow=enc.overflow, velocity=float(enc.velocity),
                since_edge_s=None, pot=adc.pot, current=adc.current,
                amp_status=bool(status.amp_enabled & bit), enable_request=adc.amp_enable_request,
                safety_amp_disable=bool(status.safety_amp_disable & bit),
                current_limited=adc.current_control_error, setpoint=None)
        return Reading(clock, status.power_enable, status.mv_good, status.relay_on,
                       status.watchdog_timeout, channels)

    def command_frames(self, board: BoardRequest | None,
                       axes: list[AxisRequest]) -> list[CanFrame]:
        """QLA_BOARD_CONTROL (if ``board``) then one QLA_COMMAND_CHn per axis request."""
        frames = []
        if board is not None:
            frames.append(self._encode_board(BoardControl(
                board.power is not None, bool(board.power), board.relay is not None,
                bool(board.relay), board.watchdog_ticks is not None, board.watchdog_ticks or 0,
                self._tx[self._board_id].next())))
        encode_cmd = self._encode_cmd
        for axis in axes:
            mode = _MODES.get(axis.mode)
            if mode is None:
                mode = ControlMode(axis.mode)       # ValueError: not a mode
            frames.append(encode_cmd[axis.channel](ChannelCommand(
                axis.channel, 0 if axis.dac is None else axis.dac, axis.dac is not None,
                axis.enable is not None, bool(axis.enable), mode,
                self._tx[self._cmd_ids[axis.channel]].next())))
        return frames
