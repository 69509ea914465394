# SPDX-License-Identifier: GPL-3.0-or-later
"""Version adapter: the one module of the add-on that looks at ``bpy.app.version``.

Everything that differs between the Blender versions the add-on supports (3.4 to 5.x) is answered
here, so the rest of the add-on never branches on a version:

* strokes as sketches: legacy grease pencil (``GPENCIL`` objects, Blender <= 4.2), grease pencil v3
  (``GREASEPENCIL`` objects, 4.3+), annotations (``scene.grease_pencil`` up to 4.x,
  ``scene.annotation`` from 5.0) and Curve objects;
* the grease-pencil draw mode, its datablock collection and its materials;
* F-curves of an action (actions are layered, with slots, from 4.4, and ``Action.fcurves`` is gone
  in 5.0);
* moving a modifier to the top of the stack (``ObjectModifiers.move`` does not exist in 3.4);
* the overlay's built-in shader name (``3D_UNIFORM_COLOR`` before 4.0, ``UNIFORM_COLOR`` after).

Stroke points are always returned in WORLD space as a list of (x, y, z) tuples.
"""

import array

import bpy
from mathutils import Matrix, Vector
from mathutils.geometry import interpolate_bezier

VERSION = bpy.app.version

#: Grease pencil v3 (``GREASEPENCIL`` objects with drawings and attributes).
GP_V3 = VERSION >= (4, 3, 0)
#: Layered actions with slots; ``Action.fcurves`` is a legacy shim in 4.4 and removed in 5.0.
LAYERED_ACTIONS = VERSION >= (4, 4, 0)
#: Annotations have their own datablock type (``bpy.data.annotations``, ``scene.annotation``).
ANNOTATION_DATABLOCK = VERSION >= (5, 0, 0)
#: Annotation strokes can be created from Python (4.3 - 4.5 have a read-only stroke collection).
ANNOTATION_STROKES_WRITABLE = not ((4, 3, 0) <= VERSION < (5, 0, 0))

GP_OBJECT_TYPE = "GREASEPENCIL" if GP_V3 else "GPENCIL"
GP_DRAW_MODE = "PAINT_GREASE_PENCIL" if GP_V3 else "PAINT_GPENCIL"
#: Object types a pair can take its stroke from.
SKETCH_OBJECT_TYPES = frozenset((GP_OBJECT_TYPE, "CURVE"))


class StrokeError(Exception):
    """A stroke cannot be read or written; the message is a sentence for the user."""


# ------------------------------------------------------------------------------------------------
# Grease-pencil datablocks, layers and materials
# ------------------------------------------------------------------------------------------------


def _gp_collection():
    if GP_V3 and hasattr(bpy.data, "grease_pencils_v3"):
        return bpy.data.grease_pencils_v3  # 4.3 - 4.5: v3 beside legacy datablocks
    return bpy.data.grease_pencils  # legacy before 4.3, v3 from 5.0


def is_gp_object(ob):
    return ob is not None and ob.type == GP_OBJECT_TYPE


def new_gp_object(name, collection):
    """A grease-pencil object with no layers, at the world origin, linked into ``collection``."""
    data = _gp_collection().new(name)
    for layer in list(data.layers):
        data.layers.remove(layer)
    ob = bpy.data.objects.new(name, data)
    collection.objects.link(ob)
    return ob


def layer_name(layer):
    return layer.name if GP_V3 else layer.info


def find_layer(gp_data, name):
    for layer in gp_data.layers:
        if layer_name(layer) == name:
            return layer
    return None


def new_layer(gp_data, name):
    """A new layer; Blender makes ``name`` unique if a layer has it already."""
    return gp_data.layers.new(name, set_active=True)


def ensure_layer(gp_data, name):
    """The layer named ``name``, made when missing (for writing strokes into a named layer)."""
    layer = find_layer(gp_data, name)
    if layer is None:
        layer = new_layer(gp_data, name)
    return layer


def set_active_layer(gp_data, layer):
    gp_data.layers.active = layer


