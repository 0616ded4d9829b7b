"""Closed loop through the HIL link: lock-step against fgds_fmu.sim.simulate, FGDS vs CTM,
seeded link faults checked frame by frame, watchdog blackouts, and a short real-time run."""
import collections

import numpy as np
import pytest

from fgds_fmu.control import make_controller
from fgds_fmu.hil.adapter import ControllerAdapter
from fgds_fmu.hil.amplifier import EmulatedAmplifier
from fgds_fmu.hil.transport.faults import FaultInjector
from fgds_fmu.hil.loop import SimClock, run_lockstep
from fgds_fmu.hil.session import open_session
from fgds_fmu.hil.transport import CanTransport, Transport, UdpTransport
from fgds_fmu.model.plant import PlantParams, PSMPlant
from fgds_fmu.sim import simulate
from fgds_fmu.trajectory import SinusoidTrajectory

T = 1e-3
TRANSPORTS = ["virtual", "udp"]
FAULTS = "drop=0.05,dup=0.05,reorder=0.05,corrupt=0.05"


def counts(io):
    """One encoder count of each joint (rad, rad, m)."""
    return np.array([abs(a.bits_to_position.scale) for a in io.actuators])


#: Wider than dVRK's tracking tolerance: CTM's insertion error on this trajectory reaches
#: 0.054 m, beyond the 0.05 m at which the adapter (like dVRK) switches it off.
WIDE = {"tracking_tolerance": (1.0, 1.0, 0.1)}


@pytest.mark.parametrize("transport, plant, controller", [
    ("virtual", "python", "fgds"), ("udp", "python", "fgds"), ("virtual", "fmu", "fgds"),
    ("udp", "fmu", "ctm")])
def test_lockstep_tracks_like_the_python_loop(transport, plant, controller, io_config):
    duration = 3.0
    reference = simulate(make_controller(controller), PSMPlant(PlantParams()),
                         SinusoidTrajectory(), duration, T)
    with open_session(transport, controller=controller, plant=plant,
                      adapter_options=WIDE) as s:
        run = s.run(duration)
    hil = run.result
    assert len(hil.data) == len(reference.data)
    assert np.array_equal(hil.data["time"], reference.data["time"])
    # The HIL applies torque two periods after the Python loop does: power first, then the
    # enables once STATUS shows power, as a real host must (the firmware drops enables that
    # arrive before power). Past that start-up (1 s), quantised position, velocity and DAC
    # current make the two differ slightly: measured RMS differences 0.03-0.3 counts
    # (FGDS) and up to 2.2 counts (CTM, stiffer, still carrying the start-up on yaw).
    diff = (hil.joint("q") - reference.joint("q"))[reference.data["time"] >= 1.0]
    rms = np.sqrt(np.mean(diff ** 2, axis=0))
    limit = 3 if controller == "ctm" else 2
    assert (rms < limit * counts(io_config)).all(), rms / counts(io_config)
    assert hil.rms_tip_error() == pytest.approx(reference.rms_tip_error(), rel=0.01)
    assert run.adapter["missed"] == 0 and run.disables == [] and run.trips == []


def test_fgds_beats_ctm_through_the_hil():
    tip = {}
    for name in ("fgds", "ctm"):
        with open_session("virtual", controller=name, plant="fmu", adapter_options=WIDE) as s:
            tip[name] = s.run(3.0).result.rms_tip_error()
    assert (tip["fgds"] < tip["ctm"]).all(), tip
    assert np.linalg.norm(tip["ctm"]) > 2 * np.linalg.norm(tip["fgds"])
    # With dVRK's tolerance the adapter switches CTM off when its insertion error passes
    # 0.05 m; FGDS stays on (test above).
    with open_session("virtual", controller="ctm", plant="fmu") as s:
        run = s.run(3.0)
    (t_disable, reason), = run.disables
    assert reason.startswith("tracking error: joint 3") and 1.0 < t_disable < 2.0


# --- faults, checked against an oracle ------------------------------------------------

class Spy(Transport):
    """Pass-through that records what is sent; ``origin`` ties wire frames to the
    number of frames submitted before the fault injector at that moment."""

    def __init__(self, inner, origin=None):
        super().__init__()
        self.inner, self.origin, self.sent = inner, origin, []

    def send(self, frame):
        self.sent.append((frame, len(self.origin.sent)) if self.origin else frame)
        self.inner.send(frame)

    def _recv_internal(self, timeout):
        return self.inner.recv(timeout), True

    def _close(self):
        self.inner.close()


