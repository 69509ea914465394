# SPDX-License-Identifier: GPL-3.0-or-later
"""Settings -> engine inputs: the checks of the target and the pairs, the strokes, the options and
each pair's numbers, and the cheap signature of all of them that tells a stale binding.
"""

import bpy
from mathutils import Euler

from .. import blender_versions, properties, targets
from .errors import BridgeError
from .meshdata import _co, _digest, _matrix_tuple


def settings_of(scene):
    """The settings of the scene's active target (targets.py: the panel's choice, or a running job's)."""
    return targets.active(scene)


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
    scene = settings.id_data
    if isinstance(scene, bpy.types.Scene):
        same = [k for k, group in enumerate(targets.slots(scene)) if group.target == ob]
        if len(same) > 1:
            raise BridgeError("'%s' is the target of %d targets of this scene (%s); a mesh can be the target "
                              "of one only: choose another mesh or remove a target."
                              % (ob.name, len(same), ", ".join("Target %d" % (k + 1) for k in same)))
    return ob


def used_pairs(settings):
    """The pairs a bind uses: the soloed ones if any pair is soloed, else all not muted."""
    solo = [p for p in settings.pairs if p.solo]
    return solo if solo else [p for p in settings.pairs if not p.mute]


def _check_pairs(settings):
    if len(settings.pairs) == 0:
        raise BridgeError("Add at least one sketch pair.")
    if not used_pairs(settings):
        raise BridgeError("All %d pairs are muted: unmute one." % len(settings.pairs))
    for pair in used_pairs(settings):
        src = pair.source
        if src is None:
            raise BridgeError("Pair '%s' has no source object: choose an animated mesh." % pair.name)
        if src.type != "MESH":
            raise BridgeError("The source of pair '%s' ('%s') is not a mesh." % (pair.name, src.name))
        if src.mode == "EDIT":
            raise BridgeError("Leave Edit Mode on the source '%s' first." % src.name)
        if src == settings.target:
            raise BridgeError("Pair '%s' uses the target '%s' as its source: the target would play the motion "
                              "on top of itself. Choose another, animated mesh as the source." % (pair.name, src.name))


def _distinct_sources(settings):
    out = []
    for pair in used_pairs(settings):
        if pair.source is not None and pair.source.type == "MESH" and pair.source not in out:
            out.append(pair.source)
    return out


def _source_objects(settings):
    """Distinct source objects in pair order, and each pair's index into them."""
    objects, index = [], []
    for pair in used_pairs(settings):
        if pair.source not in objects:
            objects.append(pair.source)
        index.append(objects.index(pair.source))
    return objects, index


def read_stroke(scene, pair, which):
    """World-space points of a pair's source or target stroke (``which``: 'source' / 'target')."""
    ref = getattr(pair, which + "_stroke")
    try:
        points = blender_versions.newest_stroke(ref.kind, ref.object, ref.layer, scene,
                                       settings_of(scene).rest_frame)
    except blender_versions.StrokeError as e:
        raise BridgeError("The %s stroke of pair '%s' cannot be read: %s" % (which, pair.name, e)) from None
    if not points:
        raise BridgeError("Pair '%s' has no %s stroke: draw one with Draw %s Stroke, or pick a layer or "
                          "curve that has one." % (pair.name, which, which.capitalize()))
    if len(points) < 2:
        raise BridgeError("The %s stroke of pair '%s' has only %d point; a stroke needs at least 2."
                          % (which, pair.name, len(points)))
    return points


# Options added to the schema after bakes existed whose default keeps the behaviour from before them:
# at that default they stay out of the options' digest, so that adding one does not call every earlier
# bind and bake stale ("The global options changed since the bake." on a file that did not change).
# An option whose default changes what a transfer gives does not belong here (a new default goes with a
# job format and a settings version: docs/architecture.md).
LATER_NEUTRAL_DEFAULTS = {"gradient_anchor": "mvc"}
_ABSENT = object()


def _options(settings):
    """Every option of the core's schema, from the settings (properties.options_from_settings)."""
    return properties.options_from_settings(settings)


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
        points = blender_versions.newest_stroke(ref.kind, ref.object, ref.layer, scene, settings_of(scene).rest_frame)
    except blender_versions.StrokeError as e:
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
    sig["options"] = _digest(sorted((k, v) for k, v in _options(settings).items()
                                    if LATER_NEUTRAL_DEFAULTS.get(k, _ABSENT) != v))
    sig["pair count"] = len(used_pairs(settings))
    for k, pair in enumerate(used_pairs(settings)):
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
        return "pairs were added, removed, muted or soloed"
    if key.startswith("source rest"):
        return "the rest pose of source '%s' changed" % key[len("source rest "):]
    if key.startswith("source "):
        return "the mesh or modifiers of source '%s' changed" % key[len("source "):]
    words = key.split(" ")
    k = int(words[1])
    pairs = used_pairs(settings)
    name = pairs[k].name if k < len(pairs) else str(k)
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
