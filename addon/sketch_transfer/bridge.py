# SPDX-License-Identifier: GPL-3.0-or-later
"""The one module that reads and writes Blender data for the engine.

Spaces: every position handed to the engine is in WORLD space — the target's rest mesh, the
sources' evaluated meshes at each frame, every stroke point, plane and view direction. The target's
results are converted back into the target's LOCAL space (with its world matrix at the rest frame)
before they are written as shape keys or a point cache.

What this module writes, it records on the target object (``ob["_sketch_transfer_bake"]``), so that
:func:`clear_bake` removes exactly that and nothing of the user's: shape keys it added (and the
Basis key only when it added it), the F-curves or the action it made, the Mesh Cache modifier. The
user's mesh, their shape keys and their F-curves are never written.

Nothing is written until a whole bake has been computed: a failure or a cancel leaves the file as
it was. Bindings are cached per scene and recomputed only when an input changed
(:func:`stale_reason` says which).
"""

import array
import bisect
import hashlib
import math
import os
import struct
import threading
import time

import bpy
from mathutils import Euler, Vector
from mathutils.bvhtree import BVHTree

from . import engine, gpencil, objio

BAKE_RECORD = "_sketch_transfer_bake"
PREVIEW_RECORD = "_sketch_transfer_preview"
PREVIEW_KEY = "ST_preview"
KEY_PREFIX = "ST_"
CACHE_MODIFIER = "Sketch Transfer Cache"

_OPTION_VALUES = {
    "hole": {"PAPER": "paper", "KEEP_CENTROID": "keep-centroid"},
    "map": {"PAPER": "paper", "RMF": "rmf"},
    "scale": {"CUBE_ROOT": "cube-root", "LITERAL": "literal", "CROSS": "cross"},
    "eq51": {"DISPLACEMENT": "displacement", "LITERAL": "literal"},
    "eq52": {"OFF": "off", "REST_CENTER": "rest", "DEFORMED_CENTER": "deformed"},
    "align": {"OFF": "off", "PAPER": "paper", "COVERED_ONLY": "covered-only", "ANCHOR_FIRST": "anchor-first"},
    "solver": {"NONE": "none", "UMFPACK": "umfpack", "CHOLMOD": "cholmod"},
    "weighting": {"LITERAL": "literal", "NORMALIZED": "normalized"},
}


class BridgeError(Exception):
    """Bad input or a failed step; the message is one sentence for the user."""


class Cancelled(Exception):
    """The user cancelled a long operation; nothing was changed."""


# ------------------------------------------------------------------------------------------------
# Positions and matrices
# ------------------------------------------------------------------------------------------------


def _is_identity(m):
    return all(abs(m[i][j] - (1.0 if i == j else 0.0)) < 1e-12 for i in range(4) for j in range(4))


def transform_flat(buf, m, typecode="d"):
    """array(typecode) of ``m @ p`` for the flat xyz points in ``buf`` (array('f') or array('d')),
    computed in double (in the compiled module: engine.transform_points)."""
    if _is_identity(m):
        return array.array(typecode, buf)
    return engine.transform_points(buf, [tuple(m[r]) for r in range(3)], typecode)


def _co(collection, count):
    buf = array.array("f", [0.0]) * (3 * count)
    if count:
        collection.foreach_get("co", buf)
    return buf


def _triangles(mesh):
    mesh.calc_loop_triangles()
    n = len(mesh.loop_triangles)
    tris = array.array("i", [0]) * (3 * n)
    if n:
        mesh.loop_triangles.foreach_get("vertices", tris)
    return tris


def evaluated_world(ob, depsgraph, with_triangles=False):
    """World-space positions (array('d')) of ``ob``'s evaluated mesh, and its triangles if asked."""
    ob_eval = ob.evaluated_get(depsgraph)
    mesh = ob_eval.to_mesh()
    try:
        local = _co(mesh.vertices, len(mesh.vertices))
        tris = _triangles(mesh) if with_triangles else None
        matrix = ob_eval.matrix_world.copy()
    finally:
        ob_eval.to_mesh_clear()
    return transform_flat(local, matrix), tris


def _depsgraph():
    return bpy.context.evaluated_depsgraph_get()


def _digest(*parts):
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        if isinstance(p, (bytes, bytearray, memoryview)):
            h.update(p)
        elif isinstance(p, array.array):
            h.update(p.tobytes())
        else:
            h.update(repr(p).encode())
        h.update(b"|")
    return h.hexdigest()


def _matrix_tuple(m):
    return tuple(round(v, 9) for row in m for v in row)


# ------------------------------------------------------------------------------------------------
# Settings -> engine inputs
# ------------------------------------------------------------------------------------------------


def settings_of(scene):
    return scene.sketch_transfer


def _check_target(settings):
    ob = settings.target
    if ob is None:
        raise BridgeError("Choose a target mesh in the Sketch Transfer panel.")
    if ob.type != "MESH":
        raise BridgeError("The target '%s' is a %s object; the target must be a mesh." % (ob.name, ob.type.lower()))
    if ob.mode == "EDIT":
        raise BridgeError("Leave Edit Mode on the target '%s' first." % ob.name)
    if len(ob.data.vertices) == 0:
        raise BridgeError("The target '%s' has no vertices." % ob.name)
    return ob


def _check_pairs(settings):
    if len(settings.pairs) == 0:
        raise BridgeError("Add at least one sketch pair.")
    for pair in settings.pairs:
        src = pair.source
        if src is None:
            raise BridgeError("Pair '%s' has no source object: choose an animated mesh." % pair.name)
        if src.type != "MESH":
            raise BridgeError("The source of pair '%s' ('%s') is not a mesh." % (pair.name, src.name))
        if src.mode == "EDIT":
            raise BridgeError("Leave Edit Mode on the source '%s' first." % src.name)


