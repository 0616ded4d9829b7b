"""Watchdog, current clamp and current safety check of the emulated QLA board: the edges
and counters that mutation testing found unpinned (``docs/mutation_testing.md``).

The current-check tests use an IO configuration with a narrow error band (100 bits
instead of 0x900): with the shipped values the deadband and the rail margin lie inside
the band for every command, so their edges could not be told apart from the band's.
SafetyCheck.v has the three conditions separately; these tests pin each one.
"""
from __future__ import annotations

import dataclasses
import math

import pytest
from hil_wire_double import QueueWire

from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.cli import default_box_config
from fgds_fmu.hil.io_config import load_io_config
from fgds_fmu.hil.loop import SimClock

T = 1e-3


def _tick_to(r, t):
    r.clock.t = t
    r.amp.tick()


# --- watchdog ----------------------------------------------------------------------------

def test_watchdog_trips_at_its_expiry_between_ticks_and_time_follows_the_clock(rig):
    """A write at 0.4 ms: the 30 ms watchdog expires at 30.4 ms, inside the 30..31 ms tick,
    and the board is off from exactly then; the plant still reaches each tick's time."""
    r = rig()
    r.clock.t = 0.0004
    r.power_and_enable()
    for k in range(1, 41):
        _tick_to(r, k * T)
        assert r.amp.time == pytest.approx(k * T, abs=1e-12)
    assert r.amp.trips == [pytest.approx((0.0304, "watchdog", 0), abs=1e-12)]
    assert r.amp.trips_by_board == [pytest.approx((0.0304, "watchdog", 6, 0), abs=1e-12)]
    assert r.amp.counters.watchdog_trips == 1
    # An enable clears the latch and is a write: the next expiry is 30 ms after it.
    r.command(1, r.amp.state.dac[0], enable_mask=True, enable=True)
    for k in range(41, 80):
        _tick_to(r, k * T)
    assert [t[0] for t in r.amp.trips] == pytest.approx([0.0304, 0.070])
    assert r.amp.counters.watchdog_trips == 2


def test_every_board_of_a_box_times_out_on_its_own():
    """Two boards (the Classic PSM's 6 and 7), no host: each board's watchdog counts from
    power-up and each one reports its own timeout, the one latched first does not hide the
    other's."""
    clock, wire = SimClock(), QueueWire()
    amp = EmulatedAmplifier(wire, io_config=default_box_config(), clock=clock)
    amp.start()
    try:
        assert amp.board_ids == (6, 7)
        for k in range(1, 51):
            clock.t = k * T
            amp.tick()
        assert sorted(amp.trips_by_board) == [
            pytest.approx(trip, abs=1e-12) for trip in ((0.030, "watchdog", 6, 0),
                                                        (0.030, "watchdog", 7, 0))]
        assert amp.board_state(6).watchdog_timeout and amp.board_state(7).watchdog_timeout
        assert amp.trips == [pytest.approx((0.030, "watchdog", 0), abs=1e-12)]  # primary only
        assert amp.counters.watchdog_trips == 2
    finally:
        amp.close()


# --- current clamp -----------------------------------------------------------------------

def test_setpoints_are_counted_one_per_dac_command(rig):
    r = rig()
    r.power_and_enable()
    r.run(0.005, every_ms=r.keep_alive)
    assert r.amp.counters.setpoints == 3 + 5 * 3


def test_the_first_dac_bit_beyond_the_rounded_limit_is_clamped(rig):
    """The half-bit slack lets the host's own limit, rounded to DAC bits, pass; one bit
    further is clamped, for either sign, and every clamp is counted."""
    r = rig()
    yaw = r.io.actuators[0]
    r.power_and_enable()
    toward = 1 if yaw.current_to_bits.scale > 0 else -1   # DAC step that raises the current
    for sign in (1, -1):
        at_limit = yaw.current_to_dac(sign * yaw.maximum_current).value
        r.command(1, at_limit)
        assert not r.amp.state.current_limited[0]
        assert r.amp.reading().channels[1].setpoint == at_limit
        beyond = at_limit + sign * toward
        r.command(1, beyond)
        assert r.amp.state.current_limited[0] and r.amp.state.dac[0] == beyond
        # The current in use is the maximum, and so is the setpoint reported for it.
        clamped = yaw.current_to_dac(math.copysign(yaw.maximum_current, sign)).value
        assert r.amp.reading().channels[1].setpoint == clamped
    assert r.amp.counters.clamped[1] == 2


def test_a_channel_without_actuator_takes_any_setpoint_unclamped(rig):
    r = rig()
    r.board(power_enable_mask=True, power_enable=True)
    r.command(4, 0)                          # a DAC rail: far beyond any joint's limit
    assert r.amp.state.dac[3] == 0 and not r.amp.state.current_limited[3]
    reading = r.amp.reading().channels[4]
    assert (reading.setpoint, reading.current_limited) == (0, False)
    assert r.amp.counters.clamped[4] == 0 and r.amp.counters.setpoints == 1


# --- current safety check ----------------------------------------------------------------

NARROW = 100   # max_error_bits of the test configuration


