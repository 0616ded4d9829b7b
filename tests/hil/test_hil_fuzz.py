"""Random frames and packets into the amplifier and the adapter: no exception escapes and no
state changes unless a valid frame arrived (checked against the DBC and the reference CRCs,
independently of the codec under test)."""
import collections
import random
import socket

from fgds_fmu.hil.wire import fw_packet

import numpy as np

from fgds_fmu.control import make_controller
from fgds_fmu.hil.adapter import AdapterState, ControllerAdapter
from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.wire.can_codec import CanFrame
from fgds_fmu.hil.wire.eth_codec import QlaEthCodec
from fgds_fmu.hil.loop import SimClock
from fgds_fmu.hil.session import open_session
from fgds_fmu.hil.transport import Transport, UdpTransport
from fgds_fmu.trajectory import SinusoidTrajectory

N_FRAMES = 100_000
N_PACKETS = 30_000
BOARD = 6


class Inbox(Transport):
    """Frames pushed by the test come out of recv; what is sent is kept."""

    def __init__(self):
        super().__init__()
        self.inbox, self.sent = collections.deque(), []

    def send(self, frame):
        self.sent.append(frame)

    def _recv_internal(self, timeout):
        return self.inbox.popleft() if self.inbox else None, True

    def _close(self):
        pass


def _used_bits(message):
    used = 0
    for sig in message.signals:
        used |= ((1 << sig.length) - 1) << sig.start
    return used


def random_frames(dbc, ref, rng, n, ids):
    """IDs mostly of the protocol (this board, other boards) and some anywhere in 11 bits;
    DLC 0-8; payloads random, independently with the reserved bits cleared (40 %) and with
    a correct CRC (35 %): so frames fail on the CRC alone, on the fields alone, or pass."""
    used = {m.frame_id: _used_bits(m) for m in dbc.messages}
    for _ in range(n):
        r = rng.random()
        if r < 0.5:
            fid = rng.choice(ids)
        elif r < 0.7:
            fid = (rng.choice(ids) & 0x7F0) | rng.randrange(16)
        else:
            fid = rng.randrange(0x800)
        dlc = 8 if rng.random() < 0.7 else rng.randrange(9)
        data = bytearray(rng.randbytes(dlc))
        if dlc == 8 and fid in used and rng.random() < 0.4:
            value = int.from_bytes(data, "little") & (used[fid] | 0xFFFF << 48)
            data = bytearray(value.to_bytes(8, "little"))
        if dlc == 8 and rng.random() < 0.35:
            data[7] = ref.frame_crc(fid, bytes(data[:7]))
        yield CanFrame(fid, bytes(data))


def valid_per_dbc(dbc, ref, frame, senders):
    """The frame is a well-formed frame of the DBC sent by one of ``senders``: known ID,
    DLC 8, CRC right, reserved bits clear, control mode 0 or 1. Returns raw fields."""
    try:
        message = dbc.get_message_by_frame_id(frame.arbitration_id)
    except KeyError:
        return None
    data = frame.data
    if message.senders[0] not in senders or len(data) != 8:
        return None
    if data[7] != ref.frame_crc(frame.arbitration_id, data[:7]):
        return None
    if int.from_bytes(data, "little") & ~_used_bits(message) & ((1 << 64) - 1):
        return None
    fields = dbc.decode_message(frame.arbitration_id, data, decode_choices=False, scaling=False)
    if fields.get("CONTROL_MODE", 0) > 1:
        return None
    return message.name, fields


