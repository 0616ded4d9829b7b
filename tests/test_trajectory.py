"""Reference trajectories stay inside the dVRK limits and are consistent."""
import numpy as np
import pytest

from fgds_fmu.model.kinematics import LIMITS
from fgds_fmu.trajectory import PointToPointTrajectory, SinusoidTrajectory, make_trajectory


def sampled(traj, t_end, dt=1e-3):
    ts = np.arange(0.0, t_end, dt)
    return ts, np.array([np.concatenate(traj.sample(t)) for t in ts])


@pytest.mark.parametrize("traj", [SinusoidTrajectory(), PointToPointTrajectory()], ids=["sine", "p2p"])
def test_within_limits_and_derivatives_consistent(traj):
    t_end = getattr(traj, "duration", 10.0)
    ts, x = sampled(traj, t_end)
    q, v, a = x[:, :3], x[:, 3:6], x[:, 6:]
    assert np.all(q >= LIMITS.q_min - 1e-12) and np.all(q <= LIMITS.q_max + 1e-12)
    assert np.all(np.abs(v) <= LIMITS.v_max * (1 + 1e-9))
    assert np.all(np.abs(a) <= LIMITS.a_max * (1 + 1e-9))
    np.testing.assert_allclose(np.gradient(q, ts, axis=0)[1:-1], v[1:-1], atol=2e-5)
    # (looser where the quintic's jerk jumps at segment ends)
    np.testing.assert_allclose(np.gradient(v, ts, axis=0)[1:-1], a[1:-1], atol=5e-3)


def test_default_sine_starts_at_rest():
    q, v, _ = SinusoidTrajectory().sample(0.0)
    np.testing.assert_allclose(v, 0, atol=1e-15)
    np.testing.assert_allclose(q, [-0.4, -0.3, 0.06])


def test_p2p_is_as_fast_as_the_limits_allow():
    traj = PointToPointTrajectory(waypoints=((0, 0, 0.05), (1.0, 0, 0.05)), dwell=0.0)
    _, x = sampled(traj, traj.duration, 1e-4)
    peak_v = np.abs(x[:, 3]).max()
    peak_a = np.abs(x[:, 6]).max()
    assert peak_v == pytest.approx(LIMITS.v_max[0], rel=1e-3) or peak_a == pytest.approx(LIMITS.a_max[0], rel=1e-3)
    np.testing.assert_allclose(traj.sample(traj.duration + 1)[0], [1.0, 0, 0.05])


@pytest.mark.parametrize("make, match", [
    (lambda: SinusoidTrajectory(center=(0, 0, 0.2), amplitude=(0.1, 0.1, 0.06)), "joint limits"),
    (lambda: SinusoidTrajectory(amplitude=(1.0, 0.3, 0.06), frequency=(1.0, 0.2, 0.2)), "velocity"),
    (lambda: PointToPointTrajectory(waypoints=((0, 0, 0.1), (0, 0, 0.3))), "joint limits"),
    (lambda: PointToPointTrajectory(waypoints=((0, 0, 0.1),)), "at least two"),
    (lambda: make_trajectory("circle"), "unknown trajectory"),
])
def test_bad_trajectories_are_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()
