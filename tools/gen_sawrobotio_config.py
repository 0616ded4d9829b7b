#!/usr/bin/env python3
"""Generate ``interfaces/sawRobotIO1394-PSM1-fgds.json``: the project's PSM1 as a real
sawRobotIO1394 ``"$version": "6"`` configuration file, from ``interfaces/psm_io.json``.

Layout and conventions are those of a Classic PSM on QLA1 boards as written by
``dvrk-io-config-generator.py`` (jhu-dvrk/sawIntuitiveResearchKit,
``core/applications/io-config-generator/``) and read by jhu-saw/sawRobotIO1394
(``core/components/code/osaConfiguration1394.cdg``, ``mtsRobotIO1394.cpp``), like
``jhu-dVRK/sawRobotIO1394-PSM1-28007.json`` in dvrk-config/dvrk_config_jhu:

* actuators 0-2 (joints 1-3) carry psm_io.json's numbers, on its board, axis = channel - 1;
  their ``position_limits_soft`` (required by the format, not in psm_io.json) are the
  project's soft limits, ``fgds_fmu.model.kinematics.Q_MIN`` / ``Q_MAX``;
* actuators 3-6 (the instrument: next axis of that board, then axes 0-2 of the next board)
  the generator's nominal Classic PSM values (its ClassicPSM tables: directions -1 -1 1 1,
  4000 counts per turn, gear 11.71, Kt 0.0438 N·m/A, 0.67 A, +-174 deg), uncalibrated current
  offsets (2**15 bits) and a nominal pot calibration (0..4.5 V <-> +pi..-pi rad; the
  calibrated PSM1-28007 values are within 2 % of it). The project does not drive them;
* digital inputs and the Dallas chip as the generator places them for a QLA1 Classic PSM.

What the format cannot hold (watchdog period, current safety check, joint names, gear
ratios, torque constants, counts per turn) the project's loader takes back from
psm_io.json, so loading the generated file gives psm_io.json's joints exactly.

    python tools/gen_sawrobotio_config.py            # rewrite the file
    python tools/gen_sawrobotio_config.py --check    # exit 1 if it is stale

``tests/hil/test_hil_sawrobotio_config.py`` runs the check.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fgds_fmu.hil.io_config import DEFAULT_IO_CONFIG, PsmIoConfig, load_io_config  # noqa: E402
from fgds_fmu.hil.sawrobotio_config import SAWROBOTIO_ID, SAWROBOTIO_VERSION  # noqa: E402
from fgds_fmu.model.kinematics import Q_MAX, Q_MIN  # noqa: E402

OUT = ROOT / "interfaces" / "sawRobotIO1394-PSM1-fgds.json"

DEG = math.pi / 180.0
DAC_BITS = 16
FULL_SCALE_A = 6.25                       # QLA1 linear amplifier current (generator Drive)
POT_BITS_TO_VOLT = 4.5 / 2**16            # 16-bit ADC, 4.5 V reference (generator Potentiometer)
# dvrk-io-config-generator.py ClassicPSM, actuators 3-6.
INSTRUMENT: dict[str, Any] = {"direction": (-1, -1, 1, 1), "counts_per_turn": 4000, "gear_ratio": 11.71,
              "motor_torque_constant": 0.0438, "maximum_current": 0.67,
              "limit": 174.0 * DEG, "pot_distance": 5.0 * DEG, "pot_latency": 0.01}


def _linear(scale: float, offset: float | None = None) -> dict[str, float]:
    out = {"scale": float(scale)}
    if offset is not None:
        out["offset"] = float(offset)
    return out


def _joint(index: int, io: PsmIoConfig) -> dict:
    act = io.actuators[index]
    b2p = act.bits_to_position
    return {
        "actuator_id": index,
        "axis_id": act.channel - 1,
        "board_id": io.board_id,
        "drive": {
            "bits_to_current": _linear(act.bits_to_current.scale, act.bits_to_current.offset),
            "current_to_bits": _linear(act.current_to_bits.scale, act.current_to_bits.offset),
            "effort_to_current": _linear(act.effort_to_current_scale),
            "maximum_current": act.maximum_current,
        },
        "encoder": {
            "bits_to_position": _linear(b2p.scale, b2p.offset if b2p.offset else None),
            "position_limits_soft": {"lower": float(Q_MIN[index]), "upper": float(Q_MAX[index])},
            "velocity_source": "FIRMWARE",
        },
        "joint_type": act.joint_type.upper(),
        "potentiometer": {
            "bits_to_voltage": _linear(act.pot_bits_to_voltage.scale,
                                       act.pot_bits_to_voltage.offset),
            "voltage_to_position": _linear(act.pot_voltage_to_position.scale,
                                           act.pot_voltage_to_position.offset),
        },
    }


def _instrument(k: int, board: int, axis: int) -> dict:
    """Instrument actuator ``3 + k`` with the generator's nominal formulas and rounding."""
    p = INSTRUMENT
    direction = p["direction"][k]
    to_bits = direction * 2 ** (DAC_BITS - 1) / FULL_SCALE_A
    b2p = direction * 2.0 * math.pi / (p["counts_per_turn"] * p["gear_ratio"])
    return {
        "actuator_id": 3 + k,
        "axis_id": axis,
        "board_id": board,
        "drive": {
            "bits_to_current": _linear(round(1.0 / to_bits, 9), -direction * FULL_SCALE_A),
            "current_to_bits": _linear(round(to_bits, 4), 2 ** (DAC_BITS - 1)),
            "effort_to_current": _linear(
                round(1.0 / (p["gear_ratio"] * p["motor_torque_constant"]), 10)),
            "maximum_current": p["maximum_current"],
        },
        "encoder": {
            "bits_to_position": _linear(round(b2p, 15)),
            "position_limits_soft": {"lower": -p["limit"], "upper": p["limit"]},
            "velocity_source": "FIRMWARE",
        },
        "joint_type": "REVOLUTE",
        "potentiometer": {
            "bits_to_voltage": _linear(POT_BITS_TO_VOLT, 0.0),
            "voltage_to_position": _linear(round(-2.0 * math.pi / 4.5, 8), round(math.pi, 8)),
        },
    }


