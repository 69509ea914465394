# SPDX-License-Identifier: GPL-3.0-or-later
"""Registration, naming, scene settings and the pair-list operators (no compiled core needed)."""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import support  # noqa: E402

import bpy  # noqa: E402
from mathutils import Euler, Vector  # noqa: E402
from sketch_transfer import blender_registration, blender_versions  # noqa: E402


class RegistrationTest(unittest.TestCase):
    def setUp(self):
        support.register()

    def test_every_class_is_registered_and_named(self):
        for cls in blender_registration.classes:
            self.assertTrue(cls.is_registered, cls.__name__)
            name = cls.__name__
            if issubclass(cls, bpy.types.Operator):
                self.assertTrue(name.startswith("SKETCH_TRANSFER_OT_"), name)
                verb = name[len("SKETCH_TRANSFER_OT_"):]
                self.assertEqual(cls.bl_idname, "sketch_transfer." + verb)
                # exports change no data, so they make no undo step
                self.assertEqual(cls.bl_options, {"REGISTER"} if verb.startswith("export_") else {"REGISTER", "UNDO"},
                                 name)
                self.assertTrue(cls.__doc__, name + " has no tooltip")
            elif issubclass(cls, bpy.types.Panel):
                self.assertTrue(name.startswith("SKETCH_TRANSFER_PT_"), name)
                self.assertEqual(cls.bl_space_type, "VIEW_3D")
                self.assertEqual(cls.bl_region_type, "UI")
                self.assertEqual(cls.bl_category, "Sketch Transfer")
            elif issubclass(cls, bpy.types.UIList):
                self.assertTrue(name.startswith("SKETCH_TRANSFER_UL_"), name)
            else:
                self.assertTrue(name.startswith("SKETCH_TRANSFER_PG_"), name)

    def test_operators_reachable_through_bpy_ops(self):
        for verb in ("bind", "bake", "preview", "clear", "draw_stroke", "pair_add", "pair_remove",
                     "pair_move", "key_add", "key_remove", "export_obj", "export_fbx"):
            self.assertTrue(hasattr(bpy.ops.sketch_transfer, verb), verb)
            getattr(bpy.ops.sketch_transfer, verb).get_rna_type()  # raises if not registered

    def test_unregister_and_register_again(self):
        support.unregister()
        self.assertFalse(hasattr(bpy.types.Scene, "sketch_transfer"))
        for cls in blender_registration.classes:
            self.assertFalse(cls.is_registered, cls.__name__)
        support.register()
        self.assertTrue(hasattr(bpy.types.Scene, "sketch_transfer"))
        self.assertTrue(bpy.context.scene.sketch_transfer.window > 0)

    def test_settings_survive_a_new_file_with_their_defaults(self):
        scene = support.empty_scene()
        s = scene.sketch_transfer
        self.assertAlmostEqual(s.window, 0.18, places=6)
        self.assertEqual((s.hole, s.mapping, s.scale_rule, s.eq51, s.eq52, s.align),
                         ("PAPER", "PAPER", "CUBE_ROOT", "DISPLACEMENT", "REST_CENTER", "ANCHOR_FIRST"))
        self.assertAlmostEqual(s.smooth_weight, 0.0005, places=8)
        self.assertAlmostEqual(s.rigid_weight, 0.0005, places=8)
        self.assertAlmostEqual(s.length_weight, 0.001, places=8)
        self.assertAlmostEqual(s.data_weight, 500.0)
        self.assertEqual((s.key_step, s.inbetweens, s.bake_mode), (1, 0, "RELATIVE"))
        self.assertEqual((s.solver, s.weighting, s.falloff), ("CHOLMOD", "NORMALIZED", True))  # the core's

    def test_defaults_match_the_core(self):
        support.require_core(self)
        from sketch_transfer import bridge, engine
        core = engine.options_defaults()
        ours = bridge.inputs._options(support.empty_scene().sketch_transfer)
        self.assertEqual(ours, core)  # every option, exactly (a property at its default sends the core's)


