"""Details where the emulated boards follow the firmware (jhu-cisst/mechatronics-firmware
``FPGA1394_QLA/Verilog``) rather than what would be convenient. One test per rule."""
from __future__ import annotations

import pytest
from hil_wire_double import QueueWire

from fgds_fmu.hil.wire import fw_packet as fw
from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.cli import default_box_config
from fgds_fmu.hil.wire.eth_codec import QlaEthCodec
from fgds_fmu.hil.links.eth_links import EthHostLink
from fgds_fmu.hil.transport.fpga_udp import Datagram
from fgds_fmu.hil.wire.fw_packet import ToSubnet
from fgds_fmu.hil.links.base import AxisRequest, BoardRequest
from fgds_fmu.hil.loop import SimClock

POWER_ON = 0x000C0000            # STATUS / BOARD_CONTROL: power mask + value
ENABLE = (1 << 29) | (1 << 28)   # DAC quadlet: enable mask + value


@pytest.fixture
def box():
    clock, wire = SimClock(), QueueWire()
    amp = EmulatedAmplifier(wire, io_config=default_box_config(), clock=clock, plant="fmu")
    amp.start()

    def send(packet: bytes, via=6, t=None):
        if t is not None:
            clock.t = t
        d = Datagram(packet)
        d.via = via
        wire.queue.append(d)
        wire.sent.clear()
        amp.poll()
        return list(wire.sent)
    yield amp, send, clock
    amp.close()


def rt_write(board: int, dac: list[int], control: int, node=None) -> bytes:
    block = QlaEthCodec(board).pack_write_block(dac, control)
    return fw.encode_block_write(board if node is None else node, 1, 0, block, no_forward=True)


def test_enables_in_the_power_on_write_are_dropped(box):
    """The control quadlet is written after the DAC quadlets: the enables find no power."""
    amp, send, _ = box
    send(rt_write(6, [ENABLE | 1 << 31 | 0x8000] * 4, POWER_ON))
    assert amp.board_state(6).power and not any(amp.board_state(6).enable_request)
    assert amp.counters.refused["enable_without_power"] == 4
    send(rt_write(6, [ENABLE | 1 << 31 | 0x8000] * 4, 0))
    assert all(amp.board_state(6).enable_request)


def test_a_board_without_a_block_in_a_broadcast_write_is_not_refreshed(box):
    amp, send, _ = box
    send(rt_write(6, [0] * 4, POWER_ON, node=fw.BROADCAST_NODE), via="multicast", t=0.010)
    # Board 6 was written at 10 ms; board 7 was not and times out 30 ms after power-up.
    send(fw.encode_quadlet_read(6, 2, 0, no_forward=True), t=0.035)
    assert not amp.board_state(6).watchdog_timeout and amp.board_state(7).watchdog_timeout


def test_a_broadcast_query_involves_only_the_boards_in_its_mask(box):
    amp, send, _ = box
    query = fw.encode_quadlet_write(fw.BROADCAST_NODE, 3, 0x1800, 5 << 16 | 1 << 7,
                                    no_forward=True)
    assert send(query, via="multicast") == []       # the hub (6) is not in the mask
    assert amp.link.ignored["query_not_in_mask"] == 1
    query = fw.encode_quadlet_write(fw.BROADCAST_NODE, 4, 0x1800, 6 << 16 | 1 << 6 | 1 << 7,
                                    no_forward=True)
    reply, = send(query, via="multicast")
    r = fw.decode_response(reply)
    assert (r.tl, r.tcode, r.src_node) == (4, fw.BRESPONSE, 6)
    assert reply[8:12] == (0x1000).to_bytes(4, "big")    # Write_Reply_Addr of bcResp
    assert len(r.block) == 4 * (2 * 33 + 1)             # two boards' blocks + timing
    assert [r.block[i] for i in (0, 132)] == [33, 33] and r.block[1] == 6   # size, seq


