"""interfaces/psm_io.json and the IO conversions of fgds_fmu.hil.io_config."""
import json
import math
import random

import pytest

from fgds_fmu.hil import INTERFACES_DIR
from fgds_fmu.hil.io_config import (ENCODER_MIDRANGE, EncoderUnwrapper,
                                    counts_per_s_to_encoder_period,
                                    encoder_period_to_counts_per_s, load_io_config)


def test_values_of_the_reference_key_table(io_config):
    # sawRobotIO1394-PSM1-28007.json (tests/data/sawrobotio) and BoardRegs.v.
    assert io_config.board_id == 6
    assert io_config.watchdog_ticks == 0x1680
    assert io_config.current_safety_max_error_bits == 0x900
    assert io_config.current_safety_duration_s == 0.050
    assert io_config.current_offsets == "calibrated"
    yaw, pitch, insertion = io_config.actuators
    assert [a.channel for a in io_config.actuators] == [1, 2, 3]
    assert [a.direction for a in io_config.actuators] == [-1, -1, 1]
    assert [a.effort_limit for a in io_config.actuators] == [3.316101, 3.316101, 9.877926]
    assert [a.maximum_current for a in io_config.actuators] == [1.34, 1.34, 0.67]
    assert [a.current_to_bits.offset for a in io_config.actuators] == [33032, 32883, 32693]
    assert yaw.bits_to_position.scale == -7.722695805e-6
    assert insertion.bits_to_position.scale == 1.296293265e-6
    assert insertion.joint_type == "prismatic" and pitch.joint_type == "revolute"


def test_sign_conventions(io_config):
    yaw, pitch, insertion = io_config.actuators
    for act in (yaw, pitch):
        # Drive direction -1: positive joint effort -> positive current -> DAC below the
        # calibrated zero; positive joint motion -> encoder counts down.
        assert act.effort_to_current(1.0) > 0
        assert act.effort_to_dac(1.0).value < act.current_to_bits.offset
        assert act.position_to_counts(0.1) < 0
        assert act.velocity_to_counts_per_s(0.1) < 0
        assert act.adc_to_current(act.current_to_adc(0.5).value) == pytest.approx(0.5, abs=2e-4)
    assert insertion.effort_to_dac(1.0).value > insertion.current_to_bits.offset
    assert insertion.position_to_counts(0.1) > 0
    # Calibrated offsets: 0 A is not 0x8000.
    assert yaw.effort_to_dac(0.0) == (33032, False)
    assert yaw.dac_to_current(0x8000) != 0.0


def test_effort_dac_round_trip(io_config):
    rng = random.Random(3)
    for act in io_config.actuators:
        lsb_effort = 1 / (5242.88 * act.effort_to_current_scale)   # one DAC bit of effort
        for _ in range(200):
            effort = rng.uniform(-act.effort_limit, act.effort_limit) * 0.999
            bits, saturated = act.effort_to_dac(effort)
            assert not saturated
            assert act.dac_to_effort(bits) == pytest.approx(effort, abs=0.5 * lsb_effort + 1e-12)


def test_saturation_is_reported_not_silent(io_config):
    for act in io_config.actuators:
        limit_bits = act.current_to_dac(act.maximum_current).value
        for effort in (act.effort_limit * 1.01, 1e6):
            bits, saturated = act.effort_to_dac(effort)
            assert saturated and bits == limit_bits
        bits, saturated = act.effort_to_dac(-1e6)
        assert saturated and bits == act.current_to_dac(-act.maximum_current).value
        assert act.effort_to_dac(act.effort_limit * 0.99).saturated is False
        assert act.dac_to_current(limit_bits) == pytest.approx(act.maximum_current, abs=2e-4)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_rejected(io_config, bad):
    act = io_config.actuators[0]
    for convert in (act.effort_to_dac, act.effort_to_current, act.current_to_dac,
                    act.current_to_adc, act.position_to_encoder, act.position_to_pot,
                    act.velocity_to_counts_per_s, counts_per_s_to_encoder_period):
        with pytest.raises(ValueError, match="finite"):
            convert(bad)


def test_out_of_range_wire_values_are_rejected(io_config):
    act = io_config.actuators[0]
    for convert, bad in ((act.dac_to_current, 0x10000), (act.adc_to_current, -1),
                         (act.pot_to_position, 70000), (act.encoder_to_position, 1 << 24)):
        with pytest.raises(ValueError):
            convert(bad)


