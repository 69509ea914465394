# SPDX-License-Identifier: GPL-3.0-or-later
"""examples/creature/: the README's command-line example that needs nothing outside the repository
(the demo's walker driving its cart beast, written out by examples/creature/make_job.py)."""

import json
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
        self.assertIn("valid (5 pairs, 12 key frames, 12 output frames)", err)

    def test_run_as_in_the_readme(self):
        support.skip_without_core()
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "creature")
            code, _, err = support.run_cli("run", JOB, "--out", out, "--quiet")
            self.assertEqual(code, 0, err)
            with open(os.path.join(out, "report.json")) as f:
                report = json.load(f)
            self.assertEqual(report["counts"]["target_vertices"], 3926)
            rest = objio.read_obj(os.path.join(support.REPO, "examples", "creature", "beast.obj")).positions
            frames = [objio.read_obj(os.path.join(out, "frame_%04d.obj" % i)).positions for i in range(12)]
        diag = support.diagonal(rest)
        # frame 0 is the walker's rest frame: the beast stays at rest (SPEC §10: identity at rest)
        self.assertLess(support.max_distance(frames[0], rest), 1e-6 * diag)
        # and it walks: its legs move by a visible fraction of its size during the cycle
        moved = max(support.max_distance(f, rest) for f in frames[1:])
        self.assertGreater(moved, 0.02 * diag)
        print(f"\n  creature example: rest error {support.max_distance(frames[0], rest) / diag:.1e} of the "
              f"diagonal, largest motion {moved / diag:.3f} of it", end="")


if __name__ == "__main__":
    unittest.main()
