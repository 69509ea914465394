# SPDX-License-Identifier: GPL-3.0-or-later
"""Accuracy and speed of the far-field compression (option far_field) on horse gallop -> camel.

  PYTHONPATH=addon python3 bench/farfield.py [--thetas 0 0.1 0.25 0.5] [--solvers none cholmod] [--frames 6]

For each solver, binds examples/horse-camel/job.json once per far_field value and evaluates the same
key frames (spread over the gallop). far_field 0 (the exact weights) is the reference: every other
value is reported as the distance of each output vertex from the reference output, relative to the
target's bounding-box diagonal (max, 99th percentile, median over all vertices of all frames), with
the weight counts, the weights stage, the bind and the median per-frame engine time. Prints a
Markdown table (docs/benchmarks.md quotes it).
"""
import argparse
import math
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "addon"))

from sketch_transfer import engine, jobfile  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--thetas", type=float, nargs="+", default=[0.0, 0.1, 0.25, 0.5])
    ap.add_argument("--solvers", nargs="+", default=["none", "cholmod"])
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--job", default=os.path.join(REPO, "examples", "horse-camel", "job.json"))
    args = ap.parse_args()
    thetas = [0.0] + [t for t in args.thetas if t != 0.0]

    job = jobfile.load_job(args.job)
    loaded = jobfile.load_meshes(job)
    target = engine.Mesh(loaded.target.positions, loaded.target.triangles)
    sources = [engine.Mesh(loaded.rest(s).positions, loaded.rest(s).triangles) for s in range(len(job.sources))]
    diag = target.diagonal()
    keys = list(job.keyframes)
    frames = [keys[(i * len(keys)) // args.frames] for i in range(args.frames)]
    print(f"far field: {os.path.relpath(args.job, REPO)}, target {target.vertex_count} vertices, "
          f"{len(job.pairs)} pairs, key frames {frames}, diagonal {diag:.4f}")
    print()
    print("| solver | far_field | weights (single) | far terms | weights stage s | bind s | frame ms "
          "| max / diag | p99 / diag | median / diag |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for solver in args.solvers:
        reference = None
        for theta in thetas:
            options = dict(job.options, far_field=theta, solver=solver)
            binding = engine.bind(target, sources, job.pairs, options, None, names=job.pair_names)
            try:
                info = binding.info()
                outs = [binding.frame([loaded.source_frames[s][f].positions for s in range(len(job.sources))])
                        for f in frames]
                frame_ms = 1e3 * statistics.median(binding.frame_seconds)
                bind_s = binding.bind_seconds
            finally:
                binding.close()
            row = (f"| {solver} | {theta:g} | {info['weight_nonzeros'] / 1e6:.2f} M | "
                   f"{info['weight_far_entries'] / 1e6:.2f} M | {info['seconds']['weights']:.2f} | {bind_s:.2f} | "
                   f"{frame_ms:.1f} |")
            if reference is None:
                reference = outs
                row += " reference | | |"
            else:
                d = sorted(math.dist(a[i:i + 3], r[i:i + 3]) / diag
                           for a, r in zip(outs, reference) for i in range(0, len(a), 3))
                row += f" {d[-1]:.1e} | {d[int(0.99 * (len(d) - 1))]:.1e} | {d[len(d) // 2]:.1e} |"
            print(row, flush=True)


if __name__ == "__main__":
    main()
