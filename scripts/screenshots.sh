#!/bin/sh
# Screenshots of the real Blender UI for the docs: docs/images/ui-*.png (or OUTDIR).
#   scripts/screenshots.sh [OUTDIR]
# Builds the demo scene headless (demo/run_demo.py, no renders), opens it in Blender's full UI on a
# virtual display and lets scripts/screenshots.py drive the UI and take the pictures.
# Needs: blender, xvfb-run (xvfb, xauth), libgl1-mesa-dri, the built core (make build).
# BLENDER overrides the binary; KEEP_RAW=DIR keeps the full-window screenshots there.
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=${1:-"$ROOT/docs/images"}
BLENDER=${BLENDER:-blender}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/st-screenshots.XXXXXX")
trap 'rm -rf "$TMP"' EXIT INT TERM
RAW=${KEEP_RAW:-"$TMP/raw"}

if [ ! -f "$ROOT/addon/sketch_transfer/_sat.abi3.so" ]; then
    echo "screenshots: the compiled core is missing: run 'make build' first." >&2
    exit 1
fi
command -v xvfb-run >/dev/null 2>&1 || {
    echo "screenshots: xvfb-run is missing: apt-get install xvfb xauth libgl1-mesa-dri" >&2
    exit 1
}

echo "screenshots: building the demo scene in $TMP/demo ..."
"$BLENDER" -b --factory-startup --python-exit-code 1 --python "$ROOT/demo/run_demo.py" -- \
    --out "$TMP/demo" --no-render >"$TMP/demo.log" 2>&1 || {
    cat "$TMP/demo.log" >&2
    echo "screenshots: the demo build failed" >&2
    exit 1
}

echo "screenshots: driving the UI under Xvfb ..."
status=0
timeout 1800 xvfb-run -a -s "-screen 0 1600x900x24" "$BLENDER" --factory-startup --enable-event-simulate \
    "$TMP/demo/demo.blend" --python "$ROOT/scripts/screenshots.py" -- "$OUT" --raw "$RAW" \
    --result "$TMP/result.json" >"$TMP/ui.log" 2>&1 || status=$?
cp "$TMP/ui.log" "$RAW/ui.log" 2>/dev/null || true
grep '^\[screenshots\]' "$TMP/ui.log" | grep -v '^\[screenshots\] drawn' || true
if grep -q '^Traceback' "$TMP/ui.log"; then
    grep -A12 '^Traceback' "$TMP/ui.log" >&2
    echo "screenshots: Blender printed a Python traceback (above)" >&2
    status=1
fi
if [ ! -f "$TMP/result.json" ]; then
    cat "$TMP/ui.log" >&2
    echo "screenshots: Blender ended (status $status) without a result" >&2
    exit 1
fi
"${PYTHON:-python3}" - "$TMP/result.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
bad = r["errors"] + r["draw_errors"]
for note in r["notes"]:
    print("screenshots: note: " + note)
for name, why in r["skipped"].items():
    print("screenshots: skipped %s: %s" % (name, why))
print("screenshots: %d pictures in %s (%.0f s); panel draws: %s"
      % (len(r["written"]), r["out"], r.get("seconds", 0), ", ".join("%s %d" % kv for kv in sorted(r["drawn"].items()))))
if bad:
    print("screenshots: FAILED: " + "; ".join(bad), file=sys.stderr)
    sys.exit(1)
PY
exit $status
