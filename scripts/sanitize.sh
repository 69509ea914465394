#!/bin/sh
# sanitize.sh — the C tests (CTest) and the Python tests against an AddressSanitizer +
# UndefinedBehaviorSanitizer build (-DSAT_SANITIZE=ON) in build-asan/.
#
# The extension is built from a copy of the sources in build-asan/src/ because CMake writes the
# module next to the add-on's Python files: building in place would replace the everyday
# addon/sketch_transfer/_sat.abi3.so with an ASan one that plain Python cannot load.
# Python needs libasan preloaded (the interpreter itself is not instrumented, and ASan must come
# first); leak detection is off for the Python part (ASAN_OPTIONS=detect_leaks=0) because the
# interpreter keeps its own allocations to exit — the C tests run with leak detection on.
# usage: scripts/sanitize.sh            (env: PYTHON, JOBS, BUILD_ASAN)
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=${BUILD_ASAN:-$ROOT/build-asan}
PYTHON=${PYTHON:-/usr/bin/python3}
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
start=$(date +%s)

mkdir -p "$B/src"
# Mirror the sources (cp -p keeps the files' times, so rebuilds stay incremental).
rm -rf "$B/src/csrc" "$B/src/addon" "$B/src/scripts" "$B/src/docs" "$B/src/bench"
# scripts/, docs/ and bench/ too: test_option_schema regenerates the docs' tables, test_quality_harness imports bench/
cp -Rp "$ROOT/csrc" "$ROOT/addon" "$ROOT/scripts" "$ROOT/docs" "$ROOT/bench" "$ROOT/CMakeLists.txt" "$B/src/"
find "$B/src/addon" \( -name '__pycache__' -o -name '*.so' \) -prune -exec rm -rf {} +
ln -sfn "$ROOT/examples" "$B/src/examples"
if [ -d "$ROOT/../shared" ]; then ln -sfn "$(cd "$ROOT/../shared" && pwd)" "$B/shared"; fi

cmake -S "$B/src" -B "$B/obj" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSAT_SANITIZE=ON \
      -DPython3_EXECUTABLE="$PYTHON" >/dev/null
cmake --build "$B/obj" -j "$JOBS" >/dev/null

export ASAN_OPTIONS="abort_on_error=0:detect_leaks=1:strict_string_checks=1:check_initialization_order=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
echo "== C tests under ASan+UBSan (leak detection on)"
(cd "$B/obj" && ctest --output-on-failure -j "$JOBS")
t_c=$(date +%s)

LIBASAN=$(gcc -print-file-name=libasan.so)
echo "== Python tests against the ASan module (LD_PRELOAD=$LIBASAN, detect_leaks=0)"
ASAN_OPTIONS="detect_leaks=0:abort_on_error=0" LD_PRELOAD="$LIBASAN" PYTHONPATH="$B/src/addon" \
  "$PYTHON" -m unittest discover -s "$B/src/addon/sketch_transfer/tests" -t "$B/src/addon"
end=$(date +%s)
echo "sanitize: C tests $((t_c - start)) s (with build), Python tests $((end - t_c)) s, total $((end - start)) s: OK"
