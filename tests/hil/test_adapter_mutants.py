"""ControllerAdapter disable / re-enable: what mutation testing found unpinned
(``docs/mutation_testing.md``). Lock-step sessions on virtual CAN and loopback UDP."""
import numpy as np
import pytest

from fgds_fmu.hil.wire.can_codec import ChannelCommand, QlaCanCodec
from fgds_fmu.hil.session import open_session
from fgds_fmu.hil.transport import CanTransport
from fgds_fmu.trajectory import SinusoidTrajectory

T = 1e-3


class Windows:
    """The default sinusoid with ``offset`` added inside each [start, end) window."""

    def __init__(self, offset, *windows):
        self.base, self.windows = SinusoidTrajectory(), windows
        self.offset = np.asarray(offset, float)

    def sample(self, t):
        q, qd, qdd = self.base.sample(t)
        inside = any(a <= t < b for a, b in self.windows)
        return (q + self.offset if inside else q), qd, qdd


def _zero_dacs(io):
    return [a.current_to_dac(0.0).value for a in io.actuators]


def test_a_disabled_adapter_commands_zero_current_and_reports_zero_effort():
    with open_session("virtual", trajectory=Windows((0.6, 0, 0), (0.2, 1.0))) as s:
        run = s.run(0.3)
        dac = list(s.amplifier.state.dac[:3])
        zero = _zero_dacs(s.adapter.io)
    (t_disable, reason), = run.disables
    assert t_disable == pytest.approx(0.2) and reason.startswith("tracking error")
    tau = run.result.joint("tau")
    assert (np.abs(tau[50:200]).max(axis=0) > 0.01).all()   # holding the arm up: not zero
    assert (tau[201:] == 0).all()
    assert dac == zero                                       # the off-commands carry 0 A


def test_a_second_fault_after_a_re_enable_switches_the_amplifiers_off_again():
    """Tracking error at 0.2 s, re-enable at 0.3 s, tracking error again at 0.45 s: the
    amplifiers are off at once both times (off-commands, not the watchdog); a second
    re-enable at 0.55 s brings them back; every disable and re-enable is counted."""
    trajectory = Windows((0.6, 0, 0), (0.2, 0.25), (0.45, 0.5))
    with open_session("virtual", trajectory=trajectory) as s:
        def hook(k, t):
            if k in (300, 550):
                s.adapter.re_enable()
        run = s.run(0.65, hook=hook)
    assert [round(t, 6) for t, _ in run.disables] == [0.2, 0.45]
    amp_on = run.result.data["amp_on"]
    assert (amp_on[320:450] == 7).all(), "re-enabled"
    assert (amp_on[452:550] == 0).all(), "the second disable switched the amplifiers off"
    assert (amp_on[570:] == 7).all(), "re-enabled again"
    assert run.adapter["disables"] == {"tracking error": 2} and run.adapter["re_enables"] == 2
    # The boards time out only once the host has stopped writing to amplifiers seen off.
    assert [kind for _, kind, _ in run.trips] == ["watchdog", "watchdog"]
    assert [t - d for (t, _, _), (d, _) in zip(run.trips, run.disables)] == \
        [pytest.approx(0.030, abs=3 * T)] * 2


def test_the_first_commands_after_a_re_enable_carry_no_old_effort(virtual_channel):
    """A re-enable followed by a period without a fresh sample sends zero-current DACs,
    never the effort computed before the fault."""
    codec = QlaCanCodec(6)
    with open_session("virtual", channel=virtual_channel,
                      trajectory=Windows((0.6, 0, 0), (0.2, 1.0))) as s, \
            CanTransport("virtual", virtual_channel) as spy:
        s.run(0.3)
        while spy.recv(0.0) is not None:
            pass
        s.adapter.re_enable()
        s.adapter.control()                      # nothing polled: no fresh sample
        sent = []
        while (frame := spy.recv(0.0)) is not None:
            msg = codec.decode(*frame)
            if type(msg) is ChannelCommand:
                sent.append(msg)
        zero = _zero_dacs(s.adapter.io)
    assert [m.dac for m in sent] == zero and all(m.valid for m in sent)


def test_a_disabled_adapter_stops_writing_once_the_amplifiers_are_seen_off():
    """UDP: after the off-commands are confirmed by a sample, the host writes nothing more,
    so the board's watchdog times out 30 ms after the last write (harmless: all off)."""
    with open_session("udp", trajectory=Windows((0.6, 0, 0), (0.2, 1.0))) as s:
        run = s.run(0.3)
    (t_disable, _), = run.disables
    (t_trip, kind, _), = run.trips
    assert kind == "watchdog" and t_disable + 0.030 <= t_trip <= t_disable + 0.030 + 3 * T


def test_each_period_records_the_reference_it_tracked():
    trajectory = SinusoidTrajectory()
    with open_session("virtual", trajectory=trajectory) as s:
        run = s.run(0.05)
    r = run.result
    t = r.data["time"]
    reference = [trajectory.sample(tk) for tk in t]
    for name, i in (("q_ref", 0), ("qd_ref", 1), ("qdd_ref", 2)):
        np.testing.assert_allclose(r.joint(name), [ref[i] for ref in reference], rtol=1e-12,
                                   atol=1e-15, err_msg=name)


def test_lost_feedback_reason_gives_the_time_without_a_sample():
    with open_session("virtual", faults={"to_adapter": "blackout=0.3@1.0"}) as s:
        run = s.run(0.4)
    (t_disable, reason), = run.disables
    prefix, suffix = "feedback lost: no complete sample for ", " ms"
    assert reason.startswith(prefix) and reason.endswith(suffix)
    ms = float(reason[len(prefix):-len(suffix)])
    # The last sample is the one at 0.299 s (the blackout starts at 0.3 s).
    assert ms == pytest.approx((t_disable - 0.299) * 1e3, abs=0.051)
    assert 20.0 <= ms <= 22.0        # more than the 20 ms timeout, to print precision


def test_amplifiers_that_never_come_on_end_in_an_enable_timeout():
    with open_session("virtual", amplifier_options={"mv_good_delay": 1.0},
                      adapter_options={"enable_timeout": 0.1}) as s:
        run = s.run(0.2)
    (t_disable, reason), = run.disables
    assert reason == "enable timeout: amplifiers not on after 0.1 s"
    assert t_disable == pytest.approx(0.101, abs=1.5 * T)
    assert run.adapter["disables"] == {"enable timeout": 1}


def test_a_safety_trip_is_named_in_the_disable_reason():
    with open_session("virtual") as s:
        def hook(k, t):
            if k == 100:
                s.amplifier.inject_current_fault(1, 1.0)
        run = s.run(0.3, hook=hook)
    t_trip, kind, channel = run.trips[0]       # later: the watchdog, once the host is silent
    assert (kind, channel) == ("safety", 1)
    (t_disable, reason), = run.disables
    assert reason == "amplifier off: safety disable mask 0x1"
    assert t_disable == pytest.approx(t_trip + T)


def test_amplifiers_switched_off_by_someone_else_are_named_by_their_mask():
    """Board power cut from outside the adapter (another host, an E-stop): no watchdog
    timeout and no safety disable, so the reason names the enabled mask."""
    from fgds_fmu.hil.links.base import BoardRequest

    with open_session("virtual") as s:
        amp = s.amplifier

        def hook(k, t):
            if k == 100:
                amp._apply_board(amp._board(None), BoardRequest(power=False))
        run = s.run(0.2, hook=hook)
    (t_disable, reason), = run.disables
    assert reason == "amplifier off: enabled mask 0x0"
    assert t_disable == pytest.approx(0.1 + T, abs=1.5 * T)
