"""Effort limits on the wire: the DAC conversion's current limit and the names in its
errors -- what mutation testing found unpinned (``docs/mutation_testing.md``)."""
import math

import pytest

from fgds_fmu.hil.io_config import load_io_config


@pytest.fixture(scope="module")
def actuators():
    return load_io_config().actuators


def test_the_maximum_current_itself_is_not_flagged(actuators):
    for act in actuators:
        for sign in (1.0, -1.0):
            at = act.current_to_dac(sign * act.maximum_current)
            assert not at.saturated
            beyond = act.current_to_dac(sign * math.nextafter(act.maximum_current, math.inf))
            assert beyond.saturated and beyond.value == at.value
            effort = sign * act.maximum_current / act.effort_to_current_scale
            assert act.effort_to_dac(effort * (1 + 1e-9)).saturated


@pytest.mark.parametrize("call, what", [
    (lambda a: a.current_to_dac(math.nan), "current"),
    (lambda a: a.effort_to_dac(math.inf), "effort"),
    (lambda a: a.effort_to_current(-math.inf), "effort"),
])
def test_non_finite_inputs_are_refused_naming_the_actuator(actuators, call, what):
    act = actuators[2]
    with pytest.raises(ValueError, match=rf"^{act.name} {what} must be finite"):
        call(act)
