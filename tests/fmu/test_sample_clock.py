"""The controller FMUs' sample clock (fgds_fmu/fmu/sampling.py, docs/fmu_semantics.md): any
communication step is accepted; the law runs once per sample instant t0 + k*period in
[t, t + h), on the inputs set at t; the outputs hold the last sample's values.

Checked three ways: the clock itself (sample counts worked out by hand, a master that
accumulates its time); each FMU against the Python law driven by that clock (the pythonfmu
FMU runs the same Python objects: bit for bit; the native one within the rounding bounds of
test_native_controller.py); and the pythonfmu and native twins against each other on the
same step sequences, through fmpy.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu

from fgds_fmu.control import make_controller
from fgds_fmu.fmu.instance import close_slave, open_slave
from fgds_fmu.fmu.sampling import SAMPLE_RTOL, SEMANTICS, samples_in_step

FMUS = Path(__file__).resolve().parents[2] / "fmus"
T = 1e-3  # s, the default period
TWINS = {"fgds": ("FGDSController", "FGDSControllerNative"), "ctm": ("CTMController", "CTMControllerNative")}
PYTHONFMU_ONLY = {"pid": "PIDController"}
JOINTS = (1, 2, 3)
INPUT_NAMES = [f"{n}[{i}]" for n in ("q_ref", "qd_ref", "qdd_ref", "q", "qd", "F_e") for i in JOINTS]
RTOL, ATOL = 1e-9, 1e-12  # native against Python: see tests/fmu/test_native_controller.py

#: Step sequences of the issue: fmpy's default step (16 periods), 3 periods, half periods,
#: a step that is no multiple (2.5 periods), and the tiny last step OMSimulator leaves.
SEQUENCES = {
    "fmpy default 0.016 s": [0.016] * 4,
    "3 periods": [3 * T] * 6,
    "half periods": [0.5 * T] * 12,
    "2.5 periods": [2.5 * T] * 6,
    "mixed, tiny last step": [T, 0.5 * T, 0.5 * T, 3 * T, 0.25 * T, 0.75 * T, 0.016, 2.5 * T, 1e-13],
}


# -- the clock ------------------------------------------------------------------------------

def counts(steps, t0=0.0, period=T, accumulate=False):
    """Samples per step of a master stepping ``steps`` from t0 (t = t0 + sum, or t += h)."""
    out, k, t, done = [], 0, t0, 0.0
    for h in steps:
        n = samples_in_step(t0, period, k, t, h)
        out.append(n)
        k += n
        done += h
        t = t + h if accumulate else t0 + done
    return out


@pytest.mark.parametrize("steps, expected", [
    ([T] * 5, [1] * 5),
    ([0.016, 0.016], [16, 16]),
    ([3 * T] * 3, [3, 3, 3]),
    ([0.5 * T] * 6, [1, 0, 1, 0, 1, 0]),
    ([2.5 * T] * 4, [3, 2, 3, 2]),  # instants 0, 1, 2 | 3, 4 | 5, 6, 7 | 8, 9
    ([0.3 * T] * 7, [1, 0, 0, 1, 0, 0, 1]),  # instants at 0, 1 ms (in [0.9, 1.2)), 2 ms (in [1.8, 2.1))
    ([1e-13], [0]),
    ([T, 1e-13, T], [1, 0, 1]),  # an instant 1e-13 s after the step start waits for the next step
])
def test_sample_counts_worked_out_by_hand(steps, expected):
    assert counts(steps) == expected


def test_a_start_time_moves_the_instants():
    assert counts([0.5 * T] * 4, t0=2.0) == [1, 0, 1, 0]
    assert samples_in_step(2.0, T, 0, 2.0, 3 * T) == 3


def test_an_accumulating_master_samples_once_per_period_and_ends_with_a_no_op():
    """t += h in floating point drifts (10 000 additions of 1 ms: 1.6e-13 s short of 10 s);
    the relative tolerance keeps one sample per step, and the final step that makes up the
    difference (as OMSimulator's time accumulation leaves it) samples nothing."""
    t, k, per_step = 0.0, 0, []
    for _ in range(10_000):
        n = samples_in_step(0.0, T, k, t, T)
        per_step.append(n)
        k += n
        t += T
    assert set(per_step) == {1} and k == 10_000
    tail = 10.0 - t
    assert 0 < tail < 1e-12
    assert samples_in_step(0.0, T, k, t, tail) == 0
    # The tolerance is what makes it work: at t ~ 10 s it is 1e-8 s, far above the drift,
    # far below the period.
    assert SAMPLE_RTOL * 10.0 == pytest.approx(1e-8) and SAMPLE_RTOL * 10.0 < 1e-4 * T


def test_a_long_step_takes_every_instant_once():
    assert samples_in_step(0.0, T, 0, 0.0, 10.0) == 10_000
    assert sum(counts([0.0137] * 73 + [10.0 - 0.0137 * 73])) == 10_000


# -- the FMUs against the Python law on the same clock ------------------------------------

@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    names = [n for pair in TWINS.values() for n in pair] + list(PYTHONFMU_ONLY.values())
    return {n: extract(str(FMUS / f"{n}.fmu"), unzipdir=str(tmp_path_factory.mktemp(n))) for n in names}


class Instance:
    """One controller FMU instance through fmpy (our logger, logging on), initialised."""

    def __init__(self, name, unzipdir, start_time=0.0):
        self.md = read_model_description(str(FMUS / f"{name}.fmu"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        self.slave = open_slave(self.md, unzipdir, name, self.log)
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]

    def step(self, t, h, x):
        self.slave.setReal([self.vr[n] for n in INPUT_NAMES], [float(v) for v in x])
        self.slave.doStep(t, h)
        return np.array(self.slave.getReal([self.vr[n] for n in self.outputs]))


@pytest.fixture
def instance(unzipped):
    made = []

    def make(name, start_time=0.0):
        made.append(Instance(name, unzipped[name], start_time))
        return made[-1]

    yield make
    for m in made:
        close_slave(m.slave)


def random_inputs(rng):
    q = rng.uniform([-1.2, -0.8, 0.02], [1.2, 0.8, 0.22])
    return np.concatenate([q + rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.3, rng.normal(size=3), q,
                           rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.5])


def reference(law, steps, xs, outputs, t0=0.0):
    """The documented semantics with the Python law: per step, one ``step`` call per sample
    instant in it, on that step's inputs; the outputs of the last sample, else held."""
    ctl, k, t, done = make_controller(law), 0, t0, 0.0
    held = {n: 0.0 for n in outputs}
    rows = []
    for h, x in zip(steps, xs):
        n = samples_in_step(t0, ctl.params.period, k, t, h)
        for _ in range(n):
            tau = ctl.step(x[9:12], x[12:15], x[0:3], x[3:6], x[6:9], x[15:18])
        if n:
            values = {"tau": tau.tolist()}
            if law == "fgds":
                values.update({s: ctl.last_step[s] for s in ("K1", "K2", "S1", "S2")})
            held = {o: values[o.split("[")[0]][int(o[-2]) - 1] for o in outputs}
        rows.append([held[o] for o in outputs])
        k += n
        done += h
        t = t0 + done
    return np.array(rows)


def drive(fmu, steps, xs, t0=0.0):
    rows, done = [], 0.0
    for h, x in zip(steps, xs):
        rows.append(fmu.step(t0 + done, h, x))
        done += h
    return np.array(rows)


@pytest.mark.parametrize("sequence", sorted(SEQUENCES))
@pytest.mark.parametrize("law", sorted(TWINS) + sorted(PYTHONFMU_ONLY))
def test_each_fmu_follows_the_sample_clock(law, sequence, instance):
    steps = SEQUENCES[sequence]
    xs = [random_inputs(np.random.default_rng(11 + k)) for k in range(len(steps))]
    names = TWINS.get(law, (PYTHONFMU_ONLY.get(law),))
    for name in names:
        fmu = instance(name)
        expected = reference(law, steps, xs, fmu.outputs)
        got = drive(fmu, steps, xs)
        if name.endswith("Native"):
            np.testing.assert_allclose(got, expected, rtol=RTOL, atol=ATOL, err_msg=name)
        else:  # the same Python objects: bit for bit
            np.testing.assert_array_equal(got, expected, err_msg=name)


@pytest.mark.parametrize("sequence", sorted(SEQUENCES))
@pytest.mark.parametrize("law", sorted(TWINS))
def test_the_twins_give_equal_outputs_for_the_same_steps(law, sequence, instance):
    steps = SEQUENCES[sequence]
    xs = [random_inputs(np.random.default_rng(5 + k)) for k in range(len(steps))]
    python, native = (instance(n) for n in TWINS[law])
    assert python.outputs == native.outputs
    np.testing.assert_allclose(drive(native, steps, xs), drive(python, steps, xs), rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair])
def test_a_step_of_three_periods_is_three_samples_with_the_inputs_held(name, instance):
    """After a first period, one 3T step: its effort is the third sample's on the held
    inputs, not the first's (FGDS: its filter advanced twice more; CTM is memoryless, all
    three agree)."""
    law = "fgds" if name.startswith("FGDS") else "ctm"
    rng = np.random.default_rng(3)
    x0, x = random_inputs(rng), random_inputs(rng)
    fmu = instance(name)
    fmu.step(0.0, T, x0)
    tau = fmu.step(T, 3 * T, x)[:3]
    ctl = make_controller(law)
    ctl.step(x0[9:12], x0[12:15], x0[0:3], x0[3:6], x0[6:9], x0[15:18])
    taus = [ctl.step(x[9:12], x[12:15], x[0:3], x[3:6], x[6:9], x[15:18]) for _ in range(3)]
    np.testing.assert_allclose(tau, taus[2], rtol=RTOL, atol=ATOL)
    if law == "fgds":
        assert not np.allclose(taus[0], taus[2], rtol=1e-6, atol=0)


@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair])
def test_a_tiny_final_step_is_a_no_op_that_returns_ok(name, instance):
    fmu = instance(name)
    rng = np.random.default_rng(4)
    t = 0.0
    for _ in range(10):  # accumulated, as OMSimulator does
        last = fmu.step(t, T, random_inputs(rng))
        t += T
    after = fmu.step(t, 1e-13, random_inputs(rng))  # new inputs, but no sample instant
    np.testing.assert_array_equal(after, last)
    # ...and the clock is intact: the next step samples again at 10 ms.
    assert not np.array_equal(fmu.step(t + 1e-13, T, random_inputs(rng)), last)
    assert not [m for s, _, m in fmu.log if s != "OK"], fmu.log


