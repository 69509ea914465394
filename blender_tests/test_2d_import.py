# SPDX-License-Identifier: GPL-3.0-or-later
"""The 2D sources from the UI besides PNG masks (issue #15), through the real operators, on the DAVIS
camel (../shared/data): a Movie Clip of the video's frames with a Mask keyed from the data set's
contours (made here as a user makes one, with the Movie Clip Editor's Mask shape keys), and an SVG
sequence written from the same contours. Each import plays as the job reader's 'contours' or 'svg'
source does in a job (timeline offset and step included); its outlines map back through the plane onto
the data set's contours; the Mask's outline is where Blender's own rasterizer (the compositor's Mask
node) draws it; bad input stops with a sentence naming the number and leaves the file as it was; an
import is one undo step."""

import ctypes.util
import json
import math
import os
import sys
import tempfile
import unittest
from array import array

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import jobfile, sources2d  # noqa: E402
from sketch_transfer.bridge import sequence  # noqa: E402

KEYED = 14          # scene frames 1..KEYED get a Mask shape key: contour frame f - 1 of the data set
SCALE = 0.004
ORIGIN = (0.5, 0.0, 2.0)


def printed(call):
    """(call's result, what Blender printed meanwhile): operator reports go to stdout in background mode."""
    sys.stdout.flush()
    with tempfile.TemporaryFile(mode="w+") as out:
        saved = os.dup(1)
        os.dup2(out.fileno(), 1)
        try:
            result = call()
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        out.seek(0)
        text = out.read()
    sys.stdout.write(text)
    return result, text


def data_counts():
    return (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.shape_keys), len(bpy.data.actions))


def camel_contours(testcase):
    path = support.require_data(testcase, "contours", "davis-camel", "contours.json")
    contours, size = sources2d.load_contours_json(path)
    return contours, size


def mask_coordinates(x, y, w, h):
    """Pixel (x, y) (y down, pixel centres at integers) -> Mask coordinates: the normalized frame with
    the longer side's aspect taken out (Blender's BKE_mask_coord_from_frame, for w > h)."""
    fx, fy = (x + 0.5) / w, 1.0 - (y + 0.5) / h
    return fx, (fy - 0.5) * (h / w) + 0.5


def clip_editor():
    """(override dict, space) of the largest area turned into a Movie Clip Editor."""
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "CLIP_EDITOR"
    space = area.spaces.active
    region = [r for r in area.regions if r.type == "WINDOW"][0]
    return {"window": win, "area": area, "region": region, "space_data": space}, space


def camel_clip_and_mask(testcase, name="Camel"):
    """The DAVIS camel video as a Movie Clip and a Mask with one cyclic spline (vector handles, the
    data set's 200 points), keyed at scene frames 1..KEYED to the contours of video frames 0..KEYED-1
    with the Mask editor's own Insert Shape Key."""
    frames = support.require_data(testcase, "video", "davis-camel", "frames")
    contours, (w, h) = camel_contours(testcase)
    clip = bpy.data.movieclips.load(os.path.join(frames, "00000.jpg"))
    mask = bpy.data.masks.new(name)
    layer = mask.layers.new(name="outline")
    spline = layer.splines.new()
    spline.points.add(len(contours[0]) - 1)
    spline.use_cyclic = True
    override, space = clip_editor()
    space.clip = clip
    space.mode = "MASK"
    space.mask = mask
    scene = bpy.context.scene
    for f in range(1, KEYED + 1):
        c = contours[f - 1]
        testcase.assertEqual(len(c), len(spline.points))
        scene.frame_set(f)
        for p, (x, y) in zip(spline.points, c):
            p.handle_type = "VECTOR"
            p.co = mask_coordinates(x, y, w, h)
            p.select = True
        with bpy.context.temp_override(**override):
            testcase.assertEqual(bpy.ops.mask.shape_key_insert(), {"FINISHED"})
    override["area"].type = "VIEW_3D"
    scene.frame_set(1)
    return clip, mask


def contours_job(tmp, contours, offset, step, size=None):
    """The job reader's frames of a 'contours' source (jobfile.load_job + load_meshes, as the CLI)."""
    path = os.path.join(tmp, "camel.json")
    sources2d.save_contours_json(path, contours, size)
    return reader_frames(tmp, {"contours": path}, offset, step)


