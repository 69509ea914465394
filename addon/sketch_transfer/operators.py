# SPDX-License-Identifier: GPL-3.0-or-later
"""Operators of the Sketch Transfer panel (``sketch_transfer.<verb>``).

Every operator is undoable and reports a failure as one sentence with ``{'CANCELLED'}``. Bind and
Bake run as modal operators when invoked from the UI: the work goes in slices on a timer, with a
progress bar and a status-bar text, and Esc cancels, leaving everything as it was. Run from a script
(``EXEC_DEFAULT``) they finish before returning.
"""

import time

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty
from bpy.types import Operator
from mathutils import Vector

from . import blender_versions, bridge, targets
from .bridge import export_blender
from .properties import free_layer_name, pair_color, pair_layer_name, unique_name

SKETCH_OBJECT_NAME = "Sketch Transfer Sketches"


def _settings(context):
    """The active target's settings (targets.py)."""
    return bridge.settings_of(context.scene)


def _active_pair(context):
    settings = _settings(context)
    i = settings.active_pair_index
    return settings.pairs[i] if 0 <= i < len(settings.pairs) else None


class _PairOperator:
    @classmethod
    def poll(cls, context):
        return _active_pair(context) is not None


class SKETCH_TRANSFER_OT_pair_add(Operator):
    """Add a sketch pair"""

    bl_idname = "sketch_transfer.pair_add"
    bl_label = "Add Sketch Pair"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = _settings(context)
        pair = add_pair(settings)
        active = context.active_object
        if active is not None and active.type == "MESH" and active != settings.target:
            pair.source = active
        return {"FINISHED"}


def free_pair_name(settings, name):
    """``name`` made unique among the pairs (``name.001``, ...)."""
    return unique_name(name, {p.name for p in settings.pairs})


def add_pair(settings, name=None):
    """Appends a pair with a unique name and its own stroke colour; makes it active."""
    taken = {p.name for p in settings.pairs}
    serial = settings.next_serial
    settings.next_serial += 1
    if name is None:
        n = len(settings.pairs) + 1
        name = "Pair %d" % n
        while name in taken:
            n += 1
            name = "Pair %d" % n
    pair = settings.pairs.add()
    pair.name = name
    pair.serial = serial
    pair.material = blender_versions.new_stroke_material("Sketch Transfer %s" % name, pair_color(serial))
    settings.active_pair_index = len(settings.pairs) - 1
    return pair


class SKETCH_TRANSFER_OT_pair_remove(_PairOperator, Operator):
    """Remove the active sketch pair (its strokes stay where they were drawn)"""

    bl_idname = "sketch_transfer.pair_remove"
    bl_label = "Remove Sketch Pair"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = _settings(context)
        settings.pairs.remove(settings.active_pair_index)
        settings.active_pair_index = min(settings.active_pair_index, len(settings.pairs) - 1)
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_pair_move(_PairOperator, Operator):
    """Move the active sketch pair up or down the list"""

    bl_idname = "sketch_transfer.pair_move"
    bl_label = "Move Sketch Pair"
    bl_options = {"REGISTER", "UNDO"}

    direction: EnumProperty(items=(("UP", "Up", ""), ("DOWN", "Down", "")))

    def execute(self, context):
        settings = _settings(context)
        i = settings.active_pair_index
        j = i - 1 if self.direction == "UP" else i + 1
        if 0 <= j < len(settings.pairs):
            settings.pairs.move(i, j)
            settings.active_pair_index = j
        return {"FINISHED"}


def _write_stroke(scene, pair, which, points):
    """Writes world-space ``points`` as the newest stroke the pair reads for ``which``."""
    ref = getattr(pair, which + "_stroke")
    rest = bridge.settings_of(scene).rest_frame
    if ref.kind == "LAYER" and blender_versions.is_gp_object(ref.object):
        slot = blender_versions.material_slot(ref.object, pair.material) if pair.material is not None else 0
        blender_versions.add_stroke(ref.object, ref.layer, points, rest, slot)
    elif ref.kind == "ANNOTATION":
        blender_versions.add_annotation_stroke(scene, ref.layer, points, rest)
    else:
        raise bridge.BridgeError("The %s stroke of pair '%s' is a Curve object: reverse its spline in Edit Mode "
                                 "(Segments > Switch Direction)." % (which, pair.name))