@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair])
def test_half_period_steps_hold_the_output_between_samples(name, instance):
    fmu = instance(name)
    rng = np.random.default_rng(8)
    a = fmu.step(0.0, 0.5 * T, random_inputs(rng))  # samples at 0
    b = fmu.step(0.5 * T, 0.5 * T, random_inputs(rng))  # no instant in [0.5, 1) ms: held
    c = fmu.step(T, 0.5 * T, random_inputs(rng))  # samples at 1 ms
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(b, c)


@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair])
def test_the_clock_starts_at_the_start_time(name, instance):
    """setupExperiment(startTime=5): instants at 5 + k*T; bit-identical to a run from 0."""
    rng = np.random.default_rng(9)
    xs = [random_inputs(rng) for _ in range(6)]
    steps = [0.5 * T, 2.5 * T, T, 0.25 * T, 0.75 * T, 3 * T]
    from_zero = drive(instance(name), steps, xs)
    from_five = drive(instance(name, start_time=5.0), steps, xs, t0=5.0)
    np.testing.assert_allclose(from_five, from_zero, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair])
def test_the_fmu_state_holds_the_clock(name, instance):
    """Saved half-way between two instants, restored: the same samples come again."""
    fmu = instance(name)
    rng = np.random.default_rng(10)
    xs = [random_inputs(rng) for _ in range(8)]
    fmu.step(0.0, 1.5 * T, xs[0])  # instants 0, 1 ms; the FMU time is now 1.5 ms
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    steps = [0.5 * T, 0.5 * T, 2 * T, 0.25 * T, 0.75 * T, T, T]
    run = drive(fmu, steps, xs[1:], t0=1.5 * T)
    fmu.slave.setFMUstate(state)
    np.testing.assert_array_equal(drive(fmu, steps, xs[1:], t0=1.5 * T), run)
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(drive(fmu, steps, xs[1:], t0=1.5 * T), run)
    fmu.slave.freeFMUstate(state)


