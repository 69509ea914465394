#!/usr/bin/env python3
"""Writes job.json: the horse gallop drives a scanned horse given only as a point cloud.

The target, ../shared/data/pointclouds/cyberware-horse-20k.obj, is 20,000 area-weighted samples
of the Cyberware horse scan: `v` lines only, no faces. It has other axes and another scale than
the gallop: z is up, y runs from the tail (-y) to the head (+y), and it is about 0.18 long against
the gallop horse's 2.1 (y up, z from tail to head). Every pair therefore carries the rotation that
turns the source's axes into the target's (up y -> z, forward z -> y, hence x -> -x so that it
stays a rotation), and the scale is left to "auto" (the cube root of the ROIs' PCA-box volume
ratio, 0.06 to 0.12 here).

One pair per leg and one for the trunk. Source strokes are the centre lines of the gallop horse's
legs (centroids of slabs of the leg's vertices along its main axis); target strokes are the same on
the point cloud's legs. Both are drawn in a side view and projected `inside` along x: on the mesh
by ray casting, on the point cloud by splat picking (SPEC §8). Because of the rotation the
source's left legs (+x) drive the point cloud's legs on -x. A plane between the legs (x = 0 on the
source, x = 0.0155 on the scan, which is not centred) keeps the other leg of each pair out of a
leg's ROI, and horizontal planes keep the legs and the trunk apart, with an overlap band (TOP,
BELLY). The leg radii cover 99.5 % of each leg's points, doubled so that the hoofs come along.

Usage: python3 make_job.py [DATA_DIR]     (job.json is committed; run this only to change it)
"""
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")
INF = 1e9
ROTATION = [-1, 0, 0, 0, 0, 1, 0, 1, 0]  # row-major: source (x, y, z) -> target (-x, z, y)
# The leg ROIs reach up to z = TOP, the trunk's down to z = BELLY: the band between is in both, so
# the legs blend into the body (SPEC §3.7) instead of tearing off it.
TOP, BELLY = -0.012, -0.03
MID = 0.0155  # x of the point cloud's plane of symmetry between its legs (the scan is not centred on x = 0)

# name, source box and start hint (gallop horse), target box and start hint (point cloud), the
# side of the target leg (the view comes from that side). Boxes: ((x0, x1), (y0, y1), (z0, z1)).
LEGS = [
    ("front-left-leg", ((0.0, INF), (-INF, 0.62), (-0.05, INF)), (0.1, 0.7, 0.2),
     ((-INF, MID), (-0.01, INF), (-INF, -0.025)), (0.0, 0.03, -0.02), -1),
    ("front-right-leg", ((-INF, 0.0), (-INF, 0.62), (-0.05, INF)), (-0.1, 0.7, 0.2),
     ((MID, INF), (-0.01, INF), (-INF, -0.025)), (0.03, 0.02, -0.02), 1),
    ("hind-left-leg", ((0.0, INF), (-INF, 0.6), (-INF, -0.5)), (0.1, 0.7, -0.6),
     ((-INF, MID), (-INF, -0.03), (-INF, -0.025)), (0.0, -0.08, -0.02), -1),
    ("hind-right-leg", ((-INF, 0.0), (-INF, 0.6), (-INF, -0.5)), (-0.1, 0.7, -0.6),
     ((MID, INF), (-INF, -0.03), (-INF, -0.025)), (0.03, -0.06, -0.02), 1),
]
# Trunk strokes, drawn by hand in the side view (depth found `inside`): hind quarters to withers.
BODY_SOURCE = [[0, 0.80, -0.55], [0, 0.82, -0.15], [0, 0.86, 0.25]]
BODY_TARGET = [[MID, -0.055, 0.010], [MID, -0.010, 0.005], [MID, 0.030, 0.012]]


def read_vertices(path):
    with open(path) as f:
        return [tuple(float(t) for t in line.split()[1:4]) for line in f if line.startswith("v ")]


def inside(points, box):
    (x0, x1), (y0, y1), (z0, z1) = box
    return [p for p in points if x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and z0 <= p[2] <= z1]


