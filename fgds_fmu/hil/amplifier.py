"""An emulated QLA amplifier board in front of the PSM plant, on any HIL transport.

:class:`EmulatedAmplifier` is the boards as the host sees them (the public firmware,
jhu-cisst/mechatronics-firmware ``FPGA1394_QLA/Verilog``; ``docs/dvrk_protocol.md``); the
protocol specifics live in the link classes (:class:`.can_links.CanAmpLink`,
:class:`.fpga.FpgaLink`).

What is modelled, per the firmware (file names in ``FPGA1394_QLA/Verilog``), per board:

* **Power and amplifier enables.** Board power is a mask/value request; STATUS MV_GOOD
  follows it. An amplifier enable is stored only while power is on (``MotorChannelQLA.v``)
  and the amplifiers are held off for ``mv_good_delay`` after MV_GOOD rises (the
  firmware's 40 ms, ``BoardRegs-QLA.v``; default 0 so a lock-step run starts at once).
  Amplifier ``ch`` is on iff power · released · enable request · no watchdog timeout · no
  safety disable -- the firmware's ``reg_disable``.
* **Watchdog** (``BoardRegs.v``): counts from power-up, refreshed by every accepted write
  to the board (a read is no write); when it expires every amplifier of the board turns
  off and the timeout is latched, with the enable requests cleared, until the host sends a
  power-enable or any amplifier enable (``QLA.v`` wdog_clear). Period from the IO
  configuration (30 ms) until the host writes another; 0 disables it. The plant is
  integrated up to the expiry instant and on with the amplifiers off, so the trip is
  exact even when the emulator is scheduled late.
* **Current safety check** (``SafetyCheck.v``, optional): the measured current must stay
  within a band symmetric about 0 A, up to the command's magnitude plus 0x900 bits; 50 ms
  outside it turns the amplifier off and sets its SAFETY_AMP_DISABLE, cleared by a
  power-enable or an enable of that amplifier; skipped while the measured current is near
  zero or the command near a rail (values from ``interfaces/psm_io.json``).
  :meth:`EmulatedAmplifier.inject_current_fault` makes a channel draw more than commanded.
* **Current clamp** (the emulator's own, not the firmware's): a DAC setpoint beyond the
  actuator's maximum current (more than half a DAC bit beyond) is clamped and counted;
  the clamped value is MOTOR_STATUS LAST_SETPOINT (UDP) and what the current ADC measures.
  Voltage-mode setpoints are refused (not emulated) and counted.
* **Conversion chain** (jhu-saw/sawRobotIO1394 ``mtsRobot1394.cpp``): DAC bits → current
  (calibrated offset) → joint effort, through the same IO configuration as the host;
  effort 0 with the amplifier off, so gravity-loaded joints fall -- unless ``brakes`` says
  the joint has a power-off brake, which then holds it (q fixed, q̇ = 0) while its
  amplifier is off.
* **Feedback**: 24-bit encoder register (calibration offset, preload, wrap-around and the
  overflow flag), velocity in counts/s, pot ADC, current ADC with its calibrated offset,
  STATUS, MOTOR_STATUS and the sysclk timestamp.

Invalid frames never touch the state: the link rejects them (counted by reason) before
any request reaches the board logic, and so are repeated and older frames.
"""
from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, NamedTuple, Sequence, cast

from .io_config import (
    ADC_DAC_MAX,
    ENCODER_MASK,
    ENCODER_MIDRANGE,
    WATCHDOG_TICK_S,
    ActuatorIo,
    PsmIoConfig,
    load_io_config,
)
from .links.base import (
    CHANNELS,
    AxisRequest,
    BoardRequest,
    ChannelReading,
    PreloadRequest,
    ReadRequest,
    Reading,
    protocol_of,
)
from .plants import make_plant
from .timing import RoundTripMeter
from .transport import Transport

if TYPE_CHECKING:
    from .links.can_links import CanAmpLink
    from .links.fpga import FpgaLink

#: Longest plant step (s): the plant's own sub-steps are sized for 1 ms control periods.
MAX_PLANT_STEP_S = 1e-3
#: Time comparisons of the lock-step schedule (k·T sums) differ by rounding only.
_EPS = 1e-9
#: datagrams taken from the sockets before any is answered (bounds the answer delay)
_BATCH_MAX = 64
#: the dVRK host library's receive timeout (EthBasePort ReceiveTimeout, s)
HOST_TIMEOUT_S = 0.02
_NOMINAL_ZERO_BITS = 0x8000     # 0 A of a channel without an actuator (nominal offset)
_JOINTS = 3


