# SPDX-License-Identifier: GPL-3.0-or-later
"""Importing a mesh sequence or pose set as an animated source (issue #15), through the real
operator: it plays as the same source does in a job (offset, step, rest file), a point cache plays
the same, PLY files read like OBJ files, a bad file leaves nothing behind, and a source imported
this way, bound and baked with the real operators, gives the CLI's frames for the same job."""

import json
import os
import struct
import sys
import tempfile
import unittest
from array import array

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import api, bridge, cli, jobfile, objio, shapes  # noqa: E402
from sketch_transfer.bridge import sequence  # noqa: E402


def data_counts():
    return (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.shape_keys), len(bpy.data.actions))


def rounded(path, out):
    mesh = objio.read_obj(path)
    objio.write_obj(out, array("d", array("f", mesh.positions)), mesh)


def file_positions(path):
    return array("f", sequence.read_frame(path).positions)


class ImportPlaysLikeTheJobTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.folder = support.require_data(self, "horse-gallop")
        self.scene = support.empty_scene()
        self.scene.frame_start = 1

    def check_plays(self, ob, files, offset, step, frames):
        src = jobfile.sequence_source(files, os.path.dirname(files[0]), offset=offset, step=step)
        for f in frames:
            self.scene.frame_set(f)
            want = file_positions(src.frames[src.frame_at(f - 1)])
            self.assertLess(support.max_abs_diff(support.evaluated_co(ob), want), 1e-6, "frame %d" % f)

    def test_shape_keys_with_offset_and_step(self):
        before = len(bpy.data.objects)
        self.assertEqual(bpy.ops.sketch_transfer.import_sequence(directory=self.folder, pattern="*.obj",
                                                                 offset=3, step=2.5, y_up=False), {"FINISHED"})
        self.assertEqual(len(bpy.data.objects), before + 1)
        ob = bpy.context.active_object
        self.assertEqual(ob.name, "horse-gallop")
        self.assertEqual(len(ob.data.vertices), 8431)
        key = ob.data.shape_keys
        self.assertEqual(len(key.key_blocks), 24)  # Basis (file 1) and files 2..24
        self.assertEqual(key.key_blocks[1].name, "0002")
        files = sorted(os.path.join(self.folder, n) for n in os.listdir(self.folder) if n.endswith(".obj"))
        # before the start (frames 1..3), each file's first and last frame, between, after the end
        self.check_plays(ob, files, 3, 2.5, [1, 3, 4, 6, 7, 9, 10, 30, 60, 61, 62, 80])

    def test_a_pose_set_with_a_chosen_rest_file(self):
        folder = support.require_data(self, "cat-poses")
        names = sorted(n for n in os.listdir(folder) if n.endswith(".obj"))
        picked = [names[k] for k in (0, 2, 3, 5, 8)]
        bpy.ops.sketch_transfer.import_sequence(directory=folder, use="SELECTED", files=[{"name": n} for n in picked],
                                                rest_file=3, y_up=False, name="Cat")
        ob = bpy.data.objects["Cat"]
        files = [os.path.join(folder, n) for n in picked]
        self.assertEqual(len(ob.data.shape_keys.key_blocks), 5)  # Basis = the third pose, and the 4 others
        mesh = array("f", [0.0]) * (3 * len(ob.data.vertices))
        ob.data.vertices.foreach_get("co", mesh)
        self.assertEqual(support.max_abs_diff(mesh, file_positions(files[2])), 0.0)
        self.check_plays(ob, files, 0, 1, [1, 2, 3, 4, 5, 6, 9])
        self.assertAlmostEqual(ob.rotation_euler[0], 0.0)

    def test_selected_files_in_a_folder_relative_to_the_blend_file(self):
        folder = support.require_data(self, "cat-poses")
        names = sorted(n for n in os.listdir(folder) if n.endswith(".obj"))[:3]
        with tempfile.TemporaryDirectory() as tmp:
            os.mkdir(os.path.join(tmp, "poses"))
            for n in names:
                rounded(os.path.join(folder, n), os.path.join(tmp, "poses", n))
            bpy.ops.wm.save_as_mainfile(filepath=os.path.join(tmp, "scene.blend"))
            self.assertEqual(bpy.ops.sketch_transfer.import_sequence(directory="//poses/", use="SELECTED",
                                                                     files=[{"name": n} for n in names],
                                                                     y_up=False, name="Cat"), {"FINISHED"})
            ob = bpy.data.objects["Cat"]
            self.assertEqual(len(ob.data.shape_keys.key_blocks), 3)
            self.check_plays(ob, [os.path.join(tmp, "poses", n) for n in names], 0, 1, [1, 2, 3])

    def test_point_cache(self):
        with tempfile.TemporaryDirectory() as tmp:
            cache = os.path.join(tmp, "gallop.pc2")
            bpy.ops.sketch_transfer.import_sequence(directory=self.folder, pattern="00[01]*.obj", offset=1, step=2,
                                                    store="CACHE", cache_path=cache)
            ob = bpy.context.active_object
            self.assertIsNone(ob.data.shape_keys)
            self.assertEqual(ob.modifiers[0].type, "MESH_CACHE")
            self.assertAlmostEqual(ob.rotation_euler[0], 1.5707963, places=6)  # Y up -> Z up
            files = sorted(os.path.join(self.folder, n) for n in os.listdir(self.folder) if n < "0020")
            self.assertEqual(len(files), 19)
            self.check_plays(ob, files, 1, 2, [1, 2, 3, 4, 5, 20, 38, 39, 40, 45])

    def test_the_panel_route_and_one_undo_step(self):
        # invoked from the Active Pair panel the import becomes the pair's source
        scene, src, tgt, pair = support.tube_scene()
        before = data_counts()
        bpy.ops.ed.undo_push(message="before")
        bpy.ops.sketch_transfer.import_sequence(directory=self.folder, pattern="000[1-4].obj", set_pair_source=True)
        bpy.ops.ed.undo_push(message="import")
        pair = scene.sketch_transfer.pairs[0]
        self.assertEqual(pair.source.name, "horse-gallop")
        self.assertEqual(len(pair.source.data.shape_keys.key_blocks), 4)
        bpy.ops.ed.undo()
        self.assertNotIn("horse-gallop", bpy.data.objects)
        self.assertEqual(bpy.context.scene.sketch_transfer.pairs[0].source.name, "Bender")
        self.assertEqual(data_counts()[:2], before[:2])


class ImportErrorsTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        support.empty_scene()
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)

    def write(self, name, rings):
        pos, tris = shapes.tube(0.2, 2.0, rings, 16)
        objio.write_obj(os.path.join(self.tmp.name, name), pos, tris)
        return len(pos) // 3

    def test_a_file_with_other_vertices_is_named_and_nothing_is_left(self):
        n = self.write("pose_01.obj", 20)
        self.write("pose_02.obj", 20)
        m = self.write("pose_07.obj", 19)
        before = data_counts()
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name, pattern="pose_*.obj")
        self.assertIn("'pose_07.obj' has {:,} vertices, the first ('pose_01.obj') has {:,}".format(m, n),
                      str(cm.exception))
        self.assertEqual(data_counts(), before)

    def test_no_file_and_bad_settings(self):
        before = data_counts()
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name, pattern="*.obj")
        self.assertIn("Files: the pattern '*.obj' matches no file", str(cm.exception))
        self.write("a.obj", 5)
        self.write("b.obj", 5)
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name, rest_file=3)
        self.assertIn("Rest File 3 does not exist: the sequence has 2 files", str(cm.exception))
        with open(os.path.join(self.tmp.name, "c.obj"), "w") as f:
            f.write("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name)
        self.assertIn("Cannot read 'c.obj'", str(cm.exception))
        # a selected file that is gone by the time of the import: the panel's label, not the job file's field
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name, use="SELECTED",
                                                    files=[{"name": "a.obj"}, {"name": "gone.obj"}])
        self.assertIn("Files: file not found: %s" % os.path.join(self.tmp.name, "gone.obj"), str(cm.exception))
        self.assertNotIn("source.frames", str(cm.exception))
        self.assertEqual(data_counts(), before)

    def test_ply_ascii_and_binary_read_as_obj(self):
        pos, tris = shapes.tube(0.2, 2.0, 6, 8)
        n, m = len(pos) // 3, len(tris) // 3
        frames = [[c + 0.1 * k * (i % 3 == 0) for i, c in enumerate(pos)] for k in range(3)]
        header = ("ply\nformat %s 1.0\ncomment made by the test\nelement vertex %d\nproperty float x\n"
                  "property float y\nproperty float z\nproperty uchar red\nelement face %d\n"
                  "property list uchar int vertex_indices\nend_header\n")
        for k, p in enumerate(frames):
            p = array("f", p)
            with open(os.path.join(self.tmp.name, "f%d.ply" % k), "wb") as f:
                if k == 1:  # ascii
                    f.write((header % ("ascii", n, m)).encode())
                    f.write("".join("%r %r %r 7\n" % tuple(p[3 * i:3 * i + 3]) for i in range(n)).encode())
                    f.write("".join("3 %d %d %d\n" % tuple(tris[3 * t:3 * t + 3]) for t in range(m)).encode())
                else:
                    order = "<" if k == 0 else ">"
                    f.write((header % ("binary_little_endian" if k == 0 else "binary_big_endian", n, m)).encode())
                    for i in range(n):
                        f.write(struct.pack(order + "fffB", *p[3 * i:3 * i + 3], 7))
                    for t in range(m):
                        f.write(struct.pack(order + "Biii", 3, *tris[3 * t:3 * t + 3]))
        bpy.ops.sketch_transfer.import_sequence(directory=self.tmp.name, pattern="*.ply", y_up=False)
        ob = bpy.context.active_object
        self.assertEqual((len(ob.data.vertices), len(ob.data.polygons)), (n, m))
        scene = bpy.context.scene
        for k in range(3):
            scene.frame_set(scene.frame_start + k)
            self.assertLess(support.max_abs_diff(support.evaluated_co(ob), array("f", frames[k])), 1e-6)


