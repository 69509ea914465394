# SPDX-License-Identifier: GPL-3.0-or-later
"""PNG masks for 2D sources: a small pure-Python decoder (only ``zlib``), and Pillow when installed.

It decodes what masks and hand-made frames use: every colour type (greyscale, RGB, palette,
greyscale + alpha, RGBA), bit depths 1/2/4/8/16 where the format allows them, all five scanline
filters, and palette transparency (tRNS). Interlaced (Adam7) files are rejected with a clear
error; re-save them without interlacing. The result is one 8-bit channel, row-major, y down::

    width, height, pixels = read_png("masks/00000.png")          # luminance
    width, height, alpha = read_png("frame.png", channel="alpha")

Hostile files (docs/reliability.md): the file size (``limits.MAX_PNG_BYTES``) is checked before
reading and the pixel count (``limits.MAX_MASK_PIXELS``, 64 MP) from the header, before any pixel is
decompressed. The own decoder then inflates and unfilters one row at a time into the output, so it
holds the one-byte-per-pixel result and a few rows, never the whole raw image. With
``decoder="auto"`` (the default) 8-bit and lower-depth files go to Pillow when it can be imported
(Debian: python3-pil), which is many times faster on real masks (docs/2d-sources.md has the
measurement); its result is bit-identical, because only the decoding is Pillow's: the channel
selection, palette look-up and luma below are this module's, applied to Pillow's samples.

Written from the PNG specification (W3C, Portable Network Graphics, 2nd edition), sections 7-9
and 11 (chunk layout, filters, colour types and bit depths).
"""

import io
import os
import struct
import warnings
import zlib

from . import limits

__all__ = ["PNGError", "CHANNELS", "DECODERS", "decode_png", "read_png", "read_header", "pillow_available"]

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
DECODERS = ("auto", "own", "pillow")

_PIECE = 1 << 18  # bytes read or inflated at a time


class PNGError(ValueError):
    """The file is not a PNG this decoder can read; the message says why."""


class _Header:
    __slots__ = ("width", "height", "depth", "colour", "interlace", "palette", "trns", "idat")

    @property
    def samples(self):
        return _COLOUR_TYPES[self.colour][0]


_PILLOW = None


def pillow_available():
    """True if Pillow (PIL) can be imported; imported once, on first use."""
    global _PILLOW
    if _PILLOW is None:
        try:
            from PIL import Image  # noqa: F401
            _PILLOW = True
        except Exception:  # noqa: BLE001 - a broken install counts as none
            _PILLOW = False
    return _PILLOW


def read_png(path, channel="luminance", *, decoder="auto", max_pixels=limits.MAX_MASK_PIXELS,
             max_bytes=limits.MAX_PNG_BYTES):
    """Decodes the PNG file at ``path``; see :func:`decode_png`. Raises PNGError naming the file, or
    OSError if it cannot be read."""
    limits.check_file_size(path, max_bytes, "the PNG file", PNGError)
    with open(path, "rb") as f:
        try:
            return _decode(f, channel, decoder, max_pixels, max_bytes)
        except PNGError as e:
            raise PNGError(f"{limits.clip(path)}: {e}") from None


def decode_png(data, channel="luminance", *, decoder="auto", max_pixels=limits.MAX_MASK_PIXELS):
    """Decodes PNG ``data`` (bytes) into ``(width, height, pixels)``.

    ``pixels`` is a bytes-like object (``bytes`` or ``bytearray``) of ``width * height`` 8-bit values, row-major,
    first row at the top. ``channel`` selects what each byte holds:

    * ``"luminance"`` — grey for greyscale images; otherwise Rec. 601 luma
      ``(299 R + 587 G + 114 B) / 1000`` of the (palette) colour. Alpha is ignored.
    * ``"red"``, ``"green"``, ``"blue"`` — one colour channel (grey images give their grey).
    * ``"alpha"`` — the alpha channel, palette transparency from tRNS, or 255 when there is none.
    * ``"index"`` — the raw palette index (palette images only), e.g. object ids in label masks.

    16-bit samples keep their high byte; 1/2/4-bit greys are scaled to 0..255. ``decoder``: "auto"
    (Pillow when available, except for 16-bit files), "own" or "pillow". Images of more than
    ``max_pixels`` pixels are refused from their header.
    """
    return _decode(io.BytesIO(bytes(data)), channel, decoder, max_pixels)


