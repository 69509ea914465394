# SPDX-License-Identifier: GPL-3.0-or-later
"""Hostile input (issue #20): bombs, deep nesting and overflows end in one clear line, in bounded time
and memory (docs/reliability.md, "Input limits").

Each class is tried the way a user would meet it (through the CLI: exit 2, one line on stderr naming
the field, the file and the limit) and at the reader (the exception and its message). Where a real
bomb would be slow to build or to refuse, the reader's limit is lowered through its keyword argument
and the bomb scaled down with it; the checks that the limit is applied before the expensive work are
memory checks (tracemalloc peaks) and time checks, so a reader that decodes first and refuses after
fails them.
"""

import contextlib
import io
import os
import resource
import signal
import struct
import subprocess
import sys
import tempfile
import time
import tracemalloc
import unittest
import zlib
from unittest import mock

from sketch_transfer import engine, jobfile, limits, objio, pngread, sources2d

from . import support
from .test_2d_jobs import STAR, star_target, synthetic_job
from .test_sources2d import encode_png


def _chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def blank_png(width, height, colour=0, depth=8):
    """A valid all-zero PNG of any size, compressed row by row (20000 x 20000 is 400 MB of zeros
    that deflate to about 400 kB): the decompression bomb of the issue."""
    samples = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour]
    row = bytes(1 + (width * samples * depth + 7) // 8)
    c = zlib.compressobj(9)
    block = row * max(1, (1 << 20) // len(row))
    rows_per_block = len(block) // len(row)
    parts = [c.compress(block) for _ in range(height // rows_per_block)]
    parts.append(c.compress(row * (height % rows_per_block)))
    parts.append(c.flush())
    body = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    extra = _chunk(b"PLTE", b"\0\0\0\xff\xff\xff") if colour == 3 else b""
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", body) + extra + _chunk(b"IDAT", b"".join(parts))
            + _chunk(b"IEND", b""))


def _one_line(test, text):
    lines = [line for line in text.splitlines() if line.strip()]
    test.assertEqual(len(lines), 1, f"expected one line, got {len(lines)}: {text[:500]!r}")
    test.assertNotIn("Traceback", text)
    return lines[0]


@contextlib.contextmanager
def peak_memory():
    """Yields a dict whose "peak" is the tracemalloc peak (bytes) of the block."""
    out = {}
    tracemalloc.start()
    try:
        yield out
    finally:
        out["peak"] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()


class Case(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory()
        self.dir = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, *parts):
        p = os.path.join(self.dir, *parts)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def write(self, name, data):
        p = self.path(name)
        with open(p, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        return p

    def job(self, source, **top):
        """A job around one source, with the small octahedron target of test_2d_jobs."""
        star_target(self.path("target.obj"))
        job = synthetic_job(source)
        job.update(top)
        path = self.path("job.json")
        support.write_json(path, job)
        return path

    def check_cli(self, job, *needles, max_seconds=30.0):
        """`check JOB` exits 2 with one line holding every needle, within max_seconds."""
        start = time.monotonic()
        code, out, err = support.run_cli("check", job, "--quiet")
        took = time.monotonic() - start
        line = _one_line(self, err)
        self.assertEqual(code, 2, line)
        for n in needles:
            self.assertIn(n, line)
        self.assertLess(took, max_seconds, line)
        self.assertLess(len(line), 600, line)
        return line


class SvgTest(Case):
    def nested(self, depth, inner):
        return "<svg xmlns='http://www.w3.org/2000/svg'>" + "<g>" * depth + inner + "</g>" * depth + "</svg>"

    def test_200000_nested_groups_are_walked_without_recursion(self):
        # the input: RecursionError traceback, exit 1, before the walk was iterative
        text = self.nested(200_000, "<polygon points='0,0 10,0 10,10'/>")
        start = time.monotonic()
        pts = sources2d.svg_contour(text.encode())
        self.assertEqual(pts, [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)])
        self.assertLess(time.monotonic() - start, 30.0)  # 2 s idle; loose: the machine may be loaded

    def test_nested_groups_without_a_shape_exit_2(self):
        self.write("f/0.svg", self.nested(200_000, ""))
        self.check_cli(self.job({"name": "s", "svg": "f"}), "sources[0].svg", "0.svg", "no closed")

    def test_document_order_is_kept(self):
        # the first closed shape in document order wins, also behind a deep sibling subtree
        text = ("<svg>" + "<g>" * 3000 + "<polyline points='0,0 1,0 1,1'/>" + "</g>" * 3000
                + "<rect x='0' y='0' width='5' height='5'/><polygon points='0,0 9,0 9,9'/></svg>")
        self.assertEqual(sources2d.svg_contour(text), [(0, 0), (5, 0), (5, 5), (0, 5)])

    def test_element_limit(self):
        text = "<svg>" + "<g/>" * 5000 + "<polygon points='0,0 1,0 1,1'/></svg>"
        with self.assertRaisesRegex(sources2d.SourceError, r"frame 7: more than the limit of 1,000 elements"):
            sources2d.svg_contour(text, what="frame 7", max_elements=1000)
        self.assertEqual(len(sources2d.svg_contour(text)), 3)

    def test_points_limit_of_flattened_curves(self):
        # a 1e-9 tolerance makes every cubic 2^18 points (the subdivision depth cap); 40 of them
        # would be 10 M points and about 1 GB of tuples without the limit (and 70 s)
        d = "M0,0 " + " ".join(f"C{k},50 {k + 1},-50 {k + 1},0" for k in range(40)) + " Z"
        text = f"<svg><path d='{d}'/></svg>"
        start = time.monotonic()
        with self.assertRaisesRegex(sources2d.SourceError, r"SVG: path data: more than the limit of 250,000 points"):
            sources2d.svg_contour(text, tolerance=1e-9)
        self.assertLess(time.monotonic() - start, 30.0)  # 2 s idle; loose: the machine may be loaded
        with peak_memory() as mem:  # tracemalloc slows this 10 times: a smaller limit
            with self.assertRaisesRegex(sources2d.SourceError, r"more than the limit of 20,000 points"):
                sources2d.svg_contour(text, tolerance=1e-9, max_points=20_000)
        self.assertLess(mem["peak"], 20 << 20)
        with self.assertRaisesRegex(sources2d.SourceError, "limit of 50 points"):
            sources2d.svg_contour("<svg><polygon points='" + "1,2 " * 60 + "'/></svg>", max_points=50)

    def test_overflowing_numbers(self):
        for text, needle in (("<svg><path d='M0,0 L1e999,0 L1,1 Z'/></svg>", "overflows"),
                             ("<svg><polygon transform='scale(1e999)' points='0,0 1,0 1,1'/></svg>", "overflows"),
                             ("<svg><rect width='1e400' height='1'/></svg>", "not a finite number"),
                             ("<svg><path d='M1e308,1e308 A1e308,1e-308 0 1 1 -1e308,-1e308 L0,0 Z'/></svg>", ""),
                             # found by fuzz_inputs.py svg: (x / 1e-308) ** 2 raised OverflowError
                             ("<svg><path d='M10 10 L50 10A1308,11e-308 0 1 1 5,5 Q60 20 50 30 v1 H10 V10 z'/></svg>",
                              "")):
            with self.subTest(text=text):
                try:
                    sources2d.svg_contour(text)
                except sources2d.SourceError as e:
                    self.assertIn(needle, str(e))
                    self.assertNotIn("\n", str(e))

    def test_huge_coordinates_in_marker_tracking(self):
        far = [[(1e200, 0), (0, 1e200), (-1e200, 0)], [(1e200, 1), (0, 1e200), (-1e200, 0)]]
        self.assertEqual(sources2d.resolve_markers(far, {"near": [1e200, 1e200]}), [0, 0])

    def test_file_size_limit(self):
        self.write("f/0.svg", "<svg>" + " " * 5000 + "</svg>")
        with self.assertRaisesRegex(sources2d.SourceError, r"SVG frame 0: .*0\.svg is 4\.89 KiB, more than the limit of 1 KiB"):
            sources2d.load_svg_contours("f", self.dir, max_bytes=1024)

    def test_long_values_are_cut(self):
        text = "<svg><polygon transform='" + "bogus" * 100_000 + "' points='0,0 1,0 1,1'/></svg>"
        with self.assertRaises(sources2d.SourceError) as cm:
            sources2d.svg_contour(text)
        self.assertLess(len(str(cm.exception)), 300)
        self.assertIn("\u2026", str(cm.exception))


class ObjTest(Case):
    def test_face_index_beyond_2_63(self):
        # the input: OverflowError traceback from objio.parse_obj, exit 1
        text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 18446744073709551621\n"
        with self.assertRaisesRegex(objio.ObjError, r"^<obj>:5: vertex index '18446744073709551621' is out of range "
                                                    r"\(at most 2,147,483,647\)$"):
            objio.parse_obj(text)
        for index in (2**31, -2**31 - 1, 10**4000):
            with self.subTest(index=str(index)[:20]):
                with self.assertRaisesRegex(objio.ObjError, r":4: vertex index .* is out of range"):
                    objio.parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 %d\n" % index)

    def test_long_tokens_take_linear_time(self):
        # fuzz_inputs.py obj's slowest input: a face line of long tokens made the short-line regex
        # backtrack quadratically (10,000 digits: 6 s; 1 MB: hours)
        text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -" + b"9" * 1_000_000 + b" 1 2 3\n"
        start = time.monotonic()
        with self.assertRaisesRegex(objio.ObjError, ":4: vertex index .* is out of range"):
            objio.parse_obj(text)
        self.assertLess(time.monotonic() - start, 10.0)  # 0.2 s idle

    def test_through_the_cli(self):
        self.write("src.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 %d\n" % (2**64 + 5))
        self.check_cli(self.job({"name": "s", "frames": ["src.obj"]}), "sources[0].frames[0]", "src.obj:6",
                       "out of range", "2,147,483,647")

    def test_long_lines_are_cut(self):
        text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x" + b"y" * 1_000_000 + b"\n"
        with self.assertRaises(objio.ObjError) as cm:
            objio.parse_obj(text)
        self.assertLess(len(str(cm.exception)), 200)
        text = b"v 0 0 0\nv 1 0 nope" + b"z" * 1_000_000 + b"\n"
        with self.assertRaises(objio.ObjError) as cm:
            objio.parse_obj(text)
        self.assertLess(len(str(cm.exception)), 200)

    def test_file_size_limit(self):
        p = self.write("big.obj", "v 0 0 0\n" * 1000)
        with peak_memory() as mem:
            with self.assertRaisesRegex(objio.ObjError, r"big\.obj is 7\.81 KiB, more than the limit of 1 KiB"):
                objio.read_obj(p, max_bytes=1024)
        self.assertLess(mem["peak"], 64 << 10)  # refused from os.stat: the file was not read


class PngTest(Case):
    def test_20000_squared_bomb_is_refused_from_the_header(self):
        data = blank_png(20000, 20000)
        self.assertLess(len(data), 1 << 20)  # "a few hundred kB"
        p = self.write("m/0.png", data)
        start = time.monotonic()
        with peak_memory() as mem:
            with self.assertRaisesRegex(pngread.PNGError, r"0\.png: the image is 20000 x 20000 = 400,000,000 pixels, "
                                                          r"more than the limit of 64,000,000 pixels per mask"):
                pngread.read_png(p)
        self.assertLess(mem["peak"], 4 << 20)
        self.assertLess(time.monotonic() - start, 10.0)
        self.check_cli(self.job({"name": "s", "masks": "m"}), "sources[0].masks", "0.png", "64,000,000")

    def test_pixel_limit_is_checked_before_inflating(self):
        # a 3000 x 3000 bomb against a limit of 1000 pixels: nothing is inflated
        data = blank_png(3000, 3000)
        for decoder in ("own", "pillow") if pngread.pillow_available() else ("own",):
            with self.subTest(decoder=decoder):
                with peak_memory() as mem:
                    with self.assertRaisesRegex(pngread.PNGError, "9,000,000 pixels, more than the limit of 1,000"):
                        pngread.decode_png(data, decoder=decoder, max_pixels=1000)
                self.assertLess(mem["peak"], len(data) + (1 << 20))

    def test_decoding_stays_within_twice_the_result(self):
        # 2000 x 1500 RGBA: 12 MB of raw rows, 3 MB of one-channel result; row by row the own
        # decoder holds the result and a few rows (and the compressed file)
        w, h = 2000, 1500
        data = blank_png(w, h, colour=6)
        decoders = ("own", "pillow") if pngread.pillow_available() else ("own",)
        for decoder in decoders:
            with self.subTest(decoder=decoder):
                with peak_memory() as mem:
                    _w, _h, px = pngread.decode_png(data, "alpha", decoder=decoder)
                self.assertEqual(len(px), w * h)
                # tracemalloc does not see Pillow's own image buffers (4 bytes per pixel here)
                self.assertLess(mem["peak"], 2 * w * h + len(data) + (2 << 20), decoder)

    def test_file_size_limit(self):
        p = self.write("m/0.png", blank_png(10, 10) + b"\0" * 4000)
        with self.assertRaisesRegex(pngread.PNGError, r"the PNG file .*0\.png is 3\.97 KiB, more than the limit of 1 KiB for such files"):
            pngread.read_png(p, max_bytes=1024)
        # endless ancillary chunks (a pipe): the chunk walk stops at the limit too
        endless = blank_png(4, 4)[:33] + _chunk(b"tEXt", b"a" * 100) * 50
        with self.assertRaisesRegex(pngread.PNGError, "no IEND chunk within the limit of 1.95 KiB"):
            pngread.read_header(io.BytesIO(endless), 2000)

    def test_both_decoders_agree_on_damage(self):
        # a stream shorter than the header says: Pillow alone would fill it with black rows
        rows = [bytes(range(16))] * 8
        short = encode_png(16, 8, 8, 0, rows[:5])
        for decoder in ("own", "pillow") if pngread.pillow_available() else ("own",):
            with self.subTest(decoder=decoder):
                with self.assertRaisesRegex(pngread.PNGError, "needs 136"):
                    pngread.decode_png(short, decoder=decoder)

    def test_header_ambiguities_are_refused(self):
        # found by fuzz_inputs.py png (differential): a second IHDR, read by Pillow as the first and
        # by the own decoder as the last; an interlace method other than 0 and 1
        good = encode_png(5, 3, 8, 0, [bytes(5)] * 3)
        ihdr = _chunk(b"IHDR", struct.pack(">IIBBBBB", 7, 3, 8, 0, 0, 0, 0))
        with self.assertRaisesRegex(pngread.PNGError, "second IHDR"):
            pngread.decode_png(good[:33] + ihdr + good[33:], decoder="own")
        odd = good[:8] + _chunk(b"IHDR", struct.pack(">IIBBBBB", 5, 3, 8, 0, 0, 0, 0x42)) + good[33:]
        with self.assertRaisesRegex(pngread.PNGError, "unknown interlace method 66"):
            pngread.decode_png(odd, decoder="own")

    def test_contour_point_limit(self):
        support.skip_without_core()
        # a comb: every other column foreground, joined along the top row; its outline has ~2 W H points
        w, h = 200, 100
        px = bytearray(w * h)
        px[:w] = b"\xff" * w
        for y in range(h):
            px[y * w:(y + 1) * w:2] = b"\xff" * (w // 2)
        with self.assertRaisesRegex(engine.EngineError, r"the traced contour has \d+ points, more than the limit "
                                                        r"of 5000 points per contour"):
            engine.contour_trace(bytes(px), w, h, 128, 5000)
        full = engine.contour_trace(bytes(px), w, h, 128)
        self.assertGreater(len(full), 8 * (w + h) + 64)  # beyond the first try's room: the retry path
        self.assertEqual(engine.contour_trace(bytes(px), w, h, 128, len(full)), full)
        # through load_mask_contours: the frame and the limit are named
        self.write("m/0.png", encode_png(w, h, 8, 0, [bytes(px[y * w:(y + 1) * w]) for y in range(h)]))
        with self.assertRaisesRegex(sources2d.SourceError, r"mask 0 \(0\.png\): the traced contour has"):
            sources2d.load_mask_contours("m", self.dir, max_points=5000)


class JobTest(Case):
    def test_10_mb_unknown_key_is_cut(self):
        # the input: the key was echoed whole (10 MB on one line)
        p = self.job({"name": "s", "contours": "c.json"}, **{"x" * 10_000_000: 1})
        line = self.check_cli(p, "\u2026: unknown key")
        self.assertLess(len(line), 300)
        with self.assertRaises(jobfile.JobError) as cm:
            jobfile.load_job(p)
        self.assertLessEqual(len(cm.exception.field), 80)

    def test_long_values_in_nested_objects_are_cut(self):
        sources2d.save_contours_json(self.path("c.json"), [STAR])
        for source in ({"name": "s", "contours": "c.json", "plane": {"y" * 100_000: 1}},
                       {"name": "s", "contours": "c.json", "z" * 100_000: 1},
                       {"name": "s" * 100_000, "contours": "c.json", "marker": "q" * 100_000},
                       {"name": "s", "contours": "c.json", "channel": "c" * 100_000}):
            with self.subTest(keys=[k[:10] for k in source]):
                line = self.check_cli(self.job(source))
                self.assertLess(len(line), 1100)

    def test_integers_beyond_python_s_digit_limit(self):
        p = self.write("job.json", '{"format": "sketch-transfer-job/1", "inbetweens": ' + "9" * 5000 + "}")
        self.check_cli(p, "job.json: invalid JSON", "4300 digits")

    def test_cli_arguments(self):
        for frames in ("9" * 100_000, "2147483648", "0"):
            with self.subTest(frames=frames[:12]):
                code, _out, err = support.run_cli("demo", "--out", self.path("o"), "--frames", frames)
                self.assertEqual(code, 2)
                last = err.strip().splitlines()[-1]  # argparse prints its usage line first
                self.assertIn("--frames: expected a whole number in [1, 2147483647]", last)
                self.assertLess(len(last), 300)
        self.assertFalse(os.path.exists(self.path("o")))

    @unittest.skipUnless(os.path.exists("/dev/zero"), "no /dev/zero")
    def test_endless_files_are_read_to_the_limit_only(self):
        # os.stat says 0 bytes for a device: the reads themselves stop at the limit
        self.check_cli("/dev/zero", "the job file /dev/zero holds more than the limit of 16 MiB")
        with self.assertRaisesRegex(objio.ObjError, "/dev/zero holds more than the limit of 1 KiB"):
            objio.read_obj("/dev/zero", max_bytes=1024)
        with self.assertRaisesRegex(sources2d.SourceError, "/dev/zero holds more than the limit of 1 KiB"):
            sources2d.load_contours_json("/dev/zero", max_bytes=1024)
        with self.assertRaisesRegex(pngread.PNGError, "signature"):
            pngread.read_png("/dev/zero")

    def test_job_file_size_limit(self):
        p = self.job({"name": "s", "contours": "c.json"}, comment="c" * 5000)
        with mock.patch.object(limits, "MAX_JOB_BYTES", 4096):
            self.check_cli(p, "job.json is", "more than the limit of 4 KiB")

    def test_contour_json_classes(self):
        for doc, needle in (('{"frames": [[[0,0],[1,0],[1,1]]], "image_size_wh": ["a", 2]}', "image_size_wh"),
                            ('{"frames": [[[0,0],[1,0],[1,1]]], "image_size_wh": [1e999, 2]}', "image_size_wh"),
                            ('{"frames": [[[0,0],[1,0],[' + "9" * 5000 + ',1]]]}', "4300 digits"),
                            ('{"frames": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
                            (b'{"frames": [[[0,0],[1,0],[1,1]]], "x": "\xff"}', "not UTF-8")):
            with self.subTest(needle=needle):
                self.write("c.json", doc)
                self.check_cli(self.job({"name": "s", "contours": "c.json"}), "sources[0].contours", "c.json", needle)
        with self.assertRaisesRegex(sources2d.SourceError, "c.json, frame 0: the contour has 2,000 points, more than "
                                                           "the limit of 1,000 points per contour"):
            sources2d._clean_contour([[k, k % 7] for k in range(2000)], "c.json, frame 0", 1000)


@contextlib.contextmanager
def tiny_filesystem(test, size_kb=64):
    """A folder on a full-sized-to-size_kb filesystem: a tmpfs mounted by the test when it runs as
    root and may mount (cleaned up after); else a plain folder with RLIMIT_FSIZE set for the child
    (writes fail with EFBIG instead of ENOSPC). Yields (folder, preexec_fn or None, kind)."""
    base = tempfile.mkdtemp(prefix="sat-tinyfs-")
    mounted = False
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", base],
                           capture_output=True)
        mounted = r.returncode == 0
    try:
        if mounted:
            yield base, None, "tmpfs"
        else:
            def limit():
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (size_kb << 10, size_kb << 10))
            yield base, limit, "RLIMIT_FSIZE"
    finally:
        if mounted:
            subprocess.run(["umount", base], check=False)
        import shutil
        shutil.rmtree(base, ignore_errors=True)


class DiskFullTest(Case):
    def test_cli_run_into_a_full_filesystem(self):
        support.skip_without_core()
        with tiny_filesystem(self, 512) as (folder, preexec, kind):
            out = os.path.join(folder, "out")
            env = dict(os.environ, PYTHONPATH=support.PACKAGE_PARENT)
            # a first, small run fits and is the "previous result" the failed run must leave alone
            small = subprocess.run([sys.executable, "-m", "sketch_transfer", "demo", "--out", out, "--frames", "1",
                                    "--quiet"], env=env, capture_output=True, text=True, preexec_fn=preexec)
            self.assertEqual(small.returncode, 0, small.stderr)
            before = {n: open(os.path.join(out, n), "rb").read() for n in os.listdir(out)}
            r = subprocess.run([sys.executable, "-m", "sketch_transfer", "demo", "--out", out, "--quiet"],
                               env=env, capture_output=True, text=True, preexec_fn=preexec)
            line = _one_line(self, r.stderr)
            self.assertEqual(r.returncode, 1, line)
            self.assertIn("cannot write the output", line)
            self.assertIn("No space left on device" if kind == "tmpfs" else "File too large", line)
            self.assertEqual(sorted(os.listdir(folder)), ["out"], f"partial files left ({kind})")
            after = {n: open(os.path.join(out, n), "rb").read() for n in os.listdir(out)}
            self.assertEqual(after, before)


if __name__ == "__main__":
    unittest.main()
