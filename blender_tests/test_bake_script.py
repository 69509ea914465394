# SPDX-License-Identifier: GPL-3.0-or-later
"""The batch-bake script, run as a user would: a separate headless Blender on a saved .blend file."""

import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import bridge  # noqa: E402

SCRIPT = os.path.join(support.ADDON, "sketch_transfer", "scripts", "bake.py")


def run_script(blend, *args):
    cmd = [bpy.app.binary_path, "-b", blend, "--factory-startup", "--python-exit-code", "1",
           "--python", SCRIPT, "--"] + list(args)
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600,
                          errors="replace")
    return proc.returncode, proc.stdout


class BakeScriptTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.blend = os.path.join(self.tmp.name, "tubes.blend")
        support.tube_scene()
        bpy.ops.wm.save_as_mainfile(filepath=self.blend)

    def test_bake_save_and_export(self):
        out = os.path.join(self.tmp.name, "baked.blend")
        objs = os.path.join(self.tmp.name, "objs")
        code, text = run_script(self.blend, "--frames", "1:5", "--output", out, "--obj-dir", objs)
        self.assertEqual(code, 0, text)
        self.assertIn("baked 5 frames", text)
        bpy.ops.wm.open_mainfile(filepath=out)
        support.register()
        tube = bpy.data.objects["Tube"]
        names = [kb.name for kb in tube.data.shape_keys.key_blocks]
        self.assertEqual(names, ["Basis", "Bulge", "ST_0000", "ST_0001", "ST_0002", "ST_0003", "ST_0004"])
        self.assertEqual(bridge.bake_record(tube)["mode"], "RELATIVE")
        self.assertEqual(sorted(os.listdir(objs)), ["Tube_%04d.obj" % f for f in range(1, 6)])
        # the input file is untouched
        bpy.ops.wm.open_mainfile(filepath=self.blend)
        self.assertEqual([kb.name for kb in bpy.data.objects["Tube"].data.shape_keys.key_blocks], ["Basis", "Bulge"])

    def test_cache_mode_and_clear_in_place(self):
        cache = os.path.join(self.tmp.name, "tube.pc2")
        code, text = run_script(self.blend, "--mode", "cache", "--cache", cache, "--step", "2",
                                "--inbetweens", "1", "--save")
        self.assertEqual(code, 0, text)
        self.assertTrue(os.path.exists(cache))
        start, spacing, frames = bridge.read_pc2(cache)
        self.assertEqual((start, spacing, len(frames)), (1.0, 1.0, support.TUBE_FRAMES))
        code, text = run_script(self.blend, "--clear", "--save")
        self.assertEqual(code, 0, text)
        bpy.ops.wm.open_mainfile(filepath=self.blend)
        self.assertEqual(len(bpy.data.objects["Tube"].modifiers), 0)

    def test_errors_exit_non_zero_with_a_sentence(self):
        code, text = run_script(self.blend, "--frames", "9:1")
        self.assertNotEqual(code, 0)
        self.assertIn("sketch_transfer: error: The frame range ends (1) before it starts (9).", text)
        code, text = run_script(self.blend, "--mode", "absolute")
        self.assertNotEqual(code, 0)
        self.assertIn("'Bulge'", text)
        code, text = run_script(self.blend, "--frames", "one:two")
        self.assertNotEqual(code, 0)
        self.assertIn("--frames expects START:END", text)


if __name__ == "__main__":
    support.run()
