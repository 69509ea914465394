# SPDX-License-Identifier: GPL-3.0-or-later
"""Positions, triangles and matrices read from Blender meshes, and the digests of inputs.

Every position handed to the engine is in WORLD space; :func:`transform_flat` converts (in double,
in the compiled module).
"""

import array
import hashlib

import bpy

from .. import engine


def _is_identity(m):
    return all(abs(m[i][j] - (1.0 if i == j else 0.0)) < 1e-12 for i in range(4) for j in range(4))


def transform_flat(buf, m, typecode="d"):
    """array(typecode) of ``m @ p`` for the flat xyz points in ``buf`` (array('f') or array('d')),
    computed in double (in the compiled module: engine.transform_points)."""
    if _is_identity(m):
        return array.array(typecode, buf)
    return engine.transform_points(buf, [tuple(m[r]) for r in range(3)], typecode)


def _co(collection, count):
    buf = array.array("f", [0.0]) * (3 * count)
    if count:
        collection.foreach_get("co", buf)
    return buf


def _triangles(mesh):
    mesh.calc_loop_triangles()
    n = len(mesh.loop_triangles)
    tris = array.array("i", [0]) * (3 * n)
    if n:
        mesh.loop_triangles.foreach_get("vertices", tris)
    return tris


def evaluated_world(ob, depsgraph, with_triangles=False):
    """World-space positions (array('d')) of ``ob``'s evaluated mesh, and its triangles if asked."""
    ob_eval = ob.evaluated_get(depsgraph)
    mesh = ob_eval.to_mesh()
    try:
        local = _co(mesh.vertices, len(mesh.vertices))
        tris = _triangles(mesh) if with_triangles else None
        matrix = ob_eval.matrix_world.copy()
    finally:
        ob_eval.to_mesh_clear()
    return transform_flat(local, matrix), tris


def _depsgraph():
    return bpy.context.evaluated_depsgraph_get()


def _digest(*parts):
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        if isinstance(p, (bytes, bytearray, memoryview)):
            h.update(p)
        elif isinstance(p, array.array):
            h.update(p.tobytes())
        else:
            h.update(repr(p).encode())
        h.update(b"|")
    return h.hexdigest()


def _matrix_tuple(m):
    return tuple(round(v, 9) for row in m for v in row)
