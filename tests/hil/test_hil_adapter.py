"""ControllerAdapter: SI conversion (encoder wrap-around), enabling on the wire, disabling on
lost feedback, tracking error, amplifier faults and controller errors, rejection of bad
feedback, saturation counting, velocity sources -- in lock-step runs on virtual CAN / UDP."""
import json

import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.hil.adapter import ControllerAdapter
from fgds_fmu.hil.wire.can_codec import BoardControl, CanFrame, ChannelCommand, QlaCanCodec
from fgds_fmu.hil.io_config import DEFAULT_IO_CONFIG, ENCODER_MIDRANGE, load_io_config
from fgds_fmu.hil.loop import SimClock
from fgds_fmu.hil.session import open_session
from fgds_fmu.hil.transport import CanTransport
from fgds_fmu.trajectory import SinusoidTrajectory

T = 1e-3
TRANSPORTS = ["virtual", "udp"]


class Jump:
    """The default sinusoid, with ``offset`` added to the reference from ``at`` s on."""

    def __init__(self, at, offset):
        self.base, self.at, self.offset = SinusoidTrajectory(), at, np.asarray(offset, float)

    def sample(self, t):
        q, qd, qdd = self.base.sample(t)
        return (q + self.offset if t >= self.at else q), qd, qdd


class Counting:
    """A controller from fgds_fmu.control, counting its steps (the object is shared)."""

    def __init__(self, inner, fail_at=None):
        self.inner, self.steps, self.fail_at = inner, 0, fail_at
        self.name = inner.name

    def reset(self):
        self.inner.reset()

    def step(self, *args):
        self.steps += 1
        if self.steps == self.fail_at:
            raise ValueError("q must be finite, got [nan, 0.0, 0.0]")
        return self.inner.step(*args)


def test_encoder_wrap_around_is_unwrapped_through_the_adapter(tmp_path, io_config):
    # Calibrate the insertion encoder so that its 24-bit register wraps 5000 counts
    # (6.5 mm) above the start of the trajectory: the joint crosses it at t ~ 0.37 s.
    doc = json.loads(DEFAULT_IO_CONFIG.read_text())
    ins = io_config.actuators[2]
    start = SinusoidTrajectory().sample(0.0)[0][2]
    counts_at_start = ENCODER_MIDRANGE - 5000
    offset = start - counts_at_start * ins.bits_to_position.scale
    doc["actuators"][2]["encoder"]["bits_to_position"]["offset"] = offset
    path = tmp_path / "psm_io_wrap.json"
    path.write_text(json.dumps(doc))
    wrapped = load_io_config(path)
    with open_session("virtual", io_config=wrapped) as s:
        run = s.run(0.8)
    with open_session("virtual") as s:
        plain = s.run(0.8)
    r = run.result
    q_true, q_meas = r.data["q[3]"], r.data["q_meas[3]"]
    register = [wrapped.actuators[2].position_to_encoder(q) for q in q_true]
    assert register[0].overflow is False and register[-1].overflow is True
    assert register[-1].position < 0x100000, "the 24-bit register did not wrap"
    # The host's unwrapped position stays within half a count of the plant's.
    half_count = 0.5 * abs(ins.bits_to_position.scale)
    assert np.max(np.abs(q_meas - q_true)) <= half_count * (1 + 1e-6)
    assert run.adapter["disables"] == {}
    assert r.rms_tip_error() == pytest.approx(plain.result.rms_tip_error(), rel=1e-3)


