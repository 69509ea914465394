# SPDX-License-Identifier: GPL-3.0-or-later
"""The one door to the compiled core: bind a target to its sources through sketch pairs, evaluate frames.

This module never imports ``bpy``; the Blender add-on and the command line both call only this API,
and it alone imports the compiled ``_sat`` module (lazily, so that job validation, OBJ I/O and the
tests that need no core run without it).

    >>> binding = bind(target, [source_rest], [pair], {"eq52": "off"})
    >>> positions = binding.frame([source_frame_positions])      # array('d'), 3 x target vertices

Inputs are validated here first, cheaply, with sentences that name the field
(``pairs[2].target_sketch.mode: expected one of 'as-is', 'surface', 'inside', got 'inner'``);
what only the core can check (a sketch that misses the mesh, an empty ROI) comes back from it as an
:class:`EngineError` carrying the core's stage, index, status and sentence.

Pair dict (every key but the two sketches is optional)::

    source         int, index into `sources` (default 0)
    source_sketch  {points, mode, view, origins}: points = flat array('d') or a list of 3-sequences
    target_sketch  (>= 2 points); mode 'as-is' | 'surface' | 'inside'; view = 3 numbers (required for
                   'surface' and 'inside', the direction from the eye into the scene); origins =
                   optional per-point eye positions (same count as points)
    source_radius, target_radius   ROI distance threshold > 0, or None / 'auto' (0.25 x sketch length)
    source_planes, target_planes   list of {point: 3 numbers, normal: 3 numbers, non-zero}
    weight         w_sketch > 0 (default 1)
    scale          'auto' (PCA boxes, options.scale) or a number > 0
    rotation       {axis: 3 numbers, degrees: number} or 9 numbers (row-major 3x3 rotation)
    keys           list of {at: [0, 1], weight: > 0 (1), scale: > 0 (1)} along the target sketch
    smoothing      {smooth, rigid, length, data}, any subset, numbers >= 0 (missing: the global value)
    blend          regions 'split': blend band width as a fraction of each sketch's length, 0..10
                   (missing: options.region_blend)
    name           optional label, used only in messages and reports

Options (all optional) are defined once, by the core's option schema (csrc/src/options.c, exported as
:func:`options_schema`); docs/job-format.md's table is generated from it. :func:`normalize_options`
has the core check them and only puts the caller's field path into its messages.
"""

import json
import math
import time
from array import array

from . import limits

__all__ = [
    "EngineError",
    "CoreUnavailableError",
    "Mesh",
    "Binding",
    "bind",
    "normalize_pair",
    "normalize_options",
    "options_defaults",
    "core_available",
    "contour_trace",
    "contour_correspond",
    "contour_bipyramid",
    "SKETCH_MODES",
    "options_schema",
    "option_keys",
    "option_choices",
]

SKETCH_MODES = ("as-is", "surface", "inside")

SMOOTHING_KEYS = ("smooth", "rigid", "length", "data")
PAIR_KEYS = ("source", "source_sketch", "target_sketch", "source_radius", "target_radius", "source_planes",
             "target_planes", "weight", "scale", "rotation", "keys", "smoothing", "blend", "name")
SKETCH_KEYS = ("points", "mode", "view", "origins")



class EngineError(Exception):
    """A failure of the transfer: bad input found here, or an error reported by the core.

    ``str(e)`` is one sentence. ``stage`` is the core's stage ("sketch", "roi", "weights", ...) or
    "input" for what this module rejected; ``index`` the offending index (pair, vertex, ...) or -1;
    ``status`` 'argument', 'geometry', 'solver', 'numeric', 'cancelled', 'out-of-memory' or
    'unavailable'; ``field`` the path of the offending input field, when known.
    """

    def __init__(self, message, stage="input", index=-1, status="argument", field=None):
        super().__init__(message)
        self.message = message
        self.stage = stage
        self.index = index
        self.status = status
        self.field = field

    def __str__(self):
        return self.message


class CoreUnavailableError(EngineError, ImportError):
    """The compiled module ``_sat`` is missing or does not load."""


_core_module = None


