# SPDX-License-Identifier: GPL-3.0-or-later
"""Rebind only what changed (#15) on real data: horse gallop -> camel, the 8 pairs of
examples/horse-camel. After one pair's scale or target stroke changes, engine.bind(previous=...)
(the core's sat_transfer_rebind) reuses the other pairs (under the gradient transfer also their
correspondence searches) and gives every key frame bit for bit what a fresh bind gives, in both
transfers; the previous binding is consumed."""

import array
import copy
import os
import unittest

from sketch_transfer import engine, jobfile
from sketch_transfer.tests import support


class RebindHorseCamel(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()
        support.skip_without_data("horse-gallop")
        job = jobfile.load_job(os.path.join(support.REPO, "examples", "horse-camel", "job.json"))
        cls.job = job
        cls.loaded = jobfile.load_meshes(job)
        cls.target = engine.Mesh(cls.loaded.target.positions, cls.loaded.target.triangles)
        cls.sources = [engine.Mesh(cls.loaded.rest(s).positions, cls.loaded.rest(s).triangles)
                       for s in range(len(job.sources))]

    def frames(self, binding):
        out = []
        for t in self.job.keyframes:
            out.append(binding.frame([self.loaded.source_frames[s][t].positions
                                      for s in range(len(self.job.sources))]).tobytes())
        return out

    def check(self, transfer, change):
        options = dict(self.job.options, transfer=transfer)
        pairs = copy.deepcopy(self.job.pairs)
        first = engine.bind(self.target, self.sources, pairs, options)
        k = 3
        if change == "scale":
            pairs[k]["scale"] = 1.1 * first.pair_info(k)["scale"]
        else:  # the target stroke moved across its view direction (+x): 1 % of the camel's height
            sketch = dict(pairs[k]["target_sketch"])
            sketch["points"] = array.array("d", [c + (0.01 if i % 3 == 1 else 0.0)
                                                 for i, c in enumerate(sketch["points"])])
            pairs[k]["target_sketch"] = sketch
        partial = engine.bind(self.target, self.sources, pairs, options, previous=first)
        self.assertTrue(first.closed)  # consumed
        full = engine.bind(self.target, self.sources, pairs, options)
        self.assertEqual(full.reuse(), {"sketches": 0, "pairs": 0, "regions": False, "factor": False, "gradient": 0})
        reuse = partial.reuse()
        # every vertex of every key frame, bit for bit (the indices of those that differ: assertEqual's
        # diff of the frames' bytes would take minutes)
        a, b = self.frames(partial), self.frames(full)
        self.assertEqual(len(a), len(self.job.keyframes))
        self.assertEqual([i for i, (x, y) in enumerate(zip(a, b)) if x != y], [])
        return reuse

    def test_scale_mvc(self):
        reuse = self.check("mvc", "scale")
        self.assertEqual(reuse, {"sketches": 16, "pairs": 7, "regions": True, "factor": True, "gradient": 0})

    def test_scale_gradient(self):
        reuse = self.check("gradient", "scale")
        self.assertEqual((reuse["sketches"], reuse["pairs"], reuse["regions"]), (16, 7, True))
        self.assertEqual(reuse["gradient"], 7)  # the other pairs' searches (gradient.c, "Rebind")

    def test_stroke_mvc(self):
        reuse = self.check("mvc", "stroke")
        self.assertEqual(reuse["sketches"], 15)
        self.assertFalse(reuse["regions"])  # the split between the strokes is made again
        self.assertGreaterEqual(reuse["pairs"], 1)
        self.assertLessEqual(reuse["pairs"], 7)

    def test_stroke_gradient(self):
        reuse = self.check("gradient", "stroke")
        self.assertEqual(reuse["sketches"], 15)
        self.assertGreaterEqual(reuse["gradient"], reuse["pairs"])  # every pair whose map stayed
        self.assertLessEqual(reuse["gradient"], 7)


if __name__ == "__main__":
    unittest.main()
