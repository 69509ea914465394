# SPDX-License-Identifier: GPL-3.0-or-later
"""Binding.mapped_source (the overlay's source ghost): a pair's source region at rest mapped into
target space by the bind's own map (SPEC §2.5). When the target and its stroke are the source and
its stroke moved by a similarity S(x) = s R x + d (with the pair's Rotation R, and the target radius
s times the source's), P^ = A^t(l) + s0 R (P - foot) is S(P) exactly (with the pair's Scale s): the ghost lies on the target."""

import math
import unittest
from array import array

from sketch_transfer import engine, shapes

from . import support


def similarity(positions, s, R, d):
    out = array("d")
    for i in range(0, len(positions), 3):
        x, y, z = positions[i:i + 3]
        out.extend(s * (R[3 * r] * x + R[3 * r + 1] * y + R[3 * r + 2] * z) + d[r] for r in range(3))
    return out


def rotation_z(degrees):
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


class MappedSource(unittest.TestCase):
    def setUp(self):
        support.skip_without_core()
        self.pos, self.tris = shapes.tube(0.2, 2.0, 12, 12)
        self.line = array("d", [c for i in range(6) for c in (0.0, 0.4 * i, 0.0)])

    def check(self, s, degrees, d, options, scale):
        R = rotation_z(degrees)
        target = similarity(self.pos, s, R, d)
        pair = {"source_sketch": {"points": self.line}, "target_sketch": {"points": similarity(self.line, s, R, d)},
                "source_radius": 0.5, "target_radius": 0.5 * s, "rotation": list(R)}
        pair["scale"] = scale
        b = engine.bind(engine.Mesh(target, self.tris), [engine.Mesh(self.pos, self.tris)], [pair], options)
        mapped = b.mapped_source(0)
        roi = b.roi(0, "source")
        members = [v for v, m in enumerate(roi) if m]
        self.assertEqual(len(mapped), 3 * len(members))
        self.assertEqual(len(members), b.pair_info(0)["source_roi_count"])
        self.assertGreater(len(members), len(self.pos) // 6)
        want = similarity(array("d", [c for v in members for c in self.pos[3 * v:3 * v + 3]]), s, R, d)
        err = support.max_distance(mapped, want)
        self.assertLess(err, 1e-9, "s %g, %g degrees, %s: %g" % (s, degrees, options, err))
        b.close()
        return mapped, want

    def test_a_similarity_maps_the_region_onto_the_target(self):
        for options in ({"transfer": "mvc"}, {"transfer": "gradient"}, {"regions": "radius"}):
            # an explicit Scale: the automatic one compares PCA boxes, whose two minor axes are
            # arbitrary within a round tube's cross-section (not similarity-exact, 1e-4 here)
            self.check(1.5, 30.0, (2.0, -1.0, 0.5), options, 1.5)
            self.check(0.7, -75.0, (0.0, 3.0, 0.0), options, 0.7)

    def test_the_scale_and_rotation_move_the_ghost(self):
        # a wrong Rotation or Scale puts the ghost off the target: that is what it is for
        R = rotation_z(40.0)
        target = similarity(self.pos, 1.0, R, (1.0, 0.0, 0.0))
        pair = {"source_sketch": {"points": self.line},
                "target_sketch": {"points": similarity(self.line, 1.0, R, (1.0, 0.0, 0.0))},
                "source_radius": 0.5, "target_radius": 0.5}
        b = engine.bind(engine.Mesh(target, self.tris), [engine.Mesh(self.pos, self.tris)], [pair])
        mapped = b.mapped_source(0)
        members = [v for v, m in enumerate(b.roi(0, "source")) if m]
        on_target = similarity(array("d", [c for v in members for c in self.pos[3 * v:3 * v + 3]]), 1.0, R,
                               (1.0, 0.0, 0.0))
        self.assertGreater(support.max_distance(mapped, on_target), 0.1)  # no Rotation: offsets keep the source's turn
        with self.assertRaises(engine.EngineError):
            b.mapped_source(1)


if __name__ == "__main__":
    unittest.main()
