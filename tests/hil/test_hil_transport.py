"""CanTransport over python-can 'virtual' and UdpTransport on 127.0.0.1."""
import socket
import time

import can
import pytest

from fgds_fmu.hil.wire.can_codec import CanFrame, QlaCanCodec
from fgds_fmu.hil.transport import CanTransport, TransportClosedError, UdpTransport


def test_can_round_trip_and_standard_ids(virtual_channel):
    codec = QlaCanCodec(6)
    host = CanTransport("virtual", virtual_channel)
    amp = CanTransport("virtual", virtual_channel)
    spy = can.Bus(interface="virtual", channel=virtual_channel)
    try:
        frame = codec.encode_command(1, 0x8000, seq=3)
        host.send(frame)
        assert amp.recv(timeout=1.0) == frame
        on_wire = spy.recv(timeout=1.0)
        assert on_wire.is_extended_id is False and on_wire.dlc == 8
        assert amp.recv(timeout=0.0) is None
        start = time.monotonic()
        assert amp.recv(timeout=0.05) is None
        assert time.monotonic() - start >= 0.04
        assert (host.counters.sent, amp.counters.received) == (1, 1)
    finally:
        host.close()
        amp.close()
        spy.shutdown()


def test_can_drops_frames_outside_the_protocol(virtual_channel):
    with CanTransport("virtual", virtual_channel) as receiver:
        other = can.Bus(interface="virtual", channel=virtual_channel)
        try:
            other.send(can.Message(arbitration_id=0x026, data=bytes(8), is_extended_id=True))
            other.send(can.Message(arbitration_id=0x026, is_remote_frame=True,
                                   is_extended_id=False))
            other.send(can.Message(arbitration_id=0x026, is_error_frame=True,
                                   is_extended_id=False))
            other.send(can.Message(arbitration_id=0x026, data=bytes(8), is_extended_id=False))
            assert receiver.recv(timeout=1.0) == CanFrame(0x026, bytes(8))
            assert receiver.counters.dropped == 3
        finally:
            other.shutdown()



def test_can_wraps_a_bus_the_user_made_and_leaves_it_open(virtual_channel):
    bus = can.Bus(interface="virtual", channel=virtual_channel)
    peer = CanTransport("virtual", virtual_channel)
    try:
        wrapped = CanTransport.wrap(bus)
        peer.send(CanFrame(0x026, bytes(8)))
        assert wrapped.recv(timeout=1.0) == CanFrame(0x026, bytes(8))
        wrapped.close()
        peer.send(CanFrame(0x027, bytes(8)))
        assert bus.recv(timeout=1.0).arbitration_id == 0x027     # still the caller's
        with pytest.raises(ValueError, match="not a python-can bus"):
            CanTransport.wrap("can0")
    finally:
        peer.close()
        bus.shutdown()


def test_a_wrapped_bus_is_shut_down_when_asked(virtual_channel):
    bus = can.Bus(interface="virtual", channel=virtual_channel)
    CanTransport.wrap(bus, shutdown=True).close()
    with pytest.raises(can.CanOperationError):
        bus.send(can.Message(arbitration_id=1, is_extended_id=False))


def test_a_dropped_frame_does_not_end_the_wait_early(virtual_channel):
    """The receive template waits on for the time left after a frame it drops."""
    with CanTransport("virtual", virtual_channel) as receiver:
        other = can.Bus(interface="virtual", channel=virtual_channel)
        try:
            other.send(can.Message(arbitration_id=0x026, data=bytes(8), is_extended_id=True))
            start = time.monotonic()
            assert receiver.recv(timeout=0.05) is None
            assert time.monotonic() - start >= 0.04
            assert receiver.counters.dropped == 1 and receiver.counters.received == 0
        finally:
            other.shutdown()

def test_can_send_validation_and_close(virtual_channel):
    transport = CanTransport("virtual", virtual_channel)
    for bad in (CanFrame(0x800, bytes(8)), CanFrame(-1, b""), CanFrame(0x026, bytes(9)),
                CanFrame(0x026, "12345678")):
        with pytest.raises(ValueError):
            transport.send(bad)
    transport.close()
    transport.close()                       # idempotent
    with pytest.raises(TransportClosedError):
        transport.send(CanFrame(0x026, bytes(8)))
    with pytest.raises(TransportClosedError):
        transport.recv(0)


def _free_port() -> int:
    # Ask the OS for an ephemeral port; both ends must know each other's port up front.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def udp_pair():
    host_port, fpga_port = _free_port(), _free_port()
    host = UdpTransport(("127.0.0.1", fpga_port), bind=("127.0.0.1", host_port))
    fpga = UdpTransport(("127.0.0.1", host_port), bind=("127.0.0.1", fpga_port))
    yield host, fpga
    host.close()
    fpga.close()


def test_udp_round_trip(udp_pair):
    host, fpga = udp_pair
    assert host.local_address[0] == "127.0.0.1"
    host.send(b"request")
    assert fpga.recv(timeout=1.0) == b"request"
    fpga.send(bytes(160))
    assert host.recv(timeout=1.0) == bytes(160)
    assert host.recv(timeout=0.0) is None
    start = time.monotonic()
    assert host.recv(timeout=0.05) is None
    assert time.monotonic() - start >= 0.04


