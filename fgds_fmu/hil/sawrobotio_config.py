"""sawRobotIO1394 IO configuration files (``"$version": "6"``) as a :class:`PsmIoConfig`.

Real dVRK arms are described by files such as ``sawRobotIO1394-PSM1-28007.json``
(dvrk-config/dvrk_config_jhu, folder ``jhu-dVRK/``), written by ``dvrk-io-config-generator.py``
(jhu-dvrk/sawIntuitiveResearchKit, ``core/applications/io-config-generator/``) and read by
jhu-saw/sawRobotIO1394. The keys and which of them have defaults are the members of
``core/components/code/osaConfiguration1394.cdg`` there; ``mtsRobotIO1394.cpp`` checks
``$id`` and ``$version``; ``mtsRobot1394.cpp`` uses the values. Keys the format does not
define (``actuator_id``, ``$comment``...) are ignored, as sawRobotIO1394 ignores them.

What becomes what
-----------------
* The robot: the first one named ``PSM...`` whose actuators 0-2 are REVOLUTE, REVOLUTE,
  PRISMATIC (yaw, pitch, insertion). Only QLA1 hardware (the board the project emulates)
  with analog potentiometers is accepted.
* Actuators 0-2 are the three joints; they must sit on one board (``board_id``). Every
  other actuator (the instrument's four on a Classic PSM: board 6 axis 3, board 7 axes
  0-2) becomes an ``idle_actuator``, named ``actuator_<index>`` as mtsRobot1394 names them.
* ``axis_id`` is 0-based, the project's QLA channels are 1-based: channel = axis_id + 1.
* ``potentiometers.tolerances[i]`` belongs to actuator ``i`` (mtsRobot1394::CheckState
  walks both lists together, ignoring the tolerances' ``axis_id``).
* Drive direction: the sign of ``current_to_bits.scale`` (the generator writes
  direction * 2**15 / 6.25); the encoder's sign must be the same (Classic PSM).
* Effort limit: ``maximum_current / effort_to_current.scale`` (mtsRobot1394::Configure).

What the file does not hold -- watchdog period, current safety check, joint names, gear
ratio, motor torque constant, encoder counts per turn -- is taken from the project's
defaults (``interfaces/psm_io.json``) or derived from the file, and each choice is one line
of :attr:`PsmIoConfig.notes`. For a joint, gear ratio, torque constant, counts per turn and
effort limit are psm_io.json's when they agree with the file's conversions (to the
relative 1e-4 the project's consistency checks use), otherwise derived from the file with
psm_io.json's torque constant.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import AbstractSet, Any

from .io_config import (
    ADC_DAC_MAX,
    DEFAULT_IO_CONFIG,
    ActuatorIo,
    BrakeIo,
    Linear,
    PsmIoConfig,
    _check_actuator,
    _CONSISTENCY_RTOL,
    _integer,
    _number,
    _short,
    _string,
    load_io_config,
    read_json,
)

#: ``$id`` and ``$version`` that mtsRobotIO1394::Configure requires.
SAWROBOTIO_ID = "saw-robot-io.schema.json"
SAWROBOTIO_VERSION = "6"
#: sawRobotIO1394::WatchdogTimeout (sawRobotIO1394ForwardDeclarations.h), used when the
#: system configuration does not set one; the IO file never holds it.
DEFAULT_WATCHDOG_PERIOD_S = 0.030
#: Axes of one QLA1 board (dvrk-io-config-generator.py getActuatorsPerBoard).
QLA1_AXES = 4
PSM_JOINT_TYPES = ("REVOLUTE", "REVOLUTE", "PRISMATIC")
NOMINAL_CURRENT_OFFSET_BITS = 2**15
_VELOCITY_SOURCES = ("FIRMWARE", "SOFTWARE")


def load_sawrobotio_config(path: str | Path, *,
                           defaults: PsmIoConfig | None = None) -> PsmIoConfig:
    """Load the PSM of a sawRobotIO1394 ``"$version": "6"`` file.

    ``defaults`` supplies what the file does not hold (default: ``interfaces/psm_io.json``).
    A bad file gives a one-line ValueError naming the file and the key; OSError (missing
    file) is left to the caller.
    """
    path = Path(path)
    return sawrobotio_config_from_document(read_json(path), path.name, defaults=defaults)


def sawrobotio_config_from_document(doc: Any, where: str, *,
                                    defaults: PsmIoConfig | None = None) -> PsmIoConfig:
    """:func:`load_sawrobotio_config` of an already parsed file; ``where`` names it."""
    top = _object(doc, where, {"$version", "robots"})
    version = top["$version"]
    # jsoncpp's asString() turns the number 6 into "6", so sawRobotIO1394 accepts both.
    if isinstance(version, bool) or str(version) != SAWROBOTIO_VERSION:
        raise ValueError(f"{where}.$version: expected \"{SAWROBOTIO_VERSION}\", "
                         f"got {_short(version)}")
    if "$id" not in top:
        hint = (" (the key is spelt \"$id:\" here, as some dvrk-io-config-generator.py "
                "versions write it)" if "$id:" in top else "")
        raise ValueError(f"{where}.$id: missing, sawRobotIO1394 requires "
                         f"\"{SAWROBOTIO_ID}\"{hint}")
    if top["$id"] != SAWROBOTIO_ID:
        raise ValueError(f"{where}.$id: expected \"{SAWROBOTIO_ID}\", got {_short(top['$id'])}")
    robots = _list(top, "robots", where)
    index = _find_psm(robots, f"{where}.robots")
    if defaults is None:
        defaults = load_io_config(DEFAULT_IO_CONFIG)
    return _Robot(robots[index], f"{where}.robots[{index}]", defaults).config()


# --- generic readers -------------------------------------------------------------------

def _object(obj: Any, where: str, required: AbstractSet[str] = frozenset()) -> dict[str, Any]:
    """``obj`` must be an object holding ``required``; other keys are ignored (as upstream)."""
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object, got {type(obj).__name__}")
    if missing := required - obj.keys():
        raise ValueError(f"{where}: missing {sorted(missing)}")
    return obj


def _list(obj: dict[str, Any], key: str, where: str) -> list[Any]:
    value = obj[key]
    if not isinstance(value, list):
        raise ValueError(f"{where}.{key}: expected a list, got {type(value).__name__}")
    return value


def _linear(obj: dict[str, Any], key: str, where: str, zero_ok: bool = False) -> Linear:
    """osaLinearFunction: scale and offset, both defaulting to 0."""
    w = f"{where}.{key}"
    section = _object(obj[key], w)
    scale = _number(section, "scale", w) if "scale" in section else 0.0
    offset = _number(section, "offset", w) if "offset" in section else 0.0
    if scale == 0.0 and not zero_ok:
        raise ValueError(f"{w}.scale: missing or 0 (sawRobotIO1394's default is 0)")
    return Linear(scale, offset)


def _find_psm(robots: list[Any], where: str) -> int:
    names = []
    for i, robot in enumerate(robots):
        robot = _object(robot, f"{where}[{i}]")
        name = robot.get("name")
        names.append(name if isinstance(name, str) else _short(name))
        actuators = robot.get("actuators")
        if not (isinstance(name, str) and name.startswith("PSM")
                and isinstance(actuators, list) and len(actuators) >= 3):
            continue
        types = tuple(a.get("joint_type") if isinstance(a, dict) else None
                      for a in actuators[:3])
        if types == PSM_JOINT_TYPES:
            return i
    raise ValueError(f"{where}: no PSM robot (named PSM..., actuators 0-2 "
                     f"{'/'.join(PSM_JOINT_TYPES)}) among {names}")


def _near(value: float, expected: float) -> bool:
    return math.isclose(value, expected, rel_tol=_CONSISTENCY_RTOL)


# --- the robot -------------------------------------------------------------------------

class _Robot:
    """One pass over the selected robot, collecting the notes on the way."""

    def __init__(self, robot: Any, where: str, defaults: PsmIoConfig) -> None:
        self.where = where
        self.robot = _object(robot, where, {"name", "serial_number", "number_of_actuators",
                                            "actuators", "number_of_brakes"})
        self.defaults = defaults
        self.notes: list[str] = []

    def config(self) -> PsmIoConfig:
        robot, where, defaults = self.robot, self.where, self.defaults
        name = _string(robot, "name", where)
        serial = _string(robot, "serial_number", where)
        if "hardware_version" in robot:
            hardware = _string(robot, "hardware_version", where)
            if hardware != "QLA1":
                raise ValueError(f"{where}.hardware_version: expected \"QLA1\" (the board "
                                 f"the project emulates), got {_short(hardware)}")
        else:
            hardware = "QLA1"
            self.notes.append("hardware_version: not in the file (sawRobotIO1394 default "
                              "undefined), taken as QLA1, the board the project emulates")
        entries = _list(robot, "actuators", where)
        brakes_raw = _list(robot, "brakes", where) if "brakes" in robot else []
        for key, items in (("number_of_actuators", entries), ("number_of_brakes", brakes_raw)):
            count = _integer(robot, key, where, 0, 1 << 16)
            if count != len(items):
                raise ValueError(f"{where}.{key}: {count}, but the file lists {len(items)}")
        tolerances = self._tolerances(len(entries))

        used: dict[tuple[int, int], str]
        actuators, idle, used = [], [], {}
        joint_board = -1
        for i, entry in enumerate(entries):
            w = f"{where}.actuators[{i}]"
            try:
                board, act = self._actuator(entry, w, i, tolerances[i])
            except ArithmeticError as error:      # extreme values, e.g. a scale of 1e-320
                raise ValueError(f"{w}: values out of range ({error})") from None
            self._claim(used, board, act.channel, w)
            if i < 3:
                if i > 0 and board != joint_board:
                    raise ValueError(f"{w}.board_id: {board}, but actuator 0 is on board "
                                     f"{joint_board}: joints 1-3 must share one board")
                joint_board = board
                actuators.append(act)
            else:
                idle.append((board, act))
        brakes = []
        for i, entry in enumerate(brakes_raw):
            w = f"{where}.brakes[{i}]"
            brake = self._brake(entry, w)
            self._claim(used, brake.board_id, brake.channel, w)
            brakes.append(brake)

        offsets = [a.current_to_bits.offset for a in actuators]
        if all(o == NOMINAL_CURRENT_OFFSET_BITS for o in offsets):
            current_offsets = "nominal"
            self.notes.append("current_offsets: nominal (joints' current_to_bits.offset "
                              "= 32768; sawRobotIO1394 refuses an arm whose offsets are all "
                              "equal until they are calibrated)")
        else:
            current_offsets = "calibrated"
            self.notes.append("current_offsets: calibrated (joints' current_to_bits.offset "
                              "differ from 32768)")
        self.notes.append(f"watchdog_period_s: not in the file (set by the dVRK system "
                          f"configuration), default {DEFAULT_WATCHDOG_PERIOD_S:.3f} s "
                          f"(sawRobotIO1394 WatchdogTimeout)")
        low, high = defaults.current_safety_deadband_bits
        self.notes.append(
            f"current_safety_check: not in the file (FPGA firmware), psm_io.json values: "
            f"|measured| beyond |command| + {defaults.current_safety_max_error_bits} bits for "
            f"{defaults.current_safety_duration_s:g} s, skipped for measured {low}..{high} "
            f"bits or within {defaults.current_safety_rail_margin_bits} bits of a rail")
        return PsmIoConfig(
            name=name,
            serial_number=serial,
            hardware_version=hardware,
            board_id=joint_board,
            current_offsets=current_offsets,
            watchdog_period_s=DEFAULT_WATCHDOG_PERIOD_S,
            current_safety_max_error_bits=defaults.current_safety_max_error_bits,
            current_safety_duration_s=defaults.current_safety_duration_s,
            current_safety_deadband_bits=defaults.current_safety_deadband_bits,
            current_safety_rail_margin_bits=defaults.current_safety_rail_margin_bits,
            actuators=tuple(actuators),
            idle_actuators=tuple(idle),
            brakes=tuple(brakes),
            notes=tuple(self.notes),
            source_format="sawRobotIO1394",
        )

    @staticmethod
    def _claim(used: dict[tuple[int, int], str], board: int, channel: int, where: str) -> None:
        if (board, channel) in used:
            raise ValueError(f"{where}: board {board} axis {channel - 1} is already used by "
                             f"{used[board, channel]}")
        used[board, channel] = where.rsplit(".", 1)[-1]

    @staticmethod
    def _place(entry: dict[str, Any], where: str) -> tuple[int, int]:
        """(board id, 1-based channel) from board_id and the 0-based axis_id."""
        if "axis_id" not in entry:
            raise ValueError(f"{where}: missing ['axis_id'] (sawRobotIO1394's default -1 "
                             f"is no axis)")
        board = _integer(entry, "board_id", where, 0, 15)
        axis = _integer(entry, "axis_id", where, 0, QLA1_AXES - 1)
        return board, axis + 1

    def _tolerances(self, count: int) -> list[tuple[float, float]]:
        """(distance, latency) per actuator, from ``potentiometers``."""
        where = f"{self.where}.potentiometers"
        if "potentiometers" not in self.robot:
            raise ValueError(f"{where}: missing (an analog-potentiometer PSM needs "
                             f"potentiometers_type and tolerances)")
        pots = _object(self.robot["potentiometers"], where, {"potentiometers_type"})
        kind = _string(pots, "potentiometers_type", where)
        if kind != "ANALOG":
            raise ValueError(f"{where}.potentiometers_type: expected \"ANALOG\" (the QLA1 "
                             f"pot inputs), got {_short(kind)}")
        raw = _list(pots, "tolerances", where) if "tolerances" in pots else []
        if len(raw) < count:
            raise ValueError(f"{where}.tolerances: {len(raw)} entries for {count} actuators "
                             f"(sawRobotIO1394 needs one per actuator)")
        out = []
        for i, entry in enumerate(raw[:count]):
            w = f"{where}.tolerances[{i}]"
            entry = _object(entry, w, {"distance", "latency"})
            distance, latency = _number(entry, "distance", w), _number(entry, "latency", w)
            if distance < 0.0 or latency < 0.0:
                raise ValueError(f"{w}: distance and latency must be >= 0")
            if "axis_id" in entry and entry["axis_id"] != i:
                self.notes.append(f"potentiometers.tolerances[{i}].axis_id: "
                                  f"{_short(entry['axis_id'])} ignored, the tolerance applies "
                                  f"to actuator {i} (sawRobotIO1394 matches them by position)")
            out.append((distance, latency))
        return out

    def _actuator(self, entry: Any, where: str, index: int,
                  tolerance: tuple[float, float]) -> tuple[int, ActuatorIo]:
        entry = _object(entry, where, {"board_id", "drive", "joint_type", "encoder",
                                       "potentiometer"})
        board, channel = self._place(entry, where)
        joint_type = _string(entry, "joint_type", where, ("REVOLUTE", "PRISMATIC"))
        w_drive, w_enc, w_pot = f"{where}.drive", f"{where}.encoder", f"{where}.potentiometer"
        drive = _object(entry["drive"], w_drive, {"current_to_bits", "bits_to_current",
                                                  "effort_to_current", "maximum_current"})
        encoder = _object(entry["encoder"], w_enc, {"bits_to_position", "position_limits_soft",
                                                    "velocity_source"})
        pot = _object(entry["potentiometer"], w_pot, {"bits_to_voltage",
                                                      "voltage_to_position"})
        effort_to_current = _linear(drive, "effort_to_current", w_drive)
        if effort_to_current.offset != 0.0:
            raise ValueError(f"{w_drive}.effort_to_current.offset: must be 0 (sawRobotIO1394 "
                             f"uses the scale only)")
        current_to_bits = _linear(drive, "current_to_bits", w_drive)
        bits_to_current = _linear(drive, "bits_to_current", w_drive)
        maximum_current = _number(drive, "maximum_current", w_drive)
        bits_to_position = _linear(encoder, "bits_to_position", w_enc)
        limits = _object(encoder["position_limits_soft"], f"{w_enc}.position_limits_soft",
                         {"lower", "upper"})
        lower = _number(limits, "lower", f"{w_enc}.position_limits_soft")
        upper = _number(limits, "upper", f"{w_enc}.position_limits_soft")
        if lower > upper:
            raise ValueError(f"{w_enc}.position_limits_soft: lower {lower} > upper {upper}")
        _string(encoder, "velocity_source", w_enc, _VELOCITY_SOURCES)
        pot_bits_to_voltage = _linear(pot, "bits_to_voltage", w_pot)
        pot_voltage_to_position = _linear(pot, "voltage_to_position", w_pot)

        direction = 1 if current_to_bits.scale > 0 else -1
        if (bits_to_position.scale > 0) != (direction > 0):
            raise ValueError(f"{w_enc}.bits_to_position.scale: sign differs from "
                             f"drive.current_to_bits.scale (the drive direction); the project "
                             f"needs equal encoder and drive directions (Classic PSM)")
        if effort_to_current.scale < 0.0:
            raise ValueError(f"{w_drive}.effort_to_current.scale: must be > 0 (the drive "
                             f"direction is in current_to_bits.scale)")
        # What the file holds about the mechanics: Kt * gear = 1 / effort_to_current.scale,
        # counts_per_turn * gear = 2 pi / |bits_to_position.scale| (generator formulas).
        kt_gear = 1.0 / effort_to_current.scale
        counts_per_rad = 2.0 * math.pi / abs(bits_to_position.scale)
        effort_limit = maximum_current * kt_gear          # mtsRobot1394::Configure EffortMax
        default = (self.defaults.actuators[index]
                   if index < min(3, len(self.defaults.actuators)) else None)
        if default is not None and default.joint_type != joint_type.lower():
            raise ValueError(f"{where}.joint_type: {joint_type}, but joint {index + 1} of the "
                             f"defaults is {default.joint_type}")
        name = default.name if default is not None else f"actuator_{index}"
        torque_constant = (default or self.defaults.actuators[0]).motor_torque_constant
        taken: list[str] = []
        if (default is not None and _near(default.motor_torque_constant * default.gear_ratio,
                                          kt_gear)
                and _near(default.counts_per_turn * default.gear_ratio, counts_per_rad)):
            gear, counts = default.gear_ratio, default.counts_per_turn
            taken += [f"gear_ratio {gear:g}", f"motor_torque_constant {torque_constant:g} N·m/A",
                      f"counts_per_turn {counts}"]
            derived = []
        else:
            gear = kt_gear / torque_constant
            per_turn = counts_per_rad / gear
            if not (math.isfinite(gear) and gear > 0.0 and 1.0 <= per_turn <= 1 << 30):
                raise ValueError(f"{w_enc}.bits_to_position.scale: {bits_to_position.scale!r}"
                                 f" with effort_to_current.scale {effort_to_current.scale!r} "
                                 f"gives {per_turn:.6g} counts per motor turn")
            counts = round(per_turn)
            derived = [f"gear_ratio {gear:.6g}", f"counts_per_turn {counts}"]
        if default is not None and _near(default.effort_limit, effort_limit):
            effort_limit = default.effort_limit
            taken.append(f"effort_limit {effort_limit:.7g}")
        else:
            derived.append(f"effort_limit {effort_limit:.7g} (maximum_current / "
                           f"effort_to_current.scale)")
        if default is not None:
            line = f"{name} (actuator {index}): name"
            if taken:
                line += f", {', '.join(taken)}"
            line += " from psm_io.json"
            if taken:
                line += " (they agree with the file's conversions)"
        else:
            line = (f"{name} (idle, board {board} axis {channel - 1}): motor_torque_constant "
                    f"{torque_constant:g} N·m/A from psm_io.json")
        if derived:
            line += f"; derived from the file: {', '.join(derived)}"
        self.notes.append(line)
        act = ActuatorIo(
            name=name,
            joint_type=joint_type.lower(),
            channel=channel,
            direction=direction,
            gear_ratio=gear,
            motor_torque_constant=torque_constant,
            effort_to_current_scale=effort_to_current.scale,
            current_to_bits=current_to_bits,
            bits_to_current=bits_to_current,
            maximum_current=maximum_current,
            effort_limit=effort_limit,
            counts_per_turn=counts,
            bits_to_position=bits_to_position,
            pot_bits_to_voltage=pot_bits_to_voltage,
            pot_voltage_to_position=pot_voltage_to_position,
            pot_tolerance=tolerance[0],
            pot_latency_s=tolerance[1],
        )
        _check_actuator(act, w_drive, w_enc)
        return board, act

    def _brake(self, entry: Any, where: str) -> BrakeIo:
        keys = ("release_current", "release_time", "released_current", "engaged_current")
        entry = _object(entry, where, {"board_id", "drive", *keys})
        board, channel = self._place(entry, where)
        w_drive = f"{where}.drive"
        drive = _object(entry["drive"], w_drive, {"current_to_bits", "bits_to_current",
                                                  "maximum_current"})
        current_to_bits = _linear(drive, "current_to_bits", w_drive)
        bits_to_current = _linear(drive, "bits_to_current", w_drive)
        maximum_current = _number(drive, "maximum_current", w_drive)
        for current in (-maximum_current, maximum_current):
            if not 0 <= current_to_bits.apply(current) <= ADC_DAC_MAX:
                raise ValueError(f"{w_drive}: {current} A maps outside the 16-bit DAC range")
        values = {k: _number(entry, k, where) for k in keys}
        return BrakeIo(board_id=board, channel=channel, current_to_bits=current_to_bits,
                       bits_to_current=bits_to_current, maximum_current=maximum_current,
                       release_current=values["release_current"],
                       release_time_s=values["release_time"],
                       released_current=values["released_current"],
                       engaged_current=values["engaged_current"])
