# SPDX-License-Identifier: GPL-3.0-or-later
"""CI cannot go green on a skip (prerequisites.py): each missing prerequisite is run for real, in a
child process, once without CI (a skip naming what is missing and how to point at it) and once with
CI=true (a failure). Covered: the shared data (Python tests, C tests, Blender tests), a compiled core
that does not load, an engine that does not import, and a Blender version of the matrix that cannot
be set up."""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

from . import prerequisites, support

ABSENT = "/nonexistent/sketch-transfer-data"


def child_env(ci, **extra):
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "SAT_SHARED_DATA", prerequisites.ENV)}
    env.update(extra)
    if ci:
        env["CI"] = "true"
    env.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    return env


def run(cmd, env, cwd=None, timeout=600):
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout + r.stderr


def unittest_cmd(module):
    return [sys.executable, "-m", "unittest", "-v", f"sketch_transfer.tests.{module}"]


class PythonTests(unittest.TestCase):
    def test_missing_data_skips_then_fails_under_ci(self):
        env = dict(PYTHONPATH=support.PACKAGE_PARENT, SKETCH_TRANSFER_DATA=ABSENT)
        code, out = run(unittest_cmd("test_objio"), child_env(False, **env))
        self.assertEqual(code, 0, out[-3000:])
        self.assertIn(f"skipped 'shared data not found in {ABSENT} (set SKETCH_TRANSFER_DATA=", out)
        code, out = run(unittest_cmd("test_objio"), child_env(True, **env))
        self.assertNotEqual(code, 0, out[-3000:])
        self.assertIn("CI=true, so this is a failure, not a skip: shared data not found in " + ABSENT, out)

    def test_old_variable_still_points_at_the_data(self):
        data = support.skip_without_data()
        code, out = run([sys.executable, "-c", "from sketch_transfer.tests import prerequisites as p; "
                         "print(p.folder())"], child_env(True, PYTHONPATH=support.PACKAGE_PARENT,
                                                         SAT_SHARED_DATA=data))
        self.assertEqual((code, out.strip()), (0, data), out)

    def package_copy(self, tmp, breaks_engine=False):
        """A copy of the package without its compiled module (and optionally with an engine that
        raises on import)."""
        dst = os.path.join(tmp, "sketch_transfer")
        shutil.copytree(os.path.join(support.PACKAGE_PARENT, "sketch_transfer"), dst,
                        ignore=shutil.ignore_patterns("_sat*.so", "__pycache__"))
        if breaks_engine:
            with open(os.path.join(dst, "engine.py"), "a") as f:
                f.write("\nraise RuntimeError('engine broken on purpose by test_strict')\n")
        return tmp

    def test_core_that_does_not_load(self):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(PYTHONPATH=self.package_copy(tmp))
            code, out = run(unittest_cmd("test_engine"), child_env(False, **env))
            self.assertEqual(code, 0, out[-3000:])
            self.assertIn('skipped "compiled core not available: the compiled core (sketch_transfer/_sat.abi3.so) is missing', out)
            code, out = run(unittest_cmd("test_engine"), child_env(True, **env))
            self.assertNotEqual(code, 0, out[-3000:])
            self.assertIn("CI=true, so this is a failure, not a skip: compiled core not available", out)
            # test_sources2d once swallowed any engine error into a skip; now only a missing core skips
            code, out = run(unittest_cmd("test_sources2d"), child_env(True, **env))
            self.assertNotEqual(code, 0, out[-3000:])

    def test_engine_import_error_is_a_failure_without_ci_too(self):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(PYTHONPATH=self.package_copy(tmp, breaks_engine=True))
            code, out = run(unittest_cmd("test_sources2d"), child_env(False, **env))
            self.assertNotEqual(code, 0, out[-3000:])
            self.assertIn("engine broken on purpose by test_strict", out)
            self.assertNotIn("skipped", out)


class CTests(unittest.TestCase):
    def test_c_real_data_check(self):
        exe = os.path.join(support.REPO, "build", "test_mesh")
        if not os.access(exe, os.X_OK):
            self.skipTest(f"{exe} is not built (make build)")
        code, out = run([exe], child_env(False, SKETCH_TRANSFER_DATA=ABSENT), cwd=os.path.dirname(exe))
        self.assertEqual(code, 0, out[-3000:])
        self.assertIn(f"{ABSENT}/horse-gallop/0001.obj not found (shared data folder {ABSENT}; set "
                      "SKETCH_TRANSFER_DATA=", out)
        code, out = run([exe], child_env(True, SKETCH_TRANSFER_DATA=ABSENT), cwd=os.path.dirname(exe))
        self.assertNotEqual(code, 0, out[-3000:])
        self.assertIn("FAILED under CI=true", out)


class BlenderAndMatrix(unittest.TestCase):
    def test_matrix_version_that_cannot_be_set_up(self):
        script = os.path.join(support.REPO, "scripts", "test-matrix.sh")
        if not os.path.isfile(script):
            self.skipTest(f"{script} is absent (a copy of the package without scripts/, as sanitize.sh makes)")
        env = dict(SAT_HOST_BLENDER="/nonexistent/blender", SAT_MATRIX_VERSIONS="host",
                   SAT_MATRIX_LOGS=tempfile.mkdtemp(prefix="sat-strict-"))
        try:
            code, out = run(["bash", script], child_env(False, **env))
            self.assertEqual((code, out.strip()), (0, "blender (host /nonexistent/blender): SKIP "
                                                      "(no Blender at /nonexistent/blender)"))
            code, out = run(["bash", script], child_env(True, **env))
            self.assertEqual(code, 1, out)
            self.assertIn("FAIL (no Blender at /nonexistent/blender; a version that cannot be set up fails under "
                          "CI=true)", out)
        finally:
            shutil.rmtree(env["SAT_MATRIX_LOGS"], ignore_errors=True)

    def test_blender_test_without_data(self):
        blender = os.environ.get("BLENDER") or shutil.which("blender")
        if not blender:
            self.skipTest("no blender on PATH (the Blender tests themselves need one)")
        support.skip_without_core()
        runner = [sys.executable, os.path.join(support.REPO, "blender_tests", "run.py"), "test_horse_camel"]
        if not os.path.isfile(runner[1]):
            self.skipTest(f"{runner[1]} is absent (a copy of the package without blender_tests/)")
        env = dict(BLENDER=blender, SKETCH_TRANSFER_DATA=ABSENT)
        code, out = run(runner, child_env(False, **env))
        self.assertEqual(code, 0, out[-3000:])
        self.assertRegex(out, r"test_horse_camel\.py +ok +0 passed, 0 failed, [1-9]\d* skipped")
        code, out = run(runner, child_env(True, **env))
        self.assertNotEqual(code, 0, out[-3000:])
        self.assertRegex(out, r"test_horse_camel\.py +FAILED")


if __name__ == "__main__":
    unittest.main()