# -- fmpy's own driver ------------------------------------------------------------------------

@pytest.mark.parametrize("law", sorted(TWINS))
def test_fmpy_simulate_fmu_with_its_default_step_runs_both_twins_alike(law):
    """`fmpy simulate <FMU>`: 10 s, fmpy picks 16 periods (0.016 s) per step; all inputs at
    their start 0. Both twins run it (before the sample clock they refused the step) and
    agree; the result is the law sampled 16 times per step on those inputs."""
    outputs = ["tau[1]", "tau[2]", "tau[3]"]
    results = [simulate_fmu(str(FMUS / f"{name}.fmu"), output=outputs) for name in TWINS[law]]
    python, native = results
    assert len(python) == len(native) == 626
    np.testing.assert_allclose(np.diff(python["time"]), 0.016, rtol=1e-9)
    for o in outputs:
        np.testing.assert_allclose(native[o], python[o], rtol=RTOL, atol=ATOL, err_msg=o)
    ctl = make_controller(law)
    for _ in range(16 * 625):
        tau = ctl.step(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal([python[o][-1] for o in outputs], tau)


# -- what the model descriptions say -----------------------------------------------------------

@pytest.mark.parametrize("name", [n for pair in TWINS.values() for n in pair] + list(PYTHONFMU_ONLY.values()))
def test_model_description_declares_and_documents_the_clock(name):
    md = read_model_description(str(FMUS / f"{name}.fmu"))
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert SEMANTICS in md.description
    period = next(v for v in md.modelVariables if v.name == "period")
    assert (period.causality, period.variability, float(period.start)) == ("parameter", "fixed", T)
