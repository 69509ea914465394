# SPDX-License-Identifier: GPL-3.0-or-later
"""The demo scene, built procedurally in Blender from this file alone (no mesh files).

Sources (around x = SOURCE_X; the left column of the contact sheet):
  * ``Walker``  — a four-legged creature made of primitives, voxel-remeshed into one closed mesh,
    rigged with an armature (body, neck, head, two bones per leg) and animated in code (a trot);
  * ``Snake``   — a tapering tube that undulates: a travelling wave from head to tip, stored as one
    shape key per frame keyed on the timeline (a cache, as a simulation would leave it);
  * ``Wheel 2D`` — a 2D source: a ship's-wheel outline (eight handles) drawn as one closed contour
    per frame and rotating, lifted into bipyramid control meshes by ``sources2d.build_bipyramids``
    (paper §7) and stored as shape keys keyed on the timeline.

Targets (around the origin; the right column):
  * ``Cart Beast`` — a bulkier humped creature with a tail, pulling a two-wheeled cart: the creature
    is voxel-remeshed at a different voxel size from the walker, the cart is remeshed on its own and
    the spoked wheels are tessellated directly, all joined into one mesh of a different topology
    from every source;
  * ``Serpent Points`` — a point cloud (a vertex-only mesh) sampled at random from the surface of
    a thick sea-serpent tube, shown through a Geometry Nodes modifier that puts a small sphere on
    every point.

:func:`build` makes the objects and their animation (pure ``bpy``, plus the C core for the 2D
source's contour correspondence). :func:`setup_transfer` then does what a user does in the
Sketch Transfer panel: choose the target, add the sketch pairs, and draw each pair's two strokes as
grease-pencil strokes seen from a 3D view (``api.set_stroke`` with a view direction), which the
bind projects onto the meshes. Every place, size and stroke is a named constant below, so the
test (blender_tests/test_demo.py) can look at the same points.

Axes: Blender's, Z up, creatures facing +X, 1 unit = 1 metre, 24 frames per second.
"""

import array
import math
import random

import bpy
from mathutils import Quaternion, Vector

# ------------------------------------------------------------------------------------------------
# Sizes: "full" for `make demo`, "small" for the test (same scene, coarser and shorter)
# ------------------------------------------------------------------------------------------------


class Size:
    def __init__(self, name, frames, snake_rings, snake_segments, walker_voxel, beast_voxel, cart_voxel,
                 wheel_points, wheel_rim, cloud_points, serpent_rings):
        self.name = name
        self.frames = frames                  # frames 1..frames are animated and baked
        self.snake_rings = snake_rings
        self.snake_segments = snake_segments
        self.walker_voxel = walker_voxel      # voxel sizes of the remeshes (metres)
        self.beast_voxel = beast_voxel
        self.cart_voxel = cart_voxel
        self.wheel_points = wheel_points      # contour points per 2D frame
        self.wheel_rim = wheel_rim            # (major, minor) segments of a target wheel's rim
        self.cloud_points = cloud_points
        self.serpent_rings = serpent_rings

    @property
    def cycle(self):
        """Frames per walk cycle and per snake wave period: two cycles in the baked range."""
        return self.frames / 2.0


SIZES = {
    "full": Size("full", frames=48, snake_rings=64, snake_segments=12, walker_voxel=0.03, beast_voxel=0.035,
                 cart_voxel=0.045, wheel_points=144, wheel_rim=(48, 8), cloud_points=2500, serpent_rings=48),
    "small": Size("small", frames=12, snake_rings=36, snake_segments=10, walker_voxel=0.05, beast_voxel=0.06,
                  cart_voxel=0.08, wheel_points=72, wheel_rim=(32, 6), cloud_points=900, serpent_rings=28),
}

SCENE_NAME = "Sketch Transfer Demo"
FPS = 24

# Group offsets: the targets stand around the origin, the sources to their right (+X), laid out the
# same way so that two cameras with the same view show "source | target" side by side.
SOURCE_X = 7.5

# ------------------------------------------------------------------------------------------------
# Shapes (object-local coordinates; see the placements below)
# ------------------------------------------------------------------------------------------------

SNAKE_LENGTH = 2.4
SNAKE_RADIUS = 0.09
SNAKE_AMPLITUDE = 0.32         # lateral amplitude at the tip (metres)
SNAKE_WAVES = 1.0              # wavelengths along the body
SNAKE_LOCATION = (SOURCE_X - 1.0, -1.6, SNAKE_RADIUS)

WHEEL2D_PIXELS = 512           # the 2D animation is drawn on a 512 x 512 canvas
WHEEL2D_CENTRE_PX = (256.0, 256.0)
WHEEL2D_BASE_PX = 150.0        # radius of the wheel's disc (pixels)
WHEEL2D_HANDLE_PX = 62.0       # how far the eight handles stick out
WHEEL2D_HANDLES = 8
WHEEL2D_SCALE = 0.0022         # metres per pixel
WHEEL_CENTRE_Z = 0.5
WHEEL2D_LOCATION = (SOURCE_X - 2.5, -0.75, WHEEL_CENTRE_Z)
WHEEL_TURNS = 1.0              # revolutions over the baked range (rolling forward, +X)

WALKER_LOCATION = (SOURCE_X, 0.0, 0.0)
BEAST_LOCATION = (0.0, 0.0, 0.0)
SERPENT_LOCATION = (-1.0, -1.6, 0.0)
SERPENT_LENGTH = 3.0
SERPENT_RADIUS = 0.14

# The walker: body, neck, head, legs (hip, knee, foot), as a rig and as primitives.
WALKER = {
    "body": ((0.0, 0.0, 0.78), (0.52, 0.2, 0.19)),
    "neck": [(0.4, 0.0, 0.84), (0.6, 0.0, 1.02), (0.72, 0.0, 1.1)],
    "neck_radii": [0.09, 0.08, 0.075],
    "head": ((0.84, 0.0, 1.12), (0.16, 0.085, 0.085)),
    "hip_x": 0.34, "hip_y": 0.115, "hip_z": 0.8, "knee_z": 0.42, "foot_z": 0.045,
    "leg_radii": (0.07, 0.055, 0.05),
}

