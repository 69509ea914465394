# SPDX-License-Identifier: GPL-3.0-or-later
"""The stroke adapter: reading and writing strokes in world space on every grease-pencil flavour,
annotations and Curve objects (no compiled core needed)."""

import array
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402
from sketch_transfer import api, blender_versions, bridge, operators  # noqa: E402

POINTS = [(0.0, 0.0, 0.0), (1.0, 0.5, 0.0), (2.0, 1.0, 0.25), (3.0, 1.0, 1.0)]


def close(testcase, got, want, tol=1e-5):
    testcase.assertEqual(len(got), len(want))
    for g, w in zip(got, want):
        testcase.assertLess((Vector(g) - Vector(w)).length, tol, "%s != %s" % (g, w))


class LegacyRawApiTest(unittest.TestCase):
    """Strokes made with Blender's own legacy API (3.4 - 4.2) read back in world space."""

    def setUp(self):
        if blender_versions.GP_V3:
            self.skipTest("legacy grease pencil objects exist only before Blender 4.3")
        self.scene = support.empty_scene()

    def make(self):
        gp = bpy.data.grease_pencils.new("GP")
        ob = bpy.data.objects.new("GP", gp)
        self.scene.collection.objects.link(ob)
        layer = gp.layers.new("sketch", set_active=True)
        frame = layer.frames.new(1)
        stroke = frame.strokes.new()
        stroke.points.add(len(POINTS))
        stroke.points.foreach_set("co", array.array("f", [c for p in POINTS for c in p]))
        return ob, layer, frame

    def test_identity(self):
        ob, layer, _ = self.make()
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 1), POINTS)

    def test_object_and_layer_transforms(self):
        ob, layer, _ = self.make()
        ob.location = (1.0, -2.0, 0.5)
        ob.rotation_euler = (0.3, 0.0, 1.1)
        ob.scale = (2.0, 2.0, 2.0)
        layer.location = (0.0, 0.5, 0.0)
        layer.rotation = (0.0, 0.4, 0.0)
        bpy.context.view_layer.update()
        expected = [tuple(ob.matrix_world @ layer.matrix_layer @ Vector(p)) for p in POINTS]
        self.assertGreater((Vector(expected[1]) - Vector(POINTS[1])).length, 0.5)
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 1), expected)

    def test_newest_stroke_on_the_frame_shown(self):
        ob, layer, frame = self.make()
        stroke = frame.strokes.new()
        stroke.points.add(2)
        stroke.points.foreach_set("co", array.array("f", [5, 5, 5, 6, 6, 6]))
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 1), [(5, 5, 5), (6, 6, 6)])
        later = layer.frames.new(10)
        s2 = later.strokes.new()
        s2.points.add(2)
        s2.points.foreach_set("co", array.array("f", [7, 0, 0, 8, 0, 0]))
        # frame 1..9 shows the first key, 10 and later the second; before any key: the first key
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 5), [(5, 5, 5), (6, 6, 6)])
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 12), [(7, 0, 0), (8, 0, 0)])
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, -3), [(5, 5, 5), (6, 6, 6)])

    def test_adapter_writes_what_blender_reads(self):
        ob, layer, _ = self.make()
        ob.location = (0.0, 3.0, 0.0)
        bpy.context.view_layer.update()
        blender_versions.add_stroke(ob, "sketch", [(1, 1, 1), (2, 2, 2), (3, 3, 4)], 1, 0)
        raw = layer.frames[0].strokes[-1]
        co = [tuple(p.co) for p in raw.points]
        close(self, co, [(1, -2, 1), (2, -1, 2), (3, 0, 4)])  # layer space = world - location


