#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Side-by-side pictures of docs/quality.md: the source frame, then the output of each option set at that frame.

  PYTHONPATH=addon python3 bench/quality_pictures.py OUT_DIR CASE:FRAME ... [--sets NAME ...] [--options JSON]
                                                    [--width W] [--red F] [--saved NAME=DIR ...] [--right]
                                                    [--suffix S]

Writes OUT_DIR/quality-CASE[S].png for each CASE:FRAME (FRAME a key frame of the case). Where the case has a ground
truth, the output panels are coloured by the error of each vertex (grey 0 to red at F of the diagonal or more,
default 0.02 = 2 %). --saved adds a panel from DIR/CASE/*/frame_NNNN.obj as `bench/quality.py --save DIR` wrote it
(another build's output, e.g. the commit before a change), after the option sets' panels; --sets none leaves those
out. --right looks at the right side (-x) instead of the left.
Rendered by bench/quality_render_blender.py in Blender (Workbench, side view, each panel scaled to the same height).
"""
import argparse
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import quality  # noqa: E402
import quality_cases  # noqa: E402
from sketch_transfer import objio  # noqa: E402

ERROR_RED = 0.02  # of the diagonal: full red


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("shots", nargs="+", metavar="CASE:FRAME")
    ap.add_argument("--sets", nargs="+", default=["default"])
    ap.add_argument("--options", help="JSON {name: options} added after --sets")
    ap.add_argument("--width", type=int, default=1100)
    ap.add_argument("--red", type=float, default=ERROR_RED, help="error (fraction of the diagonal) drawn full red")
    ap.add_argument("--saved", nargs="+", default=[], metavar="NAME=DIR", help="panels from quality.py --save DIRs")
    ap.add_argument("--right", action="store_true", help="the right side (-x) instead of the left")
    ap.add_argument("--suffix", default="", help="appended to the picture's name")
    args = ap.parse_args(argv)
    sets = {s: quality.OPTION_SETS[s] for s in args.sets if s != "none"}
    if "old-default" in sets:
        sets["old-default"] = {k: v for k, v in sets["old-default"].items() if k in quality._option_keys()}
    if args.options:
        sets.update(json.loads(args.options))
    cache = quality_cases.default_cache()
    work = os.path.join(cache, "pictures")
    os.makedirs(work, exist_ok=True)
    os.makedirs(args.out, exist_ok=True)
    built = {}
    for shot in args.shots:
        name, frame = shot.split(":")
        frame = int(frame)
        if name == "similar":
            case = quality_cases.similar_horse(cache, built.get("remesh"))
        else:
            case = quality_cases.CASES[name](cache)
        built[name] = case
        lc = quality.LoadedCase(case, cache)
        index = lc.job.keyframes.index(frame)
        rotate = None
        if name in ("horse-cyberware", "pointcloud"):
            rotate = lc.job.pairs[0]["rotation"]  # the scan's axes back to the source's (R is its own inverse)
        if args.right:  # a half turn about y (up) after the above
            r = rotate or [1, 0, 0, 0, 1, 0, 0, 0, 1]
            rotate = [-r[0], -r[1], -r[2], r[3], r[4], r[5], -r[6], -r[7], -r[8]]
        panels = []
        src = lc.loaded.source_frames[0][frame]
        src_path = os.path.join(work, f"{name}-source-{frame}.obj")
        objio.write_obj(src_path, src.positions, src)
        panels.append({"obj": src_path, "rotate": list(rotate)} if args.right else {"obj": src_path})
        for set_name, options in sets.items():
            try:
                result, frames = quality.run_case(lc, options)
            except quality.engine.EngineError as e:
                print(f"quality_pictures: {name} {set_name}: no panel, the bind fails: {e}", flush=True)
                continue
            y = frames[index]
            path = os.path.join(work, f"{name}-{set_name}-{frame}.obj")
            objio.write_obj(path, y, lc.loaded.target)
            panel = {"obj": path}
            if rotate:
                panel["rotate"] = list(rotate)
            if lc.truth is not None:
                g = lc.truth[index]
                red = args.red * lc.diagonal
                panel["values"] = [math.dist(y[3 * i:3 * i + 3], g[3 * i:3 * i + 3]) / red
                                   for i in range(len(y) // 3)]
            panels.append(panel)
            print(f"quality_pictures: {name} frame {frame} {set_name}: {quality.format_row(name, result)}",
                  flush=True)
        for saved in args.saved:
            label, folder = saved.split("=", 1)
            sets_there = sorted(os.listdir(os.path.join(folder, name)))
            path = os.path.join(folder, name, sets_there[0], f"frame_{frame:04d}.obj")
            y = objio.read_obj(path).positions
            panel = {"obj": path}
            if rotate:
                panel["rotate"] = list(rotate)
            if lc.truth is not None:
                g = lc.truth[index]
                red = args.red * lc.diagonal
                errs = [math.dist(y[3 * i:3 * i + 3], g[3 * i:3 * i + 3]) for i in range(len(y) // 3)]
                panel["values"] = [e / red for e in errs]
                print(f"quality_pictures: {name} frame {frame} {label} ({path}): worst {100 * max(errs) / lc.diagonal:.3f} %"
                      f" of the diagonal, {sum(e > red for e in errs)} vertices at or above full red", flush=True)
            panels.append(panel)
        png = os.path.join(os.path.abspath(args.out), f"quality-{name}{args.suffix}.png")
        spec = os.path.join(work, f"{name}.json")
        with open(spec, "w") as f:
            json.dump({"out": png, "width": args.width, "panels": panels}, f)
        blender = os.environ.get("BLENDER", "blender")
        run = subprocess.run([blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                              os.path.join(HERE, "quality_render_blender.py"), "--", spec],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"rendering {png} failed: {run.stderr.strip()[-400:]}")
        print(f"quality_pictures: wrote {png}")


if __name__ == "__main__":
    main()
