"""Transports of the HIL link: the contract and its receive template (:mod:`.base`), CAN over
python-can (:mod:`.can_bus`), UDP with one peer (:mod:`.udp`), the emulated boards' UDP
side (:mod:`.fpga_udp`), and the wrappers around any of them: packet capture
(:mod:`.capture`), CAN frame logs (:mod:`.frame_log`), fault injection (:mod:`.faults`)."""
from .base import Transport, TransportClosedError, TransportCounters
from .can_bus import CanTransport
from .udp import UdpTransport

__all__ = ["CanTransport", "Transport", "TransportClosedError", "TransportCounters",
           "UdpTransport"]
