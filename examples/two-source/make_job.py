#!/usr/bin/env python3
"""Writes job.json: two sources on one target. The horse gallop drives the camel's legs and neck;
the cat poses (9 frames, another mesh, another scale) drive its body, head and tail. The horse pairs are
those of examples/horse-camel/job.json; the cat strokes are drawn in a side view like the horse's and
projected inside. A benchmark and multi-source example: the cat's poses are not a gallop, so the
result is a camel that gallops with its legs while its body, head and tail follow the cat: in
the later cat poses they crumple (docs/limitations.md). Kept as the two-source benchmark."""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
base = json.load(open(os.path.join(HERE, "..", "horse-camel", "job.json")))
rel = os.path.relpath(os.path.join(HERE, "..", "..", "..", "shared", "data"), HERE)
side = [1, 0, 0]
cat = {  # cat-poses/0001.obj: lying, y up, head towards +z (cat units)
    "body": ([[0, 0.22, -0.38], [0, 0.25, 0.0], [0, 0.28, 0.30]], 0.25),
    "head": ([[0, 0.45, 0.50], [0, 0.42, 0.62], [0, 0.38, 0.74]], 0.15),
    "tail": ([[0, 0.07, -0.45], [0, 0.06, -0.70], [0, 0.05, -0.98]], 0.08),
}
pairs = []
for p in base["pairs"]:
    p = json.loads(json.dumps(p))
    if p["name"] in cat:
        points, radius = cat[p["name"]]
        p["source"] = "cat"
        p["source_sketch"] = {"points": points, "mode": "inside", "view": side}
        p["source_radius"] = radius
        p["name"] = "cat " + p["name"]
    else:
        p["name"] = "horse " + p["name"]
    pairs.append(p)
job = {
    "format": "sketch-transfer-job/2",
    "target": {"mesh": f"{rel}/static/camel-reference.obj"},
    "sources": [{"name": "horse", "frames": f"{rel}/horse-gallop/*.obj"},
                {"name": "cat", "frames": f"{rel}/cat-poses/*.obj", "step": 3}],
    "pairs": pairs,
    "keyframes": "all",
    "options": base["options"],
}
with open(os.path.join(HERE, "job.json"), "w") as f:
    json.dump(job, f, indent=1)
    f.write("\n")
print(f"wrote {len(pairs)} pairs to {os.path.join(HERE, 'job.json')}")