def read_header(f, max_bytes=limits.MAX_PNG_BYTES):
    """Walks the chunks of an open PNG file up to IEND, checking every CRC, without inflating
    anything; returns a header with width, height, depth, colour, interlace, palette, trns and the
    (offset, length) of every IDAT chunk. Memory: one piece of 256 KiB at a time."""
    if f.read(8) != _SIGNATURE:
        raise PNGError("not a PNG file (wrong signature)")
    h = None
    idat = []
    pos = 8
    while True:
        if pos > max_bytes:  # a pipe or device of endless chunks
            raise PNGError(f"no IEND chunk within the limit of {limits.mib(max_bytes)} for such files")
        head = f.read(8)
        if len(head) < 8:
            raise PNGError("the file ends before its IEND chunk")
        length, kind = struct.unpack(">I4s", head)
        name = kind.decode("ascii") if kind.isalpha() else repr(kind)  # a damaged name may hold a newline
        keep = kind in (b"IHDR", b"PLTE", b"tRNS")
        crc = zlib.crc32(kind)
        body = []
        left = length
        while left:
            piece = f.read(min(left, _PIECE))
            if not piece:
                raise PNGError(f"chunk {name!r} is truncated")
            crc = zlib.crc32(piece, crc)
            if keep:
                body.append(piece)
            left -= len(piece)
        crc_bytes = f.read(4)
        if len(crc_bytes) != 4:
            raise PNGError(f"chunk {name!r} is truncated")
        if crc != struct.unpack(">I", crc_bytes)[0]:
            raise PNGError(f"chunk {name} has a bad CRC (the file is damaged)")
        if not kind.isalpha():  # PNG spec 5.3: four ASCII letters (Pillow refuses others too)
            raise PNGError(f"a chunk type is {name}, not four letters (the file is damaged)")
        body = b"".join(body)
        if kind == b"IHDR":
            if h is not None:  # found by fuzz_inputs.py png: Pillow reads the first, this read the last
                raise PNGError("the file has a second IHDR chunk")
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
            if interlace not in (0, 1):
                raise PNGError(f"unknown interlace method {interlace}")
            h = _Header()
            h.width, h.height, h.depth, h.colour, h.interlace = width, height, depth, colour, interlace
            h.palette = h.trns = None
        elif h is None:
            raise PNGError("the first chunk is not IHDR")
        elif kind == b"PLTE":
            if length % 3 != 0 or length == 0:
                raise PNGError("the PLTE chunk size is not a multiple of 3")
            h.palette = body
        elif kind == b"tRNS":
            h.trns = body
        elif kind == b"IDAT":
            idat.append((pos + 8, length))
        elif kind == b"IEND":
            break
        pos += 12 + length
    if not idat:
        raise PNGError("the file has no image data (IDAT)")
    h.idat = idat
    return h


def _decode(f, channel, decoder, max_pixels, max_bytes=limits.MAX_PNG_BYTES):
    if channel not in CHANNELS:
        raise PNGError(f"unknown channel {limits.short_repr(channel)}; use one of {', '.join(CHANNELS)}")
    if decoder not in DECODERS:
        raise PNGError(f"unknown decoder {limits.short_repr(decoder)}; use one of {', '.join(DECODERS)}")
    h = read_header(f, max_bytes)
    width, height, colour = h.width, h.height, h.colour
    if width * height > max_pixels:
        raise PNGError(f"the image is {width} x {height} = {width * height:,} pixels, more than the limit "
                       f"of {max_pixels:,} pixels per mask")
    if h.interlace != 0:
        raise PNGError("the image is interlaced (Adam7), which this decoder does not support; "
                       "re-save it without interlacing")
    if colour == 3 and h.palette is None:
        raise PNGError("the palette image has no PLTE chunk")
    if channel == "index" and colour != 3:
        raise PNGError("channel 'index' needs a palette image, but this one has colour type "
                       f"{colour}")
    use_pillow = decoder == "pillow" or (decoder == "auto" and h.depth <= 8 and pillow_available())
    if use_pillow:
        if decoder == "pillow" and not pillow_available():
            raise PNGError("decoder 'pillow' was asked for, but Pillow (PIL) cannot be imported")
        if h.depth == 16:
            raise PNGError("decoder 'pillow' does not keep the high byte of 16-bit samples; use 'own'")
        _check_inflated_size(f, h)
        pixels = _decode_pillow(f, h, channel)
    else:
        pixels = _decode_own(f, h, channel)
    return width, height, pixels