def _core():
    global _core_module
    if _core_module is None:
        try:
            from . import _sat
        except ImportError as e:
            raise CoreUnavailableError(
                f"the compiled core (sketch_transfer/_sat.abi3.so) is missing or does not load ({e}); "
                "build it by running `make` in the repository root",
                stage="import", status="unavailable") from e
        _core_module = _sat
    return _core_module


def core_available():
    """True if the compiled core can be imported."""
    try:
        _core()
    except CoreUnavailableError:
        return False
    return True


def options_defaults():
    """The core's default options as a dict of the option keys (enums as strings)."""
    return _core().options_defaults()


_schema = None


def options_schema():
    """The core's option schema: a tuple of one dict per option, in documentation order, with
    ``name`` (``"smoothing.data"`` for a member of an object option), ``type`` ('number', 'integer',
    'boolean', 'choice'), ``default``, ``min``/``max`` (None: unbounded) with ``min_open``/``max_open``,
    ``auto`` (the value null / "auto" stands for, or None), ``choices`` (each with name, value, label,
    doc), ``true_choice``/``false_choice``, ``unit``, ``label``, ``doc``, ``section`` and ``since``."""
    global _schema
    if _schema is None:
        _schema = _core().options_schema()
    return _schema


def option_keys():
    """The keys an options dict may have, in documentation order ("smoothing" once for its members)."""
    return tuple(dict.fromkeys(row["name"].split(".")[0] for row in options_schema()))


def option_choices():
    """{option name: its choice names in documentation order} for the choice options."""
    return {row["name"]: tuple(c["name"] for c in row["choices"])
            for row in options_schema() if row["type"] == "choice"}


# ------------------------------------------------------------------------------------------------
# Meshes
# ------------------------------------------------------------------------------------------------

def _flat_doubles(values, what):
    """A flat array('d') from an array('d'), a flat sequence of numbers or a sequence of 3-sequences."""
    if isinstance(values, array) and values.typecode == "d":
        return values
    if isinstance(values, (memoryview, bytes, bytearray)):
        raise EngineError(f"{what}: expected array('d') or a list of (x, y, z), got {type(values).__name__}",
                          field=what)
    try:
        values = list(values)
    except TypeError:
        raise EngineError(f"{what}: expected array('d') or a list of (x, y, z), got {type(values).__name__}",
                          field=what) from None
    if values and not isinstance(values[0], (int, float)):
        flat = array("d")
        for i, p in enumerate(values):
            try:
                if len(p) != 3:
                    raise TypeError
                flat.extend(p)
            except TypeError:
                raise EngineError(f"{what}[{i}]: expected 3 numbers, got {_show(p)}", field=f"{what}[{i}]") from None
        return flat
    try:
        return array("d", values)
    except TypeError:
        raise EngineError(f"{what}: expected numbers, got {_show(values)}", field=what) from None


class Mesh:
    """A triangle mesh or a point cloud: flat xyz positions (array('d')) and flat int32 triangles.

    ``triangles`` is None for a point cloud (a target only: a source must be a triangle mesh).
    Arrays that already have the right type are kept, not copied.
    """

    __slots__ = ("positions", "triangles")

    def __init__(self, positions, triangles=None):
        self.positions = _flat_doubles(positions, "positions")
        if len(self.positions) % 3:
            raise EngineError(f"positions: {len(self.positions)} numbers is not a multiple of 3", field="positions")
        if triangles is None:
            self.triangles = None
        else:
            if isinstance(triangles, array) and triangles.typecode == "i":
                tris = triangles
            else:
                tris = array("i")
                for t in triangles:
                    if isinstance(t, int):
                        tris.append(t)
                    else:
                        tris.extend(t)
            if len(tris) % 3:
                raise EngineError(f"triangles: {len(tris)} indices is not a multiple of 3", field="triangles")
            self.triangles = tris if len(tris) else None

    @classmethod
    def from_tuples(cls, vertices, triangles=None):
        """Mesh from [(x, y, z), ...] and optionally [(a, b, c), ...] (0-based indices)."""
        flat = array("d")
        for v in vertices:
            flat.extend(v)
        tris = None
        if triangles is not None:
            tris = array("i")
            for t in triangles:
                tris.extend(t)
        return cls(flat, tris)

    @property
    def vertex_count(self):
        return len(self.positions) // 3

    @property
    def triangle_count(self):
        return 0 if self.triangles is None else len(self.triangles) // 3

    @property
    def is_point_cloud(self):
        return self.triangles is None

    def vertices(self):
        """The positions as a list of (x, y, z) tuples."""
        p = self.positions
        return list(zip(p[0::3], p[1::3], p[2::3]))

    def bounds(self):
        """((min x, min y, min z), (max x, max y, max z)); zeros for an empty mesh."""
        p = self.positions
        if not p:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return tuple(min(p[c::3]) for c in range(3)), tuple(max(p[c::3]) for c in range(3))

    def diagonal(self):
        lo, hi = self.bounds()
        return math.dist(lo, hi)

    def __repr__(self):
        return f"Mesh({self.vertex_count} vertices, {self.triangle_count} triangles)"


