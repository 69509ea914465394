# SPDX-License-Identifier: GPL-3.0-or-later
"""examples/creature/ is what examples/creature/make_job.py makes: the script is run here (in this
Blender, into a temporary folder) and its job.json, beast.obj and walker/*.obj are compared with the
committed ones, so a change to the demo scene or to the add-on's options that the example does not
follow fails here (the fix: rerun make_job.py, see its docstring)."""

import json
import os
import runpy
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402

EXAMPLE = os.path.join(support.ROOT, "examples", "creature")
# The committed files were made with Blender 3.4.1 (make_job.py): there they must be the same bytes. Other
# versions evaluate the rig and place the Inside strokes a little differently (measured on 4.3.2 and 5.2.2:
# up to MEASURED_ELSEWHERE); there every number must agree within TOLERANCE and everything else exactly.
MADE_WITH = (3, 4)
TOLERANCE = 1e-4  # the beast is 2.6 units long; a changed stroke, option or pose moves numbers by far more
MEASURED_ELSEWHERE = "1.2e-5 in job.json, 1e-6 in the meshes"


def obj_values(path):
    """An OBJ file as [line tokens], numbers as floats."""
    with open(path) as f:
        return [[float(t) if line.startswith("v ") and k else t for k, t in enumerate(line.split())]
                for line in f.read().splitlines()]


def deviation(a, b, where):
    """The largest difference between two decoded JSON values or token lists that agree in everything
    but their float values; raises AssertionError naming the first place where they differ otherwise."""
    if isinstance(a, dict) and isinstance(b, dict):
        if sorted(a) != sorted(b):
            raise AssertionError("%s: keys %s != %s" % (where, sorted(a), sorted(b)))
        return max([deviation(a[k], b[k], "%s.%s" % (where, k)) for k in a], default=0.0)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            raise AssertionError("%s: %d items != %d" % (where, len(a), len(b)))
        return max([deviation(x, y, "%s[%d]" % (where, i)) for i, (x, y) in enumerate(zip(a, b))], default=0.0)
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool) or \
            isinstance(b, float) and isinstance(a, int) and not isinstance(a, bool):
        return abs(a - b)
    if a != b or type(a) is not type(b):
        raise AssertionError("%s: %r != %r" % (where, a, b))
    return 0.0


class CreatureExampleAgreesWithItsScript(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        argv = sys.argv
        sys.argv = [argv[0], "--", "--out", cls.tmp.name]
        try:
            runpy.run_path(os.path.join(EXAMPLE, "make_job.py"), run_name="make_job")
        finally:
            sys.argv = argv

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_job_json_is_the_scripts(self):
        with open(os.path.join(EXAMPLE, "job.json")) as f:
            committed = f.read()
        with open(os.path.join(self.tmp.name, "job.json")) as f:
            made = f.read()
        worst = deviation(json.loads(committed), json.loads(made), "job.json")
        print("job.json: numbers within %.2g of make_job.py's (Blender %s)" % (worst, bpy.app.version_string))
        self.assertLess(worst, TOLERANCE, "job.json")
        if bpy.app.version[:2] == MADE_WITH:
            self.assertEqual(committed, made)

    def test_meshes_are_the_scripts(self):
        names = ["beast.obj"] + ["walker/" + n for n in sorted(os.listdir(os.path.join(EXAMPLE, "walker")))]
        made = ["beast.obj"] + ["walker/" + n for n in sorted(os.listdir(os.path.join(self.tmp.name, "walker")))]
        self.assertEqual(names, made)
        self.assertEqual(len(names), 13)
        worst = 0.0
        for name in names:
            a, b = os.path.join(EXAMPLE, name), os.path.join(self.tmp.name, name)
            worst = max(worst, deviation(obj_values(a), obj_values(b), name))
            if bpy.app.version[:2] == MADE_WITH:
                with open(a, "rb") as fa, open(b, "rb") as fb:
                    self.assertEqual(fa.read(), fb.read(), name)
        print("meshes: coordinates within %.2g of make_job.py's" % worst)
        self.assertLess(worst, TOLERANCE)


if __name__ == "__main__":
    support.run()
