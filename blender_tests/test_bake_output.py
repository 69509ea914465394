# SPDX-License-Identifier: GPL-3.0-or-later
"""Writing and clearing bakes (shape keys, absolute keys, point cache), exports, undo — with
synthetic frames, so no compiled core is needed."""

import array
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import blender_versions, bridge, objio  # noqa: E402

TOL = 1e-5


def frames_for(rest, count):
    """Distinct, non-rigid local-space frames: scaled about the origin and lifted."""
    out = []
    for i in range(count):
        f = array.array("f", rest)
        for v in range(0, len(f), 3):
            f[v] *= 1.0 + 0.05 * i
            f[v + 1] += 0.01 * i * (v % 7)
            f[v + 2] += 0.2 * i
        out.append(f)
    return out


def lerp(a, b, t):
    return array.array("f", [x + (y - x) * t for x, y in zip(a, b)])


class _Scene(unittest.TestCase):
    def setUp(self):
        self.scene = support.empty_scene()
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=1.0, location=(1.0, 2.0, 0.5))
        self.ob = bpy.context.active_object
        self.ob.name = "Target"
        self.ob.rotation_euler = (0.4, 0.1, -0.7)
        self.ob.scale = (1.5, 1.5, 0.8)
        bpy.context.view_layer.update()
        self.scene.sketch_transfer.target = self.ob
        self.scene.frame_start, self.scene.frame_end = 1, 5
        self.rest = self._mesh_co()

    def _mesh_co(self):
        me = self.ob.data
        buf = array.array("f", bytes(12 * len(me.vertices)))
        me.vertices.foreach_get("co", buf)
        return buf

    def add_user_key(self):
        """A user shape key 'Smile' animated by the user's own action."""
        self.ob.shape_key_add(name="Basis", from_mix=False)
        smile = self.ob.shape_key_add(name="Smile", from_mix=False)
        co = support.key_co(smile)
        for i in range(0, len(co), 3):
            co[i + 2] += 0.3
        smile.data.foreach_set("co", co)
        smile.value = 0.0
        smile.keyframe_insert("value", frame=1)
        smile.keyframe_insert("value", frame=50)
        smile.value = 0.0
        return smile

    def at(self, frame, subframe=0.0):
        self.scene.frame_set(frame, subframe=subframe)
        return support.evaluated_co(self.ob)

    def assertClose(self, got, want, tol=TOL):
        self.assertLess(support.max_abs_diff(got, want), tol)


