"""Build a HIL set-up from plain options: transports, fault injectors, log, clock, both sides.

The CLI, the benchmark and the tests go through :func:`open_session` (amplifier and
adapter in one process), :func:`open_amplifier` or :func:`open_adapter` (one side, for
another process or a real link), so that "virtual", "udp" or any python-can interface are
one string apart.

UDP addresses: everything binds to 127.0.0.1 unless told otherwise. The FPGA's port is
1394 (mechatronics-software ``EthUdpPort.cpp``; ``docs/dvrk_protocol.md``): a stand-alone emulated amplifier binds
127.0.0.1:1394 when that port is free and an ephemeral port otherwise (it says which); an
adapter needs the amplifier's address as its peer. In one process both sides bind
ephemeral ports.
"""
from __future__ import annotations

import itertools
import os
import socket
from dataclasses import dataclass, field

import can

from ..errors import UsageError

from .adapter import ControllerAdapter
from .amplifier import EmulatedAmplifier
from .transport.faults import FaultInjector, FaultSpec
from .transport.frame_log import LoggedTransport
from .io_config import PsmIoConfig, load_io_config
from .loop import HilRun, SimClock, WallClock, run_lockstep, run_realtime
from .timing import RoundTripMeter
from .transport import CanTransport, Transport, UdpTransport

MODES = ("lockstep", "realtime")
FPGA_PORT = 1394
_channels = itertools.count()