class AmplifierState(NamedTuple):
    """The board as the firmware holds it (per-channel tuples are channels 1..4)."""

    time: float
    power: bool
    mv_good: bool
    relay: bool
    watchdog_timeout: bool
    watchdog_ticks: int
    amp_on: tuple[bool, ...]
    enable_request: tuple[bool, ...]
    safety_disable: tuple[bool, ...]
    dac: tuple[int, ...]              #: setpoints as received
    current_limited: tuple[bool, ...]
    effort: tuple[float, ...]         #: joint efforts applied over the last step (3)
    held: tuple[bool, ...]            #: joints held by their brake (3)


@dataclass
class AmplifierCounters:
    #: DAC setpoints stored (valid command frames with VALID = 1)
    setpoints: int = 0
    #: requests not carried out, by reason ("enable_without_power", "voltage_mode")
    refused: collections.Counter = field(default_factory=collections.Counter)
    #: setpoints that had to be clamped to the maximum current, per channel
    clamped: collections.Counter = field(default_factory=collections.Counter)
    watchdog_trips: int = 0
    #: current safety check trips, per channel
    safety_trips: collections.Counter = field(default_factory=collections.Counter)
    #: feedback samples sent (CAN bursts or UDP responses)
    samples_sent: int = 0
    #: read requests left unanswered because the same host asked the same again before
    #: they were read (after a stall of the emulator; see :meth:`EmulatedAmplifier.poll`)
    superseded: int = 0
    #: the longest time (s) from a datagram's arrival at the socket (the kernel's receive
    #: stamp) to the end of handling it, replies sent; and how many datagrams took longer
    #: than 1 ms and than the dVRK host's 20 ms receive timeout (UDP only)
    answer_lag_max_s: float = 0.0
    answered_after_1ms: int = 0
    answered_after_20ms: int = 0

    def as_dict(self) -> dict:
        return {"setpoints": self.setpoints, "refused": dict(self.refused),
                "clamped": {str(k): v for k, v in sorted(self.clamped.items())},
                "watchdog_trips": self.watchdog_trips,
                "safety_trips": {str(k): v for k, v in sorted(self.safety_trips.items())},
                "samples_sent": self.samples_sent, "superseded": self.superseded,
                "answer_lag_max_s": self.answer_lag_max_s,
                "answered_after_1ms": self.answered_after_1ms,
                "answered_after_20ms": self.answered_after_20ms}


@dataclass
class _Channel:
    actuator: ActuatorIo | None
    joint: int | None                 # plant joint index of the actuator
    dac: int
    enable_request: bool = False
    safety_disable: bool = False
    current_limited: bool = False
    current: float = 0.0              # setpoint current after the clamp, A
    setpoint: int = 0                 # DAC bits of that current
    error_since: float | None = None  # current check: mismatch seen since
    encoder_offset: int = 0           # counts added by a preload
    fault_current: float = 0.0        # A drawn beyond the setpoint (inject_current_fault)
    # Caches of what the board reads back, redone when what they follow changes: the
    # current ADC with the amplifier on (for that current, A) and off, and an idle
    # actuator's whole reading (for the fields it depends on).
    adc_on_current: float = math.nan
    dac_applied: int | None = None    # the DAC bits current/setpoint were worked out for
    adc_on: int = 0
    adc_off: int | None = None
    idle_key: tuple | None = None
    idle_reading: ChannelReading | None = None
    #: the actuator's encoder and pot lines, as reading() uses them (_conversions; None
    #: without an actuator)
    conversions: tuple[float, float, float, float, float, float] | None = None


def _conversions(act: ActuatorIo) -> tuple[float, float, float, float, float, float]:
    """Offset and scale of the encoder line, the pot's position-to-voltage line and its
    bits-to-voltage line: what ``bits_to_position.invert``, ``velocity_to_counts_per_s``
    and ``position_to_pot`` compute with."""
    return (act.bits_to_position.offset, act.bits_to_position.scale,
            act.pot_voltage_to_position.offset, act.pot_voltage_to_position.scale,
            act.pot_bits_to_voltage.offset, act.pot_bits_to_voltage.scale)


@dataclass
class _Board:
    """What one QLA board holds itself: board power, relay, watchdog, four channels."""

    board_id: int
    channels: dict[int, _Channel]
    watchdog_ticks: int
    power: bool = False
    power_since: float = 0.0
    relay: bool = False
    watchdog_timeout: bool = False
    last_write: float | None = None   # watchdog armed once set


def _wall_clock() -> Callable[[], float]:
    start = time.monotonic()
    return lambda: time.monotonic() - start


