# SPDX-License-Identifier: GPL-3.0-or-later
"""Point-cloud targets (SPEC §8) through job files and the CLI. Skipped without ../shared/data.

* Mesh against point cloud: the horse gallop drives (a) the rest horse mesh and (b) a point cloud
  sampled on that mesh's triangles (area-weighted, fixed seed; each sample keeps its triangle and
  barycentric coordinates), through the same five pairs. After the transfer each moved sample must
  lie close to the moved position of its own barycentric point on the moved mesh (an upper bound on
  its distance to the moved surface), relative to the bounding-box diagonal. The same bounds fail
  when the moved points are shuffled, taken from another frame, or not moved at all.
* The committed example, examples/pointcloud/job.json: the gallop drives the scanned Cyberware horse
  given only as 20,000 points (other axes, 1/12 of the size): it runs, writes vertex-only frames,
  and the legs of the cloud move the way the rotated source legs move.
"""

import bisect
import json
import math
import os
import random
import tempfile
import unittest
from array import array

from sketch_transfer import objio

from . import support

INF = 1e9
# Leg boxes of the rest horse ((x0, x1), (y0, y1), (z0, z1)) and a point near the top of each leg.
LEGS = [
    ("front-left-leg", ((0.0, INF), (-INF, 0.62), (-0.05, INF)), (0.1, 0.7, 0.2)),
    ("front-right-leg", ((-INF, 0.0), (-INF, 0.62), (-0.05, INF)), (-0.1, 0.7, 0.2)),
    ("hind-left-leg", ((0.0, INF), (-INF, 0.6), (-INF, -0.5)), (0.1, 0.7, -0.6)),
    ("hind-right-leg", ((-INF, 0.0), (-INF, 0.6), (-INF, -0.5)), (-0.1, 0.7, -0.6)),
]
BODY = [[0, 0.80, -0.55], [0, 0.82, -0.15], [0, 0.86, 0.25]]
KEYS = [0, 4, 8]
SAMPLES = 6000

# Bounds on the distance of a moved sample from its moved barycentric point, over the bounding-box
# diagonal, measured with these 6000 samples over frames 4 and 8 (the 95th percentile of the motion
# itself is 23-25 % of the diagonal there):
#  paper defaults:            median 0.0054-0.0059, 95th percentile 0.0113-0.0116. Almost all of it is
#      eq. (5.2), which rescales each ROI about its centroid to its rest mean radius: those are means
#      over the points, and mesh vertices (dense at the hoofs and the head) are not uniform samples.
#      With (5.2) and the smoothing off the median is about 0.0004.
#  (5.2) off, smoothing on:   median 0.0007-0.0008, 95th percentile 0.0052-0.0053, with the data weight
#      lowered to 1 so that the smoothing of SPEC §5 (radius neighbourhoods on the cloud, 1-rings and
#      radius on the mesh) really changes the result.
# The bounds are 1.7-2.9 times the measured values. Broken paths, measured against frame 4: points
# shuffled (median 0.24-0.26), the cloud left at rest (median 0.031-0.035, 95th percentile 0.22-0.23),
# the cloud of frame 8 (median 0.018-0.021, 95th percentile 0.18-0.20): each fails both bounds.
BOUNDS = {"defaults": (0.01, 0.02), "smoothing": (0.002, 0.01)}


def centre_line(positions, box, hint, slices=8):
    """Centroids of slabs of the vertices in box along their main axis, from the end nearest hint."""
    (x0, x1), (y0, y1), (z0, z1) = box
    pts = [positions[i:i + 3] for i in range(0, len(positions), 3)
           if x0 <= positions[i] <= x1 and y0 <= positions[i + 1] <= y1 and z0 <= positions[i + 2] <= z1]
    n = len(pts)
    c = [sum(p[i] for p in pts) / n for i in range(3)]
    cov = [[sum((p[i] - c[i]) * (p[j] - c[j]) for p in pts) / n for j in range(3)] for i in range(3)]
    v = [0.3, 1.0, 0.2]
    for _ in range(60):
        w = [sum(cov[i][j] * v[j] for j in range(3)) for i in range(3)]
        norm = math.sqrt(sum(x * x for x in w))
        v = [x / norm for x in w]
    t = [sum((p[i] - c[i]) * v[i] for i in range(3)) for p in pts]
    lo, hi = min(t), max(t)
    line = []
    for k in range(slices):
        slab = [p for p, u in zip(pts, t) if lo + (hi - lo) * k / slices <= u <= lo + (hi - lo) * (k + 1) / slices]
        if slab:
            line.append([sum(p[i] for p in slab) / len(slab) for i in range(3)])
    return line[::-1] if math.dist(line[-1], hint) < math.dist(line[0], hint) else line


