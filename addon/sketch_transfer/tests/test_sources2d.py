# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of the 2D sources (SPEC §7): the PNG decoder, contour JSON, SVG paths and transforms,
markers and the plane map, and — through the compiled module — traced DAVIS masks against the
data set's contours and per-frame bipyramids that stay in correspondence.

Parts that need the compiled module or ../shared/data skip with one line naming what is missing
(a failure under CI=true; see prerequisites.py)."""

import json
import math
import os
import random
import struct
import tempfile
import unittest
import zlib
from array import array

from sketch_transfer import pngread, sources2d
from sketch_transfer.sources2d import Plane, SourceError

from . import support


def _engine(test):
    """The engine module with its contour wrappers; a core that does not load is a skip naming why
    (a failure under CI=true). Any other error importing the engine is a failure, not a skip."""
    from sketch_transfer import engine
    support.skip_without_core()
    return engine


def _need_data(test, *parts):
    return support.skip_without_data(*parts)


# --------------------------------------------------------------------------------------------------
# A small PNG encoder, independent of the decoder, with a chosen filter per row.
# --------------------------------------------------------------------------------------------------

def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def _filter_row(kind, row, prev, bpp):
    out = bytearray([kind])
    for i, v in enumerate(row):
        a = row[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        pred = (0, a, b, (a + b) // 2, _paeth(a, b, c))[kind]
        out.append((v - pred) & 255)
    return bytes(out)


def _chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def encode_png(width, height, depth, colour, rows, filters=(0, 1, 2, 3, 4), palette=None, trns=None,
               interlace=0, split_idat=False):
    """rows: list of raw scanline bytes (already packed). Filters cycle over the rows."""
    samples = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour]
    bpp = max(1, samples * depth // 8)
    raw = b""
    prev = bytes(len(rows[0]))
    for y, row in enumerate(rows):
        raw += _filter_row(filters[y % len(filters)], row, prev, bpp)
        prev = row
    data = zlib.compress(raw, 9)
    out = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0,
                                                             interlace))
    if palette is not None:
        out += _chunk(b"PLTE", bytes(palette))
    if trns is not None:
        out += _chunk(b"tRNS", bytes(trns))
    if split_idat:
        half = len(data) // 2
        out += _chunk(b"IDAT", data[:half]) + _chunk(b"IDAT", data[half:])
    else:
        out += _chunk(b"IDAT", data)
    return out + _chunk(b"IEND", b"")


def _pack_bits(values, depth):
    per = 8 // depth
    out = bytearray()
    for i in range(0, len(values), per):
        byte = 0
        group = values[i:i + per]
        for k, v in enumerate(group):
            byte |= v << (8 - depth * (k + 1))
        out.append(byte)
    return bytes(out)


class PngDecoderTest(unittest.TestCase):
    def setUp(self):
        self.rng = random.Random(1234)

    def _random_rows(self, width, height, samples, smooth=False):
        rows = []
        for y in range(height):
            if smooth:  # gradients make every filter's prediction matter
                rows.append(bytes(((x * 7 + y * 13 + k * 50) ^ (x * y)) & 255 for x in range(width)
                                  for k in range(samples)))
            else:
                rows.append(bytes(self.rng.randrange(256) for _ in range(width * samples)))
        return rows

    def test_grey8_every_filter(self):
        for smooth in (False, True):
            for filters in ((0,), (1,), (2,), (3,), (4,), (0, 1, 2, 3, 4), (4, 3, 2, 1, 0)):
                rows = self._random_rows(37, 11, 1, smooth)
                w, h, px = pngread.decode_png(encode_png(37, 11, 8, 0, rows, filters))
                self.assertEqual((w, h), (37, 11))
                self.assertEqual(px, b"".join(rows), f"filters {filters}")

    def test_rgb_rgba_grey_alpha(self):
        w, h = 23, 9
        rows = self._random_rows(w, h, 3, smooth=True)
        data = encode_png(w, h, 8, 2, rows, split_idat=True)
        flat = b"".join(rows)
        r, g, b = flat[0::3], flat[1::3], flat[2::3]
        self.assertEqual(pngread.decode_png(data, "red")[2], r)
        self.assertEqual(pngread.decode_png(data, "green")[2], g)
        self.assertEqual(pngread.decode_png(data, "blue")[2], b)
        luma = bytes((299 * x + 587 * y + 114 * z + 500) // 1000 for x, y, z in zip(r, g, b))
        self.assertEqual(pngread.decode_png(data)[2], luma)
        self.assertEqual(pngread.decode_png(data, "alpha")[2], b"\xff" * (w * h))

        rows = self._random_rows(w, h, 4)
        flat = b"".join(rows)
        data = encode_png(w, h, 8, 6, rows)
        self.assertEqual(pngread.decode_png(data, "alpha")[2], flat[3::4])
        self.assertEqual(pngread.decode_png(data, "green")[2], flat[1::4])

        rows = self._random_rows(w, h, 2)
        flat = b"".join(rows)
        data = encode_png(w, h, 8, 4, rows)
        self.assertEqual(pngread.decode_png(data)[2], flat[0::2])
        self.assertEqual(pngread.decode_png(data, "alpha")[2], flat[1::2])

    def test_palette_and_transparency(self):
        w, h = 19, 7
        palette = [0, 0, 0, 255, 255, 255, 128, 0, 0, 10, 200, 30]
        idx = [[self.rng.randrange(4) for _ in range(w)] for _ in range(h)]
        data = encode_png(w, h, 8, 3, [bytes(r) for r in idx], palette=palette, trns=[0, 255, 100])
        flat = [v for r in idx for v in r]
        self.assertEqual(pngread.decode_png(data, "index")[2], bytes(flat))
        self.assertEqual(pngread.decode_png(data, "alpha")[2], bytes([0, 255, 100, 255][v] for v in flat))
        lum = [(299 * palette[3 * v] + 587 * palette[3 * v + 1] + 114 * palette[3 * v + 2] + 500) // 1000
               for v in flat]
        self.assertEqual(pngread.decode_png(data)[2], bytes(lum))
        # 4-bit palette
        rows = [_pack_bits(r, 4) for r in idx]
        self.assertEqual(pngread.decode_png(encode_png(w, h, 4, 3, rows, palette=palette), "index")[2],
                         bytes(flat))
        with self.assertRaises(pngread.PNGError):
            pngread.decode_png(encode_png(w, h, 8, 2, self._random_rows(w, h, 3)), "index")

    def test_low_and_high_bit_depths(self):
        w, h = 21, 5
        for depth in (1, 2, 4):
            vals = [[self.rng.randrange(1 << depth) for _ in range(w)] for _ in range(h)]
            data = encode_png(w, h, depth, 0, [_pack_bits(r, depth) for r in vals])
            scale = 255 // ((1 << depth) - 1)
            self.assertEqual(pngread.decode_png(data)[2], bytes(v * scale for r in vals for v in r),
                             f"depth {depth}")
        vals = [[self.rng.randrange(65536) for _ in range(w)] for _ in range(h)]
        data = encode_png(w, h, 16, 0, [b"".join(struct.pack(">H", v) for v in r) for r in vals])
        self.assertEqual(pngread.decode_png(data)[2], bytes(v >> 8 for r in vals for v in r))
        rgb = [[self.rng.randrange(65536) for _ in range(3 * w)] for _ in range(h)]
        data = encode_png(w, h, 16, 2, [b"".join(struct.pack(">H", v) for v in r) for r in rgb])
        self.assertEqual(pngread.decode_png(data, "blue")[2], bytes(r[3 * x + 2] >> 8 for r in rgb
                                                                    for x in range(w)))

    def test_errors(self):
        rows = self._random_rows(8, 8, 1)
        good = encode_png(8, 8, 8, 0, rows)
        with self.assertRaisesRegex(pngread.PNGError, "interlace"):
            pngread.decode_png(encode_png(8, 8, 8, 0, rows, interlace=1))
        bad = bytearray(good)
        bad[40] ^= 0xFF  # inside IDAT
        with self.assertRaisesRegex(pngread.PNGError, "CRC"):
            pngread.decode_png(bytes(bad))
        with self.assertRaisesRegex(pngread.PNGError, "signature"):
            pngread.decode_png(b"GIF89a" + good[6:])
        with self.assertRaisesRegex(pngread.PNGError, "IEND"):
            pngread.decode_png(good[:-12])
        with self.assertRaisesRegex(pngread.PNGError, "channel"):
            pngread.decode_png(good, "purple")
        truncated = encode_png(8, 8, 8, 0, rows[:4])  # IHDR says 8 rows, the data holds 4
        with self.assertRaisesRegex(pngread.PNGError, "needs 72"):
            pngread.decode_png(truncated)

    def test_davis_mask(self):
        path = _need_data(self, "video", "davis-camel", "masks", "00000.png")
        w, h, px = pngread.read_png(path)
        self.assertEqual((w, h), (854, 480))
        self.assertEqual(len(px), w * h)
        self.assertEqual(set(px), {0, 255})
        # The camel is in the middle of the frame, not at the borders.
        self.assertEqual(px[:w], bytes(w))
        fg = [i for i, v in enumerate(px) if v]
        xs = [i % w for i in fg]
        ys = [i // w for i in fg]
        self.assertEqual((min(xs), max(xs), min(ys), max(ys)), (261, 708, 85, 429))
        self.assertEqual(len(fg), 70118)  # counted with an independent decoder


# --------------------------------------------------------------------------------------------------
# SVG
# --------------------------------------------------------------------------------------------------

def _svg(body, root_attrs=""):
    return f'<svg xmlns="http://www.w3.org/2000/svg" {root_attrs}>{body}</svg>'


class SvgTest(unittest.TestCase):
    def assertPointsAlmostEqual(self, a, b, places=9):
        self.assertEqual(len(a), len(b), f"{a} != {b}")
        for p, q in zip(a, b):
            self.assertAlmostEqual(p[0], q[0], places=places, msg=f"{a} != {b}")
            self.assertAlmostEqual(p[1], q[1], places=places, msg=f"{a} != {b}")

    def test_lines_absolute_relative(self):
        c = sources2d.svg_contour(_svg('<path d="M10 20 L30 20 h10 v15 l-5 5 H10 V25 z"/>'))
        self.assertPointsAlmostEqual(c, [(10, 20), (30, 20), (40, 20), (40, 35), (35, 40), (10, 40), (10, 25)])
        # implicit line-tos after M/m, compact numbers and arc flags
        subs = sources2d.parse_path("m0,0 10-5.5.5 1e1a5 5 0 0010 0z")
        pts, closed = subs[0]
        self.assertTrue(closed)
        self.assertPointsAlmostEqual(pts[:3], [(0, 0), (10, -5.5), (10.5, 4.5)])
        self.assertPointsAlmostEqual(pts[-1:], [(20.5, 4.5)])

    def test_cubic_circle_and_tolerance(self):
        k = 0.5522847498 * 10
        d = (f"M10,0 C10,{k} {k},10 0,10 S-10,{k} -10,0 C-10,{-k} {-k},-10 0,-10 "
             f"s10,{10 - k} 10,10 Z")
        fine = sources2d.parse_path(d, tolerance=0.01)[0][0]
        coarse = sources2d.parse_path(d, tolerance=0.5)[0][0]
        self.assertGreater(len(fine), len(coarse))
        for tol, pts in ((0.01, fine), (0.5, coarse)):
            for x, y in pts:
                # Bézier circle error is 2.7e-4 r; the flattening error is at most tol (inside).
                self.assertLess(abs(math.hypot(x, y) - 10), 0.0028 + 1e-9 + (0 if math.hypot(x, y) >= 10 else tol))
            area = sources2d.signed_area(pts)
            self.assertAlmostEqual(area / (math.pi * 100), 1.0, delta=0.002 + 2 * tol / 10)
        # S reflected the previous control point: the path is symmetric (quarter 2 = mirror of 1).
        self.assertTrue(any(abs(x + 7.07) < 0.2 and abs(y - 7.07) < 0.2 for x, y in fine))

    def test_quadratic_and_smooth_quadratic(self):
        pts = sources2d.parse_path("M0 0 Q5 10 10 0 T20 0", tolerance=0.05)[0][0]
        for x, y in pts:
            # exact curves: y = 2x - 0.2x^2 on [0, 10], its mirror image on [10, 20]
            expect = 2 * x - 0.2 * x * x if x <= 10 else -(2 * (x - 10) - 0.2 * (x - 10) ** 2)
            self.assertAlmostEqual(y, expect, places=9)
        self.assertGreater(len(pts), 8)
        self.assertPointsAlmostEqual([pts[0], pts[-1]], [(0, 0), (20, 0)])

    def test_arcs(self):
        pts = sources2d.parse_path("M10 0 A10 10 0 0 1 -10 0 A10 10 0 0 1 10 0 Z", tolerance=0.01)[0][0]
        for x, y in pts:
            self.assertAlmostEqual(math.hypot(x, y), 10.0, places=9)
        self.assertGreater(sources2d.signed_area(pts), 0)  # sweep 1 = increasing angle in (x, y)
        self.assertAlmostEqual(sources2d.signed_area(pts) / (math.pi * 100), 1.0, delta=0.003)
        # radii too small are scaled up: a half circle of radius 5 through (5, -5)
        half = sources2d.parse_path("M0 0 A1 1 0 0 1 10 0", tolerance=0.01)[0][0]
        self.assertAlmostEqual(min(y for _, y in half), -5.0, delta=0.01)
        for x, y in half:
            self.assertAlmostEqual(math.hypot(x - 5, y), 5.0, places=9)
        # large-arc flag: the long way round
        big = sources2d.parse_path("M0 0 A10 10 0 1 0 10 0", tolerance=0.01)[0][0]
        self.assertGreater(max(math.hypot(x - 5, y) for x, y in big), 9.0)
        self.assertGreater(max(y for _, y in big), 15.0)

    def test_transforms(self):
        m = sources2d.parse_transform("translate(100,50) scale(2) rotate(90)")
        self.assertPointsAlmostEqual([sources2d._apply(m, 10, 0)], [(100, 70)])
        svg = _svg('<g transform="translate(100,50)"><g transform="scale(2)">'
                   '<path transform="rotate(90)" d="M0 0 L10 0 L10 5 Z"/></g></g>')
        self.assertPointsAlmostEqual(sources2d.svg_contour(svg), [(100, 50), (100, 70), (90, 70)])
        m = sources2d.parse_transform("matrix(1 2 3 4 5 6)")
        self.assertPointsAlmostEqual([sources2d._apply(m, 1, 1)], [(9, 12)])
        m = sources2d.parse_transform("rotate(90, 5, 5)")
        self.assertPointsAlmostEqual([sources2d._apply(m, 10, 5)], [(5, 10)])
        m = sources2d.parse_transform("skewX(45)")
        self.assertPointsAlmostEqual([sources2d._apply(m, 0, 3)], [(3, 3)])
        m = sources2d.parse_transform("scale(2, 3),translate(1)")
        self.assertPointsAlmostEqual([sources2d._apply(m, 0, 1)], [(2, 3)])
        with self.assertRaises(SourceError):
            sources2d.parse_transform("wobble(3)")

    def test_first_closed_shape(self):
        svg = _svg('<defs><path d="M0 0 L1 0 L1 1 Z"/></defs>'
                   '<path d="M0 0 L50 0 L50 50"/>'                         # open: skipped
                   '<polyline points="0,0 5,0 5,5"/>'                      # open: skipped
                   '<g transform="translate(1 1)"><polygon points="0,0 4,0 4,3"/></g>'
                   '<rect x="0" y="0" width="9" height="9"/>')
        self.assertPointsAlmostEqual(sources2d.svg_contour(svg), [(1, 1), (5, 1), (5, 4)])
        svg = _svg('<path d="M0 0 L3 0 M10 10 L20 10 L20 20 Z"/>')  # second subpath is the closed one
        self.assertPointsAlmostEqual(sources2d.svg_contour(svg), [(10, 10), (20, 10), (20, 20)])
        svg = _svg('<polyline points="0,0 6,0 6,6 0,0"/>')
        self.assertPointsAlmostEqual(sources2d.svg_contour(svg), [(0, 0), (6, 0), (6, 6)])
        circle = sources2d.svg_contour(_svg('<circle cx="5" cy="6" r="4"/>'), tolerance=0.01)
        for x, y in circle:
            self.assertAlmostEqual(math.hypot(x - 5, y - 6), 4.0, places=9)
        with self.assertRaisesRegex(SourceError, "no closed"):
            sources2d.svg_contour(_svg('<path d="M0 0 L1 1"/>'))
        with self.assertRaisesRegex(SourceError, "not valid XML"):
            sources2d.svg_contour("<svg><path></svg>")
        with self.assertRaisesRegex(SourceError, "unknown command"):
            sources2d.parse_path("M0 0 X 1 1")

    def test_svg_files(self):
        with tempfile.TemporaryDirectory() as tmp:
            for k in (1, 2, 10):  # natural order: 1, 2, 10
                with open(os.path.join(tmp, f"frame{k}.svg"), "w") as f:
                    f.write(_svg(f'<polygon points="0,0 {k},0 {k},{k}"/>'))
            contours, files = sources2d.load_svg_contours("*.svg", tmp)
            self.assertEqual([os.path.basename(f) for f in files], ["frame1.svg", "frame2.svg", "frame10.svg"])
            self.assertEqual([c[1][0] for c in contours], [1, 2, 10])
            with self.assertRaisesRegex(SourceError, "no .svg files"):
                sources2d.load_svg_contours("nothing*.svg", tmp)


# --------------------------------------------------------------------------------------------------
# Contour JSON, markers, resampling, plane
# --------------------------------------------------------------------------------------------------

def _circle(n, cx=0.0, cy=0.0, r=1.0, phase=0.0, ccw=True):
    s = 1 if ccw else -1
    return [(cx + r * math.cos(phase + s * 2 * math.pi * i / n), cy + r * math.sin(phase + s * 2 * math.pi * i / n))
            for i in range(n)]


class ContourJsonTest(unittest.TestCase):
    def test_formats(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "set.json")
            with open(path, "w") as f:
                json.dump({"image_size_wh": [64, 48], "frames": {
                    "00010.png": [[0, 0], [4, 0], [4, 4], [0, 0]],     # closing point repeated
                    "00002.png": [[0, 0], [2, 0], [2, 2]],
                }}, f)
            contours, size = sources2d.load_contours_json(path)
            self.assertEqual(size, (64, 48))
            self.assertEqual(contours, [[(0, 0), (2, 0), (2, 2)], [(0, 0), (4, 0), (4, 4)]])

            own = os.path.join(tmp, "own.json")
            sources2d.save_contours_json(own, contours, (64, 48))
            with open(own) as f:
                self.assertEqual(json.load(f)["format"], sources2d.CONTOUR_FORMAT)
            self.assertEqual(sources2d.load_contours_json(own), (contours, (64, 48)))

            with open(own, "w") as f:
                json.dump({"format": sources2d.CONTOUR_FORMAT, "frames": [[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1]]]}, f)
            with self.assertRaisesRegex(SourceError, "frame 1.*2 distinct points"):
                sources2d.load_contours_json(own)
            with open(own, "w") as f:
                json.dump({"format": "other/2", "frames": []}, f)
            with self.assertRaisesRegex(SourceError, "other/2"):
                sources2d.load_contours_json(own)
            with open(own, "w") as f:
                f.write("{not json")
            with self.assertRaisesRegex(SourceError, "not valid JSON"):
                sources2d.load_contours_json(own)

    def test_dataset_contours(self):
        path = _need_data(self, "contours", "davis-camel", "contours.json")
        contours, size = sources2d.load_contours_json(path)
        self.assertEqual(size, (854, 480))
        self.assertEqual(len(contours), 90)
        self.assertTrue(all(len(c) >= 190 for c in contours))

    def test_markers(self):
        base = _circle(40, 10, 10, 5)
        frames = []
        for f in range(6):  # moving right, start index shifting by 7 every frame
            c = [(x + 3 * f, y) for x, y in base]
            frames.append(c[7 * f % 40:] + c[:7 * f % 40])
        markers = sources2d.resolve_markers(frames, 3)
        for f, m in enumerate(markers):
            self.assertAlmostEqual(frames[f][m][0], base[3][0] + 3 * f, places=9)
            self.assertAlmostEqual(frames[f][m][1], base[3][1], places=9)
        self.assertEqual(sources2d.resolve_markers(frames, {"near": [15.2, 10.1]})[0], 0)
        tops = sources2d.resolve_markers(frames, "top")
        self.assertTrue(all(frames[f][m][1] == min(p[1] for p in frames[f]) for f, m in enumerate(tops)))
        self.assertEqual(sources2d.resolve_markers(frames, [0, 1, 2, 3, 4, 5]), [0, 1, 2, 3, 4, 5])
        with self.assertRaisesRegex(SourceError, "3 entries.*6 frames"):
            sources2d.resolve_markers(frames, [0, 1, 2])
        with self.assertRaisesRegex(SourceError, "vertex 40.*40 points"):
            sources2d.resolve_markers(frames, 40)

    def test_resample(self):
        sq = [(0, 0), (4, 0), (4, 4), (0, 4)]
        pts = sources2d.resample_closed(sq, 8)
        self.assertEqual(pts, [(0, 0), (2, 0), (4, 0), (4, 2), (4, 4), (2, 4), (0, 4), (0, 2)])

    def test_plane(self):
        p = Plane()
        self.assertEqual(p.normal, (0.0, 1.0, 0.0))  # front view: image up is +Z
        self.assertEqual(p.point(100, 200), (1.0, 0.0, -2.0))
        p = Plane.from_dict({"origin": [1, 2, 3], "x_axis": [0, 2, 0], "y_axis": [0, 0, 1], "scale": 0.5})
        self.assertEqual(p.normal, (1.0, 0.0, 0.0))
        self.assertEqual(p.point(2, 4, 0.25), (1.25, 4.0, 5.0))
        with self.assertRaisesRegex(SourceError, "parallel"):
            Plane.from_dict({"x_axis": [1, 0, 0], "y_axis": [2, 0, 0]})
        with self.assertRaisesRegex(SourceError, "scale"):
            Plane.from_dict({"scale": 0})
        with self.assertRaisesRegex(SourceError, "unknown keys"):
            Plane.from_dict({"normal": [0, 0, 1]})


# --------------------------------------------------------------------------------------------------
# Through the compiled module
# --------------------------------------------------------------------------------------------------

def _closed_oriented(triangles, vertex_count):
    directed = {}
    for t in range(len(triangles) // 3):
        tri = triangles[3 * t:3 * t + 3]
        for e in range(3):
            key = (tri[e], tri[(e + 1) % 3])
            directed[key] = directed.get(key, 0) + 1
    return all(v == 1 for v in directed.values()) and all((b, a) in directed for a, b in directed)


def _signed_volume(pos, triangles):
    v = 0.0
    for t in range(len(triangles) // 3):
        a, b, c = (pos[3 * i:3 * i + 3] for i in triangles[3 * t:3 * t + 3])
        v += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
              + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6
    return v


class _SegmentGrid:
    """Distance from points to a closed polyline, with a bucket grid of its segments."""

    def __init__(self, poly, cell=16.0):
        self.poly = poly
        self.cell = cell
        self.buckets = {}
        n = len(poly)
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
            for gx in range(int(min(ax, bx) // cell), int(max(ax, bx) // cell) + 1):
                for gy in range(int(min(ay, by) // cell), int(max(ay, by) // cell) + 1):
                    self.buckets.setdefault((gx, gy), []).append(i)

    def _seg(self, p, i):
        n = len(self.poly)
        (ax, ay), (bx, by) = self.poly[i], self.poly[(i + 1) % n]
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        t = 0.0 if ll == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / ll))
        return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)

    def distance(self, p):
        gx, gy = int(p[0] // self.cell), int(p[1] // self.cell)
        cand = set()
        for i in range(gx - 1, gx + 2):
            for j in range(gy - 1, gy + 2):
                cand.update(self.buckets.get((i, j), ()))
        d = min((self._seg(p, i) for i in cand), default=math.inf)
        if d <= self.cell:
            return d  # anything nearer lies in the 3 x 3 block searched
        return min(self._seg(p, i) for i in range(len(self.poly)))


class EngineContourTest(unittest.TestCase):
    def test_bipyramids_correspond_and_face_outward(self):
        _engine(self)
        frames = []
        for f in range(5):  # clockwise input, shifting start, moving and breathing
            c = _circle(30 + f, 50 + 4 * f, 40, 20 + f, phase=0.3 * f, ccw=False)
            frames.append(c)
        plane = {"origin": [1, 2, 3], "x_axis": [0, 1, 0], "y_axis": [0, 0, -1], "scale": 0.1}
        src = sources2d.build_bipyramids(frames, marker=0, plane=plane)
        n = len(frames[0])
        self.assertEqual(src.vertex_count, n + 2)
        self.assertEqual(len(src.triangles), 6 * n)
        self.assertIsInstance(src.triangles, array)
        self.assertEqual(src.triangles.typecode, "i")
        self.assertTrue(_closed_oriented(src.triangles, n + 2))
        # V - E + F = 2
        self.assertEqual((n + 2) - 3 * n + 2 * n, 2)
        for f, pos in enumerate(src.frames):
            self.assertIsInstance(pos, array)
            self.assertEqual(pos.typecode, "d")
            self.assertEqual(len(pos), 3 * (n + 2))
            self.assertGreater(_signed_volume(pos, src.triangles), 0, f"frame {f} faces inward")
            self.assertGreater(sources2d.signed_area(src.contours[f]), 0)
        # default apex height: frame 0's mean radius in 3D units = 0.1 * 20
        self.assertAlmostEqual(src.apex_height, 2.0, delta=0.01)
        top = src.frames[0][3 * n:3 * n + 3]
        bottom = src.frames[0][3 * n + 3:3 * n + 6]
        self.assertAlmostEqual(top[0] - bottom[0], -4.0, places=9)  # normal (0,1,0) x (0,0,-1) = -x
        # the apex moves with the centroid: +4 px in x per frame = +0.4 in world y
        self.assertAlmostEqual(src.frames[3][3 * n + 1] - src.frames[0][3 * n + 1], 1.2, delta=0.02)
        # the marker stays on the same feature (angle 0 about each centre) while the starts rotate
        for f, c in enumerate(src.contours):
            self.assertAlmostEqual(math.atan2(c[0][1] - 40, c[0][0] - 50 - 4 * f), 0.0, delta=0.15)

        fixed = sources2d.build_bipyramids(frames, plane=plane, apex_height=0.5, points=12)
        self.assertEqual(fixed.vertex_count, 14)
        self.assertEqual(fixed.apex_height, 0.5)
        with self.assertRaisesRegex(SourceError, "apex height"):
            sources2d.build_bipyramids(frames, apex_height=-1)

    def test_trace_synthetic_masks(self):
        _engine(self)
        with tempfile.TemporaryDirectory() as tmp:
            w, h = 40, 30
            for f in range(3):
                rows = []
                for y in range(h):
                    rows.append(bytes(255 if (x - 12 - 5 * f) ** 2 + (y - 15) ** 2 <= 64 else 0 for x in range(w)))
                with open(os.path.join(tmp, f"m{f}.png"), "wb") as out:
                    out.write(encode_png(w, h, 8, 0, rows))
            src = sources2d.load_2d_source({"name": "disc", "masks": "m*.png", "points": 24}, tmp)
            self.assertEqual(src.frame_count, 3)
            self.assertEqual(src.vertex_count, 26)
            self.assertEqual(src.image_size, (40, 30))
            c0 = src.contours[0]
            self.assertAlmostEqual(sources2d.signed_area(c0) / (math.pi * 64), 1.0, delta=0.08)
            empty = os.path.join(tmp, "empty")
            os.mkdir(empty)
            with open(os.path.join(empty, "e.png"), "wb") as out:
                out.write(encode_png(w, h, 8, 0, [bytes(w)] * h))
            with self.assertRaisesRegex(SourceError, "mask 0"):
                sources2d.load_2d_source({"name": "none", "masks": "empty"}, tmp)

    def test_davis_masks_match_dataset_contours(self):
        engine = _engine(self)
        masks = _need_data(self, "video", "davis-camel", "masks")
        ref_path = _need_data(self, "contours", "davis-camel", "contours.json")
        with open(ref_path) as f:
            reference = json.load(f)["frames"]
        names = ["00000.png", "00010.png", "00020.png", "00030.png", "00040.png", "00050.png",
                 "00060.png", "00070.png", "00080.png", "00089.png", "00058.png"]
        for name in names:
            w, h, px = pngread.read_png(os.path.join(masks, name))
            traced = engine.contour_trace(px, w, h, 128)
            ref = [tuple(p) for p in reference[name]]
            to_traced = _SegmentGrid(traced)
            to_ref = _SegmentGrid(ref)
            d_ref = [to_traced.distance(p) for p in ref]
            d_tr = [to_ref.distance(p) for p in traced]
            mean = (sum(d_ref) + sum(d_tr)) / (len(d_ref) + len(d_tr))
            area_ratio = sources2d.signed_area(traced) / sources2d.signed_area(ref)
            # Every reference point lies on the traced contour: the reference traces boundary pixel
            # centres, which are half a pixel inside the marching-squares crossings.
            self.assertLess(max(d_ref), 1.0, name)
            self.assertGreater(sources2d.signed_area(traced), 0, name)
            if name == "00058.png":
                # The reference takes diagonal pixel neighbours as connected (8-connectivity);
                # here foreground is 4-connected, so the gap between the legs that closes only
                # diagonally (near x 406, y 412) is open and the contour runs up into it.
                # The pocket is a hole (inside) for the reference and outside here.
                self.assertLess(area_ratio, 0.95, name)
                self.assertLess(min(math.hypot(x - 399, y - 293.5) for x, y in traced), 1.0)
                continue
            self.assertLess(mean, 1.0, name)
            # Symmetric Hausdorff: bounded by narrow pockets that the 200-point reference steps over.
            self.assertLess(max(d_tr), 16.0, name)
            self.assertAlmostEqual(area_ratio, 1.0, delta=0.03, msg=name)

    def test_davis_sources_correspond(self):
        _engine(self)
        base = _need_data(self, "video", "davis-camel")
        src = sources2d.load_2d_source({"name": "camel2d", "masks": "masks/*.png", "marker": "top"}, base)
        self.assertEqual(src.frame_count, 90)
        self.assertEqual(src.vertex_count, 202)
        self.assertEqual(len(src.triangles), 6 * 200)
        self.assertTrue(_closed_oriented(src.triangles, 202))
        for f, pos in enumerate(src.frames):
            self.assertEqual(len(pos), 3 * 202, f)
            self.assertGreater(_signed_volume(pos, src.triangles), 0, f)
        ref = _need_data(self, "contours", "davis-camel", "contours.json")
        src2 = sources2d.load_2d_source({"name": "camel", "contours": ref, "marker": 0,
                                         "plane": {"scale": 0.02}, "apex_height": 1.5}, base)
        self.assertEqual(src2.frame_count, 90)
        self.assertEqual(src2.vertex_count, 202)
        self.assertEqual(src2.apex_height, 1.5)
        top = src2.frames[0][3 * 200:3 * 201]
        bottom = src2.frames[0][3 * 201:3 * 202]
        self.assertAlmostEqual(top[1] - bottom[1], 3.0, places=9)


if __name__ == "__main__":
    unittest.main()
