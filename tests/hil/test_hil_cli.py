"""The hil, amp and adapter subcommands: registration, output, errors, and amplifier and
adapter in two processes on UDP loopback."""
import argparse
import json
import socket
import subprocess
import time
import sys
from pathlib import Path

import pytest

from fgds_fmu.hil.cli import ADAPTER_TIMER_SLACK_NS, add_commands, main, set_timer_slack
from fgds_fmu.hil.session import FPGA_PORT, amplifier_bind


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_add_commands_registers_three_subcommands():
    parser = argparse.ArgumentParser(prog="fgds")
    add_commands(parser.add_subparsers(dest="command", required=True))
    for command in ("hil", "amp", "adapter"):
        args = parser.parse_args([command, "--transport", "udp"])
        assert callable(args.func) and args.transport == "udp"
    args = parser.parse_args(["hil"])
    assert (args.mode, args.rate, args.controller, args.duration, args.plant, args.seed) == \
        ("lockstep", 1000.0, "fgds", 10.0, "python", 0)
    with pytest.raises(SystemExit):
        parser.parse_args(["hil", "--rate", "-5"])


def test_hil_json_summary(capsys):
    code, out, _ = run_cli(capsys, "hil", "--duration", "0.3", "--plant", "fmu", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["cycles"] == 300 and summary["protocol"] == "can"
    assert len(summary["rms_joint_error"]) == 3 and len(summary["rms_tip_error_m"]) == 3
    assert summary["adapter"]["fresh"] == 300 and summary["amplifier"]["link"]["rejected_total"] == 0
    assert "timing" not in summary and "faults" not in summary


def test_hil_faults_on_udp_are_counted_on_both_sides(capsys):
    code, out, _ = run_cli(capsys, "hil", "--transport", "udp", "--duration", "0.5", "--plant",
                           "fmu", "--faults", "drop=0.05,corrupt=0.05", "--seed", "3", "--json")
    s = json.loads(out)
    assert code == 0 and s["protocol"] == "eth"
    assert s["faults"]["to_amplifier"]["corrupted"] > 0 and s["faults"]["to_adapter"]["dropped"] > 0
    assert s["amplifier"]["link"]["rejected_total"] > 0 and s["adapter"]["link"]["lost"] > 0


def test_a_run_that_failed_at_its_job_exits_1(capsys):
    """A disabled loop or a link that carried nothing is a failure, said on one line."""
    code, out, err = run_cli(capsys, "hil", "--controller", "ctm", "--duration", "2")
    assert code == 1 and "RMS tip error" in out
    assert err.strip().startswith("fgds hil: error: the adapter disabled the loop at 1.43")
    code, _, err = run_cli(capsys, "hil", "--faults", "corrupt=1", "--duration", "0.3")
    assert code == 1 and "disabled the loop" in err
    # The CTM figures of the README need dVRK's tolerance widened: then it runs through.
    code, _, _ = run_cli(capsys, "hil", "--controller", "ctm", "--duration", "2",
                         "--tracking-tolerance", "1,1,0.1")
    assert code == 0


def test_hil_text_output_and_log(capsys, tmp_path):
    log = tmp_path / "run.log"
    code, out, _ = run_cli(capsys, "hil", "--duration", "0.1", "--plant", "fmu", "--log",
                           str(log))
    assert code == 0 and "RMS tip error" in out and "adapter: accepted" in out
    lines = log.read_text().splitlines()
    # 100 periods x (8 feedback frames in, 3 commands out) + the power-up frame.
    assert len(lines) >= 100 * 11 and lines[0].startswith("(") and "#" in lines[0]


def test_hil_realtime_prints_timing(capsys):
    code, out, _ = run_cli(capsys, "hil", "--mode", "realtime", "--duration", "0.3",
                           "--plant", "fmu")
    assert code == 0 and "timing: overruns" in out and "command-to-feedback" in out


@pytest.mark.parametrize("argv, message, exit_code", [
    (["hil", "--faults", "drop=2"], "drop must be a probability", 2),
    (["hil", "--transport", "nosuch", "--channel", "x"], "cannot open python-can interface", 1),
    (["hil", "--transport", "socketcan"], "--channel is required", 2),
    (["hil", "--transport", "udp", "--log", "x.log"], "needs a CAN transport", 2),
    (["adapter", "--transport", "udp"], "--peer HOST:PORT (or --ip of the controller box) is required", 2),
    (["adapter", "--assign-ip"], "--assign-ip needs --ip", 2),
    (["adapter", "--transport", "udp", "--peer", "localhost"], "is not HOST:PORT", 2),
    # refused before anything is sent (an impossible CPU: the test process keeps its own)
    (["adapter", "--ip", "127.0.0.1", "--cpu", "100000"], "--cpu 100000: affinity refused", 1),
])
def test_bad_input_gives_one_line_errors(capsys, argv, message, exit_code):
    """Bad arguments exit 2 (argparse's convention), failures of the run exit 1."""
    code, out, err = run_cli(capsys, *argv)
    assert code == exit_code and out == ""
    assert err.count("\n") == 1 and err.startswith(f"fgds {argv[0]}: error: ") and message in err


@pytest.mark.parametrize("argv, message", [
    (["amp", "--ip", "localhost"], "not an IPv4 address"),
    (["amp", "--port", "99999"], "port must be 0..65535"),
    (["amp", "--rt-priority", "0"], "must be 1..99"),
    (["adapter", "--rt-priority", "100"], "must be 1..99"),
    (["adapter", "--cpu", "one"], "expected CPU numbers like 0 or 0,1"),
    (["adapter", "--cpu", "-1"], "expected CPU numbers >= 0"),
    (["adapter", "--timer-slack-ns", "0"], "timer slack must be 1..1000000000"),
    (["adapter", "--timer-slack-ns", "5us"], "not a number of nanoseconds"),
    (["adapter", "--idle", "busy"], "invalid choice: 'busy'"),
])
def test_bad_values_are_argparse_errors(capsys, argv, message):
    with pytest.raises(SystemExit) as done:
        main(argv)
    err = capsys.readouterr().err
    assert done.value.code == 2 and message in err


def test_command_functions_raise_value_error():
    parser = argparse.ArgumentParser(prog="fgds")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["hil", "--faults", "jitter=1"])
    with pytest.raises(ValueError, match="unknown fault spec key 'jitter'"):
        args.func(args)


