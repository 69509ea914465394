# SPDX-License-Identifier: GPL-3.0-or-later
"""Regions that follow the surface (issue #14, options.regions "split") on real data: the horse's four legs,
labelled by position, never share a region, on the mesh (horse-gallop) and on the point-cloud horse
(pointclouds/cyberware-horse-20k); every vertex is covered by default; radius mode stays what it was."""

import json
import os
import unittest

from sketch_transfer import engine, jobfile
from sketch_transfer.tests import support

LEGS = ("front-left-leg", "front-right-leg", "hind-left-leg", "hind-right-leg")


def _bind(job_dict, base_dir, options):
    job_dict = json.loads(json.dumps(job_dict))
    for p in job_dict["pairs"]:
        for key in ("source_radius", "target_radius", "source_planes", "target_planes"):
            p.pop(key, None)
    job_dict["options"] = {**job_dict.get("options", {}), **options}
    job = jobfile.parse_job(job_dict, base_dir)
    loaded = jobfile.load_meshes(job)
    target = engine.Mesh(loaded.target.positions, loaded.target.triangles)
    sources = [engine.Mesh(loaded.rest(s).positions, loaded.rest(s).triangles) for s in range(len(job.sources))]
    return job, target, engine.bind(target, sources, job.pairs, job.options, None, names=job.pair_names)


def _check_legs(test, job, target, binding, label_of):
    """label_of(x, y, z) -> leg name or None. Each leg's target region holds no vertex of another leg and most of
    its own leg."""
    P = target.positions
    labels = [label_of(P[3 * i], P[3 * i + 1], P[3 * i + 2]) for i in range(target.vertex_count)]
    for leg in LEGS:
        test.assertGreater(labels.count(leg), 100, f"{leg}: the position labelling found too few vertices")
    for k, name in enumerate(job.pair_names):
        if name not in LEGS:
            continue
        mask = binding.roi(k, 1)
        foreign = sum(1 for i in range(target.vertex_count) if mask[i] and labels[i] not in (None, name))
        own = sum(1 for i in range(target.vertex_count) if mask[i] and labels[i] == name)
        test.assertEqual(foreign, 0, f"{name}: {foreign} vertices of another leg in its region")
        test.assertGreater(own, 0.9 * labels.count(name), f"{name}: only {own} of its {labels.count(name)} vertices")
    info = binding.info()
    test.assertEqual(info["covered_vertex_count"], target.vertex_count)


class LegsApart(unittest.TestCase):
    def setUp(self):
        support.skip_without_core()
        self.data = support.skip_without_data()

    def test_mesh_horse(self):
        """The gallop's rest frame driven by itself through the horse strokes of examples/horse-camel."""
        with open(os.path.join(support.REPO, "examples", "horse-camel", "job.json")) as f:
            example = json.load(f)
        gallop = os.path.join(self.data, "horse-gallop")
        pairs = [{"name": p["name"], "source_sketch": p["source_sketch"], "target_sketch": p["source_sketch"]}
                 for p in example["pairs"]]
        job_dict = {"format": "sketch-transfer-job/2", "target": {"mesh": os.path.join(gallop, "0001.obj")},
                    "sources": [{"name": "horse", "frames": [os.path.join(gallop, "0001.obj")]}], "pairs": pairs}
        job, target, binding = _bind(job_dict, support.REPO, {"regions": "split"})
        with binding:
            # legs: below the belly; front of z = -0.25 (the gallop's front legs reach forward, the hind ones back);
            # left: x > 0 (examples/horse-camel's strokes)
            def label(x, y, z):
                if y > 0.45:
                    return None
                return ("front" if z > -0.25 else "hind") + ("-left-leg" if x > 0 else "-right-leg")
            _check_legs(self, job, target, binding, label)

    def test_point_cloud_horse(self):
        """examples/pointcloud's strokes on the 20k-point Cyberware horse, without its radii and planes."""
        base = os.path.join(support.REPO, "examples", "pointcloud")
        with open(os.path.join(base, "job.json")) as f:
            job_dict = json.load(f)
        job, target, binding = _bind(job_dict, base, {"regions": "split"})
        with binding:
            self.assertTrue(target.is_point_cloud)
            # the cloud stands on -z, faces +y; its left legs lie at x ~ 0, its right ones at x ~ 0.03
            def label(x, y, z):
                if z > -0.04:
                    return None
                return ("front" if y > -0.025 else "hind") + ("-left-leg" if x < 0.014 else "-right-leg")
            _check_legs(self, job, target, binding, label)


if __name__ == "__main__":
    unittest.main()


class Components(unittest.TestCase):
    """A target of two loose pieces with a stroke on one: the bind works, the report says the pair grows only on its
    piece and names the other piece, which moves with it (a translation of the source moves it exactly)."""

    def test_loose_piece_follows_and_is_named(self):
        support.skip_without_core()
        import tempfile
        from sketch_transfer import objio
        with tempfile.TemporaryDirectory() as tmp:
            v, f = support.octahedron()
            v2 = [(x + 3.0, y, z) for x, y, z in v]
            support.write_simple_obj(os.path.join(tmp, "target.obj"), v + v2, f + [tuple(i + 6 for i in t) for t in f])
            os.mkdir(os.path.join(tmp, "src"))
            shift = (0.25, -0.5, 0.125)
            for k in range(2):
                moved = [tuple(c + k * s for c, s in zip(p, shift)) for p in v]
                support.write_simple_obj(os.path.join(tmp, "src", f"{k:04d}.obj"), moved, f)
            line = {"points": [[0, 0, -0.5], [0, 0, 0], [0, 0, 0.5]], "mode": "as-is"}
            # fill "follow" moves the loose piece rigidly: exactly on the MVC path; the gradient transfer (the
            # default) holds a piece no region reaches by its 1e-10 data weight (gradient.c UNCOVERED_DATA), so
            # it follows only as exactly as that conditioning allows (measured 1.6e-5 of the piece's size 2)
            for transfer, bound in (("mvc", 1e-9), ("gradient", 1e-4)):
                job = {"format": "sketch-transfer-job/2", "target": {"mesh": "target.obj"},
                       "sources": [{"name": "octa", "frames": "src/*.obj"}],
                       "pairs": [{"name": "piece", "source_sketch": line, "target_sketch": line, "scale": 1}],
                       "options": {"transfer": transfer, "solver": "none", "eq52": False}}
                support.write_json(os.path.join(tmp, "job.json"), job)
                out = os.path.join(tmp, "out-" + transfer)
                code, _, stderr = support.run_cli("run", os.path.join(tmp, "job.json"), "--out", out, "--quiet")
                self.assertEqual(code, 0, stderr)
                with open(os.path.join(out, "report.json")) as fh:
                    report = json.load(fh)
                self.assertEqual(report["transfer"], transfer)
                text = "\n".join(report["warnings"])
                self.assertIn("its region grows only there", text)
                self.assertIn("target component 1 (6 vertices, first vertex 6) is reached by no sketch", text)
                self.assertEqual(report["counts"]["rigid_vertices"], 6)
                self.assertEqual(report["counts"]["target_components"], 2)
                moved = objio.read_obj(os.path.join(out, report["frames"][1]["file"])).positions
                rest = v + v2
                worst = max(abs(moved[3 * i + c] - rest[i][c] - shift[c]) for i in range(12) for c in range(3))
                self.assertLess(worst, bound, transfer)
