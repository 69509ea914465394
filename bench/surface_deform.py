# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender's Surface Deform on the benchmark target: bind time and per-frame evaluation time.

    blender -b --factory-startup --python-exit-code 1 --python bench/surface_deform.py -- \
        --pos camel-L0.pos.f64 --tri camel-L0.tri.i32 [--frames frames.f64] [--repeat 3] [--count 12] \
        [--out result.json]

The deformed object is the camel (or a subdivided camel: raw float64 xyz + int32 triangles, the
benchmark cache). Surface Deform needs a target surface that overlaps the mesh, so the target is a
copy of the same mesh animated by absolute shape keys, one per key frame: the engine's transferred
key frames (--frames, float64, frame-major) when given, otherwise a synthetic bend. Measured:

- bind: `bpy.ops.object.surfacedeform_bind` followed by the depsgraph update that performs the bind
  (Blender binds lazily, during the next evaluation of the modifier); is_bound is checked each time.
  Repeated after unbinding (the operator toggles); the median is reported, and also the same update
  without a bind, to show the evaluation share.
- per frame: `scene.frame_set(f)` (the depsgraph evaluates the target's shape keys, then the
  camel with Surface Deform), in blocks with the modifier on, off, on, off (show_viewport; the off
  blocks are the baseline): the difference of the medians is the modifier's own cost. Also
  `evaluated_get(dg).to_mesh()` (reading the result out), timed separately.

