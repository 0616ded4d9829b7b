"""ControllerAdapter's per-period conversions (psm_io.json coefficients evaluated in place)
give exactly what the ActuatorIo methods give -- the same floats, the same DAC bits and
saturation flags -- and hand anything those methods reject to them, so the same errors."""
from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest

from fgds_fmu.hil.adapter import AdapterState, ControllerAdapter
from fgds_fmu.hil.io_config import EncoderUnwrapper
from fgds_fmu.hil.links.base import ChannelReading, Reading
from fgds_fmu.hil.transport.base import Transport
from fgds_fmu.trajectory import SinusoidTrajectory


class _Silent(Transport):
    """Sends into nothing, receives nothing: the adapter's methods are called directly."""

    def send(self, frame) -> None:
        pass

    def _recv_internal(self, timeout):
        return None, True

    def _close(self) -> None:
        pass


class _Fixed:
    """A controller whose next efforts the test sets."""

    name = "fixed"

    def __init__(self) -> None:
        self.tau = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        pass

    def step(self, q, qd, q_ref, qd_ref, qdd_ref):
        return np.array(self.tau, dtype=float)


def _adapter(io_config, velocity="firmware"):
    return ControllerAdapter(_Silent(), _Fixed(), SinusoidTrajectory(), io_config=io_config,
                             protocol="eth", velocity=velocity, clock=lambda: 0.0)


def _reading(channels: dict) -> Reading:
    full = {ch: ChannelReading(0x800000, False, 0.0, None, 0x8000, 0x8000, True, False, False,
                               False, 0x8000) for ch in (1, 2, 3, 4)}
    full.update(channels)
    return Reading(1.0, True, True, True, False, full)


def _perturbed(io_config):
    """The configuration with every feedback coefficient made inexact (psm_io.json's pot
    and encoder offsets are 0, under which a reordered formula would pass unnoticed)."""
    def bent(linear, k):
        return dataclasses.replace(linear, scale=linear.scale * (1 + 3e-7 * k),
                                   offset=linear.offset + 0.1234567 * k)
    actuators = tuple(dataclasses.replace(
        a, bits_to_position=bent(a.bits_to_position, 1),
        pot_bits_to_voltage=bent(a.pot_bits_to_voltage, 2),
        pot_voltage_to_position=bent(a.pot_voltage_to_position, 3),
        bits_to_current=bent(a.bits_to_current, 4)) for a in io_config.actuators)
    return dataclasses.replace(io_config, actuators=actuators)


@pytest.mark.parametrize("perturbed", [False, True])
def test_measured_positions_velocities_pots_and_currents_are_the_methods_floats(io_config,
                                                                               perturbed):
    if perturbed:
        io_config = _perturbed(io_config)
    rng = random.Random(2)
    adapter = _adapter(io_config)
    actuators = io_config.actuators
    unwrappers = [EncoderUnwrapper() for _ in actuators]
    adc_values = [0, 1, 0x7FFF, 0x8000, 0xFFFE, 0xFFFF]
    for k in range(400):
        channels = {}
        for a in actuators:
            channels[a.channel] = ChannelReading(
                rng.getrandbits(24) if k % 7 else 0x800000 + rng.randint(-5000, 5000), False,
                rng.choice([0.0, -0.0, rng.uniform(-1e6, 1e6), 196608000.0]), None,
                adc_values[k % 6] if k < 6 else rng.getrandbits(16),
                adc_values[-1 - k % 6] if k < 6 else rng.getrandbits(16),
                True, False, False, False, 0x8000)
        adapter._measure(_reading(channels))
        for j, (a, u) in enumerate(zip(actuators, unwrappers)):
            ch = channels[a.channel]
            want = (a.counts_to_position(u.update(ch.encoder)),
                    a.counts_per_s_to_velocity(ch.velocity), a.pot_to_position(ch.pot),
                    a.adc_to_current(ch.current))
            got = (adapter.q[j], adapter.qd[j], adapter.q_pot[j], adapter.current[j])
            assert [repr(float(v)) for v in got] == [repr(float(v)) for v in want]


