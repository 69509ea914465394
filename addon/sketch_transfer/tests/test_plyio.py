# SPDX-License-Identifier: GPL-3.0-or-later
"""PLY reading (the add-on's sequence import): ASCII and binary of either byte order read the same
mesh as the OBJ of it, quads are fan-triangulated as objio does, and broken files name the problem."""

import os
import struct
import tempfile
import unittest
from array import array

from sketch_transfer import objio, plyio, shapes

HEADER = ("ply\nformat {fmt} 1.0\ncomment test\nelement vertex {n}\nproperty double x\nproperty float y\n"
          "property float z\nproperty float nx\nelement face {m}\nproperty list uchar uint vertex_indices\n"
          "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n")


def write(path, fmt, positions, faces, header=HEADER):
    n, m = len(positions) // 3, len(faces)
    with open(path, "wb") as f:
        f.write(header.format(fmt=fmt, n=n, m=m).encode())
        if fmt == "ascii":
            for i in range(n):
                f.write(("%r %r %r 0\n" % tuple(positions[3 * i:3 * i + 3])).encode())
            for face in faces:
                f.write((" ".join(str(v) for v in (len(face), *face)) + "\n").encode())
            f.write(b"0 1\n")
            return
        o = "<" if fmt == "binary_little_endian" else ">"
        for i in range(n):
            f.write(struct.pack(o + "dfff", *positions[3 * i:3 * i + 3], 0.0))
        for face in faces:
            f.write(struct.pack(o + "B%dI" % len(face), len(face), *face))
        f.write(struct.pack(o + "ii", 0, 1))


class ReadPly(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        pos, tris = shapes.tube(0.2, 2.0, 4, 6)
        self.pos = array("d", array("f", pos))  # float32 values: y and z are floats in the file
        self.faces = [tuple(tris[i:i + 3]) for i in range(0, len(tris), 3)] + [(0, 1, 7, 6)]

    def path(self, name):
        return os.path.join(self.tmp.name, name)

    def test_every_format_reads_like_the_obj(self):
        obj = self.path("m.obj")
        with open(obj, "w") as f:
            f.write("".join("v %r %r %r\n" % tuple(self.pos[i:i + 3]) for i in range(0, len(self.pos), 3)))
            f.write("".join("f " + " ".join(str(v + 1) for v in face) + "\n" for face in self.faces))
        want = objio.read_obj(obj)
        for fmt in ("ascii", "binary_little_endian", "binary_big_endian"):
            write(self.path(fmt + ".ply"), fmt, self.pos, self.faces)
            got = plyio.read_ply(self.path(fmt + ".ply"))
            self.assertEqual(list(got.positions), list(want.positions), fmt)
            self.assertEqual(list(got.face_sizes), list(want.face_sizes), fmt)
            self.assertEqual(list(got.face_indices), list(want.face_indices), fmt)
            self.assertEqual(list(got.triangles), list(want.triangles), fmt)
            self.assertEqual(got.ngon_count, 1)
            self.assertEqual(plyio.count_vertices(self.path(fmt + ".ply")), len(self.pos) // 3)

    def test_errors_name_the_file_and_the_problem(self):
        p = self.path("bad.ply")
        write(p, "binary_little_endian", self.pos, self.faces)
        with open(p, "rb") as f:
            data = f.read()
        with open(p, "wb") as f:
            f.write(data[:-40])
        with self.assertRaisesRegex(plyio.PlyError, r"bad\.ply: the file ends inside the (face|edge) element"):
            plyio.read_ply(p)
        write(p, "ascii", self.pos, self.faces + [(0, 1, 999)])
        with self.assertRaisesRegex(plyio.PlyError, r"face %d uses vertex 999, but the file has %d vertices"
                                    % (len(self.faces), len(self.pos) // 3)):
            plyio.read_ply(p)
        write(p, "ascii", self.pos, self.faces, header=HEADER.replace("property float z\n", ""))
        with self.assertRaisesRegex(plyio.PlyError, "the vertex element has no 'z' property"):
            plyio.read_ply(p)
        with open(p, "wb") as f:
            f.write(b"ply\nformat binary_middle_endian 1.0\nend_header\n")
        with self.assertRaisesRegex(plyio.PlyError, "unknown format 'binary_middle_endian'"):
            plyio.read_ply(p)
        with open(p, "wb") as f:
            f.write(b"v 0 0 0\n")
        with self.assertRaisesRegex(plyio.PlyError, "not a PLY file"):
            plyio.read_ply(p)


if __name__ == "__main__":
    unittest.main()