def test_amplifier_default_bind_prefers_the_fpga_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        try:
            squatter.bind(("127.0.0.1", FPGA_PORT))
        except OSError:
            pass                                      # someone else holds it: same case
        assert amplifier_bind(None) == ("127.0.0.1", 0)
    assert amplifier_bind("127.0.0.1:5000") == ("127.0.0.1", 5000)


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


SLACK = Path("/proc/self/timerslack_ns")     # Linux 4.6 and later


@pytest.fixture
def timer_slack():
    """This process's timer slack (ns) as read from /proc, restored after the test."""
    if not SLACK.exists():
        pytest.skip("no /proc/self/timerslack_ns (not Linux)")
    before = int(SLACK.read_text())
    yield lambda: int(SLACK.read_text())
    set_timer_slack(before)


def test_set_timer_slack_sets_the_process_timer_slack(timer_slack):
    assert set_timer_slack(1234) and timer_slack() == 1234
    assert set_timer_slack(50_000) and timer_slack() == 50_000
    with pytest.raises(ValueError, match="must be 1..1000000000"):
        set_timer_slack(0)
    assert timer_slack() == 50_000


@pytest.mark.parametrize("idle", ["sleep", "spin"])
def test_amp_and_adapter_in_two_processes_over_udp(capsys, timer_slack, idle):
    amp_port, host_port = _free_port(), _free_port()
    set_timer_slack(50_000)                      # the kernel's default, as a new process has
    amp = subprocess.Popen(
        [sys.executable, "-m", "fgds_fmu.hil.cli", "amp", "--transport", "udp", "--port",
         str(amp_port), "--no-broadcast", "--plant", "fmu", "--rate", "500",
         "--duration", "3.0", "--hold", "--json"], stdout=subprocess.PIPE, text=True)
    try:
        banner = amp.stdout.readline()
        # Firmware Rev 9 addressing: board 6 answers at 127.0.0.1 + 6.
        assert banner.startswith("fgds amp: emulated FPGA/QLA boards 6")
        assert f"board 6 127.0.0.7:{amp_port}" in banner
        time.sleep(0.5)  # the amps are off: without --hold the arm would be falling by now
        code, out, _ = run_cli(capsys, "adapter", "--transport", "udp", "--bind",
                               f"127.0.0.1:{host_port}", "--peer", f"127.0.0.7:{amp_port}",
                               "--rate", "500", "--duration", "1.0", "--json", "--idle", idle)
        rest, _ = amp.communicate(timeout=30)
    finally:
        amp.kill()
    adapter = json.loads(out)
    assert adapter["adapter"]["fresh"] > 100, adapter["reason"]
    assert timer_slack() == ADAPTER_TIMER_SLACK_NS   # the adapter's wake-ups on time
    # Switched off at the end (exit 0); on a loaded machine a stall may have cut the
    # feedback first, and the adapter says so with exit 1.
    assert adapter["state"] == "disabled"
    assert (code, adapter["reason"]) == (0, "power off") or \
        (code == 1 and adapter["reason"].startswith("feedback lost"))
    # --hold kept the arm where the trajectory starts, so the adapter tracks from the start
    # (~2.6 mrad RMS here). After a load-induced disable the held joints stop while the
    # reference moves on, so the bound applies to a run that went to its end.
    if code == 0:
        assert max(adapter["rms_joint_error_measured"]) < 0.02
    assert adapter["timing"]["latency"]["n"] > 0
    amplifier = json.loads(rest)["amplifier"]
    assert amp.returncode == 0 and amplifier["link"]["accepted"] > 0
    assert amplifier["samples_sent"] >= adapter["adapter"]["fresh"]


