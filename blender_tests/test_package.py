# SPDX-License-Identifier: GPL-3.0-or-later
"""The packages of scripts/package.py install into a fresh Blender and the installed copy works.

Run by blender_tests/run.py inside the Blender under test. It builds both packages into a temporary
folder, then starts that same Blender again (bpy.app.binary_path) with a FRESH user configuration
(BLENDER_USER_CONFIG, BLENDER_USER_SCRIPTS, BLENDER_USER_EXTENSIONS, BLENDER_USER_DATAFILES and
HOME pointing into a temporary folder), so nothing from this repository's addon/ folder is on the
path:

* the add-on zip, every version: ``bpy.ops.preferences.addon_install`` + ``addon_enable``, then
  the installed module binds two generated tubes and reproduces a translation (SPEC §10.9);
* the extension zip, Blender 4.2 and newer: ``blender --command extension install-file -r
  user_default -e FILE``, then a second Blender start finds it enabled from the saved preferences
  as ``bl_ext.user_default.sketch_transfer`` and runs the same transfer; the test also records that
  the top-level name ``sketch_transfer`` is not importable there (absolute self-imports break).

The same file is the child script: ``--child MODE`` after ``--``.
"""

import importlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
import zipfile
from array import array

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PACKAGE = "sketch_transfer"
EXTENSION_MODULE = "bl_ext.user_default." + PACKAGE
RESULT = "SKETCH_TRANSFER_PACKAGE_RESULT "
EXTENSIONS = bpy.app.version >= (4, 2, 0)


def _args():
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


# ------------------------------------------------------------------------------------------------
# Child side: runs inside the freshly configured Blender and prints one JSON result line.
# ------------------------------------------------------------------------------------------------

def _translation_check(modname):
    """Binds two tubes with the installed engine and checks that a translation comes through."""
    engine = importlib.import_module(modname + ".engine")
    shapes = importlib.import_module(modname + ".shapes")
    source = engine.Mesh(*shapes.tube(0.2, 2.0, 10, 12, 0.0))
    target = engine.Mesh(*shapes.tube(0.3, 2.0, 14, 16, 1.0))
    pair = {"source_sketch": {"points": [[0.0, 2.0 * i / 4, 0.0] for i in range(5)]},
            "target_sketch": {"points": [[1.0, 2.0 * i / 4, 0.0] for i in range(5)]},
            "source_radius": 0.6, "target_radius": 0.7, "scale": 1.0}
    t = (0.3, -0.2, 0.5)
    moved = array("d", source.positions)
    for i in range(len(moved)):
        moved[i] += t[i % 3]
    with engine.bind(target, [source], [pair]) as b:
        out = b.frame([moved])
    err = max(abs(out[i] - (target.positions[i] + t[i % 3])) for i in range(len(out)))
    return err / target.diagonal()


def _child(mode, package_path, user_root):
    result = {"mode": mode, "blender": bpy.app.version_string}
    if mode == "install-addon":
        import addon_utils
        r = bpy.ops.preferences.addon_install(filepath=package_path)
        result["install"] = sorted(r)
        r = bpy.ops.preferences.addon_enable(module=PACKAGE)
        result["enable"] = sorted(r)
        modname = PACKAGE
        result["enabled_state"] = list(addon_utils.check(PACKAGE))
    else:  # "run-extension": installed and enabled by an earlier `extension install-file -e`
        modname = EXTENSION_MODULE
    result["enabled"] = modname in bpy.context.preferences.addons
    mod = sys.modules.get(modname)
    result["module_file"] = getattr(mod, "__file__", None)
    result["scene_settings"] = hasattr(bpy.types.Scene, "sketch_transfer")
    result["operator"] = hasattr(bpy.types, "SKETCH_TRANSFER_OT_pair_add")
    if mod is not None:
        engine = importlib.import_module(modname + ".engine")
        result["core_available"] = bool(engine.core_available())
        result["core_file"] = getattr(importlib.import_module(modname + "._sat"), "__file__", None)
        result["relative_error"] = _translation_check(modname)
    if mode == "run-extension":
        # What an absolute self-import (`import sketch_transfer`) finds inside an extension.
        spec = importlib.util.find_spec(PACKAGE)
        result["top_level_importable"] = spec is not None
        result["top_level_origin"] = getattr(spec, "origin", None) if spec else None
    result["user_root"] = user_root
    print(RESULT + json.dumps(result))
    sys.stdout.flush()


# ------------------------------------------------------------------------------------------------
# Parent side: unittest cases run by run.py.
# ------------------------------------------------------------------------------------------------

