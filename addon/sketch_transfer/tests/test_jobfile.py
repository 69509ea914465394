# SPDX-License-Identifier: GPL-3.0-or-later
"""Job files: a valid job parses; a catalogue of bad jobs each fails with exit 2, one line naming the
field, and no output folder (nor a partial one) left behind. None of this needs the compiled core."""

import copy
import json
import os
import subprocess
import sys
import tempfile
import unittest

from sketch_transfer import engine, jobfile, objio

from . import support

INSIDE_MSG = "pairs[0].target_sketch.mode: expected one of 'as-is', 'surface', 'inside', got 'inner'"


def base_job():
    return {
        "format": jobfile.FORMAT,
        "target": {"mesh": "target.obj"},
        "sources": [{"name": "octa", "frames": ["src/0001.obj", "src/0002.obj"]}],
        "pairs": [{
            "name": "axis",
            "source": "octa",
            "source_sketch": {"points": [[0, 0, -0.5], [0, 0, 0.5]], "mode": "as-is"},
            "target_sketch": {"points": [[0, 0, -1.0], [0, 0, 1.0]], "mode": "inside", "view": [1, 0, 0]},
            "source_radius": 2.0, "target_radius": 3.0,
            "source_planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]}], "target_planes": [],
            "weight": 1.0, "scale": "auto", "rotation": {"axis": [0, 0, 1], "degrees": 0},
            "keys": [{"at": 0.0, "weight": 1.0, "scale": 1.0}, {"at": 1.0, "weight": 1.0, "scale": 1.0}],
        }],
        "keyframes": "all",
        "options": {"window": 0.18, "hole": "paper", "map": "paper", "eq52": True},
    }


def setp(job, path, value):
    """Sets job[path] where path is like 'pairs.0.weight'; value DELETE removes the key."""
    keys = path.split(".")
    node = job
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if isinstance(node, list):
        last = int(last)
    if value is DELETE:
        del node[last]
    else:
        node[last] = value


DELETE = object()