def rename_layer(gp_data, old, new):
    layer = find_layer(gp_data, old)
    if layer is not None and find_layer(gp_data, new) is None:
        if GP_V3:
            layer.name = new
        else:
            layer.info = new


def new_stroke_material(name, rgba):
    """A new grease-pencil material whose stroke colour is ``rgba`` (Blender makes the name unique)."""
    mat = bpy.data.materials.new(name)
    bpy.data.materials.create_gpencil_data(mat)
    mat.grease_pencil.color = rgba
    mat.diffuse_color = rgba
    return mat


def material_slot(ob, mat):
    """Index of ``mat`` among ``ob``'s material slots, appending it if absent."""
    for i, slot_mat in enumerate(ob.data.materials):
        if slot_mat == mat:
            return i
    ob.data.materials.append(mat)
    return len(ob.data.materials) - 1


def enter_draw_mode(context, ob, layer, material_index, surface_object=None):
    """Makes ``ob`` active in draw mode on ``layer`` with surface placement.

    ``surface_object`` is selected too; from 4.3 strokes then land only on it ("project only
    selected"); before 4.3 they land on whatever surface is under the pen, and the bind projects them
    again onto the pair's own mesh along the stored view direction.

    Returns what it changed (the tool settings, the active object, its mode and the selection), for
    :func:`leave_draw_mode` to put back.
    """
    view_layer = context.view_layer
    tool_settings = context.scene.tool_settings
    previous = context.object
    saved = {"placement": tool_settings.gpencil_stroke_placement_view3d,
             "active": previous.name if previous is not None else "",
             "mode": previous.mode if previous is not None else "OBJECT",
             "selected": [o.name for o in view_layer.objects.selected]}
    if GP_V3:
        saved["project_only_selected"] = tool_settings.use_gpencil_project_only_selected
    if previous is not None and previous.mode != "OBJECT" and previous != ob:
        bpy.ops.object.mode_set(mode="OBJECT")
    for other in view_layer.objects.selected:
        other.select_set(False)
    if surface_object is not None and surface_object.name in view_layer.objects:
        surface_object.select_set(True)
    view_layer.objects.active = ob
    ob.select_set(True)
    set_active_layer(ob.data, layer)
    ob.active_material_index = material_index
    tool_settings.gpencil_stroke_placement_view3d = "SURFACE"
    if GP_V3 and surface_object is not None:
        tool_settings.use_gpencil_project_only_selected = True
    if ob.mode != GP_DRAW_MODE:
        bpy.ops.object.mode_set(mode=GP_DRAW_MODE)
    return saved


def leave_draw_mode(scene, view_layer, ob, saved, window=None):
    """Undoes :func:`enter_draw_mode`: object mode (or the mode the user was in), the tool settings,
    the active object and the selection as they were. Objects deleted since are skipped."""
    override = {"window": window} if window is not None else {}
    if ob is not None and ob.name in view_layer.objects and ob.mode == GP_DRAW_MODE:
        view_layer.objects.active = ob
        with bpy.context.temp_override(active_object=ob, object=ob, **override):
            bpy.ops.object.mode_set(mode="OBJECT")
    tool_settings = scene.tool_settings
    tool_settings.gpencil_stroke_placement_view3d = saved["placement"]
    if "project_only_selected" in saved:
        tool_settings.use_gpencil_project_only_selected = saved["project_only_selected"]
    for other in view_layer.objects.selected:
        other.select_set(False)
    for name in saved["selected"]:
        other = view_layer.objects.get(name)
        if other is not None:
            other.select_set(True)
    active = view_layer.objects.get(saved["active"]) if saved["active"] else None
    view_layer.objects.active = active
    if active is not None and saved["mode"] not in ("OBJECT", GP_DRAW_MODE):
        try:
            with bpy.context.temp_override(active_object=active, object=active, **override):
                bpy.ops.object.mode_set(mode=saved["mode"])
        except RuntimeError:  # that mode cannot be entered from here: stay in object mode
            pass


