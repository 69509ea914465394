# SPDX-License-Identifier: GPL-3.0-or-later
"""OBJ reading and writing: forms of f lines, negative indices, n-gons, round trips, errors, speed."""

import os
import tempfile
import time
import unittest
from array import array

from sketch_transfer import objio

from . import support


class ParseForms(unittest.TestCase):
    def test_plain_triangles(self):
        m = objio.parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
        self.assertEqual(m.vertex_count, 4)
        self.assertEqual(list(m.positions), [0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1])
        self.assertEqual(list(m.triangles), [0, 1, 2, 0, 1, 3])
        self.assertEqual(m.polygon_count, 2)
        self.assertEqual(m.ngon_count, 0)

    def test_slash_forms_and_other_lines(self):
        text = (b"# comment\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1 # trailing\n"
                b"vt 0 0\nvt 1 0\nvn 0 0 1\ng part\ns off\nusemtl m\n"
                b"f 1/1 2/2 3/1\nf 1//1 2//1 4//1\nf 1/1/1 3/2/1 4/1/1\n")
        m = objio.parse_obj(text)
        self.assertEqual(list(m.triangles), [0, 1, 2, 0, 1, 3, 0, 2, 3])
        self.assertEqual(m.skipped, {"mtllib": 1, "o": 1, "vt": 2, "vn": 1, "g": 1, "s": 1, "usemtl": 1})

    def test_negative_indices_are_relative_to_the_line(self):
        # The second triangle is written before the fourth vertex exists: -1 is vertex 3 there.
        text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -1 -2\nf 1 -1 2\n"
        m = objio.parse_obj(text)
        self.assertEqual(list(m.triangles), [0, 1, 2, 0, 3, 2, 0, 3, 1])

    def test_quads_and_ngons_are_fan_triangulated_and_kept(self):
        text = (b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 3 0.5 0\n"
                b"f 1 2 3 4\nf 2 5 7 6 3\nf 1 2 4\n")
        m = objio.parse_obj(text)
        self.assertEqual(m.polygon_count, 3)
        self.assertEqual(m.ngon_count, 2)
        self.assertEqual(list(m.face_sizes), [4, 5, 3])
        self.assertEqual(list(m.triangles), [0, 1, 2, 0, 2, 3, 1, 4, 6, 1, 6, 5, 1, 5, 2, 0, 1, 3])
        self.assertEqual(m.triangle_count, 2 + 3 + 1)

    def test_point_cloud(self):
        m = objio.parse_obj(b"v 0 0 0\nv 1 2 3\n")
        self.assertTrue(m.is_point_cloud)
        self.assertIsNone(m.triangles)
        self.assertEqual(m.polygon_count, 0)

    def test_crlf_tabs_and_extra_vertex_values(self):
        m = objio.parse_obj(b"v\t0 0 0 1\r\nv 1 0 0 1\r\nv 0 1 0 1\r\nf\t1 2 3\r\n")
        self.assertEqual(list(m.positions), [0, 0, 0, 1, 0, 0, 0, 1, 0])
        self.assertEqual(list(m.triangles), [0, 1, 2])

    def test_degenerate_triangles_are_dropped_but_kept_as_polygons(self):
        m = objio.parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\n")
        self.assertEqual(list(m.triangles), [0, 1, 2])
        self.assertEqual(m.dropped_triangles, 1)
        self.assertEqual(m.polygon_count, 2)


