"""The adapter starts like the dVRK host library and runs each of its three protocols.

Start-up (ControllerAdapter.discover): every check it makes before power is refused with its
reason when the board answers otherwise. Protocols: sequential read-write runs anywhere;
the two broadcast protocols multicast to 224.0.0.100, so they run in a network namespace
of their own holding only loopback (``unshare -n``, root), where each must track exactly
as sequential read-write does (lock-step: the same samples, so the same joint trajectory).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.hil.wire import fw_packet as fw
from fgds_fmu.hil.adapter import AdapterStartError, ControllerAdapter
from fgds_fmu.hil.links.fpga import ETH_STATUS_V3, QLA1
from fgds_fmu.hil.session import open_session
from fgds_fmu.hil.transport import Transport
from fgds_fmu.trajectory import SinusoidTrajectory

GOOD = {4: QLA1, 7: 9, 12: ETH_STATUS_V3, 0: 0x46000000}   # STATUS: 4 channels, board 6


class Board(Transport):
    """Answers the adapter's quadlet reads from ``registers``, as a board would."""

    protocol = "eth"

    def __init__(self, registers: dict[int, int], generation: int = 3) -> None:
        super().__init__()
        self.registers, self.generation = registers, generation
        self.replies: list[bytes] = []
        self.requests: list[fw.FwRequest] = []

    def send(self, frame: bytes) -> None:
        req = fw.decode_request(frame)
        self.requests.append(req)
        if req.tcode == fw.QREAD and req.address in self.registers:
            self.replies.append(fw.encode_response(req, req.dest_node,
                                                   data=self.registers[req.address],
                                                   bus_generation=self.generation))

    def _recv_internal(self, timeout):
        return self.replies.pop(0) if self.replies else None, True

    def _close(self) -> None:
        pass


def adapter_on(board: Board) -> ControllerAdapter:
    return ControllerAdapter(board, make_controller("fgds"), SinusoidTrajectory())


def test_discovery_reads_what_scan_nodes_reads_and_adopts_the_generation():
    board = Board(GOOD)
    info = adapter_on(board).discover(timeout=0.01)
    assert [r.address for r in board.requests] == [4, 7, 12, 0]
    assert all(r.no_forward and r.dest_node == 6 for r in board.requests)
    assert info["firmware_version"] == 9 and info["bus_generation"] == 3


@pytest.mark.parametrize("register, value, message", [
    (4, 0x64524131, "is not a QLA1"),                      # dRA1
    (7, 8, "firmware Rev 8"),
    (12, 0x80000000, "is not an FPGA V3"),                 # FPGA V2
    (0, 0x47000000, "has ID 7"),
])
def test_discovery_refuses_another_board(register, value, message):
    with pytest.raises(AdapterStartError, match=message):
        adapter_on(Board({**GOOD, register: value})).discover(timeout=0.01)


def test_discovery_without_an_answer_names_the_read():
    with pytest.raises(AdapterStartError, match="no answer to the hardware version read"):
        adapter_on(Board({})).discover(timeout=0.005)


def test_ip_assignment_is_the_library_broadcast():
    board = Board(GOOD)
    adapter_on(board).discover(assign_ip="169.254.0.100", timeout=0.01, pump=lambda: None)
    first = board.requests[0]
    assert first.tcode == fw.QWRITE and first.dest_node == fw.BROADCAST_NODE
    assert first.address == 11 and first.data == 0x6400FEA9     # s_addr of 169.254.0.100


def test_sessions_discover_their_board():
    with open_session("udp", plant="fmu") as s:
        s.run(0.05)
        assert s.adapter.discovered["hardware_version"] == QLA1


_IN_NAMESPACE = """
import json, sys
from fgds_fmu.hil.session import open_session
out = {}
for protocol in ("srw", "srbw", "bqrw"):
    with open_session("udp", plant="fmu", protocol=protocol) as s:
        run = s.run(1.0)
    out[protocol] = {"q": run.result.data["q[1]"].tolist() + run.result.data["q[3]"].tolist(),
                     "disables": run.disables, "fresh": run.adapter["fresh"],
                     "seen": dict(s.amplifier.link.seen)}
json.dump(out, sys.stdout)
"""


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("unshare"),
                    reason="the broadcast protocols multicast: they run in a private network "
                           "namespace (root, unshare)")
def test_the_three_protocols_track_alike_in_a_loopback_namespace():
    setup = ("ip link set lo up && ip link set lo multicast on && "
             "ip route add 224.0.0.0/4 dev lo && exec \"$@\"")
    done = subprocess.run(["unshare", "-n", "sh", "-c", setup, "sh", sys.executable, "-c",
                           _IN_NAMESPACE], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout)
    for protocol, r in out.items():
        assert r["disables"] == [] and r["fresh"] >= 999, protocol
    # The same samples reach the controller in every protocol.
    np.testing.assert_allclose(out["srbw"]["q"], out["srw"]["q"], atol=1e-12)
    np.testing.assert_allclose(out["bqrw"]["q"], out["srw"]["q"], atol=1e-12)
    # ... by the protocol's own exchanges: broadcast writes, and queries instead of reads.
    assert out["srw"]["seen"].get("bwrite", 0) > 900 and "qwrite" in out["bqrw"]["seen"]
    assert out["bqrw"]["seen"].get("bread", 0) <= 4 < out["bqrw"]["seen"]["qwrite"]
