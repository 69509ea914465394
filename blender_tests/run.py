#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Runs every blender_tests/test_*.py inside Blender, headless.

    python3 blender_tests/run.py [NAME ...]        # NAME filters files by substring

Blender is ``$BLENDER`` (which may be a command with arguments, e.g. a chroot wrapper), else
``blender`` on PATH; ``$SKETCH_TRANSFER_ADDON`` replaces the add-on folder (e.g. one holding a
``_sat.abi3.so`` built for another system's SuiteSparse). Each file runs as
``blender -b --factory-startup --python-exit-code 1 --python FILE -- --addon ADDON``; the file puts
ADDON (this repository's ``addon`` folder) on sys.path. Prints one line per file and a last line
"N passed, N failed" (test cases); exits non-zero when anything failed.
"""

import os
import re
import shlex
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
ADDON = os.environ.get("SKETCH_TRANSFER_ADDON") or os.path.join(ROOT, "addon")
TIMEOUT = 1200
SUMMARY = re.compile(r"^SKETCH_TRANSFER_TESTS passed=(\d+) failed=(\d+) skipped=(\d+)$", re.M)


def blender_command():
    env = os.environ.get("BLENDER")
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None and not os.path.exists(cmd[0]):
            sys.exit("BLENDER=%r: %s not found" % (env, cmd[0]))
        return cmd
    found = shutil.which("blender")
    if found is None:
        sys.exit("Blender not found: put it on PATH or set BLENDER=/path/to/blender")
    return [found]


def main(argv):
    blender = blender_command()
    files = sorted(f for f in os.listdir(HERE) if f.startswith("test_") and f.endswith(".py"))
    if argv:
        files = [f for f in files if any(a in f for a in argv)]
    passed = failed = skipped = 0
    for name in files:
        path = os.path.join(HERE, name)
        cmd = blender + ["-b", "--factory-startup", "--python-exit-code", "1", "--python", path,
                         "--", "--addon", ADDON]
        start = time.perf_counter()
        try:
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  timeout=TIMEOUT, errors="replace")
            output, code = proc.stdout, proc.returncode
        except subprocess.TimeoutExpired as e:
            output = (e.stdout or "") if isinstance(e.stdout, str) else ""
            output += "\n(timed out after %d s)" % TIMEOUT
            code = -1
        seconds = time.perf_counter() - start
        match = SUMMARY.findall(output)
        if match:
            p, f, s = (int(x) for x in match[-1])
        else:
            p, f, s = 0, 1, 0  # crashed before reporting
        if code != 0 and f == 0:
            f = 1
        passed, failed, skipped = passed + p, failed + f, skipped + s
        status = "ok" if f == 0 else "FAILED"
        print("%-34s %-6s %3d passed, %d failed, %d skipped (%.1f s)" % (name, status, p, f, s, seconds))
        if f or os.environ.get("VERBOSE"):
            lines = output.rstrip().splitlines()
            print("\n".join("    " + line for line in lines[-80:]))
    if skipped:
        print("(%d skipped)" % skipped)
    print("%d passed, %d failed" % (passed, failed))
    return 1 if failed or not files else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