# The cart beast: bulkier, humped, longer neck, thicker legs, and a tail.
BEAST = {
    "body": ((0.0, 0.0, 0.92), (0.72, 0.28, 0.26)),
    "hump": ((0.05, 0.0, 1.12), (0.34, 0.19, 0.13)),
    "neck": [(0.55, 0.0, 1.0), (0.82, 0.0, 1.28), (0.95, 0.0, 1.4)],
    "neck_radii": [0.13, 0.11, 0.1],
    "head": ((1.08, 0.0, 1.42), (0.2, 0.115, 0.105)),
    "hip_x": 0.48, "hip_y": 0.165, "hip_z": 0.95, "knee_z": 0.5, "foot_z": 0.055,
    "leg_radii": (0.105, 0.08, 0.075),
    "tail": [(-0.62, 0.0, 1.0), (-0.9, 0.0, 1.06), (-1.18, 0.0, 1.12), (-1.46, 0.0, 1.16)],
    "tail_radii": [0.075, 0.055, 0.04, 0.025],
}

# The cart behind the beast: box, two shafts to the beast's flanks, axle, two spoked wheels.
CART = {
    "box": ((-2.5, 0.0, 0.76), (0.62, 0.44, 0.17)),   # centre, half sizes
    "shafts": [((-1.9, 0.5, 0.78), (0.02, 0.3, 0.9))],  # mirrored in y
    "shaft_radius": 0.028,
    "axle_y": 0.63, "axle_radius": 0.03,
    "wheel_x": -2.5, "wheel_y": 0.63, "wheel_radius": 0.45, "rim_radius": 0.035,
    "spokes": 6, "spoke_radius": 0.022, "hub_radius": 0.075, "hub_half_width": 0.065,
}
WHEEL_PLANE_Y = 0.55           # separating plane between the cart's side and each wheel

# ------------------------------------------------------------------------------------------------
# Small vector helpers
# ------------------------------------------------------------------------------------------------


def _v(p):
    return Vector((float(p[0]), float(p[1]), float(p[2])))


def smoothstep(x):
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


class MeshBuilder:
    """Collects vertices and faces of several parts into one mesh."""

    def __init__(self):
        self.verts = []
        self.faces = []
        self.mats = []   # material index per face

    def add(self, verts, faces, mat=0):
        base = len(self.verts)
        self.verts.extend(tuple(v) for v in verts)
        self.faces.extend(tuple(base + i for i in f) for f in faces)
        self.mats.extend([mat] * len(faces))

    def extend(self, other):
        base = len(self.verts)
        self.verts.extend(other.verts)
        self.faces.extend(tuple(base + i for i in f) for f in other.faces)
        self.mats.extend(other.mats)

    def to_mesh(self, name, materials=()):
        me = bpy.data.meshes.new(name)
        me.from_pydata(self.verts, [], self.faces)
        for mat in materials:
            me.materials.append(mat)
        if materials:
            me.polygons.foreach_set("material_index", self.mats)
        me.validate(clean_customdata=False)
        me.update()
        return me


def ellipsoid(centre, radii, rings=16, segments=24):
    """Closed UV ellipsoid (poles on the z axis)."""
    c, r = _v(centre), radii
    verts = [(c.x, c.y, c.z + r[2])]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segments):
            phi = 2.0 * math.pi * j / segments
            verts.append((c.x + r[0] * math.sin(theta) * math.cos(phi),
                          c.y + r[1] * math.sin(theta) * math.sin(phi),
                          c.z + r[2] * math.cos(theta)))
    verts.append((c.x, c.y, c.z - r[2]))
    faces = []
    last = len(verts) - 1
    for j in range(segments):
        faces.append((0, 1 + j, 1 + (j + 1) % segments))
    for i in range(rings - 2):
        a, b = 1 + i * segments, 1 + (i + 1) * segments
        for j in range(segments):
            k = (j + 1) % segments
            faces.append((a + j, b + j, b + k, a + k))
    a = 1 + (rings - 2) * segments
    for j in range(segments):
        faces.append((a + (j + 1) % segments, a + j, last))
    return verts, faces


def _resample_polyline(points, radii, count):
    """``count`` centres (and radii) at uniform arc length along a polyline."""
    pts = [_v(p) for p in points]
    cum = [0.0]
    for a, b in zip(pts, pts[1:]):
        cum.append(cum[-1] + (b - a).length)
    out, out_r = [], []
    k = 0
    for i in range(count):
        s = cum[-1] * i / (count - 1)
        while k + 2 < len(cum) and cum[k + 1] < s:
            k += 1
        seg = cum[k + 1] - cum[k]
        u = (s - cum[k]) / seg if seg > 0 else 0.0
        out.append(pts[k].lerp(pts[k + 1], u))
        out_r.append(radii[k] + u * (radii[k + 1] - radii[k]))
    return out, out_r


def tube(centres, radii, segments=12, caps=True, reference=None):
    """A tube along a polyline of ring centres, cross-sections perpendicular to it.

    Cross-section frames are carried along by parallel transport from ``reference`` (projected on
    the first ring's plane), so a straight tube and the same tube bent share their vertex layout.
    Caps are a fan to one vertex just beyond each end, so the tube is closed.
    """
    c = [_v(p) for p in centres]
    n = len(c)
    tangents = []
    for i in range(n):
        d = c[min(i + 1, n - 1)] - c[max(i - 1, 0)]
        tangents.append(d.normalized())
    ref = _v(reference) if reference is not None else Vector((0.0, 0.0, 1.0))
    u = ref - tangents[0] * ref.dot(tangents[0])
    if u.length < 1e-6:
        u = Vector((1.0, 0.0, 0.0)) - tangents[0] * tangents[0].x
    u.normalize()
    verts, frames = [], []
    for i in range(n):
        if i > 0:
            rot = tangents[i - 1].rotation_difference(tangents[i])
            u = rot @ u
            u = (u - tangents[i] * u.dot(tangents[i])).normalized()
        w = tangents[i].cross(u)
        frames.append((u, w))
        for j in range(segments):
            a = 2.0 * math.pi * j / segments
            p = c[i] + radii[i] * (math.cos(a) * u + math.sin(a) * w)
            verts.append(tuple(p))
    faces = []
    for i in range(n - 1):
        for j in range(segments):
            k = (j + 1) % segments
            faces.append((i * segments + j, i * segments + k, (i + 1) * segments + k, (i + 1) * segments + j))
    if caps:
        start = len(verts)
        verts.append(tuple(c[0] - tangents[0] * radii[0] * 0.6))
        verts.append(tuple(c[-1] + tangents[-1] * radii[-1] * 0.6))
        last = (n - 1) * segments
        for j in range(segments):
            k = (j + 1) % segments
            faces.append((start, k, j))
            faces.append((start + 1, last + j, last + k))
    return verts, faces


