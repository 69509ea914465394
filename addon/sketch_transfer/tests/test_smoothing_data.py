# SPDX-License-Identifier: GPL-3.0-or-later
"""Real data: smoothing closes the seams between parts (issue 3, docs/smoothing.md), on the MVC path.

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
        # the smoothing stage is the MVC path's (the gradient transfer, the default, has none)
        cls.options = dict(job.get("options", {}), transfer="mvc")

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
        gradient = self.seam(transfer="gradient")
        print(f"\n  seam measure, horse -> camel, 8 pairs, MVC path: none {raw}, default smoothing {smoothed}, "
              f"literal {literal}; gradient transfer {gradient}")
        # the default smoothing: the worst boundary edge and the 99th percentile fall by more than 3x
        self.assertLess(smoothed["max"], raw["max"] / 3)
        self.assertLess(smoothed["p99"], raw["p99"] / 3)
        self.assertLess(smoothed["mean"], raw["mean"])
        # the gradient transfer (the default) has no seams to close: no worse than the smoothed MVC path
        # (measured: max 3.34 vs 3.85, p99 0.82 vs 1.77, mean 0.131 vs 0.185)
        for key in ("max", "p99", "mean"):
            self.assertLess(gradient[key], smoothed[key], key)
        # the paper's literal weights barely move anything (SPEC §5.2)
        self.assertAlmostEqual(literal["p99"], raw["p99"], delta=0.05 * raw["p99"])


if __name__ == "__main__":
    unittest.main()
