# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender's real UI under a virtual display: Draw Source Stroke and a pen stroke made of window
events, then the modal Bake (timer slices), the window manager's undo step, and Esc cancelling with
nothing changed. Skipped without xvfb-run."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402

DRIVER = os.path.join(support.HERE, "ui", "modal_driver.py")


class ModalUiTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.result, cls.output, cls.skip, cls.no_core = None, "", None, False
        if not support.engine.core_available():
            cls.no_core = True  # setUp: a skip naming why, a failure under CI=true
            return
        xvfb = shutil.which("xvfb-run")
        if xvfb is None:
            cls.skip = "xvfb-run is not installed (apt-get install xvfb xauth)"
            return
        with tempfile.TemporaryDirectory() as tmp:
            blend = os.path.join(tmp, "tubes.blend")
            out = os.path.join(tmp, "result.json")
            support.tube_scene()
            bpy.context.scene.frame_set(3)
            bpy.ops.wm.save_as_mainfile(filepath=blend)
            cmd = [xvfb, "-a", "-s", "-screen 0 1280x800x24", bpy.app.binary_path, blend, "--factory-startup",
                   "--enable-event-simulate", "--python", DRIVER, "--", "--addon", support.ADDON, "--out", out]
            if os.environ.get("SKETCH_TRANSFER_SCREENSHOT"):
                cmd += ["--screenshot", os.environ["SKETCH_TRANSFER_SCREENSHOT"]]
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600,
                                  errors="replace")
            cls.output = "exit %d:\n%s" % (proc.returncode, proc.stdout[-3000:])
            if os.environ.get("SKETCH_TRANSFER_UI_LOG"):
                print(proc.stdout)
            if os.path.exists(out):
                with open(out) as fh:
                    cls.result = json.load(fh)

    def setUp(self):
        if self.no_core:
            support.require_core(self)
        if self.skip:
            self.skipTest(self.skip)
        if self.result is None:
            self.fail("the UI driver wrote no result (%s)" % self.output)
        self.assertNotIn("error", self.result, self.result.get("error"))

    def test_draw_button_and_a_pen_stroke(self):
        result = self.result
        from sketch_transfer import blender_versions
        self.assertEqual(result["draw"], ["RUNNING_MODAL"])  # the button waits for the stroke
        self.assertEqual(result["mode_after_draw"], blender_versions.GP_DRAW_MODE)
        if not result["has_brush"]:
            self.skipTest("this Blender has no grease-pencil brush to draw with (Debian's 4.3+ packages ship "
                          "no brush assets)")
        if blender_versions.GP_V3 and result["strokes_on_layer"] == 1:
            self.skipTest("simulated pen events made no grease pencil v3 stroke in this Blender")
        self.assertEqual(result["strokes_on_layer"], 2)
        self.assertGreaterEqual(result["drawn_points"], 3)
        # Grease pencil's surface placement leaves points a little off the surface (3.4: about 0.065
        # in front of it). The bind projects every point onto the pair's own mesh along the view.
        self.assertLess(result["drawn_max_distance"], 0.1, result["drawn_distances"])
        self.assertLess(result["sketch_max_distance"], 0.005)
        # the direction stored is the view the stroke was drawn in, not the one at the button press
        self.assertTrue(result["has_view"])
        for a, b in zip(result["view_stored"], result["view_when_drawing"]):
            self.assertAlmostEqual(a, b, places=5)
        self.assertGreater(sum(abs(a - b) for a, b in zip(result["view_at_button"], result["view_when_drawing"])),
                           0.1)
        # after the one stroke, Draw's timer left draw mode and put the placement back
        self.assertEqual(result["mode_after_stroke"], "OBJECT")
        self.assertEqual(result["placement_after_stroke"], result["placement_before_draw"])
        self.assertNotEqual(result["placement_before_draw"], "SURFACE")

    def test_every_panel_draws(self):
        from sketch_transfer import ui
        self.assertEqual(self.result["draw_errors"], [])
        for cls in ui.classes:
            self.assertGreater(self.result["drawn"].get(cls.__name__, 0), 0, cls.__name__ + " never drew")

    def test_modal_bake_undo_and_escape(self):
        result = self.result
        self.assertEqual(result["invoke"], ["RUNNING_MODAL"])
        self.assertEqual(result["keys_right_after_invoke"], 0)  # the work happens in timer slices
        self.assertEqual(result["keys_after_bake"], ["ST_%04d" % i for i in range(support.TUBE_FRAMES)])
        self.assertEqual(result["frame_after_bake"], 3)
        self.assertEqual(result["keys_after_undo"], [])  # the window manager's undo step
        self.assertEqual(result["invoke_long"], ["RUNNING_MODAL"])
        self.assertEqual(result["keys_after_escape"], [])
        self.assertEqual(result["frame_after_escape"], 7)


if __name__ == "__main__":
    support.run()
