"""CAN frames over python-can: the project's 11-bit QLA frames on any python-can bus."""
from __future__ import annotations

from typing import Any

import can

from ..wire.can_codec import DLC, MAX_STANDARD_ID, CanFrame
from .base import Transport


class CanTransport(Transport[CanFrame]):
    """Classic CAN frames with 11-bit IDs over any python-can bus.

    ``CanTransport("virtual", "hil-test-1")`` in tests, ``CanTransport("socketcan", "can0")``
    on hardware; ``bus_kwargs`` go to ``can.Bus`` unchanged. Frames are always sent with
    ``is_extended_id=False`` (python-can's ``can.Message`` defaults to extended IDs);
    received extended, remote, error and FD frames are not part of this protocol and are
    dropped and counted.
    """

    def __init__(self, interface: str, channel: Any, **bus_kwargs: Any) -> None:
        super().__init__()
        self._bus = can.Bus(interface=interface, channel=channel, **bus_kwargs)
        self._owns_bus = True

    @classmethod
    def wrap(cls, bus: can.BusABC, *, shutdown: bool = False) -> "CanTransport":
        """Over a bus the caller made (e.g. ``can.Bus()`` from python-can's own
        configuration file or environment). The bus stays the caller's: :meth:`close`
        shuts it down only with ``shutdown=True``."""
        if not isinstance(bus, can.BusABC):
            raise ValueError(f"not a python-can bus: {type(bus).__name__}")
        self = cls.__new__(cls)
        Transport.__init__(self)
        self._bus, self._owns_bus = bus, shutdown
        return self

    def send(self, frame: CanFrame) -> None:
        self._check_open()
        arbitration_id, data = frame
        if isinstance(arbitration_id, bool) or not isinstance(arbitration_id, int) \
                or not 0 <= arbitration_id <= MAX_STANDARD_ID:
            raise ValueError(f"arbitration_id must be an 11-bit int, got {arbitration_id!r}")
        if not isinstance(data, (bytes, bytearray)) or len(data) > DLC:
            raise ValueError(f"data must be at most {DLC} bytes, got {data!r}")
        self._bus.send(can.Message(arbitration_id=arbitration_id, data=data,
                                   is_extended_id=False, check=True))
        self.counters.sent += 1

    def _recv_internal(self, timeout: float | None) -> tuple[CanFrame | None, bool]:
        msg = self._bus.recv(timeout)
        if msg is None:
            return None, True
        ours = not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
                    or msg.is_fd)
        return CanFrame(msg.arbitration_id, bytes(msg.data)), ours

    def _close(self) -> None:
        if self._owns_bus:
            self._bus.shutdown()
