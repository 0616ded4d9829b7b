"""UDP datagrams with one configured peer: the host side of the Ethernet link."""
from __future__ import annotations

import select
import socket

from ..wire.fw_packet import MULTICAST_GROUP, ToAll, ToSubnet, subnet_broadcast
from .base import MAX_DATAGRAM, Transport, deadline_after, remaining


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

    def _recv_internal(self, timeout: float | None) -> tuple[bytes | None, bool]:
        deadline = deadline_after(timeout)
        # With time to wait, wait before reading: an answer is rarely queued yet when it
        # is asked for, and a read that finds nothing costs a system call and an
        # exception. Without (timeout 0, or no time left) one non-blocking read.
        wait = timeout != 0.0
        while True:
            if wait:
                left = remaining(deadline)
                if left != 0.0 and not select.select([self._sock], [], [], left)[0]:
                    return None, True
            try:
                payload, source = self._sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                if remaining(deadline) == 0.0:
                    return None, True
                wait = True
                continue
            return payload, source[:2] == self._peer

    def _close(self) -> None:
        self._sock.close()
