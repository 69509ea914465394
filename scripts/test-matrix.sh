#!/usr/bin/env bash
# The Blender version matrix (docs/blender-versions.md): runs the headless Blender tests on the host's
# Blender 3.4 and, through scripts/chroot.sh, on Debian trixie's 4.3 and sid's 5.2, and prints one line
# per version:
#   blender 3.4.1 (python 3.11.2, grease pencil legacy): PASS|FAIL|SKIP (reason)
# The tests are `python3 blender_tests/run.py` with BLENDER set to that version's binary; until that
# file exists, a smoke check stands in (the add-on imports, registers and loads its compiled _sat).
# A version also fails when the compiled addon/sketch_transfer/_sat.abi3.so does not load in it
# (the tests that need it would only be skipped there).
# Exit status: 1 when a version ran and failed, else 0. A version that cannot be had (no host Blender,
# a chroot that cannot be made) is SKIP with the reason, or FAIL when SAT_MATRIX_REQUIRED=1 — the
# default under CI=true (as .ci/run runs), so that CI cannot go green on a version it did not run.
#
# Environment:
#   SAT_MATRIX_VERSIONS  which to run, in order (default "host trixie sid")
#   SAT_MATRIX_REQUIRED  1: a version that cannot be had fails the matrix instead of being skipped
#                        (default 1 under CI=true, else 0)
#   SAT_MATRIX_LOGS      where each version's output (NAME.log), the module's import (NAME.module.log)
#                        and its ldd (NAME.ldd) go
#                        (default ${TMPDIR:-/tmp}/sat-matrix-logs)
#   SAT_MATRIX_TIMEOUT   seconds allowed per version (default 1800)
#   SAT_HOST_BLENDER     the host's Blender (default /usr/bin/blender); PYTHON the host's python3
#   SAT_CHROOT_DIR, ...  passed on to scripts/chroot.sh
set -uo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
chroot_sh=$repo/scripts/chroot.sh
versions=${SAT_MATRIX_VERSIONS:-host trixie sid}
case "${CI:-}" in
  1 | true | TRUE | yes) ci=1 ;;
  *) ci=0 ;;
esac
required=${SAT_MATRIX_REQUIRED:-$ci}
logs=${SAT_MATRIX_LOGS:-${TMPDIR:-/tmp}/sat-matrix-logs}
limit=${SAT_MATRIX_TIMEOUT:-1800}
host_blender=${SAT_HOST_BLENDER:-/usr/bin/blender}
host_python=${PYTHON:-/usr/bin/python3}
mkdir -p "$logs"
cd "$repo" || exit 2

# What the line names: version, Python, and which grease pencil API this Blender has.
probe_expr='import bpy, sys
gp = "v3" if hasattr(bpy.types, "GreasePencilDrawing") else "legacy"
if hasattr(bpy.data, "annotations"):
    gp += ", annotations separate"
print("SATINFO|%s|%d.%d.%d|%s" % ((bpy.app.version_string.split()[0],) + tuple(sys.version_info[:3]) + (gp,)))'

# Stand-in for blender_tests/run.py: import, register and unregister the add-on, load _sat.
smoke_expr="import sys
sys.path.insert(0, '$repo/addon')
import sketch_transfer
from sketch_transfer import _sat
sketch_transfer.register()
sketch_transfer.unregister()
print('SATSMOKE ok')"

# Loads the compiled module alone, so that a module this system cannot load is named as such.
module_expr="import sys
sys.path.insert(0, '$repo/addon')
from sketch_transfer import _sat
print('SATMODULE ok')"

failed=0
line() { # line LABEL RESULT REASON
  echo "$1: $2${3:+ ($3)}"
  [ "$2" = FAIL ] && failed=1
  return 0
}
unavailable() { # unavailable LABEL REASON
  if [ "$required" = 1 ]; then
    line "$1" FAIL "$2; a version that cannot be set up fails under ${SAT_MATRIX_REQUIRED:+SAT_MATRIX_REQUIRED=1}${SAT_MATRIX_REQUIRED:-CI=true}"
  else
    line "$1" SKIP "$2"
  fi
}
# The line that says best why a run failed: a missing library first, then the last error, else the end.
failure_reason() { # failure_reason LOG
  local r
  r=$(grep -oE '[^ :]+\.so[.0-9]*: cannot open shared object file' "$1" | head -n 1 |
    sed 's/: cannot open.*/ not found/')
  [ -n "$r" ] && { echo "_sat.abi3.so: $r"; return; }
  # run.py's per-file lines ("test_x.py   FAILED ...") and unittest's first "FAIL: name".
  r=$(grep -oE '^test_[A-Za-z0-9_]+\.py +FAILED' "$1" | awk '{ print $1 }' | paste -sd, - | sed 's/,/, /g')
  if [ -n "$r" ]; then
    local first
    first=$(grep -oE '^ *(FAIL|ERROR): [A-Za-z0-9_]+' "$1" | head -n 1 | sed 's/^ *//')
    echo "failing: $r${first:+ (first $first)}" | cut -c1-200
    return
  fi
  r=$(grep -E '^[A-Za-z_.]*(Error|Exception)\b|FAILED|^FAIL:|^ERROR:' "$1" | grep -v cattrs | tail -n 1)
  [ -n "$r" ] || r=$(grep -v '^\s*$' "$1" | tail -n 1)
  echo "$r" | cut -c1-160
}

