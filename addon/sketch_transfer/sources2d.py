# SPDX-License-Identifier: GPL-3.0-or-later
"""2D sources: turn a 2D animation into per-frame bipyramid control meshes (paper §7, SPEC §7).

A 2D source is a sequence of closed contours, one per frame, read from

* contour JSON — the data set format ``{"image_size_wh": [W, H], "frames": {"00000.png":
  [[x, y], ...], ...}}`` (frames sorted by key) or this project's own
  ``{"format": "sketch-transfer-contours/1", "frames": [[[x, y], ...], ...]}``;
* binary PNG masks (a folder or a glob), traced by the C core's marching squares;
* SVG files, one per frame, whose first closed shape is the contour.

:func:`build_bipyramids` then brings the contours into correspondence (marker first, common
orientation, frame 0's arc-length parameters), maps them onto a plane in 3D and builds one closed
bipyramid per frame: the same vertex order and the same triangles for every frame, ready for
``engine.Mesh`` / ``Binding.frame``. :func:`load_2d_source` does both from a job-file entry such as
``{"name": "camel2d", "masks": "masks/*.png", "marker": 0}``. See docs/2d-sources.md.

Coordinates are pixels (or SVG user units), y down. "Counter-clockwise" always means a positive
shoelace area in the (x, y) coordinates as given, which looks clockwise on screen.

This module never imports bpy. The C core is reached only through ``engine`` (imported lazily, so
the JSON, SVG and PNG readers work without the compiled module).
"""

import glob
import json
import math
import os
import re
import xml.etree.ElementTree as ET
from array import array

from . import limits, pngread

_r = limits.short_repr  # a user's value in a message: repr, cut to 80 characters

__all__ = [
    "CONTOUR_FORMAT",
    "SourceError",
    "Plane",
    "Source2D",
    "load_contours_json",
    "save_contours_json",
    "load_mask_contours",
    "load_svg_contours",
    "svg_contour",
    "parse_path",
    "parse_transform",
    "resolve_markers",
    "resample_closed",
    "build_bipyramids",
    "load_2d_source",
]

CONTOUR_FORMAT = "sketch-transfer-contours/1"


class SourceError(ValueError):
    """A 2D source cannot be read or used; the message names the file, frame and number."""


# --------------------------------------------------------------------------------------------------
# Small geometry helpers
# --------------------------------------------------------------------------------------------------

def signed_area(points):
    """Shoelace area of a closed polygon; > 0 means counter-clockwise in (x, y) as given."""
    n = len(points)
    s = 0.0
    for i in range(n):
        x0, y0 = points[i]
        x1, y1 = points[(i + 1) % n]
        s += x0 * y1 - x1 * y0
    return 0.5 * s


def _closed_length(points):
    n = len(points)
    return sum(math.dist(points[i], points[(i + 1) % n]) for i in range(n))


def _clean_contour(points, what, max_points=limits.MAX_CONTOUR_POINTS):
    """Float pairs, consecutive duplicates and a repeated closing point removed, at least 3 left,
    at most max_points."""
    if len(points) > max_points:
        raise SourceError(f"{what}: the contour has {len(points):,} points, more than the limit of "
                          f"{max_points:,} points per contour")
    out = []
    for k, p in enumerate(points):
        try:
            x, y = float(p[0]), float(p[1])
        except (TypeError, ValueError, IndexError):
            raise SourceError(f"{what}: point {k} is not an [x, y] pair") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise SourceError(f"{what}: point {k} has a NaN or infinite coordinate")
        if not out or (x, y) != out[-1]:
            out.append((x, y))
    while len(out) > 1 and out[-1] == out[0]:
        out.pop()
    if len(out) < 3:
        raise SourceError(f"{what}: the contour has {len(out)} distinct points; it needs at least 3")
    return out


def _natural_key(text):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", text)]


def _frame_files(pattern, base_dir, extension):
    """Files of a folder (every *.extension in it) or a glob, in natural order (frame2 < frame10)."""
    path = pattern if os.path.isabs(pattern) else os.path.join(base_dir, pattern)
    if os.path.isdir(path):
        files = [os.path.join(path, f) for f in os.listdir(path) if f.lower().endswith(extension)]
    else:
        files = glob.glob(path)
    files = [f for f in files if os.path.isfile(f)]
    if not files:
        raise SourceError(f"no {extension} files match {_r(pattern)} (looked in {path})")
    return sorted(files, key=lambda f: _natural_key(os.path.basename(f)))


# --------------------------------------------------------------------------------------------------
# (a) Contour JSON
# --------------------------------------------------------------------------------------------------