def _idat_stream(f, idat):
    """The compressed image data, in pieces of at most 256 KiB (the CRCs were checked by read_header)."""
    for offset, length in idat:
        f.seek(offset)
        left = length
        while left:
            piece = f.read(min(left, _PIECE))
            if not piece:
                raise PNGError("the file changed while it was read")
            left -= len(piece)
            yield piece


def _check_inflated_size(f, h):
    """Inflates (and drops) the image data to check it holds every row: Pillow fills a short stream
    with black rows, the own decoder refuses it, and both must agree. Costs a zlib pass, no memory."""
    bits_per_pixel = h.samples * h.depth
    needed = ((h.width * bits_per_pixel + 7) // 8 + 1) * h.height
    inflate = zlib.decompressobj()
    got = 0
    try:
        for piece in _idat_stream(f, h.idat):
            while piece and got < needed:
                got += len(inflate.decompress(piece, _PIECE))
                piece = inflate.unconsumed_tail
            if got >= needed:
                return
        got += len(inflate.flush())
    except zlib.error as e:
        raise PNGError(f"the image data is not valid zlib data ({e})") from None
    if got < needed:
        raise PNGError(f"the image data holds {got} bytes, but {h.width} x {h.height} at "
                       f"{bits_per_pixel} bits per pixel needs {needed}")


def _decode_own(f, h, channel):
    """Inflates and unfilters row by row (PNG spec 9.2) into the width x height output."""
    width, height, depth, colour = h.width, h.height, h.depth, h.colour
    bits_per_pixel = h.samples * depth
    row_bytes = (width * bits_per_pixel + 7) // 8
    stride = row_bytes + 1
    bpp = max(1, bits_per_pixel // 8)
    select = _row_selector(h, channel)
    out = bytearray(width * height)
    inflate = zlib.decompressobj()
    pieces = _idat_stream(f, h.idat)
    buf = bytearray()
    at = 0
    got = 0
    prev = bytes(row_bytes)
    for y in range(height):
        while len(buf) - at < stride:
            if inflate.unconsumed_tail:
                src = inflate.unconsumed_tail
            else:
                src = next(pieces, None)
                if src is None:
                    src = b""
            try:
                more = inflate.decompress(src, _PIECE) if src else inflate.flush()
            except zlib.error as e:
                raise PNGError(f"the image data is not valid zlib data ({e})") from None
            if not more and not src:
                needed = stride * height
                raise PNGError(f"the image data holds {got + len(buf) - at} bytes, but {width} x {height} at "
                               f"{bits_per_pixel} bits per pixel needs {needed}")
            if at > _PIECE:
                del buf[:at]
                at = 0
            buf += more
        kind = buf[at]
        line = bytes(buf[at + 1:at + stride])
        at += stride
        got += stride
        row = _unfilter_row(kind, line, prev, bpp, y)
        out[y * width:(y + 1) * width] = select(row)
        prev = row
    return out


def _row_selector(h, channel):
    """A function: one unfiltered row -> its ``width`` output bytes for ``channel``."""
    width, depth, colour, samples = h.width, h.depth, h.colour, h.samples
    if depth < 8:
        per_byte = 8 // depth
        mask = (1 << depth) - 1
        shifts = [8 - depth * (k + 1) for k in range(per_byte)]
        # one table per position within the byte: byte -> sample (scaled for grey)
        scale = 255 // mask if colour == 0 else 1
        tables = [bytes(((b >> s) & mask) * scale for b in range(256)) for s in shifts]

        def unpack(row):
            parts = [row.translate(t) for t in tables]
            merged = bytearray(len(row) * per_byte)
            for k, p in enumerate(parts):
                merged[k::per_byte] = p
            return bytes(merged[:width])
    elif depth == 16:
        def unpack(row):
            return row[0::2]  # the high byte of each big-endian sample
    else:
        def unpack(row):
            return row
    if colour == 3:
        return _palette_selector(h, channel, unpack)
    return lambda row: _pick(unpack(row), samples, colour, channel, width)


def _palette_selector(h, channel, unpack):
    entries = len(h.palette) // 3
    if channel == "index":
        table = None
    elif channel == "alpha":
        table = (h.trns or b"")[:256].ljust(256, b"\xff")
    else:
        r = bytes(h.palette[0::3]).ljust(256, b"\0")
        g = bytes(h.palette[1::3]).ljust(256, b"\0")
        b = bytes(h.palette[2::3]).ljust(256, b"\0")
        table = {"red": r, "green": g, "blue": b}.get(channel)
        if table is None:  # luminance: the luma of each palette entry, looked up per pixel
            table = bytes((299 * x + 587 * y + 114 * z + 500) // 1000 for x, y, z in zip(r, g, b))

    def select(row):
        data = unpack(row)
        if channel != "index" and data and max(data) >= entries:
            raise PNGError(f"a pixel uses palette index {max(data)}, but the palette has only "
                           f"{entries} entries")
        return data if table is None else data.translate(table)
    return select


def _pick(data, samples, colour, channel, width):
    """One channel of a row of 8-bit samples (greyscale, grey+alpha, RGB or RGBA)."""
    if channel == "alpha":
        if colour in (4, 6):
            return data[samples - 1::samples]
        return b"\xff" * width
    if colour in (0, 4):
        return data[0::samples]
    if channel == "red":
        return data[0::samples]
    if channel == "green":
        return data[1::samples]
    if channel == "blue":
        return data[2::samples]
    return _luma(data[0::samples], data[1::samples], data[2::samples])


def _decode_pillow(f, h, channel):
    """Pillow decodes; the channel selection is the own one, so both decoders give the same bytes."""
    from PIL import Image

    f.seek(0)
    width, height, colour = h.width, h.height, h.colour
    try:
        with warnings.catch_warnings():
            # the own limit is checked already; Pillow's bomb warning would print a second line
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(f, formats=["PNG"]) as im:
                if im.size != (width, height):
                    raise PNGError(f"Pillow reads {im.size[0]} x {im.size[1]}, the header says {width} x {height}")
                im.load()
                mode = im.mode
                if colour == 3:
                    if mode != "P":
                        raise PNGError(f"Pillow decoded the palette image as mode {mode}")
                    return _palette_selector(h, channel, lambda row: row)(_tobytes(im))
                if colour in (0, 4):
                    if channel == "alpha":
                        return _tobytes(im.getchannel("A")) if colour == 4 else b"\xff" * (width * height)
                    if mode == "L":
                        return _tobytes(im)
                    return _tobytes(im.getchannel(0) if mode == "LA" else im.convert("L"))
                bands = {"red": "R", "green": "G", "blue": "B", "alpha": "A"}
                if channel == "alpha" and colour == 2:
                    return b"\xff" * (width * height)
                if channel in bands:
                    return _tobytes(im.getchannel(bands[channel]))
                r, g, b = (_tobytes(im.getchannel(c)) for c in "RGB")
                out = bytearray(width * height)
                for y in range(height):  # the own luma, row by row, to stay bit-identical
                    s = slice(y * width, (y + 1) * width)
                    out[s] = _luma(r[s], g[s], b[s])
                return out
    except PNGError:
        raise
    except MemoryError:
        raise
    except Exception as e:  # noqa: BLE001 - Pillow raises OSError, SyntaxError, ValueError, zlib.error...
        raise PNGError(f"Pillow cannot decode the image ({limits.clip(e)})") from None


def _tobytes(im, band=256):
    """The bytes of a one-band 8-bit Pillow image, copied band by band into one bytearray: Pillow's
    own tobytes() joins a list of chunks, which holds the result twice at its peak."""
    width, height = im.size
    out = bytearray(width * height)
    for y in range(0, height, band):
        y1 = min(y + band, height)
        out[y * width:y1 * width] = im.crop((0, y, width, y1)).tobytes()
    return out


def _unfilter_row(kind, line, prev, bpp, y):
    """Undoes one scanline's filter (PNG spec 9.2); returns the reconstructed row (bytes)."""
    row_bytes = len(line)
    if kind == 0:
        return line
    if kind == 2:
        return _add_rows(line, prev)
    if kind not in (1, 3, 4):
        raise PNGError(f"row {y} has unknown filter type {kind}")
    if not any(line) and not any(prev):
        return line  # a blank row stays blank under Sub, Average and Paeth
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
    return bytes(out)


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


def _luma(r, g, b):
    if r == g == b:
        return bytes(r)
    return bytes([(299 * x + 587 * y + 114 * z + 500) // 1000 for x, y, z in zip(r, g, b)])
