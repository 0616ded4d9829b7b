"""sawRobotIO1394 configuration files ("$version": "6") through fgds_fmu.hil.sawrobotio_config.

Real file: tests/data/sawrobotio/sawRobotIO1394-PSM1-28007.json, from dvrk-config/
dvrk_config_jhu (jhu-dVRK/), see the README.txt beside it. Shipped file:
interfaces/sawRobotIO1394-PSM1-fgds.json, generated from psm_io.json by
tools/gen_sawrobotio_config.py.
"""
import copy
import json
import math
import random
import subprocess
import sys
from pathlib import Path

import pytest

from fgds_fmu.hil import INTERFACES_DIR
from fgds_fmu.hil.io_config import BrakeIo, PsmIoConfig, load_io_config
from fgds_fmu.hil.sawrobotio_config import load_sawrobotio_config

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT / "tests" / "data" / "sawrobotio" / "sawRobotIO1394-PSM1-28007.json"
SHIPPED = INTERFACES_DIR / "sawRobotIO1394-PSM1-fgds.json"
DEG = math.pi / 180

# psm_io.json quotes the PSM1-28007 calibration rounded (see its $comment): DAC offsets to
# whole bits, current-ADC offsets to 1e-4 A, pot calibrations to 5 significant digits.
# Hence these tolerances between the real file and psm_io.json; every other conversion
# (effort_to_current, current_to_bits.scale, bits_to_current.scale, maximum_current,
# bits_to_position, pot bits_to_voltage, pot tolerances) is the same number in both.
DAC_OFFSET_TOL_BITS = 0.5
ADC_OFFSET_TOL_A = 5e-5
POT_POSITION_TOL = 5e-5          # rad or m, anywhere in the 16-bit pot ADC range


@pytest.fixture(scope="module")
def real() -> PsmIoConfig:
    return load_sawrobotio_config(REAL)


@pytest.fixture(scope="module")
def real_doc() -> dict:
    return json.loads(REAL.read_text())


def test_the_real_psm1_file_loads(real):
    assert load_io_config(REAL) == real            # every path-taking caller accepts it
    assert real.source_format == "sawRobotIO1394"
    assert (real.name, real.serial_number, real.hardware_version) == ("PSM1", "28007", "QLA1")
    assert real.board_id == 6 and real.boards == (6, 7)
    assert [a.name for a in real.actuators] == ["yaw", "pitch", "insertion"]
    assert [a.channel for a in real.actuators] == [1, 2, 3]          # axis_id 0-2 + 1
    assert [a.direction for a in real.actuators] == [-1, -1, 1]
    assert [a.joint_type for a in real.actuators] == ["revolute", "revolute", "prismatic"]
    assert real.current_offsets == "calibrated"
    assert real.watchdog_ticks == 0x1680                             # 30 ms default
    # The instrument's four actuators: board 6 axis 3, board 7 axes 0-2 (1-based channels).
    assert [(b, a.channel) for b, a in real.idle_actuators] == [(6, 4), (7, 1), (7, 2), (7, 3)]
    assert [a.name for _, a in real.idle_actuators] == [f"actuator_{i}" for i in range(3, 7)]
    assert [a.direction for _, a in real.idle_actuators] == [-1, -1, 1, 1]
    assert [(a.gear_ratio, a.counts_per_turn) for _, a in real.idle_actuators] == \
        [(pytest.approx(11.71), 4000)] * 4
    assert [(a.pot_tolerance, a.pot_latency_s) for _, a in real.idle_actuators] == \
        [(pytest.approx(5 * DEG), 0.01), (pytest.approx(5 * DEG), 0.01), (0.1, 0.05), (0.15, 0.5)]
    assert real.brakes == ()


def test_the_notes_say_what_was_not_in_the_file(real):
    assert real.notes and all(n and "\n" not in n for n in real.notes)
    text = "\n".join(real.notes)
    for key in ("watchdog_period_s", "current_safety_check", "current_offsets", "yaw",
                "pitch", "insertion", "actuator_3", "actuator_6"):
        assert key in text
    assert "0.030 s" in text
    assert load_io_config().notes == () and load_io_config().source_format == "fgds"


