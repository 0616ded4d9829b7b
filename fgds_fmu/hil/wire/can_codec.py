"""Fast codec of the QLA CAN frames (the wire contract is ``interfaces/qla_can.dbc``).

Frame scheme (one 4-channel QLA board; the DBC is its readable form and ``tests/hil``
checks that the tables below match it signal for signal):

* classic CAN, 11-bit standard ID = ``message_type << 4 | board_id``, DLC exactly 8;
* payload bits 0-47 carry the fields, little-endian (Intel) bit numbering as in the DBC;
  bits not assigned to a field are reserved: sent as 0 and rejected if set, so a peer with
  another layout is caught instead of decoded into plausible values
  (a PDO-mapping mismatch raises no error anywhere: ``docs/design.md``);
* byte 6 = 8-bit rolling sequence counter of the stream (one stream per ID);
* byte 7 = CRC-8/SAE-J1850 over the 11-bit ID as 2 bytes big-endian and bytes 0-6.

The hot path uses precomputed shifts and masks, ``int.from_bytes`` and a table CRC; no
cantools. ``decode`` raises :class:`FrameError` (a ``ValueError``) for every malformed or
foreign frame, whatever the ints and byte strings it is given, and ``TypeError`` only
when the arguments are not an int and a bytes/bytearray at all (a caller bug, not a
wire error).
"""
from __future__ import annotations

import enum
import operator
from typing import Any, Callable, Literal, NamedTuple, Union

from .crc import CRC8_INIT, CRC8_XOROUT, crc8_update, crc8_update7

DLC = 8
MAX_STANDARD_ID = 0x7FF
NUM_CHANNELS = 4          # a QLA has 4 motor channels (mechatronics-software AmpIO::InitBoard)
SEQ_BITS = 8
_SEQ_SHIFT = 48           # byte 6
_FIELD_BITS = 48          # bytes 0-5


class ControlMode(enum.IntEnum):
    """Motor control mode (MOTOR_STATUS / DAC quadlet bits 27:24, firmware MotorChannelQLA.v)."""

    CURRENT = 0
    VOLTAGE = 1


# Calling the enum class costs ~1 µs; a dict lookup keeps decode fast.
_MODE_BY_VALUE = {mode.value: mode for mode in ControlMode}


class FrameError(ValueError):
    """A received frame that is not a valid frame of this protocol for this board."""

    #: Every value ``reason`` can take.
    REASONS = frozenset({
        "bad_id",           # not an 11-bit standard ID (negative, or > 0x7FF)
        "unknown_id",       # 11-bit, but no message type of this protocol
        "wrong_board",      # board nibble of the ID is not the expected board
        "wrong_direction",  # a frame this role never receives (e.g. a command at the host)
        "bad_dlc",          # length is not 8 bytes
        "bad_crc",          # CRC-8 mismatch
        "bad_field",        # CRC ok but reserved bits set or a field value is invalid
    })

    def __init__(self, reason: str, arbitration_id: int, detail: str) -> None:
        if reason not in self.REASONS:
            raise ValueError(f"unknown FrameError reason {reason!r}")
        self.reason = reason
        self.arbitration_id = arbitration_id
        in_range = 0 <= arbitration_id <= MAX_STANDARD_ID
        id_text = f"{arbitration_id:#05x}" if in_range else str(arbitration_id)
        super().__init__(f"{reason}: frame {id_text}: {detail}")


class CanFrame(NamedTuple):
    """A classic CAN frame with an 11-bit ID, as the codec and the transports exchange it."""

    arbitration_id: int
    data: bytes


# --- messages --------------------------------------------------------------------------
# Field order of each NamedTuple = (channel,) + the order of its signals in MESSAGES + seq;
# the unpackers below build them positionally.

class BoardControl(NamedTuple):
    """Host -> amp: mask/value board control; a value bit applies only with its mask bit."""

    power_enable_mask: bool
    power_enable: bool
    relay_mask: bool
    relay: bool
    watchdog_mask: bool
    watchdog_period: int      #: ticks of 5.208333 µs; 0 disables
    seq: int


