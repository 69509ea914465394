# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared helpers of the Blender tests (imported by every blender_tests/test_*.py inside Blender).

Puts the add-on folder (``--addon PATH`` after ``--``, default ``<repo>/addon``) on sys.path,
registers the add-on once, builds scenes from ../shared/data, and runs a test module with a last
machine-readable line that run.py sums up.
"""

import array
import math
import os
import sys
import unittest

import bpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _arg(name, default=None):
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if name in argv:
        i = argv.index(name)
        if i + 1 < len(argv):
            return argv[i + 1]
    return default


ADDON = _arg("--addon", os.path.join(ROOT, "addon"))
if ADDON not in sys.path:
    sys.path.insert(0, ADDON)

import sketch_transfer  # noqa: E402  (needs the path above)
from sketch_transfer import engine, objio  # noqa: E402
from sketch_transfer.tests import prerequisites  # noqa: E402


def register():
    if not hasattr(bpy.types.Scene, "sketch_transfer"):
        sketch_transfer.register()


def unregister():
    if hasattr(bpy.types.Scene, "sketch_transfer"):
        sketch_transfer.unregister()


def data_dir():
    """The shared data folder, or None when it is absent (where it is looked for and what a missing
    prerequisite means: addon/sketch_transfer/tests/prerequisites.py, shared with the Python tests)."""
    return prerequisites.folder()


def require_data(testcase, *parts):
    """The shared data folder (or `parts` inside it); absent: a skip naming the folders looked in,
    a failure under CI=true."""
    return prerequisites.require_data(*parts)


def require_core(testcase):
    if not engine.core_available():
        try:
            engine._core()
        except engine.CoreUnavailableError as e:
            prerequisites.unavailable(f"compiled core not available: {e}")


def empty_scene():
    """A new empty scene as the context's scene (the add-on stays registered)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    register()
    return bpy.context.scene


def read_obj(path):
    """(vertices, faces) of an OBJ file: [(x, y, z)], [(i, j, k, ...)] with 0-based indices."""
    mesh = objio.read_obj(path)
    p = mesh.positions
    verts = list(zip(p[0::3], p[1::3], p[2::3]))
    faces, at = [], 0
    for size in mesh.face_sizes:
        faces.append(tuple(mesh.face_indices[at:at + size]))
        at += size
    return verts, faces


def mesh_object(name, verts, faces, collection=None):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    ob = bpy.data.objects.new(name, me)
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def key_frames(key, name, frame, neighbours):
    """Keys shape key ``name`` to 1 at ``frame`` and 0 at each frame in ``neighbours``."""
    kb = key.key_blocks[name]
    for f, v in [(frame, 1.0)] + [(n, 0.0) for n in neighbours]:
        kb.value = v
        kb.keyframe_insert("value", frame=f)
    kb.value = 0.0


def animated_source(name, paths, first_frame=1, collection=None):
    """A mesh animated by one relative shape key per file after the first, keyed on the timeline:
    at frame first_frame + i the evaluated mesh is exactly file i."""
    verts, faces = read_obj(paths[0])
    ob = mesh_object(name, verts, faces, collection)
    ob.shape_key_add(name="Basis", from_mix=False)
    for i, path in enumerate(paths[1:], start=1):
        v, _ = read_obj(path)
        if len(v) != len(verts):
            raise RuntimeError("%s has %d vertices, %s has %d" % (path, len(v), paths[0], len(verts)))
        kb = ob.shape_key_add(name="frame %04d" % (i + 1), from_mix=False)
        kb.data.foreach_set("co", array.array("f", [c for p in v for c in p]))
    key = ob.data.shape_keys
    n = len(paths)
    for i in range(1, n):
        f = first_frame + i
        key_frames(key, "frame %04d" % (i + 1), f, [x for x in (f - 1, f + 1) if first_frame <= x < first_frame + n])
    return ob


def flat(points):
    return array.array("d", [c for p in points for c in p])


def world_points(ob, points):
    m = ob.matrix_world
    return [tuple(m @ Vector(p)) for p in points]


def max_abs_diff(a, b):
    if len(a) != len(b):
        raise AssertionError("lengths differ: %d and %d" % (len(a), len(b)))
    return max((abs(x - y) for x, y in zip(a, b)), default=0.0)


def key_co(kb):
    n = len(kb.data)
    buf = array.array("f", bytes(12 * n))
    kb.data.foreach_get("co", buf)
    return buf


def evaluated_co(ob):
    dg = bpy.context.evaluated_depsgraph_get()
    ob_eval = ob.evaluated_get(dg)
    me = ob_eval.to_mesh()
    try:
        buf = array.array("f", bytes(12 * len(me.vertices)))
        me.vertices.foreach_get("co", buf)
    finally:
        ob_eval.to_mesh_clear()
    return buf


def run(module_name="__main__"):
    """Runs the TestCases of ``module_name``; prints the summary line; exits 1 on failure."""
    module = sys.modules[module_name]
    suite = unittest.defaultTestLoader.loadTestsFromModule(module)
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2)
    result = runner.run(suite)
    failed = len(result.failures) + len(result.errors) + len(getattr(result, "unexpectedSuccesses", []))
    skipped = len(result.skipped)
    passed = max(0, result.testsRun - failed - skipped)  # a failed setUpClass counts as an error only
    print("SKETCH_TRANSFER_TESTS passed=%d failed=%d skipped=%d" % (passed, failed, skipped))
    sys.stdout.flush()
    if failed:
        sys.exit(1)


