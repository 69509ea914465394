# SPDX-License-Identifier: GPL-3.0-or-later
"""Importing a mesh sequence (OBJ or PLY files, or a set of pose files), or a 2D source (a folder of
PNG masks, an SVG sequence, or a Movie Clip's Mask sampled per frame), as one animated source.

The files are found and placed on the timeline by the job format's own reader
(:func:`jobfile.sequence_source`: a glob pattern sorted by name, or a list of files, with ``offset``
and ``step``), so that an imported sequence plays exactly as the same source does in a job: file i
is shown from timeline frame ``offset + i * step`` until the next one starts, the first file before
the start and the last one after the end (timeline frame 0 is the scene's start frame here).

Every file is read and checked before any Blender data is made, and a point cache is written
before the object is, so a failure leaves the file as it was. The result is one mesh object, its
mesh the rest file (the first one or a chosen one), animated either by one relative shape key per
other file, each keyed on (value 1) for its own frames with constant interpolation, or by a PC2
point cache with one sample per frame, read by a Mesh Cache modifier.
"""

import math
import os
import re
import tempfile
from array import array

import bpy

from .. import blender_versions, jobfile, objio, plyio, sources2d
from .errors import BridgeError
from .pc2 import write_pc2

READERS = {".obj": (objio.read_obj, objio.ObjError), ".ply": (plyio.read_ply, plyio.PlyError)}
EXTENSIONS = tuple(READERS)
# the job format's field -> the import operator's label
_LABELS = {"source.frames": "Files", "source.offset": "Offset", "source.step": "Step"}
SEQUENCE_RECORD = "_sketch_transfer_sequence"
CACHE_MODIFIER = "Sketch Transfer Sequence"


def find_files(files, base_dir, offset=0.0, step=1.0):
    """The jobfile.Source of the sequence (its ``frames`` the absolute paths, in order)."""
    try:
        source = jobfile.sequence_source(files, base_dir, offset=offset, step=step)
    except jobfile.JobError as e:
        # 'source.frames[3]' (one file of a list) is the Files setting too
        label = _LABELS.get(re.sub(r"\[\d+\]$", "", e.field or ""), e.field or "Files")
        text = str(e)[len(e.field) + 2:] if e.field and str(e).startswith(e.field + ": ") else str(e)
        raise BridgeError("%s: %s." % (label, text.rstrip("."))) from None
    for path in source.frames:
        if os.path.splitext(path)[1].lower() not in READERS:
            raise BridgeError("'%s' is neither an OBJ nor a PLY file: a sequence is made of .obj or .ply files."
                              % os.path.basename(path))
    return source


def read_frame(path):
    read, error = READERS[os.path.splitext(path)[1].lower()]
    try:
        return read(path)
    except error as e:
        raise BridgeError("Cannot read '%s': %s." % (os.path.basename(path), str(e).rstrip("."))) from None
    except OSError as e:
        raise BridgeError("Cannot read '%s': %s." % (os.path.basename(path), e.strerror or e)) from None


def read_sequence(source, rest=0, progress=None):
    """(rest ObjMesh, [array('f') positions per file]): every file read and checked. ``progress(i, n)``
    is called after each file."""
    paths = source.frames
    n = len(paths)
    if not 0 <= rest < n:
        raise BridgeError("Rest File %d does not exist: the sequence has %d file%s (1 to %d)."
                          % (rest + 1, n, "" if n == 1 else "s", n))
    first = read_frame(paths[0])
    rest_mesh = first if rest == 0 else None
    frames = []
    for i, path in enumerate(paths):
        mesh = first if i == 0 else read_frame(path)
        if mesh.vertex_count != first.vertex_count:
            raise BridgeError("'%s' has {:,} vertices, the first ('%s') has {:,}: every file of a sequence needs "
                              "the same vertices in the same order.".format(mesh.vertex_count, first.vertex_count)
                              % (os.path.basename(path), os.path.basename(paths[0])))
        if i == rest:
            rest_mesh = mesh
        frames.append(array("f", mesh.positions))
        if progress is not None:
            progress(i + 1, n)
    if rest_mesh.vertex_count == 0:
        raise BridgeError("'%s' has no vertices." % os.path.basename(paths[rest]))
    if rest_mesh.is_point_cloud:
        raise BridgeError("'%s' has no faces: a source must be a mesh with faces (choose another Rest File)."
                          % os.path.basename(paths[rest]))
    return rest_mesh, frames


