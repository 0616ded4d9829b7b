#!/usr/bin/env bash
# Build the FMI Compliance Checker (fmuCheck.linux64) out of tree, for tools/fmi_crosscheck.py.
#
#   tools/build_fmucheck.sh CHECKER_SRC FMIL_SRC OUT_DIR
#
# CHECKER_SRC: a checkout of https://github.com/modelica-tools/FMUComplianceChecker
#              (c704b98 was used here); FMIL_SRC: a checkout of
#              https://github.com/modelon-community/fmi-library with its tag 2.0.3.
# The checker's CMakeLists.txt downloads fmi-library with git at configure time; this script
# copies both trees into OUT_DIR/src, replaces that download by the local tag 2.0.3, and builds
# with CMake and make (needs cmake, gcc, make). It prints the path of fmuCheck.linux64; put
# its folder on PATH for tools/fmi_crosscheck.py. Nothing is written outside OUT_DIR.
set -euo pipefail
if [ $# -ne 3 ]; then
    echo "usage: $0 CHECKER_SRC FMIL_SRC OUT_DIR" >&2
    exit 2
fi
checker=$(cd "$1" && pwd)
fmil=$(cd "$2" && pwd)
out=$3
if [ -e "$out" ]; then
    echo "build_fmucheck: $out exists; give a new folder" >&2
    exit 2
fi
for tool in cmake make gcc git; do
    command -v "$tool" > /dev/null || { echo "build_fmucheck: $tool is not installed" >&2; exit 2; }
done
mkdir -p "$out/src/FMIL" "$out/build"
out=$(cd "$out" && pwd)
git -C "$checker" archive HEAD | tar -x -C "$out/src"
git -C "$fmil" archive 2.0.3 | tar -x -C "$out/src/FMIL"
# The ExternalProject's git download becomes a no-op: the sources are already in src/FMIL.
sed -i 's|GIT_REPOSITORY "https://github.com/modelon-community/fmi-library.git"|DOWNLOAD_COMMAND ""|; /GIT_TAG 2.0.3/d' \
    "$out/src/CMakeLists.txt"
grep -q 'DOWNLOAD_COMMAND ""' "$out/src/CMakeLists.txt" || { echo "build_fmucheck: CMakeLists.txt not as expected" >&2; exit 1; }
cd "$out/build"
cmake ../src -DFMUCHK_INSTALL_PREFIX="$out/install" -DCMAKE_BUILD_TYPE=Release > cmake.log 2>&1 \
    || { tail -20 cmake.log >&2; exit 1; }
make -j"$(nproc)" install > make.log 2>&1 || { tail -20 make.log >&2; exit 1; }
test -x "$out/install/fmuCheck.linux64"
echo "$out/install/fmuCheck.linux64"