def _as_mesh(obj, what):
    if isinstance(obj, Mesh):
        return obj
    if hasattr(obj, "positions"):
        return Mesh(obj.positions, getattr(obj, "triangles", None))
    raise EngineError(f"{what}: expected a Mesh, got {type(obj).__name__}", field=what)


def _positions_of(obj, what, count):
    p = obj.positions if hasattr(obj, "positions") else obj
    p = _flat_doubles(p, what)
    if len(p) != 3 * count:
        raise EngineError(f"{what}: expected {count} vertices ({3 * count} numbers), got {len(p)} numbers",
                          field=what)
    return p


# ------------------------------------------------------------------------------------------------
# Validation and normalization (cheap checks, sentences naming the field)
# ------------------------------------------------------------------------------------------------

def _show(value, limit=60):
    """A value as a user would have written it in JSON; strings in single quotes."""
    if isinstance(value, str):
        text = repr(value)
    elif isinstance(value, float) and not math.isfinite(value):
        text = "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    else:
        try:
            text = json.dumps(value)
        except (TypeError, ValueError):
            text = type(value).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fail(path, sentence, index=-1):
    raise EngineError(f"{path}: {sentence}", stage="input", index=index, status="argument", field=path)


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(v, path, *, low=None, high=None, low_open=False, index=-1):
    if not _is_number(v):
        _fail(path, f"expected a number, got {_show(v)}", index)
    try:
        v = float(v)
    except OverflowError:  # an integer beyond the range of a double (found by fuzz/fuzz_jobfile.py)
        _fail(path, f"expected a finite number, got an integer of {len(str(abs(v)))} digits", index)
    if not math.isfinite(v):
        _fail(path, f"expected a finite number, got {_show(v)}", index)
    if low is not None and (v < low or (low_open and v == low)):
        _fail(path, f"expected a number {'>' if low_open else '>='} {low:g}, got {v:g}", index)
    if high is not None and v > high:
        _fail(path, f"expected a number <= {high:g}, got {v:g}", index)
    return v


def _integer(v, path, *, low=None, high=None, index=-1):
    if not isinstance(v, int) or isinstance(v, bool):
        _fail(path, f"expected an integer, got {_show(v)}", index)
    if (low is not None and v < low) or (high is not None and v > high):
        rng = f"in [{low}, {high}]" if high is not None else f">= {low}"
        _fail(path, f"expected an integer {rng}, got {v}", index)
    return v


def _boolean(v, path, index=-1):
    if not isinstance(v, bool):
        _fail(path, f"expected true or false, got {_show(v)}", index)
    return v


def _choice(v, path, choices, index=-1):
    if not isinstance(v, str) or v not in choices:
        listed = ", ".join(repr(c) for c in choices)
        _fail(path, f"expected one of {listed}, got {_show(v)}", index)
    return v


def _vec3(v, path, *, nonzero=False, index=-1):
    if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") or len(v) != 3:
        _fail(path, f"expected 3 numbers, got {_show(v if not isinstance(v, array) else list(v))}", index)
    out = tuple(_number(c, f"{path}[{i}]", index=index) for i, c in enumerate(v))
    if nonzero and not any(out):
        _fail(path, "expected a non-zero vector, got [0, 0, 0]", index)
    return out