class RelativeKeysTest(_Scene):
    def test_names_values_fcurves_and_playback(self):
        smile = self.add_user_key()
        smile_before = support.key_co(smile)
        basis_before = support.key_co(self.ob.data.shape_keys.key_blocks["Basis"])
        user_action = self.ob.data.shape_keys.animation_data.action
        frames = frames_for(self.rest, 5)
        times = [1.0, 2.0, 3.0, 4.0, 5.0]
        bridge.write_bake(self.ob, "RELATIVE", times, frames, 1.0)
        key = self.ob.data.shape_keys
        self.assertEqual([kb.name for kb in key.key_blocks],
                         ["Basis", "Smile", "ST_0000", "ST_0001", "ST_0002", "ST_0003", "ST_0004"])
        for i, f in enumerate(frames):
            kb = key.key_blocks["ST_%04d" % i]
            self.assertClose(support.key_co(kb), f)
            self.assertEqual(kb.relative_key.name, "Basis")
        # the bake's curves went into the user's action, next to the user's own curve
        self.assertEqual(key.animation_data.action, user_action)
        curves = {fc.data_path: fc for fc in blender_versions.fcurves_of(key, user_action)}
        self.assertIn('key_blocks["Smile"].value', curves)
        for i in range(5):
            fc = curves['key_blocks["ST_%04d"].value' % i]
            pts = [tuple(kp.co) for kp in fc.keyframe_points]
            want = [(times[i], 1.0)]
            if i:
                want.insert(0, (times[i - 1], 0.0))
            if i < 4:
                want.append((times[i + 1], 0.0))
            self.assertEqual(pts, want)
            self.assertTrue(all(kp.interpolation == "LINEAR" for kp in fc.keyframe_points))
        for i, t in enumerate(times):
            self.assertClose(self.at(int(t)), frames[i])
        self.assertClose(self.at(2, 0.5), lerp(frames[1], frames[2], 0.5), 1e-4)
        # the user's data is untouched
        self.assertEqual(support.key_co(smile), smile_before)
        self.assertEqual(support.key_co(key.key_blocks["Basis"]), basis_before)
        self.assertEqual(self._mesh_co(), self.rest)

        self.assertTrue(bridge.clear_bake(self.ob))
        key = self.ob.data.shape_keys
        self.assertEqual([kb.name for kb in key.key_blocks], ["Basis", "Smile"])
        self.assertEqual(key.animation_data.action, user_action)
        self.assertEqual([fc.data_path for fc in blender_versions.fcurves_of(key, user_action)],
                         ['key_blocks["Smile"].value'])
        self.assertEqual(support.key_co(smile), smile_before)
        self.assertIsNone(bridge.bake_record(self.ob))
        self.assertFalse(bridge.clear_bake(self.ob))

    def test_target_without_keys_is_left_without_keys(self):
        actions_before = set(bpy.data.actions.keys())
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0, 3.0], frames_for(self.rest, 3), 1.0)
        self.assertEqual(self.ob.data.shape_keys.key_blocks[0].name, "Basis")
        self.assertEqual(len(bpy.data.actions), len(actions_before) + 1)
        bridge.clear_bake(self.ob)
        self.assertIsNone(self.ob.data.shape_keys)
        self.assertEqual(set(bpy.data.actions.keys()), actions_before)
        self.assertEqual(self._mesh_co(), self.rest)

    def test_clear_keeps_curves_the_user_added_to_the_bakes_action(self):
        self.ob.shape_key_add(name="Basis", from_mix=False)
        smile = self.ob.shape_key_add(name="Smile", from_mix=False)  # not animated yet
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0], frames_for(self.rest, 2), 1.0)
        key = self.ob.data.shape_keys
        action = key.animation_data.action
        self.assertTrue(bridge.bake_record(self.ob)["action_created"])
        smile.keyframe_insert("value", frame=1)  # lands in the bake's action
        bridge.clear_bake(self.ob)
        self.assertIn(action.name, bpy.data.actions)
        self.assertEqual([fc.data_path for fc in blender_versions.fcurves_of(key, action)],
                         ['key_blocks["Smile"].value'])
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0], frames_for(self.rest, 2), 1.0)
        bridge.clear_bake(self.ob)  # the user's action now: only the bake's curves go
        self.assertEqual([fc.data_path for fc in blender_versions.fcurves_of(key, action)],
                         ['key_blocks["Smile"].value'])

    def test_rebake_replaces(self):
        self.add_user_key()
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0, 3.0, 4.0], frames_for(self.rest, 4), 1.0)
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 3.0], frames_for(self.rest, 2), 2.0)
        names = [kb.name for kb in self.ob.data.shape_keys.key_blocks]
        self.assertEqual(names, ["Basis", "Smile", "ST_0000", "ST_0001"])
        key = self.ob.data.shape_keys
        paths = sorted(fc.data_path for fc in blender_versions.fcurves_of(key, key.animation_data.action))
        self.assertEqual(paths, ['key_blocks["ST_0000"].value', 'key_blocks["ST_0001"].value',
                                 'key_blocks["Smile"].value'])
        self.assertClose(self.at(2), lerp(frames_for(self.rest, 2)[0], frames_for(self.rest, 2)[1], 0.5), 1e-4)

    def test_undo_removes_the_bake(self):
        bpy.ops.ed.undo_push(message="before")
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0], frames_for(self.rest, 2), 1.0)
        bpy.ops.ed.undo_push(message="bake")
        bpy.ops.ed.undo()
        ob = bpy.data.objects["Target"]
        self.assertIsNone(ob.data.shape_keys)
        self.assertIsNone(bridge.bake_record(ob))
        bpy.ops.ed.redo()
        ob = bpy.data.objects["Target"]
        self.assertEqual(len(ob.data.shape_keys.key_blocks), 3)

    def test_relative_refused_on_user_absolute_keys(self):
        self.add_user_key()
        self.ob.data.shape_keys.use_relative = False
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.check_bake_mode(self.ob, "RELATIVE")
        self.assertIn("absolute shape keys of its own", str(cm.exception))


