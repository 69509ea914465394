# SPDX-License-Identifier: GPL-3.0-or-later
"""Scripting API: everything the panel does, without operators.

    import bpy
    from sketch_transfer import api
    pair = api.add_pair(bpy.data.objects["Horse"])
    api.set_target(bpy.data.objects["Camel"])
    api.set_stroke(pair, "source", horse_points)            # world-space (x, y, z) points
    api.set_stroke(pair, "target", camel_points, placement="INSIDE")
    api.bake()                                               # binds first when needed
    api.clear()

Every function works on ``bpy.context.scene`` unless given ``scene`` (which must then be the
context's scene: frames are evaluated through the context's depsgraph). Failures raise
:class:`Error` with one sentence; a cancelled job raises :class:`Cancelled`.
"""

import bpy

from . import blender_versions, bridge, operators
from . import targets as _targets

Error = bridge.BridgeError
Cancelled = bridge.Cancelled


def _scene(scene):
    if scene is None:
        return bpy.context.scene
    if scene != bpy.context.scene:
        raise Error("Scene '%s' is not the active scene; make it active first (window.scene)." % scene.name)
    return scene


def settings(scene=None):
    """The Sketch Transfer settings of the scene's active target (``scene.sketch_transfer`` itself
    for the first target; see :func:`add_target`)."""
    return bridge.settings_of(_scene(scene))


def targets(scene=None):
    """The target mesh of each target of the scene, the first one first (None where none is chosen)."""
    return [group.target for group in _targets.slots(_scene(scene))]


def add_target(ob=None, scene=None):
    """Adds a target (mesh ``ob``) to the scene with its own pairs, options and bake, and makes it
    the active one: every function here then works on it. Returns its settings."""
    if ob is not None and ob.type != "MESH":
        raise Error("The target must be a mesh object.")
    return _targets.add(_scene(scene), ob)


def use_target(target, scene=None):
    """Makes a target the active one: ``target`` is its mesh, the mesh's name, or its index in :func:`targets`."""
    sc = _scene(scene)
    try:
        _targets.select(sc, target)
    except (IndexError, KeyError) as e:
        raise Error(str(e).strip("'\"") + ".") from None
    return settings(sc)


def remove_target(target=None, scene=None):
    """Removes a target (default: the active one) with its pairs; its bake stays on its mesh."""
    sc = _scene(scene)
    try:
        index = _targets.active_index(sc) if target is None else _targets.index_of(sc, target)
        operators.remove_target(sc, index)
    except (IndexError, KeyError, ValueError) as e:
        raise Error(str(e).strip("'\"") + ".") from None


def set_target(ob, scene=None):
    if ob is None or ob.type != "MESH":
        raise Error("The target must be a mesh object.")
    settings(scene).target = ob


def add_pair(source, name=None, scene=None):
    """Appends a sketch pair driven by mesh ``source``; returns it (it becomes the active pair)."""
    if source is None or source.type != "MESH":
        raise Error("A pair's source must be a mesh object.")
    pair = operators.add_pair(settings(scene), name)
    pair.source = source
    return pair


def set_stroke(pair, which, points, placement="SURFACE", view=None, scene=None, frame=None):
    """Draws a stroke through world-space ``points`` on the pair's own grease-pencil layer.

    which: 'source' or 'target'. placement: 'SURFACE', 'INSIDE' or 'AS_IS' (points used where they
    are). view: the direction from the eye into the scene to project along (None: no view; points
    snap to the nearest surface, or go to the middle along the surface normal for 'INSIDE').
    frame: the frame of the layer key (default: the rest frame). Returns the number of points
    written.
    """
    if which not in ("source", "target"):
        raise Error("which must be 'source' or 'target', not %r." % (which,))
    if placement not in ("SURFACE", "INSIDE", "AS_IS"):
        raise Error("placement must be 'SURFACE', 'INSIDE' or 'AS_IS', not %r." % (placement,))
    points = [tuple(float(c) for c in p) for p in points]
    if len(points) < 2:
        raise Error("A stroke needs at least 2 points, got %d." % len(points))
    sc = _scene(scene)
    ob, layer, slot = operators.stroke_layer(sc, pair, which)
    ref = getattr(pair, which + "_stroke")
    ref.placement = placement
    ref.has_view = view is not None
    if view is not None:
        ref.view = view
    frame = settings(sc).rest_frame if frame is None else frame
    return blender_versions.add_stroke(ob, blender_versions.layer_name(layer), points, frame, slot)


