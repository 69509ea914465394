# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes examples/creature/: the demo's walking creature driving its cart beast, as a job folder that
runs from the repository alone (no ../shared/data).

    blender -b --factory-startup --python examples/creature/make_job.py [-- --out examples/creature]

Everything comes from demo/build_scene.py (the scene `make demo` builds, at its "small" size): the
walker rigged in code is evaluated at every frame and written as walker/NNNN.obj (world space), the
beast's rest shape as beast.obj, and the walker's stroke pairs (legs, neck and head, tail) exactly as
the add-on hands them to the engine at bind time (bridge.prepare_bind) into job.json. The demo's
other sources (the snake, the 2D wheel) are left out: the command-line example shows one 3D source.
The files are the project's own, generated, and small enough to commit; rerunning this script
rewrites them. The committed ones were made with Blender 3.4.1, which gives the same bytes again;
blender_tests/test_creature_example.py runs this script and checks that (in 4.3 and 5.2: the same
job to 1e-4, the rig evaluating slightly differently). The job's options are the add-on's as the demo
binds them (demo/build_scene.py DEMO_OPTIONS): after a change to the demo or to the add-on's options,
rerun this script.
"""

import json
import os
import re
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "addon"))
sys.path.insert(0, os.path.join(ROOT, "demo"))

import build_scene as B  # noqa: E402
import sketch_transfer  # noqa: E402
from sketch_transfer import bridge, objio  # noqa: E402
from sketch_transfer.bridge.meshdata import _depsgraph, evaluated_world  # noqa: E402

DIGITS = 6  # coordinates are written rounded: small files, and well below the mesh's feature size


def _args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    out = HERE
    if "--out" in argv:
        out = os.path.abspath(argv[argv.index("--out") + 1])
    return out


def _round(values):
    return [round(float(v), DIGITS) + 0.0 for v in values]


def _points(flat):
    return [_round(flat[i:i + 3]) for i in range(0, len(flat), 3)]


def _write_obj(path, positions, triangles, comment):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    lines = ["# " + comment]
    lines += ["v %r %r %r" % tuple(p) for p in _points(positions)]
    lines += ["f %d %d %d" % (triangles[i] + 1, triangles[i + 1] + 1, triangles[i + 2] + 1)
              for i in range(0, len(triangles), 3)]
    with open(path, "w", newline="\n") as f:
        f.write("\n".join(lines) + "\n")


def _sketch(d):
    out = {"points": _points(d["points"]), "mode": d["mode"]}
    if d.get("view") is not None:
        out["view"] = _round(d["view"])
    return out


def _pair(d, source_name):
    out = {"name": d["name"], "source": source_name,
           "source_sketch": _sketch(d["source_sketch"]), "target_sketch": _sketch(d["target_sketch"])}
    for which in ("source_radius", "target_radius"):
        if d.get(which) is not None:
            out[which] = round(d[which], DIGITS)
    for which in ("source_planes", "target_planes"):
        if d.get(which):
            out[which] = [{"point": _round(p["point"]), "normal": _round(p["normal"])} for p in d[which]]
    if d.get("weight", 1.0) != 1.0:
        out["weight"] = d["weight"]
    if d.get("scale") != "auto":
        out["scale"] = round(d["scale"], DIGITS)
    rotation = _round(d["rotation"])
    if rotation != [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]:
        out["rotation"] = rotation
    if d.get("keys"):
        out["keys"] = [{"at": round(k["at"], DIGITS), "weight": round(k["weight"], DIGITS),
                        "scale": round(k["scale"], DIGITS)} for k in d["keys"]]
    return out


def main():
    out_dir = _args()
    demo = B.build("small")
    sketch_transfer.register()
    B.setup_transfer(demo)
    scene = demo.scene
    settings = scene.sketch_transfer
    # keep the walker's pairs only
    for k in reversed(range(len(settings.pairs))):
        if settings.pairs[k].source != demo.walker:
            settings.pairs.remove(k)
    inputs = bridge.prepare_bind(scene)
    assert inputs.source_names == [demo.walker.name], inputs.source_names
    frames = range(scene.frame_start, scene.frame_end + 1)

    walker_dir = os.path.join(out_dir, "walker")
    if os.path.isdir(walker_dir):
        for name in os.listdir(walker_dir):
            if name.endswith(".obj"):
                os.remove(os.path.join(walker_dir, name))
    rest_tris = inputs.sources[0].triangles
    for f in frames:
        scene.frame_set(f)
        positions, _ = evaluated_world(demo.walker, _depsgraph())
        _write_obj(os.path.join(walker_dir, "%04d.obj" % f), positions, rest_tris,
                   "the demo's walker (demo/build_scene.py, small), frame %d, world space" % f)
    _write_obj(os.path.join(out_dir, "beast.obj"), inputs.target.positions, inputs.target.triangles,
               "the demo's cart beast (demo/build_scene.py, small) at rest, world space")

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        return round(v, DIGITS) if isinstance(v, float) else v

    options = {k: clean(v) for k, v in inputs.options.items() if k != "threads"}  # the add-on's, as bound
    job = {
        "format": "sketch-transfer-job/2",
        "name": "creature: the demo's walker drives the cart beast",
        "comment": ["Generated by examples/creature/make_job.py from demo/build_scene.py; "
                    "needs nothing outside the repository."],
        "target": {"mesh": "beast.obj"},
        "sources": [{"name": "walker", "frames": "walker/*.obj"}],
        "pairs": [_pair(d, "walker") for d in inputs.pairs],
        "keyframes": "all",
        "options": options,
    }
    text = json.dumps(job, indent=1)
    # one line per point: [x, y, z]
    text = re.sub(r"\[\s+(-?[0-9.e+-]+),\s+(-?[0-9.e+-]+),\s+(-?[0-9.e+-]+)\s+\]", r"[\1, \2, \3]", text)
    with open(os.path.join(out_dir, "job.json"), "w", newline="\n") as f:
        f.write(text + "\n")
    print("make_job: wrote %s: %d frames of %d walker vertices, beast %d vertices, %d pairs"
          % (out_dir, len(frames), len(inputs.sources[0].positions) // 3, len(inputs.target.positions) // 3,
             len(inputs.pairs)))


main()