def reader_frames(tmp, source, offset, step):
    target = os.path.join(tmp, "t.obj")
    with open(target, "w") as fh:
        fh.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    src = {"name": "camel", "marker": "top", "points": 200, "offset": offset, "step": step,
           "plane": {"origin": list(ORIGIN), "x_axis": [1, 0, 0], "y_axis": [0, 0, -1], "scale": SCALE}}
    src.update(source)
    job = {"format": jobfile.FORMAT, "target": {"mesh": target}, "sources": [src],
           "pairs": [{"source_sketch": {"points": [[0, 0, 0], [1, 0, 0]]},
                      "target_sketch": {"points": [[0, 0, 0], [1, 0, 0]]}}]}
    path = os.path.join(tmp, "job.json")
    with open(path, "w") as fh:
        json.dump(job, fh)
    parsed = jobfile.load_job(path)
    return parsed.sources[0], jobfile.load_meshes(parsed).source_frames[0]


def seg_distance(p, a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = dx * dx + dy * dy
    t = 0.0 if length == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def distance_to_outline(p, outline):
    return min(seg_distance(p, outline[i - 1], outline[i]) for i in range(len(outline)))


def rim_pixels(positions):
    """The bipyramid's rim (all but the two apexes) mapped back through the front plane to pixels."""
    n = len(positions) // 3 - 2
    return [((positions[3 * i] - ORIGIN[0]) / SCALE, -(positions[3 * i + 2] - ORIGIN[2]) / SCALE) for i in range(n)]


def nearest_on_outline(p, outline):
    best, at = None, None
    for i in range(len(outline)):
        a, b = outline[i - 1], outline[i]
        dx, dy = b[0] - a[0], b[1] - a[1]
        length = dx * dx + dy * dy
        t = 0.0 if length == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length))
        q = (a[0] + t * dx, a[1] + t * dy)
        d = math.dist(p, q)
        if best is None or d < best:
            best, at = d, q
    return at


def mean_offset(traced, outline):
    """The arc-length weighted mean of (traced point - nearest outline point): an even band around the
    outline (anti-aliasing) averages out (the outward normals of a closed curve sum to zero), a shift
    of the whole outline does not."""
    sx = sy = total = 0.0
    for i, p in enumerate(traced):
        wgt = 0.5 * (math.dist(p, traced[i - 1]) + math.dist(p, traced[(i + 1) % len(traced)]))
        q = nearest_on_outline(p, outline)
        sx += wgt * (p[0] - q[0])
        sy += wgt * (p[1] - q[1])
        total += wgt
    return sx / total, sy / total


def area_centroid(c):
    a = cx = cy = 0.0
    for i in range(len(c)):
        (x0, y0), (x1, y1) = c[i - 1], c[i]
        cross = x0 * y1 - x1 * y0
        a += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    return a / 2.0, (cx / (3.0 * a), cy / (3.0 * a))


class ClipMaskImportTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene = support.empty_scene()
        self.scene.frame_start = 1
        self.scene.cursor.location = ORIGIN
        self.clip, self.mask = camel_clip_and_mask(self)
        self.contours, self.size = camel_contours(self)

    def check_plays(self, ob, want_frames, frames):
        moved = 0.0
        for t in frames:
            self.scene.frame_set(self.scene.frame_start + t)
            want = array("f", want_frames[t].positions)
            got = support.evaluated_co(ob)
            # the Mask holds float32 coordinates: 3e-5 pixels, 1.3e-7 units here
            self.assertLess(support.max_abs_diff(got, want), 2e-6, "timeline frame %d" % t)
            moved = max(moved, support.max_abs_diff(got, support.key_co(ob.data.shape_keys.key_blocks[0])))
        self.assertGreater(moved, 0.05)

    def test_frames_play_as_the_jobs_contours_source(self):
        # frames 3, 5, ..., 13 of the scene: the job's offset 2 and step 2
        before = data_counts()
        self.scene.frame_set(7)
        result = bpy.ops.sketch_transfer.import_clip_mask(clip=self.clip.name, mask=self.mask.name,
                                                          use_clip_range=False, frame_start=3, frame_end=13,
                                                          frame_step=2, points=200, scale=SCALE)
        self.assertEqual(result, {"FINISHED"})
        self.assertEqual(self.scene.frame_current, 7)  # the sampling put the frame back
        self.assertEqual(data_counts()[:2], (before[0] + 1, before[1] + 1))
        ob = bpy.context.active_object
        self.assertEqual(ob.name, "Camel")
        self.assertEqual(len(ob.data.vertices), 202)
        rec = ob[sequence.SEQUENCE_RECORD]
        self.assertEqual(list(rec["frames"]), [3, 5, 7, 9, 11, 13])
        self.assertEqual([k.name for k in ob.data.shape_keys.key_blocks][1:], ["frame %04d" % f for f in
                                                                               (5, 7, 9, 11, 13)])
        with tempfile.TemporaryDirectory() as tmp:
            src, want = contours_job(tmp, [self.contours[f - 1] for f in range(3, 14, 2)], 2, 2, self.size)
        self.assertEqual((src.offset, src.step), (2.0, 2.0))
        self.check_plays(ob, want, range(0, 16))
        # every rim vertex lies on the data set's contour of its frame (the whole pixel chain: Mask
        # coordinates -> clip pixels -> plane), to the float32 of the Mask and of the shape keys
        for f in (3, 9, 13):
            self.scene.frame_set(f)
            rim = rim_pixels(support.evaluated_co(ob))
            worst = max(distance_to_outline(p, self.contours[f - 1]) for p in rim)
            self.assertLess(worst, 2e-3, "scene frame %d" % f)

    def test_the_outline_is_where_blenders_rasterizer_draws_the_mask(self):
        # The Mask as the compositor rasterizes it (Mask node, the clip's size, no feather) and traced: its
        # edge lies around the sampled outline with no shift (mean_offset; a half-pixel slip in the pixel
        # convention shows as 0.4 px, a flip as far more), within Blender's anti-aliasing band of it.
        if bpy.app.version >= (5, 0) and ctypes.util.find_library("EGL") is None:
            # Blender 5 sets up the GPU for any render, the compositor's alone too, and aborts without it
            self.skipTest("Blender %s renders the compositor through EGL, and libEGL is not installed here"
                          % bpy.app.version_string)
        w, h = self.clip.size
        _layer, sampled = sequence.mask_contours(bpy.context, self.clip, self.mask, "", 1, [1, 9])
        scene = self.scene
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = w, h, 100
        if hasattr(scene, "node_tree"):  # before 5.0: the scene's own tree, its Composite node the output
            scene.use_nodes = True
            tree = scene.node_tree
            for node in list(tree.nodes):
                tree.nodes.remove(node)
            node = tree.nodes.new("CompositorNodeMask")
            node.size_source = "SCENE"
            node.use_feather = False
            out = tree.nodes.new("CompositorNodeComposite")
        else:  # 5.0 and later: a compositor node group, its group output the result; node options are inputs
            tree = bpy.data.node_groups.new("Mask raster", "CompositorNodeTree")
            scene.compositing_node_group = tree
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            node = tree.nodes.new("CompositorNodeMask")
            node.inputs["Feather"].default_value = False
            out = tree.nodes.new("NodeGroupOutput")
        node.mask = self.mask
        tree.links.new(node.outputs[0], out.inputs[0])
        scene.render.image_settings.file_format = "PNG"
        scene.render.image_settings.color_mode = "BW"
        scene.view_settings.view_transform = "Standard"
        with tempfile.TemporaryDirectory() as tmp:
            for f, outline in sampled:
                scene.frame_set(f)
                scene.render.filepath = os.path.join(tmp, "mask_%d.png" % f)
                try:
                    bpy.ops.render.render(write_still=True)
                except RuntimeError as e:
                    self.skipTest("this Blender cannot render the compositor here: %s" % e)
                traced = sources2d.load_mask_contours(scene.render.filepath)[0][0]
                area, want_area = area_centroid(traced)[0], area_centroid(outline)[0]
                mean = sum(distance_to_outline(p, outline) for p in traced) / len(traced)
                off = mean_offset(traced, outline)
                shifted = mean_offset(traced, [(x + 0.5, y + 0.5) for x, y in outline])
                print("frame %d: raster edge offset (%.3f, %.3f) px (outline moved by half a pixel: (%.3f, %.3f)), "
                      "mean distance %.2f px, area ratio %.4f"
                      % (f, off[0], off[1], shifted[0], shifted[1], mean, area / want_area))
                # measured on frame 1: offset (-0.010, -0.014) px, (-0.33, -0.23) against the outline moved by
                # half a pixel; mean distance 0.99 px, area ratio 1.033 (Blender's anti-aliasing band)
                self.assertLess(math.hypot(*off), 0.1)
                self.assertGreater(math.hypot(*shifted), 0.3)
                self.assertLess(mean, 1.5)
                self.assertLess(abs(area / want_area - 1.0), 0.05)

    def test_bad_input_names_the_number_and_changes_nothing(self):
        before = data_counts()
        self.scene.frame_set(5)

        def fails(text, **kw):
            args = {"clip": self.clip.name, "mask": self.mask.name}
            args.update(kw)
            with self.assertRaises(RuntimeError) as cm:
                bpy.ops.sketch_transfer.import_clip_mask(**args)
            self.assertIn(text, str(cm.exception))
            self.assertEqual(data_counts(), before)
            self.assertEqual(self.scene.frame_current, 5)

        fails("Spline 3 does not exist: layer 'outline' of Mask 'Camel' has 1 spline (1 to 1)", spline=3)
        fails("Mask 'Camel' has no layer 'body' (its layers: 'outline')", layer="body")
        fails("First Frame 9 is after Last Frame 4", use_clip_range=False, frame_start=9, frame_end=4)
        fails("No Movie Clip 'gone'", clip="gone")
        self.mask.layers[0].splines[0].use_cyclic = False
        fails("Spline 1 of layer 'outline' is open: a 2D source needs a closed outline", spline=1)
        self.mask.layers[0].splines[0].use_cyclic = True
        # a frame where the outline collapses: all points of the frame-8 key on one spot
        override, space = clip_editor()
        space.clip, space.mode, space.mask = self.clip, "MASK", self.mask
        self.scene.frame_set(8)
        for p in self.mask.layers[0].splines[0].points:
            p.co = (0.5, 0.5)
            p.select = True
        with bpy.context.temp_override(**override):
            self.assertEqual(bpy.ops.mask.shape_key_insert(), {"FINISHED"})
        override["area"].type = "VIEW_3D"
        self.scene.frame_set(5)
        fails("Frame 8: spline 1 of layer 'outline' encloses no area", use_clip_range=False, frame_start=1,
              frame_end=12)

    def test_one_undo_step_and_the_panel_route(self):
        scene = self.scene
        tgt = support.mesh_object("Target", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
        scene.sketch_transfer.target = tgt
        from sketch_transfer import api
        other = support.mesh_object("Other", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(0, 1, 2)])
        api.add_pair(other, name="body")
        before = data_counts()
        clip_name, mask_name = self.clip.name, self.mask.name
        bpy.ops.ed.undo_push(message="before")
        result, text = printed(lambda: bpy.ops.sketch_transfer.import_clip_mask(
            clip=self.clip.name, mask=self.mask.name, use_clip_range=False, frame_start=1, frame_end=KEYED,
            set_pair_source=True))
        self.assertEqual(result, {"FINISHED"})
        # a new target runs the Gradient transfer, which does not follow a 2D source's outline: said at once
        self.assertIn("set Options > Transfer to MVC (Paper) for a 2D source", text)
        bpy.ops.ed.undo_push(message="import")
        self.assertEqual(scene.sketch_transfer.pairs[0].source.name, "Camel")
        self.assertEqual(len(bpy.data.objects["Camel"].data.shape_keys.key_blocks), KEYED)
        bpy.ops.ed.undo()
        self.assertNotIn("Camel", bpy.data.objects)
        self.assertEqual(bpy.context.scene.sketch_transfer.pairs[0].source.name, "Other")
        self.assertEqual(data_counts()[:2], before[:2])
        bpy.context.scene.sketch_transfer.transfer = "MVC"
        result, text = printed(lambda: bpy.ops.sketch_transfer.import_clip_mask(  # (undo made new datablocks)
            clip=clip_name, mask=mask_name, use_clip_range=False, frame_start=1, frame_end=3,
            set_pair_source=True))
        self.assertIn("Imported 'Camel': 3 frames of Mask 'Camel'", text)
        self.assertNotIn("Gradient", text)


