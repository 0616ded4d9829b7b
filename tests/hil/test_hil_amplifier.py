"""EmulatedAmplifier: power/enable sequencing, watchdog, current clamp and check, brakes,
the conversion chain and frame rejection, driven frame by frame on a simulated clock."""
import socket

import pytest

from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.wire.can_codec import AdcFeedback, CanFrame, QlaCanCodec, Status
from fgds_fmu.hil.wire.eth_codec import QlaEthCodec
from fgds_fmu.hil.io_config import WATCHDOG_TICK_S
from fgds_fmu.hil.loop import SimClock
from fgds_fmu.hil.transport import CanTransport, UdpTransport

T = 1e-3
BOARD = 6


def test_enable_needs_power_and_power_off_clears_the_enables(rig):
    r = rig()
    r.command(1, r.dac_for(0, 0.0), enable_mask=True, enable=True)
    assert r.amp.counters.refused["enable_without_power"] == 1
    assert r.amp.state.enable_request == (False,) * 4
    r.board(power_enable_mask=True, power_enable=True)
    assert r.amp.state.power and not any(r.amp.state.amp_on)    # the refused enable is gone
    r.power_and_enable()
    r.run(T)
    assert r.amp.state.amp_on[:3] == (True, True, True) and not r.amp.state.amp_on[3]
    status = r.burst()[(Status, 0)]
    assert (status.amp_enabled, status.power_enable, status.mv_good) == (0b0111, True, True)
    r.board(power_enable_mask=True, power_enable=False)
    assert not any(r.amp.state.amp_on) and not any(r.amp.state.enable_request)
    r.board(power_enable_mask=True, power_enable=True)
    r.run(T)
    assert not any(r.amp.state.amp_on), "amplifiers came back without an enable"


def test_mv_good_delay_holds_the_amplifiers_off(rig):
    r = rig(mv_good_delay=0.040)    # the firmware holds the amps 40 ms after MV_GOOD rises
    r.power_and_enable()
    r.run(0.039, every_ms=r.keep_alive)
    state = r.amp.state
    # MV_GOOD follows power; the amplifiers stay off until 40 ms after it rose.
    assert state.power and state.mv_good and not any(state.amp_on)
    assert state.enable_request[:3] == (True,) * 3
    r.run(0.001, every_ms=r.keep_alive)
    assert r.amp.state.mv_good and r.amp.state.amp_on[:3] == (True,) * 3


def _time_off(r, every_ms=None):
    """Tick until amplifier 1 is off; return the time of the trip that turned it off."""
    while r.amp.state.amp_on[0]:
        r.run(T, every_ms)
        assert r.clock.t < 10.0, "amplifier 1 never turned off"
    return r.amp.trips[-1][0]


def test_watchdog_trips_30ms_after_the_last_write_and_latches(rig):
    r = rig()
    # No host yet: the watchdog counts from power-up (BoardRegs.v), so the board reports a
    # timeout 30 ms after start -- harmless, nothing is powered -- and power clears it.
    r.run(0.100)
    assert r.amp.state.watchdog_timeout and [t[1:] for t in r.amp.trips] == [("watchdog", 0)]
    assert r.amp.trips[0][0] == pytest.approx(0.030, abs=1e-9)
    effort = 0.5
    r.power_and_enable([a.effort_to_dac(effort).value for a in r.io.actuators])
    r.run(0.050, every_ms=r.keep_alive)
    last_write = r.clock.t - T                     # keep_alive ran before the last tick
    assert r.amp.state.amp_on[:3] == (True,) * 3
    off = _time_off(r)
    assert off == pytest.approx(last_write + 0.030, abs=1e-9)
    assert r.amp.state.watchdog_timeout and r.amp.trips[-1][1] == "watchdog"
    r.run(T)
    assert r.amp.state.effort == (0.0, 0.0, 0.0)
    assert r.burst()[(Status, 0)].watchdog_timeout
    # Commands without an enable refresh nothing back on: the timeout stays latched.
    r.run(0.050, every_ms=r.keep_alive)
    assert r.amp.state.watchdog_timeout and not any(r.amp.state.amp_on)
    # An amplifier enable clears the latch (BoardRegs.v).
    r.command(1, r.amp.state.dac[0], enable_mask=True, enable=True)
    assert not r.amp.state.watchdog_timeout and r.amp.state.amp_on[0]
    # A power-enable clears it as well, but the amplifiers still need their enables.
    _time_off(r)
    r.board(power_enable_mask=True, power_enable=True)
    assert not r.amp.state.watchdog_timeout and not any(r.amp.state.amp_on)


