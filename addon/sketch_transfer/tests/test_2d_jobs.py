# SPDX-License-Identifier: GPL-3.0-or-later
"""2D sources in job files (SPEC §7): validation of every 2D field, then runs through the CLI.

* Synthetic: a non-convex star moving by similarities (JSON contours, SVG frames) or a disc moving by
  whole pixels (PNG masks). Such motions are reproduced exactly by the bipyramids and mean value
  coordinates (linear precision; the apexes sit at g +- h n and h is fixed), so the target must move
  by exactly the matching 3D map, and the frames the job builds must be the ones sources2d builds.
* Real data (skipped without ../shared/data): examples/horse-2d/job.json, the side-view silhouettes
  of the horse gallop driving the horse mesh. camera.json's pixel_from_3d projects the transferred
  hoofs back into the images; each hoof must move like the contour point it sits on in frame 0 (the
  point at the same arc-length fraction from the start marker in every frame, computed here from the
  raw contours independently of the core). The same measure is shown to fail with shuffled markers,
  with frames reversed and with the plane's vertical axis flipped.
* Real data: the DAVIS camel masks as a "masks" source driving the 3D camel, end to end.
"""

import copy
import json
import math
import os
import random
import tempfile
import unittest

from sketch_transfer import jobfile, objio, sources2d

from . import support
from .test_sources2d import encode_png

# A non-convex ten-pointed star around (100, 100), in pixels.
STAR = [(100 + (40 if k % 2 == 0 else 18) * math.cos(math.pi * k / 5),
         100 + (40 if k % 2 == 0 else 18) * math.sin(math.pi * k / 5)) for k in range(10)]
# Pixels (u, v) -> (0.01 u, 0, 2 - 0.01 v): the image stands upright in the XZ plane, normal +y.
PLANE = {"origin": [0, 0, 2], "x_axis": [1, 0, 0], "y_axis": [0, 0, -1], "scale": 0.01}


def similarity(f):
    """Frame f of the synthetic motion: rotate by 0.1 f rad and scale by 1 + 0.05 f about (100, 100),
    then shift by (5 f, -3 f) pixels."""
    c, s, k = math.cos(0.1 * f), math.sin(0.1 * f), 1 + 0.05 * f

    def apply(u, v):
        du, dv = u - 100, v - 100
        return 100 + 5 * f + k * (c * du - s * dv), 100 - 3 * f + k * (s * du + c * dv)
    return apply


def pixel_of(p):
    """Inverse of PLANE: 3D point -> (u, v, offset along the normal +y)."""
    return (p[0] - PLANE["origin"][0]) / 0.01, (PLANE["origin"][2] - p[2]) / 0.01, p[1]


def point_of(u, v, n):
    return (0.01 * u, n, 2 - 0.01 * v)


def star_target(path):
    """A small octahedron inside the star's bipyramid (around pixel (100, 100), 0.05 off the plane)."""
    v, f = support.octahedron(0.1, offset=(1.0, 0.05, 1.0))
    support.write_simple_obj(path, v, f)
    return v


def save_contours(path, frames):
    """Contour JSON at full precision (sources2d.save_contours_json rounds to 1e-4 pixel)."""
    support.write_json(path, {"format": sources2d.CONTOUR_FORMAT, "frames": [[list(p) for p in c] for c in frames]})


def synthetic_job(source):
    return {
        "format": jobfile.FORMAT,
        "target": {"mesh": "target.obj"},
        "sources": [source],
        "pairs": [{"source": source["name"],
                   "source_sketch": {"points": [[0.9, 0, 1.0], [1.1, 0, 1.0]]},
                   "target_sketch": {"points": [[0.9, 0, 1.0], [1.1, 0, 1.0]]},
                   "source_radius": 5.0, "target_radius": 1.0, "scale": 1}],
        # The MVC path without the steps that are not affine-exact: mean value coordinates reproduce the
        # bipyramid's affine motion exactly (in the plane by the similarity, across it not at all). The
        # gradient transfer (the default) does not: it carries per-triangle gradients of the slanted
        # bipyramid faces, which also move the target across the plane (docs/2d-sources.md).
        "options": {"transfer": "mvc", "window": None, "eq52": False, "align": "off", "solver": "none"},
    }


