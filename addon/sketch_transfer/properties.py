# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene settings of the add-on: ``scene.sketch_transfer``.

The settings are plain data, per target (the scene's first target in ``scene.sketch_transfer``
itself, further ones in its ``targets``: targets.py): a target mesh, a list of sketch pairs (each with a source object, a source
stroke and a target stroke), the global options of the transfer, the frames to produce and how to
store the result. ``bridge`` turns them into the engine's inputs.
"""

import colorsys
import struct

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)
from bpy.types import PropertyGroup

from . import blender_versions, engine

STROKE_KINDS = (
    ("LAYER", "Grease Pencil", "The newest stroke on a layer of a grease-pencil object"),
    ("ANNOTATION", "Annotation", "The newest stroke on a layer of the scene's annotations"),
    ("CURVE", "Curve", "The last spline of a Curve object"),
)

PLACEMENTS = (
    ("SURFACE", "On Surface", "The stroke lies on the surface of the mesh"),
    ("INSIDE", "Inside",
     "The stroke is moved to the middle of the mesh: along the view direction stored when it was "
     "drawn, or along the surface normal when it was not drawn from a 3D view"),
    ("AS_IS", "As Drawn", "The points are used where they are (e.g. a curve placed inside the mesh)"),
)


def _is_mesh(self, ob):
    return ob.type == "MESH"


def _is_sketch_object(self, ob):
    if self.kind == "CURVE":
        return ob.type == "CURVE"
    return blender_versions.is_gp_object(ob)


def _is_empty(self, ob):
    return ob.type == "EMPTY"


def pair_layer_name(pair_name, which):
    """Name of the grease-pencil layer the add-on draws a pair's stroke on ('source'/'target')."""
    return "%s: %s" % (pair_name, which)


def pair_color(serial):
    """A stroke colour for the pair with creation number ``serial``: hues spread by the golden ratio."""
    hue = (0.61803398875 * serial + 0.05) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, 0.95)
    return (r, g, b, 1.0)


class SKETCH_TRANSFER_PG_key(PropertyGroup):
    """A weight / scale key along a pair's target stroke (SPEC §2.6)."""

    at: FloatProperty(name="Position", description="Position along the raw target stroke, "
                      "0 at its start and 1 at its end", default=0.0, min=0.0, max=1.0)
    weight: FloatProperty(name="Weight", description="Vertex weight W at this position",
                          default=1.0, min=1e-6, soft_max=10.0)
    scale: FloatProperty(name="Scale", description="Motion scale s at this position",
                         default=1.0, min=1e-6, soft_max=10.0)


class SKETCH_TRANSFER_PG_stroke(PropertyGroup):
    """Where a pair finds one of its strokes, and how to place it on its mesh."""

    kind: EnumProperty(name="Stroke From", items=STROKE_KINDS, default="LAYER")
    object: PointerProperty(name="Object", type=bpy.types.Object, poll=_is_sketch_object,
                            description="Grease-pencil or Curve object holding the stroke")
    layer: StringProperty(name="Layer", description="Layer whose newest stroke is used")
    placement: EnumProperty(name="Placement", items=PLACEMENTS, default="SURFACE")
    has_view: BoolProperty(name="Has View Direction", default=False,
                           description="The stroke was drawn from a 3D view whose direction is stored")
    view: FloatVectorProperty(name="View Direction", size=3, default=(0.0, 0.0, -1.0),
                              description="World-space direction from the eye into the scene when "
                              "the stroke was drawn")
    owned: BoolProperty(default=False, options={"HIDDEN"},
                        description="The layer was made by the add-on and follows the pair's name")


def unique_name(name, taken):
    """``name``, or ``name.001``, ``name.002``, ... : the first not in ``taken`` (Blender's style)."""
    if name not in taken:
        return name
    n = 1
    while "%s.%03d" % (name, n) in taken:
        n += 1
    return "%s.%03d" % (name, n)


