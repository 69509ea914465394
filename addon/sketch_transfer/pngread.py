# SPDX-License-Identifier: GPL-3.0-or-later
"""A small pure-Python PNG decoder for 2D sources (masks): no bpy, no numpy, only ``zlib``.

It decodes what masks and hand-made frames use: every colour type (greyscale, RGB, palette,
greyscale + alpha, RGBA), bit depths 1/2/4/8/16 where the format allows them, all five scanline
filters, and palette transparency (tRNS). Interlaced (Adam7) files are rejected with a clear
error; re-save them without interlacing. The result is one 8-bit channel, row-major, y down::

    width, height, pixels = read_png("masks/00000.png")          # luminance
    width, height, alpha = read_png("frame.png", channel="alpha")

Written from the PNG specification (W3C, Portable Network Graphics, 2nd edition), sections 7–9
and 11 (chunk layout, filters, colour types and bit depths).
"""

import struct
import zlib

__all__ = ["PNGError", "CHANNELS", "decode_png", "read_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# colour type -> (samples per pixel, allowed bit depths)
_COLOUR_TYPES = {
    0: (1, (1, 2, 4, 8, 16)),  # greyscale
    2: (3, (8, 16)),           # RGB
    3: (1, (1, 2, 4, 8)),      # palette index
    4: (2, (8, 16)),           # greyscale + alpha
    6: (4, (8, 16)),           # RGBA
}

CHANNELS = ("luminance", "red", "green", "blue", "alpha", "index")

# Bytes of the raw pixel data must not exceed this (a guard against decompression bombs);
# 16k x 16k RGBA at 16 bits is far beyond any mask.
_MAX_RAW_BYTES = 1 << 31


class PNGError(ValueError):
    """The file is not a PNG this decoder can read; the message says why."""


def read_png(path, channel="luminance"):
    """Decodes the PNG file at ``path``; see :func:`decode_png`."""
    with open(path, "rb") as f:
        data = f.read()
    try:
        return decode_png(data, channel)
    except PNGError as e:
        raise PNGError(f"{path}: {e}") from None


def decode_png(data, channel="luminance"):
    """Decodes PNG ``data`` (bytes) into ``(width, height, pixels)``.

    ``pixels`` is a ``bytes`` object of ``width * height`` 8-bit values, row-major, first row at
    the top. ``channel`` selects what each byte holds:

    * ``"luminance"`` — grey for greyscale images; otherwise Rec. 601 luma
      ``(299 R + 587 G + 114 B) / 1000`` of the (palette) colour. Alpha is ignored.
    * ``"red"``, ``"green"``, ``"blue"`` — one colour channel (grey images give their grey).
    * ``"alpha"`` — the alpha channel, palette transparency from tRNS, or 255 when there is none.
    * ``"index"`` — the raw palette index (palette images only), e.g. object ids in label masks.

    16-bit samples keep their high byte; 1/2/4-bit greys are scaled to 0..255.
    """
    if channel not in CHANNELS:
        raise PNGError(f"unknown channel {channel!r}; use one of {', '.join(CHANNELS)}")
    header, palette, trns, compressed = _read_chunks(bytes(data))
    width, height, depth, colour, interlace = header
    samples, _ = _COLOUR_TYPES[colour]
    if interlace != 0:
        raise PNGError("the image is interlaced (Adam7), which this decoder does not support; "
                       "re-save it without interlacing")
    if colour == 3 and palette is None:
        raise PNGError("the palette image has no PLTE chunk")
    if channel == "index" and colour != 3:
        raise PNGError("channel 'index' needs a palette image, but this one has colour type "
                       f"{colour}")

    bits_per_pixel = samples * depth
    row_bytes = (width * bits_per_pixel + 7) // 8
    expected = (row_bytes + 1) * height
    if expected > _MAX_RAW_BYTES:
        raise PNGError(f"the image is {width} x {height}, too large to decode here")
    try:
        decompressor = zlib.decompressobj()
        raw = decompressor.decompress(compressed, expected + 1)
    except zlib.error as e:
        raise PNGError(f"the image data is not valid zlib data ({e})") from None
    if len(raw) < expected:
        raise PNGError(f"the image data holds {len(raw)} bytes, but {width} x {height} at "
                       f"{bits_per_pixel} bits per pixel needs {expected}")

    rows = _unfilter(raw, height, row_bytes, max(1, bits_per_pixel // 8))
    return width, height, _select(rows, width, height, depth, colour, palette, trns, channel)


def _read_chunks(data):
    if not data.startswith(_SIGNATURE):
        raise PNGError("not a PNG file (wrong signature)")
    pos = len(_SIGNATURE)
    header = palette = trns = None
    idat = []
    while True:
        if pos + 8 > len(data):
            raise PNGError("the file ends before its IEND chunk")
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        crc_bytes = data[pos + 8 + length:pos + 12 + length]
        if len(body) != length or len(crc_bytes) != 4:
            raise PNGError(f"chunk {kind!r} is truncated")
        if zlib.crc32(kind + body) != struct.unpack(">I", crc_bytes)[0]:
            raise PNGError(f"chunk {kind.decode('latin-1')} has a bad CRC (the file is damaged)")
        pos += 12 + length
        if kind == b"IHDR":
            if length != 13:
                raise PNGError("the IHDR chunk has the wrong size")
            width, height, depth, colour, method, filt, interlace = struct.unpack(">IIBBBBB", body)
            if width == 0 or height == 0:
                raise PNGError(f"the image is {width} x {height}; both sides must be at least 1")
            if colour not in _COLOUR_TYPES:
                raise PNGError(f"unknown colour type {colour}")
            if depth not in _COLOUR_TYPES[colour][1]:
                raise PNGError(f"bit depth {depth} is not allowed for colour type {colour}")
            if method != 0 or filt != 0:
                raise PNGError("unknown compression or filter method")
            header = (width, height, depth, colour, interlace)
        elif header is None:
            raise PNGError("the first chunk is not IHDR")
        elif kind == b"PLTE":
            if length % 3 != 0 or length == 0:
                raise PNGError("the PLTE chunk size is not a multiple of 3")
            palette = body
        elif kind == b"tRNS":
            trns = body
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if not idat:
        raise PNGError("the file has no image data (IDAT)")
    return header, palette, trns, b"".join(idat)


_LOW7 = {}


def _add_rows(a, b):
    """Byte-wise (a + b) mod 256 of two equal-length byte strings, carries kept inside each byte:
    the low seven bits are summed as wide integers, and the top bit is the XOR of the operands'
    top bits and the carry into it."""
    n = len(a)
    low = _LOW7.get(n)
    if low is None:
        low = _LOW7[n] = (int.from_bytes(b"\x7f" * n, "big"), int.from_bytes(b"\x80" * n, "big"))
    m7, m8 = low
    x = int.from_bytes(a, "big")
    y = int.from_bytes(b, "big")
    return (((x & m7) + (y & m7)) ^ ((x ^ y) & m8)).to_bytes(n, "big")


def _unfilter(raw, height, row_bytes, bpp):
    """Undoes the per-scanline filters (PNG spec §9.2): returns the list of reconstructed rows."""
    rows = []
    prev = bytes(row_bytes)
    stride = row_bytes + 1
    for y in range(height):
        kind = raw[y * stride]
        line = raw[y * stride + 1:(y + 1) * stride]
        if kind == 0:
            out = line
        elif kind == 2:
            out = _add_rows(line, prev)
        elif kind in (1, 3, 4):
            if not any(line) and not any(prev):
                out = line  # a blank row stays blank under Sub, Average and Paeth
            else:
                out = bytearray(line)
                if kind == 1:
                    for i in range(bpp, row_bytes):
                        out[i] = (out[i] + out[i - bpp]) & 255
                elif kind == 3:
                    for i in range(bpp):
                        out[i] = (out[i] + (prev[i] >> 1)) & 255
                    for i in range(bpp, row_bytes):
                        out[i] = (out[i] + ((out[i - bpp] + prev[i]) >> 1)) & 255
                else:
                    for i in range(bpp):
                        out[i] = (out[i] + prev[i]) & 255  # Paeth with a = c = 0 picks b
                    for i in range(bpp, row_bytes):
                        a = out[i - bpp]
                        b = prev[i]
                        c = prev[i - bpp]
                        p = a + b - c
                        pa = abs(p - a)
                        pb = abs(p - b)
                        pc = abs(p - c)
                        if pa <= pb and pa <= pc:
                            pred = a
                        elif pb <= pc:
                            pred = b
                        else:
                            pred = c
                        out[i] = (out[i] + pred) & 255
                out = bytes(out)
        else:
            raise PNGError(f"row {y} has unknown filter type {kind}")
        rows.append(out)
        prev = out
    return rows


def _unpack_bits(row, width, depth):
    """Samples of a 1/2/4-bit row as a list of ints, most significant bits first."""
    per_byte = 8 // depth
    mask = (1 << depth) - 1
    shifts = [8 - depth * (k + 1) for k in range(per_byte)]
    out = []
    for byte in row:
        out.extend((byte >> s) & mask for s in shifts)
    return out[:width]


def _luma(r, g, b):
    if r == g == b:
        return bytes(r)
    return bytes([(299 * x + 587 * y + 114 * z + 500) // 1000 for x, y, z in zip(r, g, b)])


def _select(rows, width, height, depth, colour, palette, trns, channel):
    samples = _COLOUR_TYPES[colour][0]
    if depth < 8:
        values = []
        for row in rows:
            values.extend(_unpack_bits(row, width, depth))
        if colour == 0:
            scale = 255 // ((1 << depth) - 1)
            data = bytes(v * scale for v in values)
        else:
            data = bytes(values)  # palette indices
    else:
        data = b"".join(rows)
        if depth == 16:
            data = data[0::2]  # keep the high byte of each big-endian sample

    if colour == 3:
        if channel == "index":
            return data
        entries = len(palette) // 3
        if max(data, default=0) >= entries:
            raise PNGError(f"a pixel uses palette index {max(data)}, but the palette has only "
                           f"{entries} entries")
        r = bytes(palette[0::3]).ljust(256, b"\0")
        g = bytes(palette[1::3]).ljust(256, b"\0")
        b = bytes(palette[2::3]).ljust(256, b"\0")
        if channel == "alpha":
            table = (trns or b"")[:256].ljust(256, b"\xff")
            return data.translate(table)
        if channel == "red":
            return data.translate(r)
        if channel == "green":
            return data.translate(g)
        if channel == "blue":
            return data.translate(b)
        return _luma(data.translate(r), data.translate(g), data.translate(b))

    if channel == "alpha":
        if colour in (4, 6):
            return data[samples - 1::samples]
        return b"\xff" * (width * height)
    if colour in (0, 4):
        return data[0::samples]
    if channel == "red":
        return data[0::samples]
    if channel == "green":
        return data[1::samples]
    if channel == "blue":
        return data[2::samples]
    return _luma(data[0::samples], data[1::samples], data[2::samples])
