"""IO configuration of the PSM (``interfaces/psm_io.json``) and the wire conversions it defines.

The conversion chain is sawRobotIO1394's (jhu-saw/sawRobotIO1394 ``mtsRobot1394.cpp``):

* command:  effort (N·m | N) -> current (A) = effort · effort_to_current
            -> DAC bits = current · current_to_bits.scale + current_to_bits.offset,
            with the current limited to ±maximum_current;
* feedback: current (A) = ADC bits · bits_to_current.scale + bits_to_current.offset;
* encoder:  position = bits_to_position.offset + (counts − 0x800000) · bits_to_position.scale,
            velocity = bits_to_position.scale · (counts/s);
* pot:      position = (bits · bits_to_voltage.scale + bits_to_voltage.offset)
                       · voltage_to_position.scale + voltage_to_position.offset.

:func:`load_io_config` also reads real sawRobotIO1394 configuration files
(``"$version": "6"``, e.g. ``sawRobotIO1394-PSM1-28007.json``) through
:mod:`.sawrobotio_config`; the format is told from the file's keys.

Both the host adapter and the amplifier emulator use this module, so each conversion
exists in both directions. Conversions towards the wire reject NaN/inf with ``ValueError``
and report saturation in the returned :class:`Bits` instead of clamping silently.
"""
from __future__ import annotations

import json
import math
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from . import INTERFACES_DIR

DEFAULT_IO_CONFIG = INTERFACES_DIR / "psm_io.json"

#: FPGA system clock (jhu-cisst/mechatronics-software ``AmpIO.cpp``).
SYSCLK_HZ = 49.152e6
#: Watchdog tick = 256 sysclk periods = 5.208333 µs (firmware ``BoardRegs.v``).
WATCHDOG_TICK_S = 256.0 / SYSCLK_HZ
WATCHDOG_MAX_TICKS = 0xFFFF
#: 16-bit DAC and ADCs (``AmpIO.h``).
ADC_DAC_MAX = 0xFFFF
#: Nominal amplifier gain: 2**15 bits per 6.25 A full scale (dvrk-io-config-generator.py).
NOMINAL_BITS_PER_AMP = 2**15 / 6.25
FULL_SCALE_CURRENT_A = 6.25
#: 24-bit encoder counter preloaded at mid-range; bit 24 is the overflow flag (``AmpIO.h``, ``ENC_MIDRANGE``).
ENCODER_BITS = 24
ENCODER_MASK = (1 << ENCODER_BITS) - 1
ENCODER_MIDRANGE = 0x800000
#: Encoder period register: 26 bits of sysclk ticks for one full cycle = 4 counts (``AmpIO.h``).
ENCODER_PERIOD_MAX = (1 << 26) - 1
COUNTS_PER_ENCODER_CYCLE = 4

# Relative tolerance of the consistency checks between redundant config values: the
# reference quotes them rounded to 6-10 significant digits.
_CONSISTENCY_RTOL = 1e-4


class Bits(NamedTuple):
    """A value converted to wire bits; ``saturated`` tells that it had to be limited."""

    value: int
    saturated: bool


class EncoderRegister(NamedTuple):
    """Encoder position register: 24-bit counter (mid-range 0x800000) and overflow bit."""

    position: int
    overflow: bool


class EncoderPeriod(NamedTuple):
    """Encoder period register fields: ticks per full cycle, direction (1 = counting up)."""

    ticks: int
    direction: bool
    overflow: bool


