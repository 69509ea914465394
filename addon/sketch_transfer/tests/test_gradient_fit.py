# SPDX-License-Identifier: GPL-3.0-or-later
"""The gradient transfer's fit anchor (gradient_anchor "fit", issue #13.3 and #19): a placement that computes no MVC
row, on the unlike-shape cases of bench/quality.py, all key frames.

No row exists, so the report's rejected and fallback counts are 0 by construction (and weight_nonzeros is 0); what
is tested is that the placement without rows is as good as the MVC anchor's on these cases (the MVC anchor, the
default, measured on main f2ed7b7: horse -> camel 6.04 % mean edge distortion, 0 lagging, 0 edges > 3x; two-source
10.87 %, 5 lagging, 0 edges > 3x; cat -> lion 11.20 %, 7 sticking out, 2 lagging). The bounds are the fit anchor's
measured figures (docs/quality.md, "Placement without MVC rows") with a small margin: camel 5.89 %, 1 lagging;
two-source 10.71 %, 5 lagging; lion 11.20 %, 8 sticking out, 3 lagging (the lion is where it is not yet as good as
the MVC anchor)."""

import os
import sys
import unittest

from .support import REPO, skip_without_core, skip_without_data

sys.path.insert(0, os.path.join(REPO, "bench"))
import quality  # noqa: E402
import quality_cases  # noqa: E402

FIT = {"transfer": "gradient", "gradient_anchor": "fit"}


def _run(name):
    case = quality_cases.CASES[name]()
    if case is None:
        raise unittest.SkipTest(f"examples/{name} is missing")
    lc = quality.LoadedCase(case)
    r, _frames = quality.run_case(lc, FIT)
    return r


class FitAnchor(unittest.TestCase):
    def setUp(self):
        skip_without_core()

    def _no_rows(self, r):
        self.assertEqual(r["transfer"], "gradient")
        self.assertEqual(r["weight_nonzeros"], 0)
        self.assertEqual(r["rejected_rows"], 0)
        self.assertEqual(r["fallback_rows"], 0)
        for p in r["pairs"]:
            self.assertEqual((p["rejected_rows"], p["fallback_rows"]), (0, 0), p["name"])

    def test_horse_camel(self):
        skip_without_data("horse-gallop")
        skip_without_data("static", "camel-reference.obj")
        r = _run("horse-camel")
        self._no_rows(r)
        # measured 5.89 % (the MVC anchor 6.04 %), worst frame 8.38 %, 0 sticking out, 1 lagging, 0 edges > 3x
        self.assertLess(r["distortion"]["mean"], 0.0600)
        self.assertLess(r["distortion"]["worst"], 0.0860)
        self.assertEqual(r["sticking_out"]["count"], 0)
        self.assertLessEqual(r["lagging"]["count"], 2)
        self.assertLessEqual(r["stretch"]["edges_over_3x"], 1)

    def test_two_source(self):
        skip_without_data("horse-gallop")
        skip_without_data("cat-poses")
        skip_without_data("static", "camel-reference.obj")
        r = _run("two-source")
        self._no_rows(r)
        # measured 10.71 % (the MVC anchor 10.87 %; the surface anchor 14.09 % and 16 edges > 3x: the fit's per-frame
        # alignment of the pairs' placements closes the seams between the two sources)
        self.assertLess(r["distortion"]["mean"], 0.1085)
        self.assertEqual(r["sticking_out"]["count"], 0)
        self.assertLessEqual(r["lagging"]["count"], 6)
        self.assertLessEqual(r["stretch"]["edges_over_3x"], 1)

    def test_cat_lion(self):
        skip_without_data("cat-poses")
        skip_without_data("static", "lion-reference.obj")
        r = _run("cat-lion")
        self._no_rows(r)
        # measured 11.20 % (as the MVC anchor), worst pose 16.09 %, 8 sticking out and 3 lagging (the MVC anchor 7
        # and 2), 0 edges > 3x
        self.assertLess(r["distortion"]["mean"], 0.1140)
        self.assertLess(r["distortion"]["worst"], 0.1640)
        self.assertLessEqual(r["sticking_out"]["count"], 9)
        self.assertLessEqual(r["lagging"]["count"], 4)
        self.assertLessEqual(r["stretch"]["edges_over_3x"], 1)


if __name__ == "__main__":
    unittest.main()
