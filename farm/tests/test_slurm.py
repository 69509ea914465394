# SPDX-License-Identifier: GPL-3.0-or-later
"""`farm slurm` on a real one-node Slurm cluster on loopback (scripts/slurm-cluster.sh): three shots
(horse -> camel, the 2D horse, the point cloud) in three pieces each, merged frames byte-identical
to single runs; a piece made to fail fails only its shot's merge, is named, and a rerun submits just
that piece and completes the shot. Skips with one line where the cluster cannot start (not root, no
Debian packages); fails instead under CI=true. Needs the shared data and the compiled core."""

import filecmp
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "addon"))

from sketch_transfer import farm  # noqa: E402
from sketch_transfer.tests import support  # noqa: E402

SHOTS = ["horse-camel", "horse-2d", "pointcloud"]
FRAMES = 6      # key frames per shot (run --frames): 3 pieces of 2 frames, a modest test
CHUNKS = 3
FAILING = ("horse-2d", 1)   # (shot, chunk index) made to fail in the first submission


def _unavailable(reason):
    if os.environ.get("CI") == "true":
        raise AssertionError(f"CI=true: {reason}")
    raise unittest.SkipTest(reason)


class SlurmFarm(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_data()
        support.skip_without_core()
        if os.geteuid() != 0:
            _unavailable("the loopback Slurm cluster runs its daemons as root; skipping the Slurm farm test")
        cls.state = tempfile.mkdtemp(prefix="sat-slurm-", dir="/tmp")
        os.chmod(cls.state, 0o755)  # munged wants every parent of its socket world-executable
        cls.addClassCleanup(shutil.rmtree, cls.state, True)
        script = os.path.join(REPO, "scripts", "slurm-cluster.sh")
        p = subprocess.run([script, "start", cls.state], capture_output=True, text=True)
        cls.addClassCleanup(subprocess.run, [script, "stop", cls.state], capture_output=True)
        if p.returncode != 0:
            _unavailable("Slurm could not start: " + ((p.stderr or p.stdout).strip().splitlines() or ["?"])[-1])
        cls.env = dict(os.environ, SLURM_CONF=os.path.join(cls.state, "slurm.conf"),
                       PYTHONPATH=os.path.join(REPO, "addon"))
        cls.jobs = [os.path.join(REPO, "examples", s, "job.json") for s in SHOTS]

    def farm(self, out):
        cmd = [sys.executable, "-m", "sketch_transfer", "farm", "slurm", *self.jobs, "--chunks", str(CHUNKS),
               "--frames", str(FRAMES), "--out", out, "--wait", "--poll", "0.2", "--timeout", "300"]
        start = time.monotonic()
        p = subprocess.run(cmd, capture_output=True, text=True, env=self.env, timeout=400)
        return p, time.monotonic() - start

    def test_three_shots_failure_and_rerun(self):
        tmp = tempfile.mkdtemp(prefix="sat-farm-", dir="/tmp")
        self.addCleanup(shutil.rmtree, tmp, True)
        out = os.path.join(tmp, "farm")
        shots = {s.name: s for s in farm.plan_shots(self.jobs, CHUNKS, out, FRAMES)}
        self.assertEqual(sorted(shots), sorted(SHOTS))
        # The forced failure: a file where that piece's output folder goes (run refuses it).
        bad = shots[FAILING[0]]
        bad_span = bad.spans[FAILING[1]]
        os.makedirs(os.path.dirname(bad.piece_dir(bad_span)))
        with open(bad.piece_dir(bad_span), "w") as f:
            f.write("in the way\n")

        p, seconds = self.farm(out)
        self.assertEqual(p.returncode, 1, p.stderr)
        ids = p.stdout.split()
        self.assertEqual(len(ids), 1 + len(SHOTS), p.stdout)   # the array and one merge per shot
        failed = [ln for ln in p.stderr.splitlines() if "failed:" in ln]
        self.assertEqual(len(failed), 2, p.stderr)
        self.assertIn(f"failed: {FAILING[0]} chunk {FAILING[1] + 1} of {CHUNKS} "
                      f"(frames {bad_span[0]}:{bad_span[1]}):", failed[0])
        self.assertIn("exists and is not a folder", failed[0])
        self.assertIn(f"failed: {FAILING[0]}: not merged", failed[1])
        self.assertFalse(bad.merged())
        self.assertFalse(os.path.exists(bad.result_dir))
        for name in SHOTS:
            if name != FAILING[0]:
                self.assertTrue(shots[name].merged(), name)
        # the other pieces of the failed shot are complete and are kept
        for span in bad.spans:
            self.assertEqual(farm.piece_complete(bad.piece_dir(span), span, bad.total), span != bad_span)

        # The rerun submits only the failed piece and that shot's merge.
        os.remove(bad.piece_dir(bad_span))
        p2, _ = self.farm(out)
        self.assertEqual(p2.returncode, 0, p2.stderr)
        self.assertIn(f"1 pieces ({FAILING[0]} {bad_span[0]}:{bad_span[1]})", p2.stderr)
        self.assertEqual(len(p2.stdout.split()), 2, p2.stdout)
        self.assertTrue(bad.merged())

        # Every merged shot is byte-identical to one whole run.
        for name in SHOTS:
            whole = os.path.join(tmp, "whole", name)
            code, _, err = support.run_cli("run", os.path.join(REPO, "examples", name, "job.json"), "--out", whole,
                                           "--frames", str(FRAMES), "--quiet")
            self.assertEqual(code, 0, err)
            with open(os.path.join(whole, "report.json")) as f:
                names = [fr["file"] for fr in json.load(f)["frames"]]
            self.assertEqual(len(names), shots[name].total)
            merged = shots[name].result_dir
            self.assertEqual(sorted(n for n in os.listdir(merged) if n.endswith(".obj")), sorted(names))
            for n in names:
                self.assertTrue(filecmp.cmp(os.path.join(whole, n), os.path.join(merged, n), shallow=False),
                                f"{name}/{n}")
        # the completion log of jobcomp/filetxt saw every piece and merge
        with open(os.path.join(self.state, "log", "jobcomp.txt")) as f:
            log = f.read()
        self.assertEqual(log.count("Name=sketch-transfer-pieces"), CHUNKS * len(SHOTS) + 1)
        self.assertEqual(log.count("Name=sketch-transfer-merge-"), len(SHOTS) + 1)
        print(f"\n  farm slurm: first submission {seconds:.1f} s for {CHUNKS * len(SHOTS)} pieces", file=sys.stderr)


if __name__ == "__main__":
    unittest.main()