class ChannelCommand(NamedTuple):
    """Host -> amp: DAC setpoint and enable request of one channel."""

    channel: int              #: 1..4
    dac: int                  #: 16-bit DAC value (current mode: 0x8000 = 0 A nominal)
    valid: bool               #: apply ``dac``
    enable_mask: bool         #: apply ``enable``
    enable: bool              #: requested amplifier enable
    control_mode: ControlMode
    seq: int


class Status(NamedTuple):
    """Amp -> host: the QLA STATUS register (per-axis fields are 4-bit masks, bit 0 = CH1)."""

    amp_enabled: int
    safety_amp_disable: int
    amp_feedback: int         #: 1 = amplifier on, 0 = fault
    io_expander: bool
    safety_feedback: bool
    motor_supply_fault: bool
    relay_on: bool
    relay_feedback: bool
    power_enable: bool
    mv_good: bool
    dout_cfg_bidir: bool
    dout_cfg_valid: bool
    quad_dac: bool
    watchdog_timeout: bool
    cmd_seq_echo: int         #: SEQ of the last host frame the amplifier accepted as new
    seq: int


class Timestamp(NamedTuple):
    """Amp -> host: free-running 32-bit sysclk counter (49.152 MHz)."""

    ticks: int
    seq: int


class EncoderFeedback(NamedTuple):
    """Amp -> host: encoder position register and velocity of one channel."""

    channel: int
    position: int             #: 24-bit counter, mid-range 0x800000
    overflow: bool
    velocity: int             #: counts/s, signed 23-bit
    seq: int


class AdcFeedback(NamedTuple):
    """Amp -> host: pot and current ADCs and the MOTOR_STATUS bits of one channel."""

    channel: int
    pot: int                  #: 16-bit pot ADC
    current: int              #: 16-bit motor-current ADC
    amp_fault: bool
    safety_amp_disable: bool
    disable_f_error: bool
    current_control_error: bool
    current_control: bool
    control_mode: ControlMode
    amp_enable_request: bool
    amp_status: bool          #: 1 = amplifier on
    seq: int


Message = Union[BoardControl, ChannelCommand, Status, Timestamp, EncoderFeedback, AdcFeedback]


class Signal(NamedTuple):
    """One field: attribute name, DBC signal name, start bit, length, kind.

    "board" and "const" fields are not message attributes: the codec writes the board ID
    (or ``const``) and rejects frames that carry another value.
    """

    attr: str
    name: str
    start: int
    length: int
    kind: Literal["uint", "bool", "sint", "mode", "board", "const"]
    const: int = 0            #: value of a "const" field


class MessageSpec(NamedTuple):
    """One message type: DBC name, type nibble, class, channel (0 = board-wide), fields."""

    name: str
    msg_type: int
    cls: type
    channel: int
    from_host: bool           #: direction host -> amp
    signals: tuple[Signal, ...]