def free_layer_name(gp_data, base, keep=""):
    """A layer name made from ``base`` that no layer of ``gp_data`` has (except the layer ``keep``)."""
    taken = {blender_versions.layer_name(layer) for layer in gp_data.layers} - {keep}
    return unique_name(base, taken)


def _redraw_views(self, context):
    for window in getattr(context.window_manager, "windows", ()):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def _pair_renamed(self, context):
    # Pair names are unique: messages and the regions name pairs, and a pair's layers follow its name.
    from . import targets
    settings = targets.owner_of(self)
    others = {p.name for p in settings.pairs if p.as_pointer() != self.as_pointer()}
    if self.name in others:
        self.name = unique_name(self.name, others)  # calls this function again, with a free name
        return
    for which in ("source", "target"):
        ref = getattr(self, which + "_stroke")
        if not (ref.owned and ref.kind == "LAYER" and blender_versions.is_gp_object(ref.object)):
            continue
        data = ref.object.data
        if blender_versions.find_layer(data, ref.layer) is None:
            continue  # the layer is gone: the next Draw makes a new one
        # Never onto a layer that exists already (another pair's, or one a removed pair left behind):
        # the pair would silently use that layer's strokes.
        new = free_layer_name(data, pair_layer_name(self.name, which), keep=ref.layer)
        if ref.layer != new:
            blender_versions.rename_layer(data, ref.layer, new)
            ref.layer = new


class SKETCH_TRANSFER_PG_pair(PropertyGroup):
    """One sketch pair: a source stroke on a source mesh and the target stroke it maps to."""

    name: StringProperty(name="Name", default="Pair", update=_pair_renamed)
    source: PointerProperty(name="Source", type=bpy.types.Object, poll=_is_mesh,
                            description="Animated mesh whose motion this pair transfers")
    source_stroke: PointerProperty(type=SKETCH_TRANSFER_PG_stroke)
    target_stroke: PointerProperty(type=SKETCH_TRANSFER_PG_stroke)
    auto_source_radius: BoolProperty(name="Automatic", default=True,
                                     description="Source region radius 0.25 x the stroke length")
    source_radius: FloatProperty(name="Source Radius", default=1.0, min=0.0, subtype="DISTANCE",
                                 description="Vertices closer than this to the source stroke are "
                                 "the source region (world units)")
    auto_target_radius: BoolProperty(name="Automatic", default=True,
                                     description="Target region radius 0.25 x the stroke length")
    target_radius: FloatProperty(name="Target Radius", default=1.0, min=0.0, subtype="DISTANCE",
                                 description="Vertices closer than this to the target stroke are "
                                 "the target region (world units)")
    source_plane: PointerProperty(name="Source Plane", type=bpy.types.Object, poll=_is_empty,
                                  description="Empty whose XY plane cuts the source region; its Z "
                                  "axis is the normal")
    target_plane: PointerProperty(name="Target Plane", type=bpy.types.Object, poll=_is_empty,
                                  description="Empty whose XY plane cuts the target region; its Z "
                                  "axis is the normal")
    weight: FloatProperty(name="Weight", default=1.0, min=1e-6, soft_max=10.0,
                          description="Weight of this pair where regions overlap")
    auto_scale: BoolProperty(name="Automatic Scale", default=True,
                             description="Scale from the sizes of the two regions")
    scale: FloatProperty(name="Scale", default=1.0, min=1e-6, soft_max=100.0,
                         description="Scale from source offsets to target offsets")
    rotation: FloatVectorProperty(name="Rotation", size=3, subtype="EULER", unit="ROTATION",
                                  description="Rotation applied to source offsets and motion")
    keys: CollectionProperty(type=SKETCH_TRANSFER_PG_key)
    active_key_index: IntProperty(default=0)
    material: PointerProperty(type=bpy.types.Material,
                              description="Colour shared by this pair's two strokes")
    serial: IntProperty(default=0, options={"HIDDEN"})
    mute: BoolProperty(name="Mute", default=False, description="Leave this pair out of the bind")
    solo: BoolProperty(name="Solo", default=False,
                       description="Bind with the soloed pairs only (while any pair is soloed)")
    show_overlay: BoolProperty(name="Show in Overlay", default=True, update=_redraw_views,
                               description="Draw this pair's regions and stroke starts in the viewport overlay")


