# SPDX-License-Identifier: GPL-3.0-or-later
"""Farm speed on this machine (docs/farm.md): the three example shots run whole one after the other,
then split into CHUNKS pieces each on the loopback Slurm cluster (scripts/slurm-cluster.sh, as
root), and the scheduling overhead of each piece (sbatch returned -> the task's first line ran).

    python3 bench/farm_speed.py [CHUNKS] [FRAMES]     (FRAMES: run --frames, default every frame)
"""

import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SHOTS = ["horse-camel", "horse-2d", "pointcloud"]


def main():
    chunks = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    frames = sys.argv[2] if len(sys.argv) > 2 else None
    limit = ["--frames", frames] if frames else []
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "addon"))
    jobs = [os.path.join(REPO, "examples", s, "job.json") for s in SHOTS]
    tmp = tempfile.mkdtemp(prefix="sat-farm-bench-", dir="/tmp")
    os.chmod(tmp, 0o755)
    state = os.path.join(tmp, "slurm")
    script = os.path.join(REPO, "scripts", "slurm-cluster.sh")
    print("load before:", os.getloadavg())
    try:
        subprocess.run([script, "start", state], check=True)
        env["SLURM_CONF"] = os.path.join(state, "slurm.conf")
        whole = {}
        t0 = time.perf_counter()
        for s, job in zip(SHOTS, jobs):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "sketch_transfer", "run", job, "--out", os.path.join(tmp, "whole", s),
                            "--quiet", *limit], check=True, env=env)
            whole[s] = time.perf_counter() - t
        t_whole = time.perf_counter() - t0
        print("load between:", os.getloadavg())
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "sketch_transfer", "farm", "slurm", *jobs, "--chunks", str(chunks),
                            "--out", os.path.join(tmp, "farm"), "--wait", "--poll", "0.2", *limit],
                           env=env, capture_output=True, text=True)
        t_split = time.perf_counter() - t0
        if p.returncode:
            print(p.stderr)
            raise SystemExit(1)
        sub = glob.glob(os.path.join(tmp, "farm", "slurm", "submit-1", "submission.json"))[0]
        with open(sub) as f:
            record = json.load(f)
        def stamps(path):
            got = {}
            with open(path) as f:
                for line in f:
                    w = line.split()
                    if line.startswith("sketch-transfer task: "):
                        got[w[2]] = float(w[3])
            return got

        pieces = [(t, stamps(t["log"])) for t in record["tasks"]]
        merges = [(m, stamps(m["log"])) for m in record["merges"]]
        submit = sorted(st["started"] - record["submitted"] for _t, st in pieces)
        ends = sorted(st["finished"] for _t, st in pieces)
        # a piece that waited for a core: from the end of the piece that freed it to its own start
        waits = []
        for _t, st in pieces:
            before = [e for e in ends if e <= st["started"]]
            if before:
                waits.append(st["started"] - before[-1])
        after = []
        for m, st in merges:
            last = max(s["finished"] for t, s in pieces if t["shot"] == m["shot"])
            after.append(st["started"] - last)
        print(f"whole runs one after the other: {t_whole:.1f} s (" +
              ", ".join(f"{s} {whole[s]:.1f} s" for s in SHOTS) + ")")
        print(f"split into {chunks} pieces each on Slurm (submit to every shot merged): {t_split:.1f} s")
        print("sbatch returned -> piece started, the pieces that found a free core: "
              + ", ".join(f"{v:.2f}" for v in submit[:2]) + " s")
        print("a core freed -> the next piece started: " + ", ".join(f"{v:.2f}" for v in sorted(waits)) + " s")
        print("a shot's last piece ended -> its merge started: " + ", ".join(f"{v:.2f}" for v in sorted(after)) + " s")
        print("piece run times: " + ", ".join(f"{st['finished'] - st['started']:.1f}" for _t, st in pieces) + " s")
        print("load after:", os.getloadavg())
    finally:
        subprocess.run([script, "stop", state])
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
