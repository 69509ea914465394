# SPDX-License-Identifier: GPL-3.0-or-later
"""The cases of bench/quality.py: each a job (the dict a job file holds) built from ../shared/data at run time, and,
where one exists, a ground truth or a reference output.

Derived meshes (the voxel remesh of the horse, its similar copy) are written into a cache folder outside the tracked
files: $SAT_QUALITY_CACHE, default build/quality/ of the repository (ignored by git). Nothing derived from the data
is ever committed.

    remeshed_horse(cache)   horse gallop -> its own voxel remesh (about 9.4k vertices, every vertex on the rest
                            surface), ground truth by carrying each vertex's barycentric coordinates on its rest
                            triangle through the 24 frames
    remeshed_horse_auto     the same with strokes only (no radii, no planes)
    similar_horse(cache)    the same job with the target and its strokes under a similarity (scale 1.7, 30 degrees
                            about y, shifted; the pair rotation given); reference: the similar image of the first
    horse_camel(...)        examples/horse-camel as it is, and without its planes and with automatic radii
    cat_lion, horse_cyberware   examples/cat-lion and examples/horse-cyberware (strokes only)
    cat_lion_neck           cat-lion with the neck's target radius given (the bind fails without it on the radius path)
    two_source, horse_2d, pointcloud   the examples of those names
"""

import hashlib
import json
import math
import os
import subprocess
import sys
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(REPO, "addon"))
from sketch_transfer import objio  # noqa: E402
from sketch_transfer.tests import prerequisites  # noqa: E402

import quality_metrics as qm  # noqa: E402

REMESH_VERTICES = 9400
SIMILARITY = {"scale": 1.7, "axis": (0.0, 1.0, 0.0), "degrees": 30.0, "shift": (0.8, -0.3, 2.5)}


def shared_data():
    """The shared data folder, or None: the tests' lookup ($SKETCH_TRANSFER_DATA, $SAT_SHARED_DATA, then
    ../shared/data beside the repository; sketch_transfer/tests/prerequisites.py)."""
    return prerequisites.folder()


def default_cache():
    return os.path.abspath(os.environ.get("SAT_QUALITY_CACHE") or os.path.join(REPO, "build", "quality"))


class Case:
    """One case: `job` is a job-file dict with absolute paths; `truth(keyframes)` (or None) gives the ground-truth
    target positions per key frame; `reference` = (case name, scale, rotation 9, shift) when the output must be
    the similar image of another case's output under the same options."""

    def __init__(self, name, job, description, truth=None, reference=None, diagonal=None):
        self.name = name
        self.job = job
        self.description = description
        self.truth = truth
        self.reference = reference
        self.diagonal = diagonal  # the length the percentages refer to; None: the target's bounding-box diagonal


def _rotation(axis, degrees):
    n = math.sqrt(sum(a * a for a in axis))
    x, y, z = (a / n for a in axis)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    C = 1.0 - c
    return (c + x * x * C, x * y * C - z * s, x * z * C + y * s,
            y * x * C + z * s, c + y * y * C, y * z * C - x * s,
            z * x * C - y * s, z * y * C + x * s, c + z * z * C)


def write_obj(path, positions, triangles):
    """An OBJ with every coordinate in repr (round-trips exactly); written aside and renamed."""
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        f.write("# derived from ../shared/data by bench/quality_cases.py; do not commit\n")
        for i in range(0, len(positions), 3):
            f.write(f"v {positions[i]!r} {positions[i + 1]!r} {positions[i + 2]!r}\n")
        for i in range(0, len(triangles), 3):
            f.write(f"f {triangles[i] + 1} {triangles[i + 1] + 1} {triangles[i + 2] + 1}\n")
    os.replace(tmp, path)


def _example(name):
    with open(os.path.join(REPO, "examples", name, "job.json"), encoding="utf-8") as f:
        job = json.load(f)
    base = os.path.join(REPO, "examples", name)
    return _absolute(job, base)


def _absolute(job, base):
    """The job with its input paths made absolute (so that it can be parsed from anywhere)."""
    job = json.loads(json.dumps(job))
    job["target"]["mesh"] = os.path.normpath(os.path.join(base, job["target"]["mesh"]))
    for s in job["sources"]:
        for key in ("frames", "contours"):
            if isinstance(s.get(key), str):
                s[key] = os.path.normpath(os.path.join(base, s[key]))
    return job


def _horse_pairs():
    """The horse's strokes, radii and planes of examples/horse-camel, as source AND target of a self-transfer."""
    pairs = []
    for p in _example("horse-camel")["pairs"]:
        q = {"name": p["name"], "source": p["source"], "source_sketch": p["source_sketch"],
             "target_sketch": json.loads(json.dumps(p["source_sketch"]))}
        for side in ("source", "target"):
            if "source_radius" in p:
                q[f"{side}_radius"] = p["source_radius"]
            if p.get("source_planes"):
                q[f"{side}_planes"] = json.loads(json.dumps(p["source_planes"]))
        pairs.append(q)
    return pairs