def load_contours_json(path, max_bytes=limits.MAX_CONTOUR_JSON_BYTES):
    """Reads contour JSON. Returns ``(contours, image_size)``: a list of frames, each a list of
    ``(x, y)`` tuples, and ``(W, H)`` or ``None``.

    Accepts the data set form ``{"image_size_wh": [W, H], "frames": {"name": [[x, y], ...]}}``,
    whose frames are taken in (natural) order of their keys, and the own form
    ``{"format": "sketch-transfer-contours/1", "frames": [[[x, y], ...], ...]}`` (optionally with
    ``"image_size_wh"``)."""
    limits.check_file_size(path, max_bytes, "the contour file", SourceError)
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.loads(limits.read_limited(f, max_bytes, "the contour file", path, SourceError))
    except OSError as e:
        raise SourceError(f"cannot read contour file {path}: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise SourceError(f"{path} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except UnicodeDecodeError as e:
        raise SourceError(f"{path} is not UTF-8 text (byte {e.start})") from None
    except RecursionError:
        raise SourceError(f"{path} is not valid JSON here: nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits (Python's int_max_str_digits)
        raise SourceError(f"{path} is not valid JSON here ({limits.clip(e)})") from None
    if not isinstance(doc, dict) or "frames" not in doc:
        raise SourceError(f"{path} has no \"frames\"; expected {{\"format\": \"{CONTOUR_FORMAT}\", "
                          "\"frames\": [[[x, y], ...], ...]}")
    fmt = doc.get("format")
    if fmt is not None and fmt != CONTOUR_FORMAT:
        raise SourceError(f"{path} has format {_r(fmt)}; this version reads {_r(CONTOUR_FORMAT)}")
    frames = doc["frames"]
    if isinstance(frames, dict):
        names = sorted(frames, key=_natural_key)
        raw = [(f"{path}, frame {_r(name)}", frames[name]) for name in names]
    elif isinstance(frames, list):
        raw = [(f"{path}, frame {k}", c) for k, c in enumerate(frames)]
    else:
        raise SourceError(f"{path}: \"frames\" must be a list of contours or an object of them")
    if not raw:
        raise SourceError(f"{path} has 0 frames; a 2D source needs at least 1")
    contours = []
    for what, c in raw:
        if not isinstance(c, list):
            raise SourceError(f"{what} is not a list of [x, y] points")
        contours.append(_clean_contour(c, what))
    size = doc.get("image_size_wh")
    image_size = None
    if size is not None:
        if not (isinstance(size, list) and len(size) == 2):
            raise SourceError(f"{path}: \"image_size_wh\" must be [width, height]")
        if not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= limits.MAX_INDEX for v in size):
            raise SourceError(f"{path}: \"image_size_wh\" must be two integers in [1, {limits.MAX_INDEX}], "
                              f"not {_r(size)}")
        image_size = (size[0], size[1])
    return contours, image_size


def save_contours_json(path, contours, image_size=None):
    """Writes contours in the own format (e.g. to cache traced masks)."""
    doc = {"format": CONTOUR_FORMAT}
    if image_size is not None:
        doc["image_size_wh"] = [int(image_size[0]), int(image_size[1])]
    doc["frames"] = [[[round(x, 4), round(y, 4)] for x, y in c] for c in contours]
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")


# --------------------------------------------------------------------------------------------------
# (b) PNG masks
# --------------------------------------------------------------------------------------------------

def load_mask_contours(pattern, base_dir=".", threshold=128, channel="luminance", *,
                       max_pixels=limits.MAX_MASK_PIXELS, max_points=limits.MAX_CONTOUR_POINTS, decoder="auto"):
    """Traces the outer contour of the largest 4-connected region (value >= threshold) of every
    mask in a folder or glob, in natural file order. Returns ``(contours, image_size, files)``.
    Needs the compiled module (``engine.contour_trace``). A mask of more than ``max_pixels`` pixels
    is refused from its header, a contour of more than ``max_points`` points before it is built."""
    from . import engine

    if not (isinstance(threshold, int) and 0 <= threshold <= 255):
        raise SourceError(f"the mask threshold is {_r(threshold)}; it must be an integer 0..255")
    files = _frame_files(pattern, base_dir, ".png")
    contours = []
    size = None
    for k, path in enumerate(files):
        try:
            w, h, pixels = pngread.read_png(path, channel, decoder=decoder, max_pixels=max_pixels)
        except OSError as e:
            raise SourceError(f"cannot read mask {path}: {e.strerror}") from None
        except pngread.PNGError as e:  # its message starts with the file
            raise SourceError(f"mask {k}: {e}") from None
        if size is None:
            size = (w, h)
        elif size != (w, h):
            raise SourceError(f"mask {k} ({path}) is {w} x {h}, but mask 0 is {size[0]} x {size[1]}")
        try:
            traced = engine.contour_trace(pixels, w, h, threshold, max_points)
        except engine.CoreUnavailableError:
            raise
        except engine.EngineError as e:  # the core's sentence names the problem; add the frame
            raise SourceError(f"mask {k} ({os.path.basename(path)}): {e}") from e
        del pixels  # one mask at a time
        contours.append(_clean_contour(traced, f"mask {k} ({path})", max_points))
    return contours, size, files


# --------------------------------------------------------------------------------------------------
# (c) SVG
# --------------------------------------------------------------------------------------------------

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_SEPARATOR = re.compile(r"[\s,]*")
_IDENTITY = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def _compose(m, n):
    """m · n for affine maps stored as SVG matrices (a, b, c, d, e, f): x' = a x + c y + e."""
    a, b, c, d, e, f = m
    a2, b2, c2, d2, e2, f2 = n
    return (a * a2 + c * b2, b * a2 + d * b2, a * c2 + c * d2, b * c2 + d * d2,
            a * e2 + c * f2 + e, b * e2 + d * f2 + f)


def _apply(m, x, y):
    return (m[0] * x + m[2] * y + m[4], m[1] * x + m[3] * y + m[5])


def parse_transform(text):
    """An SVG transform list (matrix, translate, scale, rotate, skewX, skewY) as one matrix
    ``(a, b, c, d, e, f)``; the list applies right to left, as in SVG."""
    m = _IDENTITY
    if not text:
        return m
    pos = 0
    item = re.compile(r"\s*,?\s*([A-Za-z]+)\s*\(([^)]*)\)")
    while pos < len(text.rstrip()):
        match = item.match(text, pos)
        if not match:
            raise SourceError(f"cannot parse the transform {_r(text)} near {_r(text[pos:pos + 20])}")
        name, args = match.group(1), [float(v) for v in _NUMBER.findall(match.group(2))]
        if not all(map(math.isfinite, args)):
            raise SourceError(f"the transform {_r(text)} has a number that overflows")
        pos = match.end()
        n = len(args)
        if name == "matrix" and n == 6:
            t = tuple(args)
        elif name == "translate" and n in (1, 2):
            t = (1.0, 0.0, 0.0, 1.0, args[0], args[1] if n == 2 else 0.0)
        elif name == "scale" and n in (1, 2):
            t = (args[0], 0.0, 0.0, args[1] if n == 2 else args[0], 0.0, 0.0)
        elif name == "rotate" and n in (1, 3):
            r = math.radians(args[0])
            c, s = math.cos(r), math.sin(r)
            t = (c, s, -s, c, 0.0, 0.0)
            if n == 3:
                cx, cy = args[1], args[2]
                t = _compose(_compose((1.0, 0.0, 0.0, 1.0, cx, cy), t), (1.0, 0.0, 0.0, 1.0, -cx, -cy))
        elif name == "skewX" and n == 1:
            t = (1.0, 0.0, math.tan(math.radians(args[0])), 1.0, 0.0, 0.0)
        elif name == "skewY" and n == 1:
            t = (1.0, math.tan(math.radians(args[0])), 0.0, 1.0, 0.0, 0.0)
        else:
            raise SourceError(f"unsupported transform {name}() with {n} arguments in {_r(text)}")
        m = _compose(m, t)
    return m


class _PathScanner:
    """Tokens of SVG path data: command letters, numbers and the compact arc flags."""

    def __init__(self, d):
        self.d = d
        self.pos = 0

    def _skip(self):
        self.pos = _SEPARATOR.match(self.d, self.pos).end()

    def at_end(self):
        self._skip()
        return self.pos >= len(self.d)

    def command(self):
        self._skip()
        if self.pos < len(self.d) and self.d[self.pos].isalpha():
            self.pos += 1
            return self.d[self.pos - 1]
        return None

    def has_number(self):
        self._skip()
        return self.pos < len(self.d) and (self.d[self.pos] in "+-." or self.d[self.pos].isdigit())

    def number(self):
        self._skip()
        m = _NUMBER.match(self.d, self.pos)
        if not m:
            raise SourceError(f"path data: expected a number at character {self.pos} of {self._near()}")
        self.pos = m.end()
        v = float(m.group())
        if not math.isfinite(v):
            raise SourceError(f"path data: the number at character {m.start()} overflows ({_r(m.group())})")
        return v

    def flag(self):
        self._skip()
        if self.pos < len(self.d) and self.d[self.pos] in "01":
            self.pos += 1
            return self.d[self.pos - 1] == "1"
        raise SourceError(f"path data: expected an arc flag 0 or 1 at character {self.pos} of {self._near()}")

    def _near(self):
        return repr(self.d[max(0, self.pos - 10):self.pos + 10])


def _flatten_cubic(p0, p1, p2, p3, tol, out, depth=0, budget=None):
    """Appends the polyline of a cubic Bézier (without p0) by de Casteljau subdivision until both
    inner control points lie within tol of the chord (the curve then does, by the convex hull), at
    most 18 halvings deep. Iterative (an explicit stack, left halves first: the order of the
    recursive definition); stops once more than ``budget`` points were appended, if given, so a
    tiny tolerance costs the caller's limit, not 2^18 points per curve."""
    hypot, dist = math.hypot, math.dist
    stack = [(p0, p1, p2, p3, depth)]
    limit = None if budget is None else len(out) + budget
    while stack:
        p0, p1, p2, p3, depth = stack.pop()
        (x0, y0), (x3, y3) = p0, p3
        dx, dy = x3 - x0, y3 - y0
        chord = hypot(dx, dy)
        if chord == 0.0:
            off = max(dist(p1, p0), dist(p2, p0))
        else:
            off = max(abs((p1[0] - x0) * dy - (p1[1] - y0) * dx),
                      abs((p2[0] - x0) * dy - (p2[1] - y0) * dx)) / chord
        if depth >= 18 or off <= tol:
            out.append(p3)
            if limit is not None and len(out) > limit:
                return
            continue
        m01 = ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2)
        m12 = ((p1[0] + p2[0]) / 2, (p1[1] + p2[1]) / 2)
        m23 = ((p2[0] + p3[0]) / 2, (p2[1] + p3[1]) / 2)
        a = ((m01[0] + m12[0]) / 2, (m01[1] + m12[1]) / 2)
        b = ((m12[0] + m23[0]) / 2, (m12[1] + m23[1]) / 2)
        mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        stack.append((mid, b, m23, p3, depth + 1))
        stack.append((p0, m01, a, mid, depth + 1))