class AbsoluteKeysTest(_Scene):
    def test_eval_time_curve_plays_the_frames(self):
        frames = frames_for(self.rest, 4)
        times = [1.0, 3.0, 5.0, 7.0]
        bridge.check_bake_mode(self.ob, "ABSOLUTE")
        bridge.write_bake(self.ob, "ABSOLUTE", times, frames, 2.0)
        key = self.ob.data.shape_keys
        self.assertFalse(key.use_relative)
        curves = list(blender_versions.fcurves_of(key, key.animation_data.action))
        self.assertEqual([fc.data_path for fc in curves], ["eval_time"])
        for i, t in enumerate(times):
            self.assertClose(self.at(int(t)), frames[i])
        self.assertClose(self.at(2), lerp(frames[0], frames[1], 0.5), 1e-4)
        bridge.clear_bake(self.ob)
        self.assertIsNone(self.ob.data.shape_keys)
        self.assertClose(self.at(3), self.rest)

    def test_refused_when_the_target_has_user_keys(self):
        self.add_user_key()
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.check_bake_mode(self.ob, "ABSOLUTE")
        self.assertIn("'Smile'", str(cm.exception))


class PointCacheTest(_Scene):
    def test_pc2_and_mesh_cache_modifier(self):
        user_mod = self.ob.modifiers.new("User Smooth", "SMOOTH")
        user_mod.factor = 0.0
        frames = frames_for(self.rest, 5)
        times = [1.0, 1.5, 2.0, 2.5, 3.0]
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "cache", "target.pc2")
            bridge.write_bake(self.ob, "CACHE", times, frames, 0.5, path)
            start, rate, read = bridge.read_pc2(path)
            self.assertEqual((start, rate, len(read)), (1.0, 0.5, 5))
            for a, b in zip(read, frames):
                self.assertEqual(a, b)
            self.assertEqual(self.ob.modifiers[0].type, "MESH_CACHE")
            self.assertEqual(self.ob.modifiers[1].name, "User Smooth")
            self.assertIsNone(self.ob.data.shape_keys)
            self.assertClose(self.at(1), frames[0])
            self.assertClose(self.at(2), frames[2])
            self.assertClose(self.at(3), frames[4])
            self.assertClose(self.at(2, 0.5), frames[3], 1e-4)
            bridge.clear_bake(self.ob)
            self.assertEqual([m.name for m in self.ob.modifiers], ["User Smooth"])
            self.assertTrue(os.path.exists(path))  # files are the user's to delete
            self.assertClose(self.at(2), self.rest)

    def test_relative_cache_path_needs_a_saved_file(self):
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.resolve_cache_path(self.scene, self.ob, "")
        self.assertIn("Save the .blend file first", str(cm.exception))


