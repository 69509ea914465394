# SPDX-License-Identifier: GPL-3.0-or-later
"""The Flamenco 3 job type (farm/flamenco/sketch_transfer_bake.js) run by Node against a stand-in
for Flamenco's job-author API (flamenco_standin.js) that records the tasks and commands it makes:
chunk boundaries (the same as sketch_transfer.farm.chunks), the Blender command of each piece and of
the merge, and that the merge depends on every piece and nothing else. Node comes from
scripts/ensure-deps.sh node; the test skips with one line without it (fails under CI=true).
blender_tests/test_farm_bake.py runs the recorded commands in Blender."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "addon"))

from sketch_transfer import farm  # noqa: E402

JOB_TYPE = os.path.join(REPO, "farm", "flamenco", "sketch_transfer_bake.js")
STANDIN = os.path.join(HERE, "flamenco_standin.js")


def node():
    exe = shutil.which("node") or shutil.which("nodejs")
    if exe is None and os.geteuid() == 0:
        subprocess.run([os.path.join(REPO, "scripts", "ensure-deps.sh"), "node"], capture_output=True)
        exe = shutil.which("node") or shutil.which("nodejs")
    if exe is None:
        reason = "node is not installed (scripts/ensure-deps.sh node): skipping the Flamenco job type test"
        if os.environ.get("CI") == "true":
            raise AssertionError(f"CI=true: {reason}")
        raise unittest.SkipTest(reason)
    return exe


def compile_job(settings):
    """(exit code, recorded job or None, stderr) of compileJob under the stand-in."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(settings, f)
    try:
        p = subprocess.run([node(), STANDIN, JOB_TYPE, f.name], capture_output=True, text=True, timeout=60)
    finally:
        os.unlink(f.name)
    return p.returncode, (json.loads(p.stdout) if p.returncode == 0 else None), p.stderr


BASE = {"blendfile": "/shots/sh010.blend", "bake_script": "/farm/addon/sketch_transfer/scripts/bake.py",
        "piece_dir": "/farm/pieces/sh010", "output_frames": 19, "chunks": 4}


class FlamencoJobType(unittest.TestCase):
    def test_tasks_commands_and_dependencies(self):
        code, job, err = compile_job(dict(BASE, extra_args="--step 2  --inbetweens 1"))
        self.assertEqual(code, 0, err)
        tasks = job["tasks"]
        spans = farm.chunks(19, 4)
        self.assertEqual(spans, [(0, 4), (4, 9), (9, 14), (14, 19)])
        self.assertEqual([t["name"] for t in tasks], [f"bake-{a}-{b}" for a, b in spans] + ["merge"])
        pieces = [f"/farm/pieces/sh010/piece_{a:05d}-{b:05d}.pc2" for a, b in spans]
        for t, (a, b), piece in zip(tasks, spans, pieces):
            self.assertEqual(t["type"], "blender")
            self.assertEqual(t["dependencies"], [])
            (cmd,) = t["commands"]
            self.assertEqual(cmd["type"], "blender-render")
            p = cmd["parameters"]
            self.assertEqual((p["exe"], p["exeArgs"], p["blendfile"]), ("{blender}", "{blenderArgs}", BASE["blendfile"]))
            self.assertEqual(p["args"], ["--python-exit-code", "1", "--python", BASE["bake_script"], "--",
                                         "--step", "2", "--inbetweens", "1", "--range", f"{a}:{b}", "--piece", piece])
        merge = tasks[-1]
        self.assertEqual(merge["dependencies"], [f"bake-{a}-{b}" for a, b in spans])
        (cmd,) = merge["commands"]
        self.assertEqual(cmd["parameters"]["args"],
                         ["--python-exit-code", "1", "--python", BASE["bake_script"], "--", "--step", "2",
                          "--inbetweens", "1", "--merge", *pieces, "--mode", "relative", "--save"])
        self.assertIn("4 pieces of 19 output frames", " ".join(job["log"]))
        keys = {s["key"] for s in job["job_type"]["settings"]}
        self.assertLessEqual({"blendfile", "bake_script", "output_frames", "chunks", "piece_dir", "mode"}, keys)

    def test_boundaries_match_the_cli_for_every_split(self):
        cases = [(total, n) for total in (1, 2, 7, 24, 100, 1001) for n in (1, 3, 5, 7, 150)]
        code, jobs, err = compile_job([dict(BASE, output_frames=t, chunks=n) for t, n in cases])
        self.assertEqual(code, 0, err)
        for (total, n), job in zip(cases, jobs):
            got = [t["commands"][0]["parameters"]["args"] for t in job["tasks"][:-1]]
            ranges = [tuple(int(v) for v in a[a.index("--range") + 1].split(":")) for a in got]
            self.assertEqual(ranges, farm.chunks(total, n), (total, n))
            self.assertEqual(len(job["tasks"][-1]["dependencies"]), min(n, total))

    def test_cache_mode_and_output_file(self):
        code, job, err = compile_job(dict(BASE, chunks=2, mode="cache", cache="/farm/sh010.pc2",
                                          output_blend="/farm/sh010-baked.blend"))
        self.assertEqual(code, 0, err)
        args = job["tasks"][-1]["commands"][0]["parameters"]["args"]
        self.assertEqual(args[-6:], ["--mode", "cache", "--cache", "/farm/sh010.pc2", "--output",
                                     "/farm/sh010-baked.blend"])

    def test_bad_settings_are_refused(self):
        code, job, err = compile_job(dict(BASE, chunks=0))
        self.assertEqual(code, 1)
        self.assertIn("chunks must be a whole number of at least 1, got 0", err)
        code, jobs, err = compile_job([dict(BASE, output_frames=0), dict(BASE, mode="points"), dict(BASE, chunks=2.5)])
        self.assertEqual(code, 0, err)
        self.assertEqual([j.get("error", "")[:18] for j in jobs], ["output_frames must", "mode must be relat",
                                                                     "chunks must be a w"])
        settings = dict(BASE)
        del settings["piece_dir"]
        code, _job, err = compile_job(settings)
        self.assertNotEqual(code, 0)
        self.assertIn("piece_dir", err)


if __name__ == "__main__":
    unittest.main()