def _payload(frame):
    return frame.data if hasattr(frame, "data") else frame


def _flipped_bit(a, b):
    """The bit position where payloads a and b differ, if they differ in exactly one."""
    if len(a) != len(b):
        return None
    x = int.from_bytes(a, "big") ^ int.from_bytes(b, "big")
    if x.bit_count() != 1:
        return None
    return len(a) * 8 - x.bit_length()          # 0 = MSB of byte 0


def _stream(frame):
    if hasattr(frame, "arbitration_id"):
        return frame.arbitration_id
    if len(frame) == 160:
        return "response"
    if len(frame) == 50:
        return "block write"
    return "read" if (frame[5] >> 4) == 5 else "quadlet write"


def _detectable(frame, bit):
    """Does the receiver see this corruption? CAN: CRC-8 over everything. UDP: the CRCs
    leave out the control word and the 8 extra bytes (docs/dvrk_protocol.md): the host
    checks none of the extra bytes (the bus generation is adopted, as InitNodes does); the
    FPGA checks the reserved control flags but not the bus generation (Ethernet-only,
    NOFORWARD), and a flipped NOFORWARD bit makes the request address no board (ignored,
    see _ignored)."""
    if hasattr(frame, "arbitration_id"):
        return True
    byte, bit_in_byte = divmod(bit, 8)
    if len(frame) == 160:
        return byte < 152
    return byte != 1 and not _ignored(frame, bit)


def _ignored(frame, bit):
    """A request whose NOFORWARD flag (byte 0, LSB) flipped: no board takes it as its own."""
    return not hasattr(frame, "arbitration_id") and len(frame) != 160 and bit == 7


def _read_labels(requests):
    """Label of each block read the host sent, in order (UDP; one label counter serves
    every request, so reads are numbered by their own count)."""
    return [frame[4] >> 2 for frame in requests
            if not hasattr(frame, "arbitration_id") and (frame[5] >> 4) == 5]


def expected_counts(originals, wire, reads=None):
    """What a receiver must report for the frames ``wire`` delivered, given the frames
    ``originals`` submitted: the sequence rules applied to the true send order. A UDP
    response is numbered by the read it answers (``reads``: the labels of the host's
    reads in order; the one with its label nearest the previous answer's)."""
    index, per_stream, last_read = {}, collections.Counter(), 0
    for frame in originals:
        key = _stream(frame)
        if key == "response":
            tl = frame[2] >> 2
            last_read = min((i for i, label in enumerate(reads) if label == tl),
                            key=lambda i: abs(i - last_read))
            per_stream[key] = last_read
        index[id(frame)] = (key, per_stream[key])
        if key != "response":
            per_stream[key] += 1
    c, last = collections.Counter(), {}
    for frame, submitted in wire:
        if id(frame) not in index:                      # corrupted on the way
            candidates = originals[max(0, submitted - 16):submitted]
            original, bit = next((o, b) for o in reversed(candidates)
                                 if (b := _flipped_bit(_payload(o), _payload(frame))) is not None)
            c["corrupted"] += 1
            if _ignored(frame, bit):
                c["ignored"] += 1
                continue
            if _detectable(frame, bit):
                c["invalid"] += 1
                continue
            frame = original
        key, i = index[id(frame)]
        previous = last.get(key)
        if previous is None or i > previous:
            if previous is not None and i - previous > 1:
                c["lost"] += i - previous - 1
                c["gaps"] += 1
            last[key] = i
            c["new"] += 1
        elif i == previous:
            c["duplicate"] += 1
        else:
            c["stale"] += 1
    return c