def run_job(test, folder, job, name="job.json", *extra):
    path = os.path.join(folder, name)
    support.write_json(path, job)
    out = os.path.join(folder, "out-" + name.replace(".json", ""))
    code, stdout, stderr = support.run_cli("run", path, "--out", out, "--quiet", "--force", *extra)
    test.assertEqual(code, 0, stderr)
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    frames = [objio.read_obj(os.path.join(out, fr["file"])) for fr in report["frames"]]
    return report, frames


# --------------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------------

def bad(edit, fragment, kind="contours", label=None):
    return (label or fragment, kind, edit, fragment)


CATALOGUE = [
    bad({"contours": "absent.json"}, "sources[0].contours: file not found"),
    bad({"contours": "broken.json"}, "sources[0].contours: "),
    bad({"contours": "short.json"}, "sources[0].contours: ", label="a contour of 2 points"),
    bad({"contours": 3}, "sources[0].contours: expected a file path"),
    bad({"masks": "nothing/*.png"}, "sources[0].masks: no .png files match", kind="masks"),
    bad({"svg": "nothing"}, "sources[0].svg: no .svg files match", kind="svg"),
    bad({"svg": ""}, "sources[0].svg: expected a folder or a glob pattern", kind="svg"),
    bad({"masks": "m*.png", "frames": ["a.obj"]}, "sources[0].masks: a source gives exactly one of", kind="masks"),
    bad({"marker": True}, "sources[0].marker: expected a vertex index"),
    bad({"marker": -1}, "sources[0].marker: expected a vertex index >= 0, got -1"),
    bad({"marker": 2.5}, "sources[0].marker: expected a vertex index"),
    bad({"marker": "middle"}, "sources[0].marker: expected one of 'top', 'bottom', 'left', 'right'"),
    bad({"marker": {"near": [1]}}, "sources[0].marker.near: expected 2 numbers [x, y]"),
    bad({"marker": {"near": [1, "a"]}}, "sources[0].marker.near[1]: expected a number"),
    bad({"marker": {"at": [1, 2]}}, "sources[0].marker.at: unknown key"),
    bad({"marker": [0, 1]}, "sources[0].marker: a marker list needs one vertex index per frame (3), got 2"),
    bad({"marker": [0, -1, 0]}, "sources[0].marker[1]: expected an integer >= 0"),
    bad({"plane": {"normal": [0, 0, 1]}}, "sources[0].plane.normal: unknown key"),
    bad({"plane": [0, 0, 1]}, "sources[0].plane: expected an object"),
    bad({"plane": {"origin": [0, 0]}}, "sources[0].plane.origin: expected 3 numbers"),
    bad({"plane": {"x_axis": [0, 0, 0]}}, "sources[0].plane.x_axis: expected a non-zero vector"),
    bad({"plane": {"x_axis": [1, 0, 0], "y_axis": [-2, 0, 0]}},
        "sources[0].plane: plane x_axis and y_axis are parallel"),
    bad({"plane": {"scale": 0}}, "sources[0].plane.scale: expected a number > 0, got 0"),
    bad({"plane": {"scale": float("inf")}}, "sources[0].plane.scale: expected a finite number"),
    bad({"apex_height": -1}, "sources[0].apex_height: expected a number > 0, got -1"),
    bad({"apex_height": "tall"}, "sources[0].apex_height: expected a number, got 'tall'"),
    bad({"points": 2}, "sources[0].points: expected an integer in [3, 100000], got 2"),
    bad({"points": 1.5}, "sources[0].points: expected an integer"),
    bad({"threshold": 9}, "sources[0].threshold: 'threshold' is for 'masks' sources only, not 'contours'"),
    bad({"tolerance": 1}, "sources[0].tolerance: 'tolerance' is for 'svg' sources only, not 'masks'", kind="masks"),
    bad({"threshold": 256}, "sources[0].threshold: expected an integer in [0, 255], got 256", kind="masks"),
    bad({"channel": "cyan"}, "sources[0].channel: expected one of 'luminance', 'red'", kind="masks"),
    bad({"tolerance": 0}, "sources[0].tolerance: expected a number > 0, got 0", kind="svg"),
    bad({"view": [1, 0, 0]}, "sources[0].view: unknown key (known keys here: 'name', 'contours', 'marker'"),
    bad({"step": -2}, "sources[0].step: expected a number > 0, got -2"),
    bad({"name": ""}, "sources[0].name: expected a non-empty string"),
    # found once the contours are read (with the compiled core)
    bad({"marker": 99}, "sources[0].marker: vertex 99 does not exist: frame 0 has 10 points (0..9)"),
    bad({"marker": [0, 0, 10]}, "sources[0].marker[2]: vertex 10 does not exist: frame 2 has 10 points"),
    bad({"contours": "flat.json"}, "sources[0]: source 'star', frame 1: the contour encloses no area"),
]


