"""Seeded, reproducible link faults around any :class:`~fgds_fmu.hil.transport.Transport`.

``FaultInjector(inner, "drop=0.05,dup=0.05,reorder=0.05,corrupt=0.05,delay=0.01,"
"blackout=0.5@0.040", seed=1, now=sim.time)`` behaves like ``inner`` except that each frame
passing in the chosen direction(s) may be

* dropped (``drop``), duplicated (``dup``), corrupted (``corrupt``: ``corrupt_bits``
  distinct payload bits flipped; the CAN ID and the length are kept),
* delayed (``delay``: held for ``delay_frames`` later frames, default 3, or for
  ``delay_s`` seconds), or reordered (``reorder``: held until the next frame has passed),
* blacked out: every frame due for delivery while ``start <= now() < start + duration``
  is dropped (``blackout=start@duration`` in s, repeatable), as for a pulled cable.

The probabilities are independent per frame and the random draws do not depend on the
outcome, so the same seed and the same traffic give the same faults. Time is whatever
``now()`` returns: pass the simulation clock in a lock-step loop; the default is the wall
clock in seconds since the injector was created. This is the seeded fault-injecting
bridge between two buses, as a transport wrapper (``docs/design.md``).
"""
from __future__ import annotations

import collections
import math
import random
import time
from dataclasses import dataclass
from typing import Any, Callable, Literal, TypeVar

from ...errors import UsageError
from ..wire.can_codec import CanFrame
from .base import Transport, deadline_after, remaining

F = TypeVar("F", CanFrame, bytes)
Direction = Literal["send", "recv", "both"]

_PROBABILITIES = ("drop", "dup", "reorder", "corrupt", "delay")
_DEFAULT_DELAY_FRAMES = 3


@dataclass(frozen=True)
class FaultSpec:
    """What to inject; probabilities are per frame, times in s."""

    drop: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    delay: float = 0.0
    delay_frames: int | None = None
    delay_s: float | None = None
    corrupt_bits: int = 1
    blackouts: tuple[tuple[float, float], ...] = ()   #: (start, duration) pairs

    def __post_init__(self) -> None:
        for name in _PROBABILITIES:
            p = getattr(self, name)
            if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
                raise UsageError(f"{name} must be a probability in [0, 1], got {p!r}")
        if self.delay_frames is not None and self.delay_s is not None:
            raise UsageError("give delay_frames or delay_s, not both")
        if self.delay_frames is not None and (isinstance(self.delay_frames, bool) or
                                              not isinstance(self.delay_frames, int) or
                                              self.delay_frames < 1):
            raise UsageError(f"delay_frames must be an integer >= 1, got {self.delay_frames!r}")
        if self.delay_s is not None and not (math.isfinite(self.delay_s) and self.delay_s > 0):
            raise UsageError(f"delay_s must be > 0 s, got {self.delay_s!r}")
        if isinstance(self.corrupt_bits, bool) or not isinstance(self.corrupt_bits, int) \
                or self.corrupt_bits < 1:
            raise UsageError(f"corrupt_bits must be an integer >= 1, got {self.corrupt_bits!r}")
        for start, duration in self.blackouts:
            if not (math.isfinite(start) and start >= 0 and math.isfinite(duration)
                    and duration > 0):
                raise UsageError(f"blackout needs start >= 0 s and duration > 0 s, "
                                 f"got {start!r}@{duration!r}")

    @classmethod
    def parse(cls, text: str) -> "FaultSpec":
        """Parse ``"key=value,..."``; an empty string means no faults."""
        if not isinstance(text, str):
            raise TypeError(f"fault spec must be a string, not {type(text).__name__}")
        values: dict[str, Any] = {}  # float or int, by key (checked below)
        blackouts = []
        if not text.strip():
            return cls()
        for item in text.split(","):
            key, sep, value = (part.strip() for part in item.partition("="))
            if not sep or not key or not value:
                raise UsageError(f"fault spec item {item.strip()!r} is not key=value "
                                 f"(in {text!r})")
            if key == "blackout":
                start, at, duration = value.partition("@")
                if not at:
                    raise UsageError(f"blackout={value!r}: expected start@duration in s")
                blackouts.append((_float(start, "blackout start"),
                                  _float(duration, "blackout duration")))
                continue
            if key in values:
                raise UsageError(f"fault spec key {key!r} given twice (in {text!r})")
            if key in _PROBABILITIES or key == "delay_s":
                values[key] = _float(value, key)
            elif key in ("delay_frames", "corrupt_bits"):
                try:
                    values[key] = int(value)
                except ValueError:
                    raise UsageError(f"{key}={value!r}: expected an integer") from None
            else:
                known = sorted({*_PROBABILITIES, "delay_frames", "delay_s", "corrupt_bits",
                                "blackout"})
                raise UsageError(f"unknown fault spec key {key!r}; known: {known}")
        return cls(**values, blackouts=tuple(blackouts))

    def __str__(self) -> str:
        parts = [f"{name}={getattr(self, name)}" for name in _PROBABILITIES
                 if getattr(self, name)]
        for name in ("delay_frames", "delay_s"):
            if getattr(self, name) is not None:
                parts.append(f"{name}={getattr(self, name)}")
        if self.corrupt_bits != 1:
            parts.append(f"corrupt_bits={self.corrupt_bits}")
        parts += [f"blackout={start}@{duration}" for start, duration in self.blackouts]
        return ",".join(parts)


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{what}={text!r}: expected a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{what}={text!r}: must be finite")
    return value


