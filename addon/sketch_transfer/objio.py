# SPDX-License-Identifier: GPL-3.0-or-later
"""Fast Wavefront OBJ reading and writing of what a transfer needs: vertices and faces.

Read: ``v`` and ``f`` lines (``f`` in any of the forms ``a``, ``a/t``, ``a//n``, ``a/t/n``; negative
indices count back from the last vertex defined so far). Quads and n-gons are fan-triangulated; the
original polygons are kept so that writing gives the same faces back. A file without ``f`` lines is
a point cloud. Everything else (``vt``, ``vn``, ``o``, ``g``, ``s``, ``usemtl``, ``l``, comments) is
skipped and counted. Parsing works on whole byte blocks (bytes.split, array, map) rather than line by
line, so the 8,431-vertex horse reads in a few milliseconds.

Write: ``v`` lines with the shortest text that reads back as the same double (repr), then the faces:
the original polygons when the mesh came from read_obj, else the triangles, in their order.
"""

import math
import os
import re
from array import array

from . import limits

__all__ = ["ObjError", "ObjMesh", "read_obj", "write_obj", "count_vertices"]

_MINUS_ONE = (-1).__add__
_COMMENT = re.compile(rb"#[^\n]*")
_SLASH_SUFFIX = re.compile(rb"/[^\s]*")
_V_LINE = re.compile(rb"^[ \t]*v[ \t]+([^\n]*)", re.M)
_F_LINE = re.compile(rb"^[ \t]*f[ \t]+([^\n]*)", re.M)
_OTHER_LINE = re.compile(rb"^[ \t]*(?![vf][ \t])(\S+)", re.M)
# A line of at most 2 tokens. Each token must end at a blank or the line's end: with "\S+[ \t]*" a
# long token could be split between the repetitions in O(n^2) ways, and a 10,000-digit index took
# 6 s to refuse (found by fuzz/fuzz_inputs.py obj, its slowest input); now linear.
_SHORT_LINE = re.compile(rb"^[ \t]*(?:\S+(?:[ \t]+|$)){0,2}$", re.M)


class ObjError(ValueError):
    """A malformed OBJ file; the message starts with 'path:line:' where the line is known."""


class ObjMesh:
    """What read_obj found.

    positions      array('d'), x y z per vertex, in file order
    triangles      array('i'), 0-based, 3 per triangle (fan-triangulated polygons), or None
    face_sizes     array('i'), the vertex count of every original polygon (empty: point cloud)
    face_indices   array('i'), 0-based, the original polygons' vertices, concatenated
    ngon_count     polygons with more than 3 vertices (fan-triangulated)
    dropped_triangles  triangles repeating a vertex, left out of `triangles` (kept in the polygons)
    skipped        {keyword: count} of the lines that were not v or f
    """

    __slots__ = ("path", "positions", "triangles", "face_sizes", "face_indices", "ngon_count",
                 "dropped_triangles", "skipped")

    def __init__(self, positions, triangles=None, face_sizes=None, face_indices=None, path=None):
        self.path = path
        self.positions = positions
        self.triangles = triangles
        self.face_sizes = face_sizes if face_sizes is not None else array("i")
        self.face_indices = face_indices if face_indices is not None else array("i")
        self.ngon_count = 0
        self.dropped_triangles = 0
        self.skipped = {}

    @property
    def vertex_count(self):
        return len(self.positions) // 3

    @property
    def triangle_count(self):
        return 0 if self.triangles is None else len(self.triangles) // 3

    @property
    def polygon_count(self):
        return len(self.face_sizes)

    @property
    def is_point_cloud(self):
        return self.triangles is None

    def with_positions(self, positions):
        """A copy sharing the faces but with other vertex positions (same count)."""
        if len(positions) != len(self.positions):
            raise ValueError(f"expected {len(self.positions)} coordinates, got {len(positions)}")
        m = ObjMesh(positions, self.triangles, self.face_sizes, self.face_indices, self.path)
        m.ngon_count = self.ngon_count
        m.dropped_triangles = self.dropped_triangles
        return m

    def __repr__(self):
        return (f"ObjMesh({self.path!r}: {self.vertex_count} vertices, {self.polygon_count} polygons, "
                f"{self.triangle_count} triangles)")