def _distinct_sources(settings):
    out = []
    for pair in settings.pairs:
        if pair.source is not None and pair.source.type == "MESH" and pair.source not in out:
            out.append(pair.source)
    return out


def _source_objects(settings):
    """Distinct source objects in pair order, and each pair's index into them."""
    objects, index = [], []
    for pair in settings.pairs:
        if pair.source not in objects:
            objects.append(pair.source)
        index.append(objects.index(pair.source))
    return objects, index


def read_stroke(scene, pair, which):
    """World-space points of a pair's source or target stroke (``which``: 'source' / 'target')."""
    ref = getattr(pair, which + "_stroke")
    try:
        points = gpencil.newest_stroke(ref.kind, ref.object, ref.layer, scene,
                                       settings_of(scene).rest_frame)
    except gpencil.StrokeError as e:
        raise BridgeError("The %s stroke of pair '%s' cannot be read: %s" % (which, pair.name, e)) from None
    if not points:
        raise BridgeError("Pair '%s' has no %s stroke: draw one with Draw %s Stroke, or pick a layer or "
                          "curve that has one." % (pair.name, which, which.capitalize()))
    if len(points) < 2:
        raise BridgeError("The %s stroke of pair '%s' has only %d point; a stroke needs at least 2."
                          % (which, pair.name, len(points)))
    return points


def _options(settings):
    return {
        "window": settings.window,
        "hole": _OPTION_VALUES["hole"][settings.hole],
        "map": _OPTION_VALUES["map"][settings.mapping],
        "scale": _OPTION_VALUES["scale"][settings.scale_rule],
        "eq51": _OPTION_VALUES["eq51"][settings.eq51],
        "eq52": _OPTION_VALUES["eq52"][settings.eq52],
        "align": _OPTION_VALUES["align"][settings.align],
        "falloff": settings.falloff,
        "far_field": settings.far_field,
        "solver": _OPTION_VALUES["solver"][settings.solver],
        "weighting": _OPTION_VALUES["weighting"][settings.weighting],
        "smoothing": {"smooth": settings.smooth_weight, "rigid": settings.rigid_weight,
                      "length": settings.length_weight, "data": settings.data_weight},
        "threads": settings.threads,
    }


def _plane(empty):
    m = empty.matrix_world
    return {"point": tuple(m.translation), "normal": tuple(m.col[2].xyz)}


def _pair_settings(pair):
    """The pair's numbers as the engine takes them (no sketches)."""
    rotation = Euler(pair.rotation).to_matrix()
    d = {
        "name": pair.name,
        "source_radius": None if pair.auto_source_radius else pair.source_radius,
        "target_radius": None if pair.auto_target_radius else pair.target_radius,
        "source_planes": [_plane(pair.source_plane)] if pair.source_plane else [],
        "target_planes": [_plane(pair.target_plane)] if pair.target_plane else [],
        "weight": pair.weight,
        "scale": "auto" if pair.auto_scale else pair.scale,
        "rotation": [rotation[r][c] for r in range(3) for c in range(3)],
        "keys": [{"at": k.at, "weight": k.weight, "scale": k.scale} for k in pair.keys],
    }
    return d


def _stroke_component(scene, pair, which):
    ref = getattr(pair, which + "_stroke")
    try:
        points = gpencil.newest_stroke(ref.kind, ref.object, ref.layer, scene, settings_of(scene).rest_frame)
    except gpencil.StrokeError as e:
        points = str(e)
    return _digest(ref.kind, ref.object.name if ref.object else "", ref.layer, ref.placement,
                   ref.has_view, tuple(ref.view) if ref.has_view else None, points)


def cheap_signature(scene):
    """What a binding depends on, read without changing the frame: dict of component -> digest.

    The sources' rest positions are added by the bind itself (:func:`prepare_bind`), which evaluates
    them at the rest frame.
    """
    settings = settings_of(scene)
    sig = {}
    ob = settings.target
    if ob is None or ob.type != "MESH":
        sig["target"] = "none"
    else:
        me = ob.data
        sig["target"] = _digest(ob.name, me.name, _co(me.vertices, len(me.vertices)), len(me.polygons),
                                _matrix_tuple(ob.matrix_world))
    for src in _distinct_sources(settings):
        me = src.data
        sig["source " + src.name] = _digest(me.name, _co(me.vertices, len(me.vertices)), len(me.polygons),
                                            [(m.name, m.type, m.show_viewport) for m in src.modifiers])
    sig["rest frame"] = settings.rest_frame
    sig["options"] = _digest(sorted(_options(settings).items()))
    sig["pair count"] = len(settings.pairs)
    for k, pair in enumerate(settings.pairs):
        src = pair.source
        src_part = ("none",) if src is None else (src.name, src.data.name if src.type == "MESH" else src.type)
        sig["pair %d" % k] = _digest(src_part, sorted(_pair_settings(pair).items()))
        sig["pair %d source stroke" % k] = _stroke_component(scene, pair, "source")
        sig["pair %d target stroke" % k] = _stroke_component(scene, pair, "target")
    return sig


