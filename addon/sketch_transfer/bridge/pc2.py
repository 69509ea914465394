# SPDX-License-Identifier: GPL-3.0-or-later
"""The PC2 point-cache file format (read by Blender's Mesh Cache modifier); no Blender data."""

import array
import os
import struct

from .errors import BridgeError


def write_pc2(path, frames, start, spacing):
    """Writes a PC2 point cache: header, then float32 xyz per point per sample.

    Written to ``path + ".tmp"`` and renamed over ``path`` only when complete, so a full disk (or
    any other write error) leaves no partial file and an existing cache as it was; raises
    BridgeError naming the file and the reason."""
    directory = os.path.dirname(path)
    n = len(frames[0]) // 3
    tmp = path + ".tmp"
    try:
        if directory:
            os.makedirs(directory, exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, n, float(start), float(spacing), len(frames)))
            for f in frames:
                data = f if f.typecode == "f" else array.array("f", f)
                if struct.pack("=i", 1) != struct.pack("<i", 1):
                    data = array.array("f", data)
                    data.byteswap()
                fh.write(data.tobytes())
            fh.flush()
            os.fsync(fh.fileno())  # a full disk may show only here (delayed allocation)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.remove(tmp)
        except OSError:
            pass
        size = 32 + 12 * n * len(frames)
        raise BridgeError("Cannot write the point cache '%s' (%.1f MB): %s. Nothing was changed."
                          % (path, size / 1e6, e.strerror or e)) from None


def read_pc2(path):
    """(start, spacing, frames as array('f')) of a PC2 file."""
    with open(path, "rb") as fh:
        head = fh.read(32)
        magic, version, n, start, rate, count = struct.unpack("<12siiffi", head)
        if magic != b"POINTCACHE2\0":
            raise BridgeError("'%s' is not a PC2 point cache." % path)
        frames = []
        for _ in range(count):
            f = array.array("f")
            f.frombytes(fh.read(12 * n))
            frames.append(f)
    return start, rate, frames