def write_svgs(folder, contours, w, h):
    """One SVG file per contour: the outline as a closed path inside a translated group (so the
    reader's transforms are used), in the image's pixels."""
    for k, c in enumerate(contours):
        d = "M " + " L ".join("%.4f %.4f" % (x - 10.0, y + 5.0) for x, y in c) + " Z"
        with open(os.path.join(folder, "camel_%d.svg" % (k + 1)), "w") as fh:
            fh.write('<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d">\n'
                     '  <path d="M 0 0 L 5 5" fill="none"/>\n'
                     '  <g transform="translate(10 -5)"><path d="%s"/></g>\n</svg>\n' % (w, h, d))


class SvgImportTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.contours, (self.w, self.h) = camel_contours(self)
        self.scene = support.empty_scene()
        self.scene.frame_start = 1
        self.scene.cursor.location = ORIGIN
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.folder = os.path.join(self.tmp.name, "svg")
        os.mkdir(self.folder)
        write_svgs(self.folder, self.contours[:11], self.w, self.h)

    def test_svgs_play_as_the_jobs_svg_source(self):
        before = data_counts()
        self.assertEqual(bpy.ops.sketch_transfer.import_svg(directory=self.folder, offset=1, step=1.5, scale=SCALE),
                         {"FINISHED"})
        self.assertEqual(data_counts()[:2], (before[0] + 1, before[1] + 1))
        ob = bpy.context.active_object
        self.assertEqual(ob.name, "svg")
        # natural order: camel_2 before camel_10
        self.assertEqual([k.name for k in ob.data.shape_keys.key_blocks][1:4], ["camel_2", "camel_3", "camel_4"])
        src, want = reader_frames(self.tmp.name, {"svg": os.path.join(self.folder, "*.svg")}, 1, 1.5)
        moved = 0.0
        for t in range(0, 19):
            self.scene.frame_set(1 + t)
            got = support.evaluated_co(ob)
            self.assertLess(support.max_abs_diff(got, array("f", want[t].positions)), 1e-6, "timeline frame %d" % t)
            moved = max(moved, support.max_abs_diff(got, support.key_co(ob.data.shape_keys.key_blocks[0])))
        self.assertGreater(moved, 0.05)
        for k in (0, 6, 10):
            self.scene.frame_set(math.ceil(1 + 1 + 1.5 * k))
            worst = max(distance_to_outline(p, self.contours[k]) for p in rim_pixels(support.evaluated_co(ob)))
            self.assertLess(worst, 2e-3, "SVG file %d" % (k + 1))

    def test_one_undo_step(self):
        before = data_counts()
        bpy.ops.ed.undo_push(message="before")
        self.assertEqual(bpy.ops.sketch_transfer.import_svg(directory=self.folder, pattern="camel_[1-4].svg"),
                         {"FINISHED"})
        bpy.ops.ed.undo_push(message="import")
        self.assertEqual(len(bpy.data.objects["svg"].data.shape_keys.key_blocks), 4)
        bpy.ops.ed.undo()
        self.assertNotIn("svg", bpy.data.objects)
        self.assertEqual(data_counts()[:2], before[:2])

    def test_bad_svgs_name_the_file_and_change_nothing(self):
        before = data_counts()
        with open(os.path.join(self.folder, "camel_12.svg"), "w") as fh:
            fh.write('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 0 L 5 5 L 9 0"/></svg>\n')
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_svg(directory=self.folder)
        self.assertIn("SVG frame 11", str(cm.exception))
        self.assertIn("camel_12.svg", str(cm.exception))
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.import_svg(directory=self.folder, pattern="none_*.svg")
        self.assertIn("Files:", str(cm.exception))
        self.assertEqual(data_counts(), before)


if __name__ == "__main__":
    support.run()
