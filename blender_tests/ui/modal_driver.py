# SPDX-License-Identifier: GPL-3.0-or-later
"""Drives the real UI (run under a virtual display by test_ui_modal.py, not by run.py).

    blender FILE.blend --factory-startup --enable-event-simulate --python modal_driver.py -- \
        --addon ADDON --out RESULT.json

FILE.blend holds the tube scene of support.tube_scene(). The driver presses Draw Source Stroke,
turns the view and drags the pen across the source tube, then invokes Bake as the panel does
(INVOKE_DEFAULT in a 3D view: modal, timer slices), waits for it, undoes it through the window
manager's own undo step, then starts a long bake and presses Esc while it runs. It writes what it
saw to RESULT.json and quits.
"""

import json
import math
import sys
import time

import bpy
from mathutils import Euler, Vector


def _arg(name):
    argv = sys.argv[sys.argv.index("--") + 1:]
    return argv[argv.index(name) + 1]


sys.path.insert(0, _arg("--addon"))
import sketch_transfer  # noqa: E402

if not hasattr(bpy.types.Scene, "sketch_transfer"):
    sketch_transfer.register()
from sketch_transfer import blender_versions, bridge  # noqa: E402
from sketch_transfer import operators as ops  # noqa: E402

OUT = _arg("--out")
SHOT = _arg("--screenshot") if "--screenshot" in sys.argv else None
result = {"steps": [], "drawn": {}, "draw_errors": []}
state = {"phase": "sidebar", "t": time.time()}


def _count_draws(cls, method):
    """Wraps a panel's draw (or a list's draw_item) to count calls and keep exceptions."""
    inner = getattr(cls, method)

    def call(self, args):
        try:
            return inner(self, *args)
        except Exception as e:
            result["draw_errors"].append("%s: %s: %s" % (cls.__name__, type(e).__name__, e))
            raise
        finally:
            result["drawn"][cls.__name__] = result["drawn"].get(cls.__name__, 0) + 1

    # Blender checks the argument count of these methods when a class is registered.
    if method == "draw":
        def counted(self, context):
            return call(self, (context,))
    else:
        def counted(self, context, layout, data, item, icon, active_data, active_propname, index=0):
            return call(self, (context, layout, data, item, icon, active_data, active_propname, index))
    setattr(cls, method, counted)


from sketch_transfer import ui  # noqa: E402

for _cls in ui.classes:
    _count_draws(_cls, "draw_item" if issubclass(_cls, bpy.types.UIList) else "draw")


def st_keys():
    key = bpy.data.objects["Tube"].data.shape_keys
    return [kb.name for kb in key.key_blocks if kb.name.startswith("ST_")] if key else []


def view3d():
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        if area.type == "VIEW_3D":
            region = [r for r in area.regions if r.type == "WINDOW"][0]
            return win, area, region
    raise RuntimeError("no 3D view")


def finish():
    with open(OUT, "w") as fh:
        json.dump(result, fh)
    bpy.ops.wm.quit_blender()


def tick():
    try:
        return step()
    except Exception as e:  # recorded, then quit
        result["error"] = "%s: %s" % (type(e).__name__, e)
        finish()
        return None


def newest_source_stroke():
    scene = bpy.context.scene
    pair = scene.sketch_transfer.pairs[0]
    ref = pair.source_stroke
    return blender_versions.newest_stroke(ref.kind, ref.object, ref.layer, scene, scene.sketch_transfer.rest_frame)


