#!/usr/bin/env python3
"""Writes job.json: horse gallop -> camel with 8 sketch pairs (4 legs, body, neck, head, tail).

The strokes are what an animator would draw in a side view (looking along x): each is the centre
line of a part, found here as the centroids of slices of the part's vertices along its main axis,
and then projected `inside` the mesh by the engine along the view direction (+x or -x picks the
left or right leg first). Run it again only to change the pairs; job.json is committed.
Usage: python3 make_job.py [DATA_DIR]
"""
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")


def read_vertices(path):
    out = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                out.append(tuple(float(t) for t in line.split()[1:4]))
    return out


def main_axis(points):
    n = len(points)
    c = [sum(p[i] for p in points) / n for i in range(3)]
    cov = [[sum((p[i] - c[i]) * (p[j] - c[j]) for p in points) / n for j in range(3)] for i in range(3)]
    v = [0.3, 1.0, 0.2]
    for _ in range(100):  # power iteration: the largest eigenvector is all we need
        w = [sum(cov[i][j] * v[j] for j in range(3)) for i in range(3)]
        norm = math.sqrt(sum(x * x for x in w))
        v = [x / norm for x in w]
    return c, v


def centre_line(vertices, box, start_hint, slices=8):
    """Centroids of `slices` slabs of the vertices inside box, ordered from the end nearest start_hint."""
    (x0, x1), (y0, y1), (z0, z1) = box
    pts = [p for p in vertices if x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and z0 <= p[2] <= z1]
    if len(pts) < 20:
        raise SystemExit(f"box {box} holds only {len(pts)} vertices")
    c, a = main_axis(pts)
    proj = [sum((p[i] - c[i]) * a[i] for i in range(3)) for p in pts]
    lo, hi = min(proj), max(proj)
    line = []
    for s in range(slices):
        t0 = lo + (hi - lo) * s / slices
        t1 = lo + (hi - lo) * (s + 1) / slices
        slab = [p for p, t in zip(pts, proj) if t0 <= t <= t1]
        if slab:
            line.append([round(sum(p[i] for p in slab) / len(slab), 5) for i in range(3)])
    d0 = sum((line[0][i] - start_hint[i]) ** 2 for i in range(3))
    d1 = sum((line[-1][i] - start_hint[i]) ** 2 for i in range(3))
    return line if d0 <= d1 else line[::-1]


# Parts: (name, horse box, horse start hint, camel box, camel start hint, view). Boxes are
# ((x0, x1), (y0, y1), (z0, z1)) in each mesh's own units; y is up, z runs tail -> head.
INF = 1e9
PARTS = [
    ("front-left-leg", ((0.0, INF), (-INF, 0.62), (-0.05, INF)), (0.1, 0.7, 0.2),
     ((0.0, INF), (-INF, 0.45), (0.0, 0.25)), (0.1, 0.5, 0.1), (-1, 0, 0)),
    ("front-right-leg", ((-INF, 0.0), (-INF, 0.62), (-0.05, INF)), (-0.1, 0.7, 0.2),
     ((-INF, 0.0), (-INF, 0.45), (0.0, 0.25)), (-0.1, 0.5, 0.1), (1, 0, 0)),
    ("hind-left-leg", ((0.0, INF), (-INF, 0.6), (-INF, -0.5)), (0.1, 0.7, -0.6),
     ((0.0, INF), (-INF, 0.45), (-INF, -0.25)), (0.1, 0.5, -0.35), (-1, 0, 0)),
    ("hind-right-leg", ((-INF, 0.0), (-INF, 0.6), (-INF, -0.5)), (-0.1, 0.7, -0.6),
     ((-INF, 0.0), (-INF, 0.45), (-INF, -0.25)), (-0.1, 0.5, -0.35), (1, 0, 0)),
    ("body", ((-INF, INF), (0.6, 1.05), (-0.55, 0.3)), (0, 0.8, -0.6),
     ((-INF, INF), (0.45, 0.9), (-0.33, 0.12)), (0, 0.65, -0.35), (1, 0, 0)),
    ("neck", ((-INF, INF), (0.85, 1.15), (0.3, 0.5)), (0, 0.9, 0.3),
     ((-INF, INF), (0.45, 0.75), (0.12, 0.3)), (0, 0.5, 0.12), (1, 0, 0)),
    ("head", ((-INF, INF), (1.0, INF), (0.45, INF)), (0, 1.3, 0.45),
     ((-INF, INF), (0.75, INF), (0.3, INF)), (0, 0.85, 0.3), (1, 0, 0)),
    ("tail", ((-INF, INF), (0.9, INF), (-INF, -0.65)), (0, 1.05, -0.65),
     ((-INF, INF), (0.4, 0.75), (-INF, -0.36)), (0, 0.7, -0.4), (1, 0, 0)),
]


