# SPDX-License-Identifier: GPL-3.0-or-later
"""Writing and clearing the bake on the target: shape keys and their action, or a PC2 point cache
read by a Mesh Cache modifier.

What is written is recorded on the target object (``ob["_sketch_transfer_bake"]``), so that
:func:`clear_bake` removes exactly that and nothing of the user's: shape keys it added (and the
Basis key only when it added it), the F-curves or the action it made, the Mesh Cache modifier. The
user's mesh, their shape keys and their F-curves are never written.
"""

import bpy

from .. import blender_versions
from .errors import BridgeError
from .inputs import settings_of
from .pc2 import write_pc2


BAKE_RECORD = "_sketch_transfer_bake"


PREVIEW_RECORD = "_sketch_transfer_preview"


PREVIEW_KEY = "ST_preview"


KEY_PREFIX = "ST_"


CACHE_MODIFIER = "Sketch Transfer Cache"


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
        curves = list(blender_versions.fcurves_of(key, action))
        if rec.get("action_created") and all(fc.data_path in wanted for fc in curves):
            bpy.data.actions.remove(action)
        else:  # the user's action, or ours with curves the user added since: keep theirs
            for fc in [fc for fc in curves if fc.data_path in wanted]:
                blender_versions.remove_fcurve(key, action, fc)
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
    blender_versions.assign_action(key, action)
    return action, True, anim_created


def write_bake(ob, mode, times, frames, spacing, cache_path=None):
    """Replaces the previous bake on ``ob`` with ``frames`` (target-local array('f') per time).
    What can fail (the checks, the point cache on a full disk) comes before the previous bake is
    cleared, so a failure leaves the object as it was."""
    n = len(ob.data.vertices)
    for f in frames:
        if len(f) != 3 * n:
            raise BridgeError("The result has %d vertices but the target '%s' has %d." % (len(f) // 3, ob.name, n))
    if mode == "CACHE":
        write_pc2(bpy.path.abspath(cache_path), frames, times[0], spacing)
    clear_bake(ob)
    rec = {"mode": mode, "keys": [], "basis": "", "action": "", "action_created": False, "anim_created": False,
           "fcurves": [], "modifier": "", "cache": "", "times": list(times)}
    if mode == "CACHE":
        path = cache_path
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
        blender_versions.move_modifier_first(ob, mod)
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
        fc = blender_versions.new_fcurve(key, action, "eval_time")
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
            _set_keyframes(blender_versions.new_fcurve(key, action, path), points)
            rec["fcurves"].append(path)
    ob.active_shape_key_index = active
    ob[BAKE_RECORD] = rec
    ob.data.update()
    return rec