def _dict(v, path, allowed, index=-1):
    if not isinstance(v, dict):
        _fail(path, f"expected an object {{...}}, got {_show(v)}", index)
    for key in v:
        if key not in allowed:
            listed = ", ".join(repr(a) for a in allowed)
            _fail(f"{path}.{limits.clip(key)}", f"unknown key (known keys here: {listed})", index)
    return v


def _list(v, path, index=-1):
    if not isinstance(v, (list, tuple)):
        _fail(path, f"expected a list, got {_show(v)}", index)
    return v


def _points(v, path, *, minimum, index=-1):
    """Flat array('d') of finite xyz triples from array('d') or a list of 3-sequences."""
    if isinstance(v, array) and v.typecode == "d":
        if len(v) % 3:
            _fail(path, f"a flat array needs a multiple of 3 numbers, got {len(v)}", index)
        flat = v
        for i, c in enumerate(flat):
            if not math.isfinite(c):
                _fail(f"{path}[{i // 3}]", f"expected finite numbers, got {_show(c)}", index)
    else:
        if isinstance(v, (str, bytes, dict)) or not isinstance(v, (list, tuple)):
            _fail(path, f"expected a list of [x, y, z] points, got {_show(v)}", index)
        flat = array("d")
        for i, p in enumerate(v):
            flat.extend(_vec3(p, f"{path}[{i}]", index=index))
    count = len(flat) // 3
    if count < minimum:
        _fail(path, f"expected at least {minimum} points, got {count}", index)
    return flat


def _sketch(v, path, index):
    _dict(v, path, SKETCH_KEYS, index)
    if "points" not in v:
        _fail(path, "missing key 'points'", index)
    points = _points(v["points"], f"{path}.points", minimum=2, index=index)
    mode = _choice(v.get("mode", "as-is"), f"{path}.mode", SKETCH_MODES, index)
    view = v.get("view")
    if view is not None:
        view = _vec3(view, f"{path}.view", nonzero=True, index=index)
    elif mode != "as-is":
        _fail(f"{path}.view", f"required for mode {mode!r}: the projection direction, 3 numbers", index)
    origins = v.get("origins")
    if origins is not None:
        origins = _points(origins, f"{path}.origins", minimum=0, index=index)
        if len(origins) != len(points):
            _fail(f"{path}.origins", f"expected one origin per point ({len(points) // 3}), got {len(origins) // 3}",
                  index)
    return {"points": points, "mode": mode, "view": view, "origins": origins}


def _radius(v, path, index):
    if v is None or v == "auto":
        return None
    return _number(v, path, low=0.0, low_open=True, index=index)


def _planes(v, path, index):
    out = []
    for i, p in enumerate(_list(v, path, index)):
        item = f"{path}[{i}]"
        _dict(p, item, ("point", "normal"), index)
        for key in ("point", "normal"):
            if key not in p:
                _fail(item, f"missing key {key!r}", index)
        out.append({"point": _vec3(p["point"], f"{item}.point", index=index),
                    "normal": _vec3(p["normal"], f"{item}.normal", nonzero=True, index=index)})
    return out


