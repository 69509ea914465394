# SPDX-License-Identifier: GPL-3.0-or-later
"""File handlers: the preview key never goes into a saved file, loading a file drops the cached
bindings and previews (they name objects of the old file), and any change drops the panel's kept
stale check.
"""

import bpy

from .binding import _BOUND, _STALE
from .preview import _PREVIEW, _on_frame_change, _preview_write, _remove_preview_key, preview_stop_all


@bpy.app.handlers.persistent
def _on_save_pre(*_args):
    # The preview key never goes into a saved file.
    for key in _PREVIEW:
        ob = bpy.data.objects.get(_PREVIEW[key]["target"])
        if ob is not None and ob.type == "MESH":
            _remove_preview_key(ob)


@bpy.app.handlers.persistent
def _on_save_post(*_args):
    for key in list(_PREVIEW):
        scene = bpy.data.scenes.get(key[0])
        if scene is not None:
            _preview_write(scene, key=key)


@bpy.app.handlers.persistent
def _on_depsgraph_update(*_args):
    _STALE.clear()  # the panel checks again on its next redraw


@bpy.app.handlers.persistent
def _on_load_pre(*_args):
    _PREVIEW.clear()
    _BOUND.clear()
    _STALE.clear()
    if _on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_on_frame_change)


_FILE_HANDLERS = (("save_pre", _on_save_pre), ("save_post", _on_save_post), ("load_pre", _on_load_pre),
                  ("depsgraph_update_post", _on_depsgraph_update))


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
