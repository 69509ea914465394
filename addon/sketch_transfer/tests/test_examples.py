# SPDX-License-Identifier: GPL-3.0-or-later
"""examples/creature/: the README's command-line example that needs nothing outside the repository
(the demo's walker driving its cart beast, written out by examples/creature/make_job.py)."""

import json
import math
import os
import tempfile
import unittest

from sketch_transfer import objio

from . import support

JOB = os.path.join(support.REPO, "examples", "creature", "job.json")


class CreatureExample(unittest.TestCase):
    def test_check_needs_no_outside_file(self):
        with open(JOB) as f:
            job = json.load(f)
        self.assertEqual(job["target"]["mesh"], "beast.obj")
        self.assertEqual(job["sources"][0]["frames"], "walker/*.obj")
        self.assertNotIn("shared", json.dumps(job))
        code, _, err = support.run_cli("check", JOB)
        self.assertEqual(code, 0, err)
        # the demo's own options as the add-on binds them (make_job.py), so transfer "gradient" as in the demo;
        # blender_tests/test_creature_example.py checks that make_job.py writes exactly this job
        self.assertIn("valid (5 pairs, 12 key frames, 12 output frames; transfer 'gradient': set in the job's "
                      "options)", err)

    def run_job(self, job, tmp, name):
        out = os.path.join(tmp, name)
        code, _, err = support.run_cli("run", job, "--out", out, "--quiet")
        self.assertEqual(code, 0, err)
        with open(os.path.join(out, "report.json")) as f:
            report = json.load(f)
        frames = [objio.read_obj(os.path.join(out, "frame_%04d.obj" % i)).positions for i in range(12)]
        return report, frames

    def test_run_as_in_the_readme(self):
        support.skip_without_core()
        rest = objio.read_obj(os.path.join(support.REPO, "examples", "creature", "beast.obj")).positions
        diag = support.diagonal(rest)
        with tempfile.TemporaryDirectory() as tmp:
            report, frames = self.run_job(JOB, tmp, "creature")
            with open(JOB) as f:
                job = json.load(f)
            job["options"]["transfer"] = "mvc"
            mvc_job = os.path.join(tmp, "job-mvc.json")
            # the copy's paths are relative to the example folder
            job["target"]["mesh"] = os.path.join(os.path.dirname(JOB), job["target"]["mesh"])
            job["sources"][0]["frames"] = os.path.join(os.path.dirname(JOB), job["sources"][0]["frames"])
            with open(mvc_job, "w") as f:
                json.dump(job, f)
            mvc_report, mvc_frames = self.run_job(mvc_job, tmp, "creature-mvc")
        c = report["counts"]
        self.assertEqual(c["target_vertices"], 3926)
        self.assertEqual((report["transfer"], mvc_report["transfer"]), ("gradient", "mvc"))
        # frame 0 is the walker's rest frame: the beast stays at rest (SPEC §10: identity at rest), under the
        # gradient transfer (the job as written; its regions "radius" and fill "rest" keep every vertex no region
        # covers at rest) and on the MVC path to rounding
        self.assertLess(support.max_distance(mvc_frames[0], rest), 1e-6 * diag)
        self.assertLess(support.max_distance(frames[0], rest), 1e-9 * diag)
        # and it walks: its legs move by a visible fraction of its size during the cycle
        for name, fr in (("gradient", frames), ("mvc", mvc_frames)):
            moved = max(support.max_distance(f, rest) for f in fr[1:])
            self.assertGreater(moved, 0.02 * diag, name)
            print(f"\n  creature example ({name}): rest error {support.max_distance(fr[0], rest) / diag:.1e} of the "
                  f"diagonal, largest motion {moved / diag:.3f} of it", end="")


if __name__ == "__main__":
    unittest.main()