def _pair(transport, channel):
    if transport == "virtual":
        return CanTransport("virtual", channel), CanTransport("virtual", channel)
    import socket

    from fgds_fmu.hil.transport.fpga_udp import FpgaUdpTransport, board_address
    address = board_address("127.0.0.1", 6)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((address, 0))
        port = probe.getsockname()[1]
    amp = FpgaUdpTransport([6], "127.0.0.1", port=port, broadcast=False, multicast=False)
    return UdpTransport((address, port)), amp


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_faults_every_bad_frame_rejected_every_gap_counted(transport, virtual_channel):
    clock = SimClock()
    host_base, amp_base = _pair(transport, virtual_channel)
    sides = {}
    for name, base, seed in (("to_amplifier", host_base, 11), ("to_adapter", amp_base, 12)):
        origin = Spy(None)
        wire = Spy(base, origin)
        injector = FaultInjector(wire, FAULTS, seed=seed, now=clock)
        origin.inner = injector
        sides[name] = (origin, wire, injector)
    trajectory = SinusoidTrajectory()
    # On UDP the emulator fills in the response CRCs (real firmware sends zeros), so that
    # the host sees corrupted data: the strict emulator link.
    amplifier = EmulatedAmplifier(sides["to_adapter"][0], plant="fmu", clock=clock,
                                  q0=trajectory.sample(0.0)[0],
                                  link_options={"crc": True} if transport == "udp" else None)
    adapter = ControllerAdapter(sides["to_amplifier"][0], make_controller("fgds"), trajectory,
                                clock=clock)
    try:
        run = run_lockstep(amplifier, adapter, 3.0, T, clock)
    finally:
        amplifier.close()
        for origin, _, _ in sides.values():
            origin.close()
    receivers = {"to_amplifier": (run.amplifier, amp_base), "to_adapter": (run.adapter, host_base)}
    for name, (origin, wire, injector) in sides.items():
        faults = injector.send_faults
        assert min(faults.dropped, faults.duplicated, faults.corrupted, faults.reordered) > 50
        counters, receiving_base = receivers[name]
        # Both links deliver in order: the receiver got the first `received` wire frames
        # (the last burst of the run is still in flight).
        received = receiving_base.counters.received
        want = expected_counts(origin.sent, wire.sent[:received],
                               _read_labels(sides["to_amplifier"][0].sent))
        got = counters["link"]
        # Every corrupt frame the protocol can see is rejected -- exactly.
        assert got["rejected_total"] == want["invalid"], name
        if transport == "udp" and name == "to_amplifier":
            # The FPGA executes every valid request as the firmware does, repeats and late
            # ones included (labels are echoed, never ranked); unaddressed ones are ignored.
            assert (got["duplicate"], got["stale"], got["lost"]) == (0, 0, 0)
            assert got["accepted"] == want["new"] + want["duplicate"] + want["stale"]
            assert amplifier.link.ignored["not_addressed"] == want["ignored"]
            continue
        # Every repeat or older frame is rejected; every frame skipped in a stream is
        # counted -- exactly.
        assert (got["duplicate"], got["stale"]) == (want["duplicate"], want["stale"]), name
        assert (got["lost"], got["gaps"]) == (want["lost"], want["gaps"]), name
        assert got["accepted"] + got.get("unexpected_label", 0) == want["new"], name
        # ... and against the injector's own counts: what it corrupted arrived corrupted
        # (a corrupt frame may also be duplicated; a few are held at the end of the run).
        assert faults.corrupted - 2 <= want["corrupted"] <= faults.corrupted + faults.duplicated
        # On UDP the FPGA answers a repeated request again: those answers repeat too.
        repeated = sides["to_amplifier"][2].send_faults.duplicated if transport == "udp" else 0
        assert got["duplicate"] <= faults.duplicated + repeated
        assert got["lost"] >= faults.dropped - 4
        if transport == "virtual":
            assert want["invalid"] == want["corrupted"]          # CRC-8 sees every flip
        else:
            assert want["corrupted"] - want["invalid"] <= 0.1 * want["corrupted"]
    # Tracking stays bounded: missed samples repeat commands, nothing disables.
    assert run.disables == [] and run.trips == []
    assert (run.result.rms_tip_error() < 0.01).all()


def test_fault_runs_are_reproducible():
    results = []
    for _ in range(2):
        with open_session("virtual", plant="fmu", faults=FAULTS, seed=5) as s:
            run = s.run(0.5)
        results.append((run.result.data.tobytes(), run.amplifier, run.adapter, run.faults))
    assert results[0] == results[1]