def stale_reason(scene=None):
    """None when the cached binding is up to date, else why not (a sentence)."""
    return bridge.stale_reason(_scene(scene))


def bind(scene=None, force=False):
    """Binds (only when an input changed, or ``force``). Returns {'rebound', 'info', 'pairs',
    'diagnostics', 'warnings'}: ``diagnostics`` per pair (region sizes, rejected and fallback rows,
    dropped stroke points, warnings), ``warnings`` about the whole bind."""
    summary = bridge.BindJob(_scene(scene), force=force).run()
    bound = summary["bound"]
    return {"rebound": summary["rebound"], "info": dict(bound.info), "pairs": list(bound.pair_infos),
            "diagnostics": [dict(d) for d in bound.diagnostics], "warnings": list(bound.warnings)}


def binding(scene=None):
    """The cached engine.Binding of the scene, or None."""
    bound = bridge.cached(_scene(scene))
    return bound.binding if bound is not None else None


def bake(scene=None, mode=None, cache_path=None):
    """Binds if needed, computes every output frame and replaces the target's previous bake.

    mode: 'RELATIVE', 'ABSOLUTE' or 'CACHE' (default: the panel's setting). Returns
    {'frames', 'keys', 'mode', 'rebound', 'times', 'warnings'}.
    """
    return bridge.BakeJob(_scene(scene), mode=mode, cache_path=cache_path).run()


def bake_job(scene=None, mode=None, cache_path=None):
    """A BakeJob to drive step by step (``for fraction, text in job.steps(): ...``; ``job.cancel()``)."""
    return bridge.BakeJob(_scene(scene), mode=mode, cache_path=cache_path)


def clear(scene=None):
    """Removes the target's bake and preview. Returns True if there was a bake."""
    sc = _scene(scene)
    ob = settings(sc).target
    bridge.preview_stop(sc)
    if ob is None or ob.type != "MESH":
        return False
    return bridge.clear_bake(ob)


def preview(enable=True, scene=None):
    """Turns the live preview on or off."""
    sc = _scene(scene)
    if enable:
        bridge.preview_start(sc)
    else:
        bridge.preview_stop(sc)


def export_obj_sequence(directory, scene=None, start=None, end=None, exporter="AUTO"):
    """Writes the target at each frame as ``<target>_<frame>.obj`` in ``directory``; returns the paths.
    exporter: 'AUTO' (Blender's wm.obj_export where it exists), 'BLENDER' or 'BUILTIN' (the add-on's
    own writer, every double exactly)."""
    sc = _scene(scene)
    ob = settings(sc).target
    if ob is None:
        raise Error("Choose a target mesh first.")
    return bridge.export_obj_sequence(sc, ob, directory, start, end, exporter)


def export_alembic(filepath, scene=None, start=None, end=None):
    """Writes the baked target as one Alembic file (where this Blender was built with Alembic)."""
    sc = _scene(scene)
    ob = settings(sc).target
    if ob is None:
        raise Error("Choose a target mesh first.")
    return bridge.export_alembic(sc, ob, filepath, start, end)


def export_fbx(filepath, scene=None):
    """Exports the target with its baked shape keys and their animation as FBX."""
    sc = _scene(scene)
    ob = settings(sc).target
    if ob is None:
        raise Error("Choose a target mesh first.")
    return bridge.export_fbx(sc, ob, filepath)