def torus(centre, axis, major, minor, n_major, n_minor):
    """A torus around ``axis`` (unit vector) through ``centre``."""
    c, ax = _v(centre), _v(axis).normalized()
    e1 = Vector((1.0, 0.0, 0.0)) if abs(ax.x) < 0.9 else Vector((0.0, 1.0, 0.0))
    e1 = (e1 - ax * e1.dot(ax)).normalized()
    e2 = ax.cross(e1)
    verts = []
    for i in range(n_major):
        a = 2.0 * math.pi * i / n_major
        radial = math.cos(a) * e1 + math.sin(a) * e2
        for j in range(n_minor):
            b = 2.0 * math.pi * j / n_minor
            verts.append(tuple(c + (major + minor * math.cos(b)) * radial + minor * math.sin(b) * ax))
    faces = []
    for i in range(n_major):
        i2 = (i + 1) % n_major
        for j in range(n_minor):
            j2 = (j + 1) % n_minor
            faces.append((i * n_minor + j, i2 * n_minor + j, i2 * n_minor + j2, i * n_minor + j2))
    return verts, faces


def box(centre, half):
    c = _v(centre)
    verts = [(c.x + sx * half[0], c.y + sy * half[1], c.z + sz * half[2])
             for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return verts, faces


def voxel_remesh(builder, name, voxel_size, mat=0):
    """One closed mesh from overlapping parts: Blender's voxel Remesh modifier, applied."""
    me = builder.to_mesh(name + " parts")
    ob = bpy.data.objects.new(name + " parts", me)
    bpy.context.scene.collection.objects.link(ob)
    mod = ob.modifiers.new("Remesh", "REMESH")
    mod.mode = "VOXEL"
    mod.voxel_size = voxel_size
    mod.adaptivity = 0.0
    mod.use_smooth_shade = True
    dg = bpy.context.evaluated_depsgraph_get()
    remeshed = bpy.data.meshes.new_from_object(ob.evaluated_get(dg))
    remeshed.name = name
    bpy.data.objects.remove(ob)
    bpy.data.meshes.remove(me)
    out = MeshBuilder()
    out.verts = [tuple(v.co) for v in remeshed.vertices]
    out.faces = [tuple(p.vertices) for p in remeshed.polygons]
    out.mats = [mat] * len(out.faces)
    bpy.data.meshes.remove(remeshed)
    return out


# ------------------------------------------------------------------------------------------------
# Creatures
# ------------------------------------------------------------------------------------------------

LEGS = ("FL", "FR", "HL", "HR")  # front/hind, left (+y) / right (-y)


def leg_points(spec, leg):
    """(hip, knee, foot) of ``leg`` in object coordinates."""
    x = spec["hip_x"] if leg[0] == "F" else -spec["hip_x"]
    y = spec["hip_y"] if leg[1] == "L" else -spec["hip_y"]
    knee_dx = 0.015 if leg[0] == "F" else -0.015
    return ((x, y, spec["hip_z"]), (x + knee_dx, y, spec["knee_z"]), (x, y, spec["foot_z"]))


def creature_parts(spec, rings=16, segments=24):
    parts = MeshBuilder()
    parts.add(*ellipsoid(*spec["body"], rings=rings, segments=segments))
    if "hump" in spec:
        parts.add(*ellipsoid(*spec["hump"], rings=rings, segments=segments))
    parts.add(*ellipsoid(*spec["head"], rings=rings, segments=segments))
    centres, radii = _resample_polyline(spec["neck"], spec["neck_radii"], 12)
    parts.add(*tube(centres, radii, 16))
    for leg in LEGS:
        hip, knee, foot = leg_points(spec, leg)
        centres, radii = _resample_polyline([hip, knee, foot], list(spec["leg_radii"]), 16)
        parts.add(*tube(centres, radii, 16))
        foot_c = (foot[0] + (0.03 if leg[0] == "F" else 0.02), foot[1], spec["foot_z"])
        r = spec["leg_radii"][2]
        parts.add(*ellipsoid(foot_c, (1.35 * r, 1.1 * r, 0.9 * r), rings=8, segments=12))
    if "tail" in spec:
        centres, radii = _resample_polyline(spec["tail"], spec["tail_radii"], 24)
        parts.add(*tube(centres, radii, 12))
    return parts


def walker_bones():
    """name -> (head, tail, parent) of the walker's rig, object coordinates."""
    s = WALKER
    (bx, by, bz), (rx, _ry, _rz) = s["body"]
    bones = {
        "body": ((bx - 0.8 * rx, 0.0, bz), (bx + 0.8 * rx, 0.0, bz + 0.02), None),
        "neck": (s["neck"][0], s["neck"][-1], "body"),
        "head": (s["neck"][-1], (s["head"][0][0] + s["head"][1][0], 0.0, s["head"][0][2]), "neck"),
    }
    for leg in LEGS:
        hip, knee, foot = leg_points(s, leg)
        bones["thigh." + leg] = (hip, knee, "body")
        bones["shin." + leg] = (knee, foot, "thigh." + leg)
    return bones


def _segment_distance(p, a, b):
    ab = b - a
    t = max(0.0, min(1.0, (p - a).dot(ab) / ab.length_squared))
    return (p - (a + t * ab)).length


def skin_weights(verts, bones, falloff=0.025, reach=0.12):
    """name -> [(vertex, weight)]: smooth weights from the distance to each bone segment."""
    segs = {name: (_v(h), _v(t)) for name, (h, t, _p) in bones.items()}
    groups = {name: [] for name in bones}
    for i, co in enumerate(verts):
        p = _v(co)
        d = {name: _segment_distance(p, a, b) for name, (a, b) in segs.items()}
        best = min(d.values())
        w = {name: math.exp(-(dist - best) / falloff) for name, dist in d.items() if dist < best + reach}
        total = sum(w.values())
        for name, value in w.items():
            if value / total > 1e-3:
                groups[name].append((i, value / total))
    return groups


def animate_walker(rig, size):
    """A trot in place: diagonal legs swing together, knees fold on the forward swing, the body bobs
    and the head nods. Keyed at every frame (Blender interpolates the sub-frames)."""
    frames = size.frames
    for pb in rig.pose.bones:
        pb.rotation_mode = "QUATERNION"
    lateral = Vector((0.0, 1.0, 0.0))
    phases = {"FL": 0.0, "HR": 0.0, "FR": math.pi, "HL": math.pi}
    for f in range(1, frames + 1):
        phi = 2.0 * math.pi * (f - 1) / size.cycle
        for leg in LEGS:
            ph = phi + phases[leg]
            swing = math.radians(22.0) * math.sin(ph)
            bend = math.radians(30.0) * max(0.0, math.sin(ph + 0.5 * math.pi)) * (1.0 if leg[0] == "F" else -1.0)
            bend *= max(0.0, min(1.0, (f - 1) / 2.0))  # frame 1 is the straight rest pose
            for name, angle in (("thigh." + leg, -swing), ("shin." + leg, bend)):
                pb = rig.pose.bones[name]
                axis = rig.data.bones[name].matrix_local.to_3x3().inverted() @ lateral
                pb.rotation_quaternion = Quaternion(axis, angle)
                pb.keyframe_insert("rotation_quaternion", frame=f)
        body = rig.pose.bones["body"]
        up = rig.data.bones["body"].matrix_local.to_3x3().inverted() @ Vector((0.0, 0.0, 1.0))
        body.location = up * (0.025 * (1.0 - math.cos(2.0 * phi)))
        body.keyframe_insert("location", frame=f)
        neck = rig.pose.bones["neck"]
        axis = rig.data.bones["neck"].matrix_local.to_3x3().inverted() @ lateral
        neck.rotation_quaternion = Quaternion(axis, math.radians(9.0) * math.sin(2.0 * phi))
        neck.keyframe_insert("rotation_quaternion", frame=f)
    from sketch_transfer import blender_versions  # the add-on's version adapter (layered actions from 4.4)

    action = rig.animation_data.action
    action.name = "Walker trot"
    for fc in blender_versions.fcurves_of(rig, action):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"


def make_walker(collection, size):
    parts = creature_parts(WALKER)
    mesh = voxel_remesh(parts, "Walker", size.walker_voxel)
    me = mesh.to_mesh("Walker", [material("Walker")])
    ob = bpy.data.objects.new("Walker", me)
    collection.objects.link(ob)
    ob.location = WALKER_LOCATION

    arm = bpy.data.armatures.new("Walker rig")
    rig = bpy.data.objects.new("Walker rig", arm)
    collection.objects.link(rig)
    rig.location = WALKER_LOCATION
    rig.show_in_front = True
    arm.display_type = "STICK"
    bones = walker_bones()
    # Edit bones need Edit Mode on the armature; everything else stays in Object Mode.
    view_layer = bpy.context.view_layer
    view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    for name, (head, tail, parent) in bones.items():
        eb = arm.edit_bones.new(name)
        eb.head, eb.tail = head, tail
        eb.roll = 0.0
    for name, (_h, _t, parent) in bones.items():
        if parent:
            arm.edit_bones[name].parent = arm.edit_bones[parent]
            arm.edit_bones[name].use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")

    for name, members in skin_weights(mesh.verts, bones).items():
        group = ob.vertex_groups.new(name=name)
        for i, w in members:
            group.add([i], w, "REPLACE")
    mod = ob.modifiers.new("Armature", "ARMATURE")
    mod.object = rig
    ob.parent = rig
    ob.location = (0.0, 0.0, 0.0)
    animate_walker(rig, size)
    return ob, rig


# ------------------------------------------------------------------------------------------------
# Shape-key animation (the snake and the 2D source): one key per frame, keyed on the timeline
# ------------------------------------------------------------------------------------------------


def keyed_shape_frames(ob, frames, first_frame=1):
    """Adds one relative shape key per entry of ``frames`` after the first (flat local xyz) and
    keys them so that at frame first_frame + i the mesh is exactly frames[i]."""
    ob.shape_key_add(name="Basis", from_mix=False)
    names = []
    for i, co in enumerate(frames[1:], start=1):
        kb = ob.shape_key_add(name="frame %03d" % (first_frame + i), from_mix=False)
        kb.data.foreach_set("co", array.array("f", co))
        kb.value = 0.0
        names.append(kb.name)
    from sketch_transfer import blender_versions  # the add-on's version adapter (layered actions from 4.4)

    key = ob.data.shape_keys
    action = bpy.data.actions.new(ob.name + " frames")
    blender_versions.assign_action(key, action)
    last = first_frame + len(frames) - 1
    for i, name in enumerate(names, start=1):
        f = first_frame + i
        points = [(f, 1.0)]
        if f - 1 >= first_frame:
            points.insert(0, (f - 1, 0.0))
        if f + 1 <= last:
            points.append((f + 1, 0.0))
        fc = blender_versions.new_fcurve(key, action, 'key_blocks["%s"].value' % name)
        fc.keyframe_points.add(len(points))
        fc.keyframe_points.foreach_set("co", [c for p in points for c in p])
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
        fc.update()
    return key


def snake_centreline(size, frame, rings=None):
    """Ring centres of the snake at ``frame`` (object coordinates, head at +x), and radii."""
    rings = rings or size.snake_rings
    phase = 2.0 * math.pi * (frame - 1) / size.cycle
    ramp = smoothstep((frame - 1) / (size.frames / 6.0))
    centres, radii = [], []
    for i in range(rings):
        s = i / (rings - 1)
        x = 0.5 * SNAKE_LENGTH - s * SNAKE_LENGTH
        y = SNAKE_AMPLITUDE * ramp * s ** 1.4 * math.sin(2.0 * math.pi * SNAKE_WAVES * s - phase)
        centres.append((x, y, 0.0))
        head = 0.75 + 0.25 * math.sin(0.5 * math.pi * min(1.0, s / 0.08))
        radii.append(SNAKE_RADIUS * head * (1.0 - 0.62 * s))
    return centres, radii


def snake_frame(size, frame):
    centres, radii = snake_centreline(size, frame)
    return tube(centres, radii, size.snake_segments, reference=(0.0, 0.0, 1.0))


def make_snake(collection, size):
    verts, faces = snake_frame(size, 1)
    builder = MeshBuilder()
    builder.add(verts, faces)
    ob = bpy.data.objects.new("Snake", builder.to_mesh("Snake", [material("Snake")]))
    collection.objects.link(ob)
    ob.location = SNAKE_LOCATION
    frames = []
    for f in range(1, size.frames + 1):
        v, _ = snake_frame(size, f)
        frames.append([c for p in v for c in p])
    keyed_shape_frames(ob, frames)
    return ob


# ------------------------------------------------------------------------------------------------
# The 2D source: a rotating ship's wheel drawn as one contour per frame
# ------------------------------------------------------------------------------------------------


def wheel_angle(size, frame):
    """Rotation of the wheels at ``frame`` (radians, about +y: rolling forward towards +x)."""
    return 2.0 * math.pi * WHEEL_TURNS * (frame - 1) / size.frames


def wheel_contour(size, frame):
    """The wheel's outline at ``frame`` in canvas pixels (x right, y down): a disc with eight
    rounded handles, turned by the wheel angle. Point 0 is the same handle in every frame."""
    cx, cy = WHEEL2D_CENTRE_PX
    turn = wheel_angle(size, frame)
    out = []
    n = size.wheel_points
    for i in range(n):
        a = 2.0 * math.pi * i / n
        bump = max(0.0, math.cos(WHEEL2D_HANDLES * a / 2.0) ** 2 * 2.0 - 1.0) ** 3
        r = WHEEL2D_BASE_PX + WHEEL2D_HANDLE_PX * bump
        # canvas y points down and becomes -Z: subtracting the turn here turns the wheel about +Y
        # in 3D, its top moving to +X (rolling forward)
        b = a - turn
        out.append((cx + r * math.cos(b), cy - r * math.sin(b)))
    return out


def wheel_plane():
    """The 2D canvas placed in 3D: x to +X, y down to -Z, the disc centred on WHEEL2D_LOCATION.
    The bipyramid apexes go along +-Y (the plane's normal)."""
    from sketch_transfer import sources2d

    cx, cy = WHEEL2D_CENTRE_PX
    loc = _v(WHEEL2D_LOCATION)
    origin = loc - WHEEL2D_SCALE * Vector((cx, 0.0, -cy))
    return sources2d.Plane(origin=tuple(origin), x_axis=(1.0, 0.0, 0.0), y_axis=(0.0, 0.0, -1.0),
                           scale=WHEEL2D_SCALE)


def wheel_contours(size):
    return [wheel_contour(size, f) for f in range(1, size.frames + 1)]


def make_wheel_2d(collection, size, contours=None):
    """The 2D source as an animated mesh: the bipyramid of each frame as a shape key."""
    from sketch_transfer import sources2d

    contours = contours or wheel_contours(size)
    # The contours are generated, so point 0 is the same handle in every frame: give the markers.
    src = sources2d.build_bipyramids(contours, marker=[0] * len(contours), plane=wheel_plane(), name="wheel")
    loc = _v(WHEEL2D_LOCATION)
    local = []
    for frame in src.frames:
        local.append([frame[i] - loc[i % 3] for i in range(len(frame))])
    verts = [tuple(local[0][i:i + 3]) for i in range(0, len(local[0]), 3)]
    tris = src.triangles
    faces = [tuple(tris[i:i + 3]) for i in range(0, len(tris), 3)]
    builder = MeshBuilder()
    n = len(src.contours[0])
    span = max(1, n // (4 * WHEEL2D_HANDLES))   # the handle around contour point 0, painted

    def on_marked_handle(face):
        return all(min(i, n - i) <= span for i in face if i < n)

    builder.add(verts, faces)
    builder.mats = [1 if on_marked_handle(f) else 0 for f in faces]
    ob = bpy.data.objects.new("Wheel 2D", builder.to_mesh("Wheel 2D", [material("Wheel 2D"), material("Marker")]))
    collection.objects.link(ob)
    ob.location = WHEEL2D_LOCATION
    keyed_shape_frames(ob, local)
    ob["sketch_transfer_2d_source"] = "bipyramids of %d contours, %d points each, apex height %.4g" % (
        src.frame_count, len(src.contours[0]), src.apex_height)
    return ob, src


# ------------------------------------------------------------------------------------------------
# Targets
# ------------------------------------------------------------------------------------------------


def wheel_parts(size, side):
    """One spoked wheel (rim, spokes, hub) at the cart's ``side`` (+1 left, -1 right)."""
    c = CART
    centre = Vector((c["wheel_x"], side * c["wheel_y"], WHEEL_CENTRE_Z))
    parts = MeshBuilder()
    parts.add(*torus(centre, (0.0, 1.0, 0.0), c["wheel_radius"], c["rim_radius"], *size.wheel_rim), mat=1)
    for k in range(c["spokes"]):
        a = 2.0 * math.pi * k / c["spokes"]  # spoke 0 is horizontal (towards +x)
        d = Vector((math.cos(a), 0.0, math.sin(a)))
        centres = [centre + d * (c["hub_radius"] * 0.8 + (c["wheel_radius"] - c["hub_radius"] * 0.8) * t / 5.0)
                   for t in range(6)]
        # spoke 0 is painted: the turn shows in pictures
        parts.add(*tube(centres, [c["spoke_radius"]] * 6, 8, reference=(0.0, 1.0, 0.0)), mat=2 if k == 0 else 1)
    hub = [centre + Vector((0.0, side * t, 0.0)) for t in (-c["hub_half_width"], 0.0, c["hub_half_width"])]
    parts.add(*tube(hub, [c["hub_radius"]] * 3, 16, reference=(1.0, 0.0, 0.0)), mat=1)
    return parts


def cart_parts(size):
    """The cart: a box remeshed at its own voxel size (rounded edges, a third tessellation), then
    shafts, axle and wheels tessellated directly (too thin for the voxel size)."""
    c = CART
    body = MeshBuilder()
    body.add(*box(*c["box"]))
    cart = voxel_remesh(body, "Cart", size.cart_voxel, mat=1)
    for side in (1.0, -1.0):
        for a, b in c["shafts"]:
            pa = (a[0], side * a[1], a[2])
            pb = (b[0], side * b[1], b[2])
            centres, radii = _resample_polyline([pa, pb], [c["shaft_radius"]] * 2, 24)
            cart.add(*tube(centres, radii, 10), mat=1)
    axle = [(c["wheel_x"], y, WHEEL_CENTRE_Z) for y in (-c["axle_y"], 0.0, c["axle_y"])]
    cart.add(*tube(axle, [c["axle_radius"]] * 3, 10, reference=(1.0, 0.0, 0.0)), mat=1)
    for side in (1.0, -1.0):
        cart.extend(wheel_parts(size, side))
    return cart


def make_beast(collection, size):
    creature = voxel_remesh(creature_parts(BEAST), "Cart Beast", size.beast_voxel)
    whole = MeshBuilder()
    whole.extend(creature)
    whole.extend(cart_parts(size))
    mats = [material(n) for n in ("Beast", "Cart", "Marker")]
    ob = bpy.data.objects.new("Cart Beast", whole.to_mesh("Cart Beast", mats))
    collection.objects.link(ob)
    ob.location = BEAST_LOCATION
    if hasattr(ob.data, "shade_smooth"):  # 4.1+
        ob.data.shade_smooth()
    else:
        for p in ob.data.polygons:
            p.use_smooth = True
    return ob


def serpent_surface(rings):
    """The sea serpent the point cloud is sampled from: a thick tube with a head."""
    centres = [(0.5 * SERPENT_LENGTH - SERPENT_LENGTH * i / (rings - 1), 0.0, SERPENT_RADIUS) for i in range(rings)]
    radii = []
    for i in range(rings):
        s = i / (rings - 1)
        head = 0.8 + 0.35 * math.exp(-((s - 0.05) / 0.05) ** 2)
        radii.append(SERPENT_RADIUS * head * (1.0 - 0.6 * s))
    return tube(centres, radii, 20)


def sample_surface(verts, faces, count, seed=7):
    """``count`` points spread uniformly (area-weighted) over a mesh surface; fixed seed."""
    rng = random.Random(seed)
    tris = []
    for f in faces:
        for k in range(1, len(f) - 1):
            tris.append((f[0], f[k], f[k + 1]))
    areas = []
    total = 0.0
    for a, b, c in tris:
        pa, pb, pc = _v(verts[a]), _v(verts[b]), _v(verts[c])
        total += 0.5 * (pb - pa).cross(pc - pa).length
        areas.append(total)
    points = []
    for _ in range(count):
        r = rng.random() * total
        lo, hi = 0, len(areas) - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if areas[mid] < r:
                lo = mid + 1
            else:
                hi = mid
        a, b, c = (_v(verts[i]) for i in tris[lo])
        u, w = rng.random(), rng.random()
        if u + w > 1.0:
            u, w = 1.0 - u, 1.0 - w
        points.append(tuple(a + u * (b - a) + w * (c - a)))
    return points


def point_display_modifier(ob, radius=0.018, material=None):
    """Geometry Nodes modifier putting a small sphere on every vertex (display and render only:
    the add-on reads the vertices of the mesh itself)."""
    ng = bpy.data.node_groups.get("Sketch Transfer point display")
    if ng is None:
        ng = bpy.data.node_groups.new("Sketch Transfer point display", "GeometryNodeTree")
        if hasattr(ng, "interface"):  # Blender 4.0+
            ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
            ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        else:
            ng.inputs.new("NodeSocketGeometry", "Geometry")
            ng.outputs.new("NodeSocketGeometry", "Geometry")
        nodes, links = ng.nodes, ng.links
        gin = nodes.new("NodeGroupInput")
        gout = nodes.new("NodeGroupOutput")
        ico = nodes.new("GeometryNodeMeshIcoSphere")
        ico.inputs["Radius"].default_value = radius
        ico.inputs["Subdivisions"].default_value = 1
        inst = nodes.new("GeometryNodeInstanceOnPoints")
        real = nodes.new("GeometryNodeRealizeInstances")
        links.new(gin.outputs[0], inst.inputs["Points"])
        links.new(ico.outputs["Mesh"], inst.inputs["Instance"])
        links.new(inst.outputs["Instances"], real.inputs["Geometry"])
        last = real.outputs["Geometry"]
        if material is not None:
            setmat = nodes.new("GeometryNodeSetMaterial")
            setmat.inputs["Material"].default_value = material
            links.new(last, setmat.inputs["Geometry"])
            last = setmat.outputs["Geometry"]
        links.new(last, gout.inputs[0])
    mod = ob.modifiers.new("Point display", "NODES")
    mod.node_group = ng
    return mod


def make_serpent(collection, size):
    verts, faces = serpent_surface(size.serpent_rings)
    points = sample_surface(verts, faces, size.cloud_points)
    me = bpy.data.meshes.new("Serpent Points")
    me.from_pydata(points, [], [])
    me.update()
    ob = bpy.data.objects.new("Serpent Points", me)
    collection.objects.link(ob)
    ob.location = SERPENT_LOCATION
    point_display_modifier(ob, material=material("Serpent"))
    return ob


# ------------------------------------------------------------------------------------------------
# Staging: colours, ground, lights, cameras, labels
# ------------------------------------------------------------------------------------------------

COLOURS = {
    "Walker": (0.85, 0.55, 0.3, 1.0),
    "Snake": (0.35, 0.7, 0.35, 1.0),
    "Wheel 2D": (0.4, 0.55, 0.9, 1.0),
    "Beast": (0.9, 0.78, 0.55, 1.0),
    "Cart": (0.55, 0.38, 0.24, 1.0),
    "Marker": (0.85, 0.12, 0.1, 1.0),
    "Serpent": (0.3, 0.75, 0.7, 1.0),
    "Ground": (0.55, 0.55, 0.55, 1.0),
    "Label": (0.1, 0.1, 0.1, 1.0),
}


def material(name):
    """The demo's material ``name`` (a plain colour, which Workbench and Solid shading show)."""
    mat = bpy.data.materials.get("Demo " + name)
    if mat is None:
        mat = bpy.data.materials.new("Demo " + name)
        mat.diffuse_color = COLOURS[name]
        mat.roughness = 0.6
    return mat

# Both cameras look the same way, each at its own group: renders put "source | target" side by side.
CAMERA_OFFSET = (2.0, -7.0, 3.4)
CAMERA_AIM = {"Camera Targets": (-0.85, -0.45, 0.55), "Camera Sources": (SOURCE_X - 0.85, -0.45, 0.55)}


def look_at(ob, target):
    d = _v(target) - ob.location
    ob.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def stage(scene, collection):
    """Ground, sun, the two cameras and a label in front of each, Workbench settings."""
    ground_me = bpy.data.meshes.new("Ground")
    ground_me.from_pydata([(-4.5, -3.5, 0), (11.0, -3.5, 0), (11.0, 2.5, 0), (-4.5, 2.5, 0)], [], [(0, 1, 2, 3)])
    ground_me.materials.append(material("Ground"))
    ground = bpy.data.objects.new("Ground", ground_me)
    collection.objects.link(ground)
    ground.hide_select = True

    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(40), math.radians(10), math.radians(30))
    collection.objects.link(sun)

    cameras = {}
    for name, aim in CAMERA_AIM.items():
        cam = bpy.data.objects.new(name, bpy.data.cameras.new(name))
        cam.data.lens = 46.0
        cam.location = _v(aim) + _v(CAMERA_OFFSET)
        look_at(cam, aim)
        collection.objects.link(cam)
        label_data = bpy.data.curves.new(name + " label", "FONT")
        label_data.body = "Sources" if "Sources" in name else "Targets"
        label_data.size = 0.035
        label_data.materials.append(material("Label"))
        label = bpy.data.objects.new(name + " label", label_data)
        label.parent = cam
        label.location = (-0.33, 0.155, -1.0)
        label.display.show_shadows = False
        collection.objects.link(label)
        cameras[name] = cam
    scene.camera = cameras["Camera Targets"]

    world = bpy.data.worlds.new("Demo world")
    world.color = (0.62, 0.66, 0.72)
    scene.world = world

    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
    shading.show_shadows = True
    shading.shadow_intensity = 0.35
    shading.show_cavity = True
    shading.cavity_type = "WORLD"
    scene.display.render_aa = "5"
    scene.render.film_transparent = False
    return cameras


# ------------------------------------------------------------------------------------------------
# The whole scene
# ------------------------------------------------------------------------------------------------


class Demo:
    """The objects of the demo scene (attributes named after them) and its size."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def build(size="full"):
    """Empties the file and builds the demo scene. Returns a :class:`Demo`."""
    if isinstance(size, str):
        size = SIZES[size]
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.name = SCENE_NAME
    scene.render.fps = FPS
    scene.frame_start, scene.frame_end = 1, size.frames
    scene.frame_set(1)

    sources = bpy.data.collections.new("Sources")
    targets = bpy.data.collections.new("Targets")
    cloud = bpy.data.collections.new("Point Cloud Target")
    staging = bpy.data.collections.new("Staging")
    for c in (sources, targets, cloud, staging):
        scene.collection.children.link(c)

    walker, rig = make_walker(sources, size)
    snake = make_snake(sources, size)
    contours = wheel_contours(size)
    wheel, wheel_src = make_wheel_2d(sources, size, contours)
    beast = make_beast(targets, size)
    serpent = make_serpent(cloud, size)
    cameras = stage(scene, staging)
    bpy.context.view_layer.update()
    scene.frame_set(1)
    return Demo(size=size, scene=scene, walker=walker, rig=rig, snake=snake, wheel=wheel, wheel_source=wheel_src,
                wheel_contours=contours, beast=beast, serpent=serpent, cameras=cameras,
                collections={"sources": sources, "targets": targets, "cloud": cloud, "staging": staging})


# ------------------------------------------------------------------------------------------------
# The transfer, set up the way a user does it in the panel
# ------------------------------------------------------------------------------------------------

TOP = (0.0, 0.0, -1.0)          # view directions (from the eye into the scene) of the 3D views
FROM_FRONT_SIDE = (0.0, 1.0, 0.0)   # looking at the creatures' right (-y) side
FROM_BACK_SIDE = (0.0, -1.0, 0.0)   # looking at their left (+y) side


def _line(a, b, count):
    a, b = _v(a), _v(b)
    return [tuple(a.lerp(b, i / (count - 1))) for i in range(count)]


def _offset(points, location):
    loc = _v(location)
    return [tuple(_v(p) + loc) for p in points]


def leg_stroke(spec, leg, location, top_z):
    """A leg drawn from just below the belly down to the foot, as seen from the leg's own side."""
    hip, knee, foot = leg_points(spec, leg)
    pts = [(hip[0], hip[1], top_z)] + [knee] + [(foot[0], foot[1], spec["foot_z"] + 0.01)]
    dense = []
    for a, b in zip(pts, pts[1:]):
        dense.extend(_line(a, b, 6)[:-1])
    dense.append(pts[-1])
    view = FROM_BACK_SIDE if leg[1] == "L" else FROM_FRONT_SIDE
    return _offset(dense, location), view


def strokes():
    """pair name -> (source object name, source points, source view, target points, target view),
    world space at the rest frame. Points sit on the creature's centre lines: a stroke drawn over
    them in a 3D view looking along ``view`` is the same line of sight (the bind casts a ray along
    the view through every point and takes the middle of the mesh: placement Inside)."""
    w, b = WALKER, BEAST
    out = {}
    out["body"] = ("Walker",
                   _offset(_line((-0.46, 0.0, 0.8), (0.4, 0.0, 0.8), 9)[:-1]
                           + _line((0.4, 0.0, 0.8), (0.96, 0.0, 1.12), 6), WALKER_LOCATION), TOP,
                   _offset(_line((-0.6, 0.0, 0.95), (0.55, 0.0, 0.95), 9)[:-1]
                           + _line((0.55, 0.0, 0.95), (1.24, 0.0, 1.42), 6), BEAST_LOCATION), TOP)
    for leg, label in zip(LEGS, ("front left leg", "front right leg", "hind left leg", "hind right leg")):
        sp, sv = leg_stroke(w, leg, WALKER_LOCATION, 0.6)
        tp, tv = leg_stroke(b, leg, BEAST_LOCATION, 0.7)
        out[label] = ("Walker", sp, sv, tp, tv)
    tail = [tuple(p) for p in _resample_polyline([(-0.72, 0.0, 1.02)] + b["tail"][1:], [1.0] * 4, 10)[0]]
    out["tail"] = ("Snake",
                   _offset(_line((0.5 * SNAKE_LENGTH - 0.04, 0.0, 0.0), (-0.5 * SNAKE_LENGTH + 0.03, 0.0, 0.0), 13),
                           SNAKE_LOCATION), TOP,
                   _offset(tail, BEAST_LOCATION), FROM_FRONT_SIDE)
    wheel_src = _offset(_line((-0.3, 0.0, 0.0), (0.3, 0.0, 0.0), 7), WHEEL2D_LOCATION)
    c = CART
    for side, label, view in ((-1.0, "near wheel", FROM_FRONT_SIDE), (1.0, "far wheel", FROM_BACK_SIDE)):
        centre = (c["wheel_x"], side * c["wheel_y"], WHEEL_CENTRE_Z)
        tgt = _offset(_line((-c["wheel_radius"], 0.0, 0.0), (c["wheel_radius"], 0.0, 0.0), 9), centre)
        out[label] = ("Wheel 2D", wheel_src, FROM_FRONT_SIDE, _offset(tgt, BEAST_LOCATION), view)
    return out


# ROI radii (world units) per pair: (source, target); None = automatic (0.25 x stroke length).
RADII = {
    "body": (0.3, 0.4),
    "front left leg": (0.12, 0.17), "front right leg": (0.12, 0.17),
    "hind left leg": (0.12, 0.17), "hind right leg": (0.12, 0.17),
    "tail": (0.2, 0.12),
    "near wheel": (0.55, 0.55), "far wheel": (0.55, 0.55),
}


def surface_points(ob, points, view, depsgraph=None):
    """Where a grease-pencil stroke drawn with Surface placement lands: the first hit of the view
    ray through each point on ``ob`` (evaluated, world space); points whose ray misses stay."""
    from mathutils.bvhtree import BVHTree

    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    ob_eval = ob.evaluated_get(depsgraph)
    me = ob_eval.to_mesh()
    try:
        m = ob_eval.matrix_world
        verts = [m @ v.co for v in me.vertices]
        polys = [tuple(p.vertices) for p in me.polygons]
    finally:
        ob_eval.to_mesh_clear()
    d = _v(view).normalized()
    if not polys:  # a point cloud: the nearest point to the eye within a splat radius of the ray
        out = []
        for p in points:
            p = _v(p)
            near = [(v - p).dot(d) for v in verts if ((v - p) - d * (v - p).dot(d)).length < 0.03]
            out.append(tuple(p + d * min(near)) if near else tuple(p))
        return out
    bvh = BVHTree.FromPolygons(verts, polys)
    out = []
    for p in points:
        hit = bvh.ray_cast(_v(p) - d * 50.0, d)[0]
        out.append(tuple(hit) if hit is not None else tuple(p))
    return out


def _plane_empty(name, location, normal, collection):
    e = bpy.data.objects.new(name, None)
    e.empty_display_type = "SINGLE_ARROW"
    e.empty_display_size = 0.25
    e.location = location
    e.rotation_euler = _v(normal).to_track_quat("Z", "Y").to_euler()
    collection.objects.link(e)
    return e


# Scene settings the demo changes from the add-on's defaults (scene.sketch_transfer attributes).
# Hole Rule "Keep Centroid" (SPEC §3.2 OPTION), measured on this scene (full size): with the
# paper's rule the wheels' rim vertices (0.415-0.485 m from the axle at rest) come as close as
# 0.33 m to it and spread over 10 degrees of turn, because each local window of a wheel is an open
# strip of the bipyramid whose holes are weighted at infinity; with the centroid kept, the rim
# stays at 0.414-0.488 m and within 0.6 degrees of spread. Tail, legs and point cloud are the same
# either way (correlation with their sources 0.98-1.0).
# Regions "Radius" (the paper's): the cart's box, shafts and axle are loose pieces that no stroke
# reaches and that must stand still; with the default "Split" a piece no stroke reaches follows the
# nearest covered one rigidly, here a turning wheel (1.45 m off, measured by test_demo).
# Transfer: the default, Gradient. Under Regions "Radius" the fill is "rest", and the gradient transfer keeps
# every uncovered vertex at rest as the MVC path does: the cart box and the shafts beside it stand still
# (test_demo's cart-box check: 0.0 m over the small scene's 12 frames, 1.01 m before the shafts' uncovered
# part was held at rest; the longest edge 2.84x its rest, on the beast's belly, 2.72x under MVC). The
# walker, tail, wheels and point cloud pass test_demo's other checks under either transfer.
DEMO_OPTIONS = {"hole": "KEEP_CENTROID", "regions": "RADIUS"}

# Scale keys along the tail's target stroke (SPEC §2.6): the wag grows towards the tip.
TAIL_KEYS = [(0.0, 1.0, 1.0), (1.0, 1.0, 2.2)]   # (position along the stroke, weight, scale)


def _settings_apply(s, options):
    for key, value in dict(DEMO_OPTIONS, **(options or {})).items():
        setattr(s, key, value)


def _strokes_in_depth(scene):
    # Strokes hidden behind a mesh stay hidden (grease pencil draws in 2D order by default).
    s = scene.sketch_transfer  # the scene's one grease-pencil object, shared by its targets
    gp = s.sketch_object.data if s.sketch_object is not None else None
    if gp is not None and hasattr(gp, "stroke_depth_order"):
        gp.stroke_depth_order = "3D"


def setup_transfer(demo, options=None):
    """Target 'Cart Beast', eight sketch pairs with their strokes, the wheel planes. Returns the
    pairs by name. ``options``: scene.sketch_transfer attributes to set over DEMO_OPTIONS (e.g.
    {"solver": "NONE"})."""
    from sketch_transfer import api

    scene = demo.scene
    scene.frame_set(1)
    s = api.settings()
    api.set_target(demo.beast)
    s.rest_frame = 1
    s.use_scene_range = True
    _settings_apply(s, options)
    planes = {}
    c = CART
    for side, label in ((-1.0, "near wheel"), (1.0, "far wheel")):
        planes[label] = _plane_empty("Cut %s" % label, (c["wheel_x"], side * WHEEL_PLANE_Y, WHEEL_CENTRE_Z),
                                     (0.0, side, 0.0), demo.collections["targets"])
    bpy.context.view_layer.update()
    objects = {"Walker": demo.walker, "Snake": demo.snake, "Wheel 2D": demo.wheel}
    pairs = {}
    for name, (src_name, sp, sv, tp, tv) in strokes().items():
        src = objects[src_name]
        pair = api.add_pair(src, name=name)
        api.set_stroke(pair, "source", surface_points(src, sp, sv), placement="INSIDE", view=sv)
        api.set_stroke(pair, "target", surface_points(demo.beast, tp, tv), placement="INSIDE", view=tv)
        rs, rt = RADII[name]
        if rs is not None:
            pair.auto_source_radius = False
            pair.source_radius = rs
        if rt is not None:
            pair.auto_target_radius = False
            pair.target_radius = rt
        if name in planes:
            pair.target_plane = planes[name]
            # The wheels' rims correspond to the 2D wheel's disc: the scale is the ratio of the
            # two strokes (rim to rim over disc to disc), not the regions' box volumes (a flat
            # wheel against a bipyramid).
            pair.auto_scale = False
            pair.scale = (2.0 * c["wheel_radius"]) / 0.6
        if name == "tail":
            for at, weight, scale in TAIL_KEYS:
                key = pair.keys.add()
                key.at, key.weight, key.scale = at, weight, scale
        pairs[name] = pair
    _strokes_in_depth(scene)
    return pairs


def setup_point_cloud(demo, options=None):
    """The scene's second target: the snake drives the sampled serpent, with its own pair and
    options. Returns the pair's name; the first target (the cart beast) stays the active one."""
    from sketch_transfer import api

    scene = demo.scene
    first = api.targets().index(demo.beast) if demo.beast in api.targets() else 0
    scene.frame_set(1)
    s = api.add_target(demo.serpent)
    try:
        s.rest_frame = 1
        s.use_scene_range = True
        _settings_apply(s, options)
        pair = api.add_pair(demo.snake, name="serpent")
        sp = _offset(_line((0.5 * SNAKE_LENGTH - 0.04, 0.0, 0.0), (-0.5 * SNAKE_LENGTH + 0.03, 0.0, 0.0), 13),
                     SNAKE_LOCATION)
        tp = _offset(_line((0.5 * SERPENT_LENGTH - 0.05, 0.0, SERPENT_RADIUS),
                           (-0.5 * SERPENT_LENGTH + 0.05, 0.0, SERPENT_RADIUS), 15), SERPENT_LOCATION)
        # Drawn on the visible surfaces (placement On Surface): an Inside stroke on a point cloud
        # needs two sheets of points under every stroke point, which the thin end of the serpent,
        # 0.09 m across, does not have at this sampling density.
        api.set_stroke(pair, "source", surface_points(demo.snake, sp, TOP), placement="SURFACE", view=TOP)
        api.set_stroke(pair, "target", surface_points(demo.serpent, tp, TOP), placement="SURFACE", view=TOP)
        _strokes_in_depth(scene)
        name = pair.name
    finally:
        api.use_target(first)
    return name