def test_random_can_frames_into_the_amplifier(dbc, ref):
    rng = random.Random(2024)
    inbox, clock = Inbox(), SimClock()
    amp = EmulatedAmplifier(inbox, plant="fmu", clock=clock)
    amp.start()
    host_ids = [m.frame_id for m in dbc.messages]
    changed = valid = 0
    try:
        for frame in random_frames(dbc, ref, rng, N_FRAMES, host_ids):
            before = amp.state
            inbox.inbox.append(frame)
            amp.poll()
            after = amp.state
            decoded = valid_per_dbc(dbc, ref, frame, {"HOST"})
            valid += decoded is not None
            if after == before:
                continue
            changed += 1
            assert decoded is not None, f"state changed by an invalid frame {frame}"
            name, f = decoded
            diff = {k for k in after._fields if getattr(after, k) != getattr(before, k)}
            if name == "QLA_BOARD_CONTROL":
                allowed = {"relay"} if f["SAFETY_RELAY_MASK"] else set()
                if f["WATCHDOG_MASK"]:
                    allowed.add("watchdog_ticks")
                if f["PWR_ENABLE_MASK"]:
                    allowed |= {"power", "mv_good", "enable_request", "amp_on",
                                "watchdog_timeout", "safety_disable"}
                assert diff <= allowed, (name, f, diff)
                if "watchdog_ticks" in diff:
                    assert after.watchdog_ticks == f["WATCHDOG_PERIOD"]
            else:
                ch = int(name[-1]) - 1
                for key in diff & {"dac", "enable_request", "current_limited", "amp_on"}:
                    changed_channels = [i for i in range(4)
                                        if getattr(after, key)[i] != getattr(before, key)[i]]
                    assert changed_channels == [ch], (key, name)
                assert diff <= {"dac", "enable_request", "current_limited", "amp_on",
                                "watchdog_timeout", "safety_disable"}, (name, diff)
                if "dac" in diff:
                    assert f["VALID"] and f["CONTROL_MODE"] == 0
                    assert after.dac[ch] == f["DAC"]
                if "enable_request" in diff:
                    assert f["AMP_ENABLE_MASK"] and after.enable_request[ch] == f["AMP_ENABLE"]
        link = amp.link_counters()
    finally:
        amp.close()
    assert link["received"] == N_FRAMES
    assert link["accepted"] + link["rejected_total"] + link["duplicate"] + link["stale"] \
        == N_FRAMES
    # Frames accepted are valid ones, and some valid frames were old or repeated.
    assert link["accepted"] <= valid and changed <= link["accepted"]
    assert changed > 100 and link["rejected_total"] > 0.9 * N_FRAMES, (changed, link)


def _enabled_adapter(virtual_channel):
    """An adapter that has tracked for 50 ms, then is cut off its amplifier: its inbox
    is the test's."""
    session = open_session("virtual", channel=virtual_channel, plant="fmu")
    session.run(0.05)
    adapter = session.adapter
    assert adapter.state is AdapterState.ENABLED
    inbox = Inbox()
    adapter.transport = inbox
    return session, adapter, inbox


def test_random_can_frames_into_the_adapter(dbc, ref, virtual_channel):
    rng = random.Random(7)
    session, adapter, inbox = _enabled_adapter(virtual_channel)
    try:
        q, reading = adapter.q.copy(), adapter.last_reading
        held = None
        ids = [m.frame_id for m in dbc.messages]
        for i, frame in enumerate(random_frames(dbc, ref, rng, N_FRAMES, ids)):
            inbox.inbox.append(frame)
            assert adapter.poll() is False, "a complete sample out of random frames"
            if i % 100 == 0:
                adapter.control()
                commands = [f for f in inbox.sent]
                inbox.sent.clear()
                # No fresh sample: the previous command is repeated, nothing else.
                held = held or commands
                assert commands == [] or [f.data[:3] for f in commands] == \
                    [f.data[:3] for f in held]
        assert np.array_equal(adapter.q, q) and adapter.last_reading is reading
        link = adapter.counters_dict()["link"]
    finally:
        session.close()
    assert link["accepted"] + link["rejected_total"] + link["duplicate"] + link["stale"] \
        >= N_FRAMES
    assert link["rejected"]["wrong_direction"] > 0 and link["rejected"]["bad_crc"] > 0


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def random_packets(rng, n, valid_sizes, structured):
    """Any size (0..1600), the protocol's sizes with random bytes, and well-framed packets
    from ``structured(rng)`` with random fields behind correct CRCs."""
    for _ in range(n):
        r = rng.random()
        if r < 0.3:
            yield rng.randbytes(rng.randrange(1601))
        elif r < 0.6:
            yield rng.randbytes(rng.choice(valid_sizes))
        else:
            yield structured(rng)


def settle(poll, counters, total):
    """Poll until the UDP endpoint has seen ``total`` datagrams (kept or dropped); loopback
    delivers within sendto, so this is normally one call."""
    while counters.received + counters.dropped < total:
        poll(0.0)


def _fix_crcs(packet, ranges, ref):
    packet = bytearray(packet)
    for start, end in ranges:
        packet[end:end + 4] = ref.crc32(bytes(packet[start:end])).to_bytes(4, "big")
    return bytes(packet)


