"""One communication step of the plant: classic RK4 sub-steps with error control and the
end stops located as events.

The plant's right-hand side is smooth except where a joint enters or leaves an end stop
(the contact damper switches on or off there), so a step is built from three pieces:

* **RK4 sub-steps**: ``substeps`` equal sub-steps per step, the classic 4-stage rule, the
  effort held (zero-order hold);
* **an error estimate for free**: with k5 = f(t + h, y_{n+1}), the first stage of the next
  sub-step (first same as last), ŷ = y + h·(k1/6 + k2/3 + k3/3 + k5/6) is a third-order
  solution of the same stages, so y_{n+1} − ŷ = h·(k4 − k5)/6 estimates the local error
  (the RK4 result is kept: local extrapolation). A sub-step whose estimate exceeds
  ``tolerance``·(1 + |y|) in any of q, q̇ is redone in shorter pieces
  (h·max(0.2, 0.9·ratio^(−1/4))), which grow back by at most 5× after each accepted piece;
* **events**: a trial piece during which a joint enters or leaves its end-stop region (at
  any stage point or its end) is shortened to land just before the crossing (linear
  interpolation of q − boundary), until the crossing piece is shorter than
  ``EVENT_RESOLUTION`` × the sub-step; so no stage straddles the switch, which the estimate
  above cannot see (k1 enters y and ŷ alike).

A sub-step accepted at the first try is bit for bit the fixed-step RK4 sub-step, so a
closed loop that never needs a shorter piece gives the same numbers as with
``tolerance = 0`` (the plain fixed-step RK4, no estimate and no events), at the cost of one
more evaluation of f per sub-step. ``PSMPlant.step`` calls this; the C plant
(fgds_fmu/fmu/native/PSMPlant/model.c) repeats the same operations in the same order.
"""
from __future__ import annotations

from collections.abc import Callable

#: A trial piece is at least this fraction of a sub-step (the shortest error-controlled piece).
MIN_PIECE = 1e-9
#: An end-stop crossing is located to this fraction of a sub-step.
EVENT_RESOLUTION = 1e-7
#: Longest piece after an accepted one, relative to it.
MAX_GROWTH = 5.0
#: Evaluations of f allowed in one communication step before it is refused.
MAX_EVALUATIONS = 100_000

Vec = list[float]
Acc = Callable[[Vec, Vec, Vec, float], Vec]


class StepFailed(ValueError):
    """The step needed more than MAX_EVALUATIONS evaluations (tolerance too small for the step)."""


# The three functions below run for every sub-step of every simulation: they are written
# out per joint (no per-joint loop or comprehension, each of which costs more than its
# arithmetic at n = 3), with the same floating-point operations in the same order.

def _region(q: Vec, lo: Vec, hi: Vec) -> tuple[int, int, int]:
    """Per joint: −1 below its end-stop boundary lo, +1 above hi, 0 between (as PSMPlant._acc)."""
    q0, q1, q2 = q
    return (-1 if q0 < lo[0] else (1 if q0 > hi[0] else 0),
            -1 if q1 < lo[1] else (1 if q1 > hi[1] else 0),
            -1 if q2 < lo[2] else (1 if q2 > hi[2] else 0))


def _rk4(acc: Acc, x: Vec, v: Vec, a1: Vec, u: Vec, t: float, h: float):
    """The classic RK4 stages from (x, v) with a1 = f(x, v, t): the end point, the stage points
    and the last stage (v4, a4), in the order of operations of the fixed-step plant."""
    x0, x1, x2_ = x
    v0, v1, v2_ = v
    hh = 0.5 * h                          # 0.5 * h * y is (0.5 * h) * y
    x2 = [x0 + hh * v0, x1 + hh * v1, x2_ + hh * v2_]
    v2 = [v0 + hh * a1[0], v1 + hh * a1[1], v2_ + hh * a1[2]]
    a2 = acc(x2, v2, u, t + 0.5 * h)
    x3 = [x0 + hh * v2[0], x1 + hh * v2[1], x2_ + hh * v2[2]]
    v3 = [v0 + hh * a2[0], v1 + hh * a2[1], v2_ + hh * a2[2]]
    a3 = acc(x3, v3, u, t + 0.5 * h)
    x4 = [x0 + h * v3[0], x1 + h * v3[1], x2_ + h * v3[2]]
    v4 = [v0 + h * a3[0], v1 + h * a3[1], v2_ + h * a3[2]]
    a4 = acc(x4, v4, u, t + h)
    h6 = h / 6.0
    xn = [x0 + h6 * (v0 + 2 * v2[0] + 2 * v3[0] + v4[0]),
          x1 + h6 * (v1 + 2 * v2[1] + 2 * v3[1] + v4[1]),
          x2_ + h6 * (v2_ + 2 * v2[2] + 2 * v3[2] + v4[2])]
    vn = [v0 + h6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0]),
          v1 + h6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1]),
          v2_ + h6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])]
    return xn, vn, (x2, x3, x4), v4, a4


