# SPDX-License-Identifier: GPL-3.0-or-later
"""`make demo`: the whole job on a scene built in code, headless, with nothing from outside the repository.

    blender -b --factory-startup --python-exit-code 1 --python demo/run_demo.py -- --out out/demo
            [--size full|small] [--no-render] [--cell 480x270] [--docs-images DIR]

Stages (each timed): build the scene (demo/build_scene.py), set up the sketch pairs the way a user
does in the panel, bind, bake the cart beast, set up and bake the point-cloud scene, save
``demo.blend``, export ``cart_beast.fbx``, and render ``contact_sheet.png`` (Workbench: one row per
frame, sources on the left, targets on the right). The last lines printed say where everything is
and how long each stage took. ``--docs-images DIR`` also renders the pictures of docs/tutorial.md.

Needs the compiled core (``make build``); the add-on is taken from this repository's ``addon``
folder, registered for this run only.
"""

import argparse
import array
import os
import shutil
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for path in (os.path.join(ROOT, "addon"), HERE):
    if path not in sys.path:
        sys.path.insert(0, path)

import bpy  # noqa: E402

import build_scene  # noqa: E402

SHEET_ROWS = 6
GAP = 4  # pixels between cells of the contact sheet


def parse_args(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(prog="run_demo.py", description=__doc__.splitlines()[0])
    p.add_argument("--out", default=os.path.join(ROOT, "out", "demo"), help="output folder (default out/demo)")
    p.add_argument("--size", choices=sorted(build_scene.SIZES), default="full",
                   help="full (the demo) or small (coarser meshes, 12 frames: the test's variant)")
    p.add_argument("--no-render", action="store_true", help="skip the contact sheet")
    p.add_argument("--cell", default="480x270", help="size of one picture of the contact sheet (WxH)")
    p.add_argument("--docs-images", metavar="DIR", help="also render the tutorial's pictures into DIR")
    args = p.parse_args(argv)
    try:
        w, h = (int(v) for v in args.cell.lower().split("x"))
    except ValueError:
        p.error("--cell must be WIDTHxHEIGHT, e.g. 480x270, not %r" % args.cell)
    if w < 16 or h < 16:
        p.error("--cell must be at least 16x16 pixels, not %r" % args.cell)
    args.cell = (w, h)
    return args


class Stages:
    """Times named stages; prints one line as each ends."""

    def __init__(self, log):
        self.log = log
        self.times = []

    def run(self, name, fn, *args, **kw):
        self.log("[demo] %s ..." % name)
        start = time.perf_counter()
        result = fn(*args, **kw)
        seconds = time.perf_counter() - start
        self.times.append((name, seconds))
        self.log("[demo] %s: %.2f s" % (name, seconds))
        return result


def render_unavailable():
    """Why this Blender cannot render here (a sentence), or None. Headless Linux Blender renders
    Workbench through EGL; without libEGL (a minimal chroot, a bare container) it aborts the whole
    process instead of raising, so look first."""
    if not sys.platform.startswith("linux") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    import ctypes.util

    if ctypes.util.find_library("EGL") is None:
        return "libEGL is not installed (apt-get install libegl1 libgl1-mesa-dri), and there is no display"
    return None


def register_addon():
    import sketch_transfer
    from sketch_transfer import engine

    if not engine.core_available():
        raise SystemExit("The compiled core is missing (addon/sketch_transfer/_sat.abi3.so): run `make build` first.")
    if not hasattr(bpy.types.Scene, "sketch_transfer"):
        sketch_transfer.register()


def _with_scene(scene, fn, *args):
    """Runs ``fn`` with ``scene`` as the window's (and so the context's) scene."""
    window = bpy.context.window
    previous = window.scene
    window.scene = scene
    try:
        return fn(*args)
    finally:
        window.scene = previous


def bake(scene, target=None):
    """Bakes the scene's active target, or ``target`` (a target mesh of the scene), leaving the
    active target as it was."""
    from sketch_transfer import api

    def run():
        if target is None:
            return api.bake()
        before = api.targets().index(api.settings().target)
        api.use_target(target)
        try:
            return api.bake()
        finally:
            api.use_target(before)

    return _with_scene(scene, run)


def bind(scene):
    from sketch_transfer import api

    return _with_scene(scene, api.bind)


def viewport_setup(demo):
    """What the saved file opens with: the 3D views look through the targets' camera, solid shading
    in the materials' colours, the first frame."""
    for screen in bpy.data.screens:
        if screen.name == "Shading":  # keep that workspace's material preview
            continue
        for area in screen.areas:
            if area.type != "VIEW_3D":
                continue
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    space.shading.type = "SOLID"
                    space.shading.color_type = "MATERIAL"
                    space.shading.show_shadows = True
                    space.shading.show_cavity = True
                    if space.region_3d is not None:
                        space.region_3d.view_perspective = "CAMERA"
    demo.scene.frame_set(1)


def save_blend(demo, path):
    viewport_setup(demo)
    if os.path.exists(path):
        os.remove(path)  # a fresh file, not a .blend1 backup of the last run
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def export_fbx(demo, path):
    from sketch_transfer import api

    return _with_scene(demo.scene, api.export_fbx, path)


# ------------------------------------------------------------------------------------------------
# Pictures
# ------------------------------------------------------------------------------------------------


def sheet_frames(frame_count, rows=SHEET_ROWS):
    """``rows`` frames spread over 1..frame_count (the first is 1)."""
    rows = min(rows, frame_count)
    return sorted({1 + round(k * (frame_count - 1) / rows) for k in range(rows)})


def _sketch_objects():
    return [ob for ob in bpy.data.objects if ob.type in ("GPENCIL", "GREASEPENCIL")]


def render_cell(scene, camera_name, frame, path, cell, label=None):
    cam = bpy.data.objects[camera_name]
    scene.camera = cam
    scene.frame_set(frame)
    for child in cam.children:
        if child.type == "FONT" and label is not None:
            child.data.body = label
    r = scene.render
    r.resolution_x, r.resolution_y = cell
    r.resolution_percentage = 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.filepath = path
    bpy.ops.render.render(write_still=True)
    return path


def _load_pixels(path):
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        buf = array.array("f", bytes(4 * 4 * w * h))
        img.pixels.foreach_get(buf)
    finally:
        bpy.data.images.remove(img)
    return w, h, buf


def compose(grid, path, gap=GAP, background=(1.0, 1.0, 1.0, 1.0)):
    """Writes a PNG of the pictures in ``grid`` (rows of file paths, top row first), all the same
    size, with ``gap`` pixels between them."""
    cells = [[_load_pixels(p) for p in row] for row in grid]
    w, h = cells[0][0][0], cells[0][0][1]
    cols, rows = max(len(r) for r in cells), len(cells)
    width, height = cols * w + (cols - 1) * gap, rows * h + (rows - 1) * gap
    sheet = array.array("f", background * (width * height))
    for r, row in enumerate(cells):
        y0 = height - (r + 1) * h - r * gap   # image rows run bottom to top
        for c, (cw, ch, buf) in enumerate(row):
            if (cw, ch) != (w, h):
                raise ValueError("picture %s is %dx%d, the others %dx%d" % (grid[r][c], cw, ch, w, h))
            x0 = c * (w + gap)
            for y in range(h):
                dst = ((y0 + y) * width + x0) * 4
                sheet[dst:dst + 4 * w] = buf[y * 4 * w:(y + 1) * 4 * w]
    img = bpy.data.images.new("contact sheet", width, height, alpha=False)
    try:
        img.pixels.foreach_set(sheet)
        img.filepath_raw = path
        img.file_format = "PNG"
        img.save()
    finally:
        bpy.data.images.remove(img)
    return path, (width, height)


def render_contact_sheet(demo, path, cell, frames=None, cells_dir=None):
    """One row per frame: the sources' camera | the targets' camera. Strokes are hidden (they
    belong to the rest pose)."""
    scene = demo.scene
    frames = frames or sheet_frames(demo.size.frames)
    cells_dir = cells_dir or os.path.join(os.path.dirname(path), "frames")
    os.makedirs(cells_dir, exist_ok=True)
    hidden = [(ob, ob.hide_render) for ob in _sketch_objects()]
    keep = scene.frame_current, scene.camera
    grid = []
    try:
        for ob, _ in hidden:
            ob.hide_render = True
        for f in frames:
            row = []
            for name, title in (("Camera Sources", "Sources"), ("Camera Targets", "Targets")):
                cell_path = os.path.join(cells_dir, "%s_%04d.png" % (title.lower(), f))
                row.append(render_cell(scene, name, f, cell_path, cell, "%s   frame %d" % (title, f)))
            grid.append(row)
    finally:
        for ob, state in hidden:
            ob.hide_render = state
        scene.frame_set(keep[0])
        scene.camera = keep[1]
    out, size = compose(grid, path)
    return {"path": out, "size": size, "frames": frames, "cells": cells_dir}


def _far_side_layers(scene):
    """Layers of strokes drawn from the creatures' far (+y) side: hidden behind the meshes from
    the cameras, shown through them by grease pencil, so left out of the stroke picture."""
    names = set()
    for pair in scene.sketch_transfer.pairs:
        for which in ("source", "target"):
            ref = getattr(pair, which + "_stroke")
            if ref.has_view and ref.view[1] < -0.5:
                names.add(ref.layer)
    return names


def docs_images(demo, directory, cell=(640, 360)):
    """The tutorial's pictures: demo-strokes.png (the pairs at the rest frame), demo-regions.png
    (the target regions, one colour per pair), demo-contact-sheet.png (four frames, smaller than
    the demo's own sheet). Needs the bound scene."""
    from sketch_transfer import api, blender_versions

    os.makedirs(directory, exist_ok=True)
    scene = demo.scene
    tmp = os.path.join(directory, ".cells")
    os.makedirs(tmp, exist_ok=True)
    written = []
    try:
        # 1. strokes
        sketch = scene.sketch_transfer.sketch_object
        far = _far_side_layers(scene)
        hidden = []
        for layer in sketch.data.layers:
            if blender_versions.layer_name(layer) in far and not layer.hide:
                layer.hide = True
                hidden.append(layer)
        row = [render_cell(scene, "Camera Sources", 1, os.path.join(tmp, "s.png"), cell, "Source strokes"),
               render_cell(scene, "Camera Targets", 1, os.path.join(tmp, "t.png"), cell, "Target strokes")]
        for layer in hidden:
            layer.hide = False
        written.append(compose([row], os.path.join(directory, "demo-strokes.png"))[0])

        # 2. regions: each target vertex coloured by the pairs whose region holds it
        binding = api.binding()
        me = demo.beast.data
        n = len(me.vertices)
        colours = array.array("f", [0.55, 0.55, 0.55, 1.0] * n)
        counts = [0] * n
        acc = [[0.0, 0.0, 0.0] for _ in range(n)]
        for k, pair in enumerate(scene.sketch_transfer.pairs):
            rgba = tuple(pair.material.grease_pencil.color) if pair.material else (1.0, 0.0, 0.0, 1.0)
            roi = binding.roi(k, "target")
            for i in range(n):
                if roi[i]:
                    counts[i] += 1
                    for c in range(3):
                        acc[i][c] += rgba[c]
        for i in range(n):
            if counts[i]:
                for c in range(3):
                    colours[4 * i + c] = acc[i][c] / counts[i]
        attr = me.color_attributes.new("ST regions", "FLOAT_COLOR", "POINT")
        attr.data.foreach_set("color", colours)
        shading = scene.display.shading
        keep = shading.color_type
        shading.color_type = "VERTEX"
        me.color_attributes.active_color = attr
        strokes_hidden = [(ob, ob.hide_render) for ob in _sketch_objects()]
        for ob, _ in strokes_hidden:
            ob.hide_render = True
        try:
            path = render_cell(scene, "Camera Targets", 1, os.path.join(directory, "demo-regions.png"),
                               (cell[0] * 3 // 2, cell[1] * 3 // 2), "Target regions, one colour per pair")
        finally:
            shading.color_type = keep
            me.color_attributes.remove(me.color_attributes["ST regions"])
            for ob, state in strokes_hidden:
                ob.hide_render = state
        written.append(path)

        # 3. the contact sheet, four frames
        path = os.path.join(directory, "demo-contact-sheet.png")
        f = demo.size.frames
        quarter_phases = [1] + [1 + round(k * f / 8) for k in (1, 3, 5)]  # rest, then swings left/right
        render_contact_sheet(demo, path, (400, 225), frames=quarter_phases, cells_dir=tmp)
        written.append(path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return written


# ------------------------------------------------------------------------------------------------
# The job
# ------------------------------------------------------------------------------------------------


def run(out, size="full", render=True, cell=(480, 270), docs=None, log=print):
    """Runs every stage; returns a summary dict (paths, counts, stage times)."""
    t0 = time.perf_counter()
    out = os.path.abspath(out)
    os.makedirs(out, exist_ok=True)
    stages = Stages(log)
    register_addon()
    from sketch_transfer import sources2d

    demo = stages.run("build the scene", build_scene.build, size)
    contours_path = os.path.join(out, "wheel_contours.json")
    sources2d.save_contours_json(contours_path, demo.wheel_contours,
                                 image_size=(build_scene.WHEEL2D_PIXELS, build_scene.WHEEL2D_PIXELS))
    pairs = stages.run("draw the sketch pairs", build_scene.setup_transfer, demo)
    bound = stages.run("bind (cart beast, %d pairs)" % len(pairs), bind, demo.scene)
    baked = stages.run("bake (cart beast)", bake, demo.scene)
    stages.run("draw the point-cloud pair", build_scene.setup_point_cloud, demo)
    cloud_baked = stages.run("bind and bake (point cloud)", bake, demo.scene, demo.serpent)
    blend = stages.run("save demo.blend", save_blend, demo, os.path.join(out, "demo.blend"))
    from sketch_transfer import api

    fbx, objs = None, []
    try:
        fbx = stages.run("export FBX", export_fbx, demo, os.path.join(out, "cart_beast.fbx"))
    except api.Error as e:
        if "numpy" not in str(e):
            raise
        # Blender 4.x/5.x's FBX exporter imports numpy, which Debian's Blender does not bring.
        log("[demo] FBX skipped: %s Install python3-numpy for it; writing an OBJ sequence instead." % e)
        objs = stages.run("export OBJ sequence", _with_scene, demo.scene, api.export_obj_sequence,
                          os.path.join(out, "cart_beast_obj"))
    sheet = None
    why = render_unavailable() if (render or docs) else None
    if why:
        log("[demo] no pictures: %s." % why)
        render = docs = False
    if render:
        sheet = stages.run("render the contact sheet", render_contact_sheet, demo,
                           os.path.join(out, "contact_sheet.png"), cell)
    docs_written = []
    if docs:
        docs_written = stages.run("render the tutorial's pictures", docs_images, demo, docs)
    info = bound["info"]
    summary = {
        "out": out, "blend": blend, "fbx": fbx, "objs": objs, "contours": contours_path,
        "sheet": sheet["path"] if sheet else None, "docs": docs_written,
        "frames": baked["frames"], "cloud_frames": cloud_baked["frames"], "pairs": len(pairs),
        "target_vertices": info["target_vertex_count"], "covered": info["covered_vertex_count"],
        "cloud_points": len(demo.serpent.data.vertices),
        "stages": stages.times, "seconds": time.perf_counter() - t0, "demo": demo,
    }
    report(summary, log)
    return summary


def report(s, log=print):
    d = s["demo"]
    log("")
    log("Sketch Transfer demo (%s): %d frames at %d fps" % (d.size.name, s["frames"], build_scene.FPS))
    log("  sources: Walker (%d vertices, armature), Snake (%d vertices, shape keys), Wheel 2D (%d contours"
        " -> bipyramids of %d vertices)" % (len(d.walker.data.vertices), len(d.snake.data.vertices),
                                            len(d.wheel_contours), len(d.wheel.data.vertices)))
    log("  target:  Cart Beast, %d vertices, %d of them moved by %d sketch pairs"
        % (s["target_vertices"], s["covered"], s["pairs"]))
    log("  target:  Serpent Points, a point cloud of %d points, 1 pair (the scene's second target)"
        % s["cloud_points"])
    log("")
    log("  %-44s %8s" % ("stage", "seconds"))
    for name, seconds in s["stages"]:
        log("  %-44s %8.2f" % (name, seconds))
    log("  %-44s %8.2f" % ("total", s["seconds"]))
    log("")
    log("  scene (open it and press play):  %s" % s["blend"])
    if s["fbx"]:
        log("  FBX of the cart beast:           %s" % s["fbx"])
    if s["objs"]:
        log("  OBJ sequence of the cart beast:  %s (%d files)" % (os.path.dirname(s["objs"][0]), len(s["objs"])))
    log("  2D source contours (JSON):       %s" % s["contours"])
    if s["sheet"]:
        log("  contact sheet:                   %s" % s["sheet"])
    for path in s["docs"]:
        log("  tutorial picture:                %s" % path)


def main():
    args = parse_args(sys.argv)
    run(args.out, args.size, render=not args.no_render, cell=args.cell,
        docs=os.path.abspath(args.docs_images) if args.docs_images else None,
        log=lambda text: print(text, flush=True))


if __name__ == "__main__":
    main()
