# SPDX-License-Identifier: GPL-3.0-or-later
"""The demo (demo/build_scene.py, demo/run_demo.py) on its small variant: the scene builds and bakes
without errors, and the target moves where its sources move.

* the beast's tail tip wags with the snake's tip (correlation of their sideways motion);
* each foot swings with the walker's foot of the same leg, and left and right feet swing in
  opposite phase, as the walker's do (a trot: something no single rigid motion can produce);
* the cart's wheels turn by the 2D wheel's angle at every frame, rim vertices keeping their radius;
* the cart's box, in no pair's region, stays where it is;
* the point cloud's tail end follows the snake's tip;
* the 2D source itself is a rotating bipyramid (its contour turns by the wheel's angle).

Then the whole pipeline of ``make demo`` runs into a temporary folder (small size, tiny pictures):
the saved file reopens with both bakes, the FBX holds the shape keys, the contact sheet has its
grid size and is not blank.
"""

import array
import math
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402
from sketch_transfer import api, bridge, engine, targets  # noqa: E402

DEMO = os.path.join(support.ROOT, "demo")
if DEMO not in sys.path:
    sys.path.insert(0, DEMO)
import build_scene as B  # noqa: E402
import run_demo  # noqa: E402


def world_co(ob):
    positions, _ = bridge.evaluated_world(ob, bpy.context.evaluated_depsgraph_get())
    return [Vector(positions[i:i + 3]) for i in range(0, len(positions), 3)]


def tracks(scene, ob, indices):
    """World positions of ``ob``'s vertices ``indices`` at every frame of the scene's range."""
    out = []
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        co = world_co(ob)
        out.append([co[i] for i in indices])
    scene.frame_set(scene.frame_start)
    return out


def nearest(ob, point, count=1):
    co = world_co(ob)
    p = Vector(point)
    order = sorted(range(len(co)), key=lambda i: (co[i] - p).length)
    return order[:count]


def mean_motion(track, axis):
    """Per frame, the mean displacement along ``axis`` (0, 1, 2) of the tracked vertices from frame 1."""
    first = track[0]
    return [sum(v[axis] - v0[axis] for v, v0 in zip(frame, first)) / len(first) for frame in track]


def correlation(a, b):
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    sa = math.sqrt(sum((x - ma) ** 2 for x in a))
    sb = math.sqrt(sum((y - mb) ** 2 for y in b))
    if sa == 0 or sb == 0:
        return 0.0
    return sum((x - ma) * (y - mb) for x, y in zip(a, b)) / (sa * sb)


def amplitude(a):
    return max(abs(x) for x in a)