class SKETCH_TRANSFER_OT_stroke_reverse(_PairOperator, Operator):
    """Reverse a stroke of the active pair (drawn the wrong way): its points, last first, become its newest stroke"""

    bl_idname = "sketch_transfer.stroke_reverse"
    bl_label = "Reverse Stroke"
    bl_options = {"REGISTER", "UNDO"}

    which: EnumProperty(items=(("SOURCE", "Source", "The source stroke"), ("TARGET", "Target", "The target stroke")))

    def execute(self, context):
        pair = _active_pair(context)
        which = self.which.lower()
        try:
            points = bridge.read_stroke(context.scene, pair, which)
            _write_stroke(context.scene, pair, which, list(reversed(points)))
        except (bridge.BridgeError, RuntimeError) as e:
            self.report({"ERROR"}, str(e).strip())
            return {"CANCELLED"}
        self.report({"INFO"}, "Reversed the %s stroke of pair '%s' (%d points)." % (which, pair.name, len(points)))
        return {"FINISHED"}


_COPIED = ("source", "auto_source_radius", "source_radius", "auto_target_radius", "target_radius", "source_plane",
           "target_plane", "weight", "auto_scale", "scale", "rotation", "mute", "show_overlay")


def copy_pair(context, original, name, transform=None):
    """A copy of ``original`` named ``name`` right after it: settings, keys and strokes (drawn again
    on the copy's own layers). ``transform(which, points)`` may change the stroke points first."""
    scene = context.scene
    settings = _settings(context)
    strokes = {}
    for which in ("source", "target"):
        try:
            strokes[which] = bridge.read_stroke(scene, original, which)
        except bridge.BridgeError:
            strokes[which] = None  # not drawn yet: the copy has none either
        if strokes[which] is not None and transform is not None:
            strokes[which] = transform(which, strokes[which])
    index = settings.active_pair_index
    pair = add_pair(settings, free_pair_name(settings, name))
    for attr in _COPIED:
        setattr(pair, attr, getattr(original, attr))
    for k in original.keys:
        key = pair.keys.add()
        key.at, key.weight, key.scale = k.at, k.weight, k.scale
    for which in ("source", "target"):
        src_ref, ref = getattr(original, which + "_stroke"), getattr(pair, which + "_stroke")
        ref.placement, ref.has_view, ref.view = src_ref.placement, src_ref.has_view, src_ref.view
        if strokes[which] is None:
            continue
        if src_ref.kind == "LAYER" or transform is not None:
            ob, layer, slot = stroke_layer(scene, pair, which)
            blender_versions.add_stroke(ob, blender_versions.layer_name(layer), strokes[which],
                                        settings.rest_frame, slot)
        else:  # an annotation layer or a curve: the copy reads the same one
            ref.kind, ref.object, ref.layer, ref.owned = src_ref.kind, src_ref.object, src_ref.layer, False
    settings.pairs.move(len(settings.pairs) - 1, index + 1)
    settings.active_pair_index = index + 1
    return settings.pairs[index + 1]


class SKETCH_TRANSFER_OT_pair_duplicate(_PairOperator, Operator):
    """Duplicate the active pair: its settings, keys and strokes (drawn again on the copy's own layers)"""

    bl_idname = "sketch_transfer.pair_duplicate"
    bl_label = "Duplicate Sketch Pair"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        copy_pair(context, _active_pair(context), _active_pair(context).name)
        return {"FINISHED"}


_SIDES = (("left", "right"), ("Left", "Right"), ("LEFT", "RIGHT"), ("front", "back"), ("Front", "Back"))


def mirrored_name(name):
    """'front left leg' -> 'front right leg'; a name without a side gets ' mirror'."""
    for a, b in _SIDES:
        if a in name:
            return name.replace(a, b)
        if b in name:
            return name.replace(b, a)
    return name + " mirror"


