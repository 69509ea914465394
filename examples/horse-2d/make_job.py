#!/usr/bin/env python3
"""Writes job.json: the side-view silhouettes of the horse gallop (a 2D source) drive the horse mesh.

The contours of ../shared/data/contours/horse-gallop-side were rendered from the 3D gallop by an
orthographic side camera; camera.json gives the pixel of a 3D point p:

    px = (p[2] - lo0) * scale + off0,    py = H - ((p[1] - lo1) * scale + off1)

Solving for p on the horse's side plane x = 0 gives the job's "plane": pixel (u, v) lands on

    origin + (1 / scale) * (u * (0, 0, 1) + v * (0, -1, 0)),
    origin = (0, lo1 + (H - off1) / scale, lo0 - off0 / scale),

so the bipyramid of frame 0 lies exactly over the rest horse's silhouette (its normal x_axis x
y_axis is +x, the horse's left). The start marker is "top": the tip of the ears, the highest point
of every frame, which stays on the same feature through the gallop.

Each leg gets one pair. The target sketch is the leg's centre line (centroids of slabs of the rest
horse's leg vertices), drawn in the side view and projected `inside` the leg along x (from +x for
the left legs, from -x for the right ones). The source sketch is the same stroke on the contour
plane (x = 0), where it runs down the middle of that leg's lobe of the silhouette. Every source ROI
is the whole bipyramid (a closed cage, no holes to fill; the radius covers the apexes) and the
mapping is then a shift across the plane, so the scale is 1 and the local window is off (a window
along a leg stroke would hold no bipyramid triangle: each one has an apex). The apex height is
large (3 units, the horse is 2.1 long) so that the bipyramid's weights are close to the 2D mean
value coordinates of the silhouette (SPEC §7.4) and the legs, up to 0.2 off the plane, lie well
inside the cage. A body pair moves the trunk with the silhouette so that the legs stay attached.
Eq. (5.2) is off: it would scale every leg's ROI back to its rest mean radius, but here the length
of a leg's lobe changing from frame to frame is the motion to follow (legs reach forward, fold and
hide one another in the side view).

Usage: python3 make_job.py [DATA_DIR]     (job.json is committed; run this only to change it)
"""
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")
CONTOURS = os.path.join("contours", "horse-gallop-side")
APEX_HEIGHT = 3.0
INF = 1e9

# (name, box of rest-horse vertices ((x0, x1), (y0, y1), (z0, z1)), start hint, view). The horse is
# y-up, tail at -z, head at +z, its left side at +x.
LEGS = [
    ("front-left-leg", ((0.0, INF), (-INF, 0.62), (-0.05, INF)), (0.1, 0.7, 0.2), (-1, 0, 0)),
    ("front-right-leg", ((-INF, 0.0), (-INF, 0.62), (-0.05, INF)), (-0.1, 0.7, 0.2), (1, 0, 0)),
    ("hind-left-leg", ((0.0, INF), (-INF, 0.6), (-INF, -0.5)), (0.1, 0.7, -0.6), (-1, 0, 0)),
    ("hind-right-leg", ((-INF, 0.0), (-INF, 0.6), (-INF, -0.5)), (-0.1, 0.7, -0.6), (1, 0, 0)),
]
# A stroke through the middle of the trunk, drawn by hand in the side view (x is found `inside`).
BODY = [[0, 0.80, -0.55], [0, 0.82, -0.15], [0, 0.86, 0.25]]


def read_vertices(path):
    with open(path) as f:
        return [tuple(float(t) for t in line.split()[1:4]) for line in f if line.startswith("v ")]


def plane_from_camera(cam):
    """The plane transform that puts pixel (u, v) on the 3D point of x = 0 that projects to (u, v)."""
    if list(cam["proj_axes"]) != [2, 1]:
        raise SystemExit(f"camera.json projects axes {cam['proj_axes']}; this script expects [2, 1] (z, y)")
    (lo0, lo1), s, (off0, off1), (_w, h) = cam["lo"], cam["scale"], cam["offset"], cam["image_wh"]
    return {"origin": [0.0, lo1 + (h - off1) / s, lo0 - off0 / s], "x_axis": [0, 0, 1], "y_axis": [0, -1, 0],
            "scale": 1.0 / s}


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


