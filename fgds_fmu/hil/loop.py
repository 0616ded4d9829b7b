"""The two ways to run an amplifier and an adapter together: lock-step and real time.

**Lock-step** (:func:`run_lockstep`): simulated time, one thread, deterministic and as fast
as the code runs. Period k at t_k = k·T, in this order:

1. the adapter opens the exchange (UDP: block read request);
2. the amplifier receives (UDP: answers with the sample at t_k);
3. the adapter receives the sample at t_k, steps the controller and sends its command;
4. the amplifier receives and applies the command;
5. the clock moves to t_(k+1); the amplifier integrates the plant over [t_k, t_(k+1)]
   (watchdog and current check on the simulated clock) and, on CAN, pushes the sample
   at t_(k+1).

That is the timing of :func:`fgds_fmu.sim.simulate` (the controller sees q(t_k), its
effort is held over [t_k, t_(k+1)]), so both loops can be compared step by step. Before a
side receives, the driver waits until every frame the other side's transport sent has
reached it (UDP loopback delivers within the ``sendto`` call on Linux, so this normally
costs nothing), so faults come only from a fault injector, never from scheduling.

**Real time** (:func:`run_realtime`): wall-clock period T, the amplifier in its own thread.
Who owns the clock depends on the protocol: on CAN the amplifier samples every T
(:class:`~fgds_fmu.hil.timing.Periodic`, between deadlines it blocks in ``recv``) and the
adapter answers each burst; on UDP the adapter runs the dVRK IO loop every T (read
request, wait for the response, compute, write) and the amplifier answers reads at once,
integrating its plant up to the instant of each request. Deadlines are absolute; a late
cycle skips the deadlines it missed instead of running them back to back.

Timing statistics of a real-time run (``HilRun.timing``):

* ``overruns``: control periods lost -- CAN: samples that got no command before the next
  sample, plus amplifier ticks that started more than a period late; UDP: adapter cycles
  that ended after their next deadline, plus read requests not answered within the cycle.
  Periods in which the adapter is disabled (and so sends nothing) are not counted;
* ``period_jitter``: |interval between consecutive control cycles − T|;
* ``latency`` (command-to-feedback): one exchange through the link and back, timed by the
  side that opens it -- CAN: from the amplifier pushing a sample to it accepting the next
  command (two link hops plus the controller step); UDP: from the read request to its
  response (two link hops). The exchange after an unanswered one is not sampled, since
  its answer may be the late one.
"""
from __future__ import annotations

import gc
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..model.kinematics import tip_position_fast
from ..result_table import CLOSED_LOOP, Layout, code, joint
from ..sim import SimResult
from ..units import JOINT, JOINT_RATE
from .adapter import FEEDBACK_TIMEOUT_S, AdapterState, ControllerAdapter, Cycle
from .amplifier import EmulatedAmplifier
from .links.base import base_transport
from .timing import Periodic, RoundTripMeter, percentiles_us

#: How long the lock-step driver waits for frames already sent to reach the other side.
SETTLE_TIMEOUT_S = 1.0
_STATE_CODES = {AdapterState.ENABLING: 0, AdapterState.ENABLED: 1, AdapterState.DISABLED: 2}
#: A HIL result: the closed-loop columns, then what the adapter measured and its state.
HIL_RESULT = Layout(CLOSED_LOOP.columns + (
    joint("q_meas", JOINT), joint("qd_meas", JOINT_RATE), code("fresh", "1"),
    code("adapter_state", "0 enabling|1 enabled|2 disabled"), code("amp_on", "mask")), "HIL result")
#: The columns computed after the run from the recorded state.
_DERIVED = ("x_tip_ref", "x_tip", "E_mech")


