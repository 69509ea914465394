# SPDX-License-Identifier: GPL-3.0-or-later
"""Hostile input inside Blender (issue #20; docs/reliability.md): a 2D source of huge masks, a bind
of a 350k-vertex target cancelled half-way, and a bake into a full filesystem. Each must end with a
clear message (or a clean cancel) in bounded time and memory, with nothing of the user's changed
and no partial file left.

Run: blender -b --factory-startup --python blender_tests/test_hostile.py (or run.py hostile).
"""

import array
import contextlib
import math
import os
import resource
import signal
import struct
import subprocess
import sys
import tempfile
import time
import unittest
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402

from sketch_transfer import api, bridge, pngread, shapes, sources2d  # noqa: E402

support.register()


def _chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def blank_png(width, height):
    """An all-zero 8-bit grey PNG of any size (20000 x 20000: 400 MB of pixels in ~400 kB)."""
    row = bytes(width + 1)
    c = zlib.compressobj(9)
    per = max(1, (1 << 20) // len(row))
    parts = [c.compress(row * per) for _ in range(height // per)] + [c.compress(row * (height % per)), c.flush()]
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + _chunk(b"IDAT", b"".join(parts)) + _chunk(b"IEND", b""))


def rss_mb():
    """Peak resident set of this Blender process so far (ru_maxrss is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextlib.contextmanager
def full_filesystem(size_kb):
    """A folder on a filesystem of size_kb: a tmpfs mounted here when this runs as root and may
    mount (unmounted after), else a plain folder under RLIMIT_FSIZE for this process (writes past
    size_kb fail with EFBIG instead of ENOSPC). Yields (folder, the strerror expected)."""
    base = tempfile.mkdtemp(prefix="sat-fullfs-")
    mounted = False
    if os.geteuid() == 0:
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=%dk" % size_kb, "tmpfs", base],
                                 capture_output=True).returncode == 0
    old_limit = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = None
    try:
        if mounted:
            yield base, "No space left on device"
        else:
            old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (size_kb << 10, old_limit[1]))
            yield base, "File too large"
    finally:
        if not mounted:
            resource.setrlimit(resource.RLIMIT_FSIZE, old_limit)
            if old_handler is not None:
                signal.signal(signal.SIGXFSZ, old_handler)
        else:
            subprocess.run(["umount", base], check=False)
        for name in os.listdir(base):
            os.remove(os.path.join(base, name))
        os.rmdir(base)


class _Tube(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene()

    def snapshot(self):
        """Everything of the target a failed operation must leave alone."""
        ob = bpy.data.objects["Tube"]
        me = ob.data
        co = array.array("f", bytes(12 * len(me.vertices)))
        me.vertices.foreach_get("co", co)
        key = me.shape_keys
        keys = [(kb.name, kb.value, support.key_co(kb).tobytes()) for kb in key.key_blocks] if key else []
        mods = [(m.name, m.type, getattr(m, "filepath", "")) for m in ob.modifiers]
        record = dict(ob[bridge.BAKE_RECORD]) if bridge.BAKE_RECORD in ob else None
        return co.tobytes(), keys, mods, repr(record)


class BigTargetCancelTest(_Tube):
    """A 350,000-vertex target (a finely tessellated tube), its threaded bind cancelled half-way."""

    def test_bind_cancelled_half_way(self):
        rings, segments = 700, 500  # 350,000 ring vertices + 2 cap centres
        pos, tris = shapes.tube(0.35, 2.4, rings, segments)
        me = bpy.data.meshes.new("big")
        n, t = len(pos) // 3, len(tris) // 3
        me.vertices.add(n)
        me.vertices.foreach_set("co", pos)
        me.loops.add(3 * t)
        me.loops.foreach_set("vertex_index", tris)
        me.polygons.add(t)
        me.polygons.foreach_set("loop_start", array.array("i", range(0, 3 * t, 3)))
        me.polygons.foreach_set("loop_total", array.array("i", [3]) * t)
        me.update()
        self.tgt.data = me
        bpy.context.view_layer.update()
        self.assertGreaterEqual(len(me.vertices), 350_000)
        before = self.snapshot()
        rss_before = rss_mb()

        job = bridge.BindJob(self.scene, force=True, threaded=True)
        steps = job.steps()
        started = time.monotonic()
        fraction, text, cancelled_at = 0.0, "", None
        stages = []
        with self.assertRaises(api.Cancelled):
            for fraction, text in steps:
                if not stages or stages[-1][0] != text:
                    stages.append((text, round(time.monotonic() - started, 1)))
                # half-way: half through the weights (the longest stage; the fraction is per stage),
                # or 60 s in under a heavy load
                if cancelled_at is None and (("weights" in text and fraction >= 0.5)
                                             or time.monotonic() - started > 60):
                    cancelled_at = time.monotonic()
                    job.cancel()
        stopped = time.monotonic()
        print("stages (text, seconds from the start): %s" % stages)
        self.assertIsNotNone(cancelled_at, "the bind finished before it could be cancelled")
        print("bind of %d vertices: cancelled at %.0f%% (%s) after %.1f s, stopped %.2f s later; "
              "peak RSS %.0f MB (%.0f MB before the bind)" % (len(me.vertices), 100 * fraction, text,
                                                             cancelled_at - started, stopped - cancelled_at,
                                                             rss_mb(), rss_before))
        self.assertLess(stopped - cancelled_at, 20.0)  # 0.16 s measured at load 15
        self.assertIsNone(bridge.cached(self.scene))
        self.assertEqual(self.snapshot(), before)


class FullDiskBakeTest(_Tube):
    def test_cache_bake_into_a_full_filesystem(self):
        # 9 frames x 746 vertices x 12 bytes = 80 kB; a 2-frame bake (18 kB) fits in 48 kB, and then
        # the full bake (the old cache stays while the new one is written) does not
        with full_filesystem(48) as (folder, reason):
            path = os.path.join(folder, "tube.pc2")
            self.scene.frame_end = 2
            api.bake(mode="CACHE", cache_path=path)
            with open(path, "rb") as f:
                old_cache = f.read()
            before = self.snapshot()
            self.scene.frame_end = 9
            with self.assertRaises(bridge.BridgeError) as cm:
                api.bake(mode="CACHE", cache_path=path)
            message = str(cm.exception)
            print("full filesystem (%s): %s" % (reason, message))
            self.assertEqual(len(message.splitlines()), 1)
            self.assertIn(reason, message)
            self.assertIn("tube.pc2", message)
            self.assertIn("Nothing was changed", message)
            self.assertEqual(self.snapshot(), before)  # the 2-frame bake is still the bake
            self.assertEqual(sorted(os.listdir(folder)), ["tube.pc2"])  # no tube.pc2.tmp
            with open(path, "rb") as f:
                self.assertEqual(f.read(), old_cache)

    def test_first_cache_bake_into_a_full_filesystem_through_the_operator(self):
        with full_filesystem(16) as (folder, reason):
            path = os.path.join(folder, "tube.pc2")
            self.scene.sketch_transfer.bake_mode = "CACHE"
            before = self.snapshot()
            with self.assertRaises(bridge.BridgeError):
                api.bake(mode="CACHE", cache_path=path)
            self.assertEqual(self.snapshot(), before)
            self.assertEqual(os.listdir(folder), [])


class HugeMaskTest(unittest.TestCase):
    """A 2D source of huge masks, read in Blender's Python (the add-on's 2D-source path is
    sources2d, the same code the CLI runs)."""

    def test_20000_squared_mask_is_refused_from_its_header(self):
        support.require_core(self)
        with tempfile.TemporaryDirectory() as tmp:
            os.makedirs(os.path.join(tmp, "m"))
            for k in range(3):
                with open(os.path.join(tmp, "m", "%05d.png" % k), "wb") as f:
                    f.write(blank_png(20000, 20000))
            rss_before = rss_mb()
            start = time.monotonic()
            with self.assertRaises(sources2d.SourceError) as cm:
                sources2d.load_2d_source({"name": "huge", "masks": "m"}, tmp)
            took = time.monotonic() - start
            message = str(cm.exception)
            print("huge masks: %.2f s, peak RSS %.0f MB (%.0f before): %s" % (took, rss_mb(), rss_before, message))
            self.assertIn("00000.png", message)
            self.assertIn("20000 x 20000", message)
            self.assertIn("64,000,000 pixels per mask", message)
            self.assertLess(took, 20.0)
            self.assertLess(rss_mb() - rss_before, 200.0)

    def test_decoder_in_blender(self):
        # Debian's Blender runs the system Python, so python3-pil is importable; both decoders agree
        w, h = 640, 360
        rows = [bytes(255 if (x - 320) ** 2 + 4 * (y - 180) ** 2 < 150 ** 2 else 0 for x in range(w)) for y in range(h)]
        raw = b"".join(b"\x01" + bytes((r[i] - (r[i - 1] if i else 0)) & 255 for i in range(w)) for r in rows)
        data = (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                + _chunk(b"IDAT", zlib.compress(raw)) + _chunk(b"IEND", b""))
        own = bytes(pngread.decode_png(data, decoder="own")[2])
        self.assertEqual(own, b"".join(rows))
        if pngread.pillow_available():
            self.assertEqual(bytes(pngread.decode_png(data, decoder="pillow")[2]), own)
        print("Pillow in Blender's Python: %s" % pngread.pillow_available())


if __name__ == "__main__":
    support.run()