class _TargetSettings:
    """Everything the add-on needs to bind and bake one target: a mixin of the scene's settings
    (its first target, as before several targets) and of each further target (targets.py)."""

    target: PointerProperty(name="Target", type=bpy.types.Object, poll=_is_mesh,
                            description="Mesh that receives the transferred animation")
    uid: IntProperty(default=0, options={"HIDDEN"},
                     description="Number of this target in its scene, never reused (the bind cache's key)")
    pairs: CollectionProperty(type=SKETCH_TRANSFER_PG_pair)
    active_pair_index: IntProperty(default=0)
    next_serial: IntProperty(default=0, options={"HIDDEN"})
    # 0: saved before settings versions (or made in this session and not saved yet); versioning.py
    # writes the old defaults into older groups after a load and stamps new ones before a save
    settings_version: IntProperty(default=0, options={"HIDDEN"},
                                  description="Version of the add-on's defaults these settings were saved with")
    show_overlay: BoolProperty(name="Overlay", default=False, update=_redraw_views,
                               description="Draw the last bind's regions in the 3D viewport: each pair's "
                               "target and source region in its colour, uncovered target vertices in red "
                               "and a dot at each stroke's start")
    show_ghost: BoolProperty(name="Ghost", default=False, update=_redraw_views,
                             description="With the overlay: each pair's source region at rest, mapped onto the "
                             "target as the bind maps it (translucent, in the pair's colour), to judge Scale and "
                             "Rotation")

    # The global options of the transfer are added by add_option_properties() at registration,
    # one property per row of the core's option schema.

    # Frames.
    rest_frame: IntProperty(name="Rest Frame", default=1,
                            description="Frame at which sources are in their rest pose and the "
                            "strokes are read")
    use_scene_range: BoolProperty(name="Scene Range", default=True,
                                  description="Bake the scene's frame range")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=24)
    key_step: IntProperty(name="Key Step", default=1, min=1,
                          description="Compute every this many frames fully; frames between "
                          "come from in-betweens")
    inbetweens: IntProperty(name="In-betweens", default=0, min=0, max=99,
                            description="Frames interpolated between two key frames")

    # Output.
    bake_mode: EnumProperty(name="Store As", default="RELATIVE", items=(
        ("RELATIVE", "Shape Keys", "One relative shape key per output frame, keyed on the timeline"),
        ("ABSOLUTE", "Absolute Shape Keys", "One absolute shape key per frame, driven by one "
         "Evaluation Time curve (target must have no shape keys of its own)"),
        ("CACHE", "Point Cache", "A .pc2 file read by a Mesh Cache modifier"),
    ))
    cache_path: StringProperty(name="Cache File", subtype="FILE_PATH", default="",
                               description="Where the .pc2 point cache is written (empty: next to "
                               "the .blend file, named after the target)")


class SKETCH_TRANSFER_PG_target(_TargetSettings, PropertyGroup):
    """A further target of the scene, with its own pairs, options, frames, bind and bake."""


class SKETCH_TRANSFER_PG_settings(_TargetSettings, PropertyGroup):
    """``scene.sketch_transfer``: the scene's first target (the one target of files from before
    several targets, which open unchanged), its further targets and which one the panel shows."""

    sketch_object: PointerProperty(name="Sketches", type=bpy.types.Object,
                                   description="Grease-pencil object the Draw buttons draw into")
    targets: CollectionProperty(type=SKETCH_TRANSFER_PG_target)
    active_target: IntProperty(default=0, min=0, options={"HIDDEN"},
                               description="The target the panel works on: 0 the first, k targets[k - 1]")
    next_target_uid: IntProperty(default=1, options={"HIDDEN"})


# ------------------------------------------------------------------------------------------------
# Option properties, generated from the core's option schema (csrc/src/options.c)
# ------------------------------------------------------------------------------------------------

