# SPDX-License-Identifier: GPL-3.0-or-later
"""scripts/package.py's manifest declares the platform of the binary it carries (read from the ELF
header of _sat.abi3.so), and refuses a binary it cannot name. The packages themselves are built,
validated, installed and enabled in Blender by blender_tests/test_package.py."""

import importlib.util
import os
import tempfile
import unittest

from . import support

SCRIPT = os.path.join(support.REPO, "scripts", "package.py")


def load_package_script():
    spec = importlib.util.spec_from_file_location("sat_package_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@unittest.skipUnless(os.path.isfile(SCRIPT), f"{SCRIPT} is absent (a copy of the package alone)")
class ManifestPlatform(unittest.TestCase):
    def test_platform_of_the_module(self):
        support.skip_without_core()
        pkg = load_package_script()
        module = os.path.join(support.PACKAGE_PARENT, "sketch_transfer", "_sat.abi3.so")
        self.assertEqual(pkg.module_platform(module), "linux-x64")  # the machines this project builds on
        text = pkg.manifest_text({"name": "Sketch Transfer", "version": (0, 1, 0)}, "0.1.0")
        self.assertIn('platforms = ["linux-x64"]', text)

    def test_foreign_or_unknown_binaries(self):
        pkg = load_package_script()
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "_sat.abi3.so")
            header = bytearray(b"\x7fELF\x02\x01\x01" + bytes(13))
            header[18:20] = (0xB7).to_bytes(2, "little")  # aarch64
            with open(path, "wb") as f:
                f.write(header)
            self.assertEqual(pkg.module_platform(path), "linux-arm64")
            header[18:20] = (0x28).to_bytes(2, "little")  # 32-bit ARM: no Blender platform name here
            with open(path, "wb") as f:
                f.write(header)
            with self.assertRaises(pkg.PackageError) as ctx:
                pkg.module_platform(path)
            self.assertIn("ELF machine 0x28", str(ctx.exception))
            with open(path, "wb") as f:
                f.write(b"MZ" + bytes(30))
            with self.assertRaises(pkg.PackageError):
                pkg.module_platform(path)


if __name__ == "__main__":
    unittest.main()