class SKETCH_TRANSFER_OT_pair_mirror(_PairOperator, Operator):
    """Add the opposite side's pair: the strokes mirrored across a plane of each object (local axis = 0)"""

    bl_idname = "sketch_transfer.pair_mirror"
    bl_label = "Mirror Sketch Pair"
    bl_options = {"REGISTER", "UNDO"}

    axis: EnumProperty(name="Axis", default="X",
                       items=(("X", "X", "Across each object's local YZ plane"),
                              ("Y", "Y", "Across each object's local XZ plane"),
                              ("Z", "Z", "Across each object's local XY plane")))

    def execute(self, context):
        original = _active_pair(context)
        target = _settings(context).target
        meshes = {"source": original.source, "target": target}
        if meshes["source"] is None or target is None:
            self.report({"ERROR"}, "Pair '%s' needs its source and the target to mirror across them." % original.name)
            return {"CANCELLED"}
        a = "XYZ".index(self.axis)

        def mirror(which, points):
            m = meshes[which].matrix_world
            inv = m.inverted()
            out = []
            for p in points:
                q = inv @ Vector(p)
                q[a] = -q[a]
                out.append(tuple(m @ q))
            return out

        pair = copy_pair(context, original, mirrored_name(original.name), mirror)
        for which in ("source", "target"):  # a view direction mirrors too
            ref = getattr(pair, which + "_stroke")
            if ref.has_view:
                m3 = meshes[which].matrix_world.to_3x3()
                d = m3.inverted() @ Vector(ref.view)
                d[a] = -d[a]
                ref.view = m3 @ d
        self.report({"INFO"}, "Added pair '%s', mirrored across %s." % (pair.name, self.axis))
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_key_add(_PairOperator, Operator):
    """Add a weight / scale key along the target stroke of the active pair"""

    bl_idname = "sketch_transfer.key_add"
    bl_label = "Add Stroke Key"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        pair = _active_pair(context)
        key = pair.keys.add()
        key.at = 0.0 if len(pair.keys) == 1 else 1.0
        pair.active_key_index = len(pair.keys) - 1
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_key_remove(_PairOperator, Operator):
    """Remove the active stroke key"""

    bl_idname = "sketch_transfer.key_remove"
    bl_label = "Remove Stroke Key"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        pair = _active_pair(context)
        return pair is not None and 0 <= pair.active_key_index < len(pair.keys)

    def execute(self, context):
        pair = _active_pair(context)
        pair.keys.remove(pair.active_key_index)
        pair.active_key_index = min(pair.active_key_index, len(pair.keys) - 1)
        return {"FINISHED"}


def ensure_sketch_object(scene):
    """The scene's grease-pencil object for drawn strokes (made, at the origin, when missing)."""
    settings = scene.sketch_transfer
    ob = settings.sketch_object
    if ob is None or not blender_versions.is_gp_object(ob) or ob.name not in scene.objects:
        ob = blender_versions.new_gp_object(SKETCH_OBJECT_NAME, scene.collection)
        settings.sketch_object = ob
    return ob


def stroke_layer(scene, pair, which):
    """The pair's own layer for ``which`` ('source'/'target') and the pair's material slot; points
    the pair's stroke reference at that layer.

    The layer is the one the pair already owns, else a new one: a layer of the same name left by a
    removed pair (strokes stay where they were drawn) is never taken over, or its old strokes would
    be the new pair's.
    """
    ob = ensure_sketch_object(scene)
    ref = getattr(pair, which + "_stroke")
    layer = None
    if ref.owned and ref.kind == "LAYER" and ref.object == ob:
        layer = blender_versions.find_layer(ob.data, ref.layer)
    if layer is None:
        layer = blender_versions.new_layer(ob.data, free_layer_name(ob.data, pair_layer_name(pair.name, which)))
    if pair.material is None:
        pair.material = blender_versions.new_stroke_material("Sketch Transfer %s" % pair.name,
                                                             pair_color(pair.serial))
    slot = blender_versions.material_slot(ob, pair.material)
    ref.kind = "LAYER"
    ref.object = ob
    ref.layer = blender_versions.layer_name(layer)
    ref.owned = True
    return ob, layer, slot