def _rotation(v, path, index):
    """A row-major 3x3 rotation from {axis, degrees}, 9 numbers or 3 rows of 3."""
    if v is None:
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    if isinstance(v, dict):
        _dict(v, path, ("axis", "degrees"), index)
        for key in ("axis", "degrees"):
            if key not in v:
                _fail(path, f"missing key {key!r}", index)
        axis = _vec3(v["axis"], f"{path}.axis", nonzero=True, index=index)
        angle = math.radians(_number(v["degrees"], f"{path}.degrees", index=index))
        n = math.sqrt(sum(a * a for a in axis))
        x, y, z = (a / n for a in axis)
        c, s = math.cos(angle), math.sin(angle)
        C = 1.0 - c
        return (c + x * x * C, x * y * C - z * s, x * z * C + y * s,
                y * x * C + z * s, c + y * y * C, y * z * C - x * s,
                z * x * C - y * s, z * y * C + x * s, c + z * z * C)
    if isinstance(v, (list, tuple)) and len(v) == 3 and all(isinstance(r, (list, tuple)) for r in v):
        v = [c for r in v for c in (_vec3(r, path, index=index))]
    if not isinstance(v, (list, tuple)) or len(v) != 9:
        _fail(path, f"expected {{\"axis\": [x, y, z], \"degrees\": a}} or 9 numbers (row-major), got {_show(v)}",
              index)
    m = tuple(_number(c, f"{path}[{i}]", index=index) for i, c in enumerate(v))
    # R^T R = I and det R = +1, to 1e-6: a typo in a hand-written matrix is caught here.
    worst = 0.0
    for i in range(3):
        for j in range(3):
            dot = sum(m[3 * k + i] * m[3 * k + j] for k in range(3))
            worst = max(worst, abs(dot - (1.0 if i == j else 0.0)))
    det = (m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
           + m[2] * (m[3] * m[7] - m[4] * m[6]))
    if worst > 1e-6 or det < 0:
        _fail(path, f"not a rotation matrix (max |R^T R - I| = {worst:.3g}, det = {det:.6g}); "
                    "use 'scale' for scaling", index)
    return m


def _keys(v, path, index):
    out = []
    for i, k in enumerate(_list(v, path, index)):
        item = f"{path}[{i}]"
        _dict(k, item, ("at", "weight", "scale"), index)
        if "at" not in k:
            _fail(item, "missing key 'at'", index)
        out.append({"at": _number(k["at"], f"{item}.at", low=0.0, high=1.0, index=index),
                    "weight": _number(k.get("weight", 1.0), f"{item}.weight", low=0.0, low_open=True, index=index),
                    "scale": _number(k.get("scale", 1.0), f"{item}.scale", low=0.0, low_open=True, index=index)})
    out.sort(key=lambda key: key["at"])  # piecewise linear in arc length: order is all that matters
    return out


def _smoothing(v, path, index=-1):
    """The components given (numbers >= 0); the core uses the global value for the others."""
    _dict(v, path, SMOOTHING_KEYS, index)
    return {key: _number(v[key], f"{path}.{key}", low=0.0, index=index)
            for key in SMOOTHING_KEYS if v.get(key) is not None}


def normalize_pair(pair, index, source_count, path=None):
    """Validates one pair dict and returns the dict the core takes (floats, mode strings, flat arrays;
    None for "automatic"). Normalizing a normalized pair gives it back unchanged (without 'name').

    ``path`` names the pair in messages (default ``pairs[index]``).
    """
    path = path or f"pairs[{index}]"
    _dict(pair, path, PAIR_KEYS, index)
    for key in ("source_sketch", "target_sketch"):
        if key not in pair:
            _fail(path, f"missing key {key!r}", index)
    name = pair.get("name")
    if name is not None and not isinstance(name, str):
        _fail(f"{path}.name", f"expected a string, got {_show(name)}", index)
    source = _integer(pair.get("source", 0), f"{path}.source", low=0, index=index)
    if source >= source_count:
        _fail(f"{path}.source", f"there is no source {source} ({source_count} source"
                                f"{'s' if source_count != 1 else ''}, numbered from 0)", index)
    scale = pair.get("scale", "auto")
    if scale is None or scale == "auto":
        scale = None  # the core computes it from the PCA boxes (options.scale)
    else:
        scale = _number(scale, f"{path}.scale", low=0.0, low_open=True, index=index)
    return {
        "source": source,
        "source_sketch": _sketch(pair["source_sketch"], f"{path}.source_sketch", index),
        "target_sketch": _sketch(pair["target_sketch"], f"{path}.target_sketch", index),
        "source_radius": _radius(pair.get("source_radius"), f"{path}.source_radius", index),
        "target_radius": _radius(pair.get("target_radius"), f"{path}.target_radius", index),
        "source_planes": _planes(pair.get("source_planes", []), f"{path}.source_planes", index),
        "target_planes": _planes(pair.get("target_planes", []), f"{path}.target_planes", index),
        "weight": _number(pair.get("weight", 1.0), f"{path}.weight", low=0.0, low_open=True, index=index),
        "scale": scale,
        "rotation": _rotation(pair.get("rotation"), f"{path}.rotation", index),
        "keys": _keys(pair.get("keys", []), f"{path}.keys", index),
        "smoothing": _smoothing(pair.get("smoothing", {}), f"{path}.smoothing", index),
        **({"blend": _number(pair["blend"], f"{path}.blend", low=0.0, high=10.0, index=index)}
           if pair.get("blend") is not None else {}),
    }


