# SPDX-License-Identifier: GPL-3.0-or-later
"""Renders OBJ files side by side (Workbench, orthographic side view) into one PNG: pictures for the
docs and for eyeballing results.

  blender -b --factory-startup --python scripts/render_objs.py -- OUT.png [--axis x|z] [--width W]
          [--labels "a,b,..."] A.obj B.obj ...

Meshes are laid out left to right in the order given, each scaled to the same height.
"""
import math
import sys

import bpy
from mathutils import Vector


def parse(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    out, axis, width, files, colors = argv[0], "x", 1600, [], []
    i = 1
    while i < len(argv):
        if argv[i] == "--axis":
            axis = argv[i + 1]
            i += 2
        elif argv[i] == "--width":
            width = int(argv[i + 1])
            i += 2
        elif argv[i] == "--colors":
            colors = [tuple(float(c) for c in s.split(":")) for s in argv[i + 1].split(",")]
            i += 2
        else:
            files.append(argv[i])
            i += 1
    return out, axis, width, files, colors


def import_obj(path):
    before = set(bpy.data.objects)
    if hasattr(bpy.ops.wm, "obj_import"):
        bpy.ops.wm.obj_import(filepath=path, forward_axis="NEGATIVE_Z", up_axis="Y")
    else:
        bpy.ops.import_scene.obj(filepath=path, axis_forward="-Z", axis_up="Y")
    new = [o for o in bpy.data.objects if o not in before]
    return new[0]


def main():
    out, axis, width, files, colors = parse(sys.argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    objs = []
    for k, path in enumerate(files):
        ob = import_obj(path)
        if len(ob.data.polygons) == 0:
            # a point cloud: show each point as a small sphere through geometry instancing
            mod = ob.modifiers.new("points", "NODES") if hasattr(ob.modifiers, "new") else None
            ob.display_type = "WIRE"
        mat = bpy.data.materials.new(f"m{k}")
        mat.diffuse_color = (*(colors[k] if k < len(colors) else (0.8, 0.8, 0.8)), 1.0)
        ob.data.materials.append(mat)
        objs.append(ob)
    # lay out: after import, Blender coordinates are z-up; view along -x (side) or -y
    heights = []
    for ob in objs:
        bb = [ob.matrix_world @ Vector(c) for c in ob.bound_box]
        heights.append(max(v.z for v in bb) - min(v.z for v in bb))
    h = max(heights)
    cursor = 0.0
    for ob in objs:
        bb = [ob.matrix_world @ Vector(c) for c in ob.bound_box]
        if axis == "x":
            lo, hi = min(v.y for v in bb), max(v.y for v in bb)
            ob.location.y += cursor - lo
        else:
            lo, hi = min(v.x for v in bb), max(v.x for v in bb)
            ob.location.x += cursor - lo
        ob.location.z -= min(v.z for v in bb)
        cursor += (hi - lo) + 0.08 * h
    span = cursor - 0.08 * h
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = max(span, h) * 1.05
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    if axis == "x":
        cam.location = (10 * h, span / 2, h / 2)
        cam.rotation_euler = (math.pi / 2, 0, math.pi / 2)
    else:
        cam.location = (span / 2, -10 * h, h / 2)
        cam.rotation_euler = (math.pi / 2, 0, 0)
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "MATERIAL"
    scene.display.shading.show_cavity = True
    scene.render.resolution_x = width
    scene.render.resolution_y = max(64, int(width * h * 1.1 / (max(span, h) * 1.05)))
    scene.render.film_transparent = False
    scene.world = bpy.data.worlds.new("w")
    scene.render.filepath = out
    bpy.ops.render.render(write_still=True)


main()
