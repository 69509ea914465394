#!/bin/sh
# fuzz.sh — builds the libFuzzer harnesses (fuzz/*.c, clang -fsanitize=fuzzer,address,undefined),
# replays fuzz/regressions/, then runs the fuzzers for a bounded time each: the two C harnesses
# (transfer, contour) two at a time, then the Python ones (jobfile; obj, svg, png from
# fuzz/fuzz_inputs.py) one after the other, and prints executions, coverage and crashes per
# harness. Work corpora and crash artifacts go to build-fuzz/ (the seeds in fuzz/corpus/ are never
# modified).
#   FUZZ_SECONDS  seconds per harness (default 600)
#   FUZZ_JOBS     harnesses run at once (default 2)
#   FUZZ_ONLY     the harnesses to run (default "transfer contour jobfile obj svg png")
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
ONLY=${FUZZ_ONLY:-transfer contour jobfile obj svg png}
wants() { case " $ONLY " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }

# -- build ------------------------------------------------------------------------------------------
CFLAGS="-g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
LIBS="-lumfpack -lcholmod -lamd -lcolamd -lsuitesparseconfig -lm -lpthread"
for h in transfer contour; do
  wants $h || continue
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
    transfer-*) wants transfer || continue; cmd="$B/fuzz_transfer $f" ;;
    contour-*) wants contour || continue; cmd="$B/fuzz_contour $f" ;;
    *__jobfile-*) cmd="$PYTHON $ROOT/fuzz/fuzz_jobfile.py $f" ;;
    obj-*|svg-*|png-*) cmd="$PYTHON $ROOT/fuzz/fuzz_inputs.py ${name%%-*} $f" ;;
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
run_input() {  # obj | svg | png
  "$PYTHON" "$ROOT/fuzz/fuzz_inputs.py" "$1" --seconds "$SECONDS_EACH" --artifacts "$B/artifacts-$1" \
    >"$B/fuzz-$1.log" 2>&1 || true
}
rm -rf "$B"/artifacts-*
echo "fuzzing: $SECONDS_EACH s per harness, $FUZZ_JOBS at a time: $ONLY"
if wants transfer && wants contour && [ "$FUZZ_JOBS" -ge 2 ]; then
  run_c transfer & p1=$!
  run_c contour & p2=$!
  wait $p1
  if wants jobfile; then run_py & p3=$!; wait $p2; wait $p3; else wait $p2; fi
else
  if wants transfer; then run_c transfer; fi
  if wants contour; then run_c contour; fi
  if wants jobfile; then run_py; fi
fi
for k in obj svg png; do
  if wants $k; then run_input $k; fi
done

report_c() {  # name: the last fork-mode status line has "#execs: cov: ... crash: a/b/c time:"
  line=$(grep -E '^#[0-9]+: cov:' "$B/fuzz-$1.log" | tail -1)
  crashes=$(find "$B/artifacts-$1" -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' | wc -l)
  echo "fuzz $1: ${line:-no status line (see $B/fuzz-$1.log)}; artifacts: $crashes"
  [ "$crashes" -eq 0 ] || status=1
}
if wants transfer; then report_c transfer; fi
if wants contour; then report_c contour; fi
for k in jobfile obj svg png; do
  wants $k || continue
  echo "fuzz $k: $(grep '^DONE' "$B/fuzz-$k.log" || echo "no DONE line (see $B/fuzz-$k.log)")"
  if ls "$B/artifacts-$k"/*crash* >/dev/null 2>&1; then status=1; fi
done
echo "artifacts in $B/artifacts-*/; add a minimized reproducer to fuzz/regressions/ (named transfer-*, contour-*,"
echo "<example>__jobfile-*.json, obj-*, svg-* or png-*)"
exit $status
