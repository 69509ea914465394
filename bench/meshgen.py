# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark inputs: the camel at several resolutions, the horse gallop frames, the 8 and 30 sketch pairs.

Everything is generated from ../shared/data and examples/horse-camel/job.json and cached as raw
little-endian binaries (float64 positions, int32 triangles) in a cache folder outside the
repository, so that every benchmark child process loads its case in milliseconds instead of
parsing OBJ text. A cache entry is rebuilt when the file it was made from changes (size + mtime).

Subdivision is midpoint (1 -> 4) subdivision with shared edge midpoints: the surface, and so every
sketch drawn on it, stays exactly where it was; vertex count grows from V to V + E each level
(camel: 21,887 -> 87,592 -> 350,444).
"""

import json
import math
import os
import sys
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.append(os.path.join(REPO, "addon"))  # after PYTHONPATH: a snapshot of the package given there wins

from sketch_transfer import objio  # noqa: E402  (needs the path above; imports no compiled code)

JOB = os.path.join(REPO, "examples", "horse-camel", "job.json")
DEFAULT_DATA = os.path.normpath(os.path.join(REPO, "..", "shared", "data"))
DEFAULT_CACHE = os.path.join(os.environ.get("TMPDIR", "/tmp"), "sketch-transfer-bench-cache")


# ------------------------------------------------------------------------------------------------
# Raw binary files
# ------------------------------------------------------------------------------------------------

def _write(path, arr):
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        arr.tofile(f)
    os.replace(tmp, path)


def _read(path, typecode):
    out = array(typecode)
    with open(path, "rb") as f:
        out.frombytes(f.read())
    return out


def _stamp(path):
    st = os.stat(path)
    return {"file": os.path.abspath(path), "size": st.st_size, "mtime": st.st_mtime}


def _fresh(meta_path, stamp):
    try:
        with open(meta_path) as f:
            return json.load(f).get("from") == stamp
    except (OSError, ValueError):
        return False


# ------------------------------------------------------------------------------------------------
# Subdivision
# ------------------------------------------------------------------------------------------------

def subdivide(positions, triangles):
    """One level of midpoint subdivision: every triangle (a, b, c) becomes four, the midpoint of each
    edge is shared by the two triangles on it, and the orientation is kept."""
    n = len(positions) // 3
    out_pos = array("d", positions)
    midpoint = {}
    out_tri = array("i")

    def mid(a, b):
        key = (a, b) if a < b else (b, a)
        m = midpoint.get(key)
        if m is None:
            m = len(out_pos) // 3
            midpoint[key] = m
            out_pos.extend(((positions[3 * a] + positions[3 * b]) * 0.5,
                            (positions[3 * a + 1] + positions[3 * b + 1]) * 0.5,
                            (positions[3 * a + 2] + positions[3 * b + 2]) * 0.5))
        return m

    for t in range(0, len(triangles), 3):
        a, b, c = triangles[t], triangles[t + 1], triangles[t + 2]
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out_tri.extend((a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca))
    assert len(out_pos) // 3 == n + len(midpoint)
    return out_pos, out_tri


def camel_path(data):
    return os.path.join(data, "static", "camel-reference.obj")


def horse_paths(data):
    folder = os.path.join(data, "horse-gallop")
    return [os.path.join(folder, f) for f in sorted(os.listdir(folder)) if f.endswith(".obj")]


def prepare_target(level, data=DEFAULT_DATA, cache=DEFAULT_CACHE, log=print):
    """Paths {pos, tri, meta} of the camel subdivided `level` times (0 = the camel itself), cached."""
    os.makedirs(cache, exist_ok=True)
    stamp = _stamp(camel_path(data))
    base = os.path.join(cache, f"camel-L{level}")
    paths = {"pos": base + ".pos.f64", "tri": base + ".tri.i32", "meta": base + ".json"}
    if _fresh(paths["meta"], stamp) and os.path.exists(paths["pos"]) and os.path.exists(paths["tri"]):
        return paths
    if level == 0:
        mesh = objio.read_obj(camel_path(data))
        pos, tri = mesh.positions, mesh.triangles
    else:
        below = prepare_target(level - 1, data, cache, log)
        pos, tri = subdivide(_read(below["pos"], "d"), _read(below["tri"], "i"))
        log(f"  generated camel level {level}: {len(pos) // 3} vertices, {len(tri) // 3} triangles")
    _write(paths["pos"], pos)
    _write(paths["tri"], tri)
    with open(paths["meta"], "w") as f:
        json.dump({"from": stamp, "level": level, "vertices": len(pos) // 3, "triangles": len(tri) // 3}, f)
    return paths


def prepare_source(data=DEFAULT_DATA, cache=DEFAULT_CACHE):
    """Paths {pos (all frames, frame-major), tri, meta} of the horse gallop, cached."""
    os.makedirs(cache, exist_ok=True)
    frames = horse_paths(data)
    stamp = [_stamp(p) for p in frames]
    base = os.path.join(cache, "horse-gallop")
    paths = {"pos": base + ".pos.f64", "tri": base + ".tri.i32", "meta": base + ".json"}
    if _fresh(paths["meta"], stamp) and os.path.exists(paths["pos"]) and os.path.exists(paths["tri"]):
        return paths
    allpos = array("d")
    tri = None
    count = None
    for p in frames:
        m = objio.read_obj(p)
        if tri is None:
            tri, count = m.triangles, m.vertex_count
        elif m.vertex_count != count:
            raise SystemExit(f"{p}: {m.vertex_count} vertices, the first frame has {count}")
        allpos.extend(m.positions)
    _write(paths["pos"], allpos)
    _write(paths["tri"], tri)
    with open(paths["meta"], "w") as f:
        json.dump({"from": stamp, "frames": len(frames), "vertices": count, "triangles": len(tri) // 3}, f)
    return paths


def load_target(paths):
    return _read(paths["pos"], "d"), _read(paths["tri"], "i")


def load_source(paths):
    """(rest positions, [positions of frame f for every frame], triangles)."""
    with open(paths["meta"]) as f:
        meta = json.load(f)
    allpos = _read(paths["pos"], "d")
    stride = 3 * meta["vertices"]
    frames = [allpos[f * stride:(f + 1) * stride] for f in range(meta["frames"])]
    return frames[0], frames, _read(paths["tri"], "i")


# ------------------------------------------------------------------------------------------------
# Sketch pairs
# ------------------------------------------------------------------------------------------------

def job_pairs_and_options(job_path=JOB):
    """The raw pair dicts (as written in the job) and options of examples/horse-camel/job.json."""
    with open(job_path) as f:
        job = json.load(f)
    pairs = []
    for p in job["pairs"]:
        q = {k: v for k, v in p.items() if k != "source"}
        pairs.append(q)
    return pairs, dict(job.get("options", {}))


def _polyline_at(points, ts):
    """Points at normalized arc-length parameters ts in [0, 1] along a polyline (linear)."""
    seg = [math.dist(points[i], points[i + 1]) for i in range(len(points) - 1)]
    total = sum(seg)
    out = []
    for t in ts:
        target = t * total
        acc = 0.0
        for i, s in enumerate(seg):
            if acc + s >= target or i == len(seg) - 1:
                u = 0.0 if s == 0 else min(max((target - acc) / s, 0.0), 1.0)
                a, b = points[i], points[i + 1]
                out.append([round(a[c] + u * (b[c] - a[c]), 6) for c in range(3)])
                break
            acc += s
    return out


def _segment(pair, a, b, name, radii, samples=5):
    ts = [a + (b - a) * i / (samples - 1) for i in range(samples)]
    out = {"name": name, "source_radius": radii[0], "target_radius": radii[1]}
    for side in ("source_sketch", "target_sketch"):
        sk = dict(pair[side])
        sk["points"] = _polyline_at(sk["points"], ts)
        out[side] = sk
    return out


# Overlapping pieces of each centre line, in normalized arc length: an animator refining a part
# with several shorter strokes. 4 legs x 3 + body 3 + neck 2 + head 2 + tail 3 = 22 extra pairs.
SEGMENTS = {
    "leg": [(0.0, 0.45), (0.3, 0.75), (0.55, 1.0)],
    "body": [(0.0, 0.5), (0.25, 0.75), (0.5, 1.0)],
    "neck": [(0.0, 0.6), (0.4, 1.0)],
    "head": [(0.0, 0.6), (0.4, 1.0)],
    "tail": [(0.0, 0.45), (0.3, 0.75), (0.55, 1.0)],
}


def pairs_30(pairs8, radii8):
    """The 8 whole-part pairs plus 22 overlapping segments of them: 30 pairs (the paper's cart, Fig. 13,
    used 30 sketch pairs on a 24,034-vertex target).

    A segment keeps its parent's ROI radii (radii8[k] = (source, target), as the core chose them for
    the whole stroke): the automatic radius of a short stroke through a thick part (body, neck) is
    smaller than the distance from the centre line to the surface, and its ROI would be empty.
    """
    out = [dict(p) for p in pairs8]
    for p, radii in zip(pairs8, radii8):
        kind = "leg" if "leg" in p["name"] else p["name"]
        for i, (a, b) in enumerate(SEGMENTS[kind]):
            out.append(_segment(p, a, b, f"{p['name']}-{i + 1}", radii))
    if len(out) != 30:
        raise AssertionError(f"expected 30 pairs, made {len(out)}")
    return out


def parent_radii(pairs8, options, data=DEFAULT_DATA, cache=DEFAULT_CACHE):
    """(source radius, target radius) the core picks for each of the 8 pairs on the camel, from one
    bind without smoothing; cached with the stamps of the job file, the camel and the module (run.py
    sets SKETCH_TRANSFER_BENCH_MODULE to its SHA-256). The radii do not depend on the target's
    resolution: they follow the sketch lengths."""
    from sketch_transfer import engine  # the compiled core: only needed here
    stamp = [_stamp(JOB), _stamp(camel_path(data)), os.environ.get("SKETCH_TRANSFER_BENCH_MODULE", "")]
    path = os.path.join(cache, "radii8.json")
    try:
        with open(path) as f:
            saved = json.load(f)
        if saved.get("from") == stamp:
            return [tuple(r) for r in saved["radii"]]
    except (OSError, ValueError):
        pass
    target = load_target(prepare_target(0, data, cache))
    rest, _, tri = load_source(prepare_source(data, cache))
    opts = dict(options, solver="none")
    binding = engine.bind(engine.Mesh(*target), [engine.Mesh(rest, tri)], pairs8, opts)
    radii = [(binding.pair_info(k)["source_radius"], binding.pair_info(k)["target_radius"])
             for k in range(len(pairs8))]
    binding.close()
    os.makedirs(cache, exist_ok=True)
    with open(path, "w") as f:
        json.dump({"from": stamp, "radii": radii}, f)
    return radii


def pairs_for(count, job_path=JOB, data=DEFAULT_DATA, cache=DEFAULT_CACHE):
    """(raw pair dicts, options of the job) for the 8-pair or the 30-pair set."""
    pairs8, options = job_pairs_and_options(job_path)
    if count == 8:
        return pairs8, options
    if count == 30:
        return pairs_30(pairs8, parent_radii(pairs8, options, data, cache)), options
    raise ValueError(f"pair sets are 8 or 30, got {count}")


if __name__ == "__main__":
    # python3 bench/meshgen.py [LEVELS...]: builds the cache and prints what it holds.
    levels = [int(a) for a in sys.argv[1:]] or [0, 1]
    for lv in levels:
        p = prepare_target(lv)
        with open(p["meta"]) as f:
            meta = json.load(f)
        print(f"camel level {lv}: {meta['vertices']} vertices, {meta['triangles']} triangles")
    s = prepare_source()
    with open(s["meta"]) as f:
        meta = json.load(f)
    print(f"horse gallop: {meta['frames']} frames of {meta['vertices']} vertices")
    print(len(pairs_for(30)[0]), "pairs")
