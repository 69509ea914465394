# SPDX-License-Identifier: GPL-3.0-or-later
"""Cost of the add-on's viewport overlay on a 22k-vertex target, and a screenshot of it.

    blender -b --factory-startup --python-expr "import bpy; bpy.ops.wm.save_as_mainfile(filepath='/tmp/e.blend')"
    xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup --enable-event-simulate /tmp/e.blend \
        --python bench/overlay_cost.py -- [--addon addon] [--shot docs/images/ui-overlay.png] [--json OUT]

(the saved empty file only keeps the splash screen away).

Builds a bending tube (source) and a 22,350-vertex tube (target) with two pairs, one half of the
target in no region, binds, opens the sidebar at its default width on the Sketch Transfer tab, and
times Blender's own redraw loop of the 3D view (``wm.redraw_timer`` DRAW, 40 redraws) with the overlay
off, on, and on with the source ghosts (each after one redraw that builds its batches), and the
overlay's draw callback alone (CPU time: the batches are drawn, nothing is recomputed). With
--shot X.png it also writes X-ghost.png (the ghosts on) and X-report.png (the Bind Report). Prints one JSON line; quits. Under Xvfb the
GPU is Mesa's software renderer: the redraw figures are the CPU's, not a graphics card's.
"""

import json
import math
import os
import sys
import time

import bpy

ARGS = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


def _arg(name, default=None):
    return ARGS[ARGS.index(name) + 1] if name in ARGS else default


ADDON = os.path.abspath(_arg("--addon", os.path.join(os.path.dirname(__file__), "..", "addon")))
sys.path.insert(0, ADDON)
import sketch_transfer  # noqa: E402

sketch_transfer.register()
from sketch_transfer import api, shapes  # noqa: E402

SHOT = _arg("--shot")
JSON = _arg("--json")
ITERATIONS = 40
result = {}


