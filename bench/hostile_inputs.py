#!/usr/bin/env python3
"""hostile_inputs.py — time and peak memory of refusing (or reading) hostile inputs (issue #20).

Each case runs in a fresh child process under an address-space limit of 3 GB (RLIMIT_AS, like
`ulimit -v 3000000`) and prints its wall time, peak resident memory (ru_maxrss of the child), exit
status and the first 160 characters of the message. Inputs are built in a temporary folder:

  the issue's four: SVG with 200,000 nested <g>; OBJ face index 2^64 + 5; 20000 x 20000 PNG mask
  (~400 kB of zlib); a 10 MB unknown key in a job file (each through `python3 -m sketch_transfer
  check`); then reading at the limits: an 8000 x 8000 (64 MP) mask decoded by each decoder and
  traced, and a 350,000-vertex OBJ.

usage: bench/hostile_inputs.py [--quick]   (--quick: skip the 64 MP and 350k cases)
"""
import argparse
import json
import os
import resource
import struct
import subprocess
import sys
import tempfile
import time
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
sys.path.insert(0, ADDON)
LIMIT = 3_000_000 * 1024


def _chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png(width, height, disc=False):
    c = zlib.compressobj(6)
    parts = []
    r = min(width, height) * 0.4
    for y in range(height):
        if disc and abs(y - height / 2) < r:
            half = int((r * r - (y - height / 2) ** 2) ** 0.5)
            row = bytes(width // 2 - half) + b"\xff" * (2 * half) + bytes(width - width // 2 - half)
        else:
            row = bytes(width)
        parts.append(c.compress(b"\0" + row))
    parts.append(c.flush())
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + _chunk(b"IDAT", b"".join(parts)) + _chunk(b"IEND", b""))


def run(label, argv):
    """One case in a child under RLIMIT_AS; its own peak RSS from wait4."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))
    env = dict(os.environ, PYTHONPATH=ADDON)
    with tempfile.TemporaryFile("w+") as out:
        start = time.monotonic()
        p = subprocess.Popen(argv, env=env, stdout=out, stderr=out, text=True, preexec_fn=limit)
        _pid, status, usage = os.wait4(p.pid, 0)
        took = time.monotonic() - start
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read()
    lines = [line for line in text.splitlines() if line.strip()]
    msg = lines[-1] if lines else ""
    print(f"| {label} | {p.returncode} | {took:.2f} s | {usage.ru_maxrss / 1024:.0f} MB | "
          f"{len(lines)} | {msg[:160].replace('|', '/')} |", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    from sketch_transfer import shapes
    from sketch_transfer.tests import support
    from sketch_transfer.tests.test_2d_jobs import star_target, synthetic_job

    py = sys.executable
    print(f"load {os.getloadavg()[0]:.1f}; RLIMIT_AS 3 GB; peak RSS of each child (wait4)")
    print("| case | exit | time | peak RSS | lines | message |\n|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        def job(name, source, **top):
            d = os.path.join(tmp, name)
            os.makedirs(d, exist_ok=True)
            star_target(os.path.join(d, "target.obj"))
            j = synthetic_job(source)
            j.update(top)
            support.write_json(os.path.join(d, "job.json"), j)
            return d

        d = job("svg", {"name": "s", "svg": "f"})
        os.makedirs(os.path.join(d, "f"))
        with open(os.path.join(d, "f", "0.svg"), "w") as f:
            f.write("<svg>" + "<g>" * 200_000 + "</g>" * 200_000 + "</svg>")
        run("SVG, 200,000 nested <g>", [py, "-m", "sketch_transfer", "check", os.path.join(d, "job.json"), "--quiet"])

        d = job("obj", {"name": "s", "frames": ["src.obj"]})
        with open(os.path.join(d, "src.obj"), "w") as f:
            f.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 %d\n" % (2**64 + 5))
        run("OBJ face index 2^64 + 5", [py, "-m", "sketch_transfer", "check", os.path.join(d, "job.json"), "--quiet"])

        d = job("png", {"name": "s", "masks": "m"})
        os.makedirs(os.path.join(d, "m"))
        with open(os.path.join(d, "m", "0.png"), "wb") as f:
            f.write(png(20000, 20000))
        size = os.path.getsize(os.path.join(d, "m", "0.png"))
        run(f"PNG 20000 x 20000 ({size // 1024} kB)", [py, "-m", "sketch_transfer", "check",
                                                      os.path.join(d, "job.json"), "--quiet"])

        d = job("key", {"name": "s", "frames": ["target.obj"]}, **{"x" * 10_000_000: 1})
        run("job with a 10 MB unknown key", [py, "-m", "sketch_transfer", "check", os.path.join(d, "job.json"), "--quiet"])

        if args.quick:
            return 0
        m = os.path.join(tmp, "m64")
        os.makedirs(m)
        with open(os.path.join(m, "0.png"), "wb") as f:
            f.write(png(8000, 8000, disc=True))
        for decoder in ("own", "pillow"):
            code = ("import sys; from sketch_transfer import pngread; "
                    f"w, h, px = pngread.read_png({os.path.join(m, '0.png')!r}, decoder={decoder!r}); "
                    "print(f'decoded {w} x {h}', file=sys.stderr)")
            run(f"64 MP mask, decode ({decoder})", [py, "-c", code])
        code = ("import sys; from sketch_transfer import sources2d; "
                f"c, size, files = sources2d.load_mask_contours({m!r}); "
                "print(f'traced {size}: {len(c[0])} points', file=sys.stderr)")
        run("64 MP mask, decode (auto) + trace", [py, "-c", code])

        pos, tris = shapes.tube(0.35, 2.4, 700, 500)
        from sketch_transfer import objio
        path = os.path.join(tmp, "big.obj")
        objio.write_obj(path, pos, tris)
        code = ("import sys; from sketch_transfer import objio; "
                f"m = objio.read_obj({path!r}); print(f'{{m.vertex_count}} vertices', file=sys.stderr)")
        run(f"OBJ of 350,502 vertices ({os.path.getsize(path) / 2**20:.0f} MB)", [py, "-c", code])
    return 0


if __name__ == "__main__":
    sys.exit(main())
