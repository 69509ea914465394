# SPDX-License-Identifier: GPL-3.0-or-later
"""Settings versions (addon/sketch_transfer/versioning.py): a .blend saved while Transfer defaulted to
MVC keeps MVC and its result when opened by the add-on whose default is Gradient; new targets get
Gradient and keep it through a save."""

import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402

# Saved by the add-on of main at de91889 (Transfer's default MVC, not set in the file): support.tube_scene(user_key=
# False), baked as 9 relative shape keys (frames 1-9). Made by running that commit's blender_tests/support.py
# tube_scene() and api.bake() in Blender 3.4.1, then save_as_mainfile(compress=True).
OLD_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "transfer-mvc-default.blend")


def baked_keys(ob):
    from sketch_transfer import bridge
    keys = ob.data.shape_keys.key_blocks
    return [support.key_co(kb) for kb in keys if kb.name.startswith(bridge.KEY_PREFIX)]


class OldFileTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        support.register()

    def test_a_file_saved_with_the_mvc_default_keeps_mvc_and_its_result(self):
        from sketch_transfer import api, versioning
        bpy.ops.wm.open_mainfile(filepath=OLD_FILE)
        scene = bpy.context.scene
        s = scene.sketch_transfer
        self.assertEqual(s.settings_version, versioning.SETTINGS_VERSION)
        self.assertEqual(s.transfer, "MVC")
        self.assertTrue(s.is_property_set("transfer"))  # written into the file's settings, so it stays
        tgt = s.target
        saved = baked_keys(tgt)
        self.assertEqual(len(saved), 9)
        # the bake the old add-on made is what the new one makes from the same file
        api.bake()
        again = baked_keys(tgt)
        self.assertEqual(len(again), 9)
        worst = max(support.max_abs_diff(a, b) for a, b in zip(saved, again))
        self.assertLess(worst, 1e-5)
        # and the check can fail: the same file with the new default bakes a different result
        s.transfer = "GRADIENT"
        api.bake()
        gradient = baked_keys(tgt)
        moved = max(support.max_abs_diff(a, b) for a, b in zip(saved, gradient))
        print("\n  old file: MVC rebake differs by %.2e, the gradient bake by %.2e" % (worst, moved), end="")
        self.assertGreater(moved, 100 * max(worst, 1e-7))

    def test_a_file_saved_now_keeps_its_transfer(self):
        from sketch_transfer import api, versioning
        with tempfile.TemporaryDirectory() as folder:
            for value in ("GRADIENT", "MVC", None):  # None: left at the default (Gradient), not set
                scene, _src, tgt, _pair = support.tube_scene(user_key=False)
                s = scene.sketch_transfer
                self.assertEqual(s.transfer, "GRADIENT")  # the default of a new target
                # the home file's scene was stamped when it loaded; a scene made afterwards is at 0 until a save
                self.assertEqual(s.settings_version, versioning.SETTINGS_VERSION)
                extra = bpy.data.scenes.new("Made Later")
                self.assertEqual(extra.sketch_transfer.settings_version, 0)
                extra.sketch_transfer.target = tgt
                # a further target of the first scene (targets.py), made in this session too
                further = api.add_target(tgt, scene=scene)
                self.assertEqual((further.settings_version, further.transfer), (0, "GRADIENT"))
                if value is not None:
                    s.transfer = extra.sketch_transfer.transfer = further.transfer = value
                path = os.path.join(folder, "now-%s.blend" % value)
                first = scene.name
                bpy.ops.wm.save_as_mainfile(filepath=path)
                self.assertEqual(extra.sketch_transfer.settings_version, versioning.SETTINGS_VERSION)
                bpy.ops.wm.read_homefile(use_empty=True)
                bpy.ops.wm.open_mainfile(filepath=path)
                groups = [bpy.data.scenes[first].sketch_transfer, bpy.data.scenes["Made Later"].sketch_transfer,
                          bpy.data.scenes[first].sketch_transfer.targets[0]]
                for k, s in enumerate(groups):
                    self.assertEqual(s.settings_version, versioning.SETTINGS_VERSION, (path, k))
                    self.assertEqual(s.transfer, value or "GRADIENT", (path, k))
                    self.assertEqual(s.is_property_set("transfer"), value is not None, (path, k))

    def test_migrate_keeps_the_old_default_only_where_it_was_used_and_unset(self):
        from sketch_transfer import versioning
        s = support.empty_scene().sketch_transfer
        s.settings_version = 0  # as a file from before settings versions holds it
        self.assertFalse(versioning.in_use(s))
        self.assertFalse(versioning.migrate(s))  # no target, no pair: nothing to keep
        self.assertEqual((s.transfer, s.settings_version), ("GRADIENT", versioning.SETTINGS_VERSION))
        scene, _src, _tgt, _pair = support.tube_scene(user_key=False)
        s = scene.sketch_transfer
        s.settings_version = 0
        self.assertTrue(versioning.migrate(s))  # used and unset: the old default
        self.assertEqual(s.transfer, "MVC")
        s.settings_version = 0
        s.transfer = "GRADIENT"
        self.assertFalse(versioning.migrate(s))  # set: kept
        self.assertEqual(s.transfer, "GRADIENT")
        self.assertFalse(versioning.migrate(s))  # current: untouched


class TransferPanelTest(unittest.TestCase):
    """What the panel says about the transfer: the chosen mode, and that a point cloud runs MVC."""

    def setUp(self):
        support.require_core(self)
        support.register()

    def test_the_panel_and_the_bind_say_which_transfer_runs(self):
        from sketch_transfer import api, bridge, ui
        scene, _src, tgt, _pair = support.tube_scene(user_key=False)
        s = scene.sketch_transfer
        self.assertEqual(ui.transfer_note(s), ui.TRANSFER_NOTES["GRADIENT"])
        self.assertFalse(ui.runs_mvc(s))
        api.bake()
        self.assertEqual(ui.transfer_line(bridge.cached(scene), s), "Gradient transfer")
        s.transfer = "MVC"
        self.assertEqual(ui.transfer_note(s), ui.TRANSFER_NOTES["MVC"])
        # a point cloud: the same target's vertices without faces
        cloud = support.mesh_object("Cloud", [tuple(v.co) for v in tgt.data.vertices], [])
        cloud.matrix_world = tgt.matrix_world.copy()
        s.target = cloud
        s.transfer = "GRADIENT"
        self.assertTrue(ui.runs_mvc(s))
        self.assertEqual(ui.transfer_note(s), ui.TRANSFER_NOTES["CLOUD"])
        api.bake()
        bound = bridge.cached(scene)
        self.assertEqual(bound.info["transfer"], "mvc")
        self.assertEqual(ui.transfer_line(bound, s), "MVC transfer (the target is a point cloud)")


if __name__ == "__main__":
    support.run()