@pytest.mark.parametrize("field,value", [("pot", 0x10000), ("pot", -1), ("current", 0x10000),
                                         ("current", -3), ("encoder", 1 << 24),
                                         ("encoder", -1)])
def test_feedback_out_of_its_adc_or_counter_range_raises_as_the_methods_do(io_config, field,
                                                                            value):
    a = io_config.actuators[1]
    adapter = _adapter(io_config)
    good = ChannelReading(0x800000, False, 0.0, None, 0x8000, 0x8000, True, False, False,
                          False, 0x8000)
    method = {"pot": a.pot_to_position, "current": a.adc_to_current,
              "encoder": EncoderUnwrapper().update}[field]
    with pytest.raises(ValueError) as want:
        method(value)
    with pytest.raises(ValueError) as got:
        adapter._measure(_reading({a.channel: good._replace(**{field: value})}))
    assert str(got.value) == str(want.value)


def _efforts(io_config):
    limits = [a.effort_limit for a in io_config.actuators]
    values = [0.0, -0.0, 1e-9, -1e-9, 1e300, -1e300, 5e-324]
    for limit in limits:
        values += [limit * f for f in (0.5, 0.99, 1.0, 1.0000001, 1.01, 3.0, -0.99, -1.0, -1.01)]
    rng = random.Random(5)
    values += [rng.uniform(-2, 2) * rng.choice(limits) for _ in range(300)]
    return values


def test_commanded_dac_bits_and_saturation_counts_are_effort_to_dac(io_config):
    actuators = io_config.actuators
    adapter = _adapter(io_config)
    values = _efforts(io_config)
    saturated = [0, 0, 0]
    for k in range(len(values)):
        tau = [values[(k + j * 7) % len(values)] for j in range(3)]
        adapter.controller.tau = tau
        adapter._step_controller(np.zeros(3), np.zeros(3), np.zeros(3))
        bits = [a.effort_to_dac(t) for a, t in zip(actuators, tau)]
        assert adapter._dac == [b.value for b in bits]
        assert all(type(v) is int for v in adapter._dac)
        saturated = [s + b.saturated for s, b in zip(saturated, bits)]
    assert adapter.state is not AdapterState.DISABLED
    assert adapter.counters.saturated == {j + 1: s for j, s in enumerate(saturated) if s}
    assert all(saturated)


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan, 1.7e308])
def test_an_effort_effort_to_dac_rejects_disables_with_its_message(io_config, bad):
    if math.isfinite(bad):
        # A finite effort whose current is not: a scale above 1 A per N·m.
        first = dataclasses.replace(io_config.actuators[0], effort_to_current_scale=4.0)
        io_config = dataclasses.replace(io_config,
                                        actuators=(first, *io_config.actuators[1:]))
    a = io_config.actuators[0]
    assert not math.isfinite(bad * a.effort_to_current_scale)
    with pytest.raises(ValueError) as want:
        a.effort_to_dac(bad)
    adapter = _adapter(io_config)
    before = list(adapter._dac)
    adapter.controller.tau = [bad, 0.0, 0.0]
    adapter._step_controller(np.zeros(3), np.zeros(3), np.zeros(3))
    assert adapter.state is AdapterState.DISABLED
    assert adapter.reason == f"controller error: {want.value}"
    assert adapter._dac == before and not adapter.counters.saturated


def test_the_first_joint_beyond_its_tolerance_is_the_one_reported(io_config):
    adapter = _adapter(io_config)
    adapter.state = AdapterState.ENABLED
    adapter._since = adapter._last_fresh = 0.0
    q_ref = np.zeros(3)
    adapter.q = np.array([0.1, 0.6, 0.06])      # joints 2 and 3 beyond 0.5, 0.5, 0.05
    adapter._supervise(0.0, _reading({}), q_ref)
    assert adapter.state is AdapterState.DISABLED
    assert adapter.reason.startswith("tracking error: joint 2 ")
