# SPDX-License-Identifier: GPL-3.0-or-later
"""Reading the vertices and faces of a PLY file (ASCII, binary little- or big-endian).

What is read: the ``vertex`` element's ``x``, ``y``, ``z`` (any scalar type) and the ``face``
element's vertex list (``vertex_indices`` or ``vertex_index``); every other property and element is
skipped. The result is an :class:`objio.ObjMesh` (polygons kept, fan-triangulated as objio does),
so a PLY frame and an OBJ frame are the same thing to the code that uses them. No Blender data.
"""

import struct
from array import array

from . import limits
from .objio import ObjMesh

__all__ = ["PlyError", "read_ply", "count_vertices"]

# PLY scalar types -> struct codes (both the old and the sized names)
_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
          "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
          "float": "f", "float32": "f", "double": "d", "float64": "d"}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_MAX_HEADER = 64 * 1024


class PlyError(ValueError):
    """A malformed or unsupported PLY file; the message starts with the file's path."""


def _header(path, data):
    """(format, elements, offset of the body): elements are [name, count, [(prop, type, list count type)]]."""
    end = data.find(b"end_header", 0, _MAX_HEADER)
    if not data.startswith(b"ply") or end < 0:
        raise PlyError(f"{path}: not a PLY file (no 'ply' ... 'end_header' header)")
    nl = data.find(b"\n", end)
    body = len(data) if nl < 0 else nl + 1
    fmt, elements = None, []
    for number, raw in enumerate(data[:end].split(b"\n")[1:], 2):
        words = raw.decode("latin-1").split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) < 2 or words[1] not in _FORMATS:
                raise PlyError(f"{path}:{number}: unknown format {' '.join(words[1:2])!r} (ascii, "
                               "binary_little_endian or binary_big_endian)")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                line = limits.clip(raw.decode("latin-1"), 80)
                raise PlyError(f"{path}:{number}: expected 'element NAME COUNT', got {line!r}")
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property":
            if not elements:
                raise PlyError(f"{path}:{number}: a property before any element")
            if len(words) == 5 and words[1] == "list" and words[2] in _TYPES and words[3] in _TYPES:
                elements[-1][2].append((words[4], _TYPES[words[3]], _TYPES[words[2]]))
            elif len(words) == 3 and words[1] in _TYPES:
                elements[-1][2].append((words[2], _TYPES[words[1]], None))
            else:
                raise PlyError(f"{path}:{number}: cannot read the property {limits.clip(raw.decode('latin-1'), 80)!r}")
    if fmt is None:
        raise PlyError(f"{path}: the header has no 'format' line")
    return fmt, elements, body


def _vertex_element(path, elements):
    for name, count, props in elements:
        if name == "vertex":
            names = [p[0] for p in props]
            for axis in ("x", "y", "z"):
                if axis not in names:
                    raise PlyError(f"{path}: the vertex element has no {axis!r} property")
            return count
    raise PlyError(f"{path}: no 'vertex' element")


def count_vertices(path):
    """The vertex count the header declares (a quick check without reading the body)."""
    limits.check_file_size(path, limits.MAX_OBJ_BYTES, "the PLY file", PlyError)
    with open(path, "rb") as f:
        head = f.read(_MAX_HEADER)
    _fmt, elements, _body = _header(path, head)
    return _vertex_element(path, elements)


def read_ply(path, max_bytes=limits.MAX_OBJ_BYTES):
    """Reads a PLY file into an ObjMesh. Raises PlyError naming the file, or OSError."""
    limits.check_file_size(path, max_bytes, "the PLY file", PlyError)
    with open(path, "rb") as f:
        data = limits.read_limited(f, max_bytes, "the PLY file", path, PlyError)
    fmt, elements, body = _header(path, data)
    vertex_count = _vertex_element(path, elements)
    positions, sizes, indices = array("d"), array("i"), array("i")
    reader = _Ascii(path, data, body) if fmt == "ascii" else _Binary(path, data, body, _FORMATS[fmt])
    for name, count, props in elements:
        if name == "vertex":
            axes = [[p[0] for p in props].index(a) for a in ("x", "y", "z")]
            for row in reader.rows(name, count, props):
                positions.extend(float(row[k]) for k in axes)
        elif name == "face":
            lists = [k for k, p in enumerate(props) if p[2] is not None and p[0] in ("vertex_indices", "vertex_index")]
            if not lists:
                raise PlyError(f"{path}: the face element has no 'vertex_indices' list")
            k = lists[0]
            for f, row in enumerate(reader.rows(name, count, props)):
                face = row[k]
                if len(face) < 3:
                    raise PlyError(f"{path}: face {f} has {len(face)} vertices (at least 3 are needed)")
                for v in face:
                    if not 0 <= v < vertex_count:
                        raise PlyError(f"{path}: face {f} uses vertex {v}, but the file has {vertex_count} "
                                       "vertices")
                sizes.append(len(face))
                indices.extend(face)
        else:
            for _ in reader.rows(name, count, props):
                pass
    triangles = None
    if len(sizes):
        triangles, at = array("i"), 0
        for size in sizes:
            a = indices[at]
            for j in range(1, size - 1):
                triangles.extend((a, indices[at + j], indices[at + j + 1]))
            at += size
    mesh = ObjMesh(positions, triangles, sizes, indices, path)
    mesh.ngon_count = sum(1 for s in sizes if s > 3)
    return mesh


class _Ascii:
    def __init__(self, path, data, body):
        self.path = path
        self.words = iter(data[body:].split())

    def _next(self, code, name):
        try:
            word = next(self.words)
        except StopIteration:
            raise PlyError(f"{self.path}: the file ends inside the {name} element") from None
        try:
            return float(word) if code in "fd" else int(word)
        except ValueError:
            raise PlyError(f"{self.path}: {limits.clip(word.decode('latin-1'), 40)!r} in the {name} element "
                           "is not a number") from None

    def rows(self, name, count, props):
        for _ in range(count):
            row = []
            for _prop, code, list_code in props:
                if list_code is None:
                    row.append(self._next(code, name))
                else:
                    n = self._next(list_code, name)
                    if n < 0:
                        raise PlyError(f"{self.path}: a list of {n} items in the {name} element")
                    row.append([self._next(code, name) for _ in range(n)])
            yield row


class _Binary:
    def __init__(self, path, data, body, order):
        self.path, self.data, self.at, self.order = path, data, body, order

    def _unpack(self, fmt, name):
        s = struct.Struct(self.order + fmt)
        if self.at + s.size > len(self.data):
            raise PlyError(f"{self.path}: the file ends inside the {name} element")
        values = s.unpack_from(self.data, self.at)
        self.at += s.size
        return values

    def rows(self, name, count, props):
        if all(p[2] is None for p in props):  # fixed-size rows: one struct for the whole element
            row = struct.Struct(self.order + "".join(p[1] for p in props))
            size = row.size * count
            if self.at + size > len(self.data):
                raise PlyError(f"{self.path}: the file ends inside the {name} element")
            chunk = self.data[self.at:self.at + size]
            self.at += size
            yield from row.iter_unpack(chunk) if count else ()
            return
        for _ in range(count):
            out = []
            for _prop, code, list_code in props:
                if list_code is None:
                    out.append(self._unpack(code, name)[0])
                else:
                    n = self._unpack(list_code, name)[0]
                    if n < 0:
                        raise PlyError(f"{self.path}: a list of {n} items in the {name} element")
                    out.append(list(self._unpack(code * n, name)))
            yield out