def _reason(key, settings):
    if key == "target":
        return "the target mesh or its placement changed"
    if key == "rest frame":
        return "the rest frame changed"
    if key == "options":
        return "the global options changed"
    if key == "pair count":
        return "pairs were added or removed"
    if key.startswith("source rest"):
        return "the rest pose of source '%s' changed" % key[len("source rest "):]
    if key.startswith("source "):
        return "the mesh or modifiers of source '%s' changed" % key[len("source "):]
    words = key.split(" ")
    k = int(words[1])
    name = settings.pairs[k].name if k < len(settings.pairs) else str(k)
    if len(words) == 2:
        return "the settings of pair '%s' changed" % name
    return "the %s stroke of pair '%s' changed" % (words[2], name)


def _first_difference(old, new, settings):
    for key in new:
        if old.get(key) != new[key]:
            return _reason(key, settings)
    for key in old:
        if key not in new and not key.startswith("source rest"):
            return _reason(key, settings)
    return None


# ------------------------------------------------------------------------------------------------
# Sketch placement without a view direction (strokes made by scripts, or in `blender -b`)
# ------------------------------------------------------------------------------------------------


class _Surface:
    """A world-space triangle mesh for placing strokes that carry no view direction."""

    def __init__(self, positions, triangles):
        self.verts = [Vector(positions[i:i + 3]) for i in range(0, len(positions), 3)]
        self.tris = [tuple(triangles[i:i + 3]) for i in range(0, len(triangles), 3)]
        self.bvh = BVHTree.FromPolygons(self.verts, self.tris, all_triangles=True)
        self._normals = None
        lo = [min(v[c] for v in self.verts) for c in range(3)]
        hi = [max(v[c] for v in self.verts) for c in range(3)]
        self.scale = (Vector(hi) - Vector(lo)).length or 1.0

    def vertex_normals(self):
        # Area-weighted: the sum of the (unnormalized) face normals around each vertex.
        if self._normals is None:
            normals = [Vector((0.0, 0.0, 0.0)) for _ in self.verts]
            for a, b, c in self.tris:
                n = (self.verts[b] - self.verts[a]).cross(self.verts[c] - self.verts[a])
                normals[a] += n
                normals[b] += n
                normals[c] += n
            self._normals = normals
        return self._normals

    def nearest(self, p):
        return self.bvh.find_nearest(Vector(p))[0]

    def smooth_normal(self, loc, index, face_normal):
        """The vertex normals interpolated at ``loc`` on triangle ``index`` (the face's if degenerate).

        On a curved surface this points through the middle of the part, where a face normal taken
        at a triangle's corner misses it by up to r sin(pi / n) for an n-sided tube of radius r.
        """
        a, b, c = (self.verts[i] for i in self.tris[index])
        area = (b - a).cross(c - a)
        denom = area.length_squared
        if denom == 0.0:
            return face_normal
        wa = (b - loc).cross(c - loc).dot(area) / denom
        wb = (c - loc).cross(a - loc).dot(area) / denom
        normals = self.vertex_normals()
        i, j, k = self.tris[index]
        n = normals[i] * wa + normals[j] * wb + normals[k] * (1.0 - wa - wb)
        return n.normalized() if n.length > 0.0 else face_normal

    def middle(self, p):
        """Halfway between the surface point nearest ``p`` and the wall behind it along the normal."""
        loc, face_normal, index, _dist = self.bvh.find_nearest(Vector(p))
        if loc is None:
            return tuple(p)
        normal = self.smooth_normal(loc, index, face_normal)
        eps = 1e-6 * self.scale
        for direction in (-normal, normal):
            hit = self.bvh.ray_cast(loc + direction * eps, direction)[0]
            if hit is not None:
                return tuple((loc + hit) * 0.5)
        return tuple(loc)


def _has_view(ref):
    return ref.has_view and Vector(ref.view).length > 0


def _sketch(points, ref, surface):
    """The engine's sketch dict for world-space stroke points (``surface``: a _Surface, needed only
    for placed strokes without a view direction; None for a point cloud)."""
    flat_in = [c for p in points for c in p]
    if ref.placement == "AS_IS":
        return {"points": array.array("d", flat_in), "mode": "as-is"}
    if _has_view(ref):
        return {"points": array.array("d", flat_in),
                "mode": "inside" if ref.placement == "INSIDE" else "surface",
                "view": tuple(ref.view)}
    if surface is not None:
        if ref.placement == "INSIDE":
            points = [surface.middle(p) for p in points]
        else:
            points = [tuple(surface.nearest(p) or p) for p in points]
    return {"points": array.array("d", [c for p in points for c in p]), "mode": "as-is"}


# ------------------------------------------------------------------------------------------------
# Binding
# ------------------------------------------------------------------------------------------------


class BindInputs:
    """Everything ``engine.bind`` needs, read from Blender at the rest frame."""

    def __init__(self):
        self.target = None            # engine.Mesh, world space
        self.target_name = ""
        self.target_matrix = None     # world matrix at the rest frame
        self.sources = []             # engine.Mesh per distinct source, world space
        self.source_names = []
        self.pairs = []
        self.options = {}
        self.signature = {}


class Bound:
    """A cached binding and what it was made from."""

    def __init__(self, inputs, binding):
        self.signature = inputs.signature
        self.binding = binding
        self.target_name = inputs.target_name
        self.target_matrix = inputs.target_matrix
        self.source_names = inputs.source_names
        self.info = binding.info()
        self.pair_infos = [binding.pair_info(k) for k in range(binding.pair_count)]


_BOUND = {}  # scene name -> Bound


def _scene_key(scene):
    return scene.name


def cached(scene):
    return _BOUND.get(_scene_key(scene))


def forget(scene=None):
    """Drops the cached binding of ``scene`` (all scenes when None)."""
    if scene is None:
        _BOUND.clear()
    else:
        _BOUND.pop(_scene_key(scene), None)


