"""The emulated boards against traffic of the real dVRK host library, without the library.

tests/data/dvrk_host holds what ``tools/dvrk_host_check.sh`` captured while the unmodified
tools of jhu-cisst/mechatronics-software (qlacommand, qladisp, dvrktest, enctest) and the
project's own amp1394_check drove ``fgds amp``: every datagram both ways (``<tool>.jsonl``)
and what each tool printed (``<tool>.txt``). Here every captured request is fed, in order
and with the captured timing, into a fresh emulator, which must accept all of them and
answer exactly those that were answered then, with the same kind of answer; the replies'
headers and every identification register must be identical byte for byte (real-time data
follow the plant and the clock, so only their structure is compared). And every captured
response must decode on the host side -- the adapter's decoder -- to what the tool printed.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from hil_wire_double import QueueWire

from fgds_fmu.hil.wire import fw_packet as fw
from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.cli import default_box_config
from fgds_fmu.hil.wire.eth_codec import QlaEthCodec
from fgds_fmu.hil.links.fpga import ETH_STATUS_V3, QLA1
from fgds_fmu.hil.transport.fpga_udp import Datagram
from fgds_fmu.hil.loop import SimClock
from fgds_fmu.hil.transport.capture import read_capture

DATA = Path(__file__).resolve().parents[1] / "data" / "dvrk_host"
TOOLS = ("qlacommand", "qladisp", "dvrktest", "enctest", "amp1394_check")
#: board registers whose value does not depend on the plant or the clock
ID_REGISTERS = {4: "HARDWARE_VERSION", 7: "FIRMWARE_VERSION", 11: "IP_ADDR", 12: "ETH_STATUS",
                15: "GIT_DESC", 3: "WATCHDOG"}


def exchanges(tool: str):
    """(request, via, [responses]) in capture order."""
    out = []
    for packet in read_capture(DATA / f"{tool}.jsonl"):
        if packet.direction == "rx":
            out.append((packet.t, packet.payload, packet.via, []))
        elif out:
            out[-1][3].append(packet.payload)
    return out


def replay(tool: str):
    clock, transport = SimClock(), QueueWire()
    amp = EmulatedAmplifier(transport, io_config=default_box_config(), clock=clock,
                            brakes=(True, True, True))
    amp.start()
    results = []
    for t, request, via, captured in exchanges(tool):
        clock.t = t
        datagram = Datagram(request)
        datagram.via = via
        transport.queue.append(datagram)
        transport.sent.clear()
        amp.poll()
        results.append((request, captured, list(transport.sent)))
    amp.close()
    return amp, results


@pytest.mark.parametrize("tool", TOOLS)
def test_every_captured_request_is_accepted_and_answered_alike(tool):
    amp, results = replay(tool)
    link = amp.link_counters()
    assert link["rejected_total"] == 0 and link["received"] == len(results) > 0
    for request, captured, now in results:
        req = fw.decode_request(request)
        assert len(now) == len(captured), (tool, req)
        for old, new in zip(captured, now):
            a, b = fw.decode_response(old), fw.decode_response(new)
            # Header: label, kind, source node and length, as the library checks them.
            assert (a.tl, a.tcode, a.src_node, a.rcode) == (b.tl, b.tcode, b.src_node, b.rcode)
            assert old[:16] == new[:16] and len(old) == len(new)
            if a.tcode == fw.QRESPONSE and (req.address >> 4) & 0xFFF == 0 \
                    and req.address & 0xF in ID_REGISTERS:
                assert a.data == b.data, (tool, ID_REGISTERS[req.address & 0xF])


@pytest.mark.parametrize("tool", TOOLS)
def test_captured_responses_decode_on_the_host_side(tool):
    """The adapter's decoder takes every response the emulator sent the real library --
    zero CRCs as the firmware sends them -- and each real-time block is its board's."""
    blocks = 0
    for _, request, _, captured in exchanges(tool):
        req = fw.decode_request(request)
        for packet in captured:
            r = fw.decode_response(packet)
            assert packet[16:20] == b"\0\0\0\0"                  # header CRC 0, as the FPGA
            if r.tcode == fw.BRESPONSE and (req.address & 0xFFFF) == 0 and r.block \
                    and len(r.block) == 128:
                QlaEthCodec(r.src_node).unpack_realtime_read(r.block)
                blocks += 1
    if tool in ("qladisp", "amp1394_check"):
        assert blocks > 100


def _register_answers(tool: str, offset: int) -> dict[int, int]:
    """Board ID -> value of the quadlet reads of board register ``offset``."""
    answers = {}
    for _, request, _, captured in exchanges(tool):
        req = fw.decode_request(request)
        if req.tcode == fw.QREAD and req.address & 0xFFFF == offset and captured:
            r = fw.decode_response(captured[0])
            answers[r.src_node] = r.data
    return answers


@pytest.mark.parametrize("tool", ("qlacommand", "enctest"))
def test_what_the_library_printed_is_what_the_boards_answered(tool):
    text = (DATA / f"{tool}.txt").read_text()
    found = re.findall(r"Node (\d+), BoardId = (\d+), FPGA_V(\d), Hardware = (\w+), "
                       r"Firmware Version = (\d+)", text)
    assert [(int(n), int(b)) for n, b, *_ in found] == [(6, 6), (7, 7)]
    hardware, firmware = _register_answers(tool, 4), _register_answers(tool, 7)
    eth = _register_answers(tool, 12)
    for _node, board, fpga, hw, fwv in found:
        board = int(board)
        assert hardware[board] == QLA1 and hw == QLA1.to_bytes(4, "big").decode()
        assert firmware[board] == int(fwv) == 9
        assert eth[board] == ETH_STATUS_V3 and fpga == "3"


def test_the_tools_found_both_boards():
    assert "Sensor Feedback for Boards 6, 7" in (DATA / "qladisp.txt").read_text()
    assert "PSM1, QLA1, boards 6, 7" in (DATA / "dvrktest.txt").read_text()
    check = (DATA / "amp1394_check.txt").read_text()
    assert "PASS scan nodes: 2 boards found" in check
    for protocol in ("sequential-read-write", "sequential-read-broadcast-write",
                     "broadcast-query-read-write"):
        assert re.search(rf"PASS protocol {protocol}: \d+ cycles, read failures 0, write "
                         rf"failures 0, amps on yes", check), protocol
    assert "PASS watchdog" in check and "PASS broadcast power off" in check


def test_ip_assignment_as_the_firmware_does():
    """InitNodes broadcasts the host's IP; Rev 9 boards add their ID to the last byte."""
    amp, results = replay("qlacommand")
    ip = amp.link.boards
    assert {b: r.ip for b, r in ip.items()} == {6: 0x0700007F, 7: 0x0800007F}  # 127.0.0.7/8
    first = fw.decode_request(results[0][0])
    assert first.tcode == fw.QWRITE and first.dest_node == fw.BROADCAST_NODE
    assert first.address == 11 and first.data == 0x0100007F                  # 127.0.0.1
