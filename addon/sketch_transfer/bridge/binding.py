# SPDX-License-Identifier: GPL-3.0-or-later
"""Binding: the engine's inputs read at the rest frame, the per-scene cache of bindings, and the
bind run in a worker thread (the core releases the GIL) so that the UI stays live and Esc cancels.
"""

import array
import threading
import time

from .. import engine, targets
from . import diagnostics
from .errors import BridgeError, Cancelled, _engine_error
from .frames import FrameRestore, frame_range
from .inputs import (_check_pairs, _check_target, _first_difference, _options, _pair_settings, _source_objects,
                     cheap_signature, read_stroke, settings_of, used_pairs)
from .meshdata import _co, _depsgraph, _digest, _triangles, evaluated_world, transform_flat
from .placement import _has_view, _sketch, _Surface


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
        self.stroke_notes = []        # per pair: {'source'/'target': {"points", "dropped", "placement", "mesh"}}


class Bound:
    """A cached binding and what it was made from."""

    def __init__(self, inputs, binding):
        self.signature = inputs.signature
        self.binding = binding
        self.target_name = inputs.target_name
        self.target_matrix = inputs.target_matrix
        self.source_names = inputs.source_names
        # world rest positions, for the viewport overlay (overlay.py)
        self.target_positions = inputs.target.positions
        self.source_positions = [m.positions for m in inputs.sources]
        self.source_triangles = [m.triangles for m in inputs.sources]  # the overlay's ghost
        self.info = binding.info()
        self.pair_infos = [binding.pair_info(k) for k in range(binding.pair_count)]
        # The panel's per-pair diagnostics, made here once (never on a redraw).
        self.diagnostics = [diagnostics.pair_diagnostics(binding, k, p["name"], notes)
                            for k, (p, notes) in enumerate(zip(inputs.pairs, inputs.stroke_notes))]
        self.warnings = diagnostics.bind_warnings(self.info)


_BOUND = {}  # (scene name, target uid) -> Bound


def _scene_key(scene):
    """The active target's key (targets.key): every target of a scene has its own binding."""
    return targets.key(scene)


def cached(scene):
    """The active target's cached Bound, or None. A binding that a rebind consumed but whose result
    never arrived (its job was abandoned after it finished) counts as none."""
    return _live(_BOUND.get(_scene_key(scene)))


def _live(bound):
    return bound if bound is not None and not bound.binding.closed else None


def forget(scene=None):
    """Drops the cached binding of ``scene``'s active target (of every target of every scene when None)."""
    _STALE.clear()
    if scene is None:
        _BOUND.clear()
    else:
        _BOUND.pop(_scene_key(scene), None)


# The panel's stale check, kept between redraws: reading every vertex and stroke on each redraw
# costs milliseconds on a large target. Dropped on every depsgraph update (handlers.py), bind and
# forget, so what the panel shows is never older than the last change.
_STALE = {}  # target key (or ("bake", key)) -> (settings key, answer)


def _settings_key(scene):
    """A cheap digest of the panel's own settings (no vertex, no stroke point): a change of a
    property does not always reach the depsgraph handler (in `blender -b` it may not)."""
    settings = settings_of(scene)
    refs = [(p.name, p.mute, p.solo, tuple((r.kind, r.layer, r.placement, r.has_view, tuple(r.view),
                                            r.object.name if r.object else "")
                                           for r in (p.source_stroke, p.target_stroke)))
            for p in settings.pairs]
    return _digest(sorted(_options(settings).items()), [sorted(_pair_settings(p).items()) for p in settings.pairs],
                   refs, settings.target.name if settings.target else "", settings.rest_frame,
                   tuple(frame_range(scene)), settings.key_step, settings.inbetweens)


def _kept(key, scene, compute):
    try:
        skey = _settings_key(scene)
    except Exception:  # drawing must never fail: check every time
        skey = None
    entry = _STALE.get(key)
    if entry is None or skey is None or entry[0] != skey:
        entry = (skey, compute())
        _STALE[key] = entry
    return entry[1]