def sample_surface(positions, triangles, count, seed):
    """Area-weighted random points on the triangles: (flat positions, [(triangle, barycentrics)])."""
    cum, total = [], 0.0
    for t in range(len(triangles) // 3):
        a, b, c = (positions[3 * triangles[3 * t + k]:3 * triangles[3 * t + k] + 3] for k in range(3))
        u = [b[i] - a[i] for i in range(3)]
        v = [c[i] - a[i] for i in range(3)]
        total += 0.5 * math.sqrt((u[1] * v[2] - u[2] * v[1]) ** 2 + (u[2] * v[0] - u[0] * v[2]) ** 2
                                 + (u[0] * v[1] - u[1] * v[0]) ** 2)
        cum.append(total)
    rng = random.Random(seed)
    out, where = array("d"), []
    for _ in range(count):
        t = min(bisect.bisect_left(cum, rng.random() * total), len(cum) - 1)
        r = math.sqrt(rng.random())
        s = rng.random()
        bary = (1 - r, r * (1 - s), r * s)  # uniform on the triangle
        where.append((t, bary))
        corners = [triangles[3 * t + k] for k in range(3)]
        out.extend(sum(bary[k] * positions[3 * corners[k] + i] for k in range(3)) for i in range(3))
    return out, where


def barycentric_points(positions, triangles, where):
    out = array("d")
    for t, bary in where:
        corners = [triangles[3 * t + k] for k in range(3)]
        out.extend(sum(bary[k] * positions[3 * corners[k] + i] for k in range(3)) for i in range(3))
    return out


def distances(a, b, diag):
    return sorted(math.dist(a[i:i + 3], b[i:i + 3]) / diag for i in range(0, len(a), 3))


def median_p95(ds):
    return ds[len(ds) // 2], ds[int(0.95 * (len(ds) - 1))]


def run(test, folder, job, name):
    path = os.path.join(folder, name)
    support.write_json(path, job)
    out = os.path.join(folder, "out-" + name.replace(".json", ""))
    code, _, stderr = support.run_cli("run", path, "--out", out, "--quiet", "--force")
    test.assertEqual(code, 0, stderr)
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    return report, [os.path.join(out, fr["file"]) for fr in report["frames"]]


class MeshAgainstPointCloud(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = support.skip_without_data()
        support.skip_without_core()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.rest_path = os.path.join(cls.data, "horse-gallop", "0001.obj")
        cls.rest = objio.read_obj(cls.rest_path)
        cls.diag = support.diagonal(cls.rest.positions)
        cls.cloud, cls.where = sample_surface(cls.rest.positions, cls.rest.triangles, SAMPLES, seed=20240607)
        cls.cloud_path = os.path.join(cls.tmp.name, "horse-cloud.obj")
        objio.write_obj(cls.cloud_path, cls.cloud)  # no faces: a point cloud
        # The same pairs for both targets, with as-is strokes, so that only the target differs.
        pairs = []
        for name, box, hint in LEGS:
            line = centre_line(cls.rest.positions, box, hint)
            half = [{"point": [0, 0, 0], "normal": [1, 0, 0]}]
            pairs.append({"name": name, "source_sketch": {"points": line}, "target_sketch": {"points": line},
                          "source_radius": 0.12, "target_radius": 0.12, "source_planes": half, "target_planes": half})
        pairs.append({"name": "body", "source_sketch": {"points": BODY}, "target_sketch": {"points": BODY},
                      "source_radius": 0.5, "target_radius": 0.5})
        cls.pairs = pairs

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def job(self, target, options):
        # both on the MVC path: a point cloud always runs it, and the mesh is compared on the same path
        return {"format": "sketch-transfer-job/2", "target": {"mesh": target},
                "sources": [{"name": "horse", "frames": os.path.join(self.data, "horse-gallop", "*.obj")}],
                "pairs": self.pairs, "keyframes": KEYS, "options": dict(options, transfer="mvc")}

    def compare(self, label, options):
        _, mesh_files = run(self, self.tmp.name, self.job(self.rest_path, options), f"mesh-{label}.json")
        report, cloud_files = run(self, self.tmp.name, self.job(self.cloud_path, options), f"cloud-{label}.json")
        self.assertEqual(report["counts"]["target_triangles"], 0)
        meshes = [objio.read_obj(p) for p in mesh_files]
        clouds = [objio.read_obj(p) for p in cloud_files]
        self.assertTrue(all(c.is_point_cloud and c.vertex_count == SAMPLES for c in clouds))
        on_mesh = [barycentric_points(m.positions, self.rest.triangles, self.where) for m in meshes]
        self.assertLess(distances(clouds[0].positions, self.cloud, self.diag)[-1], 1e-9, "frame 0 is not the rest")
        self.assertLess(distances(on_mesh[0], self.cloud, self.diag)[-1], 1e-9, "samples and barycentrics disagree")  # rounding and solver precision at frame 0
        median_bound, p95_bound = BOUNDS[label]
        for k in (1, 2):
            med, p95 = median_p95(distances(clouds[k].positions, on_mesh[k], self.diag))
            self.assertLess(med, median_bound, f"{label}, frame {KEYS[k]}: median {med:.5f}")
            self.assertLess(p95, p95_bound, f"{label}, frame {KEYS[k]}: 95th percentile {p95:.5f}")
            moved = median_p95(distances(clouds[k].positions, self.cloud, self.diag))[1]
            self.assertGreater(moved, 5 * p95_bound, f"frame {KEYS[k]} hardly moves: the bound would prove nothing")
        # the same bounds fail with a broken path
        shuffled = array("d")
        order = list(range(SAMPLES))
        random.Random(1).shuffle(order)
        for i in order:
            shuffled.extend(clouds[1].positions[3 * i:3 * i + 3])
        broken = {"points shuffled": shuffled, "cloud left at rest": self.cloud,
                  "cloud of another frame": clouds[2].positions}
        for what, positions in broken.items():
            med, p95 = median_p95(distances(positions, on_mesh[1], self.diag))
            self.assertTrue(med > median_bound or p95 > p95_bound,
                            f"{label}: {what} passes the bounds (median {med:.4f}, 95th percentile {p95:.4f})")

    def test_paper_defaults(self):
        # the paper's regions (radius and planes): the mesh and the cloud then cover the same vertices; with the
        # default split, explicit radii leave vertices that follow their neighbours over two different graphs
        # (edges, 8-NN), which test_with_smoothing covers
        self.compare("defaults", {"regions": "radius"})

    def test_with_smoothing(self):
        self.compare("smoothing", {"eq52": False})  # the default smoothing (normalized weights) is active


class CyberwareExample(unittest.TestCase):
    def test_example_runs_and_the_legs_move(self):
        data = support.skip_without_data()
        support.skip_without_core()
        example = os.path.join(support.REPO, "examples", "pointcloud", "job.json")
        with open(example) as f:
            job = json.load(f)
        base = os.path.dirname(os.path.realpath(example))
        job["target"]["mesh"] = support.prerequisites.job_path(job["target"]["mesh"], base)
        job["sources"][0]["frames"] = support.prerequisites.job_path(job["sources"][0]["frames"], base)
        job["keyframes"] = [0, 6]
        with tempfile.TemporaryDirectory() as tmp:
            report, files = run(self, tmp, job, "cyberware.json")
            texts = []
            for path in files:
                with open(path) as f:
                    texts.append(f.read())
        cloud = objio.read_obj(job["target"]["mesh"])
        self.assertTrue(cloud.is_point_cloud)
        self.assertEqual(report["counts"]["target_vertices"], 20000)
        self.assertTrue(any("used as a point cloud" in w for w in report["warnings"]))
        frames = []
        for text in texts:
            lines = text.splitlines()
            self.assertEqual(sum(1 for line in lines if line.startswith("v ")), 20000)
            self.assertFalse(any(line.startswith("f ") for line in lines), "a point-cloud frame has faces")
            frames.append(objio.parse_obj(text.encode()).positions)
        diag = support.diagonal(cloud.positions)
        self.assertLess(support.max_distance(frames[0], cloud.positions), 1e-9 * diag)
        moved = frames[1]
        # Each target leg's hoof region (lowest points of the leg box) moves like the source leg's hoof
        # turned by the pair's rotation: the directions agree.
        rest = objio.read_obj(os.path.join(data, "horse-gallop", "0001.obj")).positions
        source = objio.read_obj(os.path.join(data, "horse-gallop", "0007.obj")).positions
        agree = []
        mid = job["pairs"][0]["target_planes"][0]["point"][0]  # x of the plane between the cloud's legs
        for pair in job["pairs"][:4]:
            rot = pair["rotation"]
            # the views come from the side of the leg: from +x (view -x) for a leg on the +x side
            tgt, t_plus = pair["target_sketch"]["points"][-1], pair["target_sketch"]["view"][0] < 0
            src, s_plus = pair["source_sketch"]["points"][-1], pair["source_sketch"]["view"][0] < 0
            idx = [i for i in range(0, len(cloud.positions), 3)
                   if abs(cloud.positions[i + 1] - tgt[1]) + abs(cloud.positions[i + 2] - tgt[2]) < 0.01
                   and (cloud.positions[i] > mid) == t_plus]
            src_idx = [i for i in range(0, len(rest), 3)
                       if abs(rest[i + 1] - src[1]) + abs(rest[i + 2] - src[2]) < 0.08 and (rest[i] > 0) == s_plus]
            dt = [sum(moved[i + c] - cloud.positions[i + c] for i in idx) / len(idx) for c in range(3)]
            ds = [sum(source[i + c] - rest[i + c] for i in src_idx) / len(src_idx) for c in range(3)]
            rds = [sum(rot[3 * r + c] * ds[c] for c in range(3)) for r in range(3)]
            cos = sum(a * b for a, b in zip(dt, rds)) / (math.hypot(*dt) * math.hypot(*rds))
            agree.append((pair["name"], round(cos, 3), round(math.hypot(*dt) / diag, 3)))
        for name, cos, size in agree:
            self.assertGreater(cos, 0.8, f"{name}: the cloud's hoof moves another way than the source's ({agree})")
            self.assertGreater(size, 0.05, f"{name}: the cloud's hoof hardly moves ({agree})")


if __name__ == "__main__":
    unittest.main()
