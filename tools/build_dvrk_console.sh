#!/usr/bin/env bash
# Build the dVRK console (no ROS, plain CMake) and the project's headless driver out of tree.
#
#   tools/build_dvrk_console.sh OUT_DIR
#
# Sources, at the dVRK 2.4.0 release pins below, come from GitHub (git clone) or, when
# MIRROR names a folder of bare git copies laid out OWNER+NAME/repo (as the project's
# sandbox keeps them), from there with no network at all. Everything lands in OUT_DIR:
# src/ (with VERSIONS.txt: repository, ref, commit), build/, install/, logs/ (one per step)
# and driver/libfgds_dvrk_driver.so, built from tools/dvrk_console/fgds_dvrk_driver.cpp.
# Then, as the last lines printed say:
#
#   tools/dvrk_console_check.sh OUT_DIR/build/cisst/bin OUT_DIR/src/sawIntuitiveResearchKit/share
#
# Needs cmake, g++, git, pkg-config and the packages the console builds on (Debian/Ubuntu:
# qtbase5-dev libqt5xmlpatterns5-dev libqt5opengl5-dev libraw1394-dev libjsoncpp-dev
# python3-dev python3-numpy). About 40 minutes on 2 cores. OUT_DIR must not exist yet or
# be empty: nothing earlier is overwritten. Exit status 0 when the console and the driver
# are built; 1 when a step fails (its log is named); 2 on a usage error.
set -euo pipefail