def stale_reason_for_drawing(scene):
    """:func:`stale_reason`, computed again only after a depsgraph update or a settings change."""
    return _kept(_scene_key(scene), scene, lambda: stale_reason(scene))


def stale_bake_for_drawing(scene, rec):
    """bake_state.stale_bake_reason, kept like :func:`stale_reason_for_drawing`."""
    from .bake_state import stale_bake_reason

    def compute():
        try:
            return stale_bake_reason(scene, rec)
        except Exception as e:  # drawing must never fail
            return "Cannot check the bake: %s" % e

    return _kept(("bake", _scene_key(scene)), scene, compute)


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


# The dropped-point counts of strokes drawn with a view (diagnostics.dropped_points), by a digest of
# the mesh, the stroke's points, view and placement. prepare_bind runs on every bind and every
# staleness check, and the count needs the mesh's BVH (0.1-0.2 s for the camel and the horse, a
# third of a rebind's CPU in bench/blender_bake.py --rebind): kept, a mesh's BVH is built only for a
# stroke that changed. Cleared when it holds _DROPPED_MAX counts.
_DROPPED = {}
_DROPPED_MAX = 512


def _dropped(points, ref, mesh_digest, surface_of):
    flat = array.array("d", [c for p in points for c in p])
    key = (mesh_digest(), _digest(flat, tuple(ref.view), ref.placement))
    count = _DROPPED.get(key)
    if count is None:
        count = diagnostics.dropped_points(points, ref.view, 2 if ref.placement == "INSIDE" else 1, surface_of())
        if len(_DROPPED) >= _DROPPED_MAX:
            _DROPPED.clear()
        _DROPPED[key] = count
    return count


def prepare_bind(scene):
    """Validates the settings and reads the engine's inputs at the rest frame (frame restored)."""
    settings = settings_of(scene)
    target = _check_target(settings)
    _check_pairs(settings)
    inputs = BindInputs()
    rest_digests = {}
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
            rest_digests["source rest " + ob.name] = _digest(positions)
        surfaces = {}
        mesh_digests = {}

        def surface_of(key, mesh):
            if mesh.triangles is None:
                return None
            if key not in surfaces:
                surfaces[key] = _Surface(mesh.positions, mesh.triangles)
            return surfaces[key]

        def digest_of(key, mesh):
            if key not in mesh_digests:
                mesh_digests[key] = _digest(mesh.positions, mesh.triangles)
            return mesh_digests[key]

        for k, pair in enumerate(used_pairs(settings)):
            d = _pair_settings(pair)
            d["source"] = index[k]
            src_mesh = inputs.sources[index[k]]
            notes = {}
            for which, mesh, key, mesh_name in (("source", src_mesh, index[k], pair.source.name),
                                                ("target", inputs.target, "target", target.name)):
                points = read_stroke(scene, pair, which)
                ref = getattr(pair, which + "_stroke")
                placed = ref.placement != "AS_IS" and not _has_view(ref)
                sketch = _sketch(points, ref, surface_of(key, mesh) if placed else None)
                d[which + "_sketch"] = sketch
                note = {"points": len(points), "dropped": 0, "placement": ref.placement, "mesh": mesh_name}
                if placed and _coincide(sketch["points"]) and not _coincide(array.array("d", [c for p in points
                                                                                             for c in p])):
                    raise BridgeError(
                        "The %d points of the %s stroke of pair '%s' all land on one point of '%s' when placed "
                        "%s: with no view direction stored, each point goes to the nearest surface point. "
                        "Draw the stroke over the part from a 3D view, or use the placement As Drawn."
                        % (len(points), which, pair.name, mesh_name,
                           "inside" if ref.placement == "INSIDE" else "on the surface"))
                if ref.placement != "AS_IS" and _has_view(ref) and mesh.triangles is not None:
                    note["dropped"] = _dropped(points, ref, lambda: digest_of(key, mesh),
                                               lambda: surface_of(key, mesh))
                notes[which] = note
            inputs.pairs.append(d)
            inputs.stroke_notes.append(notes)
        inputs.options = _options(settings)
    # The signature is read here, after the frame was set back (FrameRestore evaluates the scene),
    # not before the bind: a script's value that no depsgraph update has applied yet (a moved
    # object) or that the animation overrides (a keyed object set somewhere else) is then what the
    # bind used and what every later check reads, not what the script wrote. Read before, the
    # binding was stale right after bind() and the next preview bound again (#15).
    inputs.signature = cheap_signature(scene)
    inputs.signature.update(rest_digests)
    return inputs