def test_enabling_sequence_on_the_wire(virtual_channel):
    codec = QlaCanCodec(6)
    with open_session("virtual", channel=virtual_channel,
                      amplifier_options={"mv_good_delay": 0.020}) as s, \
            CanTransport("virtual", virtual_channel) as spy:
        seen = []

        def hook(k, t):                    # at the start of period k: what k - 1 sent
            while (frame := spy.recv(0.0)) is not None:
                msg = codec.decode(*frame)
                if type(msg) in (BoardControl, ChannelCommand):
                    seen.append((k - 1, msg))
        run = s.run(0.1, hook=hook)
    boards = [(k, m) for k, m in seen if type(m) is BoardControl]
    first = boards[0][1]
    assert (first.power_enable_mask, first.power_enable, first.relay_mask, first.relay) == \
        (True, True, True, True)
    assert first.watchdog_mask and first.watchdog_period == 0x1680      # 30 ms
    # Power is requested until a sample shows power and MV_GOOD (the first one: MV_GOOD
    # follows power); the enables from then (period 1) until the sample at 20 ms shows the
    # amplifiers on -- the firmware holds them off that long after MV_GOOD rises -- then
    # never again.
    assert [k for k, _ in boards] == [0]
    enables = [k for k, m in seen if type(m) is ChannelCommand and m.enable_mask]
    assert all(m.enable for k, m in seen if type(m) is ChannelCommand and m.enable_mask)
    assert sorted(set(enables)) == list(range(1, 20)) and len(enables) == 3 * 19
    assert len([m for _, m in seen if type(m) is ChannelCommand]) == 3 * 99
    states = run.result.data["adapter_state"]
    assert (states[:20] == 0).all() and (states[20:] == 1).all()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_lost_feedback_disables_within_the_timeout(transport):
    faults = {"to_adapter": "blackout=0.3@1.0"}
    with open_session(transport, faults=faults) as s:
        run = s.run(0.6)
    (t_disable, reason), = run.disables
    assert reason.startswith("feedback lost")
    # The last sample is the one at 0.299 s; 20 ms later (plus the period in which the
    # absence is noticed) the adapter gives up.
    assert 0.299 + 0.020 <= t_disable <= 0.299 + 0.020 + 2 * T
    r = run.result
    k = int(round(t_disable / T))
    # Its amplifier-off commands still reach the amplifier: off at once, no watchdog.
    assert r.data["amp_on"][k + 1] == 0 and (r.data["amp_on"][k + 1:] == 0).all()
    assert not run.trips and run.adapter["disables"] == {"feedback lost": 1}
    assert (r.joint("tau")[k:] == 0).all()


@pytest.mark.parametrize("joint, offset", [(0, 0.6), (1, -0.6), (2, 0.06)])
def test_tracking_error_beyond_dvrk_tolerance_disables(joint, offset):
    jump = np.zeros(3)
    jump[joint] = offset
    with open_session("virtual", trajectory=Jump(0.2, jump)) as s:
        run = s.run(0.3)
    (t_disable, reason), = run.disables
    assert t_disable == pytest.approx(0.2) and reason.startswith(f"tracking error: joint {joint + 1}")
    assert (run.result.data["amp_on"][202:] == 0).all()


def test_amplifier_fault_disables_the_adapter_and_re_enable_recovers():
    # Only the commands are lost: the amplifier's watchdog trips, the feedback says so.
    with open_session("virtual", faults={"to_amplifier": "blackout=0.2@0.05"}) as s:
        def hook(k, t):
            if k == 300:
                s.adapter.re_enable()
        run = s.run(0.6, hook=hook)
        with pytest.raises(RuntimeError, match="needs the disabled state, the adapter is enabled"):
            s.adapter.re_enable()
    (t_trip, kind, _), = run.trips
    assert kind == "watchdog" and t_trip == pytest.approx(0.199 + 0.030)
    (t_disable, reason), = run.disables
    # The sample after the trip reports the timeout; the adapter reacts in that period.
    assert reason == "amplifier off: watchdog timeout"
    assert t_disable == pytest.approx(t_trip + T)
    r = run.result
    assert (r.data["amp_on"][231:300] == 0).all() and (r.data["amp_on"][302:] == 7).all()
    assert run.adapter["re_enables"] == 1 and r.data["adapter_state"][-1] == 1
    error = np.abs(r.joint("q") - r.joint("q_ref"))[-100:]
    assert (error.max(axis=0) < [0.01, 0.01, 0.01]).all()