class Errors(unittest.TestCase):
    def check(self, text, *fragments):
        with self.assertRaises(objio.ObjError) as ctx:
            objio.parse_obj(text, "m.obj")
        message = str(ctx.exception)
        self.assertNotIn("\n", message)
        for fragment in fragments:
            self.assertIn(fragment, message)

    def test_index_out_of_range(self):
        self.check(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", "m.obj:5:", "9", "3 vertices")

    def test_index_zero(self):
        self.check(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "m.obj:4:", "index 0")

    def test_relative_index_before_the_first_vertex(self):
        self.check(b"v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", "m.obj:3:", "-3")

    def test_short_face(self):
        self.check(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", "m.obj:5:", "at least 3")

    def test_short_vertex(self):
        self.check(b"v 0 0 0\nv 1 0\n", "m.obj:2:", "3 coordinates")

    def test_not_a_number(self):
        self.check(b"v 0 0 0\nv 1 zero 0\nv 0 1 0\n", "m.obj:2:", "not a number")

    def test_not_finite(self):
        self.check(b"v 0 0 0\nv 1 nan 0\nv 0 1 0\n", "m.obj:2:", "non-finite")

    def test_not_an_index(self):
        self.check(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "m.obj:4:", "not a vertex index")


class RoundTrip(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.addCleanup(self.dir.cleanup)

    def path(self, name):
        return os.path.join(self.dir.name, name)

    def test_polygons_and_exact_coordinates_survive(self):
        text = (b"v 0.1 0.2 0.30000000000000004\nv 1e-300 -0 1\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 3 0.5 0\n"
                b"f 1/1/1 2/2/1 3/3/1 4/4/1\nf -6 -3 -1 -2 -5\nf 1 2 4\n")
        original = objio.parse_obj(text)
        objio.write_obj(self.path("a.obj"), original.positions, original, comment="round trip\nsecond line")
        back = objio.read_obj(self.path("a.obj"))
        self.assertEqual(back.positions.tobytes(), original.positions.tobytes())
        self.assertEqual(list(back.face_sizes), [4, 5, 3])
        self.assertEqual(list(back.face_indices), list(original.face_indices))
        self.assertEqual(list(back.triangles), list(original.triangles))
        with open(self.path("a.obj")) as f:
            self.assertEqual(f.readline(), "# round trip\n")

    def test_triangles_and_point_cloud_writers(self):
        pos = array("d", [0, 0, 0, 1, 0, 0, 0, 1, 0, 0.5, 0.5, 1])
        objio.write_obj(self.path("t.obj"), pos, [0, 1, 2, 0, 1, 3])
        self.assertEqual(list(objio.read_obj(self.path("t.obj")).triangles), [0, 1, 2, 0, 1, 3])
        objio.write_obj(self.path("sub/dir/p.obj"), pos, None)
        cloud = objio.read_obj(self.path("sub/dir/p.obj"))
        self.assertTrue(cloud.is_point_cloud)
        self.assertEqual(cloud.positions, pos)
        self.assertEqual(objio.count_vertices(self.path("sub/dir/p.obj")), 4)

    def test_with_positions_keeps_faces(self):
        m = objio.parse_obj(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
        moved = m.with_positions(array("d", [c + 1 for c in m.positions]))
        self.assertEqual(list(moved.face_sizes), [4])
        with self.assertRaises(ValueError):
            m.with_positions(array("d", [0.0] * 3))


class RealData(unittest.TestCase):
    def test_horse_reads_fast_and_round_trips(self):
        data = support.skip_without_data()
        path = os.path.join(data, "horse-gallop", "0001.obj")
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            m = objio.read_obj(path)
            best = min(best, time.perf_counter() - start)
        print(f"\n  horse-gallop/0001.obj: {m.vertex_count} vertices, {m.triangle_count} triangles read in "
              f"{1e3 * best:.1f} ms")
        self.assertEqual((m.vertex_count, m.triangle_count), (8431, 16843))
        # About 0.03 s on the idle 2-core build machine; the bound only catches a line-by-line rewrite
        # on a loaded or instrumented (sanitizer) run.
        self.assertLess(best, 1.0)
        with tempfile.TemporaryDirectory() as d:
            objio.write_obj(os.path.join(d, "h.obj"), m.positions, m)
            back = objio.read_obj(os.path.join(d, "h.obj"))
        self.assertEqual(back.positions.tobytes(), m.positions.tobytes())
        self.assertEqual(back.triangles, m.triangles)

    def test_general_path_agrees_with_the_fast_path(self):
        data = support.skip_without_data()
        with open(os.path.join(data, "horse-gallop", "0001.obj"), "rb") as f:
            raw = f.read()
        fast = objio.parse_obj(raw)
        # A vt line defeats the fast path; the general path must give the same mesh.
        slow = objio.parse_obj(b"vt 0 0\n" + raw.replace(b"\nf ", b"\nf  ", 10))
        self.assertEqual(slow.positions, fast.positions)
        self.assertEqual(slow.triangles, fast.triangles)
        self.assertEqual(slow.skipped, {"vt": 1})


if __name__ == "__main__":
    unittest.main()