def generate(io: PsmIoConfig) -> dict:
    """The sawRobotIO1394 document of ``io`` (a psm_io.json configuration)."""
    if len(io.actuators) != 3 or [a.channel for a in io.actuators] != [1, 2, 3]:
        raise ValueError("expected joints 1-3 on channels 1-3, as a Classic PSM")
    first, second = io.board_id, io.board_id + 1
    name = io.name
    places = [(first, 3), (second, 0), (second, 1), (second, 2)]
    actuators = [_joint(i, io) for i in range(3)]
    actuators += [_instrument(k, board, axis) for k, (board, axis) in enumerate(places)]
    tolerances = [{"axis_id": i, "distance": a.pot_tolerance, "latency": a.pot_latency_s}
                  for i, a in enumerate(io.actuators)]
    tolerances += [{"axis_id": 3 + k, "distance": INSTRUMENT["pot_distance"],
                    "latency": INSTRUMENT["pot_latency"]} for k in range(4)]
    inputs = [(first, 0, "SUJ_clutch"), (first, 2, "arm_clutch"),
              (second, 7, "tool"), (second, 10, "adapter")]
    return {
        "$comment": [
            "Generated by tools/gen_sawrobotio_config.py from interfaces/psm_io.json: "
            "do not edit, rerun the script.",
            "sawRobotIO1394 $version 6 (jhu-saw/sawRobotIO1394, osaConfiguration1394.cdg), "
            "laid out as dvrk-io-config-generator.py writes a Classic PSM on QLA1 boards.",
            "Actuators 0-2 (joints 1-3) carry psm_io.json's numbers; actuators 3-6 (the "
            "instrument) nominal generator values, uncalibrated current offsets and a "
            "nominal pot calibration: the project does not drive them.",
            "Not in this format (the project's loader takes them from psm_io.json): watchdog "
            "period, current safety check, joint names, gear ratios, torque constants, "
            "encoder counts per turn.",
        ],
        "$id": SAWROBOTIO_ID,
        "$version": SAWROBOTIO_VERSION,
        "dallas_chips": [{"board_id": second, "name": f"{name}_dallas"}],
        "digital_inputs": [
            {"bit_id": bit, "board_id": board, "debounce_time": 0.2, "name": f"{name}_{what}",
             "pressed_value": True, "trigger_when_pressed": True, "trigger_when_released": True}
            for board, bit, what in inputs],
        "robots": [{
            "actuators": actuators,
            "brakes": [],
            "hardware_version": io.hardware_version,
            "name": name,
            "number_of_actuators": len(actuators),
            "number_of_brakes": 0,
            "potentiometers": {"potentiometers_type": "ANALOG", "tolerances": tolerances},
            "serial_number": io.serial_number,
        }],
    }


def render(io: PsmIoConfig | None = None) -> str:
    """The file's text: sorted keys, 4-space indent, as the JHU configuration files."""
    io = io if io is not None else load_io_config(DEFAULT_IO_CONFIG)
    return json.dumps(generate(io), indent=4, sort_keys=True, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help=f"exit 1 if {OUT.relative_to(ROOT)} differs from the output")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.is_file() else None
        if current != text:
            print(f"{OUT.relative_to(ROOT)} is stale: run python tools/gen_sawrobotio_config.py",
                  file=sys.stderr)
            return 1
        print(f"{OUT.relative_to(ROOT)} is up to date")
        return 0
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
