#!/usr/bin/env python3
"""Benchmark: cost of one FGDS step and of one fuzzy-gain evaluation, side by side with
the same 25-rule fuzzy system built with scikit-fuzzy's ControlSystem, in one run.

    python tools/bench_controller.py [--batches 30] [--calls 2000]

Prints the median µs per call of each item and the ratios. Targets (issue "Core"):
FGDS step ≤ 15 µs median; our fuzzy evaluation ≥ 1000× faster than scikit-fuzzy.

Both fuzzy systems evaluate all three joints (scikit-fuzzy one ControlSystemSimulation
compute per joint, since it is scalar). The scikit-fuzzy system has the same Gaussian
input terms, the same rule table, product AND, Gaussian output sets at the same centres
and centroid defuzzification (its only method of this kind), so its surface is close to
but not identical with our zero-order Sugeno one; the largest difference is printed.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def median_us(fn, batches: int, calls: int) -> float:
    """Median over ``batches`` of the mean wall time per call (µs) of ``calls`` calls."""
    per_call = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        per_call.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(per_call)


def build_skfuzzy(sigma: float):
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    from fgds_fmu.control.fuzzy import INPUT_CENTRES, INPUT_TERMS, OUTPUT_CENTRES, OUTPUT_TERMS, TABLE_I

    universe = np.linspace(-1.0, 1.0, 201)
    s1, ds1 = ctrl.Antecedent(universe, "s1"), ctrl.Antecedent(universe, "ds1")
    k = ctrl.Consequent(np.linspace(0.0, 1.0, 201), "k", defuzzify_method="centroid")
    for term, c in zip(INPUT_TERMS, INPUT_CENTRES):
        s1[term] = fuzz.gaussmf(universe, c, sigma)
        ds1[term] = fuzz.gaussmf(universe, c, sigma)
    for term, c in zip(OUTPUT_TERMS, OUTPUT_CENTRES):
        k[term] = fuzz.gaussmf(k.universe, c, sigma / 2)
    rules = [ctrl.Rule(s1[INPUT_TERMS[c]] & ds1[INPUT_TERMS[r]], k[TABLE_I[r][c]], and_func=np.multiply)
             for r in range(5) for c in range(5)]
    # cache=False: a controller sees new inputs every period; scikit-fuzzy's cache would
    # otherwise return a stored answer for repeated inputs and time nothing.
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", type=int, default=30)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--sk-batches", type=int, default=7, help="batches of 3 scikit-fuzzy calls (slow)")
    args = ap.parse_args()

    from fgds_fmu.control import make_controller
    from fgds_fmu.control.dynamic_surface import FGDSController

    ctl = make_controller("fgds")
    assert isinstance(ctl, FGDSController)
    rng = np.random.default_rng(0)
    # A fresh input every call, as in a control loop: states near a reference, errors of
    # the size the fuzzy scales expect.
    n_inputs = 1024
    q = rng.uniform([-1.0, -0.8, 0.02], [1.0, 0.8, 0.22], (n_inputs, 3))
    qd = rng.normal(size=(n_inputs, 3)) * 0.2
    q_ref = q + rng.normal(size=(n_inputs, 3)) * 3e-3
    qd_ref = qd + rng.normal(size=(n_inputs, 3)) * 0.03
    qdd_ref = rng.normal(size=(n_inputs, 3))
    s1, ds1 = (q - q_ref).tolist(), (qd - qd_ref).tolist()
    counter = iter(range(10**12))

    def fgds_step():
        i = next(counter) % n_inputs
        ctl.step(q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i])

    def fuzzy_eval():
        i = next(counter) % n_inputs
        ctl.fuzzy.gains(s1[i], ds1[i])

    def rnea():
        i = next(counter) % n_inputs
        ctl.model.inverse_dynamics(q[i], qd[i], qdd_ref[i])

    fgds_us = median_us(fgds_step, args.batches, args.calls)
    fuzzy_us = median_us(fuzzy_eval, args.batches, args.calls)
    rnea_us = median_us(rnea, args.batches, args.calls)

    sim = build_skfuzzy(ctl.params.sigma)
    x_s = np.clip(np.array(s1) / ctl.fuzzy.s1_scale, -1, 1)
    x_d = np.clip(np.array(ds1) / ctl.fuzzy.ds1_scale, -1, 1)

    def skfuzzy_three_joints():
        i = next(counter) % n_inputs
        for j in range(3):
            sim.input["s1"] = x_s[i, j]
            sim.input["ds1"] = x_d[i, j]
            sim.compute()

    skfuzzy_us = median_us(skfuzzy_three_joints, args.sk_batches, 3)

    # How close the two surfaces are (normalised output, 0..1) on a grid.
    from fgds_fmu.control.fuzzy import FuzzyGain

    ours = FuzzyGain(1.0, 1.0, 1.0, 2.0, ctl.params.sigma)
    grid = np.linspace(-1, 1, 9)
    diff = 0.0
    for a in grid:
        for b in grid:
            sim.input["s1"], sim.input["ds1"] = a, b
            sim.compute()
            diff = max(diff, abs(sim.output["k"] - ours.normalised(np.full(3, a), np.full(3, b))[0]))

    print("median µs per call (3 joints), measured side by side in this run")
    print(f"  FGDS step (fuzzy + nominal RNEA + law + checks) {fgds_us:10.2f}   target <= 15")
    print(f"    of which fuzzy gain (ours, Sugeno closed form) {fuzzy_us:9.2f}")
    print(f"    of which nominal model RNEA (pinocchio)        {rnea_us:9.2f}")
    print(f"  fuzzy gain, scikit-fuzzy ControlSystem           {skfuzzy_us:9.1f}")
    print(f"ratio scikit-fuzzy / ours (fuzzy evaluation):   {skfuzzy_us / fuzzy_us:9.0f}x   target >= 1000x")
    print(f"ratio scikit-fuzzy fuzzy eval / full FGDS step: {skfuzzy_us / fgds_us:9.0f}x")
    print(f"max |surface difference| (centroid vs Sugeno, normalised 0..1 on a 9x9 grid): {diff:.3f}")


if __name__ == "__main__":
    main()