# Saved by the add-on of commit 25cb7bb, before the option properties were generated from the core's
# schema, with every option it had set away from its default (factory startup, objects removed).
BEFORE_SCHEMA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "options-before-schema.blend")
BEFORE_SCHEMA_VALUES = {
    "window": 0.3, "hole": "KEEP_CENTROID", "mapping": "RMF", "scale_rule": "CROSS", "eq51": "LITERAL",
    "eq52": "DEFORMED_CENTER", "align": "COVERED_ONLY", "falloff": False, "far_field": 0.5, "solver": "UMFPACK",
    "weighting": "LITERAL", "smooth_weight": 0.002, "rigid_weight": 0.003, "length_weight": 0.004,
    "data_weight": 250.0, "threads": 3,
}


class OptionPropertiesTest(unittest.TestCase):
    """The option properties come from the core's schema; saved files keep their settings."""

    def setUp(self):
        support.require_core(self)
        support.register()

    def assert_values(self, s, values):
        for name, value in values.items():
            if isinstance(value, float):
                self.assertAlmostEqual(getattr(s, name), value, places=6, msg=name)
            else:
                self.assertEqual(getattr(s, name), value, name)

    def test_one_property_per_schema_option(self):
        from sketch_transfer import engine, properties
        s = support.empty_scene().sketch_transfer
        for row in engine.options_schema():
            name = properties.option_property_name(row["name"])
            prop = s.bl_rna.properties[name]
            self.assertEqual(prop.name, row["label"], name)
            if row["type"] == "choice":
                self.assertEqual([(i.identifier, i.value) for i in prop.enum_items],
                                 [(properties.choice_identifier(row["name"], c["name"]), c["value"])
                                  for c in row["choices"]], name)

    def test_a_file_saved_before_the_schema_keeps_its_options(self):
        bpy.ops.wm.open_mainfile(filepath=BEFORE_SCHEMA)
        self.assert_values(bpy.context.scene.sketch_transfer, BEFORE_SCHEMA_VALUES)

    def test_save_and_reopen_every_option(self):
        import tempfile
        from sketch_transfer import engine, properties
        s = support.empty_scene().sketch_transfer
        changed = {}
        for row in engine.options_schema():  # a value other than the default, in range
            name = properties.option_property_name(row["name"])
            if row["type"] == "choice":
                other = next(c for c in row["choices"] if c["name"] != row["default"])
                value = properties.choice_identifier(row["name"], other["name"])
            elif row["type"] == "boolean":
                value = not row["default"]
            elif row["type"] == "integer":
                value = row["default"] + 1
            else:
                value = row["default"] + 0.0625 if row["max"] is None else (row["default"] + row["min"]) / 2 + 0.0625
            setattr(s, name, value)
            changed[name] = value
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "options.blend")
            bpy.ops.wm.save_as_mainfile(filepath=path)
            bpy.ops.wm.read_homefile(use_empty=True)
            bpy.ops.wm.open_mainfile(filepath=path)
        self.assert_values(bpy.context.scene.sketch_transfer, changed)