_COMMAND_SIGNALS = (
    Signal("dac", "DAC", 0, 16, "uint"),
    Signal("valid", "VALID", 16, 1, "bool"),
    Signal("enable_mask", "AMP_ENABLE_MASK", 17, 1, "bool"),
    Signal("enable", "AMP_ENABLE", 18, 1, "bool"),
    Signal("control_mode", "CONTROL_MODE", 20, 4, "mode"),
)
_ENC_SIGNALS = (
    Signal("position", "ENC_POSITION", 0, 24, "uint"),
    Signal("overflow", "ENC_OVERFLOW", 24, 1, "bool"),
    Signal("velocity", "ENC_VELOCITY", 25, 23, "sint"),
)
# Bits 32-47 are MOTOR_STATUS bits 16-31 (firmware MotorChannelQLA.v); bit 46 (bit 30,
# amp_disable_error) exists on the DQLA only and stays reserved on a QLA.
_ADC_SIGNALS = (
    Signal("pot", "POT", 0, 16, "uint"),
    Signal("current", "MOTOR_CURRENT", 16, 16, "uint"),
    Signal("amp_fault", "AMP_FAULT", 32, 1, "bool"),
    Signal("safety_amp_disable", "SAFETY_AMP_DISABLE", 33, 1, "bool"),
    Signal("disable_f_error", "DISABLE_F_ERROR", 34, 1, "bool"),
    Signal("current_control_error", "CURRENT_CONTROL_ERROR", 35, 1, "bool"),
    Signal("current_control", "CURRENT_CONTROL", 36, 1, "bool"),
    Signal("control_mode", "CONTROL_MODE", 40, 4, "mode"),
    Signal("amp_enable_request", "AMP_ENABLE_REQUEST", 44, 1, "bool"),
    Signal("amp_status", "AMP_STATUS", 45, 1, "bool"),
)

MESSAGES: tuple[MessageSpec, ...] = (
    MessageSpec("QLA_BOARD_CONTROL", 0x1, BoardControl, 0, True, (
        Signal("power_enable_mask", "PWR_ENABLE_MASK", 0, 1, "bool"),
        Signal("power_enable", "PWR_ENABLE", 1, 1, "bool"),
        Signal("relay_mask", "SAFETY_RELAY_MASK", 2, 1, "bool"),
        Signal("relay", "SAFETY_RELAY", 3, 1, "bool"),
        Signal("watchdog_mask", "WATCHDOG_MASK", 4, 1, "bool"),
        Signal("watchdog_period", "WATCHDOG_PERIOD", 8, 16, "uint"),
    )),
    *(MessageSpec(f"QLA_COMMAND_CH{ch}", 0x1 + ch, ChannelCommand, ch, True, _COMMAND_SIGNALS)
      for ch in range(1, NUM_CHANNELS + 1)),
    # Bits 0-31 are the STATUS register bits 0-31 (firmware BoardRegs-QLA.v; docs/dvrk_protocol.md).
    MessageSpec("QLA_STATUS", 0x6, Status, 0, False, (
        Signal("amp_enabled", "AMP_ENABLED", 0, 4, "uint"),
        Signal("safety_amp_disable", "SAFETY_AMP_DISABLE", 4, 4, "uint"),
        Signal("amp_feedback", "AMP_FEEDBACK", 8, 4, "uint"),
        Signal("io_expander", "IO_EXPANDER", 12, 1, "bool"),
        Signal("safety_feedback", "SAFETY_FB", 14, 1, "bool"),
        Signal("motor_supply_fault", "MOTOR_SUPPLY_FAULT", 15, 1, "bool"),
        Signal("relay_on", "RELAY_ON", 16, 1, "bool"),
        Signal("relay_feedback", "RELAY_FB", 17, 1, "bool"),
        Signal("power_enable", "PWR_ENABLE", 18, 1, "bool"),
        Signal("mv_good", "MV_GOOD", 19, 1, "bool"),
        Signal("dout_cfg_bidir", "DOUT_CFG_BIDIR", 20, 1, "bool"),
        Signal("dout_cfg_valid", "DOUT_CFG_VALID", 21, 1, "bool"),
        Signal("quad_dac", "QUAD_DAC", 22, 1, "bool"),
        Signal("watchdog_timeout", "WATCHDOG_TIMEOUT", 23, 1, "bool"),
        Signal("board_id", "BOARD_ID", 24, 4, "board"),
        Signal("num_channels", "NUM_CHANNELS", 28, 4, "const", NUM_CHANNELS),
        Signal("cmd_seq_echo", "CMD_SEQ_ECHO", 32, 8, "uint"),
    )),
    MessageSpec("QLA_TIMESTAMP", 0x7, Timestamp, 0, False, (
        Signal("ticks", "TIMESTAMP", 0, 32, "uint"),
    )),
    *(MessageSpec(f"QLA_FEEDBACK_ENC_CH{ch}", 0x7 + ch, EncoderFeedback, ch, False, _ENC_SIGNALS)
      for ch in range(1, NUM_CHANNELS + 1)),
    *(MessageSpec(f"QLA_FEEDBACK_ADC_CH{ch}", 0xB + ch, AdcFeedback, ch, False, _ADC_SIGNALS)
      for ch in range(1, NUM_CHANNELS + 1)),
)
#: Signals present in every message, after the fields.
COMMON_SIGNALS = (Signal("seq", "SEQ", _SEQ_SHIFT, SEQ_BITS, "uint"),
                  Signal("crc", "CRC", 56, 8, "uint"))