# (label, list of (path, value) edits, fragment the message must contain)
CATALOGUE = [
    ("missing format", [("format", DELETE)], "format: missing"),
    ("wrong format", [("format", "sketch-transfer-job/3")],
     "format: expected 'sketch-transfer-job/2' or 'sketch-transfer-job/1', got 'sketch-transfer-job/3'"),
    ("format not a string", [("format", 2)], "format: expected 'sketch-transfer-job/2' or 'sketch-transfer-job/1', got 2"),
    ("missing target", [("target", DELETE)], "target: missing"),
    ("missing target mesh", [("target", {})], "target.mesh: missing"),
    ("missing sources", [("sources", DELETE)], "sources: missing"),
    ("empty sources", [("sources", [])], "sources: expected at least 1"),
    ("missing pairs", [("pairs", DELETE)], "pairs: missing"),
    ("empty pairs", [("pairs", [])], "pairs: expected at least 1"),
    ("pair not an object", [("pairs", [[1, 2]])], "pairs[0]: expected an object"),
    ("unknown top-level key", [("colour", "red")], "colour: unknown key"),
    ("unknown pair key", [("pairs.0.colour", "red")], "pairs[0].colour: unknown key"),
    ("unknown sketch key", [("pairs.0.source_sketch.width", 3)], "pairs[0].source_sketch.width: unknown key"),
    ("unknown mode", [("pairs.0.target_sketch.mode", "inner")], INSIDE_MSG),
    ("mode of wrong type", [("pairs.0.source_sketch.mode", 2)], "pairs[0].source_sketch.mode: expected one of"),
    ("view missing for inside", [("pairs.0.target_sketch.view", DELETE)], "pairs[0].target_sketch.view: required"),
    ("zero view", [("pairs.0.target_sketch.view", [0, 0, 0])], "pairs[0].target_sketch.view: expected a non-zero"),
    ("view of 2 numbers", [("pairs.0.target_sketch.view", [1, 0])], "pairs[0].target_sketch.view: expected 3"),
    ("missing sketch", [("pairs.0.target_sketch", DELETE)], "pairs[0]: missing key 'target_sketch'"),
    ("missing points", [("pairs.0.source_sketch.points", DELETE)], "pairs[0].source_sketch: missing key 'points'"),
    ("one point", [("pairs.0.source_sketch.points", [[0, 0, 0]])], "pairs[0].source_sketch.points: expected at least 2"),
    ("point of 2 numbers", [("pairs.0.source_sketch.points", [[0, 0, 0], [1, 1]])],
     "pairs[0].source_sketch.points[1]: expected 3 numbers"),
    ("point coordinate a string", [("pairs.0.source_sketch.points", [[0, 0, 0], [1, "1", 0]])],
     "pairs[0].source_sketch.points[1][1]: expected a number"),
    ("NaN coordinate", [("pairs.0.target_sketch.points", [[0, 0, 0], [1, float("nan"), 0]])],
     "pairs[0].target_sketch.points[1][1]: expected a finite number, got NaN"),
    ("Infinity radius", [("pairs.0.source_radius", float("inf"))], "pairs[0].source_radius: expected a finite number"),
    ("NaN weight", [("pairs.0.weight", float("nan"))], "pairs[0].weight: expected a finite number, got NaN"),
    ("weight a string", [("pairs.0.weight", "heavy")], "pairs[0].weight: expected a number, got 'heavy'"),
    ("weight a boolean", [("pairs.0.weight", True)], "pairs[0].weight: expected a number, got true"),
    ("negative weight", [("pairs.0.weight", -1)], "pairs[0].weight: expected a number > 0"),
    ("zero radius", [("pairs.0.target_radius", 0)], "pairs[0].target_radius: expected a number > 0"),
    ("scale a word", [("pairs.0.scale", "big")], "pairs[0].scale: expected a number"),
    ("not a rotation", [("pairs.0.rotation", [1, 0, 0, 0, 2, 0, 0, 0, 1])], "pairs[0].rotation: not a rotation matrix"),
    ("rotation axis zero", [("pairs.0.rotation", {"axis": [0, 0, 0], "degrees": 30})],
     "pairs[0].rotation.axis: expected a non-zero"),
    ("key outside [0, 1]", [("pairs.0.keys.1.at", 2.0)], "pairs[0].keys[1].at: expected a number <= 1"),
    ("plane without normal", [("pairs.0.source_planes", [{"point": [0, 0, 0]}])],
     "pairs[0].source_planes[0]: missing key 'normal'"),
    ("smoothing unknown component", [("pairs.0.smoothing", {"stiff": 1})], "pairs[0].smoothing.stiff: unknown key"),
    ("pair names an unknown source", [("pairs.0.source", "cat")], "pairs[0].source: no source is named 'cat'"),
    ("source index out of range", [("pairs.0.source", 3)], "pairs[0].source: there is no source 3"),
    ("duplicate source name", [("sources", [{"name": "octa", "frames": ["src/0001.obj"]},
                                            {"name": "octa", "frames": ["src/0001.obj"]}])],
     "sources[1].name: 'octa' is already"),
    ("source without name", [("sources.0.name", DELETE)], "sources[0].name: missing"),
    ("frames and contours", [("sources.0.contours", "c.json")],
     "sources[0].contours: a source gives exactly one of"),
    ("2D key on a 3D source", [("sources.0.marker", 0)], "sources[0].marker: only 2D sources"),
    ("mask key on a 3D source", [("sources.0.threshold", 9)], "sources[0].threshold: only 2D sources"),
    ("offset a string", [("sources.0.offset", "late")], "sources[0].offset: expected a number, got 'late'"),
    ("offset NaN", [("sources.0.offset", float("nan"))], "sources[0].offset: expected a finite number"),
    ("step zero", [("sources.0.step", 0)], "sources[0].step: expected a number > 0, got 0"),
    ("step tiny", [("sources.0.step", 1e-6)], "sources[0].step: expected timeline frames per source frame"),
    ("loop a number", [("sources.0.loop", 1)], "sources[0].loop: expected true or false, got 1"),
    # found by fuzz/fuzz_jobfile.py: refused before the frame list is built (it used to allocate first)
    ("timeline too long", [("sources.0.offset", 995000), ("sources.0.step", 10000)],
     "keyframes: the timeline has 1015000 frames, more than this version accepts (1000000)"),
    ("keyframe past the timeline", [("sources.0.offset", 1), ("keyframes", [0, 3])],
     "keyframes[1]: frame 3 is out of range: the timeline has 3 frames (0..2)"),
    ("missing target file", [("target.mesh", "nope.obj")], "target.mesh: file not found"),
    ("missing frame file", [("sources.0.frames", ["src/0001.obj", "src/0009.obj"])],
     "sources[0].frames[1]: file not found"),
    ("glob matching nothing", [("sources.0.frames", "nothing/*.obj")], "sources[0].frames: the pattern"),
    ("frames of wrong type", [("sources.0.frames", 3)], "sources[0].frames: expected a list"),
    ("vertex-count mismatch", [("sources.0.frames", ["src/0001.obj", "bad/0002.obj"])],
     "sources[0].frames[1]: "),
    ("rest frame is a point cloud", [("sources.0.frames", ["cloud.obj"])], "sources[0].frames[0]: "),
    ("frame is not an OBJ", [("sources.0.frames", ["src/0001.obj", "garbage.obj"])], "sources[0].frames[1]: "),
    ("keyframe out of range", [("keyframes", [0, 5])], "keyframes[1]: frame 5 is out of range"),
    ("keyframes decreasing", [("keyframes", [1, 0])], "keyframes[1]: frame indices must increase"),
    ("keyframes a word", [("keyframes", "some")], "keyframes: expected 'all' or a list"),
    ("inbetweens negative", [("inbetweens", -1)], "inbetweens: expected an integer >= 0"),
    ("inbetweens enormous", [("inbetweens", 10 ** 6)], "inbetweens: 1000000 is more than"),
    ("unknown option", [("options.bogus", 1)], "options.bogus: unknown key"),
    ("option value", [("options.hole", "fill")], "options.hole: expected one of 'paper', 'keep-centroid'"),
    ("eq52 value", [("options.eq52", "yes")], "options.eq52: expected true, false, 'rest', 'deformed' or 'off'"),
    ("threads negative", [("options.threads", -2)], "options.threads: expected an integer in [0, 1024]"),
    ("output with '..'", [("outputs", {"frames": "../escape_{index:04d}.obj"})],
     "outputs.frames: output names must stay inside the output folder"),
    ("absolute report", [("outputs", {"report": "/tmp/report.json"})], "outputs.report: output names must be relative"),
    ("frame pattern without index", [("outputs", {"frames": "frame.obj"})], "outputs.frames: expected a pattern"),
]