# ------------------------------------------------------------------------------------------------
# A small synthetic scene: a bending tube drives a thicker tube (binds in well under a second)
# ------------------------------------------------------------------------------------------------

TUBE_FRAMES = 9


def tube_source_frames():
    """Local positions of the source tube at frames 1..TUBE_FRAMES (frame 1 = rest), computed
    outside Blender with the CLI's generators."""
    from sketch_transfer import shapes

    rest, tris = shapes.tube(0.2, 2.0, 20, 16)
    frames = []
    for i in range(TUBE_FRAMES):
        angle = 0.5 * math.pi * i / (TUBE_FRAMES - 1)
        frames.append(shapes.bend(rest, angle, 2.0))
    return frames, tris


def tube_target():
    from sketch_transfer import shapes

    return shapes.tube(0.35, 2.4, 30, 24)


def _object_from_arrays(name, positions, tris):
    verts = [tuple(positions[i:i + 3]) for i in range(0, len(positions), 3)]
    faces = [tuple(tris[i:i + 3]) for i in range(0, len(tris), 3)]
    return mesh_object(name, verts, faces)


def tube_scene(user_key=True):
    """Scene with 'Bender' (animated source, frames 1..9) and 'Tube' (target), both placed away
    from the origin with rotations, one pair 'axis' along both axes (placement As Drawn).
    Returns (scene, source, target, pair)."""
    from sketch_transfer import api

    scene = empty_scene()
    frames, tris = tube_source_frames()
    src = _object_from_arrays("Bender", frames[0], tris)
    src.shape_key_add(name="Basis", from_mix=False)
    for i in range(1, len(frames)):
        kb = src.shape_key_add(name="bend %d" % i, from_mix=False)
        kb.data.foreach_set("co", array.array("f", frames[i]))
    key = src.data.shape_keys
    for i in range(1, len(frames)):
        f = 1 + i
        key_frames(key, "bend %d" % i, f, [x for x in (f - 1, f + 1) if 1 <= x <= len(frames)])
    src.location = (-2.0, 0.5, 0.0)
    src.rotation_euler = (math.radians(90), 0.0, math.radians(20))
    tpos, ttris = tube_target()
    tgt = _object_from_arrays("Tube", tpos, ttris)
    tgt.location = (2.0, 0.0, 0.3)
    tgt.rotation_euler = (math.radians(80), math.radians(10), 0.0)
    tgt.scale = (1.2, 1.2, 1.2)
    if user_key:
        tgt.shape_key_add(name="Basis", from_mix=False)
        bulge = tgt.shape_key_add(name="Bulge", from_mix=False)
        co = key_co(bulge)
        for i in range(0, len(co), 3):
            co[i] *= 1.3
        bulge.data.foreach_set("co", co)
        bulge.value = 0.0
    bpy.context.view_layer.update()
    scene.frame_start, scene.frame_end = 1, len(frames)
    scene.frame_set(1)
    s = scene.sketch_transfer
    s.target = tgt
    pair = api.add_pair(src, name="axis")
    api.set_stroke(pair, "source", world_points(src, [(0.0, 2.0 * i / 4, 0.0) for i in range(5)]), placement="AS_IS")
    api.set_stroke(pair, "target", world_points(tgt, [(0.0, 2.4 * i / 4, 0.0) for i in range(5)]), placement="AS_IS")
    pair.auto_source_radius = pair.auto_target_radius = False
    pair.source_radius = 0.5
    pair.target_radius = 0.6 * 1.2
    return scene, src, tgt, pair


def matrix_world(ob):
    return ob.matrix_world.copy()


def expected_tube_results(scene, src, tgt, pair, options=None, frames=None):
    """Target LOCAL positions per source frame, computed with the engine directly from the
    generated arrays and the objects' matrices (not through the add-on's Blender reading)."""
    from sketch_transfer import bridge

    src_frames, src_tris = tube_source_frames()
    tpos, ttris = tube_target()
    ms, mt = matrix_world(src), matrix_world(tgt)
    target = engine.Mesh(bridge.transform_flat(tpos, mt), ttris)
    source = engine.Mesh(bridge.transform_flat(src_frames[0], ms), src_tris)
    d = {
        "source": 0,
        "source_sketch": {"points": flat(world_points(src, [(0.0, 2.0 * i / 4, 0.0) for i in range(5)])),
                          "mode": "as-is"},
        "target_sketch": {"points": flat(world_points(tgt, [(0.0, 2.4 * i / 4, 0.0) for i in range(5)])),
                          "mode": "as-is"},
        "source_radius": pair.source_radius,
        "target_radius": pair.target_radius,
    }
    if options is None:
        options = {}
    binding = engine.bind(target, [source], [d], options)
    inverse = mt.inverted()
    out = []
    for i in (frames if frames is not None else range(len(src_frames))):
        world = binding.frame([bridge.transform_flat(src_frames[i], ms)])
        out.append(bridge.transform_flat(world, inverse))
    return out, binding
