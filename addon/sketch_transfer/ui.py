# SPDX-License-Identifier: GPL-3.0-or-later
"""The "Sketch Transfer" tab of the 3D viewport's sidebar.

Drawing reads only what a bind or a change already computed (the bind's diagnostics, the kept
stale check): nothing is hashed or recomputed on a redraw.
"""

import textwrap

from bpy.types import Panel, UIList

from . import blender_versions, bridge, properties, targets


def _settings(context):
    """The active target's settings (targets.py)."""
    return bridge.settings_of(context.scene)


def draw_targets(layout, context):
    """The scene's targets (a button each, the active one pressed, when there are several), the
    active one's Target field, and + / - to add or remove a target."""
    scene = context.scene
    groups = targets.slots(scene)
    active = targets.active_index(scene)
    if len(groups) > 1:
        col = layout.column(align=True)
        for k, group in enumerate(groups):
            baked = group.target is not None and bridge.bake_record(group.target)
            op = col.operator("sketch_transfer.target_select", text=targets.label(group, k),
                              icon="SHAPEKEY_DATA" if baked else "MESH_DATA", depress=(k == active))
            op.index = k
    row = layout.row(align=True)
    row.prop(groups[active], "target")
    row.operator("sketch_transfer.target_add", icon="ADD", text="")
    row.operator("sketch_transfer.target_remove", icon="REMOVE", text="")


def _active_pair(settings):
    i = settings.active_pair_index
    return settings.pairs[i] if 0 <= i < len(settings.pairs) else None


def wrapped(layout, context, text, icon="NONE"):
    """``text`` as labels of lines that fit the region's width (the sidebar is narrow: about 35
    characters at its default width); the icon on the first line only."""
    region = context.region
    width = region.width if region is not None else 300
    scale = context.preferences.system.ui_scale if context.preferences is not None else 1.0
    chars = max(14, int((width - 64 * scale) / (7.4 * scale)))  # measured: 3.4's default font and sidebar
    col = layout.column(align=True)
    for i, line in enumerate(textwrap.wrap(text, chars) or [""]):
        col.label(text=line, icon=icon if i == 0 else "BLANK1" if icon != "NONE" else "NONE")
    return col


def pair_report(scene, pair):
    """The last bind's diagnostics of ``pair`` (by name), or None when not bound with it."""
    bound = bridge.cached(scene)
    if bound is None:
        return None
    return next((d for d in bound.diagnostics if d["name"] == pair.name), None)