def normalize_options(options, path="options"):
    """Validates an options dict and returns the dict the core takes (only the keys given).

    The core checks it against its option schema (the one place where types, ranges and choices
    live); this only puts ``path`` in place of "options" in the message."""
    if options is None:
        return {}
    try:
        return _core().options_check(options)
    except (ValueError, TypeError) as e:
        field, _, sentence = str(e).partition(": ")
        if field == "options" or field.startswith("options."):
            field = path + field[len("options"):]
        raise EngineError(f"{field}: {sentence}", stage="input", status="argument", field=field) from None


# ------------------------------------------------------------------------------------------------
# Binding
# ------------------------------------------------------------------------------------------------

def _translate_core_error(e):
    core = _core()
    if isinstance(e, core.Error):
        return EngineError(str(e), stage=getattr(e, "stage", ""), index=getattr(e, "index", -1),
                           status=getattr(e, "status", "argument"))
    return None


def _core_call(fn, *args):
    core = _core()
    try:
        return fn(*args)
    except core.Error as e:
        raise _translate_core_error(e) from None


class Binding:
    """A bound transfer: evaluate key frames and in-betweens. Made by :func:`bind`."""

    def __init__(self, handle, target_vertex_count, source_vertex_counts, pair_names, bind_seconds):
        self._handle = handle
        self.target_vertex_count = target_vertex_count
        self.source_vertex_counts = tuple(source_vertex_counts)
        self.pair_names = tuple(pair_names)
        self.bind_seconds = bind_seconds   # wall-clock seconds of the core's bind
        self.frame_seconds = []            # engine seconds of each frame()/inbetween() call, in order

    @property
    def pair_count(self):
        return len(self.pair_names)

    def _new_output(self):
        return array("d", [0.0]) * (3 * self.target_vertex_count)  # C-level repeat: no bytes() copy

    def frame(self, source_positions):
        """Target positions (array('d'), 3 x target vertices) for one key frame.

        ``source_positions``: one entry per source, each a Mesh, an array('d') or a list of (x, y, z),
        with that source's vertex count and rest-frame vertex order.
        """
        if not isinstance(source_positions, (list, tuple)):
            raise EngineError("source_positions: expected a list with one entry per source", field="source_positions")
        if len(source_positions) != len(self.source_vertex_counts):
            raise EngineError(f"source_positions: expected {len(self.source_vertex_counts)} sources, "
                              f"got {len(source_positions)}", field="source_positions")
        buffers = [_positions_of(p, f"source_positions[{s}]", self.source_vertex_counts[s])
                   for s, p in enumerate(source_positions)]
        out = self._new_output()
        start = time.perf_counter()
        _core_call(self._handle.frame, buffers, out)
        self.frame_seconds.append(time.perf_counter() - start)
        return out

    def inbetween(self, key_a, key_b, t):
        """An in-between at t in [0, 1] between two key-frame results of :meth:`frame`."""
        t = _number(t, "t", low=0.0, high=1.0)
        a = _positions_of(key_a, "key_a", self.target_vertex_count)
        b = _positions_of(key_b, "key_b", self.target_vertex_count)
        out = self._new_output()
        start = time.perf_counter()
        _core_call(self._handle.inbetween, a, b, t, out)
        self.frame_seconds.append(time.perf_counter() - start)
        return out

    def info(self):
        """Counts and per-stage seconds: see the core's sat_transfer_info."""
        return _core_call(self._handle.info)

    def pair_info(self, k):
        """What the bind computed for pair k (ROI sizes, sketch lengths, scale, radii, order, ...)."""
        return _core_call(self._handle.pair_info, _integer(k, "k", low=0, high=self.pair_count - 1))

    def sketch(self, k, which):
        """Processed sketch of pair k, which = 'source' or 'target', as a flat array('d')."""
        out = array("d")
        out.frombytes(_core_call(self._handle.sketch, _integer(k, "k", low=0, high=self.pair_count - 1), which))
        return out

    def roi(self, k, which):
        """ROI of pair k over the source's ('source') or the target's ('target') vertices: 0/1 bytes."""
        return _core_call(self._handle.roi, _integer(k, "k", low=0, high=self.pair_count - 1), which)

    def mapped_source(self, k):
        """Pair k's source region at rest mapped into target space (SPEC §2.5, the cage its target
        weights were computed in): a flat array('d'), 3 per source ROI vertex in vertex order."""
        out = array("d")
        out.frombytes(_core_call(self._handle.mapped_source, _integer(k, "k", low=0, high=self.pair_count - 1)))
        return out

    def reuse(self):
        """What this bind took from the binding it rebound (:func:`bind`'s ``previous``):
        {'sketches': processed sketches, 'pairs': pairs whose regions, map and weights were taken,
        'regions': the regions "split" were taken, 'factor': the factored smoothing matrix was taken}."""
        return _core_call(self._handle.reuse)

    @property
    def running(self):
        """True while a call runs on this binding (another thread's, or a rebind taking from it)."""
        return self._handle.running

    @property
    def closed(self):
        """True after :meth:`close`, or after a rebind consumed this binding."""
        return self._handle.closed

    def set_progress(self, progress):
        """Replaces the progress callable used by later frame() and inbetween() calls."""
        self._handle.set_progress(progress)

    def close(self):
        """Frees the core's memory now (the object is unusable afterwards)."""
        self._handle.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def bind(target, sources, pairs, options=None, progress=None, names=None, previous=None):
    """Binds `target` (Mesh, or a point cloud) to `sources` (rest-frame Meshes) through `pairs`.

    ``progress(stage, fraction)`` is called during the bind (and during later calls wherever the core
    reports progress); returning False (or raising) cancels the call, which then raises EngineError
    with status 'cancelled' (or the callable's own exception). None continues. ``names``: labels of the pairs for messages and reports (default:
    each pair's "name", or "pair k").

    ``previous``: a Binding to rebind from (the core's sat_transfer_rebind). Every stage whose inputs
    are unchanged is taken from it instead of computed (a pair's sketches, regions, map and weights;
    the regions "split"; the factored smoothing matrix), and the result is identical, bit for bit,
    to a bind without it. On success ``previous`` is consumed (closed: use the new binding); when
    the bind fails ``previous`` is unchanged.
    """
    target = _as_mesh(target, "target")
    if not isinstance(sources, (list, tuple)) or not sources:
        raise EngineError("sources: expected a non-empty list of source meshes", field="sources")
    sources = [_as_mesh(s, f"sources[{i}]") for i, s in enumerate(sources)]
    for i, s in enumerate(sources):
        if s.triangles is None:
            raise EngineError(f"sources[{i}]: a source must be a triangle mesh (its cage for the mean value "
                              "coordinates); this one has no triangles", field=f"sources[{i}]", index=i)
    if target.vertex_count == 0:
        raise EngineError("target: the mesh has no vertices", field="target")
    if not isinstance(pairs, (list, tuple)) or not pairs:
        raise EngineError("pairs: at least one sketch pair is needed, got 0", field="pairs")
    if progress is not None and not callable(progress):
        raise EngineError("progress: expected a callable or None", field="progress")
    if previous is not None and not isinstance(previous, Binding):
        raise EngineError("previous: expected a Binding or None", field="previous")
    normalized = [normalize_pair(p, k, len(sources)) for k, p in enumerate(pairs)]
    if names is None:
        names = [p.get("name") or f"pair {k}" for k, p in enumerate(pairs)]
    elif len(names) != len(pairs):
        raise EngineError(f"names: expected one name per pair ({len(pairs)}), got {len(names)}", field="names")
    opts = normalize_options(options)
    core = _core()
    empty_tris = array("i")
    start = time.perf_counter()
    try:
        handle = core.Transfer(target.positions, target.triangles,
                               [(s.positions, s.triangles if s.triangles is not None else empty_tris)
                                for s in sources],
                               normalized, opts, progress, previous._handle if previous is not None else None)
    except core.Error as e:
        raise _translate_core_error(e) from None
    seconds = time.perf_counter() - start
    return Binding(handle, target.vertex_count, [s.vertex_count for s in sources], names, seconds)