def _error_ratio(h: float, xn: Vec, vn: Vec, v4: Vec, a4: Vec, a5: Vec, tol: float) -> float:
    """max over q, q̇ of |h·(k4 − k5)/6| / (tol·(1 + |y|)); ≤ 1 accepts."""
    h6 = h / 6.0
    r = max(0.0, abs(h6 * (v4[0] - vn[0])) / (tol * (1.0 + abs(xn[0]))),
            abs(h6 * (a4[0] - a5[0])) / (tol * (1.0 + abs(vn[0]))))
    r = max(r, abs(h6 * (v4[1] - vn[1])) / (tol * (1.0 + abs(xn[1]))),
            abs(h6 * (a4[1] - a5[1])) / (tol * (1.0 + abs(vn[1]))))
    return max(r, abs(h6 * (v4[2] - vn[2])) / (tol * (1.0 + abs(xn[2]))),
               abs(h6 * (a4[2] - a5[2])) / (tol * (1.0 + abs(vn[2]))))


def _crossing_fraction(x: Vec, xn: Vec, start: tuple, lo: Vec, hi: Vec) -> float:
    """Fraction of the piece at which the first joint leaving its start region crosses the
    boundary, from linear interpolation between the piece's ends; 0.5 when only a stage
    point left the region (the end is back in it)."""
    theta = 1.0
    end = _region(xn, lo, hi)
    for j in range(3):
        if end[j] == start[j]:
            continue
        # the boundary between the two regions: lo when one of them is below, else hi
        b = lo[j] if -1 in (start[j], end[j]) else hi[j]
        g0, g1 = x[j] - b, xn[j] - b
        theta = min(theta, g0 / (g0 - g1) if g0 != g1 else 0.5)
    return 0.5 if theta == 1.0 else theta


def step(acc: Acc, x: Vec, v: Vec, u: Vec, t: float, dt: float, substeps: int, tolerance: float,
         stops: tuple[Vec, Vec] | None) -> tuple[Vec, Vec, int]:
    """Advance (x, v) over [t, t + dt] under the held effort u. ``stops`` = (lo, hi), the
    end-stop boundaries per joint, or None without stops. Returns (x, v, evaluations of f).
    Raises StepFailed after MAX_EVALUATIONS evaluations."""
    h = dt / substeps
    a = acc(x, v, u, t)
    evals = 1
    if tolerance == 0.0:
        # Plain fixed-step RK4 (the next sub-step starts with a fresh f at its start time).
        for i in range(substeps):
            if i:
                a = acc(x, v, u, t + i * h)
                evals += 1
            x, v, _, _, _ = _rk4(acc, x, v, a, u, t + i * h, h)
            evals += 3
        return x, v, evals
    for i in range(substeps):
        x, v, a, evals = _substep(acc, x, v, a, u, t + i * h, t + (i + 1) * h, h, tolerance, stops, evals)
    return x, v, evals


def _substep(acc: Acc, x: Vec, v: Vec, a: Vec, u: Vec, ts: float, te: float, h: float, tol: float,
             stops: tuple[Vec, Vec] | None, evals: int) -> tuple[Vec, Vec, Vec, int]:
    """One sub-step [ts, te] of nominal length h, in as many pieces as the error estimate
    and the end-stop events need. a = f at (x, v, ts); returns (x, v, f at te, evals)."""
    tcur, hc, last = ts, h, True
    lo, hi = stops if stops is not None else ([], [])
    start = _region(x, lo, hi) if stops is not None else None
    while True:
        if evals > MAX_EVALUATIONS:
            raise StepFailed(f"the plant step at t = {ts!r} s needed more than {MAX_EVALUATIONS} evaluations "
                             f"(tolerance {tol!r} too small for it)")
        xn, vn, stages, v4, a4 = _rk4(acc, x, v, a, u, tcur, hc)
        evals += 3
        if start is not None and hc > EVENT_RESOLUTION * h and (
                _region(stages[0], lo, hi) != start or _region(stages[1], lo, hi) != start
                or _region(stages[2], lo, hi) != start or _region(xn, lo, hi) != start):
            # Land just before the crossing; the next piece then crosses in a short step.
            hc = max(EVENT_RESOLUTION * h, 0.99 * hc * _crossing_fraction(x, xn, start, lo, hi))
            last = False
            continue
        tend = te if last else tcur + hc
        a5 = acc(xn, vn, u, tend)
        evals += 1
        ratio = _error_ratio(hc, xn, vn, v4, a4, a5, tol)
        if ratio > 1.0 and hc > MIN_PIECE * h:
            hc = max(MIN_PIECE * h, hc * max(0.2, 0.9 * ratio ** -0.25))
            last = False
            continue
        if last:
            return xn, vn, a5, evals
        crossed = start is not None and _region(xn, lo, hi) != start
        x, v, a, tcur = xn, vn, a5, tend
        if start is not None:
            start = _region(x, lo, hi)
        grow = MAX_GROWTH if ratio == 0.0 else min(MAX_GROWTH, 0.9 * ratio ** -0.25)
        hc = (te - tcur) if crossed else hc * max(1.0, grow)
        last = tcur + hc >= te - 1e-6 * h
        if last:
            hc = te - tcur


__all__ = ["EVENT_RESOLUTION", "MAX_EVALUATIONS", "MAX_GROWTH", "MIN_PIECE", "StepFailed", "step"]
