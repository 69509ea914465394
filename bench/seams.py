#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Seam measure of the horse gallop -> camel transfer (examples/horse-camel/job.json) under option sets.

  PYTHONPATH=addon python3 bench/seams.py '{"name": {options...}, ...}' [--save DIR]

For each option set: bind, evaluate horse frames 5, 9 and 13, and print the bind time, the mean time of
a frame and the seam measure (addon/sketch_transfer/metrics.py): the worst, 99th-percentile and mean
relative edge-length change along the ROI boundaries over those frames. --save writes the frames as
DIR/NAME/fK.obj for rendering (scripts/render_objs.py).
"""
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))
from sketch_transfer import engine, metrics, objio  # noqa: E402

DATA = os.path.join(HERE, "..", "..", "shared", "data")


def main(argv):
    variants = json.loads(argv[1]) if len(argv) > 1 else {"default": {}}
    save = argv[argv.index("--save") + 1] if "--save" in argv else None
    with open(os.path.join(HERE, "..", "examples", "horse-camel", "job.json"), encoding="utf-8") as f:
        job = json.load(f)
    target = objio.read_obj(os.path.join(DATA, "static", "camel-reference.obj"))
    frames = [objio.read_obj(os.path.join(DATA, "horse-gallop", f"{i:04d}.obj")) for i in (1, 5, 9, 13)]
    pairs = [dict(p, source=0) for p in job["pairs"]]
    tmesh = engine.Mesh(target.positions, target.triangles)
    smesh = engine.Mesh(frames[0].positions, frames[0].triangles)
    for name, options in variants.items():
        t0 = time.perf_counter()
        binding = engine.bind(tmesh, [smesh], pairs, dict(job.get("options", {}), **options))
        bind = time.perf_counter() - t0
        t0 = time.perf_counter()
        outs = [binding.frame([f.positions]) for f in frames[1:]]
        frame = (time.perf_counter() - t0) / len(outs)
        masks = [binding.roi(k, 1) for k in range(len(pairs))]
        seam = metrics.seam_measure(target.positions, outs, target.triangles, masks)["worst"]
        print(f"{name:24s} bind {bind:6.2f} s  frame {1000 * frame:7.1f} ms  "
              f"seam max {seam['max']:.3f}  p99 {seam['p99']:.3f}  mean {seam['mean']:.4f}", flush=True)
        if save:
            os.makedirs(os.path.join(save, name), exist_ok=True)
            for k, out in enumerate(outs):
                objio.write_obj(os.path.join(save, name, f"f{k}.obj"), out, target)


if __name__ == "__main__":
    main(sys.argv)
