# SPDX-License-Identifier: GPL-3.0-or-later
"""Exports of the baked target: an OBJ sequence, FBX and Alembic (the last two, and the OBJ sequence
where Blender has it, through Blender's exporters: export_blender.py)."""

import array
import os

import bpy

from .. import objio
from . import export_blender
from .bake_write import bake_record
from .errors import BridgeError
from .frames import FrameRestore, frame_range
from .meshdata import _co, _depsgraph, transform_flat


def require_bake(ob):
    """An export of a target without a bake would be its static mesh: refused."""
    if bake_record(ob) is None:
        raise BridgeError("'%s' has no bake to export: press Bake first (without one the export would "
                          "hold the static mesh)." % ob.name)


def export_obj_sequence(scene, ob, directory, start=None, end=None, exporter="AUTO"):
    """Writes the evaluated ``ob`` at each integer frame as ``<name>_<frame>.obj`` (world space,
    Blender's axes: Z up). Returns the list of file paths written. On a failure no partial sequence
    is left. ``exporter``: 'BLENDER' (``wm.obj_export``, export_blender.py), 'BUILTIN' (objio's
    writer: positions as the shortest text that reads back as the same double, no normals or UVs),
    'AUTO' (Blender's where this Blender has it)."""
    require_bake(ob)
    if exporter == "BLENDER" or (exporter == "AUTO" and export_blender.has_obj_exporter()):
        return export_blender.export_obj_sequence(scene, ob, directory, start, end)
    if exporter not in ("AUTO", "BUILTIN"):
        raise BridgeError("Unknown OBJ exporter '%s' (AUTO, BLENDER or BUILTIN)." % exporter)
    paths = []
    try:
        return _write_obj_sequence(scene, ob, directory, start, end, paths)
    except BaseException:
        for path in paths:
            try:
                os.remove(path)
            except OSError:
                pass
        raise


def _write_obj_sequence(scene, ob, directory, start, end, paths):
    if start is None or end is None:
        start, end = frame_range(scene)
    directory = bpy.path.abspath(directory)
    stem = bpy.path.clean_name(ob.name)
    with FrameRestore(scene):
        for frame in range(start, end + 1):
            scene.frame_set(frame)
            ob_eval = ob.evaluated_get(_depsgraph())
            mesh = ob_eval.to_mesh()
            try:
                positions = transform_flat(_co(mesh.vertices, len(mesh.vertices)), ob_eval.matrix_world)
                sizes = array.array("i", [0]) * len(mesh.polygons)
                mesh.polygons.foreach_get("loop_total", sizes)
                indices = array.array("i", [0]) * len(mesh.loops)
                mesh.loops.foreach_get("vertex_index", indices)
            finally:
                ob_eval.to_mesh_clear()
            path = os.path.join(directory, "%s_%04d.obj" % (stem, frame))
            objio.write_obj(path, positions, objio.ObjMesh(positions, None, sizes, indices),
                            comment="Sketch Transfer: %s at frame %d (Blender world space, Z up)" % (ob.name, frame))
            paths.append(path)
    return paths


def export_fbx(scene, ob, filepath):
    """Exports ``ob`` with its baked shape keys and their animation with Blender's FBX exporter.

    The exporter writes shape-key animation only in its scene-wide animation stack, which it makes
    only when "All Actions" and "NLA Strips" are off (the bake's action lives on the shape-key
    datablock, not on the object).
    """
    require_bake(ob)
    try:
        with bpy.context.temp_override(selected_objects=[ob], active_object=ob, object=ob):
            result = bpy.ops.export_scene.fbx(filepath=bpy.path.abspath(filepath), use_selection=True,
                                              object_types={"MESH"}, bake_anim=True,
                                              bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                                              bake_anim_force_startend_keying=True,
                                              bake_anim_simplify_factor=0.0,
                                              add_leaf_bones=False)
    except RuntimeError as e:
        lines = [line.strip() for line in str(e).splitlines() if line.strip()]
        detail = next((line for line in reversed(lines) if "Error" in line and "Location" not in line),
                      lines[-1] if lines else "unknown error")
        raise BridgeError("The FBX exporter failed: %s." % detail.rstrip(".")) from None
    if "FINISHED" not in result:
        raise BridgeError("The FBX exporter failed to write '%s'." % filepath)
    return filepath


def export_alembic(scene, ob, filepath, start=None, end=None):
    """The baked ``ob`` as one Alembic file (only where this Blender was built with Alembic)."""
    require_bake(ob)
    return export_blender.export_alembic(scene, ob, filepath, start, end)