# --- blackouts ---------------------------------------------------------------------------

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_blackout_trips_the_watchdog_and_amplifiers_stay_off_until_re_enabled(transport):
    """Link blackouts of 60 ms (both directions) starting at different phases of the
    1 ms period; re-enable 100 ms after the link is back."""
    duration, settled = 2.2, 2.0
    with open_session(transport, plant="fmu") as s:
        clean = s.run(duration).result
    t = clean.data["time"]
    clean_error = np.abs(clean.joint("q") - clean.joint("q_ref"))[t >= settled].max(axis=0)
    for start in (0.3, 0.30025, 0.3005, 0.30075, 0.4119):
        re_enable_at = round((start + 0.060 + 0.100) / T)
        with open_session(transport, plant="fmu", faults=f"blackout={start}@0.060") as s:
            def hook(k, t, s=s, re_enable_at=re_enable_at):
                if k == re_enable_at:
                    s.adapter.re_enable()
            run = s.run(duration, hook=hook)
        (t_trip, kind, _), = run.trips
        # Measured from the blackout start: within the 30 ms watchdog plus one period.
        assert kind == "watchdog" and 0.029 - 1e-9 <= t_trip - start <= 0.030 + T + 1e-9
        r = run.result
        amp_on = r.data["amp_on"]
        off = (t > t_trip + 1e-9) & (t < re_enable_at * T - 1e-9)
        assert off.any() and (amp_on[off] == 0).all(), "amplifiers came back by themselves"
        assert run.adapter["disables"] == {"feedback lost": 1}
        assert run.adapter["re_enables"] == 1 and (r.data["adapter_state"][off] == 2).all()
        assert (amp_on[t > re_enable_at * T + 2 * T] == 7).all()
        # The joints fell while the amplifiers were off (yaw saturates on the way back);
        # 1.6 s after the re-enable the tracking is as good as without the blackout.
        error = np.abs(r.joint("q") - r.joint("q_ref"))
        assert (error[off].max(axis=0) > 2 * clean_error).any()
        assert (error[t >= settled].max(axis=0) < 1.5 * clean_error + 1e-3).all(), start


# --- real time ---------------------------------------------------------------------------

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_realtime_mode_runs(transport):
    """Functional only: timing on a shared machine is for tools/bench_hil.py."""
    with open_session(transport, mode="realtime", plant="fmu") as s:
        run = s.run(0.5)
    timing = run.timing
    assert timing["cycles"] > 0 and timing["clock_owner"] in ("amplifier", "adapter")
    assert set(timing["latency"]) >= {"p50_us", "p99_us", "max_us", "unanswered"}
    states = run.result.data["adapter_state"]
    assert (states == 1).any(), "the adapter never got the amplifiers enabled"
    assert run.summary()["mode"] == "realtime"


@pytest.mark.parametrize("idle", ["sleep", "spin"])
def test_drive_adapter_waits_for_answers_as_asked(idle, monkeypatch):
    """``response_wait``: "period" gives up on an answer within the period, "receive"
    waits up to the 20 ms receive timeout as the library's read does; either way no
    answer for 20 ms disables (feedback lost), sleeping or spinning. A bad choice is a
    ValueError."""
    import socket

    from fgds_fmu.hil.adapter import AdapterState
    from fgds_fmu.hil.loop import drive_adapter

    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # a board that never answers
    silent.bind(("127.0.0.1", 0))
    cycles = {}
    if idle == "spin":
        import select

        def blocking_wait(*args):
            raise AssertionError("a spinning adapter waited in select()")
        monkeypatch.setattr(select, "select", blocking_wait)
    try:
        for wait in ("period", "receive"):
            transport = UdpTransport(silent.getsockname())
            adapter = ControllerAdapter(transport, make_controller("fgds", period=1e-3),
                                        SinusoidTrajectory())
            try:
                with pytest.raises(ValueError, match="response_wait must be one of"):
                    drive_adapter(adapter, 1e-3, 0.01, response_wait="forever")
                with pytest.raises(ValueError, match="idle must be one of"):
                    drive_adapter(adapter, 1e-3, 0.01, idle="yield")
                stats = drive_adapter(adapter, 1e-3, 0.1, response_wait=wait, idle=idle)
            finally:
                transport.close()
            assert adapter.state is AdapterState.DISABLED
            assert adapter.reason.startswith("feedback lost")
            cycles[wait] = stats["cycles"]
            # every cycle's control() is timed: what the period holds besides the exchange
            assert stats["control"]["n"] == stats["cycles"] > 0
            assert 0 < stats["control"]["p50_us"] <= stats["control"]["max_us"]
    finally:
        silent.close()
    # 100 periods of 1 ms: "period" runs most of them, "receive" blocks 20 ms per read
    assert cycles["receive"] < cycles["period"]