def key_times(source, start):
    """The Blender frame at which each file starts: start + offset + i * step."""
    return [start + source.offset + i * source.step for i in range(len(source.frames))]


def _new_object(context, name, rest_mesh, y_up):
    me = bpy.data.meshes.new(name)
    p, sizes, indices = rest_mesh.positions, rest_mesh.face_sizes, rest_mesh.face_indices
    faces, at = [], 0
    for size in sizes:
        faces.append(indices[at:at + size])
        at += size
    me.from_pydata([p[i:i + 3] for i in range(0, len(p), 3)], [], faces)
    me.update(calc_edges=True)
    ob = bpy.data.objects.new(name, me)
    if y_up:
        ob.rotation_euler = (math.radians(90.0), 0.0, 0.0)  # file Y up -> Blender Z up, as Blender's importers
    context.collection.objects.link(ob)
    return ob


def _key_curves(ob, names, times, action_name):
    """Keys shape key i to 1 from times[i] until times[i + 1] (0 elsewhere), constant interpolation;
    names[i] is None for the rest file, which has no key."""
    key = ob.data.shape_keys
    action = bpy.data.actions.new(action_name)
    blender_versions.assign_action(key, action)
    last = len(times) - 1
    for i, name in enumerate(names):
        if name is None:
            continue
        points = [(times[i], 1.0)]
        if i > 0:
            points.insert(0, (times[i - 1], 0.0))
        if i < last:
            points.append((times[i + 1], 0.0))
        fc = blender_versions.new_fcurve(key, action, 'key_blocks["%s"].value' % name)
        fc.keyframe_points.add(len(points))
        fc.keyframe_points.foreach_set("co", [c for p in points for c in p])
        for kp in fc.keyframe_points:
            kp.interpolation = "CONSTANT"
        fc.update()
    return action


def import_sequence(context, files, base_dir, *, offset=0.0, step=1.0, rest=0, mode="SHAPE_KEYS", name=None,
                    y_up=True, cache_path=None, progress=None):
    """Imports the sequence as one animated mesh object and returns it (made active and selected).

    files      a glob pattern (relative to base_dir) or a list of files, as a job's source 'frames'
    rest       index of the rest file (the mesh itself; default the first)
    mode       'SHAPE_KEYS' or 'CACHE' (a PC2 file at cache_path and a Mesh Cache modifier)
    """
    source = find_files(files, base_dir, offset, step)
    rest_mesh, frames = read_sequence(source, rest, progress)
    return write_animated(context, name or _default_name(source.frames), source, rest_mesh, frames, rest, mode,
                          y_up, cache_path, [_key_name(p) for p in source.frames])