class SimClock:
    """The simulated time of a lock-step run, in s; the driver sets ``t``."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class WallClock:
    """Monotonic seconds since ``restart()`` (or construction)."""

    def __init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        self._start = time.monotonic()

    def __call__(self) -> float:
        return time.monotonic() - self._start


@dataclass
class HilRun:
    """What a HIL run produced: the time series and everything counted on the way."""

    result: SimResult             #: one row per control period, the fields of fgds_fmu.sim
    mode: str
    protocol: str
    period: float
    amplifier: dict               #: counters of the amplifier (link + board)
    adapter: dict                 #: counters of the adapter (link + control)
    trips: list                   #: (time, "watchdog" | "safety", channel) of the amplifier
    disables: list                #: (time, reason) of the adapter
    timing: dict | None = None    #: real-time statistics
    faults: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """JSON-ready figures: RMS tracking errors, counters, trips, timing."""
        r = self.result
        out = {"mode": self.mode, "protocol": self.protocol, "period_s": self.period,
               "cycles": len(r.data), "q_source": r.meta.get("q_source"),
               "rms_joint_error": r.rms_joint_error().tolist(),
               "rms_tip_error_m": r.rms_tip_error().tolist(),
               "amplifier": self.amplifier, "adapter": self.adapter,
               "watchdog_trips": [t for t, kind, _ in self.trips if kind == "watchdog"],
               "safety_trips": [[t, ch] for t, kind, ch in self.trips if kind == "safety"],
               "disables": [[t, reason] for t, reason in self.disables]}
        if self.faults:
            out["faults"] = self.faults
        if self.timing is not None:
            out["timing"] = self.timing
        return out


class _Recorder:
    """Preallocated columns of a run (column name → array, N×3 per joint), as
    :data:`HIL_RESULT` without the columns derived at the end."""

    def __init__(self, n: int) -> None:
        self.columns = {c.name: np.zeros((n, 3) if c.per_joint else n) for c in HIL_RESULT.columns
                        if c.name not in _DERIVED}
        self.k = 0
        self.disables: list[tuple[float, str]] = []
        self._disabled = False

    def add(self, cycle: Cycle, q, qd, applied, amp_on: int, reason: str) -> None:
        c, k = self.columns, self.k
        if k == len(c["time"]):
            for name, values in c.items():
                c[name] = np.concatenate([values, np.zeros_like(values)])
        self.k += 1
        c["time"][k] = cycle.time
        c["q_ref"][k], c["qd_ref"][k], c["qdd_ref"][k] = cycle.q_ref, cycle.qd_ref, cycle.qdd_ref
        c["q"][k], c["qd"][k], c["tau"][k], c["tau_applied"][k] = q, qd, cycle.tau, applied
        c["q_meas"][k], c["qd_meas"][k] = cycle.q, cycle.qd
        c["fresh"][k], c["adapter_state"][k], c["amp_on"][k] = cycle.fresh, _STATE_CODES[cycle.state], amp_on
        disabled = cycle.state is AdapterState.DISABLED
        if disabled and not self._disabled:
            self.disables.append((cycle.time, reason))
        self._disabled = disabled

    def result(self, plant_params, meta: dict) -> SimResult:
        from ..model.plant import PSMPlant

        values = {name: v[:self.k] for name, v in self.columns.items()}
        plant = PSMPlant(plant_params)
        tool = plant_params.tool_offset
        values["x_tip_ref"] = np.array([tip_position_fast(ref, tool) for ref in values["q_ref"]])
        values["x_tip"] = np.array([tip_position_fast(q, tool) for q in values["q"]])
        values["E_mech"] = np.array([plant.energy(q, qd) for q, qd in zip(values["q"], values["qd"])])
        data, units = HIL_RESULT.build(values)
        return SimResult(data, units, meta)


def _settle(poll: Callable[[float], object], tx, rx) -> bool:
    """Poll until the receiver's transport counters ``rx`` show as many frames as the
    sender's ``tx`` sent (the counters of the transports under any wrappers)."""
    poll(0.0)
    if rx.received + rx.dropped >= tx.sent:
        return True
    deadline = time.monotonic() + SETTLE_TIMEOUT_S
    while rx.received + rx.dropped < tx.sent:
        if time.monotonic() > deadline:
            return False
        poll(0.001)
    return True


