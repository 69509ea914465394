# SPDX-License-Identifier: GPL-3.0-or-later
"""Bind, bake, preview, clear, cancel, undo and error reports on a small synthetic scene (a bending
tube drives a thicker tube), checked against the engine run directly on the generated arrays."""

import array
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402
from sketch_transfer import api, blender_versions, bridge  # noqa: E402

TOL = 2e-5


class _TubeTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.s = self.scene.sketch_transfer
        self.bulge_before = support.key_co(self.tgt.data.shape_keys.key_blocks["Bulge"])
        self.basis_before = support.key_co(self.tgt.data.shape_keys.key_blocks["Basis"])
        self.mesh_before = self.mesh_co()

    def mesh_co(self):
        me = bpy.data.objects["Tube"].data
        buf = array.array("f", bytes(12 * len(me.vertices)))
        me.vertices.foreach_get("co", buf)
        return buf

    def assertUserDataUntouched(self):
        tgt = bpy.data.objects["Tube"]
        key = tgt.data.shape_keys
        self.assertEqual(support.key_co(key.key_blocks["Bulge"]), self.bulge_before)
        self.assertEqual(support.key_co(key.key_blocks["Basis"]), self.basis_before)
        self.assertEqual(key.key_blocks["Bulge"].value, 0.0)
        self.assertEqual(self.mesh_co(), self.mesh_before)

    def st_keys(self):
        key = bpy.data.objects["Tube"].data.shape_keys
        return [kb.name for kb in key.key_blocks if kb.name.startswith("ST_")] if key else []

    def assertClose(self, got, want, tol=TOL, msg=None):
        self.assertLess(support.max_abs_diff(got, want), tol, msg)


class BakeTest(_TubeTest):
    def test_bake_matches_the_engine_run_directly(self):
        summary = api.bake()
        self.assertEqual(summary["frames"], support.TUBE_FRAMES)
        expected, _ = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair)
        key = self.tgt.data.shape_keys
        self.assertEqual(self.st_keys(), ["ST_%04d" % i for i in range(support.TUBE_FRAMES)])
        for i, want in enumerate(expected):
            self.assertClose(support.key_co(key.key_blocks["ST_%04d" % i]), want, msg="frame %d" % (i + 1))
        # rest frame = rest pose; later frames really move
        self.assertClose(support.key_co(key.key_blocks["ST_0000"]), self.mesh_before, 1e-5)
        self.assertGreater(support.max_abs_diff(expected[-1], self.mesh_before), 0.3)
        # it plays: the evaluated target follows the keys
        for f in (1, 4, 9):
            self.scene.frame_set(f)
            self.assertClose(support.evaluated_co(self.tgt), expected[f - 1], 1e-4, "playback frame %d" % f)
        action = key.animation_data.action
        paths = sorted(fc.data_path for fc in blender_versions.fcurves_of(key, action))
        self.assertEqual(paths, sorted('key_blocks["ST_%04d"].value' % i for i in range(support.TUBE_FRAMES)))
        self.assertUserDataUntouched()
        self.assertTrue(api.clear())
        self.assertEqual(self.st_keys(), [])
        self.assertNotIn("ST_bake Tube", bpy.data.actions)
        self.assertUserDataUntouched()

    def test_inbetweens_are_the_engines(self):
        self.s.key_step = 4
        self.s.inbetweens = 3
        api.bake()
        self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)
        keys, binding = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair, frames=[0, 4, 8])
        world = [bridge.transform_flat(k, self.tgt.matrix_world) for k in keys]
        inverse = self.tgt.matrix_world.inverted()
        kb = self.tgt.data.shape_keys.key_blocks
        self.assertClose(support.key_co(kb["ST_0004"]), keys[1])
        want = bridge.transform_flat(binding.inbetween(world[0], world[1], 0.25), inverse)
        self.assertClose(support.key_co(kb["ST_0001"]), want)
        want = bridge.transform_flat(binding.inbetween(world[1], world[2], 0.75), inverse)
        self.assertClose(support.key_co(kb["ST_0007"]), want)

    def test_absolute_and_cache_modes(self):
        expected, _ = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair)
        # absolute keys need a target without keys of its own
        with self.assertRaises(api.Error):
            api.bake(mode="ABSOLUTE")
        self.assertEqual(self.st_keys(), [])
        self.tgt.shape_key_clear()
        self.mesh_before = self.mesh_co()
        api.bake(mode="ABSOLUTE")
        key = self.tgt.data.shape_keys
        self.assertFalse(key.use_relative)
        for f in (2, 7):
            self.scene.frame_set(f)
            self.assertClose(support.evaluated_co(self.tgt), expected[f - 1], 1e-4)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "tube.pc2")
            api.bake(mode="CACHE", cache_path=path)  # replaces the absolute bake
            self.assertIsNone(self.tgt.data.shape_keys)
            self.assertEqual(self.tgt.modifiers[0].type, "MESH_CACHE")
            for f in (3, 9):
                self.scene.frame_set(f)
                self.assertClose(support.evaluated_co(self.tgt), expected[f - 1], 1e-4)
            api.clear()
            self.assertEqual(len(self.tgt.modifiers), 0)
        self.assertEqual(self.mesh_co(), self.mesh_before)