def stale_reason(scene):
    """None when the cached binding matches the current inputs, else a sentence saying why not."""
    bound = cached(scene)
    if bound is None:
        return "Not bound yet."
    try:
        reason = _first_difference(bound.signature, cheap_signature(scene), settings_of(scene))
    except Exception as e:  # drawing must never fail
        return "Cannot check the inputs: %s" % e
    return None if reason is None else "Stale: " + reason[0].upper() + reason[1:] + "."


class FrameRestore:
    """Context manager that puts the scene back on its frame."""

    def __init__(self, scene, always=False):
        self.scene = scene
        self.frame = scene.frame_current
        self.subframe = scene.frame_subframe
        self.always = always

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.always or (self.scene.frame_current, self.scene.frame_subframe) != (self.frame, self.subframe):
            self.scene.frame_set(self.frame, subframe=self.subframe)
        return False


def prepare_bind(scene):
    """Validates the settings and reads the engine's inputs at the rest frame (frame restored)."""
    settings = settings_of(scene)
    target = _check_target(settings)
    _check_pairs(settings)
    inputs = BindInputs()
    inputs.signature = cheap_signature(scene)
    with FrameRestore(scene, always=True):
        scene.frame_set(settings.rest_frame)  # also when already there: re-evaluates animated values
        depsgraph = _depsgraph()
        me = target.data
        inputs.target_name = target.name
        inputs.target_matrix = target.matrix_world.copy()
        target_positions = transform_flat(_co(me.vertices, len(me.vertices)), inputs.target_matrix)
        target_tris = _triangles(me)
        inputs.target = engine.Mesh(target_positions, target_tris if len(target_tris) else None)
        objects, index = _source_objects(settings)
        for ob in objects:
            positions, tris = evaluated_world(ob, depsgraph, with_triangles=True)
            if len(positions) == 0:
                raise BridgeError("The source '%s' has no vertices at the rest frame %d."
                                  % (ob.name, settings.rest_frame))
            if len(tris) == 0:
                raise BridgeError("The source '%s' has no faces; a source must be a mesh with faces."
                                  % ob.name)
            inputs.sources.append(engine.Mesh(positions, tris))
            inputs.source_names.append(ob.name)
            inputs.signature["source rest " + ob.name] = _digest(positions)
        surfaces = {}

        def surface_of(key, mesh):
            if mesh.triangles is None:
                return None
            if key not in surfaces:
                surfaces[key] = _Surface(mesh.positions, mesh.triangles)
            return surfaces[key]

        for k, pair in enumerate(settings.pairs):
            d = _pair_settings(pair)
            d["source"] = index[k]
            src_mesh = inputs.sources[index[k]]
            for which, mesh, key in (("source", src_mesh, index[k]), ("target", inputs.target, "target")):
                points = read_stroke(scene, pair, which)
                ref = getattr(pair, which + "_stroke")
                placed = ref.placement != "AS_IS" and not _has_view(ref)
                d[which + "_sketch"] = _sketch(points, ref, surface_of(key, mesh) if placed else None)
            inputs.pairs.append(d)
        inputs.options = _options(settings)
    return inputs


def _engine_error(e):
    if isinstance(e, engine.EngineError) and e.status == "cancelled":
        return Cancelled()
    message = str(e)
    if message and not message.endswith("."):
        message += "."
    return BridgeError(message[:1].upper() + message[1:])


def bind_now(inputs, progress=None):
    """Runs the engine's bind on prepared inputs; returns a Bound (not yet cached)."""
    try:
        binding = engine.bind(inputs.target, inputs.sources, inputs.pairs, inputs.options, progress)
    except engine.EngineError as e:
        raise _engine_error(e) from None
    return Bound(inputs, binding)


def store(scene, bound):
    _BOUND[_scene_key(scene)] = bound


def ensure_bound(scene, force=False):
    """The scene's binding, recomputed only when an input changed (or ``force``).

    Returns (Bound, recomputed).
    """
    inputs = prepare_bind(scene)
    bound = cached(scene)
    if not force and bound is not None and bound.signature == inputs.signature:
        return bound, False
    bound = bind_now(inputs)
    store(scene, bound)
    return bound, True


class ThreadedBind:
    """Runs ``engine.bind`` in a worker thread (the core releases the GIL), cancellable."""

    def __init__(self, inputs):
        self.inputs = inputs
        self.stage = "bind"
        self.fraction = 0.0
        self.cancelled = False
        self.result = None
        self.error = None
        self.thread = threading.Thread(target=self._run, name="sketch_transfer bind", daemon=True)

    def _progress(self, stage, fraction):
        self.stage, self.fraction = stage, fraction
        return not self.cancelled

    def _run(self):
        try:
            self.result = bind_now(self.inputs, self._progress)
        except BaseException as e:  # handed to the main thread
            self.error = e

    def start(self):
        self.thread.start()

    def done(self):
        return not self.thread.is_alive()


def _bind_steps(scene, inputs, threaded, owner, fraction_scale=1.0):
    """Generator: binds ``inputs`` (in a worker thread when ``threaded``), stores and returns Bound."""
    if threaded:
        job = owner._bind_job = ThreadedBind(inputs)
        job.start()
        while not job.done():
            yield fraction_scale * job.fraction, "Binding (%s)" % job.stage
            time.sleep(0.01)
        owner._bind_job = None
        if job.error is not None:
            raise job.error
        bound = job.result
    else:
        bound = bind_now(inputs)
    if owner.cancelled:
        raise Cancelled()
    store(scene, bound)
    return bound