class MasksImportTest(unittest.TestCase):
    """PNG masks (DAVIS camel, 10 frames) as a 2D source: the frames are the job reader's for the same
    'masks' source (jobfile.load_job + load_meshes, as the CLI reads a job)."""

    def test_masks_play_as_the_jobs_2d_source(self):
        support.require_core(self)
        masks = support.require_data(self, "video", "davis-camel", "masks")
        scene = support.empty_scene()
        scene.cursor.location = (0.5, 0.0, 2.0)
        before = data_counts()
        self.assertEqual(bpy.ops.sketch_transfer.import_masks(directory=masks, pattern="0000[0-9].png", step=2,
                                                              marker="top", points=150, scale=0.004),
                         {"FINISHED"})
        self.assertEqual(data_counts()[:2], (before[0] + 1, before[1] + 1))
        ob = bpy.context.active_object
        self.assertEqual(ob.name, "masks")
        self.assertEqual(len(ob.data.vertices), 152)  # the contour's points and the two apexes
        self.assertEqual(len(ob.data.shape_keys.key_blocks), 10)
        with tempfile.TemporaryDirectory() as tmp:
            target = os.path.join(tmp, "t.obj")
            with open(target, "w") as fh:
                fh.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
            job = {"format": jobfile.FORMAT, "target": {"mesh": target},
                   "sources": [{"name": "camel", "masks": os.path.join(masks, "0000[0-9].png"), "marker": "top",
                                "points": 150, "step": 2,
                                "plane": {"origin": [0.5, 0.0, 2.0], "x_axis": [1, 0, 0], "y_axis": [0, 0, -1],
                                          "scale": 0.004}}],
                   "pairs": [{"source_sketch": {"points": [[0, 0, 0], [1, 0, 0]]},
                              "target_sketch": {"points": [[0, 0, 0], [1, 0, 0]]}}]}
            path = os.path.join(tmp, "job.json")
            with open(path, "w") as fh:
                json.dump(job, fh)
            parsed = jobfile.load_job(path)
            loaded = jobfile.load_meshes(parsed)
        frames = loaded.source_frames[0]
        moved = 0.0
        for t in range(0, 21, 3):
            scene.frame_set(scene.frame_start + t)
            want = array("f", frames[t].positions)  # the mask the job shows at timeline frame t
            got = support.evaluated_co(ob)
            self.assertLess(support.max_abs_diff(got, want), 1e-6, "frame %d" % t)
            moved = max(moved, support.max_abs_diff(got, support.key_co(ob.data.shape_keys.key_blocks[0])))
        self.assertGreater(moved, 0.05)

    def test_bad_masks_change_nothing(self):
        support.require_core(self)
        support.empty_scene()
        before = data_counts()
        with tempfile.TemporaryDirectory() as tmp:
            with self.assertRaises(RuntimeError) as cm:
                bpy.ops.sketch_transfer.import_masks(directory=tmp)
            self.assertIn("Files:", str(cm.exception))
            with open(os.path.join(tmp, "00001.png"), "wb") as fh:
                fh.write(b"not a png")
            with self.assertRaises(RuntimeError) as cm:
                bpy.ops.sketch_transfer.import_masks(directory=tmp)
            self.assertIn("00001.png", str(cm.exception))
        self.assertEqual(data_counts(), before)


