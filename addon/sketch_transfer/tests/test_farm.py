# SPDX-License-Identifier: GPL-3.0-or-later
"""run --range and merge (docs/farm.md): pieces are byte-identical to a whole run whatever the
split (in-betweens at the edges included), merge finds gaps and overlaps and names the frames.
Generated meshes; one case on the real 2D horse (skipped without the shared data)."""

import filecmp
import json
import os
import tempfile
import unittest

from sketch_transfer import farm

from . import support
from .test_cli import tube_job


def _files(folder):
    out = []
    for root, _dirs, names in os.walk(folder):
        out += [os.path.relpath(os.path.join(root, n), folder) for n in names]
    return sorted(out)


class Ranges(unittest.TestCase):
    """The arithmetic, without the core."""

    def test_chunks_cover_exactly(self):
        for total in (1, 2, 7, 19, 24):
            for n in (1, 2, 3, 5, 30):
                spans = farm.chunks(total, n)
                self.assertEqual(len(spans), min(n, total))
                self.assertEqual(spans[0][0], 0)
                self.assertEqual(spans[-1][1], total)
                for (a, b), (c, _d) in zip(spans, spans[1:]):
                    self.assertEqual(b, c)
                self.assertTrue(all(b > a for a, b in spans))
                self.assertLessEqual(max(b - a for a, b in spans) - min(b - a for a, b in spans), 1)

    def test_parse_range(self):
        self.assertEqual(farm.parse_range("3:9"), (3, 9))
        for bad in ("3", "9:3", "4:4", "-1:3", "a:b", "1:2:3"):
            with self.assertRaises(Exception, msg=bad):
                farm.parse_range(bad)

    def test_needed_keys(self):
        class J:
            keyframes = list(range(7))
            inbetweens = 2      # key k at output 3k; 19 output frames
        self.assertEqual(farm.needed_keys(J, (0, 19)), list(range(7)))
        self.assertEqual(farm.needed_keys(J, (3, 4)), [1])        # key 1 alone
        self.assertEqual(farm.needed_keys(J, (4, 5)), [1, 2])     # an in-between needs both sides
        self.assertEqual(farm.needed_keys(J, (4, 6)), [1, 2])
        self.assertEqual(farm.needed_keys(J, (6, 7)), [2])
        self.assertEqual(farm.needed_keys(J, (5, 13)), [1, 2, 3, 4])
        J.inbetweens = 0
        self.assertEqual(farm.needed_keys(J, (2, 5)), [2, 3, 4])