def principal_axis(points):
    n = len(points)
    c = [sum(p[i] for p in points) / n for i in range(3)]
    cov = [[sum((p[i] - c[i]) * (p[j] - c[j]) for p in points) / n for j in range(3)] for i in range(3)]
    v = [0.3, 1.0, 0.2]
    for _ in range(100):  # power iteration for the largest eigenvector
        w = [sum(cov[i][j] * v[j] for j in range(3)) for i in range(3)]
        norm = math.sqrt(sum(x * x for x in w))
        v = [x / norm for x in w]
    return c, v


def centre_line(pts, start_hint, slices=8):
    """Centroids of slabs of pts along their main axis, from the end nearest start_hint."""
    c, a = principal_axis(pts)
    t = [sum((p[i] - c[i]) * a[i] for i in range(3)) for p in pts]
    lo, hi = min(t), max(t)
    line = []
    for k in range(slices):
        slab = [p for p, u in zip(pts, t) if lo + (hi - lo) * k / slices <= u <= lo + (hi - lo) * (k + 1) / slices]
        if slab:
            line.append([round(sum(p[i] for p in slab) / len(slab), 6) for i in range(3)])
    if math.dist(line[-1], start_hint) < math.dist(line[0], start_hint):
        line.reverse()
    return line


def segment_distance(p, a, b):
    e = [b[i] - a[i] for i in range(3)]
    ee = sum(x * x for x in e)
    t = 0.0 if ee == 0 else max(0.0, min(1.0, sum((p[i] - a[i]) * e[i] for i in range(3)) / ee))
    return math.dist(p, [a[i] + t * e[i] for i in range(3)])


def cover_radius(pts, line, quantile=0.95, margin=1.25):
    """A radius that holds `quantile` of the part's points, plus a margin, as a user sets it by eye."""
    d = sorted(min(segment_distance(p, a, b) for a, b in zip(line, line[1:])) for p in pts)
    return round(margin * d[int(quantile * (len(d) - 1))], 5)


def main():
    horse = read_vertices(os.path.join(DATA, "horse-gallop", "0001.obj"))
    cloud = read_vertices(os.path.join(DATA, "pointclouds", "cyberware-horse-20k.obj"))
    rel = os.path.relpath(DATA, HERE).replace(os.sep, "/")
    pairs = []
    for name, sbox, shint, tbox, thint, side in LEGS:
        spts, tpts = inside(horse, sbox), inside(cloud, tbox)
        sline, tline = centre_line(spts, shint), centre_line(tpts, thint)
        pairs.append({
            "name": name,
            "source": "horse",
            "source_sketch": {"points": [[0.0, p[1], p[2]] for p in sline], "mode": "inside",
                              "view": [-1 if sbox[0][0] >= 0 else 1, 0, 0]},
            "target_sketch": {"points": [[MID, p[1], p[2]] for p in tline], "mode": "inside",
                              "view": [-side, 0, 0]},
            "source_radius": cover_radius(spts, sline),
            "target_radius": cover_radius(tpts, tline, quantile=0.995, margin=2.0),
            "rotation": ROTATION,
            "source_planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]}],
            "target_planes": [{"point": [MID, 0, 0], "normal": [1, 0, 0]},
                              {"point": [0, 0, TOP], "normal": [0, 0, 1]}],
        })
    pairs.append({
        "name": "body",
        "source": "horse",
        "source_sketch": {"points": BODY_SOURCE, "mode": "inside", "view": [1, 0, 0]},
        "target_sketch": {"points": BODY_TARGET, "mode": "inside", "view": [1, 0, 0]},
        "source_radius": 0.45,
        "target_radius": 0.055,
        "rotation": ROTATION,
        "source_planes": [{"point": [0, 0.6, 0], "normal": [0, 1, 0]}],
        "target_planes": [{"point": [0, 0, BELLY], "normal": [0, 0, 1]}],
    })
    job = {
        "format": "sketch-transfer-job/2",
        "name": "horse gallop -> Cyberware horse point cloud",
        "comment": "Generated by make_job.py; see docs/point-clouds.md.",
        "target": {"mesh": f"{rel}/pointclouds/cyberware-horse-20k.obj"},
        "sources": [{"name": "horse", "frames": f"{rel}/horse-gallop/*.obj"}],
        "pairs": pairs,
        "keyframes": "all",
    }
    with open(os.path.join(HERE, "job.json"), "w") as f:
        json.dump(job, f, indent=1)
        f.write("\n")
    print(f"wrote {len(pairs)} pairs to {os.path.join(HERE, 'job.json')}")


if __name__ == "__main__":
    main()
