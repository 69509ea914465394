# SPDX-License-Identifier: GPL-3.0-or-later
"""The CLI end to end on generated meshes: demo, report.json, in-betweens, --frames, --force, and
that a run failing or interrupted half-way leaves no output. Skipped without the compiled core."""

import json
import os
import tempfile
import unittest
from unittest import mock

from sketch_transfer import cli, jobfile, objio, shapes

from . import support


def tube_job(folder, frames=4, **top):
    """Writes a small tube source animation (a translation growing with the frame) and a target tube."""
    src_pos, src_tri = shapes.tube(0.2, 2.0, 8, 10)
    tgt_pos, tgt_tri = shapes.tube(0.3, 2.0, 10, 12, centre_x=1.0)
    os.makedirs(os.path.join(folder, "src"), exist_ok=True)
    for f in range(frames):
        moved = src_pos[:]
        for i in range(2, len(moved), 3):
            moved[i] += 0.1 * f
        objio.write_obj(os.path.join(folder, "src", f"{f:04d}.obj"), moved, src_tri)
    objio.write_obj(os.path.join(folder, "target.obj"), tgt_pos, tgt_tri)
    job = {
        "format": jobfile.FORMAT,
        "target": {"mesh": "target.obj"},
        "sources": [{"name": "tube", "frames": "src/*.obj"}],
        "pairs": [{"name": "axis", "source": "tube",
                   "source_sketch": {"points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]], "mode": "as-is"},
                   "target_sketch": {"points": [[1, 0, 0], [1, 1, 0], [1, 2, 0]], "mode": "as-is"},
                   "source_radius": 0.6, "target_radius": 0.7, "scale": 1.0}],
        # the MVC path, unsmoothed: exact for the translation (the gradient transfer is tested below)
        "options": {"transfer": "mvc", "solver": "none", "eq52": False},
    }
    job.update(top)
    path = os.path.join(folder, "job.json")
    support.write_json(path, job)
    return path, tgt_pos


class CliRuns(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.dir = self.tmp.name

    def out(self, name="out"):
        return os.path.join(self.dir, "results", name)

    def leftovers(self):
        parent = os.path.join(self.dir, "results")
        return sorted(os.listdir(parent)) if os.path.isdir(parent) else []

    def test_run_writes_frames_and_report(self):
        job, rest = tube_job(self.dir)
        code, stdout, stderr = support.run_cli("run", job, "--out", self.out())
        self.assertEqual(code, 0, stderr)
        self.assertEqual(stdout, "")
        self.assertIn("wrote 4 frames", stderr)
        names = sorted(os.listdir(self.out()))
        self.assertEqual(names, ["frame_0000.obj", "frame_0001.obj", "frame_0002.obj", "frame_0003.obj",
                                 "report.json"])
        self.assertEqual(self.leftovers(), ["out"])
        with open(os.path.join(self.out(), "report.json")) as f:
            report = json.load(f)
        self.assertEqual(report["format"], "sketch-transfer-report/1")
        self.assertEqual(set(report), {"format", "job", "seconds", "counts", "displacement", "options", "warnings",
                                       "pairs", "frames", "transfer", "job_format", "weight_rows"})
        self.assertEqual(report["transfer"], "mvc")
        self.assertEqual(report["weight_rows"], "mvc")
        self.assertEqual(report["job_format"], "sketch-transfer-job/2")
        s = report["seconds"]
        for key in ("bind", "per_frame", "per_keyframe", "read", "write", "total"):
            self.assertGreaterEqual(s[key], 0.0, key)
        self.assertIn("weights", s["stages"])
        c = report["counts"]
        self.assertEqual((c["keyframes"], c["output_frames"], c["pairs"]), (4, 4, 1))
        self.assertEqual(c["target_vertices"], len(rest) // 3)
        self.assertEqual(c["covered_vertices"] + c["uncovered_vertices"], c["target_vertices"])
        self.assertEqual(report["pairs"][0]["name"], "axis")
        self.assertEqual(report["pairs"][0]["source"], "tube")
        self.assertEqual(report["options"]["solver"], "none")
        self.assertEqual(report["options"]["eq52"], "off")
        self.assertEqual(report["options"]["window"], 0.18)  # default filled in
        self.assertEqual([fr["keyframe"] for fr in report["frames"]], [0, 1, 2, 3])
        # Output = target translated like the source (0.1 per frame along z), faces kept.
        for f in range(4):
            m = objio.read_obj(os.path.join(self.out(), f"frame_{f:04d}.obj"))
            want = rest[:]
            for i in range(2, len(want), 3):
                want[i] += 0.1 * f
            self.assertLess(support.max_distance(m.positions, want), 1e-9)
            self.assertAlmostEqual(report["frames"][f]["max_displacement"], 0.1 * f, places=9)
        self.assertEqual(m.triangle_count, c["target_triangles"])

    def test_inbetweens_keyframes_frames_and_outputs(self):
        job, rest = tube_job(self.dir, frames=5, keyframes=[0, 2, 4], inbetweens=1,
                             outputs={"frames": "anim/f{index:03d}.obj", "report": "meta/report.json"})
        code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual((code, stderr), (0, ""))
        files = sorted(os.listdir(os.path.join(self.out(), "anim")))
        self.assertEqual(files, [f"f{i:03d}.obj" for i in range(5)])
        with open(os.path.join(self.out(), "meta", "report.json")) as f:
            report = json.load(f)
        self.assertEqual([fr.get("t") for fr in report["frames"]], [None, 0.5, None, 0.5, None])
        self.assertEqual(report["frames"][1]["between"], [0, 2])
        zs = [objio.read_obj(os.path.join(self.out(), "anim", n)).positions[2] - rest[2] for n in files]
        for got, want in zip(zs, [0.0, 0.1, 0.2, 0.3, 0.4]):
            self.assertAlmostEqual(got, want, places=9)
        # --frames 2: the first two key frames and the in-between that joins them.
        code, _, _ = support.run_cli("run", job, "--out", self.out("two"), "--quiet", "--frames", "2")
        self.assertEqual(code, 0)
        self.assertEqual(len(os.listdir(os.path.join(self.out("two"), "anim"))), 3)

    def test_failure_half_way_leaves_nothing(self):
        job, _ = tube_job(self.dir)
        real = objio.write_obj
        calls = []

        def failing(path, *args, **kw):
            calls.append(path)
            if len(calls) == 3:
                raise OSError(28, "No space left on device", path)
            return real(path, *args, **kw)

        with mock.patch.object(cli.objio, "write_obj", failing):
            code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 1)
        self.assertEqual(len(stderr.splitlines()), 1)
        self.assertIn("No space left on device", stderr)
        self.assertEqual(self.leftovers(), [])
        self.assertFalse(os.path.exists(os.path.join(self.dir, "results")), "created parent not removed")

    def test_interrupt_leaves_nothing_and_keeps_an_old_result(self):
        job, _ = tube_job(self.dir)
        code, _, _ = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 0)
        before = sorted(os.listdir(self.out()))

        def interrupted(*args, **kw):
            raise KeyboardInterrupt

        with mock.patch.object(cli.objio, "write_obj", interrupted):
            code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet", "--force")
        self.assertEqual(code, 130)
        self.assertIn("interrupted", stderr)
        self.assertEqual(sorted(os.listdir(self.out())), before)
        self.assertEqual(self.leftovers(), ["out"])

    def test_force_replaces_and_empty_folder_is_used(self):
        job, _ = tube_job(self.dir)
        os.makedirs(self.out())
        code, _, _ = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 0)
        code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 0, "a previous result is replaced without --force: " + stderr)
        with open(os.path.join(self.out(), "stale.txt"), "w") as f:
            f.write("x")
        code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 2, stderr)
        self.assertIn("not a previous result", stderr)
        code, _, _ = support.run_cli("run", job, "--out", self.out(), "--quiet", "--force")
        self.assertEqual(code, 0)
        self.assertNotIn("stale.txt", os.listdir(self.out()))
        self.assertEqual(self.leftovers(), ["out"])

    def test_engine_error_exit_and_message(self):
        job, _ = tube_job(self.dir)
        with open(job) as f:
            data = json.load(f)
        data["pairs"][0]["target_sketch"] = {"points": [[9, 0, 0], [9, 1, 0]], "mode": "surface", "view": [0, 0, 1]}
        support.write_json(job, data)
        code, _, stderr = support.run_cli("run", job, "--out", self.out(), "--quiet")
        self.assertEqual(code, 2)
        self.assertEqual(len(stderr.splitlines()), 1, stderr)
        self.assertEqual(self.leftovers(), [])

    def run_report(self, job, name):
        code, _, stderr = support.run_cli("run", job, "--out", self.out(name), "--quiet")
        self.assertEqual(code, 0, stderr)
        with open(os.path.join(self.out(name), "report.json")) as f:
            return json.load(f)

    def frame_bytes(self, name, count):
        out = []
        for f in range(count):
            with open(os.path.join(self.out(name), f"frame_{f:04d}.obj"), "rb") as fh:
                out.append(fh.read())
        return out

    def check_says(self, job):
        code, _, stderr = support.run_cli("check", job)
        self.assertEqual(code, 0, stderr)
        return stderr

    def test_format_1_keeps_the_mvc_transfer(self):
        """A format-1 job without "transfer" runs the MVC path byte for byte as with "transfer": "mvc"
        written out; format 2 without it runs the gradient transfer; check says what run reports."""
        given, _ = tube_job(os.path.join(self.dir, "given"), options={"window": 0.18, "eq52": True},
                           format="sketch-transfer-job/1")
        explicit, _ = tube_job(os.path.join(self.dir, "explicit"), format="sketch-transfer-job/1",
                              options={"window": 0.18, "eq52": True, "transfer": "mvc"})
        new, _ = tube_job(os.path.join(self.dir, "new"), options={"window": 0.18, "eq52": True})
        asked, _ = tube_job(os.path.join(self.dir, "asked"), format="sketch-transfer-job/1",
                           options={"window": 0.18, "eq52": True, "transfer": "gradient"})
        reports = {name: self.run_report(job, name)
                   for name, job in (("given", given), ("explicit", explicit), ("new", new), ("asked", asked))}
        self.assertEqual(self.frame_bytes("given", 4), self.frame_bytes("explicit", 4))
        self.assertNotEqual(self.frame_bytes("given", 4), self.frame_bytes("new", 4))
        self.assertEqual(self.frame_bytes("new", 4), self.frame_bytes("asked", 4))
        for name, transfer, fmt in (("given", "mvc", 1), ("explicit", "mvc", 1), ("new", "gradient", 2),
                                    ("asked", "gradient", 1)):
            with self.subTest(name):
                r = reports[name]
                self.assertEqual((r["transfer"], r["options"]["transfer"]), (transfer, transfer))
                self.assertEqual(r["job_format"], f"sketch-transfer-job/{fmt}")
        self.assertIn("transfer 'mvc': the default of job format 1", self.check_says(given))
        self.assertIn("transfer 'mvc': set in the job's options", self.check_says(explicit))
        self.assertIn("transfer 'gradient': the default of job format 2", self.check_says(new))
        self.assertIn("transfer 'gradient': set in the job's options", self.check_says(asked))

    def test_surface_anchor_reports_no_rows(self):
        """gradient_anchor "surface" computes no MVC row: the report says so (weight_rows) instead of counting
        0 rejected and 0 fallback rows as if they had been checked; the default anchor computes them."""
        surface, _ = tube_job(os.path.join(self.dir, "surface"), options={"gradient_anchor": "surface"})
        default, _ = tube_job(os.path.join(self.dir, "default"), options={})
        r = self.run_report(surface, "surface")
        self.assertEqual((r["transfer"], r["weight_rows"]), ("gradient", "none, gradient transfer"))
        c = r["counts"]
        self.assertEqual((c["weight_nonzeros"], c["rejected_rows"], c["fallback_rows"]), (0, 0, 0))
        d = self.run_report(default, "default")
        self.assertEqual((d["transfer"], d["weight_rows"]), ("gradient", "mvc"))
        self.assertGreater(d["counts"]["weight_nonzeros"], 0)

    def test_fit_anchor_reports_no_rows(self):
        """gradient_anchor "fit" computes no MVC row either (docs/quality.md, the fit anchor): the report says so, the
        option is reported as used, and the output moves."""
        fit, _ = tube_job(os.path.join(self.dir, "fit"), options={"gradient_anchor": "fit"})
        r = self.run_report(fit, "fit")
        self.assertEqual((r["transfer"], r["weight_rows"]), ("gradient", "none, gradient transfer"))
        c = r["counts"]
        self.assertEqual((c["weight_nonzeros"], c["rejected_rows"], c["fallback_rows"]), (0, 0, 0))
        self.assertEqual(r["options"]["gradient_anchor"], "fit")
        self.assertGreater(r["displacement"]["max"], 0.0)

    def test_point_cloud_target_says_it_runs_mvc(self):
        job, rest = tube_job(self.dir, options={})
        cloud = os.path.join(self.dir, "target.obj")
        with open(cloud, "w") as f:
            f.writelines(f"v {rest[i]!r} {rest[i + 1]!r} {rest[i + 2]!r}\n" for i in range(0, len(rest), 3))
        self.assertIn("transfer 'mvc': the target is a point cloud", self.check_says(job))
        report = self.run_report(job, "cloud")
        self.assertEqual((report["transfer"], report["options"]["transfer"]), ("mvc", "gradient"))
        self.assertTrue(any("point cloud: the gradient transfer needs triangles" in w for w in report["warnings"]),
                        report["warnings"])

    def test_demo(self):
        code, stdout, stderr = support.run_cli("demo", "--out", self.out(), "--quiet")
        self.assertEqual(code, 0, stderr)
        self.assertEqual(stderr, "")
        self.assertIn("largest target displacement", stdout)
        names = os.listdir(self.out())
        self.assertEqual(len(names), 25)
        with open(os.path.join(self.out(), "report.json")) as f:
            report = json.load(f)
        self.assertEqual(report["counts"]["output_frames"], 24)
        self.assertEqual(report["counts"]["uncovered_vertices"], 0)
        self.assertEqual(report["transfer"], "gradient")  # the demo runs the defaults
        self.assertIn("gradient transfer", stdout)
        frame0 = objio.read_obj(os.path.join(self.out(), "frame_0000.obj"))
        _, loaded = cli.demo_job()
        self.assertLess(support.max_distance(frame0.positions, loaded.target.positions), 1e-9)  # rest frame
        # The bend is toward +z and reaches the top: its top cap centre moves by over half the length.
        top = objio.read_obj(os.path.join(self.out(), "frame_0012.obj")).positions[-3:]
        self.assertGreater(top[2], 1.0)
        self.assertLess(top[1], 2.0)


if __name__ == "__main__":
    unittest.main()