class V3RawApiTest(unittest.TestCase):
    """Strokes made with Blender's own grease pencil v3 API (4.3+) read back in world space."""

    def setUp(self):
        if not blender_versions.GP_V3:
            self.skipTest("grease pencil v3 objects exist from Blender 4.3")
        self.scene = support.empty_scene()

    def make(self):
        collection = bpy.data.grease_pencils_v3 if hasattr(bpy.data, "grease_pencils_v3") else bpy.data.grease_pencils
        gp = collection.new("GP")
        ob = bpy.data.objects.new("GP", gp)
        self.scene.collection.objects.link(ob)
        layer = gp.layers.new("sketch", set_active=True)
        drawing = layer.frames.new(1).drawing
        drawing.add_strokes([2, len(POINTS)])
        flat = [5, 5, 5, 6, 6, 6] + [c for p in POINTS for c in p]
        drawing.attributes["position"].data.foreach_set("vector", array.array("f", flat))
        return ob, layer

    def test_newest_stroke_with_object_and_layer_transforms(self):
        ob, layer = self.make()
        ob.location = (1.0, -2.0, 0.5)
        ob.rotation_euler = (0.3, 0.0, 1.1)
        layer.translation = (0.0, 0.5, 0.0)
        layer.rotation = (0.0, 0.4, 0.0)
        layer.scale = (1.0, 2.0, 1.0)
        bpy.context.view_layer.update()
        expected = [tuple(ob.matrix_world @ layer.matrix_local @ Vector(p)) for p in POINTS]
        self.assertGreater((Vector(expected[1]) - Vector(POINTS[1])).length, 0.5)
        close(self, blender_versions.newest_stroke("LAYER", ob, "sketch", self.scene, 1), expected)
        self.assertEqual(blender_versions.layer_stroke_count(ob, "sketch", 1), 2)

    def test_adapter_writes_what_blender_reads(self):
        ob, layer = self.make()
        ob.location = (0.0, 3.0, 0.0)
        bpy.context.view_layer.update()
        blender_versions.add_stroke(ob, "sketch", [(1, 1, 1), (2, 2, 2), (3, 3, 4)], 1, 0)
        drawing = layer.frames[0].drawing
        self.assertEqual([o.value for o in drawing.curve_offsets], [0, 2, 2 + len(POINTS), 5 + len(POINTS)])
        last = drawing.strokes[-1]
        close(self, [tuple(p.position) for p in last.points], [(1, -2, 1), (2, -1, 2), (3, 0, 4)])
        # the strokes that were there keep their points
        close(self, [tuple(p.position) for p in drawing.strokes[1].points], POINTS)