def test_watchdog_period_is_written_by_the_host_and_0_disables_it(rig):
    r = rig()
    ticks = round(0.005 / WATCHDOG_TICK_S)
    r.board(power_enable_mask=True, power_enable=True, watchdog_mask=True,
            watchdog_period=ticks)
    assert r.amp.state.watchdog_ticks == ticks
    r.command(1, r.dac_for(0, 0.0), enable_mask=True, enable=True)
    write = r.clock.t
    assert _time_off(r) == pytest.approx(write + ticks * WATCHDOG_TICK_S, abs=1e-9)
    r.board(power_enable_mask=True, power_enable=True, watchdog_mask=True, watchdog_period=0)
    r.command(1, r.dac_for(0, 0.0), enable_mask=True, enable=True)
    r.run(0.5)
    assert r.amp.state.amp_on[0] and r.amp.counters.watchdog_trips == 1


def test_current_beyond_the_maximum_is_clamped_and_reported(rig):
    r = rig()
    yaw = r.io.actuators[0]
    r.power_and_enable([r.dac_for(0, 2.0), r.dac_for(1, 0.5), r.dac_for(2, 0.0)])
    r.run(T, every_ms=r.keep_alive)
    state = r.amp.state
    assert state.current_limited[:3] == (True, False, False)
    assert r.amp.counters.clamped[1] >= 1 and r.amp.counters.clamped[2] == 0
    # Effort of exactly the maximum current (the plant's own limit is the same value).
    assert abs(state.effort[0]) == pytest.approx(yaw.maximum_current / yaw.effort_to_current_scale)
    burst = r.burst()
    adc = burst[(AdcFeedback, 1)]
    assert adc.current_control_error and not burst[(AdcFeedback, 2)].current_control_error
    assert yaw.adc_to_current(adc.current) == pytest.approx(1.34, abs=2e-4)
    # Within the limit (rounding of the host's own limit included) nothing is flagged.
    r.command(1, yaw.current_to_dac(1.34).value)
    assert not r.amp.state.current_limited[0]


def test_current_check_trips_after_50ms_of_mismatch(rig):
    r = rig()
    # 0.5 A commanded, 1.0 A drawn (a fault): 0.5 A = 2621 bits beyond the command's
    # magnitude, more than the 0x900 (2304 bits) the firmware allows (SafetyCheck.v).
    r.amp.inject_current_fault(1, 0.5)
    r.power_and_enable([r.dac_for(0, 0.5), r.dac_for(1, 0.0), r.dac_for(2, 0.0)])
    on = r.clock.t
    off = _time_off(r, every_ms=r.keep_alive)
    assert r.amp.trips[-1][1:] == ("safety", 1)
    assert off - on == pytest.approx(0.050, abs=1e-9)
    state = r.amp.state
    assert state.safety_disable == (True, False, False, False)
    assert state.amp_on[1:3] == (True, True), "the check trips one amplifier only"
    r.run(T, every_ms=r.keep_alive)
    burst = r.burst()
    assert burst[(Status, 0)].safety_amp_disable == 0b0001
    assert burst[(AdcFeedback, 1)].safety_amp_disable
    r.command(1, r.dac_for(0, 0.0), enable_mask=True, enable=True)
    assert not r.amp.state.safety_disable[0] and r.amp.state.amp_on[0]