def _arc_points(x1, y1, rx, ry, phi_deg, large, sweep, x2, y2, tol, scale):
    """Points (without the start) of an SVG elliptical arc, by the endpoint-to-centre conversion of
    SVG 1.1 appendix F.6.5–F.6.6; the step keeps the sagitta below tol after a map of gain scale."""
    if (x1, y1) == (x2, y2):
        return []
    rx, ry = abs(rx), abs(ry)
    if rx == 0.0 or ry == 0.0:
        return [(x2, y2)]
    phi = math.radians(phi_deg)
    cp, sp = math.cos(phi), math.sin(phi)
    dx, dy = (x1 - x2) / 2, (y1 - y2) / 2
    xp, yp = cp * dx + sp * dy, -sp * dx + cp * dy
    ux, uy = xp / rx, yp / ry
    lam = ux * ux + uy * uy  # products, not ** 2: float ** raises OverflowError where * gives inf
    if lam > 1.0:  # radii too small: scale them up just enough (F.6.6)
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * yp * yp - ry * ry * xp * xp
    den = rx * rx * yp * yp + ry * ry * xp * xp
    coef = math.sqrt(max(0.0, num / den)) if den > 0 else 0.0
    if large == sweep:
        coef = -coef
    cxp, cyp = coef * rx * yp / ry, -coef * ry * xp / rx
    cx = cp * cxp - sp * cyp + (x1 + x2) / 2
    cy = sp * cxp + cp * cyp + (y1 + y2) / 2

    def angle(ux, uy, vx, vy):
        return math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)

    t1 = angle(1.0, 0.0, (xp - cxp) / rx, (yp - cyp) / ry)
    dt = angle((xp - cxp) / rx, (yp - cyp) / ry, (-xp - cxp) / rx, (-yp - cyp) / ry)
    if not (math.isfinite(t1) and math.isfinite(dt)):
        return [(x2, y2)]  # overflowed radii (finite but huge coordinates): a straight line
    if not sweep and dt > 0:
        dt -= 2 * math.pi
    elif sweep and dt < 0:
        dt += 2 * math.pi
    r = max(rx, ry) * scale
    step = 2 * math.acos(max(-1.0, 1 - tol / r)) if r > tol else math.pi / 2
    n = max(2, int(math.ceil(abs(dt) / max(step, 1e-3))))
    pts = []
    for k in range(1, n):
        t = t1 + dt * k / n
        ex, ey = rx * math.cos(t), ry * math.sin(t)
        pts.append((cp * ex - sp * ey + cx, sp * ex + cp * ey + cy))
    pts.append((x2, y2))
    return pts