def _finite(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return value


def _word(value: int, maximum: int, what: str) -> int:
    value = operator.index(value)
    if not 0 <= value <= maximum:
        raise ValueError(f"{what} must be 0..{maximum:#x}, got {value}")
    return value


@dataclass(frozen=True)
class Linear:
    """y = x · scale + offset."""

    scale: float
    offset: float = 0.0

    def apply(self, x: float) -> float:
        return x * self.scale + self.offset

    def invert(self, y: float) -> float:
        return (y - self.offset) / self.scale


@dataclass(frozen=True)
class ActuatorIo:
    """One PSM actuator: a motor on one QLA channel driving one joint (rad or m)."""

    name: str
    joint_type: str                      #: "revolute" (rad, N·m) or "prismatic" (m, N)
    channel: int                         #: QLA channel 1..4
    direction: int                       #: drive direction, ±1
    gear_ratio: float                    #: motor rad per joint rad (or per m)
    motor_torque_constant: float         #: Kt, N·m/A
    effort_to_current_scale: float       #: A per N·m (or per N)
    current_to_bits: Linear              #: DAC bits per A, DAC bits at 0 A
    bits_to_current: Linear              #: current-ADC A per bit, A
    maximum_current: float               #: A
    effort_limit: float                  #: N·m or N
    counts_per_turn: int                 #: encoder counts per motor turn
    bits_to_position: Linear             #: rad (or m) per count, rad (or m)
    pot_bits_to_voltage: Linear          #: V per pot-ADC bit, V
    pot_voltage_to_position: Linear      #: rad (or m) per V, rad (or m)
    pot_tolerance: float                 #: allowed |pot − encoder|, rad or m
    pot_latency_s: float                 #: for how long it may be exceeded, s

    # --- effort and current ------------------------------------------------------------
    def effort_to_current(self, effort: float) -> float:
        """Joint effort (N·m | N) -> motor current (A), unlimited."""
        return _finite(effort, f"{self.name} effort") * self.effort_to_current_scale

    def current_to_effort(self, current_a: float) -> float:
        """Motor current (A) -> joint effort (N·m | N)."""
        return current_a / self.effort_to_current_scale

    def current_to_dac(self, current_a: float) -> Bits:
        """Current (A) -> DAC bits, limited to ±maximum_current (flagged)."""
        return self._limited_dac(_finite(current_a, f"{self.name} current"))

    def _limited_dac(self, current_a: float) -> Bits:
        # current_a is a finite float here
        limit = self.maximum_current
        saturated = abs(current_a) > limit
        if saturated:
            current_a = math.copysign(limit, current_a)
        # In range by construction: load checks that ±maximum_current maps into 0..0xFFFF.
        return Bits(round(self.current_to_bits.apply(current_a)), saturated)

    def effort_to_dac(self, effort: float) -> Bits:
        """Joint effort (N·m | N) -> DAC bits; ``saturated`` if the current limit applied."""
        if type(effort) is float:
            # The host's every period: a finite float needs no conversion or check.
            current_a = effort * self.effort_to_current_scale
            if math.isfinite(current_a):
                return self._limited_dac(current_a)
        # Anything else is converted and checked (the ValueError names effort or current).
        return self.current_to_dac(self.effort_to_current(effort))

    def dac_to_current(self, bits: int) -> float:
        """DAC bits -> commanded current (A): the inverse of the command conversion."""
        return self.current_to_bits.invert(_word(bits, ADC_DAC_MAX, f"{self.name} DAC"))

    def dac_to_effort(self, bits: int) -> float:
        """DAC bits -> commanded joint effort (N·m | N)."""
        return self.current_to_effort(self.dac_to_current(bits))

    def adc_to_current(self, bits: int) -> float:
        """Current-ADC bits -> measured current (A)."""
        return self.bits_to_current.apply(_word(bits, ADC_DAC_MAX, f"{self.name} current ADC"))

    def current_to_adc(self, current_a: float) -> Bits:
        """Measured current (A) -> current-ADC bits, flagged if beyond the ADC range."""
        raw = self.bits_to_current.invert(_finite(current_a, f"{self.name} current"))
        return _adc_bits(raw)

    # --- encoder -----------------------------------------------------------------------
    def counts_to_position(self, counts: int) -> float:
        """Signed counts relative to the 0x800000 preload (unwrapped) -> joint position."""
        return self.bits_to_position.offset + operator.index(counts) * self.bits_to_position.scale

    def position_to_counts(self, position: float) -> int:
        """Joint position -> nearest signed count relative to the preload."""
        position = _finite(position, f"{self.name} position")
        return round(self.bits_to_position.invert(position))

    def encoder_to_position(self, register: int) -> float:
        """24-bit encoder register -> joint position, without unwrapping (see EncoderUnwrapper)."""
        register = _word(register, ENCODER_MASK, f"{self.name} encoder position")
        return self.counts_to_position(register - ENCODER_MIDRANGE)

    def position_to_encoder(self, position: float) -> EncoderRegister:
        """Joint position -> 24-bit register; ``overflow`` if outside the 24-bit range."""
        counts = self.position_to_counts(position)
        overflow = not -ENCODER_MIDRANGE <= counts < ENCODER_MIDRANGE
        return EncoderRegister((counts + ENCODER_MIDRANGE) & ENCODER_MASK, overflow)

    def counts_per_s_to_velocity(self, counts_per_s: float) -> float:
        """Encoder velocity (counts/s) -> joint velocity (rad/s | m/s)."""
        return counts_per_s * self.bits_to_position.scale

    def velocity_to_counts_per_s(self, velocity: float) -> float:
        """Joint velocity (rad/s | m/s) -> encoder velocity (counts/s)."""
        return _finite(velocity, f"{self.name} velocity") / self.bits_to_position.scale

    # --- potentiometer -----------------------------------------------------------------
    def pot_to_position(self, bits: int) -> float:
        """Pot-ADC bits -> joint position (rad | m)."""
        volts = self.pot_bits_to_voltage.apply(_word(bits, ADC_DAC_MAX, f"{self.name} pot ADC"))
        return self.pot_voltage_to_position.apply(volts)

    def position_to_pot(self, position: float) -> Bits:
        """Joint position -> pot-ADC bits, flagged if beyond the ADC range."""
        volts = self.pot_voltage_to_position.invert(_finite(position, f"{self.name} position"))
        return _adc_bits(self.pot_bits_to_voltage.invert(volts))


def _adc_bits(raw: float) -> Bits:
    bits = round(raw)
    if bits < 0:
        return Bits(0, True)
    if bits > ADC_DAC_MAX:
        return Bits(ADC_DAC_MAX, True)
    return Bits(bits, False)


def encoder_period_to_counts_per_s(ticks: int, direction: bool, overflow: bool,
                                   direction_change: bool = False) -> float:
    """Encoder period register -> velocity in counts/s.

    v = 4 counts / (ticks / 49.152 MHz), negative when the direction bit is 0, and 0 when
    the period overflowed (too slow to measure) or the direction just changed
    (mechatronics-software ``EncoderVelocity.cpp``, which also treats a zero period as one tick).
    """
    ticks = _word(ticks, ENCODER_PERIOD_MAX, "encoder period")
    if overflow or direction_change:
        return 0.0
    speed = COUNTS_PER_ENCODER_CYCLE * SYSCLK_HZ / max(ticks, 1)
    return speed if direction else -speed


def counts_per_s_to_encoder_period(counts_per_s: float) -> EncoderPeriod:
    """Velocity (counts/s) -> period register fields, as the FPGA would measure them."""
    counts_per_s = _finite(counts_per_s, "encoder velocity")
    direction = counts_per_s >= 0.0
    if counts_per_s == 0.0:
        return EncoderPeriod(ENCODER_PERIOD_MAX, direction, True)
    ticks = round(COUNTS_PER_ENCODER_CYCLE * SYSCLK_HZ / abs(counts_per_s))
    if ticks < 1:
        raise ValueError(f"encoder velocity {counts_per_s} counts/s is beyond what the "
                         f"{SYSCLK_HZ:.0f} Hz period counter can measure")
    if ticks > ENCODER_PERIOD_MAX:
        return EncoderPeriod(ENCODER_PERIOD_MAX, direction, True)
    return EncoderPeriod(ticks, direction, False)


class EncoderUnwrapper:
    """Host side: turns the wrapping 24-bit counter into unbounded counts relative to 0x800000.

    Assumes less than half a wrap (2**23 counts) between two updates; at 1.5 kHz that is
    12.6 G counts/s, far beyond any PSM motion.
    """

    def __init__(self) -> None:
        self._register: int | None = None
        self._counts = 0

    @property
    def counts(self) -> int:
        """Unwrapped signed counts relative to the preload (0 before the first update)."""
        return self._counts

    def reset(self) -> None:
        self._register = None
        self._counts = 0

    def update(self, register: int) -> int:
        """Feed one 24-bit register value; returns the unwrapped counts."""
        if type(register) is not int or not 0 <= register <= ENCODER_MASK:
            register = _word(register, ENCODER_MASK, "encoder position")   # or raise
        if self._register is None:
            self._counts = register - ENCODER_MIDRANGE
        else:
            half = ENCODER_MIDRANGE
            self._counts += ((register - self._register + half) & ENCODER_MASK) - half
        self._register = register
        return self._counts


@dataclass(frozen=True)
class BrakeIo:
    """A power-off brake driven by one QLA channel (sawRobotIO1394 ``brakes[]``).

    Currents in A, times in s; the Classic PSM has none (its joints are not braked).
    """

    board_id: int
    channel: int                         #: QLA channel 1..4 (= axis_id + 1)
    current_to_bits: Linear
    bits_to_current: Linear
    maximum_current: float
    release_current: float
    release_time_s: float
    released_current: float
    engaged_current: float


@dataclass(frozen=True)
class PsmIoConfig:
    """The whole IO configuration: one QLA board, three actuators (joints 1-3).

    A sawRobotIO1394 file also describes the actuators the project does not drive (the
    instrument's four on a Classic PSM): they are kept in ``idle_actuators`` with their
    board. ``notes`` lists, one line each, the values the loader had to derive or take
    from defaults because the file does not hold them.
    """

    name: str
    serial_number: str
    hardware_version: str
    board_id: int
    current_offsets: str                          #: "calibrated" or "nominal"
    watchdog_period_s: float
    current_safety_max_error_bits: int
    current_safety_duration_s: float
    current_safety_deadband_bits: tuple[int, int]  #: measured-current band where it is skipped
    current_safety_rail_margin_bits: int
    actuators: tuple[ActuatorIo, ...]
    #: (board id, actuator) of the actuators on the robot's boards that are not joints 1-3;
    #: each actuator's ``channel`` is its 1-based QLA channel on that board.
    idle_actuators: tuple[tuple[int, ActuatorIo], ...] = ()
    brakes: tuple[BrakeIo, ...] = ()
    notes: tuple[str, ...] = ()
    source_format: str = "fgds"                    #: "fgds" or "sawRobotIO1394"

    @property
    def watchdog_ticks(self) -> int:
        """Watchdog period in 5.208333 µs ticks (0x1680 = 5760 for 30 ms)."""
        return round(self.watchdog_period_s / WATCHDOG_TICK_S)

    @property
    def boards(self) -> tuple[int, ...]:
        """Sorted ids of the boards used by the joints, the idle actuators and the brakes."""
        ids = {self.board_id}
        ids.update(board for board, _ in self.idle_actuators)
        ids.update(brake.board_id for brake in self.brakes)
        return tuple(sorted(ids))


# --- loading ---------------------------------------------------------------------------

def _section(obj: Any, where: str, keys: set[str]) -> dict[str, Any]:
    """Check that ``obj`` is an object with exactly ``keys`` (plus "$..." comments)."""
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object, got {type(obj).__name__}")
    present = {k for k in obj if not k.startswith("$")}
    if missing := keys - present:
        raise ValueError(f"{where}: missing {sorted(missing)}")
    if unknown := present - keys:
        raise ValueError(f"{where}: unknown {sorted(unknown)}")
    return obj


def _number(obj: dict[str, Any], key: str, where: str) -> float:
    value = obj[key]
    try:
        number = float(value) if isinstance(value, (int, float)) else math.nan
    except OverflowError:                        # an integer beyond the float range
        number = math.inf
    if isinstance(value, bool) or not math.isfinite(number):
        raise ValueError(f"{where}.{key}: expected a finite number, got {_short(value)}")
    return number


def _short(value: Any) -> str:
    """repr() cut to one short line, for error messages about garbled files."""
    try:
        text = repr(value)
    except ValueError:                           # an integer of more than 4300 digits
        return f"<{type(value).__name__} too long to show>"
    return text if len(text) <= 60 else text[:57] + "..."


def _integer(obj: dict[str, Any], key: str, where: str, low: int, high: int) -> int:
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{where}.{key}: expected an integer {low}..{high}, got {_short(value)}")
    return value


def _string(obj: dict[str, Any], key: str, where: str, choices: tuple[str, ...] = ()) -> str:
    value = obj[key]
    if not isinstance(value, str) or (choices and value not in choices):
        expected = f"one of {choices}" if choices else "a string"
        raise ValueError(f"{where}.{key}: expected {expected}, got {_short(value)}")
    return value


def _linear(obj: Any, where: str, with_offset: bool = True) -> Linear:
    section = _section(obj, where, {"scale", "offset"} if with_offset else {"scale"})
    scale = _number(section, "scale", where)
    if scale == 0.0:
        raise ValueError(f"{where}.scale must not be 0")
    return Linear(scale, _number(section, "offset", where) if with_offset else 0.0)


def _consistent(where: str, what: str, value: float, expected: float) -> None:
    if not math.isclose(value, expected, rel_tol=_CONSISTENCY_RTOL):
        raise ValueError(f"{where}: {what} = {value!r} disagrees with {expected!r} "
                         f"derived from the other values")


def _actuator(obj: Any, where: str) -> ActuatorIo:
    top = _section(obj, where, {"name", "joint_type", "channel", "drive", "encoder",
                                "potentiometer"})
    w_drive, w_enc, w_pot = f"{where}.drive", f"{where}.encoder", f"{where}.potentiometer"
    drive = _section(top["drive"], w_drive, {
        "direction", "gear_ratio", "motor_torque_constant", "effort_to_current",
        "current_to_bits", "bits_to_current", "maximum_current", "effort_limit"})
    encoder = _section(top["encoder"], w_enc, {"counts_per_turn", "bits_to_position"})
    pot = _section(top["potentiometer"], w_pot,
                   {"bits_to_voltage", "voltage_to_position", "tolerance"})
    tolerance = _section(pot["tolerance"], f"{w_pot}.tolerance", {"distance", "latency_s"})

    direction = _integer(drive, "direction", w_drive, -1, 1)
    if direction == 0:
        raise ValueError(f"{w_drive}.direction must be -1 or +1")
    act = ActuatorIo(
        name=_string(top, "name", where),
        joint_type=_string(top, "joint_type", where, ("revolute", "prismatic")),
        channel=_integer(top, "channel", where, 1, 4),
        direction=direction,
        gear_ratio=_number(drive, "gear_ratio", w_drive),
        motor_torque_constant=_number(drive, "motor_torque_constant", w_drive),
        effort_to_current_scale=_linear(drive["effort_to_current"], f"{w_drive}.effort_to_current",
                                  with_offset=False).scale,
        current_to_bits=_linear(drive["current_to_bits"], f"{w_drive}.current_to_bits"),
        bits_to_current=_linear(drive["bits_to_current"], f"{w_drive}.bits_to_current"),
        maximum_current=_number(drive, "maximum_current", w_drive),
        effort_limit=_number(drive, "effort_limit", w_drive),
        counts_per_turn=_integer(encoder, "counts_per_turn", w_enc, 1, 1 << 30),
        bits_to_position=_linear(encoder["bits_to_position"], f"{w_enc}.bits_to_position"),
        pot_bits_to_voltage=_linear(pot["bits_to_voltage"], f"{w_pot}.bits_to_voltage"),
        pot_voltage_to_position=_linear(pot["voltage_to_position"],
                                        f"{w_pot}.voltage_to_position"),
        pot_tolerance=_number(tolerance, "distance", f"{w_pot}.tolerance"),
        pot_latency_s=_number(tolerance, "latency_s", f"{w_pot}.tolerance"),
    )
    _check_actuator(act, w_drive, w_enc)
    return act


def _check_actuator(act: ActuatorIo, w_drive: str, w_enc: str) -> None:
    """The redundant values must agree (dvrk-io-config-generator.py formulas): a typo in
    one of them would otherwise silently scale a command or a measurement."""
    direction = act.direction
    for key, value in (("gear_ratio", act.gear_ratio),
                       ("motor_torque_constant", act.motor_torque_constant)):
        if not value > 0.0:
            raise ValueError(f"{w_drive}.{key} must be > 0, got {value!r}")
    if not 0.0 < act.maximum_current <= FULL_SCALE_CURRENT_A:
        raise ValueError(f"{w_drive}.maximum_current must be in (0, {FULL_SCALE_CURRENT_A}] A")
    _consistent(w_drive, "effort_to_current.scale", act.effort_to_current_scale,
                1.0 / (act.gear_ratio * act.motor_torque_constant))
    _consistent(w_drive, "current_to_bits.scale", act.current_to_bits.scale,
                direction * NOMINAL_BITS_PER_AMP)
    _consistent(w_drive, "bits_to_current.scale", act.bits_to_current.scale,
                1.0 / act.current_to_bits.scale)
    _consistent(w_drive, "effort_limit", act.effort_limit,
                act.maximum_current / act.effort_to_current_scale)
    _consistent(w_enc, "bits_to_position.scale", act.bits_to_position.scale,
                direction * 2.0 * math.pi / (act.counts_per_turn * act.gear_ratio))
    for current in (-act.maximum_current, act.maximum_current):
        if not 0 <= act.current_to_bits.apply(current) <= ADC_DAC_MAX:
            raise ValueError(f"{w_drive}: {current} A maps outside the 16-bit DAC range")


def read_json(path: Path) -> Any:
    """Parse a JSON file; a file that is not JSON gives a one-line ValueError naming it.

    Like jsoncpp (which sawRobotIO1394 uses), ``//`` and ``/* */`` comments are accepted.
    OSError (missing or unreadable file) is left to the caller.
    """
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
        try:
            return json.loads(text)
        except json.JSONDecodeError as error:
            stripped = _strip_comments(text)
            if stripped == text:
                raise
            try:
                return json.loads(stripped)
            except json.JSONDecodeError:
                raise error from None
    except UnicodeDecodeError as error:
        raise ValueError(f"{path.name}: not UTF-8 text (byte {error.start})") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path.name}: not valid JSON: {error.msg} at line {error.lineno} "
                         f"column {error.colno}") from None
    except (ValueError, RecursionError) as error:    # e.g. a 5000-digit integer, deep nesting
        raise ValueError(f"{path.name}: not valid JSON: {str(error).splitlines()[0]}") from None