class BindCacheTest(_TubeTest):
    def test_bound_once_and_stale_reasons(self):
        self.assertEqual(api.stale_reason(), "Not bound yet.")
        self.assertTrue(api.bind()["rebound"])
        self.assertIsNone(api.stale_reason())
        self.assertFalse(api.bind()["rebound"])
        self.assertFalse(api.bake()["rebound"])
        changes = [
            (lambda: setattr(self.pair, "weight", 2.0), "settings of pair 'axis'"),
            (lambda: api.set_stroke(self.pair, "target", support.world_points(
                self.tgt, [(0.0, 2.4 * i / 4, 0.01) for i in range(5)]), placement="AS_IS"),
             "target stroke of pair 'axis'"),
            (lambda: setattr(self.s, "window", 0.3), "global options"),
            (lambda: setattr(self.tgt, "location", (2.0, 0.0, 0.5)), "target mesh"),
            (lambda: setattr(self.s, "rest_frame", 2), "rest frame"),
        ]
        for change, words in changes:
            change()
            bpy.context.view_layer.update()
            reason = api.stale_reason()
            self.assertIsNotNone(reason, words)
            self.assertIn(words, reason)
            self.assertTrue(api.bind()["rebound"], words)
            self.assertIsNone(api.stale_reason())

    def test_a_changed_source_rest_pose_rebinds(self):
        api.bind()
        self.assertIsNone(api.stale_reason())
        cast = self.src.modifiers.new("Cast", "CAST")  # moves the evaluated rest pose only
        cast.factor = 0.3
        self.assertIn("modifiers of source 'Bender'", api.stale_reason())
        self.assertTrue(api.bind()["rebound"])
        cast.factor = 0.2  # a setting the panel's quick check cannot see; Bind still does
        self.assertTrue(api.bind()["rebound"])
        self.assertFalse(api.bind()["rebound"])

    def test_bind_operator_reports(self):
        self.assertEqual(bpy.ops.sketch_transfer.bind(), {"FINISHED"})
        self.assertIsNone(api.stale_reason())
        self.assertEqual(bpy.ops.sketch_transfer.bind(force=True), {"FINISHED"})