@dataclass
class FaultCounters:
    """What one direction of a FaultInjector did."""

    frames: int = 0       #: frames submitted
    delivered: int = 0    #: frames handed on (duplicates count twice)
    dropped: int = 0      #: by ``drop``
    blackout: int = 0     #: dropped by a blackout window
    duplicated: int = 0
    corrupted: int = 0
    delayed: int = 0
    reordered: int = 0


class _Held:
    __slots__ = ("frames", "release_index", "release_time")

    def __init__(self, frames: list, release_index: int | None, release_time: float | None):
        self.frames = frames
        self.release_index = release_index
        self.release_time = release_time


def _flip_bits(payload: bytes, count: int, rng: random.Random) -> bytes:
    flipped = bytearray(payload)
    for bit in rng.sample(range(8 * len(payload)), min(count, 8 * len(payload))):
        flipped[bit >> 3] ^= 1 << (bit & 7)
    return bytes(flipped)


class _Impairment:
    """The faults of one direction: decides, holds and releases frames."""

    def __init__(self, spec: FaultSpec, rng: random.Random) -> None:
        self.spec = spec
        self.rng = rng
        self.counters = FaultCounters()
        self._index = 0                     # frames submitted so far
        self._held: list[_Held] = []

    def _blacked_out(self, now: float) -> bool:
        return any(start <= now < start + duration for start, duration in self.spec.blackouts)

    def _corrupt(self, frame):
        spec, rng = self.spec, self.rng
        if isinstance(frame, CanFrame):
            if not frame.data:
                return frame
            self.counters.corrupted += 1
            return frame._replace(data=_flip_bits(frame.data, spec.corrupt_bits, rng))
        if not frame:
            return frame
        self.counters.corrupted += 1
        return _flip_bits(bytes(frame), spec.corrupt_bits, rng)

    def _deliver(self, frames: list, now: float) -> list:
        if frames and self._blacked_out(now):
            self.counters.blackout += len(frames)
            return []
        self.counters.delivered += len(frames)
        return frames

    def next_release_time(self) -> float | None:
        times = [h.release_time for h in self._held if h.release_time is not None]
        return min(times) if times else None

    def due(self, now: float) -> list:
        """Frames whose delay time has passed, in release order."""
        ready = [h for h in self._held if h.release_time is not None and h.release_time <= now]
        if not ready:
            return []
        self._held = [h for h in self._held if h not in ready]
        ready.sort(key=lambda h: h.release_time or 0.0)  # never None here (filtered above)
        return self._deliver([f for h in ready for f in h.frames], now)

    def flush(self, now: float) -> list:
        """Every held frame, in the order it was held (blackouts still apply)."""
        held, self._held = self._held, []
        return self._deliver([f for h in held for f in h.frames], now)

    def submit(self, frame, now: float) -> list:
        """One frame in; the frames to deliver now out, in order."""
        spec, rng, counters = self.spec, self.rng, self.counters
        out = self.due(now)
        self._index += 1
        counters.frames += 1
        # Always draw all five numbers so that one outcome never shifts the others' stream.
        r_drop, r_corrupt, r_dup, r_delay, r_reorder = (rng.random() for _ in range(5))
        if self._blacked_out(now):
            counters.blackout += 1
        elif r_drop < spec.drop:
            counters.dropped += 1
        else:
            if r_corrupt < spec.corrupt:
                frame = self._corrupt(frame)
            copies = [frame]
            if r_dup < spec.dup:
                counters.duplicated += 1
                copies.append(frame)
            if r_delay < spec.delay:
                counters.delayed += 1
                if spec.delay_s is not None:
                    self._held.append(_Held(copies, None, now + spec.delay_s))
                else:
                    hold = spec.delay_frames or _DEFAULT_DELAY_FRAMES
                    self._held.append(_Held(copies, self._index + hold, None))
            elif r_reorder < spec.reorder:
                counters.reordered += 1
                self._held.append(_Held(copies, self._index + 1, None))
            else:
                out += self._deliver(copies, now)
        released = [h for h in self._held
                    if h.release_index is not None and h.release_index <= self._index]
        if released:
            self._held = [h for h in self._held if h not in released]
            out += self._deliver([f for h in released for f in h.frames], now)
        return out


