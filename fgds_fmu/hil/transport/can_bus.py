"""CAN frames over python-can: the project's 11-bit QLA frames on any python-can bus."""
from __future__ import annotations

import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus, channels_lock

from ..wire.can_codec import DLC, MAX_STANDARD_ID, CanFrame
from .base import Transport

_new_tuple = tuple.__new__


class SharedPayloadVirtualBus(VirtualBus):
    """python-can's virtual bus, each receiver handed a shallow copy of the sent message.

    ``VirtualBus.send`` deep-copies the message once per receiver (hardbyte/python-can
    ``can/interfaces/virtual.py``): in a lock-step HIL run, about 11 frames a period, that
    was a fifth of the cycle. Every receiver still gets its own ``Message`` (the fields of
    ``Message.__copy__``), with its own timestamp, channel and ``is_rx``; only the payload
    ``bytearray`` is shared, which :class:`CanTransport` never changes after sending and
    turns into ``bytes`` on receipt. Everything else is python-can's: the same channel
    registry (plain ``virtual`` buses on the same channel send and receive with it), the
    receive queue, ``receive_own_messages`` and ``preserve_timestamps``.

    :meth:`send_standard` sends a classic frame without the sender's ``Message`` (which
    the virtual bus only copies from), and a poll of an empty receive queue returns at
    once instead of through ``Queue.get`` raising ``Empty``.
    """

    def __init__(self, channel: Any = None, receive_own_messages: bool = False,
                 rx_queue_size: int = 0, preserve_timestamps: bool = False,
                 **kwargs: Any) -> None:
        super().__init__(channel=channel, receive_own_messages=receive_own_messages,
                         rx_queue_size=rx_queue_size, preserve_timestamps=preserve_timestamps,
                         **kwargs)
        if rx_queue_size <= 0:
            # An unbounded receive queue as queue.SimpleQueue (C, one lock) instead of
            # queue.Queue (Python, a lock and conditions per call): the same put/get with
            # block and timeout, thread-safe, never Full; VirtualBus only puts, gets and
            # removes it from the channel.
            with channels_lock:
                fast: queue.SimpleQueue = queue.SimpleQueue()
                self.channel[self.channel.index(self.queue)] = fast  # type: ignore[call-overload]
                self.queue = fast   # type: ignore[assignment]

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        self._deliver(timestamp, msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame,
                      msg.is_error_frame, msg.dlc, msg.data, msg.is_fd, msg.bitrate_switch,
                      msg.error_state_indicator, timeout)

    def send_standard(self, arbitration_id: int, data: bytes | bytearray) -> None:
        """What ``send(Message(arbitration_id=arbitration_id, data=data,
        is_extended_id=False))`` does, receivers' messages included, without that
        ``Message``; the caller has checked the 11-bit ID and the length."""
        self.send_standard_many(((arbitration_id, data),))

    def send_standard_many(self, frames) -> None:
        """:meth:`send_standard` of each (arbitration_id, data) in order, stamped with
        one ``time.time()``: the frames of one burst."""
        if not self._open:
            self._check_if_open()
        # preserve_timestamps keeps the sent message's timestamp: a new Message's is 0.0
        timestamp = 0.0 if self.preserve_timestamps else time.time()
        own, channel_id, Message = self.queue, self.channel_id, can.Message
        queues = [(q, q is not own) for q in self.channel
                  if q is not own or self.receive_own_messages]
        all_sent = True
        for arbitration_id, data in frames:
            payload = data if type(data) is bytearray else bytearray(data)
            dlc = len(payload)
            for bus_queue, is_rx in queues:
                msg_copy = Message(timestamp=timestamp, arbitration_id=arbitration_id,
                                   is_extended_id=False, channel=channel_id, dlc=dlc,
                                   data=payload, is_rx=is_rx)
                try:
                    bus_queue.put(msg_copy, True, None)
                except queue.Full:
                    all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def _deliver(self, timestamp: float, arbitration_id: int, is_extended_id: bool,
                 is_remote_frame: bool, is_error_frame: bool, dlc: int, data: bytearray,
                 is_fd: bool, bitrate_switch: bool, error_state_indicator: bool,
                 timeout: float | None) -> None:
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            msg_copy = can.Message(
                timestamp=timestamp, arbitration_id=arbitration_id,
                is_extended_id=is_extended_id, is_remote_frame=is_remote_frame,
                is_error_frame=is_error_frame, channel=self.channel_id, dlc=dlc, data=data,
                is_fd=is_fd, is_rx=bus_queue is not self.queue, bitrate_switch=bitrate_switch,
                error_state_indicator=error_state_indicator)
            try:
                bus_queue.put(msg_copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def empty(self) -> bool:
        """Nothing to receive now (a closed bus raises, as recv does)."""
        self._check_if_open()
        return self.queue.empty()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        # VirtualBus._recv_internal, with two shortcuts: a poll of an empty queue answers
        # (None, False) without get's Empty exception (a frame another thread puts
        # meanwhile waits for the next poll, as had it come a moment later); and without
        # filters the message counts as filtered, as BusABC.recv's check would pass it.
        self._check_if_open()
        if timeout == 0 and self.queue.empty():
            return None, False
        try:
            msg = self.queue.get(block=True, timeout=timeout)
        except queue.Empty:
            return None, False
        return msg, self._filters is None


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
        if interface == "virtual":
            # python-can's virtual bus without its per-receiver deep copy (see above).
            self._bus: can.BusABC = SharedPayloadVirtualBus(channel=channel, **bus_kwargs)
        else:
            self._bus = can.Bus(interface=interface, channel=channel, **bus_kwargs)
        self._owns_bus = True
        self._shared = type(self._bus) is SharedPayloadVirtualBus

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
        self._shared = type(bus) is SharedPayloadVirtualBus
        return self

    def send(self, frame: CanFrame) -> None:
        self.send_many((frame,))

    def send_many(self, frames) -> None:
        """Each frame checked, then sent; on the shared virtual bus in one call. A bad
        frame raises before it is sent (the ones before it are sent)."""
        self._check_open()
        shared = self._shared
        checked: list[tuple[int, bytes | bytearray]] = []
        for frame in frames:
            arbitration_id, data = frame
            if type(arbitration_id) is not int or not 0 <= arbitration_id <= MAX_STANDARD_ID:
                if isinstance(arbitration_id, bool) or not isinstance(arbitration_id, int) \
                        or not 0 <= arbitration_id <= MAX_STANDARD_ID:
                    self._flush(checked)
                    raise ValueError(f"arbitration_id must be an 11-bit int, got "
                                     f"{arbitration_id!r}")
            if not isinstance(data, (bytes, bytearray)) or len(data) > DLC:
                self._flush(checked)
                raise ValueError(f"data must be at most {DLC} bytes, got {data!r}")
            if shared:
                checked.append((arbitration_id, data))
            else:
                # check=False: the checks above are all of Message._check that can apply
                # to a classic standard frame built here (11-bit ID, at most 8 bytes).
                self._bus.send(can.Message(arbitration_id=arbitration_id, data=data,
                                           is_extended_id=False, check=False))
                self.counters.sent += 1
        self._flush(checked)

    def _flush(self, checked: list) -> None:
        if checked:
            self._bus.send_standard_many(checked)      # type: ignore[attr-defined]
            self.counters.sent += len(checked)

    def _recv_internal(self, timeout: float | None) -> tuple[CanFrame | None, bool]:
        if timeout == 0 and self._shared and self._bus.empty():   # type: ignore[attr-defined]
            return None, True           # what BusABC.recv(0) returns from an empty queue
        msg = self._bus.recv(timeout)
        if msg is None:
            return None, True
        ours = not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
                    or msg.is_fd)
        # CanFrame(arbitration_id, data) without its Python-level __new__
        return _new_tuple(CanFrame, (msg.arbitration_id, bytes(msg.data))), ours

    def _close(self) -> None:
        if self._owns_bus:
            self._bus.shutdown()