class PlacementWithoutViewTest(_TubeTest):
    """Strokes made by scripts (no view direction): On Surface snaps to the mesh, Inside goes to the
    middle along the surface normal."""

    def processed_radii(self, which):
        bridge.forget(self.scene)
        api.bind()
        sketch = api.binding().sketch(0, which)
        ob = self.tgt if which == "target" else self.src
        local = bridge.transform_flat(sketch, ob.matrix_world.inverted())
        return [(local[i] ** 2 + local[i + 2] ** 2) ** 0.5 for i in range(0, len(local), 3)], local

    def test_inside_goes_to_the_axis(self):
        on_surface = support.world_points(self.tgt, [(0.35, 0.3 + 0.45 * i, 0.0) for i in range(5)])
        api.set_stroke(self.pair, "target", on_surface, placement="INSIDE")
        radii, local = self.processed_radii("target")
        self.assertLess(max(radii), 0.01)  # the tube's axis (radius 0.35)
        self.assertAlmostEqual(local[1], 0.3, places=2)

    def test_on_surface_snaps_to_the_surface(self):
        outside = support.world_points(self.tgt, [(0.0, 0.3 + 0.45 * i, 0.6) for i in range(5)])
        api.set_stroke(self.pair, "target", outside, placement="SURFACE")
        radii, _ = self.processed_radii("target")
        for r in radii:
            self.assertAlmostEqual(r, 0.35, delta=0.01)

    def test_inside_with_a_view_uses_the_view(self):
        # points in front of the tube, seen along the target's local -z: middle of the two walls
        front = support.world_points(self.tgt, [(0.0, 0.3 + 0.45 * i, 2.0) for i in range(5)])
        view = tuple(self.tgt.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0)))
        api.set_stroke(self.pair, "target", front, placement="INSIDE", view=view)
        radii, _ = self.processed_radii("target")
        self.assertLess(max(radii), 0.01)


class OperatorTest(_TubeTest):
    def test_bake_clear_and_undo(self):
        # In the UI the window manager pushes an undo step after every operator with 'UNDO' in its
        # bl_options (checked in test_registration); `blender -b` pushes none, so the test does.
        bpy.ops.ed.undo_push(message="start")
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Bake")
        self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)
        self.assertEqual(self.scene.frame_current, 1)
        bpy.ops.ed.undo()
        self.assertEqual(self.st_keys(), [])
        self.assertIsNone(bridge.bake_record(bpy.data.objects["Tube"]))
        self.assertUserDataUntouched()
        bpy.ops.ed.redo()
        self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)
        self.assertEqual(bpy.ops.sketch_transfer.clear(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Clear Bake")
        self.assertEqual(self.st_keys(), [])
        bpy.ops.ed.undo()
        self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)

    def test_rebake_replaces_the_previous_bake(self):
        bpy.ops.sketch_transfer.bake()
        self.scene.frame_end = 4
        bpy.ops.sketch_transfer.bake()
        self.assertEqual(self.st_keys(), ["ST_0000", "ST_0001", "ST_0002", "ST_0003"])
        self.assertUserDataUntouched()


class CancelTest(_TubeTest):
    def test_cancel_after_some_frames_changes_nothing(self):
        self.scene.frame_set(5)
        job = api.bake_job()
        steps = job.steps()
        seen = 0
        for fraction, text in steps:
            if text.startswith("Key frame"):
                seen += 1
                if seen == 4:
                    break
        job.cancel()
        with self.assertRaises(api.Cancelled):
            next(steps)
        self.assertEqual(self.st_keys(), [])
        self.assertIsNone(bridge.bake_record(self.tgt))
        self.assertEqual(self.scene.frame_current, 5)
        self.assertUserDataUntouched()

    def test_cancel_during_a_threaded_bind(self):
        job = bridge.BakeJob(self.scene, threaded=True)
        steps = job.steps()
        next(steps)  # reading the inputs
        job.cancel()
        with self.assertRaises(api.Cancelled):
            for _ in steps:
                pass
        self.assertEqual(self.st_keys(), [])
        self.assertIsNone(bridge.cached(self.scene))

    def test_threaded_bake_gives_the_same_result(self):
        bridge.BakeJob(self.scene, threaded=True).run()
        expected, _ = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair, frames=[6])
        self.assertClose(support.key_co(self.tgt.data.shape_keys.key_blocks["ST_0006"]), expected[0])


