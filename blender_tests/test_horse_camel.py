# SPDX-License-Identifier: GPL-3.0-or-later
"""Real data: the galloping horse (24 OBJ frames, as shape keys keyed over time) drives the camel.

The bake is compared with the engine run directly on the OBJ files (read by objio, placed with the
objects' matrices), then exported to FBX and an OBJ sequence and read back.
"""

import math
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402
from sketch_transfer import api, blender_versions, bridge, engine, objio  # noqa: E402

FRAMES = 6  # baked frames 1..FRAMES (the horse has 24)
HORSE_LINE = [(0.0, 2.0, z / 10.0) for z in range(-10, 6)]    # above the back, horse coordinates
CAMEL_LINE = [(0.0, 1.5, z / 20.0) for z in range(-7, 10)]     # above the humps, camel coordinates
PLANE_POINT = (0.0, 0.05, 0.0)                                   # camel coordinates: cuts off the hooves


class HorseCamelTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = support.data_dir()
        if cls.data is None or not engine.core_available():
            return
        scene = support.empty_scene()
        paths = [os.path.join(cls.data, "horse-gallop", "%04d.obj" % i) for i in range(1, 25)]
        horse = support.animated_source("Horse", paths)
        horse.location = (-1.5, 0.0, 0.0)
        horse.rotation_euler = (math.radians(90), 0.0, 0.0)  # y-up data -> Blender's z-up
        verts, faces = support.read_obj(os.path.join(cls.data, "static", "camel-reference.obj"))
        camel = support.mesh_object("Camel", verts, faces)
        camel.location = (1.0, 0.3, 0.0)
        camel.rotation_euler = (math.radians(90), 0.0, 0.0)
        camel.scale = (1.5, 1.5, 1.5)
        bpy.context.view_layer.update()
        plane = bpy.data.objects.new("Hoof cut", None)
        scene.collection.objects.link(plane)
        plane.location = camel.matrix_world @ Vector(PLANE_POINT)
        bpy.context.view_layer.update()
        s = scene.sketch_transfer
        s.target = camel
        s.solver = "NONE"  # the smoothing solve is tested on the small scene; keep this one quick
        s.use_scene_range = False
        s.frame_start, s.frame_end = 1, FRAMES
        scene.frame_set(1)
        pair = api.add_pair(horse, name="body")
        down = (0.0, 0.0, -1.0)
        api.set_stroke(pair, "source", support.world_points(horse, HORSE_LINE), view=down)
        api.set_stroke(pair, "target", support.world_points(camel, CAMEL_LINE), view=down)
        pair.auto_source_radius = pair.auto_target_radius = False
        pair.source_radius = 0.6
        pair.target_radius = 0.75
        pair.target_plane = plane
        cls.summary = api.bake()
        cls.scene, cls.horse, cls.camel, cls.pair, cls.paths = scene, horse, camel, pair, paths
        cls.expected = cls.compute_expected()

    @classmethod
    def compute_expected(cls):
        """Target local positions per frame from the OBJ files and the engine alone."""
        mh, mc = cls.horse.matrix_world.copy(), cls.camel.matrix_world.copy()
        camel = objio.read_obj(os.path.join(cls.data, "static", "camel-reference.obj"))
        rest = objio.read_obj(cls.paths[0])
        view = (0.0, 0.0, -1.0)
        pair = {
            "source": 0,
            "source_sketch": {"points": support.flat(support.world_points(cls.horse, HORSE_LINE)),
                              "mode": "surface", "view": view},
            "target_sketch": {"points": support.flat(support.world_points(cls.camel, CAMEL_LINE)),
                              "mode": "surface", "view": view},
            "source_radius": 0.6,
            "target_radius": 0.75,
            "target_planes": [{"point": tuple(mc @ Vector(PLANE_POINT)),
                               "normal": tuple(mc.to_3x3() @ Vector((0.0, 1.0, 0.0)))}],
        }
        binding = engine.bind(engine.Mesh(bridge.transform_flat(camel.positions, mc), camel.triangles),
                              [engine.Mesh(bridge.transform_flat(rest.positions, mh), rest.triangles)],
                              [pair], {"solver": "none"})
        cls.pair_info = binding.pair_info(0)
        inverse = mc.inverted()
        out = []
        for path in cls.paths[:FRAMES]:
            frame = objio.read_obj(path)
            world = binding.frame([bridge.transform_flat(frame.positions, mh)])
            out.append(bridge.transform_flat(world, inverse))
        return out

    def setUp(self):
        support.require_data(self)
        support.require_core(self)

    def test_shape_keys_match_the_engine(self):
        self.assertEqual(self.summary["frames"], FRAMES)
        key = self.camel.data.shape_keys
        names = [kb.name for kb in key.key_blocks]
        self.assertEqual(names, ["Basis"] + ["ST_%04d" % i for i in range(FRAMES)])
        moved = 0.0
        for i, want in enumerate(self.expected):
            got = support.key_co(key.key_blocks["ST_%04d" % i])
            self.assertLess(support.max_abs_diff(got, want), 1e-4, "frame %d" % (i + 1))
            moved = max(moved, support.max_abs_diff(got, support.key_co(key.key_blocks["Basis"])))
        self.assertGreater(moved, 0.02)  # the gallop really moves the camel
        info = api.binding().pair_info(0)
        self.assertEqual(info["target_roi_count"], self.pair_info["target_roi_count"])
        self.assertEqual(info["source_roi_count"], self.pair_info["source_roi_count"])

    def test_the_plane_cuts_the_target_region(self):
        roi = api.binding().roi(0, "target")
        mesh = self.camel.data
        below = [i for i, v in enumerate(mesh.vertices) if v.co.y < PLANE_POINT[1] - 1e-6]
        self.assertTrue(below)
        self.assertFalse(any(roi[i] for i in below))

    def test_action_and_playback(self):
        key = self.camel.data.shape_keys
        curves = list(blender_versions.fcurves_of(key, key.animation_data.action))
        self.assertEqual(len(curves), FRAMES)
        for f in (1, 4):
            self.scene.frame_set(f)
            self.assertLess(support.max_abs_diff(support.evaluated_co(self.camel), self.expected[f - 1]), 1e-4)

    def test_fbx_roundtrip(self):
        want = [bridge.transform_flat(e, self.camel.matrix_world) for e in self.expected]
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "camel.fbx")
            try:
                api.export_fbx(path)
            except api.Error as e:
                if "numpy" in str(e):
                    self.skipTest("this Blender's FBX exporter needs numpy")
                raise
            before = set(bpy.data.objects)
            bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0)
            imported = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
            self.assertEqual(len(imported), 1)
            ob = imported[0]
            self.assertEqual(len(ob.data.shape_keys.key_blocks), FRAMES + 1)
            try:
                for f in (1, 3, 6):
                    self.scene.frame_set(f)
                    got, _ = bridge.evaluated_world(ob, bpy.context.evaluated_depsgraph_get())
                    self.assertLess(support.max_abs_diff(got, want[f - 1]), 2e-4, "frame %d" % f)
            finally:
                for o in [o for o in bpy.data.objects if o not in before]:
                    bpy.data.objects.remove(o)

    def test_obj_sequence(self):
        want = [bridge.transform_flat(e, self.camel.matrix_world) for e in self.expected]
        with tempfile.TemporaryDirectory() as tmp:
            paths = api.export_obj_sequence(tmp, start=2, end=3)
            self.assertEqual([os.path.basename(p) for p in paths], ["Camel_0002.obj", "Camel_0003.obj"])
            for path, w in zip(paths, want[1:3]):
                self.assertLess(support.max_abs_diff(objio.read_obj(path).positions, w), 1e-5)


if __name__ == "__main__":
    support.run()