class SKETCH_TRANSFER_OT_draw_stroke(_PairOperator, Operator):
    """Draw this stroke: grease-pencil draw mode on the pair's own layer, placed on surfaces"""

    bl_idname = "sketch_transfer.draw_stroke"
    bl_label = "Draw Stroke"
    bl_options = {"REGISTER", "UNDO"}

    which: EnumProperty(items=(("SOURCE", "Source", "The stroke on the source mesh"),
                               ("TARGET", "Target", "The stroke on the target mesh")))

    def execute(self, context):
        pair = _active_pair(context)
        which = self.which.lower()
        mesh_ob = pair.source if which == "source" else _settings(context).target
        if mesh_ob is None:
            self.report({"ERROR"}, "Choose the %s mesh of pair '%s' before drawing on it." % (which, pair.name))
            return {"CANCELLED"}
        scene = context.scene
        rest = bridge.settings_of(scene).rest_frame
        if scene.frame_current != rest:
            scene.frame_set(rest)  # strokes are drawn on the rest pose
        ob, layer, slot = stroke_layer(scene, pair, which)
        ref = getattr(pair, which + "_stroke")
        area = context.area if context.area is not None and context.area.type == "VIEW_3D" else None
        in_view = area is not None and context.region_data is not None
        ref.has_view = in_view
        if in_view:
            ref.view = _view_direction(context.region_data)
        # A Draw pressed while another one waits for its stroke: keep what was there before the first.
        earlier = [k for k in _DRAW_SESSIONS if k[0] == scene.name]
        saved = _DRAW_SESSIONS[earlier[0]]["saved"] if earlier else None
        try:
            changed = blender_versions.enter_draw_mode(context, ob, layer, slot, surface_object=mesh_ob)
        except RuntimeError as e:
            self.report({"ERROR"}, "Cannot enter grease-pencil draw mode: %s" % str(e).strip())
            return {"CANCELLED"}
        for k in earlier:
            del _DRAW_SESSIONS[k]
        # after entering draw mode: the watcher drops sessions outside it
        self._key = (scene.name, pair.serial, which)
        _DRAW_SESSIONS[self._key] = {
            "area": area.as_pointer() if in_view else None, "sketch": ob.name, "saved": saved or changed,
            "count": blender_versions.layer_stroke_count(ob, ref.layer, rest)}
        self.report({"INFO"}, "Draw the %s stroke of pair '%s' on '%s' (frame %d): one stroke, then the panel "
                    "returns to object mode." % (which, pair.name, mesh_ob.name, rest))
        return {"FINISHED"}

    # From the UI the operator then waits, passing every event on, until the stroke has landed:
    # leaving draw mode from a modal operator's event is safe, where a depsgraph handler (inside
    # grease pencil's own draw operator) is not, and a timer registered from a handler or another
    # timer does not run in Blender 3.4.
    def invoke(self, context, event):
        result = self.execute(context)
        if "FINISHED" not in result:
            return result
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _stop(self, context):
        context.window_manager.event_timer_remove(self._timer)

    def modal(self, context, event):
        if any(k == self._key for k, _ in _FINISHED_DRAWS):
            self._stop(context)
            finish_draws()
            return {"FINISHED"}
        if self._key not in _DRAW_SESSIONS:  # the user left draw mode, or pressed another Draw
            self._stop(context)
            return {"CANCELLED"}
        return {"PASS_THROUGH"}


def _view_direction(region_3d):
    return region_3d.view_rotation @ Vector((0.0, 0.0, -1.0))


# Strokes being drawn after a Draw button: (scene name, pair serial, 'source'/'target') ->
# {"area": pointer of the 3D view the button was pressed in (None: not pressed in a 3D view),
#  "sketch": the grease-pencil object, "saved": what enter_draw_mode changed, "count": strokes on the layer}.
_DRAW_SESSIONS = {}
# Sessions whose stroke has landed: (scene name, session), for finish_draws() (called by the Draw
# operator's modal step; no mode change inside the depsgraph handler that notices the stroke).
_FINISHED_DRAWS = []


def _region_3d_of(area_pointer):
    if area_pointer is None:
        return None
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.as_pointer() == area_pointer and area.type == "VIEW_3D":
                return area.spaces.active.region_3d
    return None


def finish_draws():
    """Leaves draw mode after a Draw button's stroke and puts back what Draw changed."""
    while _FINISHED_DRAWS:
        key, session = _FINISHED_DRAWS.pop(0)
        scene = bpy.data.scenes.get(key[0])
        if scene is None:
            continue
        window = next((w for w in bpy.context.window_manager.windows if w.scene == scene), None)
        view_layer = window.view_layer if window is not None else bpy.context.view_layer
        blender_versions.leave_draw_mode(scene, view_layer, bpy.data.objects.get(session["sketch"]),
                                         session["saved"], window)