def parse_address(text: str, what: str) -> tuple[str, int]:
    """"HOST:PORT" -> (host, port); ValueError naming ``what``."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host:
        raise UsageError(f"{what} {text!r} is not HOST:PORT")
    try:
        number = int(port)
    except ValueError:
        raise UsageError(f"{what} {text!r}: port {port!r} is not a number") from None
    if not 0 <= number <= 0xFFFF:
        raise UsageError(f"{what} {text!r}: port must be 0..65535")
    return host, number


def _free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def amplifier_bind(bind: str | None) -> tuple[str, int]:
    """Where a stand-alone amplifier listens: ``bind``, else 127.0.0.1:1394 if free."""
    if bind is not None:
        return parse_address(bind, "--bind")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind(("127.0.0.1", FPGA_PORT))
        except OSError:
            return "127.0.0.1", 0
    return "127.0.0.1", FPGA_PORT


def can_transport(interface: str, channel) -> CanTransport:
    """A python-can bus as a transport, with a one-line error if it cannot be opened."""
    if interface != "virtual" and channel is None:
        raise UsageError(f"--channel is required for the python-can interface {interface!r}")
    try:
        return CanTransport(interface, channel)
    except (can.CanError, ImportError, OSError) as exc:
        raise ValueError(f"cannot open python-can interface {interface!r} channel "
                         f"{channel!r}: {exc}") from None


def udp_transport(peer: str | tuple[str, int] | None, bind: tuple[str, int],
                  side: str) -> UdpTransport:
    if peer is None:
        raise UsageError(f"--peer HOST:PORT (or --ip of the controller box) is required for "
                         f"the {side} on UDP")
    peer = parse_address(peer, "--peer") if isinstance(peer, str) else peer
    try:
        return UdpTransport(peer, bind=bind)
    except OSError as exc:
        raise ValueError(f"cannot bind UDP {bind[0]}:{bind[1]}: {exc}") from None


@dataclass
class HilSession:
    """An amplifier and an adapter wired together, ready to :meth:`run`."""

    amplifier: EmulatedAmplifier
    adapter: ControllerAdapter
    mode: str
    period: float
    clock: SimClock | WallClock
    injectors: dict = field(default_factory=dict)     #: "to_amplifier"/"to_adapter"
    amp_meter: RoundTripMeter | None = None
    adapter_meter: RoundTripMeter | None = None
    _closables: list = field(default_factory=list)
    #: on Ethernet, the adapter finds and checks its board first (as a real host does)
    discover: bool = False

    def run(self, duration: float, hook=None) -> HilRun:
        """Run ``duration`` s (lock-step: simulated; real time: wall clock); once per
        session, since the amplifier powers on only once."""
        if self.mode == "lockstep":
            assert isinstance(self.clock, SimClock)  # the lock-step session's clock
            run = run_lockstep(self.amplifier, self.adapter, duration, self.period,
                               self.clock, hook, discover=self.discover)
        else:
            if hook is not None:
                raise ValueError("hooks exist in lock-step mode only")
            assert isinstance(self.clock, WallClock)  # the real-time session's clock
            run = run_realtime(self.amplifier, self.adapter, duration, self.period,
                               self.clock, self.amp_meter, self.adapter_meter,
                               discover=self.discover)
        run.faults = {name: vars(inj.send_faults).copy() for name, inj in self.injectors.items()}
        return run

    def close(self) -> None:
        try:
            self.amplifier.close()
        finally:
            for item in reversed(self._closables):
                item.close()

    def __enter__(self) -> "HilSession":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def open_session(transport: str = "virtual", *, channel=None, mode: str = "lockstep",
                 rate: float = 1000.0, controller: str = "fgds", plant: str = "python",
                 faults: str | FaultSpec | dict = "", seed: int = 0, log: str | None = None,
                 io_config: PsmIoConfig | None = None, plant_params=None, trajectory=None,
                 q0=None, amplifier_options: dict | None = None,
                 adapter_options: dict | None = None, protocol: str = "srw") -> HilSession:
    """Amplifier and adapter in this process on ``transport`` ("virtual", "udp" or a
    python-can interface name with ``channel``).

    ``faults`` (a :class:`FaultSpec` or its text) are injected into both directions, each
    with its own seeded stream (``seed`` towards the amplifier, ``seed + 1`` towards the
    adapter), or per direction as ``{"to_amplifier": ..., "to_adapter": ...}``; ``log``
    records the adapter's frames as they are on the wire (CAN only).
    """
    from ..control import make_controller
    from ..trajectory import SinusoidTrajectory

    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if not (rate > 0 and rate < float("inf")):
        raise ValueError(f"rate must be a finite number of Hz > 0, got {rate!r}")
    if log is not None and transport == "udp":
        raise UsageError("--log records CAN frames; it needs a CAN transport, not udp")
    specs = faults if isinstance(faults, dict) else {"to_amplifier": faults,
                                                     "to_adapter": faults}
    unknown = set(specs) - {"to_amplifier", "to_adapter"}
    if unknown:
        raise UsageError(f"faults: unknown directions {sorted(unknown)}; use to_amplifier "
                         f"and to_adapter")
    parsed: dict[str, FaultSpec] = {k: FaultSpec.parse(v) if isinstance(v, str) else v
                                    for k, v in specs.items()}
    period = 1.0 / rate
    ctl = make_controller(controller, period=period)
    trajectory = trajectory if trajectory is not None else SinusoidTrajectory()
    io = io_config if io_config is not None else load_io_config()
    q0 = trajectory.sample(0.0)[0] if q0 is None else q0
    clock = SimClock() if mode == "lockstep" else WallClock()
    closables: list = []
    try:
        if protocol != "srw" and transport != "udp":
            raise UsageError(f"--protocol {protocol} is a UDP protocol; it needs --transport udp")
        host, amp = _transport_pair(transport, channel, io, broadcast=protocol != "srw")
        closables += [host, amp]
        if log is not None:
            host = LoggedTransport(host, log)
            closables.append(host)
        injectors = {}
        to_amp, to_host = parsed.get("to_amplifier"), parsed.get("to_adapter")
        if to_amp is not None and to_amp != FaultSpec():
            host = injectors["to_amplifier"] = FaultInjector(host, to_amp, seed=seed, now=clock)
        if to_host is not None and to_host != FaultSpec():
            amp = injectors["to_adapter"] = FaultInjector(amp, to_host, seed=seed + 1,
                                                          now=clock)
        realtime = mode == "realtime"
        amp_meter = RoundTripMeter() if realtime and transport != "udp" else None
        adapter_meter = RoundTripMeter() if realtime and transport == "udp" else None
        options = dict(amplifier_options or {})
        if transport == "udp" and to_host is not None and to_host.corrupt > 0:
            # Real firmware sends zero CRCs: a corrupted response would pass the host. On a
            # real link the UDP checksum drops such packets first; the injector corrupts
            # after it, so the emulator fills in the CRCs and the host checks them.
            options.setdefault("link_options", {"crc": True})
        amplifier = EmulatedAmplifier(amp, io_config=io, plant=plant, plant_params=plant_params,
                                      q0=q0, clock=clock, meter=amp_meter, **options)
        try:
            options = dict(adapter_options or {})
            if transport == "udp":
                options.setdefault("eth_protocol", protocol)
            adapter = ControllerAdapter(host, ctl, trajectory, io_config=io, clock=clock,
                                        meter=adapter_meter, **options)
        except Exception:
            amplifier.close()
            raise
    except Exception:
        for item in reversed(closables):
            item.close()
        raise
    return HilSession(amplifier, adapter, mode, period, clock, injectors, amp_meter,
                      adapter_meter, closables, discover=transport == "udp")


def _transport_pair(transport: str, channel, io: PsmIoConfig,
                    broadcast: bool = False) -> tuple[Transport, Transport]:
    """(host side, amplifier side) of one link; ``broadcast``: the emulated boards also
    listen to the multicast group (the broadcast protocols; in a network namespace)."""
    if transport == "udp":
        # The emulated boards at 127.0.0.1 + board ID (firmware Rev 9) on a free port; the
        # adapter talks to its board's address, as to a real FPGA. No broadcast sockets: the
        # project's adapter addresses its board directly.
        from .transport.fpga_udp import board_address

        board = io.board_id
        port = _free_udp_port(board_address("127.0.0.1", board))
        amp = fpga_transport(io, "127.0.0.1", {}, port=port, broadcast=broadcast)
        try:
            host: Transport = udp_transport((board_address("127.0.0.1", board), port), ("127.0.0.1", 0),
                                 "adapter")
        except Exception:
            amp.close()
            raise
        return host, amp
    if transport == "virtual" and channel is None:
        channel = f"fgds-hil-{os.getpid()}-{next(_channels)}"
    host = can_transport(transport, channel)
    try:
        return host, can_transport(transport, channel)
    except Exception:
        host.close()
        raise


def fpga_transport(io: PsmIoConfig, ip: str | None, link_options: dict, *,
                   port: int | None = None, broadcast: bool = True):
    """The UDP endpoints of the emulated boards of ``io`` for a host pointed at ``ip``."""
    from .transport.fpga_udp import FpgaUdpTransport

    boards = sorted({io.board_id, *(b for b, _ in getattr(io, "idle_actuators", ()))})
    if port is not None and not 0 <= port <= 0xFFFF:
        raise UsageError(f"--port {port}: port must be 0..65535")
    try:
        return FpgaUdpTransport(boards, ip or "127.0.0.1",
                                firmware_version=link_options.get("firmware_version", 9),
                                hub=link_options.get("hub"),
                                port=FPGA_PORT if port is None else port,
                                broadcast=broadcast, multicast=broadcast)
    except OSError as exc:
        raise ValueError(str(exc.strerror or exc)) from None


def open_amplifier(transport: str, *, channel=None, ip: str | None = None,
                   port: int | None = None, plant: str = "python",
                   amplifier_options: dict | None = None,
                   broadcast: bool = True, capture: str | None = None) -> EmulatedAmplifier:
    """A stand-alone emulated amplifier on a wall clock; the caller closes its transport.

    The arm starts at rest where the default trajectory starts, which is where a
    ``fgds adapter`` run begins (any farther than dVRK's tolerance and it would refuse).
    """
    from ..trajectory import SinusoidTrajectory

    options = {"q0": SinusoidTrajectory().sample(0.0)[0], **(amplifier_options or {})}
    if transport == "udp":
        link = fpga_transport(options.get("io_config") or load_io_config(), ip,
                              dict(options.get("link_options") or {}), port=port,
                              broadcast=broadcast)
        if capture is not None:
            from .transport.capture import PacketCapture
            try:
                link = PacketCapture(link, capture)
            except ValueError:
                link.close()
                raise
    else:
        if capture is not None:
            raise UsageError("--capture records UDP datagrams; it needs --transport udp")
        link = can_transport(transport, channel)
    try:
        amplifier = EmulatedAmplifier(link, plant=plant, **options)
    except Exception:
        link.close()
        raise
    return amplifier


def open_adapter(transport: str, *, channel=None, bind: str | None = None,
                 peer: str | tuple[str, int] | None = None, ip: str | None = None, controller: str = "fgds",
                 rate: float = 1000.0, meter: RoundTripMeter | None = None,
                 io_config: PsmIoConfig | None = None, eth_protocol: str = "srw",
                 strict_crc: bool = False) -> ControllerAdapter:
    """A stand-alone controller adapter on a wall clock (the deployment case); the caller
    closes its transport.

    UDP: the board is ``peer`` (HOST:PORT), or -- as the host library finds it -- the
    controller box's address ``ip`` plus the board ID in the last byte, port 1394
    (firmware Rev 9). Replies are accepted from that address only.
    """
    from ..control import make_controller
    from ..trajectory import SinusoidTrajectory

    io = io_config if io_config is not None else load_io_config()
    ctl = make_controller(controller, period=1.0 / rate)
    if transport == "udp":
        if peer is None and ip is not None:
            from .transport.fpga_udp import board_address
            try:
                peer = (board_address(ip, io.board_id), FPGA_PORT)
            except ValueError:
                raise UsageError(f"--ip {ip!r} is not an IPv4 address") from None
        address = parse_address(bind, "--bind") if bind is not None else ("127.0.0.1", 0)
        link: Transport = udp_transport(peer, address, "adapter")
    else:
        link = can_transport(transport, channel)
    try:
        return ControllerAdapter(link, ctl, SinusoidTrajectory(), meter=meter, io_config=io,
                                 eth_protocol=eth_protocol, strict_crc=strict_crc)
    except Exception:
        link.close()
        raise
