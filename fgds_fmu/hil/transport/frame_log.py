"""CAN frame logging that keeps what was logged when a run is interrupted.

The format follows the file suffix, through ``can.Logger`` (hardbyte/python-can
``can/io/logger.py``): ``.log`` (candump ``-L``, the default), ``.asc`` (Vector ASCII) or ``.blf``
(Vector binary). After every frame the writer's file buffer is flushed to the OS, so a
process killed even by SIGKILL leaves every logged frame on disk for ``.log`` and
``.asc`` (tested). That is not fsync: a power loss can still lose the page cache.

BLF cannot survive SIGKILL: python-can's BLFWriter keeps frames in memory until a
128 KiB container is full (~2700 8-byte frames) and writes the file header at stop, so a
killed run keeps only the completed containers (tested). Stop it cleanly (``close()`` or
the context manager), or call :meth:`FrameLog.close_on_signals` so that SIGTERM and
SIGINT finish the file before the process ends the way it would have.
"""
from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import can

from ..wire.can_codec import CanFrame
from .base import Transport

SUPPORTED_SUFFIXES = (".log", ".asc", ".blf")
DEFAULT_SUFFIX = ".log"


class FrameLog:
    """Writes CAN frames to a log file, one flush per frame.

    ``now`` gives the timestamps in s (default ``time.time``, absolute as candump writes
    them); pass a simulation clock for lock-step runs.
    """

    def __init__(self, path: str | Path, *, now: Callable[[], float] = time.time) -> None:
        path = Path(path)
        if not path.suffix:
            path = path.with_suffix(DEFAULT_SUFFIX)
        if path.suffix.lower() not in SUPPORTED_SUFFIXES:
            raise ValueError(f"unsupported log format {path.suffix!r} for {path}; "
                             f"use one of {SUPPORTED_SUFFIXES}")
        self.path = path
        self.frames = 0
        self._now = now
        self._writer: Any = can.Logger(path)
        self._closed = False
        self._busy = False                       # inside log(): a signal must wait
        self._pending_signal: int | None = None
        self._previous_handlers: dict[int, Any] = {}

    def log(self, frame: CanFrame, *, is_rx: bool, timestamp: float | None = None) -> None:
        """Append one frame (``is_rx`` False for frames we sent) and flush it to the OS."""
        if self._closed:
            raise RuntimeError(f"frame log {self.path} is closed")
        arbitration_id, data = frame
        message = can.Message(timestamp=self._now() if timestamp is None else timestamp,
                              arbitration_id=arbitration_id, data=data,
                              is_extended_id=False, is_rx=is_rx)
        self._busy = True
        try:
            self._writer.on_message_received(message)
            self._writer.file.flush()
            self.frames += 1
        finally:
            self._busy = False
        if self._pending_signal is not None:
            self._finish_on_signal(self._pending_signal)

    def close(self) -> None:
        """Finish the file (BLF: last container and header); idempotent."""
        if self._closed:
            return
        self._closed = True
        self._writer.stop()
        if threading.current_thread() is threading.main_thread():
            self._restore_handlers()

    def close_on_signals(self, signals: Iterable[int] = (signal.SIGTERM, signal.SIGINT)) -> None:
        """On these signals, close the file, then let the previous handler act.

        Must be called from the main thread (Python only runs signal handlers there). A
        signal arriving in the middle of ``log()`` is handled right after that frame.
        """
        for signum in signals:
            if signum not in self._previous_handlers:
                self._previous_handlers[signum] = signal.getsignal(signum)
                signal.signal(signum, self._on_signal)

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self._busy:
            self._pending_signal = signum
            return
        self._finish_on_signal(signum)

    def _finish_on_signal(self, signum: int) -> None:
        self._pending_signal = None
        self.close()
        # close() restored the previous handlers; re-deliver the signal to them, so that
        # SIGTERM still terminates and SIGINT still raises KeyboardInterrupt.
        signal.raise_signal(signum)

    def _restore_handlers(self) -> None:
        for signum, previous in self._previous_handlers.items():
            if signal.getsignal(signum) == self._on_signal:
                signal.signal(signum, signal.SIG_DFL if previous is None else previous)
        self._previous_handlers.clear()

    def __enter__(self) -> "FrameLog":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class LoggedTransport(Transport[CanFrame]):
    """A CAN transport that logs every frame it sends (Tx) and receives (Rx).

    ``log`` is a :class:`FrameLog` to share (left open on close) or a path (a log owned,
    and closed, by this transport).
    """

    def __init__(self, inner: Transport[CanFrame], log: FrameLog | str | Path) -> None:
        super().__init__()
        self.inner = inner
        self._owns_log = not isinstance(log, FrameLog)
        self.log = log if isinstance(log, FrameLog) else FrameLog(log)

    def send(self, frame: CanFrame) -> None:
        self._check_open()
        self.inner.send(frame)
        self.counters.sent += 1
        self.log.log(frame, is_rx=False)

    def _recv_internal(self, timeout: float | None) -> tuple[CanFrame | None, bool]:
        frame = self.inner.recv(timeout)
        if frame is not None:
            self.log.log(frame, is_rx=True)
        return frame, True

    def _close(self) -> None:
        try:
            self.inner.close()
        finally:
            if self._owns_log:
                self.log.close()
