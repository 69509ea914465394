# SPDX-License-Identifier: GPL-3.0-or-later
"""Input limits and short messages: what keeps a hostile or mistaken input file from exhausting
memory or time before it is refused with one line (docs/reliability.md, "Input limits").

Every reader checks its limit from what it can see before the expensive work: a file's size before
reading it, a PNG's width and height from its header before decoding, a contour's point count while
it is built. The limits are far above any real animation (the largest data set here is an 8,431-vertex
horse, masks of 854 x 480) and small enough that refusing takes a second, not a swap storm.

Readers take their limit as a keyword argument (``max_bytes=``, ``max_pixels=``, ...) defaulting to
these values, so that tests can try a bomb against a small limit instead of building a real one.

bpy-free and dependency-free: imported by objio, pngread, sources2d, jobfile and the add-on.
"""

import os

__all__ = ["MAX_JOB_BYTES", "MAX_OBJ_BYTES", "MAX_SVG_BYTES", "MAX_PNG_BYTES", "MAX_CONTOUR_JSON_BYTES",
           "MAX_MASK_PIXELS", "MAX_CONTOUR_POINTS", "MAX_SVG_ELEMENTS", "MAX_INDEX", "MESSAGE_VALUE",
           "clip", "short_repr", "check_file_size", "read_limited", "mib"]

# File sizes, checked with os.stat before a file is read.
MAX_JOB_BYTES = 16 << 20            # a job is written by a person or a small script
MAX_OBJ_BYTES = 256 << 20           # about 2.5 M vertices; reading peaks at ~8.5x the file (docs)
MAX_SVG_BYTES = 16 << 20            # one frame of a hand-drawn or exported SVG animation
MAX_PNG_BYTES = 256 << 20           # compressed; the decoded size is bounded by MAX_MASK_PIXELS
MAX_CONTOUR_JSON_BYTES = 256 << 20  # a contour file holds every frame of a 2D source

# Decoded sizes.
MAX_MASK_PIXELS = 64_000_000        # pixels per mask (64 MP: 8000 x 8000), checked from the PNG header
MAX_CONTOUR_POINTS = 250_000        # points of one contour (traced, read from JSON or flattened from SVG)
MAX_SVG_ELEMENTS = 1_000_000        # elements visited per SVG frame (the walk is iterative: no depth limit)
MAX_INDEX = 2**31 - 1               # vertex indices and counts are int32 in the C core

MESSAGE_VALUE = 80                  # characters of a user's value quoted in an error message


def clip(text, limit=MESSAGE_VALUE):
    """``text`` cut to ``limit`` characters, the cut marked with an ellipsis; one line."""
    text = str(text)
    if "\n" in text or "\r" in text:
        text = text.replace("\r", "\\r").replace("\n", "\\n")
    if len(text) <= limit:
        return text
    return text[:max(limit - 1, 1)] + "\u2026"


def short_repr(value, limit=MESSAGE_VALUE):
    """``repr(value)`` cut to ``limit`` characters. Strings and bytes are cut before repr, so a 10 MB
    value costs no 10 MB copy."""
    if isinstance(value, (str, bytes, bytearray)) and len(value) > limit:
        return clip(repr(value[:limit]), limit)
    return clip(repr(value), limit)


def mib(n):
    """A byte count for a message: '16 MiB', '1.5 GiB', '300 bytes'."""
    if n >= 1 << 30:
        return f"{n / (1 << 30):.3g} GiB"
    if n >= 1 << 20:
        return f"{n / (1 << 20):.3g} MiB"
    if n >= 1 << 10:
        return f"{n / (1 << 10):.3g} KiB"
    return f"{n} bytes"


def check_file_size(path, limit, what, error):
    """Raises ``error(message)`` if the file at ``path`` is larger than ``limit`` bytes; the message
    names the file, its size and the limit. OSError (a missing file) is left to the reader."""
    try:
        size = os.stat(path).st_size
    except OSError:
        return
    if size > limit:
        raise error(f"{what} {clip(path)} is {mib(size)}, more than the limit of {mib(limit)} for such files")


def read_limited(f, limit, what, path, error):
    """``f.read()`` of at most ``limit`` bytes (characters in text mode): a device, a pipe or a file
    growing while it is read (whose os.stat size said nothing) is refused like a large file."""
    data = f.read(limit + 1)
    if len(data) > limit:
        raise error(f"{what} {clip(path)} holds more than the limit of {mib(limit)} for such files")
    return data