def step():
    win, area, region = view3d()
    phase = state["phase"]
    if phase == "sidebar":  # open the sidebar on the add-on's tab so that every panel draws
        panels = [cls for cls in ui.classes if issubclass(cls, bpy.types.Panel)]
        for cls in reversed(panels):
            bpy.utils.unregister_class(cls)
        for cls in panels:  # open the closed ones
            cls.bl_options = set(getattr(cls, "bl_options", set())) - {"DEFAULT_CLOSED"}
            bpy.utils.register_class(cls)
        area.spaces.active.show_region_ui = True
        scene = bpy.context.scene
        scene.sketch_transfer.pairs[0].keys.add()
        state.update(phase="tab", t=time.time())
        return 0.5
    if phase == "tab":
        for r in area.regions:
            if r.type == "UI":
                try:
                    r.active_panel_category = "Sketch Transfer"
                except AttributeError:  # 3.4 cannot pick a tab from Python: move the panels to the open one
                    panels = [cls for cls in ui.classes if issubclass(cls, bpy.types.Panel)]
                    for cls in reversed(panels):
                        bpy.utils.unregister_class(cls)
                    for cls in panels:
                        cls.bl_category = "Tool"  # the tab a new sidebar opens on
                        bpy.utils.register_class(cls)
                r.tag_redraw()
        state.update(phase="shot", t=time.time())
        return 1.0
    if phase == "shot":
        if SHOT:
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.screen.screenshot(filepath=SHOT)
        state.update(phase="draw", t=time.time())
        return 0.2
    if phase == "draw":
        scene = bpy.context.scene
        with bpy.context.temp_override(window=win, area=area, region=region):
            result["placement_before_draw"] = scene.tool_settings.gpencil_stroke_placement_view3d
            result["draw"] = list(bpy.ops.sketch_transfer.draw_stroke("INVOKE_DEFAULT", which="SOURCE"))
        result["mode_after_draw"] = bpy.context.view_layer.objects.active.mode
        # Debian's Blender 4.3+ packages ship no brush assets: no brush, no pen strokes
        result["has_brush"] = scene.tool_settings.gpencil_paint.brush is not None
        ref = scene.sketch_transfer.pairs[0].source_stroke
        result["view_at_button"] = list(ref.view)
        # turn the view after pressing the button: the stroke must record the view it is drawn in
        r3d = area.spaces.active.region_3d
        bender = bpy.data.objects["Bender"]
        r3d.view_perspective = "ORTHO"
        r3d.view_rotation = Euler((math.radians(60), 0.0, math.radians(30))).to_quaternion()
        r3d.view_location = bender.matrix_world @ Vector((0.0, 1.0, 0.0))
        r3d.view_distance = 3.0
        result["view_when_drawing"] = list(r3d.view_rotation @ Vector((0.0, 0.0, -1.0)))
        state.update(phase="pen" if result["has_brush"] else "no pen", t=time.time())
        return 0.5
    if phase == "no pen":
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.object.mode_set(mode="OBJECT")
        bpy.context.scene.frame_set(3)
        state.update(phase="start", t=time.time())
        return 0.2
    if phase == "pen":
        from bpy_extras.view3d_utils import location_3d_to_region_2d

        r3d = area.spaces.active.region_3d
        bender = bpy.data.objects["Bender"]
        # along the tube's axis, seen from the view: every sample lies over the tube
        pixels = [location_3d_to_region_2d(region, r3d, bender.matrix_world @ Vector((0.0, 0.4 + 0.05 * i, 0.0)))
                  for i in range(25)]
        pen = [(region.x + int(x), region.y + int(y)) for x, y in pixels]
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=pen[0][0], y=pen[0][1])
        win.event_simulate(type="LEFTMOUSE", value="PRESS", x=pen[0][0], y=pen[0][1])
        for x, y in pen[1:]:
            win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=pen[-1][0], y=pen[-1][1])
        state.update(phase="drawn", t=time.time())
        return 0.5
    if phase == "drawn" and ops.pending_draws() and time.time() - state["t"] < 30.0:
        return 0.2  # Draw's timer has not run yet
    if phase == "drawn":
        points = newest_source_stroke()
        ref = bpy.context.scene.sketch_transfer.pairs[0].source_stroke
        result["strokes_on_layer"] = blender_versions.layer_stroke_count(ref.object, ref.layer, 1)  # 1 before the pen
        result["drawn_points"] = len(points) if points else 0
        bender = bpy.data.objects["Bender"]
        dg = bpy.context.evaluated_depsgraph_get()
        positions, tris = bridge.evaluated_world(bender, dg, with_triangles=True)
        bvh = bridge.placement._Surface(positions, tris).bvh
        result["drawn_distances"] = [round(bvh.find_nearest(Vector(p))[3], 4) for p in points] if points else []
        result["drawn_max_distance"] = max(result["drawn_distances"]) if points else None
        ref = bpy.context.scene.sketch_transfer.pairs[0].source_stroke
        state["bvh"] = bvh
        result["view_stored"] = list(ref.view)
        ref.placement = "SURFACE"  # projected again onto the source along the stored view at bind time
        result["has_view"] = ref.has_view
        # one stroke, then Draw's timer went back to object mode with the tool settings as before
        result["mode_after_stroke"] = ref.object.mode
        result["placement_after_stroke"] = bpy.context.scene.tool_settings.gpencil_stroke_placement_view3d
        active = bpy.context.view_layer.objects.active
        if active is not None and active.mode != "OBJECT":
            with bpy.context.temp_override(window=win, area=area, region=region):
                bpy.ops.object.mode_set(mode="OBJECT")
        bpy.context.scene.frame_set(3)
        state.update(phase="start", t=time.time())
        return 0.2
    if phase == "start":
        with bpy.context.temp_override(window=win, area=area, region=region):
            result["invoke"] = list(bpy.ops.sketch_transfer.bake("INVOKE_DEFAULT"))
        result["keys_right_after_invoke"] = len(st_keys())
        state.update(phase="baking", t=time.time())
        return 0.1
    if phase == "baking":
        if len(st_keys()) == 0 and time.time() - state["t"] < 60:
            return 0.1
        result["keys_after_bake"] = st_keys()
        if "bvh" in state:
            sketch = bridge.cached(bpy.context.scene).binding.sketch(0, "source")
            result["sketch_max_distance"] = max(state["bvh"].find_nearest(Vector(sketch[i:i + 3]))[3]
                                                for i in range(0, len(sketch), 3))
        result["frame_after_bake"] = bpy.context.scene.frame_current
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.ed.undo()
        result["keys_after_undo"] = st_keys()
        scene = bpy.context.scene
        scene.frame_end = 400  # the source holds its last pose: a long bake to interrupt
        scene.frame_set(7)
        bridge.forget()  # bind again, in the worker thread
        with bpy.context.temp_override(window=win, area=area, region=region):
            result["invoke_long"] = list(bpy.ops.sketch_transfer.bake("INVOKE_DEFAULT"))
        state.update(phase="escape", t=time.time())
        return 0.3
    if phase == "escape":
        win.event_simulate(type="ESC", value="PRESS")
        win.event_simulate(type="ESC", value="RELEASE")
        state.update(phase="after_escape", t=time.time())
        return 1.0
    if phase == "after_escape":
        result["keys_after_escape"] = st_keys()
        result["frame_after_escape"] = bpy.context.scene.frame_current
        result["status_text_cleared"] = True
        finish()
        return None
    return None


bpy.app.timers.register(tick, first_interval=1.0)
