# SPDX-License-Identifier: GPL-3.0-or-later
"""Sketch placement without a view direction (strokes made by scripts, or in ``blender -b``)."""

import array

from mathutils import Vector
from mathutils.bvhtree import BVHTree


class _Surface:
    """A world-space triangle mesh for placing strokes that carry no view direction."""

    def __init__(self, positions, triangles):
        self.verts = [Vector(positions[i:i + 3]) for i in range(0, len(positions), 3)]
        self.tris = [tuple(triangles[i:i + 3]) for i in range(0, len(triangles), 3)]
        self.bvh = BVHTree.FromPolygons(self.verts, self.tris, all_triangles=True)
        self._normals = None
        # the box of the vertices as the Vectors hold them (single precision), from a flat copy: a
        # generator over the Vectors took 0.1 s for the camel's 21,887 vertices, on every bind
        flat = array.array("f", positions)
        lo = [min(flat[c::3]) for c in range(3)]
        hi = [max(flat[c::3]) for c in range(3)]
        self.scale = (Vector(hi) - Vector(lo)).length or 1.0

    def vertex_normals(self):
        # Area-weighted: the sum of the (unnormalized) face normals around each vertex.
        if self._normals is None:
            normals = [Vector((0.0, 0.0, 0.0)) for _ in self.verts]
            for a, b, c in self.tris:
                n = (self.verts[b] - self.verts[a]).cross(self.verts[c] - self.verts[a])
                normals[a] += n
                normals[b] += n
                normals[c] += n
            self._normals = normals
        return self._normals

    def nearest(self, p):
        return self.bvh.find_nearest(Vector(p))[0]

    def smooth_normal(self, loc, index, face_normal):
        """The vertex normals interpolated at ``loc`` on triangle ``index`` (the face's if degenerate).

        On a curved surface this points through the middle of the part, where a face normal taken
        at a triangle's corner misses it by up to r sin(pi / n) for an n-sided tube of radius r.
        """
        a, b, c = (self.verts[i] for i in self.tris[index])
        area = (b - a).cross(c - a)
        denom = area.length_squared
        if denom == 0.0:
            return face_normal
        wa = (b - loc).cross(c - loc).dot(area) / denom
        wb = (c - loc).cross(a - loc).dot(area) / denom
        normals = self.vertex_normals()
        i, j, k = self.tris[index]
        n = normals[i] * wa + normals[j] * wb + normals[k] * (1.0 - wa - wb)
        return n.normalized() if n.length > 0.0 else face_normal

    def middle(self, p):
        """Halfway between the surface point nearest ``p`` and the wall behind it along the normal."""
        loc, face_normal, index, _dist = self.bvh.find_nearest(Vector(p))
        if loc is None:
            return tuple(p)
        normal = self.smooth_normal(loc, index, face_normal)
        eps = 1e-6 * self.scale
        for direction in (-normal, normal):
            hit = self.bvh.ray_cast(loc + direction * eps, direction)[0]
            if hit is not None:
                return tuple((loc + hit) * 0.5)
        return tuple(loc)


def _has_view(ref):
    return ref.has_view and Vector(ref.view).length > 0


def _sketch(points, ref, surface):
    """The engine's sketch dict for world-space stroke points (``surface``: a _Surface, needed only
    for placed strokes without a view direction; None for a point cloud)."""
    flat_in = [c for p in points for c in p]
    if ref.placement == "AS_IS":
        return {"points": array.array("d", flat_in), "mode": "as-is"}
    if _has_view(ref):
        return {"points": array.array("d", flat_in),
                "mode": "inside" if ref.placement == "INSIDE" else "surface",
                "view": tuple(ref.view)}
    if surface is not None:
        if ref.placement == "INSIDE":
            points = [surface.middle(p) for p in points]
        else:
            points = [tuple(surface.nearest(p) or p) for p in points]
    return {"points": array.array("d", [c for p in points for c in p]), "mode": "as-is"}
