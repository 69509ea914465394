# SPDX-License-Identifier: GPL-3.0-or-later
"""Farm speed on this machine (docs/farm.md): the three example shots run whole one after the other,
then split into CHUNKS pieces each on the loopback Slurm cluster (scripts/slurm-cluster.sh, as
root), and the scheduling overhead of each piece (sbatch returned -> the task's first line ran).

    python3 bench/farm_speed.py [CHUNKS] [FRAMES] [--png PATH]   (FRAMES: run --frames, default every frame)

--png draws the two runs as timelines (docs/images/farm-timeline.png).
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


COLOURS = {"horse-camel": (200, 90, 40), "horse-2d": (60, 120, 200), "pointcloud": (70, 160, 80)}


def timeline(path, whole_spans, pieces, merges, submitted, load):
    """Rows of bars: the whole runs one after the other, then each piece and merge on Slurm."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from plot import Canvas
    rows = [("whole runs", [(a, b, s) for s, a, b in whole_spans])]
    rows += [(f"{t['shot']} {t['start']}:{t['stop']}", [(st["started"] - submitted, st["finished"] - submitted,
                                                         t["shot"])]) for t, st in pieces]
    rows += [(f"{m['shot']} merge", [(st["started"] - submitted, st["finished"] - submitted, m["shot"])])
             for m, st in merges]
    end = max(b for _label, bars in rows for _a, b, _s in bars)
    left, top, row_h, width = 230, 60, 26, 900
    cv = Canvas(left + width + 30, top + row_h * (len(rows) + 1) + 90)
    cv.text(10, 12, f"Three shots whole, and in 3 pieces each on a one-node Slurm cluster (2 cores, load {load})")
    scale = width / end
    for k in range(0, int(end) + 1, 10):
        x = left + round(k * scale)
        cv.line(x, top - 6, x, top + row_h * len(rows), (225, 225, 225))
        cv.text(x - Canvas.text_width(str(k)) // 2, top + row_h * len(rows) + 6, str(k), (90, 90, 90))
    cv.text(left + width // 2 - 120, top + row_h * len(rows) + 28, "seconds from the start", (90, 90, 90))
    for r, (label, bars) in enumerate(rows):
        y = top + r * row_h
        cv.text(left - 10 - Canvas.text_width(label), y + 6, label)
        for a, b, shot in bars:
            cv.rect(left + round(a * scale), y + 4, left + max(round(b * scale), round(a * scale) + 2), y + row_h - 5,
                    COLOURS[shot])
        if r == 0:
            cv.line(left - 200, y + row_h, left + width, y + row_h, (120, 120, 120))
    x = 10
    for shot, c in COLOURS.items():
        cv.rect(x, cv.h - 30, x + 16, cv.h - 16, c)
        cv.text(x + 24, cv.h - 30, shot)
        x += 40 + Canvas.text_width(shot)
    with open(path, "wb") as f:
        f.write(cv.png())


def main():
    png = None
    if "--png" in sys.argv:
        i = sys.argv.index("--png")
        png = sys.argv[i + 1]
        del sys.argv[i:i + 2]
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
        whole, whole_spans = {}, []
        t0 = time.perf_counter()
        for s, job in zip(SHOTS, jobs):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "sketch_transfer", "run", job, "--out", os.path.join(tmp, "whole", s),
                            "--quiet", *limit], check=True, env=env)
            whole[s] = time.perf_counter() - t
            whole_spans.append((s, t - t0, time.perf_counter() - t0))
        t_whole = time.perf_counter() - t0
        load_between = os.getloadavg()
        print("load between:", load_between)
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
        if png:
            timeline(png, whole_spans, pieces, merges, record["submitted"],
                     "%.0f-%.0f" % (load_between[0], os.getloadavg()[0]))
            print("wrote", png)
        print("piece run times: " + ", ".join(f"{st['finished'] - st['started']:.1f}" for _t, st in pieces) + " s")
        print("load after:", os.getloadavg())
    finally:
        subprocess.run([script, "stop", state])
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
