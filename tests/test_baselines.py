"""The two baselines: computed torque (the paper's Case I) and the dVRK PID."""
import numpy as np
import pytest

from fgds_fmu.control import ComputedTorqueController, CTMParams, PIDController, PIDParams, make_controller
from fgds_fmu.model import EFFORT_MAX, RigidBodyModel, TRUE_INERTIA, nominal_model


def test_ctm_is_the_computed_torque_law():
    model = nominal_model()
    ctl = ComputedTorqueController(model)
    q, qd = np.array([0.1, -0.2, 0.1]), np.array([0.2, 0.1, 0.02])
    qr, qdr, qddr = q + [0.01, -0.02, 0.003], qd + [0.1, 0.0, -0.01], np.array([0.5, -0.3, 0.1])
    a = qddr + np.array([5.0, 5.0, 25.0]) * (qdr - qd) + np.array([10.0, 8.0, 50.0]) * (qr - q)
    expected = model.mass_matrix(q) @ a + model.coriolis(q, qd) + model.gravity(q)
    np.testing.assert_allclose(ctl.step(q, qd, qr, qdr, qddr), expected, rtol=1e-10)


def test_ctm_with_an_exact_model_tracks_like_a_linear_second_order_system():
    """With the true model and no friction the error obeys ë + Kd·ė + Kp·e = 0."""
    from fgds_fmu.model import PlantParams, PSMPlant
    from fgds_fmu.sim import simulate
    from fgds_fmu.trajectory import SinusoidTrajectory

    plant = PSMPlant(PlantParams(friction_scale=0.0, spring_scale=0.0, hard_stops=False))
    ctl = ComputedTorqueController(RigidBodyModel(TRUE_INERTIA))
    traj = SinusoidTrajectory()
    q0 = traj.sample(0.0)[0] + np.array([0.01, -0.01, 0.005])
    r = simulate(ctl, plant, traj, 4.0, q0=q0)
    err = r.joint("q") - r.joint("q_ref")
    t = r.data["time"]
    for j, (kp, kd) in enumerate(zip((10.0, 8.0, 50.0), (5.0, 5.0, 25.0))):
        # e(0) = offset, ė(0) = 0; the roots of s² + Kd·s + Kp give the analytic error.
        r1, r2 = np.roots([1.0, kd, kp])
        c2 = -r1 * err[0, j] / (r2 - r1)
        analytic = np.real((err[0, j] - c2) * np.exp(r1 * t) + c2 * np.exp(r2 * t))
        # Within 3 % of the initial offset: what remains is the 1 ms zero-order hold.
        assert np.abs(err[:, j] - analytic).max() < 0.03 * abs(err[0, j]), j


def test_pid_is_the_dvrk_law_with_clamp_and_tracking_disable():
    ctl = PIDController()
    q = np.array([0.0, 0.0, 0.1])
    tau = ctl.step(q, np.zeros(3), q + [0.001, -0.002, 0.0001], [0.01, 0.0, 0.0], np.zeros(3))
    np.testing.assert_allclose(tau, [120 * 0.001 + 6 * 0.01, 120 * -0.002, 6000 * 0.0001], rtol=1e-12)
    # A large (but tolerated) error saturates at ftmax, and says so.
    tau = ctl.step(q, np.zeros(3), q + [0.4, 0.0, 0.0], np.zeros(3), np.zeros(3))
    assert tau[0] == pytest.approx(EFFORT_MAX[0]) and ctl.diagnostics["saturated"][0] == 1.0
    # Beyond the tolerance (0.05 m on insertion) the PID disables and outputs zero until re-enabled.
    tau = ctl.step(q, np.zeros(3), q + [0.0, 0.0, 0.06], np.zeros(3), np.zeros(3))
    assert not ctl.enabled and not tau.any()
    assert not ctl.step(q, np.zeros(3), q, np.zeros(3), np.zeros(3)).any()
    ctl.enable()
    assert ctl.step(q, np.zeros(3), q + [0.001, 0, 0], np.zeros(3), np.zeros(3))[0] == pytest.approx(0.12)


def test_pid_integral_and_state_round_trip():
    ctl = PIDController(params=PIDParams(ki=(10.0, 10.0, 10.0)))
    q = np.zeros(3)
    for _ in range(10):
        ctl.step(q, np.zeros(3), q + 0.01, np.zeros(3), np.zeros(3))
    s = ctl.get_state()
    a = ctl.step(q, np.zeros(3), q + 0.01, np.zeros(3), np.zeros(3))
    ctl.set_state(s)
    np.testing.assert_array_equal(ctl.step(q, np.zeros(3), q + 0.01, np.zeros(3), np.zeros(3)), a)
    assert a[0] == pytest.approx(120 * 0.01 + 10 * 0.01 * 11e-3)


def test_make_controller_by_name_and_errors():
    assert make_controller("ctm").name == "ctm"
    assert make_controller("fgds", period=5e-4).params.period == 5e-4
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("lqr")
    with pytest.raises(ValueError, match="kp"):
        ComputedTorqueController(nominal_model(), CTMParams(kp=(1.0, -1.0, 1.0)))