# ------------------------------------------------------------------------------------------------
# 2D contours (SPEC §7)
# ------------------------------------------------------------------------------------------------

def transform_points(points, rows, typecode="d"):
    """A new array(typecode) ('d' or 'f') of ``M p`` for the flat xyz ``points`` (array('f') or
    array('d')), M given by its top three rows (``rows``: three sequences of four numbers). Done in
    the compiled module: in Python this costs more per preview frame than the engine's frame."""
    if typecode not in ("d", "f"):
        raise EngineError(f"typecode: expected 'd' or 'f', got {typecode!r}", field="typecode")
    flat = [float(rows[r][c]) for r in range(3) for c in range(4)]
    out = array(typecode, [0.0]) * len(points)
    _core_call(_core().transform_points, points, flat, out)
    return out


def contour_trace(pixels, width, height, threshold=128, max_points=None):
    """Outer contour of the largest foreground region of a width x height 8-bit image (row-major,
    y down; foreground = value >= threshold) as a list of (x, y) pixel positions. ``max_points``:
    refuse (EngineError) a contour of more points, before its room is allocated."""
    width = _integer(width, "width", low=1)
    height = _integer(height, "height", low=1)
    threshold = _integer(threshold, "threshold", low=0, high=255)
    limit = -1 if max_points is None else _integer(max_points, "max_points", low=0)
    try:
        return _core_call(_core().contour_trace, pixels, width, height, threshold, limit)
    except ValueError as e:  # the module's size checks and the max_points refusal
        raise EngineError(str(e), stage="contour", status="argument") from None


