# SPDX-License-Identifier: GPL-3.0-or-later
"""The gradient-domain transfer on unlike shapes (issue #13 goal 3, #14's clean lion): the spikes it had, caught.

- cat poses -> lion (examples/cat-lion, strokes only): a lion hind-leg triangle took a cat sliver (shape quality
  0.03) whose gradient stretched 52 times, and the hind leg grew a spike 18 times its rest edge length.
- gallop -> Cyberware scan (examples/horse-cyberware): the scan's normals face inwards, so the correspondence took
  the far side of a leg for 82 % of the triangles, and frame 18 had a needle out of the belly.
- both: target triangles far off the mapped surface took unrelated nearest triangles (now a patch's average).
- cat -> lion, pose 4: neighbouring belly triangles took cat belly triangles turned by 30 and by 100 degrees
  (the cat's folded belly unfolding), and the mismatch integrated into two creases along the belly: 4 edges over
  3 x their rest. The gradient field is now low-passed over the target where the pairs only resemble their
  sources (gradient.c smooth_gradients).

The bounds are what the fixed code reaches, with a margin (docs/quality.md, "Unlike shapes under the gradient
transfer"). The job's options are pinned to the gradient transfer, whatever the default."""

import os
import sys
import unittest

from .support import REPO, skip_without_core, skip_without_data

sys.path.insert(0, os.path.join(REPO, "bench"))
import quality  # noqa: E402
import quality_cases  # noqa: E402
import quality_metrics as qm  # noqa: E402

from sketch_transfer import engine  # noqa: E402

GRADIENT = {"transfer": "gradient"}
LION_SPIKE_EDGE = (4448, 4453)  # the lion's inner right thigh: 18.3 x its rest length at pose 3 before the fix


def _loaded(name, keyframes=None):
    case = quality_cases.CASES[name]()
    if case is None:
        raise unittest.SkipTest(f"examples/{name} is missing")
    if keyframes is not None:
        case.job = dict(case.job, keyframes=keyframes)
    return quality.LoadedCase(case)


class CatLion(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        skip_without_core()
        skip_without_data("cat-poses")
        skip_without_data("static", "lion-reference.obj")
        cls.lc = _loaded("cat-lion")
        cls.r, cls.frames = quality.run_case(cls.lc, GRADIENT)

    def test_no_spike(self):
        # measured: longest edge 2.4 x its rest (18.3 before the sliver bar, 3.16 before the low-pass), no edge
        # over 3 x (74, then 4: #14's goal)
        self.assertLess(self.r["stretch"]["max"], 2.7)
        self.assertEqual(self.r["stretch"]["edges_over_3x"], 0)
        u, v = LION_SPIKE_EDGE
        X = self.lc.target.positions
        rest = qm._lengths(X, [u], [v])[0]
        for i, y in enumerate(self.frames):
            self.assertLess(qm._lengths(y, [u], [v])[0], 2.0 * rest, f"pose {self.lc.job.keyframes[i]}")

    def test_distortion(self):
        # measured: mean 11.2 % (14.4 %, then 11.5 % before the low-pass; goal: the cat poses' own 12.0 %), worst
        # pose 16.0 % (16.2 %; goal 18.0 %)
        self.assertLess(self.r["distortion"]["mean"], 0.1145)
        self.assertLess(self.r["distortion"]["worst"], 0.1635)

    def test_nothing_sticks_out_but_turned_features(self):
        # measured: 7 vertices off their 1-ring's mean displacement by > 3 % of the diagonal (10 before the
        # low-pass), 4 of them within 1 % of their 1-ring's rigid motion (sharp rest features turned by 84-136
        # degrees: no change of shape); the other 3 on the belly stretched 4 x in pose 4 (7 before). Both lagging
        # vertices move with their ring's rigid motion (near the axis of its turn)
        so, lag = self.r["sticking_out"], self.r["lagging"]
        self.assertLessEqual(so["count"], 7)
        self.assertLessEqual(so["count"] - so["rigid"], 3)
        self.assertLessEqual(lag["count"], 2)
        self.assertEqual(lag["count"] - lag["rigid"], 0)

    def test_reversed_winding_changes_nothing(self):
        # the correspondence compares normals by each pair's facing: a lion wound the other way gives the same lion
        lc = _loaded("cat-lion", keyframes=[4])
        t = lc.loaded.target.triangles
        flipped = [t[3 * j + c] for j in range(len(t) // 3) for c in (0, 2, 1)]
        lc.target = engine.Mesh(lc.target.positions, flipped)
        _r, frames = quality.run_case(lc, GRADIENT)
        index = self.lc.job.keyframes.index(4)
        self.assertLess(max(abs(a - b) for a, b in zip(frames[0], self.frames[index])), 1e-9)


class Cyberware(unittest.TestCase):
    def test_frame_18_has_no_needle(self):
        skip_without_core()
        skip_without_data("horse-gallop")
        skip_without_data("static", "cyberware-horse.obj")
        lc = _loaded("horse-cyberware", keyframes=[18])
        r, _frames = quality.run_case(lc, GRADIENT)
        # measured: no edge over 3 x its rest at frame 18 (285 before the fix; 363 over the gallop)
        self.assertEqual(r["stretch"]["edges_over_3x"], 0)
        self.assertLess(r["stretch"]["max"], 3.0)


if __name__ == "__main__":
    unittest.main()
