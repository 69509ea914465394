# SPDX-License-Identifier: GPL-3.0-or-later
"""The add-on as an animator uses it (issue #15): pair renames and layers, the Draw button putting
back what it changed, a binding that is not stale right after a script's bind(), the messages a
user can act on, the per-pair diagnostics, the overlay and the pair operations. Real operators and
grease pencil in `blender -b`."""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import api, blender_versions, bridge, operators  # noqa: E402


def layer_names(ob):
    return sorted(blender_versions.layer_name(layer) for layer in ob.data.layers)


class PairLayerTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.s = self.scene.sketch_transfer
        self.sketch = self.pair.source_stroke.object

    def test_rename_onto_an_existing_pair_keeps_each_pairs_strokes(self):
        other = api.add_pair(self.src, name="other")
        api.set_stroke(other, "source", [(9.0, 9.0, 9.0), (9.0, 9.0, 10.0)], placement="AS_IS")
        mine = bridge.read_stroke(self.scene, self.pair, "source")
        theirs = bridge.read_stroke(self.scene, other, "source")
        self.pair.name = "other"
        self.assertNotEqual(self.pair.name, "other")  # pair names stay unique
        self.assertEqual(self.pair.name, "other.001")
        self.assertEqual(bridge.read_stroke(self.scene, self.pair, "source"), mine)
        self.assertEqual(bridge.read_stroke(self.scene, other, "source"), theirs)
        self.assertNotEqual(self.pair.source_stroke.layer, other.source_stroke.layer)

    def test_rename_onto_a_removed_pairs_layer_does_not_take_its_strokes(self):
        gone = api.add_pair(self.src, name="gone")
        api.set_stroke(gone, "source", [(9.0, 9.0, 9.0), (9.0, 9.0, 10.0)], placement="AS_IS")
        gone_layer = gone.source_stroke.layer
        bpy.ops.sketch_transfer.pair_remove()  # the active pair: 'gone'; its layer stays
        self.assertIn(gone_layer, layer_names(self.sketch))
        mine = bridge.read_stroke(self.scene, self.pair, "source")
        self.pair.name = "gone"
        self.assertEqual(self.pair.name, "gone")
        self.assertNotEqual(self.pair.source_stroke.layer, gone_layer)
        self.assertIn(gone_layer, layer_names(self.sketch))
        self.assertEqual(bridge.read_stroke(self.scene, self.pair, "source"), mine)

    def test_a_new_pair_never_reuses_a_removed_pairs_layer(self):
        # the case: remove the last pair, add one: it is 'Pair 1' again
        bpy.ops.sketch_transfer.pair_remove()
        bpy.ops.sketch_transfer.pair_add()
        first = self.s.pairs[0]
        self.assertEqual(first.name, "Pair 1")
        first.source = self.src
        api.set_stroke(first, "source", [(9.0, 9.0, 9.0), (9.0, 9.0, 10.0)], placement="AS_IS")
        old_layer = first.source_stroke.layer
        bpy.ops.sketch_transfer.pair_remove()
        bpy.ops.sketch_transfer.pair_add()
        pair = self.s.pairs[0]
        pair.source = self.src
        self.assertEqual(pair.name, "Pair 1")
        self.assertEqual(bpy.ops.sketch_transfer.draw_stroke(which="SOURCE"), {"FINISHED"})
        self.assertNotEqual(pair.source_stroke.layer, old_layer)
        self.assertIn(old_layer, layer_names(self.sketch))  # the removed pair's strokes stay
        self.assertEqual(blender_versions.layer_stroke_count(self.sketch, pair.source_stroke.layer, 1), 0)
        with self.assertRaises(bridge.BridgeError) as cm:
            bridge.read_stroke(self.scene, pair, "source")
        self.assertIn("has no source stroke", str(cm.exception))
        bpy.ops.object.mode_set(mode="OBJECT")


class DrawButtonTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.ts = self.scene.tool_settings

    def test_draw_puts_back_the_tool_settings_the_selection_and_object_mode(self):
        self.ts.gpencil_stroke_placement_view3d = "ORIGIN"
        if blender_versions.GP_V3:
            self.ts.use_gpencil_project_only_selected = False
        vl = bpy.context.view_layer
        for ob in vl.objects:
            ob.select_set(False)
        self.tgt.select_set(True)
        vl.objects.active = self.tgt
        self.assertEqual(bpy.ops.sketch_transfer.draw_stroke(which="SOURCE"), {"FINISHED"})
        sketch = self.pair.source_stroke.object
        self.assertEqual(sketch.mode, blender_versions.GP_DRAW_MODE)
        self.assertEqual(self.ts.gpencil_stroke_placement_view3d, "SURFACE")  # while drawing
        # the pen: a stroke lands on the pair's layer; the next depsgraph update sees it
        blender_versions.add_stroke(sketch, self.pair.source_stroke.layer, [(0, 0, 0), (0, 1, 0), (0, 2, 0)], 1)
        vl.update()
        # the watcher hands the rest to the Draw operator's next modal step (from the UI; the
        # modal path itself runs in test_ui_modal): here, what that step calls
        self.assertTrue(operators.pending_draws())
        operators.finish_draws()
        self.assertFalse(operators.pending_draws())
        self.assertEqual(sketch.mode, "OBJECT")
        self.assertEqual(self.ts.gpencil_stroke_placement_view3d, "ORIGIN")
        if blender_versions.GP_V3:
            self.assertFalse(self.ts.use_gpencil_project_only_selected)
        self.assertEqual(vl.objects.active, self.tgt)
        self.assertEqual([ob.name for ob in vl.objects.selected], ["Tube"])

    def test_leaving_draw_mode_by_hand_puts_back_the_tool_settings(self):
        self.ts.gpencil_stroke_placement_view3d = "CURSOR"
        self.assertEqual(bpy.ops.sketch_transfer.draw_stroke(which="TARGET"), {"FINISHED"})
        bpy.ops.object.mode_set(mode="OBJECT")
        bpy.context.view_layer.update()
        self.assertEqual(self.ts.gpencil_stroke_placement_view3d, "CURSOR")
        self.assertEqual(operators._DRAW_SESSIONS, {})


class StaleAfterScriptBindTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def test_a_moved_target_and_plane_without_a_depsgraph_update(self):
        api.bind()
        plane = bpy.data.objects.new("cut", None)
        self.scene.collection.objects.link(plane)
        plane.location = (2.0, 1.5, 0.3)
        self.pair.target_plane = plane
        self.tgt.location.x += 0.25  # a script: no depsgraph update in between
        self.assertTrue(api.bind()["rebound"])
        self.assertIsNone(api.stale_reason())
        self.assertFalse(api.bind()["rebound"])

    def test_keyed_target_and_plane_set_by_a_script(self):
        # The case (#15): a script sets a keyed plane and a keyed target somewhere else and
        # binds. The bind reads them at the rest frame, where their keys put them back; a signature
        # taken from the script's values said "The settings of pair ... changed" (the plane) and
        # "The target mesh or its placement changed" right after bind(), and the next preview bound again.
        plane = bpy.data.objects.new("cut", None)
        self.scene.collection.objects.link(plane)
        plane.location = (2.0, 1.5, 0.3)
        plane.keyframe_insert("location", frame=1)
        self.pair.target_plane = plane
        self.tgt.keyframe_insert("location", frame=1)
        bpy.context.view_layer.update()
        plane.location.x += 0.1  # the script's values, not keyed; no depsgraph update
        self.tgt.location.x += 0.25
        self.assertTrue(api.bind()["rebound"])
        self.assertIsNone(api.stale_reason())
        self.assertFalse(api.bind()["rebound"])
        bound = bridge.cached(self.scene)
        self.assertEqual(tuple(bound.target_matrix.translation), tuple(self.tgt.matrix_world.translation))


class PanelMemoTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def test_the_panels_stale_check_is_kept_until_a_change(self):
        api.bind()
        self.assertIsNone(bridge.stale_reason_for_drawing(self.scene))
        self.tgt.location.x += 0.5  # no depsgraph update yet: the kept answer stands
        self.assertIsNone(bridge.stale_reason_for_drawing(self.scene))
        bpy.context.view_layer.update()  # the change reaches the handler: checked again
        self.assertEqual(bridge.stale_reason_for_drawing(self.scene),
                         "Stale: The target mesh or its placement changed.")
        api.bind()
        self.assertIsNone(bridge.stale_reason_for_drawing(self.scene))