def test_a_quadlet_read_of_status_does_not_restart_the_timestamp(box):
    amp, send, _ = box
    block_read = fw.encode_block_read(6, 1, 0, 128, no_forward=True)
    send(block_read, t=0.001)
    send(fw.encode_quadlet_read(6, 2, 0, no_forward=True), t=0.002)
    reply, = send(block_read, t=0.003)
    ticks = int.from_bytes(fw.decode_response(reply).block[:4], "big")
    assert ticks + 1 == pytest.approx(0.002 * 49.152e6, abs=2)    # since the read at 1 ms


def test_any_enable_attempt_clears_the_watchdog_latch(box):
    amp, send, clock = box
    clock.t = 0.040
    amp.tick()
    assert amp.board_state(6).watchdog_timeout                   # 30 ms after power-up
    send(fw.encode_quadlet_write(6, 5, 0x0011, ENABLE, no_forward=True))   # no power yet
    assert not amp.board_state(6).watchdog_timeout and not amp.board_state(6).power


def test_motor_status_reports_current_control_not_the_clamp(box):
    amp, send, _ = box
    send(fw.encode_quadlet_write(6, 1, 0, POWER_ON, no_forward=True))
    send(rt_write(6, [ENABLE | 1 << 31 | 0xFFF0] * 4, 0))        # far beyond 1.34 A
    reply, = send(fw.encode_block_read(6, 2, 0, 128, no_forward=True))
    mstat = int.from_bytes(fw.decode_response(reply).block[112:116], "big")
    assert mstat >> 20 & 1 and not mstat >> 19 & 1 and amp.counters.clamped[1] == 1


def test_motor_config_has_its_power_up_value_and_read_only_capability_bits(box):
    amp, send, _ = box
    read = fw.encode_quadlet_read(6, 1, 0x001B, no_forward=True)
    assert fw.decode_response(send(read)[0]).data == 120 << 16 | 0x0418
    send(fw.encode_quadlet_write(6, 2, 0x001B, 0xFF123456, no_forward=True))
    assert fw.decode_response(send(read)[0]).data == 0x00123456


def test_host_ip_assignment_goes_to_the_subnet_broadcast_and_sequences_skip_zero():
    link = EthHostLink(6, (1, 2, 3), protocol="bqrw")
    assert type(link.ip_assignment("169.254.0.100")) is ToSubnet
    assert fw.subnet_broadcast("169.254.0.106") == "169.254.255.255"
    link._sequence = 0xFFFF
    link.open_cycle()
    assert link._sequence == 1


def test_requests_of_another_generation_are_dropped_only_through_the_bridge():
    from fgds_fmu.hil.links.fpga import FpgaLink
    bridge = FpgaLink([6, 7], firmware_version=8, bus_generation=2)
    stale = fw.encode_quadlet_read(0, 1, 4, no_forward=False, bus_generation=1)
    assert bridge.accept(Datagram(stale)) is None and bridge.ignored["bus_generation"] == 1
    current = fw.encode_quadlet_read(0, 1, 4, no_forward=False, bus_generation=2)
    assert bridge.accept(Datagram(current))
    ethernet = FpgaLink([6, 7])
    assert ethernet.accept(Datagram(fw.encode_quadlet_read(6, 1, 4, no_forward=True,
                                                           bus_generation=9)))


def test_host_link_writes_power_and_enables_as_asked():
    link = EthHostLink(6, (1, 2, 3))
    write = link.command_frames(BoardRequest(power=True), [AxisRequest(1, 0x8000, True)])[-1]
    req = fw.decode_request(write)
    dac1, control = int.from_bytes(req.block[4:8], "big"), int.from_bytes(req.block[20:24], "big")
    assert dac1 & ENABLE == ENABLE and control & POWER_ON == POWER_ON


def test_digital_inputs_read_open_switches(box):
    """Active-low inputs (sawRobotIO1394 mtsDigitalInput1394): no clutch pressed, no adapter
    or tool on board 7 (bits 10 and 7), no home or limit switch."""
    amp, send, _ = box
    for board in (6, 7):
        reply, = send(fw.encode_quadlet_read(board, 1, 10, no_forward=True), via=board)
        assert fw.decode_response(reply).data & 0xFFF == 0xFFF
