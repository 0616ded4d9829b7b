#!/usr/bin/env bash
# Run the real dVRK console against the emulated controller box and say how far the PSM gets.
#
#   tools/dvrk_console_check.sh CONSOLE_BIN CONSOLE_SHARE [OUT_DIR]
#
# CONSOLE_BIN is the folder holding an already-built sawIntuitiveResearchKitSystem
# (jhu-dvrk/sawIntuitiveResearchKit, plain CMake build, no ROS), CONSOLE_SHARE its share/
# configuration folder (kinematic/PSM.json, pid/sawControllersPID-PSM.json). Nothing is
# built here. The console is driven by the project's headless driver component,
# tools/dvrk_console/fgds_dvrk_driver.cpp, built beforehand as a shared library (its header
# says how) and loaded into the unmodified console with its -m option: it asks the console
# to power on and home, and prints every message, arm state and period statistic.
#
# Inside a new network namespace that holds nothing but loopback (the dVRK host library
# broadcasts and multicasts: nothing may leave this machine) the script starts
# `fgds amp --transport udp` (boards 6 and 7 of a Classic PSM) with a capture, then the
# console in text mode (-t) on udp:127.0.0.1 with a PSM1 whose IO file is the one the
# emulator runs on (the project's interfaces/sawRobotIO1394-PSM1-fgds.json unless
# IO_CONFIG names another, e.g. a real sawRobotIO1394-PSM1-28007.json), for RUN_SECONDS
# (default 40), then quits it ('q'), stops the emulator and prints: the arm states reached
# with their times, every error and warning of the console, the console's IO and arm
# period statistics, and from the capture the host's I/O cycle (period, jitter), the
# answer latency and every request left unanswered (tools/dvrk_console/capture_report.py).
# OUT_DIR (default: a new temporary folder, kept) receives the configuration files written,
# the console's and the emulator's output, the console's cisstLog.txt and the capture.
#
# Environment: DRIVER (default CONSOLE_BIN/../lib/libfgds_dvrk_driver.so), CONSOLE_LIB
# (libraries, default CONSOLE_BIN/../lib), IO_CONFIG, RUN_SECONDS, HOME_AFTER (s after the
# console's start when home is asked, default 3), PERIOD (the console's IO and arm period
# in s; default: the console's own, 1.5 kHz), CAPTURE (0: no capture, which costs the
# emulator time per datagram; default 1), CONSOLE_RT_PRIORITY (run the console under
# SCHED_FIFO at this priority, 1-49, below the emulator's 50, as a dVRK host may run its
# IO thread on a busy machine; default: normal scheduling), FGDS (default .venv/bin/fgds), MOVE_AFTER (s after
# HOMED when the driver sends a move_jp; default: no move) and MOVE (its offsets of the
# first joints, rad or m, comma-separated; default 0.2,0.1,0.02), MOVE_TOLERANCE (largest
# distance of those joints to the goal at the end that passes, rad or m; default 0.01: far
# inside the console's own limit, p_measured_setpoint_tolerance of its PID configuration,
# 0.5 rad / 0.5 rad / 0.05 m for joints 1-3, beyond which the console itself faults).
# Needs root (unshare -n), ip, timeout. The console's clean shutdown may crash (exit 139,
# in mtsTask::CleanupInternal): its exit status is printed, not judged.
# Exit status: 0 if PSM1 reached HOMED and was still HOMED (no fault) at the end, and, with
# MOVE_AFTER, ended within MOVE_TOLERANCE of the move's goal; 1 if not; 2 on a usage error
# or a missing prerequisite.
set -euo pipefail