die() { echo "$0: error: $*" >&2; exit 2; }
[ $# -eq 1 ] || { echo "usage: $0 OUT_DIR" >&2; exit 2; }
out=$1
if [ -e "$out" ] && [ -n "$(ls -A "$out")" ]; then
    die "$out exists and is not empty (choose a new folder)"
fi
for tool in cmake g++ git pkg-config; do
    command -v $tool >/dev/null || die "$tool not found"
done
pkg-config --exists jsoncpp || die "jsoncpp development files not found (libjsoncpp-dev)"
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
T=$(cd "$out" && pwd)
S=$T/src P=$T/install B=$T/build L=$T/logs
mkdir -p "$S" "$P" "$B" "$L" "$T/driver"
: > "$S/VERSIONS.txt"

# Pins of the dVRK 2.4.0 release (jhu-dvrk/sawIntuitiveResearchKit tag 2.4.0 and the
# versions it names). Amp1394 is a submodule of sawRobotIO1394; 2.4.0 pins 779b093c, whose
# sources equal mechatronics-software 8e6a4f7 (used here: it is on the default branch).
pins=(
    "jhu-cisst/cisstNetlib 3.2.3 cisstNetlib"
    "jhu-cisst/cisst 1.4.0 cisst"
    "jhu-saw/sawTextToSpeech 1.4.1 sawTextToSpeech"
    "jhu-saw/sawControllers 2.3.0 sawControllers"
    "jhu-saw/sawRobotIO1394 2.4.0 sawRobotIO1394"
    "jhu-cisst/mechatronics-software 8e6a4f72ab53d0a59388d8bbadc0265c07440866 sawRobotIO1394/core/components/code/Amp1394"
    "jhu-dvrk/sawIntuitiveResearchKit 2.4.0 sawIntuitiveResearchKit"
)

# A bare copy of OWNER/NAME (from MIRROR, or a fresh bare clone of GitHub).
bare() {
    local slug=$1 local_copy
    if [ -n "${MIRROR:-}" ]; then
        local_copy=$MIRROR/${slug/\//+}/repo
        [ -d "$local_copy/.git" ] && local_copy=$local_copy/.git
        [ -d "$local_copy" ] || { echo "$0: error: no copy of $slug in $MIRROR" >&2; exit 1; }
        echo "$local_copy"
    else
        local_copy=$T/git/${slug/\//+}.git
        [ -d "$local_copy" ] || git clone -q --bare "https://github.com/$slug" "$local_copy"
        echo "$local_copy"
    fi
}

for pin in "${pins[@]}"; do
    read -r slug ref dest <<< "$pin"
    repo=$(bare "$slug")
    rm -rf "${S:?}/$dest"; mkdir -p "$S/$dest"
    git -C "$repo" archive "$ref" | tar -x -C "$S/$dest"
    echo "$dest $slug $ref $(git -C "$repo" rev-parse "$ref^{commit}")" >> "$S/VERSIONS.txt"
done

# cisstNetlib and cisst download clapack and ReflexxesTypeII at configure time
# (CMake ExternalProject over git). Point those URLs at local bare copies through a git
# configuration used by this build only. cisst 1.4.0 asks ReflexxesTypeII for tag
# 1.2.6.p2; where a copy lacks it, 1.2.6.p1 (the same sources) is tagged so.
mkdir -p "$T/git"
clapack=$(bare jhu-cisst-external/clapack)
reflexxes=$T/git/ReflexxesTypeII-local.git
git clone -q --bare "$(bare jhu-cisst-external/ReflexxesTypeII)" "$reflexxes"
git -C "$reflexxes" rev-parse -q --verify "refs/tags/1.2.6.p2" >/dev/null \
    || git -C "$reflexxes" tag 1.2.6.p2 1.2.6.p1
cat > "$T/gitconfig" <<EOF
[url "file://$clapack"]
	insteadOf = https://github.com/jhu-cisst-external/clapack
[url "file://$reflexxes"]
	insteadOf = https://github.com/jhu-cisst-external/ReflexxesTypeII.git
[safe]
	directory = *
EOF
export GIT_CONFIG_GLOBAL=$T/gitconfig
echo "clapack $(git -C "$clapack" rev-parse HEAD)" >> "$S/VERSIONS.txt"
echo "ReflexxesTypeII $(git -C "$reflexxes" rev-parse '1.2.6.p2^{commit}')" >> "$S/VERSIONS.txt"

# One CMake project: configure, build (2 jobs), install, logged to logs/NAME.log.
step() {
    local name=$1 source=$2; shift 2
    echo "$(date +%T) $name ..."
    mkdir -p "$B/$name"
    if ! { cmake -S "$source" -B "$B/$name" -DCMAKE_BUILD_TYPE=Release \
               -DCMAKE_INSTALL_PREFIX="$P" "$@" \
           && cmake --build "$B/$name" -j2 && cmake --install "$B/$name"; } \
           > "$L/$name.log" 2>&1; then
        echo "$0: $name failed; see $L/$name.log" >&2
        tail -n 20 "$L/$name.log" >&2
        exit 1
    fi
}
# The saw* components build into cisst's folders, as the dVRK catkin/colcon builds do.
into_cisst=(-Dcisst_DIR="$B/cisst" -DLIBRARY_OUTPUT_PATH="$B/cisst/lib"
            -DEXECUTABLE_OUTPUT_PATH="$B/cisst/bin")
step cisstNetlib "$S/cisstNetlib" -DcisstNetlib_LANGUAGE=C
step cisst "$S/cisst" -DCISST_BUILD_SHARED_LIBS=ON -DCISST_USE_SI_UNITS=ON \
    -DCISST_HAS_JSON=ON -DCISST_cisstCommonXML=ON -DCISST_cisstRobot=ON \
    -DCISST_cisstNumerical=ON -DCISST_cisstInteractive=ON \
    -DCISST_HAS_CISSTNETLIB=ON -DCisstNetlib_DIR="$P/share/cisstNetlib" \
    -DCISST_HAS_QT5=ON -DCISST_HAS_SWIG_PYTHON=OFF \
    -DCISST_BUILD_APPLICATIONS=OFF -DCISST_BUILD_EXAMPLES=OFF -DCISST_BUILD_TESTS=OFF
# Only the components: the examples need sawKeyboard, which the console does not.
step sawTextToSpeech "$S/sawTextToSpeech/components" "${into_cisst[@]}"
step sawControllers "$S/sawControllers/core/components" "${into_cisst[@]}"
# Amp1394 inside: UDP always; FireWire (libraw1394) on; raw Ethernet (pcap) and EMIO off.
step sawRobotIO1394 "$S/sawRobotIO1394/core" "${into_cisst[@]}" \
    -DAmp1394_HAS_RAW1394=ON -DAmp1394_HAS_PCAP=OFF -DAmp1394_HAS_EMIO=OFF
# The SUJ-Si arm downloads gattlib and the head sensor needs hidapi: neither is used.
step sawIntuitiveResearchKit "$S/sawIntuitiveResearchKit/core" "${into_cisst[@]}" \
    -DsawTextToSpeech_DIR="$B/sawTextToSpeech" -DsawControllers_DIR="$B/sawControllers" \
    -DsawRobotIO1394_DIR="$B/sawRobotIO1394/components" \
    -DsawIntuitiveResearchKit_HAS_SUJ_Si=OFF -DsawIntuitiveResearchKit_HAS_HID_HEAD_SENSOR=OFF

echo "$(date +%T) driver ..."
# shellcheck disable=SC2046  # pkg-config prints several flags
g++ -std=c++17 -O2 -shared -fPIC -o "$T/driver/libfgds_dvrk_driver.so" \
    "$here/tools/dvrk_console/fgds_dvrk_driver.cpp" -I"$P/include" \
    $(pkg-config --cflags jsoncpp) -L"$B/cisst/lib" -L"$P/lib" \
    -lcisstMultiTask -lcisstParameterTypes -lcisstVector -lcisstOSAbstraction -lcisstCommon \
    > "$L/driver.log" 2>&1 || { echo "$0: driver failed; see $L/driver.log" >&2; exit 1; }
[ -x "$B/cisst/bin/sawIntuitiveResearchKitSystem" ] \
    || { echo "$0: no sawIntuitiveResearchKitSystem in $B/cisst/bin" >&2; exit 1; }
echo "built: $B/cisst/bin/sawIntuitiveResearchKitSystem and $T/driver/libfgds_dvrk_driver.so"
echo "run:   DRIVER=$T/driver/libfgds_dvrk_driver.so CONSOLE_LIB=$B/cisst/lib \\"
echo "       $here/tools/dvrk_console_check.sh $B/cisst/bin $S/sawIntuitiveResearchKit/share"
