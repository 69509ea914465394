# SPDX-License-Identifier: GPL-3.0-or-later
"""The bake in pieces (docs/farm.md): bake.py --range writes pieces, --merge assembles them into one
PC2 byte-identical to one cache bake, and into shape keys + action equal to one relative bake; a
gap between pieces is an error naming the frames. Each step is a separate headless Blender."""

import filecmp
import json
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402
from test_bake_script import run_script  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import bridge  # noqa: E402

PLAN = ["--step", "4", "--inbetweens", "3"]   # keys at frames 1, 5, 9; 9 output frames, in-betweens at 1-3, 5-7
SPANS = [(0, 2), (2, 6), (6, 9)]              # edges on in-betweens: each piece needs a key it does not write


def _shape_keys(path):
    bpy.ops.wm.open_mainfile(filepath=path)
    support.register()
    tube = bpy.data.objects["Tube"]
    key = tube.data.shape_keys
    blocks = [(kb.name, tuple(c for v in kb.data for c in v.co)) for kb in key.key_blocks]
    curves = sorted((fc.data_path, tuple(tuple(kp.co) for kp in fc.keyframe_points))
                    for fc in key.animation_data.action.fcurves)
    return blocks, curves, bridge.bake_record(tube)


class FarmBakeTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.blend = os.path.join(self.tmp.name, "tubes.blend")
        support.tube_scene()
        bpy.ops.wm.save_as_mainfile(filepath=self.blend)

    def pieces(self):
        out = []
        for a, b in SPANS:
            piece = os.path.join(self.tmp.name, "pieces", "tube_%d.pc2" % a)
            code, text = run_script(self.blend, *PLAN, "--range", "%d:%d" % (a, b), "--piece", piece)
            self.assertEqual(code, 0, text)
            with open(piece + ".json") as f:
                info = json.load(f)
            self.assertEqual(info["range"], {"start": a, "stop": b, "total": 9})
            out.append(piece)
        return out

    def test_pieces_merge_into_the_same_cache_and_shape_keys(self):
        whole = os.path.join(self.tmp.name, "whole.pc2")
        code, text = run_script(self.blend, *PLAN, "--mode", "cache", "--cache", whole)
        self.assertEqual(code, 0, text)
        pieces = self.pieces()
        # the piece 2:6 evaluates all three key frames (1, 5, 9) and writes only frame 5 of them
        with open(pieces[1] + ".json") as f:
            self.assertEqual(json.load(f)["keys_evaluated"], 3)
        with open(pieces[0] + ".json") as f:
            self.assertEqual(json.load(f)["keys_evaluated"], 2)
        # the file that was baked from is untouched by a piece
        bpy.ops.wm.open_mainfile(filepath=self.blend)
        self.assertIsNone(bridge.bake_record(bpy.data.objects["Tube"]))

        merged = os.path.join(self.tmp.name, "merged.pc2")
        code, text = run_script(self.blend, *PLAN, "--merge", os.path.join(self.tmp.name, "pieces"),
                                "--mode", "cache", "--cache", merged, "--output",
                                os.path.join(self.tmp.name, "merged-cache.blend"))
        self.assertEqual(code, 0, text)
        self.assertIn("merged 3 pieces: 9 frames (cache)", text)
        self.assertTrue(filecmp.cmp(whole, merged, shallow=False))

        one = os.path.join(self.tmp.name, "one.blend")
        code, text = run_script(self.blend, *PLAN, "--mode", "relative", "--output", one)
        self.assertEqual(code, 0, text)
        assembled = os.path.join(self.tmp.name, "assembled.blend")
        code, text = run_script(self.blend, *PLAN, "--merge", *reversed(pieces), "--mode", "relative",
                                "--output", assembled)
        self.assertEqual(code, 0, text)
        a, b = _shape_keys(one), _shape_keys(assembled)
        self.assertEqual(len(a[0]), 2 + 9)        # Basis, the user's Bulge, 9 bake keys
        self.assertEqual(a[0], b[0])
        self.assertEqual(a[1], b[1])
        self.assertEqual(a[2]["times"], b[2]["times"])

        # a gap is an error naming the frames, and nothing is written
        code, text = run_script(self.blend, *PLAN, "--merge", pieces[0], pieces[2], "--mode", "cache",
                                "--cache", os.path.join(self.tmp.name, "x.pc2"))
        self.assertNotEqual(code, 0)
        self.assertIn("frames 2..5 are in no piece", text)
        self.assertFalse(os.path.exists(os.path.join(self.tmp.name, "x.pc2")))
        code, text = run_script(self.blend, *PLAN, "--range", "5:12", "--piece", os.path.join(self.tmp.name, "y.pc2"))
        self.assertNotEqual(code, 0)
        self.assertIn("--range 5:12: the bake has 9 output frames", text)


if __name__ == "__main__":
    support.run()