def test_the_emulator_summary_names_each_trip():
    from fgds_fmu.hil.cli import _trips_line

    trips = [(0.03, "watchdog", 7, 0), (1.5, "safety", 6, 2)]
    assert _trips_line(trips) == ("trips (2): watchdog board 7 at 0.030 s, "
                                  "safety board 6 axis 2 at 1.500 s")
    many = [(0.1 * i, "watchdog", 6, 0) for i in range(10)]
    assert _trips_line(many, shown=2) == ("trips (10): watchdog board 6 at 0.000 s, "
                                          "watchdog board 6 at 0.100 s and 8 more")


def test_the_adapter_text_summary_says_how_the_periods_were_spent():
    from fgds_fmu.hil.cli import _adapter_timing_line

    control = {"n": 10, "p50_us": 84.6, "p99_us": 171.2, "max_us": 300.0}
    udp = {"control": control, "latency": {"p50_us": 198.4, "p99_us": 360.0},
           "schedule": {"overruns": 3, "overrun_percent": 0.5312,
                        "wake_lateness": {"p50_us": 41.2}}}
    assert _adapter_timing_line(udp) == (
        "timing: overruns 3 (0.53 %), wake-up p50 41 us, control p50 85 us p99 171 us, "
        "exchange p50 198 us p99 360 us")
    # CAN: the amplifier keeps the schedule; no exchange is timed by the adapter
    assert _adapter_timing_line({"control": control, "latency": None}) == \
        "timing: control p50 85 us p99 171 us"


def test_the_adapter_wait_choices_are_the_loops():
    """The CLI names its choices without importing the loop (numpy) for --help; they must
    be the loop's own."""
    from fgds_fmu.hil.loop import IDLE_MODES, RESPONSE_WAITS

    parser = argparse.ArgumentParser(prog="fgds")
    add_commands(parser.add_subparsers(dest="command", required=True))
    adapter = parser._subparsers._group_actions[0].choices["adapter"]
    choices = {a.dest: tuple(a.choices) for a in adapter._actions if a.choices}
    assert choices["idle"] == IDLE_MODES and choices["response_wait"] == RESPONSE_WAITS
