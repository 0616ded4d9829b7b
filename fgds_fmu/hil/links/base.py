"""What the amplifier and adapter cores exchange with their protocol links, protocol-neutral.

The wire layer (``can_codec``, ``eth_codec``) knows frames and packets; the cores
(:mod:`.amplifier`, :mod:`.adapter`) know boards, channels and joints. In between sits one
small *link* class per protocol and side (:mod:`.can_links`, :mod:`.eth_links`) that turns
accepted frames into the requests below and readings into frames, and keeps the sequence
trackers of its streams. So one amplifier core and one adapter core serve CAN and UDP.

Everything here is raw wire values (DAC and ADC bits, encoder counts, sysclk time): SI
conversions belong to the cores, through :mod:`.io_config`.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import NamedTuple, Union

from ..wire.can_codec import NUM_CHANNELS, FrameError
from ..wire.eth_codec import PacketError
from ..wire.sequence import SequenceCounters, SequenceTracker
from ..transport import Transport, UdpTransport

CHANNELS = tuple(range(1, NUM_CHANNELS + 1))


# --- host -> amplifier requests ------------------------------------------------------------

class BoardRequest(NamedTuple):
    """Board-level mask/value request; ``None`` = leave unchanged (mask bit 0)."""

    power: bool | None = None
    relay: bool | None = None
    watchdog_ticks: int | None = None     #: 5.208333 µs ticks, 0 disables
    #: board ID (Ethernet: several boards share one link); None = the link's own board.
    #: A request with every field None is still a register write: it refreshes the
    #: watchdog of its board, as any write does on the FPGA.
    board: int | None = None


class AxisRequest(NamedTuple):
    """One channel's DAC quadlet; ``dac=None`` keeps the setpoint (VALID=0)."""

    channel: int
    dac: int | None = None
    enable: bool | None = None
    mode: int = 0                         #: 0 current, 1 voltage
    board: int | None = None


class PreloadRequest(NamedTuple):
    """Encoder preload: the counter of ``channel`` reads ``counts`` + 0x800000 from now on."""

    channel: int
    counts: int
    board: int | None = None


class ReadRequest(NamedTuple):
    """A request that needs an answer (UDP); ``tl`` is echoed in the response.

    ``packet`` is the decoded request when the link needs it to answer (the emulated
    FPGA answers any read, of any board, to the address it came from).
    """

    tl: int
    board: int | None = None
    packet: object = None


Request = Union[BoardRequest, AxisRequest, PreloadRequest, ReadRequest]


# --- amplifier -> host readings -----------------------------------------------------------

class ChannelReading(NamedTuple):
    """One channel as the QLA reports it."""

    encoder: int                  #: 24-bit position register, mid-range 0x800000
    overflow: bool                #: the count left the 24-bit range
    velocity: float               #: counts/s as the firmware measures it
    since_edge_s: float | None    #: time since the last encoder edge; None if not carried
    pot: int                      #: 16-bit pot ADC
    current: int                  #: 16-bit motor-current ADC
    amp_status: bool              #: amplifier on
    enable_request: bool
    safety_amp_disable: bool      #: tripped by the current safety check
    current_limited: bool         #: the setpoint exceeded the maximum current and was clamped
    setpoint: int | None          #: DAC setpoint in use (clamped); None if not carried (CAN)


class Reading(NamedTuple):
    """One feedback sample of the board.

    ``clock`` is the sample time in s on the amplifier's clock: the amplifier fills in its
    time; a host link reconstructs it from the wire timestamps (unwrapped), so differences
    of ``clock`` between samples are the amplifier's sample intervals (None when the
    timestamp of this sample was lost). ``channels``: by channel number, all four from
    the amplifier, those with an actuator from a host link.
    """

    clock: float | None
    power: bool
    mv_good: bool
    relay: bool
    watchdog_timeout: bool
    channels: dict[int, ChannelReading]

    @property
    def amp_enabled_mask(self) -> int:
        return sum(1 << (ch - 1) for ch, c in self.channels.items() if c.amp_status)

    @property
    def safety_mask(self) -> int:
        return sum(1 << (ch - 1) for ch, c in self.channels.items() if c.safety_amp_disable)


# --- counters --------------------------------------------------------------------------------

@dataclass
class LinkCounters:
    """What a receiving side did with the frames it got; summed over its streams."""

    received: int = 0
    accepted: int = 0
    #: invalid frames (FrameError / PacketError) by reason; never applied
    rejected: collections.Counter = field(default_factory=collections.Counter)
    duplicate: int = 0
    stale: int = 0
    lost: int = 0                 #: frames skipped over between accepted ones
    gaps: int = 0
    resyncs: int = 0

    def admit(self, decode, *args):
        """``decode(*args)``, counted as received; an invalid frame or packet (FrameError,
        PacketError) is counted as rejected by its reason and gives None."""
        self.received += 1
        try:
            return decode(*args)
        except (FrameError, PacketError) as exc:
            self.rejected[exc.reason] += 1
            return None

    def as_dict(self) -> dict:
        return {"received": self.received, "accepted": self.accepted,
                "rejected": dict(sorted(self.rejected.items())),
                "rejected_total": sum(self.rejected.values()),
                "duplicate": self.duplicate, "stale": self.stale, "lost": self.lost,
                "gaps": self.gaps, "resyncs": self.resyncs}


def sum_sequence_counters(trackers: list[SequenceTracker], into: LinkCounters) -> None:
    """Copy the summed tracker counters into ``into`` (accepted is kept by the link)."""
    total = SequenceCounters()
    for tracker in trackers:
        c = tracker.counters
        total.duplicate += c.duplicate
        total.stale += c.stale
        total.lost += c.lost
        total.gaps += c.gaps
        total.resyncs += c.resyncs
    into.duplicate, into.stale, into.lost = total.duplicate, total.stale, total.lost
    into.gaps, into.resyncs = total.gaps, total.resyncs


def base_transport(transport: Transport) -> Transport:
    """The transport under any wrappers (FaultInjector, LoggedTransport expose ``inner``)."""
    while hasattr(transport, "inner"):
        transport = transport.inner
    return transport


def protocol_of(transport: Transport) -> str:
    """"eth" for a UDP endpoint, "can" for anything else (a python-can bus)."""
    base = base_transport(transport)
    return "eth" if isinstance(base, UdpTransport) or getattr(base, "protocol", "") == "eth" \
        else "can"