def test_bad_feedback_frames_are_rejected_and_never_used(virtual_channel):
    """Replay a real burst stream into a fresh adapter with duplicates, corruption, a
    missing frame and a reordered pair."""
    clock = SimClock()
    with open_session("virtual", channel=virtual_channel) as s, \
            CanTransport("virtual", virtual_channel) as spy:
        s.run(0.005)
        bursts = []
        while (frame := spy.recv(0.0)) is not None:
            if frame.arbitration_id in (0x66, 0x76) or 0x86 <= frame.arbitration_id <= 0xF6:
                bursts.append(frame)
    per_burst = 8
    bursts = [bursts[i:i + per_burst] for i in range(0, len(bursts), per_burst)]
    replay_channel = virtual_channel + "-replay"
    with CanTransport("virtual", replay_channel) as amp_side, \
            CanTransport("virtual", replay_channel) as host:
        adapter = ControllerAdapter(host, make_controller("fgds"), SinusoidTrajectory(),
                                    clock=clock)
        for frame in bursts[0]:
            amp_side.send(frame)
        assert adapter.poll() and adapter.control().fresh
        for frame in bursts[0]:                          # the same burst again
            amp_side.send(frame)
        assert not adapter.poll()
        good = bursts[1]
        bad = CanFrame(good[0].arbitration_id, bytes([good[0].data[0] ^ 4]) + good[0].data[1:])
        for frame in [bad] + good[1:]:                   # ENC ch1 corrupt -> incomplete
            amp_side.send(frame)
        assert not adapter.poll()
        third = bursts[2]
        for frame in [third[1], third[0]] + third[2:]:   # reordered ENC pair: fine
            amp_side.send(frame)
        assert adapter.poll()
        counters = adapter.counters_dict()["link"]
        assert counters["duplicate"] == per_burst and counters["rejected"] == {"bad_crc": 1}
        # The ENC ch1 frame of burst 1 never came: its stream shows one frame lost.
        assert counters["accepted"] == per_burst * 2 + 7 and counters["lost"] == 1
        assert adapter.control().fresh and adapter.counters.fresh == 2
        # STATUS of burst 3 arrives after ENC ch1 of burst 4: no sample mixes the two.
        fourth, fifth = bursts[3], bursts[4]
        for frame in fourth[:-1] + [fifth[0], fourth[-1]]:
            amp_side.send(frame)
        assert not adapter.poll()
        for frame in fifth[1:]:
            amp_side.send(frame)
        assert adapter.poll()
        assert adapter.control().fresh
        assert adapter.last_reading.clock == pytest.approx(0.004, abs=1e-7)   # burst 4's
        assert adapter.last_reading.channels[1].encoder == \
            QlaCanCodec(6).decode(*fifth[0]).position


def test_saturation_is_counted_and_the_limit_applied():
    class Hard:
        name = "hard"

        def reset(self):
            pass

        def step(self, *args):
            return np.array([100.0, -100.0, 0.0])

    with open_session("virtual") as s:
        s.adapter.controller = Hard()
        run = s.run(0.01)
        state = s.amplifier.state
    assert run.adapter["saturated"] == {"1": 10, "2": 10}
    io = s.adapter.io
    limits = [a.maximum_current / a.effort_to_current_scale for a in io.actuators]
    # The host limited the current: the amplifier saw a legal setpoint, nothing clamped.
    assert state.effort[0] == pytest.approx(limits[0], rel=1e-3)
    assert state.effort[1] == pytest.approx(-limits[1], rel=1e-3)
    assert not any(state.current_limited) and run.amplifier["clamped"] == {}


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_the_same_controller_is_stepped_once_per_fresh_sample(transport):
    counting = Counting(make_controller("fgds"))
    with open_session(transport, faults={"to_adapter": "drop=0.2"}, seed=3) as s:
        s.adapter.controller = counting
        run = s.run(0.3)
    assert s.adapter.controller is counting
    assert counting.steps == run.adapter["fresh"] < run.adapter["cycles"] == 300
    assert run.adapter["missed"] == 300 - counting.steps and run.disables == []


def test_controller_error_disables_instead_of_commanding():
    counting = Counting(make_controller("ctm"), fail_at=50)
    with open_session("virtual") as s:
        s.adapter.controller = counting
        run = s.run(0.1)
    (t_disable, reason), = run.disables
    assert t_disable == pytest.approx(0.049) and reason.startswith("controller error")
    assert (run.result.joint("tau")[49:] == 0).all()
    assert (run.result.data["amp_on"][50:] == 0).all()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_velocity_sources(transport):
    results = {}
    for source in ("firmware", "software"):
        with open_session(transport, adapter_options={"velocity": source}) as s:
            results[source] = s.run(1.0).result
    for source, r in results.items():
        error = r.joint("qd_meas") - r.joint("qd")
        rms = np.sqrt(np.mean(error[100:] ** 2, axis=0))
        bound = 1e-4 if source == "firmware" else 2e-2
        assert (rms < bound).all(), (source, rms)
        assert (r.rms_tip_error() < 0.01).all()


def test_constructor_rejects_bad_options(virtual_channel):
    with CanTransport("virtual", virtual_channel) as bus:
        ctl, tr = make_controller("pid"), SinusoidTrajectory()
        for kwargs, message in (({"velocity": "magic"}, "velocity"),
                                ({"feedback_timeout": 0.0}, "feedback_timeout"),
                                ({"tracking_tolerance": (0.5, 0.5)}, "tracking_tolerance"),
                                ({"protocol": "serial"}, "protocol")):
            with pytest.raises(ValueError, match=message):
                ControllerAdapter(bus, ctl, tr, **kwargs)