class BindJob:
    """Binds the scene's settings unless the cached binding is up to date (same driving as BakeJob)."""

    def __init__(self, scene, force=False, threaded=False):
        self.scene = scene
        self.force = force
        self.threaded = threaded
        self.cancelled = False
        self.summary = None
        self._bind_job = None

    def cancel(self):
        self.cancelled = True
        if self._bind_job is not None:
            self._bind_job.cancelled = True

    def run(self):
        for _ in self.steps():
            pass
        return self.summary

    def steps(self):
        yield 0.0, "Reading the inputs"
        inputs = prepare_bind(self.scene)
        bound = cached(self.scene)
        if not self.force and bound is not None and bound.signature == inputs.signature:
            self.summary = {"rebound": False, "bound": bound}
            return
        bound = yield from _bind_steps(self.scene, inputs, self.threaded, self)
        self.summary = {"rebound": True, "bound": bound}


# ------------------------------------------------------------------------------------------------
# Frames to produce
# ------------------------------------------------------------------------------------------------


def frame_range(scene):
    settings = settings_of(scene)
    if settings.use_scene_range:
        return scene.frame_start, scene.frame_end
    return settings.frame_start, settings.frame_end


def output_plan(start, end, step, inbetweens):
    """Key frames and output times.

    Key frames: start, start + step, ... and ``end`` itself. Output times: a uniform grid from
    ``start`` with spacing step / (inbetweens + 1), up to ``end``. Each output time is either a key
    frame or an in-between at parameter t between its two neighbouring key frames.
    Returns (keys, outputs) with outputs a list of (time, key_index) or (time, (a, b, t)).
    """
    if end < start:
        raise BridgeError("The frame range ends (%d) before it starts (%d)." % (end, start))
    keys = list(range(start, end + 1, step))
    if keys[-1] != end:
        keys.append(end)
    spacing = step / (inbetweens + 1)
    count = int(math.floor((end - start) / spacing + 1e-9)) + 1
    outputs = []
    for j in range(count):
        time_ = start + j * spacing
        g = bisect.bisect_right(keys, time_ + 1e-9) - 1
        if abs(time_ - keys[g]) < 1e-9:
            outputs.append((float(keys[g]), g))
        else:
            a, b = keys[g], keys[g + 1]
            outputs.append((time_, (g, g + 1, (time_ - a) / (b - a))))
    return keys, outputs, spacing


# ------------------------------------------------------------------------------------------------
# The bake job: compute everything, then write in one go
# ------------------------------------------------------------------------------------------------


def _source_frame(bound, depsgraph, objects, frame):
    out = []
    for s, ob in enumerate(objects):
        positions, _ = evaluated_world(ob, depsgraph)
        expected = bound.binding.source_vertex_counts[s]
        if len(positions) != 3 * expected:
            raise BridgeError("The source '%s' has %d vertices at frame %d but %d at the rest frame; "
                              "a source must keep its vertex count." % (ob.name, len(positions) // 3, frame,
                                                                         expected))
        out.append(positions)
    return out


class BakeJob:
    """Binds (if needed), evaluates every output frame, then writes the bake.

    Drive it with :meth:`steps` (a generator of (fraction, text)) from a modal operator, or call
    :meth:`run`. :meth:`cancel` stops it before anything is written.
    """

    def __init__(self, scene, mode=None, cache_path=None, threaded=False):
        self.scene = scene
        self.settings = settings_of(scene)
        self.mode = mode or self.settings.bake_mode
        self.cache_path = cache_path
        self.threaded = threaded
        self.cancelled = False
        self.summary = None
        self._bind_job = None

    def cancel(self):
        self.cancelled = True
        if self._bind_job is not None:
            self._bind_job.cancelled = True

    def _check_cancel(self):
        if self.cancelled:
            raise Cancelled()

    def run(self):
        for _ in self.steps():
            pass
        return self.summary

    def steps(self):
        scene, settings = self.scene, self.settings
        target = _check_target(settings)
        check_bake_mode(target, self.mode)
        if self.mode == "CACHE":
            self.cache_path = resolve_cache_path(scene, target, self.cache_path)
        start, end = frame_range(scene)
        keys, outputs, spacing = output_plan(start, end, settings.key_step, settings.inbetweens)
        preview_stop(scene)
        with FrameRestore(scene):
            yield 0.0, "Reading the inputs"
            inputs = prepare_bind(scene)
            bound = cached(scene)
            recomputed = False
            if bound is None or bound.signature != inputs.signature:
                recomputed = True
                bound = yield from _bind_steps(scene, inputs, self.threaded, self, 0.3)
            self._check_cancel()
            objects = [bpy.data.objects[name] for name in bound.source_names]
            key_results = []
            for i, frame in enumerate(keys):
                yield 0.3 + 0.5 * i / len(keys), "Key frame %d (%d of %d)" % (frame, i + 1, len(keys))
                self._check_cancel()
                scene.frame_set(frame)
                sources = _source_frame(bound, _depsgraph(), objects, frame)
                try:
                    key_results.append(bound.binding.frame(sources))
                except engine.EngineError as e:
                    raise _engine_error(e) from None
            inverse = bound.target_matrix.inverted()
            results = []
            for j, (time_, what) in enumerate(outputs):
                if j % 8 == 0:
                    yield 0.8 + 0.15 * j / len(outputs), "Frame %g (%d of %d)" % (time_, j + 1, len(outputs))
                    self._check_cancel()
                if isinstance(what, int):
                    world = key_results[what]
                else:
                    a, b, t = what
                    try:
                        world = bound.binding.inbetween(key_results[a], key_results[b], t)
                    except engine.EngineError as e:
                        raise _engine_error(e) from None
                results.append(transform_flat(world, inverse, "f"))
            self._check_cancel()
        yield 0.95, "Writing the bake"
        self._check_cancel()
        times = [t for t, _ in outputs]
        # The last step: no yield after writing, so a cancel can never come after the bake is written.
        write_bake(target, self.mode, times, results, spacing, self.cache_path)
        self.summary = {"frames": len(results), "keys": len(keys), "mode": self.mode,
                        "rebound": recomputed, "times": times}


