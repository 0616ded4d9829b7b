"""ControllerAdapter's cycle on UDP: the reference is that of the instant the read request
left (while the board answers), and the poll ends with the answer to that read, leaving
what is queued behind it for the next poll (counted there as what it is)."""
import time

import numpy as np
import pytest

from fgds_fmu.hil.session import open_session

T = 1e-3


def _enabled_udp_session():
    s = open_session("udp", rate=1.0 / T)
    s.run(0.05)
    assert s.adapter.state.value == "enabled"
    return s


def _answer(s) -> None:
    """Let the emulated board take what the adapter sent and answer it (loopback)."""
    deadline = time.monotonic() + 2.0
    while s.amplifier.poll(0.001) == 0:
        assert time.monotonic() < deadline, "the emulated board got nothing"


@pytest.mark.parametrize("late", [0.0, 0.4e-3, 5e-3])
def test_the_reference_is_that_of_the_read_request(late):
    with _enabled_udp_session() as s:
        t_request = s.clock.t = 0.0512
        s.adapter.open_cycle()
        s.clock.t = t_request + late            # the answer and the control come later
        _answer(s)
        assert s.adapter.poll(1.0)
        cycle = s.adapter.control()
        assert cycle.fresh and cycle.time == t_request
        for got, want in zip((cycle.q_ref, cycle.qd_ref, cycle.qdd_ref),
                             s.adapter.trajectory.sample(t_request)):
            np.testing.assert_array_equal(got, want)
        # Without a request in flight (CAN's way, or a cycle that sent none) the
        # reference is that of the control instant.
        s.clock.t = t_request + 0.002
        cycle = s.adapter.control()
        assert not cycle.fresh and cycle.time == t_request + 0.002
        np.testing.assert_array_equal(cycle.q_ref,
                                      s.adapter.trajectory.sample(t_request + 0.002)[0])


def test_the_poll_ends_with_the_answer_and_leaves_the_rest_queued():
    with _enabled_udp_session() as s:
        adapter, link = s.adapter, s.adapter._link
        s.clock.t = 0.0512
        adapter.open_cycle()
        _, quadlet_read = link.quadlet_read(4)       # a second request behind the read
        adapter.transport.send(quadlet_read)
        deadline = time.monotonic() + 2.0
        answered = 0
        while answered < 2:
            answered += s.amplifier.poll(0.001)
            assert time.monotonic() < deadline
        time.sleep(0.01)                             # both answers are queued now
        received = link.counters.received
        assert adapter.poll(1.0)
        assert link.counters.received == received + 1   # the block response alone
        assert adapter.control().fresh
        # The quadlet answer is still there for the next poll, which counts it as an
        # answer to no outstanding read and finds no sample in it.
        refused = link.unexpected_label + sum(link.counters.rejected.values())
        assert not adapter.poll(0.0)
        assert link.counters.received == received + 2
        assert link.unexpected_label + sum(link.counters.rejected.values()) == refused + 1


class ListTrajectory:
    """The default sinusoid, sampled as plain lists (any sequence is a reference)."""

    def __init__(self):
        from fgds_fmu.trajectory import SinusoidTrajectory

        self.base = SinusoidTrajectory()

    def sample(self, t):
        return tuple(x.tolist() for x in self.base.sample(t))


@pytest.mark.parametrize("transport", ["virtual", "udp"])
def test_a_trajectory_may_sample_lists(transport):
    with open_session(transport, rate=1.0 / T, trajectory=ListTrajectory()) as s:
        run = s.run(0.1)
    assert s.adapter.state.value == "enabled" and not run.disables
