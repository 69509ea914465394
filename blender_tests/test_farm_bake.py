# SPDX-License-Identifier: GPL-3.0-or-later
"""The bake in pieces (docs/farm.md): bake.py --range writes pieces, --merge assembles them into one
PC2 byte-identical to one cache bake, and into shape keys + action equal to one relative bake; a
gap between pieces is an error naming the frames. The pieces and the cache merge are the commands
that the Flamenco job type (farm/flamenco/) makes, compiled by Node through the stand-in of
farm/tests/flamenco_standin.js and run here as a worker would run them; its `eval` expressions are
evaluated in this Blender. Each step is a separate headless Blender."""

import filecmp
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402
from test_bake_script import SCRIPT, run_script  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import blender_versions, bridge  # noqa: E402

REPO = os.path.dirname(support.HERE)
PLAN = ["--step", "4", "--inbetweens", "3"]   # keys at frames 1, 5, 9; 9 output frames, in-betweens at 1-3, 5-7
SPANS = [(0, 3), (3, 6), (6, 9)]              # farm.chunks(9, 3): edges on in-betweens (keys at 0, 4, 8)


def _shape_keys(path):
    bpy.ops.wm.open_mainfile(filepath=path)
    support.register()
    tube = bpy.data.objects["Tube"]
    key = tube.data.shape_keys
    blocks = [(kb.name, tuple(c for v in kb.data for c in v.co)) for kb in key.key_blocks]
    curves = sorted((fc.data_path, tuple(tuple(kp.co) for kp in fc.keyframe_points))
                    for fc in blender_versions.fcurves_of(key, key.animation_data.action))
    return blocks, curves, bridge.bake_record(tube)


def flamenco_job(settings):
    """The tasks the Flamenco job type makes for ``settings`` (None when Node is missing)."""
    exe = shutil.which("node")
    if exe is None:
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(settings, f)
    try:
        p = subprocess.run([exe, os.path.join(REPO, "farm", "tests", "flamenco_standin.js"),
                            os.path.join(REPO, "farm", "flamenco", "sketch_transfer_bake.js"), f.name],
                           capture_output=True, text=True, timeout=60)
    finally:
        os.unlink(f.name)
    if p.returncode != 0:
        raise AssertionError(p.stderr)
    return json.loads(p.stdout)


def run_task(task):
    """Runs a recorded blender-render command as a Flamenco worker would ({blender}, {blenderArgs})."""
    (cmd,) = task["commands"]
    p = cmd["parameters"]
    assert cmd["type"] == "blender-render" and p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}"
    argv = [bpy.app.binary_path, "-b", "--factory-startup"] + p["argsBefore"] + [p["blendfile"]] + p["args"]
    proc = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600,
                          errors="replace")
    return proc.returncode, proc.stdout


class FarmBakeTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.blend = os.path.join(self.tmp.name, "tubes.blend")
        support.tube_scene()
        bpy.ops.wm.save_as_mainfile(filepath=self.blend)

    def test_pieces_merge_into_the_same_cache_and_shape_keys(self):
        whole = os.path.join(self.tmp.name, "whole.pc2")
        code, text = run_script(self.blend, *PLAN, "--mode", "cache", "--cache", whole)
        self.assertEqual(code, 0, text)

        # The job type's settings as the Flamenco add-on fills them in: its evals, in this Blender.
        settings = bpy.context.scene.sketch_transfer
        settings.key_step, settings.inbetweens = 4, 3
        spec = flamenco_job({"blendfile": "x", "bake_script": "x", "output_frames": 1, "piece_dir": "x"})
        merged = os.path.join(self.tmp.name, "merged.pc2")
        if spec is not None:
            evals = {s["key"]: s["eval"] for s in spec["job_type"]["settings"] if "eval" in s}
            got = {k: eval(v, {"C": bpy.context, "bpy": bpy}) for k, v in evals.items()}
            self.assertEqual(os.path.realpath(got["blendfile"]), os.path.realpath(self.blend))
            self.assertEqual(os.path.realpath(got["bake_script"]), os.path.realpath(SCRIPT))
            job = flamenco_job({"blendfile": self.blend, "bake_script": got["bake_script"],
                                "output_frames": got["output_frames"], "chunks": len(SPANS),
                                "piece_dir": os.path.join(self.tmp.name, "pieces"), "mode": "cache",
                                "cache": merged, "output_blend": os.path.join(self.tmp.name, "merged-cache.blend"),
                                "extra_args": " ".join(PLAN)})
        else:  # no Node here (e.g. a Blender chroot of make test-matrix): the same commands, written out
            print("node not found: running the bake.py commands the job type makes without compiling it")
            got = {"output_frames": bridge.output_frame_count(bpy.context.scene)}
            base = ["--python-exit-code", "1", "--python", SCRIPT, "--"] + PLAN

            def task(name, args):
                return {"name": name, "commands": [{"type": "blender-render", "parameters": {
                    "exe": "{blender}", "exeArgs": "{blenderArgs}", "argsBefore": [], "blendfile": self.blend,
                    "args": base + args}}]}
            paths = [os.path.join(self.tmp.name, "pieces", "piece_%05d-%05d.pc2" % s) for s in SPANS]
            job = {"tasks": [task("bake-%d-%d" % s, ["--range", "%d:%d" % s, "--piece", p])
                             for s, p in zip(SPANS, paths)]
                   + [task("merge", ["--merge", *paths, "--mode", "cache", "--cache", merged, "--output",
                                     os.path.join(self.tmp.name, "merged-cache.blend")])]}
        self.assertEqual(got["output_frames"], 9)
        self.assertEqual([t["name"] for t in job["tasks"]], ["bake-%d-%d" % s for s in SPANS] + ["merge"])
        pieces = []
        for task, (a, b) in zip(job["tasks"], SPANS):
            code, text = run_task(task)
            self.assertEqual(code, 0, text)
            piece = os.path.join(self.tmp.name, "pieces", "piece_%05d-%05d.pc2" % (a, b))
            with open(piece + ".json") as f:
                self.assertEqual(json.load(f)["range"], {"start": a, "stop": b, "total": 9})
            pieces.append(piece)
        # the piece 3:6 evaluates all three key frames (1, 5, 9) and writes only frame 5 of them
        with open(pieces[1] + ".json") as f:
            self.assertEqual(json.load(f)["keys_evaluated"], 3)
        with open(pieces[0] + ".json") as f:
            self.assertEqual(json.load(f)["keys_evaluated"], 2)
        # the file that was baked from is untouched by a piece
        bpy.ops.wm.open_mainfile(filepath=self.blend)
        self.assertIsNone(bridge.bake_record(bpy.data.objects["Tube"]))

        code, text = run_task(job["tasks"][-1])     # the merge task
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
        self.assertIn("frames 3..5 are in no piece", text)
        self.assertFalse(os.path.exists(os.path.join(self.tmp.name, "x.pc2")))
        code, text = run_script(self.blend, *PLAN, "--range", "5:12", "--piece", os.path.join(self.tmp.name, "y.pc2"))
        self.assertNotEqual(code, 0)
        self.assertIn("--range 5:12: the bake has 9 output frames", text)


if __name__ == "__main__":
    support.run()