def run_lockstep(amplifier: EmulatedAmplifier, adapter: ControllerAdapter, duration: float,
                 period: float, clock: SimClock,
                 hook: Callable[[int, float], None] | None = None,
                 discover: bool = False) -> HilRun:
    """Run ``duration`` s of simulated time; both sides must use ``clock``. ``discover``:
    on Ethernet the adapter first finds and checks its board (:meth:`ControllerAdapter.
    discover`), as a host does at start-up.

    ``hook(k, t_k)`` is called at the start of every period (tests use it to act at a
    given time, e.g. :meth:`ControllerAdapter.re_enable`).
    """
    n = _periods(duration, period)
    recorder = _Recorder(n)
    # What each side's transport sent and received, under any wrappers
    amp_counters = base_transport(amplifier.transport).counters
    host_counters = base_transport(adapter.transport).counters
    amp_poll: Callable[[float], object] = amplifier.poll
    if base_transport(amplifier.transport) is amplifier.transport:
        # No wrapper between the amplifier and its medium: what the adapter's transport
        # sent and the amplifier's has not yet taken is all there is to read.
        def amp_poll(timeout: float) -> object:
            return amplifier.poll(timeout, 0.0, host_counters.sent - amp_counters.received
                                  - amp_counters.dropped)
    settle_failures = 0
    clock.t = 0.0
    amplifier.start()
    if discover and adapter.protocol == "eth":
        adapter.discover(pump=amplifier.poll)
    for k in range(n):
        t = k * period
        clock.t = t
        if hook is not None:
            hook(k, t)
        adapter.open_cycle()
        settle_failures += not _settle(amp_poll, host_counters, amp_counters)
        settle_failures += not _settle(adapter.poll, amp_counters, host_counters)
        q, qd = amplifier.q, amplifier.qd
        cycle = adapter.control()
        settle_failures += not _settle(amp_poll, host_counters, amp_counters)
        clock.t = (k + 1) * period
        amplifier.tick()
        recorder.add(cycle, q, qd, amplifier.effort, amplifier.amp_on_mask(), adapter.reason)
    meta = {"mode": "lockstep", "q_source": "plant", "period": period,
            "controller": getattr(adapter.controller, "name", type(adapter.controller).__name__),
            "plant": amplifier.plant_kind, "settle_failures": settle_failures}
    return _run("lockstep", amplifier, adapter, recorder, period, meta)


def serve_amplifier(amplifier: EmulatedAmplifier, period: float, stop: threading.Event,
                    schedule: Periodic | None = None) -> Periodic:
    """The amplifier in real time until ``stop`` is set: answer frames as they arrive and
    advance the plant (and push a sample on CAN) at every deadline."""
    schedule = schedule or Periodic(period)
    # On UDP each read request advances the plant; a tick then only keeps the physics and
    # the watchdog going while no host reads. Commands closer than a tenth of a period to
    # the last plant step take effect from that step.
    max_age = 0.0 if amplifier.protocol == "can" else 0.5 * period
    min_step = 0.1 * period
    amplifier.start()
    with RealtimeHeap() as heap:
        while not stop.is_set():
            schedule.wait(idle=lambda remaining: amplifier.poll(remaining, min_step))
            # What queued while this thread was not running (a late wake-up) is applied at
            # its arrival before the tick advances the plant and judges the watchdog: a
            # host that kept writing must not trip it.
            amplifier.poll(0.0, min_step)
            amplifier.tick(max_age)
            heap.idle()
    return schedule


class RealtimeHeap:
    """The garbage collector around a real-time loop.

    Collections the interpreter triggers on its own stalled the emulated boards for
    25-50 ms, longer than the dVRK host's 20 ms receive timeout (measured with the host
    library's sequential read-write, 1000 cycles: 79-216 reads timed out in 3 runs of 3
    with them, none in 3 runs without). So: collect once and freeze what is alive
    (modules, plant, controller) before the loop, switch automatic collection off during
    it, and collect the youngest generation at most once per ``every_s`` from
    :meth:`idle`, which bounds the memory (flat over 30 s of host traffic). Leaving the
    context restores automatic collection. Stalls the process cannot prevent (a busy
    machine) are survived by :meth:`EmulatedAmplifier.poll` (docs/dvrk_protocol.md, 8.3).
    """

    #: nesting across the loops of one process (emulator thread and adapter); the first in
    #: settles the heap, the last out restores the collector
    _depth = 0
    _was_enabled = True
    _lock = threading.Lock()

    def __init__(self, every_s: float = 1.0) -> None:
        self.every_s = every_s
        self._next = 0.0

    def __enter__(self) -> "RealtimeHeap":
        with RealtimeHeap._lock:
            if RealtimeHeap._depth == 0:
                RealtimeHeap._was_enabled = gc.isenabled()
                gc.collect()
                gc.freeze()
                gc.disable()
            RealtimeHeap._depth += 1
        self._next = time.monotonic() + self.every_s
        return self

    def idle(self) -> None:
        now = time.monotonic()
        if now >= self._next:
            gc.collect(0)
            self._next = now + self.every_s

    def __exit__(self, *exc_info: object) -> None:
        with RealtimeHeap._lock:
            RealtimeHeap._depth -= 1
            if RealtimeHeap._depth == 0:
                gc.unfreeze()
                if RealtimeHeap._was_enabled:
                    gc.enable()