for v in $versions; do
  log=$logs/$v.log
  : >"$log"
  case "$v" in
    host)
      label="blender (host $host_blender)"
      if [ ! -x "$host_blender" ]; then unavailable "$label" "no Blender at $host_blender"; continue; fi
      blender=$host_blender python=$host_python
      runner=()
      ;;
    trixie | sid)
      label="blender ($v chroot)"
      if [ "$(id -u)" != 0 ]; then unavailable "$label" "chroots need root"; continue; fi
      [ -e "$("$chroot_sh" "$v" path)/.sat-chroot-complete" ] ||
        echo "test-matrix: making the $v chroot on first use (a few minutes)" >&2
      if ! "$chroot_sh" "$v" >>"$log" 2>&1; then
        unavailable "$label" "$(grep "cannot make the chroot" "$log" | tail -n 1 | sed 's/^.*cannot make the chroot: //')"
        continue
      fi
      blender=/usr/bin/blender python=/usr/bin/python3
      runner=("$chroot_sh" "$v" run)
      ;;
    *) line "blender ($v)" FAIL "unknown version '$v' (use host, trixie, sid)"; continue ;;
  esac

  # shellcheck disable=SC2094 # both only append to the log
  info=$("${runner[@]}" timeout 300 "$blender" -b --factory-startup --python-exit-code 1 \
    --python-expr "$probe_expr" 2>>"$log" | tee -a "$log" | grep '^SATINFO|' | tail -n 1)
  if [ -z "$info" ]; then line "$label" FAIL "Blender does not start: $(failure_reason "$log"); log: $log"; continue; fi
  IFS='|' read -r _ bver pver gp <<<"$info"
  label="blender $bver (python $pver, grease pencil $gp)"

  # The one compiled module must load in every version; tests that need it would only be skipped.
  module=ok
  if [ ! -e addon/sketch_transfer/_sat.abi3.so ]; then
    module="addon/sketch_transfer/_sat.abi3.so is missing: run make build first"
  else
    "${runner[@]}" ldd addon/sketch_transfer/_sat.abi3.so >"$logs/$v.ldd" 2>&1
    "${runner[@]}" timeout 300 "$blender" -b --factory-startup --python-exit-code 1 \
      --python-expr "$module_expr" >"$logs/$v.module.log" 2>&1
    if ! grep -q '^SATMODULE ok' "$logs/$v.module.log"; then
      module="_sat.abi3.so does not load here: $(failure_reason "$logs/$v.module.log" | sed 's/^_sat.abi3.so: //')"
    fi
  fi

  if [ -f blender_tests/run.py ]; then
    what="blender_tests/run.py"
    "${runner[@]}" timeout "$limit" env BLENDER="$blender" "$python" blender_tests/run.py >>"$log" 2>&1
    rc=$?
  else
    what="smoke check only: blender_tests/run.py is not written yet"
    if [ ! -e addon/sketch_transfer/_sat.abi3.so ]; then
      line "$label" FAIL "$module"
      continue
    fi
    "${runner[@]}" timeout "$limit" "$blender" -b --factory-startup --python-exit-code 1 \
      --python-expr "$smoke_expr" >>"$log" 2>&1
    rc=$?
    [ $rc = 0 ] && ! grep -q '^SATSMOKE ok' "$log" && rc=1
  fi
  # run.py closes with "N passed, N failed" after "(N skipped)"; quote them (never alone on a line).
  summary=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$log" | tail -n 1)
  skipped=$(grep -oE '^\([0-9]+ skipped\)$' "$log" | tail -n 1 | tr -d '()')
  [ -n "$summary" ] && what="$what: $summary${skipped:+, $skipped}"
  if [ "$module" != ok ]; then
    line "$label" FAIL "$module; $what"
  elif [ $rc = 0 ]; then
    line "$label" PASS "$what"
  elif [ $rc = 124 ]; then
    line "$label" FAIL "$what timed out after $limit s; log: $log"
  else
    line "$label" FAIL "$what; $(failure_reason "$log"); log: $log"
  fi
done
exit $failed