def write_animated(context, name, source, rest_mesh, frames, rest, mode, y_up, cache_path, key_names, record=None):
    """The animated object: ``rest_mesh`` (its faces and frames[rest]) playing ``frames`` as
    ``source`` (a jobfile.Source) places them, as shape keys named ``key_names`` or a point cache.
    ``record`` (a dict) replaces or adds entries of the object's SEQUENCE_RECORD.
    Anything that can fail before the object exists (the cache file) is done first; a failure after
    removes the object again."""
    scene = context.scene
    start = scene.frame_start
    times = key_times(source, start)
    if mode == "CACHE":
        if not cache_path:
            cache_path = "//%s.pc2" % bpy.path.clean_name(name)
        if cache_path.startswith("//") and not bpy.data.filepath:
            raise BridgeError("Save the .blend file first, or give an absolute Cache File path.")
        last = int(math.ceil(times[-1] - 1e-9))
        samples = [frames[source.frame_at(f - start)] for f in range(start, max(start, last) + 1)]
        write_pc2(bpy.path.abspath(cache_path), samples, start, 1.0)
    elif mode != "SHAPE_KEYS":
        raise BridgeError("Unknown storage '%s' (Shape Keys or Point Cache)." % mode)
    ob = _new_object(context, name, rest_mesh, y_up)
    try:
        names = [None] * len(frames)
        if mode == "CACHE":
            mod = ob.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
            mod.cache_format = "PC2"
            mod.filepath = cache_path
            mod.time_mode = "FRAME"
            mod.play_mode = "SCENE"
            mod.interpolation = "LINEAR"
            mod.forward_axis = "POS_Y"
            mod.up_axis = "POS_Z"
            mod.frame_scale = 1.0
            mod.frame_start = float(start)  # sample = frame - start
        elif len(frames) > 1:
            ob.shape_key_add(name="Basis", from_mix=False)
            for i, f in enumerate(frames):
                if i == rest:
                    continue
                kb = ob.shape_key_add(name=key_names[i], from_mix=False)
                kb.data.foreach_set("co", f)
                kb.value = 0.0
                names[i] = kb.name
            _key_curves(ob, names, times, "%s sequence" % name)
        rec = {"files": list(source.frames), "offset": source.offset, "step": source.step,
               "rest": rest, "mode": mode, "start": start, "kind": source.kind}
        rec.update(record or {})
        ob[SEQUENCE_RECORD] = rec
    except BaseException:
        remove_imported(ob)
        raise
    for other in context.view_layer.objects:
        if other.select_get():
            other.select_set(False)
    ob.select_set(True)
    context.view_layer.objects.active = ob
    return ob


# the 2D source's job-format fields -> the import operators' labels
_LABELS_2D = {"source.masks": "Files", "source.svg": "Files", "source.contours": "Mask", "source.offset": "Offset",
              "source.step": "Step", "source.marker": "Start", "source.threshold": "Threshold",
              "source.channel": "Channel", "source.tolerance": "Tolerance", "source.points": "Points",
              "source.apex_height": "Apex Height", "source.plane": "Scale", "source": "Source"}


def _front_plane(origin, scale):
    """The image upright in Blender's front (XZ) plane: pixel (x, y), y down, at origin + scale * (x, 0, -y)."""
    return {"origin": list(origin), "x_axis": [1.0, 0.0, 0.0], "y_axis": [0.0, 0.0, -1.0], "scale": scale}


def load_2d(kind, files, base_dir, *, offset=0.0, step=1.0, marker="top", points=200, apex_height=None,
            scale=0.01, origin=(0.0, 0.0, 0.0), name=None, **extra):
    """(jobfile.Source, [ObjMesh per frame]) of a 2D source read by the job reader exactly as a job's
    source of ``kind`` ('masks', 'svg' or 'contours') with these keys (``extra``: threshold and
    channel, or tolerance): contours read, put into correspondence from ``marker``, closed into
    bipyramids on the front plane through ``origin``, ``scale`` units per pixel. Errors are
    BridgeErrors that use the import operators' labels."""
    spec = {"marker": marker, "points": points, "plane": _front_plane(origin, scale)}
    spec.update(extra)
    if apex_height:
        spec["apex_height"] = apex_height
    try:
        source = jobfile.source_2d(kind, files, base_dir, offset=offset, step=step, name=name, **spec)
        _built, meshes = jobfile.load_2d_source(source, base_dir)
    except jobfile.JobError as e:
        label = _LABELS_2D.get(e.field, e.field or "Source")
        text = str(e)[len(e.field) + 2:] if e.field and str(e).startswith(e.field + ": ") else str(e)
        raise BridgeError("%s: %s." % (label, text.rstrip("."))) from None
    return source, [meshes[i] for i in range(len(source.frames))]