def pending_draws():
    """True while a Draw button waits for its stroke, or for its timer to leave draw mode."""
    return bool(_DRAW_SESSIONS or _FINISHED_DRAWS)


def _restore_tool_settings(scene, saved):
    tool_settings = scene.tool_settings
    tool_settings.gpencil_stroke_placement_view3d = saved["placement"]
    if "project_only_selected" in saved:
        tool_settings.use_gpencil_project_only_selected = saved["project_only_selected"]


@bpy.app.handlers.persistent
def watch_new_strokes(scene, depsgraph=None):
    """When a new stroke lands on a layer a Draw button opened, store the direction of the view it
    was drawn in (the user may have turned the view since pressing the button), then go back to
    object mode with the tool settings, selection and active object as before the button."""
    if not _DRAW_SESSIONS:
        return
    settings = getattr(scene, "sketch_transfer", None)
    for key, session in list(_DRAW_SESSIONS.items()):
        scene_name, serial, which = key
        if scene_name != scene.name:
            continue
        pair = next((p for p in settings.pairs if p.serial == serial), None) if settings else None
        ref = getattr(pair, which + "_stroke") if pair is not None else None
        if ref is None or ref.kind != "LAYER" or not blender_versions.in_draw_mode(ref.object):
            del _DRAW_SESSIONS[key]  # the pair is gone or the user left draw mode
            _restore_tool_settings(scene, session["saved"])
            continue
        count = blender_versions.layer_stroke_count(ref.object, ref.layer, settings.rest_frame)
        if count == session["count"]:
            continue
        session["count"] = count
        region_3d = _region_3d_of(session["area"])
        if region_3d is not None:
            view = _view_direction(region_3d)
            if (view - Vector(ref.view)).length > 1e-6 or not ref.has_view:
                ref.view = view
                ref.has_view = True
        del _DRAW_SESSIONS[key]
        _FINISHED_DRAWS.append((key, session))


def register_handlers():
    if watch_new_strokes not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(watch_new_strokes)


def unregister_handlers():
    _DRAW_SESSIONS.clear()
    _FINISHED_DRAWS.clear()
    if watch_new_strokes in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(watch_new_strokes)


class _JobOperator:
    """Runs a bridge job: synchronously from scripts, in timer slices with Esc from the UI."""

    _timer = None
    _job = None
    _steps = None

    def make_job(self, context, threaded):
        raise NotImplementedError

    def finish(self, context, summary):
        """Reports the result; may return {'CANCELLED'} when the last step failed."""
        raise NotImplementedError

    def execute(self, context):
        try:
            job = self.make_job(context, threaded=False)
            summary = job.run()
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        except bridge.Cancelled:
            self.report({"WARNING"}, "Cancelled; nothing was changed.")
            return {"CANCELLED"}
        return self.finish(context, summary) or {"FINISHED"}

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        try:
            self._job = self.make_job(context, threaded=True)
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._steps = self._job.steps()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.02, window=context.window)
        wm.progress_begin(0, 1000)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        if self._steps is not None:
            self._steps.close()  # unwinds the job: restores the frame, drops partial results
            self._steps = None

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
            self._end(context)
            self.report({"WARNING"}, "Cancelled; nothing was changed.")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        deadline = time.perf_counter() + 0.1
        try:
            while time.perf_counter() < deadline:
                fraction, text = next(self._steps)
                context.window_manager.progress_update(int(1000 * fraction))
                if context.workspace is not None:
                    context.workspace.status_text_set("%s: %s (%d%%) - Esc to cancel"
                                                      % (self.bl_label, text, int(100 * fraction)))
        except StopIteration:
            summary = self._job.summary
            self._steps = None
            self._end(context)
            return self.finish(context, summary) or {"FINISHED"}
        except bridge.Cancelled:
            self._end(context)
            self.report({"WARNING"}, "Cancelled; nothing was changed.")
            return {"CANCELLED"}
        except bridge.BridgeError as e:
            self._end(context)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if context.area is not None:
            context.area.tag_redraw()
        return {"RUNNING_MODAL"}


