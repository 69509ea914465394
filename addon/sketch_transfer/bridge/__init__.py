# SPDX-License-Identifier: GPL-3.0-or-later
"""The bridge: the one layer that reads and writes Blender data for the engine.

The rest of the add-on (operators, ui, properties, api) imports only this package and uses the
names below; the modules inside are split by concern:

============== ==================================================================================
module         what it holds
============== ==================================================================================
errors         ``BridgeError`` (one sentence for the user), ``Cancelled``, engine errors -> those
meshdata       positions, triangles and matrices read from meshes; digests of inputs
inputs         settings -> engine inputs: checks, strokes, options, pair numbers, the signature
placement      placing strokes that carry no view direction on the surface (BVH)
frames         the frame range, the plan of key frames and in-betweens, ``FrameRestore``
binding        reading the inputs at the rest frame, the per-scene binding cache, threaded bind
bake_job       the bake: bind if needed, compute every frame, then write once
bake_write     writing/clearing the bake: shape keys and their action, or the Mesh Cache modifier
pc2            the PC2 point-cache file format
pieces         a bake in pieces of output frames and their merge (bake.py --range/--merge, farm)
export         OBJ sequence, FBX and Alembic exports of the baked target
export_blender the OBJ sequence and Alembic through Blender's exporters (no partial output)
preview        the live preview (a temporary shape key rewritten on frame change)
handlers       save/load handlers (the preview key never goes into a saved file), the stale memo
bake_state     whether the bake on the target still matches the inputs (the stale-bake line)
diagnostics    per-pair bind report: region sizes, rejected/fallback rows, dropped points, warnings
sequence       importing an OBJ/PLY sequence or pose set as one animated source mesh
============== ==================================================================================

Spaces: every position handed to the engine is in WORLD space — the target's rest mesh, the
sources' evaluated meshes at each frame, every stroke point, plane and view direction. The target's
results are converted back into the target's LOCAL space (with its world matrix at the rest frame)
before they are written as shape keys or a point cache.

Nothing is written until a whole bake has been computed: a failure or a cancel leaves the file as
it was. Bindings are cached per scene and recomputed only when an input changed
(:func:`stale_reason` says which). Everything that differs between Blender versions is asked of
``sketch_transfer.blender_versions`` (the version adapter), never here.
"""

from .bake_job import BakeJob
from .bake_write import (BAKE_RECORD, CACHE_MODIFIER, KEY_PREFIX, PREVIEW_KEY, PREVIEW_RECORD, bake_record,
                         check_bake_mode, clear_bake, resolve_cache_path, user_shape_keys, write_bake)
from .binding import (BindInputs, BindJob, Bound, ThreadedBind, bind_now, cached, ensure_bound, forget,
                      prepare_bind, stale_bake_for_drawing, stale_reason, stale_reason_for_drawing,
                      store)
from .errors import BridgeError, Cancelled
from .export import export_alembic, export_fbx, export_obj_sequence
from .frames import FrameRestore, frame_range, output_plan
from .handlers import register_handlers, unregister_handlers
from .inputs import cheap_signature, read_stroke, settings_of
from .meshdata import evaluated_world, transform_flat
from .pc2 import read_pc2, write_pc2
from .pieces import bake_piece, merge_pieces, output_frame_count
from .preview import preview_active, preview_error, preview_start, preview_stop, preview_stop_all

__all__ = [
    "BAKE_RECORD", "CACHE_MODIFIER", "KEY_PREFIX", "PREVIEW_KEY", "PREVIEW_RECORD",
    "BakeJob", "BindInputs", "bake_piece", "merge_pieces", "output_frame_count", "BindJob", "Bound", "BridgeError",
    "Cancelled", "FrameRestore", "ThreadedBind",
    "bake_record", "bind_now", "cached", "cheap_signature", "check_bake_mode", "clear_bake", "ensure_bound",
    "evaluated_world", "export_alembic", "export_fbx", "export_obj_sequence", "forget", "frame_range",
    "output_plan",
    "prepare_bind", "preview_active", "preview_error", "preview_start", "preview_stop", "preview_stop_all",
    "read_pc2", "read_stroke", "register_handlers", "resolve_cache_path", "settings_of", "stale_reason",
    "stale_bake_for_drawing", "stale_reason_for_drawing", "store",
    "transform_flat", "unregister_handlers", "user_shape_keys", "write_bake", "write_pc2",
]