#: share of a UDP period kept for the controller step and the write (the rest may be spent
#: waiting for the read response)
UDP_CONTROL_SHARE = 0.25
#: how long :func:`drive_adapter` waits for a UDP read response (see there)
RESPONSE_WAITS = ("period", "receive")
#: how :func:`drive_adapter` waits, for the next period and for an answer (see there)
IDLE_MODES = ("sleep", "spin")


def drive_adapter(adapter: ControllerAdapter, period: float, duration: float,
                  on_cycle: Callable[[Cycle], None] | None = None,
                  response_wait: str = "period", idle: str = "sleep") -> dict:
    """The adapter in real time for ``duration`` s; returns its timing statistics.

    CAN: each cycle waits for the amplifier's next burst (at most two periods, then the
    period counts as missed). UDP: a :class:`Periodic` cycle of read request, response,
    control. ``response_wait`` "period": the response is waited for until
    ``1 - UDP_CONTROL_SHARE`` of the period has gone, leaving the rest for the controller
    step and the write, never past the next deadline (a later answer is a missed period).
    "receive": as the host library's blocking read (``ReadAllBoards``), up to its receive
    timeout, :data:`~.adapter.FEEDBACK_TIMEOUT_S` after the request: a late answer is
    used and makes the cycle late (an overrun, whose missed deadlines are skipped).

    ``idle`` "sleep": the process sleeps until the next deadline and blocks in the receive.
    "spin": it polls the clock and the socket without sleeping. It then wakes on time
    and keeps its caches warm, which shortens every share of the period (docs/
    deployment_timing.md), but it takes a whole CPU: give it one of its own.
    """
    if response_wait not in RESPONSE_WAITS:
        raise ValueError(f"response_wait must be one of {RESPONSE_WAITS}, got {response_wait!r}")
    if idle not in IDLE_MODES:
        raise ValueError(f"idle must be one of {IDLE_MODES}, got {idle!r}")
    spin = idle == "spin"
    wait = ((1.0 - UDP_CONTROL_SHARE) * period if response_wait == "period"
            else FEEDBACK_TIMEOUT_S)
    heap = RealtimeHeap().__enter__()
    end = time.monotonic() + duration
    starts: list[float] = []
    #: per cycle, the time control() took: supervision, the controller step, conversions
    #: and the command -- what the period must hold besides the wake-up and the exchange
    computing: list[float] = []
    schedule = None
    if adapter.protocol == "eth":
        schedule = Periodic(period)
    interrupted = None
    try:
        while time.monotonic() < end:
            if schedule is not None:
                deadline = schedule.wait(idle=_spin if spin else None)
                adapter.open_cycle()
                start = deadline if response_wait == "period" else time.monotonic()
                _receive(adapter, start + wait, spin)
            else:
                _receive(adapter, time.monotonic() + 2.0 * period, spin)
            began = time.monotonic()
            starts.append(began)
            cycle = adapter.control()
            computing.append(time.monotonic() - began)
            if on_cycle is not None:
                on_cycle(cycle)
            heap.idle()
    except KeyboardInterrupt as exc:
        # Ctrl-C or SIGTERM: stop here and keep every statistic gathered so far.
        interrupted = "SIGTERM" if type(exc).__name__ == "Terminated" else "SIGINT"
    finally:
        heap.__exit__(None, None, None)
    jitter: np.ndarray | list[float] = np.abs(np.diff(starts) - period) if len(starts) > 1 else []
    stats = {"cycles": len(starts), "period_jitter": percentiles_us(jitter),
             "control": percentiles_us(computing), "interrupted": interrupted}
    if schedule is not None:
        stats["schedule"] = schedule.stats()
    return stats