def test_udp_drops_and_counts_foreign_sources(udp_pair):
    host, fpga = udp_pair
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as intruder:
        intruder.bind(("127.0.0.1", 0))
        for _ in range(3):
            intruder.sendto(b"spoofed", host.local_address)
        fpga.send(b"genuine")
        assert host.recv(timeout=1.0) == b"genuine"
    assert host.counters.dropped == 3 and host.counters.received == 1


def test_udp_oversized_datagram_arrives_whole(udp_pair):
    host, fpga = udp_pair
    fpga.send(bytes(9000))       # the codec, not the transport, rejects a wrong size
    assert len(host.recv(timeout=1.0)) == 9000


def test_udp_default_bind_is_loopback():
    with UdpTransport(("localhost", 1394)) as transport:
        assert transport.local_address[0] == "127.0.0.1"
        assert transport.peer == ("127.0.0.1", 1394)
        with pytest.raises(ValueError):
            transport.send("text")
    with pytest.raises(TransportClosedError):
        transport.recv(0)


def test_fpga_endpoints_share_one_port_and_survive_a_failed_multicast_join(monkeypatch):
    """Port 0 gives every board and the broadcast socket the first board's port; a failed
    multicast join leaves the other sockets open and says why."""
    import socket as socket_module

    from fgds_fmu.hil.transport import fpga_udp

    t = fpga_udp.FpgaUdpTransport([6, 7], port=0, multicast=False)
    try:
        ports = {address[1] for address in t.addresses.values()}
        assert len(ports) == 1 and set(t.addresses) == {6, 7, "broadcast"}
    finally:
        t.close()
    real_bind = fpga_udp.FpgaUdpTransport._bind

    def refuse_group(host, port):
        if host == fpga_udp.MULTICAST_GROUP:
            raise OSError(19, "No such device")
        return real_bind(host, port)

    monkeypatch.setattr(fpga_udp.FpgaUdpTransport, "_bind", staticmethod(refuse_group))
    t = fpga_udp.FpgaUdpTransport([6], port=0)
    try:
        assert "cannot join 224.0.0.100" in t.multicast_error
        assert set(t.addresses) == {6, "broadcast"}
        assert sorted(map(str, t._socks.values())) == ["6", "broadcast"]
        for sock in t._socks:                       # every socket kept is open
            assert sock.fileno() >= 0 and sock.family == socket_module.AF_INET
    finally:
        t.close()


def test_the_virtual_bus_hands_every_receiver_its_own_message(virtual_channel):
    """CanTransport("virtual") shares its channel with python-can's own virtual buses both
    ways, and each receiver gets a Message of its own (timestamp, channel, is_rx), as
    python-can's VirtualBus does, only without deep-copying the payload."""
    sender = CanTransport("virtual", virtual_channel)
    plain_a = can.Bus(interface="virtual", channel=virtual_channel)
    plain_b = can.Bus(interface="virtual", channel=virtual_channel)
    receiver = CanTransport("virtual", virtual_channel)
    try:
        assert isinstance(sender._bus, can.interfaces.virtual.VirtualBus)
        sender.send(CanFrame(0x026, bytes(range(8))))
        a, b = plain_a.recv(timeout=1.0), plain_b.recv(timeout=1.0)
        assert a is not b and a.is_rx and b.is_rx and a.channel == b.channel == virtual_channel
        assert bytes(a.data) == bytes(b.data) == bytes(range(8)) and not a.is_extended_id
        assert receiver.recv(timeout=1.0) == CanFrame(0x026, bytes(range(8)))
        assert sender.recv(timeout=0.0) is None  # not its own frame
        plain_a.send(can.Message(arbitration_id=0x027, data=bytes(3), is_extended_id=False))
        assert receiver.recv(timeout=1.0) == CanFrame(0x027, bytes(3))
        assert sender.recv(timeout=1.0) == CanFrame(0x027, bytes(3))
    finally:
        for t in (sender, receiver):
            t.close()
        for bus in (plain_a, plain_b):
            bus.shutdown()


def test_udp_waits_before_reading_and_reads_once_with_no_time_left(udp_pair, monkeypatch):
    import threading

    from fgds_fmu.hil.transport import udp

    host, fpga = udp_pair
    # Queued before the wait: returned at once.
    fpga.send(b"queued")
    time.sleep(0.02)
    start = time.monotonic()
    assert host.recv(timeout=5.0) == b"queued"
    assert time.monotonic() - start < 1.0
    # Arriving during the wait.
    later = threading.Timer(0.05, fpga.send, (b"later",))
    later.start()
    assert host.recv(timeout=5.0) == b"later"
    later.join()
    # A wait whose time is already up still takes what is queued, and then gives up.
    fpga.send(b"last")
    time.sleep(0.02)
    monkeypatch.setattr(udp, "remaining", lambda deadline: 0.0)
    assert host.recv(timeout=1.0) == b"last"
    assert host.recv(timeout=1.0) is None
    assert host.counters.received == 3
