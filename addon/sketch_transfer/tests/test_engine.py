# SPDX-License-Identifier: GPL-3.0-or-later
"""The engine and the compiled module on small generated meshes (tubes): invariants of SPEC §10 seen
through the Python API, progress and cancellation, errors, buffers. Skipped without the core."""

import math
import unittest
from array import array

from sketch_transfer import engine, shapes

from . import support


def tube_mesh(radius, length, rings, segments, x=0.0):
    return engine.Mesh(*shapes.tube(radius, length, rings, segments, x))


def axis_pair(length_s, length_t, x_t=0.0, **extra):
    pair = {
        "source_sketch": {"points": [[0.0, length_s * i / 4, 0.0] for i in range(5)]},
        "target_sketch": {"points": [[x_t, length_t * i / 4, 0.0] for i in range(5)]},
        "source_radius": 0.6, "target_radius": 0.7,
    }
    pair.update(extra)
    return pair


def translated(positions, t):
    out = array("d", positions)
    for i in range(0, len(out), 3):
        out[i] += t[0]
        out[i + 1] += t[1]
        out[i + 2] += t[2]
    return out


class EngineOnTubes(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()
        cls.source = tube_mesh(0.2, 2.0, 10, 12)
        cls.target = tube_mesh(0.3, 2.0, 14, 16, x=1.0)
        cls.diag = cls.target.diagonal()

    def bind(self, options=None, **pair_extra):
        return engine.bind(self.target, [self.source], [axis_pair(2.0, 2.0, 1.0, **pair_extra)], options)

    def test_static_source_gives_the_rest_pose(self):
        # SPEC §10.8: with every energy zero at Y = X, smoothing returns X; without it, X exactly. The
        # default (the gradient transfer) and the MVC path with and without smoothing.
        for options in ({}, {"transfer": "mvc"}, {"transfer": "mvc", "solver": "none"},
                        {"transfer": "mvc", "solver": "cholmod", "eq52": "deformed", "align": "anchor-first"}):
            with self.subTest(options=options):
                b = self.bind(options)
                out = b.frame([self.source.positions])
                err = support.max_distance(out, self.target.positions)
                self.assertLess(err, 1e-10 * self.diag, f"{options}: {err}")
                b.close()

    def test_translation_is_reproduced(self):
        # SPEC §10.9: equal sketch lengths (R_len = 1), scale 1, one ROI covering the target.
        t = (0.3, -0.2, 0.5)
        for options in ({"transfer": "mvc", "solver": "none"}, {"transfer": "mvc"}, {}):
            with self.subTest(options=options):
                b = self.bind(options, scale=1.0)
                info = b.info()
                self.assertEqual(info["covered_vertex_count"], self.target.vertex_count)
                out = b.frame([translated(self.source.positions, t)])
                err = support.max_distance(out, translated(self.target.positions, t))
                self.assertLess(err, 1e-9 * self.diag, f"{options}: {err}")

    def test_displacement_scales_with_the_sketch_length_ratio(self):
        # (5.1), displacement reading: a target sketch 1.5 x as long moves 1.5 x as far (eq52 off); the
        # gradient transfer (the default) scales the carried translation the same way.
        long_target = tube_mesh(0.3, 3.0, 14, 16, x=1.0)
        for options in ({"transfer": "mvc", "solver": "none", "eq52": "off"}, {}):
            with self.subTest(options=options):
                b = engine.bind(long_target, [self.source],
                                [axis_pair(2.0, 3.0, 1.0, scale=1.0, target_radius=0.8)], options)
                self.assertEqual(b.info()["transfer"], options.get("transfer", "gradient"))
                t = (0.0, 0.0, 0.4)
                out = b.frame([translated(self.source.positions, t)])
                err = support.max_distance(out, translated(long_target.positions, (0.0, 0.0, 0.6)))
                self.assertLess(err, 1e-9)
                p = b.pair_info(0)
                self.assertAlmostEqual(p["target_length"] / p["source_length"], 1.5, places=9)

    def test_inbetween_is_the_linear_blend_without_smoothing(self):
        # SPEC §6 / §10.12: corrected eq. (12) is lerp(Q_a, Q_b, t); nothing after it moves a
        # single-ROI, eq52-off, unsmoothed result (the MVC path).
        b = self.bind({"transfer": "mvc", "solver": "none", "eq52": "off"}, scale=1.0)
        qa = b.frame([self.source.positions])
        qb = b.frame([translated(self.source.positions, (0.0, 0.0, 0.5))])
        mid = b.inbetween(qa, qb, 0.25)
        want = array("d", [0.75 * a + 0.25 * c for a, c in zip(qa, qb)])
        self.assertLess(support.max_distance(mid, want), 1e-12)
        self.assertEqual(b.info()["frames_evaluated"], 3)
        self.assertEqual(len(b.frame_seconds), 3)

    def test_queries(self):
        b = self.bind()
        self.assertEqual(b.target_vertex_count, self.target.vertex_count)
        self.assertEqual(b.source_vertex_counts, (self.source.vertex_count,))
        info = b.info()
        self.assertEqual(set(info["seconds"]), set(support.skip_without_core().stage_names))
        self.assertGreater(info["weight_nonzeros"], 0)
        p = b.pair_info(0)
        self.assertAlmostEqual(p["source_length"], 2.0, places=9)
        self.assertEqual(p["source_radius"], 0.6)
        self.assertEqual(p["order"], 0)
        sk = b.sketch(0, "target")
        self.assertEqual(len(sk), 3 * p["target_sketch_count"])
        self.assertEqual(list(sk[:3]), [1.0, 0.0, 0.0])  # resampling keeps the end points
        self.assertAlmostEqual(sk[-2], 2.0, places=12)
        roi = b.roi(0, "source")
        self.assertEqual(len(roi), self.source.vertex_count)
        self.assertEqual(roi.count(1), p["source_roi_count"])
        self.assertEqual(len(b.roi(0, 1)), self.target.vertex_count)
        with self.assertRaises(engine.EngineError):
            b.pair_info(1)

    def test_progress_and_cancellation(self):
        seen = []
        b = engine.bind(self.target, [self.source], [axis_pair(2.0, 2.0, 1.0)], {}, lambda s, f: seen.append((s, f)))
        stages = {s for s, _ in seen}
        self.assertTrue({"sketch", "weights"} <= stages, stages)
        self.assertTrue(all(0.0 <= f <= 1.0 for _, f in seen))
        b.close()
        with self.assertRaises(engine.EngineError) as ctx:
            engine.bind(self.target, [self.source], [axis_pair(2.0, 2.0, 1.0)], {}, lambda s, f: False)
        self.assertEqual(ctx.exception.status, "cancelled")

        class Stop(Exception):
            pass

        def boom(stage, fraction):
            raise Stop(stage)

        with self.assertRaises(Stop):
            engine.bind(self.target, [self.source], [axis_pair(2.0, 2.0, 1.0)], {}, boom)
        # The core reports no progress inside a (millisecond) frame; a callable set later must not
        # disturb frames, and after a cancelled bind nothing is left half-made.
        b = self.bind()
        b.set_progress(lambda s, f: None)
        out = b.frame([self.source.positions])
        self.assertLess(support.max_distance(out, self.target.positions), 1e-9)

    def test_core_errors_carry_stage_and_sentence(self):
        # A 'surface' stroke whose rays all miss the target cannot be projected.
        pair = axis_pair(2.0, 2.0, 1.0)
        pair["target_sketch"] = {"points": [[50.0, 0.0, 0.0], [50.0, 1.0, 0.0]], "mode": "surface",
                                 "view": [0.0, 0.0, 1.0]}
        with self.assertRaises(engine.EngineError) as ctx:
            engine.bind(self.target, [self.source], [pair])
        e = ctx.exception
        self.assertNotEqual(e.stage, "input")
        self.assertIn(e.status, ("geometry", "argument"))
        self.assertTrue(str(e) and "\n" not in str(e))
        print(f"\n  core error: stage {e.stage!r}, status {e.status!r}, index {e.index}: {e}")

    def test_input_errors(self):
        b = self.bind()
        with self.assertRaises(engine.EngineError) as ctx:
            b.frame([self.source.positions[:-3]])
        self.assertIn(f"expected {self.source.vertex_count} vertices", str(ctx.exception))
        with self.assertRaises(engine.EngineError):
            b.frame([self.source.positions, self.source.positions])
        with self.assertRaises(engine.EngineError):
            b.inbetween(self.target.positions, self.target.positions, 1.5)
        with self.assertRaises(engine.EngineError) as ctx:
            engine.bind(self.target, [engine.Mesh(self.source.positions)], [axis_pair(2.0, 2.0, 1.0)])
        self.assertIn("triangle mesh", str(ctx.exception))
        bad = self.source.positions[:]
        bad[4] = float("nan")
        with self.assertRaises(engine.EngineError) as ctx:
            engine.bind(self.target, [engine.Mesh(bad, self.source.triangles)], [axis_pair(2.0, 2.0, 1.0)])
        print(f"\n  NaN source vertex: {ctx.exception}")
        b.close()
        with self.assertRaises(ValueError):
            b.info()

    def test_point_cloud_target(self):
        cloud = engine.Mesh(self.target.positions)
        b = engine.bind(cloud, [self.source], [axis_pair(2.0, 2.0, 1.0, scale=1.0)], {"solver": "none"})
        # the default asks for the gradient transfer; a point cloud has no triangles and runs the MVC path
        self.assertEqual(b.info()["transfer"], "mvc")
        out = b.frame([translated(self.source.positions, (0.1, 0.0, 0.0))])
        self.assertLess(support.max_distance(out, translated(cloud.positions, (0.1, 0.0, 0.0))), 1e-9)


class ModuleBuffers(unittest.TestCase):
    """The compiled module's own argument checks (the engine normally shields them)."""

    @classmethod
    def setUpClass(cls):
        cls.core = support.skip_without_core()
        src = tube_mesh(0.2, 2.0, 6, 8)
        cls.src = src
        sk = {"points": array("d", [0, 0, 0, 0, 2, 0]), "mode": "as-is", "view": None, "origins": None}
        cls.pair = {"source": 0, "source_sketch": sk, "target_sketch": sk, "source_radius": 0.6,
                    "target_radius": 0.6}
        cls.t = cls.core.Transfer(src.positions, src.triangles, [(src.positions, src.triangles)], [cls.pair],
                                  {"solver": "none"})

    def test_frame_buffers(self):
        n = self.src.vertex_count
        out = array("d", bytes(24 * n))
        self.t.frame([self.src.positions], out)
        self.assertLess(support.max_distance(out, self.src.positions), 1e-12)
        with self.assertRaises(TypeError) as ctx:
            self.t.frame([array("f", self.src.positions)], out)
        self.assertIn("source_positions[0]", str(ctx.exception))
        with self.assertRaises(ValueError) as ctx:
            self.t.frame([self.src.positions], array("d", bytes(24 * (n - 1))))
        self.assertIn(f"expected {3 * n} values, got {3 * (n - 1)}", str(ctx.exception))
        with self.assertRaises(TypeError):
            self.t.frame([self.src.positions], bytes(24 * n))  # read-only output
        self.t.frame([memoryview(self.src.positions)], out)  # inputs: array('d') or a memoryview of 'd'
        with self.assertRaises(TypeError) as ctx:
            self.t.frame([self.src.positions], memoryview(out))  # outputs: array.array only (3.10 limited API)
        self.assertIn("out: expected a writable array('d')", str(ctx.exception))
        with self.assertRaises(TypeError) as ctx:
            self.t.frame([self.src.positions.tobytes()], out)  # untyped bytes are not positions
        self.assertIn("source_positions[0]: expected an array('d')", str(ctx.exception))

    def test_argument_messages(self):
        core = self.core
        s = (self.src.positions, self.src.triangles)
        with self.assertRaises(ValueError) as ctx:
            core.Transfer(self.src.positions, self.src.triangles, [s], [dict(self.pair, mode="x")], None)
        self.assertEqual(str(ctx.exception), "pairs[0].mode: unknown key")
        with self.assertRaises(TypeError) as ctx:
            core.Transfer(self.src.positions, array("l", [0, 1, 2]), [s], [self.pair], None)
        self.assertIn("target_triangles", str(ctx.exception))
        with self.assertRaises(ValueError) as ctx:
            core.Transfer(self.src.positions, self.src.triangles, [s], [self.pair], {"solver": "lu"})
        self.assertEqual(str(ctx.exception), "options.solver: expected one of 'none', 'umfpack', 'cholmod', got 'lu'")

    def test_error_type(self):
        self.assertTrue(issubclass(self.core.Error, ValueError))
        bad = dict(self.pair, target_sketch={"points": array("d", [0, 0, 0, 0, 0, 0]), "mode": "as-is"})
        try:
            self.core.Transfer(self.src.positions, self.src.triangles, [(self.src.positions, self.src.triangles)],
                               [bad], None)
        except self.core.Error as e:
            self.assertIsInstance(e.status, str)
            self.assertIsInstance(e.stage, str)
            self.assertIsInstance(e.index, int)
            self.assertEqual(e.message, str(e))
        else:
            self.fail("a zero-length target sketch was accepted")

    def test_transform_points(self):
        rows = [(0.0, -2.0, 0.0, 1.0), (1.5, 0.0, 0.0, -2.0), (0.0, 0.0, 3.0, 0.25)]
        pts = array("d", [1.0, 2.0, 3.0, -0.5, 0.25, 1e3])
        want = [r[0] * pts[i] + r[1] * pts[i + 1] + r[2] * pts[i + 2] + r[3]
                for i in range(0, len(pts), 3) for r in rows]
        got = engine.transform_points(pts, rows)
        self.assertEqual((got.typecode, list(got)), ("d", want))
        got_f = engine.transform_points(array("f", pts), rows, "f")
        self.assertEqual(got_f.typecode, "f")
        self.assertLess(max(abs(a - b) for a, b in zip(got_f, want)), 1e-3)
        self.core.transform_points(pts, [v for r in rows for v in r], pts)  # in place
        self.assertEqual(list(pts), want)
        with self.assertRaises(ValueError):
            self.core.transform_points(pts, [1.0] * 11, pts)
        with self.assertRaises(ValueError):
            self.core.transform_points(pts, [1.0] * 12, array("d", [0.0] * 3))
        with self.assertRaises(TypeError):
            self.core.transform_points(array("i", [1, 2, 3]), [1.0] * 12, array("d", [0.0] * 3))
        with self.assertRaises(engine.EngineError):
            engine.transform_points(pts, rows, "q")

    def test_defaults_and_contours(self):
        d = self.core.options_defaults()
        self.assertEqual(d["window"], 0.18)
        self.assertEqual(d["eq52"], "rest")
        self.assertEqual(d["transfer"], "gradient")  # since job format 2 (a format-1 job runs "mvc")
        self.assertEqual(tuple(d), engine.option_keys())
        for key, choices in engine.option_choices().items():
            self.assertIn(d[key], choices)
        # A filled 6 x 4 rectangle in a 10 x 8 image: its contour surrounds the pixel centres.
        w, h = 10, 8
        pixels = bytes(255 if 2 <= x < 8 and 2 <= y < 6 else 0 for y in range(h) for x in range(w))
        pts = engine.contour_trace(pixels, w, h)
        self.assertGreaterEqual(len(pts), 4)
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        self.assertTrue(1.0 <= min(xs) <= 2.0 and 7.0 <= max(xs) <= 8.0, (min(xs), max(xs)))
        self.assertTrue(1.0 <= min(ys) <= 2.0 and 5.0 <= max(ys) <= 6.0, (min(ys), max(ys)))
        with self.assertRaises(engine.EngineError):
            engine.contour_trace(bytes(w * h), w, h)
        square = [(0, 0), (1, 0), (1, 1), (0, 1)]
        frames = engine.contour_correspond([square, square[1:] + square[:1]], [0, 3])
        self.assertEqual(len(frames), 2)
        self.assertLess(max(abs(a - b) for a, b in zip(frames[0], frames[1])), 1e-12)
        cage = engine.contour_bipyramid(square)
        self.assertEqual((cage.vertex_count, cage.triangle_count), (6, 8))


if __name__ == "__main__":
    unittest.main()
