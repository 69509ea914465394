# SPDX-License-Identifier: GPL-3.0-or-later
"""Settings versions: a .blend file keeps the result it was saved with when a default changes.

Blender does not store a property that was never set: a file saved while Transfer defaulted to MVC
holds no value for it, and would silently read the new default (Gradient) and bind differently.
So every target's settings carry ``settings_version``: 0 (the property's default, never stored by
older add-ons) in files from before the first change below, SETTINGS_VERSION in files saved since.

* After a file loads (and once after the add-on is enabled, for the file that is open), each
  settings group of an older version that is in use (it has a target or a pair) gets, for every
  option whose default changed since, the old default written into it, unless it set that option
  itself; then every group is stamped with SETTINGS_VERSION.
* Before a file is saved, groups still at version 0 are stamped: they were made in this session
  (every group of the loaded file was stamped after the load), so they keep the new defaults.

A scene appended from an older file after the load is not migrated: it is stamped when the file is
saved and then reads the new defaults (docs/addon.md, "Files from older versions").
"""

import bpy

SETTINGS_VERSION = 1
# {version: {settings property: the value it defaulted to before that version}}
#   1 (job format 2, 2026-12-18): Transfer defaults to Gradient, was MVC
CHANGED_DEFAULTS = {1: {"transfer": "MVC"}}


def groups(scene):
    """Every target settings group of ``scene`` that carries a settings version: the scene's own, then
    any further targets' (a group type without ``settings_version`` was only ever made by add-ons
    that have the current defaults, so there is nothing to migrate in it)."""
    s = scene.sketch_transfer
    return [g for g in [s] + list(getattr(s, "targets", ())) if hasattr(g, "settings_version")]


def in_use(group):
    return group.target is not None or len(group.pairs) > 0


def migrate(group):
    """Brings one settings group to SETTINGS_VERSION; True when it wrote an old default."""
    version = group.settings_version
    if version >= SETTINGS_VERSION:
        return False
    wrote = False
    if in_use(group):
        for v in range(version + 1, SETTINGS_VERSION + 1):
            for prop, old in CHANGED_DEFAULTS.get(v, {}).items():
                if not group.is_property_set(prop):
                    setattr(group, prop, old)
                    wrote = True
    group.settings_version = SETTINGS_VERSION
    return wrote


def migrate_all():
    """Migrates every scene's settings (after a load); returns how many groups kept an old default."""
    count = 0
    for scene in bpy.data.scenes:
        for group in groups(scene):
            count += migrate(group)
    return count


def stamp_new():
    """Stamps the groups made in this session (version 0) with the current version, before a save."""
    for scene in bpy.data.scenes:
        for group in groups(scene):
            if group.settings_version == 0:
                group.settings_version = SETTINGS_VERSION


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    migrate_all()


@bpy.app.handlers.persistent
def _on_save_pre(*_args):
    stamp_new()


def _after_register():
    try:
        migrate_all()
    except (AttributeError, RuntimeError):
        pass
    return None  # once


_HANDLERS = (("load_post", _on_load_post), ("save_pre", _on_save_pre))


def register():
    for attr, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, attr)
        if fn not in handlers:
            handlers.append(fn)
    # Enabled from a script or the preferences: the open file is migrated now. While add-ons register
    # at startup bpy.data cannot be read (AttributeError): then a moment later, from a timer.
    try:
        migrate_all()
    except (AttributeError, RuntimeError):
        bpy.app.timers.register(_after_register, first_interval=0.0)


def unregister():
    if bpy.app.timers.is_registered(_after_register):
        bpy.app.timers.unregister(_after_register)
    for attr, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, attr)
        if fn in handlers:
            handlers.remove(fn)
