# SPDX-License-Identifier: GPL-3.0-or-later
"""Getting animation in and out: File > Import > Mesh Sequence as Source (OBJ/PLY) and the 2D sources
(PNG masks, an SVG sequence, a Movie Clip's Mask), also in the panel, and the Alembic export of the
baked target (where this Blender has Alembic).

The reading and writing is the bridge's (sequence.py, export_blender.py); this module holds the
operators and the menu entry.
"""

import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy.types import Operator, OperatorFileListElement

from . import bridge, engine
from .bridge import BridgeError, export_blender, sequence


class SKETCH_TRANSFER_OT_import_sequence(Operator):
    """Import an OBJ or PLY sequence, or a set of pose files, as one animated mesh to use as a source"""

    bl_idname = "sketch_transfer.import_sequence"
    bl_label = "Import Sequence"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE"})
    files: CollectionProperty(type=OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    filter_glob: StringProperty(default="*.obj;*.ply", options={"HIDDEN"})
    use: EnumProperty(
        name="Files", default="PATTERN",
        items=(("PATTERN", "Folder Pattern", "Every file of the folder that matches Pattern, sorted by name "
                                             "(a job file's source 'frames')"),
               ("SELECTED", "Selected Files", "The files selected in the file browser, sorted by name "
                                              "(a set of poses)")))
    pattern: StringProperty(name="Pattern", default="*.obj",
                            description="Glob pattern of the files in the folder, e.g. *.obj, pose_*.ply")
    offset: FloatProperty(name="Offset", default=0.0, soft_min=-1000.0, soft_max=1000.0,
                          description="Frames after the scene's start at which the first file is shown "
                                      "(a job's source 'offset')")
    step: FloatProperty(name="Step", default=1.0, min=0.001, max=10000.0,
                        description="Timeline frames per file: each file is held this long "
                                    "(a job's source 'step')")
    rest_file: IntProperty(name="Rest File", default=1, min=1,
                           description="Which file (counted from 1, in order) is the mesh itself and its rest "
                                       "pose; before the start the first file is shown")
    store: EnumProperty(
        name="Store As", default="SHAPE_KEYS",
        items=(("SHAPE_KEYS", "Shape Keys", "One shape key per file, keyed on for its frames"),
               ("CACHE", "Point Cache", "A PC2 file and a Mesh Cache modifier: for long sequences")))
    cache_path: StringProperty(name="Cache File", subtype="FILE_PATH", default="",
                               description="The .pc2 file to write (empty: next to the .blend file)")
    y_up: BoolProperty(name="Y Up", default=True,
                       description="The files are Y up (most OBJ/PLY files): rotate the object to Blender's Z up, "
                                   "as Blender's importers do; the vertices stay as in the files")
    name: StringProperty(name="Name", default="", description="Object name (empty: the folder's name)")
    set_pair_source: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(self, "use")
        if self.use == "PATTERN":
            layout.prop(self, "pattern")
        layout.prop(self, "offset")
        layout.prop(self, "step")
        layout.prop(self, "rest_file")
        layout.prop(self, "store")
        if self.store == "CACHE":
            layout.prop(self, "cache_path")
        layout.prop(self, "y_up")
        layout.prop(self, "name")

    def _files(self):
        # a folder relative to the .blend file ('//poses/') made absolute before the names are joined to it:
        # the job reader takes '//poses/a.obj' for an absolute path
        directory = bpy.path.abspath(self.directory or os.path.dirname(self.filepath))
        if self.use == "SELECTED":
            names = sorted(f.name for f in self.files if f.name)
            if not names and self.filepath and os.path.isfile(self.filepath):
                names = [os.path.basename(self.filepath)]
            if not names:
                raise BridgeError("Select the files to import (or use Folder Pattern).")
            return [os.path.join(directory, n) for n in names], directory
        if not directory:
            raise BridgeError("Choose the folder of the sequence.")
        return self.pattern or "*.obj", directory

    def execute(self, context):
        wm = context.window_manager
        started = [False]

        def progress(i, n):
            if not started[0]:
                wm.progress_begin(0, n)
                started[0] = True
            wm.progress_update(i)

        try:
            files, directory = self._files()
            ob = sequence.import_sequence(context, files, bpy.path.abspath(directory), offset=self.offset,
                                          step=self.step, rest=self.rest_file - 1, mode=self.store,
                                          name=self.name or None, y_up=self.y_up, cache_path=self.cache_path,
                                          progress=progress)
        except BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            if started[0]:
                wm.progress_end()
        rec = ob[sequence.SEQUENCE_RECORD]
        count = len(rec["files"])
        if self.set_pair_source:
            settings = bridge.settings_of(context.scene)
            i = settings.active_pair_index
            if 0 <= i < len(settings.pairs):
                settings.pairs[i].source = ob
        self.report({"INFO"} if count > 1 else {"WARNING"},
                    "Imported '%s': %d file%s, %s." % (ob.name, count, "" if count == 1 else "s",
                                                       "shape keys" if self.store == "SHAPE_KEYS" else "point cache")
                    + ("" if count > 1 else " One file makes no animation."))
        return {"FINISHED"}


_MARKERS = (("top", "Top", "Each contour starts at its highest point (the correspondence's marker)"),
            ("bottom", "Bottom", "Each contour starts at its lowest point"),
            ("left", "Left", "Each contour starts at its leftmost point"),
            ("right", "Right", "Each contour starts at its rightmost point"))


class _Import2D:
    """The settings every 2D source import shares (the job format's 2D source keys) and its ending:
    the result made the active pair's source when asked, one report line."""

    marker: EnumProperty(name="Start", default="top", items=_MARKERS)
    points: IntProperty(name="Points", default=200, min=3, max=100000, description="Points per contour")
    scale: FloatProperty(name="Scale", default=0.01, min=1e-6, soft_max=1.0, precision=4,
                         description="Blender units per pixel; the image stands in the front (XZ) plane at the "
                                     "3D cursor")
    apex_height: FloatProperty(name="Apex Height", default=0.0, min=0.0, soft_max=10.0,
                               description="Height of the bipyramid's two apexes (0: automatic)")
    store: EnumProperty(
        name="Store As", default="SHAPE_KEYS",
        items=(("SHAPE_KEYS", "Shape Keys", "One shape key per frame, keyed on for its frames"),
               ("CACHE", "Point Cache", "A PC2 file and a Mesh Cache modifier")))
    cache_path: StringProperty(name="Cache File", subtype="FILE_PATH", default="")
    name: StringProperty(name="Name", default="", description="Object name (empty: the folder's or the Mask's name)")
    set_pair_source: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})

    def _draw_common(self, layout):
        for prop in ("marker", "points", "scale", "apex_height", "store"):
            layout.prop(self, prop)
        if self.store == "CACHE":
            layout.prop(self, "cache_path")
        layout.prop(self, "name")

    def _spec(self, context):
        return {"marker": self.marker, "points": self.points, "apex_height": self.apex_height or None,
                "scale": self.scale, "origin": tuple(context.scene.cursor.location), "mode": self.store,
                "name": self.name or None, "cache_path": self.cache_path}

    def _finish(self, context, ob, what):
        text = "Imported '%s': %s, %d vertices a frame." % (ob.name, what, len(ob.data.vertices))
        if self.set_pair_source:
            settings = bridge.settings_of(context.scene)
            i = settings.active_pair_index
            if 0 <= i < len(settings.pairs):
                settings.pairs[i].source = ob
                if settings.transfer != "MVC":
                    # docs/2d-sources.md: a bipyramid's slanted faces carry the outline's motion across the image
                    # plane under the gradient transfer (the horse's hoof measure 0.50 against 0.042 with MVC)
                    self.report({"WARNING"}, text + " The target uses the Gradient transfer: set Options > "
                                "Transfer to MVC (Paper) for a 2D source, which follows the outline exactly.")
                    return {"FINISHED"}
        self.report({"INFO"}, text)
        return {"FINISHED"}