def test_the_real_file_matches_psm_io_json_within_its_rounding(real, io_config):
    for got, ref in zip(real.actuators, io_config.actuators, strict=True):
        for attr in ("name", "joint_type", "channel", "direction", "gear_ratio",
                     "motor_torque_constant", "effort_to_current_scale", "maximum_current",
                     "effort_limit", "counts_per_turn", "bits_to_position",
                     "pot_bits_to_voltage", "pot_tolerance", "pot_latency_s"):
            assert getattr(got, attr) == getattr(ref, attr), (ref.name, attr)
        assert got.current_to_bits.scale == ref.current_to_bits.scale
        assert got.bits_to_current.scale == ref.bits_to_current.scale
        assert got.current_to_bits.offset == pytest.approx(ref.current_to_bits.offset,
                                                           abs=DAC_OFFSET_TOL_BITS)
        assert got.bits_to_current.offset == pytest.approx(ref.bits_to_current.offset,
                                                           abs=ADC_OFFSET_TOL_A)
        # The conversions themselves, over their whole ranges.
        for k in range(-20, 21):
            effort = ref.effort_limit * k / 20
            assert abs(got.effort_to_dac(effort).value - ref.effort_to_dac(effort).value) <= 1
        for bits in range(0, 0x10000, 257):
            assert got.pot_to_position(bits) == pytest.approx(ref.pot_to_position(bits),
                                                              abs=POT_POSITION_TOL)
            assert got.adc_to_current(bits) == pytest.approx(ref.adc_to_current(bits),
                                                             abs=ADC_OFFSET_TOL_A)
            assert got.encoder_to_position(bits << 8) == ref.encoder_to_position(bits << 8)
    for attr in ("name", "serial_number", "hardware_version", "board_id", "current_offsets",
                 "watchdog_period_s", "current_safety_max_error_bits",
                 "current_safety_duration_s", "current_safety_deadband_bits",
                 "current_safety_rail_margin_bits"):
        assert getattr(real, attr) == getattr(io_config, attr), attr


def test_the_shipped_file_equals_psm_io_json(io_config, real):
    shipped = load_io_config(SHIPPED)
    assert load_sawrobotio_config(SHIPPED) == shipped
    assert shipped.source_format == "sawRobotIO1394"
    # Exact dataclass equality: every conversion, limit and tolerance of joints 1-3.
    assert shipped.actuators == io_config.actuators
    for attr in ("name", "serial_number", "hardware_version", "board_id", "current_offsets",
                 "watchdog_period_s", "current_safety_max_error_bits",
                 "current_safety_duration_s", "current_safety_deadband_bits",
                 "current_safety_rail_margin_bits"):
        assert getattr(shipped, attr) == getattr(io_config, attr), attr
    # The instrument actuators sit where the real Classic PSM1 has them.
    place = [(b, a.channel, a.direction, a.joint_type) for b, a in shipped.idle_actuators]
    assert place == [(b, a.channel, a.direction, a.joint_type) for b, a in real.idle_actuators]
    assert shipped.boards == real.boards == (6, 7)


def _paths(obj, prefix=""):
    out = set()
    if isinstance(obj, dict):
        for key, value in obj.items():
            out |= {f"{prefix}.{key}"} | _paths(value, f"{prefix}.{key}")
    elif isinstance(obj, list):
        for value in obj:
            out |= _paths(value, f"{prefix}[]")
    return out


def test_the_shipped_file_has_the_real_files_layout(real_doc):
    # What sawRobotIO1394 reads (mtsRobotIO1394::Configure): $id and $version, then the
    # osaConfiguration1394.cdg members -- the same keys as the real file, plus a $comment.
    shipped = json.loads(SHIPPED.read_text())
    assert shipped["$id"] == "saw-robot-io.schema.json" and shipped["$version"] == "6"
    assert _paths(shipped) - {".$comment"} == _paths(real_doc)
    assert shipped["digital_inputs"] == real_doc["digital_inputs"]
    assert shipped["dallas_chips"] == real_doc["dallas_chips"]
    # sawRobotIO1394 (mtsRobot1394::CheckConfiguration) refuses equal current offsets.
    offsets = {a["drive"]["current_to_bits"]["offset"] for a in shipped["robots"][0]["actuators"]}
    assert len(offsets) > 1


def test_the_shipped_file_is_up_to_date():
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_sawrobotio_config.py"),
                        "--check"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr


def test_a_session_runs_on_the_real_calibration(real):
    from fgds_fmu.hil.session import open_session
    with open_session("virtual", io_config=real) as s:
        run = s.run(0.3)
    with open_session("virtual") as s:
        plain = s.run(0.3)
    assert run.adapter["disables"] == {}
    assert run.result.rms_tip_error() == pytest.approx(plain.result.rms_tip_error(), rel=0.05)


# --- variants of the format ------------------------------------------------------------

def _write(tmp_path, doc, name="PSM1-test.json"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc, indent=2))
    return path