def mesh(name, positions, tris):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(positions[i:i + 3]) for i in range(0, len(positions), 3)], [],
                   [tuple(tris[i:i + 3]) for i in range(0, len(tris), 3)])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def scene():
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    rest, tris = shapes.tube(0.2, 2.0, 150, 148)  # 22,350 vertices too: the ghosts draw its regions
    src = mesh("Bender", rest, tris)
    src.shape_key_add(name="Basis", from_mix=False)
    kb = src.shape_key_add(name="bend", from_mix=False)
    bent = shapes.bend(rest, 0.5 * math.pi, 2.0)
    kb.data.foreach_set("co", [float(c) for c in bent])
    kb.value = 0.0
    kb.keyframe_insert("value", frame=1)
    kb.value = 1.0
    kb.keyframe_insert("value", frame=9)
    src.location = (-1.5, 0.0, 0.0)
    tpos, ttris = shapes.tube(0.35, 2.4, 150, 148)
    tgt = mesh("Target", tpos, ttris)
    tgt.location = (1.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    s = bpy.context.scene.sketch_transfer
    s.target = tgt
    for name, a, b in (("lower", 0.0, 0.55), ("upper", 0.45, 0.7)):  # the top 30 % is in no region
        pair = api.add_pair(src, name=name)
        api.set_stroke(pair, "source", [(-1.5, 2.0 * (a + (b - a) * i / 4), 0.0) for i in range(5)],
                       placement="AS_IS")
        api.set_stroke(pair, "target", [(1.0, 2.4 * (a + (b - a) * i / 4), 0.0) for i in range(5)],
                       placement="AS_IS")
        pair.auto_source_radius = pair.auto_target_radius = False
        pair.source_radius, pair.target_radius = 0.5, 0.6
    result["target_vertices"] = len(tgt.data.vertices)
    t = time.perf_counter()
    api.bind()
    result["bind_seconds"] = round(time.perf_counter() - t, 2)
    return tgt


def view3d():
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        if area.type == "VIEW_3D":
            return win, area, [r for r in area.regions if r.type == "WINDOW"][0]
    raise RuntimeError("no 3D view")


def redraw_ms(win, area, region):
    with bpy.context.temp_override(window=win, area=area, region=region):
        t = time.perf_counter()
        bpy.ops.wm.redraw_timer(type="DRAW", iterations=ITERATIONS)
        return 1000.0 * (time.perf_counter() - t) / ITERATIONS


state = {"phase": "build"}


def step():
    win, area, region = view3d()
    s = bpy.context.scene.sketch_transfer
    if state["phase"] == "build":
        tgt = scene()
        space = area.spaces.active
        space.show_region_ui = True
        space.overlay.show_floor = False
        r3d = space.region_3d
        r3d.view_perspective = "ORTHO"
        r3d.view_rotation = (1.0, 0.0, 0.0, 0.0)  # top view: x right, y (the tubes' axis) up
        r3d.view_location = (0.0, 1.2, 0.0)
        r3d.view_distance = 4.0
        state["tabs"] = 3  # Item, Tool, View, Sketch Transfer: the wheel over the tabs steps through them
        for ob in bpy.context.view_layer.objects:
            ob.select_set(False)
        bpy.context.view_layer.objects.active = tgt
        state["phase"] = "tab"
        return 1.0
    if state["phase"] == "tab":
        ui = [r for r in area.regions if r.type == "UI"][0]
        x, y = ui.x + ui.width - 8, ui.y + ui.height - 60
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        win.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y)
        state["tabs"] -= 1
        if state["tabs"] == 0:
            state["phase"] = "measure"
        return 0.5
    if state["phase"] == "measure":
        from sketch_transfer import overlay
        import statistics
        times, lookups = [], []

        def timed():
            t = time.perf_counter()
            overlay.batches(bpy.context.scene)
            t1 = time.perf_counter()
            overlay.draw()
            times.append(time.perf_counter() - t)
            lookups.append(t1 - t)

        overlay.unregister()
        handle = bpy.types.SpaceView3D.draw_handler_add(timed, (), "WINDOW", "POST_VIEW")
        s.show_overlay = False
        redraw_ms(win, area, region)  # warm up
        off = redraw_ms(win, area, region)
        s.show_overlay = True
        t = time.perf_counter()
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.wm.redraw_timer(type="DRAW", iterations=1)  # builds the batches
        result["first_redraw_ms"] = round(1000.0 * (time.perf_counter() - t), 1)
        times.clear()
        del lookups[:]
        on = redraw_ms(win, area, region)
        result["batch_lookup_ms_median"] = round(1000.0 * statistics.median(lookups), 3)
        result["draw_callback_ms_median"] = round(1000.0 * statistics.median(times), 3)
        result["draw_callback_calls"] = len(times)
        # the ghosts: built on the first redraw with Ghost on (mapped_source and the region's
        # triangles), then only drawn
        s.show_ghost = True
        t = time.perf_counter()
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.wm.redraw_timer(type="DRAW", iterations=1)
        result["ghost_first_redraw_ms"] = round(1000.0 * (time.perf_counter() - t), 1)
        times.clear()
        del lookups[:]
        ghost_on = redraw_ms(win, area, region)
        result["ghost_draw_callback_ms_median"] = round(1000.0 * statistics.median(times), 3)
        result["redraw_ms_ghost"] = round(ghost_on, 2)
        bound = overlay.bridge.cached(bpy.context.scene)
        result["ghost_triangles"] = sum(len(overlay.ghost_triangles(bound, k)[1]) for k in range(2))
        overlay._GHOSTS.clear()
        t = time.perf_counter()
        overlay.ghosts(bpy.context.scene, bound)  # what the first redraw with Ghost on builds
        result["ghost_build_ms"] = round(1000.0 * (time.perf_counter() - t), 1)
        s.show_ghost = False
        off2 = (s.__setattr__("show_overlay", False), redraw_ms(win, area, region))[1]
        s.show_overlay = True
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
        overlay.register()
        result.update(redraw_ms_off=round(min(off, off2), 2), redraw_ms_on=round(on, 2),
                      overlay_ms=round(on - min(off, off2), 2), iterations=ITERATIONS,
                      load=os.getloadavg()[0], blender=bpy.app.version_string)
        state["phase"] = "shot"
        return 0.5
    if state["phase"] == "shot":
        if SHOT:
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.screen.screenshot(filepath=os.path.abspath(SHOT))
            state["phase"] = "ghost"
            s.show_ghost = True
            return 0.5
        state["phase"] = "report"
        return 0.5
    if state["phase"] == "ghost":
        # a Rotation that is off (30 degrees about the view axis): the upper pair's ghost leaves the target
        upper = s.pairs["upper"]
        upper.rotation = (0.0, 0.0, math.radians(30.0))
        api.bind()
        state["phase"] = "ghost-shot"
        return 1.0
    if state["phase"] == "ghost-shot":
        with bpy.context.temp_override(window=win, area=area):
            bpy.ops.screen.screenshot(filepath=os.path.abspath(SHOT[:-4] + "-ghost.png"))
        s.show_ghost = False
        if SHOT:
            ui = [r for r in area.regions if r.type == "UI"][0]
            with bpy.context.temp_override(window=win, area=area, region=ui):
                for _ in range(60):  # to the end of the panels, then back up to the Bind Report's header
                    bpy.ops.view2d.scroll_down()
                for _ in range(3):
                    bpy.ops.view2d.scroll_up()
        state["phase"] = "report"
        return 0.5
    if state["phase"] == "report":
        if SHOT:
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.screen.screenshot(filepath=os.path.abspath(SHOT[:-4] + "-report.png"))
        print("OVERLAY_COST " + json.dumps(result))
        if JSON:
            with open(JSON, "w") as fh:
                json.dump(result, fh)
        bpy.ops.wm.quit_blender()
        return None


def tick():
    try:
        return step()
    except Exception as e:
        import traceback
        traceback.print_exc()
        print("OVERLAY_COST_ERROR %s: %s" % (type(e).__name__, e))
        bpy.ops.wm.quit_blender()
        return None


bpy.app.timers.register(tick, first_interval=1.0)
