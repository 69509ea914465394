# SPDX-License-Identifier: GPL-3.0-or-later
"""Run by bench/quality_cases.py inside Blender: blender -b --factory-startup --python THIS -- IN.obj OUT.json VERTICES

Voxel-remeshes the mesh of IN.obj (Blender's Remesh modifier, mode VOXEL, the voxel size found by bisection so that
the result has about VERTICES vertices), triangulates it, and finds for every remeshed vertex its closest point on
IN's surface (mathutils BVHTree.find_nearest). Writes OUT.json: {"voxel_size", "triangles" (flat, of the remesh),
"source_triangle" (per remeshed vertex, the index of the IN triangle it lands on), "barycentric" (flat, 3 per vertex,
on that triangle)}. The positions are not written: the caller rebuilds them in double precision as the barycentric
combination of IN's vertices, so that the remesh lies on IN's surface by construction.
"""
import json
import sys

import bmesh
import bpy
from mathutils.bvhtree import BVHTree


def read_obj(path):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append(tuple(float(t) for t in line.split()[1:4]))
            elif line.startswith("f "):
                idx = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                for k in range(1, len(idx) - 1):
                    faces.append((idx[0], idx[k], idx[k + 1]))
    return verts, faces


def remeshed(obj, voxel):
    mod = obj.modifiers[0]
    mod.voxel_size = voxel
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    bm = bmesh.new()
    bm.from_mesh(mesh)
    ev.to_mesh_clear()
    return bm


def main(argv):
    src, out, wanted = argv[0], argv[1], int(argv[2])
    verts, faces = read_obj(src)
    mesh = bpy.data.meshes.new("rest")
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    obj = bpy.data.objects.new("rest", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mod = obj.modifiers.new("remesh", "REMESH")
    mod.mode = "VOXEL"
    mod.use_smooth_shade = False
    lo, hi = 0.001, 0.2  # in the mesh's units; the count falls as the voxel grows
    best = None
    for _ in range(40):
        mid = (lo * hi) ** 0.5
        bm = remeshed(obj, mid)
        n = len(bm.verts)
        bm.free()
        if best is None or abs(n - wanted) < abs(best[1] - wanted):
            best = (mid, n)
        if abs(n - wanted) <= wanted * 0.003:
            break
        if n > wanted:
            lo = mid
        else:
            hi = mid
    voxel = best[0]
    bm = remeshed(obj, voxel)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.verts.index_update()
    tree = BVHTree.FromPolygons(verts, faces, all_triangles=True)
    tri_index, bary = [], []
    for v in bm.verts:
        loc, _normal, f, _dist = tree.find_nearest(v.co)
        a, b, c = (verts[i] for i in faces[f])
        # barycentric coordinates of loc on (a, b, c): least squares in the triangle's plane
        e1 = [b[i] - a[i] for i in range(3)]
        e2 = [c[i] - a[i] for i in range(3)]
        d = [loc[i] - a[i] for i in range(3)]
        d11 = sum(x * x for x in e1)
        d12 = sum(x * y for x, y in zip(e1, e2))
        d22 = sum(x * x for x in e2)
        r1 = sum(x * y for x, y in zip(d, e1))
        r2 = sum(x * y for x, y in zip(d, e2))
        det = d11 * d22 - d12 * d12
        if det <= 0.0:
            u, w = 0.0, 0.0
        else:
            u = (d22 * r1 - d12 * r2) / det
            w = (d11 * r2 - d12 * r1) / det
        u, w = max(0.0, u), max(0.0, w)
        if u + w > 1.0:
            s = u + w
            u, w = u / s, w / s
        tri_index.append(f)
        bary.extend((1.0 - u - w, u, w))
    tris = []
    for face in bm.faces:
        tris.extend(v.index for v in face.verts)
    with open(out, "w") as f:
        json.dump({"voxel_size": voxel, "vertex_count": len(bm.verts), "triangles": tris,
                   "source_triangle": tri_index, "barycentric": bary}, f)
    bm.free()


main(sys.argv[sys.argv.index("--") + 1:])