def frame_id(msg_type: int, board_id: int) -> int:
    """11-bit CAN ID of message type ``msg_type`` (0..15) of board ``board_id`` (0..15)."""
    return (msg_type << 4) | board_id


# --- hand-written packers and unpackers ------------------------------------------------
# One pair per message class, kept in step with MESSAGES by tests/hil (cantools equivalence
# on every message). A packer returns the 48 field bits. `x >> width` is nonzero exactly
# when x is negative or too wide, and so is the OR of several same-width fields, so one
# test per width catches every bad field; the slow path `_field_error` then names it.
# `x >> n` raises TypeError for non-integers, which `_type_error` turns into a clear one.

def _pack_board_control(m: BoardControl) -> int:
    flags = m.power_enable_mask | m.power_enable | m.relay_mask | m.relay | m.watchdog_mask
    if (flags >> 1) | (m.watchdog_period >> 16):
        raise _field_error(m)
    return (m.power_enable_mask | m.power_enable << 1 | m.relay_mask << 2 | m.relay << 3
            | m.watchdog_mask << 4 | m.watchdog_period << 8)


def _pack_command(m: ChannelCommand) -> int:
    if (m.dac >> 16) | ((m.valid | m.enable_mask | m.enable | m.control_mode) >> 1):
        raise _field_error(m)
    return (m.dac | m.valid << 16 | m.enable_mask << 17 | m.enable << 18
            | m.control_mode << 20)


def _pack_status(m: Status) -> int:
    flags = (m.io_expander | m.safety_feedback | m.motor_supply_fault | m.relay_on
             | m.relay_feedback | m.power_enable | m.mv_good | m.dout_cfg_bidir
             | m.dout_cfg_valid | m.quad_dac | m.watchdog_timeout)
    masks = m.amp_enabled | m.safety_amp_disable | m.amp_feedback
    if (flags >> 1) | (masks >> 4) | (m.cmd_seq_echo >> 8):
        raise _field_error(m)
    return (m.amp_enabled | m.safety_amp_disable << 4 | m.amp_feedback << 8
            | m.io_expander << 12 | m.safety_feedback << 14 | m.motor_supply_fault << 15
            | m.relay_on << 16 | m.relay_feedback << 17 | m.power_enable << 18
            | m.mv_good << 19 | m.dout_cfg_bidir << 20 | m.dout_cfg_valid << 21
            | m.quad_dac << 22 | m.watchdog_timeout << 23 | m.cmd_seq_echo << 32)


def _pack_timestamp(m: Timestamp) -> int:
    if m.ticks >> 32:
        raise _field_error(m)
    return m.ticks


def _pack_encoder(m: EncoderFeedback) -> int:
    # Signed 23-bit velocity: in range iff velocity + 2**22 fits in 23 unsigned bits.
    if (m.position >> 24) | (m.overflow >> 1) | ((m.velocity + 0x400000) >> 23):
        raise _field_error(m)
    return m.position | m.overflow << 24 | (m.velocity & 0x7FFFFF) << 25


