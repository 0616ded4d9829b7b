"""The network side of the emulated controller box: where its FPGA boards listen on UDP.

A real dVRK host (jhu-cisst/mechatronics-software ``lib/code/EthUdpPort.cpp``) is given one
address, ``-pudp:IP`` (default 169.254.0.100), and reaches

* board ``b`` at IP + ``b`` in its last byte (Ethernet-only network, firmware Rev 9:
  ``PacketSend`` with ``ip_offset = node``; the board adds its ID to the written IP,
  ``EthernetIO.v``), or every board through the one hub at IP (bridge, Rev 8);
* all boards at the subnet broadcast address of IP (``SocketInternals::Open``: /8 below
  128, /16 below 192, /24 below 224) while no board has told it its firmware, then at the
  multicast group 224.0.0.100 (``ETH_UDP_MULTICAST_DEFAULT_IP``), always on port 1394.

:class:`FpgaUdpTransport` binds exactly those addresses -- by default on loopback, from
127.0.0.1: boards 6 and 7 at 127.0.0.7 and 127.0.0.8 -- and hands every datagram to the
link with ``via`` saying how it arrived (the board whose address it reached, or
"broadcast"/"multicast"). Replies go back to the address and port the request came from,
sent from the answering board's own address, as the firmware answers
(``Firewire_Header_Reply``, ``bc_hostIP``/``bc_UDP_hostPort``). Any host may talk to it,
as to a real FPGA. The broadcast and multicast sockets only receive: a real host library
sends to those addresses, so run one only in a network namespace holding nothing but
loopback (README, "A real dVRK host").
"""
from __future__ import annotations

import ipaddress
import select
import socket
import struct
from typing import Iterable

from ..wire.fw_packet import MULTICAST_GROUP, subnet_broadcast
from .base import MAX_DATAGRAM, Transport, deadline_after, remaining

FPGA_PORT = 1394
#: socket(7) SO_TIMESTAMPNS (Linux): the kernel's receive time of each datagram, which orders
#: the datagrams of several sockets as they arrived; 0 where the platform has none
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if hasattr(socket, "AF_PACKET") else 0)
_TIMESPEC = struct.Struct("@qq")
_ANCILLARY = socket.CMSG_SPACE(_TIMESPEC.size) if hasattr(socket, "CMSG_SPACE") else 0


class Datagram(bytes):
    """A received payload and how it arrived: ``via`` is a board ID (its own address),
    "broadcast" or "multicast"; ``source`` the sender's (ip, port); ``stamp`` the kernel's
    receive time in s (None where the platform gives none), for ordering only."""

    via: object = None
    source: tuple[str, int] | None = None
    stamp: float | None = None


def board_address(ip: str, board: int) -> str:
    """IP + ``board`` in the last byte (EthUdpPort ``ip_offset``), as the firmware sets it."""
    parts = [int(p) for p in ip.split(".")]
    parts[3] = (parts[3] + board) & 0xFF
    return ".".join(map(str, parts))