@pytest.mark.parametrize("current, fault, check, trips", [
    (0.5, 0.40, True, 0),     # 0.40 A = 2097 bits beyond the command: inside the band
    (0.5, -1.3, True, 0),     # -0.8 A drawn: opposite sign, smaller magnitude: inside too
    (2.0, 0.0, True, 0),      # clamped to 1.34 A: less than commanded never trips
    (0.5, 0.6, False, 0),     # beyond the band, but the check is switched off
    (0.5, -1.6, True, 1),     # -1.1 A drawn: 0.6 A beyond the command's magnitude
])
def test_current_check_band_and_switch(rig, current, fault, check, trips):
    r = rig(current_check=check)
    r.amp.inject_current_fault(1, fault)
    r.power_and_enable([r.dac_for(0, current), r.dac_for(1, 0.0), r.dac_for(2, 0.0)])
    r.run(0.200, every_ms=r.keep_alive)
    assert sum(r.amp.counters.safety_trips.values()) == trips
    assert r.amp.state.amp_on[0] == (trips == 0)


def test_dac_to_effort_through_the_io_configuration(rig):
    r = rig()
    wanted = (1.2, -0.8, 3.0)
    dacs = [a.effort_to_dac(e).value for a, e in zip(r.io.actuators, wanted)]
    r.power_and_enable(dacs)
    r.run(T, every_ms=r.keep_alive)
    for act, e, applied in zip(r.io.actuators, wanted, r.amp.state.effort):
        one_bit = 1.0 / abs(act.current_to_bits.scale) / act.effort_to_current_scale
        assert abs(applied - e) <= one_bit


@pytest.mark.parametrize("plant", ["python", "fmu"])
def test_amplifiers_off_joints_fall_unless_braked(rig, plant):
    q0 = (0.3, 0.4, 0.12)
    free = rig(plant=plant, q0=q0)
    free.run(0.2)
    moved = [abs(a - b) for a, b in zip(free.amp.q, q0)]
    assert max(moved) > 1e-3, "gravity should move a joint whose amplifier is off"
    braked = rig(plant=plant, q0=q0, brakes=(True, True, True))
    braked.run(0.2)
    assert braked.amp.q == pytest.approx(list(q0), abs=1e-12)
    assert braked.amp.qd == [0.0, 0.0, 0.0] and braked.amp.state.held == (True,) * 3
    one = rig(plant=plant, q0=q0, brakes=(False, True, False))
    one.run(0.2)
    assert one.amp.q[1] == pytest.approx(q0[1], abs=1e-12)
    assert [abs(one.amp.q[j] - q0[j]) for j in (0, 2)] == pytest.approx([moved[0], moved[2]],
                                                                        rel=0.2, abs=1e-4)
    # Amplifier on: the brake releases and the effort acts.
    braked.power_and_enable([a.effort_to_dac(0.0).value for a in braked.io.actuators])
    braked.run(0.05, every_ms=braked.keep_alive)
    assert braked.amp.state.held == (False,) * 3
    assert max(abs(a - b) for a, b in zip(braked.amp.q, q0)) > 1e-5


def test_invalid_and_old_frames_are_counted_and_never_applied(rig, ref):
    r = rig()
    r.power_and_enable()
    before = r.amp.state
    good = r.codec.encode_command(1, 40000, seq=100, enable_mask=True, enable=False)
    bad_crc = CanFrame(good.arbitration_id, good.data[:7] + bytes([good.data[7] ^ 1]))
    reserved = r.codec.encode_command(1, 40000, seq=101)
    data = bytearray(reserved.data)
    data[3] |= 0x80                                    # a reserved bit, CRC fixed up
    data[7] = ref.frame_crc(good.arbitration_id, bytes(data[:7]))
    other_board = QlaCanCodec(7).encode_command(1, 40000, seq=100)
    for frame in (bad_crc, CanFrame(good.arbitration_id, good.data[:6]),
                  CanFrame(good.arbitration_id, bytes(data)), other_board):
        r._send(frame)
    r._send(r.codec.encode_command(1, 40000, seq=r.seq[1] - 1))   # repeat of the last one
    r._send(r.codec.encode_command(1, 40000, seq=(r.seq[1] - 5) % 256))   # older
    assert r.amp.state == before
    link = r.amp.link_counters()
    assert link["rejected"] == {"bad_crc": 1, "bad_dlc": 1, "bad_field": 1, "wrong_board": 1}
    assert (link["duplicate"], link["stale"]) == (1, 1)