def _line_number(lines, wanted_index, keyword):
    """1-based line number of the wanted_index-th line starting with keyword (for messages only)."""
    seen = 0
    for number, line in enumerate(lines, 1):
        parts = line.split(None, 1)
        if parts and parts[0] == keyword:
            if seen == wanted_index:
                return number
            seen += 1
    return 0


def read_obj(path, max_bytes=limits.MAX_OBJ_BYTES):
    """Reads an OBJ file into an ObjMesh. Raises ObjError (a ValueError) naming the file and line, or
    OSError if the file cannot be read. A file larger than ``max_bytes`` is refused before it is read
    (parsing holds the text and its tokens: about 8.5 times the file, docs/reliability.md)."""
    limits.check_file_size(path, max_bytes, "the OBJ file", ObjError)
    with open(path, "rb") as f:
        data = limits.read_limited(f, max_bytes, "the OBJ file", path, ObjError)
    return parse_obj(data, path)


def _parse_plain(data):
    """The common file made of 'v x y z' lines followed by 'f a b c' lines (positive indices only):
    one split of the whole file, with its layout checked token by token. None for anything else."""
    tokens = data.split()
    nv = tokens.count(b"v")
    nf = tokens.count(b"f")
    if len(tokens) != 4 * (nv + nf) or nv == 0:
        return None
    vtokens = tokens[:4 * nv]
    ftokens = tokens[4 * nv:]
    if vtokens[::4] != [b"v"] * nv or ftokens[::4] != [b"f"] * nf:
        return None
    del vtokens[::4]
    del ftokens[::4]
    try:
        positions = array("d", map(float, vtokens))
        raw = array("i", map(int, ftokens))
    except (ValueError, OverflowError):
        return None
    if nf and (min(raw) < 1 or max(raw) > nv):
        return None
    if not all(map(math.isfinite, positions)):
        return None
    return positions, array("i", map(_MINUS_ONE, raw))