def _coincide(flat):
    """True when every point of the flat xyz array is the first one (to 1e-12 of the stroke's size)."""
    if len(flat) < 6:
        return True
    return all(abs(flat[i] - flat[i % 3]) <= 1e-12 * (1.0 + abs(flat[i % 3])) for i in range(3, len(flat)))


def bind_now(inputs, progress=None, previous=None):
    """Runs the engine's bind on prepared inputs; returns a Bound (not yet cached).

    ``previous``: the target's cached Bound, rebound from (the core takes every stage whose inputs
    are unchanged, e.g. all but the one pair that changed; the result is identical to a full bind).
    On success its binding is consumed: the caller stores the new Bound in its place.
    """
    old = previous.binding if previous is not None and not previous.binding.closed else None
    try:
        binding = engine.bind(inputs.target, inputs.sources, inputs.pairs, inputs.options, progress, previous=old)
    except engine.EngineError as e:
        raise _engine_error(e, [p["name"] for p in inputs.pairs]) from None
    return Bound(inputs, binding)


def store(scene, bound):
    _STALE.clear()
    _BOUND[_scene_key(scene)] = bound


def ensure_bound(scene, force=False):
    """The scene's binding, recomputed only when an input changed (or ``force``).

    Returns (Bound, recomputed).
    """
    inputs = prepare_bind(scene)
    bound = cached(scene)
    if not force and bound is not None and bound.signature == inputs.signature:
        return bound, False
    bound = bind_now(inputs, previous=None if force else bound)
    store(scene, bound)
    return bound, True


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


class ThreadedBind:
    """Runs ``engine.bind`` in a worker thread (the core releases the GIL), cancellable."""

    def __init__(self, inputs, previous=None):
        self.inputs = inputs
        self.previous = previous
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
            self.result = bind_now(self.inputs, self._progress, self.previous)
        except BaseException as e:  # handed to the main thread
            self.error = e

    def start(self):
        self.thread.start()

    def done(self):
        return not self.thread.is_alive()


def _bind_steps(scene, inputs, threaded, owner, fraction_scale=1.0, previous=None):
    """Generator: binds ``inputs`` (in a worker thread when ``threaded``), rebinding from ``previous``
    (the target's cached Bound) when given; stores and returns the new Bound."""
    if threaded:
        job = owner._bind_job = ThreadedBind(inputs, previous)
        job.start()
        while not job.done():
            yield fraction_scale * job.fraction, "Binding (%s)" % job.stage
            time.sleep(0.01)
        owner._bind_job = None
        if job.error is not None:
            raise job.error
        bound = job.result
    else:
        bound = bind_now(inputs, previous=previous)
    if owner.cancelled and (previous is None or not previous.binding.closed):
        raise Cancelled()  # (a rebind that finished consumed the previous binding: keep its result)
    store(scene, bound)
    return bound


class BindJob:
    """Binds the scene's settings unless the cached binding is up to date (same driving as BakeJob)."""

    def __init__(self, scene, force=False, threaded=False):
        self.scene = scene
        self.uid = settings_of(scene).uid  # the target it binds, whichever the panel shows meanwhile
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
        with targets.pinned(self.scene, self.uid):
            yield 0.0, "Reading the inputs"
            inputs = prepare_bind(self.scene)
            bound = cached(self.scene)
            if not self.force and bound is not None and bound.signature == inputs.signature:
                self.summary = {"rebound": False, "bound": bound}
                return
            bound = yield from _bind_steps(self.scene, inputs, self.threaded, self,
                                           previous=None if self.force else bound)
            self.summary = {"rebound": True, "bound": bound}
