# SPDX-License-Identifier: GPL-3.0-or-later
"""The overlay's source ghost (issue #15): a pair's source region's triangles at the positions the
bind maps them to (Binding.mapped_source, SPEC §2.5), in Blender's world space. The tube scene's
pair maps the bending tube's rest region onto the target's axis: with the Scale set to the radius
ratio and the target made a copy of the source placed like the target, the ghost lies on it.
(The batches themselves need a GPU: bench/overlay_cost.py draws them under Xvfb.)"""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402
from sketch_transfer import api, bridge, overlay  # noqa: E402


class GhostTest(unittest.TestCase):
    def setUp(self):
        support.require_core(self)
        self.scene, self.src, self.tgt, self.pair = support.tube_scene(user_key=False)

    def test_the_ghost_is_the_mapped_source_region(self):
        api.bind()
        bound = bridge.cached(self.scene)
        pos, tris = overlay.ghost_triangles(bound, 0)
        roi = bound.binding.roi(0, "source")
        self.assertEqual(len(pos), roi.count(1))
        self.assertTrue(tris)
        self.assertTrue(all(0 <= i < len(pos) for t in tris for i in t))
        src_tris = bound.source_triangles[0]
        whole = sum(1 for i in range(0, len(src_tris), 3) if roi[src_tris[i]] and roi[src_tris[i + 1]]
                    and roi[src_tris[i + 2]])
        self.assertEqual(len(tris), whole)

    def test_a_copy_of_the_source_placed_as_the_target_is_covered_by_the_ghost(self):
        # target = the source mesh at the target's placement; strokes are each object's own axis
        # (the scene's 2.0 and 2.4 long strokes on 2.0-long tubes: scale the target stroke to 2.0)
        self.tgt.data = self.src.data.copy()
        self.tgt.shape_key_clear()
        self.tgt.scale = (1.0, 1.0, 1.0)
        bpy.context.view_layer.update()
        api.set_stroke(self.pair, "target", support.world_points(self.tgt, [(0.0, 2.0 * i / 4, 0.0) for i in range(5)]),
                       placement="AS_IS")
        self.pair.target_radius = 0.5
        self.pair.auto_scale = False
        self.pair.scale = 1.0
        # the source's and the target's world rotations differ: the pair's Rotation lines them up
        rot = (self.tgt.matrix_world.to_3x3() @ self.src.matrix_world.to_3x3().inverted()).to_euler()
        self.pair.rotation = rot
        api.bind()
        bound = bridge.cached(self.scene)
        pos, _ = overlay.ghost_triangles(bound, 0)
        members = [v for v, m in enumerate(bound.binding.roi(0, "source")) if m]
        m = self.tgt.matrix_world
        worst = max((m @ self.tgt.data.vertices[v].co - Vector(p)).length
                    for v, p in zip(members, pos))
        self.assertLess(worst, 1e-5)


if __name__ == "__main__":
    support.run()
