"""A test double of the emulated boards' UDP side (imported as ``hil_wire_double``)."""
from __future__ import annotations

from fgds_fmu.hil.transport import Transport


class QueueWire(Transport):
    """Hands out queued datagrams and keeps what the emulator sends."""

    protocol = "eth"

    def __init__(self) -> None:
        super().__init__()
        self.queue: list = []
        self.sent: list[bytes] = []

    def send(self, frame: bytes) -> None:
        self.sent.append(bytes(frame))

    def _recv_internal(self, timeout):
        return self.queue.pop(0) if self.queue else None, True

    def _close(self) -> None:
        pass