# ------------------------------------------------------------------------------------------------
# Writing and clearing the bake
# ------------------------------------------------------------------------------------------------


def bake_record(ob):
    rec = ob.get(BAKE_RECORD)
    return rec.to_dict() if rec is not None else None


def _own_key_names(ob):
    names = set()
    rec = bake_record(ob)
    if rec:
        names.update(rec.get("keys", []))
        if rec.get("basis"):
            names.add(rec["basis"])
    prev = ob.get(PREVIEW_RECORD)
    if prev is not None:
        names.add(PREVIEW_KEY)
        if prev.get("basis"):
            names.add(prev["basis"])
    return names


def user_shape_keys(ob):
    """Names of the target's shape keys that the add-on did not make."""
    key = ob.data.shape_keys
    if key is None:
        return []
    own = _own_key_names(ob)
    return [kb.name for kb in key.key_blocks if kb.name not in own]


def check_bake_mode(ob, mode):
    key = ob.data.shape_keys
    if mode == "ABSOLUTE":
        user = user_shape_keys(ob)
        if user:
            named = [n for n in user if n != key.reference_key.name] or user
            raise BridgeError("Absolute shape keys need a target without shape keys of its own ('%s' has "
                              "'%s'); store the bake as relative shape keys or as a point cache."
                              % (ob.name, named[0]))
    elif mode == "RELATIVE":
        if key is not None and not key.use_relative and user_shape_keys(ob):
            raise BridgeError("The target '%s' uses absolute shape keys of its own; store the bake as a "
                              "point cache instead." % ob.name)
    elif mode != "CACHE":
        raise BridgeError("Unknown bake mode '%s'." % mode)


def resolve_cache_path(scene, ob, path=None):
    path = path or settings_of(scene).cache_path
    if not path:
        path = "//%s.pc2" % bpy.path.clean_name(ob.name)
    if path.startswith("//") and not bpy.data.filepath:
        raise BridgeError("Save the .blend file first, or give an absolute cache file path.")
    return path


def _remove_key(ob, name):
    key = ob.data.shape_keys
    if key is not None:
        kb = key.key_blocks.get(name)
        if kb is not None:
            ob.shape_key_remove(kb)


def _remove_basis_if_alone(ob, name):
    key = ob.data.shape_keys
    if key is not None and len(key.key_blocks) == 1 and key.key_blocks[0].name == name:
        ob.shape_key_remove(key.key_blocks[0])


def clear_bake(ob):
    """Removes what the last bake wrote on ``ob`` (nothing else). Returns True if there was a bake."""
    rec = bake_record(ob)
    if rec is None:
        return False
    key = ob.data.shape_keys
    action = bpy.data.actions.get(rec.get("action", "")) if rec.get("action") else None
    if action is not None and key is not None:
        wanted = set(rec.get("fcurves", []))
        curves = list(gpencil.fcurves_of(key, action))
        if rec.get("action_created") and all(fc.data_path in wanted for fc in curves):
            bpy.data.actions.remove(action)
        else:  # the user's action, or ours with curves the user added since: keep theirs
            for fc in [fc for fc in curves if fc.data_path in wanted]:
                gpencil.remove_fcurve(key, action, fc)
    elif action is not None and rec.get("action_created"):
        bpy.data.actions.remove(action)
    if key is not None and rec.get("anim_created") and key.animation_data is not None \
            and key.animation_data.action is None:
        key.animation_data_clear()
    active = ob.active_shape_key_index
    for name in rec.get("keys", []):
        _remove_key(ob, name)
    if rec.get("basis"):
        _remove_basis_if_alone(ob, rec["basis"])
    mod = ob.modifiers.get(rec.get("modifier", "")) if rec.get("modifier") else None
    if mod is not None:
        ob.modifiers.remove(mod)
    if ob.data.shape_keys is not None:
        ob.active_shape_key_index = min(active, len(ob.data.shape_keys.key_blocks) - 1)
    del ob[BAKE_RECORD]
    return True


def _linear(fc):
    for kp in fc.keyframe_points:
        kp.interpolation = "LINEAR"
    fc.update()


def _set_keyframes(fc, points):
    fc.keyframe_points.add(len(points))
    fc.keyframe_points.foreach_set("co", [c for p in points for c in p])
    _linear(fc)


def _ensure_action(key, name):
    """The Key's action (the user's if it has one), whether we created it, and whether the
    animation data is new."""
    ad = key.animation_data
    anim_created = ad is None
    if ad is not None and ad.action is not None:
        return ad.action, False, anim_created
    action = bpy.data.actions.new(name)
    gpencil.assign_action(key, action)
    return action, True, anim_created