# --- UDP ------------------------------------------------------------------------------

def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class UdpRig:
    """An amplifier on a UDP socket of 127.0.0.1 and a raw host (codec + socket)."""

    def __init__(self, **amp_kwargs):
        from fgds_fmu.hil.transport.fpga_udp import FpgaUdpTransport, board_address
        self.clock = SimClock()
        port = free_udp_port()
        self.amp_udp = FpgaUdpTransport([BOARD], "127.0.0.1", port=port, broadcast=False,
                                        multicast=False)
        self.host = UdpTransport((board_address("127.0.0.1", BOARD), port))
        self.codec = QlaEthCodec(BOARD)
        self.amp = EmulatedAmplifier(self.amp_udp, clock=self.clock, **amp_kwargs)
        self.amp.start()

    def exchange(self, packet):
        self.host.send(packet)
        self.amp.poll(timeout=0.5)
        reply = self.host.recv(0.05)
        return None if reply is None else self.codec.decode_response(reply)

    def close(self):
        self.amp.close()
        self.host.close()
        self.amp_udp.close()


@pytest.fixture
def udp_rig():
    r = UdpRig()
    yield r
    r.close()


def test_udp_reads_writes_watchdog_and_preload(udp_rig, io_config):
    r = udp_rig
    lay = r.codec.layout
    status = lay.registers["STATUS"]
    response = r.exchange(r.codec.encode_block_read_request(5))
    assert response.tl == 5 and status.get(response.data.status, "BOARD_ID") == BOARD
    # The firmware answers a repeated request again: labels are echoed, never ranked.
    assert r.exchange(r.codec.encode_block_read_request(5)).tl == 5
    assert r.exchange(r.codec.encode_quadlet_write(0, 0x0000, 0x000C0000)) is None  # power
    yaw = io_config.actuators[0]
    dac = yaw.current_to_dac(0.5).value
    enable = (1 << 31) | (1 << 29) | (1 << 28) | dac
    r.exchange(r.codec.encode_block_write(0, [enable, 0, 0, 0], 0))
    r.exchange(r.codec.encode_quadlet_write(1, 0x0003, 192))             # 1 ms watchdog
    r.exchange(r.codec.encode_quadlet_write(2, 0x0014, 0x800000 + 1234))  # preload ch 1
    response = r.exchange(r.codec.encode_block_read_request(6))
    d = response.data
    mstat = lay.registers["MOTOR_STATUS"]
    assert status.get(d.status, "PWR_ENABLE") and status.get(d.status, "AMP_ENABLED") == 1
    assert mstat.get(d.motor_status[0], "AMP_STATUS") == 1
    assert mstat.get(d.motor_status[0], "LAST_SETPOINT") == dac
    assert d.enc_position[0] & 0xFFFFFF == 0x800000 + 1234
    assert yaw.adc_to_current(d.adc[0] & 0xFFFF) == pytest.approx(0.5, abs=2e-4)
    assert r.amp.state.watchdog_ticks == 192
    r.clock.t = 0.0015
    r.amp.tick()
    assert r.amp.state.watchdog_timeout and r.amp.trips[-1][1] == "watchdog"


def test_udp_rejects_corrupt_packets_and_reports_them(udp_rig):
    r = udp_rig
    packet = bytearray(r.codec.encode_block_read_request(1))
    packet[12] ^= 0x10
    assert r.exchange(bytes(packet)) is None
    assert r.exchange(b"\x00" * 7) is None
    response = r.exchange(r.codec.encode_block_read_request(2))
    assert response.extra.num_packet_error == 2          # the FPGA's numPacketError
    assert r.amp.link_counters()["rejected"] == {"bad_header_crc": 1, "bad_length": 1}
    assert not r.amp.state.power and r.amp.counters.setpoints == 0