def import_2d(context, kind, files, base_dir, *, mode="SHAPE_KEYS", name=None, cache_path=None, **spec):
    """A 2D source (SPEC §7) from a folder or glob of PNG masks (``kind`` 'masks') or SVG files
    ('svg') as one animated mesh, keyed like a sequence; ``spec`` as :func:`load_2d`."""
    source, meshes = load_2d(kind, files, base_dir, **spec)
    frames = [array("f", m.positions) for m in meshes]
    return write_animated(context, name or _default_name(source.frames), source, meshes[0], frames, 0, mode, False,
                          cache_path, [_key_name(p) for p in source.frames])


def import_masks(context, pattern, base_dir, *, offset=0.0, step=1.0, marker="top", threshold=128,
                 channel="luminance", points=200, apex_height=None, scale=0.01, origin=(0.0, 0.0, 0.0),
                 mode="SHAPE_KEYS", name=None, cache_path=None):
    """A folder of PNG masks (one silhouette a frame) as a 2D source: the job format's 'masks'
    source (jobfile.source_2d / load_2d_source: traced contours, brought into correspondence from
    ``marker``, closed into bipyramids on the plane through ``origin`` facing the front view,
    ``scale`` units per pixel), keyed like a sequence."""
    return import_2d(context, "masks", pattern, base_dir, offset=offset, step=step, marker=marker,
                     threshold=threshold, channel=channel, points=points, apex_height=apex_height, scale=scale,
                     origin=origin, mode=mode, name=name, cache_path=cache_path)


def import_svg(context, pattern, base_dir, *, offset=0.0, step=1.0, marker="top", tolerance=0.25, points=200,
               apex_height=None, scale=0.01, origin=(0.0, 0.0, 0.0), mode="SHAPE_KEYS", name=None, cache_path=None):
    """An SVG sequence (one file a frame, the first closed shape of each: docs/2d-sources.md) as a 2D
    source: the job format's 'svg' source, otherwise as :func:`import_masks`."""
    return import_2d(context, "svg", pattern, base_dir, offset=offset, step=step, marker=marker,
                     tolerance=tolerance, points=points, apex_height=apex_height, scale=scale, origin=origin,
                     mode=mode, name=name, cache_path=cache_path)


# ------------------------------------------------------------------------------------------------
# A Movie Clip's Mask: one spline sampled at every frame into a contour in the clip's pixels
# ------------------------------------------------------------------------------------------------

def clip_frames(clip):
    """The scene frames a Movie Clip covers: (first, last)."""
    return clip.frame_start, clip.frame_start + max(1, clip.frame_duration) - 1


def mask_to_pixels(clip):
    """The map from Mask coordinates to the clip's pixels (x right, y down, pixel (i, j)'s centre at
    (i, j) as for traced PNG masks: docs/2d-sources.md). A Mask stores points in the normalized frame
    (0..1) with the longer side's aspect taken out (Blender's BKE_mask_coord_from_frame); the frame is
    the clip's size times its display aspect."""
    w, h = clip.size[0], clip.size[1]
    ax, ay = tuple(clip.display_aspect) if hasattr(clip, "display_aspect") else (1.0, 1.0)
    fw, fh = w * ax, h * ay

    def convert(x, y):
        if fw < fh:
            x = (x - 0.5) * (fh / fw) + 0.5
        elif fw > fh:
            y = (y - 0.5) * (fw / fh) + 0.5
        return x * fw - 0.5, (1.0 - y) * fh - 0.5

    return convert


