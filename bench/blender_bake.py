# SPDX-License-Identifier: GPL-3.0-or-later
"""Bind, bake and live-preview speed of the horse gallop -> camel job inside Blender (issue 5).

  blender -b --factory-startup --python-exit-code 1 --python bench/blender_bake.py -- [--frames N] [--profile]
      [--transfer mvc|gradient] [--rebind]
      [--transfer mvc|gradient]   (default: the option's default)
  xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup --python-exit-code 1 \
      --python bench/blender_bake.py -- --redraw     # with a window: each frame change plus one redraw

Builds the scene the add-on user would have: the horse gallop as an animated mesh (24 OBJ frames as
shape keys keyed over time), the camel as target, and the 8 stroke pairs of examples/horse-camel/job.json
drawn as grease-pencil strokes (inside placement, side view), with their ROI radii and separating planes.
Prints the bind time, the bake time per frame (reading the evaluated source, the engine, writing shape
keys), and the time of a frame change with the live preview on and off. --redraw (needs a window, not -b)
also times each frame change followed by a redraw of the window and its buffer swap
(wm.redraw_timer DRAW_WIN_SWAP, one iteration), baked and with the live preview; under Xvfb the
drawing is Mesa's software OpenGL, so the difference of the two is the meaningful figure.
--rebind: after the first bind, changes one pair (its Scale, then its target stroke), binds again
(a rebind from the cached binding: sat_transfer_rebind) and then binds the same settings afresh
(force), printing both in wall and CPU seconds (CPU: this process, all threads), what the rebind
reused, and whether the two bindings give the same key frames bit for bit.
"""
import json
import math
import os
import resource
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "addon"))
sys.path.insert(0, os.path.join(REPO, "blender_tests"))

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402

import support  # noqa: E402  (blender_tests/support.py: scene helpers)
from sketch_transfer import api  # noqa: E402


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    frames = int(argv[argv.index("--frames") + 1]) if "--frames" in argv else 24
    transfer = argv[argv.index("--transfer") + 1] if "--transfer" in argv else None
    data = support.data_dir()
    if data is None:
        print("blender_bake: ../shared/data not found")
        return
    support.register()
    with open(os.path.join(REPO, "examples", "horse-camel", "job.json"), encoding="utf-8") as f:
        job = json.load(f)
    scene = support.empty_scene()
    paths = [os.path.join(data, "horse-gallop", "%04d.obj" % i) for i in range(1, 25)]
    horse = support.animated_source("Horse", paths)
    horse.rotation_euler = (math.radians(90), 0.0, 0.0)  # y-up data -> Blender's z-up
    horse.location = (-1.5, 0.0, 0.0)
    verts, faces = support.read_obj(os.path.join(data, "static", "camel-reference.obj"))
    camel = support.mesh_object("Camel", verts, faces)
    camel.rotation_euler = (math.radians(90), 0.0, 0.0)
    camel.location = (1.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    s = scene.sketch_transfer
    s.target = camel
    s.use_scene_range = False
    s.frame_start, s.frame_end = 1, frames
    if transfer:  # the option's EnumProperty identifier ("mvc" -> "MVC"); otherwise the default
        s.transfer = transfer.upper()
    scene.frame_set(1)
    for p in job["pairs"]:
        pair = api.add_pair(horse, name=p["name"])
        for which, ob in (("source", horse), ("target", camel)):
            sk = p[which + "_sketch"]
            view = (ob.matrix_world.to_3x3() @ Vector(sk["view"])).normalized()
            api.set_stroke(pair, which, support.world_points(ob, sk["points"]), placement="INSIDE",
                           view=tuple(view))
        pair.auto_source_radius = pair.auto_target_radius = False
        # radii are in each mesh's own units; both objects have unit scale here
        pair.source_radius = p["source_radius"]
        pair.target_radius = p["target_radius"]
        if "target_planes" in p:
            for which, ob in (("source", horse), ("target", camel)):
                plane = bpy.data.objects.new(f"{p['name']} {which} plane", None)
                scene.collection.objects.link(plane)
                plane.matrix_world = ob.matrix_world
                # the empty's Z axis is the plane normal: rotate z onto the mesh's x axis
                plane.rotation_euler = (0.0, math.radians(90), 0.0)
                plane.matrix_world = ob.matrix_world @ plane.matrix_basis
                setattr(pair, which + "_plane", plane)
    bpy.context.view_layer.update()
    t0 = time.perf_counter()
    info = api.bind(force=True)
    bind = time.perf_counter() - t0
    if "--rebind" in argv:
        rebind_case(scene, horse, camel, job, frames)
    t0 = time.perf_counter()
    summary = api.bake()
    bake = time.perf_counter() - t0
    camel.shape_key_clear() if False else None
    # frame changes: with the bake playing, then with the live preview instead
    api.clear()
    redraw = "--redraw" in argv and not bpy.app.background

    def frame_changes(draw=False):
        times = []
        for f in range(1, frames + 1):
            t = time.perf_counter()
            scene.frame_set(f)
            if draw:
                window = bpy.context.window_manager.windows[0]
                with bpy.context.temp_override(window=window, screen=window.screen):
                    bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)
            times.append(time.perf_counter() - t)
        return statistics.median(times)
    if redraw:  # the bake playing, with a redraw (the shape keys exist again after a re-bake)
        api.bake()
        baked_draw = frame_changes(True)
        api.clear()
    plain = frame_changes()
    api.preview(True)
    scene.frame_set(1)
    before = dict(api.binding().info()["seconds"])
    preview = frame_changes()
    after = api.binding().info()["seconds"]
    preview_draw = frame_changes(True) if redraw else None
    engine_stages = {k: 1000 * (after[k] - before[k]) / frames for k in ("deform", "align", "smooth")}
    if "--profile" in argv:  # where a preview frame goes: cProfile over 24 more frame changes
        import cProfile
        import pstats
        prof = cProfile.Profile()
        prof.enable()
        frame_changes()
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    api.preview(False)
    print(f"blender_bake: Blender {bpy.app.version_string}, camel {len(camel.data.vertices)} vertices, "
          f"{len(job['pairs'])} pairs, {frames} frames, transfer {s.transfer.lower()}")
    print(f"blender_bake: bind {bind:.2f} s (engine stages: {json.dumps(info['info'].get('seconds', {}))})")
    print(f"blender_bake: bake {bake:.2f} s = {1000 * bake / frames:.1f} ms per frame "
          f"(the bake re-binds only if an input changed: rebound={summary.get('rebound')})")
    print(f"blender_bake: frame change without preview {1000 * plain:.1f} ms, with live preview "
          f"{1000 * preview:.1f} ms (median over {frames} frames); engine stages per preview frame (ms): "
          + ", ".join(f"{k} {v:.1f}" for k, v in engine_stages.items()))
    if redraw:
        print(f"blender_bake: with a redraw after each frame change: baked {1000 * baked_draw:.1f} ms, live preview "
              f"{1000 * preview_draw:.1f} ms (difference {1000 * (preview_draw - baked_draw):.1f} ms); "
              f"renderer {gpu_renderer()}")
    elif "--redraw" in argv:
        print("blender_bake: --redraw needs a window (run without -b, e.g. under xvfb-run)")


