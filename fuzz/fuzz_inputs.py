#!/usr/bin/env python3
"""fuzz_inputs.py — coverage-guided mutational fuzzers for the input readers: OBJ, SVG and PNG.

Like fuzz_jobfile.py (atheris has no wheel here), a small pure-Python fuzzer: each run mutates one
corpus entry, as bytes (bit flips, insertions of format tokens and hostile numbers, deletions,
duplication of a slice, truncation) and, for PNG, with every chunk CRC recomputed afterwards half
of the time, so that mutants reach the decoder instead of dying at the first CRC check. The
reader under test:

  obj  objio.parse_obj(data)                           accepted: ObjMesh or objio.ObjError
  svg  sources2d.svg_contour(data)                     accepted: a contour or sources2d.SourceError
  png  pngread.decode_png(data, channel, decoder=...)  accepted: pixels or pngread.PNGError; with
       Pillow installed, both decoders run on every 8-bit-or-less input and must agree (the same
       bytes, or both refuse): a differential check of the own decoder against Pillow

Anything else is a finding: another exception (a traceback), a message that is not one line of at
most 1,200 characters, more than 10 s for one input, or a MemoryError under the 4 GB address-space
limit of the fuzzer. Lines executed in the reader's module guide the corpus.

usage: fuzz_inputs.py obj|svg|png [--seconds N] [--seed S] [--artifacts DIR] [--corpus DIR] [FILE ...]
  FILE ...: replay these inputs (e.g. fuzz/regressions/svg-*) instead of fuzzing.
"""
import argparse
import os
import random
import resource
import signal
import struct
import sys
import time
import traceback
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))
from sketch_transfer import objio, pngread, sources2d  # noqa: E402
from pycoverage import Hang, Tracer  # noqa: E402

MAX_INPUT = 256 * 1024
TIME_LIMIT = 10
MEMORY_LIMIT = 4 << 30
MAX_MESSAGE = 1200

TOKENS = {
    "obj": [b"v", b"f", b"vt", b"vn", b"o", b"g", b"#", b"/", b"//", b"\n", b" ", b"\r\n", b"-1", b"0", b"1",
            b"3", b"-4", b"2147483648", b"-2147483649", b"18446744073709551621", b"9" * 5000, b"1e999", b"nan",
            b"-inf", b"1e-320", b"0x10", b"\xff", b"\x00", b"f 1 2 3\n", b"v 0 0 0\n", b"f -1 -2 -3\n",
            b"f 1/1/1 2//2 3/3\n"],
    "svg": [b"<g>", b"</g>", b"<g transform='scale(1e308)'>", b"<svg>", b"</svg>", b"<path d='", b"'/>", b" Z",
            b"M0,0", b"C1,2 3,4 5,6", b"Q1,1 2,2", b"A1e308,1e-308 0 1 1 5,5", b"A0,0 0 0 0 1,1", b"S1,1 2,2", b"T3,3",
            b"H1e999", b"V-1e999", b"l", b"1e999", b"NaN", b"-", b".", b"e", b",", b"rotate(90,1,1)",
            b"matrix(1e308,0,0,1e308,0,0)", b"skewX(90)", b"<polygon points='0,0 1,0 1,1'/>",
            b"<rect width='1' height='1'/>", b"<circle r='1e-300'/>", b"<defs>", b"</defs>", b"<!ENTITY a 'aaaa'>",
            b"&a;", b"<![CDATA[", b"]]>", b"<!--", b"-->", b"\xff", b"\x00", b"<?xml version='1.0'?>"],
    "png": [b"IHDR", b"IDAT", b"PLTE", b"tRNS", b"IEND", b"\x00\x00\x00\x00", b"\xff\xff\xff\xff",
            b"\x00\x00\x4e\x20", b"\x7f\xff\xff\xff", b"\x01", b"\x02", b"\x03", b"\x04", b"\x05", b"\x08",
            b"\x10", b"\x06", b"\x78\x9c", b"\x00" * 64],
}


def fix_crcs(data):
    """Every chunk's CRC recomputed (the chunk layout as found; a bad length ends the walk)."""
    b = bytearray(data)
    pos = 8
    while pos + 12 <= len(b):
        length = struct.unpack(">I", b[pos:pos + 4])[0]
        end = pos + 12 + length
        if end > len(b):
            break
        b[end - 4:end] = struct.pack(">I", zlib.crc32(bytes(b[pos + 4:end - 4])))
        pos = end
    return bytes(b)


def mutate(rng, raw, kind):
    b = bytearray(raw)
    for _ in range(rng.randint(1, 8)):
        op = rng.randrange(7)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[i % len(b)] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i:i] = bytes([rng.randrange(256)])
        elif op == 2 and b:
            del b[i % len(b):i % len(b) + rng.randint(1, 32)]
        elif op in (3, 4):
            b[i:i] = rng.choice(TOKENS[kind])
        elif op == 5 and b:
            j = rng.randrange(len(b))
            piece = b[j:j + rng.randint(1, 256)]
            b[i:i] = piece * rng.choice([1, 1, 2, 16])
        elif op == 6 and rng.random() < 0.2:
            del b[i:]
    out = bytes(b)
    if kind == "png" and rng.random() < 0.5:
        out = fix_crcs(out)
    return out


def _on_alarm(signum, frame):
    raise Hang(f"one input took more than {TIME_LIMIT} s")


