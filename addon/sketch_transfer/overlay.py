# SPDX-License-Identifier: GPL-3.0-or-later
"""The viewport overlay: what the last bind did, drawn over the 3D view (a ``gpu`` draw handler).

For each pair shown (the pair's *Show in Overlay*): its target region's vertices and its source
region's vertices as dots in the pair's colour, and both processed strokes as lines with a larger
dot at their start; target vertices in no pair's region as red dots. With *Ghost*, also the pair's
source region at rest mapped into target space by the bind's own map (SPEC §2.5,
``Binding.mapped_source``), as translucent triangles and their edges, drawn through the meshes:
where it misses the target, Scale or Rotation is off. Positions are those of the bind (world space at the rest frame).

The vertex batches are built once per binding, on the first redraw after a bind (the ghosts on the
first redraw with Ghost on), and reused; a redraw only sets colours and draws (see docs/addon.md
for the measured cost).
"""

import bpy

from . import blender_versions, bridge

UNCOVERED_RGBA = (1.0, 0.1, 0.1, 0.9)
START_RGBA = (1.0, 1.0, 1.0, 1.0)

_HANDLE = None
_BATCHES = {}  # scene name -> (Bound, {pair name: {...batches}}, uncovered batch or None)
_GHOSTS = {}   # scene name -> (Bound, {pair name: triangle batch or None})
GHOST_ALPHA = 0.2
GHOST_EDGE_ALPHA = 0.6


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
        _GHOSTS.pop(scene.name, None)
        return None
    entry = _BATCHES.get(scene.name)
    if entry is None or entry[0] is not bound:
        entry = (bound,) + build(bound)
        _BATCHES[scene.name] = entry
    return entry


def ghost_triangles(bound, k):
    """(positions, triangles) of pair k's ghost: its source region's triangles (all three vertices
    in the region) at the mapped rest positions, indexed into the region's vertices."""
    binding = bound.binding
    mapped = binding.mapped_source(k)
    mask = binding.roi(k, "source")
    rank = {}
    for v, m in enumerate(mask):
        if m:
            rank[v] = len(rank)
    tris = bound.source_triangles[bound.pair_infos[k]["source"]] or ()
    out = []
    for i in range(0, len(tris), 3):
        a, b, c = tris[i], tris[i + 1], tris[i + 2]
        if a in rank and b in rank and c in rank:
            out.append((rank[a], rank[b], rank[c]))
    return [tuple(mapped[i:i + 3]) for i in range(0, len(mapped), 3)], out


def ghosts(scene, bound):
    """The ghosts' batches of ``bound`` (built the first time they are asked for)."""
    entry = _GHOSTS.get(scene.name)
    if entry is None or entry[0] is not bound:
        from gpu_extras.batch import batch_for_shader

        shader = blender_versions.uniform_color_shader()
        made = {}
        for k, name in enumerate(bound.binding.pair_names):
            pos, tris = ghost_triangles(bound, k)
            if not tris:
                made[name] = None
                continue
            edges = sorted({(min(a, b), max(a, b))
                            for t in tris for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))})
            made[name] = (batch_for_shader(shader, "TRIS", {"pos": pos}, indices=tris),
                          batch_for_shader(shader, "LINES", {"pos": pos}, indices=edges))
        entry = (bound, made)
        _GHOSTS[scene.name] = entry
    return entry[1]


def _pair_rgba(pair, alpha):
    mat = pair.material
    rgba = tuple(mat.grease_pencil.color) if mat is not None and mat.is_grease_pencil else (1.0, 0.6, 0.1, 1.0)
    return (rgba[0], rgba[1], rgba[2], alpha)


def draw():
    context = bpy.context
    scene = context.scene
    settings = bridge.settings_of(scene) if hasattr(scene, "sketch_transfer") else None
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
    if settings.show_ghost:
        # on top of everything (it lies on and in the target it is compared with), translucent
        gpu.state.depth_test_set("NONE")
        gpu.state.depth_mask_set(False)
        for pair, batch in ((p, ghosts(scene, _bound).get(p.name)) for p in settings.pairs):
            if batch is not None and pair.show_overlay:
                shader.uniform_float("color", _pair_rgba(pair, GHOST_ALPHA))
                batch[0].draw(shader)
                shader.uniform_float("color", _pair_rgba(pair, GHOST_EDGE_ALPHA))
                batch[1].draw(shader)
        gpu.state.depth_mask_set(True)
        gpu.state.depth_test_set("LESS_EQUAL")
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
    _GHOSTS.clear()