class BadJobs(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        os.makedirs(os.path.join(d, "src"))
        os.makedirs(os.path.join(d, "bad"))
        v, f = support.octahedron()
        support.write_simple_obj(os.path.join(d, "target.obj"), *support.octahedron(2.0))
        support.write_simple_obj(os.path.join(d, "src", "0001.obj"), v, f)
        support.write_simple_obj(os.path.join(d, "src", "0002.obj"), [(x, y + 0.1, z) for x, y, z in v], f)
        support.write_simple_obj(os.path.join(d, "bad", "0002.obj"), v[:5], [])
        support.write_simple_obj(os.path.join(d, "cloud.obj"), v, [])
        with open(os.path.join(d, "garbage.obj"), "w") as fh:
            fh.write("v 0 0 0\nv one two three\n")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def run_job(self, job, *extra):
        d = self.tmp.name
        path = os.path.join(d, "job.json")
        with open(path, "w") as f:
            json.dump(job, f)  # writes NaN / Infinity literals for the NaN cases, as a user might
        out = os.path.join(d, "out", "result")
        code, stdout, stderr = support.run_cli("run", path, "--out", out, "--quiet", *extra)
        return code, stdout, stderr, out

    def assert_clean(self, out):
        self.assertFalse(os.path.exists(out), "the output folder was left behind")
        parent = os.path.dirname(out)
        if os.path.isdir(parent):
            self.assertEqual(os.listdir(parent), [], "a partial output folder was left behind")

    def test_base_job_is_valid(self):
        job = jobfile.parse_job(base_job(), self.tmp.name)
        self.assertEqual(job.keyframes, [0, 1])
        self.assertEqual(job.pair_names, ["axis"])
        self.assertEqual(job.pairs[0]["source"], 0)
        self.assertEqual(job.options["eq52"], "rest")
        self.assertEqual(job.outputs, jobfile.DEFAULT_OUTPUTS)
        loaded = jobfile.load_meshes(job)
        self.assertEqual(loaded.target.vertex_count, 6)
        self.assertEqual(sorted(loaded.source_frames[0]), [0, 1])
        code, _, stderr = support.run_cli("check", self.write(base_job()), "--quiet")
        self.assertEqual((code, stderr), (0, ""))

    def test_format_versions(self):
        """Both formats are read; a format-1 job that does not set "transfer" gets "mvc" (its meaning
        when it was written), a format-2 job the core's default; a given value is kept in both."""
        support.skip_without_core()  # the options are checked by the core's schema
        self.assertEqual(jobfile.FORMAT, "sketch-transfer-job/2")
        old = dict(base_job(), format="sketch-transfer-job/1")
        cases = [(old, 1, "mvc"), (base_job(), 2, None),
                 (dict(old, options={"transfer": "gradient"}), 1, "gradient"),
                 (dict(base_job(), options={"transfer": "mvc"}), 2, "mvc"),
                 (dict(old, options={}), 1, "mvc")]
        for spec, version, transfer in cases:
            with self.subTest(version=version, options=spec["options"]):
                job = jobfile.parse_job(copy.deepcopy(spec), self.tmp.name)
                self.assertEqual((job.format, job.format_version), (spec["format"], version))
                self.assertEqual(job.options.get("transfer"), transfer)
        without = {k: v for k, v in old.items() if k != "options"}
        self.assertEqual(jobfile.parse_job(without, self.tmp.name).options, {"transfer": "mvc"})
        self.assertEqual(jobfile.engine.options_defaults()["transfer"], "gradient")

    def write(self, job, name="job.json"):
        path = os.path.join(self.tmp.name, name)
        with open(path, "w") as f:
            json.dump(job, f)
        return path

    def test_catalogue(self):
        for label, edits, fragment in CATALOGUE:
            with self.subTest(label):
                job = copy.deepcopy(base_job())
                for path, value in edits:
                    setp(job, path, value)
                code, stdout, stderr, out = self.run_job(job)
                self.assertEqual(code, 2, f"{label}: exit {code}, stderr {stderr!r}")
                lines = stderr.splitlines()
                self.assertEqual(len(lines), 1, f"{label}: expected one line, got {stderr!r}")
                self.assertTrue(lines[0].startswith("sketch-transfer: error: "), lines[0])
                self.assertIn(fragment, lines[0], label)
                self.assertEqual(stdout, "")
                self.assert_clean(out)

    def test_exact_sentence_for_unknown_mode(self):
        job = base_job()
        job["pairs"][0]["target_sketch"]["mode"] = "inner"
        with self.assertRaises(jobfile.JobError) as ctx:
            jobfile.parse_job(job, self.tmp.name)
        self.assertEqual(str(ctx.exception), INSIDE_MSG)
        self.assertEqual(ctx.exception.field, "pairs[0].target_sketch.mode")

    def test_vertex_count_message_names_file_and_counts(self):
        job = base_job()
        job["sources"][0]["frames"] = ["src/0001.obj", "bad/0002.obj"]
        code, _, stderr, out = self.run_job(job)
        self.assertEqual(code, 2)
        self.assertIn("bad/0002.obj has 5 vertices", stderr)
        self.assertIn("0001.obj has 6", stderr)

    def test_invalid_json(self):
        path = os.path.join(self.tmp.name, "broken.json")
        with open(path, "w") as f:
            f.write('{"format": "sketch-transfer-job/1",\n  "target": {"mesh": "target.obj"}\n  "sources": []}\n')
        code, _, stderr = support.run_cli("run", path, "--out", os.path.join(self.tmp.name, "o2"), "--quiet")
        self.assertEqual(code, 2)
        self.assertEqual(len(stderr.splitlines()), 1)
        self.assertIn("broken.json:3:3: invalid JSON", stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp.name, "o2")))

    def test_duplicate_keys(self):
        path = os.path.join(self.tmp.name, "dup.json")
        with open(path, "w") as f:
            f.write('{"format": "sketch-transfer-job/1", "format": "x"}')
        code, _, stderr = support.run_cli("check", path, "--quiet")
        self.assertEqual(code, 2)
        self.assertIn("duplicate key 'format'", stderr)

    def test_job_not_an_object(self):
        code, _, stderr = support.run_cli("check", self.write([1, 2, 3], "list.json"), "--quiet")
        self.assertEqual(code, 2)
        self.assertIn("a job is a JSON object", stderr)

    def test_missing_job_file(self):
        code, _, stderr = support.run_cli("check", os.path.join(self.tmp.name, "absent.json"), "--quiet")
        self.assertEqual(code, 2)
        self.assertIn("job file not found", stderr)

    def test_enormous_point_list(self):
        job = base_job()
        job["pairs"][0]["source_sketch"]["points"] = [[0, 0, 0]] * (jobfile.LIMITS["points"] + 1)
        code, _, stderr, out = self.run_job(job)
        self.assertEqual(code, 2)
        self.assertIn("pairs[0].source_sketch.points: 100001 points is more than", stderr)
        self.assert_clean(out)

    def test_non_empty_output_folder_is_refused(self):
        out = os.path.join(self.tmp.name, "full")
        os.makedirs(out)
        with open(os.path.join(out, "keep.txt"), "w") as f:
            f.write("mine")
        code, _, stderr = support.run_cli("run", self.write(base_job()), "--out", out, "--quiet")
        self.assertEqual(code, 2)
        self.assertIn("--force", stderr)
        self.assertEqual(os.listdir(out), ["keep.txt"])

    def test_progress_lines_only_without_quiet(self):
        job = base_job()
        job["pairs"][0]["weight"] = 0
        path = self.write(job)
        code, _, stderr = support.run_cli("check", path)
        self.assertEqual(code, 2)
        self.assertGreater(len(stderr.splitlines()), 1)
        self.assertIn("pairs[0].weight", stderr.splitlines()[-1])

    def test_usage_errors_exit_2(self):
        code, _, stderr = support.run_cli("run", "job.json")  # no --out
        self.assertEqual(code, 2)
        self.assertIn("--out", stderr)
        code, _, _ = support.run_cli("run", "job.json", "--out", "x", "--frames", "0")
        self.assertEqual(code, 2)

    def test_module_entry_point(self):
        job = base_job()
        job["pairs"][0]["target_sketch"]["mode"] = "inner"
        path = self.write(job, "entry.json")
        env = dict(os.environ, PYTHONPATH=support.PACKAGE_PARENT)
        proc = subprocess.run([sys.executable, "-m", "sketch_transfer", "run", path, "--out",
                               os.path.join(self.tmp.name, "entry-out"), "--quiet"],
                              capture_output=True, text=True, env=env, timeout=120)
        self.assertEqual(proc.returncode, 2)
        self.assertEqual(proc.stderr.strip(), f"sketch-transfer: error: {INSIDE_MSG}")
        self.assertFalse(os.path.exists(os.path.join(self.tmp.name, "entry-out")))