die() { echo "$0: error: $*" >&2; exit 2; }
if [ $# -lt 2 ] || [ $# -gt 3 ]; then
    echo "usage: $0 CONSOLE_BIN CONSOLE_SHARE [OUT_DIR]" >&2
    exit 2
fi
[ -d "$1" ] || die "no console folder $1"
[ -d "$2" ] || die "no console share folder $2"
bin_dir=$(cd "$1" && pwd)
share_dir=$(cd "$2" && pwd)
here=$(cd "$(dirname "$0")/.." && pwd)
fgds=${FGDS:-$here/.venv/bin/fgds}
python=$(dirname "$fgds")/python
lib_dir=${CONSOLE_LIB:-$bin_dir/../lib}
driver=${DRIVER:-$lib_dir/libfgds_dvrk_driver.so}
io_config=${IO_CONFIG:-$here/interfaces/sawRobotIO1394-PSM1-fgds.json}
run_seconds=${RUN_SECONDS:-40}
home_after=${HOME_AFTER:-3}
move_tolerance=${MOVE_TOLERANCE:-0.01}
if [ -n "${MOVE_AFTER:-}" ]; then
    export FGDS_DRIVER_MOVE_AFTER=$MOVE_AFTER
    [ -n "${MOVE:-}" ] && export FGDS_DRIVER_MOVE=$MOVE
fi
period=${PERIOD:-}
capture=${CAPTURE:-1}
console_rt=${CONSOLE_RT_PRIORITY:-}
case $console_rt in
    '') ;;
    *[!0-9]*) die "CONSOLE_RT_PRIORITY must be a whole number from 1 to 49" ;;
    *) [ "$console_rt" -ge 1 ] && [ "$console_rt" -le 49 ] \
           || die "CONSOLE_RT_PRIORITY must be a whole number from 1 to 49 (the emulator runs at 50)" ;;
esac
console=$bin_dir/sawIntuitiveResearchKitSystem

[ "$(id -u)" = 0 ] || die "needs root (unshare -n)"
for need in unshare ip timeout ${console_rt:+chrt}; do
    command -v "$need" > /dev/null || die "$need is not installed"
done
[ -x "$fgds" ] || die "no fgds at $fgds (run tools/setup.sh or set FGDS)"
[ -x "$python" ] || die "no python beside fgds ($python)"
[ -x "$console" ] || die "no sawIntuitiveResearchKitSystem in $bin_dir"
[ -d "$lib_dir" ] || die "no library folder $lib_dir (set CONSOLE_LIB)"
[ -f "$driver" ] || die "no driver library $driver (build tools/dvrk_console/fgds_dvrk_driver.cpp, see its header, or set DRIVER)"
[ -f "$share_dir/kinematic/PSM.json" ] || die "no kinematic/PSM.json in $share_dir"
[ -f "$share_dir/pid/sawControllersPID-PSM.json" ] || die "no pid/sawControllersPID-PSM.json in $share_dir"
[ -f "$io_config" ] || die "no IO configuration $io_config"
case $run_seconds in ''|*[!0-9]*) die "RUN_SECONDS must be a whole number of seconds" ;; esac
if [ -n "$period" ]; then
    "$python" -c "import sys; p = float(sys.argv[1]); sys.exit(not 0 < p <= 0.01)" "$period" 2> /dev/null \
        || die "PERIOD must be in s, above 0 and at most 0.01"
    period_io=", \"period\": $period" period_arm=", \"period\": $period"
else
    period_io="" period_arm=""
fi
io_config=$(cd "$(dirname "$io_config")" && pwd)/$(basename "$io_config")
driver=$(cd "$(dirname "$driver")" && pwd)/$(basename "$driver")
lib_dir=$(cd "$lib_dir" && pwd)