class MessagesTest(unittest.TestCase):
    """The verbatim cases of #15: messages name the pair and the panel's labels."""

    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.s = self.scene.sketch_transfer

    def test_empty_region_names_the_pair_and_the_panel_label(self):
        api.add_pair(self.src, name="second")  # the failing pair is not the first: no 0-based number
        other = self.s.pairs["second"]
        api.set_stroke(other, "source", support.world_points(self.src, [(0.0, 0.5 * i, 0.0) for i in range(4)]),
                       placement="AS_IS")
        api.set_stroke(other, "target", [(50.0, 50.0, 50.0), (51.0, 50.0, 50.0)], placement="AS_IS")
        other.auto_target_radius = False
        other.target_radius = 0.01
        with self.assertRaises(api.Error) as cm:
            api.bind()
        message = str(cm.exception)
        self.assertIn("Pair 'second'", message)
        self.assertIn("Target Radius", message)
        self.assertNotIn("target_radius", message)
        self.assertNotIn("pair 1", message)
        self.assertNotIn("ROI", message)

    def test_points_collapsed_by_snapping_are_named_as_such(self):
        cube = support.mesh_object("Box", [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                                   [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                                    (1, 5, 7, 3)])
        self.s.target = cube
        # beyond the corner (1, 1, 1): every point's nearest surface point is that corner
        api.set_stroke(self.pair, "target", [(5.0, 5.0, 5.0), (6.0, 6.0, 6.0), (7.0, 7.0, 7.0)])
        with self.assertRaises(api.Error) as cm:
            api.bind()
        message = str(cm.exception)
        self.assertIn("The 3 points of the target stroke of pair 'axis' all land on one point of 'Box'", message)
        self.assertNotIn("coincide", message)

    def test_points_off_the_mesh_are_counted(self):
        view = tuple(self.tgt.matrix_world.to_3x3() @ support.Vector((1.0, 0.0, 0.0)))
        local = [(0.0, 0.3 + 0.6 * i, 0.0) for i in range(9)]  # the tube is 2.4 long: 5 points beyond it
        api.set_stroke(self.pair, "target", support.world_points(self.tgt, local), view=view)
        result = api.bind()
        rec = result["diagnostics"][0]
        self.assertEqual(rec["dropped"], {"source": 0, "target": 5})
        self.assertFalse(rec["ok"])
        self.assertIn("5 of the 9 points of the target stroke miss 'Tube'", rec["warnings"][0])

    def test_the_target_as_a_source_is_refused(self):
        self.pair.source = self.tgt
        with self.assertRaises(api.Error) as cm:
            api.bind()
        self.assertIn("uses the target 'Tube' as its source", str(cm.exception))

    def test_a_source_without_animation_is_reported(self):
        self.src.data.shape_keys.animation_data_clear()
        summary = api.bake()
        self.assertEqual(len(summary["warnings"]), 1, summary["warnings"])
        self.assertIn("The source 'Bender' does not move from frame 1 to 9", summary["warnings"][0])
        self.assertEqual(api.bake()["warnings"], summary["warnings"])

    def test_an_animated_source_bakes_without_warnings(self):
        self.assertEqual(api.bake()["warnings"], [])
        rec = api.bind()["diagnostics"][0]
        self.assertTrue(rec["ok"], rec)
        self.assertGreater(rec["source_region"], 0)
        self.assertGreater(rec["target_region"], 0)

    def test_a_jump_of_an_inside_stroke_is_found(self):
        from sketch_transfer.bridge import diagnostics
        steady = [c for i in range(20) for c in (0.0, 0.1 * i, 0.0)]
        self.assertLess(diagnostics.largest_jump(steady)[0], 1.01)
        jumped = steady[:-3] + [1.5, 1.8, 0.0]  # the last point lands in another part
        ratio, where = diagnostics.largest_jump(jumped)
        self.assertGreater(ratio, diagnostics.JUMP_FACTOR)
        self.assertGreater(where, 0.75)


class PairOperationsTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.s = self.scene.sketch_transfer

    def test_reverse_makes_the_reversed_stroke_the_newest(self):
        before = bridge.read_stroke(self.scene, self.pair, "target")
        self.assertEqual(bpy.ops.sketch_transfer.stroke_reverse(which="TARGET"), {"FINISHED"})
        after = bridge.read_stroke(self.scene, self.pair, "target")
        self.assertEqual(len(after), len(before))
        for a, b in zip(after, reversed(before)):
            self.assertLess(max(abs(x - y) for x, y in zip(a, b)), 1e-6)
        self.assertEqual(bridge.stale_reason(self.scene), "Not bound yet.")
        api.bind()
        bpy.ops.sketch_transfer.stroke_reverse(which="TARGET")
        self.assertEqual(bridge.stale_reason(self.scene), "Stale: The target stroke of pair 'axis' changed.")

    def test_duplicate_binds_like_the_original(self):
        one = api.bind(force=True)["diagnostics"][0]
        self.assertEqual(bpy.ops.sketch_transfer.pair_duplicate(), {"FINISHED"})
        self.assertEqual([p.name for p in self.s.pairs], ["axis", "axis.001"])
        copy = self.s.pairs["axis.001"]
        self.assertNotEqual(copy.target_stroke.layer, self.pair.target_stroke.layer)  # its own layers
        for which in ("source", "target"):
            self.assertEqual(bridge.read_stroke(self.scene, copy, which), bridge.read_stroke(self.scene, self.pair,
                                                                                            which))
        two = api.bind()["diagnostics"]
        self.assertEqual([d["target_region"] for d in two], [one["target_region"]] * 2)
        self.assertEqual([d["source_region"] for d in two], [one["source_region"]] * 2)

    def test_mirror_adds_the_opposite_sides_pair(self):
        self.pair.name = "left leg"
        # a pair on one side of each tube: x > 0 in the objects' local frames
        api.set_stroke(self.pair, "source", support.world_points(self.src, [(0.1, 0.5 * i, 0.0) for i in range(5)]),
                       placement="AS_IS")
        api.set_stroke(self.pair, "target", support.world_points(self.tgt, [(0.15, 0.6 * i, 0.0) for i in range(5)]),
                       placement="AS_IS")
        self.assertEqual(bpy.ops.sketch_transfer.pair_mirror(axis="X"), {"FINISHED"})
        self.assertEqual([p.name for p in self.s.pairs], ["left leg", "right leg"])
        mirrored = self.s.pairs["right leg"]
        for which, ob, x in (("source", self.src, -0.1), ("target", self.tgt, -0.15)):
            inv = ob.matrix_world.inverted()
            for p in bridge.read_stroke(self.scene, mirrored, which):
                self.assertAlmostEqual((inv @ support.Vector(p)).x, x, places=5)
        self.assertEqual(len(api.bind()["diagnostics"]), 2)

    def test_mute_and_solo_choose_the_pairs_bound(self):
        bpy.ops.sketch_transfer.pair_duplicate()
        self.assertEqual(api.bind()["info"]["pair_count"], 2)
        self.s.pairs["axis.001"].mute = True
        self.assertEqual(bridge.stale_reason(self.scene), "Stale: Pairs were added, removed, muted or soloed.")
        self.assertEqual([d["name"] for d in api.bind()["diagnostics"]], ["axis"])
        self.s.pairs["axis.001"].mute = False
        self.s.pairs["axis.001"].solo = True
        self.assertEqual([d["name"] for d in api.bind()["diagnostics"]], ["axis.001"])
        self.s.pairs["axis.001"].solo = False
        for p in self.s.pairs:
            p.mute = True
        with self.assertRaises(api.Error) as cm:
            api.bind()
        self.assertIn("All 2 pairs are muted", str(cm.exception))


class StaleBakeTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def reason(self):
        bpy.context.view_layer.update()
        return bridge.stale_bake_for_drawing(self.scene, bridge.bake_record(self.tgt))

    def test_a_changed_stroke_animation_or_range_makes_the_bake_stale(self):
        api.bake()
        self.assertIsNone(self.reason())
        api.set_stroke(self.pair, "target", support.world_points(self.tgt, [(0.0, 0.5 * i, 0.0) for i in range(5)]),
                       placement="AS_IS")
        self.assertEqual(self.reason(), "Bake stale: The target stroke of pair 'axis' changed since the bake.")
        api.bake()
        self.assertIsNone(self.reason())
        key = self.src.data.shape_keys
        fc = next(fc for fc in blender_versions.fcurves_of(key, key.animation_data.action))
        fc.keyframe_points[0].co.y += 0.5  # the source's animation
        self.assertEqual(self.reason(), "Bake stale: The animation of source 'Bender' changed since the bake.")
        api.bake()
        self.assertIsNone(self.reason())
        self.scene.sketch_transfer.inbetweens = 1
        self.assertEqual(self.reason(),
                         "Bake stale: The frame range, key step or in-betweens changed since the bake.")


class ExportTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def test_export_without_a_bake_is_an_error(self):
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            with self.assertRaises(RuntimeError) as cm:
                bpy.ops.sketch_transfer.export_obj(directory=tmp)
            self.assertIn("'Tube' has no bake to export", str(cm.exception))
            with self.assertRaises(api.Error):
                api.export_fbx(os.path.join(tmp, "x.fbx"))
            self.assertEqual(os.listdir(tmp), [])

    def test_a_failed_obj_sequence_leaves_no_files(self):
        import tempfile
        api.bake()
        with tempfile.TemporaryDirectory() as tmp:
            blocker = os.path.join(tmp, "Tube_0005.obj")
            os.mkdir(blocker)  # frame 5 cannot be written: a folder holds its name
            with self.assertRaises(OSError):
                api.export_obj_sequence(tmp, start=1, end=9)
            self.assertEqual(os.listdir(tmp), ["Tube_0005.obj"])  # frames 1-4 were removed again
            os.rmdir(blocker)
            self.assertEqual(len(api.export_obj_sequence(tmp, start=1, end=9)), 9)


if __name__ == "__main__":
    support.run()