def test_random_udp_packets_into_the_amplifier(ref):
    rng = random.Random(99)
    codec = QlaEthCodec(BOARD)
    port = free_udp_port()
    fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fuzzer.bind(("127.0.0.1", 0))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    link = UdpTransport(fuzzer.getsockname(), bind=("127.0.0.1", port))
    amp = EmulatedAmplifier(link, plant="fmu", clock=SimClock())
    amp.start()

    def structured(rng):
        kind = rng.randrange(3)
        if kind == 0:
            words = [rng.getrandbits(32) & 0xBF00FFFF for _ in range(4)]
            packet = codec.encode_block_write(rng.randrange(64), [w & 0xF1FFFFFF for w in words],
                                              0)
            data = bytearray(packet)
            data[22 + 4 * rng.randrange(6):][:4] = rng.randbytes(4)
            return _fix_crcs(bytes(data), [(2, 18), (22, 46)], ref)
        if kind == 1:
            packet = bytearray(codec.encode_quadlet_write(rng.randrange(64), 0, 0x000C0000))
            packet[10:18] = rng.choice([0, 3, 0x14, 0x24, 0x99]).to_bytes(4, "big") + \
                rng.randbytes(4)
            return _fix_crcs(bytes(packet), [(2, 18)], ref)
        return codec.encode_block_read_request(rng.randrange(64))

    changed = responses = 0
    fuzzer.setblocking(False)
    try:
        for i, packet in enumerate(random_packets(rng, N_PACKETS, (22, 50), structured)):
            before = amp.state
            (stranger if rng.random() < 0.05 else fuzzer).sendto(packet, ("127.0.0.1", port))
            accepted = amp.link_counters()["accepted"]
            settle(amp.poll, link.counters, i + 1)
            after = amp.state
            if after != before:
                changed += 1
                assert amp.link_counters()["accepted"] == accepted + 1
                assert ref.crc32(packet[2:18]) == int.from_bytes(packet[18:22], "big")
            try:
                while True:
                    reply = fuzzer.recv(4096)
                    responses += 1
                    assert codec.decode_response(reply).tl == packet[4] >> 2
            except BlockingIOError:
                pass
        counters = amp.link_counters()
    finally:
        amp.close()
        link.close()
        fuzzer.close()
        stranger.close()
    assert link.counters.dropped > 0.03 * N_PACKETS                 # foreign source
    assert counters["received"] + link.counters.dropped == N_PACKETS
    assert counters["accepted"] + counters["rejected_total"] + counters["duplicate"] \
        + counters["stale"] == counters["received"]
    assert changed > 100 and responses > 100, (changed, responses, counters)


def test_random_udp_packets_into_the_adapter(ref):
    rng = random.Random(5)
    port = free_udp_port()
    fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fuzzer.bind(("127.0.0.1", 0))
    link = UdpTransport(fuzzer.getsockname(), bind=("127.0.0.1", port))
    adapter = ControllerAdapter(link, make_controller("fgds"), SinusoidTrajectory(),
                                clock=SimClock())
    template = None

    def structured(rng):
        packet = bytearray(template)
        packet[2] = (packet[2] & 0x03) | rng.randrange(64) << 2          # label
        start = 20 + 4 * rng.randrange(32)
        packet[start:start + 4] = rng.randbytes(4)
        return _fix_crcs(bytes(packet), [(0, 16), (20, 148)], ref)

    # A genuine response to copy the framing from.
    with open_session("udp", plant="fmu") as s:
        s.amplifier.start()
        s.adapter.open_cycle()
        s.amplifier.poll(timeout=1.0)
        template = s.adapter.transport.recv(1.0)
    samples = commands = 0
    fuzzer.setblocking(False)
    try:
        for i, packet in enumerate(random_packets(rng, N_PACKETS, (160,), structured)):
            if i % 50 == 0:
                adapter.open_cycle()                 # a request outstanding now and then
            fuzzer.sendto(packet, ("127.0.0.1", port))
            settle(adapter.poll, link.counters, i + 1)
            if adapter.poll():
                samples += 1
                # Only a packet with this board's framing and each CRC right -- or zero, as
                # real firmware sends them (EthernetIO.v) -- gets here.
                for start, end in ((0, 16), (20, 148)):
                    stored = int.from_bytes(packet[end:end + 4], "big")
                    assert stored in (0, ref.crc32(packet[start:end]))
                assert adapter.control().fresh
            try:
                while True:                          # what the adapter sent: its own requests
                    # (the generic decoder: the adapter adopts the bus generation it sees)
                    fw_packet.decode_request(fuzzer.recv(4096))
                    commands += 1
            except BlockingIOError:
                pass
        counters = adapter.counters_dict()["link"]
    finally:
        link.close()
        fuzzer.close()
    assert counters["received"] == N_PACKETS
    assert counters["rejected_total"] > 0.5 * N_PACKETS and samples > 0 and commands > 0
