# SPDX-License-Identifier: GPL-3.0-or-later
"""The one compiled module (limited API 3.10, ``_sat.abi3.so``) under every CPython 3.10-3.13 of the
machine: each interpreter, in its own process, imports the package from ``addon/``, checks that it
loaded this build's ``_sat.abi3.so``, and runs one small transfer whose answer is known (a translated
source moves a self-bound target by the same translation, SPEC §10.9).

Interpreters: ``$SKETCH_TRANSFER_PYTHONS`` (paths separated by ':'; each one must exist and pass), or
else every ``python3.10`` .. ``python3.13`` found in pyenv (``$PYENV_ROOT``, default ~/.pyenv) and on
PATH. Official Blender builds bundle Python 3.10 (Blender 3.4-4.0), 3.11 (4.1-5.0) and 3.13 (5.1+).
"""

import glob
import json
import os
import shutil
import subprocess
import unittest

from . import support

MINORS = (10, 11, 12, 13)

CHILD = r"""
import json, math, sys
from array import array
from sketch_transfer import engine, _sat

def tube(radius, length, rings, segments):
    pos, tri = array("d"), array("i")
    for r in range(rings):
        y = length * r / (rings - 1)
        for s in range(segments):
            a = 2.0 * math.pi * s / segments
            pos.extend((radius * math.cos(a), y, radius * math.sin(a)))
    for r in range(rings - 1):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            tri.extend((a, b, a + segments, b, b + segments, a + segments))
    return engine.Mesh(pos, tri)

mesh = tube(0.2, 2.0, 10, 12)
line = {"points": [[0.0, 2.0 * i / 4, 0.0] for i in range(5)]}
pair = {"source_sketch": line, "target_sketch": line, "source_radius": 0.6, "target_radius": 0.6}
binding = engine.bind(mesh, [mesh], [pair])
moved = array("d", mesh.positions)
for i in range(0, len(moved), 3):
    moved[i] += 0.1
out = binding.frame([moved])
err = max(abs(a - b) for a, b in zip(out, moved))
print(json.dumps({"python": sys.version.split()[0], "abi3": sys.implementation.cache_tag,
                  "module": _sat.__file__, "vertices": len(out) // 3, "max_error": err}))
"""


def _version_of(python):
    try:
        r = subprocess.run([python, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                           capture_output=True, text=True, timeout=60)
    except OSError:
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def interpreters():
    """(list of interpreter paths, whether they were given explicitly, where it looked)."""
    given = os.environ.get("SKETCH_TRANSFER_PYTHONS")
    if given:
        return [p for p in given.split(":") if p], True, "$SKETCH_TRANSFER_PYTHONS"
    root = os.environ.get("PYENV_ROOT") or os.path.expanduser("~/.pyenv")
    found, seen = [], set()
    for minor in MINORS:
        candidates = sorted(glob.glob(os.path.join(root, "versions", f"3.{minor}.*", "bin", "python3")))
        on_path = shutil.which(f"python3.{minor}")
        if on_path:
            candidates.append(on_path)
        for c in candidates:
            if _version_of(c) == f"3.{minor}":
                real = os.path.realpath(c)
                if real not in seen:
                    seen.add(real)
                    found.append(c)
                break
    return found, False, f"{os.path.join(root, 'versions')} and PATH (python3.10 .. python3.13)"


class EveryPython(unittest.TestCase):
    def test_import_and_transfer(self):
        support.skip_without_core()
        pythons, explicit, where = interpreters()
        if not pythons:
            raise unittest.SkipTest(f"no CPython 3.10-3.13 found in {where}; set SKETCH_TRANSFER_PYTHONS "
                                    "to a ':'-separated list of interpreters to test")
        module = os.path.join(support.PACKAGE_PARENT, "sketch_transfer", "_sat.abi3.so")
        env = dict(os.environ, PYTHONPATH=support.PACKAGE_PARENT, PYTHONDONTWRITEBYTECODE="1")
        minors = set()
        for python in pythons:
            with self.subTest(python=python):
                self.assertTrue(os.path.exists(python), f"{python}: no such interpreter")
                r = subprocess.run([python, "-c", CHILD], capture_output=True, text=True, env=env, timeout=300)
                self.assertEqual(r.returncode, 0, f"{python}:\n{r.stderr[-3000:]}")
                got = json.loads(r.stdout.strip().splitlines()[-1])
                self.assertEqual(os.path.realpath(got["module"]), os.path.realpath(module))
                self.assertEqual(got["vertices"], 120)
                self.assertLess(got["max_error"], 1e-9, got)
                minors.add(tuple(int(x) for x in got["python"].split(".")[:2]))
                print(f"\n  {python}: Python {got['python']} loads _sat.abi3.so; translated self-transfer "
                      f"max error {got['max_error']:.1e}", end="")
        if not explicit:
            missing = [f"3.{m}" for m in MINORS if (3, m) not in minors]
            if missing:
                print(f"\n  not found here, not tested: Python {', '.join(missing)}", end="")


if __name__ == "__main__":
    unittest.main()
