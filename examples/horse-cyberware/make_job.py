#!/usr/bin/env python3
"""Writes job.json: the horse gallop drives the Cyberware horse scan (static/cyberware-horse.obj, 48,485 vertices)
through 7 strokes (4 legs, body, neck, head; the scan has no tail) and nothing else: no radii (automatic), no
separating planes, no options. The case of issue #14 ("strokes alone are enough"), where automatic radii leave the
flanks, the top of the neck and the poll uncovered.

The scan has other axes and another scale: z is up, y runs from the tail (-y) to the head (+y), x is to its right,
and it is about 0.18 long against the gallop's 2.1. Every pair carries the rotation that turns the source's axes
into the scan's (up y -> z, forward z -> y, hence x -> -x), as in examples/pointcloud; the scale is automatic.
The source strokes are the horse's of examples/horse-camel. The target strokes of the legs and the body are those
of examples/pointcloud (its point cloud samples this very scan, in the same frame). The neck and the head are drawn
here in the side view, read off the scan's vertices on a 0.01 grid, and projected `inside` along x like the rest.
Usage: python3 make_job.py [DATA_DIR]      (job.json is committed; run this only to change the strokes)
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")
MID = 0.0155  # x of the scan's plane of symmetry (it is not centred on x = 0), as in examples/pointcloud
# (y, z) in the side view: withers to the throat, and poll to muzzle
DRAWN = {
    "neck": [(0.025, 0.020), (0.042, 0.035), (0.057, 0.052)],
    "head": [(0.060, 0.058), (0.072, 0.052), (0.085, 0.043)],
}


def load(name):
    with open(os.path.join(HERE, "..", name, "job.json"), encoding="utf-8") as f:
        return json.load(f)


def main():
    horse = {p["name"]: p for p in load("horse-camel")["pairs"]}
    cloud = {p["name"]: p for p in load("pointcloud")["pairs"]}
    rotation = cloud["body"]["rotation"]
    rel = os.path.relpath(DATA, HERE).replace(os.sep, "/")
    pairs = []
    for name in ("front-left-leg", "front-right-leg", "hind-left-leg", "hind-right-leg", "body", "neck", "head"):
        if name in DRAWN:
            target = {"points": [[MID, y, z] for y, z in DRAWN[name]], "mode": "inside", "view": [1, 0, 0]}
        else:
            target = cloud[name]["target_sketch"]
        pairs.append({"name": name, "source": "horse", "source_sketch": horse[name]["source_sketch"],
                      "target_sketch": target, "rotation": rotation})
    job = {
        "format": "sketch-transfer-job/2",
        "name": "horse gallop -> Cyberware horse scan, strokes only",
        "target": {"mesh": f"{rel}/static/cyberware-horse.obj"},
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
