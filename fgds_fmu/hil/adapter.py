"""The host side of the HIL link: feedback in SI for a controller, its efforts back as DAC bits.

:class:`ControllerAdapter` drives one QLA board over any transport (CAN or UDP; the
protocol specifics are in :mod:`.can_links` / :mod:`.eth_links`) with the *same*
controller object as the pure-Python loop (:mod:`fgds_fmu.control`): each control period
it takes the newest complete feedback sample, converts it through ``psm_io.json`` (the
24-bit encoder unwrapped), calls ``controller.step`` and sends the efforts as DAC bits.

Velocity: the firmware's encoder velocity by default (the dVRK's ``velocity_source``
FIRMWARE for Classic PSM joints 1-3 in dvrk-io-config-generator.py), or with
``velocity="software"`` a finite difference of the unwrapped positions over the
amplifier's timestamps, low-pass filtered at ``velocity_cutoff_hz``.

Enabling follows the dVRK host: board power (with the safety relay and the watchdog
period) until STATUS reports power and MV_GOOD, then the amplifier enables until every
joint's amplifier is on. The enable bits are sent only while enabling (and after
:meth:`re_enable`): a host that kept requesting enables would defeat the firmware's
watchdog latch.

It disables -- sends amplifier-off with zero current until STATUS confirms the amps off,
then stops commanding -- when

* no complete feedback sample arrived for ``feedback_timeout`` (20 ms, the dVRK host's
  receive timeout, mechatronics-software ``EthBasePort`` ReceiveTimeout),
* a joint's tracking error exceeds dVRK's ``p_measured_setpoint_tolerance``
  (0.5 rad, 0.5 rad, 0.05 m; sawIntuitiveResearchKit ``share/pid/sawControllersPID-PSM.json``),
* the amplifier reports an amplifier off while enabled (watchdog, safety check),
* enabling did not complete within ``enable_timeout``, or the controller rejects its input.

It stays disabled until :meth:`re_enable`. A control period without a fresh sample does
not step the controller (whose law assumes one step per period of fresh data); the
previous command is repeated until the feedback timeout.
"""
from __future__ import annotations

import collections
import enum
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, NamedTuple, Sequence, cast

import numpy as np

from .io_config import ADC_DAC_MAX, EncoderUnwrapper, PsmIoConfig, load_io_config
from .links.base import AxisRequest, BoardRequest, Reading, protocol_of
from .timing import RoundTripMeter
from .transport import Transport

if TYPE_CHECKING:
    from .links.can_links import CanHostLink
    from .links.eth_links import EthHostLink

#: dVRK p_measured_setpoint_tolerance of the PSM joints 1-3 (jhu-dvrk/sawIntuitiveResearchKit
#: share/pid/sawControllersPID-PSM.json).
TRACKING_TOLERANCE = (0.5, 0.5, 0.05)
#: The dVRK host's receive timeout (mechatronics-software EthBasePort, ReceiveTimeout 0.02 s).
FEEDBACK_TIMEOUT_S = 0.020
VELOCITY_SOURCES = ("firmware", "software")


class AdapterStartError(ValueError):
    """The board did not answer, or is not the one the IO configuration describes."""


class AdapterState(str, enum.Enum):
    ENABLING = "enabling"
    ENABLED = "enabled"
    DISABLED = "disabled"


class Cycle(NamedTuple):
    """One control period as the adapter saw it (SI)."""

    time: float                   #: of the reference: the read request's (UDP), now (CAN)
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    q: np.ndarray                 #: measured (encoder)
    qd: np.ndarray                #: measured velocity (firmware or software)
    tau: np.ndarray               #: effort commanded for this period (0 when not commanding)
    fresh: bool                   #: a new feedback sample was used
    state: AdapterState


