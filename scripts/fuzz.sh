#!/bin/sh
# fuzz.sh — builds the libFuzzer harnesses (fuzz/*.c, clang -fsanitize=fuzzer,address,undefined),
# replays fuzz/regressions/, then runs the three fuzzers for a bounded time each, two at a time,
# and prints executions, coverage and crashes per harness. Work corpora and crash artifacts go to
# build-fuzz/ (the seeds in fuzz/corpus/ are never modified).
#   FUZZ_SECONDS  seconds per harness (default 600)
#   FUZZ_JOBS     harnesses run at once (default 2)
#   CLANG         compiler (default clang; Debian: apt-get install clang libclang-rt-14-dev)
# Exit status: 1 when a regression input fails or a fuzzer found a crash.
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=${BUILD_FUZZ:-$ROOT/build-fuzz}
SECONDS_EACH=${FUZZ_SECONDS:-600}
FUZZ_JOBS=${FUZZ_JOBS:-2}
CLANG=${CLANG:-clang}
PYTHON=${PYTHON:-/usr/bin/python3}
mkdir -p "$B"

# -- build ------------------------------------------------------------------------------------------
CFLAGS="-g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
LIBS="-lumfpack -lcholmod -lamd -lcolamd -lsuitesparseconfig -lm -lpthread"
for h in transfer contour; do
  # shellcheck disable=SC2086
  "$CLANG" $CFLAGS -I"$ROOT/csrc/include" -I"$ROOT/csrc/src" -I/usr/include/suitesparse \
    "$ROOT/fuzz/fuzz_$h.c" "$ROOT"/csrc/src/*.c -o "$B/fuzz_$h" $LIBS
done

# -- regressions -----------------------------------------------------------------------------------
status=0
for f in "$ROOT"/fuzz/regressions/*; do
  [ -f "$f" ] || continue
  name=$(basename "$f")
  case "$name" in
    transfer-*) cmd="$B/fuzz_transfer $f" ;;
    contour-*) cmd="$B/fuzz_contour $f" ;;
    *__jobfile-*) cmd="$PYTHON $ROOT/fuzz/fuzz_jobfile.py $f" ;;
    *) continue ;;
  esac
  # shellcheck disable=SC2086
  if $cmd >"$B/regression-$name.log" 2>&1; then echo "regression $name: ok"
  else echo "regression $name: FAILS (log: $B/regression-$name.log)"; status=1; fi
done

# -- fuzz ------------------------------------------------------------------------------------------
run_c() {  # name
  mkdir -p "$B/corpus-$1" "$B/artifacts-$1"
  cp "$ROOT/fuzz/corpus/$1"/* "$B/corpus-$1/"
  # fork mode with ignore_crashes: keep fuzzing after a crash so one bug does not end the run
  (cd "$B/artifacts-$1" && "$B/fuzz_$1" -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
     -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
     -artifact_prefix="$B/artifacts-$1/" "$B/corpus-$1" >"$B/fuzz-$1.log" 2>&1) || true
}
run_py() {
  "$PYTHON" "$ROOT/fuzz/fuzz_jobfile.py" --seconds "$SECONDS_EACH" --artifacts "$B/artifacts-jobfile" \
    >"$B/fuzz-jobfile.log" 2>&1 || true
}
rm -rf "$B"/artifacts-*
echo "fuzzing: $SECONDS_EACH s per harness, $FUZZ_JOBS at a time"
if [ "$FUZZ_JOBS" -ge 2 ]; then
  run_c transfer & p1=$!
  run_c contour & p2=$!
  wait $p1
  run_py & p3=$!
  wait $p2
  wait $p3
else
  run_c transfer; run_c contour; run_py
fi

report_c() {  # name: the last fork-mode status line has "#execs: cov: ... crash: a/b/c time:"
  line=$(grep -E '^#[0-9]+: cov:' "$B/fuzz-$1.log" | tail -1)
  crashes=$(find "$B/artifacts-$1" -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' | wc -l)
  echo "fuzz $1: ${line:-no status line (see $B/fuzz-$1.log)}; artifacts: $crashes"
  [ "$crashes" -eq 0 ] || status=1
}
report_c transfer
report_c contour
echo "fuzz jobfile: $(grep '^DONE' "$B/fuzz-jobfile.log" || echo "no DONE line (see $B/fuzz-jobfile.log)")"
if ls "$B/artifacts-jobfile"/*crash* >/dev/null 2>&1; then status=1; fi
echo "artifacts in $B/artifacts-*/; add a minimized reproducer to fuzz/regressions/ (named transfer-*, contour-* or <example>__jobfile-*.json)"
exit $status
