"""The transport contract of the HIL link and its two implementations.

A transport moves opaque frames: :class:`~fgds_fmu.hil.can_codec.CanFrame` over CAN, the
UDP payload (``bytes``) over Ethernet. ``recv(timeout)`` returns ``None`` when nothing
arrived in time (``timeout`` in s; ``None`` waits forever, ``0`` polls). As with
python-can's ``BusABC`` (hardbyte/python-can ``can/bus.py``) the interface is defined once and the
virtual bus of the tests and a real interface are the same code path.
"""
from __future__ import annotations

import abc
import select
import socket
import time
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import can

from .can_codec import DLC, MAX_STANDARD_ID, CanFrame
from .fw_packet import MULTICAST_GROUP, ToAll, ToSubnet, subnet_broadcast

F = TypeVar("F")

#: Largest UDP payload; reading with this size means an oversized datagram reaches the
#: codec whole (and is rejected there) instead of being silently truncated.
_MAX_DATAGRAM = 65535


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

    @abc.abstractmethod
    def recv(self, timeout: float | None = None) -> F | None: ...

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


def _deadline(timeout: float | None) -> float | None:
    if timeout is None:
        return None
    if timeout < 0:
        raise ValueError(f"timeout must be >= 0 s or None, got {timeout}")
    return time.monotonic() + timeout


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(0.0, deadline - time.monotonic())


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

    def recv(self, timeout: float | None = None) -> CanFrame | None:
        self._check_open()
        deadline = _deadline(timeout)
        while True:
            msg = self._bus.recv(_remaining(deadline))
            if msg is None:
                return None
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
                self.counters.dropped += 1
                continue
            self.counters.received += 1
            return CanFrame(msg.arbitration_id, bytes(msg.data))

    def _close(self) -> None:
        self._bus.shutdown()


class UdpTransport(Transport[bytes]):
    """UDP datagrams exchanged with one configured peer ``(host, port)``.

    Binds to ``bind`` (default 127.0.0.1, ephemeral port; see ``local_address``). Datagrams
    from any other source address are dropped and counted: on a shared network only the
    expected FPGA (or host) may drive the link.
    """

    def __init__(self, peer: tuple[str, int], bind: tuple[str, int] = ("127.0.0.1", 0)) -> None:
        super().__init__()
        host, port = peer
        # Resolve once so that received source addresses compare as (ip, port).
        ip, resolved = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4][:2]
        self._peer = (str(ip), int(resolved))  # AF_INET: (str, int) already
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(bind)
        except OSError:
            self._sock.close()
            raise
        self._sock.setblocking(False)

    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()[:2]

    def send_to(self, frame: bytes, address: tuple[str, int]) -> None:
        """Send to another address than the peer -- the dVRK's subnet broadcast or its
        multicast group (node 0x3F, IP assignment); replies are still taken from the peer
        only. Multicast leaves by the interface of the bound address with TTL 1 (the group
        224.0.0.100 is link-local), broadcast needs SO_BROADCAST: both set on first use."""
        self._check_open()
        host = address[0]
        first = int(host.split(".")[0]) if host[:1].isdigit() else 0
        if 224 <= first <= 239 and not getattr(self, "_multicast_ready", False):
            self._sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                                  socket.inet_aton(self.local_address[0]))
            self._sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            self._sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self._multicast_ready = True
        elif not 224 <= first <= 239 and not getattr(self, "_broadcast_ready", False):
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            self._broadcast_ready = True
        self._sock.sendto(frame, address)
        self.counters.sent += 1

    @property
    def peer(self) -> tuple[str, int]:
        return self._peer

    def send(self, frame: bytes) -> None:
        """To the peer; a :class:`~.fw_packet.ToAll` request to the multicast group."""
        self._check_open()
        if not isinstance(frame, (bytes, bytearray)):
            raise ValueError(f"UDP payload must be bytes, got {type(frame).__name__}")
        if type(frame) is ToAll:
            self.send_to(frame, (MULTICAST_GROUP, self._peer[1]))
            return
        if type(frame) is ToSubnet:
            self.send_to(frame, (subnet_broadcast(self._peer[0]), self._peer[1]))
            return
        self._sock.sendto(frame, self._peer)
        self.counters.sent += 1

    def recv(self, timeout: float | None = None) -> bytes | None:
        self._check_open()
        deadline = _deadline(timeout)
        while True:
            try:
                payload, source = self._sock.recvfrom(_MAX_DATAGRAM)
            except BlockingIOError:
                remaining = _remaining(deadline)
                if remaining == 0.0:
                    return None
                readable, _, _ = select.select([self._sock], [], [], remaining)
                if not readable:
                    return None
                continue
            if source[:2] != self._peer:
                self.counters.dropped += 1
                continue
            self.counters.received += 1
            return payload

    def _close(self) -> None:
        self._sock.close()