class DemoSceneTest(unittest.TestCase):
    """The small demo scene, bound and baked once for every test below."""

    @classmethod
    def setUpClass(cls):
        cls.demo = None
        if not engine.core_available():
            return
        support.register()
        demo = B.build("small")
        cls.pairs = B.setup_transfer(demo)
        cls.summary = run_demo.bake(demo.scene)
        cls.bound = api.binding()
        B.setup_point_cloud(demo)
        cls.cloud_summary = run_demo.bake(demo.scene, demo.serpent)
        cls.demo = demo

    def setUp(self):
        support.require_core(self)
        self.assertIsNotNone(self.demo)
        bpy.context.window.scene = self.demo.scene
        self.demo.scene.frame_set(1)

    def test_bakes_every_frame_with_every_pair(self):
        frames = self.demo.size.frames
        self.assertEqual(self.summary["frames"], frames)
        self.assertEqual(self.cloud_summary["frames"], frames)
        for ob in (self.demo.beast, self.demo.serpent):
            names = [kb.name for kb in ob.data.shape_keys.key_blocks]
            self.assertEqual(names, ["Basis"] + ["ST_%04d" % i for i in range(frames)], ob.name)
        self.assertEqual(self.bound.pair_count, len(B.strokes()))
        for k in range(self.bound.pair_count):
            info = self.bound.pair_info(k)
            self.assertGreater(info["target_roi_count"], 20, "pair %d" % k)
            self.assertGreater(info["source_roi_count"], 20, "pair %d" % k)
            # rows dropped by the extrapolation guard: a handful at most
            self.assertLessEqual(info["rejected_rows"], 0.02 * info["target_roi_count"], "pair %d" % k)

    def test_first_frame_is_the_rest_pose(self):
        rest = self.demo.beast.data.vertices
        now = support.evaluated_co(self.demo.beast)
        want = array.array("f", [c for v in rest for c in v.co])
        self.assertLess(support.max_abs_diff(now, want), 1e-5)

    def test_tail_tip_follows_the_snake_tip(self):
        d = self.demo
        snake_tip = nearest(d.snake, Vector(B.SNAKE_LOCATION) + Vector((-0.5 * B.SNAKE_LENGTH, 0.0, 0.0)), 3)
        tail_tip = nearest(d.beast, Vector(B.BEAST["tail"][-1]) + Vector(B.BEAST_LOCATION), 3)
        snake = mean_motion(tracks(d.scene, d.snake, snake_tip), 1)
        tail = mean_motion(tracks(d.scene, d.beast, tail_tip), 1)
        self.assertGreater(amplitude(snake), 0.2)
        self.assertGreater(correlation(snake, tail), 0.9)
        # the tail is 0.29 x the snake's length; its scale keys (x1 at the root to x2.2 at the tip)
        # make up part of that
        self.assertGreater(amplitude(tail), 0.3 * amplitude(snake))
        self.assertLess(amplitude(tail), 1.2 * amplitude(snake))

    def test_feet_follow_the_walkers_feet(self):
        d = self.demo
        source_swing, target_swing = {}, {}
        for leg in B.LEGS:
            foot = B.leg_points(B.WALKER, leg)[2]
            src = nearest(d.walker, Vector(foot) + Vector(B.WALKER_LOCATION), 3)
            foot = B.leg_points(B.BEAST, leg)[2]
            tgt = nearest(d.beast, Vector(foot) + Vector(B.BEAST_LOCATION), 3)
            s = mean_motion(tracks(d.scene, d.walker, src), 0)
            t = mean_motion(tracks(d.scene, d.beast, tgt), 0)
            self.assertGreater(amplitude(s), 0.1, leg)
            self.assertGreater(correlation(s, t), 0.95, leg)
            # the beast's legs are 1.17 x as long as the walker's
            self.assertGreater(amplitude(t) / amplitude(s), 0.8, leg)
            self.assertLess(amplitude(t) / amplitude(s), 1.6, leg)
            source_swing[leg], target_swing[leg] = s, t
        # a trot: left and right feet in opposite phase, diagonal feet together (front and hind
        # knees bend opposite ways, so the diagonal pair is alike but not equal), as on the walker
        self.assertLess(correlation(target_swing["FL"], target_swing["FR"]), -0.9)
        self.assertLess(correlation(target_swing["HL"], target_swing["HR"]), -0.9)
        for a, b in (("FL", "HR"), ("FR", "HL")):
            self.assertAlmostEqual(correlation(target_swing[a], target_swing[b]),
                                   correlation(source_swing[a], source_swing[b]), delta=0.1)

    def _rim(self, side):
        c = B.CART
        centre = Vector((c["wheel_x"], side * c["wheel_y"], B.WHEEL_CENTRE_Z)) + Vector(B.BEAST_LOCATION)
        co = world_co(self.demo.beast)
        rim = [i for i, v in enumerate(co)
               if abs(v.y - centre.y) < 0.05
               and abs(math.hypot(v.x - centre.x, v.z - centre.z) - c["wheel_radius"]) < c["rim_radius"] + 0.005]
        return centre, rim

    def test_wheels_turn_with_the_2d_wheel(self):
        d = self.demo
        for side in (-1.0, 1.0):
            centre, rim = self._rim(side)
            self.assertGreater(len(rim), 50)
            track = tracks(d.scene, d.beast, rim)
            for f, frame in enumerate(track, start=1):
                want = B.wheel_angle(d.size, f)
                worst_angle = worst_radius = 0.0
                for v0, v in zip(track[0], frame):
                    a0 = math.atan2(v0.z - centre.z, v0.x - centre.x)
                    a = math.atan2(v.z - centre.z, v.x - centre.x)
                    # turning about +y (rolling towards +x) lowers the angle measured in the x-z plane
                    worst_angle = max(worst_angle, abs(math.remainder(a0 - a - want, 2.0 * math.pi)))
                    worst_radius = max(worst_radius, abs(math.hypot(v.x - centre.x, v.z - centre.z)
                                                         - math.hypot(v0.x - centre.x, v0.z - centre.z)))
                    self.assertLess(abs(v.y - v0.y), 0.01)
                self.assertLess(math.degrees(worst_angle), 2.0, "side %+d, frame %d" % (side, f))
                self.assertLess(worst_radius, 0.01, "side %+d, frame %d" % (side, f))
        self.assertGreater(B.wheel_angle(d.size, d.size.frames), math.radians(300))

    def test_cart_box_stays(self):
        d = self.demo
        (cx, cy, cz), (hx, hy, hz) = B.CART["box"]
        co = world_co(d.beast)
        box = [i for i, v in enumerate(co)
               if abs(v.x - cx) < hx + 0.05 and abs(v.y - cy) < hy + 0.05 and abs(v.z - cz) < hz + 0.05]
        self.assertGreater(len(box), 100)
        for k in range(self.bound.pair_count):
            roi = self.bound.roi(k, "target")
            self.assertFalse(any(roi[i] for i in box), "pair %d covers the cart box" % k)
        track = tracks(d.scene, d.beast, box)
        worst = max((v - v0).length for frame in track for v, v0 in zip(frame, track[0]))
        self.assertLess(worst, 1e-3)

    def test_point_cloud_follows_the_snake(self):
        d = self.demo
        snake_tip = nearest(d.snake, Vector(B.SNAKE_LOCATION) + Vector((-0.5 * B.SNAKE_LENGTH, 0.0, 0.0)), 3)
        snake = mean_motion(tracks(d.scene, d.snake, snake_tip), 1)
        end = Vector(B.SERPENT_LOCATION) + Vector((-0.5 * B.SERPENT_LENGTH, 0.0, B.SERPENT_RADIUS))
        tip = nearest(d.serpent, end, 12)
        cloud = mean_motion(tracks(d.scene, d.serpent, tip), 1)
        self.assertEqual(len(d.serpent.data.polygons), 0)
        self.assertGreater(correlation(snake, cloud), 0.95)
        self.assertGreater(amplitude(cloud), 0.5 * amplitude(snake))

    def test_2d_source_is_a_turning_bipyramid(self):
        d = self.demo
        n = d.size.wheel_points
        self.assertEqual(len(d.wheel.data.vertices), n + 2)
        centre = Vector(B.WHEEL2D_LOCATION)
        marker = [0]
        track = tracks(d.scene, d.wheel, marker + [n, n + 1])
        for f, (v, top, bottom) in enumerate(track, start=1):
            a = math.atan2(v.z - centre.z, v.x - centre.x)
            a0 = math.atan2(track[0][0].z - centre.z, track[0][0].x - centre.x)
            self.assertLess(abs(math.remainder(a0 - a - B.wheel_angle(d.size, f), 2.0 * math.pi)), 1e-3)
            # the apexes stay on the wheel's axis, the 2D plane's normal (+-y)
            self.assertLess(math.hypot(top.x - centre.x, top.z - centre.z), 1e-3)
            self.assertLess(math.hypot(bottom.x - centre.x, bottom.z - centre.z), 1e-3)
            self.assertGreater(abs(top.y - bottom.y), 0.3)


