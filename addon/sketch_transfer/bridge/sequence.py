# SPDX-License-Identifier: GPL-3.0-or-later
"""Importing a mesh sequence (OBJ or PLY files, or a set of pose files), or a folder of PNG masks
(a 2D source), as one animated source.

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
from array import array

import bpy

from .. import blender_versions, jobfile, objio, plyio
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
        label = _LABELS.get(e.field, e.field or "Files")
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


def write_animated(context, name, source, rest_mesh, frames, rest, mode, y_up, cache_path, key_names):
    """The animated object: ``rest_mesh`` (its faces and frames[rest]) playing ``frames`` as
    ``source`` (a jobfile.Source) places them, as shape keys named ``key_names`` or a point cache.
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
        ob[SEQUENCE_RECORD] = {"files": list(source.frames), "offset": source.offset, "step": source.step,
                               "rest": rest, "mode": mode, "start": start, "kind": source.kind}
    except BaseException:
        remove_imported(ob)
        raise
    for other in context.view_layer.objects:
        if other.select_get():
            other.select_set(False)
    ob.select_set(True)
    context.view_layer.objects.active = ob
    return ob


# the 2D source's job-format fields -> the import operator's labels
_LABELS_2D = {"source.masks": "Files", "source.offset": "Offset", "source.step": "Step", "source.marker": "Start",
              "source.threshold": "Threshold", "source.channel": "Channel", "source.points": "Points",
              "source.apex_height": "Apex Height", "source.plane": "Scale", "source": "Masks"}


def import_masks(context, pattern, base_dir, *, offset=0.0, step=1.0, marker="top", threshold=128,
                 channel="luminance", points=200, apex_height=None, scale=0.01, origin=(0.0, 0.0, 0.0),
                 mode="SHAPE_KEYS", name=None, cache_path=None):
    """A folder of PNG masks (one silhouette a frame) as a 2D source (SPEC §7): the job format's
    'masks' source, read and built by the job reader (jobfile.masks_source / load_2d_source: traced
    contours, brought into correspondence from ``marker``, closed into bipyramids on the plane
    through ``origin`` facing the front view, ``scale`` units per pixel) and keyed like a sequence."""
    spec = {"marker": marker, "threshold": threshold, "channel": channel, "points": points,
            "plane": {"origin": list(origin), "x_axis": [1.0, 0.0, 0.0], "y_axis": [0.0, 0.0, -1.0],
                      "scale": scale}}
    if apex_height:
        spec["apex_height"] = apex_height
    try:
        source = jobfile.masks_source(pattern, base_dir, offset=offset, step=step, **spec)
        built, meshes = jobfile.load_2d_source(source, base_dir)
    except jobfile.JobError as e:
        label = _LABELS_2D.get(e.field, e.field or "Masks")
        text = str(e)[len(e.field) + 2:] if e.field and str(e).startswith(e.field + ": ") else str(e)
        raise BridgeError("%s: %s." % (label, text.rstrip("."))) from None
    frames = [array("f", meshes[i].positions) for i in range(len(source.frames))]
    return write_animated(context, name or _default_name(source.frames), source, meshes[0], frames, 0, mode, False,
                          cache_path, [_key_name(p) for p in source.frames])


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