def _matrix_gain(m):
    """Largest singular value of the linear part: how much a length can grow under m."""
    a, b, c, d = m[0], m[1], m[2], m[3]
    s = a * a + b * b + c * c + d * d
    det = a * d - b * c
    return math.sqrt(max(0.0, (s + math.sqrt(max(0.0, s * s - 4 * det * det))) / 2))


def parse_path(d, tolerance=0.25, matrix=_IDENTITY, max_points=limits.MAX_CONTOUR_POINTS):
    """Flattens SVG path data into subpaths ``[(points, closed), ...]``, each point already mapped
    by ``matrix``. Curves (C, S, Q, T) are flattened in the mapped coordinates (affine maps keep
    Béziers Béziers) to within ``tolerance``; arcs (A) are sampled so that their sagitta after the
    map stays below it. More than ``max_points`` points in all is refused."""
    sc = _PathScanner(d)
    total = 0
    subpaths = []
    current = []
    closed = False
    x = y = 0.0
    start = (0.0, 0.0)
    last_cubic = last_quad = None  # reflected control points for S and T, in user coordinates
    cmd = None
    gain = _matrix_gain(matrix)
    utol = tolerance

    def finish():
        nonlocal current, closed, total
        total += len(current)
        if len(current) > 1 or (current and closed):
            subpaths.append((current, closed))
        current = []
        closed = False

    def emit(px, py):
        current.append(_apply(matrix, px, py))

    def emit_cubic(c1, c2, end):
        p0 = _apply(matrix, x, y)
        pts = []
        _flatten_cubic(p0, _apply(matrix, *c1), _apply(matrix, *c2), _apply(matrix, *end), utol, pts,
                       budget=max_points - total - len(current))
        current.extend(pts)

    while not sc.at_end():
        letter = sc.command()
        if letter is None:
            if cmd is None:
                raise SourceError(f"path data: expected a command letter at character {sc.pos} of "
                                  f"{sc._near()}")
            letter = cmd  # implicit repetition of the previous command
            if not sc.has_number():
                raise SourceError(f"path data: unexpected character at {sc.pos} of {sc._near()}")
        elif letter not in "MmLlHhVvCcSsQqTtAaZz":
            raise SourceError(f"path data: unknown command {_r(letter)}")
        rel = letter.islower()
        up = letter.upper()
        ox, oy = (x, y) if rel else (0.0, 0.0)
        if up == "Z":
            if current:
                closed = True
                x, y = start
                finish()
            cmd = None
            last_cubic = last_quad = None
            continue
        if up == "M":
            finish()
            x, y = ox + sc.number(), oy + sc.number()
            start = (x, y)
            emit(x, y)
            cmd = "l" if rel else "L"  # further pairs are line-tos
            last_cubic = last_quad = None
            continue
        if not current:  # a drawing command right after Z starts at the last start point
            emit(x, y)
        if up == "L":
            x, y = ox + sc.number(), oy + sc.number()
            emit(x, y)
            last_cubic = last_quad = None
        elif up == "H":
            x = ox + sc.number()
            emit(x, y)
            last_cubic = last_quad = None
        elif up == "V":
            y = oy + sc.number()
            emit(x, y)
            last_cubic = last_quad = None
        elif up in "CS":
            if up == "C":
                c1 = (ox + sc.number(), oy + sc.number())
            else:
                c1 = (2 * x - last_cubic[0], 2 * y - last_cubic[1]) if last_cubic else (x, y)
            c2 = (ox + sc.number(), oy + sc.number())
            end = (ox + sc.number(), oy + sc.number())
            emit_cubic(c1, c2, end)
            x, y = end
            last_cubic, last_quad = c2, None
        elif up in "QT":
            if up == "Q":
                q = (ox + sc.number(), oy + sc.number())
            else:
                q = (2 * x - last_quad[0], 2 * y - last_quad[1]) if last_quad else (x, y)
            end = (ox + sc.number(), oy + sc.number())
            # degree elevation: the quadratic (p0, q, p2) is the cubic (p0, p0+2/3(q-p0), p2+2/3(q-p2), p2)
            c1 = (x + 2 / 3 * (q[0] - x), y + 2 / 3 * (q[1] - y))
            c2 = (end[0] + 2 / 3 * (q[0] - end[0]), end[1] + 2 / 3 * (q[1] - end[1]))
            emit_cubic(c1, c2, end)
            x, y = end
            last_cubic, last_quad = None, q
        elif up == "A":
            rx, ry, phi = sc.number(), sc.number(), sc.number()
            large, sweep = sc.flag(), sc.flag()
            end = (ox + sc.number(), oy + sc.number())
            for px, py in _arc_points(x, y, rx, ry, phi, large, sweep, end[0], end[1], utol, gain):
                emit(px, py)
            x, y = end
            last_cubic = last_quad = None
        cmd = letter
        if total + len(current) > max_points:  # checked per command: a cubic adds at most 2^18
            raise SourceError(f"path data: more than the limit of {max_points:,} points per contour "
                              f"(flattened at tolerance {tolerance:g})")
    finish()
    return subpaths