class Timeline(unittest.TestCase):
    """Sources of different lengths on one output timeline: source frame i sits at timeline frame
    offset + i * step and is held until the next; before its start a source shows frame 0 (rest),
    after its end its last frame, or it repeats with "loop"."""

    def test_frame_at(self):
        src = jobfile.Source("s", ["f"] * 4)
        self.assertEqual([src.frame_at(t) for t in range(7)], [0, 1, 2, 3, 3, 3, 3])
        self.assertEqual(src.end, 4)
        late = jobfile.Source("s", ["f"] * 4, offset=2)
        self.assertEqual([late.frame_at(t) for t in range(8)], [0, 0, 0, 1, 2, 3, 3, 3])
        self.assertEqual(late.end, 6)
        early = jobfile.Source("s", ["f"] * 4, offset=-2)
        self.assertEqual([early.frame_at(t) for t in range(4)], [2, 3, 3, 3])
        twos = jobfile.Source("s", ["f"] * 3, step=2)  # "on twos": each drawing held two frames
        self.assertEqual([twos.frame_at(t) for t in range(8)], [0, 0, 1, 1, 2, 2, 2, 2])
        half = jobfile.Source("s", ["f"] * 6, step=0.5)  # two source frames per output frame
        self.assertEqual([half.frame_at(t) for t in range(4)], [0, 2, 4, 5])
        third = jobfile.Source("s", ["f"] * 10, step=1 / 3)  # rounding of a fractional step
        self.assertEqual([third.frame_at(t) for t in range(4)], [0, 3, 6, 9])
        loop = jobfile.Source("s", ["f"] * 3, offset=1, loop=True)
        self.assertEqual([loop.frame_at(t) for t in range(8)], [2, 0, 1, 2, 0, 1, 2, 0])

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        v, f = support.octahedron()
        # source a: 3 frames, translated by 0.1 i along y; source b: 5 frames, by 0.1 i along z
        for name, count, axis in (("a", 3, 1), ("b", 5, 2)):
            os.makedirs(os.path.join(d, name))
            for i in range(count):
                moved = [tuple(c + (0.1 * i if k == axis else 0.0) for k, c in enumerate(p)) for p in v]
                support.write_simple_obj(os.path.join(d, name, f"{i:04d}.obj"), moved, f)
        left, _ = support.octahedron()
        right, _ = support.octahedron(offset=(3.0, 0.0, 0.0))
        support.write_simple_obj(os.path.join(d, "two.obj"), left + right, f + [tuple(i + 6 for i in t) for t in f])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def job(self, a=None, b=None, **top):
        def pair(source, x):
            return {"source": source, "source_sketch": {"points": [[0, 0, -0.5], [0, 0, 0.5]]},
                    "target_sketch": {"points": [[x, 0, -0.5], [x, 0, 0.5]]},
                    "source_radius": 1.5, "target_radius": 1.5, "scale": 1}
        job = {"format": jobfile.FORMAT, "target": {"mesh": "two.obj"},
               "sources": [{"name": "a", "frames": "a/*.obj", **(a or {})},
                           {"name": "b", "frames": "b/*.obj", **(b or {})}],
               "pairs": [pair("a", 0.0), pair("b", 3.0)],
               "options": {"eq52": False, "align": "off", "solver": "none"}}
        job.update(top)
        return job

    def test_lengths_and_warnings(self):
        job = jobfile.parse_job(self.job(), self.tmp.name)
        self.assertEqual(job.timeline_length, 5)  # the longer source sets the length
        self.assertEqual(job.keyframes, [0, 1, 2, 3, 4])
        self.assertEqual(len(job.warnings), 1)
        self.assertIn("source 'a' ends at timeline frame 2 and holds its last frame until frame 4", job.warnings[0])
        job = jobfile.parse_job(self.job(a={"offset": 4}), self.tmp.name)
        self.assertEqual(job.timeline_length, 7)
        self.assertIn("source 'b' ends at timeline frame 4", job.warnings[0])
        job = jobfile.parse_job(self.job(a={"step": 2}), self.tmp.name)
        self.assertEqual((job.timeline_length, job.warnings), (6, [job.warnings[0]]))
        job = jobfile.parse_job(self.job(a={"loop": True}, keyframes=[0, 20]), self.tmp.name)
        self.assertEqual(job.keyframes, [0, 20])
        self.assertEqual([s.frame_at(20) for s in job.sources], [2, 4])
        with self.assertRaises(jobfile.JobError) as ctx:
            jobfile.parse_job(self.job(keyframes=[0, 5]), self.tmp.name)
        self.assertIn("keyframes[1]: frame 5 is out of range: the timeline has 5 frames (0..4), the end of source "
                      "'b'", str(ctx.exception))

    def test_only_shown_frames_are_read(self):
        job = jobfile.parse_job(self.job(a={"offset": 1}, keyframes=[0, 3]), self.tmp.name)
        loaded = jobfile.load_meshes(job)
        self.assertEqual(sorted(loaded.source_frames[0].meshes), [0, 2])
        self.assertEqual(sorted(loaded.source_frames[1].meshes), [0, 3])
        self.assertEqual(list(loaded.source_frames[0]), [0, 3])
        self.assertIs(loaded.rest(0), loaded.source_frames[0].meshes[0])
        self.assertEqual(loaded.source_frames[0].index(3), 2)

    def test_run_places_each_source_on_the_timeline(self):
        """Each octahedron of the target follows its own source exactly (translation covariance,
        SPEC §10.9), at the source frame the timeline shows."""
        support.skip_without_core()
        cases = [({}, {}, None), ({"offset": 2}, {"step": 2}, None), ({"loop": True}, {"offset": -1}, [0, 2, 3, 7])]
        for a, b, keys in cases:
            with self.subTest(a=a, b=b):
                spec = self.job(a=a, b=b) if keys is None else self.job(a=a, b=b, keyframes=keys)
                path = os.path.join(self.tmp.name, "timeline.json")
                support.write_json(path, spec)
                out = os.path.join(self.tmp.name, "timeline-out")
                code, _, stderr = support.run_cli("run", path, "--out", out, "--quiet", "--force")
                self.assertEqual(code, 0, stderr)
                job = jobfile.parse_job(spec, self.tmp.name)
                with open(os.path.join(out, "report.json")) as f:
                    report = json.load(f)
                self.assertEqual([fr["keyframe"] for fr in report["frames"]], job.keyframes)
                rest, right = support.octahedron()[0], support.octahedron(offset=(3.0, 0.0, 0.0))[0]
                for k, t in enumerate(job.keyframes):
                    ia, ib = job.sources[0].frame_at(t), job.sources[1].frame_at(t)
                    got = objio.read_obj(os.path.join(out, job.frame_name(k))).positions
                    want = [c + (0.1 * ia if j == 1 else 0.0) for p in rest for j, c in enumerate(p)]
                    want += [c + (0.1 * ib if j == 2 else 0.0) for p in right for j, c in enumerate(p)]
                    self.assertLess(max(abs(g - w) for g, w in zip(got, want)), 1e-9, f"timeline frame {t}")


