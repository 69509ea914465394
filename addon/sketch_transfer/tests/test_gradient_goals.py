# SPDX-License-Identifier: GPL-3.0-or-later
"""Issue #13's goals 1 and 2 for the gradient-domain transfer, on the remeshed self-transfer of bench/quality_cases.py
(horse gallop onto a Blender voxel remesh of its rest pose, ground truth by barycentric carrying): the error against
the truth (with strokes, radii and planes, and with strokes only), and the same job under a similarity; both data
terms (gradient_anchor "mvc", the default, and "surface", which computes no MVC row). Every 6th key frame (4 of 24)
to keep the run short; docs/quality.md has the full-run numbers. The remesh is built with Blender once and cached in build/quality."""

import os
import shutil
import sys
import unittest

from . import prerequisites
from .support import REPO, skip_without_core, skip_without_data

sys.path.insert(0, os.path.join(REPO, "bench"))
import quality  # noqa: E402
import quality_cases  # noqa: E402

# the defaults (transfer "gradient", regions "split"); the surface anchor is the same but without MVC rows
DEFAULT = {}
SURFACE = {"gradient_anchor": "surface"}


def _remesh_available():
    cache = quality_cases.default_cache()
    cached = os.path.isdir(cache) and any(n.startswith("horse-remesh-") and n.endswith(".json")
                                          for n in os.listdir(cache))
    return cached or shutil.which(os.environ.get("BLENDER", "blender")) is not None


class RemeshedSelfTransfer(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        skip_without_core()
        skip_without_data("horse-gallop")
        if not _remesh_available():
            prerequisites.unavailable("Blender is needed once to build the remeshed horse (bench/quality_cases.py)")
        remesh = quality_cases.remeshed_horse()
        cls.remesh = quality.LoadedCase(remesh, every=6)
        cls.auto = quality.LoadedCase(quality_cases.remeshed_horse_auto(base=remesh), every=6)
        cls.similar = quality.LoadedCase(quality_cases.similar_horse(base=remesh), every=6)
        cls.results = {}

    def run_case(self, name, options):
        key = (name, tuple(sorted(options.items())))
        if key not in self.results:
            self.results[key] = quality.run_case(getattr(self, name), options)
        return self.results[key]

    def check_truth(self, r):
        # goal 13.1: worst <= 0.1 %, mean <= 0.01 % of the diagonal. Met: on all 24 frames 0.083 % / 0.0028 %
        # (remesh) and 0.075 % / 0.0030 % (strokes only); on these 4 frames 0.083 / 0.0023 and 0.071 / 0.0025,
        # both anchors (docs/quality.md). Held to that plus a margin, so that a regression fails: the code before
        # the map's offset fit gave 0.33 % / 0.0039 % and 0.34 % / 0.0051 % here
        self.assertLess(r["truth"]["max"], 9e-4)
        self.assertLess(r["truth"]["mean"], 3e-5)
        self.assertEqual(r["truth"]["over_1pct"], 0.0)

    def test_goal1_remesh(self):
        r, _frames = self.run_case("remesh", DEFAULT)
        self.assertEqual(r["transfer"], "gradient")
        self.check_truth(r)

    def test_goal1_remesh_auto(self):
        r, _frames = self.run_case("auto", DEFAULT)
        self.check_truth(r)

    def test_goal1_surface_anchor_has_no_rows(self):
        for name in ("remesh", "auto"):
            r, _frames = self.run_case(name, SURFACE)
            self.check_truth(r)
            self.assertEqual((r["rejected_rows"], r["fallback_rows"]), (0, 0))
            self.assertEqual(r["weight_nonzeros"], 0)

    def test_goal2_similarity_invariance(self):
        _r, frames = self.run_case("remesh", DEFAULT)
        r, _ = quality.run_case(self.similar, DEFAULT, reference_frames=frames)
        self.assertLess(r["similarity"]["max"], 1e-9)


if __name__ == "__main__":
    unittest.main()