class SKETCH_TRANSFER_OT_bind(_JobOperator, Operator):
    """Bind the target to the sources through the sketch pairs (only when an input changed)"""

    bl_idname = "sketch_transfer.bind"
    bl_label = "Bind"
    bl_options = {"REGISTER", "UNDO"}

    force: BoolProperty(name="Force", default=False, description="Bind again even if nothing changed")

    def make_job(self, context, threaded):
        return bridge.BindJob(context.scene, force=self.force, threaded=threaded)

    def finish(self, context, summary):
        bound = summary["bound"]
        info = bound.info
        if summary["rebound"]:
            following = info.get("followed_vertex_count", 0) + info.get("rigid_vertex_count", 0)
            self.report({"INFO"}, "Bound: %d of %d target vertices covered by %d pair(s)%s."
                        % (info.get("covered_vertex_count", 0), info.get("target_vertex_count", 0),
                           info.get("pair_count", 0),
                           "; %d uncovered ones follow their neighbours" % following if following else ""))
            for rec in bound.diagnostics:
                for warning in rec["warnings"]:
                    self.report({"WARNING"}, "Pair '%s': %s" % (rec["name"], warning))
        else:
            self.report({"INFO"}, "The binding is up to date.")


class SKETCH_TRANSFER_OT_bake(_JobOperator, Operator):
    """Compute every output frame and store them on the target (replaces the previous bake)"""

    bl_idname = "sketch_transfer.bake"
    bl_label = "Bake"
    bl_options = {"REGISTER", "UNDO"}

    def make_job(self, context, threaded):
        return bridge.BakeJob(context.scene, threaded=threaded)

    def finish(self, context, summary):
        self.report({"INFO"}, "Baked %d frames (%d key frames)." % (summary["frames"], summary["keys"]))
        for warning in summary.get("warnings", []):
            self.report({"WARNING"}, warning)


class SKETCH_TRANSFER_OT_preview(_JobOperator, Operator):
    """Show the transfer live on the target while scrubbing, without baking (toggle)"""

    bl_idname = "sketch_transfer.preview"
    bl_label = "Preview"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        if bridge.preview_stop(context.scene):
            return {"FINISHED"}
        return _JobOperator.execute(self, context)

    def invoke(self, context, event):
        if bridge.preview_stop(context.scene):
            return {"FINISHED"}
        return _JobOperator.invoke(self, context, event)  # binds first (modal) when needed

    def make_job(self, context, threaded):
        return bridge.BindJob(context.scene, threaded=threaded)

    def finish(self, context, summary):
        try:
            bridge.preview_start(context.scene)
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return None


class SKETCH_TRANSFER_OT_clear(Operator):
    """Remove the bake and the preview from the target (only what Sketch Transfer made)"""

    bl_idname = "sketch_transfer.clear"
    bl_label = "Clear Bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ob = _settings(context).target
        if ob is None or ob.type != "MESH":
            self.report({"ERROR"}, "Choose the target mesh whose bake should be cleared.")
            return {"CANCELLED"}
        bridge.preview_stop(context.scene)
        if not bridge.clear_bake(ob):
            self.report({"INFO"}, "'%s' has no bake to clear." % ob.name)
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_export_obj(Operator):
    """Write the target at every frame of the range as an OBJ sequence"""

    bl_idname = "sketch_transfer.export_obj"
    bl_label = "Export OBJ Sequence"
    bl_options = {"REGISTER"}  # an export changes no data: no undo step

    directory: StringProperty(subtype="DIR_PATH")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        ob = _settings(context).target
        if ob is None or ob.type != "MESH":
            self.report({"ERROR"}, "Choose the target mesh to export.")
            return {"CANCELLED"}
        if not self.directory:
            self.report({"ERROR"}, "Choose a folder for the OBJ sequence.")
            return {"CANCELLED"}
        try:
            paths = bridge.export_obj_sequence(context.scene, ob, self.directory)
        except OSError as e:
            where = " (%s)" % e.filename if e.filename else ""
            self.report({"ERROR"}, "Cannot write the OBJ sequence: %s%s; nothing was written." % (e.strerror, where))
            return {"CANCELLED"}
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Wrote %d OBJ files to %s." % (len(paths), self.directory))
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_export_fbx(Operator):
    """Export the target with its baked shape keys and their animation as FBX"""

    bl_idname = "sketch_transfer.export_fbx"
    bl_label = "Export FBX"
    bl_options = {"REGISTER"}  # an export changes no data: no undo step

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.fbx", options={"HIDDEN"})
    made_for: StringProperty(options={"HIDDEN"})  # the target the remembered filepath was suggested for

    def invoke(self, context, event):
        ob = _settings(context).target
        name = ob.name if ob else ""
        self.filepath = export_blender.suggested_path(self.filepath, self.made_for, name, ".fbx")
        self.made_for = name
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        ob = _settings(context).target
        if ob is None or ob.type != "MESH":
            self.report({"ERROR"}, "Choose the target mesh to export.")
            return {"CANCELLED"}
        if not self.filepath:
            self.report({"ERROR"}, "Choose a file to export to.")
            return {"CANCELLED"}
        try:
            bridge.export_fbx(context.scene, ob, bpy.path.ensure_ext(self.filepath, ".fbx"))
        except (bridge.BridgeError, RuntimeError) as e:
            self.report({"ERROR"}, str(e).strip())
            return {"CANCELLED"}
        return {"FINISHED"}


