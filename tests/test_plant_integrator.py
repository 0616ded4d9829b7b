"""The plant's step (fgds_fmu/model/integrator.py): accuracy at any communication step,
bit-for-bit fixed-step RK4 where no sub-step needs splitting, and its limits."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fgds_fmu.model import PlantParams, PSMPlant
from fgds_fmu.model import integrator
from fgds_fmu.model.plant import DEFAULT_TOLERANCE
from fgds_fmu.scenario import Scenario

FALL_START = [0.0, 0.0, 0.12]  # the plant's homing posture, at rest
FALL_TIME = 2.0  # s


@pytest.fixture(scope="module")
def fall_reference():
    """The zero-torque fall converged: DOP853 at rtol 1e-13 with steps ≤ 1 ms; a second
    run at rtol 1e-12 agrees with it to 1e-10 (checked), so it is good to far below 1e-6."""
    plant = PSMPlant()

    def rhs(t, y):
        return [y[3], y[4], y[5], *plant._acc(list(y[:3]), list(y[3:]), [0.0] * 3, t)]

    runs = [solve_ivp(rhs, (0.0, FALL_TIME), FALL_START + [0.0] * 3, method="DOP853", rtol=rtol,
                      atol=rtol * 0.1, max_step=1e-3).y[:3, -1] for rtol in (1e-13, 1e-12)]
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-10
    return runs[0]


def fall(params: PlantParams, dt: float) -> np.ndarray:
    plant = PSMPlant(params)
    q, qd = np.array(FALL_START), np.zeros(3)
    for k in range(int(round(FALL_TIME / dt))):
        q, qd, _ = plant.step(q, qd, np.zeros(3), k * dt, dt)
    return q


@pytest.mark.parametrize("dt", [1e-3, 4e-3, 0.016, 0.02])
def test_zero_torque_fall_within_1e_6_of_the_converged_answer_at_any_step(fall_reference, dt):
    """The arm falls from the homing posture with no effort, through the end stops, for 2 s:
    with the default settings the end state is within 1e-6 rad (or m) of the converged
    answer at every communication step a tool might choose (fmpy simulate: 16 ms, fmuCheck:
    20 ms); fixed-step RK4 (tolerance 0) misses by more than 1e-4 at each of them."""
    err = np.max(np.abs(fall(PlantParams(), dt) - fall_reference))
    assert err < 1e-6, err
    fixed = np.max(np.abs(fall(PlantParams(tolerance=0.0), dt) - fall_reference))
    assert fixed > 1e-4, fixed


def test_events_are_what_makes_the_fall_converge(fall_reference, monkeypatch):
    """Without locating the end-stop crossings, the error estimate alone does not see the
    switch of the contact damper (k1 enters both solutions alike): with the event check
    disabled the same tolerance misses the fall by far more than with it."""
    with_events = np.max(np.abs(fall(PlantParams(), 1e-3) - fall_reference))
    monkeypatch.setattr(integrator, "EVENT_RESOLUTION", float("inf"))  # no piece is ever long enough to check
    without = np.max(np.abs(fall(PlantParams(), 1e-3) - fall_reference))
    assert without > 100 * with_events, (without, with_events)


@pytest.mark.parametrize("controller", ["fgds", "ctm", "pid"])
def test_closed_loops_at_1_ms_are_bit_for_bit_fixed_step_rk4(controller):
    """The default closed loops never need a split sub-step, so they give exactly the
    numbers of fixed-step RK4 (3 s of the default scenario, and of a heavier arm with
    friction and disturbance)."""
    for extra in ({}, {"mass_scale": 1.3, "friction_scale": 2.0, "disturbance_amplitude": 1.0}):
        runs = [Scenario(duration=3.0, plant=PlantParams(tolerance=tol, **extra)).run(controller).data
                for tol in (0.0, DEFAULT_TOLERANCE)]
        for name in runs[0].dtype.names:
            assert np.array_equal(runs[0][name], runs[1][name]), (controller, extra, name)


def test_a_crossing_is_located_not_stepped_over():
    """An insertion driven into its upper stop: the first piece that ends inside the stop
    region starts within EVENT_RESOLUTION of a sub-step from the boundary."""
    plant = PSMPlant()
    pieces: list[tuple[float, float]] = []
    real = plant._acc

    def spy(q, qd, tau, t):
        pieces.append((t, q[2]))
        return real(q, qd, tau, t)

    plant._acc = spy  # type: ignore[method-assign]
    hi = plant._stop_hi_l[2]
    q, qd = np.array([0.0, 0.0, hi - 2e-4]), np.array([0.0, 0.0, 0.2])  # 1 ms before the stop at 0.2 m/s
    q, qd, _ = plant.step(q, qd, np.zeros(3), 0.0, 2e-3)
    inside = [z for _, z in pieces if z > hi]
    outside = [z for _, z in pieces if z <= hi]
    assert inside and outside
    # the evaluations nearest the boundary from either side are within 0.2 m/s x 1e-7 x 1 ms
    assert min(inside) - hi < 0.2 * 1e-6 and hi - max(outside) < 0.2 * 1e-6
    assert q[2] > hi  # and the step went on into the stop


def test_a_tolerance_no_piece_can_meet_raises_step_failed():
    plant = PSMPlant(PlantParams(tolerance=1e-300))
    with pytest.raises(integrator.StepFailed, match="needed more than 100000 evaluations"):
        plant.step([0.0, 0.0, 0.12], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0, 0.5)


@pytest.mark.parametrize("bad", [-1e-9, 1.0, float("nan"), float("inf"), "1e-8"])
def test_tolerance_outside_0_1_is_refused(bad):
    with pytest.raises(ValueError, match="tolerance"):
        replace(PlantParams(), tolerance=bad)
