# SPDX-License-Identifier: GPL-3.0-or-later
"""Rebind only what changed (#15): after a change to one pair, Bake rebinds from the cached binding
(the core's sat_transfer_rebind takes every other pair's regions, map and weights, and the smoothing
factor when its inputs are unchanged; under the gradient transfer also every other pair's
correspondence searches), and every baked vertex is bit for bit what a fresh full bind bakes. Real operators and grease pencil in `blender -b`, on the tube scene of support.py with three
pairs, in both transfers."""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from sketch_transfer import api, bridge  # noqa: E402


def baked(ob):
    """Every baked key's coordinates, as bytes (bit-for-bit comparison)."""
    key = ob.data.shape_keys
    return {kb.name: support.key_co(kb).tobytes() for kb in key.key_blocks if kb.name.startswith("ST_")}


def differing(a, b):
    """The keys whose baked coordinates differ in any bit (assertEqual's diff of the bytes is slow)."""
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


class RebindTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, first = support.tube_scene(user_key=False)
        # three pairs along the tubes: lower, middle and upper thirds (first: the whole axis -> lower)
        self.pairs = {}
        for name, (a, b) in (("lower", (0.0, 0.3)), ("middle", (0.35, 0.65)), ("upper", (0.7, 1.0))):
            pair = first if name == "lower" else api.add_pair(self.src, name=name)
            if name == "lower":
                pair.name = "lower"
            self.set_strokes(pair, a, b)
            pair.auto_source_radius = pair.auto_target_radius = True
            self.pairs[name] = pair

    def set_strokes(self, pair, a, b, shift=0.0):
        src = [(0.0, 2.0 * (a + (b - a) * i / 4), 0.0) for i in range(5)]
        tgt = [(shift, 2.4 * (a + (b - a) * i / 4), 0.0) for i in range(5)]
        api.set_stroke(pair, "source", support.world_points(self.src, src), placement="AS_IS")
        api.set_stroke(pair, "target", support.world_points(self.tgt, tgt), placement="AS_IS")

    def bake_partial_and_full(self):
        """Bakes after the change (a rebind from the cached binding), then again after a forced full
        bind; returns (partial keys, full keys, what the rebind reused)."""
        summary = api.bake()
        self.assertTrue(summary["rebound"])
        reuse = api.binding().reuse()
        partial = baked(self.tgt)
        self.assertTrue(api.bind(force=True)["rebound"])
        self.assertEqual(api.binding().reuse()["pairs"], 0)  # a forced bind is a fresh one
        self.assertFalse(api.bake()["rebound"])
        return partial, baked(self.tgt), reuse

    def check_transfer(self, transfer):
        s = api.settings()
        s.transfer = transfer
        api.bake()
        first = baked(self.tgt)
        self.assertEqual(len(first), support.TUBE_FRAMES)
        # one pair's scale
        middle = self.pairs["middle"]
        middle.auto_scale = False
        middle.scale = 1.3
        partial, full, reuse = self.bake_partial_and_full()
        self.assertEqual(differing(partial, full), [])  # every baked vertex, bit for bit
        self.assertNotEqual(partial, first)
        self.assertEqual(reuse["pairs"], 2)
        self.assertEqual(reuse["sketches"], 6)
        self.assertTrue(reuse["regions"])
        self.assertEqual(reuse["factor"], transfer == "MVC")
        self.assertEqual(reuse["gradient"], 2 if transfer == "GRADIENT" else 0)
        # one pair's target stroke (the split between the strokes is made again)
        self.set_strokes(self.pairs["upper"], 0.7, 1.0, shift=0.05)
        partial, full, reuse = self.bake_partial_and_full()
        self.assertEqual(differing(partial, full), [])
        self.assertEqual(reuse["sketches"], 5)
        self.assertFalse(reuse["regions"])
        self.assertLessEqual(reuse["pairs"], 2)
        # the binding the rebind took from is consumed; the cache holds the new one
        old = api.binding()
        middle.scale = 1.1
        api.bind()
        self.assertTrue(old.closed)
        self.assertIsNone(api.stale_reason())

    def test_mvc(self):
        self.check_transfer("MVC")

    def test_gradient(self):
        self.check_transfer("GRADIENT")

    def test_a_failed_rebind_keeps_the_binding(self):
        api.bind()
        old = api.binding()
        frame = old.frame([bridge.cached(self.scene).source_positions[0]])
        self.pairs["upper"].auto_target_radius = False
        self.pairs["upper"].target_radius = 1e-4  # no vertex within: the region is empty
        self.set_strokes(self.pairs["upper"], 0.7, 1.0, shift=5.0)
        with self.assertRaises(api.Error):
            api.bind()
        self.assertFalse(old.closed)
        self.assertIs(api.binding(), old)
        self.assertEqual(old.frame([bridge.cached(self.scene).source_positions[0]]).tobytes(), frame.tobytes())


if __name__ == "__main__":
    support.run()