class FpgaUdpTransport(Transport[bytes]):
    """UDP endpoints of the boards ``board_ids`` for a host pointed at ``ip``.

    ``firmware_version`` 9: one address per board; 8: the hub alone at ``ip``.
    ``broadcast``/``multicast`` add the shared receive sockets (a real host needs them to
    find the boards; the project's own adapter addresses boards directly). ``port`` is
    1394 on a real link; tests may pick another.
    """

    protocol = "eth"

    def __init__(self, board_ids: Iterable[int], ip: str = "127.0.0.1", *,
                 firmware_version: int = 9, port: int = FPGA_PORT, broadcast: bool = True,
                 multicast: bool = True, hub: int | None = None) -> None:
        super().__init__()
        try:
            ipaddress.IPv4Address(ip)
        except ValueError:
            raise ValueError(f"not an IPv4 address: {ip!r}") from None
        ids = sorted(set(board_ids))
        self.ip, self.port = ip, port
        self._socks: dict[socket.socket, object] = {}
        self._by_node: dict[int, socket.socket] = {}
        self.multicast_error: str | None = None
        self.addresses: dict[object, tuple[str, int]] = {}
        try:
            if firmware_version >= 9:
                for b in ids:
                    sock = self._bind(board_address(ip, b), port)
                    self._socks[sock], self._by_node[b] = b, sock
                    self.addresses[b] = sock.getsockname()[:2]
                    port = self.addresses[b][1]     # port 0: every board on the first's
            else:
                sock = self._bind(ip, port)
                self._socks[sock] = None
                self._by_node[hub if hub is not None else ids[0]] = sock
                self.addresses["hub"] = sock.getsockname()[:2]
            self._reply_sock = next(iter(self._socks))
            first_ip, first_port = next(iter(self.addresses.values()))
            if broadcast:
                sock = self._bind(subnet_broadcast(ip), first_port)
                self._socks[sock] = "broadcast"
                self.addresses["broadcast"] = sock.getsockname()[:2]
            if multicast:
                group: socket.socket | None = None
                try:
                    group = self._bind(MULTICAST_GROUP, first_port)
                    membership = struct.pack("4s4s", socket.inet_aton(MULTICAST_GROUP),
                                             socket.inet_aton(first_ip))
                    group.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
                    self._socks[group] = "multicast"
                    self.addresses["multicast"] = group.getsockname()[:2]
                except OSError as exc:
                    if group is not None:
                        group.close()
                    self.multicast_error = (f"cannot join {MULTICAST_GROUP}: {exc.strerror}; a "
                                            f"host using the broadcast protocols will not "
                                            f"reach the boards (needs a multicast route)")
        except OSError:
            self._close()
            raise
        self._last_source: tuple[str, int] | None = None
        self._sock_list = list(self._socks)
        # select.poll with every socket registered once (in board order, which poll()
        # reports them in) where the platform has it: no fd sets built per call.
        self._poller = None
        if hasattr(select, "poll"):
            self._poller = select.poll()
            for sock in self._sock_list:
                self._poller.register(sock, select.POLLIN)
        self._by_fd = {sock.fileno(): sock for sock in self._sock_list}
        #: sockets select found readable, not yet read empty
        self._ready: list[socket.socket] = []

    @staticmethod
    def _bind(host: str, port: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if _SO_TIMESTAMPNS and _ANCILLARY:
                sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            sock.bind((host, port))
            sock.setblocking(False)
        except OSError as exc:
            sock.close()
            raise OSError(exc.errno, f"cannot bind UDP {host}:{port}: {exc.strerror}") from None
        return sock

    def reply_to(self, frame) -> None:
        """Address the replies that follow to the sender of ``frame`` (a received
        :class:`Datagram`); :meth:`recv` does so for each datagram it returns."""
        source = getattr(frame, "source", None)
        if source is not None:
            self._last_source = source

    def send(self, frame: bytes) -> None:
        """A reply, to the sender of the latest request, from the answering board's address
        (the source node of the 1394 response header)."""
        self._check_open()
        if self._last_source is None:
            return
        node = (frame[5] & 0x3F) if len(frame) >= 8 else -1  # -1: no node, the reply socket
        sock = self._by_node.get(node, self._reply_sock)
        sock.sendto(frame, self._last_source)
        self.counters.sent += 1

    def _recv_internal(self, timeout: float | None) -> tuple[bytes | None, bool]:
        # One select over every socket, then a read of a socket it found readable: a
        # datagram costs two system calls, however many sockets the boards have (trying
        # each socket in turn cost one failed read, and its exception, per socket).
        deadline = deadline_after(timeout)
        ready = self._ready
        while True:
            while ready:
                sock = ready.pop()
                try:
                    payload, ancillary, _flags, source = sock.recvmsg(MAX_DATAGRAM, _ANCILLARY)
                except BlockingIOError:
                    continue
                ready.append(sock)          # it may hold more: read it again first
                self._last_source = source[:2]
                datagram = Datagram(payload)
                datagram.via, datagram.source = self._socks[sock], source[:2]
                for level, kind, data in ancillary:
                    if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                        sec, nsec = _TIMESPEC.unpack_from(data)
                        datagram.stamp = sec + 1e-9 * nsec
                return datagram, True
            left = remaining(deadline)
            # pop() takes from the end: keep the boards' socket order (select and poll
            # keep it)
            if self._poller is not None:
                by_fd = self._by_fd
                events = self._poller.poll(None if left is None else 1e3 * left)
                ready.extend(by_fd[fd] for fd, _ in reversed(events) if fd in by_fd)
            else:
                ready.extend(reversed(select.select(self._sock_list, [], [], left)[0]))
            if not ready:
                return None, True

    def _close(self) -> None:
        for sock in self._socks:
            sock.close()
        self._socks.clear()
        self._sock_list, self._ready = [], []
        self._poller, self._by_fd = None, {}
