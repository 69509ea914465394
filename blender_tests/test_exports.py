# SPDX-License-Identifier: GPL-3.0-or-later
"""Exports of the bake through Blender's own exporters (issue #15): the OBJ sequence through
wm.obj_export with its animation options (the same positions as the add-on's own writer and as
the evaluated target, from shape keys and from a point cache), a failed export that leaves no
partial sequence and an earlier export as it was, the selection and frame put back, no export
without a bake, and Alembic where this Blender has it (an error naming the build where not)."""

import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import api, bridge, objio  # noqa: E402
from sketch_transfer.bridge import export_blender  # noqa: E402


class ObjSequenceTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)

    def world_at(self, frame):
        self.scene.frame_set(frame)
        got, _ = bridge.evaluated_world(self.tgt, bpy.context.evaluated_depsgraph_get())
        return got

    def check_sequence(self, mode):
        self.scene.sketch_transfer.bake_mode = mode
        if mode == "CACHE":
            self.scene.sketch_transfer.cache_path = os.path.join(self.tmp.name, "tube.pc2")
        api.bake()
        self.assertTrue(export_blender.has_obj_exporter())
        self.src.select_set(True)
        bpy.context.view_layer.objects.active = self.src
        self.scene.frame_set(4)
        out, own = os.path.join(self.tmp.name, mode, "blender"), os.path.join(self.tmp.name, mode, "own")
        paths = api.export_obj_sequence(out, start=2, end=9)
        self.assertEqual([os.path.basename(p) for p in paths], ["Tube_%04d.obj" % f for f in range(2, 10)])
        self.assertEqual(sorted(os.listdir(out)), [os.path.basename(p) for p in paths])  # no work folder left
        own_paths = api.export_obj_sequence(own, start=2, end=9, exporter="BUILTIN")
        # put back: the frame, the selection and the active object
        self.assertEqual(self.scene.frame_current, 4)
        self.assertTrue(self.src.select_get())
        self.assertFalse(self.tgt.select_get())
        self.assertEqual(bpy.context.view_layer.objects.active, self.src)
        moved = 0.0
        for f, path, own_path in zip(range(2, 10), paths, own_paths):
            with open(path) as fh:
                text = fh.read()
            self.assertIn("\nvn ", text)  # Blender's exporter wrote it (the add-on's writer writes no normals)
            got = objio.read_obj(path)
            want = self.world_at(f)
            self.assertLess(support.max_abs_diff(got.positions, want), 2e-6, "frame %d" % f)
            self.assertLess(support.max_abs_diff(got.positions, objio.read_obj(own_path).positions), 2e-6)
            self.assertEqual(list(got.face_indices), list(objio.read_obj(own_path).face_indices))
            moved = max(moved, support.max_abs_diff(got.positions, self.world_at(1)))
        self.assertGreater(moved, 0.1)

    def test_shape_key_bake(self):
        self.check_sequence("RELATIVE")

    def test_point_cache_bake(self):
        self.check_sequence("CACHE")

    def test_a_failed_export_leaves_no_partial_sequence(self):
        api.bake()
        out = self.tmp.name
        with open(os.path.join(out, "Tube_0003.obj"), "w") as fh:
            fh.write("# an earlier export\n")
        os.mkdir(os.path.join(out, "Tube_0005.obj"))  # frame 5 cannot be written: a folder holds its name
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.export_obj(directory=out)
        self.assertIn("Cannot write the OBJ sequence", str(cm.exception))
        self.assertEqual(sorted(os.listdir(out)), ["Tube_0003.obj", "Tube_0005.obj"])
        with open(os.path.join(out, "Tube_0003.obj")) as fh:
            self.assertEqual(fh.read(), "# an earlier export\n")
        blocked = os.path.join(out, "a file")
        with open(blocked, "w"):
            pass
        with self.assertRaises(RuntimeError):  # the folder is a file: the exporter cannot make it
            bpy.ops.sketch_transfer.export_obj(directory=os.path.join(blocked, "seq"))

    def test_no_bake_no_export(self):
        for exporter in ("BLENDER", "BUILTIN"):
            with self.assertRaises(api.Error) as cm:
                api.export_obj_sequence(self.tmp.name, exporter=exporter)
            self.assertIn("'Tube' has no bake to export", str(cm.exception))
        with self.assertRaises(api.Error) as cm:
            api.export_alembic(os.path.join(self.tmp.name, "t.abc"))
        self.assertIn("'Tube' has no bake to export", str(cm.exception))
        self.assertEqual(os.listdir(self.tmp.name), [])


class SuggestedPathTest(unittest.TestCase):
    """Export FBX / Alembic remember their last file path (Blender keeps an operator's properties): the
    dialog for another target must offer that target's name, in the folder the user chose last."""

    def test_each_target_gets_its_own_name(self):
        first = export_blender.suggested_path("", "", "camel", ".fbx")
        self.assertEqual(first, "camel.fbx")
        chosen = os.path.join("/renders", "camel_take2.fbx")  # the user's choice in the dialog
        self.assertEqual(export_blender.suggested_path(chosen, "camel", "camel", ".fbx"), chosen)
        self.assertEqual(export_blender.suggested_path(chosen, "camel", "Lion Cub", ".fbx"),
                         os.path.join("/renders", "Lion_Cub.fbx"))
        self.assertEqual(export_blender.suggested_path("", "", None, ".abc"), "sketch_transfer.abc")

    def test_operators_remember_the_target(self):
        from sketch_transfer import io_operators, operators
        for op in (operators.SKETCH_TRANSFER_OT_export_fbx, io_operators.SKETCH_TRANSFER_OT_export_alembic):
            self.assertIn("made_for", op.__annotations__, op.bl_idname)


class AlembicTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        api.bake()

    def test_alembic_or_a_clear_error(self):
        path = os.path.join(self.tmp.name, "tube.abc")
        if not export_blender.has_alembic():
            with self.assertRaises(api.Error) as cm:
                api.export_alembic(path)
            self.assertIn("was built without Alembic", str(cm.exception))
            self.assertFalse(bpy.ops.sketch_transfer.export_alembic.poll())
            self.assertEqual(os.listdir(self.tmp.name), [])
            self.skipTest("this Blender (%s) has no Alembic exporter; the error was checked"
                          % bpy.app.version_string)
        api.export_alembic(path, start=1, end=9)
        self.assertEqual(os.listdir(self.tmp.name), ["tube.abc"])
        want = {}
        for f in (1, 5, 9):
            self.scene.frame_set(f)
            want[f], _ = bridge.evaluated_world(self.tgt, bpy.context.evaluated_depsgraph_get())
        before = set(bpy.data.objects)
        bpy.ops.wm.alembic_import(filepath=path, as_background_job=False)
        imported = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
        self.assertEqual(len(imported), 1)
        for f in (1, 5, 9):
            self.scene.frame_set(f)
            got, _ = bridge.evaluated_world(imported[0], bpy.context.evaluated_depsgraph_get())
            self.assertLess(support.max_abs_diff(got, want[f]), 1e-5, "frame %d" % f)


if __name__ == "__main__":
    support.run()