def _message_ok(e):
    text = str(e)
    return text.strip() and "\n" not in text and len(text) <= MAX_MESSAGE


CHANNELS = pngread.CHANNELS


def run_one(kind, data, tracer, rng_channel=0):
    """None, or a description of the finding."""
    sys.settrace(tracer)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
    try:
        if kind == "obj":
            try:
                objio.parse_obj(data, "fuzz.obj")
            except objio.ObjError as e:
                if not _message_ok(e):
                    return f"ObjError message is not one line of <= {MAX_MESSAGE} characters: {str(e)[:2000]!r}"
        elif kind == "svg":
            try:
                sources2d.svg_contour(data, what="fuzz.svg")
            except sources2d.SourceError as e:
                if not _message_ok(e):
                    return f"SourceError message is not one line of <= {MAX_MESSAGE} characters: {str(e)[:2000]!r}"
        else:
            channel = CHANNELS[rng_channel % len(CHANNELS)]
            results = {}
            decoders = ("own", "pillow") if pngread.pillow_available() else ("own",)
            for decoder in decoders:
                try:
                    results[decoder] = bytes(pngread.decode_png(data, channel, decoder=decoder)[2])
                except pngread.PNGError as e:
                    if not _message_ok(e):
                        return f"PNGError message is not one line: {str(e)[:2000]!r}"
                    results[decoder] = ("error", str(e))
            if len(results) == 2:
                own, pil = results["own"], results["pillow"]
                if "16-bit" in str(pil) or "'pillow' does not keep" in str(pil):
                    return None  # Pillow is not used for 16-bit files
                if isinstance(own, bytes) != isinstance(pil, bytes) or (isinstance(own, bytes) and own != pil):
                    def show(r):
                        return r[1] if isinstance(r, tuple) else f"{len(r)} bytes"
                    return f"decoders disagree on channel {channel}: own {show(own)[:300]!r}, pillow {show(pil)[:300]!r}"
    except BaseException:  # noqa: B902 — every other exception is the finding
        return traceback.format_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        sys.settrace(None)
    return None


WATCHED = {
    "obj": ("objio.py",),
    "svg": ("sources2d.py",),
    "png": ("pngread.py",),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=sorted(WATCHED))
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--artifacts", default=None)
    ap.add_argument("--corpus", default=None)
    ap.add_argument("replay", nargs="*")
    args = ap.parse_args()
    kind = args.kind
    artifacts = args.artifacts or os.path.join(ROOT, "build-fuzz", f"artifacts-{kind}")
    corpus_dir = args.corpus or os.path.join(HERE, "corpus", kind)
    signal.signal(signal.SIGALRM, _on_alarm)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft > MEMORY_LIMIT:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, hard))
    watched = tuple(os.path.join(ROOT, "addon", "sketch_transfer", n) for n in WATCHED[kind])
    tracer = Tracer(watched)

    if args.replay:
        bad = 0
        for p in args.replay:
            with open(p, "rb") as f:
                data = f.read()
            for ch in range(len(CHANNELS) if kind == "png" else 1):
                finding = run_one(kind, data, tracer, ch)
                if finding:
                    break
            print(f"{p}: {'FAIL' if finding else 'ok'}")
            if finding:
                print(finding)
                bad += 1
        return 1 if bad else 0

    rng = random.Random(args.seed)
    corpus = []
    for name in sorted(os.listdir(corpus_dir)):
        with open(os.path.join(corpus_dir, name), "rb") as f:
            data = f.read()
        run_one(kind, data, tracer)
        corpus.append(data)
    os.makedirs(artifacts, exist_ok=True)
    start = last_print = time.monotonic()
    execs = findings = 0
    seen = set()
    slowest = (0.0, b"")
    while time.monotonic() - start < args.seconds:
        new = mutate(rng, rng.choice(corpus), kind)
        if len(new) > MAX_INPUT:
            continue
        tracer.new = False
        t0 = time.monotonic()
        finding = run_one(kind, new, tracer, rng.randrange(len(CHANNELS)))
        took = time.monotonic() - t0
        execs += 1
        if took > slowest[0]:
            slowest = (took, new)
        if tracer.new and len(corpus) < 5000:
            corpus.append(new)
        if finding:
            sig = finding.strip().splitlines()[-1][:200]
            if sig not in seen:
                seen.add(sig)
                findings += 1
                stem = os.path.join(artifacts, f"{kind}-crash-{findings}")
                with open(stem + ".bin", "wb") as f:
                    f.write(new)
                with open(stem + ".txt", "w") as f:
                    f.write(finding)
                print(f"#{execs} FINDING {sig} -> {stem}.bin", flush=True)
        if time.monotonic() - last_print > 30:
            last_print = time.monotonic()
            print(f"#{execs} lines: {len(tracer.lines)} corpus: {len(corpus)} findings: {findings} "
                  f"exec/s: {execs / (last_print - start):.0f}", flush=True)
    elapsed = time.monotonic() - start
    with open(os.path.join(artifacts, f"{kind}-slowest.bin"), "wb") as f:
        f.write(slowest[1])
    print(f"slowest input: {slowest[0]:.2f} s (saved as {kind}-slowest.bin)")
    print(f"DONE {kind}: {execs} executions in {elapsed:.0f} s, lines covered in {', '.join(WATCHED[kind])}: "
          f"{len(tracer.lines)}, corpus: {len(corpus)}, distinct findings: {findings}", flush=True)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