class _FolderImport2D(_Import2D):
    """A 2D source read from a folder (PNG masks, SVG files): the file browser, the dialog (pattern, offset, step,
    then the kind's own options and the shared ones) and the errors. A kind names its options in OWN_PROPS, its
    files in WHAT and reads the folder in _read."""

    OWN_PROPS = ()
    WHAT = "files"

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        for prop in ("pattern", "offset", "step") + self.OWN_PROPS:
            layout.prop(self, prop)
        self._draw_common(layout)

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "Choose the folder of the %s." % self.WHAT)
            return {"CANCELLED"}
        try:
            ob = self._read(context, bpy.path.abspath(self.directory))
        except (BridgeError, engine.CoreUnavailableError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._finish(context, ob, "%d %s" % (len(ob[sequence.SEQUENCE_RECORD]["files"]), self.WHAT))


class SKETCH_TRANSFER_OT_import_masks(_FolderImport2D, Operator):
    """Import a folder of PNG masks (one silhouette a frame) as a 2D source: traced, matched, closed into bipyramids"""

    bl_idname = "sketch_transfer.import_masks"
    bl_label = "Import Masks"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*.png", options={"HIDDEN"})
    pattern: StringProperty(name="Pattern", default="*.png",
                            description="Glob pattern of the masks in the folder (natural order: 2 before 10)")
    offset: FloatProperty(name="Offset", default=0.0, soft_min=-1000.0, soft_max=1000.0,
                          description="Frames after the scene's start at which the first mask is shown")
    step: FloatProperty(name="Step", default=1.0, min=0.001, max=10000.0, description="Timeline frames per mask")
    threshold: IntProperty(name="Threshold", default=128, min=0, max=255,
                           description="A pixel at or above this value is inside the silhouette")
    channel: EnumProperty(name="Channel", default="luminance",
                          items=[(c, c.capitalize(), "Read the mask from this channel") for c in
                                 ("luminance", "red", "green", "blue", "alpha", "index")])

    OWN_PROPS = ("threshold", "channel")
    WHAT = "masks"

    def _read(self, context, folder):
        return sequence.import_masks(context, self.pattern or "*.png", folder, offset=self.offset, step=self.step,
                                     threshold=self.threshold, channel=self.channel, **self._spec(context))


class SKETCH_TRANSFER_OT_import_svg(_FolderImport2D, Operator):
    """Import an SVG sequence (one file a frame, its first closed shape the outline) as a 2D source: matched, closed into bipyramids"""

    bl_idname = "sketch_transfer.import_svg"
    bl_label = "Import SVG Sequence"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*.svg", options={"HIDDEN"})
    pattern: StringProperty(name="Pattern", default="*.svg",
                            description="Glob pattern of the SVG files in the folder (natural order: 2 before 10)")
    offset: FloatProperty(name="Offset", default=0.0, soft_min=-1000.0, soft_max=1000.0,
                          description="Frames after the scene's start at which the first file is shown")
    step: FloatProperty(name="Step", default=1.0, min=0.001, max=10000.0, description="Timeline frames per file")
    tolerance: FloatProperty(name="Tolerance", default=0.25, min=1e-6, soft_max=10.0,
                             description="Largest distance, in SVG units, between a curve and the polyline it is "
                                         "flattened to")

    OWN_PROPS = ("tolerance",)
    WHAT = "SVG files"

    def _read(self, context, folder):
        return sequence.import_svg(context, self.pattern or "*.svg", folder, offset=self.offset, step=self.step,
                                   tolerance=self.tolerance, **self._spec(context))


class SKETCH_TRANSFER_OT_import_clip_mask(_Import2D, Operator):
    """Import a Movie Clip's Mask as a 2D source: one spline's outline at every frame of the clip, matched, closed into bipyramids"""

    bl_idname = "sketch_transfer.import_clip_mask"
    bl_label = "Import Movie Clip Mask"
    bl_options = {"REGISTER", "UNDO"}

    clip: StringProperty(name="Movie Clip", description="The clip the Mask was drawn on (its size gives the pixels)")
    mask: StringProperty(name="Mask", description="The Mask whose spline is the outline")
    layer: StringProperty(name="Layer", description="The Mask's layer (empty: its active layer)")
    spline: IntProperty(name="Spline", default=1, min=1, description="Which spline of the layer (counted from 1)")
    use_clip_range: BoolProperty(name="Clip Frames", default=True,
                                 description="Sample every frame the clip covers; otherwise First to Last Frame")
    frame_start: IntProperty(name="First Frame", default=1, description="First scene frame to sample")
    frame_end: IntProperty(name="Last Frame", default=250, description="Last scene frame to sample")
    frame_step: IntProperty(name="Frame Step", default=1, min=1, max=10000,
                            description="Sample every n-th frame (each outline is then held n frames)")

    def invoke(self, context, event):
        space = context.space_data
        if not self.clip:
            clip = getattr(space, "clip", None) if space is not None and space.type == "CLIP_EDITOR" else None
            if clip is None and len(bpy.data.movieclips) == 1:
                clip = bpy.data.movieclips[0]
            self.clip = clip.name if clip is not None else ""
        if not self.mask:
            mask = getattr(space, "mask", None) if space is not None and space.type == "CLIP_EDITOR" else None
            if mask is None and len(bpy.data.masks) == 1:
                mask = bpy.data.masks[0]
            self.mask = mask.name if mask is not None else ""
        # show what will be read: the clip's frames and the Mask's active layer
        clip = bpy.data.movieclips.get(self.clip)
        if clip is not None and self.use_clip_range:
            self.frame_start, self.frame_end = sequence.clip_frames(clip)
        mask = bpy.data.masks.get(self.mask)
        if mask is not None and not self.layer and len(mask.layers):
            i = mask.active_layer_index
            self.layer = mask.layers[i if 0 <= i < len(mask.layers) else 0].name
        return context.window_manager.invoke_props_dialog(self, width=360)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop_search(self, "clip", bpy.data, "movieclips")
        layout.prop_search(self, "mask", bpy.data, "masks")
        mask = bpy.data.masks.get(self.mask)
        if mask is not None:
            layout.prop_search(self, "layer", mask, "layers")
        layout.prop(self, "spline")
        layout.prop(self, "use_clip_range")
        col = layout.column(align=True)
        col.active = not self.use_clip_range
        col.prop(self, "frame_start")
        col.prop(self, "frame_end")
        layout.prop(self, "frame_step")
        self._draw_common(layout)

    def execute(self, context):
        clip = bpy.data.movieclips.get(self.clip) if self.clip else None
        mask = bpy.data.masks.get(self.mask) if self.mask else None
        if clip is None:
            self.report({"ERROR"}, "No Movie Clip '%s': choose the clip the Mask was drawn on." % self.clip
                        if self.clip else "Choose the Movie Clip the Mask was drawn on.")
            return {"CANCELLED"}
        if mask is None:
            self.report({"ERROR"}, "No Mask '%s': choose the Mask to import." % self.mask
                        if self.mask else "Choose the Mask to import.")
            return {"CANCELLED"}
        frames = {} if self.use_clip_range else {"frame_start": self.frame_start, "frame_end": self.frame_end}
        try:
            ob = sequence.import_clip_mask(context, clip, mask, layer=self.layer, spline=self.spline,
                                           frame_step=self.frame_step, **frames, **self._spec(context))
        except (BridgeError, engine.CoreUnavailableError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._finish(context, ob, "%d frames of Mask '%s'" % (len(ob[sequence.SEQUENCE_RECORD]["frames"]),
                                                                     mask.name))


class SKETCH_TRANSFER_OT_export_alembic(Operator):
    """Export the baked target at every frame of the range as one Alembic file"""

    bl_idname = "sketch_transfer.export_alembic"
    bl_label = "Export Alembic"
    bl_options = {"REGISTER"}  # an export changes no data: no undo step

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.abc", options={"HIDDEN"})
    made_for: StringProperty(options={"HIDDEN"})  # the target the remembered filepath was suggested for

    @classmethod
    def poll(cls, context):
        if export_blender.has_alembic():
            return True
        cls.poll_message_set("This Blender was built without Alembic")
        return False

    def invoke(self, context, event):
        ob = bridge.settings_of(context.scene).target
        name = ob.name if ob else ""
        self.filepath = export_blender.suggested_path(self.filepath, self.made_for, name, ".abc")
        self.made_for = name
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        ob = bridge.settings_of(context.scene).target
        if ob is None or ob.type != "MESH":
            self.report({"ERROR"}, "Choose the target mesh to export.")
            return {"CANCELLED"}
        if not self.filepath:
            self.report({"ERROR"}, "Choose a file to export to.")
            return {"CANCELLED"}
        try:
            path = bridge.export_alembic(context.scene, ob, bpy.path.ensure_ext(self.filepath, ".abc"))
        except OSError as e:
            self.report({"ERROR"}, "Cannot write the Alembic file: %s." % e.strerror)
            return {"CANCELLED"}
        except BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Wrote %s." % path)
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SKETCH_TRANSFER_OT_import_sequence.bl_idname, text="Mesh Sequence as Source (.obj/.ply)")
    self.layout.operator(SKETCH_TRANSFER_OT_import_masks.bl_idname, text="PNG Masks as 2D Source (.png)")
    self.layout.operator(SKETCH_TRANSFER_OT_import_svg.bl_idname, text="SVG Sequence as 2D Source (.svg)")
    self.layout.operator(SKETCH_TRANSFER_OT_import_clip_mask.bl_idname, text="Movie Clip Mask as 2D Source")


classes = (SKETCH_TRANSFER_OT_import_sequence, SKETCH_TRANSFER_OT_import_masks, SKETCH_TRANSFER_OT_import_svg,
           SKETCH_TRANSFER_OT_import_clip_mask, SKETCH_TRANSFER_OT_export_alembic)


def register_menus():
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister_menus():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
