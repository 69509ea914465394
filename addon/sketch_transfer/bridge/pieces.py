# SPDX-License-Identifier: GPL-3.0-or-later
"""A bake in pieces (docs/farm.md): scripts/bake.py's --range and --merge.

bake_piece   computes output frames A .. B-1 of the scene's bake (the same output plan as one bake:
             key frames, then in-betweens on the uniform grid) and writes them as a PC2 file of just
             those samples with a JSON sidecar (FILE.pc2.json) saying which range of which shot it is.
             Key frames outside the range are evaluated, not written, when an in-between inside it
             needs them.
merge_pieces checks that the pieces cover the output frames exactly once and writes the bake from
             them in the chosen storage (shape keys + action, or one PC2), through the same writer as
             one bake, so the result is identical to one bake.
"""

import json
import os

import bpy

from .. import engine, farm
from .bake_write import check_bake_mode, resolve_cache_path, write_bake
from .binding import _source_frame, ensure_bound
from .errors import BridgeError, _engine_error
from .frames import FrameRestore, frame_range, output_plan
from .inputs import _check_target, settings_of
from .meshdata import _depsgraph, transform_flat
from .pc2 import read_pc2, write_pc2
from .preview import preview_stop

PIECE_FORMAT = "sketch-transfer-blender-piece/1"


def _plan(scene):
    settings = settings_of(scene)
    start, end = frame_range(scene)
    return output_plan(start, end, settings.key_step, settings.inbetweens)


def output_frame_count(scene=None):
    """The number of output frames one bake of the scene writes (what --range counts)."""
    return len(_plan(scene or bpy.context.scene)[1])


def bake_piece(scene, span, path, log=print):
    """Writes output frames span[0] .. span[1]-1 to the PC2 file ``path`` (and ``path``.json)."""
    settings = settings_of(scene)
    target = _check_target(settings)
    keys, outputs, spacing = _plan(scene)
    a, b = span
    if b > len(outputs):
        raise BridgeError("--range %d:%d: the bake has %d output frames (0:%d is the whole shot)."
                                 % (a, b, len(outputs), len(outputs)))
    wanted = outputs[a:b]
    needed = sorted({k for _t, what in wanted for k in ((what,) if isinstance(what, int) else what[:2])})
    with FrameRestore(scene):
        bound, _ = ensure_bound(scene)
        objects = [bpy.data.objects[name] for name in bound.source_names]
        results = {}
        for k in needed:
            scene.frame_set(keys[k])
            sources = _source_frame(bound, _depsgraph(), objects, keys[k])
            try:
                results[k] = bound.binding.frame(sources)
            except engine.EngineError as e:
                raise _engine_error(e) from None
        inverse = bound.target_matrix.inverted()
        frames = []
        for _t, what in wanted:
            if isinstance(what, int):
                world = results[what]
            else:
                try:
                    world = bound.binding.inbetween(results[what[0]], results[what[1]], what[2])
                except engine.EngineError as e:
                    raise _engine_error(e) from None
            frames.append(transform_flat(world, inverse, "f"))
    path = os.path.abspath(bpy.path.abspath(path))
    write_pc2(path, frames, wanted[0][0], spacing)
    info = {"format": PIECE_FORMAT, "blend": bpy.data.filepath, "scene": scene.name, "target": target.name,
            "range": {"start": a, "stop": b, "total": len(outputs)}, "times": [t for t, _w in wanted],
            "spacing": spacing, "keys_evaluated": len(needed), "vertices": len(target.data.vertices),
            "pc2": os.path.basename(path)}
    with open(path + ".json.tmp", "w") as f:
        json.dump(info, f, indent=1)
    os.replace(path + ".json.tmp", path + ".json")
    log("sketch_transfer: wrote output frames %d..%d (%d key frames evaluated) to %s" % (a, b - 1, len(needed), path))
    return info


def _pieces_in(paths):
    """Every piece sidecar under the given files or folders: [(pc2 path, info)]."""
    found = []
    for p in paths:
        p = os.path.abspath(bpy.path.abspath(p))
        if os.path.isdir(p):
            names = sorted(n for n in os.listdir(p) if n.endswith(".pc2.json"))
            candidates = [os.path.join(p, n) for n in names]
        else:
            candidates = [p if p.endswith(".json") else p + ".json"]
        for c in candidates:
            try:
                with open(c) as f:
                    info = json.load(f)
            except (OSError, ValueError) as e:
                raise BridgeError("%s: not a piece (%s)." % (c, e)) from None
            if not isinstance(info, dict) or info.get("format") != PIECE_FORMAT:
                raise BridgeError("%s: not a piece of a Sketch Transfer bake." % c)
            found.append((c[:-len(".json")], info))
    if not found:
        raise BridgeError("No pieces found in %s." % ", ".join(paths))
    return found


def merge_pieces(scene, paths, mode=None, cache_path=None, log=print):
    """Writes the bake of ``scene``'s target from the pieces (files or folders of them)."""
    settings = settings_of(scene)
    target = _check_target(settings)
    mode = mode or settings.bake_mode
    check_bake_mode(target, mode)
    keys, outputs, spacing = _plan(scene)
    pieces = sorted(_pieces_in(paths), key=lambda p: (p[1]["range"]["start"], p[1]["range"]["stop"]))
    for path, info in pieces:
        if info["range"]["total"] != len(outputs) or info["target"] != target.name:
            raise BridgeError("%s: a piece of a bake of '%s' with %d output frames, but this file bakes '%s' "
                                     "with %d." % (path, info["target"], info["range"]["total"], target.name,
                                                   len(outputs)))
    problems = farm._coverage(pieces, len(outputs))
    if problems:
        raise BridgeError("The pieces do not cover output frames 0..%d exactly once: %s."
                                 % (len(outputs) - 1, "; ".join(problems)))
    frames = []
    for path, info in pieces:
        _start, _rate, got = read_pc2(path)
        if len(got) != info["range"]["stop"] - info["range"]["start"]:
            raise BridgeError("%s holds %d samples but its range %d:%d needs %d."
                                     % (path, len(got), info["range"]["start"], info["range"]["stop"],
                                        info["range"]["stop"] - info["range"]["start"]))
        frames += got
    if mode == "CACHE":
        cache_path = resolve_cache_path(scene, target, cache_path)
    preview_stop(scene)
    times = [t for t, _w in outputs]
    write_bake(target, mode, times, frames, spacing, cache_path)
    log("sketch_transfer: merged %d pieces: %d frames (%s)" % (len(pieces), len(frames), mode.lower()))
    return {"frames": len(frames), "pieces": len(pieces), "mode": mode}
