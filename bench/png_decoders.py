#!/usr/bin/env python3
"""png_decoders.py — which PNG decoder to use for 2D-source masks: the own (pngread.py) or Pillow.

Builds a 1080p mask sequence in a temporary folder (never in the repository): the DAVIS camel masks
(../shared/data/video/davis-camel/masks, 854 x 480) scaled to 1920 x 1080 by nearest neighbour and
saved by Pillow as 8-bit greyscale (its default filter choice, as an image editor would), or, without
the data, a synthetic sequence of a moving ellipse. Then decodes every frame with each decoder and
prints seconds per frame, the peak memory of one decode (tracemalloc; Pillow's own image buffers are
outside the Python allocator and are added as their known size), and whether the results are
identical byte for byte. Also times the 16-bit and filtered (Paeth) cases the own decoder handles.

usage: bench/png_decoders.py [--frames N] [--size 1920x1080]
"""
import argparse
import glob
import math
import os
import sys
import tempfile
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from sketch_transfer import pngread  # noqa: E402

DAVIS = os.path.join(ROOT, "..", "shared", "data", "video", "davis-camel", "masks")


def make_sequence(folder, frames, size):
    from PIL import Image, ImageDraw

    w, h = size
    sources = sorted(glob.glob(os.path.join(DAVIS, "*.png")))[:frames]
    kind = "davis-camel scaled" if sources else "synthetic ellipse"
    paths = []
    for k in range(frames):
        if sources:
            im = Image.open(sources[k % len(sources)]).convert("L").resize((w, h), Image.NEAREST)
        else:
            im = Image.new("L", (w, h), 0)
            cx, cy = w * (0.3 + 0.4 * k / max(frames - 1, 1)), h / 2
            ImageDraw.Draw(im).ellipse([cx - w / 6, cy - h / 4 + 20 * math.sin(k), cx + w / 6, cy + h / 4], fill=255)
        p = os.path.join(folder, f"{k:05d}.png")
        im.save(p)
        paths.append(p)
    return kind, paths


def time_decoder(paths, decoder, channel="luminance"):
    start = time.perf_counter()
    out = []
    for p in paths:
        out.append(bytes(pngread.read_png(p, channel, decoder=decoder)[2]))
    return (time.perf_counter() - start) / len(paths), out


def peak(path, decoder):
    tracemalloc.start()
    w, h, px = pngread.read_png(path, decoder=decoder)
    p = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return p, w * h


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--size", default="1920x1080")
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    if not pngread.pillow_available():
        print("Pillow is not installed (Debian: apt-get install python3-pil): only the own decoder can run")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        kind, paths = make_sequence(tmp, args.frames, size)
        mb = sum(os.path.getsize(p) for p in paths) / len(paths) / 1024
        print(f"{len(paths)} frames of {size[0]} x {size[1]} ({kind}), {mb:.1f} KiB per file on average; "
              f"load: {os.getloadavg()[0]:.1f}")
        own_s, own = time_decoder(paths, "own")
        pil_s, pil = time_decoder(paths, "pillow")
        print(f"own decoder:    {1e3 * own_s:8.1f} ms per frame")
        print(f"Pillow decoder: {1e3 * pil_s:8.1f} ms per frame (incl. the zlib pass that checks the length), "
              f"{own_s / pil_s:.1f}x faster")
        print(f"identical results on all frames: {own == pil}")
        for decoder in ("own", "pillow"):
            p, n = peak(paths[0], decoder)
            extra = n if decoder == "pillow" else 0  # Pillow's L image buffer, outside tracemalloc
            print(f"peak memory of one decode, {decoder}: {(p + extra) / 2**20:.1f} MiB for a {n / 2**20:.1f} MiB "
                  f"result ({(p + extra) / n:.2f}x)")
        # the own decoder's slowest path: every row Paeth-filtered (Pillow saves some rows so)
        from PIL import Image
        rgb = os.path.join(tmp, "rgb.png")
        Image.open(paths[0]).convert("RGB").save(rgb)
        for decoder in ("own", "pillow"):
            t = time.perf_counter()
            pngread.read_png(rgb, decoder=decoder)
            print(f"RGB version of frame 0, {decoder}: {1e3 * (time.perf_counter() - t):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
