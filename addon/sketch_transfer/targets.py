# SPDX-License-Identifier: GPL-3.0-or-later
"""Several targets in one scene, each with its own pairs, options, frames, bind and bake.

A scene's first target is ``scene.sketch_transfer`` itself, exactly as in files from before several
targets (they open unchanged, with that one target); the second and later ones are the items of
``scene.sketch_transfer.targets``. Both are the same settings (properties._TargetSettings). The
panel, the operators, ``api`` and the bridge work on the **active** target (``active_target``: 0
the first, k ``targets[k - 1]``), which :func:`active` returns.

Each target has a ``uid``, its number in the scene, never reused: the bridge keys its cache of
bindings, previews and stale checks by (scene name, uid), so switching targets never drops or
touches another target's binding, preview or bake. A job that runs over several event-loop ticks
(a modal bind or bake) pins its target (:func:`pinned`), so that picking another target in the
panel meanwhile does not switch the job's target half-way.
"""

import contextlib

import bpy

_PINNED = {}  # scene name -> [uid, depth]: the target a running job works on


def slots(scene):
    """Every target's settings of ``scene``, first the scene's own."""
    s = scene.sketch_transfer
    return [s] + list(s.targets)


def active_index(scene):
    """Index into :func:`slots` of the target the panel (or a running job) works on."""
    s = scene.sketch_transfer
    pin = _PINNED.get(scene.name)
    if pin is not None:
        for k, group in enumerate(slots(scene)):
            if group.uid == pin[0]:
                return k
    k = s.active_target
    return k if 0 <= k <= len(s.targets) else 0


def active(scene):
    """The settings of the active target."""
    return slots(scene)[active_index(scene)]


def key(scene, group=None):
    """(scene name, uid): what the bridge keys the active target's (or ``group``'s) cache by."""
    return (scene.name, (group if group is not None else active(scene)).uid)


def label(group, index):
    """The panel's name of a target: its mesh's name, or "Target N" while it has none."""
    return group.target.name if group.target is not None else "Target %d" % (index + 1)


def owner_of(pair):
    """The target settings holding ``pair`` (a pair of any target of its scene), or None."""
    scene = pair.id_data
    if not isinstance(scene, bpy.types.Scene) or not hasattr(scene, "sketch_transfer"):
        return None
    ptr = pair.as_pointer()
    for group in slots(scene):
        if any(p.as_pointer() == ptr for p in group.pairs):
            return group
    return None


def index_of(scene, what):
    """Index into :func:`slots` of a target given as an index, a target mesh object or its name."""
    groups = slots(scene)
    if isinstance(what, int):
        if not 0 <= what < len(groups):
            raise IndexError("target %d: the scene has %d target(s)" % (what, len(groups)))
        return what
    name = what.name if isinstance(what, bpy.types.Object) else str(what)
    for k, group in enumerate(groups):
        if group.target is not None and group.target.name == name:
            return k
    raise KeyError("'%s' is not a target of scene '%s'" % (name, scene.name))


def select(scene, index):
    """Makes target ``index`` (into :func:`slots`) the active one."""
    scene.sketch_transfer.active_target = index_of(scene, index)


def _copy(src, dst):
    """Copies every property of property group ``src`` onto ``dst`` (nested groups and collections
    too); ``dst`` may be of another class with the same properties (the scene settings and a target)."""
    for prop in src.bl_rna.properties:
        name = prop.identifier
        if name == "rna_type":
            continue
        if name not in dst.bl_rna.properties:
            continue
        value = getattr(src, name)
        if prop.type == "COLLECTION":
            items = getattr(dst, name)
            items.clear()
            for item in value:
                _copy(item, items.add())
        elif prop.type == "POINTER" and not isinstance(value, bpy.types.ID) and value is not None:
            _copy(value, getattr(dst, name))
        elif not prop.is_readonly:
            setattr(dst, name, value[:] if getattr(prop, "is_array", False) else value)


def add(scene, ob=None):
    """Appends a target (mesh ``ob`` or none yet) and makes it active; returns its settings.

    It starts with the core's default options and no pairs, and takes the active target's rest
    frame and frame range (the scene's timeline is shared).
    """
    s = scene.sketch_transfer
    now = active(scene)
    shared = {name: getattr(now, name) for name in ("rest_frame", "use_scene_range", "frame_start", "frame_end")}
    uid = max([s.next_target_uid] + [g.uid + 1 for g in slots(scene)])
    del now  # adding an item may move the other items (and so ``now``) in memory
    group = s.targets.add()
    group.uid = uid
    s.next_target_uid = uid + 1
    for name, value in shared.items():
        setattr(group, name, value)
    if ob is not None:
        group.target = ob
    s.active_target = len(s.targets)
    return group


def remove(scene, index):
    """Removes target ``index`` and its pairs (its bake stays on its mesh; Clear Bake removes it).

    The first target lives in the scene settings themselves: removing it moves the second one
    there (settings, pairs and uid, so its binding stays cached).
    """
    s = scene.sketch_transfer
    index = index_of(scene, index)
    if len(s.targets) == 0:
        raise ValueError("the scene's only target cannot be removed; choose another mesh as its Target instead")
    if index == 0:
        keep = s.next_target_uid
        _copy(s.targets[0], s)
        s.next_target_uid = keep
        s.targets.remove(0)
    else:
        s.targets.remove(index - 1)
    if s.active_target >= index and s.active_target > 0:
        s.active_target -= 1


@contextlib.contextmanager
def pinned(scene, uid=None):
    """While inside, :func:`active` is the target with ``uid`` (default: the active one)."""
    uid = active(scene).uid if uid is None else uid
    pin = _PINNED.get(scene.name)
    if pin is not None and pin[0] != uid:
        raise RuntimeError("scene '%s' has a job running on another target" % scene.name)
    if pin is None:
        pin = _PINNED[scene.name] = [uid, 0]
    pin[1] += 1
    try:
        yield
    finally:
        pin[1] -= 1
        if pin[1] == 0:
            _PINNED.pop(scene.name, None)