def _remesh_data(cache, data):
    """The voxel remesh of horse-gallop/0001.obj: {"triangles", "source_triangle", "barycentric", ...}, cached by
    the hash of the rest OBJ, the script and the vertex count."""
    rest_path = os.path.join(data, "horse-gallop", "0001.obj")
    script = os.path.join(HERE, "quality_remesh_blender.py")
    h = hashlib.sha256()
    for path in (rest_path, script):
        with open(path, "rb") as f:
            h.update(f.read())
    h.update(str(REMESH_VERTICES).encode())
    key = h.hexdigest()[:16]
    out = os.path.join(cache, f"horse-remesh-{key}.json")
    if not os.path.exists(out):
        os.makedirs(cache, exist_ok=True)
        blender = os.environ.get("BLENDER", "blender")
        cmd = [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script, "--",
               rest_path, out + ".partial", str(REMESH_VERTICES)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0 or not os.path.exists(out + ".partial"):
            raise RuntimeError(f"the voxel remesh in Blender failed (exit {run.returncode}): "
                               f"{(run.stderr or run.stdout).strip()[-400:]}")
        os.replace(out + ".partial", out)
    with open(out, encoding="utf-8") as f:
        return json.load(f)


class Remesh:
    """The remeshed horse: rest positions (double, on the rest surface by construction), triangles, and the
    barycentric carry of each vertex on the horse's triangles."""

    def __init__(self, cache, data=None):
        data = data or shared_data()
        if data is None:
            raise RuntimeError("shared data not found: ../shared/data (or set SKETCH_TRANSFER_DATA)")
        self.data = data
        d = _remesh_data(cache, data)
        self.rest_mesh = objio.read_obj(os.path.join(data, "horse-gallop", "0001.obj"))
        self.triangles = array("i", d["triangles"])
        self.source_triangle = array("i", d["source_triangle"])
        self.barycentric = array("d", d["barycentric"])
        self.voxel_size = d["voxel_size"]
        self.positions = qm.barycentric_carry(self.rest_mesh.positions, self.rest_mesh.triangles,
                                              self.source_triangle, self.barycentric)
        self.path = os.path.join(cache, f"horse-remesh-{len(self.positions) // 3}.obj")
        if not os.path.exists(self.path) or _stale(self.path, self.positions):
            write_obj(self.path, self.positions, self.triangles)

    def truth(self, frame_positions):
        return qm.barycentric_carry(frame_positions, self.rest_mesh.triangles, self.source_triangle,
                                    self.barycentric)


def _stale(path, positions):
    """True unless the OBJ at path holds exactly these positions (cheap check: count and first vertex)."""
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                first = [float(t) for t in line.split()[1:4]]
                break
        else:
            return True
    return first != list(positions[:3]) or objio.count_vertices(path) != len(positions) // 3


def _gallop_truth(remesh, job):
    frames_glob = job["sources"][0]["frames"]
    folder = os.path.dirname(frames_glob)

    def truth(keyframes):
        out = []
        for k in keyframes:
            m = objio.read_obj(os.path.join(folder, f"{k + 1:04d}.obj"))
            out.append(remesh.truth(m.positions))
        return out
    return truth


def remeshed_horse(cache=None):
    """Horse gallop -> its own voxel remesh through the horse's strokes of examples/horse-camel (source and target
    strokes the same; radii and leg planes the same). Ground truth: the barycentric carry. No options: the core's
    defaults (option sets override them)."""
    cache = cache or default_cache()
    remesh = Remesh(cache)
    data = remesh.data
    job = {"format": "sketch-transfer-job/2", "target": {"mesh": remesh.path},
           "sources": [{"name": "horse", "frames": os.path.join(data, "horse-gallop", "*.obj")}],
           "pairs": _horse_pairs(), "keyframes": "all"}
    case = Case("remesh", job, f"horse gallop -> its voxel remesh ({len(remesh.positions) // 3} vertices, voxel "
                               f"{remesh.voxel_size:.4f}), the same strokes on both", truth=_gallop_truth(remesh, job))
    case.remesh = remesh
    return case


def remeshed_horse_auto(cache=None, base=None):
    """The remesh case with strokes only: no radii, no planes (what #13's "with the defaults, no per-job tuning"
    asks of the self-transfer once regions need no radius)."""
    base = base or remeshed_horse(cache)
    job = json.loads(json.dumps(base.job))
    for p in job["pairs"]:
        for key in ("source_radius", "target_radius", "source_planes", "target_planes"):
            p.pop(key, None)
    case = Case("remesh-auto", job, "the remesh case with strokes only (no radii, no planes)", truth=base.truth)
    case.remesh = base.remesh
    return case


def _similar_point(p, s, r, t):
    x, y, z = p
    return [s * (r[0] * x + r[1] * y + r[2] * z) + t[0], s * (r[3] * x + r[4] * y + r[5] * z) + t[1],
            s * (r[6] * x + r[7] * y + r[8] * z) + t[2]]


def _rotate(v, r):
    x, y, z = v
    return [r[0] * x + r[1] * y + r[2] * z, r[3] * x + r[4] * y + r[5] * z, r[6] * x + r[7] * y + r[8] * z]


def similar_horse(cache=None, base=None):
    """The remeshed self-transfer with the target and its strokes under a similarity (SIMILARITY): target strokes,
    view directions, radii and planes transformed, the pair rotation given. Reference: the similar image of the
    remesh case's output under the same options (and the similar image of its ground truth)."""
    cache = cache or default_cache()
    base = base or remeshed_horse(cache)
    s, t = SIMILARITY["scale"], SIMILARITY["shift"]
    r = _rotation(SIMILARITY["axis"], SIMILARITY["degrees"])
    remesh = base.remesh
    positions = qm.similar(remesh.positions, s, r, t)
    path = os.path.join(cache, f"horse-remesh-{len(positions) // 3}-similar.obj")
    if not os.path.exists(path) or _stale(path, positions):
        write_obj(path, positions, remesh.triangles)
    job = json.loads(json.dumps(base.job))
    job["target"]["mesh"] = path
    for p in job["pairs"]:
        ts = p["target_sketch"]
        ts["points"] = [_similar_point(q, s, r, t) for q in ts["points"]]
        if ts.get("view"):
            ts["view"] = _rotate(ts["view"], r)
        if "target_radius" in p:
            p["target_radius"] = s * p["target_radius"]
        if p.get("target_planes"):
            p["target_planes"] = [{"point": _similar_point(q["point"], s, r, t), "normal": _rotate(q["normal"], r)}
                                  for q in p["target_planes"]]
        p["rotation"] = list(r)
    base_truth = base.truth

    def truth(keyframes):
        return [qm.similar(g, s, r, t) for g in base_truth(keyframes)]
    # percentages of s x the remesh's diagonal: the bounding box of a rotated mesh is not the rotated box
    return Case("similar", job, f"the remesh case under a similarity (scale {s}, {SIMILARITY['degrees']:g} deg "
                                "about y, shifted; pair rotation given)", truth=truth, reference=("remesh", s, r, t),
                diagonal=s * qm.diagonal(remesh.positions))


def horse_camel(cache=None):
    return Case("horse-camel", _example("horse-camel"), "examples/horse-camel as it is (hand-placed radii and planes)")


def horse_camel_auto(cache=None):
    job = _example("horse-camel")
    for p in job["pairs"]:
        for key in ("source_radius", "target_radius", "source_planes", "target_planes"):
            p.pop(key, None)
    return Case("horse-camel-auto", job, "examples/horse-camel without planes, radii automatic")


def two_source(cache=None):
    return Case("two-source", _example("two-source"), "examples/two-source: horse legs and neck, cat body, head, tail")


def horse_2d(cache=None):
    job = _example("horse-2d")
    data = os.path.normpath(os.path.join(os.path.dirname(job["target"]["mesh"])))

    def truth(keyframes):
        # contour frame k was rendered from horse-gallop frame k + 1 (the 24 distinct frames); the target is the
        # gallop's rest, so the 3D gallop itself is the answer
        return [objio.read_obj(os.path.join(data, f"{k % 24 + 1:04d}.obj")).positions for k in keyframes]
    return Case("horse-2d", job, "examples/horse-2d: side-view silhouettes drive the horse (truth: the 3D gallop)",
                truth=truth)


def pointcloud(cache=None):
    return Case("pointcloud", _example("pointcloud"), "examples/pointcloud: the gallop drives the 20k-point scan")


def _optional_example(name, description):
    def build(cache=None):
        if not os.path.exists(os.path.join(REPO, "examples", name, "job.json")):
            return None
        return Case(name, _example(name), description)
    return build


cat_lion = _optional_example("cat-lion", "examples/cat-lion: cat poses -> lion, strokes only, automatic radii")
NECK_RADIUS = 0.05  # the lion's neck: its stroke lies 0.032 from the nearest vertex, beyond the automatic 0.031


def cat_lion_neck(cache=None):
    """examples/cat-lion with the one change that lets it bind with radius regions: the neck's target radius given
    (NECK_RADIUS), as a user fixes the failed bind; everything else automatic."""
    case = cat_lion(cache)
    if case is None:
        return None
    for p in case.job["pairs"]:
        if p["name"] == "neck":
            p["target_radius"] = NECK_RADIUS
    case.name = "cat-lion-neck"
    case.description = f"examples/cat-lion with the neck's target radius {NECK_RADIUS} (binds with radius regions)"
    return case
horse_cyberware = _optional_example("horse-cyberware",
                                    "examples/horse-cyberware: gallop -> Cyberware scan (48k), strokes only")

# name -> builder, in the order the report lists them
CASES = {
    "remesh": remeshed_horse,
    "similar": similar_horse,
    "remesh-auto": remeshed_horse_auto,
    "horse-camel": horse_camel,
    "horse-camel-auto": horse_camel_auto,
    "cat-lion": cat_lion,
    "cat-lion-neck": cat_lion_neck,
    "horse-cyberware": horse_cyberware,
    "two-source": two_source,
    "horse-2d": horse_2d,
    "pointcloud": pointcloud,
}
