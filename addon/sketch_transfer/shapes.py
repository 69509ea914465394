# SPDX-License-Identifier: GPL-3.0-or-later
"""Meshes made in code: the tubes of the CLI's demo and of the tests (no data files needed).

bpy-free, core-free: plain ``array`` positions and triangles, ready for ``engine.Mesh``.
"""

import math
from array import array


def tube(radius, length, rings, segments, centre_x=0.0):
    """A closed tube along +y from y = 0 to y = length, capped at both ends, outward-oriented.
    Returns (positions array('d'), triangles array('i'))."""
    pos = array("d")
    for i in range(rings + 1):
        y = length * i / rings
        for j in range(segments):
            a = 2.0 * math.pi * j / segments
            pos.extend((centre_x + radius * math.cos(a), y, radius * math.sin(a)))
    bottom = (rings + 1) * segments
    pos.extend((centre_x, 0.0, 0.0, centre_x, length, 0.0))
    top = bottom + 1
    tris = array("i")
    for i in range(rings):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            c = a + segments
            d = b + segments
            tris.extend((a, c, d, a, d, b))
    for j in range(segments):
        tris.extend((bottom, j, (j + 1) % segments))
        r = rings * segments
        tris.extend((top, r + (j + 1) % segments, r + j))
    return pos, tris


def bend(positions, angle, length, centre_x=0.0):
    """Bends a tube standing along +y into a circular arc of total `angle` (radians) toward +z;
    the cross-section at height y turns with the axis, the base stays in place."""
    if angle == 0.0:
        return array("d", positions)
    k = angle / length
    out = array("d", positions)
    for i in range(0, len(positions), 3):
        x, s, z = positions[i] - centre_x, positions[i + 1], positions[i + 2]
        c, sn = math.cos(k * s), math.sin(k * s)
        out[i] = centre_x + x
        out[i + 1] = sn / k - z * sn
        out[i + 2] = (1.0 - c) / k + z * c
    return out