def parse_obj(data, path="<obj>"):
    """Parses OBJ text (bytes) into an ObjMesh; `path` is used in messages."""
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if b"#" in data:
        data = _COMMENT.sub(b"", data)  # keeps the newlines, so line numbers stay right
    plain = _parse_plain(data)
    if plain is not None:
        positions, indices = plain
        mesh = ObjMesh(positions, None, None, None, path)
        if indices:
            mesh.face_sizes = array("i", [3]) * (len(indices) // 3)
            mesh.face_indices = indices
            mesh.triangles = _drop_degenerate(mesh, indices)
        return mesh
    lines = None  # split into lines only to locate an error, or for relative indices

    vlines = _V_LINE.findall(data)
    flines = _F_LINE.findall(data)
    skipped = {}
    for key in _OTHER_LINE.findall(data):
        name = key.decode("utf-8", "replace")
        skipped[name] = skipped.get(name, 0) + 1

    # Vertices: one split over the whole block; 3 tokens per line in the usual case.
    tokens = b" ".join(vlines).split()
    if len(tokens) == 3 * len(vlines):
        coords = tokens
    else:
        lines = data.split(b"\n")
        coords = []
        for i, line in enumerate(vlines):
            parts = line.split()
            if len(parts) < 3:
                raise ObjError(f"{path}:{_line_number(lines, i, b'v')}: a vertex needs 3 coordinates, "
                               f"got {len(parts)}")
            coords.extend(parts[:3])  # extra values (w, or vertex colours) are ignored
    try:
        positions = array("d", map(float, coords))
    except ValueError:
        lines = data.split(b"\n")
        for i, line in enumerate(vlines):
            try:
                # every token: with 3 tokens per line on average, a 4th on one line was read as a coordinate
                [float(t) for t in (line.split() if coords is tokens else line.split()[:3])]
            except ValueError:
                raise ObjError(f"{path}:{_line_number(lines, i, b'v')}: not a number in "
                               f"{_quote(line)}") from None
        raise ObjError(f"{path}: a vertex coordinate is not a number") from None
    if not all(map(math.isfinite, positions)):
        bad = next(i for i, c in enumerate(positions) if not math.isfinite(c)) // 3
        lines = data.split(b"\n")
        raise ObjError(f"{path}:{_line_number(lines, bad, b'v')}: vertex {bad} has a non-finite coordinate")
    vertex_count = len(positions) // 3

    mesh = ObjMesh(positions, None, None, None, path)
    mesh.skipped = skipped
    if not flines:
        return mesh

    # Faces: drop the /vt/vn suffixes of the whole block at once. All triangles (the usual case) is
    # recognized without splitting line by line: 3 tokens per line on average and no line with fewer.
    block = b"\n".join(flines)
    if b"/" in block:
        block = _SLASH_SUFFIX.sub(b"", block)
    ftokens = block.split()
    all_triangles = len(ftokens) == 3 * len(flines) and not _SHORT_LINE.search(block)
    if all_triangles:
        sizes = array("i", [3]) * len(flines)
    else:
        face_lines = block.split(b"\n")
        sizes = array("i", [len(line.split()) for line in face_lines])
        if min(sizes) < 3:
            i = next(i for i, s in enumerate(sizes) if s < 3)
            lines = data.split(b"\n")
            raise ObjError(f"{path}:{_line_number(lines, i, b'f')}: a face needs at least 3 vertices, "
                           f"got {sizes[i]}")
    try:
        raw = array("i", map(int, ftokens))
    except (ValueError, OverflowError):
        # int() parses any length (an index past 2^63 too); array('i') then overflows: find the line
        lines = data.split(b"\n")
        for i, line in enumerate(block.split(b"\n")):
            for t in line.split():
                if len(t) > 12:  # also keeps int() off Python's 4300-digit limit
                    raise ObjError(f"{path}:{_line_number(lines, i, b'f')}: vertex index {_quote(t, 24)} is out "
                                   f"of range (at most {limits.MAX_INDEX:,})") from None
                try:
                    v = int(t)
                except ValueError:
                    raise ObjError(f"{path}:{_line_number(lines, i, b'f')}: not a vertex index in "
                                   f"{_quote(flines[i])}") from None
                if not -limits.MAX_INDEX <= v <= limits.MAX_INDEX:
                    raise ObjError(f"{path}:{_line_number(lines, i, b'f')}: vertex index {v} is out of range "
                                   f"(at most {limits.MAX_INDEX:,})") from None
        raise
    fcounts = None
    if min(raw) <= 0:
        # Relative indices count back from the vertices defined before their own line.
        lines = data.split(b"\n")
        fcounts = []
        defined = 0
        for line in lines:
            parts = line.split(None, 1)
            if parts:
                if parts[0] == b"v":
                    defined += 1
                elif parts[0] == b"f":
                    fcounts.append(defined)
    if fcounts is None:
        hi = max(raw)
        if hi > vertex_count:
            _raise_index(path, data.split(b"\n"), raw, sizes, vertex_count)
        indices = array("i", map(_MINUS_ONE, raw))
        # The face may come before some of the vertices it names: only the final count matters here.
    else:
        indices = array("i", raw)
        at = 0
        for f, size in enumerate(sizes):
            defined = fcounts[f]
            for j in range(at, at + size):
                i = raw[j]
                if i > 0:
                    indices[j] = i - 1
                elif i < 0:
                    indices[j] = defined + i
                    if indices[j] < 0:
                        raise ObjError(f"{path}:{_line_number(lines, f, b'f')}: relative index {i} reaches before "
                                       f"the first vertex ({defined} defined so far)")
                else:
                    raise ObjError(f"{path}:{_line_number(lines, f, b'f')}: vertex index 0 is invalid "
                                   "(OBJ indices start at 1)")
            at += size
        if max(indices) >= vertex_count:
            _raise_index(path, lines, array("i", [i + 1 for i in indices]), sizes, vertex_count)

    mesh.face_sizes = sizes
    mesh.face_indices = indices
    if all_triangles:
        triangles = indices
    else:
        triangles = array("i")
        at = 0
        for size in sizes:
            if size == 3:
                triangles.extend(indices[at:at + 3])
            else:
                first = indices[at]
                for j in range(at + 1, at + size - 1):
                    triangles.extend((first, indices[j], indices[j + 1]))
                mesh.ngon_count += 1
            at += size
    mesh.triangles = _drop_degenerate(mesh, triangles)
    return mesh


def _quote(raw, limit=limits.MESSAGE_VALUE):
    """A line or token of the file for a message: decoded, stripped, quoted, cut to ``limit``."""
    return limits.short_repr(raw[:4 * limit].decode("utf-8", "replace").strip(), limit)


def _drop_degenerate(mesh, triangles):
    """The triangles without those repeating a vertex (counted in mesh.dropped_triangles); None if
    nothing is left."""
    a, b, c = triangles[0::3], triangles[1::3], triangles[2::3]
    degenerate = [t for t, (x, y, z) in enumerate(zip(a, b, c)) if x == y or y == z or x == z]
    if degenerate:
        bad = set(degenerate)
        keep = array("i")
        for t in range(len(a)):
            if t not in bad:
                keep.extend((a[t], b[t], c[t]))
        triangles = keep
        mesh.dropped_triangles = len(degenerate)
    return triangles if len(triangles) else None


def _raise_index(path, lines, one_based, sizes, vertex_count):
    at = 0
    for f, size in enumerate(sizes):
        for j in range(at, at + size):
            if one_based[j] > vertex_count:
                raise ObjError(f"{path}:{_line_number(lines, f, b'f')}: vertex index {one_based[j]} is out of "
                               f"range (the file has {vertex_count} vertices)")
        at += size
    raise ObjError(f"{path}: a vertex index is out of range (the file has {vertex_count} vertices)")


def count_vertices(path):
    """Number of v lines of an OBJ file (a quick check without parsing the numbers)."""
    limits.check_file_size(path, limits.MAX_OBJ_BYTES, "the OBJ file", ObjError)
    with open(path, "rb") as f:
        data = f.read()
    return data.count(b"\nv ") + (1 if data.startswith(b"v ") else 0)


def write_obj(path, positions, faces=None, comment=None):
    """Writes positions (flat xyz doubles) and faces to an OBJ file.

    ``faces``: an ObjMesh (its original polygons are written), flat 0-based triangles (array('i') or
    list), or None for a point cloud. ``comment``: text written as leading '#' lines.
    """
    out = []
    if comment:
        out.extend("# " + line for line in str(comment).splitlines())
    it = iter(positions)
    if len(positions) % 3:
        raise ValueError(f"positions: {len(positions)} numbers is not a multiple of 3")
    out.extend(f"v {x!r} {y!r} {z!r}" for x, y, z in zip(it, it, it))
    if isinstance(faces, ObjMesh):
        sizes, indices = faces.face_sizes, faces.face_indices
        if len(sizes) and sizes.count(3) == len(sizes):
            _append_triangles(out, indices)
        else:
            at = 0
            for size in sizes:
                out.append("f " + " ".join(str(i + 1) for i in indices[at:at + size]))
                at += size
    elif faces is not None:
        if len(faces) % 3:
            raise ValueError(f"triangles: {len(faces)} indices is not a multiple of 3")
        _append_triangles(out, faces)
    out.append("")
    directory = os.path.dirname(path)
    if directory:
        os.makedirs(directory, exist_ok=True)
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(out))


def _append_triangles(out, indices):
    it = iter(indices)
    out.extend(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in zip(it, it, it))