class DemoPipelineTest(unittest.TestCase):
    """run_demo.run end to end (what `make demo` runs), small size, tiny pictures."""

    def setUp(self):
        support.require_core(self)
        support.register()

    def test_make_demo_outputs(self):
        lines = []
        with tempfile.TemporaryDirectory() as tmp:
            s = run_demo.run(tmp, "small", render=True, cell=(96, 54), log=lines.append)
            text = "\n".join(lines)
            for name, _seconds in s["stages"]:
                self.assertIn(name, text)
            for key in ("blend", "contours"):
                self.assertTrue(os.path.isfile(s[key]), key)
                self.assertIn(s[key], text)

            if run_demo.render_unavailable():
                self.assertIsNone(s["sheet"])
                self.assertIn("no pictures", text)
            else:
                # the contact sheet: two columns, one row per frame, not blank
                self.assertIn(s["sheet"], text)
                rows = len(run_demo.sheet_frames(B.SIZES["small"].frames))
                img = bpy.data.images.load(s["sheet"])
                try:
                    self.assertEqual(tuple(img.size),
                                     (2 * 96 + run_demo.GAP, rows * 54 + (rows - 1) * run_demo.GAP))
                    px = array.array("f", bytes(16 * img.size[0] * img.size[1]))
                    img.pixels.foreach_get(px)
                finally:
                    bpy.data.images.remove(img)
                self.assertGreater(len(set(round(v, 2) for v in px[0::4])), 20)

            if s["fbx"] is not None:
                # the FBX carries the bake as blend shapes
                self.assertIn(s["fbx"], text)
                before = set(bpy.data.objects)
                bpy.ops.import_scene.fbx(filepath=s["fbx"])
                imported = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
                self.assertEqual(len(imported), 1)
                self.assertEqual(len(imported[0].data.shape_keys.key_blocks), s["frames"] + 1)
            else:
                # this Blender's FBX exporter needs numpy: the demo wrote an OBJ sequence instead
                self.assertEqual(len(s["objs"]), s["frames"])
                self.assertTrue(all(os.path.isfile(p) for p in s["objs"]))

            # the saved file reopens with one scene and both targets baked, the cart beast active
            bpy.ops.wm.open_mainfile(filepath=s["blend"])
            self.assertEqual([sc.name for sc in bpy.data.scenes], [B.SCENE_NAME])
            main = bpy.data.scenes[B.SCENE_NAME]
            self.assertEqual([g.target.name for g in targets.slots(main)], ["Cart Beast", "Serpent Points"])
            self.assertEqual(targets.active(main).target.name, "Cart Beast")
            self.assertEqual(len(main.sketch_transfer.pairs), len(B.strokes()))
            self.assertEqual([p.name for p in main.sketch_transfer.targets[0].pairs], ["serpent"])
            for name in ("Cart Beast", "Serpent Points"):
                rec = bridge.bake_record(bpy.data.objects[name])
                self.assertIsNotNone(rec, name)
                self.assertEqual(len(rec["times"]), s["frames"])


if __name__ == "__main__":
    support.run()
