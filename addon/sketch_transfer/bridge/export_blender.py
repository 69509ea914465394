# SPDX-License-Identifier: GPL-3.0-or-later
"""Exports of the baked target through Blender's own exporters: the OBJ sequence through
``wm.obj_export`` with its animation options, Alembic through ``wm.alembic_export`` where the build
has it (none of the Debian builds here: 3.4.1, 4.3.2, 5.2.2).

The exporter writes into a fresh folder beside the destination, and the files are moved into place
only when the whole export succeeded, so a failed export leaves no partial sequence (and the files
of an earlier export as they were). Blender names the frames differently per version (3.4:
``name_1.obj``, 4.3 and later: ``name_0001.obj``); the files are renamed to the add-on's
``<target>_0001.obj`` in every version. The selection, which the exporters read, is changed for the
export and put back: an export changes nothing in the file and is no undo step.
"""

import os
import re
import shutil
import tempfile

import bpy

from .errors import BridgeError
from .frames import FrameRestore, frame_range


def has_operator(name):
    """Whether this Blender has the ``wm.NAME`` operator (Alembic and USD are build options)."""
    try:
        getattr(bpy.ops.wm, name).get_rna_type()
    except (KeyError, AttributeError):
        return False
    return True


def has_obj_exporter():
    return has_operator("obj_export")


def has_alembic():
    return has_operator("alembic_export")


class _OnlySelected:
    """Selects only ``ob`` (and makes it active) for an exporter, then puts the selection back."""

    def __init__(self, context, ob):
        self.layer = context.view_layer
        self.ob = ob

    def __enter__(self):
        self.selected = [o for o in self.layer.objects if o.select_get()]
        self.active = self.layer.objects.active
        for o in self.selected:
            o.select_set(False)
        self.ob.select_set(True)
        self.layer.objects.active = self.ob
        return self

    def __exit__(self, *exc):
        self.ob.select_set(False)
        for o in self.selected:
            if o.name in self.layer.objects:
                o.select_set(True)
        self.layer.objects.active = self.active
        return False


def suggested_path(previous, made_for, name, ext):
    """The file an export dialog offers for target ``name``. Blender keeps an operator's last file path, so
    after exporting target A the dialog for target B would offer A's file: ``made_for`` is the target the
    previous path was suggested for. The same target keeps the user's last choice; another target gets its own
    name in the same folder; a first export gets the target's name."""
    base = bpy.path.ensure_ext(bpy.path.clean_name(name) if name else "sketch_transfer", ext)
    if not previous:
        return base
    if made_for == name:
        return previous
    return os.path.join(os.path.dirname(previous), base)


def _run(op, what, **kwargs):
    try:
        result = op(**kwargs)
    except RuntimeError as e:
        lines = [line.strip() for line in str(e).splitlines() if line.strip()]
        detail = lines[-1] if lines else "unknown error"
        raise BridgeError("The %s exporter failed: %s." % (what, detail.rstrip("."))) from None
    if "FINISHED" not in result:
        raise BridgeError("The %s exporter did not finish." % what)


def _move_into_place(pairs):
    """Moves (from, to) files; refuses before moving anything if a destination is a folder, and on
    a failure part way removes what it had moved."""
    for _src, dst in pairs:
        if os.path.isdir(dst):
            raise IsADirectoryError(21, "a folder has the name of a frame file", dst)
    moved = []
    try:
        for src, dst in pairs:
            os.replace(src, dst)
            moved.append(dst)
    except BaseException:
        for dst in moved:
            try:
                os.remove(dst)
            except OSError:
                pass
        raise


def export_obj_sequence(scene, ob, directory, start=None, end=None):
    """Writes the evaluated ``ob`` at every integer frame from start to end with ``wm.obj_export``
    (Blender world space and axes, Z up; normals and UVs as Blender writes them; no materials) as
    ``<name>_<frame:04d>.obj`` in ``directory``. Returns the paths."""
    if start is None or end is None:
        start, end = frame_range(scene)
    directory = bpy.path.abspath(directory)
    stem = bpy.path.clean_name(ob.name)
    os.makedirs(directory, exist_ok=True)
    work = tempfile.mkdtemp(prefix=".sketch_transfer_export_", dir=directory)
    try:
        with FrameRestore(scene), _OnlySelected(bpy.context, ob):
            _run(bpy.ops.wm.obj_export, "OBJ", filepath=os.path.join(work, stem + "_.obj"),
                 export_animation=True, start_frame=start, end_frame=end, export_selected_objects=True,
                 apply_modifiers=True, export_eval_mode="DAG_EVAL_VIEWPORT", export_materials=False,
                 forward_axis="Y", up_axis="Z")
        found = {}
        pattern = re.compile(re.escape(stem) + r"_0*(\d+)\.obj$")
        for name in os.listdir(work):
            m = pattern.match(name)
            if m:
                found[int(m.group(1))] = os.path.join(work, name)
        wanted = list(range(start, end + 1))
        missing = [f for f in wanted if f not in found]
        if missing:
            raise BridgeError("The OBJ exporter wrote no file for frame %d (%d of %d frames missing); nothing was "
                              "written." % (missing[0], len(missing), len(wanted)))
        pairs = [(found[f], os.path.join(directory, "%s_%04d.obj" % (stem, f))) for f in wanted]
        _move_into_place(pairs)
        return [dst for _src, dst in pairs]
    finally:
        shutil.rmtree(work, ignore_errors=True)


def export_alembic(scene, ob, filepath, start=None, end=None):
    """Writes ``ob`` evaluated at every frame from start to end into one Alembic file with
    ``wm.alembic_export`` (only where this Blender was built with Alembic)."""
    if not has_alembic():
        raise BridgeError("This Blender (%s) was built without Alembic: export an OBJ sequence, FBX or a "
                          "point cache instead." % bpy.app.version_string)
    if start is None or end is None:
        start, end = frame_range(scene)
    path = bpy.path.abspath(filepath)
    directory = os.path.dirname(path) or "."
    os.makedirs(directory, exist_ok=True)
    work = tempfile.mkdtemp(prefix=".sketch_transfer_export_", dir=directory)
    try:
        tmp = os.path.join(work, os.path.basename(path))
        with FrameRestore(scene), _OnlySelected(bpy.context, ob):
            _run(bpy.ops.wm.alembic_export, "Alembic", filepath=tmp, start=start, end=end, selected=True,
                 as_background_job=False, evaluation_mode="VIEWPORT")
        if not os.path.isfile(tmp):
            raise BridgeError("The Alembic exporter wrote no file; nothing was written.")
        os.replace(tmp, path)
        return path
    finally:
        shutil.rmtree(work, ignore_errors=True)