class ImportBindBakeTest(unittest.TestCase):
    """cat poses (step 2, offset 1) -> lion through the real operators, against the CLI's run."""

    PAIRS = 4

    def test_baked_frames_equal_the_cli(self):
        support.require_core(self)
        data = support.require_data(self, "cat-poses")
        lion_path = os.path.join(os.path.dirname(data), "static", "lion-reference.obj")
        example = os.path.join(support.ROOT, "examples", "cat-lion", "job.json")
        with open(example) as f:
            job = json.load(f)
        job["pairs"] = job["pairs"][:self.PAIRS]
        scene = support.empty_scene()
        scene.frame_start, scene.frame_end = 1, 19
        self.assertEqual(bpy.ops.sketch_transfer.import_sequence(directory=data, pattern="*.obj", offset=1, step=2,
                                                                 y_up=False, name="Cat"), {"FINISHED"})
        cat = bpy.data.objects["Cat"]
        verts, faces = support.read_obj(lion_path)
        lion = support.mesh_object("Lion", verts, faces)
        s = scene.sketch_transfer
        s.target = lion
        scene.frame_set(1)
        for spec in job["pairs"]:
            pair = api.add_pair(cat, name=spec["name"])
            for which in ("source", "target"):
                sk = spec[which + "_sketch"]
                placement = {"inside": "INSIDE", "surface": "SURFACE", "as-is": "AS_IS"}[sk.get("mode", "as-is")]
                api.set_stroke(pair, which, sk["points"], placement=placement, view=sk.get("view"))
                # the job gets the points the grease-pencil stroke holds (float32)
                sk["points"] = [list(p) for p in bridge.read_stroke(scene, pair, which)]
        self.assertEqual(bpy.ops.sketch_transfer.bind(), {"FINISHED"})
        self.assertEqual(bpy.ops.sketch_transfer.bake(), {"FINISHED"})
        key = lion.data.shape_keys
        self.assertEqual(len(key.key_blocks), 1 + 19)
        with tempfile.TemporaryDirectory() as tmp:
            # Blender holds vertices as float32: the CLI gets the same files rounded to float32 (in a
            # temporary folder), else the rounding of its inputs alone moves its output by ~1e-5
            os.mkdir(os.path.join(tmp, "cat"))
            for name in sorted(n for n in os.listdir(data) if n.endswith(".obj")):
                rounded(os.path.join(data, name), os.path.join(tmp, "cat", name))
            rounded(lion_path, os.path.join(tmp, "lion.obj"))
            job["target"]["mesh"] = os.path.join(tmp, "lion.obj")
            job["sources"][0]["frames"] = os.path.join(tmp, "cat", "*.obj")
            job["sources"][0].update({"offset": 1, "step": 2})
            path = os.path.join(tmp, "job.json")
            with open(path, "w") as f:
                json.dump(job, f)
            out = os.path.join(tmp, "out")
            self.assertEqual(cli.main(["run", path, "--out", out, "--quiet"]), 0)
            worst = 0.0
            moved = 0.0
            for i in range(19):
                want = array("f", objio.read_obj(os.path.join(out, "frame_%04d.obj" % i)).positions)
                got = support.key_co(key.key_blocks["ST_%04d" % i])
                worst = max(worst, support.max_abs_diff(got, want))
                moved = max(moved, support.max_abs_diff(got, support.key_co(key.key_blocks[0])))
        print("baked vs CLI: worst difference %.3g over 19 frames (motion up to %.3g)" % (worst, moved))
        # Both run the default transfer, "gradient" since 2026-12-18. Its solve carries the last float32
        # roundings of the inputs (Blender's shape-key mix of the imported poses) further than the MVC rows
        # did: measured 1.19e-6 (MVC path: below 1e-6, the bound before), 20 float32 steps at the lion's
        # size (0.57), against a motion of over 0.5; a wrong frame or pair differs by 1e-2 or more.
        self.assertLess(worst, 4e-6)
        self.assertGreater(moved, 0.5)


if __name__ == "__main__":
    support.run()