def _bezier_points(p0, p1, p2, p3):
    """Points of the cubic Bezier p0..p3 (pixels) without its end point: straight segments give p0
    alone, curved ones one point every ~2 pixels of their control polygon (at most 64)."""
    cx, cy = p3[0] - p0[0], p3[1] - p0[1]
    chord = math.hypot(cx, cy)

    def off_line(p):
        if chord < 1e-12:
            return math.hypot(p[0] - p0[0], p[1] - p0[1])
        return abs((p[0] - p0[0]) * cy - (p[1] - p0[1]) * cx) / chord

    if off_line(p1) < 1e-3 and off_line(p2) < 1e-3:
        return [p0]
    length = math.dist(p0, p1) + math.dist(p1, p2) + math.dist(p2, p3)
    n = max(2, min(64, int(math.ceil(length / 2.0))))
    out = []
    for k in range(n):
        t = k / n
        u = 1.0 - t
        a, b, c, d = u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t
        out.append((a * p0[0] + b * p1[0] + c * p2[0] + d * p3[0], a * p0[1] + b * p1[1] + c * p2[1] + d * p3[1]))
    return out


def spline_contour(spline, convert):
    """The closed outline of a cyclic Mask spline as pixel points (its Bezier segments sampled)."""
    pts = [(convert(*p.handle_left), convert(*p.co), convert(*p.handle_right)) for p in spline.points]
    out = []
    n = len(pts)
    for i in range(n):
        _hl0, c0, hr0 = pts[i]
        hl1, c1, _hr1 = pts[(i + 1) % n]
        out.extend(_bezier_points(c0, hr0, hl1, c1))
    return out


def _mask_spline(mask, layer_name, spline_number):
    """(layer, 1-based spline number) of the Mask, checked; errors name what exists."""
    if mask is None:
        raise BridgeError("Choose the Mask to import.")
    if len(mask.layers) == 0:
        raise BridgeError("Mask '%s' has no layers: draw the outline in the Movie Clip Editor's Mask mode first."
                          % mask.name)
    if layer_name:
        if layer_name not in mask.layers:
            raise BridgeError("Mask '%s' has no layer '%s' (its layers: %s)."
                              % (mask.name, layer_name, ", ".join("'%s'" % l.name for l in mask.layers)))
        layer = mask.layers[layer_name]
    else:
        i = mask.active_layer_index
        layer = mask.layers[i if 0 <= i < len(mask.layers) else 0]
    n = len(layer.splines)
    if n == 0:
        raise BridgeError("Layer '%s' of Mask '%s' has no spline." % (layer.name, mask.name))
    if not 1 <= spline_number <= n:
        raise BridgeError("Spline %d does not exist: layer '%s' of Mask '%s' has %d spline%s (1 to %d)."
                          % (spline_number, layer.name, mask.name, n, "" if n == 1 else "s", n))
    spline = layer.splines[spline_number - 1]
    if not spline.use_cyclic:
        raise BridgeError("Spline %d of layer '%s' is open: a 2D source needs a closed outline (turn on Cyclic)."
                          % (spline_number, layer.name))
    if len(spline.points) < 3:
        raise BridgeError("Spline %d of layer '%s' has %d point%s: an outline needs at least 3."
                          % (spline_number, layer.name, len(spline.points), "" if len(spline.points) == 1 else "s"))
    return layer, spline_number


def _shoelace(c):
    return 0.5 * sum(c[i][0] * c[i - 1][1] - c[i - 1][0] * c[i][1] for i in range(len(c)))