def test_constructor_rejects_bad_options(virtual_channel):
    with CanTransport("virtual", virtual_channel) as bus:
        for kwargs, message in (({"brakes": (True,)}, "one flag per joint"),
                                ({"mv_good_delay": -1.0}, "mv_good_delay"),
                                ({"protocol": "serial"}, "protocol"),
                                ({"plant": "matlab"}, "unknown plant")):
            with pytest.raises(ValueError, match=message):
                EmulatedAmplifier(bus, **kwargs)
        amp = EmulatedAmplifier(bus)
        with pytest.raises(RuntimeError, match="start"):
            amp.poll()
        amp.close()


def test_reading_is_the_io_configuration_chain_term_for_term(virtual_channel):
    """reading() computes encoder, velocity and pot with the IO configuration's line
    constants inlined: the same values as the ActuatorIo methods, and the same errors for
    a non-finite state."""
    import math
    import random

    from fgds_fmu.hil.io_config import ENCODER_MASK, ENCODER_MIDRANGE

    t = CanTransport("virtual", virtual_channel)
    try:
        amp = EmulatedAmplifier(t, clock=SimClock())
        rng = random.Random(3)
        for _ in range(300):
            q = [rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-0.5, 0.5)]
            qd = [rng.choice([0.0, rng.uniform(-5, 5)]) for _ in range(3)]
            amp._plant.q, amp._plant.qd = q, qd
            reading = amp.reading()
            for j, act in enumerate(amp.io.actuators):
                c = reading.channels[act.channel]
                exact = act.bits_to_position.invert(q[j])
                counts = round(exact)
                assert c.encoder == (counts + ENCODER_MIDRANGE) & ENCODER_MASK
                assert c.velocity == act.velocity_to_counts_per_s(qd[j])
                assert c.pot == act.position_to_pot(q[j]).value
                v = c.velocity
                part = exact - math.floor(exact) if v > 0 else math.ceil(exact) - exact
                assert c.since_edge_s == (part / abs(v) if v else math.inf)
        for bad_q, bad_qd, error in ((math.nan, 0.0, ValueError), (math.inf, 0.0, OverflowError),
                                     (0.1, math.nan, ValueError), (0.1, math.inf, ValueError)):
            amp._plant.q, amp._plant.qd = [bad_q, 0.0, 0.1], [bad_qd, 0.0, 0.0]
            with pytest.raises(error):
                amp.reading()
    finally:
        t.close()


def test_poll_with_a_limit_reads_no_further_and_handles_the_same(virtual_channel):
    """poll(limit=n) ends after n frames without the reads that would find the bus empty;
    limit 0 reads nothing; the frames are applied as by a poll without limit."""
    host = CanTransport("virtual", virtual_channel)
    link = CanTransport("virtual", virtual_channel)
    try:
        codec = QlaCanCodec(BOARD)
        results = []
        for limit in (None, 4):
            clock = SimClock()
            amp = EmulatedAmplifier(link, clock=clock)
            amp.start()
            while host.recv(0) is not None:        # the power-on burst
                pass
            calls = []
            recv = link.recv
            link.recv = lambda timeout=None, calls=calls, recv=recv: (  # type: ignore[method-assign]
                calls.append(timeout) or recv(timeout))
            try:
                assert amp.poll(0.0, 0.0, 0) == 0 and calls == []
                host.send(codec.encode_board_control(seq=1, power_enable_mask=True,
                                                     power_enable=True))
                for ch in (1, 2, 3):
                    host.send(codec.encode_command(ch, 33000, seq=1, enable_mask=True,
                                                   enable=True))
                assert amp.poll(0.0, 0.0, limit) == 4
            finally:
                del link.recv
            assert len(calls) == (4 if limit else 6)
            results.append((amp.state, amp.counters_dict()))
            amp.close()
        assert results[0] == results[1]
    finally:
        host.close()
        link.close()
