# SPDX-License-Identifier: GPL-3.0-or-later
"""Real data: smoothing closes the seams between parts (issue 3, docs/smoothing.md).

Horse gallop -> camel with the 8 pairs of examples/horse-camel/job.json, horse frames 5 and 9: the seam
measure (edge-length distortion along ROI boundaries, metrics.seam_measure) with the default smoothing
must be well below the unsmoothed result's, and the paper's literal weights must leave it as it was.
"""
import json
import os
import unittest

from sketch_transfer import engine, metrics, objio
from sketch_transfer.tests import support

HERE = os.path.dirname(os.path.abspath(__file__))
JOB = os.path.join(HERE, "..", "..", "..", "examples", "horse-camel", "job.json")


class SeamsOnRealData(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        data = support.skip_without_data()
        support.skip_without_core()
        with open(JOB, encoding="utf-8") as f:
            job = json.load(f)
        cls.target = objio.read_obj(os.path.join(data, "static", "camel-reference.obj"))
        cls.frames = [objio.read_obj(os.path.join(data, "horse-gallop", f"{i:04d}.obj")) for i in (1, 5, 9)]
        cls.pairs = [dict(p, source=0) for p in job["pairs"]]
        cls.options = job.get("options", {})

    def seam(self, **options):
        binding = engine.bind(engine.Mesh(self.target.positions, self.target.triangles),
                              [engine.Mesh(self.frames[0].positions, self.frames[0].triangles)],
                              self.pairs, dict(self.options, **options))
        outs = [binding.frame([f.positions]) for f in self.frames[1:]]
        masks = [binding.roi(k, 1) for k in range(len(self.pairs))]
        return metrics.seam_measure(self.target.positions, outs, self.target.triangles, masks)["worst"]

    def test_smoothing_closes_seams(self):
        raw = self.seam(solver="none")
        smoothed = self.seam()
        literal = self.seam(solver="umfpack", weighting="literal")
        print(f"\n  seam measure, horse -> camel, 8 pairs: none {raw}, default {smoothed}, literal {literal}")
        # the default smoothing: the worst boundary edge and the 99th percentile fall by more than 3x
        self.assertLess(smoothed["max"], raw["max"] / 3)
        self.assertLess(smoothed["p99"], raw["p99"] / 3)
        self.assertLess(smoothed["mean"], raw["mean"])
        # the paper's literal weights barely move anything (SPEC §5.2)
        self.assertAlmostEqual(literal["p99"], raw["p99"], delta=0.05 * raw["p99"])


if __name__ == "__main__":
    unittest.main()