def _load_package_script():
    spec = importlib.util.spec_from_file_location("sat_package_script", os.path.join(ROOT, "scripts", "package.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fresh_env(root):
    env = dict(os.environ)
    for var, sub in (("BLENDER_USER_CONFIG", "config"), ("BLENDER_USER_SCRIPTS", "scripts"),
                     ("BLENDER_USER_EXTENSIONS", "extensions"), ("BLENDER_USER_DATAFILES", "datafiles"),
                     ("HOME", "home")):
        path = os.path.join(root, sub)
        os.makedirs(path, exist_ok=True)
        env[var] = path
    env.pop("PYTHONPATH", None)
    return env


def _blender(args, env, timeout=300):
    proc = subprocess.run([bpy.app.binary_path] + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, errors="replace", env=env, timeout=timeout, cwd=env["HOME"])
    return proc.returncode, proc.stdout


def _child_result(output):
    for line in output.splitlines():
        if line.startswith(RESULT):
            return json.loads(line[len(RESULT):])
    return None


class PackageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="sat-test-package-")
        cls.addClassCleanup(shutil.rmtree, cls.tmp, True)  # also when setUpClass fails
        script = _load_package_script()
        out = os.path.join(cls.tmp, "dist")
        if EXTENSIONS:
            # Build the extension with this very Blender (>= 4.2), validated by it as well.
            os.environ["SAT_PACKAGE_BLENDER"] = bpy.app.binary_path
            builder = "blender"
        else:
            builder = "zip"
        code = script.main(["--out", out, "--extension-builder", builder])
        if code != 0:
            raise AssertionError("scripts/package.py failed (see above)")
        version = script.version_string(script.read_bl_info())
        cls.addon_zip = os.path.join(out, f"{PACKAGE}-{version}-addon.zip")
        cls.extension_zip = os.path.join(out, f"{PACKAGE}-{version}-extension.zip")

    def fresh(self, name):
        root = os.path.join(self.tmp, name)
        os.makedirs(root)
        return root, _fresh_env(root)

    def check_installed(self, result, root, output):
        self.assertIsNotNone(result, "the child Blender printed no result:\n" + output[-3000:])
        print("child:", json.dumps(result, sort_keys=True))
        self.assertTrue(result["enabled"], result)
        self.assertTrue(result["scene_settings"], result)
        self.assertTrue(result["operator"], result)
        self.assertTrue(result["module_file"] and result["module_file"].startswith(root), result)
        self.assertTrue(result["core_available"], result)
        self.assertTrue(result["core_file"].startswith(root), result)
        self.assertLess(result["relative_error"], 1e-9, result)

    def test_addon_zip_layout(self):
        with zipfile.ZipFile(self.addon_zip) as z:
            names = z.namelist()
        self.assertIn(PACKAGE + "/__init__.py", names)
        self.assertIn(PACKAGE + "/_sat.abi3.so", names)
        self.assertTrue(all(n.startswith(PACKAGE + "/") for n in names), names)
        self.assertFalse([n for n in names if "/tests/" in n or "__pycache__" in n or n.endswith(".pyc")])

    def test_extension_zip_layout(self):
        with zipfile.ZipFile(self.extension_zip) as z:
            names = z.namelist()
            manifest = z.read("blender_manifest.toml").decode("utf-8")
        self.assertIn("__init__.py", names)
        self.assertIn("_sat.abi3.so", names)
        self.assertFalse([n for n in names if n.startswith("tests/") or "__pycache__" in n])
        for line in ('id = "sketch_transfer"', 'schema_version = "1.0.0"', 'blender_version_min = "4.2.0"',
                     'license = ["SPDX:GPL-3.0-or-later"]', 'platforms = ["linux-x64"]', "[permissions]"):
            self.assertIn(line, manifest)
        version = "%d.%d.%d" % _load_package_script().read_bl_info()["version"]
        self.assertIn('version = "%s"' % version, manifest)

    def test_addon_zip_installs_and_transfers(self):
        # Blender 4.2+ still installs legacy add-ons from a zip, so this runs on every version.
        root, env = self.fresh("addon")
        code, output = _blender(["-b", "--python-exit-code", "1", "--python", __file__, "--",
                                 "--child", "install-addon", self.addon_zip, root], env)
        result = _child_result(output)
        self.assertEqual(code, 0, output[-3000:])
        self.assertEqual(result["install"], ["FINISHED"], result)
        self.assertEqual(result["enable"], ["FINISHED"], result)
        self.check_installed(result, root, output)
        self.assertTrue(result["module_file"].startswith(env["BLENDER_USER_SCRIPTS"]), result)

    @unittest.skipUnless(EXTENSIONS, "extensions need Blender 4.2 or newer")
    def test_extension_installs_and_transfers(self):
        root, env = self.fresh("extension")
        code, output = _blender(["--command", "extension", "install-file", "-r", "user_default", "-e",
                                 self.extension_zip], env)
        self.assertEqual(code, 0, output[-3000:])
        installed = os.path.join(env["BLENDER_USER_EXTENSIONS"], "user_default", PACKAGE)
        self.assertTrue(os.path.isfile(os.path.join(installed, "_sat.abi3.so")), output[-3000:])
        self.assertFalse(os.path.exists(os.path.join(installed, "tests")))
        # A new start loads it from the saved preferences, as a user's Blender would.
        code, output = _blender(["-b", "--python-exit-code", "1", "--python", __file__, "--",
                                 "--child", "run-extension", self.extension_zip, root], env)
        result = _child_result(output)
        self.assertEqual(code, 0, output[-3000:])
        self.check_installed(result, root, output)
        self.assertTrue(result["module_file"].startswith(installed), result)
        # Recorded fact: inside an extension the package is bl_ext.user_default.sketch_transfer only.
        self.assertFalse(result["top_level_importable"], result)


if __name__ == "__main__":
    argv = _args()
    if "--child" in argv:
        i = argv.index("--child")
        _child(argv[i + 1], argv[i + 2], argv[i + 3])
    else:
        sys.path.insert(0, HERE)
        import support  # noqa: E402  (for its run(): the summary line run.py reads)
        support.run()