def _points_attribute(text, max_points=limits.MAX_CONTOUR_POINTS):
    values = []
    for match in _NUMBER.finditer(text or ""):
        if len(values) >= 2 * max_points + 2:
            raise SourceError(f"a points attribute has more than the limit of {max_points:,} points per contour")
        values.append(float(match.group()))
    if len(values) % 2:
        values.pop()  # SVG: an odd coordinate count drops the last one
    return [(values[i], values[i + 1]) for i in range(0, len(values), 2)]


def _length_attribute(el, name, default=0.0):
    text = el.get(name)
    if text is None:
        return default
    m = _NUMBER.match(text.strip())
    if not m or not math.isfinite(float(m.group())):
        raise SourceError(f"<{_r(_tag(el))}> attribute {name}={_r(text)} is not a finite number")
    return float(m.group())


def _tag(el):
    return el.tag.rsplit("}", 1)[-1] if isinstance(el.tag, str) else ""


def _ellipse_path(cx, cy, rx, ry):
    return (f"M{cx + rx},{cy} A{rx},{ry} 0 0 1 {cx},{cy + ry} A{rx},{ry} 0 0 1 {cx - rx},{cy} "
            f"A{rx},{ry} 0 0 1 {cx},{cy - ry} A{rx},{ry} 0 0 1 {cx + rx},{cy} Z")


_NOT_RENDERED = {"defs", "clipPath", "mask", "symbol", "marker", "pattern", "metadata", "title",
                 "desc", "style", "script", "linearGradient", "radialGradient", "filter"}


def _shape_contour(el, matrix, tolerance, max_points=limits.MAX_CONTOUR_POINTS):
    """The first closed polyline of one shape element (mapped by matrix), or None."""
    tag = _tag(el)
    if tag == "path":
        for pts, closed in parse_path(el.get("d", ""), tolerance, matrix, max_points):
            if closed or (len(pts) > 2 and math.dist(pts[0], pts[-1]) <= 1e-9 * (1 + abs(pts[0][0]) + abs(pts[0][1]))):
                return pts
        return None
    if tag in ("polygon", "polyline"):
        pts = [_apply(matrix, x, y) for x, y in _points_attribute(el.get("points"), max_points)]
        if tag == "polyline" and not (len(pts) > 2 and pts[0] == pts[-1]):
            return None
        return pts
    if tag == "rect":
        x, y = _length_attribute(el, "x"), _length_attribute(el, "y")
        w, h = _length_attribute(el, "width"), _length_attribute(el, "height")
        if w <= 0 or h <= 0:
            return None
        return [_apply(matrix, px, py) for px, py in ((x, y), (x + w, y), (x + w, y + h), (x, y + h))]
    if tag in ("circle", "ellipse"):
        cx, cy = _length_attribute(el, "cx"), _length_attribute(el, "cy")
        if tag == "circle":
            rx = ry = _length_attribute(el, "r")
        else:
            rx, ry = _length_attribute(el, "rx"), _length_attribute(el, "ry")
        if rx <= 0 or ry <= 0:
            return None
        return parse_path(_ellipse_path(cx, cy, rx, ry), tolerance, matrix)[0][0]
    return None