def mask_contours(context, clip, mask, layer_name="", spline_number=1, frames=None):
    """The outline of one spline of ``mask`` at each scene frame of ``frames`` (default: every frame
    of the clip) in the clip's pixels: (layer name, [(frame, [(x, y), ...])]). The Mask is read as evaluated at each
    frame (its shape keys and parenting to tracks applied); the current frame is put back."""
    if clip is None:
        raise BridgeError("Choose the Movie Clip the Mask was drawn on.")
    if clip.size[0] <= 0 or clip.size[1] <= 0:
        raise BridgeError("Movie Clip '%s' has no picture (size %d x %d): is its file '%s' there?"
                          % (clip.name, clip.size[0], clip.size[1], clip.filepath))
    layer, number = _mask_spline(mask, layer_name, spline_number)
    layer_name = layer.name
    frames = list(frames if frames is not None else range(clip_frames(clip)[0], clip_frames(clip)[1] + 1))
    if not frames:
        raise BridgeError("No frames to sample.")
    convert = mask_to_pixels(clip)
    scene = context.scene
    current, subframe = scene.frame_current, scene.frame_subframe
    out = []
    try:
        for f in frames:
            scene.frame_set(f)
            ev = mask.evaluated_get(context.evaluated_depsgraph_get())
            contour = spline_contour(ev.layers[layer_name].splines[number - 1], convert)
            if len({(round(x, 6), round(y, 6)) for x, y in contour}) < 3 or abs(_shoelace(contour)) < 1e-9:
                raise BridgeError("Frame %d: spline %d of layer '%s' encloses no area (its points coincide or lie "
                                  "on one line)." % (f, number, layer_name))
            out.append((f, contour))
    finally:
        scene.frame_set(current, subframe=subframe)
    return layer_name, out


def import_clip_mask(context, clip, mask, *, layer="", spline=1, frame_start=None, frame_end=None, frame_step=1,
                     marker="top", points=200, apex_height=None, scale=0.01, origin=(0.0, 0.0, 0.0),
                     mode="SHAPE_KEYS", name=None, cache_path=None):
    """A Movie Clip's Mask as a 2D source: one spline of a layer sampled at every ``frame_step``-th
    scene frame from ``frame_start`` to ``frame_end`` (default the clip's frames) into outlines in the
    clip's pixels, then read by the job reader as a 'contours' source (written to a temporary
    contour file) and keyed so that each outline shows from the frame it was sampled at."""
    if frame_step < 1:
        raise BridgeError("Frame Step is %d: it must be 1 or more." % frame_step)
    first, last = clip_frames(clip) if clip is not None else (1, 1)
    first = first if frame_start is None else frame_start
    last = last if frame_end is None else frame_end
    if first > last:
        raise BridgeError("First Frame %d is after Last Frame %d." % (first, last))
    layer, sampled = mask_contours(context, clip, mask, layer, spline, range(first, last + 1, frame_step))
    scene = context.scene
    with tempfile.TemporaryDirectory(prefix="sketch-transfer-mask-") as tmp:
        path = os.path.join(tmp, "contours.json")
        sources2d.save_contours_json(path, [c for _f, c in sampled], tuple(clip.size))
        source, meshes = load_2d("contours", path, tmp, offset=first - scene.frame_start, step=frame_step,
                                 marker=marker, points=points, apex_height=apex_height, scale=scale, origin=origin,
                                 name=mask.name)
    frames = [array("f", m.positions) for m in meshes]
    record = {"files": [], "clip": clip.name, "mask": mask.name, "layer": layer, "spline": spline,
              "frames": [f for f, _c in sampled]}
    return write_animated(context, (name or mask.name)[:60], source, meshes[0], frames, 0, mode, False, cache_path,
                          ["frame %04d" % f for f, _c in sampled], record)


def remove_imported(ob):
    """Removes an object made by import_sequence with its mesh, shape keys and action."""
    me = ob.data
    key = me.shape_keys
    action = key.animation_data.action if key is not None and key.animation_data is not None else None
    if key is not None:
        ob.shape_key_clear()
    if action is not None:
        bpy.data.actions.remove(action)
    bpy.data.objects.remove(ob)
    bpy.data.meshes.remove(me)


def _stem(path):
    return os.path.splitext(os.path.basename(path))[0]


def _key_name(path):
    return _stem(path)[:60]


def _default_name(paths):
    folder = os.path.basename(os.path.dirname(paths[0]))
    return (folder or _stem(paths[0]))[:60]