def write_bake(ob, mode, times, frames, spacing, cache_path=None):
    """Replaces the previous bake on ``ob`` with ``frames`` (target-local array('f') per time)."""
    clear_bake(ob)
    n = len(ob.data.vertices)
    for f in frames:
        if len(f) != 3 * n:
            raise BridgeError("The result has %d vertices but the target '%s' has %d." % (len(f) // 3, ob.name, n))
    rec = {"mode": mode, "keys": [], "basis": "", "action": "", "action_created": False, "anim_created": False,
           "fcurves": [], "modifier": "", "cache": "", "times": list(times)}
    if mode == "CACHE":
        path = cache_path
        write_pc2(bpy.path.abspath(path), frames, times[0], spacing)
        mod = ob.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
        mod.cache_format = "PC2"
        mod.filepath = path
        mod.time_mode = "FRAME"
        mod.play_mode = "SCENE"
        mod.interpolation = "LINEAR"
        mod.forward_axis = "POS_Y"
        mod.up_axis = "POS_Z"
        # The modifier reads sample (frame_scale * frame - frame_start).
        mod.frame_scale = 1.0 / spacing
        mod.frame_start = times[0] / spacing
        gpencil.move_modifier_first(ob, mod)
        rec["modifier"] = mod.name
        rec["cache"] = path
        ob[BAKE_RECORD] = rec
        return rec
    active = ob.active_shape_key_index
    key = ob.data.shape_keys
    if key is None:
        basis = ob.shape_key_add(name="Basis", from_mix=False)
        rec["basis"] = basis.name
        key = ob.data.shape_keys
    if mode == "ABSOLUTE":
        key.use_relative = False
    names = []
    for i, f in enumerate(frames):
        kb = ob.shape_key_add(name="%s%04d" % (KEY_PREFIX, i), from_mix=False)
        kb.data.foreach_set("co", f)
        kb.value = 0.0
        kb.interpolation = "KEY_LINEAR"
        names.append(kb.name)
    rec["keys"] = names
    action, created, anim_created = _ensure_action(key, "%sbake %s" % (KEY_PREFIX, ob.name))
    rec["action"], rec["action_created"], rec["anim_created"] = action.name, created, anim_created
    if mode == "ABSOLUTE":
        fc = gpencil.new_fcurve(key, action, "eval_time")
        _set_keyframes(fc, [(t, key.key_blocks[name].frame) for t, name in zip(times, names)])
        rec["fcurves"] = ["eval_time"]
    else:
        for i, name in enumerate(names):
            path = 'key_blocks["%s"].value' % name
            points = [(times[i], 1.0)]
            if i > 0:
                points.insert(0, (times[i - 1], 0.0))
            if i + 1 < len(names):
                points.append((times[i + 1], 0.0))
            _set_keyframes(gpencil.new_fcurve(key, action, path), points)
            rec["fcurves"].append(path)
    ob.active_shape_key_index = active
    ob[BAKE_RECORD] = rec
    ob.data.update()
    return rec


def write_pc2(path, frames, start, spacing):
    """Writes a PC2 point cache: header, then float32 xyz per point per sample."""
    directory = os.path.dirname(path)
    if directory:
        os.makedirs(directory, exist_ok=True)
    n = len(frames[0]) // 3
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        fh.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, n, float(start), float(spacing), len(frames)))
        for f in frames:
            data = f if f.typecode == "f" else array.array("f", f)
            if struct.pack("=i", 1) != struct.pack("<i", 1):
                data = array.array("f", data)
                data.byteswap()
            fh.write(data.tobytes())
    os.replace(tmp, path)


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


# ------------------------------------------------------------------------------------------------
# OBJ sequence export
# ------------------------------------------------------------------------------------------------


def export_obj_sequence(scene, ob, directory, start=None, end=None):
    """Writes the evaluated ``ob`` at each integer frame as ``<name>_<frame>.obj`` (world space,
    Blender's axes: Z up). Returns the list of file paths written."""
    if start is None or end is None:
        start, end = frame_range(scene)
    directory = bpy.path.abspath(directory)
    stem = bpy.path.clean_name(ob.name)
    paths = []
    with FrameRestore(scene):
        for frame in range(start, end + 1):
            scene.frame_set(frame)
            ob_eval = ob.evaluated_get(_depsgraph())
            mesh = ob_eval.to_mesh()
            try:
                positions = transform_flat(_co(mesh.vertices, len(mesh.vertices)), ob_eval.matrix_world)
                sizes = array.array("i", [0]) * len(mesh.polygons)
                mesh.polygons.foreach_get("loop_total", sizes)
                indices = array.array("i", [0]) * len(mesh.loops)
                mesh.loops.foreach_get("vertex_index", indices)
            finally:
                ob_eval.to_mesh_clear()
            path = os.path.join(directory, "%s_%04d.obj" % (stem, frame))
            objio.write_obj(path, positions, objio.ObjMesh(positions, None, sizes, indices),
                            comment="Sketch Transfer: %s at frame %d (Blender world space, Z up)" % (ob.name, frame))
            paths.append(path)
    return paths


def export_fbx(scene, ob, filepath):
    """Exports ``ob`` with its baked shape keys and their animation with Blender's FBX exporter.

    The exporter writes shape-key animation only in its scene-wide animation stack, which it makes
    only when "All Actions" and "NLA Strips" are off (the bake's action lives on the shape-key
    datablock, not on the object).
    """
    try:
        with bpy.context.temp_override(selected_objects=[ob], active_object=ob, object=ob):
            result = bpy.ops.export_scene.fbx(filepath=bpy.path.abspath(filepath), use_selection=True,
                                              object_types={"MESH"}, bake_anim=True,
                                              bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                                              bake_anim_force_startend_keying=True,
                                              bake_anim_simplify_factor=0.0,
                                              add_leaf_bones=False)
    except RuntimeError as e:
        lines = [line.strip() for line in str(e).splitlines() if line.strip()]
        detail = next((line for line in reversed(lines) if "Error" in line and "Location" not in line),
                      lines[-1] if lines else "unknown error")
        raise BridgeError("The FBX exporter failed: %s." % detail.rstrip(".")) from None
    if "FINISHED" not in result:
        raise BridgeError("The FBX exporter failed to write '%s'." % filepath)
    return filepath