def remove_target(scene, index):
    """Removes target ``index`` (into targets.slots) of ``scene``: its preview stops and its binding is
    dropped; its bake stays on its mesh. The other targets' keys are not touched."""
    groups = targets.slots(scene)
    if scene.name in targets._PINNED:
        raise bridge.BridgeError("A bind or bake is running in this scene: let it finish or press Esc first.")
    if len(groups) == 1:
        raise bridge.BridgeError("The scene's only target cannot be removed: choose another mesh as its Target "
                                 "instead.")
    with targets.pinned(scene, groups[index].uid):
        bridge.preview_stop(scene)
        bridge.forget(scene)
    del groups
    targets.remove(scene, index)


class SKETCH_TRANSFER_OT_target_add(Operator):
    """Add a target to the scene, with its own pairs, options, bind and bake (the active mesh, when it is no target yet)"""

    bl_idname = "sketch_transfer.target_add"
    bl_label = "Add Target"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        scene = context.scene
        ob = context.active_object
        taken = {g.target for g in targets.slots(scene)}
        sources = {p.source for g in targets.slots(scene) for p in g.pairs}
        use = ob is not None and ob.type == "MESH" and ob not in taken and ob not in sources
        targets.add(scene, ob if use else None)
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_target_remove(Operator):
    """Remove the active target and its pairs from the scene (its bake stays on the mesh: Clear Bake removes it)"""

    bl_idname = "sketch_transfer.target_remove"
    bl_label = "Remove Target"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return hasattr(context.scene, "sketch_transfer") and len(context.scene.sketch_transfer.targets) > 0

    def execute(self, context):
        try:
            remove_target(context.scene, targets.active_index(context.scene))
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class SKETCH_TRANSFER_OT_target_select(Operator):
    """Work on this target in the panel (the others keep their pairs, bind, preview and bake)"""

    bl_idname = "sketch_transfer.target_select"
    bl_label = "Select Target"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Target", min=0, description="Index of the target, the first one 0")

    def execute(self, context):
        scene = context.scene
        if not 0 <= self.index < len(targets.slots(scene)):
            self.report({"ERROR"}, "The scene has %d target(s), not %d." % (len(targets.slots(scene)), self.index + 1))
            return {"CANCELLED"}
        targets.select(scene, self.index)
        return {"FINISHED"}


classes = (
    SKETCH_TRANSFER_OT_target_add,
    SKETCH_TRANSFER_OT_target_remove,
    SKETCH_TRANSFER_OT_target_select,
    SKETCH_TRANSFER_OT_pair_add,
    SKETCH_TRANSFER_OT_pair_remove,
    SKETCH_TRANSFER_OT_pair_move,
    SKETCH_TRANSFER_OT_pair_duplicate,
    SKETCH_TRANSFER_OT_pair_mirror,
    SKETCH_TRANSFER_OT_stroke_reverse,
    SKETCH_TRANSFER_OT_key_add,
    SKETCH_TRANSFER_OT_key_remove,
    SKETCH_TRANSFER_OT_draw_stroke,
    SKETCH_TRANSFER_OT_bind,
    SKETCH_TRANSFER_OT_bake,
    SKETCH_TRANSFER_OT_preview,
    SKETCH_TRANSFER_OT_clear,
    SKETCH_TRANSFER_OT_export_obj,
    SKETCH_TRANSFER_OT_export_fbx,
)