@dataclass
class AdapterCounters:
    cycles: int = 0
    fresh: int = 0
    #: control periods without a fresh complete sample (command repeated, controller idle)
    missed: int = 0
    #: commands limited to the maximum current, per joint (1..3)
    saturated: collections.Counter = field(default_factory=collections.Counter)
    #: disables by reason
    disables: collections.Counter = field(default_factory=collections.Counter)
    re_enables: int = 0

    def as_dict(self) -> dict:
        return {"cycles": self.cycles, "fresh": self.fresh, "missed": self.missed,
                "saturated": {str(k): v for k, v in sorted(self.saturated.items())},
                "disables": dict(self.disables), "re_enables": self.re_enables}


def _wall_clock() -> Callable[[], float]:
    start = time.monotonic()
    return lambda: time.monotonic() - start


class ControllerAdapter:
    """Runs ``controller`` (from :mod:`fgds_fmu.control`) on the PSM behind ``transport``.

    ``trajectory.sample(t)`` gives the reference at ``clock()`` s (default: wall clock
    since construction; a simulation clock in lock-step runs). Drive it per period:
    :meth:`open_cycle` (UDP: the read request), :meth:`poll` (receive), :meth:`control`.
    """

    def __init__(self, transport: Transport, controller, trajectory, *,
                 io_config: PsmIoConfig | None = None, clock: Callable[[], float] | None = None,
                 protocol: str | None = None, velocity: str = "firmware",
                 velocity_cutoff_hz: float = 100.0, feedback_timeout: float = FEEDBACK_TIMEOUT_S,
                 tracking_tolerance: Sequence[float] = TRACKING_TOLERANCE,
                 enable_timeout: float = 0.5, meter: RoundTripMeter | None = None,
                 eth_protocol: str = "srw", strict_crc: bool = False) -> None:
        self.io = io_config if io_config is not None else load_io_config()
        if velocity not in VELOCITY_SOURCES:
            raise ValueError(f"velocity must be one of {VELOCITY_SOURCES}, got {velocity!r}")
        for name, value in (("velocity_cutoff_hz", velocity_cutoff_hz),
                            ("feedback_timeout", feedback_timeout),
                            ("enable_timeout", enable_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        tolerance = np.asarray(tracking_tolerance, dtype=float)
        if tolerance.shape != (len(self.io.actuators),) or not (tolerance > 0).all():
            raise ValueError(f"tracking_tolerance needs one value > 0 per joint, "
                             f"got {tracking_tolerance!r}")
        protocol = protocol or protocol_of(transport)
        channels = tuple(a.channel for a in self.io.actuators)
        self._link: CanHostLink | EthHostLink
        if protocol == "can":
            from .links.can_links import CanHostLink
            self._link = CanHostLink(self.io.board_id, channels)
        elif protocol == "eth":
            from .links.eth_links import EthHostLink
            self._link = EthHostLink(self.io.board_id, channels, protocol=eth_protocol,
                                     strict=strict_crc)
        else:
            raise ValueError(f"protocol must be 'can' or 'eth', got {protocol!r}")
        self.protocol = protocol
        self.transport = transport
        self.controller = controller
        self.trajectory = trajectory
        self._clock = clock if clock is not None else _wall_clock()
        self._meter = meter
        self._velocity = velocity
        self._cutoff = velocity_cutoff_hz
        self._feedback_timeout = feedback_timeout
        self._tolerance_list: list[float] = tolerance.tolist()
        self._enable_timeout = enable_timeout
        n = len(self.io.actuators)
        self._unwrap = [EncoderUnwrapper() for _ in range(n)]
        self._zero_dac = [a.current_to_dac(0.0).value for a in self.io.actuators]
        # Per joint, what each period measures: the conversions of psm_io.json as their
        # coefficients, evaluated in _measure as the ActuatorIo methods evaluate them (the
        # same operations in the same order, so the same floats); a value those methods
        # would reject goes to the method, which raises.
        self._joint_io = tuple(
            (j, a.channel, u.update, a.bits_to_position.offset, a.bits_to_position.scale,
             a.pot_bits_to_voltage.scale, a.pot_bits_to_voltage.offset,
             a.pot_voltage_to_position.scale, a.pot_voltage_to_position.offset,
             a.bits_to_current.scale, a.bits_to_current.offset, a)
            for j, (a, u) in enumerate(zip(self.io.actuators, self._unwrap)))
        self._channels = channels
        self._mask = self._joint_mask()
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        #: pot positions and measured currents of the last sample (diagnostics)
        self.q_pot = np.zeros(n)
        self.current = np.zeros(n)
        self._fd_q = np.zeros(n)                   # software velocity: last position and
        self._fd_clock: float | None = None       # its amplifier time
        self._pending: Reading | None = None
        #: (time, trajectory sample) of the read request in flight (UDP)
        self._reference: tuple[float, tuple] | None = None
        self.last_reading: Reading | None = None
        self.state = AdapterState.ENABLING
        #: why the adapter disabled last ("" while it has not)
        self.reason = ""
        self._confirmed_off = False
        self._effort = np.zeros(n)
        self._dac = list(self._zero_dac)
        self._have_measurement = False
        self._since: float | None = None          # start of the current enable attempt
        self._last_fresh: float | None = None
        self.counters = AdapterCounters()

    # --- start-up (Ethernet) -----------------------------------------------------------
    def discover(self, *, assign_ip: str | None = None, timeout: float = 0.020,
                 pump: Callable[[], object] | None = None) -> dict:
        """Find and check the board before anything is powered, as the host library does
        at start-up (``EthUdpPort::InitNodes``, ``BasePort::ScanNodes``); returns what it
        read. Raises :class:`AdapterStartError` (a ValueError) with the reason.

        ``assign_ip``: first broadcast the IP_ADDR write of the address the host was given
        (a freshly powered FPGA has none and answers no unicast; Rev 9 boards take that
        address plus their ID), then wait 0.2 s as InitNodes does. Then the board is read:
        HARDWARE_VERSION must be "QLA1", FIRMWARE_VERSION 9 or later (the Ethernet-only
        network this adapter speaks), ETH_STATUS an FPGA V3, and STATUS must carry the IO
        configuration's board ID; the FireWire bus generation is adopted. ``timeout`` per
        read is the library's receive timeout (20 ms). ``pump`` is called while waiting
        (lock-step runs: the emulated amplifier's ``poll``).
        """
        if self.protocol != "eth":
            raise ValueError("discover() is for the Ethernet link")
        from .links.eth_links import EthHostLink
        from .links.fpga import ETH_STATUS_V3, QLA1
        link, board = self._link, self.io.board_id
        assert isinstance(link, EthHostLink)  # protocol "eth"
        if assign_ip is not None:
            self.transport.send(link.ip_assignment(assign_ip))
            if pump is None:
                time.sleep(0.2)
        info: dict = {}
        for name, address in (("hardware_version", 4), ("firmware_version", 7),
                              ("eth_status", 12), ("status", 0)):
            # Up to three tries: a read lost on a faulty link is asked again (the library
            # asks once, then skips the node).
            for _ in range(3):
                tl, packet = link.quadlet_read(address)
                self.transport.send(packet)
                answer = self._await_quadlet(tl, timeout, pump)
                if answer is not None:
                    break
            if answer is None:
                raise AdapterStartError(
                    f"board {board}: no answer to the {name.replace('_', ' ')} read within "
                    f"{timeout * 1e3:.0f} ms (firmware Rev 9 boards answer at the host "
                    f"address + board ID; a new FPGA needs --assign-ip)")
            info[name] = answer.value
            link.bus_generation = answer.bus_generation
        hardware = info["hardware_version"]
        if hardware != QLA1:
            raise AdapterStartError(f"board {board}: hardware {hardware:#010x} is not a QLA1")
        if info["firmware_version"] < 9:
            raise AdapterStartError(
                f"board {board}: firmware Rev {info['firmware_version']}; the adapter speaks "
                f"the Ethernet-only network of Rev 9 (for a Rev 8 FireWire bridge use the "
                f"dVRK host library)")
        if info["eth_status"] >> 30 != ETH_STATUS_V3 >> 30:
            raise AdapterStartError(f"board {board}: ETH_STATUS {info['eth_status']:#010x} "
                                    f"is not an FPGA V3's")
        found = (info["status"] >> 24) & 0xF
        if found != board:
            raise AdapterStartError(f"the board at this address has ID {found}, the IO "
                                    f"configuration expects {board}")
        info.update(board=board, bus_generation=link.bus_generation,
                    protocol=link.protocol)
        self.discovered = info
        return info

    def _await_quadlet(self, tl: int, timeout: float, pump):
        """The answer to the quadlet read ``tl``: within ``timeout`` s of wall time, or --
        lock-step, where no time passes -- within 20 rounds of ``pump`` (each waiting 1 ms
        for the datagram to cross loopback)."""
        deadline = time.monotonic() + timeout
        for _ in range(20 if pump is not None else 1 << 30):
            if pump is not None:
                pump()
                frame = self.transport.recv(0.001)
            else:
                remaining = deadline - time.monotonic()
                frame = self.transport.recv(remaining) if remaining > 0 else None
                if frame is None:
                    return None
            if frame is not None:
                answer = cast("EthHostLink", self._link).quadlet_answer(frame, tl)  # discover(): eth
                if answer is not None:
                    return answer
        return None

    # --- driving ------------------------------------------------------------------------
    def open_cycle(self) -> None:
        """Send what opens an exchange (UDP: the block read request; CAN: nothing).

        UDP: the reference is sampled at the instant the request left, while the board
        answers. That is the instant the feedback describes (the FPGA latches what it
        answers with when the request arrives), and it keeps the sampling off the path
        from the response to the command. CAN feedback comes on the amplifier's schedule:
        there :meth:`control` samples the reference.
        """
        frames = self._link.open_cycle()
        for frame in frames:
            self.transport.send(frame)
        if frames:
            t = self._clock()
            if self._meter is not None:
                self._meter.opened(t)
            self._reference = (t, self.trajectory.sample(t))

    def poll(self, timeout: float = 0.0) -> bool:
        """Receive for up to ``timeout`` s or until a complete sample is in; True if a
        fresh sample waits for :meth:`control`.

        CAN: what is queued behind the sample is drained too, and the newest complete
        burst kept. UDP: the answer to the read just sent is the newest sample there can
        be, so the poll ends with it (anything queued behind it answers no outstanding
        read, and the next poll counts it as such).
        """
        recv, accept, link = self.transport.recv, self._link.accept, self._link
        newest_on_answer = self.protocol == "eth"
        ready = self._pending is not None
        deadline = time.monotonic() + timeout
        while True:
            frame = recv(0.0 if ready else max(0.0, deadline - time.monotonic()))
            if frame is None:
                return ready
            if accept(frame):
                sample = link.take_sample()
                if sample is not None:
                    self._pending, ready = sample, True
                    if self._meter is not None:
                        self._meter.answered(self._clock())
                    if newest_on_answer:
                        return True

    def control(self) -> Cycle:
        """One control period: supervise at ``clock()``, step the controller on the
        reference of the sample instant (UDP: when the read request left, see
        :meth:`open_cycle`; CAN: now), command."""
        now = self._clock()
        reference, self._reference = self._reference, None
        c = self.counters
        c.cycles += 1
        if self._since is None:
            self._since = self._last_fresh = now
        sample, self._pending = self._pending, None
        if sample is not None:
            c.fresh += 1
            self._measure(sample)
            self._last_fresh = now
        else:
            c.missed += 1
        t_ref, (q_ref, qd_ref, qdd_ref) = (reference if reference is not None
                                           else (now, self.trajectory.sample(now)))
        self._supervise(now, sample, q_ref)
        if self.state is not AdapterState.DISABLED and sample is not None:
            self._step_controller(q_ref, qd_ref, qdd_ref)
        board, axes = None, []
        if self.state is AdapterState.DISABLED:
            if not self._confirmed_off:
                axes = [AxisRequest(a.channel, dac, False)
                        for a, dac in zip(self.io.actuators, self._zero_dac)]
        elif self._have_measurement:
            board, axes = self._requests(sample)
        if axes or board is not None:
            for frame in self._link.command_frames(board, axes):
                self.transport.send(frame)
        tau = self._effort if axes and self.state is not AdapterState.DISABLED \
            else np.zeros(len(self._effort))
        return Cycle(t_ref, q_ref, qd_ref, qdd_ref, self.q.copy(), self.qd.copy(), tau.copy(),
                     sample is not None, self.state)

    def re_enable(self) -> None:
        """Leave the disabled state with the controller reset: enable again (board power if
        it is off, then the amplifier enables, which clear the firmware's watchdog and
        safety latches)."""
        if self.state is not AdapterState.DISABLED:
            raise RuntimeError(f"re_enable() needs the disabled state, the adapter is "
                               f"{self.state.value}")
        self.controller.reset()
        self.state = AdapterState.ENABLING
        self._confirmed_off = False
        self._since = self._last_fresh = self._clock()
        self.counters.re_enables += 1

    def disable(self, reason: str) -> None:
        """Stop commanding effort and switch the amplifiers off (from the next period)."""
        if self.state is not AdapterState.DISABLED:
            self.state = AdapterState.DISABLED
            self.reason = reason
            self.counters.disables[reason.split(":")[0]] += 1
            # Forget the last command: after a re-enable, a period without a fresh sample
            # must not send an effort computed before the fault.
            self._effort = np.zeros(len(self._effort))
            self._dac = list(self._zero_dac)

    def power_off(self) -> None:
        """Send amplifiers off and board power off now (end of a run)."""
        self.disable("power off")
        axes = [AxisRequest(a.channel, dac, False)
                for a, dac in zip(self.io.actuators, self._zero_dac)]
        for frame in self._link.command_frames(BoardRequest(power=False), axes):
            self.transport.send(frame)

    def counters_dict(self) -> dict:
        """Link counters (with the protocol's extras) and control counters."""
        link = self._link
        counters = link.counters.as_dict()
        for extra in ("stale_adc", "missing_timestamp", "unexpected_label"):
            if hasattr(link, extra):
                counters[extra] = getattr(link, extra)
        return {"link": counters, **self.counters.as_dict()}

    # --- internals ------------------------------------------------------------------------
    def _measure(self, sample: Reading) -> None:
        self.last_reading = sample
        channels, q, qd, q_pot, current = (sample.channels, self.q, self.qd, self.q_pot,
                                           self.current)
        firmware = self._velocity == "firmware"
        for (j, channel, unwrap, position_offset, position_scale, pot_scale, pot_offset,
             volt_scale, volt_offset, current_scale, current_offset, a) in self._joint_io:
            ch = channels[channel]
            # counts_to_position, counts_per_s_to_velocity, pot_to_position, adc_to_current
            q[j] = position_offset + unwrap(ch.encoder) * position_scale
            if firmware:
                qd[j] = ch.velocity * position_scale
            pot, adc = ch.pot, ch.current
            q_pot[j] = ((pot * pot_scale + pot_offset) * volt_scale + volt_offset
                        if type(pot) is int and 0 <= pot <= ADC_DAC_MAX
                        else a.pot_to_position(pot))
            current[j] = (adc * current_scale + current_offset
                          if type(adc) is int and 0 <= adc <= ADC_DAC_MAX
                          else a.adc_to_current(adc))
        if self._velocity == "software" and sample.clock is not None:
            # Difference over the amplifier's own sample times, so a late or lost sample
            # stretches dt instead of faking a speed change.
            if self._fd_clock is not None and sample.clock > self._fd_clock:
                dt = sample.clock - self._fd_clock
                alpha = math.exp(-2.0 * math.pi * self._cutoff * dt)
                self.qd = alpha * self.qd + (1.0 - alpha) * (self.q - self._fd_q) / dt
            self._fd_q, self._fd_clock = self.q.copy(), sample.clock
        self._have_measurement = True

    def _supervise(self, now: float, sample: Reading | None, q_ref: np.ndarray) -> None:
        if self.state is AdapterState.DISABLED:
            if sample is not None and not (sample.amp_enabled_mask & self._mask):
                self._confirmed_off = True
            return
        assert self._last_fresh is not None and self._since is not None  # set by control()
        if now - self._last_fresh > self._feedback_timeout:
            self.disable(f"feedback lost: no complete sample for "
                         f"{(now - self._last_fresh) * 1e3:.1f} ms")
            return
        if sample is None:
            return
        # On floats: at three joints cheaper than numpy's per-call overhead (this runs
        # between the response and the command).
        reference = np.asarray(q_ref, dtype=float).tolist()   # any trajectory's sample
        for j, (q, r, tolerance) in enumerate(zip(self.q.tolist(), reference,
                                                  self._tolerance_list)):
            if abs(q - r) > tolerance:        # the first joint beyond its tolerance
                self.disable(f"tracking error: joint {j + 1} |q - q_ref| = {abs(q - r):.4g} "
                             f"> {tolerance:g}")
                return
        mask = self._mask
        enabled = sample.amp_enabled_mask
        on = enabled & mask == mask
        if self.state is AdapterState.ENABLED and not on:
            why = ("watchdog timeout" if sample.watchdog_timeout
                   else f"safety disable mask {sample.safety_mask:#x}" if sample.safety_mask
                   else f"enabled mask {enabled:#x}")
            self.disable(f"amplifier off: {why}")
        elif self.state is AdapterState.ENABLING:
            if on and sample.power:
                self.state = AdapterState.ENABLED
            elif now - self._since > self._enable_timeout:
                self.disable(f"enable timeout: amplifiers not on after "
                             f"{self._enable_timeout:g} s")

    def _joint_mask(self) -> int:
        return sum(1 << (a.channel - 1) for a in self.io.actuators)

    def _step_controller(self, q_ref, qd_ref, qdd_ref) -> None:
        try:
            tau = np.asarray(self.controller.step(self.q, self.qd, q_ref, qd_ref, qdd_ref),
                             dtype=float)
            dac, saturated = [], []
            for act, effort in zip(self.io.actuators, tau.tolist()):
                bits = act.effort_to_dac(effort)
                dac.append(bits.value)
                saturated.append(bits.saturated)
        except ValueError as exc:
            self.disable(f"controller error: {exc}")
            return
        for j, limited in enumerate(saturated):
            if limited:
                self.counters.saturated[j + 1] += 1
        self._effort = tau
        self._dac = dac

    def _requests(self, sample: Reading | None) -> tuple[BoardRequest | None, list]:
        board = None
        enable: list = [None] * len(self._dac)
        if self.state is AdapterState.ENABLING:
            status = sample if sample is not None else self.last_reading
            assert status is not None  # only after a measurement (_have_measurement)
            if not (status.power and status.mv_good):
                # Power first; the enables only once STATUS shows it (as sawRobotIO1394
                # does): the firmware drops an enable that arrives before power
                # (MotorChannelQLA.v), even one in the write that powers the board.
                board = BoardRequest(power=True, relay=True,
                                     watchdog_ticks=self.io.watchdog_ticks)
            else:
                enable = [None if status.channels[a.channel].amp_status else True
                          for a in self.io.actuators]
        return board, [AxisRequest(channel, dac, en)
                       for channel, dac, en in zip(self._channels, self._dac, enable)]
