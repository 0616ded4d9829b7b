#!/usr/bin/env bash
# Check the emulated dVRK controller box (`fgds amp --transport udp`) against the real dVRK
# host library, jhu-cisst/mechatronics-software (Amp1394), where you have built it.
#
#   tools/dvrk_host_check.sh AMP1394_SOURCE AMP1394_BUILD [CAPTURE_DIR]
#
# AMP1394_SOURCE is a checkout of mechatronics-software, AMP1394_BUILD its CMake build
# folder (README, "Checking against the real dVRK host library", says how to make one).
# The script compiles the project's own check program (tools/dvrk_host/amp1394_check.cpp)
# against that build, then, inside a new network namespace that holds nothing but loopback
# (the library broadcasts and multicasts: nothing may leave this machine), starts
# `fgds amp` for each of the library's unmodified tools -- qlacommand, qladisp, dvrktest,
# enctest -- and for amp1394_check, and prints one line per tool with what it found.
# With CAPTURE_DIR every exchange (each datagram both ways) is written there as
# <tool>.jsonl with the tool's output as <tool>.txt: the project's test data
# (tests/data/dvrk_host) was made this way, with CHECK_CYCLES=200 (cycles per protocol of
# amp1394_check, default 1000). Needs root (unshare -n), ip, tmux, g++.
# Exit status: 0 if every tool found boards 6 and 7 and amp1394_check passed.
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: $0 AMP1394_SOURCE AMP1394_BUILD [CAPTURE_DIR]" >&2
    exit 2
fi
source_dir=$(cd "$1" && pwd)
build_dir=$(cd "$2" && pwd)
capture_dir=${3:-}
here=$(cd "$(dirname "$0")/.." && pwd)
fgds=${FGDS:-$here/.venv/bin/fgds}
for need in unshare ip tmux g++; do
    command -v "$need" > /dev/null || { echo "$0: error: $need is not installed" >&2; exit 1; }
done
[ -x "$fgds" ] || { echo "$0: error: no fgds at $fgds (run tools/setup.sh or set FGDS)" >&2; exit 1; }
[ -f "$build_dir/lib/libAmp1394.a" ] || { echo "$0: error: $build_dir/lib/libAmp1394.a not found" >&2; exit 1; }
for tool in qlacommand qladisp dvrktest enctest; do
    [ -x "$build_dir/bin/$tool" ] || { echo "$0: error: $build_dir/bin/$tool not found" >&2; exit 1; }
done
if [ -n "$capture_dir" ]; then
    mkdir -p "$capture_dir"
    if compgen -G "$capture_dir/*.jsonl" > /dev/null; then
        echo "$0: error: $capture_dir already holds captures; choose an empty folder" >&2
        exit 1
    fi
    capture_dir=$(cd "$capture_dir" && pwd)
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
g++ -O2 -std=c++14 -I "$source_dir/lib" -I "$build_dir" \
    -o "$work/amp1394_check" "$here/tools/dvrk_host/amp1394_check.cpp" "$build_dir/lib/libAmp1394.a"

cat > "$work/inside.sh" <<'INSIDE'
#!/usr/bin/env bash
# Runs inside the private network namespace.
set -uo pipefail
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
fgds=$1 bin=$2 check=$3 capture_dir=$4 work=$5 cycles=$6
cd "$work"      # dvrktest writes its results to the current folder
status=0
run_tool() {   # name, seconds of emulator, command...
    local name=$1 seconds=$2; shift 2
    local cap=()
    [ -n "$capture_dir" ] && cap=(--capture "$capture_dir/$name.jsonl")
    "$fgds" amp --transport udp --duration "$seconds" --hold --rt-priority 50 "${cap[@]}" \
        > "$work/$name.amp" 2>&1 &
    local amp=$!
    sleep 3
    # Menu-driven tools read their answers from TOOL_INPUT (enctest: 0 = exit).
    printf '%b' "${TOOL_INPUT:-}" | timeout 120 "$@" > "$work/$name.txt" 2>&1
    local rc=$?
    wait "$amp"
    local amp_rc=$?
    [ -n "$capture_dir" ] && cp "$work/$name.txt" "$capture_dir/$name.txt"
    local found
    found=$(grep -Eo "Node [0-9]+, BoardId = [0-9]+, [A-Z0-9_]+, Hardware = [A-Za-z0-9]+, Firmware Version = [0-9]+|boards [0-9, ]+|PASS.*|FAIL.*" "$work/$name.txt" | sort -u | tr '\n' ';' || true)
    printf '%-14s rc %-3s emulator rc %-3s %s\n' "$name" "$rc" "$amp_rc" "${found:-(nothing found)}"
    if ! grep -q "BoardId = 7\|boards 6, 7\|PASS scan nodes" "$work/$name.txt"; then
        status=1
    fi
}
run_tool qlacommand 8 "$bin/qlacommand" -pudp:127.0.0.1 -c close-relays
# qladisp is a full-screen program: run it in a private tmux server, read its screen.
"$fgds" amp --transport udp --duration 10 --hold --rt-priority 50 \
    ${capture_dir:+--capture "$capture_dir/qladisp.jsonl"} > "$work/qladisp.amp" 2>&1 &
amp=$!
sleep 3
tmux -L fgds-check new-session -d -x 160 -y 50 "$bin/qladisp -pudp:127.0.0.1 6 7 2> $work/qladisp.err"
sleep 3
tmux -L fgds-check capture-pane -p > "$work/qladisp.txt"
tmux -L fgds-check send-keys Escape
sleep 1
tmux -L fgds-check kill-server 2> /dev/null || true
wait "$amp"
cat "$work/qladisp.err" >> "$work/qladisp.txt"
[ -n "$capture_dir" ] && cp "$work/qladisp.txt" "$capture_dir/qladisp.txt"
if grep -q "Board 6\|board 6\|6:" "$work/qladisp.txt"; then
    printf '%-14s screen: %s\n' qladisp "$(grep -m1 -Eo 'Board[^|]*' "$work/qladisp.txt" || echo shown)"
else
    printf '%-14s screen shows no board\n' qladisp; status=1
fi
run_tool dvrktest 12 "$bin/dvrktest" -pudp:127.0.0.1
TOOL_INPUT='0\n' run_tool enctest 8 "$bin/enctest" -pudp:127.0.0.1 6
run_tool amp1394_check 30 "$check" -pudp:127.0.0.1 -n"$cycles"
grep -q "^FAIL" "$work/amp1394_check.txt" && status=1
exit $status
INSIDE
chmod +x "$work/inside.sh"
echo "dVRK host library: $source_dir ($(git -C "$source_dir" rev-parse --short HEAD 2> /dev/null || echo 'not a git checkout'))"
unshare -n "$work/inside.sh" "$fgds" "$build_dir/bin" "$work/amp1394_check" "$capture_dir" "$work" \
    "${CHECK_CYCLES:-1000}"