def _strip_comments(text: str) -> str:
    """``text`` with ``//`` and ``/* */`` comments outside strings replaced by spaces."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
        elif text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def is_sawrobotio_document(doc: Any) -> bool:
    """A sawRobotIO1394 configuration has a top-level ``"$version"`` and ``"robots"``;
    one of the two is enough to route the file to that loader (for its error messages)."""
    return isinstance(doc, dict) and ("$version" in doc or "robots" in doc)


def load_io_config(path: str | Path | None = None) -> PsmIoConfig:
    """Load and validate an IO configuration (default: ``interfaces/psm_io.json``).

    Two formats: the project's own (``psm_io.json``) and sawRobotIO1394 ``"$version": "6"``
    files (:func:`.sawrobotio_config.load_sawrobotio_config`), told apart by
    :func:`is_sawrobotio_document`. A bad file gives a one-line ValueError naming the file
    and the key.
    """
    path = Path(path) if path is not None else DEFAULT_IO_CONFIG
    doc = read_json(path)
    if is_sawrobotio_document(doc):
        from .sawrobotio_config import sawrobotio_config_from_document
        return sawrobotio_config_from_document(doc, path.name)
    return _fgds_config(doc, path.name)


def _fgds_config(doc: Any, where: str) -> PsmIoConfig:
    """The project's own format, ``interfaces/psm_io.json``."""
    top = _section(doc, where, {
        "name", "serial_number", "hardware_version", "board_id", "current_offsets",
        "watchdog_period_s", "current_safety_check", "actuators"})
    w_safety = f"{where}.current_safety_check"
    safety = _section(top["current_safety_check"], w_safety, {
        "max_error_bits", "duration_s", "measured_deadband_bits", "rail_margin_bits"})
    band = safety["measured_deadband_bits"]
    if (not isinstance(band, list) or len(band) != 2
            or not all(isinstance(b, int) and 0 <= b <= ADC_DAC_MAX for b in band)
            or band[0] >= band[1]):
        raise ValueError(f"{w_safety}.measured_deadband_bits: expected [low, high] bits")
    watchdog = _number(top, "watchdog_period_s", where)
    longest = WATCHDOG_MAX_TICKS * WATCHDOG_TICK_S
    if not 0.0 <= watchdog <= longest:
        raise ValueError(f"{where}.watchdog_period_s must be 0..{longest:.6f} s")
    if not isinstance(top["actuators"], list) or not top["actuators"]:
        raise ValueError(f"{where}.actuators: expected a non-empty list")
    actuators = tuple(_actuator(a, f"{where}.actuators[{i}]")
                      for i, a in enumerate(top["actuators"]))
    channels = [a.channel for a in actuators]
    if len(set(channels)) != len(channels):
        raise ValueError(f"{where}.actuators: duplicate channels {channels}")
    duration = _number(safety, "duration_s", w_safety)
    if duration <= 0.0:
        raise ValueError(f"{w_safety}.duration_s must be > 0")
    return PsmIoConfig(
        name=_string(top, "name", where),
        serial_number=_string(top, "serial_number", where),
        hardware_version=_string(top, "hardware_version", where),
        board_id=_integer(top, "board_id", where, 0, 15),
        current_offsets=_string(top, "current_offsets", where, ("calibrated", "nominal")),
        watchdog_period_s=watchdog,
        current_safety_max_error_bits=_integer(safety, "max_error_bits", w_safety, 1, ADC_DAC_MAX),
        current_safety_duration_s=duration,
        current_safety_deadband_bits=(band[0], band[1]),
        current_safety_rail_margin_bits=_integer(safety, "rail_margin_bits", w_safety, 0,
                                                 ADC_DAC_MAX),
        actuators=actuators,
    )
