"""Wall-clock pacing and the timing statistics of real-time HIL runs.

* :class:`Periodic`: sleep until an absolute deadline t0 + k·T; a cycle that ends after
  its next deadline is an overrun and the missed deadlines are skipped, never run back to
  back (python-can's ``send_periodic`` sends every missed frame at once after a stall,
  hardbyte/python-can ``can/broadcastmanager.py``). It never busy-waits: a spinning thread
  would starve the other HIL thread for a whole GIL switch interval (``sys.setswitchinterval``).
* :class:`RoundTripMeter`: the time from the message that opens an exchange to the answer.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np


def percentiles_us(samples_s) -> dict:
    """p50 / p99 / max of a list of durations in s, in µs (empty -> zeros, n = 0)."""
    if len(samples_s) == 0:
        return {"n": 0, "p50_us": 0.0, "p99_us": 0.0, "max_us": 0.0}
    a = np.asarray(samples_s, dtype=float) * 1e6
    return {"n": int(a.size), "p50_us": float(np.percentile(a, 50)),
            "p99_us": float(np.percentile(a, 99)), "max_us": float(a.max())}


class Periodic:
    """Deadlines t0 + k·period on ``clock`` (s); ``wait()`` sleeps until the next one."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be finite and > 0 s, got {period!r}")
        self.period = period
        self._clock, self._sleep = clock, sleep
        self.deadline = clock() + period
        self.cycles = 0
        #: cycles that ended after their next deadline
        self.overruns = 0
        #: deadlines skipped because of overruns
        self.skipped = 0
        #: wake-up time minus deadline of every cycle (s)
        self.lateness: list[float] = []

    def wait(self, idle: Callable[[float], object] | None = None) -> float:
        """Wait until the next deadline and return it; skip deadlines already missed.

        ``idle(remaining_s)`` is called instead of sleeping (e.g. a blocking receive with
        that timeout); it may return early and is then called again.
        """
        now = self._clock()
        if now > self.deadline:
            self.overruns += 1
            missed = math.ceil((now - self.deadline) / self.period)
            self.skipped += missed
            self.deadline += missed * self.period
        idle = idle or self._sleep
        while True:
            remaining = self.deadline - self._clock()
            if remaining <= 0:
                break
            idle(remaining)
        deadline = self.deadline
        self.lateness.append(self._clock() - deadline)
        self.cycles += 1
        self.deadline += self.period
        return deadline

    def stats(self) -> dict:
        cycles = max(self.cycles, 1)
        return {"cycles": self.cycles, "overruns": self.overruns, "skipped": self.skipped,
                "overrun_percent": 100.0 * self.overruns / cycles,
                "wake_lateness": percentiles_us(self.lateness)}


class RoundTripMeter:
    """Times exchanges: ``opened(t)`` when the opening message leaves, ``answered(t)`` when
    the first answer to it is accepted.

    An exchange still open at the next ``opened`` was not answered in time and counts in
    ``unanswered``. The answer that then comes may belong to the late exchange, so the
    next exchange is not sampled. While ``active`` is False (the host deliberately sends
    nothing, e.g. disabled) nothing is counted.
    """

    def __init__(self) -> None:
        self.samples: list[float] = []
        self.unanswered = 0
        self.active = True
        self._open: float | None = None
        self._ambiguous = False

    def opened(self, t: float) -> None:
        if not self.active:
            self._open = None
            return
        self._ambiguous = self._open is not None
        self.unanswered += self._ambiguous
        self._open = t

    def answered(self, t: float) -> None:
        if self._open is not None:
            if not self._ambiguous:
                self.samples.append(t - self._open)
            self._open = None

    def stats(self) -> dict:
        return {**percentiles_us(self.samples), "unanswered": self.unanswered}
