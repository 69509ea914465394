# SPDX-License-Identifier: GPL-3.0-or-later
"""Live preview: a temporary shape key on the target, rewritten after every frame change.

Each target of a scene has its own preview (keyed like its binding, by targets.key): several can
run at once, and starting or stopping one never touches another target's keys.
"""

import bpy

from .bake_write import PREVIEW_KEY, PREVIEW_RECORD, _remove_basis_if_alone, _remove_key, bake_record
from .binding import _BOUND, _live, _scene_key, _source_frame, ensure_bound
from .errors import BridgeError
from .inputs import _check_target, settings_of
from .meshdata import _depsgraph, transform_flat


_PREVIEW = {}  # target key (scene name, uid) -> {"target": name, "error": str or None}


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


def _preview_write(scene, depsgraph=None, key=None):
    key = _scene_key(scene) if key is None else key
    state = _PREVIEW.get(key)
    if state is None or state.get("error"):
        return
    try:
        bound = _live(_BOUND.get(key))
        ob = bpy.data.objects.get(state["target"])
        if bound is None or ob is None:
            raise BridgeError("The binding or the target is gone; turn the preview off and on again.")
        if bound.binding.running:
            return  # a rebind is taking from this binding (in its worker thread): keep the last frame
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
    for key in [k for k in _PREVIEW if k[0] == scene.name]:  # every target's preview in the scene
        _preview_write(scene, depsgraph, key)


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
    for key in list(_PREVIEW):
        state = _PREVIEW.pop(key)
        ob = bpy.data.objects.get(state["target"])
        if ob is not None and ob.type == "MESH":
            _remove_preview_key(ob)
    if _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)