out=${3:-$(mktemp -d /tmp/dvrk_console_check.XXXXXX)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
[ -e "$out/console.log" ] && die "$out already holds a run; choose an empty folder"

# The arm's name and serial number, from the IO file (sawRobotIO1394 format).
read -r arm serial < <("$python" - "$io_config" <<'PY'
import json, re, sys
text = re.sub(r"^\s*//.*$", "", open(sys.argv[1]).read(), flags=re.M)
robot = json.loads(text)["robots"][0]
print(robot["name"], robot.get("serial_number", "0"))
PY
) || die "$io_config is not a sawRobotIO1394 JSON file with a robot"

cat > "$out/$arm-fgds.json" <<EOF
{
    "\$id": "dvrk-psm.schema.json",
    "\$version": "1",
    "kinematic": "kinematic/PSM.json",
    "generation": "Classic",
    "tool_detection": "MANUAL"
}
EOF
cat > "$out/system.json" <<EOF
{
    "\$id": "dvrk-system.schema.json",
    "\$version": "1",
    "settings": {"path": ["$out", "$share_dir"]},
    "IOs": [{"name": "IO1", "port": "udp:127.0.0.1"$period_io}],
    "arms": [{"name": "$arm", "type": "PSM", "serial": "$serial", "IO": "IO1",
              "arm_file": "$out/$arm-fgds.json", "IO_file": "$io_config"$period_arm}]
}
EOF
cat > "$out/manager.json" <<EOF
{
    "components": [{"shared-library": "$driver", "class-name": "fgds_dvrk_driver",
                    "constructor-arg": {"Name": "fgds_driver", "Period": 0.01}}],
    "connections": [
        {"required": {"component": "fgds_driver", "interface": "Main"},
         "provided": {"component": "system", "interface": "Main"}},
        {"required": {"component": "fgds_driver", "interface": "Arm"},
         "provided": {"component": "$arm", "interface": "Arm"}},
        {"required": {"component": "fgds_driver", "interface": "IO"},
         "provided": {"component": "IO1", "interface": "Configuration"}}]
}
EOF

cat > "$out/inside.sh" <<'INSIDE'
#!/usr/bin/env bash
# Runs inside the private network namespace.
set -uo pipefail
fgds=$1 console=$2 lib_dir=$3 out=$4 io_config=$5 run_seconds=$6 home_after=$7 arm=$8 capture=$9 console_rt=${10}
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
cd "$out"
cap=()
[ "$capture" = 1 ] && cap=(--capture "$out/amp.jsonl")
"$fgds" amp --transport udp --hold --rt-priority 50 --io-config "$io_config" \
    "${cap[@]}" --duration $((run_seconds + 30)) > "$out/amp.log" 2>&1 &
amp=$!
trap 'kill -INT "$amp" 2> /dev/null' EXIT
for _ in $(seq 100); do
    grep -q "emulated FPGA/QLA" "$out/amp.log" 2> /dev/null && break
    kill -0 "$amp" 2> /dev/null || { echo "fgds amp stopped:"; cat "$out/amp.log"; exit 1; }
    sleep 0.1
done
start=$(date +%s.%N)
(sleep "$run_seconds"; echo q) | \
    LD_LIBRARY_PATH="$lib_dir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" FGDS_DRIVER_HOME_AFTER="$home_after" \
    FGDS_DRIVER_ARM="$arm" \
    timeout -k 5 $((run_seconds + 20)) ${console_rt:+chrt -f "$console_rt"} "$console" -t -j "$out/system.json" -m "$out/manager.json" \
    > "$out/console.log" 2>&1
echo "$?" > "$out/console.rc"
echo "$start $(date +%s.%N)" > "$out/console.times"
kill -INT "$amp" 2> /dev/null
wait "$amp"
echo "$?" > "$out/amp.rc"
trap - EXIT
INSIDE
chmod +x "$out/inside.sh"

echo "dVRK console: $console${console_rt:+ (SCHED_FIFO $console_rt)}"
echo "emulator: $fgds amp, IO configuration $io_config; run folder $out"
timeout -k 10 $((run_seconds + 90)) unshare -n "$out/inside.sh" "$fgds" "$console" "$lib_dir" "$out" \
    "$io_config" "$run_seconds" "$home_after" "$arm" "$capture" "$console_rt" || echo "namespace run ended with status $?"

log=$out/console.log
[ -f "$log" ] || { echo "the console did not run"; exit 1; }
echo "console exit status $(cat "$out/console.rc" 2> /dev/null || echo '?'), emulator exit status $(cat "$out/amp.rc" 2> /dev/null || echo '?')"
echo "--- arm states reached"
grep -E "^fgds-driver \[[0-9.]+\] ARM_STATE: $arm " "$log" | \
    sed -E 's/^fgds-driver \[([0-9.]+)\] ARM_STATE: [^ ]+ (.*)$/  \2 at \1 s/' | awk '!seen[$1]++' || echo "  (none)"
echo "--- console errors and warnings (first of each)"
grep -E "^fgds-driver \[[0-9.]+\] (ERROR|WARNING): " "$log" | \
    sed -E 's/^fgds-driver \[([0-9.]+)\] (ERROR|WARNING): (.*)$/  \2 \3 (at \1 s)/' | \
    awk '{key=$0; sub(/ \(at [0-9.]+ s\)$/, "", key); if (!seen[key]++) print}' | head -40 || true
grep -E "^[^f].*(rror|arning)" "$log" | grep -v "^fgds-driver" | awk '!seen[$0]++' | head -20 | sed 's/^/  console: /' || true
echo "--- timing (console period statistics, last report)"
for who in IO IO-read IO-write arm; do
    grep -E "^fgds-driver \[[0-9.]+\] TIMING: $who period " "$log" | tail -1 | sed -E 's/^fgds-driver \[[0-9.]+\] TIMING: /  /' || true
done
if [ -f "$out/amp.jsonl" ]; then
    echo "--- capture (what the console asked, how the emulator answered)"
    "$python" "$here/tools/dvrk_console/capture_report.py" "$out/amp.jsonl" | \
        grep -E "^(capture|answer latency|UNANSWERED|LATE|UNDECODABLE|host I/O cycle)" | sed 's/^/  /' || true
fi
grep -E "^  (amplifier|trips)" "$out/amp.log" | sed "s/^ */  emulator: /" || true
last=$(grep -E "^fgds-driver \[[0-9.]+\] ARM_STATE: $arm " "$log" | tail -1 | sed -E 's/^fgds-driver \[([0-9.]+)\] ARM_STATE: [^ ]+ (.*)$/\2 (since \1 s)/')
echo "last state: ${last:-none}"
if ! grep -qE "^fgds-driver \[[0-9.]+\] ARM_STATE: $arm HOMED" "$log"; then
    echo "FAIL: $arm did not reach HOMED (see $out)"
    exit 1
fi
homed_at=$(grep -E "^fgds-driver \[[0-9.]+\] ARM_STATE: $arm HOMED" "$log" | head -1 | sed -E 's/^fgds-driver \[([0-9.]+)\].*/\1/')
case "$last" in
    HOMED*) ;;
    *) echo "FAIL: $arm reached HOMED at $homed_at s, then left it (last state: $last)"; exit 1 ;;
esac
if [ -n "${MOVE_AFTER:-}" ]; then
    grep -E "^fgds-driver \[[0-9.]+\] MOVE: " "$log" | head -1 | sed -E 's/^fgds-driver \[([0-9.]+)\] MOVE: (.*)$/--- move: \2 at \1 s/' || true
    error=$(grep -E "^fgds-driver \[[0-9.]+\] MOVE_ERROR: " "$log" | tail -1 | sed -E 's/.* ([0-9.eE+-]+)$/\1/')
    if [ -z "$error" ]; then
        echo "FAIL: $arm reached HOMED at $homed_at s but no move_jp was reported (MOVE_AFTER=$MOVE_AFTER s)"
        exit 1
    fi
    if ! awk -v e="$error" -v tol="$move_tolerance" 'BEGIN { exit !(e <= tol) }'; then
        echo "FAIL: $arm moved, but ended $error from the goal (tolerance $move_tolerance)"
        exit 1
    fi
    echo "PASS: $arm reached HOMED at $homed_at s, stayed HOMED to the end and ended $error from the move_jp goal"
    exit 0
fi
echo "PASS: $arm reached HOMED at $homed_at s and stayed HOMED to the end"
exit 0