@pytest.fixture
def narrow_io():
    return dataclasses.replace(load_io_config(), current_safety_max_error_bits=NARROW)


def _commanded_current(act, dac):
    current = act.dac_to_current(dac)
    limit = act.maximum_current + 0.5 / abs(act.current_to_bits.scale)
    return math.copysign(act.maximum_current, current) if abs(current) > limit else current


def _measure_exactly(r, dac, measured_bits):
    """Channel 1 on at ``dac``, drawing what makes its current ADC read ``measured_bits``."""
    yaw = r.io.actuators[0]
    r.power_and_enable([dac, r.dac_for(1, 0.0), r.dac_for(2, 0.0)])
    fault = yaw.adc_to_current(measured_bits) - _commanded_current(yaw, dac)
    r.amp.inject_current_fault(1, fault)
    assert r.amp.state.amp_on[0]
    assert r.amp.reading().channels[1].current == measured_bits


@pytest.mark.parametrize("dac, measured, trips", [
    (32768, 32000, 1),    # measured at the deadband's lower edge: checked (outside the band)
    (32768, 32001, 0),    # strictly inside the deadband: skipped
    (32768, 33536, 1),    # the upper edge: checked
    (32768, 33535, 0),
    (2304, 1000, 0),      # command at the rail margin: skipped
    (2305, 1000, 1),      # one bit inside it: checked, and 1000 is outside the band
    (63231, 64500, 0),    # the other rail
    (63230, 64500, 1),
    (40000, 40100, 0),    # band of 40000 (mirror 25535) with 100 bits: 25435 .. 40100
    (40000, 40101, 1),
    (40000, 25435, 0),
    (40000, 25434, 1),
])
def test_current_check_deadband_rail_margin_and_band_edges(rig, narrow_io, dac, measured, trips):
    r = rig(io_config=narrow_io)
    _measure_exactly(r, dac, measured)
    r.run(0.100, every_ms=r.keep_alive)
    assert sum(r.amp.counters.safety_trips.values()) == trips
    assert r.amp.state.safety_disable[0] == bool(trips)


def test_an_amplifier_off_ahead_of_others_does_not_stop_their_check(rig):
    """Channel 1 is never enabled; channel 2, enabled after 20 ms with a fault, trips 50 ms
    after its enable: the check covers every channel, whether it was on before or not."""
    r = rig()
    pitch = r.io.actuators[1]
    r.board(power_enable_mask=True, power_enable=True)
    r.run(0.020, every_ms=r.keep_alive)
    r.amp.inject_current_fault(2, 0.6)
    r.command(2, r.dac_for(1, 0.5), enable_mask=True, enable=True)
    on = r.clock.t
    r.run(0.100, every_ms=r.keep_alive)
    assert r.amp.counters.safety_trips == {2: 1}
    assert r.amp.trips[-1] == pytest.approx((on + 0.050, "safety", 2), abs=1e-9)
    assert pitch.channel == 2 and not r.amp.state.amp_on[0]


def test_the_50ms_count_starts_at_the_mismatch_and_a_trip_needs_a_new_enable(rig):
    r = rig()
    r.power_and_enable([r.dac_for(0, 0.5), r.dac_for(1, 0.0), r.dac_for(2, 0.0)])
    r.run(0.200, every_ms=r.keep_alive)                 # on and matching for 200 ms
    assert not r.amp.trips
    r.amp.inject_current_fault(1, 0.6)
    fault_at = r.clock.t
    r.run(0.100, every_ms=r.keep_alive)
    assert r.amp.trips == [pytest.approx((fault_at + 0.050, "safety", 1), abs=1e-9)]
    # A power-enable clears the safety latch, but the amplifier needs its enable again.
    r.board(power_enable_mask=True, power_enable=True)
    r.run(0.010, every_ms=r.keep_alive)
    assert not r.amp.state.safety_disable[0] and not r.amp.state.amp_on[0]
    assert not r.amp.state.enable_request[0]
    r.command(1, r.amp.state.dac[0], enable_mask=True, enable=True)   # fault still there
    again = r.clock.t
    r.run(0.100, every_ms=r.keep_alive)
    assert r.amp.trips[-1] == pytest.approx((again + 0.050, "safety", 1), abs=1e-9)
    assert r.amp.counters.safety_trips[1] == 2


def test_the_50ms_count_starts_when_the_amplifier_comes_on_after_the_mv_good_hold_off(rig):
    """Enabled at 0 s with a fault, held off by MV_GOOD for 40 ms: off, the channel is not
    checked; the mismatch counts from 40 ms, so the trip is at 90 ms."""
    r = rig(mv_good_delay=0.040)
    r.amp.inject_current_fault(1, 0.6)
    r.power_and_enable([r.dac_for(0, 0.5), r.dac_for(1, 0.0), r.dac_for(2, 0.0)])
    r.run(0.039, every_ms=r.keep_alive)
    assert not r.amp.state.amp_on[0] and not r.amp.trips
    r.run(0.100, every_ms=r.keep_alive)
    assert r.amp.trips == [pytest.approx((0.090, "safety", 1), abs=1e-9)]