# ------------------------------------------------------------------------------------------------
# Live preview: a temporary shape key rewritten after every frame change
# ------------------------------------------------------------------------------------------------

_PREVIEW = {}  # scene name -> {"target": name, "error": str or None}


def preview_active(scene):
    return _scene_key(scene) in _PREVIEW


def preview_error(scene):
    state = _PREVIEW.get(_scene_key(scene))
    return state and state.get("error")


def _preview_key(ob, create):
    key = ob.data.shape_keys
    kb = key.key_blocks.get(PREVIEW_KEY) if key is not None else None
    if kb is None and create:
        rec = {"basis": "", "muted": []}
        if key is None:
            rec["basis"] = ob.shape_key_add(name="Basis", from_mix=False).name
        active = ob.active_shape_key_index
        kb = ob.shape_key_add(name=PREVIEW_KEY, from_mix=False)
        ob.active_shape_key_index = active
        bake = bake_record(ob)
        if bake:  # baked keys would add to the preview: silence them while it runs
            for name in bake.get("keys", []):
                other = ob.data.shape_keys.key_blocks.get(name)
                if other is not None and not other.mute:
                    other.mute = True
                    rec["muted"].append(name)
        ob[PREVIEW_RECORD] = rec
    return kb


def _remove_preview_key(ob):
    rec = ob.get(PREVIEW_RECORD)
    rec = rec.to_dict() if rec is not None else {"basis": "", "muted": []}
    key = ob.data.shape_keys
    if key is not None:
        for name in rec.get("muted", []):
            kb = key.key_blocks.get(name)
            if kb is not None:
                kb.mute = False
    _remove_key(ob, PREVIEW_KEY)
    if rec.get("basis"):
        _remove_basis_if_alone(ob, rec["basis"])
    if PREVIEW_RECORD in ob:
        del ob[PREVIEW_RECORD]


def _preview_write(scene, depsgraph=None):
    state = _PREVIEW.get(_scene_key(scene))
    if state is None or state.get("error"):
        return
    try:
        bound = cached(scene)
        ob = bpy.data.objects.get(state["target"])
        if bound is None or ob is None:
            raise BridgeError("The binding or the target is gone; turn the preview off and on again.")
        depsgraph = depsgraph or _depsgraph()
        objects = [bpy.data.objects[name] for name in bound.source_names]
        sources = _source_frame(bound, depsgraph, objects, scene.frame_current)
        world = bound.binding.frame(sources)
        local = transform_flat(world, bound.target_matrix.inverted(), "f")
        kb = _preview_key(ob, create=True)
        kb.data.foreach_set("co", local)
        kb.value = 1.0
        ob.data.update()
    except Exception as e:
        state["error"] = str(e) or type(e).__name__


def _on_frame_change(scene, depsgraph=None):
    if preview_active(scene):
        _preview_write(scene, depsgraph)


def preview_start(scene):
    """Binds if needed and shows the result live on the target (a temporary shape key)."""
    settings = settings_of(scene)
    ob = _check_target(settings)
    ensure_bound(scene)
    _PREVIEW[_scene_key(scene)] = {"target": ob.name, "error": None}
    if _on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(_on_frame_change)
    _preview_write(scene)
    error = preview_error(scene)
    if error:
        preview_stop(scene)
        raise BridgeError(error)


def preview_stop(scene):
    """Turns the preview off and removes its shape key; the target is as before the preview."""
    state = _PREVIEW.pop(_scene_key(scene), None)
    if not _PREVIEW and _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)
    if state is None:
        return False
    ob = bpy.data.objects.get(state["target"])
    if ob is not None and ob.type == "MESH":
        _remove_preview_key(ob)
    return True


def preview_stop_all():
    for name in list(_PREVIEW):
        scene = bpy.data.scenes.get(name)
        if scene is not None:
            preview_stop(scene)
        else:
            _PREVIEW.pop(name, None)
    if _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)


@bpy.app.handlers.persistent
def _on_save_pre(*_args):
    # The preview key never goes into a saved file.
    for name in _PREVIEW:
        ob = bpy.data.objects.get(_PREVIEW[name]["target"])
        if ob is not None and ob.type == "MESH":
            _remove_preview_key(ob)


@bpy.app.handlers.persistent
def _on_save_post(*_args):
    for name in list(_PREVIEW):
        scene = bpy.data.scenes.get(name)
        if scene is not None:
            _preview_write(scene)


@bpy.app.handlers.persistent
def _on_load_pre(*_args):
    _PREVIEW.clear()
    _BOUND.clear()
    if _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)


_FILE_HANDLERS = (("save_pre", _on_save_pre), ("save_post", _on_save_post), ("load_pre", _on_load_pre))


def register_handlers():
    for attr, fn in _FILE_HANDLERS:
        handlers = getattr(bpy.app.handlers, attr)
        if fn not in handlers:
            handlers.append(fn)


def unregister_handlers():
    preview_stop_all()
    for attr, fn in _FILE_HANDLERS:
        handlers = getattr(bpy.app.handlers, attr)
        if fn in handlers:
            handlers.remove(fn)