class Validation(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        star_target(os.path.join(d, "target.obj"))
        frames = [[similarity(f)(u, v) for u, v in STAR] for f in range(3)]
        sources2d.save_contours_json(os.path.join(d, "star.json"), frames)
        sources2d.save_contours_json(os.path.join(d, "short.json"), [frames[0], [(0, 0), (1, 1)]])
        sources2d.save_contours_json(os.path.join(d, "flat.json"), [frames[0], [(0, 0), (1, 1), (2, 2)], frames[2]])
        with open(os.path.join(d, "broken.json"), "w") as f:
            f.write("{\"frames\": [")
        for f, contour in enumerate(frames):
            with open(os.path.join(d, f"m{f}.png"), "wb") as out:
                out.write(encode_png(8, 8, 8, 0, [bytes(255 if 2 <= x <= 5 and 2 <= y <= 5 else 0
                                                        for x in range(8)) for y in range(8)]))
            with open(os.path.join(d, f"s{f}.svg"), "w") as out:
                out.write(svg_polygon(contour))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def source(self, kind):
        return {"name": "star", **{"contours": {"contours": "star.json"}, "masks": {"masks": "m*.png"},
                                   "svg": {"svg": "s*.svg"}}[kind]}

    def test_valid_sources_parse(self):
        for kind in ("contours", "masks", "svg"):
            with self.subTest(kind):
                job = jobfile.parse_job(synthetic_job(self.source(kind)), self.tmp.name)
                src = job.sources[0]
                self.assertEqual((src.kind, len(src.frames), job.keyframes), (kind, 3, [0, 1, 2]))
                self.assertTrue(src.is_2d)
                self.assertEqual(src.spec["points"], 200 if kind == "masks" else None)
        spec = dict(self.source("contours"), marker={"near": [140, 100]}, plane=PLANE, apex_height=0.3, points=40,
                    offset=2, step=0.5)
        src = jobfile.parse_job(synthetic_job(spec), self.tmp.name).sources[0]
        self.assertEqual(src.spec, {"marker": {"near": [140.0, 100.0]}, "plane": {
            "origin": [0.0, 0.0, 2.0], "x_axis": [1.0, 0.0, 0.0], "y_axis": [0.0, 0.0, -1.0], "scale": 0.01},
            "apex_height": 0.3, "points": 40})
        self.assertEqual((src.offset, src.step, src.end), (2.0, 0.5, 3.5))

    def test_catalogue(self):
        need_core = {"marker: vertex", "marker[2]: vertex", "encloses no area"}
        for label, kind, edit, fragment in CATALOGUE:
            with self.subTest(label):
                if any(k in fragment for k in need_core):
                    support.skip_without_core()
                source = self.source(kind)
                source.update(edit)
                path = os.path.join(self.tmp.name, "bad.json")
                with open(path, "w") as f:
                    json.dump(synthetic_job(source), f)
                out = os.path.join(self.tmp.name, "bad-out", "result")
                code, stdout, stderr = support.run_cli("run", path, "--out", out, "--quiet")
                self.assertEqual(code, 2, f"{label}: exit {code}, stderr {stderr!r}")
                lines = stderr.splitlines()
                self.assertEqual(len(lines), 1, stderr)
                self.assertTrue(lines[0].startswith("sketch-transfer: error: "), lines[0])
                self.assertIn(fragment, lines[0])
                self.assertEqual(stdout, "")
                self.assertFalse(os.path.exists(os.path.dirname(out)), "an output folder was left behind")


def svg_polygon(points):
    pts = " ".join(f"{u!r},{v!r}" for u, v in points)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="200" height="200">'
            f'<g transform="translate(0,0)"><polygon points="{pts}"/></g></svg>')