class RangeRuns(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        # 7 key frames with 2 in-betweens each: 19 output frames, key k at output 3k.
        cls.job, _rest = tube_job(cls.dir, frames=7, inbetweens=2)
        cls.whole = os.path.join(cls.dir, "whole")
        code, _, err = support.run_cli("run", cls.job, "--out", cls.whole, "--quiet")
        assert code == 0, err
        with open(os.path.join(cls.whole, "report.json")) as f:
            cls.whole_report = json.load(f)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def piece(self, a, b, name=None):
        out = os.path.join(self.dir, "pieces", name or f"{a}-{b}")
        code, _, err = support.run_cli("run", self.job, "--out", out, "--range", f"{a}:{b}", "--quiet", "--force")
        self.assertEqual((code, err), (0, ""))
        return out

    def assert_same_frames(self, folder, indices):
        names = [f"frame_{i:04d}.obj" for i in indices]
        self.assertEqual([n for n in _files(folder) if n.endswith(".obj")], names)
        for n in names:
            self.assertTrue(filecmp.cmp(os.path.join(folder, n), os.path.join(self.whole, n), shallow=False), n)

    def test_every_split_point_is_byte_identical(self):
        self.assertEqual(self.whole_report["counts"]["output_frames"], 19)
        # edges on key frames, on in-betweens next to a key, and single frames of each kind
        for a, b in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 6), (5, 13), (13, 19), (18, 19), (0, 19)]:
            out = self.piece(a, b)
            self.assert_same_frames(out, range(a, b))
            with open(os.path.join(out, "report.json")) as f:
                rep = json.load(f)
            self.assertEqual(rep["range"], {"start": a, "stop": b, "total": 19})
            self.assertEqual(rep["counts"]["output_frames"], b - a)
            self.assertEqual([fr["file"] for fr in rep["frames"]], [f"frame_{i:04d}.obj" for i in range(a, b)])
            # only the key frames the range needs are evaluated (written or not)
            keys = farm.needed_keys(type("J", (), {"keyframes": list(range(7)), "inbetweens": 2}), (a, b))
            betweens = sum(1 for i in range(a, b) if i % 3)
            self.assertEqual(rep["counts"]["frames_evaluated"], len(keys) + betweens, (a, b))
            for got, want in zip(rep["frames"], self.whole_report["frames"][a:b]):
                self.assertEqual({k: v for k, v in got.items() if k != "seconds"},
                                 {k: v for k, v in want.items() if k != "seconds"})

    def test_merge_equals_one_run_and_checks_coverage(self):
        parts = [self.piece(a, b, f"m{a}") for a, b in farm.chunks(19, 3)]
        merged = os.path.join(self.dir, "merged")
        code, _, err = support.run_cli("merge", *reversed(parts), "--out", merged, "--quiet")
        self.assertEqual((code, err), (0, ""))
        self.assert_same_frames(merged, range(19))
        with open(os.path.join(merged, "report.json")) as f:
            rep = json.load(f)
        self.assertNotIn("range", rep)
        self.assertEqual([(p["start"], p["stop"]) for p in rep["pieces"]], farm.chunks(19, 3))
        self.assertEqual(rep["counts"]["output_frames"], 19)
        self.assertEqual(rep["counts"]["keyframes"], 7)
        self.assertEqual(rep["displacement"], self.whole_report["displacement"])
        self.assertEqual(rep["pairs"], self.whole_report["pairs"])
        self.assertEqual([fr["file"] for fr in rep["frames"]], [fr["file"] for fr in self.whole_report["frames"]])
        bind = 0.0
        for p in parts:
            with open(os.path.join(p, "report.json")) as f:
                bind += json.load(f)["seconds"]["bind"]
        self.assertAlmostEqual(rep["seconds"]["bind"], bind)

        # a gap names its frames, and nothing is written
        gap = os.path.join(self.dir, "gap")
        code, _, err = support.run_cli("merge", parts[0], parts[2], "--out", gap)
        self.assertEqual(code, 2)
        a, b = farm.chunks(19, 3)[1]
        self.assertIn(f"frames {a}..{b - 1} are in no piece", err)
        self.assertFalse(os.path.exists(gap))
        # so does an overlap
        extra = self.piece(5, 9, "overlap")
        code, _, err = support.run_cli("merge", *parts, extra, "--out", gap)
        self.assertEqual(code, 2)
        self.assertIn("frames 6..8 are in more than one piece", err)
        self.assertEqual(len(err.strip().splitlines()), 1)
        # and a missing tail
        code, _, err = support.run_cli("merge", parts[0], "--out", gap)
        self.assertIn(f"frames {farm.chunks(19, 3)[0][1]}..18 are in no piece", err)
        self.assertFalse(os.path.exists(gap))

    def test_errors(self):
        code, _, err = support.run_cli("run", self.job, "--out", os.path.join(self.dir, "x"), "--range", "10:25")
        self.assertEqual(code, 2)
        self.assertIn("--range 10:25: the job has 19 output frames", err)
        code, _, err = support.run_cli("run", self.job, "--out", os.path.join(self.dir, "x"), "--range", "7:7")
        self.assertEqual(code, 2)
        self.assertIn("empty", err)
        code, _, err = support.run_cli("merge", self.whole, "--out", os.path.join(self.dir, "x"))
        self.assertEqual(code, 2)
        self.assertIn("a whole run's report, not a piece's", err)
        code, _, err = support.run_cli("merge", os.path.join(self.dir, "nothing"), "--out", os.path.join(self.dir, "x"))
        self.assertEqual(code, 2)
        self.assertIn("no such folder", err)
        self.assertFalse(os.path.exists(os.path.join(self.dir, "x")))

    def test_damaged_reports_are_sentences(self):
        import shutil
        src = self.piece(0, 19, "full")
        cases = [
            (lambda r: r["frames"][0].update(file="../evil.obj"), "frames[0].file must be a relative name"),
            (lambda r: r["frames"][0].update(file="/etc/passwd"), "frames[0].file must be a relative name"),
            (lambda r: r["range"].update(start="0"), "'range' must hold whole numbers"),
            (lambda r: r["range"].update(stop=40), "'range' must hold whole numbers"),
            (lambda r: r.update(frames={}), "'frames' must be a list"),
            (lambda r: r["seconds"].update(bind="fast"), "'seconds.bind' must be a number"),
        ]
        for k, (damage, message) in enumerate(cases):
            bad = os.path.join(self.dir, "damaged", str(k))
            shutil.copytree(src, bad)
            with open(os.path.join(bad, "report.json")) as f:
                rep = json.load(f)
            damage(rep)
            with open(os.path.join(bad, "report.json"), "w") as f:
                json.dump(rep, f)
            code, _, err = support.run_cli("merge", bad, "--out", os.path.join(self.dir, "z"))
            self.assertEqual(code, 2, (message, err))
            self.assertIn(message, err)
            self.assertEqual(len(err.strip().splitlines()), 1, err)
        self.assertFalse(os.path.exists(os.path.join(self.dir, "z")))
        self.assertFalse(os.path.exists(os.path.join(self.dir, "evil.obj")))

    def test_pieces_of_another_shot_are_refused(self):
        other_dir = os.path.join(self.dir, "other")
        other, _ = tube_job(other_dir, frames=7, inbetweens=2, options={"solver": "none", "eq52": False,
                                                                       "window": 0.3})
        a = self.piece(0, 10, "s0")
        b = os.path.join(self.dir, "pieces", "s1")
        code, _, err = support.run_cli("run", other, "--out", b, "--range", "10:19", "--quiet")
        self.assertEqual(code, 0, err)
        code, _, err = support.run_cli("merge", a, b, "--out", os.path.join(self.dir, "y"))
        self.assertEqual(code, 2)
        self.assertIn("the pieces are not of one shot", err)


class RealData(unittest.TestCase):
    def test_horse_2d_pieces(self):
        data = support.skip_without_data()
        support.skip_without_core()
        job = os.path.join(support.REPO, "examples", "horse-2d", "job.json")
        with tempfile.TemporaryDirectory() as tmp:
            whole = os.path.join(tmp, "whole")
            code, _, err = support.run_cli("run", job, "--out", whole, "--frames", "5", "--quiet")
            self.assertEqual(code, 0, err)
            parts = []
            for a, b in [(0, 2), (2, 5)]:
                parts.append(os.path.join(tmp, f"p{a}"))
                code, _, err = support.run_cli("run", job, "--out", parts[-1], "--frames", "5", "--range", f"{a}:{b}",
                                               "--quiet")
                self.assertEqual(code, 0, err)
            code, _, err = support.run_cli("merge", *parts, "--out", os.path.join(tmp, "merged"), "--quiet")
            self.assertEqual(code, 0, err)
            for i in range(5):
                n = f"frame_{i:04d}.obj"
                self.assertTrue(filecmp.cmp(os.path.join(whole, n), os.path.join(tmp, "merged", n), shallow=False), n)
        self.assertTrue(data)


if __name__ == "__main__":
    unittest.main()
