# SPDX-License-Identifier: GPL-3.0-or-later
"""The viewport overlay: what the last bind did, drawn over the 3D view (a ``gpu`` draw handler).

For each pair shown (the pair's *Show in Overlay*): its target region's vertices and its source
region's vertices as dots in the pair's colour, and both processed strokes as lines with a larger
dot at their start; target vertices in no pair's region as red dots. Positions are those of the
bind (world space at the rest frame).

The vertex batches are built once per binding, on the first redraw after a bind, and reused;
a redraw only sets colours and draws (see docs/addon.md for the measured cost).
"""

import bpy

from . import blender_versions, bridge

UNCOVERED_RGBA = (1.0, 0.1, 0.1, 0.9)
START_RGBA = (1.0, 1.0, 1.0, 1.0)

_HANDLE = None
_BATCHES = {}  # scene name -> (Bound, {pair name: {...batches}}, uncovered batch or None)


def _points(positions, mask):
    return [tuple(positions[3 * i:3 * i + 3]) for i, m in enumerate(mask) if m]


def build(bound):
    """The batches of ``bound``: {pair name: {"target", "source", "strokes", "starts"}}, uncovered."""
    from gpu_extras.batch import batch_for_shader

    shader = blender_versions.uniform_color_shader()
    binding = bound.binding
    covered = bytearray(binding.target_vertex_count)
    pairs = {}
    for k, name in enumerate(binding.pair_names):
        info = bound.pair_infos[k]
        target_mask = binding.roi(k, "target")
        for i, m in enumerate(target_mask):
            if m:
                covered[i] = 1
        strokes, starts = [], []
        for which in ("source", "target"):
            flat = binding.sketch(k, which)
            pts = [tuple(flat[i:i + 3]) for i in range(0, len(flat), 3)]
            strokes.extend(p for a, b in zip(pts, pts[1:]) for p in (a, b))
            if pts:
                starts.append(pts[0])
        pairs[name] = {
            "target": batch_for_shader(shader, "POINTS", {"pos": _points(bound.target_positions, target_mask)}),
            "source": batch_for_shader(shader, "POINTS", {"pos": _points(bound.source_positions[info["source"]],
                                                                         binding.roi(k, "source"))}),
            "strokes": batch_for_shader(shader, "LINES", {"pos": strokes}),
            "starts": batch_for_shader(shader, "POINTS", {"pos": starts}),
        }
    uncovered = _points(bound.target_positions, [not c for c in covered])
    return pairs, (batch_for_shader(shader, "POINTS", {"pos": uncovered}) if uncovered else None), len(uncovered)


def batches(scene):
    """The overlay's batches for the scene's cached binding (built when the binding is new)."""
    bound = bridge.cached(scene)
    if bound is None:
        _BATCHES.pop(scene.name, None)
        return None
    entry = _BATCHES.get(scene.name)
    if entry is None or entry[0] is not bound:
        entry = (bound,) + build(bound)
        _BATCHES[scene.name] = entry
    return entry


def _pair_rgba(pair, alpha):
    mat = pair.material
    rgba = tuple(mat.grease_pencil.color) if mat is not None and mat.is_grease_pencil else (1.0, 0.6, 0.1, 1.0)
    return (rgba[0], rgba[1], rgba[2], alpha)


def draw():
    context = bpy.context
    scene = context.scene
    settings = getattr(scene, "sketch_transfer", None)
    if settings is None or not settings.show_overlay:
        return
    entry = batches(scene)
    if entry is None:
        return
    import gpu

    _bound, pairs, uncovered, _count = entry
    shader = blender_versions.uniform_color_shader()
    gpu.state.blend_set("ALPHA")
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.point_size_set(4.0)
    shader.bind()
    for pair in settings.pairs:
        b = pairs.get(pair.name)
        if b is None or not pair.show_overlay:
            continue
        shader.uniform_float("color", _pair_rgba(pair, 0.8))
        b["target"].draw(shader)
        b["source"].draw(shader)
    if uncovered is not None:
        shader.uniform_float("color", UNCOVERED_RGBA)
        uncovered.draw(shader)
    gpu.state.depth_test_set("NONE")  # the strokes and their starts show through the meshes
    gpu.state.line_width_set(2.0)
    for pair in settings.pairs:
        b = pairs.get(pair.name)
        if b is None or not pair.show_overlay:
            continue
        shader.uniform_float("color", _pair_rgba(pair, 1.0))
        b["strokes"].draw(shader)
    gpu.state.point_size_set(10.0)
    shader.uniform_float("color", START_RGBA)
    for pair in settings.pairs:
        b = pairs.get(pair.name)
        if b is not None and pair.show_overlay:
            b["starts"].draw(shader)
    gpu.state.point_size_set(1.0)
    gpu.state.line_width_set(1.0)
    gpu.state.blend_set("NONE")


def register():
    global _HANDLE
    if _HANDLE is None and not bpy.app.background:
        _HANDLE = bpy.types.SpaceView3D.draw_handler_add(draw, (), "WINDOW", "POST_VIEW")


def unregister():
    global _HANDLE
    if _HANDLE is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_HANDLE, "WINDOW")
        _HANDLE = None
    _BATCHES.clear()