# --------------------------------------------------------------------------------------------------
# Synthetic runs: exact reproduction
# --------------------------------------------------------------------------------------------------

class SyntheticRuns(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        cls.target = star_target(os.path.join(d, "target.obj"))
        cls.frames = [[similarity(f)(u, v) for u, v in STAR] for f in range(4)]
        save_contours(os.path.join(d, "star.json"), cls.frames)
        for f, contour in enumerate(cls.frames):
            with open(os.path.join(d, f"star{f}.svg"), "w") as out:
                out.write(svg_polygon(contour))
        # a disc of radius 9 px moving by whole pixels: (3, -2) per frame
        cls.shifts = [(3 * f, -2 * f) for f in range(3)]
        for f, (dx, dy) in enumerate(cls.shifts):
            rows = [bytes(255 if (x - 100 - dx) ** 2 + (y - 100 - dy) ** 2 <= 81 else 0 for x in range(130))
                    for y in range(120)]
            with open(os.path.join(d, f"disc{f:02d}.png"), "wb") as out:
                out.write(encode_png(130, 120, 8, 0, rows))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def expected(self, motion):
        out = []
        for p in self.target:
            u, v, n = pixel_of(p)
            out.extend(point_of(*motion(u, v), n))
        return out

    def check_exact(self, source, motions, label):
        report, frames = run_job(self, self.tmp.name, synthetic_job(source), f"{label}.json")
        self.assertEqual(len(frames), len(motions))
        self.assertEqual(report["counts"]["sources"][0]["frames"], len(motions))
        self.assertEqual(report["counts"]["uncovered_vertices"], 0)
        moved = 0.0
        for f, (frame, motion) in enumerate(zip(frames, motions)):
            want = self.expected(motion)
            err = max(abs(a - b) for a, b in zip(frame.positions, want))
            self.assertLess(err, 1e-9, f"{label}, frame {f}: off by {err:.3g} from the exact similarity")
            self.assertEqual(frame.polygon_count, 8)
            moved = max(moved, support.max_distance(frame.positions, [c for p in self.target for c in p]))
        self.assertGreater(moved, 0.05, f"{label}: the target hardly moved")
        return report

    def test_contours_similarity_is_reproduced(self):
        self.check_exact({"name": "star", "contours": "star.json", "plane": PLANE},
                         [similarity(f) for f in range(4)], "contours")

    def test_svg_similarity_is_reproduced(self):
        self.check_exact({"name": "star", "svg": "star*.svg", "plane": PLANE, "marker": [0, 0, 0, 0]},
                         [similarity(f) for f in range(4)], "svg")

    def test_masks_translation_is_reproduced(self):
        motions = [lambda u, v, dx=dx, dy=dy: (u + dx, v + dy) for dx, dy in self.shifts]
        # "points": null keeps every traced vertex: resampling frame 0 first (the default, 200 points)
        # gives it chord-length parameters that the other, traced frames do not share exactly
        self.check_exact({"name": "disc", "masks": "disc*.png", "plane": PLANE, "points": None},
                         motions, "masks")

    def test_job_builds_what_sources2d_builds(self):
        for spec in ({"name": "star", "contours": "star.json", "plane": PLANE, "marker": "top", "points": 30},
                     {"name": "star", "svg": "star*.svg", "apex_height": 0.7},
                     {"name": "disc", "masks": "disc*.png", "marker": {"near": [91, 100]}, "threshold": 100}):
            with self.subTest(spec["name"]):
                job = jobfile.parse_job(synthetic_job(spec), self.tmp.name)
                loaded = jobfile.load_meshes(job)
                direct = sources2d.load_2d_source(spec, self.tmp.name)
                self.assertEqual(loaded.sources2d[0].markers, direct.markers)
                self.assertEqual(list(loaded.rest(0).triangles), list(direct.triangles))
                for t in job.keyframes:
                    self.assertEqual(list(loaded.source_frames[0][t].positions), list(direct.frames[t]))
                self.assertFalse(loaded.rest(0).is_point_cloud)

    def test_a_broken_marker_breaks_exactness(self):
        """The exactness check above can fail: with the start marker moving by one vertex per frame the
        correspondence slides along the outline and the target no longer follows the similarity."""
        with self.assertRaises(AssertionError):
            self.check_exact({"name": "star", "contours": "star.json", "plane": PLANE, "marker": [0, 1, 2, 3]},
                             [similarity(f) for f in range(4)], "sliding")

    def test_timeline_of_a_2d_source(self):
        """offset and step place 2D frames on the timeline like 3D ones: on twos, starting at frame 1."""
        report, frames = run_job(self, self.tmp.name, dict(
            synthetic_job({"name": "star", "contours": "star.json", "plane": PLANE, "offset": 1, "step": 2}),
            keyframes=[0, 1, 2, 3, 8]), "timeline.json")
        shown = [0, 0, 0, 1, 3]
        for f, frame in zip(shown, frames):
            err = max(abs(a - b) for a, b in zip(frame.positions, self.expected(similarity(f))))
            self.assertLess(err, 1e-9)


# --------------------------------------------------------------------------------------------------
# Real data: the horse gallop's side-view silhouettes
# --------------------------------------------------------------------------------------------------

EXAMPLE = os.path.join(support.REPO, "examples", "horse-2d", "job.json")
KEYS = [0, 3, 6, 9, 12, 15, 18, 21]
# Bound on the hoof measure (below). Measured with the committed job: 0.042 (eq. (5.2) off, as in the
# job; 0.16 with it on); 1.0 for a horse that does not move at all. Broken paths measured 1.78
# (shuffled markers), 0.97 (vertical plane axis flipped), 0.90 (horizontal axis flipped) and 0.47
# (frames 1.. in reverse order: the two gallop cycles make frames 12 and 36 alike, so some frames
# still match). 0.2 is 4.7 times the measured value and 2.3 times below the closest broken path.
HOOF_BOUND = 0.2


class Camera:
    """camera.json's pixel_from_3d: px = (p[ax] - lo0) * scale + off0, py = H - ((p[ay] - lo1) * scale + off1)."""

    def __init__(self, path):
        with open(path) as f:
            cam = json.load(f)
        self.ax, self.ay = cam["proj_axes"]
        self.lo, self.scale, self.off = cam["lo"], cam["scale"], cam["offset"]
        self.height = cam["image_wh"][1]

    def pixel(self, p):
        return ((p[self.ax] - self.lo[0]) * self.scale + self.off[0],
                self.height - ((p[self.ay] - self.lo[1]) * self.scale + self.off[1]))


def _cumulative(contour):
    cum = [0.0]
    for i in range(len(contour)):
        cum.append(cum[-1] + math.dist(contour[i], contour[(i + 1) % len(contour)]))
    return cum


def from_top(contour):
    """The contour starting at its highest point (the ear tips), counter-clockwise in (x, y)."""
    if sources2d.signed_area(contour) < 0:
        contour = contour[::-1]
    i = min(range(len(contour)), key=lambda k: (contour[k][1], contour[k][0]))
    return contour[i:] + contour[:i]


def point_at(contour, t):
    """The point at fraction t of the perimeter from contour[0]."""
    cum = _cumulative(contour)
    s = t * cum[-1]
    for i in range(len(contour)):
        if cum[i + 1] >= s:
            u = (s - cum[i]) / (cum[i + 1] - cum[i]) if cum[i + 1] > cum[i] else 0.0
            a, b = contour[i], contour[(i + 1) % len(contour)]
            return a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])
    return contour[0]