class FaultInjector(Transport[F]):
    """A transport that injects :class:`FaultSpec` faults into ``inner``'s traffic.

    ``direction`` selects the path: frames given to ``send`` ("send"), frames returned by
    ``recv`` ("recv"), or both, each with its own random stream derived from ``seed``.
    Frames still held when the injector is closed are discarded, as on a cut link.
    """

    def __init__(self, inner: Transport[F], spec: FaultSpec | str, *, seed: int,
                 now: Callable[[], float] | None = None, direction: Direction = "send") -> None:
        super().__init__()
        if direction not in ("send", "recv", "both"):
            raise UsageError(f"direction must be 'send', 'recv' or 'both', got {direction!r}")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise TypeError(f"seed must be an int, not {type(seed).__name__}")
        self.spec = FaultSpec.parse(spec) if isinstance(spec, str) else spec
        self.inner: Transport[F] = inner
        self._wall_clock = now is None
        if now is None:
            start = time.monotonic()
            now = lambda: time.monotonic() - start  # noqa: E731
        self._now = now
        self._tx = (_Impairment(self.spec, random.Random(f"{seed}/send"))
                    if direction in ("send", "both") else None)
        self._rx = (_Impairment(self.spec, random.Random(f"{seed}/recv"))
                    if direction in ("recv", "both") else None)
        self._ready: collections.deque = collections.deque()

    @property
    def send_faults(self) -> FaultCounters:
        return self._tx.counters if self._tx else FaultCounters()

    @property
    def recv_faults(self) -> FaultCounters:
        return self._rx.counters if self._rx else FaultCounters()

    def send(self, frame: F) -> None:
        self._check_open()
        self.counters.sent += 1
        if self._tx is None:
            self.inner.send(frame)
            return
        for out in self._tx.submit(frame, self._now()):
            self.inner.send(out)

    def poll(self) -> None:
        """Hand on send-path frames whose delay has expired (if no send() comes to do it)."""
        self._check_open()
        if self._tx is not None:
            for out in self._tx.due(self._now()):
                self.inner.send(out)

    def flush(self) -> None:
        """Release every held frame now: send path to ``inner``, recv path to ``recv``."""
        self._check_open()
        now = self._now()
        if self._tx is not None:
            for out in self._tx.flush(now):
                self.inner.send(out)
        if self._rx is not None:
            self._ready.extend(self._rx.flush(now))

    def _recv_internal(self, timeout: float | None) -> tuple[F | None, bool]:
        if self._rx is None:
            return self.inner.recv(timeout), True
        return self._recv_impaired(timeout), True

    def _recv_impaired(self, timeout: float | None) -> F | None:
        deadline = deadline_after(timeout)
        rx = self._rx
        assert rx is not None  # recv() comes here with a recv path only
        while True:
            now = self._now()
            self._ready.extend(rx.due(now))
            if self._ready:
                return self._ready.popleft()
            left = wait = remaining(deadline)
            release = rx.next_release_time()
            if self._wall_clock and release is not None:
                # Wake up when a delayed frame falls due, not only when new frames come.
                until = max(0.0, release - now)
                wait = until if wait is None else min(wait, until)
            frame = self.inner.recv(wait)
            if frame is not None:
                self._ready.extend(rx.submit(frame, self._now()))
            elif left is not None and remaining(deadline) == 0.0:
                self._ready.extend(rx.due(self._now()))
                return self._ready.popleft() if self._ready else None

    def reply_to(self, frame: F) -> None:
        self.inner.reply_to(frame)

    def _close(self) -> None:
        self.inner.close()