def uniform_color_shader():
    """The built-in flat-colour shader for the viewport overlay ('3D_UNIFORM_COLOR' until 3.6)."""
    import gpu

    return gpu.shader.from_builtin("UNIFORM_COLOR" if VERSION >= (4, 0, 0) else "3D_UNIFORM_COLOR")


def in_draw_mode(ob):
    return ob is not None and ob.mode == GP_DRAW_MODE


# ------------------------------------------------------------------------------------------------
# Reading and writing strokes
# ------------------------------------------------------------------------------------------------


def _frame_at(frames, frame_number):
    """The layer frame shown at ``frame_number`` (the last key at or before it), else the first."""
    best = None
    first = None
    for fr in frames:
        n = fr.frame_number
        if first is None or n < first.frame_number:
            first = fr
        if n <= frame_number and (best is None or n > best.frame_number):
            best = fr
    return best if best is not None else first


def _legacy_layer_matrix(ob, layer):
    # Blender 3.x/4.0-4.2 (BKE_gpencil_layer_transform_matrix_get): a parented layer is placed by
    # its parent (or bone) and the stored inverse, offset by the object's own location.
    local = layer.matrix_layer
    parent = layer.parent
    if parent is None:
        return ob.matrix_world @ local
    base = parent.matrix_world
    if layer.parent_type == "BONE" and parent.pose is not None:
        pchan = parent.pose.bones.get(layer.parent_bone)
        if pchan is not None:
            base = base @ pchan.matrix
    m = base @ layer.matrix_inverse
    m.translation = m.translation + ob.matrix_world.translation
    return m @ local


def _v3_layer_matrix(ob, layer):
    # Blender 4.3+ (Layer::to_world_space): a parented layer ignores the object's own transform.
    local = layer.matrix_local
    parent = layer.parent
    if parent is None:
        return ob.matrix_world @ local
    base = parent.matrix_world
    if parent.type == "ARMATURE" and layer.parent_bone and parent.pose is not None:
        pchan = parent.pose.bones.get(layer.parent_bone)
        if pchan is not None:
            base = base @ pchan.matrix
    return base @ layer.matrix_parent_inverse @ local


def layer_world_matrix(ob, layer):
    return _v3_layer_matrix(ob, layer) if GP_V3 else _legacy_layer_matrix(ob, layer)


def _transform(points, matrix):
    if matrix == Matrix.Identity(4):
        return [tuple(p) for p in points]
    return [tuple(matrix @ Vector(p)) for p in points]


def _flat_to_points(buf):
    return [(buf[i], buf[i + 1], buf[i + 2]) for i in range(0, len(buf), 3)]


def _legacy_frame_strokes(frame):
    """Raw strokes of a legacy frame (GP object or annotation), each a list of points."""
    out = []
    for stroke in frame.strokes:
        n = len(stroke.points)
        buf = array.array("f", [0.0]) * (3 * n)
        if n:
            stroke.points.foreach_get("co", buf)
        out.append(_flat_to_points(buf))
    return out