class AdapterRoundTripTest(unittest.TestCase):
    """The adapter on whichever flavour this Blender has (legacy or v3)."""

    def setUp(self):
        self.scene = support.empty_scene()

    def test_new_object_layer_stroke_roundtrip(self):
        ob = blender_versions.new_gp_object("Sketches", self.scene.collection)
        self.assertEqual(ob.type, blender_versions.GP_OBJECT_TYPE)
        self.assertEqual(len(ob.data.layers), 0)
        ob.location = (0.5, 0.0, -1.0)
        ob.rotation_euler = (0.0, 0.0, math.radians(90))
        bpy.context.view_layer.update()
        blender_versions.ensure_layer(ob.data, "a")
        blender_versions.add_stroke(ob, "a", POINTS, 1, 0)
        blender_versions.add_stroke(ob, "a", list(reversed(POINTS)), 1, 0)
        close(self, blender_versions.newest_stroke("LAYER", ob, "a", self.scene, 1), list(reversed(POINTS)))
        self.assertEqual(blender_versions.layer_stroke_count(ob, "a", 1), 2)
        self.assertEqual(blender_versions.layer_stroke_count(ob, "missing", 1), 0)

    def test_materials(self):
        ob = blender_versions.new_gp_object("Sketches", self.scene.collection)
        m1 = blender_versions.new_stroke_material("one", (1, 0, 0, 1))
        m2 = blender_versions.new_stroke_material("two", (0, 1, 0, 1))
        self.assertEqual(blender_versions.material_slot(ob, m1), 0)
        self.assertEqual(blender_versions.material_slot(ob, m2), 1)
        self.assertEqual(blender_versions.material_slot(ob, m1), 0)
        self.assertTrue(m1.is_grease_pencil)

    def test_errors_are_sentences(self):
        ob = blender_versions.new_gp_object("Sketches", self.scene.collection)
        mesh = support.mesh_object("M", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
        cases = [
            (("LAYER", ob, "nope"), "has no layer named 'nope'"),
            (("LAYER", mesh, "a"), "is not a grease-pencil object"),
            (("CURVE", mesh, ""), "is not a Curve object"),
            (("LAYER", None, "a"), "No object"),
            (("ANNOTATION", None, "Note"), "no annotation layer"),
        ]
        for args, text in cases:
            with self.assertRaises(blender_versions.StrokeError) as cm:
                blender_versions.newest_stroke(args[0], args[1], args[2], self.scene, 1)
            self.assertIn(text, str(cm.exception))
        blender_versions.ensure_layer(ob.data, "empty")
        self.assertIsNone(blender_versions.newest_stroke("LAYER", ob, "empty", self.scene, 1))

    def test_annotations(self):
        if not blender_versions.ANNOTATION_STROKES_WRITABLE:
            with self.assertRaises(blender_versions.StrokeError):
                blender_versions.add_annotation_stroke(self.scene, "Note", POINTS, 1)
            self.skipTest("this Blender cannot make annotation strokes from Python")
        blender_versions.add_annotation_stroke(self.scene, "Note", POINTS, 1)
        self.assertIn("Note", blender_versions.annotation_layer_names(self.scene))
        close(self, blender_versions.newest_stroke("ANNOTATION", None, "Note", self.scene, 1), POINTS)

    def test_curve_poly_and_bezier(self):
        cu = bpy.data.curves.new("C", "CURVE")
        cu.dimensions = "3D"
        poly = cu.splines.new("POLY")
        poly.points.add(len(POINTS) - 1)
        for p, co in zip(poly.points, POINTS):
            p.co = (co[0], co[1], co[2], 1.0)
        ob = bpy.data.objects.new("C", cu)
        self.scene.collection.objects.link(ob)
        ob.location = (0, 0, 2)
        bpy.context.view_layer.update()
        close(self, blender_versions.newest_stroke("CURVE", ob, "", self.scene, 1),
              [(x, y, z + 2) for x, y, z in POINTS])
        bez = cu.splines.new("BEZIER")  # the newest spline wins
        bez.bezier_points.add(1)
        a, b = bez.bezier_points
        a.co, a.handle_left, a.handle_right = (0, 0, 0), (-1, 0, 0), (1, 0, 0)
        b.co, b.handle_left, b.handle_right = (3, 0, 0), (2, 0, 0), (4, 0, 0)
        bez.resolution_u = 6
        pts = blender_versions.newest_stroke("CURVE", ob, "", self.scene, 1)
        self.assertEqual(len(pts), 7)
        close(self, [pts[0], pts[-1]], [(0, 0, 2), (3, 0, 2)])
        for p in pts:  # a straight Bezier with colinear handles stays on the x axis
            self.assertAlmostEqual(p[1], 0.0, places=6)
            self.assertAlmostEqual(p[2], 2.0, places=6)


class ApiStrokeTest(unittest.TestCase):
    def setUp(self):
        self.scene = support.empty_scene()
        self.src = support.mesh_object("Src", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])

    def test_set_stroke_then_read_stroke(self):
        pair = api.add_pair(self.src)
        api.set_stroke(pair, "source", POINTS)
        api.set_stroke(pair, "target", POINTS[:2], placement="INSIDE", view=(0, 0, -1))
        self.assertEqual(pair.source_stroke.layer, "Pair 1: source")
        close(self, bridge.read_stroke(self.scene, pair, "source"), POINTS)
        close(self, bridge.read_stroke(self.scene, pair, "target"), POINTS[:2])
        self.assertTrue(pair.target_stroke.has_view)
        self.assertEqual(pair.target_stroke.placement, "INSIDE")

    def test_missing_or_short_strokes_are_reported(self):
        pair = api.add_pair(self.src)
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.read_stroke(self.scene, pair, "source")
        self.assertIn("cannot be read", str(cm.exception))
        ob, layer, slot = operators.stroke_layer(self.scene, pair, "source")
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.read_stroke(self.scene, pair, "source")
        self.assertIn("Pair 'Pair 1' has no source stroke", str(cm.exception))
        blender_versions.add_stroke(ob, blender_versions.layer_name(layer), [(0, 0, 0)], 1, slot)
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.read_stroke(self.scene, pair, "source")
        self.assertIn("has only 1 point", str(cm.exception))
        with self.assertRaises(api.Error):
            api.set_stroke(pair, "source", [(0, 0, 0)])


if __name__ == "__main__":
    support.run()