def _pack_adc(m: AdcFeedback) -> int:
    flags = (m.amp_fault | m.safety_amp_disable | m.disable_f_error | m.current_control_error
             | m.current_control | m.control_mode | m.amp_enable_request | m.amp_status)
    if ((m.pot | m.current) >> 16) | (flags >> 1):
        raise _field_error(m)
    return (m.pot | m.current << 16 | m.amp_fault << 32 | m.safety_amp_disable << 33
            | m.disable_f_error << 34 | m.current_control_error << 35
            | m.current_control << 36 | m.control_mode << 40 | m.amp_enable_request << 44
            | m.amp_status << 45)


def _mode(value: int, arbitration_id: int) -> ControlMode:
    mode = _MODE_BY_VALUE.get(value)
    if mode is None:
        raise FrameError("bad_field", arbitration_id, f"control mode {value} unknown")
    return mode


def _unpack_board_control(v: int, channel: int, seq: int, fid: int) -> BoardControl:
    return BoardControl(v & 1 == 1, v >> 1 & 1 == 1, v >> 2 & 1 == 1, v >> 3 & 1 == 1,
                        v >> 4 & 1 == 1, v >> 8 & 0xFFFF, seq)


def _unpack_command(v: int, channel: int, seq: int, fid: int) -> ChannelCommand:
    return ChannelCommand(channel, v & 0xFFFF, v >> 16 & 1 == 1, v >> 17 & 1 == 1,
                          v >> 18 & 1 == 1, _mode(v >> 20 & 0xF, fid), seq)


def _unpack_status(v: int, channel: int, seq: int, fid: int) -> Status:
    return Status(v & 0xF, v >> 4 & 0xF, v >> 8 & 0xF, v >> 12 & 1 == 1, v >> 14 & 1 == 1,
                  v >> 15 & 1 == 1, v >> 16 & 1 == 1, v >> 17 & 1 == 1, v >> 18 & 1 == 1,
                  v >> 19 & 1 == 1, v >> 20 & 1 == 1, v >> 21 & 1 == 1, v >> 22 & 1 == 1,
                  v >> 23 & 1 == 1, v >> 32 & 0xFF, seq)


def _unpack_timestamp(v: int, channel: int, seq: int, fid: int) -> Timestamp:
    return Timestamp(v & 0xFFFFFFFF, seq)


def _unpack_encoder(v: int, channel: int, seq: int, fid: int) -> EncoderFeedback:
    velocity = v >> 25 & 0x7FFFFF
    if velocity & 0x400000:
        velocity -= 0x800000
    return EncoderFeedback(channel, v & 0xFFFFFF, v >> 24 & 1 == 1, velocity, seq)


def _unpack_adc(v: int, channel: int, seq: int, fid: int) -> AdcFeedback:
    return AdcFeedback(channel, v & 0xFFFF, v >> 16 & 0xFFFF, v >> 32 & 1 == 1,
                       v >> 33 & 1 == 1, v >> 34 & 1 == 1, v >> 35 & 1 == 1,
                       v >> 36 & 1 == 1, _mode(v >> 40 & 0xF, fid), v >> 44 & 1 == 1,
                       v >> 45 & 1 == 1, seq)


_CODERS: dict[type, tuple[Callable[[Any], int], Callable[[int, int, int, int], Message]]] = {
    BoardControl: (_pack_board_control, _unpack_board_control),
    ChannelCommand: (_pack_command, _unpack_command),
    Status: (_pack_status, _unpack_status),
    Timestamp: (_pack_timestamp, _unpack_timestamp),
    EncoderFeedback: (_pack_encoder, _unpack_encoder),
    AdcFeedback: (_pack_adc, _unpack_adc),
}
_SPEC_BY_KEY = {(spec.cls, spec.channel): spec for spec in MESSAGES}