def _v3_frame_strokes(frame):
    drawing = frame.drawing
    total_points = 0
    offsets = [o.value for o in drawing.curve_offsets]
    if offsets:
        total_points = offsets[-1]
    if total_points == 0:
        return []
    buf = array.array("f", [0.0]) * (3 * total_points)
    drawing.attributes["position"].data.foreach_get("vector", buf)
    points = _flat_to_points(buf)
    return [points[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]


def _layer_strokes(layer, frame_number):
    frame = _frame_at(layer.frames, frame_number)
    if frame is None:
        return []
    return _v3_frame_strokes(frame) if GP_V3 else _legacy_frame_strokes(frame)


def annotation_data(scene):
    """The scene's annotation datablock, or None."""
    if ANNOTATION_DATABLOCK:
        return getattr(scene, "annotation", None)
    return scene.grease_pencil


def annotation_layer_names(scene):
    data = annotation_data(scene)
    return [layer.info for layer in data.layers] if data is not None else []


def _annotation_strokes(scene, name, frame_number):
    data = annotation_data(scene)
    if data is None:
        return None
    for layer in data.layers:
        if layer.info == name:
            frame = _frame_at(layer.frames, frame_number)
            return _legacy_frame_strokes(frame) if frame is not None else []
    return None


def _bezier_polyline(spline):
    pts = list(spline.bezier_points)
    if not pts:
        return []
    steps = max(2, spline.resolution_u + 1)
    segments = list(zip(pts[:-1], pts[1:]))
    if spline.use_cyclic_u and len(pts) > 1:
        segments.append((pts[-1], pts[0]))
    if not segments:
        return [tuple(pts[0].co)]
    out = []
    for a, b in segments:
        seg = interpolate_bezier(a.co, a.handle_right, b.handle_left, b.co, steps)
        if out:
            seg = seg[1:]
        out.extend(tuple(v) for v in seg)
    return out


def _curve_strokes(ob):
    out = []
    for spline in ob.data.splines:
        if spline.type == "BEZIER":
            out.append(_bezier_polyline(spline))
        else:  # POLY and NURBS: the control polygon
            out.append([tuple(p.co)[:3] for p in spline.points])
    return out


def newest_stroke(kind, ob, layer, scene, frame_number):
    """World-space points of the newest stroke a pair refers to.

    kind: 'LAYER' (layer ``layer`` of grease-pencil object ``ob``), 'ANNOTATION' (scene annotation
    layer ``layer``) or 'CURVE' (the last spline of Curve object ``ob``). The newest stroke is the
    last one drawn on the layer's frame shown at ``frame_number``. Returns None when there is no
    stroke; raises StrokeError when the reference itself is wrong.
    """
    if kind == "ANNOTATION":
        strokes = _annotation_strokes(scene, layer, frame_number)
        if strokes is None:
            raise StrokeError("The scene has no annotation layer named '%s'." % layer)
        return strokes[-1] if strokes else None
    if ob is None:
        raise StrokeError("No object is chosen for the stroke.")
    if kind == "CURVE":
        if ob.type != "CURVE":
            raise StrokeError("'%s' is not a Curve object." % ob.name)
        strokes = _curve_strokes(ob)
        return _transform(strokes[-1], ob.matrix_world) if strokes else None
    if not is_gp_object(ob):
        raise StrokeError("'%s' is not a grease-pencil object." % ob.name)
    gp_layer = find_layer(ob.data, layer)
    if gp_layer is None:
        raise StrokeError("'%s' has no layer named '%s'." % (ob.name, layer))
    strokes = _layer_strokes(gp_layer, frame_number)
    if not strokes:
        return None
    return _transform(strokes[-1], layer_world_matrix(ob, gp_layer))


def layer_stroke_count(ob, layer, frame_number):
    gp_layer = find_layer(ob.data, layer) if is_gp_object(ob) else None
    return len(_layer_strokes(gp_layer, frame_number)) if gp_layer is not None else 0


def add_stroke(ob, layer, points_world, frame_number, material_index=0, radius=0.01):
    """Appends a stroke through ``points_world`` to ``layer`` of grease-pencil object ``ob``.

    The stroke goes into the layer's frame at ``frame_number`` (created when missing). Points are
    converted from world space into the layer's space, so reading them back returns them.
    """
    gp_layer = ensure_layer(ob.data, layer)
    inverse = layer_world_matrix(ob, gp_layer).inverted()
    local = [inverse @ Vector(p) for p in points_world]
    flat = array.array("f", [c for v in local for c in v])
    frame = None
    for fr in gp_layer.frames:
        if fr.frame_number == frame_number:
            frame = fr
    if frame is None:
        frame = gp_layer.frames.new(frame_number)
    if GP_V3:
        drawing = frame.drawing
        start = len(drawing.strokes)
        drawing.add_strokes([len(local)])
        offsets = [o.value for o in drawing.curve_offsets]
        total = offsets[-1]
        buf = array.array("f", [0.0]) * (3 * total)
        positions = drawing.attributes["position"].data
        positions.foreach_get("vector", buf)
        buf[3 * offsets[start]:3 * total] = flat
        positions.foreach_set("vector", buf)
        stroke = drawing.strokes[start]
        stroke.material_index = material_index
        for point in stroke.points:
            point.radius = radius
    else:
        stroke = frame.strokes.new()
        stroke.points.add(len(local))
        stroke.points.foreach_set("co", flat)
        stroke.material_index = material_index
        stroke.line_width = max(1, int(radius * 1000))
    return len(local)


def add_annotation_stroke(scene, layer, points_world, frame_number):
    """Appends a stroke to the scene's annotation layer ``layer`` (created with the datablock)."""
    if not ANNOTATION_STROKES_WRITABLE:
        raise StrokeError("Blender %d.%d cannot make annotation strokes from Python; draw them with the "
                          "Annotate tool." % VERSION[:2])
    data = annotation_data(scene)
    if data is None:
        if ANNOTATION_DATABLOCK:
            data = bpy.data.annotations.new("Annotations")
            scene.annotation = data
        else:
            data = bpy.data.grease_pencils.new("Annotations")
            scene.grease_pencil = data
    target = None
    for gp_layer in data.layers:
        if gp_layer.info == layer:
            target = gp_layer
    if target is None:
        target = data.layers.new(layer)
    frame = None
    for fr in target.frames:
        if fr.frame_number == frame_number:
            frame = fr
    if frame is None:
        frame = target.frames.new(frame_number)
    stroke = frame.strokes.new()
    stroke.points.add(len(points_world))
    stroke.points.foreach_set("co", array.array("f", [c for p in points_world for c in p]))
    return len(points_world)


# ------------------------------------------------------------------------------------------------
# Actions and F-curves
# ------------------------------------------------------------------------------------------------


def _channelbag(id_data, action, create):
    from bpy_extras import anim_utils

    ad = id_data.animation_data
    slot = ad.action_slot if ad is not None else None
    if slot is None:
        if not create:
            return None
        slot = action.slots.new(id_type=id_data.id_type, name=id_data.name)
        ad.action_slot = slot
    if create:
        return anim_utils.action_ensure_channelbag_for_slot(action, slot)
    return anim_utils.action_get_channelbag_for_slot(action, slot)


def assign_action(id_data, action):
    """Makes ``action`` the active action of ``id_data`` (slot included where actions have slots)."""
    ad = id_data.animation_data or id_data.animation_data_create()
    ad.action = action
    if LAYERED_ACTIONS and ad.action_slot is None:
        _channelbag(id_data, action, create=True)


def fcurves_of(id_data, action):
    """The F-curve collection of ``action`` as it animates ``id_data`` (may be empty, never None)."""
    if not LAYERED_ACTIONS:
        return action.fcurves
    bag = _channelbag(id_data, action, create=False)
    return bag.fcurves if bag is not None else ()


def new_fcurve(id_data, action, data_path):
    if not LAYERED_ACTIONS:
        return action.fcurves.new(data_path)
    return _channelbag(id_data, action, create=True).fcurves.new(data_path)


def remove_fcurve(id_data, action, fcurve):
    if not LAYERED_ACTIONS:
        action.fcurves.remove(fcurve)
    else:
        _channelbag(id_data, action, create=False).fcurves.remove(fcurve)


# ------------------------------------------------------------------------------------------------
# Modifiers
# ------------------------------------------------------------------------------------------------


def move_modifier_first(ob, modifier):
    index = list(ob.modifiers).index(modifier)
    if index == 0:
        return
    if hasattr(ob.modifiers, "move"):
        ob.modifiers.move(index, 0)
        return
    with bpy.context.temp_override(object=ob, active_object=ob):
        bpy.ops.object.modifier_move_to_index(modifier=modifier.name, index=0)