class SKETCH_TRANSFER_UL_pairs(UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        if item.material is not None and item.material.is_grease_pencil:
            sub = row.row()
            sub.ui_units_x = 1.2
            sub.prop(item.material.grease_pencil, "color", text="")
        row.prop(item, "name", text="", emboss=False)
        if item.source is None:  # the source itself shows under Active Pair (no room at the default width)
            row.label(text="", icon="QUESTION")
        rec = pair_report(context.scene, item)
        if rec is not None and not rec["ok"]:
            row.label(text="", icon="ERROR")  # the Active Pair's Bind Report says what
        row.prop(item, "solo", text="", icon="SOLO_ON" if item.solo else "SOLO_OFF", emboss=False)
        row.prop(item, "mute", text="", icon="CHECKBOX_DEHLT" if item.mute else "CHECKBOX_HLT", emboss=False)


class SKETCH_TRANSFER_UL_keys(UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)  # no labels: at the default sidebar width they would hide the values
        row.prop(item, "at", text="")
        row.prop(item, "weight", text="")
        row.prop(item, "scale", text="")


class _SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Sketch Transfer"


class SKETCH_TRANSFER_PT_main(_SidebarPanel, Panel):
    bl_label = "Sketch Transfer"

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        settings = _settings(context)
        draw_targets(layout, context)
        status = layout.box()
        reason = bridge.stale_reason_for_drawing(scene)
        bound = bridge.cached(scene)
        if reason is None:
            info = bound.info
            col = status.column(align=True)
            col.label(text="Bound", icon="CHECKMARK")
            wrapped(col, context, transfer_line(bound, settings), icon="BLANK1")
            wrapped(col, context, "%d of %d vertices covered" % (info.get("covered_vertex_count", 0),
                                                                 info.get("target_vertex_count", 0)), icon="BLANK1")
            problems = sum(1 for d in bound.diagnostics if not d["ok"])
            if problems:
                wrapped(col, context, "%d pair(s) with warnings" % problems, icon="ERROR")
            for warning in bound.warnings:
                wrapped(status, context, warning, icon="INFO")
        else:
            wrapped(status, context, reason, icon="INFO" if bound is None else "ERROR")
        error = bridge.preview_error(scene)
        if error:
            wrapped(status, context, "Preview stopped: %s" % error, icon="ERROR")
        rec = bridge.bake_record(settings.target) if settings.target is not None else None
        if rec:
            wrapped(status, context, "Baked: %d frames (%s)" % (len(rec.get("times", [])), rec.get("mode", "").lower()),
                    icon="SHAPEKEY_DATA")
            stale = bridge.stale_bake_for_drawing(scene, rec)
            if stale:
                wrapped(status, context, stale, icon="ERROR")
        row = layout.row(align=True)
        row.prop(settings, "show_overlay", icon="OVERLAY")
        sub = row.row(align=True)
        sub.active = settings.show_overlay
        sub.prop(settings, "show_ghost", icon="GHOST_ENABLED")
        row = layout.row(align=True)
        row.operator("sketch_transfer.bind", icon="LINKED")
        row.operator("sketch_transfer.preview", icon="PLAY", depress=bridge.preview_active(scene))
        row = layout.row(align=True)
        row.operator("sketch_transfer.bake", icon="REC")
        row.operator("sketch_transfer.clear", icon="TRASH")


class SKETCH_TRANSFER_PT_pairs(_SidebarPanel, Panel):
    bl_label = "Sketch Pairs"
    bl_parent_id = "SKETCH_TRANSFER_PT_main"

    def draw(self, context):
        layout = self.layout
        settings = _settings(context)
        row = layout.row()
        row.template_list("SKETCH_TRANSFER_UL_pairs", "", settings, "pairs", settings, "active_pair_index", rows=3)
        col = row.column(align=True)
        col.operator("sketch_transfer.pair_add", icon="ADD", text="")
        col.operator("sketch_transfer.pair_remove", icon="REMOVE", text="")
        col.operator("sketch_transfer.pair_duplicate", icon="DUPLICATE", text="")
        col.operator("sketch_transfer.pair_mirror", icon="MOD_MIRROR", text="")
        col.separator()
        col.operator("sketch_transfer.pair_move", icon="TRIA_UP", text="").direction = "UP"
        col.operator("sketch_transfer.pair_move", icon="TRIA_DOWN", text="").direction = "DOWN"


def _draw_stroke(layout, context, pair, which):
    ref = getattr(pair, which + "_stroke")
    box = layout.box()
    header = box.row()
    header.label(text="%s Stroke" % which.capitalize())
    op = header.operator("sketch_transfer.draw_stroke", text="Draw", icon="GREASEPENCIL")
    op.which = which.upper()
    header.operator("sketch_transfer.stroke_reverse", text="", icon="ARROW_LEFTRIGHT").which = which.upper()
    box.prop(ref, "kind", text="From")
    if ref.kind == "ANNOTATION":
        data = blender_versions.annotation_data(context.scene)
        if data is not None:
            box.prop_search(ref, "layer", data, "layers", text="Layer")
        else:
            box.label(text="The scene has no annotations yet")
    else:
        box.prop(ref, "object")
        if ref.kind == "LAYER" and blender_versions.is_gp_object(ref.object):
            box.prop_search(ref, "layer", ref.object.data, "layers", text="Layer")
    box.prop(ref, "placement", expand=True)
    if ref.has_view:
        v = ref.view
        box.label(text="View direction (%.2f, %.2f, %.2f)" % (v[0], v[1], v[2]), icon="VIEW_CAMERA")
    elif ref.placement == "INSIDE":
        box.label(text="No view stored: placed along the surface normal", icon="NORMALS_FACE")


class SKETCH_TRANSFER_PT_pair(_SidebarPanel, Panel):
    bl_label = "Active Pair"
    bl_parent_id = "SKETCH_TRANSFER_PT_main"

    @classmethod
    def poll(cls, context):
        return _active_pair(_settings(context)) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        pair = _active_pair(_settings(context))
        layout.prop(pair, "source")
        row = layout.row(align=True)  # the pair's source from files (full width: the labels fit at 229 pixels)
        row.operator("sketch_transfer.import_sequence", text="Sequence", icon="IMPORT").set_pair_source = True
        row.operator("sketch_transfer.import_masks", text="Masks", icon="IMAGE_DATA").set_pair_source = True
        row = layout.row(align=True)  # the other 2D sources
        row.operator("sketch_transfer.import_svg", text="SVG", icon="FILE_IMAGE").set_pair_source = True
        row.operator("sketch_transfer.import_clip_mask", text="Clip Mask", icon="MOD_MASK").set_pair_source = True
        layout.prop(pair, "show_overlay", text="Overlay")
        _draw_stroke(layout, context, pair, "source")
        _draw_stroke(layout, context, pair, "target")

        col = layout.column(heading="Regions")
        row = col.row(align=True)
        row.prop(pair, "auto_source_radius", text="Auto Source Radius")
        sub = col.row()
        sub.active = not pair.auto_source_radius
        sub.prop(pair, "source_radius")
        row = col.row(align=True)
        row.prop(pair, "auto_target_radius", text="Auto Target Radius")
        sub = col.row()
        sub.active = not pair.auto_target_radius
        sub.prop(pair, "target_radius")
        col.prop(pair, "source_plane")
        col.prop(pair, "target_plane")

        col = layout.column(heading="Mapping")
        col.prop(pair, "weight")
        col.prop(pair, "auto_scale")
        sub = col.row()
        sub.active = not pair.auto_scale
        sub.prop(pair, "scale")
        col.prop(pair, "rotation")

        layout.label(text="Weight and Scale Keys")  # short lines: the default sidebar width
        layout.label(text="at (0-1 on target stroke), W, s")
        row = layout.row()
        row.template_list("SKETCH_TRANSFER_UL_keys", "", pair, "keys", pair, "active_key_index", rows=2)
        col = row.column(align=True)
        col.operator("sketch_transfer.key_add", icon="ADD", text="")
        col.operator("sketch_transfer.key_remove", icon="REMOVE", text="")


class SKETCH_TRANSFER_PT_pair_report(_SidebarPanel, Panel):
    """What the last bind found for the active pair."""

    bl_label = "Bind Report"
    bl_parent_id = "SKETCH_TRANSFER_PT_pair"

    def draw(self, context):
        layout = self.layout
        pair = _active_pair(_settings(context))
        rec = pair_report(context.scene, pair) if pair is not None else None
        if rec is None:
            layout.label(text="Bind to see this pair's report", icon="INFO")
            return
        dropped = rec["dropped"]
        for text, bad in (("Regions: %d source, %d target vertices" % (rec["source_region"], rec["target_region"]),
                           False),
                          ("Rejected weight rows: %d" % rec["rejected_rows"], rec["rejected_rows"] > 0),
                          ("Fallback weight rows: %d" % rec["fallback_rows"], False),
                          ("Dropped stroke points: %d source, %d target" % (dropped["source"], dropped["target"]),
                           dropped["source"] + dropped["target"] > 0)):
            wrapped(layout, context, text, icon="ERROR" if bad else "DOT")
        for warning in rec["warnings"]:
            wrapped(layout, context, warning, icon="ERROR")
        if rec["ok"]:
            layout.label(text="No warnings", icon="CHECKMARK")


# Options of the MVC path that the gradient transfer does not use (greyed out while it is chosen)
MVC_ONLY = ("eq52", "far_field")
TRANSFER_NOTES = {
    "GRADIENT": "Gradient: each target triangle takes the deformation of its source triangle through the "
                "strokes, and the target is solved to match them, so it keeps its own shape.",
    "MVC": "MVC: the paper's method; each part is deformed with mean value coordinates, aligned and "
           "smoothed.",
    "CLOUD": "The target is a point cloud: it has no triangles to carry gradients, so the MVC transfer runs.",
}


def _point_cloud(ob):
    return ob is not None and ob.type == "MESH" and len(ob.data.polygons) == 0


def runs_mvc(settings):
    """Whether a bind of ``settings`` runs the MVC path: chosen, or a point-cloud target (no triangles
    to carry gradients)."""
    return settings.transfer == "MVC" or _point_cloud(settings.target)


def transfer_note(settings):
    """The sentence under the Transfer option: what the chosen mode does, or that a point cloud runs MVC."""
    if settings.transfer != "MVC" and _point_cloud(settings.target):
        return TRANSFER_NOTES["CLOUD"]
    return TRANSFER_NOTES[settings.transfer]


def transfer_line(bound, settings):
    """The status box's line about the transfer the last bind ran."""
    ran = bound.info.get("transfer", "mvc")
    if ran == "gradient":
        return "Gradient transfer"
    if settings.transfer != "MVC":  # asked for Gradient, and the core ran MVC: a point cloud target
        return "MVC transfer (the target is a point cloud)"
    return "MVC transfer"


def _option_props(section):
    """(property name, schema row) of the options of one schema section, in schema order."""
    return [(properties.option_property_name(row["name"]), row) for row in properties.option_rows()
            if row["section"] == section]


class SKETCH_TRANSFER_PT_options(_SidebarPanel, Panel):
    """Drawn from the core's option schema: an option added there appears here by itself."""

    bl_label = "Options"
    bl_parent_id = "SKETCH_TRANSFER_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = _settings(context)
        if not properties.option_rows():
            layout.label(text="The compiled core does not load: no options", icon="ERROR")
            return
        mvc = runs_mvc(s)
        for name, _row in _option_props("general"):
            row = layout.row()
            row.active = mvc or name not in MVC_ONLY
            row.prop(s, name)
            if name == "transfer":
                wrapped(layout, context, transfer_note(s), icon="INFO")
        col = layout.column(heading="Smoothing")
        col.active = mvc  # the smoothing stage is the MVC path's
        sub = col
        for name, _row in _option_props("smoothing"):
            sub.prop(s, name)
            if name == "solver":  # the other smoothing options do nothing without a solver
                sub = col.column()
                sub.active = s.solver != "NONE"


class SKETCH_TRANSFER_PT_options_advanced(_SidebarPanel, Panel):
    bl_label = "Advanced"
    bl_parent_id = "SKETCH_TRANSFER_PT_options"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = _settings(context)
        for name, _row in _option_props("advanced"):
            layout.prop(s, name)


class SKETCH_TRANSFER_PT_frames(_SidebarPanel, Panel):
    bl_label = "Frames"
    bl_parent_id = "SKETCH_TRANSFER_PT_main"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = _settings(context)
        layout.prop(s, "rest_frame")
        layout.prop(s, "use_scene_range")
        col = layout.column(align=True)
        col.active = not s.use_scene_range
        col.prop(s, "frame_start")
        col.prop(s, "frame_end")
        layout.prop(s, "key_step")
        layout.prop(s, "inbetweens")
        start, end = bridge.frame_range(context.scene)
        try:
            keys, outputs, spacing = bridge.output_plan(start, end, s.key_step, s.inbetweens)
            wrapped(layout, context, "%d output frames, %d key frames, every %g frame(s)"
                    % (len(outputs), len(keys), spacing))
        except bridge.BridgeError as e:
            layout.label(text=str(e), icon="ERROR")


class SKETCH_TRANSFER_PT_output(_SidebarPanel, Panel):
    bl_label = "Output"
    bl_parent_id = "SKETCH_TRANSFER_PT_main"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = _settings(context)
        layout.prop(s, "bake_mode")
        if s.bake_mode == "CACHE":
            layout.prop(s, "cache_path")
        col = layout.column(align=True)  # one a row: side by side their labels are cut at the default width
        col.operator("sketch_transfer.export_fbx", icon="EXPORT")
        col.operator("sketch_transfer.export_obj", icon="EXPORT")
        col.operator("sketch_transfer.export_alembic", icon="EXPORT")


classes = (
    SKETCH_TRANSFER_UL_pairs,
    SKETCH_TRANSFER_UL_keys,
    SKETCH_TRANSFER_PT_main,
    SKETCH_TRANSFER_PT_pairs,
    SKETCH_TRANSFER_PT_pair,
    SKETCH_TRANSFER_PT_pair_report,
    SKETCH_TRANSFER_PT_options,
    SKETCH_TRANSFER_PT_options_advanced,
    SKETCH_TRANSFER_PT_frames,
    SKETCH_TRANSFER_PT_output,
)