def test_comments_and_a_numeric_version_are_accepted(tmp_path, real, real_doc):
    # jsoncpp (sawRobotIO1394's parser) accepts comments and reads 6 as "6".
    text = REAL.read_text().replace('"robots": [', '// the arm\n    "robots": [ /* one */', 1)
    assert load_io_config(_write(tmp_path, text)) == real
    doc = copy.deepcopy(real_doc)
    doc["$version"] = 6
    assert load_io_config(_write(tmp_path, doc)) == real


def test_brakes_are_kept(tmp_path, real_doc):
    doc = copy.deepcopy(real_doc)
    robot = doc["robots"][0]
    robot["brakes"] = [{"axis_id": 3, "board_id": 8,
                        "drive": {"current_to_bits": {"scale": 5242.88, "offset": 32768},
                                  "bits_to_current": {"scale": 1.90735e-4, "offset": -6.25},
                                  "maximum_current": 0.25},
                        "release_current": 0.25, "release_time": 2.0,
                        "released_current": 0.08, "engaged_current": 0.0}]
    robot["number_of_brakes"] = 1
    config = load_io_config(_write(tmp_path, doc))
    assert config.brakes == (BrakeIo(8, 4, config.brakes[0].current_to_bits,
                                     config.brakes[0].bits_to_current, 0.25, 0.25, 2.0, 0.08,
                                     0.0),)
    assert config.brakes[0].current_to_bits.scale == 5242.88
    assert config.boards == (6, 7, 8)


def test_a_file_that_disagrees_with_psm_io_json_is_derived_and_noted(tmp_path, real_doc):
    doc = copy.deepcopy(real_doc)
    doc["robots"][0]["actuators"][0]["drive"]["maximum_current"] = 1.0
    config = load_io_config(_write(tmp_path, doc))
    yaw = config.actuators[0]
    assert yaw.effort_limit == pytest.approx(1.0 / 0.4040893846)
    assert any(n.startswith("yaw") and "derived from the file: effort_limit" in n
               for n in config.notes)


# --- bad files -------------------------------------------------------------------------

def _robot(d):
    return d["robots"][0]


def _act(d, i):
    return d["robots"][0]["actuators"][i]


