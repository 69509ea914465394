# SPDX-License-Identifier: GPL-3.0-or-later
"""Run inside Blender by bench/quality_pictures.py:
  blender -b --factory-startup --python THIS -- SPEC.json

SPEC: {"out": PNG, "width": W, "panels": [{"obj": PATH, "rotate": 9 numbers (optional, row-major, applied to the
OBJ's positions first), "values": [per-vertex numbers in 0..1] (optional: grey to red)}, ...]}.
Renders the meshes side by side in one orthographic side view (Workbench, vertex colours), each scaled to the same
height and standing on the same ground line. OBJs are y-up (the Sumner meshes); the view looks at their left side
(+x), head to the left. Point clouds are drawn as small cubes.
"""
import json
import math
import sys

import bmesh
import bpy


def read_obj(path, rotate):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                p = [float(t) for t in line.split()[1:4]]
                if rotate:
                    r = rotate
                    p = [r[0] * p[0] + r[1] * p[1] + r[2] * p[2], r[3] * p[0] + r[4] * p[1] + r[5] * p[2],
                         r[6] * p[0] + r[7] * p[1] + r[8] * p[2]]
                verts.append(p)
            elif line.startswith("f "):
                idx = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                for k in range(1, len(idx) - 1):
                    faces.append((idx[0], idx[k], idx[k + 1]))
    return verts, faces


def colour(v):
    v = max(0.0, min(1.0, v))
    return (0.8 + 0.15 * v, 0.8 * (1.0 - v) + 0.1 * v, 0.8 * (1.0 - v) + 0.1 * v, 1.0)


def build(k, panel):
    verts, faces = read_obj(panel["obj"], panel.get("rotate"))
    # y-up OBJ -> Blender z-up: (x, y, z) -> (x, -z, y); seen from +x, the head (+z in the OBJ) is at -y
    verts = [(x, -z, y) for x, y, z in verts]
    values = panel.get("values")
    mesh = bpy.data.meshes.new(f"m{k}")
    if faces:
        mesh.from_pydata(verts, [], faces)
    else:  # a point cloud: a small cube per point
        lo = [min(v[c] for v in verts) for c in range(3)]
        hi = [max(v[c] for v in verts) for c in range(3)]
        s = 0.004 * math.dist(lo, hi)
        cube_v, cube_f = [], []
        corners = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
        quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
        for i, v in enumerate(verts):
            base = len(cube_v)
            cube_v.extend((v[0] + s * a, v[1] + s * b, v[2] + s * c) for a, b, c in corners)
            cube_f.extend(tuple(base + q for q in quad) for quad in quads)
        if values:
            values = [values[i // 8] for i in range(len(cube_v))]
        mesh.from_pydata(cube_v, [], cube_f)
    mesh.update()
    attr = mesh.color_attributes.new("c", "FLOAT_COLOR", "POINT") if hasattr(mesh, "color_attributes") else None
    for i in range(len(mesh.vertices)):
        attr.data[i].color = colour(values[i]) if values else (0.8, 0.8, 0.8, 1.0)
    ob = bpy.data.objects.new(f"o{k}", mesh)
    bpy.context.scene.collection.objects.link(ob)
    return ob, verts


def main(argv):
    with open(argv[0]) as f:
        spec = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    placed = []
    for k, panel in enumerate(spec["panels"]):
        ob, verts = build(k, panel)
        zs = [v[2] for v in verts]
        ys = [v[1] for v in verts]
        height = max(zs) - min(zs)
        placed.append((ob, min(ys), max(ys), min(zs), height))
    target_h = 1.0
    cursor = 0.0
    for ob, y0, y1, z0, h in placed:
        s = target_h / h if h > 0 else 1.0
        ob.scale = (s, s, s)
        # the camera looks along -x, so +y is to the right: panel k starts where panel k - 1 ended
        ob.location = (0.0, cursor - s * y0, -s * z0)
        cursor += s * (y1 - y0) + 0.08
    span = cursor - 0.08
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = max(span, target_h) * 1.04
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (10.0, span / 2, target_h / 2)
    cam.rotation_euler = (math.pi / 2, 0, math.pi / 2)
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "VERTEX"
    scene.display.shading.show_cavity = True
    width = spec.get("width", 1200)
    scene.render.resolution_x = width
    scene.render.resolution_y = max(64, int(width * target_h * 1.1 / (max(span, target_h) * 1.04)))
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.compression = 100
    scene.world = bpy.data.worlds.new("w")
    scene.render.filepath = spec["out"]
    bpy.ops.render.render(write_still=True)


main(sys.argv[sys.argv.index("--") + 1:])
