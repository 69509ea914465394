#!/bin/sh
# valgrind.sh — every C test binary under valgrind memcheck (--leak-check=full, errors fail), from
# a Release build with debug info in build-valgrind/ (-O2 -g: the code that ships, with lines).
# A test's own failed timing checks (CHECK(... < TIME_LIMIT(s)), 20-50x slower under valgrind) are
# reported but do not fail the run; memcheck errors (exit 99) and every other failed CHECK do.
# usage: scripts/valgrind.sh [test_name ...]   (env: JOBS, BUILD_VALGRIND)
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=${BUILD_VALGRIND:-$ROOT/build-valgrind}
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
start=$(date +%s)
cmake -S "$ROOT" -B "$B" -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS_RELEASE="-O2 -g -DNDEBUG" \
      -DSAT_BUILD_MODULE=OFF >/dev/null
cmake --build "$B" -j "$JOBS" >/dev/null
export SAT_SHARED_DATA="${SAT_SHARED_DATA:-$ROOT/../shared/data}"
fail=0
if [ $# -gt 0 ]; then tests=$(for n in "$@"; do echo "$B/$n"; done); else tests=$(ls "$B"/test_*); fi
for t in $tests; do
  [ -x "$t" ] || continue
  case "$t" in *.log) continue ;; esac
  name=$(basename "$t")
  t0=$(date +%s)
  rc=0
  valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect \
    --track-origins=yes "$t" >"$B/$name.valgrind.log" 2>&1 || rc=$?
  took=$(( $(date +%s) - t0 ))
  other=$(grep 'CHECK failed' "$B/$name.valgrind.log" | grep -vc 'TIME_LIMIT' || true)
  timing=$(grep 'CHECK failed' "$B/$name.valgrind.log" | grep -c 'TIME_LIMIT' || true)
  if [ "$rc" -eq 0 ]; then
    echo "valgrind $name: ok ($took s)"
  elif [ "$rc" -ne 99 ] && [ "$other" -eq 0 ] && [ "$timing" -gt 0 ]; then
    echo "valgrind $name: ok, no memcheck errors ($took s; $timing timing checks failed under valgrind, ignored)"
  else
    echo "valgrind $name: FAILED (exit $rc, $took s), log: $B/$name.valgrind.log"
    tail -30 "$B/$name.valgrind.log"
    fail=1
  fi
done
echo "valgrind: total $(( $(date +%s) - start )) s"
exit $fail
