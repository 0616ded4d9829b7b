"""The transport contract of the HIL link: frames in and out, one receive template.

A transport moves opaque frames: :class:`~fgds_fmu.hil.wire.can_codec.CanFrame` over CAN,
the UDP payload (``bytes``) over Ethernet. As with python-can's ``BusABC``
(hardbyte/python-can ``can/bus.py``: ``recv`` over ``_recv_internal``), the receive loop
is written once here -- closed check, time-out, counting -- and each transport supplies
only :meth:`Transport._recv_internal`, which takes one frame off its medium and says
whether the frame is for this link. So the virtual bus of the tests, a real interface
and the wrappers (capture, log, fault injection) share one code path.
"""
from __future__ import annotations

import abc
import time
from dataclasses import dataclass
from typing import Generic, TypeVar

F = TypeVar("F")

#: Largest UDP payload; reading with this size means an oversized datagram reaches the
#: codec whole (and is rejected there) instead of being silently truncated.
MAX_DATAGRAM = 65535


class TransportClosedError(RuntimeError):
    """send/recv on a transport after close()."""


@dataclass
class TransportCounters:
    sent: int = 0
    received: int = 0
    #: received but not handed out: foreign peers (UDP), extended/remote/error/FD frames (CAN)
    dropped: int = 0


class Transport(abc.ABC, Generic[F]):
    """send / recv / close, usable as a context manager."""

    def __init__(self) -> None:
        self.counters = TransportCounters()
        self._closed = False

    @abc.abstractmethod
    def send(self, frame: F) -> None: ...

    def send_many(self, frames: list[F]) -> None:
        """:meth:`send` each of ``frames`` in order (a transport may do it in one go)."""
        for frame in frames:
            self.send(frame)

    def recv(self, timeout: float | None = None) -> F | None:
        """The next frame for this link, or None if none arrived within ``timeout`` s
        (None waits forever, 0 polls). Frames the medium carried that are not for this
        link are dropped and counted; the wait goes on for the time left."""
        self._check_open()
        # A poll (timeout 0) takes one frame off the medium without reading the clock: a
        # dropped one ends it, as the deadline has passed by then.
        poll = timeout == 0
        deadline = None if poll else deadline_after(timeout)
        while True:
            frame, ours = self._recv_internal(0.0 if poll else remaining(deadline))
            if frame is None:
                return None
            if ours:
                self.counters.received += 1
                return frame
            self.counters.dropped += 1
            if poll or (deadline is not None and remaining(deadline) == 0.0):
                return None

    @abc.abstractmethod
    def _recv_internal(self, timeout: float | None) -> tuple[F | None, bool]:
        """One frame off the medium within ``timeout`` s (None: none arrived), and whether
        it is for this link (False: dropped and counted by :meth:`recv`)."""

    def reply_to(self, frame: F) -> None:
        """Address the sends that follow to the sender of the received ``frame``. A bus
        has no senders to answer (no-op); the emulated boards' UDP side overrides it."""

    def close(self) -> None:
        """Release the underlying resource; idempotent."""
        if not self._closed:
            self._closed = True
            self._close()

    @abc.abstractmethod
    def _close(self) -> None: ...

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise TransportClosedError(f"{type(self).__name__} is closed")

    def __enter__(self) -> "Transport[F]":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def deadline_after(timeout: float | None) -> float | None:
    """The monotonic time ``timeout`` s from now (None: never)."""
    if timeout is None:
        return None
    if timeout < 0:
        raise ValueError(f"timeout must be >= 0 s or None, got {timeout}")
    return time.monotonic() + timeout


def remaining(deadline: float | None) -> float | None:
    """Seconds left until ``deadline`` (0 once past; None: no deadline)."""
    return None if deadline is None else max(0.0, deadline - time.monotonic())