def _xy_flat(contour, what):
    if isinstance(contour, array) and contour.typecode == "d":
        return contour
    flat = array("d")
    for i, p in enumerate(contour):
        if len(p) != 2:
            raise EngineError(f"{what}[{i}]: expected (x, y), got {_show(list(p))}", field=f"{what}[{i}]")
        flat.extend((float(p[0]), float(p[1])))
    return flat


def contour_correspond(contours, markers):
    """Brings closed 2D contours into correspondence with frame 0 (SPEC §7.1–7.2).

    ``contours``: one contour per frame, each a list of (x, y) or a flat array('d'); ``markers``: the
    index of each frame's start vertex. Returns one flat array('d') of frame 0's point count per frame.
    """
    flats = [_xy_flat(c, f"contours[{f}]") for f, c in enumerate(contours)]
    raw = _core_call(_core().contour_correspond, flats, list(markers))
    all_points = array("d")
    all_points.frombytes(raw)
    n = len(flats[0])
    return [all_points[f * n:(f + 1) * n] for f in range(len(flats))]


def contour_bipyramid(points, h=None):
    """Closed bipyramid cage of one corresponded contour (SPEC §7.3) as a Mesh of n + 2 vertices.

    ``h``: apex height; None uses the default of SPEC §7.4, the mean distance of the contour points
    from their centroid.
    """
    flat = _xy_flat(points, "points")
    n = len(flat) // 2
    if h is None:
        if n == 0:
            raise EngineError("points: the contour is empty", field="points")
        gx, gy = sum(flat[0::2]) / n, sum(flat[1::2]) / n
        h = sum(math.hypot(x - gx, y - gy) for x, y in zip(flat[0::2], flat[1::2])) / n
    h = _number(h, "h", low=0.0, low_open=True)
    pos_bytes, tri_bytes = _core_call(_core().contour_bipyramid, flat, h)
    positions, triangles = array("d"), array("i")
    positions.frombytes(pos_bytes)
    triangles.frombytes(tri_bytes)
    return Mesh(positions, triangles)