def _spin(remaining_s: float) -> None:
    """Periodic.wait's idle that does not sleep: it reads the clock again at once."""


def _receive(adapter: ControllerAdapter, until: float, spin: bool) -> bool:
    """The adapter's poll until a sample is in or the monotonic time ``until``: blocking
    in the receive, or (``spin``) polling the socket without a system call that sleeps."""
    if not spin:
        return adapter.poll(timeout=max(0.0, until - time.monotonic()))
    poll, clock = adapter.poll, time.monotonic
    while not poll(0.0):
        if clock() >= until:
            return False
    return True


def run_realtime(amplifier: EmulatedAmplifier, adapter: ControllerAdapter, duration: float,
                 period: float, clock: WallClock, amp_meter: RoundTripMeter | None = None,
                 adapter_meter: RoundTripMeter | None = None, discover: bool = False) -> HilRun:
    """Both sides for ``duration`` s of wall-clock time, the amplifier in a second thread;
    ``discover`` as for :func:`run_lockstep`.

    ``clock`` is the one both sides were built with; it restarts here. Pass the meters the
    sides were built with (the CAN amplifier's, or the UDP adapter's) to get the latency.
    """
    n = _periods(duration, period)
    recorder = _Recorder(n)
    stop, failure = threading.Event(), []
    schedule = Periodic(period)

    def amp_main() -> None:
        try:
            serve_amplifier(amplifier, period, stop, schedule)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            failure.append(exc)
            stop.set()

    actuators = adapter.io.actuators
    meters = [m for m in (amp_meter, adapter_meter) if m is not None]

    def record(cycle: Cycle) -> None:
        # A disabled adapter answers nothing on purpose: not a timing failure.
        for meter in meters:
            meter.active = cycle.state is not AdapterState.DISABLED
        # The plant is the other thread's: record what the adapter measured, including
        # the effort from the measured currents.
        measured = [a.current_to_effort(i) for a, i in zip(actuators, adapter.current)]
        reading = adapter.last_reading
        recorder.add(cycle, cycle.q, cycle.qd, measured,
                     reading.amp_enabled_mask if reading is not None else 0, adapter.reason)
        if failure:
            raise RuntimeError("the amplifier thread failed") from failure[0]

    outer_heap = RealtimeHeap().__enter__()    # settled before either loop starts
    clock.restart()
    thread = threading.Thread(target=amp_main, name="hil-amplifier", daemon=True)
    thread.start()
    try:
        if discover and adapter.protocol == "eth":
            adapter.discover()
        stats = drive_adapter(adapter, period, duration, record)
    finally:
        stop.set()
        thread.join()
        outer_heap.__exit__(None, None, None)
    if failure:
        raise failure[0]
    if adapter.protocol == "can":
        owner, meter = "amplifier", amp_meter
        lost = (amp_meter.unanswered if amp_meter else 0) + schedule.overruns
    else:
        owner, meter = "adapter", adapter_meter
        lost = stats["schedule"]["overruns"] + (adapter_meter.unanswered if adapter_meter else 0)
    cycles = max(stats["cycles"], 1)
    timing = {"rate_hz": 1.0 / period, "clock_owner": owner, "overruns": lost,
              "overrun_percent": 100.0 * lost / cycles, **stats,
              "amplifier_schedule": schedule.stats(),
              "latency": meter.stats() if meter is not None else None}
    meta = {"mode": "realtime", "q_source": "measured", "period": period,
            "controller": getattr(adapter.controller, "name", type(adapter.controller).__name__),
            "plant": amplifier.plant_kind}
    run = _run("realtime", amplifier, adapter, recorder, period, meta)
    run.timing = timing
    return run


def _periods(duration: float, period: float) -> int:
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(period) and period > 0):
        raise ValueError(f"duration and period must be finite and > 0 s, got {duration!r}, "
                         f"{period!r}")
    n = int(round(duration / period))
    if n < 1:
        raise ValueError(f"duration {duration} s is shorter than one period {period} s")
    return n


def _run(mode, amplifier, adapter, recorder, period, meta) -> HilRun:
    return HilRun(recorder.result(amplifier.plant_params, meta), mode, adapter.protocol,
                  period, amplifier.counters_dict(), adapter.counters_dict(),
                  list(amplifier.trips), recorder.disables)