class PreviewTest(_TubeTest):
    def test_preview_follows_the_frame_and_turns_off_cleanly(self):
        expected, _ = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair)
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})
        self.assertTrue(bridge.preview_active(self.scene))
        for f in (3, 8, 2):
            self.scene.frame_set(f)
            self.assertClose(support.evaluated_co(self.tgt), expected[f - 1], 1e-4, "preview frame %d" % f)
        self.assertEqual(self.st_keys(), ["ST_preview"])
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})  # toggles off
        self.assertFalse(bridge.preview_active(self.scene))
        self.assertEqual(self.st_keys(), [])
        self.assertNotIn(bridge.PREVIEW_RECORD, self.tgt)
        self.scene.frame_set(6)
        self.assertClose(support.evaluated_co(self.tgt), self.mesh_before, 1e-6)
        self.assertUserDataUntouched()

    def test_preview_on_a_target_without_keys_and_a_saved_file(self):
        self.tgt.shape_key_clear()
        self.mesh_before = self.mesh_co()
        api.preview(True)
        self.scene.frame_set(4)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "preview.blend")
            bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
            self.assertIsNotNone(self.tgt.data.shape_keys)  # back after saving
            api.preview(False)
            self.assertIsNone(self.tgt.data.shape_keys)
            bpy.ops.wm.open_mainfile(filepath=path)
            self.assertIsNone(bpy.data.objects["Tube"].data.shape_keys)  # the file never had it

    def test_bake_while_previewing_stops_the_preview(self):
        api.preview(True)
        api.bake()
        self.assertFalse(bridge.preview_active(self.scene))
        self.assertNotIn("ST_preview", self.st_keys())
        self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)


class FaultTest(_TubeTest):
    """Faults of docs/reliability.md: a file saved and reopened (settings persist, the bind cache is
    rebuilt), a file saved in the middle of a bake, and undo/redo after each operator."""

    def key(self, name, ob_name="Tube"):
        return support.key_co(bpy.data.objects[ob_name].data.shape_keys.key_blocks[name])

    def test_settings_survive_a_save_and_the_bind_is_rebuilt(self):
        self.s.window = 0.3
        self.s.far_field = 0.1
        self.pair.weight = 1.5
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        baked = self.key("ST_0006")
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "saved.blend")
            bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
            bpy.ops.wm.open_mainfile(filepath=path)
            s = bpy.context.scene.sketch_transfer
            self.assertAlmostEqual(s.window, 0.3, places=6)
            self.assertAlmostEqual(s.far_field, 0.1, places=6)
            self.assertEqual((len(s.pairs), s.pairs[0].name), (1, "axis"))
            self.assertAlmostEqual(s.pairs[0].weight, 1.5, places=6)
            self.assertEqual(s.target.name, "Tube")
            self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)  # the bake is in the file
            self.assertEqual(api.stale_reason(), "Not bound yet.")      # the bind cache is not
            self.assertTrue(api.bake()["rebound"])
            self.assertClose(self.key("ST_0006"), baked, 1e-6)
            self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)

    def test_a_file_saved_during_a_bake_holds_the_state_before_it(self):
        job = api.bake_job()
        steps = job.steps()
        seen = 0
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "mid.blend")
            for fraction, text in steps:
                if text.startswith("Key frame"):
                    seen += 1
                    if seen == 3:
                        bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
            self.assertEqual(len(self.st_keys()), support.TUBE_FRAMES)  # the bake went on and finished
            bpy.ops.wm.open_mainfile(filepath=path)
            self.assertEqual(self.st_keys(), [])
            self.assertIsNone(bridge.bake_record(bpy.data.objects["Tube"]))
            self.assertUserDataUntouched()

    def test_undo_and_redo_after_bind_bake_and_clear(self):
        expected, _ = support.expected_tube_results(self.scene, self.src, self.tgt, self.pair, frames=[6])
        bpy.ops.ed.undo_push(message="start")
        self.assertEqual(bpy.ops.sketch_transfer.bind(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Bind")
        bpy.ops.ed.undo()
        self.assertUserDataUntouched()
        self.assertEqual(self.st_keys(), [])
        bpy.ops.ed.redo()
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})  # after undo/redo of a bind
        bpy.ops.ed.undo_push(message="Bake")
        self.assertClose(self.key("ST_0006"), expected[0])
        bpy.ops.ed.undo()
        self.assertEqual(self.st_keys(), [])
        self.assertUserDataUntouched()
        bpy.ops.ed.redo()
        self.assertClose(self.key("ST_0006"), expected[0])
        self.assertEqual(bpy.ops.sketch_transfer.clear(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Clear Bake")
        self.assertEqual(self.st_keys(), [])
        self.assertUserDataUntouched()
        bpy.ops.ed.undo()
        self.assertClose(self.key("ST_0006"), expected[0])
        bpy.ops.ed.redo()
        self.assertEqual(self.st_keys(), [])
        self.assertUserDataUntouched()
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})  # and a bake after all of it
        self.assertClose(self.key("ST_0006"), expected[0])