def svg_contour(text, tolerance=0.25, what="SVG", max_elements=limits.MAX_SVG_ELEMENTS,
                max_points=limits.MAX_CONTOUR_POINTS):
    """The first closed shape of an SVG document, in document order, as a list of ``(x, y)`` in
    the root's user units (transforms of the shape and its ancestors applied; the root viewBox is
    not). A shape is closed when it is a ``<polygon>``, ``<rect>``, ``<circle>`` or ``<ellipse>``,
    a ``<polyline>`` ending at its first point, or a ``<path>`` subpath ending in Z (or back at its
    start point). Curves are flattened to within ``tolerance`` user units.

    The elements are walked with an explicit stack (any nesting depth; 200,000 nested groups
    take a second), at most ``max_elements`` of them; a contour of more than ``max_points`` points
    is refused."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise SourceError(f"{what} is not valid XML ({limits.clip(e)})") from None
    except RecursionError:  # not expected from expat, kept so that no input gives a traceback
        raise SourceError(f"{what} is nested too deeply to parse") from None

    def contour():
        stack = [(root, _IDENTITY)]  # pre-order, children pushed in reverse: document order
        visited = 0
        while stack:
            el, matrix = stack.pop()
            visited += 1
            if visited > max_elements:
                raise SourceError(f"more than the limit of {max_elements:,} elements were read before a closed "
                                  "shape was found")
            if _tag(el) in _NOT_RENDERED:
                continue
            m = _compose(matrix, parse_transform(el.get("transform")))
            pts = _shape_contour(el, m, tolerance, max_points)
            if pts is not None:
                return pts
            stack.extend((child, m) for child in reversed(el))
        return None

    try:
        pts = contour()
    except SourceError as e:  # the path, transform and attribute parsers do not know the file
        raise SourceError(f"{what}: {e}") from None
    if pts is None:
        raise SourceError(f"{what} has no closed path, polygon or closed polyline")
    return _clean_contour(pts, what, max_points)


def load_svg_contours(pattern, base_dir=".", tolerance=0.25, max_bytes=limits.MAX_SVG_BYTES):
    """One contour per SVG file of a folder or glob, in natural file order; files larger than
    ``max_bytes`` are refused before they are read. Returns ``(contours, files)``."""
    files = _frame_files(pattern, base_dir, ".svg")
    contours = []
    for k, path in enumerate(files):
        limits.check_file_size(path, max_bytes, f"SVG frame {k}:", SourceError)
        try:
            with open(path, "rb") as f:
                text = limits.read_limited(f, max_bytes, f"SVG frame {k}:", path, SourceError)
        except OSError as e:
            raise SourceError(f"cannot read SVG frame {k} ({path}): {e.strerror}") from None
        contours.append(svg_contour(text, tolerance, f"SVG frame {k} ({path})"))
    return contours, files


# --------------------------------------------------------------------------------------------------
# (d) Plane transform, markers, bipyramids
# --------------------------------------------------------------------------------------------------

def _vec3(value, what):
    try:
        v = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise SourceError(f"{what} must be a list of 3 numbers, not {_r(value)}") from None
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise SourceError(f"{what} must be 3 finite numbers, not {_r(value)}")
    return v


class Plane:
    """Maps contour pixels (x, y) to 3D: ``origin + scale * (x * x_axis + y * y_axis)``.

    The apexes of the bipyramid go along ``normal = x_axis × y_axis / |x_axis × y_axis|``, at a
    height in 3D units. The default maps the image onto Blender's front (XZ) plane, upright when
    seen from the front view (image y down becomes -Z), 100 pixels per unit: x_axis (1, 0, 0),
    y_axis (0, 0, -1), scale 0.01, so the normal is +Y (away from the front-view camera).
    """

    def __init__(self, origin=(0.0, 0.0, 0.0), x_axis=(1.0, 0.0, 0.0), y_axis=(0.0, 0.0, -1.0), scale=0.01):
        self.origin = _vec3(origin, "plane origin")
        self.x_axis = _vec3(x_axis, "plane x_axis")
        self.y_axis = _vec3(y_axis, "plane y_axis")
        try:
            self.scale = float(scale)
        except (TypeError, ValueError):
            raise SourceError(f"plane scale must be a number, not {_r(scale)}") from None
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise SourceError(f"plane scale is {_r(scale)}; it must be a finite number greater than 0")
        ax, ay, az = self.x_axis
        bx, by, bz = self.y_axis
        n = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
        # hypot, not a sum of squares: huge axes must not overflow (found by fuzz/fuzz_jobfile.py)
        length = math.hypot(*n)
        scale_ref = math.hypot(ax, ay, az) * math.hypot(bx, by, bz)
        if not (math.isfinite(length) and math.isfinite(scale_ref)):
            raise SourceError("plane x_axis and y_axis are too large: their lengths overflow")
        if not length > 1e-12 * max(scale_ref, 1e-300):
            raise SourceError("plane x_axis and y_axis are parallel (or zero); they must span a plane")
        self.normal = (n[0] / length, n[1] / length, n[2] / length)

    @classmethod
    def from_dict(cls, d):
        """From ``{"origin": [..3], "x_axis": [..3], "y_axis": [..3], "scale": s}``; missing keys
        take the defaults."""
        if d is None:
            return cls()
        if not isinstance(d, dict):
            raise SourceError(f"\"plane\" must be an object, not {_r(d)}")
        unknown = set(d) - {"origin", "x_axis", "y_axis", "scale"}
        if unknown:
            raise SourceError(f"\"plane\" has unknown keys {_r(sorted(unknown))}; use origin, x_axis, "
                              "y_axis and scale")
        default = cls()
        return cls(d.get("origin", default.origin), d.get("x_axis", default.x_axis),
                   d.get("y_axis", default.y_axis), d.get("scale", default.scale))

    def to_dict(self):
        return {"origin": list(self.origin), "x_axis": list(self.x_axis), "y_axis": list(self.y_axis),
                "scale": self.scale}

    def point(self, x, y, z=0.0):
        """3D position of contour point (x, y) lifted by z (3D units) along the normal."""
        s = self.scale
        return tuple(self.origin[k] + s * (x * self.x_axis[k] + y * self.y_axis[k]) + z * self.normal[k]
                     for k in range(3))


def resample_closed(points, count):
    """``count`` points at uniform arc length around a closed polygon, starting at points[0]
    (SPEC §7.2 OPTION: resample frame 0 uniformly before the correspondence)."""
    n = len(points)
    if count < 3:
        raise SourceError(f"a contour must be resampled to at least 3 points, not {count}")
    cum = [0.0]
    for i in range(n):
        cum.append(cum[-1] + math.dist(points[i], points[(i + 1) % n]))
    total = cum[-1]
    if total <= 0:
        raise SourceError("cannot resample a contour of length 0")
    out = []
    k = 0
    for j in range(count):
        s = total * j / count
        while k + 1 < n and cum[k + 1] <= s:
            k += 1
        seg = cum[k + 1] - cum[k]
        u = (s - cum[k]) / seg if seg > 0 else 0.0
        (x0, y0), (x1, y1) = points[k], points[(k + 1) % n]
        out.append((x0 + u * (x1 - x0), y0 + u * (y1 - y0)))
    return out


def _centroid(points):
    n = len(points)
    return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)


def _nearest(points, q):
    def d2(i):  # products, not ** 2 (same value; no OverflowError for huge coordinates)
        dx, dy = points[i][0] - q[0], points[i][1] - q[1]
        return dx * dx + dy * dy
    return min(range(len(points)), key=d2)


def resolve_markers(contours, marker=0):
    """One start-marker vertex index per frame (SPEC §7.1: the marker becomes vertex 0).

    * an int: that vertex of frame 0; every later frame takes its vertex nearest to the previous
      frame's marker point moved by the change of the vertex centroid (a simple tracker that
      follows a feature while the motion between frames is small);
    * ``{"near": [x, y]}``: the vertex of frame 0 nearest to that pixel, then tracked as above;
    * a list of ints, one per frame: used as given (for markers picked by hand or by a tracker);
    * ``"top"``, ``"bottom"``, ``"left"``, ``"right"``: the extreme vertex of every frame (smallest
      y is "top", since y points down).
    """
    count = len(contours)
    if isinstance(marker, str):
        keys = {"top": lambda p: (p[1], p[0]), "bottom": lambda p: (-p[1], p[0]),
                "left": lambda p: (p[0], p[1]), "right": lambda p: (-p[0], p[1])}
        if marker not in keys:
            raise SourceError(f"marker {_r(marker)} is unknown; use a vertex index, {{\"near\": [x, y]}}, "
                              "a list of indices, or top/bottom/left/right")
        return [min(range(len(c)), key=lambda i, c=c: keys[marker](c[i])) for c in contours]
    if isinstance(marker, (list, tuple)):
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in marker):
            raise SourceError(f"a marker list must hold one vertex index per frame, not {_r(marker)}")
        if len(marker) != count:
            raise SourceError(f"the marker list has {len(marker)} entries, but the source has "
                              f"{count} frames")
        for f, (m, c) in enumerate(zip(marker, contours)):
            if not 0 <= m < len(c):
                raise SourceError(f"the marker of frame {f} is vertex {m}, but the frame has "
                                  f"{len(c)} points")
        return list(marker)
    if isinstance(marker, dict):
        near = marker.get("near")
        if set(marker) != {"near"} or not isinstance(near, (list, tuple)) or len(near) != 2:
            raise SourceError(f"a point marker is written {{\"near\": [x, y]}}, not {_r(marker)}")
        try:
            first = _nearest(contours[0], (float(near[0]), float(near[1])))
        except (TypeError, ValueError):
            raise SourceError(f"a point marker needs two numbers, not {_r(near)}") from None
    elif isinstance(marker, int) and not isinstance(marker, bool):
        if not 0 <= marker < len(contours[0]):
            raise SourceError(f"the marker is vertex {marker}, but frame 0 has {len(contours[0])} points")
        first = marker
    else:
        raise SourceError(f"marker {_r(marker)} must be a vertex index, {{\"near\": [x, y]}}, a list "
                          "of indices or a side name")
    markers = [first]
    g_prev = _centroid(contours[0])
    q = contours[0][first]
    for c in contours[1:]:
        g = _centroid(c)
        m = _nearest(c, (q[0] + g[0] - g_prev[0], q[1] + g[1] - g_prev[1]))
        markers.append(m)
        q, g_prev = c[m], g
    return markers


class Source2D:
    """A 2D source ready for the transfer.

    ``frames``: one flat ``array('d')`` of 3D positions per frame, ``(points + 2) * 3`` values in the
    same vertex order every frame (the contour vertices, then the top and the bottom apex).
    ``triangles``: one ``array('i')`` of ``2 * points * 3`` indices shared by all frames, outward.
    ``contours``: the corresponded 2D contours (counter-clockwise, marker first).
    """

    def __init__(self, name, frames, triangles, contours, plane, apex_height, markers, image_size=None,
                 files=None):
        self.name = name
        self.frames = frames
        self.triangles = triangles
        self.contours = contours
        self.plane = plane
        self.apex_height = apex_height
        self.markers = markers
        self.image_size = image_size
        self.files = files or []

    @property
    def vertex_count(self):
        return len(self.frames[0]) // 3

    @property
    def frame_count(self):
        return len(self.frames)

    def __repr__(self):
        return (f"Source2D({_r(self.name)}, {self.frame_count} frames, {self.vertex_count} vertices, "
                f"apex height {self.apex_height:.6g})")


def build_bipyramids(contours, marker=0, plane=None, apex_height=None, points=None, name="2d"):
    """Per-frame bipyramid control meshes of a contour sequence (SPEC §7.1–7.3).

    ``marker``: see :func:`resolve_markers`. ``plane``: a :class:`Plane` or its dict (default
    :class:`Plane`). ``apex_height``: h in 3D units, the same for every frame; ``None`` takes the
    default of SPEC §7.4, the mean distance of frame 0's vertices from their centroid in 3D;
    ``"infinite"`` is not available here (it needs virtual apexes in the core). ``points``: resample
    frame 0 uniformly to this many vertices first (``None`` keeps frame 0's own vertices, as the
    paper does). Returns a :class:`Source2D`. Needs the compiled module (correspondence and
    bipyramids run in the C core)."""
    from . import engine

    if not contours:
        raise SourceError(f"source {_r(name)} has 0 frames; a 2D source needs at least 1")
    contours = [_clean_contour(c, f"source {_r(name)}, frame {f}") for f, c in enumerate(contours)]
    if not isinstance(plane, Plane):
        plane = Plane.from_dict(plane)
    markers = resolve_markers(contours, marker)
    if points is not None:
        if not (isinstance(points, int) and not isinstance(points, bool) and points >= 3):
            raise SourceError(f"\"points\" is {_r(points)}; it must be an integer of at least 3")
        m0 = markers[0]
        first = contours[0][m0:] + contours[0][:m0]
        contours = [resample_closed(first, points)] + contours[1:]
        markers = [0] + markers[1:]
    for f, c in enumerate(contours):
        if signed_area(c) == 0.0:
            raise SourceError(f"source {_r(name)}, frame {f}: the contour encloses no area")
    corresponded = [list(zip(flat[0::2], flat[1::2])) for flat in engine.contour_correspond(contours, markers)]

    if apex_height is None:
        q3 = [plane.point(x, y) for x, y in corresponded[0]]
        g = [sum(p[k] for p in q3) / len(q3) for k in range(3)]
        apex_height = sum(math.dist(p, g) for p in q3) / len(q3)
    else:
        try:
            apex_height = float(apex_height)
        except (TypeError, ValueError):
            raise SourceError(f"\"apex_height\" is {_r(apex_height)}; it must be a number") from None
    if not (math.isfinite(apex_height) and apex_height > 0):
        raise SourceError(f"source {_r(name)}: the apex height is {_r(apex_height)}; it must be a finite "
                          "number greater than 0")

    frames = []
    triangles = None
    for f, contour in enumerate(corresponded):
        cage = engine.contour_bipyramid(contour, apex_height)
        positions = cage.positions
        if triangles is None:
            triangles = array("i", cage.triangles)
        elif cage.triangles != triangles:
            raise SourceError(f"source {_r(name)}, frame {f}: the bipyramid triangles differ from "
                              "frame 0's")
        out = array("d", [0.0]) * len(positions)
        for i in range(len(positions) // 3):
            p = plane.point(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2])
            out[3 * i], out[3 * i + 1], out[3 * i + 2] = p
        frames.append(out)
    return Source2D(name, frames, triangles, corresponded, plane, apex_height, markers)


_SOURCE_KEYS = {"name", "contours", "masks", "svg", "marker", "plane", "apex_height", "points",
                "threshold", "channel", "tolerance"}


def load_2d_source(spec, base_dir="."):
    """Builds a :class:`Source2D` from a job-file entry, e.g.
    ``{"name": "wheel", "contours": "wheel.json", "marker": 0}``,
    ``{"name": "camel2d", "masks": "masks/*.png"}`` or ``{"name": "lips", "svg": "frames/*.svg"}``,
    each with optional ``"plane"``, ``"apex_height"``, ``"marker"`` and ``"points"``; masks also
    take ``"threshold"`` (128) and ``"channel"`` ("luminance"), SVG ``"tolerance"`` (0.25). Relative
    paths are taken from ``base_dir``. Masks are resampled to 200 points unless ``"points"`` says
    otherwise (``null`` keeps every traced vertex, one per boundary pixel edge)."""
    if not isinstance(spec, dict):
        raise SourceError(f"a 2D source must be an object, not {_r(spec)}")
    name = spec.get("name", "2d")
    unknown = set(spec) - _SOURCE_KEYS
    if unknown:
        raise SourceError(f"source {_r(name)} has unknown keys {_r(sorted(unknown))}")
    kinds = [k for k in ("contours", "masks", "svg") if k in spec]
    if len(kinds) != 1:
        raise SourceError(f"source {_r(name)} needs exactly one of \"contours\", \"masks\" or \"svg\", "
                          f"not {len(kinds)}")
    kind = kinds[0]
    image_size = None
    files = []
    points = spec.get("points")
    if kind == "contours":
        path = spec["contours"]
        path = path if os.path.isabs(path) else os.path.join(base_dir, path)
        contours, image_size = load_contours_json(path)
        files = [path]
    elif kind == "masks":
        contours, image_size, files = load_mask_contours(
            spec["masks"], base_dir, spec.get("threshold", 128), spec.get("channel", "luminance"))
        points = spec.get("points", 200)
    else:
        tolerance = spec.get("tolerance", 0.25)
        if not (isinstance(tolerance, (int, float)) and tolerance > 0):
            raise SourceError(f"source {_r(name)}: \"tolerance\" is {_r(tolerance)}; it must be > 0")
        contours, files = load_svg_contours(spec["svg"], base_dir, float(tolerance))
    source = build_bipyramids(contours, spec.get("marker", 0), spec.get("plane"), spec.get("apex_height"),
                              points, name)
    source.image_size = image_size
    source.files = files
    return source