class EngineValidation(unittest.TestCase):
    """The engine's own checks (used by the Blender add-on too) name the pair and the field."""

    def pair(self, **changes):
        p = {"source_sketch": {"points": [[0, 0, 0], [0, 0, 1]]},
             "target_sketch": {"points": [[0, 0, 0], [0, 0, 1]]}}
        p.update(changes)
        return p

    def test_normalized_pair(self):
        n = engine.normalize_pair(self.pair(rotation={"axis": [0, 0, 1], "degrees": 90}, scale=2,
                                            keys=[{"at": 1.0, "scale": 2}, {"at": 0.0}],
                                            smoothing={"rigid": 0.5}), 0, 1)
        self.assertEqual(n["source_sketch"]["mode"], "as-is")
        self.assertEqual(list(n["source_sketch"]["points"]), [0, 0, 0, 0, 0, 1])
        self.assertIsNone(n["source_radius"])
        self.assertEqual(n["scale"], 2.0)
        r = n["rotation"]
        for got, want in zip(r, (0, -1, 0, 1, 0, 0, 0, 0, 1)):
            self.assertAlmostEqual(got, want, places=12)
        self.assertEqual([k["at"] for k in n["keys"]], [0.0, 1.0])  # sorted
        self.assertEqual(n["keys"][1], {"at": 1.0, "weight": 1.0, "scale": 2.0})
        self.assertEqual(n["smoothing"], {"rigid": 0.5})
        self.assertEqual(engine.normalize_pair(n, 0, 1), n)  # idempotent

    def test_messages(self):
        cases = [
            (self.pair(source=2), 3, "pairs[3].source: there is no source 2 (1 source, numbered from 0)"),
            (self.pair(weight=0), 3, "pairs[3].weight: expected a number > 0, got 0"),
            (self.pair(target_sketch={"points": [[0, 0, 0], [0, 0, 1]], "mode": "surface"}), 3,
             "pairs[3].target_sketch.view: required for mode 'surface'"),
        ]
        for pair, k, message in cases:
            with self.assertRaises(engine.EngineError) as ctx:
                engine.normalize_pair(pair, k, 1)
            self.assertTrue(str(ctx.exception).startswith(message), str(ctx.exception))
            self.assertEqual(ctx.exception.index, k)
            self.assertEqual(ctx.exception.stage, "input")

    def test_options(self):
        self.assertEqual(engine.normalize_options({"eq52": False, "solver": "none", "smoothing": {"data": 1}}),
                         {"eq52": "off", "solver": "none", "smoothing": {"data": 1.0}})
        with self.assertRaises(engine.EngineError) as ctx:
            engine.normalize_options({"roi_connected": 1})
        self.assertEqual(str(ctx.exception), "options.roi_connected: expected true or false, got 1")
        self.assertEqual(engine.normalize_options({"far_field": 0}), {"far_field": 0.0})
        for bad, message in ((1.5, "expected a number in [0, 1], got 1.5"), (-0.1, "expected a number in [0, 1], got -0.1"),
                             ("auto", "expected a number, got 'auto'")):
            with self.assertRaises(engine.EngineError) as ctx:
                engine.normalize_options({"far_field": bad})
            self.assertEqual(str(ctx.exception), "options.far_field: " + message)

    def test_mesh(self):
        m = engine.Mesh.from_tuples(*support.octahedron())
        self.assertEqual((m.vertex_count, m.triangle_count), (6, 8))
        self.assertAlmostEqual(m.diagonal(), 2 * 3 ** 0.5)
        with self.assertRaises(engine.EngineError):
            engine.Mesh([0.0, 1.0])


if __name__ == "__main__":
    unittest.main()