# Body and neck are drawn by hand as a user would (side view, x ignored: the strokes are projected
# inside along the view); slab centroids wander there because of the hump and the leg tops.
DRAWN = {
    "body": ([[0, 0.80, -0.55], [0, 0.82, -0.15], [0, 0.84, 0.28]],
             [[0, 0.60, -0.33], [0, 0.66, -0.10], [0, 0.62, 0.12]]),
    "neck": ([[0, 0.88, 0.30], [0, 1.00, 0.38], [0, 1.12, 0.45]],
             [[0, 0.52, 0.14], [0, 0.62, 0.20], [0, 0.75, 0.27], [0, 0.80, 0.32]]),
}


def seg_dist2(p, a, b):
    e = [b[i] - a[i] for i in range(3)]
    ee = sum(x * x for x in e)
    t = 0.0 if ee == 0 else max(0.0, min(1.0, sum((p[i] - a[i]) * e[i] for i in range(3)) / ee))
    return sum((p[i] - a[i] - t * e[i]) ** 2 for i in range(3))


def line_dist(p, line):
    return math.sqrt(min(seg_dist2(p, a, b) for a, b in zip(line, line[1:])))


def radii(vertices, lines, is_leg, leg_factor=2.2, margin=1.05):
    """ROI radii as a user sets them by eye. A leg's ROI hugs the leg: its radius is leg_factor times
    the median distance of the vertices nearest to it (which are mostly on the shaft), and a
    separating plane at the mid-plane keeps the other leg out. Every other line (drawn in a side
    view, so compared in the (y, z) plane) takes the vertices that no leg ROI holds and are nearest
    to it, and its radius covers all of them plus a margin: together the parts cover the mesh."""
    def near(p, k):
        line = lines[k]
        if is_leg[k]:
            if (p[0] > 0) != (line[0][0] > 0):
                return None  # across the mid-plane: the separating plane keeps it out
            return line_dist(p, line)
        return line_dist((0.0, p[1], p[2]), [(0.0, a[1], a[2]) for a in line])

    owned = [[] for _ in lines]
    dists = []
    for p in vertices:
        d = [near(p, k) for k in range(len(lines))]
        dists.append(d)
        k = min((k for k in range(len(lines)) if d[k] is not None), key=lambda k: d[k])
        owned[k].append(d[k])
    out = [0.0] * len(lines)
    for k in range(len(lines)):
        if is_leg[k]:
            ds = sorted(owned[k])
            out[k] = round(leg_factor * ds[len(ds) // 2], 4)
    rest = [[] for _ in lines]
    for d in dists:
        if any(is_leg[k] and d[k] is not None and d[k] < out[k] for k in range(len(lines))):
            continue
        k = min((k for k in range(len(lines)) if not is_leg[k]), key=lambda k: d[k])
        rest[k].append(d[k])
    for k in range(len(lines)):
        if not is_leg[k]:
            out[k] = round(margin * max(rest[k]), 4) if rest[k] else 0.0
    return out


def main():
    horse = read_vertices(os.path.join(DATA, "horse-gallop", "0001.obj"))
    camel = read_vertices(os.path.join(DATA, "static", "camel-reference.obj"))
    rel = os.path.relpath(DATA, HERE)
    pairs = []
    for name, hbox, hstart, cbox, cstart, view in PARTS:
        slices = 8 if "leg" in name else 6 if name == "tail" else 4
        if name in DRAWN:
            hline, cline = DRAWN[name]
        else:
            hline = centre_line(horse, hbox, hstart, slices)
            cline = centre_line(camel, cbox, cstart, slices)
        pairs.append({
            "name": name,
            "source": "horse",
            "source_sketch": {"points": hline, "mode": "inside", "view": list(view)},
            "target_sketch": {"points": cline, "mode": "inside", "view": list(view)},
        })
    hlines = [p["source_sketch"]["points"] for p in pairs]
    clines = [p["target_sketch"]["points"] for p in pairs]
    legs = ["leg" in p["name"] for p in pairs]
    for p, rs, rt in zip(pairs, radii(horse, hlines, legs), radii(camel, clines, legs)):
        p["source_radius"], p["target_radius"] = rs, rt
        if "leg" in p["name"]:
            # the left and right legs of a pair of legs are closer than the ROI radius: a separating
            # plane between them (the animal's mid-plane x = 0) keeps each leg's ROI on its own side
            p["source_planes"] = p["target_planes"] = [{"point": [0, 0, 0], "normal": [1, 0, 0]}]
    job = {
        "format": "sketch-transfer-job/2",
        "target": {"mesh": f"{rel}/static/camel-reference.obj"},
        "sources": [{"name": "horse", "frames": f"{rel}/horse-gallop/*.obj"}],
        "pairs": pairs,
        "keyframes": "all",
        "options": {"window": 0.18, "hole": "paper", "map": "paper", "eq52": True},
    }
    with open(os.path.join(HERE, "job.json"), "w") as f:
        json.dump(job, f, indent=1)
        f.write("\n")
    print(f"wrote {len(pairs)} pairs to {os.path.join(HERE, 'job.json')}")


if __name__ == "__main__":
    main()
