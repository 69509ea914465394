# SPDX-License-Identifier: GPL-3.0-or-later
"""The CLI end to end on the real horse gallop (SPEC §10.8, §10.10, similarity covariance).

Skipped with a message when the shared data folder or the compiled core is missing. The horse is
y-up with its body along z (tail at -z, head at +z). The sketches are drawn from its geometry: the
centre line of the body at the height of the slab centroids (y about 0.8) from the hind quarters to
the neck, a vertical line through the barrel, and a straight line from above the tail to the head.
Their radii are the largest vertex distance to the line (plus 5 %), so that each ROI is the whole
mesh: target vertex i then coincides with cage vertex i and the transfer must give the source back.
"""

import json
import math
import os
import tempfile
import unittest
from array import array

from sketch_transfer import jobfile, objio

from . import support

LINES = [
    [(0.0, 0.8, -0.75), (0.0, 0.8, -0.4), (0.0, 0.8, 0.0), (0.0, 0.95, 0.3), (0.0, 1.15, 0.55)],
    [(0.0, 0.1, -0.3), (0.0, 1.2, -0.3)],
    [(0.0, 0.9, -1.2), (0.0, 1.2, 0.7)],
]
FRAMES = 24


def _segment_distance(p, a, b):
    ab = [b[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    t = max(0.0, min(1.0, sum(x * y for x, y in zip(ab, ap)) / sum(x * x for x in ab)))
    return math.dist(p, [a[i] + t * ab[i] for i in range(3)])


def covering_radius(positions, line):
    return 1.05 * max(min(_segment_distance(v, line[i], line[i + 1]) for i in range(len(line) - 1))
                      for v in zip(positions[0::3], positions[1::3], positions[2::3]))


def rotation(axis, degrees):
    n = math.sqrt(sum(a * a for a in axis))
    x, y, z = (a / n for a in axis)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    C = 1 - c
    return [c + x * x * C, x * y * C - z * s, x * z * C + y * s,
            y * x * C + z * s, c + y * y * C, y * z * C - x * s,
            z * x * C - y * s, z * y * C + x * s, c + z * z * C]


class Similarity:
    """x -> s R x + t."""

    def __init__(self, s, R, t):
        self.s, self.R, self.t = s, R, t

    def point(self, p):
        R, s, t = self.R, self.s, self.t
        return [s * (R[3 * i] * p[0] + R[3 * i + 1] * p[1] + R[3 * i + 2] * p[2]) + t[i] for i in range(3)]

    def positions(self, flat):
        out = array("d")
        for i in range(0, len(flat), 3):
            out.extend(self.point(flat[i:i + 3]))
        return out


class HorseGallop(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = support.skip_without_data()
        support.skip_without_core()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.frame_paths = [os.path.join(cls.data, "horse-gallop", f"{i:04d}.obj") for i in range(1, FRAMES + 1)]
        cls.frames = [objio.read_obj(p) for p in cls.frame_paths]
        cls.rest = cls.frames[0]
        cls.diag = support.diagonal(cls.rest.positions)
        cls.radii = [covering_radius(cls.rest.positions, line) for line in LINES]

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def job(self, name, target, options, *, sim=None, frames=None, lines=LINES, keyframes="all"):
        """Writes a self-transfer job (optionally onto sim(horse)) and returns its path."""
        sim_point = sim.point if sim else (lambda p: list(p))
        scale = sim.s if sim else 1.0
        pairs = []
        for k, line in enumerate(lines):
            pair = {
                "name": f"line {k}",
                "source": "horse",
                "source_sketch": {"points": [list(p) for p in line], "mode": "as-is"},
                "target_sketch": {"points": [sim_point(p) for p in line], "mode": "as-is"},
                "source_radius": self.radii[k],
                "target_radius": scale * self.radii[k],
                "scale": scale,
            }
            if sim:
                pair["rotation"] = sim.R
            pairs.append(pair)
        job = {
            "format": jobfile.FORMAT,
            "target": {"mesh": target},
            "sources": [{"name": "horse", "frames": frames or self.frame_paths}],
            "pairs": pairs,
            "keyframes": keyframes,
            "options": options,
        }
        path = os.path.join(self.tmp.name, f"{name}.json")
        support.write_json(path, job)
        return path

    def run_job(self, path, name):
        out = os.path.join(self.tmp.name, f"out-{name}")
        code, _, stderr = support.run_cli("run", path, "--out", out, "--quiet")
        self.assertEqual(code, 0, stderr)
        return out

    def report(self, out):
        with open(os.path.join(out, "report.json")) as f:
            return json.load(f)

    def outputs(self, out, count):
        return [objio.read_obj(os.path.join(out, f"frame_{i:04d}.obj")).positions for i in range(count)]

    def worst(self, got, want, diag):
        return max(support.max_distance(g, w) for g, w in zip(got, want)) / diag

    def test_self_transfer(self):
        # the MVC path's exactness and its smoothing (the gradient transfer's: test_gradient_goals)
        target = self.frame_paths[0]
        # No smoothing: V^new(f) = P(f) to rounding (SPEC §10.10), through 3 ROIs, averaging and alignment.
        out = self.run_job(self.job("self-exact", target, {"transfer": "mvc", "eq52": False, "solver": "none"}), "self-exact")
        got = self.outputs(out, FRAMES)
        exact = self.worst(got, [f.positions for f in self.frames], self.diag)
        self.assertLess(support.max_distance(got[0], self.rest.positions), 1e-12 * self.diag)
        # With the paper's literal smoothing weights (UMFPACK): smoothing barely moves the result (SPEC §5.2).
        out = self.run_job(self.job("self-smooth", target, {"transfer": "mvc", "eq52": False, "solver": "umfpack",
                                                            "weighting": "literal"}), "self-smooth")
        smooth = self.worst(self.outputs(out, FRAMES), [f.positions for f in self.frames], self.diag)
        # With the default smoothing (CHOLMOD, normalized weights), which closes seams between parts: it
        # also resists the source's own non-rigid motion at the joints, by a bounded amount
        # (docs/smoothing.md: 3.3 % of the diagonal at the worst vertex when this was written).
        out = self.run_job(self.job("self-default", target, {"transfer": "mvc", "eq52": False}), "self-default")
        default = self.worst(self.outputs(out, FRAMES), [f.positions for f in self.frames], self.diag)
        # eq. (5.2) on (the paper's default, rest centre): how far does it move the result?
        out = self.run_job(self.job("self-eq52", target, {"transfer": "mvc", "eq52": True, "solver": "none"}), "self-eq52")
        eq52 = self.worst(self.outputs(out, FRAMES), [f.positions for f in self.frames], self.diag)
        print(f"\n  horse self-transfer, 3 whole-mesh pairs, {FRAMES} frames, max |output - source| / bbox diagonal:"
              f"\n    eq52 off, no smoothing      {exact:.2e}"
              f"\n    eq52 off, literal smoothing {smooth:.2e}"
              f"\n    eq52 off, default smoothing {default:.2e}"
              f"\n    eq52 rest, no smoothing     {eq52:.2e}")
        self.assertLess(exact, 1e-9)
        self.assertLess(smooth, 1e-4)
        self.assertLess(default, 0.05)
        self.assertGreater(default, 10 * smooth)  # the normalized weights do act
        self.assertTrue(math.isfinite(eq52))

    def test_similarity_transfer(self):
        # the MVC path (the gradient transfer's similarity invariance: test_gradient_goals)
        sim = Similarity(1.7, rotation((1.0, 2.0, 3.0), 40.0), (2.5, -1.0, 0.7))
        moved = sim.positions(self.rest.positions)
        target = os.path.join(self.tmp.name, "horse-moved.obj")
        objio.write_obj(target, moved, self.rest)
        diag = sim.s * self.diag  # the source's diagonal, scaled (an axis-aligned box is not rotation-invariant)
        out = self.run_job(self.job("sim-exact", target, {"transfer": "mvc", "eq52": False, "solver": "none"}, sim=sim), "sim-exact")
        got = self.outputs(out, FRAMES)
        err = self.worst(got, [sim.positions(f.positions) for f in self.frames], diag)
        # (5.2) and the alignment are similarity-covariant too: the eq52-on result is the same
        # similarity of the eq52-on self-transfer.
        keys = [0, 6, 12, 18]
        out_self = self.run_job(self.job("self-eq52-keys", self.frame_paths[0], {"transfer": "mvc", "solver": "none"},
                                         keyframes=keys), "self-eq52-keys")
        out_sim = self.run_job(self.job("sim-eq52-keys", target, {"transfer": "mvc", "solver": "none"}, sim=sim, keyframes=keys),
                               "sim-eq52-keys")
        err52 = self.worst(self.outputs(out_sim, len(keys)),
                           [sim.positions(p) for p in self.outputs(out_self, len(keys))], diag)
        print(f"\n  horse onto 1.7 x rotated 40 deg + translated copy, max error / bbox diagonal: eq52 off "
              f"{err:.2e}, eq52 rest vs similarity of the self-transfer {err52:.2e}")
        self.assertLess(err, 1e-9)
        self.assertLess(err52, 1e-9)

    def test_static_source_gives_the_rest_pose(self):
        sim = Similarity(0.6, rotation((0.0, 1.0, 0.0), -75.0), (-3.0, 0.25, 1.0))
        moved = sim.positions(self.rest.positions)
        target = os.path.join(self.tmp.name, "horse-static-target.obj")
        objio.write_obj(target, moved, self.rest)
        frames = [self.frame_paths[0]] * 4
        out = self.run_job(self.job("static", target, {}, sim=sim, frames=frames, lines=LINES[:1]), "static")
        diag = support.diagonal(moved)
        err = max(support.max_distance(p, moved) for p in self.outputs(out, 4)) / diag
        self.assertEqual(self.report(out)["transfer"], "gradient")  # the default
        print(f"\n  static source, default options: max |output - rest| / bbox diagonal {err:.2e}")
        self.assertLess(err, 1e-9)


if __name__ == "__main__":
    unittest.main()