# Soft joint limits (dvrk-io-config-generator.py, Classic PSM).
JOINT_RANGES = ((-1.588, 1.588), (-0.925025, 0.925025), (0.0, 0.240))


def test_encoder_and_pot_round_trips(io_config):
    rng = random.Random(7)
    for act, (low, high) in zip(io_config.actuators, JOINT_RANGES):
        resolution = abs(act.bits_to_position.scale)
        for _ in range(100):
            q = rng.uniform(low, high)
            register, overflow = act.position_to_encoder(q)
            assert not overflow and 0 <= register < 1 << 24
            assert act.encoder_to_position(register) == pytest.approx(q, abs=0.5 * resolution)
            pot, clipped = act.position_to_pot(q)
            assert not clipped
            pot_lsb = abs(act.pot_bits_to_voltage.scale * act.pot_voltage_to_position.scale)
            assert act.pot_to_position(pot) == pytest.approx(q, abs=0.5 * pot_lsb + 1e-12)
        # Beyond the 24-bit range the register wraps and reports overflow.
        far = act.counts_to_position(ENCODER_MIDRANGE + 10)
        register, overflow = act.position_to_encoder(far)
        assert overflow and register == 10


def test_encoder_unwrapping_across_many_wraps():
    rng = random.Random(11)
    unwrapper = EncoderUnwrapper()
    true_counts = -ENCODER_MIDRANGE + 5          # start near the bottom of the range
    assert unwrapper.update((true_counts + ENCODER_MIDRANGE) & 0xFFFFFF) == true_counts
    for direction in (1, -1, 1):
        for _ in range(400):                     # ~400 * 2**22 counts = ~100 wraps per leg
            true_counts += direction * rng.randint(0, (1 << 23) - 1)
            assert unwrapper.update((true_counts + ENCODER_MIDRANGE) & 0xFFFFFF) == true_counts
    assert abs(true_counts) > 50 * (1 << 24)
    unwrapper.reset()
    assert unwrapper.update(ENCODER_MIDRANGE) == 0


def test_velocity_conversions(io_config):
    yaw = io_config.actuators[0]
    # 90 deg/s on the yaw joint (mtsIntuitiveResearchKitPSM.cpp trajectory limit).
    counts_per_s = yaw.velocity_to_counts_per_s(math.radians(90))
    assert yaw.counts_per_s_to_velocity(counts_per_s) == pytest.approx(math.radians(90))
    ticks, direction, overflow = counts_per_s_to_encoder_period(counts_per_s)
    assert not overflow and direction is False          # drive direction -1
    back = encoder_period_to_counts_per_s(ticks, direction, overflow)
    assert back == pytest.approx(counts_per_s, rel=0.5 / ticks)   # period quantisation
    # v = 4 / (period / 49.152 MHz): 49152 ticks per cycle = 4000 counts/s.
    assert encoder_period_to_counts_per_s(49152, True, False) == pytest.approx(4000.0)
    assert encoder_period_to_counts_per_s(49152, True, True) == 0.0     # period overflow
    assert encoder_period_to_counts_per_s(49152, True, False, direction_change=True) == 0.0
    assert counts_per_s_to_encoder_period(0.0).overflow
    assert counts_per_s_to_encoder_period(1.0).overflow                 # too slow to measure
    with pytest.raises(ValueError):
        counts_per_s_to_encoder_period(1e9)


def _write_modified(tmp_path, change):
    doc = json.loads((INTERFACES_DIR / "psm_io.json").read_text())
    change(doc)
    path = tmp_path / "psm_io.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("change, message", [
    (lambda d: d["actuators"][0]["drive"].pop("maximum_current"), "missing"),
    (lambda d: d["actuators"][0]["drive"].update(maximum_curent=1.0), "unknown"),
    (lambda d: d["actuators"][1]["drive"]["effort_to_current"].update(scale=0.5), "disagrees"),
    (lambda d: d["actuators"][2]["encoder"]["bits_to_position"].update(scale=-1.296293265e-6),
     "disagrees"),
    (lambda d: d["actuators"][0]["drive"].update(maximum_current=7.0), "maximum_current"),
    (lambda d: d["actuators"][0]["drive"].update(direction=0), "direction"),
    (lambda d: d["actuators"][1].update(channel=1), "duplicate channels"),
    (lambda d: d.update(board_id=16), "board_id"),
    (lambda d: d.update(watchdog_period_s="30 ms"), "watchdog_period_s"),
])
def test_loader_rejects_bad_files(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        load_io_config(_write_modified(tmp_path, change))