def _field_error(message: Message) -> ValueError:
    """Slow path: name the first field of ``message`` that does not fit its signal."""
    spec = _SPEC_BY_KEY[(type(message), getattr(message, "channel", 0))]
    values = dict(zip(message._fields, message))
    checks = [s for s in spec.signals if s.kind not in ("const", "board")]
    checks.append(COMMON_SIGNALS[0])
    for sig in checks:
        value = values[sig.attr]
        if sig.kind == "mode":
            if value not in _MODE_BY_VALUE:
                return ValueError(f"{spec.name}.{sig.attr} = {value!r}: not a ControlMode")
            continue
        low, high = ((-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1)
                     if sig.kind == "sint" else (0, (1 << sig.length) - 1))
        if not low <= value <= high:
            return ValueError(f"{spec.name}.{sig.attr} = {value!r} outside {low}..{high}")
    return ValueError(f"{spec.name}: invalid field values {message!r}")


def _type_error(message: Message) -> TypeError:
    """Slow path: name the first field of ``message`` that is not an integer."""
    for name, value in zip(message._fields, message):
        try:
            operator.index(value)
        except TypeError:
            return TypeError(f"{type(message).__name__}.{name} must be an integer, "
                             f"not {type(value).__name__}")
    return TypeError(f"{type(message).__name__}: fields must be integers")


Role = Literal["host", "amplifier", "monitor"]
#: each byte value as a 1-byte bytes object (the CRC byte appended to a payload)
_BYTE = tuple(bytes((i,)) for i in range(256))
#: NamedTuple construction from a tuple of all fields, as the generated __new__ does it
_new_tuple = tuple.__new__


class _Compiled(NamedTuple):
    spec: MessageSpec
    arbitration_id: int
    crc_state: int             # CRC register after the 2 ID bytes
    pack: Callable[[Any], int]                          # message -> field bits
    unpack: Callable[[int, int, int, int], Message]     # (bits, channel, seq, id) -> message
    consts: int                # board ID / channel count bits, pre-shifted
    const_mask: int
    reserved_mask: int