class ExportTest(_Scene):
    def expected_world(self, frames):
        m = self.ob.matrix_world
        return [bridge.transform_flat(f, m) for f in frames]

    def check_fbx(self, path, want, frames_to_check):
        support.empty_scene()
        bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0)
        imported = [o for o in bpy.data.objects if o.type == "MESH"]
        self.assertEqual(len(imported), 1)
        ob = imported[0]
        key = ob.data.shape_keys
        self.assertIsNotNone(key.animation_data, "the FBX file has no shape-key animation")
        self.assertIsNotNone(key.animation_data.action)
        scene = bpy.context.scene
        for i in frames_to_check:
            scene.frame_set(i + 1)
            dg = bpy.context.evaluated_depsgraph_get()
            got, _ = bridge.evaluated_world(ob, dg)
            self.assertLess(support.max_abs_diff(got, want[i]), 1e-4, "frame %d" % (i + 1))

    def export(self, scene, ob, path):
        try:
            bridge.export_fbx(scene, ob, path)
        except bridge.BridgeError as e:
            if "numpy" in str(e):
                self.skipTest("this Blender's FBX exporter needs numpy, which is not installed")
            raise

    def test_fbx_in_process_and_after_reload(self):
        frames = frames_for(self.rest, 5)
        want = self.expected_world(frames)
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0, 3.0, 4.0, 5.0], frames, 1.0)
        with tempfile.TemporaryDirectory() as tmp:
            blend = os.path.join(tmp, "baked.blend")
            bpy.ops.wm.save_as_mainfile(filepath=blend)
            fbx = os.path.join(tmp, "in_process.fbx")
            self.export(self.scene, self.ob, fbx)
            self.check_fbx(fbx, want, [0, 2, 4])
            bpy.ops.wm.open_mainfile(filepath=blend)
            support.register()
            fbx2 = os.path.join(tmp, "reloaded.fbx")
            self.export(bpy.context.scene, bpy.data.objects["Target"], fbx2)
            self.check_fbx(fbx2, want, [1, 3])

    def test_obj_sequence(self):
        frames = frames_for(self.rest, 3)
        want = self.expected_world(frames)
        bridge.write_bake(self.ob, "RELATIVE", [1.0, 2.0, 3.0], frames, 1.0)
        self.scene.frame_set(2)
        with tempfile.TemporaryDirectory() as tmp:
            paths = bridge.export_obj_sequence(self.scene, self.ob, tmp, 1, 3)
            self.assertEqual([os.path.basename(p) for p in paths], ["Target_0001.obj", "Target_0002.obj",
                                                                    "Target_0003.obj"])
            for path, w in zip(paths, want):
                mesh = objio.read_obj(path)
                self.assertLess(support.max_abs_diff(mesh.positions, w), 1e-5)
                self.assertEqual(mesh.polygon_count, len(self.ob.data.polygons))
        self.assertEqual(self.scene.frame_current, 2)  # the frame is restored


class OutputPlanTest(unittest.TestCase):
    def test_every_frame(self):
        keys, outputs, spacing = bridge.output_plan(1, 5, 1, 0)
        self.assertEqual(keys, [1, 2, 3, 4, 5])
        self.assertEqual(outputs, [(1.0, 0), (2.0, 1), (3.0, 2), (4.0, 3), (5.0, 4)])
        self.assertEqual(spacing, 1.0)

    def test_inbetweens_fill_the_step(self):
        keys, outputs, spacing = bridge.output_plan(1, 9, 4, 3)
        self.assertEqual(keys, [1, 5, 9])
        self.assertEqual([t for t, _ in outputs], [float(f) for f in range(1, 10)])
        self.assertEqual(outputs[1], (2.0, (0, 1, 0.25)))
        self.assertEqual(outputs[4], (5.0, 1))
        self.assertEqual(outputs[7], (8.0, (1, 2, 0.75)))

    def test_uneven_end_and_fractional_times(self):
        keys, outputs, spacing = bridge.output_plan(1, 6, 2, 1)
        self.assertEqual(keys, [1, 3, 5, 6])
        self.assertEqual([t for t, _ in outputs], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        self.assertEqual(outputs[-1], (6.0, 3))
        keys, outputs, spacing = bridge.output_plan(1, 3, 1, 1)
        self.assertEqual(spacing, 0.5)
        self.assertEqual([t for t, _ in outputs], [1.0, 1.5, 2.0, 2.5, 3.0])
        self.assertEqual(outputs[1], (1.5, (0, 1, 0.5)))

    def test_bad_range(self):
        with self.assertRaises(bridge.BridgeError):
            bridge.output_plan(5, 1, 1, 0)


if __name__ == "__main__":
    support.run()