# Property names and enum identifiers from before the schema, kept so that saved .blend files and
# scripts keep working. An option added later needs no entry: its property is named after it
# ("a.b" -> "a_b") and its identifiers are its choice names in capitals ("keep-centroid" ->
# "KEEP_CENTROID"). Blender stores an enum as its number, which is the core's enum value.
_PROPERTY_NAMES = {
    "map": "mapping",
    "scale": "scale_rule",
    "smoothing.smooth": "smooth_weight",
    "smoothing.rigid": "rigid_weight",
    "smoothing.length": "length_weight",
    "smoothing.data": "data_weight",
}
_IDENTIFIERS = {("eq52", "rest"): "REST_CENTER", ("eq52", "deformed"): "DEFORMED_CENTER"}


def option_property_name(option):
    """The settings property of schema option ``option`` ("map" -> "mapping")."""
    return _PROPERTY_NAMES.get(option, option.replace(".", "_"))


def choice_identifier(option, choice):
    """The EnumProperty identifier of a choice ("keep-centroid" -> "KEEP_CENTROID")."""
    return _IDENTIFIERS.get((option, choice), choice.upper().replace("-", "_"))


def option_rows():
    """The core's option schema rows, or () when the core does not load (the panel says so)."""
    try:
        return engine.options_schema()
    except engine.CoreUnavailableError:
        return ()


def _float32_below(x):
    """The largest single-precision float below x (Blender stores FloatProperty in 32 bits)."""
    bits = struct.unpack("<I", struct.pack("<f", x))[0]
    return struct.unpack("<f", struct.pack("<I", bits - 1 if x > 0 else bits + 1))[0]


def _option_property(row):
    name, doc = row["label"], row["doc"] + (f" ({row['unit']})" if row["unit"] else "")
    if row["type"] == "choice":
        items = [(choice_identifier(row["name"], c["name"]), c["label"], c["doc"], "", c["value"])
                 for c in row["choices"]]
        return EnumProperty(name=name, description=doc, items=items,
                            default=choice_identifier(row["name"], row["default"]))
    if row["type"] == "boolean":
        return BoolProperty(name=name, description=doc, default=row["default"])
    bounds = {}
    if row["min"] is not None:
        bounds["min"] = row["min"]
    if row["max"] is not None:
        bounds["max"] = _float32_below(row["max"]) if row["max_open"] else row["max"]
    if row["type"] == "integer":
        return IntProperty(name=name, description=doc, default=row["default"],
                           **{k: int(v) for k, v in bounds.items()})
    text = repr(row["default"])
    decimals = len(text.split(".")[1]) if "." in text and "e" not in text else 2
    return FloatProperty(name=name, description=doc, default=row["default"], precision=max(2, decimals),
                         **bounds)


def add_option_properties():
    """Puts one property per schema option on the settings group; call before registering it."""
    for row in option_rows():
        _TargetSettings.__annotations__[option_property_name(row["name"])] = _option_property(row)


def _float32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def options_from_settings(settings):
    """The engine's options dict for the scene settings: every schema option, nested like a job file."""
    out = {}
    for row in engine.options_schema():
        value = getattr(settings, option_property_name(row["name"]))
        if row["type"] == "choice":
            value = next(c["name"] for c in row["choices"] if choice_identifier(row["name"], c["name"]) == value)
        elif row["type"] == "number":
            # A property at its default holds the default rounded to 32 bits: pass the core's exact one.
            value = row["default"] if value == _float32(row["default"]) else float(value)
        group, _, member = row["name"].rpartition(".")
        (out.setdefault(group, {}) if group else out)[member] = value
    return out


classes = (
    SKETCH_TRANSFER_PG_key,
    SKETCH_TRANSFER_PG_stroke,
    SKETCH_TRANSFER_PG_pair,
    SKETCH_TRANSFER_PG_target,
    SKETCH_TRANSFER_PG_settings,
)


def register_properties():
    bpy.types.Scene.sketch_transfer = PointerProperty(type=SKETCH_TRANSFER_PG_settings)


def unregister_properties():
    del bpy.types.Scene.sketch_transfer
