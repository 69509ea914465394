# SPDX-License-Identifier: GPL-3.0-or-later
"""Several targets in one scene (#15): each with its own pairs, options, bind, preview and bake; the
panel's operators work on the active target; switching, binding, baking, previewing, clearing or
removing one target never touches another's shape keys; undo per operation; a file saved with one
target per scene (by the add-on before several targets) opens unchanged. Real operators in
`blender -b` on the synthetic tube scene of support.py."""

import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import api, bridge, targets  # noqa: E402

# Saved by the add-on of commit 05b40af (one target per scene) on Blender 3.4.1: support.tube_scene()
# plus a muted pair 'tip' (weight 0.5), hole keep-centroid, key step 2, baked as 5 relative keys.
ONE_TARGET = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "one-target-per-scene.blend")


def st_keys(ob):
    key = ob.data.shape_keys
    return sorted(kb.name for kb in key.key_blocks if kb.name.startswith("ST_")) if key else []


def all_keys(ob):
    """name -> coordinates of every shape key of ``ob`` (for 'never touched' checks)."""
    key = ob.data.shape_keys
    return {kb.name: support.key_co(kb).tobytes() for kb in key.key_blocks} if key else {}


def second_target(scene, src):
    """A second target 'Tube B' (the tube target's mesh, placed elsewhere) with its own pair 'b axis'
    from 'Bender', added through the operator and selected. Returns (ob, settings, pair)."""
    tpos, ttris = support.tube_target()
    ob = support._object_from_arrays("Tube B", tpos, ttris)
    ob.location = (1.0, -3.0, 0.5)
    ob.rotation_euler = (math.radians(70), 0.0, math.radians(30))
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = ob
    assert bpy.ops.sketch_transfer.target_add() == {"FINISHED"}
    s = api.settings()
    assert s.target == ob, s.target
    pair = api.add_pair(src, name="b axis")
    api.set_stroke(pair, "source", support.world_points(src, [(0.0, 2.0 * i / 4, 0.0) for i in range(5)]),
                   placement="AS_IS")
    api.set_stroke(pair, "target", support.world_points(ob, [(0.0, 2.4 * i / 4, 0.0) for i in range(5)]),
                   placement="AS_IS")
    pair.auto_source_radius = pair.auto_target_radius = False
    pair.source_radius, pair.target_radius = 0.5, 0.6
    # its own options: under the default gradient transfer the hole rule only reaches the low-weight
    # placement term (2.9e-5 on this tube), so B also runs the MVC path, where it decides the shape
    s.hole = "KEEP_CENTROID"
    s.transfer = "MVC"
    return ob, s, pair


class OldFileTest(unittest.TestCase):
    def test_a_file_with_one_target_per_scene_opens_unchanged(self):
        support.require_core(self)
        support.register()
        bpy.ops.wm.open_mainfile(filepath=ONE_TARGET)
        scene = bpy.context.scene
        tube = bpy.data.objects["Tube"]
        self.assertEqual(api.targets(), [tube])
        s = api.settings()
        self.assertEqual(s.as_pointer(), scene.sketch_transfer.as_pointer())  # the first target is the scene's
        self.assertEqual([p.name for p in s.pairs], ["axis", "tip"])
        self.assertEqual([p.mute for p in s.pairs], [False, True])
        self.assertAlmostEqual(s.pairs[1].weight, 0.5, places=6)
        self.assertEqual((s.hole, s.key_step, s.rest_frame), ("KEEP_CENTROID", 2, 1))
        self.assertEqual(st_keys(tube), ["ST_%04d" % i for i in range(5)])
        baked = all_keys(tube)
        self.assertEqual(api.stale_reason(), "Not bound yet.")
        self.assertEqual(bpy.ops.sketch_transfer.bind(), {"FINISHED"})
        self.assertIsNone(api.stale_reason())
        self.assertIsNone(bridge.stale_bake_for_drawing(scene, bridge.bake_record(tube)))
        self.assertEqual(all_keys(tube), baked)  # a bind writes nothing
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        self.assertEqual(st_keys(tube), ["ST_%04d" % i for i in range(5)])


class SeveralTargetsTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def test_each_target_binds_and_bakes_on_its_own(self):
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        a_baked = all_keys(self.tgt)
        b, sb, pb = second_target(self.scene, self.src)
        self.assertEqual(api.targets(), [self.tgt, b])
        self.assertEqual([p.name for p in api.settings().pairs], ["b axis"])
        self.assertEqual(api.stale_reason(), "Not bound yet.")  # B has no binding yet; A keeps its own
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        self.assertEqual(st_keys(b), ["ST_%04d" % i for i in range(support.TUBE_FRAMES)])
        self.assertEqual(all_keys(self.tgt), a_baked)  # B's bake left A's keys alone
        self.assertEqual(bridge.cached(self.scene).target_name, "Tube B")
        # B's bake is what the engine gives for B alone (its own transfer and hole rule)
        expected, _ = support.expected_tube_results(self.scene, self.src, b, pb,
                                                    options={"hole": "keep-centroid", "transfer": "mvc"},
                                                    frames=[6])
        other, _ = support.expected_tube_results(self.scene, self.src, b, pb, frames=[6])  # A's options
        got = support.key_co(b.data.shape_keys.key_blocks["ST_0006"])
        self.assertLess(support.max_abs_diff(got, expected[0]), 2e-5)  # float32 keys (test_transfer's TOL)
        self.assertGreater(support.max_abs_diff(got, other[0]), 1e-3)
        # back on A: its binding is still cached and up to date, its bake not stale
        self.assertEqual(bpy.ops.sketch_transfer.target_select(index=0), {"FINISHED"})
        self.assertEqual(api.settings().target, self.tgt)
        self.assertIsNone(api.stale_reason())
        self.assertFalse(api.bind()["rebound"])
        self.assertIsNone(bridge.stale_bake_for_drawing(self.scene, bridge.bake_record(self.tgt)))
        # Clear Bake on A removes A's bake only
        b_baked = all_keys(b)
        self.assertEqual(bpy.ops.sketch_transfer.clear(), {"FINISHED"})
        self.assertEqual(st_keys(self.tgt), [])
        self.assertEqual(all_keys(b), b_baked)

    def test_previews_of_two_targets_run_side_by_side(self):
        a_before = all_keys(self.tgt)
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})
        b, _sb, _pb = second_target(self.scene, self.src)
        self.assertFalse(bridge.preview_active(self.scene))  # B's preview is off; A's runs
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})
        self.scene.frame_set(6)
        a_now = support.key_co(self.tgt.data.shape_keys.key_blocks[bridge.PREVIEW_KEY])
        b_now = support.key_co(b.data.shape_keys.key_blocks[bridge.PREVIEW_KEY])
        self.scene.frame_set(1)
        self.assertNotEqual(support.key_co(self.tgt.data.shape_keys.key_blocks[bridge.PREVIEW_KEY]), a_now)
        self.assertNotEqual(support.key_co(b.data.shape_keys.key_blocks[bridge.PREVIEW_KEY]), b_now)
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})  # B's off
        self.assertIsNone(b.data.shape_keys)  # B had no keys: the preview's Basis went too
        self.assertIn(bridge.PREVIEW_KEY, self.tgt.data.shape_keys.key_blocks)  # A's still runs
        self.assertEqual(bpy.ops.sketch_transfer.target_select(index=0), {"FINISHED"})
        self.assertTrue(bridge.preview_active(self.scene))
        self.assertEqual(bpy.ops.sketch_transfer.preview(), {"FINISHED"})
        self.assertEqual(all_keys(self.tgt), a_before)

    def test_a_job_keeps_its_target_when_the_panel_switches(self):
        b, _sb, _pb = second_target(self.scene, self.src)
        self.assertEqual(bpy.ops.sketch_transfer.target_select(index=0), {"FINISHED"})
        job = api.bake_job()
        steps = job.steps()
        next(steps)
        bpy.ops.sketch_transfer.target_select(index=1)  # the user picks B while A bakes
        self.assertEqual(api.settings().target, self.tgt)  # the job's target stays active meanwhile
        for _ in steps:
            pass
        self.assertEqual(len(st_keys(self.tgt)), support.TUBE_FRAMES)
        self.assertEqual(st_keys(b), [])
        self.assertEqual(api.settings().target, b)  # the panel's choice once the job is done

    def test_one_mesh_is_the_target_of_one_target_only(self):
        bpy.ops.sketch_transfer.target_add()
        api.set_target(self.tgt)
        pair = api.add_pair(self.src, name="again")
        api.set_stroke(pair, "source", [(0, 0, 0), (0, 1, 0)], placement="AS_IS")
        api.set_stroke(pair, "target", [(0, 0, 0), (0, 1, 0)], placement="AS_IS")
        with self.assertRaises(api.Error) as cm:
            api.bind()
        self.assertIn("'Tube' is the target of 2 targets of this scene (Target 1, Target 2)", str(cm.exception))

    def test_removing_the_first_target_keeps_the_seconds_binding_and_bake(self):
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        a_baked = all_keys(self.tgt)
        b, _sb, _pb = second_target(self.scene, self.src)
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        b_baked = all_keys(b)
        self.assertEqual(bpy.ops.sketch_transfer.target_select(index=0), {"FINISHED"})
        self.assertEqual(bpy.ops.sketch_transfer.target_remove(), {"FINISHED"})
        s = self.scene.sketch_transfer
        self.assertEqual(api.targets(), [b])
        self.assertEqual((s.target, [p.name for p in s.pairs], s.hole), (b, ["b axis"], "KEEP_CENTROID"))
        self.assertEqual(api.settings().as_pointer(), s.as_pointer())
        self.assertIsNone(api.stale_reason())  # B's binding moved with it
        self.assertFalse(api.bind()["rebound"])
        self.assertEqual(all_keys(self.tgt), a_baked)  # A's bake stays on its mesh
        self.assertEqual(all_keys(b), b_baked)
        self.assertEqual(bpy.ops.sketch_transfer.target_remove.poll(), False)  # the only target stays

    def test_undo_per_operation(self):
        bpy.ops.ed.undo_push(message="start")
        bpy.context.view_layer.objects.active = self.src
        self.assertEqual(bpy.ops.sketch_transfer.target_add(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Add Target")
        self.assertEqual(len(api.targets()), 2)
        self.assertIsNone(api.settings().target)  # the active mesh is a source: not taken as target
        self.assertEqual(bpy.ops.sketch_transfer.target_select(index=0), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Select Target")
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        bpy.ops.ed.undo_push(message="Bake")
        tube = bpy.data.objects["Tube"]
        self.assertEqual(len(st_keys(tube)), support.TUBE_FRAMES)
        bpy.ops.ed.undo()  # the bake
        self.assertEqual(st_keys(bpy.data.objects["Tube"]), [])
        self.assertEqual(targets.active_index(bpy.context.scene), 0)
        bpy.ops.ed.undo()  # the selection
        self.assertEqual(targets.active_index(bpy.context.scene), 1)
        bpy.ops.ed.undo()  # the new target
        self.assertEqual(len(api.targets()), 1)
        self.assertEqual(api.settings().target.name, "Tube")
        bpy.ops.ed.redo()
        self.assertEqual(len(api.targets()), 2)


if __name__ == "__main__":
    support.run()