def centre_line(vertices, box, start_hint, slices=8):
    """Centroids of slabs of the vertices in box along their main axis, from the end nearest start_hint."""
    (x0, x1), (y0, y1), (z0, z1) = box
    pts = [p for p in vertices if x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and z0 <= p[2] <= z1]
    c, a = principal_axis(pts)
    t = [sum((p[i] - c[i]) * a[i] for i in range(3)) for p in pts]
    lo, hi = min(t), max(t)
    line = []
    for k in range(slices):
        slab = [p for p, u in zip(pts, t) if lo + (hi - lo) * k / slices <= u <= lo + (hi - lo) * (k + 1) / slices]
        if slab:
            line.append([round(sum(p[i] for p in slab) / len(slab), 5) for i in range(3)])
    if math.dist(line[-1], start_hint) < math.dist(line[0], start_hint):
        line.reverse()
    return line, pts


def main():
    with open(os.path.join(DATA, CONTOURS, "camera.json")) as f:
        cam = json.load(f)
    horse = read_vertices(os.path.join(DATA, "horse-gallop", "0001.obj"))
    rel = os.path.relpath(DATA, HERE).replace(os.sep, "/")
    pairs = []
    cover = 3.0 * APEX_HEIGHT  # every bipyramid vertex is closer than this to any stroke on the plane
    for name, box, start, view in LEGS:
        line, pts = centre_line(horse, box, start)
        top = max(p[1] for p in line)
        pairs.append({
            "name": name,
            "source": "horse-side",
            "source_sketch": {"points": [[0.0, p[1], p[2]] for p in line], "mode": "as-is"},
            "target_sketch": {"points": [[0.0, p[1], p[2]] for p in line], "mode": "inside", "view": list(view)},
            "source_radius": cover,
            "target_radius": 0.09,
            "scale": 1.0,
            # keep the other leg of the pair (across x = 0) and the trunk above the leg out of its ROI
            "target_planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]},
                              {"point": [0, round(top + 0.04, 4), 0], "normal": [0, 1, 0]}],
        })
    pairs.append({
        "name": "body",
        "source": "horse-side",
        "source_sketch": {"points": BODY, "mode": "as-is"},
        "target_sketch": {"points": BODY, "mode": "inside", "view": [1, 0, 0]},
        "source_radius": cover,
        "target_radius": 0.45,
        "scale": 1.0,
        "target_planes": [{"point": [0, 0.6, 0], "normal": [0, 1, 0]}],
    })
    job = {
        "format": "sketch-transfer-job/2",
        "name": "horse side silhouettes -> horse mesh",
        "comment": "Generated by make_job.py from camera.json and the rest horse; see docs/2d-sources.md.",
        "target": {"mesh": f"{rel}/horse-gallop/0001.obj"},
        "sources": [{
            "name": "horse-side",
            "contours": f"{rel}/{CONTOURS.replace(os.sep, '/')}/contours.json",
            "marker": "top",
            "plane": plane_from_camera(cam),
            "apex_height": APEX_HEIGHT,
        }],
        "pairs": pairs,
        "keyframes": list(range(24)),
        # the MVC path: mean value coordinates reproduce the bipyramid's in-plane motion (linear
        # precision); the gradient transfer (format 2's default) carries the slanted bipyramid faces'
        # gradients instead, and the hoofs no longer follow the outline (docs/2d-sources.md)
        "options": {"transfer": "mvc", "window": None, "eq52": False},
    }
    with open(os.path.join(HERE, "job.json"), "w") as f:
        json.dump(job, f, indent=1)
        f.write("\n")
    print(f"wrote {len(pairs)} pairs to {os.path.join(HERE, 'job.json')}")


if __name__ == "__main__":
    main()