class EmulatedAmplifier:
    """The QLA boards of one PSM controller on ``transport``, driving the PSM plant.

    The board of the IO configuration's three joint actuators (``io_config.board_id``) is
    the *primary* board; the boards of its idle actuators (a real PSM: the instrument's
    four, on boards 6 and 7) are emulated beside it with the same board logic, their
    actuators at rest. Each board has its own power, relay, watchdog and enables, as on
    the real controller. CAN carries the primary board only.

    ``plant``: "python" (:class:`~fgds_fmu.model.plant.PSMPlant`) or "fmu"
    (``fmus/PSMPlant.fmu``); ``plant_params`` a :class:`~fgds_fmu.model.plant.PlantParams`;
    ``q0``/``qd0`` the initial joint state (default: (0, 0, 0.12) m at rest, the start
    values of ``PSMPlant.fmu``). ``clock()`` gives the time in s: pass the simulation clock in a
    lock-step run (default: wall clock since construction). ``protocol`` "can" or "eth"
    (default: from the transport). ``meter`` times the CAN exchanges, from a feedback burst
    to the first command accepted after it. ``link_options`` go to the Ethernet link
    (:class:`.fpga.FpgaLink`: firmware version, strict CRCs, hub board).

    The caller drives it: :meth:`start` once, then :meth:`poll` (receive and apply) and
    :meth:`tick` (advance the plant to ``clock()`` and, on CAN, push a sample). The
    transport stays the caller's; :meth:`close` releases the plant.
    """

    def __init__(self, transport: Transport, *, io_config: PsmIoConfig | None = None,
                 plant: str = "python", plant_params=None, q0: Sequence[float] | None = None,
                 qd0: Sequence[float] | None = None,
                 brakes: Sequence[bool] = (False, False, False), mv_good_delay: float = 0.0,
                 current_check: bool = True, clock: Callable[[], float] | None = None,
                 protocol: str | None = None, meter: RoundTripMeter | None = None,
                 link_options: dict | None = None) -> None:
        self.io = io_config if io_config is not None else load_io_config()
        if len(self.io.actuators) != _JOINTS:
            raise ValueError(f"the PSM plant has {_JOINTS} joints, the IO configuration "
                             f"{len(self.io.actuators)} actuators")
        brakes = tuple(bool(b) for b in brakes)
        if len(brakes) != _JOINTS:
            raise ValueError(f"brakes needs one flag per joint ({_JOINTS}), got {brakes!r}")
        if not (math.isfinite(mv_good_delay) and mv_good_delay >= 0):
            raise ValueError(f"mv_good_delay must be >= 0 s, got {mv_good_delay!r}")
        protocol = protocol or protocol_of(transport)
        idle = tuple(getattr(self.io, "idle_actuators", ()))
        self._link: CanAmpLink | FpgaLink
        if protocol == "can":
            from .links.can_links import CanAmpLink
            channels = tuple(a.channel for a in self.io.actuators)
            self._link = CanAmpLink(self.io.board_id, channels)
            idle = ()                 # one board per CAN bus
        elif protocol == "eth":
            from .links.fpga import FpgaLink
            board_ids = sorted({self.io.board_id, *(b for b, _ in idle)})
            self._link = FpgaLink(board_ids, **(link_options or {}))
        else:
            raise ValueError(f"protocol must be 'can' or 'eth', got {protocol!r}")
        if link_options and protocol != "eth":
            raise ValueError("link_options apply to the Ethernet link only")
        if plant_params is None:
            from ..model.plant import PlantParams
            plant_params = PlantParams()
        q0 = (0.0, 0.0, 0.12) if q0 is None else tuple(map(float, q0))
        qd0 = (0.0, 0.0, 0.0) if qd0 is None else tuple(map(float, qd0))
        self.protocol = protocol
        self.transport = transport
        self.plant_kind = plant
        self.plant_params = plant_params
        self._plant = make_plant(plant, plant_params, q0, qd0)
        self._clock = clock if clock is not None else _wall_clock()
        # On the wall clock a datagram's kernel receive stamp says when it arrived, so its
        # commands and writes take effect then, not when a stalled emulator gets to them.
        self._stamps_on_clock = clock is None
        self._meter = meter
        self._brakes = brakes
        self._mv_good_delay = mv_good_delay
        self._current_check = current_check
        placed: dict[tuple[int, int], tuple[int | None, ActuatorIo]] = {}
        for j, act in enumerate(self.io.actuators):
            placed[(self.io.board_id, act.channel)] = (j, act)
        for board_id, act in idle:
            if (board_id, act.channel) in placed:
                raise ValueError(f"board {board_id} channel {act.channel} carries two actuators")
            placed[(board_id, act.channel)] = (None, act)
        self._boards: dict[int, _Board] = {}
        for board_id in sorted({self.io.board_id, *(b for b, _ in idle)}):
            chans = {}
            for ch in CHANNELS:
                joint, actuator = placed.get((board_id, ch), (None, None))
                zero = round(actuator.current_to_bits.offset) if actuator else _NOMINAL_ZERO_BITS
                chans[ch] = _Channel(actuator, joint, zero, setpoint=zero,
                                     conversions=_conversions(actuator) if actuator else None)
            self._boards[board_id] = _Board(board_id, chans, self.io.watchdog_ticks)
        self._primary = self._boards[self.io.board_id]
        self._channels = self._primary.channels
        self._joint_channels = [self._channels[a.channel] for a in self.io.actuators]
        self._time = self._t0 = 0.0         # the plant's own time starts at 0 at _t0
        self._effort = [0.0] * _JOINTS
        self._hold: list[float | None] = [None] * _JOINTS
        self._plant_behind = False         # plant time left behind while every joint held
        self.counters = AmplifierCounters()
        #: (time, "watchdog" | "safety", channel or 0) of every trip, in order; the board
        #: is the primary one unless ``trips_by_board`` says otherwise
        self.trips: list[tuple[float, str, int]] = []
        self.trips_by_board: list[tuple[float, str, int, int]] = []
        self._started = False

    # --- driving ------------------------------------------------------------------------
    def start(self) -> None:
        """Power-on: the clock starts here; on CAN the first sample goes out."""
        if self._started:
            raise RuntimeError("EmulatedAmplifier.start() called twice")
        self._started = True
        self._time = self._t0 = self._clock()
        # The firmware's watchdog counts from power-up (BoardRegs.v): a board no host writes
        # to reports a timeout one period after start.
        for b in self._boards.values():
            b.last_write = self._time
        self._push()

    def poll(self, timeout: float = 0.0, min_step: float = 0.0,
             limit: int | None = None) -> int:
        """Receive and apply every frame that arrives within ``timeout`` s; returns how many.

        A command changes the effort from the instant it arrives: the plant is first
        advanced to that instant, unless it was advanced less than ``min_step`` s before
        (real time: the commands of one period arrive microseconds apart, and the plant
        should not be stepped for each).

        What has queued up is taken in one batch, in the order the kernel received it
        (each board has its own socket). A read that the same host asked again later in
        the batch is not answered: a host waits for one answer at a time and has given up
        on the earlier one, and a late answer would arrive while it waits for its next
        read, which it then fails (the dVRK host library's sequential read-write after
        a 50 ms stall of the emulator: hundreds of reads in a row answered one cycle
        late). A real FPGA answers within microseconds and never builds such a queue.

        ``limit``: the caller knows that at most this many frames are there (the lock-step
        driver counts them); once that many are handled the poll ends without the reads
        that would find the transport empty. The batches are the same.
        """
        self._check_started()
        recv = self.transport.recv
        if limit is None:
            limit = -1                  # never reached
        elif limit <= 0:
            return 0
        frame = recv(timeout)
        handled = 0
        while frame is not None:
            batch = [frame]
            frame = None if handled + 1 == limit else recv(0.0)
            while frame is not None and len(batch) < _BATCH_MAX:
                batch.append(frame)
                frame = None if handled + len(batch) == limit else recv(0.0)
            handled += len(batch)
            self._handle_batch(batch, min_step)
            if frame is None and handled != limit:   # what arrived while it was handled
                frame = recv(0.0)
        return handled

    def _handle_batch(self, batch: list, min_step: float) -> None:
        if len(batch) == 1:
            # One frame: no order to restore, no later read to supersede its own.
            frame = batch[0]
            requests = self._link.accept(frame)
            stamp = getattr(frame, "stamp", None)
            if requests:
                self.transport.reply_to(frame)
                self._apply(requests, min_step, self._arrival(stamp))
            if stamp is not None:
                self._count_lags(time.time(), [stamp])
            return
        if all(getattr(f, "stamp", None) is not None for f in batch):
            batch.sort(key=lambda f: f.stamp)
        accepted = [(f, self._link.accept(f)) for f in batch]
        read_key = getattr(self._link, "read_key", None)
        latest: dict = {}
        if read_key is not None and len(batch) > 1:
            for i, (f, requests) in enumerate(accepted):
                for r in requests or ():
                    if type(r) is ReadRequest:
                        key = read_key(r)
                        if key is not None:
                            latest[getattr(f, "source", None), key] = i
        for i, (f, requests) in enumerate(accepted):
            if not requests:
                continue
            if latest:
                source = getattr(f, "source", None)
                assert read_key is not None      # latest is filled only with it
                kept = tuple(r for r in requests if type(r) is not ReadRequest
                             or latest.get((source, read_key(r)), i) == i)
                self.counters.superseded += len(requests) - len(kept)
                requests = kept
            self.transport.reply_to(f)
            self._apply(requests, min_step, self._arrival(getattr(f, "stamp", None)))
        stamps = [s for s in (getattr(f, "stamp", None) for f in batch) if s is not None]
        if stamps:
            self._count_lags(time.time(), stamps)

    def _arrival(self, stamp: float | None) -> float | None:
        """When a datagram stamped ``stamp`` arrived, in s on the clock (None: not known).

        The stamps are the kernel's CLOCK_REALTIME (SO_TIMESTAMPNS), ``time.time()``; the
        wall clock is monotonic, so the datagram's age carries over. A simulated clock has
        no relation to them."""
        if stamp is None or not self._stamps_on_clock:
            return None
        return self._clock() - (time.time() - stamp)

    def _count_lags(self, now: float, stamps: list[float]) -> None:
        # The receive stamps are the kernel's CLOCK_REALTIME (SO_TIMESTAMPNS): time.time().
        c = self.counters
        if len(stamps) == 1:
            lag = now - stamps[0]
            c.answer_lag_max_s = max(c.answer_lag_max_s, lag)
            c.answered_after_1ms += lag > 1e-3
            c.answered_after_20ms += lag > HOST_TIMEOUT_S
            return
        c.answer_lag_max_s = max(c.answer_lag_max_s, now - min(stamps))
        c.answered_after_1ms += sum(now - s > 1e-3 for s in stamps)
        c.answered_after_20ms += sum(now - s > HOST_TIMEOUT_S for s in stamps)

    def tick(self, max_age: float = 0.0) -> None:
        """Advance the plant to ``clock()``; on CAN send the sample taken there.

        ``max_age``: leave the plant alone if it was advanced less than this many s ago
        (on UDP every read request advances it already).
        """
        self._check_started()
        now = self._clock()
        if now - self._time >= max_age:
            self._integrate_to(now)
        self._push()

    def close(self) -> None:
        """Release the plant (the transport belongs to the caller)."""
        self._plant.close()

    def _check_started(self) -> None:
        if not self._started:
            raise RuntimeError("call EmulatedAmplifier.start() first")

    # --- state ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def q(self) -> list[float]:
        return list(self._plant.q)

    @property
    def qd(self) -> list[float]:
        return list(self._plant.qd)

    @property
    def effort(self) -> list[float]:
        """Joint efforts applied over the last step (N·m, N·m, N)."""
        return list(self._effort)

    @property
    def board_ids(self) -> tuple[int, ...]:
        return tuple(self._boards)

    @property
    def link(self):
        """The protocol link (:class:`.fpga.FpgaLink` on Ethernet)."""
        return self._link

    def amp_on_mask(self, board_id: int | None = None) -> int:
        """Amplifiers on now, bit 0 = channel 1 (primary board unless named)."""
        b = self._board(board_id)
        if not self._board_on(b, self._time):
            return 0                    # _amp_on is False for every channel
        return sum(1 << (ch - 1) for ch, c in b.channels.items()
                   if c.enable_request and not c.safety_disable)

    def watchdog_ticks(self, board_id: int | None = None) -> int:
        return self._board(board_id).watchdog_ticks

    @property
    def state(self) -> AmplifierState:
        return self.board_state(None)

    def board_state(self, board_id: int | None) -> AmplifierState:
        b = self._board(board_id)
        chans = [b.channels[ch] for ch in CHANNELS]
        return AmplifierState(
            self._time, b.power, self._mv_good(b, self._time), b.relay,
            b.watchdog_timeout, b.watchdog_ticks,
            tuple(self._amp_on(b, c, self._time) for c in chans),
            tuple(c.enable_request for c in chans), tuple(c.safety_disable for c in chans),
            tuple(c.dac for c in chans), tuple(c.current_limited for c in chans),
            tuple(self._effort), tuple(h is not None for h in self._hold))

    def link_counters(self) -> dict:
        return self._link.counters.as_dict()

    def counters_dict(self) -> dict:
        return {"link": self.link_counters(), **self.counters.as_dict()}

    # --- board logic ----------------------------------------------------------------------
    def _board(self, board_id: int | None) -> _Board:
        if board_id is None:
            return self._primary
        try:
            return self._boards[board_id]
        except KeyError:
            raise ValueError(f"no board {board_id}; boards: {list(self._boards)}") from None

    def _mv_good(self, b: _Board, t: float) -> bool:
        """STATUS MV_GOOD: the motor supply is up as soon as the board has power."""
        return b.power

    def _amps_released(self, b: _Board, t: float) -> bool:
        # The firmware holds the amplifiers off for a while after MV_GOOD rises
        # (BoardRegs-QLA.v, its mv_good timer: 40 ms).
        return b.power and t - b.power_since >= self._mv_good_delay - _EPS

    def _board_on(self, b: _Board, t: float) -> bool:
        """The board's part of the firmware's ``reg_disable``: no watchdog timeout, and
        the amplifiers released after power (the hot loops take it once per board)."""
        return not b.watchdog_timeout and self._amps_released(b, t)

    def _amp_on(self, b: _Board, c: _Channel, t: float) -> bool:
        return c.enable_request and not c.safety_disable and self._board_on(b, t)

    def _apply(self, requests, min_step: float, at: float | None = None) -> None:
        """Apply ``requests`` at ``at`` (s on the clock: when they arrived, if known) or now.

        Taken at arrival, the writes of a host that kept its period keep the watchdog
        (BoardRegs.v: it counts between writes received) across a stall of the emulator,
        and reads are answered from the state of that instant, as a real FPGA would.
        """
        if not requests:
            return
        now = self._clock()
        if at is not None:
            # Never before what was already integrated, never in the future.
            now = min(now, max(self._time, at))
        # Always integrate across a watchdog expiry: a late write must not save the board.
        if now - self._time >= min_step or ((expiry := self._watchdog_expiry()) is not None
                                            and expiry[0] <= now + _EPS):
            self._integrate_to(now)
        written: set[int] = set()
        for request in requests:
            if type(request) is ReadRequest:
                self._respond(request)
                continue
            b = self._board(request.board)
            written.add(b.board_id)
            if type(request) is AxisRequest:
                self._apply_axis(b, request)
            elif type(request) is BoardRequest:
                self._apply_board(b, request)
            elif type(request) is PreloadRequest:
                c = b.channels[request.channel]
                c.encoder_offset += request.counts - self._encoder_counts(c)
        for board_id in written:
            self._boards[board_id].last_write = now
        if written and self._meter is not None:
            self._meter.answered(now)

    def _apply_board(self, b: _Board, r: BoardRequest) -> None:
        if r.power is True:
            if not b.power:
                b.power_since = self._time
            b.power = True
            # A power-enable clears the latched watchdog timeout and the safety disables.
            b.watchdog_timeout = False
            for c in b.channels.values():
                c.safety_disable, c.error_since = False, None
        elif r.power is False:
            b.power = False
            for c in b.channels.values():
                c.enable_request = False
        if r.relay is not None:
            b.relay = r.relay
        if r.watchdog_ticks is not None:
            b.watchdog_ticks = r.watchdog_ticks

    def _apply_axis(self, b: _Board, r: AxisRequest) -> None:
        c = b.channels[r.channel]
        if r.dac is not None:
            if r.mode != 0:
                self.counters.refused["voltage_mode"] += 1
            else:
                self._set_dac(c, r.channel, r.dac)
        if r.enable is True:
            # Any enable attempt clears the watchdog latch, with power or not (QLA.v
            # wdog_clear); the enable itself is stored only with power (MotorChannelQLA.v).
            b.watchdog_timeout = False
            if not b.power:
                self.counters.refused["enable_without_power"] += 1
            else:
                c.enable_request = True
                c.safety_disable, c.error_since = False, None
        elif r.enable is False:
            c.enable_request = False

    def _set_dac(self, c: _Channel, channel: int, dac: int) -> None:
        self.counters.setpoints += 1
        if dac == c.dac_applied:
            # The same setpoint again (a held command, an idle channel): current, setpoint
            # and clamp are a function of the bits alone and stand as they are.
            if c.current_limited:
                self.counters.clamped[channel] += 1
            return
        c.dac = c.dac_applied = dac
        act = c.actuator
        if act is None:
            c.current, c.setpoint, c.current_limited = 0.0, dac, False
            return
        current = act.dac_to_current(dac)
        # Half a DAC bit of slack: the host's own limit, rounded to bits, must pass.
        limit = act.maximum_current + 0.5 / abs(act.current_to_bits.scale)
        c.current_limited = abs(current) > limit
        if c.current_limited:
            self.counters.clamped[channel] += 1
            current = math.copysign(act.maximum_current, current)
            c.setpoint = act.current_to_dac(current).value
        else:
            c.setpoint = dac
        c.current = current

    # --- safety and physics -----------------------------------------------------------
    def _watchdog_expiry(self) -> tuple[float, _Board] | None:
        """The earliest pending watchdog expiry and its board."""
        first: tuple[float, _Board] | None = None
        for b in self._boards.values():
            if b.last_write is None or b.watchdog_timeout or not b.watchdog_ticks:
                continue
            t = b.last_write + b.watchdog_ticks * WATCHDOG_TICK_S
            if first is None or t < first[0]:
                first = (t, b)
        return first

    def _trip_watchdog(self, b: _Board, t: float) -> None:
        b.watchdog_timeout = True
        for c in b.channels.values():
            c.enable_request = False
        self.counters.watchdog_trips += 1
        self._trip(t, "watchdog", 0, b)

    def _trip(self, t: float, kind: str, channel: int, b: _Board) -> None:
        if b is self._primary:
            self.trips.append((t, kind, channel))
        self.trips_by_board.append((t, kind, b.board_id, channel))

    def _measured_bits(self, c: _Channel, on: bool) -> int:
        if c.actuator is None:
            return _NOMINAL_ZERO_BITS
        if not on:
            if c.adc_off is None:
                c.adc_off = c.actuator.current_to_adc(0.0).value
            return c.adc_off
        current = c.current + c.fault_current
        if current != c.adc_on_current:
            c.adc_on_current, c.adc_on = current, c.actuator.current_to_adc(current).value
        return c.adc_on

    def inject_current_fault(self, channel: int, amps: float,
                             board_id: int | None = None) -> None:
        """From now on ``channel`` draws ``amps`` more than commanded while its amplifier
        is on (a shorted or miswired motor): what the firmware's current check is for."""
        if not math.isfinite(amps):
            raise ValueError(f"fault current must be finite, got {amps!r}")
        self._board(board_id).channels[channel].fault_current = float(amps)

    def _check_current(self, t: float) -> None:
        """SafetyCheck.v: the measured current must stay inside a band symmetric about
        0 A, up to the command's magnitude plus ``max_error_bits``; skipped while the
        measured current is inside the deadband or the command within the rail margin."""
        io = self.io
        low, high = io.current_safety_deadband_bits
        margin = io.current_safety_rail_margin_bits
        error = io.current_safety_max_error_bits
        for b in self._boards.values():
            # _amp_on, its board part once per board (a trip changes channels only)
            board_on = self._board_on(b, t)
            for ch, c in b.channels.items():
                if not (board_on and c.enable_request and not c.safety_disable):
                    c.error_since = None
                    continue
                measured = self._measured_bits(c, True)
                dac, mirror = c.dac, ADC_DAC_MAX - c.dac
                band = (min(dac, mirror) - error, max(dac, mirror) + error)
                mismatch = (not low < measured < high
                            and margin < dac < ADC_DAC_MAX - margin
                            and not band[0] <= measured <= band[1])
                if not mismatch:
                    c.error_since = None
                elif c.error_since is None:
                    c.error_since = t
                elif t - c.error_since >= io.current_safety_duration_s - _EPS:
                    c.safety_disable, c.enable_request, c.error_since = True, False, None
                    if b is self._primary:
                        self.counters.safety_trips[ch] += 1
                    self._trip(t, "safety", ch, b)

    def _integrate_to(self, t: float) -> None:
        while t > self._time + _EPS:
            t0 = self._time
            pending = self._watchdog_expiry()
            if pending is not None and pending[0] <= t0 + _EPS:
                self._trip_watchdog(pending[1], t0)
                continue
            if self._current_check:
                self._check_current(t0)
            expiry = None if pending is None else pending[0]
            t1 = t if expiry is None or expiry >= t - _EPS else expiry
            # The plant takes steps of its nominal size at most: after a stall of the
            # emulator (a late wake-up) one long step of fixed RK4 sub-steps would diverge.
            t1 = min(t1, t0 + MAX_PLANT_STEP_S)
            self._step_plant(t0, t1)
            self._time = t1

    def _step_plant(self, t0: float, t1: float) -> None:
        effort = [0.0] * _JOINTS
        b = self._primary
        board_on = self._board_on(b, t0)
        for j, c in enumerate(self._joint_channels):
            on = board_on and c.enable_request and not c.safety_disable    # _amp_on
            if on:
                assert c.actuator is not None  # a joint's channel has its actuator
                effort[j] = c.actuator.current_to_effort(c.current)
            if self._brakes[j] and not on:
                if self._hold[j] is None:
                    self._hold[j] = self._plant.q[j]
            else:
                self._hold[j] = None
        plant = self._plant
        if None not in self._hold:          # every joint held
            # Every joint held by its brake: the state cannot change, so skip the step (a
            # plant FMU would be re-initialised for the projection at every step) and put
            # the plant at this time when a brake releases.
            self._effort, self._plant_behind = [0.0] * _JOINTS, True
            return
        if self._plant_behind:
            plant.set_state(plant.q, plant.qd, t0 - self._t0)
            self._plant_behind = False
        self._effort = plant.step(effort, t0 - self._t0, t1 - t0)
        if not all(map(math.isfinite, plant.q + plant.qd)):
            raise RuntimeError(f"the plant state became non-finite at t = {t1:.6g} s: "
                               f"q = {plant.q}, qd = {plant.qd}")
        if self._hold.count(None) != _JOINTS:      # a joint held
            # The brake is a constraint: project the held joints back after the step.
            q, qd = list(plant.q), list(plant.qd)
            for j, h in enumerate(self._hold):
                if h is not None:
                    q[j], qd[j] = h, 0.0
            plant.set_state(q, qd, t1 - self._t0)

    # --- feedback -------------------------------------------------------------------------
    def _encoder_counts(self, c: _Channel) -> int:
        """Signed counter value relative to the 0x800000 preload."""
        if c.actuator is None or c.joint is None:
            return c.encoder_offset
        return c.actuator.position_to_counts(self._plant.q[c.joint]) + c.encoder_offset

    def reading(self, board_id: int | None = None) -> Reading:
        """The feedback sample of a board now (primary board unless named)."""
        b = self._board(board_id)
        t = self._time
        q_all, qd_all = self._plant.q, self._plant.qd
        board_on = self._board_on(b, t)
        channels = {}
        for ch, c in b.channels.items():
            on = board_on and c.enable_request and not c.safety_disable    # _amp_on
            act = c.actuator
            if act is None or c.joint is None:
                key = (on, c.encoder_offset, c.enable_request, c.safety_disable,
                       c.current_limited, c.setpoint, c.current, c.fault_current)
                idle = c.idle_reading
                if idle is None or c.idle_key != key:
                    idle = c.idle_reading = self._idle_reading(c, on)
                    c.idle_key = key
                channels[ch] = idle
                continue
            q, qd = q_all[c.joint], qd_all[c.joint]
            assert c.conversions is not None  # set with the channel's actuator
            enc_offset, enc_scale, pot_offset, pot_scale, volt_offset, volt_scale = c.conversions
            # The IO configuration's encoder line, kept unrounded for the edge timing
            # (ActuatorIo.bits_to_position.invert, term for term).
            exact = (q - enc_offset) / enc_scale + c.encoder_offset
            counts = round(exact)            # ValueError / OverflowError if q is not finite
            if not -math.inf < qd < math.inf:
                act.velocity_to_counts_per_s(qd)     # raises its ValueError
            velocity = qd / enc_scale        # ActuatorIo.velocity_to_counts_per_s
            # The last edge was the integer count just passed in the direction of motion.
            part = exact - math.floor(exact) if velocity > 0 else math.ceil(exact) - exact
            since = part / abs(velocity) if velocity else math.inf
            # ActuatorIo.position_to_pot (q is finite here: round() above took it)
            pot = round(((q - pot_offset) / pot_scale - volt_offset) / volt_scale)
            pot = 0 if pot < 0 else ADC_DAC_MAX if pot > ADC_DAC_MAX else pot
            channels[ch] = ChannelReading(
                (counts + ENCODER_MIDRANGE) & ENCODER_MASK,
                not -ENCODER_MIDRANGE <= counts < ENCODER_MIDRANGE, velocity, since, pot,
                self._measured_bits(c, on), on, c.enable_request, c.safety_disable,
                c.current_limited, c.setpoint)
        return Reading(t, b.power, self._mv_good(b, t), b.relay, b.watchdog_timeout,
                       channels)

    def _idle_reading(self, c: _Channel, on: bool) -> ChannelReading:
        """A channel without a joint: no actuator, or an idle one (the instrument's) at rest
        at its zero position."""
        pot = 0 if c.actuator is None else c.actuator.position_to_pot(0.0).value
        counts = c.encoder_offset
        return ChannelReading(
            encoder=(counts + ENCODER_MIDRANGE) & ENCODER_MASK,
            overflow=not -ENCODER_MIDRANGE <= counts < ENCODER_MIDRANGE,
            velocity=0.0, since_edge_s=math.inf, pot=pot,
            current=self._measured_bits(c, on), amp_status=on,
            enable_request=c.enable_request, safety_amp_disable=c.safety_disable,
            current_limited=c.current_limited, setpoint=c.setpoint)

    def _reading(self) -> Reading:
        return self.reading(None)

    def _push(self) -> None:
        if not self._link.pushes_feedback:
            return
        # the pushing link's burst, sent in one go
        self.transport.send_many(cast("CanAmpLink", self._link).feedback(self._reading()))
        self.counters.samples_sent += 1
        if self._meter is not None:
            self._meter.opened(self._clock())

    def _respond(self, request: ReadRequest) -> None:
        packets = cast("FpgaLink", self._link).response(self, request)  # reads: Ethernet only
        for packet in packets:
            self.transport.send(packet)
        if packets:
            self.counters.samples_sent += 1
