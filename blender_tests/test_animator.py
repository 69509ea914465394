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


if __name__ == "__main__":
    support.run()