def _cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(fn):
    w, c = time.perf_counter(), _cpu()
    out = fn()
    return out, time.perf_counter() - w, _cpu() - c


def rebind_case(scene, horse, camel, job, frames):
    """Change one of the pairs, rebind (partial), bind the same afresh (full); compare both."""
    from sketch_transfer import bridge
    k = 3
    pair = api.settings().pairs[k]
    spec = job["pairs"][k]
    for change in ("scale", "stroke"):
        if change == "scale":
            scale = api.binding().pair_info(k)["scale"]
            pair.auto_scale = False
            pair.scale = 1.1 * scale
        else:  # the target stroke moved by 1 % of the camel's height, across the view
            sk = spec["target_sketch"]
            view = (camel.matrix_world.to_3x3() @ Vector(sk["view"])).normalized()
            points = [tuple(Vector(p) + Vector((0.0, 0.0, 0.01))) for p in support.world_points(camel, sk["points"])]
            api.set_stroke(pair, "target", points, placement="INSIDE", view=tuple(view))
        partial_info, pw, pc = _timed(api.bind)
        partial = api.binding()
        reuse = partial.reuse()
        full_info, fw, fc = _timed(lambda: api.bind(force=True))
        full = api.binding()
        same = True
        cached = bridge.cached(scene)
        for f in range(1, frames + 1, max(1, frames // 6)):
            scene.frame_set(f)
            sources = bridge.binding._source_frame(cached, bpy.context.evaluated_depsgraph_get(), [horse], f)
            same = same and partial.frame(sources).tobytes() == full.frame(sources).tobytes()
        scene.frame_set(1)
        stages = partial_info["info"].get("seconds", {})
        top = sorted(((v, n) for n, v in stages.items()), reverse=True)[:3]
        print(f"blender_bake: rebind after pair '{pair.name}' {change}: partial {pw:.2f} s wall / {pc:.2f} s CPU, "
              f"full {fw:.2f} s wall / {fc:.2f} s CPU: {100 * pw / fw:.0f} % wall, {100 * pc / fc:.0f} % CPU; "
              f"reused {json.dumps(reuse)}; partial's largest stages "
              + ", ".join(f"{n} {v:.2f} s" for v, n in top)
              + f"; key frames identical bit for bit: {same}")


def gpu_renderer():
    try:
        import gpu
        return gpu.platform.renderer_get()
    except Exception as exc:  # noqa: BLE001 (only a label)
        return f"unknown ({exc})"


def run_in_window():
    """With a window, the script's own run comes before the window exists: measure from a timer."""
    try:
        main()
    except Exception:  # noqa: BLE001 (print and quit with an error code, like --python-exit-code)
        import traceback
        traceback.print_exc()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)  # Blender 3.4 under Xvfb can crash in its own exit path after a long session


if "--redraw" in sys.argv and not bpy.app.background:
    bpy.app.timers.register(run_in_window, first_interval=1.0)
else:
    main()