class QlaCanCodec:
    """Encoder/decoder of the frames of one QLA board.

    ``role`` restricts what ``decode`` accepts: the host receives only amp -> host frames,
    the amplifier only host -> amp frames, a monitor everything. Encoding is not restricted.
    """

    def __init__(self, board_id: int, role: Role = "monitor") -> None:
        board_id = operator.index(board_id)
        if not 0 <= board_id <= 0xF:
            raise ValueError(f"board_id must be 0..15, got {board_id}")
        if role not in ("host", "amplifier", "monitor"):
            raise ValueError(f"role must be 'host', 'amplifier' or 'monitor', got {role!r}")
        self.board_id = board_id
        self.role = role
        self._by_type: dict[int, _Compiled] = {}
        self._by_message: dict[tuple[type, int], _Compiled] = {}
        for spec in MESSAGES:
            compiled = self._compile(spec)
            self._by_type[spec.msg_type] = compiled
            self._by_message[(spec.cls, spec.channel)] = compiled
        #: the IDs that pass decode's ID checks (11-bit, known type, this board, a
        #: direction this role receives), each with its message: one lookup for the four
        self._receivable: dict[int, _Compiled] = {
            c.arbitration_id: c for c in self._by_type.values()
            if not ((role == "host" and c.spec.from_host)
                    or (role == "amplifier" and not c.spec.from_host))}

    def _compile(self, spec: MessageSpec) -> _Compiled:
        arbitration_id = frame_id(spec.msg_type, self.board_id)
        used = consts = const_mask = 0
        for sig in spec.signals:
            mask = ((1 << sig.length) - 1) << sig.start
            used |= mask
            if sig.kind in ("const", "board"):
                consts |= (sig.const if sig.kind == "const" else self.board_id) << sig.start
                const_mask |= mask
        pack, unpack = _CODERS[spec.cls]
        return _Compiled(spec, arbitration_id,
                         crc8_update(CRC8_INIT, arbitration_id.to_bytes(2, "big")),
                         pack, unpack, consts, const_mask,
                         ((1 << _FIELD_BITS) - 1) & ~used)

    # --- encode ------------------------------------------------------------------------
    def encode(self, message: Message) -> CanFrame:
        """Encode a message object; ``ValueError``/``TypeError`` name the offending field."""
        channel = message[0] if isinstance(message, (ChannelCommand, EncoderFeedback,
                                                     AdcFeedback)) else 0
        compiled = self._by_message.get((type(message), channel))
        if compiled is None:
            raise ValueError(f"cannot encode {type(message).__name__} with channel {channel!r}")
        try:
            bits = compiled.pack(message)
            seq = message[-1]
            if seq >> 8:
                raise _field_error(message)
        except TypeError:
            raise _type_error(message) from None
        payload = (bits | compiled.consts | seq << _SEQ_SHIFT).to_bytes(7, "little")
        crc = crc8_update7(compiled.crc_state, payload) ^ CRC8_XOROUT
        return CanFrame(compiled.arbitration_id, payload + _BYTE[crc])

    def encoder(self, cls: type, channel: int = 0) -> Callable[[Any], CanFrame]:
        """:meth:`encode` for messages of one kind (``cls``, and ``channel`` for the
        per-channel ones), without looking the kind up per message; same frames, same
        errors (a message of another kind goes through :meth:`encode`)."""
        compiled = self._by_message.get((cls, channel))
        if compiled is None:
            raise ValueError(f"cannot encode {cls.__name__} with channel {channel!r}")
        pack, consts, crc_state = compiled.pack, compiled.consts, compiled.crc_state
        arbitration_id, generic = compiled.arbitration_id, self.encode
        channeled = cls in (ChannelCommand, EncoderFeedback, AdcFeedback)

        def encode(message: Message) -> CanFrame:
            if type(message) is not cls or (channeled and message[0] != channel):
                return generic(message)
            try:
                bits = pack(message)
                seq = message[-1]
                if seq >> 8:
                    raise _field_error(message)
            except TypeError:
                raise _type_error(message) from None
            payload = (bits | consts | seq << _SEQ_SHIFT).to_bytes(7, "little")
            # CanFrame(arbitration_id, data) without its Python-level __new__
            return _new_tuple(CanFrame, (arbitration_id, payload + _BYTE[
                crc8_update7(crc_state, payload) ^ CRC8_XOROUT]))

        return encode

    # Keyword shortcuts for encode(); every optional field defaults to its inactive value.
    def encode_board_control(self, *, seq: int, power_enable_mask: bool = False,
                             power_enable: bool = False, relay_mask: bool = False,
                             relay: bool = False, watchdog_mask: bool = False,
                             watchdog_period: int = 0) -> CanFrame:
        return self.encode(BoardControl(power_enable_mask, power_enable, relay_mask, relay,
                                        watchdog_mask, watchdog_period, seq))

    def encode_command(self, channel: int, dac: int, *, seq: int, valid: bool = True,
                       enable_mask: bool = False, enable: bool = False,
                       control_mode: ControlMode = ControlMode.CURRENT) -> CanFrame:
        return self.encode(ChannelCommand(channel, dac, valid, enable_mask, enable,
                                          control_mode, seq))

    def encode_status(self, *, seq: int, cmd_seq_echo: int, amp_enabled: int = 0,
                      safety_amp_disable: int = 0, amp_feedback: int = 0,
                      io_expander: bool = False, safety_feedback: bool = False,
                      motor_supply_fault: bool = False, relay_on: bool = False,
                      relay_feedback: bool = False, power_enable: bool = False,
                      mv_good: bool = False, dout_cfg_bidir: bool = False,
                      dout_cfg_valid: bool = False, quad_dac: bool = False,
                      watchdog_timeout: bool = False) -> CanFrame:
        return self.encode(Status(amp_enabled, safety_amp_disable, amp_feedback, io_expander,
                                  safety_feedback, motor_supply_fault, relay_on,
                                  relay_feedback, power_enable, mv_good, dout_cfg_bidir,
                                  dout_cfg_valid, quad_dac, watchdog_timeout, cmd_seq_echo,
                                  seq))

    def encode_timestamp(self, ticks: int, *, seq: int) -> CanFrame:
        return self.encode(Timestamp(ticks, seq))

    def encode_encoder_feedback(self, channel: int, position: int, velocity: int, *,
                                seq: int, overflow: bool = False) -> CanFrame:
        return self.encode(EncoderFeedback(channel, position, overflow, velocity, seq))

    def encode_adc_feedback(self, channel: int, pot: int, current: int, *, seq: int,
                            amp_fault: bool = False, safety_amp_disable: bool = False,
                            disable_f_error: bool = False,
                            current_control_error: bool = False,
                            current_control: bool = False,
                            control_mode: ControlMode = ControlMode.CURRENT,
                            amp_enable_request: bool = False,
                            amp_status: bool = False) -> CanFrame:
        return self.encode(AdcFeedback(channel, pot, current, amp_fault, safety_amp_disable,
                                       disable_f_error, current_control_error,
                                       current_control, control_mode, amp_enable_request,
                                       amp_status, seq))

    # --- decode ------------------------------------------------------------------------
    def decode(self, arbitration_id: int, data: bytes | bytearray) -> Message:
        """Validate and decode one received frame.

        Checks, in this order: 11-bit ID, known message type, board, direction for this
        role, DLC, CRC, reserved bits and field values. An int ID this role receives and 8
        bytes of ``bytes`` pass the first five at once (one lookup); anything else goes
        through them one by one (:meth:`_checked`), which raises the first that fails.
        """
        compiled = self._receivable.get(arbitration_id) if type(arbitration_id) is int \
            else None
        if compiled is None or type(data) is not bytes or len(data) != DLC:
            compiled = self._checked(arbitration_id, data)
        if crc8_update7(compiled.crc_state, data) ^ CRC8_XOROUT != data[7]:
            raise FrameError("bad_crc", arbitration_id, f"{compiled.spec.name} CRC-8 mismatch")
        value = int.from_bytes(data[:7], "little")
        if value & compiled.reserved_mask:
            raise FrameError("bad_field", arbitration_id,
                             f"{compiled.spec.name} reserved bits set: "
                             f"{value & compiled.reserved_mask:#x}")
        if value & compiled.const_mask != compiled.consts:
            raise FrameError("bad_field", arbitration_id,
                             f"{compiled.spec.name} board ID / channel count fields disagree "
                             f"with the ID")
        return compiled.unpack(value, compiled.spec.channel, data[6], arbitration_id)

    def _checked(self, arbitration_id: int, data: bytes | bytearray) -> _Compiled:
        """decode's checks before the CRC, one by one: the message of ``arbitration_id``,
        or the TypeError / FrameError of the first check that fails."""
        if isinstance(arbitration_id, bool) or not isinstance(arbitration_id, int):
            raise TypeError(f"arbitration_id must be an int, not {type(arbitration_id).__name__}")
        if not isinstance(data, (bytes, bytearray)):
            raise TypeError(f"data must be bytes or bytearray, not {type(data).__name__}")
        if not 0 <= arbitration_id <= MAX_STANDARD_ID:
            raise FrameError("bad_id", arbitration_id, "not an 11-bit standard ID")
        compiled = self._by_type.get(arbitration_id >> 4)
        if compiled is None:
            raise FrameError("unknown_id", arbitration_id, "no such message type")
        if arbitration_id & 0xF != self.board_id:
            raise FrameError("wrong_board", arbitration_id,
                             f"board {arbitration_id & 0xF}, expected {self.board_id}")
        spec = compiled.spec
        if (self.role == "host" and spec.from_host) or (self.role == "amplifier"
                                                        and not spec.from_host):
            raise FrameError("wrong_direction", arbitration_id,
                             f"{spec.name} is not received by the {self.role}")
        if len(data) != DLC:
            raise FrameError("bad_dlc", arbitration_id, f"{len(data)} bytes, expected {DLC}")
        return compiled
