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
        overheads = []
        for task in record["tasks"]:
            with open(task["log"]) as f:
                first = f.readline().split()
            overheads.append(float(first[3]) - record["submitted"])
        # pieces run two at a time on 2 cores: the first two show the scheduler's own delay
        first_two = sorted(overheads)[:2]
        print(f"whole runs one after the other: {t_whole:.1f} s (" +
              ", ".join(f"{s} {whole[s]:.1f} s" for s in SHOTS) + ")")
        print(f"split into {chunks} pieces each on Slurm (submit to every shot merged): {t_split:.1f} s")
        print(f"submit -> start of the first two pieces: {first_two[0]:.2f} s, {first_two[1]:.2f} s; "
              f"all {len(overheads)}: " + ", ".join(f"{o:.1f}" for o in sorted(overheads)))
        print("load after:", os.getloadavg())
    finally:
        subprocess.run([script, "stop", state])
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
