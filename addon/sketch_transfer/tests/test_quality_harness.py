# SPDX-License-Identifier: GPL-3.0-or-later
"""The measuring stick itself (bench/quality_metrics.py, bench/quality_cases.py): each measure on a case whose
answer is known, so that a number in docs/quality.md means what it says."""

import math
import os
import random
import sys
import unittest
from array import array

from sketch_transfer import objio, shapes

from .support import REPO, skip_without_core, skip_without_data

sys.path.insert(0, os.path.join(REPO, "bench"))
import quality  # noqa: E402
import quality_cases  # noqa: E402
import quality_metrics as qm  # noqa: E402


def _tube():
    pos, tris = shapes.tube(0.2, 2.0, 20, 16)
    return pos, tris


def _rotation(axis, degrees):
    return quality_cases._rotation(axis, degrees)


class TestEdgeDistortion(unittest.TestCase):
    def test_rigid_motion_has_none(self):
        pos, tris = _tube()
        moved = qm.similar(pos, 1.0, _rotation((0.3, 1.0, -0.4), 73.0), (5.0, -2.0, 0.5))
        per_frame = qm.edge_distortion(pos, [moved, pos], qm.edges_of(tris))
        self.assertLess(per_frame[0], 1e-13)
        self.assertEqual(per_frame[1], 0.0)

    def test_uniform_scale_is_its_factor(self):
        pos, tris = _tube()
        grown = qm.similar(pos, 1.25, _rotation((0, 0, 1), 10.0), (0, 0, 0))
        self.assertAlmostEqual(qm.edge_distortion(pos, [grown], qm.edges_of(tris))[0], 0.25, places=12)

    def test_one_stretched_edge(self):
        # a single triangle whose vertex 2 moves: two of its three edges change by known amounts
        rest = array("d", [0, 0, 0, 1, 0, 0, 0, 1, 0])
        frame = array("d", [0, 0, 0, 1, 0, 0, 0, 2, 0])
        edges = qm.edges_of(array("i", [0, 1, 2]))
        expected = (0.0 + (2.0 - 1.0) + (math.sqrt(5.0) / math.sqrt(2.0) - 1.0)) / 3.0
        self.assertAlmostEqual(qm.edge_distortion(rest, [frame], edges)[0], expected, places=14)

    def test_edges_once_each(self):
        pos, tris = _tube()
        eu, ev = qm.edges_of(tris)
        # a closed genus-0 triangle mesh: E = 3F / 2
        self.assertEqual(len(eu), 3 * (len(tris) // 3) // 2)
        self.assertTrue(all(u < v for u, v in zip(eu, ev)))


class TestStickingOut(unittest.TestCase):
    def test_a_spike_is_counted_once(self):
        pos, tris = _tube()
        d = qm.diagonal(pos)
        edges = qm.edges_of(tris)
        frame = array("d", pos)
        spike = 3 * 170
        frame[spike] += 0.05 * d  # 5 % of the diagonal, outward in x
        count, per_frame, vertices = qm.sticking_out(pos, [pos, frame], edges, 0.03 * d)
        self.assertEqual((count, per_frame, vertices), (1, [0, 1], [170]))

    def test_rigid_motion_of_a_smooth_part_sticks_nothing_out(self):
        pos, tris = _tube()
        moved = qm.similar(pos, 1.0, _rotation((1, 0, 0), 40.0), (0.3, 0.0, -1.0))
        count, _per_frame, _ = qm.sticking_out(pos, [moved], qm.edges_of(tris), 0.03 * qm.diagonal(pos))
        self.assertEqual(count, 0)

    def test_a_turned_sharp_feature_is_flagged_but_rigid(self):
        # a tube with one vertex pulled out by 4 % of the diagonal (a sharp rest feature), then the whole mesh
        # turned by 120 degrees: the feature is off its ring's mean displacement by 2 sin(60) 4 % = 6.9 % (flagged)
        # and exactly where its ring's rigid motion takes it; a spike added after the turn is not
        pos, tris = _tube()
        d = qm.diagonal(pos)
        edges = qm.edges_of(tris)
        rest = array("d", pos)
        rest[3 * 170] += 0.04 * d
        turned = qm.similar(rest, 1.0, _rotation((0, 0, 1), 120.0), (0.1, 0.0, 0.0))
        count, _per_frame, vertices = qm.sticking_out(rest, [turned], edges, 0.03 * d)
        self.assertIn(170, vertices)
        nb = qm.neighbours_of(len(rest) // 3, edges)
        self.assertLess(qm.ring_rigid_residual(rest, turned, nb, 170), 1e-12 * d)

        def stuck(f, i, nb):
            m = [sum(f[3 * j + c] - rest[3 * j + c] for j in nb[i]) / len(nb[i]) for c in range(3)]
            return math.dist([f[3 * i + c] - rest[3 * i + c] for c in range(3)], m) > 0.03 * d
        self.assertEqual(qm.rigid_flags(rest, [turned], edges, vertices, stuck, 0.01 * d), vertices)
        spiked = array("d", turned)
        spiked[3 * 200 + 1] += 0.05 * d
        _c, _p, flagged = qm.sticking_out(rest, [spiked], edges, 0.03 * d)
        self.assertIn(200, flagged)
        self.assertNotIn(200, qm.rigid_flags(rest, [spiked], edges, flagged, stuck, 0.01 * d))
        self.assertGreater(qm.ring_rigid_residual(rest, spiked, nb, 200), 0.04 * d)

    def test_a_vertex_left_at_rest_lags(self):
        # the whole tube moves by 10 % of its diagonal but one vertex stays at rest: that one lags, nothing else
        pos, tris = _tube()
        d = qm.diagonal(pos)
        frame = qm.similar(pos, 1.0, _rotation((0, 0, 1), 0.0), (0.1 * d, 0.0, 0.0))
        frame[3 * 200:3 * 200 + 3] = pos[3 * 200:3 * 200 + 3]
        self.assertEqual(qm.lagging(pos, [frame], qm.edges_of(tris), 0.01 * d), (1, [200]))
        # where the whole mesh moves less than the floor, nothing counts
        small = qm.similar(pos, 1.0, _rotation((0, 0, 1), 0.0), (0.005 * d, 0.0, 0.0))
        small[3 * 200:3 * 200 + 3] = pos[3 * 200:3 * 200 + 3]
        self.assertEqual(qm.lagging(pos, [small], qm.edges_of(tris), 0.01 * d)[0], 0)

    def test_edge_stretch(self):
        pos, tris = _tube()
        edges = qm.edges_of(tris)
        worst, over = qm.edge_stretch(pos, [qm.similar(pos, 4.0, _rotation((1, 0, 0), 5.0), (0, 0, 0))], edges)
        self.assertAlmostEqual(worst, 4.0, places=12)
        self.assertEqual(over, len(edges[0]))
        self.assertEqual(qm.edge_stretch(pos, [pos], edges), (1.0, 0))

    def test_knn_graph_of_a_grid(self):
        # a 10 x 10 x 10 unit grid: with k = 6 every inner point links to its 6 axis neighbours (distance 1)
        pts = array("d")
        for i in range(10):
            for j in range(10):
                for k in range(10):
                    pts.extend((i, j, k))
        eu, ev = qm.knn_edges(pts, 6)
        lengths = [math.dist(pts[3 * u:3 * u + 3], pts[3 * v:3 * v + 3]) for u, v in zip(eu, ev)]
        self.assertEqual(sum(1 for x in lengths if abs(x - 1.0) < 1e-12), 3 * 9 * 100)  # every grid edge


class TestGroundTruthAndTips(unittest.TestCase):
    def test_error_of_a_known_offset(self):
        pos, _ = _tube()
        n = len(pos) // 3
        off = array("d", pos)
        off[0] += 0.3   # vertex 0 off by 0.3 in frame 1
        off[4] -= 0.01  # vertex 1 off by 0.01
        e = qm.ground_truth_error([pos, off], [pos, pos], 0.02)
        self.assertAlmostEqual(e["max"], 0.3, places=14)
        self.assertAlmostEqual(e["mean"], 0.31 / (2 * n), places=14)
        self.assertEqual((e["worst_vertex"], e["worst_frame"], e["vertices_over"]), (0, 1, 1))

    def test_tip_amplitude_of_a_circle(self):
        # the tip turns on a circle of radius 0.5 about the root, which itself moves: amplitude 0.5
        frames = []
        for f in range(12):
            a = 2 * math.pi * f / 12
            root = (3.0 * f, 1.0, -2.0)
            frames.append(array("d", [*root, root[0] + 0.5 * math.cos(a), root[1] + 0.5 * math.sin(a), root[2]]))
        self.assertAlmostEqual(qm.tip_amplitude(frames, 1, 0), 0.5, places=12)

    def test_barycentric_carry_follows_an_affine_map(self):
        pos, tris = _tube()
        rng = random.Random(7)
        tri_of, bary = array("i"), array("d")
        for _ in range(50):
            tri_of.append(rng.randrange(len(tris) // 3))
            u, v = rng.random(), rng.random()
            if u + v > 1:
                u, v = 1 - u, 1 - v
            bary.extend((1 - u - v, u, v))
        r = _rotation((0.2, 0.9, 0.1), 33.0)
        moved = qm.similar(pos, 1.7, r, (1.0, 2.0, 3.0))
        carried = qm.barycentric_carry(moved, tris, tri_of, bary)
        expected = qm.similar(qm.barycentric_carry(pos, tris, tri_of, bary), 1.7, r, (1.0, 2.0, 3.0))
        self.assertLess(max(abs(a - b) for a, b in zip(carried, expected)), 1e-12)


class TestRemeshGroundTruth(unittest.TestCase):
    """The remesh case's ground truth (the barycentric carry) reproduces the gallop exactly at the horse's own
    vertices: a vertex given as corner k of one of its triangles rides exactly with that vertex in every frame."""

    def test_carry_reproduces_the_source_at_its_vertices(self):
        data = skip_without_data()
        rest = objio.read_obj(os.path.join(data, "horse-gallop", "0001.obj"))
        tris = rest.triangles
        n = rest.vertex_count
        tri_of, bary = array("i", [0]) * n, array("d", [0.0]) * (3 * n)
        for t in range(len(tris) // 3):
            for k in range(3):
                v = tris[3 * t + k]
                tri_of[v] = t
                bary[3 * v:3 * v + 3] = array("d", [1.0 if c == k else 0.0 for c in range(3)])
        used = set(tris)
        for f in (1, 7, 19):
            frame = objio.read_obj(os.path.join(data, "horse-gallop", f"{f:04d}.obj")).positions
            carried = qm.barycentric_carry(frame, tris, tri_of, bary)
            for v in used:
                self.assertEqual(tuple(carried[3 * v:3 * v + 3]), tuple(frame[3 * v:3 * v + 3]))

    def test_similarity_case_maps_strokes_and_planes(self):
        # the similar case's transform of a point and of a direction, checked against the matrix itself
        s, t = quality_cases.SIMILARITY["scale"], quality_cases.SIMILARITY["shift"]
        r = _rotation(quality_cases.SIMILARITY["axis"], quality_cases.SIMILARITY["degrees"])
        p = quality_cases._similar_point([0.0, 0.0, 1.0], s, r, t)
        a = math.radians(30.0)
        self.assertLess(math.dist(p, [s * math.sin(a) + t[0], t[1], s * math.cos(a) + t[2]]), 1e-12)


class TestHarnessEndToEnd(unittest.TestCase):
    """bench/quality.py's run_case on a case built here: a bending tube transferred onto itself. With the options
    under which the MVC path is exact at the cage's own vertices (keep-centroid, no window, no alignment, no
    smoothing, eq. (5.2) off) the output is the source's frames, so the harness must report zero error and the
    source's own distortion as the target's."""

    def test_self_transfer_of_a_tube(self):
        skip_without_core()
        import tempfile
        pos, tris = _tube()
        with tempfile.TemporaryDirectory() as tmp:
            frames = [shapes.bend(pos, a, 2.0) for a in (0.0, 0.4, 0.9, 1.3)]
            for f, p in enumerate(frames):
                quality_cases.write_obj(os.path.join(tmp, f"src_{f:02d}.obj"), p, tris)
            quality_cases.write_obj(os.path.join(tmp, "target.obj"), pos, tris)
            job = {"format": "sketch-transfer-job/2", "target": {"mesh": os.path.join(tmp, "target.obj")},
                   "sources": [{"name": "tube", "frames": os.path.join(tmp, "src_*.obj")}],
                   "pairs": [{"name": "tail", "source_sketch": {"points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]]},
                              "target_sketch": {"points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]]},
                              "source_radius": 5.0, "target_radius": 5.0}],
                   "keyframes": "all"}
            case = quality_cases.Case("tube", job, "tube onto itself", truth=lambda keys: [frames[k] for k in keys])
            lc = quality.LoadedCase(case)
            options = dict(quality.OPTION_SETS["exact-eq52-off"])
            r, out = quality.run_case(lc, options)
        self.assertLess(r["truth"]["max"], 1e-9)
        self.assertEqual(r["truth"]["over_1pct"], 0.0)
        self.assertEqual(r["covered"], len(pos) // 3)
        self.assertEqual((r["rejected_rows"], r["fallback_rows"]), (0, 0))
        self.assertAlmostEqual(r["distortion"]["mean"], r["source_distortion"][0]["mean"], places=9)
        self.assertEqual(r["distortion"]["frames_averaged"], 3)  # the rest frame is left out
        # the bend turns the cap's rim by up to 75 degrees: its vertices leave their 1-ring's mean displacement by
        # more than 3 % in the source itself, and the same ones in the exact copy
        self.assertEqual(r["sticking_out"]["count"], r["source_distortion"][0]["sticking_out"])
        self.assertGreater(r["sticking_out"]["count"], 0)
        self.assertEqual(r["lagging"]["count"], 0)
        self.assertEqual(r["stretch"]["edges_over_3x"], 0)
        self.assertAlmostEqual(r["tips"]["tail"]["ratio"], 1.0, places=6)


if __name__ == "__main__":
    unittest.main()