class BadInputTest(_TubeTest):
    def assertReports(self, op, words, **kw):
        before = (self.st_keys(), bridge.bake_record(self.tgt))
        with self.assertRaises(RuntimeError) as cm:
            op(**kw)
        self.assertIn(words, str(cm.exception))
        self.assertEqual((self.st_keys(), bridge.bake_record(bpy.data.objects["Tube"])), before)

    def test_no_target(self):
        self.s.target = None
        self.assertReports(bpy.ops.sketch_transfer.bake, "Choose a target mesh")

    def test_target_not_a_mesh(self):
        bpy.ops.curve.primitive_bezier_curve_add()
        self.s.target = bpy.context.active_object
        self.assertReports(bpy.ops.sketch_transfer.bind, "the target must be a mesh")

    def test_no_pairs(self):
        self.s.pairs.clear()
        self.assertReports(bpy.ops.sketch_transfer.bake, "Add at least one sketch pair")

    def test_no_stroke(self):
        ref = self.pair.target_stroke
        layer = blender_versions.find_layer(ref.object.data, ref.layer)
        ref.object.data.layers.remove(layer)
        blender_versions.ensure_layer(ref.object.data, ref.layer)
        self.assertReports(bpy.ops.sketch_transfer.bake, "Pair 'axis' has no target stroke")

    def test_no_source(self):
        self.pair.source = None
        self.assertReports(bpy.ops.sketch_transfer.bake, "Pair 'axis' has no source object")

    def test_empty_roi(self):
        api.set_stroke(self.pair, "target", [(50.0, 50.0, 50.0), (51.0, 50.0, 50.0)], placement="AS_IS")
        self.pair.target_radius = 0.01
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.bake()
        message = str(cm.exception)
        self.assertIn("Error", message)
        self.assertTrue("ROI" in message or "region" in message or "vert" in message, message)
        self.assertEqual(self.st_keys(), [])

    def test_vertex_count_changes(self):
        mod = self.src.modifiers.new("Decimate", "DECIMATE")
        mod.ratio = 1.0
        mod.keyframe_insert("ratio", frame=1)
        mod.ratio = 0.5
        mod.keyframe_insert("ratio", frame=5)
        self.assertReports(bpy.ops.sketch_transfer.bake, "a source must keep its vertex count")
        self.assertEqual(self.scene.frame_current, 1)

    def test_preview_reports_a_changing_vertex_count(self):
        self.scene.frame_set(5)
        mod = self.src.modifiers.new("Decimate", "DECIMATE")
        mod.ratio = 1.0
        mod.keyframe_insert("ratio", frame=1)
        mod.ratio = 0.5
        mod.keyframe_insert("ratio", frame=5)
        self.assertReports(bpy.ops.sketch_transfer.preview, "a source must keep its vertex count")
        self.assertFalse(bridge.preview_active(self.scene))
        self.assertNotIn(bridge.PREVIEW_RECORD, self.tgt)
        self.assertUserDataUntouched()

    def test_absolute_refused_with_user_keys(self):
        self.s.bake_mode = "ABSOLUTE"
        self.assertReports(bpy.ops.sketch_transfer.bake, "'Bulge'")


if __name__ == "__main__":
    support.run()