BAD = [
    (lambda d: d.pop("$version"), r"\$version"),
    (lambda d: d.update({"$version": "5"}), r"\$version"),
    (lambda d: d.pop("$id"), r"\$id"),
    (lambda d: d.update({"$id:": d.pop("$id")}), r"\$id.*spelt"),
    (lambda d: d.update(robots={}), r"robots: expected a list"),
    (lambda d: d.update(robots=[]), "no PSM robot"),
    (lambda d: _robot(d).update(name="ECM"), r"no PSM robot .* among \['ECM'\]"),
    (lambda d: _act(d, 2).update(joint_type="REVOLUTE"), "no PSM robot"),
    (lambda d: _act(d, 1).update(board_id=7), "must share one board"),
    (lambda d: _act(d, 0).update(axis_id=4), r"actuators\[0\]\.axis_id"),
    (lambda d: _act(d, 0).pop("axis_id"), r"actuators\[0\]: missing \['axis_id'\]"),
    (lambda d: _act(d, 0).update(board_id=16), r"actuators\[0\]\.board_id"),
    (lambda d: _act(d, 3).update(board_id=6, axis_id=0), "already used by actuators"),
    (lambda d: _act(d, 0)["drive"].pop("current_to_bits"), r"drive: missing \['current_to_bits'\]"),
    (lambda d: _act(d, 0)["drive"].update(maximum_current="1.34"), r"drive\.maximum_current"),
    (lambda d: _act(d, 0)["drive"].update(maximum_current=7.0), "maximum_current must be"),
    (lambda d: _act(d, 1)["drive"]["bits_to_current"].update(scale=-1.8e-4), "disagrees"),
    (lambda d: _act(d, 1)["drive"]["current_to_bits"].update(scale=-5000.0), "disagrees"),
    (lambda d: _act(d, 0)["drive"]["effort_to_current"].pop("scale"), r"effort_to_current\.scale"),
    (lambda d: _act(d, 2)["encoder"]["bits_to_position"].update(scale=-1.296293265e-06),
     "sign differs"),
    (lambda d: _act(d, 0)["encoder"].update(velocity_source="HARDWARE"), "velocity_source"),
    (lambda d: _act(d, 0)["encoder"].pop("position_limits_soft"), "position_limits_soft"),
    (lambda d: _act(d, 0)["potentiometer"]["voltage_to_position"].update(scale=float("nan")),
     r"voltage_to_position\.scale: expected a finite number"),
    (lambda d: _act(d, 4).update(joint_type="SPHERICAL"), r"actuators\[4\]\.joint_type"),
    (lambda d: _robot(d)["actuators"].__setitem__(5, []), r"actuators\[5\]: expected an object"),
    (lambda d: _robot(d)["potentiometers"].update(potentiometers_type="DIGITAL"), "ANALOG"),
    (lambda d: _robot(d)["potentiometers"].pop("potentiometers_type"), "potentiometers_type"),
    (lambda d: _robot(d)["potentiometers"]["tolerances"].__delitem__(slice(3, None)),
     r"tolerances: 3 entries for 7 actuators"),
    (lambda d: _robot(d).pop("potentiometers"), r"potentiometers: missing"),
    (lambda d: _robot(d).update(number_of_actuators=6), "number_of_actuators"),
    (lambda d: _robot(d).update(hardware_version="dRA1"), "hardware_version"),
    (lambda d: _robot(d).update(serial_number=28007), "serial_number"),
    (lambda d: _robot(d).update(brakes=[{"board_id": 6}], number_of_brakes=1), r"brakes\[0\]"),
    (lambda d: _act(d, 0).update(board_id=10 ** 400), r"board_id: expected an integer"),
    (lambda d: _act(d, 0)["drive"].update(maximum_current=10 ** 400), "maximum_current"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_files_give_a_one_line_value_error(tmp_path, real_doc, change, message):
    doc = copy.deepcopy(real_doc)
    change(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(ValueError, match=message) as info:
        load_io_config(path)
    text = str(info.value)
    assert text.startswith(path.name) and "\n" not in text, text


@pytest.mark.parametrize("content, message", [
    (b"", "not valid JSON"),
    (b"\xff\xfe{\x00", "not UTF-8"),
    (b"[1, 2]", "expected an object"),
    (b'{"$version": "6"}', r"missing \['robots'\]"),
    (b"[" * 100_000, "not valid JSON"),
    (b'{"$version": "6", "robots": [' + b"1" * 5000 + b"]}", "not valid JSON"),
])
def test_files_that_are_not_configurations(tmp_path, content, message):
    path = tmp_path / "garbage.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=message) as info:
        load_io_config(path)
    assert str(info.value).startswith("garbage.json") and "\n" not in str(info.value)


@pytest.mark.parametrize("source", [REAL, INTERFACES_DIR / "psm_io.json"], ids=["saw", "fgds"])
def test_truncated_files_give_value_errors(tmp_path, source):
    data = source.read_bytes()
    path = tmp_path / source.name
    for cut in range(0, len(data) - 2, 61):
        path.write_bytes(data[:cut])
        with pytest.raises(ValueError) as info:
            load_io_config(path)
        assert "\n" not in str(info.value)


_JUNK = [None, True, -1, 0, 1e308, 10 ** 30, "x", "", [], {}, [1.0], {"scale": 0}, float("nan")]


def _slots(obj, out):
    if isinstance(obj, dict):
        for key, value in obj.items():
            out.append((obj, key))
            _slots(value, out)
    elif isinstance(obj, list):
        for i, value in enumerate(obj):
            out.append((obj, i))
            _slots(value, out)
    return out


@pytest.mark.parametrize("source", [REAL, SHIPPED, INTERFACES_DIR / "psm_io.json"],
                         ids=["real", "shipped", "fgds"])
def test_garbled_files_load_or_give_value_errors(tmp_path, source):
    rng = random.Random(source.name)
    pristine = json.loads(source.read_text())
    path = tmp_path / source.name
    outcomes = {"loaded": 0, "rejected": 0}
    for _ in range(300):
        doc = copy.deepcopy(pristine)
        for _ in range(rng.randint(1, 3)):
            parent, key = rng.choice(_slots(doc, []))
            if rng.random() < 0.2 and isinstance(parent, dict):
                del parent[key]
            else:
                parent[key] = copy.deepcopy(rng.choice(_JUNK))
        path.write_text(json.dumps(doc))
        try:
            load_io_config(path)
            outcomes["loaded"] += 1
        except ValueError as error:
            assert str(error).startswith(source.name) and "\n" not in str(error)
            outcomes["rejected"] += 1
    assert outcomes["rejected"] > 100
    # Byte-level garbling too: flipped and dropped bytes.
    data = bytearray(source.read_bytes())
    for _ in range(200):
        garbled = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(garbled))
            if rng.random() < 0.5:
                garbled[i] = rng.randrange(256)
            else:
                del garbled[i]
        path.write_bytes(bytes(garbled))
        try:
            load_io_config(path)
        except ValueError as error:
            assert "\n" not in str(error)