def nearest_fraction(contour, q):
    """Perimeter fraction of the point of the contour nearest to q."""
    cum = _cumulative(contour)
    best = None
    for i in range(len(contour)):
        a, b = contour[i], contour[(i + 1) % len(contour)]
        e = (b[0] - a[0], b[1] - a[1])
        ee = e[0] ** 2 + e[1] ** 2
        u = 0.0 if ee == 0 else max(0.0, min(1.0, ((q[0] - a[0]) * e[0] + (q[1] - a[1]) * e[1]) / ee))
        d = math.dist((a[0] + u * e[0], a[1] + u * e[1]), q)
        if best is None or d < best[0]:
            best = (d, (cum[i] + u * (cum[i + 1] - cum[i])) / cum[-1])
    return best[1]


def hoofs(rest):
    """Vertex indices of the four hoofs of the rest horse (y up, head at +z, left at +x): the vertices
    within 0.05 of each leg's point farthest from the top of that leg."""
    pts = list(zip(rest[0::3], rest[1::3], rest[2::3]))

    def leg(p):
        x, y, z = p
        if y > 0.62:
            return None
        if z > -0.05:
            return 0 if x > 0 else 1
        if z < -0.5 and y < 0.6:
            return 2 if x > 0 else 3
        return None
    labels = [leg(p) for p in pts]
    out = []
    for k in range(4):
        idx = [i for i, l in enumerate(labels) if l == k]
        top = [pts[i] for i in idx if pts[i][1] > 0.5]
        centre = [sum(p[c] for p in top) / len(top) for c in range(3)]
        far = max(idx, key=lambda i: math.dist(pts[i], centre))
        out.append([i for i in idx if math.dist(pts[i], pts[far]) < 0.05])
    return out


