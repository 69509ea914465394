#!/usr/bin/env python3
"""Writes job.json: the nine cat poses drive the lion through 8 strokes (4 legs, body, neck, head, tail) and
nothing else: no radii (automatic), no separating planes, no options. It is the case of issue #14 ("strokes alone
are enough") and of #13's distortion goal: the job must work without tuning, so it carries none.

The strokes are what an animator draws in a side view (looking along x): a centre line along each part, on the
cat's rest pose (cat-poses/0001: lying, front legs stretched forward on the ground, hind legs folded under the
body, tail curled to its left) and on the lion (standing). The (y, z) points were read off side and top views of
the vertices on a 0.05 grid (y up, z from tail to head). Each stroke is projected `inside` along the view, to the
midpoint of the first two hits (SPEC §2.1): from +x (view -x) for the left legs, from -x for the right legs and the
rest, as in examples/horse-camel. The lion's leg strokes start low enough that their first ray passes through the
leg alone (higher up it crosses the whole body). The cat's body stroke runs above its folded thighs (a ray through
a thigh puts the midpoint in the thigh), and its folded hind legs are drawn in 3D (CAT_HIND below).
Usage: python3 make_job.py [DATA_DIR]      (job.json is committed; run this only to change the strokes)
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")

LEFT, RIGHT = [-1, 0, 0], [1, 0, 0]   # view directions: from the animal's left (+x) / right (-x) side

# The cat's folded hind legs are drawn in 3D (as-is): seen from the side, the thigh is part of the body's flank
# (a ray at the hip's height crosses one volume from x = -0.16 to 0.17), so an inside stroke would run through the
# middle of the body. These are (x, y, z) on the left side, mirrored for the right: the thigh's centre half-way out,
# down to the hock and forward to the paw.
CAT_HIND = [(0.11, 0.18, -0.20), (0.11, 0.10, -0.13), (0.10, 0.05, -0.06), (0.10, 0.04, 0.0), (0.08, 0.03, 0.08)]

# name: (view, cat (y, z) points, lion (y, z) points)
PARTS = {
    "front-left-leg": (LEFT, [(0.12, 0.22), (0.05, 0.28), (0.04, 0.42), (0.03, 0.56)],
                       [(0.19, 0.168), (0.13, 0.17), (0.07, 0.17), (0.025, 0.20)]),
    "front-right-leg": (RIGHT, [(0.12, 0.22), (0.05, 0.28), (0.04, 0.42), (0.03, 0.56)],
                        [(0.19, 0.168), (0.13, 0.17), (0.07, 0.17), (0.025, 0.20)]),
    "hind-left-leg": (LEFT, CAT_HIND,
                      [(0.21, -0.22), (0.16, -0.245), (0.11, -0.26), (0.03, -0.23)]),
    "hind-right-leg": (RIGHT, CAT_HIND,
                       [(0.21, -0.22), (0.16, -0.245), (0.11, -0.26), (0.03, -0.23)]),
    "body": (RIGHT, [(0.26, -0.35), (0.32, 0.0), (0.30, 0.30)], [(0.30, -0.22), (0.31, -0.02), (0.30, 0.16)]),
    "neck": (RIGHT, [(0.30, 0.33), (0.38, 0.45), (0.42, 0.52)], [(0.32, 0.18), (0.36, 0.24), (0.39, 0.28)]),
    "head": (RIGHT, [(0.45, 0.54), (0.45, 0.64), (0.40, 0.74)], [(0.40, 0.29), (0.39, 0.33), (0.36, 0.375)]),
    "tail": (RIGHT, [(0.10, -0.45), (0.07, -0.60), (0.05, -0.80), (0.05, -0.98)],
             [(0.335, -0.29), (0.337, -0.40), (0.34, -0.50), (0.34, -0.56)]),
}


def main():
    rel = os.path.relpath(DATA, HERE)
    pairs = []
    for name, (view, cat, lion) in PARTS.items():
        if cat is CAT_HIND:
            side = 1 if view is LEFT else -1
            source = {"points": [[side * x, y, z] for x, y, z in cat], "mode": "as-is"}
        else:
            source = {"points": [[0, y, z] for y, z in cat], "mode": "inside", "view": view}
        pairs.append({"name": name, "source": "cat", "source_sketch": source,
                      "target_sketch": {"points": [[0, y, z] for y, z in lion], "mode": "inside", "view": view}})
    job = {
        "format": "sketch-transfer-job/2",
        "target": {"mesh": f"{rel}/static/lion-reference.obj"},
        "sources": [{"name": "cat", "frames": f"{rel}/cat-poses/*.obj"}],
        "pairs": pairs,
        "keyframes": "all",
    }
    with open(os.path.join(HERE, "job.json"), "w") as f:
        json.dump(job, f, indent=1)
        f.write("\n")
    print(f"wrote {len(pairs)} pairs to {os.path.join(HERE, 'job.json')}")


if __name__ == "__main__":
    main()
