# SPDX-License-Identifier: GPL-3.0-or-later
"""Is the bake on the target still what the inputs would give? (the panel's *Bake stale* line)

A bake records on the target (in its bake record, ``inputs``) the signature of the binding it used
and a digest of each source's animation data: the keyframes of the actions on the source object, on
its shape keys, and on the objects its modifiers follow (an Armature modifier's armature). The panel
compares them with the file as it is now; nothing is evaluated at other frames.
"""

from .. import blender_versions
from .inputs import _first_difference, cheap_signature, settings_of
from .meshdata import _digest


def _action_digest(id_data):
    ad = getattr(id_data, "animation_data", None) if id_data is not None else None
    action = ad.action if ad is not None else None
    if action is None:
        return None
    parts = []
    for fc in sorted(blender_versions.fcurves_of(id_data, action), key=lambda f: (f.data_path, f.array_index)):
        co = [0.0] * (2 * len(fc.keyframe_points))
        fc.keyframe_points.foreach_get("co", co)
        parts.append((fc.data_path, fc.array_index, tuple(co), fc.mute))
    return _digest(action.name, parts)


def motion_digest(ob):
    """A digest of what animates source ``ob``: its actions and those of the objects it follows."""
    followed = [m.object for m in ob.modifiers if getattr(m, "object", None) is not None]
    if ob.parent is not None:
        followed.append(ob.parent)
    shape_keys = ob.data.shape_keys if ob.type == "MESH" else None
    return _digest(_action_digest(ob), _action_digest(shape_keys),
                   [(o.name, _action_digest(o)) for o in followed])


def record_inputs(scene, bound):
    """What goes into the bake record: {"signature": {...}, "motion": {source: digest}}."""
    import bpy

    motion = {}
    for name in bound.source_names:
        ob = bpy.data.objects.get(name)
        if ob is not None:
            motion[name] = motion_digest(ob)
    signature = {k: v for k, v in bound.signature.items() if not k.startswith("source rest")}
    return {"signature": {k: str(v) for k, v in signature.items()}, "motion": motion,
            "frame range": list(bound_range(scene))}


def bound_range(scene):
    from .frames import frame_range

    settings = settings_of(scene)
    start, end = frame_range(scene)
    return start, end, settings.key_step, settings.inbetweens


def stale_bake_reason(scene, rec):
    """None when the bake ``rec`` matches the file, else a sentence saying what changed since."""
    import bpy

    inputs = rec.get("inputs") if rec else None
    if not inputs:
        return None
    now = {k: str(v) for k, v in cheap_signature(scene).items()}
    reason = _first_difference(dict(inputs["signature"]), now, settings_of(scene))
    if reason is not None:
        return "Bake stale: " + reason[0].upper() + reason[1:] + " since the bake."
    for name, digest in dict(inputs["motion"]).items():
        ob = bpy.data.objects.get(name)
        if ob is None:
            return "Bake stale: the source '%s' is gone." % name
        if motion_digest(ob) != digest:
            return "Bake stale: The animation of source '%s' changed since the bake." % name
    if list(inputs.get("frame range", [])) != list(bound_range(scene)):
        return "Bake stale: The frame range, key step or in-betweens changed since the bake."
    return None