def hoof_measure(camera, contours, rest, frames, keys, hoof_sets):
    """Sum over hoofs and frames of |hoof pixel motion - motion of its contour point| over the sum of
    |motion of the contour point|: 0 when every hoof moves exactly like the outline point it sits on
    in frame 0, about 1 or more when it does not follow it at all."""
    def centre(positions, idx):
        px = [camera.pixel(positions[3 * i:3 * i + 3]) for i in idx]
        return sum(p[0] for p in px) / len(px), sum(p[1] for p in px) / len(px)
    outlines = [from_top(c) for c in contours]
    fractions = [nearest_fraction(outlines[0], centre(rest, idx)) for idx in hoof_sets]
    error = motion = 0.0
    for t, positions in zip(keys, frames):
        for idx, frac in zip(hoof_sets, fractions):
            ref0, ref = point_at(outlines[0], frac), point_at(outlines[t], frac)
            h0, h = centre(rest, idx), centre(positions, idx)
            error += math.hypot(h[0] - h0[0] - (ref[0] - ref0[0]), h[1] - h0[1] - (ref[1] - ref0[1]))
            motion += math.dist(ref, ref0)
    return error / motion


class HorseSilhouettes(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_data("contours", "horse-gallop-side", "camera.json")
        support.skip_without_core()
        folder = support.skip_without_data("contours", "horse-gallop-side")
        cls.camera = Camera(os.path.join(folder, "camera.json"))
        cls.contours, _ = sources2d.load_contours_json(os.path.join(folder, "contours.json"))
        cls.tmp = tempfile.TemporaryDirectory()
        with open(EXAMPLE) as f:
            cls.job = json.load(f)
        # make the example's paths absolute, so that the copies run from tmp
        base = os.path.dirname(os.path.realpath(EXAMPLE))
        cls.job["target"]["mesh"] = support.prerequisites.job_path(cls.job["target"]["mesh"], base)
        src = cls.job["sources"][0]
        src["contours"] = support.prerequisites.job_path(src["contours"], base)
        cls.job["keyframes"] = KEYS
        cls.rest = objio.read_obj(cls.job["target"]["mesh"]).positions
        cls.hoofs = hoofs(cls.rest)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def measure(self, job, name):
        report, frames = run_job(self, self.tmp.name, job, name)
        return hoof_measure(self.camera, self.contours, self.rest, [f.positions for f in frames], KEYS,
                            self.hoofs), report, frames

    def variant(self, name, change):
        job = copy.deepcopy(self.job)
        job["options"]["solver"] = "none"  # smoothing does not change this measure; it only costs time
        change(job)
        return self.measure(job, name)[0]

    def test_example_legs_follow_the_silhouette(self):
        value, report, frames = self.measure(self.job, "horse-2d.json")
        self.assertLess(value, HOOF_BOUND, f"the hoofs do not follow the silhouette (measure {value:.3f})")
        self.assertEqual(report["counts"]["sources"][0]["vertices"], 202)  # 200 contour points + 2 apexes
        self.assertEqual(support.max_distance(frames[0].positions, self.rest) < 1e-9, True)
        # the legs really move: hoofs travel tens of pixels
        moved = max(math.dist(self.camera.pixel(f.positions[3 * i:3 * i + 3]),
                              self.camera.pixel(self.rest[3 * i:3 * i + 3])) for f in frames for i in self.hoofs[0])
        self.assertGreater(moved, 30.0)

    def test_broken_paths_fail_the_measure(self):
        rng = random.Random(5)
        shuffled = self.variant("shuffled.json", lambda j: j["sources"][0].update(
            marker=[rng.randrange(200) for _ in range(len(self.contours))]))
        self.assertGreater(shuffled, HOOF_BOUND, "shuffled markers passed the measure")

        reversed_path = os.path.join(self.tmp.name, "reversed.json.contours")
        sources2d.save_contours_json(reversed_path, [self.contours[0]] + self.contours[:0:-1])
        backwards = self.variant("reversed.json", lambda j: j["sources"][0].update(contours=reversed_path))
        self.assertGreater(backwards, HOOF_BOUND, "frames in reverse order passed the measure")

        def flip(j):  # image "down" becomes +y instead of -y, about the same image row 240
            plane = j["sources"][0]["plane"]
            plane["origin"][1] -= 2 * 240 * plane["scale"]
            plane["y_axis"] = [0, 1, 0]
        flipped = self.variant("flipped.json", flip)
        self.assertGreater(flipped, HOOF_BOUND, "a flipped plane axis passed the measure")


# --------------------------------------------------------------------------------------------------
# Real data: DAVIS camel masks drive the 3D camel
# --------------------------------------------------------------------------------------------------

class CamelMasks(unittest.TestCase):
    def test_masks_source_end_to_end(self):
        masks = support.skip_without_data("video", "davis-camel", "masks")
        camel = support.skip_without_data("static", "camel-reference.obj")
        support.skip_without_core()
        # Frame 0's camel spans pixels x 262..707, y 85..428, facing right; the 3D camel (y up, head at
        # +z) spans z -0.458..0.564, y 0.01..0.878: 0.0024 units per pixel puts one over the other.
        s = 0.0024
        plane = {"origin": [0, 0.01 + 428 * s, -0.458 - 262 * s], "x_axis": [0, 0, 1], "y_axis": [0, -1, 0],
                 "scale": s}
        line = [[0, 0.6, -0.3], [0, 0.62, 0.0], [0, 0.6, 0.3]]
        job = {"format": jobfile.FORMAT, "target": {"mesh": camel},
               "sources": [{"name": "camel-video", "masks": os.path.join(masks, "*.png"), "marker": "top",
                            "plane": plane, "apex_height": 2.0}],
               "pairs": [{"name": "whole", "source_sketch": {"points": line},
                          "target_sketch": {"points": line, "mode": "inside", "view": [1, 0, 0]},
                          "source_radius": 10.0, "target_radius": 2.0, "scale": 1}],
               "keyframes": [0, 6, 12, 18],
               # the MVC path's affine exactness (see synthetic_job)
               "options": {"transfer": "mvc", "window": None, "eq52": False, "align": "off", "solver": "none"}}
        with tempfile.TemporaryDirectory() as tmp:
            report, frames = run_job(self, tmp, job)
        rest = objio.read_obj(camel)
        self.assertEqual(report["counts"]["sources"][0], {"name": "camel-video", "vertices": 202, "triangles": 400,
                                                          "frames": 90})
        self.assertEqual(len(frames), 4)
        self.assertEqual(report["counts"]["uncovered_vertices"], 0)
        diag = support.diagonal(rest.positions)
        self.assertLess(support.max_distance(frames[0].positions, rest.positions), 1e-9 * diag)
        for frame in frames[1:]:
            self.assertEqual(frame.polygon_count, rest.polygon_count)
            dx = max(abs(a - b) for a, b in zip(frame.positions[0::3], rest.positions[0::3]))
            moved = support.max_distance(frame.positions, rest.positions)
            # the video camel moves in the image plane only: no motion across it (x), plenty in it
            self.assertLess(dx, 1e-9 * diag)
            self.assertGreater(moved, 0.02 * diag)


if __name__ == "__main__":
    unittest.main()