class PairListTest(unittest.TestCase):
    def setUp(self):
        self.scene = support.empty_scene()
        self.s = self.scene.sketch_transfer

    def test_add_remove_move(self):
        for _ in range(3):
            self.assertEqual(bpy.ops.sketch_transfer.pair_add(), {"FINISHED"})
        self.assertEqual([p.name for p in self.s.pairs], ["Pair 1", "Pair 2", "Pair 3"])
        self.assertEqual(self.s.active_pair_index, 2)
        self.s.active_pair_index = 0
        bpy.ops.sketch_transfer.pair_move(direction="DOWN")
        self.assertEqual([p.name for p in self.s.pairs], ["Pair 2", "Pair 1", "Pair 3"])
        self.assertEqual(self.s.active_pair_index, 1)
        bpy.ops.sketch_transfer.pair_move(direction="UP")
        bpy.ops.sketch_transfer.pair_move(direction="UP")  # already first: no change
        self.assertEqual([p.name for p in self.s.pairs], ["Pair 1", "Pair 2", "Pair 3"])
        self.s.active_pair_index = 1
        bpy.ops.sketch_transfer.pair_remove()
        self.assertEqual([p.name for p in self.s.pairs], ["Pair 1", "Pair 3"])
        bpy.ops.sketch_transfer.pair_add()
        self.assertEqual(self.s.pairs[-1].name, "Pair 4")  # no duplicate name after a removal

    def test_pairs_get_distinct_colours(self):
        for _ in range(4):
            bpy.ops.sketch_transfer.pair_add()
        colours = [tuple(round(c, 3) for c in p.material.grease_pencil.color) for p in self.s.pairs]
        self.assertEqual(len(set(colours)), 4)
        self.assertTrue(all(p.material.is_grease_pencil for p in self.s.pairs))

    def test_pair_add_takes_the_active_mesh_as_source(self):
        ob = support.mesh_object("Src", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
        bpy.context.view_layer.objects.active = ob
        bpy.ops.sketch_transfer.pair_add()
        self.assertEqual(self.s.pairs[0].source, ob)

    def test_keys_along_the_stroke(self):
        bpy.ops.sketch_transfer.pair_add()
        pair = self.s.pairs[0]
        bpy.ops.sketch_transfer.key_add()
        bpy.ops.sketch_transfer.key_add()
        self.assertEqual([k.at for k in pair.keys], [0.0, 1.0])
        pair.active_key_index = 0
        bpy.ops.sketch_transfer.key_remove()
        self.assertEqual([k.at for k in pair.keys], [1.0])

    def test_remove_needs_a_pair(self):
        with self.assertRaises(RuntimeError):  # poll fails: nothing to remove
            bpy.ops.sketch_transfer.pair_remove()

    def test_undo_restores_the_pair_list(self):
        bpy.ops.sketch_transfer.pair_add()
        bpy.ops.ed.undo_push(message="one pair")
        bpy.ops.sketch_transfer.pair_add()
        bpy.ops.ed.undo_push(message="two pairs")
        self.assertEqual(len(bpy.context.scene.sketch_transfer.pairs), 2)
        bpy.ops.ed.undo()
        self.assertEqual(len(bpy.context.scene.sketch_transfer.pairs), 1)


class DrawStrokeTest(unittest.TestCase):
    def setUp(self):
        self.scene = support.empty_scene()
        self.s = self.scene.sketch_transfer
        self.src = support.mesh_object("Src", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
        self.tgt = support.mesh_object("Tgt", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
        self.s.target = self.tgt
        bpy.ops.sketch_transfer.pair_add()
        self.s.pairs[0].source = self.src

    def test_draw_source_enters_draw_mode_on_the_pairs_layer(self):
        self.assertEqual(bpy.ops.sketch_transfer.draw_stroke(which="SOURCE"), {"FINISHED"})
        ob = self.s.sketch_object
        self.assertTrue(blender_versions.is_gp_object(ob))
        self.assertEqual(bpy.context.object, ob)
        self.assertEqual(ob.mode, blender_versions.GP_DRAW_MODE)
        pair = self.s.pairs[0]
        ref = pair.source_stroke
        self.assertEqual((ref.kind, ref.object, ref.layer), ("LAYER", ob, "Pair 1: source"))
        self.assertIsNotNone(blender_versions.find_layer(ob.data, "Pair 1: source"))
        self.assertEqual(blender_versions.layer_name(ob.data.layers.active), "Pair 1: source")
        self.assertFalse(ref.has_view)  # no 3D view in `blender -b`
        self.assertEqual(self.scene.tool_settings.gpencil_stroke_placement_view3d, "SURFACE")
        self.assertEqual(ob.data.materials[ob.active_material_index], pair.material)
        self.assertTrue(self.src.select_get())  # the surface to draw on
        if blender_versions.GP_V3:
            self.assertTrue(self.scene.tool_settings.use_gpencil_project_only_selected)

    def test_source_and_target_share_a_colour_pairs_differ(self):
        bpy.ops.sketch_transfer.draw_stroke(which="SOURCE")
        bpy.ops.sketch_transfer.draw_stroke(which="TARGET")
        ob = self.s.sketch_object
        slot_a = ob.active_material_index
        bpy.ops.object.mode_set(mode="OBJECT")
        bpy.ops.sketch_transfer.pair_add()
        self.s.pairs[1].source = self.src
        bpy.ops.sketch_transfer.draw_stroke(which="TARGET")
        self.assertEqual(blender_versions.layer_name(ob.data.layers.active), "Pair 2: target")
        self.assertNotEqual(ob.active_material_index, slot_a)
        self.assertEqual(len({id(m) for m in ob.data.materials}), 2)

    def test_renaming_a_pair_renames_its_layers(self):
        bpy.ops.sketch_transfer.draw_stroke(which="SOURCE")
        pair = self.s.pairs[0]
        pair.name = "Front leg"
        self.assertEqual(pair.source_stroke.layer, "Front leg: source")
        self.assertIsNotNone(blender_versions.find_layer(self.s.sketch_object.data, "Front leg: source"))
        self.assertIsNone(blender_versions.find_layer(self.s.sketch_object.data, "Pair 1: source"))

    def test_the_view_a_new_stroke_is_drawn_in_is_stored(self):
        win = bpy.context.window_manager.windows[0]
        areas = [a for a in win.screen.areas if a.type == "VIEW_3D"]
        if not areas:
            self.skipTest("the start-up screen has no 3D view")
        area = areas[0]
        region = [r for r in area.regions if r.type == "WINDOW"][0]
        r3d = area.spaces.active.region_3d
        with bpy.context.temp_override(window=win, area=area, region=region):
            self.assertEqual(bpy.ops.sketch_transfer.draw_stroke(which="SOURCE"), {"FINISHED"})
        ref = self.s.pairs[0].source_stroke
        self.assertTrue(ref.has_view)
        at_button = r3d.view_rotation @ Vector((0.0, 0.0, -1.0))
        self.assertLess((Vector(ref.view) - at_button).length, 1e-6)
        r3d.view_rotation = Euler((1.0, 0.2, 0.3)).to_quaternion()  # the user turns the view, then draws
        turned = r3d.view_rotation @ Vector((0.0, 0.0, -1.0))
        self.assertGreater((turned - at_button).length, 0.1)
        blender_versions.add_stroke(ref.object, ref.layer, [(0, 0, 0), (1, 0, 0)], self.s.rest_frame, 0)
        ref.object.data.update_tag()
        bpy.context.view_layer.update()  # depsgraph_update_post: the watcher sees the new stroke
        self.assertLess((Vector(ref.view) - turned).length, 1e-6)
        bpy.ops.object.mode_set(mode="OBJECT")  # leaving draw mode ends the watch
        r3d.view_rotation = Euler((0.0, 0.0, 0.0)).to_quaternion()
        blender_versions.add_stroke(ref.object, ref.layer, [(0, 0, 0), (1, 0, 0)], self.s.rest_frame, 0)
        ref.object.data.update_tag()
        bpy.context.view_layer.update()
        self.assertLess((Vector(ref.view) - turned).length, 1e-6)

    def test_draw_without_a_mesh_reports(self):
        self.s.target = None
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.sketch_transfer.draw_stroke(which="TARGET")
        self.assertIn("Choose the target mesh", str(cm.exception))


if __name__ == "__main__":
    support.run()