Writes one JSON object (stdout, or --out).
"""

import json
import math
import statistics
import sys
import time
from array import array

import bpy


def parse_args():
    import argparse
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="surface_deform.py")
    ap.add_argument("--pos", required=True)
    ap.add_argument("--tri", required=True)
    ap.add_argument("--frames", help="target key frames, float64 xyz, frame-major (default: synthetic)")
    ap.add_argument("--repeat", type=int, default=3, help="binds (median)")
    ap.add_argument("--count", type=int, default=12, help="evaluated frames (median)")
    ap.add_argument("--out")
    return ap.parse_args(argv)


def read(path, code):
    a = array(code)
    with open(path, "rb") as f:
        a.frombytes(f.read())
    return a


def make_mesh(name, pos, tri):
    n, m = len(pos) // 3, len(tri) // 3
    me = bpy.data.meshes.new(name)
    me.vertices.add(n)
    me.vertices.foreach_set("co", array("f", pos))
    me.loops.add(3 * m)
    me.loops.foreach_set("vertex_index", tri)
    me.polygons.add(m)
    me.polygons.foreach_set("loop_start", array("i", range(0, 3 * m, 3)))
    me.polygons.foreach_set("loop_total", array("i", [3]) * m)
    me.update(calc_edges=True)
    return me


def manifold_triangles(tri):
    """The triangles without the ones Surface Deform refuses in a target: a repeated triangle (same
    three vertices) and, after that, any triangle that would put a third face on an edge. The camel
    has 14 repeated triangles (25 edges with 4 faces, 1 with 3)."""
    seen, faces_on, out = set(), {}, array("i")
    dropped = 0
    for t in range(0, len(tri), 3):
        a, b, c = tri[t], tri[t + 1], tri[t + 2]
        key = tuple(sorted((a, b, c)))
        edges = [(min(u, v), max(u, v)) for u, v in ((a, b), (b, c), (c, a))]
        if key in seen or any(faces_on.get(e, 0) >= 2 for e in edges):
            dropped += 1
            continue
        seen.add(key)
        for e in edges:
            faces_on[e] = faces_on.get(e, 0) + 1
        out.extend((a, b, c))
    return out, dropped


def synthetic_frames(pos, count):
    """A travelling bend along z (the body axis), amplitude 5% of the height: a stand-in animation."""
    zs, ys = pos[2::3], pos[1::3]
    z0, z1 = min(zs), max(zs)
    amp = 0.05 * (max(ys) - min(ys))
    out = []
    for k in range(count):
        ph = 2 * math.pi * k / count
        f = array("d", pos)
        for i in range(len(pos) // 3):
            u = (pos[3 * i + 2] - z0) / (z1 - z0)
            f[3 * i + 1] += amp * math.sin(2 * math.pi * u + ph)
        out.append(f)
    return out


def main():
    args = parse_args()
    pos, tri = read(args.pos, "d"), read(args.tri, "i")
    n = len(pos) // 3
    t_setup = time.perf_counter()
    if args.frames:
        flat = read(args.frames, "d")
        keys = [flat[k * 3 * n:(k + 1) * 3 * n] for k in range(len(flat) // (3 * n))]
        animation = "engine key frames"
    else:
        keys = synthetic_frames(pos, 8)
        animation = "synthetic bend"
    if not keys:
        raise SystemExit("no key frames to animate the target with")

    scene = bpy.context.scene
    for ob in list(scene.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    deformed = bpy.data.objects.new("camel", make_mesh("camel", pos, tri))
    target_tri, dropped = manifold_triangles(tri)
    target = bpy.data.objects.new("camel-target", make_mesh("camel-target", pos, target_tri))
    scene.collection.objects.link(deformed)
    scene.collection.objects.link(target)

    # Absolute shape keys: one keyframed eval_time walks through them, the basis (rest pose) at scene
    # frame 0, where the bind happens, and key k at scene frame k + 1.
    target.shape_key_add(name="rest", from_mix=False)
    for k, co in enumerate(keys):
        kb = target.shape_key_add(name=f"key{k}", from_mix=False)
        kb.data.foreach_set("co", array("f", co))
    key = target.data.shape_keys
    key.use_relative = False
    frame_of = [kb.frame for kb in key.key_blocks]
    scene.frame_start, scene.frame_end = 0, len(keys)
    for k in range(len(keys) + 1):
        key.eval_time = frame_of[k]
        key.keyframe_insert("eval_time", frame=k)
    setup_seconds = time.perf_counter() - t_setup

    mod = deformed.modifiers.new("sd", "SURFACE_DEFORM")
    mod.target = target
    view_layer = bpy.context.view_layer
    scene.frame_set(0)
    view_layer.objects.active = deformed
    deformed.select_set(True)

    def update():
        t0 = time.perf_counter()
        bpy.context.evaluated_depsgraph_get().update()
        view_layer.update()
        return time.perf_counter() - t0

    update()
    plain_update = []
    for _ in range(3):
        deformed.data.update()  # tag the camel so the update below re-evaluates it (no bind)
        plain_update.append(update())

    binds = []
    for r in range(args.repeat):
        if mod.is_bound:  # the operator toggles: unbind first
            with bpy.context.temp_override(object=deformed, active_object=deformed):
                bpy.ops.object.surfacedeform_bind(modifier=mod.name)
            update()
            if mod.is_bound:
                raise SystemExit("Surface Deform did not unbind")
        t0 = time.perf_counter()
        with bpy.context.temp_override(object=deformed, active_object=deformed):
            res = bpy.ops.object.surfacedeform_bind(modifier=mod.name)
        bpy.context.evaluated_depsgraph_get().update()
        view_layer.update()
        seconds = time.perf_counter() - t0
        if not mod.is_bound:
            raise SystemExit(f"Surface Deform bind failed ({res}; is_bound False) on {n} vertices")
        binds.append(seconds)

    def step(f, sd_on, read):
        """Goes to frame f with the modifier on or off; returns (frame_set seconds, read-out seconds)."""
        if mod.show_viewport != sd_on:
            mod.show_viewport = sd_on
        t0 = time.perf_counter()
        scene.frame_set(f)
        t1 = time.perf_counter()
        if not read:
            return t1 - t0, 0.0, None
        ev = deformed.evaluated_get(bpy.context.evaluated_depsgraph_get())
        me = ev.to_mesh()
        buf = array("f", bytes(12 * len(me.vertices)))
        me.vertices.foreach_get("co", buf)
        ev.to_mesh_clear()
        return t1 - t0, time.perf_counter() - t1, buf

    # Blocks with the modifier on, off, on, off (the first step after each switch is a warm-up and
    # not counted: switching rebuilds the depsgraph relations and re-evaluates from scratch), so that
    # a change in the machine's load hits both alike. Consecutive steps go to another key frame, so
    # the target, and the camel, change every time.
    rest32 = array("f", pos)
    with_sd, without_sd, readout, moved = [], [], [], None
    per_block = max(1, (args.count + 1) // 2)
    f = 1
    for block in range(4):
        on = block % 2 == 0
        for i in range(per_block + 1):
            f = 1 + (f % len(keys)) if len(keys) > 1 else (0 if f else 1)
            t, r, buf = step(f, on, on)
            if i == 0:
                continue
            (with_sd if on else without_sd).append(t)
            if on:
                readout.append(r)
                if moved is None:  # did the camel follow its target? (largest change from the rest)
                    moved = max(abs(a - b) for a, b in zip(buf, rest32))
    mod.show_viewport = True

    med = statistics.median
    result = {
        "blender": bpy.app.version_string,
        "vertices": n,
        "triangles": len(tri) // 3,
        "animation": animation,
        "target_triangles_dropped": dropped,
        "key_frames": len(keys),
        "setup_seconds": setup_seconds,
        "bind_seconds": binds,
        "bind_median": med(binds),
        "plain_update_median": med(plain_update),
        "frame_seconds": with_sd,
        "frame_median": med(with_sd),
        "frame_without_sd_seconds": without_sd,
        "frame_without_sd_median": med(without_sd),
        "modifier_median": med(with_sd) - med(without_sd),
        "readout_median": med(readout),
        "max_coordinate_change": moved,
        "key_block_frames": frame_of,
    }
    text = json.dumps(result)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print("SURFACE_DEFORM_RESULT " + text)


main()
